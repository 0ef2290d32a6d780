//! RODAS4, the L-stable, stiffly accurate Rosenbrock pair of order 4(3) with
//! 3rd-order continuous output (Hairer & Wanner, Solving ODE II, IV.7, code
//! RODAS). Linearly implicit: each step solves six linear systems with one
//! LU of `I / (gamma h) - J`, so its step is bound by accuracy alone, never
//! by stability. For the stiff stretches that the explicit pairs detect.
//!
//! Work per step: the Jacobian (analytic where the system has one), one LU
//! per trial, 5 rhs calls per trial and 1 more for f at the new point.

// The coefficients are kept as rodas.f publishes them (16 digits).
#![allow(clippy::excessive_precision)]

use super::common;
use super::control::{Controller, StepControl};
use super::{OdeSystem, Stats, StepError, Tolerance};
use nalgebra::{SMatrix, SVector};

// Hairer's rodas.f, ROCOE with METH = 1, in the transformed form
// (I/(gamma h) - J) U_i = f(t + c_i h, y + sum_j a_ij U_j) + sum_j (c_ij / h) U_j
// + d_i h f_t, so that no matrix-vector product with J is needed.
const GAMMA: f64 = 0.25;
const C2: f64 = 0.386;
const C3: f64 = 0.21;
const C4: f64 = 0.63;
const D1: f64 = 0.25;
const D2: f64 = -0.1043;
const D3: f64 = 0.1035;
const D4: f64 = -0.3620000000000023e-01;
const A21: f64 = 0.1544000000000000e+01;
const A31: f64 = 0.9466785280815826e+00;
const A32: f64 = 0.2557011698983284e+00;
const A41: f64 = 0.3314825187068521e+01;
const A42: f64 = 0.2896124015972201e+01;
const A43: f64 = 0.9986419139977817e+00;
const A51: f64 = 0.1221224509226641e+01;
const A52: f64 = 0.6019134481288629e+01;
const A53: f64 = 0.1253708332932087e+02;
const A54: f64 = -0.6878860361058950e+00;
const C21: f64 = -0.5668800000000000e+01;
const C31: f64 = -0.2430093356833875e+01;
const C32: f64 = -0.2063599157091915e+00;
const C41: f64 = -0.1073529058151375e+00;
const C42: f64 = -0.9594562251023355e+01;
const C43: f64 = -0.2047028614809616e+02;
const C51: f64 = 0.7496443313967647e+01;
const C52: f64 = -0.1024680431464352e+02;
const C53: f64 = -0.3399990352819905e+02;
const C54: f64 = 0.1170890893206160e+02;
const C61: f64 = 0.8083246795921522e+01;
const C62: f64 = -0.7981132988064893e+01;
const C63: f64 = -0.3152159432874371e+02;
const C64: f64 = 0.1631930543123136e+02;
const C65: f64 = -0.6058818238834054e+01;
// Continuous output (rodas.f's D21..D35).
const DENSE2: [f64; 5] = [
    0.1012623508344586e+02,
    -0.7487995877610167e+01,
    -0.3480091861555747e+02,
    -0.7992771707568823e+01,
    0.1025137723295662e+01,
];
const DENSE3: [f64; 5] = [
    -0.6762803392801253e+00,
    0.6087714651680015e+01,
    0.1643084320892478e+02,
    0.2476722511418386e+02,
    -0.6594389125716872e+01,
];

/// The error estimate is of order 3: expo1 = 1/4 (rodas.f), growth at most
/// 6x, shrink at most 5x, no PI memory.
const CONTROL: Controller = Controller { beta: 0.0, expo1: 0.25, safe: 0.9, facmin: 0.2, facmax: 6.0 };

/// Below this h rho(J) an explicit pair with the same step would be stable
/// with a margin (DOPRI5 stops at 3.3): the stretch is no longer stiff.
/// (rho from `common::spectral_bound`: `h |J|` mixes the units of twist
/// and speed, so that a lightly damped oscillation at a few milliseconds
/// a step looked stiff and was never handed back, its error adding up over
/// thousands of 4th-order steps.)
pub const NON_STIFF_BELOW: f64 = 1.0;

/// One accepted RODAS4 step with its 3rd-order dense output on `[t0, t0 + h]`.
/// Plain data.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DenseRodas<const N: usize> {
    pub t0: f64,
    pub h: f64,
    /// y(t0 + s h) = r0 + s (r1 + (1-s) (r2 + s r3)): rodas.f's CONT in the
    /// nested form of the explicit pairs (r1 = y1 - y0).
    pub r: [SVector<f64, N>; 4],
}

// Its t1, eval, eval_component and eval_derivative_component, like the
// stepper's restart, unstarted and counted rhs call, are shared by the three
// pairs: `impl_dense_and_stepper!` in `super`.

/// The RODAS4 stepper's whole state: plain data, so a snapshot is a copy.
/// Same fields as [`super::Dopri5`]; the Jacobian is formed afresh at the
/// start of every step, so it is no part of the state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rodas4<const N: usize> {
    pub tol: Tolerance<N>,
    pub t: f64,
    pub y: SVector<f64, N>,
    /// f(t, y), the first stage's right-hand side.
    pub f: SVector<f64, N>,
    /// Step size, its bound, controller memory, work counters, and the
    /// watch for the end of stiffness (steps an explicit pair could take).
    pub ctl: StepControl,
    /// The step bound an explicit pair would have here: a step above it is
    /// one no explicit pair could take, stiff or not.
    pub h_explicit: f64,
}

impl<const N: usize> Rodas4<N> {

    /// Take over from an explicit pair at `(t, y)` with its f(t, y) (no rhs
    /// call) and its step size.
    pub fn take_over(
        tol: Tolerance<N>,
        t: f64,
        y: SVector<f64, N>,
        f: SVector<f64, N>,
        h: f64,
        h_explicit: f64,
        stats: Stats,
    ) -> Self {
        let mut ctl = StepControl::unstarted(f64::INFINITY);
        ctl.h = h;
        ctl.stats = stats;
        Self { tol, t, y, f, ctl, h_explicit }
    }

    /// Advance by one accepted step (rejected trials retried inside) and
    /// write it into `out`. Errors and the state left on error as for
    /// `Dopri5::step_into`; a singular iteration matrix counts as a rejected
    /// trial.
    pub fn step_into<Sys: OdeSystem<N>>(&mut self, sys: &Sys, out: &mut DenseRodas<N>) -> Result<(), StepError> {
        use common::{stage, stage_read};
        let t = self.t;
        let y = self.y;
        let f0 = self.f;
        common::check_start(t, &y, &f0)?;
        let jac = sys.jacobian(t, &y, &f0);
        let ft = sys.time_derivative(t, &y, &f0);
        if !(jac.iter().all(|x| x.is_finite()) && common::all_finite(&ft)) {
            return Err(StepError::NonFinite { t });
        }
        // Stages 2 to 4 are read only by the right-hand side (5 and 6 are
        // the embedded and the main solution).
        let read = Sys::STATES_READ;
        debug_assert!(common::steering_is_read(&self.tol, read), "a steering component the right-hand side does not read");
        loop {
            let h = self.ctl.trial(t)?;
            let m = SMatrix::<f64, N, N>::identity() * (1.0 / (GAMMA * h)) - jac;
            // A singular or overflowing matrix: retry with the shortest step.
            let Some(lu) = common::Lu::new(m) else {
                self.ctl.judge(&CONTROL, f64::INFINITY, h);
                continue;
            };
            let solve = |b: SVector<f64, N>| Some(lu.solve(&b)).filter(common::all_finite);
            let Some(u1) = solve(stage(&f0, h, [D1], [&ft])) else {
                self.ctl.judge(&CONTROL, f64::INFINITY, h);
                continue;
            };
            let f2 = self.rhs(sys, t + C2 * h, &stage_read(read, &y, 1.0, [A21], [&u1]))?;
            let Some(u2) = solve(stage(&f2, 1.0, [h * D2, C21 / h], [&ft, &u1])) else {
                self.ctl.judge(&CONTROL, f64::INFINITY, h);
                continue;
            };
            let f3 = self.rhs(sys, t + C3 * h, &stage_read(read, &y, 1.0, [A31, A32], [&u1, &u2]))?;
            let Some(u3) = solve(stage(&f3, 1.0, [h * D3, C31 / h, C32 / h], [&ft, &u1, &u2])) else {
                self.ctl.judge(&CONTROL, f64::INFINITY, h);
                continue;
            };
            let f4 = self.rhs(sys, t + C4 * h, &stage_read(read, &y, 1.0, [A41, A42, A43], [&u1, &u2, &u3]))?;
            let Some(u4) = solve(stage(&f4, 1.0, [h * D4, C41 / h, C42 / h, C43 / h], [&ft, &u1, &u2, &u3])) else {
                self.ctl.judge(&CONTROL, f64::INFINITY, h);
                continue;
            };
            let t1 = t + h;
            let y5 = stage(&y, 1.0, [A51, A52, A53, A54], [&u1, &u2, &u3, &u4]);
            let f5 = self.rhs(sys, t1, &y5)?;
            let Some(u5) = solve(stage(&f5, 1.0 / h, [C51, C52, C53, C54], [&u1, &u2, &u3, &u4])) else {
                self.ctl.judge(&CONTROL, f64::INFINITY, h);
                continue;
            };
            // Stiffly accurate: stages 5 and 6 are the embedded and the main solution.
            let y6 = y5 + u5;
            let f6 = self.rhs(sys, t1, &y6)?;
            let Some(u6) = solve(stage(&f6, 1.0 / h, [C61, C62, C63, C64, C65], [&u1, &u2, &u3, &u4, &u5])) else {
                self.ctl.judge(&CONTROL, f64::INFINITY, h);
                continue;
            };
            let mut y1 = y6 + u6;
            sys.project(&mut y1);
            let f1 = self.rhs(sys, t1, &y1)?;
            let d = [&u1, &u2, &u3, &u4, &u5];
            let r = [y, y1 - y, common::lin_comb(DENSE2, d), common::lin_comb(DENSE3, d)];
            // The error estimate judges the end point only. On a stiff
            // stretch it can allow steps far longer than a cubic can follow
            // in between (the fast component is slaved to the slow ones, and
            // its end value is exact to O(1/lambda)), yet events and peaks
            // are found on the interpolant. So the interpolant is judged too:
            // at mid-step against the Hermite cubic of (y0, f0, y1, f1), a
            // second 3rd-order interpolant with another error constant, at a
            // quarter and three quarters (the error has an odd and an even part).
            let dense = DenseRodas { t0: t, h, r };
            let mut err = common::rms(&self.tol, &u6, &y, &y1);
            for s in [0.25, 0.75] {
                let (h00, h10, h01, h11) = (
                    (2.0 * s - 3.0) * s * s + 1.0,
                    ((s - 2.0) * s + 1.0) * s,
                    (3.0 - 2.0 * s) * s * s,
                    (s - 1.0) * s * s,
                );
                let hermite = common::lin_comb([h00, h10 * h, h01, h11 * h], [&y, &f0, &y1, &f1]);
                err = err.max(common::rms(&self.tol, &(dense.eval(t + s * h) - hermite), &y, &y1));
            }
            if self.ctl.judge(&CONTROL, err, h) {
                let explicit_would_do = h.abs() <= self.h_explicit && h.abs() * common::spectral_bound(&self.tol, &jac, &y) < NON_STIFF_BELOW;
                self.ctl.watch.note(explicit_would_do);
                self.t = t1;
                self.y = y1;
                self.f = f1;
                *out = dense;
                return Ok(());
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::solver::{DenseOutput, Stepper};

    fn tol<const N: usize>(rel: f64) -> Tolerance<N> {
        Tolerance { rel, abs: SVector::<f64, N>::repeat(rel), in_norm: [true; N] }
    }

    /// The stiff linear test problem of Prothero and Robinson, with a known
    /// smooth solution g(t) = sin t: y' = lambda (y - sin t) + cos t.
    struct ProtheroRobinson {
        lambda: f64,
    }
    impl OdeSystem<1> for ProtheroRobinson {
        fn rhs(&self, t: f64, y: &SVector<f64, 1>) -> SVector<f64, 1> {
            SVector::<f64, 1>::new(self.lambda * (y[0] - t.sin()) + t.cos())
        }
        fn time_derivative(&self, t: f64, _y: &SVector<f64, 1>, _f: &SVector<f64, 1>) -> SVector<f64, 1> {
            SVector::<f64, 1>::new(-self.lambda * t.cos() - t.sin())
        }
    }

    /// Two decoupled modes, one a million times faster than the other:
    /// exact y = (exp(-t), exp(-1e6 t)) from (1, 1).
    struct TwoRates;
    impl OdeSystem<2> for TwoRates {
        fn rhs(&self, _t: f64, y: &SVector<f64, 2>) -> SVector<f64, 2> {
            SVector::<f64, 2>::new(-y[0], -1e6 * y[1])
        }
        fn jacobian(&self, _t: f64, _y: &SVector<f64, 2>, _f: &SVector<f64, 2>) -> SMatrix<f64, 2, 2> {
            SMatrix::<f64, 2, 2>::new(-1.0, 0.0, 0.0, -1e6)
        }
        fn time_derivative(&self, _t: f64, _y: &SVector<f64, 2>, _f: &SVector<f64, 2>) -> SVector<f64, 2> {
            SVector::<f64, 2>::zeros()
        }
    }

    fn run<const N: usize, S: OdeSystem<N>>(sys: &S, y0: SVector<f64, N>, t_end: f64, rel: f64) -> (Rodas4<N>, Vec<DenseRodas<N>>) {
        let mut s = Rodas4::restart(tol(rel), sys, 0.0, y0, f64::INFINITY, None, Stats::default());
        let mut steps = Vec::new();
        while s.t < t_end {
            if s.t + s.ctl.h > t_end {
                s.ctl.h = t_end - s.t;
            }
            steps.push(s.step(sys).expect("step"));
        }
        (s, steps)
    }

    #[test]
    fn fourth_order_on_a_smooth_problem() {
        // Fixed steps on y' = -y: halving h cuts the error by about 2^4.
        let sys = ProtheroRobinson { lambda: -1.0 };
        let err = |n: usize| {
            let h = 1.0 / n as f64;
            let mut s = Rodas4::restart(tol(1.0), &sys, 0.0, SVector::<f64, 1>::new(0.0), f64::INFINITY, Some(h), Stats::default());
            for _ in 0..n {
                s.ctl.h = h;
                s.step(&sys).unwrap();
            }
            (s.y[0] - 1f64.sin()).abs()
        };
        let order = (err(20) / err(40)).log2();
        assert!((3.7..4.6).contains(&order), "observed order {order}");
    }

    #[test]
    fn stiff_problem_costs_few_steps_and_stays_on_the_smooth_solution() {
        // lambda = -1e6: an explicit pair would need ~3e6 steps for t in [0, 10].
        let sys = ProtheroRobinson { lambda: -1e6 };
        let (s, steps) = run(&sys, SVector::<f64, 1>::new(0.0), 10.0, 1e-6);
        assert!(s.ctl.stats.accepted < 1000, "{:?}", s.ctl.stats);
        assert!((s.y[0] - 10f64.sin()).abs() < 1e-6, "end error {}", (s.y[0] - 10f64.sin()).abs());
        // The dense output stays on sin t inside every step too.
        let worst = steps
            .iter()
            .flat_map(|d| [0.25, 0.5, 0.75].map(|th| d.t0 + th * d.h))
            .zip(steps.iter().flat_map(|d| [0.25, 0.5, 0.75].map(|th| d.eval(d.t0 + th * d.h)[0])))
            .map(|(t, v)| (v - t.sin()).abs())
            .fold(0.0, f64::max);
        assert!(worst < 1e-5, "dense error {worst}");
    }

    #[test]
    fn l_stable_fast_mode_decays_in_one_long_step() {
        let (s, _) = run(&TwoRates, SVector::<f64, 2>::new(1.0, 1.0), 5.0, 1e-8);
        assert!((s.y[0] - (-5f64).exp()).abs() < 1e-7, "slow mode {}", s.y[0]);
        assert!(s.y[1].abs() < 1e-12, "fast mode {}", s.y[1]);
        assert!(s.ctl.stats.accepted < 200, "{:?}", s.ctl.stats);
    }

    #[test]
    fn finite_difference_jacobian_matches_the_analytic_one() {
        struct Fd;
        impl OdeSystem<2> for Fd {
            fn rhs(&self, t: f64, y: &SVector<f64, 2>) -> SVector<f64, 2> {
                TwoRates.rhs(t, y)
            }
        }
        let y = SVector::<f64, 2>::new(0.3, -2.0);
        let f = Fd.rhs(0.0, &y);
        let fd = Fd.jacobian(0.0, &y, &f);
        let exact = TwoRates.jacobian(0.0, &y, &f);
        assert!((fd - exact).amax() <= 1e-6 * 1e6, "{fd} vs {exact}");
        assert!(Fd.time_derivative(0.0, &y, &f).amax() == 0.0);
    }

    #[test]
    fn dense_output_ends_on_the_step_and_matches_its_slope() {
        let sys = ProtheroRobinson { lambda: -50.0 };
        let mut s = Rodas4::restart(tol(1e-8), &sys, 0.0, SVector::<f64, 1>::new(0.0), f64::INFINITY, None, Stats::default());
        let y0 = s.y;
        let d = s.step(&sys).unwrap();
        assert_eq!(d.eval(d.t0), y0);
        assert!((d.eval(d.t1()) - s.y).amax() < 1e-15);
        let t = d.t0 + 0.4 * d.h;
        let e = 1e-7 * d.h;
        let numeric = (d.eval_component(0, t + e) - d.eval_component(0, t - e)) / (2.0 * e);
        assert!((d.eval_derivative_component(0, t) - numeric).abs() < 1e-6);
        assert!(d.eval_component(1, t).is_nan() && DenseOutput::t1(&d) == d.t1());
    }

    #[test]
    fn snapshot_is_a_copy_and_errors_leave_the_state() {
        let sys = ProtheroRobinson { lambda: -1e3 };
        let mut s = Rodas4::restart(tol(1e-8), &sys, 0.0, SVector::<f64, 1>::new(0.0), 0.5, None, Stats::default());
        s.step(&sys).unwrap();
        let mut r = s;
        assert_eq!(s.step(&sys).unwrap(), r.step(&sys).unwrap());
        struct Nan;
        impl OdeSystem<1> for Nan {
            fn rhs(&self, _t: f64, y: &SVector<f64, 1>) -> SVector<f64, 1> {
                if y[0] > 0.5 { SVector::<f64, 1>::new(f64::NAN) } else { SVector::<f64, 1>::new(1.0) }
            }
        }
        let mut s = Rodas4::restart(tol(1e-6), &Nan, 0.0, SVector::<f64, 1>::new(0.0), 0.1, None, Stats::default());
        loop {
            let before = (s.t, s.y, s.f);
            match s.step(&Nan) {
                Ok(_) => assert!(s.t < 2.0),
                Err(e) => {
                    assert_eq!(e, StepError::NonFinite { t: before.0 });
                    assert_eq!((s.t, s.y, s.f), before);
                    break;
                }
            }
        }
        let mut u = <Rodas4<1> as Stepper<1>>::unstarted(tol(1e-6), 0.0, SVector::<f64, 1>::new(1.0), 1.0);
        assert!(matches!(u.step(&sys), Err(StepError::StepSizeUnderflow { .. })));
    }
}
