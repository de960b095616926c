//! Neighbour queries over a fixed point set — a thin layer over kiddo's immutable k-d tree
//! ([`PointIndex`]: nearest, k nearest, any radius) and a uniform cell grid ([`CellGrid`]:
//! fixed-radius queries without allocation, the hot loop of the MLS fits) — and Morton
//! (Z-order) sorting, which keeps neighbouring points close in memory.
//!
//! All distances given to and returned by this module are Euclidean distances in model
//! units (not squared), so callers never have to remember kiddo's metric convention.

use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};
use std::num::NonZeroUsize;

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use nalgebra::{Point3, Vector3};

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

/// Points bucketed in cubic cells of one size, for fixed-radius neighbour queries that
/// allocate nothing. Points of a cell are stored contiguously; a query visits the cells
/// overlapping its ball in a fixed order and each cell's points in index order, so the
/// order of the neighbours (and any sum over them) is deterministic.
pub struct CellGrid {
    cell: f64,
    origin: Point3<f64>,
    /// Cell key → range in `points`/`ids`.
    cells: HashMap<u64, (u32, u32), BuildHasherDefault<CellKeyHasher>>,
    points: Vec<Point3<f64>>,
    ids: Vec<u32>,
}

impl CellGrid {
    /// Buckets `points` (finite, at most `u32::MAX`) in cells of side `cell` (> 0, model
    /// units). Queries are fastest for radii near `cell`.
    pub fn new(points: &[Point3<f64>], cell: f64) -> Self {
        let origin = points.iter().fold(
            Point3::origin() + Vector3::repeat(f64::INFINITY),
            |lo, p| lo.inf(p),
        );
        let origin = if points.is_empty() {
            Point3::origin()
        } else {
            origin
        };
        let mut grid = CellGrid {
            cell,
            origin,
            cells: HashMap::default(),
            points: Vec::with_capacity(points.len()),
            ids: Vec::with_capacity(points.len()),
        };
        let mut keyed: Vec<(u64, u32)> = points
            .iter()
            .enumerate()
            .map(|(i, p)| (grid.key(grid.coords(p)), i as u32))
            .collect();
        keyed.sort_unstable();
        let mut start = 0;
        while start < keyed.len() {
            let key = keyed[start].0;
            let end = start + keyed[start..].iter().take_while(|(k, _)| *k == key).count();
            grid.cells.insert(key, (start as u32, end as u32));
            for &(_, i) in &keyed[start..end] {
                grid.points.push(points[i as usize]);
                grid.ids.push(i);
            }
            start = end;
        }
        grid
    }

    /// Integer cell coordinates of `p` (clamped into the 21-bit range of a key).
    fn coords(&self, p: &Point3<f64>) -> [i64; 3] {
        let c = |v: f64, o: f64| (((v - o) / self.cell).floor()).clamp(-1.0, 2_097_150.0) as i64;
        [
            c(p.x, self.origin.x),
            c(p.y, self.origin.y),
            c(p.z, self.origin.z),
        ]
    }

    /// Packs cell coordinates (each in −1..2²¹−1) into one key.
    fn key(&self, c: [i64; 3]) -> u64 {
        let part = |v: i64| ((v + 1) as u64) & 0x1f_ffff;
        part(c[0]) | (part(c[1]) << 21) | (part(c[2]) << 42)
    }

    /// Calls `visit(index, squared_distance)` for every point within `radius` (inclusive)
    /// of `q`, where `index` is the point's index in the slice the grid was built from.
    pub fn for_each_within(&self, q: &Point3<f64>, radius: f64, mut visit: impl FnMut(u32, f64)) {
        if self.points.is_empty() || radius.is_nan() || radius < 0.0 {
            return;
        }
        let r2 = radius * radius;
        let lo = self.coords(&(q - Vector3::repeat(radius)));
        let hi = self.coords(&(q + Vector3::repeat(radius)));
        for z in lo[2]..=hi[2] {
            for y in lo[1]..=hi[1] {
                for x in lo[0]..=hi[0] {
                    let Some(&(start, end)) = self.cells.get(&self.key([x, y, z])) else {
                        continue;
                    };
                    for k in start as usize..end as usize {
                        let d2 = (self.points[k] - q).norm_squared();
                        if d2 <= r2 {
                            visit(self.ids[k], d2);
                        }
                    }
                }
            }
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
    if points.is_empty() {
        return Vec::new();
    }
    let mut lo = points[0];
    let mut hi = points[0];
    for p in points {
        lo = lo.inf(p);
        hi = hi.sup(p);
    }
    let extent = (hi - lo).max().max(f64::MIN_POSITIVE);
    let cells = ((1u64 << 21) - 1) as f64;
    let code = |p: &Point3<f64>| {
        let q = |v: f64, l: f64| (((v - l) / extent * cells).clamp(0.0, cells)) as u64;
        spread_bits(q(p.x, lo.x))
            | (spread_bits(q(p.y, lo.y)) << 1)
            | (spread_bits(q(p.z, lo.z)) << 2)
    };
    let mut keyed: Vec<(u64, u32)> = points
        .iter()
        .enumerate()
        .map(|(i, p)| (code(p), i as u32))
        .collect();
    keyed.sort_unstable();
    keyed.into_iter().map(|(_, i)| i).collect()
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
        for cell in [0.05, 0.2, 1.0] {
            let grid = CellGrid::new(&points, cell);
            for q in [Point3::new(0.1, 0.2, 0.0), Point3::new(-1.0, 1.0, 0.4)] {
                for r in [0.0, 0.1, 0.3, 2.5] {
                    let mut got = Vec::new();
                    grid.for_each_within(&q, r, |i, d2| {
                        assert!((d2 - (points[i as usize] - q).norm_squared()).abs() < 1e-12);
                        got.push(i);
                    });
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
}
