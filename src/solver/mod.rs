//! The integrator: an embedded explicit Runge-Kutta pair with step-size
//! control and dense output, plus root finding on that dense output.
//! It knows nothing of bridges: the model comes in through [`OdeSystem`].

mod common;
pub mod dopri5;
pub mod roots;

pub use dopri5::{DenseStep, Dopri5, StepError};
pub use nalgebra::SVector;

/// A smooth right-hand side `y' = f(t, y)` (one mode of a hybrid model).
pub trait OdeSystem<const N: usize> {
    fn rhs(&self, t: f64, y: &SVector<f64, N>) -> SVector<f64, N>;
}

/// Error weights: component i is scaled by `abs[i] + rel * max(|y_i|, |y_new_i|)`;
/// components with `in_norm[i] == false` (quadratures) do not steer the step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tolerance<const N: usize> {
    pub rel: f64,
    pub abs: SVector<f64, N>,
    pub in_norm: [bool; N],
}

/// Work counters, for benchmarks and step budgets.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Stats {
    pub rhs_evals: u64,
    pub accepted: u64,
    pub rejected: u64,
}
