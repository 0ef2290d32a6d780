//! A run of the powertrain: the hybrid model driven by the stepper, with
//! event location, the exact peak of the spring torque, and snapshots.
//! This is the whole surface the FMI layer uses; it knows nothing of FMI.
//!
//! - [`types`]: what a run takes and reports (inputs, outputs, events, errors);
//! - `engine`: the integration itself, one per Runge-Kutta pair;
//! - `error_scale`: the error weights, from the data and what the run reached;
//! - `overload`: a driving squirrel-cage motor that leaves its curve's stable part;
//! - `queue`: events not yet reported;
//! - `snapshot`: the byte format of a run;
//! - [`exchange`]: the same model for an importer's own solver (Model Exchange).

mod cycles;
mod engine;
mod error_scale;
pub mod exchange;
mod exchange_snapshot;
mod overload;
mod queue;
mod snapshot;
pub mod types;

use crate::model::params::Parameters;
use crate::model::powertrain::{Powertrain, State};
use crate::solver::{Stats, Stepper};
use engine::{with_run, Engine};
pub use engine::STEP_BUDGET;
pub use exchange::Exchange;
pub use snapshot::StateError;
pub use types::{BrakeOnset, CycleKind, Event, Inputs, Locals, Outputs, Overload, SimError};

/// One run. Plain data: `clone()` is a complete snapshot.
#[derive(Clone, Debug)]
pub struct Simulation {
    engine: Engine,
}

impl Simulation {
    /// Relative tolerance used when the importer gives none.
    pub const DEFAULT_TOLERANCE: f64 = 1e-6;
    /// Tolerances outside this range are clamped to it: tighter cannot be met
    /// in double precision, looser would miss the peaks.
    pub const TOLERANCE_RANGE: (f64, f64) = (1e-12, 1e-2);
    /// Local error target of the stepper, relative to the requested tolerance,
    /// for a drive line that forgets an error within `MEMORY_PERIODS`.
    pub const LOCAL_TOLERANCE_FACTOR: f64 = 0.1;
    /// The errors of a lightly damped oscillation add up, period after
    /// period, over as many periods as it remembers them
    /// (`Parameters::memory_periods`): beyond this many (the default set
    /// remembers 3.9) the local target shrinks in proportion, so that the
    /// sum stays what it is over this many. Down to a floor of 1/100 (an
    /// undamped drive line remembers for ever), and never below
    /// `LOCAL_TOLERANCE_FLOOR`. A run with a declared stop time remembers
    /// no more periods than it lasts (periods of the coupled oscillation,
    /// the fastest, so that the count errs on the long side).
    ///
    /// A run in self-sustained cycles remembers the errors of their timing
    /// for ever, whatever the damping: a cycle's phase is neutral, like an
    /// undamped oscillation's. Three kinds are recognised as the run goes
    /// (`cycles`): a brake that keeps holding and slipping (from its third
    /// hold), a deck that keeps falling back onto its supports (from its
    /// first landing), and a shaft that keeps swinging on its own (from the
    /// sixth swing of the twist in a row that keeps its size: a squirrel-cage
    /// motor stalled where its torque rises with its speed). From then on
    /// the target is the floor of 1/100, whatever the run's declared
    /// length: a stick-slip cycle takes many steps (a hundred in seed 61's,
    /// its events restarting each), so its timing error is not one
    /// period's, and counted in the run's periods it stayed at 7 tol
    /// (tests/physics/tolerance.rs, seed 61: 25 holds in 8 s, whose timing
    /// drifted by 9.8e-6 s at 1e-5 under the damping's memory); seed 39's
    /// self-excited shaft drifted to 27 tol at 1e-6.
    pub const MEMORY_PERIODS: f64 = 4.0;
    /// The tightest local target, that of the tightest tolerance: 1e-14 and
    /// 1e-15, asked of drive lines that remember hundreds of periods,
    /// underflowed the step size (the error estimate is rounding there).
    pub const LOCAL_TOLERANCE_FLOOR: f64 = 1e-13;

    /// The stepper's local error target at the requested (clamped) `rel`,
    /// for a run of `run_length` seconds if that is known, and whether the
    /// run is in self-sustained cycles (see `MEMORY_PERIODS`).
    pub fn local_tolerance(params: &Parameters, rel: f64, run_length: Option<f64>, in_cycles: bool) -> f64 {
        let run_periods = run_length.map_or(f64::INFINITY, |len| len * params.natural_frequency() / std::f64::consts::TAU);
        let remembered = if in_cycles { f64::INFINITY } else { params.memory_periods().min(run_periods) };
        let memory = (Self::MEMORY_PERIODS / remembered).clamp(1e-2, 1.0);
        (rel * Self::LOCAL_TOLERANCE_FACTOR * memory).max(Self::LOCAL_TOLERANCE_FLOOR)
    }
    /// At and below this relative tolerance the 8th-order pair is used.
    /// Measured on the 12 load-case variants of `cargo bench --bench
    /// simulation` (BENCHMARKS.md): DOP853 is limited by `h_max` down to
    /// about 1e-7, so its cost is flat there. At 5e-7 it is faster than
    /// DOPRI5 in 10 of 12 (-9 % wall time, -22 % instructions in sum); at
    /// 1e-6 the two tie (-2 % wall, DOPRI5 fewer rhs calls in 11 of 12); at
    /// 3e-6 DOPRI5 is faster in 11 of 12 (+22 % wall for DOP853).
    pub const HIGH_ORDER_BELOW: f64 = 5e-7;

    /// Validates the parameters and sets up the load case at `start_time`,
    /// for a run of unknown length.
    pub fn new(
        params: Parameters,
        start_time: f64,
        rel_tol: Option<f64>,
        inputs: Inputs,
    ) -> Result<Self, crate::ParamError> {
        Self::with_stop_time(params, start_time, None, rel_tol, inputs)
    }

    /// As `new`, for a run that ends at `stop_time` (the experiment's, when the
    /// importer declares one; ignored unless finite and not before
    /// `start_time`). A lightly damped drive line then sizes its local error
    /// target for the periods the run lasts, not for a memory without end.
    /// Advancing past the stop time works, with the target of the shorter run.
    pub fn with_stop_time(
        params: Parameters,
        start_time: f64,
        stop_time: Option<f64>,
        rel_tol: Option<f64>,
        inputs: Inputs,
    ) -> Result<Self, crate::ParamError> {
        let run_length = stop_time.map(|s| s - start_time).filter(|len| len.is_finite() && *len >= 0.0);
        Self::for_run_length(params, start_time, run_length, rel_tol, inputs)
    }

    fn for_run_length(
        params: Parameters,
        start_time: f64,
        run_length: Option<f64>,
        rel_tol: Option<f64>,
        inputs: Inputs,
    ) -> Result<Self, crate::ParamError> {
        let rel = rel_tol
            .filter(|r| r.is_finite() && *r > 0.0)
            .unwrap_or(Self::DEFAULT_TOLERANCE)
            .clamp(Self::TOLERANCE_RANGE.0, Self::TOLERANCE_RANGE.1);
        let engine = Engine::new(params, start_time, run_length, rel, inputs)?;
        Ok(Simulation { engine })
    }

    pub fn params(&self) -> &Parameters {
        with_run!(self, r => &r.params)
    }
    pub fn time(&self) -> f64 {
        with_run!(self, r => r.t)
    }
    pub fn inputs(&self) -> Inputs {
        with_run!(self, r => r.inputs)
    }
    /// The relative tolerance in use (after clamping).
    pub fn tolerance(&self) -> f64 {
        with_run!(self, r => r.rel_tol)
    }
    /// The length of run (stop time - start time) it was set up for, if declared.
    pub fn run_length(&self) -> Option<f64> {
        with_run!(self, r => r.run_length)
    }
    /// The stepper's local error target (see `local_tolerance`).
    pub fn local_target(&self) -> f64 {
        with_run!(self, r => r.tol.rel)
    }
    /// The explicit Runge-Kutta pair of this tolerance.
    pub fn method(&self) -> &'static str {
        match self.engine {
            Engine::Dopri5(_) => "DOPRI5",
            Engine::Dop853(_) => "DOP853",
        }
    }
    /// The pair that takes the next step: the explicit one, or "RODAS4" on a
    /// stiff or quiet stretch.
    pub fn stepping_method(&self) -> &'static str {
        with_run!(self, r => r.stepper.method())
    }
    /// The powertrain with its current modes (for tests and diagnostics).
    pub fn powertrain(&self) -> &Powertrain {
        with_run!(self, r => &r.pt)
    }
    /// The state at the current time (see `model::powertrain` for the layout).
    pub fn state(&self) -> &State {
        with_run!(self, r => &r.y)
    }
    /// Energy lost in inelastic landings of the deck so far [J].
    pub fn impact_energy(&self) -> f64 {
        with_run!(self, r => r.impact_energy)
    }
    /// New input values, effective from the current time (finite values only).
    /// Unchanged values keep the step under way, so that a run does not depend
    /// on how often the importer repeats its inputs.
    pub fn set_inputs(&mut self, inputs: Inputs) {
        with_run!(mut self, r => r.set_inputs(inputs))
    }
    /// Integrate to exactly `t_end`, reporting events as they are located.
    /// On error the run stays consistent at `err.time()`.
    pub fn advance(&mut self, t_end: f64, on_event: &mut dyn FnMut(&Event)) -> Result<(), SimError> {
        with_run!(mut self, r => r.advance(t_end, on_event))
    }
    pub fn outputs(&self) -> Outputs {
        with_run!(self, r => r.outputs())
    }
    /// The Model Exchange locals (states, derivatives, event indicators) now;
    /// a clipped brake's indicator measured to the window edge that a step
    /// from here watches.
    pub fn locals(&self) -> Locals {
        with_run!(self, r => Locals::of(&r.pt, r.pt.switches_entered_at(&r.y), &r.y))
    }
    /// Work done so far (for benchmarks).
    pub fn stats(&self) -> Stats {
        with_run!(self, r => r.stepper.stats())
    }
    /// The complete state as bytes: tag, version, length, then the data.
    pub fn serialize(&self, out: &mut Vec<u8>) {
        with_run!(self, r => snapshot::write(r, out))
    }
    /// Size in bytes of what `serialize` writes.
    pub fn serialized_size(&self) -> usize {
        with_run!(self, r => snapshot::size(r))
    }
    /// Restores a state written by `serialize`; refuses other parameters.
    pub fn deserialize(bytes: &[u8], expected: &Parameters) -> Result<Self, StateError> {
        let (rel, run_length) = snapshot::peek_setup(bytes, expected)?;
        let mut sim = Simulation::for_run_length(*expected, 0.0, run_length, Some(rel), Inputs::default())
            .map_err(|_| StateError::Corrupt { what: "parameters are invalid" })?;
        with_run!(mut sim, r => snapshot::read(bytes, r))?;
        Ok(sim)
    }
}
