//! The crease measure: ∂²κ1/∂t1² from a second weighted quadratic fit of the neighbours' κ1
//! values (paper §4.1: more robust than a 4th-order surface fit), combined with κ1.
//!
//! The second fit uses the surface fit's points, weights and frame, so its normal equations
//! are the surface fit's: only the right-hand side (the κ1 values) differs. Its result is
//! therefore a fixed linear combination of the neighbours' κ1, whose coefficients are known
//! as soon as the surface fit is: ∂²κ1/∂t1² = Σⱼ cⱼ·κ1ⱼ with cⱼ = wⱼ·gᵀφ(uⱼ, vⱼ) and
//! g = A⁻¹·(0, 0, 0, 2a², 2ab, 2b²), (a, b) the direction t1 in the fit frame. That makes
//! the second fit nearly free: no second factorisation, and 4 bytes per neighbour (cⱼ as
//! f32) instead of a second pass over the neighbourhood.

use nalgebra::Vector3;

use super::fit::{Cholesky, Frame};

/// The coefficients of ∂²κ1/∂t1² at one fit centre as a linear combination of the
/// neighbours' κ1 values.
#[derive(Debug, Clone, Copy)]
pub(crate) struct CreaseStencil {
    /// A⁻¹·d of the surface fit, d the second derivative along t1 of the basis.
    g: [f64; 6],
    /// The surface fit's frame (its tangents give the neighbours' (u, v)).
    frame: Frame,
}

impl CreaseStencil {
    /// The stencil of the surface fit with normal equations `factor` in `frame`, for the
    /// unit principal direction `t1` (tangent to the fitted graph at the centre).
    pub fn new(factor: &Cholesky, frame: &Frame, t1: &Vector3<f64>) -> CreaseStencil {
        // t1 = a·X_u + b·X_v with X_u = frame.t1 + h_u·n, X_v = frame.t2 + h_v·n, so its
        // parameter-space direction is its projection onto the frame's tangents.
        let (a, b) = (t1.dot(&frame.t1), t1.dot(&frame.t2));
        let d = [0.0, 0.0, 0.0, 2.0 * a * a, 2.0 * a * b, 2.0 * b * b];
        CreaseStencil {
            g: factor.solve(d),
            frame: *frame,
        }
    }

    /// The coefficient cⱼ of a neighbour at scaled offset `d` with fit weight `w`.
    #[inline]
    pub fn coefficient(&self, d: &Vector3<f64>, w: f64) -> f64 {
        let (u, v) = (d.dot(&self.frame.t1), d.dot(&self.frame.t2));
        let g = &self.g;
        w * (g[0] + u * (g[1] + g[3] * u + g[4] * v) + v * (g[2] + g[5] * v))
    }
}

/// ∂²κ1/∂t1² (scaled units) from the (coefficient, scaled κ1) `terms` of the neighbours,
/// relative to the centre's `k1`: the coefficients sum to zero (the second derivative of a
/// constant), so subtracting `k1` changes nothing but the rounding, which then scales with
/// the variation of κ1 rather than with κ1 itself.
pub(crate) fn second_derivative(terms: impl Iterator<Item = (f64, f64)>, k1: f64) -> f64 {
    terms.map(|(c, k)| c * (k - k1)).sum()
}

/// The dimensionless crease measure −κ1·∂²κ1/∂t1²·ε⁴ from scaled κ1 and its scaled second
/// derivative: positive where |κ1| has a maximum across the line (ridges with κ1 > 0 and
/// valleys with κ1 < 0 alike), negative at minima of |κ1|.
pub(crate) fn crease_measure(k1_scaled: f64, d2k1_scaled: f64) -> f64 {
    -k1_scaled * d2k1_scaled
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::curvature::fit::QuadraticFit;

    #[test]
    fn stencil_differentiates_a_quadratic_field_exactly() {
        // κ(u, v) = 0.3 + 0.2u − 0.1v + 0.7u² − 0.4uv + 0.5v², sampled on a jittered grid
        // in a tilted frame; along t = (a, b, 0)/|·| its second derivative is
        // 2(0.7a² − 0.4ab + 0.5b²).
        let frame = Frame::around(Vector3::new(0.2, -0.1, 1.0).normalize());
        let field =
            |u: f64, v: f64| 0.3 + 0.2 * u - 0.1 * v + 0.7 * u * u - 0.4 * u * v + 0.5 * v * v;
        let mut fit = QuadraticFit::default();
        let mut points = Vec::new();
        for i in -3..=3 {
            for j in -3..=3 {
                let (u, v) = (0.3 * i as f64 + 0.02 * j as f64, 0.3 * j as f64);
                let d = frame.t1 * u + frame.t2 * v + frame.n * (0.1 * u * v);
                let w = (-d.norm_squared()).exp();
                fit.add(u, v, 0.0, w);
                points.push((d, w, field(u, v)));
            }
        }
        let (a, b) = (0.6f64, 0.8f64);
        let t1 = frame.t1 * a + frame.t2 * b;
        let stencil = CreaseStencil::new(&fit.factor().unwrap(), &frame, &t1);
        let c: Vec<f64> = points
            .iter()
            .map(|(d, w, _)| stencil.coefficient(d, *w))
            .collect();
        let terms = c.iter().zip(&points).map(|(&c, p)| (c, p.2));
        let got = second_derivative(terms, 0.4);
        let exact = 2.0 * (0.7 * a * a - 0.4 * a * b + 0.5 * b * b);
        assert!((got - exact).abs() < 1e-12, "{got} vs {exact}");
        // The second derivative of a constant is zero.
        assert!(c.iter().sum::<f64>().abs() < 1e-12);
    }
}
