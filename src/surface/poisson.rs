//! Uniform Poisson-disk sampling of a triangle mesh (dart throwing with blue-noise
//! acceptance).
//!
//! Candidates are drawn area-weighted in [`ROUNDS`] rounds of [`ROUND_DENSITY`] candidates
//! per r² each (systematic sampling along the triangles' running area sum with a random
//! offset per round, then a uniform point in the chosen triangle). A candidate is accepted when no accepted
//! sample is closer than `r` (Euclidean, so the spacing also holds across sharp edges and
//! thin parts). Within a round the candidates are tested phase by phase, as in Wei's parallel
//! Poisson-disk sampling (SIGGRAPH 2008): grid cells of edge `r` are split into 8 phases by
//! the parity of their coordinates, the phases are taken in a random order, and inside a
//! phase cell by cell with the candidates of one cell in random order. Cells of one phase
//! cannot conflict, so this order is statistically the same as a random order, while the
//! spatially sorted processing keeps the hash grid's working set small. Time and memory are
//! O(samples + triangles); a fixed seed gives identical samples on every machine.
//!
//! The result is close to a maximal Poisson-disk set; its density, measured on spheres,
//! planes and thin boxes, is given by [`expected_sample_count`].

use nalgebra::{Point3, Vector3};
use rand::seq::SliceRandom;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::grid::SpacingGrid;
use super::SurfaceInput;
use crate::error::{ensure_arg, Result};
use crate::progress::Progress;

/// Candidates per r² of surface area in one round.
const ROUND_DENSITY: f64 = 1.0;
/// Number of candidate rounds (total candidate density `ROUNDS × ROUND_DENSITY` per r²).
const ROUNDS: usize = 6;
/// Measured area per sample in units of r²: a sampling of area `A` at radius `r` yields
/// about `A / (SAMPLE_AREA · r²)` samples. Measured 1.77 on an icosphere and a plane patch
/// and 1.80 on a thin box (the `poisson_*` tests in `tests/surface.rs` check ±10 %); a
/// maximal random packing would reach 1.44.
pub const SAMPLE_AREA: f64 = 1.78;
/// Upper bound on the number of samples a single call may produce.
const MAX_SAMPLES: f64 = 1.0e9;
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
    /// Rank of the cell's phase in this round.
    phase: u8,
    /// Cell key (spatial order within the phase).
    cell: u64,
    /// Random tie-breaker: the order of candidates within one cell.
    tie: u32,
    triangle: u32,
    position: Point3<f64>,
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
        let mut phase_rank: [u8; 8] = [0, 1, 2, 3, 4, 5, 6, 7];
        phase_rank.shuffle(&mut rng);
        candidates.clear();
        // Systematic sampling along the running area sum: candidate `k` of this round sits
        // at area offset `(k + u) / ρ`, so triangle `t` receives ⌊a_t·ρ⌋ or ⌈a_t·ρ⌉ of them
        // (exactly a_t·ρ in expectation) without a random draw per triangle.
        let mut next = rng.random::<f64>();
        let mut cumulative = 0.0;
        for (t, &area) in areas.iter().enumerate() {
            cumulative += area * density;
            if next >= cumulative {
                continue;
            }
            let [a, b, c] = input.triangle_corners(t);
            while next < cumulative {
                next += 1.0;
                let position = uniform_in_triangle(&a, &b, &c, rng.random(), rng.random());
                let cell = grid.cell(&position);
                let parity = (cell[0] & 1) | ((cell[1] & 1) << 1) | ((cell[2] & 1) << 2);
                candidates.push(Candidate {
                    phase: phase_rank[parity as usize],
                    cell: SpacingGrid::key(cell),
                    tie: rng.random(),
                    triangle: t as u32,
                    position,
                });
            }
        }
        candidates.sort_unstable_by_key(|c| (c.phase, c.cell, c.tie));
        step.report(0.1)?;
        for (i, c) in candidates.iter().enumerate() {
            if !grid.conflicts(&c.position) {
                grid.insert(c.position);
                triangles.push(c.triangle);
            }
            if i % REPORT_EVERY == REPORT_EVERY - 1 {
                step.report(0.1 + 0.9 * i as f64 / candidates.len() as f64)?;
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
