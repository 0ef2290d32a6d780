//! Drive torque laws `Md(w1)` (docs/model.md §3): squirrel-cage and slip-ring
//! induction motors. The constant and external drives need no code here.
//!
//! The hybrid model integrates each smooth piece of a law on its own
//! (a "branch"), so that no Runge-Kutta step straddles a kink or a jump:
//! `branch_at` says which piece holds at a speed, `torque_in` evaluates that
//! piece's formula (also a little outside its interval, as the stepper's
//! stages need), and `branch_bounds` gives the per-unit speeds where it ends.

use crate::num::{Fixed, Num};
use super::params::{MotorData, ParamError};

/// Every refusal of motor data names all three values: they are only wrong
/// together, and the importer's log must point at all of them.
const MOTOR_NAMES: &str = "motor.Mst, motor.Mbd, motor.sb";

fn inconsistent(message: String) -> ParamError {
    ParamError::Inconsistent { names: MOTOR_NAMES, message }
}

/// The rational torque-slip law `Md(s) = b s / (s^2 + a1 s + a0)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SquirrelCage {
    pub a0: f64,
    pub a1: f64,
    pub b: f64,
}

impl SquirrelCage {
    /// Coefficients from manufacturer data; refuses data whose curve has a pole
    /// (`motor data inconsistent: |a1| = 0.93 >= 2 sb = 0.80, the torque-slip curve has a pole
    /// (motor.Mst = 15.82, motor.Mbd = 19.11, motor.sb = 0.4: motor.Mst must be < ... = 15.6...)`).
    pub fn from_data(m: &MotorData) -> Result<Self, ParamError> {
        let (mst, mbd, sb) = (m.mst, m.mbd, m.sb);
        let (mst_, mbd_, sb_) = (Num(mst), Num(mbd), Num(sb));
        // Each test is written so that NaN fails it: NaN compares false.
        if !(mst.is_finite() && mbd.is_finite() && sb.is_finite()) {
            return Err(inconsistent(format!(
                "motor data inconsistent: motor.Mst = {mst_}, motor.Mbd = {mbd_} and \
                 motor.sb = {sb_} must all be finite"
            )));
        }
        if !(sb > 0.0 && sb < 1.0) {
            return Err(inconsistent(format!(
                "motor data inconsistent: motor.sb = {sb_} must be in (0, 1) \
                 (the breakdown lies between standstill and synchronous speed)"
            )));
        }
        if !(mst > 0.0 && mst < mbd) {
            return Err(inconsistent(format!(
                "motor data inconsistent: need 0 < motor.Mst < motor.Mbd \
                 (got motor.Mst = {mst_}, motor.Mbd = {mbd_}; the breakdown torque is the maximum)"
            )));
        }
        let a0 = sb * sb;
        let a1 = (mst * (1.0 + a0) - 2.0 * mbd * sb) / (mbd - mst);
        // s^2 + a1 s + sb^2 has a real root exactly when a1^2 >= 4 sb^2;
        // overflowing data gives a1 = NaN, which must be refused as well.
        let no_pole = a1.abs() < 2.0 * sb;
        if !no_pole {
            // |a1| < 2 sb <=> Mst < 4 Mbd sb / (1 + sb)^2 (the other side,
            // a1 > -2 sb, is Mst (1 - sb)^2 > 0): the bound the user can act on.
            let mst_max = 4.0 * mbd * sb / ((1.0 + sb) * (1.0 + sb));
            return Err(inconsistent(format!(
                "motor data inconsistent: |a1| = {} >= 2 sb = {}, the torque-slip curve has a pole \
                 (motor.Mst = {mst_}, motor.Mbd = {mbd_}, motor.sb = {sb_}: \
                 motor.Mst must be < 4 motor.Mbd motor.sb / (1 + motor.sb)^2 = {})",
                Fixed(a1.abs(), 2),
                Fixed(2.0 * sb, 2),
                Fixed(mst_max, 4)
            )));
        }
        // Mbd (2 sb + a1) and Mst (1 + a1 + sb^2) agree in exact arithmetic;
        // the breakdown form keeps the peak at exactly Mbd.
        let b = mbd * (2.0 * sb + a1);
        Ok(SquirrelCage { a0, a1, b })
    }

    /// Torque at slip `s` [N.m]; valid for every s (s < 0: generator region).
    pub fn torque(&self, s: f64) -> f64 {
        self.b * s / (s * s + self.a1 * s + self.a0)
    }

    /// The distance in slip from `s` to the curve's nearest pole, a root of
    /// s^2 + a1 s + a0 (complex: |a1| < 2 sb): how far the law is analytic.
    #[inline]
    pub fn pole_distance(&self, s: f64) -> f64 {
        let re = s + 0.5 * self.a1;
        (re * re + (self.a0 - 0.25 * self.a1 * self.a1)).sqrt()
    }
}

/// `floor(x)` is even: the rising flank of the triangle wave.
fn floor_is_even(f: f64) -> bool {
    f.rem_euclid(2.0) == 0.0
}

/// The unit triangle wave: tri(0) = 0, tri(1) = 1, tri(2) = 0.
pub fn tri(x: f64) -> f64 {
    let f = x.floor();
    if floor_is_even(f) {
        x - f
    } else {
        1.0 - (x - f)
    }
}

/// Which smooth piece of the slip-ring law holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SlipRingBranch {
    /// u < 0: Md = Mbd + b1 tri(0) = Mbd.
    Standstill,
    /// 0 <= u <= 1 - sb with floor(b0 u) = n: one rising or falling tooth.
    Sawtooth(i32),
    /// u > 1 - sb: the natural (squirrel-cage) curve.
    Natural,
}

/// The slip-ring law: saw-tooth just below Mbd up to breakdown, natural curve past it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SlipRing {
    pub cage: SquirrelCage,
    pub mbd: f64,
    pub sb: f64,
    pub b0: f64,
    pub b1: f64,
    /// `last_tooth`, fixed by the data: the branch bounds ask it at every
    /// rhs call and switch evaluation, and its `ceil` is a software call
    /// on the baseline x86-64 (no SSE4.1 `roundsd`).
    last: i32,
}

impl SlipRing {
    pub fn from_data(m: &MotorData) -> Result<Self, ParamError> {
        let cage = SquirrelCage::from_data(m)?;
        let mut ring = SlipRing { cage, mbd: m.mbd, sb: m.sb, b0: m.b0, b1: m.b1, last: 0 };
        ring.last = ring.count_last_tooth();
        Ok(ring)
    }

    /// Per-unit speed of the breakdown point, where the saw-tooth ends.
    fn u_breakdown(&self) -> f64 {
        1.0 - self.sb
    }

    /// Index of the last tooth with a non-empty interval. When b0 (1 - sb) is
    /// an integer N, tooth N would start exactly at 1 - sb and be empty, so
    /// the closed end u = 1 - sb belongs to tooth N - 1.
    pub fn last_tooth(&self) -> i32 {
        self.last
    }

    fn count_last_tooth(&self) -> i32 {
        let top = self.b0 * self.u_breakdown();
        // `as` saturates (and maps NaN to 0): absurd data cannot panic here.
        ((top.ceil() - 1.0).max(0.0)) as i32
    }

    /// Number of saw-tooth branches, `last_tooth() + 1`.
    pub fn tooth_count(&self) -> i32 {
        self.last_tooth().saturating_add(1)
    }

    /// The branch that holds at per-unit speed `u` (u = 1 - sb belongs to the saw-tooth).
    ///
    /// Exactly consistent with `branch_bounds`: the result's bounds satisfy
    /// `lower <= u < upper` (closed at 1 - sb for the last tooth), so a
    /// crossing located at a bound lands in the branch above it. A NaN speed
    /// gives `Natural`, whose formula propagates the NaN instead of hiding it
    /// behind a constant torque.
    pub fn branch_at(&self, u: f64) -> SlipRingBranch {
        if u.is_nan() || u > self.u_breakdown() {
            return SlipRingBranch::Natural;
        }
        if u < 0.0 {
            return SlipRingBranch::Standstill;
        }
        let last = self.last_tooth();
        let mut n = ((self.b0 * u).floor() as i32).clamp(0, last);
        // floor(b0 u) and n / b0 round differently right at a tooth edge;
        // the bounds are what the event finder sees, so they decide.
        while n > 0 && u < self.tooth_lower(n) {
            n -= 1;
        }
        while n < last && u >= self.tooth_upper(n) {
            n += 1;
        }
        SlipRingBranch::Sawtooth(n)
    }

    fn tooth_lower(&self, n: i32) -> f64 {
        f64::from(n) / self.b0
    }

    // Not inlined: inlined into the event locator, its `n >= last` was
    // compiled ahead of the branch's tag test, onto the payload that a
    // restored Standstill or Natural branch leaves uninitialised. The result
    // went unused, but valgrind (scripts/leak_check.sh) refuses a jump on
    // uninitialised bits, and rightly cannot tell.
    #[inline(never)]
    fn tooth_upper(&self, n: i32) -> f64 {
        // The last tooth ends at 1 - sb itself, not at a rounded (n+1)/b0 that
        // could leave a one-ulp gap before the natural branch.
        if n >= self.last_tooth() {
            self.u_breakdown()
        } else {
            (f64::from(n.saturating_add(1)) / self.b0).min(self.u_breakdown())
        }
    }

    /// That branch's formula at `u`, continued smoothly past its bounds.
    pub fn torque_in(&self, branch: SlipRingBranch, u: f64) -> f64 {
        match branch {
            SlipRingBranch::Standstill => self.mbd,
            SlipRingBranch::Sawtooth(n) => {
                let x = self.b0 * u - f64::from(n);
                // One straight flank of tri, extended beyond its tooth.
                let flank = if n.rem_euclid(2) == 0 { x } else { 1.0 - x };
                self.mbd + self.b1 * flank
            }
            SlipRingBranch::Natural => self.cage.torque(1.0 - u),
        }
    }

    /// The law itself: `torque_in(branch_at(u), u)`.
    pub fn torque(&self, u: f64) -> f64 {
        self.torque_in(self.branch_at(u), u)
    }

    /// `(lower, upper)` per-unit speeds where the branch ends (infinite where it does not).
    pub fn branch_bounds(&self, branch: SlipRingBranch) -> (f64, f64) {
        match branch {
            SlipRingBranch::Standstill => (f64::NEG_INFINITY, 0.0),
            SlipRingBranch::Sawtooth(n) => (self.tooth_lower(n), self.tooth_upper(n)),
            SlipRingBranch::Natural => (self.u_breakdown(), f64::INFINITY),
        }
    }

    /// The neighbour entered when `u` leaves `branch` upward (or downward).
    pub fn next_branch(&self, branch: SlipRingBranch, upward: bool) -> SlipRingBranch {
        use SlipRingBranch::*;
        let last = self.last_tooth();
        match (branch, upward) {
            (Standstill, true) => Sawtooth(0),
            (Standstill, false) => Standstill,
            (Sawtooth(n), true) if n >= last => Natural,
            (Sawtooth(n), true) => Sawtooth(n.max(-1) + 1),
            (Sawtooth(n), false) if n <= 0 => Standstill,
            (Sawtooth(n), false) => Sawtooth(n.min(last.saturating_add(1)) - 1),
            (Natural, true) => Natural,
            (Natural, false) => Sawtooth(last),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::params::Parameters;

    #[test]
    fn the_pole_distance_is_the_distance_to_a_root_of_the_curves_denominator() {
        let cage = SquirrelCage::from_data(&default_motor()).unwrap();
        // The roots of s^2 + a1 s + a0, complex: re +- i im.
        let (re, im) = (-0.5 * cage.a1, (cage.a0 - 0.25 * cage.a1 * cage.a1).sqrt());
        // The denominator vanishes there: (re + i im)^2 + a1 (re + i im) + a0.
        let (dr, di) = (re * re - im * im + cage.a1 * re + cage.a0, 2.0 * re * im + cage.a1 * im);
        assert!(dr.abs() < 1e-12 && di.abs() < 1e-12, "{dr} {di}");
        for s in [-2.0, 0.0, 0.3, 1.0, 3.0] {
            let by_hand = ((s - re) * (s - re) + im * im).sqrt();
            assert!((cage.pole_distance(s) - by_hand).abs() < 1e-14, "s = {s}");
        }
        // Nearest right above the pole, at its imaginary part.
        assert!((cage.pole_distance(re) - im).abs() < 1e-15);
    }

    fn default_motor() -> MotorData {
        Parameters::default().motor
    }

    fn cage() -> SquirrelCage {
        SquirrelCage::from_data(&default_motor()).unwrap()
    }

    #[test]
    fn default_coefficients_by_hand() {
        // a1 = (11.76 * 1.16 - 2 * 19.11 * 0.4) / (19.11 - 11.76) = -1.6464 / 7.35
        let c = cage();
        assert!((c.a0 - 0.16).abs() < 1e-15);
        assert!((c.a1 - (-0.224)).abs() < 1e-12);
        // b = 19.11 * (0.8 - 0.224) = 11.76 * (1 - 0.224 + 0.16) = 11.00736
        assert!((c.b - 11.00736).abs() < 1e-10);
    }

    #[test]
    fn cage_passes_through_manufacturer_points() {
        let m = default_motor();
        let c = cage();
        assert!((c.torque(1.0) - m.mst).abs() < 1e-12);
        assert!((c.torque(m.sb) - m.mbd).abs() < 1e-12);
        let h = 1e-6;
        let slope = (c.torque(m.sb + h) - c.torque(m.sb - h)) / (2.0 * h);
        assert!(slope.abs() < 1e-6, "slope at sb = {slope}");
        // Both forms of b agree.
        let b_bd = m.mbd * (2.0 * m.sb + c.a1);
        let b_st = m.mst * (1.0 + c.a1 + m.sb * m.sb);
        assert!((b_bd - b_st).abs() < 1e-12 * b_bd);
        // sb is the global maximum on the motoring side.
        for i in 1..=3000 {
            let s = i as f64 / 1000.0;
            assert!(c.torque(s) <= m.mbd + 1e-12);
        }
    }

    #[test]
    fn default_data_has_no_pole() {
        let c = cage();
        for i in 0..=300_000 {
            let s = -1.0 + 3.0 * i as f64 / 300_000.0;
            let den = s * s + c.a1 * s + c.a0;
            assert!(den > 0.0, "denominator {den} at s = {s}");
            assert!(c.torque(s).is_finite());
        }
    }

    #[test]
    fn pole_is_refused_with_its_message() {
        // a1 = (15.82 * 1.16 - 15.288) / 3.29 = 3.0632 / 3.29 = 0.9311
        let m = MotorData { mst: 15.82, ..default_motor() };
        let e = SquirrelCage::from_data(&m).unwrap_err();
        assert_eq!(e.names(), "motor.Mst, motor.Mbd, motor.sb");
        assert_eq!(
            e.to_string(),
            "motor data inconsistent: |a1| = 0.93 >= 2 sb = 0.80, the torque-slip curve has a pole \
             (motor.Mst = 15.82, motor.Mbd = 19.11, motor.sb = 0.4: \
             motor.Mst must be < 4 motor.Mbd motor.sb / (1 + motor.sb)^2 = 15.6000)"
        );
        // a1 = (9 * 1.25 - 2 * 10 * 0.5) / (10 - 9) = 1.25
        let m = MotorData { mst: 9.0, mbd: 10.0, sb: 0.5, ..default_motor() };
        assert_eq!(
            SquirrelCage::from_data(&m).unwrap_err().to_string(),
            "motor data inconsistent: |a1| = 1.25 >= 2 sb = 1.00, the torque-slip curve has a pole \
             (motor.Mst = 9, motor.Mbd = 10, motor.sb = 0.5: \
             motor.Mst must be < 4 motor.Mbd motor.sb / (1 + motor.sb)^2 = 8.8889)"
        );
        assert!(SlipRing::from_data(&m).is_err());
    }

    #[test]
    fn other_bad_data_is_refused_without_panic() {
        let d = default_motor();
        let bad = [
            MotorData { mst: 19.11, ..d },
            MotorData { mst: 25.0, ..d },
            MotorData { mst: 0.0, ..d },
            MotorData { mst: -1.0, ..d },
            MotorData { sb: 0.0, ..d },
            MotorData { sb: 1.0, ..d },
            MotorData { sb: -0.2, ..d },
            MotorData { sb: f64::NAN, ..d },
            MotorData { mst: f64::NAN, ..d },
            MotorData { mbd: f64::NAN, ..d },
            MotorData { mbd: f64::INFINITY, ..d },
            MotorData { mst: f64::NEG_INFINITY, ..d },
            // Finite, but the coefficient arithmetic overflows.
            MotorData { mst: 1e308, mbd: f64::MAX, ..d },
            MotorData { mst: f64::MAX / 2.0, mbd: f64::MAX, sb: 0.999, ..d },
        ];
        for m in bad {
            let e = SquirrelCage::from_data(&m).unwrap_err();
            assert_eq!(e.names(), "motor.Mst, motor.Mbd, motor.sb");
            assert!(e.to_string().starts_with("motor data inconsistent: "), "{e}");
        }
    }

    #[test]
    fn triangle_wave_values() {
        let cases = [(0.0, 0.0), (0.5, 0.5), (1.0, 1.0), (1.5, 0.5), (2.0, 0.0), (3.0, 1.0)];
        for (x, t) in cases {
            assert_eq!(tri(x), t, "tri({x})");
        }
        assert!((tri(2.25) - 0.25).abs() < 1e-15);
        // floor(-0.25) = -1 is odd: the wave is even, tri(-x) = tri(x).
        assert!((tri(-0.25) - 0.25).abs() < 1e-15);
        assert!(tri(f64::NAN).is_nan());
    }

    fn slip_ring(b1: f64) -> SlipRing {
        SlipRing::from_data(&MotorData { b1, ..default_motor() }).unwrap()
    }

    fn grid(lo: f64, hi: f64, n: usize) -> impl Iterator<Item = f64> {
        (0..=n).map(move |i| lo + (hi - lo) * i as f64 / n as f64)
    }

    #[test]
    fn slip_ring_never_above_breakdown() {
        for b1 in [0.0, -3.0, -6.0] {
            let r = slip_ring(b1);
            for u in grid(-0.5, 1.2, 170_000) {
                let m = r.torque(u);
                assert!(m <= r.mbd + 1e-12, "b1 = {b1}, u = {u}: {m}");
                assert!(m >= r.mbd + b1 - 1e-12 || u > 0.6, "b1 = {b1}, u = {u}: {m}");
            }
        }
    }

    #[test]
    fn slip_ring_is_natural_past_breakdown_and_flat_for_zero_depth() {
        let c = cage();
        for b1 in [0.0, -3.0, -6.0] {
            let r = slip_ring(b1);
            for u in grid(0.6 + 1e-9, 1.2, 10_000) {
                assert_eq!(r.torque(u), c.torque(1.0 - u));
            }
        }
        let r = slip_ring(0.0);
        for u in grid(0.0, 0.6, 10_000) {
            assert_eq!(r.torque(u), 19.11);
        }
        assert_eq!(r.torque(-0.3), 19.11);
    }

    #[test]
    fn dips_reach_depth_at_odd_multiples() {
        for b1 in [-3.0, -6.0] {
            let r = slip_ring(b1);
            // b0 (1 - sb) = 4.7 * 0.6 = 2.82: one dip at b0 u = 1, peaks at 0 and 2.
            assert!((r.torque(1.0 / 4.7) - (19.11 + b1)).abs() < 1e-12);
            assert!((r.torque(2.0 / 4.7) - 19.11).abs() < 1e-12);
            assert!((r.torque(0.0) - 19.11).abs() < 1e-12);
            // Halfway up a flank: b0 u = 1.5.
            assert!((r.torque(1.5 / 4.7) - (19.11 + 0.5 * b1)).abs() < 1e-12);
            // Just below breakdown: tri(2.82) = 0.82, then the jump up to Mbd.
            assert!((r.torque(0.6) - (19.11 + 0.82 * b1)).abs() < 1e-9);
            assert!((r.torque(0.6 + 1e-12) - 19.11).abs() < 1e-6);
        }
    }

    #[test]
    fn branches_at_their_edges() {
        let r = slip_ring(-3.0);
        assert_eq!(r.branch_at(-1e-300), SlipRingBranch::Standstill);
        assert_eq!(r.branch_at(0.0), SlipRingBranch::Sawtooth(0));
        assert_eq!(r.branch_at(1.0 / 4.7), SlipRingBranch::Sawtooth(1));
        assert_eq!(r.branch_at(0.6), SlipRingBranch::Sawtooth(2));
        assert_eq!(r.branch_at(0.6 + 1e-15), SlipRingBranch::Natural);
        assert_eq!(r.tooth_count(), 3);
        assert_eq!(r.branch_at(f64::NAN), SlipRingBranch::Natural);
        assert!(r.torque(f64::NAN).is_nan());
        // b0 (1 - sb) = 5 * 0.6 = 3, an integer: the breakdown point closes tooth 2.
        let r = SlipRing::from_data(&MotorData { b0: 5.0, ..default_motor() }).unwrap();
        assert_eq!(r.last_tooth(), 2);
        assert_eq!(r.branch_at(0.6), SlipRingBranch::Sawtooth(2));
        assert_eq!(r.branch_bounds(SlipRingBranch::Sawtooth(2)), (0.4, 0.6));
        // tooth 2 is rising: tri(3) = 1 is reached at its closed end.
        assert!((r.torque(0.6) - (19.11 - 3.0)).abs() < 1e-9);
    }

    /// Walk up from standstill to the natural curve: the bounds tile the line
    /// without gap or overlap, `branch_at` agrees with them, and the way down
    /// retraces the way up.
    fn check_tiling(r: &SlipRing) {
        let mut path = vec![SlipRingBranch::Standstill];
        while *path.last().unwrap() != SlipRingBranch::Natural {
            let b = *path.last().unwrap();
            let next = r.next_branch(b, true);
            assert_eq!(r.branch_bounds(b).1, r.branch_bounds(next).0, "{b:?} -> {next:?}");
            assert_eq!(r.next_branch(next, false), b);
            path.push(next);
            assert!(path.len() < 10_000);
        }
        assert_eq!(path.len() as i32, r.tooth_count() + 2);
        assert_eq!(r.branch_bounds(path[0]).0, f64::NEG_INFINITY);
        assert_eq!(r.branch_bounds(SlipRingBranch::Natural).1, f64::INFINITY);
        for &b in &path {
            let (lo, hi) = r.branch_bounds(b);
            assert!(lo < hi, "{b:?} is empty");
            // Closed below, except the natural curve: 1 - sb is the saw-tooth's.
            if lo.is_finite() && b != SlipRingBranch::Natural {
                assert_eq!(r.branch_at(lo), b, "lower bound of {b:?}");
            }
            if let SlipRingBranch::Sawtooth(_) = b {
                // The torque inside one branch is its own formula, without jumps.
                let n = 2000;
                let mut prev = r.torque(lo);
                for i in 1..n {
                    let u = lo + (hi - lo) * i as f64 / n as f64;
                    assert_eq!(r.branch_at(u), b);
                    let m = r.torque(u);
                    assert_eq!(m, r.torque_in(b, u));
                    assert!((m - prev).abs() <= r.b0 * r.b1.abs() * (hi - lo) / n as f64 * 1.001 + 1e-12);
                    prev = m;
                }
            }
        }
        assert_eq!(r.next_branch(SlipRingBranch::Standstill, false), SlipRingBranch::Standstill);
        assert_eq!(r.next_branch(SlipRingBranch::Natural, true), SlipRingBranch::Natural);
    }

    #[test]
    fn bounds_tile_the_speed_line() {
        for b1 in [0.0, -3.0, -6.0] {
            check_tiling(&slip_ring(b1));
        }
        for b0 in [0.5, 1.0, 1.0 / 0.6, 4.7, 5.0, 10.0, 37.3] {
            let r = SlipRing::from_data(&MotorData { b0, ..default_motor() }).unwrap();
            check_tiling(&r);
        }
    }

    #[test]
    fn formulas_continue_past_their_bounds() {
        let r = slip_ring(-3.0);
        // Tooth 1 falls from Mbd + b1 at b0 u = 1 to Mbd at b0 u = 2;
        // extended, it keeps rising by |b1| per unit of b0 u.
        let t1 = SlipRingBranch::Sawtooth(1);
        assert!((r.torque_in(t1, 2.5 / 4.7) - (19.11 + 1.5)).abs() < 1e-12);
        assert!((r.torque_in(t1, 0.5 / 4.7) - (19.11 - 4.5)).abs() < 1e-12);
        // The natural curve is the cage law wherever it is evaluated.
        assert_eq!(r.torque_in(SlipRingBranch::Natural, 0.0), cage().torque(1.0));
        assert_eq!(r.torque_in(SlipRingBranch::Standstill, 0.4), 19.11);
    }
}
