//! Uniform Poisson-disk sampling of a triangle mesh (dart throwing with blue-noise
//! acceptance).
//!
//! Candidates are drawn area-weighted in 12 rounds of half a candidate per r² each
//! (systematic sampling along the triangles' running area sum with a random offset per
//! round and block of triangles, then a uniform point in the chosen triangle; generated in
//! parallel from one seeded random stream per round and block). A candidate is accepted when no
//! accepted sample is closer than `r` (Euclidean, so the spacing also holds across sharp
//! edges and thin parts).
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
//! Time and memory are O(samples + triangles); a fixed seed gives identical samples on
//! every machine and for any thread count.
//!
//! The result is close to a maximal Poisson-disk set; its density, measured on spheres,
//! planes and thin boxes, is given by [`expected_sample_count`].

use nalgebra::{Point3, Vector3};
use rand::seq::SliceRandom;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use super::grid::SpacingGrid;
use super::SurfaceInput;
use crate::error::{ensure_arg, Result};
use crate::progress::{par_map, Progress};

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
/// Upper bound on the number of samples a single call may produce.
const MAX_SAMPLES: f64 = 1.0e9;
/// Tile edge in cells (a power of two).
const TILE: u64 = 32;
/// Triangles per candidate-generation task (each with its own seeded random stream, so the
/// candidates do not depend on the thread count).
const CHUNK: usize = 4096;
/// Generation tasks between two progress reports.
const CHUNKS_PER_REPORT: usize = 64;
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
    /// Unit face normal of each sample's triangle (counter-clockwise = outward).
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
}

/// The processing order of one round: a random rank for each tile phase and cell phase.
struct Order {
    tile_rank: [u64; 8],
    cell_rank: [u32; 8],
}

/// The candidates of triangles `chunk·CHUNK ..` of one round. Systematic sampling along the
/// chunk's running area sum: candidate `k` sits at area offset `(k + u) / ρ`, so triangle `t`
/// receives ⌊a_t·ρ⌋ or ⌈a_t·ρ⌉ of them (exactly a_t·ρ in expectation) without a random
/// draw per triangle.
fn generate(
    input: &SurfaceInput,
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
        let [a, b, c] = input.triangle_corners(t);
        while next < cumulative {
            next += 1.0;
            let position = uniform_in_triangle(&a, &b, &c, rng.random(), rng.random());
            let cell = grid.cell(&position);
            let tile = cell.map(|c| c / TILE);
            let local = cell.map(|c| (c % TILE) as u32);
            out.push(Candidate {
                tile: (order.tile_rank[parity(tile)] << 60) | SpacingGrid::key(tile),
                cell: (order.cell_rank[parity(cell)] << 15)
                    | (local[0] << 10)
                    | (local[1] << 5)
                    | local[2],
                tie: rng.random(),
                triangle: t as u32,
                position,
            });
        }
    }
    out
}

/// The parity class (0..8) of integer coordinates.
fn parity(c: [u64; 3]) -> usize {
    ((c[0] & 1) | ((c[1] & 1) << 1) | ((c[2] & 1) << 2)) as usize
}

/// Samples `input` (a mesh) so that no two samples are closer than `radius`.
pub(crate) fn sample_mesh(
    input: &SurfaceInput,
    radius: f64,
    seed: u64,
    progress: &mut Progress,
) -> Result<MeshSamples> {
    let areas: Vec<f64> = (0..input.triangle_count())
        .map(|t| input.triangle_area(t))
        .collect();
    let total_area: f64 = areas.iter().sum();
    let expected = expected_sample_count(total_area, radius);
    ensure_arg(expected <= MAX_SAMPLES, || {
        format!(
            "the scale is too small for this mesh: sampling would produce about {expected:.3e} \
             samples (limit {MAX_SAMPLES:e}); increase the scale"
        )
    })?;
    let (lo, hi) = input.bounding_box();
    let capacity = (expected * 1.1) as usize + 16;
    let mut grid = SpacingGrid::new(lo, hi, radius, capacity)?;
    let mut triangles = Vec::with_capacity(capacity);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let density = ROUND_DENSITY / (radius * radius);
    let mut candidates = Vec::new();
    for round in 0..ROUNDS {
        let mut step = progress.sub(
            round as f64 / ROUNDS as f64,
            (round + 1) as f64 / ROUNDS as f64,
        );
        let mut tile_rank: [u64; 8] = [0, 1, 2, 3, 4, 5, 6, 7];
        tile_rank.shuffle(&mut rng);
        let mut cell_rank: [u32; 8] = [0, 1, 2, 3, 4, 5, 6, 7];
        cell_rank.shuffle(&mut rng);
        candidates.clear();
        candidates.reserve((total_area * density * 1.01) as usize + 16);
        let order = Order {
            tile_rank,
            cell_rank,
        };
        let chunks = areas.len().div_ceil(CHUNK);
        for first in (0..chunks).step_by(CHUNKS_PER_REPORT) {
            let last = (first + CHUNKS_PER_REPORT).min(chunks);
            let block: Vec<Vec<Candidate>> = step.install(|| {
                (first..last)
                    .into_par_iter()
                    .map(|chunk| {
                        let stream = seed ^ ((round as u64) << 48) ^ ((chunk as u64 + 1) << 8);
                        let mut rng = ChaCha8Rng::seed_from_u64(stream);
                        generate(input, &areas, chunk, density, &grid, &order, &mut rng)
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
        // A stable sort: equal keys (a tie collision) keep their generation order, so the
        // result cannot depend on how the sort is split across threads.
        step.install(|| candidates.par_sort_by_key(|c| (c.tile, c.cell, c.tie)));
        step.report(0.45)?;
        for (i, c) in candidates.iter().enumerate() {
            if !grid.conflicts(&c.position) {
                grid.insert(c.position);
                triangles.push(c.triangle);
            }
            if i % REPORT_EVERY == REPORT_EVERY - 1 {
                step.report(0.45 + 0.55 * i as f64 / candidates.len() as f64)?;
            }
        }
        step.report(1.0)?;
    }
    let normals = triangles
        .iter()
        .map(|&t| {
            let [a, b, c] = input.triangle_corners(t as usize);
            (b - a).cross(&(c - a)).normalize()
        })
        .collect();
    Ok(MeshSamples {
        positions: grid.into_points(),
        normals,
        triangles,
    })
}

/// The point of triangle `abc` for two uniform numbers `u`, `v` in [0, 1): uniform by area.
fn uniform_in_triangle(
    a: &Point3<f64>,
    b: &Point3<f64>,
    c: &Point3<f64>,
    u: f64,
    v: f64,
) -> Point3<f64> {
    let s = u.sqrt();
    a + (b - a) * (s * (1.0 - v)) + (c - a) * (s * v)
}
