//! Physics checks of the core, each against an analytic value, a
//! conservation law or a limit.

use super::common::*;

use granrs::contact::HERTZ_DURATION;

/// Two equal spheres, free ends: the Hertz impact lasts
/// t_c = 2.9433 d_max / v with d_max = (5 mu v^2 / (4 k))^(2/5), and the
/// velocities are exchanged (Johnson, Contact Mechanics, section 11.4).
#[test]
fn hertz_contact_duration_and_velocity_exchange() {
    let dt = 2e-5;
    let out = run(&free_pair_toml(dt, 4.0));
    let g = out.table("granules").unwrap();
    let (t, u, v) = (
        g.f64("t").unwrap(),
        g.f64("u").unwrap(),
        g.f64("v").unwrap(),
    );
    // long format: rows alternate granule 0, granule 1
    let rows = t.len() / 2;
    let d = |r: usize| u[2 * r] - u[2 * r + 1];
    let end = (1..rows)
        .find(|&r| d(r - 1) > 0.0 && d(r) <= 0.0)
        .expect("contact ends");
    // linear interpolation of the zero crossing (d is linear there: dd/dt = -v)
    let (t0, t1, d0, d1) = (t[2 * (end - 1)], t[2 * end], d(end - 1), d(end));
    let t_sep = t0 + (t1 - t0) * d0 / (d0 - d1);
    let (mu, vi, k): (f64, f64, f64) = (0.5, 1.0, 1.0);
    let d_max = (5.0 * mu * vi * vi / (4.0 * k)).powf(0.4);
    let t_c = HERTZ_DURATION * d_max / vi;
    eprintln!(
        "Hertz: t_sep {t_sep:.8} vs {t_c:.8} (rel {:.2e}); v = {:.2e}, {:.2e}",
        (t_sep - t_c) / t_c,
        v[2 * (rows - 1)],
        v[2 * (rows - 1) + 1] - 1.0
    );
    assert!(
        ((t_sep - t_c) / t_c).abs() < 1e-4,
        "t_sep {t_sep} vs Hertz {t_c}"
    );
    let last = rows - 1;
    assert!(
        v[2 * last].abs() < 1e-8,
        "struck granule keeps {}",
        v[2 * last]
    );
    assert!(
        (v[2 * last + 1] - 1.0).abs() < 1e-8,
        "second granule leaves at {}",
        v[2 * last + 1]
    );
}

fn reference_at(method: &str, dt: f64) -> granrs::solve::Output {
    let t = reference_toml();
    run(&edit(
        &t,
        &[
            ("solver", "method", &format!("\"{method}\"")),
            ("solver", "dt", &dt.to_string()),
            ("output", "granules", "false"),
        ],
    ))
}

/// Second order: the energy error falls ~4x per halving of dt, for both
/// schemes; at dt = 0.0025 the maximum error is below 1e-6.
#[test]
fn reference_energy_error_is_second_order() {
    for method in ["iterative", "splitting"] {
        let e: Vec<f64> = [0.01, 0.005, 0.0025]
            .iter()
            .map(|&dt| reference_at(method, dt).stat("energy_error"))
            .collect();
        eprintln!("{method}: energy_error at dt 0.01, 0.005, 0.0025 = {e:?}");
        for w in e.windows(2) {
            let ratio = w[0] / w[1];
            assert!(
                (3.5..4.5).contains(&ratio),
                "{method}: ratio {ratio} ({e:?})"
            );
        }
        assert!(
            e[2] < 1e-6,
            "{method}: max energy error {} at dt = 0.0025",
            e[2]
        );
    }
}

/// The interface flux identity: int F_b dw_c/dt dt equals the boundary energy,
/// to the scheme's (second-order) error.
#[test]
fn interface_flux_equals_boundary_energy() {
    let a = reference_at("iterative", 0.01);
    let b = reference_at("iterative", 0.005);
    let (fa, fb) = (a.stat("flux_error"), b.stat("flux_error"));
    eprintln!("flux error iterative dt 0.01: {fa:.3e}, 0.005: {fb:.3e}");
    assert!(fa < 1e-5 && fb < fa / 3.0, "flux errors {fa} {fb}");
    assert!(a.stat("e_boundary_end") > 0.1 * a.stat("e_in"));
    // splitting: the trapezoid of P is its discrete work exactly
    let s = reference_at("splitting", 0.01);
    assert!(s.stat("flux_error") < 1e-10, "{}", s.stat("flux_error"));
}

/// Symplectic splitting: over a run ten times the reference length the
/// energy error stays bounded by its early peak instead of drifting.
#[test]
fn splitting_energy_error_does_not_drift() {
    let t = edit(
        &reference_toml(),
        &[
            ("", "t_end", "1500.0"),
            ("solver", "method", "\"splitting\""),
            ("output", "granules", "false"),
            ("output", "interface", "false"),
        ],
    );
    let out = run(&t);
    let (time, total) = (col(&out, "energy", "t"), col(&out, "energy", "total"));
    let e0 = out.stat("e_in");
    let max_in = |a: f64, b: f64| {
        time.iter()
            .zip(total)
            .filter(|(t, _)| **t >= a && **t <= b)
            .map(|(_, e)| ((e - e0) / e0).abs())
            .fold(0.0, f64::max)
    };
    let early = max_in(0.0, 150.0);
    let late = max_in(750.0, 1500.0);
    eprintln!("splitting over t = 1500: early max {early:.3e}, late max {late:.3e}");
    assert!(
        early > 0.0 && late <= early,
        "early {early:e} late {late:e}"
    );
}

/// A rigid wall returns all the energy to the chain.
#[test]
fn wall_returns_all_energy() {
    let t = edit(
        &on_wall(&reference_toml()),
        &[("output", "granules", "false")],
    );
    let out = run(&t);
    assert_eq!(out.stat("modes"), 0.0);
    assert!(
        (out.stat("reflected_fraction") - 1.0).abs() < 1e-4,
        "{}",
        out.stat("reflected_fraction")
    );
    assert_eq!(out.stat("transmitted_fraction"), 0.0);
}

/// A very stiff foundation makes the membrane rigid: transmission falls
/// towards zero and the chain's final state approaches the wall's.
#[test]
fn stiff_foundation_approaches_the_wall() {
    let wall = run(&edit(&on_wall(&reference_toml()), &[("", "t_end", "60.0")]));
    let mut last_transmitted = f64::INFINITY;
    let mut last_gap = f64::INFINITY;
    for kf in ["1.0", "100.0", "10000.0"] {
        let out = run(&edit(
            &reference_toml(),
            &[
                ("boundary", "foundation", kf),
                ("boundary", "modes", "[32, 32]"),
                ("", "t_end", "60.0"),
            ],
        ));
        let tr = out.stat("transmitted_fraction");
        let v = col(&out, "granules", "v");
        let vw = col(&wall, "granules", "v");
        let n = 20;
        let gap = v[v.len() - n..]
            .iter()
            .zip(&vw[vw.len() - n..])
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        eprintln!("k_f = {kf}: transmitted {tr:.3e}, max |v - v_wall| = {gap:.3e}");
        assert!(
            tr < last_transmitted,
            "transmission must fall with k_f: {tr} after {last_transmitted}"
        );
        assert!(
            gap < last_gap,
            "final velocities must approach the wall's: {gap} after {last_gap}"
        );
        last_transmitted = tr;
        last_gap = gap;
    }
    assert!(
        last_transmitted < 1e-3,
        "k_f = 1e4 still transmits {last_transmitted}"
    );
    assert!(
        last_gap < 1e-2,
        "k_f = 1e4 final velocities differ from the wall's by {last_gap}"
    );
}

/// String, point load, no foundation: by d'Alembert the contact point moves
/// as w(t) = (1/(2 rho c)) [J(t) - J(t - 2 a/c) - J(t - 2 b/c)] until the
/// second reflections, J = the impulse delivered so far and a, b the
/// distances to the two fixed ends. The echo from the near end arrives at
/// 2 a / c.
#[test]
fn string_shows_dalembert_echo() {
    let toml = r#"
units = "scaled"
t_end = 80.0
[boundary]
kind = "string"
size = [100.0]
density = 1.0
tension = 1.0
modes = [4000]
load = "point"
[[chains]]
kind = "homogeneous"
granules = 1
heavy_mass = 1.0
boundary_stiffness = 1.0
at = [30.0]
velocity = 1.0
[solver]
dt = 0.005
[output]
every = 1
"#;
    for method in ["iterative", "splitting"] {
        let out = run(&toml.replace("dt = 0.005", &format!("dt = 0.005\nmethod = \"{method}\"")));
        let t = col(&out, "interface", "t");
        let f = col(&out, "interface", "force");
        let w = col(&out, "interface", "w_contact");
        let (rho, c, a, b) = (1.0, 1.0, 30.0, 70.0);
        let dt = t[1] - t[0];
        // cumulative impulse by the trapezoid rule
        let mut j = vec![0.0; t.len()];
        for i in 1..t.len() {
            j[i] = j[i - 1] + 0.5 * dt * (f[i] + f[i - 1]);
        }
        let j_at = |s: f64| {
            if s <= 0.0 {
                0.0
            } else {
                j[((s / dt).round() as usize).min(j.len() - 1)]
            }
        };
        let j_total = j[j.len() - 1];
        let mut worst = 0.0f64;
        for i in 0..t.len() {
            if t[i] > 2.0 * b / c {
                break;
            }
            let pred = (j_at(t[i]) - j_at(t[i] - 2.0 * a / c) - j_at(t[i] - 2.0 * b / c))
                / (2.0 * rho * c);
            worst = worst.max((w[i] - pred).abs());
        }
        let plateau = j_total / (2.0 * rho * c);
        eprintln!("string {method}: d'Alembert max mismatch {worst:.3e}, plateau {plateau:.4e}");
        assert!(
            worst < 0.005 * plateau,
            "{method}: d'Alembert mismatch {worst} vs plateau {plateau}"
        );
        // the echo: flat before 2a/c, falling after
        let at = |s: f64| w[(s / dt).round() as usize];
        assert!((at(55.0) - plateau).abs() < 0.02 * plateau);
        assert!(
            at(2.0 * a / c + 10.0) < 0.5 * plateau,
            "{method}: no echo after 2a/c"
        );
    }
}

/// An impulse on the membrane agrees with the exact modal solution
/// w_c(t) = J sum_k phi_k^2 sin(w_k (t - t0)) / (M_k w_k): a light, stiff
/// granule bounces off in a time much shorter than any modal period.
#[test]
fn membrane_impulse_matches_modal_solution() {
    let toml = r#"
units = "scaled"
t_end = 40.0
[boundary]
kind = "membrane"
size = [20.0, 16.0]
density = 0.5
tension = 2.0
foundation = 0.3
modes = [12, 12]
load = "disk"
patch_radius = 0.5
[[chains]]
kind = "homogeneous"
granules = 1
heavy_mass = 1e-3
boundary_stiffness = 1e4
at = [7.0, 9.0]
velocity = 1.0
[solver]
dt = 1e-4
[output]
every = 10
"#;
    let (lx, ly, rho, tension, kf, a, x0, y0) =
        (20.0f64, 16.0f64, 0.5, 2.0, 0.3, 0.5, 7.0f64, 9.0f64);
    for method in ["iterative", "splitting"] {
        let out = run(&toml.replace("dt = 1e-4", &format!("dt = 1e-4\nmethod = \"{method}\"")));
        let t = col(&out, "interface", "t");
        let f = col(&out, "interface", "force");
        let w = col(&out, "interface", "w_contact");
        let v = col(&out, "interface", "last_velocity");
        let j = 1e-3 * (1.0 - v[v.len() - 1]); // momentum given to the membrane
        let fsum: f64 = f.iter().sum();
        let t0 = t.iter().zip(f).map(|(t, f)| t * f).sum::<f64>() / fsum; // force centroid
        let m_modal = rho * lx * ly / 4.0;
        let mut modes = Vec::new();
        for m in 1..=12 {
            for n in 1..=12 {
                let (kx, ky) = (
                    m as f64 * std::f64::consts::PI / lx,
                    n as f64 * std::f64::consts::PI / ly,
                );
                let kappa = (kx * kx + ky * ky).sqrt();
                let w2 = (tension * kappa * kappa + kf) / rho;
                let z = kappa * a;
                let phi = (kx * x0).sin() * (ky * y0).sin() * 2.0 * libm::j1(z) / z;
                modes.push((w2.sqrt(), phi));
            }
        }
        let exact = |s: f64| {
            modes
                .iter()
                .map(|(wk, p)| j * p * p * (wk * (s - t0)).sin() / (m_modal * wk))
                .sum::<f64>()
        };
        let scale = (0..t.len())
            .filter(|&i| t[i] > 1.0)
            .map(|i| exact(t[i]).abs())
            .fold(0.0, f64::max);
        let worst = (0..t.len())
            .filter(|&i| t[i] > 1.0)
            .map(|i| (w[i] - exact(t[i])).abs())
            .fold(0.0, f64::max);
        eprintln!("membrane impulse {method}: max mismatch {worst:.3e} of {scale:.3e}");
        assert!(
            worst < 1e-4 * scale,
            "{method}: modal solution mismatch {worst:e} (scale {scale:e})"
        );
    }
}

/// A centred contact keeps only odd-odd modes, and gives the same result as
/// the full rectangle of modes.
#[test]
fn centred_contact_keeps_odd_odd_modes_only() {
    let base = edit(
        &reference_toml(),
        &[
            ("boundary", "modes", "[24, 24]"),
            ("", "t_end", "40.0"),
            ("boundary", "merge_degenerate", "false"),
        ],
    );
    let kept = run(&base);
    let full = run(&edit(&base, &[("boundary", "drop_unexcited", "false")]));
    assert_eq!(kept.stat("modes"), 144.0);
    assert_eq!(full.stat("modes"), 576.0);
    for k in ["transmitted_fraction", "reflected_fraction", "energy_error"] {
        let (a, b) = (kept.stat(k), full.stat(k));
        assert!(
            (a - b).abs() <= 1e-12 * a.abs().max(1e-300) + 1e-15,
            "{k}: {a} vs {b}"
        );
    }
}

/// Several chains on one membrane: two identical, equally excited chains at
/// mirror-image points receive identical histories (symmetry), and both
/// schemes' multi-chain passes agree on the energy partition.
#[test]
fn two_chains_symmetric_and_schemes_agree() {
    let two = |method: &str, v1: &str, x1: &str| {
        let t = edit(
            &reference_toml(),
            &[
                ("boundary", "modes", "[48, 48]"),
                ("", "t_end", "80.0"),
                ("solver", "method", &format!("\"{method}\"")),
                ("output", "granules", "false"),
                ("chains", "at", "[70.0, 100.0]"),
            ],
        );
        let second = t
            .split("[[chains]]")
            .nth(1)
            .unwrap()
            .split("[solver]")
            .next()
            .unwrap()
            .replace("at = [70.0, 100.0]", &format!("at = [{x1}, 100.0]"))
            .replace("velocity = 1.0", &format!("velocity = {v1}"));
        run(&t.replace("[solver]", &format!("[[chains]]{second}[solver]")))
    };
    let sym = two("iterative", "1.0", "130.0");
    let per: Vec<f64> = sym.stats["e_chain_end_per_chain"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert!(
        (per[0] - per[1]).abs() < 1e-12 * per[0],
        "mirror chains differ: {per:?}"
    );
    let (a, b) = (
        two("iterative", "0.0", "150.0"),
        two("splitting", "0.0", "150.0"),
    );
    let d = (a.stat("transmitted_fraction") - b.stat("transmitted_fraction")).abs();
    eprintln!(
        "two chains: transmitted iterative {} splitting {}",
        a.stat("transmitted_fraction"),
        b.stat("transmitted_fraction")
    );
    assert!(d < 1e-4, "schemes disagree by {d}");
    assert!(a.stat("energy_error") < 1e-4 && b.stat("energy_error") < 1e-4);
}

/// Modes of equal frequency and parallel participation are merged when no
/// field is recorded (a centred square membrane: every pair with equal
/// m^2 + n^2); contact-point results and energies are unchanged.
#[test]
fn degenerate_modes_merge_without_changing_results() {
    let base = edit(
        &reference_toml(),
        &[("boundary", "modes", "[48, 48]"), ("", "t_end", "60.0")],
    );
    let merged = run(&base);
    let all = run(&edit(&base, &[("boundary", "merge_degenerate", "false")]));
    eprintln!(
        "merged: {} modes ({} folded) vs {}",
        merged.stat("modes"),
        merged.stat("modes_merged"),
        all.stat("modes")
    );
    assert_eq!(all.stat("modes"), 576.0);
    assert_eq!(merged.stat("modes") + merged.stat("modes_merged"), 576.0);
    assert!(merged.stat("modes") < 300.0);
    for k in ["transmitted_fraction", "reflected_fraction", "energy_error"] {
        let (a, b) = (merged.stat(k), all.stat(k));
        assert!(
            (a - b).abs() <= 1e-10 * b.abs().max(1e-12),
            "{k}: merged {a} vs all {b}"
        );
    }
    // the flux error is a difference of two O(1) numbers: compare absolutely
    assert!((merged.stat("flux_error") - all.stat("flux_error")).abs() < 1e-14);
    let (wa, wb) = (
        col(&merged, "interface", "w_contact"),
        col(&all, "interface", "w_contact"),
    );
    let worst = wa
        .iter()
        .zip(wb)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max);
    assert!(worst < 1e-12, "w_contact differs by {worst:e}");
    // a recorded field keeps every mode (their shapes differ)
    let (field, _) = granrs::compile(&scene(&edit(&base, &[("output", "field", "true")]))).unwrap();
    assert_eq!(field.modes(), 576);
    // an off-centre contact on a rectangle of incommensurate sides has no
    // degeneracy to fold ((Lx/Ly)^2 = pi; rational squared ratios, e.g.
    // 200 x 170 or 200 x 200/sqrt(2), have equal frequencies that fold)
    let plain = edit(
        &base,
        &[
            ("boundary", "size", "[200.0, 112.83791670955126]"),
            ("chains", "at", "[83.0, 51.0]"),
        ],
    );
    let (m, _) = granrs::compile(&scene(&plain)).unwrap();
    assert_eq!(m.modes_merged(), 0);
}
