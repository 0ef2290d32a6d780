//! The Model Exchange calls of an instance, whatever the FMI version: the
//! continuous states, their derivatives and nominals, the event indicators,
//! and the event iteration, over `simulation::Exchange`. The faces check the
//! calling sequence (their tables) and turn C arrays into slices; here the
//! lengths are checked against the model, and every refusal names its reason.
//! The derivatives and the event indicators allocate nothing on success.

use super::description::{LogCategory, NUMBER_OF_EVENT_INDICATORS, NUMBER_OF_STATES};
use super::instance::Instance;
use super::logging::{Logger, Status};
use super::state_machine::Phase;
use super::variables::Calculated;
use crate::simulation::exchange::{NotFinite, INDICATOR_COUNT, STATE_COUNT};
use crate::simulation::{Event, Exchange};

/// What an event iteration tells the importer (fmi2EventInfo, and the
/// out-arguments of fmi3UpdateDiscreteStates).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct EventInfo {
    pub new_discrete_states_needed: bool,
    pub terminate_simulation: bool,
    pub nominals_changed: bool,
    pub values_changed: bool,
    /// The model has no time events: always None.
    pub next_event_time: Option<f64>,
}

/// A located mode change, as a logEvents line (formatted only when wanted).
fn log_event(log: &Logger, e: &Event) {
    if log.is_enabled(LogCategory::logEvents) {
        log.log(Status::Ok, LogCategory::logEvents, &e.to_string());
    }
}

impl Instance {
    /// fmiExitInitializationMode in Model Exchange: the load case is set up
    /// with its settled modes, and the instance is in Event Mode.
    pub(crate) fn exit_initialization_exchange(&mut self) -> Status {
        let Instance { log, run, .. } = self;
        let (params, start, inputs) = (run.params, run.experiment.start_time, run.inputs);
        let checked = Calculated::checked_valid(&params);
        match checked.and_then(|_| Exchange::new(params, start, inputs, &mut |e| log_event(log, e))) {
            Ok(ex) => {
                run.exchange = Some(ex);
                run.time = start;
                run.terminated = false;
                run.state = Phase::EventMode;
                Status::Ok
            }
            Err(e) => {
                run.state = Phase::Error;
                self.error(format!("parameters refused: {e}"))
            }
        }
    }

    /// The run, which the state table guarantees in the ME phases.
    fn exchange(&mut self) -> Result<&mut Exchange, Status> {
        if self.run.exchange.is_none() {
            return Err(self.error(format!(
                "no Model Exchange run (state {}; the instance was {}instantiated for Model Exchange)",
                self.phase_name(self.run.state),
                if self.model_exchange { "" } else { "not " }
            )));
        }
        Ok(self.run.exchange.as_mut().expect("checked just above"))
    }

    fn refused(&self, e: NotFinite) -> Status {
        self.error(e.to_string())
    }

    fn check_length(&self, what: &str, given: usize, expected: usize) -> Result<(), Status> {
        if given == expected {
            Ok(())
        } else {
            Err(self.error(format!("{what} = {given}, but the model has {expected}")))
        }
    }

    pub(crate) fn set_time(&mut self, t: f64) -> Status {
        let result = match self.exchange() {
            Ok(ex) => ex.set_time(t),
            Err(s) => return s,
        };
        match result {
            Ok(()) => {
                self.run.time = t;
                Status::Ok
            }
            Err(e) => self.refused(e),
        }
    }

    pub(crate) fn set_continuous_states(&mut self, x: &[f64]) -> Status {
        if let Err(s) = self.check_length("the number of continuous states", x.len(), STATE_COUNT) {
            return s;
        }
        let mut v = [0.0; STATE_COUNT];
        v.copy_from_slice(x);
        let result = match self.exchange() {
            Ok(ex) => ex.set_states(&v),
            Err(s) => return s,
        };
        result.map_or_else(|e| self.refused(e), |()| Status::Ok)
    }

    /// Copies `values` of the run into `out`, after the length check.
    fn copy_out(&mut self, what: &str, out: &mut [f64], expected: usize, values: fn(&Exchange, &mut [f64])) -> Status {
        if let Err(s) = self.check_length(what, out.len(), expected) {
            return s;
        }
        match self.exchange() {
            Ok(ex) => {
                values(ex, out);
                Status::Ok
            }
            Err(s) => s,
        }
    }

    pub(crate) fn get_continuous_states(&mut self, out: &mut [f64]) -> Status {
        self.copy_out("the number of continuous states", out, STATE_COUNT, |ex, out| out.copy_from_slice(&ex.states()))
    }

    pub(crate) fn get_derivatives(&mut self, out: &mut [f64]) -> Status {
        self.copy_out("the number of derivatives", out, STATE_COUNT, |ex, out| out.copy_from_slice(&ex.derivatives()))
    }

    pub(crate) fn get_event_indicators(&mut self, out: &mut [f64]) -> Status {
        self.copy_out("the number of event indicators", out, INDICATOR_COUNT, |ex, out| {
            out.copy_from_slice(&ex.event_indicators())
        })
    }

    /// Before initialization ends there is no run yet: the nominals of the
    /// current parameters, if they are valid.
    pub(crate) fn get_nominals(&mut self, out: &mut [f64]) -> Status {
        if let Err(s) = self.check_length("the number of continuous states", out.len(), STATE_COUNT) {
            return s;
        }
        let nominals = match &self.run.exchange {
            Some(ex) => ex.nominals(),
            None => match Exchange::new(self.run.params, self.run.experiment.start_time, self.run.inputs, &mut |_| {}) {
                Ok(ex) => ex.nominals(),
                Err(e) => return self.error(format!("the nominals cannot be computed while the parameters are invalid: {e}")),
            },
        };
        out.copy_from_slice(&nominals);
        Status::Ok
    }

    pub(crate) fn enter_event_mode(&mut self) -> Status {
        self.run.state = Phase::EventMode;
        Status::Ok
    }

    pub(crate) fn enter_continuous_time_mode(&mut self) -> Status {
        self.run.state = Phase::ContinuousTimeMode;
        Status::Ok
    }

    /// One event iteration: the emergency stop if asked for, every mode
    /// change due, the peak at this instant.
    pub(crate) fn new_discrete_states(&mut self) -> (Status, EventInfo) {
        if let Err(s) = self.exchange() {
            return (s, EventInfo::default());
        }
        let Instance { log, run, .. } = self;
        let ex = run.exchange.as_mut().expect("checked by exchange()");
        match ex.update_discrete_states(&mut |e| log_event(log, e)) {
            // A mode change is reported as a change of the states too: the
            // right-hand side jumps there, and a multistep solver must not
            // carry its history across the jump. fmusim restarts CVODE only
            // on this flag; without it, w1 drifted by 8e-4 rad/s while the
            // brake held it (exactly 0 with the restart, and in CS).
            Ok(u) => (
                Status::Ok,
                EventInfo {
                    new_discrete_states_needed: u.needs_more,
                    values_changed: u.states_changed || u.modes_changed,
                    ..EventInfo::default()
                },
            ),
            Err(e) => {
                run.terminated = true;
                let s = self.error(format!("{e}; the simulation cannot go on (terminateSimulation = true)"));
                (s, EventInfo { terminate_simulation: true, ..EventInfo::default() })
            }
        }
    }

    /// The importer accepted a step: the peak includes its end. There are
    /// no step events, so the importer need not enter event mode.
    pub(crate) fn completed_integrator_step(&mut self) -> Status {
        match self.exchange() {
            Ok(ex) => {
                ex.completed_integrator_step();
                Status::Ok
            }
            Err(s) => s,
        }
    }
}

// The model description declares what the engine has: the compiler checks it.
const _: () = assert!(NUMBER_OF_EVENT_INDICATORS == INDICATOR_COUNT && NUMBER_OF_STATES == STATE_COUNT);
