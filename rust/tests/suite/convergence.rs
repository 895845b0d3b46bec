//! Observed orders of the schemes (docs/numerics.md) and the adaptive
//! scheme's tolerance control, on the reference scene.

use super::common::*;

fn reference_with(method: &str, extra: &[(&str, &str, &str)]) -> granrs::solve::Output {
    let mut edits = vec![
        ("solver", "method", format!("\"{method}\"")),
        ("output", "granules", "false".into()),
        ("output", "interface", "false".into()),
    ];
    edits.extend(extra.iter().map(|(a, b, c)| (*a, *b, c.to_string())));
    let e: Vec<(&str, &str, &str)> = edits.iter().map(|(a, b, c)| (*a, *b, c.as_str())).collect();
    run(&edit(&reference_toml(), &e))
}

/// `adaptive` on the reference scene with its default largest step (the
/// scene's dt = 0.01 would cap it at 1/180 of a contact).
fn reference_adaptive(tol: &str, extra: &[(&str, &str, &str)]) -> granrs::solve::Output {
    let mut edits = vec![
        ("solver", "method", "\"adaptive\""),
        ("solver", "tolerance", tol),
        ("output", "granules", "false"),
        ("output", "interface", "false"),
    ];
    edits.extend_from_slice(extra);
    run(&edit(&reference_toml().replace("dt = 0.01\n", ""), &edits))
}

/// splitting4 is 4th order between contact events: its energy error falls
/// at least 10x from dt 0.01 to 0.005 on the reference scene (measured 15x). Steps
/// that straddle a contact onset or release err as h^2.5 (the Hertz 3/2
/// law), so over many step sizes the fitted order is ~2.5
/// (benchmarks/convergence.py, docs/accuracy.md).
#[test]
fn splitting4_gains_more_than_second_order() {
    let e: Vec<f64> = ["0.01", "0.005"]
        .iter()
        .map(|dt| reference_with("splitting4", &[("solver", "dt", dt)]).stat("energy_error"))
        .collect();
    eprintln!("splitting4 energy error at dt 0.01, 0.005: {e:?}");
    assert!(e[0] / e[1] > 10.0, "{e:?}");
    assert!(e[1] < 1e-7);
}

/// Every scheme converges to one transmitted fraction; the adaptive scheme at
/// a tight tolerance agrees with a fine splitting4 run.
#[test]
fn schemes_agree_on_the_transmitted_fraction() {
    let fine =
        reference_with("splitting4", &[("solver", "dt", "0.0025")]).stat("transmitted_fraction");
    let adaptive = reference_adaptive("1e-10", &[]);
    let a = adaptive.stat("transmitted_fraction");
    eprintln!(
        "transmitted: splitting4 dt 0.0025 {fine:.12}, adaptive 1e-10 {a:.12} ({} steps, {} rejected)",
        adaptive.stat("steps"),
        adaptive.stat("rejected_steps")
    );
    assert!((a - fine).abs() < 1e-8, "{a} vs {fine}");
    for method in ["iterative", "splitting"] {
        let errs: Vec<f64> = ["0.01", "0.005"]
            .iter()
            .map(|dt| {
                (reference_with(method, &[("solver", "dt", dt)]).stat("transmitted_fraction")
                    - fine)
                    .abs()
            })
            .collect();
        eprintln!("{method}: |transmitted - fine| at dt 0.01, 0.005: {errs:?}");
        assert!(
            errs[0] / errs[1] > 3.0,
            "{method} not second order: {errs:?}"
        );
    }
}

/// A tighter tolerance gives a smaller error; the run stays finite and ends
/// exactly at t_end.
#[test]
fn adaptive_follows_its_tolerance() {
    let loose = reference_adaptive("1e-7", &[("", "t_end", "60.0")]);
    let tight = reference_adaptive("1e-10", &[("", "t_end", "60.0")]);
    let (el, et) = (loose.stat("energy_error"), tight.stat("energy_error"));
    eprintln!(
        "adaptive energy error: tol 1e-7 {el:e} ({} steps), 1e-10 {et:e} ({} steps)",
        loose.stat("steps"),
        tight.stat("steps")
    );
    assert!(et < el / 10.0);
    assert!(tight.stat("steps") > loose.stat("steps"));
    assert_eq!(tight.stat("t_end"), 60.0);
    assert!(tight.stat("dt_min") < tight.stat("dt_max"));
}

/// The accuracy presets keep their documented energy errors on the
/// reference scene (docs/accuracy.md): balanced, the default, <= 1e-6;
/// reference (adaptive on the graded mesh, measured 8.6e-12) <= 1e-10.
#[test]
fn presets_meet_their_errors() {
    let base = reference_toml()
        .replace("method = \"iterative\"\n", "")
        .replace("dt = 0.01\n", "");
    for (preset, bound) in [("fast", 1e-3), ("balanced", 1e-6), ("reference", 1e-10)] {
        let out = run(&edit(
            &base,
            &[
                ("solver", "accuracy", &format!("\"{preset}\"")),
                ("output", "granules", "false"),
            ],
        ));
        eprintln!(
            "{preset}: {} dt {:.4e} energy error {:.2e} ({:.2} s)",
            out.stats["method"],
            out.stat("dt"),
            out.stat("energy_error"),
            out.stat("wall_seconds")
        );
        assert!(
            out.stat("energy_error") <= bound,
            "{preset}: {}",
            out.stat("energy_error")
        );
    }
}
