//! Uniform Poisson-disk sampling of a triangle mesh (dart throwing with blue-noise
//! acceptance).
//!
//! With the vertex round on, the first candidates are the mesh's vertices, except those
//! at a crease corner (see below) and those of no non-degenerate triangle; each is a
//! sample at its own position with its vertex normal. Then candidates are drawn
//! area-weighted in 12 rounds of half a candidate per r² each (systematic sampling along
//! the triangles' running area sum with a random offset per round and block of triangles,
//! then a uniform point in the chosen triangle; generated in parallel from one seeded
//! random stream per round and block), which fill whatever holes the vertices leave (coarse
//! or irregular meshes). A candidate is accepted when no accepted sample is closer than `r`
//! (Euclidean, so the spacing also holds across sharp edges and thin parts).
//!
//! **Why vertices first.** The curvature stage evaluates every caller vertex with a fit
//! centred at the vertex itself; a vertex that is also a sample shares that sample's fit
//! (same centre, same result), so a mesh whose vertex spacing exceeds `r` costs one fit per
//! vertex instead of one per sample plus one per vertex. Vertices lie on the surface the
//! mesh approximates, so they need no Phong placement. Measured on 20k-vertex meshes at the
//! CGAL comparison's scale (r = r24/4, r24 the mean distance to the 24th nearest vertex):
//! curvature CPU time per vertex 3.61 → 1.88 µs (sphere), 3.53 → 1.69 µs (cylinder), 3.60
//! → 2.40 µs (CGAL's fandisk, whose crease vertices are not candidates), 4.32 → 3.05 µs
//! (elephant: coarse and irregular, 1959 of its 2775 vertices become samples among 4260);
//! CGAL's armadillo is smoothed before sampling (noisy), so its caller vertices are not
//! samples and still get fits of their own (3.93 → 3.86 µs). The mean curvature errors
//! against the analytic values went down (`cpp_tests/curvature_cgal_tests.cpp`).
//!
//! It is off by default (`SamplingOptions::mesh_vertex_samples`) because the feature
//! graph is less stable on these samples. On the scenes (ε twice the median edge, so
//! vertices about `r` apart and thinned) `eval_scenes` found as many or more instances
//! with it (seeds 0–2: windows-general 9 of 12 windows against 8, the others equal), and
//! the detection and matching scene tests pass with it; but over sampling seeds 0–11 of
//! the five clean base scenes, 189 of 204 leaves and windows have exactly their motif's
//! junction degrees against 202 with area-weighted samples (relief-general 29 of 36
//! against 35, windows-general 44 of 48 against 48, relief-bent 34 against 36). A likely
//! cause, not isolated: where a motif is stretched its vertices are farther apart than `r`
//! and the holes between them get random area samples, a mix of lattice and random points
//! instead of one uniform sampling. A mesh the sampling smoothed
//! (noisy input, [`super::sample`]) always takes its vertices first.
//!
//! Within a round the candidates are tested in the phase order of Wei's parallel
//! Poisson-disk sampling (SIGGRAPH 2008), applied on two levels: grid cells of edge `r` are
//! split into 8 phases by the parity of their coordinates, and so are tiles of 32³ cells.
//! Tile phases are taken in a random order; inside a phase tile by tile, inside a tile the
//! cell phases in a random order, inside a cell phase cell by cell, and the candidates of
//! one cell in random order. Cells (tiles) of one phase are at least `r` apart and cannot
//! conflict, so the order among them does not matter and the outcome is that of a random
//! order up to the phase ranks, while a tile's working set stays in cache. Candidates that
//! already conflict with an earlier round's samples are dropped in parallel first.
//!
//! Time and memory are O(samples + triangles + vertices); a fixed seed gives identical
//! samples on every machine and for any thread count. A round's processing order comes from
//! two radix sorts (see `processing_order`), which report progress and honour cancellation
//! every 2¹⁶ elements.
//!
//! The result is close to a maximal Poisson-disk set. Without the vertex round, or with
//! vertices much farther apart than `r`, its density, measured on spheres, planes and thin
//! boxes, is given by [`expected_sample_count`]; vertices about `r` apart pack more densely
//! (up to one sample per 0.87 r² for a triangular lattice just over `r` apart, twice the
//! estimate).
//!
//! **Phong placement.** A point of a flat triangle lies up to h²κ/8 inside the surface the
//! mesh approximates (h the edge length, κ the curvature): a ripple that any curvature fit
//! of the samples would see. Each candidate is therefore placed on the Phong-tessellated
//! triangle (Boubekeur & Alexa, "Phong Tessellation", 2008) before the conflict test, so
//! the spacing guarantee holds for the stored positions. For the flat point p = Σ bᵢ vᵢ
//! with barycentrics bᵢ and corner normals nᵢ, let πᵢ(p) = p − ((p − vᵢ)·nᵢ) nᵢ be its
//! projection onto the tangent plane at corner i; the sample is
//! p' = (1 − α) p + α Σ bᵢ πᵢ(p) with α = ½. Why ½: on a quadratic height field h with
//! Hessian H, corners on the surface and exact corner normals, with dᵢ = vᵢ − p in the
//! parameter plane, the flat triangle has height h(p) + ½ Σ bᵢ dᵢᵀ H dᵢ and the average of
//! the tangent planes h(p) − ½ Σ bᵢ dᵢᵀ H dᵢ (to second order), so their mean cancels the
//! quadratic error. The sample normal is Σ bᵢ nᵢ, normalised. Measured with the CGAL
//! comparison (`cpp_tests/curvature_cgal_tests.cpp`, 20k-vertex meshes): mean |κ_max
//! error| on the sphere 9.6e-4 at α = ½ (flat: 1.6e-2), 3.8e-3 at 0.6, 8.6e-3 at ¾.
//!
//! Corner normals are the angle-weighted vertex normals, except that a corner whose vertex
//! normal deviates from the face normal by more than the crease angle (or has none) takes
//! the face normal, i.e. is not displaced: the sharp edges of CAD models are not bulged,
//! and their samples keep the face normal of their side. With all three corners creased a
//! sample is exactly the flat one. Angle weights measured better than area weights on the
//! (non-uniform) cube-sphere mesh: 9.6e-4 against 1.2e-3, equal on cylinder and torus.

use nalgebra::{Point3, Vector3};
use rand::seq::SliceRandom;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use super::grid::SpacingGrid;
use super::SurfaceInput;
use crate::error::Result;
use crate::progress::{par_map, Progress};
use crate::spatial::radix_sort;

/// Candidates per r² of surface area in one round.
const ROUND_DENSITY: f64 = 0.5;
/// Number of candidate rounds (total candidate density `ROUNDS × ROUND_DENSITY` per r²).
const ROUNDS: usize = 12;
/// Measured area per sample in units of r²: a sampling of area `A` at radius `r` yields
/// about `A / (SAMPLE_AREA · r²)` samples. Measured: 1.77 on an icosphere, 1.74 on a plane
/// patch (denser along its border), 1.81 on a thin box (spacing across its edges); the
/// `poisson_*` tests in `tests/surface.rs` check ±10 %. A maximal random packing would
/// reach 1.44.
pub const SAMPLE_AREA: f64 = 1.78;
/// The Phong blend α between the flat point and the tangent-plane average (see the module
/// docs).
const PHONG_ALPHA: f64 = 0.5;
/// Bound on the ratio of the actual to the expected sample count (measured within 10 %,
/// see [`SAMPLE_AREA`]), so a limit checked on the expected count before sampling holds.
const MAX_OVERSHOOT: f64 = 1.1;
/// Tile edge in cells (a power of two).
const TILE: u64 = 32;
/// Triangles per candidate-generation task (each with its own seeded random stream, so the
/// candidates do not depend on the thread count).
const CHUNK: usize = 4096;
/// Generation tasks between two progress reports (about 20 ms on one core).
const CHUNKS_PER_REPORT: usize = 8;
/// Triangles whose corner angles are summed between two progress reports (a few ms).
const TRIANGLES_PER_REPORT: usize = 1 << 15;
/// Candidates tested between two progress reports.
const REPORT_EVERY: usize = 1 << 16;

/// The expected number of Poisson-disk samples of a surface of area `area` at radius
/// `radius` (same units): `area / (SAMPLE_AREA · radius²)`.
pub fn expected_sample_count(area: f64, radius: f64) -> f64 {
    area / (SAMPLE_AREA * radius * radius)
}

/// Poisson-disk samples of a mesh.
pub(crate) struct MeshSamples {
    /// Sample positions.
    pub positions: Vec<Point3<f64>>,
    /// Unit normal of each sample: the interpolated corner normals (counter-clockwise =
    /// outward; see the module docs).
    pub normals: Vec<Vector3<f64>>,
    /// The triangle each sample lies on.
    pub triangles: Vec<u32>,
}

/// A candidate point with its processing order.
struct Candidate {
    /// Tile phase rank (top bits) and tile key.
    tile: u64,
    /// Cell phase rank (top bits) and the cell's key inside its tile.
    cell: u32,
    /// Random tie-breaker: the order of candidates within one cell.
    tie: u32,
    triangle: u32,
    position: Point3<f64>,
    normal: Vector3<f64>,
}

/// The processing order of one round: a random rank for each tile phase and cell phase.
struct Order {
    tile_rank: [u64; 8],
    cell_rank: [u32; 8],
}

impl Candidate {
    /// A candidate at `position` (on `triangle`, with unit `normal`) keyed for the round's
    /// `order`, with a random tie-breaker from `rng`.
    fn new(
        position: Point3<f64>,
        normal: Vector3<f64>,
        triangle: u32,
        grid: &SpacingGrid,
        order: &Order,
        rng: &mut ChaCha8Rng,
    ) -> Candidate {
        let cell = grid.cell(&position);
        let tile = cell.map(|c| c / TILE);
        let local = cell.map(|c| (c % TILE) as u32);
        Candidate {
            tile: (order.tile_rank[parity(tile)] << 60) | SpacingGrid::key(tile),
            cell: (order.cell_rank[parity(cell)] << 15)
                | (local[0] << 10)
                | (local[1] << 5)
                | local[2],
            tie: rng.random(),
            triangle,
            position,
            normal,
        }
    }
}

/// The candidates of triangles `chunk·CHUNK ..` of one area round. Systematic sampling
/// along the chunk's running area sum: candidate `k` sits at area offset `(k + u) / ρ`, so
/// triangle `t` receives ⌊a_t·ρ⌋ or ⌈a_t·ρ⌉ of them (exactly a_t·ρ in expectation) without
/// a random draw per triangle.
fn generate(
    shading: &Shading,
    areas: &[f64],
    chunk: usize,
    density: f64,
    grid: &SpacingGrid,
    order: &Order,
    rng: &mut ChaCha8Rng,
) -> Vec<Candidate> {
    let start = chunk * CHUNK;
    let end = (start + CHUNK).min(areas.len());
    let mut out = Vec::new();
    let mut next = rng.random::<f64>();
    let mut cumulative = 0.0;
    for (t, area) in areas.iter().enumerate().take(end).skip(start) {
        cumulative += area * density;
        if next >= cumulative {
            continue;
        }
        let (corners, normals) = shading.corners(t);
        while next < cumulative {
            next += 1.0;
            let weights = uniform_barycentrics(rng.random(), rng.random());
            let (position, normal) = phong_point(&corners, &normals, weights);
            out.push(Candidate::new(position, normal, t as u32, grid, order, rng));
        }
    }
    out
}

/// The vertex round's candidates among vertices `chunk·CHUNK ..`: each vertex that can be
/// a sample (see [`Shading::vertex_triangles`]) at its own position, with its vertex
/// normal.
fn vertex_candidates(
    shading: &Shading,
    chunk: usize,
    grid: &SpacingGrid,
    order: &Order,
    rng: &mut ChaCha8Rng,
) -> Vec<Candidate> {
    let start = chunk * CHUNK;
    let end = (start + CHUNK).min(shading.vertex_triangles.len());
    (start..end)
        .filter(|&v| shading.vertex_triangles[v] != NO_TRIANGLE)
        .map(|v| {
            let position = shading.input.positions[v];
            let normal = shading.vertices[v];
            let triangle = shading.vertex_triangles[v];
            Candidate::new(position, normal, triangle, grid, order, rng)
        })
        .collect()
}

/// The parity class (0..8) of integer coordinates.
fn parity(c: [u64; 3]) -> usize {
    ((c[0] & 1) | ((c[1] & 1) << 1) | ((c[2] & 1) << 2)) as usize
}

/// A mesh with its unit face normals and angle-weighted unit vertex normals, and the crease
/// test that picks each triangle's corner normals.
struct Shading<'a> {
    input: &'a SurfaceInput,
    /// Unit normal of each triangle (zero for a degenerate one).
    faces: Vec<Vector3<f64>>,
    /// Angle-weighted unit normal of each vertex (zero where the weighted sum vanishes).
    vertices: Vec<Vector3<f64>>,
    /// A corner uses its vertex normal when its dot product with the face normal is at
    /// least this (the cosine of the crease angle).
    min_cos: f64,
    /// For each vertex, a non-degenerate triangle around it when the vertex is a candidate
    /// of the vertex round: every corner of it uses the vertex normal (no crease, whose
    /// samples keep their side's face normal). [`NO_TRIANGLE`] for the others, and for
    /// vertices of no non-degenerate triangle.
    vertex_triangles: Vec<u32>,
}

/// "No triangle" in [`Shading::vertex_triangles`].
const NO_TRIANGLE: u32 = u32::MAX;

impl<'a> Shading<'a> {
    /// The normals of `input` (a mesh) for a crease angle of `crease_angle_degrees`.
    fn new(
        input: &'a SurfaceInput,
        crease_angle_degrees: f64,
        progress: &mut Progress,
    ) -> Result<Self> {
        let faces = par_map(input.triangle_count(), &mut progress.sub(0.0, 0.3), |t| {
            let [a, b, c] = input.triangle_corners(t);
            (b - a)
                .cross(&(c - a))
                .try_normalize(0.0)
                .unwrap_or_default()
        })?;
        let mut sums = vec![Vector3::zeros(); input.vertex_count()];
        let mut step = progress.sub(0.3, 0.8);
        for (t, (tri, face)) in input.triangles.iter().zip(&faces).enumerate() {
            let p = tri.map(|v| input.positions[v as usize]);
            for i in 0..3 {
                let (u, w) = (p[(i + 1) % 3] - p[i], p[(i + 2) % 3] - p[i]);
                sums[tri[i] as usize] += face * u.angle(&w);
            }
            if t % TRIANGLES_PER_REPORT == TRIANGLES_PER_REPORT - 1 {
                step.report(t as f64 / faces.len() as f64)?;
            }
        }
        let vertices = par_map(sums.len(), &mut progress.sub(0.8, 0.85), |v| {
            sums[v].try_normalize(0.0).unwrap_or_default()
        })?;
        let min_cos = crease_angle_degrees.to_radians().cos();
        // A vertex with a zero normal is its faces' cancelling sum: a creased corner each.
        let mut vertex_triangles = vec![NO_TRIANGLE; vertices.len()];
        let mut creased = vec![false; vertices.len()];
        let mut step = progress.sub(0.85, 1.0);
        for (t, (tri, face)) in input.triangles.iter().zip(&faces).enumerate() {
            if *face != Vector3::zeros() {
                for &v in tri {
                    let v = v as usize;
                    creased[v] |= vertices[v].dot(face) < min_cos;
                    if vertex_triangles[v] == NO_TRIANGLE {
                        vertex_triangles[v] = t as u32;
                    }
                }
            }
            if t % TRIANGLES_PER_REPORT == TRIANGLES_PER_REPORT - 1 {
                step.report(t as f64 / faces.len() as f64)?;
            }
        }
        for (t, &c) in vertex_triangles.iter_mut().zip(&creased) {
            if c {
                *t = NO_TRIANGLE;
            }
        }
        Ok(Shading {
            input,
            faces,
            vertices,
            min_cos,
            vertex_triangles,
        })
    }

    /// The corners of triangle `t` and their normals: each vertex normal, or the face normal
    /// at a creased corner.
    fn corners(&self, t: usize) -> ([Point3<f64>; 3], [Vector3<f64>; 3]) {
        let face = self.faces[t];
        let normals = self.input.triangles[t].map(|v| {
            let n = self.vertices[v as usize];
            if n.dot(&face) >= self.min_cos {
                n
            } else {
                face
            }
        });
        (self.input.triangle_corners(t), normals)
    }
}

/// Samples `input` (a mesh) at its vertices when `vertex_round` is set, then on its
/// Phong-tessellated triangles (see the module docs) so that no two samples are closer than
/// `radius`; corners whose vertex normal deviates from the face normal by more than
/// `crease_angle_degrees` are not displaced, and their vertices are not vertex-round
/// candidates. Fails with `OutOfMemory` before allocating the samples when the area rounds
/// could give more than `max_samples`, and after sampling when more resulted.
pub(crate) fn sample_mesh(
    input: &SurfaceInput,
    radius: f64,
    crease_angle_degrees: f64,
    vertex_round: bool,
    max_samples: usize,
    seed: u64,
    progress: &mut Progress,
) -> Result<MeshSamples> {
    let areas = par_map(input.triangle_count(), &mut progress.sub(0.0, 0.01), |t| {
        input.triangle_area(t)
    })?;
    let total_area: f64 = areas.iter().sum();
    let expected = expected_sample_count(total_area, radius);
    super::check_sample_limit(expected * MAX_OVERSHOOT, max_samples)?;
    let (lo, hi) = input.bounding_box();
    let capacity = (expected * MAX_OVERSHOOT) as usize + 16;
    let mut grid = SpacingGrid::new(lo, hi, radius, capacity)?;
    let mut triangles = Vec::with_capacity(capacity);
    let mut normals = Vec::with_capacity(capacity);
    let shading = Shading::new(input, crease_angle_degrees, &mut progress.sub(0.01, 0.05))?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let density = ROUND_DENSITY / (radius * radius);
    let mut candidates = Vec::new();
    let rounds = usize::from(vertex_round) + ROUNDS;
    for round in 0..rounds {
        let mut step = progress.sub(
            0.05 + 0.95 * round as f64 / rounds as f64,
            0.05 + 0.95 * (round + 1) as f64 / rounds as f64,
        );
        let mut tile_rank: [u64; 8] = [0, 1, 2, 3, 4, 5, 6, 7];
        tile_rank.shuffle(&mut rng);
        let mut cell_rank: [u32; 8] = [0, 1, 2, 3, 4, 5, 6, 7];
        cell_rank.shuffle(&mut rng);
        let order = Order {
            tile_rank,
            cell_rank,
        };
        let vertices = vertex_round && round == 0;
        candidates.clear();
        let (chunks, count) = if vertices {
            (input.vertex_count().div_ceil(CHUNK), input.vertex_count())
        } else {
            (
                areas.len().div_ceil(CHUNK),
                (total_area * density * 1.01) as usize,
            )
        };
        candidates.reserve(count + 16);
        for first in (0..chunks).step_by(CHUNKS_PER_REPORT) {
            let last = (first + CHUNKS_PER_REPORT).min(chunks);
            let block: Vec<Vec<Candidate>> = step.install(|| {
                (first..last)
                    .into_par_iter()
                    .map(|chunk| {
                        let stream = seed ^ ((round as u64) << 48) ^ ((chunk as u64 + 1) << 8);
                        let mut rng = ChaCha8Rng::seed_from_u64(stream);
                        if vertices {
                            vertex_candidates(&shading, chunk, &grid, &order, &mut rng)
                        } else {
                            generate(&shading, &areas, chunk, density, &grid, &order, &mut rng)
                        }
                    })
                    .collect()
            });
            candidates.extend(block.into_iter().flatten());
            step.report(0.2 * last as f64 / chunks as f64)?;
        }
        // Candidates already in conflict with earlier rounds' samples can never be accepted
        // (the sample set only grows): drop them in parallel before the sequential pass.
        if round > 0 {
            let alive = par_map(candidates.len(), &mut step.sub(0.2, 0.4), |i| {
                !grid.conflicts(&candidates[i].position)
            })?;
            let mut flags = alive.into_iter();
            candidates.retain(|_| flags.next() == Some(true));
        }
        step.report(0.4)?;
        let sorted = processing_order(&candidates, &mut step.sub(0.4, 0.55))?;
        for (i, &k) in sorted.iter().enumerate() {
            let c = &candidates[k as usize];
            if !grid.conflicts(&c.position) {
                grid.insert(c.position);
                triangles.push(c.triangle);
                normals.push(c.normal);
            }
            if i % REPORT_EVERY == REPORT_EVERY - 1 {
                step.report(0.55 + 0.45 * i as f64 / sorted.len() as f64)?;
            }
        }
        step.report(1.0)?;
    }
    // The area rounds alone stay below the limit checked above; the vertex round can
    // pack more densely (a lattice of vertices just over `radius` apart).
    super::check_sample_limit(triangles.len() as f64, max_samples)?;
    Ok(MeshSamples {
        positions: grid.into_points(),
        normals,
        triangles,
    })
}

/// The indices of `candidates` in processing order: by tile, cell and tie, equal keys (a
/// tie collision) in generation order, so the order does not depend on the thread count.
/// Two stable radix sorts of (key, index) pairs, by cell and tie first, then by tile,
/// reporting (and checking for cancellation) every 2¹⁶ elements moved.
fn processing_order(candidates: &[Candidate], progress: &mut Progress) -> Result<Vec<u32>> {
    let by_cell = candidates
        .iter()
        .enumerate()
        .map(|(i, c)| ((u64::from(c.cell) << 32) | u64::from(c.tie), i as u32))
        .collect();
    let by_cell = radix_sort(by_cell, &mut progress.sub(0.0, 0.6))?;
    let by_tile = by_cell
        .into_iter()
        .map(|(_, i)| (candidates[i as usize].tile, i))
        .collect();
    let sorted = radix_sort(by_tile, &mut progress.sub(0.6, 1.0))?;
    Ok(sorted.into_iter().map(|(_, i)| i).collect())
}

/// Barycentric weights of a point uniform by area in a triangle, for two uniform numbers
/// `u`, `v` in [0, 1).
fn uniform_barycentrics(u: f64, v: f64) -> [f64; 3] {
    let s = u.sqrt();
    [1.0 - s, s * (1.0 - v), s * v]
}

/// The point with barycentric `weights` on the Phong triangle over `corners` with
/// `normals`, and its unit normal (see the module docs).
fn phong_point(
    corners: &[Point3<f64>; 3],
    normals: &[Vector3<f64>; 3],
    weights: [f64; 3],
) -> (Point3<f64>, Vector3<f64>) {
    let flat =
        corners[0] * weights[0] + corners[1].coords * weights[1] + corners[2].coords * weights[2];
    let mut shift = Vector3::zeros();
    let mut normal = Vector3::zeros();
    for i in 0..3 {
        shift -= normals[i] * (weights[i] * (flat - corners[i]).dot(&normals[i]));
        normal += normals[i] * weights[i];
    }
    // Corner normals are unit vectors within the crease angle (< 90°) of the face normal,
    // so their positive combination cannot vanish.
    (flat + shift * PHONG_ALPHA, normal.normalize())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn processing_order_is_the_stable_sort_by_tile_cell_and_tie() {
        // Few distinct values per field, so that every field decides some comparisons and
        // many keys collide entirely (those must keep generation order).
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let candidates: Vec<Candidate> = (0..300_000)
            .map(|k| Candidate {
                tile: (rng.random_range(0..8u64) << 60) | rng.random_range(0..50u64) << 21,
                cell: rng.random_range(0..1u32 << 18) & 0x3_0c63,
                tie: rng.random_range(0..4u32) << 30,
                triangle: k,
                position: Point3::origin(),
                normal: Vector3::z(),
            })
            .collect();
        let got = processing_order(&candidates, &mut Progress::none()).unwrap();
        let mut expected: Vec<u32> = (0..candidates.len() as u32).collect();
        expected.sort_by_key(|&i| {
            let c = &candidates[i as usize];
            (c.tile, c.cell, c.tie)
        });
        assert_eq!(got, expected);
    }
}
