//! Geodesic distances between feature vertices, by one bounded Dijkstra run over the
//! surface's topology graph from every feature vertex (never all pairs of samples).

use rayon::prelude::*;

use crate::error::Result;
use crate::features::FeatureGraph;
use crate::progress::Progress;
use crate::surface::{Dijkstra, SampledSurface};

/// For every feature vertex, the feature vertices of the same scale within its radius and
/// their geodesic distances.
#[derive(Debug, Clone, Default)]
pub(super) struct Geodesics {
    /// Per vertex: (other vertex, distance in model units), ascending by vertex.
    rows: Vec<Vec<(u32, f32)>>,
}

impl Geodesics {
    /// Runs a Dijkstra bounded by `radius`·ε (ε = the vertex's scale) from every vertex of
    /// `graph`, in parallel.
    pub fn new(
        graph: &FeatureGraph,
        surface: &SampledSurface,
        radius: f64,
        progress: &mut Progress,
    ) -> Result<Self> {
        // (sample, vertex), sorted, to find the feature vertices at a settled sample.
        let mut at: Vec<(u32, u32)> = graph
            .vertices
            .iter()
            .enumerate()
            .map(|(i, v)| (v.sample, i as u32))
            .collect();
        at.sort_unstable();
        let n = graph.vertices.len();
        // One vertex per work item (a bounded Dijkstra can settle most of the surface): a
        // cancel waits for at most one run per thread. Each worker reuses one workspace.
        let rows = progress.polled(|ticker| {
            (0..n)
                .into_par_iter()
                .map_init(
                    || Dijkstra::new(&surface.topology),
                    |dijkstra, a| {
                        ticker.check()?;
                        let va = &graph.vertices[a];
                        dijkstra.run(&[va.sample], radius * va.scale);
                        let mut row: Vec<(u32, f32)> = Vec::new();
                        for &s in dijkstra.settled() {
                            let first = at.partition_point(|&(x, _)| x < s);
                            for &(_, b) in at[first..].iter().take_while(|&&(x, _)| x == s) {
                                if graph.vertices[b as usize].scale == va.scale {
                                    let d = dijkstra.distance(s).unwrap_or(f64::INFINITY);
                                    row.push((b, d as f32));
                                }
                            }
                        }
                        row.sort_unstable_by_key(|&(b, _)| b);
                        ticker.advance(1.0 / n as f64);
                        Ok(row)
                    },
                )
                .collect::<Result<Vec<_>>>()
        })??;
        Ok(Geodesics { rows })
    }

    /// The geodesic distance from `a` to `b` in model units, or `None` beyond `a`'s radius.
    pub fn distance(&self, a: u32, b: u32) -> Option<f64> {
        let row = &self.rows[a as usize];
        row.binary_search_by_key(&b, |&(v, _)| v)
            .ok()
            .map(|k| f64::from(row[k].1))
    }
}
