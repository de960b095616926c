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
use std::ops::Range;
use std::sync::atomic::{AtomicU64, Ordering};

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use nalgebra::{Point3, Vector3};
use rayon::prelude::*;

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
///
/// Up to [`TREE_POINTS`] points are one kiddo tree over the slice as given. A larger set is
/// sorted along a Morton curve and cut, at octree cell boundaries, into runs of at most
/// [`TREE_POINTS`] points, one tree each, so that its build reports progress (and can be
/// cancelled) between trees: one tree over 4M points takes 0.4–1.5 s to build, one of
/// [`TREE_POINTS`] about 20 ms. A query visits the tree whose bounding box is nearest first,
/// then, bounded by what it found, the others whose box is within reach. The results are
/// those of one tree over all points except for the order of equal distances: with several
/// trees, [`PointIndex::nearest_k`] orders them by index and [`PointIndex::nearest`] returns
/// the lowest index among the trees' answers (which of several points tied at the k-th
/// distance a tree returns is kiddo's choice, fixed for a point set: results are
/// deterministic either way).
pub struct PointIndex {
    trees: Vec<Tree>,
    len: usize,
}

/// One tree of a [`PointIndex`], whose items are indices into the indexed slice, and its
/// points' bounding box.
struct Tree {
    kd: ImmutableKdTree<f64, 3>,
    lo: Point3<f64>,
    hi: Point3<f64>,
}

impl Tree {
    /// A tree over the points `points[i]` for every `i` of `ids` (at most [`TREE_POINTS`]),
    /// or, without `ids`, over the whole slice as given.
    fn new(points: &[Point3<f64>], ids: Option<&[u32]>) -> Self {
        let xyz = |p: &Point3<f64>| [p.x, p.y, p.z];
        // Construction only fails for more items than u32 holds.
        let fits = "a tree's point count fits u32";
        let (kd, (lo, hi)) = match ids {
            None => {
                let coords: Vec<[f64; 3]> = points.iter().map(xyz).collect();
                let kd = ImmutableKdTree::new_from_slice(&coords).expect(fits);
                (kd, bounds(coords.iter()))
            }
            Some(ids) => {
                let entries: Vec<(u32, [f64; 3])> =
                    ids.iter().map(|&i| (i, xyz(&points[i as usize]))).collect();
                let kd = ImmutableKdTree::new_from_entries(&entries).expect(fits);
                (kd, bounds(entries.iter().map(|e| &e.1)))
            }
        };
        Self { kd, lo, hi }
    }

    /// Squared distance from `q` to the bounding box (0 inside), lowered by [`BOX_SLACK`].
    fn reach(&self, q: &Point3<f64>) -> f64 {
        let outside = (self.lo - q).sup(&(q - self.hi)).sup(&Vector3::zeros());
        outside.norm_squared() * (1.0 - BOX_SLACK)
    }
}

/// The component-wise minimum and maximum of `coords` (infinities when empty).
fn bounds<'c>(coords: impl Iterator<Item = &'c [f64; 3]>) -> (Point3<f64>, Point3<f64>) {
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for c in coords {
        for axis in 0..3 {
            lo[axis] = lo[axis].min(c[axis]);
            hi[axis] = hi[axis].max(c[axis]);
        }
    }
    (lo.into(), hi.into())
}

/// Most points one tree of a [`PointIndex`] holds (2¹⁸): its build, 15–20 ms of one core
/// (`cargo run --release --example index_build`), is the longest a build goes without a
/// progress report. Sets up to this size are one tree, exactly as before the split.
pub const TREE_POINTS: usize = 1 << 18;

/// Relative slack on the squared distance from a query to a tree's bounding box, so that
/// rounding never skips a tree holding a point at the pruning distance.
const BOX_SLACK: f64 = 1e-9;

/// Octree levels of the Morton codes a [`PointIndex`] cuts its runs by (cells down to 2⁻¹⁰
/// of the extent; runs of equal codes beyond a tree's size are cut evenly): four radix
/// passes instead of eight.
const RUN_LEVELS: u32 = 10;

impl PointIndex {
    /// Builds the index. Points must be finite; `points.len()` must fit in `u32`.
    pub fn new(points: &[Point3<f64>]) -> Self {
        Self::with_progress(points, &mut Progress::none())
            .expect("a sink without a callback never cancels")
    }

    /// [`PointIndex::new`], reporting progress (and checking for cancellation) between
    /// trees; the trees between two reports (as many as the sink's pool has threads) are
    /// built in parallel.
    pub fn with_progress(points: &[Point3<f64>], progress: &mut Progress) -> Result<Self> {
        Self::with_tree_points(points, TREE_POINTS, progress)
    }

    /// [`PointIndex::with_progress`] with at most `tree_points` points per tree.
    fn with_tree_points(
        points: &[Point3<f64>],
        tree_points: usize,
        progress: &mut Progress,
    ) -> Result<Self> {
        if points.len() <= tree_points {
            let trees = vec![Tree::new(points, None)];
            progress.report(1.0)?;
            return Ok(Self {
                trees,
                len: points.len(),
            });
        }
        let sorted = morton_sorted(points, RUN_LEVELS, &mut progress.sub(0.0, 0.2))?;
        let mut runs = Vec::new();
        octree_runs(&sorted, 0..sorted.len(), RUN_LEVELS, tree_points, &mut runs);
        let ids: Vec<u32> = sorted.into_iter().map(|(_, i)| i).collect();
        let batch = progress.install(rayon::current_num_threads).max(1);
        let mut trees = Vec::with_capacity(runs.len());
        for batch in runs.chunks(batch) {
            let built: Vec<Tree> = progress.install(|| {
                batch
                    .par_iter()
                    .map(|run| Tree::new(points, Some(&ids[run.clone()])))
                    .collect()
            });
            trees.extend(built);
            progress.report(0.2 + 0.8 * trees.len() as f64 / runs.len() as f64)?;
        }
        Ok(Self {
            trees,
            len: points.len(),
        })
    }

    /// Number of indexed points.
    pub fn len(&self) -> usize {
        self.len
    }

    /// True when no point is indexed.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Calls `query(tree, reach)` on the tree whose bounding box is nearest to `q` with an
    /// infinite reach, then on every other tree whose box is within the reach (a squared
    /// distance) `query` last returned, with that reach.
    fn visit(&self, q: &Point3<f64>, mut query: impl FnMut(&Tree, f64) -> f64) {
        let first = if self.trees.len() == 1 {
            0
        } else {
            (0..self.trees.len())
                .map(|t| (self.trees[t].reach(q), t))
                .min_by(|a, b| a.0.total_cmp(&b.0))
                .map_or(0, |(_, t)| t)
        };
        let mut reach = query(&self.trees[first], f64::INFINITY);
        for (t, tree) in self.trees.iter().enumerate() {
            if t != first && tree.reach(q) <= reach {
                reach = query(tree, reach);
            }
        }
    }

    /// The nearest indexed point, or `None` for an empty index.
    pub fn nearest(&self, q: &Point3<f64>) -> Option<Neighbour> {
        if self.len == 0 {
            return None;
        }
        if self.trees.len() > 1 {
            return self.nearest_k(q, 1).first().copied();
        }
        let r = self.trees[0]
            .kd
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
        let mut found: Vec<Neighbour> = Vec::with_capacity(k.get());
        self.visit(q, |tree, reach| {
            let point = [q.x, q.y, q.z];
            let query = tree.kd.query(&point);
            let hits = if reach == f64::INFINITY {
                query.nearest_n::<SquaredEuclidean<f64>>(k).execute()
            } else {
                // Bounded: a tree whose points are all far costs little (kiddo explores
                // most of a tree whose points are all about equally far).
                query
                    .nearest_n::<SquaredEuclidean<f64>>(k)
                    .within(reach)
                    .execute()
            };
            found.extend(hits.into_iter().map(|r| Neighbour {
                index: r.item,
                distance: r.distance,
            }));
            if self.trees.len() > 1 {
                found.sort_unstable_by(|a, b| {
                    (a.distance.total_cmp(&b.distance)).then(a.index.cmp(&b.index))
                });
                found.truncate(k.get());
            }
            if found.len() == k.get() {
                found[k.get() - 1].distance
            } else {
                f64::INFINITY
            }
        });
        for n in &mut found {
            n.distance = n.distance.sqrt();
        }
        found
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
        self.visit_within(q, radius, |index, distance_sq| {
            out.push(Neighbour {
                index,
                distance: distance_sq.sqrt(),
            })
        });
        out.sort_unstable_by_key(|n| n.index);
    }

    /// The indices of [`PointIndex::within_into`]'s points, ascending, in `out` (cleared
    /// first): no distances, and a sort of plain integers (on the outlier test's ~230
    /// neighbours per point, the sort of whole neighbours was a sixth of its time).
    pub fn indices_within_into(&self, q: &Point3<f64>, radius: f64, out: &mut Vec<u32>) {
        out.clear();
        self.visit_within(q, radius, |index, _| out.push(index));
        out.sort_unstable();
    }

    /// Calls `found(index, squared distance)` for every indexed point within `radius`
    /// (inclusive) of `q`, in the trees' traversal order; none for a NaN or negative radius.
    fn visit_within(&self, q: &Point3<f64>, radius: f64, mut found: impl FnMut(u32, f64)) {
        if self.len == 0 || radius.is_nan() || radius < 0.0 {
            return;
        }
        let r2 = radius * radius;
        self.visit(q, |tree, _| {
            // Visited straight into the caller's buffer: collecting each tree's results
            // into a fresh vector first cost an allocation per query.
            tree.kd
                .query(&[q.x, q.y, q.z])
                .within::<SquaredEuclidean<f64>>(r2)
                .unsorted()
                .visit(|r| found(r.item, r.distance));
            r2
        });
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
    /// Row (y, z cell coordinates) → range of the row's cells in `cell_x`.
    rows: RowIndex,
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
        let bounds = bounding_box(points, &mut progress.sub(0.0, 0.05))?;
        Self::with_bounds(points, cell, bounds, progress)
    }

    /// [`CellGrid::with_progress`] for points whose [`bounding_box`] is `(lo, hi)`.
    pub(crate) fn with_bounds(
        points: &[Point3<f64>],
        cell: f64,
        (lo, hi): (Point3<f64>, Point3<f64>),
        progress: &mut Progress,
    ) -> Result<Self> {
        let n = points.len();
        let mut grid = CellGrid {
            id: NEXT_GRID_ID.fetch_add(1, Ordering::Relaxed),
            cell,
            origin: lo,
            rows: RowIndex::Sparse(HashMap::default()),
            cell_x: Vec::new(),
            cell_start: Vec::new(),
            xs: Vec::new(),
            ys: Vec::new(),
            zs: Vec::new(),
            ids: Vec::new(),
        };
        // Keyed by (z, y, x) cell parts packed in as many bits as the bounding box needs,
        // so the radix sort makes as few passes as the box allows (3 up to 2¹⁶ cells in
        // all); the sort is stable, so a cell's points keep slice order. The key and the
        // point's index share one word when they fit (half the bytes to sort and move: at
        // 1M points the sort was the grid's largest part).
        let bits = |v: i64| 64 - u64::from(cell_part(v)).leading_zeros();
        let [bx, by, bz] = grid.coords(&hi).map(bits);
        // Every point's y and z parts are below these.
        let [_, ny, nz] = grid.coords(&hi).map(|c| cell_part(c) + 1);
        let key = |i: usize| {
            let [x, y, z] = grid.coords(&points[i]);
            let row = u64::from(cell_part(y)) | (u64::from(cell_part(z)) << by);
            (row << bx) | u64::from(cell_part(x))
        };
        let index_bits = u64::BITS - (n as u64).leading_zeros();
        if bx + by + bz + index_bits <= u64::BITS {
            let keyed = par_map_cheap(n, &mut progress.sub(0.05, 0.15), |i| {
                (key(i) << index_bits) | i as u64
            })?;
            let sorted = radix_sort_by_key(
                keyed,
                |&word| word >> index_bits,
                &mut progress.sub(0.15, 0.75),
            )?;
            let mask = (1 << index_bits) - 1;
            grid.index_cells(
                &sorted,
                |&word| (word >> index_bits, (word & mask) as u32),
                (bx, by),
                (ny, nz),
                &mut progress.sub(0.75, 0.85),
            )?;
        } else {
            let keyed = par_map_cheap(n, &mut progress.sub(0.05, 0.15), |i| (key(i), i as u32))?;
            let sorted = radix_sort(keyed, &mut progress.sub(0.15, 0.75))?;
            grid.index_cells(
                &sorted,
                |&pair| pair,
                (bx, by),
                (ny, nz),
                &mut progress.sub(0.75, 0.85),
            )?;
        }
        // The points' coordinates in cell order, gathered in parallel in one pass: in
        // three, each point was read three times (from memory, at 1M points).
        let ids = &grid.ids;
        let ((xs, ys), zs) = par_collect_cheap(n, &mut progress.sub(0.85, 1.0), |k| {
            if let Some(&ahead) = ids.get(k + PREFETCH_AHEAD) {
                points.get(ahead as usize).map(prefetch);
            }
            let p = &points[ids[k] as usize];
            ((p.x, p.y), p.z)
        })?;
        (grid.xs, grid.ys, grid.zs) = (xs, ys, zs);
        Ok(grid)
    }

    /// Sets the rows, cells and point indices from the points' (cell key, index) pairs
    /// (`entry` unpacks them from `sorted`) sorted by key, the keys' x parts `bx` bits
    /// wide and their y parts `by`, every y part below `ny` and every z part below `nz`.
    fn index_cells<T: Sync>(
        &mut self,
        sorted: &[T],
        entry: impl Fn(&T) -> (u64, u32) + Sync,
        (bx, by): (u32, u32),
        (ny, nz): (u32, u32),
        progress: &mut Progress,
    ) -> Result<()> {
        let n = sorted.len();
        let row_of = |key: u64| {
            let row = key >> bx;
            ((row & ((1 << by) - 1)) as u32, (row >> by) as u32)
        };
        self.rows = RowIndex::new(ny, nz, n);
        let mut row_start = 0;
        let mut last = None;
        for (k, item) in sorted.iter().enumerate() {
            let (key, _) = entry(item);
            if last != Some(key) {
                let cell = self.cell_x.len() as u32;
                if let Some(last) = last.filter(|&last| last >> bx != key >> bx) {
                    self.rows.insert(row_of(last), (row_start, cell));
                    row_start = cell;
                }
                self.cell_x.push((key & ((1 << bx) - 1)) as u32);
                self.cell_start.push(k as u32);
                last = Some(key);
            }
            if k % SORT_STEP == SORT_STEP - 1 {
                progress.report(0.5 * (k as f64 / n as f64))?;
            }
        }
        if let Some(key) = last {
            let end = self.cell_x.len() as u32;
            self.rows.insert(row_of(key), (row_start, end));
        }
        self.cell_start.push(n as u32);
        self.ids = par_map_cheap(n, &mut progress.sub(0.5, 1.0), |k| entry(&sorted[k]).1)?;
        Ok(())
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
    #[inline(always)]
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
                let (first, last) = self.rows.get(cell_part(y), cell_part(z));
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

/// The rows of a [`CellGrid`] by the (y, z) parts ([`cell_part`]) of their cells: a table
/// over the grid's box when it has at most as many rows as points (one load per lookup; a
/// hash lookup missed the cache at 1M points), else a hash map of the non-empty rows.
enum RowIndex {
    /// Row (y, z) at `y + ny·z`, (0, 0) for an empty row.
    Dense {
        ny: u32,
        nz: u32,
        ranges: Vec<(u32, u32)>,
    },
    /// Row `y | z << 21`.
    Sparse(HashMap<u64, (u32, u32), BuildHasherDefault<CellKeyHasher>>),
}

impl RowIndex {
    /// An empty index for rows whose y parts are below `ny` and z parts below `nz`, of a grid
    /// of `points` points.
    fn new(ny: u32, nz: u32, points: usize) -> RowIndex {
        let cells = u64::from(ny) * u64::from(nz);
        if cells <= points.max(1 << 12) as u64 {
            RowIndex::Dense {
                ny,
                nz,
                ranges: vec![(0, 0); cells as usize],
            }
        } else {
            RowIndex::Sparse(HashMap::default())
        }
    }

    /// Sets the range of the cells of row (y, z) (parts within the bounds given to `new`).
    fn insert(&mut self, (y, z): (u32, u32), range: (u32, u32)) {
        match self {
            RowIndex::Dense { ny, ranges, .. } => ranges[(y + *ny * z) as usize] = range,
            RowIndex::Sparse(map) => {
                map.insert(u64::from(y) | (u64::from(z) << 21), range);
            }
        }
    }

    /// The range of the cells of row (y, z), empty when it has none.
    #[inline(always)]
    fn get(&self, y: u32, z: u32) -> (u32, u32) {
        match self {
            RowIndex::Dense { ny, nz, ranges } => {
                if y < *ny && z < *nz {
                    ranges[(y + *ny * z) as usize]
                } else {
                    (0, 0)
                }
            }
            RowIndex::Sparse(map) => map
                .get(&(u64::from(y) | (u64::from(z) << 21)))
                .copied()
                .unwrap_or((0, 0)),
        }
    }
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
    let sorted = morton_sorted(points, 21, progress)?;
    Ok(sorted.into_iter().map(|(_, i)| i).collect())
}

/// [`morton_order_with_progress`] for points whose [`bounding_box`] is `bounds`, `None` when
/// they are in Morton order already (a surface's samples). That is checked first, in
/// parallel and without storing the codes: at 1M points in order, computing and storing
/// the codes (16 MB) to compare them took half as long again (23 against 15 ms).
pub(crate) fn morton_permutation(
    points: &[Point3<f64>],
    bounds: (Point3<f64>, Point3<f64>),
    progress: &mut Progress,
) -> Result<Option<Vec<u32>>> {
    let code = morton_code(bounds, 21);
    if in_code_order(points, &code, &mut progress.sub(0.0, 0.2))? {
        progress.report(1.0)?;
        return Ok(None);
    }
    let keyed = par_map_cheap(points.len(), &mut progress.sub(0.2, 0.35), |i| {
        (code(&points[i]), i as u32)
    })?;
    let sorted = radix_sort(keyed, &mut progress.sub(0.35, 1.0))?;
    Ok(Some(sorted.into_iter().map(|(_, i)| i).collect()))
}

/// Points whose order [`in_code_order`] checks on one thread, in one work item.
const CHECK_CHUNK: usize = 1 << 13;

/// Whether `code` never decreases along `points`, checked in parallel (chunks compared with
/// the point before them), reporting after every [`SORT_STEP`] points.
fn in_code_order(
    points: &[Point3<f64>],
    code: &(impl Fn(&Point3<f64>) -> u64 + Sync),
    progress: &mut Progress,
) -> Result<bool> {
    let in_order = |range: Range<usize>| {
        let mut last = range.start.checked_sub(1).map_or(0, |i| code(&points[i]));
        points[range].iter().all(|p| {
            let c = code(p);
            let ordered = last <= c;
            last = c;
            ordered
        })
    };
    let n = points.len();
    if n < PARALLEL_FROM {
        let ordered = in_order(0..n);
        progress.report(1.0)?;
        return Ok(ordered);
    }
    for start in (0..n).step_by(SORT_STEP) {
        let end = (start + SORT_STEP).min(n);
        let chunks = (end - start).div_ceil(CHECK_CHUNK);
        let ordered = progress.install(|| {
            (0..chunks).into_par_iter().all(|c| {
                let from = start + c * CHECK_CHUNK;
                in_order(from..(from + CHECK_CHUNK).min(end))
            })
        });
        if !ordered {
            return Ok(false);
        }
        progress.report(end as f64 / n as f64)?;
    }
    Ok(true)
}

/// [`morton_order_with_progress`] by the top [`RUN_LEVELS`] octree levels (cells of 2⁻¹⁰ of
/// the extent, points in one cell in slice order): half the radix passes, and as local for
/// a sequence of queries.
pub(crate) fn coarse_morton_order(
    points: &[Point3<f64>],
    progress: &mut Progress,
) -> Result<Vec<u32>> {
    let sorted = morton_sorted(points, RUN_LEVELS, progress)?;
    Ok(sorted.into_iter().map(|(_, i)| i).collect())
}

/// The Morton code and slice index of every point, sorted by code, ties in slice order. The
/// codes are the top `levels` digits (octree levels, 3 bits each, at most 21) of the
/// 21-bit-per-axis codes over the bounding box's largest extent, so points sorted by the
/// full codes are sorted by fewer digits too; fewer digits sort in fewer passes. Points
/// already in order (a surface's samples) are not sorted again.
fn morton_sorted(
    points: &[Point3<f64>],
    levels: u32,
    progress: &mut Progress,
) -> Result<Vec<(u64, u32)>> {
    let bounds = bounding_box(points, &mut progress.sub(0.0, 0.1))?;
    let code = morton_code(bounds, levels);
    let keyed = par_map_cheap(points.len(), &mut progress.sub(0.1, 0.3), |i| {
        (code(&points[i]), i as u32)
    })?;
    if keyed.windows(2).all(|w| w[0].0 <= w[1].0) {
        progress.report(1.0)?;
        return Ok(keyed);
    }
    radix_sort(keyed, &mut progress.sub(0.3, 1.0))
}

/// The Morton code of a point in the box `(lo, hi)`: the top `levels` digits (octree levels,
/// 3 bits each, at most 21) of its 21-bit-per-axis code over the box's largest extent.
fn morton_code(
    (lo, hi): (Point3<f64>, Point3<f64>),
    levels: u32,
) -> impl Fn(&Point3<f64>) -> u64 + Sync {
    let extent = (hi - lo).max().max(f64::MIN_POSITIVE);
    let cells = ((1u64 << 21) - 1) as f64;
    let shift = 3 * (21 - levels.min(21));
    move |p: &Point3<f64>| {
        let q = |v: f64, l: f64| (((v - l) / extent * cells).clamp(0.0, cells)) as u64;
        (spread_bits(q(p.x, lo.x))
            | (spread_bits(q(p.y, lo.y)) << 1)
            | (spread_bits(q(p.z, lo.z)) << 2))
            >> shift
    }
}

/// Cuts `range` of the sorted Morton `codes`, whose codes share all digits (3 bits each)
/// above the lowest `level` ones, into runs of at most `max` codes, appended to `runs` in
/// order: a range that holds too many is split by its next digit into its (up to 8) octree
/// cells, and consecutive cells that fit together become one run, so that every run lies
/// in one cell of the parent and the runs' bounding boxes overlap little. Equal codes
/// beyond `max` (at level 0) are cut into runs of `max`.
fn octree_runs(
    codes: &[(u64, u32)],
    range: Range<usize>,
    level: u32,
    max: usize,
    runs: &mut Vec<Range<usize>>,
) {
    if range.len() <= max {
        runs.push(range);
        return;
    }
    if level == 0 {
        let end = range.end;
        runs.extend(range.step_by(max).map(|s| s..(s + max).min(end)));
        return;
    }
    let shift = 3 * (level - 1);
    let mut merged: Option<Range<usize>> = None;
    let mut start = range.start;
    for digit in 0..8 {
        let end = start + codes[start..range.end].partition_point(|c| (c.0 >> shift) & 7 <= digit);
        let cell = start..end;
        start = end;
        if cell.is_empty() {
            continue;
        }
        match &mut merged {
            Some(run) if run.len() + cell.len() <= max => run.end = cell.end,
            _ => {
                runs.extend(merged.take());
                if cell.len() <= max {
                    merged = Some(cell);
                } else {
                    octree_runs(codes, cell, level - 1, max, runs);
                }
            }
        }
    }
    runs.extend(merged);
}

/// Elements the sorts and scans of this module process between two progress reports
/// (about a millisecond of work).
const SORT_STEP: usize = 1 << 16;

/// Below this many elements [`par_map_cheap`] runs on the calling thread (the work, some
/// 50 µs, is not worth a hand-over to the pool).
const PARALLEL_FROM: usize = 1 << 14;

/// [`crate::progress::par_map`] for elements of a few nanoseconds each (copies, keys,
/// gathers): on the calling thread below [`PARALLEL_FROM`] elements, else in parallel in
/// pieces of [`SORT_STEP`], reporting (and checking for cancellation) after each. `par_map`
/// starts with small chunks, each a hand-over to the pool and back that costs more than
/// such work (25 of them for the five gathers of a 4k-point grid, 0.2 ms).
pub(crate) fn par_map_cheap<T, F>(n: usize, progress: &mut Progress, f: F) -> Result<Vec<T>>
where
    T: Send,
    F: Fn(usize) -> T + Sync,
{
    par_collect_cheap(n, progress, f)
}

/// A collection that [`par_collect_cheap`] allocates for all its elements before the first
/// piece: extended piece by piece from empty, a vector was reallocated about log₂(n / piece)
/// times, copying what it held (the per-vertex curvature of a 1M-point cloud went through
/// buffers of 6.5, 13, 26 and 52 MB before its 104 MB one, ~45 MB copied, ~4k more page
/// faults).
pub(crate) trait WithCapacity {
    /// An empty collection with room for `n` elements.
    fn with_capacity(n: usize) -> Self;
}

impl<T> WithCapacity for Vec<T> {
    fn with_capacity(n: usize) -> Self {
        Vec::with_capacity(n)
    }
}

impl<A: WithCapacity, B: WithCapacity> WithCapacity for (A, B) {
    fn with_capacity(n: usize) -> Self {
        (A::with_capacity(n), B::with_capacity(n))
    }
}

/// [`par_map_cheap`] into any collection, e.g. a pair of vectors from pairs of values.
pub(crate) fn par_collect_cheap<T, C, F>(n: usize, progress: &mut Progress, f: F) -> Result<C>
where
    T: Send,
    C: WithCapacity + Send + Extend<T> + ParallelExtend<T>,
    F: Fn(usize) -> T + Sync,
{
    let mut out = C::with_capacity(n);
    if n < PARALLEL_FROM {
        out.extend((0..n).map(f));
        progress.report(1.0)?;
        return Ok(out);
    }
    for start in (0..n).step_by(SORT_STEP) {
        let end = (start + SORT_STEP).min(n);
        progress.install(|| out.par_extend((start..end).into_par_iter().map(&f)));
        progress.report(end as f64 / n as f64)?;
    }
    progress.report(1.0)?;
    Ok(out)
}

/// How many elements ahead the gathers in random order prefetch what they will read.
/// Measured on a 1M-point cloud in random order: the gather of the curvature results for
/// its points 30% faster (16 ahead gained as much as 32, 8 a little less).
pub(crate) const PREFETCH_AHEAD: usize = 16;

/// Asks the processor to start loading the cache lines of `value` (a hint: no effect on
/// any result; nothing on other architectures).
#[inline(always)]
pub(crate) fn prefetch<T>(value: &T) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
        let start = (value as *const T).cast::<i8>();
        let size = std::mem::size_of::<T>();
        for offset in (0..size).step_by(64).chain(size.checked_sub(1)) {
            // SAFETY: SSE is part of the x86-64 baseline, `offset` is inside `value`, and a
            // prefetch never faults nor changes memory.
            unsafe { _mm_prefetch::<_MM_HINT_T0>(start.add(offset)) };
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = value;
}

/// The component-wise minimum and maximum of `points` (the origin twice when empty).
pub(crate) fn bounding_box(
    points: &[Point3<f64>],
    progress: &mut Progress,
) -> Result<(Point3<f64>, Point3<f64>)> {
    let (lo, hi, _) = finite_bounding_box(points, progress)?;
    Ok((lo, hi))
}

/// [`bounding_box`] and whether every coordinate of `points` is finite, in one pass: in
/// parallel (in `progress`'s pool) from [`PARALLEL_FROM`] points, in pieces of
/// [`CHECK_CHUNK`] (with pieces of [`SORT_STEP`], 20k points were one serial piece),
/// combined in order, so the result does not depend on the thread count; a report every
/// 16·[`SORT_STEP`] points. (Each pass over 1M points reads 24 MB from memory: a
/// finiteness check and a box one after the other cost twice that.)
pub(crate) fn finite_bounding_box(
    points: &[Point3<f64>],
    progress: &mut Progress,
) -> Result<(Point3<f64>, Point3<f64>, bool)> {
    let Some(&first) = points.first() else {
        progress.report(1.0)?;
        return Ok((Point3::origin(), Point3::origin(), true));
    };
    let piece = |chunk: &[Point3<f64>]| {
        let (mut lo, mut hi, mut finite) = (first, first, true);
        for p in chunk {
            lo = lo.inf(p);
            hi = hi.sup(p);
            finite &= p.coords.iter().all(|x| x.is_finite());
        }
        (lo, hi, finite)
    };
    let (mut lo, mut hi, mut finite) = (first, first, true);
    for (g, group) in points.chunks(16 * SORT_STEP).enumerate() {
        let pieces: Vec<_> = if group.len() < PARALLEL_FROM {
            vec![piece(group)]
        } else {
            progress.install(|| group.par_chunks(CHECK_CHUNK).map(piece).collect())
        };
        for (l, h, f) in pieces {
            lo = lo.inf(&l);
            hi = hi.sup(&h);
            finite &= f;
        }
        progress.report(((g + 1) * 16 * SORT_STEP) as f64 / points.len() as f64)?;
    }
    Ok((lo, hi, finite))
}

/// Sorts `items` by key, stably (equal keys keep their order); see [`radix_sort_by_key`].
pub(crate) fn radix_sort(
    items: Vec<(u64, u32)>,
    progress: &mut Progress,
) -> Result<Vec<(u64, u32)>> {
    radix_sort_by_key(items, |&(key, _)| key, progress)
}

/// Sorts `items` by `key`, stably (equal keys keep their order): a least-significant-digit
/// radix sort a byte at a time, skipping the bytes all keys share, in linear time and with
/// a progress report (a cancellation check) every [`SORT_STEP`] elements moved.
pub(crate) fn radix_sort_by_key<T: Copy + Default>(
    items: Vec<T>,
    key: impl Fn(&T) -> u64,
    progress: &mut Progress,
) -> Result<Vec<T>> {
    let mut counts = [[0usize; 256]; 8];
    for (c, chunk) in items.chunks(SORT_STEP).enumerate() {
        for item in chunk {
            let key = key(item);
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
    let mut dst = vec![T::default(); src.len()];
    for (pass, &byte) in passes.iter().enumerate() {
        let mut next = [0usize; 256];
        let mut sum = 0;
        for (slot, &count) in next.iter_mut().zip(&counts[byte]) {
            *slot = sum;
            sum += count;
        }
        for (c, chunk) in src.chunks(SORT_STEP).enumerate() {
            for &item in chunk {
                let digit = (key(&item) >> (8 * byte)) as usize & 0xff;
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
        let mut indices = vec![7];
        index.indices_within_into(&q, 0.4, &mut indices);
        assert_eq!(indices, got);
        for bad in [f64::NAN, -1.0] {
            index.indices_within_into(&q, bad, &mut indices);
            assert!(indices.is_empty() && index.within(&q, bad).is_empty());
        }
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

    /// `n` points of a wavy sheet over a grid of unit spacing, jittered by up to `jitter`
    /// (none: integer x, y and many equal distances), in a seeded random order.
    fn sheet(n: usize, jitter: f64, seed: u64) -> Vec<Point3<f64>> {
        use rand::seq::SliceRandom;
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let side = (n as f64).sqrt().ceil() as usize;
        let mut points: Vec<Point3<f64>> = (0..n)
            .map(|i| {
                let mut j = || jitter * (rng.random::<f64>() - 0.5);
                let (x, y) = ((i % side) as f64 + j(), (i / side) as f64 + j());
                Point3::new(x, y, if jitter > 0.0 { (x * 0.3).sin() } else { 0.0 })
            })
            .collect();
        points.shuffle(&mut rng);
        points
    }

    #[test]
    fn split_index_matches_one_tree() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        for (jitter, sorted) in [(0.4, false), (0.0, false), (0.4, true)] {
            let mut points = sheet(5000, jitter, 1);
            if sorted {
                // Already in Morton order (a surface's samples): no permutation is kept.
                points = morton_order(&points)
                    .iter()
                    .map(|&i| points[i as usize])
                    .collect();
            }
            let none = &mut Progress::none();
            let one = PointIndex::with_tree_points(&points, usize::MAX, none).unwrap();
            let split = PointIndex::with_tree_points(&points, 300, none).unwrap();
            let sizes: Vec<usize> = split.trees.iter().map(|t| t.kd.size()).collect();
            assert_eq!(one.trees.len(), 1);
            assert!(sizes.len() >= 17 && sizes.iter().all(|&n| (1..=300).contains(&n)));
            assert_eq!(sizes.iter().sum::<usize>(), points.len());
            let queries = (0..300).map(|i| {
                if i % 3 == 0 {
                    points[i]
                } else {
                    let mut c = || rng.random::<f64>() * 90.0 - 10.0;
                    Point3::new(c(), c(), c() * 0.02)
                }
            });
            for q in queries {
                let mut indices = Vec::new();
                for r in [0.0, 1.0, 3.5, 200.0] {
                    let within = one.within(&q, r);
                    assert_eq!(split.within(&q, r), within, "{q} {r}");
                    split.indices_within_into(&q, r, &mut indices);
                    assert!(
                        indices.iter().eq(within.iter().map(|n| &n.index)),
                        "{q} {r}"
                    );
                }
                let (a, b) = (one.nearest(&q).unwrap(), split.nearest(&q).unwrap());
                assert_eq!(a.distance, b.distance);
                assert_eq!((points[b.index as usize] - q).norm(), b.distance);
                // More than a tree holds: every tree is visited.
                for k in [1, 7, 40, 500] {
                    let (a, b) = (one.nearest_k(&q, k), split.nearest_k(&q, k));
                    let distances =
                        |v: &[Neighbour]| v.iter().map(|n| n.distance).collect::<Vec<_>>();
                    assert_eq!(distances(&a), distances(&b), "{q} {k}");
                    for w in b.windows(2) {
                        assert!(w[0].distance < w[1].distance || w[0].index < w[1].index);
                    }
                    if jitter > 0.0 {
                        // No equal distances: the same neighbours in the same order.
                        assert_eq!(a, b);
                    } else {
                        assert!(b
                            .iter()
                            .all(|n| (points[n.index as usize] - q).norm() == n.distance));
                    }
                }
            }
        }
        let empty = PointIndex::with_tree_points(&[], 300, &mut Progress::none()).unwrap();
        assert!(empty.is_empty() && empty.nearest(&Point3::origin()).is_none());
    }

    #[test]
    fn split_build_reports_and_cancels() {
        let points = sheet(5000, 0.4, 2);
        let mut reports = 0;
        let mut count = |_: crate::progress::Stage, _: f64| {
            reports += 1;
            true
        };
        let mut p = Progress::new(Some(&mut count), crate::progress::Stage::Samples, None);
        PointIndex::with_tree_points(&points, 300, &mut p).unwrap();
        // At least one report per tree (one thread in the test's global pool or more).
        let threads = rayon::current_num_threads();
        assert!(reports >= 17 / threads, "{reports} reports");
        let mut stop = |_: crate::progress::Stage, f: f64| f < 0.5;
        let mut p = Progress::new(Some(&mut stop), crate::progress::Stage::Samples, None);
        let built = PointIndex::with_tree_points(&points, 300, &mut p);
        assert!(matches!(built, Err(crate::error::Error::Cancelled)));
        // Trees built three at a time answer as those built one at a time.
        let build_in = |threads| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build();
            let stage = crate::progress::Stage::Samples;
            let mut p = Progress::new(None, stage, Some(pool.unwrap().into()));
            PointIndex::with_tree_points(&points, 300, &mut p).unwrap()
        };
        let (three, one) = (build_in(3), build_in(1));
        for q in points.iter().step_by(7) {
            assert_eq!(three.nearest_k(q, 9), one.nearest_k(q, 9));
        }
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
            // At most 41 × 21 rows: a table of them.
            assert!(matches!(grid.rows, RowIndex::Dense { .. }));
            for q in [Point3::new(0.1, 0.2, 0.0), Point3::new(-1.0, 1.0, 0.4)] {
                for r in [0.0, 0.1, 0.3, 2.5] {
                    let mut got = vec![7];
                    grid.indices_within(&q, r, &mut runs, &mut got);
                    assert_eq!(
                        got,
                        in_grid_order(&grid, &points, &q, r),
                        "cell {cell} r {r}"
                    );
                }
            }
        }
        // Cells so small that a key (57 bits) and a point index (11) do not fit one word:
        // the grid sorts (key, index) pairs instead, with the same order; its rows, far more
        // than the points, are hashed.
        let grid = CellGrid::new(&points, 2.0 / f64::from(1 << 19));
        assert!(matches!(grid.rows, RowIndex::Sparse(_)));
        for q in points.iter().step_by(97) {
            for r in [0.0, 1e-5, 3e-4] {
                let mut got = Vec::new();
                grid.indices_within(q, r, &mut runs, &mut got);
                assert_eq!(
                    got,
                    in_grid_order(&grid, &points, q, r),
                    "tiny cells, r {r}"
                );
            }
        }
    }

    /// The points within `r` of `q` by brute force, in the order the grid documents: by
    /// cell z, y, x, then index.
    fn in_grid_order(grid: &CellGrid, points: &[Point3<f64>], q: &Point3<f64>, r: f64) -> Vec<u32> {
        let mut found = brute_within(points, q, r);
        found.sort_by_key(|&i| {
            let [x, y, z] = grid.coords(&points[i as usize]);
            (z, y, x, i)
        });
        found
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
    fn morton_permutation_detects_points_in_order() {
        // Over PARALLEL_FROM points: checked in parallel chunks, each from the point before.
        let points: Vec<Point3<f64>> = (0..2 * SORT_STEP + 5)
            .map(|i| {
                let t = i as f64;
                Point3::new((t * 0.37).sin(), (t * 0.61).cos(), (t * 0.13).sin())
            })
            .collect();
        let none = &mut Progress::none();
        let bounds = bounding_box(&points, none).unwrap();
        let order = morton_order(&points);
        let sorted: Vec<Point3<f64>> = order.iter().map(|&i| points[i as usize]).collect();
        assert_eq!(morton_permutation(&sorted, bounds, none).unwrap(), None);
        assert_eq!(morton_permutation(&points, bounds, none), Ok(Some(order)));
        // Out of order only across a chunk boundary and across a report step's boundary.
        let code = morton_code(bounds, 21);
        for boundary in [CHECK_CHUNK, SORT_STEP] {
            let mut swapped = sorted.clone();
            assert!(code(&swapped[boundary - 1]) < code(&swapped[boundary]));
            swapped.swap(boundary - 1, boundary);
            let expected = morton_order(&swapped);
            assert_eq!(
                morton_permutation(&swapped, bounds, none),
                Ok(Some(expected))
            );
        }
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
