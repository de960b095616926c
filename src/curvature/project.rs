//! Projection of a point onto the MLS surface of the samples (used to put moved points,
//! e.g. smoothed feature-line points, back on the surface).

use nalgebra::{Point3, Vector3};

use super::fit::{Frame, QuadraticFit};
use crate::spatial::{Neighbour, PointIndex};

/// The MLS surface through a set of samples, for projecting points onto it.
pub struct MlsSurface<'a> {
    /// Sample positions, model units.
    pub positions: &'a [Point3<f64>],
    /// Index over `positions`.
    pub index: &'a PointIndex,
    /// ε, model units (> 0).
    pub scale: f64,
    /// Samples farther than this from the query are ignored, in ε (as
    /// [`super::CurvatureOptions::support`]).
    pub support: f64,
    /// Fewer samples in the support give no projection (at least 6).
    pub min_neighbours: usize,
}

impl MlsSurface<'_> {
    /// Projects `q` (model units) onto the quadratic MLS surface: a height function is
    /// fitted, with the Gaussian window `exp(−|x|²/ε²)` of [`super::estimate`] centred at
    /// `q`, in the tangent frame of `normal` (unit, an estimate of the surface normal near
    /// `q`), and `q` is moved along `normal` onto the fitted graph. Returns the projected
    /// point and the fitted surface's unit normal there (on the side of `normal`). `buffer`
    /// is scratch space reused between calls. Returns `None` when fewer than
    /// `min_neighbours` samples lie in the support or the fit is singular.
    pub fn project(
        &self,
        q: &Point3<f64>,
        normal: &Vector3<f64>,
        buffer: &mut Vec<Neighbour>,
    ) -> Option<(Point3<f64>, Vector3<f64>)> {
        let frame = Frame::around(*normal);
        self.index.within_into(q, self.support * self.scale, buffer);
        let inv = 1.0 / self.scale;
        let mut fit = QuadraticFit::default();
        for nb in buffer.iter() {
            let d = (self.positions[nb.index as usize] - q) * inv;
            let (u, v, h) = frame.coords(&d);
            fit.add(u, v, h, super::weight(d.norm_squared()));
        }
        if fit.count() < self.min_neighbours {
            return None;
        }
        let c = fit.solve()?;
        let up = (frame.n - frame.t1 * c[1] - frame.t2 * c[2]).normalize();
        Some((q + normal * (c[0] * self.scale), up))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn projects_onto_a_sphere() {
        // Samples on a unit sphere (Fibonacci lattice); a point 0.01 above and one 0.01
        // below land on the sphere within the fit's bias, O(ε²·κ²) ≈ 1e-4 here.
        let n = 4000;
        let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
        let points: Vec<Point3<f64>> = (0..n)
            .map(|i| {
                let z = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
                let r = (1.0 - z * z).sqrt();
                let a = golden * i as f64;
                Point3::new(r * a.cos(), r * a.sin(), z)
            })
            .collect();
        let index = PointIndex::new(&points);
        let dir = Vector3::new(0.3, -0.5, 0.8).normalize();
        let mls = MlsSurface {
            positions: &points,
            index: &index,
            scale: 0.06,
            support: 2.0,
            min_neighbours: 8,
        };
        let mut buffer = Vec::new();
        for offset in [1.01, 0.99] {
            let q = Point3::from(dir * offset);
            let (p, n) = mls.project(&q, &dir, &mut buffer).unwrap();
            assert!((p.coords.norm() - 1.0).abs() < 1e-3, "{}", p.coords.norm());
            // The normal of a sphere is radial; the fit's slope error is O(ε²κ²) too.
            assert!((n - p.coords.normalize()).norm() < 1e-3, "{n:?}");
        }
    }
}
