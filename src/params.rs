//! Analysis parameters: the stages' own option structs composed, and the presets.
//!
//! Lengths inside the stage options are in units of ε (`scale`), so one set of defaults
//! works at every model size; `scale` itself is in model units.

use crate::curvature::CurvatureOptions;
use crate::deform::DeformOptions;
use crate::error::{ensure_arg, Result};
use crate::features::FeatureOptions;
use crate::matching::{CurvatureCriterion, MatchingOptions};
use crate::surface::SamplingOptions;

/// Parameter presets (the C `gisd_preset`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Preset {
    /// Extrinsic crease features, lengths and geodesic distances ignored, coarse angles and
    /// curvature sign: finds instances that differ by general smooth deformations.
    Generalized = 0,
    /// Extrinsic crease features with strict tolerances on all criteria, the geodesic
    /// deviations multiplied: rigid and near-isometric instances.
    Isometric = 1,
    /// Gaussian-curvature peak features with strict tolerances: purely intrinsic.
    Intrinsic = 2,
}

/// All parameters of an analysis.
#[derive(Debug, Clone, PartialEq)]
pub struct Params {
    /// The preset these parameters started from.
    pub preset: Preset,
    /// ε in model units; 0 chooses it from the input's sample spacing
    /// (see [`crate::surface::auto_scale`]).
    pub scale: f64,
    /// Master seed of every random choice (Poisson sampling, matching trials).
    pub seed: u64,
    /// Worker threads; 0 uses all cores. Results do not depend on it.
    pub threads: usize,
    /// Sampling, resampling and topology graph.
    pub sampling: SamplingOptions,
    /// MLS curvature.
    pub curvature: CurvatureOptions,
    /// Feature lines (extrinsic presets) or Gaussian-curvature peaks (`Preset::Intrinsic`)
    /// and the feature graph.
    pub features: FeatureOptions,
    /// Graph matching (discrete symmetries); the preset sets its criteria.
    pub matching: MatchingOptions,
    /// Dense symmetries: deformable ICP and region growing.
    pub deform: DeformOptions,
}

impl Params {
    /// The defaults of `preset`.
    pub fn preset(preset: Preset) -> Self {
        Params {
            preset,
            scale: 0.0,
            seed: 0,
            threads: 0,
            sampling: SamplingOptions::default(),
            curvature: CurvatureOptions::default(),
            features: FeatureOptions::default(),
            matching: matching_preset(preset),
            deform: DeformOptions::default(),
        }
    }

    /// Checks every field; the message names the first offending one.
    pub fn validate(&self) -> Result<()> {
        ensure_arg(self.scale.is_finite() && self.scale >= 0.0, || {
            format!(
                "scale must be finite and >= 0 (0 = automatic), got {}",
                self.scale
            )
        })?;
        ensure_arg(self.threads <= 1024, || {
            format!(
                "threads must be at most 1024 (0 = all cores), got {}",
                self.threads
            )
        })?;
        self.sampling.validate()?;
        self.curvature.validate()?;
        self.features.validate()?;
        self.matching.validate()?;
        self.deform.validate()
    }

    /// True when the feature stage extracts Gaussian-curvature peaks (the intrinsic graph)
    /// rather than crease lines.
    pub fn intrinsic_features(&self) -> bool {
        self.preset == Preset::Intrinsic
    }
}

impl Default for Params {
    fn default() -> Self {
        Params::preset(Preset::Generalized)
    }
}

/// The matching options of `preset`.
///
/// `Isometric`: strict σ on all five criteria ([`MatchingOptions::default`]), and the
/// geodesic deviations multiplied (`geodesic_product`), with k_min 5 and a structure
/// penalty of 0.5. Leaves warped by 0.78–1.25 (relief-general) differ locally by about one
/// ε of feature-position noise over a 4-vertex fragment, so no σ keeps those fragments apart
/// from true 4-vertex matches (geodesic RMS deviation 1.6ε against up to 1.8ε for rigid and
/// bent copies); the product rejects the larger warped parts (deviations of 2.3–3.6ε RMS),
/// k_min 5 the fragments, and the softer penalty keeps the windows whose graphs carry a
/// spurious spur (a degree off by one) at 5 vertices. Chosen on the scenes at 100 000
/// vertices, sampling seeds 0–2: with the paper's k_min 4 or penalty 0.25 alone, warped
/// leaves were grouped on every seed, or a folded window was lost. The cost: a window whose
/// feature graph has only 4 vertices (windows-folded, seed 2) is not matched.
///
/// `Intrinsic`: [`MatchingOptions::default`] without feature skipping (the peak graph's
/// geodesic edges are not crease lines broken by spurious crossings, and chains over its
/// k-nearest-neighbour edges only multiply the candidates, 7× the time).
///
/// `Generalized`: lengths and geodesic distances ignored, coarse angles (σ 30°) and the
/// curvature sign only (σ 0.01/ε: bends tighter than a radius of 100ε count), with k_min 5,
/// since these weak criteria need more evidence (k_min 4 let 4-vertex pieces of the
/// distractors join the leaves' set; 6 lost windows whose graphs have only 5 vertices).
///
/// Both extrinsic presets drop instances mapping less than a fraction of their set's
/// subgraph's elements, vertices plus edges (`min_relative_size`). The generalized preset,
/// which compares no lengths, uses 0.55: pieces of relief-rigid's pentagram (5 vertices,
/// 4–6 edges) joined the leaves' sets mapping 0.41–0.48 of them, while the true instances
/// measured map at least 0.86 of theirs (partial maps of the start leaf onto itself, which
/// the dense stage drops as duplicates anyway, 0.55–0.68; at 0.58 and above the stretched
/// copy of the synthetic motif in `tests/matching.rs` loses its mirrored map) (`examples/matching_dump.rs relative=0` on the five base scenes, sampling seeds
/// 0–3, with and without float32 rounding). The isometric preset rejects such pieces by
/// their lengths and uses 0.5: the synthetic motif's noisy copy in `tests/matching.rs` maps
/// 6 of 11 vertices next to two whole copies.
fn matching_preset(preset: Preset) -> MatchingOptions {
    match preset {
        Preset::Isometric => MatchingOptions {
            geodesic_product: true,
            k_min: 5,
            structure_penalty: 0.5,
            min_relative_size: 0.5,
            ..MatchingOptions::default()
        },
        Preset::Intrinsic => MatchingOptions {
            max_skip: 0,
            ..MatchingOptions::default()
        },
        Preset::Generalized => MatchingOptions {
            match_lengths: false,
            match_geodesics: false,
            sigma_angle_degrees: 30.0,
            curvature: CurvatureCriterion::Sign,
            sigma_curvature: 0.01,
            k_min: 5,
            min_relative_size: 0.55,
            ..MatchingOptions::default()
        },
    }
}
