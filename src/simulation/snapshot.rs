//! The byte form of a run: `MBPT`, format version, total length, then the
//! data as little-endian f64 words (integers and flags as exact small values).
//! Reading checks every field and the consistency of modes and state, so a
//! corrupt or foreign snapshot is refused, never integrated. The header, the
//! words and the encodings of parameters, inputs and modes are shared with
//! the Model Exchange run's byte form (`exchange_snapshot`).

use super::cycles::CYCLE_FROM_SWINGS;
use super::engine::{Integration, Segment, MAX_CANDIDATES};
use super::overload::{self, Crossings, Logged};
use super::queue::EventQueue;
use super::types::{BrakeOnset, CycleKind, Overload};
use super::{Event, Inputs, Simulation};
use crate::model::drive::SlipRingBranch;
use crate::model::params::Parameters;
use crate::model::powertrain::{BranchChange, BrakeMode, DeckMode, Loads, Modes, Powertrain, State, Switch, N, PHI2, THETA, W2};
use crate::solver::{DenseOutput, ExplicitPair, Persist, Stepper, Switching, WordSink, WordSource};
use std::fmt;

const TAG: &[u8; 4] = b"MBPT";
/// 2: the method in use (explicit pair or RODAS4) and the stiffness watch.
/// 3: the length of run it was set up for (it sizes the local error target).
/// 4: the magnitudes the run has reached (they set the error weights).
/// 5: how often the brake has held (stick-slip cycles tighten the target).
/// 6: the deck's landings and the twist's swings (bouncing and a
///    self-excited swing tighten it too).
/// 7: the motor overloads logged, and where the step under way crosses.
/// 8: how the brake took J1 at a queued emergency stop (event codes 0, 10, 11).
pub(super) const VERSION: u32 = 8;
const HEADER: usize = 4 + 4 + 8;

const SWITCHES: [Switch; 11] = [
    Switch::BrakeStops,
    Switch::PulseEnds,
    Switch::PulseStarts,
    Switch::HoldExceededForward,
    Switch::HoldExceededBackward,
    Switch::LiftOff,
    Switch::Landing,
    Switch::DriveBranchUp,
    Switch::DriveBranchDown,
    Switch::PulseStartsRising,
    Switch::PulseStartsFalling,
];
const BRAKE_MODES: [BrakeMode; 4] = [BrakeMode::Released, BrakeMode::Forward, BrakeMode::Backward, BrakeMode::Stuck];
const BRANCH_CHANGES: [BranchChange; 4] =
    [BranchChange::Natural, BranchChange::NextStep, BranchChange::PreviousStep, BranchChange::Standstill];

// The codes written: exhaustive matches, so that a new variant does not compile
// until it has a code (never written as another one); reading looks the code
// up in the lists above and refuses any other.
fn switch_code(s: Switch) -> f64 {
    match s {
        Switch::BrakeStops => 0.0,
        Switch::PulseEnds => 1.0,
        Switch::PulseStarts => 2.0,
        Switch::HoldExceededForward => 3.0,
        Switch::HoldExceededBackward => 4.0,
        Switch::LiftOff => 5.0,
        Switch::Landing => 6.0,
        Switch::DriveBranchUp => 7.0,
        Switch::DriveBranchDown => 8.0,
        Switch::PulseStartsRising => 9.0,
        Switch::PulseStartsFalling => 10.0,
    }
}
/// An optional switch as one word: 0 for none, else 1 + its code.
pub(super) fn write_optional_switch(w: &mut WordWriter, s: Option<Switch>) {
    w.f(s.map_or(0.0, |p| 1.0 + switch_code(p)));
}
/// The switch that [`write_optional_switch`] wrote.
pub(super) fn read_optional_switch(r: &mut WordReader, what: &'static str) -> Result<Option<Switch>, StateError> {
    Ok(match r.count(SWITCHES.len() as f64, what)? {
        0 => None,
        i => Some(SWITCHES[i as usize - 1]),
    })
}
fn brake_code(m: BrakeMode) -> f64 {
    match m {
        BrakeMode::Released => 0.0,
        BrakeMode::Forward => 1.0,
        BrakeMode::Backward => 2.0,
        BrakeMode::Stuck => 3.0,
    }
}
fn branch_change_code(c: BranchChange) -> f64 {
    match c {
        BranchChange::Natural => 0.0,
        BranchChange::NextStep => 1.0,
        BranchChange::PreviousStep => 2.0,
        BranchChange::Standstill => 3.0,
    }
}

pub(super) struct WordWriter<'a>(&'a mut Vec<u8>);
impl WordWriter<'_> {
    pub(super) fn f(&mut self, x: f64) {
        self.0.extend_from_slice(&x.to_le_bytes());
    }
    pub(super) fn b(&mut self, x: bool) {
        self.f(if x { 1.0 } else { 0.0 })
    }
    fn v(&mut self, v: &State) {
        v.iter().for_each(|&x| self.f(x))
    }
}

pub(super) struct WordReader<'a> {
    words: std::slice::ChunksExact<'a, u8>,
}
impl WordReader<'_> {
    /// All words read: anything left over is corrupt.
    pub(super) fn finish(mut self) -> Result<(), StateError> {
        if self.words.next().is_some() { Err(StateError::Corrupt { what: "trailing data" }) } else { Ok(()) }
    }
    pub(super) fn f(&mut self) -> Result<f64, StateError> {
        let c = self.words.next().ok_or(StateError::Corrupt { what: "data ends early" })?;
        let mut b = [0u8; 8];
        b.copy_from_slice(c);
        Ok(f64::from_le_bytes(b))
    }
    pub(super) fn finite(&mut self, what: &'static str) -> Result<f64, StateError> {
        let x = self.f()?;
        if x.is_finite() { Ok(x) } else { Err(StateError::Corrupt { what }) }
    }
    pub(super) fn b(&mut self, what: &'static str) -> Result<bool, StateError> {
        let x = self.f()?;
        if x == 0.0 {
            Ok(false)
        } else if x == 1.0 {
            Ok(true)
        } else {
            Err(StateError::Corrupt { what })
        }
    }
    /// A finite value >= 0.
    pub(super) fn magnitude(&mut self, what: &'static str) -> Result<f64, StateError> {
        match self.finite(what)? {
            m if m >= 0.0 => Ok(m),
            _ => Err(StateError::Corrupt { what }),
        }
    }
    pub(super) fn count(&mut self, max: f64, what: &'static str) -> Result<u64, StateError> {
        let x = self.f()?;
        if x >= 0.0 && x <= max && x.fract() == 0.0 { Ok(x as u64) } else { Err(StateError::Corrupt { what }) }
    }
    fn v(&mut self, what: &'static str) -> Result<State, StateError> {
        let mut v = State::zeros();
        for x in v.iter_mut() {
            *x = self.finite(what)?;
        }
        Ok(v)
    }
}

/// The steppers write and read their own words (`solver::Persist`).
impl WordSink for WordWriter<'_> {
    fn put(&mut self, x: f64) {
        self.f(x)
    }
}
impl WordSource for WordReader<'_> {
    fn next(&mut self) -> Result<f64, &'static str> {
        self.f().map_err(|_| "data ends early")
    }
}

fn corrupt(what: &'static str) -> StateError {
    StateError::Corrupt { what }
}

/// The run's stepper: an explicit pair that may hand over to RODAS4.
type Switched<E> = Switching<E, N>;

pub(super) fn size<E: ExplicitPair<N>>(run: &Integration<Switched<E>>) -> usize
where
    E::Dense: Persist + Default,
{
    let mut v = Vec::new();
    write(run, &mut v);
    v.len()
}

/// Starts a state of the kind `tag` in format `version`: the header, its
/// length patched by [`end_state`] once the words are written.
pub(super) fn begin_state<'a>(out: &'a mut Vec<u8>, tag: &[u8; 4], version: u32) -> (usize, WordWriter<'a>) {
    let start = out.len();
    out.extend_from_slice(tag);
    out.extend_from_slice(&version.to_le_bytes());
    out.extend_from_slice(&0u64.to_le_bytes());
    (start, WordWriter(out))
}

/// Patches the total length of the state that [`begin_state`] started at `start`.
pub(super) fn end_state(out: &mut [u8], start: usize) {
    let len = (out.len() - start) as u64;
    out[start + 8..start + 16].copy_from_slice(&len.to_le_bytes());
}

pub(super) fn write<E: ExplicitPair<N>>(s: &Integration<Switched<E>>, out: &mut Vec<u8>)
where
    E::Dense: Persist + Default,
{
    let (start, mut w) = begin_state(out, TAG, VERSION);
    for (_, v) in s.params.named_values() {
        w.f(v);
    }
    w.f(s.rel_tol);
    w.b(s.run_length.is_some());
    w.f(s.run_length.unwrap_or(0.0));
    w.f(f64::from(E::ORDER));
    w.f(s.reached.twist);
    w.f(s.reached.deck_angle);
    w.f(s.reached.speed);
    for v in s.cycles.recorded() {
        w.f(v);
    }
    w.f(f64::from(s.overloads_logged.bits()));
    w.f(s.t);
    w.v(&s.y);
    write_inputs(&mut w, &s.inputs);
    w.f(s.peak);
    w.f(s.peak_time);
    w.f(s.impact_energy);
    write_modes(&mut w, &s.pt.modes);
    s.stepper.save(&mut w);
    w.b(s.seg_live);
    if s.seg_live {
        let seg = &s.seg;
        seg.dense.save(&mut w);
        w.f(seg.end);
        write_optional_switch(&mut w, seg.pending);
        w.f(seg.n_candidates as f64);
        // The extrema found; the rest of the array (an earlier step's) as zeros.
        for (i, (t, v)) in seg.candidates.into_iter().enumerate() {
            let (t, v) = if i < seg.n_candidates { (t, v) } else { (0.0, 0.0) };
            w.f(t);
            w.f(v);
        }
        for t in seg.overloads.at {
            w.f(t);
        }
    }
    // Events located but not yet reported (an input change just before the
    // snapshot): part of the state, or a restore would never log them.
    w.f(s.queued.iter().count() as f64);
    for e in s.queued.iter() {
        let (kind, t, value) = encode_event(e);
        w.f(kind);
        w.f(t);
        w.f(value);
    }
    end_state(out, start);
}

/// The inputs, three words.
pub(super) fn write_inputs(w: &mut WordWriter, inputs: &Inputs) {
    w.b(inputs.emergency_stop);
    w.f(inputs.drive_torque);
    w.f(inputs.load_torque);
}

/// The inputs that [`write_inputs`] wrote.
pub(super) fn read_inputs(r: &mut WordReader) -> Result<Inputs, StateError> {
    Ok(Inputs { emergency_stop: r.b("emergencyStop")?, drive_torque: r.finite("driveTorque")?, load_torque: r.finite("loadTorque")? })
}

/// The modes, six words.
pub(super) fn write_modes(w: &mut WordWriter, m: &Modes) {
    w.b(m.emergency_stop);
    w.f(brake_code(m.brake));
    w.b(m.brake_clipped);
    w.b(m.deck == DeckMode::OnSupports);
    let (kind, n) = match m.drive_branch {
        SlipRingBranch::Standstill => (0.0, 0.0),
        SlipRingBranch::Sawtooth(n) => (1.0, n as f64),
        SlipRingBranch::Natural => (2.0, 0.0),
    };
    w.f(kind);
    w.f(n);
}

/// The modes that [`write_modes`] wrote, checked against each other and
/// against what `pt`'s parameters allow; the state is checked by the caller.
pub(super) fn read_modes(r: &mut WordReader, pt: &Powertrain) -> Result<Modes, StateError> {
    let emergency_stop = r.b("emergency stop latch")?;
    let brake = BRAKE_MODES[r.count(3.0, "brake mode")? as usize];
    let brake_clipped = r.b("brake clipping")?;
    let deck = if r.b("deck mode")? { DeckMode::OnSupports } else { DeckMode::Free };
    let kind = r.count(2.0, "drive branch")?;
    let n = r.finite("drive branch")?;
    if n.fract() != 0.0 || n < 0.0 || n > pt.drive.ring.last_tooth() as f64 {
        return Err(StateError::Corrupt { what: "drive branch" });
    }
    let drive_branch = match kind {
        0 => SlipRingBranch::Standstill,
        1 => SlipRingBranch::Sawtooth(n as i32),
        _ => SlipRingBranch::Natural,
    };
    if deck == DeckMode::OnSupports && !pt.has_supports {
        return Err(StateError::Corrupt { what: "deck on supports that this load case does not have" });
    }
    if (brake != BrakeMode::Released) != emergency_stop {
        return Err(StateError::Corrupt { what: "brake applied without an emergency stop, or the reverse" });
    }
    let sliding = brake.slides();
    if brake_clipped && !(sliding && pt.brake.law == crate::BrakeLaw::Smoothed) {
        return Err(StateError::Corrupt { what: "brake clipping without a sliding smoothed brake" });
    }
    Ok(Modes { emergency_stop, brake, brake_clipped, deck, drive_branch })
}

fn encode_event(e: &Event) -> (f64, f64, f64) {
    match *e {
        Event::EmergencyStop { t, onset: BrakeOnset::Slides } => (0.0, t, 0.0),
        Event::EmergencyStop { t, onset: BrakeOnset::Holds } => (0.0, t, 1.0),
        // The pulse's upper edge, > 0 (a pulse without a window is NoTorque).
        Event::EmergencyStop { t, onset: BrakeOnset::Idle { edge } } => (10.0, t, edge),
        Event::EmergencyStop { t, onset: BrakeOnset::NoTorque } => (11.0, t, 0.0),
        Event::BrakeHeld { t, holding_torque } => (1.0, t, holding_torque),
        Event::BrakeSlips { t, forward } => (2.0, t, if forward { 1.0 } else { 0.0 }),
        Event::LiftOff { t } => (3.0, t, 0.0),
        Event::Landing { t } => (4.0, t, 0.0),
        Event::DriveBranch { t, what } => (5.0, t, branch_change_code(what)),
        Event::Cycles { t, kind: CycleKind::StickSlip } => (6.0, t, 0.0),
        Event::Cycles { t, kind: CycleKind::SelfExcited } => (6.0, t, 1.0),
        Event::Cycles { t, kind: CycleKind::Bouncing } => (6.0, t, 2.0),
        // Queued when committed and reported by the same `advance`; kept in
        // the queue only by a run that stopped with an error.
        Event::MotorOverload { t, how, w1 } => (7.0 + overload::index(how) as f64, t, w1),
    }
}

fn decode_event(r: &mut WordReader) -> Result<Event, StateError> {
    let kind = r.count(11.0, "queued event")?;
    let t = r.finite("queued event time")?;
    let value = r.finite("queued event value")?;
    let flag = || if value == 1.0 { Ok(true) } else if value == 0.0 { Ok(false) } else { Err(StateError::Corrupt { what: "queued event" }) };
    Ok(match kind {
        0 => Event::EmergencyStop { t, onset: if flag()? { BrakeOnset::Holds } else { BrakeOnset::Slides } },
        10 if value > 0.0 => Event::EmergencyStop { t, onset: BrakeOnset::Idle { edge: value } },
        11 if value == 0.0 => Event::EmergencyStop { t, onset: BrakeOnset::NoTorque },
        10 | 11 => return Err(StateError::Corrupt { what: "queued event" }),
        1 => Event::BrakeHeld { t, holding_torque: value },
        2 => Event::BrakeSlips { t, forward: flag()? },
        3 => Event::LiftOff { t },
        4 => Event::Landing { t },
        // Codes 7, 8, 9 in the order of `overload::index`.
        7..=9 => Event::MotorOverload { t, how: Overload::ALL[kind as usize - 7], w1: value },
        6 => Event::Cycles {
            t,
            kind: match value {
                0.0 => CycleKind::StickSlip,
                1.0 => CycleKind::SelfExcited,
                2.0 => CycleKind::Bouncing,
                _ => return Err(StateError::Corrupt { what: "queued event" }),
            },
        },
        _ => {
            let i = value as usize;
            if value.fract() != 0.0 || !(0.0..BRANCH_CHANGES.len() as f64).contains(&value) {
                return Err(StateError::Corrupt { what: "queued event" });
            }
            Event::DriveBranch { t, what: BRANCH_CHANGES[i] }
        }
    })
}

/// Checks the header and the parameters; returns the recorded tolerance,
/// which decides the pair the run is restored into, and the run's length,
/// which with it decides the local error target.
pub(super) fn peek_setup(bytes: &[u8], expected: &Parameters) -> Result<(f64, Option<f64>), StateError> {
    let mut r = header(bytes)?;
    read_parameters(&mut r, expected)?;
    let rel = r.finite("tolerance")?;
    if !(Simulation::TOLERANCE_RANGE.0..=Simulation::TOLERANCE_RANGE.1).contains(&rel) {
        return Err(StateError::Corrupt { what: "tolerance" });
    }
    let declared = r.b("run length flag")?;
    let length = r.finite("run length")?;
    if length < 0.0 || (!declared && length != 0.0) {
        return Err(StateError::Corrupt { what: "run length" });
    }
    Ok((rel, declared.then_some(length)))
}

/// The parameters, one word each in `named_values` order, which must be
/// `expected`'s to the bit: a state of another set is no continuation.
pub(super) fn read_parameters(r: &mut WordReader, expected: &Parameters) -> Result<(), StateError> {
    for (name, value) in expected.named_values() {
        if r.f()?.to_bits() != value.to_bits() {
            return Err(StateError::ParameterMismatch { name });
        }
    }
    Ok(())
}

fn header(bytes: &[u8]) -> Result<WordReader<'_>, StateError> {
    header_of(bytes, TAG, VERSION)
}

/// The words of a state of the kind `tag` in format `version`, after its header.
pub(super) fn header_of<'a>(bytes: &'a [u8], tag: &[u8; 4], expected_version: u32) -> Result<WordReader<'a>, StateError> {
    if bytes.len() < HEADER || &bytes[..4] != tag {
        return Err(StateError::BadTag);
    }
    let word = |i: usize| {
        let mut b = [0u8; 8];
        b.copy_from_slice(&bytes[i..i + 8]);
        u64::from_le_bytes(b)
    };
    let version = (word(4) & 0xffff_ffff) as u32;
    if version != expected_version {
        return Err(StateError::BadVersion { found: version, expected: expected_version });
    }
    let len = word(8);
    if len != bytes.len() as u64 {
        return Err(StateError::BadLength { found: bytes.len(), expected: len.min(usize::MAX as u64) as usize });
    }
    if !(bytes.len() - HEADER).is_multiple_of(8) {
        return Err(StateError::Corrupt { what: "length is not a whole number of words" });
    }
    Ok(WordReader { words: bytes[HEADER..].chunks_exact(8) })
}

/// Fills a freshly constructed run (same parameters and tolerance) from the bytes.
pub(super) fn read<E: ExplicitPair<N>>(bytes: &[u8], run: &mut Integration<Switched<E>>) -> Result<(), StateError>
where
    E::Dense: Persist + Default,
{
    let mut r = header(bytes)?;
    for _ in run.params.named_values() {
        r.f()?;
    }
    r.f()?; // tolerance and run length, read by peek_setup
    r.f()?;
    r.f()?;
    if r.f()? != f64::from(E::ORDER) {
        return Err(StateError::Corrupt { what: "Runge-Kutta pair does not match the tolerance" });
    }
    let reached = run.reached.with(r.magnitude("reached twist")?, r.magnitude("reached deck angle")?, r.magnitude("reached speed")?);
    let cycles = run.cycles.with([
        r.count(f64::from(u32::MAX), "brake holds")? as f64,
        r.count(f64::from(u32::MAX), "landings")? as f64,
        r.count(f64::from(u32::MAX), "twist extrema")? as f64,
        r.finite("last twist extremum")?,
        r.magnitude("last twist swing")?,
        r.count(f64::from(CYCLE_FROM_SWINGS), "lasting swings")? as f64,
        r.finite("twist rate")?,
    ]);
    let overloads_logged = Logged::from_bits(r.count(f64::from(Logged::ALL), "motor overloads logged")? as u8)
        .ok_or(StateError::Corrupt { what: "motor overloads logged" })?;
    let t = r.finite("time")?;
    let y = r.v("state")?;
    let inputs = read_inputs(&mut r)?;
    let peak = r.finite("peakSpringTorque")?;
    let peak_time = r.finite("peakTime")?;
    let impact_energy = r.finite("impact energy")?;
    let modes = read_modes(&mut r, &run.pt)?;
    // The weights the run stepped with: they follow the magnitudes reached,
    // and the target the holds so far set.
    let tol = reached.tolerance(&run.scale, run.local_target_for(&cycles, run.tol));
    let mut stepper = run.stepper;
    stepper.set_tolerance(tol);
    stepper.restore(&mut r).map_err(corrupt)?;
    if stepper.t() < t {
        return Err(StateError::Corrupt { what: "stepper behind the communication time" });
    }
    let seg = if r.b("step flag")? {
        let mut dense = crate::solver::SwitchingDense::Explicit(E::Dense::default());
        dense.restore(&mut r).map_err(corrupt)?;
        let end = r.finite("step end")?;
        let pending = read_optional_switch(&mut r, "pending event")?;
        let n_candidates = r.count(MAX_CANDIDATES as f64, "extrema count")? as usize;
        let mut candidates = [(0.0, 0.0); MAX_CANDIDATES];
        for c in candidates.iter_mut() {
            *c = (r.finite("extremum")?, r.finite("extremum")?);
        }
        let mut at = [0.0; 3];
        for a in at.iter_mut() {
            *a = r.f()?;
        }
        if !(dense.t1() > dense.t0() && dense.t0() <= t && t <= end && end <= dense.t1()) {
            return Err(StateError::Corrupt { what: "step under way does not cover the time" });
        }
        let drives = Powertrain { modes, ..run.pt }.motor_drives();
        if !Crossings::could_be(at, overloads_logged, drives, t, end) {
            return Err(StateError::Corrupt { what: "motor overload the step under way cannot hold" });
        }
        Some(Segment { dense, end, pending, candidates, n_candidates, overloads: Crossings::of(at) })
    } else {
        if stepper.t() != t {
            return Err(StateError::Corrupt { what: "stepper ahead with no step under way" });
        }
        None
    };
    // Three words per event: a count beyond what is left is corrupt (and
    // bounds the loop for any input).
    let n_queued = r.count(r.words.len() as f64 / 3.0, "queued events")?;
    let mut queued = EventQueue::default();
    for _ in 0..n_queued {
        queued.push(decode_event(&mut r)?);
    }
    r.finish()?;
    check_consistency(run, &modes, t, &y, peak, peak_time, &stepper, seg.as_ref())?;
    // Everything read and checked: only now touch the run.
    run.t = t;
    run.y = y;
    run.inputs = inputs;
    run.pt.loads = Loads { drive_torque: inputs.drive_torque, load_torque: inputs.load_torque };
    run.pt.modes = modes;
    run.peak = peak;
    run.peak_time = peak_time;
    run.impact_energy = impact_energy;
    run.reached = reached;
    run.cycles = cycles;
    run.overloads_logged = overloads_logged;
    run.tol = tol;
    run.stepper = stepper;
    run.seg_live = seg.is_some();
    if let Some(seg) = seg {
        run.seg = seg;
    }
    run.queued = queued;
    Ok(())
}

/// The modes must be those the state is in, and the step under way must
/// belong to this time and this stepper: a state that passes the format
/// checks but not these would integrate the wrong equations.
#[allow(clippy::too_many_arguments)]
fn check_consistency<S: Stepper<N>>(
    run: &Integration<S>,
    modes: &Modes,
    t: f64,
    y: &State,
    peak: f64,
    peak_time: f64,
    stepper: &S,
    seg: Option<&Segment<S::Dense>>,
) -> Result<(), StateError> {
    let bad = |what| Err(StateError::Corrupt { what });
    let mut pt = run.pt;
    pt.modes = *modes;
    let w1 = Powertrain::w1(y);
    if modes.brake == BrakeMode::Stuck && w1 != 0.0 {
        return bad("brake held while J1 turns");
    }
    if modes.brake == BrakeMode::Forward && w1 < 0.0 || modes.brake == BrakeMode::Backward && w1 > 0.0 {
        return bad("brake sliding against the direction of J1");
    }
    if modes.deck == DeckMode::OnSupports && (y[W2] != 0.0 || y[PHI2] != 0.0) {
        return bad("deck on its supports while it moves");
    }
    // Every switching function of the restored modes must hold (to rounding).
    for sw in pt.switches().iter() {
        let g = pt.switch_value(sw, y);
        let scale = 1.0 + pt.switch_value(sw, &State::zeros()).abs();
        if !(g >= -1e-6 * scale) {
            return bad("modes do not match the state (a switching function is violated)");
        }
    }
    if !(peak >= 0.0 && peak_time <= t && peak >= (pt.shaft.k * y[THETA]).abs() * (1.0 - 1e-12)) {
        return bad("peak");
    }
    match seg {
        None if stepper.t() != t || stepper.y() != *y => bad("stepper not at the communication point"),
        None => Ok(()),
        Some(seg) => {
            let (t0, t1) = (seg.dense.t0(), seg.dense.t1());
            if (t1 - stepper.t()).abs() > 4.0 * f64::EPSILON * t1.abs().max(1.0) {
                return bad("step under way does not end where the stepper is");
            }
            if seg.pending.is_some_and(|p| !pt.switches().iter().any(|s| s == p.of_mode())) {
                return bad("pending event that the modes do not watch");
            }
            if seg.candidates[..seg.n_candidates].iter().any(|&(tc, v)| !(tc >= t0 && tc <= seg.end && v >= 0.0)) {
                return bad("twist extremum outside the step");
            }
            Ok(())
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_code_is_its_place_in_the_list_read_back() {
        for (i, &s) in SWITCHES.iter().enumerate() {
            assert_eq!(switch_code(s), i as f64);
        }
        for (i, &m) in BRAKE_MODES.iter().enumerate() {
            assert_eq!(brake_code(m), i as f64);
        }
        for (i, &c) in BRANCH_CHANGES.iter().enumerate() {
            assert_eq!(branch_change_code(c), i as f64);
        }
    }

    /// Every kind of event reads back as itself; a flag that is not 0 or 1
    /// is refused.
    #[test]
    fn every_event_reads_back_as_itself() {
        let events = [
            Event::EmergencyStop { t: 0.5, onset: BrakeOnset::Slides },
            Event::EmergencyStop { t: 0.5, onset: BrakeOnset::Holds },
            Event::EmergencyStop { t: 0.5, onset: BrakeOnset::Idle { edge: 102.09 } },
            Event::EmergencyStop { t: 0.5, onset: BrakeOnset::NoTorque },
            Event::BrakeHeld { t: 1.0, holding_torque: -3.0 },
            Event::BrakeSlips { t: 1.5, forward: true },
            Event::LiftOff { t: 2.0 },
            Event::Landing { t: 2.5 },
            Event::DriveBranch { t: 3.0, what: BranchChange::NextStep },
            Event::Cycles { t: 3.5, kind: CycleKind::StickSlip },
            Event::Cycles { t: 4.0, kind: CycleKind::SelfExcited },
            Event::Cycles { t: 4.5, kind: CycleKind::Bouncing },
            Event::MotorOverload { t: 5.0, how: Overload::PullsOut, w1: 63.15 },
            Event::MotorOverload { t: 5.5, how: Overload::Overhauled, w1: -147.4 },
            Event::MotorOverload { t: 6.0, how: Overload::DrivenBackwards, w1: 0.0 },
        ];
        let read = |words: [f64; 3]| {
            let bytes: Vec<u8> = words.iter().flat_map(|w| w.to_le_bytes()).collect();
            decode_event(&mut WordReader { words: bytes.chunks_exact(8) })
        };
        for e in events {
            let (kind, t, value) = encode_event(&e);
            assert_eq!(read([kind, t, value]).unwrap(), e);
        }
        assert!(read([6.0, 1.0, 0.5]).is_err(), "half a cycle kind");
        assert!(read([0.0, 1.0, 0.5]).is_err(), "half a hold");
        assert!(read([10.0, 1.0, 0.0]).is_err(), "an idle brake's edge at 0");
        assert!(read([10.0, 1.0, -1.0]).is_err(), "a negative edge");
        assert!(read([11.0, 1.0, 1.0]).is_err(), "a pulse without a window has no value");
        assert!(read([12.0, 1.0, 0.0]).is_err(), "no event kind 12");
    }
}
