//! The crease measure: ∂²κ1/∂t1² from a second weighted quadratic fit of the neighbours' κ1
//! values (paper §4.1: more robust than a 4th-order surface fit), combined with κ1.

use super::fit::{Frame, QuadraticFit};
use super::Neighbourhood;

/// ∂²κ1/∂t1² at the centre of `nb` in scaled units (κ1 per ε, lengths in ε), from the
/// scaled κ1 values `k1_scaled` of its samples, fitted with the Gaussian weights of the
/// surface fit over the support in `frame` (t1 = first principal direction). `None` when
/// fewer than `min_points` lie within the support or the fit is singular.
pub(crate) fn k1_second_derivative(
    nb: &Neighbourhood,
    k1_scaled: &[f64],
    frame: &Frame,
    support_sq: f64,
    min_points: usize,
) -> Option<f64> {
    let mut fit = QuadraticFit::default();
    for (&j, d) in nb.index.iter().zip(&nb.offset) {
        let r2 = d.norm_squared();
        if r2 <= support_sq {
            let (u, v, _) = frame.coords(d);
            fit.add(u, v, k1_scaled[j as usize], super::weight(r2));
        }
    }
    if fit.count() < min_points {
        return None;
    }
    fit.solve().map(|c| 2.0 * c[3])
}

/// The dimensionless crease measure −κ1·∂²κ1/∂t1²·ε⁴ from scaled κ1 and its scaled second
/// derivative: positive where |κ1| has a maximum across the line (ridges with κ1 > 0 and
/// valleys with κ1 < 0 alike), negative at minima of |κ1|.
pub(crate) fn crease_measure(k1_scaled: f64, d2k1_scaled: f64) -> f64 {
    -k1_scaled * d2k1_scaled
}
