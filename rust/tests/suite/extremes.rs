//! Stability at the extremes of every parameter (issue 3): each case must
//! finish with finite results and a bounded energy error, and go to the
//! physically right limit where there is one. Bigger cases live in
//! benchmarks/extremes.py.

use super::common::*;

fn small_membrane(extra: &[(&str, &str, &str)]) -> String {
    let mut e = vec![
        ("boundary", "modes", "[32, 32]"),
        ("", "t_end", "100.0"),
        ("output", "granules", "false"),
    ];
    e.extend_from_slice(extra);
    edit(&reference_toml(), &e)
}

fn check(out: &granrs::solve::Output, bound: f64, what: &str) {
    let tr = out.stat("transmitted_fraction");
    let rf = out.stat("reflected_fraction");
    let ifc = out.stat("interface_fraction");
    let err = out.stat("energy_error");
    eprintln!("{what}: transmitted {tr:.4e} reflected {rf:.4e} energy error {err:.2e}");
    assert!(
        tr.is_finite() && rf.is_finite() && err.is_finite(),
        "{what}: non-finite summary"
    );
    assert!(err < bound, "{what}: energy error {err:e} over {bound:e}");
    assert!(
        (tr + rf + ifc - 1.0).abs() < 10.0 * bound,
        "{what}: partition does not add up"
    );
    for t in &out.tables {
        for c in &t.columns {
            if let granrs::record::ColumnData::F64(v) = &c.data {
                assert!(
                    v.iter().all(|x| x.is_finite()),
                    "{what}: non-finite {}.{}",
                    t.name,
                    c.name
                );
            }
        }
    }
}

#[test]
fn mass_ratios_down_to_1e_3_and_light_first() {
    for eps in ["1e-3", "1e-2", "0.1", "1.0"] {
        for first in ["\"heavy\"", "\"light\""] {
            // no explicit step: the preset resolves the light granules' faster contacts
            let t = small_membrane(&[
                ("chains", "mass_ratio", eps),
                ("chains", "first", first),
                ("solver", "dt", "REMOVE"),
            ])
            .replace("dt = REMOVE", "");
            check(&run(&t), 1e-4, &format!("eps {eps} first {first}"));
        }
    }
}

#[test]
fn foundations_absent_tiny_and_huge() {
    for kf in ["0.0", "1e-12", "1e-3", "1e6"] {
        check(
            &run(&small_membrane(&[("boundary", "foundation", kf)])),
            1e-4,
            &format!("k_f {kf}"),
        );
    }
}

#[test]
fn tension_density_and_bending_over_six_decades() {
    for x in ["1e-3", "1e-1", "10.0", "1e3"] {
        check(
            &run(&small_membrane(&[("boundary", "tension", x)])),
            1e-4,
            &format!("tension {x}"),
        );
        check(
            &run(&small_membrane(&[("boundary", "density", x)])),
            1e-4,
            &format!("density {x}"),
        );
        let plate = small_membrane(&[
            ("boundary", "kind", "\"plate\""),
            ("boundary", "bending_stiffness", x),
        ])
        .replace("tension = 0.1\n", "");
        check(&run(&plate), 1e-4, &format!("plate D {x}"));
    }
}

/// 20000 string modes with omega_max * dt = 19.7 >> pi: plain kicks resonate
/// with the modes and the energy error explodes; the mollified splitting
/// (the default) is cured and agrees with the implicit iterative scheme.
#[test]
fn many_modes_far_beyond_pi_over_dt() {
    let toml = r#"
units = "scaled"
t_end = 100.0
[boundary]
kind = "string"
size = [100.0]
density = 1.0
tension = 1.0
foundation = 0.01
modes = [20000]
load = "point"
[[chains]]
kind = "dimer"
granules = 10
mass_ratio = 0.5
velocity = 1.0
boundary_stiffness = 1.0
at = [37.0]
[solver]
dt = 0.0314159
[output]
every = 100
"#;
    let with = |extra: &str| toml.replace("dt = 0.0314159", &format!("dt = 0.0314159\n{extra}"));
    let implicit = run(&with("method = \"iterative\""));
    check(&implicit, 1e-3, "iterative, 20000 modes");
    let plain = granrs::simulate(&scene(&with("method = \"splitting\"\nmollify = false")));
    match &plain {
        Err(e) => eprintln!("unmollified splitting: {e}"),
        Ok(o) => eprintln!(
            "unmollified splitting: energy error {:e}",
            o.stat("energy_error")
        ),
    }
    assert!(
        plain.is_err() || plain.as_ref().unwrap().stat("energy_error") > 1e-2,
        "expected the resonance"
    );
    for m in ["splitting", "splitting4"] {
        let out = run(&with(&format!("method = \"{m}\"")));
        check(&out, 1e-3, &format!("mollified {m}"));
        let d = (out.stat("transmitted_fraction") - implicit.stat("transmitted_fraction")).abs();
        assert!(d < 2e-3, "{m}: transmitted differs from iterative by {d}");
    }
}

#[test]
fn si_impact_velocities_from_1e_4_to_1e4() {
    for v in ["1e-4", "1e-2", "1.0", "1e2", "1e4"] {
        let t = format!(
            r#"
units = "si"
t_end = {t_end}
[boundary]
kind = "membrane"
size = [0.3, 0.3]
density = 2.0
tension = 500.0
foundation = 1e5
modes = [24, 24]
[[chains]]
kind = "dimer"
granules = 10
radius = 0.005
light_radius = 0.004
density = 7800.0
youngs_modulus = 2e11
poisson_ratio = 0.3
boundary_stiffness = 5e9
velocity = {v}
[solver]
accuracy = "balanced"
"#,
            t_end = 2e-3
        )
        .replace("[solver]", "[solver]\n");
        let t = t.replace("modes = [24, 24]", "modes = [24, 24]\npatch_radius = 5e-4");
        check(&run(&t), 1e-4, &format!("SI V0 = {v} m/s"));
    }
}

#[test]
fn contact_one_patch_radius_from_an_edge() {
    let t = small_membrane(&[("chains", "at", "[2.0, 100.0]")]);
    check(&run(&t), 1e-4, "disk touching the edge");
}

#[test]
fn one_granule_and_ten_thousand() {
    check(
        &run(&small_membrane(&[("chains", "granules", "1")])),
        1e-4,
        "N = 1",
    );
    let big = small_membrane(&[
        ("chains", "granules", "10000"),
        ("", "t_end", "50.0"),
        ("output", "every", "100"),
    ]);
    check(&run(&big), 1e-4, "N = 10000");
}

/// The guards: an energy error over the configured bound stops the run with
/// a message naming time and bound; an impact energy that overflows is
/// refused; nothing reaches a table as NaN.
#[test]
fn guards_stop_bad_runs() {
    let t = edit(
        &reference_toml(),
        &[
            ("solver", "max_energy_error", "1e-9"),
            ("output", "granules", "false"),
        ],
    );
    let e = granrs::simulate(&scene(&t)).unwrap_err().to_string();
    assert!(
        e.contains("exceeded solver.max_energy_error") && e.contains("at t ="),
        "{e}"
    );
    let huge = edit(&reference_toml(), &[("chains", "velocity", "1e200")]);
    let e = granrs::Scene::from_toml_str(&huge).and_then(|s| granrs::compile(&s).map(|_| ()));
    assert!(e.is_err(), "an overflowing impact energy must be refused");
}
