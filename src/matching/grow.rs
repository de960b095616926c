//! The inner loop: one randomized greedy trial (start edge, instance growing, filtering).

use nalgebra::Vector3;
use rand::RngExt;
use rand_chacha::ChaCha8Rng;

use super::chain::{chains, Chain, Context, Step};
use super::score::{extension, start_pair};
use super::{DiscreteInstance, EdgeCorrespondence, InstanceSet, SetScore};

/// Marks "no vertex" in the slot-indexed arrays.
pub(super) const NONE: u32 = u32::MAX;

/// The start instance while it grows: its vertices in the order they joined (*slots*).
pub(super) struct StartInstance {
    /// Vertex of each slot.
    pub slots: Vec<u32>,
    /// Per slot, the tangent there of the edge through which the vertex joined, pointing
    /// into that edge (the reference of the angle criterion).
    pub refs: Vec<Vector3<f64>>,
    /// Slot of every graph vertex, `NONE` outside the instance.
    slot_of: Vec<u32>,
    /// Per graph edge: taken by the start instance.
    edge_used: Vec<bool>,
    /// Per slot: its out-edges are candidates.
    active: Vec<bool>,
    /// The accepted lines, in order (0 = the start edge).
    chains: Vec<Chain>,
}

impl StartInstance {
    /// The slot of vertex `v`, if it is in the instance.
    pub fn slot(&self, v: u32) -> Option<usize> {
        let s = self.slot_of[v as usize];
        (s != NONE).then_some(s as usize)
    }

    /// Adds vertex `v`, joined through an edge with tangent `reference` there; returns its
    /// slot.
    fn add(&mut self, v: u32, reference: Vector3<f64>) -> usize {
        let s = self.slots.len();
        self.slot_of[v as usize] = s as u32;
        self.slots.push(v);
        self.refs.push(reference);
        self.active.push(false);
        s
    }

    /// Takes the line `c`.
    fn take(&mut self, c: &Chain) {
        for step in c.steps() {
            self.edge_used[step.edge as usize] = true;
        }
        self.chains.push(*c);
    }
}

/// Another instance while it grows: a partial map of the start instance's slots.
pub(super) struct Hypothesis {
    /// Orientation reversed.
    pub mirrored: bool,
    /// Per start slot, the vertex it maps to (`NONE`: not matched).
    pub images: Vec<u32>,
    /// Per start slot, the reference tangent at the image (see [`StartInstance::refs`]).
    pub refs: Vec<Vector3<f64>>,
    /// Edges taken by this instance.
    edges: Vec<u32>,
    /// Vertices its lines passed over.
    skipped: Vec<u32>,
    /// Edge correspondences with the index of the start-instance line they belong to.
    pairs: Vec<(usize, EdgeCorrespondence)>,
    /// Per start-instance line: matched here.
    lines: Vec<bool>,
    /// Incremented whenever the instance takes a line (invalidates cached scores).
    version: u32,
    /// (version, number of start-instance lines) at the last catch-up.
    caught_up: (u32, usize),
    /// Σw, Σw·r, Σw·r² over the matched lines, r = ln(matched length / start length),
    /// w = the start line's length (see [`Hypothesis::length_dispersion`]).
    ratio_sums: [f64; 3],
}

impl Hypothesis {
    /// Takes the line `m`, matched with the start instance's line number `line`, `c`.
    fn take(&mut self, line: usize, c: &Chain, m: &Chain) {
        if self.lines.len() <= line {
            self.lines.resize(line + 1, false);
        }
        self.lines[line] = true;
        self.version += 1;
        self.edges.extend(m.steps().iter().map(|s| s.edge));
        self.skipped.extend_from_slice(m.skipped());
        correspondences(c, m, |p| self.pairs.push((line, p)));
        if c.length > 0.0 && m.length > 0.0 {
            let (w, r) = (c.length, (m.length / c.length).ln());
            self.ratio_sums[0] += w;
            self.ratio_sums[1] += w * r;
            self.ratio_sums[2] += w * r * r;
        }
    }

    /// Length-weighted variance of the log length ratios of the matched lines: 0 for a
    /// copy at any uniform scale, large for a map that sends short lines to long ones and
    /// long to short (a wrong automorphism of a symmetric subgraph, which the generalized
    /// preset's criteria cannot tell from the right map).
    fn length_dispersion(&self) -> f64 {
        let [w, wr, wrr] = self.ratio_sums;
        if w > 0.0 {
            (wrr / w - (wr / w).powi(2)).max(0.0)
        } else {
            0.0
        }
    }

    /// Number of matched slots.
    fn mapped(&self) -> usize {
        self.images.iter().filter(|&&v| v != NONE).count()
    }
}

/// A trial's result: the set and every graph element it uses.
pub(super) struct Found {
    pub set: InstanceSet,
    pub edges: Vec<u32>,
    pub vertices: Vec<u32>,
}

/// One inner-loop trial from a random start edge among `origins`, compared with the edges
/// of `starts`; `None` when it finds no set with `min_instances` instances of `k_min` vertex
/// correspondences.
pub(super) fn trial(
    ctx: &Context,
    origins: &[u32],
    starts: &[u32],
    rng: &mut ChaCha8Rng,
) -> Option<Found> {
    let e = origins[rng.random_range(0..origins.len())];
    let forward: bool = rng.random();
    let first_end = usize::from(rng.random::<bool>());
    let edge = &ctx.graph.edges[e as usize];
    let from = if forward { edge.from } else { edge.to };
    let c = Chain::edge(ctx, from, ctx.half_edge(e, forward));
    let mut start = StartInstance {
        slots: Vec::new(),
        refs: Vec::new(),
        slot_of: vec![NONE; ctx.graph.vertices.len()],
        edge_used: vec![false; ctx.graph.edges.len()],
        active: Vec::new(),
        chains: Vec::new(),
    };
    start.add(c.start(), c.first_tangent);
    start.add(c.end(), c.last_tangent);
    start.take(&c);
    start.active[first_end] = true;
    let mut hyps = initial(ctx, starts, &c, e, forward);
    if hyps.is_empty() {
        return None;
    }
    grow(ctx, &mut start, &mut hyps);
    finish(ctx, &start, hyps)
}

/// The instances started by comparing the start edge `c` (edge `e`, walked `forward`) with
/// every other matchable directed edge of its scale, unmirrored and mirrored.
fn initial(ctx: &Context, starts: &[u32], c: &Chain, e: u32, forward: bool) -> Vec<Hypothesis> {
    let scale = ctx.scale(c.start());
    let mut hyps = Vec::new();
    for &e2 in starts {
        let edge = &ctx.graph.edges[e2 as usize];
        if ctx.scale(edge.from) != scale || !ctx.edge_matchable(e2) {
            continue;
        }
        for forward2 in [true, false] {
            let from2 = if forward2 { edge.from } else { edge.to };
            let m = Chain::edge(ctx, from2, ctx.half_edge(e2, forward2));
            for mirrored in [false, true] {
                if e2 == e && forward2 == forward && !mirrored {
                    continue; // the identity
                }
                if start_pair(ctx, c, &m, mirrored) < ctx.opts.min_edge_score {
                    continue;
                }
                let mut hyp = Hypothesis {
                    mirrored,
                    images: vec![m.start(), m.end()],
                    refs: vec![m.first_tangent, m.last_tangent],
                    edges: Vec::new(),
                    skipped: Vec::new(),
                    pairs: Vec::new(),
                    lines: Vec::new(),
                    version: 0,
                    caught_up: (0, 0),
                    ratio_sums: [0.0; 3],
                };
                hyp.take(0, c, &m);
                hyps.push(hyp);
            }
        }
    }
    hyps
}

/// The best matches of one slot's candidate lines in every instance, kept while neither the
/// candidates nor the instance change: a score depends only on the instance's own state and
/// on start-instance slots it maps, which a new, unmatched slot does not change.
#[derive(Default)]
struct SlotCache {
    candidates: Vec<Chain>,
    /// Per instance: its version when computed (`NONE`: never) and, per candidate, the best
    /// match.
    per_hyp: Vec<(u32, Vec<BestMatch>)>,
}

/// A candidate's best match in one instance and its score, if any scores enough.
type BestMatch = Option<(Chain, f64)>;

/// A best match of a candidate line in one instance.
struct Match {
    candidate: usize,
    hyp: usize,
    chain: Chain,
}

/// Instance growing: adds the candidate line with the highest expected benefit and its best
/// matches until no candidate matches any instance.
fn grow(ctx: &Context, start: &mut StartInstance, hyps: &mut [Hypothesis]) {
    let mut candidates: Vec<Chain> = Vec::new();
    let mut benefit: Vec<f64> = Vec::new();
    let mut matches: Vec<Match> = Vec::new();
    let mut lines: Vec<Chain> = Vec::new();
    let mut fresh: Vec<Chain> = Vec::new();
    let mut caches: Vec<SlotCache> = Vec::new();
    loop {
        candidates.clear();
        benefit.clear();
        matches.clear();
        caches.resize_with(start.slots.len(), SlotCache::default);
        for (s, cache) in caches.iter_mut().enumerate() {
            if !start.active[s] {
                continue;
            }
            let v = start.slots[s];
            fresh.clear();
            for h in ctx.adjacency.out_edges(v) {
                if ctx.edge_usable(h.edge) && !start.edge_used[h.edge as usize] {
                    chains(
                        ctx,
                        v,
                        *h,
                        |e| !start.edge_used[e as usize],
                        |w| start.slot(w).is_none(),
                        &mut fresh,
                    );
                }
            }
            if fresh.is_empty() {
                continue;
            }
            if cache.candidates != fresh {
                cache.candidates.clone_from(&fresh);
                cache.per_hyp.clear();
            }
            cache.per_hyp.resize(hyps.len(), (NONE, Vec::new()));
            let base = candidates.len();
            candidates.extend_from_slice(&fresh);
            benefit.resize(candidates.len(), 0.0);
            for (k, hyp) in hyps.iter().enumerate() {
                let v2 = hyp.images[s];
                if v2 == NONE {
                    continue;
                }
                let (version, best) = &mut cache.per_hyp[k];
                if *version != hyp.version {
                    match_lines(ctx, hyp, v2, &mut lines);
                    best.clear();
                    best.extend(
                        fresh
                            .iter()
                            .map(|c| best_match(ctx, start, hyp, s, c, &lines)),
                    );
                    *version = hyp.version;
                }
                for (i, found) in best.iter().enumerate() {
                    if let Some((m, p)) = found {
                        benefit[base + i] += p;
                        matches.push(Match {
                            candidate: base + i,
                            hyp: k,
                            chain: *m,
                        });
                    }
                }
            }
        }
        // Highest benefit; ties: the earlier candidate (shorter chains come first).
        let chosen = (0..benefit.len()).filter(|&i| benefit[i] > 0.0).fold(
            None,
            |best: Option<usize>, i| match best {
                Some(b) if benefit[b] >= benefit[i] => Some(b),
                _ => Some(i),
            },
        );
        let Some(ci) = chosen else {
            if start.active.iter().all(|&a| a) {
                return;
            }
            start.active.iter_mut().for_each(|a| *a = true);
            continue;
        };
        let c = candidates[ci];
        let line = start.chains.len();
        start.take(&c);
        let slot = match start.slot(c.end()) {
            Some(s) => s,
            None => {
                for hyp in hyps.iter_mut() {
                    hyp.images.push(NONE);
                    hyp.refs.push(Vector3::zeros());
                }
                start.add(c.end(), c.last_tangent)
            }
        };
        start.active[slot] = true;
        for m in matches.iter().filter(|m| m.candidate == ci) {
            let hyp = &mut hyps[m.hyp];
            if hyp.images[slot] == NONE {
                hyp.images[slot] = m.chain.end();
                hyp.refs[slot] = m.chain.last_tangent;
            }
            hyp.take(line, &c, &m.chain);
        }
        for hyp in hyps.iter_mut() {
            catch_up(ctx, start, hyp, &mut lines);
        }
    }
}

/// Matches in `hyp` the start instance's lines it has not matched yet but now can (one of
/// their ends mapped), until none is left: a line taken while `hyp` could not reach it yet.
fn catch_up(ctx: &Context, start: &StartInstance, hyp: &mut Hypothesis, buf: &mut Vec<Chain>) {
    // Lines tried at the instance's current version failed and would fail again.
    let (version, tried) = hyp.caught_up;
    let mut first = if version == hyp.version { tried } else { 0 };
    while first < start.chains.len() {
        let before = hyp.version;
        for (line, c) in start.chains.iter().enumerate().skip(first) {
            if hyp.lines.get(line).copied().unwrap_or(false) {
                continue;
            }
            for c in [*c, c.reversed()] {
                let Some(slot) = start.slot(c.start()) else {
                    continue;
                };
                let v2 = hyp.images[slot];
                if v2 == NONE {
                    continue;
                }
                match_lines(ctx, hyp, v2, buf);
                if let Some((m, _)) = best_match(ctx, start, hyp, slot, &c, buf) {
                    let end = start.slot(c.end()).expect("line ends are in the instance");
                    if hyp.images[end] == NONE {
                        hyp.images[end] = m.end();
                        hyp.refs[end] = m.last_tangent;
                    }
                    hyp.take(line, &c, &m);
                    break;
                }
            }
        }
        // Something was taken: the instance changed, so every line may match now.
        first = if hyp.version == before {
            start.chains.len()
        } else {
            0
        };
    }
    hyp.caught_up = (hyp.version, start.chains.len());
}

/// The lines `hyp` may still take from its vertex `v2`, into `out` (cleared first).
fn match_lines(ctx: &Context, hyp: &Hypothesis, v2: u32, out: &mut Vec<Chain>) {
    out.clear();
    for h in ctx.adjacency.out_edges(v2) {
        if ctx.edge_matchable(h.edge) && !hyp.edges.contains(&h.edge) {
            chains(
                ctx,
                v2,
                *h,
                |e| ctx.edge_matchable(e) && !hyp.edges.contains(&e),
                |w| !hyp.images.contains(&w),
                out,
            );
        }
    }
}

/// The best match among `lines` in `hyp` of the start instance's line `c` leaving slot
/// `slot`, if it scores at least `min_edge_score` (among equal scores the shorter chain).
fn best_match(
    ctx: &Context,
    start: &StartInstance,
    hyp: &Hypothesis,
    slot: usize,
    c: &Chain,
    lines: &[Chain],
) -> BestMatch {
    let mut best: BestMatch = None;
    for m in lines {
        let p = extension(ctx, start, hyp, slot, c, m);
        let better = best
            .as_ref()
            .is_none_or(|(bm, bp)| p > *bp || (p == *bp && m.steps().len() < bm.steps().len()));
        if better {
            best = Some((*m, p));
        }
    }
    best.filter(|&(_, p)| p >= ctx.opts.min_edge_score && p > 0.0)
}

/// Filters the grown instances (`k_min`, duplicates, `min_relative_size`), prunes the start
/// instance to what they matched and scores the set.
fn finish(ctx: &Context, start: &StartInstance, hyps: Vec<Hypothesis>) -> Option<Found> {
    let opts = ctx.opts;
    let mut kept: Vec<Hypothesis> = hyps
        .into_iter()
        .filter(|h| h.mapped() >= opts.k_min)
        .collect();
    // Larger and less length-distorting first (`sigma_dispersion`; stable: ties keep their
    // order). The other instances are vertex-disjoint from each other (an overlapping
    // one is another hypothesis about an already explained subgraph); they may overlap the
    // start instance (a subgraph symmetric to itself), but not as a map fixing more than
    // half of their vertices (the identity, nearly).
    let weight = |h: &Hypothesis| {
        let size = (h.mapped() + h.pairs.len()) as f64;
        size * (-h.length_dispersion() / opts.sigma_dispersion).exp()
    };
    kept.sort_by(|a, b| weight(b).total_cmp(&weight(a)));
    let mut taken = vec![false; ctx.graph.vertices.len()];
    let mut accepted: Vec<Hypothesis> = Vec::new();
    for h in kept {
        let images = || h.images.iter().filter(|&&v| v != NONE);
        let fixed = h
            .images
            .iter()
            .zip(&start.slots)
            .filter(|(a, b)| a == b)
            .count();
        if 2 * fixed <= h.mapped() && images().all(|&v| !taken[v as usize]) {
            images().for_each(|&v| taken[v as usize] = true);
            accepted.push(h);
        }
    }
    // Fragments: instances mapping much less than the set's subgraph, counted in graph
    // elements (vertices and the start instance's edges of the lines matched).
    let edges = |lines: &[bool]| -> usize {
        (start.chains.iter().zip(lines))
            .filter(|(_, &m)| m)
            .map(|(c, _)| c.steps().len())
            .sum()
    };
    let mut any_line = vec![false; start.chains.len()];
    for h in &accepted {
        for (a, &m) in any_line.iter_mut().zip(&h.lines) {
            *a |= m;
        }
    }
    let subgraph = (0..start.slots.len())
        .filter(|&s| accepted.iter().any(|h| h.images[s] != NONE))
        .count()
        + edges(&any_line);
    // Each instance counts with the same length-dispersion discount as in the ranking: a
    // map whose lines stretch inconsistently (a wrong automorphism, a distractor piece
    // that happens to share degrees and angles) is worth less than its size.
    accepted.retain(|h| {
        let discount = (-h.length_dispersion() / opts.sigma_dispersion).exp();
        discount * (h.mapped() + edges(&h.lines)) as f64 >= opts.min_relative_size * subgraph as f64
    });
    if accepted.len() + 1 < opts.min_instances {
        return None;
    }
    let mut found = Found {
        set: InstanceSet {
            score: 0.0,
            instances: Vec::with_capacity(accepted.len() + 1),
        },
        edges: Vec::new(),
        vertices: Vec::new(),
    };
    // The start instance: the slots and lines some instance matched.
    let mut slot_matched = vec![false; start.slots.len()];
    let mut line_matched = vec![false; start.chains.len()];
    for h in &accepted {
        for (s, &v) in h.images.iter().enumerate() {
            slot_matched[s] |= v != NONE;
        }
        for &(line, _) in &h.pairs {
            line_matched[line] = true;
        }
    }
    let mut vertices: Vec<(u32, u32)> = (0..start.slots.len())
        .filter(|&s| slot_matched[s])
        .map(|s| (start.slots[s], start.slots[s]))
        .collect();
    vertices.sort_unstable();
    let mut edges: Vec<EdgeCorrespondence> = Vec::new();
    for (line, c) in start.chains.iter().enumerate() {
        if line_matched[line] {
            found.vertices.extend_from_slice(c.skipped());
            edges.extend(c.steps().iter().map(|s| EdgeCorrespondence {
                start_edge: s.edge,
                edge: s.edge,
                reversed: false,
            }));
        }
    }
    edges.sort_unstable();
    found.set.instances.push(DiscreteInstance {
        mirrored: false,
        vertices,
        edges,
    });
    for h in accepted {
        let mut vertices: Vec<(u32, u32)> = start
            .slots
            .iter()
            .zip(&h.images)
            .filter(|&(_, &v)| v != NONE)
            .map(|(&a, &b)| (a, b))
            .collect();
        vertices.sort_unstable();
        let mut edges: Vec<EdgeCorrespondence> = h.pairs.iter().map(|&(_, p)| p).collect();
        edges.sort_unstable();
        edges.dedup();
        found.edges.extend_from_slice(&h.edges);
        found.vertices.extend_from_slice(&h.skipped);
        found.set.instances.push(DiscreteInstance {
            mirrored: h.mirrored,
            vertices,
            edges,
        });
    }
    for inst in &found.set.instances {
        found.vertices.extend(inst.vertices.iter().map(|&(_, v)| v));
    }
    found
        .edges
        .extend(found.set.instances[0].edges.iter().map(|p| p.start_edge));
    found.edges.sort_unstable();
    found.edges.dedup();
    found.vertices.sort_unstable();
    found.vertices.dedup();
    found.set.score = set_score(opts.set_score, opts.lambda, &found.set.instances);
    Some(found)
}

/// The score of a set whose instance i has nᵢ vertex plus edge correspondences.
fn set_score(rule: SetScore, lambda: f64, instances: &[DiscreteInstance]) -> f64 {
    let terms = instances.iter().map(|i| {
        let n = (i.vertices.len() + i.edges.len()) as f64;
        (n, 1.0 - (-lambda * n).exp())
    });
    match rule {
        SetScore::Product => terms.map(|(_, p)| p).product(),
        SetScore::Sum => terms.map(|(_, p)| p).sum(),
        SetScore::Elements => terms.map(|(n, p)| n * p).sum(),
    }
}

/// Calls `emit` with the edge correspondences of line `c` matched with line `m`: each edge
/// of one paired with each edge of the other whose share of the arc length overlaps its own.
fn correspondences(c: &Chain, m: &Chain, mut emit: impl FnMut(EdgeCorrespondence)) {
    let mi = intervals(m);
    for (a, lo, hi) in intervals(c) {
        for &(b, lo2, hi2) in &mi {
            if hi.min(hi2) > lo.max(lo2) {
                emit(EdgeCorrespondence {
                    start_edge: a.edge,
                    edge: b.edge,
                    reversed: a.forward != b.forward,
                });
            }
        }
    }
}

/// The edges of `chain` with the share of its arc length each covers, as [lo, hi) ⊂ [0, 1].
fn intervals(chain: &Chain) -> Vec<(Step, f64, f64)> {
    let weight = |l: f64| l.max(f64::MIN_POSITIVE);
    let total: f64 = chain.steps().iter().map(|s| weight(s.length)).sum();
    let mut at = 0.0;
    chain
        .steps()
        .iter()
        .map(|s| {
            let lo = at;
            at += weight(s.length) / total;
            (*s, lo, at)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An instance with `n` graph elements (all vertex correspondences; only the count
    /// matters to the score).
    fn instance(n: u32) -> DiscreteInstance {
        DiscreteInstance {
            mirrored: false,
            vertices: (0..n).map(|v| (v, v)).collect(),
            edges: Vec::new(),
        }
    }

    #[test]
    fn elements_score_prefers_whole_instances_to_more_fragments() {
        // The relief-rigid case of the module docs: four whole leaves against five
        // fragments (one on a distractor).
        let whole: Vec<_> = [22, 24, 22, 21].map(instance).into();
        let fragments: Vec<_> = [18, 16, 16, 16, 9].map(instance).into();
        let score = |rule, set: &[DiscreteInstance]| set_score(rule, 0.2, set);
        assert!(score(SetScore::Elements, &whole) > score(SetScore::Elements, &fragments));
        // Σ pᵢ saturates and counts instances: the fragments win there.
        assert!(score(SetScore::Sum, &whole) < score(SetScore::Sum, &fragments));
        // Both additive rules grow with a further instance; the product only falls.
        let more: Vec<_> = whole.iter().cloned().chain([instance(10)]).collect();
        for rule in [SetScore::Elements, SetScore::Sum] {
            assert!(score(rule, &more) > score(rule, &whole));
        }
        assert!(score(SetScore::Product, &more) < score(SetScore::Product, &whole));
    }
}
