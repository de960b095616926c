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
/// side of thin parts out). `None` when fewer than `min_points` fall in the window or the
/// fit is singular.
pub(crate) fn square_window_gaussian<'a>(
    offsets: impl Iterator<Item = &'a Vector3<f64>>,
    frame: &Frame,
    half_side: f64,
    min_points: usize,
) -> Option<f64> {
    let mut fit = QuadraticFit::default();
    for d in offsets {
        // Most points lie outside the window: test each coordinate as soon as it is known.
        let u = d.dot(&frame.t1);
        if u.abs() > half_side {
            continue;
        }
        let v = d.dot(&frame.t2);
        if v.abs() > half_side {
            continue;
        }
        let h = d.dot(&frame.n);
        if h.abs() <= half_side {
            fit.add(u, v, h, 1.0);
        }
    }
    if fit.count() < min_points {
        return None;
    }
    fit.solve().map(|c| gaussian_curvature(&c))
}
