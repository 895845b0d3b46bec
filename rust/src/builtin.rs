//! Built-in scenes, shipped as TOML so that `granrs show NAME` prints exactly
//! what runs. Each file's first line is a comment that says in one line what
//! the scene is: `granrs scenes` lists it beside the name.

pub const SCENES: &[(&str, &str)] = &[
    ("reference", include_str!("../scenes/reference.toml")),
    ("paper", include_str!("../scenes/paper.toml")),
    ("two_chains", include_str!("../scenes/two_chains.toml")),
    ("string", include_str!("../scenes/string.toml")),
    ("plate", include_str!("../scenes/plate.toml")),
    ("wall", include_str!("../scenes/wall.toml")),
    (
        "precompressed",
        include_str!("../scenes/precompressed.toml"),
    ),
    ("damped_dimer", include_str!("../scenes/damped_dimer.toml")),
];

pub fn get(name: &str) -> Option<&'static str> {
    SCENES.iter().find(|(n, _)| *n == name).map(|(_, s)| *s)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Scene;

    #[test]
    fn every_builtin_scene_is_valid_named_and_described() {
        for (name, text) in SCENES {
            let scene = Scene::from_toml_str(text).unwrap_or_else(|e| panic!("{name}: {e}"));
            crate::compile(&scene).unwrap_or_else(|e| panic!("{name} does not compile: {e}"));
            let first = text.lines().next().unwrap_or_default();
            // one line of `granrs scenes`, beside the name
            assert!(
                first.starts_with("# ") && first.len() > 2,
                "{name}: no description line"
            );
            assert!(
                first.len() <= 80,
                "{name}: description longer than 80 characters"
            );
            assert!(
                text.contains(&format!("name = \"{name}\"")),
                "{name}: the scene's name key is not its built-in name"
            );
        }
    }
}
