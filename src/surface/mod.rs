//! Surface input and its sampled representation (paper §3, §4.1 "Feature Scale and
//! Preprocessing").
//!
//! [`SurfaceInput`] holds the caller's validated, copied data. [`sample`] turns it into a
//! [`SampledSurface`] at scale ε: Poisson-disk samples for meshes, the points themselves for
//! point clouds (with PCA normals when none are given), resampled so that no two samples are
//! closer than `min_spacing`·ε, plus the topology graph used by every later stage.

mod input;

pub use input::SurfaceInput;

use nalgebra::{Point3, Vector3};

use crate::error::Result;
use crate::progress::Progress;

/// Options of the sampling stage. Lengths are in units of ε.
#[derive(Debug, Clone, PartialEq)]
pub struct SamplingOptions {
    /// Poisson-disk radius used to sample meshes, in ε. Default 0.5.
    pub mesh_spacing: f64,
    /// Resampling: points closer than this to an already kept point are dropped, in ε.
    /// Default 0.25 (paper).
    pub min_spacing: f64,
    /// Neighbours per sample in the topology graph. Default 12 (paper).
    pub topology_k: usize,
    /// Topology-graph edges longer than this are dropped, in ε. Default 3 (paper).
    pub topology_max_edge: f64,
    /// Neighbours used for PCA normals of point clouds without normals. Default 12.
    pub normal_k: usize,
    /// Automatic ε = this factor × the input's typical spacing. Default 2.
    pub auto_scale_factor: f64,
}

impl Default for SamplingOptions {
    fn default() -> Self {
        SamplingOptions {
            mesh_spacing: 0.5,
            min_spacing: 0.25,
            topology_k: 12,
            topology_max_edge: 3.0,
            normal_k: 12,
            auto_scale_factor: 2.0,
        }
    }
}

impl SamplingOptions {
    /// Checks every field.
    pub fn validate(&self) -> Result<()> {
        todo!()
    }
}

/// The sampled surface every later stage works on.
#[derive(Debug, Clone)]
pub struct SampledSurface {
    /// ε in model units.
    pub scale: f64,
    /// Sample positions, model units.
    pub positions: Vec<Point3<f64>>,
    /// Unit normals, one per sample, pointing outward.
    pub normals: Vec<Vector3<f64>>,
    /// For each caller vertex, the index of its nearest sample.
    pub vertex_to_sample: Vec<u32>,
    /// k-nearest-neighbour graph over the samples.
    pub topology: TopologyGraph,
}

/// Symmetric k-nearest-neighbour graph over the samples (compressed sparse rows).
#[derive(Debug, Clone, Default)]
pub struct TopologyGraph {}

/// ε chosen automatically: `opts.auto_scale_factor` × the input's typical spacing.
pub fn auto_scale(input: &SurfaceInput, opts: &SamplingOptions) -> f64 {
    let _ = (input, opts);
    todo!()
}

/// Samples `input` at scale `scale` (model units, > 0).
pub fn sample(
    input: &SurfaceInput,
    scale: f64,
    seed: u64,
    opts: &SamplingOptions,
    progress: &mut Progress,
) -> Result<SampledSurface> {
    let _ = (input, scale, seed, opts, progress);
    todo!()
}
