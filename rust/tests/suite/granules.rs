//! The fused granule passes against what they replaced.
//!
//! Positions, velocities, accelerations, forces and overlaps must be
//! bit-identical to the per-contact loops (kept here as they were); the
//! energies are sums in another order and must agree to 1e-13 relative.
//! Modal scenes are checked against values the per-contact loops produced
//! (the same scenes, run before the change), to 1e-13 relative: they also
//! bound the rounding of the energy-normalised modal pair (x = sqrt(M) w q,
//! y = sqrt(M) v), which replaced the physical one later (measured: at most
//! 4e-15 relative on these values, 2e-15 on the energy errors).

use granrs::scheme::{splitting, Scheme};
use granrs::State;

#[path = "common/old_chain.rs"]
mod old;

fn close(a: f64, b: f64, what: &str) {
    assert!(
        (a - b).abs() <= 1e-13 * b.abs(),
        "{what}: {a:e} vs {b:e}, relative {:e}",
        (a - b).abs() / b.abs()
    );
}

/// Steps both implementations side by side and compares after every step.
fn same_as_old(toml: &str, steps: usize) {
    let (model, solver) = granrs::compile(&super::common::scene(toml)).unwrap();
    let fractions: Vec<f64> = match solver.method {
        granrs::scene::Method::Splitting4 => splitting::yoshida().to_vec(),
        _ => splitting::STRANG.to_vec(),
    };
    let (mut s_old, mut s_new) = (State::new(&model), State::new(&model));
    let mut sc = Scheme::new(&model, &solver, solver.method, solver.dt).unwrap();
    old::init(&model, &mut s_old);
    sc.init(&model, &mut s_new);
    let g = model.granules();
    let mut touched = false;
    for n in 0..=steps {
        if n > 0 {
            old::step(&model, &mut s_old, &fractions, solver.dt, n as u64);
            sc.step(&model, &mut s_new).unwrap();
        }
        for (name, a, b) in [
            ("u", &s_old.u, &s_new.u),
            ("v", &s_old.v, &s_new.v),
            ("a", &s_old.a, &s_new.a),
            ("f", &s_old.f, &s_new.f),
            ("d", &s_old.d, &s_new.d),
        ] {
            if let Some(i) = (0..g).find(|&i| a[i] != b[i]) {
                panic!(
                    "step {n}: {name}[{i}] = {:e}, the per-contact loops give {:e}",
                    b[i], a[i]
                );
            }
        }
        for c in 0..model.chains.len() {
            close(s_new.kinetic[c], s_old.kinetic[c], "kinetic");
            close(s_new.potential[c], s_old.potential[c], "potential");
            assert_eq!(s_new.interface[c], s_old.interface[c], "interface");
            touched |= s_old.potential[c] > 0.0;
        }
    }
    assert!(
        touched,
        "no contact was closed: the comparison saw no force"
    );
}

fn chain_toml(boundary: &str, method: &str, dt: f64, t_end: f64, chains: &str) -> String {
    format!("units = \"scaled\"\nt_end = {t_end}\n[boundary]\nkind = \"{boundary}\"\n{chains}\n[solver]\nmethod = \"{method}\"\ndt = {dt}\n[output]\nevery = 100\n")
}

const ONE: &str = "[[chains]]\nkind = \"homogeneous\"\ngranules = 21\nheavy_mass = 1.0\nstiffness = 1.0\nboundary_stiffness = 1.0\nvelocity = 1.0\n";

/// Chains of 7, 1, 2 and 6 granules: chain ends inside and on block edges,
/// a block holding two chain ends, gaps, unequal masses and stiffnesses.
const MANY: &str = "[[chains]]\nkind = \"custom\"\nmasses = [1.0, 0.5, 2.0, 1.0, 0.3, 1.0, 1.5]\nstiffness = 1.3\n\
    gaps = [0.0, 0.01, 0.0, 0.02, 0.0, 0.005]\nboundary_stiffness = 1.0\nboundary_gap = 0.01\nvelocity = 1.0\n\
    [[chains]]\nkind = \"homogeneous\"\ngranules = 1\nheavy_mass = 0.8\nstiffness = 1.0\nboundary_stiffness = 1.5\nvelocity = 0.7\n\
    [[chains]]\nkind = \"homogeneous\"\ngranules = 2\nheavy_mass = 1.2\nstiffness = 0.9\nboundary_stiffness = 1.0\nvelocity = 0.4\n\
    [[chains]]\nkind = \"dimer\"\ngranules = 6\nmass_ratio = 0.4\nfirst = \"light\"\nheavy_mass = 1.0\nstiffness = 1.0\n\
    boundary_stiffness = 2.0\nvelocity = 0.5\n";

#[test]
fn free_chain_is_bit_identical() {
    for method in ["iterative", "splitting4"] {
        same_as_old(
            &chain_toml(
                "free",
                method,
                0.01,
                30.0,
                &ONE.replace("boundary_stiffness = 1.0\n", ""),
            ),
            3000,
        );
    }
}

#[test]
fn wall_chains_are_bit_identical() {
    for method in ["splitting", "splitting4"] {
        same_as_old(&chain_toml("wall", method, 0.005, 30.0, MANY), 6000);
    }
}

/// Summary values the per-contact loops gave on these scenes.
struct Stored {
    toml: String,
    values: &'static [(&'static str, f64)],
    per_chain: &'static [f64],
    steps: f64,
}

fn check(st: &Stored) {
    let out = super::common::run(&st.toml);
    assert_eq!(out.stat("steps"), st.steps);
    for &(k, want) in st.values {
        let got = out.stat(k);
        if k.starts_with("energy_error") {
            // already relative to the input energy
            assert!((got - want).abs() <= 1e-13, "{k}: {got:e} vs {want:e}");
        } else if want == 0.0 {
            assert_eq!(got, 0.0, "{k}");
        } else {
            close(got, want, k);
        }
    }
    let per: Vec<f64> = out.stats["e_chain_end_per_chain"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert_eq!(per.len(), st.per_chain.len());
    for (&got, &want) in per.iter().zip(st.per_chain) {
        close(got, want, "e_chain_end_per_chain");
    }
}

const TWO_ON_WALL: &str = "[[chains]]\nkind = \"custom\"\nmasses = [1.0, 0.5, 2.0, 1.0, 0.3, 1.0, 1.5]\nstiffness = 1.3\n\
    gaps = [0.0, 0.01, 0.0, 0.02, 0.0, 0.005]\nboundary_stiffness = 1.0\nboundary_gap = 0.01\nvelocity = 1.0\n\
    [[chains]]\nkind = \"homogeneous\"\ngranules = 6\nheavy_mass = 1.0\nstiffness = 1.0\nboundary_stiffness = 2.0\nvelocity = 0.5\n";

const MEMBRANE_TWO: &str = "units = \"scaled\"\nt_end = 80.0\n[boundary]\nkind = \"membrane\"\nsize = [200.0, 200.0]\n\
    density = 0.1\ntension = 0.1\nfoundation = 0.001\nmodes = [48, 48]\nload = \"disk\"\npatch_radius = 2.0\n\
    [[chains]]\nkind = \"dimer\"\ngranules = 7\nmass_ratio = 0.5\nheavy_mass = 1.0\nstiffness = 1.0\nboundary_stiffness = 1.0\n\
    at = [70.0, 100.0]\nvelocity = 1.0\n\
    [[chains]]\nkind = \"homogeneous\"\ngranules = 2\nheavy_mass = 0.7\nstiffness = 1.3\nboundary_stiffness = 0.8\n\
    at = [120.0, 90.0]\nvelocity = 0.6\n\
    [[chains]]\nkind = \"dimer\"\ngranules = 13\nmass_ratio = 0.3\nfirst = \"light\"\nheavy_mass = 1.0\nstiffness = 1.0\n\
    boundary_stiffness = 1.0\nat = [150.0, 100.0]\nvelocity = 0.8\n\
    [solver]\nmethod = \"METHOD\"\ndt = 0.01\n[output]\nevery = 100\n";

#[test]
fn reference_scene_matches_stored_values() {
    check(&Stored {
        toml: super::common::reference_toml(),
        values: &[
            ("e_boundary_end", 0.18805455733347626),
            ("e_chains_end", 0.3119453083278788),
            ("e_interface_end", 0.0),
            ("boundary_work", 0.18805511599272456),
            ("energy_error", 1.4427016823526095e-05),
            ("energy_error_end", 2.68677289860797e-07),
        ],
        per_chain: &[0.3119453083278788],
        steps: 15000.0,
    });
    let split4 = super::common::edit(
        &super::common::reference_toml(),
        &[("solver", "method", "\"splitting4\"")],
    );
    check(&Stored {
        toml: split4,
        values: &[
            ("e_boundary_end", 0.18805164728861307),
            ("e_chains_end", 0.31194861858257783),
            ("boundary_work", 0.18805164773419378),
            ("energy_error", 5.322060094847814e-07),
            ("energy_error_end", 5.317423816819655e-07),
        ],
        per_chain: &[0.31194861858257783],
        steps: 15000.0,
    });
}

#[test]
fn multi_chain_scenes_match_stored_values() {
    check(&Stored {
        toml: MEMBRANE_TWO.replace("METHOD", "iterative"),
        values: &[
            ("e_boundary_end", 0.35771471610835215),
            ("e_chains_end", 0.3642851018615018),
            ("boundary_work", 0.3577154861372129),
            ("energy_error", 1.5897322006042965e-05),
            ("energy_error_end", 2.521193158830286e-07),
        ],
        per_chain: &[0.2678607552688264, 0.04328632841945911, 0.0531380181732163],
        steps: 8000.0,
    });
    check(&Stored {
        toml: MEMBRANE_TWO.replace("METHOD", "splitting"),
        values: &[
            ("e_boundary_end", 0.3577156693478887),
            ("e_chains_end", 0.3642849173705669),
            ("boundary_work", 0.35771566934788995),
            ("energy_error", 1.5820550867043303e-05),
            ("energy_error_end", 8.126294398856437e-07),
        ],
        per_chain: &[0.2678608029493406, 0.04328614917639234, 0.05313796524483391],
        steps: 8000.0,
    });
    // adaptive: its step-size decisions see every overlap, so equal step and
    // rejection counts mean the same trajectory. (Re-pinned when adaptive
    // moved onto the graded mesh: splitting4 doubling gave 870 steps, 98
    // rejected, e_chains_end 0.6197412016895492, e_interface_end
    // 0.005258770309731168, energy error 4.9e-8; and when graded6 moved
    // from Yoshida's composition to Kahan-Li's: 678 steps, 34 rejected,
    // 0.6197412369305606, 0.005258763022667301, 7.7e-11.)
    let adaptive = chain_toml("wall", "adaptive", 0.05, 20.0, TWO_ON_WALL);
    let out = super::common::run(&adaptive);
    assert_eq!(
        (out.stat("steps"), out.stat("rejected_steps")),
        (595.0, 2.0)
    );
    close(out.stat("e_chains_end"), 0.6197412369664839, "e_chains_end");
    close(
        out.stat("e_interface_end"),
        0.005258763028794623,
        "e_interface_end",
    );
    assert!((out.stat("energy_error") - 1.084128342654367e-11).abs() <= 1e-16);
}
