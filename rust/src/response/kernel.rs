//! Contact-response kernels and their first-order-hold (FOH) coefficients
//! (docs/numerics.md): the entry points, which pick the builder of a
//! medium. The shared vocabulary (`FohKernel`, `KernelError`, the checks
//! and the images) is in `hold.rs`; the closed forms of unbounded media and
//! their odd images (`exact_kernel`) in `wave.rs` (membrane, string) and
//! `plate.rs`; the modal sums of any modal boundary (`modal_kernel`) in
//! `modal.rs`.

use super::hold::{check_inputs, positive};
pub use super::hold::{kernel_bytes, FohKernel, KernelError};
pub use super::modal::modal_kernel;
pub(crate) use super::modal::mode_displacement_coefficients;
pub use crate::medium::{Geometry, Medium};

/// Whether `exact_kernel` can build this kernel, cheaply and before any
/// work: the inputs, and for a plate whether its images and time pass fit
/// (a plan can refuse the scene with this message).
pub fn validate(
    medium: &Medium,
    geometry: &Geometry,
    dt: f64,
    steps: usize,
) -> Result<(), KernelError> {
    validate_with(medium, geometry, dt, steps, &ExactOptions::default())
}

fn validate_with(
    medium: &Medium,
    geometry: &Geometry,
    dt: f64,
    steps: usize,
    options: &ExactOptions,
) -> Result<(), KernelError> {
    check_inputs(medium, geometry, dt, steps)?;
    positive(options.image_tolerance, "image_tolerance")?;
    if let Medium::Plate { .. } = medium {
        super::plate::check(medium, geometry, dt, steps, options.image_tolerance)?;
    }
    Ok(())
}

/// Settings of `exact_kernel_with`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExactOptions {
    /// Plates only: images (and the early part of each image's response)
    /// whose estimated contribution to H_m/dt is below this fraction of the
    /// point dashpot 1/(8 sqrt(D rho h)) are left out (see `plate.rs`).
    /// Membranes and strings need no tolerance: a source farther than
    /// c t_end + 2a has not arrived, and all others are summed.
    pub image_tolerance: f64,
    /// A uniform damping rate beta (w'' + 2 beta w' + ...: a viscous
    /// foundation, Rayleigh's mass-proportional part), membranes and
    /// strings only: the response is e^(-beta t) times the undamped one at
    /// w0^2 - beta^2 (`KleinGordon`).
    pub damping: f64,
}

impl Default for ExactOptions {
    fn default() -> Self {
        ExactOptions {
            image_tolerance: 1e-14,
            damping: 0.0,
        }
    }
}

/// FOH coefficients of the closed-form responses of an unbounded medium or,
/// by odd images, of a fixed-edge rectangle or segment.
pub fn exact_kernel(
    medium: &Medium,
    geometry: &Geometry,
    dt: f64,
    steps: usize,
) -> Result<FohKernel, KernelError> {
    exact_kernel_with(medium, geometry, dt, steps, &ExactOptions::default())
}

/// `exact_kernel` with explicit settings.
pub fn exact_kernel_with(
    medium: &Medium,
    geometry: &Geometry,
    dt: f64,
    steps: usize,
    options: &ExactOptions,
) -> Result<FohKernel, KernelError> {
    check_inputs(medium, geometry, dt, steps)?;
    positive(options.image_tolerance, "image_tolerance")?;
    if !(options.damping >= 0.0 && options.damping.is_finite()) {
        return Err(KernelError::new(format!(
            "damping = {}: must be finite and >= 0",
            options.damping
        )));
    }
    if let Medium::Plate { .. } = medium {
        if options.damping > 0.0 {
            return Err(KernelError::new(
                "the exact plate kernel is undamped (its damped Green's function is not built)",
            ));
        }
        return super::plate::plate_kernel(medium, geometry, dt, steps, options.image_tolerance);
    }
    Ok(super::wave::wave_kernel(
        medium,
        geometry,
        dt,
        steps,
        options.damping,
    ))
}

#[cfg(test)]
mod tests {
    use std::f64::consts::PI;

    use super::super::quadrature::{assemble, Gauss, Response, TimeRule};
    use super::*;
    use crate::boundary::{build_modal_set, membrane::Membrane, ModalSet, ModeSelection};
    use crate::scene::Load;

    fn reference_membrane() -> Medium {
        Medium::Membrane {
            tension: 0.1,
            density: 0.1,
            foundation: 0.001,
        }
    }

    fn unbounded(contacts: Vec<Vec<f64>>, a: f64) -> Geometry {
        Geometry {
            size: None,
            contacts,
            patch_radius: a,
        }
    }

    /// A hand-made mode set on a unit string: modes 1..n with these
    /// frequencies, masses, contact shapes phi[chain][mode] and damping
    /// rates (empty: undamped).
    fn mode_set(omega: Vec<f64>, mass: Vec<f64>, phi: Vec<Vec<f64>>, gamma: Vec<f64>) -> ModalSet {
        let n = omega.len();
        ModalSet {
            omega,
            mass,
            phi,
            index: (1..=n as u32).map(|m| [m, 0]).collect(),
            considered: n,
            lengths: vec![1.0],
            max_index: [n as u32, 0],
            wave_speed: None,
            foundation_frequency: 0.0,
            merged: 0,
            gamma,
        }
    }

    fn rel(a: f64, b: f64) -> f64 {
        ((a - b) / b).abs()
    }

    #[test]
    fn membrane_reference_coefficients_match_independent_quadrature() {
        // Reference scene (rho = T = 0.1, k_f = 0.001, a = 2, dt = 0.01).
        // Values: nested tanh-sinh quadrature in 30-digit arithmetic
        // (mpmath) of the spatial form in theta (s = c t sin theta) against
        // the hats, the kink at t = 2a/c = 4 a break point of the outer
        // rule - an independent evaluation of the same integrals. The numpy
        // prototype's 6-point values agree to ~1e-18 away from the kink but
        // are off by 6.5e-13 at H_400 (it keeps the kink on a step boundary,
        // where h is singular on both sides), and scipy's nested QUADPACK
        // runs, its check, are off by up to 2e-13 relative.
        let k = exact_kernel(
            &reference_membrane(),
            &unbounded(vec![vec![0.0, 0.0]], 2.0),
            0.01,
            15000,
        )
        .unwrap();
        assert_eq!(k.images, 1);
        let reference = [
            (0usize, 1.3246332627283385e-05),
            (1, 7.934535106551151e-05),
            (10, 0.0007758356822126551),
            (100, 0.005973161169584929),
            (399, 0.004565486134943364),
            (400, 0.004542475700732787),
            (401, 0.004520129763546615),
            (1000, 0.0009059486078342915),
            (5000, 8.914025420594991e-05),
            (15000, -8.052041339741585e-05),
        ];
        for (m, v) in reference {
            println!("H_{m}: relative deviation {:+.1e}", k.h[0][m] / v - 1.0);
            assert!(
                rel(k.h[0][m], v) < 5e-15,
                "H_{m} = {:.15e} vs {v:.15e}",
                k.h[0][m]
            );
        }
        assert!(k.error_estimate < 1e-13, "{}", k.error_estimate);
    }

    #[test]
    fn patch_moves_as_its_own_mass_at_first() {
        // Newton: before any wave leaves the patch, w'' = F/(rho pi a^2), so
        // h(t) = t/(rho pi a^2) - c t^2/(2 pi rho a^3) + ... (the second term
        // from P(s) = 2s/a^2 - 4s^2/(pi a^3) near s = 0). Against the hat:
        // R0 = dt^2/(6 m) (1 - c dt/(4a)) + O(dt^4).
        let (rho, tens, a): (f64, f64, f64) = (0.3, 1.2, 0.7);
        let c = (tens / rho).sqrt();
        let m = rho * PI * a * a;
        for dt in [1e-3, 1e-4] {
            let med = Medium::Membrane {
                tension: tens,
                density: rho,
                foundation: 0.05,
            };
            let k = exact_kernel(&med, &unbounded(vec![vec![0.0, 0.0]], a), dt, 2).unwrap();
            let ratio = 6.0 * m * k.h[0][0] / (dt * dt);
            let expect = 1.0 - c * dt / (4.0 * a);
            assert!(
                (ratio - expect).abs() < 2.0 * (c * dt / a).powi(2),
                "dt {dt}: {ratio} vs {expect}"
            );
        }
    }

    #[test]
    fn string_without_foundation_is_a_dashpot() {
        // d'Alembert: a point force on an unbounded string sends two waves
        // of speed c away, w' = F/(2 sqrt(T rho)); h is the step
        // 1/(2 sqrt(T rho)) for t > 0. Then H_0 = dt/2 * that, H_m = dt *
        // that, G_0 = that, G_m = 0. A segment of half-width a ramps up over
        // 2a/c and is the same dashpot after.
        let (tens, rho): (f64, f64) = (0.4, 0.25);
        let z = 2.0 * (tens * rho).sqrt();
        let med = Medium::String {
            tension: tens,
            density: rho,
            foundation: 0.0,
        };
        let dt = 0.01;
        let k = exact_kernel(&med, &unbounded(vec![vec![0.0]], 0.0), dt, 200).unwrap();
        assert!(rel(k.h[0][0], 0.5 * dt / z) < 1e-14);
        assert!(rel(k.g[0][0], 1.0 / z) < 1e-14);
        for m in 1..=200 {
            assert!(
                rel(k.h[0][m], dt / z) < 1e-14,
                "H_{m} {:e}",
                k.h[0][m] * z / dt - 1.0
            );
            assert!(k.g[0][m].abs() < 1e-13 / z, "G_{m} {:e}", k.g[0][m] * z);
        }
        let a = 0.123;
        let c = (tens / rho).sqrt();
        let k = exact_kernel(&med, &unbounded(vec![vec![0.0]], a), dt, 200).unwrap();
        for m in ((2.0 * a / c / dt).ceil() as usize + 1)..=200 {
            assert!(
                rel(k.h[0][m], dt / z) < 1e-14,
                "segment H_{m} {:e}",
                k.h[0][m] * z / dt - 1.0
            );
        }
    }

    #[test]
    fn string_echo_from_a_fixed_end() {
        // A fixed end at x = 0 is an odd image at -x0: the point response is
        // (1/(2 sqrt(T rho))) [step(t) - step(t - 2 x0/c)] until the far
        // end's echo, i.e. the reflection cancels the displacement when it
        // returns. H_m = int hat_m h is then a piecewise quadratic in the
        // echo time, computed here in closed form. With a foundation the
        // echo is -J0(w0 sqrt(t^2 - t_e^2)), checked against the plain
        // formula integrated on a fine rule.
        let (tens, rho, len): (f64, f64, f64) = (1.0, 0.25, 30.0);
        let c = (tens / rho).sqrt();
        let z = 2.0 * (tens * rho).sqrt();
        let x0 = 4.003_33;
        let te = 2.0 * x0 / c;
        let dt = 0.01;
        let steps = 1000;
        let geo = Geometry {
            size: Some(vec![len]),
            contacts: vec![vec![x0]],
            patch_radius: 0.0,
        };
        let med = Medium::String {
            tension: tens,
            density: rho,
            foundation: 0.0,
        };
        let k = exact_kernel(&med, &geo, dt, steps).unwrap();
        // int_0^te hat_m: hat_m rises on [t_{m-1}, t_m] and falls on [t_m, t_{m+1}]
        let hat_mass = |m: usize, up_to: f64| -> f64 {
            let tm = m as f64 * dt;
            let prim = |t: f64| -> f64 {
                // int_{-inf}^t hat_m
                let u = ((t - tm) / dt).clamp(-1.0, 1.0);
                dt * if u <= 0.0 {
                    0.5 * (1.0 + u).powi(2)
                } else {
                    1.0 - 0.5 * (1.0 - u).powi(2)
                }
            };
            let lo: f64 = if m == 0 { 0.0 } else { -1e300 };
            prim(up_to) - prim(lo.max(tm - dt))
        };
        for m in 0..=steps {
            let exact = hat_mass(m, te) / z;
            assert!(
                (k.h[0][m] - exact).abs() < 1e-14 * dt / z,
                "H_{m}: {} vs {exact}",
                k.h[0][m]
            );
        }
        // the echo is an impulse -1/z in w': the G_m around t_e sum to -1/z
        let m_e = (te / dt) as usize;
        let sum: f64 = k.g[0][m_e - 3..m_e + 4].iter().sum();
        assert!(rel(sum, -1.0 / z) < 1e-13, "{sum}");
        // with a foundation
        let kf = 0.3;
        let w0 = (kf / rho).sqrt();
        let med = Medium::String {
            tension: tens,
            density: rho,
            foundation: kf,
        };
        let k = exact_kernel(&med, &geo, dt, steps).unwrap();
        let h = |t: f64| -> f64 {
            let direct = libm::j0(w0 * t);
            let echo = if t > te {
                libm::j0(w0 * ((t - te) * (t + te)).sqrt())
            } else {
                0.0
            };
            (direct - echo) / z
        };
        let g = Gauss::new(20);
        for m in [1usize, 200, 399, 400, 401, 402, 700, 1000] {
            let tm = m as f64 * dt;
            let mut exact = 0.0;
            for (lo, hi) in [(tm - dt, tm), (tm, tm + dt)] {
                let mid = te.clamp(lo, hi);
                for (x, y) in [(lo, mid), (mid, hi)] {
                    if y > x {
                        exact += g.integrate(x, y, |t| (1.0 - (t - tm).abs() / dt) * h(t));
                    }
                }
            }
            assert!(
                (k.h[0][m] - exact).abs() < 1e-14 * dt / z,
                "H_{m}: {} vs {exact}",
                k.h[0][m]
            );
        }
        // around the echo, 30-digit tanh-sinh quadrature (mpmath) of the same
        // formula, split at t_e
        // (inputs taken as the exact binary numbers the kernel sees; an H
        // next to a jump J moves by J dt_m where dt_m ~ 1e-16 t_m is the
        // rounding of the grid time m dt itself, 1e-14 of H here)
        for (m, v) in [
            (400usize, -0.005671572721528694),
            (401, -0.012721752361120294),
            (402, -0.013017987637069945),
        ] {
            assert!(rel(k.h[0][m], v) < 2e-14, "H_{m}: {} vs {v}", k.h[0][m]);
        }
    }

    #[test]
    fn single_mode_coefficients_are_the_duhamel_integrals() {
        // One mode, h = sin(w t)/(M w): H, G, Q against direct Gauss
        // integration of the hat (resp. quadratic B-spline) times h or h',
        // piece by piece - the integrals the iterative scheme's closed forms
        // (the Duhamel formulas of docs/numerics.md) stand for.
        let g = Gauss::new(30);
        for (w, mass, dt) in [(3.7, 0.8, 0.3), (0.05, 2.0, 0.01), (900.0, 0.5, 0.01)] {
            let set = mode_set(vec![w], vec![mass], vec![vec![1.0]], Vec::new());
            let steps = 130;
            let k = modal_kernel(&set, dt, steps);
            let h = |t: f64| {
                if t > 0.0 {
                    (w * t).sin() / (mass * w)
                } else {
                    0.0
                }
            };
            let hp = |t: f64| if t > 0.0 { (w * t).cos() / mass } else { 0.0 };
            // step by step (the weights have kinks at the steps), in fine
            // pieces so that even w dt = 9 is resolved
            let on = |lo: f64, hi: f64, f: &dyn Fn(f64) -> f64| -> f64 {
                let steps = ((hi - lo) / dt).round() as usize;
                let n = 20;
                let mut s = 0.0;
                for k in 0..steps {
                    let a = lo + k as f64 * dt;
                    for i in 0..n {
                        s += g.integrate(
                            a + dt * i as f64 / n as f64,
                            a + dt * (i + 1) as f64 / n as f64,
                            f,
                        );
                    }
                }
                s
            };
            let b2 = |y: f64| -> f64 {
                let a = y.abs();
                if a <= 0.5 {
                    0.75 - a * a
                } else if a <= 1.5 {
                    0.5 * (1.5 - a).powi(2)
                } else {
                    0.0
                }
            };
            let ms = [0usize, 1, 2, 3, 17, 130];
            let mut expect = Vec::new();
            for &m in &ms {
                let tm = m as f64 * dt;
                let lo = if m == 0 { 0.0 } else { tm - dt };
                let hat = |t: f64| 1.0 - (t - tm).abs() / dt;
                let eh = on(lo, tm + dt, &|t| hat(t) * h(t));
                let eg = on(lo, tm + dt, &|t| hat(t) * hp(t));
                let eq = on(0.0f64.max(tm - 2.0 * dt), tm + dt, &|t| {
                    dt * b2(t / dt - m as f64 + 0.5) * h(t)
                });
                expect.push((eh, eg, eq));
            }
            // relative to each sequence's largest sampled value
            let top = |f: fn(&(f64, f64, f64)) -> f64| {
                expect.iter().map(|e| f(e).abs()).fold(0.0, f64::max)
            };
            let (sh, sg, sq) = (top(|e| e.0), top(|e| e.1), top(|e| e.2));
            let tm_max = 131.0 * dt;
            for (&m, &(eh, eg, eq)) in ms.iter().zip(&expect) {
                // the reference's own phases w t carry rounding 1e-16 w t
                let tol = 1e-14 * (1.0 + w * tm_max);
                assert!(
                    (k.h[0][m] - eh).abs() < tol * sh,
                    "w {w} H_{m}: {} vs {eh}",
                    k.h[0][m]
                );
                assert!(
                    (k.g[0][m] - eg).abs() < tol * sg,
                    "w {w} G_{m}: {} vs {eg}",
                    k.g[0][m]
                );
                assert!(
                    (k.q[0][m] - eq).abs() < tol * sq,
                    "w {w} Q_{m}: {} vs {eq}",
                    k.q[0][m]
                );
            }
        }
    }

    #[test]
    fn damped_mode_coefficients_are_the_duhamel_integrals() {
        // One damped mode, h = e^(-sigma t) sin(w_d t)/(M w_d) (or sinh of
        // the real root gap when overdamped): H, G, Q against Gauss
        // integration of the hat (resp. quadratic B-spline) times h or h',
        // over under-, near-critically and overdamped modes, on both sides
        // of the series/closed-form switch of `step_integrals`
        // (w dt (1 + 2 zeta) = 0.5), and far into the run, where blocks
        // start from `state_at`.
        let g = Gauss::new(30);
        let ms = [0usize, 1, 2, 3, 17, 255, 256, 257, 700];
        for (w, mass, dt, zeta) in [
            (3.7, 0.8, 0.3, 0.05),
            (3.7, 0.8, 0.3, 0.999),
            (3.7, 0.8, 0.3, 3.0),
            (0.05, 2.0, 0.01, 0.2),
            (40.0, 0.5, 0.01, 0.6),
            (40.0, 0.5, 0.0105, 0.6),
            (1.0, 1.0, 0.02, 1.0),
        ] {
            let gamma = 2.0 * zeta * w;
            let set = mode_set(vec![w], vec![mass], vec![vec![1.0]], vec![gamma]);
            let k = modal_kernel(&set, dt, 701);
            let sigma = 0.5 * gamma;
            // h and h' from the exact free flow at t (q(0) = 0, v(0) = 1/M)
            let flow = |t: f64| crate::special::free_flow(w, gamma, t);
            let h = |t: f64| if t > 0.0 { flow(t).s / mass } else { 0.0 };
            let hp = |t: f64| if t > 0.0 { flow(t).cv / mass } else { 0.0 };
            let on = |lo: f64, hi: f64, f: &dyn Fn(f64) -> f64| -> f64 {
                let steps = ((hi - lo) / dt).round() as usize;
                let n = 12;
                let mut s = 0.0;
                for k in 0..steps {
                    let a = lo + k as f64 * dt;
                    for i in 0..n {
                        let (x0, x1) = (
                            a + dt * i as f64 / n as f64,
                            a + dt * (i + 1) as f64 / n as f64,
                        );
                        s += g.integrate(x0, x1, f);
                    }
                }
                s
            };
            let b2 = |y: f64| -> f64 {
                let a = y.abs();
                if a <= 0.5 {
                    0.75 - a * a
                } else if a <= 1.5 {
                    0.5 * (1.5 - a).powi(2)
                } else {
                    0.0
                }
            };
            let scale = |v: &[f64]| v.iter().fold(0.0f64, |a, x| a.max(x.abs()));
            let (sh, sg, sq) = (scale(&k.h[0]), scale(&k.g[0]), scale(&k.q[0]));
            for &m in &ms {
                let tm = m as f64 * dt;
                let lo = if m == 0 { 0.0 } else { tm - dt };
                let hat = |t: f64| 1.0 - (t - tm).abs() / dt;
                let eh = on(lo, tm + dt, &|t| hat(t) * h(t));
                let eg = on(lo, tm + dt, &|t| hat(t) * hp(t));
                let eq = on(0.0f64.max(tm - 2.0 * dt), tm + dt, &|t| {
                    dt * b2(t / dt - m as f64 + 0.5) * h(t)
                });
                let tol = 1e-12 * (1.0 + sigma * tm + w * tm).min(1e3);
                for (name, got, want, top) in [
                    ("H", k.h[0][m], eh, sh),
                    ("G", k.g[0][m], eg, sg),
                    ("Q", k.q[0][m], eq, sq),
                ] {
                    assert!(
                        (got - want).abs() < tol * top,
                        "w {w} zeta {zeta} dt {dt}: {name}_{m} {got} vs {want}"
                    );
                }
            }
        }
    }

    /// Two chains on a 40 x 30 membrane (24 x 20 modes), every step
    /// recorded: the scene the modal kernels are checked on against runs;
    /// `extra` goes into the boundary table.
    fn two_chain_membrane(extra: &str) -> String {
        r#"
units = "scaled"
t_end = 20.0
[boundary]
kind = "membrane"
size = [40.0, 30.0]
density = 0.1
tension = 0.1
foundation = 0.001
modes = [24, 20]
load = "disk"
patch_radius = 2.0
[[chains]]
kind = "dimer"
granules = 6
mass_ratio = 0.5
at = [13.0, 14.0]
velocity = 1.0
[[chains]]
kind = "homogeneous"
granules = 4
at = [25.0, 17.0]
velocity = 0.7
[solver]
method = "iterative"
dt = 0.02
iteration_tolerance = 1e-14
[output]
every = 1
energy = true
interface = true
granules = false
"#
        .replace(
            "patch_radius = 2.0\n",
            &format!("patch_radius = 2.0\n{extra}"),
        )
    }

    /// Run a two-chain membrane scene with the iterative scheme and convolve
    /// its recorded forces with the modal kernel of its own modes: the
    /// contact displacement and velocity must repeat the run's to rounding
    /// (1e-13 of their peaks). Returns the model, the run, and the exact
    /// work of the forces at every step.
    fn kernel_repeats_run(toml: &str) -> (crate::Model, crate::Output, Vec<f64>) {
        let scene = crate::Scene::from_toml_str(toml).unwrap();
        let (model, solver) = crate::compile(&scene).unwrap();
        let crate::model::BoundaryModel::Modal(set) = &model.boundary else {
            panic!("modal boundary expected")
        };
        let out = crate::run(&model, &solver, &mut crate::Silent).unwrap();
        let iface = out.table("interface").unwrap();
        let (force, wc, wv) = (
            iface.f64("force").unwrap(),
            iface.f64("w_contact").unwrap(),
            iface.f64("w_velocity").unwrap(),
        );
        let nc = 2;
        let steps = solver.steps as usize;
        let pick =
            |col: &[f64], c: usize| -> Vec<f64> { (0..=steps).map(|n| col[n * nc + c]).collect() };
        let f: Vec<Vec<f64>> = (0..nc).map(|c| pick(force, c)).collect();
        assert!(
            f.iter().all(|fc| fc[0] == 0.0)
                && f[0].iter().any(|&x| x > 0.0)
                && f[1].iter().any(|&x| x > 0.0)
        );
        let k = modal_kernel(set, solver.dt, steps);
        let (w, wd, work) = convolve(&k, &f);
        let rel = |a: &[f64], b: &[f64]| {
            let top = b.iter().fold(0.0f64, |m, x| m.max(x.abs()));
            a.iter()
                .zip(b)
                .map(|(x, y)| (x - y).abs())
                .fold(0.0, f64::max)
                / top
        };
        for c in 0..nc {
            let (dw, dv) = (rel(&w[c], &pick(wc, c)), rel(&wd[c], &pick(wv, c)));
            println!("chain {c}: max |w - w_run| / max|w| = {dw:.1e}, velocity {dv:.1e}");
            assert!(dw < 1e-13 && dv < 1e-13, "chain {c}: {dw:e} {dv:e}");
        }
        (model, out, work)
    }

    #[test]
    fn damped_modal_kernel_repeats_the_damped_iterative_run() {
        // The iterative scheme steps every damped mode exactly under the
        // piecewise-linear force (`special::damped_step`); the damped kernel holds
        // the same integrals, so the contact displacement and velocity of
        // that run follow from its forces by convolution, to rounding. The
        // exact work of the force is the boundary's stored energy plus what
        // it dissipated: the run's trapezoid sum of the dissipated power
        // matches it to that sum's own O(dt^2) error. Rayleigh damping
        // makes the low modes light (zeta ~ 0.1) and the highest
        // overdamped (zeta up to ~1.5).
        let (model, out, work) =
            kernel_repeats_run(&two_chain_membrane("rayleigh = [0.02, 1.0]\n"));
        let crate::model::BoundaryModel::Modal(set) = &model.boundary else {
            unreachable!()
        };
        let zeta_max = (0..set.len())
            .map(|k| set.gamma[k] / (2.0 * set.omega[k]))
            .fold(0.0, f64::max);
        assert!(zeta_max > 1.0, "{zeta_max}");
        let energy = out.table("energy").unwrap();
        let (eb, diss) = (
            energy.f64("boundary").unwrap(),
            energy.f64("dissipated").unwrap(),
        );
        let se = work.iter().fold(0.0f64, |a, x| a.max(x.abs()));
        let de = (0..work.len())
            .map(|n| (work[n] - eb[n] - diss[n]).abs())
            .fold(0.0, f64::max)
            / se;
        println!("exact work vs stored + dissipated (trapezoid): {de:.1e}, zeta_max {zeta_max:.2}");
        assert!(de < 1e-3 && diss[work.len() - 1] > 0.05 * se, "{de:e}");
    }

    /// w_i(t_n), w'_i(t_n), the exact work, from the kernel and a force history
    /// F[j][n] (F[j][0] = 0), by direct sums.
    fn convolve(k: &FohKernel, f: &[Vec<f64>]) -> (Vec<Vec<f64>>, Vec<Vec<f64>>, Vec<f64>) {
        let nc = k.contacts;
        let n_steps = f[0].len() - 1;
        let mut w = vec![vec![0.0; n_steps + 1]; nc];
        let mut wd = vec![vec![0.0; n_steps + 1]; nc];
        let mut work = vec![0.0; n_steps + 1];
        let mut wbar = vec![0.0; nc];
        for n in 1..=n_steps {
            for i in 0..nc {
                let (mut a, mut b, mut c) = (0.0, 0.0, 0.0);
                for (j, fj) in f.iter().enumerate() {
                    let p = i * nc + j;
                    for m in 0..n {
                        a += k.h[p][m] * fj[n - m];
                        b += k.g[p][m] * fj[n - m];
                        c += k.q[p][m] * fj[n - m];
                    }
                }
                w[i][n] = a;
                wd[i][n] = b;
                wbar[i] = c;
            }
            let mut e = work[n - 1];
            for i in 0..nc {
                let (f1, f0) = (f[i][n], f[i][n - 1]);
                e += f1 * w[i][n] - f0 * w[i][n - 1] - (f1 - f0) / k.dt * wbar[i];
            }
            work[n] = e;
        }
        (w, wd, work)
    }

    #[test]
    fn modal_kernel_repeats_the_iterative_run() {
        // The iterative scheme advances every mode exactly under the
        // piecewise-linear contact force (docs/numerics.md); the kernel
        // holds the same Duhamel integrals, so the contact displacement and
        // velocity of that run, and its boundary energy (= the work of the
        // force), follow from its recorded forces by convolution, to rounding.
        // Two chains, so that the cross terms h_01 count too.
        let (_, out, work) = kernel_repeats_run(&two_chain_membrane(""));
        let eb = out.table("energy").unwrap().f64("boundary").unwrap();
        let se = eb.iter().fold(0.0f64, |a, x| a.max(x.abs()));
        let de = (0..work.len())
            .map(|n| (work[n] - eb[n]).abs())
            .fold(0.0, f64::max)
            / se;
        println!("exact work vs modal energy: {de:.1e}");
        assert!(de < 1e-13, "{de:e}");
    }

    #[test]
    fn image_kernel_of_a_finite_membrane_matches_its_modes() {
        // Fixed edges by odd images against the sine modes of the same
        // rectangle with the disk-averaged participations (docs/model.md section
        // 1): the modal sums converge to the image kernel as the counts grow
        // (their truncation error falls off like the tail of
        // sum D(kappa a)^2/omega^2). Two contacts: the driving points and the
        // transfer, after several reflections off all four edges.
        let (rho, tens, kf, a) = (0.1, 0.1, 0.001, 1.0);
        let (lx, ly) = (10.0, 8.0);
        let contacts = vec![vec![3.0, 4.0], vec![7.5, 2.5]];
        let dt = 0.05;
        let steps = 400;
        let med = Medium::Membrane {
            tension: tens,
            density: rho,
            foundation: kf,
        };
        let geo = Geometry {
            size: Some(vec![lx, ly]),
            contacts: contacts.clone(),
            patch_radius: a,
        };
        let exact = exact_kernel(&med, &geo, dt, steps).unwrap();
        println!(
            "images {} error estimate {:.1e}",
            exact.images, exact.error_estimate
        );
        assert!(exact.error_estimate < 1e-12);
        let membrane = Membrane::new([lx, ly], rho, tens, kf);
        let mut last = f64::INFINITY;
        // compare from t = 2 on: the first steps need the modes the
        // truncation leaves out most
        let from = 40;
        for counts in [40usize, 80, 160, 320] {
            let set = build_modal_set(
                &membrane,
                &ModeSelection::Counts(vec![counts, counts]),
                &contacts,
                Load::Disk,
                a,
                true,
            );
            let modal = modal_kernel(&set, dt, steps);
            let mut dev = 0.0f64;
            for p in 0..4 {
                let top = exact.h[p].iter().fold(0.0f64, |s, x| s.max(x.abs()));
                let d = (from..=steps)
                    .map(|m| (modal.h[p][m] - exact.h[p][m]).abs())
                    .fold(0.0, f64::max)
                    / top;
                dev = dev.max(d);
            }
            println!("{counts} x {counts}: max relative deviation {dev:.2e}");
            assert!(dev < 0.3 * last, "{counts}: {dev:e} after {last:e}");
            last = dev;
        }
        assert!(last < 1e-6, "{last:e}");
    }

    #[test]
    fn damped_image_kernel_of_a_finite_membrane_matches_its_damped_modes() {
        // A uniform damping rate beta (viscous foundation c_f = 2 beta rho)
        // turns the exact response into e^(-beta t) times the undamped one
        // at w0^2 - beta^2; the damped sine modes (each 2 zeta w = 2 beta)
        // converge to it as the counts grow, as in the undamped test above.
        // Below and above the foundation's w0 = 0.1: at beta = 0.25 the
        // factor is cosh (w0^2 - beta^2 < 0) and the series and quadrature
        // take their hyperbolic forms.
        let (rho, tens, kf, a) = (0.1, 0.1, 0.001, 1.0);
        let (lx, ly) = (10.0, 8.0);
        let contacts = vec![vec![3.0, 4.0], vec![7.5, 2.5]];
        let (dt, steps, from) = (0.05, 400, 40);
        let med = Medium::Membrane {
            tension: tens,
            density: rho,
            foundation: kf,
        };
        let geo = Geometry {
            size: Some(vec![lx, ly]),
            contacts: contacts.clone(),
            patch_radius: a,
        };
        let membrane = Membrane::new([lx, ly], rho, tens, kf);
        for beta in [0.03, 0.25] {
            let options = ExactOptions {
                damping: beta,
                ..ExactOptions::default()
            };
            let exact = exact_kernel_with(&med, &geo, dt, steps, &options).unwrap();
            assert!(exact.error_estimate < 1e-12, "{}", exact.error_estimate);
            let undamped = exact_kernel(&med, &geo, dt, steps).unwrap();
            let mut last = f64::INFINITY;
            for counts in [40usize, 80, 160, 320] {
                let mut set = build_modal_set(
                    &membrane,
                    &ModeSelection::Counts(vec![counts, counts]),
                    &contacts,
                    Load::Disk,
                    a,
                    true,
                );
                set.gamma = vec![2.0 * beta; set.len()];
                let modal = modal_kernel(&set, dt, steps);
                let mut dev = 0.0f64;
                for p in 0..4 {
                    let top = exact.h[p].iter().fold(0.0f64, |s, x| s.max(x.abs()));
                    let d = (from..=steps)
                        .map(|m| (modal.h[p][m] - exact.h[p][m]).abs())
                        .fold(0.0, f64::max)
                        / top;
                    dev = dev.max(d);
                }
                println!(
                    "beta {beta}, {counts} x {counts}: max relative deviation {dev:.2e} (error estimate {:.1e})",
                    exact.error_estimate
                );
                assert!(dev < 0.5 * last, "{counts}: {dev:e} after {last:e}");
                last = dev;
            }
            assert!(last < 1e-5, "{last:e}");
            // and the damping is there: the kernel moved from the undamped
            // one by far more than the modal agreement above
            let top = undamped.h[1].iter().fold(0.0f64, |a, x| a.max(x.abs()));
            let moved = (from..=steps)
                .map(|m| (exact.h[1][m] - undamped.h[1][m]).abs())
                .fold(0.0, f64::max)
                / top;
            println!("beta {beta}: the transfer moved by {moved:.2e} of its peak");
            assert!(moved > 1e3 * last, "{moved:e}");
        }
    }

    #[test]
    fn damped_string_is_the_telegraph_equation() {
        // The unbounded string without a foundation, damped at rate beta:
        // rho w'' + 2 beta rho w' = T w'' + f is the telegraph equation,
        // whose Green's function is e^(-beta t) I0(beta sqrt(t^2 - x^2/c^2))
        // / (2 sqrt(T rho)) inside the front (Morse & Feshbach, Methods of
        // Theoretical Physics, 1953, sec. 7.4). H_m of a point load against
        // Gauss integration of the hat times that form, I0 from its
        // integral representation.
        let (tens, rho, beta): (f64, f64, f64) = (2.0, 0.5, 0.7);
        let imp = (tens * rho).sqrt();
        let g = |t: f64| -> f64 {
            if t <= 0.0 {
                return 0.0;
            }
            let x = beta * t;
            let n = 2000;
            let i0: f64 = (0..n)
                .map(|k| {
                    let th = PI * (k as f64 + 0.5) / n as f64;
                    (x * th.cos() - beta * t).exp()
                })
                .sum::<f64>()
                / n as f64;
            i0 / (2.0 * imp)
        };
        let med = Medium::String {
            tension: tens,
            density: rho,
            foundation: 0.0,
        };
        let (dt, steps) = (0.1, 300);
        let options = ExactOptions {
            damping: beta,
            ..ExactOptions::default()
        };
        let k =
            exact_kernel_with(&med, &unbounded(vec![vec![0.0]], 0.0), dt, steps, &options).unwrap();
        let rule = Gauss::new(20);
        for m in [1usize, 2, 10, 100, 299] {
            let tm = m as f64 * dt;
            let hat = |t: f64| 1.0 - (t - tm).abs() / dt;
            let want = rule.integrate(tm - dt, tm, |t| hat(t) * g(t))
                + rule.integrate(tm, tm + dt, |t| hat(t) * g(t));
            let got = k.h[0][m];
            assert!(
                (got - want).abs() < 1e-13 * want.abs().max(1e-3 * dt / imp),
                "H_{m}: {got} vs {want}"
            );
        }
    }

    struct OneMode {
        w: f64,
        mass: f64,
    }
    impl Response for OneMode {
        fn value(&self, t: f64) -> f64 {
            (self.w * t).sin() / (self.mass * self.w)
        }
        fn singular_times(&self) -> Vec<f64> {
            Vec::new()
        }
    }

    #[test]
    fn moment_route_matches_the_closed_forms() {
        // The exact kernels' path (moments by quadrature, then `assemble`)
        // against the modal closed forms on h = sin(w t)/(M w): checks the
        // assembly of H, G (first differences) and Q (spline pieces).
        let (w, mass, dt, steps) = (2.3, 0.7, 0.05, 400);
        let mom = crate::response::quadrature::all_moments(
            &OneMode { w, mass },
            dt,
            steps + 1,
            &TimeRule::new(8),
        );
        let (h, g, q) = assemble(&mom, dt, steps);
        let set = mode_set(vec![w], vec![mass], vec![vec![1.0]], Vec::new());
        let k = modal_kernel(&set, dt, steps);
        let top = |v: &[f64]| v.iter().fold(0.0f64, |a, x| a.max(x.abs()));
        for (name, a, b) in [("H", &h, &k.h[0]), ("G", &g, &k.g[0]), ("Q", &q, &k.q[0])] {
            let d = a
                .iter()
                .zip(b.iter())
                .map(|(x, y)| (x - y).abs())
                .fold(0.0, f64::max)
                / top(b);
            assert!(d < 1e-13, "{name}: {d:e}");
        }
    }

    #[test]
    fn a_coarsened_kernel_is_the_kernel_at_twice_the_step() {
        // the modal closed forms at dt and 2 dt (exact for any step): the
        // coarsening identities of `FohKernel::coarsened` against them
        let set = mode_set(
            vec![2.3, 7.9],
            vec![0.7, 1.3],
            vec![vec![1.0, 0.4], vec![0.3, -0.8]],
            Vec::new(),
        );
        let (dt, steps) = (0.03, 200);
        let fine = modal_kernel(&set, dt, 2 * steps + 3);
        let coarse = modal_kernel(&set, 2.0 * dt, steps);
        let derived = fine.coarsened(steps);
        for (name, a, b) in [
            ("H", &derived.h, &coarse.h),
            ("G", &derived.g, &coarse.g),
            ("Q", &derived.q, &coarse.q),
        ] {
            for (x, y) in a.iter().zip(b.iter()) {
                let top = y.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                let d = x
                    .iter()
                    .zip(y)
                    .map(|(p, q)| (p - q).abs())
                    .fold(0.0, f64::max);
                assert!(d < 1e-13 * top, "{name}: {d:e} of {top:e}");
            }
        }
        assert_eq!(fine.truncated(steps).h[1][..], fine.h[1][..=steps]);
    }

    #[test]
    fn refusals_and_memory() {
        // kernel_bytes: three f64 sequences of steps + 1 per ordered pair
        assert_eq!(kernel_bytes(2, 99), 3 * 4 * 100 * 8);
        let med = reference_membrane();
        let point = exact_kernel(&med, &unbounded(vec![vec![0.0, 0.0]], 0.0), 0.01, 10);
        assert!(point.unwrap_err().message.contains("point load"));
        let overlap = exact_kernel(
            &med,
            &unbounded(vec![vec![0.0, 0.0], vec![3.0, 0.0]], 2.0),
            0.01,
            10,
        );
        assert!(overlap.unwrap_err().message.contains("overlap"));
        let outside = Geometry {
            size: Some(vec![10.0, 10.0]),
            contacts: vec![vec![1.0, 5.0]],
            patch_radius: 2.0,
        };
        assert!(exact_kernel(&med, &outside, 0.01, 10)
            .unwrap_err()
            .message
            .contains("inside"));
        // a pair's kernel is symmetric, stored in both orders
        let two = exact_kernel(
            &med,
            &unbounded(vec![vec![0.0, 0.0], vec![9.0, 1.0]], 2.0),
            0.05,
            300,
        )
        .unwrap();
        assert_eq!(two.h[1], two.h[2]);
        assert!(two.h[1].iter().any(|&x| x != 0.0));
        // causal: nothing before the front (d - 2a)/c = (sqrt(82) - 4)/1 ~ 5.06
        assert!(two.h[1][..100].iter().all(|&x| x == 0.0));
        assert!(two.h[1][102..].iter().any(|&x| x != 0.0));
    }
}
