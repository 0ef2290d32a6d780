//! The motor's pull-out: a driving squirrel-cage motor that slows below its
//! breakdown speed, where its torque falls as it slows, so that a load it
//! cannot carry slows it on. An engineer checking the machinery needs to
//! know: the drive is overloaded, or a swing took it out of its working
//! range. The curve is smooth there and no mode changes, so it is no switch
//! of the stepper's: the run watches each span it commits and reports the
//! crossing at once, at its time on the step's interpolant, in the
//! `advance` whose span holds it.

use super::Event;
use crate::model::powertrain::{Powertrain, State, N};
use crate::solver::roots::bracketed_root;
use crate::solver::DenseOutput;

/// Reports a pull-out within the committed span `[t0, t1]`, from `y0` to
/// `y1` along `dense`, if `watched` (`Powertrain::may_pull_out`, which the
/// caller keeps per mode: a flag test a span for the other drives). It
/// compares the span's ends: a dip below breakdown and back within one
/// span (at most one step, an eighth of a period) is not reported, since
/// the motor did not fall out of its working range.
#[inline(always)]
pub(super) fn watch<D: DenseOutput<N>>(
    watched: bool,
    pt: &Powertrain,
    dense: &D,
    (t0, y0): (f64, &State),
    (t1, y1): (f64, &State),
    on_event: &mut dyn FnMut(&Event),
) {
    if !watched {
        return;
    }
    let margin = |y: &State| pt.breakdown_margin(y).unwrap_or(f64::NAN);
    // The end first: at speed that is the only margin a span computes.
    let m1 = margin(y1);
    if m1 < 0.0 {
        let m0 = margin(y0);
        if m0 >= 0.0 {
            report(pt, dense, (t0, m0), (t1, m1), on_event);
        }
    }
}

#[cold]
#[inline(never)]
fn report<D: DenseOutput<N>>(
    pt: &Powertrain,
    dense: &D,
    (t0, m0): (f64, f64),
    (t1, m1): (f64, f64),
    on_event: &mut dyn FnMut(&Event),
) {
    // The margin is linear in the state, so on the interpolant a polynomial
    // in t, of opposite signs at the span's ends; NaN (never for a finite
    // step) ends the search at the better end.
    let margin = |t: f64| pt.breakdown_margin(&dense.eval(t)).unwrap_or(f64::NAN);
    let t = bracketed_root(margin, t0, t1, m0, m1);
    on_event(&Event::PullOut { t, breakdown_speed: pt.breakdown_speed() });
}
