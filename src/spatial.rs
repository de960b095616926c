//! Neighbour queries over a fixed point set (a thin layer over kiddo's immutable k-d tree)
//! and Morton (Z-order) sorting, which keeps neighbouring points close in memory.
//!
//! All distances given to and returned by this module are Euclidean distances in model
//! units (not squared), so callers never have to remember kiddo's metric convention.

use std::num::NonZeroUsize;

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use nalgebra::Point3;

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
        if self.len == 0 || !(radius >= 0.0) {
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
