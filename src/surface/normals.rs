//! Normals of point clouds without normals: PCA over the k nearest neighbours, oriented
//! consistently by propagation along a minimum spanning tree (Hoppe et al., "Surface
//! reconstruction from unorganized points", SIGGRAPH 1992).
//!
//! The tree spans each connected component of the topology graph with edge weights
//! `1 − |nᵢ·nⱼ|`, so orientation is passed along nearly parallel normals first. Each
//! component's root is its point farthest from the component's centroid, whose normal is
//! turned to point away from that centroid (outward for closed, star-like shapes and for
//! the outer rim of a torus).

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use nalgebra::{Matrix3, Point3, Vector3};

use super::TopologyGraph;
use crate::error::Result;
use crate::progress::{par_map, Progress};
use crate::spatial::PointIndex;

/// Unit PCA normals (direction of least variance of each point's `k` nearest neighbours,
/// itself included), not yet oriented.
pub(crate) fn pca_normals(
    positions: &[Point3<f64>],
    index: &PointIndex,
    k: usize,
    progress: &mut Progress,
) -> Result<Vec<Vector3<f64>>> {
    par_map(positions.len(), progress, |i| {
        let near = index.nearest_k(&positions[i], k);
        let n = near.len() as f64;
        let centroid = near.iter().fold(Vector3::zeros(), |s, nb| {
            s + positions[nb.index as usize].coords
        }) / n;
        let cov = near.iter().fold(Matrix3::zeros(), |s, nb| {
            let d = positions[nb.index as usize].coords - centroid;
            s + d * d.transpose()
        });
        let eigen = cov.symmetric_eigen();
        let smallest = eigen.eigenvalues.imin();
        eigen.eigenvectors.column(smallest).normalize()
    })
}

/// A tree edge candidate: weight, the vertex it reaches and the vertex it comes from;
/// the heap pops the lowest weight first (ties by vertex index, for determinism).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Edge {
    weight: f64,
    to: u32,
    from: u32,
}

impl Eq for Edge {}

impl Ord for Edge {
    fn cmp(&self, other: &Self) -> Ordering {
        other
            .weight
            .total_cmp(&self.weight)
            .then_with(|| other.to.cmp(&self.to))
            .then_with(|| other.from.cmp(&self.from))
    }
}

impl PartialOrd for Edge {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

/// Heap entries popped by the spanning tree between two progress reports (about 15 ms).
const REPORT_EVERY: usize = 1 << 13;
/// Points per progress report in the linear passes over all points (about 1 ms).
const SCAN_STEP: usize = 1 << 18;

/// Flips normals so that they agree along the minimum spanning tree of every component of
/// `graph` (Prim's algorithm), each component's root pointing away from its centroid.
pub(crate) fn orient(
    positions: &[Point3<f64>],
    normals: &mut [Vector3<f64>],
    graph: &TopologyGraph,
    progress: &mut Progress,
) -> Result<()> {
    let n = positions.len();
    let (count, label) = graph.components_with_progress(&mut progress.sub(0.0, 0.08))?;
    let mut sum = vec![Vector3::zeros(); count];
    let mut size = vec![0usize; count];
    for (i, (p, &c)) in positions.iter().zip(&label).enumerate() {
        if i.is_multiple_of(SCAN_STEP) {
            progress.report(0.08 + 0.01 * i as f64 / n as f64)?;
        }
        sum[c as usize] += p.coords;
        size[c as usize] += 1;
    }
    let centroid: Vec<Vector3<f64>> = sum.iter().zip(&size).map(|(s, &m)| s / m as f64).collect();
    let mut root = vec![u32::MAX; count];
    let mut farthest = vec![-1.0; count];
    for (i, (p, &c)) in positions.iter().zip(&label).enumerate() {
        if i.is_multiple_of(SCAN_STEP) {
            progress.report(0.09 + 0.01 * i as f64 / n as f64)?;
        }
        let d = (p.coords - centroid[c as usize]).norm_squared();
        if d > farthest[c as usize] {
            farthest[c as usize] = d;
            root[c as usize] = i as u32;
        }
    }
    let mut tree = progress.sub(0.1, 1.0);
    let mut in_tree = vec![false; n];
    let mut heap = BinaryHeap::new();
    let (mut reached, mut pops) = (0usize, 0usize);
    for (c, &r) in root.iter().enumerate() {
        let out = positions[r as usize].coords - centroid[c];
        if normals[r as usize].dot(&out) < 0.0 {
            normals[r as usize] = -normals[r as usize];
        }
        heap.push(Edge {
            weight: 0.0,
            to: r,
            from: r,
        });
        while let Some(Edge { to, from, .. }) = heap.pop() {
            // Counted per pop, not per point added: the stale entries left at the end of a
            // component take long enough to drain that cancellation must reach them too.
            pops += 1;
            if pops.is_multiple_of(REPORT_EVERY) {
                tree.report(reached as f64 / n as f64)?;
            }
            if in_tree[to as usize] {
                continue;
            }
            in_tree[to as usize] = true;
            if normals[to as usize].dot(&normals[from as usize]) < 0.0 {
                normals[to as usize] = -normals[to as usize];
            }
            let nt = normals[to as usize];
            for (w, _) in graph.neighbours(to) {
                if !in_tree[w as usize] {
                    heap.push(Edge {
                        weight: 1.0 - nt.dot(&normals[w as usize]).abs(),
                        to: w,
                        from: to,
                    });
                }
            }
            reached += 1;
        }
    }
    tree.report(1.0)
}
