//! `gisd_curvature`: curvature at one point, as returned by the analysis accessors.

use crate::curvature::Curvature;

/// Curvature at one point (a sample or a caller vertex).
///
/// Sign convention: curvatures are positive where the surface bends away from its normal,
/// so a sphere of radius R with outward normals has k1 = k2 = +1/R (a concave dimple is
/// negative). Principal curvatures are sorted by magnitude: |k1| >= |k2|.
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
    /// Crease measure |k1| · d²k1/dt1² with curvatures in units of 1/ε (dimensionless):
    /// large and positive on ridges and valleys, near 0 on smooth or flat parts.
    pub crease: f64,
    /// Gaussian curvature from the unbiased second pass (≈ 0 along straight creases),
    /// 1/model units².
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
