//! Surface input and its sampled representation (paper §3, §4.1 "Feature Scale and
//! Preprocessing").
//!
//! [`SurfaceInput`] holds the caller's validated, copied data. [`sample`] turns it into a
//! [`SampledSurface`] at scale ε:
//!
//! - **Cleaning** (before anything else): the outlier test ([`outliers`]) measures every
//!   input vertex's distance from a robust quadric fit of its neighbours and the input's
//!   noise level σ̂; point-cloud outliers are dropped, mesh outlier vertices moved into
//!   their rings (the centroid of their inlier neighbours). When σ̂ exceeds
//!   `smoothing.noise_level`·ε and is noise rather than detail the mesh resolves coarsely
//!   (`NOISE_CORRELATION`), the remaining vertices are projected onto their MLS surface
//!   ([`smoothing`]); meshes are repaired and smoothed only then
//!   (`clean_meshes`, [`MeshCleaning`]). Clean input (no outlier, no noise) is used exactly
//!   as given.
//! - **Meshes** are sampled by uniform Poisson-disk sampling (see [`poisson`]) at radius
//!   `r = max(mesh_spacing, min_spacing)·ε`, so no resampling is needed. With
//!   `mesh_vertex_samples`, and always for a mesh the cleaning smoothed, the vertices are
//!   the first candidates (not those at a crease corner): smoothed vertices lie on the MLS
//!   surface, the triangles between them only near it (see `mesh_vertex_samples`).
//!   Samples lie on the Phong-tessellated triangles, not the flat ones (which sag inside
//!   the surface the mesh approximates), and take the interpolated vertex normals
//!   (counter-clockwise = outward); corners across a crease sharper than
//!   `crease_angle_degrees` keep the face normal and are not displaced, so sharp edges,
//!   which the crease detector must see, stay sharp. About [`expected_sample_count`]`(area,
//!   r)` samples result when the vertices are far apart or not used, up to twice that when
//!   they are about `r` apart.
//! - **Point clouds**: the samples are the points, resampled greedily in input order so that
//!   no two are closer than `min_spacing`·ε (paper: 0.25 ε). Given normals are used as given
//!   (normalised); otherwise PCA normals over `normal_k` neighbours are oriented
//!   consistently along a minimum spanning tree of the topology graph (Hoppe et al. 1992:
//!   weights `1 − |nᵢ·nⱼ|`, each component's root pointing away from its centroid).
//! - Samples are stored in Morton order for cache locality. Every caller vertex maps to its
//!   nearest sample ([`SampledSurface::vertex_to_sample`]), so per-sample results can be
//!   handed back per vertex.
//! - The [`TopologyGraph`] joins each sample to its `topology_k` nearest neighbours, edges
//!   longer than `topology_max_edge`·ε dropped, symmetrised by union. Geodesic distances are
//!   computed over it by Dijkstra ([`Dijkstra`], [`geodesic_distances`],
//!   [`geodesic_voronoi`]).
//!
//! **Automatic scale** ([`auto_scale`]): ε = `auto_scale_factor` × the input's typical
//! spacing, where the typical spacing is the median edge length of a mesh (over at most
//! 20 000 evenly strided triangles, zero-length edges ignored) or, for a point cloud, its
//! density spacing 1/√(points per area): the median over at most 20 000 evenly strided
//! points of `r₈·√(π/8)`, `r₈` the distance to the 8th nearest other point (duplicates
//! ignored), since 8 points of a uniform density ρ fill a disc of radius √(8/(πρ)) (a cloud
//! of n > 2¹⁸ points: over a seeded random subsample of m ≈ 2¹⁸ of them, times √(m/n), so
//! that the cost does not grow with the cloud). The
//! nearest-neighbour distance would not do: on a random (not blue-noise) cloud its median
//! is only 0.47/√ρ, and an ε from it leaves about a sixth of the points with fewer than 8
//! neighbours in their MLS support (5000 random points on a sphere: 741 fell back to zero
//! curvature). With the defaults (factor 2, mesh spacing 0.5) a mesh is sampled at about
//! its own vertex spacing.
//!
//! **Sample budget** (`auto_max_samples`, default 150 000): where a mesh's Poisson-disk
//! sampling at that ε would give more samples, the automatic ε is raised to the one giving
//! about that many: A/(1.78·(`mesh_spacing`·ε)²) samples of an area A (see
//! [`poisson::SAMPLE_AREA`]) estimated from the strided triangles, or for n points of
//! density spacing s as n·s². A point cloud gets the same ε as a mesh of the same surface
//! and keeps up to 4× as many samples (resampled `min_spacing` = 0.25 ε apart, not 0.5 ε).
//! A finer mesh of the same object then keeps the coarser one's ε instead of one at which
//! its features are wider than ε and no longer found as lines: relief-rigid at 1M vertices
//! got ε = 0.0014 (594 625 samples) and no symmetry; now 0.0031 (151 521 samples) and all
//! three leaves; at 0.0024 (about 250 000 samples) too, but with a dense stage 3× as long.
//! Its 1M-point cloud found them at 0.0031 in 38 s of CPU and at 0.006 (a budget on its own
//! samples) in 92 s: the caller's vertices' curvature fits grow with ε². `gisd
//! curvature` turns the budget off (per-vertex curvature at the input's resolution).

mod geodesic;
mod grid;
mod input;
mod normals;
pub mod outliers;
pub mod poisson;
mod resample;
pub mod smoothing;
mod topology;

pub use geodesic::{geodesic_distances, geodesic_voronoi, Dijkstra};
pub use input::SurfaceInput;
pub use outliers::OutlierOptions;
pub use poisson::expected_sample_count;
pub use smoothing::SmoothingOptions;
pub use topology::TopologyGraph;

use nalgebra::{Point3, Vector3};

use crate::error::{ensure_arg, Error, Result};
use crate::progress::{par_map, Progress};
use crate::spatial::{morton_order_with_progress, PointIndex};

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
    /// The automatic ε is raised where `auto_scale_factor` would give more samples than
    /// about this (0 = never), so that a finer mesh or denser scan of the same object is
    /// analysed at the same scale, not at one its features are too wide to be seen at (see
    /// the module docs); 0 or >= 4. Default 150 000.
    pub auto_max_samples: usize,
    /// Meshes: a triangle corner whose vertex normal deviates from the face normal by more
    /// than this is a crease corner and not rounded by the Phong placement, in degrees, in
    /// [0, 90). Default 30.
    pub crease_angle_degrees: f64,
    /// Resource limit: the most samples the stage may produce, in 4..=`u32::MAX − 1`;
    /// checked before the samples are allocated (meshes: against the expected Poisson-disk
    /// count plus 10 %, and the final count; point clouds: against the points left after
    /// resampling, and for a cloud of more points than the limit, before the outlier test,
    /// against half of its raw points left after resampling), exceeding it fails
    /// with `OutOfMemory`. About 0.5 kB of memory per sample through the feature stage.
    /// Default 20 000 000.
    pub max_samples: usize,
    /// Outlier test before sampling (see [`outliers`]): point-cloud outliers are dropped,
    /// mesh outlier vertices moved into their rings ([`outliers::Outliers::moved_into_rings`]).
    pub outliers: OutlierOptions,
    /// MLS smoothing of noisy input before sampling (see [`smoothing`]), decided by the
    /// outlier test's noise estimate.
    pub smoothing: SmoothingOptions,
    /// When meshes are repaired and smoothed (point clouds always are). Default
    /// [`MeshCleaning::WhenNoisy`].
    pub clean_meshes: MeshCleaning,
    /// Meshes: the vertices are the Poisson-disk sampling's first candidates (see
    /// [`poisson`]), so a vertex that becomes a sample shares its curvature fit with the
    /// caller's vertex (about half the curvature stage's time on meshes whose vertices are
    /// farther apart than the Poisson radius); false: area-weighted candidates only.
    /// Default false: the feature graph is less stable on vertex-first samples. Over
    /// sampling seeds 0–11 of the five clean base scenes (100k vertices), the leaves and
    /// windows whose feature subgraph has exactly the motif's junction degrees (the test of
    /// `tests/features.rs`): 202 of 204 with area-weighted samples, 189 with vertex-first
    /// ones (relief-general 29 of 36 against 35, windows-general 44 of 48 against 48; see
    /// [`poisson`]). The benchmark and the CGAL tests measure both. A mesh the cleaning
    /// smoothed (noisy) is always sampled at its vertices first: they were projected onto
    /// their MLS surface, while the Phong triangles between them carry what noise is left
    /// in their normals. Measured on the five noisy base meshes at 100k vertices, sampling
    /// seeds 0–2 (`eval_scenes`): 48 of 51 instances either way, windows-folded-noisy 12
    /// of 12 windows against 11 (its seed 0 is `tests/detection.rs`'s noisy mesh case),
    /// windows-general-noisy 11 against 12, relief-rigid and -bent all, relief-general 7
    /// of 9 either way.
    pub mesh_vertex_samples: bool,
}

/// When the outlier repair and the smoothing apply to a mesh (see [`SamplingOptions`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MeshCleaning {
    /// Meshes are used as given (the outlier test is not run; their noise level is 0).
    Never,
    /// Meshes are cleaned like point clouds: outlier vertices moved into their rings, noisy
    /// ones smoothed.
    Always,
    /// Meshes are cleaned only when their measured σ̂ exceeds `smoothing.noise_level`·ε and
    /// is noise rather than detail resolved coarsely (see `NOISE_CORRELATION`): a noisy
    /// scan is repaired, a clean reconstruction is not touched, even where the outlier test
    /// flags vertices of a coarse mesh's thin parts (on CGAL's elephant such a repair moved
    /// vertices, and its curvature no longer agreed with CGAL's to the tested 0.73).
    WhenNoisy,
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
            auto_max_samples: 150_000,
            crease_angle_degrees: 30.0,
            max_samples: 20_000_000,
            outliers: OutlierOptions::default(),
            smoothing: SmoothingOptions::default(),
            clean_meshes: MeshCleaning::WhenNoisy,
            mesh_vertex_samples: false,
        }
    }
}

impl SamplingOptions {
    /// Checks every field; the message names the first offending one.
    pub fn validate(&self) -> Result<()> {
        let positive = |name: &str, v: f64, max: f64| {
            ensure_arg(v.is_finite() && v > 0.0 && v <= max, || {
                format!("sampling.{name} must be finite, > 0 and <= {max}, got {v}")
            })
        };
        positive("mesh_spacing", self.mesh_spacing, 100.0)?;
        positive("min_spacing", self.min_spacing, 100.0)?;
        positive("topology_max_edge", self.topology_max_edge, 1000.0)?;
        positive("auto_scale_factor", self.auto_scale_factor, 1000.0)?;
        let crease = self.crease_angle_degrees;
        ensure_arg((0.0..90.0).contains(&crease), || {
            format!("sampling.crease_angle_degrees must be in [0, 90), got {crease}")
        })?;
        ensure_arg((1..=64).contains(&self.topology_k), || {
            format!(
                "sampling.topology_k must be in 1..=64, got {}",
                self.topology_k
            )
        })?;
        ensure_arg((3..=64).contains(&self.normal_k), || {
            format!("sampling.normal_k must be in 3..=64, got {}", self.normal_k)
        })?;
        let limit = u32::MAX as usize - 1;
        ensure_arg((4..=limit).contains(&self.max_samples), || {
            format!(
                "sampling.max_samples must be in 4..={limit}, got {}",
                self.max_samples
            )
        })?;
        let budget = self.auto_max_samples;
        ensure_arg(budget == 0 || budget >= 4, || {
            format!("sampling.auto_max_samples must be 0 (no budget) or >= 4, got {budget}")
        })?;
        self.outliers.validate()?;
        self.smoothing.validate()
    }
}

/// The sampled surface every later stage works on.
#[derive(Debug, Clone)]
pub struct SampledSurface {
    /// ε in model units.
    pub scale: f64,
    /// Guaranteed minimum distance between two samples, model units (the Poisson radius for
    /// meshes, `min_spacing`·ε for point clouds).
    pub spacing: f64,
    /// Sample positions, model units, in Morton order.
    pub positions: Vec<Point3<f64>>,
    /// Unit normals, one per sample, pointing outward.
    pub normals: Vec<Vector3<f64>>,
    /// Where each sample came from: its triangle (meshes) or its input point (point clouds).
    pub origin: Vec<u32>,
    /// For each caller vertex, the index of its nearest sample.
    pub vertex_to_sample: Vec<u32>,
    /// k-nearest-neighbour graph over the samples.
    pub topology: TopologyGraph,
    /// The input's robust noise level σ̂ measured by the outlier test (1.4826 × the median
    /// distance of the input points from their neighbours' fit, before any smoothing; at
    /// half the test's radius when that is much smaller, i.e. the fit error is detail, not
    /// noise), model units; 0 when the test is off (and for meshes with
    /// [`MeshCleaning::Never`]).
    pub noise: f64,
    /// True when the input measured as noisy and was MLS-smoothed before sampling (see the
    /// module docs); the feature stage then works at a larger scale
    /// ([`crate::features::FeatureOptions::max_relative_noise`]).
    pub smoothed: bool,
}

impl SampledSurface {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.positions.len()
    }

    /// True when there are no samples.
    pub fn is_empty(&self) -> bool {
        self.positions.is_empty()
    }
}

/// The point-cloud spacing of [`auto_scale`] comes from the distance to this many nearest
/// other points.
const DENSITY_NEIGHBOURS: usize = 8;

/// Largest number of triangles or points [`auto_scale`] looks at.
const AUTO_SCALE_SUBSAMPLE: usize = 20_000;

/// ε chosen automatically: `opts.auto_scale_factor` × the input's typical spacing (median
/// edge length of a mesh, density spacing of a point cloud; see the module docs), raised
/// where a mesh sampling at it would give more than about `opts.auto_max_samples` samples.
/// Returns 0 when every measured spacing is zero.
pub fn auto_scale(input: &SurfaceInput, opts: &SamplingOptions) -> f64 {
    let stride = |n: usize| n.div_ceil(AUTO_SCALE_SUBSAMPLE).max(1);
    // Typical spacings, and a mesh's surface area (a point cloud's follows from its
    // spacing below).
    let (mut spacings, mesh_area): (Vec<f64>, Option<f64>) = if input.is_mesh() {
        let tris = &input.triangles;
        let corners: Vec<[Point3<f64>; 3]> = tris
            .iter()
            .step_by(stride(tris.len()))
            .map(|t| t.map(|v| input.positions[v as usize]))
            .collect();
        let area: f64 = corners
            .iter()
            .map(|p| 0.5 * (p[1] - p[0]).cross(&(p[2] - p[0])).norm())
            .sum();
        let spacings = corners
            .iter()
            .flat_map(|p| {
                [
                    (p[1] - p[0]).norm(),
                    (p[2] - p[1]).norm(),
                    (p[0] - p[2]).norm(),
                ]
            })
            .collect();
        (
            spacings,
            Some(area / corners.len().max(1) as f64 * tris.len() as f64),
        )
    } else {
        let (pts, thinning) = density_subsample(&input.positions);
        let index = PointIndex::new(&pts);
        let spacings = pts
            .iter()
            .step_by(stride(pts.len()))
            .filter_map(|p| {
                index
                    .nearest_k(p, DENSITY_NEIGHBOURS + 8)
                    .into_iter()
                    .map(|nb| nb.distance)
                    .filter(|&d| d > 0.0)
                    .nth(DENSITY_NEIGHBOURS - 1)
                    .map(|r| r * (std::f64::consts::PI / DENSITY_NEIGHBOURS as f64).sqrt())
                    .map(|spacing| spacing * thinning)
            })
            .collect();
        (spacings, None)
    };
    spacings.retain(|&d| d > 0.0);
    if spacings.is_empty() {
        return 0.0;
    }
    let mid = spacings.len() / 2;
    let (_, median, _) = spacings.select_nth_unstable_by(mid, f64::total_cmp);
    let median = *median;
    let resolution_scale = opts.auto_scale_factor * median;
    let budget = opts.auto_max_samples;
    if budget == 0 {
        return resolution_scale;
    }
    // A density spacing s means one point per s² of area.
    let area = mesh_area.unwrap_or(median * median * input.positions.len() as f64);
    // The ε at which a Poisson-disk sampling of radius `mesh_spacing`·ε gives `budget`
    // samples (see `expected_sample_count`).
    let budget_scale = (area / (poisson::SAMPLE_AREA * budget as f64)).sqrt() / opts.mesh_spacing;
    resolution_scale.max(budget_scale)
}

/// Most points [`auto_scale`] indexes for a point cloud's density spacing (one k-d tree):
/// `Analysis::new`, which calls it, reports no progress and cannot be cancelled, so its
/// cost must not grow with the cloud (about 90 ms of one core, most of it the 20 000
/// queries; `cargo run --release --example cancel_latency`).
const AUTO_SCALE_POINTS: usize = 1 << 18;

/// Seed of [`density_subsample`]'s choice.
const AUTO_SCALE_SEED: u64 = 0x5ca1e;

/// The points whose density [`auto_scale`] measures and the factor from their spacing to
/// that of `points`: `points` itself (factor 1) up to [`AUTO_SCALE_POINTS`], otherwise a
/// seeded random subsample of about that many (each point drawn at most once, in input
/// order), whose density is `m/n` times the cloud's, so the factor is √(m/n). A random
/// subsample of a random cloud is a random cloud: the two measures agree (to 0.05 % on
/// 600 000 random points on a sphere, `tests/hardening.rs`); on a more regular cloud they
/// differ by the regularity's effect on r₈ (the 2M-point relief scene, a jittered grid:
/// 2.3 % smaller).
fn density_subsample(points: &[Point3<f64>]) -> (std::borrow::Cow<'_, [Point3<f64>]>, f64) {
    use rand::{RngExt, SeedableRng};
    if points.len() <= AUTO_SCALE_POINTS {
        return (points.into(), 1.0);
    }
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(AUTO_SCALE_SEED);
    let mut ids: Vec<usize> = (0..AUTO_SCALE_POINTS)
        .map(|_| rng.random_range(0..points.len()))
        .collect();
    ids.sort_unstable();
    ids.dedup();
    let thinning = (ids.len() as f64 / points.len() as f64).sqrt();
    let subsample: Vec<Point3<f64>> = ids.into_iter().map(|i| points[i]).collect();
    (subsample.into(), thinning)
}

/// `OutOfMemory` when `count` samples exceed the `max_samples` limit.
pub(crate) fn check_sample_limit(count: f64, max_samples: usize) -> Result<()> {
    if count <= max_samples as f64 {
        return Ok(());
    }
    Err(Error::OutOfMemory(format!(
        "sampling at this scale would give about {count:.3e} samples, more than \
         sampling.max_samples = {max_samples}; increase the scale or raise max_samples"
    )))
}

/// The input after the outlier test and the smoothing.
struct Cleaned {
    /// Indices of the vertices kept: all of a mesh's (its outliers moved into their rings),
    /// a point cloud's inliers.
    kept: Vec<u32>,
    /// Their positions.
    positions: Vec<Point3<f64>>,
    /// Whether they were MLS-smoothed (the input measured as noisy).
    smoothed: bool,
}

/// Noise is uncorrelated from point to point, the misfit of detail a coarse mesh resolves
/// is not: σ̂ counts as noise only when the residuals of neighbouring points correlate less
/// than this ([`outliers::Outliers::residual_correlation`]); otherwise the fit at half the radius
/// gives the noise level (an upper bound, as a misfit shrinks with the radius). Measured:
/// the noisy scenes 0.19–0.29 (relief-rigid-noisy 0.29, windows-folded-noisy 0.19,
/// relief-rigid-noisy-points 0.27, windows-general-noisy 0.23), CGAL's elephant 0.61 at
/// the CGAL comparison's ε = 0.025 and 0.83 at 0.05, armadillo 0.44 at its comparison's
/// ε = 1.59 and 0.90 at 4. (The earlier test, σ̂ at half the radius against σ̂ with a cut
/// at 0.6 of it, put the elephant at 0.60 and windows-general-noisy at 0.55, both on the
/// wrong side.)
const NOISE_CORRELATION: f64 = 0.5;

/// The input after the outlier test and the smoothing (`None` when neither changed it),
/// and its noise level σ̂ (model units, 0 when the test is off; see [`NOISE_CORRELATION`]).
fn clean(
    input: &SurfaceInput,
    scale: f64,
    opts: &SamplingOptions,
    progress: &mut Progress,
) -> Result<(Option<Cleaned>, f64)> {
    let smoothing = opts.smoothing.window * scale;
    let mesh = input.is_mesh();
    if opts.outliers.threshold == 0.0 || (mesh && opts.clean_meshes == MeshCleaning::Never) {
        progress.report(1.0)?;
        return Ok((None, 0.0));
    }
    let noise = outliers::detect(
        &input.positions,
        scale,
        &opts.outliers,
        &mut progress.sub(0.0, 0.25),
    )?;
    // Noise or detail: see [`NOISE_CORRELATION`].
    let mut sigma = noise.sigma;
    let above = sigma > opts.smoothing.noise_level * scale;
    let noisy = above
        && noise.residual_correlation(&input.positions, &mut progress.sub(0.25, 0.3))?
            < NOISE_CORRELATION;
    if above && !noisy {
        let half = OutlierOptions {
            radius: 0.5 * opts.outliers.radius,
            ..opts.outliers.clone()
        };
        let fine = outliers::detect(&input.positions, scale, &half, &mut progress.sub(0.3, 0.4))?;
        sigma = sigma.min(fine.sigma);
    }
    let smooth = smoothing > 0.0 && noisy;
    let skip_mesh = mesh && opts.clean_meshes == MeshCleaning::WhenNoisy && !noisy;
    if skip_mesh || (noise.count() == 0 && !smooth) {
        progress.report(1.0)?;
        return Ok((None, sigma));
    }
    let (kept, mut points): (Vec<u32>, Vec<Point3<f64>>) = if mesh {
        let moved = noise.moved_into_rings(
            &input.positions,
            &input.triangles,
            scale,
            &mut progress.sub(0.4, 0.5),
        )?;
        ((0..moved.len() as u32).collect(), moved)
    } else {
        (input.positions.iter().enumerate())
            .filter(|&(i, _)| !noise.is_outlier(i))
            .map(|(i, p)| (i as u32, *p))
            .unzip()
    };
    if smooth {
        points = smoothing::smooth(&points, smoothing, &mut progress.sub(0.5, 1.0))?;
    }
    progress.report(1.0)?;
    let cleaned = Cleaned {
        kept,
        positions: points,
        smoothed: smooth,
    };
    Ok((Some(cleaned), sigma))
}

/// Samples `input` at scale `scale` (ε, model units, > 0) with random seed `seed` (meshes
/// only; point clouds are processed deterministically). Reports `progress` for
/// `Stage::Samples`, ending with 1.0.
///
/// Expected count: a mesh of area `A` gives about
/// [`expected_sample_count`]`(A, r)` = `A / (1.78 r²)` samples at the Poisson radius
/// `r = max(mesh_spacing, min_spacing)·ε` (within a few percent) when its vertices are
/// much farther apart than `r` or `mesh_vertex_samples` is off, up to twice that when they
/// are about `r` apart (see [`poisson`]); a point cloud gives at most its point count.
///
/// Errors: `InvalidArgument` for bad options or scale, a scale so large that fewer than 4
/// samples remain, or so small that the sampling grid would exceed about 2·10⁶ cells per
/// axis; `OutOfMemory` when more than `opts.max_samples` samples would result (checked
/// before they are allocated); `Cancelled` when the progress callback asks to stop.
pub fn sample(
    input: &SurfaceInput,
    scale: f64,
    seed: u64,
    opts: &SamplingOptions,
    progress: &mut Progress,
) -> Result<SampledSurface> {
    opts.validate()?;
    ensure_arg(scale.is_finite() && scale > 0.0, || {
        format!("scale must be finite and > 0, got {scale}")
    })?;
    let spacing = opts.min_spacing * scale;
    // A cloud with more points than the limit: before the cleaning allocates some 200 B per
    // input point, the raw input is resampled, and it fails when even half of those samples
    // (the cleaning lowers the count by the outliers it drops) exceed the limit. Without a
    // cleaning, that resampling is the cloud's.
    let raw_thinned = if !input.is_mesh() && input.positions.len() > opts.max_samples {
        let kept = resample::thin(&input.positions, spacing, &mut progress.sub(0.0, 0.05))?;
        check_sample_limit(0.5 * kept.len() as f64, opts.max_samples)?;
        Some(kept)
    } else {
        None
    };
    let start = if raw_thinned.is_some() { 0.05 } else { 0.0 };
    let (cleaned, noise) = clean(input, scale, opts, &mut progress.sub(start, 0.1))?;
    let smoothed = cleaned.as_ref().is_some_and(|c| c.smoothed);
    let (spacing, positions, normals, origin) = if input.is_mesh() {
        let radius = opts.mesh_spacing.max(opts.min_spacing) * scale;
        let repaired = cleaned.map(|c| SurfaceInput {
            positions: c.positions,
            normals: None,
            triangles: input.triangles.clone(),
        });
        let s = poisson::sample_mesh(
            repaired.as_ref().unwrap_or(input),
            radius,
            opts.crease_angle_degrees,
            opts.mesh_vertex_samples || smoothed,
            opts.max_samples,
            seed,
            &mut progress.sub(0.1, 0.6),
        )?;
        (radius, s.positions, Some(s.normals), s.triangles)
    } else {
        let (points, kept) = match &cleaned {
            Some(Cleaned {
                kept, positions, ..
            }) => {
                let thinned = resample::thin(positions, spacing, &mut progress.sub(0.1, 0.2))?;
                let points = thinned.iter().map(|&k| positions[k as usize]).collect();
                (points, thinned.iter().map(|&k| kept[k as usize]).collect())
            }
            None => {
                let kept = match raw_thinned {
                    Some(kept) => kept,
                    None => resample::thin(&input.positions, spacing, &mut progress.sub(0.1, 0.2))?,
                };
                (
                    kept.iter().map(|&i| input.positions[i as usize]).collect(),
                    kept,
                )
            }
        };
        check_sample_limit(kept.len() as f64, opts.max_samples)?;
        let positions = points;
        let normals = input
            .normals
            .as_ref()
            .map(|n| kept.iter().map(|&i| n[i as usize]).collect());
        (spacing, positions, normals, kept)
    };
    ensure_arg(positions.len() >= 4, || {
        format!(
            "the scale {scale} is too large for this surface: it leaves {} samples (at least 4 \
             are needed); decrease the scale",
            positions.len()
        )
    })?;
    let order = morton_order_with_progress(&positions, &mut progress.sub(0.6, 0.605))?;
    let positions: Vec<Point3<f64>> = order.iter().map(|&i| positions[i as usize]).collect();
    let origin: Vec<u32> = order.iter().map(|&i| origin[i as usize]).collect();
    let normals: Option<Vec<Vector3<f64>>> =
        normals.map(|n| order.iter().map(|&i| n[i as usize]).collect());
    progress.sub(0.0, 0.61).report(1.0)?;
    let index = PointIndex::with_progress(&positions, &mut progress.sub(0.61, 0.62))?;

    let vertex_to_sample = par_map(input.vertex_count(), &mut progress.sub(0.62, 0.7), |v| {
        index.nearest(&input.positions[v]).map_or(0, |nb| nb.index)
    })?;
    let topology = TopologyGraph::build(
        &positions,
        &index,
        opts.topology_k,
        opts.topology_max_edge * scale,
        &mut progress.sub(0.7, 0.9),
    )?;
    let normals = match normals {
        Some(n) => n,
        None => {
            let mut n = normals::pca_normals(
                &positions,
                &index,
                opts.normal_k,
                &mut progress.sub(0.9, 0.96),
            )?;
            normals::orient(&positions, &mut n, &topology, &mut progress.sub(0.96, 1.0))?;
            n
        }
    };
    progress.report(1.0)?;
    Ok(SampledSurface {
        scale,
        spacing,
        positions,
        normals,
        origin,
        vertex_to_sample,
        topology,
        noise,
        smoothed,
    })
}
