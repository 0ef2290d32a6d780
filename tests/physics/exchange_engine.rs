//! The Model Exchange engine driven as an importer drives it: a classical
//! fixed-step Runge-Kutta (RK4, written here, independent of the crate's
//! stepper) with its own event locator (bisection on the indicators), against
//! the Co-Simulation engine and the closed forms: peaks, peak times, final
//! states and the times of every mode switch.

use movable_bridge_powertrain::model::params::{BrakeLaw, Direction, DriveLaw, LoadCase, Parameters};
use movable_bridge_powertrain::simulation::exchange::{
    Exchange, INACTIVE, INDICATOR_COUNT, STATE_COUNT, TWIST_RATE_INDICATOR,
};
use movable_bridge_powertrain::{Event, Inputs, Simulation};

#[path = "sets.rs"]
mod sets;

type X = [f64; STATE_COUNT];

/// The importer side: RK4 over the engine's right-hand side.
struct Importer {
    ex: Exchange,
    events: Vec<Event>,
    /// Events located by the indicators (twist extrema included).
    located: usize,
}

fn rhs(ex: &mut Exchange, t: f64, x: &X) -> X {
    ex.set_time(t).unwrap();
    ex.set_states(x).unwrap();
    ex.derivatives()
}

fn rk4(ex: &mut Exchange, t: f64, x: &X, h: f64) -> X {
    let axpy = |a: &X, s: f64, k: &X| -> X { std::array::from_fn(|i| a[i] + s * k[i]) };
    let k1 = rhs(ex, t, x);
    let k2 = rhs(ex, t + 0.5 * h, &axpy(x, 0.5 * h, &k1));
    let k3 = rhs(ex, t + 0.5 * h, &axpy(x, 0.5 * h, &k2));
    let k4 = rhs(ex, t + h, &axpy(x, h, &k3));
    std::array::from_fn(|i| x[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]))
}

/// A sign change of an indicator between two points (an indicator that
/// starts on zero, as a switch entered on its boundary does, has not crossed).
fn crossed(z0: &[f64; INDICATOR_COUNT], z1: &[f64; INDICATOR_COUNT]) -> bool {
    z0.iter().zip(z1).any(|(&a, &b)| (a > 0.0 && b <= 0.0) || (a < 0.0 && b >= 0.0))
}

impl Importer {
    fn new(p: Parameters, inputs: Inputs) -> Importer {
        let mut events = Vec::new();
        let ex = Exchange::new(p, 0.0, inputs, &mut |e| events.push(*e)).expect("valid parameters");
        Importer { ex, events, located: 0 }
    }

    fn indicators_at(&mut self, t: f64, x: &X) -> [f64; INDICATOR_COUNT] {
        self.ex.set_time(t).unwrap();
        self.ex.set_states(x).unwrap();
        self.ex.event_indicators()
    }

    /// The event iteration, as an importer does it: until nothing more is due.
    fn event(&mut self) {
        let events = &mut self.events;
        while self.ex.update_discrete_states(&mut |e| events.push(*e)).expect("no chattering").needs_more {}
    }

    /// Integrate to `t_end` with steps of at most `h`, locating every crossing
    /// to 1e-13 s and handling it there (at the point just past it).
    fn run(&mut self, t_end: f64, h: f64) {
        self.run_to_events(t_end, h, usize::MAX);
    }

    /// `run`, stopping right after the `events`-th located event.
    fn run_to_events(&mut self, t_end: f64, h: f64, events: usize) {
        let mut t = self.ex.time();
        let mut x = self.ex.states();
        let mut z0 = self.ex.event_indicators();
        let mut located = 0;
        while t < t_end && located < events {
            let step = h.min(t_end - t);
            let x1 = rk4(&mut self.ex, t, &x, step);
            let z1 = self.indicators_at(t + step, &x1);
            if !crossed(&z0, &z1) {
                (t, x, z0) = (t + step, x1, z1);
                self.ex.completed_integrator_step();
                continue;
            }
            let (mut lo, mut hi) = (0.0, step);
            while hi - lo > 1e-13 {
                let mid = 0.5 * (lo + hi);
                let xm = rk4(&mut self.ex, t, &x, mid);
                if crossed(&z0, &self.indicators_at(t + mid, &xm)) {
                    hi = mid;
                } else {
                    lo = mid;
                }
            }
            let xe = rk4(&mut self.ex, t, &x, hi);
            self.ex.set_time(t + hi).unwrap();
            self.ex.set_states(&xe).unwrap();
            self.ex.completed_integrator_step();
            self.event();
            self.located += 1;
            located += 1;
            t += hi;
            x = self.ex.states();
            z0 = self.ex.event_indicators();
        }
        self.ex.set_time(t).unwrap();
        self.ex.set_states(&x).unwrap();
    }
}

fn cs_run(p: Parameters, inputs: Inputs, t_end: f64, events: &mut Vec<Event>) -> Simulation {
    let mut s = Simulation::new(p, 0.0, Some(1e-10), inputs).expect("valid parameters");
    s.advance(t_end, &mut |e| events.push(*e)).expect("advance");
    s
}

/// Same kinds of events in the same order at the same times (to `dt`).
/// The engine's recognition of cycles is no mode change (it tightens the
/// engine's own error target), nor is a motor's pull-out (which the engine
/// watches along its own steps), so Model Exchange has none to compare.
fn assert_same_events(me: &[Event], cs: &[Event], dt: f64, what: &str) {
    let cs: Vec<Event> = cs.iter().filter(|e| !matches!(e, Event::Cycles { .. } | Event::MotorOverload { .. })).copied().collect();
    let kind = |e: &Event| std::mem::discriminant(e);
    assert_eq!(me.len(), cs.len(), "{what}: ME {me:?}\nCS {cs:?}");
    for (a, b) in me.iter().zip(&cs) {
        assert_eq!(kind(a), kind(b), "{what}: ME {me:?}\nCS {cs:?}");
        assert!((a.time() - b.time()).abs() <= dt, "{what}: ME {a} / CS {b}");
    }
}

/// ME and CS agree on peak, peak time, final state and every switch time.
/// Without damping every period repeats the same peak: its time is then
/// whichever rounds highest, and is not compared.
fn compare(what: &str, p: Parameters, t_end: f64, h: f64) -> Importer {
    let peak_time_defined = p.c > 0.0;
    let mut me = Importer::new(p, Inputs::default());
    me.run(t_end, h);
    let mut cs_events = Vec::new();
    let cs = cs_run(p, Inputs::default(), t_end, &mut cs_events);
    let (a, b) = (me.ex.outputs(), cs.outputs());
    let scale = b.peak_spring_torque.abs().max(1.0);
    assert!(
        (a.peak_spring_torque - b.peak_spring_torque).abs() <= 1e-8 * scale,
        "{what}: peak ME {} CS {}",
        a.peak_spring_torque,
        b.peak_spring_torque
    );
    assert!(!peak_time_defined || (a.peak_time - b.peak_time).abs() <= 1e-6, "{what}: peak time ME {} CS {}", a.peak_time, b.peak_time);
    for (name, u, v) in [("phi1", a.phi1, b.phi1), ("phi2", a.phi2, b.phi2), ("w1", a.w1, b.w1), ("w2", a.w2, b.w2)] {
        assert!((u - v).abs() <= 1e-7 * v.abs().max(1.0), "{what}: final {name} ME {u} CS {v}");
    }
    assert_eq!((a.brake_held, a.on_supports), (b.brake_held, b.on_supports), "{what}: final modes");
    assert_same_events(&me.events, &cs_events, 1e-7, what);
    eprintln!(
        "{what}: peak {:.10} N.m at {:.6} s (CS {:.10}), {} events, {} located by indicators",
        a.peak_spring_torque,
        a.peak_time,
        b.peak_spring_torque,
        me.events.len(),
        me.located
    );
    me
}

#[test]
fn load_cases_match_the_co_simulation_engine() {
    let d = Parameters::default();
    let mut constant_brake = Parameters { load_case: LoadCase::BrakingAtFullSpeed, ..d };
    constant_brake.brake.law = BrakeLaw::Constant;
    let mut weak_brake = Parameters { load_case: LoadCase::BrakingAtFullSpeed, ..d };
    weak_brake.brake.mhold = 6.0; // below M2: held, then slips closing
    let cases = [
        ("opening, constant", d),
        ("opening, squirrel cage", Parameters { drive: DriveLaw::SquirrelCage, ..d }),
        ("opening, slip ring", Parameters { drive: DriveLaw::SlipRing, ..d }),
        ("opening, on supports", Parameters { preloaded: false, ..d }),
        ("opening, closing direction", Parameters { direction: Direction::Closing, ..d }),
        ("accelerating", Parameters { load_case: LoadCase::AcceleratingAtSpeed, ..d }),
        ("braking, smoothed", Parameters { load_case: LoadCase::BrakingAtFullSpeed, ..d }),
        ("braking, constant", constant_brake),
        ("braking, brake slips", weak_brake),
    ];
    for (what, p) in cases {
        compare(what, p, 6.0, 2e-4);
    }
}

#[test]
fn undamped_opening_peaks_at_eq_12_with_two_twist_events_per_period() {
    let p = Parameters { c: 0.0, w0: 3.0, ..Parameters::default() };
    let omega = (p.k / p.j1 + p.k / p.j2).sqrt();
    let e = p.j2 / (p.j1 + p.j2);
    let ma = p.m1 - p.m2;
    let peak = p.m2 + e * ma + ((e * ma).powi(2) + (p.k * p.w0 / omega).powi(2)).sqrt();
    let t_end = 10.0;
    let me = compare("undamped opening, w0 = 3", p, t_end, 2e-4);
    let got = me.ex.outputs().peak_spring_torque;
    assert!((got - peak).abs() <= 1e-8, "Eq. 12 peak {peak}, ME {got}");
    // The twist rate is zero twice per period: that many located events.
    let periods = t_end * omega / std::f64::consts::TAU;
    assert!((me.located as f64 - 2.0 * periods).abs() <= 1.0, "{} twist events in {periods} periods", me.located);
}

#[test]
fn emergency_stop_acts_at_the_next_event_iteration() {
    let p = Parameters::default();
    let mut me = Importer::new(p, Inputs::default());
    me.run(3.0, 2e-4);
    let stop = Inputs { emergency_stop: true, ..Inputs::default() };
    me.ex.set_inputs(stop);
    assert!(me.ex.outputs().motor_torque > 0.0, "not before the event iteration");
    me.event();
    assert_eq!(me.ex.outputs().motor_torque, 0.0);
    me.run(8.0, 2e-4);
    let mut cs_events = Vec::new();
    let mut cs = cs_run(p, Inputs::default(), 3.0, &mut cs_events);
    cs.set_inputs(stop);
    cs.advance(8.0, &mut |e| cs_events.push(*e)).unwrap();
    assert_same_events(&me.events, &cs_events, 1e-7, "emergency stop at 3 s");
    let (a, b) = (me.ex.outputs(), cs.outputs());
    assert!((a.peak_spring_torque - b.peak_spring_torque).abs() <= 1e-8 * b.peak_spring_torque);
    assert!(a.brake_held && b.brake_held);
}

#[test]
fn landing_reports_the_state_jump_and_matches_the_co_simulation_engine() {
    let p = Parameters { preloaded: false, drive: DriveLaw::External, ..Parameters::default() };
    let push = Inputs { drive_torque: 12.0, ..Inputs::default() };
    let mut me = Importer::new(p, push);
    me.run(1.0, 2e-4);
    me.ex.set_inputs(Inputs::default()); // a continuous input: acts at once
    let mut jumps = 0;
    let mut t = 1.0;
    while t < 10.0 - 1e-9 {
        // Step by step, to see the jump flag of the landing event.
        let before = me.events.len();
        t += 0.5;
        me.run(t, 2e-4);
        if me.events[before..].iter().any(|e| matches!(e, Event::Landing { .. })) {
            jumps += 1;
        }
        assert!(me.ex.outputs().phi2 >= -1e-12, "the deck never goes below its supports");
    }
    assert!(jumps > 0, "{:?}", me.events);
    let mut cs_events = Vec::new();
    let mut cs = cs_run(p, push, 1.0, &mut cs_events);
    cs.set_inputs(Inputs::default());
    cs.advance(10.0, &mut |e| cs_events.push(*e)).unwrap();
    assert_same_events(&me.events, &cs_events, 1e-7, "lift-off and landing");
    assert!((me.ex.impact_energy() - cs.impact_energy()).abs() <= 1e-7 * cs.impact_energy());
}

#[test]
fn a_landing_and_a_brake_stop_are_reported_as_state_jumps() {
    let p = Parameters { preloaded: false, drive: DriveLaw::External, ..Parameters::default() };
    let mut events = Vec::new();
    let mut ex = Exchange::new(p, 0.0, Inputs::default(), &mut |e| events.push(*e)).unwrap();
    ex.set_states(&[10.0 / p.k, 0.0, 0.0, 0.0]).unwrap(); // Ms = 10 N.m > M2: lifts off, no jump
    assert!(!ex.update_discrete_states(&mut |e| events.push(*e)).unwrap().states_changed);
    ex.set_states(&[0.0, -1e-9, 0.5, -0.5]).unwrap(); // just through the supports, falling
    let u = ex.update_discrete_states(&mut |e| events.push(*e)).unwrap();
    assert!(u.states_changed && !u.needs_more, "{u:?}");
    assert!(matches!(events[..], [Event::LiftOff { .. }, Event::Landing { .. }]), "{events:?}");
    let x = ex.states();
    assert_eq!((x[1], x[3]), (0.0, 0.0), "the deck rests on its supports");
    assert_eq!(x[2], 0.0, "J1 keeps its speed w1 = 0: twist rate w1 - 0");

    // The sliding brake stops J1: w1 = 0 exactly, so the twist rate jumps to -w2.
    let p = Parameters { load_case: LoadCase::BrakingAtFullSpeed, ..Parameters::default() };
    let mut ex = Exchange::new(p, 0.0, Inputs::default(), &mut |_| {}).unwrap();
    ex.set_states(&[0.0, 1.0, -0.1 - 1e-9, 0.1]).unwrap();
    let mut events = Vec::new();
    let u = ex.update_discrete_states(&mut |e| events.push(*e)).unwrap();
    assert!(u.states_changed, "{u:?}");
    assert!(matches!(events[..], [Event::BrakeHeld { .. }]), "{events:?}");
    assert_eq!(ex.states()[2], -0.1);
    assert!(ex.outputs().brake_held && ex.outputs().w1 == 0.0);
}

#[test]
fn inactive_indicators_are_constant_and_nan_states_are_refused() {
    let p = Parameters::default(); // constant drive, brake released, preloaded: nothing switches
    let mut ex = Exchange::new(p, 0.0, Inputs::default(), &mut |_| {}).unwrap();
    for x in [[0.1, 0.0, 1.0, 2.0], [-3.0, 7.0, -1.0, 0.0]] {
        ex.set_states(&x).unwrap();
        let z = ex.event_indicators();
        for (i, v) in z.iter().enumerate() {
            if i != TWIST_RATE_INDICATOR {
                assert_eq!(*v, INACTIVE, "indicator {i}");
            }
        }
        assert_eq!(z[TWIST_RATE_INDICATOR], x[2]);
    }
    let good = ex.states();
    let err = ex.set_states(&[0.0, f64::NAN, 0.0, 0.0]).unwrap_err();
    assert_eq!(err.what, "phi2");
    assert!(err.to_string().contains("phi2 = NaN"), "{err}");
    assert_eq!(ex.states(), good, "nothing taken from a refused vector");
    assert_eq!(ex.set_time(f64::INFINITY).unwrap_err().what, "time");
    // Nominals: the Co-Simulation scales, positive and finite.
    assert!(ex.nominals().iter().all(|n| n.is_finite() && *n > 0.0), "{:?}", ex.nominals());
}


#[test]
fn a_switch_met_exactly_on_its_boundary_is_taken_when_the_flow_crosses_it() {
    // CVODE stops exactly on an indicator's zero. Braking starts above the
    // smoothed brake's window (torque clipped to zero); w1 falls: when it
    // sits exactly on the window's edge the clipping must end there.
    let p = Parameters { load_case: LoadCase::BrakingAtFullSpeed, ..Parameters::default() };
    let mut ex = Exchange::new(p, 0.0, Inputs::default(), &mut |_| {}).unwrap();
    assert!(ex.powertrain().modes.brake_clipped, "starts above the window");
    let (_, edge) = ex.powertrain().brake_window.unwrap();
    let x = ex.states();
    ex.set_states(&[x[0], x[1], edge - x[3], x[3]]).unwrap();
    // Exactly on the edge the indicator is reported off zero, on the side
    // the flow takes it (an exact zero stops CVODE: "root very near t").
    assert_eq!(ex.event_indicators()[1], -f64::MIN_POSITIVE, "on the edge, falling");
    ex.update_discrete_states(&mut |_| {}).unwrap();
    assert!(!ex.powertrain().modes.brake_clipped, "the brake acts below its edge");
    // A slip that starts at w1 = 0 leaves its boundary upward: not a stop.
    let mut p = p;
    p.brake.mhold = 6.0;
    let mut ex = Exchange::new(p, 0.0, Inputs::default(), &mut |_| {}).unwrap();
    // J1 just through zero; the spring (Ms = -7 N.m) pulls it on beyond Mhold.
    ex.set_states(&[-7.0 / p.k, 1.0, -1e-12, 0.0]).unwrap();
    let mut events = Vec::new();
    ex.update_discrete_states(&mut |e| events.push(*e)).unwrap();
    assert!(matches!(events[..], [Event::BrakeHeld { .. }, Event::BrakeSlips { forward: true, .. }]), "{events:?}");
    assert_eq!(ex.event_indicators()[0], f64::MIN_POSITIVE, "sliding away from w1 = 0, not stopped again");
}

#[test]
fn a_solver_step_across_the_whole_pulse_window_still_crosses_an_indicator() {
    // J1 slides from zero speed through the whole pulse window in about
    // 7 ms (see the set). An importer's step of 10 ms spans it: the
    // window's own form is positive at both ends of that step, the first
    // edge's distance changes sign.
    let (p, inputs) = sets::slip_through_the_pulse_window();
    let mut me = Importer::new(p, inputs);
    me.run(1.28275, 1e-4);
    assert!(matches!(me.events[..], [.., Event::BrakeSlips { forward: false, .. }]), "test premise: the hold gives way at 1.2827 s: {:?}", me.events);
    let (va, vb) = me.ex.powertrain().brake_window.expect("a pulse window");
    let sliding_speed = |x: &X| -(x[2] + x[3]);
    let window_form = |v: f64| (va - v).max(v - vb);
    let (t0, x0) = (me.ex.time(), me.ex.states());
    let z0 = me.ex.event_indicators();
    let x1 = rk4(&mut me.ex, t0, &x0, 1e-2);
    let z1 = me.indicators_at(t0 + 1e-2, &x1);
    assert!(me.ex.powertrain().modes.brake_clipped && sliding_speed(&x0) < va && sliding_speed(&x1) > vb, "test premise: a step across the window");
    assert!(window_form(sliding_speed(&x0)) > 0.0 && window_form(sliding_speed(&x1)) > 0.0, "test premise: the window's form misses it");
    assert!(z0[1] > 0.0 && z1[1] < 0.0, "the pulse edge's indicator changes sign over the step: {} -> {}", z0[1], z1[1]);
    // The importer's own locator finds the crossing at the edge, where the
    // brake takes hold of J1 again.
    me.ex.set_states(&x0).unwrap();
    me.ex.set_time(t0).unwrap();
    me.run_to_events(t0 + 1e-2, 1e-2, 1);
    let v = sliding_speed(&me.ex.states());
    assert!(!me.ex.powertrain().modes.brake_clipped && (v - va).abs() <= 1e-6 * va, "the brake acts from the edge on: v {v}, window {va} .. {vb}");
    // On from there in small steps: the run agrees with the Co-Simulation
    // engine's (without the edge, J1 ran away past the window, unbraked).
    me.run(2.0, 1e-4);
    let mut cs_events = Vec::new();
    let cs = cs_run(p, inputs, 2.0, &mut cs_events);
    let (a, b) = (me.ex.outputs(), cs.outputs());
    for (name, u, w) in [("w1", a.w1, b.w1), ("w2", a.w2, b.w2)] {
        assert!((u - w).abs() <= 1e-5 * vb, "final {name}: ME {u} CS {w}");
    }
    assert!((a.peak_spring_torque - b.peak_spring_torque).abs() <= 1e-6 * b.peak_spring_torque, "peak: ME {} CS {}", a.peak_spring_torque, b.peak_spring_torque);
    assert_same_events(&me.events, &cs_events, 1e-5, "seed 249");
}

#[test]
fn random_sets_run_alike_in_model_exchange_and_co_simulation() {
    // The tolerance test's generator on a seed of its own: 30 valid sets of
    // every law and load case, 8 s each, this file's RK4 importer (steps of
    // 20 us, crossings to 1e-13 s) against the Co-Simulation engine at 1e-11.
    // The two engines share the equations and the mode changes, not the
    // integration or the event location. Measured over 10 740 sets (odd
    // seeds 1-399, steps of 0.1 ms): where the ends differed by more than
    // 1e-5 of the largest speed, steps of 20 us took them within 4e-7 (the
    // importer's RK4 error), but for one ill-conditioned run (seed 293, see
    // README.md); a slip-ring motor hunting in and out of standstill, where
    // J1 leaves zero speed tangentially, may change its branch at other
    // times or once more, with the same end.
    let mut rng = sets::Rng(0x5EED_0014);
    for case in 0..30 {
        let (p, inputs) = sets::random_set(&mut rng);
        let what = format!("case {case}: {:?}, {:?} drive, {:?} brake", p.load_case, p.drive, p.brake.law);
        let mut me = Importer::new(p, inputs);
        me.run(8.0, 2e-5);
        let mut cs_events = Vec::new();
        let mut cs = Simulation::new(p, 0.0, Some(1e-11), inputs).expect("valid parameters");
        let mut largest_speed = 0.0f64;
        for i in 1..=80 {
            cs.advance(0.1 * i as f64, &mut |e| cs_events.push(*e)).expect("advance");
            let o = cs.outputs();
            largest_speed = largest_speed.max(o.w1.abs()).max(o.w2.abs());
        }
        let (a, b) = (me.ex.outputs(), cs.outputs());
        for (name, u, v) in [("w1", a.w1, b.w1), ("w2", a.w2, b.w2)] {
            assert!((u - v).abs() <= 1e-5 * largest_speed, "{what}: final {name} ME {u} CS {v}");
        }
        assert!((a.peak_spring_torque - b.peak_spring_torque).abs() <= 1e-5 * b.peak_spring_torque, "{what}: peak ME {} CS {}", a.peak_spring_torque, b.peak_spring_torque);
        assert_same_events(&me.events, &cs_events, 1e-5, &what);
    }
}
