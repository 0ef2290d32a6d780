//! Whether a run is in self-sustained cycles. The local error target is
//! sized for the errors the drive line forgets through its damping
//! (`Simulation::MEMORY_PERIODS`); a cycle that sustains itself forgets
//! none of its timing errors, whatever the damping, since its phase is
//! neutral. Three kinds are recognised as the run goes:
//!
//! - stick-slip: a brake that keeps holding and slipping (counted in holds);
//! - bouncing: a deck that keeps lifting off its supports and landing on
//!   them again (counted in landings);
//! - a self-excited oscillation of the shaft: a squirrel-cage motor whose
//!   torque rises with its speed (below breakdown) feeds more into the swing
//!   than the shaft's damping takes out, and the twist keeps swinging with
//!   no event at all (counted in swings of the twist that do not decay).

use crate::model::params::Parameters;
use crate::model::powertrain::{State, DTHETA, THETA};
use crate::solver::DenseOutput;

/// The brake's hold from which a run counts as in stick-slip cycles. Not
/// the second: a hold lost once to the held oscillation's overshoot and
/// then kept (the steep brake of issue 12) is a transient, not a cycle.
pub(super) const STICK_SLIP_FROM_HOLD: u32 = 3;
/// The deck's landing from which a run counts as bouncing on its supports:
/// the first. A deck that falls back onto its supports lifts off again
/// wherever the drive still pushes, every time alike, so the bounces are a
/// cycle from the first landing on; counted from the third, seed 241's
/// drive line of the tolerance test (a bounce every 2.1 s) had drifted to
/// 9 tol before its third landing, and ended at 14 / 2.7 / 14 tol at 1e-5 /
/// 1e-7 / 1e-9 (4.0 / 0.69 / 2.5 from the first).
pub(super) const BOUNCING_FROM_LANDING: u32 = 1;
/// Swings of the twist in a row (half periods, extremum to extremum) that
/// keep their size from which a lightly damped shaft counts as in a
/// self-excited cycle: three periods, so that a swing pumped once by a
/// change of load or of the motor's branch is a transient, not a cycle.
pub(super) const CYCLE_FROM_SWINGS: u32 = 6;
/// The fewest such swings: one period. A single pump's swing loses more
/// than its keep in the next half period, so two in a row were pumped
/// twice.
const CYCLE_FROM_SWINGS_AT_LEAST: u32 = 2;
/// A swing smaller than this fraction of the largest twist the run has
/// reached is not counted (nor does it break a count): its timing errors
/// weigh that much less against the run's speeds.
const SWING_SIGNIFICANCE: f64 = 1e-2;

/// What the run has seen of its cycles. Plain data, carried by a snapshot.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Cycles {
    /// How often the brake has held, and the deck landed.
    pub(super) brake_holds: u32,
    pub(super) landings: u32,
    /// Extrema of the twist located so far (saturating; two are needed for a
    /// swing), the twist at the last one, and the last swing counted (0
    /// before the first).
    pub(super) extrema: u32,
    pub(super) last_extremum: f64,
    pub(super) last_swing: f64,
    /// Swings in a row, up to `swings_needed`, that kept their size.
    pub(super) lasting_swings: u32,
    /// The twist rate where the last step ended: a step whose end has the
    /// other sign holds an extremum.
    pub(super) rate: f64,
    /// A swing keeps its size if it is at least this fraction of the one
    /// before: it lost less than half of what the shaft's damping takes from
    /// a free swing, `exp(-1 / (2 memory_periods))` a half period.
    keep: f64,
    /// Swings in a row that keep their size from which the shaft counts as
    /// in a cycle: as many as outlast the drive line's memory (over
    /// `2 memory_periods` half periods a free swing loses all but 1/e of
    /// its size), from `CYCLE_FROM_SWINGS_AT_LEAST` to `CYCLE_FROM_SWINGS`.
    /// A well-damped line forgets within a period, and a cycle that keeps
    /// swinging there is told in one: seed 2117 of the tolerance test, a
    /// squirrel-cage motor against the closed deck that falls over its
    /// breakdown and whips J1 back every 1.4 s (memory 0.99 periods), was
    /// recognised only after its third whip and ended 11.6 tol off at 1e-5
    /// (4.1 from the second swing).
    swings_needed: u32,
}

impl Cycles {
    /// A run that starts with the twist rate `rate`, on the data `params`.
    pub(super) fn new(params: &Parameters, rate: f64) -> Self {
        let keep = (-0.25 / params.memory_periods()).exp();
        // NaN data (refused before any run) would give the most swings.
        let outlasting = (2.0 * params.memory_periods()).ceil();
        let swings_needed = if outlasting < f64::from(CYCLE_FROM_SWINGS) {
            (outlasting as u32).max(CYCLE_FROM_SWINGS_AT_LEAST)
        } else {
            CYCLE_FROM_SWINGS
        };
        Cycles { brake_holds: 0, landings: 0, extrema: 0, last_extremum: 0.0, last_swing: 0.0, lasting_swings: 0, rate, keep, swings_needed }
    }

    /// Whether the run is in cycles of any kind: from then on for good.
    #[inline]
    pub(super) fn sustained(&self) -> bool {
        self.brake_holds >= STICK_SLIP_FROM_HOLD
            || self.landings >= BOUNCING_FROM_LANDING
            || self.lasting_swings >= self.swings_needed
    }

    /// The brake has held once more; whether the run is in cycles from now on.
    pub(super) fn brake_held(&mut self) -> bool {
        let before = self.sustained();
        self.brake_holds = self.brake_holds.saturating_add(1);
        self.sustained() && !before
    }

    /// The deck has landed once more; whether the run is in cycles from now on.
    pub(super) fn landed(&mut self) -> bool {
        let before = self.sustained();
        self.landings = self.landings.saturating_add(1);
        self.sustained() && !before
    }

    /// A step has reached `end` with the state `y_end` on the interpolant
    /// `dense`, in a run whose largest twist so far is `reached_twist`;
    /// whether the run is in cycles from now on. Costs a compare a step,
    /// and a root of the twist rate twice a period.
    #[inline]
    pub(super) fn step_reached<D: DenseOutput<{ crate::model::powertrain::N }>>(
        &mut self,
        dense: &D,
        end: f64,
        y_end: &State,
        reached_twist: f64,
    ) -> bool {
        let (before, rate) = (self.rate, y_end[DTHETA]);
        self.rate = rate;
        if (before > 0.0 && rate <= 0.0) || (before < 0.0 && rate >= 0.0) {
            return self.extremum_in(dense, end, rate, reached_twist);
        }
        // From rest (a rate of zero) the first motion sets the sign.
        false
    }

    #[cold]
    #[inline(never)]
    fn extremum_in<D: DenseOutput<{ crate::model::powertrain::N }>>(
        &mut self,
        dense: &D,
        end: f64,
        rate_end: f64,
        reached_twist: f64,
    ) -> bool {
        if self.sustained() {
            return false;
        }
        let slope = |t: f64| dense.eval_derivative_component(THETA, t);
        let t0 = dense.t0();
        let rate_start = slope(t0);
        // An event's jump (a landing) can flip the rate at the step's start:
        // then the step holds no extremum of its own.
        if !((rate_start > 0.0 && rate_end <= 0.0) || (rate_start < 0.0 && rate_end >= 0.0)) {
            return false;
        }
        let twist = dense.eval_component(THETA, rate_root(slope, t0, end, rate_start, rate_end));
        let swing = (twist - self.last_extremum).abs();
        self.last_extremum = twist;
        self.extrema = self.extrema.saturating_add(1);
        if self.extrema < 2 || swing < SWING_SIGNIFICANCE * reached_twist {
            return false;
        }
        // The first counted swing has none before it to keep the size of.
        let lasting = self.last_swing > 0.0 && swing >= self.keep * self.last_swing;
        self.last_swing = swing;
        self.lasting_swings = if lasting { self.lasting_swings + 1 } else { 0 };
        self.sustained()
    }

    /// The same run with what a snapshot recorded (checked by the reader).
    pub(super) fn with(self, recorded: [f64; 7]) -> Self {
        let [holds, landings, extrema, last_extremum, last_swing, lasting, rate] = recorded;
        Cycles {
            brake_holds: holds as u32,
            landings: landings as u32,
            extrema: extrema as u32,
            last_extremum,
            last_swing,
            lasting_swings: lasting as u32,
            rate,
            ..self
        }
    }

    /// The words a snapshot records, in the order `with` takes them.
    pub(super) fn recorded(&self) -> [f64; 7] {
        [
            f64::from(self.brake_holds),
            f64::from(self.landings),
            f64::from(self.extrema),
            self.last_extremum,
            self.last_swing,
            f64::from(self.lasting_swings),
            self.rate,
        ]
    }
}

/// Where the twist rate `slope` (of sign `ra` at `a`, the other at `b`)
/// crosses zero, to within what a swing's size needs: two steps of false
/// position. The twist is stationary there, so an error of the root by
/// `dt` changes the extremum by `theta'' dt^2 / 2` only: on a sinusoid,
/// within 2.5e-9 of its amplitude for any step up to an eighth of a period
/// (the longest the run takes). A root to full precision cost 2 % of the
/// plain case's instructions.
#[inline]
fn rate_root(slope: impl Fn(f64) -> f64, a: f64, b: f64, ra: f64, rb: f64) -> f64 {
    let cut = |a: f64, b: f64, ra: f64, rb: f64| (a + (b - a) * (ra / (ra - rb))).clamp(a.min(b), a.max(b));
    let t1 = cut(a, b, ra, rb);
    let r1 = slope(t1);
    if r1 == 0.0 {
        t1
    } else if (r1 > 0.0) == (ra > 0.0) {
        cut(t1, b, r1, rb)
    } else {
        cut(a, t1, ra, r1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_4;

    #[test]
    fn the_swings_that_tell_a_cycle_outlast_the_memory() {
        let d = Parameters::default();
        // memory_periods = sqrt(k max(J1, J2)) / (pi c): pick c for each memory.
        let with_memory = |m: f64| Parameters { c: (d.k * d.j1.max(d.j2)).sqrt() / (std::f64::consts::PI * m), ..d };
        for (memory, needed) in [(0.3, 2), (0.99, 2), (1.01, 3), (1.5, 3), (2.4, 5), (2.6, 6), (40.0, 6)] {
            let p = with_memory(memory);
            assert!((p.memory_periods() - memory).abs() < 1e-12 * memory);
            assert_eq!(Cycles::new(&p, 0.0).swings_needed, needed, "memory {memory} periods");
        }
    }

    #[test]
    fn two_steps_of_false_position_place_a_sinusoids_extremum() {
        // theta = cos t, its rate -sin t: the maximum 1 at t = 0, inside a
        // step of an eighth of a period placed anywhere around it.
        for i in 1..200 {
            let a = -FRAC_PI_4 * i as f64 / 200.0;
            let b = a + FRAC_PI_4;
            let t = rate_root(|t: f64| -t.sin(), a, b, -a.sin(), -b.sin());
            assert!((a..=b).contains(&t));
            assert!(1.0 - t.cos() < 2.5e-9, "step [{a}, {b}]: extremum off by {:e}", 1.0 - t.cos());
        }
        // One step of false position alone is far coarser: the second is needed.
        let (a, b) = (-0.5 * FRAC_PI_4, 0.5 * FRAC_PI_4 + 0.3);
        let one = a + (b - a) * (-a.sin() / (-a.sin() + b.sin()));
        assert!(1.0 - one.cos() > 1e-6);
    }
}
