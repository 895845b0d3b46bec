//! `graded4` and `graded6`: 4th- and 6th-order compositions that keep their
//! order through Hertz contact events (docs/numerics.md, "Graded event
//! mesh").
//!
//! Why uniform steps stall near order 2.5: at a contact onset or release t0
//! the overlap behaves as (t - t0)^(5/2) on the contact side, so a step of
//! order p at distance tau from the event errs ~ h^(p+1) tau^(3/2 - p); over
//! the steps tau = h, 2h, 3h, ... these sum to ~h^(5/2) whatever p. Landing
//! on the event alone does not cure it, nor does refining within O(h) of it.
//! What does: land on every event, and over a window of fixed length T0 on
//! the contact side of it take steps uniform in s = tau^(1/q), q = 2 for
//! order 4 and q = 2.8 = (6 + 1)/2.5 for order 6. Then every step errs
//! O(h^(p+1)) and the global error is O(h^p); outside the windows the step
//! is the nominal `solver.dt`.
//!
//! A step here:
//! 1. its length: the nominal step, shortened so that the mesh of every
//!    window it is in is kept - after an onset at t0 the mesh is
//!    t0 + (m ds)^q; before a release predicted at t1 (from the overlap,
//!    its rate and the relative acceleration) t1 - (m ds)^q, the mirror
//!    image, ds = h / (q T0^((q-1)/q)) so that the mesh meets the nominal
//!    step at the window's edge;
//! 2. a trial step; a contact whose overlap changed sign across it is an
//!    event, and the step is cut back onto the earliest one by a
//!    safeguarded Newton iteration on the step length (the bracket of
//!    lengths before and after the event is kept; a Newton update outside it
//!    is replaced by bisection), to round-off in the overlap;
//! 3. events whose crossing speed is below `GRAZE` times the scene's impact
//!    speed are grazing: their singular term (~ w^(3/2) in the force) is
//!    negligible, and a Newton iteration on an overlap with a vanishing
//!    rate is ill-conditioned, so the contact's state is updated but not
//!    landed on and no window opens;
//! 4. a contact may open and close (or close and open) inside one step, with
//!    its overlap of one sign at both ends: the cubic Hermite interpolant of
//!    the overlap through both ends' values and rates is checked for an
//!    interior extremum of the other sign. If one is found, and the
//!    crossing speed it implies is not grazing, the step is cut to the
//!    extremum, where the sign change shows, and located like any other.
//!
//! The window T0 is `WINDOW` times the scene's fastest Hertz contact time
//! (`Model::contact_time`: every contact kind at twice the largest impact
//! speed, from the masses and stiffnesses), or t_end if the run is shorter:
//! fixed as h -> 0, which the order needs, and shorter than any contact, so a contact's onset and release
//! windows rarely overlap (where they do, the shorter step is taken).
//!
//! The boundary's modes move by their exact flow, which takes any step
//! length: the splitting's stage coefficients are rebuilt for each new
//! step length (`Splitting::retime`). On modal boundaries the mesh steps
//! are rounded down to a ladder of lengths so that they repeat and their
//! coefficients are cached. The boundary contact's onsets and releases are
//! events like the others.
//!
//! The per-step checks (which contacts may have had an event, which may
//! shape the next step, the relative accelerations) are one vector
//! predicate each (`event4`, `near4`), taken over runs of interior
//! contacts as slices, four contacts a vector, and on any other contact in
//! all four lanes: with N = 100 they were ~45% of a `graded6` step when
//! taken contact by contact, ~20% now.

use super::Scheme;
use crate::error::RunError;
use crate::model::{BoundaryModel, Model};
use crate::solver::Solver;
use crate::state::State;
use wide::{f64x4, CmpGt, CmpLe, CmpLt};

/// Window length T0 over the scene's fastest contact time.
pub const WINDOW: f64 = 0.125;
/// Events slower than this times the largest impact speed are grazing.
pub const GRAZE: f64 = 1e-6;
/// Rungs per octave of the ladder the mesh steps are rounded down to on
/// modal boundaries, so that their lengths repeat and the stage
/// coefficients of each length are built once (`Splitting::retime`).
pub const RUNGS: f64 = 8.0;
pub const RUNGS_MAX: usize = 8 * 40;
/// Rung k of the ladder from `top`: top 2^(-k/RUNGS). The graded mesh's
/// modal step lengths and `adaptive`'s nominal steps both, so that a
/// nominal step is a ladder length exactly.
pub fn rung(top: f64, k: usize) -> f64 {
    top * (-(k as f64) / RUNGS).exp2()
}

/// Newton iterations of one landing, and locate rounds of one step.
const NEWTON_MAX: usize = 40;
const ROUNDS_MAX: usize = 8;

/// One contact that can open and close: its overlap lives at `s.d[g]`.
#[derive(Clone, Copy)]
struct Contact {
    g: usize,
    /// Interior: the granule on the right; boundary: None.
    right: Option<usize>,
    /// Boundary contacts: the chain.
    chain: usize,
    gap: f64,
}

/// Contacts in index order, as runs of at least four interior ones
/// (contact j0 + i between granules g0 + i and g0 + i + 1) and single
/// others (boundary contacts, shorter runs): the per-step scans go over
/// runs as plain slices, four contacts at a time, and take a single one
/// in all four lanes.
#[derive(Clone, Copy)]
enum Segment {
    Run { j0: usize, g0: usize, len: usize },
    Single(usize),
}

/// Lanes i .. i + 4 of x.
#[inline(always)]
fn ld(x: &[f64], i: usize) -> f64x4 {
    f64x4::from(<[f64; 4]>::try_from(&x[i..i + 4]).expect("four lanes"))
}

/// Indices i of 0..len (len >= 4) where lane i - b of `hits4(b)` is set,
/// offset by j0, appended to `out`: four contacts a vector, with no branch
/// per contact where none of the four has a hit. `hits4(b)` reads lanes
/// b .. b + 4 of its slices, so the last, partial group is read as the
/// four ending at len with the lanes before the group masked.
#[inline(always)]
fn push_hits<F: Fn(usize) -> f64x4>(out: &mut Vec<usize>, j0: usize, len: usize, hits4: F) {
    for base in (0..len).step_by(4) {
        let b = base.min(len - 4);
        let mask = hits4(b).move_mask() & !((1 << (base - b)) - 1);
        if mask != 0 {
            out.extend((0..4).filter(|l| mask & (1 << l) != 0).map(|l| j0 + b + l));
        }
    }
}

/// Lanes whose contact may have had an event over a step: its overlap d1
/// is on the other side of zero than its state says (d1 sign < 0, sign +1
/// closed and -1 open), or its rate changed sign from w0 to w1 (an
/// interior extremum, `hidden_crossing`).
#[inline(always)]
fn event4(sign: f64x4, d1: f64x4, w0: f64x4, w1: f64x4) -> f64x4 {
    let z = f64x4::ZERO;
    (d1 * sign).cmp_lt(z) | (w0.cmp_gt(z) ^ w1.cmp_gt(z))
}

/// Lanes whose closed contact may shape a step from time t (`mesh_step`):
/// inside its onset window, or with a release that the overlap's
/// quadratic d + w r + a r^2/2 does not rule out within a window and that
/// is not grazing (`release_in`'s own first test, so that contacts at rest
/// need no look either).
#[inline(always)]
fn near4(
    (t, window, g2): (f64, f64, f64),
    sign: f64x4,
    onset: f64x4,
    (d, w, a): (f64x4, f64x4, f64x4),
) -> f64x4 {
    let (z, wv) = (f64x4::ZERO, f64x4::splat(window));
    let bound = (w.abs() + f64x4::splat(0.5) * a.abs() * wv) * wv;
    let release = d.cmp_le(bound * f64x4::splat(1.0 + 1e-9))
        & (w * w - f64x4::splat(2.0) * a * d).cmp_gt(f64x4::splat(g2));
    sign.cmp_gt(z) & ((f64x4::splat(t) - onset).cmp_lt(wv) | release)
}

/// The per-contact bookkeeping of a `Graded` at one step (`save`).
#[derive(Clone, Default)]
pub struct Memo {
    sign: Vec<f64>,
    onset: Vec<f64>,
    arel: Vec<f64>,
    prev: f64,
    stats: GradedStats,
}

impl Memo {
    /// The length of the step before the saved one.
    pub fn prev(&self) -> f64 {
        self.prev
    }
}

/// Event counts of a graded run (the summary's).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct GradedStats {
    pub steps: u64,
    /// Onsets and releases seen (landed and grazing).
    pub events: u64,
    /// Events landed on exactly.
    pub landings: u64,
    /// Trial steps computed and thrown away (event detection, Newton).
    pub discarded: u64,
}

pub struct Graded {
    /// Times where a drive's force has a kink (a pulse's end, a force
    /// table's points), increasing: the mesh lands on each, since a step
    /// across one errs O(h^3) whatever the scheme's order.
    kinks: Vec<f64>,
    scheme: Scheme,
    /// The nominal step (fixed for `graded4`/`graded6`; `adaptive` varies
    /// it), and the step the ladder of modal step lengths starts from.
    h: f64,
    top: f64,
    q: f64,
    window: f64,
    ds: f64,
    w_graze: f64,
    contacts: Vec<Contact>,
    /// Per contact +1 closed, -1 open (a number, for the vector scans: the
    /// contact flipped where d sign < 0; `closed(j)` reads it).
    sign: Vec<f64>,
    /// Time of the contact's last landed onset (-inf: none to grade after).
    onset: Vec<f64>,
    /// Relative acceleration at the state's time (release prediction).
    arel: Vec<f64>,
    /// Length of the last accepted step.
    prev: f64,
    start: State,
    start_q: Vec<f64>,
    start_v: Vec<f64>,
    /// Modal boundaries: h 2^(-k/RUNGS), k = 0, 1, ... (empty otherwise).
    ladder: Vec<f64>,
    /// The contacts that may have an event in the current step
    /// (`candidates`; capacity for all, no allocation per step).
    cand: Vec<usize>,
    segments: Vec<Segment>,
    /// The closed contacts whose windows may shape the next step
    /// (`mesh_step`).
    watch: Vec<usize>,
    pub stats: GradedStats,
}

impl Graded {
    pub fn new(model: &Model, solver: &Solver, s: &State) -> Result<Graded, RunError> {
        let scheme = Scheme::new(model, solver, solver.method, solver.dt)?;
        let q = if solver.method == crate::scene::Method::Graded6 {
            2.8
        } else {
            2.0
        };
        let h = solver.dt;
        // no window longer than the run: its mesh meets the nominal step at
        // the window's edge, and a run shorter than T0 would otherwise grade
        // towards an edge it never reaches (a run of t_end << T0 whose
        // nominal step is t_end took ~ (T0 / t_end)^((q-1)/q) mesh steps)
        let window = (WINDOW * model.contact_time).min(model.t_end);
        let mut contacts = Vec::new();
        for (c, ch) in model.chains.iter().enumerate() {
            for g in ch.range() {
                if model.k[g] <= 0.0 {
                    continue;
                }
                let right = (g != ch.last()).then_some(g + 1);
                if right.is_none() && matches!(model.boundary, BoundaryModel::Free) {
                    continue;
                }
                contacts.push(Contact {
                    g,
                    right,
                    chain: c,
                    gap: model.gap[g],
                });
            }
        }
        let n = contacts.len();
        // the scene's speed (a pulse alone has no impact speed, and a zero
        // reference would land on every ~1e-40 wiggle)
        let v_ref = model.speed_scale();
        let mut kinks: Vec<f64> = model
            .drives
            .iter()
            .flatten()
            .flat_map(|d| {
                d.pulse
                    .map(|(_, tau)| tau)
                    .into_iter()
                    .chain(d.table.iter().map(|&(t, _)| t))
            })
            .filter(|&t| t > 0.0)
            .collect();
        kinks.sort_by(f64::total_cmp);
        kinks.dedup();
        Ok(Graded {
            kinks,
            scheme,
            h,
            top: h,
            q,
            window,
            ds: h / (q * window.powf((q - 1.0) / q)),
            w_graze: GRAZE * v_ref,
            sign: vec![-1.0; n],
            onset: vec![f64::NEG_INFINITY; n],
            arel: vec![0.0; n],
            prev: h,
            start: s.clone(),
            start_q: Vec::new(),
            start_v: Vec::new(),
            ladder: if matches!(model.boundary, BoundaryModel::Modal(_)) {
                (0..RUNGS_MAX).map(|k| rung(h, k)).collect()
            } else {
                Vec::new()
            },
            cand: Vec::with_capacity(n),
            segments: segments(&contacts),
            watch: Vec::with_capacity(n),
            contacts,
            stats: GradedStats::default(),
        })
    }

    pub fn scheme(&self) -> &Scheme {
        &self.scheme
    }

    pub fn scheme_mut(&mut self) -> &mut Scheme {
        &mut self.scheme
    }

    pub fn prev(&self) -> f64 {
        self.prev
    }

    /// The order of the composition (4 or 6).
    pub fn order(&self) -> i32 {
        if self.q > 2.0 {
            6
        } else {
            4
        }
    }

    /// A new nominal step (`adaptive`'s controller): the mesh of every
    /// window continues from where it is with the new spacing; the ladder
    /// of modal step lengths stays that of the first step.
    pub fn set_nominal(&mut self, h: f64) {
        self.h = h;
        self.ds = h / (self.q * self.window.powf((self.q - 1.0) / self.q));
    }

    /// Copy the per-contact bookkeeping and step counts into `m` (the
    /// controller's rejected steps go back to it).
    pub fn save(&self, m: &mut Memo) {
        m.sign.clone_from(&self.sign);
        m.onset.clone_from(&self.onset);
        m.arel.clone_from(&self.arel);
        m.prev = self.prev;
        m.stats = self.stats;
    }

    pub fn recall(&mut self, m: &Memo) {
        self.sign.clone_from(&m.sign);
        self.onset.clone_from(&m.onset);
        self.arel.clone_from(&m.arel);
        self.prev = m.prev;
        self.stats = m.stats;
    }

    /// The state at the start of the last step, and the scheme's pair then.
    pub fn start(&self) -> (&State, &[f64], &[f64]) {
        (&self.start, &self.start_q, &self.start_v)
    }

    /// The last step was taken as two halves of its length instead (the
    /// controller keeps the more accurate pair): the next step follows one
    /// of half the length.
    pub fn took_halves(&mut self) {
        self.prev *= 0.5;
    }

    /// Whether contact j of the last step's end state `s` is on the side of
    /// zero its bookkeeping says (an accepted alternative end state must
    /// not contradict it).
    pub fn consistent(&self, s: &State) -> bool {
        (0..self.contacts.len()).all(|j| {
            let d = s.d[self.contacts[j].g];
            if self.closed(j) {
                d >= 0.0
            } else {
                d <= 0.0
            }
        })
    }

    /// Per contact: closed (1/0), the last onset's time (-inf: none) and the
    /// relative acceleration, for a checkpoint.
    pub fn contact_arrays(&self) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        (
            self.sign
                .iter()
                .map(|&x| f64::from(u8::from(x > 0.0)))
                .collect(),
            self.onset.clone(),
            self.arel.clone(),
        )
    }

    /// Continue from a checkpoint taken by `contact_arrays`, `prev` and the
    /// scheme's stored pair; the state is the checkpoint's.
    pub fn restore(
        &mut self,
        q: &[f64],
        v: &[f64],
        (closed, onset, arel): (&[f64], &[f64], &[f64]),
        prev: f64,
        (steps, events, landings, discarded): (u64, u64, u64, u64),
    ) -> Result<(), String> {
        let n = self.contacts.len();
        if closed.len() != n || onset.len() != n || arel.len() != n {
            return Err(format!("it holds {} contacts, the scene {n}", closed.len()));
        }
        match self.scheme.pair_mut() {
            Some((sq, sv)) if sq.len() == q.len() && sv.len() == v.len() => {
                sq.copy_from_slice(q);
                sv.copy_from_slice(v);
            }
            None if q.is_empty() && v.is_empty() => {}
            _ => return Err(format!("it holds {} modes", q.len())),
        }
        for (j, &x) in closed.iter().enumerate() {
            self.set_closed(j, x != 0.0);
        }
        self.onset.copy_from_slice(onset);
        self.arel.copy_from_slice(arel);
        self.prev = prev;
        self.stats = GradedStats {
            steps,
            events,
            landings,
            discarded,
        };
        Ok(())
    }

    pub fn init(&mut self, model: &Model, s: &mut State) {
        self.scheme.init(model, s);
        for j in 0..self.contacts.len() {
            let (d, w) = (s.d[self.contacts[j].g], self.rate(s, j));
            // touching at rest counts as closed: a contact that starts
            // loading from rest with zero overlap and rate is smooth there
            // (its overlap grows as a high power of time)
            self.set_closed(j, d > 0.0 || (d == 0.0 && w >= 0.0));
            if d == 0.0 && w > self.w_graze {
                self.onset[j] = s.t;
            }
            self.arel[j] = self.accel(s, j, None, 0.0);
        }
        if let Some((q, v)) = self.scheme.pair_mut() {
            self.start_q = q.clone();
            self.start_v = v.clone();
        }
    }

    /// Rate of the overlap of contact j.
    #[inline]
    fn rate(&self, s: &State, j: usize) -> f64 {
        let c = &self.contacts[j];
        match c.right {
            Some(r) => s.v[c.g] - s.v[r],
            None => s.v[c.g] - s.wdot_c[c.chain],
        }
    }

    /// Relative acceleration of contact j; the boundary's side by a finite
    /// difference of its contact velocity over the step from `before`.
    fn accel(&self, s: &State, j: usize, before: Option<&State>, h: f64) -> f64 {
        let c = &self.contacts[j];
        match c.right {
            Some(r) => s.a[c.g] - s.a[r],
            None => {
                let wdd = before.map_or(0.0, |b| (s.wdot_c[c.chain] - b.wdot_c[c.chain]) / h);
                s.a[c.g] - wdd
            }
        }
    }

    #[inline]
    fn closed(&self, j: usize) -> bool {
        self.sign[j] > 0.0
    }

    fn set_closed(&mut self, j: usize, closed: bool) {
        self.sign[j] = if closed { 1.0 } else { -1.0 };
    }

    /// Every contact's relative acceleration at the end of a step of h.
    fn accelerations(&mut self, s: &State, h: f64) {
        for i in 0..self.segments.len() {
            match self.segments[i] {
                Segment::Run { j0, g0, len } => {
                    let a = &s.a[g0..=g0 + len];
                    for (i, x) in self.arel[j0..j0 + len].iter_mut().enumerate() {
                        *x = a[i] - a[i + 1];
                    }
                }
                Segment::Single(j) => self.arel[j] = self.accel(s, j, Some(&self.start), h),
            }
        }
    }

    /// Size of the numbers the overlap of contact j is the difference of.
    fn scale(&self, s: &State, j: usize) -> f64 {
        let c = &self.contacts[j];
        let other = match c.right {
            Some(r) => s.u[r],
            None => s.w_c[c.chain],
        };
        s.u[c.g].abs() + other.abs() + c.gap.abs()
    }

    /// The overlap of contact j is on the other side of zero than its
    /// state says (`event4`'s first test).
    fn flipped(&self, s: &State, j: usize) -> bool {
        s.d[self.contacts[j].g] * self.sign[j] < 0.0
    }

    /// Time from now to the release of closed contact j predicted from its
    /// overlap d, rate w and relative acceleration a (the first positive
    /// root of d + w r + a r^2/2 crossed faster than grazing; inf if none).
    fn release_in(&self, d: f64, w: f64, a: f64) -> f64 {
        let disc = w * w - 2.0 * a * d;
        if disc <= self.w_graze * self.w_graze {
            return f64::INFINITY;
        }
        let sq = disc.sqrt();
        if w <= 0.0 {
            (2.0 * d / (sq - w)).max(0.0)
        } else if a < 0.0 {
            (w + sq) / -a
        } else {
            f64::INFINITY
        }
    }

    /// The closed contacts that may constrain a step from `s` into `watch`:
    /// inside their onset window, or with a release the overlap's quadratic
    /// does not rule out within a window (d + w r + a r^2/2 > 0 over all
    /// of it for the rest: most closed contacts, most steps).
    fn watched(&mut self, s: &State) {
        let at = (s.t, self.window, self.w_graze * self.w_graze);
        self.watch.clear();
        for seg in &self.segments {
            match *seg {
                Segment::Run { j0, g0, len } => {
                    let (d, v) = (&s.d[g0..g0 + len], &s.v[g0..=g0 + len]);
                    let (sg, on) = (&self.sign[j0..j0 + len], &self.onset[j0..j0 + len]);
                    let ar = &self.arel[j0..j0 + len];
                    push_hits(&mut self.watch, j0, len, |i| {
                        let w = ld(v, i) - ld(v, i + 1);
                        near4(at, ld(sg, i), ld(on, i), (ld(d, i), w, ld(ar, i)))
                    });
                }
                Segment::Single(j) => {
                    let (d, w) = (s.d[self.contacts[j].g], self.rate(s, j));
                    let [sign, onset, d, w, a] =
                        [self.sign[j], self.onset[j], d, w, self.arel[j]].map(f64x4::splat);
                    if near4(at, sign, onset, (d, w, a)).any() {
                        self.watch.push(j);
                    }
                }
            }
        }
    }

    /// The step the windows allow from the state's time (at most h), and
    /// whether it is a step past a predicted release (to be taken as is).
    fn mesh_step(&mut self, s: &State) -> (f64, bool) {
        let (q, iq, ds) = (self.q, 1.0 / self.q, self.ds);
        let mut dt = self.h;
        let mut past = false;
        self.watched(s);
        for &j in &self.watch {
            let tau = s.t - self.onset[j];
            if tau < self.window {
                let st = tau.max(0.0).powf(iq);
                dt = dt.min((st + ds).powf(q) - tau);
            }
            let (d, w) = (s.d[self.contacts[j].g], self.rate(s, j));
            let r = self.release_in(d, w, self.arel[j]);
            if r < self.window {
                let sr = r.powf(iq);
                // mirror image of the onset mesh; inside its last cell,
                // step past the predicted release so that the trial step
                // sees it and the landing finds it
                let (cand, over) = if sr > 1.5 * ds {
                    (r - (sr - ds).powf(q), false)
                } else {
                    (1.5 * r + 1e-3 * ds.powf(q), true)
                };
                if cand < dt {
                    (dt, past) = (cand, over);
                }
            }
        }
        if !past && dt < self.h && !self.ladder.is_empty() {
            // down to the ladder: a shorter step keeps the mesh's bound
            let k = (RUNGS * (self.top / dt).log2()).ceil() as usize;
            if let Some(&rung) = self.ladder.get(k) {
                dt = rung.min(dt);
            }
        }
        (dt, past)
    }

    /// A step of h is a ladder step (its modal coefficients are cached).
    pub fn on_ladder(&self, h: f64) -> bool {
        if self.ladder.is_empty() || h.is_nan() || h <= 0.0 {
            return false;
        }
        let k = (RUNGS * (self.top / h).log2()).round();
        k >= 0.0 && self.ladder.get(k as usize) == Some(&h)
    }

    /// Back to the start of the step.
    pub fn restart(&mut self, s: &mut State) {
        s.copy_from(&self.start);
        if let Some((q, v)) = self.scheme.pair_mut() {
            q.copy_from_slice(&self.start_q);
            v.copy_from_slice(&self.start_v);
        }
    }

    fn trial(&mut self, model: &Model, s: &mut State, h: f64) -> Result<(), RunError> {
        self.restart(s);
        self.stats.discarded += 1;
        self.scheme.step_of(model, s, (h, self.prev), false)
    }

    /// Overlap (d0, w0) at the start and (d1, w1) at the end of contact j.
    fn ends(&self, s: &State, j: usize) -> (f64, f64, f64, f64) {
        let g = self.contacts[j].g;
        (
            self.start.d[g],
            self.rate(&self.start, j),
            s.d[g],
            self.rate(s, j),
        )
    }

    /// Land on the event of contact j inside (0, hi): a safeguarded Newton
    /// iteration on the step length (the overlap's rate at the end of the
    /// trial step is its derivative in the step length to the scheme's
    /// order). Leaves the landed step in `s` and returns its length.
    fn land(
        &mut self,
        model: &Model,
        s: &mut State,
        j: usize,
        hi: f64,
        guess: f64,
    ) -> Result<f64, RunError> {
        let before = self.sign[j];
        let (mut lo, mut up) = (0.0, hi);
        let mut h = guess.clamp(1e-3 * hi, 0.999 * hi);
        for _ in 0..NEWTON_MAX {
            self.trial(model, s, h)?;
            let g = s.d[self.contacts[j].g];
            let gp = self.rate(s, j);
            if g * before > 0.0 {
                lo = h;
            } else {
                up = h;
            }
            let next = if gp != 0.0 {
                h - g / gp
            } else {
                0.5 * (lo + up)
            };
            if g.abs() <= 4.0 * f64::EPSILON * (self.scale(s, j) + gp.abs() * h)
                || (next - h).abs() <= 1e-13 * h
                || up - lo <= 1e-15 * hi
            {
                break;
            }
            h = if lo < next && next < up {
                next
            } else {
                0.5 * (lo + up)
            };
        }
        Ok(h)
    }

    /// One accepted step, ending at or before `t_end`.
    pub fn step(&mut self, model: &Model, s: &mut State, t_end: f64) -> Result<(), RunError> {
        let t = s.t;
        let remaining = t_end - t;
        let (mut hi, _) = self.mesh_step(s);
        if t + hi <= t {
            // a mesh step below the resolution of t (its powers underflow in
            // runs of a few subnormals): the shortest step that moves time
            hi = t.next_up() - t;
        }
        // land on the next kink of a drive
        let k = self
            .kinks
            .partition_point(|&tk| tk <= t + 4.0 * f64::EPSILON * tk);
        if let Some(&tk) = self.kinks.get(k) {
            if t + hi > tk {
                hi = tk - t;
            }
        }
        let mut last = false;
        if hi >= remaining {
            hi = remaining;
            last = true;
        }
        self.start.copy_from(s);
        if let Some((q, v)) = self.scheme.pair_mut() {
            self.start_q.copy_from_slice(q);
            self.start_v.copy_from_slice(v);
        }
        // the modal coefficients depend on the step's length alone
        let repeats = self.on_ladder(hi);
        self.scheme.step_of(model, s, (hi, self.prev), repeats)?;
        // counted like the trials; the step taken is uncounted at the end
        self.stats.discarded += 1;
        let n = self.contacts.len();
        let mut landed = false;
        for round in 0..ROUNDS_MAX {
            // the earliest event in (0, hi), and any hidden double crossing
            let mut first: Option<(usize, f64)> = None;
            let mut hidden = f64::INFINITY;
            self.candidates(s);
            for i in 0..self.cand.len() {
                let j = self.cand[i];
                let (d0, w0, d1, w1) = self.ends(s, j);
                if self.flipped(s, j) {
                    if w1.abs() > self.w_graze {
                        let at = hermite_root(d0, w0, d1, w1, hi);
                        if first.is_none_or(|(_, b)| at < b) {
                            first = Some((j, at));
                        }
                    }
                } else if let Some(th) =
                    hidden_crossing(d0, w0, d1, w1, hi, self.closed(j), self.w_graze)
                {
                    hidden = hidden.min(th * hi);
                }
            }
            if hidden.is_finite() && first.is_none_or(|(_, b)| hidden < b) && round + 1 < ROUNDS_MAX
            {
                hi = hidden;
                last = false;
                self.trial(model, s, hi)?;
                continue;
            }
            let Some((j, guess)) = first else { break };
            let h_land = self.land(model, s, j, hi, guess)?;
            if t + h_land <= t {
                // the event is at the step's start to round-off (a run of a
                // few subnormal steps): landing on it would not move time,
                // so the step is taken as it was, its events as grazing
                self.trial(model, s, hi)?;
                break;
            }
            hi = h_land;
            last = false;
            landed = true;
            // another contact changed before this one: locate it in (0, hi)
            let earlier = (0..n).any(|k| {
                k != j
                    && self.flipped(s, k)
                    && self.rate(s, k).abs() > self.w_graze
                    && !self.at_zero(s, k, hi)
            });
            if !earlier || round + 1 == ROUNDS_MAX {
                break;
            }
        }
        // apply the events of the step: landed ones (at zero overlap) open
        // a window; the rest are grazing and only change state. Without a
        // landing only a contact that flipped can have one, and each is
        // among the last round's candidates.
        let t_new = if last { t_end } else { t + hi };
        let all = landed || self.cand.len() == n;
        for i in 0..if all { n } else { self.cand.len() } {
            let j = if all { i } else { self.cand[i] };
            // a landed contact may end on its old side of zero by round-off
            let landed_here = landed && self.at_zero(s, j, hi) && self.crossed(s, j);
            if !(self.flipped(s, j) || landed_here) {
                continue;
            }
            self.stats.events += 1;
            let significant = self.rate(s, j).abs() > self.w_graze;
            let exact = landed && self.at_zero(s, j, hi);
            if significant && exact {
                self.stats.landings += 1;
                self.set_closed(j, !self.closed(j));
                self.onset[j] = if self.closed(j) {
                    t_new
                } else {
                    f64::NEG_INFINITY
                };
            } else {
                self.set_closed(j, s.d[self.contacts[j].g] > 0.0);
                self.onset[j] = f64::NEG_INFINITY;
            }
        }
        self.accelerations(s, hi);
        self.prev = hi;
        s.t = t_new;
        self.stats.steps += 1;
        self.stats.discarded -= 1;
        Ok(())
    }

    /// The contacts that may have an event in the step from `start` to `s`:
    /// those whose overlap changed sign against their state, or whose rate
    /// changed sign (an interior extremum, `hidden_crossing`). One tight
    /// pass over the overlaps and velocities; every other contact is
    /// skipped by the checks that follow, so they see the same events.
    fn candidates(&mut self, s: &State) {
        self.cand.clear();
        let start = &self.start;
        for seg in &self.segments {
            match *seg {
                Segment::Run { j0, g0, len } => {
                    let d = &s.d[g0..g0 + len];
                    let (v0, v1) = (&start.v[g0..=g0 + len], &s.v[g0..=g0 + len]);
                    let sg = &self.sign[j0..j0 + len];
                    push_hits(&mut self.cand, j0, len, |i| {
                        let (w0, w1) = (ld(v0, i) - ld(v0, i + 1), ld(v1, i) - ld(v1, i + 1));
                        event4(ld(sg, i), ld(d, i), w0, w1)
                    });
                }
                Segment::Single(j) => {
                    let (w0, w1) = (self.rate(start, j), self.rate(s, j));
                    let d = s.d[self.contacts[j].g];
                    let [sign, d, w0, w1] = [self.sign[j], d, w0, w1].map(f64x4::splat);
                    if event4(sign, d, w0, w1).any() {
                        self.cand.push(j);
                    }
                }
            }
        }
    }

    /// The overlap of contact j is zero to round-off at the end of a
    /// landed step of length h.
    fn at_zero(&self, s: &State, j: usize, h: f64) -> bool {
        let d = s.d[self.contacts[j].g];
        d.abs() <= 4.0 * f64::EPSILON * self.scale(s, j) + 1e-12 * self.rate(s, j).abs() * h
    }

    /// Contact j moved towards the other state over the step (for a landing
    /// whose overlap ended on the old side of zero by round-off).
    fn crossed(&self, s: &State, j: usize) -> bool {
        let w = self.rate(s, j);
        let towards = if self.closed(j) { w < 0.0 } else { w > 0.0 };
        towards && w.abs() > self.w_graze && {
            let d0 = self.start.d[self.contacts[j].g];
            if self.closed(j) {
                d0 > 0.0
            } else {
                d0 < 0.0
            }
        }
    }
}

/// The contacts as runs of at least four consecutive interior ones and
/// single others, in index order.
fn segments(contacts: &[Contact]) -> Vec<Segment> {
    let mut runs: Vec<(usize, usize, usize)> = Vec::new();
    for (j, c) in contacts.iter().enumerate() {
        match runs.last_mut() {
            Some((j0, g0, len))
                if c.right.is_some()
                    && contacts[*j0].right.is_some()
                    && *j0 + *len == j
                    && *g0 + *len == c.g =>
            {
                *len += 1;
            }
            _ => runs.push((j, c.g, 1)),
        }
    }
    let mut out = Vec::new();
    for (j0, g0, len) in runs {
        if len >= 4 && contacts[j0].right.is_some() {
            out.push(Segment::Run { j0, g0, len });
        } else {
            out.extend((j0..j0 + len).map(Segment::Single));
        }
    }
    out
}

/// The cubic Hermite interpolant of an overlap over a step of h, through
/// (d0, w0) and (d1, w1), as coefficients of theta = t/h.
fn hermite(d0: f64, w0: f64, d1: f64, w1: f64, h: f64) -> [f64; 4] {
    let (m0, m1) = (h * w0, h * w1);
    [
        d0,
        m0,
        -3.0 * d0 - 2.0 * m0 + 3.0 * d1 - m1,
        2.0 * d0 + m0 - 2.0 * d1 + m1,
    ]
}

fn eval(p: &[f64; 4], th: f64) -> f64 {
    ((p[3] * th + p[2]) * th + p[1]) * th + p[0]
}

/// First zero in (0, h) of the Hermite interpolant of an overlap that
/// changed sign over the step: the Newton iteration's start.
fn hermite_root(d0: f64, w0: f64, d1: f64, w1: f64, h: f64) -> f64 {
    let p = hermite(d0, w0, d1, w1, h);
    const N: usize = 32;
    let s0 = d0 > 0.0;
    let mut prev = (0.0, d0);
    for i in 1..=N {
        let th = i as f64 / N as f64;
        let v = eval(&p, th);
        if (v > 0.0) != s0 {
            let (t0, v0) = prev;
            return h * (t0 + (th - t0) * v0 / (v0 - v));
        }
        prev = (th, v);
    }
    h * d0 / (d0 - d1)
}

/// An interior extremum, of the other sign than the contact's state, of the
/// Hermite interpolant of an overlap with one sign at both ends: the
/// contact opened and closed (or closed and opened) inside the step. Its
/// position theta in (0, 1), if the crossing speed it implies
/// (sqrt(2 |d''| |extremum|)) is not grazing.
fn hidden_crossing(
    d0: f64,
    w0: f64,
    d1: f64,
    w1: f64,
    h: f64,
    closed: bool,
    w_graze: f64,
) -> Option<f64> {
    // an interior extremum needs the rate to change sign
    if (w0 > 0.0) == (w1 > 0.0) || h <= 0.0 {
        return None;
    }
    let p = hermite(d0, w0, d1, w1, h);
    let (a, b, c) = (3.0 * p[3], 2.0 * p[2], p[1]);
    let mut roots = [f64::NAN; 2];
    if a.abs() <= 1e-14 * (b.abs() + c.abs()) {
        if b != 0.0 {
            roots[0] = -c / b;
        }
    } else {
        let disc = b * b - 4.0 * a * c;
        if disc < 0.0 {
            return None;
        }
        let sq = disc.sqrt();
        let qq = -0.5 * (b + b.signum() * sq);
        roots = [qq / a, if qq != 0.0 { c / qq } else { f64::NAN }];
    }
    let curvature = (w1 - w0).abs() / h;
    roots
        .into_iter()
        .filter(|th| *th > 0.0 && *th < 1.0)
        .find(|&th| {
            let x = eval(&p, th);
            let other = if closed { x < 0.0 } else { x > 0.0 };
            other && (2.0 * curvature * x.abs()).sqrt() > w_graze
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two chains end to end on a wall: 6 granules (5 interior contacts and
    /// a boundary one), then 3 (2 interior, too few for a run, and a
    /// boundary one).
    #[test]
    fn segments_are_runs_of_four_or_more_interior_contacts() {
        let c = |g: usize, interior: bool, chain: usize| Contact {
            g,
            right: interior.then_some(g + 1),
            chain,
            gap: 0.0,
        };
        let mut contacts: Vec<Contact> = (0..5).map(|g| c(g, true, 0)).collect();
        contacts.push(c(5, false, 0));
        contacts.extend([c(6, true, 1), c(7, true, 1), c(8, false, 1)]);
        let got: Vec<String> = segments(&contacts)
            .iter()
            .map(|s| match *s {
                Segment::Run { j0, g0, len } => format!("run {j0} {g0} {len}"),
                Segment::Single(j) => format!("single {j}"),
            })
            .collect();
        assert_eq!(
            got,
            ["run 0 0 5", "single 5", "single 6", "single 7", "single 8"]
        );
    }

    #[test]
    fn hermite_root_of_a_line_is_exact() {
        // d = -1 + 4 t over h = 1: zero at 0.25
        let r = hermite_root(-1.0, 4.0, 3.0, 4.0, 1.0);
        assert!((r - 0.25).abs() < 1e-12, "{r}");
    }

    #[test]
    fn a_touch_inside_a_step_is_found() {
        // d = -(t - 0.5)^2 + 0.01 over h = 1: positive near 0.5
        let (d0, w0, d1, w1) = (-0.24, 1.0, -0.24, -1.0);
        let th = hidden_crossing(d0, w0, d1, w1, 1.0, false, 1e-6).expect("found");
        assert!((th - 0.5).abs() < 1e-12, "{th}");
        // the same parabola, lower: no touch
        assert!(hidden_crossing(-0.26, 1.0, -0.26, -1.0, 1.0, false, 1e-6).is_none());
    }
}
