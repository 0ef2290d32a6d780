//! The stiff modes (issue 12, part 1) against independent truth. The steep
//! smoothed brake (J1 = 0.0126, c1 = 600: |lambda| ~ c1 Mmax / J1 ~ 1e6 at
//! low sliding speed) runs on RODAS4 where it is stiff, and must give
//! - the constant-brake closed form (docs/model.md §6) where the steep pulse is a
//!   constant brake: both flanks steep, at sliding speeds far from both;
//! - the peak and the stop time of a reference of our own: DOPRI5 at 1e-12
//!   with steps of at most 20 us on the sliding equations written out here;
//! - and a long quiet run of 1e6 s in one call, which the step budget used
//!   to end at 2.6e5 s, completes on the implicit pair.

use movable_bridge_powertrain::model::brake::BrakeCurve;
use movable_bridge_powertrain::model::params::{BrakeLaw, LoadCase, Parameters};
use movable_bridge_powertrain::solver::roots::bracketed_root;
use movable_bridge_powertrain::solver::{Dopri5, OdeSystem, SVector, Stats, Tolerance};
use movable_bridge_powertrain::{Event, Inputs, Simulation};

fn steep(c2: f64) -> Parameters {
    let mut p = Parameters { load_case: LoadCase::BrakingAtFullSpeed, j1: 0.0126, ..Parameters::default() };
    p.brake.law = BrakeLaw::Smoothed;
    p.brake.c1 = 600.0;
    p.brake.c2 = c2;
    p
}

/// The damped oscillator of the spring torque from `mk0` (at rest) towards `mk_eq`.
fn oscillator(mk0: f64, mk_eq: f64, omega: f64, zeta: f64, t: f64) -> f64 {
    let a = mk0 - mk_eq;
    let wd = omega * (1.0 - zeta * zeta).sqrt();
    mk_eq + (-zeta * omega * t).exp() * (a * (wd * t).cos() + zeta * omega * a / wd * (wd * t).sin())
}

#[test]
fn steep_pulse_follows_the_constant_brake_closed_form_where_it_is_flat() {
    let p = steep(600.0);
    let curve = BrakeCurve::new(&p.brake, p.wn);
    let omega = (p.k / p.j1 + p.k / p.j2).sqrt();
    let zeta = (p.c / p.j1 + p.c / p.j2) / (2.0 * omega);
    let e = p.j2 / (p.j1 + p.j2);
    let mk_eq = -e * p.brake.mmax + (1.0 - e) * p.m2;
    // Speeds at which the pulse is flat: its largest departure from Mmax
    // there bounds the departure of the spring torque (twice, for the
    // overshoot of the response), on top of the tolerance.
    let (v_lo, v_hi) = (20.0, p.wn - 20.0);
    let flat = (0..=1000)
        .map(|i| v_lo + (v_hi - v_lo) * i as f64 / 1000.0)
        .map(|v| (curve.torque(v) - p.brake.mmax).abs())
        .fold(0.0, f64::max);
    for tol in [1e-5, 1e-6] {
        let mut s = Simulation::new(p, 0.0, Some(tol), Inputs::default()).unwrap();
        let (mut worst, mut n, mut t) = (0.0f64, 0, 0.0);
        while s.outputs().w1 > v_lo {
            t += 1e-3;
            s.advance(t, &mut |_| {}).unwrap();
            if s.outputs().w1 < v_hi && s.outputs().w1 > v_lo {
                worst = worst.max((s.outputs().spring_torque - oscillator(p.m2, mk_eq, omega, zeta, t)).abs());
                n += 1;
            }
        }
        let bound = 2.0 * flat + 10.0 * tol * p.brake.mmax;
        eprintln!("steep flat pulse, tol {tol:e}: {n} points, worst {worst:.2e} N.m (bound {bound:.2e}, pulse departs {flat:.1e})");
        assert!(n > 20 && worst <= bound, "tol {tol:e}: {worst:e} > {bound:e}");
    }
}

/// J1 sliding forward under the steep pulse (clipped at zero below its
/// window), J2 on the spring-damper: the equations of docs/model.md §1 and §4
/// written out on their own, not the FMU's code.
struct Sliding {
    p: Parameters,
    curve: BrakeCurve,
}
impl OdeSystem<4> for Sliding {
    fn rhs(&self, _t: f64, y: &SVector<f64, 4>) -> SVector<f64, 4> {
        // (phi1, w1, phi2, w2)
        let p = &self.p;
        let ms = p.k * (y[0] - y[2]) + p.c * (y[1] - y[3]);
        let mb = self.curve.torque(y[1]);
        SVector::<f64, 4>::new(y[1], (-mb - ms) / p.j1, y[3], (ms - p.m2) / p.j2)
    }
}

/// (peak spring torque, time of the stop w1 = 0) of the reference.
fn reference(p: Parameters) -> (f64, f64) {
    let sys = Sliding { p, curve: BrakeCurve::new(&p.brake, p.wn) };
    let tol = Tolerance { rel: 1e-12, abs: SVector::<f64, 4>::repeat(1e-12), in_norm: [true; 4] };
    let y0 = SVector::<f64, 4>::new(p.m2 / p.k, p.wn, 0.0, p.wn);
    let mut s = Dopri5::restart(tol, &sys, 0.0, y0, 2e-5, None, Stats::default());
    let mut peak = (p.k * (y0[0] - y0[2])).abs();
    loop {
        let d = s.step(&sys).expect("reference step");
        for i in 0..=8 {
            let y = d.eval(d.t0 + d.h * i as f64 / 8.0);
            peak = peak.max((p.k * (y[0] - y[2])).abs());
        }
        if s.y[1] <= 0.0 {
            let t_stop = bracketed_root(|t| d.eval_component(1, t), d.t0, d.t1(), d.eval_component(1, d.t0), s.y[1]);
            return (peak, t_stop);
        }
        assert!(s.t < 10.0, "the reference never stops");
    }
}

#[test]
fn steep_brake_peak_and_stop_time_match_a_reference_of_our_own() {
    let p = steep(Parameters::default().brake.c2);
    let (peak_ref, stop_ref) = reference(p);
    for tol in [1e-5, 1e-6, 1e-8] {
        let mut s = Simulation::new(p, 0.0, Some(tol), Inputs::default()).unwrap();
        let mut stop = None;
        let mut implicit = 0;
        for i in 1..=1000 {
            s.advance(i as f64 * 1e-3, &mut |e| {
                if let (Event::BrakeHeld { t, .. }, None) = (e, stop) {
                    stop = Some(*t);
                }
            })
            .unwrap();
            implicit += usize::from(s.stepping_method() == "RODAS4");
            if stop.is_some() {
                break;
            }
        }
        let stop = stop.expect("the brake stops J1");
        let peak = s.outputs().peak_spring_torque;
        let (e_peak, e_stop) = ((peak - peak_ref).abs() / peak_ref, (stop - stop_ref).abs() / stop_ref);
        eprintln!(
            "steep brake tol {tol:e}: peak {peak} (reference {peak_ref}, {:.2} tol), stop {stop} s (reference {stop_ref}, {:.2} tol), {implicit} ms on RODAS4",
            e_peak / tol,
            e_stop / tol
        );
        assert!(implicit > 0, "tol {tol:e}: the stiff stretch did not run on RODAS4");
        assert!(e_peak <= 10.0 * tol, "tol {tol:e}: peak off by {e_peak:e}");
        assert!(e_stop <= 10.0 * tol, "tol {tol:e}: stop time off by {e_stop:e}");
    }
}

#[test]
fn a_million_seconds_in_one_call_completes_on_the_implicit_pair() {
    let p = Parameters::default();
    let mut s = Simulation::new(p, 0.0, None, Inputs::default()).unwrap();
    s.advance(1e6, &mut |_| {}).expect("1e6 s in one advance");
    assert_eq!(s.time(), 1e6);
    assert_eq!(s.stepping_method(), "RODAS4");
    // Constant drive: once the vibration has died out the bridge accelerates
    // as one rigid body, (M1 - M2) / (J1 + J2), from w = 0 at t = 0, and the
    // shaft carries M2 plus J2's share of the acceleration torque.
    let a = (p.m1 - p.m2) / (p.j1 + p.j2);
    let o = s.outputs();
    assert!((o.w2 - a * 1e6).abs() <= 1e-6 * a * 1e6, "w2 {} vs {}", o.w2, a * 1e6);
    let ms = p.m2 + p.j2 * a;
    assert!((o.shaft_torque - ms).abs() <= 1e-5 * ms, "shaft torque {} vs {ms}", o.shaft_torque);
    assert!(s.stats().accepted < 20_000, "{:?}", s.stats());
}

#[test]
fn snapshots_taken_on_the_implicit_path_continue_bit_for_bit() {
    // Mid-slide on RODAS4 (steep brake), and far into a quiet run.
    for (p, tol, dt, t_end) in [(steep(1.0), 1e-5, 1e-3, 2.5), (steep(1.0), 1e-8, 1e-3, 2.5), (Parameters::default(), 1e-6, 10.0, 1e5)] {
        let mut a = Simulation::new(p, 0.0, Some(tol), Inputs::default()).unwrap();
        // The first communication point on the implicit path.
        let mut t_snap = 0.0;
        while a.stepping_method() != "RODAS4" {
            t_snap += dt;
            assert!(t_snap < 0.4 * t_end, "tol {tol:e}: never on RODAS4");
            a.advance(t_snap, &mut |_| {}).unwrap();
        }
        let mut bytes = Vec::new();
        a.serialize(&mut bytes);
        assert_eq!(bytes.len(), a.serialized_size());
        let mut b = Simulation::deserialize(&bytes, &p).expect("own state");
        assert_eq!(b.stepping_method(), "RODAS4", "the snapshot carries the method");
        let (mut ea, mut eb) = (Vec::new(), Vec::new());
        for i in 1..=50 {
            let t = t_snap + (t_end - t_snap) * i as f64 / 50.0;
            a.advance(t, &mut |e| ea.push(*e)).unwrap();
            b.advance(t, &mut |e| eb.push(*e)).unwrap();
            assert_eq!(a.outputs(), b.outputs(), "tol {tol:e}, t = {t}");
        }
        assert_eq!(ea, eb, "the same events");
        assert_eq!(a.stats(), b.stats());
    }
}

#[test]
fn a_quiet_stretch_that_rodas4_cannot_lengthen_goes_back_after_three_steps() {
    use movable_bridge_powertrain::model::params::DriveLaw;
    // The openings settle at constant speed: DOP853, bound by its h_max (an
    // eighth of a period) while it wanted far longer steps, hands the quiet
    // stretch over; but at tight tolerances RODAS4, of order 4, takes no
    // longer steps than that, so it hands back after three of them (it took
    // 15 before, at the explicit pair's stability test's count). Which
    // tolerances hand over depends on the error weights: three laws at
    // three tolerances, all of them in the count.
    let mut stretches = Vec::new();
    for drive in [DriveLaw::Constant, DriveLaw::SquirrelCage, DriveLaw::SlipRing] {
        for tol in [1e-8, 1e-9, 1e-10] {
            let p = Parameters { drive, ..Parameters::default() };
            let mut s = Simulation::new(p, 0.0, Some(tol), Inputs::default()).unwrap();
            let (mut current, mut last) = (None, s.stats().accepted);
            // Steps of 10 ms and more: at most one a millisecond, taken by
            // the pair in use at its start.
            for i in 1..=10_000 {
                let on_rodas = s.stepping_method() == "RODAS4";
                s.advance(i as f64 * 1e-3, &mut |_| {}).unwrap();
                let accepted = s.stats().accepted;
                if on_rodas {
                    *current.get_or_insert(0) += accepted - last;
                } else if let Some(n) = current.take() {
                    stretches.push(n);
                }
                last = accepted;
            }
        }
    }
    eprintln!("openings at 1e-8 ... 1e-10: RODAS4 stretches of {stretches:?} steps");
    assert!(!stretches.is_empty(), "a quiet stretch was handed over");
    assert!(stretches.iter().all(|&n| n <= 3), "{stretches:?}");
}
