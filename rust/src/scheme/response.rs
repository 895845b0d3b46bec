//! Stepping against contact responses: the granules advance by velocity
//! Verlet as in `iterative`, and the boundary is no modal sum but the
//! convolution of each contact's force history with the first-order-hold
//! coefficients of its responses (docs/numerics.md):
//!
//!   w_i(t_n) = sum_j [H0_ij F_j,n + sum_{m>=1} H_m,ij F_j,n-m],
//!
//! the history part from the fast convolution (`response::convolution`),
//! the current force from the same scalar (or small dense) implicit solve
//! as the modal scheme with H0 in place of the modal compliance. The
//! boundary's energy is the exact work of the piecewise-linear forces,
//! W_n = W_{n-1} + F_n w_n - F_{n-1} w_{n-1} - (F_n - F_{n-1})/h * int w
//! over the step (integration by parts, the step integral from the Q
//! coefficients), so it is the modal energy of the same discrete model.

use std::sync::{Arc, Mutex, OnceLock};

use nalgebra::DMatrix;

use super::damping::Damping;
use super::{solve_boundary, BoundaryClosing, SolveStats};
use crate::boundary::ModalSet;
use crate::error::RunError;
use crate::model::{Model, ResponseBoundary};
use crate::response::convolution::History;
use crate::response::kernel::{
    exact_kernel_with, modal_kernel, mode_displacement_coefficients, ExactOptions, FohKernel,
    KernelError,
};
use crate::solver::Solver;
use crate::state::State;

/// Outputs of the history convolution per contact: displacement,
/// velocity, step integral.
const KINDS: usize = 3;

/// Kernels computed this process, by (boundary, contacts, step), with
/// their length: every point of a sweep that shares them reuses one (a
/// mass-ratio sweep computes its kernel once), and a kernel at a step that
/// halves or quarters another's is that one coarsened
/// (`FohKernel::coarsened`: an extrapolated run computes only its finest).
/// Bounded: the oldest entries go first.
type Cache = Mutex<Vec<(String, f64, Arc<FohKernel>)>>;

fn cache() -> &'static Cache {
    static CACHE: OnceLock<Cache> = OnceLock::new();
    CACHE.get_or_init(|| Mutex::new(Vec::new()))
}

const CACHED_KERNELS: usize = 4;

/// Coefficients a kernel at h/2^levels needs to give `steps` at h by
/// coarsening `levels` times.
pub fn steps_to_coarsen(steps: usize, levels: u32) -> usize {
    (0..levels).fold(steps, |n, _| 2 * n + 3)
}

/// The kernel of a response boundary at step `h` over `steps` steps. Exact
/// kernels are cached by what they depend on (medium, contacts, step);
/// a kernel summed from modes is rebuilt, as its mode set has no short
/// exact key.
pub fn kernel_for(
    b: &ResponseBoundary,
    h: f64,
    steps: usize,
) -> Result<Arc<FohKernel>, KernelError> {
    if let Some(set) = &b.modes {
        return Ok(Arc::new(modal_kernel(set, h, steps)));
    }
    let key = format!("{:?}|{:?}|{}", b.medium, b.geometry, b.damping.to_bits());
    {
        let c = cache().lock().expect("cache");
        for levels in 0..3u32 {
            let fine = h / f64::from(1u32 << levels);
            let need = steps_to_coarsen(steps, levels);
            let found = c.iter().find(|(k, dt, kernel)| {
                *k == key && dt.to_bits() == fine.to_bits() && kernel.steps >= need
            });
            if let Some((_, _, kernel)) = found {
                if levels == 0 && kernel.steps == steps {
                    return Ok(kernel.clone());
                }
                let mut k = kernel.truncated(need);
                for l in (0..levels).rev() {
                    k = k.coarsened(steps_to_coarsen(steps, l));
                }
                return Ok(Arc::new(k));
            }
        }
    }
    let options = ExactOptions {
        damping: b.damping,
        ..ExactOptions::default()
    };
    let kernel = Arc::new(exact_kernel_with(
        &b.medium,
        &b.geometry,
        h,
        steps,
        &options,
    )?);
    let mut c = cache().lock().expect("cache");
    if c.len() >= CACHED_KERNELS {
        c.remove(0);
    }
    c.push((key, h, kernel.clone()));
    Ok(kernel)
}

pub struct Response {
    kernel: Arc<FohKernel>,
    history: History,
    h: f64,
    tol: f64,
    max_it: u32,
    pub stats: SolveStats,
    /// The m = 0 coefficients: displacement (the implicit solve's
    /// compliance), velocity and step integral.
    h0: DMatrix<f64>,
    g0: DMatrix<f64>,
    q0: DMatrix<f64>,
    kb: Vec<f64>,
    closing: BoundaryClosing,
    f_old: Vec<f64>,
    f_new: Vec<f64>,
    w_old: Vec<f64>,
    x: Vec<f64>,
    overlap: Vec<f64>,
    past: Vec<f64>,
    /// Exact work of the contact forces on the boundary so far.
    work: f64,
    /// Time spent building the kernel (0 when a cached one was reused).
    pub kernel_seconds: f64,
    field: Option<FieldModes>,
    /// A precompressed boundary: the static force on each contact and the
    /// static deflection under it (C F0, `response::statics`); the history
    /// convolves the force's departure from F0 (zeros without one).
    f_static: Vec<f64>,
    w_static: Vec<f64>,
    /// w_s - H0 F0 per contact: the static part of the solve's right-hand
    /// side, the same every step.
    w_held: Vec<f64>,
    /// G0 F0 per contact: the static part of the contact velocity's
    /// offset (a damped boundary contact's closing speed).
    wdot_held: Vec<f64>,
}

/// Modal amplitudes for field snapshots, from the force history alone: a
/// mode's displacement at step k is H_0 G_k + a Im(e^{ikx} S_k), S_k =
/// sum_{j<k} e^{-ijx} G_j with G its modal force (the Duhamel sum of the
/// `kernel = "modes"` coefficients). S is brought up to date only at a
/// snapshot, so the modes cost nothing between snapshots and in total one
/// complex multiply-add per mode and step - and only for a scene that
/// records the field.
struct FieldModes {
    /// (H_0, a, x) per mode
    coef: Vec<(f64, f64, f64)>,
    /// phi[contact][mode], as in the mode set
    phi: Vec<Vec<f64>>,
    s_re: Vec<f64>,
    s_im: Vec<f64>,
    /// steps already summed into S
    done: usize,
}

impl FieldModes {
    fn new(set: &ModalSet, h: f64) -> FieldModes {
        let n = set.len();
        FieldModes {
            coef: (0..n)
                .map(|k| mode_displacement_coefficients(set.omega[k], set.mass[k], h))
                .collect(),
            phi: set.phi.clone(),
            s_re: vec![0.0; n],
            s_im: vec![0.0; n],
            done: 0,
        }
    }

    /// q at the newest step of `history` (k = its length - 1).
    fn displacement(&mut self, history: &History, out: &mut [f64]) {
        let forces: Vec<&[f64]> = (0..self.phi.len()).map(|j| history.forces(j)).collect();
        let k = forces[0].len() - 1;
        let g = |n: usize, j: usize| -> f64 {
            forces
                .iter()
                .zip(&self.phi)
                .map(|(f, phi)| f[j] * phi[n])
                .sum()
        };
        for (n, &(h0, a, x)) in self.coef.iter().enumerate() {
            // the rotation is re-seeded at every snapshot, so its rounding
            // grows over one snapshot interval only
            let (s1, c1) = x.sin_cos();
            let (mut sn, mut cs) = (self.done as f64 * x).sin_cos();
            let (mut re, mut im) = (self.s_re[n], self.s_im[n]);
            for j in self.done..k {
                let gj = g(n, j);
                // e^{-ijx} = cs - i sn
                re += gj * cs;
                im -= gj * sn;
                let next = sn * c1 + cs * s1;
                cs = cs * c1 - sn * s1;
                sn = next;
            }
            self.s_re[n] = re;
            self.s_im[n] = im;
            let (sk, ck) = (k as f64 * x).sin_cos();
            out[n] = h0 * g(n, k) + a * (ck * im + sk * re);
        }
        self.done = k;
    }
}

impl Response {
    pub fn new(
        model: &Model,
        solver: &Solver,
        b: &ResponseBoundary,
        h: f64,
    ) -> Result<Response, KernelError> {
        let nc = model.chains.len();
        // one more coefficient than steps: the last step's history reaches it
        let clock = std::time::Instant::now();
        let kernel = kernel_for(b, h, solver.steps as usize + 1)?;
        let kernel_seconds = clock.elapsed().as_secs_f64();
        let n = kernel.steps;
        let mut coef: Vec<Vec<&[f64]>> = Vec::with_capacity(KINDS * nc);
        for i in 0..nc {
            for all in [&kernel.h, &kernel.g, &kernel.q] {
                coef.push((0..nc).map(|j| &all[i * nc + j][1..=n]).collect());
            }
        }
        let history = History::new(&coef, n);
        let m0 = |all: &[Vec<f64>]| DMatrix::from_fn(nc, nc, |i, j| all[i * nc + j][0]);
        let h0 = m0(&kernel.h);
        let f_static: Vec<f64> = match (&model.static_boundary, &model.drives) {
            (Some(_), Some(d)) => d.iter().map(|d| d.f0).collect(),
            _ => vec![0.0; nc],
        };
        let w_static = model
            .static_boundary
            .as_ref()
            .map_or_else(|| vec![0.0; nc], |st| st.w.clone());
        let w_held = (0..nc)
            .map(|j| w_static[j] - (0..nc).map(|i| h0[(j, i)] * f_static[i]).sum::<f64>())
            .collect();
        let g0 = m0(&kernel.g);
        let wdot_held = (0..nc)
            .map(|j| (0..nc).map(|i| g0[(j, i)] * f_static[i]).sum::<f64>())
            .collect();
        Ok(Response {
            h0,
            g0,
            q0: m0(&kernel.q),
            history,
            kernel,
            h,
            tol: solver.iteration_tolerance,
            max_it: solver.max_iterations,
            stats: SolveStats::default(),
            kb: model.chains.iter().map(|c| model.k[c.last()]).collect(),
            closing: BoundaryClosing::new(nc),
            f_old: vec![0.0; nc],
            f_new: vec![0.0; nc],
            w_old: vec![0.0; nc],
            x: vec![0.0; nc],
            overlap: vec![0.0; nc],
            past: vec![0.0; KINDS * nc],
            work: 0.0,
            kernel_seconds,
            field: b.field_modes.as_ref().map(|set| FieldModes::new(set, h)),
            f_static,
            w_static,
            w_held,
            wdot_held,
        })
    }

    /// The field modes' amplitudes at the current step (a scene that
    /// records the field; nothing otherwise).
    pub fn modal_displacement(&mut self, out: &mut [f64]) {
        if let Some(f) = &mut self.field {
            f.displacement(&self.history, out);
        }
    }

    /// The kernel's own error estimate (relative).
    pub fn kernel_error(&self) -> f64 {
        self.kernel.error_estimate
    }

    pub fn images(&self) -> usize {
        self.kernel.images
    }

    /// At rest at t = 0: the history starts with the forces at t = 0 (zero
    /// unless a scene starts in contact) less the static ones. A
    /// precompressed boundary stands at its static deflection, which held
    /// the static force since t = -inf: its energy so far is that force's
    /// work, (1/2) F0 . C F0.
    pub fn init(&mut self, model: &Model, s: &mut State) {
        for (j, ch) in model.chains.iter().enumerate() {
            self.f_old[j] = s.f[ch.last()];
            self.f_new[j] = self.f_old[j] - self.f_static[j];
        }
        self.history.push(&self.f_new);
        s.w_c.copy_from_slice(&self.w_static);
        self.w_old.copy_from_slice(&self.w_static);
        s.wdot_c.fill(0.0);
        self.work = 0.5
            * self
                .f_static
                .iter()
                .zip(&self.w_static)
                .map(|(f, w)| f * w)
                .sum::<f64>();
        s.e_boundary = self.work;
    }

    pub fn advance(
        &mut self,
        model: &Model,
        s: &mut State,
        damping: Option<&Damping>,
    ) -> Result<(), RunError> {
        let nc = model.chains.len();
        for (j, ch) in model.chains.iter().enumerate() {
            self.f_old[j] = s.f[ch.last()];
        }
        for (o, p) in self.past.iter_mut().enumerate() {
            *p = self.history.value(o);
        }
        // w = w_s + past + H0 (F - F0): the solve's right-hand side holds
        // all but H0 F
        for (j, ch) in model.chains.iter().enumerate() {
            self.x[j] =
                s.u[ch.last()] - self.past[KINDS * j] - self.w_held[j] - model.gap[ch.last()];
        }
        self.f_new.copy_from_slice(&self.f_old);
        // the contact point's end velocity is past + G0 (F - F0) (below)
        let (past, held) = (&self.past, &self.wdot_held);
        let wdot_free = |j: usize| past[KINDS * j + 1] - held[j];
        let closing = damping.map(|d| self.closing.closing(model, s, d, wdot_free, &self.g0));
        solve_boundary(
            model,
            s,
            &self.h0,
            &self.x,
            &self.kb,
            &mut self.f_new,
            &mut self.overlap,
            closing,
            (self.tol, self.max_it),
            &mut self.stats,
        )?;
        let mut dw = 0.0;
        for i in 0..nc {
            let (mut w, mut wd, mut wbar) = (
                self.past[KINDS * i],
                self.past[KINDS * i + 1],
                self.past[KINDS * i + 2],
            );
            for j in 0..nc {
                let f = self.f_new[j] - self.f_static[j];
                w += self.h0[(i, j)] * f;
                wd += self.g0[(i, j)] * f;
                wbar += self.q0[(i, j)] * f;
            }
            // the static part: w_s throughout the step
            w += self.w_static[i];
            wbar += self.w_static[i] * self.h;
            let (f1, f0) = (self.f_new[i], self.f_old[i]);
            dw += f1 * w - f0 * self.w_old[i] - (f1 - f0) / self.h * wbar;
            s.w_c[i] = w;
            s.wdot_c[i] = wd;
            self.w_old[i] = w;
        }
        self.work += dw;
        s.e_boundary = self.work;
        for (f, f0) in self.f_new.iter_mut().zip(&self.f_static) {
            *f -= f0;
        }
        self.history.push(&self.f_new);
        Ok(())
    }

    /// For a checkpoint: the force history of every contact, chain after
    /// chain, and (work, w_old...).
    pub fn stored(&self) -> (Vec<f64>, Vec<f64>) {
        let nc = self.f_old.len();
        let forces = (0..nc)
            .flat_map(|j| self.history.forces(j).iter().copied())
            .collect();
        let mut extra = vec![self.work];
        extra.extend_from_slice(&self.w_old);
        (forces, extra)
    }

    pub fn restore(
        &mut self,
        model: &Model,
        s: &State,
        forces: &[f64],
        extra: &[f64],
        stats: SolveStats,
    ) -> Result<(), String> {
        let nc = model.chains.len();
        if extra.len() != 1 + nc || !forces.len().is_multiple_of(nc) {
            return Err("its force history does not fit the scene's chains".into());
        }
        let n = forces.len() / nc;
        let per: Vec<&[f64]> = (0..nc).map(|j| &forces[j * n..(j + 1) * n]).collect();
        self.history.replay(&per);
        self.work = extra[0];
        self.w_old.copy_from_slice(&extra[1..]);
        for (j, ch) in model.chains.iter().enumerate() {
            self.f_old[j] = s.f[ch.last()];
        }
        self.stats = stats;
        Ok(())
    }
}
