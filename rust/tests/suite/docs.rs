//! docs/scene.md is generated from the schema's key table, so the page
//! cannot drift from what the engine accepts. Regenerate with
//! `GRANRS_WRITE_DOCS=1 cargo test --lib suite::docs::`.

use std::path::PathBuf;

const MARK: &str = "<!-- generated from rust/src/schema.rs";

#[test]
fn scene_reference_matches_the_schema() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../docs/scene.md");
    let text = std::fs::read_to_string(&path).expect("docs/scene.md");
    let cut = text.find(MARK).expect("the generated-part marker");
    let line_end = cut + text[cut..].find('\n').expect("marker line") + 1;
    let expected = format!(
        "{}{}",
        &text[..line_end],
        granrs::schema::reference_markdown()
    );
    if std::env::var_os("GRANRS_WRITE_DOCS").is_some() {
        std::fs::write(&path, &expected).expect("write docs/scene.md");
        return;
    }
    assert!(
        text == expected,
        "docs/scene.md is out of date: run GRANRS_WRITE_DOCS=1 cargo test --lib suite::docs::"
    );
}

#[test]
fn every_schema_key_is_documented() {
    for k in granrs::schema::KEYS {
        assert!(!k.doc.is_empty(), "{} has no doc", k.name);
    }
}
