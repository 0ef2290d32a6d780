//! Drive torque laws `Md(w1)` (MODEL.md §3): squirrel-cage and slip-ring
//! induction motors. The constant and external drives need no code here.
//!
//! The hybrid model integrates each smooth piece of a law on its own
//! (a "branch"), so that no Runge-Kutta step straddles a kink or a jump:
//! `branch_at` says which piece holds at a speed, `torque_in` evaluates that
//! piece's formula (also a little outside its interval, as the stepper's
//! stages need), and `branch_bounds` gives the per-unit speeds where it ends.

use super::params::{MotorData, ParamError};

/// The rational torque-slip law `Md(s) = b s / (s^2 + a1 s + a0)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SquirrelCage {
    pub a0: f64,
    pub a1: f64,
    pub b: f64,
}

impl SquirrelCage {
    /// Coefficients from manufacturer data; refuses data whose curve has a pole
    /// (`motor data inconsistent: |a1| = 0.93 >= 2 sb = 0.80, the torque-slip curve has a pole`).
    pub fn from_data(m: &MotorData) -> Result<Self, ParamError> {
        todo!("helper: laws")
    }
    /// Torque at slip `s` [N.m]; valid for every s (s < 0: generator region).
    pub fn torque(&self, s: f64) -> f64 {
        todo!("helper: laws")
    }
}

/// The unit triangle wave: tri(0) = 0, tri(1) = 1, tri(2) = 0.
pub fn tri(x: f64) -> f64 {
    todo!("helper: laws")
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
}

impl SlipRing {
    pub fn from_data(m: &MotorData) -> Result<Self, ParamError> {
        todo!("helper: laws")
    }
    /// The branch that holds at per-unit speed `u` (u = 1 - sb belongs to the saw-tooth).
    pub fn branch_at(&self, u: f64) -> SlipRingBranch {
        todo!("helper: laws")
    }
    /// That branch's formula at `u`, continued smoothly past its bounds.
    pub fn torque_in(&self, branch: SlipRingBranch, u: f64) -> f64 {
        todo!("helper: laws")
    }
    /// The law itself: `torque_in(branch_at(u), u)`.
    pub fn torque(&self, u: f64) -> f64 {
        self.torque_in(self.branch_at(u), u)
    }
    /// `(lower, upper)` per-unit speeds where the branch ends (infinite where it does not).
    pub fn branch_bounds(&self, branch: SlipRingBranch) -> (f64, f64) {
        todo!("helper: laws")
    }
    /// The neighbour entered when `u` leaves `branch` upward (or downward).
    pub fn next_branch(&self, branch: SlipRingBranch, upward: bool) -> SlipRingBranch {
        todo!("helper: laws")
    }
}
