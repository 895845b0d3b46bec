//! Quadrature for contact responses: Gauss-Legendre rules, endpoint-clustering
//! maps, and the first-order-hold (FOH) moments of a response over every step.
//!
//! Every FOH coefficient is an integral of h over one to three step intervals
//! against a polynomial weight that is non-negative there, so all of them
//! follow from five weighted interval integrals per step ("moments") with no
//! subtraction of nearly equal numbers - except G, which is a first difference
//! of interval means (see `assemble`).

use rayon::prelude::*;

/// An n-point Gauss-Legendre rule on [0, 1].
#[derive(Debug, Clone)]
pub struct Gauss {
    pub x: Vec<f64>,
    pub w: Vec<f64>,
}

impl Gauss {
    /// Nodes by Newton's method on P_n from the asymptotic first guess;
    /// the weight comes from P_n' at the converged node, so both are
    /// accurate to a few ulps for the n used here (<= a few hundred).
    pub fn new(n: usize) -> Gauss {
        assert!(n >= 1);
        let mut x = vec![0.0; n];
        let mut w = vec![0.0; n];
        let nf = n as f64;
        for i in 0..n.div_ceil(2) {
            let mut z = (std::f64::consts::PI * (i as f64 + 0.75) / (nf + 0.5)).cos();
            let mut dp = 1.0;
            for _ in 0..100 {
                let (p, d) = legendre(n, z);
                dp = d;
                let dz = p / d;
                z -= dz;
                if dz.abs() <= 1e-16 * z.abs().max(1e-300) {
                    dp = legendre(n, z).1;
                    break;
                }
            }
            let wi = 2.0 / ((1.0 - z * z) * dp * dp);
            // on [0, 1]: x = (1 + z)/2, weight halves
            x[i] = 0.5 * (1.0 - z);
            x[n - 1 - i] = 0.5 * (1.0 + z);
            w[i] = 0.5 * wi;
            w[n - 1 - i] = 0.5 * wi;
        }
        if n % 2 == 1 {
            x[n / 2] = 0.5;
        }
        Gauss { x, w }
    }

    pub fn len(&self) -> usize {
        self.x.len()
    }

    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// int_a^b f with the plain rule.
    pub fn integrate(&self, a: f64, b: f64, mut f: impl FnMut(f64) -> f64) -> f64 {
        let l = b - a;
        let mut s = 0.0;
        for (x, w) in self.x.iter().zip(&self.w) {
            s += w * f(a + l * x);
        }
        s * l
    }
}

/// P_n(z) and P_n'(z) by the three-term recurrence.
fn legendre(n: usize, z: f64) -> (f64, f64) {
    let (mut p0, mut p1) = (1.0, z);
    for k in 2..=n {
        let kf = k as f64;
        let p2 = ((2.0 * kf - 1.0) * z * p1 - (kf - 1.0) * p0) / kf;
        p0 = p1;
        p1 = p2;
    }
    if n == 0 {
        return (1.0, 0.0);
    }
    let d = n as f64 * (z * p1 - p0) / (z * z - 1.0);
    (p1, d)
}

/// Which ends of an interval carry an integrable singularity of the
/// integrand (a power or a power times a log).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ends {
    None,
    Left,
    Right,
    Both,
}

/// A Gauss rule on [0, 1] through a polynomial map u -> s(u) whose first
/// two derivatives vanish at each singular end: a singularity x^p (or
/// x^p log x) there becomes u^(3p), so the rule converges like n^-(6p+2)
/// instead of n^-(2p+2) (a polynomial change of variable; Davis &
/// Rabinowitz, Methods of Numerical Integration, 2nd ed., 1984). Nodes never touch the ends.
#[derive(Debug, Clone)]
pub struct Clustered {
    /// (s(u_i), w_i s'(u_i), 1 - s(u_i)) for each node; the complement is
    /// kept separately so a distance to the right end has no cancellation.
    pub nodes: Vec<(f64, f64, f64)>,
}

impl Clustered {
    pub fn new(rule: &Gauss, ends: Ends) -> Clustered {
        let nodes = rule
            .x
            .iter()
            .zip(&rule.w)
            .map(|(&u, &w)| {
                let v = 1.0 - u;
                match ends {
                    Ends::None => (u, w, v),
                    // s = u^3, 1 - s = (1 - u)(1 + u + u^2)
                    Ends::Left => (u * u * u, w * 3.0 * u * u, v * (1.0 + u + u * u)),
                    Ends::Right => (u * (1.0 + v + v * v), w * 3.0 * v * v, v * v * v),
                    // quintic smoothstep s = u^3 (10 - 15 u + 6 u^2), symmetric
                    Ends::Both => (
                        u * u * u * (10.0 - 15.0 * u + 6.0 * u * u),
                        w * 30.0 * u * u * v * v,
                        v * v * v * (10.0 - 15.0 * v + 6.0 * v * v),
                    ),
                }
            })
            .collect();
        Clustered { nodes }
    }

    /// int_a^b f(x, x - a, b - x) dx: the integrand gets the distances to
    /// both ends without cancellation.
    pub fn integrate(&self, a: f64, b: f64, mut f: impl FnMut(f64, f64, f64) -> f64) -> f64 {
        let l = b - a;
        let mut s = 0.0;
        for &(x, w, xc) in &self.nodes {
            let (da, db) = (l * x, l * xc);
            let at = if x <= 0.5 { a + da } else { b - db };
            s += w * f(at, da, db);
        }
        s * l
    }
}

/// The five weighted integrals of h over one step [t_k, t_k + dt], xi the
/// local coordinate in [0, 1]: weights 1 - xi, xi, xi^2/2,
/// 1/2 + xi (1 - xi), (1 - xi)^2/2 (the last three are the pieces of the
/// quadratic B-spline that the interval-mean coefficients need).
pub type Moments = [f64; 5];

fn weights(xi: f64) -> Moments {
    let c = 1.0 - xi;
    [c, xi, 0.5 * xi * xi, 0.5 + xi * c, 0.5 * c * c]
}

/// A causal response h(t), t > 0, as the moment engine sees it.
pub trait Response: Sync {
    /// h(t) for t > 0; at a jump, either one-sided value (nodes never land
    /// on a singular time).
    fn value(&self, t: f64) -> f64;
    /// Times > 0 where h or one of its derivatives is not analytic, and 0
    /// if h is not analytic at the origin. Pieces are graded towards them.
    fn singular_times(&self) -> Vec<f64>;
    /// h vanishes before this time (a front that has not arrived).
    fn start(&self) -> f64 {
        0.0
    }
    /// A rate w such that h grows at most like exp(w |Im t|) off the real
    /// axis, away from the singular times (an oscillation's frequency);
    /// infinite when unknown, which keeps the full rule everywhere.
    fn bandwidth(&self) -> f64 {
        f64::INFINITY
    }
}

/// How the time axis is cut for the moments.
#[derive(Debug, Clone)]
pub struct TimeRule {
    pub gauss: Gauss,
    /// A piece is integrated as it is when its distance to every singular
    /// time is at least `separation` times its length; otherwise it is
    /// halved. With separation 1 the n-point rule's error on an analytic
    /// piece falls like (3 + sqrt 8)^-2n.
    pub separation: f64,
    /// Pieces touching a singular time stop being halved below this length
    /// (in units of dt): their error is (length)^(p+1) times the singular
    /// part's size, p >= 2 for every response graded here (a jump needs no
    /// grading: h is analytic on each side).
    pub min_piece: f64,
    /// Shorter rules for pieces far from every singular time, as
    /// (distance / length at least, bandwidth * length at most, rule); the
    /// first that fits is used. A function analytic within the Bernstein
    /// ellipse of parameter R (R = x + sqrt(x^2 - 1), x = 1 + 2 distance /
    /// length) and growing there like exp(bandwidth |Im t|) is integrated
    /// by the n-point rule with error below (64/15) M R^-2n (Trefethen,
    /// Approximation Theory and Approximation Practice, ch. 19): with the
    /// tiers below that is < 1e-17 of the function's size.
    pub coarse: Vec<(f64, f64, Gauss)>,
    /// A piece touching a singular time stops being halved at this length
    /// (units of dt) and takes `gauss` through the cubic map that clusters
    /// its nodes at that end (`Clustered`); 0: halve down to `min_piece`.
    /// A singular part |t - s|^p (p >= 2, see `min_piece`) of a piece of
    /// length l then costs l^(p+1) times the rule's error on u^(3p+2),
    /// ~n^-(6p+6): below 1e-20 of the step at l = 1/32, n = 8, where
    /// halving to 1e-5 took ~13 more pieces on each side.
    pub cluster_below: f64,
    left: Clustered,
    right: Clustered,
}

impl TimeRule {
    pub fn new(n: usize) -> TimeRule {
        let gauss = Gauss::new(n);
        TimeRule {
            left: Clustered::new(&gauss, Ends::Left),
            right: Clustered::new(&gauss, Ends::Right),
            gauss,
            separation: 1.0,
            min_piece: 1e-5,
            coarse: Vec::new(),
            cluster_below: 0.0,
        }
    }

    /// `new(n)`, with the shorter rules where they are as accurate.
    pub fn with_coarse(n: usize) -> TimeRule {
        let mut r = TimeRule::new(n);
        r.coarse = [(512.0, 0.01, 3), (64.0, 0.05, 4), (8.0, 0.2, 6)]
            .into_iter()
            .filter(|&(_, _, m)| m < n)
            .map(|(d, b, m)| (d, b, Gauss::new(m)))
            .collect();
        r
    }

    /// The same rule, ending the halving towards a singular time at
    /// `len` (see `cluster_below`).
    pub fn clustered_below(mut self, len: f64) -> TimeRule {
        self.cluster_below = len;
        self
    }

    /// The rule for a piece of this length, this far from every singular
    /// time, of a response of this bandwidth (all in units of dt).
    fn pick(&self, len: f64, dist: f64, bandwidth: f64) -> &Gauss {
        self.coarse
            .iter()
            .find(|(d, b, _)| dist >= d * len && bandwidth * len <= *b)
            .map_or(&self.gauss, |(_, _, g)| g)
    }
}

/// Cut [a, b] (local coordinates of one step, in units of dt) into pieces
/// graded towards the singular times in `sing` (sorted, same coordinates),
/// appending them to `out`.
fn pieces(a: f64, b: f64, sing: &[f64], rule: &TimeRule, out: &mut Vec<(f64, f64, Ends)>) {
    // split at interior singular times first
    let lo = sing.partition_point(|&s| s <= a);
    let hi = sing.partition_point(|&s| s < b);
    let mut start = a;
    for &s in &sing[lo..hi] {
        graded(start, s, sing, rule, out);
        start = s;
    }
    graded(start, b, sing, rule, out);
}

fn graded(a: f64, b: f64, sing: &[f64], rule: &TimeRule, out: &mut Vec<(f64, f64, Ends)>) {
    if b <= a {
        return;
    }
    let len = b - a;
    // nearest singular time to [a, b]
    let i = sing.partition_point(|&s| s < a);
    let mut dist = f64::INFINITY;
    if i < sing.len() {
        dist = dist.min((sing[i] - b).max(0.0));
    }
    if i > 0 {
        dist = dist.min(a - sing[i - 1]);
    }
    if dist >= rule.separation * len || len <= rule.min_piece {
        out.push((a, b, Ends::None));
        return;
    }
    if len <= rule.cluster_below {
        let left = i > 0 && a == sing[i - 1];
        let right = i < sing.len() && sing[i] == b;
        if left != right {
            out.push((a, b, if left { Ends::Left } else { Ends::Right }));
            return;
        }
    }
    let mid = 0.5 * (a + b);
    graded(a, mid, sing, rule, out);
    graded(mid, b, sing, rule, out);
}

/// Moments of one interval [k dt, (k+1) dt]. The weights take the local
/// coordinate of the node, never t - t_k (which would carry the rounding
/// of t, relatively 1e-16 t/dt, into them).
pub fn interval_moments(
    h: &dyn Response,
    sing: &[f64],
    k: usize,
    dt: f64,
    rule: &TimeRule,
) -> Moments {
    let t0 = k as f64 * dt;
    // singular times near this step, in its local coordinates
    let lo = sing.partition_point(|&s| s < t0 - 2.0 * dt);
    let hi = sing.partition_point(|&s| s <= t0 + 3.0 * dt);
    let local: Vec<f64> = sing[lo..hi].iter().map(|&s| (s - t0) / dt).collect();
    let mut ps = Vec::new();
    pieces(0.0, 1.0, &local, rule, &mut ps);
    // distance of the whole step from every singular time, in steps (the
    // pieces' own distances are to the nearby ones only)
    let far = if lo < hi {
        0.0
    } else {
        let before = lo.checked_sub(1).map_or(f64::INFINITY, |i| t0 - sing[i]);
        let after = sing.get(hi).map_or(f64::INFINITY, |s| s - t0 - dt);
        before.min(after) / dt
    };
    let bandwidth = h.bandwidth() * dt;
    let mut m = [0.0; 5];
    for (a, b, ends) in ps {
        let l = b - a;
        let mut add = |xi: f64, w: f64| {
            let hv = h.value(t0 + dt * xi) * w * l * dt;
            let wt = weights(xi);
            for j in 0..5 {
                m[j] += wt[j] * hv;
            }
        };
        match ends {
            Ends::None => {
                let gauss = rule.pick(l, far, bandwidth);
                for (x, w) in gauss.x.iter().zip(&gauss.w) {
                    add(a + l * x, *w);
                }
            }
            _ => {
                let c = if ends == Ends::Left {
                    &rule.left
                } else {
                    &rule.right
                };
                for &(x, w, xc) in &c.nodes {
                    add(if x <= 0.5 { a + l * x } else { b - l * xc }, w);
                }
            }
        }
    }
    m
}

/// Chebyshev points of a smooth block (`smooth_block`).
const BLOCK_POINTS: usize = 24;
/// A block is taken from its interpolant when the interpolant's last three
/// Chebyshev coefficients are below this fraction of its largest.
const BLOCK_TAIL: f64 = 1e-13;

/// The interpolant of h on a block [t0, t1] of steps, if h is smooth there
/// (no start and no singular time within a block length of it, and a
/// bandwidth that 24 Chebyshev points resolve), and if the interpolant's
/// coefficients show it converged: its Chebyshev coefficients on [t0, t1].
/// Behind a wave's front a response is an analytic oscillation at the
/// foundation frequency, so a block of hundreds of steps is one
/// interpolant of 24 values of h instead of 2-6 per step.
fn smooth_block(h: &dyn Response, sing: &[f64], t0: f64, t1: f64) -> Option<Interpolant> {
    let len = t1 - t0;
    let clear = sing.iter().all(|&s| s <= t0 - len || s >= t1 + len);
    if !clear || h.start() > t0 - len || h.bandwidth() * len > 4.0 {
        return None;
    }
    Interpolant::fit(|t| h.value(t), t0, t1)
}

/// f on [t0, t1] as its interpolant at 24 Chebyshev points.
pub(crate) struct Interpolant {
    c: [f64; BLOCK_POINTS],
    mid: f64,
    half: f64,
}

impl Interpolant {
    /// The interpolant, if its last three Chebyshev coefficients show it
    /// converged (below `BLOCK_TAIL` of the largest).
    pub(crate) fn fit(f: impl Fn(f64) -> f64, t0: f64, t1: f64) -> Option<Interpolant> {
        let (mid, half) = (0.5 * (t0 + t1), 0.5 * (t1 - t0));
        chebyshev_coefficients(f, mid, half).map(|c| Interpolant { c, mid, half })
    }

    /// Its value at t (Clenshaw).
    #[inline]
    pub(crate) fn at(&self, t: f64) -> f64 {
        let x = (t - self.mid) / self.half;
        let (mut b1, mut b2) = (0.0, 0.0);
        for &ck in self.c[1..].iter().rev() {
            let b0 = 2.0 * x * b1 - b2 + ck;
            b2 = b1;
            b1 = b0;
        }
        x * b1 - b2 + self.c[0]
    }
}

fn chebyshev_coefficients(
    f: impl Fn(f64) -> f64,
    mid: f64,
    half: f64,
) -> Option<[f64; BLOCK_POINTS]> {
    let n = BLOCK_POINTS;
    let angle = |j: usize| std::f64::consts::PI * (j as f64 + 0.5) / n as f64;
    let f: Vec<f64> = (0..n).map(|j| f(mid + half * angle(j).cos())).collect();
    let mut c = [0.0; BLOCK_POINTS];
    for (k, ck) in c.iter_mut().enumerate() {
        let s: f64 = f
            .iter()
            .enumerate()
            .map(|(j, fj)| fj * (k as f64 * angle(j)).cos())
            .sum();
        *ck = 2.0 * s / n as f64;
    }
    c[0] *= 0.5;
    let top = c.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let tail = c[n - 3..].iter().fold(0.0f64, |m, x| m.max(x.abs()));
    (top.is_finite() && tail <= BLOCK_TAIL * top).then_some(c)
}

/// Moments of intervals b..e: from one interpolant where h is smooth over
/// them (`smooth_block`), each interval then by a 4-point rule on it (its
/// length is a small part of the block, so the rule's error is that
/// part to the 8th power), else interval by interval.
fn block_moments(
    h: &dyn Response,
    sing: &[f64],
    (b, e): (usize, usize),
    dt: f64,
    rule: &TimeRule,
    gauss4: &Gauss,
) -> Vec<Moments> {
    let (t0, t1) = (b as f64 * dt, e as f64 * dt);
    let Some(block) = (e - b >= 32)
        .then(|| smooth_block(h, sing, t0, t1))
        .flatten()
    else {
        return (b..e)
            .map(|k| interval_moments(h, sing, k, dt, rule))
            .collect();
    };
    (b..e)
        .map(|k| {
            let tk = k as f64 * dt;
            let mut m = [0.0; 5];
            for (x, w) in gauss4.x.iter().zip(&gauss4.w) {
                let hv = block.at(tk + dt * x) * w * dt;
                let wt = weights(*x);
                for j in 0..5 {
                    m[j] += wt[j] * hv;
                }
            }
            m
        })
        .collect()
}

/// Sorted, deduplicated singular times of a response.
pub fn singular_set(h: &dyn Response) -> Vec<f64> {
    let mut sing = h.singular_times();
    sing.retain(|s| s.is_finite() && *s >= 0.0);
    sing.sort_by(f64::total_cmp);
    sing.dedup();
    sing
}

/// Steps per parallel task.
const BLOCK: usize = 256;

/// Moments of intervals 0..n of the sum of several responses, in parallel
/// over (response, block of steps); each response is integrated on its own
/// pieces, graded towards its own singular times only, and from its own
/// start on.
pub fn sum_moments(terms: &[&dyn Response], dt: f64, n: usize, rule: &TimeRule) -> Vec<Moments> {
    let sings: Vec<Vec<f64>> = terms.iter().map(|h| singular_set(*h)).collect();
    let mut tasks = Vec::new();
    for (r, h) in terms.iter().enumerate() {
        let first = ((h.start() / dt).floor().max(0.0) as usize).min(n);
        let mut b = first;
        while b < n {
            let e = (b / BLOCK + 1) * BLOCK;
            tasks.push((r, b, e.min(n)));
            b = e;
        }
    }
    let gauss4 = Gauss::new(4);
    let parts: Vec<(usize, Vec<Moments>)> = tasks
        .par_iter()
        .map(|&(r, b, e)| {
            (
                b,
                block_moments(terms[r], &sings[r], (b, e), dt, rule, &gauss4),
            )
        })
        .collect();
    let mut out = vec![[0.0; 5]; n];
    for (b, ms) in parts {
        for (k, m) in ms.into_iter().enumerate() {
            for j in 0..5 {
                out[b + k][j] += m[j];
            }
        }
    }
    out
}

/// Moments of intervals 0..n of one response.
pub fn all_moments(h: &dyn Response, dt: f64, n: usize, rule: &TimeRule) -> Vec<Moments> {
    sum_moments(&[h], dt, n, rule)
}

/// The coefficient sequences (H, G, Q), m = 0..=steps, from the moments of
/// intervals 0..=steps.
///
/// H_0 = int (1 - xi) h over step 0, H_m = rise of step m-1 + fall of step m;
/// G_m = (I_m - I_{m-1})/dt with I_k the plain integral over step k (it is
/// the hat against h', integrated by parts, and stays right when h jumps);
/// Q_m = dt (B-spline pieces over steps m-2, m-1, m).
pub fn assemble(mom: &[Moments], dt: f64, steps: usize) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    assert!(mom.len() > steps);
    let mut h = vec![0.0; steps + 1];
    let mut g = vec![0.0; steps + 1];
    let mut q = vec![0.0; steps + 1];
    let integral = |k: usize| mom[k][0] + mom[k][1];
    h[0] = mom[0][0];
    g[0] = integral(0) / dt;
    for m in 1..=steps {
        h[m] = mom[m - 1][1] + mom[m][0];
        g[m] = (integral(m) - integral(m - 1)) / dt;
    }
    for m in 0..=steps {
        let mut s = mom[m][4];
        if m >= 1 {
            s += mom[m - 1][3];
        }
        if m >= 2 {
            s += mom[m - 2][2];
        }
        q[m] = dt * s;
    }
    (h, g, q)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gauss_integrates_polynomials_exactly() {
        // an n-point rule is exact for degree 2n - 1 (any text on Gaussian
        // quadrature, e.g. Davis & Rabinowitz section 2.7)
        for n in [1usize, 2, 5, 8, 16, 48] {
            let g = Gauss::new(n);
            let deg = 2 * n - 1;
            let got = g.integrate(0.0, 1.0, |x| x.powi(deg as i32));
            assert!(
                (got - 1.0 / (deg as f64 + 1.0)).abs() < 1e-14,
                "n={n}: {got}"
            );
            let wsum: f64 = g.w.iter().sum();
            assert!((wsum - 1.0).abs() < 1e-14);
        }
    }

    #[test]
    fn clustered_rule_handles_endpoint_singularities() {
        // int_0^1 x^(3/2) (1 - x)^(3/2) dx = B(5/2, 5/2) = 3 pi/128
        let c = Clustered::new(&Gauss::new(40), Ends::Both);
        let got = c.integrate(0.0, 1.0, |_, a, b| a.powf(1.5) * b.powf(1.5));
        assert!(
            (got - 3.0 * std::f64::consts::PI / 128.0).abs() < 1e-15,
            "{got}"
        );
        // int_0^1 x^2 log x = -1/9
        let c = Clustered::new(&Gauss::new(40), Ends::Left);
        let got = c.integrate(0.0, 1.0, |_, a, _| a * a * a.ln());
        assert!((got + 1.0 / 9.0).abs() < 1e-15, "{got}");
    }

    struct Kinked;
    impl Response for Kinked {
        // h = (t - s)^2 log|t - s| for t > s, 0 before: a kink off the grid
        fn value(&self, t: f64) -> f64 {
            let s = 0.0123;
            if t > s {
                (t - s).powi(2) * (t - s).ln()
            } else {
                0.0
            }
        }
        fn singular_times(&self) -> Vec<f64> {
            vec![0.0123]
        }
    }

    #[test]
    fn moments_of_a_kinked_response() {
        // int_s^(s+L) x^2 log x dx = L^3 (log L / 3 - 1/9), checked through
        // the plain integrals I_k summed over the steps
        let dt = 0.01;
        let mom = all_moments(&Kinked, dt, 5, &TimeRule::new(8));
        let total: f64 = mom.iter().map(|m| m[0] + m[1]).sum();
        let l: f64 = 0.05 - 0.0123;
        let exact = l.powi(3) * (l.ln() / 3.0 - 1.0 / 9.0);
        assert!(
            ((total - exact) / exact).abs() < 1e-13,
            "{total} vs {exact}"
        );
    }
}
