//! The stage order: the only place that knows which stage feeds which.
//!
//! An [`Analysis`] owns the results of the stages run so far. [`Analysis::run`] runs the
//! stages up to a given one, reusing those already run, inside a rayon pool of
//! `params.threads` threads, and records the wall-clock time of each stage.

use std::collections::BTreeMap;
use std::sync::Arc;
use std::time::{Duration, Instant};

use crate::curvature::{self, Curvature};
use crate::error::{Error, Result};
use crate::features::{self, FeatureGraph};
use crate::matching::{self, DiscreteSymmetries};
use crate::params::Params;
use crate::progress::{Progress, ProgressFn, Stage};
use crate::surface::{self, SampledSurface, SurfaceInput};

/// Curvature stage output.
#[derive(Debug, Clone)]
pub struct CurvatureResult {
    /// One per sample, in sample order.
    pub samples: Vec<Curvature>,
    /// One per caller vertex, fitted at the vertex position.
    pub vertices: Vec<Curvature>,
}

/// One analysis of one surface with one parameter set.
pub struct Analysis {
    input: Arc<SurfaceInput>,
    params: Params,
    scale: f64,
    samples: Option<SampledSurface>,
    curvature: Option<CurvatureResult>,
    features: Option<FeatureGraph>,
    matches: Option<DiscreteSymmetries>,
    timings: BTreeMap<Stage, Duration>,
}

/// The last stage this version implements.
pub const LAST_IMPLEMENTED_STAGE: Stage = Stage::Matching;

impl Analysis {
    /// Validates `params` and prepares an analysis; no stage is run yet.
    pub fn new(input: Arc<SurfaceInput>, params: Params) -> Result<Self> {
        params.validate()?;
        let scale = if params.scale > 0.0 {
            params.scale
        } else {
            surface::auto_scale(&input, &params.sampling)
        };
        if !(scale.is_finite() && scale > 0.0) {
            return Err(Error::InvalidGeometry(format!(
                "cannot choose a scale for this input (got {scale}); set the scale explicitly"
            )));
        }
        Ok(Analysis {
            input,
            params,
            scale,
            samples: None,
            curvature: None,
            features: None,
            matches: None,
            timings: BTreeMap::new(),
        })
    }

    /// The caller's surface.
    pub fn input(&self) -> &SurfaceInput {
        &self.input
    }

    /// The parameters.
    pub fn params(&self) -> &Params {
        &self.params
    }

    /// ε in model units (explicit, or chosen automatically).
    pub fn scale(&self) -> f64 {
        self.scale
    }

    /// Runs every stage up to and including `until` that has not run yet. On error or
    /// cancellation the stages completed before it are kept and the analysis can be run
    /// again.
    pub fn run(&mut self, until: Stage, mut callback: Option<&mut ProgressFn>) -> Result<()> {
        if until > LAST_IMPLEMENTED_STAGE {
            return Err(Error::InvalidArgument(format!(
                "stage '{}' is not available in gisd {} (the last implemented stage is '{}')",
                until.name(),
                env!("CARGO_PKG_VERSION"),
                LAST_IMPLEMENTED_STAGE.name()
            )));
        }
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(self.params.threads)
            .build()
            .map_err(|e| Error::Internal(format!("cannot start worker threads: {e}")))?;
        let pool = Some(Arc::new(pool));
        for stage in Stage::ALL.into_iter().filter(|&s| s <= until) {
            if self.has_run(stage) {
                continue;
            }
            let start = Instant::now();
            let mut progress = Progress::new(callback.as_deref_mut(), stage, pool.clone());
            self.run_stage(stage, &mut progress)?;
            self.timings.insert(stage, start.elapsed());
        }
        Ok(())
    }

    /// True when `stage` has been run.
    pub fn has_run(&self, stage: Stage) -> bool {
        match stage {
            Stage::Samples => self.samples.is_some(),
            Stage::Curvature => self.curvature.is_some(),
            Stage::Features => self.features.is_some(),
            Stage::Matching => self.matches.is_some(),
            Stage::Symmetries => false,
        }
    }

    fn run_stage(&mut self, stage: Stage, progress: &mut Progress) -> Result<()> {
        match stage {
            Stage::Samples => {
                let s = surface::sample(
                    &self.input,
                    self.scale,
                    self.params.seed,
                    &self.params.sampling,
                    progress,
                )?;
                self.samples = Some(s);
            }
            Stage::Curvature => {
                let s = self.samples()?;
                let opts = &self.params.curvature;
                let samples = curvature::estimate(
                    &s.positions,
                    &s.normals,
                    self.scale,
                    opts,
                    &mut progress.sub(0.0, 0.5),
                )?;
                let vertices = curvature::evaluate_at(
                    &s.positions,
                    &s.normals,
                    &samples,
                    &self.input.positions,
                    self.scale,
                    opts,
                    &mut progress.sub(0.5, 1.0),
                )?;
                self.curvature = Some(CurvatureResult { samples, vertices });
            }
            Stage::Features => {
                let s = self.samples()?;
                let c = &self.curvature()?.samples;
                let opts = &self.params.features;
                let graph = if self.params.intrinsic_features() {
                    features::intrinsic(s, c, opts, progress)?
                } else {
                    features::extrinsic(s, c, opts, progress)?
                };
                self.features = Some(graph);
            }
            Stage::Matching => {
                let found = matching::detect(
                    self.features()?,
                    self.samples()?,
                    &self.params.matching,
                    self.params.seed,
                    progress,
                )?;
                self.matches = Some(found);
            }
            Stage::Symmetries => {
                unreachable!("rejected by run()")
            }
        }
        progress.report(1.0)
    }

    /// The sampled surface, or `NotReady` before `Stage::Samples` has run.
    pub fn samples(&self) -> Result<&SampledSurface> {
        self.samples
            .as_ref()
            .ok_or_else(|| not_ready(Stage::Samples))
    }

    /// Curvature per sample and per vertex, or `NotReady` before `Stage::Curvature` has run.
    pub fn curvature(&self) -> Result<&CurvatureResult> {
        self.curvature
            .as_ref()
            .ok_or_else(|| not_ready(Stage::Curvature))
    }

    /// The feature graph (crease lines, or Gaussian-curvature peaks for
    /// `Preset::Intrinsic`), or `NotReady` before `Stage::Features` has run.
    pub fn features(&self) -> Result<&FeatureGraph> {
        self.features
            .as_ref()
            .ok_or_else(|| not_ready(Stage::Features))
    }

    /// The discrete symmetries (instance sets over the feature graph), or `NotReady` before
    /// `Stage::Matching` has run.
    pub fn matches(&self) -> Result<&DiscreteSymmetries> {
        self.matches
            .as_ref()
            .ok_or_else(|| not_ready(Stage::Matching))
    }

    /// Wall-clock time of each stage run so far.
    pub fn timings(&self) -> &BTreeMap<Stage, Duration> {
        &self.timings
    }
}

fn not_ready(stage: Stage) -> Error {
    Error::NotReady(format!(
        "run the analysis up to stage '{}' before reading its results",
        stage.name()
    ))
}
