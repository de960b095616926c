//! The stage order: the only place that knows which stage feeds which.
//!
//! An [`Analysis`] owns the results of the stages run so far. [`Analysis::run`] runs the
//! stages up to a given one, reusing those already run, inside a rayon pool of
//! `params.threads` threads, and records the wall-clock time of each stage.

use std::collections::BTreeMap;
use std::sync::Arc;
use std::time::{Duration, Instant};

use nalgebra::Point3;

use crate::curvature::{self, Curvature};
use crate::deform::{self, DenseSymmetry, InstanceInput, SymmetryInput, RELIEF_OVER_MEDIAN};
use crate::error::{Error, Result};
use crate::features::{self, FeatureGraph};
use crate::matching::{self, DiscreteInstance, DiscreteSymmetries, InstanceSet, MatchingOptions};
use crate::output::{Instance, SymmetryReport, SymmetrySet};
use crate::params::Params;
use crate::progress::{Progress, ProgressFn, Stage};
use crate::spatial::PointIndex;
use crate::surface::{self, SampledSurface, SurfaceInput};

/// Curvature stage output.
#[derive(Debug, Clone)]
pub struct CurvatureResult {
    /// One per sample, in sample order.
    pub samples: Vec<Curvature>,
    /// One per caller vertex, fitted at the vertex position.
    pub vertices: Vec<Curvature>,
}

/// One dense symmetry set of the Symmetries stage.
#[derive(Debug, Clone)]
pub struct Symmetry {
    /// Score of the discrete match it grew from (see [`matching::SetScore`]).
    pub score: f64,
    /// Urshape, deformations and per-instance samples.
    pub dense: DenseSymmetry,
    /// Caller vertices of every instance, ascending (parallel to `dense.instances`).
    pub vertices: Vec<Vec<u32>>,
}

/// Rounds of match → align → grow at most (see [`Analysis::symmetries`]).
const MAX_SYMMETRY_PASSES: usize = 4;
/// A feature edge is explained by the dense instances when at least this fraction of its
/// samples lies in one.
const EXPLAINED_FRACTION: f64 = 0.5;

/// One analysis of one surface with one parameter set.
pub struct Analysis {
    input: Arc<SurfaceInput>,
    params: Params,
    scale: f64,
    samples: Option<SampledSurface>,
    curvature: Option<CurvatureResult>,
    features: Option<FeatureGraph>,
    matches: Option<DiscreteSymmetries>,
    symmetries: Option<Vec<Symmetry>>,
    timings: BTreeMap<Stage, Duration>,
}

/// The last stage this version implements.
pub const LAST_IMPLEMENTED_STAGE: Stage = Stage::Symmetries;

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
            symmetries: None,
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
            Stage::Symmetries => self.symmetries.is_some(),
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
                let (samples, vertices) = curvature::estimate_with_queries(
                    &s.positions,
                    &s.normals,
                    &self.input.positions,
                    Some(&s.vertex_to_sample),
                    self.scale,
                    &self.params.curvature,
                    progress,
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
                let found = self.dense_symmetries(progress)?;
                self.symmetries = Some(found);
            }
        }
        // A cancel on the final report cancels the stage: nothing of it is kept.
        progress.report(1.0).inspect_err(|_| self.discard(stage))
    }

    /// Drops the result of `stage` (and only that one).
    fn discard(&mut self, stage: Stage) {
        match stage {
            Stage::Samples => self.samples = None,
            Stage::Curvature => self.curvature = None,
            Stage::Features => self.features = None,
            Stage::Matching => self.matches = None,
            Stage::Symmetries => self.symmetries = None,
        }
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

    /// The dense symmetries, best first, or `NotReady` before `Stage::Symmetries` has run.
    ///
    /// Every discrete set is aligned and grown ([`deform::dense`]); sets left with fewer
    /// than two instances are dropped. Then the feature edges the dense instances explain
    /// (at least half of an edge's samples inside one) are set aside and the matching runs
    /// again on what is left, until it finds nothing or explains nothing new (at most four
    /// passes), as the paper's overview repeats the whole pipeline.
    ///
    /// **Completion** (the paper is silent): a later pass matches what is left together
    /// with the start instance of every set found so far, as *anchors*
    /// ([`matching::detect_anchored`]: only a start instance may take their edges, so the
    /// motif is matched onto what is left, not onto itself again; a mirror self-map of it
    /// otherwise took its edges first, and the copy it missed never got its chance). A set
    /// of it with an instance on such a start instance maps a copy of that motif which the
    /// earlier set missed (its discrete map there was wrong and the dense stage dropped it,
    /// or the matching's relative-size filter did, and once the set's instances are
    /// explained the copy has no partner left): the copy's map is composed through that
    /// instance ([`matching::compose_through`]) and kept when it covers at least
    /// `min_relative_size` of the start instance's vertices and edges (a fragment of the
    /// motif is not a copy of it), and the earlier set is aligned and grown again with it,
    /// replacing its first result when that gives more instances. Its other instances on
    /// what is left form a set of their own.
    pub fn symmetries(&self) -> Result<&[Symmetry]> {
        self.symmetries
            .as_deref()
            .ok_or_else(|| not_ready(Stage::Symmetries))
    }

    /// The `gisd-symmetries/1` document of the dense symmetries (vertices are the caller's),
    /// with the time of every stage run so far, or `NotReady` before `Stage::Symmetries`.
    pub fn symmetry_report(&self) -> Result<SymmetryReport> {
        let kind = if self.input.is_mesh() {
            "mesh"
        } else {
            "points"
        };
        let mut report = SymmetryReport::empty(self.input.vertex_count(), kind);
        report.symmetries = self
            .symmetries()?
            .iter()
            .map(|s| SymmetrySet {
                score: s.score,
                instances: s
                    .dense
                    .instances
                    .iter()
                    .zip(&s.vertices)
                    .map(|(inst, vertices)| Instance {
                        vertices: vertices.clone(),
                        mirrored: inst.mirrored,
                        residual: inst.residual,
                    })
                    .collect(),
            })
            .collect();
        report.timings_ms = self
            .timings
            .iter()
            .map(|(stage, t)| (stage.name().to_string(), t.as_secs_f64() * 1e3))
            .collect();
        Ok(report)
    }

    /// The Symmetries stage (see [`Analysis::symmetries`]).
    fn dense_symmetries(&self, progress: &mut Progress) -> Result<Vec<Symmetry>> {
        let surface = self.samples()?;
        let normals: Vec<_> = self.curvature()?.samples.iter().map(|c| c.normal).collect();
        let index = PointIndex::with_progress(&surface.positions, &mut progress.sub(0.0, 0.0))?;
        let graph = self.features()?;
        // Every feature line: instances may grow over their motif's unmatched lines.
        let mut detail: Vec<_> = graph
            .edges
            .iter()
            .flat_map(|e| e.polyline.iter().copied())
            .collect();
        detail.extend(self.relief_samples(surface)?);
        let align = |mut input: SymmetryInput, progress: &mut Progress| {
            input.detail.clone_from(&detail);
            let dense = deform::dense(
                surface,
                &index,
                &normals,
                &input,
                &self.params.deform,
                progress,
            )?;
            // The detail points are the same for every input: not kept, not compared.
            input.detail = Vec::new();
            Ok::<_, Error>((input, dense))
        };
        // Edges no found instance explains yet; edge indices stay those of `graph`.
        let mut live = vec![true; graph.edges.len()];
        let mut discrete = self.matches()?.clone();
        let mut out: Vec<Symmetry> = Vec::new();
        // The discrete set each symmetry of `out` grew from.
        let mut grown_from: Vec<InstanceSet> = Vec::new();
        // Inputs that gave no (or no further) instances: a failed set leaves its edges
        // unexplained, so a later pass's matching may find it again, and the dense stage
        // (deterministic) would fail the same way.
        let mut failed: Vec<SymmetryInput> = Vec::new();
        for pass in 0..MAX_SYMMETRY_PASSES {
            let (lo, hi) = (pass as f64, (pass + 1) as f64);
            let mut p = progress.sub(
                lo / MAX_SYMMETRY_PASSES as f64,
                hi / MAX_SYMMETRY_PASSES as f64,
            );
            let mut explained = vec![false; surface.len()];
            let count = discrete.sets.len().max(1) as f64;
            for (k, set) in discrete.sets.iter().enumerate() {
                let mut sp = p.sub(0.8 * k as f64 / count, 0.8 * (k + 1) as f64 / count);
                let (set, completes) =
                    match addition(set, &grown_from, &live, &self.params.matching) {
                        Addition::Nothing => continue,
                        Addition::Set(set) => (set, None),
                        Addition::Completion {
                            symmetry,
                            instances,
                        } => {
                            let mut augmented = grown_from[symmetry].clone();
                            augmented.instances.extend(instances);
                            augmented.score += set.score;
                            (augmented, Some(symmetry))
                        }
                    };
                let input = symmetry_input(graph, &set);
                if failed.contains(&input) {
                    continue;
                }
                let (input, dense) = align(input, &mut sp)?;
                let before = completes.map_or(1, |s| out[s].dense.instances.len());
                if dense.instances.len() <= before {
                    failed.push(input);
                    continue;
                }
                for inst in &dense.instances {
                    inst.samples
                        .iter()
                        .for_each(|&t| explained[t as usize] = true);
                }
                let symmetry = Symmetry {
                    score: set.score,
                    vertices: dense.instance_vertices(surface),
                    dense,
                };
                match completes {
                    Some(s) => {
                        out[s] = symmetry;
                        grown_from[s] = set;
                    }
                    None => {
                        out.push(symmetry);
                        grown_from.push(set);
                    }
                }
            }
            let mut changed = false;
            for (e, live) in graph.edges.iter().zip(&mut live) {
                let inside = e.path.iter().filter(|&&t| explained[t as usize]).count();
                if *live && inside as f64 >= EXPLAINED_FRACTION * e.path.len() as f64 {
                    *live = false;
                    changed = true;
                }
            }
            if !changed || pass + 1 == MAX_SYMMETRY_PASSES {
                break;
            }
            // What is left, with the start instance of every set found so far as anchors: a
            // copy of its motif that the set missed can still be matched to it
            // (completion), but the motif not to itself again.
            let mut anchor = vec![false; graph.edges.len()];
            for set in &grown_from {
                for e in set.instance_edges(0) {
                    anchor[e as usize] = true;
                }
            }
            let keep: Vec<bool> = live.iter().zip(&anchor).map(|(&l, &a)| l || a).collect();
            let (rest, ids) = graph.edge_subgraph(&keep);
            let anchors: Vec<bool> = ids.iter().map(|&e| anchor[e as usize]).collect();
            let seed = self.params.seed.wrapping_add(pass as u64 + 1);
            discrete = matching::detect_anchored(
                &rest,
                surface,
                &anchors,
                &self.params.matching,
                seed,
                &mut p.sub(0.8, 1.0),
            )?;
            for set in &mut discrete.sets {
                set.relabel_edges(&ids);
            }
            if discrete.sets.is_empty() {
                break;
            }
        }
        // Later passes' sets can score higher than earlier ones; stable, so ties keep
        // their pass order.
        out.sort_by(|a, b| b.score.total_cmp(&a.score));
        Ok(out)
    }

    /// Positions of the samples that are relief (see [`deform::DeformOptions::relief_curvature`]).
    fn relief_samples(&self, surface: &SampledSurface) -> Result<Vec<Point3<f64>>> {
        let threshold = self.params.deform.relief_curvature;
        let curvature = &self.curvature()?.samples;
        if threshold == 0.0 || curvature.is_empty() {
            return Ok(Vec::new());
        }
        let level = |c: &Curvature| (c.k1 * self.scale).abs();
        let mut levels: Vec<f64> = curvature.iter().map(level).collect();
        let middle = levels.len() / 2;
        let (_, median, _) = levels.select_nth_unstable_by(middle, f64::total_cmp);
        let threshold = threshold.max(RELIEF_OVER_MEDIAN * *median);
        Ok(curvature
            .iter()
            .zip(&surface.positions)
            .filter(|(c, _)| level(c) >= threshold)
            .map(|(_, p)| *p)
            .collect())
    }

    /// Wall-clock time of each stage run so far.
    pub fn timings(&self) -> &BTreeMap<Stage, Duration> {
        &self.timings
    }

    /// For every vertex of instance `target` of symmetry `symmetry` (in the order of
    /// `Symmetry::vertices`), the position in instance `source`'s vertex list of the vertex
    /// whose value it takes, or `None` when it is unassigned ([`deform::transfer_map`] with
    /// `opts`), computed on `params.threads` threads.
    ///
    /// Errors: `NotReady` before `Stage::Symmetries` has run; `InvalidArgument` for a
    /// symmetry or instance out of range or bad options.
    pub fn transfer_map(
        &self,
        symmetry: usize,
        source: usize,
        target: usize,
        opts: &deform::TransferOptions,
    ) -> Result<Vec<Option<u32>>> {
        self.transfer_map_with_progress(symmetry, source, target, opts, None)
    }

    /// [`Analysis::transfer_map`] reporting its progress to `callback` (on the calling
    /// thread, as `Stage::Symmetries`, from 0 to 1 over this transfer, monotone): a `false`
    /// return cancels it (`Error::Cancelled`; the analysis is unchanged and usable).
    pub fn transfer_map_with_progress(
        &self,
        symmetry: usize,
        source: usize,
        target: usize,
        opts: &deform::TransferOptions,
        callback: Option<&mut ProgressFn>,
    ) -> Result<Vec<Option<u32>>> {
        let source = self.transfer_side(symmetry, source)?;
        let target = self.transfer_side(symmetry, target)?;
        let samples = self.samples()?;
        let urshape: Vec<_> = self.symmetries()?[symmetry]
            .dense
            .urshape
            .iter()
            .map(|&u| samples.positions[u as usize])
            .collect();
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(self.params.threads)
            .build()
            .map_err(|e| Error::Internal(format!("cannot start worker threads: {e}")))?;
        let mut progress = Progress::new(callback, Stage::Symmetries, Some(Arc::new(pool)));
        deform::transfer_map(
            &self.input.positions,
            &urshape,
            source,
            target,
            self.scale,
            opts,
            &mut progress,
        )
    }

    /// Carries per-vertex `values` of instance `source` of symmetry `symmetry` (`dim`
    /// finite numbers per vertex, in the order of `Symmetry::vertices`) to instance
    /// `target`: `dim` numbers per target vertex, NaN for the unassigned ones (see
    /// [`Analysis::transfer_map`], default [`deform::TransferOptions`]).
    ///
    /// Errors: as [`Analysis::transfer_map`], and `InvalidArgument` for values that fail
    /// [`deform::check_values`] (checked first).
    pub fn transfer(
        &self,
        symmetry: usize,
        source: usize,
        target: usize,
        values: &[f64],
        dim: usize,
    ) -> Result<Vec<f64>> {
        self.transfer_with_progress(symmetry, source, target, values, dim, None)
    }

    /// [`Analysis::transfer`] reporting its progress to `callback`, which may cancel it (see
    /// [`Analysis::transfer_map_with_progress`]).
    pub fn transfer_with_progress(
        &self,
        symmetry: usize,
        source: usize,
        target: usize,
        values: &[f64],
        dim: usize,
        callback: Option<&mut ProgressFn>,
    ) -> Result<Vec<f64>> {
        let count = self.transfer_side(symmetry, source)?.vertices.len();
        deform::check_values(values, dim, count)?;
        let opts = deform::TransferOptions::default();
        let map = self.transfer_map_with_progress(symmetry, source, target, &opts, callback)?;
        deform::transfer_values(&map, values, dim, count)
    }

    /// Instance `k` of symmetry `symmetry` as one side of a transfer, or `InvalidArgument`
    /// when out of range (`NotReady` before `Stage::Symmetries`).
    fn transfer_side(&self, symmetry: usize, k: usize) -> Result<deform::TransferInstance<'_>> {
        let all = self.symmetries()?;
        let set = all.get(symmetry).ok_or_else(|| {
            Error::InvalidArgument(format!(
                "symmetry {symmetry} out of range ({} symmetries)",
                all.len()
            ))
        })?;
        let inst = set.dense.instances.get(k).ok_or_else(|| {
            Error::InvalidArgument(format!(
                "instance {k} out of range (symmetry {symmetry} has {} instances)",
                set.dense.instances.len()
            ))
        })?;
        Ok(deform::TransferInstance {
            deformation: &inst.deformation,
            vertices: &set.vertices[k],
        })
    }
}

/// What a set of a later pass adds to the symmetries found so far.
enum Addition {
    /// Maps from the start instance of `grown_from[symmetry]` onto copies it missed.
    Completion {
        symmetry: usize,
        instances: Vec<DiscreteInstance>,
    },
    /// A set of its own, of instances on unexplained edges only.
    Set(InstanceSet),
    /// Nothing new.
    Nothing,
}

/// Sorts `set` (edge indices into the full graph) out against the sets `grown_from` found
/// before, `live` marking the edges they do not explain. An instance lying on a found set's
/// start instance (most of its edges there) makes `set` a completion of that set: its
/// instances on unexplained edges are composed through it ([`matching::compose_through`]).
/// Otherwise its instances on unexplained edges form a set of their own, if its start
/// instance is one of them and at least `min_instances` are.
fn addition(
    set: &InstanceSet,
    grown_from: &[InstanceSet],
    live: &[bool],
    opts: &MatchingOptions,
) -> Addition {
    let n = set.instances.len();
    let new: Vec<usize> = (0..n)
        .filter(|&k| set.instance_edges(k).all(|e| live[e as usize]))
        .collect();
    let via = (0..n).find_map(|k| {
        let edges: Vec<u32> = set.instance_edges(k).collect();
        grown_from
            .iter()
            .position(|found| {
                let on = edges
                    .iter()
                    .filter(|&&e| found.instance_edges(0).any(|f| f == e))
                    .count();
                2 * on > edges.len()
            })
            .map(|symmetry| (k, symmetry))
    });
    if let Some((via, symmetry)) = via {
        let targets: Vec<usize> = new.into_iter().filter(|&k| k != via).collect();
        let instances = matching::compose_through(&grown_from[symmetry], set, via, &targets, opts);
        return if instances.is_empty() {
            Addition::Nothing
        } else {
            Addition::Completion {
                symmetry,
                instances,
            }
        };
    }
    if new.len() == n {
        return Addition::Set(set.clone());
    }
    if new.first() != Some(&0) || new.len() < opts.min_instances {
        return Addition::Nothing;
    }
    Addition::Set(InstanceSet {
        score: set.score,
        instances: new.iter().map(|&k| set.instances[k].clone()).collect(),
    })
}

/// The dense-stage input of a discrete set over `graph`: its correspondences as constraints,
/// region growing seeded at the middle of the start instance's first matched edge.
fn symmetry_input(graph: &FeatureGraph, set: &InstanceSet) -> SymmetryInput {
    let instances = set
        .instances
        .iter()
        .map(|i| {
            let edges: Vec<(u32, u32, bool)> = i
                .edges
                .iter()
                .map(|e| (e.start_edge, e.edge, e.reversed))
                .collect();
            InstanceInput::from_feature_match(graph, i.mirrored, &i.vertices, &edges)
        })
        .collect();
    let seed = set
        .instances
        .first()
        .and_then(|start| start.edges.first())
        .and_then(|e| graph.edges.get(e.start_edge as usize))
        .and_then(|e| e.polyline.get(e.polyline.len() / 2).copied());
    SymmetryInput {
        instances,
        seed,
        detail: Vec::new(),
    }
}

fn not_ready(stage: Stage) -> Error {
    Error::NotReady(format!(
        "run the analysis up to stage '{}' before reading its results",
        stage.name()
    ))
}
