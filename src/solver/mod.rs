//! The integrator: an embedded explicit Runge-Kutta pair with step-size
//! control and dense output, plus root finding on that dense output.
//! It knows nothing of bridges: the model comes in through [`OdeSystem`].

mod common;
pub mod dop853;
pub mod dopri5;
pub mod roots;

pub use dop853::{Dense853, Dop853};
pub use dopri5::{DenseStep, Dopri5, StepError};
pub use nalgebra::SVector;

/// One accepted step's continuous output, whichever pair produced it, so that
/// event location and peak search can be written once. Plain data.
pub trait DenseOutput<const N: usize>: Copy {
    fn t0(&self) -> f64;
    fn t1(&self) -> f64;
    /// The interpolant at `t` (meant for t in [t0, t1]).
    fn eval(&self, t: f64) -> SVector<f64, N>;
    /// One component at `t` without building the vector; NaN for i >= N.
    fn eval_component(&self, i: usize, t: f64) -> f64;
    /// d/dt of one component of the interpolant; NaN for i >= N.
    fn eval_derivative_component(&self, i: usize, t: f64) -> f64;
}

/// The common shape of the steppers, for code (and tests) that should not
/// care which pair runs. The pub fields of each stepper stay the primary API;
/// this only names what both have.
pub trait Stepper<const N: usize>: Copy {
    type Dense: DenseOutput<N>;
    /// See [`Dopri5::restart`].
    fn restart(
        tol: Tolerance<N>,
        sys: &impl OdeSystem<N>,
        t: f64,
        y: SVector<f64, N>,
        h_max: f64,
        h_hint: Option<f64>,
        stats: Stats,
    ) -> Self;
    /// A stepper at `(t, y)` that has not started: no derivative evaluated
    /// yet, so it costs nothing; `restart` it before the first `step` (a
    /// `step` on it fails with `StepSizeUnderflow`).
    fn unstarted(tol: Tolerance<N>, t: f64, y: SVector<f64, N>, h_max: f64) -> Self;
    /// See [`Dopri5::step`].
    fn step(&mut self, sys: &impl OdeSystem<N>) -> Result<Self::Dense, StepError>;
    fn t(&self) -> f64;
    fn y(&self) -> SVector<f64, N>;
    /// The next trial step.
    fn h(&self) -> f64;
    /// Override the next trial step (e.g. to land on a communication point).
    fn set_h(&mut self, h: f64);
    fn stats(&self) -> Stats;
}

macro_rules! impl_dense_and_stepper {
    ($dense:ident, $stepper:ident) => {
        impl<const N: usize> DenseOutput<N> for $dense<N> {
            #[inline]
            fn t0(&self) -> f64 {
                self.t0
            }
            #[inline]
            fn t1(&self) -> f64 {
                $dense::t1(self)
            }
            #[inline]
            fn eval(&self, t: f64) -> SVector<f64, N> {
                $dense::eval(self, t)
            }
            #[inline]
            fn eval_component(&self, i: usize, t: f64) -> f64 {
                $dense::eval_component(self, i, t)
            }
            #[inline]
            fn eval_derivative_component(&self, i: usize, t: f64) -> f64 {
                $dense::eval_derivative_component(self, i, t)
            }
        }

        impl<const N: usize> Stepper<N> for $stepper<N> {
            type Dense = $dense<N>;
            #[inline]
            fn restart(
                tol: Tolerance<N>,
                sys: &impl OdeSystem<N>,
                t: f64,
                y: SVector<f64, N>,
                h_max: f64,
                h_hint: Option<f64>,
                stats: Stats,
            ) -> Self {
                $stepper::restart(tol, sys, t, y, h_max, h_hint, stats)
            }
            fn unstarted(tol: Tolerance<N>, t: f64, y: SVector<f64, N>, h_max: f64) -> Self {
                $stepper {
                    tol,
                    t,
                    y,
                    f: SVector::<f64, N>::zeros(),
                    h: f64::NAN,
                    h_max: common::sanitize_h_max(h_max),
                    err_old: common::ERR_OLD_FLOOR,
                    last_rejected: false,
                    stats: Stats::default(),
                }
            }
            #[inline]
            fn step(&mut self, sys: &impl OdeSystem<N>) -> Result<Self::Dense, StepError> {
                $stepper::step(self, sys)
            }
            #[inline]
            fn t(&self) -> f64 {
                self.t
            }
            #[inline]
            fn y(&self) -> SVector<f64, N> {
                self.y
            }
            #[inline]
            fn h(&self) -> f64 {
                self.h
            }
            #[inline]
            fn set_h(&mut self, h: f64) {
                self.h = h;
            }
            #[inline]
            fn stats(&self) -> Stats {
                self.stats
            }
        }
    };
}

impl_dense_and_stepper!(DenseStep, Dopri5);
impl_dense_and_stepper!(Dense853, Dop853);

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

#[cfg(test)]
mod tests {
    use super::*;

    struct Decay;
    impl OdeSystem<1> for Decay {
        fn rhs(&self, _t: f64, y: &SVector<f64, 1>) -> SVector<f64, 1> {
            -y
        }
    }

    fn unstarted_is_free_and_refuses_to_step<S: Stepper<1>>() {
        let tol = Tolerance { rel: 1e-8, abs: SVector::<f64, 1>::repeat(1e-8), in_norm: [true] };
        let y = SVector::<f64, 1>::new(1.0);
        let mut s = S::unstarted(tol, 0.0, y, 0.5);
        assert_eq!(s.stats(), Stats::default());
        assert!(matches!(s.step(&Decay), Err(StepError::StepSizeUnderflow { .. })));
        assert_eq!((s.t(), s.y()), (0.0, y), "a refused step leaves the state");
        let mut s = S::restart(tol, &Decay, s.t(), s.y(), 0.5, None, s.stats());
        let d = s.step(&Decay).expect("started");
        assert!(d.t1() > 0.0 && s.h() <= 0.5);
    }

    #[test]
    fn unstarted_steppers_cost_nothing_and_cannot_step() {
        unstarted_is_free_and_refuses_to_step::<Dopri5<1>>();
        unstarted_is_free_and_refuses_to_step::<Dop853<1>>();
    }
}
