//! The graded event mesh (`graded4`, `graded6`, docs/numerics.md): observed
//! orders through Hertz contact onsets and releases, against analytic values
//! and conservation laws.

use super::common::*;

use granrs::contact::HERTZ_DURATION;

/// Two equal spheres (m = k = v = 1): t_c = 2.9432752 d_max / v with
/// d_max = (5 mu v^2 / (4 k))^(2/5) from the energy, mu = 1/2 (Johnson,
/// Contact Mechanics, 1985, section 11.4).
fn pair_contact_time() -> f64 {
    let d_max = (5.0 * 0.5 / 4.0f64).powf(0.4);
    HERTZ_DURATION * d_max
}

/// Error of the struck granule's final position, two equal spheres on free
/// ends, run to 1.5 t_c at dt = t_c / n. The centre of mass moves at v/2
/// throughout, the overlap is zero again at t_c (both granules at v t_c / 2)
/// and the velocities are exchanged, so the struck granule ends exactly at
/// v t_c / 2, at rest: the error is the phase error of the contact.
fn pair_error(method: &str, n: f64) -> f64 {
    let tc = pair_contact_time();
    let toml = edit(
        &free_pair_toml(tc / n, 1.5 * tc),
        &[
            ("solver", "method", &format!("\"{method}\"")),
            ("output", "every", "1000000000"),
        ],
    );
    let out = run(&toml);
    assert_eq!(out.stat("landings"), 1.0, "the release is landed on");
    let (u, v) = (col(&out, "granules", "u"), col(&out, "granules", "v"));
    let last = u.len() - 2;
    // momentum: the second granule carries all of it
    assert!((v[last] + v[last + 1] - 1.0).abs() < 1e-13);
    (u[last] - 0.5 * tc).abs()
}

/// log2 of successive error ratios.
fn orders(e: &[f64]) -> Vec<f64> {
    e.windows(2).map(|w| (w[0] / w[1]).log2()).collect()
}

fn assert_order(what: &str, e: &[f64], min: f64) {
    let p = orders(e);
    eprintln!(
        "{what}: errors {e:?}, observed orders {p:.3?}",
        e = e.iter().map(|x| format!("{x:.3e}")).collect::<Vec<_>>()
    );
    assert!(
        p.iter().all(|&p| p >= min),
        "{what}: orders {p:?} below {min}"
    );
}

/// graded4 (Suzuki-5 on the sqrt-graded mesh): 4th order through the
/// contact (measured 4.04, 3.94, 4.00); uniform splitting4 runs at 2.5.
#[test]
fn two_spheres_phase_is_fourth_order() {
    let e: Vec<f64> = [40.0, 80.0, 160.0, 320.0]
        .iter()
        .map(|&n| pair_error("graded4", n))
        .collect();
    assert_order("graded4 two spheres", &e, 3.8);
}

/// graded6 (Kahan-Li's 9-stage composition, drift-kick-drift, on the
/// tau^(1/2.8) mesh): 6th order (measured 5.99, 6.00, 5.99, down to 1e-13).
#[test]
fn two_spheres_phase_is_sixth_order() {
    let e: Vec<f64> = [20.0, 40.0, 80.0, 160.0]
        .iter()
        .map(|&n| pair_error("graded6", n))
        .collect();
    assert_order("graded6 two spheres", &e, 5.5);
}

fn dimer_toml(boundary: &str, method: &str, dt: f64, t_end: f64) -> String {
    super::common::dimer20_toml(
        boundary,
        &format!("method = \"{method}\"\ndt = {dt}"),
        t_end,
    )
}

/// Energy is conserved exactly by the flow, so the largest energy error of
/// a run measures the scheme: on a dimer of 20 on free ends (~100 onsets
/// and releases to t = 40) it falls with the scheme's order (measured
/// 4.01, 3.99, 3.99 and 6.02, 6.02, 5.99).
#[test]
fn dimer_energy_error_has_the_schemes_order() {
    let tc = pair_contact_time();
    for (method, ns, min) in [
        ("graded4", [40.0, 80.0, 160.0, 320.0], 3.8),
        ("graded6", [20.0, 40.0, 80.0, 160.0], 5.5),
    ] {
        let e: Vec<f64> = ns
            .iter()
            .map(|&n| {
                let out = run(&dimer_toml("free", method, tc / n, 40.0));
                assert!(out.stat("landings") > 50.0);
                out.stat("energy_error")
            })
            .collect();
        assert_order(&format!("{method} dimer energy"), &e, min);
    }
}

/// A symplectic scheme landed on its events keeps a bounded energy error:
/// a dimer on a wall to t = 1000 (~300 events) at dt = t_c/40 - the
/// largest error over the whole run is that of its first tenth (no drift).
#[test]
fn long_wall_run_has_no_energy_drift() {
    let tc = pair_contact_time();
    for method in ["graded4", "graded6"] {
        let out = run(&dimer_toml("wall", method, tc / 40.0, 1000.0));
        let (t, e) = (col(&out, "energy", "t"), col(&out, "energy", "total"));
        let e0 = e[0];
        let worst = |until: f64| {
            t.iter()
                .zip(e)
                .filter(|(&t, _)| t <= until)
                .map(|(_, &e)| (e - e0).abs() / e0)
                .fold(0.0, f64::max)
        };
        let (early, all) = (worst(100.0), worst(1000.0));
        eprintln!(
            "{method} wall: max |dE|/E to t=100 {early:.3e}, to t=1000 {all:.3e}, {} events",
            out.stat("events")
        );
        assert!(out.stat("events") > 100.0);
        assert!(all <= 1.5 * early, "{method}: {early:e} -> {all:e}");
        assert!(all < 1e-6, "{method}: {all:e}");
    }
}

fn reference_graded(method: &str, dt: &str) -> granrs::solve::Output {
    run(&edit(
        &reference_toml(),
        &[
            ("solver", "method", &format!("\"{method}\"")),
            ("solver", "dt", dt),
            ("output", "granules", "false"),
            ("output", "interface", "false"),
        ],
    ))
}

/// On a flexible boundary (the reference scene's membrane, in modes) the
/// boundary contact's events are landed on like the others and the orders
/// hold (measured 3.97, 3.99 and 6.04, 6.01); the transmitted fraction
/// agrees with a fine splitting4 run.
#[test]
fn membrane_energy_error_has_the_schemes_order() {
    for (method, dts, min) in [
        ("graded4", ["0.08", "0.04", "0.02"], 3.8),
        ("graded6", ["0.16", "0.08", "0.04"], 5.5),
    ] {
        let outs: Vec<_> = dts.iter().map(|dt| reference_graded(method, dt)).collect();
        let e: Vec<f64> = outs.iter().map(|o| o.stat("energy_error")).collect();
        for (dt, o) in dts.iter().zip(&outs) {
            eprintln!(
                "{method} dt {dt}: {} steps ({} extra, {} discarded), {} landings, {:.3} s",
                o.stat("steps"),
                o.stat("extra_steps"),
                o.stat("discarded_steps"),
                o.stat("landings"),
                o.stat("wall_seconds")
            );
        }
        assert_order(&format!("{method} reference energy"), &e, min);
        let tr = outs.last().unwrap().stat("transmitted_fraction");
        // splitting4 at dt 0.0025 (rust/tests/suite/convergence.rs): 0.3761032701...
        assert!(
            (tr - 0.376_103_27).abs() < 1e-8,
            "{method}: transmitted {tr}"
        );
    }
}

/// The response kernel exists at one uniform step only: the combination is
/// refused, naming the key.
#[test]
fn response_boundary_refuses_the_graded_methods() {
    let toml = edit(
        &reference_toml(),
        &[
            ("boundary", "representation", "\"response\""),
            ("boundary", "kernel", "\"modes\""),
            ("solver", "method", "\"graded4\""),
        ],
    );
    let err = granrs::Scene::from_toml_str(&toml)
        .and_then(|s| granrs::compile(&s).map(|_| ()))
        .expect_err("refused");
    let text = err.to_string();
    eprintln!("{text}");
    assert!(text.contains("solver.method"), "{text}");
    assert!(text.contains("uniform step"), "{text}");
}

/// The membrane of `boundary_damping.rs` (16 x 16 modes, a dimer of 10)
/// with `chain` keys, to t = 20: every granule's final (u, v).
fn membrane_final(chain: &str, method: &str, dt: f64) -> Vec<f64> {
    let toml = format!(
        r#"
t_end = 20.0
{MEMBRANE_16}
[[chains]]
kind = "dimer"
granules = 10
mass_ratio = 0.5
{chain}
[solver]
method = "{method}"
dt = {dt}
[output]
every = 1000000000
granules = true
"#
    );
    let out = run(&toml);
    let (u, v) = (col(&out, "granules", "u"), col(&out, "granules", "v"));
    let mut x = u[u.len() - 10..].to_vec();
    x.extend_from_slice(&v[v.len() - 10..]);
    x
}

/// Drives, precompression and contact damping on the graded mesh: the
/// kicks take the drive at their own time (time drifted as a coordinate),
/// the mesh lands on the drive's kinks (a pulse's end, a table's points),
/// and a damped contact's kick is the exact flow of its Hunt-Crossley
/// force at fixed positions (`Damping::kick`), so the orders hold,
/// measured by self-convergence of the final state against graded6 at
/// dt = 0.01 (a kink stepped across, or a kick at a predicted speed,
/// would leave O(h^2)). The damped reference is checked against an
/// independent one: iterative (velocity Verlet) at dt = 1e-3 and 5e-4,
/// Richardson-extrapolated.
#[test]
fn drives_and_precompression_keep_the_graded_orders() {
    for (what, chain) in [
        ("pulse", "pulse = { amplitude = 0.5, duration = 3.0 }"),
        (
            "force table",
            "force_table = [[0.0, 0.0], [1.0, 0.5], [2.5, 0.2], [4.0, 0.0]]",
        ),
        ("precompression", "velocity = 1.0\nprecompression = 0.05"),
        (
            "restitution",
            "velocity = 1.0\nrestitution = 0.8\nrestitution_speed = 1.0\nboundary_restitution = 1.0",
        ),
    ] {
        let reference = membrane_final(chain, "graded6", 0.01);
        if what == "restitution" {
            let (a, b) = (
                membrane_final(chain, "iterative", 1e-3),
                membrane_final(chain, "iterative", 5e-4),
            );
            let off = reference
                .iter()
                .zip(a.iter().zip(&b))
                .fold(0.0f64, |m, (r, (a, b))| {
                    m.max((r - (b + (b - a) / 3.0)).abs())
                });
            println!("graded6 restitution against extrapolated iterative: {off:.2e}");
            assert!(off < 1e-8, "{off}");
        }
        for (method, dts, min) in [
            ("graded4", [0.16, 0.08, 0.04], 3.6),
            ("graded6", [0.16, 0.08, 0.04], 5.3),
        ] {
            let e: Vec<f64> = dts
                .iter()
                .map(|&dt| {
                    membrane_final(chain, method, dt)
                        .iter()
                        .zip(&reference)
                        .fold(0.0f64, |a, (p, q)| a.max((p - q).abs()))
                })
                .collect();
            assert_order(&format!("{method} {what} final state"), &e, min);
        }
    }
}

/// An overdamped contact law (restitution 0.1 quoted at speed 1e-3, the
/// chain struck at 1) on a wall, where the wall contact is damped too:
/// graded6 at dt 0.01 agrees with an independent scheme, iterative
/// Richardson-extrapolated from dt 1e-3 and 5e-4 (measured 1.6e-10; the
/// iterative runs themselves are 6.3e-8 and 1.6e-8 from it), although 9
/// of its kicks start with a contact the law clips to zero (counted with a
/// print in `Damping::kick`). The kick's pieces changed this run by
/// rounding only.
#[test]
fn graded6_takes_an_overdamped_contact_law() {
    let scene = |method: &str, dt: f64| {
        format!(
            r#"
t_end = 30.0
[boundary]
kind = "wall"
[[chains]]
kind = "dimer"
granules = 8
mass_ratio = 0.5
velocity = 1.0
restitution = 0.1
restitution_speed = 1e-3
[solver]
method = "{method}"
dt = {dt}
[output]
every = 100
"#
        )
    };
    let reflected = |method: &str, dt: f64| run(&scene(method, dt)).stat("reflected_fraction");
    let (a, b) = (reflected("iterative", 1e-3), reflected("iterative", 5e-4));
    let extrapolated = b + (b - a) / 3.0;
    let graded = reflected("graded6", 0.01);
    println!("graded6 {graded:.13} against extrapolated iterative {extrapolated:.13}");
    assert!(graded.is_finite() && (graded - extrapolated).abs() < 1e-9);
}

/// A small membrane (4 x 4 modes) for the dissipating boundary contact;
/// `extra` boundary keys.
fn small_membrane(extra: &str) -> String {
    format!(
        "[boundary]\nkind = \"membrane\"\nsize = [40.0, 40.0]\ndensity = 0.1\ntension = 0.1\nmodes = [4, 4]\npatch_radius = 2.0\n{extra}"
    )
}

/// One granule struck at 1 onto the membrane, its contact the only one
/// (restitution 0.8 at speed 1): every error is the boundary law's.
const BEAD: &str = r#"[[chains]]
kind = "homogeneous"
granules = 1
velocity = 1.0
restitution = 0.8
restitution_speed = 1.0"#;

/// Two chains on one membrane, coupled through its modes: a dimer of 2
/// (restitution 0.8 at both contacts) and a bead whose boundary contact
/// alone dissipates (0.6).
const TWO_ON_ONE: &str = r#"[[chains]]
kind = "dimer"
granules = 2
mass_ratio = 0.5
velocity = 1.0
restitution = 0.8
restitution_speed = 1.0
at = [15.0, 20.0]
[[chains]]
kind = "homogeneous"
granules = 1
velocity = 0.7
boundary_restitution = 0.6
restitution_speed = 1.0
at = [24.0, 22.0]"#;

/// To t = 12 (the contacts open again by t ~ 8): every granule's final
/// (u, v) and each chain's boundary displacement and velocity at its
/// contact, and the run's energy balance error.
fn boundary_law_final(boundary: &str, chains: &str, method: &str, dt: f64) -> (Vec<f64>, f64) {
    let toml = format!(
        "t_end = 12.0\n{boundary}\n{chains}\n[solver]\nmethod = \"{method}\"\ndt = {dt}\n[output]\nevery = 1000000000\ngranules = true\ninterface = true\n"
    );
    let out = run(&toml);
    let (n, nc) = if chains.contains("at = ") {
        (3, 2)
    } else {
        (1, 1)
    };
    let mut x = Vec::new();
    for (table, c, k) in [
        ("granules", "u", n),
        ("granules", "v", n),
        ("interface", "w_contact", nc),
        ("interface", "w_velocity", nc),
    ] {
        let v = col(&out, table, c);
        x.extend_from_slice(&v[v.len() - k..]);
    }
    assert!(out.stat("e_dissipated_end") > 0.05 * out.stat("e_in"));
    (x, out.stat("energy_error"))
}

/// A chain's dissipating contact with a flexible boundary on the graded
/// mesh: the exact kick carries the boundary's contact velocity as one
/// more velocity per chain (W' = P F, P = sum phi_i phi_j / M), and the
/// modes take the impulse it passes (`Damping::kick`), so the orders hold,
/// measured by self-convergence of the final state against the same
/// method at dt = 0.005 (graded4 3.79, 3.95 and 3.97, 4.06; graded6 5.90,
/// 5.92 and 6.05, 6.00, bead and two chains), where a kick that left the
/// boundary out ran at order 1. The references agree with iterative at dt
/// 1e-3 and 5e-4, Richardson-extrapolated (1.2e-10 and 4.3e-10). The
/// energy balance is the trapezoid sum's, second order (1.9e-3 at dt 0.16
/// to 1.2e-4 at 0.04, the bead). The scenes run on a plate and a string
/// too.
#[test]
fn a_dissipating_boundary_contact_keeps_the_graded_orders() {
    let damped = small_membrane("damping_ratio = 0.05");
    let membrane = small_membrane("");
    for (what, boundary, chains) in [
        ("bead", membrane.as_str(), BEAD),
        ("two chains, damped membrane", damped.as_str(), TWO_ON_ONE),
    ] {
        for (method, min) in [("graded4", 3.6), ("graded6", 5.5)] {
            let (reference, _) = boundary_law_final(boundary, chains, method, 0.005);
            let mut e = Vec::new();
            let mut balance = Vec::new();
            for dt in [0.16, 0.08, 0.04] {
                let (x, b) = boundary_law_final(boundary, chains, method, dt);
                e.push(
                    x.iter()
                        .zip(&reference)
                        .fold(0.0f64, |a, (p, q)| a.max((p - q).abs())),
                );
                balance.push(b);
            }
            eprintln!(
                "{method} {what}: energy balance errors {:?}",
                balance
                    .iter()
                    .map(|b| format!("{b:.2e}"))
                    .collect::<Vec<_>>()
            );
            assert!(balance.iter().all(|&b| b < 3e-3), "{balance:?}");
            assert!(balance[2] < balance[0] / 10.0, "{balance:?}");
            assert_order(&format!("{method} {what} final state"), &e, min);
            if method == "graded6" {
                let (a, b) = (
                    boundary_law_final(boundary, chains, "iterative", 1e-3).0,
                    boundary_law_final(boundary, chains, "iterative", 5e-4).0,
                );
                let off = reference
                    .iter()
                    .zip(a.iter().zip(&b))
                    .fold(0.0f64, |m, (r, (a, b))| {
                        m.max((r - (b + (b - a) / 3.0)).abs())
                    });
                eprintln!("graded6 {what} against extrapolated iterative: {off:.2e}");
                assert!(off < 1e-8, "{off}");
            }
        }
    }
    let plate = "[boundary]\nkind = \"plate\"\nsize = [40.0, 40.0]\ndensity = 0.05\nbending_stiffness = 1.0\nmodes = [4, 4]\nload = \"disk\"\npatch_radius = 0.5";
    let string = "[boundary]\nkind = \"string\"\nsize = [40.0]\ndensity = 0.2\ntension = 1.0\nmodes = [16]\nload = \"point\"";
    let one_d = TWO_ON_ONE
        .replace("at = [15.0, 20.0]", "at = [15.0]")
        .replace("at = [24.0, 22.0]", "at = [24.0]");
    for (boundary, two) in [(plate, TWO_ON_ONE), (string, one_d.as_str())] {
        for chains in [BEAD, two] {
            for method in ["graded4", "graded6"] {
                let toml = format!(
                    "t_end = 12.0\n{boundary}\n{chains}\n[solver]\nmethod = \"{method}\"\ndt = 0.04\n"
                );
                let out = run(&toml);
                assert!(out.stat("e_dissipated_end") > 0.0, "{method} {boundary}");
            }
        }
    }
}
