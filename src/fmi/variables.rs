//! Where each variable of the model description lives in the Rust structs:
//! one entry per variable in one exhaustive match over the generated `Var`
//! enum, so a variable added to the XML without a binding, renamed, or
//! removed does not compile. Getter and setter of a field come from one
//! macro naming the field once, so they cannot point at different fields.
//! The tests check each entry's kind and causality against the table.
//!
//! Values cross this binding as [`Value`]: get, set, start values and FMU
//! states all go through [`binding`] and [`write`].

use super::description::{Causality, Var, VarInfo, VARIABLES};
use super::value::Value;
use crate::model::params::{BrakeLaw, Direction, DriveLaw, LoadCase, ParamError, Parameters};
use crate::num::Num;
use crate::rules;
use crate::simulation::{Inputs, Locals, Outputs};

/// The calculated parameters: functions of the parameters only.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Calculated {
    pub derived: rules::Derived,
    pub nen: f64,
    pub damped: f64,
}

impl Calculated {
    /// The caller makes sure `p` is valid: the rules assume it.
    pub(crate) fn of(p: &Parameters) -> Calculated {
        Calculated { derived: rules::derived(p), nen: rules::nen(p), damped: rules::damped(p) }
    }

    /// Those of valid parameters `p`, refused where one overflows (data
    /// each finite, such as `c = 1e308`, can take zeta beyond f64): an `inf`
    /// read back with an OK status would be nonsense, and a run from such
    /// data fails at its first step. Named as the description names it.
    pub(crate) fn checked(p: &Parameters) -> Result<Calculated, ParamError> {
        let c = Calculated::of(p);
        // Every field, by a destructuring that a new one must join.
        let Calculated { derived: rules::Derived { epsilon, omega, zeta, rule_omega, rule_zeta, phi_zeta, w_sync }, nen, damped } = c;
        if [epsilon, omega, zeta, rule_omega, rule_zeta, phi_zeta, w_sync, nen, damped].iter().all(|x| x.is_finite()) {
            return Ok(c);
        }
        Err(c.overflowed())
    }

    /// The refusal of calculated parameters of which one is not finite.
    #[cold]
    fn overflowed(&self) -> ParamError {
        for info in VARIABLES.iter() {
            let Binding::Calculated(get) = binding(info.var) else { continue };
            if let Value::Real(x) = get(self) {
                if !x.is_finite() {
                    return ParamError::Inconsistent {
                        names: info.name,
                        message: format!(
                            "{} = {} with these data: the calculated parameter overflows; give the data in units \
                             that keep it finite (kN.m for N.m, say)",
                            info.name,
                            Num(x)
                        ),
                    };
                }
            }
        }
        // Each field is a variable's (the tests read them all); never a panic here.
        ParamError::Inconsistent { names: "", message: "a calculated parameter overflows with these data".into() }
    }

    /// Those of `p`, refused where `p` is invalid or one of them overflows.
    pub(crate) fn checked_valid(p: &Parameters) -> Result<Calculated, ParamError> {
        p.validate()?;
        Self::checked(p)
    }
}

/// A settable field of `S`. `set` refuses (false, nothing changed) a value
/// of another kind or an enumeration value that is not an item.
pub(crate) struct Field<S> {
    pub get: fn(&S) -> Value,
    pub set: fn(&mut S, Value) -> bool,
}

/// What a variable is bound to, by causality.
pub(crate) enum Binding {
    Parameter(Field<Parameters>),
    Input(Field<Inputs>),
    Output(fn(&Outputs) -> Value),
    Calculated(fn(&Calculated) -> Value),
    /// A continuous state, derivative or event indicator (read-only).
    Local(fn(&Locals) -> Value),
}

impl Binding {
    pub(crate) fn causality(&self) -> Causality {
        match self {
            Binding::Parameter(_) => Causality::Parameter,
            Binding::Input(_) => Causality::Input,
            Binding::Output(_) => Causality::Output,
            Binding::Calculated(_) => Causality::Calculated,
            Binding::Local(_) => Causality::Local,
        }
    }
}

macro_rules! real {
    ($($path:ident).+) => {
        Field {
            get: |s| Value::Real(s.$($path).+),
            set: |s, v| match v {
                Value::Real(x) => {
                    s.$($path).+ = x;
                    true
                }
                _ => false,
            },
        }
    };
}

macro_rules! boolean {
    ($($path:ident).+) => {
        Field {
            get: |s| Value::Boolean(s.$($path).+),
            set: |s, v| match v {
                Value::Boolean(b) => {
                    s.$($path).+ = b;
                    true
                }
                _ => false,
            },
        }
    };
}

/// An enumeration, exchanged as its FMI item value.
macro_rules! enumeration {
    ($ty:ident: $($path:ident).+) => {
        Field {
            get: |p| Value::Integer(i64::from(p.$($path).+.index())),
            set: |p, v| match v {
                Value::Integer(i) => match i32::try_from(i).ok().and_then($ty::from_index) {
                    Some(e) => {
                        p.$($path).+ = e;
                        true
                    }
                    None => false,
                },
                _ => false,
            },
        }
    };
}

/// The binding of every variable: one entry each.
pub(crate) fn binding(v: Var) -> Binding {
    use Binding::{Calculated as C, Input as I, Local as L, Output as O, Parameter as P};
    match v {
        Var::loadCase => P(enumeration!(LoadCase: load_case)),
        Var::direction => P(enumeration!(Direction: direction)),
        Var::drive => P(enumeration!(DriveLaw: drive)),
        Var::J1 => P(real!(j1)),
        Var::J2 => P(real!(j2)),
        Var::k => P(real!(k)),
        Var::c => P(real!(c)),
        Var::M1 => P(real!(m1)),
        Var::M2 => P(real!(m2)),
        Var::wn => P(real!(wn)),
        Var::w0 => P(real!(w0)),
        Var::preloaded => P(boolean!(preloaded)),
        Var::motor_Mst => P(real!(motor.mst)),
        Var::motor_Mbd => P(real!(motor.mbd)),
        Var::motor_sb => P(real!(motor.sb)),
        Var::motor_sn => P(real!(motor.sn)),
        Var::motor_b0 => P(real!(motor.b0)),
        Var::motor_b1 => P(real!(motor.b1)),
        Var::brake_law => P(enumeration!(BrakeLaw: brake.law)),
        Var::brake_Mmax => P(real!(brake.mmax)),
        Var::brake_Mhold => P(real!(brake.mhold)),
        Var::brake_c1 => P(real!(brake.c1)),
        Var::brake_c2 => P(real!(brake.c2)),
        Var::brake_normalize => P(boolean!(brake.normalize)),
        Var::emergencyStop => I(boolean!(emergency_stop)),
        Var::driveTorque => I(real!(drive_torque)),
        Var::loadTorque => I(real!(load_torque)),
        Var::phi1 => O(|o| Value::Real(o.phi1)),
        Var::phi2 => O(|o| Value::Real(o.phi2)),
        Var::w1 => O(|o| Value::Real(o.w1)),
        Var::w2 => O(|o| Value::Real(o.w2)),
        Var::springTorque => O(|o| Value::Real(o.spring_torque)),
        Var::shaftTorque => O(|o| Value::Real(o.shaft_torque)),
        Var::motorTorque => O(|o| Value::Real(o.motor_torque)),
        Var::brakeTorque => O(|o| Value::Real(o.brake_torque)),
        Var::peakSpringTorque => O(|o| Value::Real(o.peak_spring_torque)),
        Var::peakTime => O(|o| Value::Real(o.peak_time)),
        Var::brakeHeld => O(|o| Value::Boolean(o.brake_held)),
        Var::onSupports => O(|o| Value::Boolean(o.on_supports)),
        Var::epsilon => C(|c| Value::Real(c.derived.epsilon)),
        Var::omega => C(|c| Value::Real(c.derived.omega)),
        Var::zeta => C(|c| Value::Real(c.derived.zeta)),
        Var::motor_wSync => C(|c| Value::Real(c.derived.w_sync)),
        Var::rule_omega => C(|c| Value::Real(c.derived.rule_omega)),
        Var::rule_zeta => C(|c| Value::Real(c.derived.rule_zeta)),
        Var::rule_PhiZeta => C(|c| Value::Real(c.derived.phi_zeta)),
        Var::rule_nen => C(|c| Value::Real(c.nen)),
        Var::rule_damped => C(|c| Value::Real(c.damped)),
        Var::twist => L(|o| Value::Real(o.twist)),
        Var::twistRate => L(|o| Value::Real(o.twist_rate)),
        Var::der_twist => L(|o| Value::Real(o.twist_rate)),
        Var::der_phi2 => L(|o| Value::Real(o.phi2_rate)),
        Var::der_twistRate => L(|o| Value::Real(o.twist_acceleration)),
        Var::der_w2 => L(|o| Value::Real(o.w2_acceleration)),
        Var::eventIndicator_brakeStops => L(|o| Value::Real(o.event_indicators[0])),
        Var::eventIndicator_brakePulseEdge => L(|o| Value::Real(o.event_indicators[1])),
        Var::eventIndicator_holdExceededOpening => L(|o| Value::Real(o.event_indicators[2])),
        Var::eventIndicator_holdExceededClosing => L(|o| Value::Real(o.event_indicators[3])),
        Var::eventIndicator_liftOff => L(|o| Value::Real(o.event_indicators[4])),
        Var::eventIndicator_landing => L(|o| Value::Real(o.event_indicators[5])),
        Var::eventIndicator_slipRingStepUp => L(|o| Value::Real(o.event_indicators[6])),
        Var::eventIndicator_slipRingStepDown => L(|o| Value::Real(o.event_indicators[7])),
        Var::eventIndicator_twistRate => L(|o| Value::Real(o.event_indicators[8])),
    }
}

/// The value of a parameter or input (None for outputs and calculated
/// parameters, which need a run: `Instance::get` reads those).
pub(crate) fn read_settable(info: &VarInfo, p: &Parameters, i: &Inputs) -> Option<Value> {
    match binding(info.var) {
        Binding::Parameter(f) => Some((f.get)(p)),
        Binding::Input(f) => Some((f.get)(i)),
        Binding::Output(_) | Binding::Calculated(_) | Binding::Local(_) => None,
    }
}

/// Why [`write`] refused a value.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Refused {
    /// An output or a calculated parameter.
    NotSettable(Causality),
    /// Of another kind, or not an item of the enumeration.
    BadValue,
}

/// Writes `value` into the parameters or inputs.
pub(crate) fn write(info: &VarInfo, p: &mut Parameters, i: &mut Inputs, value: Value) -> Result<(), Refused> {
    let accepted = match binding(info.var) {
        Binding::Parameter(f) => (f.set)(p, value),
        Binding::Input(f) => (f.set)(i, value),
        other => return Err(Refused::NotSettable(other.causality())),
    };
    if accepted {
        Ok(())
    } else {
        Err(Refused::BadValue)
    }
}

/// The variables the importer can set: what an FMU state carries.
pub(crate) fn settable() -> impl Iterator<Item = &'static VarInfo> {
    VARIABLES.iter().filter(|v| matches!(v.causality, Causality::Parameter | Causality::Input))
}

/// Writes the XML start value of every parameter and input into `p` and `i`.
/// The FMU takes its start values from here, not from `Default`: the model
/// description is what the importer shows and relies on.
pub(crate) fn apply_start_values(p: &mut Parameters, i: &mut Inputs) {
    for info in VARIABLES.iter() {
        if let Some(start) = info.start {
            let written = write(info, p, i, start);
            // The checks of the model description give start values of the
            // variable's own type (and items of its enumeration), and only to
            // parameters and inputs; a unit test applies them all.
            debug_assert!(written.is_ok(), "start value of {} does not fit its variable", info.name);
        }
    }
}

/// The parameters and inputs as the model description starts them.
pub(crate) fn start_values() -> (Parameters, Inputs) {
    let mut p = Parameters::default();
    let mut i = Inputs::default();
    apply_start_values(&mut p, &mut i);
    (p, i)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fmi::description::{by_vr, LogCategory, ENUM_TYPES, GUID, INSTANTIATION_TOKEN, DEFAULT_TOLERANCE};
    use crate::fmi::value::Kind;
    use crate::model::params::{BrakeData, MotorData};
    use std::collections::HashSet;

    /// Every field differs from `Parameters::default()`. Written field by
    /// field on purpose: a new field of `Parameters` must be added here.
    fn unlike_default() -> Parameters {
        Parameters {
            load_case: LoadCase::BrakingAtFullSpeed,
            direction: Direction::Closing,
            drive: DriveLaw::External,
            j1: -1.0,
            j2: -2.0,
            k: -3.0,
            c: -4.0,
            m1: -5.0,
            m2: -6.0,
            wn: -7.0,
            w0: -8.0,
            preloaded: false,
            motor: MotorData { mst: -9.0, mbd: -10.0, sb: -11.0, sn: -12.0, b0: -13.0, b1: -14.0 },
            brake: BrakeData { law: BrakeLaw::Constant, mmax: -15.0, mhold: -16.0, c1: -17.0, c2: -18.0, normalize: false },
        }
    }

    fn kind_of(v: Value) -> Kind {
        match v {
            Value::Real(_) => Kind::Real,
            Value::Integer(_) => Kind::Integer,
            Value::Boolean(_) => Kind::Boolean,
        }
    }

    /// Every output and calculated value at distinct values, to read through the bindings.
    fn sample_outputs() -> Outputs {
        Outputs {
            phi1: 1.0,
            phi2: 2.0,
            w1: 3.0,
            w2: 4.0,
            spring_torque: 5.0,
            shaft_torque: 6.0,
            motor_torque: 7.0,
            brake_torque: 8.0,
            peak_spring_torque: 9.0,
            peak_time: 10.0,
            brake_held: true,
            on_supports: false,
        }
    }

    #[test]
    fn xml_start_values_are_the_default_parameters() {
        let (p, i) = start_values();
        assert_eq!(p, Parameters::default());
        assert_eq!(i, Inputs::default());
    }

    #[test]
    fn every_parameter_field_has_a_start_value_in_the_xml() {
        // Starting from values unlike the defaults, the XML start values must
        // overwrite every field: a field without an XML variable would keep
        // its odd value and fail the comparison.
        let mut p = unlike_default();
        let mut i = Inputs { emergency_stop: true, drive_torque: 1.0, load_torque: 2.0 };
        apply_start_values(&mut p, &mut i);
        assert_eq!(p, Parameters::default());
        assert_eq!(i, Inputs::default());
    }

    #[test]
    fn every_variable_resolves_by_its_value_reference() {
        for info in VARIABLES.iter() {
            let found = by_vr(info.vr).expect("vr resolves");
            assert_eq!(found.name, info.name);
            assert_eq!(found.var, info.var);
        }
        let vrs: HashSet<u32> = VARIABLES.iter().map(|v| v.vr).collect();
        assert_eq!(vrs.len(), VARIABLES.len(), "value references are unique");
        assert!(by_vr(0).is_none());
        assert!(by_vr(u32::MAX).is_none());
    }

    /// What the generated enums' compile-time check did before: each
    /// binding has the table's causality and reads a value of its kind.
    #[test]
    fn causality_and_kind_of_the_table_match_the_binding() {
        let (p, i) = start_values();
        let o = sample_outputs();
        let l = Locals { twist: 11.0, twist_rate: 12.0, phi2_rate: 16.0, twist_acceleration: 13.0, w2_acceleration: 14.0, event_indicators: [15.0; 9] };
        let c = Calculated::of(&p);
        for info in VARIABLES.iter() {
            let b = binding(info.var);
            assert_eq!(b.causality(), info.causality, "{}", info.name);
            let value = match b {
                Binding::Parameter(f) => (f.get)(&p),
                Binding::Input(f) => (f.get)(&i),
                Binding::Output(get) => get(&o),
                Binding::Local(get) => get(&l),
                Binding::Calculated(get) => get(&c),
            };
            assert_eq!(kind_of(value), info.kind, "{}", info.name);
            // Start values exactly where FMI wants them, of the right type.
            let needs_start = matches!(info.causality, Causality::Parameter | Causality::Input);
            assert_eq!(info.start.is_some(), needs_start, "{}", info.name);
            if let Some(s) = info.start {
                assert_eq!(kind_of(s), info.kind, "{}: start {s:?}", info.name);
                if let Value::Real(x) = s {
                    assert!(x.is_finite());
                }
            }
        }
    }

    /// Each parameter binding writes its own field and no other, and reads
    /// back what it wrote (no two variables share a field).
    #[test]
    fn parameter_bindings_are_distinct_fields() {
        let base = Parameters::default();
        let params: Vec<&VarInfo> = VARIABLES.iter().filter(|v| v.causality == Causality::Parameter).collect();
        let inputs = Inputs::default();
        let read_all = |p: &Parameters| -> Vec<f64> {
            params.iter().map(|info| read_settable(info, p, &inputs).expect("a parameter").to_f64()).collect()
        };
        let before = read_all(&base);
        for (n, info) in params.iter().enumerate() {
            let mut p = base;
            let mut i = inputs;
            let new = match read_settable(info, &p, &i).expect("a parameter") {
                Value::Real(_) => Value::Real(1234.5),
                Value::Integer(x) => Value::Integer(if x == 1 { 2 } else { 1 }),
                Value::Boolean(b) => Value::Boolean(!b),
            };
            assert_eq!(write(info, &mut p, &mut i, new), Ok(()));
            let after = read_all(&p);
            for (m, (a, b)) in before.iter().zip(&after).enumerate() {
                assert_eq!(a != b, m == n, "setting {} changed {}", info.name, params[m].name);
            }
        }
    }

    #[test]
    fn input_bindings_are_distinct_fields() {
        let mut p = Parameters::default();
        let mut i = Inputs::default();
        let set = |name: &str, v: Value, p: &mut Parameters, i: &mut Inputs| {
            let info = VARIABLES.iter().find(|x| x.name == name).expect(name);
            write(info, p, i, v).expect("settable");
        };
        set("driveTorque", Value::Real(1.0), &mut p, &mut i);
        set("loadTorque", Value::Real(2.0), &mut p, &mut i);
        set("emergencyStop", Value::Boolean(true), &mut p, &mut i);
        assert_eq!(i, Inputs { emergency_stop: true, drive_torque: 1.0, load_torque: 2.0 });
        assert_eq!(p, Parameters::default());
    }

    #[test]
    fn output_bindings_read_distinct_fields() {
        let o = sample_outputs();
        let mut seen = HashSet::new();
        for info in VARIABLES.iter() {
            if let Binding::Output(get) = binding(info.var) {
                match get(&o) {
                    Value::Real(x) => assert!(seen.insert(x.to_bits()), "{}", info.name),
                    Value::Boolean(b) => assert_eq!(b, info.name == "brakeHeld", "{}", info.name),
                    Value::Integer(_) => {}
                }
            }
        }
        assert_eq!(seen.len(), 10);
    }

    #[test]
    fn outputs_and_calculated_parameters_are_not_settable() {
        let (mut p, mut i) = start_values();
        for info in VARIABLES.iter().filter(|v| matches!(v.causality, Causality::Output | Causality::Calculated)) {
            assert_eq!(write(info, &mut p, &mut i, Value::Real(1.0)), Err(Refused::NotSettable(info.causality)), "{}", info.name);
            assert_eq!(read_settable(info, &p, &i), None);
        }
        let j1 = VARIABLES.iter().find(|v| v.name == "J1").unwrap();
        assert_eq!(write(j1, &mut p, &mut i, Value::Boolean(true)), Err(Refused::BadValue), "a value of another kind");
    }

    /// The XML enumerations and the Rust `from_index` accept the same items.
    #[test]
    fn xml_enumerations_agree_with_from_index() {
        for info in VARIABLES.iter().filter(|v| v.kind == Kind::Integer) {
            let ty = ENUM_TYPES.iter().find(|t| Some(t.name) == info.declared_type).expect("declared type");
            for v in -2..10 {
                let (mut p, mut i) = start_values();
                let is_item = ty.items.iter().any(|(value, _)| *value == v);
                assert_eq!(write(info, &mut p, &mut i, Value::Integer(i64::from(v))).is_ok(), is_item, "{} = {v}", info.name);
                if is_item {
                    assert_eq!(read_settable(info, &p, &i), Some(Value::Integer(i64::from(v))));
                }
            }
        }
    }

    /// The model's own list of its parameters (what a snapshot records and a
    /// refusal names) and its domain rules cannot drift from the XML: the
    /// names are the XML's parameters in order, and every value just outside
    /// an XML min or max is refused by `Parameters::validate`.
    #[test]
    fn the_model_s_parameter_names_and_rules_agree_with_the_xml() {
        use model_description::{BaseType, Causality as C};
        let md = model_description::parse(include_str!("../../modelDescription/modelDescription.xml")).expect("consistent");
        let names: Vec<&str> = Parameters::default().named_values().iter().map(|(n, _)| *n).collect();
        let xml: Vec<&str> = md.variables.iter().filter(|v| v.causality == C::Parameter).map(|v| v.name.as_str()).collect();
        assert_eq!(names, xml);
        for v in md.variables.iter().filter(|v| v.causality == C::Parameter && v.base == BaseType::Real) {
            let info = VARIABLES.iter().find(|i| i.name == v.name).expect("in the table");
            let bounds = [(v.min.as_deref(), -1.0), (v.max.as_deref(), 1.0)];
            for (bound, side) in bounds.iter().filter_map(|(b, side)| b.map(|b| (b.parse::<f64>().expect("a number"), *side))) {
                let outside = if side < 0.0 { bound - 1e-9 * bound.abs().max(1.0) } else { bound + 1e-9 * bound.abs().max(1.0) };
                let (mut p, mut i) = start_values();
                write(info, &mut p, &mut i, Value::Real(outside)).expect("settable");
                assert!(p.validate().is_err(), "{} = {outside} lies outside the XML range but is accepted", v.name);
            }
        }
    }

    #[test]
    fn generated_constants_are_sane() {
        assert!(GUID.to_bytes().starts_with(b"{") && GUID.to_bytes().len() == 38);
        assert!(INSTANTIATION_TOKEN.to_bytes().starts_with(b"{") && INSTANTIATION_TOKEN.to_bytes().len() == 38);
        assert_ne!(GUID, INSTANTIATION_TOKEN);
        assert_eq!(DEFAULT_TOLERANCE, crate::Simulation::DEFAULT_TOLERANCE);
        for (n, cat) in LogCategory::ALL.iter().enumerate() {
            assert_eq!(cat.index(), n);
            assert_eq!(LogCategory::from_name(cat.name().to_bytes()), Some(*cat));
        }
    }
}
