//! `adaptive` on the graded event mesh (docs/numerics.md): its achieved
//! error follows its tolerance with slope ~1, against exact answers.

mod common;
use common::*;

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
    format!(
        r#"
units = "scaled"
t_end = {t_end}
[boundary]
kind = "free"
[[chains]]
kind = "dimer"
granules = 20
mass_ratio = 0.5
first = "heavy"
heavy_mass = 1.0
stiffness = 1.0
velocity = 1.0
[solver]
method = "adaptive"
tolerance = {tol:e}
[output]
every = 1
granules = false
"#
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

#[test]
fn measure() {
    let tols = [1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11, 1e-12];
    let mut pe = Vec::new();
    for &t in &tols {
        let (e, n) = pair_error(t);
        eprintln!("pair tol {t:e}: phase error {e:.3e} steps {n}");
        pe.push(e);
    }
    eprintln!("pair slope {:.3}", slope(&tols, &pe));
    let mut de = Vec::new();
    for &t in &tols {
        let out = run(&dimer_toml(t, 40.0));
        eprintln!(
            "dimer tol {t:e}: energy error {:.3e} steps {} rejected {} landings {}",
            out.stat("energy_error"),
            out.stat("steps"),
            out.stat("rejected_steps"),
            out.stat("landings")
        );
        de.push(out.stat("energy_error"));
    }
    eprintln!("dimer slope {:.3}", slope(&tols, &de));
}
