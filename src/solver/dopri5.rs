//! Dormand-Prince 5(4) with Hairer's PI step-size control and 4th-order
//! continuous output (DOPRI5, Hairer, Norsett & Wanner, Solving ODE I, II.5).

use super::{OdeSystem, Stats, Tolerance};
use nalgebra::SVector;

/// One accepted step with its dense output on `[t0, t0 + h]`. Plain data.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DenseStep<const N: usize> {
    pub t0: f64,
    pub h: f64,
    /// Hairer's `rcont` vectors: y(t0 + th h) = r0 + th (r1 + (1-th)(r2 + th (r3 + (1-th) r4))).
    pub r: [SVector<f64, N>; 5],
}

impl<const N: usize> DenseStep<N> {
    pub fn t1(&self) -> f64 {
        self.t0 + self.h
    }
    /// The interpolant at `t` (meant for t in [t0, t1]).
    pub fn eval(&self, t: f64) -> SVector<f64, N> {
        todo!("helper: solver")
    }
    /// One component of the interpolant at `t`, without building the vector.
    pub fn eval_component(&self, i: usize, t: f64) -> f64 {
        todo!("helper: solver")
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum StepError {
    /// The controller asked for a step below the rounding level of t.
    StepSizeUnderflow { t: f64, h: f64 },
    /// The right-hand side returned NaN or infinity.
    NonFinite { t: f64 },
}

/// The stepper's whole state: plain data, so a snapshot is a copy.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Dopri5<const N: usize> {
    pub tol: Tolerance<N>,
    pub t: f64,
    pub y: SVector<f64, N>,
    /// f(t, y), reused as the first stage of the next step (FSAL).
    pub f: SVector<f64, N>,
    /// The step size the controller proposes next.
    pub h: f64,
    /// Upper bound on |h|.
    pub h_max: f64,
    /// Previous accepted error norm (the I part of the PI controller).
    pub err_old: f64,
    /// A step was rejected just before: do not grow h.
    pub last_rejected: bool,
    pub stats: Stats,
}

impl<const N: usize> Dopri5<N> {
    /// (Re)start at `(t, y)`: fresh f, PI memory cleared. With `h_hint` the first
    /// trial step is min(h_hint, h_max); without, Hairer's initial step guess.
    pub fn restart(
        tol: Tolerance<N>,
        sys: &impl OdeSystem<N>,
        t: f64,
        y: SVector<f64, N>,
        h_max: f64,
        h_hint: Option<f64>,
        stats: Stats,
    ) -> Self {
        todo!("helper: solver")
    }
    /// Advance by one accepted step (rejected trials retried inside); returns it.
    pub fn step(&mut self, sys: &impl OdeSystem<N>) -> Result<DenseStep<N>, StepError> {
        todo!("helper: solver")
    }
}
