//! A driving squirrel-cage motor that leaves the stable part of its curve,
//! the speeds between its breakdown points (slip -sb to sb), where its
//! torque falls as it speeds up and so steadies the motion. Outside it a
//! load the motor cannot carry runs it further away. An engineer checking
//! the machinery needs to know, since the run's peak is then that of an
//! overloaded drive:
//!
//! - it pulls out: it slows below its breakdown speed `(1 - sb) wSync`;
//! - it is overhauled: the load drives it faster than its generator
//!   breakdown speed `(1 + sb) wSync` (a deck whose weight runs it closed);
//! - it is driven backwards: the load turns it back through standstill (a
//!   motor that cannot start the deck).
//!
//! The curve is smooth there and no mode changes, so these are no switches
//! of the stepper's. Each step, when it is taken, finds where the motor's
//! speed passes each level between the step's ends; the run reports the
//! crossing, once a run for each kind, when it commits the span that holds
//! it. So what is logged follows the steps, which do not depend on the
//! communication points, and comes in the `advance` whose span holds it.

use super::types::Overload;
use super::Event;
use crate::model::powertrain::{Powertrain, State, DTHETA, N, W2};
use crate::solver::roots::bracketed_root;
use crate::solver::DenseOutput;

/// The per-unit speed (in the drive's direction) that `how` passes, and
/// whether it passes it falling.
fn level(pt: &Powertrain, how: Overload) -> (f64, bool) {
    let sb = pt.params.motor.sb;
    let (lo, hi) = (1.0 - sb, 1.0 + sb);
    match how {
        Overload::PullsOut => (lo, true),
        Overload::Overhauled => (hi, false),
        Overload::DrivenBackwards => (0.0, true),
    }
}

/// Each kind's place: its bit in `Logged`, its slot in `Crossings`, and
/// (plus 7) its code in a snapshot's queued events.
pub(super) fn index(how: Overload) -> usize {
    match how {
        Overload::PullsOut => 0,
        Overload::Overhauled => 1,
        Overload::DrivenBackwards => 2,
    }
}

/// The kinds a run has logged (each once a run). Plain data, carried by a
/// snapshot.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(super) struct Logged(u8);

impl Logged {
    pub(super) const ALL: u8 = 0b111;
    fn has(self, how: Overload) -> bool {
        self.0 & (1 << index(how)) != 0
    }
    /// The snapshot's word, and back (None beyond the three kinds).
    pub(super) fn bits(self) -> u8 {
        self.0
    }
    pub(super) fn from_bits(bits: u8) -> Option<Self> {
        (bits <= Self::ALL).then_some(Logged(bits))
    }
}

/// Where one step's speed passes each level, by kind (infinite where it
/// does not, or where the kind was logged before the step). Carried by a
/// snapshot with the step under way.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Crossings {
    pub(super) at: [f64; 3],
    /// The earliest of `at`: one compare a committed span.
    first: f64,
}

impl Crossings {
    pub(super) const NONE: Crossings = Crossings { at: [f64::INFINITY; 3], first: f64::INFINITY };

    /// From a snapshot's words (checked by the reader).
    pub(super) fn of(at: [f64; 3]) -> Self {
        Crossings { at, first: at.into_iter().fold(f64::INFINITY, f64::min) }
    }

    /// Whether a snapshot's crossings are ones a run could hold at `t`
    /// inside a step that ends at `end`: none unless the motor drives
    /// (`drives`), none of a kind already logged, and each one still to come
    /// (the span up to `t` has reported those before it).
    pub(super) fn could_be(at: [f64; 3], logged: Logged, drives: bool, t: f64, end: f64) -> bool {
        Overload::ALL.into_iter().all(|how| {
            let a = at[index(how)];
            a == f64::INFINITY || (drives && !logged.has(how) && t < a && a <= end)
        })
    }

    /// The crossings of a step from `(t0, y0)` to `(end, y1)` along `dense`
    /// (`end` where a located event cuts it), if it has any; the usual step
    /// has none and stores nothing. Compares the step's ends: a pass
    /// through a level and back within one step is not seen, the same for
    /// any communication grid. Asked only while the motor drives
    /// (`Powertrain::motor_drives`); one speed and a compare, since every
    /// kind ends a step outside the stable part.
    #[inline(always)]
    pub(super) fn of_step<D: DenseOutput<N>>(
        pt: &Powertrain,
        logged: Logged,
        dense: &D,
        (t0, y0): (f64, &State),
        (end, y1): (f64, &State),
    ) -> Option<Self> {
        let u1 = pt.drive.per_unit_speed(Powertrain::w1(y1));
        // The slip's size: within sb on the stable part.
        if (1.0 - u1).abs() <= pt.params.motor.sb {
            return None;
        }
        Self::beyond(pt, logged, dense, (t0, y0), (end, u1))
    }

    /// A step that ends below the stable part (as every start from rest
    /// does for a while) or above it: crossed only from the other side of
    /// a level.
    #[inline(never)]
    fn beyond<D: DenseOutput<N>>(pt: &Powertrain, logged: Logged, dense: &D, (t0, y0): (f64, &State), (end, u1): (f64, f64)) -> Option<Self> {
        let u0 = pt.drive.per_unit_speed(Powertrain::w1(y0));
        let sb = pt.params.motor.sb;
        let crossed = if u1 < 1.0 - sb { u0 >= 1.0 - sb || (u0 >= 0.0 && u1 < 0.0) } else { u0 <= 1.0 + sb };
        if !crossed {
            return None;
        }
        Self::located(pt, logged, dense, (t0, u0), (end, u1))
    }

    #[cold]
    #[inline(never)]
    fn located<D: DenseOutput<N>>(pt: &Powertrain, logged: Logged, dense: &D, (t0, u0): (f64, f64), (end, u1): (f64, f64)) -> Option<Self> {
        let mut at = [f64::INFINITY; 3];
        for how in Overload::ALL {
            let (l, falling) = level(pt, how);
            let passes = if falling { u0 >= l && u1 < l } else { u0 <= l && u1 > l };
            if passes && !logged.has(how) {
                // The speed is linear in the state, so on the interpolant a
                // polynomial in t, of opposite signs about the level at the
                // step's ends; NaN (never for a finite step) ends the search
                // at the better end.
                let g = |t: f64| pt.drive.per_unit_speed(dense.eval_component(DTHETA, t) + dense.eval_component(W2, t)) - l;
                at[index(how)] = bracketed_root(g, t0, end, u0 - l, u1 - l);
            }
        }
        let found = Crossings::of(at);
        (found.first < f64::INFINITY).then_some(found)
    }

    /// Reports, in time order, the crossings within the committed span
    /// `[t_from, t_to]` of kinds not logged yet, marks them logged and
    /// forgets them: a step is committed in full before the next is taken,
    /// so each step starts with none.
    #[inline(always)]
    pub(super) fn report(&mut self, pt: &Powertrain, logged: &mut Logged, (t_from, t_to): (f64, f64), mut queue: impl FnMut(Event)) {
        if self.first <= t_to {
            self.report_span(pt, logged, (t_from, t_to), &mut queue);
        }
    }

    #[cold]
    #[inline(never)]
    fn report_span(&mut self, pt: &Powertrain, logged: &mut Logged, (t_from, t_to): (f64, f64), queue: &mut dyn FnMut(Event)) {
        // At most three, once a run: no allocation on this path either.
        let mut due = Overload::ALL.map(|how| (self.at[index(how)], how));
        due.sort_unstable_by(|a, b| a.0.total_cmp(&b.0));
        for (t, how) in due {
            if t > t_to {
                continue;
            }
            self.at[index(how)] = f64::INFINITY;
            // A crossing on the span's start belongs to it too (a motor driven
            // backwards from rest at t0): once a run, so never twice.
            if t < t_from || logged.has(how) {
                continue;
            }
            logged.0 |= 1 << index(how);
            let w1 = level(pt, how).0 * pt.drive.w_sync * pt.drive.sign;
            queue(Event::MotorOverload { t, how, w1 });
        }
        *self = Crossings::of(self.at);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_snapshot_holds_only_crossings_still_to_come_of_a_driving_motor() {
        const NONE: f64 = f64::INFINITY;
        let (t, end) = (1.0, 1.5);
        let pulls_out = Logged(1 << index(Overload::PullsOut));
        assert!(Crossings::could_be([NONE; 3], Logged::default(), false, t, end), "none: always");
        assert!(Crossings::could_be([1.2, NONE, 1.4], Logged::default(), true, t, end));
        assert!(!Crossings::could_be([1.2, NONE, NONE], Logged::default(), false, t, end), "motor off");
        assert!(!Crossings::could_be([1.2, NONE, NONE], pulls_out, true, t, end), "a kind already logged");
        assert!(Crossings::could_be([NONE, NONE, 1.2], pulls_out, true, t, end), "another kind");
        assert!(!Crossings::could_be([1.0, NONE, NONE], Logged::default(), true, t, end), "reported by the span up to t");
        assert!(!Crossings::could_be([1.6, NONE, NONE], Logged::default(), true, t, end), "past the step");
        assert!(!Crossings::could_be([f64::NAN, NONE, NONE], Logged::default(), true, t, end), "NaN");
        assert_eq!(Overload::ALL.map(index), [0, 1, 2], "one order for bits, slots and snapshot codes");
    }
}
