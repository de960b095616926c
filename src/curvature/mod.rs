//! MLS curvature estimation (paper §4.1 "Curvature computation", §4.2).
//!
//! For each point a quadratic height function `h(u, v)` is fitted by weighted least squares
//! to the neighbours within `support`·ε, with coordinates divided by ε and Gaussian weights
//! `exp(−|x|²)` (a window of size ε, |x| the scaled 3D distance), in the tangent frame of the
//! neighbours' weighted mean normal. Neighbours whose normal is more than 120° from the
//! centre's (the other side of a thin part) are left out. The mean normal, not the centre's
//! own, makes the frame the bisector at a sharp edge, whose samples carry one face's normal:
//! in that face's frame the other face is a vertical wall no height function describes
//! (fandisk's 90° edges: correlation with CGAL 0.78 → 0.96). Principal curvatures and directions are the eigen-pairs of the shape
//! operator I⁻¹·II of the fitted graph at the fit centre, so a tilted frame does not bias
//! them; the normal is that of the fitted graph.
//!
//! There is no re-centring iteration (a second fit in the frame of the first fit's normal):
//! measured on a torus and a sphere with input normals tilted randomly by 5°, 15° and 30°,
//! it changed the mean κ errors by less than ±10% up to 15° and gained ~20% only at 30°,
//! for ~15% more time; the fundamental forms already absorb the tilt to first order.
//!
//! Conventions:
//! - **Sign:** curvature is positive where the surface bends away from its normal: a sphere
//!   of radius R with outward normals has κ1 = κ2 = +1/R, a valley (concave crease seen from
//!   its normal side) has κ1 < 0.
//! - **Order:** |κ1| ≥ |κ2|; `dir1`, `dir2`, `normal` form a right-handed orthonormal frame
//!   (`dir1 × dir2 = normal`); the sign of `dir1` is arbitrary.
//! - **Units:** κ in 1/model units, K in 1/model units²; `crease` is dimensionless.
//! - **Crease measure:** `crease = −κ1·∂²κ1/∂t1²·ε⁴`, where ∂²κ1/∂t1² comes from a second
//!   Gaussian-weighted quadratic fit of the neighbours' κ1 values with the surface fit's
//!   points and weights in the principal frame (paper: more robust than a 4th-order fit);
//!   the first pass turns it into one coefficient per neighbour (see `crease.rs`). It is
//!   positive where |κ1| has a maximum across the line — on ridges (κ1 > 0) and valleys
//!   (κ1 < 0) alike — about zero on planes, spheres and cylinders, and negative between
//!   creases.
//! - **Gaussian curvature:** `gaussian` comes from a second, unweighted quadratic fit over a
//!   square window of half side `gaussian_window`·ε aligned with `dir1`, `dir2` (paper
//!   §4.2), which removes the phantom curvature a radial window gives along straight
//!   creases; it differs from `k1·k2` there on purpose. Measured on an extruded crease:
//!   on a regular grid mean |κ1κ2| is 3e-3·κ1² and mean |K| 1e-16·κ1²; on a jittered grid
//!   the unweighted window is the noisier of the two (2.4e-2 vs 0.8e-2 of κ1²), and the
//!   noise falls as the window grows (1.5e-2 at w = 1.5), which is why the default w is
//!   the largest that needs no wider neighbour query.
//! - **Fallback:** a point with fewer than `min_neighbours` points in its support, or whose
//!   fit is singular (e.g. all neighbours on a line), gets κ1 = κ2 = 0, crease 0, K 0, the
//!   input normal and some orthonormal tangent pair. When only the square window is too
//!   sparse, `gaussian` falls back to `k1·k2`. No output is ever NaN.
//!
//! Work is per point and parallel (`par_map`); points are processed in Morton order for
//! memory locality and the results permuted back to input order where it differs, so the
//! output does not depend on the thread count, and an input in random order costs only
//! the permutations more than a sorted one (see `Samples::evaluate_at`). Each sample's
//! neighbours are searched once: the first pass keeps their indices and crease-stencil
//! coefficients (8 bytes per neighbour, about 30 per sample with the defaults) for the crease
//! pass, which runs as soon as the first pass has reached a block's neighbours, so that few
//! lists are held at a time (see `Samples::estimate`). Queries at a sample's position take
//! that sample's values (see `Samples::evaluate_at`). The per-neighbour steps are
//! `#[inline(always)]`: inlined into the one loop over a point's fit they measured 8–10%
//! faster on CGAL's elephant.

mod crease;
mod fit;
mod gaussian;
mod project;

use std::borrow::Cow;
use std::cell::RefCell;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::OnceLock;

use nalgebra::{Point3, Vector3};
use rayon::prelude::*;

use crate::error::{ensure_arg, ensure_geometry, Result};
use crate::progress::{par_map, Progress};
use crate::spatial::{
    coarse_morton_order, finite_bounding_box, morton_permutation, par_map_cheap, prefetch,
    CellGrid, GridRuns, PointIndex, PREFETCH_AHEAD,
};
use crease::CreaseStencil;
use fit::{Frame, Principal, QuadraticFit};
pub use project::MlsSurface;

/// Options of the curvature stage. Lengths are in units of ε.
#[derive(Debug, Clone, PartialEq)]
pub struct CurvatureOptions {
    /// Neighbours farther than this from the fit centre are ignored, in ε, in (0, 10].
    /// Default 2 (the Gaussian weight there is e⁻⁴ ≈ 0.02).
    pub support: f64,
    /// Half side of the unweighted square window of the Gaussian-curvature pass, in ε, in
    /// (0, 10]. Default 1.15, the largest whose window (a cube of half side w, inside the ball of
    /// radius √3·w) fits in the default support, so no larger neighbour query is needed.
    pub gaussian_window: f64,
    /// Points with fewer neighbours in their support (themselves included) get the fallback
    /// result; at least 6 (the quadric's unknowns). Default 8.
    pub min_neighbours: usize,
}

impl Default for CurvatureOptions {
    fn default() -> Self {
        CurvatureOptions {
            support: 2.0,
            gaussian_window: 1.15,
            min_neighbours: 8,
        }
    }
}

impl CurvatureOptions {
    /// Checks every field; the message names the first offending one.
    pub fn validate(&self) -> Result<()> {
        ensure_arg(
            self.support.is_finite() && self.support > 0.0 && self.support <= 10.0,
            || {
                format!(
                    "curvature.support must be in (0, 10] (units of scale), got {}",
                    self.support
                )
            },
        )?;
        ensure_arg(
            self.gaussian_window.is_finite()
                && self.gaussian_window > 0.0
                && self.gaussian_window <= 10.0,
            || {
                format!(
                    "curvature.gaussian_window must be in (0, 10] (units of scale), got {}",
                    self.gaussian_window
                )
            },
        )?;
        ensure_arg((6..=10_000).contains(&self.min_neighbours), || {
            format!(
                "curvature.min_neighbours must be in [6, 10000], got {}",
                self.min_neighbours
            )
        })
    }
}

/// Curvature at one point. Sign convention: a sphere of radius R with outward normals has
/// κ1 = κ2 = +1/R (see the module docs for the other conventions).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Curvature {
    /// Principal curvature of largest magnitude (|k1| ≥ |k2|), 1/model units.
    pub k1: f64,
    /// The other principal curvature.
    pub k2: f64,
    /// Unit principal direction of k1.
    pub dir1: Vector3<f64>,
    /// Unit principal direction of k2.
    pub dir2: Vector3<f64>,
    /// Unit outward normal of the fitted surface.
    pub normal: Vector3<f64>,
    /// Scale-normalised crease measure −κ1·∂²κ1/∂t1²·ε⁴ (dimensionless; > 0 on ridges and
    /// valleys).
    pub crease: f64,
    /// Gaussian curvature from the unbiased second pass, 1/model units².
    pub gaussian: f64,
}

/// Curvature at every sample. `positions` and `normals` (#samples each; normals need not be
/// unit length but must be non-zero, and point outward) in model units; `scale` = ε > 0.
/// Returns one [`Curvature`] per sample, in input order.
pub fn estimate(
    positions: &[Point3<f64>],
    normals: &[Vector3<f64>],
    scale: f64,
    opts: &CurvatureOptions,
    progress: &mut Progress,
) -> Result<Vec<Curvature>> {
    let setup = Setup::new(scale, opts)?;
    let samples = Samples::new(positions, normals, &setup, &mut progress.sub(0.0, SETUP))?;
    let values = samples.estimate(&setup, &mut progress.sub(SETUP, 1.0))?;
    Ok(values.curvature)
}

/// Curvature at arbitrary `queries` (e.g. the caller's vertices, model units), each fitted
/// at the query position itself from the samples around it (facing the nearest sample's
/// normal); `sample_curvature` are the samples' values from [`estimate`] (their κ1 feed the
/// crease measure's second fit; a query at a sample's position takes that sample's value).
/// Returns one [`Curvature`] per query, in order.
pub fn evaluate_at(
    positions: &[Point3<f64>],
    normals: &[Vector3<f64>],
    sample_curvature: &[Curvature],
    queries: &[Point3<f64>],
    scale: f64,
    opts: &CurvatureOptions,
    progress: &mut Progress,
) -> Result<Vec<Curvature>> {
    let setup = Setup::new(scale, opts)?;
    ensure_arg(sample_curvature.len() == positions.len(), || {
        format!(
            "sample_curvature has {} entries for {} samples",
            sample_curvature.len(),
            positions.len()
        )
    })?;
    ensure_finite(queries, "query", progress)?;
    let samples = Samples::new(positions, normals, &setup, &mut progress.sub(0.0, SETUP))?;
    let values = SampleValues {
        curvature: sample_curvature.to_vec(),
        k1_scaled: (0..positions.len())
            .map(|k| sample_curvature[samples.input_index(k)].k1 * scale)
            .collect(),
    };
    samples.evaluate_at(
        positions,
        &values,
        queries,
        None,
        &setup,
        &mut progress.sub(SETUP, 1.0),
    )
}

/// [`estimate`] at the samples and [`evaluate_at`] the `queries` in one call, sharing the
/// samples' spatial index: returns (per sample, per query), each in input order.
/// `query_samples` may name, per query, the sample that could be at its position (e.g.
/// [`crate::surface::SampledSurface::vertex_to_sample`], each vertex's nearest sample): a
/// query at its hint's position takes that sample's values without the search for a
/// coincident sample; the results are the same with `None` unless several samples share a
/// position.
pub fn estimate_with_queries(
    positions: &[Point3<f64>],
    normals: &[Vector3<f64>],
    queries: &[Point3<f64>],
    query_samples: Option<&[u32]>,
    scale: f64,
    opts: &CurvatureOptions,
    progress: &mut Progress,
) -> Result<(Vec<Curvature>, Vec<Curvature>)> {
    let setup = Setup::new(scale, opts)?;
    ensure_finite(queries, "query", progress)?;
    if let Some(hints) = query_samples {
        ensure_arg(hints.len() == queries.len(), || {
            format!(
                "{} query samples given for {} queries",
                hints.len(),
                queries.len()
            )
        })?;
    }
    let samples = Samples::new(positions, normals, &setup, &mut progress.sub(0.0, SETUP))?;
    let values = samples.estimate(&setup, &mut progress.sub(SETUP, 0.58))?;
    let at_queries = samples.evaluate_at(
        positions,
        &values,
        queries,
        query_samples,
        &setup,
        &mut progress.sub(0.58, 1.0),
    )?;
    Ok((values.curvature, at_queries))
}

/// Share of a call's progress range taken by sorting the samples and building their grid.
const SETUP: f64 = 0.05;

/// Per-sample results.
struct SampleValues {
    /// Curvature of every sample, in input order.
    curvature: Vec<Curvature>,
    /// κ1·ε of every sample, in Morton order (the crease fit's data).
    k1_scaled: Vec<f64>,
}

/// Share of [`Samples::estimate`]'s progress range taken by the two passes (the rest: the
/// permutation to input order).
const FIRST_PASS: f64 = 0.97;

/// Elements scanned or scattered between two progress reports (about a millisecond).
const ORDER_STEP: usize = 1 << 16;

/// Samples per work item of the first pass, whose neighbour lists are kept for the second.
/// Small, so that a wave's blocks share out evenly over the threads and a block whose
/// last neighbour lies far ahead on the Morton curve holds few lists.
const BLOCK: usize = 16;

/// Blocks of one wave of the first pass (8k samples, ~10 ms of one core; a progress report
/// after each). The neighbour lists of a wave (~2 MB) stay in a core's cache until the
/// crease pass reads them: with waves of 64k samples (16 MB of lists) that pass took 50%
/// longer per sample at 1M samples than at 20k.
const WAVE: usize = 512;

/// First pass at a block of samples: their fits and the crease stencil of each.
struct Block {
    /// The samples' curvature, `crease` still 0 (`stencils.len` of them).
    curvature: [Curvature; BLOCK],
    /// κ1·ε of each sample.
    k1_scaled: [f64; BLOCK],
    /// The crease stencils, kept until the first pass has reached the samples they read.
    stencils: Stencils,
}

/// The crease stencils of a block of samples.
struct Stencils {
    /// Index of the block (its samples are `index·BLOCK ..` in Morton order).
    index: usize,
    /// Number of samples in it (`BLOCK` but for the last block).
    len: usize,
    /// (index, crease stencil coefficient) of the neighbours of non-zero weight of all
    /// samples of the block, one after the other (none for a fallback sample); f32
    /// coefficients: their rounding is far below the fit's own error, and the lists are
    /// the stage's largest array.
    terms: Vec<(u32, f32)>,
    /// End of each sample's run in `terms`.
    ends: [u32; BLOCK],
    /// The largest neighbour index in `terms` (0 when empty): the block's crease pass
    /// can run once the first pass is done up to it.
    last_neighbour: u32,
}

impl Stencils {
    /// The crease measure of every sample of the block, from the κ1·ε of all samples
    /// (Morton order) up to `last_neighbour` at least.
    fn creases(&self, k1_scaled: &[f64]) -> [f64; BLOCK] {
        let mut creases = [0.0; BLOCK];
        let mut start = 0;
        for (j, crease) in creases[..self.len].iter_mut().enumerate() {
            let run = &self.terms[start..self.ends[j] as usize];
            start = self.ends[j] as usize;
            let terms = run
                .iter()
                .map(|&(i, c)| (f64::from(c), k1_scaled[i as usize]));
            let k1 = k1_scaled[self.index * BLOCK + j];
            *crease = crease::crease_measure(k1, crease::second_derivative(terms, k1));
        }
        creases
    }
}

impl Samples<'_> {
    /// Both passes at every sample.
    ///
    /// The first pass runs in waves of [`WAVE`] blocks along the Morton order, its results
    /// appended to the Morton-ordered arrays, and a block's crease pass as soon as the first
    /// pass has reached its last neighbour, which frees its neighbour lists: at most a wave
    /// and the blocks waiting across a cell boundary of the Morton curve hold lists (at 1M
    /// samples, all of them were ~400 MB, whose first touch cost the kernel 0.3 s). Each
    /// wave's crease pass and its copy to the sample array run beside the next wave's first
    /// pass, in one hand-over to the pool per wave: with a hand-over per step (four a wave),
    /// the waits for the workers to wake up and for the slowest to finish were a large part
    /// of two threads' time on 20k samples. The results are permuted to input order at the
    /// end unless the samples are in Morton order already.
    fn estimate(&self, setup: &Setup, progress: &mut Progress) -> Result<SampleValues> {
        let n = self.positions.len();
        let blocks = n.div_ceil(BLOCK);
        let waves = blocks.div_ceil(WAVE);
        let mut curvature: Vec<Curvature> = Vec::with_capacity(n);
        let mut k1_scaled: Vec<f64> = Vec::with_capacity(n);
        // The last wave's blocks (their κ1 in `k1_scaled`, the rest not yet copied), and
        // the copied blocks whose crease pass waits for the first pass to reach a neighbour.
        let mut last: Vec<Block> = Vec::new();
        let mut waiting: Vec<Stencils> = Vec::new();
        progress.report(0.0)?;
        for w in 0..=waves {
            let wave = (w * WAVE).min(blocks)..((w + 1) * WAVE).min(blocks);
            let reached = k1_scaled.len() as u32;
            let (ready, wait): (Vec<Stencils>, Vec<Stencils>) = waiting
                .into_iter()
                .partition(|s| s.last_neighbour < reached);
            waiting = wait;
            let (done, ()) = progress.install(|| {
                rayon::join(
                    || {
                        wave.into_par_iter()
                            .map(|b| self.first_pass(b, setup))
                            .collect::<Vec<Block>>()
                    },
                    || {
                        Self::finish(&mut last, ready, reached, &k1_scaled, &mut curvature);
                    },
                )
            });
            waiting.extend(
                last.drain(..)
                    .filter(|b| b.stencils.last_neighbour >= reached)
                    .map(|b| b.stencils),
            );
            for block in &done {
                k1_scaled.extend_from_slice(&block.k1_scaled[..block.stencils.len]);
            }
            last = done;
            progress.report(FIRST_PASS * (w + 1) as f64 / (waves + 1) as f64)?;
        }
        debug_assert!(waiting.is_empty(), "the last wave reaches every sample");
        let curvature = match &self.order {
            None => curvature,
            Some(order) => scatter(
                order,
                &curvature,
                Curvature::default(),
                &mut progress.sub(FIRST_PASS, 1.0),
            )?,
        };
        Ok(SampleValues {
            curvature,
            k1_scaled,
        })
    }

    /// The crease pass of the blocks of `last` whose neighbours the first pass has reached
    /// (`reached`: the length of `k1_scaled`), in place, then the copy of all of them to
    /// `curvature`; and the crease pass of the `ready` blocks copied before. The neighbour
    /// lists of the blocks done are freed here, in parallel (one thread took 0.4 µs a block,
    /// 0.5 ms at 20k samples).
    fn finish(
        last: &mut [Block],
        ready: Vec<Stencils>,
        reached: u32,
        k1_scaled: &[f64],
        curvature: &mut Vec<Curvature>,
    ) {
        last.par_iter_mut()
            .filter(|b| b.stencils.last_neighbour < reached)
            .for_each(|b| {
                let creases = b.stencils.creases(k1_scaled);
                for (c, &value) in b.curvature.iter_mut().zip(&creases) {
                    c.crease = value;
                }
                b.stencils.terms = Vec::new();
            });
        // Copied in parallel: the first touch of the array's pages is most of the time
        // (at 20k samples 0.5 of 0.7 ms on one thread).
        let samples: usize = last.iter().map(|b| b.stencils.len).sum();
        let copies = (0..samples).into_par_iter();
        curvature.par_extend(copies.map(|k| last[k / BLOCK].curvature[k % BLOCK]));
        let creases: Vec<(usize, [f64; BLOCK])> = ready
            .into_par_iter()
            .map(|s| (s.index, s.creases(k1_scaled)))
            .collect();
        for (index, values) in creases {
            let start = index * BLOCK;
            let end = (start + BLOCK).min(curvature.len());
            for (c, &value) in curvature[start..end].iter_mut().zip(&values) {
                c.crease = value;
            }
        }
    }

    /// The first pass at the samples of block `b`.
    fn first_pass(&self, b: usize, setup: &Setup) -> Block {
        let range = b * BLOCK..((b + 1) * BLOCK).min(self.positions.len());
        let mut block = Block {
            curvature: [Curvature::default(); BLOCK],
            k1_scaled: [0.0; BLOCK],
            stencils: Stencils {
                index: b,
                len: range.len(),
                terms: Vec::new(),
                ends: [0; BLOCK],
                last_neighbour: 0,
            },
        };
        let stencils = &mut block.stencils;
        with_neighbourhood(|nb| {
            // Gathered in the thread's buffer and copied once: allocations of the exact size
            // touch the fewest fresh pages (the lists are the stage's largest memory).
            let mut terms = std::mem::take(&mut nb.stencils);
            terms.clear();
            for (j, k) in range.enumerate() {
                let local = self.fit_sample(k, nb, setup);
                if local.stencil {
                    for ((&i, &c), &w) in nb.indices.iter().zip(&nb.coefficients).zip(&nb.weights) {
                        if w > 0.0 {
                            terms.push((i, c as f32));
                            stencils.last_neighbour = stencils.last_neighbour.max(i);
                        }
                    }
                }
                block.curvature[j] = local.curvature;
                block.k1_scaled[j] = local.k1_scaled;
                stencils.ends[j] = terms.len() as u32;
            }
            stencils.terms = terms.clone();
            nb.stencils = terms;
        });
        block
    }

    /// The fits at `queries` from the samples and their `values`. A query at a sample's
    /// position (a point cloud's own points, a mesh's vertices that are samples) repeats
    /// that sample's fit (same centre, neighbours and frame) and takes its values: with
    /// `hints` (a sample per query that may be at its position, e.g. its nearest; input
    /// indices, compared with `sample_positions`, the samples in input order) a comparison
    /// finds it, without them a search of radius 0. The other queries are
    /// fitted in Morton order (in input order the searches of a 1M-point cloud in random
    /// order missed the cache: 0.30 µs per query against 0.12 µs at 20k points), and the
    /// results are gathered in input order in parallel.
    fn evaluate_at(
        &self,
        sample_positions: &[Point3<f64>],
        values: &SampleValues,
        queries: &[Point3<f64>],
        hints: Option<&[u32]>,
        setup: &Setup,
        progress: &mut Progress,
    ) -> Result<Vec<Curvature>> {
        if queries.is_empty() {
            progress.report(1.0)?;
            return Ok(Vec::new());
        }
        ensure_geometry(!self.positions.is_empty(), || {
            "curvature queries need at least one sample".to_string()
        })?;
        let at_sample = match hints {
            Some(hints) => {
                debug_assert_eq!(hints.len(), queries.len());
                par_map_cheap(queries.len(), &mut progress.sub(0.0, 0.1), |k| {
                    if let Some(&ahead) = hints.get(k + PREFETCH_AHEAD) {
                        sample_positions.get(ahead as usize).map(prefetch);
                    }
                    match sample_positions.get(hints[k] as usize) {
                        Some(p) if *p == queries[k] => hints[k],
                        _ => NOT_ON_SAMPLE,
                    }
                })?
            }
            None => self.coincident_samples(queries, &mut progress.sub(0.0, 0.1))?,
        };
        // The other queries, in Morton order, and each one's place among them.
        let mut rest = Vec::new();
        for (c, chunk) in at_sample.chunks(ORDER_STEP).enumerate() {
            let first = c * ORDER_STEP;
            let off = chunk
                .iter()
                .enumerate()
                .filter(|&(_, &i)| i == NOT_ON_SAMPLE);
            rest.extend(off.map(|(k, _)| (first + k) as u32));
            progress.report(0.1 + 0.02 * ((c + 1) * ORDER_STEP) as f64 / queries.len() as f64)?;
        }
        let points: Vec<Point3<f64>> = rest.iter().map(|&k| queries[k as usize]).collect();
        let order = coarse_morton_order(&points, &mut progress.sub(0.12, 0.14))?;
        let mut slot = vec![0u32; queries.len()];
        for (j, &r) in order.iter().enumerate() {
            slot[rest[r as usize] as usize] = j as u32;
        }
        // Only for queries with no sample in reach, to take the nearest one's normal.
        let index = OnceLock::new();
        let fitted = par_map(order.len(), &mut progress.sub(0.14, 0.9), |j| {
            let q = &points[order[j] as usize];
            with_neighbourhood(|nb| {
                nb.gather(self, q, setup.radius);
                let nearest = match nb.nearest(self, q) {
                    Some(i) => i,
                    None => {
                        let index = index.get_or_init(|| PointIndex::new(&self.positions));
                        index.nearest(q).expect("there are samples").index
                    }
                };
                let normal = &self.normals[nearest as usize];
                nb.keep_facing(self, q, normal, setup);
                let local = setup.local(nb, normal);
                let crease = if local.stencil {
                    let terms = nb
                        .coefficients
                        .iter()
                        .zip(&nb.indices)
                        .map(|(&c, &i)| (c, values.k1_scaled[i as usize]));
                    let d2 = crease::second_derivative(terms, local.k1_scaled);
                    crease::crease_measure(local.k1_scaled, d2)
                } else {
                    0.0
                };
                Curvature {
                    crease,
                    ..local.curvature
                }
            })
        })?;
        par_map_cheap(queries.len(), &mut progress.sub(0.9, 1.0), |k| {
            if let Some(&ahead) = at_sample.get(k + PREFETCH_AHEAD) {
                values.curvature.get(ahead as usize).map(prefetch);
            }
            match at_sample[k] {
                NOT_ON_SAMPLE => fitted[slot[k] as usize],
                i => values.curvature[i as usize],
            }
        })
    }

    /// The sample (input index) at each query's position, `NOT_ON_SAMPLE` where there is
    /// none (the first in the grid's order where several are), by a search of radius 0.
    /// The queries are searched in Morton order, their positions gathered first in a loop
    /// of independent loads (searching in the same loop, each query's load missed the
    /// cache with little overlap).
    fn coincident_samples(
        &self,
        queries: &[Point3<f64>],
        progress: &mut Progress,
    ) -> Result<Vec<u32>> {
        let order = coarse_morton_order(queries, &mut progress.sub(0.0, 0.3))?;
        let sorted = par_map_cheap(queries.len(), &mut progress.sub(0.3, 0.4), |k| {
            queries[order[k] as usize]
        })?;
        let found = par_map(queries.len(), &mut progress.sub(0.4, 0.9), |k| {
            with_neighbourhood(|nb| {
                nb.coincident(self, &sorted[k])
                    .map_or(NOT_ON_SAMPLE, |i| self.input_index(i as usize) as u32)
            })
        })?;
        scatter(&order, &found, NOT_ON_SAMPLE, &mut progress.sub(0.9, 1.0))
    }
}

/// `values` (given in the order `order`, a permutation) in input order: `out[order[k]] =
/// values[k]`, unset entries `fill`. A scatter, not a gather: a store that misses the cache
/// does not stall the loop the way a load does.
fn scatter<T: Copy>(
    order: &[u32],
    values: &[T],
    fill: T,
    progress: &mut Progress,
) -> Result<Vec<T>> {
    let mut out = vec![fill; order.len()];
    for (c, chunk) in order.chunks(ORDER_STEP).enumerate() {
        for (&i, &v) in chunk.iter().zip(&values[c * ORDER_STEP..]) {
            out[i as usize] = v;
        }
        progress.report(((c + 1) * ORDER_STEP) as f64 / order.len() as f64)?;
    }
    Ok(out)
}

impl Samples<'_> {
    /// The first pass's fit at sample `k` (Morton order), with `nb` for buffers.
    #[inline(always)]
    fn fit_sample(&self, k: usize, nb: &mut Neighbourhood, setup: &Setup) -> Local {
        let normal = &self.normals[k];
        nb.gather(self, &self.positions[k], setup.radius);
        nb.keep_facing(self, &self.positions[k], normal, setup);
        setup.local(nb, normal)
    }
}

/// "No sample at this query's position" in [`Samples::evaluate_at`].
const NOT_ON_SAMPLE: u32 = u32::MAX;

/// The Gaussian window `exp(−r²)` of the fits, for a squared scaled distance `r2` in
/// [0, 100] (the largest support is 10), to a relative error below 1e-8.
///
/// libm's `exp` was ~20% of the stage: here e^−r² = 2^−n · e^−t with n = round(r²·log₂e)
/// and |t| ≤ ln2/2, e^−t by its degree-7 Taylor polynomial (remainder ≤ 0.35⁸/8! < 6e-9,
/// relative to e^−t ≥ 0.7 below 1e-8), 2^−n by building the exponent bits. Every step is
/// a plain float or 64-bit integer operation, so a loop over weights is vectorised.
#[inline(always)]
fn weight(r2: f64) -> f64 {
    debug_assert!((0.0..=100.0).contains(&r2));
    // Adding 1.5·2⁵² rounds x = r2·log₂e ∈ [0, 145] to the nearest integer n and leaves n
    // in the low bits of the sum (no float-to-integer conversion, which baseline x86-64
    // cannot vectorise).
    const SHIFT: f64 = 6_755_399_441_055_744.0;
    let shifted = r2 * std::f64::consts::LOG2_E + SHIFT;
    let n = shifted - SHIFT;
    let t = r2 - n * std::f64::consts::LN_2;
    let mut p = -1.0 / 5040.0;
    for c in [1.0 / 720.0, -1.0 / 120.0, 1.0 / 24.0, -1.0 / 6.0, 0.5, -1.0] {
        p = p * t + c;
    }
    let e = p * t + 1.0; // e^−t
    let n_bits = shifted.to_bits().wrapping_sub(SHIFT.to_bits());
    e * f64::from_bits((1023u64 << 52).wrapping_sub(n_bits << 52))
}

/// cos 120°: neighbours whose normal deviates more than 120° from the centre's are left out
/// of the fits. They lie on the other side of a thin part (ears, fins, sheets thinner than
/// the support), where the normal is opposite, not on the patch being fitted; 120° keeps
/// both faces of any crease up to 120° sharp (fandisk's 90° edges included).
const MIN_NORMAL_COSINE: f64 = -0.5;

/// The samples around one fit centre, in the grid's deterministic order, as parallel arrays.
#[derive(Default)]
struct Neighbourhood {
    /// Sample indices within the query radius, before the facing test.
    found: Vec<u32>,
    /// The grid's runs of points around the last centre.
    runs: GridRuns,
    /// The same for the last search for a coincident sample (a box of its own).
    probe_runs: GridRuns,
    /// `(sample − centre) / ε` of each neighbour kept.
    offsets: Vec<Vector3<f64>>,
    /// The fits' Gaussian weight of each; 0 outside the support (inside it the weight is at
    /// least e⁻¹⁰⁰ > 0).
    weights: Vec<f64>,
    /// Sample index (into the Morton-ordered arrays) of each.
    indices: Vec<u32>,
    /// Number of neighbours of non-zero weight.
    supported: usize,
    /// Σ weight · unit normal over the neighbours: the direction of the fit frame.
    normal_sum: Vector3<f64>,
    /// The crease stencil's coefficient of each neighbour (0 outside the support), set by
    /// [`Setup::local`] when it returns a stencil.
    coefficients: Vec<f64>,
    /// (u, v) of each neighbour in the principal frame.
    tangent: Vec<[f64; 2]>,
    /// (u, v, h) of the neighbours in the square window.
    window: Vec<[f64; 3]>,
    /// The crease stencils of the block of samples being fitted (see [`Block::stencils`]).
    stencils: Vec<(u32, f32)>,
}

impl Neighbourhood {
    /// Replaces `found` by the samples within `radius` (model units) of `centre`.
    #[inline(always)]
    fn gather(&mut self, samples: &Samples<'_>, centre: &Point3<f64>, radius: f64) {
        samples
            .grid
            .indices_within(centre, radius, &mut self.runs, &mut self.found);
    }

    /// The first sample (in the grid's order) at `centre` exactly, if any.
    fn coincident(&mut self, samples: &Samples<'_>, centre: &Point3<f64>) -> Option<u32> {
        samples
            .grid
            .indices_within(centre, 0.0, &mut self.probe_runs, &mut self.found);
        self.found.first().copied()
    }

    /// The found sample nearest to `centre` (the first of equals), `None` when none is.
    fn nearest(&self, samples: &Samples<'_>, centre: &Point3<f64>) -> Option<u32> {
        let mut best: Option<(u32, f64)> = None;
        for &i in &self.found {
            let r2 = (samples.positions[i as usize] - centre).norm_squared();
            if best.is_none_or(|(_, b)| r2 < b) {
                best = Some((i, r2));
            }
        }
        best.map(|(i, _)| i)
    }

    /// Replaces the neighbours by the found samples whose normal is within 120° of the unit
    /// `facing` (see [`MIN_NORMAL_COSINE`]), with their offsets from `centre` and weights.
    #[inline(always)]
    fn keep_facing(
        &mut self,
        samples: &Samples<'_>,
        centre: &Point3<f64>,
        facing: &Vector3<f64>,
        setup: &Setup,
    ) {
        // Written in place and compacted (a neighbour not facing is overwritten by the next)
        // rather than pushed: the arrays are sized for all found samples.
        let n = self.found.len();
        self.offsets.resize(n, Vector3::zeros());
        self.weights.resize(n, 0.0);
        self.indices.resize(n, 0);
        let mut kept = 0;
        for &i in &self.found {
            let normal = &samples.normals[i as usize];
            let offset = (samples.positions[i as usize] - centre) * setup.inv_scale;
            self.offsets[kept] = offset;
            self.weights[kept] = offset.norm_squared(); // r², turned into the weight below
            self.indices[kept] = i;
            kept += usize::from(normal.dot(facing) >= MIN_NORMAL_COSINE);
        }
        self.offsets.truncate(kept);
        self.weights.truncate(kept);
        self.indices.truncate(kept);
        // In a loop of its own, which is vectorised (the weight computed for every point,
        // 0 kept outside the support).
        let (support_sq, mut supported) = (setup.support_sq, 0);
        for w in &mut self.weights {
            let r2 = *w;
            let inside = r2 <= support_sq;
            *w = if inside {
                weight(r2.min(support_sq))
            } else {
                0.0
            };
            supported += usize::from(inside);
        }
        self.supported = supported;
        let mut sum = Vector3::zeros();
        for (&i, &w) in self.indices.iter().zip(&self.weights) {
            sum += samples.normals[i as usize] * w;
        }
        self.normal_sum = sum;
    }
}

thread_local! {
    /// Per-thread neighbourhood buffers, reused across points.
    static NEIGHBOURHOOD: RefCell<Neighbourhood> = RefCell::default();
}

/// Runs `f` with this thread's neighbourhood buffers.
fn with_neighbourhood<T>(f: impl FnOnce(&mut Neighbourhood) -> T) -> T {
    NEIGHBOURHOOD.with(|cell| f(&mut cell.borrow_mut()))
}

/// Returns `InvalidGeometry` naming the first non-finite point.
fn ensure_finite(points: &[Point3<f64>], what: &str, progress: &Progress) -> Result<()> {
    match first_where(points.len(), progress, |i| {
        !points[i].coords.iter().all(|x| x.is_finite())
    }) {
        Some(i) => ensure_geometry(false, || format!("{what} {i} has a non-finite coordinate")),
        None => Ok(()),
    }
}

/// The bounding box of `points` ([`finite_bounding_box`], one pass), or `InvalidGeometry`
/// naming the first sample with a non-finite coordinate.
fn finite_bounds(
    points: &[Point3<f64>],
    progress: &mut Progress,
) -> Result<(Point3<f64>, Point3<f64>)> {
    let (lo, hi, finite) = finite_bounding_box(points, progress)?;
    if !finite {
        ensure_finite(points, "sample", progress)?;
    }
    Ok((lo, hi))
}

/// The lowest index below `n` at which `bad` holds, searched in parallel (in `progress`'s
/// pool) in pieces of at least [`ORDER_STEP`] indices (on the calling thread up to one
/// piece).
fn first_where(n: usize, progress: &Progress, bad: impl Fn(usize) -> bool + Sync) -> Option<usize> {
    if n <= ORDER_STEP {
        return (0..n).find(|&i| bad(i));
    }
    progress.install(|| {
        (0..n)
            .into_par_iter()
            .with_min_len(ORDER_STEP)
            .find_first(|&i| bad(i))
    })
}

/// The samples in Morton order (unit normals) and a cell grid over them.
struct Samples<'a> {
    /// `order[k]` = input index of the k-th sample in Morton order; `None` when the
    /// caller's samples are in Morton order already (a surface's are), so that no identity
    /// permutation is stored (4 MB at 1M samples).
    order: Option<Vec<u32>>,
    /// The caller's positions when they are in Morton order already (a surface's samples
    /// are), else a sorted copy.
    positions: Cow<'a, [Point3<f64>]>,
    normals: Vec<Vector3<f64>>,
    /// Cells of the first pass's query radius.
    grid: CellGrid,
}

impl<'a> Samples<'a> {
    /// Validates, sorts and buckets the samples, reporting (and checking for cancellation)
    /// after each of those steps.
    fn new(
        positions: &'a [Point3<f64>],
        normals: &[Vector3<f64>],
        setup: &Setup,
        progress: &mut Progress,
    ) -> Result<Samples<'a>> {
        ensure_arg(normals.len() == positions.len(), || {
            format!(
                "{} normals given for {} sample positions",
                normals.len(),
                positions.len()
            )
        })?;
        ensure_arg(positions.len() <= u32::MAX as usize, || {
            format!("too many samples ({})", positions.len())
        })?;
        let bounds = finite_bounds(positions, &mut progress.sub(0.0, 0.15))?;
        let permutation = morton_permutation(positions, bounds, &mut progress.sub(0.15, 0.4))?;
        let (order, positions) = match permutation {
            None => (None, Cow::Borrowed(positions)),
            Some(order) => {
                let sorted = par_map_cheap(order.len(), &mut progress.sub(0.4, 0.45), |k| {
                    positions[order[k] as usize]
                })?;
                (Some(order), Cow::Owned(sorted))
            }
        };
        // Checked while they are normalised (one pass over them, not two; see
        // `finite_bounds`); the first bad one is looked for only when there is one.
        let is_bad = |n: &Vector3<f64>| {
            let len = n.norm();
            !(len.is_finite() && len > 0.0)
        };
        let bad = AtomicBool::new(false);
        let unit_normals = par_map_cheap(normals.len(), &mut progress.sub(0.45, 0.5), |k| {
            let n = &normals[order.as_ref().map_or(k, |order| order[k] as usize)];
            if is_bad(n) {
                bad.store(true, Ordering::Relaxed);
            }
            n.normalize()
        })?;
        if bad.into_inner() {
            let i = first_where(normals.len(), progress, |i| is_bad(&normals[i]))
                .expect("a normal is bad");
            ensure_geometry(false, || {
                format!("normal {i} is zero or not finite: {:?}", normals[i])
            })?;
        }
        // The bounding box of the same points, in another order.
        let grid = CellGrid::with_bounds(
            &positions,
            setup.radius,
            bounds,
            &mut progress.sub(0.5, 1.0),
        )?;
        Ok(Samples {
            order,
            positions,
            normals: unit_normals,
            grid,
        })
    }
}

impl Samples<'_> {
    /// Input index of the `k`-th sample in Morton order.
    fn input_index(&self, k: usize) -> usize {
        self.order.as_ref().map_or(k, |order| order[k] as usize)
    }
}

/// Result of the first pass at one point.
struct Local {
    /// Curvature with `crease` still 0.
    curvature: Curvature,
    /// κ1·ε.
    k1_scaled: f64,
    /// Whether the neighbourhood's `coefficients` hold a crease stencil (not for the
    /// fallback or a singular stencil).
    stencil: bool,
}

/// Scale-dependent constants shared by every point of one call.
struct Setup {
    inv_scale: f64,
    /// support², in ε².
    support_sq: f64,
    gaussian_window: f64,
    min_neighbours: usize,
    /// Query radius of the first pass (support and square window), model units.
    radius: f64,
}

impl Setup {
    fn new(scale: f64, opts: &CurvatureOptions) -> Result<Setup> {
        opts.validate()?;
        ensure_arg(scale.is_finite() && scale > 0.0, || {
            format!("curvature scale must be finite and > 0, got {scale}")
        })?;
        // The square window's cube |u|, |v|, |h| ≤ w lies in the ball of radius √3·w.
        let reach = opts.support.max(3f64.sqrt() * opts.gaussian_window);
        Ok(Setup {
            inv_scale: 1.0 / scale,
            support_sq: opts.support * opts.support,
            gaussian_window: opts.gaussian_window,
            min_neighbours: opts.min_neighbours,
            radius: reach * scale,
        })
    }

    /// Weighted surface fit in `frame`, `None` when under-determined.
    #[inline(always)]
    fn surface_fit(&self, nb: &Neighbourhood, frame: &Frame) -> Option<Principal> {
        if nb.supported < self.min_neighbours {
            return None;
        }
        // Points outside the support have weight 0 and add nothing.
        let mut fit = QuadraticFit::default();
        for (d, &w) in nb.offsets.iter().zip(&nb.weights) {
            let (u, v, h) = frame.coords(d);
            fit.add(u, v, h, w);
        }
        fit.solve().map(|c| fit::principal(&c, frame))
    }

    /// First pass at the centre of `nb` (its neighbours kept facing the unit input normal
    /// `normal`): surface fit in the frame of the neighbours' weighted mean normal, then, in
    /// one pass over the neighbours in the principal frame, the square-window Gaussian
    /// curvature and the crease stencil (left in `nb.coefficients`).
    #[inline(always)]
    fn local(&self, nb: &mut Neighbourhood, normal: &Vector3<f64>) -> Local {
        let mean = nb.normal_sum.try_normalize(1e-12).unwrap_or(*normal);
        let frame = Frame::around(mean);
        let Some(p) = self.surface_fit(nb, &frame) else {
            return Local {
                curvature: Curvature {
                    dir1: frame.t1,
                    dir2: frame.t2,
                    normal: frame.n,
                    ..Curvature::default()
                },
                k1_scaled: 0.0,
                stencil: false,
            };
        };
        let principal = p.frame();
        let mut crease_fit = QuadraticFit::default();
        nb.tangent.clear();
        nb.window.resize(nb.offsets.len(), [0.0; 3]);
        let mut inside = 0;
        for (d, &w) in nb.offsets.iter().zip(&nb.weights) {
            let (u, v, h) = principal.coords(d);
            nb.tangent.push([u, v]);
            crease_fit.add_point(u, v, w);
            // About half of the points fall outside the window, in no predictable pattern:
            // they are compacted without a branch (each written, the count advanced only for
            // those inside).
            nb.window[inside] = [u, v, h];
            inside += usize::from(gaussian::in_window(u, v, h, self.gaussian_window));
        }
        let gaussian = gaussian::square_window_gaussian(&nb.window[..inside], self.min_neighbours)
            .unwrap_or(p.k1 * p.k2);
        let stencil = CreaseStencil::new(&crease_fit);
        if let Some(stencil) = &stencil {
            nb.coefficients.clear();
            nb.coefficients.extend(
                nb.tangent
                    .iter()
                    .zip(&nb.weights)
                    .map(|(&[u, v], &w)| stencil.coefficient(u, v, w)),
            );
        }
        let s = self.inv_scale;
        Local {
            curvature: Curvature {
                k1: p.k1 * s,
                k2: p.k2 * s,
                dir1: p.t1,
                dir2: p.t2,
                normal: p.normal,
                crease: 0.0,
                gaussian: gaussian * s * s,
            },
            k1_scaled: p.k1,
            stencil: stencil.is_some(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn large_inputs_are_checked_and_bounded_as_in_one_pass() {
        // More points than one piece of the parallel checks, in a spiral (not in Morton
        // order, so the positions are sorted too).
        let n = 3 * ORDER_STEP + 17;
        let positions: Vec<Point3<f64>> = (0..n)
            .map(|i| {
                let t = i as f64 * 0.01;
                Point3::new(t.cos() * (1.0 + t), t.sin(), -0.5 * t)
            })
            .collect();
        let normals = vec![Vector3::new(0.0, 0.0, 2.0); n];
        let bounds = finite_bounds(&positions, &mut Progress::none()).unwrap();
        let serial = positions[1..]
            .iter()
            .fold((positions[0], positions[0]), |(lo, hi), p| {
                (lo.inf(p), hi.sup(p))
            });
        assert_eq!(bounds, serial);
        let setup = Setup::new(0.1, &CurvatureOptions::default()).unwrap();
        let message = |p: &[Point3<f64>], nn: &[Vector3<f64>]| match Samples::new(
            p,
            nn,
            &setup,
            &mut Progress::none(),
        ) {
            Err(e) => e.to_string(),
            Ok(_) => String::new(),
        };
        let mut bad = positions.clone();
        bad[2 * ORDER_STEP + 5].y = f64::NAN;
        bad[2 * ORDER_STEP + 9].x = f64::INFINITY;
        let expected = format!("sample {} has a non-finite coordinate", 2 * ORDER_STEP + 5);
        assert!(message(&bad, &normals).contains(&expected));
        let mut zero = normals.clone();
        zero[ORDER_STEP + 3] = Vector3::zeros();
        zero[n - 1] = Vector3::new(f64::NAN, 0.0, 1.0);
        let expected = format!("normal {} is zero or not finite", ORDER_STEP + 3);
        assert!(message(&positions, &zero).contains(&expected));
        assert!(message(&positions, &normals).is_empty());
    }

    #[test]
    fn weight_matches_exp() {
        for k in 0..=100_000 {
            let r2 = k as f64 * 1e-3;
            let exact = (-r2).exp();
            assert!((weight(r2) - exact).abs() <= 1e-8 * exact, "{r2}");
        }
    }
}
