//! Neighbour queries over a fixed point set — a thin layer over kiddo's immutable k-d tree
//! ([`PointIndex`]: nearest, k nearest, any radius) and a uniform cell grid ([`CellGrid`]:
//! fixed-radius queries into a reused buffer, the hot loop of the MLS fits) — and Morton
//! (Z-order) sorting, which keeps neighbouring points close in memory.
//!
//! All distances given to and returned by this module are Euclidean distances in model
//! units (not squared), so callers never have to remember kiddo's metric convention.

use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};
use std::num::NonZeroUsize;
use std::sync::atomic::{AtomicU64, Ordering};

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use nalgebra::{Point3, Vector3};

use crate::error::Result;
use crate::progress::Progress;

/// A neighbour found by a query: the index of the point in the indexed slice and its
/// Euclidean distance to the query point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Neighbour {
    /// Index into the slice the index was built from.
    pub index: u32,
    /// Euclidean distance to the query point, in model units.
    pub distance: f64,
}

/// A static k-d tree over a set of 3D points.
pub struct PointIndex {
    tree: ImmutableKdTree<f64, 3>,
    len: usize,
}

impl PointIndex {
    /// Builds the index. Points must be finite; `points.len()` must fit in `u32`.
    pub fn new(points: &[Point3<f64>]) -> Self {
        let coords: Vec<[f64; 3]> = points.iter().map(|p| [p.x, p.y, p.z]).collect();
        // Construction only fails for inputs that cannot be indexed by u32 items, which the
        // surface constructors reject before any index is built.
        let tree = ImmutableKdTree::new_from_slice(&coords)
            .expect("point count fits the k-d tree's u32 item type");
        Self {
            tree,
            len: points.len(),
        }
    }

    /// Number of indexed points.
    pub fn len(&self) -> usize {
        self.len
    }

    /// True when no point is indexed.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The nearest indexed point, or `None` for an empty index.
    pub fn nearest(&self, q: &Point3<f64>) -> Option<Neighbour> {
        if self.len == 0 {
            return None;
        }
        let r = self
            .tree
            .query(&[q.x, q.y, q.z])
            .nearest_one::<SquaredEuclidean<f64>>()
            .execute();
        Some(Neighbour {
            index: r.item,
            distance: r.distance.sqrt(),
        })
    }

    /// The `k` nearest indexed points, nearest first (fewer when the index is smaller).
    pub fn nearest_k(&self, q: &Point3<f64>, k: usize) -> Vec<Neighbour> {
        let Some(k) = NonZeroUsize::new(k.min(self.len)) else {
            return Vec::new();
        };
        self.tree
            .query(&[q.x, q.y, q.z])
            .nearest_n::<SquaredEuclidean<f64>>(k)
            .execute()
            .into_iter()
            .map(|r| Neighbour {
                index: r.item,
                distance: r.distance.sqrt(),
            })
            .collect()
    }

    /// All indexed points within `radius` (inclusive) of `q`, in no particular order.
    pub fn within(&self, q: &Point3<f64>, radius: f64) -> Vec<Neighbour> {
        let mut out = Vec::new();
        self.within_into(q, radius, &mut out);
        out
    }

    /// Like [`PointIndex::within`], but fills `out` (cleared first) so hot loops can reuse
    /// one allocation. Results are sorted by index, so callers that sum over them get the
    /// same floating-point result whatever the tree's traversal order.
    pub fn within_into(&self, q: &Point3<f64>, radius: f64, out: &mut Vec<Neighbour>) {
        out.clear();
        if self.len == 0 || radius.is_nan() || radius < 0.0 {
            return;
        }
        let found = self
            .tree
            .query(&[q.x, q.y, q.z])
            .within::<SquaredEuclidean<f64>>(radius * radius)
            .unsorted()
            .execute();
        out.extend(found.into_iter().map(|r| Neighbour {
            index: r.item,
            distance: r.distance.sqrt(),
        }));
        out.sort_unstable_by_key(|n| n.index);
    }
}

/// A cheap hasher for integer cell keys (one multiply; keys are already well mixed by
/// [`CellGrid`]'s packing).
#[derive(Default)]
struct CellKeyHasher(u64);

impl Hasher for CellKeyHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 = (self.0 ^ u64::from(b)).wrapping_mul(0x100_0000_01b3);
        }
    }
    fn write_u64(&mut self, k: u64) {
        self.0 = (k ^ (k >> 29)).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    }
}

/// Points bucketed in cubic cells of one size, for fixed-radius neighbour queries into a
/// reused buffer. Points are stored row after row of cells (a row: the cells of one y, z
/// coordinate pair), each row's cells by x and each cell's points in slice order, so the
/// cells of a row that a query overlaps hold one contiguous run of points. A row index
/// maps each row's (y, z) to its cells: a query looks up one row per (y, z) of its box and
/// visits the rows in a fixed order, so the order of the neighbours (and any sum over them)
/// is deterministic.
pub struct CellGrid {
    /// Unique among the grids of the process (for [`GridRuns`]).
    id: u64,
    cell: f64,
    origin: Point3<f64>,
    /// Row key (y, z cell coordinates) → range of the row's cells in `cell_x`.
    rows: HashMap<u64, (u32, u32), BuildHasherDefault<CellKeyHasher>>,
    /// x cell coordinate of every non-empty cell, rows one after the other, by x in a row.
    cell_x: Vec<u32>,
    /// Start of every cell's points, in the order of `cell_x`, and the point count last.
    cell_start: Vec<u32>,
    /// The points' coordinates, one array per axis (the distance test reads them in runs).
    xs: Vec<f64>,
    ys: Vec<f64>,
    zs: Vec<f64>,
    /// Index of every point in the slice the grid was built from.
    ids: Vec<u32>,
}

impl CellGrid {
    /// Buckets `points` (finite, at most `u32::MAX`) in cells of side `cell` (> 0, model
    /// units). Queries are fastest for radii near `cell`.
    pub fn new(points: &[Point3<f64>], cell: f64) -> Self {
        Self::with_progress(points, cell, &mut Progress::none())
            .expect("a sink without a callback never cancels")
    }

    /// [`CellGrid::new`], reporting progress (and checking for cancellation) every few
    /// milliseconds of work.
    pub fn with_progress(
        points: &[Point3<f64>],
        cell: f64,
        progress: &mut Progress,
    ) -> Result<Self> {
        let (lo, _) = bounding_box(points, &mut progress.sub(0.0, 0.1))?;
        let n = points.len();
        let mut grid = CellGrid {
            id: NEXT_GRID_ID.fetch_add(1, Ordering::Relaxed),
            cell,
            origin: lo,
            rows: HashMap::default(),
            cell_x: Vec::new(),
            cell_start: Vec::new(),
            xs: Vec::with_capacity(n),
            ys: Vec::with_capacity(n),
            zs: Vec::with_capacity(n),
            ids: Vec::with_capacity(n),
        };
        // Keyed by (row, x); the sort is stable, so a cell's points keep slice order.
        let mut keyed = Vec::with_capacity(n);
        for (c, chunk) in points.chunks(SORT_STEP).enumerate() {
            keyed.extend(chunk.iter().enumerate().map(|(k, p)| {
                let [x, y, z] = grid.coords(p);
                let key = (row_key(y, z) << 21) | u64::from(cell_part(x));
                (key, (c * SORT_STEP + k) as u32)
            }));
            progress.report(0.1 + 0.1 * (keyed.len() as f64 / n as f64))?;
        }
        let keyed = radix_sort(keyed, &mut progress.sub(0.2, 0.9))?;
        let mut row_start = 0;
        for (k, &(key, i)) in keyed.iter().enumerate() {
            if k == 0 || keyed[k - 1].0 != key {
                let cell = grid.cell_x.len() as u32;
                if k > 0 && keyed[k - 1].0 >> 21 != key >> 21 {
                    grid.rows.insert(keyed[k - 1].0 >> 21, (row_start, cell));
                    row_start = cell;
                }
                grid.cell_x.push((key & 0x1f_ffff) as u32);
                grid.cell_start.push(k as u32);
            }
            let p = &points[i as usize];
            grid.xs.push(p.x);
            grid.ys.push(p.y);
            grid.zs.push(p.z);
            grid.ids.push(i);
            if k % SORT_STEP == SORT_STEP - 1 {
                progress.report(0.9 + 0.1 * (k as f64 / n as f64))?;
            }
        }
        if let Some(&(key, _)) = keyed.last() {
            grid.rows
                .insert(key >> 21, (row_start, grid.cell_x.len() as u32));
        }
        grid.cell_start.push(n as u32);
        progress.report(1.0)?;
        Ok(grid)
    }

    /// Integer cell coordinates of `p` (clamped into the 21-bit range of a key).
    fn coords(&self, p: &Point3<f64>) -> [i64; 3] {
        // floor() is a library call on baseline x86-64 (no SSE4.1 rounding instruction):
        // truncation and a correction for negative fractions instead.
        let c = |v: f64, o: f64| {
            let x = ((v - o) / self.cell).clamp(-1.0, 2_097_150.0);
            let t = x as i64;
            t - i64::from(x < t as f64)
        };
        [
            c(p.x, self.origin.x),
            c(p.y, self.origin.y),
            c(p.z, self.origin.z),
        ]
    }

    /// Replaces the contents of `out` by the indices (into the slice the grid was built
    /// from) of the points within `radius` (inclusive) of `q`, in a deterministic order:
    /// rows of cells by z then y, each row's cells by x, each cell's points in slice order.
    /// `runs` keeps the runs of points of the query's box for the next query.
    pub fn indices_within(
        &self,
        q: &Point3<f64>,
        radius: f64,
        runs: &mut GridRuns,
        out: &mut Vec<u32>,
    ) {
        out.clear();
        if self.ids.is_empty() || radius.is_nan() || radius < 0.0 {
            return;
        }
        let lo = self.coords(&(q - Vector3::repeat(radius)));
        let hi = self.coords(&(q + Vector3::repeat(radius)));
        if (runs.grid, runs.lo, runs.hi) != (self.id, lo, hi) {
            self.find_runs(lo, hi, runs);
        }
        let r2 = radius * radius;
        for &(start, end) in &runs.runs {
            let run = start as usize..end as usize;
            // About two thirds of the candidates are outside, in no predictable pattern:
            // each is written and the length advanced only for those inside, without a
            // branch.
            let base = out.len();
            out.resize(base + run.len(), 0);
            let mut n = base;
            let (xs, ys, zs) = (
                &self.xs[run.clone()],
                &self.ys[run.clone()],
                &self.zs[run.clone()],
            );
            for (k, &id) in self.ids[run].iter().enumerate() {
                let (dx, dy, dz) = (xs[k] - q.x, ys[k] - q.y, zs[k] - q.z);
                out[n] = id;
                n += usize::from(dx * dx + dy * dy + dz * dz <= r2);
            }
            out.truncate(n);
        }
    }

    /// Sets `runs` to the runs of points of the cells from `lo` to `hi` (inclusive), one per
    /// row of cells.
    fn find_runs(&self, lo: [i64; 3], hi: [i64; 3], runs: &mut GridRuns) {
        runs.grid = self.id;
        runs.lo = lo;
        runs.hi = hi;
        runs.runs.clear();
        let (x_lo, x_hi) = (cell_part(lo[0]), cell_part(hi[0]));
        for z in lo[2]..=hi[2] {
            for y in lo[1]..=hi[1] {
                let Some(&(first, last)) = self.rows.get(&row_key(y, z)) else {
                    continue;
                };
                let row = &self.cell_x[first as usize..last as usize];
                let from = first as usize + row.partition_point(|&x| x < x_lo);
                let to = first as usize + row.partition_point(|&x| x <= x_hi);
                if from < to {
                    runs.runs.push((self.cell_start[from], self.cell_start[to]));
                }
            }
        }
    }
}

/// Source of [`CellGrid`] ids (0 is never one, so a default [`GridRuns`] matches no grid).
static NEXT_GRID_ID: AtomicU64 = AtomicU64::new(1);

/// The runs of points of the last box of cells a thread queried in a [`CellGrid`]: the
/// neighbouring points of a Morton-ordered sequence of queries mostly share their box,
/// whose rows then need not be looked up again.
#[derive(Debug, Default)]
pub struct GridRuns {
    /// Id of the grid the runs belong to.
    grid: u64,
    lo: [i64; 3],
    hi: [i64; 3],
    /// Ranges of points in the grid's storage, one per row of cells the box overlaps.
    runs: Vec<(u32, u32)>,
}

/// One cell coordinate (in −1..2²¹−1) as the unsigned 21-bit part of a key.
fn cell_part(v: i64) -> u32 {
    ((v + 1) as u32) & 0x1f_ffff
}

/// Packs the y and z cell coordinates of a row of cells into one key.
fn row_key(y: i64, z: i64) -> u64 {
    u64::from(cell_part(y)) | (u64::from(cell_part(z)) << 21)
}

/// Spreads the lower 21 bits of `v` so that there are two zero bits between each.
fn spread_bits(v: u64) -> u64 {
    let mut x = v & 0x1f_ffff;
    x = (x | (x << 32)) & 0x1f00000000ffff;
    x = (x | (x << 16)) & 0x1f0000ff0000ff;
    x = (x | (x << 8)) & 0x100f00f00f00f00f;
    x = (x | (x << 4)) & 0x10c30c30c30c30c3;
    x = (x | (x << 2)) & 0x1249249249249249;
    x
}

/// The permutation that sorts `points` along a Morton (Z-order) curve over their bounding
/// box: `order[k]` is the index of the k-th point in Z-order. Ties keep input order, so the
/// result is deterministic.
pub fn morton_order(points: &[Point3<f64>]) -> Vec<u32> {
    morton_order_with_progress(points, &mut Progress::none())
        .expect("a sink without a callback never cancels")
}

/// [`morton_order`], reporting progress (and checking for cancellation) every few
/// milliseconds of work.
pub fn morton_order_with_progress(
    points: &[Point3<f64>],
    progress: &mut Progress,
) -> Result<Vec<u32>> {
    let (lo, hi) = bounding_box(points, &mut progress.sub(0.0, 0.1))?;
    let extent = (hi - lo).max().max(f64::MIN_POSITIVE);
    let cells = ((1u64 << 21) - 1) as f64;
    let code = |p: &Point3<f64>| {
        let q = |v: f64, l: f64| (((v - l) / extent * cells).clamp(0.0, cells)) as u64;
        spread_bits(q(p.x, lo.x))
            | (spread_bits(q(p.y, lo.y)) << 1)
            | (spread_bits(q(p.z, lo.z)) << 2)
    };
    let mut keyed = Vec::with_capacity(points.len());
    for (c, chunk) in points.chunks(SORT_STEP).enumerate() {
        keyed.extend(
            chunk
                .iter()
                .enumerate()
                .map(|(k, p)| (code(p), (c * SORT_STEP + k) as u32)),
        );
        progress.report(0.1 + 0.2 * (keyed.len() as f64 / points.len() as f64))?;
    }
    let sorted = radix_sort(keyed, &mut progress.sub(0.3, 1.0))?;
    Ok(sorted.into_iter().map(|(_, i)| i).collect())
}

/// Elements the sorts and scans of this module process between two progress reports
/// (about a millisecond of work).
const SORT_STEP: usize = 1 << 16;

/// The component-wise minimum and maximum of `points` (the origin twice when empty).
fn bounding_box(
    points: &[Point3<f64>],
    progress: &mut Progress,
) -> Result<(Point3<f64>, Point3<f64>)> {
    let Some(first) = points.first() else {
        progress.report(1.0)?;
        return Ok((Point3::origin(), Point3::origin()));
    };
    let (mut lo, mut hi) = (*first, *first);
    for (c, chunk) in points.chunks(SORT_STEP).enumerate() {
        for p in chunk {
            lo = lo.inf(p);
            hi = hi.sup(p);
        }
        progress.report((c + 1) as f64 * SORT_STEP as f64 / points.len() as f64)?;
    }
    Ok((lo, hi))
}

/// Sorts `items` by key, stably (equal keys keep their order): a least-significant-digit
/// radix sort a byte at a time, skipping the bytes all keys share, in linear time and with
/// a progress report every [`SORT_STEP`] elements moved.
fn radix_sort(items: Vec<(u64, u32)>, progress: &mut Progress) -> Result<Vec<(u64, u32)>> {
    let mut counts = [[0usize; 256]; 8];
    for (c, chunk) in items.chunks(SORT_STEP).enumerate() {
        for &(key, _) in chunk {
            for (byte, count) in counts.iter_mut().enumerate() {
                count[(key >> (8 * byte)) as usize & 0xff] += 1;
            }
        }
        progress.report(0.2 * ((c + 1) * SORT_STEP) as f64 / items.len().max(1) as f64)?;
    }
    let passes: Vec<usize> = (0..8)
        .filter(|&byte| !counts[byte].contains(&items.len()))
        .collect();
    let mut src = items;
    let mut dst = vec![(0, 0); src.len()];
    for (pass, &byte) in passes.iter().enumerate() {
        let mut next = [0usize; 256];
        let mut sum = 0;
        for (slot, &count) in next.iter_mut().zip(&counts[byte]) {
            *slot = sum;
            sum += count;
        }
        for (c, chunk) in src.chunks(SORT_STEP).enumerate() {
            for &item in chunk {
                let digit = (item.0 >> (8 * byte)) as usize & 0xff;
                dst[next[digit]] = item;
                next[digit] += 1;
            }
            let moved = ((c + 1) * SORT_STEP) as f64 / src.len() as f64;
            progress.report(0.2 + 0.8 * (pass as f64 + moved.min(1.0)) / passes.len() as f64)?;
        }
        std::mem::swap(&mut src, &mut dst);
    }
    progress.report(1.0)?;
    Ok(src)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn brute_within(points: &[Point3<f64>], q: &Point3<f64>, r: f64) -> Vec<u32> {
        (0..points.len() as u32)
            .filter(|&i| (points[i as usize] - q).norm() <= r)
            .collect()
    }

    #[test]
    fn queries_match_brute_force() {
        let points: Vec<Point3<f64>> = (0..500)
            .map(|i| {
                let t = i as f64;
                Point3::new((t * 0.37).sin(), (t * 0.61).cos(), (t * 0.13).sin() * 0.5)
            })
            .collect();
        let index = PointIndex::new(&points);
        let q = Point3::new(0.1, 0.2, 0.0);
        let got: Vec<u32> = index.within(&q, 0.4).iter().map(|n| n.index).collect();
        assert_eq!(got, brute_within(&points, &q, 0.4));
        let knn = index.nearest_k(&q, 5);
        let mut by_dist: Vec<(f64, u32)> = points
            .iter()
            .enumerate()
            .map(|(i, p)| ((p - q).norm(), i as u32))
            .collect();
        by_dist.sort_by(|a, b| a.partial_cmp(b).unwrap());
        for (n, (d, i)) in knn.iter().zip(by_dist.iter()) {
            assert_eq!(n.index, *i);
            assert!((n.distance - d).abs() < 1e-12);
        }
        assert_eq!(index.nearest(&q).unwrap().index, by_dist[0].1);
    }

    #[test]
    fn cell_grid_matches_brute_force() {
        let points: Vec<Point3<f64>> = (0..2000)
            .map(|i| {
                let t = i as f64;
                Point3::new((t * 0.37).sin(), (t * 0.61).cos(), (t * 0.13).sin() * 0.5)
            })
            .collect();
        // One `GridRuns` for all grids and queries: reused runs must never be stale.
        let mut runs = GridRuns::default();
        for cell in [0.05, 0.2, 1.0] {
            let grid = CellGrid::new(&points, cell);
            for q in [Point3::new(0.1, 0.2, 0.0), Point3::new(-1.0, 1.0, 0.4)] {
                for r in [0.0, 0.1, 0.3, 2.5] {
                    let mut got = vec![7];
                    grid.indices_within(&q, r, &mut runs, &mut got);
                    got.sort_unstable();
                    assert_eq!(got, brute_within(&points, &q, r), "cell {cell} r {r}");
                }
            }
        }
    }

    #[test]
    fn morton_order_is_a_permutation_and_local() {
        let points: Vec<Point3<f64>> = (0..64)
            .map(|i| Point3::new((i % 8) as f64, (i / 8) as f64, 0.0))
            .collect();
        let order = morton_order(&points);
        let mut sorted = order.clone();
        sorted.sort_unstable();
        assert_eq!(sorted, (0..64).collect::<Vec<u32>>());
        // The first four points of a Z-order curve on a grid form a 2x2 block.
        let first: Vec<_> = order[..4].iter().map(|&i| points[i as usize]).collect();
        assert!(first.iter().all(|p| p.x <= 1.0 && p.y <= 1.0));
    }

    #[test]
    fn radix_sort_matches_a_stable_comparison_sort() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        // Few distinct keys (ties, whose order must be kept), keys spread over all 64 bits,
        // and keys sharing most bytes (skipped passes); more than one report step.
        for spread in [7u64, u64::MAX, 0xff_0000] {
            let items: Vec<(u64, u32)> = (0..3 * SORT_STEP as u32 + 17)
                .map(|i| (rng.random_range(0..=spread) & spread, i))
                .collect();
            let mut expected = items.clone();
            expected.sort_by_key(|&(key, _)| key);
            let sorted = radix_sort(items, &mut Progress::none()).unwrap();
            assert_eq!(sorted, expected, "spread {spread:x}");
        }
        assert_eq!(
            radix_sort(Vec::new(), &mut Progress::none()),
            Ok(Vec::new())
        );
    }

    #[test]
    fn sorts_report_and_cancel() {
        let points: Vec<Point3<f64>> = (0..4 * SORT_STEP)
            .map(|i| {
                let t = i as f64;
                Point3::new((t * 0.37).sin(), (t * 0.61).cos(), (t * 0.13).sin())
            })
            .collect();
        let mut reports = 0;
        let mut count = |_: crate::progress::Stage, _: f64| {
            reports += 1;
            true
        };
        let mut p = Progress::new(Some(&mut count), crate::progress::Stage::Curvature, None);
        let order = morton_order_with_progress(&points, &mut p).unwrap();
        assert_eq!(order, morton_order(&points));
        // At least one report per step of each scan and radix pass.
        assert!(reports >= 4 * 4, "{reports} reports");
        let mut stop = |_: crate::progress::Stage, f: f64| f < 0.5;
        let mut p = Progress::new(Some(&mut stop), crate::progress::Stage::Curvature, None);
        assert!(CellGrid::with_progress(&points, 0.1, &mut p).is_err());
    }
}
