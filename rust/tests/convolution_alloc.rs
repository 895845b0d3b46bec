//! What `response::convolution::History` asks of the heap: nothing once
//! built, and about what `History::bytes` promises while built; and the
//! graded steps with a dissipating boundary contact (the exact kick's
//! boundary rows): nothing once their stage sets are cached.
//!
//! Compiled into the library's test binary (`src/lib.rs`), whose global
//! allocator this counting one then is, for every test: counts are kept per
//! thread, so the harness and tests running beside each other do not show
//! up in them.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use granrs::response::convolution::History;

struct Counting;

thread_local! {
    static CALLS: Cell<usize> = const { Cell::new(0) };
    static LIVE: Cell<isize> = const { Cell::new(0) };
    static PEAK: Cell<isize> = const { Cell::new(0) };
}

fn note(delta: isize, call: bool) {
    // try_with: the allocator also runs while thread-locals are torn down.
    let _ = CALLS.try_with(|c| c.set(c.get() + usize::from(call)));
    let _ = LIVE.try_with(|l| {
        let v = l.get() + delta;
        l.set(v);
        let _ = PEAK.try_with(|p| p.set(p.get().max(v)));
    });
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note(layout.size() as isize, true);
        System.alloc(layout)
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        note(layout.size() as isize, true);
        System.alloc_zeroed(layout)
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        note(-(layout.size() as isize), false);
        System.dealloc(ptr, layout)
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note(new_size as isize - layout.size() as isize, true);
        System.realloc(ptr, layout, new_size)
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn calls() -> usize {
    CALLS.with(Cell::get)
}

fn kernel(len: usize, w: f64) -> Vec<f64> {
    (1..=len)
        .map(|m| (-(m as f64) / 3000.0).exp() * (w * m as f64).cos())
        .collect()
}

#[test]
fn steps_and_replay_do_not_allocate() {
    for (n_out, n_src, steps, block, ratio) in [
        (3, 1, 20_000, 32, 4),
        (6, 2, 5000, 1, 2),
        (2, 3, 4099, 8, 8),
    ] {
        let ks: Vec<Vec<f64>> = (0..n_out * n_src)
            .map(|i| kernel(steps, 0.01 * (i + 1) as f64))
            .collect();
        let coef: Vec<Vec<&[f64]>> = (0..n_out)
            .map(|o| (0..n_src).map(|j| ks[o * n_src + j].as_slice()).collect())
            .collect();
        let mut h = History::with_partition(&coef, steps, block, ratio);
        let f: Vec<f64> = vec![0.5; n_src];

        let before = calls();
        let mut check = 0.0;
        for n in 0..steps {
            for o in 0..n_out {
                check += h.value(o);
            }
            h.push(&f);
            assert_eq!(h.step(), n + 1);
        }
        check += h.value(n_out - 1);
        assert_eq!(
            calls(),
            before,
            "{n_out}x{n_src}, {steps} steps: the step loop allocated"
        );
        assert!(check.is_finite());

        let saved: Vec<Vec<f64>> = (0..n_src)
            .map(|j| h.forces(j)[..steps / 2].to_vec())
            .collect();
        let views: Vec<&[f64]> = saved.iter().map(Vec::as_slice).collect();
        let before = calls();
        h.replay(&views);
        assert_eq!(calls(), before, "replay allocated");
        assert_eq!(h.step(), steps / 2);
    }
}

#[test]
fn bytes_estimates_what_is_held() {
    for (n_out, n_src, steps) in [(3, 1, 100_000), (6, 2, 30_000), (1, 1, 1000), (2, 2, 5)] {
        let ks: Vec<Vec<f64>> = (0..n_out * n_src)
            .map(|i| kernel(steps, 0.02 * (i + 1) as f64))
            .collect();
        let coef: Vec<Vec<&[f64]>> = (0..n_out)
            .map(|o| (0..n_src).map(|j| ks[o * n_src + j].as_slice()).collect())
            .collect();
        let live0 = LIVE.with(Cell::get);
        PEAK.with(|p| p.set(live0));
        let h = History::new(&coef, steps);
        let held = (LIVE.with(Cell::get) - live0) as f64;
        let peak = (PEAK.with(Cell::get) - live0) as f64;
        let est = History::bytes(n_out, n_src, steps) as f64;
        eprintln!("{n_out}x{n_src} {steps}: held {held:.0}, peak {peak:.0}, estimate {est:.0} ({:.3} of held)", est / held);
        assert!(
            est >= held,
            "{n_out}x{n_src} {steps}: estimate {est} under the {held} bytes held"
        );
        assert!(
            est <= 1.5 * held,
            "{n_out}x{n_src} {steps}: estimate {est} far over the {held} bytes held"
        );
        assert!(
            peak <= 1.5 * est,
            "{n_out}x{n_src} {steps}: building peaks at {peak} bytes"
        );
        drop(h);
    }
}

/// A bead struck onto a membrane (4 x 4 modes), its contact dissipating,
/// on `graded4` and `graded6`: a second pass over the same run, its step
/// lengths' stage sets cached by the first, allocates nothing - the exact
/// kick with the boundary's rows, the impulses on the modes and the pending
/// kick folded into the stored pair all work in scratch sized at
/// construction.
#[test]
fn graded_steps_with_a_dissipating_boundary_contact_do_not_allocate() {
    use granrs::scheme::graded::Graded;
    for method in ["graded4", "graded6"] {
        let toml = format!(
            "t_end = 12.0\n[boundary]\nkind = \"membrane\"\nsize = [40.0, 40.0]\ndensity = 0.1\ntension = 0.1\nmodes = [4, 4]\npatch_radius = 2.0\n[[chains]]\nkind = \"dimer\"\ngranules = 2\nmass_ratio = 0.5\nvelocity = 1.0\nrestitution = 0.8\nrestitution_speed = 1.0\n[solver]\nmethod = \"{method}\"\ndt = 0.04\n"
        );
        let scene = granrs::Scene::from_toml_str(&toml).unwrap();
        let (model, solver) = granrs::compile(&scene).unwrap();
        let mut g = Graded::new(&model, &solver, &granrs::State::new(&model)).unwrap();
        let mut counts = Vec::new();
        let mut dissipated = 0.0;
        for _ in 0..2 {
            let mut s = granrs::State::new(&model);
            g.init(&model, &mut s);
            let before = calls();
            while s.t < 12.0 {
                g.step(&model, &mut s, 12.0).unwrap();
                dissipated += s.p_diss.abs();
            }
            counts.push(calls() - before);
        }
        println!("{method}: allocations {counts:?}");
        assert!(dissipated > 0.0, "{method}: the contacts dissipate");
        assert_eq!(counts[1], 0, "{method}: the steps allocated");
    }
}
