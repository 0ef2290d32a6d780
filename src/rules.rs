//! The calculated parameters and the design-code rules (docs/model.md §1 and §5, paper
//! Table 2): pure functions of the parameters, for comparison with the
//! simulated peaks. All results are magnitudes [N.m] like the paper's |Fk.max|.
//!
//! The rules are plain arithmetic: odd parameters give NaN or infinities,
//! never a panic (the FMU only evaluates them for validated sets anyway).

use crate::model::params::{LoadCase, Parameters};
use std::f64::consts::PI;

/// NEN 6786's dynamic amplification factor.
pub const PHI_A: f64 = 1.9;

/// Calculated parameters of the FMU.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Derived {
    /// J2 / (J1 + J2).
    pub epsilon: f64,
    /// Exact 2-DOF natural frequency sqrt(k/J1 + k/J2) [rad/s].
    pub omega: f64,
    /// Exact 2-DOF modal damping ratio (c/J1 + c/J2) / (2 omega).
    pub zeta: f64,
    /// Code convention (J1 -> infinity): sqrt(k/J2) [rad/s].
    pub rule_omega: f64,
    /// Code convention: c / (2 sqrt(k J2)).
    pub rule_zeta: f64,
    /// Phi_zeta = 1 + exp(-pi rule_zeta) (Eq. 78).
    pub phi_zeta: f64,
    /// Synchronous speed wn / (1 - sn) [rad/s].
    pub w_sync: f64,
}

pub fn derived(p: &Parameters) -> Derived {
    let rule_zeta = p.c / (2.0 * (p.k * p.j2).sqrt());
    Derived {
        epsilon: p.inertia_ratio(),
        omega: p.natural_frequency(),
        zeta: p.damping_ratio(),
        rule_omega: (p.k / p.j2).sqrt(),
        rule_zeta,
        phi_zeta: phi_zeta(rule_zeta),
        w_sync: p.w_sync(),
    }
}

/// Phi_zeta(zeta) = 1 + exp(-pi zeta) (Eq. 78).
pub fn phi_zeta(zeta: f64) -> f64 {
    1.0 + (-PI * zeta).exp()
}

/// The quantities Table 2 is written in.
struct RuleInputs {
    m2: f64,
    /// Ma = M1max - M2.
    ma: f64,
    mbr: f64,
    e: f64,
    k: f64,
    j2: f64,
    w0: f64,
    /// rule.omega, rule.zeta, Phi_zeta: the code convention J1 -> infinity.
    w: f64,
    z: f64,
    phi_z: f64,
}

impl RuleInputs {
    fn of(p: &Parameters) -> Self {
        let d = derived(p);
        RuleInputs {
            m2: p.m2,
            ma: p.max_drive_torque() - p.m2,
            mbr: p.brake.mmax,
            e: d.epsilon,
            k: p.k,
            j2: p.j2,
            w0: p.w0,
            w: d.rule_omega,
            z: d.rule_zeta,
            phi_z: d.phi_zeta,
        }
    }
}

/// The exponent Z of the damped opening rule (Eq. 48-49, 53, Table 2).
///
/// Eq. 49 is the branch that keeps the time of the peak positive: with
/// w0 > 0 the pair is `z (atan2(k w0, W e Ma - z k w0) - pi)`, continuous when
/// the denominator passes through zero (both sides tend to -z pi/2; at zero the
/// quotient is +inf and atan gives pi/2, the same value). A zero numerator is
/// taken as atan = 0 even when the denominator is zero too (Ma = 0): the limit
/// w0 -> 0 gives Z = -pi z and the rule its reduction M2 + Phi_zeta e Ma.
fn opening_exponent(r: &RuleInputs) -> f64 {
    let num = r.k * r.w0;
    let den = r.w * r.e * r.ma - r.z * r.k * r.w0;
    let a = if num == 0.0 { 0.0 } else { (num / den).atan() };
    if a < 0.0 {
        r.z * a
    } else {
        r.z * (-PI + a)
    }
}

/// The NEN 6786 rule for `p.load_case` (Table 2, left column) [N.m].
pub fn nen(p: &Parameters) -> f64 {
    let r = RuleInputs::of(p);
    let (e, m2) = (r.e, r.m2);
    match p.load_case {
        LoadCase::OpeningFromClosed => {
            // sqrt((e Ma)^2 + k J2 w0^2), without squaring data that are
            // representable into ones that are not.
            m2 + e * r.ma + 0.9 * (e * r.ma).hypot(r.w0 * (r.k * r.j2).sqrt())
        }
        LoadCase::AcceleratingAtSpeed => PHI_A * e * (m2 + r.ma) + (1.0 - PHI_A * e).abs() * m2,
        LoadCase::BrakingAtFullSpeed => PHI_A * e * r.mbr + (1.0 - PHI_A * e).abs() * m2,
    }
}

/// The damped-model rule for `p.load_case` (Table 2, middle column) [N.m].
pub fn damped(p: &Parameters) -> f64 {
    let r = RuleInputs::of(p);
    let (e, m2) = (r.e, r.m2);
    match p.load_case {
        LoadCase::OpeningFromClosed => {
            let big_k = (r.k * r.j2).sqrt();
            m2 + e * r.ma + opening_exponent(&r).exp() * (e * r.ma + r.z * r.w0 * big_k)
        }
        LoadCase::AcceleratingAtSpeed => m2.abs() + r.phi_z * e * r.ma.abs(),
        LoadCase::BrakingAtFullSpeed => r.phi_z * e * r.mbr + (1.0 - r.phi_z * e).abs() * m2,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::params::DriveLaw;

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol * b.abs().max(1.0)
    }

    fn case(load_case: LoadCase) -> Parameters {
        Parameters { load_case, ..Parameters::default() }
    }

    // The default data, written out: e = J2 / (J1 + J2), Ma = M1 - M2,
    // z = c / (2 sqrt(k J2)), W = sqrt(k / J2), K = sqrt(k J2).
    const E: f64 = 0.117 / (0.175 + 0.117);
    const MA: f64 = 19.11 - 7.35;

    fn z() -> f64 {
        0.054 / (2.0 * (2.5_f64 * 0.117).sqrt())
    }

    fn phi_z() -> f64 {
        1.0 + (-std::f64::consts::PI * z()).exp()
    }

    #[test]
    fn table_1_of_the_paper() {
        // (zeta, Phi_zeta as printed with two decimals)
        let table = [
            (0.0, 2.00),
            (0.004, 1.99),
            (0.007, 1.98),
            (0.0335, 1.90),
            (0.05, 1.85),
            (0.025, 1.92),
            (0.06, 1.83),
            (0.10, 1.73),
        ];
        for (zeta, printed) in table {
            let rounded = (phi_zeta(zeta) * 100.0).round() / 100.0;
            assert_eq!(rounded, printed, "zeta = {zeta}: {}", phi_zeta(zeta));
        }
        assert_eq!(phi_zeta(0.0), 2.0);
    }

    #[test]
    fn derived_default_values() {
        let d = derived(&Parameters::default());
        assert!(close(d.epsilon, 0.117 / 0.292, 1e-15));
        assert_eq!((d.rule_zeta * 1e4).round() / 1e4, 0.0499);
        assert!(close(d.rule_zeta, 0.049923017660, 1e-10));
        assert!(close(d.rule_omega, (2.5_f64 / 0.117).sqrt(), 1e-15));
        assert!(close(d.omega, (2.5_f64 / 0.175 + 2.5 / 0.117).sqrt(), 1e-15));
        // (c/J1 + c/J2) / (2 omega) = 0.5165 / 11.942 = 0.0645
        assert!(close(d.zeta, (0.054 / 0.175 + 0.054 / 0.117) / (2.0 * d.omega), 1e-15));
        assert!(close(d.zeta, 0.064487157, 1e-8));
        assert!(close(d.phi_zeta, 1.854842715, 1e-9));
        assert!(close(d.w_sync, 102.1 / 0.97, 1e-15));
    }

    #[test]
    fn nen_default_load_cases_by_hand() {
        // Opening, w0 = 0: M2 + e Ma + 0.9 sqrt((e Ma)^2) = 7.35 + 1.9 e Ma.
        let lc1 = 7.35 + E * MA + 0.9 * ((E * MA) * (E * MA)).sqrt();
        assert!(close(nen(&case(LoadCase::OpeningFromClosed)), lc1, 1e-14));
        assert!(close(lc1, 16.302904110, 1e-9));
        // Accelerating: 1.9 e (7.35 + 11.76) + |1 - 1.9 e| 7.35.
        let lc2 = 1.9 * E * (7.35 + MA) + (1.0 - 1.9 * E).abs() * 7.35;
        assert!(close(nen(&case(LoadCase::AcceleratingAtSpeed)), lc2, 1e-14));
        // Braking: 1.9 e 19.11 + |1 - 1.9 e| 7.35.
        let lc3 = 1.9 * E * 19.11 + (1.0 - 1.9 * E).abs() * 7.35;
        assert!(close(nen(&case(LoadCase::BrakingAtFullSpeed)), lc3, 1e-14));
        // With Mbr = M1 = M2 + Ma the three coincide at the default data.
        assert!(close(lc2, lc1, 1e-14) && close(lc3, lc1, 1e-14));
        // w0 = 1: the square root grows by k J2 w0^2 = 0.2925.
        let p = Parameters { w0: 1.0, ..case(LoadCase::OpeningFromClosed) };
        let by_hand = 7.35 + E * MA + 0.9 * ((E * MA).powi(2) + 2.5 * 0.117).sqrt();
        assert!(close(nen(&p), by_hand, 1e-14));
        assert!(close(by_hand, 16.330746387, 1e-9));
    }

    #[test]
    fn damped_default_load_cases_by_hand() {
        // Opening, w0 = 0: Z = -pi z, so M2 + e Ma + exp(-pi z) e Ma = M2 + Phi_zeta e Ma.
        let lc1 = 7.35 + phi_z() * E * MA;
        assert!(close(damped(&case(LoadCase::OpeningFromClosed)), lc1, 1e-14));
        assert!(close(lc1, 16.090120510, 1e-9));
        // Accelerating: |7.35| + Phi_zeta e |11.76|.
        let lc2 = 7.35 + phi_z() * E * MA;
        assert!(close(damped(&case(LoadCase::AcceleratingAtSpeed)), lc2, 1e-14));
        // Braking: Phi_zeta e 19.11 + |1 - Phi_zeta e| 7.35.
        let lc3 = phi_z() * E * 19.11 + (1.0 - phi_z() * E).abs() * 7.35;
        assert!(close(damped(&case(LoadCase::BrakingAtFullSpeed)), lc3, 1e-14));
        assert!(close(lc3, lc1, 1e-14));
        // Damping lowers every rule below NEN's (Phi_zeta = 1.855 < 1.9).
        for lc in [LoadCase::OpeningFromClosed, LoadCase::AcceleratingAtSpeed, LoadCase::BrakingAtFullSpeed] {
            assert!(damped(&case(lc)) < nen(&case(lc)));
        }
    }

    #[test]
    fn rules_distinguish_the_load_cases_off_the_default_data() {
        // M1 = 15, Mmax = 12, M2 = -2 (load helping): every term differs.
        let base = Parameters { m1: 15.0, m2: -2.0, ..Parameters::default() };
        let mut p = base;
        p.brake.mmax = 12.0;
        let pz = phi_z();
        let ma = 15.0 - -2.0;
        p.load_case = LoadCase::AcceleratingAtSpeed;
        assert!(close(nen(&p), 1.9 * E * (-2.0 + ma) + (1.0 - 1.9 * E).abs() * -2.0, 1e-14));
        assert!(close(damped(&p), 2.0 + pz * E * ma, 1e-14));
        p.load_case = LoadCase::BrakingAtFullSpeed;
        assert!(close(nen(&p), 1.9 * E * 12.0 + (1.0 - 1.9 * E).abs() * -2.0, 1e-14));
        assert!(close(damped(&p), pz * E * 12.0 + (1.0 - pz * E).abs() * -2.0, 1e-14));
        p.load_case = LoadCase::OpeningFromClosed;
        assert!(close(nen(&p), -2.0 + 1.9 * E * ma, 1e-14));
        assert!(close(damped(&p), -2.0 + pz * E * ma, 1e-14));
    }

    #[test]
    fn motor_laws_use_breakdown_torque_as_m1max() {
        for drive in [DriveLaw::SquirrelCage, DriveLaw::SlipRing] {
            // M1 = 15 must be ignored: Ma = Mbd - M2 = 22 - 7.35.
            let mut p = Parameters { drive, m1: 15.0, ..case(LoadCase::AcceleratingAtSpeed) };
            p.motor.mbd = 22.0;
            let ma = 22.0 - 7.35;
            assert!(close(nen(&p), 1.9 * E * (7.35 + ma) + (1.0 - 1.9 * E).abs() * 7.35, 1e-14));
            assert!(close(damped(&p), 7.35 + phi_z() * E * ma, 1e-14));
            p.load_case = LoadCase::OpeningFromClosed;
            assert!(close(nen(&p), 7.35 + 1.9 * E * ma, 1e-14));
            assert!(close(damped(&p), 7.35 + phi_z() * E * ma, 1e-14));
        }
        // The external drive's maximum is M1, like the constant drive's.
        let p = Parameters { drive: DriveLaw::External, m1: 15.0, ..case(LoadCase::OpeningFromClosed) };
        assert!(close(nen(&p), 7.35 + 1.9 * E * (15.0 - 7.35), 1e-14));
    }

    fn opening(w0: f64) -> Parameters {
        Parameters { w0, ..case(LoadCase::OpeningFromClosed) }
    }

    #[test]
    fn damped_opening_with_starting_speed_both_branches() {
        let (z, k, kk, w) = (z(), 2.5, (2.5_f64 * 0.117).sqrt(), (2.5_f64 / 0.117).sqrt());
        let exponent = |w0: f64| opening_exponent(&RuleInputs::of(&opening(w0)));
        // The denominator W e Ma - z k w0 vanishes at w0* = W e Ma / (z k) = 174.52 rad/s.
        let w_star = w * E * MA / (z * k);
        assert!(close(w_star, 174.5205479, 1e-8));

        // w0 = 1 < w0*: positive quotient, Eq. 49.
        let q = k * 1.0 / (w * E * MA - z * k * 1.0);
        assert!(q > 0.0);
        let z1 = z * (-std::f64::consts::PI + q.atan());
        assert!(close(exponent(1.0), z1, 1e-14));
        let by_hand = 7.35 + E * MA + z1.exp() * (E * MA + z * 1.0 * kk);
        assert!(close(damped(&opening(1.0)), by_hand, 1e-14));
        assert!(close(by_hand, 16.136511972, 1e-9));

        // w0 = 1000 > w0*: negative quotient, Eq. 48.
        let q = k * 1000.0 / (w * E * MA - z * k * 1000.0);
        assert!(q < 0.0);
        let z2 = z * q.atan();
        assert!(close(exponent(1000.0), z2, 1e-14));
        let by_hand = 7.35 + E * MA + z2.exp() * (E * MA + z * 1000.0 * kk);
        assert!(close(damped(&opening(1000.0)), by_hand, 1e-14));
        assert!(close(by_hand, 41.442642630, 1e-9));

        // The branches join where the denominator changes sign: both sides and
        // the point itself give Z = -pi z / 2.
        let half = -std::f64::consts::PI * z / 2.0;
        for w0 in [w_star * (1.0 - 1e-9), w_star, w_star * (1.0 + 1e-9)] {
            assert!((exponent(w0) - half).abs() < 1e-9, "w0 = {w0}: {}", exponent(w0));
        }
        let (below, above) = (damped(&opening(w_star * (1.0 - 1e-9))), damped(&opening(w_star * (1.0 + 1e-9))));
        assert!((below - above).abs() < 1e-6);
        // Z rises monotonically from -pi z towards its limit z atan(-1/z).
        let mut prev = exponent(0.0);
        for i in 1..=2000 {
            let zi = exponent(i as f64);
            assert!(zi > prev, "w0 = {i}");
            prev = zi;
        }
        assert!(close(exponent(1e12), z * (-1.0 / z).atan(), 1e-9));
    }

    #[test]
    fn damped_opening_reduces_at_zero_starting_speed() {
        let z = z();
        assert_eq!(opening_exponent(&RuleInputs::of(&opening(0.0))), -std::f64::consts::PI * z);
        assert!(close(damped(&opening(0.0)), 7.35 + phi_z() * E * MA, 1e-14));
        // Approached from w0 > 0 the rule is continuous.
        assert!((damped(&opening(1e-9)) - damped(&opening(0.0))).abs() < 1e-8);
        // Ma = 0 as well (0/0 in the quotient): the rule is just M2.
        let p = Parameters { m1: 7.35, ..opening(0.0) };
        assert!(close(damped(&p), 7.35, 1e-14));
        // A decelerating drive (Ma < 0) at w0 = 0 still takes Z = -pi z.
        let p = Parameters { m1: 5.0, ..opening(0.0) };
        assert!(close(damped(&p), 7.35 + phi_z() * E * (5.0 - 7.35), 1e-14));
    }

    #[test]
    fn odd_parameters_give_nan_not_panic() {
        let odd = [
            Parameters { j1: 0.0, j2: 0.0, ..Parameters::default() },
            Parameters { k: f64::NAN, ..Parameters::default() },
            Parameters { k: -1.0, w0: 3.0, ..Parameters::default() },
            Parameters { c: f64::INFINITY, ..Parameters::default() },
        ];
        for p in odd {
            let _ = derived(&p);
            for lc in [LoadCase::OpeningFromClosed, LoadCase::AcceleratingAtSpeed, LoadCase::BrakingAtFullSpeed] {
                let _ = nen(&Parameters { load_case: lc, ..p });
                let _ = damped(&Parameters { load_case: lc, ..p });
            }
        }
        let d = derived(&Parameters { j1: 0.0, j2: 0.0, ..Parameters::default() });
        assert!(d.epsilon.is_nan());
        assert!(nen(&Parameters { k: f64::NAN, w0: 1.0, ..Parameters::default() }).is_nan());
    }
}
