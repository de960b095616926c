//! Directed edges and chains of edges (feature skipping) over the remaining graph.

use nalgebra::Vector3;

use super::geodesic::Geodesics;
use super::{MatchingOptions, MAX_SKIP};
use crate::features::{Adjacency, FeatureGraph, HalfEdge};

/// Most edges in one chain.
const MAX_STEPS: usize = MAX_SKIP + 1;

/// What one round of trials works on: the graph, what earlier rounds removed, the options.
pub(super) struct Context<'a> {
    pub graph: &'a FeatureGraph,
    pub adjacency: &'a Adjacency,
    pub geodesics: &'a Geodesics,
    /// Edges of sets extracted in earlier rounds.
    pub removed_edge: &'a [bool],
    /// Vertices of sets extracted in earlier rounds.
    pub removed_vertex: &'a [bool],
    /// Per edge: an anchor (see [`super::detect_anchored`]), which only start instances
    /// may take; empty when there are none.
    pub anchors: &'a [bool],
    pub opts: &'a MatchingOptions,
}

impl Context<'_> {
    /// The edges a trial may start from: not removed, not a loop, both ends present.
    pub fn start_edges(&self) -> Vec<u32> {
        (0..self.graph.edges.len() as u32)
            .filter(|&e| {
                let edge = &self.graph.edges[e as usize];
                self.edge_usable(e)
                    && edge.from != edge.to
                    && !self.removed_vertex[edge.from as usize]
                    && !self.removed_vertex[edge.to as usize]
            })
            .collect()
    }

    /// True when edge `e` was not removed by an earlier round.
    pub fn edge_usable(&self, e: u32) -> bool {
        !self.removed_edge[e as usize]
    }

    /// True when an instance other than the start instance may take edge `e`: usable and
    /// not an anchor.
    pub fn edge_matchable(&self, e: u32) -> bool {
        self.edge_usable(e) && !self.anchors.get(e as usize).copied().unwrap_or(false)
    }

    /// Number of edge ends at `v` in the whole graph.
    pub fn degree(&self, v: u32) -> usize {
        self.adjacency.degree(v)
    }

    /// True when an edge joins `a` and `b`.
    pub fn adjacent(&self, a: u32, b: u32) -> bool {
        self.adjacency.out_edges(a).iter().any(|h| h.to == b)
    }

    /// ε of vertex `v`, model units.
    pub fn scale(&self, v: u32) -> f64 {
        self.graph.vertices[v as usize].scale
    }

    /// Unit outward normal at vertex `v`.
    pub fn normal(&self, v: u32) -> &Vector3<f64> {
        &self.graph.vertices[v as usize].normal
    }

    /// The half-edge leaving `from` along edge `e` in direction `forward`.
    pub fn half_edge(&self, e: u32, forward: bool) -> HalfEdge {
        let edge = &self.graph.edges[e as usize];
        HalfEdge {
            edge: e,
            to: if forward { edge.to } else { edge.from },
            forward,
        }
    }
}

/// One edge of a chain, walked forwards (from → to) or backwards.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Step {
    pub edge: u32,
    pub forward: bool,
    /// Its length, model units.
    pub length: f64,
}

/// A directed edge or a chain of up to `MAX_STEPS` edges continuing each other.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Chain {
    steps: [Step; MAX_STEPS],
    /// `vertices[0]` is the start, `vertices[len]` the end.
    vertices: [u32; MAX_STEPS + 1],
    len: u8,
    /// Total length, model units.
    pub length: f64,
    /// Σ signed curvature × length along the travel direction (total turning, radians).
    turning: f64,
    /// Unit tangent at the start vertex, pointing into the chain.
    pub first_tangent: Vector3<f64>,
    /// Unit tangent at the end vertex, pointing back into the chain.
    pub last_tangent: Vector3<f64>,
}

impl Chain {
    /// The single directed edge `h` leaving `from`.
    pub fn edge(ctx: &Context, from: u32, h: HalfEdge) -> Chain {
        let e = &ctx.graph.edges[h.edge as usize];
        let (first, last) = if h.forward { (0, 1) } else { (1, 0) };
        let sign = if h.forward { 1.0 } else { -1.0 };
        let step = Step {
            edge: h.edge,
            forward: h.forward,
            length: e.length,
        };
        let mut vertices = [u32::MAX; MAX_STEPS + 1];
        vertices[0] = from;
        vertices[1] = h.to;
        Chain {
            steps: [step; MAX_STEPS],
            vertices,
            len: 1,
            length: e.length,
            turning: sign * e.curvature * e.length,
            first_tangent: e.tangents[first],
            last_tangent: e.tangents[last],
        }
    }

    /// This chain continued by `h`, which leaves its end.
    fn extended(&self, ctx: &Context, h: HalfEdge) -> Chain {
        let next = Chain::edge(ctx, self.end(), h);
        let mut c = *self;
        let n = c.len as usize;
        c.steps[n] = next.steps[0];
        c.vertices[n + 1] = h.to;
        c.len += 1;
        c.length += next.length;
        c.turning += next.turning;
        c.last_tangent = next.last_tangent;
        c
    }

    /// The same line walked from its end to its start.
    pub fn reversed(&self) -> Chain {
        let mut c = *self;
        let n = self.len as usize;
        for (k, step) in self.steps().iter().enumerate() {
            c.steps[n - 1 - k] = Step {
                forward: !step.forward,
                ..*step
            };
        }
        for k in 0..=n {
            c.vertices[k] = self.vertices[n - k];
        }
        c.turning = -self.turning;
        c.first_tangent = self.last_tangent;
        c.last_tangent = self.first_tangent;
        c
    }

    /// The edges, in travel order.
    pub fn steps(&self) -> &[Step] {
        &self.steps[..self.len as usize]
    }

    /// The start vertex.
    pub fn start(&self) -> u32 {
        self.vertices[0]
    }

    /// The end vertex.
    pub fn end(&self) -> u32 {
        self.vertices[self.len as usize]
    }

    /// The vertices passed over (feature skipping).
    pub fn skipped(&self) -> &[u32] {
        &self.vertices[1..self.len as usize]
    }

    /// Mean signed geodesic curvature along the travel direction, 1/model units.
    pub fn curvature(&self) -> f64 {
        if self.length > 0.0 {
            self.turning / self.length
        } else {
            0.0
        }
    }
}

/// Appends to `out` the chains leaving `from` along `h`: the edge itself, then the chain
/// continued over up to `ctx.opts.max_skip` vertices, each time along the usable out-edge
/// whose tangent best continues the line (turning by less than 90°). `usable` says which
/// edges the instance may still take; `passable` which vertices a chain may pass over.
/// Chains never revisit a vertex; removed vertices are neither passed nor reached.
pub(super) fn chains(
    ctx: &Context,
    from: u32,
    h: HalfEdge,
    usable: impl Fn(u32) -> bool,
    passable: impl Fn(u32) -> bool,
    out: &mut Vec<Chain>,
) {
    if h.to == from || ctx.removed_vertex[h.to as usize] {
        return;
    }
    let mut chain = Chain::edge(ctx, from, h);
    out.push(chain);
    for _ in 0..ctx.opts.max_skip {
        let w = chain.end();
        if !passable(w) {
            return;
        }
        let ahead = -chain.last_tangent;
        let last_edge = chain.steps()[chain.len as usize - 1].edge;
        let next = ctx
            .adjacency
            .out_edges(w)
            .iter()
            .filter(|g| {
                g.edge != last_edge
                    && ctx.edge_usable(g.edge)
                    && usable(g.edge)
                    && !ctx.removed_vertex[g.to as usize]
                    && !chain.vertices[..=chain.len as usize].contains(&g.to)
            })
            .map(|g| (*g, outgoing_tangent(ctx, g).dot(&ahead)))
            .filter(|&(_, straight)| straight > 0.0)
            .max_by(|a, b| a.1.total_cmp(&b.1));
        let Some((g, _)) = next else { return };
        chain = chain.extended(ctx, g);
        out.push(chain);
    }
}

/// The tangent of half-edge `h` at the vertex it leaves, pointing into the edge.
pub(super) fn outgoing_tangent<'a>(ctx: &'a Context, h: &HalfEdge) -> &'a Vector3<f64> {
    let e = &ctx.graph.edges[h.edge as usize];
    &e.tangents[if h.forward { 0 } else { 1 }]
}
