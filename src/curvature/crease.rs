//! The crease measure: ∂²κ1/∂t1² from a second weighted quadratic fit of the neighbours' κ1
//! values (paper §4.1: more robust than a 4th-order surface fit), combined with κ1.
//!
//! The second fit uses the surface fit's points and weights in the principal frame (t1, t2
//! and the fitted normal). Its result is a fixed linear combination of the neighbours' κ1,
//! whose coefficients are known as soon as the first pass is: ∂²κ1/∂t1² = 2·c3 =
//! Σⱼ cⱼ·κ1ⱼ with cⱼ = wⱼ·gᵀφ(uⱼ, vⱼ) and g = A⁻¹·(0, 0, 0, 2, 0, 0), A the fit's normal
//! equations. So the first pass factors A (no data needed) and keeps cⱼ, 4 bytes per
//! neighbour (f32), and the second pass is a dot product instead of a second pass over the
//! neighbourhood.

use super::fit::QuadraticFit;

/// The coefficients of ∂²κ1/∂t1² at one fit centre as a linear combination of the
/// neighbours' κ1 values.
#[derive(Debug, Clone, Copy)]
pub(crate) struct CreaseStencil {
    /// A⁻¹·(0, 0, 0, 2, 0, 0): the second derivative along t1 of the fit's basis.
    g: [f64; 6],
}

impl CreaseStencil {
    /// The stencil of the fit whose normal equations `fit` holds (the neighbours' (u, v) in
    /// the principal frame, t1 the direction of κ1, and their weights, added with
    /// [`QuadraticFit::add_point`]); `None` when they are singular (see
    /// [`QuadraticFit::factor`]).
    pub fn new(fit: &QuadraticFit) -> Option<CreaseStencil> {
        let g = fit.factor()?.solve([0.0, 0.0, 0.0, 2.0, 0.0, 0.0]);
        Some(CreaseStencil { g })
    }

    /// The coefficient cⱼ of a neighbour at `(u, v)` in the principal frame with fit
    /// weight `w`.
    #[inline(always)]
    pub fn coefficient(&self, u: f64, v: f64, w: f64) -> f64 {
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
    use crate::curvature::fit::Frame;
    use nalgebra::Vector3;

    #[test]
    fn stencil_is_the_second_fit_and_differentiates_a_quadratic_field_exactly() {
        // κ(u, v) = 0.3 + 0.2u − 0.1v + 0.7u² − 0.4uv + 0.5v² over a tilted plane, sampled
        // on a jittered grid off the plane (h = 0.1uv); along the unit tangent t1 = a·e_u +
        // b·e_v its second derivative is 2(0.7a² − 0.4ab + 0.5b²).
        let plane = Frame::around(Vector3::new(0.2, -0.1, 1.0).normalize());
        let field =
            |u: f64, v: f64| 0.3 + 0.2 * u - 0.1 * v + 0.7 * u * u - 0.4 * u * v + 0.5 * v * v;
        let (a, b) = (0.6f64, 0.8f64);
        let t1 = plane.t1 * a + plane.t2 * b;
        let principal = Frame {
            t1,
            t2: plane.n.cross(&t1),
            n: plane.n,
        };
        let mut points = Vec::new();
        let mut second_fit = QuadraticFit::default();
        for i in -3..=3 {
            for j in -3..=3 {
                let (u, v) = (0.3 * i as f64 + 0.02 * j as f64, 0.3 * j as f64);
                let d = plane.t1 * u + plane.t2 * v + plane.n * (0.1 * u * v);
                let w = (-d.norm_squared()).exp();
                let (up, vp, _) = principal.coords(&d);
                second_fit.add(up, vp, field(u, v), w);
                points.push((d, w, field(u, v)));
            }
        }
        let mut fit = QuadraticFit::default();
        for (d, w, _) in &points {
            let (u, v, _) = principal.coords(d);
            fit.add_point(u, v, *w);
        }
        let stencil = CreaseStencil::new(&fit).expect("regular");
        let c: Vec<f64> = points
            .iter()
            .map(|(d, w, _)| {
                let (u, v, _) = principal.coords(d);
                stencil.coefficient(u, v, *w)
            })
            .collect();
        let terms = c.iter().zip(&points).map(|(&c, p)| (c, p.2));
        let got = second_derivative(terms, 0.4);
        let exact = 2.0 * (0.7 * a * a - 0.4 * a * b + 0.5 * b * b);
        // Exact data: only rounding (~1e-15 per term, 49 terms) separates them.
        assert!((got - exact).abs() < 1e-12, "{got} vs {exact}");
        let refit = 2.0 * second_fit.solve().expect("regular")[3];
        assert!(
            (got - refit).abs() < 1e-12,
            "{got} vs the second fit's {refit}"
        );
        // The second derivative of a constant is zero.
        assert!(c.iter().sum::<f64>().abs() < 1e-12);
    }
}
