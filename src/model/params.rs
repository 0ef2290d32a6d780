//! The parameter set of docs/model.md §7 and its validation. Names,
//! defaults and domain rules come from the generated table
//! (`parameter_table.rs`); this file holds the physics' own fields, their
//! consistency rules and the derived quantities.
//!
//! Every check names the FMU variable (`motor.sb`, not `sb`), the value and
//! the rule it breaks, because that text goes verbatim to the importer's log.

use crate::num::Num;
use super::parameter_table::{Param, COUNT, PARAMETERS};
use std::fmt;

/// An enumeration parameter and its FMI item indices (1-based), declared once.
macro_rules! fmi_enum {
    ($(#[$doc:meta])* $t:ident { $($v:ident = $i:expr),+ $(,)? }) => {
        $(#[$doc])*
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
        pub enum $t { $($v = $i),+ }
        impl $t {
            /// The enumeration from its FMI item index (1-based), if in range.
            pub fn from_index(i: i32) -> Option<Self> {
                match i { $($i => Some($t::$v),)+ _ => None }
            }
            /// The FMI item index (1-based).
            pub fn index(self) -> i32 { self as i32 }
        }
    };
}
fmi_enum!(
    /// Which scenario starts at t = 0 (docs/model.md §2).
    LoadCase { OpeningFromClosed = 1, AcceleratingAtSpeed = 2, BrakingAtFullSpeed = 3 }
);
fmi_enum!(
    /// Opening or closing: mirrors speeds and drive torques; M2 keeps closing.
    Direction { Opening = 1, Closing = 2 }
);
fmi_enum!(
    /// The drive torque law `Md(w1)` (docs/model.md §3).
    DriveLaw { Constant = 1, SquirrelCage = 2, SlipRing = 3, External = 4 }
);
fmi_enum!(
    /// The sliding brake torque law (docs/model.md §4).
    BrakeLaw { Constant = 1, Smoothed = 2 }
);

impl Direction {
    /// +1 opening, -1 closing.
    pub fn sign(self) -> f64 {
        match self {
            Direction::Opening => 1.0,
            Direction::Closing => -1.0,
        }
    }
}

/// Induction-motor manufacturer data (squirrel-cage and slip-ring laws).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MotorData {
    /// Starting torque Md(s = 1) [N.m].
    pub mst: f64,
    /// Breakdown torque, the maximum of Md [N.m].
    pub mbd: f64,
    /// Breakdown slip [1].
    pub sb: f64,
    /// Rated slip at the nominal speed wn [1].
    pub sn: f64,
    /// Slip-ring saw-tooth frequency factor [1].
    pub b0: f64,
    /// Slip-ring saw-tooth depth, <= 0 [N.m].
    pub b1: f64,
}

/// Emergency-brake data.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BrakeData {
    pub law: BrakeLaw,
    /// Maximum sliding torque [N.m].
    pub mmax: f64,
    /// Static holding capacity [N.m].
    pub mhold: f64,
    /// arctan smoothing factor at zero speed [s/rad].
    pub c1: f64,
    /// arctan smoothing factor at nominal speed [s/rad].
    pub c2: f64,
    /// Scale the smoothed pulse so that its peak is `mmax`.
    pub normalize: bool,
}

/// The whole parameter set; field names follow the FMU variables.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Parameters {
    pub load_case: LoadCase,
    pub direction: Direction,
    pub drive: DriveLaw,
    /// Drive-side inertia [kg.m2].
    pub j1: f64,
    /// Driven-side inertia reduced to the motor shaft [kg.m2].
    pub j2: f64,
    /// Drive-line stiffness [N.m/rad].
    pub k: f64,
    /// Drive-line damping [N.m.s/rad].
    pub c: f64,
    /// Constant drive torque [N.m].
    pub m1: f64,
    /// Static load torque, acting in the closing direction [N.m].
    pub m2: f64,
    /// Nominal speed [rad/s].
    pub wn: f64,
    /// Starting speed of load case 1 [rad/s].
    pub w0: f64,
    /// Load case 1: the shaft carries M2 at t = 0 (else the deck rests on its supports).
    pub preloaded: bool,
    pub motor: MotorData,
    pub brake: BrakeData,
}

impl Default for Parameters {
    /// The paper's case study (docs/model.md §7, paper Tables 3, 4, 7): the
    /// start values of the model description.
    fn default() -> Self {
        let d = |p: Param| p.info().default;
        // The description's start values are items of their enumerations (its checks).
        let item = |p: Param| d(p) as i32;
        let flag = |p: Param| d(p) != 0.0;
        Parameters {
            load_case: LoadCase::from_index(item(Param::loadCase)).expect("start of loadCase is an item"),
            direction: Direction::from_index(item(Param::direction)).expect("start of direction is an item"),
            drive: DriveLaw::from_index(item(Param::drive)).expect("start of drive is an item"),
            j1: d(Param::J1),
            j2: d(Param::J2),
            k: d(Param::k),
            c: d(Param::c),
            m1: d(Param::M1),
            m2: d(Param::M2),
            wn: d(Param::wn),
            w0: d(Param::w0),
            preloaded: flag(Param::preloaded),
            motor: MotorData {
                mst: d(Param::motor_Mst),
                mbd: d(Param::motor_Mbd),
                sb: d(Param::motor_sb),
                sn: d(Param::motor_sn),
                b0: d(Param::motor_b0),
                b1: d(Param::motor_b1),
            },
            brake: BrakeData {
                law: BrakeLaw::from_index(item(Param::brake_law)).expect("start of brake.law is an item"),
                mmax: d(Param::brake_Mmax),
                mhold: d(Param::brake_Mhold),
                c1: d(Param::brake_c1),
                c2: d(Param::brake_c2),
                normalize: flag(Param::brake_normalize),
            },
        }
    }
}

/// Why a parameter set is refused. `Display` is the log line.
#[derive(Clone, Debug, PartialEq)]
pub enum ParamError {
    /// One value outside its domain: `J1 must be > 0 (got -0.1)`.
    OutOfDomain { name: &'static str, value: f64, rule: &'static str },
    /// Values each fine alone, but inconsistent together (the motor data).
    Inconsistent { names: &'static str, message: String },
}

impl ParamError {
    /// The FMU variable(s) the error is about, for the log.
    pub fn names(&self) -> &'static str {
        match self {
            ParamError::OutOfDomain { name, .. } => name,
            ParamError::Inconsistent { names, .. } => names,
        }
    }
}

impl fmt::Display for ParamError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ParamError::OutOfDomain { name, value, rule } => {
                write!(f, "{name} must be {rule} (got {})", Num(*value))
            }
            ParamError::Inconsistent { message, .. } => f.write_str(message),
        }
    }
}

impl std::error::Error for ParamError {}

/// Most slip-ring saw-tooth steps below the breakdown speed.
pub const MAX_TEETH: f64 = 10_000.0;

impl Parameters {
    /// The value of one parameter, enumerations and Booleans as numbers
    /// (item index, 0/1). The match is exhaustive: a parameter added to the
    /// description does not compile until the physics has its field.
    pub fn value(&self, p: Param) -> f64 {
        let (m, b) = (&self.motor, &self.brake);
        let flag = |x: bool| if x { 1.0 } else { 0.0 };
        match p {
            Param::loadCase => self.load_case.index() as f64,
            Param::direction => self.direction.index() as f64,
            Param::drive => self.drive.index() as f64,
            Param::J1 => self.j1,
            Param::J2 => self.j2,
            Param::k => self.k,
            Param::c => self.c,
            Param::M1 => self.m1,
            Param::M2 => self.m2,
            Param::wn => self.wn,
            Param::w0 => self.w0,
            Param::preloaded => flag(self.preloaded),
            Param::motor_Mst => m.mst,
            Param::motor_Mbd => m.mbd,
            Param::motor_sb => m.sb,
            Param::motor_sn => m.sn,
            Param::motor_b0 => m.b0,
            Param::motor_b1 => m.b1,
            Param::brake_law => b.law.index() as f64,
            Param::brake_Mmax => b.mmax,
            Param::brake_Mhold => b.mhold,
            Param::brake_c1 => b.c1,
            Param::brake_c2 => b.c2,
            Param::brake_normalize => flag(b.normalize),
        }
    }

    /// Finite checks on the derived scales keep NaN out of the stepper. Each
    /// is about two values (a huge k or a tiny inertia), so both are named,
    /// with their own values rather than the overflowed quotient.
    fn scales(&self) -> Option<ParamError> {
        let (k, j1, j2) = (self.k, self.j1, self.j2);
        let over = |names: &'static str, what: &str, a: (&str, f64), b: (&str, f64)| ParamError::Inconsistent {
            names,
            message: format!(
                "{} = {} and {} = {}: {what} must be finite (it overflows: the natural frequency is not representable)",
                a.0,
                Num(a.1),
                b.0,
                Num(b.1)
            ),
        };
        if !(k / j1).is_finite() {
            return Some(over("k, J1", "k / J1", ("k", k), ("J1", j1)));
        }
        if !(k / j2).is_finite() {
            return Some(over("k, J2", "k / J2", ("k", k), ("J2", j2)));
        }
        if !(k * j2).is_finite() {
            return Some(over("k, J2", "k * J2", ("k", k), ("J2", j2)));
        }
        None
    }

    /// The whole set is physically meaningful: every value in its domain and
    /// the motor data free of a pole. The motor data is checked whatever the
    /// drive law, since the rules and the calculated parameters use it.
    pub fn validate(&self) -> Result<(), ParamError> {
        // Every real parameter in its domain, in the description's order.
        for row in &PARAMETERS {
            let (Some(domain), value) = (row.domain, self.value(row.param)) else { continue };
            if !domain.holds(value) {
                return Err(ParamError::OutOfDomain { name: row.name, value, rule: domain.text });
            }
        }
        if let Some(e) = self.scales() {
            return Err(e);
        }
        let m = &self.motor;
        if m.mst >= m.mbd {
            return Err(ParamError::Inconsistent {
                names: "motor.Mst, motor.Mbd",
                message: format!(
                    "motor data inconsistent: motor.Mst = {} must be < motor.Mbd = {} \
                     (the starting torque lies below the breakdown torque)",
                    Num(m.mst),
                    Num(m.mbd)
                ),
            });
        }
        crate::model::drive::SquirrelCage::from_data(m)?;
        // Each saw-tooth is a located event; a real starter has a handful of
        // resistor steps, and an absurd count would overflow the tooth index.
        let teeth = m.b0 * (1.0 - m.sb);
        if teeth > MAX_TEETH {
            return Err(ParamError::Inconsistent {
                names: "motor.b0, motor.sb",
                message: format!(
                    "motor.b0 (1 - motor.sb) = {} saw-tooth steps below breakdown; at most {MAX_TEETH} are supported",
                    Num(teeth)
                ),
            });
        }
        Ok(())
    }

    /// Every parameter by its FMU name, enumerations and Booleans as numbers:
    /// the form in which a saved state records what it was computed with.
    pub fn named_values(&self) -> [(&'static str, f64); COUNT] {
        PARAMETERS.map(|row| (row.name, self.value(row.param)))
    }

    /// The drive's maximum torque, `M1max` of the rules (docs/model.md §5).
    pub fn max_drive_torque(&self) -> f64 {
        match self.drive {
            DriveLaw::Constant | DriveLaw::External => self.m1,
            DriveLaw::SquirrelCage | DriveLaw::SlipRing => self.motor.mbd,
        }
    }

    /// Synchronous speed `wSync = wn / (1 - sn)` [rad/s].
    pub fn w_sync(&self) -> f64 {
        self.wn / (1.0 - self.motor.sn)
    }

    /// Exact 2-DOF natural frequency `sqrt(k/J1 + k/J2)` [rad/s].
    pub fn natural_frequency(&self) -> f64 {
        (self.k / self.j1 + self.k / self.j2).sqrt()
    }

    /// `J2 / (J1 + J2)`: the share of a drive torque step that reaches the spring.
    pub fn inertia_ratio(&self) -> f64 {
        self.j2 / (self.j1 + self.j2)
    }

    /// Exact 2-DOF modal damping ratio `(c/J1 + c/J2) / (2 omega)`.
    pub fn damping_ratio(&self) -> f64 {
        (self.c / self.j1 + self.c / self.j2) / (2.0 * self.natural_frequency())
    }

    /// Periods over which the least damped oscillation of the drive line
    /// decays by 1/e: `sqrt(k J) / (pi c)` for the larger inertia on the
    /// spring alone (J1 held by the brake, or J2 on its supports, oscillate
    /// longer than the two together: `1 / (2 pi zeta)`). What an error made
    /// in one period is remembered for; infinite without damping.
    pub fn memory_periods(&self) -> f64 {
        (self.k * self.j1.max(self.j2)).sqrt() / (std::f64::consts::PI * self.c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid() {
        Parameters::default().validate().unwrap();
    }

    #[test]
    fn messages_name_variable_value_and_rule() {
        let p = Parameters { j1: -0.1, ..Parameters::default() };
        assert_eq!(p.validate().unwrap_err().to_string(), "J1 must be finite and > 0 (got -0.1)");
        let mut p = Parameters::default();
        p.motor.sb = 1.0;
        assert_eq!(p.validate().unwrap_err().to_string(), "motor.sb must be in (0, 1) (got 1)");
        let p = Parameters { c: f64::NAN, ..Parameters::default() };
        assert_eq!(p.validate().unwrap_err().names(), "c");
        let mut p = Parameters::default();
        p.motor.mst = 20.0;
        assert_eq!(p.validate().unwrap_err().names(), "motor.Mst, motor.Mbd");
    }

    #[test]
    fn absurd_saw_tooth_counts_are_refused() {
        let mut p = Parameters::default();
        p.motor.b0 = 1e10;
        let e = p.validate().unwrap_err();
        assert_eq!(e.names(), "motor.b0, motor.sb");
        assert!(e.to_string().contains("at most 10000"), "{e}");
        p.motor.b0 = MAX_TEETH / (1.0 - p.motor.sb);
        p.validate().unwrap();
    }

    #[test]
    fn enum_indices_round_trip_and_refuse_out_of_range() {
        for i in 1..=4 {
            assert_eq!(DriveLaw::from_index(i).unwrap().index(), i);
        }
        assert!(DriveLaw::from_index(0).is_none());
        assert!(LoadCase::from_index(4).is_none());
        assert!(Direction::from_index(3).is_none());
        assert!(BrakeLaw::from_index(-1).is_none());
    }
}
