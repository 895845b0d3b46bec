//! Prescribed forces on a chain's granule 0 (docs/model.md, Excitation): a
//! half-sine pulse, a piecewise-linear (t, F) table and the static force of
//! a precompression. Compiled into the model only when a scene gives one.

/// The force on granule 0 of one chain, towards the boundary, in scaled
/// units.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Drive {
    /// Static part (precompression F0), acting for all t.
    pub f0: f64,
    /// Half-sine: amplitude and duration.
    pub pulse: Option<(f64, f64)>,
    /// (t, F) points, times increasing; 0 outside them.
    pub table: Vec<(f64, f64)>,
}

impl Drive {
    /// The time-dependent part (the pulse and the table, without F0).
    #[inline]
    pub fn dynamic(&self, t: f64) -> f64 {
        let mut f = 0.0;
        if let Some((a, tau)) = self.pulse {
            if (0.0..=tau).contains(&t) {
                f += a * (std::f64::consts::PI * t / tau).sin();
            }
        }
        if let (Some(&(t0, _)), Some(&(t1, _))) = (self.table.first(), self.table.last()) {
            if t >= t0 && t <= t1 {
                // the segment holding t (a table is short: a linear scan
                // from the end found is not worth a search structure)
                let i = self.table.partition_point(|&(ti, _)| ti <= t);
                f += if i >= self.table.len() {
                    self.table[self.table.len() - 1].1
                } else {
                    let ((ta, fa), (tb, fb)) = (self.table[i - 1], self.table[i]);
                    fa + (fb - fa) * (t - ta) / (tb - ta)
                };
            }
        }
        f
    }

    #[inline]
    pub fn force(&self, t: f64) -> f64 {
        self.f0 + self.dynamic(t)
    }

    /// Impulse of the time-dependent part: 2 A T / pi for the half-sine,
    /// the trapezoid sum of the table (exact for its linear segments).
    pub fn impulse(&self) -> f64 {
        let mut i = 0.0;
        if let Some((a, tau)) = self.pulse {
            i += 2.0 * a * tau / std::f64::consts::PI;
        }
        for w in self.table.windows(2) {
            i += 0.5 * (w[0].1 + w[1].1) * (w[1].0 - w[0].0);
        }
        i
    }

    /// The last time at which the time-dependent part acts.
    pub fn end(&self) -> f64 {
        let p = self.pulse.map_or(0.0, |(_, tau)| tau);
        let t = self.table.last().map_or(0.0, |&(t, _)| t);
        p.max(t)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_interpolates_and_is_zero_outside() {
        let d = Drive {
            table: vec![(1.0, 0.0), (2.0, 4.0), (4.0, 0.0)],
            ..Drive::default()
        };
        assert_eq!(d.force(0.5), 0.0);
        assert_eq!(d.force(1.5), 2.0);
        assert_eq!(d.force(2.0), 4.0);
        assert_eq!(d.force(3.0), 2.0);
        assert_eq!(d.force(4.0), 0.0);
        assert_eq!(d.force(5.0), 0.0);
        assert!((d.impulse() - 6.0).abs() < 1e-15);
    }

    #[test]
    fn half_sine_impulse() {
        // int_0^T A sin(pi t/T) dt = 2 A T / pi, by the midpoint rule
        let d = Drive {
            pulse: Some((3.0, 0.7)),
            ..Drive::default()
        };
        let n = 100_000;
        let h = 0.7 / n as f64;
        let s: f64 = (0..n).map(|i| d.force((i as f64 + 0.5) * h) * h).sum();
        assert!((s - d.impulse()).abs() < 1e-9);
    }
}
