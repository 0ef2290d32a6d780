//! Derived quantities and the design-code rules (MODEL.md §1 and §5, paper
//! Table 2): pure functions of the parameters, for comparison with the
//! simulated peaks. All results are magnitudes [N.m] like the paper's |Fk.max|.

use crate::model::params::Parameters;

/// NEN 6786's dynamic amplification factor.
pub const PHI_A: f64 = 1.9;

/// Calculated parameters of the FMU.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Derived {
    /// J2 / (J1 + J2).
    pub epsilon: f64,
    /// Exact 2-DOF natural frequency sqrt(k/J1 + k/J2) [rad/s].
    pub omega: f64,
    /// Exact 2-DOF modal damping ratio (c/J1 + c/J2) / (2 omega).
    pub zeta: f64,
    /// Code convention (J1 -> infinity): sqrt(k/J2) [rad/s].
    pub rule_omega: f64,
    /// Code convention: c / (2 sqrt(k J2)).
    pub rule_zeta: f64,
    /// Phi_zeta = 1 + exp(-pi rule_zeta) (Eq. 78).
    pub phi_zeta: f64,
    /// Synchronous speed wn / (1 - sn) [rad/s].
    pub w_sync: f64,
}

pub fn derived(p: &Parameters) -> Derived {
    todo!("helper: laws")
}

/// Phi_zeta(zeta) = 1 + exp(-pi zeta) (Eq. 78).
pub fn phi_zeta(zeta: f64) -> f64 {
    todo!("helper: laws")
}

/// The NEN 6786 rule for `p.load_case` (Table 2, left column) [N.m].
pub fn nen(p: &Parameters) -> f64 {
    todo!("helper: laws")
}

/// The damped-model rule for `p.load_case` (Table 2, middle column) [N.m].
pub fn damped(p: &Parameters) -> f64 {
    todo!("helper: laws")
}
