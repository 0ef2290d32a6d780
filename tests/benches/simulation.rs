//! Benchmarks of the simulation through the Rust API (issue 6).
//!
//! `cargo bench --bench simulation` prints
//! - table A: wall time of a whole 10 s run (construction included) and
//!   right-hand-side evaluations per simulated second, for every load case
//!   and law variant, at tolerances 1e-6 and 1e-10;
//! - the cost of 1 ms communication steps through `advance`;
//! - table D: work-precision against the closed forms (docs/model.md §6) for both
//!   Runge-Kutta pairs.
//!
//! `-- --json [PATH]` prints (or writes) the closed-form figures as JSON for
//! `scripts/bench_scipy.py`, which measures scipy in the same run.
//! Without `--bench` or `--json` (e.g. `cargo test --benches`) it only runs
//! every case once, as a smoke test.
//!
//! Timings are medians of repeated runs; figures from a noisy machine are
//! only comparable within one run, which is why scipy is measured alongside.

use movable_bridge_powertrain::model::params::{BrakeLaw, DriveLaw, LoadCase, Parameters};
use movable_bridge_powertrain::model::powertrain::{Loads, Powertrain, State, N};
use movable_bridge_powertrain::solver::{DenseOutput, Dop853, Dopri5, OdeSystem, Stats, Stepper, Tolerance};
use movable_bridge_powertrain::{rules, Inputs, Simulation};
use nalgebra::SVector;
use std::hint::black_box;
use std::time::{Duration, Instant};

// ---------------------------------------------------------------- timing

/// Median wall time of one call of `f`: calls are batched so that a sample
/// lasts at least `min_sample`, and the median over `samples` batches is taken.
fn median_time(f: impl FnMut(), samples: usize, min_sample: Duration) -> Duration {
    median_and_min(f, samples, min_sample).0
}

/// The median and the fastest of the batches (the least disturbed by other load).
fn median_and_min(mut f: impl FnMut(), samples: usize, min_sample: Duration) -> (Duration, Duration) {
    let t = Instant::now();
    f();
    let once = t.elapsed().max(Duration::from_nanos(20));
    let batch = ((min_sample.as_secs_f64() / once.as_secs_f64()).ceil() as usize).clamp(1, 1_000_000);
    let mut v: Vec<f64> = (0..samples)
        .map(|_| {
            let t = Instant::now();
            for _ in 0..batch {
                f();
            }
            t.elapsed().as_secs_f64() / batch as f64
        })
        .collect();
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    (Duration::from_secs_f64(v[v.len() / 2]), Duration::from_secs_f64(v[0]))
}

struct Timing {
    samples: usize,
    min_sample: Duration,
}

// ---------------------------------------------------------------- cases

fn variants() -> Vec<(String, Parameters)> {
    let d = Parameters::default();
    let mut v = vec![
        ("opening, constant".to_string(), d),
        ("opening, squirrel cage".to_string(), Parameters { drive: DriveLaw::SquirrelCage, ..d }),
    ];
    for b1 in [0.0, -3.0, -6.0] {
        let mut p = Parameters { drive: DriveLaw::SlipRing, ..d };
        p.motor.b1 = b1;
        v.push((format!("opening, slip ring b1 = {b1}"), p));
    }
    v.push(("opening, on supports".to_string(), Parameters { preloaded: false, ..d }));
    v.push(("accelerating, constant".to_string(), Parameters { load_case: LoadCase::AcceleratingAtSpeed, ..d }));
    let mut b = Parameters { load_case: LoadCase::BrakingAtFullSpeed, ..d };
    b.brake.law = BrakeLaw::Constant;
    v.push(("braking, constant".to_string(), b));
    for c in [0.05, 0.1, 1.0, 10.0] {
        let mut b = Parameters { load_case: LoadCase::BrakingAtFullSpeed, ..d };
        b.brake.law = BrakeLaw::Smoothed;
        b.brake.c1 = c;
        b.brake.c2 = c;
        v.push((format!("braking, smoothed c = {c}"), b));
    }
    v
}

/// A load case with a closed form (docs/model.md §6): the spring torque Mk(t).
struct ClosedForm {
    name: &'static str,
    params: Parameters,
    t_end: f64,
    truth: Box<dyn Fn(f64) -> f64>,
}

fn oscillator(mk0: f64, dmk0: f64, mk_eq: f64, omega: f64, zeta: f64, t: f64) -> f64 {
    let a = mk0 - mk_eq;
    let wd = omega * (1.0 - zeta * zeta).sqrt();
    let b = (dmk0 + zeta * omega * a) / wd;
    mk_eq + (-zeta * omega * t).exp() * (a * (wd * t).cos() + b * (wd * t).sin())
}

fn closed_forms() -> Vec<ClosedForm> {
    let d = Parameters::default();
    let mut v = Vec::new();
    {
        let p = Parameters { c: 0.0, ..d };
        let x = rules::derived(&p);
        let ma = p.m1 - p.m2;
        v.push(ClosedForm {
            name: "undamped opening (Eq. 10)",
            params: p,
            t_end: 10.0,
            truth: Box::new(move |t| p.m2 + x.epsilon * ma * (1.0 - (x.omega * t).cos())),
        });
    }
    for (name, p) in [
        ("damped opening", d),
        ("accelerating (Eq. 62)", Parameters { load_case: LoadCase::AcceleratingAtSpeed, ..d }),
    ] {
        let x = rules::derived(&p);
        let mk_eq = p.m2 + x.epsilon * (p.m1 - p.m2);
        v.push(ClosedForm {
            name,
            params: p,
            t_end: 10.0,
            truth: Box::new(move |t| oscillator(p.m2, 0.0, mk_eq, x.omega, x.zeta, t)),
        });
    }
    {
        let mut p = Parameters { load_case: LoadCase::BrakingAtFullSpeed, ..d };
        p.brake.law = BrakeLaw::Constant;
        let x = rules::derived(&p);
        let mk_eq = -x.epsilon * p.brake.mmax + (1.0 - x.epsilon) * p.m2;
        // w1 reaches 0 after about wn J / (Mmax + M2): stay well before it.
        let t_stop = p.wn * (p.j1 + p.j2) / (p.brake.mmax + p.m2);
        v.push(ClosedForm {
            name: "constant brake, sliding",
            params: p,
            t_end: 0.8 * t_stop,
            truth: Box::new(move |t| oscillator(p.m2, 0.0, mk_eq, x.omega, x.zeta, t)),
        });
    }
    v
}

/// Output points of the accuracy check: as many as in tests/physics/model.rs.
const GRID: usize = 2000;

fn grid(t_end: f64) -> impl Iterator<Item = f64> {
    (1..=GRID).map(move |i| t_end * i as f64 / GRID as f64)
}

// ---------------------------------------------------------------- runs

fn new_sim(p: Parameters, tol: f64) -> Simulation {
    Simulation::new(p, 0.0, Some(tol), Inputs::default()).expect("valid parameters")
}

/// A whole run in one `advance`, as an importer with one big step would do it.
fn whole_run(p: Parameters, tol: f64, t_end: f64) -> Simulation {
    let mut s = new_sim(p, tol);
    s.advance(t_end, &mut |e| {
        black_box(e);
    })
    .expect("advance");
    s
}

/// Max |Mk - truth| on the grid, through the public API, and the work spent.
fn sim_error(c: &ClosedForm, tol: f64) -> (f64, Stats, &'static str) {
    let mut s = new_sim(c.params, tol);
    let mut err = 0.0f64;
    for t in grid(c.t_end) {
        s.advance(t, &mut |_| {}).expect("advance");
        err = err.max((s.outputs().spring_torque - (c.truth)(t)).abs());
    }
    (err, s.stats(), s.method())
}

/// The stepper alone on one mode of the powertrain, set up exactly as
/// `Simulation` sets up its run, so that a pair can be forced at any
/// tolerance for the work-precision figures. Valid only for the closed-form
/// cases (no event before t_end); `check_replica` proves it against
/// `Simulation` wherever the latter picks the same pair.
struct ModeRhs(Powertrain);
impl OdeSystem<N> for ModeRhs {
    fn rhs(&self, _t: f64, y: &State) -> State {
        self.0.derivative(y)
    }
}

/// The error scale of Simulation's run (characteristic twist, angle, twist
/// rate and speed; also scipy's atol / rtol) and the initial state.
fn error_scale_and_start(p: &Parameters) -> (State, State) {
    let d = rules::derived(p);
    let torque = p.m2.abs().max(p.m1.abs()).max(p.motor.mbd).max(p.brake.mmax).max(1e-6);
    let twist = torque / p.k;
    let speed = p.wn.max(p.w0.abs());
    let scale = SVector::<f64, N>::from([twist, twist.max(1.0), twist * d.omega, speed, 0.0, 0.0, 0.0, 0.0]);
    let (_, y0) = Powertrain::new(p, Loads::default()).expect("valid");
    (scale, y0)
}

fn replica<S: Stepper<N>>(c: &ClosedForm, tol: f64, on_grid: bool) -> (f64, Stats) {
    let p = c.params;
    let rel = tol.clamp(Simulation::TOLERANCE_RANGE.0, Simulation::TOLERANCE_RANGE.1);
    let (mut pt, y) = Powertrain::new(&p, Loads::default()).expect("valid");
    if p.load_case == LoadCase::BrakingAtFullSpeed {
        pt.apply_emergency_stop(&y);
    }
    let d = rules::derived(&p);
    let (scale, _) = error_scale_and_start(&p);
    let local = Simulation::local_tolerance(&p, rel, None, false);
    let tol = Tolerance { rel: local, abs: scale * local, in_norm: [true, true, true, true, false, false, false, false] };
    let h_max = std::f64::consts::TAU / d.omega / 8.0;
    let sys = ModeRhs(pt);
    let mut st = S::restart(tol, &sys, 0.0, y, h_max, None, Stats::default());
    let mut err = 0.0f64;
    if !on_grid {
        while st.t() < c.t_end {
            black_box(st.step(&sys).expect("step"));
        }
        return (f64::NAN, st.stats());
    }
    let mut points = grid(c.t_end).peekable();
    while points.peek().is_some() {
        let dense = st.step(&sys).expect("step");
        while let Some(&t) = points.peek() {
            if t > dense.t1() {
                break;
            }
            let yt = if t == dense.t1() { st.y() } else { dense.eval(t) };
            err = err.max((p.k * yt[0] - (c.truth)(t)).abs());
            points.next();
        }
    }
    (err, st.stats())
}

fn replica_of(pair: &str, c: &ClosedForm, tol: f64) -> (f64, Stats) {
    match pair {
        "DOPRI5" => replica::<Dopri5<N>>(c, tol, true),
        _ => replica::<Dop853<N>>(c, tol, true),
    }
}

/// The replica must be the Simulation's own run where both use the same pair.
fn check_replica(c: &ClosedForm, tol: f64) {
    let (err, stats, method) = sim_error(c, tol);
    let (rerr, rstats) = replica_of(method, c, tol);
    assert_eq!(stats, rstats, "{}: replica of {method} at {tol:e} does not take the Simulation's steps", c.name);
    // The last grid point may be read from the dense output by one and from
    // the step end by the other: allow rounding there.
    assert!((err - rerr).abs() <= 1e-12 * (c.truth)(c.t_end).abs().max(1.0), "{}: {err:e} vs {rerr:e}", c.name);
}

// ---------------------------------------------------------------- output

fn fmt_dur(d: Duration) -> String {
    let s = d.as_secs_f64();
    if s < 1e-6 {
        format!("{:.0} ns", s * 1e9)
    } else if s < 1e-3 {
        format!("{:.1} us", s * 1e6)
    } else {
        format!("{:.2} ms", s * 1e3)
    }
}

/// Tolerances of table A: 1e-6 and 1e-10, or `BENCH_TOLS="5e-7 1e-6"`.
fn table_a_tolerances() -> Vec<f64> {
    std::env::var("BENCH_TOLS")
        .ok()
        .map(|v| v.split_whitespace().filter_map(|x| x.parse().ok()).collect::<Vec<f64>>())
        .filter(|v| !v.is_empty())
        .unwrap_or_else(|| vec![1e-6, 1e-10])
}

fn table_a(timing: &Timing) {
    println!("A. Whole 10 s run through the Rust API (Simulation::new + one advance to 10 s), median (fastest) of {} samples", timing.samples);
    println!(
        "{:<30} {:>6} {:>7} {:>11} {:>11} {:>7} {:>6} {:>8} {:>7}",
        "load case", "tol", "pair", "wall/10 s", "(fastest)", "rhs/s", "steps", "rejected", "ns/rhs"
    );
    for (name, p) in variants() {
        for tol in table_a_tolerances() {
            let s = whole_run(p, tol, 10.0);
            let st = s.stats();
            let (wall, fastest) =
                median_and_min(|| { black_box(whole_run(black_box(p), tol, 10.0)); }, timing.samples, timing.min_sample);
            println!(
                "{:<30} {:>6.0e} {:>7} {:>11} {:>11} {:>7.0} {:>6} {:>8} {:>7.1}",
                name,
                tol,
                s.method(),
                fmt_dur(wall),
                format!("({})", fmt_dur(fastest)),
                st.rhs_evals as f64 / 10.0,
                st.accepted,
                st.rejected,
                wall.as_secs_f64() * 1e9 / st.rhs_evals as f64
            );
        }
    }
    println!();
}

/// 10 s in communication steps of `h` through `advance`: mean cost per call.
fn stepped_run(p: Parameters, tol: f64, h: f64) -> Simulation {
    let mut s = new_sim(p, tol);
    let n = (10.0 / h).round() as usize;
    for i in 1..=n {
        s.advance(i as f64 * h, &mut |e| {
            black_box(e);
        })
        .expect("advance");
    }
    s
}

fn table_b_rust(timing: &Timing) {
    println!("B'. Communication steps through Simulation::advance (Rust API; the C API is in scripts/bench.sh)");
    println!("{:<30} {:>6} {:>7} {:>14} {:>14}", "load case", "tol", "pair", "per 1 ms step", "10 s in 1 s");
    for (name, p) in variants().into_iter().filter(|(n, _)| n == "opening, constant" || n.starts_with("braking, smoothed c = 1")) {
        for tol in [1e-6, 1e-10] {
            let fine = median_time(|| { black_box(stepped_run(black_box(p), tol, 1e-3)); }, timing.samples.min(11), timing.min_sample);
            let coarse = median_time(|| { black_box(stepped_run(black_box(p), tol, 1.0)); }, timing.samples, timing.min_sample);
            println!(
                "{:<30} {:>6.0e} {:>7} {:>14} {:>14}",
                name,
                tol,
                new_sim(p, tol).method(),
                fmt_dur(fine / 10_000),
                fmt_dur(coarse)
            );
        }
    }
    println!();
}

/// Tolerances of the work-precision sweep.
fn sweep() -> Vec<f64> {
    (6..=24).map(|i| 10f64.powf(-(i as f64) / 2.0)).collect()
}

fn table_d() {
    println!("D. Work-precision: max |Mk - closed form| [N.m] on {GRID} points against rhs evaluations (both pairs forced)");
    for c in closed_forms() {
        check_replica(&c, 1e-6);
        check_replica(&c, 1e-10);
        println!("  {} (t_end = {:.3} s)", c.name, c.t_end);
        println!("  {:>8} {:>10} {:>8} {:>10} {:>8}  Simulation picks", "tol", "DOPRI5 err", "rhs", "DOP853 err", "rhs");
        for tol in sweep() {
            let (e5, s5) = replica_of("DOPRI5", &c, tol);
            let (e8, s8) = replica_of("DOP853", &c, tol);
            println!(
                "  {:>8.1e} {:>10.2e} {:>8} {:>10.2e} {:>8}  {}",
                tol,
                e5,
                s5.rhs_evals,
                e8,
                s8.rhs_evals,
                new_sim(c.params, tol).method()
            );
        }
    }
    println!();
}

/// Closed-form figures for scripts/bench_scipy.py.
fn json(timing: &Timing) -> String {
    let mut cases = Vec::new();
    for c in closed_forms() {
        check_replica(&c, 1e-6);
        check_replica(&c, 1e-10);
        let mut runs = Vec::new();
        for tol in [1e-6, 1e-10] {
            let (err, st, method) = sim_error(&c, tol);
            let p = c.params;
            let t_end = c.t_end;
            // The same job as scipy's: integrate and deliver Mk on the grid.
            let (wall_grid, wall_grid_min) = median_and_min(
                || {
                    let mut s = new_sim(black_box(p), tol);
                    for t in grid(t_end) {
                        s.advance(t, &mut |_| {}).expect("advance");
                        black_box(s.outputs().spring_torque);
                    }
                },
                timing.samples,
                timing.min_sample,
            );
            let (wall, wall_min) =
                median_and_min(|| { black_box(whole_run(black_box(p), tol, t_end)); }, timing.samples, timing.min_sample);
            runs.push(format!(
                "{{\"tol\": {tol:e}, \"method\": \"{method}\", \"max_err\": {err:e}, \"rhs_evals\": {}, \"accepted\": {}, \"rejected\": {}, \"wall_s\": {:e}, \"wall_grid_s\": {:e}, \"wall_min_s\": {:e}, \"wall_grid_min_s\": {:e}}}",
                st.rhs_evals,
                st.accepted,
                st.rejected,
                wall.as_secs_f64(),
                wall_grid.as_secs_f64(),
                wall_min.as_secs_f64(),
                wall_grid_min.as_secs_f64()
            ));
        }
        let mut wp = Vec::new();
        for tol in sweep() {
            for pair in ["DOPRI5", "DOP853"] {
                let (err, st) = replica_of(pair, &c, tol);
                wp.push(format!("{{\"tol\": {tol:e}, \"method\": \"{pair}\", \"max_err\": {err:e}, \"rhs_evals\": {}}}", st.rhs_evals));
            }
        }
        let p = c.params;
        let d = rules::derived(&p);
        let (scale, y0) = error_scale_and_start(&p);
        let list = |v: &[f64]| v.iter().map(|x| format!("{x:e}")).collect::<Vec<_>>().join(", ");
        cases.push(format!(
            "{{\"name\": \"{}\", \"t_end\": {:e}, \"grid\": {GRID}, \
             \"params\": {{\"load_case\": {}, \"j1\": {:e}, \"j2\": {:e}, \"k\": {:e}, \"c\": {:e}, \"m1\": {:e}, \"m2\": {:e}, \"wn\": {:e}, \"w0\": {:e}, \"mmax\": {:e}, \"mbd\": {:e}, \"omega\": {:e}, \"zeta\": {:e}, \"epsilon\": {:e}}}, \
             \"scale\": [{}], \"y0\": [{}], \"runs\": [{}], \"work_precision\": [{}]}}",
            c.name,
            c.t_end,
            p.load_case.index(),
            p.j1,
            p.j2,
            p.k,
            p.c,
            p.m1,
            p.m2,
            p.wn,
            p.w0,
            p.brake.mmax,
            p.motor.mbd,
            d.omega,
            d.zeta,
            d.epsilon,
            list(&scale.as_slice()[..4]),
            list(&y0.as_slice()[..4]),
            runs.join(", "),
            wp.join(", ")
        ));
    }
    format!(
        "{{\"local_tolerance_factor\": {:e}, \"high_order_below\": {:e}, \"cases\": [\n{}\n]}}\n",
        Simulation::LOCAL_TOLERANCE_FACTOR,
        Simulation::HIGH_ORDER_BELOW,
        cases.join(",\n")
    )
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if let Some(i) = args.iter().position(|a| a == "--profile") {
        // For valgrind --tool=callgrind: `--profile <case name part> <tol> <runs> [h]`
        // repeats 10 s runs of the first matching variant (in steps of h if given).
        let what = args.get(i + 1).map(String::as_str).unwrap_or("opening, constant");
        let tol: f64 = args.get(i + 2).and_then(|a| a.parse().ok()).unwrap_or(1e-6);
        let runs: usize = args.get(i + 3).and_then(|a| a.parse().ok()).unwrap_or(100);
        if let Some(pair) = what.strip_prefix("stepper ") {
            // The stepper alone on the damped opening: what Simulation adds is the rest.
            let c = closed_forms().into_iter().find(|c| c.name == "damped opening").unwrap();
            let run = |c: &ClosedForm| match pair {
                "DOPRI5" => replica::<Dopri5<N>>(c, tol, false),
                _ => replica::<Dop853<N>>(c, tol, false),
            };
            for _ in 0..runs {
                black_box(run(black_box(&c)));
            }
            println!("stepper {pair} at {tol:e}: {:?}", run(&c).1);
            return;
        }
        let (name, p) = variants().into_iter().find(|(n, _)| n.contains(what)).expect("no such load case");
        // An optional communication step: 10 s in calls of that size instead of one.
        let h: Option<f64> = args.get(i + 4).and_then(|a| a.parse().ok());
        for _ in 0..runs {
            match h {
                Some(h) => black_box(stepped_run(black_box(p), tol, h)),
                None => black_box(whole_run(black_box(p), tol, 10.0)),
            };
        }
        let s = whole_run(p, tol, 10.0);
        println!("{name} at {tol:e}: {} x {} ({:?})", runs, s.method(), s.stats());
        return;
    }
    if args.iter().any(|a| a == "--values") {
        // The outputs of every variant's whole run, to the last digit: where a
        // hot-path change may move bits (`--digest` differs), by how much.
        for (name, p) in variants() {
            for tol in [1e-6, 1e-8, 1e-10] {
                let o = whole_run(p, tol, 10.0).outputs();
                let v = [o.phi1, o.phi2, o.w1, o.w2, o.spring_torque, o.peak_spring_torque, o.peak_time];
                println!("{name:<30} {tol:>6.0e} {}", v.map(|x| format!("{x:.17e}")).join(" "));
            }
        }
        return;
    }
    if args.iter().any(|a| a == "--digest") {
        // Every output bit of every variant, whole-run and stepped, as a
        // fingerprint: a hot-path change must leave it unchanged.
        for (name, p) in variants() {
            for tol in [1e-6, 1e-8, 1e-10] {
                let mut h = 0xcbf29ce484222325u64;
                let mut mix = |x: f64| {
                    h ^= x.to_bits();
                    h = h.wrapping_mul(0x100000001b3);
                };
                let s = whole_run(p, tol, 10.0);
                let o = s.outputs();
                for x in [o.phi1, o.phi2, o.w1, o.w2, o.spring_torque, o.peak_spring_torque, o.peak_time] {
                    mix(x);
                }
                let mut s = new_sim(p, tol);
                for i in 1..=3000 {
                    s.advance(i as f64 * 0.0037, &mut |_| {}).expect("advance");
                    let o = s.outputs();
                    for x in [o.phi1, o.phi2, o.w1, o.w2, o.shaft_torque, o.brake_torque, o.peak_spring_torque, o.peak_time] {
                        mix(x);
                    }
                }
                println!("{name:<30} {tol:>6.0e} {h:016x} {:?}", s.stats());
            }
        }
        return;
    }
    let json_at = args.iter().position(|a| a == "--json");
    let bench = args.iter().any(|a| a == "--bench");
    if json_at.is_none() && !bench {
        // Smoke test (cargo test --benches): every case once, checks only.
        for (_, p) in variants() {
            for tol in [1e-6, 1e-10] {
                whole_run(p, tol, 10.0);
            }
        }
        for c in closed_forms() {
            check_replica(&c, 1e-6);
            check_replica(&c, 1e-10);
        }
        println!("bench smoke test: ok (run `cargo bench --bench simulation` for figures)");
        return;
    }
    let timing = Timing { samples: 21, min_sample: Duration::from_millis(2) };
    if let Some(i) = json_at {
        let out = json(&timing);
        match args.get(i + 1).filter(|a| !a.starts_with("--")) {
            Some(path) => std::fs::write(path, out).expect("write json"),
            None => print!("{out}"),
        }
        return;
    }
    let t = Instant::now();
    table_a(&timing);
    table_b_rust(&timing);
    table_d();
    println!("(bench ran {:.1} s)", t.elapsed().as_secs_f64());
}
