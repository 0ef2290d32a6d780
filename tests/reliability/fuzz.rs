//! Fuzzing the C API: random call sequences with random arguments.

#![allow(unused_imports)]

use super::harness::*;
use super::*;

use super::harness::{self as capi, *};
use movable_bridge_powertrain::fmi2::model_exchange::*;
use proptest::prelude::*;
use std::ffi::c_void;
use std::ptr::{null, null_mut};

/// A value reference: one of the model's (by index) or one it does not have.
#[derive(Clone, Copy, Debug)]
pub enum Vr {
    Known(usize),
    Unknown(u32),
}

impl Vr {
    pub(crate) fn raw(self) -> u32 {
        match self {
            Vr::Known(i) => {
                let v = &description().variables;
                v[i % v.len()].vr
            }
            Vr::Unknown(x) => x,
        }
    }
}

#[derive(Clone, Copy, Debug)]
pub enum Ccp {
    /// The FMU's own time: fmi2LastSuccessfulTime, or FMI 3.0's variable
    /// `time` (0 where it cannot be read).
    Current,
    Off(f64),
}

#[derive(Clone, Debug)]
pub enum Call {
    Setup { tol: Option<f64>, start: f64, stop: Option<f64> },
    Enter,
    Exit,
    Terminate,
    Reset,
    SetReal(Vec<(Vr, f64)>),
    SetInteger(Vr, i32),
    SetBoolean(Vr, i32),
    GetReal(Vec<Vr>),
    GetInteger(Vr),
    GetBoolean(Vr),
    GetString(Vr),
    DoStep { ccp: Ccp, h: f64 },
    GetState(Option<usize>),
    SetState(usize),
    FreeState(usize),
    Serialize(usize),
    Deserialize { blob: usize, flip: Option<(usize, u8)>, cut: Option<usize> },
    Status(u32, u8),
    DebugLogging(bool, Option<&'static str>),
    Cancel,
    Derivatives,
    NullArgs(u8),
    /// Model Exchange (refused in a Co-Simulation instance).
    SetTime(f64),
    SetStates(Vec<f64>),
    /// The importer's explicit Euler step of `h` from the current states.
    EulerStep(f64),
    GetArrays(u8),
    EnterEventMode,
    NewDiscreteStates,
    EnterContinuousTimeMode,
    CompletedIntegratorStep,
}

pub(crate) fn vr() -> impl Strategy<Value = Vr> {
    prop_oneof![8 => (0usize..1000).prop_map(Vr::Known), 1 => prop_oneof![Just(0u32), Just(99), Just(u32::MAX), any::<u32>()].prop_map(Vr::Unknown)]
}

pub(crate) fn real() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => -50.0..50.0f64,
        1 => Just(0.0),
        1 => Just(-1.0),
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
        // Not 1e-6 or 1e6: a damping c = 1e6 is so stiff that every step
        // spends the whole step budget (0.6 s) before fmi2Discard, which
        // is right but makes a slow fuzzer (tested on its own above).
        1 => Just(1e-3),
        1 => Just(1e3),
        1 => Just(0.4),
    ]
}

pub(crate) fn step() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => prop_oneof![Just(1e-3), Just(0.01), Just(0.1), Just(0.5), Just(1.0)],
        1 => 0.0..3.0f64,
        1 => prop_oneof![Just(0.0), Just(-0.1), Just(f64::NAN), Just(f64::INFINITY), Just(1e-300), Just(-0.0)],
    ]
}

pub fn call() -> impl Strategy<Value = Call> {
    prop_oneof![
        2 => (proptest::option::of(prop_oneof![Just(1e-6), Just(1e-9), Just(0.0), Just(-1.0), Just(1e-20), Just(f64::NAN)]),
              prop_oneof![Just(0.0), Just(1.0), Just(-5.0), Just(f64::NAN)],
              proptest::option::of(prop_oneof![Just(10.0), Just(0.5), Just(-1.0), Just(f64::INFINITY)]))
            .prop_map(|(tol, start, stop)| Call::Setup { tol, start, stop }),
        3 => Just(Call::Enter),
        3 => Just(Call::Exit),
        1 => Just(Call::Terminate),
        1 => Just(Call::Reset),
        6 => proptest::collection::vec((vr(), real()), 1..4).prop_map(Call::SetReal),
        3 => (vr(), prop_oneof![-1..6i32, Just(i32::MIN), Just(i32::MAX)]).prop_map(|(v, x)| Call::SetInteger(v, x)),
        2 => (vr(), prop_oneof![Just(0), Just(1), Just(-7), Just(i32::MAX)]).prop_map(|(v, x)| Call::SetBoolean(v, x)),
        3 => proptest::collection::vec(vr(), 1..5).prop_map(Call::GetReal),
        1 => vr().prop_map(Call::GetInteger),
        1 => vr().prop_map(Call::GetBoolean),
        1 => vr().prop_map(Call::GetString),
        8 => (prop_oneof![5 => Just(Ccp::Current), 1 => prop_oneof![Just(0.0), Just(0.1), Just(-1.0), Just(f64::NAN), Just(1e9)].prop_map(Ccp::Off)], step())
            .prop_map(|(ccp, h)| Call::DoStep { ccp, h }),
        2 => proptest::option::of(0usize..4).prop_map(Call::GetState),
        2 => (0usize..4).prop_map(Call::SetState),
        1 => (0usize..4).prop_map(Call::FreeState),
        1 => (0usize..4).prop_map(Call::Serialize),
        2 => (0usize..4, proptest::option::of((any::<usize>(), any::<u8>())), proptest::option::of(any::<usize>()))
            .prop_map(|(blob, flip, cut)| Call::Deserialize { blob, flip, cut }),
        1 => (0u32..6, 0u8..5).prop_map(|(k, t)| Call::Status(k, t)),
        1 => (any::<bool>(), proptest::option::of(prop_oneof![Just("logEvents"), Just("logAll"), Just("logStatusError"), Just("bogus")]))
            .prop_map(|(on, c)| Call::DebugLogging(on, c)),
        1 => Just(Call::Cancel),
        1 => Just(Call::Derivatives),
        1 => (0u8..8).prop_map(Call::NullArgs),
        1 => real().prop_map(Call::SetTime),
        1 => proptest::collection::vec(real(), 3..6).prop_map(Call::SetStates),
        6 => step().prop_map(Call::EulerStep),
        2 => (0u8..8).prop_map(Call::GetArrays),
        2 => Just(Call::EnterEventMode),
        2 => Just(Call::NewDiscreteStates),
        2 => Just(Call::EnterContinuousTimeMode),
        1 => Just(Call::CompletedIntegratorStep),
    ]
}

/// The FMU states a fuzzed instance has handed out and the bytes
/// serialized from them: the same bookkeeping for FMI 2.0 and 3.0, whose
/// states are both opaque pointers and whose OK is 0. Each method takes
/// the FMU's function as a closure.
#[derive(Default)]
pub(crate) struct StateStore {
    states: Vec<*mut c_void>,
    blobs: Vec<Vec<u8>>,
}

impl StateStore {
    /// The `i`-th live state (round robin), or NULL where there is none.
    pub(crate) fn pick(&self, i: usize) -> *mut c_void {
        if self.states.is_empty() {
            null_mut()
        } else {
            self.states[i % self.states.len()]
        }
    }

    /// Get the state into a fresh slot, or into the live state `reuse` picks.
    pub(crate) fn get(&mut self, reuse: Option<usize>, get: impl FnOnce(&mut *mut c_void) -> u32) -> u32 {
        let mut s = reuse.map_or(null_mut(), |i| self.pick(i));
        let fresh = s.is_null();
        let status = get(&mut s);
        if status == 0 && fresh {
            assert!(!s.is_null());
            self.states.push(s);
        }
        status
    }

    /// Free the state `i` picks (a NULL one where there is none).
    pub(crate) fn free(&mut self, i: usize, free: impl FnOnce(&mut *mut c_void) -> u32) -> u32 {
        if self.states.is_empty() {
            return free(&mut null_mut());
        }
        let k = i % self.states.len();
        let mut s = self.states[k];
        let status = free(&mut s);
        if status == 0 {
            assert!(s.is_null());
            self.states.swap_remove(k);
        }
        status
    }

    /// Serialize the state `i` picks: its size, then its bytes, kept.
    pub(crate) fn serialize(
        &mut self,
        i: usize,
        size: impl FnOnce(*mut c_void, &mut usize) -> u32,
        write: impl FnOnce(*mut c_void, &mut [u8]) -> u32,
    ) -> u32 {
        let s = self.pick(i);
        let mut n = 0usize;
        let status = size(s, &mut n);
        if status != 0 {
            return status;
        }
        let mut b = vec![0u8; n];
        let status = write(s, &mut b);
        if status == 0 {
            self.blobs.push(b);
        }
        status
    }

    /// Deserialize kept bytes (40 zeros where none are kept), with one byte
    /// flipped and cut short as asked; a refused state must stay NULL.
    pub(crate) fn deserialize(&mut self, blob: usize, flip: Option<(usize, u8)>, cut: Option<usize>, read: impl FnOnce(&[u8], &mut *mut c_void) -> u32) -> u32 {
        let mut b = if self.blobs.is_empty() { vec![0u8; 40] } else { self.blobs[blob % self.blobs.len()].clone() };
        if let Some((i, x)) = flip {
            if !b.is_empty() {
                let n = b.len();
                b[i % n] ^= x;
            }
        }
        if let Some(n) = cut {
            let l = b.len();
            b.truncate(n % (l + 1));
        }
        let mut s = null_mut();
        let status = read(&b, &mut s);
        if status == 0 {
            self.states.push(s);
        } else {
            assert!(s.is_null(), "a refused state must not be handed out");
        }
        status
    }

    /// The live states, for the end of a sequence.
    pub(crate) fn drain(&mut self) -> Vec<*mut c_void> {
        std::mem::take(&mut self.states)
    }
}

/// The importer's explicit Euler step of `h` from the states `get_states`
/// reads, along the derivatives `get_derivatives` reads, to `*time + h`
/// (set by `set_time`, then the new states by `set_states`): the first
/// status of `get_states`, `get_derivatives` and `set_time` that is not OK
/// (all three are called), or that of `set_states`.
pub(crate) fn euler_step(
    time: &mut f64,
    h: f64,
    get_states: impl FnOnce(&mut [f64; 4]) -> u32,
    get_derivatives: impl FnOnce(&mut [f64; 4]) -> u32,
    set_time: impl FnOnce(f64) -> u32,
    set_states: impl FnOnce(&[f64]) -> u32,
) -> u32 {
    let (mut x, mut dx) = ([0.0; 4], [0.0; 4]);
    for status in [get_states(&mut x), get_derivatives(&mut dx), set_time(*time + h)] {
        if status != 0 {
            return status;
        }
    }
    *time += h;
    let x1: Vec<f64> = x.iter().zip(&dx).map(|(a, d)| a + h * d).collect();
    set_states(&x1)
}

/// Which status categories the importer has left on (all, at first): a
/// status whose category is off has no message to send. Statuses by number,
/// the same in FMI 2.0 and 3.0: 1 Warning, 2 Discard, 3 Error.
pub(crate) struct Categories([bool; 3]);

impl Categories {
    pub(crate) fn all_on() -> Self {
        Categories([true; 3])
    }

    /// After an accepted SetDebugLogging(`on`, `category`; None for all).
    pub(crate) fn set(&mut self, on: bool, category: Option<&str>) {
        for (k, name) in ["logStatusWarning", "logStatusDiscard", "logStatusError"].into_iter().enumerate() {
            if matches!(category, None | Some("logAll")) || category == Some(name) {
                self.0[k] = on;
            }
        }
    }

    /// Whether a call that answered `status` must have logged a message of it.
    pub(crate) fn must_log(&self, status: u32) -> bool {
        (1..=3).contains(&status) && self.0[status as usize - 1]
    }
}

/// An instance, the FMU states taken from it and serialized blobs.
pub struct Driver {
    pub f: Fmu,
    store: StateStore,
    /// Model Exchange: the time last set.
    time: f64,
    model_exchange: bool,
}

/// Whether a call belongs to Model Exchange (true) or Co-Simulation
/// (false) alone: the other interface's instances must refuse it.
fn interface_of(call: &Call) -> Option<bool> {
    match call {
        Call::DoStep { .. } | Call::Cancel => Some(false),
        Call::SetTime(_)
        | Call::SetStates(_)
        | Call::EulerStep(_)
        | Call::EnterEventMode
        | Call::NewDiscreteStates
        | Call::EnterContinuousTimeMode
        | Call::CompletedIntegratorStep => Some(true),
        _ => None,
    }
}

impl Driver {
    pub fn new() -> Driver {
        Driver { f: Fmu::new(), store: StateStore::default(), time: 0.0, model_exchange: false }
    }

    /// An instance for Model Exchange.
    pub fn model_exchange() -> Driver {
        let f = Fmu::try_new(c"reliability-me", fmi2Type_fmi2ModelExchange, &description().guid).expect("fmi2Instantiate");
        Driver { f, store: StateStore::default(), time: 0.0, model_exchange: true }
    }

    /// One call; its status. Asserts what an OK answer must hold, and that
    /// the other interface's functions are refused.
    pub fn apply(&mut self, call: &Call) -> fmi2Status {
        let s = self.call(call);
        if interface_of(call).is_some_and(|me| me != self.model_exchange) {
            assert_eq!(s, ERROR, "{call:?} on a{} instance", if self.model_exchange { " Model Exchange" } else { " Co-Simulation" });
        }
        s
    }

    fn call(&mut self, call: &Call) -> fmi2Status {
        let c = self.f.c;
        // SAFETY: `c` is live; every array passed holds the count passed;
        // states are this FMU's (or NULL), freed only through FreeState.
        unsafe {
            match call {
                Call::Setup { tol, start, stop } => {
                    fmi2SetupExperiment(c, tol.is_some().into(), tol.unwrap_or(0.0), *start, stop.is_some().into(), stop.unwrap_or(0.0))
                }
                Call::Enter => fmi2EnterInitializationMode(c),
                Call::Exit => fmi2ExitInitializationMode(c),
                Call::Terminate => fmi2Terminate(c),
                Call::Reset => fmi2Reset(c),
                Call::SetReal(pairs) => {
                    let vrs: Vec<u32> = pairs.iter().map(|(v, _)| v.raw()).collect();
                    let xs: Vec<f64> = pairs.iter().map(|(_, x)| *x).collect();
                    fmi2SetReal(c, vrs.as_ptr(), vrs.len(), xs.as_ptr())
                }
                Call::SetInteger(v, x) => fmi2SetInteger(c, &v.raw(), 1, x),
                Call::SetBoolean(v, x) => fmi2SetBoolean(c, &v.raw(), 1, x),
                Call::GetReal(vs) => {
                    let vrs: Vec<u32> = vs.iter().map(|v| v.raw()).collect();
                    let mut xs = vec![f64::NAN; vrs.len()];
                    let s = fmi2GetReal(c, vrs.as_ptr(), vrs.len(), xs.as_mut_ptr());
                    if s == OK {
                        assert!(xs.iter().all(|x| x.is_finite()), "fmi2GetReal gave a non-finite value: {vrs:?} -> {xs:?}");
                    }
                    s
                }
                Call::GetInteger(v) => fmi2GetInteger(c, &v.raw(), 1, &mut 0),
                Call::GetBoolean(v) => fmi2GetBoolean(c, &v.raw(), 1, &mut 0),
                Call::GetString(v) => {
                    let mut s: fmi2String = null();
                    fmi2GetString(c, &v.raw(), 1, &mut s)
                }
                Call::DoStep { ccp, h } => {
                    let t = match ccp {
                        Ccp::Current => {
                            let mut t = 0.0;
                            let s = fmi2GetRealStatus(c, fmi2StatusKind_fmi2LastSuccessfulTime, &mut t);
                            if s == OK {
                                t
                            } else {
                                0.0
                            }
                        }
                        Ccp::Off(t) => *t,
                    };
                    fmi2DoStep(c, t, *h, 0)
                }
                Call::GetState(reuse) => self.store.get(*reuse, |s| fmi2GetFMUstate(c, s)),
                Call::SetState(i) => fmi2SetFMUstate(c, self.store.pick(*i)),
                Call::FreeState(i) => self.store.free(*i, |s| fmi2FreeFMUstate(c, s)),
                Call::Serialize(i) => self.store.serialize(
                    *i,
                    |s, n| fmi2SerializedFMUstateSize(c, s, n),
                    |s, b| fmi2SerializeFMUstate(c, s, b.as_mut_ptr().cast(), b.len()),
                ),
                Call::Deserialize { blob, flip, cut } => {
                    self.store.deserialize(*blob, *flip, *cut, |b, s| fmi2DeSerializeFMUstate(c, b.as_ptr().cast(), b.len(), s))
                }
                Call::Status(kind, ty) => match ty {
                    0 => fmi2GetStatus(c, *kind, &mut 0),
                    1 => fmi2GetRealStatus(c, *kind, &mut 0.0),
                    2 => fmi2GetIntegerStatus(c, *kind, &mut 0),
                    3 => fmi2GetBooleanStatus(c, *kind, &mut 0),
                    _ => fmi2GetStringStatus(c, *kind, &mut null()),
                },
                Call::DebugLogging(on, cat) => match cat {
                    None => fmi2SetDebugLogging(c, (*on).into(), 0, null()),
                    Some(name) => {
                        let n = std::ffi::CString::new(*name).unwrap();
                        let cats = [n.as_ptr()];
                        fmi2SetDebugLogging(c, (*on).into(), 1, cats.as_ptr())
                    }
                },
                Call::Cancel => fmi2CancelStep(c),
                Call::Derivatives => {
                    let (v, o, mut x) = ([capi::vr("springTorque")], [1], [0.0]);
                    let a = fmi2GetDirectionalDerivative(c, v.as_ptr(), 1, v.as_ptr(), 1, x.as_ptr(), x.as_mut_ptr());
                    let b = fmi2GetRealOutputDerivatives(c, v.as_ptr(), 1, o.as_ptr(), x.as_mut_ptr());
                    let d = fmi2SetRealInputDerivatives(c, [capi::vr("loadTorque")].as_ptr(), 1, o.as_ptr(), x.as_ptr());
                    assert!(valid_status(a) && valid_status(b));
                    d
                }
                Call::NullArgs(which) => match which {
                    0 => fmi2GetReal(c, null(), 3, null_mut()),
                    1 => fmi2SetReal(c, [1u32].as_ptr(), 1, null()),
                    2 => fmi2GetFMUstate(c, null_mut()),
                    3 => fmi2DeSerializeFMUstate(c, null(), 9, null_mut()),
                    4 => fmi2SerializedFMUstateSize(c, null_mut(), null_mut()),
                    5 => fmi2SetInteger(c, null(), 2, null()),
                    6 => fmi2GetRealStatus(c, fmi2StatusKind_fmi2LastSuccessfulTime, null_mut()),
                    _ => fmi2SetDebugLogging(c, 1, 4, null()),
                },
                Call::SetTime(t) => {
                    let s = fmi2SetTime(c, *t);
                    if s == OK {
                        self.time = *t;
                    }
                    s
                }
                Call::SetStates(x) => fmi2SetContinuousStates(c, x.as_ptr(), x.len()),
                Call::EulerStep(h) => euler_step(
                    &mut self.time,
                    *h,
                    |x| fmi2GetContinuousStates(c, x.as_mut_ptr(), 4),
                    |dx| fmi2GetDerivatives(c, dx.as_mut_ptr(), 4),
                    |t| fmi2SetTime(c, t),
                    |x| fmi2SetContinuousStates(c, x.as_ptr(), x.len()),
                ),
                Call::GetArrays(which) => {
                    let mut out = [f64::NAN; 9];
                    let (s, n) = match which % 4 {
                        0 => (fmi2GetContinuousStates(c, out.as_mut_ptr(), 4), 4),
                        1 => (fmi2GetDerivatives(c, out.as_mut_ptr(), 4), 4),
                        2 => (fmi2GetEventIndicators(c, out.as_mut_ptr(), 9), 9),
                        _ => (fmi2GetNominalsOfContinuousStates(c, out.as_mut_ptr(), 4), 4),
                    };
                    if s == OK {
                        assert!(out[..n].iter().all(|x| x.is_finite()), "call {which}: a non-finite value {out:?}");
                    }
                    // A wrong length: refused.
                    if *which >= 4 {
                        let bad = fmi2GetDerivatives(c, out.as_mut_ptr(), 3);
                        assert!(bad == ERROR, "three derivatives of four: status {bad}");
                    }
                    s
                }
                Call::EnterEventMode => fmi2EnterEventMode(c),
                Call::NewDiscreteStates => {
                    let mut info = fmi2EventInfo::default();
                    fmi2NewDiscreteStates(c, &mut info)
                }
                Call::EnterContinuousTimeMode => fmi2EnterContinuousTimeMode(c),
                Call::CompletedIntegratorStep => {
                    let (mut enter, mut terminate) = (1, 1);
                    let s = fmi2CompletedIntegratorStep(c, 1, &mut enter, &mut terminate);
                    if s == OK {
                        assert_eq!((enter, terminate), (0, 0), "no step event, no termination");
                    }
                    s
                }
            }
        }
    }

    /// Frees every state and the instance.
    pub fn finish(mut self) {
        for mut s in self.store.drain() {
            // SAFETY: a live state of this live instance, freed once.
            let status = unsafe { fmi2FreeFMUstate(self.f.c, &mut s) };
            assert_eq!(status, OK, "every state can be freed");
        }
        drop(self.f);
    }
}

#[test]
pub(crate) fn random_call_sequences_never_crash_always_answer_and_always_free() {
    let start = Instant::now();
    let counts = std::cell::RefCell::new([0usize; 6]);
    let mut r = runner(2000);
    // Half the sequences start from a running instance, to get past the
    // set-up into stepping, states and their bytes; a third of them run an
    // instance for Model Exchange.
    let sequence = (any::<bool>(), prop_oneof![2 => Just(false), 1 => Just(true)], proptest::collection::vec(call(), 1..80));
    let result = r.run(&sequence, |(running, model_exchange, tail)| {
        let mut calls = if running { vec![Call::Setup { tol: None, start: 0.0, stop: None }, Call::Enter, Call::Exit] } else { vec![] };
        if running && model_exchange {
            calls.extend([Call::NewDiscreteStates, Call::EnterContinuousTimeMode]);
        }
        calls.extend(tail);
        let mut d = if model_exchange { Driver::model_exchange() } else { Driver::new() };
        let mut categories = Categories::all_on();
        for (i, call) in calls.iter().enumerate() {
            let before = d.f.messages().len();
            let s = d.apply(call);
            if let (Call::DebugLogging(flag, cat), OK) = (call, s) {
                categories.set(*flag, *cat);
            }
            prop_assert!(capi::valid_status(s), "call {} {:?}: status {}", i, call, s);
            prop_assert_ne!(s, capi::FATAL, "call {} {:?}: fmi2Fatal (a caught panic): {:?}", i, call, d.f.messages().last());
            prop_assert_ne!(s, capi::PENDING, "call {} {:?}: this FMU never runs asynchronously", i, call);
            counts.borrow_mut()[s as usize] += 1;
            if categories.must_log(s) {
                let m = d.f.messages();
                prop_assert!(m.len() > before, "call {} {:?}: status {} without a message", i, call, s);
                prop_assert_eq!(m.last().unwrap().status, s, "call {} {:?}: the message has the call's status", i, call);
            }
        }
        // "internal failure" (a caught panic) or "internal inconsistency": a defect, never an answer.
        prop_assert!(!d.f.messages().iter().any(|m| m.text.contains("internal")), "{:?}", d.f.messages());
        d.finish();
        Ok(())
    });
    let c = counts.borrow();
    eprintln!(
        "random call sequences: {:.2?}; answers: {} OK, {} Warning, {} Discard, {} Error",
        start.elapsed(),
        c[0],
        c[1],
        c[2],
        c[3]
    );
    if let Err(e) = result {
        panic!("{e}");
    }
}
