//! Where a sweep point's time goes besides its steps, in the core alone
//! (no Python): `cargo run --release --example sweep_overhead -- [points]`.
//!
//! The points are those of `benchmarks/sweep_efficiency.py --scale` (a
//! 20-granule dimer on a wall, t_end 20, splitting at dt 0.01; mass ratio x
//! velocity). Each phase of a point is timed on one thread: the grid's edit,
//! parsing and validating the scene, compiling it, the run (of which its
//! stepping loop is `wall_seconds`), its summary and dropping it all; then
//! the same points through `sweep::run_points` on a one-thread pool, twice
//! (the first pays the pool thread's warm-up).
use granrs::sweep::{Base, Grid};
use serde_json::{json, Value};
use std::time::Instant;

fn main() {
    let n: usize = std::env::args()
        .nth(1)
        .map_or(4000, |s| s.parse().expect("a number of points"));
    let given = json!({
        "t_end": 20.0,
        "boundary": {"kind": "wall"},
        "chains": [{"kind": "dimer", "granules": 20, "mass_ratio": 0.5, "velocity": 1.0}],
        "solver": {"method": "splitting", "dt": 0.01, "threads": 1},
    });
    let normalized: Value =
        serde_json::from_str(&granrs::Scene::from_value(given.clone()).unwrap().to_json()).unwrap();
    let base = Base { given, normalized };
    let ratios = (n / 100).max(1);
    let mr: Vec<Value> = (0..ratios)
        .map(|i| json!(0.1 + 0.9 * i as f64 / (ratios - 1).max(1) as f64))
        .collect();
    let vel: Vec<Value> = (0..100).map(|i| json!(0.5 + i as f64 / 99.0)).collect();
    let grid = Grid::new(
        vec!["chains.0.mass_ratio".into(), "chains.0.velocity".into()],
        vec![mr, vel],
    )
    .unwrap();
    let points = grid.len() as f64;
    let names = ["edit", "parse", "compile", "run", "summarize", "drop"];
    // the second pass is reported: the first warms caches and the allocator
    let mut phases = [0.0f64; 6];
    let mut stepping = 0.0;
    for _ in 0..2 {
        phases = [0.0; 6];
        stepping = 0.0;
        for i in 0..grid.len() {
            let c0 = Instant::now();
            let (given, _) = base.edited(&grid, i).unwrap();
            let c1 = Instant::now();
            let scene = granrs::Scene::from_value(given).unwrap();
            let c2 = Instant::now();
            let (model, solver) = granrs::compile::compile(&scene).unwrap();
            let c3 = Instant::now();
            let out = granrs::solve::run(&model, &solver, &mut granrs::solve::Silent).unwrap();
            let c4 = Instant::now();
            stepping += out.stat("wall_seconds");
            let summary = granrs::metrics::summarize(out);
            let c5 = Instant::now();
            drop((summary, model, solver, scene));
            let c6 = Instant::now();
            for (k, (a, b)) in [(c0, c1), (c1, c2), (c2, c3), (c3, c4), (c4, c5), (c5, c6)]
                .into_iter()
                .enumerate()
            {
                phases[k] += (b - a).as_secs_f64();
            }
        }
    }
    let us = |x: f64| 1e6 * x / points;
    print!("{} points, per point (us):", grid.len());
    for (name, t) in names.iter().zip(phases) {
        print!(" {name} {:.1}", us(t));
    }
    println!(
        " (stepping {:.1}, the run's rest {:.1})",
        us(stepping),
        us(phases[3] - stepping)
    );
    println!(
        "one thread, point by point: {:.3}x the stepping",
        phases.iter().sum::<f64>() / stepping
    );
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    for pass in ["first", "second"] {
        let c0 = Instant::now();
        let runs = pool.install(|| {
            granrs::sweep::run_points(&base, &grid, 0..grid.len(), &|_| false, &|s| {
                granrs::simulate(s)
            })
        });
        let wall = c0.elapsed().as_secs_f64();
        let steps: f64 = runs
            .iter()
            .map(|r| {
                let (summary, _) = r.outcome.as_ref().expect("every point runs");
                summary.get("wall_seconds").and_then(Value::as_f64).unwrap()
            })
            .sum();
        println!(
            "run_points on a one-thread pool, {pass} pass: {:.3}x the stepping",
            wall / steps
        );
    }
}
