//! Gaussian curvature without the radial-window bias (paper §4.2): an unweighted quadratic
//! fit over a square window aligned with the principal directions of the first pass.
//!
//! A radially symmetric window cut from a straight crease of complex cross-section is best
//! approximated by a quadric that also bends along the crease, so κ1·κ2 shows a phantom
//! Gaussian curvature there. Over an axis-aligned square every row along the crease spans
//! the same range across it, so a profile that is constant along t2 gets no t2² term.

use super::fit::{gaussian_curvature, QuadraticFit};

/// True when the point at `(u, v, h)` in the principal frame (h along the normal) lies in
/// the square window of half side `half_side`: |u|, |v|, |h| ≤ `half_side` (the bound on h
/// keeps the opposite side of thin parts out).
#[inline(always)]
pub(crate) fn in_window(u: f64, v: f64, h: f64, half_side: f64) -> bool {
    (u.abs() <= half_side) & (v.abs() <= half_side) & (h.abs() <= half_side)
}

/// K = det(II)/det(I) in scaled units (1/ε²) from the unweighted quadratic fit over the
/// points `inside` the window (their (u, v, h) in the principal frame, see [`in_window`]).
/// `None` when there are fewer than `min_points` or the fit is singular.
#[inline(always)]
pub(crate) fn square_window_gaussian(inside: &[[f64; 3]], min_points: usize) -> Option<f64> {
    if inside.len() < min_points {
        return None;
    }
    let mut fit = QuadraticFit::default();
    for &[u, v, h] in inside {
        fit.add(u, v, h, 1.0);
    }
    fit.solve().map(|c| gaussian_curvature(&c))
}
