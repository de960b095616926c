//! `gisd_curvature`: curvature at one point, as returned by the analysis accessors.

use crate::curvature::Curvature;

/// Curvature at one point (a sample or a caller vertex).
///
/// Conventions:
/// - sign: curvature is positive where the surface bends away from its normal, so a sphere
///   of radius R with outward normals has k1 = k2 = +1/R, and a valley (a concave crease
///   seen from its normal side) has k1 < 0;
/// - order: |k1| >= |k2|; `dir1`, `dir2`, `normal` form a right-handed orthonormal frame
///   (`dir1` × `dir2` = `normal`); the sign of `dir1` is arbitrary;
/// - a point whose neighbourhood is too sparse or degenerate for a fit gets k1 = k2 = 0,
///   crease 0, gaussian 0 and the input normal; no value is ever NaN.
#[allow(non_camel_case_types)]
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct gisd_curvature {
    /// Principal curvature of largest magnitude, 1/model units.
    pub k1: f64,
    /// The other principal curvature, 1/model units.
    pub k2: f64,
    /// Unit principal direction of `k1` (x, y, z), tangent to the surface.
    pub dir1: [f64; 3],
    /// Unit principal direction of `k2`, orthogonal to `dir1` and `normal`.
    pub dir2: [f64; 3],
    /// Unit outward normal of the fitted surface.
    pub normal: [f64; 3],
    /// Crease measure −k1 · ∂²k1/∂t1² · ε⁴ (dimensionless; t1 the arc length along `dir1`):
    /// positive where |k1| has a maximum across a line — on ridges and valleys alike —,
    /// about 0 on planes, spheres and cylinders, negative between creases.
    pub crease: f64,
    /// Gaussian curvature, 1/model units², from a second, unweighted fit over a square
    /// window aligned with `dir1`, `dir2` (paper §4.2): ≈ 0 along straight creases, where it
    /// differs from k1 · k2 on purpose.
    pub gaussian: f64,
}

impl From<&Curvature> for gisd_curvature {
    fn from(c: &Curvature) -> Self {
        gisd_curvature {
            k1: c.k1,
            k2: c.k2,
            dir1: c.dir1.into(),
            dir2: c.dir2.into(),
            normal: c.normal.into(),
            crease: c.crease,
            gaussian: c.gaussian,
        }
    }
}
