//! Graph-matching tests on synthetic feature graphs: a planted motif repeated on a flat
//! plate (one copy mirrored, one stretched non-isometrically), with annotation noise,
//! topological noise and random clutter.

#[path = "common/surface_shapes.rs"]
mod surface_shapes;

use std::sync::Arc;

use gisd::features::{FeatureEdge, FeatureGraph, FeatureVertex, VertexKind};
use gisd::matching::{self, DiscreteSymmetries, InstanceSet, MatchingOptions};
use gisd::params::{Params, Preset};
use gisd::progress::Progress;
use gisd::spatial::PointIndex;
use gisd::surface::{self, SampledSurface, SamplingOptions, SurfaceInput};
use nalgebra::{Matrix2, Point3, Vector2, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// ε of the test plate, model units.
const EPS: f64 = 0.02;

/// The motif: vertex positions (model units, local frame) and edges; edge 8 (5 → 6) is an
/// arc bending right, the others are straight. Degrees: vertex 1 has 4, 0 and 2–6 have 3,
/// 7–10 are dead ends.
const MOTIF_VERTICES: [[f64; 2]; 11] = [
    [0.0, 0.0],
    [0.15, 0.0],
    [0.30, 0.06],
    [0.255, 0.21],
    [0.09, 0.18],
    [0.42, -0.045],
    [0.45, 0.18],
    [0.18, -0.15],
    [0.54, -0.12],
    [0.57, 0.27],
    [-0.105, -0.09],
];
const MOTIF_EDGES: [(usize, usize); 13] = [
    (0, 1),
    (1, 2),
    (2, 3),
    (3, 4),
    (4, 1),
    (0, 4),
    (2, 5),
    (3, 6),
    (5, 6),
    (1, 7),
    (5, 8),
    (6, 9),
    (0, 10),
];
/// Index of the arc in `MOTIF_EDGES`, and its sagitta (model units).
const ARC: usize = 8;
const SAGITTA: f64 = 0.04;

/// The motif-vertex label of the spur's two vertices (no motif vertex).
const SPUR: usize = usize::MAX;

/// Builds a feature graph on a flat plate: vertices at given positions (normal +z), edges
/// given as polylines, annotated like the feature stage does (length, signed mean geodesic
/// curvature, end tangents).
struct Builder {
    graph: FeatureGraph,
    index: PointIndex,
    /// Which copy (or `None` for clutter) and which motif vertex (or [`SPUR`]) each graph
    /// vertex is.
    label: Vec<Option<(usize, usize)>>,
    rng: ChaCha8Rng,
    /// Annotation noise on (relative length, tangent angle in radians, curvature in 1/ε).
    noise: (f64, f64, f64),
}

impl Builder {
    fn vertex(&mut self, p: Vector2<f64>, label: Option<(usize, usize)>) -> u32 {
        let position = Point3::new(p.x, p.y, 0.0);
        self.graph.vertices.push(FeatureVertex {
            position,
            sample: self.index.nearest(&position).unwrap().index,
            kind: VertexKind::Crossing,
            sign: 0,
            normal: Vector3::z(),
            scale: EPS,
        });
        self.label.push(label);
        self.graph.vertices.len() as u32 - 1
    }

    /// An edge along `points` (from `from` to `to`), annotated from the polyline plus noise.
    fn edge(&mut self, from: u32, to: u32, points: &[Vector2<f64>]) {
        let seg: Vec<Vector2<f64>> = points.windows(2).map(|w| w[1] - w[0]).collect();
        let length: f64 = seg.iter().map(|s| s.norm()).sum();
        let turning: f64 = seg
            .windows(2)
            .map(|w| (w[0].x * w[1].y - w[0].y * w[1].x).atan2(w[0].dot(&w[1])))
            .sum();
        let (rel, ang, curv) = self.noise;
        let mut gauss = |s: f64| s * normal(&mut self.rng);
        let rotate = |v: Vector2<f64>, a: f64| {
            let v = Matrix2::new(a.cos(), -a.sin(), a.sin(), a.cos()) * v.normalize();
            Vector3::new(v.x, v.y, 0.0)
        };
        let t0 = rotate(seg[0], gauss(ang));
        let t1 = rotate(-seg[seg.len() - 1], gauss(ang));
        let p3 = |p: &Vector2<f64>| Point3::new(p.x, p.y, 0.0);
        self.graph.edges.push(FeatureEdge {
            from,
            to,
            length: length * (1.0 + gauss(rel)),
            curvature: turning / length + gauss(curv) / EPS,
            tangents: [t0, t1],
            path: Vec::new(),
            polyline: points.iter().map(p3).collect(),
            normals: vec![Vector3::z(); points.len()],
        });
    }

    /// Places a copy of the motif by the linear map `a` and offset `at`; `split` replaces
    /// vertex 1 by two vertices 1.5ε apart joined by an edge, `spur` splits edge 7 (3 → 6)
    /// at its middle and adds a 3ε dead end there.
    fn copy(&mut self, copy: usize, a: Matrix2<f64>, at: Vector2<f64>, split: bool, spur: bool) {
        let place = |p: Vector2<f64>| a * p + at;
        let ids: Vec<u32> = MOTIF_VERTICES
            .iter()
            .enumerate()
            .map(|(k, p)| self.vertex(place(Vector2::new(p[0], p[1])), Some((copy, k))))
            .collect();
        // With `split`, edges 0 (0-1) and 4 (4-1) keep vertex 1, edges 1 (1-2) and 9 (1-7)
        // go to its twin.
        let twin = if split {
            let p = place(Vector2::new(MOTIF_VERTICES[1][0], MOTIF_VERTICES[1][1]));
            let offset = Vector2::new(0.75 * EPS, -0.75 * EPS);
            self.graph.vertices[ids[1] as usize].position =
                Point3::new(p.x - offset.x, p.y - offset.y, 0.0);
            let t = self.vertex(p + offset, Some((copy, 1)));
            self.edge(ids[1], t, &[p - offset, p + offset]);
            Some(t)
        } else {
            None
        };
        for (k, &(i, j)) in MOTIF_EDGES.iter().enumerate() {
            let (pi, pj) = (MOTIF_VERTICES[i], MOTIF_VERTICES[j]);
            let (pi, pj) = (Vector2::new(pi[0], pi[1]), Vector2::new(pj[0], pj[1]));
            let points: Vec<Vector2<f64>> = (0..=16)
                .map(|s| {
                    let t = s as f64 / 16.0;
                    let mut p = pi + (pj - pi) * t;
                    if k == ARC {
                        // Bulge to the left of the chord: the arc turns right (clockwise).
                        let d = (pj - pi).normalize();
                        p += Vector2::new(-d.y, d.x) * (SAGITTA * 4.0 * t * (1.0 - t));
                    }
                    place(p)
                })
                .collect();
            let mut from = ids[i];
            if let (Some(t), 1 | 9) = (twin, k) {
                from = t;
            }
            if spur && k == 7 {
                let mid = self.vertex(points[8], Some((copy, SPUR)));
                self.edge(from, mid, &points[..=8]);
                self.edge(mid, ids[j], &points[8..]);
                let d = (points[9] - points[7]).normalize();
                let end = self.vertex(
                    points[8] + Vector2::new(d.y, -d.x) * 3.0 * EPS,
                    Some((copy, SPUR)),
                );
                let tip = self.graph.vertices[end as usize].position;
                self.edge(mid, end, &[points[8], Vector2::new(tip.x, tip.y)]);
            } else {
                self.edge(from, ids[j], &points);
            }
        }
    }

    /// `n` clutter vertices uniformly in the box `lo`–`hi`, each joined to its nearest
    /// already placed clutter vertex (straight edges), plus a few chords.
    fn clutter(&mut self, n: usize, lo: Vector2<f64>, hi: Vector2<f64>) {
        let mut placed: Vec<(u32, Vector2<f64>)> = Vec::new();
        for k in 0..n {
            let p = Vector2::new(
                self.rng.random_range(lo.x..hi.x),
                self.rng.random_range(lo.y..hi.y),
            );
            let v = self.vertex(p, None);
            if let Some(&(w, q)) = placed
                .iter()
                .min_by(|a, b| (a.1 - p).norm().total_cmp(&(b.1 - p).norm()))
            {
                self.edge(w, v, &[q, p]);
            }
            if k % 3 == 2 {
                let (w, q) = placed[self.rng.random_range(0..placed.len())];
                self.edge(v, w, &[p, q]);
            }
            placed.push((v, p));
        }
    }
}

/// A standard normal variate (Box–Muller).
fn normal(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = 1.0 - rng.random::<f64>();
    let u2: f64 = rng.random();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// The flat 3 × 3 plate, sampled at ε.
fn plate() -> SampledSurface {
    let m = surface_shapes::grid(3.0, 300);
    let input = SurfaceInput::from_mesh(m.positions, m.triangles).unwrap();
    surface::sample(
        &input,
        EPS,
        1,
        &SamplingOptions::default(),
        &mut Progress::none(),
    )
    .unwrap()
}

fn rotation(degrees: f64) -> Matrix2<f64> {
    let a = degrees.to_radians();
    Matrix2::new(a.cos(), -a.sin(), a.sin(), a.cos())
}

/// Copies: 0 plain, 1 rotated and mirrored with a split vertex, 2 rotated with a spur on an
/// edge; with `stretched`, copy 3 scaled by 1.5 × 0.7 (not isometric). Clutter beside them.
fn scene(surface: &SampledSurface, stretched: bool, seed: u64) -> Builder {
    let mut b = Builder {
        graph: FeatureGraph::default(),
        index: PointIndex::new(&surface.positions),
        label: Vec::new(),
        rng: ChaCha8Rng::seed_from_u64(seed),
        noise: (0.01, 2f64.to_radians(), 0.002),
    };
    let mirror = Matrix2::new(-1.0, 0.0, 0.0, 1.0);
    b.copy(0, rotation(10.0), Vector2::new(0.3, 0.4), false, false);
    b.copy(
        1,
        rotation(100.0) * mirror,
        Vector2::new(1.6, 0.3),
        true,
        false,
    );
    b.copy(2, rotation(-35.0), Vector2::new(0.4, 1.6), false, true);
    if stretched {
        let stretch = Matrix2::new(1.5, 0.0, 0.0, 0.7);
        b.copy(
            3,
            rotation(60.0) * stretch,
            Vector2::new(1.7, 1.5),
            false,
            false,
        );
    }
    b.clutter(25, Vector2::new(2.2, 0.2), Vector2::new(2.9, 2.8));
    b
}

/// Whether copy `k` is mirrored.
fn mirrored_copy(k: usize) -> bool {
    k == 1
}

/// The copy all of whose labelled vertices an instance's vertices lie in, if one.
fn copy_of(b: &Builder, vertices: &[(u32, u32)]) -> Option<usize> {
    let copies: Vec<Option<usize>> = vertices
        .iter()
        .map(|&(_, v)| b.label[v as usize].map(|(c, _)| c))
        .collect();
    let first = copies.first().copied().flatten()?;
    copies.iter().all(|&c| c == Some(first)).then_some(first)
}

/// The set containing an instance in copy 0 (the motif's set).
fn motif_set<'a>(b: &Builder, found: &'a DiscreteSymmetries) -> &'a InstanceSet {
    found
        .sets
        .iter()
        .find(|s| {
            s.instances
                .iter()
                .any(|i| copy_of(b, &i.vertices) == Some(0))
        })
        .expect("no set covers copy 0")
}

/// The isometric preset with σ_geodesic 2ε and σ_angle 15°: the test motif's edges are about
/// 7ε long, half the relief scenes' (for which the preset's σ are chosen), so lengths in ε
/// need tighter tolerances for the same strictness.
fn strict() -> MatchingOptions {
    MatchingOptions {
        sigma_geodesic: 2.0,
        sigma_angle_degrees: 15.0,
        ..Params::preset(Preset::Isometric).matching
    }
}

fn detect(b: &Builder, surface: &SampledSurface, opts: &MatchingOptions) -> DiscreteSymmetries {
    matching::detect(&b.graph, surface, opts, 3, &mut Progress::none()).unwrap()
}

/// Instances with at least this many of the motif's 11 vertices count as copies of it: the
/// noisy copies may lose a few vertices next to the split vertex or the spur (k_min is 4,
/// so smaller partial matches exist too).
const MIN_COPY_VERTICES: usize = 6;

/// Checks that the instances of `set` with at least [`MIN_COPY_VERTICES`] vertices lie one
/// in each copy of `copies`, with mirrored bits relative to the start instance's copy, and
/// that their vertex correspondences are right; with `strict` all of them, no instance
/// outside the copies and one per copy, otherwise 80% (without lengths, the generalized criteria cannot tell
/// the spur's junction from the vertex the spurred edge leads to, and random straight
/// clutter matches parts of the motif's topology).
fn check_set(b: &Builder, set: &InstanceSet, copies: &[usize], strict: bool) {
    let found: Vec<Option<usize>> = set
        .instances
        .iter()
        .map(|i| copy_of(b, &i.vertices))
        .collect();
    if strict {
        assert!(
            found.iter().all(Option::is_some),
            "instances lie in {found:?}"
        );
    }
    let mut large: Vec<usize> = set
        .instances
        .iter()
        .zip(&found)
        .filter(|(i, _)| i.vertices.len() >= MIN_COPY_VERTICES)
        .filter_map(|(_, &c)| c)
        .collect();
    large.sort_unstable();
    if !strict {
        // The weak criteria also map parts of a copy onto itself (a self-symmetry).
        large.dedup();
    }
    assert_eq!(large, copies, "instances lie in copies {found:?}");
    let start = found[0].unwrap();
    let (mut right, mut total) = (0usize, 0usize);
    for (k, (inst, copy)) in set.instances.iter().zip(&found).enumerate() {
        let Some(copy) = *copy else { continue };
        // A self-symmetry (an instance in the start instance's own copy) maps motif vertices
        // onto others by design.
        if inst.vertices.len() < MIN_COPY_VERTICES || (k > 0 && copy == start) {
            continue;
        }
        assert_eq!(
            inst.mirrored,
            mirrored_copy(copy) != mirrored_copy(start),
            "copy {copy} (start in copy {start})"
        );
        // Every correspondence maps a motif vertex to the same motif vertex (the split
        // twin carries its original's label).
        for &(a, v) in &inst.vertices {
            let (la, lv) = (b.label[a as usize], b.label[v as usize]);
            right += usize::from(la.map(|l| l.1) == lv.map(|l| l.1));
            total += 1;
        }
    }
    let needed = if strict {
        total
    } else {
        (total * 4).div_ceil(5)
    };
    assert!(right >= needed, "{right} of {total} correspondences right");
}

#[test]
fn planted_copies_are_found_with_the_mirrored_bit() {
    let surface = plate();
    for seed in [1, 2, 3] {
        let b = scene(&surface, false, seed);
        let found = detect(&b, &surface, &strict());
        // Clutter never joins the motif's set (checked there).
        check_set(&b, motif_set(&b, &found), &[0, 1, 2], true);
    }
}

#[test]
fn strict_sigma_rejects_a_stretched_copy_the_generalized_preset_accepts_it() {
    let surface = plate();
    let b = scene(&surface, true, 4);
    let strict = detect(&b, &surface, &strict());
    check_set(&b, motif_set(&b, &strict), &[0, 1, 2], true);
    let general = detect(&b, &surface, &Params::preset(Preset::Generalized).matching);
    check_set(&b, motif_set(&b, &general), &[0, 1, 2, 3], false);
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    let surface = plate();
    let b = scene(&surface, true, 5);
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let mut p = Progress::new(None, gisd::Stage::Matching, Some(Arc::new(pool)));
        matching::detect(&b.graph, &surface, &strict(), 9, &mut p).unwrap()
    };
    assert_eq!(run(1), run(2));
}

#[test]
fn anchored_copy_is_matched_onto_the_others_never_onto_itself() {
    let surface = plate();
    let b = scene(&surface, false, 1);
    let in_copy_0 = |v: u32| matches!(b.label[v as usize], Some((0, _)));
    let anchors: Vec<bool> = (b.graph.edges.iter())
        .map(|e| in_copy_0(e.from) && in_copy_0(e.to))
        .collect();
    assert!(anchors.iter().filter(|&&a| a).count() >= 10);
    let found = matching::detect_anchored(
        &b.graph,
        &surface,
        &anchors,
        &strict(),
        3,
        &mut Progress::none(),
    )
    .unwrap();
    // Only start instances take anchor edges: copy 0's self-symmetries are not matched.
    for set in &found.sets {
        for inst in &set.instances[1..] {
            assert!(
                inst.edges.iter().all(|e| !anchors[e.edge as usize]),
                "an instance maps onto anchor edges"
            );
        }
    }
    // The anchored copy is still the start of the motif's set, matched onto both others.
    let set = motif_set(&b, &found);
    assert_eq!(copy_of(&b, &set.instances[0].vertices), Some(0));
    check_set(&b, set, &[0, 1, 2], true);
    let short = &anchors[1..];
    let err = matching::detect_anchored(
        &b.graph,
        &surface,
        short,
        &strict(),
        3,
        &mut Progress::none(),
    );
    assert!(matches!(err, Err(gisd::Error::InvalidArgument(_))));
}

#[test]
fn bad_input_is_rejected_and_cancellation_honoured() {
    let surface = plate();
    let b = scene(&surface, false, 6);
    let mut p = Progress::none();
    for opts in [
        MatchingOptions {
            sigma_length: f64::NAN,
            ..MatchingOptions::default()
        },
        MatchingOptions {
            k_min: 1,
            ..MatchingOptions::default()
        },
        MatchingOptions {
            min_edge_score: 1.5,
            ..MatchingOptions::default()
        },
        MatchingOptions {
            trials: 0,
            ..MatchingOptions::default()
        },
        MatchingOptions {
            min_relative_size: -0.1,
            ..MatchingOptions::default()
        },
    ] {
        let err = matching::detect(&b.graph, &surface, &opts, 0, &mut p);
        assert!(
            matches!(err, Err(gisd::Error::InvalidArgument(_))),
            "{opts:?}"
        );
    }
    let opts = MatchingOptions::default();
    let mut bad = b.graph.clone();
    bad.edges[0].to = bad.vertices.len() as u32;
    let err = matching::detect(&bad, &surface, &opts, 0, &mut p);
    assert!(matches!(err, Err(gisd::Error::InvalidArgument(_))));
    let mut bad = b.graph.clone();
    bad.edges[1].curvature = f64::INFINITY;
    let err = matching::detect(&bad, &surface, &opts, 0, &mut p);
    assert!(matches!(err, Err(gisd::Error::InvalidArgument(_))));
    // An empty graph has no symmetries.
    let empty = matching::detect(&FeatureGraph::default(), &surface, &opts, 0, &mut p).unwrap();
    assert!(empty.sets.is_empty());
    let mut cancel = |_: gisd::Stage, f: f64| f < 0.5;
    let mut p = Progress::new(Some(&mut cancel), gisd::Stage::Matching, None);
    let err = matching::detect(&b.graph, &surface, &opts, 0, &mut p);
    assert_eq!(err, Err(gisd::Error::Cancelled));
}
