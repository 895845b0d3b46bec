//! The modal schemes' stored pair is energy-normalised (x = sqrt(M) w q,
//! y = sqrt(M) v; docs/numerics.md, One pass per step). Two checks that do
//! not depend on stored values:
//!   - a pass for several chains (per-mode coefficients with phi = 1, one
//!     phi a chain) gives what the single-chain pass (phi folded in) gives
//!     when the other chains never touch the boundary;
//!   - a pair exported to the physical one and imported again continues the
//!     run as before (checkpoints, the adaptive controller's levels).

use granrs::boundary::ModalSet;
use granrs::model::BoundaryModel;
use granrs::scheme::Scheme;
use granrs::state::ModalState;
use granrs::State;

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-300)
}

/// A damped or undamped membrane struck at (20, 20); `idle`: a second chain
/// at rest 10 length units off the boundary, which never reaches it.
fn membrane(method: &str, damping: &str, idle: bool) -> String {
    let second = if idle {
        "[[chains]]\nkind = \"homogeneous\"\ngranules = 2\nheavy_mass = 1.0\nstiffness = 1.0\n\
         boundary_stiffness = 1.0\nboundary_gap = 10.0\nat = [13.0, 26.0]\nvelocity = 0.0\n"
    } else {
        ""
    };
    format!(
        "units = \"scaled\"\nt_end = 30.0\n[boundary]\nkind = \"membrane\"\nsize = [40.0, 40.0]\n\
         density = 0.1\ntension = 0.1\nfoundation = 0.001\nmodes = [24, 24]\npatch_radius = 2.0\n\
         merge_degenerate = false\n{damping}\n\
         [[chains]]\nkind = \"dimer\"\ngranules = 10\nmass_ratio = 0.5\nvelocity = 1.0\nat = [20.0, 20.0]\n\
         {second}[solver]\nmethod = \"{method}\"\ndt = 0.01\n[output]\nevery = 100\n"
    )
}

#[test]
fn the_multi_chain_pass_equals_the_single_chain_pass() {
    for method in ["iterative", "splitting", "splitting4"] {
        for damping in ["", "damping_ratio = 0.05"] {
            if method == "splitting4" && !damping.is_empty() {
                continue; // refused: a backward stage
            }
            let one = super::common::run(&membrane(method, damping, false));
            let two = super::common::run(&membrane(method, damping, true));
            // the idle chain keeps more modes (those only it excites); they
            // stay at rest, so only the order of the sums differs
            assert!(two.stat("modes") > one.stat("modes"));
            for key in [
                "e_boundary_end",
                "boundary_work",
                "e_chains_end",
                "e_dissipated_end",
            ] {
                let (a, b) = (two.stat(key), one.stat(key));
                if b == 0.0 {
                    assert_eq!(a, 0.0, "{method} {damping}: {key}");
                    continue;
                }
                assert!(
                    rel(a, b) <= 1e-12,
                    "{method} {damping}: {key} {a:e} vs {b:e}"
                );
            }
            assert!(one.stat("e_boundary_end") > 1e-3, "{method}: never struck");
        }
    }
}

#[test]
fn an_exported_pair_imported_again_continues_the_run() {
    for method in ["iterative", "splitting", "splitting4"] {
        for damping in ["", "damping_ratio = 0.05"] {
            if method == "splitting4" && !damping.is_empty() {
                continue;
            }
            let (model, solver) =
                granrs::compile(&super::common::scene(&membrane(method, damping, false))).unwrap();
            let n = match &model.boundary {
                BoundaryModel::Modal(set) => ModalSet::len(set),
                _ => unreachable!("a membrane of modes"),
            };
            let mut s = State::new(&model);
            let mut a = Scheme::new(&model, &solver, solver.method, solver.dt).unwrap();
            a.init(&model, &mut s);
            // into the first impact (the pulse reaches the membrane at t ~ 5)
            for _ in 0..1200 {
                a.step(&model, &mut s).unwrap();
            }
            assert!(s.e_boundary > 1e-4, "{method}: the boundary has not moved");
            let mut pair = ModalState::zeros(n);
            a.export(&model, &s, &mut pair);
            let mut b = Scheme::new(&model, &solver, solver.method, solver.dt).unwrap();
            b.import(&model, &s, &pair);
            let mut s2 = s.clone();
            for _ in 0..500 {
                a.step(&model, &mut s).unwrap();
                b.step(&model, &mut s2).unwrap();
            }
            let last = model.chains[0].last();
            for (what, x, y) in [
                ("e_boundary", s2.e_boundary, s.e_boundary),
                ("w_c", s2.w_c[0], s.w_c[0]),
                ("wdot_c", s2.wdot_c[0], s.wdot_c[0]),
                ("u_last", s2.u[last], s.u[last]),
            ] {
                assert!(
                    rel(x, y) <= 1e-11,
                    "{method} {damping}: {what} {x:e} vs {y:e}"
                );
            }
        }
    }
}
