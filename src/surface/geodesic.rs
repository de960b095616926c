//! Geodesic distances by Dijkstra's algorithm over the topology graph (paper §4.2, §5):
//! single source, multi source (every vertex also learns its nearest source, i.e. its
//! graph-Voronoi cell), bounded radius, an optional vertex filter (to run on a subgraph such
//! as the feature-line points), and path reconstruction.
//!
//! Distances are sums of Euclidean edge lengths along graph paths, so they overestimate the
//! true geodesic distance by the graph's zig-zag (a few percent on a 12-NN graph) and never
//! underestimate it by more than the chord/arc difference of one edge.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use super::TopologyGraph;

/// Marks "no vertex" in the per-vertex arrays.
const NONE: u32 = u32::MAX;

/// A heap entry: tentative distance and vertex, ordered so the heap pops the nearest first
/// (ties by lower vertex index, for determinism).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Entry {
    distance: f64,
    vertex: u32,
}

impl Eq for Entry {}

impl Ord for Entry {
    fn cmp(&self, other: &Self) -> Ordering {
        other
            .distance
            .total_cmp(&self.distance)
            .then_with(|| other.vertex.cmp(&self.vertex))
    }
}

impl PartialOrd for Entry {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

/// A reusable Dijkstra workspace over one graph. Each run resets only the vertices the
/// previous run touched, so many small bounded queries on a large graph cost only their own
/// neighbourhoods.
pub struct Dijkstra<'g> {
    graph: &'g TopologyGraph,
    distance: Vec<f64>,
    /// Index (into the run's `sources`) of the nearest source.
    source: Vec<u32>,
    /// Predecessor on a shortest path (`NONE` at sources).
    parent: Vec<u32>,
    /// Vertices given a tentative distance by the last run.
    touched: Vec<u32>,
    /// Vertices settled by the last run, in order of distance.
    settled: Vec<u32>,
    heap: BinaryHeap<Entry>,
}

impl<'g> Dijkstra<'g> {
    /// A workspace for `graph` (allocates three arrays of its vertex count once).
    pub fn new(graph: &'g TopologyGraph) -> Self {
        let n = graph.vertex_count();
        Dijkstra {
            graph,
            distance: vec![f64::INFINITY; n],
            source: vec![NONE; n],
            parent: vec![NONE; n],
            touched: Vec::new(),
            settled: Vec::new(),
            heap: BinaryHeap::new(),
        }
    }

    /// Runs from `sources` (distance 0 each; every one must be a vertex of the graph) and
    /// settles every vertex within `max_distance` (model units; `f64::INFINITY` for no
    /// bound). Duplicate sources keep the first index.
    pub fn run(&mut self, sources: &[u32], max_distance: f64) {
        self.run_filtered(sources, max_distance, |_| true);
    }

    /// Like [`Dijkstra::run`], but only walks through vertices for which `allowed` is true
    /// (sources are always allowed): distances are then those of the induced subgraph.
    pub fn run_filtered(
        &mut self,
        sources: &[u32],
        max_distance: f64,
        allowed: impl Fn(u32) -> bool,
    ) {
        self.run_until(sources, max_distance, allowed, |_| false);
    }

    /// The geodesic distance from `a` to `b`, or `None` when it exceeds `max_distance` or
    /// `b` is unreachable. Stops as soon as `b` is settled.
    pub fn distance_between(&mut self, a: u32, b: u32, max_distance: f64) -> Option<f64> {
        self.run_until(&[a], max_distance, |_| true, |v| v == b);
        self.distance(b)
    }

    fn run_until(
        &mut self,
        sources: &[u32],
        max_distance: f64,
        allowed: impl Fn(u32) -> bool,
        stop: impl Fn(u32) -> bool,
    ) {
        self.reset();
        for (k, &s) in sources.iter().enumerate() {
            if self.source[s as usize] == NONE {
                self.relax(s, 0.0, k as u32, NONE);
            }
        }
        while let Some(Entry { distance, vertex }) = self.heap.pop() {
            if distance > self.distance[vertex as usize] {
                continue; // stale entry
            }
            self.settled.push(vertex);
            if stop(vertex) {
                break;
            }
            let label = self.source[vertex as usize];
            for (w, length) in self.graph.neighbours(vertex) {
                let d = distance + length;
                if d < self.distance[w as usize] && d <= max_distance && allowed(w) {
                    self.relax(w, d, label, vertex);
                }
            }
        }
        self.heap.clear();
    }

    fn relax(&mut self, v: u32, d: f64, label: u32, parent: u32) {
        let i = v as usize;
        if self.distance[i].is_infinite() {
            self.touched.push(v);
        }
        self.distance[i] = d;
        self.source[i] = label;
        self.parent[i] = parent;
        self.heap.push(Entry {
            distance: d,
            vertex: v,
        });
    }

    fn reset(&mut self) {
        for &v in &self.touched {
            let i = v as usize;
            self.distance[i] = f64::INFINITY;
            self.source[i] = NONE;
            self.parent[i] = NONE;
        }
        self.touched.clear();
        self.settled.clear();
    }

    /// Distance of `v` from the nearest source after the last run, if `v` was settled.
    pub fn distance(&self, v: u32) -> Option<f64> {
        self.is_settled(v).then(|| self.distance[v as usize])
    }

    /// Index (into the last run's `sources`) of the source nearest to `v`, if `v` was
    /// settled: the graph-Voronoi label of `v`.
    pub fn nearest_source(&self, v: u32) -> Option<u32> {
        self.is_settled(v).then(|| self.source[v as usize])
    }

    /// Vertices settled by the last run, nearest first.
    pub fn settled(&self) -> &[u32] {
        &self.settled
    }

    /// The shortest path from the nearest source to `v` (both included), or `None` if `v`
    /// was not settled.
    pub fn path_to(&self, v: u32) -> Option<Vec<u32>> {
        if !self.is_settled(v) {
            return None;
        }
        let mut path = vec![v];
        let mut cur = v;
        while self.parent[cur as usize] != NONE {
            cur = self.parent[cur as usize];
            path.push(cur);
        }
        path.reverse();
        Some(path)
    }

    /// True when `v` was settled by the last run. A vertex with a finite tentative distance
    /// beyond the last popped one (after an early stop) does not count.
    fn is_settled(&self, v: u32) -> bool {
        let d = self.distance[v as usize];
        d.is_finite()
            && self
                .settled
                .last()
                .is_some_and(|&last| d <= self.distance[last as usize])
    }
}

/// Geodesic distance from `source` to every vertex (`f64::INFINITY` where unreachable).
pub fn geodesic_distances(graph: &TopologyGraph, source: u32) -> Vec<f64> {
    geodesic_voronoi(graph, &[source]).0
}

/// Multi-source distances and Voronoi labels: for every vertex, the distance to its nearest
/// source (`f64::INFINITY` where unreachable) and that source's index in `sources`
/// (`u32::MAX` where unreachable).
pub fn geodesic_voronoi(graph: &TopologyGraph, sources: &[u32]) -> (Vec<f64>, Vec<u32>) {
    let mut d = Dijkstra::new(graph);
    d.run(sources, f64::INFINITY);
    (d.distance, d.source)
}
