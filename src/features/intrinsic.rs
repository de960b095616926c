//! The intrinsic feature graph (paper §4.2): Gaussian-curvature peaks joined to their
//! nearest peaks by geodesic paths over the topology graph.
//!
//! **Peaks from integrated curvature.** A peak is decided by the total Gaussian curvature of
//! the disc of radius [`DISC_RADIUS`]·ε around a sample (the samples within that Euclidean
//! distance, a geodesic disc up to the chord/arc difference), not by the pointwise K of the
//! curvature stage. The total is the signed area of the Gauss image of the disc's rim
//! (Gauss–Bonnet): the rim samples (a band [`RING_WIDTH`]·ε wide about the disc's radius)
//! are ordered by angle in the centre's tangent plane and the solid angles of the spherical
//! triangles (centre normal, rim normal k, rim normal k+1) are summed. Only first-order information
//! (the fitted normals) enters, so a rounded edge, whose rim normals go out along one great
//! circle and back, carries ~0 however badly a quadric fits its cross-section, while a
//! rounded box corner carries π/2. Measured on the rounded box (a = 1, r = 0.06, ε = 0.05,
//! two sampling seeds): the pointwise square-window K exceeds the threshold on 62% of the
//! edge samples (median |K|·ε² = 0.014) and gives 70–77 peaks; the disc totals give exactly
//! the 8 corners (also with disc radii 1.5, 2.5 and 3 ε, measured with the rim band just
//! inside the radius). (A quadric with extra u³…u⁶ terms along the first
//! principal direction cut the phantom K on the edges 3–7×, but not below the threshold,
//! biased K on a torus by 30% and is singular on regular grids, so the curvature stage keeps
//! its quadric.) The strength compared with `gaussian_threshold` is the disc's mean
//! |K|·ε² = |total| / (π·DISC_RADIUS²); its sign is the peak's sign. A disc whose rim has
//! an angular gap over [`MAX_RIM_GAP`] (at a surface border, or too few samples) carries 0.
//! The disc must be a disc: on a tube of radius below ~0.7·DISC_RADIUS·ε the ball's rim
//! wraps more than a quarter turn around it and folds in the tangent plane (measured: a
//! tube of radius 1.2ε gives 2 spurious peaks, 1.5ε none).
//!
//! **Edge lengths.** An edge's path is the Dijkstra path over the topology graph; its length
//! is that of the path straightened on the MLS surface ([`straighten`]), since the graph's
//! zig-zag makes Dijkstra lengths a few percent too long, by an amount that differs between
//! samplings (and so between instances of an isometric symmetry). The polyline stays the
//! samples of the path.

use super::annotate::Line;
use super::{annotate, par_chunks, Context, FeatureEdge, FeatureGraph, FeatureOptions};
use super::{FeatureVertex, VertexKind};
use crate::curvature::MlsSurface;
use crate::error::Result;
use crate::progress::Progress;
use crate::spatial::{Neighbour, PointIndex};
use crate::surface::Dijkstra;
use nalgebra::{Point3, Vector3};

/// Radius of the disc whose total Gaussian curvature decides a peak, in ε: it must hold a
/// whole rounded corner (on the rounded box of the tests, 1.2 ε of arc) and stay small
/// against the spacing of real features. On the relief scenes 2 found peaks that move least
/// under the isometric bend (of 1, 1.5 and 2).
const DISC_RADIUS: f64 = 2.0;
/// Width of the disc's rim, the samples within `RING_WIDTH`/2 of distance `DISC_RADIUS` from
/// the centre, in ε (about one sample spacing; some 14 rim samples at the default sampling).
/// Centred on the radius, so the rim polygon encloses about the disc of that radius.
const RING_WIDTH: f64 = 0.5;
/// Largest angular gap between consecutive rim samples of a closed rim, radians.
const MAX_RIM_GAP: f64 = std::f64::consts::FRAC_PI_2;
/// Samples per parallel task of the disc totals.
const SAMPLE_CHUNK: usize = 4096;
/// Rounds of [`straighten`] for an edge's length. Measured on the relief scenes' edges
/// (10–60 ε): 4 rounds shorten the Dijkstra lengths by 1.5% on average and the bent
/// scene's lengths then agree with the flat one's within 0.5% on average; 16 rounds
/// change neither by more than 0.2%, for 1.5 times the edge time.
const STRAIGHTEN_ITERATIONS: usize = 4;
/// Peaks per parallel task, at least (each task sets up one Dijkstra over the whole
/// surface, three arrays of the sample count).
const PEAK_CHUNK: usize = 16;
/// At most this many parallel tasks: with more peaks the chunks grow, so the Dijkstra
/// set-ups cost at most this many passes over the samples, not #peaks/16 of them (at 1.79M
/// samples and 2082 peaks the set-ups were 3% of the stage and grew as samples × peaks).
const MAX_PEAK_TASKS: usize = 64;
/// The geodesic search around a peak reaches this multiple of the Euclidean distance to its
/// k-th nearest peak (geodesics are longer than chords; on a plate bent by 90° the ratio
/// is about 1.1).
const SEARCH_FACTOR: f64 = 2.0;

/// The intrinsic graph at the scale of `ctx`.
pub(super) fn graph(
    ctx: &Context,
    opts: &FeatureOptions,
    progress: &mut Progress,
) -> Result<FeatureGraph> {
    let surface = ctx.surface;
    let totals: Vec<f64> = par_chunks(
        surface.len(),
        SAMPLE_CHUNK,
        &mut progress.sub(0.0, 0.1),
        |range| {
            let mut rim = Rim::default();
            range.map(|i| rim.total(ctx, i)).collect::<Vec<f64>>()
        },
    )?
    .into_iter()
    .flatten()
    .collect();
    let disc_area = std::f64::consts::PI * DISC_RADIUS * DISC_RADIUS;
    let strength = |i: usize| totals[i].abs() / disc_area;
    let candidates: Vec<u32> = (0..surface.len())
        .filter(|&i| strength(i) > opts.gaussian_threshold)
        .map(|i| i as u32)
        .collect();
    // Non-maximum suppression: the strongest candidate within the radius (ties: lower
    // sample index) survives.
    let radius = opts.peak_separation * ctx.scale;
    let keep = par_chunks(
        candidates.len(),
        4096,
        &mut progress.sub(0.1, 0.2),
        |range| {
            let mut buffer = Vec::new();
            range
                .map(|c| {
                    let i = candidates[c] as usize;
                    ctx.mls
                        .index
                        .within_into(&surface.positions[i], radius, &mut buffer);
                    buffer.iter().all(|nb| {
                        let j = nb.index as usize;
                        j == i
                            || (strength(j), std::cmp::Reverse(j))
                                < (strength(i), std::cmp::Reverse(i))
                    })
                })
                .collect::<Vec<bool>>()
        },
    )?;
    let peaks: Vec<u32> = candidates
        .iter()
        .zip(keep.into_iter().flatten())
        .filter_map(|(&i, k)| k.then_some(i))
        .collect();
    let vertices: Vec<FeatureVertex> = peaks
        .iter()
        .map(|&s| {
            let c = &ctx.curvature[s as usize];
            FeatureVertex {
                position: surface.positions[s as usize],
                sample: s,
                kind: VertexKind::Peak,
                sign: if totals[s as usize] > 0.0 { 1 } else { -1 },
                normal: c.normal,
                scale: ctx.scale,
            }
        })
        .collect();
    let edges = if peaks.len() < 2 {
        Vec::new()
    } else {
        nearest_peak_edges(ctx, opts, &peaks, &mut progress.sub(0.2, 1.0))?
    };
    progress.report(1.0)?;
    Ok(FeatureGraph {
        vertices,
        edges,
        line_points: Vec::new(),
        line_positions: Vec::new(),
    })
}

/// Scratch space of [`Rim::total`], reused between samples.
#[derive(Default)]
struct Rim {
    near: Vec<Neighbour>,
    /// (angle in the centre's tangent plane, sample) of the rim samples.
    ring: Vec<(f64, u32)>,
}

impl Rim {
    /// Total Gaussian curvature (dimensionless, the Gauss image's signed solid angle) of the
    /// disc of radius `DISC_RADIUS`·ε around sample `i`; 0 when its rim is not closed.
    fn total(&mut self, ctx: &Context, i: usize) -> f64 {
        let centre = &ctx.curvature[i];
        let p = ctx.surface.positions[i];
        let outer = (DISC_RADIUS + 0.5 * RING_WIDTH) * ctx.scale;
        let inner = (DISC_RADIUS - 0.5 * RING_WIDTH) * ctx.scale;
        ctx.mls.index.within_into(&p, outer, &mut self.near);
        self.ring.clear();
        self.ring.extend(
            self.near
                .iter()
                .filter(|nb| nb.distance >= inner)
                .map(|nb| {
                    let d = ctx.surface.positions[nb.index as usize] - p;
                    (d.dot(&centre.dir2).atan2(d.dot(&centre.dir1)), nb.index)
                }),
        );
        // Ties by sample index, for determinism.
        self.ring
            .sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let (Some(first), Some(last)) = (self.ring.first(), self.ring.last()) else {
            return 0.0;
        };
        let closing = first.0 + std::f64::consts::TAU - last.0;
        let gap = self
            .ring
            .windows(2)
            .map(|w| w[1].0 - w[0].0)
            .fold(closing, f64::max);
        if gap > MAX_RIM_GAP {
            return 0.0;
        }
        // Signed solid angle of the spherical triangle (a, b, c) of unit vectors (Van
        // Oosterom & Strackee 1983), positive when b → c turns counter-clockwise about a.
        let a = centre.normal;
        let normal = |k: usize| ctx.curvature[self.ring[k % self.ring.len()].1 as usize].normal;
        (0..self.ring.len())
            .map(|k| {
                let (b, c) = (normal(k), normal(k + 1));
                2.0 * a
                    .dot(&b.cross(&c))
                    .atan2(1.0 + a.dot(&b) + b.dot(&c) + c.dot(&a))
            })
            .sum()
    }
}

/// Edges from every peak to its `peak_neighbours` geodesically nearest peaks (each pair
/// once, oriented from the lower peak index, sorted).
fn nearest_peak_edges(
    ctx: &Context,
    opts: &FeatureOptions,
    peaks: &[u32],
    progress: &mut Progress,
) -> Result<Vec<FeatureEdge>> {
    let surface = ctx.surface;
    let mut peak_of = vec![u32::MAX; surface.len()];
    for (k, &s) in peaks.iter().enumerate() {
        peak_of[s as usize] = k as u32;
    }
    let positions: Vec<_> = peaks
        .iter()
        .map(|&s| surface.positions[s as usize])
        .collect();
    let index = PointIndex::new(&positions);
    let k = opts.peak_neighbours;
    let chunk = PEAK_CHUNK.max(peaks.len().div_ceil(MAX_PEAK_TASKS));
    let parts = par_chunks(peaks.len(), chunk, progress, |range| {
        let mut dijkstra = Dijkstra::new(&surface.topology);
        let (mut points, mut normals) = (Vec::new(), Vec::new());
        let mut out = Vec::new();
        for a in range {
            let near = index.nearest_k(&positions[a], k + 1);
            let reach = near.last().map_or(0.0, |nb| nb.distance) * SEARCH_FACTOR;
            dijkstra.run(&[peaks[a]], reach);
            let found = dijkstra
                .settled()
                .iter()
                .map(|&s| peak_of[s as usize])
                .filter(|&b| b != u32::MAX && b as usize != a)
                .take(k);
            for b in found.collect::<Vec<_>>() {
                let target = peaks[b as usize];
                let mut path = dijkstra.path_to(target).expect("b was settled");
                let (lo, hi) = (a.min(b as usize) as u32, a.max(b as usize) as u32);
                if lo as usize != a {
                    path.reverse();
                }
                let length = path_length(ctx, &path, &mut points, &mut normals);
                out.push((lo, hi, length, path));
            }
        }
        out
    })?;
    let mut pairs: Vec<(u32, u32, f64, Vec<u32>)> = parts.into_iter().flatten().collect();
    // A pair found from both ends keeps the copy of its lower end (stable sort; the parts
    // are in peak order whatever the thread count).
    pairs.sort_by_key(|x| (x.0, x.1));
    pairs.dedup_by(|x, y| (x.0, x.1) == (y.0, y.1));
    Ok(pairs
        .into_iter()
        .map(|(a, b, length, path)| {
            let line = Line {
                polyline: path
                    .iter()
                    .map(|&s| surface.positions[s as usize])
                    .collect(),
                normals: path
                    .iter()
                    .map(|&s| ctx.curvature[s as usize].normal)
                    .collect(),
                path,
            };
            annotate::edge(ctx, opts, [a, b], line, length)
        })
        .collect())
}

/// Geodesic length (model units) of the sample `path`: its polyline straightened on the MLS
/// surface ([`straighten`], `STRAIGHTEN_ITERATIONS` rounds). `points` and `normals` are
/// scratch space.
fn path_length(
    ctx: &Context,
    path: &[u32],
    points: &mut Vec<Point3<f64>>,
    normals: &mut Vec<Vector3<f64>>,
) -> f64 {
    points.clear();
    points.extend(path.iter().map(|&s| ctx.surface.positions[s as usize]));
    normals.clear();
    normals.extend(path.iter().map(|&s| ctx.curvature[s as usize].normal));
    straighten(&ctx.mls, points, normals, STRAIGHTEN_ITERATIONS);
    points.windows(2).map(|w| (w[1] - w[0]).norm()).sum()
}

/// Straightens the polyline `points` (model units; `normals[i]` a unit surface normal near
/// point i) on the MLS surface `mls`, ends fixed: `iterations` rounds in which every
/// interior point moves to the midpoint of its neighbours and is projected back onto the
/// surface (a point whose projection fails stays). This removes the zig-zag of a
/// topology-graph path, whose length overestimates the geodesic by a few percent.
pub fn straighten(
    mls: &MlsSurface,
    points: &mut [Point3<f64>],
    normals: &[Vector3<f64>],
    iterations: usize,
) {
    let mut previous = points.to_vec();
    let mut buffer = Vec::new();
    for _ in 0..iterations {
        for i in 1..points.len().saturating_sub(1) {
            let mid = Point3::from((previous[i - 1].coords + previous[i + 1].coords) * 0.5);
            if let Some((p, _)) = mls.project(&mid, &normals[i], &mut buffer) {
                points[i] = p;
            }
        }
        previous.copy_from_slice(points);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::curvature::{self, CurvatureOptions};
    use crate::surface::{self, SamplingOptions, SurfaceInput};

    /// Every sample of the point cloud `points` (exact `normals`) at scale `scale`, with the
    /// total Gaussian curvature of its disc.
    fn totals(
        points: Vec<Point3<f64>>,
        normals: Vec<Vector3<f64>>,
        scale: f64,
    ) -> Vec<(Point3<f64>, f64)> {
        let input = SurfaceInput::from_points(points, Some(normals)).unwrap();
        let s = surface::sample(
            &input,
            scale,
            0,
            &SamplingOptions::default(),
            &mut Progress::none(),
        )
        .unwrap();
        let opts = CurvatureOptions::default();
        let k = curvature::estimate(
            &s.positions,
            &s.normals,
            scale,
            &opts,
            &mut Progress::none(),
        )
        .unwrap();
        let index = PointIndex::new(&s.positions);
        let ctx = Context {
            surface: &s,
            curvature: &k,
            scale,
            mls: MlsSurface {
                positions: &s.positions,
                index: &index,
                scale,
                support: opts.support,
                min_neighbours: opts.min_neighbours,
            },
        };
        let mut rim = Rim::default();
        (0..s.len())
            .map(|i| (s.positions[i], rim.total(&ctx, i)))
            .collect()
    }

    #[test]
    fn disc_totals_integrate_gaussian_curvature() {
        // Sphere of radius 1 (Fibonacci points, ~0.35 ε apart at ε = 0.05): the ball of
        // radius ρ = 2ε cuts a cap of area πρ² (Archimedes), so every disc carries
        // πρ²·K = 0.0314, and the mean share over the sphere's 4π/(πρ²) discs is 4π.
        let n = 40_000;
        let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
        let points: Vec<Point3<f64>> = (0..n)
            .map(|i| {
                let z = 1.0 - (2 * i + 1) as f64 / n as f64;
                let (s, phi) = ((1.0 - z * z).sqrt(), golden * i as f64);
                Point3::new(s * phi.cos(), s * phi.sin(), z)
            })
            .collect();
        let normals = points.iter().map(|p| p.coords).collect();
        let scale = 0.05;
        let t = totals(points, normals, scale);
        let expected = std::f64::consts::PI * (DISC_RADIUS * scale).powi(2);
        // 6% per disc (measured at most 4.1%): the rim is ~25 samples at slightly different
        // radii, so the polygon's Gauss image loses or gains a sliver of the cap.
        for &(_, x) in &t {
            assert!((x / expected - 1.0).abs() < 0.06, "{x} vs {expected}");
        }
        let mean = t.iter().map(|x| x.1).sum::<f64>() / t.len() as f64;
        // 1% for the whole sphere (measured 0.5%): the per-disc errors average out.
        let whole = mean / expected * 4.0 * std::f64::consts::PI;
        assert!(
            (whole / (4.0 * std::f64::consts::PI) - 1.0).abs() < 0.01,
            "{whole}"
        );
    }

    #[test]
    fn saddle_discs_are_hyperbolic() {
        // z = c(x² − y²) has K = −4c² at the origin; grid points 0.02 apart, ε = 0.05.
        let c = 2.0;
        let mut points = Vec::new();
        let mut normals = Vec::new();
        for i in -25..=25 {
            for j in -25..=25 {
                let (x, y) = (i as f64 * 0.02, j as f64 * 0.02);
                points.push(Point3::new(x, y, c * (x * x - y * y)));
                normals.push(Vector3::new(-2.0 * c * x, 2.0 * c * y, 1.0).normalize());
            }
        }
        let scale = 0.05;
        let t = totals(points, normals, scale);
        let at = |x: f64, y: f64| {
            t.iter()
                .find(|(p, _)| (p.x - x).abs() < 1e-9 && (p.y - y).abs() < 1e-9)
                .unwrap()
                .1
        };
        // Over the disc of radius R about the origin (in the xy plane),
        // ∫K dA = −2π(1 − 1/√(1 + 4c²R²)) (the Gauss image's solid angle). 5%: the ball of
        // radius R cuts a disc up to 2% smaller (the surface rises by up to cR²); measured
        // 2.9%.
        let r2 = (DISC_RADIUS * scale).powi(2);
        let expected = -std::f64::consts::TAU * (1.0 - 1.0 / (1.0 + 4.0 * c * c * r2).sqrt());
        let k = at(0.0, 0.0);
        assert!((k / expected - 1.0).abs() < 0.05, "{k} vs {expected}");
        // A corner's disc has a rim open over 3π/2: no total.
        assert_eq!(at(0.5, 0.5), 0.0);
    }
}
