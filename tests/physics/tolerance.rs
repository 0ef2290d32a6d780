//! The tolerance means what it says (issue 12, part 2): at a requested
//! relative tolerance `tol`, the global error of the peak spring torque and
//! of the final speeds (relative to the largest speed of the run) stays
//! within 10 tol, at 1e-5, 1e-7 and 1e-9, over random valid parameter sets of
//! every load case and law. The reference is the same run at the tightest
//! tolerance the FMU accepts, 1e-12, which converges to it (checked here
//! too: a run with ten times its local target agrees far inside the bounds).
//!
//! Its own seed (`TOLERANCE_SEED=<n>`, `TOLERANCE_CASES=<n>` explore others).
//!
//! Met on the default seed and on all 50 others of odd seeds 1-99 (worst
//! tol-multiples in docs/stepper-notes.md). Of
//! odd seeds 101-299, three miss (113, 139, 293): squirrel-cage runs on
//! the rising part of the motor's curve whose final speeds move by 1e3 to
//! 5e7 times any error made early (a swing that grows out of the run's own
//! rounding; bouncing decks whose final speeds move by 5000 and 5e7 times
//! a relative change of J1), which no local error target a stepper can
//! meet reaches. Each other miss traced had
//! its cause in the stepper or its error weights, found with per-step
//! diagnostics (true local and dense error of every step against a fine
//! sub-stepping, the Jacobian's eigenvalues), and fixed there; the ranges
//! of `random_set` are those the issue was measured on:
//! - DOP853's blended error estimate on a moderately stiff component (a
//!   slip-ring drive on its natural curve near synchronous speed, default
//!   seed, 51 tol at 1e-9): the real eigenvalue was at h lambda = 1.5..4.5,
//!   Hairer's stage estimate said 0.05..0.47, so the blend was used and
//!   accepted steps whose true error was 19 times the target (blend 0.53,
//!   5th-order estimate 93). Where the blend alone accepts, the Jacobian's
//!   diagonal now decides (`solver::dop853`, `common::own_rate`).
//! - The errors of a lightly damped oscillation add up over the periods it
//!   remembers (e.g. 21 tol at 1e-5 over 32 periods at zeta = 8e-3, DOPRI5,
//!   each of its ~13 steps a period at the local target): the local target
//!   shrinks with the drive line's memory (`Simulation::local_tolerance`).
//! - RODAS4 kept such an oscillation for 1700 steps of a few milliseconds
//!   (109 tol at 1e-7): its hand-back test `h |J|` mixed the units of twist
//!   and speed (omega^2 for omega) and called it stiff; now it asks the
//!   unit-free spectral bound (`solver::rodas`).
//! - DOPRI5's estimate on a strongly curved drive law (seed 19, 13.9 tol at
//!   1e-5 on the peak): a slip-ring motor pulled down to breakdown, one
//!   step at h J_ii = 1.15 on its natural curve, where the slope fell from
//!   196 to 119 1/s, accepted on an estimate of 0.63 with a true error of
//!   14.6; now DOPRI5's steps stop at h max |J_ii| = 0.8 (`solver::dopri5`,
//!   and the set has its own test below).
//! - Error weights sized from the data alone (seed 37, 96 tol at 1e-5 in
//!   the final speeds): a weak motor that stalls reaches 0.27 rad/s where
//!   the data's largest torque over k, times omega, says 41; an error
//!   proportional to the tolerance, on a scale 150 times too large. The
//!   weights now follow the magnitudes the run reaches
//!   (`simulation::error_scale`; the set has its own test below). The
//!   misses of seeds 39, 45, 47, 79 and 89 (not traced) went with it.
//! - Stick-slip cycles sized by the damping's memory (seed 61, 10.8 tol at
//!   1e-5): a light J1 dragged through a weak hold by a heavy deck held and
//!   slipped 25 times in 8 s, and the cycles' timing drifted by 9.8e-6 s,
//!   which the steep swing the run ends in turned into 10.8 tol in w1. A
//!   cycle's phase is neutral, so its errors are never forgotten: from the
//!   third hold on the local target takes the memory factor's floor, a
//!   hundredth, whatever the run's declared length
//!   (`Simulation::MEMORY_PERIODS`; the set has its own tests below).
//! - Steps beyond the analytic reach of the squirrel-cage curve (seeds
//!   1453 and 2017, 34 and 14 tol at 1e-7): DOP853's estimates say nothing
//!   there; the pairs now hold each step to half the reach, extrapolated
//!   to the step's end (`control::StepControl::stay_within_reach`; both
//!   sets have their own tests below).
//! - A clipped brake whose sliding speed passed through the pulse's whole
//!   window between two samples (seed 249, 3.4e6 tol at 1e-7): the window
//!   switch stayed positive at every sample; now the edge the speed must
//!   cross first is watched (tests/physics/model.rs has that set).
//! - The state at the smoothed brake's window edges taken from DOPRI5's
//!   interpolant (seed 291, 12 tol at 1e-5): the hold times of its
//!   stick-slip cycles drifted; now a step of the pair to those events
//!   gives it (`engine::restarts_from_a_step`; the set has its own test).
//! - A bouncing deck sized by the damping's memory (seeds 241 and 243, 22
//!   and 12 tol at 1e-5): from its first landing the run takes the floor's
//!   target too (the set of 241 has its own test below).
//! - A self-excited swing sized by the damping's memory (seed 39, 27 tol
//!   at 1e-6 with the recognition disabled): a squirrel-cage motor stalled
//!   against the closed deck, where its torque rises with its speed more
//!   than the damping takes out, swings on its own, a limit cycle with no
//!   event. From the sixth swing of the twist in a row that keeps its size
//!   the run takes the floor's target too (`simulation::cycles`; the set
//!   has its own tests below).
//!   A drive line that forgets within a period tells such a cycle from
//!   two swings (seed 2117's relaxation cycle, 11.6 tol at 1e-5 when told
//!   after six; its own test below).
//!
//! The test prints, for the worst set at each tolerance and for every miss,
//! its laws, pair, steps, points on RODAS4, periods, damping ratio and
//! memory. Seed 23's slip-ring motor, stalled on the
//! standstill bound, chattered there on rounding noise until the step
//! budget ran out; fixed by `powertrain::BRANCH_MARGIN` (tests/physics/model.rs
//! has that set).

use movable_bridge_powertrain::model::params::{BrakeLaw, Direction, DriveLaw, LoadCase, Parameters};
use movable_bridge_powertrain::{CycleKind, Event, Inputs, Overload, Simulation};

#[path = "sets.rs"]
mod sets;
use sets::{random_set, Rng};

const T_END: f64 = 8.0;
const POINTS: usize = 80;

/// A drive line as the explorer prints it: its load case, direction and
/// drive law, then J1, J2, k, c, M1, M2, wn, w0, and whether it is preloaded.
fn drive_line(load_case: LoadCase, direction: Direction, drive: DriveLaw, data: [f64; 8], preloaded: bool) -> Parameters {
    let [j1, j2, k, c, m1, m2, wn, w0] = data;
    Parameters { load_case, direction, drive, j1, j2, k, c, m1, m2, wn, w0, preloaded, ..Parameters::default() }
}

/// What a run gives: (peak spring torque, final w1, final w2, largest speed
/// at the points), and for the diagnostics its explicit pair, how many of
/// the points RODAS4 reached, and the steps taken.
struct Run {
    values: (f64, f64, f64, f64),
    pair: &'static str,
    points_on_rodas: usize,
    steps: u64,
}

fn run(p: Parameters, inputs: Inputs, tol: f64) -> Run {
    run_declared(p, inputs, tol, None)
}

/// As `run`, with the stop time declared (or not) as an importer would.
fn run_declared(p: Parameters, inputs: Inputs, tol: f64, stop_time: Option<f64>) -> Run {
    let mut s = Simulation::with_stop_time(p, 0.0, stop_time, Some(tol), inputs).unwrap();
    let (mut vmax, mut points_on_rodas) = (0.0f64, 0);
    for i in 1..=POINTS {
        s.advance(T_END * i as f64 / POINTS as f64, &mut |_| {}).unwrap_or_else(|e| panic!("tol {tol:e}: {e} for {p:?}"));
        let o = s.outputs();
        vmax = vmax.max(o.w1.abs()).max(o.w2.abs());
        points_on_rodas += usize::from(s.stepping_method() == "RODAS4");
    }
    let o = s.outputs();
    Run { values: (o.peak_spring_torque, o.w1, o.w2, vmax), pair: s.method(), points_on_rodas, steps: s.stats().accepted }
}

/// The global error of a run in units of `tol`: (peak relative to the
/// reference peak, final speeds relative to the largest speed of the run).
fn errors_in_tol(a: &Run, r: &Run, tol: f64) -> (f64, f64) {
    let (a, r) = (a.values, r.values);
    let peak = (a.0 - r.0).abs() / r.0.max(f64::MIN_POSITIVE);
    let speed = (a.1 - r.1).abs().max((a.2 - r.2).abs()) / r.3.max(f64::MIN_POSITIVE);
    (peak / tol, speed / tol)
}

fn error_in_tol(a: &Run, r: &Run, tol: f64) -> f64 {
    let (peak, speed) = errors_in_tol(a, r, tol);
    peak.max(speed)
}

/// One set's error at each of `tols` against its own run at 1e-12, each
/// printed under `label` and asserted within 10 tol.
fn assert_within_ten_tol(label: &str, p: Parameters, inputs: Inputs, reference: &Run, tols: &[f64]) {
    for &tol in tols {
        let e = error_in_tol(&run(p, inputs, tol), reference, tol);
        eprintln!("{label} at tol {tol:e}: {e:.2} tol");
        assert!(e <= 10.0, "{label}, tol {tol:e}: {e:.1} tol");
    }
}

/// One line on a set: its laws, how many periods the run spans and how
/// many the drive line remembers, and where its error is.
fn diagnose(case: u64, p: &Parameters, tol: f64, a: &Run, reference: &Run) -> String {
    let (peak, speed) = errors_in_tol(a, reference, tol);
    format!(
        "case {case} at tol {tol:e}: peak {peak:.2} tol, speeds {speed:.2} tol; {:?}, {:?} drive, {:?} brake; {} ({} steps, {} of {POINTS} points on RODAS4); \
         {:.1} periods, zeta {:.1e}, memory {:.1} periods",
        p.load_case,
        p.drive,
        p.brake.law,
        a.pair,
        a.steps,
        a.points_on_rodas,
        T_END * p.natural_frequency() / std::f64::consts::TAU,
        p.damping_ratio(),
        p.memory_periods(),
    )
}

/// The tolerance whose local error target is ten times the reference's.
/// It is 1e-11 unless the reference's target sits on the stepper's floor
/// (`Simulation::LOCAL_TOLERANCE_FLOOR`), as it does at 1e-12 for drive
/// lines that remember more than 4 periods; from 40 periods on 1e-11 runs
/// on the floor too, the same run to the bit, and a check against it could
/// not fail. Not covered: a run in self-sustained cycles targets a
/// hundredth of that from the cycles' onset, so there every tolerance from
/// 1e-10 down runs on the floor, and the reference is only ten times
/// tighter than the 1e-9 run.
fn decade_looser_than_the_reference(p: &Parameters) -> f64 {
    let target = |rel: f64| Simulation::local_tolerance(p, rel, None, false);
    // Far above the floor the target is proportional to the tolerance.
    let per_unit_tolerance = target(1e-5) / 1e-5;
    10.0 * target(1e-12) / per_unit_tolerance
}

#[test]
fn global_error_stays_within_ten_times_the_tolerance() {
    let env = |k: &str| std::env::var(k).ok().and_then(|s| s.parse::<u64>().ok());
    let mut rng = Rng(env("TOLERANCE_SEED").unwrap_or(0x5EED_0012) | 1);
    let cases = env("TOLERANCE_CASES").unwrap_or(60);
    let tols = [1e-5, 1e-7, 1e-9];
    let mut worst = [(0.0f64, String::new()), (0.0, String::new()), (0.0, String::new())];
    let mut failures = Vec::new();
    for case in 0..cases {
        let (p, inputs) = random_set(&mut rng);
        let reference = run(p, inputs, 1e-12);
        // The reference has converged: a run with ten times its local target
        // agrees with it far inside the tightest bound (to 1e-9, or to the
        // looser run's own 10 tol where its tolerance is above 1e-10; if the
        // error is proportional to the target, the reference's is then a
        // tenth of that, at most 11 % of the bound at 1e-9).
        let looser = decade_looser_than_the_reference(&p);
        let check = error_in_tol(&run(p, inputs, looser), &reference, 1.0);
        assert!(check < (10.0 * looser).max(1e-9), "case {case}: reference not converged ({check:.2e} against a run at {looser:.1e}) for {p:?}");
        for (i, &tol) in tols.iter().enumerate() {
            let a = run(p, inputs, tol);
            let e = error_in_tol(&a, &reference, tol);
            if e > worst[i].0 {
                worst[i] = (e, diagnose(case, &p, tol, &a, &reference));
            }
            if !(e <= 10.0) {
                failures.push(format!("{}\n  {p:?}, {inputs:?}", diagnose(case, &p, tol, &a, &reference)));
            }
        }
    }
    eprintln!("{cases} random sets: worst global error {:.2} / {:.2} / {:.2} tol at 1e-5 / 1e-7 / 1e-9", worst[0].0, worst[1].0, worst[2].0);
    worst.iter().for_each(|(_, line)| eprintln!("  worst: {line}"));
    assert!(failures.is_empty(), "{} over 10 tol:\n{}", failures.len(), failures.join("\n"));
}

/// The slip-ring set found by the random explorer (issue 12): DOP853 took
/// steps at h |J| ~ 10..14, beyond its stability bound, on the steep teeth
/// of the saw-tooth, and accepted them on an error estimate that had become
/// meaningless there (err ~ 1e-4 on steps with 65 tol of global error at
/// 1e-9). Now a stiff tooth is integrated by RODAS4 from its start.
#[test]
fn the_slip_ring_set_of_the_explorer_is_within_ten_tol() {
    let mut p = Parameters {
        load_case: LoadCase::OpeningFromClosed,
        drive: DriveLaw::SlipRing,
        j1: 0.0296,
        j2: 0.0235,
        k: 0.706,
        c: 0.01,
        m2: 0.0,
        wn: 3.453,
        w0: -15.0,
        preloaded: false,
        ..Parameters::default()
    };
    p.motor.b0 = 10.65;
    p.motor.b1 = -5.5;
    let reference = run(p, Inputs::default(), 1e-12);
    assert_within_ten_tol("slip-ring set", p, Inputs::default(), &reference, &[1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10]);
}

/// A declared stop time caps the memory the local target is sized for
/// (`Simulation::local_tolerance`): lightly damped and undamped sets, which
/// remember their errors beyond the 8 s run, must keep the 10 tol bound with
/// the looser target it gives them.
#[test]
fn a_declared_stop_time_keeps_lightly_damped_runs_within_ten_tol() {
    let mut rng = Rng(0x5EED_0013);
    let tols = [1e-5, 1e-7, 1e-9];
    let (mut worst, mut failures) = ([0.0f64; 3], Vec::new());
    for case in 0..30 {
        let (mut p, inputs) = random_set(&mut rng);
        // Many periods in the run, where errors pile up: 15 to 60 in 8 s.
        let omega = std::f64::consts::TAU * rng.uniform(15.0, 60.0) / T_END;
        p.k = omega * omega / (1.0 / p.j1 + 1.0 / p.j2);
        p.c = if case % 3 == 0 { 0.0 } else { rng.log_uniform(1e-4, 1e-2) };
        if p.validate().is_err() {
            continue;
        }
        let reference = run(p, inputs, 1e-12);
        for (i, &tol) in tols.iter().enumerate() {
            let a = run_declared(p, inputs, tol, Some(T_END));
            let e = error_in_tol(&a, &reference, tol);
            worst[i] = worst[i].max(e);
            if !(e <= 10.0) {
                failures.push(format!("{}\n  {p:?}, {inputs:?}", diagnose(case, &p, tol, &a, &reference)));
            }
        }
    }
    eprintln!("30 lightly damped sets, stop time declared: worst {:.2} / {:.2} / {:.2} tol at 1e-5 / 1e-7 / 1e-9", worst[0], worst[1], worst[2]);
    assert!(failures.is_empty(), "{} over 10 tol:\n{}", failures.len(), failures.join("\n"));
}

/// Seed 19's set (case 58): a slip-ring motor started at u = 1.7 against a
/// shaft torque above its breakdown torque sweeps its natural curve through
/// synchronous speed toward breakdown, where the curve's slope falls from
/// 196 to 119 1/s within one step. DOPRI5 accepted a step there at
/// h |J_ii| = 1.15 on an estimate of 0.63 whose true error was 14.6 (13.9
/// tol at 1e-5 on the peak); now its steps stop at h max |J_ii| = 0.8.
#[test]
fn the_overloaded_slip_ring_motor_of_seed_19_is_within_ten_tol() {
    let mut p = drive_line(
        LoadCase::OpeningFromClosed,
        Direction::Opening,
        DriveLaw::SlipRing,
        [0.017807917255991183, 0.17699934132260536, 1.8555710544346724, 0.0686179109288968, -19.756264834761865, 2.6065153224569877, 2.8834303976432043, 5.0],
        true,
    );
    p.motor.mst = 0.9884425753239106;
    p.motor.mbd = 2.6317002134312735;
    p.motor.sb = 0.3804173378408374;
    p.motor.b0 = 4.883872149845366;
    p.motor.b1 = -2.4199339425564923;
    p.brake.law = BrakeLaw::Smoothed;
    p.brake.mmax = 1.8524453673386516;
    p.brake.mhold = 9.575977928383708;
    p.brake.c1 = 0.09213923919694092;
    p.brake.c2 = 2.562451503201377;
    let inputs = Inputs { drive_torque: 10.466372106553834, ..Inputs::default() };
    let reference = run(p, inputs, 1e-12);
    assert_within_ten_tol("seed 19's slip-ring set", p, inputs, &reference, &[1e-5, 1e-6, 1e-7, 1e-8, 1e-9]);
}

/// Seed 37's set (case 34): a weak squirrel-cage motor closing the deck onto
/// its supports stalls there, so the run's largest speed is 0.27 rad/s.
/// The data suggest a twist rate of 41 rad/s (the constant drive's `M1`,
/// which this law does not use, over k, times omega), and weights sized
/// from that alone left DOPRI5's final w1 96 tol off at 1e-5; the weights
/// now follow the magnitudes the run reaches.
#[test]
fn a_weak_motor_stalled_on_the_supports_of_seed_37_is_within_ten_tol() {
    let mut p = drive_line(
        LoadCase::OpeningFromClosed,
        Direction::Closing,
        DriveLaw::SquirrelCage,
        [0.03257676849900573, 0.0583249867858454, 12.393839069019347, 0.009881425123448369, -21.142224865308805, 5.878942700211686, 20.856823069030405, 0.0],
        false,
    );
    p.motor.mst = 0.1742037657086948;
    p.motor.mbd = 2.331198127928007;
    p.motor.sb = 0.13158095937061837;
    p.motor.b0 = 6.139284346420663;
    p.motor.b1 = -0.5376173114132173;
    p.brake.law = BrakeLaw::Smoothed;
    p.brake.mmax = 12.171603730595178;
    p.brake.mhold = 7.937129444268575;
    p.brake.c1 = 0.4435516471739207;
    p.brake.c2 = 0.0896328214697416;
    let inputs = Inputs { drive_torque: 16.6829492445803, ..Inputs::default() };
    let reference = run(p, inputs, 1e-12);
    assert!(reference.values.3 < 0.3, "test premise: the motor stalls ({} rad/s)", reference.values.3);
    assert_within_ten_tol("seed 37's stalled squirrel-cage set", p, inputs, &reference, &[1e-5, 1e-6, 1e-7, 1e-8, 1e-9]);
}

/// A brake in stick-slip cycles: a light J1 dragged through a weak hold by a
/// heavy deck (seed 61's case 56, 25 holds in 8 s).
fn stick_slip_set() -> (Parameters, Inputs) {
    let mut p = drive_line(
        LoadCase::BrakingAtFullSpeed,
        Direction::Opening,
        DriveLaw::SlipRing,
        [0.020088487333784166, 0.376593049316914, 4.038969574531266, 0.03146715309287445, -8.896314765389025, 8.880825621538245, 34.85423650267345, 5.0],
        true,
    );
    p.motor = movable_bridge_powertrain::model::params::MotorData { mst: 5.488789967455773, mbd: 6.952367335102869, sb: 0.529586003755841, sn: 0.03, b0: 12.239809169157342, b1: -1.586362768196607 };
    p.brake.law = BrakeLaw::Smoothed;
    p.brake.mmax = 38.909117313031786;
    p.brake.mhold = 1.6342062806211939;
    p.brake.c1 = 7.701508531301436;
    p.brake.c2 = 0.05439511115099006;
    p.brake.normalize = true;
    (p, Inputs { drive_torque: 17.496255625278486, ..Inputs::default() })
}

/// From the third hold on, a run in stick-slip cycles steps to a tighter
/// local target (`Simulation::MEMORY_PERIODS`); a snapshot taken there
/// carries the count of holds, so the restored run steps to the same
/// target and continues bit for bit (it would not with the count dropped:
/// the damping's target is 32 times looser).
#[test]
fn a_run_in_stick_slip_cycles_keeps_its_target_across_a_snapshot() {
    let (p, inputs) = stick_slip_set();
    let mut a = Simulation::new(p, 0.0, Some(1e-5), inputs).unwrap();
    let loose = a.local_target();
    let events = events_to(&mut a, 2.0);
    let holds: Vec<f64> = events.iter().filter_map(|e| if let Event::BrakeHeld { t, .. } = e { Some(*t) } else { None }).collect();
    assert!(holds.len() >= 3, "{} holds by 2 s", holds.len());
    // Recognised, and logged, at the third hold.
    let recognised: Vec<&Event> = events.iter().filter(|e| matches!(e, Event::Cycles { .. })).collect();
    assert_eq!(recognised, [&Event::Cycles { t: holds[2], kind: CycleKind::StickSlip }]);
    assert!((a.local_target() - 1e-5 * 0.1 * 1e-2).abs() <= 1e-18, "target {:e} after {} holds (was {loose:e})", a.local_target(), holds.len());
    let mut bytes = Vec::new();
    a.serialize(&mut bytes);
    let mut b = Simulation::deserialize(&bytes, &p).expect("own state");
    assert_eq!(b.local_target(), a.local_target());
    let (ea, eb) = (events_to(&mut a, 5.0), events_to(&mut b, 5.0));
    assert_eq!(ea, eb);
    assert_eq!((a.outputs(), a.stats()), (b.outputs(), b.stats()));
    // One hold (the default braking run stops and stays), or two (the steep
    // brake's hold lost once to the overshoot, then kept) keep the data's target.
    let braking = Parameters { load_case: LoadCase::BrakingAtFullSpeed, ..Parameters::default() };
    let mut steep = Parameters { j1: 0.0126, ..braking };
    steep.brake.c1 = 600.0;
    for (p, expected) in [(braking, 1), (steep, 2)] {
        let mut s = Simulation::new(p, 0.0, Some(1e-5), Inputs::default()).unwrap();
        let before = s.local_target();
        let holds = events_to(&mut s, 10.0).iter().filter(|e| matches!(e, Event::BrakeHeld { .. })).count();
        assert_eq!((holds, s.local_target()), (expected, before));
    }
}

/// Seed 61's case 56: the brake holds and slips 25 times in 8 s. Under the
/// damping's memory (12.5 periods) the cycles' timing drifted by 9.8e-6 s
/// at 1e-5, which the steep swing the run ends in (about 2400 rad/s^2)
/// turned into 10.8 tol in w1; the cycles now count as a memory without end,
/// also when the stop time is declared (as FMPy does), where the run's
/// periods would have left 7 tol at 1e-5.
#[test]
fn the_stick_slip_cycles_of_seed_61_are_within_ten_tol() {
    let (p, inputs) = stick_slip_set();
    let reference = run(p, inputs, 1e-12);
    assert_within_ten_tol("seed 61's stick-slip set", p, inputs, &reference, &[1e-5, 1e-6, 1e-7, 1e-8, 1e-9]);
    for tol in [1e-5, 1e-7, 1e-9] {
        let e = error_in_tol(&run_declared(p, inputs, tol, Some(T_END)), &reference, tol);
        eprintln!("seed 61's stick-slip set, stop time declared, at tol {tol:e}: {e:.2} tol");
        assert!(e <= 10.0, "stop time declared, tol {tol:e}: {e:.1} tol");
    }
}

/// Seed 39's case 2: a squirrel-cage motor closing the deck onto its
/// supports stalls against the shaft, where its torque rises with its speed
/// (below breakdown) more steeply than the shaft's damping takes out, so J1
/// swings on its own between -2.3 and +4.9 rad/s: a limit cycle with no
/// event at all. The data's damping forgets an error in 0.86 periods; the
/// cycle's phase forgets none.
fn self_excited_set() -> (Parameters, Inputs) {
    let mut p = drive_line(
        LoadCase::OpeningFromClosed,
        Direction::Closing,
        DriveLaw::SquirrelCage,
        [0.019484245225576954, 0.11263973297568335, 24.768277560760236, 0.6150521978402108, -18.166322340616777, 13.887610158928847, 2.5229145212349198, 0.0],
        false,
    );
    p.motor = movable_bridge_powertrain::model::params::MotorData { mst: 1.4972237257015253, mbd: 6.5281556882353975, sb: 0.34175834641389075, sn: 0.03, b0: 13.158214890092614, b1: -5.976525782333128 };
    p.brake.mmax = 2.062867139378602;
    p.brake.mhold = 3.039518632313129;
    p.brake.c1 = 1.7529160385149443;
    p.brake.c2 = 3.4801194009976575;
    (p, Inputs { drive_torque: 9.890327876375814, ..Inputs::default() })
}

/// The 14 runs of odd seeds 1-2399 (72 000 sets of the test above) that
/// miss 10 tol, by seed and case: ill-conditioned runs that no local error
/// target meets (README, "Stiff modes and events"). None of them is silent:
/// each logs why its result is sensitive, a recognised cycle (a bouncing
/// deck, a shaft that swings on its own) or a motor overload (one that
/// pulls out or is turned back). Seed 591's has no event at all, and only
/// its motor's overloads say so.
const MISSES: [(u64, usize); 14] = [
    (113, 17), (139, 25), (293, 11), (307, 43), (391, 3), (489, 12), (591, 29),
    (805, 0), (841, 25), (1101, 44), (1217, 5), (1235, 39), (1371, 59), (1853, 39),
];

#[test]
fn every_run_that_misses_ten_tol_logs_why_its_result_is_sensitive() {
    for (seed, case) in MISSES {
        let mut rng = Rng(seed | 1);
        let (p, inputs) = (0..=case).map(|_| random_set(&mut rng)).last().expect("one set");
        let mut s = Simulation::new(p, 0.0, Some(1e-7), inputs).unwrap();
        let events = events_to(&mut s, T_END);
        let telling: Vec<&Event> = events.iter().filter(|e| matches!(e, Event::Cycles { .. } | Event::MotorOverload { .. })).collect();
        assert!(!telling.is_empty(), "seed {seed}, case {case}: silent ({events:?})");
        if seed == 591 {
            assert!(telling.iter().all(|e| matches!(e, Event::MotorOverload { .. })), "seed 591: {events:?}");
            assert!(matches!(telling[0], Event::MotorOverload { how: Overload::PullsOut, .. }), "seed 591: {events:?}");
        }
    }
}

/// Under the damping's memory the cycle's phase drifted: 4.4 / 20 / 18 tol
/// at 1e-9 / 1e-10 / 1e-11, and 18 at 1e-9 after a change of rounding
/// alone. From its sixth swing in a row that keeps its size
/// (`cycles::CYCLE_FROM_SWINGS`; since seed 2117's test below, from the
/// second, as the drive line forgets within 0.86 periods) the run steps to
/// the floor's target.
/// 1e-10 is asserted too, since the old target missed there: the errors fall
/// in proportion to the tolerance towards the reference (1.1e-9 at 1e-10,
/// 9.9e-11 at 1e-11 in w1), so the reference is not what is measured.
#[test]
fn the_self_excited_cycle_of_seed_39_is_within_ten_tol() {
    let (p, inputs) = self_excited_set();
    let reference = run(p, inputs, 1e-12);
    assert!(reference.values.3 > 4.5 && reference.values.1.abs() < reference.values.3, "test premise: J1 swings ({:?})", reference.values);
    assert_within_ten_tol("seed 39's self-excited cycle", p, inputs, &reference, &[1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10]);
}

/// The cycle is recognised within its first periods, and a snapshot taken
/// while its swings are being counted carries the count: the restored run
/// recognises the cycle at the same swing and continues bit for bit (with
/// the count dropped it recognises it later, on other steps: tried, the
/// comparison fails). A drive line whose swings die out, every default load
/// case, drive and brake law in both directions, keeps the data's target.
#[test]
fn a_self_excited_cycle_tightens_the_target_and_a_snapshot_keeps_the_count() {
    let (p, inputs) = self_excited_set();
    let mut a = Simulation::new(p, 0.0, Some(1e-7), inputs).unwrap();
    let loose = a.local_target();
    assert!((loose - 1e-7 * 0.1).abs() <= 1e-20, "the data's target: {loose:e}");
    // The second swing that keeps its size ends at 0.48 s (this drive line
    // forgets within 0.86 periods, so two tell the cycle): at 0.45 s one
    // is counted, the cycle not yet recognised.
    // The motor swings through its breakdown speed: its overloads (no mode
    // change, each kind logged once a run) are set apart here.
    let split = |events: Vec<Event>| -> (Vec<Event>, Vec<Event>) { events.into_iter().partition(|e| matches!(e, Event::MotorOverload { .. })) };
    let (overloads, others) = split(events_to(&mut a, 0.45));
    assert_eq!(others, []);
    assert!(!overloads.is_empty(), "test premise: the motor swings below its breakdown speed");
    assert!(overloads.len() <= 3, "once a run for each kind: {overloads:?}");
    assert_eq!(a.local_target(), loose);
    let mut bytes = Vec::new();
    a.serialize(&mut bytes);
    let mut b = Simulation::deserialize(&bytes, &p).expect("own state");
    let mut overloads = Vec::new();
    for s in [&mut a, &mut b] {
        // Recognised at the second swing that keeps its size, once, and logged.
        let (mut seen, events) = split(events_to(s, 1.5));
        assert!(matches!(events[..], [Event::Cycles { t, kind: CycleKind::SelfExcited }] if (0.45..0.5).contains(&t)), "{events:?}");
        assert!((s.local_target() - 1e-7 * 0.1 * 1e-2).abs() <= 1e-22, "target {:e} at 1.5 s", s.local_target());
        let (later, events) = split(events_to(s, 4.0));
        assert_eq!(events, []);
        seen.extend(later);
        overloads.push(seen);
    }
    assert_eq!((a.outputs(), a.stats()), (b.outputs(), b.stats()));
    assert_eq!(overloads[0], overloads[1], "the restored run reports the same overloads");
    // In one long step the cycle, found by a step, and the overloads, found
    // by steps and reported as their spans are committed, come in time order.
    let mut c = Simulation::new(p, 0.0, Some(1e-7), inputs).unwrap();
    let times: Vec<f64> = events_to(&mut c, 2.0).iter().map(Event::time).collect();
    assert!(times.len() >= 2 && times.windows(2).all(|w| w[0] <= w[1]), "{times:?}");
    for load_case in [LoadCase::OpeningFromClosed, LoadCase::AcceleratingAtSpeed, LoadCase::BrakingAtFullSpeed] {
        for drive in [DriveLaw::Constant, DriveLaw::SquirrelCage, DriveLaw::SlipRing, DriveLaw::External] {
            for law in [BrakeLaw::Constant, BrakeLaw::Smoothed] {
                for direction in [Direction::Opening, Direction::Closing] {
                    let mut p = Parameters { load_case, drive, direction, ..Parameters::default() };
                    p.brake.law = law;
                    let mut s = Simulation::new(p, 0.0, None, Inputs::default()).unwrap();
                    let before = s.local_target();
                    s.advance(10.0, &mut |_| {}).unwrap();
                    assert_eq!(s.local_target(), before, "{load_case:?}, {drive:?}, {law:?} brake, {direction:?}");
                }
            }
        }
    }
}

/// Odd seed 241's case 41: a squirrel-cage motor opening a deck from its
/// supports lifts it off, cannot hold it up, and the deck falls back, lands
/// and is lifted off again: a bounce every 2.1 s, the same each time.
fn bouncing_set() -> (Parameters, Inputs) {
    let mut p = drive_line(
        LoadCase::OpeningFromClosed,
        Direction::Opening,
        DriveLaw::SquirrelCage,
        [0.08277712424042913, 0.2843648009021336, 2.89730566772956, 0.2013118167512967, 17.53007627867968, 1.9007978525627962, 3.608950182465307, 5.0],
        false,
    );
    p.motor = movable_bridge_powertrain::model::params::MotorData { mst: 0.6037471779023962, mbd: 3.608737532191744, sb: 0.14133609007444772, sn: 0.03, b0: 1.720719058236184, b1: -2.7224054782578513 };
    (p, Inputs { drive_torque: -9.670468822631126, ..Inputs::default() })
}

/// The bounces are a cycle whose timing errors add up like stick-slip's:
/// under the damping's memory (1.4 periods) the set ended at 22 / 4.0 / 21
/// tol at 1e-5 / 1e-7 / 1e-9, and counted from the third landing at 14 /
/// 2.7 / 14. From the first landing (`cycles::BOUNCING_FROM_LANDING`) the
/// run steps to the floor's target, and logs it there, once.
#[test]
fn the_bouncing_deck_of_seed_241_is_within_ten_tol() {
    let (p, inputs) = bouncing_set();
    let reference = run(p, inputs, 1e-12);
    assert_within_ten_tol("seed 241's bouncing deck", p, inputs, &reference, &[1e-5, 1e-6, 1e-7, 1e-8, 1e-9]);
    let mut s = Simulation::new(p, 0.0, Some(1e-7), inputs).unwrap();
    let events = events_to(&mut s, 8.0);
    let landings: Vec<f64> = events.iter().filter_map(|e| if let Event::Landing { t } = e { Some(*t) } else { None }).collect();
    assert!(landings.len() >= 3, "test premise: the deck bounces ({events:?})");
    let recognised: Vec<&Event> = events.iter().filter(|e| matches!(e, Event::Cycles { .. })).collect();
    assert_eq!(recognised, [&Event::Cycles { t: landings[0], kind: CycleKind::Bouncing }]);
    assert!((s.local_target() - 1e-7 * 0.1 * 1e-2).abs() <= 1e-22, "target {:e}", s.local_target());
}

/// Odd seed 291's case 3: a braking run whose constant drive keeps pulling
/// against a smoothed brake, 7 holds in 8 s, each slide entering and leaving
/// the pulse's window, while the deck runs away downward.
fn sliding_window_set() -> (Parameters, Inputs) {
    let mut p = drive_line(
        LoadCase::BrakingAtFullSpeed,
        Direction::Closing,
        DriveLaw::Constant,
        [0.028845816071433213, 0.47143654467169366, 1.3176632803490105, 0.028201053080975282, -18.18410472816796, 6.852180861205777, 31.902034492898842, 5.0],
        false,
    );
    p.motor = movable_bridge_powertrain::model::params::MotorData { mst: 2.5963913073353124, mbd: 13.679835378578327, sb: 0.10688439153862817, sn: 0.03, b0: 3.8977771930369376, b1: -4.643406145334779 };
    p.brake = movable_bridge_powertrain::model::params::BrakeData { law: BrakeLaw::Smoothed, mmax: 7.045329510936425, mhold: 32.778667312899195, c1: 2.4706112310428976, c2: 4.949626535758538, normalize: true };
    (p, Inputs { drive_torque: -19.459388794519185, ..Inputs::default() })
}

/// With the state at the pulse's window edges taken from the step's
/// interpolant the hold times drifted by about 5e-6 s a cycle at 1e-5
/// (DOPRI5), 12.1 tol in the end; from a step of the pair to the event
/// (`engine::restarts_from_a_step`) 0.66.
#[test]
fn the_stick_slip_slides_of_seed_291_are_within_ten_tol() {
    let (p, inputs) = sliding_window_set();
    let reference = run(p, inputs, 1e-12);
    assert!(reference.values.3 > 200.0, "test premise: J1 swings out in the slides ({:?})", reference.values);
    assert_within_ten_tol("seed 291's slides through the pulse window", p, inputs, &reference, &[1e-5, 1e-6, 1e-7, 1e-8, 1e-9]);
}

/// Odd seed 691's case 29: a braking run in stick-slip on a steep smoothed
/// brake (c1 = 13) whose J1, sliding backward, touches zero speed at
/// 7.3974 s, is held 5 ms and slides on. At 1e-7 the sliding speed dipped to
/// -2.8e-3 rad/s and back within 0.8 ms of a 10 ms step, between two of its
/// samples: the stop went unseen, J1 slid on through zero, and the run
/// ended 58 tol off. The sampled dip is searched now (`engine::dip_crossing`).
#[test]
fn the_grazing_stop_of_seed_691_is_seen_at_every_tolerance() {
    let mut p = drive_line(
        LoadCase::BrakingAtFullSpeed,
        Direction::Opening,
        DriveLaw::SquirrelCage,
        [0.036352620099767446, 0.13917742765514565, 5.932118266025112, 0.006105950840988682, -15.29341759265421, 3.8434675086269445, 12.948682847863004, 5.0],
        false,
    );
    p.motor = movable_bridge_powertrain::model::params::MotorData { mst: 2.0819398357994925, mbd: 2.6092105207998815, sb: 0.8564294551742098, sn: 0.03, b0: 2.9777999283510495, b1: -1.074629950570301 };
    p.brake = movable_bridge_powertrain::model::params::BrakeData { law: BrakeLaw::Smoothed, mmax: 8.681794367140151, mhold: 3.576756446040438, c1: 13.024459982711729, c2: 3.465508505978124, normalize: true };
    let inputs = Inputs { drive_torque: 14.536326767611385, ..Inputs::default() };
    let held_near = |tol: f64| {
        let mut s = Simulation::new(p, 0.0, Some(tol), inputs).unwrap();
        events_to(&mut s, 7.45).iter().any(|e| matches!(e, Event::BrakeHeld { t, .. } if (t - 7.397415).abs() < 1e-5))
    };
    assert!(held_near(1e-12), "test premise: the reference is held at 7.3974 s");
    for tol in [1e-5, 1e-6, 1e-7, 1e-8, 1e-9] {
        assert!(held_near(tol), "tol {tol:e}: the stop at 7.3974 s unseen");
    }
    let reference = run(p, inputs, 1e-12);
    assert_within_ten_tol("seed 691's grazing stop", p, inputs, &reference, &[1e-5, 1e-6, 1e-7, 1e-8, 1e-9]);
}

/// Odd seed 1453's case 55: a closing squirrel-cage opening from the
/// supports whose J1 runs down through standstill and breakdown. Its curve
/// `b s / (s^2 + a1 s + a0)` has complex poles at slip 0.45 +- 0.42i, which
/// the slip passed 0.64 from at about 3.5 per second: the motion's Taylor
/// series reached 0.18 s there. DOP853 took a step of 0.41 s at 1e-7 with
/// its 5th-order estimate at 42 and the blend at 0.22 times the target,
/// and a true error 600 times it (34 tol in the end). The pairs now stay
/// within half the law's analytic reach (`OdeSystem::analytic_reach`).
#[test]
fn the_steps_stay_within_the_squirrel_cage_curves_reach_in_seed_1453() {
    let mut p = drive_line(
        LoadCase::OpeningFromClosed,
        Direction::Closing,
        DriveLaw::SquirrelCage,
        [0.3414587490910716, 0.6085704481651769, 0.39678209512331625, 0.10557516646123959, 12.226191559161585, 1.8225452142150045, 3.7964223201289022, -15.0],
        false,
    );
    p.motor = movable_bridge_powertrain::model::params::MotorData { mst: 1.4649025076987563, mbd: 2.1077246778283807, sb: 0.6166969199196668, sn: 0.03, b0: 14.200818487917966, b1: -1.6746632867539324 };
    p.brake = movable_bridge_powertrain::model::params::BrakeData { law: BrakeLaw::Constant, mmax: 14.71816402445842, mhold: 5.723925557040276, c1: 2.9135856106977926, c2: 0.4755860788836574, normalize: true };
    let inputs = Inputs { drive_torque: -17.961499123265163, ..Inputs::default() };
    let reference = run(p, inputs, 1e-12);
    assert_within_ten_tol("seed 1453's run through breakdown", p, inputs, &reference, &[1e-5, 1e-6, 1e-7, 1e-8, 1e-9]);
}

/// Odd seed 2017's case 38: a squirrel-cage opening whose deck lifts off
/// at 0.67 s while J1, light against the deck, slows from 15 to 11 rad/s
/// within 0.07 s, toward the curve's poles (slip 0.25 +- 0.23i). A step of
/// DOP853 held to half the analytic reach where it started ended at 0.59 of
/// the reach where it ended (the motion sped up on the way), with a true
/// error 25 times the target; the run ended 14.2 tol off at 1e-7. Now the
/// next step is held to half the reach extrapolated to its end
/// (`control::StepControl::stay_within_reach`).
#[test]
fn the_steps_stay_within_the_reach_at_their_ends_in_seed_2017() {
    let mut p = drive_line(
        LoadCase::OpeningFromClosed,
        Direction::Opening,
        DriveLaw::SquirrelCage,
        [0.03210296117513592, 0.07902975618950236, 0.6086700061386296, 0.005692279697081012, 11.486628304661608, 1.654036835444499, 22.42403385619645, -15.0],
        false,
    );
    p.motor = movable_bridge_powertrain::model::params::MotorData { mst: 0.8223635721153996, mbd: 2.9159849833631246, sb: 0.3394302300679807, sn: 0.03, b0: 1.2462143115442426, b1: -2.5821607781843574 };
    p.brake = movable_bridge_powertrain::model::params::BrakeData { law: BrakeLaw::Constant, mmax: 16.411061636190748, mhold: 2.82159633101824, c1: 2.6103061542326045, c2: 0.05185912595973626, normalize: true };
    let inputs = Inputs { drive_torque: 0.7963828607079613, ..Inputs::default() };
    let reference = run(p, inputs, 1e-12);
    assert!(reference.values.2.abs() > 1.0 && reference.values.3 > 20.0, "test premise: J1 runs fast and the deck swings ({:?})", reference.values);
    assert_within_ten_tol("seed 2017's run toward the curve's poles", p, inputs, &reference, &[1e-5, 1e-6, 1e-7, 1e-8, 1e-9]);
}

/// Odd seed 2117's case 10: a relaxation cycle with no event. A closing
/// squirrel-cage motor against the deck on its supports creeps up its
/// stable branch as the shaft winds up, falls over its breakdown, whips J1
/// back within 0.3 s and creeps again, every 1.4 s. The slow branch
/// forgets errors, but the cycle's phase does not, and the run ends inside
/// a whip. Recognised after six swings (the third whip, 5.29 s), it ended
/// 11.6 tol off at 1e-5; this drive line forgets within a period (memory
/// 0.99 periods), so two swings tell the cycle now, at 2.60 s
/// (`cycles::Cycles`).
#[test]
fn a_relaxation_cycle_of_seed_2117_is_told_within_a_period() {
    let mut p = drive_line(
        LoadCase::OpeningFromClosed,
        Direction::Closing,
        DriveLaw::SquirrelCage,
        [0.012070481183383039, 0.04192201266246865, 3.4110135906560384, 0.12101290333172704, -17.982509750375854, 13.803638081423754, 2.861677787426146, 5.0],
        false,
    );
    p.motor = movable_bridge_powertrain::model::params::MotorData { mst: 0.9070362739354443, mbd: 9.927191345561196, sb: 0.15785842998834154, sn: 0.03, b0: 14.229286207124987, b1: -0.1277308469254066 };
    p.brake = movable_bridge_powertrain::model::params::BrakeData { law: BrakeLaw::Constant, mmax: 1.0598711493134727, mhold: 1.2052538709435594, c1: 4.301580685068228, c2: 1.9928541064543706, normalize: true };
    let inputs = Inputs { drive_torque: 10.920433692927219, ..Inputs::default() };
    let mut s = Simulation::new(p, 0.0, Some(1e-12), inputs).expect("valid parameters");
    let cycles: Vec<Event> = events_to(&mut s, T_END).into_iter().filter(|e| matches!(e, Event::Cycles { .. })).collect();
    assert!(
        matches!(cycles[..], [Event::Cycles { t, kind: CycleKind::SelfExcited }] if t < 3.0),
        "a cycle with no event, to be told before its third whip ({cycles:?})"
    );
    let reference = run(p, inputs, 1e-12);
    assert_within_ten_tol("seed 2117's relaxation cycle", p, inputs, &reference, &[1e-5, 1e-6, 1e-7, 1e-8, 1e-9]);
}

/// Odd seed 2345's case 13: a braking run whose sliding speed leaves the
/// smoothed pulse's window at 0.4757 s. At 1e-9 DOP853 had accepted a long
/// step past that edge (its blend at 0.48 of the target, its 5th-order
/// estimate at 78), and refused the one step to the edge itself (2.1): the
/// state there came from the long step's interpolant, 40 times the error
/// before it, and the peak ended 10.9 tol off. Now the pair takes as many
/// steps as its control wants to reach the edge (`engine::step_to_event`).
#[test]
fn the_state_at_seed_2345s_window_edge_comes_from_steps() {
    let mut p = drive_line(
        LoadCase::BrakingAtFullSpeed,
        Direction::Opening,
        DriveLaw::Constant,
        [0.08890586315991923, 0.13059384388852677, 17.497187081008388, 0.15806462435476823, 23.74956405976007, 12.910544319264151, 14.358806895939523, 0.0],
        false,
    );
    p.brake = movable_bridge_powertrain::model::params::BrakeData { law: BrakeLaw::Smoothed, mmax: 14.050383359676038, mhold: 16.001708442466764, c1: 2.4982452544089395, c2: 0.8999486079486627, normalize: true };
    let inputs = Inputs { drive_torque: -17.38866112018943, ..Inputs::default() };
    let reference = run(p, inputs, 1e-12);
    assert_within_ten_tol("seed 2345's window edge", p, inputs, &reference, &[1e-5, 1e-6, 1e-7, 1e-8, 1e-9]);
}

/// The events of a run up to `t`.
fn events_to(s: &mut Simulation, t: f64) -> Vec<Event> {
    let mut ev = Vec::new();
    s.advance(t, &mut |e| ev.push(*e)).expect("advance");
    ev
}
