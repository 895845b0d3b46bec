//! The chain step, before and after the fused passes, in one run:
//! `cargo run --release --example bench_chain [-- repeats [N ...]]`.
//!
//! A free-end homogeneous chain (dt = 2e-4, the default `splitting4`: three
//! Verlet stages a step) at N = 10 ... 10^4. Per N, best of `repeats`
//! timings, taken in turn so that both see the same machine load:
//!   old   - the four per-contact passes a stage that the fused passes
//!           replaced (kept below as they were), driven like `Scheme::step`;
//!   new   - `Scheme::step`;
//!   run   - `granrs::run` (the solve loop: energy check, work sums,
//!           recording and observer checks) around the same steps.
//! Times are this thread's on-CPU time (Linux), so that other processes on
//! a shared machine weigh less; the wall clock where that is not available.
//! Trajectories are compared bit for bit at the end.

use std::time::Instant;

use granrs::model::Model;
use granrs::scene::Method;
use granrs::scheme::Scheme;
use granrs::{Solver, State};

/// The per-contact loops the fused passes replaced.
#[path = "../tests/suite/common/old_chain.rs"]
mod old;

/// Time this thread has been on a CPU, ns (Linux; None elsewhere). On a
/// shared machine the wall clock also counts other processes' time slices;
/// this does not, and is what the table is made of when it is available.
fn on_cpu() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    s.split_whitespace()
        .next()?
        .parse::<f64>()
        .ok()
        .map(|ns| ns * 1e-9)
}

/// Seconds `f` takes: on-CPU time where available, else wall time.
fn timed(f: impl FnOnce()) -> f64 {
    let (c0, t) = (on_cpu(), Instant::now());
    f();
    let wall = t.elapsed().as_secs_f64();
    match (c0, on_cpu()) {
        (Some(a), Some(b)) if b > a => b - a,
        _ => wall,
    }
}

fn chain_model(n: usize, steps: u64) -> (Model, Solver) {
    let dt = 2e-4;
    let toml = format!(
        "units = \"scaled\"\nt_end = {}\n[boundary]\nkind = \"free\"\n[[chains]]\nkind = \"homogeneous\"\ngranules = {n}\n\
         heavy_mass = 1.0\nstiffness = 1.0\nvelocity = 1.0\n[solver]\ndt = {dt}\n[output]\nevery = 17500\nenergy = false\ngranules = false\n",
        steps as f64 * dt
    );
    granrs::compile(&granrs::Scene::from_toml_str(&toml).unwrap()).unwrap()
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let repeats: usize = args.first().map_or(5, |a| a.parse().unwrap());
    let sizes: Vec<usize> = if args.len() > 1 {
        args[1..].iter().map(|a| a.parse().unwrap()).collect()
    } else {
        vec![10, 20, 100, 1000, 10_000]
    };
    println!("free-end homogeneous chain, dt = 2e-4, splitting4 (3 stages a step); best of {repeats}, taken in turn");
    println!(
        "{:>6} {:>8} | {:>10} {:>10} {:>10} | {:>8} {:>8} {:>8} | {:>6}",
        "N", "steps", "old ns/st", "new ns/st", "run ns/st", "old/gs", "new/gs", "run/gs", "x"
    );
    for &n in &sizes {
        // ~20 ms a timing, whole outputs of 17,500 steps
        let steps = (17_500 * (4_000_000 / (n as u64 * 17_500)).max(1)).min(175_000);
        let (model, solver) = chain_model(n, steps);
        assert_eq!(solver.method, Method::Splitting4);
        let fractions = granrs::scheme::splitting::yoshida();
        let (mut t_old, mut t_new, mut t_run) = (f64::INFINITY, f64::INFINITY, f64::INFINITY);
        let (mut s_old, mut s_new) = (State::new(&model), State::new(&model));
        for _ in 0..repeats {
            let mut s = State::new(&model);
            let mut sc = Scheme::new(&model, &solver, solver.method, solver.dt).unwrap();
            sc.init(&model, &mut s);
            t_old = t_old.min(timed(|| {
                for k in 0..steps {
                    old::step(&model, &mut s, &fractions, solver.dt, k + 1);
                }
            }));
            s_old = s;

            let mut s = State::new(&model);
            let mut sc = Scheme::new(&model, &solver, solver.method, solver.dt).unwrap();
            sc.init(&model, &mut s);
            t_new = t_new.min(timed(|| {
                for _ in 0..steps {
                    sc.step(&model, &mut s).unwrap();
                }
            }));
            s_new = s;

            // run's own wall clock is its summary's; timed() around it adds
            // only the model-independent setup, and sheds other processes
            t_run = t_run.min(timed(|| {
                granrs::run(&model, &solver, &mut granrs::Silent).unwrap();
            }));
        }
        let g = model.granules();
        let same = s_old.u[..g] == s_new.u[..g]
            && s_old.v[..g] == s_new.v[..g]
            && s_old.f[..g] == s_new.f[..g]
            && s_old.a[..g] == s_new.a[..g];
        assert!(same, "N = {n}: the fused passes left the old trajectory");
        let ns = |t: f64| t / steps as f64 * 1e9;
        println!(
            "{n:>6} {steps:>8} | {:>10.1} {:>10.1} {:>10.1} | {:>8.2} {:>8.2} {:>8.2} | {:>6.2}",
            ns(t_old),
            ns(t_new),
            ns(t_run),
            ns(t_old) / n as f64,
            ns(t_new) / n as f64,
            ns(t_run) / n as f64,
            t_old / t_new
        );
    }
    println!(
        "ns/st: ns per step; /gs: ns per granule-step; x: old / new; trajectories bit-identical"
    );
    println!(
        "clock: {}",
        if on_cpu().is_some() {
            "this thread's on-CPU time"
        } else {
            "wall"
        }
    );
}
