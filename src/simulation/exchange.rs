//! Model Exchange: the powertrain as an importer's own solver sees it. The
//! importer integrates the continuous states and locates the zeros of the
//! event indicators; this engine supplies the right-hand side of the current
//! mode, the indicators, and at each event the same mode changes as the
//! Co-Simulation engine (the powertrain's own switch handlers). It knows
//! nothing of FMI.
//!
//! - Continuous states: the mechanical states `[twist, phi2, twistRate, w2]`
//!   (theta = phi1 - phi2, dtheta = w1 - w2); the work integrals of the
//!   energy balance are not exchanged.
//! - Event indicators: a fixed set, one per switching function of every mode,
//!   plus the twist rate. An inactive one holds [`INACTIVE`], so it never
//!   changes sign; an active one is positive while its mode holds.
//! - The exact peak: the twist rate's zeros are the extrema of the spring
//!   torque, so the importer locates each one as an event, and the peak is
//!   folded in there (and at every event and completed step).

use crate::num::Num;
use super::engine::{SETTLE_LIMIT, STALL_LIMIT};
use super::error_scale::state_scale;
use super::types::BrakeOnset;
use super::{Event, Inputs, Outputs, SimError};
use crate::model::params::{LoadCase, ParamError, Parameters};
use crate::model::powertrain::{BrakeMode, DeckMode, Loads, Powertrain, State, Switch, SwitchSet, Transition, DTHETA, PHI2, THETA, W2};
use std::fmt;

/// Number of continuous states.
pub const STATE_COUNT: usize = 4;
/// The continuous states, in the order of the state vector.
pub const STATE_NAMES: [&str; STATE_COUNT] = ["twist", "phi2", "twistRate", "w2"];
/// Where each exchanged state lives in the powertrain's state.
pub(super) const STATE_INDEX: [usize; STATE_COUNT] = [THETA, PHI2, DTHETA, W2];

/// Number of event indicators (fixed, whatever the parameters and modes).
pub const INDICATOR_COUNT: usize = 9;
/// What each event indicator watches, in the order of the indicator vector.
pub const INDICATOR_NAMES: [&str; INDICATOR_COUNT] = [
    "brakeStops",
    "brakePulseEdge",
    "holdExceededOpening",
    "holdExceededClosing",
    "liftOff",
    "landing",
    "slipRingStepUp",
    "slipRingStepDown",
    "twistRate",
];
/// The indicator of the twist rate w1 - w2 (the spring torque's extrema).
pub const TWIST_RATE_INDICATOR: usize = 8;
/// The value of an indicator whose switching function is not active in the
/// current modes: constant and positive, so that it never signals a crossing.
pub const INACTIVE: f64 = 1.0;
/// The probe of a switch on its boundary looks this fraction of a radian of
/// the natural vibration ahead: far above rounding, far below any time scale.
const PROBE_PERIODS: f64 = 1e-8;

/// How far ahead a switch on its boundary is probed [s].
fn probe_time(params: &Parameters) -> f64 {
    PROBE_PERIODS / params.natural_frequency()
}

/// The state a probe time ahead along the flow, to first order.
fn probe(pt: &Powertrain, y: &State, dt: f64) -> State {
    y + pt.derivative(y) * dt
}

/// The event indicators of the powertrain in its current modes at `y`, of
/// the mode's `switches` (see [`Exchange::event_indicators`]); also readable
/// in Co-Simulation, as the `eventIndicator.*` variables.
pub(crate) fn event_indicators(pt: &Powertrain, switches: SwitchSet, y: &State) -> [f64; INDICATOR_COUNT] {
    let dt = probe_time(&pt.params);
    let mut z = [INACTIVE; INDICATOR_COUNT];
    for s in switches.iter() {
        let v = pt.switch_value(s, y);
        z[slot(s)] = if v == 0.0 { off_zero(pt.switch_value(s, &probe(pt, y, dt))) } else { v };
    }
    // With J1 held and the deck on its supports nothing moves: the twist
    // rate is identically zero, and an indicator must not sit on zero.
    let at_rest = pt.modes.brake == BrakeMode::Stuck && pt.modes.deck == DeckMode::OnSupports;
    if !at_rest {
        let v = y[DTHETA];
        z[TWIST_RATE_INDICATOR] = if v == 0.0 { off_zero(probe(pt, y, dt)[DTHETA]) } else { v };
    }
    z
}

/// An indicator's exact zero, moved off zero to the side `ahead` (its value
/// an instant later) shows.
fn off_zero(ahead: f64) -> f64 {
    if ahead < 0.0 {
        -f64::MIN_POSITIVE
    } else {
        f64::MIN_POSITIVE
    }
}

/// The indicator slot of a switching function. Switches that share a slot
/// are never active together (the pulse's two edges).
fn slot(s: Switch) -> usize {
    match s {
        Switch::BrakeStops => 0,
        Switch::PulseEnds | Switch::PulseStarts | Switch::PulseStartsRising | Switch::PulseStartsFalling => 1,
        Switch::HoldExceededForward => 2,
        Switch::HoldExceededBackward => 3,
        Switch::LiftOff => 4,
        Switch::Landing => 5,
        Switch::DriveBranchUp => 6,
        Switch::DriveBranchDown => 7,
    }
}

/// A value the importer gave that the model cannot take.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NotFinite {
    /// The variable's name (a state name, or "time").
    pub what: &'static str,
    pub value: f64,
}

impl fmt::Display for NotFinite {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} = {} is not a finite number: refused, the previous values are kept", self.what, Num(self.value))
    }
}

/// What an event iteration did, for the importer.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct EventUpdate {
    /// A continuous state jumped (J1 stopped by the brake, a landing).
    pub states_changed: bool,
    /// A mode changed: the right-hand side jumps here.
    pub modes_changed: bool,
    /// More mode changes are due at this instant: iterate again.
    pub needs_more: bool,
}

/// The Model Exchange run. Plain data: `clone()` is a complete snapshot.
#[derive(Clone, Debug, PartialEq)]
pub struct Exchange {
    pub(super) pt: Powertrain,
    pub(super) t: f64,
    /// The powertrain's state; the work integrals stay zero.
    pub(super) y: State,
    /// The switches of the current modes, as the indicators show them for
    /// the whole mode: fixed where the modes were entered
    /// (`Powertrain::switches_entered_at`), renewed at every mode change.
    pub(super) watched: SwitchSet,
    pub(super) inputs: Inputs,
    pub(super) nominals: [f64; STATE_COUNT],
    /// How far ahead a switch on its boundary is probed [s] (see `due_on_boundary`).
    pub(super) probe_time: f64,
    pub(super) peak: f64,
    pub(super) peak_time: f64,
    pub(super) impact_energy: f64,
    /// Event iterations in a row that changed a mode without the time moving.
    pub(super) stalled: u32,
    pub(super) last_switch_time: f64,
}

impl Exchange {
    /// Validates the parameters and sets up the load case at `start_time` in
    /// its settled modes, as the Co-Simulation engine does.
    pub fn new(
        params: Parameters,
        start_time: f64,
        inputs: Inputs,
        on_event: &mut dyn FnMut(&Event),
    ) -> Result<Self, ParamError> {
        let mut run = Self::at_start(params, start_time, inputs)?;
        if params.load_case == LoadCase::BrakingAtFullSpeed || inputs.emergency_stop {
            run.pt.apply_emergency_stop(&run.y);
            run.watched = run.pt.switches_entered_at(&run.y);
            on_event(&Event::EmergencyStop { t: start_time, onset: BrakeOnset::of(&run.pt, &run.y) });
        }
        run.settle(on_event);
        Ok(run)
    }

    /// The load case's initial state and modes at `start_time`, before
    /// anything has happened (the emergency stop and the settling are
    /// `new`'s); what a restored run starts from too.
    pub(super) fn at_start(params: Parameters, start_time: f64, inputs: Inputs) -> Result<Self, ParamError> {
        let loads = Loads { drive_torque: inputs.drive_torque, load_torque: inputs.load_torque };
        let (pt, y) = Powertrain::new(&params, loads)?;
        let scale = state_scale(&params);
        Ok(Exchange {
            pt,
            t: start_time,
            y,
            watched: pt.switches_entered_at(&y),
            inputs,
            nominals: STATE_INDEX.map(|i| scale[i]),
            probe_time: probe_time(&params),
            peak: (pt.shaft.k * y[THETA]).abs(),
            peak_time: start_time,
            impact_energy: 0.0,
            stalled: 0,
            last_switch_time: f64::NAN,
        })
    }

    pub fn params(&self) -> &Parameters {
        &self.pt.params
    }
    pub fn time(&self) -> f64 {
        self.t
    }
    pub fn inputs(&self) -> Inputs {
        self.inputs
    }
    /// The powertrain with its current modes (for tests and diagnostics).
    pub fn powertrain(&self) -> &Powertrain {
        &self.pt
    }
    /// Energy lost in inelastic landings of the deck so far [J].
    pub fn impact_energy(&self) -> f64 {
        self.impact_energy
    }

    /// The independent variable, as the importer's solver sets it.
    pub fn set_time(&mut self, t: f64) -> Result<(), NotFinite> {
        if !t.is_finite() {
            return Err(NotFinite { what: "time", value: t });
        }
        self.t = t;
        Ok(())
    }

    pub fn states(&self) -> [f64; STATE_COUNT] {
        STATE_INDEX.map(|i| self.y[i])
    }

    /// All states or none: a non-finite one is refused, naming it.
    pub fn set_states(&mut self, x: &[f64; STATE_COUNT]) -> Result<(), NotFinite> {
        if let Some(i) = x.iter().position(|v| !v.is_finite()) {
            return Err(NotFinite { what: STATE_NAMES[i], value: x[i] });
        }
        for (&i, &v) in STATE_INDEX.iter().zip(x) {
            self.y[i] = v;
        }
        Ok(())
    }

    /// The scales of the states, for the importer's error control: the
    /// magnitudes against which the Co-Simulation stepper measures its error.
    pub fn nominals(&self) -> [f64; STATE_COUNT] {
        self.nominals
    }

    /// The right-hand side of the current mode (no allocation, no panic).
    pub fn derivatives(&self) -> [f64; STATE_COUNT] {
        let d = self.pt.derivative(&self.y);
        STATE_INDEX.map(|i| d[i])
    }

    /// The event indicators at the current state (no allocation, no panic).
    ///
    /// An indicator never reports exactly zero: a mode is often entered on
    /// the boundary of one of its switches (the pulse edge that was just
    /// crossed), where the value stays an exact zero for a while in rounding
    /// (v - vb with v ~ 100 rad/s moving by 1e-15), and CVODE stops with
    /// "root found at and very near t". An exact zero is reported as the
    /// smallest normal number with the sign the flow gives it an instant
    /// later (positive if the flow does not move it at first order).
    ///
    /// A clipped smoothed brake's indicator is its sliding speed's distance to
    /// the window edge it meets first from where the mode was entered, not
    /// to the window: positive on both sides of the window, the window's own
    /// form would show no sign change across a solver step that spans it.
    pub fn event_indicators(&self) -> [f64; INDICATOR_COUNT] {
        event_indicators(&self.pt, self.watched, &self.y)
    }

    fn probe(&self) -> State {
        probe(&self.pt, &self.y, self.probe_time)
    }

    /// New input values. The torques act at once (they are continuous); an
    /// emergency stop takes effect at the next event iteration, since it
    /// changes the modes.
    pub fn set_inputs(&mut self, inputs: Inputs) {
        self.inputs = inputs;
        self.pt.loads = Loads { drive_torque: inputs.drive_torque, load_torque: inputs.load_torque };
    }

    /// The event iteration at the current time and state: the emergency stop
    /// if it was asked for, then every mode change that is due, as the
    /// Co-Simulation engine makes them; the peak is folded in here.
    pub fn update_discrete_states(&mut self, on_event: &mut dyn FnMut(&Event)) -> Result<EventUpdate, SimError> {
        let before = self.states();
        self.fold_peak();
        let mut changed = false;
        if self.inputs.emergency_stop && !self.pt.modes.emergency_stop {
            self.pt.apply_emergency_stop(&self.y);
            self.watched = self.pt.switches_entered_at(&self.y);
            on_event(&Event::EmergencyStop { t: self.t, onset: BrakeOnset::of(&self.pt, &self.y) });
            changed = true;
        }
        let (switched, needs_more) = self.settle(on_event);
        if changed || switched > 0 {
            // A model that cannot leave this instant (Zeno) must stop with a
            // clear error, not let the importer iterate for ever.
            self.stalled = if self.t == self.last_switch_time { self.stalled + 1 } else { 0 };
            self.last_switch_time = self.t;
            if self.stalled > STALL_LIMIT {
                return Err(SimError::Chattering { t: self.t });
            }
        }
        let after = self.states();
        let states_changed = before.iter().zip(&after).any(|(a, b)| a.to_bits() != b.to_bits());
        Ok(EventUpdate { states_changed, modes_changed: changed || switched > 0, needs_more })
    }

    /// The importer accepted a step ending at the current state: the spring
    /// torque there is part of the run.
    pub fn completed_integrator_step(&mut self) {
        self.fold_peak();
    }

    /// The local variables (states, derivatives, event indicators) now.
    pub fn locals(&self) -> super::Locals {
        super::Locals::of(&self.pt, self.watched, &self.y)
    }

    /// The outputs; the peak includes the current point. The mode's
    /// constraints hold in them exactly (a held J1 at w1 = 0, the deck on
    /// its supports at rest), whatever rounding the importer's solver left
    /// in the states (CVode: |w1| up to 3e-15 while held).
    pub fn outputs(&self) -> Outputs {
        let (mut peak, mut peak_time) = (self.peak, self.peak_time);
        let v = (self.pt.shaft.k * self.y[THETA]).abs();
        if v > peak {
            (peak, peak_time) = (v, self.t);
        }
        let mut y = self.y;
        self.pt.hold_invariants(&mut y);
        Outputs::of(&self.pt, &y, peak, peak_time)
    }

    fn fold_peak(&mut self) {
        let v = (self.pt.shaft.k * self.y[THETA]).abs();
        if v > self.peak {
            self.peak = v;
            self.peak_time = self.t;
        }
    }

    /// A switch exactly on its boundary that the flow takes negative at once.
    /// An importer's root finder may stop exactly on the zero of an indicator
    /// (CVODE does), where `due_switch` (negative only) sees nothing; the CS
    /// locator takes such a point as the crossing ("negative right after
    /// t0"), and so does this, with a first-order probe along the flow. A
    /// switch that leaves its boundary upward (a slip starting at w1 = 0) or
    /// not at first order (the deck just lifted, w2 = dw2 = 0) is not due.
    fn due_on_boundary(&self) -> Option<Switch> {
        let probe = self.probe();
        self.watched.iter().find(|&s| self.pt.switch_value(s, &self.y) == 0.0 && self.pt.switch_value(s, &probe) < 0.0)
    }

    /// The first watched switch that is negative here, or on its boundary
    /// and about to be: the mode change to carry out next.
    fn due(&self) -> Option<Switch> {
        self.watched.iter().find(|&s| self.pt.switch_value(s, &self.y) < 0.0).or_else(|| self.due_on_boundary())
    }

    /// Every mode change due at this point, at most `SETTLE_LIMIT`: how many
    /// were made, and whether more are due.
    fn settle(&mut self, on_event: &mut dyn FnMut(&Event)) -> (usize, bool) {
        for n in 0..SETTLE_LIMIT {
            let Some(s) = self.due() else {
                return (n, false);
            };
            let transition = self.pt.handle(s, &mut self.y);
            self.watched = self.pt.switches_entered_at(&self.y);
            if let Transition::Landing { lost_energy } = transition {
                self.impact_energy += lost_energy;
            }
            if let Some(e) = Event::of(self.t, transition) {
                on_event(&e);
            }
        }
        (SETTLE_LIMIT, self.due().is_some())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_switch_has_its_own_slot_within_the_count() {
        use Switch::*;
        let all = [
            BrakeStops,
            PulseEnds,
            PulseStarts,
            PulseStartsRising,
            PulseStartsFalling,
            HoldExceededForward,
            HoldExceededBackward,
            LiftOff,
            Landing,
            DriveBranchUp,
            DriveBranchDown,
        ];
        for a in all {
            assert!(slot(a) < INDICATOR_COUNT && slot(a) != TWIST_RATE_INDICATOR);
            for b in all {
                // The pulse's switches are never watched together: one slot.
                let pulse = |s| matches!(s, PulseEnds | PulseStarts | PulseStartsRising | PulseStartsFalling);
                let shared = pulse(a) && pulse(b);
                assert!(a == b || shared || slot(a) != slot(b), "{a:?} and {b:?}");
            }
        }
    }
}
