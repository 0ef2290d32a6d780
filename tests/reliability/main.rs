//! Reliability (issue 5): the model refuses what is outside its domain with a
//! message that names the variable, its value and the rule; random valid
//! parameter sets run, balance their energy and stay finite; corrupt states
//! are refused; runs on many threads are bit-identical to runs alone.
//!
//! This file exercises the Rust API only (`Parameters`, `Simulation`); the
//! FMI C API has its own sections further down once it exists.

//!
//! One concern per module, sharing the harness in `harness.rs`.

use movable_bridge_powertrain::model::params::{BrakeData, BrakeLaw, Direction, DriveLaw, LoadCase, MotorData, Parameters};
use movable_bridge_powertrain::model::powertrain::{BrakeMode, E_BRAKE, E_DAMPER, E_DRIVE, E_LOAD};
use movable_bridge_powertrain::simulation::STEP_BUDGET;
use movable_bridge_powertrain::{Event, Inputs, Outputs, ParamError, Simulation};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestCaseError, TestRng, TestRunner};
use std::time::{Duration, Instant};

mod c_api;
#[path = "../common/mod.rs"]
mod common;
mod domains;
mod fmu_state;
mod fuzz;
mod fuzz3;
mod harness;
mod panics;
mod soak;
mod stress;

pub(crate) use domains::*;
pub(crate) use stress::*;
