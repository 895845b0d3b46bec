//! Precompression on a flexible boundary (docs/model.md, Precompression):
//! the modes start at their static solution under the chains' forces and
//! the chains rest on the deflected boundary. Sources: the static
//! deflection of a taut string under point loads, w(x) = F x_< (L - x_>) /
//! (T L) (the string's Green's function), superposed for two loads; static
//! equilibrium (nothing moves without an impulse); the energy balance with
//! the static force's work, of second order in dt.

mod common;
use common::*;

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
