//! The step-size control every pair shares: the trial step and its underflow
//! test, Hairer's PI controller with the accept/reject bookkeeping, the
//! (re)start, the watch on stiffness, and the hold within the solution's
//! analytic reach. A pair only computes a trial step
//! and its error norm; what happens to `h` next is decided here, once.

use super::common::{hinit, sanitize_h_max};
use super::{OdeSystem, Stats, StepError, Tolerance};
use nalgebra::SVector;

/// Parameters of Hairer's step-size controller (Solving ODE I, II.4, with
/// the Lund/PI stabilisation of IV.2): h_new = h * safe / (err^expo1 / err_old^beta),
/// clamped to [facmin, facmax].
pub(crate) struct Controller {
    pub beta: f64,
    pub expo1: f64,
    pub safe: f64,
    pub facmin: f64,
    pub facmax: f64,
}

/// Floor on the remembered error: an almost exact step must not make the
/// I part explode (Hairer's FACOLD floor).
pub(crate) const ERR_OLD_FLOOR: f64 = 1e-4;
/// Its logarithm, `ERR_OLD_FLOOR.ln()` to the bit (a unit test checks).
const LN_ERR_OLD_FLOOR: f64 = -9.210340371976182;

/// The fraction of the solution's analytic reach (`OdeSystem::analytic_reach`)
/// that an explicit step may span.
pub(crate) const WITHIN_REACH: f64 = 0.5;
/// The least factor by which one step is taken to shrink the reach (a
/// motion straight at a pole shrinks it by a third a step). The reach is a
/// distance over a rate, and from a start where the rate passes through
/// zero its fall has no bound: carried on whole it would cut the next step
/// to a sliver, in the limit below the rounding of t. Falls down to this
/// floor are real: seed 725 of the tolerance test needs one below 0.2
/// (18.6 tol at 1e-9 with the floor there, 5.0 at this one).
const REACH_SHRINK_FLOOR: f64 = 0.05;

/// Accepted steps in a row that must be held back (by stability or by the
/// step bound) before the run counts as stiff: Hairer's 15 in DOPRI5.
pub(crate) const STIFF_AFTER: u16 = 15;
/// Free steps that clear a started stiffness count (Hairer's 6).
const CLEAR_AFTER: u16 = 6;
/// At `h_max`, a step is held back by the bound (not by accuracy) when the
/// controller would have grown it by at least this factor: the local error
/// at `h_max` is then below (0.9 / 4)^5 = 6e-4 of the tolerance for DOPRI5,
/// i.e. the oscillation the bound is there to sample has died out.
const QUIET_GROWTH: f64 = 4.0;

/// Counts of held-back and free steps, for the switch between an explicit
/// and an implicit pair. Plain data, part of a snapshot.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct StiffnessWatch {
    pub held: u16,
    pub free: u16,
}

impl StiffnessWatch {
    /// Record one accepted step; true once the steps have been held back long enough.
    #[inline(always)]
    pub fn note(&mut self, held_back: bool) -> bool {
        if held_back {
            self.held = self.held.saturating_add(1);
            self.free = 0;
        } else {
            self.free = self.free.saturating_add(1);
            if self.free >= CLEAR_AFTER {
                self.held = 0;
            }
        }
        self.held >= STIFF_AFTER
    }
}

/// The controller's whole state. Plain data, so a snapshot is a copy.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepControl {
    /// The step size the controller proposes next.
    pub h: f64,
    /// Upper bound on |h|.
    pub h_max: f64,
    /// Previous accepted error norm (the I part of the PI controller).
    pub err_old: f64,
    /// Its logarithm, kept beside it: the controller works on logarithms
    /// (one `ln` and one `exp` a step instead of two `powf`, which cost a
    /// tenth of a default run). Not in a snapshot: `err_old.ln()` again.
    pub ln_err_old: f64,
    /// A step was rejected just before: do not grow h.
    pub last_rejected: bool,
    pub stats: Stats,
    /// The last accepted step was at `h_max` and the controller wanted far more.
    pub bound_by_h_max: bool,
    pub watch: StiffnessWatch,
    /// The system's bound on its own rate over the mode
    /// (`OdeSystem::own_rate_bound`), asked at the (re)start: a step that
    /// cannot reach a pair's limit on `h max |J_ii|` need not ask the rate
    /// itself. Infinite when not known (unstarted, restored from a
    /// snapshot), so that the rate is then asked: the same steps either way.
    pub rate_bound: f64,
    /// `OdeSystem::spectral_radius`, asked at the (re)start; None when not
    /// known (restored from a snapshot): it is then asked on the next step,
    /// the same value to the bit.
    pub spectral_radius: Option<Option<f64>>,
    /// `OdeSystem::has_analytic_reach`, asked at the (re)start; true when
    /// not known (unstarted, restored from a snapshot): the reach is then
    /// asked, and where it is infinite the steps are the same either way.
    pub reach_bounded: bool,
    /// The analytic reach where the next step starts, as `stay_within_reach`
    /// found it at the end of the last; None when not known ((re)started,
    /// restored: it is then asked of the system at that point, the same
    /// value to the bit, so a snapshot need not carry it).
    pub reach_at_start: Option<f64>,
}

impl StepControl {
    /// Not started: no trial step yet (a `step` fails with `StepSizeUnderflow`).
    pub(crate) fn unstarted(h_max: f64) -> Self {
        StepControl {
            h: f64::NAN,
            h_max: sanitize_h_max(h_max),
            err_old: ERR_OLD_FLOOR,
            ln_err_old: LN_ERR_OLD_FLOOR,
            last_rejected: false,
            stats: Stats::default(),
            bound_by_h_max: false,
            watch: StiffnessWatch::default(),
            rate_bound: f64::INFINITY,
            spectral_radius: None,
            reach_bounded: true,
            reach_at_start: None,
        }
    }

    /// What (re)starting any pair shares: the bounded `h_max`, f(t, y) (one
    /// counted call) and the first trial step, the hint's (bounded, with its
    /// sign) or Hairer's guess for the pair's `order`; memory cleared; the
    /// system's bound on its own rate.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn start<const N: usize>(
        sys: &impl OdeSystem<N>,
        tol: &Tolerance<N>,
        t: f64,
        y: &SVector<f64, N>,
        h_max: f64,
        h_hint: Option<f64>,
        order: i32,
        stats: Stats,
    ) -> (Self, SVector<f64, N>) {
        let mut stats = stats;
        let h_max = sanitize_h_max(h_max);
        stats.rhs_evals += 1;
        let f = sys.rhs(t, y);
        let h = match h_hint.filter(|h| h.is_finite() && *h != 0.0) {
            Some(hh) => hh.abs().min(h_max).copysign(hh),
            None => hinit(sys, tol, t, y, &f, order, h_max, &mut stats),
        };
        let h = h.abs().min(WITHIN_REACH * sys.analytic_reach(y, &f)).copysign(h);
        let reach_bounded = sys.has_analytic_reach();
        (StepControl { h, h_max, stats, rate_bound: sys.own_rate_bound(), spectral_radius: Some(sys.spectral_radius()), reach_bounded, ..Self::unstarted(h_max) }, f)
    }

    /// The step to try next from `t`, unless it has shrunk below the rounding
    /// level of t (the controller has given up).
    #[inline(always)]
    pub(crate) fn trial(&self, t: f64) -> Result<f64, StepError> {
        let h = self.h;
        if super::common::step_underflows(t, h) {
            Err(StepError::StepSizeUnderflow { t, h })
        } else {
            Ok(h)
        }
    }

    /// Hold the next trial step to `WITHIN_REACH` of the solution's analytic
    /// reach (`OdeSystem::analytic_reach`) where that step will end, as the
    /// step just taken, from `(y0, f0)` to `(y1, f1)`, says it goes. The
    /// reach shrinks as the motion speeds up toward the curve's poles, and
    /// is taken to shrink on by the same factor over the next step (at
    /// least `REACH_SHRINK_FLOOR`): held to half the reach where it started,
    /// a step ends at up to the whole reach at its end (`fixtures::PoleAhead`),
    /// and DOP853's estimate then failed (tests/physics/tolerance.rs, seed 2017).
    #[inline(always)]
    pub(crate) fn stay_within_reach<const N: usize>(
        &mut self,
        sys: &impl super::OdeSystem<N>,
        (y0, f0): (&SVector<f64, N>, &SVector<f64, N>),
        (y1, f1): (&SVector<f64, N>, &SVector<f64, N>),
    ) {
        if self.reach_bounded {
            let reach_start = self.reach_at_start.unwrap_or_else(|| sys.analytic_reach(y0, f0));
            let reach = sys.analytic_reach(y1, f1);
            self.reach_at_start = Some(reach);
            let bound = WITHIN_REACH * reach;
            // Most steps stay far inside the reach: the shrink cannot cut them.
            if self.h.abs() > bound * REACH_SHRINK_FLOOR {
                // A start at rest (an infinite reach) and growth leave it as it is.
                let shrink = if reach_start < f64::INFINITY { (reach / reach_start).clamp(REACH_SHRINK_FLOOR, 1.0) } else { 1.0 };
                self.cap(bound * shrink);
            }
        }
    }

    /// Hold the next trial step to `h_abs` at most; true if that cut it.
    #[inline(always)]
    pub(crate) fn cap(&mut self, h_abs: f64) -> bool {
        let cut = self.h.abs() > h_abs;
        if cut {
            self.h = h_abs.copysign(self.h);
        }
        cut
    }

    /// Judge the trial step `h` with error norm `err` and count it. Accepted:
    /// the next proposal (PI, bounded by `h_max`, not growing right after a
    /// rejection). Rejected: a smaller retry on the current error alone.
    #[inline(always)]
    pub(crate) fn judge(&mut self, c: &Controller, err: f64, h: f64) -> bool {
        // err^expo1 and err_old^beta as exponentials of logarithms: 0, NaN
        // and infinity come out as they do from powf (0, NaN, infinity).
        let ln_err = err.ln();
        if err <= 1.0 {
            let fac = (c.expo1 * ln_err - c.beta * self.ln_err_old).exp();
            // f64::min/max return the non-NaN argument: a NaN factor lands on a bound.
            let fac = (1.0 / c.facmax).max((1.0 / c.facmin).min(fac / c.safe));
            let wanted = (h / fac).abs();
            let mut h_abs = wanted.min(self.h_max);
            self.bound_by_h_max = h.abs() >= self.h_max && wanted >= QUIET_GROWTH * self.h_max;
            if self.last_rejected {
                // Just failed with a bigger step: growing again invites another failure.
                h_abs = h_abs.min(h.abs());
            }
            self.h = h_abs.copysign(h);
            // ln is monotone: ln(max(err, floor)) = max(ln err, ln floor), bit for bit.
            if err >= ERR_OLD_FLOOR {
                (self.err_old, self.ln_err_old) = (err, ln_err);
            } else {
                (self.err_old, self.ln_err_old) = (ERR_OLD_FLOOR, LN_ERR_OLD_FLOOR);
            }
            self.last_rejected = false;
            self.stats.accepted += 1;
            true
        } else {
            // No PI memory on rejection: shrink on the current error alone.
            // A NaN err (garbage tolerance) shrinks by the full facmin, so the
            // retries end in StepSizeUnderflow instead of looping.
            let fac = (1.0 / c.facmin).min((c.expo1 * ln_err).exp() / c.safe);
            let fac = if fac.is_nan() { 1.0 / c.facmin } else { fac };
            self.h = h / fac;
            self.last_rejected = true;
            self.stats.rejected += 1;
            false
        }
    }

    /// Hairer's test costs a norm and a square root: on every accepted step
    /// once it has found a held-back step, else on every 8th (dopri5.f
    /// waits 1000 steps; here the default runs are only 200 long).
    #[inline(always)]
    pub(crate) fn stiffness_test_due(&self) -> bool {
        self.watch.held > 0 || self.stats.accepted % 8 == 0
    }

    /// After an accepted step of an explicit pair: was it held back by
    /// stability (`h_lambda` at least the pair's `bound`, Hairer's test) or
    /// by `h_max` while the solution is quiet? True once that has lasted.
    #[inline(always)]
    pub(crate) fn watch_explicit(&mut self, h_lambda: f64, bound: f64) -> bool {
        let held = h_lambda >= bound || self.bound_by_h_max;
        self.watch.note(held)
    }

    /// After a rejected trial: one that failed beyond the stability bound
    /// counts as held back too. At a loose tolerance a stiff stretch shows
    /// as a rejection after nearly every accepted step, and there Hairer's
    /// estimate `h_lambda` can fall short of the stiff eigenvalue (the
    /// stage difference is not aligned with it), so a rejection also asks
    /// the system for its Jacobian: `h |J|` (the row-sum norm over the
    /// steering components, a bound on the spectral radius). Rejections are
    /// rare off stiff stretches, so this costs the default cases nothing.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn watch_rejected<const N: usize>(
        &mut self,
        sys: &impl OdeSystem<N>,
        tol: &Tolerance<N>,
        t: f64,
        y: &SVector<f64, N>,
        f: &SVector<f64, N>,
        h: f64,
        h_lambda: f64,
        bound: f64,
    ) {
        if h_lambda >= bound || super::common::h_norm(tol, h, &sys.jacobian(t, y, f)) >= bound {
            self.watch.note(true);
        }
    }

    /// Words of a snapshot, in a fixed order (see [`super::Persist`]).
    pub(crate) fn save(&self, w: &mut dyn super::WordSink) {
        w.put(self.h);
        w.put(self.err_old);
        w.put_flag(self.last_rejected);
        w.put(self.stats.rhs_evals as f64);
        w.put(self.stats.accepted as f64);
        w.put(self.stats.rejected as f64);
        w.put_flag(self.bound_by_h_max);
        w.put(f64::from(self.watch.held));
        w.put(f64::from(self.watch.free));
    }

    /// Reads what `save` wrote; `h_max` stays the run's.
    pub(crate) fn restore(&mut self, r: &mut dyn super::WordSource) -> Result<(), &'static str> {
        let h = r.finite("step size")?;
        let err_old = r.finite("error memory")?;
        let last_rejected = r.flag("rejection flag")?;
        let max = 2f64.powi(53);
        let stats = Stats {
            rhs_evals: r.count(max, "statistics")?,
            accepted: r.count(max, "statistics")?,
            rejected: r.count(max, "statistics")?,
        };
        let bound_by_h_max = r.flag("stiffness watch")?;
        let held = r.count(f64::from(u16::MAX), "stiffness watch")? as u16;
        let free = r.count(f64::from(u16::MAX), "stiffness watch")? as u16;
        if !(h > 0.0) {
            return Err("step size");
        }
        let ln_err_old = if err_old == ERR_OLD_FLOOR { LN_ERR_OLD_FLOOR } else { err_old.ln() };
        let watch = StiffnessWatch { held, free };
        *self = StepControl { h, h_max: self.h_max, err_old, ln_err_old, last_rejected, stats, bound_by_h_max, watch, rate_bound: f64::INFINITY, spectral_radius: None, reach_bounded: true, reach_at_start: None };
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_floors_logarithm_is_the_floors_ln_to_the_bit() {
        assert_eq!(LN_ERR_OLD_FLOOR.to_bits(), ERR_OLD_FLOOR.ln().to_bits());
    }

    /// The controller on logarithms proposes what Hairer's formula with powf
    /// does, to rounding, over the range of error norms a run meets.
    #[test]
    fn the_proposal_is_hairers_formula() {
        let c = Controller { beta: 0.04, expo1: 0.17, safe: 0.9, facmin: 0.2, facmax: 10.0 };
        let mut ctl = StepControl::unstarted(f64::INFINITY);
        let mut err_old = ERR_OLD_FLOOR;
        for &err in &[0.0, 1e-9, 3e-5, 1e-4, 0.02, 0.5, 0.999, 1.0, 1.7, 40.0, f64::INFINITY] {
            ctl.h = 1.0;
            let accepted = ctl.judge(&c, err, 1.0);
            let fac11 = err.powf(c.expo1);
            let want = if err <= 1.0 {
                let fac = (1.0 / c.facmax).max((1.0 / c.facmin).min(fac11 / err_old.powf(c.beta) / c.safe));
                err_old = err.max(ERR_OLD_FLOOR);
                1.0 / fac
            } else {
                1.0 / (1.0 / c.facmin).min(fac11 / c.safe)
            };
            assert_eq!(accepted, err <= 1.0);
            assert!((ctl.h - want).abs() <= 1e-14 * want, "err {err}: {} vs {want}", ctl.h);
            assert_eq!(ctl.ln_err_old.to_bits(), ctl.err_old.ln().to_bits(), "err {err}");
        }
        // A NaN norm shrinks by the full factor.
        ctl.h = 1.0;
        assert!(!ctl.judge(&c, f64::NAN, 1.0));
        assert_eq!(ctl.h, c.facmin);
    }
}
