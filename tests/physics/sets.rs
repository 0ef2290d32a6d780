//! Parameter sets that more than one physics test runs, each named by what
//! happens in it.

use movable_bridge_powertrain::model::params::{Direction, DriveLaw, LoadCase, Parameters};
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
