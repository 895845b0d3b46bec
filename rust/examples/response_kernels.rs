//! Wall time and error estimate of contact-response kernels for the
//! reference scene's boundaries: `cargo run --release --example
//! response_kernels [-- <name part> | modal]` (the modal kernels of large
//! mode sets take minutes and run only when asked for).
use std::time::Instant;

use granrs::boundary::{build_modal_set, membrane::Membrane, merge_degenerate, ModeSelection};
use granrs::response::kernel::{exact_kernel, modal_kernel, Geometry, Medium};
use granrs::scene::Load;

fn report(name: &str, geometry: &Geometry, medium: &Medium, dt: f64, steps: usize) {
    let t0 = Instant::now();
    match exact_kernel(medium, geometry, dt, steps) {
        Ok(k) => println!(
            "{name:<48} steps {steps:>6}  {:>8.2} s  sources {:>5}  error estimate {:.1e}  H_0 {:.15e}",
            t0.elapsed().as_secs_f64(),
            k.images,
            k.error_estimate,
            k.h[0][0]
        ),
        Err(e) => println!("{name:<48} steps {steps:>6}  refused after {:.2} s: {e}", t0.elapsed().as_secs_f64()),
    }
}

fn main() {
    let only: Option<String> = std::env::args().nth(1).filter(|a| a != "modal");
    let report = |name: &str, geometry: &Geometry, medium: &Medium, dt: f64, steps: usize| {
        if only.as_deref().is_none_or(|o| name.contains(o)) {
            report(name, geometry, medium, dt, steps);
        }
    };
    let dt = 0.01;
    let membrane = Medium::Membrane {
        tension: 0.1,
        density: 0.1,
        foundation: 0.001,
    };
    let plate = Medium::Plate {
        bending: 0.1,
        density: 0.1,
        foundation: 0.001,
    };
    let string = Medium::String {
        tension: 0.4,
        density: 0.4,
        foundation: 0.004,
    };
    let centre = vec![vec![100.0, 100.0]];
    let unbounded = |c: Vec<Vec<f64>>| Geometry {
        size: None,
        contacts: c,
        patch_radius: 2.0,
    };
    let square = |c: Vec<Vec<f64>>| Geometry {
        size: Some(vec![200.0, 200.0]),
        contacts: c,
        patch_radius: 2.0,
    };
    report(
        "membrane, unbounded",
        &unbounded(centre.clone()),
        &membrane,
        dt,
        15000,
    );
    report(
        "membrane, 200 x 200, centre",
        &square(centre.clone()),
        &membrane,
        dt,
        15000,
    );
    report(
        "membrane, 200 x 200, centre, t_end 300",
        &square(centre.clone()),
        &membrane,
        dt,
        30000,
    );
    report(
        "membrane, 200 x 200, at (30, 40)",
        &square(vec![vec![30.0, 40.0]]),
        &membrane,
        dt,
        15000,
    );
    report(
        "membrane, 200 x 200, two contacts",
        &square(vec![vec![100.0, 100.0], vec![130.0, 100.0]]),
        &membrane,
        dt,
        15000,
    );
    report(
        "membrane, 20 x 20, centre (many images)",
        &Geometry {
            size: Some(vec![20.0, 20.0]),
            contacts: vec![vec![10.0, 10.0]],
            patch_radius: 2.0,
        },
        &membrane,
        dt,
        15000,
    );
    report(
        "plate, unbounded",
        &unbounded(centre.clone()),
        &plate,
        dt,
        15000,
    );
    report(
        "plate, 200 x 200, centre",
        &square(centre.clone()),
        &plate,
        dt,
        15000,
    );
    report(
        "plate, 200 x 200, centre, t_end 30",
        &square(centre.clone()),
        &plate,
        dt,
        3000,
    );
    let segment = Geometry {
        size: Some(vec![200.0]),
        contacts: vec![vec![100.0]],
        patch_radius: 0.0,
    };
    report("string, L = 200, point load", &segment, &string, dt, 15000);
    report(
        "string, L = 200, point load, t_end 600",
        &segment,
        &string,
        dt,
        60000,
    );
    if std::env::args().any(|a| a == "modal") {
        for counts in [128usize, 512, 2000] {
            let m = Membrane::new([200.0, 200.0], 0.1, 0.1, 0.001);
            let mut set = build_modal_set(
                &m,
                &ModeSelection::Counts(vec![counts, counts]),
                &centre,
                Load::Disk,
                2.0,
                true,
            );
            let kept = set.len();
            merge_degenerate(&mut set);
            let t0 = Instant::now();
            let k = modal_kernel(&set, dt, 15000);
            println!(
                "modal membrane {counts} x {counts}: {kept} modes kept, {} after folding: {:.2} s, H_0 {:.15e}, H_400 {:.15e}",
                set.len(),
                t0.elapsed().as_secs_f64(),
                k.h[0][0],
                k.h[0][400]
            );
        }
    }
}
