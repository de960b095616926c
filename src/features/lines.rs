//! Crease classification and line shrinking (paper §4.1 "Classification", "Feature line
//! shrinking").

use nalgebra::{Point3, Vector3};

use super::{par_chunks, Context, FeatureOptions, POINT_CHUNK};
use crate::error::Result;
use crate::progress::Progress;
use crate::spatial::PointIndex;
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

/// Classifies the samples by crease measure, bridges touching pieces ([`bridges`]) and
/// shrinks the candidate bands onto lines: ridges (κ1 > 0) for `ridges`, valleys (κ1 < 0)
/// otherwise.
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
    let mut graph = surface.topology.subgraph(&samples, &positions);
    if opts.bridge_distance > 0.0 && !samples.is_empty() {
        let eligible = long_pieces(&graph, &positions, opts.min_spur_length * ctx.scale);
        let extra = bridges(
            &graph,
            &positions,
            &eligible,
            opts.bridge_distance * ctx.scale,
            &mut progress.sub(0.0, 0.1),
        )?;
        graph = graph.with_edges(&extra, &positions);
    }
    if opts.shrink_iterations > 0 && !samples.is_empty() {
        let neighbourhoods = Neighbourhoods::find(
            &graph,
            opts.shrink_radius * ctx.scale,
            &mut progress.sub(0.1, 0.3),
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
    let identity: Vec<u32> = (0..samples.len() as u32).collect();
    let graph = graph.subgraph(&identity, &positions);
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

/// Bridges join line points at most this many times the bridge distance apart in space that
/// are farther apart than this along the line graph.
const BRIDGE_DETOUR: f64 = 4.0;

/// A bridge's ends must face each other: the line points within graph distance
/// [`FACING_RADIUS`]·`distance` of each end have their centroid at least
/// [`FACING_OFFSET`] times that radius behind the end, seen along the bridge. An end of a
/// line has it at half the radius, the corner of a right-angled bend at 0.35, a straight line
/// passing by at 0. At least one of the two must be a bend (its neighbourhood's rim, beyond
/// 3/4 of the radius, spans the radius: two arms at least 60° apart); two facing line ends
/// are left to gap closing, which joins them at their centroid.
const FACING_RADIUS: f64 = 2.0;
/// See [`FACING_RADIUS`] (0.2: bends sharper than about 130°).
const FACING_OFFSET: f64 = 0.2;

/// The bridges of the line graph `graph` over `positions` (model units): each `eligible`
/// line point joined to its nearest eligible line point within `distance` (model units)
/// that is farther than [`BRIDGE_DETOUR`]·`distance` from it along the graph (or not
/// connected to it) and faces it ([`FACING_RADIUS`]), as ascending pairs, sorted. An
/// X-junction whose centre the classification missed (the crease measure vanishes where two
/// crests cross) often comes out as two right-angled bends touching across the hole; the
/// bridges between their corners make it one junction again.
fn bridges(
    graph: &TopologyGraph,
    positions: &[Point3<f64>],
    eligible: &[bool],
    distance: f64,
    progress: &mut Progress,
) -> Result<Vec<[u32; 2]>> {
    let index = PointIndex::new(positions);
    let detour = BRIDGE_DETOUR * distance;
    let radius = FACING_RADIUS * distance;
    // Per line point: its offset from the centroid of its graph neighbourhood, and the
    // eligible points near it in space but not along the graph, nearest first.
    let parts = par_chunks(
        positions.len(),
        POINT_CHUNK,
        &mut progress.sub(0.0, 0.9),
        |range| {
            let mut dijkstra = Dijkstra::new(graph);
            let mut near = Vec::new();
            let mut offsets = Vec::with_capacity(range.len());
            let mut candidates = Vec::new();
            for u in range {
                let (mut offset, mut bend) = (Vector3::zeros(), false);
                if eligible[u] {
                    index.within_into(&positions[u], distance, &mut near);
                    near.retain(|nb| eligible[nb.index as usize] && nb.index as usize != u);
                } else {
                    near.clear();
                }
                if !near.is_empty() {
                    dijkstra.run(&[u as u32], detour);
                    // Settled nearest first: the neighbourhood is a prefix.
                    let settled = dijkstra.settled();
                    let count = settled
                        .iter()
                        .take_while(|&&w| dijkstra.distance(w).is_some_and(|d| d <= radius))
                        .count();
                    let close = &settled[..count];
                    let rim = close
                        .iter()
                        .filter(|&&w| dijkstra.distance(w).is_some_and(|d| d >= 0.75 * radius))
                        .map(|&w| positions[w as usize]);
                    bend = span(rim) >= radius;
                    let sum = close.iter().fold(Vector3::zeros(), |acc, &w| {
                        acc + positions[w as usize].coords
                    });
                    offset = positions[u].coords - sum / close.len() as f64;
                    near.sort_by(|a, b| {
                        a.distance
                            .total_cmp(&b.distance)
                            .then(a.index.cmp(&b.index))
                    });
                    candidates.extend(
                        near.iter()
                            .filter(|nb| dijkstra.distance(nb.index).is_none())
                            .map(|nb| (u as u32, nb.index)),
                    );
                }
                offsets.push((offset, bend));
            }
            (offsets, candidates)
        },
    )?;
    let mut offsets = Vec::with_capacity(positions.len());
    let mut candidates = Vec::new();
    for (o, c) in parts {
        offsets.extend(o);
        candidates.extend(c);
    }
    let faces = |u: u32, w: u32| {
        let d = (positions[w as usize] - positions[u as usize]).normalize();
        let ((a, bend_a), (b, bend_b)) = (offsets[u as usize], offsets[w as usize]);
        (bend_a || bend_b)
            && a.dot(&d) >= FACING_OFFSET * radius
            && b.dot(&d) <= -FACING_OFFSET * radius
    };
    let mut pairs: Vec<[u32; 2]> = Vec::new();
    let mut last = u32::MAX;
    for &(u, w) in &candidates {
        // The candidates of `u` are contiguous, nearest first: keep the first that faces it.
        if u != last && faces(u, w) {
            last = u;
            pairs.push([u.min(w), u.max(w)]);
        }
    }
    pairs.sort_unstable();
    pairs.dedup();
    progress.report(1.0)?;
    Ok(pairs)
}

/// The diagonal of the bounding box of `points` (model units; −∞ when empty).
fn span(points: impl Iterator<Item = Point3<f64>>) -> f64 {
    let (lo, hi) = points.fold(
        (
            Point3::from([f64::INFINITY; 3]),
            Point3::from([f64::NEG_INFINITY; 3]),
        ),
        |(lo, hi), p| (lo.inf(&p), hi.sup(&p)),
    );
    if lo.x > hi.x {
        f64::NEG_INFINITY
    } else {
        (hi - lo).norm()
    }
}

/// For every line point, whether its connected piece of `graph` (over `positions`, model
/// units) spans at least `length` (model units, the diagonal of its bounding box). Shorter
/// pieces are not bridged: spur pruning drops them, but chained by bridges (like the weak
/// bits of the valley at the foot of an X-junction's four corners) they could reach the
/// length of a line.
fn long_pieces(graph: &TopologyGraph, positions: &[Point3<f64>], length: f64) -> Vec<bool> {
    let (count, label) = graph.components();
    let mut members: Vec<Vec<u32>> = vec![Vec::new(); count];
    for (v, &l) in label.iter().enumerate() {
        members[l as usize].push(v as u32);
    }
    let long: Vec<bool> = members
        .iter()
        .map(|m| span(m.iter().map(|&v| positions[v as usize])) >= length)
        .collect();
    label.iter().map(|&l| long[l as usize]).collect()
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
