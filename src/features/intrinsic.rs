//! The intrinsic feature graph (paper §4.2): Gaussian-curvature peaks joined to their
//! nearest peaks by geodesic paths over the topology graph.

use super::annotate::Line;
use super::{annotate, par_chunks, Context, FeatureEdge, FeatureGraph, FeatureOptions};
use super::{FeatureVertex, VertexKind};
use crate::error::Result;
use crate::progress::Progress;
use crate::spatial::PointIndex;
use crate::surface::Dijkstra;

/// Peaks per parallel task (each task sets up one Dijkstra over the whole surface).
const PEAK_CHUNK: usize = 16;
/// The geodesic search around a peak reaches this multiple of the Euclidean distance to its
/// k-th nearest peak (geodesics are longer than chords; on a plate bent by 90° the ratio
/// is about 1.1).
const SEARCH_FACTOR: f64 = 2.0;

/// The intrinsic graph at the scale of `ctx`.
pub(super) fn graph(
    ctx: &Context,
    opts: &FeatureOptions,
    progress: &mut Progress,
) -> Result<FeatureGraph> {
    let surface = ctx.surface;
    let strength = |i: usize| ctx.curvature[i].gaussian.abs() * ctx.scale * ctx.scale;
    let candidates: Vec<u32> = (0..surface.len())
        .filter(|&i| strength(i) > opts.gaussian_threshold)
        .map(|i| i as u32)
        .collect();
    // Non-maximum suppression: the strongest candidate within the radius (ties: lower
    // sample index) survives.
    let radius = opts.peak_separation * ctx.scale;
    let keep = par_chunks(
        candidates.len(),
        4096,
        &mut progress.sub(0.0, 0.2),
        |range| {
            let mut buffer = Vec::new();
            range
                .map(|c| {
                    let i = candidates[c] as usize;
                    ctx.mls
                        .index
                        .within_into(&surface.positions[i], radius, &mut buffer);
                    buffer.iter().all(|nb| {
                        let j = nb.index as usize;
                        j == i
                            || (strength(j), std::cmp::Reverse(j))
                                < (strength(i), std::cmp::Reverse(i))
                    })
                })
                .collect::<Vec<bool>>()
        },
    )?;
    let peaks: Vec<u32> = candidates
        .iter()
        .zip(keep.into_iter().flatten())
        .filter_map(|(&i, k)| k.then_some(i))
        .collect();
    let vertices: Vec<FeatureVertex> = peaks
        .iter()
        .map(|&s| {
            let c = &ctx.curvature[s as usize];
            FeatureVertex {
                position: surface.positions[s as usize],
                sample: s,
                kind: VertexKind::Peak,
                sign: if c.gaussian > 0.0 { 1 } else { -1 },
                normal: c.normal,
                scale: ctx.scale,
            }
        })
        .collect();
    let edges = if peaks.len() < 2 {
        Vec::new()
    } else {
        nearest_peak_edges(ctx, opts, &peaks, &mut progress.sub(0.2, 1.0))?
    };
    progress.report(1.0)?;
    Ok(FeatureGraph {
        vertices,
        edges,
        line_points: Vec::new(),
        line_positions: Vec::new(),
    })
}

/// Edges from every peak to its `peak_neighbours` geodesically nearest peaks (each pair
/// once, oriented from the lower peak index, sorted).
fn nearest_peak_edges(
    ctx: &Context,
    opts: &FeatureOptions,
    peaks: &[u32],
    progress: &mut Progress,
) -> Result<Vec<FeatureEdge>> {
    let surface = ctx.surface;
    let mut peak_of = vec![u32::MAX; surface.len()];
    for (k, &s) in peaks.iter().enumerate() {
        peak_of[s as usize] = k as u32;
    }
    let positions: Vec<_> = peaks
        .iter()
        .map(|&s| surface.positions[s as usize])
        .collect();
    let index = PointIndex::new(&positions);
    let k = opts.peak_neighbours;
    let parts = par_chunks(peaks.len(), PEAK_CHUNK, progress, |range| {
        let mut dijkstra = Dijkstra::new(&surface.topology);
        let mut out = Vec::new();
        for a in range {
            let near = index.nearest_k(&positions[a], k + 1);
            let reach = near.last().map_or(0.0, |nb| nb.distance) * SEARCH_FACTOR;
            dijkstra.run(&[peaks[a]], reach);
            let found = dijkstra
                .settled()
                .iter()
                .map(|&s| peak_of[s as usize])
                .filter(|&b| b != u32::MAX && b as usize != a)
                .take(k);
            for b in found.collect::<Vec<_>>() {
                let target = peaks[b as usize];
                let mut path = dijkstra.path_to(target).expect("b was settled");
                let length = dijkstra.distance(target).expect("b was settled");
                let (lo, hi) = (a.min(b as usize) as u32, a.max(b as usize) as u32);
                if lo as usize != a {
                    path.reverse();
                }
                out.push((lo, hi, length, path));
            }
        }
        out
    })?;
    let mut pairs: Vec<(u32, u32, f64, Vec<u32>)> = parts.into_iter().flatten().collect();
    // A pair found from both ends keeps the copy of its lower end (stable sort; the parts
    // are in peak order whatever the thread count).
    pairs.sort_by_key(|x| (x.0, x.1));
    pairs.dedup_by(|x, y| (x.0, x.1) == (y.0, y.1));
    Ok(pairs
        .into_iter()
        .map(|(a, b, length, path)| {
            let line = Line {
                polyline: path
                    .iter()
                    .map(|&s| surface.positions[s as usize])
                    .collect(),
                normals: path
                    .iter()
                    .map(|&s| ctx.curvature[s as usize].normal)
                    .collect(),
                path,
            };
            annotate::edge(ctx, opts, [a, b], line, length)
        })
        .collect())
}
