//! Randomized graph matching: discrete symmetries between feature subgraphs (paper §5).
//!
//! **Inner loop** (one *trial*, `grow.rs`): a random directed start edge (a random edge, a
//! random direction) is compared with every other directed edge of the same scale, each
//! with the mirrored bit off and on (the start edge itself only reversed or mirrored); every
//! comparison scoring at least `min_edge_score` starts an instance. The start instance then
//! grows from a random end of the start edge: the candidates are its out-edges not yet in
//! it; each candidate's *expected benefit* is the sum over the other instances of its best
//! match score there (scores below `min_edge_score` ignored); the candidate with the highest
//! benefit is added to the start instance and its best matches to their instances; all
//! candidates are re-evaluated, now including the out-edges of the newly added vertex; when
//! none matches any more, the out-edges of the start edge's other end join the candidates,
//! and growing stops when nothing matches at all. Instances with fewer than `k_min` vertex
//! correspondences are dropped; the others are taken largest first (the size discounted by
//! the dispersion of their length ratios, `sigma_dispersion`: a wrong automorphism of a
//! symmetric subgraph may grow larger than the right map), each vertex-disjoint from those
//! taken before (an overlapping one is another hypothesis about a subgraph
//! already explained); then those mapping fewer than `min_relative_size` of the set's
//! subgraph (the start-instance vertices and edges any of them maps; each instance's count
//! discounted by the same exp(−D/`sigma_dispersion`)) are dropped too: a copy of the
//! subgraph maps most of it, a chance match of weak criteria only a fragment. An instance
//! may overlap the start instance, as a self-symmetry, but not as a map fixing more than
//! half of its vertices. Elements of the start instance that no remaining instance matched
//! are dropped from it.
//!
//! **Feature skipping** (topological noise): a candidate, on the start instance's side as on
//! the matched side, is not only a single edge but also the *chain* continuing it over up to
//! `max_skip` vertices, each time along the out-edge whose tangent best continues the line
//! (turning by less than 90°). A chain never passes through a vertex already in its
//! instance; its length is the sum, its curvature the length-weighted mean of its edges'.
//! Among equally good matches the shorter chain wins.
//!
//! **Edge score** P(e, e′) (`score.rs`): a product of five criteria, each a Gaussian
//! `exp(−½(Δ/σ)²)` normalised to [0, 1] and each switchable:
//! - *structure*: the newly matched vertices have the same degree, and every edge between the
//!   new vertex and a vertex already in the instance exists in both instances (subgraph
//!   isomorphy); any failure multiplies by `structure_penalty`. A mapping that would send one
//!   vertex to two, or two to one, or peaks of different Gaussian-curvature sign onto each
//!   other, scores 0;
//! - *length*: Δ = difference of the lengths, σ = `sigma_length`·ε;
//! - *geodesic distances* on the original surface from the new vertex to every vertex
//!   already matched in the instance, on both sides: Δ = root-mean-square difference, or
//!   with `geodesic_product` the root of the sum of squares (the product of one Gaussian
//!   per matched vertex: a systematic distortion accumulates over the instance instead of
//!   being averaged with the short distances), σ = `sigma_geodesic`·ε; distances are cut off
//!   at `geodesic_radius`·ε (bounded Dijkstra runs from every feature vertex, done once);
//! - *angles*: of the candidate's tangent at its start vertex relative to the tangent there
//!   of the edge through which that vertex joined the instance, counter-clockwise about the
//!   outward normal, negated on the matched side for mirrored instances;
//!   σ = `sigma_angle_degrees`;
//! - *curvature*: mean signed geodesic curvature (negated for mirrored instances), either by
//!   value (Δ = difference of κ·ε, σ = `sigma_curvature`) or by sign only (1 when both bend
//!   the same way, else `exp(−½ κκ′ε²/σ²)`, so only clearly opposite bends are penalised).
//!
//! The start edges are compared by structure (degrees at both ends), length, geodesic
//! distance between the ends and curvature (there is no incoming edge for an angle yet).
//!
//! **Outer loop** ([`detect`]): `trials` inner loops run in parallel, trial `t` of round `r`
//! with its own `ChaCha8Rng` seeded from (seed, r, t), so the result does not depend on the
//! thread count. Each result with at least `min_instances` instances is scored
//! (`set_score`, nᵢ the vertex plus edge correspondences of instance i, pᵢ = 1 − exp(−λ nᵢ)
//! the paper's probability that instance i is not a false positive) by the paper's formula
//! ∏ pᵢ, the expected gain Σ pᵢ its text describes, or (the default) the expected number of
//! validated graph elements Σ nᵢ pᵢ; the best (ties: lower trial index) is kept, its edges
//! and vertices are removed from the graph, and the next round starts.
//!
//! Why the default is not the paper's: ∏ pᵢ falls with every additional instance, so a set
//! never grows past its strongest few (windows-folded lost its fourth window); Σ pᵢ
//! saturates at nᵢ ≈ 15, so five fragments of a motif (6 of its 9 vertices each, one of them
//! on a distractor) outscored its four whole instances, and which of the two won changed
//! with a float32 rounding of the input (relief-rigid: 4.69 against 3.95). Σ nᵢ pᵢ keeps
//! the paper's discount of weakly supported instances, rewards every further instance and
//! prefers whole instances to fragments (there: 88 against 75); it picked the same sets as
//! Σ pᵢ on the other scenes and sampling seeds measured (`examples/matching_dump.rs`).
//! **Stop criterion:** a round in which no trial finds a set with `min_instances` instances
//! of at least `k_min` vertex correspondences each, or no edge left.
//!
//! Only features of the same scale (`FeatureVertex::scale`) are compared.

mod chain;
mod compose;
mod geodesic;
mod grow;
mod score;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use crate::error::{ensure_arg, Result};
use crate::features::FeatureGraph;
use crate::progress::Progress;
use crate::surface::SampledSurface;

use chain::Context;
pub use compose::compose_through;
use geodesic::Geodesics;

/// How the curvature criterion compares two edges' mean geodesic curvatures.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CurvatureCriterion {
    /// Curvature is not compared.
    Ignore = 0,
    /// The values are compared (σ = `sigma_curvature`, in 1/ε).
    Value = 1,
    /// Only opposite bending is penalised (σ = `sigma_curvature` sets how much bending
    /// counts, in 1/ε).
    Sign = 2,
}

/// How an instance set is scored against the other trials' sets.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SetScore {
    /// ∏ᵢ (1 − exp(−λ nᵢ)), the paper's formula: the probability that no instance is a
    /// false positive. An additional instance always lowers it.
    Product = 0,
    /// Σᵢ (1 − exp(−λ nᵢ)), the expected gain the paper's text describes ("each instance is
    /// worth one unit"): an additional instance raises it by its own probability.
    Sum = 1,
    /// Σᵢ nᵢ (1 − exp(−λ nᵢ)), the expected number of graph elements the set validates:
    /// an additional instance raises it, and whole instances outweigh more fragments.
    Elements = 2,
}

/// Options of the matching stage. Lengths are in units of ε (the scale of the features
/// compared, [`crate::features::FeatureVertex::scale`]).
#[derive(Debug, Clone, PartialEq)]
pub struct MatchingOptions {
    /// Compare edge lengths. Default true.
    pub match_lengths: bool,
    /// σ of the edge-length criterion, in ε, > 0. Default 2 (strict: relief-general's
    /// leaves, warped by 0.78–1.25, are not grouped; the rigid and bent ones are).
    pub sigma_length: f64,
    /// Compare geodesic distances to the vertices already matched. Default true.
    pub match_geodesics: bool,
    /// σ of the geodesic-distance criterion (root-mean-square difference, or root of the
    /// sum of squares with `geodesic_product`), in ε, > 0.
    /// Default 3 (chosen with `sigma_length` on the relief scenes).
    pub sigma_geodesic: f64,
    /// Geodesic distances are computed up to (and cut off at) this radius, in ε, > 0.
    /// Default 100.
    pub geodesic_radius: f64,
    /// Compare the angles between outgoing and incoming tangents. Default true.
    pub match_angles: bool,
    /// σ of the angle criterion, in degrees, > 0. Default 20.
    pub sigma_angle_degrees: f64,
    /// How curvatures are compared. Default `Value`.
    pub curvature: CurvatureCriterion,
    /// σ of the curvature criterion, in 1/ε (κ·ε, dimensionless), > 0. Default 0.02.
    pub sigma_curvature: f64,
    /// Check the graph structure (degrees, subgraph isomorphy). Default true.
    pub match_structure: bool,
    /// Factor applied when the structure check fails, in [0, 1]. Default 0.25 (paper).
    pub structure_penalty: f64,
    /// Matches scoring below this are ignored, in [0, 1]. Default 0.2 (paper).
    pub min_edge_score: f64,
    /// Instances with fewer vertex correspondences are dropped, ≥ 2. Default 4 (paper).
    pub k_min: usize,
    /// Feature skipping: a candidate line may pass over up to this many vertices, 0..=7.
    /// Default 3 (paper).
    pub max_skip: usize,
    /// λ of the set score (per graph element), > 0. Default 0.2 (paper; range 0.1–0.5).
    pub lambda: f64,
    /// How a set is scored. Default `Elements`.
    pub set_score: SetScore,
    /// Inner-loop trials per extracted set, 1..=1 000 000. Default 64.
    pub trials: usize,
    /// A set needs at least this many instances (the start instance included), ≥ 2.
    /// Default 2.
    pub min_instances: usize,
    /// Instances mapping fewer graph elements than this fraction of the set's subgraph are
    /// dropped (elements: the start instance's vertices and the edges of its lines that the
    /// instance maps, discounted by exp(−D/`sigma_dispersion`); the subgraph: those some
    /// instance maps), in [0, 1]. Default 0 (off; the
    /// isometric preset uses 0.5, the generalized one 0.55).
    pub min_relative_size: f64,
    /// Combine the geodesic-distance deviations to the vertices already matched as the
    /// product of their Gaussians (Δ = √Σ Δᵢ², the paper's "multiply the resulting
    /// probabilities") rather than their geometric mean (Δ = root-mean-square). Default
    /// false (the isometric preset uses true).
    pub geodesic_product: bool,
    /// Preference for consistent length ratios when a trial chooses among overlapping
    /// instances: each is weighted by its size (vertex plus edge correspondences) times
    /// exp(−D/σ), D the length-weighted variance of ln(matched length / start length) over
    /// its lines (0 for a copy at any uniform scale), dimensionless, > 0. Default 0.2.
    /// A larger wrong automorphism of a symmetric subgraph (a window turned upside down,
    /// D 0.19–0.26, 16 elements) loses to the right map (D ≤ 0.02, 10 elements) when the
    /// generalized preset's criteria cannot tell them apart. At 0.1 the synthetic motif of
    /// `tests/matching.rs` loses a mirrored copy to an unmirrored map of lower D. The same
    /// discount applies to `min_relative_size`: on relief-general at sampling seed 2 a
    /// 5-vertex piece of a distractor (D 0.14) otherwise joined the leaves' set with 0.58 of
    /// the subgraph (the leaves' right maps there: D 0.01–0.04).
    pub sigma_dispersion: f64,
}

impl Default for MatchingOptions {
    fn default() -> Self {
        MatchingOptions {
            match_lengths: true,
            sigma_length: 2.0,
            match_geodesics: true,
            sigma_geodesic: 3.0,
            geodesic_radius: 100.0,
            match_angles: true,
            sigma_angle_degrees: 20.0,
            curvature: CurvatureCriterion::Value,
            sigma_curvature: 0.02,
            match_structure: true,
            structure_penalty: 0.25,
            min_edge_score: 0.2,
            k_min: 4,
            max_skip: 3,
            lambda: 0.2,
            set_score: SetScore::Elements,
            trials: 64,
            min_instances: 2,
            min_relative_size: 0.0,
            geodesic_product: false,
            sigma_dispersion: 0.2,
        }
    }
}

/// Largest supported [`MatchingOptions::max_skip`].
pub const MAX_SKIP: usize = 7;

impl MatchingOptions {
    /// Checks every field; the message names the first offending one.
    pub fn validate(&self) -> Result<()> {
        let positive = |name: &str, v: f64, max: f64| {
            ensure_arg(v.is_finite() && v > 0.0 && v <= max, || {
                format!("matching.{name} must be finite, > 0 and <= {max}, got {v}")
            })
        };
        positive("sigma_length", self.sigma_length, 1e6)?;
        positive("sigma_geodesic", self.sigma_geodesic, 1e6)?;
        positive("geodesic_radius", self.geodesic_radius, 1e6)?;
        positive("sigma_angle_degrees", self.sigma_angle_degrees, 1e6)?;
        positive("sigma_curvature", self.sigma_curvature, 1e6)?;
        positive("lambda", self.lambda, 100.0)?;
        positive("sigma_dispersion", self.sigma_dispersion, 1e6)?;
        let unit = |name: &str, v: f64| {
            ensure_arg((0.0..=1.0).contains(&v), || {
                format!("matching.{name} must be in [0, 1], got {v}")
            })
        };
        unit("structure_penalty", self.structure_penalty)?;
        unit("min_edge_score", self.min_edge_score)?;
        unit("min_relative_size", self.min_relative_size)?;
        let count = |name: &str, v: usize, lo: usize, hi: usize| {
            ensure_arg((lo..=hi).contains(&v), || {
                format!("matching.{name} must be in {lo}..={hi}, got {v}")
            })
        };
        count("k_min", self.k_min, 2, 1_000_000)?;
        count("max_skip", self.max_skip, 0, MAX_SKIP)?;
        count("trials", self.trials, 1, 1_000_000)?;
        count("min_instances", self.min_instances, 2, 1_000_000)
    }
}

/// The discrete symmetries of a feature graph: instance sets, best first.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct DiscreteSymmetries {
    /// In extraction order; no two sets share a feature edge.
    pub sets: Vec<InstanceSet>,
}

/// Instances of one feature subgraph.
#[derive(Debug, Clone, PartialEq)]
pub struct InstanceSet {
    /// The set score (see [`SetScore`]), > 0.
    pub score: f64,
    /// Instance 0 is the start instance (each of its vertices and edges maps to itself, not
    /// mirrored); the others map a subset of its vertices and edges. At least
    /// `min_instances` of them.
    pub instances: Vec<DiscreteInstance>,
}

/// One instance: a partial map from the start instance's feature subgraph onto its own.
#[derive(Debug, Clone, PartialEq)]
pub struct DiscreteInstance {
    /// True when the map reverses orientation (a reflection: tangent frames flip against the
    /// outward normal).
    pub mirrored: bool,
    /// (start-instance feature vertex, this instance's feature vertex), ascending by the
    /// first; both are indices into [`FeatureGraph::vertices`], injective both ways.
    pub vertices: Vec<(u32, u32)>,
    /// Edge correspondences, ascending by (start_edge, edge).
    pub edges: Vec<EdgeCorrespondence>,
}

/// A start-instance edge and the edge of another instance it maps to.
///
/// With feature skipping, a line of one instance may be a chain of several edges matched to
/// one edge (or chain) of the other; then every edge of either chain is paired with each
/// edge of the other whose share of its chain's arc length overlaps its own.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub struct EdgeCorrespondence {
    /// Index into [`FeatureGraph::edges`] of the start instance's edge.
    pub start_edge: u32,
    /// Index into [`FeatureGraph::edges`] of this instance's edge.
    pub edge: u32,
    /// True when `edge` runs opposite to `start_edge` (its `from` corresponds to the start
    /// edge's `to` side).
    pub reversed: bool,
}

/// Finds the discrete symmetries of `graph`, a feature graph of `surface` (geodesic
/// distances are measured over `surface`'s topology graph), with master seed `seed`.
/// Reports `progress` (ending with 1.0); parallel work runs in its pool, and the result is
/// the same for any thread count.
///
/// Errors: `InvalidArgument` for bad options or a graph that does not fit `surface`
/// (indices out of range, non-finite annotations); `Cancelled` when the callback asks to
/// stop.
pub fn detect(
    graph: &FeatureGraph,
    surface: &SampledSurface,
    opts: &MatchingOptions,
    seed: u64,
    progress: &mut Progress,
) -> Result<DiscreteSymmetries> {
    detect_anchored(graph, surface, &[], opts, seed, progress)
}

/// [`detect`] with *anchor* edges (`anchors[e]` true; empty: none): only a start instance
/// may take them, no other instance, so that a motif already explained (the completion
/// passes of [`crate::Analysis::symmetries`] anchor the start instances of the sets found)
/// is matched onto the rest of the graph only, never onto itself (a self-symmetry of it
/// would otherwise take its edges before a leftover copy could be matched to it). The
/// rounds' trials start from anchor edges as long as that finds a set, then from any edge
/// (drawn from all edges, a third of the trials or fewer started on a motif's anchors
/// on the noisy scenes, and its leftover copy was missed at 64 trials).
///
/// Errors: as [`detect`], and `InvalidArgument` when `anchors` is neither empty nor one
/// flag per edge.
pub fn detect_anchored(
    graph: &FeatureGraph,
    surface: &SampledSurface,
    anchors: &[bool],
    opts: &MatchingOptions,
    seed: u64,
    progress: &mut Progress,
) -> Result<DiscreteSymmetries> {
    opts.validate()?;
    validate_graph(graph, surface)?;
    ensure_arg(
        anchors.is_empty() || anchors.len() == graph.edges.len(),
        || {
            format!(
                "{} anchor flags for a graph of {} edges",
                anchors.len(),
                graph.edges.len()
            )
        },
    )?;
    progress.report(0.0)?;
    let geodesics = if opts.match_geodesics {
        Geodesics::new(
            graph,
            surface,
            opts.geodesic_radius,
            &mut progress.sub(0.0, 0.2),
        )?
    } else {
        Geodesics::default()
    };
    let adjacency = graph.adjacency();
    let mut removed_edge = vec![false; graph.edges.len()];
    let mut removed_vertex = vec![false; graph.vertices.len()];
    let mut sets = Vec::new();
    let total = graph.edges.len().max(1) as f64;
    // Rounds start from anchor edges while that finds sets (completions), then anywhere.
    let mut from_anchors = anchors.contains(&true);
    for round in 0u64.. {
        let ctx = Context {
            graph,
            adjacency: &adjacency,
            geodesics: &geodesics,
            removed_edge: &removed_edge,
            removed_vertex: &removed_vertex,
            anchors,
            opts,
        };
        let starts = ctx.start_edges();
        if starts.is_empty() {
            break;
        }
        let anchored: Vec<u32>;
        let origins: &[u32] = if from_anchors {
            anchored = (starts.iter().copied())
                .filter(|&e| anchors[e as usize])
                .collect();
            &anchored
        } else {
            &starts
        };
        if origins.is_empty() {
            from_anchors = false;
            continue;
        }
        let done = removed_edge.iter().filter(|&&r| r).count() as f64 / total;
        let mut best: Option<grow::Found> = None;
        for batch in (0..opts.trials).step_by(TRIAL_BATCH) {
            let end = (batch + TRIAL_BATCH).min(opts.trials);
            let found: Vec<Option<grow::Found>> = progress.install(|| {
                (batch..end)
                    .into_par_iter()
                    .map(|t| {
                        let mut rng = ChaCha8Rng::seed_from_u64(trial_seed(seed, round, t as u64));
                        grow::trial(&ctx, origins, &starts, &mut rng)
                    })
                    .collect()
            });
            for f in found.into_iter().flatten() {
                if best.as_ref().is_none_or(|b| f.set.score > b.set.score) {
                    best = Some(f);
                }
            }
            // The fraction of edges removed so far, plus this round's trials counted as if
            // the round removed half of the rest (the number of rounds is not known ahead).
            let within = end as f64 / opts.trials as f64;
            progress.report(0.2 + 0.8 * (done + (1.0 - done) * within * 0.5))?;
        }
        let Some(found) = best else {
            if from_anchors {
                from_anchors = false;
                continue;
            }
            break;
        };
        for &e in &found.edges {
            removed_edge[e as usize] = true;
        }
        for &v in &found.vertices {
            removed_vertex[v as usize] = true;
        }
        sets.push(found.set);
    }
    progress.report(1.0)?;
    Ok(DiscreteSymmetries { sets })
}

/// Trials run between two progress reports (and cancellation checks): 16 took 61–71 ms on
/// one thread in the costliest round of relief-rigid-points at 200k vertices.
const TRIAL_BATCH: usize = 8;

/// The seed of trial `trial` of round `round`: the master seed and the two indices mixed by
/// SplitMix64 steps, so neighbouring trials get unrelated streams.
fn trial_seed(seed: u64, round: u64, trial: u64) -> u64 {
    let mix = |mut z: u64| {
        z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    };
    mix(mix(mix(seed) ^ round) ^ trial)
}

/// Checks that `graph` is a well-formed feature graph of `surface`.
fn validate_graph(graph: &FeatureGraph, surface: &SampledSurface) -> Result<()> {
    let n = graph.vertices.len();
    for (i, v) in graph.vertices.iter().enumerate() {
        ensure_arg((v.sample as usize) < surface.len(), || {
            format!(
                "feature vertex {i} sits at sample {} of a surface with {} samples",
                v.sample,
                surface.len()
            )
        })?;
        ensure_arg(
            v.scale.is_finite()
                && v.scale > 0.0
                && v.normal.iter().all(|x| x.is_finite())
                && v.position.iter().all(|x| x.is_finite()),
            || format!("feature vertex {i} has a non-finite position, normal or scale"),
        )?;
    }
    for (k, e) in graph.edges.iter().enumerate() {
        ensure_arg((e.from as usize) < n && (e.to as usize) < n, || {
            format!(
                "feature edge {k} joins vertices {} and {} of {n}",
                e.from, e.to
            )
        })?;
        ensure_arg(
            e.length.is_finite()
                && e.length >= 0.0
                && e.curvature.is_finite()
                && e.tangents.iter().flatten().all(|x| x.is_finite()),
            || format!("feature edge {k} has a non-finite length, curvature or tangent"),
        )?;
    }
    Ok(())
}
