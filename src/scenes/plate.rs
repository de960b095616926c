//! The plate: a regular grid over a rectangle, embossed with placed motifs, optionally
//! warped in its plane, bent isometrically, and made noisy.
//!
//! Grid node `i = j·nx + k` (column `k` along x, row `j` along y) is vertex `i` of every
//! variant, so ground truth and landmarks refer to the same material points whether the
//! plate is flat, bent or warped. The mesh is one open sheet (a disc): every interior edge
//! has two triangles, the rectangle's border one.

use std::f64::consts::PI;

use nalgebra::{Point3, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use super::motif::{MotifIndex, Placement, V2};
use super::{GroundTruth, GroundTruthGroup, GroupKind, MotifPoint, Scene};

/// The ridge profile `exp(−(d/w)²)` is cut off (and the footprint ends) at `d = 3w`.
const RIDGE_SUPPORT: f64 = 3.0;
/// Point-cloud variants jitter each node in the plate plane by up to this many spacings
/// per axis (small enough that the grid triangles keep their orientation).
const POINT_JITTER: f64 = 0.2;

/// An isometric bend of the plate along x: the plate's mid-surface follows the unit-speed
/// curve whose tangent angle is `φ(s)` in the x-z plane.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Bend {
    /// No bend.
    Flat,
    /// S-shape over the plate length `length`: curvature `kappa · sin(2π s / length)`.
    S { kappa: f64, length: f64 },
    /// Constant curvature `kappa` for `from ≤ s ≤ to` (a cylindrical fold), flat elsewhere.
    Band { from: f64, to: f64, kappa: f64 },
    /// Constant curvature everywhere (a cylinder).
    Uniform { kappa: f64 },
}

impl Bend {
    /// Tangent angle φ(s).
    fn angle(self, s: f64) -> f64 {
        match self {
            Bend::Flat => 0.0,
            Bend::S { kappa, length } => {
                kappa * length / (2.0 * PI) * (1.0 - (2.0 * PI * s / length).cos())
            }
            Bend::Band { from, to, kappa } => kappa * (s.clamp(from, to) - from),
            Bend::Uniform { kappa } => kappa * s,
        }
    }
}

/// The bent curve tabulated by arc length: (x, z, φ) at `s0 + k·ds`.
struct BentCurve {
    s0: f64,
    ds: f64,
    table: Vec<[f64; 3]>,
}

impl BentCurve {
    /// Steps of the arc-length table: the trapezoid rule and the linear interpolation err
    /// by O(ds²) ≈ 10⁻⁸ model units, far below any grid spacing.
    const STEPS: usize = 1 << 15;

    fn new(bend: Bend, s0: f64, s1: f64) -> Self {
        let ds = (s1 - s0) / Self::STEPS as f64;
        let mut table = Vec::with_capacity(Self::STEPS + 1);
        let (mut x, mut z) = (s0, 0.0);
        let mut phi = bend.angle(s0);
        table.push([x, z, phi]);
        for k in 1..=Self::STEPS {
            let next = bend.angle(s0 + k as f64 * ds);
            x += 0.5 * (phi.cos() + next.cos()) * ds;
            z += 0.5 * (phi.sin() + next.sin()) * ds;
            phi = next;
            table.push([x, z, phi]);
        }
        BentCurve { s0, ds, table }
    }

    /// (x, z, φ) at arc length `s`, linearly interpolated.
    fn eval(&self, s: f64) -> [f64; 3] {
        let t = ((s - self.s0) / self.ds).clamp(0.0, Self::STEPS as f64);
        let k = (t.floor() as usize).min(Self::STEPS - 1);
        let f = t - k as f64;
        let (a, b) = (self.table[k], self.table[k + 1]);
        [0, 1, 2].map(|i| a[i] + (b[i] - a[i]) * f)
    }
}

/// Which part of a placed motif forms a ground-truth instance.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Part {
    /// The whole footprint of placement `.0`.
    Whole(usize),
    /// The footprint of placement `.0` with motif coordinate `u < 0` (`left == true`) or
    /// `u ≥ 0`; the right half is the mirror image of the left one.
    Half(usize, bool),
}

impl Part {
    fn placement(self) -> usize {
        match self {
            Part::Whole(p) | Part::Half(p, _) => p,
        }
    }

    /// Whether a footprint point of this part's placement with motif coordinates `uv`
    /// belongs to the part.
    fn contains(self, uv: V2) -> bool {
        match self {
            Part::Whole(_) => true,
            Part::Half(_, left) => (uv.x < 0.0) == left,
        }
    }

    /// The landmarks of this part in motif coordinates: all of them for a whole motif; for
    /// a half those with `u < 0`, mirrored to `u > 0` for the right half.
    fn landmarks(self, all: &[V2]) -> Vec<V2> {
        match self {
            Part::Whole(_) => all.to_vec(),
            Part::Half(_, left) => all
                .iter()
                .filter(|p| p.x < -1e-9)
                .map(|p| if left { *p } else { V2::new(-p.x, p.y) })
                .collect(),
        }
    }
}

/// A ground-truth group: its instances as parts of placed motifs.
#[derive(Debug, Clone)]
pub(crate) struct GroupSpec {
    pub name: &'static str,
    pub kind: GroupKind,
    pub parts: Vec<Part>,
}

/// Everything that defines a plate scene, independent of resolution and noise.
pub(crate) struct PlateSpec {
    /// Plate extent along x and y (model units).
    pub size: [f64; 2],
    /// Ridge height (model units), along the surface normal.
    pub ridge_height: f64,
    /// Ridge half-width `w` of the profile `exp(−(d/w)²)` (model units).
    pub ridge_width: f64,
    /// The motifs on the plate; footprints must not overlap.
    pub placements: Vec<Placement>,
    /// Ground-truth groups; the first one also defines [`Scene::motif_uv`].
    pub groups: Vec<GroupSpec>,
    /// Placements that are distractors.
    pub distractors: Vec<usize>,
    /// A smooth in-plane warp of the whole plate, applied after embossing.
    pub warp: Option<fn(V2) -> V2>,
    /// The isometric bend applied last.
    pub bend: Bend,
}

/// Variant switches of [`build`].
#[derive(Debug, Clone, Copy)]
pub(crate) struct Variant {
    pub noisy: bool,
    pub points: bool,
}

/// Noise σ along the normal, as a fraction of the bounding-box diagonal.
const NOISE_SIGMA: f64 = 0.001;
/// Fraction of outliers: displaced vertices (meshes) or extra points (point clouds).
const OUTLIER_FRACTION: f64 = 0.01;
/// Mesh outliers are displaced along the normal by ± U(10σ, 30σ).
const OUTLIER_DISPLACEMENT: [f64; 2] = [10.0, 30.0];

/// Per-node result of embossing: height and footprint membership.
#[derive(Clone, Copy)]
struct Node {
    height: f64,
    /// (placement, motif coordinates) when the node lies in a footprint.
    footprint: Option<(usize, V2)>,
}

/// The recommended analysis scale ([`Scene::scale`]) as a multiple of the ridge half-width.
const SCALE_PER_RIDGE_WIDTH: f64 = 2.0 / 3.0;

/// Builds the scene with about `vertices` grid nodes.
pub(crate) fn build(
    name: &str,
    spec: &PlateSpec,
    vertices: usize,
    seed: u64,
    variant: Variant,
) -> Scene {
    let [lx, ly] = spec.size;
    let nx = ((vertices as f64 * lx / ly).sqrt().round() as usize).max(2);
    let ny = ((vertices as f64 / nx as f64).round() as usize).max(2);
    let spacing = lx / (nx - 1) as f64;
    let plane = grid_nodes(spec.size, [nx, ny], variant.points.then_some(seed));

    let index: Vec<MotifIndex> = spec
        .placements
        .iter()
        .map(|p| MotifIndex::new(&p.motif, RIDGE_SUPPORT * spec.ridge_width))
        .collect();
    let nodes: Vec<Node> = plane.par_iter().map(|&p| emboss(spec, &index, p)).collect();

    let triangles = grid_triangles(nx, ny);
    let mut positions = deform(spec, &plane, &nodes);
    let mut normals = vertex_normals(&positions, &triangles);
    if variant.noisy {
        add_noise(&mut positions, &normals, seed);
        normals = vertex_normals(&positions, &triangles);
    }
    if variant.points && variant.noisy {
        add_outlier_points(&mut positions, &mut normals, seed);
    }
    let mut truth = annotate(spec, &nodes);
    truth.motif_uv.resize(positions.len(), None);

    Scene {
        name: name.to_string(),
        positions,
        normals,
        triangles: if variant.points {
            Vec::new()
        } else {
            triangles
        },
        spacing,
        scale: SCALE_PER_RIDGE_WIDTH * spec.ridge_width,
        ground_truth: truth.ground_truth,
        landmarks: truth.landmarks,
        motif_uv: truth.motif_uv,
    }
}

/// Plate coordinates of the `dims[0] × dims[1]` grid nodes over `size`, row-major; with a
/// seed, each node is jittered by up to [`POINT_JITTER`] spacings per axis (clamped to the
/// plate).
fn grid_nodes(size: [f64; 2], dims: [usize; 2], jitter_seed: Option<u64>) -> Vec<V2> {
    let [nx, ny] = dims;
    let h = V2::new(size[0] / (nx - 1) as f64, size[1] / (ny - 1) as f64);
    let mut plane: Vec<V2> = (0..nx * ny)
        .map(|i| V2::new((i % nx) as f64 * h.x, (i / nx) as f64 * h.y))
        .collect();
    if let Some(seed) = jitter_seed {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x6a17);
        let max = V2::from(size);
        for p in &mut plane {
            let j = V2::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0));
            *p = (*p + j.component_mul(&h) * POINT_JITTER)
                .inf(&max)
                .sup(&V2::zeros());
        }
    }
    plane
}

/// What a scene knows about its vertices: see the [`Scene`] fields of the same names.
struct Annotations {
    ground_truth: GroundTruth,
    landmarks: Vec<Vec<Vec<u32>>>,
    motif_uv: Vec<Option<MotifPoint>>,
}

/// Ground truth, landmarks and dense motif coordinates from the nodes' footprints.
fn annotate(spec: &PlateSpec, nodes: &[Node]) -> Annotations {
    let mut by_placement: Vec<Vec<u32>> = vec![Vec::new(); spec.placements.len()];
    for (i, node) in nodes.iter().enumerate() {
        if let Some((p, _)) = node.footprint {
            by_placement[p].push(i as u32);
        }
    }
    let uv = |i: u32| {
        nodes[i as usize]
            .footprint
            .map_or(V2::zeros(), |(_, uv)| uv)
    };
    let vertices = |part: Part| -> Vec<u32> {
        by_placement[part.placement()]
            .iter()
            .copied()
            .filter(|&i| part.contains(uv(i)))
            .collect()
    };
    let groups: Vec<GroundTruthGroup> = spec
        .groups
        .iter()
        .map(|g| GroundTruthGroup {
            name: g.name.to_string(),
            kind: g.kind,
            instances: g.parts.iter().map(|&part| vertices(part)).collect(),
        })
        .collect();
    let distractors = spec
        .distractors
        .iter()
        .map(|&p| vertices(Part::Whole(p)))
        .collect();

    let landmarks =
        spec.groups
            .iter()
            .zip(&groups)
            .map(|(g, gt)| {
                g.parts
                    .iter()
                    .zip(&gt.instances)
                    .map(|(&part, verts)| {
                        let motif = &spec.placements[part.placement()].motif;
                        part.landmarks(&motif.landmarks)
                            .iter()
                            .filter_map(|&m| {
                                verts.iter().copied().min_by(|&a, &b| {
                                    (uv(a) - m).norm().total_cmp(&(uv(b) - m).norm())
                                })
                            })
                            .collect()
                    })
                    .collect()
            })
            .collect();

    let mut motif_uv = vec![None; nodes.len()];
    if let Some(group) = groups.first() {
        for (k, verts) in group.instances.iter().enumerate() {
            for &i in verts {
                let m = uv(i);
                motif_uv[i as usize] = Some(MotifPoint {
                    group: 0,
                    instance: k as u32,
                    uv: [m.x, m.y],
                });
            }
        }
    }
    Annotations {
        ground_truth: GroundTruth {
            groups,
            distractors,
        },
        landmarks,
        motif_uv,
    }
}

/// Ridge height and footprint membership of the plate point `p`; `index[k]` indexes the
/// motif of placement `k` with cutoff 3w.
fn emboss(spec: &PlateSpec, index: &[MotifIndex], p: V2) -> Node {
    let w = spec.ridge_width;
    let mut node = Node {
        height: 0.0,
        footprint: None,
    };
    for (k, (placement, index)) in spec.placements.iter().zip(index).enumerate() {
        let Some(uv) = placement.to_motif(p) else {
            continue;
        };
        let motif = &placement.motif;
        let d = index.crease_distance(motif, uv);
        if let Some(d) = d {
            node.height = node
                .height
                .max(spec.ridge_height * (-(d / w) * (d / w)).exp());
        }
        if node.footprint.is_none() && (d.is_some() || index.inside(motif, uv)) {
            node.footprint = Some((k, uv));
        }
    }
    node
}

/// Positions of the embossed nodes: each plate point goes through the in-plane warp and
/// the bend, then moves by its ridge height along the bent plate's normal.
fn deform(spec: &PlateSpec, plane: &[V2], nodes: &[Node]) -> Vec<Point3<f64>> {
    let warped: Vec<V2> = match spec.warp {
        Some(f) => plane.par_iter().map(|&p| f(p)).collect(),
        None => plane.to_vec(),
    };
    let plane = &warped;
    let bend = spec.bend;
    let curve = match bend {
        Bend::Flat => None,
        _ => {
            let (lo, hi) = plane
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
                    (lo.min(p.x), hi.max(p.x))
                });
            Some(BentCurve::new(bend, lo, hi))
        }
    };
    plane
        .par_iter()
        .zip(nodes)
        .map(|(p, node)| match &curve {
            None => Point3::new(p.x, p.y, node.height),
            Some(c) => {
                let [x, z, phi] = c.eval(p.x);
                let (s, co) = phi.sin_cos();
                Point3::new(x - s * node.height, p.y, z + co * node.height)
            }
        })
        .collect()
}

/// Two counter-clockwise (seen from +z) triangles per grid cell, diagonals alternating in a
/// checkerboard so the triangulation has no preferred diagonal direction.
fn grid_triangles(nx: usize, ny: usize) -> Vec<[u32; 3]> {
    let mut tris = Vec::with_capacity(2 * (nx - 1) * (ny - 1));
    for j in 0..ny - 1 {
        for k in 0..nx - 1 {
            let a = (j * nx + k) as u32;
            let (b, c, d) = (a + 1, a + 1 + nx as u32, a + nx as u32);
            if (j + k) % 2 == 0 {
                tris.extend([[a, b, c], [a, c, d]]);
            } else {
                tris.extend([[a, b, d], [b, c, d]]);
            }
        }
    }
    tris
}

/// Area-weighted vertex normals of a triangle mesh.
fn vertex_normals(positions: &[Point3<f64>], triangles: &[[u32; 3]]) -> Vec<Vector3<f64>> {
    let mut sum = vec![Vector3::zeros(); positions.len()];
    for t in triangles {
        let [a, b, c] = t.map(|i| positions[i as usize]);
        let n = (b - a).cross(&(c - a));
        for &i in t {
            sum[i as usize] += n;
        }
    }
    sum.into_iter()
        .map(|n| n.try_normalize(0.0).unwrap_or_else(Vector3::z))
        .collect()
}

/// Corners of the axis-aligned bounding box.
fn bbox(positions: &[Point3<f64>]) -> (Vector3<f64>, Vector3<f64>) {
    positions.iter().fold(
        (
            Vector3::repeat(f64::INFINITY),
            Vector3::repeat(f64::NEG_INFINITY),
        ),
        |(lo, hi), p| (lo.inf(&p.coords), hi.sup(&p.coords)),
    )
}

/// A standard normal deviate (Box–Muller).
fn gaussian(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = 1.0 - rng.random::<f64>();
    let u2: f64 = rng.random();
    (-2.0 * u1.ln()).sqrt() * (2.0 * PI * u2).cos()
}

/// Gaussian displacement along the normal (σ = [`NOISE_SIGMA`] × bbox diagonal); in meshes
/// a fraction [`OUTLIER_FRACTION`] of the vertices is displaced much further.
fn add_noise(positions: &mut [Point3<f64>], normals: &[Vector3<f64>], seed: u64) {
    let (lo, hi) = bbox(positions);
    let sigma = NOISE_SIGMA * (hi - lo).norm();
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x9015e);
    for (p, n) in positions.iter_mut().zip(normals) {
        let mut d = sigma * gaussian(&mut rng);
        if rng.random::<f64>() < OUTLIER_FRACTION {
            let [lo, hi] = OUTLIER_DISPLACEMENT;
            let sign = if rng.random::<bool>() { 1.0 } else { -1.0 };
            d = sign * sigma * rng.random_range(lo..hi);
        }
        *p += n * d;
    }
}

/// Appends [`OUTLIER_FRACTION`] × n points uniformly in the bounding box (grown by 5%), with
/// random unit normals.
fn add_outlier_points(
    positions: &mut Vec<Point3<f64>>,
    normals: &mut Vec<Vector3<f64>>,
    seed: u64,
) {
    let (lo, hi) = bbox(positions);
    let grow = (hi - lo) * 0.05;
    let (lo, hi) = (lo - grow, hi + grow);
    let count = (OUTLIER_FRACTION * positions.len() as f64).round() as usize;
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x0071);
    for _ in 0..count {
        let p = Vector3::from_fn(|i, _| rng.random_range(lo[i]..hi[i]));
        positions.push(Point3::from(p));
        let n = loop {
            let v = Vector3::from_fn(|_, _| gaussian(&mut rng));
            if let Some(n) = v.try_normalize(1e-9) {
                break n;
            }
        };
        normals.push(n);
    }
}
