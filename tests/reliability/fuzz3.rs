//! Fuzzing the FMI 3.0 C API (and the refusals it found): random call
//! sequences with random arguments, as `fuzz.rs` does for FMI 2.0, through
//! Co-Simulation instances (with and without early return and Event Mode)
//! and Model Exchange instances. Every
//! call must answer a valid status, never fmi3Fatal (a caught panic), with a
//! message for every status that is not fmi3OK; values read must be finite,
//! a step's reported times consistent, and every state and instance freed.

use super::fuzz::{euler_step, real, step, vr, Categories, Ccp, StateStore, Vr};
use super::harness::text;
use super::*;

use fmi_sys::fmi3::*;
use movable_bridge_powertrain::fmi3::api::*;
use movable_bridge_powertrain::fmi3::model_exchange::*;
use std::ffi::{CStr, CString};
use std::ptr::{null, null_mut};
use std::sync::Mutex;

const OK: fmi3Status = fmi3Status_fmi3OK;
const DISCARD: fmi3Status = fmi3Status_fmi3Discard;
const ERROR: fmi3Status = fmi3Status_fmi3Error;
const FATAL: fmi3Status = fmi3Status_fmi3Fatal;

/// Value reference of the independent variable `time` (FMI 3.0 only).
const TIME: u32 = 0;

/// Value reference of the input `emergencyStop`.
fn estop() -> u32 {
    super::harness::vr("emergencyStop")
}

// -- An instance and its logger ---------------------------------------------

/// The messages the FMU logged: (status, category, text).
#[derive(Default)]
struct Log3 {
    messages: Mutex<Vec<(fmi3Status, String, String)>>,
}

unsafe extern "C" fn log_message(env: fmi3InstanceEnvironment, status: fmi3Status, category: fmi3String, message: fmi3String) {
    // SAFETY: env is the Log3 this fuzzer registered with the instance, which outlives it.
    let log = unsafe { &*(env as *const Log3) };
    log.messages.lock().unwrap().push((status, text(category), text(message)));
}

/// How the instance was made.
#[derive(Clone, Copy, Debug)]
pub enum Kind3 {
    CoSimulation { event_mode: bool, early_return: bool },
    ModelExchange,
}

/// The instantiationToken, from the description as the packer computes it
/// (read once).
fn token() -> &'static CStr {
    static TOKEN: std::sync::OnceLock<CString> = std::sync::OnceLock::new();
    TOKEN.get_or_init(|| CString::new(model_description::fmi3::instantiation_token(&crate::common::model_description())).unwrap())
}

// -- The calls ----------------------------------------------------------------

#[derive(Clone, Debug)]
pub enum Call3 {
    Enter { tol: Option<f64>, start: f64, stop: Option<f64> },
    Exit,
    EnterEventMode,
    EnterStepMode,
    UpdateDiscreteStates,
    Terminate,
    Reset,
    SetFloat64(Vec<(Vr, f64)>),
    SetInt64(Vr, i64),
    SetBoolean(Vr, bool),
    GetFloat64(Vec<Vr>),
    GetInt64(Vr),
    GetBoolean(Vr),
    /// A get or set of a type the FMU has no variable of (Int32, String, Binary, ...).
    AbsentType(u8, Vr),
    /// A function of a capability the FMU does not have (clocks, configuration mode, ...).
    Unsupported(u8),
    /// As many values as value references, or not.
    WrongLength(u8),
    DoStep { ccp: Ccp, h: f64 },
    GetState(Option<usize>),
    SetState(usize),
    FreeState(usize),
    Serialize(usize),
    Deserialize { blob: usize, flip: Option<(usize, u8)>, cut: Option<usize> },
    DebugLogging(bool, Option<&'static str>),
    NullArgs(u8),
    /// Model Exchange (refused in a Co-Simulation instance).
    SetTime(f64),
    SetStates(Vec<f64>),
    /// The importer's explicit Euler step of `h` from the current states.
    EulerStep(f64),
    GetArrays(u8),
    EnterContinuousTimeMode,
    CompletedIntegratorStep,
    /// An emergency stop as a PLC sets it: through Event Mode where the
    /// instance uses it (EnterEventMode, set, UpdateDiscreteStates,
    /// EnterStepMode), else set between steps.
    EmergencyStop,
    /// `n` steps of 0.1 s from the FMU's time, handling each early return
    /// as an importer does (Event Mode and back where it is used).
    Run(u8),
}

fn call3() -> impl Strategy<Value = Call3> {
    prop_oneof![
        3 => (proptest::option::of(prop_oneof![Just(1e-6), Just(1e-9), Just(0.0), Just(-1.0), Just(1e-20), Just(f64::NAN)]),
              prop_oneof![Just(0.0), Just(1.0), Just(-5.0), Just(f64::NAN)],
              proptest::option::of(prop_oneof![Just(10.0), Just(0.5), Just(-1.0), Just(f64::INFINITY)]))
            .prop_map(|(tol, start, stop)| Call3::Enter { tol, start, stop }),
        3 => Just(Call3::Exit),
        3 => Just(Call3::EnterEventMode),
        3 => Just(Call3::EnterStepMode),
        3 => Just(Call3::UpdateDiscreteStates),
        1 => Just(Call3::Terminate),
        1 => Just(Call3::Reset),
        6 => proptest::collection::vec((vr(), real()), 1..4).prop_map(Call3::SetFloat64),
        3 => (vr(), prop_oneof![-1..6i64, Just(i64::MIN), Just(i64::MAX)]).prop_map(|(v, x)| Call3::SetInt64(v, x)),
        2 => (vr(), any::<bool>()).prop_map(|(v, x)| Call3::SetBoolean(v, x)),
        3 => proptest::collection::vec(vr(), 1..5).prop_map(Call3::GetFloat64),
        1 => vr().prop_map(Call3::GetInt64),
        1 => vr().prop_map(Call3::GetBoolean),
        1 => (0u8..6, vr()).prop_map(|(k, v)| Call3::AbsentType(k, v)),
        1 => (0u8..6).prop_map(Call3::Unsupported),
        1 => (0u8..4).prop_map(Call3::WrongLength),
        8 => (prop_oneof![5 => Just(Ccp::Current), 1 => prop_oneof![Just(0.0), Just(0.1), Just(-1.0), Just(f64::NAN), Just(1e9)].prop_map(Ccp::Off)], step())
            .prop_map(|(ccp, h)| Call3::DoStep { ccp, h }),
        2 => proptest::option::of(0usize..4).prop_map(Call3::GetState),
        2 => (0usize..4).prop_map(Call3::SetState),
        1 => (0usize..4).prop_map(Call3::FreeState),
        1 => (0usize..4).prop_map(Call3::Serialize),
        2 => (0usize..4, proptest::option::of((any::<usize>(), any::<u8>())), proptest::option::of(any::<usize>()))
            .prop_map(|(blob, flip, cut)| Call3::Deserialize { blob, flip, cut }),
        1 => (any::<bool>(), proptest::option::of(prop_oneof![Just("logEvents"), Just("logAll"), Just("logStatusError"), Just("bogus")]))
            .prop_map(|(on, c)| Call3::DebugLogging(on, c)),
        1 => (0u8..8).prop_map(Call3::NullArgs),
        1 => real().prop_map(Call3::SetTime),
        1 => proptest::collection::vec(real(), 3..6).prop_map(Call3::SetStates),
        6 => step().prop_map(Call3::EulerStep),
        2 => (0u8..8).prop_map(Call3::GetArrays),
        2 => Just(Call3::EnterContinuousTimeMode),
        1 => Just(Call3::CompletedIntegratorStep),
        3 => Just(Call3::EmergencyStop),
        4 => (1u8..30).prop_map(Call3::Run),
    ]
}

/// The interface a call belongs to, where it belongs to one: the other
/// interface's instances must refuse it.
fn interface_of(call: &Call3) -> Option<bool> {
    match call {
        Call3::EnterStepMode | Call3::DoStep { .. } => Some(false),
        Call3::EnterContinuousTimeMode | Call3::CompletedIntegratorStep | Call3::SetTime(_) | Call3::SetStates(_) => Some(true),
        _ => None,
    }
}

/// An instance, the FMU states taken from it and serialized blobs.
struct Driver3 {
    c: fmi3Instance,
    log: Box<Log3>,
    kind: Kind3,
    store: StateStore,
    /// Model Exchange: the time last set.
    time: f64,
    /// Whether the last step returned early, at an event.
    returned_early: bool,
    /// Steps that returned early.
    early_returns: usize,
}

impl Driver3 {
    fn new(kind: Kind3) -> Driver3 {
        let log = Box::<Log3>::default();
        let env: fmi3InstanceEnvironment = (&*log as *const Log3).cast_mut().cast();
        let token = token();
        // SAFETY: valid strings, a logger and an environment that outlive the instance.
        let c = unsafe {
            match kind {
                Kind3::CoSimulation { event_mode, early_return } => fmi3InstantiateCoSimulation(
                    c"fuzz3".as_ptr(),
                    token.as_ptr(),
                    null(),
                    false,
                    true,
                    event_mode,
                    early_return,
                    null(),
                    0,
                    env,
                    Some(log_message),
                    None,
                ),
                Kind3::ModelExchange => fmi3InstantiateModelExchange(c"fuzz3-me".as_ptr(), token.as_ptr(), null(), false, true, env, Some(log_message)),
            }
        };
        assert!(!c.is_null(), "instantiation refused: {:?}", log.messages.lock().unwrap());
        Driver3 { c, log, kind, store: StateStore::default(), time: 0.0, returned_early: false, early_returns: 0 }
    }

    fn messages(&self) -> Vec<(fmi3Status, String, String)> {
        self.log.messages.lock().unwrap().clone()
    }

    /// A Co-Simulation instance made with eventModeUsed.
    fn uses_event_mode(&self) -> bool {
        matches!(self.kind, Kind3::CoSimulation { event_mode: true, .. })
    }

    /// fmi3UpdateDiscreteStates, as an importer in Event Mode calls it.
    fn update(&mut self) -> fmi3Status {
        self.apply(&Call3::UpdateDiscreteStates)
    }

    /// One call; its status. Asserts what an OK answer must hold, and that
    /// the other interface's functions are refused.
    fn apply(&mut self, call: &Call3) -> fmi3Status {
        let s = self.call(call);
        if let Some(model_exchange) = interface_of(call) {
            if model_exchange != matches!(self.kind, Kind3::ModelExchange) {
                assert_eq!(s, ERROR, "{call:?} on a {:?} instance", self.kind);
            }
        }
        s
    }

    fn call(&mut self, call: &Call3) -> fmi3Status {
        let c = self.c;
        // SAFETY: `c` is live; every array passed holds at least the count
        // passed, but for the NULL arrays of NullArgs (NULL with a count,
        // which the FMU must refuse unread); states are this FMU's (or
        // NULL), freed only through FreeState.
        unsafe {
            match call {
                Call3::Enter { tol, start, stop } => {
                    let s = fmi3EnterInitializationMode(c, tol.is_some(), tol.unwrap_or(0.0), *start, stop.is_some(), stop.unwrap_or(0.0));
                    if s == OK {
                        self.time = *start;
                    }
                    s
                }
                Call3::Exit => fmi3ExitInitializationMode(c),
                Call3::EnterEventMode => fmi3EnterEventMode(c),
                Call3::EnterStepMode => fmi3EnterStepMode(c),
                Call3::UpdateDiscreteStates => {
                    let (mut need, mut terminate, mut nominals, mut values, mut defined, mut next) = (true, true, true, true, true, f64::NAN);
                    let s = fmi3UpdateDiscreteStates(c, &mut need, &mut terminate, &mut nominals, &mut values, &mut defined, &mut next);
                    if s == OK {
                        assert!(!defined, "the model has no time events, yet a next event time {next} is defined");
                        if matches!(self.kind, Kind3::CoSimulation { .. }) {
                            assert!(!need && !nominals && !values, "a Co-Simulation event iteration that needs more: {need} {nominals} {values}");
                        }
                    }
                    s
                }
                Call3::Terminate => fmi3Terminate(c),
                Call3::Reset => fmi3Reset(c),
                Call3::SetFloat64(pairs) => {
                    let vrs: Vec<u32> = pairs.iter().map(|(v, _)| v.raw()).collect();
                    let xs: Vec<f64> = pairs.iter().map(|(_, x)| *x).collect();
                    fmi3SetFloat64(c, vrs.as_ptr(), vrs.len(), xs.as_ptr(), xs.len())
                }
                Call3::SetInt64(v, x) => fmi3SetInt64(c, &v.raw(), 1, x, 1),
                Call3::SetBoolean(v, x) => fmi3SetBoolean(c, &v.raw(), 1, x, 1),
                Call3::GetFloat64(vs) => {
                    let vrs: Vec<u32> = vs.iter().map(|v| v.raw()).collect();
                    let mut xs = vec![f64::NAN; vrs.len()];
                    let s = fmi3GetFloat64(c, vrs.as_ptr(), vrs.len(), xs.as_mut_ptr(), xs.len());
                    if s == OK {
                        assert!(xs.iter().all(|x| x.is_finite()), "fmi3GetFloat64 gave a non-finite value: {vrs:?} -> {xs:?}");
                    }
                    s
                }
                Call3::GetInt64(v) => fmi3GetInt64(c, &v.raw(), 1, &mut 0, 1),
                Call3::GetBoolean(v) => fmi3GetBoolean(c, &v.raw(), 1, &mut false, 1),
                Call3::AbsentType(k, v) => {
                    let vr = v.raw();
                    match k {
                        0 => fmi3GetInt32(c, &vr, 1, &mut 0, 1),
                        1 => fmi3SetInt32(c, &vr, 1, &0, 1),
                        2 => fmi3GetFloat32(c, &vr, 1, &mut 0.0, 1),
                        3 => fmi3GetString(c, &vr, 1, &mut null(), 1),
                        4 => fmi3SetUInt64(c, &vr, 1, &7, 1),
                        _ => fmi3GetBinary(c, &vr, 1, &mut 0, &mut null(), 1),
                    }
                }
                Call3::Unsupported(k) => {
                    let s = match k {
                        0 => fmi3GetClock(c, &TIME, 1, &mut false),
                        1 => fmi3EnterConfigurationMode(c),
                        2 => {
                            let (seed, mut out) = (1.0, 0.0);
                            fmi3GetDirectionalDerivative(c, &TIME, 1, &TIME, 1, &seed, 1, &mut out, 1)
                        }
                        3 => fmi3EvaluateDiscreteStates(c),
                        4 => fmi3GetOutputDerivatives(c, &TIME, 1, &1, &mut 0.0, 1),
                        _ => {
                            let mut n = 0usize;
                            fmi3GetNumberOfVariableDependencies(c, TIME, &mut n)
                        }
                    };
                    assert_eq!(s, ERROR, "an unsupported function ({k}) is an error");
                    s
                }
                Call3::WrongLength(k) => {
                    let vrs = [TIME, TIME];
                    let mut xs = [0.0; 3];
                    let s = match k {
                        0 => fmi3GetFloat64(c, vrs.as_ptr(), 2, xs.as_mut_ptr(), 3),
                        1 => fmi3SetFloat64(c, vrs.as_ptr(), 2, xs.as_ptr(), 1),
                        2 => fmi3GetInt64(c, vrs.as_ptr(), 2, [0i64; 3].as_mut_ptr(), 3),
                        _ => fmi3SetBoolean(c, vrs.as_ptr(), 2, [false; 1].as_ptr(), 1),
                    };
                    assert_eq!(s, ERROR, "as many values as value references, or an error ({k})");
                    s
                }
                Call3::DoStep { ccp, h } => {
                    let t = match ccp {
                        Ccp::Current => {
                            let mut t = 0.0;
                            if fmi3GetFloat64(c, &TIME, 1, &mut t, 1) == OK {
                                t
                            } else {
                                0.0
                            }
                        }
                        Ccp::Off(t) => *t,
                    };
                    let (mut event, mut terminate, mut early, mut last) = (true, true, true, f64::NAN);
                    let s = fmi3DoStep(c, t, *h, false, &mut event, &mut terminate, &mut early, &mut last);
                    let early_allowed = matches!(self.kind, Kind3::CoSimulation { early_return: true, .. });
                    let event_mode = self.uses_event_mode();
                    self.returned_early = s == OK && early;
                    self.early_returns += usize::from(self.returned_early);
                    // The standard leaves the outputs undefined on Discard and
                    // lets a full step end short of t + h; this FMU reports
                    // the time it reached in both, and a full step at its end.
                    if s == OK || s == DISCARD {
                        let end = t + h;
                        assert!(last.is_finite() && last >= t && last <= end, "step {t} + {h}: lastSuccessfulTime {last} (this FMU's contract)");
                        assert!(!early || early_allowed, "an early return that was not allowed");
                        assert!(!event || event_mode, "eventHandlingNeeded without Event Mode");
                        if s == OK && early {
                            assert!(last < end, "an early return at the step's end {end}");
                        }
                        if s == OK && !early {
                            assert!((last - end).abs() <= 1e-12 * end.abs().max(1.0), "a full step ends at {end}, not {last} (this FMU's contract)");
                        }
                    }
                    s
                }
                Call3::GetState(reuse) => self.store.get(*reuse, |s| fmi3GetFMUState(c, s)),
                Call3::SetState(i) => fmi3SetFMUState(c, self.store.pick(*i)),
                Call3::FreeState(i) => self.store.free(*i, |s| fmi3FreeFMUState(c, s)),
                Call3::Serialize(i) => self.store.serialize(
                    *i,
                    |s, n| fmi3SerializedFMUStateSize(c, s, n),
                    |s, b| fmi3SerializeFMUState(c, s, b.as_mut_ptr(), b.len()),
                ),
                Call3::Deserialize { blob, flip, cut } => {
                    self.store.deserialize(*blob, *flip, *cut, |b, s| fmi3DeserializeFMUState(c, b.as_ptr(), b.len(), s))
                }
                Call3::DebugLogging(on, cat) => match cat {
                    None => fmi3SetDebugLogging(c, *on, 0, null()),
                    Some(name) => {
                        let n = CString::new(*name).unwrap();
                        let cats = [n.as_ptr()];
                        fmi3SetDebugLogging(c, *on, 1, cats.as_ptr())
                    }
                },
                Call3::NullArgs(which) => match which {
                    0 => fmi3GetFloat64(c, null(), 3, null_mut(), 3),
                    1 => fmi3SetFloat64(c, [1u32].as_ptr(), 1, null(), 1),
                    2 => fmi3GetFMUState(c, null_mut()),
                    3 => fmi3DeserializeFMUState(c, null(), 9, null_mut()),
                    4 => fmi3SerializedFMUStateSize(c, null_mut(), null_mut()),
                    5 => fmi3SetInt64(c, null(), 2, null(), 2),
                    6 => fmi3DoStep(c, 0.0, 0.1, false, null_mut(), null_mut(), null_mut(), null_mut()),
                    _ => fmi3SetDebugLogging(c, true, 4, null()),
                },
                Call3::SetTime(t) => {
                    let s = fmi3SetTime(c, *t);
                    if s == OK {
                        self.time = *t;
                    }
                    s
                }
                Call3::SetStates(x) => fmi3SetContinuousStates(c, x.as_ptr(), x.len()),
                Call3::EulerStep(h) => euler_step(
                    &mut self.time,
                    *h,
                    |x| fmi3GetContinuousStates(c, x.as_mut_ptr(), 4),
                    |dx| fmi3GetContinuousStateDerivatives(c, dx.as_mut_ptr(), 4),
                    |t| fmi3SetTime(c, t),
                    |x| fmi3SetContinuousStates(c, x.as_ptr(), x.len()),
                ),
                Call3::GetArrays(which) => {
                    let mut out = [f64::NAN; 9];
                    let (s, n) = match which % 4 {
                        0 => (fmi3GetContinuousStates(c, out.as_mut_ptr(), 4), 4),
                        1 => (fmi3GetContinuousStateDerivatives(c, out.as_mut_ptr(), 4), 4),
                        2 => (fmi3GetEventIndicators(c, out.as_mut_ptr(), 9), 9),
                        _ => (fmi3GetNominalsOfContinuousStates(c, out.as_mut_ptr(), 4), 4),
                    };
                    if s == OK {
                        assert!(out[..n].iter().all(|x| x.is_finite()), "call {which}: a non-finite value {out:?}");
                    }
                    if *which >= 4 {
                        // The counts, and a wrong length: refused.
                        let (mut states, mut indicators) = (0usize, 0usize);
                        if fmi3GetNumberOfContinuousStates(c, &mut states) == OK {
                            assert_eq!(states, 4);
                        }
                        if fmi3GetNumberOfEventIndicators(c, &mut indicators) == OK {
                            assert_eq!(indicators, 9);
                        }
                        let bad = fmi3GetContinuousStateDerivatives(c, out.as_mut_ptr(), 3);
                        assert!(bad == ERROR, "three derivatives of four: status {bad}");
                    }
                    s
                }
                Call3::EmergencyStop => {
                    let stop = [estop()];
                    if self.uses_event_mode() {
                        for status in [fmi3EnterEventMode(c), fmi3SetBoolean(c, stop.as_ptr(), 1, &true, 1), self.update(), fmi3EnterStepMode(c)] {
                            if status != OK {
                                return status;
                            }
                        }
                        OK
                    } else {
                        fmi3SetBoolean(c, stop.as_ptr(), 1, &true, 1)
                    }
                }
                Call3::Run(n) => {
                    let mut done = 0;
                    while done < *n {
                        let s = self.apply(&Call3::DoStep { ccp: Ccp::Current, h: 0.1 });
                        if s != OK {
                            return s;
                        }
                        if self.returned_early {
                            // At an event: the PLC reacts in Event Mode where it uses it.
                            if self.uses_event_mode() {
                                for status in [fmi3EnterEventMode(c), self.update(), fmi3EnterStepMode(c)] {
                                    if status != OK {
                                        return status;
                                    }
                                }
                            }
                        } else {
                            done += 1;
                        }
                    }
                    OK
                }
                Call3::EnterContinuousTimeMode => fmi3EnterContinuousTimeMode(c),
                Call3::CompletedIntegratorStep => {
                    let (mut enter, mut terminate) = (true, true);
                    let s = fmi3CompletedIntegratorStep(c, true, &mut enter, &mut terminate);
                    if s == OK {
                        assert_eq!((enter, terminate), (false, false), "no step event, no termination");
                    }
                    s
                }
            }
        }
    }

    /// Frees every state and the instance.
    fn finish(mut self) {
        for mut s in self.store.drain() {
            // SAFETY: a live state of this live instance, freed once.
            let status = unsafe { fmi3FreeFMUState(self.c, &mut s) };
            assert_eq!(status, OK, "every state can be freed");
        }
        // SAFETY: the instance is live and freed once; the log outlives it.
        unsafe { fmi3FreeInstance(self.c) }
    }
}

fn kind3() -> impl Strategy<Value = Kind3> {
    prop_oneof![
        3 => (any::<bool>(), any::<bool>()).prop_map(|(event_mode, early_return)| Kind3::CoSimulation { event_mode, early_return }),
        1 => Just(Kind3::ModelExchange),
    ]
}

#[test]
pub(crate) fn random_fmi3_call_sequences_never_crash_always_answer_and_always_free() {
    let start = Instant::now();
    let counts = std::cell::RefCell::new([0usize; 5]);
    let early = std::cell::RefCell::new(0usize);
    let mut r = runner(2000);
    // Half the sequences start from a running instance, to get past the
    // set-up into stepping, events, states and their bytes.
    let sequence = (any::<bool>(), kind3(), proptest::collection::vec(call3(), 1..80));
    let result = r.run(&sequence, |(running, kind, tail)| {
        let mut calls = if running { vec![Call3::Enter { tol: None, start: 0.0, stop: None }, Call3::Exit] } else { vec![] };
        if running {
            match kind {
                Kind3::CoSimulation { event_mode: true, .. } => calls.push(Call3::EnterStepMode),
                Kind3::ModelExchange => calls.extend([Call3::UpdateDiscreteStates, Call3::EnterContinuousTimeMode]),
                _ => {}
            }
        }
        calls.extend(tail);
        let mut d = Driver3::new(kind);
        let mut categories = Categories::all_on();
        for (i, call) in calls.iter().enumerate() {
            let before = d.messages().len();
            let s = d.apply(call);
            if let (Call3::DebugLogging(flag, cat), OK) = (call, s) {
                categories.set(*flag, *cat);
            }
            prop_assert!(s <= FATAL, "call {} {:?} ({:?}): status {}", i, call, kind, s);
            prop_assert_ne!(s, FATAL, "call {} {:?} ({:?}): fmi3Fatal (a caught panic): {:?}", i, call, kind, d.messages().last());
            counts.borrow_mut()[s as usize] += 1;
            if categories.must_log(s) {
                let m = d.messages();
                prop_assert!(m.len() > before, "call {} {:?} ({:?}): status {} without a message", i, call, kind, s);
                prop_assert_eq!(m.last().unwrap().0, s, "call {} {:?}: the message has the call's status", i, call);
            }
        }
        // "internal failure" (a caught panic) or "internal inconsistency": a defect, never an answer.
        prop_assert!(!d.messages().iter().any(|m| m.2.contains("internal")), "{:?}", d.messages());
        *early.borrow_mut() += d.early_returns;
        d.finish();
        Ok(())
    });
    let c = counts.borrow();
    eprintln!(
        "random FMI 3.0 call sequences: {:.2?}; answers: {} OK, {} Warning, {} Discard, {} Error; {} early returns at events",
        start.elapsed(),
        c[0],
        c[1],
        c[2],
        c[3],
        early.borrow()
    );
    if let Err(e) = result {
        panic!("{e}");
    }
}

/// Found by the fuzzer: Event Mode is a phase of both interfaces, and from
/// it a Model Exchange instance accepted fmi3EnterStepMode (its next
/// fmi3DoStep then failed on an "internal inconsistency"), a Co-Simulation
/// one fmi3EnterContinuousTimeMode. Each is now refused by name, and the
/// instance goes on in its own interface.
#[test]
pub(crate) fn the_other_interfaces_functions_are_refused_by_name() {
    let refused = |d: &mut Driver3, call: Call3, theirs: &str, mine: &str| {
        assert_eq!(d.apply(&call), ERROR, "{call:?}");
        let (status, _, text) = d.messages().last().cloned().unwrap();
        assert_eq!(status, ERROR);
        assert!(text.contains(&format!("a {theirs} function, but this instance was instantiated for {mine}")), "{text}");
    };
    let start = Call3::Enter { tol: None, start: 0.0, stop: None };

    let mut me = Driver3::new(Kind3::ModelExchange);
    assert_eq!((me.apply(&start), me.apply(&Call3::Exit)), (OK, OK));
    refused(&mut me, Call3::EnterStepMode, "Co-Simulation", "Model Exchange");
    refused(&mut me, Call3::DoStep { ccp: Ccp::Off(0.0), h: 0.1 }, "Co-Simulation", "Model Exchange");
    assert_eq!(me.apply(&Call3::UpdateDiscreteStates), OK);
    assert_eq!(me.apply(&Call3::EnterContinuousTimeMode), OK);
    assert_eq!(me.apply(&Call3::EulerStep(1e-3)), OK);
    me.finish();

    let mut cs = Driver3::new(Kind3::CoSimulation { event_mode: true, early_return: true });
    assert_eq!((cs.apply(&start), cs.apply(&Call3::Exit)), (OK, OK));
    refused(&mut cs, Call3::EnterContinuousTimeMode, "Model Exchange", "Co-Simulation");
    refused(&mut cs, Call3::SetTime(0.5), "Model Exchange", "Co-Simulation");
    assert_eq!(cs.apply(&Call3::EnterStepMode), OK);
    refused(&mut cs, Call3::CompletedIntegratorStep, "Model Exchange", "Co-Simulation");
    assert_eq!(cs.apply(&Call3::Run(20)), OK);
    assert!(cs.messages().iter().all(|m| !m.2.contains("internal")));
    cs.finish();
}
