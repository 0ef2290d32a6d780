//! The byte form of a Model Exchange run (`Exchange`), for a serialized FMU
//! state: the word format of the Co-Simulation snapshot (`snapshot`) under
//! its own tag. It holds the parameters (which must be the reader's), the
//! time and continuous states as the importer last set them, the inputs,
//! the peak so far, the modes and the window edge a clipped brake's
//! indicator watches. Reading checks every field; the state itself may be
//! anywhere (an importer sets trial states freely), only finite.

use super::exchange::{Exchange, STATE_COUNT, STATE_INDEX};
use super::snapshot::{
    begin_state, end_state, header_of, read_inputs, read_modes, read_optional_switch, read_parameters, write_inputs, write_modes,
    write_optional_switch, StateError,
};
use crate::model::params::Parameters;
use crate::model::powertrain::Switch;

const TAG: &[u8; 4] = b"MBPX";
const VERSION: u32 = 1;

impl Exchange {
    /// The complete run as bytes: tag, version, length, then the data.
    pub fn serialize(&self, out: &mut Vec<u8>) {
        let (start, mut w) = begin_state(out, TAG, VERSION);
        for (_, v) in self.pt.params.named_values() {
            w.f(v);
        }
        w.f(self.t);
        for i in STATE_INDEX {
            w.f(self.y[i]);
        }
        write_inputs(&mut w, &self.inputs);
        w.f(self.peak);
        w.f(self.peak_time);
        w.f(self.impact_energy);
        w.f(f64::from(self.stalled));
        // NaN until the first mode change.
        w.b(self.last_switch_time.is_finite());
        w.f(if self.last_switch_time.is_finite() { self.last_switch_time } else { 0.0 });
        write_modes(&mut w, &self.pt.modes);
        // The watched switches are the modes' (`Powertrain::switches`) but
        // for a clipped brake's edge, which is where the mode was entered.
        write_optional_switch(&mut w, self.watched.iter().find(|s| s.of_mode() == Switch::PulseStarts));
        end_state(out, start);
    }

    /// Restores a run written by `serialize` with the parameters `expected`;
    /// refuses another set, another format, and anything inconsistent.
    pub fn deserialize(bytes: &[u8], expected: &Parameters) -> Result<Exchange, StateError> {
        let mut r = header_of(bytes, TAG, VERSION)?;
        read_parameters(&mut r, expected)?;
        let corrupt = |what| StateError::Corrupt { what };
        let t = r.finite("time")?;
        let mut x = [0.0; STATE_COUNT];
        for v in x.iter_mut() {
            *v = r.finite("continuous state")?;
        }
        let inputs = read_inputs(&mut r)?;
        let peak = r.magnitude("peakSpringTorque")?;
        let peak_time = r.finite("peakTime")?;
        let impact_energy = r.magnitude("impact energy")?;
        // Past the limit the event iteration refuses, but an importer may
        // still call it and take the state: any count reads back.
        let stalled = r.count(f64::from(u32::MAX), "stalled event iterations")? as u32;
        let switched = r.b("last mode change flag")?;
        let last_switch_time = r.finite("last mode change")?;
        if !switched && last_switch_time != 0.0 {
            return Err(corrupt("last mode change"));
        }
        let mut run = Exchange::at_start(*expected, t, inputs).map_err(|_| corrupt("parameters"))?;
        let modes = read_modes(&mut r, &run.pt)?;
        run.pt.modes = modes;
        let window = run.pt.switches();
        let watched = match read_optional_switch(&mut r, "watched pulse switch")? {
            None if window.iter().any(|s| s == Switch::PulseStarts) => return Err(corrupt("clipped brake with no watched pulse switch")),
            None => window,
            Some(edge) if edge.of_mode() == Switch::PulseStarts && window.iter().any(|s| s == Switch::PulseStarts) => {
                window.with_replaced(Switch::PulseStarts, edge)
            }
            Some(_) => return Err(corrupt("watched pulse switch that the modes do not have")),
        };
        r.finish()?;
        for (&i, v) in STATE_INDEX.iter().zip(x) {
            run.y[i] = v;
        }
        run.watched = watched;
        run.peak = peak;
        run.peak_time = peak_time;
        run.impact_energy = impact_energy;
        run.stalled = stalled;
        run.last_switch_time = if switched { last_switch_time } else { f64::NAN };
        Ok(run)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::params::{BrakeData, BrakeLaw, LoadCase};
    use crate::model::powertrain::BrakeMode;
    use crate::simulation::Inputs;

    /// An importer's run in miniature: explicit Euler steps of `h`, an event
    /// iteration wherever an indicator has changed sign.
    fn advance(ex: &mut Exchange, steps: usize, h: f64) {
        for _ in 0..steps {
            let (z0, x, d) = (ex.event_indicators(), ex.states(), ex.derivatives());
            ex.set_time(ex.time() + h).unwrap();
            ex.set_states(&std::array::from_fn(|i| x[i] + h * d[i])).unwrap();
            let z1 = ex.event_indicators();
            if z0.iter().zip(&z1).any(|(a, b)| (a > &0.0) != (b > &0.0)) {
                while ex.update_discrete_states(&mut |_| {}).unwrap().needs_more {}
            }
            ex.completed_integrator_step();
        }
    }

    fn bytes(ex: &Exchange) -> Vec<u8> {
        let mut b = Vec::new();
        ex.serialize(&mut b);
        b
    }

    /// Braking with the smoothed brake: clipped above its window at the
    /// start (the watched edge is the upper one), then sliding, then held.
    fn braking() -> Parameters {
        Parameters { load_case: LoadCase::BrakingAtFullSpeed, ..Parameters::default() }
    }

    #[test]
    fn a_restored_run_goes_on_bit_for_bit() {
        let p = braking();
        let mut ex = Exchange::new(p, 0.0, Inputs::default(), &mut |_| {}).unwrap();
        assert!(ex.watched.iter().any(|s| s == Switch::PulseStartsFalling), "test premise: clipped above the window");
        let mut seen = Vec::new();
        for _ in 0..40 {
            let b = bytes(&ex);
            let mut back = Exchange::deserialize(&b, &p).unwrap_or_else(|e| panic!("t = {}: own state refused: {e}", ex.time()));
            assert_eq!(bytes(&back), b, "t = {}: read back as another state", ex.time());
            assert_eq!(back.watched, ex.watched);
            seen.push(ex.pt.modes);
            let mut a = ex.clone();
            advance(&mut a, 50, 1e-4);
            advance(&mut back, 50, 1e-4);
            assert_eq!(bytes(&a), bytes(&back), "t = {}: the restored run went another way", ex.time());
            assert_eq!(a.outputs(), back.outputs());
            advance(&mut ex, 400, 1e-4);
        }
        // The snapshots covered the clipped, the sliding and the held brake.
        assert!(seen.iter().any(|m| m.brake_clipped) && seen.iter().any(|m| !m.brake_clipped && m.brake != BrakeMode::Stuck));
        assert!(seen.iter().any(|m| m.brake == BrakeMode::Stuck), "{seen:?}");
    }

    #[test]
    fn a_run_past_the_chattering_limit_still_reads_back() {
        // The event iteration refuses past STALL_LIMIT, but an importer may
        // call it again (the count grows) and take the state then.
        let p = braking();
        let mut ex = Exchange::new(p, 0.0, Inputs::default(), &mut |_| {}).unwrap();
        ex.stalled = super::super::engine::STALL_LIMIT + 5;
        let back = Exchange::deserialize(&bytes(&ex), &p).expect("own state");
        assert_eq!(back.stalled, ex.stalled);
    }

    #[test]
    fn foreign_or_inconsistent_states_are_refused_with_the_reason() {
        let p = braking();
        let ex = Exchange::new(p, 0.0, Inputs::default(), &mut |_| {}).unwrap();
        let good = bytes(&ex);
        let refused = |b: &[u8], q: &Parameters| Exchange::deserialize(b, q).map(|_| ()).unwrap_err().to_string();
        assert!(refused(&good[..good.len() - 8], &p).contains("header says"));
        let mut other = p;
        other.k *= 1.0 + 1e-15;
        assert!(refused(&good, &other).contains("parameter k"), "{}", refused(&good, &other));
        let mut sim = Vec::new();
        crate::Simulation::new(p, 0.0, None, Inputs::default()).unwrap().serialize(&mut sim);
        assert!(refused(&sim, &p).contains("format tag"), "a Co-Simulation state is no Model Exchange one");
        // Word by word from the end: the watched switch, then the six words
        // of the modes (emergency stop, brake, clipping, deck, drive branch).
        let word = |b: &mut Vec<u8>, from_end: usize, x: f64| {
            let at = b.len() - 8 * from_end;
            b[at..at + 8].copy_from_slice(&x.to_le_bytes());
        };
        let mut b = good.clone();
        word(&mut b, 1, 0.0);
        assert!(refused(&b, &p).contains("no watched pulse switch"));
        let mut b = good.clone();
        word(&mut b, 1, 1.0); // BrakeStops in the pulse's place
        assert!(refused(&b, &p).contains("do not have"));
        let mut b = good.clone();
        word(&mut b, 6, 4.0); // no fifth brake mode
        assert!(refused(&b, &p).contains("brake mode"), "{}", refused(&b, &p));
        // A constant brake is never clipped.
        let q = Parameters { brake: BrakeData { law: BrakeLaw::Constant, ..p.brake }, ..p };
        let ex = Exchange::new(q, 0.0, Inputs::default(), &mut |_| {}).unwrap();
        let mut b = bytes(&ex);
        word(&mut b, 5, 1.0);
        assert!(refused(&b, &q).contains("clipping without a sliding smoothed brake"), "{}", refused(&b, &q));
        let mut b = bytes(&ex);
        b.extend_from_slice(&0f64.to_le_bytes());
        let n = b.len() as u64;
        b[8..16].copy_from_slice(&n.to_le_bytes());
        assert!(refused(&b, &q).contains("trailing data"));
    }
}
