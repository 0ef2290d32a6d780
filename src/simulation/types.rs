//! What a run takes and reports: its inputs, its outputs, the discrete events
//! it locates (for the log) and why an `advance` can stop short.

use crate::model::powertrain::{BranchChange, BrakeMode, DeckMode, Powertrain, State, SwitchSet, Transition, DTHETA, PHI2, THETA, W2};
use crate::num::Num;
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

/// What the FMU reports (docs/interface.md, outputs).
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

/// The local variables of Model Exchange, computed only when one is read
/// (the outputs of every Co-Simulation step do not pay for them).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Locals {
    /// theta = phi1 - phi2 [rad] and dtheta = w1 - w2 [rad/s] (the states of
    /// Model Exchange), and the accelerations of the current mode [rad/s2].
    pub twist: f64,
    pub twist_rate: f64,
    /// dphi2/dt = w2 [rad/s].
    pub phi2_rate: f64,
    pub twist_acceleration: f64,
    pub w2_acceleration: f64,
    /// The event indicators of Model Exchange, in their fixed order.
    pub event_indicators: [f64; super::exchange::INDICATOR_COUNT],
}

impl Locals {
    /// At `y`, with the mode's `switches` as the indicators watch them.
    pub(crate) fn of(pt: &Powertrain, switches: SwitchSet, y: &State) -> Locals {
        let d = pt.derivative(y);
        Locals {
            twist: y[THETA],
            twist_rate: y[DTHETA],
            phi2_rate: y[W2],
            twist_acceleration: d[DTHETA],
            w2_acceleration: d[W2],
            event_indicators: super::exchange::event_indicators(pt, switches, y),
        }
    }
}

impl Outputs {
    /// The outputs of the powertrain at state `y`, with the peak so far.
    pub(crate) fn of(pt: &Powertrain, y: &State, peak_spring_torque: f64, peak_time: f64) -> Outputs {
        Outputs {
            phi1: y[THETA] + y[PHI2],
            phi2: y[PHI2],
            w1: Powertrain::w1(y),
            w2: y[W2],
            spring_torque: pt.shaft.k * y[THETA],
            shaft_torque: pt.shaft_torque(y),
            motor_torque: pt.motor_torque(y),
            brake_torque: pt.brake_torque(y),
            peak_spring_torque,
            peak_time,
            brake_held: pt.modes.brake == BrakeMode::Stuck,
            on_supports: pt.modes.deck == DeckMode::OnSupports,
        }
    }
}

/// How the brake takes J1 at an emergency stop, for its log line.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum BrakeOnset {
    /// J1 moves, and the brake slides against it.
    Slides,
    /// J1 is at rest, and the brake holds it there.
    Holds,
    /// J1 slides faster than the smoothed pulse's upper edge `edge`
    /// [rad/s], where the pulse gives no torque, and its speed does not
    /// fall: the brake acts only once the speed falls below the edge.
    Idle { edge: f64 },
    /// J1 slides, and the smoothed pulse is positive at no speed (small
    /// c1, c2): the brake gives no sliding torque, it can only hold J1 at rest.
    NoTorque,
}

impl BrakeOnset {
    /// The onset of a brake just applied to a run at `y`.
    pub(crate) fn of(pt: &Powertrain, y: &State) -> Self {
        let sliding = pt.modes.brake.slides();
        if pt.modes.brake == BrakeMode::Stuck {
            // A hold the load exceeds at once slips in the same instant, and
            // that line follows: no hold to speak of.
            if pt.due_switch(y).is_none() {
                BrakeOnset::Holds
            } else {
                BrakeOnset::Slides
            }
        } else if sliding && pt.brake_without_pulse() {
            BrakeOnset::NoTorque
        } else if let Some(edge) = pt.idle_brake_edge(y) {
            BrakeOnset::Idle { edge }
        } else {
            BrakeOnset::Slides
        }
    }
}

/// A discrete event of the run, for the log (`logEvents`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Event {
    EmergencyStop { t: f64, onset: BrakeOnset },
    BrakeHeld { t: f64, holding_torque: f64 },
    BrakeSlips { t: f64, forward: bool },
    LiftOff { t: f64 },
    Landing { t: f64 },
    DriveBranch { t: f64, what: BranchChange },
    /// The run has recognised self-sustained cycles and steps to a tighter
    /// error target from here (`Simulation::MEMORY_PERIODS`).
    Cycles { t: f64, kind: CycleKind },
    /// A driving squirrel-cage motor leaves the stable part of its curve
    /// through the speed `w1` [rad/s] (`overload`). No mode changes there.
    MotorOverload { t: f64, how: Overload, w1: f64 },
}

/// How a driving squirrel-cage motor leaves the stable part of its curve,
/// the speeds between its breakdown points, slip -sb to sb, where its
/// torque falls as it speeds up and so steadies the motion.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Overload {
    /// It slows below its breakdown speed, `(1 - sb) wSync`: it pulls out.
    PullsOut,
    /// The load drives it faster than its generator breakdown speed,
    /// `(1 + sb) wSync`: it is overhauled.
    Overhauled,
    /// The load turns it backwards through standstill.
    DrivenBackwards,
}

impl Overload {
    pub const ALL: [Overload; 3] = [Overload::PullsOut, Overload::Overhauled, Overload::DrivenBackwards];
}

/// The three kinds of self-sustained cycles a run recognises as it goes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CycleKind {
    /// The brake keeps holding and slipping (from its third hold).
    StickSlip,
    /// The shaft keeps swinging on its own, with no event (from its sixth
    /// swing in a row that keeps its size).
    SelfExcited,
    /// The deck keeps lifting off its supports and landing on them again
    /// (from its first landing).
    Bouncing,
}

impl Event {
    /// When it happened.
    pub fn time(&self) -> f64 {
        match *self {
            Event::EmergencyStop { t, .. }
            | Event::BrakeHeld { t, .. }
            | Event::BrakeSlips { t, .. }
            | Event::LiftOff { t }
            | Event::Landing { t }
            | Event::DriveBranch { t, .. }
            | Event::Cycles { t, .. }
            | Event::MotorOverload { t, .. } => t,
        }
    }

    /// A change of the model's modes that the run finds by itself (all but
    /// the emergency stop, which an input causes, and the recognition of
    /// cycles and a motor's overload, which change no mode): where an
    /// importer that allows it gets the step back early (FMI 3.0).
    pub fn is_located(&self) -> bool {
        match self {
            Event::EmergencyStop { .. } | Event::Cycles { .. } | Event::MotorOverload { .. } => false,
            Event::BrakeHeld { .. } | Event::BrakeSlips { .. } | Event::LiftOff { .. } | Event::Landing { .. } | Event::DriveBranch { .. } => true,
        }
    }
}

impl Event {
    /// The log entry of a mode change at time `t` (none for a quiet one).
    pub(crate) fn of(t: f64, transition: Transition) -> Option<Event> {
        Some(match transition {
            Transition::BrakeHeld { holding_torque } => Event::BrakeHeld { t, holding_torque },
            Transition::BrakeSlips { forward } => Event::BrakeSlips { t, forward },
            Transition::LiftOff => Event::LiftOff { t },
            Transition::Landing { .. } => Event::Landing { t },
            Transition::DriveBranch { what } => Event::DriveBranch { t, what },
            Transition::Quiet => return None,
        })
    }
}

impl fmt::Display for Event {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        // Every number in exponent form where plain digits would run long.
        let t = Num(self.time());
        match *self {
            Event::EmergencyStop { onset, .. } => {
                write!(f, "emergency stop at t = {t} s: drive off, brake on")?;
                match onset {
                    BrakeOnset::Slides => Ok(()),
                    BrakeOnset::Holds => write!(f, ", holding J1 at rest"),
                    BrakeOnset::Idle { edge } => write!(
                        f,
                        ", but J1 slides faster than {} rad/s, the upper edge of the smoothed brake's pulse, which \
                         gives no torque above it, and its speed does not fall: the brake acts only once the speed \
                         falls below that edge, and may never",
                        Num(edge)
                    ),
                    BrakeOnset::NoTorque => write!(
                        f,
                        ", but the smoothed brake's pulse is positive at no speed with these brake.c1 and brake.c2: \
                         it gives no sliding torque, and can only hold J1 once J1 comes to rest"
                    ),
                }
            }
            Event::BrakeHeld { holding_torque, .. } => {
                write!(f, "brake held at t = {t} s (holding torque {} N.m)", Num(holding_torque))
            }
            Event::BrakeSlips { forward, .. } => write!(
                f,
                "brake slips at t = {t} s ({} direction)",
                if forward { "opening" } else { "closing" }
            ),
            Event::LiftOff { .. } => write!(f, "deck lifts off its supports at t = {t} s"),
            Event::Landing { .. } => write!(f, "deck lands on its supports at t = {t} s"),
            Event::DriveBranch { what, .. } => write!(f, "drive law switches at t = {t} s: {}", what.message()),
            Event::MotorOverload { how, w1, .. } => {
                let w1 = Num(w1);
                match how {
                    Overload::PullsOut => write!(
                        f,
                        "motor pulls out at t = {t} s: it slows through its breakdown speed (w1 = {w1} rad/s) while it \
                         drives, and below it its torque falls as it slows"
                    )?,
                    Overload::Overhauled => write!(
                        f,
                        "motor overhauled at t = {t} s: the load drives it through its generator breakdown speed \
                         (w1 = {w1} rad/s), and beyond it its braking torque falls as it speeds up"
                    )?,
                    Overload::DrivenBackwards => {
                        write!(f, "motor driven backwards at t = {t} s: the load turns it back through standstill while it drives")?
                    }
                }
                write!(f, " (logged once a run)")
            }
            Event::Cycles { kind, .. } => {
                let (what, why) = match kind {
                    CycleKind::StickSlip => ("brake in stick-slip cycles from t = ", "its third hold"),
                    CycleKind::Bouncing => (
                        "deck bounces on its supports from t = ",
                        "it fell back after a lift-off: each lift-off after this repeats the bounce",
                    ),
                    CycleKind::SelfExcited => (
                        "shaft swings on its own from t = ",
                        "its swings keep their size for longer than the damping remembers: the motor's torque \
                         rises with its speed faster than the damping takes out",
                    ),
                };
                write!(
                    f,
                    "{what}{t} s ({why}): the cycles' timing errors add up, so the run steps to a hundredth of \
                     its error target from here; where the swings grow, their timing follows the data and the \
                     tolerance only loosely"
                )
            }
        }
    }
}

/// Why `advance` stopped short; the run stays consistent at `t`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SimError {
    StepBudget { t: f64, steps: u64 },
    StepSizeUnderflow { t: f64 },
    NonFinite { t: f64 },
    /// Mode changes follow each other without the time moving on.
    Chattering { t: f64 },
}

impl SimError {
    /// The time up to which the run is valid.
    pub fn time(&self) -> f64 {
        match *self {
            SimError::StepBudget { t, .. }
            | SimError::StepSizeUnderflow { t }
            | SimError::NonFinite { t }
            | SimError::Chattering { t } => t,
        }
    }
}

impl fmt::Display for SimError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let t = Num(self.time());
        match *self {
            SimError::StepBudget { steps, .. } => write!(
                f,
                "step budget of {steps} internal steps used up at t = {t} s; use shorter communication steps"
            ),
            SimError::StepSizeUnderflow { .. } => {
                write!(f, "step size underflow at t = {t} s (the model is too stiff for the tolerance)")
            }
            SimError::NonFinite { .. } => write!(f, "state became NaN or infinite at t = {t} s"),
            SimError::Chattering { .. } => write!(
                f,
                "mode changes chatter at t = {t} s without the time moving on (the model cannot leave this point)"
            ),
        }
    }
}
