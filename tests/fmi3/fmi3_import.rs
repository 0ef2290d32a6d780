//! The FMI 3.0 FMU, `target/fmu/fmi3/MovableBridgePowertrain.fmu`, through the
//! `fmi` crate 0.8's FMI 3.0 importer (feature "fmi3"; an importer we did not
//! write), against the FMI 2.0 FMU of the same core through the same crate's
//! FMI 2.0 importer, and against a closed form (issue 11):
//!
//! - the model description as the crate's schema (`fmi-schema`) reads it:
//!   version, token, Co-Simulation capabilities, every FMI 2.0 variable
//!   with its value reference and causality, the states' nominal values;
//! - the three load cases: every output at every communication point equal
//!   to the FMI 2.0 FMU's to 1e-12 relative; the constant-drive peak is
//!   docs/model.md Eq. 67;
//! - early return at the brake-held event (brake held, J1 at rest there) and
//!   the run stepping on exactly;
//! - event mode entered by the master for an emergency stop;
//! - a call in a wrong state is an error.
//!
//! Not through this crate: FMU states (fmi 0.8 compiles its FMI 3.0
//! get/set/serialize state functions out, `#[cfg(false)]`), and the log
//! messages (the crate's logger goes to the `log` facade); FMPy covers both
//! (tests/python/test_fmi3.py).
//!
//! Pack the FMUs first: `cargo build -p packaging --release`. A missing FMU
//! fails. The driver is checked on the Reference FMU BouncingBall when the
//! third-party clients are there (`$FMI_CLIENTS` or `../shared/clients`).

use std::collections::HashMap;
use std::path::PathBuf;

use fmi::fmi2::import::Fmi2Import;
use fmi::fmi2::instance::{CoSimulation as _, Common as _};
use fmi::fmi2::schema::ScalarVariableElement;
use fmi::fmi3::import::Fmi3Import;
use fmi::fmi3::instance::InstanceCS;
use fmi::fmi3::schema::{AbstractVariableTrait, Causality, TypeDefinition, TypedVariableTrait, Variable};
use fmi::fmi3::{CoSimulation, Common, Fmi3Model, GetSet};
use fmi::traits::{FmiImport, FmiInstance};
use fmi::EventFlags;

const TOL: f64 = 1e-8;
const REL: f64 = 1e-12;
const H: f64 = 0.01;

#[path = "../common/mod.rs"]
mod common;
use common::packed_fmu as packed;

fn fmu3() -> PathBuf {
    packed("target/fmu/fmi3/MovableBridgePowertrain.fmu")
}

fn fmu2() -> PathBuf {
    packed("target/fmu/MovableBridgePowertrain.fmu")
}

/// A Reference FMU (FMI 3.0) of the third-party clients, if they are there.
fn reference_fmu3(name: &str) -> Option<PathBuf> {
    let dir = std::env::var_os("FMI_CLIENTS")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/clients"));
    let p = dir.join("reference-fmus/fmi3").join(format!("{name}.fmu"));
    if p.is_file() {
        Some(p)
    } else {
        eprintln!("skipped: Reference FMU {name}.fmu not found (set FMI_CLIENTS or provide ../shared/clients)");
        None
    }
}

/// A parameter or input value, typed by the model description.
#[derive(Clone, Copy, Debug)]
enum V {
    R(f64),
    I(i64),
    B(bool),
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Kind {
    Float64,
    Int32,
    Int64,
    Boolean,
}

// ---------------------------------------------------------------------------
// FMI 3.0 through the fmi crate

struct Slave3 {
    // Field order matters: the instance (and the library it loaded) is
    // dropped before the import removes its temporary directory.
    inst: InstanceCS,
    vars: HashMap<String, (u32, Kind)>,
    t: f64,
    early_returns: Vec<f64>,
    _import: Fmi3Import,
}

fn variables3(imp: &Fmi3Import) -> HashMap<String, (u32, Kind)> {
    imp.model_description()
        .model_variables
        .variables
        .iter()
        .filter_map(|v| {
            let (name, vr, kind) = match v {
                Variable::Float64(x) => (x.name(), x.value_reference(), Kind::Float64),
                Variable::Int32(x) => (x.name(), x.value_reference(), Kind::Int32),
                Variable::Int64(x) => (x.name(), x.value_reference(), Kind::Int64),
                Variable::Boolean(x) => (x.name(), x.value_reference(), Kind::Boolean),
                _ => return None,
            };
            Some((name.to_string(), (vr, kind)))
        })
        .collect()
}

/// The enumeration variables (loadCase, direction, drive, brake.law) that fmi
/// 0.8 does not show when the FMU declares them as FMI 3.0 `<Enumeration>`:
/// their value references from the FMI 2.0 FMU (equal in both, checked by
/// tests/python/test_fmi3.py), accessed as Int64 as FMI 3.0 wants for
/// enumerations.
fn enumerations(vars: &mut HashMap<String, (u32, Kind)>) {
    let imp2: Fmi2Import = fmi::import::from_path(fmu2()).expect("the fmi crate cannot import the FMI 2.0 FMU");
    for sv in imp2.model_description().get_model_variables() {
        if matches!(sv.elem, ScalarVariableElement::Enumeration) && !vars.contains_key(&sv.name) {
            vars.insert(sv.name.clone(), (sv.value_reference, Kind::Int64));
        }
    }
}

impl Slave3 {
    fn new(path: PathBuf, params: &[(&str, V)], early_return: bool, event_mode: bool) -> Self {
        let imp: Fmi3Import = fmi::import::from_path(path).expect("the fmi crate cannot import the FMU");
        let mut vars = variables3(&imp);
        if !params.is_empty() {
            enumerations(&mut vars);
        }
        let inst = imp
            .instantiate_cs("fmi3import", false, true, event_mode, early_return, &[])
            .expect("fmi3InstantiateCoSimulation failed");
        let mut s = Slave3 { inst, vars, t: 0.0, early_returns: vec![], _import: imp };
        for &(n, v) in params {
            s.set(n, v);
        }
        Common::enter_initialization_mode(&mut s.inst, Some(TOL), 0.0, None).expect("fmi3EnterInitializationMode failed");
        Common::exit_initialization_mode(&mut s.inst).expect("fmi3ExitInitializationMode failed");
        if event_mode {
            s.update_discrete_states();
            s.inst.enter_step_mode().expect("fmi3EnterStepMode failed");
        }
        s
    }

    fn var(&self, name: &str) -> (u32, Kind) {
        *self.vars.get(name).unwrap_or_else(|| panic!("no variable {name} in the FMI 3.0 modelDescription"))
    }

    fn set(&mut self, name: &str, v: V) {
        let (vr, kind) = self.var(name);
        let r = match (kind, v) {
            (Kind::Float64, V::R(x)) => self.inst.set_float64(&[vr], &[x]),
            (Kind::Int32, V::I(x)) => self.inst.set_int32(&[vr], &[x as i32]),
            (Kind::Int64, V::I(x)) => self.inst.set_int64(&[vr], &[x]),
            (Kind::Boolean, V::B(x)) => self.inst.set_boolean(&[vr], &[x]),
            _ => panic!("{name}: {v:?} does not fit {kind:?}"),
        };
        r.unwrap_or_else(|e| panic!("setting {name} failed: {e}"));
    }

    fn real(&mut self, name: &str) -> f64 {
        let (vr, kind) = self.var(name);
        assert_eq!(kind, Kind::Float64, "{name}");
        let mut x = [f64::NAN];
        self.inst.get_float64(&[vr], &mut x).unwrap_or_else(|e| panic!("fmi3GetFloat64({name}) failed: {e}"));
        x[0]
    }

    fn boolean(&mut self, name: &str) -> bool {
        let (vr, _) = self.var(name);
        let mut x = [false];
        self.inst.get_boolean(&[vr], &mut x).unwrap_or_else(|e| panic!("fmi3GetBoolean({name}) failed: {e}"));
        x[0]
    }

    fn update_discrete_states(&mut self) {
        let mut flags = EventFlags::default();
        for _ in 0..100 {
            self.inst.update_discrete_states(&mut flags).expect("fmi3UpdateDiscreteStates failed");
            assert!(!flags.terminate_simulation, "terminateSimulation");
            if !flags.discrete_states_need_update {
                return;
            }
        }
        panic!("fmi3UpdateDiscreteStates keeps asking for another update");
    }

    /// Steps to `target`, stepping on after each early return (recorded).
    fn advance_to(&mut self, target: f64, event_mode: bool) {
        loop {
            let (mut event, mut terminate, mut early, mut last) = (false, false, false, f64::NAN);
            self.inst
                .do_step(self.t, target - self.t, true, &mut event, &mut terminate, &mut early, &mut last)
                .unwrap_or_else(|e| panic!("fmi3DoStep({}, {}) failed: {e}", self.t, target - self.t));
            assert!(!terminate, "terminateSimulation at {last}");
            if event {
                assert!(event_mode, "eventHandlingNeeded without eventModeUsed");
                self.inst.enter_event_mode().expect("fmi3EnterEventMode failed");
                self.update_discrete_states();
                self.inst.enter_step_mode().expect("fmi3EnterStepMode failed");
            }
            if !early {
                self.t = target;
                return;
            }
            assert!(last >= self.t && last < target, "early return to {last} outside [{}, {target})", self.t);
            self.t = last;
            self.early_returns.push(last);
        }
    }
}

// ---------------------------------------------------------------------------
// FMI 2.0 through the fmi crate: the reference of the same core

struct Slave2 {
    inst: fmi::fmi2::instance::InstanceCS,
    vars: HashMap<String, (u32, Kind)>,
    t: f64,
    _import: Fmi2Import,
}

impl Slave2 {
    fn new(params: &[(&str, V)]) -> Self {
        let imp: Fmi2Import = fmi::import::from_path(fmu2()).expect("the fmi crate cannot import the FMU");
        let vars = imp
            .model_description()
            .get_model_variables()
            .filter_map(|sv| {
                let kind = match sv.elem {
                    ScalarVariableElement::Real(_) => Kind::Float64,
                    ScalarVariableElement::Integer(_) | ScalarVariableElement::Enumeration => Kind::Int32,
                    ScalarVariableElement::Boolean(_) => Kind::Boolean,
                    ScalarVariableElement::String => return None,
                };
                Some((sv.name.clone(), (sv.value_reference, kind)))
            })
            .collect();
        let inst = imp.instantiate_cs("fmi2reference", false, false).expect("fmi2Instantiate failed");
        let mut s = Slave2 { inst, vars, t: 0.0, _import: imp };
        for &(n, v) in params {
            let (vr, _) = s.vars[n];
            match v {
                V::R(x) => s.inst.set_real(&[vr], &[x]).map(|_| ()),
                V::I(x) => s.inst.set_integer(&[vr], &[x as i32]).map(|_| ()),
                V::B(x) => s.inst.set_boolean(&[vr], &[x as i32]).map(|_| ()),
            }
            .unwrap_or_else(|e| panic!("setting {n} failed: {e}"));
        }
        FmiInstance::enter_initialization_mode(&mut s.inst, Some(TOL), 0.0, None).expect("init failed");
        FmiInstance::exit_initialization_mode(&mut s.inst).expect("exit init failed");
        s
    }

    fn real(&mut self, name: &str) -> f64 {
        let mut x = [f64::NAN];
        self.inst.get_real(&[self.vars[name].0], &mut x).expect("fmi2GetReal failed");
        x[0]
    }

    fn advance_to(&mut self, target: f64) {
        self.inst.do_step(self.t, target - self.t, true).expect("fmi2DoStep failed");
        self.t = target;
    }
}

const REALS: [&str; 10] =
    ["phi1", "phi2", "w1", "w2", "springTorque", "shaftTorque", "motorTorque", "brakeTorque", "peakSpringTorque", "peakTime"];

fn close(what: &str, got: f64, want: f64, scale: f64) {
    assert!((got - want).abs() <= REL * scale.max(want.abs()).max(1e-300), "{what}: {got:e} != {want:e}");
}

/// Both FMUs on the grid i H up to `stop`, with `estop_at` the time of an
/// emergency stop set at a communication point (FMI 3.0: in Event Mode).
fn compare_with_fmi2(params: &[(&str, V)], stop: f64, early_return: bool, estop_at: Option<f64>) -> Slave3 {
    let event_mode = estop_at.is_some();
    let mut s3 = Slave3::new(fmu3(), params, early_return, event_mode);
    let mut s2 = Slave2::new(params);
    let n = (stop / H).round() as usize;
    let mut scale: HashMap<&str, f64> = HashMap::new();
    let mut rows = vec![];
    for i in 1..=n {
        let t = i as f64 * H;
        if estop_at.is_some_and(|te| (s3.t - te).abs() < 1e-9) {
            s3.inst.enter_event_mode().expect("fmi3EnterEventMode failed");
            s3.set("emergencyStop", V::B(true));
            s3.update_discrete_states();
            s3.inst.enter_step_mode().expect("fmi3EnterStepMode failed");
            s2.inst.set_boolean(&[s2.vars["emergencyStop"].0], &[1]).expect("fmi2SetBoolean failed");
        }
        s3.advance_to(t, event_mode);
        s2.advance_to(t);
        let row: Vec<(f64, f64)> = REALS.iter().map(|n| (s3.real(n), s2.real(n))).collect();
        for (name, &(_, b)) in REALS.iter().zip(&row) {
            let e = scale.entry(name).or_insert(0.0);
            *e = e.max(b.abs());
        }
        rows.push((t, row));
    }
    for (t, row) in rows {
        for (name, (a, b)) in REALS.iter().zip(row) {
            close(&format!("{name} at t = {t}"), a, b, scale[name]);
        }
    }
    s3
}

// ---------------------------------------------------------------------------
// Tests

#[test]
fn model_description_through_the_fmi_crate() {
    let imp3: Fmi3Import = fmi::import::from_path(fmu3()).expect("the fmi crate cannot import the FMI 3.0 FMU");
    let imp2: Fmi2Import = fmi::import::from_path(fmu2()).expect("the fmi crate cannot import the FMI 2.0 FMU");
    let md = imp3.model_description();
    assert_eq!(md.fmi_version, "3.0");
    assert_ne!(md.instantiation_token, imp2.model_description().guid, "its own instantiationToken");
    let cs = md.co_simulation.as_ref().expect("a CoSimulation element");
    assert_eq!(cs.model_identifier, "MovableBridgePowertrain");
    assert_eq!(cs.might_return_early_from_do_step, Some(true));
    assert_eq!(cs.has_event_mode, Some(true));
    assert_eq!(cs.can_get_and_set_fmu_state, Some(true));
    assert_eq!(cs.can_serialize_fmu_state, Some(true));
    assert_eq!(cs.can_handle_variable_communication_step_size, Some(true));
    // One binary also serves Model Exchange (tests/fmi3/test_fmi3_model_exchange.py).
    let me = md.model_exchange.as_ref().expect("a ModelExchange element");
    assert_eq!(me.model_identifier, cs.model_identifier);
    assert!(md.scheduled_execution.is_none());
    let vars3: HashMap<String, (u32, Causality)> = md
        .model_variables
        .iter_abstract()
        .map(|v| (v.name().to_string(), (v.value_reference(), v.causality())))
        .collect();
    let independent: Vec<_> = vars3.values().filter(|(_, c)| *c == Causality::Independent).collect();
    assert_eq!(independent.len(), 1, "FMI 3.0: exactly one independent variable");
    for sv in imp2.model_description().get_model_variables() {
        if matches!(sv.elem, ScalarVariableElement::Enumeration) && !vars3.contains_key(&sv.name) {
            continue; // an FMI 3.0 <Enumeration>, which fmi 0.8 does not read (see enumerations())
        }
        let (vr, causality) = vars3.get(&sv.name).unwrap_or_else(|| panic!("{} missing in FMI 3.0", sv.name));
        assert_eq!(*vr, sv.value_reference, "{}: value reference", sv.name);
        assert_eq!(format!("{causality:?}").to_lowercase(), format!("{:?}", sv.causality).to_lowercase(), "{}", sv.name);
    }
    // The states' nominal values reach this reader through their declared
    // types (fmi-schema 0.8 refuses `nominal` on a variable): those of the
    // default parameters, as tests/python/test_model_exchange.py checks
    // against the binary.
    let types: Vec<_> = md.type_definitions.iter().flat_map(|t| &t.type_definitions).collect();
    for (state, nominal) in [("twist", 7.644), ("phi2", 7.644), ("twistRate", 45.64), ("w2", 102.1)] {
        let v = md.model_variables.float64().into_iter().find(|v| v.name() == state).unwrap_or_else(|| panic!("{state} missing"));
        let declared = v.declared_type().unwrap_or_else(|| panic!("{state} has no declared type"));
        let ty = types.iter().find_map(|t| match t {
            TypeDefinition::Float64(f) if f.name == declared => Some(f),
            _ => None,
        });
        let ty = ty.unwrap_or_else(|| panic!("{state}'s declared type {declared} is not defined"));
        assert_eq!(ty.nominal, Some(nominal), "{state}: nominal of {declared}");
    }
}

#[test]
fn three_load_cases_equal_fmi2() {
    for lc in 1..=3 {
        compare_with_fmi2(&[("loadCase", V::I(lc))], 5.0, false, None);
    }
    // Decelerating at speed: a Real parameter set through fmi3SetFloat64.
    compare_with_fmi2(&[("loadCase", V::I(2)), ("M1", V::R(3.0))], 5.0, false, None);
}

#[test]
fn constant_drive_peak_is_eq_67() {
    // docs/model.md Eq. 67 with the defaults of §7: M2 + e (M1 - M2)(1 + exp(-pi zeta / sqrt(1 - zeta^2))).
    let (j1, j2, k, c, m1, m2) = (0.175_f64, 0.117_f64, 2.5_f64, 0.054_f64, 19.11_f64, 7.35_f64);
    let e = j2 / (j1 + j2);
    let omega = (k / j1 + k / j2).sqrt();
    let zeta = (c / j1 + c / j2) / (2.0 * omega);
    let peak = m2 + e * (m1 - m2) * (1.0 + (-std::f64::consts::PI * zeta / (1.0 - zeta * zeta).sqrt()).exp());
    let mut s = Slave3::new(fmu3(), &[("loadCase", V::I(1))], false, false);
    s.advance_to(3.0, false);
    let got = s.real("peakSpringTorque");
    assert!((got - peak).abs() <= 1e-5 * peak, "{got} != Eq. 67 {peak}");
}

#[test]
fn early_return_at_brake_held_and_stepping_on_exactly() {
    let params = [("loadCase", V::I(3)), ("brake.law", V::I(1))];
    let mut s = compare_with_fmi2(&params, 3.0, true, None);
    assert!(!s.early_returns.is_empty(), "the brake holds J1 within 3 s: an early return");
    // Back at the first early return: brake held, J1 at rest.
    let t_held = s.early_returns[0];
    let mut again = Slave3::new(fmu3(), &params, true, false);
    again.advance_to(3.0_f64.min((t_held / H).ceil() * H), false);
    assert_eq!(again.early_returns[0], t_held);
    assert!(s.boolean("brakeHeld"));
    assert_eq!(s.real("w1"), 0.0);
}

#[test]
fn event_mode_emergency_stop_equals_fmi2() {
    let mut s = compare_with_fmi2(&[("loadCase", V::I(1))], 5.0, true, Some(3.0));
    assert_eq!(s.real("motorTorque"), 0.0, "drive off after the emergency stop");
}

#[test]
fn a_step_before_initialization_is_an_error() {
    let imp: Fmi3Import = fmi::import::from_path(fmu3()).expect("import");
    let mut inst = imp.instantiate_cs("wrongstate", false, true, false, false, &[]).expect("instantiate");
    let (mut a, mut b, mut c, mut d) = (false, false, false, 0.0);
    assert!(inst.do_step(0.0, 0.1, true, &mut a, &mut b, &mut c, &mut d).is_err());
}

/// The driver above on a known-good FMU: BouncingBall returns early at its
/// bounce (h = 0, v > 0) and steps on to the grid.
#[test]
fn driver_returns_early_on_the_reference_bouncing_ball() {
    let Some(path) = reference_fmu3("BouncingBall") else { return };
    let mut s = Slave3::new(path, &[], true, true);
    for i in 1..=30 {
        s.advance_to(i as f64 * 0.1, true);
    }
    assert!(s.early_returns.len() >= 3, "{:?}", s.early_returns);
    assert!(s.early_returns[0] > 0.4 && s.early_returns[0] < 0.5, "{:?}", s.early_returns);
    assert!((s.t - 3.0).abs() < 1e-12);
}

/// fmi 0.8's FMI 3.0 schema has no <Enumeration> variable element and
/// silently drops such variables (the Reference FMU Feedthrough has one),
/// hence the fallback of enumerations().
#[test]
fn driver_imports_a_reference_fmu_with_an_enumeration_variable() {
    let Some(path) = reference_fmu3("Feedthrough") else { return };
    let imp: Fmi3Import = fmi::import::from_path(path).expect("the fmi crate cannot import Feedthrough");
    let names: Vec<String> = imp.model_description().model_variables.iter_abstract().map(|v| v.name().to_string()).collect();
    assert!(names.iter().any(|n| n == "Int32_input"), "{names:?}");
    assert!(
        !names.iter().any(|n| n == "Enumeration_input"),
        "fmi now reads <Enumeration> variables: drop the FMI 2.0 fallback of enumerations()"
    );
}
