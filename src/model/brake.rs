//! Emergency-brake sliding torque (MODEL.md §4): constant, or the arctan-
//! smoothed rectangular pulse of Eq. 95-97, clipped at zero and optionally
//! normalised to peak at `Mmax`. The stick-slip logic lives in the powertrain.

use super::params::{BrakeData, BrakeLaw};

/// The raw smoothed pulse `B(v) = (2/pi) atan(c1 v) - (2/pi) atan(c2 (v - wn)) - 1`.
pub fn pulse(c1: f64, c2: f64, wn: f64, v: f64) -> f64 {
    todo!("helper: laws")
}

/// `max B(v)` over `[0, wn]`, in closed form (dB/dv = 0 is a quadratic in v).
pub fn pulse_max(c1: f64, c2: f64, wn: f64) -> f64 {
    todo!("helper: laws")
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
}

impl BrakeCurve {
    pub fn new(b: &BrakeData, wn: f64) -> Self {
        todo!("helper: laws")
    }
    /// The smooth (unclipped) formula: `scale * B(v)` or `Mmax`; may be negative.
    pub fn unclipped(&self, v: f64) -> f64 {
        todo!("helper: laws")
    }
    /// The law: `max(0, unclipped(v))` [N.m], never negative.
    pub fn torque(&self, v: f64) -> f64 {
        self.unclipped(v).max(0.0)
    }
}
