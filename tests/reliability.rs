//! Reliability (issue 5): the model refuses what is outside its domain with a
//! message that names the variable, its value and the rule; random valid
//! parameter sets run, balance their energy and stay finite; corrupt states
//! are refused; runs on many threads are bit-identical to runs alone.
//!
//! This file exercises the Rust API only (`Parameters`, `Simulation`); the
//! FMI C API has its own sections further down once it exists.

use movable_bridge_powertrain::model::params::{BrakeData, BrakeLaw, Direction, DriveLaw, LoadCase, MotorData, Parameters};
use movable_bridge_powertrain::model::powertrain::{BrakeMode, E_BRAKE, E_DAMPER, E_DRIVE, E_LOAD};
use movable_bridge_powertrain::simulation::STEP_BUDGET;
use movable_bridge_powertrain::{Event, Inputs, Outputs, ParamError, Simulation};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestCaseError, TestRng, TestRunner};
use std::time::{Duration, Instant};

// ---------------------------------------------------------------------------
// 1. Parameter domains, both sides of every boundary (Parameters::validate)
// ---------------------------------------------------------------------------

/// One real parameter of the set: its FMU name and how to set it.
struct Field {
    name: &'static str,
    set: fn(&mut Parameters, f64),
}

macro_rules! field {
    ($name:expr, $p:ident => $place:expr) => {
        Field { name: $name, set: |$p: &mut Parameters, v: f64| $place = v }
    };
}

fn fields() -> Vec<Field> {
    vec![
        field!("J1", p => p.j1),
        field!("J2", p => p.j2),
        field!("k", p => p.k),
        field!("c", p => p.c),
        field!("M1", p => p.m1),
        field!("M2", p => p.m2),
        field!("wn", p => p.wn),
        field!("w0", p => p.w0),
        field!("motor.Mst", p => p.motor.mst),
        field!("motor.Mbd", p => p.motor.mbd),
        field!("motor.sb", p => p.motor.sb),
        field!("motor.sn", p => p.motor.sn),
        field!("motor.b0", p => p.motor.b0),
        field!("motor.b1", p => p.motor.b1),
        field!("brake.Mmax", p => p.brake.mmax),
        field!("brake.Mhold", p => p.brake.mhold),
        field!("brake.c1", p => p.brake.c1),
        field!("brake.c2", p => p.brake.c2),
    ]
}

fn field(name: &str) -> Field {
    fields().into_iter().find(|f| f.name == name).unwrap_or_else(|| panic!("no field {name}"))
}

fn with(name: &str, v: f64) -> Parameters {
    let mut p = Parameters::default();
    (field(name).set)(&mut p, v);
    p
}

/// The refusal names `name`, prints `value` as given, and says the rule.
fn assert_refused(p: &Parameters, name: &str, value: f64, what: &str) {
    let err = match p.validate() {
        Ok(()) => panic!("{what}: {name} = {value:e} accepted"),
        Err(e) => e,
    };
    let msg = err.to_string();
    assert!(err.names().split(", ").any(|n| n == name), "{what}: error names {:?}, not {name}: {msg}", err.names());
    assert!(msg.contains(name), "{what}: message does not name {name}: {msg}");
    // The value exactly as Rust prints it (the FMU's log line uses the same text).
    assert!(msg.contains(&format!("{value}")), "{what}: message does not give the value {value}: {msg}");
    let states_rule = ["must be", "need", ">=", "<"].iter().any(|r| msg.contains(r));
    assert!(states_rule, "{what}: message does not state the rule: {msg}");
}

fn assert_accepted(p: &Parameters, what: &str) {
    if let Err(e) = p.validate() {
        panic!("{what}: refused a value inside the domain: {e}");
    }
    // Valid data must also build a run (the FMU's exitInitializationMode).
    Simulation::new(*p, 0.0, None, Inputs::default()).unwrap_or_else(|e| panic!("{what}: Simulation::new: {e}"));
}

fn next_up(x: f64) -> f64 {
    if x.is_nan() || x == f64::INFINITY {
        return x;
    }
    if x == 0.0 {
        return f64::from_bits(1);
    }
    let b = x.to_bits();
    f64::from_bits(if x > 0.0 { b + 1 } else { b - 1 })
}

fn next_down(x: f64) -> f64 {
    -next_up(-x)
}

#[test]
fn every_real_parameter_refuses_nan_and_infinities() {
    for f in fields() {
        for v in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            assert_refused(&with(f.name, v), f.name, v, "non-finite");
        }
    }
}

/// `rule > 0` (with a domain-appropriate smallest valid value).
fn check_positive(name: &str, smallest_valid: f64) {
    for v in [0.0, -0.0, -f64::MIN_POSITIVE, -1.0, f64::MIN] {
        assert_refused(&with(name, v), name, v, "must be > 0");
    }
    assert_accepted(&with(name, smallest_valid), &format!("{name} = {smallest_valid:e}"));
}

#[test]
fn inertias_stiffness_and_nominal_speed_must_be_positive() {
    check_positive("J1", 1e-12);
    check_positive("J2", 1e-12);
    check_positive("k", 1e-12);
    check_positive("wn", 1e-12);
    check_positive("brake.c1", 1e-12);
    check_positive("brake.c2", 1e-12);
    check_positive("motor.b0", 1e-12);
}

#[test]
fn non_negative_parameters_accept_zero_and_refuse_below() {
    for name in ["c", "brake.Mmax", "brake.Mhold"] {
        assert_accepted(&with(name, 0.0), &format!("{name} = 0"));
        assert_accepted(&with(name, -0.0), &format!("{name} = -0"));
        for v in [next_down(-0.0), -1e-300, -1.0] {
            assert_refused(&with(name, v), name, v, ">= 0");
        }
    }
}

#[test]
fn slip_ring_depth_b1_must_not_be_positive() {
    assert_accepted(&with("motor.b1", 0.0), "b1 = 0");
    assert_accepted(&with("motor.b1", -1e9), "b1 = -1e9");
    for v in [f64::from_bits(1), 1e-300, 3.0] {
        assert_refused(&with("motor.b1", v), "motor.b1", v, "<= 0");
    }
}

#[test]
fn finite_only_parameters_take_any_finite_value() {
    for name in ["M1", "M2", "w0"] {
        for v in [0.0, -1e6, 1e6, -f64::MIN_POSITIVE] {
            assert_accepted(&with(name, v), &format!("{name} = {v:e}"));
        }
    }
}

/// Motor data at a breakdown slip `sb`, Mbd = 19.11, and a starting torque
/// that is a fraction of the largest one without a pole.
fn motor_at(sb: f64, mst_fraction: f64) -> Parameters {
    let mut p = Parameters::default();
    p.motor.sb = sb;
    p.motor.mst = mst_fraction * mst_pole(sb, p.motor.mbd);
    p
}

/// |a1| < 2 sb  <=>  Mst < 4 Mbd sb / (1 + sb)^2 (the lower side a1 > -2 sb
/// reduces to Mst (1 - sb)^2 > 0, always true): the starting torque at which
/// the torque-slip curve gets a pole.
fn mst_pole(sb: f64, mbd: f64) -> f64 {
    4.0 * mbd * sb / ((1.0 + sb) * (1.0 + sb))
}

#[test]
fn breakdown_slip_lies_in_the_open_unit_interval() {
    for v in [0.0, -0.0, -0.1, 1.0, next_up(1.0), 2.0] {
        let p = with("motor.sb", v);
        assert_refused(&p, "motor.sb", v, "sb in (0, 1)");
    }
    assert_accepted(&motor_at(1e-9, 0.5), "sb = 1e-9");
    assert_accepted(&motor_at(next_down(1.0), 0.5), "sb = 1 - ulp");
}

#[test]
fn rated_slip_lies_in_the_half_open_unit_interval() {
    assert_accepted(&with("motor.sn", 0.0), "sn = 0");
    assert_accepted(&with("motor.sn", 0.999), "sn = 0.999");
    for v in [next_down(-0.0), -0.1, 1.0, 1.5] {
        assert_refused(&with("motor.sn", v), "motor.sn", v, "sn in [0, 1)");
    }
}

#[test]
fn starting_torque_is_positive_below_breakdown_and_free_of_a_pole() {
    let d = Parameters::default();
    // Mst > 0.
    for v in [0.0, -1.0] {
        assert_refused(&with("motor.Mst", v), "motor.Mst", v, "Mst > 0");
    }
    assert_accepted(&with("motor.Mst", 1e-9), "Mst = 1e-9");
    // Mst < Mbd: equal or above is refused, naming both.
    for v in [d.motor.mbd, next_up(d.motor.mbd), 2.0 * d.motor.mbd] {
        assert_refused(&with("motor.Mst", v), "motor.Mst", v, "Mst < Mbd");
        assert_refused(&with("motor.Mst", v), "motor.Mbd", d.motor.mbd, "Mst < Mbd");
    }
    // Mbd > 0 (and so above a positive Mst).
    for v in [0.0, -19.11] {
        assert_refused(&with("motor.Mbd", v), "motor.Mbd", v, "Mbd > 0");
    }
    // |a1| < 2 sb, at both sides, for several breakdown slips.
    for sb in [0.05, 0.2, 0.4, 0.7, 0.95] {
        assert_accepted(&motor_at(sb, 1.0 - 1e-9), &format!("sb = {sb}, Mst just below the pole"));
        let p = motor_at(sb, 1.0 + 1e-9);
        let err = p.validate().expect_err("Mst just above the pole");
        assert!(err.names().contains("motor.Mst") && err.names().contains("motor.sb"), "{err}");
        assert!(err.to_string().contains("pole"), "names the rule: {err}");
        assert!(matches!(err, ParamError::Inconsistent { .. }));
    }
}

/// The pole refusal is the log line the importer sees: it must name the
/// three motor values with the values set and the bound Mst has to keep,
/// not only |a1| and 2 sb (rounded to two decimals, "0.80 >= 0.80" at the
/// boundary).
#[test]
fn pole_refusal_names_the_motor_data_with_their_values() {
    for sb in [0.05, 0.4, 0.95] {
        let p = motor_at(sb, 1.0 + 1e-9);
        let msg = p.validate().unwrap_err().to_string();
        for (name, value) in [("motor.Mst", p.motor.mst), ("motor.Mbd", p.motor.mbd), ("motor.sb", p.motor.sb)] {
            assert!(msg.contains(&format!("{name} = {value}")), "{msg}");
        }
        assert!(msg.contains(&format!("{}", mst_pole(sb, p.motor.mbd))) || msg.contains("must be <"), "states the bound: {msg}");
    }
}

#[test]
fn every_enumeration_refuses_indices_outside_its_items() {
    for (lo, hi, f) in [
        (1, 3, (|i| LoadCase::from_index(i).is_some()) as fn(i32) -> bool),
        (1, 2, |i| Direction::from_index(i).is_some()),
        (1, 4, |i| DriveLaw::from_index(i).is_some()),
        (1, 2, |i| BrakeLaw::from_index(i).is_some()),
    ] {
        assert!(!f(lo - 1) && !f(hi + 1) && !f(i32::MIN) && !f(i32::MAX), "[{lo}, {hi}]");
        assert!((lo..=hi).all(f));
    }
}

/// A value inside the domain but so extreme that the derived scales overflow
/// (k / J1 = inf) is refused, and the message gives the values the user set,
/// not the overflowed quotient, naming both variables of the quotient.
#[test]
fn overflowing_scales_are_reported_with_the_values_set() {
    for name in ["J1", "J2"] {
        let v = next_up(0.0); // 5e-324: > 0, but k / v overflows
        let p = with(name, v);
        assert_refused(&p, name, v, "subnormal inertia");
        assert_refused(&p, "k", p.k, "subnormal inertia");
    }
    let p = with("k", f64::MAX); // k / J1 overflows
    assert_refused(&p, "k", f64::MAX, "huge k");
    assert_refused(&p, "J1", p.j1, "huge k");
    let p = Parameters { k: 1e300, j1: 1.0, j2: 1e10, ..Parameters::default() }; // only k J2 overflows
    assert_refused(&p, "k", 1e300, "k J2 overflows");
    assert_refused(&p, "J2", 1e10, "k J2 overflows");
}

// ---------------------------------------------------------------------------
// Shared: the energy balance and a guard against livelocks
// ---------------------------------------------------------------------------

/// Stored energy change minus the net work, and the energy scale it is judged against.
fn energy_residual(s: &Simulation, stored0: f64) -> (f64, f64) {
    let y = s.state();
    let stored = s.powertrain().stored_energy(y);
    let work = y[E_DRIVE] - y[E_BRAKE] - y[E_LOAD] - y[E_DAMPER] - s.impact_energy();
    let scale = stored.abs()
        + stored0.abs()
        + y[E_DRIVE].abs()
        + y[E_BRAKE].abs()
        + y[E_LOAD].abs()
        + y[E_DAMPER].abs()
        + s.impact_energy();
    (stored - stored0 - work, scale)
}

/// Energy balance bound for a requested relative tolerance: the work integrals
/// are not in the stepper's error norm, so allow two orders of magnitude over
/// the requested tolerance (and never tighter than rounding over a run).
fn energy_bound(tol: f64) -> f64 {
    (100.0 * tol).max(1e-9)
}

/// Most events one run may report at a single instant before it counts as
/// stuck (a mode change and its immediate reversal, again and again).
const MAX_EVENTS_AT_ONE_INSTANT: usize = 64;

/// An event callback that fails the test (by panicking out of `advance`, so
/// that a livelocked run ends at once instead of at the step budget).
fn chatter_guard() -> impl FnMut(&Event) {
    let (mut last, mut same) = (f64::NAN, 0usize);
    move |e: &Event| {
        let t = event_time(e);
        if t == last {
            same += 1;
            assert!(same <= MAX_EVENTS_AT_ONE_INSTANT, "livelock: more than {MAX_EVENTS_AT_ONE_INSTANT} events at t = {t}, the last {e:?}");
        } else {
            (last, same) = (t, 0);
        }
    }
}

fn event_time(e: &Event) -> f64 {
    match *e {
        Event::EmergencyStop { t }
        | Event::BrakeHeld { t, .. }
        | Event::BrakeSlips { t, .. }
        | Event::LiftOff { t }
        | Event::Landing { t }
        | Event::DriveBranch { t, .. } => t,
    }
}

fn outputs_finite(o: &Outputs) -> bool {
    [
        o.phi1,
        o.phi2,
        o.w1,
        o.w2,
        o.spring_torque,
        o.shaft_torque,
        o.motor_torque,
        o.brake_torque,
        o.peak_spring_torque,
        o.peak_time,
    ]
    .iter()
    .all(|x| x.is_finite())
}

/// The energy the stepper's absolute tolerance stands for: it measures the
/// twist against torque / k (`Simulation::new`), so a work integral is only
/// as good as tol * torque * torque / k, however small the energies of a run.
fn energy_floor(p: &Parameters, tol: f64) -> f64 {
    let torque = p.m2.abs().max(p.m1.abs()).max(p.motor.mbd).max(p.brake.mmax).max(1e-6);
    tol * torque * torque / p.k
}

// ---------------------------------------------------------------------------
// Regressions: parameter sets the random search found (each one a defect)
// ---------------------------------------------------------------------------

fn residual_after(p: Parameters, tol: f64, inputs: Inputs, t_end: f64) -> f64 {
    let mut s = Simulation::new(p, 0.0, Some(tol), inputs).unwrap();
    let stored0 = s.powertrain().stored_energy(s.state());
    s.advance(t_end, &mut chatter_guard()).unwrap();
    let (res, scale) = energy_residual(&s, stored0);
    res.abs() / scale
}

/// Found as: energy residual 9e-4 J at tol 1e-10 (load case 3, closing). The
/// Brent search for the brake stop hit w1 = -0.0 exactly and stopped there;
/// the locator took the far end of the untouched bracket, 9 ms later, so the
/// brake slid on past w1 = 0 (pushing J1 the wrong way) and the stop threw
/// away 0.5 J1 w1^2 of kinetic energy.
#[test]
fn brake_stop_is_located_at_w1_zero_when_the_search_hits_an_exact_zero() {
    let p = Parameters {
        load_case: LoadCase::BrakingAtFullSpeed,
        direction: Direction::Closing,
        drive: DriveLaw::SquirrelCage,
        j1: 1.6496998425316278,
        j2: 0.976127255595743,
        k: 9.258968716970276,
        c: 0.07642298633363354,
        m1: -7.002476619802153,
        m2: 16.28581354282687,
        wn: 6.35741266518114,
        w0: 3.9080006241010747,
        preloaded: true,
        motor: MotorData { mst: 3.1319766382706655, mbd: 86.20835318332944, sb: 0.8242101785849334, sn: 0.19977929025708963, b0: 13.91508258210863, b1: -20.047516536416506 },
        brake: BrakeData { law: BrakeLaw::Constant, mmax: 35.80242927906086, mhold: 5.608901014948663, c1: 0.3905703474214758, c2: 2.54145899975897, normalize: true },
    };
    for tol in [1e-8, 1e-10] {
        let mut s = Simulation::new(p, 0.0, Some(tol), Inputs::default()).unwrap();
        for i in 1..=2000 {
            s.advance(1e-3 * i as f64, &mut chatter_guard()).unwrap();
            if s.powertrain().modes.brake == BrakeMode::Backward {
                let w1 = s.outputs().w1;
                assert!(w1 <= 0.0, "tol {tol:e}: sliding backward with w1 = {w1} at t = {}", s.time());
            }
        }
        let r = residual_after(p, tol, Inputs::default(), 2.0);
        assert!(r <= energy_bound(tol), "tol {tol:e}: energy residual {r:e}");
    }
}

/// Found as: one `advance` of 1 ms spending the whole step budget (20e6
/// steps, 34 s) at one instant, then StepBudget. The deck lands while the
/// shaft torque exceeds the load, so it lifts off at once; the landing switch
/// then starts at phi2 = 0 and turns negative a few ms later, and the locator
/// took its bracket's start (g = 0) as the root: land, lift, land, ... at one t.
#[test]
fn deck_that_lands_and_lifts_at_the_same_instant_does_not_livelock() {
    let p = Parameters { preloaded: false, m1: 5.0, k: 25.0, j2: 0.0117, ..Parameters::default() };
    for tol in [1e-6, 1e-8, 1e-10] {
        let start = Instant::now();
        let mut s = Simulation::new(p, 0.0, Some(tol), Inputs::default()).unwrap();
        let (mut lifts, mut guard) = (0, chatter_guard());
        s.advance(10.0, &mut |e| {
            lifts += matches!(e, Event::LiftOff { .. }) as usize;
            guard(e)
        })
        .unwrap_or_else(|e| panic!("tol {tol:e}: {e}"));
        assert!(lifts > 0, "the case lifts the deck");
        assert!(start.elapsed() < Duration::from_secs(1), "tol {tol:e}: {:?}", start.elapsed());
        let r = residual_after(p, tol, Inputs::default(), 10.0);
        assert!(r <= energy_bound(tol), "tol {tol:e}: energy residual {r:e}");
    }
}

/// Found as: the same livelock with the brake (34 s, then StepBudget): held,
/// the reaction exceeds the small holding capacity, it slips with no brake
/// torque (Mmax = 0), and the stop switch (w1 = 0 at the slip) was taken to
/// cross at once, though the spring turns J1 round only 5 ms later: held,
/// slips, held, ... at one instant.
#[test]
fn brake_that_slips_and_stops_at_the_same_instant_does_not_livelock() {
    let p = Parameters {
        load_case: LoadCase::AcceleratingAtSpeed,
        direction: Direction::Closing,
        drive: DriveLaw::Constant,
        j1: 0.03697281887117139,
        j2: 5.986680070234608,
        k: 37.28211992327503,
        c: 0.008836188063211216,
        m1: 38.96398387576442,
        m2: 2.5222435229150673,
        wn: 1.3082727308245963,
        w0: -14.159789045545034,
        preloaded: false,
        motor: MotorData { mst: 26.5027708540986, mbd: 39.70822984473963, sb: 0.3207606942774074, sn: 0.0, b0: 2.0054547255306483, b1: 0.0 },
        brake: BrakeData { law: BrakeLaw::Smoothed, mmax: 0.0, mhold: 0.8620216991191096, c1: 0.2712372332512542, c2: 79.49268384006072, normalize: false },
    };
    let inputs = Inputs { emergency_stop: false, drive_torque: 23.48227505362818, load_torque: 12.8350664151972 };
    for tol in [1e-6, 1e-8, 1e-10] {
        let start = Instant::now();
        let mut s = Simulation::new(p, 0.0, Some(tol), inputs).unwrap();
        let (mut slips, mut guard) = (0, chatter_guard());
        let mut count = |e: &Event| {
            slips += matches!(e, Event::BrakeSlips { .. }) as usize;
            guard(e)
        };
        s.advance(3.5079701675940593, &mut count).unwrap();
        s.set_inputs(Inputs { emergency_stop: true, ..inputs });
        s.advance(10.0, &mut count).unwrap_or_else(|e| panic!("tol {tol:e}: {e}"));
        assert!(slips > 0, "the case slips the brake");
        assert!(start.elapsed() < Duration::from_secs(1), "tol {tol:e}: {:?}", start.elapsed());
        assert!(outputs_finite(&s.outputs()));
    }
}

/// Found by the random test on main's 8-sample event locator (whose stall
/// guard ends the run with a chattering error instead of the step budget):
/// an emergency stop with no holding capacity (Mhold = 0) and a steep
/// smoothed brake; held, slips at once, and the stop switch, starting at
/// w1 = 0, was taken to cross at the slip itself. Shrunk by hand from the
/// proptest case to round values.
#[test]
fn brake_with_no_holding_capacity_slips_without_livelock() {
    let mut p = Parameters {
        load_case: LoadCase::AcceleratingAtSpeed,
        drive: DriveLaw::External,
        j1: 0.283,
        j2: 9.0,
        k: 76.0,
        c: 0.51,
        m2: 17.8,
        wn: 5.14,
        ..Parameters::default()
    };
    p.brake = BrakeData { law: BrakeLaw::Smoothed, mmax: 7.13, mhold: 0.0, c1: 88.0, c2: 0.4, normalize: true };
    let inputs = Inputs { emergency_stop: false, drive_torque: -11.0, load_torque: 0.0 };
    for tol in [1e-6, 1e-8, 1e-10] {
        let mut s = Simulation::new(p, 0.0, Some(tol), inputs).unwrap();
        let mut guard = chatter_guard();
        s.advance(1.07, &mut guard).unwrap();
        s.set_inputs(Inputs { emergency_stop: true, ..inputs });
        s.advance(10.0, &mut guard).unwrap_or_else(|e| panic!("tol {tol:e}: {e}"));
        assert!(outputs_finite(&s.outputs()));
    }
}

/// Found as: energy residual 2.2e-2 J at tol 1e-8 (slip-ring drive). After
/// the switch onto the first saw-tooth, whose slope makes the drive law stiff
/// (dMd/dw1 / J1 = -477 1/s), the stepper restarted with the step size of the
/// non-stiff branch before it (12 ms, h lambda = -5.6) and DOP853's error
/// estimate accepted a step with w1 6 % off: w1(0.1 s) = -2.67495 instead of
/// -2.84470 (2e-2 of the speed scale, at tol 1e-7 and 1e-8 alike).
///
/// The bound on w1 is 1000 tol of the speed scale: a global error over 40
/// communication points and a few dozen events; DOP853 needs ~250 tol here
/// even with the fix, DOPRI5 ~8 tol.
#[test]
fn first_step_after_a_mode_change_keeps_the_tolerance() {
    let p = Parameters {
        load_case: LoadCase::OpeningFromClosed,
        direction: Direction::Closing,
        drive: DriveLaw::SlipRing,
        j1: 0.029565206636705824,
        j2: 0.023466252292822905,
        k: 0.7062479867861249,
        c: 0.011661530693778944,
        m1: 35.69326217458024,
        m2: -1.8387575375241498,
        wn: 3.45293322426648,
        w0: -14.650750079283936,
        preloaded: false,
        motor: MotorData { mst: 1.16231158913589, mbd: 6.026999448655131, sb: 0.13185133356229922, sn: 0.1701630328089804, b0: 10.652933096634575, b1: -5.505075564070093 },
        brake: BrakeData { law: BrakeLaw::Constant, mmax: 0.10740462562768036, mhold: 0.0, c1: 0.4009011190495731, c2: 5.3784632625513575, normalize: true },
    };
    let inputs = Inputs { emergency_stop: false, drive_torque: 49.48515317420702, load_torque: 12.237991468730208 };
    let w1 = |tol: f64| -> Vec<f64> {
        let mut s = Simulation::new(p, 0.0, Some(tol), inputs).unwrap();
        (1..=40)
            .map(|i| {
                s.advance(0.025 * i as f64, &mut chatter_guard()).unwrap();
                s.outputs().w1
            })
            .collect()
    };
    let truth = w1(1e-12);
    let scale = truth.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    for tol in [1e-6, 1e-7, 1e-8, 1e-10] {
        let err = w1(tol).iter().zip(&truth).fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        assert!(err <= 1e3 * tol * scale, "tol {tol:e}: w1 off by {err:e} rad/s (scale {scale} rad/s)");
        let r = residual_after(p, tol, inputs, 10.0);
        assert!(r <= energy_bound(tol), "tol {tol:e}: energy residual {r:e}");
    }
}

// ---------------------------------------------------------------------------
// 7b. Random valid parameter sets through the Rust API
// ---------------------------------------------------------------------------

fn log_uniform(lo: f64, hi: f64) -> impl Strategy<Value = f64> {
    (lo.ln()..hi.ln()).prop_map(f64::exp)
}

/// A value that is exactly zero one time in `1/p`, else from `s`.
fn sometimes_zero(s: impl Strategy<Value = f64>) -> impl Strategy<Value = f64> {
    prop_oneof![1 => Just(0.0), 4 => s]
}

fn load_case() -> impl Strategy<Value = LoadCase> {
    prop_oneof![Just(LoadCase::OpeningFromClosed), Just(LoadCase::AcceleratingAtSpeed), Just(LoadCase::BrakingAtFullSpeed)]
}
fn direction() -> impl Strategy<Value = Direction> {
    prop_oneof![Just(Direction::Opening), Just(Direction::Closing)]
}
fn drive_law() -> impl Strategy<Value = DriveLaw> {
    prop_oneof![Just(DriveLaw::Constant), Just(DriveLaw::SquirrelCage), Just(DriveLaw::SlipRing), Just(DriveLaw::External)]
}
fn brake_law() -> impl Strategy<Value = BrakeLaw> {
    prop_oneof![Just(BrakeLaw::Constant), Just(BrakeLaw::Smoothed)]
}

/// Parameter sets inside every domain, at the scale of real drive lines
/// (and of the paper's case study), with every enumeration and flag.
fn parameters() -> impl Strategy<Value = Parameters> {
    let kinds = (load_case(), direction(), drive_law(), brake_law(), any::<bool>(), any::<bool>());
    let mech = (
        log_uniform(0.01, 10.0),                // J1
        log_uniform(0.01, 10.0),                // J2
        log_uniform(0.1, 100.0),                // k
        sometimes_zero(log_uniform(1e-3, 5.0)), // c
        -50.0..50.0f64,                         // M1
        -30.0..30.0f64,                         // M2
        log_uniform(1.0, 200.0),                // wn
        prop_oneof![Just(0.0), -20.0..20.0f64], // w0
    );
    let motor = (
        0.05..0.95f64,                            // sb
        log_uniform(1.0, 100.0),                  // Mbd
        0.02..0.98f64,                            // Mst / Mst at the pole
        sometimes_zero(0.0..0.3f64),              // sn
        log_uniform(0.5, 20.0),                   // b0
        sometimes_zero(-1.0..0.0f64),             // b1 / Mbd
    );
    let brake = (
        sometimes_zero(log_uniform(0.1, 100.0)), // Mmax
        sometimes_zero(log_uniform(0.1, 100.0)), // Mhold
        log_uniform(0.01, 100.0),                // c1
        log_uniform(0.01, 100.0),                // c2
    );
    (kinds, mech, motor, brake).prop_map(
        |((load_case, direction, drive, law, preloaded, normalize), (j1, j2, k, c, m1, m2, wn, w0), motor, brake)| {
            let (sb, mbd, mst_frac, sn, b0, b1_frac) = motor;
            let (mmax, mhold, c1, c2) = brake;
            let mut p = Parameters { load_case, direction, drive, j1, j2, k, c, m1, m2, wn, w0, preloaded, ..Parameters::default() };
            p.motor.sb = sb;
            p.motor.mbd = mbd;
            p.motor.mst = mst_frac * mst_pole(sb, mbd);
            p.motor.sn = sn;
            p.motor.b0 = b0;
            p.motor.b1 = b1_frac * mbd;
            p.brake.law = law;
            p.brake.mmax = mmax;
            p.brake.mhold = mhold;
            p.brake.c1 = c1;
            p.brake.c2 = c2;
            p.brake.normalize = normalize;
            p
        },
    )
}

/// What drives a run besides its parameters.
#[derive(Clone, Copy, Debug)]
struct Scenario {
    tol: f64,
    inputs: Inputs,
    /// Emergency stop pressed at this time (if any).
    stop_at: Option<f64>,
    /// Communication step [s].
    h: f64,
}

fn scenario() -> impl Strategy<Value = Scenario> {
    (
        prop_oneof![Just(1e-6), Just(1e-8), Just(1e-10)],
        -50.0..50.0f64,
        prop_oneof![Just(0.0), -20.0..20.0f64],
        proptest::option::of(0.0..10.0f64),
        prop_oneof![Just(0.1), Just(0.5), Just(1.0)],
    )
        .prop_map(|(tol, drive_torque, load_torque, stop_at, h)| Scenario {
            tol,
            inputs: Inputs { emergency_stop: false, drive_torque, load_torque },
            stop_at,
            h,
        })
}

const T_END: f64 = 10.0;
/// Random parameter sets per run: about a second in release mode.
const CASES: u32 = 4000;

/// Runs one load case for 10 s; returns the worst relative energy residual.
fn run_case(p: Parameters, sc: Scenario) -> Result<f64, TestCaseError> {
    p.validate().map_err(|e| TestCaseError::fail(format!("strategy made an invalid set: {e}")))?;
    let mut s = Simulation::new(p, 0.0, Some(sc.tol), sc.inputs).map_err(|e| TestCaseError::fail(e.to_string()))?;
    let mut guard = chatter_guard();
    let stored0 = s.powertrain().stored_energy(s.state());
    let mut worst = 0.0f64;
    let mut max_scale = 0.0f64;
    let n = (T_END / sc.h).round() as usize;
    let mut stopped = false;
    for i in 1..=n {
        let t = i as f64 * sc.h;
        if let Some(ts) = sc.stop_at {
            if !stopped && ts <= t {
                // Stop at the exact time: advance there first.
                s.advance(ts, &mut guard).map_err(|e| TestCaseError::fail(format!("advance to {ts}: {e}")))?;
                s.set_inputs(Inputs { emergency_stop: true, ..sc.inputs });
                stopped = true;
            }
        }
        s.advance(t, &mut guard).map_err(|e| TestCaseError::fail(format!("advance to {t}: {e}")))?;
        prop_assert_eq!(s.time(), t, "the run lands on the communication point");
        let o = s.outputs();
        prop_assert!(outputs_finite(&o), "NaN/inf output at t = {}: {:?}", t, o);
        // Judged against the largest energy level of the run so far: an
        // oscillation passes through instants where every term is near zero.
        let (res, scale) = energy_residual(&s, stored0);
        max_scale = max_scale.max(scale);
        // |res| <= bound * max_scale + floor, as one ratio against the bound.
        let rel = res.abs() / (max_scale + energy_floor(&p, sc.tol) / energy_bound(sc.tol));
        prop_assert!(rel.is_finite(), "energy residual {} of {} J at t = {}", res, scale, t);
        worst = worst.max(rel);
    }
    let st = s.stats();
    prop_assert!(st.accepted + st.rejected < STEP_BUDGET, "{:?}", st);
    prop_assert!(
        worst <= energy_bound(sc.tol),
        "energy balance: worst relative residual {:e} > {:e} (tol {:e})",
        worst,
        energy_bound(sc.tol),
        sc.tol
    );
    Ok(worst)
}

/// A fixed seed: the same cases on every run, so that a failure reproduces
/// (the ignored `explore_random_parameter_sets` samples other seeds).
fn runner(cases: u32) -> TestRunner {
    let config = Config { cases, failure_persistence: None, ..Config::default() };
    TestRunner::new_with_rng(config, TestRng::deterministic_rng(RngAlgorithm::ChaCha))
}

#[test]
fn random_valid_parameter_sets_run_balance_their_energy_and_stay_finite() {
    let start = Instant::now();
    let worst = std::cell::RefCell::new([0.0f64; 3]);
    let mut r = runner(CASES);
    let result = r.run(&(parameters(), scenario()), |(p, sc)| {
        let w = run_case(p, sc)?;
        let i = [1e-6, 1e-8, 1e-10].iter().position(|&t| t == sc.tol).unwrap();
        let mut worst = worst.borrow_mut();
        worst[i] = worst[i].max(w);
        Ok(())
    });
    eprintln!(
        "random parameter sets: {:.2?}, worst energy residual at tol 1e-6 / 1e-8 / 1e-10: {:.1e} / {:.1e} / {:.1e}",
        start.elapsed(),
        worst.borrow()[0],
        worst.borrow()[1],
        worst.borrow()[2]
    );
    if let Err(e) = result {
        panic!("{e}");
    }
}

/// Exploration, not a check: samples `EXPLORE_N` cases from a fixed seed and
/// prints every one that fails, each in its own thread with a wall-clock cap
/// (a stuck run is reported and left behind). `cargo test --release --test
/// reliability explore -- --ignored --nocapture`
#[test]
#[ignore]
fn explore_random_parameter_sets() {
    use proptest::strategy::ValueTree;
    use proptest::test_runner::{RngAlgorithm, TestRng};
    let n: usize = std::env::var("EXPLORE_N").ok().and_then(|s| s.parse().ok()).unwrap_or(2000);
    let seed: u64 = std::env::var("EXPLORE_SEED").ok().and_then(|s| s.parse().ok()).unwrap_or(1);
    let mut seed_bytes = [0u8; 32];
    seed_bytes[..8].copy_from_slice(&seed.to_le_bytes());
    let mut r = TestRunner::new_with_rng(Config::default(), TestRng::from_seed(RngAlgorithm::ChaCha, &seed_bytes));
    let strat = (parameters(), scenario());
    let mut failures = 0;
    for i in 0..n {
        let (p, sc) = strat.new_tree(&mut r).unwrap().current();
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            let _ = tx.send(run_case(p, sc));
        });
        match rx.recv_timeout(Duration::from_secs(5)) {
            Ok(Ok(_)) => {}
            Ok(Err(e)) => {
                failures += 1;
                eprintln!("case {i}: {e}\n  {p:?}\n  {sc:?}");
            }
            Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => {
                failures += 1;
                eprintln!("case {i}: panicked (see above)\n  {p:?}\n  {sc:?}");
            }
            Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {
                failures += 1;
                eprintln!("case {i}: still running after 5 s\n  {p:?}\n  {sc:?}");
            }
        }
    }
    eprintln!("{failures} of {n} cases failed");
}
