//! A run of the powertrain: the hybrid model driven by the stepper, with
//! event location, the exact peak of the spring torque, and snapshots.
//! This is the whole surface the FMI layer uses; it knows nothing of FMI.

use crate::model::params::Parameters;
use crate::model::powertrain::{Loads, Powertrain, State, Switch, Transition, N, THETA};
use crate::solver::{roots::{bracketed_root, root_bracket}, DenseStep, Dopri5, OdeSystem, Stats, StepError, Tolerance};
use nalgebra::SVector;
use std::fmt;

/// The model's inputs; each holds its value until it is set again.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Inputs {
    /// true: drive off, brake on, latched for the rest of the run.
    pub emergency_stop: bool,
    /// Drive torque for `drive = external` [N.m].
    pub drive_torque: f64,
    /// Extra load on J2, in the closing direction [N.m].
    pub load_torque: f64,
}

/// What the FMU reports (INTERFACE.md, outputs).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Outputs {
    pub phi1: f64,
    pub phi2: f64,
    pub w1: f64,
    pub w2: f64,
    pub spring_torque: f64,
    pub shaft_torque: f64,
    pub motor_torque: f64,
    pub brake_torque: f64,
    pub peak_spring_torque: f64,
    pub peak_time: f64,
    pub brake_held: bool,
    pub on_supports: bool,
}

/// A discrete event of the run, for the log (`logEvents`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Event {
    EmergencyStop { t: f64 },
    BrakeHeld { t: f64, holding_torque: f64 },
    BrakeSlips { t: f64, forward: bool },
    LiftOff { t: f64 },
    Landing { t: f64 },
    DriveBranch { t: f64, what: &'static str },
}

impl fmt::Display for Event {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Event::EmergencyStop { t } => write!(f, "emergency stop at t = {t} s: drive off, brake on"),
            Event::BrakeHeld { t, holding_torque } => {
                write!(f, "brake held at t = {t} s (holding torque {holding_torque} N.m)")
            }
            Event::BrakeSlips { t, forward } => write!(
                f,
                "brake slips at t = {t} s ({} direction)",
                if forward { "opening" } else { "closing" }
            ),
            Event::LiftOff { t } => write!(f, "deck lifts off its supports at t = {t} s"),
            Event::Landing { t } => write!(f, "deck lands on its supports at t = {t} s"),
            Event::DriveBranch { t, what } => write!(f, "drive law switches at t = {t} s: {what}"),
        }
    }
}

/// Why `advance` stopped short; the run stays consistent at `t`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SimError {
    StepBudget { t: f64, steps: u64 },
    StepSizeUnderflow { t: f64 },
    NonFinite { t: f64 },
}

impl SimError {
    /// The time up to which the run is valid.
    pub fn time(&self) -> f64 {
        match *self {
            SimError::StepBudget { t, .. } | SimError::StepSizeUnderflow { t } | SimError::NonFinite { t } => t,
        }
    }
}

impl fmt::Display for SimError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            SimError::StepBudget { t, steps } => write!(
                f,
                "step budget of {steps} internal steps used up at t = {t} s; use shorter communication steps"
            ),
            SimError::StepSizeUnderflow { t } => {
                write!(f, "step size underflow at t = {t} s (the model is too stiff for the tolerance)")
            }
            SimError::NonFinite { t } => write!(f, "state became NaN or infinite at t = {t} s"),
        }
    }
}

/// Why a serialised state is refused.
#[derive(Clone, Debug, PartialEq)]
pub enum StateError {
    BadTag,
    BadVersion { found: u32, expected: u32 },
    BadLength { found: usize, expected: usize },
    ParameterMismatch { name: &'static str },
    Corrupt { what: &'static str },
}

impl fmt::Display for StateError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            StateError::BadTag => f.write_str("not a MovableBridgePowertrain state (format tag missing)"),
            StateError::BadVersion { found, expected } => {
                write!(f, "state format version {found}, this FMU reads version {expected}")
            }
            StateError::BadLength { found, expected } => {
                write!(f, "state is {found} bytes, its header says {expected}")
            }
            StateError::ParameterMismatch { name } => {
                write!(f, "state was saved with another value of parameter {name}")
            }
            StateError::Corrupt { what } => write!(f, "state is corrupt: {what}"),
        }
    }
}


/// The powertrain in one fixed mode, as the stepper sees it.
struct ModeRhs<'a>(&'a Powertrain);

impl OdeSystem<N> for ModeRhs<'_> {
    #[inline]
    fn rhs(&self, _t: f64, y: &State) -> State {
        self.0.derivative(y)
    }
}

/// Most internal steps one `advance` may take before it gives up (bounds the
/// time of any call, however long the communication step).
pub const STEP_BUDGET: u64 = 20_000_000;
/// Most mode changes at one instant before the remaining ones wait a step.
const SETTLE_LIMIT: usize = 16;
/// Most located extrema of the twist kept per step.
const MAX_CANDIDATES: usize = 8;

/// The step under way: its dense output, valid up to `end` (an event, or the
/// step's end), and the twist extrema inside it, located once.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Segment {
    dense: DenseStep<N>,
    end: f64,
    pending: Option<Switch>,
    candidates: [(f64, f64); MAX_CANDIDATES],
    n_candidates: usize,
}

/// One run. Plain data: `clone()` is a complete snapshot.
#[derive(Clone, Debug)]
pub struct Simulation {
    params: Parameters,
    pt: Powertrain,
    /// The relative tolerance asked for (clamped), and what the stepper uses.
    rel_tol: f64,
    tol: Tolerance<N>,
    h_max: f64,
    /// Communication time and the state there.
    t: f64,
    y: State,
    inputs: Inputs,
    stepper: Dopri5<N>,
    /// The step that reaches past `t`, if one was taken.
    seg: Option<Segment>,
    peak: f64,
    peak_time: f64,
    /// Energy lost in inelastic landings [J].
    impact_energy: f64,
    /// Events located outside `advance` (input changes), reported by the next one.
    queued: [Option<Event>; SETTLE_LIMIT + 1],
}

/// The twist component of a DOPRI5 step as a polynomial in the step fraction:
/// y(s) = c0 + c1 s + c2 s^2 + c3 s^3 + c4 s^4 (Hairer's contd5, expanded).
fn twist_poly(d: &DenseStep<N>) -> [f64; 5] {
    let (a, b, c, dd, e) = (d.r[0][THETA], d.r[1][THETA], d.r[2][THETA], d.r[3][THETA], d.r[4][THETA]);
    [a, b + c, dd + e - c, -(dd + 2.0 * e), e]
}

fn poly_value(p: &[f64; 5], s: f64) -> f64 {
    p[0] + s * (p[1] + s * (p[2] + s * (p[3] + s * p[4])))
}

fn poly_slope(p: &[f64; 5], s: f64) -> f64 {
    p[1] + s * (2.0 * p[2] + s * (3.0 * p[3] + s * 4.0 * p[4]))
}

impl Simulation {
    /// Relative tolerance used when the importer gives none.
    pub const DEFAULT_TOLERANCE: f64 = 1e-6;
    /// Tolerances outside this range are clamped to it: tighter cannot be met
    /// in double precision, looser would miss the peaks.
    pub const TOLERANCE_RANGE: (f64, f64) = (1e-12, 1e-2);
    /// Local error target of the stepper, relative to the requested tolerance.
    pub const LOCAL_TOLERANCE_FACTOR: f64 = 0.1;

    /// Validates the parameters and sets up the load case at `start_time`.
    pub fn new(
        params: Parameters,
        start_time: f64,
        rel_tol: Option<f64>,
        inputs: Inputs,
    ) -> Result<Self, crate::ParamError> {
        let loads = Loads { drive_torque: inputs.drive_torque, load_torque: inputs.load_torque };
        let (pt, y) = Powertrain::new(&params, loads)?;
        let rel = rel_tol
            .filter(|r| r.is_finite() && *r > 0.0)
            .unwrap_or(Self::DEFAULT_TOLERANCE)
            .clamp(Self::TOLERANCE_RANGE.0, Self::TOLERANCE_RANGE.1);
        let d = crate::rules::derived(&params);
        // Characteristic magnitudes: the error of a component is measured
        // against at least these, so that a state passing through zero does
        // not force tiny steps.
        let torque = params.m2.abs().max(params.m1.abs()).max(params.motor.mbd).max(params.brake.mmax).max(1e-6);
        let twist = torque / params.k;
        let speed = params.wn.max(params.w0.abs());
        let scale = SVector::<f64, N>::from([twist, twist.max(1.0), twist * d.omega, speed, 0.0, 0.0, 0.0, 0.0]);
        // The stepper aims at a tenth of the requested tolerance per step, so
        // that the error accumulated over a run of ten periods stays within it.
        let local = rel * Self::LOCAL_TOLERANCE_FACTOR;
        let tol = Tolerance { rel: local, abs: scale * local, in_norm: [true, true, true, true, false, false, false, false] };
        // At most an eighth of the natural period per step: the switching
        // functions and the twist extrema are sampled inside each step.
        let h_max = std::f64::consts::TAU / d.omega / 8.0;
        let stepper = Dopri5::restart(tol, &ModeRhs(&pt), start_time, y, h_max, None, Stats::default());
        let mut sim = Simulation {
            params,
            pt,
            rel_tol: rel,
            tol,
            h_max,
            t: start_time,
            y,
            inputs,
            stepper,
            seg: None,
            peak: 0.0,
            peak_time: start_time,
            impact_energy: 0.0,
            queued: [None; SETTLE_LIMIT + 1],
        };
        sim.peak = (sim.pt.shaft.k * y[THETA]).abs();
        if params.load_case == crate::LoadCase::BrakingAtFullSpeed || inputs.emergency_stop {
            sim.pt.apply_emergency_stop(&sim.y);
            sim.queue(Event::EmergencyStop { t: start_time });
        }
        sim.settle_and_restart(None);
        Ok(sim)
    }

    pub fn params(&self) -> &Parameters {
        &self.params
    }
    pub fn time(&self) -> f64 {
        self.t
    }
    pub fn inputs(&self) -> Inputs {
        self.inputs
    }
    /// The relative tolerance in use (after clamping).
    pub fn tolerance(&self) -> f64 {
        self.rel_tol
    }
    /// The powertrain with its current modes (for tests and diagnostics).
    pub fn powertrain(&self) -> &Powertrain {
        &self.pt
    }
    /// The state at the current time (see `model::powertrain` for the layout).
    pub fn state(&self) -> &State {
        &self.y
    }
    /// Energy lost in inelastic landings of the deck so far [J].
    pub fn impact_energy(&self) -> f64 {
        self.impact_energy
    }

    fn queue(&mut self, e: Event) {
        if let Some(slot) = self.queued.iter_mut().find(|q| q.is_none()) {
            *slot = Some(e);
        }
    }

    fn flush_queue(&mut self, on_event: &mut dyn FnMut(&Event)) {
        for slot in self.queued.iter_mut() {
            if let Some(e) = slot.take() {
                on_event(&e);
            }
        }
    }

    /// New input values, effective from the current time (finite values only).
    /// Unchanged values keep the step under way, so that a run does not depend
    /// on how often the importer repeats its inputs.
    pub fn set_inputs(&mut self, inputs: Inputs) {
        let old = self.inputs;
        self.inputs = inputs;
        let stop_now = inputs.emergency_stop && !self.pt.modes.emergency_stop;
        let external_drive_changed = inputs.drive_torque.to_bits() != old.drive_torque.to_bits()
            && self.pt.drive.law == crate::DriveLaw::External;
        let load_changed = inputs.load_torque.to_bits() != old.load_torque.to_bits();
        self.pt.loads = Loads { drive_torque: inputs.drive_torque, load_torque: inputs.load_torque };
        if !(stop_now || external_drive_changed || load_changed) {
            return;
        }
        if stop_now {
            self.pt.apply_emergency_stop(&self.y);
            self.queue(Event::EmergencyStop { t: self.t });
        }
        let hint = Some(self.stepper.h);
        self.settle_and_restart(hint);
    }

    /// Apply every mode change that is due at the current point, then start the
    /// stepper afresh there (the right-hand side may have jumped).
    fn settle_and_restart(&mut self, h_hint: Option<f64>) {
        for _ in 0..SETTLE_LIMIT {
            let due = self.pt.switches().iter().find(|&s| self.pt.switch_value(s, &self.y) < 0.0);
            match due {
                Some(s) => self.apply(s),
                None => break,
            }
        }
        self.seg = None;
        self.stepper = Dopri5::restart(self.tol, &ModeRhs(&self.pt), self.t, self.y, self.h_max, h_hint, self.stepper.stats);
    }

    fn apply(&mut self, s: Switch) {
        let t = self.t;
        match self.pt.handle(s, &mut self.y) {
            Transition::BrakeHeld { holding_torque } => self.queue(Event::BrakeHeld { t, holding_torque }),
            Transition::BrakeSlips { forward } => self.queue(Event::BrakeSlips { t, forward }),
            Transition::LiftOff => self.queue(Event::LiftOff { t }),
            Transition::Landing { lost_energy } => {
                self.impact_energy += lost_energy;
                self.queue(Event::Landing { t });
            }
            Transition::DriveBranch { what } => self.queue(Event::DriveBranch { t, what }),
            Transition::Quiet => {}
        }
    }

    /// Integrate to exactly `t_end`, reporting events as they are located.
    /// On error the run stays consistent at `err.time()`.
    pub fn advance(&mut self, t_end: f64, on_event: &mut dyn FnMut(&Event)) -> Result<(), SimError> {
        self.flush_queue(on_event);
        if !t_end.is_finite() {
            return Err(SimError::NonFinite { t: self.t });
        }
        let mut steps = 0u64;
        while t_end > self.t {
            let seg = match self.seg {
                Some(seg) => seg,
                None => {
                    steps += 1;
                    if steps > STEP_BUDGET {
                        return Err(SimError::StepBudget { t: self.t, steps: STEP_BUDGET });
                    }
                    self.take_step()?;
                    continue;
                }
            };
            if t_end < seg.end {
                let y = seg.dense.eval(t_end);
                self.commit(&seg, t_end, &y);
                self.t = t_end;
                self.y = y;
                break;
            }
            let y = if seg.pending.is_none() && seg.end == self.stepper.t { self.stepper.y } else { seg.dense.eval(seg.end) };
            self.commit(&seg, seg.end, &y);
            self.t = seg.end;
            self.y = y;
            self.seg = None;
            if let Some(s) = seg.pending {
                self.apply(s);
                let hint = Some(self.stepper.h);
                self.settle_and_restart(hint);
                self.flush_queue(on_event);
            }
        }
        Ok(())
    }

    /// One accepted step of the stepper, cut at the first event inside it.
    fn take_step(&mut self) -> Result<(), SimError> {
        let dense = match self.stepper.step(&ModeRhs(&self.pt)) {
            Ok(d) => d,
            Err(StepError::StepSizeUnderflow { .. }) => return Err(SimError::StepSizeUnderflow { t: self.t }),
            Err(StepError::NonFinite { .. }) => return Err(SimError::NonFinite { t: self.t }),
        };
        let (end, pending) = self.locate_event(&dense);
        let mut seg = Segment { dense, end, pending, candidates: [(0.0, 0.0); MAX_CANDIDATES], n_candidates: 0 };
        self.locate_twist_extrema(&mut seg);
        self.seg = Some(seg);
        Ok(())
    }

    /// The earliest switching function that turns negative inside the step.
    fn locate_event(&self, dense: &DenseStep<N>) -> (f64, Option<Switch>) {
        let (t0, t1) = (dense.t0, dense.t1());
        let mut first: Option<(f64, Switch)> = None;
        for s in self.pt.switches().iter() {
            let g = |t: f64| self.pt.switch_value(s, &dense.eval(t));
            let g0 = self.pt.switch_value(s, &self.y_at(dense, t0));
            if !(g0 >= 0.0) {
                // Chattering at this very instant: let this step pass.
                continue;
            }
            let (mut ta, mut ga) = (t0, g0);
            for frac in [0.5, 1.0] {
                let tb = if frac == 1.0 { t1 } else { t0 + frac * dense.h };
                if first.is_some_and(|(tf, _)| tf <= ta) {
                    break;
                }
                let gb = g(tb);
                if gb < 0.0 {
                    // The end just past the crossing: there the new mode's
                    // switching functions already hold, so it cannot flip back.
                    let root = root_bracket(g, ta, tb, ga, gb).hi;
                    if first.is_none_or(|(tf, _)| root < tf) {
                        first = Some((root, s));
                    }
                    break;
                }
                (ta, ga) = (tb, gb);
            }
        }
        match first {
            Some((t, s)) => (t, Some(s)),
            None => (t1, None),
        }
    }

    /// State at the start of a step: the exact restart point, not the interpolant.
    fn y_at(&self, dense: &DenseStep<N>, t: f64) -> State {
        if t == self.t { self.y } else { dense.eval(t) }
    }

    /// Where the twist has an extremum inside the segment: roots of the slope
    /// of its own interpolant, so that no sample between them can exceed it.
    fn locate_twist_extrema(&self, seg: &mut Segment) {
        let p = twist_poly(&seg.dense);
        let h = seg.dense.h;
        let s_end = if seg.end >= seg.dense.t1() { 1.0 } else { ((seg.end - seg.dense.t0) / h).clamp(0.0, 1.0) };
        let k = self.pt.shaft.k;
        let push = |seg: &mut Segment, s: f64| {
            if seg.n_candidates < MAX_CANDIDATES {
                seg.candidates[seg.n_candidates] = (seg.dense.t0 + s * h, (k * poly_value(&p, s)).abs());
                seg.n_candidates += 1;
            }
        };
        let mut sa = 0.0;
        let mut da = poly_slope(&p, 0.0);
        for j in 1..=4 {
            let sb = (j as f64 * 0.25).min(s_end);
            let db = poly_slope(&p, sb);
            if (da > 0.0 && db <= 0.0) || (da < 0.0 && db >= 0.0) {
                let s = bracketed_root(|s| poly_slope(&p, s), sa, sb, da, db);
                push(seg, s);
            }
            if sb >= s_end {
                break;
            }
            (sa, da) = (sb, db);
        }
    }

    /// Fold the segment's extrema up to `t_c`, and the value at `t_c`, into the peak.
    fn commit(&mut self, seg: &Segment, t_c: f64, y_c: &State) {
        for &(t, v) in &seg.candidates[..seg.n_candidates] {
            if t > self.t && t <= t_c && v > self.peak {
                self.peak = v;
                self.peak_time = t;
            }
        }
        let v = (self.pt.shaft.k * y_c[THETA]).abs();
        if v > self.peak {
            self.peak = v;
            self.peak_time = t_c;
        }
    }

    pub fn outputs(&self) -> Outputs {
        let y = &self.y;
        let pt = &self.pt;
        let w1 = Powertrain::w1(y);
        Outputs {
            phi1: y[THETA] + y[crate::model::powertrain::PHI2],
            phi2: y[crate::model::powertrain::PHI2],
            w1,
            w2: y[crate::model::powertrain::W2],
            spring_torque: pt.shaft.k * y[THETA],
            shaft_torque: pt.shaft_torque(y),
            motor_torque: pt.motor_torque(y),
            brake_torque: pt.brake_torque(y),
            peak_spring_torque: self.peak,
            peak_time: self.peak_time,
            brake_held: pt.modes.brake == crate::model::powertrain::BrakeMode::Stuck,
            on_supports: pt.modes.deck == crate::model::powertrain::DeckMode::OnSupports,
        }
    }

    /// Work done so far (for benchmarks).
    pub fn stats(&self) -> Stats {
        self.stepper.stats
    }

    /// The complete state as bytes: tag, version, length, then the data.
    pub fn serialize(&self, out: &mut Vec<u8>) {
        crate::simulation::snapshot::write(self, out)
    }

    /// Restores a state written by `serialize`; refuses other parameters.
    pub fn deserialize(bytes: &[u8], expected: &Parameters) -> Result<Self, StateError> {
        crate::simulation::snapshot::read(bytes, expected)
    }
}

/// The byte form of a run: `MBPT`, format version, total length, then the
/// data as little-endian f64 words (integers and flags as exact small values).
mod snapshot {
    use super::*;
    use crate::model::drive::SlipRingBranch;
    use crate::model::powertrain::{BrakeMode, DeckMode, Modes};

    const TAG: &[u8; 4] = b"MBPT";
    pub(super) const VERSION: u32 = 1;
    const HEADER: usize = 4 + 4 + 8;

    const SWITCHES: [Switch; 9] = [
        Switch::BrakeStops,
        Switch::PulseEnds,
        Switch::PulseStarts,
        Switch::HoldExceededForward,
        Switch::HoldExceededBackward,
        Switch::LiftOff,
        Switch::Landing,
        Switch::DriveBranchUp,
        Switch::DriveBranchDown,
    ];
    const BRAKE_MODES: [BrakeMode; 4] = [BrakeMode::Released, BrakeMode::Forward, BrakeMode::Backward, BrakeMode::Stuck];

    struct Words<'a>(&'a mut Vec<u8>);
    impl Words<'_> {
        fn f(&mut self, x: f64) {
            self.0.extend_from_slice(&x.to_le_bytes());
        }
        fn b(&mut self, x: bool) {
            self.f(if x { 1.0 } else { 0.0 })
        }
        fn v(&mut self, v: &State) {
            v.iter().for_each(|&x| self.f(x))
        }
    }

    fn index_of<T: PartialEq>(all: &[T], x: &T) -> f64 {
        all.iter().position(|a| a == x).unwrap_or(0) as f64
    }

    pub(super) fn write(s: &Simulation, out: &mut Vec<u8>) {
        let start = out.len();
        out.extend_from_slice(TAG);
        out.extend_from_slice(&VERSION.to_le_bytes());
        out.extend_from_slice(&0u64.to_le_bytes());
        let mut w = Words(out);
        for (_, v) in s.params.named_values() {
            w.f(v);
        }
        w.f(s.rel_tol);
        w.f(s.t);
        w.v(&s.y);
        w.b(s.inputs.emergency_stop);
        w.f(s.inputs.drive_torque);
        w.f(s.inputs.load_torque);
        w.f(s.peak);
        w.f(s.peak_time);
        w.f(s.impact_energy);
        let m = &s.pt.modes;
        w.b(m.emergency_stop);
        w.f(index_of(&BRAKE_MODES, &m.brake));
        w.b(m.brake_clipped);
        w.b(m.deck == DeckMode::OnSupports);
        let (kind, n) = match m.drive_branch {
            SlipRingBranch::Standstill => (0.0, 0.0),
            SlipRingBranch::Sawtooth(n) => (1.0, n as f64),
            SlipRingBranch::Natural => (2.0, 0.0),
        };
        w.f(kind);
        w.f(n);
        let st = &s.stepper;
        w.f(st.t);
        w.v(&st.y);
        w.v(&st.f);
        w.f(st.h);
        w.f(st.err_old);
        w.b(st.last_rejected);
        w.f(st.stats.rhs_evals as f64);
        w.f(st.stats.accepted as f64);
        w.f(st.stats.rejected as f64);
        w.b(s.seg.is_some());
        let seg = s.seg.unwrap_or(Segment {
            dense: DenseStep { t0: 0.0, h: 0.0, r: [State::zeros(); 5] },
            end: 0.0,
            pending: None,
            candidates: [(0.0, 0.0); MAX_CANDIDATES],
            n_candidates: 0,
        });
        w.f(seg.dense.t0);
        w.f(seg.dense.h);
        for r in &seg.dense.r {
            w.v(r);
        }
        w.f(seg.end);
        w.f(seg.pending.map_or(0.0, |p| 1.0 + index_of(&SWITCHES, &p)));
        w.f(seg.n_candidates as f64);
        for (t, v) in seg.candidates {
            w.f(t);
            w.f(v);
        }
        let len = (out.len() - start) as u64;
        out[start + 8..start + 16].copy_from_slice(&len.to_le_bytes());
    }

    struct Reader<'a> {
        words: std::slice::ChunksExact<'a, u8>,
    }
    impl Reader<'_> {
        fn f(&mut self) -> Result<f64, StateError> {
            let c = self.words.next().ok_or(StateError::Corrupt { what: "data ends early" })?;
            Ok(f64::from_le_bytes(c.try_into().map_err(|_| StateError::Corrupt { what: "data ends early" })?))
        }
        fn finite(&mut self, what: &'static str) -> Result<f64, StateError> {
            let x = self.f()?;
            if x.is_finite() { Ok(x) } else { Err(StateError::Corrupt { what }) }
        }
        fn b(&mut self, what: &'static str) -> Result<bool, StateError> {
            match self.f()? {
                x if x == 0.0 => Ok(false),
                x if x == 1.0 => Ok(true),
                _ => Err(StateError::Corrupt { what }),
            }
        }
        fn count(&mut self, max: usize, what: &'static str) -> Result<usize, StateError> {
            let x = self.f()?;
            if x >= 0.0 && x <= max as f64 && x.fract() == 0.0 { Ok(x as usize) } else { Err(StateError::Corrupt { what }) }
        }
        fn v(&mut self, what: &'static str) -> Result<State, StateError> {
            let mut v = State::zeros();
            for x in v.iter_mut() {
                *x = self.finite(what)?;
            }
            Ok(v)
        }
    }

    pub(super) fn read(bytes: &[u8], expected: &Parameters) -> Result<Simulation, StateError> {
        if bytes.len() < HEADER || &bytes[..4] != TAG {
            return Err(StateError::BadTag);
        }
        let version = u32::from_le_bytes(bytes[4..8].try_into().unwrap_or_default());
        if version != VERSION {
            return Err(StateError::BadVersion { found: version, expected: VERSION });
        }
        let len = u64::from_le_bytes(bytes[8..16].try_into().unwrap_or_default());
        if len != bytes.len() as u64 {
            return Err(StateError::BadLength { found: bytes.len(), expected: len.min(usize::MAX as u64) as usize });
        }
        if (bytes.len() - HEADER) % 8 != 0 {
            return Err(StateError::Corrupt { what: "length is not a whole number of words" });
        }
        let mut r = Reader { words: bytes[HEADER..].chunks_exact(8) };
        for (name, value) in expected.named_values() {
            if r.f()?.to_bits() != value.to_bits() {
                return Err(StateError::ParameterMismatch { name });
            }
        }
        let rel = r.finite("tolerance")?;
        if !(rel > 0.0) {
            return Err(StateError::Corrupt { what: "tolerance" });
        }
        let t = r.finite("time")?;
        let y = r.v("state")?;
        let inputs = Inputs {
            emergency_stop: r.b("emergencyStop")?,
            drive_torque: r.finite("driveTorque")?,
            load_torque: r.finite("loadTorque")?,
        };
        let mut sim = Simulation::new(*expected, t, Some(rel), inputs)
            .map_err(|_| StateError::Corrupt { what: "parameters are invalid" })?;
        sim.queued = [None; SETTLE_LIMIT + 1];
        sim.y = y;
        sim.peak = r.finite("peakSpringTorque")?;
        sim.peak_time = r.finite("peakTime")?;
        sim.impact_energy = r.finite("impact energy")?;
        let emergency_stop = r.b("emergency stop latch")?;
        let brake = BRAKE_MODES[r.count(3, "brake mode")?];
        let brake_clipped = r.b("brake clipping")?;
        let deck = if r.b("deck mode")? { DeckMode::OnSupports } else { DeckMode::Free };
        let kind = r.count(2, "drive branch")?;
        let n = r.finite("drive branch")?;
        if n.fract() != 0.0 || n.abs() > 1e6 {
            return Err(StateError::Corrupt { what: "drive branch" });
        }
        let drive_branch = match kind {
            0 => SlipRingBranch::Standstill,
            1 => SlipRingBranch::Sawtooth(n as i32),
            _ => SlipRingBranch::Natural,
        };
        if deck == DeckMode::OnSupports && !sim.pt.has_supports {
            return Err(StateError::Corrupt { what: "deck on supports that this load case does not have" });
        }
        if (brake != BrakeMode::Released) != emergency_stop {
            return Err(StateError::Corrupt { what: "brake applied without an emergency stop, or the reverse" });
        }
        sim.pt.modes = Modes { emergency_stop, brake, brake_clipped, deck, drive_branch };
        let st = &mut sim.stepper;
        st.t = r.finite("stepper time")?;
        st.y = r.v("stepper state")?;
        st.f = r.v("stepper derivative")?;
        st.h = r.finite("step size")?;
        st.err_old = r.finite("error memory")?;
        st.last_rejected = r.b("rejection flag")?;
        st.stats.rhs_evals = r.count(usize::MAX, "statistics")? as u64;
        st.stats.accepted = r.count(usize::MAX, "statistics")? as u64;
        st.stats.rejected = r.count(usize::MAX, "statistics")? as u64;
        if !(st.h > 0.0) || st.t < t {
            return Err(StateError::Corrupt { what: "stepper ahead of nothing" });
        }
        let has_seg = r.b("step flag")?;
        let mut dense = DenseStep { t0: r.finite("step start")?, h: r.finite("step size")?, r: [State::zeros(); 5] };
        for v in dense.r.iter_mut() {
            *v = r.v("dense output")?;
        }
        let end = r.finite("step end")?;
        let pending = match r.count(SWITCHES.len(), "pending event")? {
            0 => None,
            i => Some(SWITCHES[i - 1]),
        };
        let n_candidates = r.count(MAX_CANDIDATES, "extrema count")?;
        let mut candidates = [(0.0, 0.0); MAX_CANDIDATES];
        for c in candidates.iter_mut() {
            *c = (r.finite("extremum")?, r.finite("extremum")?);
        }
        if r.words.next().is_some() {
            return Err(StateError::Corrupt { what: "trailing data" });
        }
        if has_seg {
            if !(dense.h > 0.0 && dense.t0 <= t && t <= end && end <= dense.t1()) {
                return Err(StateError::Corrupt { what: "step under way does not cover the time" });
            }
            sim.seg = Some(Segment { dense, end, pending, candidates, n_candidates });
        } else {
            sim.seg = None;
        }
        Ok(sim)
    }
}
