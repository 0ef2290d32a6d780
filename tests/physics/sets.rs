//! Parameter sets that more than one physics test runs: one named by what
//! happens in it, and the random valid sets of every law and load case.
//! Each test binary uses a part of them.
#![allow(dead_code)]

use movable_bridge_powertrain::model::params::{BrakeLaw, Direction, DriveLaw, LoadCase, Parameters};
use movable_bridge_powertrain::Inputs;

/// Odd seed 249's braking run (the tolerance test's generator): the brake
/// holds J1 from 0.476 s, gives way at 1.2827 s at zero sliding speed, below
/// the smoothed pulse's window (0.44 to 6.38 rad/s) and so with its torque
/// clipped, and the drive pulls J1 through the whole window in about 7 ms.
pub fn slip_through_the_pulse_window() -> (Parameters, Inputs) {
    let mut p = Parameters {
        load_case: LoadCase::BrakingAtFullSpeed,
        direction: Direction::Closing,
        drive: DriveLaw::External,
        j1: 0.01049825265608851,
        j2: 0.2540880858488549,
        k: 0.6767303748526035,
        c: 0.04967363174426129,
        m1: 21.427805139600927,
        m2: 9.53419075153054,
        wn: 6.8210583091500965,
        ..Parameters::default()
    };
    p.brake.mmax = 35.862164461162344;
    p.brake.mhold = 16.77598058175828;
    p.brake.c1 = 0.07346581869775173;
    p.brake.c2 = 4.870257604659208;
    (p, Inputs { drive_torque: -9.310843702712933, ..Inputs::default() })
}

/// xorshift64*: a small generator with a fixed seed, so a failure reproduces.
pub struct Rng(pub u64);
impl Rng {
    pub fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
    pub fn log_uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.uniform(lo.ln(), hi.ln()).exp()
    }
    pub fn pick<T: Copy>(&mut self, xs: &[T]) -> T {
        xs[(self.next() % xs.len() as u64) as usize]
    }
}

/// A valid set at the scale of real drive lines, every law and load case:
/// the ranges the tolerance test (`tolerance.rs`) was measured on.
pub fn random_set(r: &mut Rng) -> (Parameters, Inputs) {
    let d = Parameters::default();
    let mut p = Parameters {
        load_case: r.pick(&[LoadCase::OpeningFromClosed, LoadCase::AcceleratingAtSpeed, LoadCase::BrakingAtFullSpeed]),
        direction: r.pick(&[Direction::Opening, Direction::Closing]),
        drive: r.pick(&[DriveLaw::Constant, DriveLaw::SquirrelCage, DriveLaw::SlipRing, DriveLaw::External]),
        j1: r.log_uniform(0.01, 1.0),
        j2: r.log_uniform(0.01, 1.0),
        k: r.log_uniform(0.3, 30.0),
        // Every real drive line has some damping (see tolerance.rs's module comment).
        c: r.log_uniform(1e-3, 1.0),
        m1: r.uniform(-30.0, 30.0),
        m2: r.uniform(0.0, 15.0),
        wn: r.log_uniform(2.0, 120.0),
        w0: r.pick(&[0.0, -15.0, 5.0]),
        preloaded: r.next() % 2 == 0,
        ..d
    };
    p.motor.sb = r.uniform(0.1, 0.9);
    p.motor.mbd = r.log_uniform(2.0, 40.0);
    p.motor.mst = r.uniform(0.1, 0.9) * 4.0 * p.motor.mbd * p.motor.sb / ((1.0 + p.motor.sb) * (1.0 + p.motor.sb));
    p.motor.b0 = r.log_uniform(1.0, 15.0);
    p.motor.b1 = -r.uniform(0.0, 1.0) * p.motor.mbd;
    p.brake.law = r.pick(&[BrakeLaw::Constant, BrakeLaw::Smoothed]);
    p.brake.mmax = r.log_uniform(1.0, 40.0);
    p.brake.mhold = r.log_uniform(1.0, 40.0);
    p.brake.c1 = r.log_uniform(0.05, 20.0);
    p.brake.c2 = r.log_uniform(0.05, 20.0);
    p.validate().expect("the generator makes valid sets");
    let inputs = Inputs { drive_torque: r.uniform(-20.0, 20.0), ..Inputs::default() };
    (p, inputs)
}

