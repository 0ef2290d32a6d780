//! The powertrain library against independent truth: the closed forms of
//! docs/model.md §6, energy balances, and the behaviour docs/model.md §2-4 prescribes.

use movable_bridge_powertrain::model::params::{BrakeData, BrakeLaw, Direction, DriveLaw, LoadCase, Parameters};
use movable_bridge_powertrain::model::powertrain::{Powertrain, E_BRAKE, E_DAMPER, E_DRIVE, E_LOAD};
use movable_bridge_powertrain::{BrakeOnset, Event, Inputs, Outputs, Overload, Simulation};

#[path = "sets.rs"]
mod sets;

fn sim(p: Parameters, tol: f64) -> Simulation {
    Simulation::new(p, 0.0, Some(tol), Inputs::default()).expect("valid parameters")
}

fn run_to(s: &mut Simulation, t: f64) -> Vec<Event> {
    let mut ev = Vec::new();
    s.advance(t, &mut |e| ev.push(*e)).expect("advance");
    ev
}

/// Spring torque of a damped 1-DOF oscillator of the twist with constant
/// forcing: Mk(0) = mk0, dMk/dt(0) = dmk0, equilibrium mk_eq (docs/model.md §6).
fn oscillator(mk0: f64, dmk0: f64, mk_eq: f64, omega: f64, zeta: f64, t: f64) -> f64 {
    let a = mk0 - mk_eq;
    let wd = omega * (1.0 - zeta * zeta).sqrt();
    let b = (dmk0 + zeta * omega * a) / wd;
    mk_eq + (-zeta * omega * t).exp() * (a * (wd * t).cos() + b * (wd * t).sin())
}

struct Exact {
    omega: f64,
    zeta: f64,
    e: f64,
}

fn exact(p: &Parameters) -> Exact {
    let omega = (p.k / p.j1 + p.k / p.j2).sqrt();
    Exact { omega, zeta: (p.c / p.j1 + p.c / p.j2) / (2.0 * omega), e: p.j2 / (p.j1 + p.j2) }
}

/// Max abs deviation of the simulated spring torque from `truth` on a grid.
fn max_error(s: &mut Simulation, t_end: f64, n: usize, truth: impl Fn(f64) -> f64) -> (f64, f64) {
    let (mut err, mut scale) = (0.0f64, 0.0f64);
    for i in 1..=n {
        let t = t_end * i as f64 / n as f64;
        run_to(s, t);
        let mk = s.outputs().spring_torque;
        err = err.max((mk - truth(t)).abs());
        scale = scale.max(mk.abs());
    }
    (err, scale)
}

fn check_closed_form(p: Parameters, t_end: f64, truth: impl Fn(f64) -> f64 + Copy, what: &str) {
    let mut tight = sim(p, 1e-10);
    let (err, _) = max_error(&mut tight, t_end, 2000, truth);
    assert!(err <= 1e-8, "{what}: error {err:e} N.m at tol 1e-10");
    let mut default = sim(p, Simulation::DEFAULT_TOLERANCE);
    let (err_d, scale) = max_error(&mut default, t_end, 2000, truth);
    assert!(err_d <= 1e-5 * scale, "{what}: error {err_d:e} N.m at the default tolerance (scale {scale})");
    eprintln!("{what}: max error {err:.2e} N.m at 1e-10, {:.2e} relative at default", err_d / scale);
}

#[test]
fn undamped_opening_follows_eq_10_and_peaks_at_eq_12() {
    for w0 in [0.0, 3.0] {
        let p = Parameters { c: 0.0, w0, ..Parameters::default() };
        let x = exact(&p);
        let ma = p.m1 - p.m2;
        let truth = move |t: f64| {
            p.m2 + x.e * ma * (1.0 - (x.omega * t).cos()) + p.k * w0 / x.omega * (x.omega * t).sin()
        };
        check_closed_form(p, 10.0, truth, &format!("undamped opening, w0 = {w0}"));
        // Eq. 12: the peak, reached exactly between the samples.
        let mut s = sim(p, 1e-10);
        run_to(&mut s, 10.0);
        let peak = p.m2 + x.e * ma + ((x.e * ma).powi(2) + (p.k * w0 / x.omega).powi(2)).sqrt();
        let got = s.outputs().peak_spring_torque;
        assert!((got - peak).abs() <= 1e-8, "Eq. 12 peak {peak}, simulated {got}");
    }
}

#[test]
fn damped_step_response_follows_eq_62_with_its_extremum_at_pi_over_wd() {
    // Load case 2: both sides at nominal speed, the drive steps from M2 to M1.
    let p = Parameters { load_case: LoadCase::AcceleratingAtSpeed, ..Parameters::default() };
    let x = exact(&p);
    let mk_eq = p.m2 + x.e * (p.m1 - p.m2);
    let truth = move |t: f64| oscillator(p.m2, 0.0, mk_eq, x.omega, x.zeta, t);
    check_closed_form(p, 10.0, truth, "damped step, load case 2");
    let mut s = sim(p, 1e-10);
    run_to(&mut s, 10.0);
    let wd = x.omega * (1.0 - x.zeta * x.zeta).sqrt();
    let o = s.outputs();
    assert!((o.peak_time - std::f64::consts::PI / wd).abs() < 1e-6, "peak at {} s", o.peak_time);
    assert!((o.peak_spring_torque - truth(std::f64::consts::PI / wd)).abs() < 1e-8);
}

#[test]
fn damped_opening_with_a_starting_speed_adds_the_free_vibration() {
    let p = Parameters { w0: 4.0, ..Parameters::default() };
    let x = exact(&p);
    let mk_eq = p.m2 + x.e * (p.m1 - p.m2);
    let truth = move |t: f64| oscillator(p.m2, p.k * p.w0, mk_eq, x.omega, x.zeta, t);
    check_closed_form(p, 10.0, truth, "damped opening, w0 = 4");
}

#[test]
fn closing_mirrors_the_drive_while_m2_keeps_closing() {
    let p = Parameters { direction: Direction::Closing, w0: 2.0, ..Parameters::default() };
    let x = exact(&p);
    // Md = -M1 on J1, M2 still on J2: the twist settles at e(-M1) + (1-e) M2.
    let mk_eq = -x.e * p.m1 + (1.0 - x.e) * p.m2;
    let truth = move |t: f64| oscillator(p.m2, -p.k * p.w0, mk_eq, x.omega, x.zeta, t);
    check_closed_form(p, 10.0, truth, "closing, w0 = 2");
    let mut s = sim(p, 1e-8);
    run_to(&mut s, 1.0);
    assert!(s.outputs().w1 < 0.0 && s.outputs().motor_torque == -p.m1);
}

#[test]
fn constant_brake_follows_the_closed_form_until_it_holds() {
    let mut p = Parameters { load_case: LoadCase::BrakingAtFullSpeed, ..Parameters::default() };
    p.brake.law = BrakeLaw::Constant;
    let x = exact(&p);
    let mk_eq = -x.e * p.brake.mmax + (1.0 - x.e) * p.m2;
    let truth = move |t: f64| oscillator(p.m2, 0.0, mk_eq, x.omega, x.zeta, t);
    // w1 reaches 0 after roughly wn J_total / (Mmax + M2): stay well before it.
    let t_stop_estimate = p.wn * (p.j1 + p.j2) / (p.brake.mmax + p.m2);
    check_closed_form(p, 0.8 * t_stop_estimate, truth, "constant brake, sliding");
}

#[test]
fn peak_does_not_depend_on_the_communication_step() {
    let cases = [
        Parameters::default(),
        Parameters { drive: DriveLaw::SlipRing, ..Parameters::default() },
        Parameters { load_case: LoadCase::BrakingAtFullSpeed, ..Parameters::default() },
    ];
    for p in cases {
        let peaks: Vec<(f64, f64)> = [1e-4, 1e-2, 0.5]
            .iter()
            .map(|&h: &f64| {
                let mut s = sim(p, Simulation::DEFAULT_TOLERANCE);
                let n = (10.0 / h).round() as usize;
                for i in 1..=n {
                    run_to(&mut s, i as f64 * h);
                }
                (s.outputs().peak_spring_torque, s.outputs().peak_time)
            })
            .collect();
        for w in peaks.windows(2) {
            assert!(
                ((w[0].0 - w[1].0) / w[0].0).abs() <= 1e-9,
                "{:?}/{:?}: peaks {peaks:?}",
                p.load_case,
                p.drive
            );
            assert!((w[0].1 - w[1].1).abs() <= 1e-9, "peak times {peaks:?}");
        }
    }
}

/// Stored energy now minus at the start, against the work integrals.
fn energy_residual(s: &Simulation, stored0: f64) -> (f64, f64) {
    let y = s.state();
    let pt: &Powertrain = s.powertrain();
    let stored = pt.stored_energy(y);
    let work = y[E_DRIVE] - y[E_BRAKE] - y[E_LOAD] - y[E_DAMPER] - s.impact_energy();
    let scale = stored.abs() + stored0.abs() + y[E_DRIVE].abs() + y[E_BRAKE].abs() + y[E_LOAD].abs() + y[E_DAMPER].abs();
    (stored - stored0 - work, scale)
}

fn load_case_variants() -> Vec<(&'static str, Parameters)> {
    let d = Parameters::default();
    let mut constant_brake = Parameters { load_case: LoadCase::BrakingAtFullSpeed, ..d };
    constant_brake.brake.law = BrakeLaw::Constant;
    vec![
        ("opening, constant", d),
        ("opening, squirrel cage", Parameters { drive: DriveLaw::SquirrelCage, ..d }),
        ("opening, slip ring", Parameters { drive: DriveLaw::SlipRing, ..d }),
        ("opening, on supports", Parameters { preloaded: false, ..d }),
        ("opening, closing direction", Parameters { direction: Direction::Closing, ..d }),
        ("accelerating", Parameters { load_case: LoadCase::AcceleratingAtSpeed, ..d }),
        ("decelerating, squirrel cage", Parameters { load_case: LoadCase::AcceleratingAtSpeed, drive: DriveLaw::SquirrelCage, ..d }),
        ("braking, smoothed", Parameters { load_case: LoadCase::BrakingAtFullSpeed, ..d }),
        ("braking, constant", constant_brake),
    ]
}

#[test]
fn energy_balance_holds_in_every_load_case() {
    for (what, p) in load_case_variants() {
        let mut s = sim(p, 1e-8);
        let stored0 = s.powertrain().stored_energy(s.state());
        for i in 1..=20 {
            run_to(&mut s, 0.5 * i as f64);
            let (res, scale) = energy_residual(&s, stored0);
            assert!(res.abs() <= 1e-6 * scale, "{what}: residual {res:e} J of {scale} J at t = {}", s.time());
        }
        eprintln!("{what}: energy residual {:.1e} J", energy_residual(&s, stored0).0);
    }
}

/// The smoothed pulse `B(v)` of docs/model.md §4, written out here.
fn pulse_by_formula(p: &Parameters, v: f64) -> f64 {
    use std::f64::consts::FRAC_2_PI;
    FRAC_2_PI * (p.brake.c1 * v).atan() - FRAC_2_PI * (p.brake.c2 * (v - p.wn)).atan() - 1.0
}

/// How the brake takes J1 at an emergency stop is in its log line. Above
/// the smoothed pulse's window (B < 0 from just below wn up) the brake gives
/// no torque: where a load slows J1 (the default braking run) it engages
/// at once; where nothing slows it, closing under the deck's weight or
/// opening with no load, it never acts, and the line says so at the stop.
#[test]
fn an_emergency_stop_says_how_the_brake_takes_j1() {
    let lc3 = Parameters { load_case: LoadCase::BrakingAtFullSpeed, ..Parameters::default() };
    let onset = |p: Parameters, inputs: Inputs| {
        let mut s = Simulation::new(p, 0.0, Some(1e-8), inputs).expect("valid parameters");
        let ev = run_to(&mut s, 10.0);
        let Some(&Event::EmergencyStop { t, onset }) = ev.first() else { panic!("{ev:?}") };
        assert_eq!(t, 0.0);
        (onset, ev[0].to_string(), s)
    };
    // The default braking run: the load slows it into the window at once.
    let (o, line, s) = onset(lc3, Inputs::default());
    assert_eq!(o, BrakeOnset::Slides, "{line}");
    assert_eq!(line, "emergency stop at t = 0 s: drive off, brake on");
    assert!(s.outputs().brake_held, "the default braking run ends held");
    // Closing under the deck's weight, and opening with no load.
    for p in [Parameters { direction: Direction::Closing, ..lc3 }, Parameters { m2: 0.0, ..lc3 }] {
        let (o, line, mut s) = onset(p, Inputs::default());
        let BrakeOnset::Idle { edge } = o else { panic!("{:?} M2 = {}: {line}", p.direction, p.m2) };
        // The window's upper edge: B(edge) = 0, below wn, B > 0 just below it.
        assert!(pulse_by_formula(&p, edge).abs() < 1e-12 && edge < p.wn, "edge {edge}");
        assert!(pulse_by_formula(&p, edge - 1e-6) > 0.0 && pulse_by_formula(&p, edge + 1e-6) < 0.0);
        assert!(line.contains(&format!("faster than {edge} rad/s")) && line.ends_with("and may never"), "{line}");
        // It never acts: no torque, and the speed never falls below wn.
        assert!(s.outputs().w1.abs() >= p.wn - 1e-9, "{:?}: w1 = {}", p.direction, s.outputs().w1);
        for i in 1..=100 {
            run_to(&mut s, 10.0 + 0.1 * i as f64);
            assert_eq!(s.outputs().brake_torque, 0.0);
        }
    }
    // The constant brake acts at any speed.
    let constant = Parameters { direction: Direction::Closing, brake: BrakeData { law: BrakeLaw::Constant, ..lc3.brake }, ..lc3 };
    assert_eq!(onset(constant, Inputs::default()).0, BrakeOnset::Slides);
    // J1 at rest when the stop comes (opening from the supports): held.
    let (o, line, s) = onset(Parameters::default(), Inputs { emergency_stop: true, ..Inputs::default() });
    assert_eq!(o, BrakeOnset::Holds, "{line}");
    assert_eq!(line, "emergency stop at t = 0 s: drive off, brake on, holding J1 at rest");
    assert!(s.outputs().brake_held && s.outputs().w1 == 0.0);
    // At rest under 25 N.m, above the hold's 19.11: it slips in the same
    // instant, and that line follows; the stop's line claims no hold.
    let stop = Inputs { emergency_stop: true, ..Inputs::default() };
    let mut s = Simulation::new(Parameters { m2: 25.0, ..Parameters::default() }, 0.0, Some(1e-8), stop).unwrap();
    let ev = run_to(&mut s, 1.0);
    assert!(matches!(ev[..2], [Event::EmergencyStop { onset: BrakeOnset::Slides, .. }, Event::BrakeSlips { t, .. }] if t == 0.0), "{ev:?}");
    // A pulse positive at no speed (c1 = c2 = 0.01: B < 0 everywhere) gives
    // no sliding torque, opening or closing; the queued line survives a
    // snapshot taken before the first step.
    for direction in [Direction::Opening, Direction::Closing] {
        let weak = Parameters { direction, brake: BrakeData { c1: 0.01, c2: 0.01, ..lc3.brake }, ..lc3 };
        assert!((0..=1000).all(|i| pulse_by_formula(&weak, i as f64 * weak.wn / 1000.0) < 0.0), "test premise");
        let s = Simulation::new(weak, 0.0, Some(1e-8), Inputs::default()).unwrap();
        let mut bytes = Vec::new();
        s.serialize(&mut bytes);
        let mut restored = Simulation::deserialize(&bytes, &weak).expect("its own state, the stop queued");
        let ev = run_to(&mut restored, 1.0);
        assert!(matches!(ev.first(), Some(Event::EmergencyStop { onset: BrakeOnset::NoTorque, .. })), "{ev:?}");
        assert!(ev[0].to_string().ends_with("it gives no sliding torque, and can only hold J1 once J1 comes to rest"));
        assert_eq!(restored.outputs().brake_torque, 0.0);
    }
}

#[test]
fn emergency_stop_input_during_opening_latches_and_brakes() {
    let mut s = sim(Parameters::default(), 1e-8);
    run_to(&mut s, 3.0);
    let w_before = s.outputs().w1;
    assert!(w_before > 0.0);
    s.set_inputs(Inputs { emergency_stop: true, ..Inputs::default() });
    let ev = run_to(&mut s, 3.5);
    assert!(matches!(ev.first(), Some(Event::EmergencyStop { t, .. }) if *t == 3.0), "{ev:?}");
    assert_eq!(s.outputs().motor_torque, 0.0);
    s.set_inputs(Inputs::default()); // latched: switching it off does nothing
    let ev = run_to(&mut s, 10.0);
    assert_eq!(s.outputs().motor_torque, 0.0);
    assert!(ev.iter().any(|e| matches!(e, Event::BrakeHeld { .. })), "{ev:?}");
    assert!(s.outputs().brake_held);
}

#[test]
fn held_brake_keeps_j1_at_rest_with_the_reaction_torque() {
    let p = Parameters { load_case: LoadCase::BrakingAtFullSpeed, ..Parameters::default() };
    let mut s = sim(p, 1e-8);
    let ev = run_to(&mut s, 10.0);
    let t_held = ev
        .iter()
        .find_map(|e| if let Event::BrakeHeld { t, .. } = e { Some(*t) } else { None })
        .expect("the brake stops J1 within 10 s");
    let mut s = sim(p, 1e-8);
    run_to(&mut s, t_held);
    let mut t = t_held;
    while t < 15.0 {
        t += 0.01;
        run_to(&mut s, t);
        let o: Outputs = s.outputs();
        assert!(o.brake_held, "held at t = {t}");
        assert_eq!(o.w1, 0.0, "w1 exactly zero while held, t = {t}");
        assert_eq!(o.brake_torque, o.motor_torque - o.shaft_torque, "reaction torque");
        assert!(o.brake_torque.abs() <= p.brake.mhold);
    }
}

#[test]
fn brake_slips_when_the_reaction_exceeds_the_holding_capacity() {
    let mut p = Parameters { load_case: LoadCase::BrakingAtFullSpeed, ..Parameters::default() };
    p.brake.mhold = 6.0; // below the static load M2 = 7.35: it cannot hold the bridge
    let mut s = sim(p, 1e-10);
    let mut events = Vec::new();
    let mut slip_torques = Vec::new();
    for i in 1..=2000 {
        let ev = run_to(&mut s, 0.01 * i as f64);
        for e in &ev {
            if let Event::BrakeSlips { forward, .. } = e {
                slip_torques.push((*forward, s.outputs().shaft_torque));
            }
        }
        events.extend(ev);
    }
    let held = events.iter().position(|e| matches!(e, Event::BrakeHeld { .. })).expect("held once");
    let slip = events.iter().position(|e| matches!(e, Event::BrakeSlips { .. })).expect("then slips");
    assert!(slip > held, "{events:?}");
    // The reaction at the slip is the holding capacity (to the event tolerance).
    let (t_slip, forward) = match events[slip] {
        Event::BrakeSlips { t, forward } => (t, forward),
        _ => unreachable!(),
    };
    assert!(!forward, "the load pulls the bridge closed");
    let mut s = sim(p, 1e-10);
    run_to(&mut s, t_slip);
    let ms = s.outputs().shaft_torque;
    assert!((ms.abs() - p.brake.mhold).abs() < 1e-6, "|Ms| = {ms} at the slip, Mhold = {}", p.brake.mhold);
}

#[test]
fn deck_rests_on_its_supports_until_the_shaft_lifts_it() {
    let p = Parameters { preloaded: false, ..Parameters::default() };
    let mut s = sim(p, 1e-10);
    assert!(s.outputs().on_supports);
    let mut t_lift = None;
    for i in 1..=1000 {
        let t = 0.001 * i as f64;
        let ev = run_to(&mut s, t);
        if let Some(Event::LiftOff { t }) = ev.iter().find(|e| matches!(e, Event::LiftOff { .. })) {
            t_lift = Some(*t);
            break;
        }
        let o = s.outputs();
        assert!(o.on_supports && o.w2 == 0.0 && o.phi2 == 0.0, "deck still at t = {t}");
        assert!(o.shaft_torque < p.m2);
    }
    let t_lift = t_lift.expect("lifts off within 1 s");
    let mut s = sim(p, 1e-10);
    run_to(&mut s, t_lift);
    assert!((s.outputs().shaft_torque - p.m2).abs() < 1e-7, "Ms = ML at lift-off");
    assert!(!s.outputs().on_supports);
}

#[test]
fn deck_lands_inelastically_when_the_drive_lets_go() {
    let p = Parameters { preloaded: false, drive: DriveLaw::External, ..Parameters::default() };
    let mut s = Simulation::new(p, 0.0, Some(1e-10), Inputs { drive_torque: 12.0, ..Inputs::default() }).unwrap();
    let stored0 = s.powertrain().stored_energy(s.state());
    let mut events = run_to(&mut s, 1.0);
    s.set_inputs(Inputs { drive_torque: 0.0, ..Inputs::default() });
    for i in 1..=90 {
        events.extend(run_to(&mut s, 1.0 + 0.1 * i as f64));
        let o = s.outputs();
        assert!(o.phi2 >= 0.0, "the deck never goes below its supports: phi2 = {}", o.phi2);
    }
    assert!(events.iter().any(|e| matches!(e, Event::LiftOff { .. })), "{events:?}");
    assert!(events.iter().any(|e| matches!(e, Event::Landing { .. })), "{events:?}");
    assert!(s.impact_energy() > 0.0);
    let (res, scale) = energy_residual(&s, stored0);
    assert!(res.abs() <= 1e-7 * scale, "energy balance with impact losses: {res:e} J");
}

#[test]
fn snapshot_restores_the_continuation_bit_for_bit() {
    for ((what, p), tol) in load_case_variants().into_iter().flat_map(|v| [(v, 1e-6), (v, 1e-9)]) {
        let mut a = sim(p, tol);
        run_to(&mut a, 2.345);
        let mut bytes = Vec::new();
        a.serialize(&mut bytes);
        let mut b = Simulation::deserialize(&bytes, &p).expect("own state");
        let mut c = a.clone();
        for s in [&mut a, &mut b, &mut c] {
            run_to(s, 7.0);
        }
        assert_eq!(a.outputs(), b.outputs(), "{what}, {}: deserialised continuation", a.method());
        assert_eq!(a.outputs(), c.outputs(), "{what}: cloned continuation");
    }
}

/// A restored run restarts with the weights it stepped with: an input change
/// right after the restore restarts the stepper before any step could
/// rebuild them (an emergency stop, or a new load torque).
#[test]
fn a_restored_run_restarts_on_an_input_change_as_the_original() {
    let changes = [
        Inputs { emergency_stop: true, ..Inputs::default() },
        Inputs { load_torque: 3.0, ..Inputs::default() },
    ];
    for (what, p) in load_case_variants() {
        for t_snap in [0.3, 2.345, 6.0] {
            for change in changes {
                let mut a = sim(p, 1e-6);
                run_to(&mut a, t_snap);
                let mut bytes = Vec::new();
                a.serialize(&mut bytes);
                let mut b = Simulation::deserialize(&bytes, &p).expect("own state");
                for s in [&mut a, &mut b] {
                    s.set_inputs(change);
                    run_to(s, t_snap + 2.0);
                }
                assert_eq!(a.outputs(), b.outputs(), "{what}, snapshot at {t_snap} s, then {change:?}");
                assert_eq!(a.stats(), b.stats(), "{what}, snapshot at {t_snap} s, then {change:?}");
            }
        }
    }
}

#[test]
fn snapshot_refuses_corrupt_or_foreign_bytes() {
    use movable_bridge_powertrain::simulation::StateError;
    let p = Parameters::default();
    let mut s = sim(p, 1e-6);
    run_to(&mut s, 1.0);
    let mut bytes = Vec::new();
    s.serialize(&mut bytes);
    assert_eq!(Simulation::deserialize(&bytes[..10], &p).unwrap_err(), StateError::BadTag);
    assert!(matches!(Simulation::deserialize(&bytes[..bytes.len() - 8], &p), Err(StateError::BadLength { .. })));
    let mut v2 = bytes.clone();
    v2[4] = 9;
    assert!(matches!(Simulation::deserialize(&v2, &p), Err(StateError::BadVersion { found: 9, .. })));
    let other = Parameters { k: 3.0, ..p };
    assert_eq!(Simulation::deserialize(&bytes, &other).unwrap_err(), StateError::ParameterMismatch { name: "k" });
    // Random corruption of the data: refused or restored, never a panic.
    let mut x = 0x2545F4914F6CDD1Du64;
    for _ in 0..2000 {
        let mut b = bytes.clone();
        for _ in 0..3 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let i = 16 + (x as usize) % (b.len() - 16);
            b[i] = (x >> 32) as u8;
        }
        // Refused, or restored into a run that goes on without NaN or panic.
        if let Ok(mut r) = Simulation::deserialize(&b, &p) {
            if r.advance(r.time() + 0.5, &mut |_| {}).is_ok() {
                let o = r.outputs();
                assert!([o.phi1, o.phi2, o.w1, o.w2, o.spring_torque, o.peak_spring_torque].iter().all(|x| x.is_finite()));
            }
        }
    }
}

/// Overwrite the f64 word at `index` (0 = first word after the 16-byte header).
fn poke(bytes: &[u8], index: usize, value: f64) -> Vec<u8> {
    let mut b = bytes.to_vec();
    b[16 + 8 * index..24 + 8 * index].copy_from_slice(&value.to_le_bytes());
    b
}

#[test]
fn snapshot_refuses_modes_that_contradict_the_state() {
    use movable_bridge_powertrain::simulation::StateError;
    // Word layout after the 24 parameters: tolerance, run length (flag and
    // value), order, the 3 magnitudes reached, the 7 words of the cycles
    // (the brake's holds, the deck's landings, the twist's extrema, the last
    // one, the last swing, the swings that kept their size, the twist rate),
    // the motor overloads logged, t, y[8], 3 inputs,
    // peak, peak time, impact energy, then the modes: emergency stop, brake
    // mode, clipping, deck, branch kind, branch index.
    let reached = 24 + 4;
    let holds = reached + 3;
    let logged = holds + 7;
    let peak = logged + 1 + 1 + 8 + 3;
    let modes = peak + 3;
    let p = Parameters { drive: DriveLaw::SlipRing, ..Parameters::default() };
    let mut s = sim(p, 1e-6);
    run_to(&mut s, 0.3);
    let mut bytes = Vec::new();
    s.serialize(&mut bytes);
    Simulation::deserialize(&bytes, &p).expect("own state");
    let corrupt = |b: Vec<u8>, what: &str| {
        assert!(matches!(Simulation::deserialize(&b, &p), Err(StateError::Corrupt { .. })), "{what} accepted");
    };
    corrupt(poke(&bytes, modes + 1, 3.0), "held brake while turning (and no emergency stop)");
    corrupt(poke(&poke(&bytes, modes, 1.0), modes + 1, 3.0), "held brake while J1 turns");
    corrupt(poke(&bytes, modes + 5, 2.0), "saw-tooth 2 at u well below 2 / b0");
    corrupt(poke(&bytes, modes + 5, 1e9), "tooth index beyond the last tooth");
    corrupt(poke(&bytes, modes + 2, 1.0), "clipping without a sliding smoothed brake");
    corrupt(poke(&bytes, peak, -1.0), "negative peak");
    corrupt(poke(&bytes, logged, 8.0), "a fourth kind of motor overload logged");
    corrupt(poke(&bytes, logged, 0.5), "half an overload logged");
    Simulation::deserialize(&poke(&bytes, logged, 7.0), &p).expect("every kind logged");
    corrupt(poke(&bytes, holds, 1.5), "half a hold");
    corrupt(poke(&bytes, holds, -1.0), "negative holds");
    corrupt(poke(&bytes, holds + 1, -2.0), "negative landings");
    corrupt(poke(&bytes, holds + 2, 2.5), "half an extremum");
    corrupt(poke(&bytes, holds + 3, f64::INFINITY), "infinite last extremum");
    corrupt(poke(&bytes, holds + 4, -0.1), "negative swing");
    corrupt(poke(&bytes, holds + 5, 7.0), "more lasting swings than recognise a cycle");
    corrupt(poke(&bytes, holds + 6, f64::NAN), "twist rate NaN");
    corrupt(poke(&bytes, reached + 2, -1.0), "negative speed reached");
    corrupt(poke(&bytes, reached, f64::NAN), "twist reached NaN");
}

#[test]
fn snapshot_round_trips_in_every_mode_and_keeps_queued_events() {
    let on_supports = Parameters { preloaded: false, ..Parameters::default() };
    let braking = Parameters { load_case: LoadCase::BrakingAtFullSpeed, ..Parameters::default() };
    // (parameters, time, emergency stop input just before the snapshot)
    for (p, t, stop) in [(on_supports, 0.05, false), (braking, 3.0, false), (Parameters::default(), 1.0, true), (braking, 0.0, false)] {
        let mut a = sim(p, 1e-6);
        if t > 0.0 {
            run_to(&mut a, t); // (at t = 0 this would already report the load case's stop)
        }
        if stop {
            a.set_inputs(Inputs { emergency_stop: true, ..Inputs::default() });
        }
        let mut bytes = Vec::new();
        a.serialize(&mut bytes);
        let mut b = Simulation::deserialize(&bytes, &p).expect("own state");
        assert_eq!(a.outputs(), b.outputs());
        let (ea, eb) = (run_to(&mut a, t + 3.0), run_to(&mut b, t + 3.0));
        assert_eq!(ea, eb, "the same events, queued ones included");
        assert_eq!(a.outputs(), b.outputs());
        if stop || p.load_case == LoadCase::BrakingAtFullSpeed && t == 0.0 {
            assert!(matches!(ea.first(), Some(Event::EmergencyStop { .. })), "{ea:?}");
        }
    }
}

/// Peak |Mk|, its time, and the dynamic part: the peak above the static load M2.
fn peak_of(p: Parameters) -> (f64, f64, f64) {
    let mut s = sim(p, 1e-8);
    run_to(&mut s, 10.0);
    let o = s.outputs();
    (o.peak_spring_torque, o.peak_time, o.peak_spring_torque - p.m2)
}

#[test]
fn paper_comparison_of_drive_and_brake_laws() {
    use movable_bridge_powertrain::rules;
    let d = Parameters::default();
    let constant = peak_of(d);
    let cage = peak_of(Parameters { drive: DriveLaw::SquirrelCage, ..d });
    eprintln!("opening from closed (paper Table 5), M2 = {} N.m:", d.m2);
    eprintln!("  NEN 6786 rule {:.3}, damped rule {:.3}", rules::nen(&d), rules::damped(&d));
    eprintln!("  constant torque   peak {:.3} N.m at {:.3} s", constant.0, constant.1);
    eprintln!("  squirrel cage     peak {:.3} N.m at {:.3} s", cage.0, cage.1);
    for b1 in [0.0, -3.0, -6.0] {
        let mut p = Parameters { drive: DriveLaw::SlipRing, ..d };
        p.motor.b1 = b1;
        let r = peak_of(p);
        eprintln!("  slip ring b1 = {b1:4} peak {:.3} N.m at {:.3} s, dynamic part -{:.1} %", r.0, r.1, 100.0 * (1.0 - r.2 / constant.2));
        assert!(r.0 <= constant.0 + 1e-9, "the slip-ring torque never exceeds Mbd = M1");
    }
    let reduction = 1.0 - cage.2 / constant.2;
    eprintln!("  squirrel cage cuts the dynamic part by {:.1} %", 100.0 * reduction);
    // The paper reports roughly 30 %.
    assert!((0.25..0.35).contains(&reduction), "reduction {reduction}");
    // Eq. 67 with the exact 2-DOF omega and zeta: the damped constant-torque
    // peak is M2 + e Ma (1 + exp(-pi zeta / sqrt(1 - zeta^2))).
    let x = exact(&d);
    let ema = x.e * (d.m1 - d.m2);
    let eq67 = ema * (1.0 + (-std::f64::consts::PI * x.zeta / (1.0 - x.zeta * x.zeta).sqrt()).exp());
    assert!((constant.2 - eq67).abs() < 1e-6, "Eq. 67: {eq67} vs {}", constant.2);

    let mut brake = Parameters { load_case: LoadCase::BrakingAtFullSpeed, ..d };
    brake.brake.law = BrakeLaw::Constant;
    let constant_brake = peak_of(brake);
    eprintln!("braking at full speed (paper Table 8):");
    eprintln!("  NEN 6786 rule {:.3}, damped rule {:.3}", rules::nen(&brake), rules::damped(&brake));
    eprintln!("  constant brake    peak {:.3} N.m at {:.3} s", constant_brake.0, constant_brake.1);
    brake.brake.law = BrakeLaw::Smoothed;
    let mut best = 0.0f64;
    for c in [0.05, 0.1, 1.0, 10.0] {
        brake.brake.c1 = c;
        brake.brake.c2 = c;
        let r = peak_of(brake);
        let red = 1.0 - r.2 / constant_brake.2;
        best = best.max(red);
        eprintln!("  smoothed c = {c:5} peak {:.3} N.m at {:.3} s, dynamic part -{:.1} %", r.0, r.1, 100.0 * red);
        assert!(r.0 <= constant_brake.0 + 1e-9, "a smoothed brake never beats the constant brake's peak");
    }
    // The paper reports at most about 14 %; its brake does not hold J1, ours
    // does (docs/model.md §4), so with soft brakes the peak comes from the swing of
    // J2 after the stop and the figures are not comparable: printed only.
    eprintln!("  largest reduction of the braking peak's dynamic part: {:.1} %", 100.0 * best);
}

#[test]
fn slip_ring_switches_are_located_on_their_bounds() {
    for b1 in [0.0, -3.0, -6.0] {
        let mut p = Parameters { drive: DriveLaw::SlipRing, ..Parameters::default() };
        p.motor.b1 = b1;
        let mut s = sim(p, 1e-6);
        let events = run_to(&mut s, 5.0);
        let times: Vec<f64> =
            events.iter().filter_map(|e| if let Event::DriveBranch { t, .. } = e { Some(*t) } else { None }).collect();
        // floor(b0 (1 - sb)) = 2 tooth edges, then the natural curve.
        assert_eq!(times.len(), 3, "b1 = {b1}: {events:?}");
        let bounds = [1.0 / p.motor.b0, 2.0 / p.motor.b0, 1.0 - p.motor.sb];
        for (t, bound) in times.iter().zip(bounds) {
            let mut s = sim(p, 1e-6);
            run_to(&mut s, *t);
            let u = s.outputs().w1 / p.w_sync();
            assert!((u - bound).abs() < 1e-9, "b1 = {b1}: switch at u = {u}, bound {bound}");
        }
    }
}

/// A clipped brake whose sliding speed passes right through the pulse's
/// window within one sample of a step (odd seed 249's case 49 of the
/// tolerance test). The brake slips from its hold at zero sliding speed,
/// below the window (0.44 to 6.38 rad/s), and with no brake torque the
/// drive pulls J1 through the window in about 7 ms of a long step. Watched
/// as a window (negative inside it), DOP853 at 1e-7 found the switch
/// positive at every sample, left the brake clipped, and J1 ran away to
/// -133 rad/s: the peak 34 % off. The locator now watches the edge the
/// speed must cross first. Checked against the model's own rule, not a
/// reference run: wherever the sliding speed lies inside the window the
/// brake has torque (B > 0 there), at every tolerance; and the runs agree
/// with the one at 1e-12. A snapshot taken inside the step whose event is
/// the window's edge restores and continues bit for bit (the reader had
/// refused the edge as a switch the modes do not watch).
#[test]
fn a_sliding_speed_that_passes_through_the_pulse_window_is_seen() {
    let (p, inputs) = sets::slip_through_the_pulse_window();
    let window = Powertrain::new(&p, Default::default()).unwrap().0.brake_window.expect("a pulse window");
    let run = |tol: f64| {
        let mut s = Simulation::new(p, 0.0, Some(tol), inputs).unwrap();
        let mut slip = None;
        s.advance(1.2828, &mut |e| if let Event::BrakeSlips { t, .. } = e { slip = Some(*t) }).unwrap();
        assert!(slip.is_some_and(|t| t > 1.2), "test premise: the hold gives way at 1.2827 s");
        // A snapshot taken here, inside the step that enters the window,
        // restores and continues bit for bit.
        let mut bytes = Vec::new();
        s.serialize(&mut bytes);
        let mut restored = Simulation::deserialize(&bytes, &p).unwrap_or_else(|e| panic!("tol {tol:e}: own state refused: {e}"));
        restored.advance(2.0, &mut |_| {}).unwrap();
        for i in 1..=300 {
            s.advance(1.2828 + 0.0001 * i as f64, &mut |_| {}).unwrap();
            let o = s.outputs();
            let v = -o.w1; // sliding backward
            if v > window.0 * 1.001 && v < window.1 * 0.999 {
                assert!(o.brake_torque.abs() > 0.0, "tol {tol:e}: no brake torque at sliding speed {v} inside {window:?}");
            }
        }
        let at_2s = s.clone();
        let mut at_2s = at_2s;
        at_2s.advance(2.0, &mut |_| {}).unwrap();
        assert_eq!(at_2s.outputs(), restored.outputs(), "tol {tol:e}: the restored run took other steps");
        s.advance(8.0, &mut |_| {}).unwrap();
        s.outputs()
    };
    let reference = run(1e-12);
    for tol in [1e-5, 1e-6, 1e-7, 1e-8, 1e-9] {
        let o = run(tol);
        let e = (o.peak_spring_torque - reference.peak_spring_torque).abs() / reference.peak_spring_torque;
        assert!(e < 10.0 * tol, "tol {tol:e}: peak off by {e:e}");
    }
}

#[test]
fn grazing_lift_off_does_not_chatter() {
    // Review finding: phi2 dips a rounding error below zero right after
    // lift-off; with the landing armed only while w2 < 0 this is no landing.
    for (m1, tol) in [(3.6771, 1e-3), (3.6781, 1e-2), (3.6756, 1e-4)] {
        let p = Parameters { preloaded: false, c: 0.0, m1, ..Parameters::default() };
        let mut s = sim(p, tol);
        let mut n = 0usize;
        s.advance(5.0, &mut |e| {
            if matches!(e, Event::LiftOff { .. } | Event::Landing { .. }) {
                n += 1
            }
        })
        .expect("completes");
        assert!(n < 50, "M1 = {m1}, tol {tol}: {n} lift-off/landing events");
        assert!(s.stats().accepted < 100_000, "{:?}", s.stats());
    }
}

#[test]
fn a_motor_stalled_against_the_closed_deck_rests_without_chattering() {
    // A slip-ring motor closing the bridge lands the deck and then pushes it
    // onto its supports at standstill torque: it comes to rest at u = 0, on
    // the bound between standstill and the first tooth. At 1e-9 rounding
    // noise crossed that bound every few 1e-14 s until the step budget was
    // used up (the tolerance test's seed 23). The rest point is a closed
    // form: J1 still, the deck on its supports, the spring carrying Mbd.
    let mut p = Parameters {
        direction: Direction::Closing,
        drive: DriveLaw::SlipRing,
        j1: 0.025978217613846888,
        j2: 0.25881475471349413,
        k: 10.34268032814088,
        c: 0.12245168200746458,
        m2: 2.830577570567361,
        wn: 4.490058533809914,
        w0: -15.0,
        preloaded: false,
        ..Parameters::default()
    };
    (p.motor.mst, p.motor.mbd, p.motor.sb, p.motor.b0, p.motor.b1) =
        (1.9562540442724656, 5.391037585723197, 0.885169714842645, 3.011614931326532, -4.3891436611387835);
    for tol in [1e-6, 1e-9, 1e-12] {
        let mut s = sim(p, tol);
        let branch_changes = run_to(&mut s, 10.0).iter().filter(|e| matches!(e, Event::DriveBranch { .. })).count();
        assert!(branch_changes < 50, "tol {tol:e}: {branch_changes} branch changes");
        assert!(s.stats().accepted < 20_000, "tol {tol:e}: {:?}", s.stats());
        let o = s.outputs();
        let spring = s.powertrain().shaft_torque(s.state());
        assert!(o.w1.abs() < 1e-6 && o.w2 == 0.0, "tol {tol:e}: w1 = {}, w2 = {}", o.w1, o.w2);
        assert!((spring + p.motor.mbd).abs() < 1e-6 * p.motor.mbd, "tol {tol:e}: spring {spring}, Mbd {}", p.motor.mbd);
    }
}

/// The squirrel-cage curve of docs/model.md §3 (Eq. 79-88), written out
/// here from the manufacturer's data, independent of the library's.
fn squirrel_cage_torque(m: &movable_bridge_powertrain::model::params::MotorData, s: f64) -> f64 {
    let (mst, mbd, sb) = (m.mst, m.mbd, m.sb);
    let a1 = (mst * (1.0 + sb * sb) - 2.0 * mbd * sb) / (mbd - mst);
    let b = mst * (1.0 + a1 + sb * sb);
    b * s / (s * s + a1 * s + sb * sb)
}

/// When the speed of a squirrel-cage drive, in its own direction and per
/// unit of the synchronous speed, first passes `level` (falling or rising),
/// and its rate there: classic RK4 (h = 1e-5 s) of docs/model.md §1-2's
/// equations from the load case's start (load cases 1 preloaded and 2),
/// linear between steps.
fn motor_crossing(p: &Parameters, level: f64, falling: bool) -> (f64, f64) {
    let sign = if p.direction == Direction::Closing { -1.0 } else { 1.0 };
    let w_sync = p.wn / (1.0 - p.motor.sn);
    let rhs = |y: [f64; 3]| {
        let [theta, w1, w2] = y;
        let ms = p.k * theta + p.c * (w1 - w2);
        let md = sign * squirrel_cage_torque(&p.motor, 1.0 - sign * w1 / w_sync);
        [w1 - w2, (md - ms) / p.j1, (ms - p.m2) / p.j2]
    };
    let add = |y: [f64; 3], d: [f64; 3], h: f64| [y[0] + h * d[0], y[1] + h * d[1], y[2] + h * d[2]];
    let start = if p.load_case == LoadCase::AcceleratingAtSpeed { [sign * p.wn, sign * p.wn] } else { [sign * p.w0, 0.0] };
    let (h, mut t, mut y) = (1e-5, 0.0, [p.m2 / p.k, start[0], start[1]]);
    let past = |w1: f64| if falling { sign * w1 / w_sync < level } else { sign * w1 / w_sync > level };
    assert!(!past(y[1]), "starts past the level");
    loop {
        let k1 = rhs(y);
        let k2 = rhs(add(y, k1, h / 2.0));
        let k3 = rhs(add(y, k2, h / 2.0));
        let k4 = rhs(add(y, k3, h));
        let next = [0, 1, 2].map(|i| y[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]));
        if past(next[1]) {
            let w_level = sign * level * w_sync;
            return (t + h * (y[1] - w_level) / (y[1] - next[1]), k1[1]);
        }
        (t, y) = (t + h, next);
        assert!(t < 10.0, "the reference never passes {level}");
    }
}

/// The overloads a run logs to `t_end` in communication steps of `comm`,
/// each with the time of the `advance` that reported it.
fn overloads(p: Parameters, tol: f64, t_end: f64, comm: f64) -> Vec<(f64, Overload, f64, f64)> {
    let mut s = sim(p, tol);
    let mut out = Vec::new();
    for i in 1..=(t_end / comm).round() as usize {
        for e in run_to(&mut s, comm * i as f64) {
            if let Event::MotorOverload { t, how, w1 } = e {
                out.push((t, how, w1, s.time()));
            }
        }
    }
    out
}

#[test]
fn a_squirrel_cage_motor_leaving_its_curves_stable_part_is_logged_where_it_does() {
    let d = Parameters { load_case: LoadCase::AcceleratingAtSpeed, drive: DriveLaw::SquirrelCage, ..Parameters::default() };
    let w_sync = d.wn / (1.0 - d.motor.sn);
    let (sb, wn) = (d.motor.sb, d.wn);
    // (data, what it must log in 5 s with the per-unit speed each passes):
    // at speed under 25 N.m, above the breakdown torque of 19.11, opening
    // and mirrored, the motor pulls out and is then turned back; closing,
    // the deck's weight of 15 N.m runs it past its generator breakdown;
    // opening from rest under 15 N.m, above its starting torque of 11.76,
    // it never starts and turns back at once.
    let cases = [
        (Parameters { m2: 25.0, ..d }, vec![(Overload::PullsOut, 1.0 - sb, true), (Overload::DrivenBackwards, 0.0, true)]),
        (Parameters { m2: -25.0, direction: Direction::Closing, ..d }, vec![(Overload::PullsOut, 1.0 - sb, true), (Overload::DrivenBackwards, 0.0, true)]),
        (Parameters { m2: 15.0, direction: Direction::Closing, ..d }, vec![(Overload::Overhauled, 1.0 + sb, false)]),
        (Parameters { m2: 15.0, load_case: LoadCase::OpeningFromClosed, ..d }, vec![(Overload::DrivenBackwards, 0.0, true)]),
    ];
    for (p, expected) in cases {
        let sign = if p.direction == Direction::Closing { -1.0 } else { 1.0 };
        let truth: Vec<(f64, f64)> = expected.iter().map(|&(_, level, falling)| motor_crossing(&p, level, falling)).collect();
        for tol in [1e-5, 1e-7, 1e-9] {
            // One long step, and 1 ms communication steps: the same reports.
            for comm in [5.0_f64, 1e-3] {
                let what = format!("{:?} {:?}, M2 = {}, tol {tol:e}, comm {comm}", p.load_case, p.direction, p.m2);
                let got = overloads(p, tol, 5.0, comm);
                assert_eq!(got.iter().map(|g| g.1).collect::<Vec<_>>(), expected.iter().map(|e| e.0).collect::<Vec<_>>(), "{what}: {got:?}");
                for (&(t, how, w1, reported_by), (&(_, level, _), &(t_ref, slope))) in got.iter().zip(expected.iter().zip(&truth)) {
                    assert!((w1 - sign * level * w_sync).abs() <= 1e-12 * w_sync, "{what}: {how:?} at w1 = {w1}");
                    // In time, the speed error the tolerance allows (of the
                    // largest speed, at least wn) over the rate there; from
                    // rest the reference's crossing is at t = 0 exactly.
                    let allowed = 10.0 * tol * wn / slope.abs();
                    assert!((t - t_ref).abs() <= allowed, "{what}: {how:?} at {t}, reference {t_ref}, allowed {allowed:e}");
                    // Reported by the advance whose span holds it.
                    assert!(t <= reported_by && t >= reported_by - comm, "{what}: {how:?} at {t}, reported at {reported_by}");
                }
            }
        }
    }
}

#[test]
fn a_snapshot_or_a_restart_inside_the_step_of_an_overload_keeps_the_log_right() {
    // Load case 2 under 25 N.m: the motor pulls out (1.10 s) and is turned
    // back later. Stopped at the last millisecond before the pull-out,
    // inside the step that holds it (steps here are tens of ms): the step
    // under way carries the crossing still to come.
    let p = Parameters { load_case: LoadCase::AcceleratingAtSpeed, drive: DriveLaw::SquirrelCage, m2: 25.0, ..Parameters::default() };
    let key = |v: &[Event]| v.iter().filter_map(|e| if let Event::MotorOverload { t, how, .. } = e { Some((t.to_bits(), *how)) } else { None }).collect::<Vec<_>>();
    let mut whole = sim(p, 1e-6);
    let reference = key(&run_to(&mut whole, 5.0));
    assert_eq!(reference.iter().map(|r| r.1).collect::<Vec<_>>(), [Overload::PullsOut, Overload::DrivenBackwards]);
    let t_pull = f64::from_bits(reference[0].0);
    let t_stop = (t_pull / 1e-3).floor() * 1e-3;
    let mut a = sim(p, 1e-6);
    let mut before = run_to(&mut a, t_stop);
    assert_eq!(key(&before), [], "nothing before the pull-out");
    let mut bytes = Vec::new();
    a.serialize(&mut bytes);
    let mut b = Simulation::deserialize(&bytes, &p).expect("own state");
    for (what, s) in [("continued", &mut a), ("restored", &mut b)] {
        let mut events = before.clone();
        events.extend(run_to(s, 5.0));
        assert_eq!(key(&events), reference, "{what}");
    }
    // The same stop, then an emergency stop: the run restarts there, the
    // step that held the pull-out is abandoned, and the motor, switched
    // off before it, slows through its breakdown speed under the brake
    // without being reported.
    let mut c = sim(p, 1e-6);
    before = run_to(&mut c, t_stop);
    c.set_inputs(Inputs { emergency_stop: true, ..Inputs::default() });
    before.extend(run_to(&mut c, 5.0));
    assert_eq!(key(&before), [], "{before:?}");
    assert!(matches!(before[..], [Event::EmergencyStop { t, .. }, ..] if t == t_stop), "{before:?}");
    assert!(c.outputs().w1 < 0.6 * p.wn / (1.0 - p.motor.sn), "test premise: it slows through it (w1 = {})", c.outputs().w1);
}

#[test]
fn the_overloads_logged_do_not_depend_on_the_communication_grid() {
    // An opening started at 70 rad/s under 16.6 N.m: the motor pulls out,
    // recovers, runs near its breakdown speed (63.15 rad/s) and settles at
    // 78 rad/s. Logged per step and once a run, the same at every grid.
    let p = Parameters { drive: DriveLaw::SquirrelCage, m2: 16.6, w0: 70.0, ..Parameters::default() };
    for tol in [1e-5, 1e-8] {
        let one = overloads(p, tol, 10.0, 10.0);
        assert_eq!(one.len(), 1, "tol {tol:e}: {one:?}");
        assert_eq!(one[0].1, Overload::PullsOut);
        for comm in [0.1, 0.01, 1e-3] {
            let got = overloads(p, tol, 10.0, comm);
            let key = |v: &[(f64, Overload, f64, f64)]| v.iter().map(|g| (g.0.to_bits(), g.1, g.2.to_bits())).collect::<Vec<_>>();
            assert_eq!(key(&got), key(&one), "tol {tol:e}, comm {comm}");
        }
    }
}

#[test]
fn only_the_default_squirrel_cage_run_onto_the_supports_is_overloaded() {
    // Opening from rest the motor passes breakdown upward, at speed it runs
    // above it, and braking, past it downward with the motor off: none of
    // these is an overload. Closing onto the supports is: the motor pushes
    // the deck down onto them, stalls as the shaft winds up, and the shaft
    // turns it back through standstill (at 0.83 s).
    for load_case in [LoadCase::OpeningFromClosed, LoadCase::AcceleratingAtSpeed, LoadCase::BrakingAtFullSpeed] {
        for direction in [Direction::Opening, Direction::Closing] {
            for preloaded in [true, false] {
                let p = Parameters { load_case, direction, preloaded, drive: DriveLaw::SquirrelCage, ..Parameters::default() };
                let mut s = sim(p, 1e-6);
                let events = run_to(&mut s, 10.0);
                let logged: Vec<Overload> = events.iter().filter_map(|e| if let Event::MotorOverload { how, .. } = e { Some(*how) } else { None }).collect();
                let onto_supports = load_case == LoadCase::OpeningFromClosed && direction == Direction::Closing && !preloaded;
                let expected = if onto_supports { vec![Overload::DrivenBackwards] } else { vec![] };
                assert_eq!(logged, expected, "{load_case:?} {direction:?} preloaded {preloaded}: {events:?}");
            }
        }
    }
    // Braking does pass the breakdown speed (0.6 wSync) on its way down.
    let p = Parameters { load_case: LoadCase::BrakingAtFullSpeed, drive: DriveLaw::SquirrelCage, ..Parameters::default() };
    let mut s = sim(p, 1e-6);
    run_to(&mut s, 10.0);
    assert!(s.outputs().w1.abs() < 0.1 * p.wn);
}

/// Every active switching function is non-negative at every point of a fine
/// grid: a crossing the event location missed would show up here.
fn assert_no_missed_switch(p: Parameters, tol: f64, stop_at: Option<f64>, t_end: f64, what: &str) {
    let mut s = sim(p, tol);
    let n = (t_end / 1e-3).round() as usize;
    for i in 1..=n {
        let t = i as f64 * 1e-3;
        if stop_at.is_some_and(|ts| (t - ts).abs() < 5e-4) {
            s.set_inputs(Inputs { emergency_stop: true, ..Inputs::default() });
        }
        run_to(&mut s, t);
        let pt = s.powertrain();
        for sw in pt.switches().iter() {
            let g = pt.switch_value(sw, s.state());
            assert!(g >= -1e-6, "{what}: {sw:?} = {g} at t = {t} in {:?}", pt.modes);
        }
    }
}

#[test]
fn no_switching_function_is_stepped_over() {
    // The three misses the review's random search found, then the defaults.
    let mut a = Parameters {
        direction: Direction::Closing,
        m1: 20.70,
        m2: 14.14,
        c: 0.0,
        wn: 6.98,
        preloaded: false,
        ..Parameters::default()
    };
    a.brake = movable_bridge_powertrain::model::params::BrakeData {
        law: BrakeLaw::Smoothed,
        mmax: 15.17,
        mhold: 29.10,
        c1: 0.05,
        c2: 10.0,
        normalize: true,
    };
    assert_no_missed_switch(a, 1e-8, Some(2.755), 10.0, "closing, smoothed brake");
    let mut b = Parameters { drive: DriveLaw::SquirrelCage, c: 0.152, m1: 19.07, m2: 8.52, wn: 40.78, ..Parameters::default() };
    b.brake.law = BrakeLaw::Constant;
    b.brake.mmax = 4.68;
    b.brake.mhold = 11.52;
    assert_no_missed_switch(b, 1e-8, Some(1.78), 10.0, "squirrel cage, weak constant brake");
    let c = Parameters { drive: DriveLaw::SlipRing, direction: Direction::Closing, ..Parameters::default() };
    assert_no_missed_switch(c, 1e-6, None, 5.0, "closing slip ring");
    for (what, p) in load_case_variants() {
        assert_no_missed_switch(p, 1e-6, None, 10.0, what);
    }
}

#[test]
fn peaks_converge_with_the_tolerance_for_every_law_and_direction() {
    let d = Parameters::default();
    let mut cases = Vec::new();
    for direction in [Direction::Opening, Direction::Closing] {
        for drive in [DriveLaw::Constant, DriveLaw::SquirrelCage, DriveLaw::SlipRing] {
            for load_case in [LoadCase::OpeningFromClosed, LoadCase::AcceleratingAtSpeed] {
                cases.push(Parameters { direction, drive, load_case, ..d });
            }
        }
        for law in [BrakeLaw::Constant, BrakeLaw::Smoothed] {
            let mut p = Parameters { direction, load_case: LoadCase::BrakingAtFullSpeed, ..d };
            p.brake.law = law;
            cases.push(p);
        }
        cases.push(Parameters { direction, preloaded: false, ..d });
    }
    for p in cases {
        let peak = |tol: f64| {
            let mut s = sim(p, tol);
            run_to(&mut s, 10.0);
            (s.outputs().peak_spring_torque, s.outputs().peak_time)
        };
        let (coarse, fine) = (peak(1e-6), peak(1e-11));
        let rel = ((coarse.0 - fine.0) / fine.0).abs();
        assert!(rel < 1e-5, "{:?} {:?} {:?}: peak {coarse:?} at 1e-6, {fine:?} at 1e-11", p.direction, p.drive, p.load_case);
    }
}

#[test]
fn closing_constant_brake_slides_backward_by_the_closed_form() {
    let mut p = Parameters { load_case: LoadCase::BrakingAtFullSpeed, direction: Direction::Closing, ..Parameters::default() };
    p.brake.law = BrakeLaw::Constant;
    let x = exact(&p);
    // w1 < 0: the brake pushes +Mmax on J1; M2 still closes.
    let mk_eq = x.e * p.brake.mmax + (1.0 - x.e) * p.m2;
    let truth = move |t: f64| oscillator(p.m2, 0.0, mk_eq, x.omega, x.zeta, t);
    let t_stop_estimate = p.wn * (p.j1 + p.j2) / (p.brake.mmax - p.m2);
    check_closed_form(p, 0.5 * t_stop_estimate.min(2.0), truth, "closing constant brake");
    let mut s = sim(p, 1e-8);
    run_to(&mut s, 0.1);
    assert!(s.outputs().w1 < 0.0 && s.outputs().brake_torque == -p.brake.mmax);
}

/// Shaft torque of the held drive line (J1 at rest, deck free), from twist
/// `x0` and twist rate `u0`: `J2 x'' + c x' + k x = ML` in closed form
/// (underdamped), `Ms = k x + c x'`.
fn held_shaft_torque(p: &Parameters, ml: f64, x0: f64, u0: f64, t: f64) -> f64 {
    let sigma = p.c / (2.0 * p.j2);
    let wd = (p.k / p.j2 - sigma * sigma).sqrt();
    let a = x0 - ml / p.k;
    let b = (u0 + sigma * a) / wd;
    let (sin, cos, decay) = ((wd * t).sin(), (wd * t).cos(), (-sigma * t).exp());
    let x = decay * (a * cos + b * sin);
    let dx = decay * ((wd * b - sigma * a) * cos - (sigma * b + wd * a) * sin);
    ml + p.k * x + p.c * dx
}

#[test]
fn a_hold_proved_secure_is_never_exceeded_by_the_held_oscillation() {
    use movable_bridge_powertrain::model::powertrain::{BrakeMode, Loads, DTHETA, THETA, W2};
    // Random drive lines and held states, each with a capacity drawn around
    // the largest net torque the closed form reaches over 30 periods: where
    // the event locator is told the hold is secure (and stops watching it),
    // the exact motion must stay below the capacity.
    let mut seed = 0x9E37_79B9_7F4A_7C15u64;
    let mut uniform = |lo: f64, hi: f64| {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        lo + (hi - lo) * (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    let (mut proved, mut refused) = (0, 0);
    for _ in 0..600 {
        let mut p = Parameters { load_case: LoadCase::BrakingAtFullSpeed, ..Parameters::default() };
        p.k = uniform(0.2, 5.0);
        p.j2 = uniform(0.005, 0.1);
        p.c = uniform(0.0, 0.5) * (p.k * p.j2).sqrt(); // zeta below 1/4
        p.m2 = uniform(-10.0, 10.0);
        let motor_on = uniform(0.0, 1.0) < 0.3;
        let (x0, u0) = (p.m2 / p.k + uniform(-10.0, 10.0) / p.k, uniform(-3.0, 3.0));
        let loads = Loads { drive_torque: 0.0, load_torque: uniform(-2.0, 2.0) };
        let ml = p.m2 + loads.load_torque;
        let md = if motor_on { p.m1 } else { 0.0 };
        let period = std::f64::consts::TAU / (p.k / p.j2).sqrt();
        let reach = (0..=30_000)
            .map(|i| (md - held_shaft_torque(&p, ml, x0, u0, 30.0 * period * i as f64 / 30_000.0)).abs())
            .fold(0.0, f64::max);
        p.brake.mhold = reach * uniform(0.9, 1.8);
        let Ok((mut pt, mut y)) = Powertrain::new(&p, loads) else { continue };
        pt.modes.emergency_stop = !motor_on;
        pt.modes.brake = BrakeMode::Stuck;
        (y[THETA], y[DTHETA], y[W2]) = (x0, u0, -u0);
        assert_eq!(pt.motor_torque(&y), md);
        if pt.hold_is_secure(&y) {
            proved += 1;
            assert!(reach < pt.hold_capacity, "proved, yet the net torque reaches {reach} > {} ({p:?})", pt.hold_capacity);
        } else {
            refused += 1;
        }
    }
    eprintln!("hold proof: {proved} proved, {refused} refused");
    assert!(proved >= 100 && refused >= 100, "{proved} proved, {refused} refused");
}

#[test]
fn a_hold_lost_to_the_oscillations_overshoot_slips_at_the_closed_form_time() {
    use movable_bridge_powertrain::model::powertrain::{DTHETA, THETA};
    let held_at = |s: &mut Simulation| {
        run_to(s, 10.0).iter().find_map(|e| if let Event::BrakeHeld { t, .. } = e { Some(*t) } else { None }).expect("held")
    };
    let p0 = Parameters { load_case: LoadCase::BrakingAtFullSpeed, ..Parameters::default() };
    let t_held = held_at(&mut sim(p0, 1e-10));
    let mut s = sim(p0, 1e-10);
    run_to(&mut s, t_held);
    let (x0, u0, ml) = (s.state()[THETA], s.state()[DTHETA], s.powertrain().load());
    // The default capacity is proved to hold: the locator watches nothing.
    run_to(&mut s, t_held + 0.5);
    assert!(s.powertrain().hold_is_secure(s.state()), "default hold not proved");
    // A capacity between the load and the first overshoot of the shaft
    // torque: the hold survives the stop and is lost at the overshoot.
    let ms = |t: f64| held_shaft_torque(&p0, ml, x0, u0, t);
    let wd = (p0.k / p0.j2).sqrt();
    let grid = |i: usize| std::f64::consts::TAU / wd * i as f64 / 10_000.0;
    let first_peak = (0..=10_000).map(|i| ms(grid(i))).fold(f64::MIN, f64::max);
    let mut p = p0;
    p.brake.mhold = 0.5 * (ml.abs() + first_peak);
    assert!(p.brake.mhold > ms(0.0).abs() && p.brake.mhold > ml.abs());
    // Closed-form slip time: the first grid cell where Ms passes Mhold, bisected.
    let i = (0..10_000).find(|&i| ms(grid(i + 1)) >= p.brake.mhold).expect("crosses");
    let (mut a, mut b) = (grid(i), grid(i + 1));
    for _ in 0..60 {
        let m = 0.5 * (a + b);
        if ms(m) >= p.brake.mhold { b = m } else { a = m }
    }
    let t_slip_exact = t_held + b;
    let mut s = sim(p, 1e-10);
    let events = run_to(&mut s, t_slip_exact + 0.5);
    let slip = events.iter().find_map(|e| if let Event::BrakeSlips { t, forward } = e { Some((*t, *forward)) } else { None });
    let (t_slip, forward) = slip.unwrap_or_else(|| panic!("no slip: {events:?}"));
    assert!(!forward, "the shaft pushes J1 back");
    assert!((t_slip - t_slip_exact).abs() < 1e-6, "slip at {t_slip}, closed form {t_slip_exact}");
}

/// `max_error` on a grid of 1000 points, and the rhs evaluations the run took.
fn error_and_work(mut s: Simulation, t_end: f64, truth: impl Fn(f64) -> f64) -> (f64, u64) {
    let (err, _) = max_error(&mut s, t_end, 1000, truth);
    (err, s.stats().rhs_evals)
}

#[test]
fn an_undamped_run_with_a_stop_time_keeps_its_tolerance_for_less_work() {
    // Undamped, the drive line remembers every error for ever; a run that
    // declares its stop time sizes the local target for the 9.5 periods it
    // lasts. Against Eq. 10, relative to the peak (Eq. 12): within 10 tol.
    let p = Parameters { c: 0.0, ..Parameters::default() };
    let x = exact(&p);
    let ma = p.m1 - p.m2;
    let truth = move |t: f64| p.m2 + x.e * ma * (1.0 - (x.omega * t).cos());
    let peak = p.m2 + 2.0 * x.e * ma;
    let periods = 10.0 * x.omega / std::f64::consts::TAU;
    for tol in [1e-5, 1e-7, 1e-9] {
        let declared = Simulation::with_stop_time(p, 0.0, Some(10.0), Some(tol), Inputs::default()).unwrap();
        let open = sim(p, tol);
        // The local target: a tenth of tol, times 4 / (periods of the run)
        // instead of the floor of 1/100 for a memory without end.
        assert!((declared.local_target() - tol * 0.1 * 4.0 / periods).abs() <= 1e-12 * tol, "{}", declared.local_target());
        assert!((open.local_target() - tol * 0.1 * 1e-2).abs() <= 1e-12 * tol, "{}", open.local_target());
        let (err_declared, work_declared) = error_and_work(declared, 10.0, truth);
        let (err_open, work_open) = error_and_work(open, 10.0, truth);
        eprintln!(
            "undamped opening, tol {tol:e}: stop time declared {:.2} tol, {work_declared} rhs; not declared {:.2} tol, {work_open} rhs",
            err_declared / peak / tol,
            err_open / peak / tol
        );
        assert!(err_declared <= 10.0 * tol * peak, "tol {tol:e}: {err_declared:.2e} N.m");
        assert!(work_declared < work_open, "tol {tol:e}: {work_declared} rhs against {work_open}");
    }
}

#[test]
fn a_snapshot_keeps_the_run_length_it_was_set_up_for() {
    use movable_bridge_powertrain::simulation::StateError;
    let p = Parameters { c: 0.0, ..Parameters::default() };
    let mut a = Simulation::with_stop_time(p, 1.0, Some(11.0), Some(1e-7), Inputs::default()).unwrap();
    run_to(&mut a, 3.21);
    let mut bytes = Vec::new();
    a.serialize(&mut bytes);
    let mut b = Simulation::deserialize(&bytes, &p).expect("own state");
    assert_eq!((b.run_length(), b.local_target()), (Some(10.0), a.local_target()));
    run_to(&mut a, 9.0);
    run_to(&mut b, 9.0);
    assert_eq!(a.outputs(), b.outputs(), "continuation bit for bit");
    // Words 25 and 26 after the header: the run length's flag and value.
    for (flag, value) in [(1.0, -1.0), (0.0, 10.0), (0.5, 10.0), (1.0, f64::NAN)] {
        let bad = poke(&poke(&bytes, 25, flag), 26, value);
        assert!(matches!(Simulation::deserialize(&bad, &p), Err(StateError::Corrupt { .. })), "flag {flag}, length {value} accepted");
    }
}

/// The steppers form only the mechanical components of their intermediate
/// stages (`OdeSystem::STATES_READ`): that is exact only if no law reads
/// the work integrals. In every mode of every law, the derivative with the
/// integrals at zero and at garbage (NaN, huge) must agree bit for bit.
#[test]
fn the_derivative_reads_only_the_mechanical_state() {
    use movable_bridge_powertrain::model::powertrain::{BrakeMode, DeckMode, Loads, DTHETA, MECHANICAL, N, PHI2, THETA, W2};
    let mut checked = 0;
    for load_case in [LoadCase::OpeningFromClosed, LoadCase::AcceleratingAtSpeed, LoadCase::BrakingAtFullSpeed] {
        for drive in [DriveLaw::Constant, DriveLaw::SquirrelCage, DriveLaw::SlipRing, DriveLaw::External] {
            for law in [BrakeLaw::Constant, BrakeLaw::Smoothed] {
                let mut p = Parameters { load_case, drive, ..Parameters::default() };
                p.brake.law = law;
                let (mut pt, y0) = Powertrain::new(&p, Loads { drive_torque: 3.0, load_torque: -1.0 }).expect("valid");
                for brake in [BrakeMode::Released, BrakeMode::Forward, BrakeMode::Backward, BrakeMode::Stuck] {
                    for deck in [DeckMode::Free, DeckMode::OnSupports] {
                        for (emergency_stop, brake_clipped) in [(false, false), (true, false), (true, true)] {
                            (pt.modes.brake, pt.modes.deck, pt.modes.emergency_stop, pt.modes.brake_clipped) = (brake, deck, emergency_stop, brake_clipped);
                            let mut y = y0;
                            (y[THETA], y[PHI2], y[DTHETA], y[W2]) = (0.37, 1.9, -2.3, 41.0);
                            let clean = pt.derivative(&y);
                            for garbage in [f64::NAN, 1e300, -7.0] {
                                for i in MECHANICAL..N {
                                    y[i] = garbage;
                                }
                                let d = pt.derivative(&y);
                                assert!(
                                    (0..N).all(|i| d[i].to_bits() == clean[i].to_bits()),
                                    "{load_case:?}, {drive:?} drive, {law:?} brake, {:?}: {d} vs {clean}",
                                    pt.modes
                                );
                                checked += 1;
                            }
                        }
                    }
                }
            }
        }
    }
    assert_eq!(checked, 3 * 4 * 2 * 4 * 2 * 3 * 3);
}
