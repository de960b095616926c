//! Synthetic test scenes with ground truth, imitating the paper's experiments (§7,
//! Figures 7.1, 7.4, 7.5).
//!
//! Every scene is a plate: a regular grid (vertex `i` = grid node `i`, row-major along x)
//! with crease motifs embossed as ridges of height 0.01 and profile `exp(−(d/w)²)`,
//! `w = 0.006`, cut off at `3w`. Units are model units (think metres). The geometry does not
//! depend on the vertex count, only its sampling does, so the ground truth is the same
//! material region at every size; a ridge is resolved while the grid spacing `h` is below
//! about `w` (relief and windows from 20k vertices, the grid scene from about 120k; coarser
//! grids alias the ridges into jagged one-node lines). Meshes are a
//! single open sheet (topologically a disc, counter-clockwise triangles, normals pointing
//! to the embossed side); they are *not* closed, so no rim creases compete with the motifs.
//!
//! Base scenes ([`SCENE_NAMES`]):
//! - `relief-rigid`: a flat 1 × 0.6 plate with three leaves (rotated differently, the second
//!   mirrored) and two distractors, a pentagram and a three-spoke wheel. Group `leaf`, kind
//!   rigid.
//! - `relief-bent`: the same plate bent into an S along x (arc-length preserving, peak
//!   curvature 0.9), the relief displaced along the bent normal. Kind isometric.
//! - `relief-general`: each leaf warped non-isometrically in its own frame (anisotropic
//!   scale 0.78–1.25, shear, a smooth bump) before embossing, then bent. Kind general.
//! - `windows-folded`: a flat 1.3 × 0.6 façade with four gothic windows (pointed arch,
//!   mullion, transom, tracery circle); the last window folded onto a cylinder of radius
//!   0.25. Groups `windows` (4) and `window halves` (8, left/right alternating, each right half
//!   the mirror image of a left one). Kind isometric.
//! - `windows-general`: the façade stretched and sheared non-uniformly in its plane, then
//!   rolled onto a cylinder of radius 1.4. Kind general.
//! - `grid`: a flat 2.38 × 1.7 plate with 33 leaves (every third mirrored) and 2 distractors,
//!   for scaling benchmarks. Kind rigid. Its motifs are as large as the relief's, so it needs
//!   about 6.7× the vertices for the same resolution.
//!
//! Variants, by suffix on any base name:
//! - `-noisy`: displacement along the normal, Gaussian with σ = 0.1% of the bounding-box
//!   diagonal; 1% of the vertices are outliers displaced by ±(10–30)σ. Normals are those of
//!   the noisy mesh.
//! - `-points`: a point cloud: the grid nodes jittered in the plate plane by up to 0.2 h
//!   (so the points are not a perfect grid), with normals, no triangles.
//! - `-noisy-points`: the jittered points with the normal noise, plus 1% extra outlier
//!   points (indices after the surface points, uniform in the bounding box, random normals)
//!   that belong to no ground-truth instance.
//!
//! A ground-truth instance is the motif's footprint: the vertices inside its outline or
//! within 3w of a crease. Instances and distractors are pairwise disjoint. Everything is
//! deterministic for a seed (the seed drives noise, outliers and jitter; the layouts and
//! warps are fixed).

mod layouts;
mod motif;
mod plate;

use std::fmt;

use nalgebra::{Point3, Vector3};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use plate::Variant;

/// All scene names: the six base scenes, each also with `-noisy`, `-points` and
/// `-noisy-points` suffixes.
pub const SCENE_NAMES: &[&str] = &[
    "relief-rigid",
    "relief-bent",
    "relief-general",
    "windows-folded",
    "windows-general",
    "grid",
    "relief-rigid-noisy",
    "relief-bent-noisy",
    "relief-general-noisy",
    "windows-folded-noisy",
    "windows-general-noisy",
    "grid-noisy",
    "relief-rigid-points",
    "relief-bent-points",
    "relief-general-points",
    "windows-folded-points",
    "windows-general-points",
    "grid-points",
    "relief-rigid-noisy-points",
    "relief-bent-noisy-points",
    "relief-general-noisy-points",
    "windows-folded-noisy-points",
    "windows-general-noisy-points",
    "grid-noisy-points",
];

/// Smallest supported [`SceneOptions::vertices`].
pub const MIN_VERTICES: usize = 20_000;
/// Largest supported [`SceneOptions::vertices`].
pub const MAX_VERTICES: usize = 2_000_000;

/// How to generate a scene.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SceneOptions {
    /// Target number of surface vertices (grid nodes; outlier points of `-noisy-points`
    /// come on top, 1%), met within 1%. Range [`MIN_VERTICES`]..=[`MAX_VERTICES`].
    /// Default 40 000.
    pub vertices: usize,
    /// Seed of the noise, outliers and point jitter. Default 0.
    pub seed: u64,
}

impl Default for SceneOptions {
    fn default() -> Self {
        SceneOptions {
            vertices: 40_000,
            seed: 0,
        }
    }
}

/// What kind of symmetry relates a group's instances.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum GroupKind {
    /// Rigid motions and reflections.
    Rigid,
    /// Near-isometric bends.
    Isometric,
    /// General smooth deformations.
    General,
}

impl fmt::Display for GroupKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            GroupKind::Rigid => "rigid",
            GroupKind::Isometric => "isometric",
            GroupKind::General => "general",
        })
    }
}

/// One ground-truth symmetry: instances of one motif (or motif part).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct GroundTruthGroup {
    /// Human-readable name, e.g. `"leaf"`.
    pub name: String,
    /// How the instances are related.
    pub kind: GroupKind,
    /// Vertex indices of each instance, ascending; instances of a group are disjoint.
    pub instances: Vec<Vec<u32>>,
}

/// Ground truth of a scene, serialised as
/// `{"groups": [{"name", "kind", "instances": [[...]]}], "distractors": [[...]]}`.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct GroundTruth {
    /// The symmetries to be found.
    pub groups: Vec<GroundTruthGroup>,
    /// Vertex indices of motifs that repeat nowhere, ascending per distractor.
    pub distractors: Vec<Vec<u32>>,
}

impl GroundTruth {
    /// The JSON document (pretty-printed).
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("ground truth always serialises")
    }

    /// Parses the JSON document; malformed input gives `InvalidArgument`.
    pub fn from_json(text: &str) -> Result<Self> {
        serde_json::from_str(text)
            .map_err(|e| Error::InvalidArgument(format!("ground-truth JSON: {e}")))
    }
}

/// Dense correspondence of one vertex: the material point of the motif it shows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotifPoint {
    /// Index of the ground-truth group (always 0: the scene's first group).
    pub group: u32,
    /// Index of the instance within the group.
    pub instance: u32,
    /// Motif coordinates (model units, motif frame; mirroring and warps undone), so equal
    /// `uv` in two instances is the same material point.
    pub uv: [f64; 2],
}

/// A generated scene.
#[derive(Debug, Clone)]
pub struct Scene {
    /// The scene's name, as passed to [`generate`].
    pub name: String,
    /// #V vertex positions, model units.
    pub positions: Vec<Point3<f64>>,
    /// #V unit normals, pointing to the embossed side (outward).
    pub normals: Vec<Vector3<f64>>,
    /// #F counter-clockwise triangles; empty for point-cloud variants.
    pub triangles: Vec<[u32; 3]>,
    /// Grid spacing h along x, model units (the typical vertex spacing).
    pub spacing: f64,
    /// The analysis scale ε (model units) at which the scene's creases are resolved:
    /// 0.004, two thirds of the ridges' half-width, whatever the vertex count. The automatic
    /// ε (twice the sample spacing) is larger below about 150k vertices and blurs the ridges
    /// away (relief-rigid at 20k vertices: 2 feature vertices instead of ~35). Measured over
    /// relief-rigid/-bent and windows-folded/-general at 100k vertices, three sampling seeds
    /// each (summed L1 distance of each instance's degree histogram to the motif's): 68 at
    /// ε = 0.005, 64 at 0.0045, 52 at 0.004, 67 at 0.0035; the automatic ε (0.0049–0.0064)
    /// gave 118. The mesh must still resolve the ridges: at ε = 0.004 the same measure is
    /// 173 at 40k vertices (two grid spacings per ridge half-width), 18 at 300k.
    pub scale: f64,
    /// Which vertices form which instance.
    pub ground_truth: GroundTruth,
    /// `landmarks[g][i][k]`: the vertex of instance `i` of group `g` nearest to the motif's
    /// landmark `k` (junctions, crease ends, midpoints); landmark `k` is the same material
    /// point in every instance of a group (mirrored for mirrored instances and halves).
    pub landmarks: Vec<Vec<Vec<u32>>>,
    /// #V entries: for vertices in an instance of the first group, the motif point they
    /// show (for `window halves` the half is the sign of `uv[0]`); `None` elsewhere.
    pub motif_uv: Vec<Option<MotifPoint>>,
}

impl Scene {
    /// True for point-cloud variants.
    pub fn is_point_cloud(&self) -> bool {
        self.triangles.is_empty()
    }
}

/// Generates the scene `name` (one of [`SCENE_NAMES`]).
///
/// Fails with `InvalidArgument` for an unknown name or a vertex count outside
/// [`MIN_VERTICES`]..=[`MAX_VERTICES`].
pub fn generate(name: &str, opts: &SceneOptions) -> Result<Scene> {
    if !SCENE_NAMES.contains(&name) {
        return Err(Error::InvalidArgument(format!(
            "unknown scene {name:?}; valid names: {}",
            SCENE_NAMES.join(", ")
        )));
    }
    if !(MIN_VERTICES..=MAX_VERTICES).contains(&opts.vertices) {
        return Err(Error::InvalidArgument(format!(
            "scene vertex count {} out of range {MIN_VERTICES}..={MAX_VERTICES}",
            opts.vertices
        )));
    }
    let (base, points) = match name.strip_suffix("-points") {
        Some(base) => (base, true),
        None => (name, false),
    };
    let (base, noisy) = match base.strip_suffix("-noisy") {
        Some(base) => (base, true),
        None => (base, false),
    };
    let spec = match base {
        "relief-rigid" => layouts::relief(GroupKind::Rigid),
        "relief-bent" => layouts::relief(GroupKind::Isometric),
        "relief-general" => layouts::relief(GroupKind::General),
        "windows-folded" => layouts::windows(GroupKind::Isometric),
        "windows-general" => layouts::windows(GroupKind::General),
        _ => layouts::grid(),
    };
    Ok(plate::build(
        name,
        &spec,
        opts.vertices,
        opts.seed,
        Variant { noisy, points },
    ))
}
