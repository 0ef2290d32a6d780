//! The engine of a run: the hybrid model driven by a Runge-Kutta pair, with
//! event location (the switching functions of the current modes), mode
//! changes, and the exact peak of the spring torque between output points.

use super::cycles::Cycles;
use super::error_scale::{state_scale, Reached};
use super::overload::{Crossings, Logged};
use super::queue::EventQueue;
use super::types::{BrakeOnset, CycleKind};
use super::{Event, Inputs, Outputs, SimError, Simulation};
use crate::model::params::Parameters;
use crate::model::powertrain::{Loads, Powertrain, State, Switch, Transition, DTHETA, MECHANICAL, N, PHI2, THETA, W2};
use crate::solver::{
    roots::{bracketed_root, lowest_point, root_bracket},
    DenseOutput, DenseVisitor, Dop853, Dopri5, OdeSystem, SMatrix, StepError, Stepper, Switching, Tolerance,
};
use std::cell::Cell;

/// The powertrain in one fixed mode, as the stepper sees it. `TO_EVENT`
/// marks the one step to an event (`Integration::step_to_event`): a type of
/// its own, so that the pair's step is compiled a second time for it and
/// the step loop's copy keeps its single call site, inlined (with one
/// shared copy called out of line the plain case cost 1.3 % more
/// instructions).
struct ModeRhs<'a, const TO_EVENT: bool>(&'a Powertrain);

impl<const TO_EVENT: bool> OdeSystem<N> for ModeRhs<'_, TO_EVENT> {
    /// The work integrals are quadratures: only the mechanical state is read.
    const STATES_READ: usize = MECHANICAL;
    #[inline]
    fn rhs(&self, _t: f64, y: &State) -> State {
        self.0.derivative(y)
    }
    /// Every law has a closed-form slope: no finite differences.
    fn jacobian(&self, _t: f64, y: &State, _f: &State) -> SMatrix<f64, N, N> {
        self.0.jacobian(y)
    }
    fn jacobian_diagonal(&self, _t: f64, y: &State, _f: &State) -> State {
        self.0.jacobian_diagonal(y)
    }
    #[inline]
    fn own_rate(&self, tol: &Tolerance<N>, _t: f64, y: &State, _f: &State) -> f64 {
        if tol.in_norm[DTHETA] { self.0.own_rate(y) } else { 0.0 }
    }
    fn own_rate_bound(&self) -> f64 {
        self.0.own_rate_bound()
    }
    fn spectral_radius(&self) -> Option<f64> {
        self.0.constant_spectral_radius()
    }
    #[inline]
    fn analytic_reach(&self, y: &State, f: &State) -> f64 {
        self.0.analytic_reach(y, f)
    }
    fn has_analytic_reach(&self) -> bool {
        self.0.has_analytic_reach()
    }
    fn project(&self, y: &mut State) {
        self.0.hold_invariants(y)
    }
    /// A mode's equations do not depend on the time itself.
    fn time_derivative(&self, _t: f64, _y: &State, _f: &State) -> State {
        State::zeros()
    }
}

/// Most internal steps one `advance` may take before it gives up (bounds the
/// time of any call, however long the communication step).
pub const STEP_BUDGET: u64 = 2_000_000;
/// Most mode changes at one instant before the remaining ones wait a step.
pub(super) const SETTLE_LIMIT: usize = 16;
/// Points per step at which the switching functions are sampled.
const EVENT_SAMPLES: usize = 8;
/// Events in a row without the time moving before a run is declared stuck.
pub(super) const STALL_LIMIT: u32 = 64;
/// Most steps of the pair from a step's start to an event inside it
/// (`Integration::step_to_event`) before the interpolant's state stands.
const STEPS_TO_EVENT: usize = 8;
/// Most located extrema of the twist kept per step.
pub(super) const MAX_CANDIDATES: usize = 8;

/// Which dip the samples of a switch that has stayed positive may show, at
/// sample `j` (see `Integration::dip_crossing`): a few comparisons, on every
/// sample of a switch that is sampled at all. At most one holds: the first
/// sample has no sample before it, and the last checks its end only where
/// the sample before it is no dip.
#[derive(Clone, Copy)]
enum DipShape {
    /// Sample j-1 is below both its neighbours.
    BelowBoth,
    /// g rises to the first sample: a dip right after t0 if it falls there.
    AfterStart,
    /// g falls to the last sample: a dip right before t1 if it rises there.
    BeforeEnd,
}

impl DipShape {
    #[inline(always)]
    fn of(j: usize, g_before: f64, g_a: f64, g_b: f64) -> Option<DipShape> {
        if g_a > 0.0 && g_before > g_a && g_b >= g_a {
            Some(DipShape::BelowBoth)
        } else if j == 1 && g_a > 0.0 && g_b >= g_a {
            Some(DipShape::AfterStart)
        } else if j == EVENT_SAMPLES && g_a >= g_b && g_b > 0.0 {
            Some(DipShape::BeforeEnd)
        } else {
            None
        }
    }
}

/// The interpolant's mechanical components only (theta, phi2, dtheta, w2),
/// the work integrals left zero: all that a switching function reads
/// (`Powertrain::switch_value`'s contract), at half the cost of `eval`.
#[inline]
fn mechanical_state<D: DenseOutput<N>>(dense: &D, t: f64) -> State {
    let mut y = State::zeros();
    for i in [THETA, PHI2, DTHETA, W2] {
        y[i] = dense.eval_component(i, t);
    }
    y
}

/// The step under way: its dense output, valid up to `end` (an event, or the
/// step's end), and the twist extrema inside it, located once.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Segment<D> {
    pub(super) dense: D,
    pub(super) end: f64,
    pub(super) pending: Option<Switch>,
    pub(super) candidates: [(f64, f64); MAX_CANDIDATES],
    pub(super) n_candidates: usize,
    /// Where the motor leaves its curve's stable part in this step (`overload`).
    pub(super) overloads: Crossings,
}

impl<D: Default> Default for Segment<D> {
    fn default() -> Self {
        Segment { dense: D::default(), end: 0.0, pending: None, candidates: [(0.0, 0.0); MAX_CANDIDATES], n_candidates: 0, overloads: Crossings::NONE }
    }
}

/// The twist extrema search on one interpolant, compiled per pair (the
/// slope is evaluated a few dozen times a step: a dispatch per evaluation
/// showed in the plain case).
struct TwistExtrema<'a> {
    k: f64,
    /// The run's peak so far: an extremum can only count above it.
    peak: f64,
    end: f64,
    candidates: &'a mut [(f64, f64); MAX_CANDIDATES],
    n: &'a mut usize,
}

impl DenseVisitor<N> for TwistExtrema<'_> {
    type Out = ();
    fn visit<D: DenseOutput<N>>(self, d: &D) {
        let (t0, end, k) = (d.t0(), self.end, self.k);
        // Where the step's enclosure of the spring torque stays below the
        // peak, no extremum in it can become one (the peak only grows, and
        // `commit` takes a candidate only above it): the search, five
        // slopes a step, is skipped. Most steps after the first swing.
        let (lo, hi) = d.range_of(&[(THETA, k)]);
        if lo.abs().max(hi.abs()) < self.peak {
            return;
        }
        let slope = |t: f64| d.eval_derivative_component(THETA, t);
        let (mut ta, mut da) = (t0, slope(t0));
        let width = d.t1() - t0;
        for j in 1..=4 {
            let tb = if j == 4 { d.t1() } else { t0 + 0.25 * j as f64 * width }.min(end);
            let db = slope(tb);
            if ((da > 0.0 && db <= 0.0) || (da < 0.0 && db >= 0.0)) && *self.n < MAX_CANDIDATES {
                let t = bracketed_root(slope, ta, tb, da, db);
                self.candidates[*self.n] = (t, (k * d.eval_component(THETA, t)).abs());
                *self.n += 1;
            }
            if tb >= end {
                break;
            }
            (ta, da) = (tb, db);
        }
    }
}

/// The enclosures of linear combinations over one step, the last one kept:
/// switches of one mode often read the same combination (the stop and the
/// pulse window both the sliding speed, the two hold switches the shaft
/// torque), and each is then computed once a step.
struct SharedRange<'a, D> {
    dense: &'a D,
    last: Cell<Option<([(usize, f64); 2], (f64, f64))>>,
}

impl<D: DenseOutput<N>> SharedRange<'_, D> {
    #[inline]
    fn range_of(&self, c: &[(usize, f64)]) -> (f64, f64) {
        let &[a, b] = c else { return self.dense.range_of(c) };
        match self.last.get() {
            Some((key, range)) if key == [a, b] => range,
            _ => {
                let range = self.dense.range_of(c);
                self.last.set(Some(([a, b], range)));
                range
            }
        }
    }
}

/// One integration of the model with one particular Runge-Kutta pair.
#[derive(Clone, Debug)]
pub(super) struct Integration<S: Stepper<N>> {
    pub(super) params: Parameters,
    pub(super) pt: Powertrain,
    /// The relative tolerance asked for (clamped), and what the stepper uses.
    pub(super) rel_tol: f64,
    pub(super) tol: Tolerance<N>,
    /// The error scale the data suggest (`state_scale`), and the magnitudes
    /// the run has reached (`Reached`): the stepper's weights follow the
    /// smaller, so a snapshot carries them.
    pub(super) scale: State,
    pub(super) reached: Reached,
    /// The length of run it was set up for (stop time - start time, when
    /// declared): it caps the memory the local target is sized for, so a
    /// snapshot carries it.
    pub(super) run_length: Option<f64>,
    pub(super) h_max: f64,
    /// Communication time and the state there.
    pub(super) t: f64,
    pub(super) y: State,
    pub(super) inputs: Inputs,
    pub(super) stepper: S,
    /// The step that reaches past `t`, if one was taken (`seg_live`); else
    /// the last one, as storage: the next step is written over it in place.
    pub(super) seg: Segment<S::Dense>,
    pub(super) seg_live: bool,
    pub(super) peak: f64,
    pub(super) peak_time: f64,
    /// Energy lost in inelastic landings [J].
    pub(super) impact_energy: f64,
    /// Events not yet reported: those located outside `advance` (input
    /// changes), reported by the next one, and those `advance` finds on its
    /// way (cycles, motor overloads), reported in order at its mode changes
    /// and its end.
    pub(super) queued: EventQueue,
    /// What the run has seen of self-sustained cycles (the brake's holds, the
    /// deck's landings, the twist's swings): in them it steps to a tighter
    /// local target
    /// (`Simulation::MEMORY_PERIODS`), so a snapshot carries them.
    pub(super) cycles: Cycles,
    /// The kinds of motor overload logged so far: each once a run.
    pub(super) overloads_logged: Logged,
}

/// The explicit pair is chosen by the tolerance: DOP853 where it needs
/// fewer right-hand-side evaluations for the same accuracy. Either hands
/// over to RODAS4 on stiff or quiet stretches (`solver::switching`).
#[derive(Clone, Debug)]
pub(super) enum Engine {
    Dopri5(Box<Integration<Switching<Dopri5<N>, N>>>),
    Dop853(Box<Integration<Switching<Dop853<N>, N>>>),
}

impl Engine {
    /// The pair is chosen by the tolerance (see `Simulation::HIGH_ORDER_BELOW`).
    pub(super) fn new(params: Parameters, start_time: f64, run_length: Option<f64>, rel: f64, inputs: Inputs) -> Result<Self, crate::ParamError> {
        Ok(if rel <= Simulation::HIGH_ORDER_BELOW {
            Engine::Dop853(Box::new(Integration::new(params, start_time, run_length, rel, inputs)?))
        } else {
            Engine::Dopri5(Box::new(Integration::new(params, start_time, run_length, rel, inputs)?))
        })
    }
}

/// The facade's one dispatch over the pairs.
macro_rules! with_run {
    ($self:expr, $r:ident => $body:expr) => {
        match &$self.engine {
            Engine::Dopri5($r) => $body,
            Engine::Dop853($r) => $body,
        }
    };
    (mut $self:expr, $r:ident => $body:expr) => {
        match &mut $self.engine {
            Engine::Dopri5($r) => $body,
            Engine::Dop853($r) => $body,
        }
    };
}
pub(super) use with_run;

impl<S: Stepper<N>> Integration<S> {
    pub(super) fn new(params: Parameters, start_time: f64, run_length: Option<f64>, rel: f64, inputs: Inputs) -> Result<Self, crate::ParamError> {
        let loads = Loads { drive_torque: inputs.drive_torque, load_torque: inputs.load_torque };
        let (pt, y) = Powertrain::new(&params, loads)?;
        let omega = params.natural_frequency();
        let scale = state_scale(&params);
        // The stepper aims at a tenth of the requested tolerance per step, less
        // on a drive line that remembers its errors long (lightly damped), so
        // that the error accumulated over its memory stays within it.
        let local = Simulation::local_tolerance(&params, rel, run_length, false);
        let reached = Reached::of(&y, &scale);
        let steering = Tolerance { rel: local, abs: State::zeros(), in_norm: [true, true, true, true, false, false, false, false] };
        let tol = reached.tolerance(&scale, steering);
        // At most an eighth of the natural period per step: the switching
        // functions and the twist extrema are sampled inside each step.
        let h_max = std::f64::consts::TAU / omega / 8.0;
        // Started once, by settle_and_restart below, when the modes due at
        // t0 are known: starting here too would cost two rhs calls for nothing.
        let stepper = S::unstarted(tol, start_time, y, h_max);
        let mut run = Integration {
            params,
            pt,
            rel_tol: rel,
            run_length,
            tol,
            scale,
            reached,
            h_max,
            t: start_time,
            y,
            inputs,
            stepper,
            seg: Segment::default(),
            seg_live: false,
            peak: 0.0,
            peak_time: start_time,
            impact_energy: 0.0,
            queued: EventQueue::default(),
            cycles: Cycles::new(&params, y[DTHETA]),
            overloads_logged: Logged::default(),
        };
        run.peak = (run.pt.shaft.k * y[THETA]).abs();
        if params.load_case == crate::LoadCase::BrakingAtFullSpeed || inputs.emergency_stop {
            run.pt.apply_emergency_stop(&run.y);
            run.queue(Event::EmergencyStop { t: start_time, onset: BrakeOnset::of(&run.pt, &run.y) });
        }
        run.settle_and_restart(None);
        Ok(run)
    }

    pub(super) fn queue(&mut self, e: Event) {
        self.queued.push(e);
    }

    fn flush_queue(&mut self, on_event: &mut dyn FnMut(&Event)) {
        self.queued.drain(on_event);
    }

    pub(super) fn set_inputs(&mut self, inputs: Inputs) {
        let old = self.inputs;
        self.inputs = inputs;
        let stop_now = inputs.emergency_stop && !self.pt.modes.emergency_stop;
        let external_drive_changed = inputs.drive_torque.to_bits() != old.drive_torque.to_bits()
            && self.pt.drive.law == crate::DriveLaw::External;
        let load_changed = inputs.load_torque.to_bits() != old.load_torque.to_bits();
        self.pt.loads = Loads { drive_torque: inputs.drive_torque, load_torque: inputs.load_torque };
        if !(stop_now || external_drive_changed || load_changed) {
            return;
        }
        if stop_now {
            self.pt.apply_emergency_stop(&self.y);
            self.queue(Event::EmergencyStop { t: self.t, onset: BrakeOnset::of(&self.pt, &self.y) });
        }
        // A new load keeps the right-hand side's Jacobian, and so the step
        // size; an emergency stop does not (see `settle_and_restart`).
        let hint = if stop_now { None } else { Some(self.stepper.h()) };
        self.settle_and_restart(hint);
    }

    /// Apply every mode change that is due at the current point, then start the
    /// stepper afresh there (the right-hand side may have jumped).
    ///
    /// `h_hint` (the step size so far) is only kept when no mode changed: a
    /// step size from the old mode can lie far outside the stability region of
    /// the new one (a slip-ring tooth or a steep smoothed brake makes the law
    /// stiff), and there an explicit pair's error estimate can accept a step
    /// with a large error (DOP853 took one with 6 % error in w1). Without the
    /// hint the stepper sizes its first step on the new right-hand side.
    fn settle_and_restart(&mut self, h_hint: Option<f64>) {
        let mut h_hint = h_hint;
        for _ in 0..SETTLE_LIMIT {
            match self.pt.due_switch(&self.y) {
                Some(s) => {
                    self.apply(s);
                    h_hint = None;
                }
                None => break,
            }
        }
        self.seg_live = false;
        // The step under way is abandoned: so are its motor's crossings.
        self.seg.overloads = Crossings::NONE;
        let stats = self.stepper.stats();
        self.stepper = S::restart(self.tol, &ModeRhs::<false>(&self.pt), self.t, self.y, self.h_max, h_hint, stats);
        // The stepper's own first guess is 0.01 |y| / |y'|. Restarted where
        // the state is nearly zero on the scale of a tight tolerance (J1 at
        // rest at the untwisted point, tol 1e-10) that is ~1e-15 s, below the
        // stepper's underflow limit of 16 eps |t|: the step would fail
        // before it is tried. Start safely above that limit instead and let
        // the controller grow the step (or reject it, as it must).
        let floor = (1e3 * f64::EPSILON * self.t.abs()).min(self.h_max);
        if self.stepper.h().abs() < floor {
            self.stepper.set_h(floor);
        }
    }

    /// The local target for a run that has seen `cycles` (the data's, or
    /// the sustained cycles'), in `base` as it is.
    pub(super) fn local_target_for(&self, cycles: &Cycles, base: Tolerance<N>) -> Tolerance<N> {
        Tolerance { rel: Simulation::local_tolerance(&self.params, self.rel_tol, self.run_length, cycles.sustained()), ..base }
    }

    /// The cycles begin: the new target, and the weights rebuilt on it as
    /// after any growth. Logged, at the step's start for a swing (the
    /// communication time, which the step under way may lie beyond).
    #[cold]
    #[inline(never)]
    fn enter_cycles(&mut self, kind: CycleKind) {
        self.tol = self.local_target_for(&self.cycles, self.tol);
        self.rescale();
        self.queue(Event::Cycles { t: self.t, kind });
    }

    fn apply(&mut self, s: Switch) {
        let transition = self.pt.handle(s, &mut self.y);
        if let Some(e) = Event::of(self.t, transition) {
            self.queue(e);
        }
        let cycles = match transition {
            Transition::BrakeHeld { .. } => self.cycles.brake_held().then_some(CycleKind::StickSlip),
            Transition::Landing { lost_energy } => {
                self.impact_energy += lost_energy;
                self.cycles.landed().then_some(CycleKind::Bouncing)
            }
            _ => None,
        };
        if let Some(kind) = cycles {
            self.enter_cycles(kind);
        }
    }

    pub(super) fn advance(&mut self, t_end: f64, on_event: &mut dyn FnMut(&Event)) -> Result<(), SimError> {
        self.advance_within(t_end, STEP_BUDGET, on_event)
    }

    /// `advance` with a step budget of `budget` steps (a test runs out of
    /// a small one to reach the error path).
    #[inline]
    fn advance_within(&mut self, t_end: f64, budget: u64, on_event: &mut dyn FnMut(&Event)) -> Result<(), SimError> {
        let result = self.advance_to(t_end, budget, on_event);
        // A run that stops with an error reports what it found up to there
        // (cycles, the motor overloads of the spans it committed) with it.
        if result.is_err() {
            self.flush_queue(on_event);
        }
        result
    }

    fn advance_to(&mut self, t_end: f64, budget: u64, on_event: &mut dyn FnMut(&Event)) -> Result<(), SimError> {
        self.flush_queue(on_event);
        if !t_end.is_finite() {
            return Err(SimError::NonFinite { t: self.t });
        }
        let mut steps = 0u64;
        let k = self.pt.shaft.k;
        let mut stalled = 0u32;
        // Whether the motor's overloads are watched (`overload`): a driving
        // squirrel-cage motor. The emergency stop that switches it off comes
        // from the load case or an input, never from inside `advance`.
        let watch_motor = self.pt.motor_drives();
        while t_end > self.t {
            // The step under way is read in place: it is several hundred
            // bytes, and copying it out cost more than the peak search.
            if !self.seg_live {
                steps += 1;
                if steps > budget {
                    return Err(SimError::StepBudget { t: self.t, steps: budget });
                }
                self.take_step(watch_motor)?;
                continue;
            }
            let seg = &self.seg;
            if t_end < seg.end {
                let mut y = seg.dense.eval(t_end);
                self.pt.hold_invariants(&mut y);
                Self::commit(&mut self.peak, &mut self.peak_time, k, self.t, seg, t_end, &y);
                self.seg.overloads.report(&self.pt, &mut self.overloads_logged, (self.t, t_end), |e| self.queued.push(e));
                self.t = t_end;
                self.y = y;
                break;
            }
            let (end, pending, start) = (seg.end, seg.pending, seg.dense.t0());
            let mut y = if pending.is_none() && end == self.stepper.t() { self.stepper.y() } else { seg.dense.eval(end) };
            let mut end = end;
            if let Some(s) = pending.filter(|&s| Self::restarts_from_a_step(s) && end > start) {
                if let Some((t, y_step)) = self.step_to_event(s, start, end, t_end) {
                    (end, y) = (t, y_step);
                }
            }
            self.pt.hold_invariants(&mut y);
            self.seg.overloads.report(&self.pt, &mut self.overloads_logged, (self.t, end), |e| self.queued.push(e));
            Self::commit(&mut self.peak, &mut self.peak_time, k, self.t, &self.seg, end, &y);
            self.t = end;
            self.y = y;
            self.seg_live = false;
            if let Some(s) = pending {
                // Events that keep the clock still: a model that cannot leave
                // this point (Zeno) must stop with a clear error, not spin.
                stalled = if end <= start { stalled + 1 } else { 0 };
                if stalled > STALL_LIMIT {
                    self.flush_queue(on_event);
                    return Err(SimError::Chattering { t: self.t });
                }
                self.apply(s);
                self.settle_and_restart(None);
                self.flush_queue(on_event);
            }
        }
        // Cycles recognised by a step that reaches past `t_end` are reported now.
        self.flush_queue(on_event);
        Ok(())
    }

    /// One accepted step of the stepper, cut at the first event inside it.
    fn take_step(&mut self, watch_motor: bool) -> Result<(), SimError> {
        // Written into place over the last step, then searched there: the
        // step's interpolant is several hundred bytes, and copies of it per
        // step (out of the pair, out of the switching wrapper, into the
        // segment) cost more than the peak search.
        match self.stepper.step_into(&ModeRhs::<false>(&self.pt), &mut self.seg.dense) {
            Ok(()) => {}
            Err(StepError::StepSizeUnderflow { .. }) => return Err(SimError::StepSizeUnderflow { t: self.t }),
            Err(StepError::NonFinite { .. }) => return Err(SimError::NonFinite { t: self.t }),
        }
        let k = self.pt.shaft.k;
        let seg = &mut self.seg;
        seg.n_candidates = 0;
        (seg.end, seg.pending) = Self::locate_event(&self.pt, &self.y, &seg.dense, &self.tol);
        Self::locate_twist_extrema(k, self.peak, seg);
        self.seg_live = true;
        // What the run reaches: the step's end, or the event that cuts it
        // (past it the step went on in the old mode, which the run never had).
        let reached = if seg.pending.is_some() { mechanical_state(&seg.dense, seg.end) } else { self.stepper.y() };
        if self.reached.include(&reached) {
            self.rescale();
        }
        if self.cycles.step_reached(&self.seg.dense, self.seg.end, &reached, self.reached.twist) {
            self.enter_cycles(CycleKind::SelfExcited);
        }
        if watch_motor {
            if let Some(found) = Crossings::of_step(&self.pt, self.overloads_logged, &self.seg.dense, (self.t, &self.y), (self.seg.end, &reached)) {
                self.seg.overloads = found;
            }
        }
        Ok(())
    }

    /// The stepper's absolute weights from the magnitudes reached so far
    /// (and `self.tol`'s target), handed to the stepper if they changed.
    #[cold]
    #[inline(never)]
    fn rescale(&mut self) {
        let tol = self.reached.tolerance(&self.scale, self.tol);
        if tol != self.tol {
            self.tol = tol;
            self.stepper.set_tolerance(tol);
        }
    }

    /// Whether the state where switch `s` ends a mode inside a step is taken
    /// from a step of the pair to it (`step_to_event`) rather than from the
    /// step's interpolant: at the smoothed brake's window edges. There, in
    /// odd seed 291's stick-slip cycles (7 holds in 8 s, each slide entering
    /// and leaving the window), the interpolant's state at the event left
    /// the hold times drifting by about 5e-6 s a cycle at 1e-5 (12 tol in
    /// the end; DOPRI5's interpolant is of order 4, its steps of order 5).
    /// A step to the event there took the set to 0.66 tol, for 1 % more
    /// instructions in the default smoothed braking run. Stepping to every
    /// event does the same but costs the slip-ring opening 8.6 % (a tooth
    /// is an event); stepping to the brake's and the deck's events alone
    /// left the set at 12 tol.
    #[inline]
    fn restarts_from_a_step(s: Switch) -> bool {
        matches!(s, Switch::PulseEnds | Switch::PulseStarts | Switch::PulseStartsRising | Switch::PulseStartsFalling)
    }

    /// The time and state of the crossing of switch `s` located at `end`,
    /// inside the step under way that started at `start`, from steps of
    /// the explicit pair from `start` to `end` (or a moment on, where its
    /// state there has not crossed yet, up to `t_end`); the run takes over
    /// that stepper (its work counts in the statistics, and the run
    /// restarts at the event anyway). None on a stiff stretch, or where the
    /// pair would not take those steps to `end` as they stand (its own
    /// bounds cut them short): then the interpolant's state stands.
    #[cold]
    #[inline(never)]
    fn step_to_event(&mut self, s: Switch, start: f64, end: f64, t_end: f64) -> Option<(f64, State)> {
        // A stretch on RODAS4 is stiff: the explicit pair that a restart
        // begins with may not take that step stably (the steep brake's
        // window edges cost 12 % more trying).
        if self.stepper.method() == "RODAS4" {
            return None;
        }
        let rhs = ModeRhs::<true>(&self.pt);
        let y0 = self.seg.dense.eval(start);
        let mut stepper = S::restart(self.tol, &rhs, start, y0, self.h_max, Some(end - start), self.stepper.stats());
        stepper.set_h(end - start);
        let mut dense = self.seg.dense;
        // As many steps as the pair's own control takes to get there: where
        // it refuses the one step to the event (odd seed 2345's window edge
        // at 1e-9: 2.1 times the target), the interpolant of the long step
        // that it had accepted past the event was off by 40 times the error
        // before it.
        let close = |t: f64, end: f64| (t - end).abs() <= 8.0 * f64::EPSILON * end.abs();
        // Where the steps first land on the located crossing: the time, the
        // state and the stepper there, if that state has not crossed yet.
        let mut landing: Option<(f64, State, S)> = None;
        let mut target = end;
        for _ in 0..STEPS_TO_EVENT {
            if stepper.step_into(&rhs, &mut dense).is_err() {
                break;
            }
            if close(stepper.t(), target) {
                let y = stepper.y();
                let g = self.pt.switch_value(s, &y);
                if g <= 0.0 {
                    self.stepper = stepper;
                    return Some((target, y));
                }
                if landing.is_some() {
                    break;
                }
                landing = Some((target, y, stepper));
                // The steps' state has not crossed yet: the interpolant put
                // the crossing early by its own error, which either sign
                // takes (14 of the 22 edges of this file's test). Applied
                // there, the new mode's own switch would be due at once and
                // flip it back, and the step after the restart would find
                // the edge again a moment later: two restarts for nothing.
                // The crossing is a moment on, at the switch's rate along
                // the flow (the steps' own slope at their end): the steps go
                // on to it once, by at most a thousandth of the step, by no
                // less than the rounding of t allows, and not past the
                // communication point `t_end`, where `advance` must end.
                let eta = 1e-3 * (target - start);
                let mut slope = State::zeros();
                for i in [THETA, PHI2, DTHETA, W2] {
                    slope[i] = dense.eval_derivative_component(i, target);
                }
                let rate = (self.pt.switch_value(s, &(y + slope * eta)) - g) / eta;
                let next = target + (1.5 * g / -rate).max(32.0 * f64::EPSILON * target.abs());
                if !(rate < 0.0 && next <= t_end && next - target <= 1e-3 * (target - start)) {
                    break;
                }
                target = next;
            }
            // target - t rounds to land within an ulp or two of target.
            stepper.set_h(stepper.h().min(target - stepper.t()));
        }
        // Not crossed where the steps landed, and no further: their state
        // there stands, as it did before the crossing was looked for (the
        // mode then flips back and the next step meets the edge again).
        let (t, y, stepper) = landing?;
        self.stepper = stepper;
        Some((t, y))
    }

    /// The earliest switching function that turns negative inside the step.
    /// A switch that provably stays positive over the step is skipped; each of
    /// the others is sampled at `EVENT_SAMPLES` points of the step, and a dip
    /// that the samples show is searched for its lowest point (a crossing
    /// and back between two samples). A crossing and back that the samples
    /// do not show as a dip at all, within one interval of a monotone run of
    /// samples, still goes unseen.
    fn locate_event(pt: &Powertrain, y: &State, dense: &S::Dense, tol: &Tolerance<N>) -> (f64, Option<Switch>) {
        let switches = pt.switches_to_watch(y);
        let (t0, t1) = (dense.t0(), dense.t1());
        if switches.is_empty() {
            return (t1, None);
        }
        // The active switches once, as a plain array: walking the set's
        // iterator again at every sample cost more than the samples.
        // Only those that may turn negative within the step: most steps of a
        // mode are far from its end, and the bound from the interpolant's
        // coefficients costs less than one sample.
        let mut active = [Switch::BrakeStops; 8];
        let mut ga = [0.0; 8];
        let mut n = 0;
        let shared = SharedRange { dense, last: Cell::new(None) };
        for s in switches.iter() {
            // Proved positive over the whole step, the step's start included
            // (the interpolant starts on the exact restart point, and the
            // enclosure is padded for rounding): neither due nor sampled.
            if pt.switch_stays_positive(s, |c| shared.range_of(c)) {
                continue;
            }
            // At the start of a step the state is the exact restart point.
            let g = pt.switch_value(s, y);
            if !(g >= 0.0) {
                // Due already (a restored state, or more changes at one instant
                // than the settle limit): handle it here and now.
                return (t0, Some(s));
            }
            (active[n], ga[n]) = (s, g);
            n += 1;
        }
        if n == 0 {
            return (t1, None);
        }
        // How deep a dip between samples must go to be a crossing: the
        // integration's own resolution of each switch, from the error weights
        // at the step's start (cold: most steps end before here).
        let weights = tol.weights_at(y);
        let mut resolution = [0.0; 8];
        for (r, &s) in resolution.iter_mut().zip(&active[..n]) {
            *r = pt.switch_resolution(s, &weights);
        }
        Self::sample_switches(pt, dense, &active[..n], &mut ga[..n], &resolution[..n])
    }

    /// The sampling of the switches that may cross. A switch that stays
    /// positive at every sample may still dip below zero between two of
    /// them and come back (a grazing crossing: J1 touching zero speed): where
    /// the samples show a dip (a sample below both neighbours, or at an end
    /// of the step a slope that turns), its lowest point is searched and, if
    /// negative, the crossing on its way down is the event. A dip is seen
    /// one sample after its lowest sample: where another switch crosses
    /// plainly in between, that crossing ends the step first, and the dip,
    /// if it crossed earlier, is missed (a coincidence of two switches
    /// within two samples).
    fn sample_switches(pt: &Powertrain, dense: &S::Dense, active: &[Switch], ga: &mut [f64], resolution: &[f64]) -> (f64, Option<Switch>) {
        let (t0, t1) = (dense.t0(), dense.t1());
        let sample_time = |j: usize| if j == EVENT_SAMPLES { t1 } else { t0 + (t1 - t0) * (j as f64 / EVENT_SAMPLES as f64) };
        // The value one sample before `ga`'s, for the dips.
        let mut g_before = [f64::NAN; 8];
        let mut ta = t0;
        for j in 1..=EVENT_SAMPLES {
            let tb = sample_time(j);
            let yb = mechanical_state(dense, tb);
            let mut first: Option<(f64, Switch)> = None;
            for (i, &s) in active.iter().enumerate() {
                let gb = pt.switch_value(s, &yb);
                let g = |t: f64| pt.switch_value(s, &mechanical_state(dense, t));
                if gb < 0.0 {
                    let (mut t_pos, mut g_pos) = (ta, ga[i]);
                    if ta == t0 && g_pos == 0.0 {
                        // The switch starts on its boundary: the step restarts
                        // at the event that entered this mode (a slip starts
                        // the stop switch at w1 = 0, a lift-off the landing
                        // switch at phi2 = 0). A root at t0 would re-enter the
                        // old mode at the same instant, again and again; the
                        // crossing is where g comes back down after it has
                        // left zero. Find a point where it is positive; if g
                        // is negative right after t0, t0 is the crossing.
                        let mut dt = 0.5 * (tb - t0);
                        for _ in 0..64 {
                            let gt = g(t0 + dt);
                            if gt > 0.0 {
                                (t_pos, g_pos) = (t0 + dt, gt);
                                break;
                            }
                            dt *= 0.5;
                        }
                    }
                    // The end just past the crossing: there the new mode's
                    // switching functions already hold, so it cannot flip back.
                    let root = root_bracket(g, t_pos, tb, g_pos, gb).hi;
                    if first.is_none_or(|(tf, _)| root < tf) {
                        first = Some((root, s));
                    }
                } else if let Some(shape) = DipShape::of(j, g_before[i], ga[i], gb) {
                    let times = (sample_time(j.saturating_sub(2)), ta, tb);
                    if let Some(root) = Self::dip_crossing(g, shape, (g_before[i], ga[i], gb), times, resolution[i]) {
                        if first.is_none_or(|(tf, _)| root < tf) {
                            first = Some((root, s));
                        }
                    }
                }
                (g_before[i], ga[i]) = (ga[i], gb);
            }
            if let Some((t, s)) = first {
                return (t, Some(s));
            }
            ta = tb;
        }
        (t1, None)
    }

    /// A crossing of `g` on its way into a dip of the `shape` that the
    /// samples show, all of them positive: values `(g_before, g_a, g_b)` at
    /// times `(t_before, t_a, t_b)`. At the step's start or end a probe
    /// confirms the slope that turns. None when the dip's lowest point is not
    /// below zero by more than the switch's `resolution` (shallower, it is
    /// the integration's own noise: a mode just entered on the switch's
    /// boundary would flip back and forth there), or there is no dip.
    #[inline(never)]
    fn dip_crossing(
        mut g: impl FnMut(f64) -> f64,
        shape: DipShape,
        (g_before, g_a, g_b): (f64, f64, f64),
        (t_before, t_a, t_b): (f64, f64, f64),
        resolution: f64,
    ) -> Option<f64> {
        // A probe a thousandth of a sample interval inside an end: which
        // way g goes there.
        let probe = 1e-3 * (t_b - t_a);
        let (from, g_from, to) = match shape {
            DipShape::BelowBoth => (t_before, g_before, t_b),
            DipShape::AfterStart if g(t_a + probe) < g_a => (t_a, g_a, t_b),
            DipShape::BeforeEnd if g(t_b - probe) < g_b => (t_a, g_a, t_b),
            DipShape::AfterStart | DipShape::BeforeEnd => return None,
        };
        let (t_low, g_low) = lowest_point(&mut g, from, to);
        (g_low < -resolution).then(|| root_bracket(g, from, t_low, g_from, g_low).hi)
    }

    /// Where the twist has an extremum inside the segment: roots of the slope
    /// of its own interpolant, so that no sample between them can exceed it.
    fn locate_twist_extrema(k: f64, peak: f64, seg: &mut Segment<S::Dense>) {
        let Segment { dense, end, candidates, n_candidates, .. } = seg;
        dense.visit(TwistExtrema { k, peak, end: *end, candidates, n: n_candidates });
    }

    /// Fold the segment's extrema in `(t_from, t_c]`, and the value at `t_c`,
    /// into the peak. On the run's fields, so that the segment stays borrowed.
    fn commit(
        peak: &mut f64,
        peak_time: &mut f64,
        k: f64,
        t_from: f64,
        seg: &Segment<S::Dense>,
        t_c: f64,
        y_c: &State,
    ) {
        for &(t, v) in &seg.candidates[..seg.n_candidates] {
            if t > t_from && t <= t_c && v > *peak {
                *peak = v;
                *peak_time = t;
            }
        }
        let v = (k * y_c[THETA]).abs();
        if v > *peak {
            *peak = v;
            *peak_time = t_c;
        }
    }

    pub(super) fn outputs(&self) -> Outputs {
        Outputs::of(&self.pt, &self.y, self.peak, self.peak_time)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::params::BrakeLaw;
    use crate::LoadCase;

    /// Every window edge that a run on `S` meets in smoothed braking runs
    /// (pulses soft and sharp, J1 light and heavy) at `tol`: the located
    /// time, and where the step to it hands over its state with the
    /// switch's value there. Each edge is taken on a clone as the run
    /// reaches it; the run goes on as it would.
    fn window_edges<S: Stepper<N>>(tol: f64) -> Vec<(Switch, f64, f64, f64)> {
        let mut found = Vec::new();
        for c in [0.3, 1.0, 3.0] {
            for j1_factor in [0.5, 1.0, 2.0] {
                let mut p = Parameters { load_case: LoadCase::BrakingAtFullSpeed, ..Parameters::default() };
                (p.brake.law, p.brake.c1, p.brake.c2) = (BrakeLaw::Smoothed, c, c);
                p.j1 *= j1_factor;
                let mut run = Integration::<S>::new(p, 0.0, None, tol, Inputs::default()).unwrap();
                let mut last = f64::NAN;
                for i in 1..=3000 {
                    run.advance(i as f64 * 1e-3, &mut |_| {}).unwrap();
                    let (start, end) = (run.seg.dense.t0(), run.seg.end);
                    // Once each: the communication points may fall short of it.
                    let edge = run.seg.pending.filter(|&s| run.seg_live && end > start && end != last && Integration::<S>::restarts_from_a_step(s));
                    last = end;
                    if let Some(s) = edge {
                        // The interpolant's state (None) counts as not crossed.
                        let mut ahead = run.clone();
                        let (t, g) = match ahead.step_to_event(s, start, end, f64::INFINITY) {
                            Some((t, y)) => (t, ahead.pt.switch_value(s, &y)),
                            None => (end, f64::NAN),
                        };
                        found.push((s, end, t, g));
                        // A communication point right on the located edge is
                        // met exactly, whatever the state there.
                        let mut to_edge = run.clone();
                        to_edge.advance(end, &mut |_| {}).unwrap();
                        assert_eq!(to_edge.t, end, "advance to the located edge at {end}");
                    }
                }
            }
        }
        found
    }

    /// The state that the step to a window edge hands over lies on or past
    /// the edge, so that the mode it enters holds there. The interpolant
    /// that located the edge is off by its own error, of either sign: where
    /// the step's state had not crossed yet, the entered mode's own switch
    /// was due at once and flipped it back, and the run met the edge again
    /// a moment later (two restarts for nothing; 14 of the 22 edges here).
    #[test]
    fn the_state_at_a_window_edge_lies_past_it() {
        let mut checked = 0;
        let runs = [("DOPRI5", window_edges::<Switching<Dopri5<N>, N>>(1e-6)), ("DOP853", window_edges::<Switching<Dop853<N>, N>>(1e-10))];
        for (pair, found) in runs {
            for (s, located, t, g) in found {
                assert!(g <= 0.0, "{pair} {s:?} located at {located}: the state at {t} has not crossed ({g:e})");
                // Moved on, where it had to be, by what the interpolant's
                // error accounts for, no more.
                assert!(t >= located && t - located <= 1e-6 * located, "{pair} {s:?}: taken at {t}, located at {located}");
                checked += 1;
            }
        }
        assert!(checked >= 20, "{checked} window edges");
    }

    /// A held brake's deck swings in a linear mode, whose spectral radius
    /// DOP853 knows exactly (`OdeSystem::spectral_radius`): its blended
    /// error estimate judges every step there, and none is rejected for a
    /// swing of the stage estimate of h lambda above 0.5 (by the stage
    /// estimate alone, 41 of constant braking's 44 rejections at 1e-10 fell
    /// in the hold from 1.5 s to 10 s, and 38 of smoothed braking's 53).
    #[test]
    fn the_deck_swinging_against_a_held_brake_takes_no_rejected_step() {
        for law in [BrakeLaw::Constant, BrakeLaw::Smoothed] {
            let mut p = Parameters { load_case: LoadCase::BrakingAtFullSpeed, ..Parameters::default() };
            p.brake.law = law;
            let mut run = Integration::<Switching<Dop853<N>, N>>::new(p, 0.0, None, 1e-10, Inputs::default()).unwrap();
            run.advance(1.5, &mut |_| {}).unwrap();
            assert_eq!(run.pt.modes.brake, crate::model::powertrain::BrakeMode::Stuck, "{law:?}: held at 1.5 s");
            let before = run.stepper.stats();
            run.advance(10.0, &mut |_| {}).unwrap();
            let held = run.stepper.stats();
            assert!(held.accepted - before.accepted > 50, "{law:?}: {before:?} -> {held:?}");
            assert_eq!(held.rejected, before.rejected, "{law:?}: rejected while held ({before:?} -> {held:?})");
        }
    }

    /// A run that stops with an error (here its step budget, made small)
    /// still reports every motor overload of the spans it committed, and
    /// none beyond. Load case 2 under 25 N.m: the motor pulls out at
    /// about 1.1 s and is turned back later, and no mode changes on the
    /// way, so nothing else flushes the queue before the error.
    #[test]
    fn a_run_stopped_by_an_error_reports_the_overloads_it_committed() {
        use crate::model::params::DriveLaw;
        use crate::simulation::Overload;
        type Run = Integration<Switching<Dopri5<N>, N>>;
        let p = Parameters { load_case: LoadCase::AcceleratingAtSpeed, drive: DriveLaw::SquirrelCage, m2: 25.0, ..Parameters::default() };
        let overloads = |events: &[Event]| events.iter().filter_map(|e| if let Event::MotorOverload { t, how, .. } = e { Some((*t, *how)) } else { None }).collect::<Vec<_>>();
        let mut whole_run = Vec::new();
        let mut run = Run::new(p, 0.0, None, 1e-6, Inputs::default()).unwrap();
        run.advance(5.0, &mut |e| whole_run.push(*e)).unwrap();
        let all = overloads(&whole_run);
        assert_eq!(all.iter().map(|o| o.1).collect::<Vec<_>>(), [Overload::PullsOut, Overload::DrivenBackwards]);
        let mut stopped_past = [0; 2];
        for budget in 1..400 {
            let mut events = Vec::new();
            let mut run = Run::new(p, 0.0, None, 1e-6, Inputs::default()).unwrap();
            let Err(SimError::StepBudget { t, .. }) = run.advance_within(5.0, budget, &mut |e| events.push(*e)) else {
                break;
            };
            let committed: Vec<_> = all.iter().copied().filter(|o| o.0 <= t).collect();
            assert_eq!(overloads(&events), committed, "stopped at {t} after {budget} steps");
            for (past, o) in stopped_past.iter_mut().zip(&all) {
                *past += usize::from(o.0 <= t);
            }
        }
        // The runs stopped on both sides of each crossing.
        assert!(stopped_past[0] > 10 && stopped_past[1] > 0, "{stopped_past:?} runs stopped past {all:?}");
    }
}
