//! `gisd_feature_vertex` and `gisd_feature_edge`: the feature graph as returned by the
//! analysis accessors.

use crate::features::{FeatureGraph, VertexKind};

/// What a feature-graph vertex is.
#[allow(non_camel_case_types)]
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum gisd_feature_kind {
    /// Where three or more crease lines meet.
    Crossing = 0,
    /// Where a crease line ends.
    DeadEnd = 1,
    /// A Gaussian-curvature peak (the intrinsic graph of `GISD_PRESET_INTRINSIC`).
    Peak = 2,
}

impl From<VertexKind> for gisd_feature_kind {
    fn from(k: VertexKind) -> Self {
        match k {
            VertexKind::Crossing => gisd_feature_kind::Crossing,
            VertexKind::DeadEnd => gisd_feature_kind::DeadEnd,
            VertexKind::Peak => gisd_feature_kind::Peak,
        }
    }
}

/// A vertex of the feature graph.
#[allow(non_camel_case_types)]
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct gisd_feature_vertex {
    /// Position on the surface, model units.
    pub position: [f64; 3],
    /// Unit outward surface normal there.
    pub normal: [f64; 3],
    /// Crossing, dead end or peak.
    pub kind: gisd_feature_kind,
    /// Peaks: +1 elliptic (Gaussian curvature > 0), −1 hyperbolic (< 0); 0 for crossings
    /// and dead ends.
    pub sign: i32,
    /// Index of the sample the vertex sits at (see `gisd_analysis_samples`).
    pub sample: u32,
}

/// An edge of the feature graph: a line on the surface between two vertices.
#[allow(non_camel_case_types)]
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct gisd_feature_edge {
    /// Index of the start vertex.
    pub from: u32,
    /// Index of the end vertex.
    pub to: u32,
    /// Length along the line, model units.
    pub length: f64,
    /// Mean signed geodesic curvature, 1/model units; positive = turning left, towards
    /// n × t for the travel direction t (from → to) and the outward normal n.
    pub curvature: f64,
    /// Unit tangent at `from`, in its tangent plane, pointing into the edge.
    pub tangent_from: [f64; 3],
    /// Unit tangent at `to`, in its tangent plane, pointing into the edge.
    pub tangent_to: [f64; 3],
    /// First point of the edge's polyline in the array of `gisd_analysis_feature_polylines`
    /// (in points, not doubles).
    pub polyline_offset: usize,
    /// Number of polyline points, from `from` to `to`, both ends included.
    pub polyline_count: usize,
}

/// The C copy of a feature graph: vertices, edges and all edges' polylines in one array.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct FeatureArrays {
    pub vertices: Vec<gisd_feature_vertex>,
    pub edges: Vec<gisd_feature_edge>,
    pub points: Vec<[f64; 3]>,
}

impl From<&FeatureGraph> for FeatureArrays {
    fn from(g: &FeatureGraph) -> Self {
        let vertices = g
            .vertices
            .iter()
            .map(|v| gisd_feature_vertex {
                position: v.position.into(),
                normal: v.normal.into(),
                kind: v.kind.into(),
                sign: v.sign.into(),
                sample: v.sample,
            })
            .collect();
        let mut points = Vec::with_capacity(g.edges.iter().map(|e| e.polyline.len()).sum());
        let edges = g
            .edges
            .iter()
            .map(|e| {
                let polyline_offset = points.len();
                points.extend(e.polyline.iter().map(|&p| <[f64; 3]>::from(p)));
                gisd_feature_edge {
                    from: e.from,
                    to: e.to,
                    length: e.length,
                    curvature: e.curvature,
                    tangent_from: e.tangents[0].into(),
                    tangent_to: e.tangents[1].into(),
                    polyline_offset,
                    polyline_count: e.polyline.len(),
                }
            })
            .collect();
        FeatureArrays {
            vertices,
            edges,
            points,
        }
    }
}
