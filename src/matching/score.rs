//! The edge score P(e, e′): five criteria, each a Gaussian normalised to [0, 1] (see the
//! module docs of [`super`] for the definitions).

use nalgebra::Vector3;

use super::chain::{Chain, Context};
use super::grow::{Hypothesis, StartInstance, NONE};
use super::CurvatureCriterion;

/// Each vertex a chain passes over multiplies its score by this, so that feature skipping
/// wins over the plain edge only when it matches clearly better.
const SKIP_FACTOR: f64 = 0.8;

/// `exp(−½ x²)`: a Gaussian density normalised to 1 at 0.
fn gauss(x: f64) -> f64 {
    (-0.5 * x * x).exp()
}

/// Peaks of different Gaussian-curvature sign never correspond (crossings and dead ends
/// carry sign 0).
fn same_sign(ctx: &Context, a: u32, b: u32) -> bool {
    ctx.graph.vertices[a as usize].sign == ctx.graph.vertices[b as usize].sign
}

/// The length and curvature criteria of chain `c` against chain `m` (`mirrored`: `m`'s
/// bending counts reversed), at scale `eps`.
fn line_score(ctx: &Context, c: &Chain, m: &Chain, mirrored: bool, eps: f64) -> f64 {
    let opts = ctx.opts;
    let mut p = 1.0;
    if opts.match_lengths {
        p *= gauss((c.length - m.length) / (opts.sigma_length * eps));
    }
    let orientation = if mirrored { -1.0 } else { 1.0 };
    let (k, k2) = (c.curvature() * eps, orientation * m.curvature() * eps);
    let sigma = opts.sigma_curvature;
    p * match opts.curvature {
        CurvatureCriterion::Ignore => 1.0,
        CurvatureCriterion::Value => gauss((k - k2) / sigma),
        CurvatureCriterion::Sign if k * k2 < 0.0 => gauss((-k * k2).sqrt() / sigma),
        CurvatureCriterion::Sign => 1.0,
    }
}

/// The geodesic distance from `a` to `b` on the surface, cut off at the radius.
fn geodesic(ctx: &Context, a: u32, b: u32) -> f64 {
    let radius = ctx.opts.geodesic_radius * ctx.scale(a);
    ctx.geodesics.distance(a, b).unwrap_or(radius).min(radius)
}

/// P(start edge, candidate) for a new instance: structure (degrees at both ends), length,
/// curvature and the geodesic distance between the ends.
pub(super) fn start_pair(ctx: &Context, c: &Chain, m: &Chain, mirrored: bool) -> f64 {
    let (a, b, a2, b2) = (c.start(), c.end(), m.start(), m.end());
    if !same_sign(ctx, a, a2) || !same_sign(ctx, b, b2) {
        return 0.0;
    }
    let opts = ctx.opts;
    let eps = ctx.scale(a);
    let mut p = line_score(ctx, c, m, mirrored, eps);
    if opts.match_structure && (ctx.degree(a) != ctx.degree(a2) || ctx.degree(b) != ctx.degree(b2))
    {
        p *= opts.structure_penalty;
    }
    if opts.match_geodesics {
        let d = geodesic(ctx, a, b) - geodesic(ctx, a2, b2);
        p *= gauss(d / (opts.sigma_geodesic * eps));
    }
    p
}

/// P(c, m) for growing: the start instance's candidate `c`, leaving its vertex in slot
/// `slot`, against `m`, leaving that slot's image in `hyp`.
pub(super) fn extension(
    ctx: &Context,
    start: &StartInstance,
    hyp: &Hypothesis,
    slot: usize,
    c: &Chain,
    m: &Chain,
) -> f64 {
    let (u, u2) = (c.end(), m.end());
    if !same_sign(ctx, u, u2) {
        return 0.0;
    }
    // The correspondence u → u2 must keep the map injective and single-valued.
    let known = start.slot(u).map(|s| hyp.images[s]);
    let closes = match known {
        Some(image) if image == u2 => true,
        Some(image) if image != NONE => return 0.0,
        _ if hyp.images.contains(&u2) => return 0.0,
        _ => false,
    };
    let opts = ctx.opts;
    let eps = ctx.scale(u);
    let skipped = c.skipped().len() + m.skipped().len();
    let mut p = line_score(ctx, c, m, hyp.mirrored, eps) * SKIP_FACTOR.powi(skipped as i32);
    if opts.match_structure && !structure_agrees(ctx, start, hyp, c, m, closes) {
        p *= opts.structure_penalty;
    }
    if opts.match_angles {
        let orientation = if hyp.mirrored { -1.0 } else { 1.0 };
        let (v, v2) = (c.start(), m.start());
        let a = angle(&start.refs[slot], &c.first_tangent, ctx.normal(v));
        let a2 = orientation * angle(&hyp.refs[slot], &m.first_tangent, ctx.normal(v2));
        let sigma = opts.sigma_angle_degrees.to_radians();
        p *= gauss(wrap(a - a2) / sigma);
    }
    if opts.match_geodesics && !closes {
        let (mut sum, mut count) = (0.0, 0usize);
        for (&w, &w2) in start.slots.iter().zip(&hyp.images) {
            if w2 != NONE {
                let d = geodesic(ctx, u, w) - geodesic(ctx, u2, w2);
                sum += d * d;
                count += 1;
            }
        }
        if count > 0 {
            let deviation = if opts.geodesic_product {
                sum.sqrt()
            } else {
                (sum / count as f64).sqrt()
            };
            p *= gauss(deviation / (opts.sigma_geodesic * eps));
        }
    }
    p
}

/// The structure check of a new correspondence `c.end() → m.end()`: equal degrees and, for
/// a vertex new to the instance, every edge to an already matched vertex present on both
/// sides (the chains' own start vertices aside, which feature skipping may have passed).
fn structure_agrees(
    ctx: &Context,
    start: &StartInstance,
    hyp: &Hypothesis,
    c: &Chain,
    m: &Chain,
    closes: bool,
) -> bool {
    let (u, u2) = (c.end(), m.end());
    if ctx.degree(u) != ctx.degree(u2) {
        return false;
    }
    if closes {
        return true;
    }
    let forward = ctx.adjacency.out_edges(u).iter().all(|h| {
        h.to == c.start()
            || start
                .slot(h.to)
                .map(|s| hyp.images[s])
                .is_none_or(|w2| w2 == NONE || ctx.adjacent(u2, w2))
    });
    forward
        && ctx.adjacency.out_edges(u2).iter().all(|h| {
            h.to == m.start()
                || hyp
                    .images
                    .iter()
                    .position(|&w2| w2 == h.to)
                    .is_none_or(|s| ctx.adjacent(u, start.slots[s]))
        })
}

/// The angle from `reference` to `t` about `normal`, counter-clockwise seen from outside,
/// in (−π, π].
fn angle(reference: &Vector3<f64>, t: &Vector3<f64>, normal: &Vector3<f64>) -> f64 {
    normal.dot(&reference.cross(t)).atan2(reference.dot(t))
}

/// `x` wrapped into (−π, π].
fn wrap(x: f64) -> f64 {
    let tau = std::f64::consts::TAU;
    let y = x.rem_euclid(tau);
    if y > std::f64::consts::PI {
        y - tau
    } else {
        y
    }
}
