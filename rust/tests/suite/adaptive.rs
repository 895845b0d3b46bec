//! `adaptive` on the graded event mesh (docs/numerics.md): its achieved
//! error follows its tolerance with slope ~1, against exact answers.

use super::common::*;

use granrs::contact::HERTZ_DURATION;

/// Two equal spheres (m = k = v = 1): t_c = 2.9432752 d_max / v with
/// d_max = (5 mu v^2 / (4 k))^(2/5), mu = 1/2 (Johnson, Contact Mechanics,
/// 1985, section 11.4).
fn pair_contact_time() -> f64 {
    let d_max = (5.0 * 0.5 / 4.0f64).powf(0.4);
    HERTZ_DURATION * d_max
}

/// Phase error of the struck granule of two equal spheres on free ends,
/// run to 1.5 t_c by `adaptive` at `tol`: the centre of mass moves at v/2
/// and the velocities are exchanged at t_c, so the struck granule ends at
/// rest exactly at v t_c / 2.
fn pair_error(tol: f64) -> (f64, f64) {
    let tc = pair_contact_time();
    let toml = edit(
        &free_pair_toml(tc / 10.0, 1.5 * tc),
        &[
            ("solver", "method", "\"adaptive\""),
            ("solver", "tolerance", &format!("{tol:e}")),
            ("output", "every", "1000000000"),
        ],
    )
    .replace(&format!("dt = {}\n", tc / 10.0), "");
    let out = run(&toml);
    let u = col(&out, "granules", "u");
    let last = u.len() - 2;
    ((u[last] - 0.5 * tc).abs(), out.stat("steps"))
}

fn dimer_toml(tol: f64, t_end: f64) -> String {
    super::common::dimer20_toml(
        "free",
        &format!("method = \"adaptive\"\ntolerance = {tol:e}"),
        t_end,
    )
}

/// Least-squares slope of log(y) on log(x).
fn slope(x: &[f64], y: &[f64]) -> f64 {
    let lx: Vec<f64> = x.iter().map(|v| v.ln()).collect();
    let ly: Vec<f64> = y.iter().map(|v| v.ln()).collect();
    let n = lx.len() as f64;
    let (mx, my) = (lx.iter().sum::<f64>() / n, ly.iter().sum::<f64>() / n);
    let sxy: f64 = lx.iter().zip(&ly).map(|(a, b)| (a - mx) * (b - my)).sum();
    let sxx: f64 = lx.iter().map(|a| (a - mx) * (a - mx)).sum();
    sxy / sxx
}

const TOLERANCES: [f64; 5] = [1e-8, 1e-9, 1e-10, 1e-11, 1e-12];

fn assert_slope(what: &str, errors: &[f64]) {
    let p = slope(&TOLERANCES, errors);
    eprintln!(
        "{what}: errors {:?} at tolerances {TOLERANCES:?}, slope {p:.3}",
        errors
            .iter()
            .map(|e| format!("{e:.3e}"))
            .collect::<Vec<_>>()
    );
    // an error per step would give p / (p + 1) = 0.86 for order 6
    assert!((0.9..=1.25).contains(&p), "{what}: slope {p}");
    // an error per unit step: the global error stays below the tolerance
    for (e, t) in errors.iter().zip(TOLERANCES) {
        assert!(*e < t, "{what}: error {e:e} at tolerance {t:e}");
    }
}

/// The phase error of two spheres - a global error, known exactly - follows
/// the tolerance with slope ~1 over four decades (measured 1.07: 2.5e-10 at
/// 1e-8 to 1.2e-14 at 1e-12). Step doubling on splitting4, the controller
/// before the graded mesh, followed it with slope 0.7-0.86
/// (docs/accuracy.md, section 1).
#[test]
fn two_spheres_phase_error_follows_the_tolerance() {
    let errors: Vec<f64> = TOLERANCES.iter().map(|&t| pair_error(t).0).collect();
    assert_slope("two spheres, phase", &errors);
    // a tighter tolerance takes more steps, as tol^(-1/6) for order 6
    let (coarse, fine) = (pair_error(1e-8).1, pair_error(1e-12).1);
    assert!(fine > 2.0 * coarse, "{coarse} -> {fine} steps");
}

/// The largest energy error of a dimer of 20 on free ends (~100 onsets and
/// releases to t = 40, every one landed on) follows the tolerance with
/// slope ~1 (measured 1.15: 7.5e-10 at 1e-8 to 1.7e-14 at 1e-12).
#[test]
fn dimer_energy_error_follows_the_tolerance() {
    let errors: Vec<f64> = TOLERANCES
        .iter()
        .map(|&t| {
            let out = run(&dimer_toml(t, 40.0));
            assert!(out.stat("landings") > 50.0, "events landed on");
            assert_eq!(out.stats["adaptive_base"], "graded6");
            out.stat("energy_error")
        })
        .collect();
    assert_slope("dimer N = 20, energy", &errors);
}

/// Scenes the graded mesh does not take - contact damping, a drive - keep
/// the splitting4 controller (their physics unchanged); a wall-bounded run
/// on the graded one ends exactly at t_end.
#[test]
fn damped_and_driven_scenes_keep_the_splitting4_controller() {
    let base = dimer_toml(1e-8, 20.0);
    for extra in [
        "restitution = 0.8\nrestitution_speed = 1.0\n",
        "pulse = { amplitude = 0.1, duration = 2.0 }\n",
    ] {
        let toml = base.replace("velocity = 1.0\n", &format!("velocity = 1.0\n{extra}"));
        let out = run(&toml);
        assert_eq!(out.stats["adaptive_base"], "splitting4", "{extra}");
        assert_eq!(out.stat("t_end"), 20.0);
    }
    let wall = base.replace("kind = \"free\"", "kind = \"wall\"").replace(
        "velocity = 1.0\n",
        "velocity = 1.0\nboundary_stiffness = 1.0\n",
    );
    let out = run(&wall);
    assert_eq!(out.stats["adaptive_base"], "graded6");
    assert_eq!(out.stat("t_end"), 20.0);
    assert!(
        out.stat("energy_error") < 1e-8,
        "{}",
        out.stat("energy_error")
    );
}
