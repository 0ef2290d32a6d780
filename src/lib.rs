//! Movable-bridge powertrain: a damped two-inertia drive line with induction
//! motor and emergency-brake laws, its own event-locating Runge-Kutta stepper,
//! and the FMI 2.0 and FMI 3.0 Co-Simulation C APIs around it.
//!
//! Layers, each ignorant of the one above it:
//! - [`model`]: the physics (parameters, drive and brake laws, the hybrid
//!   powertrain with its modes). Knows nothing of FMI or of the stepper.
//! - [`solver`]: the embedded Runge-Kutta pair, dense output, root finding.
//!   Knows nothing of bridges.
//! - [`simulation`]: drives the model with the solver (its engine), locates
//!   events, tracks the exact peak, snapshots and (de)serialises the run.
//! - [`rules`]: the design-code formulas (NEN 6786 and the damped rules).
//! - `num`: how a number shows in a message, for every layer.
//! - `fmi`: the FMI core, whatever the version: instance life cycle, the
//!   phases, variable access through one value type, logging, FMU states.
//! - `fmi2`, `fmi3`: the two faces, thin C exports over that core, with the
//!   shared C boundary in `ffi` (all `unsafe` of the crate is in these three).

// `!(x >= 0.0)` is how this crate says "negative or NaN": on purpose.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod model;
pub mod rules;
pub mod simulation;
pub mod solver;

mod ffi;
mod fmi;
mod num;
pub mod fmi2;
pub mod fmi3;

pub use model::params::{BrakeLaw, Direction, DriveLaw, LoadCase, Parameters, ParamError};
pub use simulation::{BrakeOnset, CycleKind, Event, Inputs, Outputs, Overload, SimError, Simulation};
