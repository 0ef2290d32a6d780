//! Pieces shared by the pairs: stage arithmetic, the weighted norm, Hairer's
//! initial step guess and stiffness estimate.
//!
//! Everything here works on `SVector`s by value with index loops over
//! `const N`, so it stays on the stack and the compiler can unroll it.

use super::{OdeSystem, Stats, Tolerance};
use nalgebra::SVector;

/// `y + h * sum_j c[j] k[j]` in a single pass: chaining nalgebra operators
/// would build one temporary per term.
#[inline(always)]
pub(crate) fn stage<const N: usize, const M: usize>(
    y: &SVector<f64, N>,
    h: f64,
    c: [f64; M],
    k: [&SVector<f64, N>; M],
) -> SVector<f64, N> {
    stage_read(N, y, h, c, k)
}

/// `stage` for a stage that only the right-hand side reads: its first
/// `read` components (`OdeSystem::STATES_READ`); the rest, quadratures
/// that no right-hand side reads, stay those of `y`. A solution point,
/// which is kept, dense-interpolated and reported, needs `stage`.
#[inline(always)]
pub(crate) fn stage_read<const N: usize, const M: usize>(
    read: usize,
    y: &SVector<f64, N>,
    h: f64,
    c: [f64; M],
    k: [&SVector<f64, N>; M],
) -> SVector<f64, N> {
    let mut out = *y;
    for i in 0..read.min(N) {
        out[i] += h * sum_of_products(&c, &k, i);
    }
    out
}

/// Whether every steering component is among the first `read`: what
/// `stage_read` and `lin_comb_read` take for granted (checked in debug
/// builds by the pairs).
pub(crate) fn steering_is_read<const N: usize>(tol: &Tolerance<N>, read: usize) -> bool {
    (0..N).all(|i| !tol.in_norm[i] || i < read)
}

/// `sum_j c[j] k[j][i]`, from the first term: a sum started at 0.0 costs an
/// addition per component that the compiler may not drop (0.0 + -0.0 is
/// +0.0), every stage of every step. The same value except for the sign
/// of a zero sum.
#[inline(always)]
fn sum_of_products<const N: usize, const M: usize>(c: &[f64; M], k: &[&SVector<f64, N>; M], i: usize) -> f64 {
    let mut s = c[0] * k[0][i];
    for j in 1..M {
        s += c[j] * k[j][i];
    }
    s
}

/// `sum_j c[j] k[j]`, for error estimates and dense-output coefficients.
#[inline(always)]
pub(crate) fn lin_comb<const N: usize, const M: usize>(
    c: [f64; M],
    k: [&SVector<f64, N>; M],
) -> SVector<f64, N> {
    lin_comb_read(N, c, k)
}

/// `lin_comb` for an error estimate, which steers only through read
/// components: the first `read`, the rest zero.
#[inline(always)]
pub(crate) fn lin_comb_read<const N: usize, const M: usize>(
    read: usize,
    c: [f64; M],
    k: [&SVector<f64, N>; M],
) -> SVector<f64, N> {
    let mut out = SVector::<f64, N>::zeros();
    for i in 0..read.min(N) {
        out[i] = sum_of_products(&c, &k, i);
    }
    out
}

#[inline(always)]
pub(crate) fn all_finite<const N: usize>(v: &SVector<f64, N>) -> bool {
    // x * 0 is +-0 for a finite x and NaN for an infinite or NaN one, and a
    // sum of zeros never overflows: one compare for the vector, and the
    // products and sums pair up in SIMD registers (hot: every stage, about
    // 8 % of a plain run; this form is 0.9 % cheaper than is_finite's masks).
    let mut lanes = [0.0f64; 2];
    for i in 0..N {
        lanes[i % 2] += v[i] * 0.0;
    }
    lanes[0] + lanes[1] == 0.0
}

/// Below this |h| the step no longer changes t by more than a few ulps, so
/// the controller has given up; `tiny` keeps the test meaningful at t = 0.
#[inline(always)]
pub(crate) fn step_underflows(t: f64, h: f64) -> bool {
    // A NaN h counts as underflow too: there is no step to take.
    h.is_nan() || h.abs() <= 16.0 * f64::EPSILON * t.abs().max(f64::MIN_POSITIVE)
}

/// `h_max` as given, except that nonsense (NaN, zero, negative) means
/// "no bound" rather than a bound that would stall the stepper.
#[inline]
pub(crate) fn sanitize_h_max(h_max: f64) -> f64 {
    if h_max > 0.0 {
        h_max
    } else {
        f64::INFINITY
    }
}

/// `(e_i / s_i)^2` with `s_i = abs_i + rel * max(|y_i|, |z_i|)`. A zero error
/// on a zero scale (abs = 0 at y = 0) counts as zero: it is an exact step,
/// not a NaN rejection. A NaN scale (garbage tolerance) stays NaN even for a
/// zero error, so such a tolerance fails every step instead of passing some.
#[inline(always)]
fn scaled_sq<const N: usize>(tol: &Tolerance<N>, i: usize, e: f64, y: f64, z: f64) -> f64 {
    let sk = tol.abs[i] + tol.rel * y.abs().max(z.abs());
    if e == 0.0 && sk == 0.0 {
        return 0.0;
    }
    let r = e / sk;
    r * r
}

/// Sum over the steering components of `(e_i / s_i)^2`, and how many there were.
#[inline(always)]
pub(crate) fn sum_sq<const N: usize>(
    tol: &Tolerance<N>,
    e: &SVector<f64, N>,
    y: &SVector<f64, N>,
    z: &SVector<f64, N>,
) -> (f64, usize) {
    let mut s = 0.0;
    let mut n = 0;
    for i in 0..N {
        if tol.in_norm[i] {
            s += scaled_sq(tol, i, e[i], y[i], z[i]);
            n += 1;
        }
    }
    (s, n)
}

/// Root-mean-square of the scaled error over the steering components. With
/// no steering component nothing can fail, so the norm is zero.
#[inline(always)]
pub(crate) fn rms<const N: usize>(
    tol: &Tolerance<N>,
    e: &SVector<f64, N>,
    y: &SVector<f64, N>,
    z: &SVector<f64, N>,
) -> f64 {
    let (s, n) = sum_sq(tol, e, y, z);
    if n == 0 {
        0.0
    } else {
        (s / n as f64).sqrt()
    }
}

/// |h lambda| from two stages at the same time, Hairer's stiffness test:
/// `h |f(a) - f(b)| / |a - b|` over the steering components, an estimate of
/// h times the dominant eigenvalue of the Jacobian. Zero when a = b.
#[inline(always)]
pub(crate) fn h_lambda<const N: usize>(
    tol: &Tolerance<N>,
    h: f64,
    fa: &SVector<f64, N>,
    fb: &SVector<f64, N>,
    a: &SVector<f64, N>,
    b: &SVector<f64, N>,
) -> f64 {
    let (mut num, mut den) = (0.0, 0.0);
    for i in 0..N {
        if tol.in_norm[i] {
            let (df, dy) = (fa[i] - fb[i], a[i] - b[i]);
            num += df * df;
            den += dy * dy;
        }
    }
    if den > 0.0 {
        h.abs() * (num / den).sqrt()
    } else {
        0.0
    }
}

/// `h |J|`: h times the row-sum norm of the Jacobian over the steering
/// components, a cheap upper bound on h times its spectral radius.
pub(crate) fn h_norm<const N: usize>(tol: &Tolerance<N>, h: f64, jac: &nalgebra::SMatrix<f64, N, N>) -> f64 {
    let mut rho: f64 = 0.0;
    for i in (0..N).filter(|&i| tol.in_norm[i]) {
        let row: f64 = (0..N).filter(|&j| tol.in_norm[j]).map(|j| jac[(i, j)].abs()).sum();
        rho = rho.max(row);
    }
    h.abs() * rho
}

/// A bound on the spectral radius of df/dy from its square: `sqrt(|D^-1 J^2 D|)`
/// (row sums over the steering components, `D` the error weights at `y`).
/// Unlike `|J|` it does not mix the units of the components (an undamped
/// oscillator gives exactly its omega, whatever the scales), and unlike
/// Hairer's stage estimate it sees a fast real eigenvalue whose component
/// is slaved to the others (the stage differences then hardly point along it).
pub(crate) fn spectral_bound<const N: usize>(tol: &Tolerance<N>, jac: &nalgebra::SMatrix<f64, N, N>, y: &SVector<f64, N>) -> f64 {
    let weights = tol.weights_at(y);
    let weight = |i: usize| weights[i];
    let mut rho2: f64 = 0.0;
    for i in (0..N).filter(|&i| tol.in_norm[i]) {
        let mut row = 0.0;
        for j in (0..N).filter(|&j| tol.in_norm[j]) {
            let jj: f64 = (0..N).map(|k| jac[(i, k)] * jac[(k, j)]).sum();
            row += (jj * weight(j)).abs();
        }
        rho2 = rho2.max(row / weight(i));
    }
    rho2.sqrt()
}

/// The fastest rate at which a steering component relaxes (or grows) on its
/// own: `max |J_ii|`. The same in any units (the diagonal of `D^-1 J D` is
/// J's own), and blind to an oscillation (whose rates sit off the
/// diagonal): it sees the fast real eigenvalue of a component slaved to its
/// own equation, a steep drive or brake curve, which Hairer's stage
/// estimate misses (the stage differences hardly point along it).
pub(crate) fn own_rate<const N: usize>(tol: &Tolerance<N>, diagonal: &SVector<f64, N>) -> f64 {
    (0..N).filter(|&i| tol.in_norm[i]).map(|i| diagonal[i].abs()).fold(0.0, f64::max)
}

/// Every pair's first check: a step from a non-finite state or derivative
/// cannot be taken (`NonFinite` at the step start, nothing changed).
#[inline(always)]
pub(crate) fn check_start<const N: usize>(t: f64, y: &SVector<f64, N>, f: &SVector<f64, N>) -> Result<(), super::StepError> {
    if all_finite(y) && all_finite(f) {
        Ok(())
    } else {
        Err(super::StepError::NonFinite { t })
    }
}

/// One counted rhs call with the finiteness check every stage needs; a
/// failure reports `t_step`, the start of the step.
#[inline(always)]
pub(crate) fn checked_rhs<const N: usize>(
    sys: &impl OdeSystem<N>,
    stats: &mut Stats,
    t: f64,
    y: &SVector<f64, N>,
    t_step: f64,
) -> Result<SVector<f64, N>, super::StepError> {
    stats.rhs_evals += 1;
    let k = sys.rhs(t, y);
    if all_finite(&k) {
        Ok(k)
    } else {
        Err(super::StepError::NonFinite { t: t_step })
    }
}

#[allow(clippy::too_many_arguments)] // mirrors HINIT's argument list; private
pub(crate) fn hinit<const N: usize>(
    sys: &impl OdeSystem<N>,
    tol: &Tolerance<N>,
    t: f64,
    y: &SVector<f64, N>,
    f0: &SVector<f64, N>,
    order: i32,
    h_max: f64,
    stats: &mut Stats,
) -> f64 {
    let (dnf, n) = sum_sq(tol, f0, y, y);
    let (dny, _) = sum_sq(tol, y, y, y);
    let n = (n.max(1)) as f64;
    let (dnf, dny) = (dnf / n, dny / n);
    let mut h = if dnf <= 1e-10 || dny <= 1e-10 {
        1e-6
    } else {
        (dny / dnf).sqrt() * 0.01
    };
    h = h.min(h_max);
    if h.is_nan() || h <= 0.0 {
        h = 1e-6_f64.min(h_max);
    }
    let y1 = stage(y, h, [1.0], [f0]);
    stats.rhs_evals += 1;
    let f1 = sys.rhs(t + h, &y1);
    let (d2, _) = sum_sq(tol, &(f1 - f0), y, y);
    let der2 = (d2 / n).sqrt() / h;
    // max/min ignore a NaN argument: a failing probe falls back to the other terms.
    let der12 = der2.abs().max(dnf.sqrt());
    let h1 = if der12 <= 1e-15 {
        1e-6_f64.max(h * 1e-3)
    } else {
        (0.01 / der12).powf(1.0 / order as f64)
    };
    let h = (100.0 * h).min(h1).min(h_max);
    if h > 0.0 && h.is_finite() {
        h
    } else {
        1e-6_f64.min(h_max)
    }
}

/// Value and time derivative of Hairer's nested continuous-output form
/// `r0 + th (r1 + (1-th) (r2 + th (r3 + (1-th) (...))))`, evaluated from the
/// inside out; `coef(k)` yields r_k. Shared by the 5- and 8-term interpolants.
#[inline(always)]
pub(crate) fn nested_eval<const K: usize>(coef: impl Fn(usize) -> f64, th: f64) -> f64 {
    let th1 = 1.0 - th;
    let mut v = coef(K - 1);
    let mut k = K - 1;
    while k > 0 {
        k -= 1;
        let w = if k & 1 == 0 { th } else { th1 };
        v = coef(k) + w * v;
    }
    v
}

/// The whole vector of [`nested_eval`]'s form, one pass per level, all on
/// the stack (the same operations per component, so the same bits).
#[inline(always)]
pub(crate) fn nested_eval_vector<const K: usize, const N: usize>(r: &[SVector<f64, N>; K], th: f64) -> SVector<f64, N> {
    let th1 = 1.0 - th;
    let mut v = r[K - 1];
    let mut k = K - 1;
    while k > 0 {
        k -= 1;
        let w = if k & 1 == 0 { th } else { th1 };
        v = r[k] + v * w;
    }
    v
}

/// An enclosure of [`nested_eval`] over the whole step, th in [0, 1], from
/// the coefficients alone: inside out, `w X` with w in [0, 1] spans
/// [min(0, lo X), max(0, hi X)] whichever of th and 1 - th w is. Widened by
/// rounding's worth, so that no evaluation in between can fall outside it.
/// It lets event location skip a switching function that cannot change sign.
#[inline(always)]
pub(crate) fn nested_range(k_len: usize, coef: impl Fn(usize) -> f64) -> (f64, f64) {
    let c = coef(k_len - 1);
    let (mut lo, mut hi, mut size) = (c, c, c.abs());
    for k in (0..k_len - 1).rev() {
        let c = coef(k);
        lo = c + lo.min(0.0);
        hi = c + hi.max(0.0);
        size += c.abs();
    }
    let pad = 1e-13 * size;
    (lo - pad, hi + pad)
}

/// [`nested_range`] of the combination `sum w r_k[i]` of `(i, w)` of the
/// coefficient vectors `r`: the combination's coefficients are gathered
/// first, a term at a time, so that the index is checked once per term,
/// not once per term and level (the event locator asks this of every
/// switch on every step). NaN bounds (nothing proved) for an index >= N.
#[inline(always)]
pub(crate) fn combination_range<const K: usize, const N: usize>(r: &[SVector<f64, N>; K], combination: &[(usize, f64)]) -> (f64, f64) {
    let mut c = [0.0; K];
    for (j, &(i, w)) in combination.iter().enumerate() {
        if i >= N {
            return (f64::NAN, f64::NAN);
        }
        for k in 0..K {
            c[k] = if j == 0 { w * r[k][i] } else { c[k] + w * r[k][i] };
        }
    }
    nested_range(K, |k| c[k])
}

/// d/dth of [`nested_eval`] (divide by h for d/dt).
#[inline(always)]
pub(crate) fn nested_deriv<const K: usize>(coef: impl Fn(usize) -> f64, th: f64) -> f64 {
    let th1 = 1.0 - th;
    let mut v = coef(K - 1);
    let mut dv = 0.0;
    let mut k = K - 1;
    while k > 0 {
        k -= 1;
        let (w, dw) = if k & 1 == 0 { (th, 1.0) } else { (th1, -1.0) };
        dv = dw * v + w * dv;
        v = coef(k) + w * v;
    }
    dv
}

/// `A = P L U` with partial pivoting, for the small dense systems of the
/// implicit pair. Own code because nalgebra's LU needs type-level bounds
/// that a generic `const N` does not carry; on the stack, no allocation.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Lu<const N: usize> {
    lu: nalgebra::SMatrix<f64, N, N>,
    perm: [usize; N],
}

impl<const N: usize> Lu<N> {
    /// None for a singular (or non-finite) matrix.
    pub fn new(mut a: nalgebra::SMatrix<f64, N, N>) -> Option<Self> {
        let mut perm = [0usize; N];
        for k in 0..N {
            let mut p = k;
            for i in k + 1..N {
                if a[(i, k)].abs() > a[(p, k)].abs() {
                    p = i;
                }
            }
            perm[k] = p;
            let pivot = a[(p, k)];
            if !(pivot != 0.0 && pivot.is_finite()) {
                return None;
            }
            if p != k {
                a.swap_rows(p, k);
            }
            for i in k + 1..N {
                // Jacobians of mechanical models are sparse (the work
                // integrals feed back into nothing): skip the empty rows.
                if a[(i, k)] == 0.0 {
                    continue;
                }
                let m = a[(i, k)] / pivot;
                a[(i, k)] = m;
                for j in k + 1..N {
                    a[(i, j)] -= m * a[(k, j)];
                }
            }
        }
        Some(Lu { lu: a, perm })
    }

    /// x with A x = b.
    pub fn solve(&self, b: &SVector<f64, N>) -> SVector<f64, N> {
        let mut x = *b;
        // The row swaps of the factorisation, in order, then L (unit) and U.
        for k in 0..N {
            x.swap_rows(k, self.perm[k]);
        }
        for k in 0..N {
            if x[k] == 0.0 {
                continue;
            }
            for i in k + 1..N {
                x[i] -= self.lu[(i, k)] * x[k];
            }
        }
        for k in (0..N).rev() {
            let mut s = x[k];
            for j in k + 1..N {
                s -= self.lu[(k, j)] * x[j];
            }
            x[k] = s / self.lu[(k, k)];
        }
        x
    }
}
