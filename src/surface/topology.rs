//! The topology graph (paper §4.1): each sample joined to its k nearest neighbours, edges
//! longer than a limit dropped (robustness to outliers), symmetrised by union.

use nalgebra::Point3;
use rayon::prelude::*;

use crate::error::{ensure_arg, Result};
use crate::progress::Progress;
use crate::spatial::PointIndex;

/// Marks an empty slot of a k-nearest-neighbour row.
const NONE: u32 = u32::MAX;
/// Samples processed between two progress reports (about 20 ms of k-NN queries on one
/// core, so a cancellation is seen quickly).
const BLOCK: usize = 1 << 12;

/// Symmetric k-nearest-neighbour graph over the samples, in compressed sparse rows.
///
/// Vertex `i`'s neighbours are sorted by index. An edge `i–j` exists when `j` is among the
/// k nearest samples of `i` or `i` among those of `j`, and `|p_i − p_j|` ≤ the edge limit.
/// Edge lengths are Euclidean, model units, stored as `f32` (relative error 6e-8, far below
/// any geodesic tolerance) to halve the graph's memory on large inputs.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TopologyGraph {
    /// `offsets[i]..offsets[i + 1]` is the range of vertex `i` in `targets` / `lengths`.
    offsets: Vec<usize>,
    targets: Vec<u32>,
    lengths: Vec<f32>,
}

impl TopologyGraph {
    /// Builds the graph over `positions` (indexed by `index`, built from the same points):
    /// `k` nearest neighbours per point, edges longer than `max_edge` (model units) dropped.
    /// Fails with `InvalidArgument` when `k` is 0, `Cancelled` when `progress` says so.
    pub fn build(
        positions: &[Point3<f64>],
        index: &PointIndex,
        k: usize,
        max_edge: f64,
        progress: &mut Progress,
    ) -> Result<Self> {
        ensure_arg(k > 0, || {
            "the topology graph needs k >= 1 neighbours".into()
        })?;
        let n = positions.len();
        // Filled block by block: the memory is touched (its pages faulted in, tens of ms for
        // the 96 MB of 2M points) between progress reports, not all before the first.
        let mut rows = Vec::with_capacity(n * k);
        let mut done = 0;
        progress.report(0.0)?;
        while done < n {
            let first = done;
            let start = rows.len();
            rows.resize(start + (n - first).min(BLOCK) * k, NONE);
            let block = &mut rows[start..];
            progress.install(|| {
                block.par_chunks_mut(k).enumerate().for_each(|(j, row)| {
                    let i = first + j;
                    let near = index.nearest_k(&positions[i], k + 1);
                    let kept = near
                        .iter()
                        .filter(|nb| nb.index as usize != i && nb.distance <= max_edge);
                    for (slot, nb) in row.iter_mut().zip(kept) {
                        *slot = nb.index;
                    }
                })
            });
            done += block.len() / k;
            progress.report(0.6 * done as f64 / n as f64)?;
        }
        Self::symmetrise(positions, &rows, k, &mut progress.sub(0.6, 1.0))
    }

    /// The union of the directed k-NN rows, as sorted CSR with edge lengths.
    fn symmetrise(
        positions: &[Point3<f64>],
        rows: &[u32],
        k: usize,
        progress: &mut Progress,
    ) -> Result<Self> {
        let n = positions.len();
        let row = |i: usize| {
            rows[i * k..(i + 1) * k]
                .iter()
                .copied()
                .filter(|&j| j != NONE)
        };
        // An edge i→j also appears as j→i unless i is already in j's row.
        let reverse_missing = |i: usize, j: u32| !row(j as usize).any(|x| x as usize == i);
        let mut degree = vec![0usize; n];
        for i in 0..n {
            if i % BLOCK == 0 {
                progress.report(0.4 * i as f64 / n as f64)?;
            }
            for j in row(i) {
                degree[i] += 1;
                if reverse_missing(i, j) {
                    degree[j as usize] += 1;
                }
            }
        }
        let mut offsets = Vec::with_capacity(n + 1);
        offsets.push(0);
        for d in &degree {
            offsets.push(offsets.last().copied().unwrap_or(0) + d);
        }
        let mut cursor = offsets[..n].to_vec();
        let mut targets = vec![0u32; offsets[n]];
        for i in 0..n {
            if i % BLOCK == 0 {
                progress.report(0.4 + 0.4 * i as f64 / n as f64)?;
            }
            for j in row(i) {
                targets[cursor[i]] = j;
                cursor[i] += 1;
                if reverse_missing(i, j) {
                    targets[cursor[j as usize]] = i as u32;
                    cursor[j as usize] += 1;
                }
            }
        }
        // Sort each row and fill in its edge lengths, in parallel, block by block.
        let mut lengths = vec![0f32; targets.len()];
        for first in (0..n).step_by(BLOCK) {
            let end = (first + BLOCK).min(n);
            let span = offsets[first]..offsets[end];
            let (mut t_rest, mut l_rest) = (&mut targets[span.clone()], &mut lengths[span]);
            let mut block = Vec::with_capacity(end - first);
            for (i, &d) in (first..end).zip(&degree[first..end]) {
                let (t, t_tail) = t_rest.split_at_mut(d);
                let (l, l_tail) = l_rest.split_at_mut(d);
                block.push((i, t, l));
                (t_rest, l_rest) = (t_tail, l_tail);
            }
            progress.install(|| {
                block.par_iter_mut().for_each(|(i, t, l)| {
                    t.sort_unstable();
                    for (len, &j) in l.iter_mut().zip(t.iter()) {
                        *len = (positions[*i] - positions[j as usize]).norm() as f32;
                    }
                })
            });
            progress.report(0.8 + 0.2 * end as f64 / n as f64)?;
        }
        Ok(TopologyGraph {
            offsets,
            targets,
            lengths,
        })
    }

    /// The subgraph induced by `vertices` (ascending or not; duplicates not allowed), with
    /// its vertices renumbered `0..vertices.len()` in the given order and edge lengths
    /// recomputed from `positions` (one per entry of `vertices`, model units) — e.g. the
    /// feature-line points after they have been moved.
    pub fn subgraph(&self, vertices: &[u32], positions: &[Point3<f64>]) -> TopologyGraph {
        assert_eq!(
            vertices.len(),
            positions.len(),
            "one position per kept vertex"
        );
        let mut local = vec![NONE; self.vertex_count()];
        for (k, &v) in vertices.iter().enumerate() {
            local[v as usize] = k as u32;
        }
        let mut offsets = Vec::with_capacity(vertices.len() + 1);
        offsets.push(0);
        let mut targets = Vec::new();
        let mut lengths = Vec::new();
        for (k, &v) in vertices.iter().enumerate() {
            let start = targets.len();
            targets.extend(
                self.neighbours(v)
                    .map(|(w, _)| local[w as usize])
                    .filter(|&w| w != NONE),
            );
            targets[start..].sort_unstable();
            lengths.extend(
                targets[start..]
                    .iter()
                    .map(|&w| (positions[k] - positions[w as usize]).norm() as f32),
            );
            offsets.push(targets.len());
        }
        TopologyGraph {
            offsets,
            targets,
            lengths,
        }
    }

    /// This graph plus the undirected edges `extra` (vertex pairs; pairs already joined are
    /// not duplicated), with every edge length recomputed from `positions` (one per vertex,
    /// model units).
    pub fn with_edges(&self, extra: &[[u32; 2]], positions: &[Point3<f64>]) -> TopologyGraph {
        let n = self.vertex_count();
        assert_eq!(n, positions.len(), "one position per vertex");
        let mut pairs: Vec<(u32, u32)> = (0..n as u32)
            .flat_map(|v| self.neighbours(v).map(move |(w, _)| (v, w)))
            .chain(extra.iter().flat_map(|&[a, b]| [(a, b), (b, a)]))
            .filter(|&(a, b)| a != b)
            .collect();
        pairs.sort_unstable();
        pairs.dedup();
        let mut offsets = vec![0usize; n + 1];
        for &(a, _) in &pairs {
            offsets[a as usize + 1] += 1;
        }
        for i in 0..n {
            offsets[i + 1] += offsets[i];
        }
        TopologyGraph {
            offsets,
            lengths: pairs
                .iter()
                .map(|&(a, b)| (positions[a as usize] - positions[b as usize]).norm() as f32)
                .collect(),
            targets: pairs.into_iter().map(|(_, b)| b).collect(),
        }
    }

    /// Number of vertices (samples).
    pub fn vertex_count(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }

    /// Number of undirected edges.
    pub fn edge_count(&self) -> usize {
        self.targets.len() / 2
    }

    /// Number of neighbours of vertex `i`.
    pub fn degree(&self, i: u32) -> usize {
        let i = i as usize;
        self.offsets[i + 1] - self.offsets[i]
    }

    /// The neighbours of vertex `i` with the edge lengths (model units), by ascending index.
    pub fn neighbours(&self, i: u32) -> impl ExactSizeIterator<Item = (u32, f64)> + '_ {
        let range = self.offsets[i as usize]..self.offsets[i as usize + 1];
        self.targets[range.clone()]
            .iter()
            .zip(&self.lengths[range])
            .map(|(&j, &l)| (j, f64::from(l)))
    }

    /// Connected components: `(count, label per vertex)`, labels numbered in order of each
    /// component's smallest vertex.
    pub fn components(&self) -> (usize, Vec<u32>) {
        self.components_with_progress(&mut Progress::none())
            .expect("a sink without a callback never cancels")
    }

    /// [`TopologyGraph::components`], reporting progress (and checking for cancellation)
    /// every 2¹⁵ vertices labelled (a few milliseconds).
    pub fn components_with_progress(&self, progress: &mut Progress) -> Result<(usize, Vec<u32>)> {
        let n = self.vertex_count();
        let mut label = vec![NONE; n];
        let mut count = 0u32;
        let mut labelled = 0usize;
        let mut stack = Vec::new();
        progress.report(0.0)?;
        for start in 0..n {
            if label[start] != NONE {
                continue;
            }
            label[start] = count;
            stack.push(start as u32);
            while let Some(v) = stack.pop() {
                labelled += 1;
                if labelled.is_multiple_of(LABEL_STEP) {
                    progress.report(labelled as f64 / n as f64)?;
                }
                for (w, _) in self.neighbours(v) {
                    if label[w as usize] == NONE {
                        label[w as usize] = count;
                        stack.push(w);
                    }
                }
            }
            count += 1;
        }
        progress.report(1.0)?;
        Ok((count as usize, label))
    }
}

/// Vertices labelled by [`TopologyGraph::components_with_progress`] between two progress
/// reports (each visits its dozen or so neighbours).
const LABEL_STEP: usize = 1 << 15;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn subgraph_keeps_induced_edges_with_new_lengths() {
        // A path 0–1–2–3 on the x axis (k = 1 neighbours suffice for a path of unit steps).
        let points: Vec<Point3<f64>> = (0..4).map(|i| Point3::new(i as f64, 0.0, 0.0)).collect();
        let index = PointIndex::new(&points);
        let g = TopologyGraph::build(&points, &index, 2, 1.5, &mut Progress::none()).unwrap();
        let moved = [Point3::new(3.0, 0.0, 0.0), Point3::new(1.0, 0.0, 0.0)];
        let s = g.subgraph(&[2, 1], &moved);
        assert_eq!(s.vertex_count(), 2);
        assert_eq!(s.edge_count(), 1);
        let n: Vec<(u32, f64)> = s.neighbours(0).collect();
        assert_eq!(n, vec![(1, 2.0)]);
    }

    #[test]
    fn components_report_and_cancel() {
        // Three pieces along the x axis: 0–1–2, 10–11 and 20 (edges longer than 1.5 dropped).
        let xs = [0.0, 1.0, 2.0, 10.0, 11.0, 20.0];
        let points: Vec<Point3<f64>> = xs.iter().map(|&x| Point3::new(x, 0.0, 0.0)).collect();
        let index = PointIndex::new(&points);
        let g = TopologyGraph::build(&points, &index, 2, 1.5, &mut Progress::none()).unwrap();
        assert_eq!(g.components(), (3, vec![0, 0, 0, 1, 1, 2]));
        let mut seen = Vec::new();
        let mut record = |_: crate::progress::Stage, f: f64| {
            seen.push(f);
            true
        };
        let stage = crate::progress::Stage::Samples;
        let mut p = Progress::new(Some(&mut record), stage, None);
        assert_eq!(g.components_with_progress(&mut p), Ok(g.components()));
        assert_eq!(seen, vec![0.0, 1.0]);
        let mut stop = |_: crate::progress::Stage, _: f64| false;
        let mut p = Progress::new(Some(&mut stop), stage, None);
        assert_eq!(
            g.components_with_progress(&mut p),
            Err(crate::error::Error::Cancelled)
        );
    }

    #[test]
    fn with_edges_adds_new_edges_once() {
        // The path 0–1–2–3 closed into a ring by 3–0; 1–2 is already there.
        let points: Vec<Point3<f64>> = (0..4).map(|i| Point3::new(i as f64, 0.0, 0.0)).collect();
        let index = PointIndex::new(&points);
        let g = TopologyGraph::build(&points, &index, 2, 1.5, &mut Progress::none()).unwrap();
        let ring = g.with_edges(&[[3, 0], [1, 2]], &points);
        assert_eq!((g.edge_count(), ring.edge_count()), (3, 4));
        let n: Vec<(u32, f64)> = ring.neighbours(0).collect();
        assert_eq!(n, vec![(1, 1.0), (3, 3.0)]);
        assert!((0..4).all(|v| ring.degree(v) == 2));
    }
}
