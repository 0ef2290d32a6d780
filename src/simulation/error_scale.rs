//! The error weights of a run: the magnitudes the data suggest, lowered to
//! those the run has reached. The error of a component is measured against
//! them, so they decide what "relative tolerance" means for a state that
//! passes through zero.

use crate::model::params::Parameters;
use crate::model::powertrain::{State, DTHETA, N, PHI2, THETA, W2};
use crate::solver::Tolerance;
use nalgebra::SVector;

/// Characteristic magnitudes of the state from the data alone: the largest
/// torque over k for the twist, times omega for its rate, the larger of the
/// nominal and the initial speed. The weights of a run never exceed them
/// (the work integrals do not steer the error: zero). The Model Exchange
/// interface reports the same as its nominal values.
pub(super) fn state_scale(params: &Parameters) -> State {
    let omega = params.natural_frequency();
    let torque = params.m2.abs().max(params.m1.abs()).max(params.motor.mbd).max(params.brake.mmax).max(1e-6);
    // Finite even for extreme (valid) data, or the error control would vanish.
    let twist = (torque / params.k).min(1e300);
    let speed = params.wn.max(params.w0.abs());
    SVector::<f64, N>::from([twist, twist.max(1.0), (twist * omega).min(1e300), speed, 0.0, 0.0, 0.0, 0.0])
}

/// The largest magnitudes a run has reached at the ends of its steps (or at
/// the event that cut a step short): the twist, the deck angle, and one
/// speed (the largest of w1, w2 and the twist rate), since the speeds'
/// errors count against the largest speed of the run.
/// Each is kept no larger than the data's scale allows it to matter (`caps`),
/// so that a deck angle that grows all run long does not rebuild the
/// weights at every step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Reached {
    pub(super) twist: f64,
    pub(super) deck_angle: f64,
    pub(super) speed: f64,
    caps: [f64; 3],
}

/// The error scale is never lowered below this fraction of the data's: near
/// the start of a run from rest nothing has been reached yet.
const REACHED_FLOOR: f64 = 1e-3;

impl Reached {
    /// At the start of a run in `y`, with the data's scale `data`.
    pub(super) fn of(y: &State, data: &State) -> Self {
        let caps = [data[THETA], data[PHI2], data[DTHETA].max(data[W2])];
        let mut r = Reached { twist: 0.0, deck_angle: 0.0, speed: 0.0, caps };
        r.include(y);
        r
    }
    /// The same run with the magnitudes of a snapshot.
    pub(super) fn with(self, twist: f64, deck_angle: f64, speed: f64) -> Self {
        Reached { twist, deck_angle, speed, ..self }
    }
    /// Fold `y` in; whether anything grew (the weights are then rebuilt: on
    /// the cold path, as most steps reach nothing new).
    #[inline]
    pub(super) fn include(&mut self, y: &State) -> bool {
        let [c0, c1, c2] = self.caps;
        let (twist, deck_angle) = (y[THETA].abs().min(c0), y[PHI2].abs().min(c1));
        let speed = y[DTHETA].abs().max(y[W2].abs()).max((y[W2] + y[DTHETA]).abs()).min(c2);
        if twist <= self.twist && deck_angle <= self.deck_angle && speed <= self.speed {
            return false;
        }
        self.grow(twist, deck_angle, speed);
        true
    }
    #[cold]
    #[inline(never)]
    fn grow(&mut self, twist: f64, deck_angle: f64, speed: f64) {
        for (kept, v) in [(&mut self.twist, twist), (&mut self.deck_angle, deck_angle), (&mut self.speed, speed)] {
            *kept = kept.max(v);
        }
    }
    /// The data's scale, lowered to what the run has reached (never below
    /// `REACHED_FLOOR` of it): a weak motor stalled against the supports
    /// reaches 0.27 rad/s where the data's largest torque over k, times
    /// omega, says 41, and errors measured against 41 are 150 times too
    /// large against the speeds the run has.
    /// The stepper's tolerance: `base` (its relative target and steering
    /// components) with the absolute weights of `error_scale`. The one place
    /// they are built, so that a restored run steps with the very same.
    pub(super) fn tolerance(&self, data: &State, base: Tolerance<N>) -> Tolerance<N> {
        Tolerance { abs: self.error_scale(data) * base.rel, ..base }
    }
    fn error_scale(&self, data: &State) -> State {
        let mut s = *data;
        for (i, v) in [(THETA, self.twist), (PHI2, self.deck_angle), (DTHETA, self.speed), (W2, self.speed)] {
            s[i] = data[i].min(v.max(REACHED_FLOOR * data[i]));
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_scale_follows_what_was_reached_between_the_floor_and_the_data() {
        let data = SVector::<f64, N>::from([8.0, 8.0, 40.0, 100.0, 0.0, 0.0, 0.0, 0.0]);
        let mut y = State::zeros();
        (y[THETA], y[PHI2], y[DTHETA], y[W2]) = (3.0, -0.001, -0.2, 0.1);
        let mut r = Reached::of(&y, &data);
        // The speed is the largest of the twist rate, w2 and w1 = w2 + dtheta.
        assert_eq!((r.twist, r.deck_angle, r.speed), (3.0, 0.001, 0.2));
        let s = r.error_scale(&data);
        assert_eq!([s[THETA], s[PHI2], s[DTHETA], s[W2]], [3.0, 8.0 * REACHED_FLOOR, 0.2, 0.2]);
        assert_eq!(s[4], 0.0, "the work integrals do not steer the error");
        // Within what was reached nothing changes; beyond the data, the data's scale.
        (y[THETA], y[DTHETA], y[W2]) = (-3.0, 0.0, -0.2);
        assert!(!r.include(&y));
        (y[THETA], y[DTHETA], y[W2]) = (20.0, 5.0, 30.0);
        assert!(r.include(&y));
        assert_eq!(r.speed, 35.0, "w1 = w2 + dtheta");
        let s = r.error_scale(&data);
        assert_eq!([s[THETA], s[DTHETA], s[W2]], [8.0, 35.0, 35.0]);
        // Kept at most at the data's scale (the larger speed's for the speed):
        // beyond it, growth changes nothing and is not reported.
        assert_eq!(r.twist, 8.0);
        (y[THETA], y[W2]) = (50.0, 500.0);
        assert!(r.include(&y));
        assert_eq!(r.speed, 100.0);
        (y[THETA], y[W2]) = (60.0, 600.0);
        assert!(!r.include(&y));
    }
}
