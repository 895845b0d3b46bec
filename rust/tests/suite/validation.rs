//! Every refusal rule of docs/scene.md: the scene is refused before any work
//! starts, and the message names the key.

use super::common::*;

fn refused(toml: &str) -> granrs::SceneError {
    match granrs::Scene::from_toml_str(toml).and_then(|s| granrs::compile(&s).map(|_| ())) {
        Ok(()) => panic!("scene was accepted:\n{toml}"),
        Err(e) => e,
    }
}

fn expect(edits: &[(&str, &str, &str)], key: &str, words: &str) {
    let e = refused(&edit(&reference_toml(), edits));
    assert_eq!(e.key, key, "wrong key for {edits:?}: {e}");
    assert!(
        e.to_string().contains(words),
        "message for {edits:?} lacks '{words}': {e}"
    );
}

#[test]
fn reference_scene_is_accepted() {
    granrs::compile(&scene(&reference_toml())).unwrap();
}

#[test]
fn unknown_keys() {
    expect(&[("", "colour", "1")], "colour", "unknown field");
    expect(
        &[("boundary", "tenshun", "0.1")],
        "boundary.tenshun",
        "unknown field",
    );
    expect(
        &[("chains", "mass", "1.0")],
        "chains.0.mass",
        "unknown field",
    );
    expect(&[("solver", "step", "0.1")], "solver.step", "unknown field");
    expect(
        &[("output", "fields", "true")],
        "output.fields",
        "unknown field",
    );
}

#[test]
fn unknown_names() {
    expect(
        &[("boundary", "kind", "\"drum\"")],
        "boundary.kind",
        "unknown variant",
    );
    expect(
        &[("solver", "method", "\"euler\"")],
        "solver.method",
        "unknown variant",
    );
    expect(
        &[("chains", "kind", "\"trimer\"")],
        "chains.0.kind",
        "unknown variant",
    );
    expect(&[("", "units", "\"cgs\"")], "units", "unknown variant");
}

#[test]
fn wrong_types() {
    expect(&[("", "t_end", "\"long\"")], "t_end", "invalid type");
    expect(
        &[("chains", "granules", "2.5")],
        "chains.0.granules",
        "invalid type",
    );
    expect(
        &[("boundary", "size", "200.0")],
        "boundary.size",
        "invalid type",
    );
    expect(
        &[("output", "energy", "1")],
        "output.energy",
        "invalid type",
    );
}

#[test]
fn missing_required_keys() {
    let no_chains = reference_toml()
        .split("[[chains]]")
        .next()
        .unwrap()
        .to_string()
        + "\n[solver]\ndt = 0.01\n";
    let e = refused(&no_chains);
    assert_eq!(e.key, "chains", "{e}");
    let no_t_end = reference_toml().replace("t_end = 150.0", "");
    assert!(refused(&no_t_end).to_string().contains("t_end"));
    let no_size = reference_toml().replace("size = [200.0, 200.0]", "");
    assert_eq!(refused(&no_size).key, "boundary.size");
    let no_tension = reference_toml().replace("tension = 0.1", "");
    assert_eq!(refused(&no_tension).key, "boundary.tension");
    let no_eps = reference_toml().replace("mass_ratio = 0.5", "");
    assert_eq!(refused(&no_eps).key, "chains.0.mass_ratio");
    // a point load needs its mode count; a disk load leaves it to the preset
    let no_modes = reference_toml()
        .replace("modes = [128, 128]", "")
        .replace("load = \"disk\"", "load = \"point\"");
    assert_eq!(refused(&no_modes).key, "boundary.modes");
    let preset = edit(
        &reference_toml().replace("modes = [128, 128]", "merge_degenerate = false"),
        &[("solver", "accuracy", "\"fast\"")],
    );
    let (m, _) = granrs::compile(&scene(&preset)).unwrap();
    // kappa_max a = 6 with a = 2 on 200 x 200: counts ceil(3/sqrt(2) * 200/pi) = 136, odd-odd kept
    assert_eq!(
        m.modes(),
        68 * 68,
        "fast preset: kappa_max a = 6 on the reference membrane"
    );
    let no_patch = reference_toml().replace("patch_radius = 2.0", "");
    assert_eq!(refused(&no_patch).key, "boundary.patch_radius");
    let plate = edit(&reference_toml(), &[("boundary", "kind", "\"plate\"")]);
    let e = refused(&plate);
    assert_eq!(e.key, "boundary.tension", "a plate takes no tension: {e}");
    assert!(
        e.message.contains("plate") && e.message.contains("bending_stiffness"),
        "names the kind and what it takes: {e}"
    );
    let plate = edit(
        &reference_toml().replace("tension = 0.1\n", ""),
        &[("boundary", "kind", "\"plate\"")],
    );
    assert_eq!(refused(&plate).key, "boundary.bending_stiffness");
    let custom = edit(&reference_toml(), &[("chains", "kind", "\"custom\"")]);
    assert_eq!(
        refused(&custom).key,
        "chains.0.first",
        "a custom chain takes no dimer keys"
    );
}

#[test]
fn non_positive_quantities() {
    expect(&[("", "t_end", "-1.0")], "t_end", "> 0");
    expect(
        &[("chains", "heavy_mass", "0.0")],
        "chains.0.heavy_mass",
        "> 0",
    );
    expect(
        &[("chains", "stiffness", "-1.0")],
        "chains.0.stiffness",
        "> 0",
    );
    expect(
        &[("chains", "boundary_stiffness", "0.0")],
        "chains.0.boundary_stiffness",
        "> 0",
    );
    expect(
        &[("chains", "mass_ratio", "0.0")],
        "chains.0.mass_ratio",
        "(0, 1]",
    );
    expect(
        &[("chains", "mass_ratio", "1.5")],
        "chains.0.mass_ratio",
        "(0, 1]",
    );
    expect(
        &[("chains", "granules", "0")],
        "chains.0.granules",
        "from 1",
    );
    expect(
        &[("chains", "velocity", "-1.0")],
        "chains.0.velocity",
        ">= 0",
    );
    expect(
        &[("chains", "velocity", "0.0")],
        "chains.0.velocity",
        "no chain is excited",
    );
    expect(
        &[("boundary", "size", "[200.0, -1.0]")],
        "boundary.size.1",
        "> 0",
    );
    expect(
        &[("boundary", "size", "[200.0]")],
        "boundary.size",
        "takes 2",
    );
    expect(&[("boundary", "density", "0.0")], "boundary.density", "> 0");
    expect(
        &[("boundary", "tension", "-0.1")],
        "boundary.tension",
        "> 0",
    );
    expect(
        &[("boundary", "foundation", "-1.0")],
        "boundary.foundation",
        ">= 0",
    );
    expect(
        &[("boundary", "modes", "[0, 10]")],
        "boundary.modes.0",
        "from 1",
    );
    expect(
        &[("boundary", "patch_radius", "0.0")],
        "boundary.patch_radius",
        "> 0",
    );
    expect(
        &[("boundary", "patch_radius", "150.0")],
        "boundary.patch_radius",
        "smaller than half",
    );
    expect(&[("solver", "dt", "0.0")], "solver.dt", "> 0");
    expect(&[("output", "every", "0")], "output.every", "from 1");
    expect(
        &[("chains", "gaps", "[0.1]")],
        "chains.0.gaps",
        "has 19 contacts",
    );
    expect(
        &[("chains", "boundary_gap", "-0.1")],
        "chains.0.boundary_gap",
        ">= 0",
    );
    let custom = edit(
        &reference_toml(),
        &[
            ("chains", "kind", "\"custom\""),
            ("chains", "mass_ratio", "1.0"),
        ],
    )
    .replace("mass_ratio = 1.0", "masses = [1.0, -2.0]")
    .replace("first = \"heavy\"\n", "")
    .replace("heavy_mass = 1.0\n", "")
    .replace("granules = 20\n", "");
    assert_eq!(refused(&custom).key, "chains.0.masses.1");
}

#[test]
fn contact_points_outside_the_boundary() {
    expect(
        &[("chains", "at", "[250.0, 100.0]")],
        "chains.0.at.0",
        "inside the boundary",
    );
    expect(
        &[("chains", "at", "[100.0, 0.0]")],
        "chains.0.at.1",
        "inside the boundary",
    );
    // the disk load must lie inside: 1.0 from the edge with radius 2.0
    expect(
        &[("chains", "at", "[1.0, 100.0]")],
        "chains.0.at.0",
        "load patch",
    );
    expect(&[("chains", "at", "[100.0]")], "chains.0.at", "coordinates");
}

/// The reference scene on the response boundary (exact kernel), `t_end`
/// long: the modes' keys go, the rest stays.
fn on_response(toml: &str) -> String {
    edit(toml, &[("boundary", "representation", "\"response\"")])
        .replace("modes = [128, 128]\n", "")
}

/// A disk load exactly touching the boundary's edge is one rule on both
/// representations: it runs on modes and on the response boundary (the
/// kernel's image of it touches it), and a disk past the edge is refused
/// on both under the contact point's key.
#[test]
fn a_disk_touching_the_edge_is_one_rule_on_both_representations() {
    let modes = edit(
        &reference_toml(),
        &[("", "t_end", "5.0"), ("chains", "at", "[2.0, 100.0]")],
    );
    for toml in [modes.clone(), on_response(&modes)] {
        let out = granrs::simulate(&scene(&toml)).unwrap_or_else(|e| panic!("{e}\n{toml}"));
        assert!(out.stat("energy_error") < 1e-4, "{:?}", out.stats);
        let past = edit(&toml, &[("chains", "at", "[1.5, 100.0]")]);
        let e = refused(&past);
        assert_eq!(e.key, "chains.0.at.0", "{e}");
        assert!(e.to_string().contains("inside the boundary"), "{e}");
    }
}

/// Two chains whose disks overlap: a mode sum takes them, the exact response
/// kernel does not - refused under the later chain's contact point.
#[test]
fn overlapping_patches_on_a_response_boundary_name_the_later_chain() {
    let second = "[[chains]]\nkind = \"homogeneous\"\ngranules = 3\nheavy_mass = 1.0\nstiffness = 1.0\nboundary_stiffness = 1.0\nat = AT\nvelocity = 0.5\n\n[solver]";
    let two = |at: &str| {
        edit(&reference_toml(), &[("", "t_end", "5.0")])
            .replace("[solver]", &second.replace("AT", at))
    };
    let same = two("[100.0, 100.0]");
    granrs::compile(&scene(&same)).unwrap_or_else(|e| panic!("modes refused: {e}"));
    let e = refused(&on_response(&same));
    assert_eq!(e.key, "chains.1.at", "{e}");
    assert!(e.to_string().contains("overlaps that of chains.0"), "{e}");
    // disks that touch are apart
    granrs::compile(&scene(&on_response(&two("[104.0, 100.0]"))))
        .unwrap_or_else(|e| panic!("touching disks refused: {e}"));
}

#[test]
fn a_step_the_scheme_cannot_take() {
    let e = refused(&edit(&reference_toml(), &[("solver", "dt", "0.5")]));
    assert_eq!(e.key, "solver.dt");
    assert!(e.message.contains("largest safe step"), "{e}");
    // the message's step is accepted
    let safe: f64 = e
        .message
        .split("largest safe step is ")
        .nth(1)
        .unwrap()
        .trim()
        .parse()
        .unwrap();
    let ok = edit(&reference_toml(), &[("solver", "dt", &format!("{safe:e}"))]);
    granrs::compile(&scene(&ok)).unwrap();
}

#[test]
fn output_that_the_boundary_cannot_give() {
    let e = refused(&edit(
        &on_wall(&reference_toml()),
        &[("output", "field", "true")],
    ));
    assert_eq!(e.key, "output.field", "{e}");
    assert!(e.message.contains("no field"), "{e}");
    expect(
        &[
            ("output", "field", "true"),
            ("output", "field_grid", "[1, 64]"),
        ],
        "output.field_grid.0",
        "from 2",
    );
}
