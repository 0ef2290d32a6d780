//! The Jacobian of the powertrain's right-hand side in its current mode, in
//! closed form: every drive and brake law has an analytic slope. The
//! implicit pair (RODAS4) needs it exactly for its order.

use super::brake::BrakeCurve;
use super::drive::{SlipRing, SlipRingBranch, SquirrelCage};
use super::params::{BrakeLaw, DriveLaw};
use super::powertrain::{BrakeMode, DeckMode, Drive, Powertrain, State, DTHETA, E_BRAKE, E_DAMPER, E_DRIVE, E_LOAD, N, PHI2, THETA, W2};
use nalgebra::SMatrix;
use std::f64::consts::FRAC_2_PI;

impl SquirrelCage {
    /// dMd/ds of `b s / (s^2 + a1 s + a0)`.
    pub fn slope(&self, s: f64) -> f64 {
        let d = s * s + self.a1 * s + self.a0;
        self.b * (self.a0 - s * s) / (d * d)
    }
}

impl SquirrelCage {
    /// The largest |slope| at any slip, a hair above it. The slope vanishes
    /// at s = +-infinity, so its extremes are where d/ds of (a0 - s^2) /
    /// (s^2 + a1 s + a0)^2 is zero: s^3 - 3 a0 s - a0 a1 = 0, a depressed
    /// cubic with three real roots (|a1| < 2 sqrt a0, no pole),
    /// s_k = 2 sqrt(a0) cos(acos(a1 / (2 sqrt a0)) / 3 - 2 pi k / 3).
    pub fn slope_bound(&self) -> f64 {
        let r = self.a0.sqrt();
        let phi = (self.a1 / (2.0 * r)).clamp(-1.0, 1.0).acos() / 3.0;
        let at = |k: f64| self.slope(2.0 * r * (phi - std::f64::consts::TAU * k / 3.0).cos()).abs();
        at(0.0).max(at(1.0)).max(at(2.0)) * (1.0 + 1e-9)
    }
}

impl SlipRing {
    /// A bound on |slope_in(branch, u)| at every u.
    pub fn slope_bound_in(&self, branch: SlipRingBranch) -> f64 {
        match branch {
            SlipRingBranch::Standstill => 0.0,
            SlipRingBranch::Sawtooth(_) => (self.b1 * self.b0).abs(),
            SlipRingBranch::Natural => self.cage.slope_bound(),
        }
    }

    /// d/du of `torque_in(branch, u)`.
    pub fn slope_in(&self, branch: SlipRingBranch, u: f64) -> f64 {
        match branch {
            SlipRingBranch::Standstill => 0.0,
            SlipRingBranch::Sawtooth(n) => self.b1 * self.b0 * if n.rem_euclid(2) == 0 { 1.0 } else { -1.0 },
            SlipRingBranch::Natural => -self.cage.slope(1.0 - u),
        }
    }
}

impl Drive {
    /// dMd/dw1 on the given branch.
    pub fn slope(&self, branch: SlipRingBranch, w1: f64) -> f64 {
        match self.law {
            DriveLaw::Constant | DriveLaw::External => 0.0,
            // Md = sign cage(1 - sign w1 / ws): the two signs cancel.
            DriveLaw::SquirrelCage => -self.cage.slope(1.0 - self.per_unit_speed(w1)) / self.w_sync,
            DriveLaw::SlipRing => self.ring.slope_in(branch, self.per_unit_speed(w1)) / self.w_sync,
        }
    }
}

impl Drive {
    /// A bound on |slope(branch, w1)| at every w1.
    pub fn slope_bound(&self, branch: SlipRingBranch) -> f64 {
        match self.law {
            DriveLaw::Constant | DriveLaw::External => 0.0,
            DriveLaw::SquirrelCage => self.cage.slope_bound() / self.w_sync,
            DriveLaw::SlipRing => self.ring.slope_bound_in(branch) / self.w_sync,
        }
    }
}

impl BrakeCurve {
    /// A bound on |slope(v)| at every v: c1 / (1 + a^2) and c2 / (1 + b^2)
    /// both lie in [0, c_i], so their difference in [-c2, c1].
    pub fn slope_bound(&self) -> f64 {
        match self.law {
            BrakeLaw::Constant => 0.0,
            BrakeLaw::Smoothed => (self.scale * FRAC_2_PI).abs() * self.c1.max(self.c2),
        }
    }

    /// d/dv of `unclipped(v)`.
    pub fn slope(&self, v: f64) -> f64 {
        match self.law {
            BrakeLaw::Constant => 0.0,
            BrakeLaw::Smoothed => {
                let a = self.c1 * v;
                let b = self.c2 * (v - self.wn);
                self.scale * FRAC_2_PI * (self.c1 / (1.0 + a * a) - self.c2 / (1.0 + b * b))
            }
        }
    }
}

impl Powertrain {
    /// Restore, to the last bit, what the current modes hold fixed: J1 at
    /// rest while the brake holds (w1 = dtheta + w2 = 0), the deck at rest
    /// on its supports (phi2 = w2 = 0). An explicit pair keeps these exactly
    /// (its stages add opposite numbers); the implicit pair's linear solves
    /// leave rounding errors of 1e-16, which the held-brake and snapshot
    /// checks would rightly refuse.
    #[inline]
    pub fn hold_invariants(&self, y: &mut State) {
        // The deck first: held J1 and a deck at rest on its supports leave
        // w1 = dtheta + w2 at 0 exactly, not at the rounding left in w2.
        if self.modes.deck == DeckMode::OnSupports {
            y[PHI2] = 0.0;
            y[W2] = 0.0;
        }
        if self.modes.brake == BrakeMode::Stuck {
            y[DTHETA] = -y[W2];
        }
    }

    /// What the Jacobian and its diagonal share: dMd/dw1, dMb/d(theta,
    /// dtheta, w2), and the rows of dw1/dt and dw2/dt over (theta, dtheta, w2).
    #[inline(always)]
    fn slopes(&self, y: &State) -> (f64, (f64, f64, f64), [f64; 3], [f64; 3]) {
        let m = &self.modes;
        let w1 = Self::w1(y);
        let (k, c) = (self.shaft.k, self.shaft.c);
        let dmd = if m.emergency_stop { 0.0 } else { self.drive.slope(m.drive_branch, w1) };
        let sliding = |v: f64| if m.brake_clipped { 0.0 } else { self.brake.slope(v) };
        // dMb/d(theta, dtheta, w2): a function of w1 while sliding, the
        // reaction Md - Ms while held.
        let (dmb_theta, dmb_dtheta, dmb_w2) = match m.brake {
            BrakeMode::Released => (0.0, 0.0, 0.0),
            BrakeMode::Forward => (0.0, sliding(w1), sliding(w1)),
            BrakeMode::Backward => (0.0, sliding(-w1), sliding(-w1)),
            BrakeMode::Stuck => (-k, dmd - c, dmd),
        };
        // J1 dw1/dt = Md - Mb - Ms (zero while held), J2 dw2/dt = Ms - ML (zero on supports).
        let held = m.brake == BrakeMode::Stuck;
        let free = m.deck != DeckMode::OnSupports;
        let dw1 = if held {
            [0.0; 3]
        } else {
            [(-dmb_theta - k) * self.inv_j1, (dmd - dmb_dtheta - c) * self.inv_j1, (dmd - dmb_w2) * self.inv_j1]
        };
        let dw2 = if free { [k * self.inv_j2, c * self.inv_j2, 0.0] } else { [0.0; 3] };
        (dmd, (dmb_theta, dmb_dtheta, dmb_w2), dw1, dw2)
    }

    /// The diagonal of `jacobian` alone, without the torques the work
    /// integrals need (DOP853 asks it on most steps of a tight run).
    pub fn jacobian_diagonal(&self, y: &State) -> State {
        let (_, _, dw1, dw2) = self.slopes(y);
        let mut d = State::zeros();
        d[DTHETA] = dw1[1] - dw2[1];
        d[W2] = dw2[2];
        d
    }

    /// `max |J_ii|` over the diagonal, without building it: of its entries
    /// only dtheta's can be nonzero (theta and phi2 change with the speeds,
    /// dw2/dt does not depend on w2). The pairs ask it on many steps.
    #[inline]
    pub fn own_rate(&self, y: &State) -> f64 {
        let (_, _, dw1, dw2) = self.slopes(y);
        (dw1[1] - dw2[1]).abs()
    }

    /// The spectral radius of the Jacobian where it is the same at every
    /// state of the current modes: every torque a constant (a constant or
    /// external drive, or none after an emergency stop; a brake released,
    /// held, clipped, or of the constant law). Then the twist alone has
    /// dynamics, `theta'' = -a (k theta + c theta')` with `a` the inverse
    /// inertia the shaft drives (1/J1 + 1/J2 free, 1/J2 with J1 held, 1/J1
    /// with the deck on its supports, 0 with both), whose eigenvalues are
    /// the roots of `l^2 + a c l + a k`; the angles and w2 add zeros. None
    /// where a law's slope varies with the speed.
    pub fn constant_spectral_radius(&self) -> Option<f64> {
        let m = &self.modes;
        let drive_constant = m.emergency_stop || matches!(self.drive.law, DriveLaw::Constant | DriveLaw::External);
        let brake_constant = match m.brake {
            BrakeMode::Released | BrakeMode::Stuck => true,
            BrakeMode::Forward | BrakeMode::Backward => m.brake_clipped || self.brake.law == BrakeLaw::Constant,
        };
        if !(drive_constant && brake_constant) {
            return None;
        }
        let j1_moves = if m.brake == BrakeMode::Stuck { 0.0 } else { self.inv_j1 };
        let j2_moves = if m.deck == DeckMode::OnSupports { 0.0 } else { self.inv_j2 };
        let a = j1_moves + j2_moves;
        let (stiffness, damping) = (a * self.shaft.k, a * self.shaft.c);
        let disc = damping * damping - 4.0 * stiffness;
        // Complex pair: |l|^2 = a k. Real roots: the larger in magnitude.
        Some(if disc < 0.0 { stiffness.sqrt() } else { 0.5 * (damping + disc.sqrt()) })
    }

    /// A bound on `own_rate` at every state in the current modes, from the
    /// laws' bounds on their slopes, a hair above it (so that rounding in
    /// `own_rate` cannot cross it): (|dMd/dw1| + |dMb/dw1| + c) / J1 + c / J2.
    pub fn own_rate_bound(&self) -> f64 {
        let m = &self.modes;
        let dmd = if m.emergency_stop { 0.0 } else { self.drive.slope_bound(m.drive_branch) };
        let dmb = match m.brake {
            BrakeMode::Released | BrakeMode::Stuck => 0.0,
            BrakeMode::Forward | BrakeMode::Backward if m.brake_clipped => 0.0,
            BrakeMode::Forward | BrakeMode::Backward => self.brake.slope_bound(),
        };
        let c = self.shaft.c;
        let dw1 = if m.brake == BrakeMode::Stuck { 0.0 } else { (dmd + dmb + c) * self.inv_j1 };
        let dw2 = if m.deck == DeckMode::OnSupports { 0.0 } else { c * self.inv_j2 };
        (dw1 + dw2) * (1.0 + 1e-12)
    }

    /// d(derivative)/dy at `y`, in the current modes.
    pub fn jacobian(&self, y: &State) -> SMatrix<f64, N, N> {
        let w1 = Self::w1(y);
        let c = self.shaft.c;
        let md = self.motor_torque(y);
        let mb = self.brake_torque(y);
        let (dmd, (dmb_theta, dmb_dtheta, dmb_w2), dw1, dw2) = self.slopes(y);
        let mut jac = SMatrix::<f64, N, N>::zeros();
        jac[(THETA, DTHETA)] = 1.0;
        jac[(PHI2, W2)] = 1.0;
        for (col, (a, b)) in [THETA, DTHETA, W2].into_iter().zip(dw1.into_iter().zip(dw2)) {
            jac[(DTHETA, col)] = a - b;
            jac[(W2, col)] = b;
        }
        // The work integrals: Md w1, Mb w1, ML w2, c dtheta^2.
        jac[(E_DRIVE, DTHETA)] = dmd * w1 + md;
        jac[(E_DRIVE, W2)] = dmd * w1 + md;
        jac[(E_BRAKE, THETA)] = dmb_theta * w1;
        jac[(E_BRAKE, DTHETA)] = dmb_dtheta * w1 + mb;
        jac[(E_BRAKE, W2)] = dmb_w2 * w1 + mb;
        jac[(E_LOAD, W2)] = self.load();
        jac[(E_DAMPER, DTHETA)] = 2.0 * c * y[DTHETA];
        jac
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::params::{LoadCase, Parameters};
    use crate::model::powertrain::{Loads, Modes};

    /// Central differences of `derivative`, column by column.
    fn numeric(pt: &Powertrain, y: &State) -> SMatrix<f64, N, N> {
        let mut jac = SMatrix::<f64, N, N>::zeros();
        for j in 0..N {
            let e = 1e-6 * y[j].abs().max(1e-3);
            let (mut a, mut b) = (*y, *y);
            a[j] += e;
            b[j] -= e;
            jac.set_column(j, &((pt.derivative(&a) - pt.derivative(&b)) / (2.0 * e)));
        }
        jac
    }

    /// The torque-slip curve's largest slope, against a fine sampling of
    /// the curve, over motor data across the valid range (up to near a pole).
    #[test]
    fn cage_slope_bound_is_the_largest_slope() {
        let slope_max = |cage: &SquirrelCage| (-400_000..=400_000).map(|i| cage.slope(f64::from(i) * 1e-5).abs()).fold(0.0, f64::max);
        for sb in [0.05, 0.2, 0.4, 0.7, 0.95] {
            for share in [0.02, 0.3, 0.6, 0.9, 0.99] {
                let mst_max = 4.0 * 10.0 * sb / ((1.0 + sb) * (1.0 + sb));
                let m = crate::model::params::MotorData { mst: share * mst_max, mbd: 10.0, sb, ..Parameters::default().motor };
                let cage = SquirrelCage::from_data(&m).unwrap();
                let bound = cage.slope_bound();
                let worst = slope_max(&cage);
                assert!(worst <= bound, "sb {sb}, Mst {}: slope {worst} > bound {bound}", m.mst);
                assert!(bound <= 1.001 * worst, "sb {sb}, Mst {}: bound {bound} above the largest slope {worst}", m.mst);
            }
        }
    }

    /// Every combination of the discrete modes, over the drive laws and
    /// both brake laws, with damping light (complex roots) and heavy (real).
    #[test]
    fn a_linear_modes_spectral_radius_is_its_jacobians() {
        let d = Parameters::default();
        let mut checked = 0;
        for c in [d.c, 40.0] {
            for drive in [DriveLaw::Constant, DriveLaw::External, DriveLaw::SquirrelCage, DriveLaw::SlipRing] {
                for law in [BrakeLaw::Constant, BrakeLaw::Smoothed] {
                    let mut p = Parameters { drive, c, preloaded: false, ..d };
                    p.brake.law = law;
                    let (mut pt, y0) = Powertrain::new(&p, Loads::default()).unwrap();
                    for emergency_stop in [false, true] {
                        for brake in [BrakeMode::Released, BrakeMode::Forward, BrakeMode::Backward, BrakeMode::Stuck] {
                            if (brake != BrakeMode::Released) != emergency_stop {
                                continue;
                            }
                            for brake_clipped in [false, true] {
                                for deck in [DeckMode::Free, DeckMode::OnSupports] {
                                    pt.modes = Modes { emergency_stop, brake, brake_clipped, deck, ..pt.modes };
                                    let states = [0.3, 0.8, 1.7].map(|x| {
                                        let mut y = y0;
                                        (y[THETA], y[DTHETA], y[W2]) = (0.1 * x, 0.7 * x, 0.37 * x * p.wn);
                                        y
                                    });
                                    // The mechanical block: the work integrals' rows vary
                                    // (c theta'^2), but no state reads them.
                                    let block = |y: &State| {
                                        let j = pt.jacobian(y);
                                        SMatrix::<f64, 4, 4>::from_fn(|r, c| j[([THETA, PHI2, DTHETA, W2][r], [THETA, PHI2, DTHETA, W2][c])])
                                    };
                                    let jac = block(&states[0]);
                                    let truth = jac.complex_eigenvalues().iter().map(|l| l.norm()).fold(0.0, f64::max);
                                    let same = states.iter().all(|y| block(y) == jac);
                                    let what = format!("{drive:?} {law:?} c {c} {:?}", pt.modes);
                                    match pt.constant_spectral_radius() {
                                        Some(rho) => {
                                            assert!(same, "{what}: the Jacobian varies with the state");
                                            assert!((rho - truth).abs() <= 1e-12 * truth.max(1.0), "{what}: {rho} against {truth}");
                                            checked += 1;
                                        }
                                        // A law whose slope varies: the Jacobian does (a slip ring's teeth are
                                        // straight, but its branches change with the speed).
                                        None => assert!(!same || drive == DriveLaw::SlipRing, "{what}"),
                                    }
                                }
                            }
                        }
                    }
                }
            }
        }
        // Of the 16 combinations per damping, drive and brake law: with a
        // constant or external drive 16 (constant brake) or 12 (smoothed: not
        // while it slides unclipped); with a motor curve only those after
        // the emergency stop, 12 or 8: 2 x (2 x 28 + 2 x 20) = 192.
        assert_eq!(checked, 192, "linear combinations of modes checked");
    }

    #[test]
    fn closed_form_matches_central_differences_in_every_mode() {
        let d = Parameters::default();
        let mut cases = Vec::new();
        for drive in [DriveLaw::Constant, DriveLaw::SquirrelCage, DriveLaw::SlipRing] {
            cases.push(Parameters { drive, ..d });
        }
        for law in [BrakeLaw::Constant, BrakeLaw::Smoothed] {
            let mut p = Parameters { load_case: LoadCase::BrakingAtFullSpeed, ..d };
            p.brake.law = law;
            p.brake.c1 = 0.3;
            cases.push(p);
        }
        for p in cases {
            let (mut pt, y0) = Powertrain::new(&p, Loads::default()).unwrap();
            let mut y = y0;
            y[THETA] = 0.8;
            y[DTHETA] = 0.7;
            y[W2] = 0.37 * p.wn;
            let mut modes = vec![pt.modes];
            if p.load_case == LoadCase::BrakingAtFullSpeed {
                pt.apply_emergency_stop(&y);
                modes.push(pt.modes);
                let mut held = pt.modes;
                held.brake = BrakeMode::Stuck;
                modes.push(held);
                let mut back = pt.modes;
                back.brake = BrakeMode::Backward;
                modes.push(back);
            }
            for m in modes {
                pt.modes = m;
                let (exact, fd) = (pt.jacobian(&y), numeric(&pt, &y));
                let scale = 1.0 + exact.amax();
                assert!((exact - fd).amax() <= 1e-6 * scale, "{:?} {:?}:\n{exact}\n{fd}", p.drive, m);
                assert_eq!(pt.jacobian_diagonal(&y), exact.diagonal(), "{:?} {:?}: the diagonal alone", p.drive, m);
                assert_eq!(pt.own_rate(&y), exact.diagonal().amax(), "{:?} {:?}: its largest entry", p.drive, m);
                // The mode's bound holds at every speed (and the slip-ring branches' bounds on their own).
                for j in -300..=300 {
                    let mut z = y;
                    z[DTHETA] = 0.01 * f64::from(j) * p.wn - z[W2];
                    for branch in [SlipRingBranch::Standstill, SlipRingBranch::Sawtooth(0), SlipRingBranch::Sawtooth(1), SlipRingBranch::Natural] {
                        pt.modes.drive_branch = branch;
                        assert!(pt.own_rate(&z) <= pt.own_rate_bound(), "{:?} {:?} at w1 = {}", p.drive, pt.modes, Powertrain::w1(&z));
                    }
                    pt.modes = m;
                }
            }
        }
    }
}
