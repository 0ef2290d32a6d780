//! The life cycle of an instance, whatever the FMI version: its phases
//! (the standards' "states") as bit flags, and the one check of a call
//! against the set of phases its face's table allows it in. Each face has
//! its table of allowed phases per function (`fmi2/state_machine.rs`,
//! `fmi3/state_machine.rs`); every exported function goes through
//! `Instance::enter` with it before doing anything else, so the calling
//! sequence is enforced in exactly one place, as the Reference FMUs do with
//! their state masks.
//!
//! The tables answer the function-level question only. The variable-level
//! footnotes (a fixed parameter may be set only before leaving
//! initialization, an input at any time setting is allowed, outputs never)
//! are applied per variable in `instance.rs`.

/// A phase of the instance. Bit flags, so that a set of phases is a mask.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u16)]
pub(crate) enum Phase {
    /// No instance exists. Never the phase of a live instance; it is in the
    /// tables because instantiation is allowed only there.
    StartAndEnd = 1 << 0,
    Instantiated = 1 << 1,
    InitializationMode = 1 << 2,
    /// FMI 2.0 StepComplete, FMI 3.0 Step Mode.
    StepComplete = 1 << 3,
    /// Never entered: steps are synchronous (FMI 2.0 canRunAsynchronuously = false).
    StepInProgress = 1 << 4,
    /// After a discarded step: values can be read, the step cannot go on.
    StepFailed = 1 << 5,
    /// Never entered: there is never a step in progress to cancel.
    StepCanceled = 1 << 6,
    Terminated = 1 << 7,
    Error = 1 << 8,
    Fatal = 1 << 9,
    /// Event Mode: Model Exchange (FMI 2.0 and 3.0), and FMI 3.0
    /// Co-Simulation with hasEventMode.
    EventMode = 1 << 10,
    /// Model Exchange: the importer integrates the continuous states.
    ContinuousTimeMode = 1 << 11,
}

impl Phase {
    pub(crate) const ALL: [Phase; 12] = [
        Phase::StartAndEnd,
        Phase::Instantiated,
        Phase::InitializationMode,
        Phase::StepComplete,
        Phase::StepInProgress,
        Phase::StepFailed,
        Phase::StepCanceled,
        Phase::Terminated,
        Phase::Error,
        Phase::Fatal,
        Phase::EventMode,
        Phase::ContinuousTimeMode,
    ];

    pub(crate) const fn bit(self) -> u16 {
        self as u16
    }

    /// The state's name as FMI 2.0 spells it, for log messages.
    pub(crate) const fn name(self) -> &'static str {
        match self {
            Phase::StartAndEnd => "StartAndEnd",
            Phase::Instantiated => "Instantiated",
            Phase::InitializationMode => "InitializationMode",
            Phase::StepComplete => "StepComplete",
            Phase::StepInProgress => "StepInProgress",
            Phase::StepFailed => "StepFailed",
            Phase::StepCanceled => "StepCanceled",
            Phase::Terminated => "Terminated",
            Phase::Error => "Error",
            Phase::Fatal => "Fatal",
            Phase::EventMode => "EventMode",
            Phase::ContinuousTimeMode => "ContinuousTimeMode",
        }
    }

    /// The state's name as FMI 3.0 spells it.
    pub(crate) const fn fmi3_name(self) -> &'static str {
        match self {
            Phase::StepComplete => "StepMode",
            Phase::StepFailed => "StepMode (after a discarded step)",
            other => other.name(),
        }
    }

    /// The stable code of the phase in a serialized FMU state.
    pub(crate) const fn code(self) -> u8 {
        match self {
            Phase::StartAndEnd => 0,
            Phase::Instantiated => 1,
            Phase::InitializationMode => 2,
            Phase::StepComplete => 3,
            Phase::StepInProgress => 4,
            Phase::StepFailed => 5,
            Phase::StepCanceled => 6,
            Phase::Terminated => 7,
            Phase::Error => 8,
            Phase::Fatal => 9,
            Phase::EventMode => 10,
            Phase::ContinuousTimeMode => 11,
        }
    }

    pub(crate) fn from_code(code: u8) -> Option<Phase> {
        Phase::ALL.into_iter().find(|s| s.code() == code)
    }
}

/// The set of phases as a mask.
pub(crate) const fn mask(phases: &[Phase]) -> u16 {
    let mut m = 0;
    let mut i = 0;
    while i < phases.len() {
        m |= phases[i].bit();
        i += 1;
    }
    m
}

/// The interface an instance was made for, and that some functions belong to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Interface {
    CoSimulation,
    ModelExchange,
}

impl Interface {
    pub(crate) fn of(model_exchange: bool) -> Interface {
        if model_exchange {
            Interface::ModelExchange
        } else {
            Interface::CoSimulation
        }
    }

    pub(crate) fn name(self) -> &'static str {
        match self {
            Interface::CoSimulation => "Co-Simulation",
            Interface::ModelExchange => "Model Exchange",
        }
    }
}

/// A function of a face's C API, with its row of the face's table.
pub(crate) trait Call: Copy {
    /// The C name, for log messages.
    fn name(self) -> &'static str;
    /// The phases in which the function may be called.
    fn allowed(self) -> u16;
    /// The one interface whose instances may call the function, where the
    /// phases do not already tell: FMI 3.0's Event Mode is a phase of both.
    fn interface(self) -> Option<Interface> {
        None
    }
}

/// Why a call is refused before it does anything.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Refusal {
    /// The instance is broken: every call but the freeing ones answers Fatal.
    Fatal,
    /// Not allowed in this phase: Error, the instance is unchanged.
    WrongState,
}

/// The one check of the calling sequence.
pub(crate) fn check(allowed: u16, s: Phase) -> Result<(), Refusal> {
    if allowed & s.bit() != 0 {
        Ok(())
    } else if s == Phase::Fatal {
        Err(Refusal::Fatal)
    } else {
        Err(Refusal::WrongState)
    }
}

/// The phases of `allowed`, named by `name`, for the log message of a refusal.
pub(crate) fn names(allowed: u16, name: fn(Phase) -> &'static str) -> String {
    let names: Vec<&str> = Phase::ALL.iter().filter(|s| allowed & s.bit() != 0).map(|&s| name(s)).collect();
    names.join(", ")
}
