//! Dormand-Prince 5(4) with Hairer's PI step-size control and 4th-order
//! continuous output (DOPRI5, Hairer, Norsett & Wanner, Solving ODE I, II.5).

use super::common;
use super::control::{Controller, StepControl};
use super::{OdeSystem, StepError, Tolerance};
use nalgebra::SVector;

// Dormand & Prince (1980) tableau, as in Hairer's dopri5.f (CDOPRI). The
// 7th stage is evaluated at the new solution, so it is the next step's first
// stage (FSAL): 6 new evaluations per trial step.
const C2: f64 = 0.2;
const C3: f64 = 0.3;
const C4: f64 = 0.8;
const C5: f64 = 8.0 / 9.0;
const A21: f64 = 0.2;
const A31: f64 = 3.0 / 40.0;
const A32: f64 = 9.0 / 40.0;
const A41: f64 = 44.0 / 45.0;
const A42: f64 = -56.0 / 15.0;
const A43: f64 = 32.0 / 9.0;
const A51: f64 = 19372.0 / 6561.0;
const A52: f64 = -25360.0 / 2187.0;
const A53: f64 = 64448.0 / 6561.0;
const A54: f64 = -212.0 / 729.0;
const A61: f64 = 9017.0 / 3168.0;
const A62: f64 = -355.0 / 33.0;
const A63: f64 = 46732.0 / 5247.0;
const A64: f64 = 49.0 / 176.0;
const A65: f64 = -5103.0 / 18656.0;
// Row 7 doubles as the 5th-order weights b (b2 = b7 = 0).
const A71: f64 = 35.0 / 384.0;
const A73: f64 = 500.0 / 1113.0;
const A74: f64 = 125.0 / 192.0;
const A75: f64 = -2187.0 / 6784.0;
const A76: f64 = 11.0 / 84.0;
// b - b_hat: the local error estimate of the embedded 4th-order solution.
const E1: f64 = 71.0 / 57600.0;
const E3: f64 = -71.0 / 16695.0;
const E4: f64 = 71.0 / 1920.0;
const E5: f64 = -17253.0 / 339200.0;
const E6: f64 = 22.0 / 525.0;
const E7: f64 = -1.0 / 40.0;
// Shampine's (1986) dense output, the 5th rcont vector of dopri5.f.
const D1: f64 = -12715105075.0 / 11282082432.0;
const D3: f64 = 87487479700.0 / 32700410799.0;
const D4: f64 = -10690763975.0 / 1880347072.0;
const D5: f64 = 701980252875.0 / 199316789632.0;
const D6: f64 = -1453857185.0 / 822651844.0;
const D7: f64 = 69997945.0 / 29380423.0;

/// Hairer's defaults for DOPRI5: beta = 0.04 (PI), expo1 = 0.2 - 0.75 beta.
const CONTROL: Controller = Controller {
    beta: 0.04,
    expo1: 0.2 - 0.75 * 0.04,
    safe: 0.9,
    facmin: 0.2,
    facmax: 10.0,
};

/// |h lambda| from which DOPRI5 hands over to RODAS4: where its stability
/// region ends on the negative real axis (3.3), held there, the step is
/// bound by stability (Hairer's test in dopri5.f).
const HAND_OVER_AT: f64 = 3.25;

/// h max |J_ii| (`common::own_rate`) up to which DOPRI5's error estimate is
/// trusted; a step that would reach beyond it is cut to it. On `y' =
/// lambda y` the estimate exceeds the true error at any real h lambda up to
/// the stability bound, but not on a curved law: on a slip-ring motor's
/// natural curve toward breakdown (tests/physics/tolerance.rs, seed 19),
/// whose slope fell by 40 % within a step, the true error was 1.2 times
/// the estimate at h J_ii = 0.46, 8.9 times at 0.8 and 21 times at 1.0.
const OWN_RATE_BOUND: f64 = 0.8;

/// One accepted step with its dense output on `[t0, t0 + h]`. Plain data.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DenseStep<const N: usize> {
    pub t0: f64,
    pub h: f64,
    /// Hairer's `rcont` vectors: y(t0 + th h) = r0 + th (r1 + (1-th)(r2 + th (r3 + (1-th) r4))).
    pub r: [SVector<f64, N>; 5],
}

// Its t1, eval, eval_component and eval_derivative_component, like the
// stepper's restart, unstarted and counted rhs call, are shared by the three
// pairs: `impl_dense_and_stepper!` in `super`.

/// The stepper's whole state: plain data, so a snapshot is a copy.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Dopri5<const N: usize> {
    pub tol: Tolerance<N>,
    pub t: f64,
    pub y: SVector<f64, N>,
    /// f(t, y), reused as the first stage of the next step (FSAL).
    pub f: SVector<f64, N>,
    /// Step size, its bound, controller memory, work counters, stiffness watch.
    pub ctl: StepControl,
}

impl<const N: usize> Dopri5<N> {
    /// See the module constant (also where its stability region ends).
    pub const HAND_OVER_AT: f64 = HAND_OVER_AT;
    pub const STABILITY_BOUND: f64 = HAND_OVER_AT;


    /// Advance by one accepted step (rejected trials retried inside) and
    /// write it into `out` (`step` returns it instead).
    ///
    /// On error the state (t, y, f) is left as it was, and `out` too; `stats`
    /// still counts the evaluations spent. `NonFinite` reports the start time
    /// of the step.
    pub fn step_into<Sys: OdeSystem<N>>(&mut self, sys: &Sys, out: &mut DenseStep<N>) -> Result<(), StepError> {
        let t = self.t;
        let y = self.y;
        let k1 = self.f;
        // y and k1 get no check of their own (2 % of a plain run): they were
        // checked as the last step's solution and its rhs, and whatever else
        // set them, both enter this step's solution with a nonzero weight
        // (b1 != 0), whose check fails the step with the same error.
        // The error estimate is trusted only up to h max |J_ii| =
        // OWN_RATE_BOUND: a longer step is cut to it (asked only where the
        // mode's bound on the rate lets a step reach it).
        let capped = self.ctl.h.abs() * self.ctl.rate_bound >= OWN_RATE_BOUND
            && self.ctl.cap(OWN_RATE_BOUND / sys.own_rate(&self.tol, t, &y, &k1));
        // Stages 2 to 6 are read only by the right-hand side, the error
        // estimate only where it steers (among the read components).
        let read = Sys::STATES_READ;
        debug_assert!(common::steering_is_read(&self.tol, read), "a steering component the right-hand side does not read");
        loop {
            let h = self.ctl.trial(t)?;
            let k2 = self.rhs(sys, t + C2 * h, &common::stage_read(read, &y, h, [A21], [&k1]))?;
            let k3 = self.rhs(
                sys,
                t + C3 * h,
                &common::stage_read(read, &y, h, [A31, A32], [&k1, &k2]),
            )?;
            let k4 = self.rhs(
                sys,
                t + C4 * h,
                &common::stage_read(read, &y, h, [A41, A42, A43], [&k1, &k2, &k3]),
            )?;
            let k5 = self.rhs(
                sys,
                t + C5 * h,
                &common::stage_read(read, &y, h, [A51, A52, A53, A54], [&k1, &k2, &k3, &k4]),
            )?;
            let t1 = t + h;
            let y6 = common::stage_read(read, &y, h, [A61, A62, A63, A64, A65], [&k1, &k2, &k3, &k4, &k5]);
            let k6 = self.rhs(sys, t1, &y6)?;
            let y1 = common::stage(&y, h, [A71, A73, A74, A75, A76], [&k1, &k3, &k4, &k5, &k6]);
            if !common::all_finite(&y1) {
                // Finite stages can still overflow in the sum; same failure for the caller.
                return Err(StepError::NonFinite { t });
            }
            let k7 = self.rhs(sys, t1, &y1)?;

            let e = common::lin_comb_read(
                read,
                [E1 * h, E3 * h, E4 * h, E5 * h, E6 * h, E7 * h],
                [&k1, &k3, &k4, &k5, &k6, &k7],
            );
            let err = common::rms(&self.tol, &e, &y, &y1);

            if self.ctl.judge(&CONTROL, err, h) {
                self.ctl.stay_within_reach(sys, (&y, &k1), (&y1, &k7));
                // Hairer's stiffness test: k7 - k6 = f(y1) - f(y6) ~ J (y1 - y6).
                let h_lambda = if self.ctl.stiffness_test_due() {
                    common::h_lambda(&self.tol, h, &k7, &k6, &y1, &y6)
                } else {
                    0.0
                };
                // A step cut to the bound is held back as much as one at the
                // stability bound: a long stretch of them goes to RODAS4.
                self.ctl.watch_explicit(if capped { HAND_OVER_AT } else { h_lambda }, HAND_OVER_AT);
                let ydiff = y1 - y;
                let bspl = k1 * h - ydiff;
                let r = [
                    y,
                    ydiff,
                    bspl,
                    ydiff - k7 * h - bspl,
                    common::lin_comb(
                        [D1 * h, D3 * h, D4 * h, D5 * h, D6 * h, D7 * h],
                        [&k1, &k3, &k4, &k5, &k6, &k7],
                    ),
                ];
                self.t = t1;
                self.y = y1;
                self.f = k7;
                *out = DenseStep { t0: t, h, r };
                return Ok(());
            }
            let h_lambda = common::h_lambda(&self.tol, h, &k7, &k6, &y1, &y6);
            self.ctl.watch_rejected(sys, &self.tol, t, &y, &k1, h, h_lambda, HAND_OVER_AT);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::solver::Stats;
    use crate::solver::roots::bracketed_root;
    use std::f64::consts::{FRAC_PI_2, PI};

    use crate::solver::fixtures::*;

    fn run_oscillator(rel: f64, periods: f64) -> (f64, f64, Stats) {
        crate::solver::fixtures::run_oscillator::<Dopri5<2>>(rel, periods)
    }

    #[test]
    fn steps_end_within_half_the_reach_at_their_ends() {
        // Held to half the reach where they start, the steps toward the
        // pole end at the reach (ratio 1); the shrink of the last step
        // carried on holds them near half of it.
        let worst = step_over_reach_at_its_end::<Dopri5<1>>();
        assert!(worst < 0.62, "a step ended at {worst:.2} of the reach at its end");
    }

    #[test]
    fn a_run_restored_where_the_reach_cuts_its_steps_goes_on_alike() {
        // Fails if the restored controller took the reach at its start as
        // unbounded instead of asking it again (tried).
        assert_restored_toward_the_pole_goes_on_alike::<Dopri5<1>>();
    }

    #[test]
    fn tableau_is_consistent_and_5th_order() {
        // Row sums equal the nodes; b satisfies the quadrature conditions to order 5
        // and b_hat = b - e to order 4 (independent of the coded integrator).
        let rows: [(f64, &[f64]); 6] = [
            (C2, &[A21]),
            (C3, &[A31, A32]),
            (C4, &[A41, A42, A43]),
            (C5, &[A51, A52, A53, A54]),
            (1.0, &[A61, A62, A63, A64, A65]),
            (1.0, &[A71, 0.0, A73, A74, A75, A76]),
        ];
        for (c, a) in rows {
            assert!((a.iter().sum::<f64>() - c).abs() < 1e-14);
        }
        let c = [0.0, C2, C3, C4, C5, 1.0, 1.0];
        let b = [A71, 0.0, A73, A74, A75, A76, 0.0];
        let e = [E1, 0.0, E3, E4, E5, E6, E7];
        for k in 1..=5 {
            let q: f64 = (0..7).map(|i| b[i] * c[i].powi(k - 1)).sum();
            assert!((q - 1.0 / k as f64).abs() < 1e-14, "b order {k}");
        }
        for k in 1..=4 {
            let q: f64 = (0..7).map(|i| (b[i] - e[i]) * c[i].powi(k - 1)).sum();
            assert!((q - 1.0 / k as f64).abs() < 1e-14, "b_hat order {k}");
        }
    }

    #[test]
    fn exponential_decay() {
        for rel in [1e-6, 1e-10] {
            let mut s = Dopri5::restart(
                tol(rel, rel),
                &Decay,
                0.0,
                SVector::<f64, 1>::new(1.0),
                f64::INFINITY,
                None,
                Stats::default(),
            );
            integrate(&mut s, &Decay, 5.0, |_| {});
            let err = (s.y[0] - (-5.0f64).exp()).abs();
            assert!(
                err < 100.0 * rel * (-5.0f64).exp() + rel,
                "rel {rel}: err {err}"
            );
            assert_eq!(s.t, 5.0);
        }
    }

    #[test]
    fn harmonic_oscillator_many_periods() {
        for rel in [1e-6, 1e-10] {
            let (err, dense_err, st) = run_oscillator(rel, 20.0);
            eprintln!("dopri5 oscillator 20 periods rel {rel:e}: max node err {err:.3e}, max dense err {dense_err:.3e}, rhs {} acc {} rej {}",
                st.rhs_evals, st.accepted, st.rejected);
            assert!(err < 100.0 * rel, "rel {rel}: err {err}");
        }
    }

    #[test]
    fn dense_output_matches_exact_solution_inside_steps() {
        for rel in [1e-6, 1e-10] {
            let (node_err, dense_err, _) = run_oscillator(rel, 5.0);
            // The 4th-order interpolant adds an error of the step's own size,
            // not more: compare with the global error at the nodes.
            assert!(
                dense_err < 10.0 * node_err.max(rel),
                "rel {rel}: dense {dense_err} vs nodes {node_err}"
            );
        }
        // Ends reproduce the step exactly / to rounding.
        let w = 2.0 * PI;
        let sys = Oscillator { w };
        let mut s = Dopri5::restart(
            tol(1e-8, 1e-8),
            &sys,
            0.0,
            osc_exact(w, 0.0),
            0.1,
            None,
            Stats::default(),
        );
        let y0 = s.y;
        let d = s.step(&sys).unwrap();
        assert_eq!(d.eval(d.t0), y0);
        assert!((d.eval(d.t1()) - s.y).amax() < 1e-15);
        for i in 0..2 {
            for th in [0.0, 0.3, 0.7, 1.0] {
                let t = d.t0 + th * d.h;
                assert!((d.eval_component(i, t) - d.eval(t)[i]).abs() < 1e-15);
            }
        }
        assert!(d.eval_component(2, d.t0).is_nan());
    }

    #[test]
    fn dense_derivative_matches_rhs() {
        let w = 2.0 * PI;
        let sys = Oscillator { w };
        let mut s = Dopri5::restart(
            tol(1e-10, 1e-10),
            &sys,
            0.0,
            osc_exact(w, 0.0),
            f64::INFINITY,
            None,
            Stats::default(),
        );
        let mut worst: f64 = 0.0;
        integrate(&mut s, &sys, 2.0, |d| {
            for th in [0.0, 0.2, 0.5, 0.8, 1.0] {
                let t = d.t0 + th * d.h;
                let exact = sys.rhs(t, &osc_exact(w, t));
                for i in 0..2 {
                    worst = worst.max((d.eval_derivative_component(i, t) - exact[i]).abs() / w);
                }
            }
        });
        assert!(worst < 1e-7, "slope error {worst}");
    }

    #[test]
    fn too_large_first_step_is_rejected_and_retried() {
        let w = 2.0 * PI;
        let sys = Oscillator { w };
        let mut s = Dopri5::restart(
            tol(1e-8, 1e-8),
            &sys,
            0.0,
            osc_exact(w, 0.0),
            f64::INFINITY,
            Some(0.5),
            Stats::default(),
        );
        let d = s.step(&sys).unwrap();
        assert!(s.ctl.stats.rejected >= 1);
        assert_eq!(s.ctl.stats.accepted, 1);
        assert!(d.h < 0.5);
        // Right after a rejection the proposal must not grow.
        assert!(s.ctl.h <= d.h, "h grew after rejection: {} > {}", s.ctl.h, d.h);
        assert!(!s.ctl.last_rejected);
        let err = (s.y - osc_exact(w, s.t)).amax();
        assert!(err < 1e-7, "accepted step error {err}");
        // One eval for f at restart, six per trial.
        assert_eq!(
            s.ctl.stats.rhs_evals,
            1 + 6 * (s.ctl.stats.accepted + s.ctl.stats.rejected)
        );
    }

    #[test]
    fn step_count_drops_as_tolerance_loosens() {
        let mut prev = u64::MAX;
        let mut counts = Vec::new();
        for rel in [1e-12, 1e-10, 1e-8, 1e-6, 1e-4] {
            let (_, _, st) = run_oscillator(rel, 3.0);
            counts.push(st.accepted);
            assert!(
                st.accepted < prev,
                "rel {rel}: {} steps, not fewer than {prev}",
                st.accepted
            );
            prev = st.accepted;
        }
        // 5th order: 100x looser tolerance should cut the steps by about 100^(1/5) = 2.5.
        let ratio = counts[1] as f64 / counts[2] as f64;
        assert!(
            (1.8..3.5).contains(&ratio),
            "step ratio {ratio} for {counts:?}"
        );
    }

    #[test]
    fn first_zero_of_cos_from_dense_output() {
        let sys = Oscillator { w: 1.0 };
        let mut s = Dopri5::restart(
            tol(1e-12, 1e-12),
            &sys,
            0.0,
            osc_exact(1.0, 0.0),
            f64::INFINITY,
            None,
            Stats::default(),
        );
        loop {
            let x0 = s.y[0];
            let d = s.step(&sys).unwrap();
            let x1 = s.y[0];
            if x0 > 0.0 && x1 <= 0.0 {
                let t = bracketed_root(|t| d.eval_component(0, t), d.t0, d.t1(), x0, x1);
                assert!(
                    (t - FRAC_PI_2).abs() < 1e-12,
                    "zero at {t}, off by {:e}",
                    t - FRAC_PI_2
                );
                break;
            }
            assert!(s.t < 3.0);
        }
    }

    #[test]
    fn stats_add_up() {
        let w = 2.0 * PI;
        let sys = Oscillator { w };
        let carried = Stats {
            rhs_evals: 100,
            accepted: 10,
            rejected: 3,
        };
        let mut s = Dopri5::restart(
            tol(1e-7, 1e-7),
            &sys,
            0.0,
            osc_exact(w, 0.0),
            f64::INFINITY,
            None,
            carried,
        );
        assert_eq!(s.ctl.stats.rhs_evals, 102, "restart with hinit costs 2");
        integrate(&mut s, &sys, 4.0, |_| {});
        let st = s.ctl.stats;
        let trials = (st.accepted - 10) + (st.rejected - 3);
        assert_eq!(st.rhs_evals, 102 + 6 * trials);
        // A restart with a hint costs one eval and keeps counting.
        let s2 = Dopri5::restart(s.tol, &sys, s.t, s.y, s.ctl.h_max, Some(s.ctl.h), s.ctl.stats);
        assert_eq!(s2.ctl.stats.rhs_evals, st.rhs_evals + 1);
        assert_eq!(s2.f, s.f);
    }

    #[test]
    fn h_max_bounds_every_step() {
        let sys = Decay;
        let mut s = Dopri5::restart(
            tol(1e-4, 1e-4),
            &sys,
            0.0,
            SVector::<f64, 1>::new(1.0),
            0.05,
            Some(1.0),
            Stats::default(),
        );
        assert!(s.ctl.h <= 0.05);
        integrate(&mut s, &sys, 2.0, |d| assert!(d.h <= 0.05 * (1.0 + 1e-15)));
    }

    /// A quadrature riding along must not steer the step.
    struct OscWithQuadrature;
    impl OdeSystem<3> for OscWithQuadrature {
        fn rhs(&self, t: f64, y: &SVector<f64, 3>) -> SVector<f64, 3> {
            let o = Oscillator { w: 2.0 * PI }.rhs(t, &SVector::<f64, 2>::new(y[0], y[1]));
            SVector::<f64, 3>::new(o[0], o[1], 1e6 * (50.0 * t).sin())
        }
    }

    #[test]
    fn components_outside_the_norm_do_not_steer() {
        let w = 2.0 * PI;
        let sys2 = Oscillator { w };
        let mut a = Dopri5::restart(
            tol(1e-8, 1e-8),
            &sys2,
            0.0,
            osc_exact(w, 0.0),
            f64::INFINITY,
            Some(1e-3),
            Stats::default(),
        );
        integrate(&mut a, &sys2, 2.0, |_| {});
        let mut t3 = tol::<3>(1e-8, 1e-8);
        t3.in_norm[2] = false;
        let mut b = Dopri5::restart(
            t3,
            &OscWithQuadrature,
            0.0,
            SVector::<f64, 3>::new(1.0, 0.0, 0.0),
            f64::INFINITY,
            Some(1e-3),
            Stats::default(),
        );
        integrate(&mut b, &OscWithQuadrature, 2.0, |_| {});
        assert_eq!(a.ctl.stats, b.ctl.stats);
        assert_eq!(a.y[0], b.y[0]);
    }

    struct NanAfter(f64);
    impl OdeSystem<1> for NanAfter {
        fn rhs(&self, t: f64, y: &SVector<f64, 1>) -> SVector<f64, 1> {
            if t > self.0 {
                SVector::<f64, 1>::new(f64::NAN)
            } else {
                -y
            }
        }
    }

    #[test]
    fn non_finite_rhs_is_an_error_and_leaves_the_state() {
        let sys = NanAfter(0.5);
        let mut s = Dopri5::restart(
            tol(1e-6, 1e-6),
            &sys,
            0.0,
            SVector::<f64, 1>::new(1.0),
            0.1,
            Some(0.1),
            Stats::default(),
        );
        let mut last = s;
        loop {
            match s.step(&sys) {
                Ok(_) => last = s,
                Err(e) => {
                    assert_eq!(e, StepError::NonFinite { t: last.t });
                    assert_eq!((s.t, s.y, s.f), (last.t, last.y, last.f));
                    break;
                }
            }
            assert!(s.t < 1.0, "NaN never noticed");
        }
        // NaN in the initial state or in f(t0) too.
        let mut s = Dopri5::restart(
            tol(1e-6, 1e-6),
            &Decay,
            0.0,
            SVector::<f64, 1>::new(f64::NAN),
            1.0,
            None,
            Stats::default(),
        );
        assert_eq!(s.step(&Decay), Err(StepError::NonFinite { t: 0.0 }));
        let mut s = Dopri5::restart(
            tol(1e-6, 1e-6),
            &NanAfter(-1.0),
            0.0,
            SVector::<f64, 1>::new(1.0),
            1.0,
            None,
            Stats::default(),
        );
        assert!(s.ctl.h > 0.0 && s.ctl.h.is_finite());
        assert_eq!(
            s.step(&NanAfter(-1.0)),
            Err(StepError::NonFinite { t: 0.0 })
        );
    }

    /// y' = y^2, y(0) = 1: y = 1/(1-t) blows up at t = 1.
    struct BlowUp;
    impl OdeSystem<1> for BlowUp {
        fn rhs(&self, _t: f64, y: &SVector<f64, 1>) -> SVector<f64, 1> {
            SVector::<f64, 1>::new(y[0] * y[0])
        }
    }

    #[test]
    fn singularity_and_garbage_tolerance_end_in_errors_not_loops() {
        let mut s = Dopri5::restart(
            tol(1e-8, 1e-8),
            &BlowUp,
            0.0,
            SVector::<f64, 1>::new(1.0),
            f64::INFINITY,
            None,
            Stats::default(),
        );
        let mut n = 0;
        let e = loop {
            match s.step(&BlowUp) {
                Ok(_) => n += 1,
                Err(e) => break e,
            }
            assert!(n < 100_000, "no error near the singularity");
        };
        // The discrete solution may step a hair past t = 1 before y overflows.
        assert!((s.t - 1.0).abs() < 1e-3, "stopped at {}", s.t);
        assert!(
            matches!(
                e,
                StepError::StepSizeUnderflow { .. } | StepError::NonFinite { .. }
            ),
            "{e:?}"
        );

        // NaN tolerance: every trial fails, h shrinks geometrically to underflow.
        let mut bad = tol::<1>(f64::NAN, 1e-6);
        bad.abs[0] = f64::NAN;
        let mut s = Dopri5::restart(
            bad,
            &Decay,
            1.0,
            SVector::<f64, 1>::new(1.0),
            1.0,
            Some(0.1),
            Stats::default(),
        );
        let r = s.step(&Decay);
        assert!(
            matches!(r, Err(StepError::StepSizeUnderflow { t, .. }) if t == 1.0),
            "{r:?} {:?}",
            s.ctl.stats
        );
        assert!(s.ctl.stats.rejected < 100);
        // NaN h and h_max from the outside.
        let mut s = Dopri5::restart(
            tol(1e-6, 1e-6),
            &Decay,
            0.0,
            SVector::<f64, 1>::new(1.0),
            f64::NAN,
            Some(f64::NAN),
            Stats::default(),
        );
        assert!(s.ctl.h > 0.0 && s.ctl.h_max == f64::INFINITY);
        s.ctl.h = f64::NAN;
        assert!(matches!(
            s.step(&Decay),
            Err(StepError::StepSizeUnderflow { .. })
        ));
    }

    #[test]
    fn zero_abs_tolerance_at_zero_state_is_fine() {
        // y = 0 stays 0 exactly: error 0 against scale 0 must not be NaN.
        let mut s = Dopri5::restart(
            tol(1e-6, 0.0),
            &Decay,
            0.0,
            SVector::<f64, 1>::new(0.0),
            1.0,
            Some(0.1),
            Stats::default(),
        );
        for _ in 0..5 {
            s.step(&Decay).unwrap();
        }
        assert_eq!(s.y[0], 0.0);
        assert_eq!(s.ctl.stats.rejected, 0);
    }

    #[test]
    fn backward_integration_with_negative_hint() {
        let mut s = Dopri5::restart(
            tol(1e-9, 1e-9),
            &Decay,
            1.0,
            SVector::<f64, 1>::new((-1.0f64).exp()),
            1.0,
            Some(-0.1),
            Stats::default(),
        );
        while s.t > 0.0 {
            if s.t + s.ctl.h < 0.0 {
                s.ctl.h = -s.t;
            }
            let d = s.step(&Decay).unwrap();
            assert!(d.h < 0.0);
        }
        assert!((s.y[0] - 1.0).abs() < 1e-7);
    }

    /// y' = -L (y - cos t): its own rate is L everywhere; it counts how
    /// often the stepper asks, and may say a bound on the rate.
    struct Relaxing {
        rate: f64,
        bound: f64,
        asked: std::cell::Cell<u32>,
    }
    impl OdeSystem<1> for Relaxing {
        fn rhs(&self, t: f64, y: &SVector<f64, 1>) -> SVector<f64, 1> {
            SVector::<f64, 1>::new(-self.rate * (y[0] - t.cos()))
        }
        fn jacobian_diagonal(&self, _t: f64, _y: &SVector<f64, 1>, _f: &SVector<f64, 1>) -> SVector<f64, 1> {
            self.asked.set(self.asked.get() + 1);
            SVector::<f64, 1>::new(-self.rate)
        }
        fn own_rate_bound(&self) -> f64 {
            self.bound
        }
    }

    /// Where the error control alone would take longer steps (a loose
    /// tolerance on a slow forcing), no step goes beyond h L = OWN_RATE_BOUND,
    /// and the cut steps count as held back, toward the hand-over to RODAS4.
    /// A system whose bound on the rate keeps every step below it is not asked.
    #[test]
    fn steps_stay_within_the_own_rate_bound() {
        let sys = Relaxing { rate: 40.0, bound: f64::INFINITY, asked: Default::default() };
        let mut s = Dopri5::restart(tol(1e-3, 1e-3), &sys, 0.0, SVector::<f64, 1>::new(1.0), 1.0, None, Stats::default());
        let (mut longest, mut at_bound) = (0.0f64, 0);
        integrate(&mut s, &sys, 2.0, |d| {
            longest = longest.max(d.h * sys.rate);
            at_bound += usize::from(d.h * sys.rate >= OWN_RATE_BOUND * (1.0 - 1e-12));
        });
        assert!(longest <= OWN_RATE_BOUND * (1.0 + 1e-15), "h L = {longest}");
        assert!(at_bound > 40, "{at_bound} steps at the bound: the test does not reach it");
        assert!(s.ctl.watch.held >= crate::solver::control::STIFF_AFTER, "cut steps count as held: {:?}", s.ctl.watch);
        assert!(sys.asked.get() > 0);

        let quiet = Relaxing { rate: 40.0, bound: 40.0, asked: Default::default() };
        let mut s = Dopri5::restart(tol(1e-3, 1e-3), &quiet, 0.0, SVector::<f64, 1>::new(1.0), OWN_RATE_BOUND / 80.0, None, Stats::default());
        integrate(&mut s, &quiet, 0.5, |_| {});
        assert_eq!(quiet.asked.get(), 0, "h_max L = {} cannot reach the bound", OWN_RATE_BOUND / 2.0);
    }

    #[test]
    fn snapshot_is_a_copy() {
        let w = 2.0 * PI;
        let sys = Oscillator { w };
        let mut s = Dopri5::restart(
            tol(1e-8, 1e-8),
            &sys,
            0.0,
            osc_exact(w, 0.0),
            f64::INFINITY,
            None,
            Stats::default(),
        );
        s.step(&sys).unwrap();
        let snap = s;
        let d1 = s.step(&sys).unwrap();
        let mut r = snap;
        let d2 = r.step(&sys).unwrap();
        assert_eq!(d1, d2);
        assert_eq!(s, r);
    }
}
