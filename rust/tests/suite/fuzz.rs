//! Scene fuzzing from the schema: thousands of scenes mutated key by key
//! (every key of `schema::KEYS`, with values of every type and magnitude,
//! in the right and the wrong section, for every boundary and chain kind).
//! Whatever the mutation, parsing and compiling never panic, a refusal
//! names a key, and a scene that compiles has a finite step and a memory
//! plan within its limit. A fixed seed keeps the cases the same on every
//! run (a failure prints the scene that caused it).

use super::common::*;
use serde_json::{json, Value};

/// xorshift64*: deterministic, no dependency.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
    fn pick<'a, T>(&mut self, xs: &'a [T]) -> &'a T {
        &xs[self.below(xs.len())]
    }
}

fn value(r: &mut Rng) -> Value {
    let numbers = [
        0.0, -1.0, 1.0, 0.5, 2.0, 1e-300, 1e-13, 1e-6, 1e3, 1e6, 1e12, 1e100, 1e101, 1e300, -1e300,
        3.0, 128.0, 4096.0,
    ];
    match r.below(9) {
        0 | 1 => json!(r.pick(&numbers)),
        2 => json!(*r.pick(&[
            0i64,
            1,
            2,
            3,
            7,
            64,
            1000,
            100_000,
            10_000_000,
            -5,
            i64::MAX
        ])),
        3 => json!(r.below(2) == 1),
        4 => json!(*r.pick(&[
            "membrane",
            "plate",
            "string",
            "wall",
            "free",
            "dimer",
            "custom",
            "disk",
            "point",
            "response",
            "exact",
            "modes",
            "adaptive",
            "splitting4",
            "si",
            ""
        ])),
        5 => json!([r.pick(&numbers), r.pick(&numbers)]),
        6 => json!([*r.pick(&[1i64, 2, 8, 64, 4096, 0])]),
        7 => json!({ "x": 1.0 }),
        _ => json!([]),
    }
}

fn base_scenes() -> Vec<Value> {
    let small = edit(
        &reference_toml(),
        &[
            ("", "t_end", "3.0"),
            ("chains", "granules", "4"),
            ("boundary", "modes", "[16, 16]"),
        ],
    );
    [small.clone(), on_wall(&small), free_pair_toml(0.01, 2.0)]
        .iter()
        .map(|t| serde_json::to_value(scene(t)).expect("a scene serialises"))
        .collect()
}

fn section_of(v: &mut Value, section: granrs::schema::Section) -> Option<&mut Value> {
    use granrs::schema::Section::*;
    match section {
        Top => Some(v),
        Boundary => v.get_mut("boundary"),
        Chain => v.get_mut("chains").and_then(|c| c.get_mut(0)),
        Solver => v.get_mut("solver").or(None),
        Output => v.get_mut("output"),
    }
}

#[test]
fn mutated_scenes_are_refused_with_a_key_or_compile_cleanly() {
    let mut r = Rng(0x9e37_79b9_7f4a_7c15);
    let bases = base_scenes();
    let (mut refused, mut compiled, mut ran, mut failed) = (0, 0, 0, 0);
    for case in 0..3000 {
        let mut v = r.pick(&bases).clone();
        for _ in 0..1 + r.below(3) {
            let k = r.pick(granrs::schema::KEYS);
            // the right section mostly, sometimes another one
            let section = if r.below(5) == 0 {
                r.pick(&[
                    granrs::schema::Section::Top,
                    granrs::schema::Section::Boundary,
                    granrs::schema::Section::Chain,
                    granrs::schema::Section::Output,
                ])
                .to_owned()
            } else {
                k.section
            };
            if let Some(Value::Object(t)) = section_of(&mut v, section) {
                if r.below(6) == 0 {
                    t.remove(k.name);
                } else {
                    t.insert(k.name.to_string(), value(&mut r));
                }
            }
        }
        let text = v.to_string();
        let outcome = std::panic::catch_unwind(|| {
            granrs::Scene::from_json_str(&text).and_then(|s| granrs::compile(&s).map(|c| (s, c)))
        });
        match outcome {
            Err(_) => panic!("case {case} panicked: {text}"),
            Ok(Err(e)) => {
                refused += 1;
                assert!(
                    !e.key.is_empty() || e.message.starts_with("not valid"),
                    "case {case}: refusal without a key: {e}\n{text}"
                );
            }
            Ok(Ok((_, (model, solver)))) => {
                compiled += 1;
                assert!(
                    solver.dt.is_finite() && solver.dt > 0.0,
                    "case {case}: dt {}",
                    solver.dt
                );
                let fixed = granrs::plan::fixed_bytes(&model, &solver);
                assert!(
                    fixed <= model.output.max_memory,
                    "case {case}: plan {fixed} over the limit\n{text}"
                );
                // small enough to run here: it finishes with finite tables
                // or stops with a RunError, never a panic or a NaN
                let work = solver.steps as f64 * (model.granules() + model.modes() + 10) as f64;
                if work < 2e7 && granrs::plan::check_in_memory(&model, &solver).is_ok() {
                    let run = std::panic::catch_unwind(|| {
                        granrs::run(&model, &solver, &mut granrs::Silent)
                    });
                    match run {
                        Err(_) => panic!("case {case}: the run panicked\n{text}"),
                        Ok(Ok(out)) => {
                            ran += 1;
                            for t in &out.tables {
                                for c in &t.columns {
                                    if let granrs::record::ColumnData::F64(x) = &c.data {
                                        assert!(
                                            x.iter().all(|y| y.is_finite()),
                                            "case {case}: non-finite {}.{}\n{text}",
                                            t.name,
                                            c.name
                                        );
                                    }
                                }
                            }
                        }
                        Ok(Err(_)) => failed += 1,
                    }
                }
            }
        }
    }
    eprintln!("3000 cases: {refused} refused with a key, {compiled} compiled ({ran} ran with finite tables, {failed} stopped with a RunError)");
    assert!(
        refused > 100 && compiled > 100,
        "the mutations reach both outcomes"
    );
}
