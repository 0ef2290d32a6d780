//! Root finding on a bracket, for event location and extremum search on the
//! dense output.

/// A root of `g` in `[a, b]`, given `g(a) = ga` and `g(b) = gb` of opposite
/// signs (or one of them zero). Returns t with the bracket shrunk to a few ulps.
pub fn bracketed_root(g: impl FnMut(f64) -> f64, a: f64, b: f64, ga: f64, gb: f64) -> f64 {
    todo!("helper: solver")
}
