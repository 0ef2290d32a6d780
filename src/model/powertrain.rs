//! The hybrid powertrain of docs/model.md §1-4: two inertias joined by a
//! spring-damper, a drive, an emergency brake with stick-slip, and deck
//! supports. Each discrete mode has a smooth right-hand side; the switching
//! functions say when a mode ends, the handlers say what comes next. The
//! stepper integrates one mode at a time and never straddles a switch.
//!
//! State (relative coordinates, so that the twist keeps its own relative
//! accuracy however far the bridge has turned):
//! `[theta, phi2, dtheta, w2, E_drive, E_brake, E_load, E_damper]` with
//! `theta = phi1 - phi2`, `dtheta = w1 - w2`; the last four are the work
//! integrals of the energy balance (they do not steer the step size).

use super::brake::BrakeCurve;
use super::drive::{SlipRing, SlipRingBranch, SquirrelCage};
use super::params::{BrakeLaw, DriveLaw, LoadCase, ParamError, Parameters};
use nalgebra::SVector;

pub const N: usize = 8;
pub type State = SVector<f64, N>;

pub const THETA: usize = 0;
pub const PHI2: usize = 1;
pub const DTHETA: usize = 2;
pub const W2: usize = 3;
/// The mechanical state, `THETA..=W2`, is all that `derivative` reads: the
/// work integrals after it are quadratures along the motion.
pub const MECHANICAL: usize = 4;
pub const E_DRIVE: usize = 4;
pub const E_BRAKE: usize = 5;
pub const E_LOAD: usize = 6;
pub const E_DAMPER: usize = 7;

/// How far past a bound of its slip-ring branch the per-unit speed must go
/// before the drive changes branch. A motor stalled against the closed deck
/// rests at u = 0, exactly on the bound between standstill and the first
/// tooth: there rounding noise alone (w1 ~ 1e-17 rad/s) crossed the bound
/// every few 1e-14 s, a branch change each step, until the step budget was
/// used up. Each branch's formula holds continued past its bounds
/// (`SlipRing::torque_in`), and 1e-13 per unit (of the synchronous speed)
/// is a speed error below the tightest tolerance, yet hundreds of ulps of u
/// near 1: noise cannot cross back, and a real crossing is found as before.
pub const BRANCH_MARGIN: f64 = 1e-13;

/// The share of the brake's holding capacity that `Powertrain::hold_is_secure`
/// keeps in reserve: a hold whose proved reach comes closer to the capacity
/// than this is watched step by step, as every hold was before. At the
/// loosest tolerance (1e-2) a step's local error is of the order of 1e-3
/// of the torques, twenty times below it.
pub const HOLD_PROOF_MARGIN: f64 = 0.02;

/// Input values as the physics sees them, constant over a step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Loads {
    /// External drive torque (drive = external) [N.m].
    pub drive_torque: f64,
    /// Extra load on J2 in the closing direction [N.m].
    pub load_torque: f64,
}

/// The spring-damper between the two inertias.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpringDamper {
    pub k: f64,
    pub c: f64,
}

impl SpringDamper {
    /// Shaft torque Ms = k theta + c dtheta.
    #[inline]
    pub fn torque(&self, theta: f64, dtheta: f64) -> f64 {
        self.k * theta + self.c * dtheta
    }
}

/// The motor with its torque-speed law, mirrored for closing.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Drive {
    pub law: DriveLaw,
    /// +1 opening, -1 closing.
    pub sign: f64,
    pub m1: f64,
    pub w_sync: f64,
    /// `sign / w_sync`: the per-unit speed of 1 rad/s, so that each rhs call
    /// multiplies (a division's latency lies on the stages' chain of
    /// dependent operations, and cost 8-14 % of wall time).
    pub per_unit: f64,
    pub cage: SquirrelCage,
    pub ring: SlipRing,
}

impl Drive {
    /// Per-unit speed in the drive's own direction.
    #[inline]
    pub fn per_unit_speed(&self, w1: f64) -> f64 {
        w1 * self.per_unit
    }

    /// How long the law stays analytic along a speed `w1` that changes at
    /// `dw1` [rad/s2]: the time to the nearest pole of the squirrel-cage
    /// curve at that rate, to first order (infinite for the laws without
    /// poles, and on the slip-ring's straight teeth).
    #[inline]
    pub fn analytic_reach(&self, branch: SlipRingBranch, w1: f64, dw1: f64) -> f64 {
        let cage = match (self.law, branch) {
            (DriveLaw::SquirrelCage, _) => &self.cage,
            (DriveLaw::SlipRing, SlipRingBranch::Natural) => &self.ring.cage,
            _ => return f64::INFINITY,
        };
        cage.pole_distance(1.0 - self.per_unit_speed(w1)) / (self.per_unit * dw1).abs()
    }

    /// Md on the given slip-ring branch (ignored by the other laws).
    #[inline]
    pub fn torque(&self, branch: SlipRingBranch, w1: f64, external: f64) -> f64 {
        match self.law {
            DriveLaw::Constant => self.sign * self.m1,
            DriveLaw::External => external,
            DriveLaw::SquirrelCage => self.sign * self.cage.torque(1.0 - self.per_unit_speed(w1)),
            DriveLaw::SlipRing => self.sign * self.ring.torque_in(branch, self.per_unit_speed(w1)),
        }
    }
}

/// The brake's stick-slip mode, as Modelica's Rotational.Components.Brake.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BrakeMode {
    /// Not applied (no emergency stop yet).
    Released,
    /// Sliding with w1 > 0.
    Forward,
    /// Sliding with w1 < 0.
    Backward,
    /// J1 held at rest; the brake supplies the reaction torque.
    Stuck,
}

impl BrakeMode {
    /// Whether the brake slides, in either direction.
    pub fn slides(self) -> bool {
        matches!(self, BrakeMode::Forward | BrakeMode::Backward)
    }
}

/// Where the deck is with respect to its supports (load case 1, not preloaded).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DeckMode {
    Free,
    OnSupports,
}

/// All discrete state. Plain data.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Modes {
    pub emergency_stop: bool,
    pub brake: BrakeMode,
    /// Smoothed brake in its B(v) <= 0 region: torque clipped to zero.
    pub brake_clipped: bool,
    pub deck: DeckMode,
    pub drive_branch: SlipRingBranch,
}

/// A switching function: positive while the current mode holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Switch {
    /// Sliding brake: w1 reaches zero.
    BrakeStops,
    /// Smoothed brake: the pulse B(v) falls to zero (clipping starts).
    PulseEnds,
    /// Smoothed brake: the pulse B(v) rises above zero (clipping ends): the
    /// sliding speed enters the pulse's window `(va, vb)`. Negative inside
    /// it, so a speed that passes right through the window between two
    /// samples would leave it unseen: the event locator watches one of the
    /// two edges below instead, the one the speed must cross first.
    PulseStarts,
    /// Clipped below the window: the sliding speed rises to its lower edge.
    PulseStartsRising,
    /// Clipped above the window: the sliding speed falls to its upper edge.
    PulseStartsFalling,
    /// Held brake: the net torque exceeds the holding capacity, forward.
    HoldExceededForward,
    /// Held brake: the net torque exceeds the holding capacity, backward.
    HoldExceededBackward,
    /// Deck on supports: the shaft torque reaches the load.
    LiftOff,
    /// Free deck: it comes back down to its supports.
    Landing,
    /// Slip-ring drive: the speed leaves the branch upward.
    DriveBranchUp,
    /// Slip-ring drive: the speed leaves the branch downward.
    DriveBranchDown,
}

impl Switch {
    /// The mode's own switch that this one watches for: a clipped brake's
    /// window edge stands for the window (`PulseStarts`).
    pub fn of_mode(self) -> Switch {
        match self {
            Switch::PulseStartsRising | Switch::PulseStartsFalling => Switch::PulseStarts,
            s => s,
        }
    }
}

/// The switches that are active in a mode, without allocating.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SwitchSet {
    items: [Option<Switch>; 6],
    len: usize,
}

impl SwitchSet {
    fn push(&mut self, s: Switch) {
        self.items[self.len] = Some(s);
        self.len += 1;
    }
    pub fn len(&self) -> usize {
        self.len
    }
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
    pub fn iter(&self) -> impl Iterator<Item = Switch> + '_ {
        self.items[..self.len].iter().flatten().copied()
    }
    /// The set with `by` in the place of `s` (a clipped brake's window by
    /// one of its edges).
    pub fn with_replaced(mut self, s: Switch, by: Switch) -> SwitchSet {
        for x in self.items[..self.len].iter_mut().flatten() {
            if *x == s {
                *x = by;
            }
        }
        self
    }
}

/// A change of the slip-ring motor's branch, for the run's log.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BranchChange {
    /// All resistors cut out: the natural motor curve.
    Natural,
    NextStep,
    PreviousStep,
    Standstill,
}

impl BranchChange {
    pub fn message(self) -> &'static str {
        match self {
            BranchChange::Natural => "slip-ring resistors all cut out: natural motor curve",
            BranchChange::NextStep => "slip-ring: next resistor step",
            BranchChange::PreviousStep => "slip-ring: back to the previous resistor step",
            BranchChange::Standstill => "slip-ring: speed below standstill",
        }
    }
}

/// What a mode change did, for the run's log.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Transition {
    BrakeHeld { holding_torque: f64 },
    BrakeSlips { forward: bool },
    LiftOff,
    Landing { lost_energy: f64 },
    DriveBranch { what: BranchChange },
    /// A mode flag changed with nothing worth logging (brake clipping).
    Quiet,
}

/// The powertrain's constants and its current modes and loads.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Powertrain {
    pub params: Parameters,
    pub j1: f64,
    pub j2: f64,
    /// `1 / j1`, `1 / j2`: multiplied in each rhs call (see `Drive::per_unit`).
    pub inv_j1: f64,
    pub inv_j2: f64,
    pub m2: f64,
    pub shaft: SpringDamper,
    pub drive: Drive,
    pub brake: BrakeCurve,
    /// Sliding speeds between which the smoothed brake has torque.
    pub brake_window: Option<(f64, f64)>,
    /// Torque the held brake can resist before it slips [N.m]: the static
    /// capacity, or the sliding torque at rest if that is larger (else a
    /// "slip" would stop again at once).
    pub hold_capacity: f64,
    /// The deck has supports to rest on (load case 1, not preloaded).
    pub has_supports: bool,
    pub modes: Modes,
    pub loads: Loads,
}

impl Powertrain {
    /// The powertrain in its initial modes, with the initial state of the load
    /// case (docs/model.md §2). Modes that are due at t0 are not yet settled.
    pub fn new(p: &Parameters, loads: Loads) -> Result<(Self, State), ParamError> {
        p.validate()?;
        let cage = SquirrelCage::from_data(&p.motor)?;
        let ring = SlipRing::from_data(&p.motor)?;
        let drive = Drive {
            law: p.drive,
            sign: p.direction.sign(),
            m1: p.m1,
            w_sync: p.w_sync(),
            per_unit: p.direction.sign() / p.w_sync(),
            cage,
            ring,
        };
        let brake = BrakeCurve::new(&p.brake, p.wn);
        let hold_capacity = p.brake.mhold.max(brake.torque(0.0));
        let has_supports = p.load_case == LoadCase::OpeningFromClosed && !p.preloaded;
        let s = drive.sign;
        let mut y = State::zeros();
        let w_start = match p.load_case {
            LoadCase::OpeningFromClosed => s * p.w0,
            LoadCase::AcceleratingAtSpeed | LoadCase::BrakingAtFullSpeed => s * p.wn,
        };
        // phi2 counts from the closed position; the preload twists the drive side.
        y[THETA] = if has_supports { 0.0 } else { p.m2 / p.k };
        y[W2] = if p.load_case == LoadCase::OpeningFromClosed { 0.0 } else { w_start };
        y[DTHETA] = w_start - y[W2];
        let modes = Modes {
            emergency_stop: false,
            brake: BrakeMode::Released,
            brake_clipped: false,
            deck: if has_supports { DeckMode::OnSupports } else { DeckMode::Free },
            drive_branch: ring.branch_at(drive.per_unit_speed(w_start)),
        };
        let pt = Powertrain {
            params: *p,
            j1: p.j1,
            j2: p.j2,
            inv_j1: 1.0 / p.j1,
            inv_j2: 1.0 / p.j2,
            m2: p.m2,
            shaft: SpringDamper { k: p.k, c: p.c },
            drive,
            brake,
            brake_window: brake.pulse_window(),
            hold_capacity,
            has_supports,
            modes,
            loads,
        };
        Ok((pt, y))
    }

    #[inline]
    pub fn w1(y: &State) -> f64 {
        y[DTHETA] + y[W2]
    }

    /// Drive torque Md in the current modes.
    #[inline]
    pub fn motor_torque(&self, y: &State) -> f64 {
        if self.modes.emergency_stop {
            0.0
        } else {
            self.drive.torque(self.modes.drive_branch, Self::w1(y), self.loads.drive_torque)
        }
    }

    /// Whether a squirrel-cage motor drives (no emergency stop has switched
    /// it off): only then can it be overloaded (`simulation::overload`).
    #[inline(always)]
    pub fn motor_drives(&self) -> bool {
        self.drive.law == DriveLaw::SquirrelCage && !self.modes.emergency_stop
    }

    /// Shaft torque Ms = Mk + Mc.
    #[inline]
    pub fn shaft_torque(&self, y: &State) -> f64 {
        self.shaft.torque(y[THETA], y[DTHETA])
    }

    /// Load on J2, closing direction: ML = M2 + loadTorque.
    #[inline]
    pub fn load(&self) -> f64 {
        self.m2 + self.loads.load_torque
    }

    /// Sliding brake torque magnitude at sliding speed v on the current branch.
    #[inline]
    fn sliding_torque(&self, v: f64) -> f64 {
        if self.modes.brake_clipped {
            0.0
        } else {
            self.brake.unclipped(v)
        }
    }

    /// Brake torque Mb, as it enters `J1 dw1/dt = Md - Mb - Ms`. Always
    /// inlined: in `derivative` the held brake's shaft and motor torques are
    /// then the ones computed there, not computed again (the compiler kept
    /// it a call, ~1000 times a braking run).
    #[inline(always)]
    pub fn brake_torque(&self, y: &State) -> f64 {
        match self.modes.brake {
            BrakeMode::Released => 0.0,
            BrakeMode::Forward => self.sliding_torque(Self::w1(y)),
            BrakeMode::Backward => -self.sliding_torque(-Self::w1(y)),
            BrakeMode::Stuck => self.motor_torque(y) - self.shaft_torque(y),
        }
    }

    /// The right-hand side of the current mode, smooth in y.
    #[inline(always)]
    pub fn derivative(&self, y: &State) -> State {
        let w2 = y[W2];
        let w1 = y[DTHETA] + w2;
        let ms = self.shaft_torque(y);
        let md = self.motor_torque(y);
        let mb = self.brake_torque(y);
        let ml = self.load();
        let dw1 = if self.modes.brake == BrakeMode::Stuck { 0.0 } else { (md - mb - ms) * self.inv_j1 };
        let dw2 = if self.modes.deck == DeckMode::OnSupports { 0.0 } else { (ms - ml) * self.inv_j2 };
        let mut d = State::zeros();
        d[THETA] = y[DTHETA];
        d[PHI2] = w2;
        d[DTHETA] = dw1 - dw2;
        d[W2] = dw2;
        d[E_DRIVE] = md * w1;
        d[E_BRAKE] = mb * w1;
        d[E_LOAD] = ml * w2;
        d[E_DAMPER] = self.shaft.c * y[DTHETA] * y[DTHETA];
        d
    }

    /// How far in time the motion from `y` (slope `f`) stays analytic: the
    /// motor's law's reach while it drives J1 (see `Drive::analytic_reach`),
    /// the brake's after an emergency stop. The brake is applied only by
    /// one (a snapshot is refused otherwise), so before it J1 is never held.
    #[inline(always)]
    pub fn analytic_reach(&self, y: &State, f: &State) -> f64 {
        if !self.has_analytic_reach() {
            return f64::INFINITY;
        }
        let dw1 = f[DTHETA] + f[W2];
        if self.modes.emergency_stop {
            self.brake.analytic_reach(self.sliding_speed(y), dw1)
        } else {
            self.drive.analytic_reach(self.modes.drive_branch, Self::w1(y), dw1)
        }
    }

    /// Whether `analytic_reach` can be finite in the current modes: a
    /// motor with a squirrel-cage curve (or a slip ring on it) that drives,
    /// or, after an emergency stop (the motor off), a smoothed brake that
    /// slides inside its window (see `BrakeCurve::analytic_reach`).
    #[inline]
    pub fn has_analytic_reach(&self) -> bool {
        if self.modes.emergency_stop { self.brake_has_reach() } else { self.drive_has_reach() }
    }

    fn drive_has_reach(&self) -> bool {
        match self.drive.law {
            DriveLaw::SquirrelCage => true,
            DriveLaw::SlipRing => self.modes.drive_branch == SlipRingBranch::Natural,
            DriveLaw::Constant | DriveLaw::External => false,
        }
    }

    fn brake_has_reach(&self) -> bool {
        let sliding = self.modes.brake.slides();
        sliding && !self.modes.brake_clipped && self.brake.law == BrakeLaw::Smoothed
    }

    /// The edge of the pulse's window that a clipped brake's sliding speed
    /// must cross first from `y` (continuity): a single level, which the
    /// samples see crossed, unlike the window as a whole. Exactly on an
    /// edge (a mode entered there), that edge, on its boundary: the flow
    /// decides whether it is due. Inside the window already, the window's
    /// own switch, which is due.
    fn pulse_start_from(&self, y: &State) -> Switch {
        let (va, vb) = self.pulse_window();
        let v = self.sliding_speed(y);
        if v <= va {
            Switch::PulseStartsRising
        } else if v >= vb {
            Switch::PulseStartsFalling
        } else {
            Switch::PulseStarts
        }
    }

    /// The upper edge of the smoothed pulse's window [rad/s] when the brake
    /// slides above it, where the pulse gives no torque, and the sliding
    /// speed does not fall at `y`: a brake that does not act unless the
    /// motion slows by itself (a load that drives the bridge on, or none).
    pub fn idle_brake_edge(&self, y: &State) -> Option<f64> {
        let sliding = self.modes.brake.slides();
        let (_, vb) = self.pulse_window();
        // No window at all (`brake_without_pulse`) has no edge to fall below.
        if !(sliding && self.modes.brake_clipped && self.brake_window.is_some() && self.sliding_speed(y) >= vb) {
            return None;
        }
        let dy = self.derivative(y);
        let w1_rate = dy[DTHETA] + dy[W2];
        let falling = if self.modes.brake == BrakeMode::Backward { w1_rate > 0.0 } else { w1_rate < 0.0 };
        (!falling).then_some(vb)
    }

    /// A smoothed brake whose pulse is positive nowhere (small c1, c2: it has
    /// no window), so that it gives no torque at any sliding speed.
    pub fn brake_without_pulse(&self) -> bool {
        self.brake.law == BrakeLaw::Smoothed && self.brake_window.is_none()
    }

    /// The brake's sliding speed: w1 in the direction it slides.
    #[inline]
    fn sliding_speed(&self, y: &State) -> f64 {
        let w1 = Self::w1(y);
        if self.modes.brake == BrakeMode::Backward { -w1 } else { w1 }
    }

    /// The switching functions of the current mode.
    pub fn switches(&self) -> SwitchSet {
        self.switch_set(None, None)
    }

    /// The switching functions the event locator must watch over a step that
    /// starts at `y`: those of the mode, less a held brake's pair where
    /// `hold_is_secure` proves that the hold outlasts the step.
    #[inline]
    pub fn switches_to_watch(&self, y: &State) -> SwitchSet {
        self.switch_set(Some(y), Some(y))
    }

    /// The switching functions an importer's solver watches for the whole
    /// mode (Model Exchange), fixed at `entry`, the state where the modes
    /// were entered: a clipped brake's window edge that the sliding speed
    /// meets first from there, so that one solver step across the whole
    /// window still shows a sign change (the window's own form is positive
    /// on both sides of it).
    pub fn switches_entered_at(&self, entry: &State) -> SwitchSet {
        self.switch_set(Some(entry), None)
    }

    /// The mode's switches; a clipped brake's window edge chosen from
    /// `edge_from` (else the window), less a hold that `hold_from` proves secure.
    #[inline(always)]
    fn switch_set(&self, edge_from: Option<&State>, hold_from: Option<&State>) -> SwitchSet {
        let mut set = SwitchSet::default();
        let m = &self.modes;
        match m.brake {
            BrakeMode::Forward | BrakeMode::Backward => {
                set.push(Switch::BrakeStops);
                if self.brake.law == BrakeLaw::Smoothed {
                    set.push(match edge_from {
                        Some(y) if m.brake_clipped => self.pulse_start_from(y),
                        None if m.brake_clipped => Switch::PulseStarts,
                        _ => Switch::PulseEnds,
                    });
                }
            }
            // Asked only when held: the proof costs the other modes nothing.
            BrakeMode::Stuck if !hold_from.is_some_and(|y| self.hold_is_secure(y)) => {
                set.push(Switch::HoldExceededForward);
                set.push(Switch::HoldExceededBackward);
            }
            BrakeMode::Stuck | BrakeMode::Released => {}
        }
        match m.deck {
            DeckMode::OnSupports => set.push(Switch::LiftOff),
            DeckMode::Free if self.has_supports => set.push(Switch::Landing),
            DeckMode::Free => {}
        }
        if self.drive.law == DriveLaw::SlipRing && !m.emergency_stop {
            let (lo, hi) = self.drive.ring.branch_bounds(m.drive_branch);
            if hi.is_finite() {
                set.push(Switch::DriveBranchUp);
            }
            if lo.is_finite() {
                set.push(Switch::DriveBranchDown);
            }
        }
        set
    }

    /// Whether a held brake holds for the rest of the mode from `y`, proved by
    /// the energy of the deck's oscillation about its rest point. With J1 held
    /// and the deck free, the twist obeys `J2 x'' + c x' + k x = ML` (x =
    /// theta, x' = dtheta), whose energy `2E = k (x - ML/k)^2 + J2 x'^2`
    /// never grows (dE/dt = -c x'^2). The shaft torque's departure from ML,
    /// `k (x - ML/k) + c x'`, is then at most `sqrt(2E (k + c^2/J2))` for
    /// ever (Cauchy-Schwarz), and the motor's torque is constant, J1 being
    /// at rest. The hold switches cannot turn negative while that bound stays
    /// `HOLD_PROOF_MARGIN` of the capacity inside it: an exact bound on
    /// the exact motion, which the step's interpolant follows to far less
    /// than the margin. Checked at every step from the state reached, so
    /// neither the integration's own drift nor new inputs escape it.
    #[inline]
    pub fn hold_is_secure(&self, y: &State) -> bool {
        if self.modes.brake != BrakeMode::Stuck || self.modes.deck != DeckMode::Free {
            return false;
        }
        let SpringDamper { k, c } = self.shaft;
        let ml = self.load();
        let offset = y[THETA] - ml / k;
        let two_e = k * offset * offset + self.j2 * y[DTHETA] * y[DTHETA];
        let reach_sq = two_e * (k + c * c / self.j2);
        let gap = self.hold_capacity * (1.0 - HOLD_PROOF_MARGIN) - (self.motor_torque(y) - ml).abs();
        // NaN anywhere fails both tests: the switches are watched.
        gap > 0.0 && reach_sq < gap * gap
    }

    /// The first switching function of the current modes that is negative at
    /// `y`: the mode change to carry out next at this point.
    #[inline]
    pub fn due_switch(&self, y: &State) -> Option<Switch> {
        self.switches().iter().find(|&s| self.switch_value(s, y) < 0.0)
    }

    /// The value of a switching function; the mode ends where it turns negative.
    /// It reads only the mechanical components (theta, phi2, dtheta, w2), never
    /// the work integrals: the event locator evaluates no more than those.
    #[inline]
    pub fn switch_value(&self, s: Switch, y: &State) -> f64 {
        let w1 = Self::w1(y);
        let sliding_speed = self.sliding_speed(y);
        match s {
            Switch::BrakeStops => sliding_speed,
            Switch::PulseEnds => {
                let (va, vb) = self.pulse_window();
                (sliding_speed - va).min(vb - sliding_speed)
            }
            Switch::PulseStarts => {
                let (va, vb) = self.pulse_window();
                (va - sliding_speed).max(sliding_speed - vb)
            }
            Switch::PulseStartsRising => self.pulse_window().0 - sliding_speed,
            Switch::PulseStartsFalling => sliding_speed - self.pulse_window().1,
            Switch::HoldExceededForward => self.hold_capacity - (self.motor_torque(y) - self.shaft_torque(y)),
            Switch::HoldExceededBackward => self.hold_capacity + (self.motor_torque(y) - self.shaft_torque(y)),
            Switch::LiftOff => self.load() - self.shaft_torque(y),
            // Armed only while the deck moves down: right after lift-off phi2
            // may dip a rounding error below zero with w2 >= 0, which is no landing.
            Switch::Landing => {
                if y[W2] < 0.0 || y[PHI2] >= 0.0 {
                    y[PHI2]
                } else {
                    0.0
                }
            }
            Switch::DriveBranchUp => {
                let (_, hi) = self.drive.ring.branch_bounds(self.modes.drive_branch);
                hi + BRANCH_MARGIN - self.drive.per_unit_speed(w1)
            }
            Switch::DriveBranchDown => {
                let (lo, _) = self.drive.ring.branch_bounds(self.modes.drive_branch);
                self.drive.per_unit_speed(w1) - (lo - BRANCH_MARGIN)
            }
        }
    }

    /// Whether switching function `s` cannot turn negative within a step, proved
    /// from `range`, which bounds a linear combination `sum w y[i]` of the
    /// mechanical components over the step. Then the event locator need not
    /// sample it: a step that cannot end the mode costs no evaluations. False
    /// where it cannot tell (a hold switch under a motor's speed-dependent law).
    #[inline]
    pub fn switch_stays_positive(&self, s: Switch, range: impl Fn(&[(usize, f64)]) -> (f64, f64)) -> bool {
        let sliding = || range(&self.switch_gradient(Switch::BrakeStops));
        let shaft = || range(&self.switch_gradient(Switch::LiftOff));
        match s {
            Switch::BrakeStops => sliding().0 > 0.0,
            Switch::PulseEnds => {
                let ((lo, hi), (va, vb)) = (sliding(), self.pulse_window());
                lo > va && hi < vb
            }
            Switch::PulseStarts => {
                let ((lo, hi), (va, vb)) = (sliding(), self.pulse_window());
                hi < va || lo > vb
            }
            Switch::PulseStartsRising => sliding().1 < self.pulse_window().0,
            Switch::PulseStartsFalling => sliding().0 > self.pulse_window().1,
            // Linear where the motor's torque does not depend on the state
            // (switched off, or a law without speed); else not proved.
            Switch::HoldExceededForward | Switch::HoldExceededBackward => {
                let motor = if self.modes.emergency_stop {
                    0.0
                } else if matches!(self.drive.law, DriveLaw::Constant | DriveLaw::External) {
                    self.drive.torque(self.modes.drive_branch, 0.0, self.loads.drive_torque)
                } else {
                    return false;
                };
                let (lo, hi) = shaft();
                if s == Switch::HoldExceededForward { self.hold_capacity - motor + lo > 0.0 } else { self.hold_capacity + motor - hi > 0.0 }
            }
            Switch::LiftOff => self.load() - shaft().1 > 0.0,
            // Negative only where phi2 < 0 and w2 < 0 both (the value is 0
            // while the deck rises below its supports).
            Switch::Landing => range(&[(PHI2, 1.0)]).0 > 0.0 || range(&[(W2, 1.0)]).0 > 0.0,
            Switch::DriveBranchUp | Switch::DriveBranchDown => {
                let (lo, hi) = range(&self.switch_gradient(s));
                let (b_lo, b_hi) = self.drive.ring.branch_bounds(self.modes.drive_branch);
                if s == Switch::DriveBranchUp { b_hi + BRANCH_MARGIN - hi > 0.0 } else { lo - (b_lo - BRANCH_MARGIN) > 0.0 }
            }
        }
    }

    /// The smallest change of switching function `s` that the integration
    /// resolves, from `weights`, the error weights of the state components
    /// (absolute plus relative at the state): the switch's gradient
    /// (`switch_gradient`) against them. A dip of the switch below zero by
    /// less than this is noise of the integration, not a crossing.
    pub fn switch_resolution(&self, s: Switch, weights: &State) -> f64 {
        self.switch_gradient(s).iter().map(|&(i, w)| (w * weights[i]).abs()).sum()
    }

    /// The state components a switching function is a combination of, with
    /// their weights: the sliding speed, the shaft torque (a hold switch's:
    /// J1 held, the motor's torque constant), phi2, the per-unit speed.
    #[inline(always)]
    fn switch_gradient(&self, s: Switch) -> [(usize, f64); 2] {
        let sign = if self.modes.brake == BrakeMode::Backward { -1.0 } else { 1.0 };
        let per_unit = self.drive.per_unit;
        match s {
            Switch::BrakeStops | Switch::PulseEnds | Switch::PulseStarts | Switch::PulseStartsRising | Switch::PulseStartsFalling => {
                [(DTHETA, sign), (W2, sign)]
            }
            Switch::HoldExceededForward | Switch::HoldExceededBackward | Switch::LiftOff => [(THETA, self.shaft.k), (DTHETA, self.shaft.c)],
            Switch::Landing => [(PHI2, 1.0), (W2, 0.0)],
            Switch::DriveBranchUp | Switch::DriveBranchDown => [(DTHETA, per_unit), (W2, per_unit)],
        }
    }

    /// The smoothed brake's window of positive torque (empty for the others).
    #[inline]
    fn pulse_window(&self) -> (f64, f64) {
        self.brake_window.unwrap_or((f64::INFINITY, f64::NEG_INFINITY))
    }

    /// Start sliding in a direction, on the pulse branch that holds at w1.
    fn enter_sliding(&mut self, forward: bool, y: &State) {
        self.modes.brake = if forward { BrakeMode::Forward } else { BrakeMode::Backward };
        let v = if forward { Self::w1(y) } else { -Self::w1(y) };
        let (va, vb) = self.pulse_window();
        self.modes.brake_clipped = self.brake.law == BrakeLaw::Smoothed && !(v > va && v < vb);
    }

    /// Carry out the mode change that switch `s` announces, at the current point.
    pub fn handle(&mut self, s: Switch, y: &mut State) -> Transition {
        match s {
            Switch::BrakeStops => {
                // J1 stops exactly: w1 = 0 while w2 keeps its value.
                y[DTHETA] = -y[W2];
                self.modes.brake = BrakeMode::Stuck;
                self.modes.brake_clipped = false;
                Transition::BrakeHeld { holding_torque: self.brake_torque(y) }
            }
            Switch::PulseEnds => {
                self.modes.brake_clipped = true;
                Transition::Quiet
            }
            Switch::PulseStarts | Switch::PulseStartsRising | Switch::PulseStartsFalling => {
                self.modes.brake_clipped = false;
                Transition::Quiet
            }
            Switch::HoldExceededForward | Switch::HoldExceededBackward => {
                let forward = s == Switch::HoldExceededForward;
                self.enter_sliding(forward, y);
                Transition::BrakeSlips { forward }
            }
            Switch::LiftOff => {
                self.modes.deck = DeckMode::Free;
                Transition::LiftOff
            }
            Switch::Landing => {
                // Inelastic impact: the deck's kinetic energy goes into the supports.
                let w1 = Self::w1(y);
                let lost_energy = 0.5 * self.j2 * y[W2] * y[W2];
                y[PHI2] = 0.0;
                y[W2] = 0.0;
                y[DTHETA] = w1;
                self.modes.deck = DeckMode::OnSupports;
                Transition::Landing { lost_energy }
            }
            Switch::DriveBranchUp | Switch::DriveBranchDown => {
                let up = s == Switch::DriveBranchUp;
                let next = self.drive.ring.next_branch(self.modes.drive_branch, up);
                self.modes.drive_branch = next;
                Transition::DriveBranch {
                    what: match next {
                        SlipRingBranch::Natural => BranchChange::Natural,
                        SlipRingBranch::Sawtooth(_) if up => BranchChange::NextStep,
                        SlipRingBranch::Sawtooth(_) => BranchChange::PreviousStep,
                        SlipRingBranch::Standstill => BranchChange::Standstill,
                    },
                }
            }
        }
    }

    /// Drive off, brake on (latched). The brake mode follows the sign of w1.
    pub fn apply_emergency_stop(&mut self, y: &State) {
        if self.modes.emergency_stop {
            return;
        }
        self.modes.emergency_stop = true;
        let w1 = Self::w1(y);
        if w1 > 0.0 {
            self.enter_sliding(true, y);
        } else if w1 < 0.0 {
            self.enter_sliding(false, y);
        } else {
            self.modes.brake = BrakeMode::Stuck;
            self.modes.brake_clipped = false;
        }
    }

    /// Kinetic plus spring energy [J].
    pub fn stored_energy(&self, y: &State) -> f64 {
        let w1 = Self::w1(y);
        0.5 * self.j1 * w1 * w1 + 0.5 * self.j2 * y[W2] * y[W2] + 0.5 * self.shaft.k * y[THETA] * y[THETA]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// After an emergency stop the reach is the sliding brake's, read at
    /// the sliding speed (either direction) and the rate of w1, inside the
    /// smoothed pulse's window only; before it, the motor's (its own tests
    /// in `drive`). `has_analytic_reach` says so exactly where it is finite.
    #[test]
    fn a_sliding_smoothed_brake_bounds_the_reach() {
        for law in [BrakeLaw::Smoothed, BrakeLaw::Constant] {
            let mut p = Parameters { load_case: crate::LoadCase::BrakingAtFullSpeed, ..Parameters::default() };
            p.brake.law = law;
            let (mut pt, mut y) = Powertrain::new(&p, Loads::default()).unwrap();
            pt.apply_emergency_stop(&y);
            for (brake, w1) in [(BrakeMode::Forward, 4.0), (BrakeMode::Backward, -4.0), (BrakeMode::Stuck, 0.0)] {
                for brake_clipped in [false, true] {
                    pt.modes.brake = brake;
                    pt.modes.brake_clipped = brake_clipped;
                    y[DTHETA] = w1 - y[W2];
                    let f = pt.derivative(&y);
                    let dw1 = f[DTHETA] + f[W2];
                    let reach = pt.analytic_reach(&y, &f);
                    let sliding = brake != BrakeMode::Stuck && !brake_clipped && law == BrakeLaw::Smoothed;
                    assert_eq!(pt.has_analytic_reach(), sliding, "{law:?} {:?}", pt.modes);
                    if sliding {
                        assert_eq!(reach, pt.brake.analytic_reach(4.0, dw1), "{law:?} {:?}", pt.modes);
                        assert!(reach.is_finite() && reach > 0.0);
                    } else {
                        assert_eq!(reach, f64::INFINITY, "{law:?} {:?}", pt.modes);
                    }
                }
            }
        }
    }
}
