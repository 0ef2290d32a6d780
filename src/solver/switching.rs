//! An explicit pair that hands over to RODAS4 where the problem turns stiff,
//! and takes over again where it no longer is. To its caller it is one
//! stepper with one kind of dense output, so that events, peaks and
//! snapshots are the same code on both paths.
//!
//! - To RODAS4: when the explicit pair's steps have been held back for a
//!   while, by stability (Hairer's h·lambda test) or by `h_max` although the
//!   controller wanted far longer steps (the solution has gone quiet). The
//!   implicit pair has no `h_max`: what it bounds, sampling an oscillation,
//!   has then died out, and the error control still sees any that comes back.
//! - Back: at every restart (an event or an input change: a new mode may
//!   not be stiff at all), or when three of RODAS4's steps in a row have
//!   been ones the explicit pair could take stably within its `h_max`.

use super::rodas::Rodas4;
use super::{DenseOutput, DenseRodas, ExplicitPair, OdeSystem, Persist, Stats, StepError, Stepper, Tolerance};
use super::{WordSink, WordSource};
use nalgebra::SVector;

/// RODAS4's steps in a row that an explicit pair could take (stably, within
/// its `h_max`) after which the explicit pair takes over again. Fewer than
/// the 15 held-back steps that hand over: RODAS4 starts from the explicit
/// pair's step and grows it up to 6x a step where the stretch is really
/// stiff or quiet, so its first step is the only one that may count; steps
/// that stay within `h_max` three times mean it gains nothing. (At 1e-10 the
/// squirrel-cage opening's quiet end went over to RODAS4, of order 4, for
/// 15 steps no longer than DOP853's; with 1 here the million-second run
/// went back and forth at every step.)
const BACK_AFTER: u16 = 3;

/// The switching stepper's whole state: plain data, so a snapshot is a copy.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Switching<E, const N: usize> {
    pub explicit: E,
    pub implicit: Rodas4<N>,
    /// RODAS4 takes the next step.
    pub on_implicit: bool,
}

/// One accepted step of whichever pair took it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SwitchingDense<D, const N: usize> {
    Explicit(D),
    Implicit(DenseRodas<N>),
}

macro_rules! either {
    ($d:expr, $x:ident => $body:expr) => {
        match $d {
            SwitchingDense::Explicit($x) => $body,
            SwitchingDense::Implicit($x) => $body,
        }
    };
}

impl<D: DenseOutput<N>, const N: usize> DenseOutput<N> for SwitchingDense<D, N> {
    #[inline]
    fn t0(&self) -> f64 {
        either!(self, d => d.t0())
    }
    #[inline]
    fn t1(&self) -> f64 {
        either!(self, d => DenseOutput::t1(d))
    }
    #[inline]
    fn eval(&self, t: f64) -> SVector<f64, N> {
        either!(self, d => DenseOutput::eval(d, t))
    }
    #[inline]
    fn eval_component(&self, i: usize, t: f64) -> f64 {
        either!(self, d => DenseOutput::eval_component(d, i, t))
    }
    #[inline]
    fn eval_derivative_component(&self, i: usize, t: f64) -> f64 {
        either!(self, d => DenseOutput::eval_derivative_component(d, i, t))
    }
    #[inline]
    fn range_of(&self, combination: &[(usize, f64)]) -> (f64, f64) {
        either!(self, d => DenseOutput::range_of(d, combination))
    }
    #[inline]
    fn visit<V: super::DenseVisitor<N>>(&self, v: V) -> V::Out {
        either!(self, d => v.visit(d))
    }
}

/// An empty explicit step, to write a step or read a snapshot into.
impl<D: Default, const N: usize> Default for SwitchingDense<D, N> {
    fn default() -> Self {
        SwitchingDense::Explicit(D::default())
    }
}

/// A flag word for the pair, then that pair's own words.
impl<D: Persist + Copy + Default, const N: usize> Persist for SwitchingDense<D, N> {
    fn save(&self, w: &mut dyn WordSink) {
        w.put_flag(matches!(self, SwitchingDense::Implicit(_)));
        either!(self, d => d.save(w))
    }
    fn restore(&mut self, r: &mut dyn WordSource) -> Result<(), &'static str> {
        let implicit = r.flag("method of the step under way")?;
        *self = if implicit {
            let mut d = DenseRodas::default();
            d.restore(r)?;
            SwitchingDense::Implicit(d)
        } else {
            let mut d = D::default();
            d.restore(r)?;
            SwitchingDense::Explicit(d)
        };
        Ok(())
    }
}

impl<E: ExplicitPair<N>, const N: usize> Switching<E, N> {
    fn rodas_at(tol: Tolerance<N>, t: f64, y: SVector<f64, N>, h_explicit: f64) -> Rodas4<N> {
        let mut r = Rodas4::unstarted(tol, t, y, f64::INFINITY);
        r.h_explicit = h_explicit;
        r
    }
}

impl<E: ExplicitPair<N>, const N: usize> Stepper<N> for Switching<E, N>
where
    E::Dense: Persist,
{
    type Dense = SwitchingDense<E::Dense, N>;

    /// A restart follows an event or an input change: the new mode may be
    /// stiff or not, whatever the old one was. So the method is chosen
    /// afresh, by the new mode's Jacobian: RODAS4 if the first step of the
    /// explicit pair would lie beyond its stability bound (`h |J|`, an upper bound on h lambda, so
    /// that an oscillatory mode is not mistaken for a stiff one), else
    /// the explicit pair, which then watches for stiffness as always. (A
    /// stiff mode re-entered again and again, e.g. a brake pulse switching
    /// on and off at a slow speed, would otherwise pay the explicit pair's
    /// rejections and its 15 held steps at every entry.)
    fn restart(
        tol: Tolerance<N>,
        sys: &impl OdeSystem<N>,
        t: f64,
        y: SVector<f64, N>,
        h_max: f64,
        h_hint: Option<f64>,
        stats: Stats,
    ) -> Self {
        let explicit = E::restart(tol, sys, t, y, h_max, h_hint, stats);
        let h_explicit = explicit.control().h_max;
        let (h, f) = (explicit.h(), explicit.f());
        let stiff = super::common::h_norm(&tol, h, &sys.jacobian(t, &y, &f)) >= E::STABILITY_BOUND;
        if stiff && h.is_finite() {
            let implicit = Rodas4::take_over(tol, t, y, f, h, h_explicit, explicit.stats());
            Switching { explicit, implicit, on_implicit: true }
        } else {
            Switching { explicit, implicit: Self::rodas_at(tol, t, y, h_explicit), on_implicit: false }
        }
    }

    fn unstarted(tol: Tolerance<N>, t: f64, y: SVector<f64, N>, h_max: f64) -> Self {
        let explicit = E::unstarted(tol, t, y, h_max);
        let h_explicit = explicit.control().h_max;
        Switching { explicit, implicit: Self::rodas_at(tol, t, y, h_explicit), on_implicit: false }
    }

    fn step_into(&mut self, sys: &impl OdeSystem<N>, out: &mut Self::Dense) -> Result<(), StepError> {
        if self.on_implicit {
            let mut d = DenseRodas::default();
            self.implicit.step_into(sys, &mut d)?;
            *out = SwitchingDense::Implicit(d);
            let r = &self.implicit;
            if r.ctl.watch.held >= BACK_AFTER {
                let h_max = self.explicit.control().h_max;
                self.explicit = E::restart(r.tol, sys, r.t, r.y, h_max, Some(r.ctl.h.abs().min(h_max).copysign(r.ctl.h)), r.ctl.stats);
                self.on_implicit = false;
            }
            return Ok(());
        }
        // In place when `out` held an explicit step already (every step but
        // the first after RODAS4's).
        if !matches!(out, SwitchingDense::Explicit(_)) {
            *out = SwitchingDense::Explicit(E::Dense::default());
        }
        if let SwitchingDense::Explicit(d) = out {
            self.explicit.step_into(sys, d)?;
        }
        let e = &self.explicit;
        if e.control().watch.held >= super::control::STIFF_AFTER {
            // The explicit pair's f(t, y) is RODAS4's first stage: no rhs call.
            let mut r = Rodas4::take_over(*e.tol(), e.t(), e.y(), e.f(), e.h(), e.control().h_max, e.stats());
            // Its own watch starts afresh: it counts steps an explicit pair could take.
            r.ctl.watch = Default::default();
            self.implicit = r;
            self.on_implicit = true;
        }
        Ok(())
    }

    fn t(&self) -> f64 {
        if self.on_implicit { self.implicit.t } else { self.explicit.t() }
    }
    fn y(&self) -> SVector<f64, N> {
        if self.on_implicit { self.implicit.y } else { self.explicit.y() }
    }
    fn h(&self) -> f64 {
        if self.on_implicit { self.implicit.ctl.h } else { self.explicit.h() }
    }
    fn set_h(&mut self, h: f64) {
        if self.on_implicit {
            self.implicit.ctl.h = h;
        } else {
            self.explicit.set_h(h);
        }
    }
    fn set_tolerance(&mut self, tol: Tolerance<N>) {
        self.explicit.set_tolerance(tol);
        self.implicit.set_tolerance(tol);
    }
    fn stats(&self) -> Stats {
        if self.on_implicit { self.implicit.ctl.stats } else { self.explicit.stats() }
    }
    fn method(&self) -> &'static str {
        if self.on_implicit { self.implicit.method() } else { self.explicit.method() }
    }
}

/// The flag, then the pair in use (the other one is rebuilt when needed:
/// a hand-over starts it afresh from the active one).
impl<E: ExplicitPair<N>, const N: usize> Persist for Switching<E, N> {
    fn save(&self, w: &mut dyn WordSink) {
        w.put_flag(self.on_implicit);
        if self.on_implicit {
            self.implicit.save(w)
        } else {
            self.explicit.save(w)
        }
    }
    fn restore(&mut self, r: &mut dyn WordSource) -> Result<(), &'static str> {
        let mut s = *self;
        s.on_implicit = r.flag("method in use")?;
        if s.on_implicit {
            s.implicit.restore(r)?;
            s.implicit.h_explicit = s.explicit.control().h_max;
        } else {
            s.explicit.restore(r)?;
        }
        *self = s;
        Ok(())
    }
}
