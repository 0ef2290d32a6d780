//! The state table of the FMI 3.0 face: the phases (the core's) in which
//! each FMI 3.0 function may be called, as FMI 3.0's Co-Simulation (with
//! Event Mode) and Model Exchange state machines allow, and the interface a
//! function belongs to where the phases do not tell. Every export goes
//! through the core's one check (`Instance::enter`) with its row.
//!
//! Functions of capabilities this FMU does not have (Scheduled Execution,
//! clocks, configuration mode, derivatives) are allowed wherever an
//! instance lives, so that the answer is the reason ("not supported: ...")
//! rather than a state complaint.

use crate::fmi::state_machine::{mask, Call, Interface, Phase};

/// Every function of the FMI 3.0 API (fmi3Functions.h).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Function {
    GetVersion,
    SetDebugLogging,
    InstantiateModelExchange,
    InstantiateCoSimulation,
    InstantiateScheduledExecution,
    FreeInstance,
    EnterInitializationMode,
    ExitInitializationMode,
    EnterEventMode,
    Terminate,
    Reset,
    GetFloat32,
    GetFloat64,
    GetInt8,
    GetUInt8,
    GetInt16,
    GetUInt16,
    GetInt32,
    GetUInt32,
    GetInt64,
    GetUInt64,
    GetBoolean,
    GetString,
    GetBinary,
    GetClock,
    SetFloat32,
    SetFloat64,
    SetInt8,
    SetUInt8,
    SetInt16,
    SetUInt16,
    SetInt32,
    SetUInt32,
    SetInt64,
    SetUInt64,
    SetBoolean,
    SetString,
    SetBinary,
    SetClock,
    GetNumberOfVariableDependencies,
    GetVariableDependencies,
    GetFMUState,
    SetFMUState,
    FreeFMUState,
    SerializedFMUStateSize,
    SerializeFMUState,
    DeserializeFMUState,
    GetDirectionalDerivative,
    GetAdjointDerivative,
    EnterConfigurationMode,
    ExitConfigurationMode,
    GetIntervalDecimal,
    GetIntervalFraction,
    GetShiftDecimal,
    GetShiftFraction,
    SetIntervalDecimal,
    SetIntervalFraction,
    SetShiftDecimal,
    SetShiftFraction,
    EvaluateDiscreteStates,
    UpdateDiscreteStates,
    EnterContinuousTimeMode,
    CompletedIntegratorStep,
    SetTime,
    SetContinuousStates,
    GetContinuousStateDerivatives,
    GetEventIndicators,
    GetContinuousStates,
    GetNominalsOfContinuousStates,
    GetNumberOfEventIndicators,
    GetNumberOfContinuousStates,
    EnterStepMode,
    GetOutputDerivatives,
    DoStep,
    ActivateModelPartition,
}

impl Function {
    #[cfg(test)]
    pub(crate) const ALL: [Function; 75] = [Function::GetVersion, Function::SetDebugLogging, Function::InstantiateModelExchange, Function::InstantiateCoSimulation, Function::InstantiateScheduledExecution, Function::FreeInstance, Function::EnterInitializationMode, Function::ExitInitializationMode, Function::EnterEventMode, Function::Terminate, Function::Reset, Function::GetFloat32, Function::GetFloat64, Function::GetInt8, Function::GetUInt8, Function::GetInt16, Function::GetUInt16, Function::GetInt32, Function::GetUInt32, Function::GetInt64, Function::GetUInt64, Function::GetBoolean, Function::GetString, Function::GetBinary, Function::GetClock, Function::SetFloat32, Function::SetFloat64, Function::SetInt8, Function::SetUInt8, Function::SetInt16, Function::SetUInt16, Function::SetInt32, Function::SetUInt32, Function::SetInt64, Function::SetUInt64, Function::SetBoolean, Function::SetString, Function::SetBinary, Function::SetClock, Function::GetNumberOfVariableDependencies, Function::GetVariableDependencies, Function::GetFMUState, Function::SetFMUState, Function::FreeFMUState, Function::SerializedFMUStateSize, Function::SerializeFMUState, Function::DeserializeFMUState, Function::GetDirectionalDerivative, Function::GetAdjointDerivative, Function::EnterConfigurationMode, Function::ExitConfigurationMode, Function::GetIntervalDecimal, Function::GetIntervalFraction, Function::GetShiftDecimal, Function::GetShiftFraction, Function::SetIntervalDecimal, Function::SetIntervalFraction, Function::SetShiftDecimal, Function::SetShiftFraction, Function::EvaluateDiscreteStates, Function::UpdateDiscreteStates, Function::EnterContinuousTimeMode, Function::CompletedIntegratorStep, Function::SetTime, Function::SetContinuousStates, Function::GetContinuousStateDerivatives, Function::GetEventIndicators, Function::GetContinuousStates, Function::GetNominalsOfContinuousStates, Function::GetNumberOfEventIndicators, Function::GetNumberOfContinuousStates, Function::EnterStepMode, Function::GetOutputDerivatives, Function::DoStep, Function::ActivateModelPartition];

    /// The C name, for log messages.
    pub(crate) const fn name(self) -> &'static str {
        match self {
            Function::GetVersion => "fmi3GetVersion",
            Function::SetDebugLogging => "fmi3SetDebugLogging",
            Function::InstantiateModelExchange => "fmi3InstantiateModelExchange",
            Function::InstantiateCoSimulation => "fmi3InstantiateCoSimulation",
            Function::InstantiateScheduledExecution => "fmi3InstantiateScheduledExecution",
            Function::FreeInstance => "fmi3FreeInstance",
            Function::EnterInitializationMode => "fmi3EnterInitializationMode",
            Function::ExitInitializationMode => "fmi3ExitInitializationMode",
            Function::EnterEventMode => "fmi3EnterEventMode",
            Function::Terminate => "fmi3Terminate",
            Function::Reset => "fmi3Reset",
            Function::GetFloat32 => "fmi3GetFloat32",
            Function::GetFloat64 => "fmi3GetFloat64",
            Function::GetInt8 => "fmi3GetInt8",
            Function::GetUInt8 => "fmi3GetUInt8",
            Function::GetInt16 => "fmi3GetInt16",
            Function::GetUInt16 => "fmi3GetUInt16",
            Function::GetInt32 => "fmi3GetInt32",
            Function::GetUInt32 => "fmi3GetUInt32",
            Function::GetInt64 => "fmi3GetInt64",
            Function::GetUInt64 => "fmi3GetUInt64",
            Function::GetBoolean => "fmi3GetBoolean",
            Function::GetString => "fmi3GetString",
            Function::GetBinary => "fmi3GetBinary",
            Function::GetClock => "fmi3GetClock",
            Function::SetFloat32 => "fmi3SetFloat32",
            Function::SetFloat64 => "fmi3SetFloat64",
            Function::SetInt8 => "fmi3SetInt8",
            Function::SetUInt8 => "fmi3SetUInt8",
            Function::SetInt16 => "fmi3SetInt16",
            Function::SetUInt16 => "fmi3SetUInt16",
            Function::SetInt32 => "fmi3SetInt32",
            Function::SetUInt32 => "fmi3SetUInt32",
            Function::SetInt64 => "fmi3SetInt64",
            Function::SetUInt64 => "fmi3SetUInt64",
            Function::SetBoolean => "fmi3SetBoolean",
            Function::SetString => "fmi3SetString",
            Function::SetBinary => "fmi3SetBinary",
            Function::SetClock => "fmi3SetClock",
            Function::GetNumberOfVariableDependencies => "fmi3GetNumberOfVariableDependencies",
            Function::GetVariableDependencies => "fmi3GetVariableDependencies",
            Function::GetFMUState => "fmi3GetFMUState",
            Function::SetFMUState => "fmi3SetFMUState",
            Function::FreeFMUState => "fmi3FreeFMUState",
            Function::SerializedFMUStateSize => "fmi3SerializedFMUStateSize",
            Function::SerializeFMUState => "fmi3SerializeFMUState",
            Function::DeserializeFMUState => "fmi3DeserializeFMUState",
            Function::GetDirectionalDerivative => "fmi3GetDirectionalDerivative",
            Function::GetAdjointDerivative => "fmi3GetAdjointDerivative",
            Function::EnterConfigurationMode => "fmi3EnterConfigurationMode",
            Function::ExitConfigurationMode => "fmi3ExitConfigurationMode",
            Function::GetIntervalDecimal => "fmi3GetIntervalDecimal",
            Function::GetIntervalFraction => "fmi3GetIntervalFraction",
            Function::GetShiftDecimal => "fmi3GetShiftDecimal",
            Function::GetShiftFraction => "fmi3GetShiftFraction",
            Function::SetIntervalDecimal => "fmi3SetIntervalDecimal",
            Function::SetIntervalFraction => "fmi3SetIntervalFraction",
            Function::SetShiftDecimal => "fmi3SetShiftDecimal",
            Function::SetShiftFraction => "fmi3SetShiftFraction",
            Function::EvaluateDiscreteStates => "fmi3EvaluateDiscreteStates",
            Function::UpdateDiscreteStates => "fmi3UpdateDiscreteStates",
            Function::EnterContinuousTimeMode => "fmi3EnterContinuousTimeMode",
            Function::CompletedIntegratorStep => "fmi3CompletedIntegratorStep",
            Function::SetTime => "fmi3SetTime",
            Function::SetContinuousStates => "fmi3SetContinuousStates",
            Function::GetContinuousStateDerivatives => "fmi3GetContinuousStateDerivatives",
            Function::GetEventIndicators => "fmi3GetEventIndicators",
            Function::GetContinuousStates => "fmi3GetContinuousStates",
            Function::GetNominalsOfContinuousStates => "fmi3GetNominalsOfContinuousStates",
            Function::GetNumberOfEventIndicators => "fmi3GetNumberOfEventIndicators",
            Function::GetNumberOfContinuousStates => "fmi3GetNumberOfContinuousStates",
            Function::EnterStepMode => "fmi3EnterStepMode",
            Function::GetOutputDerivatives => "fmi3GetOutputDerivatives",
            Function::DoStep => "fmi3DoStep",
            Function::ActivateModelPartition => "fmi3ActivateModelPartition",
        }
    }
}

use Phase::{
    Error as Er, EventMode as Event, Fatal as Fa, InitializationMode as Init, Instantiated as Inst, StartAndEnd as Start,
    StepComplete as Step, StepFailed as Failed, Terminated as Term, ContinuousTimeMode as Continuous,
};

const EVERYWHERE: u16 = mask(&Phase::ALL);
/// Where an instance exists and is not broken.
const LIVE: u16 = mask(&[Inst, Init, Step, Failed, Event, Continuous, Term, Er]);
/// Where values can be read: FMI 3.0 allows it from Instantiated on (start
/// values), after a discarded step and in Error for debugging only.
const READABLE: u16 = mask(&[Inst, Init, Step, Failed, Event, Continuous, Term, Er]);
/// Where variables can be set (which ones is the core's per-variable check).
const SETTABLE: u16 = mask(&[Inst, Init, Step, Event, Continuous]);
/// Where the results of a Model Exchange run can be read.
const ME_READABLE: u16 = mask(&[Event, Continuous, Term, Er]);

/// The states in which `f` may be called.
///
/// As in FMI 2.0, fmi3FreeInstance and fmi3FreeFMUState are also allowed in
/// Fatal: this FMU enters Fatal only after a caught panic in one instance,
/// which Rust's memory safety keeps inside it, so releasing is safe.
pub(crate) const fn allowed(f: Function) -> u16 {
    use Function as F;
    match f {
        F::GetVersion => EVERYWHERE,
        F::InstantiateModelExchange | F::InstantiateCoSimulation | F::InstantiateScheduledExecution => Start.bit(),
        F::SetDebugLogging | F::Reset => LIVE,
        F::FreeInstance | F::FreeFMUState => LIVE | Fa.bit(),
        F::EnterInitializationMode => Inst.bit(),
        F::ExitInitializationMode => Init.bit(),
        // Co-Simulation with eventModeUsed from Step Mode; Model Exchange
        // from Continuous-Time Mode.
        F::EnterEventMode => mask(&[Step, Continuous]),
        F::UpdateDiscreteStates | F::EnterStepMode => Event.bit(),
        F::DoStep => Step.bit(),
        F::Terminate => mask(&[Step, Failed, Event, Continuous]),
        // Model Exchange (FMI 3.0 §3.2).
        F::EnterContinuousTimeMode => Event.bit(),
        F::CompletedIntegratorStep | F::SetContinuousStates => Continuous.bit(),
        F::SetTime => mask(&[Event, Continuous]),
        F::GetContinuousStateDerivatives | F::GetEventIndicators | F::GetContinuousStates => ME_READABLE,
        F::GetNominalsOfContinuousStates => mask(&[Inst, Init]) | ME_READABLE,
        F::GetNumberOfEventIndicators | F::GetNumberOfContinuousStates => LIVE,
        F::GetFloat32 | F::GetFloat64 | F::GetInt8 | F::GetUInt8 | F::GetInt16 | F::GetUInt16 | F::GetInt32 | F::GetUInt32
        | F::GetInt64 | F::GetUInt64 | F::GetBoolean | F::GetString | F::GetBinary => READABLE,
        F::SetFloat32 | F::SetFloat64 | F::SetInt8 | F::SetUInt8 | F::SetInt16 | F::SetUInt16 | F::SetInt32 | F::SetUInt32
        | F::SetInt64 | F::SetUInt64 | F::SetBoolean | F::SetString | F::SetBinary => SETTABLE,
        F::GetFMUState | F::SetFMUState | F::SerializedFMUStateSize | F::SerializeFMUState | F::DeserializeFMUState => LIVE,
        // Not supported: the body says why.
        F::GetClock
        | F::SetClock
        | F::GetNumberOfVariableDependencies
        | F::GetVariableDependencies
        | F::GetDirectionalDerivative
        | F::GetAdjointDerivative
        | F::EnterConfigurationMode
        | F::ExitConfigurationMode
        | F::GetIntervalDecimal
        | F::GetIntervalFraction
        | F::GetShiftDecimal
        | F::GetShiftFraction
        | F::SetIntervalDecimal
        | F::SetIntervalFraction
        | F::SetShiftDecimal
        | F::SetShiftFraction
        | F::EvaluateDiscreteStates
        | F::GetOutputDerivatives
        | F::ActivateModelPartition => LIVE,
    }
}

// fmi3GetVersion does no state check: the table must allow it everywhere.
const _: () = assert!(allowed(Function::GetVersion) == EVERYWHERE);

/// The interface a function belongs to where the phases do not tell. From
/// Event Mode, which both interfaces have, a Co-Simulation instance goes on
/// to Step Mode and a Model Exchange one to Continuous-Time Mode; each
/// interface's run and mode functions work only on its own run. The
/// queries of the model's sizes and nominals answer for both.
pub(crate) const fn interface(f: Function) -> Option<Interface> {
    use Function as F;
    match f {
        F::EnterStepMode | F::DoStep => Some(Interface::CoSimulation),
        F::EnterContinuousTimeMode
        | F::CompletedIntegratorStep
        | F::SetTime
        | F::SetContinuousStates
        | F::GetContinuousStateDerivatives
        | F::GetEventIndicators
        | F::GetContinuousStates => Some(Interface::ModelExchange),
        _ => None,
    }
}

impl Call for Function {
    fn name(self) -> &'static str {
        Function::name(self)
    }
    fn allowed(self) -> u16 {
        allowed(self)
    }
    fn interface(self) -> Option<Interface> {
        interface(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fmi::state_machine::{check, Refusal};

    fn ok(f: Function, s: Phase) -> bool {
        check(allowed(f), s).is_ok()
    }

    #[test]
    fn co_simulation_with_event_mode_is_allowed() {
        use Function as F;
        assert!(ok(F::InstantiateCoSimulation, Start));
        assert!(ok(F::SetFloat64, Inst));
        assert!(ok(F::EnterInitializationMode, Inst));
        assert!(ok(F::GetFloat64, Init));
        assert!(ok(F::ExitInitializationMode, Init));
        assert!(ok(F::UpdateDiscreteStates, Event));
        assert!(ok(F::SetBoolean, Event));
        assert!(ok(F::GetBoolean, Event));
        assert!(ok(F::EnterStepMode, Event));
        assert!(ok(F::DoStep, Step));
        assert!(ok(F::EnterEventMode, Step));
        assert!(ok(F::Terminate, Step));
        assert!(ok(F::GetFloat64, Term));
        assert!(ok(F::FreeInstance, Term));
    }

    #[test]
    fn wrong_sequences_are_refused() {
        use Function as F;
        for (f, s) in [
            (F::DoStep, Inst),
            (F::DoStep, Init),
            (F::DoStep, Event),
            (F::DoStep, Failed),
            (F::EnterStepMode, Step),
            (F::UpdateDiscreteStates, Step),
            (F::EnterEventMode, Init),
            (F::ExitInitializationMode, Step),
            (F::SetFloat64, Term),
            (F::SetFloat64, Failed),
            (F::Terminate, Init),
        ] {
            assert_eq!(check(allowed(f), s), Err(Refusal::WrongState), "{} in {}", f.name(), s.fmi3_name());
        }
    }

    #[test]
    fn fatal_answers_fatal_to_all_but_freeing_and_the_version() {
        for f in Function::ALL {
            let r = check(allowed(f), Fa);
            match f {
                Function::GetVersion | Function::FreeInstance | Function::FreeFMUState => assert_eq!(r, Ok(()), "{}", f.name()),
                _ => assert_eq!(r, Err(Refusal::Fatal), "{}", f.name()),
            }
        }
    }

    #[test]
    fn instantiation_only_without_an_instance() {
        for f in Function::ALL {
            let expected = matches!(
                f,
                Function::InstantiateCoSimulation
                    | Function::InstantiateModelExchange
                    | Function::InstantiateScheduledExecution
                    | Function::GetVersion
            );
            assert_eq!(ok(f, Start), expected, "{}", f.name());
        }
    }
}
