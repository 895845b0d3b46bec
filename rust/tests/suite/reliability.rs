//! Every reproducer of the hostile-user trials ends in a clean refusal that
//! names its key, or in a finished run - within seconds, without a panic,
//! a hang or an allocation failure. Each case is the reference scene with
//! t_end = 6 and 4 granules plus the edit shown.

use super::common::*;

fn small() -> String {
    edit(
        &reference_toml(),
        &[("", "t_end", "6.0"), ("chains", "granules", "4")],
    )
}

/// Compile (and run, if accepted) an edited scene; the refusal, if any.
fn outcome(toml: &str) -> Result<granrs::solve::Output, granrs::Error> {
    let scene = granrs::Scene::from_toml_str(toml)?;
    granrs::simulate(&scene)
}

fn refused_with(toml: &str, key: &str) -> granrs::SceneError {
    match outcome(toml) {
        Err(granrs::Error::Scene(e)) => {
            assert_eq!(e.key, key, "refused with the wrong key: {e}");
            e
        }
        Err(e) => panic!("failed instead of being refused: {e}"),
        Ok(_) => panic!("accepted:\n{toml}"),
    }
}

fn finite_run(toml: &str) -> granrs::solve::Output {
    let out = outcome(toml).unwrap_or_else(|e| panic!("{e}"));
    for t in &out.tables {
        for c in &t.columns {
            if let granrs::record::ColumnData::F64(v) = &c.data {
                assert!(
                    v.iter().all(|x| x.is_finite()),
                    "non-finite {}.{}",
                    t.name,
                    c.name
                );
            }
        }
    }
    out
}

#[test]
fn frequencies_that_overflow_are_refused() {
    // omega^2 = k_f / rho = 1e200 and above overflows the energies of a mode
    refused_with(
        &edit(&small(), &[("boundary", "foundation", "1e100")])
            .replace("density = 0.1", "density = 1e-100")
            .replace("tension = 0.1", "tension = 1e-100"),
        "boundary.foundation",
    );
    refused_with(
        &edit(&small(), &[("boundary", "foundation", "1e308")]),
        "boundary.foundation",
    );
    refused_with(
        &edit(&small(), &[("boundary", "tension", "1e300")]),
        "boundary.tension",
    );
    // large but representable: a very stiff membrane runs (it acts as a wall)
    finite_run(&edit(&small(), &[("boundary", "tension", "1e30")]));
    finite_run(&edit(&small(), &[("boundary", "density", "1e-12")]));
}

#[test]
fn omega_max_is_bounded_like_counts() {
    let t = small().replace("modes = [128, 128]", "omega_max = 1000.0");
    let e = refused_with(&t, "boundary.omega_max");
    assert!(e.message.contains("modes"), "{e}");
    let t = small().replace("modes = [128, 128]", "omega_max = 1e300");
    refused_with(&t, "boundary.omega_max");
}

#[test]
fn tolerances_that_cannot_be_met_are_refused() {
    let t = edit(&small(), &[("solver", "method", "\"adaptive\"")])
        .replace("dt = 0.01", "tolerance = 1e-300");
    let e = refused_with(&t, "solver.tolerance");
    assert_eq!(
        e.allowed.as_deref(),
        Some("a number in [1e-13, 1e-1]"),
        "{e}"
    );
}

#[test]
fn plans_above_the_memory_limit_are_refused_before_allocating() {
    // 9 snapshots of 4096 x 4096 points, 32 B each: 4.8 GB
    let field = edit(
        &small(),
        &[
            ("", "t_end", "8.0"),
            ("output", "field", "true"),
            ("output", "field_grid", "[4096, 4096]"),
        ],
    );
    let e = refused_with(&field, "output.field_every");
    assert!(e.message.contains("max_memory"), "{e}");
    // the whole run's tables in memory: refused (a streamed run is not)
    let long = edit(
        &reference_toml(),
        &[("", "t_end", "1e6"), ("output", "every", "1")],
    );
    let e = refused_with(&long, "output.granules");
    assert!(e.message.contains("GB"), "{e}");
    // modes beyond the limit the user set
    refused_with(
        &edit(&small(), &[("output", "max_memory", "1e5")]),
        "boundary.modes",
    );
}

#[test]
fn preset_mode_counts_cannot_overflow() {
    let preset = small()
        .replace("modes = [128, 128]\n", "")
        .replace("method = \"iterative\"\n", "")
        .replace("dt = 0.01\n", "");
    refused_with(
        &preset.replace("patch_radius = 2.0", "patch_radius = 1e-300"),
        "boundary.modes",
    );
    // on the response path such a disk has no kernel in floating point (an
    // impulse would move it infinitely fast): refused, not run into NaN
    refused_with(
        &preset
            .replace("patch_radius = 2.0", "patch_radius = 1e-300")
            .replace(
                "kind = \"membrane\"",
                "kind = \"membrane\"\nrepresentation = \"response\"",
            ),
        "boundary.kernel",
    );
    let huge = preset
        .replace("size = [200.0, 200.0]", "size = [1e300, 1e300]")
        .replace("at = [100.0, 100.0]", "at = [5e299, 5e299]");
    refused_with(&huge, "boundary.size.0");
    let huge = preset
        .replace("size = [200.0, 200.0]", "size = [1e90, 1e90]")
        .replace("at = [100.0, 100.0]", "at = [5e89, 5e89]");
    // as modes, the preset's rule asks for more than can be counted
    refused_with(
        &huge.replace(
            "kind = \"membrane\"",
            "kind = \"membrane\"\nrepresentation = \"modes\"",
        ),
        "boundary.modes",
    );
    // left to the preset it is the exact boundary, which needs no modes
    let out = finite_run(&huge);
    assert_eq!(out.stats["boundary_kind"], "response");
}

#[test]
fn keys_that_would_do_nothing_are_refused() {
    let cases: &[(&str, &str)] = &[
        (
            "boundary.bending_stiffness",
            "[boundary]\nbending_stiffness = 1.0",
        ),
        ("solver.tolerance", "[solver]\ntolerance = 1e-8"),
        ("solver.mollify", "[solver]\nmollify = true"),
        ("output.field_grid", "[output]\nfield_grid = [8, 8]"),
        ("chains.0.radius", "[[chains]]\nradius = 0.01"),
    ];
    for (key, insert) in cases {
        let (section, line) = insert.split_once('\n').unwrap();
        let section = section.trim_matches(|c| c == '[' || c == ']');
        let (k, v) = line.split_once(" = ").unwrap();
        refused_with(&edit(&small(), &[(section, k, v)]), key);
    }
    // every boundary key and the contact point on a wall
    let wall = on_wall(&small());
    refused_with(
        &edit(&wall, &[("boundary", "tension", "-5")]),
        "boundary.tension",
    );
    refused_with(
        &edit(&wall, &[("chains", "at", "[1.0, 1.0]")]),
        "chains.0.at",
    );
    // a free end has no boundary contact
    let free = wall
        .replace("kind = \"wall\"", "kind = \"free\"")
        .replace("interface = true\n", "");
    refused_with(
        &edit(&free, &[("chains", "boundary_stiffness", "2.0")]),
        "chains.0.boundary_stiffness",
    );
    // accuracy with nothing left to choose
    refused_with(
        &edit(&small(), &[("solver", "accuracy", "\"fast\"")]),
        "solver.accuracy",
    );
    // SI-only keys in a scaled scene
    refused_with(
        &edit(&small(), &[("boundary", "youngs_modulus", "1e9")]),
        "boundary.youngs_modulus",
    );
}

#[test]
fn a_refusal_lists_what_the_kind_takes() {
    let e = refused_with(
        &edit(&on_wall(&small()), &[("boundary", "size", "[1.0, 1.0]")]),
        "boundary.size",
    );
    assert!(
        e.message.contains("wall")
            && e.message.contains("`kind`")
            && !e.message.contains("youngs_modulus"),
        "{e}"
    );
    assert!(e.allowed.is_some());
}

#[test]
fn normalized_scenes_validate_again() {
    // what the engine writes back (defaults filled) must be accepted as is
    for toml in [
        reference_toml(),
        on_wall(&small()),
        free_pair_toml(0.01, 1.0),
    ] {
        let s = scene(&toml);
        let again = granrs::Scene::from_json_str(&s.to_json())
            .unwrap_or_else(|e| panic!("{e}\n{}", s.to_json()));
        assert_eq!(s, again);
        let again = granrs::Scene::from_toml_str(&s.to_toml())
            .unwrap_or_else(|e| panic!("{e}\n{}", s.to_toml()));
        assert_eq!(s, again);
    }
}
