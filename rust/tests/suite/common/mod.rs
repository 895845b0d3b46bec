#![allow(dead_code)]
use granrs::solve::Output;
use granrs::Scene;

/// A 40 x 40 membrane on its 16 x 16 lowest modes, disk load of radius 2:
/// the small damped and driven cases' boundary (no trailing newline).
pub const MEMBRANE_16: &str = r#"[boundary]
kind = "membrane"
size = [40.0, 40.0]
density = 0.1
tension = 0.1
modes = [16, 16]
patch_radius = 2.0"#;

/// The reference scene as the paper integrates it (the built-in `paper`:
/// iterative, dt = 0.01, 128 x 128 modes), which the tests edit.
pub fn reference_toml() -> String {
    granrs::builtin::get("paper").unwrap().to_string()
}

/// The reference scene with `key = value` lines replaced (first match of
/// `key = ` at the start of a line, after the `[section]` header if given).
pub fn edit(toml: &str, edits: &[(&str, &str, &str)]) -> String {
    let mut lines: Vec<String> = toml.lines().map(String::from).collect();
    for (section, key, value) in edits {
        let mut in_section = section.is_empty();
        let mut done = false;
        for line in lines.iter_mut() {
            let t = line.trim();
            if t.starts_with('[') {
                in_section = t.trim_matches(|c| c == '[' || c == ']') == *section;
                continue;
            }
            if in_section
                && (t.starts_with(&format!("{key} =")) || t.starts_with(&format!("{key}=")))
            {
                *line = format!("{key} = {value}");
                done = true;
                break;
            }
        }
        if !done {
            // add the key to the section
            let pos = lines
                .iter()
                .position(|l| {
                    l.trim().trim_matches(|c| c == '[' || c == ']') == *section
                        && l.trim().starts_with('[')
                })
                .map(|p| p + 1)
                .unwrap_or(0);
            lines.insert(pos, format!("{key} = {value}"));
        }
    }
    lines.join("\n")
}

/// A scene with its boundary replaced by a rigid wall: the boundary table
/// holds only its kind, and the chains lose their contact points (a wall
/// takes neither).
pub fn on_wall(toml: &str) -> String {
    let mut out = Vec::new();
    let mut section = String::new();
    for line in toml.lines() {
        let t = line.trim();
        if t.starts_with('[') {
            section = t.trim_matches(|c| c == '[' || c == ']').to_string();
            out.push(line.to_string());
            if section == "boundary" {
                out.push("kind = \"wall\"".to_string());
            }
            continue;
        }
        let drop = (section == "boundary" && !t.starts_with('#') && !t.is_empty())
            || (section == "chains" && t.starts_with("at ="));
        if !drop {
            out.push(line.to_string());
        }
    }
    out.join("\n")
}

pub fn scene(toml: &str) -> Scene {
    Scene::from_toml_str(toml).unwrap_or_else(|e| panic!("scene refused: {e}\n{toml}"))
}

pub fn run(toml: &str) -> Output {
    granrs::simulate(&scene(toml)).unwrap_or_else(|e| panic!("run failed: {e}"))
}

pub fn col<'a>(out: &'a Output, table: &str, column: &str) -> &'a [f64] {
    out.table(table)
        .unwrap_or_else(|| panic!("no {table} table"))
        .f64(column)
        .unwrap_or_else(|| panic!("no column {column}"))
}

/// A chain-only scene: `n` granules of a homogeneous chain with a free end.
pub fn free_pair_toml(dt: f64, t_end: f64) -> String {
    format!(
        r#"
units = "scaled"
t_end = {t_end}
[boundary]
kind = "free"
[[chains]]
kind = "homogeneous"
granules = 2
heavy_mass = 1.0
stiffness = 1.0
velocity = 1.0
[solver]
dt = {dt}
[output]
every = 1
granules = true
"#
    )
}

/// The graded and adaptive tests' dimer: 20 granules, heavy first, mass
/// ratio 0.5, V0 = 1, on `boundary` ("free" or "wall"), every step
/// recorded; `solver` is the [solver] table's lines.
pub fn dimer20_toml(boundary: &str, solver: &str, t_end: f64) -> String {
    let bk = if boundary == "wall" {
        "boundary_stiffness = 1.0"
    } else {
        ""
    };
    format!(
        r#"
units = "scaled"
t_end = {t_end}
[boundary]
kind = "{boundary}"
[[chains]]
kind = "dimer"
granules = 20
mass_ratio = 0.5
first = "heavy"
heavy_mass = 1.0
stiffness = 1.0
{bk}
velocity = 1.0
[solver]
{solver}
[output]
every = 1
granules = false
"#
    )
}

/// A unit bead (mass and Hertz constant 1) striking its boundary at speed
/// 1, to `t_end`: `boundary` and `chain` are extra lines of those tables
/// (`chain` e.g. its contact law or `at`), `solver` and `output` whole
/// tables' lines.
pub fn bead(t_end: f64, boundary: &str, chain: &str, solver: &str, output: &str) -> String {
    format!(
        r#"
t_end = {t_end}
[boundary]
{boundary}
[[chains]]
kind = "homogeneous"
granules = 1
heavy_mass = 1.0
stiffness = 1.0
velocity = 1.0
{chain}
[solver]
{solver}
[output]
{output}
"#
    )
}
