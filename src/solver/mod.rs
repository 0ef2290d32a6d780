//! The integrator: embedded pairs with one shared step-size control and
//! dense output (explicit DOPRI5 and DOP853, linearly implicit RODAS4 for
//! stiff stretches, and the switch between them), plus root finding on that
//! dense output. It knows nothing of bridges: the model comes in through
//! [`OdeSystem`]. This file holds the types all of them share.

mod common;
pub mod control;
pub mod dop853;
pub mod dopri5;
#[cfg(test)]
mod fixtures;
pub mod rodas;
pub mod roots;
pub mod switching;

pub use control::StepControl;
pub use dop853::{Dense853, Dop853};
pub use dopri5::{DenseStep, Dopri5};
pub use nalgebra::{SMatrix, SVector};
pub use rodas::{DenseRodas, Rodas4};
pub use switching::{Switching, SwitchingDense};

/// Why a stepper could not take its step (its state is left as it was).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum StepError {
    /// The controller asked for a step below the rounding level of t.
    StepSizeUnderflow { t: f64, h: f64 },
    /// The right-hand side returned NaN or infinity.
    NonFinite { t: f64 },
}

impl core::fmt::Display for StepError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            StepError::StepSizeUnderflow { t, h } => {
                write!(f, "step size underflow at t = {t} (h = {h})")
            }
            StepError::NonFinite { t } => {
                write!(f, "right-hand side not finite in the step from t = {t}")
            }
        }
    }
}

impl std::error::Error for StepError {}

/// Where a stepper writes its snapshot: a sequence of f64 words (flags and
/// counts as exact small values). The byte format is the caller's.
pub trait WordSink {
    fn put(&mut self, x: f64);
    fn put_flag(&mut self, b: bool) {
        self.put(if b { 1.0 } else { 0.0 })
    }
    fn put_all(&mut self, xs: &[f64]) {
        xs.iter().for_each(|&x| self.put(x))
    }
}

/// Where a stepper reads its snapshot back; every refusal names the item.
pub trait WordSource {
    /// The next word, or an error once the data ends.
    fn next(&mut self) -> Result<f64, &'static str>;
    fn finite(&mut self, what: &'static str) -> Result<f64, &'static str> {
        let x = self.next()?;
        if x.is_finite() { Ok(x) } else { Err(what) }
    }
    fn flag(&mut self, what: &'static str) -> Result<bool, &'static str> {
        match self.next()? {
            x if x == 0.0 => Ok(false),
            x if x == 1.0 => Ok(true),
            _ => Err(what),
        }
    }
    fn count(&mut self, max: f64, what: &'static str) -> Result<u64, &'static str> {
        let x = self.next()?;
        if x >= 0.0 && x <= max && x.fract() == 0.0 { Ok(x as u64) } else { Err(what) }
    }
    fn fill(&mut self, out: &mut [f64], what: &'static str) -> Result<(), &'static str> {
        for x in out.iter_mut() {
            *x = self.finite(what)?;
        }
        Ok(())
    }
}

/// A stepper or a dense output that writes and reads its own snapshot
/// words, so that no caller touches its fields. `restore` reads into a
/// value of the same kind (same tolerance and bound) and leaves it as it
/// was on error.
pub trait Persist: Sized {
    fn save(&self, w: &mut dyn WordSink);
    fn restore(&mut self, r: &mut dyn WordSource) -> Result<(), &'static str>;
}

/// One accepted step's continuous output, whichever pair produced it, so that
/// event location and peak search can be written once. Plain data.
pub trait DenseOutput<const N: usize>: Copy + Default {
    fn t0(&self) -> f64;
    fn t1(&self) -> f64;
    /// The interpolant at `t` (meant for t in [t0, t1]).
    fn eval(&self, t: f64) -> SVector<f64, N>;
    /// One component at `t` without building the vector; NaN for i >= N.
    fn eval_component(&self, i: usize, t: f64) -> f64;
    /// d/dt of one component of the interpolant; NaN for i >= N.
    fn eval_derivative_component(&self, i: usize, t: f64) -> f64;
    /// Bounds that the combination `sum w y[i]` of `(i, w)` keeps over the
    /// whole step (an enclosure, not the exact range).
    fn range_of(&self, combination: &[(usize, f64)]) -> (f64, f64);
    /// Run `v` on the interpolant itself: a wrapper over several kinds
    /// (the switching stepper's) chooses once, and `v`'s many evaluations
    /// are compiled for that kind, not dispatched one by one.
    #[inline]
    fn visit<V: DenseVisitor<N>>(&self, v: V) -> V::Out {
        v.visit(self)
    }
}

/// Work on a step's interpolant, compiled per kind of interpolant (see
/// [`DenseOutput::visit`]).
pub trait DenseVisitor<const N: usize> {
    type Out;
    fn visit<D: DenseOutput<N>>(self, dense: &D) -> Self::Out;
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
    /// See [`Dopri5::step_into`]; this returns the step.
    fn step(&mut self, sys: &impl OdeSystem<N>) -> Result<Self::Dense, StepError> {
        let mut out = Self::Dense::default();
        self.step_into(sys, &mut out)?;
        Ok(out)
    }
    /// One accepted step written into `out`, which may hold an earlier one:
    /// the interpolant is several hundred bytes, and returning it by value
    /// cost a copy per step and per wrapper (most of the switching
    /// stepper's overhead in the plain case). On error the stepper is left
    /// as it was and `out` holds no valid step. See [`Dopri5::step_into`].
    fn step_into(&mut self, sys: &impl OdeSystem<N>, out: &mut Self::Dense) -> Result<(), StepError>;
    fn t(&self) -> f64;
    fn y(&self) -> SVector<f64, N>;
    /// The next trial step.
    fn h(&self) -> f64;
    /// Override the next trial step (e.g. to land on a communication point).
    fn set_h(&mut self, h: f64);
    /// The error weights from the next step on (a caller that learns the
    /// magnitudes of its solution as it goes narrows them).
    fn set_tolerance(&mut self, tol: Tolerance<N>);
    fn stats(&self) -> Stats;
    /// The pair that takes the next step ("DOPRI5", "DOP853", "RODAS4").
    fn method(&self) -> &'static str;
}

/// An explicit pair that watches for stiffness and can hand over to RODAS4.
pub trait ExplicitPair<const N: usize>: Stepper<N> + Persist {
    /// Its order, recorded in snapshots (5 or 8).
    const ORDER: u8;
    /// |h lambda| from which it hands over to RODAS4.
    const HAND_OVER_AT: f64;
    /// |h lambda| where its stability region ends on the negative real axis.
    const STABILITY_BOUND: f64;
    fn control(&self) -> &StepControl;
    fn tol(&self) -> &Tolerance<N>;
    /// f(t, y) at the current point.
    fn f(&self) -> SVector<f64, N>;
}

/// What the three pairs share in shape: the dense output's end, its value,
/// one component and its slope (nested form with `$k` vectors), restart and
/// unstarted (first-guess order `$order`, extra fields as given), the counted
/// rhs call, and the trait impls over them. A macro, not a generic: the
/// inherent methods stay callable without the traits in scope.
macro_rules! impl_dense_and_stepper {
    ($dense:ident, $k:literal, $stepper:ident, $name:expr, $order:literal $(, $field:ident: $value:expr)*) => {
        impl<const N: usize> $dense<N> {
            #[inline]
            pub fn t1(&self) -> f64 {
                self.t0 + self.h
            }
            /// The interpolant at `t` (meant for t in [t0, t1]).
            #[inline]
            pub fn eval(&self, t: f64) -> SVector<f64, N> {
                common::nested_eval_vector(&self.r, (t - self.t0) / self.h)
            }
            /// One component of the interpolant at `t`, without building the
            /// vector. An out-of-range `i` gives NaN rather than a panic.
            #[inline]
            pub fn eval_component(&self, i: usize, t: f64) -> f64 {
                if i >= N {
                    return f64::NAN;
                }
                common::nested_eval::<$k>(|k| self.r[k][i], (t - self.t0) / self.h)
            }
            /// d/dt of component `i` of the interpolant: lets a peak search
            /// bracket the zero of the slope without extra rhs calls (expect
            /// about one order less than `eval`). NaN for i >= N.
            #[inline]
            pub fn eval_derivative_component(&self, i: usize, t: f64) -> f64 {
                if i >= N {
                    return f64::NAN;
                }
                common::nested_deriv::<$k>(|k| self.r[k][i], (t - self.t0) / self.h) / self.h
            }
        }

        impl<const N: usize> $stepper<N> {
            /// (Re)start at `(t, y)`: fresh f, controller memory cleared. With
            /// `h_hint` the first trial step is min(h_hint, h_max); without,
            /// Hairer's initial step guess for the pair's order.
            ///
            /// A hint that is zero or not finite counts as no hint; an `h_max`
            /// that is not positive (or NaN) counts as no bound. A negative
            /// hint integrates backwards. A non-finite f(t, y) is not an error
            /// here: the next `step` reports it as `NonFinite`.
            pub fn restart(
                tol: Tolerance<N>,
                sys: &impl OdeSystem<N>,
                t: f64,
                y: SVector<f64, N>,
                h_max: f64,
                h_hint: Option<f64>,
                stats: Stats,
            ) -> Self {
                let (ctl, f) = StepControl::start(sys, &tol, t, &y, h_max, h_hint, $order, stats);
                Self { tol, t, y, f, ctl $(, $field: $value)* }
            }

            /// Not started: see [`Stepper::unstarted`].
            pub fn unstarted(tol: Tolerance<N>, t: f64, y: SVector<f64, N>, h_max: f64) -> Self {
                Self { tol, t, y, f: SVector::<f64, N>::zeros(), ctl: StepControl::unstarted(h_max) $(, $field: $value)* }
            }

            /// [`Self::step_into`] a fresh interpolant, returned.
            pub fn step(&mut self, sys: &impl OdeSystem<N>) -> Result<$dense<N>, StepError> {
                let mut out = $dense::default();
                self.step_into(sys, &mut out)?;
                Ok(out)
            }

            /// One rhs call, counted, with the finiteness check every stage needs.
            #[inline(always)]
            fn rhs(&mut self, sys: &impl OdeSystem<N>, t: f64, y: &SVector<f64, N>) -> Result<SVector<f64, N>, StepError> {
                common::checked_rhs(sys, &mut self.ctl.stats, t, y, self.t)
            }
        }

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
            #[inline]
            fn range_of(&self, combination: &[(usize, f64)]) -> (f64, f64) {
                common::combination_range(&self.r, combination)
            }
        }

        /// An empty step to read a snapshot into.
        impl<const N: usize> Default for $dense<N> {
            fn default() -> Self {
                $dense { t0: 0.0, h: 0.0, r: core::array::from_fn(|_| SVector::<f64, N>::zeros()) }
            }
        }

        impl<const N: usize> Persist for $dense<N> {
            fn save(&self, w: &mut dyn WordSink) {
                w.put(self.t0);
                w.put(self.h);
                self.r.iter().for_each(|r| w.put_all(r.as_slice()));
            }
            fn restore(&mut self, r: &mut dyn WordSource) -> Result<(), &'static str> {
                let mut d = *self;
                d.t0 = r.finite("step start")?;
                d.h = r.finite("step size")?;
                for v in d.r.iter_mut() {
                    r.fill(v.as_mut_slice(), "dense output")?;
                }
                *self = d;
                Ok(())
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
                $stepper::unstarted(tol, t, y, h_max)
            }
            #[inline]
            fn step_into(&mut self, sys: &impl OdeSystem<N>, out: &mut Self::Dense) -> Result<(), StepError> {
                $stepper::step_into(self, sys, out)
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
                self.ctl.h
            }
            #[inline]
            fn set_h(&mut self, h: f64) {
                self.ctl.h = h;
            }
            #[inline]
            fn set_tolerance(&mut self, tol: Tolerance<N>) {
                self.tol = tol;
            }
            #[inline]
            fn stats(&self) -> Stats {
                self.ctl.stats
            }
            fn method(&self) -> &'static str {
                $name
            }
        }

        /// t, y, f and the controller; the tolerance and `h_max` are the run's.
        impl<const N: usize> Persist for $stepper<N> {
            fn save(&self, w: &mut dyn WordSink) {
                w.put(self.t);
                w.put_all(self.y.as_slice());
                w.put_all(self.f.as_slice());
                self.ctl.save(w);
            }
            fn restore(&mut self, r: &mut dyn WordSource) -> Result<(), &'static str> {
                let mut s = *self;
                s.t = r.finite("stepper time")?;
                r.fill(s.y.as_mut_slice(), "stepper state")?;
                r.fill(s.f.as_mut_slice(), "stepper derivative")?;
                s.ctl.restore(r)?;
                *self = s;
                Ok(())
            }
        }
    };
}

macro_rules! impl_explicit {
    ($stepper:ident, $order:expr) => {
        impl<const N: usize> ExplicitPair<N> for $stepper<N> {
            const ORDER: u8 = $order;
            const HAND_OVER_AT: f64 = $stepper::<N>::HAND_OVER_AT;
            const STABILITY_BOUND: f64 = $stepper::<N>::STABILITY_BOUND;
            fn control(&self) -> &StepControl {
                &self.ctl
            }
            fn tol(&self) -> &Tolerance<N> {
                &self.tol
            }
            fn f(&self) -> SVector<f64, N> {
                self.f
            }
        }
    };
}

impl_dense_and_stepper!(DenseStep, 5, Dopri5, "DOPRI5", 5);
impl_dense_and_stepper!(Dense853, 8, Dop853, "DOP853", 8);
impl_dense_and_stepper!(DenseRodas, 4, Rodas4, "RODAS4", 4, h_explicit: f64::INFINITY);
impl_explicit!(Dopri5, 5);
impl_explicit!(Dop853, 8);

/// A smooth right-hand side `y' = f(t, y)` (one mode of a hybrid model).
/// The implicit pair also needs its derivatives; a system with closed forms
/// gives them, the others get forward differences (N + 1 extra rhs calls
/// per step, not counted in `Stats`).
pub trait OdeSystem<const N: usize> {
    /// The right-hand side reads only the first `STATES_READ` components of
    /// `y`; the others are quadratures (integrals along the solution, such
    /// as the powertrain's work integrals), which no stage reads back. The
    /// pairs then form only these components of their intermediate stages:
    /// each quadrature still gets its full solution and dense output. The
    /// steering components (`Tolerance::in_norm`) must be among them.
    const STATES_READ: usize = N;
    fn rhs(&self, t: f64, y: &SVector<f64, N>) -> SVector<f64, N>;
    /// df/dy at `(t, y)`, with `f = f(t, y)` given.
    fn jacobian(&self, t: f64, y: &SVector<f64, N>, f: &SVector<f64, N>) -> SMatrix<f64, N, N> {
        let mut jac = SMatrix::<f64, N, N>::zeros();
        for j in 0..N {
            // Hairer's increment: sqrt(eps * max(1e-5, |y_j|)).
            let delta = (f64::EPSILON * y[j].abs().max(1e-5)).sqrt();
            let mut yj = *y;
            yj[j] += delta;
            let col = (self.rhs(t, &yj) - f) / delta;
            jac.set_column(j, &col);
        }
        jac
    }
    /// The diagonal of df/dy (DOP853 asks it to judge its error estimate);
    /// by default that of `jacobian`.
    fn jacobian_diagonal(&self, t: f64, y: &SVector<f64, N>, f: &SVector<f64, N>) -> SVector<f64, N> {
        self.jacobian(t, y, f).diagonal()
    }
    /// The fastest own rate of a steering component, `max |J_ii|` over
    /// `tol.in_norm` (see `common::own_rate`); by default from
    /// `jacobian_diagonal`. The pairs ask it on many steps: a system that
    /// knows which entries of its diagonal can be nonzero says it cheaper.
    fn own_rate(&self, tol: &Tolerance<N>, t: f64, y: &SVector<f64, N>, f: &SVector<f64, N>) -> f64 {
        common::own_rate(tol, &self.jacobian_diagonal(t, y, f))
    }
    /// An upper bound on `own_rate` at every state of the system (one
    /// mode), asked at each (re)start; infinite by default. Where a step
    /// times it stays below a pair's limit, the pair does not ask the rate.
    fn own_rate_bound(&self) -> f64 {
        f64::INFINITY
    }
    /// The spectral radius of the Jacobian where it is the same at every
    /// state of the system (one linear mode), asked at each (re)start; None
    /// where it varies, by default. Where a step times it is small, DOP853
    /// keeps its blended error estimate whatever the estimate of h lambda
    /// from its stages says (see `dop853`).
    fn spectral_radius(&self) -> Option<f64> {
        None
    }
    /// How far in time the solution from `y` (slope `f`) stays analytic, as
    /// far as the system knows it (a law's complex poles); infinite by
    /// default. The explicit pairs hold their steps to a fraction of it
    /// (`control::WITHIN_REACH`): beyond the reach of the solution's Taylor
    /// series their error estimates say nothing, and accepted steps whose
    /// error was far above them.
    fn analytic_reach(&self, _y: &SVector<f64, N>, _f: &SVector<f64, N>) -> f64 {
        f64::INFINITY
    }
    /// Whether `analytic_reach` can be finite anywhere in the current
    /// system (one mode), asked at each (re)start: where it cannot, the
    /// pairs do not ask it on every step. False by default.
    fn has_analytic_reach(&self) -> bool {
        false
    }
    /// Put `y` back on what the system holds exactly fixed (the implicit
    /// pair calls it on every new point); by default nothing.
    fn project(&self, _y: &mut SVector<f64, N>) {}
    /// df/dt at `(t, y)` (zero for an autonomous system).
    fn time_derivative(&self, t: f64, y: &SVector<f64, N>, f: &SVector<f64, N>) -> SVector<f64, N> {
        let delta = (f64::EPSILON * t.abs().max(1e-5)).sqrt();
        (self.rhs(t + delta, y) - f) / delta
    }
}

/// Error weights: component i is scaled by `abs[i] + rel * max(|y_i|, |y_new_i|)`;
/// components with `in_norm[i] == false` (quadratures) do not steer the step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tolerance<const N: usize> {
    pub rel: f64,
    pub abs: SVector<f64, N>,
    pub in_norm: [bool; N],
}

impl<const N: usize> Tolerance<N> {
    /// The error weights at one point `y`: `abs[i] + rel * |y_i|`.
    pub fn weights_at(&self, y: &SVector<f64, N>) -> SVector<f64, N> {
        self.abs + y.abs() * self.rel
    }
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
    use super::fixtures::Decay;
    use super::*;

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

    /// Every value of the interpolant inside a step lies within `range_of`,
    /// and the bound is not much wider than the values' own spread (an event
    /// locator that trusts it skips only switches that cannot cross).
    fn range_encloses_the_interpolant<S: Stepper<2>>(rel: f64) {
        use super::fixtures::{integrate, osc_exact, tol, Oscillator};
        let sys = Oscillator { w: 2.0 * std::f64::consts::PI };
        let mut s = S::restart(tol(rel, rel), &sys, 0.0, osc_exact(sys.w, 0.0), f64::INFINITY, None, Stats::default());
        let (mut steps, method) = (0, s.method());
        integrate(&mut s, &sys, 3.0, |d| {
            for c in [&[(0, 1.0)][..], &[(1, 1.0)], &[(0, 0.7), (1, -0.13)]] {
                let (lo, hi) = d.range_of(c);
                let (mut min, mut max) = (f64::INFINITY, f64::NEG_INFINITY);
                for j in 0..=400 {
                    let t = d.t0() + (d.t1() - d.t0()) * (j as f64 / 400.0);
                    let y = d.eval(t);
                    let v: f64 = c.iter().map(|&(i, w)| w * y[i]).sum();
                    (min, max) = (min.min(v), max.max(v));
                }
                assert!(lo <= min && max <= hi, "{}: [{min}, {max}] outside [{lo}, {hi}] at t = {}", method, d.t0());
                let scale = c.iter().map(|&(i, w)| (w * d.eval(d.t0())[i]).abs()).sum::<f64>().max(1.0);
                assert!(hi - lo <= 5.0 * (max - min) + 1e-3 * scale, "{method}: [{lo}, {hi}] for [{min}, {max}]");
            }
            steps += 1;
        });
        assert!(steps > 10, "{}: {steps} steps", s.method());
    }

    #[test]
    fn range_of_encloses_every_pairs_interpolant() {
        range_encloses_the_interpolant::<Dopri5<2>>(1e-6);
        range_encloses_the_interpolant::<Dop853<2>>(1e-9);
        range_encloses_the_interpolant::<Rodas4<2>>(1e-5);
    }

    #[test]
    fn unstarted_steppers_cost_nothing_and_cannot_step() {
        unstarted_is_free_and_refuses_to_step::<Dopri5<1>>();
        unstarted_is_free_and_refuses_to_step::<Dop853<1>>();
        unstarted_is_free_and_refuses_to_step::<Rodas4<1>>();
        unstarted_is_free_and_refuses_to_step::<Switching<Dopri5<1>, 1>>();
    }
}
