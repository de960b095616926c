//! Dense symmetries (paper §6): thin-plate-spline deformable ICP on a sparse grid, and
//! region growing that cuts the symmetric instances out of the surface.
//!
//! - [`Deformation`] (`grid.rs`, `solve.rs`): `f(x) = x + Σₙ φₙ(x) dₙ` on a sparse regular
//!   grid of spacing `grid_spacing`·ε around the urshape (its cells plus one layer), with a
//!   trilinear basis during the ICP iterations and a smooth normalised Wendland basis in
//!   the final pass; the discrete thin-plate (Hessian) energy weighted by `lambda_reg`;
//!   position constraints with 3×3 error quadrics; the normal equations solved by our own
//!   block-Jacobi-preconditioned conjugate gradients, matrix-free (products through the
//!   constraint points' basis weights and the regulariser's stencil pattern; the system is
//!   SPD and 3×3-blocked, warm-started between ICP iterations — a general sparse crate would
//!   add a dependency and store the far larger assembled matrix).
//! - [`align`] (`icp.rs`): deformable ICP from initial point and polyline correspondences.
//! - [`dense`] (`grow.rs`): the whole §6 for one symmetry set: cut the urshape out of the
//!   start instance, align every instance, grow the instances breadth-first over all of
//!   them at once, grow the domain when the front reaches its border.
//! - [`transfer_map`], [`transfer_values`] (`transfer.rs`): attribute transfer ("painting"),
//!   per-vertex values carried from one instance to another through the deformations.
//!
//! **Tight instances** (the paper is silent): the region growing only claims urshape
//! samples within `tight_margin`·ε of the matched features (the sources of the initial
//! constraints) or of any other feature line (`SymmetryInput::detail`), plus the holes they
//! enclose. A flat or uniformly curved background shared by
//! every instance matches everywhere, so collisions and residuals alone would grow the
//! instances into Voronoi cells of the whole plate; the margin keeps them to the motifs.
//! Set `tight_margin` large to get the paper's behaviour (growth until fronts collide or the
//! geometry stops matching).
//!
//! **Relief** (the paper is silent too): a crease is the crest of a raised or sunken
//! profile whose flanks belong to the motif as much as the crest does, so the pipeline also
//! passes every sample with `|κ1|·ε ≥ relief_curvature` as a detail point. Measured with
//! `cargo run --release --example eval_scenes` at 100k vertices (scene ε, seed 0), mean
//! IoU of the found instances with the ground truth and precision, without relief → with
//! `relief_curvature` 0.1 / 0.2 / 0.4 / 0.8: relief-rigid 0.74 → 0.91 / 0.93 / 0.95 / 0.76
//! (precision 1 → 0.93 / 0.95 / 0.99 / 1), relief-bent 0.63 → 0.81 / 0.83 / 0.85 / 0.67,
//! relief-general 0.40 (2 of 3 found) → 0.66 / 0.67 / 0.68 (3 of 3) / 0.44, windows-folded
//! 0.83 → 0.95 (0.4). Below 0.4 instances spill over the flat plate around the motif;
//! above it only the crests count and the flanks are lost again.
//!
//! **Feature agreement** (the paper is silent): on noisy input the residual limit follows
//! the noise (3σ̂, see `residual_threshold`), and a wrong discrete map can then align with
//! a small residual: on relief-rigid-noisy (100k vertices, sampling seed 0) a leaf matched
//! mirrored and tip to stem aligned at 1.7e-3 of the diagonal against 0.8e-3 for the right
//! maps, and its instance covered only 0.38 of the leaf (IoU), so the leaf counted as
//! explained and was never found. After its first alignment every instance's *agreement*
//! is measured: the fraction of the feature-line and relief points (`detail`) in the first
//! urshape's box that land, deformed, within 1.5 ε of such a point. An instance below
//! `min_feature_agreement` times the best of its set's other instances is dropped before
//! the region growing. Measured (`eval_scenes --seeds 0..3`): the instances found on the
//! clean and noisy base scenes reach 0.72–1.00 of their set's best, the wrong maps
//! 0.53–0.62 (relief-rigid-noisy, relief-bent-noisy); default 0.65. The leaf a wrong map
//! had covered is then left to a later pass (completion, see
//! [`crate::Analysis::symmetries`]).

mod grid;
mod grow;
mod icp;
mod solve;
mod transfer;

pub use grid::{Basis, Deformation};
pub use grow::{dense, DenseInstance, DenseSymmetry, InstanceInput, SymmetryInput};
pub use icp::{align, Alignment, InitialConstraints, PointPair, PolylinePair, Target};
pub use transfer::{
    check_values, transfer_map, transfer_values, TransferInstance, TransferOptions,
};

use crate::error::{ensure_arg, Result};

/// Options of the dense-symmetry stage. Lengths are in units of ε.
#[derive(Debug, Clone, PartialEq)]
pub struct DeformOptions {
    /// Thin-plate regulariser weight relative to the mean constraint weight per grid node
    /// (dimensionless), > 0. Default 1.
    pub lambda_reg: f64,
    /// Grid spacing of the deformation, in ε, > 0. Default 2.
    pub grid_spacing: f64,
    /// Conjugate gradients stop at a relative residual `|r|/|b|` below this, during the ICP
    /// iterations and in the final pass, in (0, 0.5]. Default 1e-3 (on the
    /// relief scenes the residuals match those of 1e-6 within 5% at a fraction of the cost:
    /// each iteration's inexact solve is corrected by the next).
    pub cg_tolerance: f64,
    /// Conjugate-gradient iterations per solve at most, ≥ 1. Default 1000.
    pub cg_max_iterations: usize,
    /// ICP iterations (closest points + solve) at most, ≥ 1. Default 30.
    pub icp_iterations: usize,
    /// ICP has converged when the RMS motion of the deformed urshape samples between two
    /// iterations falls below this, in ε, > 0. Default 0.01.
    pub icp_tolerance: f64,
    /// Closest-point pairs farther apart than this are ignored, in ε, > 0. Default 3.
    pub max_pair_distance: f64,
    /// Closest-point pairs whose deformed source normal and target normal differ by more
    /// than this are ignored, in degrees, in (0, 180]. Default 60.
    pub max_normal_angle_degrees: f64,
    /// Total weight of the initial feature constraints during the ICP iterations relative
    /// to all closest-point constraints together (dimensionless), ≥ 0. Default 0.1 (1 held
    /// small partial instances from sliding but doubled the relief scenes' residuals, since
    /// feature positions are only accurate to about ε/2).
    pub feature_weight: f64,
    /// Region growing: a sample whose image lies farther than this from the instance's
    /// surface (point-to-plane) is a mismatch, in ε, > 0; raised to 3 times the input's
    /// noise level ([`crate::surface::SampledSurface::noise`]) when that is larger.
    /// Default 0.5.
    pub residual_threshold: f64,
    /// Region growing stops at a sample only when at least this fraction of the instances
    /// collide or mismatch there, in (0, 1]. Default 0.2 (paper).
    pub collision_fraction: f64,
    /// Region growing claims only samples within this distance of the matched features
    /// (plus the holes they enclose), in ε, > 0. Default 2 (see the module docs).
    pub tight_margin: f64,
    /// The urshape is cut from the bounding box of the matched features grown by this on
    /// every side, in ε, > 0; the box grows by the same amount whenever the front reaches
    /// its border. Default 4.
    pub domain_margin: f64,
    /// Domain growths at most per symmetry set, ≤ 100. Default 3.
    pub max_domain_growths: usize,
    /// Instances with fewer samples than this fraction of the urshape's are dropped from
    /// their set, in [0, 1]. Default 0.25.
    pub min_instance_fraction: f64,
    /// Samples whose `|κ1|·ε` reaches this (dimensionless) count as relief: region growing
    /// may claim samples within `tight_margin` of them, as of feature lines, so instances
    /// cover the flanks of their creases and not only a band around the crease lines; the
    /// threshold is raised to [`RELIEF_OVER_MEDIAN`] times the surface's median `|κ1|·ε`
    /// when that is larger (noisy input). 0 = off. Default 0.4 (see the module docs).
    pub relief_curvature: f64,
    /// An instance is dropped when its *agreement* (the fraction of the feature-line and
    /// relief points around the start instance that land, deformed by its first alignment,
    /// within 1.5 ε of such a point) is below this times the best agreement of the set's
    /// other instances, in [0, 1] (0 = never): a wrong discrete map (a leaf matched tip to
    /// stem) can align with a small residual on noisy input, where the residual limit
    /// follows the noise, but its lines land beside the instance's. Default 0.65 (see the
    /// module docs).
    pub min_feature_agreement: f64,
}

/// The relief threshold is at least this multiple of the surface's median `|κ1|·ε`.
pub const RELIEF_OVER_MEDIAN: f64 = 3.0;

impl Default for DeformOptions {
    fn default() -> Self {
        DeformOptions {
            lambda_reg: 1.0,
            grid_spacing: 2.0,
            cg_tolerance: 1e-3,
            cg_max_iterations: 1000,
            icp_iterations: 30,
            icp_tolerance: 0.01,
            max_pair_distance: 3.0,
            max_normal_angle_degrees: 60.0,
            feature_weight: 0.1,
            residual_threshold: 0.5,
            collision_fraction: 0.2,
            tight_margin: 2.0,
            domain_margin: 4.0,
            max_domain_growths: 3,
            min_instance_fraction: 0.25,
            relief_curvature: 0.4,
            min_feature_agreement: 0.65,
        }
    }
}

impl DeformOptions {
    /// Checks every field; the message names the first offending one.
    pub fn validate(&self) -> Result<()> {
        let positive = |name: &str, v: f64| {
            ensure_arg(v.is_finite() && v > 0.0 && v <= 1e6, || {
                format!("deform.{name} must be finite, > 0 and <= 1e6, got {v}")
            })
        };
        positive("lambda_reg", self.lambda_reg)?;
        positive("grid_spacing", self.grid_spacing)?;
        positive("icp_tolerance", self.icp_tolerance)?;
        positive("max_pair_distance", self.max_pair_distance)?;
        positive("residual_threshold", self.residual_threshold)?;
        positive("tight_margin", self.tight_margin)?;
        positive("domain_margin", self.domain_margin)?;
        let in_range = |name: &str, v: f64, lo_open: f64, hi: f64| {
            ensure_arg(v.is_finite() && v > lo_open && v <= hi, || {
                format!("deform.{name} must be in ({lo_open}, {hi}], got {v}")
            })
        };
        in_range("cg_tolerance", self.cg_tolerance, 0.0, 0.5)?;
        in_range(
            "max_normal_angle_degrees",
            self.max_normal_angle_degrees,
            0.0,
            180.0,
        )?;
        in_range("collision_fraction", self.collision_fraction, 0.0, 1.0)?;
        let closed = |name: &str, v: f64, hi: f64| {
            ensure_arg((0.0..=hi).contains(&v), || {
                format!("deform.{name} must be in [0, {hi}], got {v}")
            })
        };
        closed("feature_weight", self.feature_weight, 1e6)?;
        closed("min_instance_fraction", self.min_instance_fraction, 1.0)?;
        closed("relief_curvature", self.relief_curvature, 1e6)?;
        closed("min_feature_agreement", self.min_feature_agreement, 1.0)?;
        let count = |name: &str, v: usize, lo: usize, hi: usize| {
            ensure_arg((lo..=hi).contains(&v), || {
                format!("deform.{name} must be in {lo}..={hi}, got {v}")
            })
        };
        count("cg_max_iterations", self.cg_max_iterations, 1, 1_000_000)?;
        count("icp_iterations", self.icp_iterations, 1, 10_000)?;
        count("max_domain_growths", self.max_domain_growths, 0, 100)
    }
}
