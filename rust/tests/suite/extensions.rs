//! Dissipation, excitation and precompression (docs/model.md): each test
//! carries its source - the Hunt-Crossley restitution relation, the energy
//! balance, impulse equivalence, the linearised sound speed of a
//! precompressed chain and static equilibrium.

use super::common::*;
use granrs::contact::{alpha_for_restitution, hc_restitution};

fn pair(v: f64, extra: &str, dt: f64, t_end: f64) -> String {
    format!(
        r#"
t_end = {t_end}
[boundary]
kind = "free"
[[chains]]
kind = "homogeneous"
granules = 2
heavy_mass = 1.0
stiffness = 1.0
velocity = {v}
{extra}
[solver]
method = "splitting"
dt = {dt}
[output]
every = 1
granules = true
"#
    )
}

/// Velocity of granule `g` of chain 0 over time, from the granules table.
fn granule_v(out: &granrs::Output, g: i32) -> (Vec<f64>, Vec<f64>) {
    let tab = out.table("granules").unwrap();
    let ts = tab.f64("t").unwrap();
    let vs = tab.f64("v").unwrap();
    let gs = match tab.column("granule").unwrap() {
        granrs::record::ColumnData::I32(v) => v.clone(),
        _ => unreachable!(),
    };
    let mut t = Vec::new();
    let mut v = Vec::new();
    for i in 0..ts.len() {
        if gs[i] == g {
            t.push(ts[i]);
            v.push(vs[i]);
        }
    }
    (t, v)
}

#[test]
/// Two spheres, restitution e* = 0.9 quoted at v* = 1: the measured
/// coefficient (v1 - v0)/v after separation follows the Hunt-Crossley
/// relation e(alpha v) of the model over a decade of impact speeds, equals
/// e* at v*, and falls with speed (Hunt and Crossley 1975: 1 - e ~ alpha v).
fn restitution_follows_the_hunt_crossley_relation() {
    let alpha = alpha_for_restitution(0.9, 1.0);
    let mut last = 1.0;
    for v in [0.3f64, 0.6, 1.0, 1.5, 3.0] {
        // a contact lasts ~2.94 (m/2 v^2 / k)^(2/5) / v; run well past it
        let tc = 2.94 * (0.625 * v * v).powf(0.4) / v;
        let dt = tc / 2000.0;
        let toml = pair(
            v,
            "restitution = 0.9\nrestitution_speed = 1.0",
            dt,
            3.0 * tc,
        );
        let out = run(&toml);
        let v0 = *granule_v(&out, 0).1.last().unwrap();
        let v1 = *granule_v(&out, 1).1.last().unwrap();
        let e = (v1 - v0) / v;
        let want = hc_restitution(alpha * v);
        println!(
            "v = {v}: e = {e:.6}, relation {want:.6}, 1 - alpha v = {:.6}",
            1.0 - alpha * v
        );
        assert!((e - want).abs() < 2e-5, "v={v}: e={e} relation {want}");
        if v == 1.0 {
            assert!((e - 0.9).abs() < 2e-5);
        }
        assert!(e < last, "e must fall with speed");
        last = e;
        // momentum is conserved by a contact force whatever its law
        assert!((v0 + v1 - v).abs() < 1e-12 * v);
    }
}

fn damped_dimer(boundary: &str, method: &str, dt: f64) -> String {
    format!(
        r#"
t_end = 40.0
{boundary}
[[chains]]
kind = "dimer"
granules = 10
mass_ratio = 0.5
velocity = 1.0
restitution = 0.8
restitution_speed = 1.0
[solver]
method = "{method}"
dt = {dt}
[output]
every = 10
"#
    )
}

fn membrane_response() -> String {
    format!("{MEMBRANE_16}\nrepresentation = \"response\"\nkernel = \"modes\"")
}

#[test]
/// total + dissipated = E_in to the scheme's error: the balance error
/// falls as dt^2 (velocity Verlet, Strang splitting, the iterative
/// scheme) with damping on, on a wall (boundary contact damped too), on a
/// membrane by modes and by responses.
fn energy_balance_holds_to_second_order() {
    let response = membrane_response();
    for (name, boundary, method) in [
        ("wall", "[boundary]\nkind = \"wall\"", "splitting"),
        ("membrane splitting", MEMBRANE_16, "splitting"),
        ("membrane iterative", MEMBRANE_16, "iterative"),
        ("membrane response", response.as_str(), "iterative"),
    ] {
        let errs: Vec<f64> = [0.02, 0.01]
            .iter()
            .map(|&dt| {
                let out = run(&damped_dimer(boundary, method, dt));
                let d = out.stat("e_dissipated_end");
                assert!(
                    d > 0.05 * out.stat("e_in"),
                    "{name}: too little dissipated ({d})"
                );
                let tot = col(&out, "energy", "total");
                let dis = col(&out, "energy", "dissipated");
                let e_in = out.stat("e_in");
                let worst = tot
                    .iter()
                    .zip(dis)
                    .map(|(t, d)| (t + d - e_in).abs() / e_in)
                    .fold(0.0, f64::max);
                // the table's balance is the summary's energy_error (every
                // 10th step of it)
                assert!(worst <= out.stat("energy_error") * (1.0 + 1e-9));
                out.stat("energy_error")
            })
            .collect();
        let order = (errs[0] / errs[1]).log2();
        println!(
            "{name}: energy_error {:.3e} (dt 0.02), {:.3e} (dt 0.01), order {order:.2}",
            errs[0], errs[1]
        );
        assert!(errs[1] < 1e-3, "{name}: {errs:?}");
        assert!(order > 1.7, "{name}: order {order} ({errs:?})");
    }
}

fn long_chain(extra: &str, dt: f64, t_end: f64, n: usize) -> String {
    format!(
        r#"
t_end = {t_end}
[boundary]
kind = "free"
[[chains]]
kind = "homogeneous"
granules = {n}
heavy_mass = 1.0
stiffness = 1.0
{extra}
[solver]
method = "splitting"
dt = {dt}
[output]
every = 1
granules = true
"#
    )
}

/// Peak velocity of granule g and its time.
fn peak(out: &granrs::Output, g: i32) -> (f64, f64) {
    let (t, v) = granule_v(out, g);
    let i = (0..v.len()).max_by(|&a, &b| v[a].total_cmp(&v[b])).unwrap();
    // the parabola through the largest sample and its neighbours
    let (a, b, c) = (v[i - 1], v[i], v[i + 1]);
    let h = t[i + 1] - t[i];
    let x = 0.5 * (a - c) / (a - 2.0 * b + c);
    (t[i] + x * h, b - 0.25 * (a - c) * x)
}

#[test]
/// A half-sine pulse of impulse I on granule 0 launches the same solitary
/// wave as an initial velocity I/m (Nesterenko's wave depends on the
/// momentum given, once the pulse is short against the wave's width): the
/// far-field peak velocity and arrival time converge to the impact's as
/// the pulse shortens.
fn short_pulse_equals_an_impulse() {
    let (dt, t_end, n) = (0.001, 28.0, 30);
    let reference = run(&long_chain("velocity = 1.0", dt, t_end, n));
    let (t_ref, v_ref) = peak(&reference, 20);
    let mut diffs = Vec::new();
    for tau in [0.4, 0.2, 0.1] {
        // I = 2 A tau / pi = 1
        let a = std::f64::consts::PI / (2.0 * tau);
        let out = run(&long_chain(
            &format!("pulse = {{ amplitude = {a}, duration = {tau} }}"),
            dt,
            t_end,
            n,
        ));
        let (t_p, v_p) = peak(&out, 20);
        // E_in of a pulse is the work it did
        assert!(out.stat("e_in") > 0.0);
        // the balance error during the pulse is second order in dt / tau
        let err = out.stat("energy_error");
        assert!(err < (dt / tau).powi(2), "tau={tau}: {err}");
        let dv = (v_p - v_ref).abs() / v_ref;
        // a pulse centred at tau/2 arrives tau/2 later
        let dtime = (t_p - t_ref - 0.5 * tau).abs();
        println!("tau = {tau}: peak v {v_p:.6} vs {v_ref:.6} (rel {dv:.2e}), arrival shift - tau/2 = {dtime:.2e}");
        diffs.push(dv);
    }
    assert!(diffs[2] < 1e-3, "{diffs:?}");
    assert!(diffs[2] < diffs[0] / 4.0, "{diffs:?}");
}

#[test]
/// A striker of mass m and speed v is the same as listing both granules'
/// velocities in a custom chain: bitwise, since both compile to one model.
fn striker_is_a_granule_in_front() {
    let a = run(&long_chain(
        "striker = { mass = 1.0, velocity = 1.0 }",
        0.01,
        5.0,
        5,
    ));
    let b = run(&long_chain(
        "velocities = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0]",
        0.01,
        5.0,
        6,
    ));
    assert_eq!(col(&a, "granules", "v"), col(&b, "granules", "v"));
    assert_eq!(a.stat("e_in"), 0.5);
}

fn precompressed(extra: &str, n: usize, dt: f64, t_end: f64) -> String {
    format!(
        r#"
t_end = {t_end}
[boundary]
kind = "wall"
[[chains]]
kind = "homogeneous"
granules = {n}
heavy_mass = 1.0
stiffness = 1.0
precompression = 0.1
{extra}
[solver]
method = "splitting"
dt = {dt}
[output]
every = 2
granules = true
"#
    )
}

#[test]
/// A chain precompressed onto a wall and given no impulse is in static
/// equilibrium: every overlap is (F0/k)^(2/3), every force F0, and nothing
/// moves (to rounding).
fn precompressed_chain_on_a_wall_stays_at_rest() {
    let out = run(&precompressed("", 10, 0.05, 50.0));
    let v = col(&out, "granules", "v");
    let f = col(&out, "granules", "force");
    let vmax = v.iter().fold(0.0f64, |a, x| a.max(x.abs()));
    let fdev = f.iter().fold(0.0f64, |a, x| a.max((x - 0.1).abs()));
    println!("max |v| = {vmax:e}, max |F - F0| = {fdev:e}");
    assert!(vmax < 1e-13, "{vmax}");
    assert!(fdev < 1e-13, "{fdev}");
    assert!(out.stat("e_static") > 0.0);
}

#[test]
/// Small-amplitude sound speed of a precompressed homogeneous chain:
/// c0 = sqrt((3/2) k d0^(1/2) / m) granules per unit time, d0 = (F0/k)^(2/3)
/// (Nesterenko, Dynamics of Heterogeneous Materials, 2001, ch. 1). A
/// long, weak half-sine pulse (wavelength >> spacing, force << F0) crosses
/// 100 granules at c0 to its dispersion error.
fn precompressed_sound_speed() {
    let f0: f64 = 0.1;
    let d0 = f0.powf(2.0 / 3.0);
    let c0 = (1.5 * d0.sqrt()).sqrt();
    // pulse width ~ 25 granules: dispersion (spacing / width)^2 ~ 1e-3
    let tau = 25.0 / c0;
    let t_end = 180.0 / c0 + tau;
    let out = run(&precompressed(
        &format!("pulse = {{ amplitude = 1e-4, duration = {tau} }}"),
        240,
        0.05,
        t_end,
    ));
    // the time centroid of v_n(t) travels at the group velocity at
    // omega -> 0, which is c0 with no dispersive correction; the window
    // ends before the wall's reflection comes back
    let centroid = |g: i32| {
        let (t, v) = granule_v(&out, g);
        let (mut a, mut b) = (0.0, 0.0);
        for (t, v) in t.iter().zip(&v) {
            if *t < 300.0 / c0 {
                a += t * v;
                b += v;
            }
        }
        a / b
    };
    let (t1, t2) = (centroid(40), centroid(140));
    let c = 100.0 / (t2 - t1);
    println!("c0 = {c0:.6}, measured {c:.6}, rel {:.2e}", c / c0 - 1.0);
    assert!((c / c0 - 1.0).abs() < 5e-3, "c = {c}, c0 = {c0}");
}

#[test]
/// A scene without the new keys compiles to a model without them: no
/// damping, no drive, no static energy, no new energy columns.
fn new_features_are_absent_unless_asked() {
    let s = scene(&reference_toml());
    let (m, _) = granrs::compile(&s).unwrap();
    assert!(m.damping.is_none() && m.drives.is_none() && m.e_static == 0.0);
    assert!(m.chains.iter().all(|c| c.velocities.is_none()));
    let out = run(&on_wall(&edit(&reference_toml(), &[("", "t_end", "5.0")])));
    assert!(out.table("energy").unwrap().f64("dissipated").is_none());
    assert_eq!(out.stat("e_dissipated_end"), 0.0);
}

#[test]
fn new_keys_are_refused_where_they_do_not_apply() {
    let bad = [
        (
            "velocity = 1.0\nvelocities = [1.0, 0.0]",
            "chains.0.velocities",
        ),
        ("velocities = [1.0]", "chains.0.velocities"),
        (
            "velocity = 1.0\nrestitution = 0.9",
            "chains.0.restitution_speed",
        ),
        (
            "velocity = 1.0\ndamping = 0.1\nrestitution = 0.9\nrestitution_speed = 1.0",
            "chains.0.restitution",
        ),
        (
            "velocity = 1.0\npulse = { amplitude = 1.0 }",
            "chains.0.pulse.duration",
        ),
        (
            "velocity = 1.0\npulse = { amplitude = 1.0, duration = 1.0, x = 2 }",
            "chains.0.pulse.x",
        ),
        (
            "force_table = [[0.0, 1.0], [0.0, 2.0]]",
            "chains.0.force_table.1.0",
        ),
        ("force_table = [1.0, 2.0]", "chains.0.force_table.0"),
        (
            "velocity = 1.0\nprecompression = 1.0",
            "chains.0.precompression",
        ),
        ("velocity = 0.0", "chains.0.velocity"),
    ];
    for (extra, key) in bad {
        let toml =
            format!("t_end = 1.0\n[[chains]]\nkind = \"homogeneous\"\ngranules = 2\n{extra}\n");
        let err = granrs::Scene::from_toml_str(&toml)
            .and_then(|s| granrs::compile(&s).map(|_| ()))
            .expect_err(extra);
        assert_eq!(err.key, key, "{extra}: {err}");
    }
}

fn bead_on_a_bed(method: &str, boundary_restitution: &str) -> String {
    bead(
        8.0,
        "kind = \"membrane\"\nsize = [40.0, 40.0]\ndensity = 0.1\ntension = 0.1\nfoundation = 1e6\nmodes = [32, 32]\npatch_radius = 2.0",
        &format!("restitution = 0.9\nrestitution_speed = 1.0\n{boundary_restitution}"),
        &format!("method = \"{method}\"\ndt = 0.001"),
        "every = 1\ngranules = true",
    )
}

#[test]
/// The boundary contact of a flexible boundary takes the Hunt-Crossley law
/// (its own restitution, the chain's by default). A bead striking a
/// membrane on a foundation far stiffer than the contact (the bed moves
/// ~1e-7 of the overlap) rebounds as from a wall: at e* = 0.9 quoted at
/// its impact speed it leaves at 0.9 of it (the law's relation, which
/// `restitution_follows_the_hunt_crossley_relation` measures between two
/// beads), and with boundary_restitution = 1 at its full speed.
fn a_flexible_boundary_contact_takes_the_restitution_law() {
    for method in ["iterative", "splitting", "graded6"] {
        for (extra, want) in [
            ("", 0.9),
            ("boundary_restitution = 0.6", 0.6),
            ("boundary_restitution = 1.0", 1.0),
        ] {
            let out = run(&bead_on_a_bed(method, extra));
            let v = -*granule_v(&out, 0).1.last().unwrap();
            println!("{method} {extra:?}: rebound {v:.7}");
            assert!((v - want).abs() < 2e-5, "{method} {extra}: {v} vs {want}");
        }
    }
    // the dimer of `energy_balance_holds_to_second_order` on a membrane: the
    // boundary contact's law takes its share of the dissipation, and every
    // method that takes it gives the same physics
    let toml = |method: &str, boundary: &str, extra: &str| {
        damped_dimer(boundary, method, 0.01).replace(
            "restitution_speed = 1.0",
            &format!("restitution_speed = 1.0\n{extra}"),
        )
    };
    let response = membrane_response();
    let mut last = 0.0;
    for extra in [
        "boundary_restitution = 1.0",
        "",
        "boundary_restitution = 0.5",
    ] {
        let modal = run(&toml("iterative", MEMBRANE_16, extra));
        let d = modal.stat("e_dissipated_end");
        assert!(d > last, "{extra}: dissipated {d} after {last}");
        last = d;
        let by_response = run(&toml("iterative", &response, extra));
        let splitting = run(&toml("splitting", MEMBRANE_16, extra));
        let graded = run(&toml("graded4", MEMBRANE_16, extra));
        for key in [
            "transmitted_fraction",
            "reflected_fraction",
            "e_dissipated_end",
        ] {
            let (a, b, c) = (modal.stat(key), by_response.stat(key), splitting.stat(key));
            let g = graded.stat(key);
            println!(
                "{extra:?} {key}: modes {a:.9}, response {b:.9}, splitting {c:.9}, graded4 {g:.9}"
            );
            // the same discretisation (the kernel summed from the same modes)
            assert!((a - b).abs() < 1e-12, "{extra} {key}: {a} vs {b}");
            // second-order schemes at one step: their O(dt^2) differences
            assert!((a - c).abs() < 1e-5, "{extra} {key}: {a} vs {c}");
            // graded4's fractions are those of graded4 at dt 0.005 and of
            // graded6 to 1e-10, and iterative's converge to them at
            // O(dt^2) (1.4e-5 off at dt 0.01, 3.6e-6 at 0.005, elastic
            // boundary contact or not); the dissipated energy is a
            // trapezoid sum in both (up to 3.8e-5 apart)
            assert!((a - g).abs() < 5e-5, "{extra} {key}: {a} vs {g}");
        }
    }
}
