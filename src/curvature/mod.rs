//! MLS curvature estimation (paper §4.1 "Curvature computation", §4.2).

use nalgebra::{Point3, Vector3};

use crate::error::Result;
use crate::progress::Progress;

/// Options of the curvature stage. Lengths are in units of ε.
#[derive(Debug, Clone, PartialEq)]
pub struct CurvatureOptions {
    /// Neighbours farther than this from the fit centre are ignored, in ε. Default 2.
    pub support: f64,
}

impl Default for CurvatureOptions {
    fn default() -> Self {
        CurvatureOptions { support: 2.0 }
    }
}

impl CurvatureOptions {
    /// Checks every field.
    pub fn validate(&self) -> Result<()> {
        todo!()
    }
}

/// Curvature at one point. Sign convention: a sphere of radius R with outward normals has
/// κ1 = κ2 = +1/R.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Curvature {
    /// Principal curvature of largest magnitude (|k1| ≥ |k2|), 1/model units.
    pub k1: f64,
    /// The other principal curvature.
    pub k2: f64,
    /// Unit principal direction of k1.
    pub dir1: Vector3<f64>,
    /// Unit principal direction of k2.
    pub dir2: Vector3<f64>,
    /// Unit outward normal of the fitted surface.
    pub normal: Vector3<f64>,
    /// Scale-normalised crease measure.
    pub crease: f64,
    /// Gaussian curvature from the unbiased second pass, 1/model units².
    pub gaussian: f64,
}

/// Curvature at every sample.
pub fn estimate(
    positions: &[Point3<f64>],
    normals: &[Vector3<f64>],
    scale: f64,
    opts: &CurvatureOptions,
    progress: &mut Progress,
) -> Result<Vec<Curvature>> {
    let _ = (positions, normals, scale, opts, progress);
    todo!()
}

/// Curvature at arbitrary `queries` (e.g. the caller's vertices), each fitted at the query
/// position itself from the samples around it; `sample_curvature` are the samples' values
/// from [`estimate`] (used for the crease measure's second fit).
pub fn evaluate_at(
    positions: &[Point3<f64>],
    normals: &[Vector3<f64>],
    sample_curvature: &[Curvature],
    queries: &[Point3<f64>],
    scale: f64,
    opts: &CurvatureOptions,
    progress: &mut Progress,
) -> Result<Vec<Curvature>> {
    let _ = (
        positions,
        normals,
        sample_curvature,
        queries,
        scale,
        opts,
        progress,
    );
    todo!()
}
