//! The FMI 2.0 C API refuses what is wrong with an error and a message, never
//! a crash: parameter domains through the FMU, NaN inputs, calls in the wrong
//! state, NULL arguments, bad instantiation, unknown or mistyped value
//! references, bad step sizes, a huge step.

#![allow(unused_imports)]

use super::harness::*;
use super::*;

// ---------------------------------------------------------------------------
// 1. Parameter domains through the FMU: fmi2Error and one log line
// ---------------------------------------------------------------------------

#[derive(Clone, Copy, Debug)]
pub(crate) enum Value {
    R(f64),
    I(i32),
}

impl Value {
    fn set(self, f: &Fmu, name: &str) -> fmi2_status::S {
        match self {
            Value::R(x) => f.set_real(name, x),
            Value::I(i) => f.set_integer(name, i),
        }
    }
    /// As the FMU's message prints it (`domains::shown`: -1e-300, not 300 digits).
    fn text(self) -> String {
        match self {
            Value::R(x) => super::domains::shown(x),
            Value::I(i) => format!("{i}"),
        }
    }
}

pub(crate) mod fmi2_status {
    pub type S = fmi_sys::fmi2::fmi2Status;
}

/// Where an out-of-domain value is refused.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum RefusedAt {
    /// fmi2SetReal/fmi2SetInteger: the value alone is invalid (not finite, not an item).
    Set,
    /// fmi2ExitInitializationMode: the parameter set is checked as a whole.
    Exit,
}

/// One case: extra settings that make the rest consistent, the variable
/// and its value, and where it must be refused (None: accepted).
pub(crate) struct DomainCase {
    extra: Vec<(&'static str, Value)>,
    name: &'static str,
    value: Value,
    refused: Option<RefusedAt>,
}

pub(crate) fn domain_cases() -> Vec<DomainCase> {
    use RefusedAt::*;
    use Value::*;
    let mut v = Vec::new();
    let mut case = |extra: Vec<(&'static str, Value)>, name, value, refused| v.push(DomainCase { extra, name, value, refused });
    for name in ["J1", "J2", "k", "wn", "brake.c1", "brake.c2", "motor.b0"] {
        case(vec![], name, R(0.0), Some(Exit));
        case(vec![], name, R(-1.0), Some(Exit));
        case(vec![], name, R(1e-9), None);
    }
    for name in ["c", "brake.Mmax", "brake.Mhold"] {
        case(vec![], name, R(-1e-300), Some(Exit));
        case(vec![], name, R(0.0), None);
    }
    case(vec![], "motor.b1", R(1e-300), Some(Exit));
    case(vec![], "motor.b1", R(0.0), None);
    case(vec![], "motor.sn", R(-1e-300), Some(Exit));
    case(vec![], "motor.sn", R(1.0), Some(Exit));
    case(vec![], "motor.sn", R(0.0), None);
    case(vec![], "motor.sn", R(0.999), None);
    case(vec![], "motor.sb", R(0.0), Some(Exit));
    case(vec![], "motor.sb", R(1.0), Some(Exit));
    let (sb_lo, sb_hi) = (1e-9, next_down(1.0));
    case(vec![("motor.Mst", R(0.5 * mst_pole(sb_lo, 19.11)))], "motor.sb", R(sb_lo), None);
    case(vec![("motor.Mst", R(0.5 * mst_pole(sb_hi, 19.11)))], "motor.sb", R(sb_hi), None);
    case(vec![], "motor.Mst", R(0.0), Some(Exit));
    case(vec![], "motor.Mst", R(19.11), Some(Exit)); // = Mbd
    case(vec![], "motor.Mst", R(mst_pole(0.4, 19.11) * (1.0 + 1e-9)), Some(Exit)); // |a1| = 2 sb
    case(vec![], "motor.Mst", R(mst_pole(0.4, 19.11) * (1.0 - 1e-9)), None);
    case(vec![], "motor.Mst", R(1e-9), None);
    case(vec![], "motor.Mbd", R(0.0), Some(Exit));
    for name in ["J1", "k", "c", "M1", "M2", "w0", "wn", "motor.sb", "brake.Mmax", "brake.c2"] {
        for x in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            case(vec![], name, R(x), Some(Set));
        }
    }
    for name in ["M1", "M2", "w0"] {
        case(vec![], name, R(-1e6), None);
    }
    for (name, n) in [("loadCase", 3), ("direction", 2), ("drive", 4), ("brake.law", 2)] {
        case(vec![], name, I(0), Some(Set));
        case(vec![], name, I(n + 1), Some(Set));
        case(vec![], name, I(i32::MIN), Some(Set));
        for i in 1..=n {
            case(vec![], name, I(i), None);
        }
    }
    v
}

#[test]
pub(crate) fn fmu_refuses_every_out_of_domain_parameter_with_one_clear_log_line() {
    for c in domain_cases() {
        let what = format!("{} = {} (with {:?})", c.name, c.value.text(), c.extra);
        let f = Fmu::new();
        for (n, x) in &c.extra {
            assert_eq!(x.set(&f, n), OK, "{what}: {n}");
        }
        assert_eq!(f.setup(None), OK);
        assert_eq!(f.enter(), OK);
        let set = c.value.set(&f, c.name);
        let exit = if set == OK { f.exit() } else { OK };
        let errors: Vec<_> = harness::errors(&f.messages()).into_iter().cloned().collect();
        match c.refused {
            None => {
                assert_eq!((set, exit), (OK, OK), "{what}: refused inside the domain: {errors:?}");
                assert!(errors.is_empty(), "{what}: {errors:?}");
                assert_eq!(f.step(0.0, 0.01), OK, "{what}: a valid set runs");
            }
            Some(at) => {
                let status = if at == RefusedAt::Set { set } else { exit };
                assert_eq!(status, ERROR, "{what}: refused at {at:?}");
                if at == RefusedAt::Exit {
                    assert_eq!(set, OK, "{what}: alone the value is fine, the set is checked at exit");
                }
                assert_eq!(errors.len(), 1, "{what}: exactly one error line: {errors:?}");
                let line = &errors[0].text;
                assert!(line.contains(c.name), "{what}: the line names the variable: {line}");
                assert!(line.contains(&c.value.text()), "{what}: the line gives the value: {line}");
                assert!(line.len() < 400, "{what}: a line of {} characters: {line}", line.len());
                let rule = ["must be", "need", "not an item", "refused: parameters and inputs must be finite"];
                assert!(rule.iter().any(|r| line.contains(r)), "{what}: the line states the rule: {line}");
                assert_eq!(errors[0].category, "logStatusError");
            }
        }
        drop(f); // freed cleanly in whatever state the refusal left
    }
}

/// After a refusal at fmi2ExitInitializationMode the instance is in Error:
/// fmi2Reset brings it back to a fresh start, and fmi2FreeInstance works.
#[test]
pub(crate) fn fmu_recovers_from_refused_parameters_by_reset() {
    let f = Fmu::new();
    assert_eq!(f.set_real("k", -1.0), OK);
    assert_eq!(f.setup(None), OK);
    assert_eq!(f.enter(), OK);
    assert_eq!(f.exit(), ERROR);
    assert_eq!(f.step(0.0, 0.1), ERROR, "no step in Error");
    // SAFETY: a live instance.
    assert_eq!(unsafe { harness::fmi2Reset(f.c) }, OK);
    assert_eq!(f.setup(None), OK);
    assert_eq!(f.enter(), OK);
    assert_eq!(f.real("k"), 2.5, "reset restores the start values");
    assert_eq!(f.exit(), OK);
    assert_eq!(f.step(0.0, 0.1), OK);
}

// ---------------------------------------------------------------------------
// 2. A NaN or infinite input is refused and changes nothing
// ---------------------------------------------------------------------------

/// A run of the external drive with a load step, from 0 to 2 s in 0.1 s
/// steps; `poke` is called at 1 s.
pub(crate) fn input_run(poke: impl Fn(&Fmu)) -> Vec<Vec<u64>> {
    let f = Fmu::new();
    assert_eq!(f.set_integer("drive", 4), OK);
    assert_eq!(f.set_real("driveTorque", 12.0), OK);
    f.init(Some(1e-8));
    let mut t = 0.0;
    let mut trace = Vec::new();
    for n in 1..=20 {
        if n == 11 {
            poke(&f);
        }
        if n == 15 {
            assert_eq!(f.set_real("loadTorque", 2.0), OK);
        }
        assert_eq!(f.step(t, 0.1), OK);
        t += 0.1;
        trace.push(f.outputs());
    }
    trace
}

#[test]
pub(crate) fn non_finite_inputs_are_refused_and_the_run_goes_on_as_if_nothing_happened() {
    let reference = input_run(|_| {});
    for name in ["driveTorque", "loadTorque"] {
        for x in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, -f64::NAN] {
            let trace = input_run(|f| {
                let before = (f.outputs(), f.real(name));
                f.take_messages();
                assert_eq!(f.set_real(name, x), ERROR, "{name} = {x}");
                let m = f.take_messages();
                assert_eq!(harness::errors(&m).len(), 1, "{m:?}");
                assert!(m[0].text.contains(name) && m[0].text.contains(&format!("{x}")), "{m:?}");
                assert_eq!((f.outputs(), f.real(name)), before, "{name} = {x}: nothing changed");
                // In a batch with a valid value first: all or nothing.
                let vrs = [harness::vr("loadTorque"), harness::vr(name)];
                let xs = [5.0, x];
                // SAFETY: two value references, two values.
                assert_eq!(unsafe { harness::fmi2SetReal(f.c, vrs.as_ptr(), 2, xs.as_ptr()) }, ERROR);
                assert_eq!(f.outputs(), before.0, "the batch changed nothing");
            });
            assert_eq!(trace, reference, "{name} = {x}: the run continues bit for bit");
        }
    }
}

// ---------------------------------------------------------------------------
// 3. API misuse: an error and a message, never a crash
// ---------------------------------------------------------------------------

/// The last message, which must be an error naming `function`.
pub(crate) fn assert_error_logged(f: &Fmu, function: &str, what: &str) {
    let m = f.take_messages();
    let last = m.last().unwrap_or_else(|| panic!("{what}: no message"));
    assert_eq!(last.status, ERROR, "{what}: {last:?}");
    assert!(last.text.starts_with(function), "{what}: the message names {function}: {}", last.text);
}

#[test]
pub(crate) fn calls_in_the_wrong_state_are_errors_with_a_message() {
    use super::harness::*;
    let f = Fmu::new();
    // SAFETY: a live instance throughout; arrays of the lengths passed.
    unsafe {
        // Instantiated.
        assert_eq!(fmi2DoStep(f.c, 0.0, 0.1, 0), ERROR);
        assert_error_logged(&f, "fmi2DoStep", "doStep before initialization");
        assert_eq!(fmi2ExitInitializationMode(f.c), ERROR);
        assert_error_logged(&f, "fmi2ExitInitializationMode", "exit before enter");
        assert_eq!(fmi2Terminate(f.c), ERROR);
        assert_error_logged(&f, "fmi2Terminate", "terminate before initialization");
        let mut x = 0.0;
        assert_eq!(fmi2GetReal(f.c, &vr("J1"), 1, &mut x), ERROR);
        assert_error_logged(&f, "fmi2GetReal", "get in Instantiated");
        // InitializationMode.
        assert_eq!(f.enter(), OK);
        assert_eq!(f.enter(), ERROR);
        assert_error_logged(&f, "fmi2EnterInitializationMode", "enter twice");
        assert_eq!(f.setup(None), ERROR);
        assert_error_logged(&f, "fmi2SetupExperiment", "setup in InitializationMode");
        assert_eq!(fmi2DoStep(f.c, 0.0, 0.1, 0), ERROR);
        assert_error_logged(&f, "fmi2DoStep", "doStep in InitializationMode");
        // StepComplete.
        assert_eq!(f.exit(), OK);
        assert_eq!(f.exit(), ERROR);
        assert_error_logged(&f, "fmi2ExitInitializationMode", "exit twice");
        assert_eq!(f.set_real("J1", 1.0), ERROR);
        assert_error_logged(&f, "fmi2SetReal", "fixed parameter after initialization");
        assert_eq!(f.set_integer("loadCase", 2), ERROR);
        assert_error_logged(&f, "fmi2SetInteger", "fixed enumeration after initialization");
        assert_eq!(fmi2CancelStep(f.c), ERROR);
        assert_error_logged(&f, "fmi2CancelStep", "cancel without a step");
        assert_eq!(f.set_real("springTorque", 1.0), ERROR);
        assert_error_logged(&f, "fmi2SetReal", "set an output");
        assert_eq!(f.set_real("omega", 1.0), ERROR);
        assert_error_logged(&f, "fmi2SetReal", "set a calculated parameter");
        // Terminated.
        assert_eq!(f.step(0.0, 0.1), OK);
        assert_eq!(fmi2Terminate(f.c), OK);
        assert_eq!(f.step(0.1, 0.1), ERROR);
        assert_error_logged(&f, "fmi2DoStep", "doStep after terminate");
        assert_eq!(f.set_real("loadTorque", 1.0), ERROR);
        assert_error_logged(&f, "fmi2SetReal", "set after terminate");
        assert!(f.real("springTorque").is_finite(), "outputs stay readable");
    }
}

#[test]
pub(crate) fn a_null_instance_is_an_error_for_every_function() {
    use super::harness::*;
    use std::ptr::null_mut as nul;
    let c: fmi2Component = nul();
    let (vr, mut x, mut i, mut s) = ([1u32], [0.0], [0], [std::ptr::null::<std::ffi::c_char>()]);
    let mut st: fmi2FMUstate = nul();
    let mut size = 0usize;
    let mut status = OK;
    let bytes = [0u8; 16];
    // SAFETY: a NULL instance is allowed by the contract; the arrays are valid.
    unsafe {
        let all = [
            fmi2SetDebugLogging(c, 1, 0, std::ptr::null()),
            fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0),
            fmi2EnterInitializationMode(c),
            fmi2ExitInitializationMode(c),
            fmi2Terminate(c),
            fmi2Reset(c),
            fmi2GetReal(c, vr.as_ptr(), 1, x.as_mut_ptr()),
            fmi2GetInteger(c, vr.as_ptr(), 1, i.as_mut_ptr()),
            fmi2GetBoolean(c, vr.as_ptr(), 1, i.as_mut_ptr()),
            fmi2GetString(c, vr.as_ptr(), 1, s.as_mut_ptr()),
            fmi2SetReal(c, vr.as_ptr(), 1, x.as_ptr()),
            fmi2SetInteger(c, vr.as_ptr(), 1, i.as_ptr()),
            fmi2SetBoolean(c, vr.as_ptr(), 1, i.as_ptr()),
            fmi2SetString(c, vr.as_ptr(), 1, s.as_ptr()),
            fmi2GetFMUstate(c, &mut st),
            fmi2SetFMUstate(c, st),
            fmi2FreeFMUstate(c, &mut st),
            fmi2SerializedFMUstateSize(c, st, &mut size),
            fmi2SerializeFMUstate(c, st, bytes.as_ptr().cast_mut().cast(), 16),
            fmi2DeSerializeFMUstate(c, bytes.as_ptr().cast(), 16, &mut st),
            fmi2GetDirectionalDerivative(c, vr.as_ptr(), 1, vr.as_ptr(), 1, x.as_ptr(), x.as_mut_ptr()),
            fmi2SetRealInputDerivatives(c, vr.as_ptr(), 1, i.as_ptr(), x.as_ptr()),
            fmi2GetRealOutputDerivatives(c, vr.as_ptr(), 1, i.as_ptr(), x.as_mut_ptr()),
            fmi2DoStep(c, 0.0, 0.1, 0),
            fmi2CancelStep(c),
            fmi2GetStatus(c, fmi2StatusKind_fmi2DoStepStatus, &mut status),
            fmi2GetRealStatus(c, fmi2StatusKind_fmi2LastSuccessfulTime, x.as_mut_ptr()),
            fmi2GetIntegerStatus(c, fmi2StatusKind_fmi2DoStepStatus, i.as_mut_ptr()),
            fmi2GetBooleanStatus(c, fmi2StatusKind_fmi2Terminated, i.as_mut_ptr()),
            fmi2GetStringStatus(c, fmi2StatusKind_fmi2PendingStatus, s.as_mut_ptr()),
        ];
        for (n, s) in all.iter().enumerate() {
            assert_eq!(*s, ERROR, "function #{n} with c == NULL");
        }
        assert!(st.is_null(), "no state made for a NULL instance");
        fmi2FreeInstance(c); // no-op
        assert_eq!(CStr::from_ptr(fmi2GetVersion()), c"2.0");
        assert_eq!(CStr::from_ptr(fmi2GetTypesPlatform()), c"default");
    }
}

use std::ffi::CStr;

#[test]
pub(crate) fn null_arrays_with_a_length_are_errors_with_a_message() {
    use super::harness::*;
    use std::ptr::{null, null_mut};
    let f = Fmu::new();
    f.init(None);
    let (vr, mut x, mut i, mut s) = ([vr("J1")], [0.0], [0], [null::<std::ffi::c_char>()]);
    // SAFETY: a live instance; the non-NULL arrays hold one element.
    unsafe {
        let cases: [(&str, fmi2Status); 16] = [
            ("fmi2GetReal", fmi2GetReal(f.c, null(), 1, x.as_mut_ptr())),
            ("fmi2GetReal", fmi2GetReal(f.c, vr.as_ptr(), 1, null_mut())),
            ("fmi2GetInteger", fmi2GetInteger(f.c, null(), 1, i.as_mut_ptr())),
            ("fmi2GetInteger", fmi2GetInteger(f.c, vr.as_ptr(), 1, null_mut())),
            ("fmi2GetBoolean", fmi2GetBoolean(f.c, null(), 1, i.as_mut_ptr())),
            ("fmi2GetBoolean", fmi2GetBoolean(f.c, vr.as_ptr(), 1, null_mut())),
            ("fmi2GetString", fmi2GetString(f.c, null(), 1, s.as_mut_ptr())),
            ("fmi2GetString", fmi2GetString(f.c, vr.as_ptr(), 1, null_mut())),
            ("fmi2SetReal", fmi2SetReal(f.c, null(), 1, x.as_ptr())),
            ("fmi2SetReal", fmi2SetReal(f.c, vr.as_ptr(), 1, null())),
            ("fmi2SetInteger", fmi2SetInteger(f.c, null(), 1, i.as_ptr())),
            ("fmi2SetInteger", fmi2SetInteger(f.c, vr.as_ptr(), 1, null())),
            ("fmi2SetBoolean", fmi2SetBoolean(f.c, null(), 1, i.as_ptr())),
            ("fmi2SetBoolean", fmi2SetBoolean(f.c, vr.as_ptr(), 1, null())),
            ("fmi2SetString", fmi2SetString(f.c, null(), 1, s.as_ptr())),
            ("fmi2SetString", fmi2SetString(f.c, vr.as_ptr(), 1, null())),
        ];
        let m = f.take_messages();
        let errors = harness::errors(&m);
        assert_eq!(errors.len(), cases.len(), "one message per refused call: {m:?}");
        for ((name, status), msg) in cases.iter().zip(errors) {
            assert_eq!(*status, ERROR, "{name}");
            assert!(msg.text.starts_with(name) && msg.text.contains("NULL"), "{name}: {}", msg.text);
        }
        // Absurd lengths are refused before anything is read.
        assert_eq!(fmi2GetReal(f.c, vr.as_ptr(), usize::MAX, x.as_mut_ptr()), ERROR);
        assert_eq!(fmi2SetReal(f.c, vr.as_ptr(), isize::MAX as usize / 4 + 1, x.as_ptr()), ERROR);
        // NULL with length 0 asks for nothing.
        assert_eq!(fmi2GetReal(f.c, null(), 0, null_mut()), OK);
        assert_eq!(fmi2SetReal(f.c, null(), 0, null()), OK);
        // Other NULL out-arguments.
        assert_eq!(fmi2GetFMUstate(f.c, null_mut()), ERROR);
        assert_eq!(fmi2GetRealStatus(f.c, fmi2StatusKind_fmi2LastSuccessfulTime, null_mut()), ERROR);
        assert_eq!(fmi2GetBooleanStatus(f.c, fmi2StatusKind_fmi2Terminated, null_mut()), ERROR);
        let mut st: fmi2FMUstate = null_mut();
        assert_eq!(fmi2GetFMUstate(f.c, &mut st), OK);
        assert_eq!(fmi2SerializedFMUstateSize(f.c, st, null_mut()), ERROR);
        assert_eq!(fmi2SerializeFMUstate(f.c, st, null_mut(), 100_000), ERROR);
        assert_eq!(fmi2DeSerializeFMUstate(f.c, null(), 0, null_mut()), ERROR);
        assert_eq!(fmi2FreeFMUstate(f.c, &mut st), OK);
        assert_eq!(fmi2SetDebugLogging(f.c, 1, 1, null()), ERROR);
        let cats = [null::<std::ffi::c_char>()];
        assert_eq!(fmi2SetDebugLogging(f.c, 1, 1, cats.as_ptr()), ERROR, "a NULL category");
        let m = f.take_messages();
        assert_eq!(harness::errors(&m).len(), 10, "each refusal logged: {m:?}");
    }
    assert_eq!(f.step(0.0, 0.1), OK, "still usable");
}

#[test]
pub(crate) fn instantiate_refuses_bad_arguments_and_says_why_when_it_can() {
    use super::harness::*;
    use std::ptr::null;
    let guid = &description().guid;
    // SAFETY: valid strings and callbacks, or NULL where the test says.
    unsafe {
        // NULL callbacks, or callbacks without a logger: NULL, nothing to say it with.
        assert!(fmi2Instantiate(c"a".as_ptr(), fmi2Type_fmi2CoSimulation, guid.as_ptr(), null(), null(), 0, 0).is_null());
        let no_logger = fmi2CallbackFunctions { logger: None, allocateMemory: None, freeMemory: None, stepFinished: None, componentEnvironment: std::ptr::null_mut() };
        assert!(fmi2Instantiate(c"a".as_ptr(), fmi2Type_fmi2CoSimulation, guid.as_ptr(), null(), &no_logger, 0, 0).is_null());
    }
    let refused = |name: &CStr, ty: fmi2Type, guid: &CStr, expect: &str| {
        let log = Fmu::try_new(name, ty, guid).map(|_| ()).expect_err(expect);
        let m = log.messages.lock().unwrap().clone();
        assert_eq!(m.len(), 1, "{expect}: {m:?}");
        assert_eq!(m[0].status, ERROR);
        assert!(m[0].text.starts_with("fmi2Instantiate") && m[0].text.contains(expect), "{}", m[0].text);
    };
    refused(c"a", fmi2Type_fmi2CoSimulation, c"{00000000-0000-0000-0000-000000000000}", "{00000000-0000-0000-0000-000000000000}");
    refused(c"a", fmi2Type_fmi2CoSimulation, c"", "does not match");
    // Model Exchange is served by the same binary (tests/python/test_model_exchange.py).
    assert!(Fmu::try_new(c"a", fmi2Type_fmi2ModelExchange, guid).is_ok(), "fmi2ModelExchange is accepted");
    refused(c"a", 7, guid, "fmuType 7");
    refused(c"", fmi2Type_fmi2CoSimulation, guid, "instanceName");
    refused(c"  ", fmi2Type_fmi2CoSimulation, guid, "instanceName");
    // NULL name and NULL GUID.
    let log = Box::<harness::Log>::default();
    let cb = callbacks(&log);
    // SAFETY: valid callbacks; NULL strings are what is tested.
    unsafe {
        assert!(fmi2Instantiate(null(), fmi2Type_fmi2CoSimulation, guid.as_ptr(), null(), &*cb, 0, 0).is_null());
        assert!(fmi2Instantiate(c"a".as_ptr(), fmi2Type_fmi2CoSimulation, null(), null(), &*cb, 0, 0).is_null());
    }
    let m = log.messages.lock().unwrap().clone();
    assert_eq!(m.len(), 2, "{m:?}");
    assert!(m[0].text.contains("instanceName") && m[1].text.contains("fmuGUID"), "{m:?}");
}

#[test]
pub(crate) fn unknown_and_wrongly_typed_value_references_are_errors_with_a_message() {
    use super::harness::*;
    let f = Fmu::new();
    f.init(None);
    let unknown = [UNKNOWN_VR];
    let (mut x, mut i) = ([0.0], [0]);
    // SAFETY: one value reference and one slot per call.
    unsafe {
        let calls = [
            ("fmi2GetReal", fmi2GetReal(f.c, unknown.as_ptr(), 1, x.as_mut_ptr())),
            ("fmi2GetInteger", fmi2GetInteger(f.c, unknown.as_ptr(), 1, i.as_mut_ptr())),
            ("fmi2GetBoolean", fmi2GetBoolean(f.c, unknown.as_ptr(), 1, i.as_mut_ptr())),
            ("fmi2SetReal", fmi2SetReal(f.c, unknown.as_ptr(), 1, x.as_ptr())),
            ("fmi2SetInteger", fmi2SetInteger(f.c, unknown.as_ptr(), 1, i.as_ptr())),
            ("fmi2SetBoolean", fmi2SetBoolean(f.c, unknown.as_ptr(), 1, i.as_ptr())),
        ];
        let m = f.take_messages();
        assert_eq!(m.len(), calls.len(), "one message per call: {m:?}");
        for ((name, s), m) in calls.iter().zip(&m) {
            assert_eq!(*s, ERROR, "{name}");
            assert!(m.text.starts_with(name) && m.text.contains(&UNKNOWN_VR.to_string()), "{name}: {m:?}");
        }
        // Every variable through every getter of the other types.
        for v in &description().variables {
            let r = [v.vr];
            let got = [
                (Kind::Real, fmi2GetReal(f.c, r.as_ptr(), 1, x.as_mut_ptr())),
                (Kind::Integer, fmi2GetInteger(f.c, r.as_ptr(), 1, i.as_mut_ptr())),
                (Kind::Boolean, fmi2GetBoolean(f.c, r.as_ptr(), 1, i.as_mut_ptr())),
            ];
            for (kind, s) in got {
                assert_eq!(s == OK, kind == v.kind, "{} through the {kind:?} getter: {s}", v.name);
            }
            let m = f.take_messages();
            assert_eq!(m.len(), 2, "{}: one message per wrong getter: {m:?}", v.name);
            assert!(m.iter().all(|m| m.text.contains(&v.name)), "{m:?}");
        }
    }
}

#[test]
pub(crate) fn bad_step_sizes_and_off_time_communication_points_are_errors_and_change_nothing() {
    let f = Fmu::new();
    f.init(None);
    assert_eq!(f.step(0.0, 0.5), OK);
    let before = f.outputs();
    for (ccp, h, what) in [
        (0.5, 0.0, "zero step"),
        (0.5, -0.1, "negative step"),
        (0.5, f64::NAN, "NaN step"),
        (0.5, f64::INFINITY, "infinite step"),
        (0.5, f64::MIN_POSITIVE * 0.0, "zero step again"),
        (0.0, 0.1, "communication point behind the FMU's time"),
        (0.6, 0.1, "communication point ahead of the FMU's time"),
        (0.5 + 1e-9, 0.1, "communication point 1e-9 ahead"),
        (f64::NAN, 0.1, "NaN communication point"),
        (f64::INFINITY, 0.1, "infinite communication point"),
    ] {
        f.take_messages();
        assert_eq!(f.step(ccp, h), ERROR, "{what}");
        assert_error_logged(&f, "fmi2DoStep", what);
        assert_eq!(f.outputs(), before, "{what}: nothing changed");
        assert_eq!(f.last_time(), 0.5, "{what}");
    }
    assert_eq!(f.step(0.5, 0.5), OK, "still usable");
}

/// 1e6 s in one doStep: the FMU must answer within bounded time, either
/// with the step done or refused with a message (it is refused: the step
/// budget, 2e6 internal steps, ends it at t = 2.6e5 s with fmi2Discard).
#[test]
pub(crate) fn a_huge_step_completes_or_is_refused_clearly_within_bounded_time() {
    for (tol, h) in [(None, 1e6), (Some(1e-10), 1e6), (None, f64::MAX)] {
        let f = Fmu::new();
        f.init(tol);
        let start = Instant::now();
        let s = f.step(0.0, h);
        let took = start.elapsed();
        let m = f.take_messages();
        eprintln!("doStep(0, {h:e}) at tol {tol:?}: status {s} after {took:.2?}; {:?}", m.last().map(|m| &m.text));
        // Release mode (the test command): ~1 s. Unoptimised builds are ~50 times slower.
        let bound = Duration::from_secs(if cfg!(debug_assertions) { 600 } else { 30 });
        assert!(took < bound, "{took:?}");
        match s {
            harness::OK => assert_eq!(f.last_time(), h),
            harness::DISCARD | ERROR => {
                assert!(m.last().is_some_and(|m| m.status == s && m.text.contains("fmi2DoStep")), "{m:?}");
                let reached = f.last_time();
                assert!(reached > 0.0 && reached < h, "fmi2LastSuccessfulTime = {reached}");
            }
            other => panic!("status {other}"),
        }
    }
}
