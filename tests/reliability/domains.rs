//! Parameter domains through the Rust API: both sides of every boundary of
//! `Parameters::validate`, each refusal naming the variable, value and rule.

#![allow(unused_imports)]

use super::*;

// ---------------------------------------------------------------------------
// 1. Parameter domains, both sides of every boundary (Parameters::validate)
// ---------------------------------------------------------------------------

/// One real parameter of the set: its FMU name and how to set it.
pub(crate) struct Field {
    name: &'static str,
    set: fn(&mut Parameters, f64),
}

macro_rules! field {
    ($name:expr, $p:ident => $place:expr) => {
        Field { name: $name, set: |$p: &mut Parameters, v: f64| $place = v }
    };
}

pub(crate) fn fields() -> Vec<Field> {
    vec![
        field!("J1", p => p.j1),
        field!("J2", p => p.j2),
        field!("k", p => p.k),
        field!("c", p => p.c),
        field!("M1", p => p.m1),
        field!("M2", p => p.m2),
        field!("wn", p => p.wn),
        field!("w0", p => p.w0),
        field!("motor.Mst", p => p.motor.mst),
        field!("motor.Mbd", p => p.motor.mbd),
        field!("motor.sb", p => p.motor.sb),
        field!("motor.sn", p => p.motor.sn),
        field!("motor.b0", p => p.motor.b0),
        field!("motor.b1", p => p.motor.b1),
        field!("brake.Mmax", p => p.brake.mmax),
        field!("brake.Mhold", p => p.brake.mhold),
        field!("brake.c1", p => p.brake.c1),
        field!("brake.c2", p => p.brake.c2),
    ]
}

pub(crate) fn field(name: &str) -> Field {
    fields().into_iter().find(|f| f.name == name).unwrap_or_else(|| panic!("no field {name}"))
}

pub(crate) fn with(name: &str, v: f64) -> Parameters {
    let mut p = Parameters::default();
    (field(name).set)(&mut p, v);
    p
}

/// The refusal names `name`, prints `value` as given, and says the rule.
pub(crate) fn assert_refused(p: &Parameters, name: &str, value: f64, what: &str) {
    let err = match p.validate() {
        Ok(()) => panic!("{what}: {name} = {value:e} accepted"),
        Err(e) => e,
    };
    let msg = err.to_string();
    assert!(err.names().split(", ").any(|n| n == name), "{what}: error names {:?}, not {name}: {msg}", err.names());
    assert!(msg.contains(name), "{what}: message does not name {name}: {msg}");
    // The value as the README says messages print numbers.
    assert!(msg.contains(&shown(value)), "{what}: message does not give the value {}: {msg}", shown(value));
    assert!(msg.len() < 400, "{what}: {} characters: {msg}", msg.len());
    let states_rule = ["must be", "need", ">=", "<"].iter().any(|r| msg.contains(r));
    assert!(states_rule, "{what}: message does not state the rule: {msg}");
}

/// A number as the README says every message prints it: Rust's shortest
/// digits, in exponent form below 1e-5 and from 1e16 up (-5e-324, not 324
/// digits).
pub(crate) fn shown(x: f64) -> String {
    if x.is_finite() && x != 0.0 && !(1e-5..1e16).contains(&x.abs()) {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

pub(crate) fn assert_accepted(p: &Parameters, what: &str) {
    if let Err(e) = p.validate() {
        panic!("{what}: refused a value inside the domain: {e}");
    }
    // Valid data must also build a run (the FMU's exitInitializationMode).
    Simulation::new(*p, 0.0, None, Inputs::default()).unwrap_or_else(|e| panic!("{what}: Simulation::new: {e}"));
}

pub(crate) fn next_up(x: f64) -> f64 {
    if x.is_nan() || x == f64::INFINITY {
        return x;
    }
    if x == 0.0 {
        return f64::from_bits(1);
    }
    let b = x.to_bits();
    f64::from_bits(if x > 0.0 { b + 1 } else { b - 1 })
}

pub(crate) fn next_down(x: f64) -> f64 {
    -next_up(-x)
}

#[test]
pub(crate) fn every_real_parameter_refuses_nan_and_infinities() {
    for f in fields() {
        for v in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            assert_refused(&with(f.name, v), f.name, v, "non-finite");
        }
    }
}

/// `rule > 0` (with a domain-appropriate smallest valid value).
pub(crate) fn check_positive(name: &str, smallest_valid: f64) {
    for v in [0.0, -0.0, -f64::MIN_POSITIVE, -1.0, f64::MIN] {
        assert_refused(&with(name, v), name, v, "must be > 0");
    }
    assert_accepted(&with(name, smallest_valid), &format!("{name} = {smallest_valid:e}"));
}

#[test]
pub(crate) fn inertias_stiffness_and_nominal_speed_must_be_positive() {
    check_positive("J1", 1e-12);
    check_positive("J2", 1e-12);
    check_positive("k", 1e-12);
    check_positive("wn", 1e-12);
    check_positive("brake.c1", 1e-12);
    check_positive("brake.c2", 1e-12);
    check_positive("motor.b0", 1e-12);
}

#[test]
pub(crate) fn non_negative_parameters_accept_zero_and_refuse_below() {
    for name in ["c", "brake.Mmax", "brake.Mhold"] {
        assert_accepted(&with(name, 0.0), &format!("{name} = 0"));
        assert_accepted(&with(name, -0.0), &format!("{name} = -0"));
        for v in [next_down(-0.0), -1e-300, -1.0] {
            assert_refused(&with(name, v), name, v, ">= 0");
        }
    }
}

#[test]
pub(crate) fn slip_ring_depth_b1_must_not_be_positive() {
    assert_accepted(&with("motor.b1", 0.0), "b1 = 0");
    assert_accepted(&with("motor.b1", -1e9), "b1 = -1e9");
    for v in [f64::from_bits(1), 1e-300, 3.0] {
        assert_refused(&with("motor.b1", v), "motor.b1", v, "<= 0");
    }
}

#[test]
pub(crate) fn finite_only_parameters_take_any_finite_value() {
    for name in ["M1", "M2", "w0"] {
        for v in [0.0, -1e6, 1e6, -f64::MIN_POSITIVE] {
            assert_accepted(&with(name, v), &format!("{name} = {v:e}"));
        }
    }
}

/// Motor data at a breakdown slip `sb`, Mbd = 19.11, and a starting torque
/// that is a fraction of the largest one without a pole.
pub(crate) fn motor_at(sb: f64, mst_fraction: f64) -> Parameters {
    let mut p = Parameters::default();
    p.motor.sb = sb;
    p.motor.mst = mst_fraction * mst_pole(sb, p.motor.mbd);
    p
}

/// |a1| < 2 sb  <=>  Mst < 4 Mbd sb / (1 + sb)^2 (the lower side a1 > -2 sb
/// reduces to Mst (1 - sb)^2 > 0, always true): the starting torque at which
/// the torque-slip curve gets a pole.
pub(crate) fn mst_pole(sb: f64, mbd: f64) -> f64 {
    4.0 * mbd * sb / ((1.0 + sb) * (1.0 + sb))
}

#[test]
pub(crate) fn breakdown_slip_lies_in_the_open_unit_interval() {
    for v in [0.0, -0.0, -0.1, 1.0, next_up(1.0), 2.0] {
        let p = with("motor.sb", v);
        assert_refused(&p, "motor.sb", v, "sb in (0, 1)");
    }
    assert_accepted(&motor_at(1e-9, 0.5), "sb = 1e-9");
    assert_accepted(&motor_at(next_down(1.0), 0.5), "sb = 1 - ulp");
}

#[test]
pub(crate) fn rated_slip_lies_in_the_half_open_unit_interval() {
    assert_accepted(&with("motor.sn", 0.0), "sn = 0");
    assert_accepted(&with("motor.sn", 0.999), "sn = 0.999");
    for v in [next_down(-0.0), -0.1, 1.0, 1.5] {
        assert_refused(&with("motor.sn", v), "motor.sn", v, "sn in [0, 1)");
    }
}

#[test]
pub(crate) fn starting_torque_is_positive_below_breakdown_and_free_of_a_pole() {
    let d = Parameters::default();
    // Mst > 0.
    for v in [0.0, -1.0] {
        assert_refused(&with("motor.Mst", v), "motor.Mst", v, "Mst > 0");
    }
    assert_accepted(&with("motor.Mst", 1e-9), "Mst = 1e-9");
    // Mst < Mbd: equal or above is refused, naming both.
    for v in [d.motor.mbd, next_up(d.motor.mbd), 2.0 * d.motor.mbd] {
        assert_refused(&with("motor.Mst", v), "motor.Mst", v, "Mst < Mbd");
        assert_refused(&with("motor.Mst", v), "motor.Mbd", d.motor.mbd, "Mst < Mbd");
    }
    // Mbd > 0 (and so above a positive Mst).
    for v in [0.0, -19.11] {
        assert_refused(&with("motor.Mbd", v), "motor.Mbd", v, "Mbd > 0");
    }
    // |a1| < 2 sb, at both sides, for several breakdown slips.
    for sb in [0.05, 0.2, 0.4, 0.7, 0.95] {
        assert_accepted(&motor_at(sb, 1.0 - 1e-9), &format!("sb = {sb}, Mst just below the pole"));
        let p = motor_at(sb, 1.0 + 1e-9);
        let err = p.validate().expect_err("Mst just above the pole");
        assert!(err.names().contains("motor.Mst") && err.names().contains("motor.sb"), "{err}");
        assert!(err.to_string().contains("pole"), "names the rule: {err}");
        assert!(matches!(err, ParamError::Inconsistent { .. }));
    }
}

/// The pole refusal is the log line the importer sees: it must name the
/// three motor values with the values set and the bound Mst has to keep,
/// not only |a1| and 2 sb (rounded to two decimals, "0.80 >= 0.80" at the
/// boundary).
#[test]
pub(crate) fn pole_refusal_names_the_motor_data_with_their_values() {
    for sb in [0.05, 0.4, 0.95] {
        let p = motor_at(sb, 1.0 + 1e-9);
        let msg = p.validate().unwrap_err().to_string();
        for (name, value) in [("motor.Mst", p.motor.mst), ("motor.Mbd", p.motor.mbd), ("motor.sb", p.motor.sb)] {
            assert!(msg.contains(&format!("{name} = {value}")), "{msg}");
        }
        assert!(msg.contains(&format!("{}", mst_pole(sb, p.motor.mbd))) || msg.contains("must be <"), "states the bound: {msg}");
    }
}

#[test]
pub(crate) fn every_enumeration_refuses_indices_outside_its_items() {
    for (lo, hi, f) in [
        (1, 3, (|i| LoadCase::from_index(i).is_some()) as fn(i32) -> bool),
        (1, 2, |i| Direction::from_index(i).is_some()),
        (1, 4, |i| DriveLaw::from_index(i).is_some()),
        (1, 2, |i| BrakeLaw::from_index(i).is_some()),
    ] {
        assert!(!f(lo - 1) && !f(hi + 1) && !f(i32::MIN) && !f(i32::MAX), "[{lo}, {hi}]");
        assert!((lo..=hi).all(f));
    }
}

/// A value inside the domain but so extreme that the derived scales overflow
/// (k / J1 = inf) is refused, and the message gives the values the user set,
/// not the overflowed quotient, naming both variables of the quotient.
#[test]
pub(crate) fn overflowing_scales_are_reported_with_the_values_set() {
    for name in ["J1", "J2"] {
        let v = next_up(0.0); // 5e-324: > 0, but k / v overflows
        let p = with(name, v);
        assert_refused(&p, name, v, "subnormal inertia");
        assert_refused(&p, "k", p.k, "subnormal inertia");
    }
    let p = with("k", f64::MAX); // k / J1 overflows
    assert_refused(&p, "k", f64::MAX, "huge k");
    assert_refused(&p, "J1", p.j1, "huge k");
    let p = Parameters { k: 1e300, j1: 1.0, j2: 1e10, ..Parameters::default() }; // only k J2 overflows
    assert_refused(&p, "k", 1e300, "k J2 overflows");
    assert_refused(&p, "J2", 1e10, "k J2 overflows");
}
