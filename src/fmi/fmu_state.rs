//! FMU states: the boxed snapshots behind the faces' FMU state pointers and
//! their byte format (fmi2SerializeFMUstate, fmi3SerializeFMUState), and
//! which states an instance accepts.
//!
//! The byte format wraps `Simulation::serialize` (Co-Simulation) or
//! `Exchange::serialize` (Model Exchange), each with its own tag, version and
//! length, each refusing other parameters, with the FMI-side state the run
//! does not know: the state-machine state, the parameters and inputs as set
//! through FMI (a state may be taken before any run exists), the experiment
//! set-up, the time and the terminated flag.
//!
//! Layout, little-endian:
//!
//! | bytes | content |
//! |---|---|
//! | 8 | magic `MBPTfmu2` (FMI 2.0) or `MBPTfmu3` (FMI 3.0) |
//! | 4 | format version |
//! | 8 | total length, checksum included |
//! | 2 + n | GUID (FMI 2.0) or instantiationToken (FMI 3.0) |
//! | 1 | state-machine state |
//! | per parameter and input, in model-description order: 4 + 1 + 8 | value reference, type tag, value |
//! | 1 + 8, 8, 1 + 8 | tolerance (flag, value), start time, stop time (flag, value) |
//! | 8 | time |
//! | 1 | terminated |
//! | 1 (+ 8 + n) | Co-Simulation run present (its length and bytes) |
//! | 1 (+ 8 + n) | Model Exchange run present (its length and bytes) |
//! | 8 | FNV-1a 64 checksum of everything before |
//!
//! Decoding trusts nothing: every length, tag, enumeration index, Boolean
//! and number is checked, and any failure is an error, never a panic.

use crate::num::Num;
use super::description::{GUID, INSTANTIATION_TOKEN};
use super::instance::{Experiment, Instance, Session, TIME_TOLERANCE};
use super::state_machine::Phase;
use super::value::{Kind, Value};
use super::variables::{read_settable, settable, write, Calculated};
use super::Standard;
use crate::model::params::Parameters;
use crate::simulation::{Exchange, Inputs, Simulation};

/// The magic and the identity of the FMU a state belongs to: a state of the
/// FMI 2.0 FMU is foreign to the FMI 3.0 one and the reverse.
fn identity(standard: Standard) -> ([u8; 8], &'static [u8]) {
    match standard {
        Standard::Fmi2 => (*b"MBPTfmu2", GUID.to_bytes()),
        Standard::Fmi3 => (*b"MBPTfmu3", INSTANTIATION_TOKEN.to_bytes()),
    }
}

/// 2: the Model Exchange run.
const VERSION: u32 = 2;
const TAG_REAL: u8 = 1;
const TAG_INTEGER: u8 = 2;
const TAG_BOOLEAN: u8 = 3;

/// What an `fmi2FMUstate` points to. `repr(C)` keeps `magic` first, where
/// `api.rs` checks it before trusting the rest.
#[repr(C)]
pub(crate) struct StateBox {
    magic: u64,
    pub(crate) run: Session,
}

const BOX_MAGIC: u64 = u64::from_le_bytes(*b"MBPTstat");

impl StateBox {
    pub(crate) fn new(run: Session) -> StateBox {
        StateBox { magic: BOX_MAGIC, run }
    }
    pub(crate) fn has_valid_magic(&self) -> bool {
        self.magic == BOX_MAGIC
    }
    /// Makes a freed state recognisable for as long as its memory is not reused.
    pub(crate) fn clear_magic(&mut self) {
        self.magic = 0;
    }
}

fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

pub(crate) fn serialize(run: &Session, standard: Standard) -> Vec<u8> {
    let (magic, id) = identity(standard);
    let mut out = Vec::with_capacity(512);
    out.extend_from_slice(&magic);
    out.extend_from_slice(&VERSION.to_le_bytes());
    out.extend_from_slice(&0u64.to_le_bytes()); // length, patched below
    out.extend_from_slice(&(id.len() as u16).to_le_bytes());
    out.extend_from_slice(id);
    out.push(run.state.code());
    for info in settable() {
        out.extend_from_slice(&info.vr.to_le_bytes());
        let (tag, word) = match read_settable(info, &run.params, &run.inputs) {
            Some(Value::Real(x)) => (TAG_REAL, x.to_le_bytes()),
            Some(Value::Integer(i)) => (TAG_INTEGER, i.to_le_bytes()),
            Some(Value::Boolean(b)) => (TAG_BOOLEAN, u64::from(b).to_le_bytes()),
            // `settable` lists parameters and inputs only, which always read.
            None => (0, [0; 8]),
        };
        out.push(tag);
        out.extend_from_slice(&word);
    }
    let e = &run.experiment;
    out.push(u8::from(e.tolerance.is_some()));
    out.extend_from_slice(&e.tolerance.unwrap_or(0.0).to_le_bytes());
    out.extend_from_slice(&e.start_time.to_le_bytes());
    out.push(u8::from(e.stop_time.is_some()));
    out.extend_from_slice(&e.stop_time.unwrap_or(0.0).to_le_bytes());
    out.extend_from_slice(&run.time.to_le_bytes());
    out.push(u8::from(run.terminated));
    put_run(&mut out, run.sim.as_ref().map(|sim| bytes_of(|b| sim.serialize(b))));
    put_run(&mut out, run.exchange.as_ref().map(|ex| bytes_of(|b| ex.serialize(b))));
    let total = (out.len() + 8) as u64;
    out[12..20].copy_from_slice(&total.to_le_bytes());
    let sum = fnv1a(&out);
    out.extend_from_slice(&sum.to_le_bytes());
    out
}

fn bytes_of(write: impl FnOnce(&mut Vec<u8>)) -> Vec<u8> {
    let mut bytes = Vec::new();
    write(&mut bytes);
    bytes
}

/// A run's bytes behind a presence flag and their length.
fn put_run(out: &mut Vec<u8>, bytes: Option<Vec<u8>>) {
    match bytes {
        None => out.push(0),
        Some(bytes) => {
            out.push(1);
            out.extend_from_slice(&(bytes.len() as u64).to_le_bytes());
            out.extend_from_slice(&bytes);
        }
    }
}

struct ByteReader<'a> {
    bytes: &'a [u8],
    pos: usize,
}

impl<'a> ByteReader<'a> {
    fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8], String> {
        let end = self.pos.checked_add(n).filter(|&e| e <= self.bytes.len()).ok_or_else(|| format!("truncated at {what}"))?;
        let s = &self.bytes[self.pos..end];
        self.pos = end;
        Ok(s)
    }
    fn array<const N: usize>(&mut self, what: &str) -> Result<[u8; N], String> {
        let s = self.take(N, what)?;
        let mut a = [0u8; N];
        a.copy_from_slice(s);
        Ok(a)
    }
    fn u8(&mut self, what: &str) -> Result<u8, String> {
        Ok(self.array::<1>(what)?[0])
    }
    fn flag(&mut self, what: &str) -> Result<bool, String> {
        match self.u8(what)? {
            0 => Ok(false),
            1 => Ok(true),
            b => Err(format!("{what}: {b} is not a flag")),
        }
    }
    fn u16(&mut self, what: &str) -> Result<u16, String> {
        Ok(u16::from_le_bytes(self.array(what)?))
    }
    fn u32(&mut self, what: &str) -> Result<u32, String> {
        Ok(u32::from_le_bytes(self.array(what)?))
    }
    fn u64(&mut self, what: &str) -> Result<u64, String> {
        Ok(u64::from_le_bytes(self.array(what)?))
    }
    /// A run's bytes behind their flag and length ([`put_run`]).
    fn run(&mut self, what: &str) -> Result<Option<&'a [u8]>, String> {
        if !self.flag(&format!("{what} flag"))? {
            return Ok(None);
        }
        let len = usize::try_from(self.u64(&format!("{what} length"))?).map_err(|_| format!("{what}: length too large"))?;
        self.take(len, what).map(Some)
    }
    fn finite(&mut self, what: &str) -> Result<f64, String> {
        let x = f64::from_le_bytes(self.array(what)?);
        if x.is_finite() {
            Ok(x)
        } else {
            Err(format!("{what} is not finite"))
        }
    }
}

/// Restores a state written by [`serialize`]; the message says what is wrong.
pub(crate) fn deserialize(bytes: &[u8], standard: Standard) -> Result<Session, String> {
    let (magic, id) = identity(standard);
    let mut r = ByteReader { bytes, pos: 0 };
    let found = r.take(8, "the magic")?;
    if found != magic {
        let other = [Standard::Fmi2, Standard::Fmi3].into_iter().find(|&s| identity(s).0 == found);
        return Err(match other {
            Some(s) => format!("a state of the {} FMU, not of this {} one", s.version(), standard.version()),
            None => "not a MovableBridgePowertrain FMU state (magic missing)".into(),
        });
    }
    let version = r.u32("the version")?;
    if version != VERSION {
        return Err(format!("FMU state format version {version}, this FMU reads version {VERSION}"));
    }
    let total = r.u64("the length")?;
    if total != bytes.len() as u64 {
        return Err(format!("the state is {} bytes but its header says {total}", bytes.len()));
    }
    let (body, sum) = bytes.split_at(bytes.len() - 8);
    if fnv1a(body).to_le_bytes() != sum {
        return Err("checksum mismatch: the state is corrupt".into());
    }
    let id_len = r.u16("the GUID length")? as usize;
    if r.take(id_len, "the GUID")? != id {
        return Err(format!("the state was saved by another FMU ({} differs)", standard.identity_name()));
    }
    let code = r.u8("the state")?;
    let state = Phase::from_code(code)
        .filter(|s| {
            matches!(
                s,
                Phase::Instantiated
                    | Phase::InitializationMode
                    | Phase::StepComplete
                    | Phase::StepFailed
                    | Phase::EventMode
                    | Phase::ContinuousTimeMode
                    | Phase::Terminated
                    | Phase::Error
            )
        })
        .ok_or_else(|| format!("state code {code} cannot be restored"))?;

    let mut params = Parameters::default();
    let mut inputs = Inputs::default();
    for info in settable() {
        let vr = r.u32("a value reference")?;
        if vr != info.vr {
            return Err(format!("expected {} (value reference {}), found value reference {vr}", info.name, info.vr));
        }
        let tag = r.u8("a type tag")?;
        let raw = r.array::<8>(info.name)?;
        let bad = || format!("{}: bad value", info.name);
        let value = match (info.kind, tag) {
            (Kind::Real, TAG_REAL) => {
                let x = f64::from_le_bytes(raw);
                if !x.is_finite() {
                    return Err(format!("{} is not finite", info.name));
                }
                Value::Real(x)
            }
            (Kind::Integer, TAG_INTEGER) => Value::Integer(i64::from(i32::try_from(i64::from_le_bytes(raw)).map_err(|_| bad())?)),
            (Kind::Boolean, TAG_BOOLEAN) => match u64::from_le_bytes(raw) {
                0 => Value::Boolean(false),
                1 => Value::Boolean(true),
                _ => return Err(bad()),
            },
            _ => return Err(format!("{}: type tag {tag} does not fit", info.name)),
        };
        if write(info, &mut params, &mut inputs, value).is_err() {
            return Err(match value {
                Value::Integer(i) => format!("{} = {i} is not an item of its enumeration", info.name),
                _ => bad(),
            });
        }
    }

    let tolerance_defined = r.flag("the tolerance flag")?;
    let tolerance = r.finite("the tolerance")?;
    let start_time = r.finite("the start time")?;
    let stop_defined = r.flag("the stop time flag")?;
    let stop_time = r.finite("the stop time")?;
    if tolerance_defined && tolerance <= 0.0 {
        return Err("tolerance is not > 0".into());
    }
    if stop_defined && stop_time < start_time {
        return Err("stop time before start time".into());
    }
    let experiment = Experiment {
        tolerance: tolerance_defined.then_some(tolerance),
        start_time,
        stop_time: stop_defined.then_some(stop_time),
    };
    let time = r.finite("the time")?;
    let terminated = r.flag("the terminated flag")?;
    let at_time = |t: f64, what: &str| {
        if (t - time).abs() > TIME_TOLERANCE * time.abs().max(1.0) {
            return Err(format!("the {what} is at t = {} but the FMU at t = {}", Num(t), Num(time)));
        }
        Ok(())
    };
    let sim = match r.run("the simulation")? {
        None => None,
        Some(bytes) => {
            let sim = Simulation::deserialize(bytes, &params).map_err(|e| format!("simulation state refused: {e}"))?;
            at_time(sim.time(), "simulation")?;
            Some(sim)
        }
    };
    let exchange = match r.run("the Model Exchange run")? {
        None => None,
        Some(bytes) => {
            let ex = Exchange::deserialize(bytes, &params).map_err(|e| format!("Model Exchange state refused: {e}"))?;
            at_time(ex.time(), "Model Exchange run")?;
            Some(ex)
        }
    };
    // A run's parameters passed exitInitializationMode, which also refuses
    // calculated parameters that overflow: so must a restored one's.
    if sim.is_some() || exchange.is_some() {
        Calculated::checked(&params).map_err(|e| format!("state refused: {e}"))?;
    }
    // Which run a state needs: Co-Simulation's from a step on, Model
    // Exchange's in its own modes; none before initialization ends. A
    // terminated state holds one of them, an error state one or none (its
    // parameters refused when initialization ended).
    let a_run = sim.is_some() as u8 + exchange.is_some() as u8;
    let fits = match state {
        Phase::Instantiated | Phase::InitializationMode => a_run == 0,
        Phase::StepComplete | Phase::StepFailed => sim.is_some() && exchange.is_none(),
        Phase::ContinuousTimeMode => exchange.is_some() && sim.is_none(),
        Phase::EventMode => a_run == 1 && (exchange.is_some() || standard == Standard::Fmi3),
        Phase::Terminated => a_run == 1,
        _ => a_run <= 1,
    };
    if !fits {
        return Err(format!("state {} and the runs it holds disagree", state.name()));
    }
    if r.pos != bytes.len() - 8 {
        return Err("unexpected bytes before the checksum".into());
    }
    Ok(Session { state, params, inputs, experiment, time, sim, exchange, terminated })
}


impl Instance {
    /// Once initialised, an instance's parameters are fixed: a state computed
    /// with other parameters is not its continuation, and is refused with the
    /// first parameter that differs. (Before, restoring a complete state,
    /// parameters included, is what restoring means.)
    pub(crate) fn foreign_parameters(&self, state: &Session) -> Option<String> {
        if self.run.sim.is_none() && self.run.exchange.is_none() {
            return None;
        }
        let (mine, theirs) = (self.run.params.named_values(), state.params.named_values());
        let (name, here, there) = mine.iter().zip(theirs.iter()).find_map(|(&(name, a), &(_, b))| {
            (a.to_bits() != b.to_bits()).then_some((name, Num(a), Num(b)))
        })?;
        Some(format!(
            "the state was saved with {name} = {there}, this instance runs with {name} = {here}: \
             a state from another parameter set is refused once the instance is initialised"
        ))
    }

    /// A state of the other interface: a Co-Simulation run cannot go on in
    /// an instance for Model Exchange, nor the reverse.
    fn foreign_interface(&self, state: &Session) -> Option<String> {
        let (mine, theirs) = if self.model_exchange { ("Model Exchange", "Co-Simulation") } else { ("Co-Simulation", "Model Exchange") };
        let foreign = if self.model_exchange { state.sim.is_some() } else { state.exchange.is_some() };
        foreign.then(|| format!("the state holds a {theirs} run, this instance was instantiated for {mine}"))
    }

    /// Why `state` cannot be restored here: another interface or parameter set.
    fn refusal(&self, state: &Session) -> Option<String> {
        self.foreign_interface(state).or_else(|| self.foreign_parameters(state))
    }

    /// Restores `state` unless it belongs to another interface or parameter set.
    pub(crate) fn set_state(&mut self, state: &Session) -> super::logging::Status {
        match self.refusal(state) {
            Some(why) => self.error(why),
            None => {
                self.restore(state);
                super::logging::Status::Ok
            }
        }
    }

    /// The state in `bytes`, checked for this FMU and this instance.
    pub(crate) fn deserialize_state(&self, bytes: &[u8]) -> Result<Session, super::logging::Status> {
        let run = deserialize(bytes, self.standard).map_err(|e| self.error(format!("state refused: {e}")))?;
        match self.refusal(&run) {
            Some(why) => Err(self.error(why)),
            None => Ok(run),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn serialize_2(run: &Session) -> Vec<u8> {
        serialize(run, Standard::Fmi2)
    }

    fn deserialize_2(bytes: &[u8]) -> Result<Session, String> {
        deserialize(bytes, Standard::Fmi2)
    }

    /// A state taken before initialization: no simulation involved.
    fn sample() -> Session {
        let mut run = Session::start();
        run.state = Phase::InitializationMode;
        run.params.j1 = 0.3;
        run.params.load_case = crate::LoadCase::BrakingAtFullSpeed;
        run.params.brake.normalize = false;
        run.inputs.drive_torque = -2.5;
        run.inputs.emergency_stop = true;
        run.experiment = Experiment { tolerance: Some(1e-8), start_time: 1.5, stop_time: Some(9.0) };
        run.time = 1.5;
        run
    }

    fn same(a: &Session, b: &Session) -> bool {
        a.state == b.state && a.params == b.params && a.inputs == b.inputs && a.experiment == b.experiment && a.time == b.time && a.terminated == b.terminated && a.sim.is_none() == b.sim.is_none()
    }

    /// Rewrites the checksum, so that a test reaches the check after it.
    fn reseal(mut bytes: Vec<u8>) -> Vec<u8> {
        let n = bytes.len() - 8;
        let sum = fnv1a(&bytes[..n]);
        bytes[n..].copy_from_slice(&sum.to_le_bytes());
        bytes
    }

    fn err(bytes: &[u8]) -> String {
        deserialize(bytes, Standard::Fmi2).expect_err("refused")
    }

    #[test]
    fn round_trip() {
        let run = sample();
        let bytes = serialize_2(&run);
        assert_eq!(&bytes[..8], b"MBPTfmu2");
        assert_eq!(u64::from_le_bytes(bytes[12..20].try_into().unwrap()), bytes.len() as u64);
        let back = deserialize_2(&bytes).unwrap();
        assert!(same(&run, &back));
        let fresh = Session::start();
        assert!(same(&fresh, &deserialize_2(&serialize_2(&fresh)).unwrap()));
    }

    #[test]
    fn header_checks() {
        let bytes = serialize_2(&sample());
        let mut b = bytes.clone();
        b[0] = b'X';
        assert!(err(&b).contains("magic"));
        let mut b = bytes.clone();
        b[8..12].copy_from_slice(&(VERSION - 1).to_le_bytes());
        assert!(err(&reseal(b)).contains(&format!("version {}, this FMU reads version {VERSION}", VERSION - 1)));
        assert!(err(&bytes[..bytes.len() - 1]).contains("header says"));
        let mut longer = bytes.clone();
        longer.push(0);
        assert!(err(&longer).contains("header says"));
        assert!(err(&bytes[..5]).contains("truncated"));
        assert!(err(&[]).contains("truncated"));
    }

    #[test]
    fn any_flipped_bit_is_refused() {
        let bytes = serialize_2(&sample());
        for i in 0..bytes.len() {
            for bit in [0, 3, 7] {
                let mut b = bytes.clone();
                b[i] ^= 1 << bit;
                assert!(deserialize_2(&b).is_err(), "byte {i} bit {bit}");
            }
        }
    }

    #[test]
    fn contents_are_checked_behind_a_valid_checksum() {
        let bytes = serialize_2(&sample());
        let guid_at = 20 + 2;
        let state_at = guid_at + GUID.to_bytes().len();
        let mut b = bytes.clone();
        b[guid_at + 1] ^= 1;
        assert!(err(&reseal(b)).contains("GUID"));
        let mut b = bytes.clone();
        b[state_at] = Phase::Fatal.code();
        assert!(err(&reseal(b)).contains("cannot be restored"));
        // The first saved variable is loadCase: an index outside the enumeration.
        let first_value = state_at + 1 + 4 + 1;
        let mut b = bytes.clone();
        b[first_value..first_value + 8].copy_from_slice(&7i64.to_le_bytes());
        assert!(err(&reseal(b)).contains("loadCase = 7"));
        // J1 (the fourth saved variable) as NaN.
        let j1_value = state_at + 1 + 3 * 13 + 4 + 1;
        let mut b = bytes.clone();
        b[j1_value..j1_value + 8].copy_from_slice(&f64::NAN.to_le_bytes());
        assert!(err(&reseal(b)).contains("J1 is not finite"));
        // A wrong value reference.
        let mut b = bytes.clone();
        b[state_at + 1..state_at + 5].copy_from_slice(&999u32.to_le_bytes());
        assert!(err(&reseal(b)).contains("found value reference 999"));
    }

    #[test]
    fn state_and_simulation_presence_must_agree() {
        let mut run = sample();
        run.state = Phase::StepComplete; // claims a run but carries none
        assert!(err(&serialize_2(&run)).contains("disagree"));
        run.state = Phase::Error; // Error after refused parameters: no run
        assert!(deserialize_2(&serialize_2(&run)).is_ok());
    }

    #[test]
    fn state_box_magic() {
        let mut b = StateBox::new(Session::start());
        assert!(b.has_valid_magic());
        b.clear_magic();
        assert!(!b.has_valid_magic());
    }
}

#[cfg(test)]
mod with_simulation {
    use super::*;

    fn serialize_2(run: &Session) -> Vec<u8> {
        serialize(run, Standard::Fmi2)
    }

    fn deserialize_2(bytes: &[u8]) -> Result<Session, String> {
        deserialize(bytes, Standard::Fmi2)
    }

    /// A state taken during a run, simulation included, survives the bytes:
    /// the restored run continues exactly like the original.
    #[test]
    fn running_state_round_trips_and_continues_identically() {
        let mut run = Session::start();
        run.sim = Some(Simulation::new(run.params, 0.0, None, run.inputs).unwrap());
        run.state = Phase::StepComplete;
        run.sim.as_mut().unwrap().advance(0.7, &mut |_| {}).unwrap();
        run.time = 0.7;
        let mut back = deserialize_2(&serialize_2(&run)).unwrap();
        assert_eq!(back.state, Phase::StepComplete);
        for r in [&mut run, &mut back] {
            r.sim.as_mut().unwrap().advance(1.3, &mut |_| {}).unwrap();
        }
        assert_eq!(run.sim.unwrap().outputs(), back.sim.unwrap().outputs());
    }

    #[test]
    fn simulation_must_agree_with_the_saved_parameters_and_time() {
        let mut run = Session::start();
        run.sim = Some(Simulation::new(run.params, 0.0, None, run.inputs).unwrap());
        run.state = Phase::StepComplete;
        run.time = 0.5; // the simulation is still at 0
        assert!(deserialize_2(&serialize_2(&run)).unwrap_err().contains("the simulation is at t = 0"));
        run.time = 0.0;
        // FMI-side parameters other than those the simulation was made with.
        run.params.k = 3.0;
        let e = deserialize_2(&serialize_2(&run)).unwrap_err();
        assert!(e.contains("simulation state refused") && e.contains("parameter k"), "{e}");
    }
}

#[cfg(test)]
mod with_exchange {
    use super::*;

    /// A Model Exchange session 0.4 s into the default braking run, its
    /// brake sliding, in Continuous-Time Mode as the importer left it.
    fn running() -> Session {
        let mut run = Session::start();
        run.params.load_case = crate::LoadCase::BrakingAtFullSpeed;
        let mut ex = Exchange::new(run.params, 0.0, run.inputs, &mut |_| {}).unwrap();
        for _ in 0..4000 {
            let (x, d) = (ex.states(), ex.derivatives());
            ex.set_time(ex.time() + 1e-4).unwrap();
            ex.set_states(&std::array::from_fn(|i| x[i] + 1e-4 * d[i])).unwrap();
            while ex.update_discrete_states(&mut |_| {}).unwrap().needs_more {}
        }
        run.time = ex.time();
        run.exchange = Some(ex);
        run.state = Phase::ContinuousTimeMode;
        run
    }

    #[test]
    fn a_model_exchange_state_round_trips_and_refuses_every_flipped_bit() {
        let run = running();
        let bytes = serialize(&run, Standard::Fmi2);
        let back = deserialize(&bytes, Standard::Fmi2).unwrap();
        assert_eq!(back.state, Phase::ContinuousTimeMode);
        let (a, b) = (run.exchange.unwrap(), back.exchange.unwrap());
        assert_eq!((a.states(), a.derivatives(), a.event_indicators()), (b.states(), b.derivatives(), b.event_indicators()));
        assert_eq!(a.outputs(), b.outputs());
        for i in 0..bytes.len() {
            let mut b = bytes.clone();
            b[i] ^= 1 << (i % 8);
            assert!(deserialize(&b, Standard::Fmi2).is_err(), "byte {i}");
        }
        assert!(deserialize(&serialize(&back_with(Phase::EventMode), Standard::Fmi3), Standard::Fmi3).is_ok());
    }

    fn back_with(state: Phase) -> Session {
        Session { state, ..running() }
    }

    #[test]
    fn the_state_machine_state_and_the_run_must_agree() {
        let disagree = |run: &Session| deserialize(&serialize(run, Standard::Fmi2), Standard::Fmi2).unwrap_err();
        assert!(disagree(&back_with(Phase::StepComplete)).contains("disagree"), "a Model Exchange run in a step");
        assert!(disagree(&Session { exchange: None, ..back_with(Phase::ContinuousTimeMode) }).contains("disagree"));
        let mut both = running();
        both.sim = Some(Simulation::new(both.params, both.time, None, both.inputs).unwrap());
        assert!(disagree(&both).contains("disagree"), "both runs at once");
        // The run's own bytes are checked behind the FMU state's checksum.
        let mut other = running();
        other.params.k = 3.0;
        let e = disagree(&other);
        assert!(e.contains("Model Exchange state refused") && e.contains("parameter k"), "{e}");
    }
}
