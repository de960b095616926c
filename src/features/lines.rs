//! Crease classification and line shrinking (paper §4.1 "Classification", "Feature line
//! shrinking").

use nalgebra::{Point3, Vector3};

use super::{par_chunks, Context, FeatureOptions, POINT_CHUNK};
use crate::error::Result;
use crate::progress::Progress;
use crate::surface::{Dijkstra, TopologyGraph};

/// The shrunk feature-line points and the line graph over them.
pub(super) struct Lines {
    /// Sample index of each line point, ascending.
    pub samples: Vec<u32>,
    /// Shrunk position of each line point, model units.
    pub positions: Vec<Point3<f64>>,
    /// Unit surface normal at each shrunk position.
    pub normals: Vec<Vector3<f64>>,
    /// The topology graph induced on the line points (vertex `k` = line point `k`), edge
    /// lengths between the shrunk positions.
    pub graph: TopologyGraph,
}

/// Classifies the samples by crease measure and shrinks the candidate bands onto lines:
/// ridges (κ1 > 0) for `ridges`, valleys (κ1 < 0) otherwise.
pub(super) fn extract(
    ctx: &Context,
    opts: &FeatureOptions,
    ridges: bool,
    progress: &mut Progress,
) -> Result<Lines> {
    let surface = ctx.surface;
    let samples = classify(ctx, opts, ridges);
    let mut positions: Vec<Point3<f64>> = samples
        .iter()
        .map(|&i| surface.positions[i as usize])
        .collect();
    let mut normals: Vec<Vector3<f64>> = samples
        .iter()
        .map(|&i| ctx.curvature[i as usize].normal)
        .collect();
    if opts.shrink_iterations > 0 && !samples.is_empty() {
        let original = surface.topology.subgraph(&samples, &positions);
        let neighbourhoods = Neighbourhoods::find(
            &original,
            opts.shrink_radius * ctx.scale,
            &mut progress.sub(0.0, 0.3),
        )?;
        let steps = opts.shrink_iterations as f64;
        for it in 0..opts.shrink_iterations {
            let mut p = progress.sub(
                0.3 + 0.7 * it as f64 / steps,
                0.3 + 0.7 * (it + 1) as f64 / steps,
            );
            (positions, normals) = shrink_step(ctx, &positions, &normals, &neighbourhoods, &mut p)?;
        }
    }
    let graph = surface.topology.subgraph(&samples, &positions);
    progress.report(1.0)?;
    Ok(Lines {
        samples,
        positions,
        normals,
        graph,
    })
}

/// The line candidates of one kind, ascending, by hysteresis: the samples above
/// `crease_threshold` (ridges κ1 > 0 for `ridges`, valleys κ1 < 0 otherwise) in connected
/// pieces (over the topology graph) that reach `crease_seed_factor`·`crease_threshold`
/// somewhere.
fn classify(ctx: &Context, opts: &FeatureOptions, ridges: bool) -> Vec<u32> {
    let surface = ctx.surface;
    let weak: Vec<u32> = (0..surface.len() as u32)
        .filter(|&i| {
            let c = &ctx.curvature[i as usize];
            c.crease > opts.crease_threshold && (c.k1 > 0.0) == ridges
        })
        .collect();
    let positions: Vec<Point3<f64>> = weak
        .iter()
        .map(|&i| surface.positions[i as usize])
        .collect();
    let (count, label) = surface.topology.subgraph(&weak, &positions).components();
    let strong = opts.crease_seed_factor * opts.crease_threshold;
    let mut seeded = vec![false; count];
    for (&i, &l) in weak.iter().zip(&label) {
        seeded[l as usize] |= ctx.curvature[i as usize].crease > strong;
    }
    weak.iter()
        .zip(&label)
        .filter(|&(_, &l)| seeded[l as usize])
        .map(|(&i, _)| i)
        .collect()
}

/// For every line point, the line points within a graph distance (itself included), in
/// compressed rows.
struct Neighbourhoods {
    offsets: Vec<usize>,
    members: Vec<u32>,
}

impl Neighbourhoods {
    fn find(graph: &TopologyGraph, radius: f64, progress: &mut Progress) -> Result<Self> {
        let parts = par_chunks(graph.vertex_count(), POINT_CHUNK, progress, |range| {
            let mut dijkstra = Dijkstra::new(graph);
            let mut counts = Vec::with_capacity(range.len());
            let mut members = Vec::new();
            for v in range {
                dijkstra.run(&[v as u32], radius);
                counts.push(dijkstra.settled().len());
                members.extend_from_slice(dijkstra.settled());
            }
            (counts, members)
        })?;
        let mut offsets = vec![0];
        let mut members = Vec::new();
        for (counts, part) in parts {
            for c in counts {
                offsets.push(offsets.last().copied().unwrap_or(0) + c);
            }
            members.extend(part);
        }
        Ok(Neighbourhoods { offsets, members })
    }

    fn of(&self, v: usize) -> &[u32] {
        &self.members[self.offsets[v]..self.offsets[v + 1]]
    }
}

/// The new positions and normals after one shrinking step.
type Shrunk = (Vec<Point3<f64>>, Vec<Vector3<f64>>);

/// One shrinking step: every point to the centroid of its neighbourhood, projected onto the
/// MLS surface along its current normal (kept at the centroid, with its normal, when the
/// fit fails).
fn shrink_step(
    ctx: &Context,
    positions: &[Point3<f64>],
    normals: &[Vector3<f64>],
    neighbourhoods: &Neighbourhoods,
    progress: &mut Progress,
) -> Result<Shrunk> {
    let parts = par_chunks(positions.len(), POINT_CHUNK, progress, |range| {
        let mut buffer = Vec::new();
        range
            .map(|v| {
                let members = neighbourhoods.of(v);
                let sum = members.iter().fold(nalgebra::Vector3::zeros(), |acc, &w| {
                    acc + positions[w as usize].coords
                });
                let centroid = Point3::from(sum / members.len() as f64);
                ctx.mls
                    .project(&centroid, &normals[v], &mut buffer)
                    .unwrap_or((centroid, normals[v]))
            })
            .collect::<Vec<_>>()
    })?;
    Ok(parts.into_iter().flatten().unzip())
}
