//! Gaussian curvature without the radial-window bias (paper §4.2): an unweighted quadratic
//! fit over a square window aligned with the principal directions of the first pass.
//!
//! A radially symmetric window cut from a straight crease of complex cross-section is best
//! approximated by a quadric that also bends along the crease, so κ1·κ2 shows a phantom
//! Gaussian curvature there. Over an axis-aligned square every row along the crease spans
//! the same range across it, so a profile that is constant along t2 gets no t2² term.

use nalgebra::Vector3;

use super::fit::{gaussian_curvature, Frame, QuadraticFit};

/// K = det(II)/det(I) in scaled units (1/ε²) from the unweighted quadratic fit over the
/// `offsets` (scaled, from the fit centre) with |u|, |v|, |h| ≤ `half_side` in `frame`
/// (t1, t2 = principal directions, h along the normal; the bound on h keeps the opposite
/// side of thin parts out); `inside` is a buffer. `None` when fewer than `min_points` fall
/// in the window or the fit is singular.
pub(crate) fn square_window_gaussian<'a>(
    offsets: impl ExactSizeIterator<Item = &'a Vector3<f64>>,
    frame: &Frame,
    half_side: f64,
    min_points: usize,
    inside: &mut Vec<[f64; 3]>,
) -> Option<f64> {
    // About half of the points fall outside, in no predictable pattern: they are
    // compacted without a branch (each written, the count advanced only for those inside),
    // which costs less than the mispredicted branches of a test per point.
    inside.resize(offsets.len(), [0.0; 3]);
    let mut count = 0;
    for d in offsets {
        let (u, v, h) = frame.coords(d);
        inside[count] = [u, v, h];
        count +=
            usize::from((u.abs() <= half_side) & (v.abs() <= half_side) & (h.abs() <= half_side));
    }
    if count < min_points {
        return None;
    }
    let mut fit = QuadraticFit::default();
    for &[u, v, h] in &inside[..count] {
        fit.add(u, v, h, 1.0);
    }
    fit.solve().map(|c| gaussian_curvature(&c))
}
