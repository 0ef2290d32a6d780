//! Root finding on a bracket, for event location and extremum search on the
//! dense output.
//!
//! Brent's method (Brent 1973, ch. 4; the `zeroin` scheme): inverse quadratic
//! or secant steps while they shrink the bracket fast enough, bisection
//! otherwise, so it is never slower than about three bisections per halving.
//! And the lowest point of a dip (`lowest_point`), by golden-section search,
//! for a switching function that may touch zero between two samples.

/// Hard cap on g evaluations. Smooth g converges in well under 20; a
/// discontinuous g at a generic point needs about 60 bisections to reach
/// full precision. Only a sign jump at or next to zero (where the relative
/// stopping rule asks for subnormal resolution) can reach the cap, and then
/// the bracket is already far below anything physical.
pub const MAX_ITER: u32 = 200;

/// The outcome of a bracketing search: `lo <= hi`, and g changes sign on
/// `[lo, hi]` (one of `g_lo`, `g_hi` may be zero). When the search stopped on
/// a NaN from g, or the start was no bracket at all, `lo == hi` is the best
/// end found.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RootBracket {
    pub lo: f64,
    pub hi: f64,
    pub g_lo: f64,
    pub g_hi: f64,
    /// Evaluations of g spent.
    pub evals: u32,
}

impl RootBracket {
    /// The end with the smaller |g| (the lower end on a tie or NaN).
    pub fn best(&self) -> f64 {
        if self.g_hi.abs() < self.g_lo.abs() {
            self.hi
        } else {
            self.lo
        }
    }
}

/// A root of `g` in `[a, b]`, given `g(a) = ga` and `g(b) = gb` of opposite
/// signs (or one of them zero). Returns t with the bracket shrunk to a few ulps.
///
/// Never panics and always ends: a NaN from g stops the search at the best
/// bracket end so far; no sign change returns the end with the smaller |g|;
/// the order of `a` and `b` does not matter.
pub fn bracketed_root(g: impl FnMut(f64) -> f64, a: f64, b: f64, ga: f64, gb: f64) -> f64 {
    let br = root_bracket(g, a, b, ga, gb);
    br.best()
}

/// Golden-section steps of [`lowest_point`]: 0.618^40 = 4e-9 of the
/// interval, far below where a dip's depth changes its sign in any physical
/// sense, for 40 evaluations (it runs only where samples show a dip).
const GOLDEN_STEPS: u32 = 40;

/// The lowest point `(t, g(t))` of `g` on `[a, b]`, where `g` falls and rises
/// once (a dip between two samples), by golden-section search; on a `g` that
/// is monotone there it ends next to the end where `g` is lower. Never panics: a NaN from `g`
/// compares false and the search goes on to its fixed number of steps.
pub fn lowest_point(mut g: impl FnMut(f64) -> f64, a: f64, b: f64) -> (f64, f64) {
    const INV_PHI: f64 = 0.618_033_988_749_894_9;
    let (mut lo, mut hi) = if a <= b { (a, b) } else { (b, a) };
    let mut x1 = hi - INV_PHI * (hi - lo);
    let mut x2 = lo + INV_PHI * (hi - lo);
    let (mut g1, mut g2) = (g(x1), g(x2));
    for _ in 0..GOLDEN_STEPS {
        if g1 <= g2 {
            (hi, x2, g2) = (x2, x1, g1);
            x1 = hi - INV_PHI * (hi - lo);
            g1 = g(x1);
        } else {
            (lo, x1, g1) = (x1, x2, g2);
            x2 = lo + INV_PHI * (hi - lo);
            g2 = g(x2);
        }
    }
    if g1 <= g2 { (x1, g1) } else { (x2, g2) }
}

#[inline]
fn point(t: f64, gt: f64, evals: u32) -> RootBracket {
    RootBracket {
        lo: t,
        hi: t,
        g_lo: gt,
        g_hi: gt,
        evals,
    }
}

#[inline]
fn opposite(x: f64, y: f64) -> bool {
    (x < 0.0 && y > 0.0) || (x > 0.0 && y < 0.0)
}

/// As [`bracketed_root`], but returns the final bracket itself: an event
/// locator usually wants the end just past the crossing (`hi` when
/// integrating forward), not the closer one.
pub fn root_bracket(
    mut g: impl FnMut(f64) -> f64,
    a: f64,
    b: f64,
    ga: f64,
    gb: f64,
) -> RootBracket {
    // Degenerate starts: answer without iterating.
    if a.is_nan() || b.is_nan() || ga.is_nan() || gb.is_nan() {
        return match (a.is_nan() || ga.is_nan(), b.is_nan() || gb.is_nan()) {
            (false, true) => point(a, ga, 0),
            (true, false) => point(b, gb, 0),
            _ => point(a, ga, 0),
        };
    }
    if ga == 0.0 {
        return point(a, ga, 0);
    }
    if gb == 0.0 {
        return point(b, gb, 0);
    }
    if !opposite(ga, gb) || !a.is_finite() || !b.is_finite() {
        return if gb.abs() < ga.abs() {
            point(b, gb, 0)
        } else {
            point(a, ga, 0)
        };
    }
    let (lo0, hi0) = if a <= b { (a, b) } else { (b, a) };

    // Brent's invariants: g(b) and g(c) have opposite signs, |g(b)| <= |g(c)|,
    // so b is the best estimate and [b, c] the bracket; a is the previous b.
    let (mut a, mut fa) = (a, ga);
    let (mut b, mut fb) = (b, gb);
    let (mut c, mut fc) = (a, fa);
    let mut d = b - a;
    let mut e = d;
    let mut evals = 0u32;
    // Bracket widths one and two iterations back, for the halving safeguard.
    let (mut w1, mut w2) = (f64::INFINITY, f64::INFINITY);

    let finish = |b: f64, fb: f64, c: f64, fc: f64, evals: u32| {
        let (lo, g_lo, hi, g_hi) = if b <= c {
            (b, fb, c, fc)
        } else {
            (c, fc, b, fb)
        };
        // Rounding in the steps never leaves the start bracket, but make sure.
        RootBracket {
            lo: lo.clamp(lo0, hi0),
            hi: hi.clamp(lo0, hi0),
            g_lo,
            g_hi,
            evals,
        }
    };

    loop {
        if !opposite(fb, fc) && fb != 0.0 {
            c = a;
            fc = fa;
            d = b - a;
            e = d;
        }
        if fc.abs() < fb.abs() {
            a = b;
            b = c;
            c = a;
            fa = fb;
            fb = fc;
            fc = fa;
        }
        // "A few ulps": twice the spacing at b, plus a floor so t = 0 terminates.
        let tol1 = 2.0 * f64::EPSILON * b.abs() + 0.5 * f64::MIN_POSITIVE;
        let xm = 0.5 * (c - b);
        if fb == 0.0 {
            // An exact root: the bracket is that point, not [b, c] (whose far
            // end an event locator taking `hi` would otherwise report).
            return point(b, fb, evals);
        }
        if xm.abs() <= tol1 || evals >= MAX_ITER {
            return finish(b, fb, c, fc, evals);
        }
        // Brent's own test only bounds each step against the one before last,
        // which lets a multiple root crawl (177 evals for a triple root).
        // Forcing a bisection whenever the bracket has not halved over two
        // iterations guarantees a halving every three evaluations; simple
        // roots converge before it ever triggers (a one-iteration window
        // would cost them 2-3x).
        let w = (c - b).abs();
        let stalled = w > 0.5 * w2;
        w2 = w1;
        w1 = w;
        if !stalled && e.abs() >= tol1 && fa.abs() > fb.abs() {
            let s = fb / fa;
            let (mut p, mut q);
            if a == c {
                // Only two distinct points: secant.
                p = 2.0 * xm * s;
                q = 1.0 - s;
            } else {
                // Inverse quadratic interpolation through a, b, c.
                let qq = fa / fc;
                let r = fb / fc;
                p = s * (2.0 * xm * qq * (qq - r) - (b - a) * (r - 1.0));
                q = (qq - 1.0) * (r - 1.0) * (s - 1.0);
            }
            if p > 0.0 {
                q = -q;
            } else {
                p = -p;
            }
            // Accept the interpolation only if it stays well inside the
            // bracket and shrinks faster than the step before last.
            if 2.0 * p < (3.0 * xm * q - (tol1 * q).abs()).min((e * q).abs()) {
                e = d;
                d = p / q;
            } else {
                d = xm;
                e = d;
            }
        } else {
            d = xm;
            e = d;
        }
        a = b;
        fa = fb;
        b += if d.abs() > tol1 { d } else { tol1.copysign(xm) };
        fb = g(b);
        evals += 1;
        if fb.is_nan() {
            // The previous best (now in a) with its partner c is the last good bracket.
            return finish(a, fa, c, fc, evals);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_lowest_point_of_a_dip_is_found_and_a_monotone_g_ends_at_its_lower_end() {
        let (t, g) = lowest_point(|t| (t - 0.3) * (t - 0.3) - 1e-6, 0.0, 1.0);
        assert!((t - 0.3).abs() < 1e-8 && (g + 1e-6).abs() < 1e-15, "{t} {g}");
        // A dip that barely goes below zero, narrow against the interval.
        let (t, g) = lowest_point(|t| 1e4 * (t - 0.9) * (t - 0.9) - 1e-9, 0.0, 1.0);
        assert!(g < 0.0 && (t - 0.9).abs() < 1e-6, "{t} {g}");
        let (t, g) = lowest_point(|t| 2.0 - t, 1.0, 0.0);
        assert!(t > 1.0 - 1e-8 && g < 1.0 + 1e-8, "{t} {g}");
        let (t, g) = lowest_point(|_| f64::NAN, 0.0, 1.0);
        assert!((0.0..=1.0).contains(&t) && g.is_nan());
    }

    fn ulps(x: f64, y: f64) -> f64 {
        (x - y).abs() / (f64::EPSILON * x.abs().max(y.abs()).max(f64::MIN_POSITIVE))
    }

    #[test]
    fn smooth_roots_to_a_few_ulps() {
        type Case = (fn(f64) -> f64, f64, f64, f64); // g, a, b, root
        let cases: [Case; 4] = [
            (|t| t * t - 2.0, 0.0, 2.0, std::f64::consts::SQRT_2),
            (|t| t.cos(), 0.0, 3.0, std::f64::consts::FRAC_PI_2),
            (|t| t.exp() - 10.0, -5.0, 5.0, 10f64.ln()),
            (|t| t.sin(), 3.0, 4.0, std::f64::consts::PI),
        ];
        for (g, a, b, root) in cases {
            let br = root_bracket(g, a, b, g(a), g(b));
            let t = br.best();
            assert!(br.lo <= br.hi && br.lo >= a && br.hi <= b);
            assert!(ulps(t, root) <= 4.0, "root {root}: got {t}");
            assert!(
                ulps(br.lo, br.hi) <= 8.0 || g(br.lo) == 0.0 || g(br.hi) == 0.0,
                "bracket [{}, {}] too wide",
                br.lo,
                br.hi
            );
            assert!(br.evals <= 12, "root {root}: {} evals", br.evals);
        }
    }

    #[test]
    fn triple_root_halves_at_least_every_three_evals() {
        // From width 1 down to ulps of 1e-3 is ~61 halvings.
        let g = |t: f64| (t - 1e-3).powi(3);
        let br = root_bracket(g, 0.0, 1.0, g(0.0), g(1.0));
        assert!(ulps(br.best(), 1e-3) <= 4.0, "got {}", br.best());
        assert!(br.evals <= 3 * 62, "{} evals", br.evals);
    }

    #[test]
    fn reversed_bracket_and_exact_zero_ends() {
        let g = |t: f64| t - 0.25;
        assert!(ulps(bracketed_root(g, 1.0, 0.0, g(1.0), g(0.0)), 0.25) <= 4.0);
        assert_eq!(bracketed_root(g, 0.25, 1.0, 0.0, g(1.0)), 0.25);
        assert_eq!(bracketed_root(g, 0.0, 0.25, g(0.0), 0.0), 0.25);
    }

    #[test]
    fn discontinuous_sign_change_is_bisected_within_the_cap() {
        let x0 = 0.3;
        let g = |t: f64| if t < x0 { -1.0 } else { 1.0 };
        let br = root_bracket(g, 0.0, 1.0, -1.0, 1.0);
        assert!(br.lo < x0 + 1e-15 && br.hi >= x0 - 1e-15);
        assert!(br.hi - br.lo <= 8.0 * f64::EPSILON);
        assert!(br.evals <= MAX_ITER);
        // A jump at exactly zero asks for subnormal resolution: the cap ends it.
        let g0 = |t: f64| if t < 0.0 { -1.0 } else { 1.0 };
        let br = root_bracket(g0, -1.0, 1.0, -1.0, 1.0);
        assert!(br.evals <= MAX_ITER);
        assert!(br.lo <= 0.0 && br.hi >= 0.0 && br.hi - br.lo < 1e-50);
    }

    #[test]
    fn nan_and_bad_input_never_panic() {
        // NaN inside: stop on the last good bracket.
        let g = |t: f64| if t > 0.6 { f64::NAN } else { t - 0.5 };
        let t = bracketed_root(g, 0.0, 1.0, -0.5, 0.5);
        assert!((0.0..=1.0).contains(&t));
        // NaN everywhere after the first evaluation.
        let t = bracketed_root(|_| f64::NAN, 0.0, 1.0, -1.0, 1.0);
        assert!((0.0..=1.0).contains(&t));
        // NaN at an end: the other end.
        assert_eq!(bracketed_root(|t| t, 0.0, 1.0, f64::NAN, 1.0), 1.0);
        assert_eq!(bracketed_root(|t| t, 0.0, 1.0, -1.0, f64::NAN), 0.0);
        // No sign change: the end with the smaller |g|.
        assert_eq!(bracketed_root(|t| t + 1.0, 0.0, 1.0, 1.0, 2.0), 0.0);
        assert_eq!(bracketed_root(|t| 2.0 - t, 0.0, 1.0, 2.0, 1.0), 1.0);
        // NaN or infinite ends.
        let _ = bracketed_root(|t| t, f64::NAN, 1.0, -1.0, 1.0);
        let _ = bracketed_root(|t| t, f64::NEG_INFINITY, 1.0, -1.0, 1.0);
        let _ = bracketed_root(|t| t, 1.0, 1.0, -1.0, 1.0);
        // Infinite g values still bracket.
        let t = bracketed_root(
            |t| {
                if t < 0.5 {
                    f64::NEG_INFINITY
                } else {
                    f64::INFINITY
                }
            },
            0.0,
            1.0,
            f64::NEG_INFINITY,
            f64::INFINITY,
        );
        assert!((t - 0.5).abs() < 1e-15);
    }

    #[test]
    fn an_exact_zero_collapses_the_bracket_to_that_point() {
        // g hits 0.0 exactly at t = 0.25 (representable): both ends must be it.
        let br = root_bracket(|t| 0.25 - t, 0.0, 1.0, 0.25, -0.75);
        assert_eq!((br.lo, br.hi), (0.25, 0.25), "{br:?}");
        // A linear g whose root is hit exactly after interpolation.
        let br = root_bracket(|t| 0.6 - (0.5 + 0.1 * t), 0.0, 7.0, 0.1, -0.6);
        assert!(br.hi - br.lo <= 4.0 * f64::EPSILON, "{br:?}");
        assert!((br.hi - 1.0).abs() < 1e-12, "{br:?}");
    }
}
