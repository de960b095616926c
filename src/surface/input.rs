//! The caller's surface, validated and copied.

use nalgebra::{Point3, Vector3};

use crate::error::Result;

/// A point cloud (optionally with normals) or a triangle mesh, as given by the caller.
#[derive(Debug, Clone)]
pub struct SurfaceInput {
    /// Caller vertex positions.
    pub positions: Vec<Point3<f64>>,
    /// Caller normals (point clouds only; used as given after normalisation).
    pub normals: Option<Vec<Vector3<f64>>>,
    /// Triangles, counter-clockwise = outward; empty for a point cloud.
    pub triangles: Vec<[u32; 3]>,
}

impl SurfaceInput {
    /// A point cloud. Fails on NaN/Inf, fewer than 4 points, or degenerate extent.
    pub fn from_points(
        positions: Vec<Point3<f64>>,
        normals: Option<Vec<Vector3<f64>>>,
    ) -> Result<Self> {
        let _ = (positions, normals);
        todo!()
    }

    /// A triangle mesh. Fails on NaN/Inf, indices out of range, or zero total area.
    pub fn from_mesh(positions: Vec<Point3<f64>>, triangles: Vec<[u32; 3]>) -> Result<Self> {
        let _ = (positions, triangles);
        todo!()
    }

    /// Number of caller vertices.
    pub fn vertex_count(&self) -> usize {
        self.positions.len()
    }

    /// True for a triangle mesh.
    pub fn is_mesh(&self) -> bool {
        !self.triangles.is_empty()
    }
}
