//! Feature lines and the annotated feature graph (paper §4.1 "Classification" to
//! "Additional edges", §4.2).
//!
//! **Extrinsic** ([`extrinsic`]), per scale:
//! 1. *Classification:* samples whose scale-normalised crease measure
//!    ([`Curvature::crease`], positive on ridges and valleys) exceeds `crease_threshold`
//!    are line candidates, by hysteresis (as in edge and ridge extraction): only the
//!    connected pieces (over the topology graph) that somewhere exceed
//!    `crease_seed_factor`·`crease_threshold` are kept, so weak isolated blobs (the smooth,
//!    Phong-tessellated samples of a relief mesh give many between 0.3 and 0.9 on flat
//!    parts) start no line, while a strong line's weaker stretches still continue it.
//!    Ridge candidates (κ1 > 0) and valley candidates (κ1 < 0) are
//!    processed separately and their graphs kept side by side: an embossed ridge is flanked
//!    by two weaker valleys at its foot, which would otherwise merge with it into one wide
//!    band.
//! 2. *Bridges* (see `bridge_distance`): a candidate is joined (a new line-graph edge) to its nearest candidate
//!    within `bridge_distance`·ε that is more than four times that far away along the
//!    candidates (or not connected at all), when the two face each other and at least one
//!    is the corner of a bend (of 60°–130°; both in pieces at least `min_spur_length`·ε
//!    long). Where two crests cross, the crease measure vanishes and the classification
//!    often leaves the X as two right-angled bends touching across a hole, which the
//!    sphere test sees as two separate segments; bridged, they shrink into one junction.
//!    Two facing line ends are left to gap closing (step 7), lines running side by side
//!    are not bridged (neither bends towards the other).
//! 3. *Shrinking:* each candidate moves to the centroid of the candidates within graph
//!    distance `shrink_radius`·ε (over the topology graph restricted to candidates; the
//!    neighbourhoods are found once), and is projected back onto the MLS surface
//!    ([`MlsSurface::project`]); `shrink_iterations` times. The bands collapse onto their
//!    centre lines; line ends recede by about `shrink_radius`/2·ε per iteration.
//! 4. *Sphere-crossing test:* around each line point a sphere of radius `sphere_radius`·ε;
//!    the line-graph edges leaving the part of the line graph inside the sphere that is
//!    connected to the centre cross it, crossings within `crossing_merge`·ε of each other
//!    count once: 1 = dead end, 2 = segment, ≥ 3 = crossing (0, a piece shorter than the
//!    sphere, counts as segment). Only the centre's own connected piece is looked at, so a
//!    nearby unrelated line does not turn a segment into a crossing.
//! 5. *Vertices:* each connected component of dead-end points and of crossing points is one
//!    vertex, placed at the component point farthest (in graph distance) from the rest of the
//!    line: the line's end for a dead end, the junction for a crossing.
//! 6. *Edges:* a multi-source Dijkstra from all vertices over the line graph (lengths between
//!    the shrunk positions) gives graph-Voronoi regions; where two regions meet, their
//!    vertices are joined by the shortest path through the meeting edge. Two vertices may be
//!    joined more than once (e.g. the two arcs of a circle through two crossings) when the
//!    meeting points are more than `sphere_radius`·ε apart.
//! 7. *Additional edges:* dead ends facing each other across a gap (within
//!    `gap_extension`·ε, each in front of the other's tangent) merge into one vertex at their
//!    centroid — a crossing where three or more meet (the detector tends to leave an
//!    X-junction as four dead ends around a hole) — or, when another line passes within
//!    `sphere_radius`·ε of the centroid and in front of all of them, into a new crossing on
//!    that line (which is split there); then every other dead end is extended along its tangent by up to
//!    `gap_extension`·ε, and when the extension comes within `crossing_merge`·ε of another
//!    edge, the dead end is removed, its edge continued to the hit point, and the hit edge
//!    split there by a new crossing (or joined to the hit edge's end vertex when that is
//!    within `sphere_radius`·ε of arc length).
//! 8. *Clean-up:* edges that end in a dead end and are shorter than `min_spur_length`·ε
//!    or weak, with fewer than a quarter of their samples above
//!    `crease_seed_factor`·`crease_threshold` (a strong band's weak fringe shrinks into such
//!    a spur; weak ones go already before gap closing), are dropped; vertices left with exactly two edge ends are dissolved (their edges joined);
//!    a vertex with one edge end is a dead end, one with three or more a crossing.
//! 9. *Band feet:* an edge of one kind (ridge or valley) that ends in a dead end, has at
//!    least half of its polyline points within `sphere_radius`·ε of the other kind's lines
//!    and a lower mean crease measure than the other kind's line points beside it is the
//!    weak foot of a stronger band and is dropped (then step 8's dissolving and kinds
//!    again). An embossed ridge is flanked by two valleys at its foot; on a wide crest
//!    (relief-general's leaf that the deformation scales by about 1.35) they pass the
//!    threshold and shrink into short pieces 1.5–2 ε beside the crest, each adding dead
//!    ends the motif does not have (1–9 per leaf without this step). Measured: every leaf
//!    and window of the five base scenes at sampling seeds 0, 1, 2 and 7 then has the
//!    motif's degrees; coverage 0.8 left one leaf piece of 10 points with 6 beside the
//!    outline, and 2 or 2.5 ε instead of the sphere radius left most pieces. The paper has
//!    no such step (its ridge and valley lines are one set).
//!
//! A closed line without any junction or end (a lone circle) has no vertex and gives no
//! edge.
//!
//! **Intrinsic** ([`intrinsic`]): samples whose disc of radius 2ε has a mean scale-normalised
//! Gaussian curvature |K|·ε² (its total curvature, the area of the Gauss image of its rim,
//! over its area) above `gaussian_threshold`, the largest within `peak_separation`·ε, are
//! peaks (sign of the total: +1 elliptic, −1 hyperbolic); each peak is joined to its
//! `peak_neighbours` nearest peaks in geodesic (topology-graph Dijkstra) distance, by the
//! Dijkstra path; the edge's length is that of the path straightened on the MLS surface
//! ([`straighten`]). The total, not the pointwise K, decides: rounded edges show phantom
//! pointwise K but carry no total curvature.
//!
//! **Annotation** (both): an edge's `length` is its Dijkstra length (intrinsic: straightened,
//! see above); its `curvature` the mean
//! signed geodesic curvature of its interior (all but `sphere_radius`·ε, at most a quarter
//! of the edge, at each end, where the line bends into its vertex): the total turning of
//! the tangents of quadratic curve fits in the tangent plane at the interior polyline points
//! (window ±`curve_window`·ε of arc length), summed point to point, over the interior's arc
//! length; its `tangents` the unit directions from each end to the polyline point
//! `tangent_length`·ε along it, in the tangent plane of that end. **Sign of the geodesic curvature:** with `t` the travel direction from `from` to
//! `to` and `n` the outward surface normal, positive means the edge turns towards `n × t`
//! (left, counter-clockwise when seen from outside the surface); reversing the edge or
//! mirroring the surface flips the sign.
//!
//! **Multi-resolution** (`scales`, multipliers of the surface's ε): at a multiplier ≠ 1 the
//! curvature is re-estimated on the same samples at that scale (default
//! [`CurvatureOptions`]), and all lengths of these options scale with it. The paper does not
//! say how scales are combined; here the graphs are kept side by side as a disjoint union
//! (no vertex or edge joins two scales), each vertex carrying its `scale`, so matching
//! compares features of one scale with features of the same scale.
//!
//! **Noisy input** (`max_relative_noise`, `max_noise_scale`): when the sampling measured
//! the input as noisy and smoothed it ([`SampledSurface::smoothed`]), every multiplier is
//! raised by the factor min(`max_noise_scale`, max(1, σ̂/(`max_relative_noise`·ε))), σ̂ the
//! measured noise level ([`SampledSurface::noise`]): the features work at a scale of which
//! the noise is at most a quarter (default 0.25), but at most 1.25× coarser (default). The
//! crease measure is a fourth-order quantity: the smoothing removes the noise at sample
//! scale but leaves bumps of about its window, which a fit at ε turns into spurious line
//! pieces, bridges and lost junctions. The paper picks ε by hand per scan; here only the
//! features of noisy input work at the coarser scale (their own lengths scale with it, as
//! for any multiplier), the sampling, the matching's ε and the alignment stay at ε.
//! Measured on the five noisy base scenes at 100k vertices (σ̂ 0.35–0.47 ε), the scenes'
//! ε, sampling seeds 0–2 (`eval_scenes --features scale=M` with the factor off, 51
//! instances per variant): meshes found 25 instances at M = 1 (the feature graphs' summed
//! degree-histogram distance to the motifs at seed 0: 72), 38 at 1.15, 45 at 1.25 (31), 44
//! at 1.4 (1.5: distance 47); the noisy point clouds 41 at 1 and 50 at 1.25. The factor
//! without the cap (the windows at 1.5–1.7) found 43 on the meshes and lost 6 noisy
//! point-cloud windows. CGAL's fandisk with 0.1% noise (σ̂ 0.17 ε, `tests/features.rs`)
//! and clean input (not smoothed) are unaffected. Most of the meshes' gap to the point
//! clouds was their spikes' folded triangle fans, not the scale: with mesh outliers moved
//! back into their rings and smoothed meshes sampled at their vertices first (see
//! [`crate::surface`]) the meshes found 48 of 51 at 1.25 (distance 21 at seed 0).
//!
//! Per-point work runs in parallel; the result does not depend on the thread count.

mod annotate;
mod gaps;
mod graph;
mod intrinsic;
mod lines;

pub use intrinsic::straighten;

use std::ops::Range;

use nalgebra::{Point3, Vector3};
use rayon::prelude::*;

use crate::curvature::{self, Curvature, CurvatureOptions, MlsSurface};
use crate::error::{ensure_arg, Result};
use crate::progress::Progress;
use crate::surface::SampledSurface;

/// Options of the feature stage. Lengths are in units of ε (the surface's scale times the
/// current multiplier of `scales`).
#[derive(Debug, Clone, PartialEq)]
pub struct FeatureOptions {
    /// Samples with crease measure (dimensionless, [`Curvature::crease`]) above this are line
    /// candidates, > 0. Default 0.3: on the relief scenes the ridge crests reach ~2 and
    /// their concave feet ~0.3, so 0.3 keeps the crests only; a rounded box gives the same
    /// graph from 0.03 to 0.3 (the test checks this factor 10).
    pub crease_threshold: f64,
    /// Hysteresis: a connected piece of candidates is kept only when one of its samples
    /// exceeds this multiple of `crease_threshold` (dimensionless), ≥ 1 (1 = plain
    /// thresholding). Default 3: the relief scenes' spurious pieces peak below 0.9, their
    /// real crease lines above 2.
    pub crease_seed_factor: f64,
    /// Bridges: line candidates closer than this to each other but more than four times as
    /// far apart along the candidates (or not connected at all), facing each other, one a
    /// bend, are joined before shrinking (see the module docs), in ε, ≥ 0 (0 = no bridges).
    /// Default 2.5: on windows-folded and windows-general at sampling seeds 0–3 (32
    /// windows), windows whose junction degrees differ from the motif's (4 of degree 3, 3 of
    /// degree 4) were 17 without bridges, 1 at 2, none at 2.5 and 3.5; the relief leaves'
    /// graphs stay the same at 2.5 (one of relief-general's gains its missing crossing), and
    /// so do the fandisk's vertex counts. With the matching's `sigma_dispersion` the whole
    /// pipeline then finds every instance of the five base scenes at sampling seeds 0–2
    /// (without bridges: windows-general 3 of 4 windows at both seeds, windows-folded 3 of
    /// 4 at seed 1).
    pub bridge_distance: f64,
    /// Shrinking neighbourhood: candidates within this graph distance, in ε, > 0.
    /// Default 1.5.
    pub shrink_radius: f64,
    /// Shrinking iterations (0 = no shrinking), ≤ 100. Default 3.
    pub shrink_iterations: usize,
    /// Radius of the sphere-crossing test, in ε, > 0. Default 3 (paper: 5): the junction
    /// blobs reach this far along each branch, so two junctions closer than about twice it
    /// merge into one vertex. Measured on relief-rigid/-bent at three sampling seeds each
    /// (18 leaves, junctions ≥ 0.045 = 9 ε apart): leaves whose graph differs from the
    /// motif's (L1 distance of degree histograms) sum to 34 at 4, 13 at 3.5 and 7 at 3.
    pub sphere_radius: f64,
    /// Sphere crossings closer than this count once; also the snapping distance of gap
    /// closing, in ε, > 0. Default 1 (paper).
    pub crossing_merge: f64,
    /// Longest extension of a dead end along its tangent when closing gaps, in ε, ≥ 0
    /// (0 = no gap closing). Default 8 (4 left about a third of the relief leaves with a
    /// broken vein or outline).
    pub gap_extension: f64,
    /// Edges shorter than this that end in a dead end (spurs, tiny isolated pieces) are
    /// dropped, in ε, ≥ 0. Default 6: at the scenes' ε the leaves' tips shed two spurs of
    /// 5–6 ε (all 18 leaves of relief-rigid/-bent at three sampling seeds had them at 5, none
    /// at 6–10), while the shortest real line end, a leaf's stem, is 11 ε.
    pub min_spur_length: f64,
    /// Arc length over which end tangents are taken (finite differences), in ε, > 0.
    /// Default 3.
    pub tangent_length: f64,
    /// Half window (arc length) of the quadratic curve fits whose tangents give the geodesic
    /// curvature, in ε, > 0. Default 2.
    pub curve_window: f64,
    /// Intrinsic peaks: the scale-normalised |K|·ε² (dimensionless) averaged over a disc of
    /// radius 2ε must exceed this, > 0. Default 0.01 (a rounded box corner gives 0.125).
    pub gaussian_threshold: f64,
    /// Intrinsic peaks: non-maximum suppression radius, in ε, > 0. Default 3.
    pub peak_separation: f64,
    /// Intrinsic peaks are joined to this many nearest peaks (geodesic), 1..=64.
    /// Default 8 (paper).
    pub peak_neighbours: usize,
    /// Multipliers of the surface's ε at which features are extracted, each in (0, 100],
    /// at least one. Default `[1.0]`.
    pub scales: Vec<f64>,
    /// Noisy input ([`SampledSurface::smoothed`]): every multiplier of `scales` is raised by
    /// the factor max(1, σ̂/(`max_relative_noise`·ε)), at most `max_noise_scale`, so that the
    /// measured noise σ̂ is at most this fraction of the features' scale; in (0, 100].
    /// Default 0.25 (see the module docs, "Noisy input").
    pub max_relative_noise: f64,
    /// The largest factor `max_relative_noise` may raise the multipliers by, in [1, 100]
    /// (1 = never). Default 1.25.
    pub max_noise_scale: f64,
}

impl Default for FeatureOptions {
    fn default() -> Self {
        FeatureOptions {
            crease_threshold: 0.3,
            crease_seed_factor: 3.0,
            bridge_distance: 2.5,
            shrink_radius: 1.5,
            shrink_iterations: 3,
            sphere_radius: 3.0,
            crossing_merge: 1.0,
            gap_extension: 8.0,
            min_spur_length: 6.0,
            tangent_length: 3.0,
            curve_window: 2.0,
            gaussian_threshold: 0.01,
            peak_separation: 3.0,
            peak_neighbours: 8,
            scales: vec![1.0],
            max_relative_noise: 0.25,
            max_noise_scale: 1.25,
        }
    }
}

impl FeatureOptions {
    /// Checks every field; the message names the first offending one.
    pub fn validate(&self) -> Result<()> {
        let check = |name: &str, v: f64, zero_ok: bool| {
            ensure_arg(
                v.is_finite() && (v > 0.0 || (zero_ok && v == 0.0)) && v <= 1e3,
                || {
                    let lo = if zero_ok { ">= 0" } else { "> 0" };
                    format!("features.{name} must be finite, {lo} and <= 1000, got {v}")
                },
            )
        };
        check("crease_threshold", self.crease_threshold, false)?;
        ensure_arg(
            self.crease_seed_factor.is_finite()
                && self.crease_seed_factor >= 1.0
                && self.crease_seed_factor <= 1e3,
            || {
                format!(
                    "features.crease_seed_factor must be finite, >= 1 and <= 1000, got {}",
                    self.crease_seed_factor
                )
            },
        )?;
        check("bridge_distance", self.bridge_distance, true)?;
        check("shrink_radius", self.shrink_radius, false)?;
        check("sphere_radius", self.sphere_radius, false)?;
        check("crossing_merge", self.crossing_merge, false)?;
        check("gap_extension", self.gap_extension, true)?;
        check("min_spur_length", self.min_spur_length, true)?;
        check("tangent_length", self.tangent_length, false)?;
        check("curve_window", self.curve_window, false)?;
        check("gaussian_threshold", self.gaussian_threshold, false)?;
        check("peak_separation", self.peak_separation, false)?;
        ensure_arg(self.shrink_iterations <= 100, || {
            format!(
                "features.shrink_iterations must be <= 100, got {}",
                self.shrink_iterations
            )
        })?;
        ensure_arg((1..=64).contains(&self.peak_neighbours), || {
            format!(
                "features.peak_neighbours must be in 1..=64, got {}",
                self.peak_neighbours
            )
        })?;
        ensure_arg(!self.scales.is_empty(), || {
            "features.scales must hold at least one multiplier".to_string()
        })?;
        for &s in &self.scales {
            ensure_arg(s.is_finite() && s > 0.0 && s <= 100.0, || {
                format!("features.scales entries must be in (0, 100], got {s}")
            })?;
        }
        let r = self.max_relative_noise;
        ensure_arg(r.is_finite() && r > 0.0 && r <= 100.0, || {
            format!("features.max_relative_noise must be in (0, 100], got {r}")
        })?;
        let m = self.max_noise_scale;
        ensure_arg(m.is_finite() && (1.0..=100.0).contains(&m), || {
            format!("features.max_noise_scale must be in [1, 100], got {m}")
        })?;
        Ok(())
    }
}

/// What a feature-graph vertex is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum VertexKind {
    /// Where three or more crease lines meet.
    Crossing,
    /// Where a crease line ends.
    DeadEnd,
    /// A Gaussian-curvature peak (intrinsic graph).
    Peak,
}

/// A vertex of the feature graph.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FeatureVertex {
    /// Position on the surface (a shrunk line point, or a peak sample), model units.
    pub position: Point3<f64>,
    /// Index of the sample the vertex sits at.
    pub sample: u32,
    /// Crossing, dead end or peak.
    pub kind: VertexKind,
    /// Peaks: +1 elliptic (K > 0), −1 hyperbolic (K < 0); 0 for crossings and dead ends.
    pub sign: i8,
    /// Unit outward surface normal there.
    pub normal: Vector3<f64>,
    /// ε (model units) of the scale the vertex was found at.
    pub scale: f64,
}

/// An edge of the feature graph: a line on the surface between two vertices.
#[derive(Debug, Clone, PartialEq)]
pub struct FeatureEdge {
    /// Index of the start vertex.
    pub from: u32,
    /// Index of the end vertex.
    pub to: u32,
    /// Length along the line (its Dijkstra length; intrinsic edges: the Dijkstra path
    /// straightened on the surface), model units.
    pub length: f64,
    /// Mean signed geodesic curvature, 1/model units; positive = turning left, towards
    /// `n × t` for travel direction `t` (from → to) and outward normal `n`.
    pub curvature: f64,
    /// Unit tangents in the tangent planes of the ends: `[0]` at `from`, `[1]` at `to`,
    /// both pointing into the edge.
    pub tangents: [Vector3<f64>; 2],
    /// Sample indices along the line, from `from` to `to` (both ends included).
    pub path: Vec<u32>,
    /// Positions along the line, from → to, model units (the shrunk line points of the
    /// extrinsic graph, the samples of the intrinsic one).
    pub polyline: Vec<Point3<f64>>,
    /// Unit outward surface normal at every polyline point.
    pub normals: Vec<Vector3<f64>>,
}

/// One end of an edge seen from a vertex: a directed edge leaving it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct HalfEdge {
    /// Index into [`FeatureGraph::edges`].
    pub edge: u32,
    /// The vertex at the other end.
    pub to: u32,
    /// True when the vertex is the edge's `from` (the edge is walked forwards).
    pub forward: bool,
}

/// Out-edges of every vertex of a [`FeatureGraph`], in compressed rows.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Adjacency {
    offsets: Vec<usize>,
    half_edges: Vec<HalfEdge>,
}

impl Adjacency {
    /// The directed edges leaving vertex `v`, by ascending edge index (an edge from `v` to
    /// itself appears twice, once per direction).
    pub fn out_edges(&self, v: u32) -> &[HalfEdge] {
        &self.half_edges[self.offsets[v as usize]..self.offsets[v as usize + 1]]
    }

    /// Number of edge ends at vertex `v`.
    pub fn degree(&self, v: u32) -> usize {
        self.out_edges(v).len()
    }
}

/// The annotated feature graph, plus the shrunk feature-line points it was built from.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FeatureGraph {
    /// Crossings, dead ends or peaks.
    pub vertices: Vec<FeatureVertex>,
    /// Lines between them.
    pub edges: Vec<FeatureEdge>,
    /// Sample index of every feature-line point (extrinsic; empty for intrinsic graphs), per
    /// scale and per kind (ridges, then valleys), so a sample may appear more than once.
    pub line_points: Vec<u32>,
    /// Shrunk position of every feature-line point, model units (parallel to
    /// `line_points`).
    pub line_positions: Vec<Point3<f64>>,
}

impl FeatureGraph {
    /// The same vertices with only the edges where `keep` is true, in their order, and
    /// those edges' indices in `self` (ascending). The line points are left out: the
    /// subgraph is for matching, which does not read them.
    pub fn edge_subgraph(&self, keep: &[bool]) -> (FeatureGraph, Vec<u32>) {
        let ids: Vec<u32> = (0..self.edges.len() as u32)
            .filter(|&e| keep[e as usize])
            .collect();
        let graph = FeatureGraph {
            vertices: self.vertices.clone(),
            edges: ids
                .iter()
                .map(|&e| self.edges[e as usize].clone())
                .collect(),
            line_points: Vec::new(),
            line_positions: Vec::new(),
        };
        (graph, ids)
    }

    /// The out-edges of every vertex (computed on each call: keep it while using it).
    pub fn adjacency(&self) -> Adjacency {
        let n = self.vertices.len();
        let mut offsets = vec![0usize; n + 1];
        for e in &self.edges {
            offsets[e.from as usize + 1] += 1;
            offsets[e.to as usize + 1] += 1;
        }
        for i in 0..n {
            offsets[i + 1] += offsets[i];
        }
        let mut cursor = offsets[..n].to_vec();
        let mut half_edges = vec![
            HalfEdge {
                edge: 0,
                to: 0,
                forward: true
            };
            offsets[n]
        ];
        for (k, e) in self.edges.iter().enumerate() {
            for (v, to, forward) in [(e.from, e.to, true), (e.to, e.from, false)] {
                half_edges[cursor[v as usize]] = HalfEdge {
                    edge: k as u32,
                    to,
                    forward,
                };
                cursor[v as usize] += 1;
            }
        }
        Adjacency {
            offsets,
            half_edges,
        }
    }

    /// Appends `other` (vertex indices shifted), for combining graphs side by side.
    pub(crate) fn append(&mut self, mut other: FeatureGraph) {
        let shift = self.vertices.len() as u32;
        for e in &mut other.edges {
            e.from += shift;
            e.to += shift;
        }
        self.vertices.append(&mut other.vertices);
        self.edges.append(&mut other.edges);
        self.line_points.append(&mut other.line_points);
        self.line_positions.append(&mut other.line_positions);
    }
}

/// The extrinsic (crease-line) feature graph of `surface`, from its per-sample `curvature`
/// (estimated at `surface.scale`, one per sample), at every scale of `opts.scales`.
/// Reports `progress`, ending with 1.0.
///
/// Errors: `InvalidArgument` for bad options or a curvature array of the wrong length;
/// `Cancelled` when the progress callback asks to stop.
pub fn extrinsic(
    surface: &SampledSurface,
    curvature: &[Curvature],
    opts: &FeatureOptions,
    progress: &mut Progress,
) -> Result<FeatureGraph> {
    per_scale(surface, curvature, opts, progress, |ctx, p| {
        graph::extrinsic(ctx, opts, p)
    })
}

/// The intrinsic (Gaussian-curvature peak) feature graph of `surface`, from its per-sample
/// `curvature` (estimated at `surface.scale`), at every scale of `opts.scales`. Reports
/// `progress`, ending with 1.0. Errors as [`extrinsic`].
pub fn intrinsic(
    surface: &SampledSurface,
    curvature: &[Curvature],
    opts: &FeatureOptions,
    progress: &mut Progress,
) -> Result<FeatureGraph> {
    per_scale(surface, curvature, opts, progress, |ctx, p| {
        intrinsic::graph(ctx, opts, p)
    })
}

/// What one scale's feature extraction works on.
struct Context<'a> {
    surface: &'a SampledSurface,
    curvature: &'a [Curvature],
    /// ε of this scale, model units.
    scale: f64,
    /// The MLS surface at this scale (for projections).
    mls: MlsSurface<'a>,
}

/// Line points per parallel task (each task sets up one Dijkstra over the line graph).
const POINT_CHUNK: usize = 4096;

/// Runs `build` at every scale of `opts.scales` and concatenates the graphs.
fn per_scale(
    surface: &SampledSurface,
    curvature: &[Curvature],
    opts: &FeatureOptions,
    progress: &mut Progress,
    build: impl Fn(&Context, &mut Progress) -> Result<FeatureGraph>,
) -> Result<FeatureGraph> {
    opts.validate()?;
    ensure_arg(curvature.len() == surface.len(), || {
        format!(
            "{} curvature values given for {} samples",
            curvature.len(),
            surface.len()
        )
    })?;
    let index = crate::spatial::PointIndex::with_progress(
        &surface.positions,
        &mut progress.sub(0.0, 0.02),
    )?;
    let curvature_opts = CurvatureOptions::default();
    let noisy = noise_factor(surface, opts);
    let mut out = FeatureGraph::default();
    let count = opts.scales.len() as f64;
    for (k, &given) in opts.scales.iter().enumerate() {
        let mut p = progress.sub(k as f64 / count, (k + 1) as f64 / count);
        let multiplier = given * noisy;
        let scale = surface.scale * multiplier;
        let rescaled;
        let curvature = if multiplier == 1.0 {
            curvature
        } else {
            rescaled = curvature::estimate(
                &surface.positions,
                &surface.normals,
                scale,
                &curvature_opts,
                &mut p.sub(0.0, 0.5),
            )?;
            &rescaled
        };
        let ctx = Context {
            surface,
            curvature,
            scale,
            mls: MlsSurface {
                positions: &surface.positions,
                index: &index,
                scale,
                support: curvature_opts.support,
                min_neighbours: curvature_opts.min_neighbours,
            },
        };
        let lo = if multiplier == 1.0 { 0.0 } else { 0.5 };
        out.append(build(&ctx, &mut p.sub(lo, 1.0))?);
    }
    progress.report(1.0)?;
    Ok(out)
}

/// The factor on every multiplier of `scales` for `surface`'s measured noise (see
/// [`FeatureOptions::max_relative_noise`]).
fn noise_factor(surface: &SampledSurface, opts: &FeatureOptions) -> f64 {
    if surface.smoothed {
        (surface.noise / (opts.max_relative_noise * surface.scale)).clamp(1.0, opts.max_noise_scale)
    } else {
        1.0
    }
}

/// Computes `f` over `0..n` in parallel, in contiguous ranges of at most `chunk` items,
/// one output per range (so per-task workspaces, like a Dijkstra over a large graph, are
/// set up once per range). Reports progress between batches of ranges; the output is in
/// range order and independent of the thread count.
fn par_chunks<R, F>(n: usize, chunk: usize, progress: &mut Progress, f: F) -> Result<Vec<R>>
where
    R: Send,
    F: Fn(Range<usize>) -> R + Sync,
{
    const BATCH: usize = 16;
    let ranges: Vec<Range<usize>> = (0..n)
        .step_by(chunk)
        .map(|s| s..(s + chunk).min(n))
        .collect();
    let mut out = Vec::with_capacity(ranges.len());
    progress.report(0.0)?;
    for (b, batch) in ranges.chunks(BATCH).enumerate() {
        progress.install(|| out.par_extend(batch.par_iter().map(|r| f(r.clone()))));
        progress.report(((b + 1) * BATCH) as f64 / ranges.len() as f64)?;
    }
    progress.report(1.0)?;
    Ok(out)
}
