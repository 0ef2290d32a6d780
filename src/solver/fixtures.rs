//! Test problems with known solutions, shared by the tests of every pair.

use super::{DenseOutput, OdeSystem, Persist, Stats, Stepper, Tolerance, WordSink, WordSource};
use nalgebra::SVector;
use std::f64::consts::PI;

/// y' = -y.
pub(crate) struct Decay;
impl OdeSystem<1> for Decay {
    fn rhs(&self, _t: f64, y: &SVector<f64, 1>) -> SVector<f64, 1> {
        -y
    }
}

/// x'' = -w^2 x as (x, v); exact: x = cos(w t), v = -w sin(w t).
pub(crate) struct Oscillator {
    pub w: f64,
}
impl OdeSystem<2> for Oscillator {
    fn rhs(&self, _t: f64, y: &SVector<f64, 2>) -> SVector<f64, 2> {
        SVector::<f64, 2>::new(y[1], -self.w * self.w * y[0])
    }
}

pub(crate) fn osc_exact(w: f64, t: f64) -> SVector<f64, 2> {
    SVector::<f64, 2>::new((w * t).cos(), -w * (w * t).sin())
}

/// Error relative to each component's amplitude (1 for x, w for v), so
/// that it compares with the relative tolerance.
pub(crate) fn osc_rel_err(w: f64, t: f64, y: &SVector<f64, 2>) -> f64 {
    let e = y - osc_exact(w, t);
    e[0].abs().max(e[1].abs() / w)
}

pub(crate) fn tol<const N: usize>(rel: f64, abs: f64) -> Tolerance<N> {
    Tolerance { rel, abs: SVector::<f64, N>::repeat(abs), in_norm: [true; N] }
}

/// y' = y^2, y(0) = 1: y = 1 / (1 - t), whose pole at t = 1 lies
/// `1 / y = y / f` ahead of every point: the analytic reach, known exactly.
pub(crate) struct PoleAhead;
impl OdeSystem<1> for PoleAhead {
    fn rhs(&self, _t: f64, y: &SVector<f64, 1>) -> SVector<f64, 1> {
        SVector::<f64, 1>::new(y[0] * y[0])
    }
    fn analytic_reach(&self, y: &SVector<f64, 1>, f: &SVector<f64, 1>) -> f64 {
        y[0] / f[0]
    }
    fn has_analytic_reach(&self) -> bool {
        true
    }
}

/// The largest ratio of a step to the reach at its end, over the steps
/// after the first two, of a run of `S` on `PoleAhead` up to t = 0.999 at a
/// tolerance so loose that the reach, not the error, bounds the steps.
pub(crate) fn step_over_reach_at_its_end<S: Stepper<1>>() -> f64 {
    let mut s = S::restart(tol(1e-1, 1e-1), &PoleAhead, 0.0, SVector::<f64, 1>::new(1.0), f64::INFINITY, None, Stats::default());
    let (mut steps, mut worst) = (0, 0.0f64);
    while s.t() < 0.999 {
        let d = s.step(&PoleAhead).expect("step failed");
        steps += 1;
        if steps > 2 {
            worst = worst.max((d.t1() - d.t0()) / (1.0 - d.t1()));
        }
    }
    assert!(steps > 10, "{steps} steps: the reach does not bound them");
    worst
}

/// A snapshot's words, in memory.
#[derive(Default)]
pub(crate) struct Words(pub Vec<f64>, pub usize);
impl WordSink for Words {
    fn put(&mut self, x: f64) {
        self.0.push(x)
    }
}
impl WordSource for Words {
    fn next(&mut self) -> Result<f64, &'static str> {
        let x = self.0.get(self.1).copied().ok_or("data ends early")?;
        self.1 += 1;
        Ok(x)
    }
}

/// A run of `S` on `PoleAhead` (as `step_over_reach_at_its_end`, where the
/// reach cuts every step) saved after a few steps and restored into a new
/// stepper goes on bit for bit: the reach at the next step's start, which
/// the controller keeps and a snapshot does not, is asked again.
pub(crate) fn assert_restored_toward_the_pole_goes_on_alike<S: Stepper<1> + Persist + PartialEq + std::fmt::Debug>()
where
    S::Dense: PartialEq + std::fmt::Debug,
{
    let t = tol(1e-1, 1e-1);
    let mut a = S::restart(t, &PoleAhead, 0.0, SVector::<f64, 1>::new(1.0), f64::INFINITY, None, Stats::default());
    for _ in 0..4 {
        a.step(&PoleAhead).expect("step failed");
    }
    let mut words = Words::default();
    a.save(&mut words);
    let mut b = S::unstarted(t, 0.0, SVector::<f64, 1>::zeros(), f64::INFINITY);
    b.restore(&mut words).expect("own words");
    for _ in 0..6 {
        assert_eq!(a.step(&PoleAhead), b.step(&PoleAhead));
    }
}

/// Integrate to exactly `t_end` by cutting the last step (as a caller
/// would: set h, the controller then resumes from there).
pub(crate) fn integrate<const N: usize, S: Stepper<N>, F: OdeSystem<N>>(
    s: &mut S,
    sys: &F,
    t_end: f64,
    mut on_step: impl FnMut(&S::Dense),
) {
    while s.t() < t_end {
        if s.t() + s.h() > t_end {
            s.set_h(t_end - s.t());
        }
        let d = s.step(sys).expect("step failed");
        on_step(&d);
    }
}

/// (max relative error at step ends, at interior dense points, stats)
/// for the oscillator with w = 2 pi over `periods` periods.
pub(crate) fn run_oscillator<S: Stepper<2>>(rel: f64, periods: f64) -> (f64, f64, Stats) {
    let w = 2.0 * PI;
    let sys = Oscillator { w };
    let mut s = S::restart(tol(rel, rel), &sys, 0.0, osc_exact(w, 0.0), f64::INFINITY, None, Stats::default());
    let (mut node, mut dense) = (0.0f64, 0.0f64);
    integrate(&mut s, &sys, periods, |d| {
        node = node.max(osc_rel_err(w, d.t1(), &d.eval(d.t1())));
        for th in [0.1, 0.25, 0.5, 0.75, 0.9] {
            let t = d.t0() + th * (d.t1() - d.t0());
            dense = dense.max(osc_rel_err(w, t, &d.eval(t)));
        }
    });
    (node.max(osc_rel_err(w, s.t(), &s.y())), dense, s.stats())
}
