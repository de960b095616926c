//! `gisd_preset` and `gisd_params`: the analysis parameters as a versioned plain C struct.

use std::ffi::c_int;
use std::mem::offset_of;

use super::status::gisd_status;
use super::Out;
use crate::curvature::CurvatureOptions;
use crate::deform::DeformOptions;
use crate::error::{ensure_arg, Error, Result};
use crate::features::FeatureOptions;
use crate::matching::{CurvatureCriterion, MatchingOptions, SetScore};
use crate::params::{Params, Preset};
use crate::surface::{MeshCleaning, OutlierOptions, SamplingOptions, SmoothingOptions};

/// Parameter presets, the starting point of `gisd_params_default`.
#[allow(non_camel_case_types)]
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum gisd_preset {
    /// Extrinsic crease features; lengths and geodesic distances ignored, coarse angles and
    /// curvature sign: finds parts that differ by general smooth deformations.
    Generalized = 0,
    /// Extrinsic crease features with strict tolerances: rigid and near-isometric parts.
    Isometric = 1,
    /// Gaussian-curvature peak features with strict tolerances: purely intrinsic.
    Intrinsic = 2,
}

/// The C value of a `gisd_preset`, received as a plain integer so that a value outside the
/// enumeration is reported instead of being undefined behaviour. Declared as `gisd_preset`
/// in the header.
pub type RawPreset = c_int;

impl gisd_preset {
    /// The library's preset for a C value, or `InvalidArgument`.
    fn from_raw(raw: RawPreset) -> Result<Preset> {
        [Preset::Generalized, Preset::Isometric, Preset::Intrinsic]
            .into_iter()
            .find(|&p| p as RawPreset == raw)
            .ok_or_else(|| {
                Error::InvalidArgument(format!(
                    "unknown gisd_preset {raw} (expected GISD_PRESET_GENERALIZED, \
                     GISD_PRESET_ISOMETRIC or GISD_PRESET_INTRINSIC)"
                ))
            })
    }
}

/// Analysis parameters. Fill with `gisd_params_default`, then change fields.
///
/// Versioning: `struct_size` is the size of the struct the caller compiled against
/// (`sizeof(gisd_params)`, written by `gisd_params_default`). gisd reads only that many
/// bytes; fields a caller built against an older header does not know take the defaults of
/// its `preset`. Fields are only ever appended.
///
/// Lengths marked "in ε" are multiples of the analysis scale `scale`; the defaults below
/// are those of `GISD_PRESET_GENERALIZED` (other presets may differ; read them with
/// `gisd_params_default`).
#[allow(non_camel_case_types)]
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct gisd_params {
    /// `sizeof(gisd_params)` as seen by the caller; a multiple of the struct's alignment,
    /// at least the offset of `scale`.
    pub struct_size: usize,
    /// The preset the other fields' defaults come from.
    pub preset: RawPreset,
    /// ε, the feature scale, in model units; 0 = automatic: `auto_scale_factor` times the
    /// input's typical spacing (median edge length of a mesh, density spacing 1/√(points
    /// per area) of a point cloud), raised to keep about `auto_max_samples` samples at
    /// most. Default 0.
    pub scale: f64,
    /// Seed of every random choice (sampling, matching); equal seeds give equal results.
    /// Default 0.
    pub seed: u64,
    /// Worker threads; 0 = all cores. Results do not depend on it. Default 0.
    pub threads: u32,
    /// Poisson-disk spacing used to sample meshes, in ε. Default 0.5.
    pub sample_spacing: f64,
    /// Resampling: samples closer than this to a kept one are dropped, in ε. Default 0.25.
    pub min_spacing: f64,
    /// Neighbours per sample in the topology graph. Default 12.
    pub topology_k: u32,
    /// Topology-graph edges longer than this are dropped, in ε. Default 3.
    pub topology_max_edge: f64,
    /// Neighbours used for the normals of point clouds given without normals. Default 12.
    pub normal_k: u32,
    /// Automatic ε = this factor times the input's typical spacing. Default 2.
    pub auto_scale_factor: f64,
    /// Mesh sampling: samples are placed on the Phong-tessellated triangles, except at
    /// corners whose vertex normal deviates from the face normal by more than this angle
    /// (sharp edges stay sharp), in degrees, in [0, 90). Default 30.
    pub crease_angle_degrees: f64,
    /// Curvature fit: neighbours farther than this from the fit centre are ignored, in ε.
    /// Default 2.
    pub mls_support: f64,
    /// Gaussian-curvature pass: half side of its unweighted square window, in ε.
    /// Default 1.15.
    pub gaussian_window: f64,
    /// Curvature fit: a point with fewer neighbours in its support (itself included) gets
    /// the fallback result (zero curvature); at least 6. Default 8.
    pub min_neighbours: u32,
    /// Feature-stage lengths and thresholds below (the counts excepted) must also be at
    /// most 1000.
    ///
    /// Feature lines: samples whose crease measure (dimensionless, `gisd_curvature.crease`)
    /// exceeds this are line candidates, > 0. Default 0.3.
    pub crease_threshold: f64,
    /// Feature lines: shrinking neighbourhood radius (graph distance), in ε, > 0.
    /// Default 1.5.
    pub shrink_radius: f64,
    /// Feature lines: shrinking iterations (0 = none), at most 100. Default 3.
    pub shrink_iterations: u32,
    /// Feature lines: radius of the sphere-crossing test that classifies line points, in ε,
    /// > 0. Default 3.
    pub sphere_radius: f64,
    /// Feature lines: sphere crossings closer than this count once; also the snapping
    /// distance of gap closing, in ε, > 0. Default 1.
    pub crossing_merge: f64,
    /// Feature lines: longest extension of a dead end when closing gaps, in ε, >= 0
    /// (0 = no gap closing). Default 8.
    pub gap_extension: f64,
    /// Feature lines: edges shorter than this ending in a dead end are dropped, in ε, >= 0.
    /// Default 6.
    pub min_spur_length: f64,
    /// Feature edges: arc length over which the end tangents are taken, in ε, > 0.
    /// Default 3.
    pub tangent_length: f64,
    /// Feature edges: half window (arc length) of the curve fits giving the geodesic
    /// curvature, in ε, > 0. Default 2.
    pub curve_window: f64,
    /// Intrinsic peaks (`GISD_PRESET_INTRINSIC`): |K|·ε² (dimensionless) averaged over a
    /// disc of radius 2ε must exceed this, > 0. Default 0.01.
    pub gaussian_threshold: f64,
    /// Intrinsic peaks: non-maximum suppression radius, in ε, > 0. Default 3.
    pub peak_separation: f64,
    /// Intrinsic peaks: each is joined to this many nearest peaks (geodesic), 1 to 64.
    /// Default 8.
    pub peak_neighbours: u32,
    /// Multi-resolution features: multipliers of ε at which features are extracted, each in
    /// (0, 100]; the first `feature_scale_count` entries are used. Defaults to the single
    /// multiplier 1 (the unused entries are 0).
    pub feature_scales: [f64; GISD_MAX_FEATURE_SCALES],
    /// Number of entries of `feature_scales` used, 1 to 4. Default 1.
    pub feature_scale_count: u32,
    /// Feature lines, hysteresis: a connected piece of candidates is kept only where some
    /// sample exceeds this multiple of `crease_threshold`; also the strength test of spur
    /// pruning; >= 1 (1 = plain thresholding). Default 3.
    pub crease_seed_factor: f64,
    /// Matching: compare edge lengths (0 = no, 1 = yes). Default 0 (generalized; 1 for the
    /// other presets).
    pub match_lengths: u32,
    /// Matching: σ of the edge-length criterion, in ε, > 0. Default 2.
    pub sigma_length: f64,
    /// Matching: compare geodesic distances to the vertices already matched (0 = no,
    /// 1 = yes). Default 0 (generalized; 1 for the other presets).
    pub match_geodesics: u32,
    /// Matching: σ of the geodesic-distance criterion (root-mean-square difference), in ε,
    /// > 0. Default 3.
    pub sigma_geodesic: f64,
    /// Matching: geodesic distances are computed up to (and cut off at) this radius, in ε,
    /// > 0. Default 100.
    pub geodesic_radius: f64,
    /// Matching: compare the angles between outgoing and incoming tangents (0 = no,
    /// 1 = yes). Default 1.
    pub match_angles: u32,
    /// Matching: σ of the angle criterion, in degrees, > 0. Default 30 (generalized; 20 for
    /// the other presets).
    pub sigma_angle_degrees: f64,
    /// Matching: how mean geodesic curvatures are compared. Defaults to
    /// `GISD_CURVATURE_CRITERION_SIGN` (generalized; `GISD_CURVATURE_CRITERION_VALUE` for the
    /// other presets).
    pub curvature_criterion: RawCurvatureCriterion,
    /// Matching: σ of the curvature criterion, in 1/ε (κ·ε, dimensionless), > 0.
    /// Default 0.01 (generalized; 0.02 for the other presets).
    pub sigma_curvature: f64,
    /// Matching: check the graph structure, degrees and subgraph isomorphy (0 = no,
    /// 1 = yes). Default 1.
    pub match_structure: u32,
    /// Matching: factor applied when the structure check fails, in [0, 1]. Default 0.25
    /// (the paper's; 0.5 for isometric).
    pub structure_penalty: f64,
    /// Matching: matches scoring below this are ignored, in [0, 1]. Default 0.2.
    pub min_edge_score: f64,
    /// Matching: instances with fewer vertex correspondences are dropped (k_min), >= 2.
    /// Default 5 (generalized and isometric; 4, the paper's, for intrinsic).
    pub min_instance_vertices: u32,
    /// Matching, feature skipping: a line may pass over up to this many vertices, 0 to 7.
    /// Default 3 (0 for the intrinsic preset).
    pub max_skip: u32,
    /// Matching: λ of the set score, per graph element, > 0 and <= 100. Default 0.2.
    pub lambda: f64,
    /// Matching: how instance sets are scored. Defaults to `GISD_SET_SCORE_ELEMENTS`.
    pub set_score: RawSetScore,
    /// Matching: inner-loop trials per extracted set, 1 to 1000000. Default 64.
    pub trials: u32,
    /// Matching: a set needs at least this many instances (the start instance included),
    /// >= 2. Default 2.
    pub min_instances: u32,
    /// Dense symmetries: thin-plate regulariser weight relative to the mean constraint
    /// weight per grid node (dimensionless), > 0. Default 1.
    pub lambda_reg: f64,
    /// Dense symmetries: grid spacing of the deformations, in ε, > 0. Default 2.
    pub grid_spacing: f64,
    /// Dense symmetries: conjugate gradients stop at this relative residual, during ICP and
    /// in the final pass, in (0, 0.5]. Default 0.001.
    pub cg_tolerance: f64,
    /// Dense symmetries: conjugate-gradient iterations per solve at most, >= 1.
    /// Default 1000.
    pub cg_max_iterations: u32,
    /// Dense symmetries: ICP iterations at most, >= 1. Default 30.
    pub icp_iterations: u32,
    /// Dense symmetries: ICP converges when the RMS motion of the deformed samples between
    /// two iterations is below this, in ε, > 0. Default 0.01.
    pub icp_tolerance: f64,
    /// Dense symmetries: closest-point pairs farther apart are ignored, in ε, > 0.
    /// Default 3.
    pub max_pair_distance: f64,
    /// Dense symmetries: closest-point pairs whose normals differ by more are ignored, in
    /// degrees, in (0, 180]. Default 60.
    pub max_normal_angle_degrees: f64,
    /// Dense symmetries: total weight of the feature correspondences during ICP relative to
    /// all closest-point pairs, >= 0. Default 0.1.
    pub feature_weight: f64,
    /// Dense symmetries: region growing treats a point-to-plane distance above this as a
    /// mismatch, in ε, > 0 (raised to 3 times the input's measured noise level when that is
    /// larger). Default 0.5.
    pub residual_threshold: f64,
    /// Dense symmetries: region growing stops only where at least this fraction of the
    /// instances collide or mismatch, in (0, 1]. Default 0.2.
    pub collision_fraction: f64,
    /// Dense symmetries: instances reach at most this far beyond the matched features (and
    /// the holes they enclose), in ε, > 0. Default 2.
    pub tight_margin: f64,
    /// Dense symmetries: margin of the urshape's box around the matched features, and its
    /// growth step, in ε, > 0. Default 4.
    pub domain_margin: f64,
    /// Dense symmetries: domain growths at most per set, <= 100. Default 3.
    pub max_domain_growths: u32,
    /// Dense symmetries: instances smaller than this fraction of the urshape are dropped,
    /// in [0, 1]. Default 0.25.
    pub min_instance_fraction: f64,
    /// Resource limit: the most samples sampling may produce, in [4, 2^32 − 2]; checked
    /// before the samples are allocated (about 0.5 kB of memory per sample through the
    /// feature stage), exceeding it fails with GISD_STATUS_OUT_OF_MEMORY. Default 20000000.
    pub max_samples: u32,
    /// Matching: combine the geodesic deviations to the matched vertices as the product of
    /// their Gaussians (1) rather than their root mean square (0). Default 0 (generalized,
    /// which ignores geodesics, and intrinsic; 1 for isometric).
    pub geodesic_product: u32,
    /// Matching: instances mapping fewer graph elements (vertices plus edges, discounted by
    /// exp(−D/`sigma_dispersion`)) than this fraction of their set's subgraph are dropped,
    /// in [0, 1]. Default 0.55 (0.5 for isometric, 0 for intrinsic).
    pub min_relative_instance_size: f64,
    /// Dense symmetries: samples with |κ1|·ε at least this (dimensionless; at least 3 times
    /// the surface's median) are relief, grown into like feature lines, so instances cover
    /// their creases' flanks; 0 = off, in [0, 1e6]. Default 0.4.
    pub relief_curvature: f64,
    /// Sampling, outlier test: an input point farther than this many robust standard
    /// deviations of all points' distances from the quadric fitted to its neighbours (and
    /// farther than `outlier_min_distance`) is an outlier: dropped from a point cloud, moved
    /// to the centroid of its inlier neighbours in a mesh (onto its fit when it has none);
    /// in [0, 1000], 0 = off (and no smoothing either). Default 5.
    pub outlier_threshold: f64,
    /// Sampling, outlier test: distances below this are never outliers, in ε, in [0, 1000].
    /// Default 1.
    pub outlier_min_distance: f64,
    /// Sampling, outlier test: each point's quadric is fitted to the points within this, in
    /// ε, in (0, 10]; a point with at most 3 of them is an outlier. Default 2.
    pub outlier_radius: f64,
    /// Sampling: input whose robust noise level exceeds this is smoothed (projected once
    /// onto its MLS surface), in ε, in [0, 100]. Default 0.1.
    pub smoothing_noise_level: f64,
    /// Sampling: Gaussian window of that smoothing, in ε, in [0, 100], 0 = never smooth.
    /// Default 1.5.
    pub smoothing_window: f64,
    /// Sampling: when the outlier repair and the smoothing apply to meshes (point clouds
    /// always get them): 0 never (used as given), 1 always, 2 only when the measured noise
    /// level says the mesh is noisy rather than coarse (a scan, not a clean
    /// reconstruction). Default 2.
    pub clean_meshes: u32,
    /// Feature lines: candidates closer than this to each other but far apart along the
    /// candidates, facing each other, one of them a bend, are joined before shrinking
    /// (an X-junction the classification split into two bends), in ε, >= 0 (0 = never).
    /// Default 2.5 (the windows' junctions at every sampling seed tried).
    pub bridge_distance: f64,
    /// Sampling: 1 = a mesh's vertices are the Poisson-disk sampling's first candidates,
    /// so a vertex that becomes a sample shares its curvature fit with the caller's vertex
    /// (about one fit per vertex instead of two); 0 = area-weighted candidates only.
    /// Default 0 (the scenes' detection is tuned on those samples).
    pub mesh_vertex_samples: u32,
    /// Matching: among overlapping instances a trial prefers the larger one, its size
    /// discounted by exp(−D/σ), D the variance of the log ratios of matched to start line
    /// lengths (0 for a copy at any uniform scale), dimensionless, > 0; the same discount
    /// applies to `min_relative_instance_size`. Default 0.2 (a window turned upside down,
    /// D ≈ 0.2, loses to the right map, D ≤ 0.02).
    pub sigma_dispersion: f64,
    /// Features of noisy input (the sampling measured it as noisy and smoothed it): every
    /// multiplier of `feature_scales` is raised by max(1, σ̂/(this·ε)), σ̂ the measured noise
    /// level, at most `feature_max_noise_scale`, so that σ̂ is at most this fraction of the
    /// features' scale; in (0, 100]. Default 0.25 (the noisy scenes' recall, see the README).
    pub feature_max_relative_noise: f64,
    /// The largest factor `feature_max_relative_noise` may raise the feature scales by, in
    /// [1, 100] (1 = never). Default 1.25.
    pub feature_max_noise_scale: f64,
    /// Automatic ε (`scale` 0): raised where `auto_scale_factor` would give more samples
    /// than about this, so that a finer mesh or denser scan of the same object is analysed
    /// at the same scale (0 = never, ε from the input's spacing alone, as `gisd curvature`
    /// does); 0 or >= 4. Default 150000.
    pub auto_max_samples: u64,
    /// Dense symmetries: an instance is dropped when its agreement (the fraction of the
    /// feature-line and relief points around the start instance that land, deformed by its
    /// first alignment, within 1.5 ε of such a point) is below this times the best of the
    /// set's other instances; in [0, 1], 0 = never. Default 0.65.
    pub min_feature_agreement: f64,
}

/// How the matching compares mean geodesic curvatures (`gisd_params.curvature_criterion`).
#[allow(non_camel_case_types)]
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum gisd_curvature_criterion {
    /// Curvature is not compared.
    Ignore = 0,
    /// The values are compared.
    Value = 1,
    /// Only opposite bending is penalised.
    Sign = 2,
}

/// The C value of a `gisd_curvature_criterion`, as a plain integer (see [`RawPreset`]).
pub type RawCurvatureCriterion = c_int;

/// How instance sets are scored (`gisd_params.set_score`), nᵢ = the vertex plus edge
/// correspondences of instance i.
#[allow(non_camel_case_types)]
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum gisd_set_score {
    /// ∏ᵢ (1 − exp(−λ nᵢ)), the paper's formula.
    Product = 0,
    /// Σᵢ (1 − exp(−λ nᵢ)), the expected gain.
    Sum = 1,
    /// Σᵢ nᵢ (1 − exp(−λ nᵢ)), the expected number of graph elements validated.
    Elements = 2,
}

/// The C value of a `gisd_set_score`, as a plain integer (see [`RawPreset`]).
pub type RawSetScore = c_int;

/// Capacity of `gisd_params.feature_scales`.
pub const GISD_MAX_FEATURE_SCALES: usize = 4;

/// The former name of [`GISD_MAX_FEATURE_SCALES`], kept for code written against it.
pub const MAX_FEATURE_SCALES: usize = GISD_MAX_FEATURE_SCALES;

/// Smallest `struct_size` accepted: `struct_size` and `preset`, padded to the alignment.
const MIN_STRUCT_SIZE: usize = offset_of!(gisd_params, scale);

/// A count parameter as a C `uint32_t` (defaults are small; larger values saturate, which
/// validation then rejects).
fn to_u32(n: usize) -> u32 {
    u32::try_from(n).unwrap_or(u32::MAX)
}

impl gisd_params {
    /// The C view of `p`.
    fn from_params(p: &Params) -> Self {
        let s = &p.sampling;
        let f = &p.features;
        let m = &p.matching;
        let d = &p.deform;
        let mut feature_scales = [0.0; GISD_MAX_FEATURE_SCALES];
        for (c, &scale) in feature_scales.iter_mut().zip(&f.scales) {
            *c = scale;
        }
        gisd_params {
            struct_size: size_of::<gisd_params>(),
            preset: p.preset as RawPreset,
            scale: p.scale,
            seed: p.seed,
            threads: to_u32(p.threads),
            sample_spacing: s.mesh_spacing,
            min_spacing: s.min_spacing,
            topology_k: to_u32(s.topology_k),
            topology_max_edge: s.topology_max_edge,
            normal_k: to_u32(s.normal_k),
            auto_scale_factor: s.auto_scale_factor,
            crease_angle_degrees: s.crease_angle_degrees,
            mls_support: p.curvature.support,
            gaussian_window: p.curvature.gaussian_window,
            min_neighbours: to_u32(p.curvature.min_neighbours),
            crease_threshold: f.crease_threshold,
            shrink_radius: f.shrink_radius,
            shrink_iterations: to_u32(f.shrink_iterations),
            sphere_radius: f.sphere_radius,
            crossing_merge: f.crossing_merge,
            gap_extension: f.gap_extension,
            min_spur_length: f.min_spur_length,
            tangent_length: f.tangent_length,
            curve_window: f.curve_window,
            gaussian_threshold: f.gaussian_threshold,
            peak_separation: f.peak_separation,
            peak_neighbours: to_u32(f.peak_neighbours),
            feature_scales,
            feature_scale_count: to_u32(f.scales.len()),
            crease_seed_factor: f.crease_seed_factor,
            match_lengths: u32::from(m.match_lengths),
            sigma_length: m.sigma_length,
            match_geodesics: u32::from(m.match_geodesics),
            sigma_geodesic: m.sigma_geodesic,
            geodesic_radius: m.geodesic_radius,
            match_angles: u32::from(m.match_angles),
            sigma_angle_degrees: m.sigma_angle_degrees,
            curvature_criterion: m.curvature as RawCurvatureCriterion,
            sigma_curvature: m.sigma_curvature,
            match_structure: u32::from(m.match_structure),
            structure_penalty: m.structure_penalty,
            min_edge_score: m.min_edge_score,
            min_instance_vertices: to_u32(m.k_min),
            max_skip: to_u32(m.max_skip),
            lambda: m.lambda,
            set_score: m.set_score as RawSetScore,
            trials: to_u32(m.trials),
            min_instances: to_u32(m.min_instances),
            lambda_reg: d.lambda_reg,
            grid_spacing: d.grid_spacing,
            cg_tolerance: d.cg_tolerance,
            cg_max_iterations: to_u32(d.cg_max_iterations),
            icp_iterations: to_u32(d.icp_iterations),
            icp_tolerance: d.icp_tolerance,
            max_pair_distance: d.max_pair_distance,
            max_normal_angle_degrees: d.max_normal_angle_degrees,
            feature_weight: d.feature_weight,
            residual_threshold: d.residual_threshold,
            collision_fraction: d.collision_fraction,
            tight_margin: d.tight_margin,
            domain_margin: d.domain_margin,
            max_domain_growths: to_u32(d.max_domain_growths),
            min_instance_fraction: d.min_instance_fraction,
            max_samples: to_u32(s.max_samples),
            geodesic_product: u32::from(m.geodesic_product),
            min_relative_instance_size: m.min_relative_size,
            relief_curvature: d.relief_curvature,
            outlier_threshold: s.outliers.threshold,
            outlier_min_distance: s.outliers.min_distance,
            outlier_radius: s.outliers.radius,
            smoothing_noise_level: s.smoothing.noise_level,
            smoothing_window: s.smoothing.window,
            clean_meshes: match s.clean_meshes {
                MeshCleaning::Never => 0,
                MeshCleaning::Always => 1,
                MeshCleaning::WhenNoisy => 2,
            },
            bridge_distance: f.bridge_distance,
            mesh_vertex_samples: u32::from(s.mesh_vertex_samples),
            sigma_dispersion: m.sigma_dispersion,
            feature_max_relative_noise: f.max_relative_noise,
            feature_max_noise_scale: f.max_noise_scale,
            auto_max_samples: s.auto_max_samples as u64,
            min_feature_agreement: d.min_feature_agreement,
        }
    }

    /// The library's parameters (not yet validated: `Analysis::new` does that).
    fn to_params(self) -> Result<Params> {
        let count = self.feature_scale_count as usize;
        ensure_arg((1..=GISD_MAX_FEATURE_SCALES).contains(&count), || {
            format!(
                "feature_scale_count must be in 1..={GISD_MAX_FEATURE_SCALES}, got {}",
                self.feature_scale_count
            )
        })?;
        Ok(Params {
            preset: gisd_preset::from_raw(self.preset)?,
            scale: self.scale,
            seed: self.seed,
            threads: self.threads as usize,
            sampling: SamplingOptions {
                mesh_spacing: self.sample_spacing,
                min_spacing: self.min_spacing,
                topology_k: self.topology_k as usize,
                topology_max_edge: self.topology_max_edge,
                normal_k: self.normal_k as usize,
                auto_scale_factor: self.auto_scale_factor,
                auto_max_samples: usize::try_from(self.auto_max_samples).unwrap_or(usize::MAX),
                crease_angle_degrees: self.crease_angle_degrees,
                max_samples: self.max_samples as usize,
                outliers: OutlierOptions {
                    threshold: self.outlier_threshold,
                    min_distance: self.outlier_min_distance,
                    radius: self.outlier_radius,
                },
                smoothing: SmoothingOptions {
                    noise_level: self.smoothing_noise_level,
                    window: self.smoothing_window,
                },
                clean_meshes: mesh_cleaning(self.clean_meshes)?,
                mesh_vertex_samples: flag("mesh_vertex_samples", self.mesh_vertex_samples)?,
            },
            curvature: CurvatureOptions {
                support: self.mls_support,
                gaussian_window: self.gaussian_window,
                min_neighbours: self.min_neighbours as usize,
            },
            features: FeatureOptions {
                crease_threshold: self.crease_threshold,
                shrink_radius: self.shrink_radius,
                shrink_iterations: self.shrink_iterations as usize,
                sphere_radius: self.sphere_radius,
                crossing_merge: self.crossing_merge,
                gap_extension: self.gap_extension,
                min_spur_length: self.min_spur_length,
                tangent_length: self.tangent_length,
                curve_window: self.curve_window,
                gaussian_threshold: self.gaussian_threshold,
                peak_separation: self.peak_separation,
                peak_neighbours: self.peak_neighbours as usize,
                scales: self.feature_scales[..count].to_vec(),
                crease_seed_factor: self.crease_seed_factor,
                bridge_distance: self.bridge_distance,
                max_relative_noise: self.feature_max_relative_noise,
                max_noise_scale: self.feature_max_noise_scale,
            },
            matching: MatchingOptions {
                match_lengths: flag("match_lengths", self.match_lengths)?,
                sigma_length: self.sigma_length,
                match_geodesics: flag("match_geodesics", self.match_geodesics)?,
                sigma_geodesic: self.sigma_geodesic,
                geodesic_radius: self.geodesic_radius,
                match_angles: flag("match_angles", self.match_angles)?,
                sigma_angle_degrees: self.sigma_angle_degrees,
                curvature: curvature_criterion(self.curvature_criterion)?,
                sigma_curvature: self.sigma_curvature,
                match_structure: flag("match_structure", self.match_structure)?,
                structure_penalty: self.structure_penalty,
                min_edge_score: self.min_edge_score,
                k_min: self.min_instance_vertices as usize,
                max_skip: self.max_skip as usize,
                lambda: self.lambda,
                set_score: set_score(self.set_score)?,
                trials: self.trials as usize,
                min_instances: self.min_instances as usize,
                min_relative_size: self.min_relative_instance_size,
                geodesic_product: flag("geodesic_product", self.geodesic_product)?,
                sigma_dispersion: self.sigma_dispersion,
            },
            deform: DeformOptions {
                lambda_reg: self.lambda_reg,
                grid_spacing: self.grid_spacing,
                cg_tolerance: self.cg_tolerance,
                cg_max_iterations: self.cg_max_iterations as usize,
                icp_iterations: self.icp_iterations as usize,
                icp_tolerance: self.icp_tolerance,
                max_pair_distance: self.max_pair_distance,
                max_normal_angle_degrees: self.max_normal_angle_degrees,
                feature_weight: self.feature_weight,
                residual_threshold: self.residual_threshold,
                collision_fraction: self.collision_fraction,
                tight_margin: self.tight_margin,
                domain_margin: self.domain_margin,
                max_domain_growths: self.max_domain_growths as usize,
                min_instance_fraction: self.min_instance_fraction,
                relief_curvature: self.relief_curvature,
                min_feature_agreement: self.min_feature_agreement,
            },
        })
    }
}

/// A 0/1 switch of `gisd_params`, or `InvalidArgument`.
fn flag(name: &str, v: u32) -> Result<bool> {
    ensure_arg(v <= 1, || format!("{name} must be 0 or 1, got {v}"))?;
    Ok(v == 1)
}

/// The library's mesh cleaning for a C value (0 never, 1 always, 2 when noisy), or
/// `InvalidArgument`.
fn mesh_cleaning(v: u32) -> Result<MeshCleaning> {
    let all = [
        MeshCleaning::Never,
        MeshCleaning::Always,
        MeshCleaning::WhenNoisy,
    ];
    all.get(v as usize).copied().ok_or_else(|| {
        Error::InvalidArgument(format!(
            "clean_meshes must be 0 (never), 1 (always) or 2 (when noisy), got {v}"
        ))
    })
}

/// The library's curvature criterion for a C value, or `InvalidArgument`.
fn curvature_criterion(raw: RawCurvatureCriterion) -> Result<CurvatureCriterion> {
    [
        CurvatureCriterion::Ignore,
        CurvatureCriterion::Value,
        CurvatureCriterion::Sign,
    ]
    .into_iter()
    .find(|&c| c as RawCurvatureCriterion == raw)
    .ok_or_else(|| {
        Error::InvalidArgument(format!(
            "unknown gisd_curvature_criterion {raw} (expected GISD_CURVATURE_CRITERION_IGNORE, \
             _VALUE or _SIGN)"
        ))
    })
}

/// The library's set score for a C value, or `InvalidArgument`.
fn set_score(raw: RawSetScore) -> Result<SetScore> {
    [SetScore::Product, SetScore::Sum, SetScore::Elements]
        .into_iter()
        .find(|&c| c as RawSetScore == raw)
        .ok_or_else(|| {
            Error::InvalidArgument(format!(
                "unknown gisd_set_score {raw} (expected GISD_SET_SCORE_PRODUCT, \
                 GISD_SET_SCORE_SUM or GISD_SET_SCORE_ELEMENTS)"
            ))
        })
}

/// Reads the caller's parameters: NULL gives the generalized defaults; otherwise the first
/// `struct_size` bytes are taken from the caller and the rest from the preset's defaults.
///
/// # Safety
/// `p` must be NULL or point to `p->struct_size` readable bytes.
pub(crate) unsafe fn read_params(p: *const gisd_params) -> Result<Params> {
    if p.is_null() {
        return Ok(Params::default());
    }
    ensure_arg(p.is_aligned(), || "`params` is misaligned".to_string())?;
    // SAFETY: `p` is non-NULL and aligned; its first field, `struct_size`, is present in
    // every version of the struct and valid for any bit pattern.
    let size = unsafe { (&raw const (*p).struct_size).read() };
    ensure_arg(
        (MIN_STRUCT_SIZE..=size_of::<gisd_params>()).contains(&size)
            && size % align_of::<gisd_params>() == 0,
        || {
            format!(
                "params->struct_size is {size}: expected sizeof(gisd_params) = {} (fill the \
                 struct with gisd_params_default; a larger size means a newer gisd.h than \
                 this library)",
                size_of::<gisd_params>()
            )
        },
    )?;
    // SAFETY: `size >= MIN_STRUCT_SIZE`, so `preset` lies inside the caller's bytes; it is
    // a plain integer, valid for any bit pattern.
    let preset = gisd_preset::from_raw(unsafe { (&raw const (*p).preset).read() })?;
    let mut params = gisd_params::from_params(&Params::preset(preset));
    // SAFETY: the caller provides `size` readable bytes, `size <= size_of::<gisd_params>()`
    // fits the destination, every field is a plain number valid for any bit pattern, and
    // the two structs do not overlap.
    unsafe {
        std::ptr::copy_nonoverlapping(p.cast::<u8>(), (&raw mut params).cast::<u8>(), size);
    }
    params.to_params()
}

/// Writes the defaults of `preset` into every field of `*out`, including
/// `struct_size = sizeof(gisd_params)`.
///
/// Errors: `GISD_STATUS_INVALID_ARGUMENT` for NULL `out` or an unknown `preset`.
///
/// Thread safety: may be called from any thread.
///
/// # Safety
/// `out` must be NULL or point to a writable `gisd_params` of this header's size.
#[no_mangle]
pub unsafe extern "C" fn gisd_params_default(
    preset: RawPreset,
    out: *mut gisd_params,
) -> gisd_status {
    ffi_boundary!("gisd_params_default", {
        let preset = gisd_preset::from_raw(preset)?;
        let params = gisd_params::from_params(&Params::preset(preset));
        // SAFETY: `out` is NULL or a writable `gisd_params` (contract above).
        unsafe { Out::new(out, "out", params)? };
        Ok(())
    })
}
