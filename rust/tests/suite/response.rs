//! The response representation: stepping against the kernel summed from a
//! modal run's own modes is the same discrete model as that run (results
//! equal to rounding); the exact kernel gives the limit the modal sums
//! converge to as their counts grow.

use super::common::*;

fn with_response(toml: &str, kernel: &str) -> String {
    let t = edit(
        toml,
        &[
            ("boundary", "representation", "\"response\""),
            ("boundary", "kernel", &format!("\"{kernel}\"")),
        ],
    );
    if kernel == "exact" {
        t.lines()
            .filter(|l| !l.starts_with("modes ="))
            .collect::<Vec<_>>()
            .join("\n")
    } else {
        t
    }
}

fn short() -> String {
    edit(
        &reference_toml(),
        &[
            ("", "t_end", "40.0"),
            ("boundary", "modes", "[32, 32]"),
            ("output", "every", "1"),
        ],
    )
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-300)
}

#[test]
fn the_modal_kernel_reproduces_the_modal_run() {
    for base in [short(), two_chains(&short())] {
        let modal = run(&base);
        let resp = run(&with_response(&base, "modes"));
        let (a, b) = (
            modal.stat("transmitted_fraction"),
            resp.stat("transmitted_fraction"),
        );
        eprintln!(
            "modal {a:.15} response(modes) {b:.15} rel {:.2e}",
            rel(a, b)
        );
        assert!(rel(a, b) <= 1e-10, "transmitted fraction {a} vs {b}");
        let (fa, fb) = (
            col(&modal, "interface", "force"),
            col(&resp, "interface", "force"),
        );
        let peak = fa.iter().cloned().fold(0.0, f64::max);
        let worst = fa
            .iter()
            .zip(fb)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
        assert!(
            worst <= 1e-10 * peak,
            "contact force history differs by {worst:e} (peak {peak})"
        );
        assert!(resp.stat("energy_error") < 1e-3);
    }
}

/// Two chains on the reference membrane, 60 apart (the second unexcited).
fn two_chains(toml: &str) -> String {
    toml.replace(
        "[solver]",
        "[[chains]]\nkind = \"dimer\"\ngranules = 6\nmass_ratio = 0.5\nat = [160.0, 100.0]\nvelocity = 0.0\n\n[solver]",
    )
}

#[test]
fn the_exact_kernel_is_the_limit_of_the_modal_counts() {
    // t_end = 40: no reflection from the 200 x 200 edges returns (c = 1),
    // so the finite membrane's image kernel and the unbounded one agree
    let exact = run(&with_response(&short(), "exact"));
    let unbounded = run(&with_response(&short(), "exact")
        .replace("size = [200.0, 200.0]\n", "unbounded = true\n")
        .replace("at = [100.0, 100.0]\n", ""));
    let te = exact.stat("transmitted_fraction");
    let tu = unbounded.stat("transmitted_fraction");
    assert!(rel(te, tu) < 1e-9, "finite {te} vs unbounded {tu}");
    let mut last = f64::INFINITY;
    for counts in [32, 64, 128] {
        let m = run(&edit(
            &short(),
            &[("boundary", "modes", &format!("[{counts}, {counts}]"))],
        ));
        let d = rel(m.stat("transmitted_fraction"), te);
        eprintln!(
            "{counts}^2 modes: {:.10} (exact {te:.10}) rel {d:.2e}",
            m.stat("transmitted_fraction")
        );
        assert!(d < last, "the modal sums approach the exact kernel");
        last = d;
    }
    assert!(last < 1e-2);
}

#[test]
fn field_snapshots_from_the_force_history_repeat_the_modal_field() {
    // the field modes' amplitudes are the Duhamel sums of the force history
    // with the modal coefficients, so against the modes kernel they are the
    // modal run's own amplitudes (to rounding)
    let with_field = |t: &str| {
        edit(
            t,
            &[
                ("output", "field", "true"),
                ("output", "field_grid", "[9, 9]"),
                ("output", "field_every", "700"),
            ],
        )
    };
    let base = with_field(&short());
    let modal = run(&base);
    let resp = run(&with_response(&base, "modes"));
    let (wa, wb) = (col(&modal, "field", "w"), col(&resp, "field", "w"));
    assert_eq!(wa.len(), wb.len());
    assert!(wa.len() >= 81 * 5, "{} field rows", wa.len());
    let peak = wa.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let worst = wa
        .iter()
        .zip(wb)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
    eprintln!("field: worst {worst:e} peak {peak:e}");
    assert!(
        peak > 0.0 && worst <= 1e-12 * peak,
        "field differs by {worst:e} (peak {peak:e})"
    );
    // the exact kernel: the same grid, from the modes that grid resolves
    let exact = run(&with_response(&base, "exact"));
    let we = col(&exact, "field", "w");
    assert_eq!(we.len(), wa.len());
    assert!(we.iter().all(|w| w.is_finite()));
    assert!(we[..81].iter().all(|&w| w == 0.0), "at rest at t = 0");
    // an unbounded membrane has no modes to show
    let unbounded = with_response(&base, "exact")
        .replace("size = [200.0, 200.0]\n", "unbounded = true\n")
        .replace("at = [100.0, 100.0]\n", "");
    let err = granrs::Scene::from_toml_str(&unbounded)
        .unwrap_err()
        .to_string();
    assert!(err.contains("output.field"), "{err}");
}

#[test]
fn the_memory_plan_counts_the_kernel_and_refuses_what_does_not_fit() {
    let scene = with_response(&reference_toml(), "exact");
    let model = granrs::Scene::from_toml_str(&scene).unwrap();
    let info = granrs::compile(&model).unwrap();
    let bytes = granrs::plan::modes_bytes(&info.0, &info.1);
    // H, G, Q of 15,001 coefficients each, and the history's blocks
    assert!(bytes >= 3.0 * 15_001.0 * 8.0, "{bytes}");
    let small = edit(&scene, &[("output", "max_memory", "2e5")]);
    let err = granrs::Scene::from_toml_str(&small)
        .map_err(|e| e.to_string())
        .and_then(|s| granrs::compile(&s).map(|_| ()).map_err(|e| e.to_string()))
        .unwrap_err();
    assert!(err.contains("response kernel"), "{err}");
}

/// A bead striking an unbounded membrane or string on a stiff foundation:
/// a Klein-Gordon medium carries no wave below its cut-off w0 = sqrt(k_f
/// / rho), so an impact far slower than 1/w0 hands all its energy back and
/// the bead rebounds elastically (reflected fraction 1). With w0 a / c =
/// 60 ... 630 the exact kernels' cos(w0 tau) (membrane) and J0(w0 tau)
/// (string) turn through hundreds of radians across the patch; their
/// quadrature cuts the patch so. Before, the membrane kernel estimated its
/// own error at 8-43% here, the string's (whose check used the same space
/// rule) at 4e-15, and reflected fractions of 1.00066 (membrane) and
/// 1.0040 (string) came out without a word.
#[test]
fn a_stiff_foundation_returns_the_impact_energy() {
    for (kind, at, foundation) in [
        ("membrane", "[0.0, 0.0]", 1e2),
        ("membrane", "[0.0, 0.0]", 1e3),
        ("membrane", "[0.0, 0.0]", 1e4),
        ("string", "[0.0]", 1e2),
        ("string", "[0.0]", 1e4),
    ] {
        let out = run(&bead(
            8.0,
            &format!(
                "kind = \"{kind}\"\nload = \"disk\"\nunbounded = true\ndensity = 0.1\ntension = 0.1\nfoundation = {foundation}\npatch_radius = 2.0"
            ),
            &format!("at = {at}"),
            "method = \"iterative\"\ndt = 0.001",
            "every = 100",
        ));
        let (reflected, kernel) = (out.stat("reflected_fraction"), out.stat("kernel_error"));
        println!(
            "{kind}, foundation {foundation}: reflected {reflected:.12}, kernel error {kernel:.1e}"
        );
        assert!(kernel < 1e-11, "{kind} {foundation}: kernel error {kernel}");
        assert!(
            (reflected - 1.0).abs() < 1e-6,
            "{kind} {foundation}: reflected {reflected}"
        );
    }
}

fn bead_on_a_plate(foundation: f64) -> String {
    bead(
        4.0,
        &format!("kind = \"plate\"\nunbounded = true\ndensity = 0.1\nbending_stiffness = 0.1\nfoundation = {foundation}\nload = \"disk\"\npatch_radius = 2.0"),
        "at = [0.0, 0.0]",
        "method = \"iterative\"\ndt = 0.02",
        "every = 100",
    )
}

/// The exact plate kernel does not resolve a stiff foundation (w0 a^2 /
/// sqrt(D / rho h) = 1e3 here): its own error estimate reads ~1, and the
/// run says so in its warnings instead of handing back a reflected
/// fraction of 0.13 (an elastic bead on a bed that radiates nothing below
/// w0 should leave with all of it) as if it were a result.
#[test]
fn an_unresolved_kernel_is_a_warning() {
    let out = run(&bead_on_a_plate(1e4));
    let err = out.stat("kernel_error");
    assert!(
        err > granrs::stepper::KERNEL_ERROR_WARN,
        "kernel error {err}"
    );
    let warned = out.stats["warnings"].as_array().is_some_and(|w| {
        w.iter().any(|x| {
            x.as_str()
                .is_some_and(|s| s.contains("kernel's own error estimate"))
        })
    });
    assert!(warned, "{:?}", out.stats["warnings"]);
    // and the bead on a plate the kernel resolves (foundation 1e-3) does not warn
    let quiet = run(&bead_on_a_plate(1e-3));
    assert!(quiet.stat("kernel_error") < 1e-10);
    assert_eq!(quiet.stats["warnings"].as_array().map(Vec::len), Some(0));
}
