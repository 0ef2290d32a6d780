//! One FMU instance: the semantics of every FMI call on Rust values,
//! whatever the FMI version. The faces (`fmi2/`, `fmi3/`) turn their C
//! arguments into these values and guard each call.
//!
//! Two kinds of failure are told apart:
//! - a wrong call (wrong state, bad argument, unknown value reference, a
//!   value refused at set) is answered with Error and leaves the instance
//!   exactly as it was, so the importer can correct the call;
//! - a model failure (parameters refused when initialization ends) moves
//!   the instance to Error, from which reset, restoring an FMU state and
//!   freeing recover.

use super::description::{by_vr, Causality, LogCategory, VarInfo, Variability, DEFAULT_TOLERANCE, ENUM_TYPES, TIME_VR};
use super::logging::{Logger, Status};
use crate::num::Num;
use super::state_machine::{self, Call, Interface, Phase, Refusal};
use super::value::{Kind, Value};
use super::variables::{self, Binding, Calculated, Refused};
use super::Standard;
use crate::model::params::{ParamError, Parameters};
use crate::simulation::{Event, Exchange, Inputs, Locals, Outputs, SimError, Simulation};
use std::cell::Cell;

/// How far `currentCommunicationPoint` may be from the FMU's time, relative
/// to max(1, |t|). The FMU's time after a step is exactly ccp + h as the
/// importer computed them; an importer that computes its next point another
/// way (FMPy: start + n * interval) is off by a few ulps, which this covers
/// with a wide margin while still catching a real jump in time.
pub(crate) const TIME_TOLERANCE: f64 = 1e3 * f64::EPSILON;

pub(crate) fn same_time(a: f64, b: f64) -> bool {
    (a - b).abs() <= TIME_TOLERANCE * b.abs().max(1.0)
}

/// What the importer said about the experiment (fmi2SetupExperiment,
/// fmi3EnterInitializationMode).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Experiment {
    pub tolerance: Option<f64>,
    pub start_time: f64,
    pub stop_time: Option<f64>,
}

impl Default for Experiment {
    fn default() -> Self {
        Experiment { tolerance: None, start_time: 0.0, stop_time: None }
    }
}

/// Everything an FMU state holds: the model's run and the FMI-side state
/// around it. Logging settings and the logger are the importer's and are
/// not part of it.
#[derive(Clone, Debug)]
pub(crate) struct Session {
    pub state: Phase,
    pub params: Parameters,
    pub inputs: Inputs,
    pub experiment: Experiment,
    /// The FMU's time; after a refused step, the last successful time.
    pub time: f64,
    /// Present from the end of initialization on (Co-Simulation).
    pub sim: Option<Simulation>,
    /// Present from the end of initialization on (Model Exchange).
    pub exchange: Option<Exchange>,
    /// After a discarded step: the model cannot go on.
    pub terminated: bool,
}

impl Session {
    /// As instantiation leaves it: start values of the model description.
    pub(crate) fn start() -> Session {
        let (params, inputs) = variables::start_values();
        Session { state: Phase::Instantiated, params, inputs, experiment: Experiment::default(), time: 0.0, sim: None, exchange: None, terminated: false }
    }
}

/// Whether the model could go on after `e` with a shorter step from a
/// restored state. Exhaustive: a new kind of failure needs a decision.
fn can_go_on(e: &SimError) -> bool {
    match e {
        SimError::StepBudget { .. } => true,
        SimError::StepSizeUnderflow { .. } | SimError::NonFinite { .. } | SimError::Chattering { .. } => false,
    }
}

/// How a step may end before its communication point (FMI 3.0 arguments
/// of fmi3InstantiateCoSimulation; FMI 2.0 has neither).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(crate) struct StepOptions {
    /// earlyReturnAllowed: a step returns at the first located event inside it.
    pub early_return: bool,
    /// eventModeUsed: a step that meets an event asks for Event Mode.
    pub event_mode: bool,
}

/// What a step reports besides its status.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct StepReport {
    pub status: Status,
    /// The step ended at an event before its communication point.
    pub early_return: bool,
    /// A located event happened in the step (eventHandlingNeeded).
    pub event: bool,
    /// The model cannot go on.
    pub terminate: bool,
    /// Where the step ended: the communication point, an event, or where
    /// a failure stopped it.
    pub last_successful_time: f64,
}

const INSTANCE_MAGIC: u64 = u64::from_le_bytes(*b"MBPTinst");

/// `repr(C)` keeps `magic` first, where the faces check it.
#[repr(C)]
pub(crate) struct Instance {
    magic: u64,
    pub(crate) log: Logger,
    pub(crate) standard: Standard,
    pub(crate) options: StepOptions,
    /// Instantiated for Model Exchange: the importer's solver integrates.
    pub(crate) model_exchange: bool,
    pub(crate) run: Session,
    /// Outputs of a trial set-up in InitializationMode; cleared by every
    /// change of parameters or inputs.
    preview: Option<Outputs>,
    /// The C name of the call under way, for its messages (set by `enter`).
    call: Cell<&'static str>,
}

impl Instance {
    pub(crate) fn new(log: Logger, standard: Standard) -> Instance {
        Instance {
            magic: INSTANCE_MAGIC,
            log,
            standard,
            options: StepOptions::default(),
            model_exchange: false,
            run: Session::start(),
            preview: None,
            call: Cell::new(standard.prefix()),
        }
    }

    pub(crate) fn has_valid_magic(&self) -> bool {
        self.magic == INSTANCE_MAGIC
    }

    /// Makes a stale pointer to a freed instance recognisable for as long
    /// as the allocator has not reused the memory.
    pub(crate) fn clear_magic(&mut self) {
        self.magic = 0;
    }

    /// Names the call under way without the state check (unit tests call
    /// the semantics directly).
    #[cfg(test)]
    pub(crate) fn calling(&mut self, f: impl Call) -> &mut Self {
        self.call.set(f.name());
        self
    }

    /// The C name of the call under way.
    pub(crate) fn call_name(&self) -> &'static str {
        self.call.get()
    }

    /// Logs an error of the call under way and answers Error.
    pub(crate) fn error(&self, message: impl AsRef<str>) -> Status {
        self.log.status(Status::Error, &format!("{}: {}", self.call.get(), message.as_ref()));
        Status::Error
    }

    /// The name of a phase as this instance's standard spells it.
    pub(crate) fn phase_name(&self, s: Phase) -> &'static str {
        match self.standard {
            Standard::Fmi2 => s.name(),
            Standard::Fmi3 => s.fmi3_name(),
        }
    }

    /// The one check of the calling sequence, before a call does anything.
    pub(crate) fn enter(&self, f: impl Call) -> Result<(), Status> {
        self.call.set(f.name());
        let checked = state_machine::check(f.allowed(), self.run.state);
        // A broken instance answers Fatal to everything; a live one refuses
        // the other interface's functions before asking the phase.
        if checked != Err(Refusal::Fatal) {
            let mine = Interface::of(self.model_exchange);
            if let Some(theirs) = f.interface().filter(|&i| i != mine) {
                return Err(self.error(format!("a {} function, but this instance was instantiated for {}", theirs.name(), mine.name())));
            }
        }
        match checked {
            Ok(()) => Ok(()),
            Err(Refusal::Fatal) => {
                self.log.status(
                    Status::Fatal,
                    &format!(
                        "{}: refused, the instance failed earlier (state Fatal); only {}FreeInstance is possible",
                        f.name(),
                        self.standard.prefix()
                    ),
                );
                Err(Status::Fatal)
            }
            Err(Refusal::WrongState) => {
                let name = match self.standard {
                    Standard::Fmi2 => Phase::name,
                    Standard::Fmi3 => Phase::fmi3_name,
                };
                Err(self.error(format!(
                    "not allowed in state {} (allowed in: {})",
                    self.phase_name(self.run.state),
                    state_machine::names(f.allowed(), name)
                )))
            }
        }
    }

    /// After a caught panic: the instance is in an unknown condition and
    /// only answers Fatal from now on.
    pub(crate) fn poison(&mut self, f: impl Call, panic_message: &str) {
        self.run.state = Phase::Fatal;
        self.preview = None;
        self.log.status(Status::Fatal, &format!("{}: internal failure: {panic_message}", f.name()));
    }

    // -- Set-up and life cycle ------------------------------------------------

    pub(crate) fn set_debug_logging(&mut self, on: bool, categories: &[&std::ffi::CStr]) -> Status {
        match self.log.set_debug_logging(on, categories) {
            Ok(()) => Status::Ok,
            Err(e) => self.error(e),
        }
    }

    pub(crate) fn setup_experiment(&mut self, tolerance: Option<f64>, start_time: f64, stop_time: Option<f64>) -> Status {
        if let Some(tol) = tolerance {
            if !(tol.is_finite() && tol > 0.0) {
                return self.error(format!("tolerance = {} must be finite and > 0", Num(tol)));
            }
        }
        if !start_time.is_finite() {
            return self.error(format!("startTime = {} must be finite", Num(start_time)));
        }
        if let Some(stop) = stop_time {
            if !(stop.is_finite() && stop >= start_time) {
                return self.error(format!("stopTime = {} must be finite and >= startTime = {}", Num(stop), Num(start_time)));
            }
        }
        self.run.experiment = Experiment { tolerance, start_time, stop_time };
        self.run.time = start_time;
        self.preview = None;
        // The simulation clamps the tolerance to what it can honour; say so
        // rather than silently integrating with another one.
        let (tight, loose) = Simulation::TOLERANCE_RANGE;
        match tolerance {
            Some(tol) if !(tight..=loose).contains(&tol) => {
                let used = tol.clamp(tight, loose);
                self.log.status(
                    Status::Warning,
                    &format!("{}: tolerance = {tol:e} is outside [{tight:e}, {loose:e}]; the stepper uses {used:e}", self.call.get()),
                );
                Status::Warning
            }
            _ => Status::Ok,
        }
    }

    pub(crate) fn enter_initialization_mode(&mut self) -> Status {
        self.run.state = Phase::InitializationMode;
        self.run.time = self.run.experiment.start_time;
        Status::Ok
    }

    /// A run on the current values, for the experiment's stop time if one was
    /// declared (steps past it are refused); `Simulation` validates the parameters,
    /// and the calculated parameters must not overflow.
    fn new_simulation(run: &Session) -> Result<Simulation, ParamError> {
        let e = &run.experiment;
        let tolerance = e.tolerance.or(Some(DEFAULT_TOLERANCE));
        let sim = Simulation::with_stop_time(run.params, e.start_time, e.stop_time, tolerance, run.inputs)?;
        Calculated::checked(&run.params)?;
        Ok(sim)
    }

    /// Ends initialization in `next` (FMI 3.0 with eventModeUsed: Event Mode).
    pub(crate) fn exit_initialization_mode(&mut self, next: Phase) -> Status {
        if self.model_exchange {
            return self.exit_initialization_exchange();
        }
        match Self::new_simulation(&self.run) {
            Ok(sim) => {
                let run = &mut self.run;
                run.sim = Some(sim);
                run.time = run.experiment.start_time;
                run.terminated = false;
                run.state = next;
                self.preview = None;
                Status::Ok
            }
            Err(e) => {
                self.run.state = Phase::Error;
                self.error(format!("parameters refused: {e}"))
            }
        }
    }

    /// FMI 3.0 fmi3EnterEventMode and fmi3EnterStepMode.
    pub(crate) fn enter_phase(&mut self, next: Phase) -> Status {
        self.run.state = next;
        Status::Ok
    }

    pub(crate) fn terminate(&mut self) -> Status {
        self.run.state = Phase::Terminated;
        Status::Ok
    }

    pub(crate) fn reset(&mut self) -> Status {
        self.run = Session::start();
        self.preview = None;
        Status::Ok
    }

    // -- Values -----------------------------------------------------------

    fn lookup(&self, vr: u32) -> Result<&'static VarInfo, Status> {
        by_vr(vr).ok_or_else(|| self.error(format!("unknown value reference {vr}")))
    }

    /// The name of the getter or setter family for `kind` (`Real`, `Float64`, ...).
    fn wrong_type(&self, info: &VarInfo) -> Status {
        let kind = match info.kind {
            Kind::Real => "a Real",
            Kind::Integer if info.declared_type.is_some() => "an Enumeration",
            Kind::Integer => "an Integer",
            Kind::Boolean => "a Boolean",
        };
        let call = self.call.get();
        let verb = if call.get(4..7) == Some("Get") { "Get" } else { "Set" };
        let family = self.standard.type_name(info.kind);
        self.error(format!("value reference {} is {}, {kind} variable: use {}{verb}{family}", info.vr, info.name, self.standard.prefix()))
    }

    /// The outputs now: those of the run, or in InitializationMode (and in
    /// Error before any run) those of a trial set-up on the current values.
    fn outputs(&mut self) -> Result<Outputs, Status> {
        if let Some(ex) = &self.run.exchange {
            return Ok(ex.outputs());
        }
        if let Some(sim) = &self.run.sim {
            return Ok(sim.outputs());
        }
        if let Some(o) = self.preview {
            return Ok(o);
        }
        match Self::new_simulation(&self.run) {
            Ok(sim) => {
                let o = sim.outputs();
                self.preview = Some(o);
                Ok(o)
            }
            Err(e) => Err(self.unavailable("outputs", &e)),
        }
    }

    /// The Model Exchange locals now: of the run, or before it of a trial
    /// set-up on the current values.
    fn locals(&mut self) -> Result<Locals, Status> {
        if let Some(ex) = &self.run.exchange {
            return Ok(ex.locals());
        }
        if let Some(sim) = &self.run.sim {
            return Ok(sim.locals());
        }
        match Self::new_simulation(&self.run) {
            Ok(sim) => Ok(sim.locals()),
            Err(e) => Err(self.unavailable("states and event indicators", &e)),
        }
    }

    fn calculated(&self) -> Result<Calculated, Status> {
        // After initialization the parameters are known valid.
        if self.run.sim.is_none() {
            return Calculated::checked_valid(&self.run.params).map_err(|e| self.unavailable("calculated parameters", &e));
        }
        Ok(Calculated::of(&self.run.params))
    }

    fn unavailable(&self, what: &str, e: &ParamError) -> Status {
        self.error(format!("the {what} cannot be computed while the parameters are invalid: {e}"))
    }

    /// Whether `info` may be set now (the variable-level footnotes of the
    /// standards' state tables); the function-level check was done by `enter`.
    fn check_settable(&self, info: &VarInfo) -> Result<(), Status> {
        match (info.causality, info.variability) {
            (Causality::Input, _) => Ok(()),
            (Causality::Parameter, Variability::Fixed) => {
                if matches!(self.run.state, Phase::Instantiated | Phase::InitializationMode) {
                    Ok(())
                } else {
                    Err(self.error(format!(
                        "{} is a fixed parameter: it can be set only before {}ExitInitializationMode (state is {})",
                        info.name,
                        self.standard.prefix(),
                        self.phase_name(self.run.state)
                    )))
                }
            }
            (Causality::Parameter, _) => Err(self.error(format!("{} cannot be set (variability {:?})", info.name, info.variability))),
            (Causality::Output, _) => Err(self.error(format!("{} is an output: it cannot be set", info.name))),
            (Causality::Calculated, _) => Err(self.error(format!("{} is a calculated parameter: it cannot be set", info.name))),
            (Causality::Local, _) => Err(self.error(format!(
                "{} is a local variable: it cannot be set (Model Exchange sets the states with {}SetContinuousStates)",
                info.name,
                self.standard.prefix()
            ))),
        }
    }

    /// Reads the variables `vrs` of kind `kind` into `values`, converted by `put`.
    pub(crate) fn get<T>(&mut self, vrs: &[u32], values: &mut [T], kind: Kind, put: fn(Value) -> T) -> Status {
        for (&vr, value) in vrs.iter().zip(values.iter_mut()) {
            if self.standard == Standard::Fmi3 && vr == TIME_VR && kind == Kind::Real {
                *value = put(Value::Real(self.run.time));
                continue;
            }
            let info = match self.lookup(vr) {
                Ok(i) => i,
                Err(s) => return s,
            };
            if info.kind != kind {
                return self.wrong_type(info);
            }
            // The one read path: outputs and calculated parameters are
            // computed only when asked for.
            let x = match variables::binding(info.var) {
                Binding::Parameter(f) => (f.get)(&self.run.params),
                Binding::Input(f) => (f.get)(&self.run.inputs),
                Binding::Output(get) => match self.outputs() {
                    Ok(o) => get(&o),
                    Err(s) => return s,
                },
                Binding::Local(get) => match self.locals() {
                    Ok(l) => get(&l),
                    Err(s) => return s,
                },
                Binding::Calculated(get) => match self.calculated() {
                    Ok(c) => get(&c),
                    Err(s) => return s,
                },
            };
            *value = put(x);
        }
        Status::Ok
    }

    /// Sets are all or nothing: the values go into copies, which replace the
    /// originals only if every value was accepted.
    pub(crate) fn set<T: Copy>(&mut self, vrs: &[u32], values: &[T], kind: Kind, take: fn(T) -> Value) -> Status {
        let (mut params, mut inputs) = (self.run.params, self.run.inputs);
        for (&vr, &x) in vrs.iter().zip(values) {
            if self.standard == Standard::Fmi3 && vr == TIME_VR {
                return self.error("time (value reference 0) is the independent variable: it cannot be set");
            }
            let info = match self.lookup(vr) {
                Ok(i) => i,
                Err(s) => return s,
            };
            if info.kind != kind {
                return self.wrong_type(info);
            }
            if let Err(s) = self.check_settable(info) {
                return s;
            }
            let value = take(x);
            if let Value::Real(r) = value {
                if !r.is_finite() {
                    return self.error(format!("{} = {} refused: parameters and inputs must be finite", info.name, Num(r)));
                }
            }
            match variables::write(info, &mut params, &mut inputs, value) {
                Ok(()) => {}
                Err(Refused::BadValue) => {
                    let shown = match value {
                        Value::Integer(i) => i.to_string(),
                        other => format!("{:?}", other),
                    };
                    return self.error(format!("{} = {shown} refused: {}", info.name, items_text(info)));
                }
                Err(Refused::NotSettable(_)) => return self.check_settable(info).err().unwrap_or(Status::Error),
            }
        }
        if params != self.run.params || inputs != self.run.inputs {
            self.preview = None;
        }
        self.run.params = params;
        self.run.inputs = inputs;
        if let Some(ex) = self.run.exchange.as_mut() {
            ex.set_inputs(inputs);
        }
        Status::Ok
    }

    /// A type this model has no variables of (String, and in FMI 3.0 the
    /// other integer and float widths, Binary, Clock): every value
    /// reference is wrong.
    pub(crate) fn absent_type(&mut self, vrs: &[u32], type_name: &str) -> Status {
        match vrs.first() {
            None => Status::Ok,
            Some(&vr) if self.standard == Standard::Fmi3 && vr == TIME_VR => {
                self.error(format!("time (value reference 0) is a Float64 variable, not {type_name}"))
            }
            Some(&vr) => match by_vr(vr) {
                Some(info) => self.wrong_type(info),
                None => self.error(format!("unknown value reference {vr} (this model has no {type_name} variables)")),
            },
        }
    }

    // -- Stepping -----------------------------------------------------------

    /// One communication step from `ccp` over `h`, ending early at the first
    /// located event inside it when the options ask for it.
    pub(crate) fn do_step(&mut self, ccp: f64, h: f64) -> StepReport {
        let t = self.run.time;
        let refused = |status| StepReport { status, early_return: false, event: false, terminate: false, last_successful_time: t };
        if !(h.is_finite() && h > 0.0) {
            return refused(self.error(format!("communicationStepSize = {} must be finite and > 0", Num(h))));
        }
        if !(ccp.is_finite() && same_time(ccp, t)) {
            return refused(self.error(format!(
                "currentCommunicationPoint = {} is not the FMU's time {}; to repeat or go back, restore an FMU state first",
                Num(ccp),
                Num(t)
            )));
        }
        let t_end = ccp + h;
        if !t_end.is_finite() {
            return refused(self.error(format!("currentCommunicationPoint + communicationStepSize = {} is not finite", Num(t_end))));
        }
        if let Some(stop) = self.run.experiment.stop_time {
            if t_end > stop && !same_time(t_end, stop) {
                return refused(self.error(format!(
                    "the step would end at t = {}, past stopTime = {} of {}",
                    Num(t_end),
                    Num(stop),
                    self.standard.experiment_call()
                )));
            }
        }
        let call = self.call.get();
        let (options, standard) = (self.options, self.standard);
        let Instance { log, run, .. } = self;
        let Some(sim) = run.sim.as_mut() else {
            // Step mode always has a run; this is a defect, not a user error.
            log.status(Status::Error, &format!("{call}: internal inconsistency: no run in state {}", run.state.name()));
            return refused(Status::Error);
        };
        sim.set_inputs(run.inputs);
        // Format only what will be logged: with logEvents off an event costs
        // no allocation.
        let log_event = |log: &Logger, e: &Event| {
            if log.is_enabled(LogCategory::logEvents) {
                log.log(Status::Ok, LogCategory::logEvents, &e.to_string())
            }
        };
        let mut target = t_end;
        let result = if options.early_return {
            // The step runs to its end on the run itself, noting the events.
            // If a located one lies inside, the run goes back to the copy
            // taken before and advances exactly to it, which then continues
            // as one uninterrupted step would (the steps do not depend on
            // where a communication point lies). Steps without an event
            // cost one pass and a copy.
            let before = sim.clone();
            let mut events: Vec<Event> = Vec::new();
            let mut result = sim.advance(t_end, &mut |e: &Event| events.push(*e));
            let first = events.iter().find(|e| e.is_located() && e.time() > t).map(Event::time);
            if let Some(te) = first.filter(|&te| te < t_end) {
                *sim = before;
                events.clear();
                result = sim.advance(te, &mut |e: &Event| events.push(*e));
                target = te;
            }
            events.iter().for_each(|e| log_event(log, e));
            result
        } else {
            sim.advance(t_end, &mut |e: &Event| log_event(log, e))
        };
        match result {
            Ok(()) => {
                run.time = target;
                StepReport {
                    status: Status::Ok,
                    early_return: target < t_end,
                    // Event Mode is asked for only where the step returned at
                    // the event: the importer handles it at that time.
                    event: options.event_mode && target < t_end,
                    terminate: false,
                    last_successful_time: target,
                }
            }
            Err(e) => {
                let reached = e.time();
                run.time = reached;
                run.terminated = !can_go_on(&e);
                run.state = Phase::StepFailed;
                let next = if run.terminated {
                    match standard {
                        Standard::Fmi2 => "the model cannot go on (fmi2Terminated = true)".to_string(),
                        Standard::Fmi3 => "the model cannot go on (terminateSimulation = true)".to_string(),
                    }
                } else {
                    "restore an FMU state saved before the step and retry with a shorter step".to_string()
                };
                let last = match standard {
                    Standard::Fmi2 => "fmi2LastSuccessfulTime",
                    Standard::Fmi3 => "lastSuccessfulTime",
                };
                log.status(
                    Status::Discard,
                    &format!(
                        "{call}: {e}; the step from t = {} to {} s was computed up to t = {} s ({last}); {next}",
                        Num(ccp),
                        Num(t_end),
                        Num(reached)
                    ),
                );
                StepReport { status: Status::Discard, early_return: false, event: false, terminate: run.terminated, last_successful_time: reached }
            }
        }
    }

    /// FMI 3.0 fmi3UpdateDiscreteStates: the inputs set in Event Mode take
    /// effect at the event (an emergency stop engages the brake now).
    pub(crate) fn update_discrete_states(&mut self) -> Status {
        if let Some(sim) = self.run.sim.as_mut() {
            sim.set_inputs(self.run.inputs);
        }
        Status::Ok
    }

    // -- FMU state ----------------------------------------------------------

    pub(crate) fn restore(&mut self, run: &Session) {
        self.run = run.clone();
        self.preview = None;
    }
}

/// "not an item of LoadCase (1 openingFromClosed, 2 ...)".
fn items_text(info: &VarInfo) -> String {
    let ty = info.declared_type.and_then(|t| ENUM_TYPES.iter().find(|e| e.name == t));
    match ty {
        Some(t) => {
            let items: Vec<String> = t.items.iter().map(|(v, n)| format!("{v} {n}")).collect();
            format!("not an item of enumeration {} ({})", t.name, items.join(", "))
        }
        None => "out of range".to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fmi::description::VARIABLES;
    use crate::fmi2::state_machine::Function;

    // The FMI 2.0 typed calls, as the face makes them.
    impl Instance {
        fn get_real(&mut self, vrs: &[u32], values: &mut [f64]) -> Status {
            self.calling(Function::GetReal);
            self.get(vrs, values, Kind::Real, Value::to_f64)
        }
        fn get_integer(&mut self, vrs: &[u32], values: &mut [i32]) -> Status {
            self.calling(Function::GetInteger);
            self.get(vrs, values, Kind::Integer, |v| v.to_i64() as i32)
        }
        fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Status {
            self.calling(Function::SetReal);
            self.set(vrs, values, Kind::Real, Value::Real)
        }
        fn set_integer(&mut self, vrs: &[u32], values: &[i32]) -> Status {
            self.calling(Function::SetInteger);
            self.set(vrs, values, Kind::Integer, |i| Value::Integer(i64::from(i)))
        }
        fn set_boolean(&mut self, vrs: &[u32], values: &[i32]) -> Status {
            self.calling(Function::SetBoolean);
            self.set(vrs, values, Kind::Boolean, |b| Value::Boolean(b != 0))
        }
        fn string_access(&mut self, f: Function, vrs: &[u32]) -> Status {
            self.calling(f);
            self.absent_type(vrs, "String")
        }
    }

    fn vr(name: &str) -> u32 {
        VARIABLES.iter().find(|v| v.name == name).unwrap_or_else(|| panic!("{name}")).vr
    }

    fn instance() -> Instance {
        Instance::new(Logger::capture(false), Standard::Fmi2)
    }

    fn last_message(inst: &Instance) -> String {
        inst.log.captured().last().map(|m| m.2.clone()).unwrap_or_default()
    }

    #[test]
    fn starts_instantiated_with_xml_start_values() {
        let inst = instance();
        assert_eq!(inst.run.state, Phase::Instantiated);
        assert_eq!(inst.run.params, Parameters::default());
        assert_eq!(inst.run.time, 0.0);
    }

    #[test]
    fn set_is_all_or_nothing_and_refuses_non_finite() {
        let mut inst = instance();
        let s = inst.set_real(&[vr("J1"), vr("J2")], &[0.5, f64::NAN]);
        assert_eq!(s, Status::Error);
        assert_eq!(inst.run.params.j1, 0.175, "J1 unchanged when J2 is refused");
        assert!(last_message(&inst).contains("J2 = NaN"), "{}", last_message(&inst));
        assert_eq!(inst.set_real(&[vr("J1"), vr("driveTorque")], &[0.5, 3.0]), Status::Ok);
        assert_eq!(inst.run.params.j1, 0.5);
        assert_eq!(inst.run.inputs.drive_torque, 3.0);
        assert_eq!(inst.set_real(&[vr("loadTorque")], &[f64::INFINITY]), Status::Error);
    }

    #[test]
    fn type_mismatch_and_unknown_vr_are_errors() {
        let mut inst = instance();
        inst.run.state = Phase::InitializationMode;
        let mut x = [0.0];
        assert_eq!(inst.get_real(&[vr("brakeHeld")], &mut x), Status::Error);
        assert!(last_message(&inst).contains("brakeHeld, a Boolean variable: use fmi2GetBoolean"), "{}", last_message(&inst));
        assert_eq!(inst.get_real(&[9999], &mut x), Status::Error);
        assert!(last_message(&inst).contains("unknown value reference 9999"));
        let mut i = [0];
        assert_eq!(inst.get_integer(&[vr("J1")], &mut i), Status::Error);
        assert_eq!(inst.string_access(Function::GetString, &[vr("J1")]), Status::Error);
        assert_eq!(inst.string_access(Function::GetString, &[]), Status::Ok);
        assert_eq!(inst.string_access(Function::SetString, &[12345]), Status::Error);
    }

    #[test]
    fn enumerations_are_range_checked_at_set() {
        let mut inst = instance();
        assert_eq!(inst.set_integer(&[vr("loadCase")], &[4]), Status::Error);
        assert!(last_message(&inst).contains("loadCase = 4 refused: not an item of enumeration LoadCase"), "{}", last_message(&inst));
        assert_eq!(inst.set_integer(&[vr("loadCase"), vr("drive")], &[3, 4]), Status::Ok);
        let mut out = [0, 0];
        inst.run.state = Phase::InitializationMode;
        assert_eq!(inst.get_integer(&[vr("loadCase"), vr("drive")], &mut out), Status::Ok);
        assert_eq!(out, [3, 4]);
    }

    #[test]
    fn parameters_are_fixed_after_initialization_and_outputs_never_settable() {
        let mut inst = instance();
        inst.run.state = Phase::StepComplete;
        assert_eq!(inst.set_real(&[vr("k")], &[3.0]), Status::Error);
        assert!(last_message(&inst).contains("k is a fixed parameter"), "{}", last_message(&inst));
        assert_eq!(inst.set_real(&[vr("driveTorque")], &[3.0]), Status::Ok, "inputs stay settable");
        assert_eq!(inst.set_boolean(&[vr("emergencyStop")], &[1]), Status::Ok);
        assert!(inst.run.inputs.emergency_stop);
        assert_eq!(inst.set_real(&[vr("phi1")], &[1.0]), Status::Error);
        assert!(last_message(&inst).contains("phi1 is an output"));
        assert_eq!(inst.set_real(&[vr("rule.nen")], &[1.0]), Status::Error);
        assert!(last_message(&inst).contains("rule.nen is a calculated parameter"));
        assert_eq!(inst.set_boolean(&[vr("brakeHeld")], &[1]), Status::Error);
    }

    #[test]
    fn setup_experiment_checks_its_arguments_and_changes_nothing_on_error() {
        let mut inst = instance();
        for tol in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert_eq!(inst.calling(Function::SetupExperiment).setup_experiment(Some(tol), 1.0, None), Status::Error, "{tol}");
        }
        assert_eq!(inst.calling(Function::SetupExperiment).setup_experiment(None, f64::NAN, None), Status::Error);
        assert_eq!(inst.calling(Function::SetupExperiment).setup_experiment(None, 2.0, Some(1.0)), Status::Error);
        assert_eq!(inst.run.experiment, Experiment::default());
        assert_eq!(inst.calling(Function::SetupExperiment).setup_experiment(Some(1e-8), 2.0, Some(5.0)), Status::Ok);
        assert_eq!(inst.run.experiment, Experiment { tolerance: Some(1e-8), start_time: 2.0, stop_time: Some(5.0) });
        assert_eq!(inst.run.time, 2.0);
        assert_eq!(inst.calling(Function::SetupExperiment).setup_experiment(Some(1e-15), 0.0, None), Status::Warning);
        assert!(last_message(&inst).contains("the stepper uses 1e-12"), "{}", last_message(&inst));
        assert_eq!(inst.log.captured().last().unwrap().1, LogCategory::logStatusWarning);
    }

    #[test]
    fn wrong_state_is_refused_with_function_and_state_named() {
        let inst = instance();
        assert_eq!(inst.enter(Function::DoStep), Err(Status::Error));
        let m = last_message(&inst);
        assert!(m.contains("fmi2DoStep") && m.contains("state Instantiated"), "{m}");
    }

    #[test]
    fn poisoned_instance_answers_fatal() {
        let mut inst = instance();
        inst.poison(Function::GetReal, "boom");
        assert_eq!(inst.run.state, Phase::Fatal);
        assert!(last_message(&inst).contains("boom"));
        assert_eq!(inst.enter(Function::GetReal), Err(Status::Fatal));
        assert_eq!(inst.enter(Function::Reset), Err(Status::Fatal));
        assert_eq!(inst.enter(Function::FreeInstance), Ok(()));
    }

    #[test]
    fn the_experiments_stop_time_reaches_the_run() {
        for (stop, length) in [(Some(12.5), Some(10.0)), (None, None)] {
            let mut inst = instance();
            assert_eq!(inst.calling(Function::SetupExperiment).setup_experiment(None, 2.5, stop), Status::Ok);
            assert_eq!(inst.calling(Function::EnterInitializationMode).enter_initialization_mode(), Status::Ok);
            assert_eq!(inst.calling(Function::ExitInitializationMode).exit_initialization_mode(Phase::StepComplete), Status::Ok);
            assert_eq!(inst.run.sim.as_ref().expect("a run").run_length(), length, "stopTime {stop:?}");
        }
    }

    #[test]
    fn do_step_refuses_bad_arguments_without_changing_the_instance() {
        let mut inst = instance();
        inst.run.state = Phase::StepComplete;
        inst.run.time = 1.0;
        for (ccp, h) in [(1.0, 0.0), (1.0, -0.1), (1.0, f64::NAN), (f64::NAN, 0.1), (1.1, 0.1), (0.9, 0.1)] {
            assert_eq!(inst.calling(Function::DoStep).do_step(ccp, h).status, Status::Error, "ccp {ccp} h {h}");
            assert_eq!(inst.run.time, 1.0);
            assert_eq!(inst.run.state, Phase::StepComplete);
        }
        inst.run.experiment.stop_time = Some(1.05);
        assert_eq!(inst.do_step(1.0, 0.1).status, Status::Error);
        assert!(last_message(&inst).contains("past stopTime"));
    }

    #[test]
    fn time_tolerance_covers_rounding_only() {
        // FMPy: t = start + n * interval, h = next - t, so t + h may differ
        // from the next point by an ulp or two.
        let interval = 0.01;
        let mut t = 0.0_f64;
        for n in 1..100_000 {
            let next = n as f64 * interval;
            let h = next - t;
            assert!(same_time(next, t + h));
            t += h;
        }
        assert!(same_time(1000.0 + 1e-11, 1000.0));
        assert!(!same_time(1000.0 + 1e-9, 1000.0));
        assert!(!same_time(1e-9, 0.0));
    }

    #[test]
    fn reset_returns_to_start_values() {
        let mut inst = instance();
        inst.set_real(&[vr("J1")], &[9.0]);
        inst.calling(Function::SetupExperiment).setup_experiment(None, 3.0, None);
        inst.run.state = Phase::Error;
        assert_eq!(inst.reset(), Status::Ok);
        assert_eq!(inst.run.state, Phase::Instantiated);
        assert_eq!(inst.run.params, Parameters::default());
        assert_eq!(inst.run.time, 0.0);
    }
}
