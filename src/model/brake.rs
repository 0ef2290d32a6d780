//! Emergency-brake sliding torque (docs/model.md §4): constant, or the arctan-
//! smoothed rectangular pulse of Eq. 95-97, clipped at zero and optionally
//! normalised to peak at `Mmax`. The stick-slip logic lives in the powertrain.
//!
//! B(v) < 0 for every v >= wn (the first atan term is below pi/2, the second
//! non-negative), so the maximum over [0, wn] is the maximum over all v >= 0:
//! a normalised brake never exceeds Mmax, whatever the sliding speed.

use super::params::{BrakeData, BrakeLaw};
use std::f64::consts::FRAC_2_PI;

/// The raw smoothed pulse `B(v) = (2/pi) atan(c1 v) - (2/pi) atan(c2 (v - wn)) - 1`.
///
/// With `a = c1 v > b = c2 (v - wn)` (every v in [0, wn], and beyond unless
/// c2 > c1 far above wn) the difference `d = atan a - atan b` lies in
/// (0, pi), and `tan(d - pi/2) = -cot d = -(1 + ab) / (a - b)`: then
/// `B = (2/pi) atan(-(1 + ab) / (a - b))`, one `atan` instead of two. The
/// law is evaluated at every rhs call of a slide, and its `atan`s were
/// its dearest part. Near the window's edges (B = 0) this form is also the
/// more accurate: it has no `- 1` to cancel against.
#[inline]
pub fn pulse(c1: f64, c2: f64, wn: f64, v: f64) -> f64 {
    let (a, b) = (c1 * v, c2 * (v - wn));
    let q = -(1.0 + a * b) / (a - b);
    if a > b && q.is_finite() {
        FRAC_2_PI * q.atan()
    } else {
        FRAC_2_PI * a.atan() - FRAC_2_PI * b.atan() - 1.0
    }
}

/// The speeds in `[0, wn]` where dB/dv = 0.
///
/// c1 / (1 + c1^2 v^2) = c2 / (1 + c2^2 (v - wn)^2), divided by c1 c2, is
/// `(c2 - c1) v^2 - 2 c2 wn v + (c2 wn^2 + 1/c2 - 1/c1) = 0`.
fn stationary_points(c1: f64, c2: f64, wn: f64) -> [Option<f64>; 2] {
    let a = c2 - c1;
    let b = -2.0 * c2 * wn;
    let c = c2 * wn * wn + 1.0 / c2 - 1.0 / c1;
    let inside = |v: f64| (v.is_finite() && (0.0..=wn).contains(&v)).then_some(v);
    if a == 0.0 {
        // Equal factors: the pulse is symmetric about the middle.
        return [inside(-c / b), None];
    }
    let disc = b * b - 4.0 * a * c;
    // NaN data falls through to the endpoints, which carry the NaN.
    if disc.is_nan() || disc < 0.0 {
        return [None, None];
    }
    // The form without cancellation: for c1 close to c2 one root runs off to
    // infinity and the other tends to the linear root, both computed stably.
    let q = -0.5 * (b + b.signum() * disc.sqrt());
    [inside(q / a), inside(c / q)]
}

/// `max B(v)` over `[0, wn]`, in closed form (dB/dv = 0 is a quadratic in v).
pub fn pulse_max(c1: f64, c2: f64, wn: f64) -> f64 {
    let b = |v| pulse(c1, c2, wn, v);
    stationary_points(c1, c2, wn)
        .into_iter()
        .flatten()
        .map(b)
        // f64::max ignores a NaN operand; start from the endpoints, which
        // carry the NaN of NaN data through.
        .fold(b(0.0).max(b(wn)), f64::max)
}

/// The sliding brake torque magnitude as a function of the sliding speed `v >= 0`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BrakeCurve {
    pub law: BrakeLaw,
    pub mmax: f64,
    pub c1: f64,
    pub c2: f64,
    pub wn: f64,
    /// Multiplies B(v): Mmax / Bmax when normalised, else Mmax.
    pub scale: f64,
    /// `1 / c1^2`: the squared distance of the pulse's branch points at
    /// `+-i / c1` from the real axis (see `analytic_reach`).
    pub inv_c1_sq: f64,
    /// `1 / c2^2`: the same for those at `wn +- i / c2`.
    pub inv_c2_sq: f64,
}

impl BrakeCurve {
    /// With `normalize` and Bmax <= 0 (very soft smoothing, e.g. c1 = c2 =
    /// 0.01 at wn = 102.1) no rescaling can make the pulse positive: the scale
    /// stays Mmax, B(v) <= Bmax <= 0 everywhere, and the clipped smoothed brake
    /// has no torque at all. Dividing by Bmax instead would flip the pulse
    /// into a brake that pushes the motion along.
    pub fn new(b: &BrakeData, wn: f64) -> Self {
        let scale = match b.law {
            BrakeLaw::Constant => b.mmax,
            BrakeLaw::Smoothed => {
                let bmax = pulse_max(b.c1, b.c2, wn);
                if b.normalize && bmax > 0.0 {
                    b.mmax / bmax
                } else {
                    b.mmax
                }
            }
        };
        let (inv_c1_sq, inv_c2_sq) = (1.0 / (b.c1 * b.c1), 1.0 / (b.c2 * b.c2));
        BrakeCurve { law: b.law, mmax: b.mmax, c1: b.c1, c2: b.c2, wn, scale, inv_c1_sq, inv_c2_sq }
    }

    /// How long the law stays analytic along a sliding speed `v` that
    /// changes at `dv` [rad/s2]: the time to the nearest branch point of the
    /// pulse at that rate, to first order. `atan z` branches at z = +-i, so
    /// B(v) does at v = +-i/c1 and v = wn +- i/c2; infinite for the
    /// constant law. Where the speed runs toward a steep flank (v -> 0 under
    /// a sharp c1) the reach shrinks with it, and a step that spans it is
    /// one whose error estimate no longer tells its error.
    #[inline]
    pub fn analytic_reach(&self, v: f64, dv: f64) -> f64 {
        match self.law {
            BrakeLaw::Constant => f64::INFINITY,
            BrakeLaw::Smoothed => {
                let from_zero = v * v + self.inv_c1_sq;
                let from_wn = (v - self.wn) * (v - self.wn) + self.inv_c2_sq;
                from_zero.min(from_wn).sqrt() / dv.abs()
            }
        }
    }

    /// The smooth (unclipped) formula: `scale * B(v)` or `Mmax`; may be negative.
    pub fn unclipped(&self, v: f64) -> f64 {
        match self.law {
            BrakeLaw::Constant => self.mmax,
            BrakeLaw::Smoothed => self.scale * pulse(self.c1, self.c2, self.wn, v),
        }
    }

    /// The sliding speeds `(va, vb)` between which the smoothed pulse is
    /// positive (`B(v) > 0` exactly for `va < v < vb`), or None if it never is
    /// (and for the constant law, which has no window).
    ///
    /// B(v) = 0 means atan(c1 v) - atan(c2 (v - wn)) = pi/2, i.e.
    /// 1 + c1 c2 v (v - wn) = 0: a quadratic. Switching on `v - va` and
    /// `vb - v` is as smooth as the state, unlike B itself, whose steep,
    /// non-monotone flanks a sampled sign test can step over.
    pub fn pulse_window(&self) -> Option<(f64, f64)> {
        if self.law != BrakeLaw::Smoothed {
            return None;
        }
        let disc = self.wn * self.wn - 4.0 / (self.c1 * self.c2);
        if !(disc > 0.0) {
            return None;
        }
        let r = disc.sqrt();
        // The smaller root from the product of the roots, free of cancellation.
        let vb = 0.5 * (self.wn + r);
        let va = 1.0 / (self.c1 * self.c2 * vb);
        Some((va, vb))
    }

    /// The law: `max(0, unclipped(v))` [N.m], never negative.
    pub fn torque(&self, v: f64) -> f64 {
        self.unclipped(v).max(0.0)
    }
}

#[cfg(test)]
mod window_tests {
    use super::*;
    use crate::model::params::{BrakeData, BrakeLaw};

    #[test]
    fn the_pulse_window_is_where_b_changes_sign() {
        for (c1, c2) in [(0.05, 0.05), (0.1, 0.1), (1.0, 1.0), (10.0, 10.0), (0.05, 10.0), (10.0, 0.05), (0.3, 2.0)] {
            let b = BrakeData { law: BrakeLaw::Smoothed, mmax: 19.11, mhold: 19.11, c1, c2, normalize: true };
            let curve = BrakeCurve::new(&b, 102.1);
            let (va, vb) = curve.pulse_window().expect("window");
            for (v, sign) in [(va * (1.0 - 1e-9), -1.0), (va * (1.0 + 1e-9), 1.0), (vb * (1.0 - 1e-9), 1.0), (vb * (1.0 + 1e-9), -1.0)] {
                assert_eq!(pulse(c1, c2, 102.1, v).signum(), sign, "c1 {c1} c2 {c2} v {v}");
            }
        }
        // Too soft to ever reach zero: no window, no torque.
        let b = BrakeData { law: BrakeLaw::Smoothed, mmax: 19.11, mhold: 19.11, c1: 1e-4, c2: 1e-4, normalize: true };
        assert!(BrakeCurve::new(&b, 102.1).pulse_window().is_none());
        let b = BrakeData { law: BrakeLaw::Constant, ..b };
        assert!(BrakeCurve::new(&b, 102.1).pulse_window().is_none());
    }

    /// The pulse's slope over complex speeds, `(2/pi) (c1 / (1 + (c1 z)^2)
    /// - c2 / (1 + (c2 (z - wn))^2))`, as the modulus of its two
    /// denominators' product: zero exactly at the branch points of the atans.
    fn slope_denominator(c1: f64, c2: f64, wn: f64, (x, y): (f64, f64)) -> f64 {
        // |1 + (c w)^2| for w = u + i y: real 1 + c^2 (u^2 - y^2), imaginary 2 c^2 u y.
        let one = |c: f64, u: f64| (1.0 + c * c * (u * u - y * y)).hypot(2.0 * c * c * u * y);
        one(c1, x) * one(c2, x - wn)
    }

    #[test]
    fn the_reach_is_the_time_to_the_nearest_branch_point_of_the_pulse() {
        for (c1, c2) in [(1.0, 1.0), (10.0, 0.05), (0.05, 10.0), (600.0, 1.0)] {
            let b = BrakeData { law: BrakeLaw::Smoothed, mmax: 19.11, mhold: 19.11, c1, c2, normalize: true };
            let curve = BrakeCurve::new(&b, 102.1);
            for v in [0.0, 0.3, 4.0, 51.05, 101.0, 102.1, 150.0] {
                let dv = -120.0;
                let radius = curve.analytic_reach(v, dv) * dv.abs();
                // On the circle of that radius about v the slope has a pole,
                // and 1 % inside it none: the denominator's least value on
                // the circle (sampled, so only near zero) is far below its
                // least value inside. A radius 1 % off either way fails.
                let on = (0..100_000).map(|i| {
                    let a = std::f64::consts::TAU * i as f64 / 100_000.0;
                    slope_denominator(c1, c2, 102.1, (v + radius * a.cos(), radius * a.sin()))
                });
                let inside = (0..10_000).map(|i| {
                    let a = std::f64::consts::TAU * i as f64 / 10_000.0;
                    slope_denominator(c1, c2, 102.1, (v + 0.99 * radius * a.cos(), 0.99 * radius * a.sin()))
                });
                let (on, inside) = (on.fold(f64::INFINITY, f64::min), inside.fold(f64::INFINITY, f64::min));
                assert!(on < 0.02 * inside, "c1 {c1} c2 {c2} v {v}: {on} on the circle, {inside} inside");
            }
        }
        // The constant law is analytic everywhere.
        let b = BrakeData { law: BrakeLaw::Constant, mmax: 19.11, mhold: 19.11, c1: 1.0, c2: 1.0, normalize: true };
        assert_eq!(BrakeCurve::new(&b, 102.1).analytic_reach(3.0, -120.0), f64::INFINITY);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::params::Parameters;
    use std::f64::consts::PI;

    const WN: f64 = 102.1;
    const FACTORS: [f64; 4] = [0.05, 0.1, 1.0, 10.0];

    /// Maximum of `f` on [lo, hi] by brute force: n + 1 equally spaced
    /// samples, then a second scan of the two cells around the best sample, so
    /// that the sampling error does not hide a wrong closed form near a sharp peak.
    fn scan_max(f: impl Fn(f64) -> f64, lo: f64, hi: f64, n: usize) -> f64 {
        let h = (hi - lo) / n as f64;
        let (mut best, mut at) = (f64::NEG_INFINITY, lo);
        for i in 0..=n {
            let v = lo + i as f64 * h;
            let y = f(v);
            if y > best {
                (best, at) = (y, v);
            }
        }
        let (a, b) = ((at - h).max(lo), (at + h).min(hi));
        for i in 0..=10_000 {
            best = best.max(f(a + (b - a) * i as f64 / 10_000.0));
        }
        best
    }

    fn brake(c1: f64, c2: f64, normalize: bool) -> BrakeData {
        BrakeData { c1, c2, normalize, ..Parameters::default().brake }
    }

    #[test]
    fn pulse_by_hand() {
        // c1 = c2 = 1 at v = wn/2: (4/pi) atan(51.05) - 1.
        let b = pulse(1.0, 1.0, WN, WN / 2.0);
        assert!((b - (4.0 / PI * 51.05_f64.atan() - 1.0)).abs() < 1e-15);
        // Both endpoints lie below zero: (2/pi) atan(c wn) - 1 < 0.
        assert!(pulse(1.0, 1.0, WN, 0.0) < 0.0 && pulse(1.0, 1.0, WN, WN) < 0.0);
        assert!(((2.0 / PI) * 102.1_f64.atan() - 1.0 - pulse(1.0, 1.0, WN, WN)).abs() < 1e-15);
    }

    #[test]
    fn one_atan_form_is_the_two_atan_formula() {
        // Over both flanks, the plateau, either side of [0, wn], and far
        // above wn with c2 > c1, where a <= b and the two-atan form is used.
        for (c1, c2) in [(0.05, 0.05), (1.0, 1.0), (10.0, 10.0), (600.0, 600.0), (0.05, 10.0), (10.0, 0.05), (1.0, 2.0)] {
            for i in -200..=2000 {
                let v = WN * i as f64 / 400.0;
                let two = FRAC_2_PI * (c1 * v).atan() - FRAC_2_PI * (c2 * (v - WN)).atan() - 1.0;
                let one = pulse(c1, c2, WN, v);
                assert!((one - two).abs() <= 4.0 * f64::EPSILON, "c1 {c1} c2 {c2} v {v}: {one} vs {two}");
            }
        }
    }

    #[test]
    fn closed_form_maximum_matches_dense_scan() {
        let mut cases: Vec<(f64, f64)> = Vec::new();
        for c1 in FACTORS {
            for c2 in FACTORS {
                cases.push((c1, c2));
            }
        }
        // Nearly equal factors (the quadratic degenerates) and extreme ratios.
        cases.extend([(1.0, 1.0 + 1e-9), (0.3, 0.30000001), (0.02, 3.0), (7.0, 0.013), (0.01, 0.01)]);
        for (c1, c2) in cases {
            let closed = pulse_max(c1, c2, WN);
            let scanned = scan_max(|v| pulse(c1, c2, WN, v), 0.0, WN, 1_000_000);
            assert!(
                (closed - scanned).abs() <= 1e-9 * scanned.abs().max(1.0),
                "c1 = {c1}, c2 = {c2}: closed {closed}, scan {scanned}"
            );
        }
    }

    #[test]
    fn equal_factors_peak_in_the_middle() {
        for c in FACTORS {
            let by_hand = 4.0 / PI * (c * WN / 2.0).atan() - 1.0;
            assert!((pulse_max(c, c, WN) - by_hand).abs() < 1e-14, "c = {c}");
        }
    }

    #[test]
    fn normalised_smoothed_brake_peaks_at_mmax() {
        for c1 in FACTORS {
            for c2 in FACTORS {
                let d = brake(c1, c2, true);
                let curve = BrakeCurve::new(&d, WN);
                let peak = scan_max(|v| curve.torque(v), 0.0, WN, 1_000_000);
                assert!((peak - d.mmax).abs() <= 1e-9 * d.mmax, "c1 = {c1}, c2 = {c2}: {peak}");
                // And beyond wn it only falls off: never above Mmax, clipped to 0.
                for v in [WN, 1.5 * WN, 10.0 * WN, 1e6] {
                    assert_eq!(curve.torque(v), 0.0, "c1 = {c1}, c2 = {c2}, v = {v}");
                }
            }
        }
    }

    #[test]
    fn torque_never_negative_and_unnormalised_scale_is_mmax() {
        for c1 in FACTORS {
            for c2 in FACTORS {
                for normalize in [false, true] {
                    let curve = BrakeCurve::new(&brake(c1, c2, normalize), WN);
                    for i in 0..=20_000 {
                        let v = 2.0 * WN * i as f64 / 20_000.0;
                        assert!(curve.torque(v) >= 0.0);
                        assert_eq!(curve.torque(v), curve.unclipped(v).max(0.0));
                    }
                }
                let raw = BrakeCurve::new(&brake(c1, c2, false), WN);
                assert_eq!(raw.scale, 19.11);
                let v = 0.37 * WN;
                assert_eq!(raw.unclipped(v), 19.11 * pulse(c1, c2, WN, v));
            }
        }
    }

    #[test]
    fn non_positive_peak_means_no_smoothed_torque() {
        // (4/pi) atan(0.01 * 51.05) - 1 = -0.399: the pulse never rises above zero.
        let bmax = pulse_max(0.01, 0.01, WN);
        assert!((bmax - (4.0 / PI * 0.5105_f64.atan() - 1.0)).abs() < 1e-14);
        assert!(bmax < 0.0);
        let curve = BrakeCurve::new(&brake(0.01, 0.01, true), WN);
        assert_eq!(curve.scale, 19.11);
        for i in 0..=10_000 {
            assert_eq!(curve.torque(2.0 * WN * i as f64 / 10_000.0), 0.0);
        }
    }

    #[test]
    fn constant_law_is_constant() {
        let d = BrakeData { law: BrakeLaw::Constant, ..Parameters::default().brake };
        let curve = BrakeCurve::new(&d, WN);
        for v in [0.0, 1e-9, 1.0, WN, 3.0 * WN] {
            assert_eq!(curve.unclipped(v), d.mmax);
            assert_eq!(curve.torque(v), d.mmax);
        }
    }

    #[test]
    fn odd_inputs_do_not_panic() {
        assert!(pulse_max(f64::NAN, 1.0, WN).is_nan());
        assert!(pulse_max(1.0, 1.0, f64::NAN).is_nan());
        let _ = pulse_max(0.0, 1.0, WN);
        let _ = pulse_max(1.0, 0.0, WN);
        let _ = pulse_max(1.0, 1.0, 0.0);
        let d = BrakeData { c1: f64::NAN, ..Parameters::default().brake };
        let curve = BrakeCurve::new(&d, WN);
        assert_eq!(curve.scale, d.mmax);
    }
}
