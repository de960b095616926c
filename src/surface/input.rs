//! The caller's surface, validated and copied.
//!
//! Validation rules (each failure names the first offending element):
//! - more than `u32::MAX - 1` vertices → `InvalidArgument` (indices are `u32`);
//! - fewer than 4 vertices, a NaN/Inf coordinate → `InvalidGeometry`;
//! - all points coincident or on one line → `InvalidGeometry`. The test fits the principal
//!   line of the points (PCA) and measures each point's distance from it: the largest must
//!   exceed `1e-9` × the bounding-box diagonal, so rounding noise on a line does not pass as
//!   a surface. Coplanar input (a flat patch) is valid;
//! - meshes: no triangles, an index out of range, or zero total area → `InvalidGeometry`.
//!   Individual zero-area triangles (repeated or collinear corners) are accepted and simply
//!   receive no samples;
//! - point normals: wrong count → `InvalidArgument`; a zero, NaN or Inf normal →
//!   `InvalidGeometry`. Normals are stored normalised.

use nalgebra::{Matrix3, Point3, Vector3};

use crate::error::{ensure_arg, ensure_geometry, Result};
use crate::progress::Progress;

/// Relative tolerance of the degeneracy tests (collinear points, zero area), in units of the
/// bounding-box diagonal.
const DEGENERATE_TOLERANCE: f64 = 1e-9;

/// A point cloud (optionally with normals) or a triangle mesh, as given by the caller.
#[derive(Debug, Clone)]
pub struct SurfaceInput {
    /// Caller vertex positions.
    pub positions: Vec<Point3<f64>>,
    /// Caller normals (point clouds only; unit length, used as given).
    pub normals: Option<Vec<Vector3<f64>>>,
    /// Triangles, counter-clockwise = outward; empty for a point cloud.
    pub triangles: Vec<[u32; 3]>,
}

impl SurfaceInput {
    /// A point cloud. Fails on NaN/Inf, fewer than 4 points, coincident or collinear points,
    /// or normals of the wrong count or zero length (see the module docs).
    pub fn from_points(
        positions: Vec<Point3<f64>>,
        normals: Option<Vec<Vector3<f64>>>,
    ) -> Result<Self> {
        validate_positions(&positions)?;
        let normals = match normals {
            Some(n) => Some(normalised(n, positions.len())?),
            None => None,
        };
        Ok(SurfaceInput {
            positions,
            normals,
            triangles: Vec::new(),
        })
    }

    /// A triangle mesh. Fails on NaN/Inf, fewer than 4 vertices, degenerate extent, no
    /// triangles, indices out of range, or zero total area (see the module docs).
    pub fn from_mesh(positions: Vec<Point3<f64>>, triangles: Vec<[u32; 3]>) -> Result<Self> {
        validate_positions(&positions)?;
        ensure_geometry(!triangles.is_empty(), || {
            "a mesh needs at least one triangle".into()
        })?;
        let n = positions.len();
        if let Some((t, tri)) = triangles
            .iter()
            .enumerate()
            .find(|(_, tri)| tri.iter().any(|&v| v as usize >= n))
        {
            return Err(crate::Error::InvalidGeometry(format!(
                "triangle {t} has vertex indices {tri:?}, but there are only {n} vertices"
            )));
        }
        let input = SurfaceInput {
            positions,
            normals: None,
            triangles,
        };
        let area = input.area();
        let diagonal = input.diagonal();
        ensure_geometry(area > DEGENERATE_TOLERANCE * diagonal * diagonal, || {
            format!("the mesh has zero total area ({area:e})")
        })?;
        Ok(input)
    }

    /// Number of caller vertices.
    pub fn vertex_count(&self) -> usize {
        self.positions.len()
    }

    /// Number of triangles (0 for a point cloud).
    pub fn triangle_count(&self) -> usize {
        self.triangles.len()
    }

    /// True for a triangle mesh.
    pub fn is_mesh(&self) -> bool {
        !self.triangles.is_empty()
    }

    /// Axis-aligned bounding box `(min, max)` of the vertices.
    pub fn bounding_box(&self) -> (Point3<f64>, Point3<f64>) {
        bounding_box(&self.positions)
    }

    /// Length of the bounding-box diagonal, model units.
    pub fn diagonal(&self) -> f64 {
        let (lo, hi) = self.bounding_box();
        (hi - lo).norm()
    }

    /// The corners of triangle `t`.
    pub fn triangle_corners(&self, t: usize) -> [Point3<f64>; 3] {
        self.triangles[t].map(|v| self.positions[v as usize])
    }

    /// Area of triangle `t`, model units².
    pub fn triangle_area(&self, t: usize) -> f64 {
        let [a, b, c] = self.triangle_corners(t);
        0.5 * (b - a).cross(&(c - a)).norm()
    }

    /// Total triangle area, model units² (0 for a point cloud).
    pub fn area(&self) -> f64 {
        (0..self.triangles.len())
            .map(|t| self.triangle_area(t))
            .sum()
    }
}

/// Axis-aligned bounding box `(min, max)` ([`crate::spatial::bounding_box`] without
/// progress; the origin twice when `points` is empty).
pub(crate) fn bounding_box(points: &[Point3<f64>]) -> (Point3<f64>, Point3<f64>) {
    crate::spatial::bounding_box(points, &mut Progress::none())
        .expect("a sink without a callback never cancels")
}

fn validate_positions(positions: &[Point3<f64>]) -> Result<()> {
    ensure_arg(positions.len() < u32::MAX as usize, || {
        format!(
            "{} vertices exceed the limit of {}",
            positions.len(),
            u32::MAX - 1
        )
    })?;
    ensure_geometry(positions.len() >= 4, || {
        format!(
            "a surface needs at least 4 vertices, got {}",
            positions.len()
        )
    })?;
    if let Some(i) = positions
        .iter()
        .position(|p| !p.iter().all(|c| c.is_finite()))
    {
        return Err(crate::Error::InvalidGeometry(format!(
            "vertex {i} has a non-finite coordinate {:?}",
            positions[i].coords.as_slice()
        )));
    }
    let (lo, hi) = bounding_box(positions);
    let diagonal = (hi - lo).norm();
    // Coincident: no extent at all, or only rounding noise around a far-away point.
    let magnitude = lo.coords.abs().max().max(hi.coords.abs().max());
    ensure_geometry(diagonal > 1e-12 * magnitude && diagonal > 0.0, || {
        "all vertices are coincident".into()
    })?;
    ensure_geometry(
        distance_from_principal_line(positions) > DEGENERATE_TOLERANCE * diagonal,
        || "all vertices lie on one line".into(),
    )
}

/// The largest distance of a point from the principal line of all points (through their
/// centroid along the covariance's dominant eigenvector). Unlike an eigenvalue, this
/// distance carries no rounding noise of the order of the model size for collinear input.
fn distance_from_principal_line(points: &[Point3<f64>]) -> f64 {
    let n = points.len() as f64;
    let centroid = points.iter().fold(Vector3::zeros(), |s, p| s + p.coords) / n;
    let cov = points.iter().fold(Matrix3::zeros(), |s, p| {
        let d = p.coords - centroid;
        s + d * d.transpose()
    }) / n;
    let eigen = cov.symmetric_eigen();
    let dominant = eigen.eigenvalues.imax();
    let axis: Vector3<f64> = eigen.eigenvectors.column(dominant).into_owned();
    points
        .iter()
        .map(|p| {
            let d = p.coords - centroid;
            (d - axis * d.dot(&axis)).norm()
        })
        .fold(0.0, f64::max)
}

fn normalised(normals: Vec<Vector3<f64>>, expected: usize) -> Result<Vec<Vector3<f64>>> {
    ensure_arg(normals.len() == expected, || {
        format!(
            "got {} normals for {expected} points; give one normal per point",
            normals.len()
        )
    })?;
    normals
        .into_iter()
        .enumerate()
        .map(|(i, n)| {
            let len = n.norm();
            ensure_geometry(len.is_finite() && len > 0.0, || {
                format!("normal {i} is zero or not finite: {:?}", n.as_slice())
            })?;
            Ok(n / len)
        })
        .collect()
}
