//! Units (docs/model.md, Units): SI and scaled descriptions of one physical
//! scene give the same scaled results; a chain-only scene is invariant under
//! a change of impact velocity in scaled units.

use super::common::*;

fn si_chain_toml(v0: f64) -> String {
    format!(
        r#"
units = "si"
t_end = {t_end}
[boundary]
kind = "wall"
[[chains]]
kind = "dimer"
granules = 12
mass_ratio = 0.4
heavy_mass = 0.0327
stiffness = 1.2e10
boundary_stiffness = 2.0e10
velocity = {v0}
[solver]
dt = {dt}
[output]
every = 5
"#,
        // the same scaled duration and step for every V0: tau* ~ V0^(-1/5)
        t_end = 60.0 * tau(0.0327, 1.2e10, v0),
        dt = 0.005 * tau(0.0327, 1.2e10, v0),
    )
}

fn tau(m: f64, k: f64, v: f64) -> f64 {
    (m * v * v / k).powf(0.4) / v
}

#[test]
fn chain_only_scene_is_invariant_under_impact_velocity() {
    let runs: Vec<_> = [1e-3, 1.0, 1e3]
        .iter()
        .map(|&v| run(&si_chain_toml(v)))
        .collect();
    let scaled = |o: &granrs::solve::Output, c: &str| -> Vec<f64> {
        let unit = if c == "t" {
            o.stat("time_unit")
        } else {
            o.stat("energy_unit")
        };
        col(o, "energy", c).iter().map(|x| x / unit).collect()
    };
    for c in [
        "t",
        "chain_kinetic",
        "chain_potential",
        "interface_potential",
        "total",
    ] {
        let a = scaled(&runs[1], c);
        for o in [&runs[0], &runs[2]] {
            let b = scaled(o, c);
            assert_eq!(a.len(), b.len());
            let worst = a
                .iter()
                .zip(&b)
                .map(|(x, y)| (x - y).abs())
                .fold(0.0, f64::max);
            assert!(worst < 1e-12, "{c}: scaled results differ by {worst:e}");
        }
    }
    for o in &runs {
        assert!((o.stat("reflected_fraction") - 1.0).abs() < 1e-3);
    }
}

/// The same physical membrane scene written in SI and, converted by hand with
/// docs/model.md's formulas, in scaled units.
#[test]
fn si_and_scaled_descriptions_agree() {
    let (m, k, kb, v0) = (0.0327f64, 1.2e10f64, 2.0e10f64, 2.0f64);
    let (lx, rho, tension, kf, a) = (0.4f64, 3.0f64, 2.0e4f64, 5.0e7f64, 0.002f64);
    let delta = (m * v0 * v0 / k).powf(0.4);
    let tau = delta / v0;
    let force = k * delta.powf(1.5);
    let si = format!(
        r#"
units = "si"
t_end = {t_end}
[boundary]
kind = "membrane"
size = [{lx}, {lx}]
density = {rho}
tension = {tension}
foundation = {kf}
modes = [40, 40]
patch_radius = {a}
[[chains]]
kind = "dimer"
granules = 8
mass_ratio = 0.5
heavy_mass = {m}
stiffness = {k}
boundary_stiffness = {kb}
at = [{x}, {y}]
velocity = {v0}
[solver]
dt = {dt}
"#,
        t_end = 40.0 * tau,
        dt = 0.01 * tau,
        x = 0.15,
        y = 0.22
    );
    let scaled = format!(
        r#"
units = "scaled"
t_end = 40.0
[boundary]
kind = "membrane"
size = [{l}, {l}]
density = {rho_s}
tension = {t_s}
foundation = {kf_s}
modes = [40, 40]
patch_radius = {a_s}
[[chains]]
kind = "dimer"
granules = 8
mass_ratio = 0.5
heavy_mass = 1.0
stiffness = 1.0
boundary_stiffness = {kb_s}
at = [{x}, {y}]
velocity = 1.0
[solver]
dt = 0.01
"#,
        l = lx / delta,
        rho_s = rho * delta * delta / m,
        t_s = tension * delta / force,
        kf_s = kf * delta.powi(3) / force,
        a_s = a / delta,
        kb_s = kb / k,
        x = 0.15 / delta,
        y = 0.22 / delta
    );
    let (a, b) = (run(&si), run(&scaled));
    assert!(
        a.stat("transmitted_fraction") > 1e-3,
        "the membrane must take energy: {}",
        a.stat("transmitted_fraction")
    );
    for key in [
        "transmitted_fraction",
        "reflected_fraction",
        "energy_error",
        "steps",
        "modes",
    ] {
        let (x, y) = (a.stat(key), b.stat(key));
        assert!(
            (x - y).abs() <= 1e-8 * y.abs().max(1e-12),
            "{key}: SI {x} vs scaled {y}"
        );
    }
    let e_unit = a.stat("energy_unit");
    assert!((e_unit - m * v0 * v0).abs() < 1e-12 * e_unit);
    assert!((a.stat("e_in") - 0.5 * m * v0 * v0).abs() < 1e-12 * e_unit);
    // tables come back in SI
    let (ta, tb) = (
        col(&a, "interface", "w_contact"),
        col(&b, "interface", "w_contact"),
    );
    let worst = ta
        .iter()
        .zip(tb)
        .map(|(x, y)| (x / delta - y).abs())
        .fold(0.0, f64::max);
    let scale = tb.iter().map(|y| y.abs()).fold(0.0, f64::max);
    assert!(
        worst <= 1e-8 * scale,
        "w_contact SI/delta* vs scaled: {worst:e} of {scale:e}"
    );
}

/// Granules given by their material: masses and Hertz constants follow
/// k = (4/3) E* sqrt(R*), m = rho (4/3) pi R^3, and the run equals the one
/// given those numbers directly.
#[test]
fn materials_give_hertz_constants() {
    let (r, rl, dens, e, nu) = (0.01f64, 0.008f64, 7800.0f64, 2.0e11f64, 0.3f64);
    let e_star = 1.0 / (2.0 * (1.0 - nu * nu) / e);
    let k = 4.0 / 3.0 * e_star * (r * rl / (r + rl)).sqrt();
    let kb = 4.0 / 3.0 * e_star * rl.sqrt(); // light last (6 granules, heavy first) on a steel flat
    let mh = dens * 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
    let ml = dens * 4.0 / 3.0 * std::f64::consts::PI * rl.powi(3);
    let common = |chain: String| {
        format!(
            "units = \"si\"\nt_end = 2e-4\n[boundary]\nkind = \"wall\"\nyoungs_modulus = {e}\npoisson_ratio = {nu}\n[[chains]]\nkind = \"dimer\"\ngranules = 6\nvelocity = 1.0\n{chain}\n[solver]\ndt = 1e-8\n"
        )
    };
    let by_material = common(format!("radius = {r}\nlight_radius = {rl}\ndensity = {dens}\nyoungs_modulus = {e}\npoisson_ratio = {nu}"));
    let by_numbers = common(format!(
        "heavy_mass = {mh}\nmass_ratio = {}\nstiffness = {k}\nboundary_stiffness = {kb}",
        ml / mh
    ));
    let (a, b) = (run(&by_material), run(&by_numbers));
    let (ea, eb) = (
        col(&a, "energy", "chain_kinetic"),
        col(&b, "energy", "chain_kinetic"),
    );
    let worst = ea
        .iter()
        .zip(eb)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max);
    assert!(
        worst < 1e-9 * a.stat("e_in"),
        "material vs numbers: {worst:e}"
    );
    assert!((a.stat("mass_unit") - mh).abs() < 1e-15);
}

/// An SI scene's refusal speaks SI: a steel dimer on a 0.3 m aluminium
/// plate (2 mm: rho h = 5.4 kg/m^2, D = 52.4 N m) asked to run on the exact
/// kernel, which a finite plate this large against its contact cannot
/// take, names the plate's size in metres and t_end in seconds, not the
/// scaled lengths (~4e4) the engine works in.
#[test]
fn an_si_kernel_refusal_is_in_si() {
    let toml = r#"
units = "si"
t_end = 2e-3
[boundary]
kind = "plate"
size = [0.3, 0.3]
density = 5.4
bending_stiffness = 52.4
youngs_modulus = 70e9
poisson_ratio = 0.33
foundation = 1e6
representation = "response"
[[chains]]
kind = "dimer"
granules = 10
radius = 0.005
light_radius = 0.004
density = 7800.0
youngs_modulus = 200e9
poisson_ratio = 0.3
at = [0.15, 0.15]
velocity = 0.5
"#;
    let scene = granrs::scene::Scene::from_toml_str(toml).expect("a valid scene");
    // on modes, counts below the preset's rule are warned of as a scaled
    // scene's are (the rule asked 1.9e7 modes for a bead this small, and
    // could not judge them, before it weighed the contact's compliance)
    let modal = toml.replace("representation = \"response\"", "modes = [64, 64]");
    let (model, _) =
        granrs::compile::compile(&granrs::scene::Scene::from_toml_str(&modal).unwrap())
            .expect("the modal plate compiles");
    assert!(
        model
            .warnings
            .iter()
            .any(|w| w.contains("is below the balanced preset's rule")),
        "{:?}",
        model.warnings
    );
    let err = granrs::compile::compile(&scene).expect_err("the exact plate kernel refuses it");
    let msg = err.to_string();
    assert!(msg.contains("a 0.3 m x 0.3 m plate"), "{msg}");
    // the kernel reaches the last whole step past t_end
    assert!(
        msg.contains("to t = 0.002") && msg.contains(" s (more than"),
        "{msg}"
    );
}

/// examples/si_plate.toml: the plate scene above left to its presets (the
/// exact kernel refuses it, so they run it on modes).
fn si_plate() -> String {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/si_plate.toml");
    std::fs::read_to_string(path).expect("examples/si_plate.toml")
}

/// The SI plate's transmitted fraction at the mode limit: the balanced
/// preset at counts [2000, 2000] (`python benchmarks/si_plate.py`, first
/// row; counts 1000 to 2000 move it by 2e-6, docs/numerics.md).
const SI_PLATE_LIMIT: f64 = 0.84173532;

/// An SI plate runs with its defaults (issue 21): the plate's rule counts
/// the modes that leave out at most the preset's share of the contact's
/// compliance, not the ~2e7 a bead's Hertz radius asked, and the preset
/// steps them with `iterative` (its explicit method would have taken out
/// of the contact the modes it cannot follow, 3.5e-4 of the fraction at
/// the balanced step). The fast preset's transmitted fraction is within
/// its 1e-3 of the mode limit and of a run at twice its counts (5.7e-4 and
/// 1.0e-4 off); a balanced run into its first boundary contact (t = 0.2
/// ms, fraction 0.65 - the whole scene's 2 ms would take 30 s at twice the
/// counts) within its 1e-5 of twice its counts (3.5e-6); the reference
/// preset compiles (its run takes minutes).
/// Every word of the scene's messages is in SI.
#[test]
fn an_si_plate_runs_with_its_presets() {
    let si = si_plate();
    let with = |edits: &[(&str, &str, &str)]| edit(&si, edits);
    // the example leaves [solver] out: its defaults are the point
    let preset = |toml: &str, p: &str| format!("{toml}\n[solver]\naccuracy = \"{p}\"\n");
    let compiled = |toml: &str| {
        granrs::compile::compile(&scene(toml)).unwrap_or_else(|e| panic!("compiles: {e}"))
    };
    let (model, solver) = compiled(&si);
    assert!(model.warnings.is_empty(), "{:?}", model.warnings);
    assert_eq!(solver.method, granrs::scene::Method::Iterative);
    assert!(
        solver.extrapolate,
        "balanced extrapolates its iterative runs"
    );
    let why = solver
        .method_choice
        .as_deref()
        .expect("the preset says why");
    assert!(why.contains("at a step of 1.3402e-7 s"), "{why}");
    let considered = model.modes_considered();
    assert!(
        (200_000..2_000_000).contains(&considered),
        "balanced: {considered} counts (the patch rule asked 1.9e7)"
    );
    let (reference, rs) = compiled(&preset(&si, "reference"));
    assert!(reference.modes_considered() > considered && reference.modes_considered() <= 4_000_000);
    assert!(rs.extrapolate && rs.method == granrs::scene::Method::Iterative);

    let a = run(&preset(&si, "fast"));
    let x = a.stat("transmitted_fraction");
    assert!(
        (x - SI_PLATE_LIMIT).abs() < 1e-3,
        "fast: {x} against {SI_PLATE_LIMIT}"
    );
    let twice = |out: &granrs::solve::Output| {
        let counts = out.stats["mode_counts"].as_array().unwrap();
        let m = 2 * counts[0].as_u64().unwrap();
        format!("[{m}, {m}]")
    };
    let b = run(&preset(&with(&[("boundary", "modes", &twice(&a))]), "fast"));
    let y = b.stat("transmitted_fraction");
    assert!(
        (x - y).abs() < 1e-3,
        "fast: {x} against twice its counts {y}"
    );

    let short = |edits: &[(&str, &str, &str)]| {
        let mut e = vec![("", "t_end", "2e-4")];
        e.extend_from_slice(edits);
        with(&e)
    };
    let a = run(&short(&[]));
    let b = run(&short(&[("boundary", "modes", &twice(&a))]));
    let (x, y) = (
        a.stat("transmitted_fraction"),
        b.stat("transmitted_fraction"),
    );
    assert!(
        (x - y).abs() < 1e-5,
        "balanced: {x} against twice its counts {y}"
    );

    // a patch out of the plate is refused in metres, not in scaled lengths
    let e = granrs::compile::compile(&scene(&with(&[("chains", "at", "[0.0001, 0.15]")])))
        .expect_err("the Hertz disk leaves the plate");
    assert_eq!(e.key, "chains.0.at.0", "{e}");
    assert!(e.message.contains("(radius 1.6842e-4 m)"), "{e}");
}
