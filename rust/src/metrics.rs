//! A run's summary from its statistics and recorded tables, in the core:
//! the energy partition, the interface flux check and the transient-breather
//! metrics of chain 0 (docs/metrics.md). The same rules as
//! `granrs.metrics.summarize` (which a single run's Result uses), so that a
//! batched sweep builds every point's summary without Python; a test keeps
//! the two equal to rounding.

use std::collections::HashMap;
use std::sync::{Mutex, OnceLock};

use realfft::RealFftPlanner;
use serde_json::Value;

use crate::record::{ColumnData, Table};
use crate::solve::Output;

/// `granrs.metrics.PRIMARY_PULSE_FRACTION`.
pub const PRIMARY_PULSE_FRACTION: f64 = 0.5;
/// `granrs.metrics.BREATHER_LIFETIME_THRESHOLD`.
pub const BREATHER_LIFETIME_THRESHOLD: f64 = 0.1;
/// `granrs.metrics.ATTACHED_GAP_FACTOR`.
pub const ATTACHED_GAP_FACTOR: f64 = 1.0;
/// `granrs.metrics.MIN_FREQUENCY_SAMPLES`.
pub const MIN_FREQUENCY_SAMPLES: usize = 16;
/// `granrs.metrics.MIN_FREQUENCY_CYCLES`.
pub const MIN_FREQUENCY_CYCLES: f64 = 2.0;

/// `granrs.metrics.SUMMARY_KEYS`: every summary has them (null where
/// unmeasurable).
pub const SUMMARY_KEYS: &[&str] = &[
    "e_in",
    "e_boundary_end",
    "e_chains_end",
    "e_interface_end",
    "transmitted_fraction",
    "reflected_fraction",
    "energy_error",
    "energy_error_end",
    "flux_error",
    "steps",
    "modes",
    "wall_seconds",
    "method",
    "dt",
    "breather_peak_fraction",
    "breather_mean_fraction",
    "breather_lifetime",
    "breather_frequency",
];

/// The breather metrics' keys, in the order a summary gives them.
pub const BREATHER_KEYS: &[&str] = &[
    "breather_peak_fraction",
    "breather_mean_fraction",
    "breather_lifetime",
    "breather_frequency",
    "breather_t_primary",
    "breather_peak_after_fraction",
    "breather_mean_alive_fraction",
    "breather_censored",
];

/// A summary: its fields in the order `granrs.metrics.summarize` gives them
/// (and where each one is, so that setting the few dozen fields of a point
/// costs no scan of them all). The index holds each key's hash, not a copy
/// of the key: a sweep builds one summary a point, and cloning its ~40 keys
/// was a third of building it.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Summary {
    pub fields: Vec<(String, Value)>,
    index: HashMap<u64, usize>,
}

/// FNV-1a: the keys are short, fixed and not chosen by an adversary.
fn key_hash(key: &str) -> u64 {
    key.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

impl Summary {
    pub fn new(fields: Vec<(String, Value)>) -> Summary {
        let mut s = Summary {
            index: HashMap::with_capacity(fields.len() + SUMMARY_KEYS.len()),
            fields,
        };
        for i in 0..s.fields.len() {
            s.index.entry(key_hash(&s.fields[i].0)).or_insert(i);
        }
        s
    }

    fn position(&self, key: &str) -> Option<usize> {
        match self.index.get(&key_hash(key)) {
            Some(&i) if self.fields[i].0 == key => Some(i),
            // two keys of one hash: the later ones are found by a scan
            Some(_) => self.fields.iter().position(|(k, _)| k == key),
            None => None,
        }
    }

    pub fn get(&self, key: &str) -> Option<&Value> {
        self.position(key).map(|i| &self.fields[i].1)
    }

    fn is_null(&self, key: &str) -> bool {
        self.get(key).is_none_or(Value::is_null)
    }

    /// Set `key` (in place when present, else at the end).
    pub fn set(&mut self, key: &str, value: Value) {
        match self.position(key) {
            Some(i) => self.fields[i].1 = value,
            None => {
                self.index.entry(key_hash(key)).or_insert(self.fields.len());
                self.fields.push((key.to_string(), value));
            }
        }
    }

    fn set_f(&mut self, key: &str, value: Option<f64>) {
        self.set(key, number(value));
    }
}

fn number(x: Option<f64>) -> Value {
    x.filter(|x| x.is_finite())
        .and_then(serde_json::Number::from_f64)
        .map_or(Value::Null, Value::Number)
}

fn finite(x: Option<f64>) -> Option<f64> {
    x.filter(|x| x.is_finite())
}

fn fraction(num: Option<f64>, e_in: Option<f64>) -> Option<f64> {
    match (finite(num), finite(e_in)) {
        (Some(n), Some(d)) if d > 0.0 => finite(Some(n / d)),
        _ => None,
    }
}

/// `x > y`, false when either is NaN: numpy's `not x > y` tests read as
/// `!above(x, y)`.
fn above(x: f64, y: f64) -> bool {
    x > y
}

/// max ignoring NaN (numpy's nanmax); None for no finite-or-infinite value.
fn nanmax(x: &[f64]) -> Option<f64> {
    x.iter()
        .copied()
        .filter(|v| !v.is_nan())
        .fold(None, |m, v| Some(m.map_or(v, |m: f64| m.max(v))))
}

/// The summary of one run (`granrs.metrics.summarize`).
pub fn summarize(out: Output) -> (Summary, Vec<Table>) {
    let Output { tables, stats } = out;
    // the run's statistics move in: a sweep point's summary copies nothing
    let mut s = Summary::new(stats.into_iter().collect());
    let out = Output {
        tables,
        stats: serde_json::Map::new(),
    };
    let e_in = finite(s.get("e_in").and_then(Value::as_f64));
    let energy = out.table("energy").filter(|t| t.num_rows() > 0);
    if let Some(energy) = energy {
        for (key, value) in energy_partition(energy, e_in) {
            if s.is_null(&key) {
                s.set_f(&key, value);
            }
        }
    }
    for (key, end) in [
        ("transmitted_fraction", "e_boundary_end"),
        ("reflected_fraction", "e_chains_end"),
        ("interface_fraction", "e_interface_end"),
    ] {
        if s.is_null(key) {
            let v = fraction(s.get(end).and_then(Value::as_f64), e_in);
            s.set_f(key, v);
        }
    }
    let interface = out.table("interface");
    if let (Some(interface), Some(e_in)) = (interface, e_in) {
        for (key, value) in breather_metrics(interface, e_in) {
            s.set(key, value);
        }
    }
    if let Some(interface) = interface {
        let (work, error) = flux_check(interface, energy, e_in);
        s.set_f("flux_work_recorded", work);
        s.set_f("flux_error_recorded", error);
    }
    for key in SUMMARY_KEYS.iter().chain(BREATHER_KEYS) {
        if s.get(key).is_none() {
            s.set(key, Value::Null);
        }
    }
    (s, out.tables)
}

/// The energy at the last recorded row as fractions of `e_in`
/// (`granrs.metrics.energy_partition`), per chain too with 2+ chains.
fn energy_partition(energy: &Table, e_in: Option<f64>) -> Vec<(String, Option<f64>)> {
    let last = |name: &str| energy.f64(name).and_then(|c| c.last().copied());
    let e_in = e_in.or(Some(0.0));
    let mut out = vec![
        (
            "transmitted_fraction".to_string(),
            fraction(last("boundary"), e_in),
        ),
        (
            "reflected_fraction".to_string(),
            fraction(
                last("chain_kinetic")
                    .zip(last("chain_potential"))
                    .map(|(k, p)| k + p),
                e_in,
            ),
        ),
        (
            "interface_fraction".to_string(),
            fraction(last("interface_potential"), e_in),
        ),
    ];
    let mut j = 0;
    while let (Some(k), Some(p)) = (
        last(&format!("chain_kinetic_{j}")),
        last(&format!("chain_potential_{j}")),
    ) {
        out.push((
            format!("reflected_fraction_{j}"),
            fraction(Some(k + p), e_in),
        ));
        if let Some(i) = last(&format!("interface_potential_{j}")) {
            out.push((format!("interface_fraction_{j}"), fraction(Some(i), e_in)));
        }
        j += 1;
    }
    out
}

/// The rows of chain 0 of the interface table (all rows without a chain
/// column), as column slices gathered once.
struct ChainRows {
    t: Vec<f64>,
    energy: Vec<f64>,
    overlap: Option<Vec<f64>>,
    velocity: Option<Vec<f64>>,
}

fn chain_rows(interface: &Table, chain: i32) -> Option<ChainRows> {
    let keep: Option<Vec<bool>> = match interface.column("chain") {
        Some(ColumnData::I32(c)) => Some(c.iter().map(|&c| c == chain).collect()),
        _ => None,
    };
    let pick = |name: &str| {
        interface.f64(name).map(|col| match &keep {
            Some(k) => col
                .iter()
                .zip(k)
                .filter(|(_, &k)| k)
                .map(|(&v, _)| v)
                .collect(),
            None => col.to_vec(),
        })
    };
    Some(ChainRows {
        t: pick("t")?,
        energy: pick("breather_energy")?,
        overlap: pick("overlap"),
        velocity: pick("last_velocity"),
    })
}

/// `granrs.metrics.breather_metrics` of chain 0.
fn breather_metrics(interface: &Table, e_in: f64) -> Vec<(&'static str, Value)> {
    let mut out: Vec<(&'static str, Value)> =
        BREATHER_KEYS.iter().map(|k| (*k, Value::Null)).collect();
    let mut put = |key: &'static str, v: Value| {
        if let Some(slot) = out.iter_mut().find(|(k, _)| *k == key) {
            slot.1 = v;
        }
    };
    let Some(rows) = chain_rows(interface, 0) else {
        return out;
    };
    if rows.t.is_empty() {
        return out;
    }
    let e_in = Some(e_in);
    put(
        "breather_peak_fraction",
        number(fraction(nanmax(&rows.energy), e_in)),
    );
    let Some(t_primary) = primary_pulse_gone(&rows.t, &rows.energy) else {
        return out;
    };
    put("breather_t_primary", number(Some(t_primary)));
    let attached = rows.overlap.as_deref().map(attached);
    let (mut t_after, mut e_after, mut v_after) = (Vec::new(), Vec::new(), Vec::new());
    for (i, &t) in rows.t.iter().enumerate() {
        if t > t_primary {
            t_after.push(t);
            let on = attached.as_ref().is_none_or(|a| a[i]);
            e_after.push(if on { rows.energy[i] } else { 0.0 });
            if let Some(v) = &rows.velocity {
                v_after.push(v[i]);
            }
        }
    }
    if t_after.is_empty() {
        put("breather_lifetime", number(Some(0.0)));
        put("breather_censored", Value::Bool(false));
        return out;
    }
    put(
        "breather_mean_fraction",
        number(fraction(Some(time_mean(&t_after, &e_after)), e_in)),
    );
    let peak_after = nanmax(&e_after).unwrap_or(f64::NAN);
    put(
        "breather_peak_after_fraction",
        number(fraction(Some(peak_after), e_in)),
    );
    if !above(peak_after, 0.0) {
        put("breather_lifetime", number(Some(0.0)));
        put("breather_censored", Value::Bool(false));
        return out;
    }
    let threshold = BREATHER_LIFETIME_THRESHOLD * peak_after;
    let last = e_after
        .iter()
        .rposition(|&e| e >= threshold)
        .expect("the peak itself is above the threshold");
    put("breather_lifetime", number(Some(t_after[last] - t_primary)));
    put("breather_censored", Value::Bool(last == t_after.len() - 1));
    let window = ..=last;
    put(
        "breather_mean_alive_fraction",
        number(fraction(
            Some(time_mean(&t_after[window], &e_after[window])),
            e_in,
        )),
    );
    if rows.velocity.is_some() {
        put(
            "breather_frequency",
            number(dominant_frequency(&t_after[window], &v_after[window])),
        );
    }
    out
}

/// `granrs.metrics.primary_pulse_gone`.
fn primary_pulse_gone(t: &[f64], energy: &[f64]) -> Option<f64> {
    let peak = nanmax(energy)?;
    if !above(peak, 0.0) {
        return None;
    }
    let k = energy.iter().position(|&e| e == peak)?;
    let limit = PRIMARY_PULSE_FRACTION * energy[k];
    energy[k..]
        .iter()
        .position(|&e| e < limit)
        .map(|j| t[k + j])
}

/// `granrs.metrics.attached`.
fn attached(overlap: &[f64]) -> Vec<bool> {
    match nanmax(overlap) {
        Some(dmax) if dmax > 0.0 => overlap
            .iter()
            .map(|&o| -o <= ATTACHED_GAP_FACTOR * dmax)
            .collect(),
        _ => vec![true; overlap.len()],
    }
}

/// Trapezoidal time mean; the one value for one sample.
fn time_mean(t: &[f64], x: &[f64]) -> f64 {
    let n = t.len();
    if n == 1 || !above(t[n - 1], t[0]) {
        return x[0];
    }
    let area: f64 = (1..n)
        .map(|i| 0.5 * (x[i] + x[i - 1]) * (t[i] - t[i - 1]))
        .sum();
    area / (t[n - 1] - t[0])
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// `x` on a uniform grid (`granrs.metrics._uniform`).
fn uniform(t: &[f64], x: &[f64]) -> (Vec<f64>, f64) {
    let steps: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
    let h = median(steps.clone());
    let regular: Vec<bool> = steps
        .iter()
        .map(|s| (s - h).abs() <= 1e-6 * h.abs())
        .collect();
    if regular.iter().all(|&r| r) {
        return (x.to_vec(), h);
    }
    if regular[..regular.len() - 1].iter().all(|&r| r) {
        return (x[..x.len() - 1].to_vec(), h);
    }
    let n = ((t[t.len() - 1] - t[0]) / h).floor() as usize + 1;
    let mut j = 0;
    let grid = (0..n)
        .map(|i| {
            let g = t[0] + h * i as f64;
            while j + 2 < t.len() && t[j + 1] < g {
                j += 1;
            }
            if g <= t[0] {
                x[0]
            } else if g >= t[t.len() - 1] {
                x[x.len() - 1]
            } else {
                let (t0, t1) = (t[j], t[j + 1]);
                x[j] + (x[j + 1] - x[j]) * (g - t0) / (t1 - t0)
            }
        })
        .collect();
    (grid, h)
}

/// Dominant frequency of `x(t)`, cycles per time unit
/// (`granrs.metrics.dominant_frequency`): the signal on its uniform grid,
/// its least-squares line removed, a Hann window, the peak of |rfft| above
/// the zero bin refined by a parabola through the log-magnitudes.
pub fn dominant_frequency(t: &[f64], x: &[f64]) -> Option<f64> {
    let (t, x): (Vec<f64>, Vec<f64>) = t
        .iter()
        .zip(x)
        .filter(|(t, x)| t.is_finite() && x.is_finite())
        .map(|(&t, &x)| (t, x))
        .unzip();
    if t.len() < MIN_FREQUENCY_SAMPLES {
        return None;
    }
    let (mut x, h) = uniform(&t, &x);
    let m = x.len();
    if m < MIN_FREQUENCY_SAMPLES || !above(h, 0.0) {
        return None;
    }
    let mf = m as f64;
    let n_mean = (mf - 1.0) / 2.0;
    let x_mean = x.iter().sum::<f64>() / mf;
    let (mut sxy, mut sxx) = (0.0, 0.0);
    for (i, &v) in x.iter().enumerate() {
        let dn = i as f64 - n_mean;
        sxy += dn * (v - x_mean);
        sxx += dn * dn;
    }
    let slope = sxy / sxx;
    let intercept = x_mean - slope * n_mean;
    for (i, v) in x.iter_mut().enumerate() {
        let n = i as f64;
        let hann = 0.5 - 0.5 * (2.0 * std::f64::consts::PI * n / (mf - 1.0)).cos();
        *v = (*v - (slope * n + intercept)) * hann;
    }
    // a sweep's points have many lengths (the breather's window varies),
    // each planned once in the process: a planner per thread was planned
    // anew on every chunk's fresh threads, ~8 us a point
    static PLANNER: OnceLock<Mutex<RealFftPlanner<f64>>> = OnceLock::new();
    let fft = PLANNER
        .get_or_init(|| Mutex::new(RealFftPlanner::new()))
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
        .plan_fft_forward(m);
    let mut spectrum = fft.make_output_vec();
    fft.process(&mut x, &mut spectrum).ok()?;
    let s: Vec<f64> = spectrum.iter().map(|c| c.norm()).collect();
    let top = nanmax(&s[1..])?;
    if s.len() < 3 || !above(top, 0.0) {
        return None;
    }
    let k = 1 + s[1..].iter().position(|&v| v == top)?;
    let mut shift = 0.0;
    if k >= 2 && k + 1 < s.len() && s[k - 1].min(s[k + 1]) > 0.0 {
        let (a, b, c) = (s[k - 1].ln(), s[k].ln(), s[k + 1].ln());
        let denom = a - 2.0 * b + c;
        if denom < 0.0 {
            shift = (0.5 * (a - c) / denom).clamp(-0.5, 0.5);
        }
    }
    let k = k as f64 + shift;
    if k < MIN_FREQUENCY_CYCLES {
        return None;
    }
    finite(Some(k / (mf * h)))
}

/// `granrs.metrics.flux_check`: the work of the interface power over the
/// recorded rows (trapezoidal, per chain) and its mismatch with the
/// boundary energy gained, as a fraction of `e_in`.
fn flux_check(
    interface: &Table,
    energy: Option<&Table>,
    e_in: Option<f64>,
) -> (Option<f64>, Option<f64>) {
    let (Some(t), Some(power)) = (interface.f64("t"), interface.f64("power")) else {
        return (None, None);
    };
    if t.is_empty() {
        return (None, None);
    }
    let chains: Vec<i32> = match interface.column("chain") {
        Some(ColumnData::I32(c)) => c.clone(),
        _ => vec![0; t.len()],
    };
    let mut last: Vec<Option<(f64, f64)>> = Vec::new();
    let mut work = 0.0;
    for ((&t, &p), &c) in t.iter().zip(power).zip(&chains) {
        let c = c.max(0) as usize;
        if last.len() <= c {
            last.resize(c + 1, None);
        }
        if let Some((t0, p0)) = last[c] {
            work += 0.5 * (p + p0) * (t - t0);
        }
        last[c] = Some((t, p));
    }
    let error = energy
        .and_then(|e| e.f64("boundary"))
        .filter(|b| !b.is_empty())
        .and_then(|b| fraction(Some((work - (b[b.len() - 1] - b[0])).abs()), e_in));
    (Some(work), error)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frequency_of_a_sine() {
        let t: Vec<f64> = (0..400).map(|i| i as f64 * 0.05).collect();
        let x: Vec<f64> = t
            .iter()
            .map(|t| (2.0 * std::f64::consts::PI * 0.7 * t).sin())
            .collect();
        let f = dominant_frequency(&t, &x).unwrap();
        assert!((f - 0.7).abs() < 0.01, "{f}");
        assert_eq!(dominant_frequency(&t[..10], &x[..10]), None);
    }

    #[test]
    fn time_mean_and_primary_pulse() {
        assert_eq!(time_mean(&[0.0, 1.0, 3.0], &[0.0, 2.0, 2.0]), 5.0 / 3.0);
        assert_eq!(time_mean(&[1.0], &[4.0]), 4.0);
        let t = [0.0, 1.0, 2.0, 3.0, 4.0];
        assert_eq!(
            primary_pulse_gone(&t, &[0.0, 2.0, 1.5, 0.9, 0.0]),
            Some(3.0)
        );
        assert_eq!(primary_pulse_gone(&t, &[0.0, 2.0, 1.5, 1.2, 1.1]), None);
        assert_eq!(primary_pulse_gone(&t, &[0.0; 5]), None);
    }
}
