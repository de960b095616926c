//! One symmetry set made dense (paper §6, last two paragraphs): the urshape cut from the
//! start instance, every instance aligned to it, and region growing over all instances at
//! once.
//!
//! 1. *Urshape:* the samples inside the axis-aligned bounding box of the matched features
//!    (the sources of all initial constraints) grown by `domain_margin`·ε, that are connected
//!    (topology graph, inside the box) to a feature.
//! 2. *Alignment:* [`align`] for every instance but the start one (whose deformation is the
//!    identity), in parallel.
//! 3. *Region growing:* a breadth-first front over the urshape's topology starts at the
//!    sample nearest the seed (near the start edge; when the front dies out it restarts at
//!    the next matched feature it has not reached). At each sample `u` every instance `k`
//!    maps it to `f_k(u)`, snapped to the nearest sample `t_k`. Instance `k` is *affected*
//!    when `t_k` is already claimed by another instance (fronts collide; the start instance
//!    claims the urshape samples themselves) or when the image mismatches: more than half
//!    of `u`'s closed topology neighbourhood fails the per-sample test (point-to-plane
//!    distance above `residual_threshold`·ε or 3 times the measured noise level σ̂,
//!    farther than `max_pair_distance`·ε from the surface, or normals more than
//!    `max_normal_angle_degrees` apart), a median filter against the single samples noise
//!    makes fail. The front stops at `u` only when at least `collision_fraction` of the
//!    instances (at least one) are affected; otherwise `u` is accepted, each unaffected
//!    instance claims its `t_k`, and the front moves on. An instance whose images mostly
//!    land on those of an earlier one (a duplicate hypothesis of the discrete match) is
//!    dropped first, or every front would collide at once; so is an instance whose
//!    alignment failed on much of the urshape while the others' did not (`drop_failed`),
//!    or its mismatches would stop every front; and an instance that claimed less than
//!    `min_instance_fraction` of the start instance's samples is dropped and the front
//!    grown again without it (it would be dropped from the result anyway, but its
//!    mismatches had stopped the others). Only samples within `tight_margin`·ε of a
//!    matched feature (or of a given detail point: any feature line) are grown into;
//!    afterwards the unclaimed pockets the grown region encloses are accepted under the
//!    same test: first the components of samples off that band which do not reach the
//!    domain's border (the band is their wall even where the front did not reach it, so
//!    a gap torn into it by noise does not let a motif's whole inside leak out), then
//!    those of all open samples (see the tight-instance note in the module docs of
//!    [`crate::deform`]).
//! 4. *Dense instances:* each instance's claimed samples are completed by the target samples
//!    next to them that lie within one sample spacing of the instance's deformed urshape
//!    (snapping leaves gaps where the two samplings differ) and within the residual
//!    threshold, breadth-first over the topology graph.
//! 5. *Domain growth:* when an accepted sample is next to a sample outside the domain, the
//!    box grows by `domain_margin`·ε, the urshape is cut again, the alignments continue
//!    warm-started from the previous deformations, and the region is grown again
//!    (at most `max_domain_growths` times).

use std::collections::VecDeque;

use nalgebra::{Point3, Vector3};
use rayon::prelude::*;

use super::icp::{align, Alignment, InitialConstraints, PointPair, PolylinePair, Target};
use super::{DeformOptions, Deformation};
use crate::error::{ensure_arg, Result};
use crate::features::FeatureGraph;
use crate::progress::{Progress, Ticker};
use crate::spatial::PointIndex;
use crate::surface::SampledSurface;

/// Marks "none" in per-sample arrays.
const NONE: u32 = u32::MAX;

/// One instance of a symmetry set, as the discrete matching found it.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct InstanceInput {
    /// True when the instance is a mirror image of the start instance.
    pub mirrored: bool,
    /// Correspondences from the start instance to this one (ignored for the start instance
    /// itself).
    pub constraints: InitialConstraints,
}

impl InstanceInput {
    /// The constraints of a discrete feature-graph match: feature vertex pairs
    /// `(start-instance vertex, this instance's vertex)` as point pairs, and edge pairs
    /// `(start edge, edge, reversed)` as polyline pairs (the edge's polyline reversed when
    /// `reversed`), all indices into `graph`. An edge that takes part in more than one pair
    /// (feature skipping matched a chain of edges) gives no polyline pair, since it maps
    /// onto only part of its partner; its vertices still constrain it. Pairs with an index
    /// out of range are ignored.
    pub fn from_feature_match(
        graph: &FeatureGraph,
        mirrored: bool,
        vertices: &[(u32, u32)],
        edges: &[(u32, u32, bool)],
    ) -> Self {
        let vertex = |v: u32| graph.vertices.get(v as usize).map(|v| v.position);
        let points = vertices
            .iter()
            .filter_map(|&(a, b)| {
                Some(PointPair {
                    source: vertex(a)?,
                    target: vertex(b)?,
                })
            })
            .collect();
        let once = |e: u32, side: fn(&(u32, u32, bool)) -> u32| {
            edges.iter().filter(|p| side(p) == e).count() == 1
        };
        let polylines = edges
            .iter()
            .filter(|&&(a, b, _)| once(a, |p| p.0) && once(b, |p| p.1))
            .filter_map(|&(a, b, reversed)| {
                let source = graph.edges.get(a as usize)?.polyline.clone();
                let mut target = graph.edges.get(b as usize)?.polyline.clone();
                if reversed {
                    target.reverse();
                }
                Some(PolylinePair { source, target })
            })
            .collect();
        InstanceInput {
            mirrored,
            constraints: InitialConstraints { points, polylines },
        }
    }
}

/// One symmetry set to be made dense.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SymmetryInput {
    /// Instance 0 is the start instance (the urshape is cut from it); at least two.
    pub instances: Vec<InstanceInput>,
    /// Where region growing starts (a point near the start edge, model units); `None`
    /// starts at the first matched feature.
    pub seed: Option<Point3<f64>>,
    /// Further feature-line points of the surface (e.g. every feature-graph polyline),
    /// model units: region growing may also claim samples within `tight_margin`·ε of these,
    /// so an instance reaches its motif's unmatched lines (where all instances still agree)
    /// but not the featureless background.
    pub detail: Vec<Point3<f64>>,
}

/// A dense instance.
#[derive(Debug, Clone)]
pub struct DenseInstance {
    /// Maps the urshape onto this instance (the identity for the start instance).
    pub deformation: Deformation,
    /// The instance's samples (indices into the surface's samples), ascending.
    pub samples: Vec<u32>,
    /// `(urshape sample, instance sample)` for every instance sample (some urshape samples
    /// may appear more than once), ascending by instance sample.
    pub correspondence: Vec<(u32, u32)>,
    /// True when the instance is a mirror image of the urshape.
    pub mirrored: bool,
    /// RMS point-to-plane residual of the urshape samples mapped onto the instance, model
    /// units (0 for the start instance).
    pub residual: f64,
}

/// A dense symmetry set.
#[derive(Debug, Clone)]
pub struct DenseSymmetry {
    /// The urshape's samples (the grown part of the start instance), ascending.
    pub urshape: Vec<u32>,
    /// Instance 0 is the start instance; instances smaller than `min_instance_fraction` of
    /// the urshape are left out (so fewer than two may remain).
    pub instances: Vec<DenseInstance>,
    /// How often the domain had to grow.
    pub domain_growths: usize,
}

impl DenseSymmetry {
    /// The caller vertices of every instance (those whose nearest sample, by
    /// `surface.vertex_to_sample`, is in the instance), ascending.
    pub fn instance_vertices(&self, surface: &SampledSurface) -> Vec<Vec<u32>> {
        // Instances of one set are disjoint, so one label per sample suffices.
        let mut label = vec![NONE; surface.len()];
        for (k, inst) in self.instances.iter().enumerate() {
            for &t in &inst.samples {
                label[t as usize] = k as u32;
            }
        }
        let mut out = vec![Vec::new(); self.instances.len()];
        for (v, &t) in surface.vertex_to_sample.iter().enumerate() {
            if let Some(k) = label.get(t as usize).filter(|&&k| k != NONE) {
                out[*k as usize].push(v as u32);
            }
        }
        out
    }
}

/// Aligns and grows the symmetry set `input` on `surface` (indexed by `index`, built from
/// `surface.positions`), with `normals` (unit, one per sample) for the point-to-plane
/// constraints and the mismatch test: the pipeline passes the curvature stage's MLS
/// normals, which average the noise of the samples' own over the MLS window. Reports
/// `progress`, ending with 1.0.
///
/// Errors: `InvalidArgument` for bad options, fewer than two instances, an instance other
/// than the start one without constraints, a normal count other than the sample count, or
/// non-finite input; `Cancelled` when the progress callback asks to stop.
pub fn dense(
    surface: &SampledSurface,
    index: &PointIndex,
    normals: &[Vector3<f64>],
    input: &SymmetryInput,
    opts: &DeformOptions,
    progress: &mut Progress,
) -> Result<DenseSymmetry> {
    opts.validate()?;
    ensure_arg(normals.len() == surface.len(), || {
        format!("{} normals for {} samples", normals.len(), surface.len())
    })?;
    ensure_arg(input.instances.len() >= 2, || {
        format!(
            "a symmetry set needs at least two instances, got {}",
            input.instances.len()
        )
    })?;
    ensure_arg(
        input.instances[1..]
            .iter()
            .all(|i| !i.constraints.is_empty()),
        || "every instance but the start one needs initial constraints".into(),
    )?;
    ensure_arg(
        input
            .seed
            .is_none_or(|p| p.coords.iter().all(|c| c.is_finite())),
        || "the seed must be finite".into(),
    )?;
    let scale = surface.scale;
    let pairs: Vec<_> = input.instances[1..]
        .iter()
        .map(|i| i.constraints.pairs())
        .collect();
    let features: Vec<Point3<f64>> = pairs.iter().flatten().map(|p| p.source).collect();
    ensure_arg(
        features
            .iter()
            .all(|p| p.coords.iter().all(|c| c.is_finite())),
        || "initial constraints must be finite".into(),
    )?;
    ensure_arg(
        input
            .detail
            .iter()
            .all(|p| p.coords.iter().all(|c| c.is_finite())),
        || "detail points must be finite".into(),
    )?;
    let mut near_features = features.clone();
    near_features.extend_from_slice(&input.detail);
    let feature_index = PointIndex::new(&near_features);
    let mut seeds: Vec<u32> = input.seed.iter().map(|p| nearest(index, p)).collect();
    seeds.extend(features.iter().map(|p| nearest(index, p)));

    let (mut lo, mut hi) = features.iter().fold(
        (
            Vector3::repeat(f64::INFINITY),
            Vector3::repeat(f64::NEG_INFINITY),
        ),
        |(lo, hi), p| (lo.inf(&p.coords), hi.sup(&p.coords)),
    );
    let margin = Vector3::repeat(opts.domain_margin * scale);
    let target = Target {
        normals,
        ..Target::new(surface, index)
    };
    let rounds = opts.max_domain_growths + 1;
    let mut previous: Vec<Option<Deformation>> = vec![None; input.instances.len()];
    let mut disagreeing = vec![false; input.instances.len()];
    let mut round = 0;
    loop {
        let mut p = progress.sub(
            round as f64 / rounds as f64,
            (round + 1) as f64 / rounds as f64,
        );
        lo -= margin;
        hi += margin;
        let domain = cut(surface, &seeds, lo, hi);
        let source: Vec<Point3<f64>> = domain
            .iter()
            .map(|&s| surface.positions[s as usize])
            .collect();
        let normals: Vec<Vector3<f64>> = domain.iter().map(|&s| normals[s as usize]).collect();
        let others = input.instances.len() - 1;
        let aligned = p.sub(0.0, 0.8).polled(|ticker| {
            (0..others)
                .into_par_iter()
                .map(|k| {
                    let a = align(
                        &source,
                        &normals,
                        &target,
                        &input.instances[k + 1].constraints,
                        opts,
                        previous[k + 1].as_ref(),
                        ticker,
                    );
                    ticker.advance(1.0 / others as f64);
                    a
                })
                .collect::<Vec<_>>()
        })?;
        let aligned: Vec<Alignment> = aligned.into_iter().collect::<Result<_>>()?;
        let mut deformations = vec![Deformation::identity()];
        deformations.extend(aligned.into_iter().map(|a| a.deformation));
        if round == 0 {
            disagreeing = disagreeing_instances(
                &input.detail,
                lo,
                hi,
                &deformations,
                &feature_index,
                scale,
                opts,
            );
        }
        let grown = p.sub(0.8, 1.0).polled(|ticker| {
            grow(
                surface,
                &target,
                &domain,
                &feature_index,
                &seeds,
                &deformations,
                &disagreeing,
                opts,
                ticker,
            )
        })??;
        p.report(1.0)?;
        if !grown.touched_border || round + 1 == rounds {
            progress.report(1.0)?;
            return Ok(finish(input, deformations, grown, round, opts));
        }
        previous = deformations.into_iter().map(Some).collect();
        round += 1;
    }
}

/// Per instance: true when its alignment disagrees with the feature lines (see
/// [`DeformOptions::min_feature_agreement`]). An instance's *agreement* is the fraction of
/// the detail points inside the box `[lo, hi]` (the first urshape's) that land, deformed,
/// within [`AGREEMENT_RADIUS`]·ε of a detail point or matched feature (`features`); it
/// disagrees when that is below `min_feature_agreement` times the best agreement of the
/// set's other instances. Never the start instance, never without detail points.
fn disagreeing_instances(
    detail: &[Point3<f64>],
    lo: Vector3<f64>,
    hi: Vector3<f64>,
    deformations: &[Deformation],
    features: &PointIndex,
    scale: f64,
    opts: &DeformOptions,
) -> Vec<bool> {
    let inside = |q: &&Point3<f64>| (0..3).all(|a| q[a] >= lo[a] && q[a] <= hi[a]);
    let points: Vec<&Point3<f64>> = detail.iter().filter(inside).collect();
    let radius = AGREEMENT_RADIUS * scale;
    let agreement: Vec<f64> = deformations
        .iter()
        .skip(1)
        .map(|d| {
            let agree = points
                .par_iter()
                .filter(|q| {
                    features
                        .nearest(&d.evaluate(q))
                        .is_some_and(|nb| nb.distance <= radius)
                })
                .count();
            agree as f64 / points.len().max(1) as f64
        })
        .collect();
    let best = agreement.iter().copied().fold(0.0, f64::max);
    let mut out = vec![false; deformations.len()];
    if !points.is_empty() {
        for (k, a) in agreement.iter().enumerate() {
            out[k + 1] = *a < opts.min_feature_agreement * best;
        }
    }
    out
}

/// How close a deformed detail point must come to a detail point to agree, in ε (see
/// [`disagreeing_instances`]): the feature lines' positions are accurate to about ε/2 on
/// either side.
const AGREEMENT_RADIUS: f64 = 1.5;

/// The nearest sample to `p`.
fn nearest(index: &PointIndex, p: &Point3<f64>) -> u32 {
    index.nearest(p).map_or(0, |nb| nb.index)
}

/// The samples inside the box `[lo, hi]` connected to a seed inside it, ascending.
fn cut(surface: &SampledSurface, seeds: &[u32], lo: Vector3<f64>, hi: Vector3<f64>) -> Vec<u32> {
    let inside = |s: u32| {
        let p = surface.positions[s as usize].coords;
        (0..3).all(|a| p[a] >= lo[a] && p[a] <= hi[a])
    };
    let mut seen = vec![false; surface.len()];
    let mut queue: VecDeque<u32> = VecDeque::new();
    let mut out = Vec::new();
    for &s in seeds {
        if inside(s) && !seen[s as usize] {
            seen[s as usize] = true;
            queue.push_back(s);
        }
    }
    while let Some(s) = queue.pop_front() {
        out.push(s);
        for (t, _) in surface.topology.neighbours(s) {
            if !seen[t as usize] && inside(t) {
                seen[t as usize] = true;
                queue.push_back(t);
            }
        }
    }
    out.sort_unstable();
    out
}

/// What region growing produced.
struct Grown {
    /// The instance that claimed each sample (by sample index), or [`NONE`].
    owner: Vec<u32>,
    /// Per instance, `(urshape sample, instance sample)` pairs with the pair's
    /// point-to-plane residual.
    pairs: Vec<Vec<(u32, u32, f64)>>,
    /// True when an accepted sample borders a sample outside the domain.
    touched_border: bool,
}

/// State of an urshape sample during growing.
#[derive(Clone, Copy, PartialEq, Eq)]
enum State {
    Open,
    Queued,
    Accepted,
    Stopped,
    /// Open, in a pocket component found to reach the domain's border in the current round
    /// (not searched again from its other samples; open again for the next round).
    Leaking,
}

/// Region growing over the domain `domain` (see the module docs, steps 3 and 4). Advances
/// `ticker` and returns `Err(Cancelled)` soon after it is cancelled.
#[allow(clippy::too_many_arguments)]
fn grow(
    surface: &SampledSurface,
    target: &Target,
    domain: &[u32],
    features: &PointIndex,
    seeds: &[u32],
    deformations: &[Deformation],
    disagreeing: &[bool],
    opts: &DeformOptions,
    ticker: &Ticker,
) -> Result<Grown> {
    let k_count = deformations.len();
    let mut local = vec![NONE; surface.len()];
    for (i, &s) in domain.iter().enumerate() {
        local[s as usize] = i as u32;
    }
    let mut images = images(surface, target, domain, &local, deformations, opts, ticker);
    ticker.check()?;
    // Samples within the tight margin of a matched feature, by domain index.
    let near = opts.tight_margin * surface.scale;
    let core: Vec<bool> = domain
        .par_iter()
        .map(|&s| {
            features
                .nearest(&surface.positions[s as usize])
                .is_some_and(|nb| nb.distance <= near)
        })
        .collect();
    ticker.check()?;
    ticker.advance(0.1);
    let disagreeing: Vec<usize> = (1..k_count).filter(|&k| disagreeing[k]).collect();
    for &k in &disagreeing {
        drop_instance(&mut images, domain.len(), k_count, k);
    }
    // `drop_duplicates` counts an instance dropped before it as left.
    let active = drop_duplicates(&mut images, &core, domain, k_count) - disagreeing.len();
    let mut active = active - drop_failed(&mut images, &core, domain.len(), k_count);
    // The front; an instance that claims too little to be kept (`min_instance_fraction`)
    // would still have stopped the others' fronts at its mismatches: it is dropped and the
    // front grown again without it.
    let mut grown = loop {
        let grown = front(surface, domain, &local, &core, seeds, &images, active, opts);
        let pairs = &grown.pairs;
        let min = opts.min_instance_fraction * pairs[0].len() as f64;
        let small: Vec<usize> = (1..k_count)
            .filter(|&k| images[k] != Some((DROPPED, 0.0)) && (pairs[k].len() as f64) < min)
            .collect();
        if small.is_empty() {
            break grown;
        }
        for &k in &small {
            drop_instance(&mut images, domain.len(), k_count, k);
        }
        active -= small.len();
        ticker.check()?;
    };
    for (k, f) in deformations.iter().enumerate().skip(1) {
        ticker.check()?;
        complete(
            surface,
            target,
            f,
            k as u32,
            &mut grown.owner,
            &mut grown.pairs[k],
            opts,
        );
    }
    Ok(grown)
}

/// One breadth-first front over the domain (module docs, step 3) and the enclosed pockets,
/// with `active` instances not dropped from `images`.
#[allow(clippy::too_many_arguments)]
fn front(
    surface: &SampledSurface,
    domain: &[u32],
    local: &[u32],
    core: &[bool],
    seeds: &[u32],
    images: &[Option<(u32, f64)>],
    active: usize,
    opts: &DeformOptions,
) -> Grown {
    let k_count = images.len() / domain.len().max(1);
    let need = ((opts.collision_fraction * active as f64).ceil() as usize).max(1);
    let mut owner = vec![NONE; surface.len()];
    let mut state = vec![State::Open; domain.len()];
    let mut pairs: Vec<Vec<(u32, u32, f64)>> = vec![Vec::new(); k_count];
    let mut touched_border = false;

    // Tries to accept local sample `i`; true when accepted.
    let visit = |i: usize, owner: &mut [u32], pairs: &mut [Vec<(u32, u32, f64)>]| {
        let image = &images[i * k_count..(i + 1) * k_count];
        let affected = image
            .iter()
            .enumerate()
            .filter(|(k, im)| match im {
                None => true,
                Some((DROPPED, _)) => false,
                Some((t, _)) => owner[*t as usize] != NONE && owner[*t as usize] != *k as u32,
            })
            .count();
        if affected >= need {
            return false;
        }
        for (k, im) in image.iter().enumerate() {
            if let Some((t, r)) = im.filter(|&(t, _)| t != DROPPED) {
                let o = &mut owner[t as usize];
                if *o == NONE || *o == k as u32 {
                    *o = k as u32;
                    pairs[k].push((domain[i], t, r));
                }
            }
        }
        true
    };

    // The front; when it dies out it restarts at the next open core seed.
    let mut queue: VecDeque<u32> = VecDeque::new();
    let mut seeds = seeds.iter().copied();
    while let Some(i) = queue.pop_front().or_else(|| {
        let l = seeds.find(|&s| {
            let l = local[s as usize];
            l != NONE && core[l as usize] && state[l as usize] == State::Open
        })?;
        Some(local[l as usize])
    }) {
        let i = i as usize;
        if !visit(i, &mut owner, &mut pairs) {
            state[i] = State::Stopped;
            continue;
        }
        state[i] = State::Accepted;
        for (t, _) in surface.topology.neighbours(domain[i]) {
            let l = local[t as usize];
            if l == NONE {
                touched_border = true;
            } else if state[l as usize] == State::Open && core[l as usize] {
                state[l as usize] = State::Queued;
                queue.push_back(l);
            }
        }
    }

    // Enclosed pockets: components of open samples that do not reach the domain border,
    // first of those off the core (the core's band around the features is their wall
    // even where the front did not reach it: on noisy input a gap in it would otherwise
    // let the whole inside of a motif leak out to the border), then of all.
    let mut component = Vec::new();
    for walled in [true, false] {
        for start in 0..domain.len() {
            if state[start] != State::Open || (walled && core[start]) {
                continue;
            }
            component.clear();
            let mut enclosed = true;
            state[start] = State::Queued;
            queue.push_back(start as u32);
            while let Some(i) = queue.pop_front() {
                component.push(i);
                for (t, _) in surface.topology.neighbours(domain[i as usize]) {
                    let l = local[t as usize];
                    if l == NONE {
                        enclosed = false;
                    } else if state[l as usize] == State::Open && !(walled && core[l as usize]) {
                        state[l as usize] = State::Queued;
                        queue.push_back(l);
                    }
                }
            }
            if enclosed {
                component.sort_unstable();
                for &i in &component {
                    if visit(i as usize, &mut owner, &mut pairs) {
                        state[i as usize] = State::Accepted;
                    }
                }
            } else {
                for &i in &component {
                    state[i as usize] = State::Leaking;
                }
            }
        }
        for s in state.iter_mut().filter(|s| **s == State::Leaking) {
            *s = State::Open;
        }
    }

    Grown {
        owner,
        pairs,
        touched_border,
    }
}

/// Marks a dropped instance in the image table: it neither claims samples nor counts as
/// affected.
const DROPPED: u32 = NONE - 1;

/// Marks instance `k` dropped in the image table of `len` domain samples: every entry
/// becomes [`DROPPED`].
fn drop_instance(images: &mut [Option<(u32, f64)>], len: usize, k_count: usize, k: usize) {
    for i in 0..len {
        images[i * k_count + k] = Some((DROPPED, 0.0));
    }
}

/// Duplicate hypotheses (two instances of the discrete match on one motif, or one on the
/// start instance itself) make every front collide at once. An instance whose images of the
/// core samples land, for more than half of them, on the images of an earlier instance
/// (the start instance first) is dropped: its entries become the [`DROPPED`] marker.
/// Returns the number of instances left.
fn drop_duplicates(
    images: &mut [Option<(u32, f64)>],
    core: &[bool],
    domain: &[u32],
    k_count: usize,
) -> usize {
    let cover = |images: &[Option<(u32, f64)>], k: usize| -> Vec<u32> {
        let mut c: Vec<u32> = (0..domain.len())
            .filter(|&i| core[i])
            .filter_map(|i| images[i * k_count + k].map(|(t, _)| t))
            .filter(|&t| t != DROPPED)
            .collect();
        c.sort_unstable();
        c.dedup();
        c
    };
    let mut kept: Vec<Vec<u32>> = vec![cover(images, 0)];
    for k in 1..k_count {
        let mine = cover(images, k);
        let duplicate = kept.iter().any(|other| {
            let shared = mine
                .iter()
                .filter(|t| other.binary_search(t).is_ok())
                .count();
            2 * shared > mine.len()
        });
        if duplicate {
            drop_instance(images, domain.len(), k_count, k);
        } else {
            kept.push(mine);
        }
    }
    kept.len()
}

/// An instance whose images of the core samples mismatch for more than this fraction of
/// them, and for more than [`FAILED_OVER_MEDIAN`] times the median fraction of the other
/// instances, failed its alignment (see [`drop_failed`]).
const FAILED_MISMATCH: f64 = 0.2;

/// See [`FAILED_MISMATCH`].
const FAILED_OVER_MEDIAN: f64 = 2.5;

/// An instance whose alignment failed on much of the core (a wrong discrete match, or a
/// deformation the regulariser cannot follow) would stop every front at its mismatches,
/// since one instance in five is enough to stop them. With at least three instances besides
/// the start one, an instance whose core mismatch fraction exceeds [`FAILED_MISMATCH`] and
/// [`FAILED_OVER_MEDIAN`] times the median of the others is dropped (its entries become
/// [`DROPPED`]): windows-general's fourth window, a mirrored 5-vertex match, mismatched on
/// 0.38–0.39 of the core where the others did on 0.07–0.11. Returns the number dropped.
fn drop_failed(
    images: &mut [Option<(u32, f64)>],
    core: &[bool],
    len: usize,
    k_count: usize,
) -> usize {
    let cores = core.iter().filter(|&&c| c).count().max(1) as f64;
    // Per instance but the start one: the core mismatch fraction, None when dropped.
    let fraction: Vec<Option<f64>> = (1..k_count)
        .map(|k| {
            if images[k] == Some((DROPPED, 0.0)) {
                return None;
            }
            let bad = (0..len)
                .filter(|&i| core[i] && images[i * k_count + k].is_none())
                .count();
            Some(bad as f64 / cores)
        })
        .collect();
    let live: Vec<f64> = fraction.iter().flatten().copied().collect();
    if live.len() < 3 {
        return 0;
    }
    let mut dropped = 0;
    for (j, f) in fraction.iter().enumerate() {
        let Some(f) = *f else { continue };
        let mut others: Vec<f64> = fraction
            .iter()
            .enumerate()
            .filter(|&(o, _)| o != j)
            .filter_map(|(_, g)| *g)
            .collect();
        others.sort_by(f64::total_cmp);
        let median = others[others.len() / 2];
        if f > FAILED_MISMATCH && f > FAILED_OVER_MEDIAN * median {
            drop_instance(images, len, k_count, j + 1);
            dropped += 1;
        }
    }
    dropped
}

/// The point-to-plane distance above which an image mismatches, model units:
/// `residual_threshold`·ε, or [`RESIDUAL_OVER_NOISE`] times the input's noise level when
/// that is larger (both surfaces' samples carry the noise).
fn residual_limit(surface: &SampledSurface, opts: &DeformOptions) -> f64 {
    (opts.residual_threshold * surface.scale).max(RESIDUAL_OVER_NOISE * surface.noise)
}

/// See [`residual_limit`]: on relief-rigid-noisy (σ̂ = 0.29 ε) 0.5 ε stopped every front
/// within a fifth of each leaf (0 of 3 found), 1 ε found 2 of 3.
const RESIDUAL_OVER_NOISE: f64 = 3.0;

/// Per domain sample and instance (row-major, instance fastest): the snapped image and its
/// point-to-plane residual, or `None` when it mismatches. `local` maps samples to domain
/// indices ([`NONE`] outside). A sample mismatches for an instance when more than half of
/// its closed neighbourhood in the domain (itself and its topology neighbours) fails the
/// per-sample test, a median filter: on noisy input single samples fail at random (their
/// residuals and normals carry the noise), and each would stop a front, since one
/// instance in five suffices. Advances `ticker` by 0.8 in all; once it is cancelled the
/// remaining samples are skipped (all `None`).
fn images(
    surface: &SampledSurface,
    target: &Target,
    domain: &[u32],
    local: &[u32],
    deformations: &[Deformation],
    opts: &DeformOptions,
    ticker: &Ticker,
) -> Vec<Option<(u32, f64)>> {
    let scale = surface.scale;
    let cos_max = opts.max_normal_angle_degrees.to_radians().cos();
    let h = opts.grid_spacing * scale;
    let limit = residual_limit(surface, opts);
    // The per-sample test: (snapped image, residual, passes).
    let raw: Vec<(u32, f64, bool)> = domain
        .par_iter()
        .flat_map_iter(|&s| {
            let skip = ticker.is_cancelled();
            ticker.advance(0.7 / domain.len() as f64);
            let (x, n) = (surface.positions[s as usize], target.normals[s as usize]);
            deformations.iter().map(move |f| {
                if skip {
                    return (NONE, 0.0, false);
                }
                let p = f.evaluate(&x);
                let t = target.nearest(&p);
                let (pt, nt) = (target.positions[t as usize], target.normals[t as usize]);
                let r = nt.dot(&(p - pt)).abs();
                let normal = (f.evaluate(&(x + n * h)) - p).try_normalize(1e-12);
                let ok = r <= limit
                    && (p - pt).norm() <= opts.max_pair_distance * scale
                    && normal.is_some_and(|m| m.dot(&nt) >= cos_max);
                (t, r, ok)
            })
        })
        .collect();
    let k_count = deformations.len();
    let raw = &raw;
    let passes = move |j: usize, k: usize| raw[j * k_count + k].2;
    (0..domain.len())
        .into_par_iter()
        .flat_map_iter(|i| {
            ticker.advance(0.1 / domain.len() as f64);
            let ring = move || {
                surface
                    .topology
                    .neighbours(domain[i])
                    .map(|(t, _)| local[t as usize])
                    .filter(|&l| l != NONE)
                    .map(|l| l as usize)
            };
            let size = 1 + ring().count();
            (0..k_count).map(move |k| {
                let (t, r, _) = raw[i * k_count + k];
                let passing = usize::from(passes(i, k)) + ring().filter(|&j| passes(j, k)).count();
                (t != NONE && 2 * passing >= size).then_some((t, r))
            })
        })
        .collect()
}

/// Completes instance `k`'s claimed samples (see the module docs, step 4).
fn complete(
    surface: &SampledSurface,
    target: &Target,
    f: &Deformation,
    k: u32,
    owner: &mut [u32],
    pairs: &mut Vec<(u32, u32, f64)>,
    opts: &DeformOptions,
) {
    let sources: Vec<u32> = pairs.iter().map(|&(u, _, _)| u).collect();
    let deformed: Vec<Point3<f64>> = sources
        .iter()
        .map(|&u| f.evaluate(&surface.positions[u as usize]))
        .collect();
    let index = PointIndex::new(&deformed);
    let mut queue: VecDeque<u32> = pairs.iter().map(|&(_, t, _)| t).collect();
    let threshold = residual_limit(surface, opts);
    while let Some(t) = queue.pop_front() {
        for (s, _) in surface.topology.neighbours(t) {
            if owner[s as usize] != NONE {
                continue;
            }
            let Some(nb) = index.nearest(&target.positions[s as usize]) else {
                continue;
            };
            let d = deformed[nb.index as usize];
            let r = target.normals[s as usize]
                .dot(&(d - target.positions[s as usize]))
                .abs();
            if nb.distance <= surface.spacing && r <= threshold {
                owner[s as usize] = k;
                pairs.push((sources[nb.index as usize], s, r));
                queue.push_back(s);
            }
        }
    }
}

/// The output of one symmetry set.
fn finish(
    input: &SymmetryInput,
    deformations: Vec<Deformation>,
    grown: Grown,
    growths: usize,
    opts: &DeformOptions,
) -> DenseSymmetry {
    let mut instances: Vec<DenseInstance> = deformations
        .into_iter()
        .zip(grown.pairs)
        .zip(&input.instances)
        .enumerate()
        .map(|(k, ((deformation, pairs), inst))| {
            let residual = if k == 0 {
                0.0
            } else {
                super::icp::rms(pairs.iter().map(|&(_, _, r)| r))
            };
            let mut correspondence: Vec<(u32, u32)> =
                pairs.iter().map(|&(u, t, _)| (u, t)).collect();
            correspondence.sort_unstable_by_key(|&(u, t)| (t, u));
            let mut samples: Vec<u32> = correspondence.iter().map(|&(_, t)| t).collect();
            samples.dedup();
            DenseInstance {
                deformation,
                samples,
                correspondence,
                mirrored: inst.mirrored && k > 0,
                residual,
            }
        })
        .collect();
    let min = opts.min_instance_fraction * instances[0].samples.len() as f64;
    let mut k = 0;
    instances.retain(|inst| {
        k += 1;
        k == 1 || (!inst.samples.is_empty() && inst.samples.len() as f64 >= min)
    });
    DenseSymmetry {
        urshape: instances[0].samples.clone(),
        instances,
        domain_growths: growths,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::features::{FeatureEdge, FeatureVertex, VertexKind};

    fn vertex(x: f64) -> FeatureVertex {
        FeatureVertex {
            position: Point3::new(x, 0.0, 0.0),
            sample: 0,
            kind: VertexKind::DeadEnd,
            sign: 0,
            normal: Vector3::z(),
            scale: 1.0,
        }
    }

    fn edge(from: u32, to: u32, xs: &[f64]) -> FeatureEdge {
        FeatureEdge {
            from,
            to,
            length: 1.0,
            curvature: 0.0,
            tangents: [Vector3::x(), -Vector3::x()],
            path: Vec::new(),
            polyline: xs.iter().map(|&x| Point3::new(x, 0.0, 0.0)).collect(),
            normals: vec![Vector3::z(); xs.len()],
        }
    }

    #[test]
    fn feature_matches_become_point_and_polyline_pairs() {
        let graph = FeatureGraph {
            vertices: (0..6).map(|k| vertex(k as f64)).collect(),
            edges: vec![
                edge(0, 1, &[0.0, 0.5, 1.0]),
                edge(3, 4, &[3.0, 4.0]),
                edge(4, 5, &[4.0, 5.0]),
                edge(1, 2, &[1.0, 2.0]),
            ],
            ..FeatureGraph::default()
        };
        // Edge 0 maps reversed onto edge 1 and edge 3 onto edge 2; vertex 9 does not exist.
        let m = InstanceInput::from_feature_match(
            &graph,
            true,
            &[(0, 4), (1, 3), (9, 0)],
            &[(0, 1, true), (3, 2, false)],
        );
        assert!(m.mirrored);
        let points: Vec<(f64, f64)> = m
            .constraints
            .points
            .iter()
            .map(|p| (p.source.x, p.target.x))
            .collect();
        assert_eq!(points, vec![(0.0, 4.0), (1.0, 3.0)]);
        let lines = &m.constraints.polylines;
        assert_eq!(lines.len(), 2);
        assert_eq!(lines[0].target[0].x, 4.0);
        assert_eq!(lines[1].source[0].x, 1.0);
        // Edge 0 maps onto the chain of edges 1 and 2: only edge 3's pair remains.
        let chained = InstanceInput::from_feature_match(
            &graph,
            false,
            &[],
            &[(0, 1, false), (0, 2, false), (3, 3, false)],
        );
        assert_eq!(chained.constraints.polylines.len(), 1);
        assert_eq!(chained.constraints.polylines[0].source[0].x, 1.0);
    }

    /// An image table of `len` core samples where instance k (≥ 1) mismatches on the first
    /// `bad[k - 1]` samples.
    fn table(len: usize, bad: &[usize]) -> Vec<Option<(u32, f64)>> {
        let k_count = bad.len() + 1;
        (0..len * k_count)
            .map(|j| {
                let (i, k) = (j / k_count, j % k_count);
                (k == 0 || i >= bad[k - 1]).then_some((i as u32, 0.0))
            })
            .collect()
    }

    #[test]
    fn an_instance_failing_on_much_of_the_core_is_dropped() {
        let core = vec![true; 100];
        // Three good instances (5–11% mismatches) and one failed (39%), as measured on
        // windows-general.
        let mut images = table(100, &[11, 7, 39, 5]);
        assert_eq!(drop_failed(&mut images, &core, 100, 5), 1);
        assert!((0..100).all(|i| images[i * 5 + 3] == Some((DROPPED, 0.0))));
        assert!(images[5 * 50 + 2].is_some_and(|(t, _)| t != DROPPED));
        // Uniformly poor alignments (a hard deformation, not one wrong match) stay.
        let mut images = table(100, &[25, 30, 35, 28]);
        assert_eq!(drop_failed(&mut images, &core, 100, 5), 0);
        // With two instances besides the start one there is no majority to compare with.
        let mut images = table(100, &[5, 60]);
        assert_eq!(drop_failed(&mut images, &core, 100, 3), 0);
    }
}
