//! Dormand-Prince 8(5,3) with 7th-order continuous output (DOP853, Hairer,
//! Norsett & Wanner, Solving ODE I, II.5 and II.10). For tight tolerances:
//! 12 stages buy an 8th-order step, so at 1e-10 it needs far fewer rhs calls
//! than DOPRI5 for the same accuracy.
//!
//! Work per step: 11 rhs calls per trial (stage 1 is the FSAL value), plus 1
//! for f at the new point and 3 for the dense-output stages once accepted,
//! i.e. 15 per accepted and 11 per rejected step.

// The coefficients are kept digit for digit as Hairer publishes them, so they
// can be checked against dop853.f by eye; the compiler rounds them to f64.
#![allow(clippy::excessive_precision)]

use super::common;
use super::control::{Controller, StepControl};
use super::{OdeSystem, StepError, Tolerance};
use nalgebra::SVector;

// Coefficients of Hairer's dop853.f (DP86CO), to its 30 digits.
const C2: f64 = 0.526001519587677318785587544488e-01;
const C3: f64 = 0.789002279381515978178381316732e-01;
const C4: f64 = 0.118350341907227396726757197510e+00;
const C5: f64 = 0.281649658092772603273242802490e+00;
const C6: f64 = 0.333333333333333333333333333333e+00;
const C7: f64 = 0.25e+00;
const C8: f64 = 0.307692307692307692307692307692e+00;
const C9: f64 = 0.651282051282051282051282051282e+00;
const C10: f64 = 0.6e+00;
const C11: f64 = 0.857142857142857142857142857142e+00;
const C14: f64 = 0.1e+00;
const C15: f64 = 0.2e+00;
const C16: f64 = 0.777777777777777777777777777778e+00;

const B1: f64 = 5.42937341165687622380535766363e-2;
const B6: f64 = 4.45031289275240888144113950566e0;
const B7: f64 = 1.89151789931450038304281599044e0;
const B8: f64 = -5.8012039600105847814672114227e0;
const B9: f64 = 3.1116436695781989440891606237e-1;
const B10: f64 = -1.52160949662516078556178806805e-1;
const B11: f64 = 2.01365400804030348374776537501e-1;
const B12: f64 = 4.47106157277725905176885569043e-2;

// Weights of the embedded 3rd-order solution (on stages 1, 9, 12).
const BHH1: f64 = 0.244094488188976377952755905512e+00;
const BHH2: f64 = 0.733846688281611857341361741547e+00;
const BHH3: f64 = 0.220588235294117647058823529412e-01;

// b minus the embedded 5th-order weights.
const ER1: f64 = 0.1312004499419488073250102996e-01;
const ER6: f64 = -0.1225156446376204440720569753e+01;
const ER7: f64 = -0.4957589496572501915214079952e+00;
const ER8: f64 = 0.1664377182454986536961530415e+01;
const ER9: f64 = -0.3503288487499736816886487290e+00;
const ER10: f64 = 0.3341791187130174790297318841e+00;
const ER11: f64 = 0.8192320648511571246570742613e-01;
const ER12: f64 = -0.2235530786388629525884427845e-01;

const A21: f64 = 5.26001519587677318785587544488e-2;
const A31: f64 = 1.97250569845378994544595329183e-2;
const A32: f64 = 5.91751709536136983633785987549e-2;
const A41: f64 = 2.95875854768068491816892993775e-2;
const A43: f64 = 8.87627564304205475450678981324e-2;
const A51: f64 = 2.41365134159266685502369798665e-1;
const A53: f64 = -8.84549479328286085344864962717e-1;
const A54: f64 = 9.24834003261792003115737966543e-1;
const A61: f64 = 3.7037037037037037037037037037e-2;
const A64: f64 = 1.70828608729473871279604482173e-1;
const A65: f64 = 1.25467687566822425016691814123e-1;
const A71: f64 = 3.7109375e-2;
const A74: f64 = 1.70252211019544039314978060272e-1;
const A75: f64 = 6.02165389804559606850219397283e-2;
const A76: f64 = -1.7578125e-2;
const A81: f64 = 3.70920001185047927108779319836e-2;
const A84: f64 = 1.70383925712239993810214054705e-1;
const A85: f64 = 1.07262030446373284651809199168e-1;
const A86: f64 = -1.53194377486244017527936158236e-2;
const A87: f64 = 8.27378916381402288758473766002e-3;
const A91: f64 = 6.24110958716075717114429577812e-1;
const A94: f64 = -3.36089262944694129406857109825e0;
const A95: f64 = -8.68219346841726006818189891453e-1;
const A96: f64 = 2.75920996994467083049415600797e1;
const A97: f64 = 2.01540675504778934086186788979e1;
const A98: f64 = -4.34898841810699588477366255144e1;
const A101: f64 = 4.77662536438264365890433908527e-1;
const A104: f64 = -2.48811461997166764192642586468e0;
const A105: f64 = -5.90290826836842996371446475743e-1;
const A106: f64 = 2.12300514481811942347288949897e1;
const A107: f64 = 1.52792336328824235832596922938e1;
const A108: f64 = -3.32882109689848629194453265587e1;
const A109: f64 = -2.03312017085086261358222928593e-2;
const A111: f64 = -9.3714243008598732571704021658e-1;
const A114: f64 = 5.18637242884406370830023853209e0;
const A115: f64 = 1.09143734899672957818500254654e0;
const A116: f64 = -8.14978701074692612513997267357e0;
const A117: f64 = -1.85200656599969598641566180701e1;
const A118: f64 = 2.27394870993505042818970056734e1;
const A119: f64 = 2.49360555267965238987089396762e0;
const A1110: f64 = -3.0467644718982195003823669022e0;
const A121: f64 = 2.27331014751653820792359768449e0;
const A124: f64 = -1.05344954667372501984066689879e1;
const A125: f64 = -2.00087205822486249909675718444e0;
const A126: f64 = -1.79589318631187989172765950534e1;
const A127: f64 = 2.79488845294199600508499808837e1;
const A128: f64 = -2.85899827713502369474065508674e0;
const A129: f64 = -8.87285693353062954433549289258e0;
const A1210: f64 = 1.23605671757943030647266201528e1;
const A1211: f64 = 6.43392746015763530355970484046e-1;

// Three extra stages, only for the dense output (stage 13 is f at the new point).
const A141: f64 = 5.61675022830479523392909219681e-2;
const A147: f64 = 2.53500210216624811088794765333e-1;
const A148: f64 = -2.46239037470802489917441475441e-1;
const A149: f64 = -1.24191423263816360469010140626e-1;
const A1410: f64 = 1.5329179827876569731206322685e-1;
const A1411: f64 = 8.20105229563468988491666602057e-3;
const A1412: f64 = 7.56789766054569976138603589584e-3;
const A1413: f64 = -8.298e-3;
const A151: f64 = 3.18346481635021405060768473261e-2;
const A156: f64 = 2.83009096723667755288322961402e-2;
const A157: f64 = 5.35419883074385676223797384372e-2;
const A158: f64 = -5.49237485713909884646569340306e-2;
const A1511: f64 = -1.08347328697249322858509316994e-4;
const A1512: f64 = 3.82571090835658412954920192323e-4;
const A1513: f64 = -3.40465008687404560802977114492e-4;
const A1514: f64 = 1.41312443674632500278074618366e-1;
const A161: f64 = -4.28896301583791923408573538692e-1;
const A166: f64 = -4.69762141536116384314449447206e0;
const A167: f64 = 7.68342119606259904184240953878e0;
const A168: f64 = 4.06898981839711007970213554331e0;
const A169: f64 = 3.56727187455281109270669543021e-1;
const A1613: f64 = -1.39902416515901462129418009734e-3;
const A1614: f64 = 2.9475147891527723389556272149e0;
const A1615: f64 = -9.15095847217987001081870187138e0;

// Dense-output weights: row j gives rcont(j) from stages 1, 6..16.
const D4: [f64; 12] = [
    -0.84289382761090128651353491142e+01,
    0.56671495351937776962531783590e+00,
    -0.30689499459498916912797304727e+01,
    0.23846676565120698287728149680e+01,
    0.21170345824450282767155149946e+01,
    -0.87139158377797299206789907490e+00,
    0.22404374302607882758541771650e+01,
    0.63157877876946881815570249290e+00,
    -0.88990336451333310820698117400e-01,
    0.18148505520854727256656404962e+02,
    -0.91946323924783554000451984436e+01,
    -0.44360363875948939664310572000e+01,
];
const D5: [f64; 12] = [
    0.10427508642579134603413151009e+02,
    0.24228349177525818288430175319e+03,
    0.16520045171727028198505394887e+03,
    -0.37454675472269020279518312152e+03,
    -0.22113666853125306036270938578e+02,
    0.77334326684722638389603898808e+01,
    -0.30674084731089398182061213626e+02,
    -0.93321305264302278729567221706e+01,
    0.15697238121770843886131091075e+02,
    -0.31139403219565177677282850411e+02,
    -0.93529243588444783865713862664e+01,
    0.35816841486394083752465898540e+02,
];
const D6: [f64; 12] = [
    0.19985053242002433820987653617e+02,
    -0.38703730874935176555105901742e+03,
    -0.18917813819516756882830838328e+03,
    0.52780815920542364900561016686e+03,
    -0.11573902539959630126141871134e+02,
    0.68812326946963000169666922661e+01,
    -0.10006050966910838403183860980e+01,
    0.77771377980534432092869265740e+00,
    -0.27782057523535084065932004339e+01,
    -0.60196695231264120758267380846e+02,
    0.84320405506677161018159903784e+02,
    0.11992291136182789328035130030e+02,
];
const D7: [f64; 12] = [
    -0.25693933462703749003312586129e+02,
    -0.15418974869023643374053993627e+03,
    -0.23152937917604549567536039109e+03,
    0.35763911791061412378285349910e+03,
    0.93405324183624310003907691704e+02,
    -0.37458323136451633156875139351e+02,
    0.10409964950896230045147246184e+03,
    0.29840293426660503123344363579e+02,
    -0.43533456590011143754432175058e+02,
    0.96324553959188282948394950600e+02,
    -0.39177261675615439165231486172e+02,
    -0.14972683625798562581422125276e+03,
];

/// Hairer's defaults for DOP853: no PI term (beta = 0), expo1 = 1/8, and a
/// narrower step-ratio band than DOPRI5 because one step spans more.
const CONTROL: Controller = Controller {
    beta: 0.0,
    expo1: 1.0 / 8.0,
    safe: 0.9,
    facmin: 0.333,
    facmax: 6.0,
};

/// |h lambda| from which DOP853 hands over to RODAS4. Not its stability
/// bound (6.1, dop853.f's test): its error estimate stops following the
/// error of a stiff component well before that. On the random sets of
/// tests/physics/tolerance.rs it accepted steps at h lambda ~ 2..6 whose error in w1
/// was 20 to 120 times the tolerance; beyond 1 the implicit pair is exact
/// enough and, at the tight tolerances DOP853 serves, not much dearer.
const HAND_OVER_AT: f64 = 1.0;

/// |h lambda| where DOP853's stability region ends on the negative real
/// axis (dop853.f's 6.1): a restart whose first step lies beyond it starts
/// on RODAS4 at once.
const STABILITY_BOUND: f64 = 6.1;

/// Hairer's blended error estimate only below this |h lambda| of the trial
/// (from its last two stages, c11 = 0.857 and 1: near enough for the size
/// of J); above it the 5th-order estimate alone (see `step`).
const BLEND_BELOW: f64 = 0.5;

/// And only below this h times the fastest own rate of a component
/// (`common::own_rate`, the Jacobian's diagonal), asked where the blend
/// alone lets a step through: the stage estimate can miss a fast real
/// eigenvalue by a factor of ten.
const BLEND_BELOW_OWN_RATE: f64 = 1.0;

/// One accepted DOP853 step with its 7th-order dense output on `[t0, t0 + h]`.
/// Plain data.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Dense853<const N: usize> {
    pub t0: f64,
    pub h: f64,
    /// Hairer's `cont` vectors: y(t0 + s h) =
    /// r0 + s (r1 + (1-s) (r2 + s (r3 + (1-s) (r4 + s (r5 + (1-s) (r6 + s r7)))))).
    pub r: [SVector<f64, N>; 8],
}

// Its t1, eval, eval_component and eval_derivative_component, like the
// stepper's restart, unstarted and counted rhs call, are shared by the three
// pairs: `impl_dense_and_stepper!` in `super`.

/// The DOP853 stepper's whole state: plain data, so a snapshot is a copy.
/// Same fields and meaning as [`super::Dopri5`] (DOP853's PI beta is 0).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Dop853<const N: usize> {
    pub tol: Tolerance<N>,
    pub t: f64,
    pub y: SVector<f64, N>,
    /// f(t, y), reused as the first stage of the next step (FSAL).
    pub f: SVector<f64, N>,
    /// Step size, its bound, controller memory, work counters, stiffness watch.
    pub ctl: StepControl,
}

impl<const N: usize> Dop853<N> {
    /// See the module constants.
    pub const HAND_OVER_AT: f64 = HAND_OVER_AT;
    pub const STABILITY_BOUND: f64 = STABILITY_BOUND;


    /// Advance by one accepted step (rejected trials retried inside) and
    /// write it into `out`. Errors as for `Dopri5::step_into`; a NaN in the
    /// dense-output stages is also `NonFinite`, with the state left at the
    /// step start.
    pub fn step_into<Sys: OdeSystem<N>>(&mut self, sys: &Sys, out: &mut Dense853<N>) -> Result<(), StepError> {
        use common::{stage, stage_read};
        let t = self.t;
        let y = self.y;
        let k1 = self.f;
        // y and k1 get no check of their own (2 % of a plain run): they were
        // checked as the last step's solution and its rhs, and whatever else
        // set them, both enter this step's solution with a nonzero weight
        // (b1 != 0), whose check fails the step with the same error.
        // The fastest own rate at the step start, once it is asked.
        let mut rho: Option<f64> = None;
        // Stages 2 to 12 and 14 to 16 are read only by the right-hand side,
        // the error estimates only where they steer (among the read components).
        let read = Sys::STATES_READ;
        debug_assert!(common::steering_is_read(&self.tol, read), "a steering component the right-hand side does not read");
        loop {
            let h = self.ctl.trial(t)?;
            let k2 = self.rhs(sys, t + C2 * h, &stage_read(read, &y, h, [A21], [&k1]))?;
            let k3 = self.rhs(sys, t + C3 * h, &stage_read(read, &y, h, [A31, A32], [&k1, &k2]))?;
            let k4 = self.rhs(sys, t + C4 * h, &stage_read(read, &y, h, [A41, A43], [&k1, &k3]))?;
            let k5 = self.rhs(
                sys,
                t + C5 * h,
                &stage_read(read, &y, h, [A51, A53, A54], [&k1, &k3, &k4]),
            )?;
            let k6 = self.rhs(
                sys,
                t + C6 * h,
                &stage_read(read, &y, h, [A61, A64, A65], [&k1, &k4, &k5]),
            )?;
            let k7 = self.rhs(
                sys,
                t + C7 * h,
                &stage_read(read, &y, h, [A71, A74, A75, A76], [&k1, &k4, &k5, &k6]),
            )?;
            let k8 = self.rhs(
                sys,
                t + C8 * h,
                &stage_read(read, &y, h, [A81, A84, A85, A86, A87], [&k1, &k4, &k5, &k6, &k7]),
            )?;
            let k9 = self.rhs(
                sys,
                t + C9 * h,
                &stage_read(
                    read,
                    &y,
                    h,
                    [A91, A94, A95, A96, A97, A98],
                    [&k1, &k4, &k5, &k6, &k7, &k8],
                ),
            )?;
            let k10 = self.rhs(
                sys,
                t + C10 * h,
                &stage_read(
                    read,
                    &y,
                    h,
                    [A101, A104, A105, A106, A107, A108, A109],
                    [&k1, &k4, &k5, &k6, &k7, &k8, &k9],
                ),
            )?;
            let y11 = stage_read(
                read,
                &y,
                h,
                [A111, A114, A115, A116, A117, A118, A119, A1110],
                [&k1, &k4, &k5, &k6, &k7, &k8, &k9, &k10],
            );
            let k11 = self.rhs(sys, t + C11 * h, &y11)?;
            let t1 = t + h;
            let y12 = stage_read(
                read,
                &y,
                h,
                [A121, A124, A125, A126, A127, A128, A129, A1210, A1211],
                [&k1, &k4, &k5, &k6, &k7, &k8, &k9, &k10, &k11],
            );
            let k12 = self.rhs(sys, t1, &y12)?;
            let bsum = common::lin_comb(
                [B1, B6, B7, B8, B9, B10, B11, B12],
                [&k1, &k6, &k7, &k8, &k9, &k10, &k11, &k12],
            );
            let y1 = stage(&y, h, [1.0], [&bsum]);
            if !common::all_finite(&y1) {
                return Err(StepError::NonFinite { t });
            }

            // Hairer blends the 5th- and 3rd-order estimates, err5^2 /
            // sqrt(err5^2 + 0.01 err3^2): like err5 where that is trustworthy,
            // much smaller where err3 is large, on the premise that err5 then
            // overstates an 8th-order error that is asymptotically small. That
            // premise needs h lambda small: on a moderately stiff component (a
            // squirrel-cage curve near synchronous speed, a slip-ring tooth)
            // the blend let steps through whose error was 20 to 120 times the
            // tolerance (tests/physics/tolerance.rs). There err5 stands alone.
            // The stage estimate of h lambda can miss such a component by a
            // factor of ten (it is slaved to the slow ones, so the stage
            // differences hardly point along it): where the blend alone
            // would accept, the Jacobian's diagonal decides.
            let e3 = bsum - common::lin_comb_read(read, [BHH1, BHH2, BHH3], [&k1, &k9, &k12]);
            let e5 = common::lin_comb_read(
                read,
                [ER1, ER6, ER7, ER8, ER9, ER10, ER11, ER12],
                [&k1, &k6, &k7, &k8, &k9, &k10, &k11, &k12],
            );
            let (s5, n) = common::sum_sq(&self.tol, &e5, &y, &y1);
            let h_lambda_trial = common::h_lambda(&self.tol, h, &k12, &k11, &y12, &y11);
            let err5 = h.abs() * (s5 / n.max(1) as f64).sqrt();
            // A linear mode knows its spectral radius exactly. The stage
            // estimate measures it in the error weights' norm, in which an
            // oscillation's rate swings with its phase: the deck swinging
            // against the held brake (sqrt(k / J2) = 4.6 /s) from 0.07 to
            // 1.5 at one step size of the default braking run at 1e-10, and
            // at each swing above the limit the error jumped a hundredfold
            // to err5 and the step was rejected (38 rejections in the hold,
            // now none; the constant brake's 41; engine test
            // `the_deck_swinging_against_a_held_brake_takes_no_rejected_step`).
            // Where h times the exact radius is below the limit, the blend
            // stands. Not the other way round: the exact radius alone, where
            // the stage estimate is lower, took err5 on steps the blend
            // judges now (the plain case +1.4 % at 1e-10, no seed of the
            // tolerance test the better for it).
            let spectral = *self.ctl.spectral_radius.get_or_insert_with(|| sys.spectral_radius());
            let h_lambda_blend = spectral.map_or(h_lambda_trial, |rho| h_lambda_trial.min(h.abs() * rho));
            let err = if n == 0 {
                0.0
            } else if h_lambda_blend >= BLEND_BELOW {
                err5
            } else {
                let (s3, _) = common::sum_sq(&self.tol, &e3, &y, &y1);
                let deno = s5 + 0.01 * s3;
                let deno = if deno <= 0.0 { 1.0 } else { deno };
                let blended = h.abs() * s5 * (1.0 / (n as f64 * deno)).sqrt();
                // Not asked where the mode's bound on the rate decides already.
                if blended <= 1.0 && err5 > 1.0 && h.abs() * self.ctl.rate_bound >= BLEND_BELOW_OWN_RATE {
                    let rho = *rho.get_or_insert_with(|| sys.own_rate(&self.tol, t, &y, &k1));
                    if h.abs() * rho >= BLEND_BELOW_OWN_RATE { err5 } else { blended }
                } else {
                    blended
                }
            };

            if self.ctl.judge(&CONTROL, err, h) {
                    let k13 = self.rhs(sys, t1, &y1)?;
                    self.ctl.stay_within_reach(sys, (&y, &k1), (&y1, &k13));
                    // Hairer's stiffness test: k13 - k12 = f(y1) - f(y12) ~ J (y1 - y12).
                    let h_lambda = if self.ctl.stiffness_test_due() {
                        common::h_lambda(&self.tol, h, &k13, &k12, &y1, &y12)
                    } else {
                        0.0
                    };
                    // The own rate, where it was asked, counts as well.
                    let h_lambda = rho.map_or(h_lambda, |rho| h_lambda.max(h.abs() * rho));
                    self.ctl.watch_explicit(h_lambda, HAND_OVER_AT);
                    let ydiff = y1 - y;
                    let bspl = k1 * h - ydiff;
                    let base = [&k1, &k6, &k7, &k8, &k9, &k10, &k11, &k12];
                    let part = |d: &[f64; 12]| {
                        common::lin_comb([d[0], d[1], d[2], d[3], d[4], d[5], d[6], d[7]], base)
                    };
                    let (p4, p5, p6, p7) = (part(&D4), part(&D5), part(&D6), part(&D7));
                    let k14 = self.rhs(
                        sys,
                        t + C14 * h,
                        &stage_read(
                            read,
                            &y,
                            h,
                            [A141, A147, A148, A149, A1410, A1411, A1412, A1413],
                            [&k1, &k7, &k8, &k9, &k10, &k11, &k12, &k13],
                        ),
                    )?;
                    let k15 = self.rhs(
                        sys,
                        t + C15 * h,
                        &stage_read(
                            read,
                            &y,
                            h,
                            [A151, A156, A157, A158, A1511, A1512, A1513, A1514],
                            [&k1, &k6, &k7, &k8, &k11, &k12, &k13, &k14],
                        ),
                    )?;
                    let k16 = self.rhs(
                        sys,
                        t + C16 * h,
                        &stage_read(
                            read,
                            &y,
                            h,
                            [A161, A166, A167, A168, A169, A1613, A1614, A1615],
                            [&k1, &k6, &k7, &k8, &k9, &k13, &k14, &k15],
                        ),
                    )?;
                    let tail = [&k13, &k14, &k15, &k16];
                    let fin = |p: &SVector<f64, N>, d: &[f64; 12]| {
                        stage(p, 1.0, [d[8], d[9], d[10], d[11]], tail) * h
                    };
                    let r = [
                        y,
                        ydiff,
                        bspl,
                        ydiff - k13 * h - bspl,
                        fin(&p4, &D4),
                        fin(&p5, &D5),
                        fin(&p6, &D6),
                        fin(&p7, &D7),
                    ];
                    self.t = t1;
                    self.y = y1;
                    self.f = k13;
                    *out = Dense853 { t0: t, h, r };
                    return Ok(());
            }
            // A rejected trial has no f(y1): the last two stages serve.
            self.ctl.watch_rejected(sys, &self.tol, t, &y, &k1, h, h_lambda_trial, HAND_OVER_AT);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::solver::roots::bracketed_root;
    use crate::solver::{DenseOutput, Dopri5, Stats, Stepper};
    use std::f64::consts::{FRAC_PI_2, PI};

    use crate::solver::fixtures::*;

    #[test]
    fn steps_end_within_half_the_reach_at_their_ends() {
        // Held to half the reach where they start, the steps toward the
        // pole end at the reach (ratio 1); the shrink of the last step
        // carried on holds them near half of it.
        let worst = step_over_reach_at_its_end::<Dop853<1>>();
        assert!(worst < 0.62, "a step ended at {worst:.2} of the reach at its end");
    }

    #[test]
    fn a_run_restored_where_the_reach_cuts_its_steps_goes_on_alike() {
        // Fails if the restored controller took the reach at its start as
        // unbounded instead of asking it again (tried).
        assert_restored_toward_the_pole_goes_on_alike::<Dop853<1>>();
    }

    #[test]
    fn tableau_is_consistent_and_8th_order_on_quadrature() {
        let rows: [(f64, &[f64]); 14] = [
            (C2, &[A21]),
            (C3, &[A31, A32]),
            (C4, &[A41, A43]),
            (C5, &[A51, A53, A54]),
            (C6, &[A61, A64, A65]),
            (C7, &[A71, A74, A75, A76]),
            (C8, &[A81, A84, A85, A86, A87]),
            (C9, &[A91, A94, A95, A96, A97, A98]),
            (C10, &[A101, A104, A105, A106, A107, A108, A109]),
            (C11, &[A111, A114, A115, A116, A117, A118, A119, A1110]),
            (
                1.0,
                &[A121, A124, A125, A126, A127, A128, A129, A1210, A1211],
            ),
            (C14, &[A141, A147, A148, A149, A1410, A1411, A1412, A1413]),
            (C15, &[A151, A156, A157, A158, A1511, A1512, A1513, A1514]),
            (C16, &[A161, A166, A167, A168, A169, A1613, A1614, A1615]),
        ];
        for (i, (c, a)) in rows.iter().enumerate() {
            assert!((a.iter().sum::<f64>() - c).abs() < 1e-13, "row {}", i + 2);
        }
        // Stages 1, 6..12 carry the weights.
        let c = [0.0, C6, C7, C8, C9, C10, C11, 1.0];
        let b = [B1, B6, B7, B8, B9, B10, B11, B12];
        let er = [ER1, ER6, ER7, ER8, ER9, ER10, ER11, ER12];
        for k in 1..=8 {
            let q: f64 = (0..8).map(|i| b[i] * c[i].powi(k - 1)).sum();
            assert!((q - 1.0 / k as f64).abs() < 1e-13, "b order {k}: {q}");
        }
        for k in 1..=5 {
            let q: f64 = (0..8).map(|i| (b[i] - er[i]) * c[i].powi(k - 1)).sum();
            assert!(
                (q - 1.0 / k as f64).abs() < 1e-13,
                "5th-order weights, order {k}: {q}"
            );
        }
        let (c3, bh) = ([0.0, C9, 1.0], [BHH1, BHH2, BHH3]);
        for k in 1..=3 {
            let q: f64 = (0..3).map(|i| bh[i] * c3[i].powi(k - 1)).sum();
            assert!(
                (q - 1.0 / k as f64).abs() < 1e-13,
                "3rd-order weights, order {k}: {q}"
            );
        }
    }

    /// Error after one period of the oscillator (w = 1) with `n` equal steps:
    /// loose tolerance and h_max = h keep the controller out of the way.
    fn fixed_step_errors<S: Stepper<2>>(n: usize) -> (f64, f64) {
        let sys = Oscillator { w: 1.0 };
        let h = 2.0 * PI / n as f64;
        let mut s = S::restart(
            tol(1e3, 1e3),
            &sys,
            0.0,
            osc_exact(1.0, 0.0),
            h,
            Some(h),
            Stats::default(),
        );
        let mut dense: f64 = 0.0;
        for _ in 0..n {
            s.set_h(h);
            let d = s.step(&sys).unwrap();
            let tm = 0.5 * (d.t0() + d.t1());
            dense = dense.max(osc_rel_err(1.0, tm, &d.eval(tm)));
        }
        (osc_rel_err(1.0, s.t(), &s.y()), dense)
    }

    #[test]
    fn convergence_orders_of_both_pairs() {
        // Halving h must divide the error by 2^p: this tests every tableau
        // entry at once, against the exact solution only.
        let (a8, a8d) = fixed_step_errors::<Dop853<2>>(12);
        let (b8, b8d) = fixed_step_errors::<Dop853<2>>(24);
        let (a5, a5d) = fixed_step_errors::<Dopri5<2>>(40);
        let (b5, b5d) = fixed_step_errors::<Dopri5<2>>(80);
        let (p8, p8d) = ((a8 / b8).log2(), (a8d / b8d).log2());
        let (p5, p5d) = ((a5 / b5).log2(), (a5d / b5d).log2());
        eprintln!("observed orders: DOP853 step {p8:.2} dense {p8d:.2} ({a8:.1e}->{b8:.1e}); DOPRI5 step {p5:.2} dense {p5d:.2} ({a5:.1e}->{b5:.1e})");
        assert!((7.5..9.0).contains(&p8), "DOP853 order {p8}");
        assert!((4.6..5.6).contains(&p5), "DOPRI5 order {p5}");
        // Interior points: the global error (order p) dominates once the
        // interpolant's local error (order 7+1 resp. 4+1) is below it.
        assert!(p8d > 6.5, "DOP853 dense order {p8d}");
        assert!(p5d > 4.0, "DOPRI5 dense order {p5d}");
    }

    #[test]
    fn exponential_decay() {
        for rel in [1e-6, 1e-10] {
            let mut s = Dop853::restart(
                tol(rel, rel),
                &Decay,
                0.0,
                SVector::<f64, 1>::new(1.0),
                f64::INFINITY,
                None,
                Stats::default(),
            );
            integrate(&mut s, &Decay, 5.0, |_| {});
            let err = (s.y[0] - (-5.0f64).exp()).abs() / (-5.0f64).exp();
            assert!(err < 100.0 * rel, "rel {rel}: err {err}");
            assert_eq!(s.t, 5.0);
        }
    }

    #[test]
    fn harmonic_oscillator_many_periods() {
        for rel in [1e-6, 1e-10] {
            let (err, dense, st) = run_oscillator::<Dop853<2>>(rel, 20.0);
            eprintln!("dop853 oscillator 20 periods rel {rel:e}: max node err {err:.3e}, max dense err {dense:.3e}, rhs {} acc {} rej {}",
                st.rhs_evals, st.accepted, st.rejected);
            assert!(err < 100.0 * rel, "rel {rel}: err {err}");
        }
    }

    #[test]
    fn dense_output_matches_exact_solution_inside_steps() {
        for rel in [1e-6, 1e-10] {
            let (node, dense, _) = run_oscillator::<Dop853<2>>(rel, 5.0);
            assert!(
                dense < 10.0 * node.max(rel),
                "rel {rel}: dense {dense} vs nodes {node}"
            );
        }
        let w = 2.0 * PI;
        let sys = Oscillator { w };
        let mut s = Dop853::restart(
            tol(1e-8, 1e-8),
            &sys,
            0.0,
            osc_exact(w, 0.0),
            0.2,
            None,
            Stats::default(),
        );
        let (y0, f0) = (s.y, s.f);
        let d = s.step(&sys).unwrap();
        assert_eq!(d.eval(d.t0), y0);
        assert!((d.eval(d.t1()) - s.y).amax() < 1e-15);
        for i in 0..2 {
            // The interpolant is C1 across steps: its slope is f at both ends.
            assert!((d.eval_derivative_component(i, d.t0) - f0[i]).abs() < 1e-12);
            assert!((d.eval_derivative_component(i, d.t1()) - s.f[i]).abs() < 1e-12);
            for th in [0.0, 0.3, 0.7, 1.0] {
                let t = d.t0 + th * d.h;
                assert!((d.eval_component(i, t) - d.eval(t)[i]).abs() < 1e-15);
            }
        }
        assert!(d.eval_component(5, d.t0).is_nan());
        assert!(d.eval_derivative_component(5, d.t0).is_nan());
    }

    #[test]
    fn too_large_first_step_is_rejected_and_retried() {
        let w = 2.0 * PI;
        let sys = Oscillator { w };
        let mut s = Dop853::restart(
            tol(1e-10, 1e-10),
            &sys,
            0.0,
            osc_exact(w, 0.0),
            f64::INFINITY,
            Some(1.0),
            Stats::default(),
        );
        let d = s.step(&sys).unwrap();
        assert!(s.ctl.stats.rejected >= 1);
        assert!(d.h < 1.0);
        assert!(s.ctl.h <= d.h, "h grew after rejection: {} > {}", s.ctl.h, d.h);
        assert!(osc_rel_err(w, s.t, &s.y) < 1e-9);
        assert_eq!(
            s.ctl.stats.rhs_evals,
            1 + 11 * (s.ctl.stats.accepted + s.ctl.stats.rejected) + 4 * s.ctl.stats.accepted
        );
    }

    #[test]
    fn step_count_drops_as_tolerance_loosens() {
        let mut prev = u64::MAX;
        let mut counts = Vec::new();
        for rel in [1e-13, 1e-11, 1e-9, 1e-7, 1e-5] {
            let (_, _, st) = run_oscillator::<Dop853<2>>(rel, 3.0);
            counts.push(st.accepted);
            assert!(
                st.accepted < prev,
                "rel {rel}: {} steps after {prev}",
                st.accepted
            );
            prev = st.accepted;
        }
        // 8th order: 100x looser should cut the steps by about 100^(1/8) = 1.8.
        let ratio = counts[1] as f64 / counts[2] as f64;
        assert!(
            (1.4..2.4).contains(&ratio),
            "step ratio {ratio} for {counts:?}"
        );
    }

    #[test]
    fn first_zero_of_cos_from_dense_output() {
        let sys = Oscillator { w: 1.0 };
        let mut s = Dop853::restart(
            tol(1e-12, 1e-12),
            &sys,
            0.0,
            osc_exact(1.0, 0.0),
            f64::INFINITY,
            None,
            Stats::default(),
        );
        loop {
            let x0 = s.y[0];
            let d = s.step(&sys).unwrap();
            if x0 > 0.0 && s.y[0] <= 0.0 {
                let t = bracketed_root(|t| d.eval_component(0, t), d.t0, d.t1(), x0, s.y[0]);
                assert!(
                    (t - FRAC_PI_2).abs() < 1e-12,
                    "zero at {t}, off by {:e}",
                    t - FRAC_PI_2
                );
                break;
            }
            assert!(s.t < 3.0);
        }
    }

    #[test]
    fn stats_add_up() {
        let w = 2.0 * PI;
        let sys = Oscillator { w };
        let carried = Stats {
            rhs_evals: 7,
            accepted: 2,
            rejected: 1,
        };
        let mut s = Dop853::restart(
            tol(1e-9, 1e-9),
            &sys,
            0.0,
            osc_exact(w, 0.0),
            f64::INFINITY,
            None,
            carried,
        );
        assert_eq!(s.ctl.stats.rhs_evals, 9);
        integrate(&mut s, &sys, 4.0, |_| {});
        let (acc, rej) = (s.ctl.stats.accepted - 2, s.ctl.stats.rejected - 1);
        assert_eq!(s.ctl.stats.rhs_evals, 9 + 11 * (acc + rej) + 4 * acc);
    }

    /// Constant solution, but f is NaN only where a dense-output stage looks
    /// (c14 = 0.1 of a unit step): the trial passes, the dense stage fails.
    struct NanAtDenseStage;
    impl OdeSystem<1> for NanAtDenseStage {
        fn rhs(&self, t: f64, _y: &SVector<f64, 1>) -> SVector<f64, 1> {
            SVector::<f64, 1>::new(if t > 0.09 && t < 0.11 { f64::NAN } else { 0.0 })
        }
    }
    struct NanAfter(f64);
    impl OdeSystem<1> for NanAfter {
        fn rhs(&self, t: f64, y: &SVector<f64, 1>) -> SVector<f64, 1> {
            if t > self.0 {
                SVector::<f64, 1>::new(f64::INFINITY)
            } else {
                -y
            }
        }
    }

    #[test]
    fn non_finite_rhs_is_an_error_and_leaves_the_state() {
        let mut s = Dop853::restart(
            tol(1e-6, 1e-6),
            &NanAtDenseStage,
            0.0,
            SVector::<f64, 1>::new(1.0),
            1.0,
            Some(1.0),
            Stats::default(),
        );
        let before = s;
        assert_eq!(
            s.step(&NanAtDenseStage),
            Err(StepError::NonFinite { t: 0.0 })
        );
        assert_eq!(
            (s.t, s.y, s.f, s.ctl.h),
            (before.t, before.y, before.f, before.ctl.h)
        );

        let sys = NanAfter(0.5);
        let mut s = Dop853::restart(
            tol(1e-6, 1e-6),
            &sys,
            0.0,
            SVector::<f64, 1>::new(1.0),
            0.1,
            Some(0.1),
            Stats::default(),
        );
        let mut last = s;
        loop {
            match s.step(&sys) {
                Ok(_) => last = s,
                Err(e) => {
                    assert_eq!(e, StepError::NonFinite { t: last.t });
                    assert_eq!((s.t, s.y, s.f), (last.t, last.y, last.f));
                    break;
                }
            }
            assert!(s.t < 1.0, "inf never noticed");
        }
        let mut s = Dop853::restart(
            tol(1e-6, 1e-6),
            &Decay,
            0.0,
            SVector::<f64, 1>::new(f64::NAN),
            1.0,
            None,
            Stats::default(),
        );
        assert_eq!(s.step(&Decay), Err(StepError::NonFinite { t: 0.0 }));
    }

    #[test]
    fn garbage_tolerance_and_h_end_in_underflow() {
        let mut s = Dop853::restart(
            tol(f64::NAN, f64::NAN),
            &Decay,
            1.0,
            SVector::<f64, 1>::new(1.0),
            1.0,
            Some(0.1),
            Stats::default(),
        );
        assert!(matches!(s.step(&Decay), Err(StepError::StepSizeUnderflow { t, .. }) if t == 1.0));
        let mut s = Dop853::restart(
            tol(1e-6, 1e-6),
            &Decay,
            0.0,
            SVector::<f64, 1>::new(1.0),
            -3.0,
            Some(f64::INFINITY),
            Stats::default(),
        );
        assert!(s.ctl.h > 0.0 && s.ctl.h.is_finite() && s.ctl.h_max == f64::INFINITY);
        s.ctl.h = 0.0;
        assert!(matches!(
            s.step(&Decay),
            Err(StepError::StepSizeUnderflow { .. })
        ));
    }

    #[test]
    fn h_max_bounds_every_step() {
        let mut s = Dop853::restart(
            tol(1e-4, 1e-4),
            &Decay,
            0.0,
            SVector::<f64, 1>::new(1.0),
            0.05,
            Some(1.0),
            Stats::default(),
        );
        integrate(&mut s, &Decay, 2.0, |d| {
            assert!(d.h <= 0.05 * (1.0 + 1e-15))
        });
    }

    /// Generic over the dense type: what a peak search written once would do.
    fn peak_of_x<D: DenseOutput<2>>(d: &D) -> Option<f64> {
        let (a, b) = (d.t0(), d.t1());
        let (ga, gb) = (
            d.eval_derivative_component(0, a),
            d.eval_derivative_component(0, b),
        );
        (ga > 0.0 && gb <= 0.0)
            .then(|| bracketed_root(|t| d.eval_derivative_component(0, t), a, b, ga, gb))
    }

    #[test]
    fn generic_peak_search_on_both_dense_types() {
        // x = cos(t - 1) peaks at t = 1 (and 1 + 2 pi).
        let sys = Oscillator { w: 1.0 };
        let y0 = SVector::<f64, 2>::new(1.0f64.cos(), 1.0f64.sin());
        let mut a = Dopri5::restart(
            tol(1e-10, 1e-10),
            &sys,
            0.0,
            y0,
            f64::INFINITY,
            None,
            Stats::default(),
        );
        let mut b = Dop853::restart(
            tol(1e-10, 1e-10),
            &sys,
            0.0,
            y0,
            f64::INFINITY,
            None,
            Stats::default(),
        );
        let (mut pa, mut pb) = (None, None);
        integrate(&mut a, &sys, 2.0, |d| pa = pa.or(peak_of_x(d)));
        integrate(&mut b, &sys, 2.0, |d| pb = pb.or(peak_of_x(d)));
        let (pa, pb) = (pa.unwrap(), pb.unwrap());
        assert!((pa - 1.0).abs() < 1e-7, "dopri5 peak at {pa}");
        assert!((pb - 1.0).abs() < 1e-9, "dop853 peak at {pb}");
    }

    #[test]
    fn dop853_beats_dopri5_at_tight_tolerance() {
        // 10 periods at rel 1e-10: DOPRI5's achieved error is the bar; DOP853
        // gets the loosest tolerance on a grid that still meets that bar.
        let (err5, _, st5) = run_oscillator::<Dopri5<2>>(1e-10, 10.0);
        let mut best = None;
        for rel in [
            1e-10, 1.2e-10, 1.5e-10, 2e-10, 5e-10, 1e-9, 5e-9, 1e-8, 5e-8,
        ] {
            let (err8, _, st8) = run_oscillator::<Dop853<2>>(rel, 10.0);
            eprintln!(
                "  dop853 rel {rel:e}: err {err8:.3e}, rhs {}",
                st8.rhs_evals
            );
            if err8 <= err5 {
                best = Some((rel, err8, st8));
            }
        }
        let (err8_same, _, st8_same) = run_oscillator::<Dop853<2>>(1e-10, 10.0);
        let (rel8, err8, st8) = best.expect("DOP853 never as accurate as DOPRI5");
        eprintln!("oscillator 10 periods: DOPRI5 rel 1e-10: err {err5:.3e} with {} rhs evals ({} acc, {} rej)",
            st5.rhs_evals, st5.accepted, st5.rejected);
        eprintln!("                       DOP853 rel 1e-10: err {err8_same:.3e} with {} rhs evals ({} acc, {} rej)",
            st8_same.rhs_evals, st8_same.accepted, st8_same.rejected);
        eprintln!("                       DOP853 rel {rel8:e} (same error): err {err8:.3e} with {} rhs evals",
            st8.rhs_evals);
        assert!(
            err8_same <= err5,
            "at equal tolerance DOP853 is less accurate"
        );
        assert!((st8_same.rhs_evals as f64) < 0.6 * st5.rhs_evals as f64);
        assert!((st8.rhs_evals as f64) < 0.5 * st5.rhs_evals as f64);
    }
}
