//! A run of the powertrain: the hybrid model driven by the stepper, with
//! event location, the exact peak of the spring torque, and snapshots.
//! This is the whole surface the FMI layer uses; it knows nothing of FMI.

use crate::model::params::Parameters;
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

/// One run. Plain data: `clone()` is a complete snapshot.
#[derive(Clone, Debug)]
pub struct Simulation {
    params: Parameters,
}

impl Simulation {
    /// Relative tolerance used when the importer gives none.
    pub const DEFAULT_TOLERANCE: f64 = 1e-6;

    /// Validates the parameters and sets up the load case at `start_time`.
    pub fn new(params: Parameters, start_time: f64, rel_tol: Option<f64>, inputs: Inputs) -> Result<Self, crate::ParamError> {
        todo!("main: simulation")
    }
    pub fn params(&self) -> &Parameters {
        &self.params
    }
    pub fn time(&self) -> f64 {
        todo!("main: simulation")
    }
    pub fn inputs(&self) -> Inputs {
        todo!("main: simulation")
    }
    /// New input values, effective from the current time (finite values only).
    pub fn set_inputs(&mut self, inputs: Inputs) {
        todo!("main: simulation")
    }
    /// Integrate to exactly `t_end`, reporting events as they are located.
    /// On error the run stays consistent at `err.time()`.
    pub fn advance(&mut self, t_end: f64, on_event: &mut dyn FnMut(&Event)) -> Result<(), SimError> {
        todo!("main: simulation")
    }
    pub fn outputs(&self) -> Outputs {
        todo!("main: simulation")
    }
    /// Work done so far (for benchmarks).
    pub fn stats(&self) -> crate::solver::Stats {
        todo!("main: simulation")
    }
    /// The complete state as bytes: tag, version, length, then the data.
    pub fn serialize(&self, out: &mut Vec<u8>) {
        todo!("main: simulation")
    }
    /// Restores a state written by `serialize`; refuses other parameters.
    pub fn deserialize(bytes: &[u8], expected: &Parameters) -> Result<Self, StateError> {
        todo!("main: simulation")
    }
}
