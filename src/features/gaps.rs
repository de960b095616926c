//! Gap closing (paper §4.1 "Additional edges"). First, dead ends facing each other across
//! a gap (within `gap_extension`·ε, each in front of the other) are merged into one vertex
//! at their centroid — a crossing when three or more meet (the detector often leaves an
//! X-junction as four dead ends around a hole), a join of one line otherwise — or, when
//! another line passes within a sphere radius of the centroid and in front of all of them,
//! into a crossing on that line (a line running through the hole, like a leaf's outline
//! past its base). Then every remaining dead end is extended along its tangent until it
//! hits another line, which gets a new crossing there.

use nalgebra::{Point3, Vector3};

use super::annotate::{arc_lengths, Line};
use super::VertexKind;
use super::{annotate, Context, FeatureEdge, FeatureGraph, FeatureOptions, FeatureVertex};
use crate::spatial::PointIndex;

/// March step along a dead end's tangent, in units of the snapping distance.
const STEP: f64 = 0.5;

/// A dead end whose extension hits another edge.
struct Hit {
    /// The dead-end vertex.
    vertex: u32,
    /// The edge that was hit and the index of the hit polyline point.
    edge: u32,
    point: usize,
    /// Positions and unit normals of the extension beyond the dead end, up to the hit.
    march: Vec<(Point3<f64>, Vector3<f64>)>,
}

/// Closes gaps in `graph` in place (see the module docs); a no-op when
/// `opts.gap_extension` is 0.
pub(super) fn close(ctx: &Context, opts: &FeatureOptions, graph: &mut FeatureGraph) {
    if opts.gap_extension <= 0.0 || graph.edges.is_empty() {
        return;
    }
    join_facing_dead_ends(ctx, opts, graph);
    let hits = find_hits(ctx, opts, graph);
    if hits.is_empty() {
        return;
    }
    let target = split_edges(ctx, opts, graph, &hits);
    extend_dead_ends(ctx, opts, graph, &hits, &target);
}

/// For every dead end of degree 1, the first edge its tangent extension comes within the
/// snapping distance of (its own edge excluded).
fn find_hits(ctx: &Context, opts: &FeatureOptions, graph: &FeatureGraph) -> Vec<Hit> {
    let (owner, points) = polyline_points(graph, |_| true);
    let index = PointIndex::new(&points);
    let snap = opts.crossing_merge * ctx.scale;
    let step = STEP * snap;
    let steps = (opts.gap_extension * ctx.scale / step).ceil() as usize;
    let mut found = Vec::new();
    let (mut buffer, mut near) = (Vec::new(), Vec::new());
    for (v, own, _, direction) in open_ends(graph) {
        let vertex = &graph.vertices[v as usize];
        let mut march = Vec::new();
        let (mut x, mut normal) = (vertex.position, vertex.normal);
        for _ in 0..steps {
            let ahead = x + direction * step;
            (x, normal) = ctx
                .mls
                .project(&ahead, &normal, &mut buffer)
                .unwrap_or((ahead, normal));
            index.within_into(&x, snap, &mut near);
            let hit = near
                .iter()
                .find(|nb| owner[nb.index as usize].0 as usize != own);
            if let Some(nb) = hit {
                let (edge, point) = owner[nb.index as usize];
                found.push(Hit {
                    vertex: v,
                    edge,
                    point,
                    march,
                });
                break;
            }
            march.push((x, normal));
        }
    }
    found
}

/// The polyline points of the edges `e` with `keep(e)`, each with its (edge, polyline
/// index).
pub(super) fn polyline_points(
    graph: &FeatureGraph,
    keep: impl Fn(usize) -> bool,
) -> (Vec<(u32, usize)>, Vec<Point3<f64>>) {
    let mut owner = Vec::new();
    let mut points = Vec::new();
    for (e, edge) in graph.edges.iter().enumerate().filter(|&(e, _)| keep(e)) {
        for (k, p) in edge.polyline.iter().enumerate() {
            owner.push((e as u32, k));
            points.push(*p);
        }
    }
    (owner, points)
}

/// Splits every hit edge at its hit points by new crossings (or snaps a hit to the edge's
/// end vertex within `sphere_radius`·ε of arc length). Returns the vertex each hit leads to.
fn split_edges(
    ctx: &Context,
    opts: &FeatureOptions,
    graph: &mut FeatureGraph,
    hits: &[Hit],
) -> Vec<u32> {
    let snap_to_end = opts.sphere_radius * ctx.scale;
    let mut target = vec![0u32; hits.len()];
    let mut order: Vec<usize> = (0..hits.len()).collect();
    order.sort_by_key(|&h| (hits[h].edge, hits[h].point, hits[h].vertex));
    let mut start = 0;
    while start < order.len() {
        let e = hits[order[start]].edge as usize;
        let end = order[start..]
            .iter()
            .position(|&h| hits[h].edge as usize != e)
            .map_or(order.len(), |n| start + n);
        let edge = graph.edges[e].clone();
        let arc = arc_lengths(&edge.polyline);
        let line = Line::of(&edge, false);
        let total = arc[arc.len() - 1];
        // Cut points along the edge: (polyline index, vertex), ascending.
        let mut cuts: Vec<(usize, u32)> = vec![(0, edge.from)];
        for &h in &order[start..end] {
            let k = hits[h].point;
            let v = if arc[k] <= snap_to_end {
                edge.from
            } else if total - arc[k] <= snap_to_end {
                edge.to
            } else if let Some(&(_, v)) = cuts.iter().find(|&&(c, _)| c == k) {
                v
            } else {
                let sample = edge.path[k];
                graph.vertices.push(FeatureVertex {
                    position: edge.polyline[k],
                    sample,
                    kind: VertexKind::Crossing,
                    sign: 0,
                    normal: edge.normals[k],
                    scale: ctx.scale,
                });
                let v = graph.vertices.len() as u32 - 1;
                cuts.push((k, v));
                v
            };
            target[h] = v;
        }
        cuts.push((edge.polyline.len() - 1, edge.to));
        let pieces: Vec<FeatureEdge> = cuts
            .windows(2)
            .map(|w| {
                let (a, b) = (w[0].0, w[1].0);
                let piece = line.slice(a, b);
                annotate::edge(ctx, opts, [w[0].1, w[1].1], piece, arc[b] - arc[a])
            })
            .collect();
        let mut pieces = pieces.into_iter();
        graph.edges[e] = pieces.next().expect("at least one piece");
        graph.edges.extend(pieces);
        start = end;
    }
    target
}

/// Continues each hit dead end's edge through its march to the hit's vertex and removes
/// the dead end (unless that would close the edge onto itself).
fn extend_dead_ends(
    ctx: &Context,
    opts: &FeatureOptions,
    graph: &mut FeatureGraph,
    hits: &[Hit],
    target: &[u32],
) {
    let adjacency = graph.adjacency();
    let mut removed = vec![false; graph.vertices.len()];
    // Vertices another dead end was joined to: they must stay.
    let mut kept = vec![false; graph.vertices.len()];
    for (hit, &t) in hits.iter().zip(target) {
        if kept[hit.vertex as usize] {
            continue;
        }
        let out = adjacency.out_edges(hit.vertex);
        let [own] = out else { continue };
        let e = own.edge as usize;
        let edge = &graph.edges[e];
        // An earlier extension of the edge's other end may have turned it around.
        let forward = edge.from == hit.vertex;
        let other = if forward { edge.to } else { edge.from };
        if other == t || t == hit.vertex || removed[t as usize] {
            continue;
        }
        extend_edge(ctx, opts, graph, e, forward, &hit.march, t);
        removed[hit.vertex as usize] = true;
        kept[t as usize] = true;
    }
    remove_vertices(graph, &removed);
}

/// Replaces edge `e`'s dead-end side (its `from` when `forward`) by a continuation through
/// `march` (positions and normals) to vertex `t`.
fn extend_edge(
    ctx: &Context,
    opts: &FeatureOptions,
    graph: &mut FeatureGraph,
    e: usize,
    forward: bool,
    march: &[(Point3<f64>, Vector3<f64>)],
    t: u32,
) {
    let edge = &graph.edges[e];
    let other = if forward { edge.to } else { edge.from };
    let end = graph.vertices[t as usize];
    let mut tail = Line {
        path: Vec::new(),
        polyline: Vec::new(),
        normals: Vec::new(),
    };
    for &(p, n) in march {
        let sample = ctx.mls.index.nearest(&p).map_or(end.sample, |nb| nb.index);
        tail.path.push(sample);
        tail.polyline.push(p);
        tail.normals.push(n);
    }
    tail.path.push(end.sample);
    tail.polyline.push(end.position);
    tail.normals.push(end.normal);
    // The edge from `other` to the dead end, then on to `t`.
    let mut line = Line::of(edge, forward);
    let mut length = edge.length;
    let mut last = *line.polyline.last().expect("a line is not empty");
    for p in &tail.polyline {
        length += (p - last).norm();
        last = *p;
    }
    line.extend(&tail, 0);
    graph.edges[e] = annotate::edge(ctx, opts, [other, t], line, length);
}

/// The points strictly between `a` (normal `normal`) and `b` at steps of about `step`,
/// projected onto the MLS surface, with their normals.
fn straight_march(
    ctx: &Context,
    a: &Point3<f64>,
    normal: &Vector3<f64>,
    b: &Point3<f64>,
    step: f64,
) -> Vec<(Point3<f64>, Vector3<f64>)> {
    let count = ((b - a).norm() / step).ceil() as usize;
    let mut buffer = Vec::new();
    let mut n = *normal;
    (1..count)
        .map(|i| {
            let q = a + (b - a) * (i as f64 / count as f64);
            let (p, m) = ctx.mls.project(&q, &n, &mut buffer).unwrap_or((q, n));
            n = m;
            (p, m)
        })
        .collect()
}

/// The dead ends of degree 1 with their edge, whether they are its `from`, and their
/// outward direction (away from the edge).
fn open_ends(graph: &FeatureGraph) -> Vec<(u32, usize, bool, Vector3<f64>)> {
    let adjacency = graph.adjacency();
    (0..graph.vertices.len() as u32)
        .filter_map(|v| {
            let &[own] = adjacency.out_edges(v) else {
                return None;
            };
            (graph.vertices[v as usize].kind == VertexKind::DeadEnd).then(|| {
                let edge = &graph.edges[own.edge as usize];
                let inward = edge.tangents[if own.forward { 0 } else { 1 }];
                (v, own.edge as usize, own.forward, -inward)
            })
        })
        .collect()
}

/// Merges groups of dead ends that face each other across a gap into one vertex each.
fn join_facing_dead_ends(ctx: &Context, opts: &FeatureOptions, graph: &mut FeatureGraph) {
    let ends = open_ends(graph);
    if ends.len() < 2 {
        return;
    }
    let reach = opts.gap_extension * ctx.scale;
    let position = |k: usize| graph.vertices[ends[k].0 as usize].position;
    let points: Vec<Point3<f64>> = (0..ends.len()).map(position).collect();
    let index = PointIndex::new(&points);
    // Union-find over the dead ends.
    let mut parent: Vec<usize> = (0..ends.len()).collect();
    fn root(parent: &mut [usize], mut k: usize) -> usize {
        while parent[k] != k {
            parent[k] = parent[parent[k]];
            k = parent[k];
        }
        k
    }
    for i in 0..ends.len() {
        for nb in index.within(&points[i], reach) {
            let j = nb.index as usize;
            let gap = points[j] - points[i];
            if j > i && ends[i].3.dot(&gap) > 0.0 && ends[j].3.dot(&-gap) > 0.0 {
                let (a, b) = (root(&mut parent, i), root(&mut parent, j));
                parent[a.max(b)] = a.min(b);
            }
        }
    }
    let mut groups: Vec<Vec<usize>> = vec![Vec::new(); ends.len()];
    for k in 0..ends.len() {
        let r = root(&mut parent, k);
        groups[r].push(k);
    }
    groups.retain(|g| g.len() >= 2);
    let centroids: Vec<Point3<f64>> = groups
        .iter()
        .map(|group| {
            let sum = group
                .iter()
                .fold(Vector3::zeros(), |acc, &k| acc + points[k].coords);
            Point3::from(sum / group.len() as f64)
        })
        .collect();
    // A merged vertex that another line passes through (its point nearest the centroid
    // within a sphere radius, the reach of the hole the detector leaves at a junction, and
    // in front of every dead end being merged) lies on that line: the line is split there
    // and the vertex is the crossing, e.g. a stem and a midrib meeting across the tip of an
    // outline. A line merely running beside the gap is not in front of both ends. Edges of
    // dead ends being merged are not split.
    let mut merging = vec![false; graph.edges.len()];
    for group in &groups {
        for &k in group {
            merging[ends[k].1] = true;
        }
    }
    let (owner, line_points) = polyline_points(graph, |e| !merging[e]);
    let line_index = PointIndex::new(&line_points);
    let through = opts.sphere_radius * ctx.scale;
    let mut hits = Vec::new();
    let mut hit_of = vec![None; groups.len()];
    for (g, c) in centroids.iter().enumerate() {
        let Some(nb) = line_index.nearest(c).filter(|nb| nb.distance <= through) else {
            continue;
        };
        // Through the hole: in front of every dead end around it.
        let at = line_points[nb.index as usize];
        if groups[g]
            .iter()
            .any(|&k| ends[k].3.dot(&(at - points[k])) <= 0.0)
        {
            continue;
        }
        let (edge, point) = owner[nb.index as usize];
        hit_of[g] = Some(hits.len());
        hits.push(Hit {
            vertex: ends[groups[g][0]].0,
            edge,
            point,
            march: Vec::new(),
        });
    }
    let targets = split_edges(ctx, opts, graph, &hits);
    let step = STEP * opts.crossing_merge * ctx.scale;
    let mut removed = vec![false; graph.vertices.len()];
    for (group, (centroid, hit)) in groups.iter().zip(centroids.iter().zip(&hit_of)) {
        let t = match hit {
            Some(h) => targets[*h],
            None => new_crossing(ctx, graph, centroid, ends[group[0]].0),
        };
        removed.resize(graph.vertices.len(), false);
        let at = graph.vertices[t as usize].position;
        for &k in group {
            let (v, e, _, _) = ends[k];
            let vertex = graph.vertices[v as usize];
            // An earlier member may have been the edge's other end and turned it around.
            let forward = graph.edges[e].from == v;
            let march = straight_march(ctx, &vertex.position, &vertex.normal, &at, step);
            extend_edge(ctx, opts, graph, e, forward, &march, t);
            removed[v as usize] = true;
        }
    }
    remove_vertices(graph, &removed);
}

/// Pushes a crossing at `centroid` projected onto the MLS surface (starting from the normal
/// of vertex `near`) and returns its index.
fn new_crossing(ctx: &Context, graph: &mut FeatureGraph, centroid: &Point3<f64>, near: u32) -> u32 {
    let first = graph.vertices[near as usize];
    let mut buffer = Vec::new();
    let (at, normal) = ctx
        .mls
        .project(centroid, &first.normal, &mut buffer)
        .unwrap_or((*centroid, first.normal));
    graph.vertices.push(FeatureVertex {
        position: at,
        sample: ctx
            .mls
            .index
            .nearest(&at)
            .map_or(first.sample, |nb| nb.index),
        kind: VertexKind::Crossing,
        sign: 0,
        normal,
        scale: ctx.scale,
    });
    graph.vertices.len() as u32 - 1
}

/// Drops the `removed` vertices (which no edge uses any more) and renumbers the rest.
pub(super) fn remove_vertices(graph: &mut FeatureGraph, removed: &[bool]) {
    let mut new_index = vec![u32::MAX; removed.len()];
    let mut next = 0u32;
    for (v, &r) in removed.iter().enumerate() {
        if !r {
            new_index[v] = next;
            next += 1;
        }
    }
    let mut k = 0;
    graph.vertices.retain(|_| {
        k += 1;
        !removed[k - 1]
    });
    for e in &mut graph.edges {
        e.from = new_index[e.from as usize];
        e.to = new_index[e.to as usize];
    }
}
