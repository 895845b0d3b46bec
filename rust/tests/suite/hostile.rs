//! The reproducers of the second hostile pass (wrong numbers, aborts,
//! hangs): each ends in the right number, a refusal naming the key the user
//! wrote, or a finished run within its memory plan, in seconds.

use super::common::*;

/// The reference scene with t_end = 6 and 4 granules.
fn small() -> String {
    edit(
        &reference_toml(),
        &[("", "t_end", "6.0"), ("chains", "granules", "4")],
    )
}

fn steps(out: &granrs::solve::Output) -> u64 {
    out.stats["steps"].as_u64().expect("steps")
}

fn stat(out: &granrs::solve::Output, key: &str) -> f64 {
    out.stats[key]
        .as_f64()
        .unwrap_or_else(|| panic!("{key}: {:?}", out.stats.get(key)))
}

fn rows(out: &granrs::solve::Output, table: &str) -> usize {
    out.table(table).expect(table).num_rows()
}

/// A run of t_end far below the step (down to one subnormal) takes a few
/// steps with every method: the graded mesh's window is at most the run
/// (a window of T0 >> t_end graded towards an edge the run never reaches:
/// adaptive took 2.9 million steps at t_end = 1e-10 and did not return at
/// 1e-12), a mesh step below the resolution of t moves time by one ulp, and
/// the step-doubling controllers take a last step with no half step inside
/// as it is (graded4 never returned at 5e-324).
#[test]
fn runs_far_shorter_than_a_step_take_a_few_steps() {
    for method in ["adaptive", "graded4", "graded6", "iterative", "splitting4"] {
        for t_end in [
            "0.005", "1e-6", "1e-10", "1e-12", "1e-300", "1e-320", "5e-324",
        ] {
            let toml = edit(
                &on_wall(&small()),
                &[
                    ("", "t_end", t_end),
                    ("solver", "method", &format!("\"{method}\"")),
                ],
            );
            let out = run(&toml);
            assert!(
                steps(&out) <= 4,
                "{method} at t_end = {t_end}: {} steps",
                steps(&out)
            );
            if !matches!(method, "iterative" | "splitting4") {
                // (fixed steps end at steps * dt >= t_end)
                assert_eq!(
                    stat(&out, "t_end"),
                    t_end.parse::<f64>().unwrap(),
                    "{method} {t_end}"
                );
            }
        }
    }
    // the splitting4 controller (contact damping keeps it) alike
    for t_end in ["1e-10", "1e-300", "5e-324"] {
        let toml = edit(
            &on_wall(&small()),
            &[
                ("", "t_end", t_end),
                ("solver", "method", "\"adaptive\""),
                ("chains", "restitution", "0.9"),
                ("chains", "restitution_speed", "1.0"),
            ],
        );
        let out = run(&toml);
        assert!(
            steps(&out) <= 60,
            "damped adaptive at {t_end}: {} steps",
            steps(&out)
        );
    }
}

/// Adaptive and graded runs keep their rows on the time grid of the nominal
/// step: at most the plan's records (steps / every + 2), evenly spaced,
/// however many steps they take (a 1000-granule chain at t_end = 1e-8 with
/// every step recorded aborted after 6.4 s under a 120 KB plan).
#[test]
fn variable_steps_record_on_the_plan_grid() {
    for method in ["adaptive", "graded6"] {
        let toml = edit(
            &on_wall(&small()),
            &[
                ("", "t_end", "20.0"),
                ("solver", "method", &format!("\"{method}\"")),
                ("solver", "dt", "0.05"),
                ("output", "every", "4"),
            ],
        );
        let sc = scene(&toml);
        let (model, solver) = granrs::compile(&sc).unwrap();
        let out = granrs::simulate(&sc).unwrap();
        let planned = granrs::record::records(&model, &solver) as usize;
        assert!(
            steps(&out) as usize > solver.steps as usize,
            "{method}: no extra steps"
        );
        let n = rows(&out, "energy");
        assert!(n <= planned, "{method}: {n} rows, plan {planned}");
        // one row at t = 0, one past each 0.2 of time, the last at t_end
        assert!(n >= planned - 2, "{method}: {n} rows, plan {planned}");
        let t = col(&out, "energy", "t");
        for w in t.windows(2).take(n - 2) {
            assert!(
                w[1] - w[0] <= 0.2 + 0.05 + 1e-12,
                "{method}: gap {} at {}",
                w[1] - w[0],
                w[0]
            );
        }
    }
}

/// The implicit boundary contact is converged when its residual meets the
/// tolerance asked for: `iteration_tolerance` 1e-4 .. 1e-2 (inside the
/// documented range) failed with "did not converge (residual 1.0e-6)" on
/// the reference membrane and on its response boundary.
#[test]
fn loose_iteration_tolerances_run() {
    for tol in ["1e-4", "1e-3", "1e-2"] {
        for response in [false, true] {
            let mut toml = edit(&small(), &[("solver", "iteration_tolerance", tol)]);
            if response {
                toml = toml.replace("modes = [128, 128]", "representation = \"response\"");
            }
            let out = run(&toml);
            let e = stat(&out, "energy_error");
            assert!(
                e < 1e-3,
                "tolerance {tol}, response {response}: energy error {e}"
            );
        }
    }
}

/// With a precompression the summary's fractions share out the energy above
/// the static state (docs/model.md, Precompression): they add up to 1 to
/// the run's energy error, per chain too, and the breather energy starts
/// at 0. The Python summary overwrote them from the energy table's totals
/// (1.018 + 0.325 on this string).
#[test]
fn precompressed_fractions_add_up_per_chain() {
    let string = r#"
units = "scaled"
t_end = 40.0
[boundary]
kind = "string"
size = [100.0]
density = 1.0
tension = 1.0
modes = [4000]
load = "point"
[[chains]]
kind = "dimer"
granules = 10
mass_ratio = 0.5
velocity = 1.0
precompression = 0.1
at = [30.0]
[[chains]]
kind = "dimer"
granules = 10
mass_ratio = 0.5
velocity = 0.5
precompression = 0.05
at = [60.0]
[solver]
method = "iterative"
dt = 0.01
"#;
    let out = run(string);
    let sum = stat(&out, "transmitted_fraction")
        + stat(&out, "reflected_fraction")
        + stat(&out, "interface_fraction");
    let err = stat(&out, "energy_error");
    assert!(
        (sum - 1.0).abs() <= 2.0 * err + 1e-9,
        "sum {sum}, energy error {err}"
    );
    let per: f64 = (0..2)
        .map(|c| {
            stat(&out, &format!("reflected_fraction_{c}"))
                + stat(&out, &format!("interface_fraction_{c}"))
        })
        .sum();
    let whole = stat(&out, "reflected_fraction") + stat(&out, "interface_fraction");
    assert!(
        (per - whole).abs() < 1e-12,
        "per chain {per} against {whole}"
    );
    // the static contacts hold energy, but none of it is the breather's
    let eb = col(&out, "interface", "breather_energy");
    assert!(
        eb[0].abs() < 1e-12 && eb[1].abs() < 1e-12,
        "breather energy at t = 0: {} {}",
        eb[0],
        eb[1]
    );
    assert!(eb.iter().all(|&e| e > -1e-6), "negative breather energy");
}

fn refused_with(toml: &str, key: &str) -> granrs::SceneError {
    match granrs::Scene::from_toml_str(toml).and_then(|s| granrs::compile(&s)) {
        Err(e) => {
            assert_eq!(e.key, key, "refused with the wrong key: {e}");
            e
        }
        Ok(_) => panic!("accepted:\n{toml}"),
    }
}

/// Keys that would change nothing are refused, naming them: a patch radius
/// with a point load (results were bit-identical for any value), a breather
/// window longer than a chain (it was cut to the chain).
#[test]
fn keys_without_effect_are_refused() {
    let point = small().replace("load = \"disk\"", "load = \"point\"");
    let e = refused_with(&point, "boundary.patch_radius");
    assert!(e.message.contains("point load"), "{e}");
    run(&point.replace("patch_radius = 2.0", ""));
    let e = refused_with(
        &edit(&small(), &[("output", "breather_granules", "5")]),
        "output.breather_granules",
    );
    assert!(e.message.contains("4 granules"), "{e}");
    // the default n_b (4) is cut to a shorter chain, as before
    run(&edit(&small(), &[("chains", "granules", "2")]));
    run(&edit(&small(), &[("output", "breather_granules", "4")]));
}

/// The plan counts the granules' working set (the model's arrays, the state
/// and the scheme's copies): 10^7 granules on a wall took 1.6 GB with no
/// table, which the plan did not see.
#[test]
fn the_plan_counts_the_granules() {
    let toml = r#"
t_end = 3.0
[boundary]
kind = "wall"
[[chains]]
kind = "homogeneous"
granules = 2000000
velocity = 1.0
[solver]
method = "iterative"
dt = 0.1
[output]
max_memory = 1e8
"#;
    let e = refused_with(toml, "chains.0.granules");
    assert!(e.message.contains("2000000 granules"), "{e}");
    let (model, solver) = granrs::compile(&scene(&toml.replace("1e8", "1e9"))).unwrap();
    let b = granrs::plan::granules_bytes(&model, &solver);
    assert!((3e8..4e8).contains(&b), "{b}");
}

/// A boundary whose compliance lives in modes far faster than the step (a
/// plate of density 1e-12): the mollified splitting leaves them out of the
/// contact and the plate acts as a wall, so the scene says so; `adaptive`
/// couples them all, and its step estimate follows the fastest.
#[test]
fn a_stiff_light_boundary_is_flagged() {
    let plate = r#"
t_end = 10.0
[boundary]
kind = "plate"
size = [20.0, 20.0]
density = 1e-12
bending_stiffness = 1.0
modes = [6, 6]
load = "disk"
patch_radius = 0.5
[[chains]]
kind = "dimer"
granules = 10
mass_ratio = 0.5
velocity = 1.0
at = [10.0, 10.0]
[solver]
method = "splitting"
dt = 0.01
"#;
    let (model, _) = granrs::compile(&scene(plate)).unwrap();
    assert!(
        model
            .warnings
            .iter()
            .any(|w| w.contains("stiffer than it is")),
        "{:?}",
        model.warnings
    );
    let (model, _) =
        granrs::compile(&scene(&plate.replace("density = 1e-12", "density = 1.0"))).unwrap();
    assert!(
        model.warnings.iter().all(|w| !w.contains("stiffer")),
        "{:?}",
        model.warnings
    );
    let (model, solver) =
        granrs::compile(&scene(&plate.replace("\"splitting\"", "\"adaptive\""))).unwrap();
    let est = granrs::plan::steps_estimate(&model, &solver);
    assert!(
        est > 5e6 && est < 2e7,
        "adaptive estimate {est} (7.7e6 taken)"
    );
    assert_eq!(
        granrs::plan::steps_estimate(
            &model,
            &granrs::Solver {
                method: granrs::scene::Method::Iterative,
                ..solver.clone()
            }
        ),
        solver.steps as f64
    );
}

/// `adaptive` resolves a stiff damped contact's relaxation time with its
/// explicit kicks: its step estimate follows mu / (1.5 alpha k d^(1/2))
/// (Hunt-Crossley alpha = 3.8e11 ran for minutes over 56 nominal steps),
/// and a mild damping leaves the estimate at the nominal steps.
#[test]
fn the_adaptive_estimate_follows_a_stiff_damped_contact() {
    let damped = |alpha: &str| {
        edit(
            &on_wall(&small()),
            &[
                ("solver", "method", "\"adaptive\""),
                ("chains", "damping", alpha),
            ],
        )
    };
    let (model, solver) = granrs::compile(&scene(&damped("3.8e11"))).unwrap();
    let est = granrs::plan::steps_estimate(&model, &solver);
    assert!(est > 1e12, "estimate {est}");
    assert!(granrs::plan::work_estimate(&model, &solver) > 1e13);
    let (model, solver) = granrs::compile(&scene(&damped("0.1"))).unwrap();
    assert_eq!(
        granrs::plan::steps_estimate(&model, &solver),
        solver.steps as f64
    );
}
