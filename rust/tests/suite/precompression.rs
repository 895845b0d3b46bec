//! Precompression on a flexible boundary (docs/model.md, Precompression):
//! the modes start at their static solution under the chains' forces and
//! the chains rest on the deflected boundary. Sources: the static
//! deflection of a taut string under point loads, w(x) = F x_< (L - x_>) /
//! (T L) (the string's Green's function), superposed for two loads; static
//! equilibrium (nothing moves without an impulse); the energy balance with
//! the static force's work, of second order in dt.

use super::common::*;

const L: f64 = 100.0;
const T: f64 = 1.0;

/// Chains on a string of length 100 (T = rho = 1, no foundation), point
/// loads; `chains` holds each chain's (position, F0, velocity).
fn on_string(
    chains: &[(f64, f64, f64)],
    method: &str,
    dt: f64,
    t_end: f64,
    modes: usize,
) -> String {
    let mut s = format!(
        r#"
t_end = {t_end}
[boundary]
kind = "string"
size = [{L}]
density = 1.0
tension = {T}
modes = [{modes}]
load = "point"
"#
    );
    for &(x, f0, v) in chains {
        s += &format!(
            r#"
[[chains]]
kind = "homogeneous"
granules = 6
heavy_mass = 1.0
stiffness = 1.0
at = [{x}]
precompression = {f0}
velocity = {v}
"#
        );
    }
    s += &format!(
        r#"
[solver]
method = "{method}"
dt = {dt}
[output]
every = 1
granules = true
interface = true
"#
    );
    s
}

/// The string's static deflection at x under a unit force at xi.
fn green(x: f64, xi: f64) -> f64 {
    let (a, b) = if x < xi { (x, xi) } else { (xi, x) };
    a * (L - b) / (T * L)
}

fn first_w(out: &granrs::Output, chain: i32) -> f64 {
    let tab = out.table("interface").unwrap();
    let w = tab.f64("w_contact").unwrap();
    let c = match tab.column("chain").unwrap() {
        granrs::record::ColumnData::I32(v) => v.clone(),
        _ => unreachable!(),
    };
    w[c.iter().position(|&x| x == chain).unwrap()]
}

fn max_abs(x: &[f64]) -> f64 {
    x.iter().fold(0.0f64, |a, v| a.max(v.abs()))
}

#[test]
/// One chain at x0 = 30 pressing with F0 = 0.1 and no impulse: the string
/// stands at F0 x0 (L - x0) / (T L) under it (the modal sum's tail, ~L^2 /
/// (pi^2 N x0 (L - x0)) = 1.2e-4 relative at N = 4000), every force is F0,
/// and nothing moves - in both modal schemes.
fn a_precompressed_chain_rests_on_the_statically_deflected_string() {
    // the model's static energy is the continuous one, whichever scheme
    // runs: the string holds F0 w / 2 at the iterative (continuous) w, each
    // of the six contacts (2/5) F0 d0
    let mut w_continuous = f64::NAN;
    for (method, tol) in [("iterative", 3e-4), ("splitting", 2e-3)] {
        let out = run(&on_string(&[(30.0, 0.1, 0.0)], method, 0.05, 20.0, 4000));
        let w = first_w(&out, 0);
        let exact = 0.1 * green(30.0, 30.0);
        let rel = (w - exact).abs() / exact;
        let v = max_abs(col(&out, "granules", "v"));
        let fdev = col(&out, "granules", "force")
            .iter()
            .fold(0.0f64, |a, f| a.max((f - 0.1).abs()));
        println!("{method}: w {w:.8} vs {exact:.8} (rel {rel:.2e}), max |v| {v:.1e}, max |F - F0| {fdev:.1e}");
        // iterative: the modal sum's tail; splitting: its own equilibrium,
        // whose deflection differs at O(h^2) and through the mollifier
        assert!(rel < tol, "{method}: {rel}");
        assert!(v < 1e-12, "{method}: {v}");
        assert!(fdev < 1e-12, "{method}: {fdev}");
        if method == "iterative" {
            w_continuous = w;
        }
        let d0 = 0.1f64.powf(2.0 / 3.0);
        let e_static = 0.5 * 0.1 * w_continuous + 6.0 * 0.4 * 0.1 * d0;
        let eb = out.stat("e_static_boundary");
        println!(
            "e_static {} vs {e_static}, boundary {eb}",
            out.stat("e_static")
        );
        assert!(
            (out.stat("e_static") - e_static).abs() < 1e-12 * e_static,
            "{method}"
        );
        // the boundary's energy at t = 0 is the scheme's own: F0 w / 2 at
        // the w it stands at
        assert!((eb - 0.5 * 0.1 * w).abs() < 2e-3 * eb, "{eb}");
    }
}

#[test]
/// Two chains pressing at x = 30 and 60 with 0.1 and 0.05: the deflection
/// under each is the superposition F1 G(x, 30) + F2 G(x, 60) - the static
/// solution couples the chains as the string does.
fn two_precompressed_chains_superpose() {
    let out = run(&on_string(
        &[(30.0, 0.1, 0.0), (60.0, 0.05, 0.0)],
        "iterative",
        0.05,
        5.0,
        4000,
    ));
    for (c, x) in [(0, 30.0), (1, 60.0)] {
        let w = first_w(&out, c);
        let exact = 0.1 * green(x, 30.0) + 0.05 * green(x, 60.0);
        let rel = (w - exact).abs() / exact;
        println!("chain {c}: w {w:.8} vs {exact:.8} (rel {rel:.2e})");
        assert!(rel < 3e-4, "{c}: {rel}");
    }
    assert!(max_abs(col(&out, "granules", "v")) < 1e-12);
}

#[test]
/// A precompressed chain struck at V0 = 1 on the string: total +
/// dissipated = E0 + work of the static force, to second order in dt; the
/// transmitted fraction counts the string's energy above its static state.
fn a_struck_precompressed_chain_keeps_its_energy_balance() {
    let mut errs = Vec::new();
    for dt in [0.02, 0.01] {
        let out = run(&on_string(&[(50.0, 0.1, 1.0)], "splitting", dt, 60.0, 400));
        let e = out.stat("energy_error");
        let tf = out.stat("transmitted_fraction");
        let parts = tf + out.stat("reflected_fraction") + out.stat("interface_fraction");
        println!(
            "dt {dt}: energy error {e:.3e}, transmitted {tf:.6}, parts {parts:.9}, e_in {}",
            out.stat("e_in")
        );
        assert!(tf > 0.05 && tf < 1.0, "{tf}");
        // the fractions are of the energy above the static state: they add
        // up to E_in (the static force's work is nobody's share)
        assert!((parts - 1.0).abs() < 2.0 * e + 1e-12, "{parts}");
        errs.push(e);
    }
    let order = (errs[0] / errs[1]).log2();
    println!("order {order:.2}");
    assert!((1.8..2.3).contains(&order), "{order}");
    assert!(errs[1] < 1e-4, "{errs:?}");
}

#[test]
/// The precompressed membrane of the reference scene (F0 = 0.05 under the
/// dimer, no impulse) stays at rest in the modal representation too.
fn a_precompressed_chain_rests_on_the_membrane() {
    let toml = edit(
        &reference_toml(),
        &[
            ("chains", "velocity", "0.0\nprecompression = 0.05"),
            ("boundary", "modes", "[32, 32]"),
            ("", "t_end", "10.0"),
        ],
    );
    let out = run(&toml);
    let v = max_abs(col(&out, "granules", "v"));
    let w = first_w(&out, 0);
    println!("membrane: w_static {w:.6e}, max |v| {v:.1e}");
    assert!(w > 0.0);
    assert!(v < 1e-12, "{v}");
}

#[test]
/// On a wall the same partition: a precompressed chain struck at V0 = 1
/// reflects all of E_in (reflected + interface = 1 to the energy error),
/// though its contacts hold the static energy besides.
fn a_struck_precompressed_chain_on_a_wall_reflects_everything() {
    let toml = on_string(&[(50.0, 0.1, 1.0)], "splitting", 0.01, 40.0, 10);
    let toml = on_wall(&toml);
    let out = run(&toml);
    let (r, i) = (
        out.stat("reflected_fraction"),
        out.stat("interface_fraction"),
    );
    let e = out.stat("energy_error");
    println!(
        "wall: reflected {r:.9}, interface {i:.3e}, sum - 1 = {:.2e}, error {e:.2e}",
        r + i - 1.0
    );
    assert!((r + i - 1.0).abs() < 2.0 * e + 1e-12, "{r} {i}");
    assert_eq!(out.stat("transmitted_fraction"), 0.0);
}

/// The string scene on a response boundary (exact kernel or the modal one).
fn on_string_response(chains: &[(f64, f64, f64)], kernel: &str, dt: f64, t_end: f64) -> String {
    let base = on_string(chains, "iterative", dt, t_end, 400);
    let base = if kernel == "exact" {
        base.replace("modes = [400]\n", "")
    } else {
        base
    };
    edit(
        &base,
        &[
            ("boundary", "representation", "\"response\""),
            ("boundary", "kernel", &format!("\"{kernel}\"")),
        ],
    )
}

#[test]
/// A response boundary starts at its kernel's static limit: on the string
/// (exact kernel, bounded) the deflection under each chain is the Green's
/// function's superposition F1 G(x, 30) + F2 G(x, 60) to rounding (no mode
/// tail here), and nothing moves without an impulse.
fn a_precompressed_response_string_stands_at_the_analytic_deflection() {
    let out = run(&on_string_response(
        &[(30.0, 0.1, 0.0), (60.0, 0.05, 0.0)],
        "exact",
        0.05,
        5.0,
    ));
    for (c, x) in [(0, 30.0), (1, 60.0)] {
        let w = first_w(&out, c);
        let exact = 0.1 * green(x, 30.0) + 0.05 * green(x, 60.0);
        let rel = (w - exact).abs() / exact;
        println!("response chain {c}: w {w:.12} vs {exact:.12} (rel {rel:.1e})");
        assert!(rel < 1e-12, "{c}: {rel}");
    }
    let v = max_abs(col(&out, "granules", "v"));
    let w = col(&out, "interface", "w_contact");
    let drift = w
        .iter()
        .step_by(2)
        .fold(0.0f64, |a, x| a.max((x - w[0]).abs()));
    println!("max |v| {v:.1e}, w drift {drift:.1e}");
    assert!(v < 1e-12 && drift < 1e-12, "{v} {drift}");
}

#[test]
/// Struck precompressed chains on the string: the response run against the
/// modal kernel is the modal iterative run (the same discrete model from
/// the same static state: forces to rounding), and with the exact kernel
/// the modal runs approach it as their count grows (a point load's mode
/// tail falls as 1/N); its energy balance holds to second order.
fn a_struck_precompressed_response_run_is_the_modal_one() {
    let chains = [(30.0, 0.1, 1.0), (60.0, 0.05, 0.0)];
    let modal = run(&on_string(&chains, "iterative", 0.02, 40.0, 400));
    let by_modes = run(&on_string_response(&chains, "modes", 0.02, 40.0));
    let (fm, fr) = (
        col(&modal, "interface", "force"),
        col(&by_modes, "interface", "force"),
    );
    let peak = max_abs(fm);
    let dev = fm
        .iter()
        .zip(fr)
        .fold(0.0f64, |a, (x, y)| a.max((x - y).abs()));
    println!("modal kernel vs modal run: max |dF| {dev:.2e} of peak {peak:.3}");
    assert!(dev < 1e-10 * peak, "{dev}");
    let exact = run(&on_string_response(&chains, "exact", 0.02, 40.0));
    let tr = exact.stat("transmitted_fraction");
    let mut gaps = Vec::new();
    for n in [250, 1000, 4000] {
        let m = run(&on_string(&chains, "iterative", 0.02, 40.0, n));
        let g = (m.stat("transmitted_fraction") - tr).abs();
        println!(
            "{n} modes: transmitted {:.9} vs exact {tr:.9}: {g:.2e}",
            m.stat("transmitted_fraction")
        );
        gaps.push(g);
    }
    assert!(gaps[2] < gaps[0] && gaps[2] < 1e-3, "{gaps:?}");
    let errs: Vec<f64> = [0.02, 0.01]
        .iter()
        .map(|&dt| run(&on_string_response(&chains, "exact", dt, 40.0)).stat("energy_error"))
        .collect();
    let order = (errs[0] / errs[1]).log2();
    println!("response energy errors {errs:?}, order {order:.2}");
    assert!(errs[1] < 1e-4 && order > 1.8, "{errs:?}");
}

#[test]
/// The membrane of the reference scene, precompressed under the dimer: the
/// exact kernel's static deflection (mode sum with the unbounded tail,
/// `response::statics`) is what the modal sums approach as their counts
/// grow, and the precompressed response run rests.
fn the_response_membrane_static_deflection_is_the_modal_limit() {
    let toml = edit(
        &reference_toml(),
        &[
            ("chains", "velocity", "0.0\nprecompression = 0.05"),
            ("", "t_end", "5.0"),
            ("output", "granules", "true"),
        ],
    );
    let response = edit(
        &toml.replace("modes = [128, 128]\n", ""),
        &[("boundary", "representation", "\"response\"")],
    );
    let out = run(&response);
    let w = first_w(&out, 0);
    assert!(max_abs(col(&out, "granules", "v")) < 1e-12);
    let mut gaps = Vec::new();
    for n in [32, 64, 128] {
        let m = run(&edit(
            &toml,
            &[("boundary", "modes", &format!("[{n}, {n}]"))],
        ));
        let g = (first_w(&m, 0) - w).abs() / w;
        println!(
            "{n} x {n} modes: w_static {:.9e} vs response {w:.9e}: rel {g:.2e}",
            first_w(&m, 0)
        );
        gaps.push(g);
    }
    // the disk-averaged mode sum's tail falls as (kappa_max a)^-3: ~8x per
    // doubling of the counts (measured 1.97e-1, 2.69e-2, 2.75e-3)
    assert!(
        gaps[0] > 5.0 * gaps[1] && gaps[1] > 5.0 * gaps[2] && gaps[2] < 4e-3,
        "{gaps:?}"
    );
    // an unbounded membrane without a foundation has no static deflection
    let unbounded = edit(
        &response
            .replace("size = [200.0, 200.0]\n", "")
            .replace("at = [100.0, 100.0]\n", ""),
        &[
            ("boundary", "unbounded", "true"),
            ("boundary", "foundation", "0.0"),
        ],
    );
    let err = granrs::Scene::from_toml_str(&unbounded)
        .and_then(|s| granrs::compile(&s).map(|_| ()))
        .expect_err("no static limit");
    assert_eq!(err.key, "chains.0.precompression", "{err}");
}
