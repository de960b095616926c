//! The extrinsic feature graph from the shrunk line points (paper §4.1 "Feature line
//! graph"): sphere-crossing test, vertices from components, edges from graph-Voronoi
//! regions.

use std::collections::VecDeque;

use nalgebra::Point3;

use super::annotate::Line;
use super::lines::{self, Lines};
use super::{
    annotate, gaps, par_chunks, Context, FeatureGraph, FeatureOptions, FeatureVertex, POINT_CHUNK,
};
use super::{FeatureEdge, VertexKind};
use crate::error::Result;
use crate::progress::Progress;
use crate::spatial::PointIndex;
use crate::surface::Dijkstra;

/// Marks "none" in per-point arrays.
const NONE: u32 = u32::MAX;

/// The extrinsic graph at the scale of `ctx`: the ridge graph and the valley graph side by
/// side (ridges and valleys never join), without the pieces that are the foot of the other
/// kind's band ([`band_feet`], step 9 of the module docs).
pub(super) fn extrinsic(
    ctx: &Context,
    opts: &FeatureOptions,
    progress: &mut Progress,
) -> Result<FeatureGraph> {
    let mut ridges = lines_graph(ctx, opts, true, &mut progress.sub(0.0, 0.5))?;
    let mut valleys = lines_graph(ctx, opts, false, &mut progress.sub(0.5, 1.0))?;
    let ridge_feet = band_feet(ctx, opts, &ridges, &valleys);
    let valley_feet = band_feet(ctx, opts, &valleys, &ridges);
    for (graph, feet) in [(&mut ridges, ridge_feet), (&mut valleys, valley_feet)] {
        if feet.iter().any(|&f| f) {
            remove_edges(graph, &feet);
            dissolve_pass_through(ctx, opts, graph);
            kinds_from_degrees(graph);
        }
    }
    ridges.append(valleys);
    Ok(ridges)
}

/// Fraction of a line piece's polyline points that must lie beside the other kind's lines
/// for the piece to count as the foot of their band (see [`band_feet`]).
const FOOT_COVERAGE: f64 = 0.5;

/// The edges of `graph` that are the foot of a stronger band of the other kind (`other`):
/// edges ending in a dead end with at least [`FOOT_COVERAGE`] of their polyline points
/// within `sphere_radius`·ε of `other`'s polylines, whose mean crease measure is below that
/// of the `other` polyline points beside them. An embossed ridge is flanked by two valleys
/// at its foot; where the ridge is wide (relief-general's leaf scaled by 1.35) their crease
/// measure passes the threshold and they shrink into short pieces beside the crest, 1.5–2 ε
/// away, which would add dead ends that the motif does not have.
fn band_feet(
    ctx: &Context,
    opts: &FeatureOptions,
    graph: &FeatureGraph,
    other: &FeatureGraph,
) -> Vec<bool> {
    let mut feet = vec![false; graph.edges.len()];
    if graph.edges.is_empty() || other.edges.is_empty() {
        return feet;
    }
    let (owner, points) = gaps::polyline_points(other, |_| true);
    let index = PointIndex::new(&points);
    let crease = |i: u32| ctx.curvature[i as usize].crease;
    let radius = opts.sphere_radius * ctx.scale;
    let adjacency = graph.adjacency();
    for (edge, foot) in graph.edges.iter().zip(&mut feet) {
        let n = edge.polyline.len();
        if n == 0 || (adjacency.degree(edge.from) != 1 && adjacency.degree(edge.to) != 1) {
            continue;
        }
        // The other kind's closest polyline point beside each of this edge's points, and
        // the crease measure at the line points there (the paths' samples).
        let (mut covered, mut beside, mut beside_count) = (0usize, 0.0, 0usize);
        for p in &edge.polyline {
            let Some(nb) = index.nearest(p).filter(|nb| nb.distance <= radius) else {
                continue;
            };
            covered += 1;
            let (e, point) = owner[nb.index as usize];
            if let Some(&i) = other.edges[e as usize].path.get(point) {
                beside += crease(i);
                beside_count += 1;
            }
        }
        let own = edge.path.iter().map(|&i| crease(i)).sum::<f64>() / edge.path.len() as f64;
        *foot = covered as f64 >= FOOT_COVERAGE * n as f64
            && beside_count > 0
            && own < beside / beside_count as f64;
    }
    feet
}

/// Removes the `drop` edges and the vertices left without edges.
fn remove_edges(graph: &mut FeatureGraph, drop: &[bool]) {
    let mut k = 0;
    graph.edges.retain(|_| {
        k += 1;
        !drop[k - 1]
    });
    let adjacency = graph.adjacency();
    let removed: Vec<bool> = (0..graph.vertices.len() as u32)
        .map(|v| adjacency.degree(v) == 0)
        .collect();
    gaps::remove_vertices(graph, &removed);
}

/// The graph of the ridge (`ridges`) or valley lines.
fn lines_graph(
    ctx: &Context,
    opts: &FeatureOptions,
    ridges: bool,
    progress: &mut Progress,
) -> Result<FeatureGraph> {
    let lines = lines::extract(ctx, opts, ridges, &mut progress.sub(0.0, 0.6))?;
    let counts = crossing_counts(
        &lines,
        opts.sphere_radius * ctx.scale,
        opts.crossing_merge * ctx.scale,
        &mut progress.sub(0.6, 0.9),
    )?;
    let kinds: Vec<Option<VertexKind>> = counts
        .iter()
        .map(|&c| match c {
            1 => Some(VertexKind::DeadEnd),
            0 | 2 => None,
            _ => Some(VertexKind::Crossing),
        })
        .collect();
    let mut dijkstra = Dijkstra::new(&lines.graph);
    let (reps, kinds) = vertex_points(&lines, &kinds, &mut dijkstra);
    let vertices: Vec<FeatureVertex> = reps
        .iter()
        .zip(&kinds)
        .map(|(&r, &kind)| {
            let sample = lines.samples[r as usize];
            FeatureVertex {
                position: lines.positions[r as usize],
                sample,
                kind,
                sign: 0,
                normal: lines.normals[r as usize],
                scale: ctx.scale,
            }
        })
        .collect();
    let edges = voronoi_edges(ctx, opts, &lines, &reps, &mut dijkstra);
    let mut graph = FeatureGraph {
        vertices,
        edges,
        line_points: lines.samples,
        line_positions: lines.positions,
    };
    // Weak spurs go before gap closing, which would otherwise extend their ends into a
    // neighbouring line.
    let strong = opts.crease_seed_factor * opts.crease_threshold;
    prune_spurs(ctx, &mut graph, 0.0, strong);
    gaps::close(ctx, opts, &mut graph);
    prune_spurs(ctx, &mut graph, opts.min_spur_length * ctx.scale, strong);
    dissolve_pass_through(ctx, opts, &mut graph);
    kinds_from_degrees(&mut graph);
    progress.report(1.0)?;
    Ok(graph)
}

/// Number of sphere crossings (after merging, capped at 255) of every line point.
fn crossing_counts(
    lines: &Lines,
    radius: f64,
    merge: f64,
    progress: &mut Progress,
) -> Result<Vec<u8>> {
    let pos = &lines.positions;
    let parts = par_chunks(pos.len(), POINT_CHUNK, progress, |range| {
        let mut dijkstra = Dijkstra::new(&lines.graph);
        let mut clusters: Vec<Point3<f64>> = Vec::new();
        range
            .map(|c| {
                let centre = pos[c];
                let inside = |w: u32| (pos[w as usize] - centre).norm() <= radius;
                dijkstra.run_filtered(&[c as u32], f64::INFINITY, inside);
                clusters.clear();
                for &u in dijkstra.settled() {
                    let pu = pos[u as usize];
                    for (w, _) in lines.graph.neighbours(u) {
                        let pw = pos[w as usize];
                        if (pw - centre).norm() > radius {
                            let x = sphere_hit(&centre, radius, &pu, &pw);
                            if clusters.iter().all(|q| (q - x).norm() > merge) {
                                clusters.push(x);
                            }
                        }
                    }
                }
                clusters.len().min(255) as u8
            })
            .collect::<Vec<u8>>()
    })?;
    Ok(parts.into_iter().flatten().collect())
}

/// Where the segment from `a` (inside the sphere) to `b` (outside) crosses it.
fn sphere_hit(c: &Point3<f64>, r: f64, a: &Point3<f64>, b: &Point3<f64>) -> Point3<f64> {
    // |a − c + t (b − a)| = r, the root in [0, 1].
    let d = b - a;
    let f = a - c;
    let (qa, qb, qc) = (d.norm_squared(), 2.0 * f.dot(&d), f.norm_squared() - r * r);
    let disc = (qb * qb - 4.0 * qa * qc).max(0.0);
    let t = if qa > 0.0 {
        ((-qb + disc.sqrt()) / (2.0 * qa)).clamp(0.0, 1.0)
    } else {
        0.0
    };
    a + d * t
}

/// One representative line point per connected component of equal kind, and its kind:
/// the component point farthest (graph distance) from the component's border with other
/// line points, or the one nearest its centroid when it has no border.
fn vertex_points(
    lines: &Lines,
    kinds: &[Option<VertexKind>],
    dijkstra: &mut Dijkstra,
) -> (Vec<u32>, Vec<VertexKind>) {
    let g = &lines.graph;
    let mut component = vec![NONE; kinds.len()];
    let mut reps = Vec::new();
    let mut out_kinds = Vec::new();
    let mut queue = VecDeque::new();
    let mut members = Vec::new();
    for start in 0..kinds.len() {
        let Some(kind) = kinds[start] else { continue };
        if component[start] != NONE {
            continue;
        }
        let label = reps.len() as u32;
        component[start] = label;
        queue.push_back(start as u32);
        members.clear();
        while let Some(v) = queue.pop_front() {
            members.push(v);
            for (w, _) in g.neighbours(v) {
                if kinds[w as usize] == Some(kind) && component[w as usize] == NONE {
                    component[w as usize] = label;
                    queue.push_back(w);
                }
            }
        }
        members.sort_unstable();
        let border: Vec<u32> = members
            .iter()
            .copied()
            .filter(|&v| g.neighbours(v).any(|(w, _)| component[w as usize] != label))
            .collect();
        let rep = if border.is_empty() {
            let sum = members.iter().fold(nalgebra::Vector3::zeros(), |acc, &v| {
                acc + lines.positions[v as usize].coords
            });
            let centroid = Point3::from(sum / members.len() as f64);
            *members
                .iter()
                .min_by(|&&a, &&b| {
                    let da = (lines.positions[a as usize] - centroid).norm();
                    let db = (lines.positions[b as usize] - centroid).norm();
                    da.total_cmp(&db)
                })
                .expect("a component has a member")
        } else {
            dijkstra.run_filtered(&border, f64::INFINITY, |w| component[w as usize] == label);
            *dijkstra.settled().last().expect("the border is settled")
        };
        reps.push(rep);
        out_kinds.push(kind);
    }
    (reps, out_kinds)
}

/// A place where two Voronoi regions meet: the line-graph edge `u–w` (`u` in the region of
/// `a`, `w` in that of `b`, `a < b`) and the length of the path through it.
struct Meeting {
    a: u32,
    b: u32,
    length: f64,
    u: u32,
    w: u32,
}

/// Edges between the vertices at line points `reps` where their graph-Voronoi regions meet.
fn voronoi_edges(
    ctx: &Context,
    opts: &FeatureOptions,
    lines: &Lines,
    reps: &[u32],
    dijkstra: &mut Dijkstra,
) -> Vec<super::FeatureEdge> {
    let g = &lines.graph;
    dijkstra.run(reps, f64::INFINITY);
    let mut meetings = Vec::new();
    for u in 0..g.vertex_count() as u32 {
        let (Some(su), Some(du)) = (dijkstra.nearest_source(u), dijkstra.distance(u)) else {
            continue;
        };
        for (w, len) in g.neighbours(u) {
            let (Some(sw), Some(dw)) = (dijkstra.nearest_source(w), dijkstra.distance(w)) else {
                continue;
            };
            if su < sw {
                meetings.push(Meeting {
                    a: su,
                    b: sw,
                    length: du + len + dw,
                    u,
                    w,
                });
            }
        }
    }
    meetings.sort_by(|x, y| {
        (x.a, x.b)
            .cmp(&(y.a, y.b))
            .then(x.length.total_cmp(&y.length))
            .then((x.u, x.w).cmp(&(y.u, y.w)))
    });
    let separation = opts.sphere_radius * ctx.scale;
    let mut edges = Vec::new();
    let mut accepted: Vec<Point3<f64>> = Vec::new();
    for (k, m) in meetings.iter().enumerate() {
        if k == 0 || (meetings[k - 1].a, meetings[k - 1].b) != (m.a, m.b) {
            accepted.clear();
        }
        let at = nalgebra::center(
            &lines.positions[m.u as usize],
            &lines.positions[m.w as usize],
        );
        if accepted.iter().any(|q| (q - at).norm() <= separation) {
            continue;
        }
        accepted.push(at);
        let mut path = dijkstra.path_to(m.u).expect("u was settled");
        let mut back = dijkstra.path_to(m.w).expect("w was settled");
        back.reverse();
        path.extend(back);
        let line = Line {
            polyline: path.iter().map(|&v| lines.positions[v as usize]).collect(),
            normals: path.iter().map(|&v| lines.normals[v as usize]).collect(),
            path: path.iter().map(|&v| lines.samples[v as usize]).collect(),
        };
        edges.push(annotate::edge(ctx, opts, [m.a, m.b], line, m.length));
    }
    edges
}

/// A spur is weak when fewer than this fraction of its samples exceed the strong crease
/// measure. On the relief scenes the real line ends (the leaf stems) have 0.4–0.9 of their
/// samples strong, the weak fringes of strong bands (which shrink into spurs whose strong
/// samples are mostly where they leave the band) 0.06–0.22; a few reach 0.3–0.37.
const STRONG_SPUR_FRACTION: f64 = 0.25;

/// Removes the edges that end in a dead end (spurs off a line, isolated pieces) and are
/// shorter than `min_length` or weak (fewer than [`STRONG_SPUR_FRACTION`] of their samples
/// above the crease measure `strong`: hysteresis at the level of line pieces), and the
/// vertices left without edges.
fn prune_spurs(ctx: &Context, graph: &mut FeatureGraph, min_length: f64, strong: f64) {
    let adjacency = graph.adjacency();
    let dead_end =
        |v: u32| graph.vertices[v as usize].kind == VertexKind::DeadEnd && adjacency.degree(v) == 1;
    let weak = |e: &FeatureEdge| {
        let count = e
            .path
            .iter()
            .filter(|&&i| ctx.curvature[i as usize].crease > strong)
            .count();
        (count as f64) < STRONG_SPUR_FRACTION * e.path.len() as f64
    };
    let drop: Vec<bool> = graph
        .edges
        .iter()
        .map(|e| (dead_end(e.from) || dead_end(e.to)) && (e.length < min_length || weak(e)))
        .collect();
    remove_edges(graph, &drop);
}

/// Makes every vertex's kind agree with its final degree: gap closing joins lines to dead
/// ends (which become crossings) and spur pruning can leave a crossing with one edge (which
/// becomes a dead end).
fn kinds_from_degrees(graph: &mut FeatureGraph) {
    let adjacency = graph.adjacency();
    for (v, vertex) in graph.vertices.iter_mut().enumerate() {
        match adjacency.degree(v as u32) {
            1 => vertex.kind = VertexKind::DeadEnd,
            d if d >= 3 => vertex.kind = VertexKind::Crossing,
            _ => {}
        }
    }
}

/// Removes vertices that exactly two edge ends meet at (a crossing where a line only
/// bulged, a dead end another line was joined to), joining their two edges into one.
fn dissolve_pass_through(ctx: &Context, opts: &FeatureOptions, graph: &mut FeatureGraph) {
    let adjacency = graph.adjacency();
    let mut removed = vec![false; graph.vertices.len()];
    // `alias[e]`: the edge that edge `e` was merged into (itself while it exists).
    let mut alias: Vec<usize> = (0..graph.edges.len()).collect();
    let resolve = |alias: &[usize], mut e: usize| {
        while alias[e] != e {
            e = alias[e];
        }
        e
    };
    for v in 0..graph.vertices.len() as u32 {
        let &[x, y] = adjacency.out_edges(v) else {
            continue;
        };
        let (a, b) = (
            resolve(&alias, x.edge as usize),
            resolve(&alias, y.edge as usize),
        );
        if a == b {
            continue; // a loop through v alone
        }
        // Orient edge a to end at v and edge b to start at v, then concatenate.
        let (ea, eb) = (&graph.edges[a], &graph.edges[b]);
        let a_from = ea.from == v;
        let b_from = eb.from == v;
        let start = if a_from { ea.to } else { ea.from };
        let end = if b_from { eb.to } else { eb.from };
        let mut line = Line::of(ea, a_from);
        line.extend(&Line::of(eb, !b_from), 1);
        let length = ea.length + eb.length;
        graph.edges[a] = annotate::edge(ctx, opts, [start, end], line, length);
        alias[b] = a;
        removed[v as usize] = true;
    }
    let mut k = 0;
    graph.edges.retain(|_| {
        k += 1;
        alias[k - 1] == k - 1
    });
    gaps::remove_vertices(graph, &removed);
}
