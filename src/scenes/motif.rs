//! Motifs: crease drawings in a 2D motif frame, and their placement on a plate.
//!
//! A [`Motif`] is a set of polylines (the crease lines, embossed as ridges) plus a closed
//! outline whose inside belongs to the motif's footprint. Coordinates are model units in the
//! motif's own frame `(u, v)`, centred on the drawing's bounding box. A [`Placement`] puts a
//! motif on the plate: an optional smooth warp of the motif frame ([`Warp`]), an optional
//! mirror `v → −v`, a rotation and a translation.

use std::f64::consts::PI;

use nalgebra::{Matrix2, Vector2};

/// A 2D point or vector.
pub(crate) type V2 = Vector2<f64>;

/// Polylines are sampled with segments no longer than this (model units): fine enough that
/// the chord error (≈ 10⁻⁵) is far below the ridge width.
const STROKE_STEP: f64 = 0.003;

/// A crease drawing with its footprint outline and landmark points.
#[derive(Debug, Clone)]
pub(crate) struct Motif {
    /// Crease segments.
    segments: Vec<[V2; 2]>,
    /// Closed outline (last vertex joins the first); its inside (non-zero winding) is part
    /// of the footprint.
    fill: Vec<V2>,
    /// Distinctive points (junctions, ends, midpoints) in motif coordinates.
    pub landmarks: Vec<V2>,
    /// Largest distance of a crease point from the origin.
    pub radius: f64,
}

impl Motif {
    /// Builds a motif from strokes, recentring everything on the strokes' bounding box.
    fn new(strokes: &[Vec<V2>], fill: Vec<V2>, landmarks: Vec<V2>) -> Self {
        let points = strokes.iter().flatten();
        let (mut lo, mut hi) = (V2::repeat(f64::INFINITY), V2::repeat(f64::NEG_INFINITY));
        for p in points {
            lo = lo.inf(p);
            hi = hi.sup(p);
        }
        let c = (lo + hi) / 2.0;
        let segments: Vec<[V2; 2]> = strokes
            .iter()
            .flat_map(|s| s.windows(2).map(move |w| [w[0] - c, w[1] - c]))
            .collect();
        let radius = segments
            .iter()
            .flat_map(|s| s.iter().map(|p| p.norm()))
            .fold(0.0, f64::max);
        Motif {
            segments,
            fill: fill.into_iter().map(|p| p - c).collect(),
            landmarks: landmarks.into_iter().map(|p| p - c).collect(),
            radius,
        }
    }

    /// True when `p` lies inside the outline (non-zero winding rule).
    fn inside(&self, p: V2) -> bool {
        let n = self.fill.len();
        let mut winding = 0i32;
        for i in 0..n {
            let (a, b) = (self.fill[i], self.fill[(i + 1) % n]);
            let side = (b - a).perp(&(p - a));
            if a.y <= p.y && b.y > p.y && side > 0.0 {
                winding += 1;
            } else if a.y > p.y && b.y <= p.y && side < 0.0 {
                winding -= 1;
            }
        }
        winding != 0
    }
}

/// Squared distance from `p` to the segment `[a, b]`.
fn segment_distance_squared(p: V2, [a, b]: [V2; 2]) -> f64 {
    let ab = b - a;
    let t = ((p - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0);
    (p - a - ab * t).norm_squared()
}

/// Inside/outside state of a bin of a [`MotifIndex`].
#[derive(Debug, Clone, Copy, PartialEq)]
enum Coverage {
    Inside,
    Outside,
    /// An outline edge passes near the bin: test exactly.
    Boundary,
}

/// Uniform bins over a motif answering "distance to the nearest crease, when below
/// `cutoff`" and "inside the outline?" in constant time per query (instead of scanning
/// every segment), so scenes of 2M vertices generate in a few seconds.
#[derive(Debug, Clone)]
pub(crate) struct MotifIndex {
    lo: V2,
    cell: f64,
    dims: [usize; 2],
    cutoff: f64,
    /// Bin `b` holds the segments `items[start[b]..start[b + 1]]` (those within `cutoff`).
    start: Vec<u32>,
    items: Vec<u32>,
    coverage: Vec<Coverage>,
}

impl MotifIndex {
    /// Indexes `motif` for crease distances below `cutoff` (model units, > 0).
    pub fn new(motif: &Motif, cutoff: f64) -> Self {
        let cell = cutoff;
        let (mut lo, mut hi) = (V2::repeat(f64::INFINITY), V2::repeat(f64::NEG_INFINITY));
        for p in motif.segments.iter().flatten().chain(&motif.fill) {
            lo = lo.inf(p);
            hi = hi.sup(p);
        }
        lo -= V2::repeat(2.0 * cutoff);
        hi += V2::repeat(2.0 * cutoff);
        let dims = [0, 1].map(|i| ((hi[i] - lo[i]) / cell).ceil() as usize + 1);
        let bins = |a: V2, b: V2, pad: f64| {
            let (l, h) = (a.inf(&b) - V2::repeat(pad), a.sup(&b) + V2::repeat(pad));
            let r = move |i: usize| {
                let k0 = ((l[i] - lo[i]) / cell).floor().max(0.0) as usize;
                let k1 = (((h[i] - lo[i]) / cell).floor() as usize).min(dims[i] - 1);
                k0..=k1
            };
            r(1).flat_map(move |y| r(0).map(move |x| y * dims[0] + x))
        };
        let mut pairs: Vec<(u32, u32)> = motif
            .segments
            .iter()
            .enumerate()
            .flat_map(|(k, [a, b])| bins(*a, *b, cutoff).map(move |bin| (bin as u32, k as u32)))
            .collect();
        pairs.sort_unstable();
        let mut start = vec![0u32; dims[0] * dims[1] + 1];
        for &(bin, _) in &pairs {
            start[bin as usize + 1] += 1;
        }
        for b in 1..start.len() {
            start[b] += start[b - 1];
        }
        let mut coverage = vec![Coverage::Outside; dims[0] * dims[1]];
        let n = motif.fill.len();
        for i in 0..n {
            for bin in bins(motif.fill[i], motif.fill[(i + 1) % n], 0.0) {
                coverage[bin] = Coverage::Boundary;
            }
        }
        for (bin, c) in coverage.iter_mut().enumerate() {
            if *c == Coverage::Outside {
                let centre =
                    lo + V2::new((bin % dims[0]) as f64 + 0.5, (bin / dims[0]) as f64 + 0.5) * cell;
                if motif.inside(centre) {
                    *c = Coverage::Inside;
                }
            }
        }
        MotifIndex {
            lo,
            cell,
            dims,
            cutoff,
            start,
            items: pairs.into_iter().map(|(_, k)| k).collect(),
            coverage,
        }
    }

    /// The bin of `p`, if `p` is inside the indexed area.
    fn bin(&self, p: V2) -> Option<usize> {
        let q = (p - self.lo) / self.cell;
        let (x, y) = (q.x.floor(), q.y.floor());
        (x >= 0.0 && y >= 0.0 && (x as usize) < self.dims[0] && (y as usize) < self.dims[1])
            .then(|| y as usize * self.dims[0] + x as usize)
    }

    /// Distance from `p` to the nearest crease of `motif` when below the cutoff.
    pub fn crease_distance(&self, motif: &Motif, p: V2) -> Option<f64> {
        let bin = self.bin(p)?;
        let items = &self.items[self.start[bin] as usize..self.start[bin + 1] as usize];
        let d2 = items
            .iter()
            .map(|&k| segment_distance_squared(p, motif.segments[k as usize]))
            .fold(f64::INFINITY, f64::min);
        (d2 < self.cutoff * self.cutoff).then(|| d2.sqrt())
    }

    /// True when `p` lies inside the outline of `motif`.
    pub fn inside(&self, motif: &Motif, p: V2) -> bool {
        match self.bin(p).map(|b| self.coverage[b]) {
            None | Some(Coverage::Outside) => false,
            Some(Coverage::Inside) => true,
            Some(Coverage::Boundary) => motif.inside(p),
        }
    }
}

/// Samples the curve `f` on t ∈ [0, 1] with segments of at most [`STROKE_STEP`], given an
/// upper bound of its length.
fn curve(f: impl Fn(f64) -> V2, length: f64) -> Vec<V2> {
    let n = (length / STROKE_STEP).ceil().max(1.0) as usize;
    (0..=n).map(|k| f(k as f64 / n as f64)).collect()
}

/// A straight stroke from `a` to `b`.
fn line(a: V2, b: V2) -> Vec<V2> {
    curve(|t| a + (b - a) * t, (b - a).norm())
}

/// A circular arc around `c` of radius `r` from angle `a0` to `a1` (radians).
fn arc(c: V2, r: f64, a0: f64, a1: f64) -> Vec<V2> {
    curve(
        |t| {
            let a = a0 + (a1 - a0) * t;
            c + V2::new(a.cos(), a.sin()) * r
        },
        r * (a1 - a0).abs(),
    )
}

/// A leaf, 0.285 long (blade 0.24, stem 0.045) and 0.155 wide: outline, midrib, stem and
/// three veins at 45° that alternate sides (left, right, left), so the leaf has no mirror
/// symmetry of its own. Junctions are ≥ 0.045 apart along every crease (midrib pieces 0.06,
/// 0.05, 0.05, 0.08; veins 0.098, 0.075, 0.047).
pub(crate) fn leaf() -> Motif {
    const HALF_LENGTH: f64 = 0.12;
    const HALF_WIDTH: f64 = 0.072;
    const STEM: f64 = 0.045;
    // Half-width of the blade at u; widest behind the middle, pointed at both ends.
    let b = |u: f64| {
        let t = u / HALF_LENGTH;
        HALF_WIDTH * (1.0 - t * t) * (1.0 - 0.4 * t)
    };
    let upper = curve(
        |t| {
            let u = -HALF_LENGTH + 2.0 * HALF_LENGTH * t;
            V2::new(u, b(u))
        },
        0.35,
    );
    let lower: Vec<V2> = upper.iter().map(|p| V2::new(p.x, -p.y)).collect();
    let base = V2::new(-HALF_LENGTH, 0.0);
    let tip = V2::new(HALF_LENGTH, 0.0);
    let stem_end = V2::new(-HALF_LENGTH - STEM, 0.0);
    let mut strokes = vec![upper.clone(), lower.clone(), line(stem_end, tip)];
    let mut landmarks = vec![base, tip, stem_end, V2::new(-0.02, b(-0.02))];
    for (u0, side) in [(-0.06, 1.0), (-0.01, -1.0), (0.04, 1.0)] {
        let root = V2::new(u0, 0.0);
        let dir = V2::new(1.0, side).normalize();
        // Bisection for where the vein (at 45° towards the tip) meets the outline.
        let (mut lo, mut hi) = (0.0, 0.25);
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            let p = root + dir * mid;
            if p.y.abs() < b(p.x) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let end = root + dir * lo;
        strokes.push(line(root, end));
        landmarks.extend([root, end, (root + end) / 2.0]);
    }
    let mut fill = upper;
    fill.extend(lower.into_iter().rev());
    Motif::new(&strokes, fill, landmarks)
}

/// A pentagram of circumradius 0.08 (distractor): five crossings of degree 4.
pub(crate) fn star() -> Motif {
    const R: f64 = 0.08;
    let corner = |k: usize| {
        let a = PI / 2.0 + 2.0 * PI * (2 * k) as f64 / 5.0;
        V2::new(a.cos(), a.sin()) * R
    };
    let corners: Vec<V2> = (0..=5).map(corner).collect();
    let strokes: Vec<Vec<V2>> = corners.windows(2).map(|w| line(w[0], w[1])).collect();
    let fill = corners[..5].to_vec();
    Motif::new(&strokes, fill, corners[..5].to_vec())
}

/// A wheel of radius 0.075 with three spokes (distractor).
pub(crate) fn wheel() -> Motif {
    const R: f64 = 0.075;
    let o = V2::zeros();
    let mut strokes = vec![arc(o, R, 0.0, 2.0 * PI)];
    let mut landmarks = vec![o];
    for k in 0..3 {
        let a = PI / 2.0 + 2.0 * PI * k as f64 / 3.0;
        let rim = V2::new(a.cos(), a.sin()) * R;
        strokes.push(line(o, rim));
        landmarks.push(rim);
    }
    let fill = arc(o, R, 0.0, 2.0 * PI);
    Motif::new(&strokes, fill, landmarks)
}

/// A gothic window 0.2 wide and 0.42 high, mirror-symmetric about `u = 0`: sill, jambs and
/// an equilateral pointed arch, a mullion from sill to apex, a transom at the springing line
/// and a tracery circle (radius 0.035) on the mullion. Junctions are ≥ 0.05 apart.
pub(crate) fn gothic_window() -> Motif {
    const HW: f64 = 0.1; // half width
    const SILL: f64 = -0.21;
    const SPRING: f64 = 0.04;
    let apex = V2::new(0.0, SPRING + 3f64.sqrt() * HW);
    let circle_c = V2::new(0.0, SPRING + 0.085);
    const CIRCLE_R: f64 = 0.035;
    let (sl, sr) = (V2::new(-HW, SILL), V2::new(HW, SILL));
    let (jl, jr) = (V2::new(-HW, SPRING), V2::new(HW, SPRING));
    // Left arch: centred on the right springing point, from the left springing point up to
    // the apex; the right arch mirrors it.
    let left_arch = arc(jr, 2.0 * HW, PI, PI * 2.0 / 3.0);
    let right_arch = arc(jl, 2.0 * HW, 0.0, PI / 3.0);
    let strokes = vec![
        line(sl, sr),
        line(sl, jl),
        line(sr, jr),
        left_arch.clone(),
        right_arch.clone(),
        line(V2::new(0.0, SILL), apex),
        line(jl, jr),
        arc(circle_c, CIRCLE_R, 0.0, 2.0 * PI),
    ];
    let mut fill = vec![sl, sr];
    fill.extend(right_arch);
    fill.extend(left_arch.into_iter().rev());
    let landmarks = vec![
        sl,
        sr,
        jl,
        jr,
        apex,
        V2::new(0.0, SILL),
        V2::new(0.0, SPRING),
        circle_c - V2::new(0.0, CIRCLE_R),
        circle_c + V2::new(0.0, CIRCLE_R),
        circle_c - V2::new(CIRCLE_R, 0.0),
        circle_c + V2::new(CIRCLE_R, 0.0),
        V2::new(-HW, (SILL + SPRING) / 2.0),
        V2::new(HW, (SILL + SPRING) / 2.0),
        V2::new(-HW / 2.0, SILL),
        V2::new(HW / 2.0, SILL),
    ];
    Motif::new(&strokes, fill, landmarks)
}

/// A smooth non-isometric warp of the motif frame: a linear part (anisotropic scale and
/// shear) plus Gaussian bumps, `w(p) = A p + Σ aₖ exp(−|p − cₖ|² / 2σ²)`. The bumps are
/// small enough (|aₖ|/σ ≤ 0.15) that the warp stays a diffeomorphism.
#[derive(Debug, Clone)]
pub(crate) struct Warp {
    /// Linear part.
    pub linear: Matrix2<f64>,
    /// Bumps: (centre, displacement, σ).
    pub bumps: Vec<(V2, V2, f64)>,
}

impl Warp {
    /// w(p).
    pub fn apply(&self, p: V2) -> V2 {
        self.bumps.iter().fold(self.linear * p, |acc, (c, a, s)| {
            acc + a * (-(p - c).norm_squared() / (2.0 * s * s)).exp()
        })
    }

    /// The Jacobian ∂w/∂p.
    fn jacobian(&self, p: V2) -> Matrix2<f64> {
        self.bumps.iter().fold(self.linear, |acc, (c, a, s)| {
            let d = p - c;
            let g = (-d.norm_squared() / (2.0 * s * s)).exp();
            acc - a * d.transpose() * (g / (s * s))
        })
    }

    /// w⁻¹(q) by Newton's method from the inverse of the linear part.
    pub fn invert(&self, q: V2) -> V2 {
        let linear_inv = self.linear.try_inverse().unwrap_or_else(Matrix2::identity);
        let mut p = linear_inv * q;
        for _ in 0..30 {
            let r = self.apply(p) - q;
            if r.norm() < 1e-14 {
                break;
            }
            let step = self.jacobian(p).try_inverse().unwrap_or(linear_inv) * r;
            p -= step;
        }
        p
    }
}

/// A motif placed on the plate.
#[derive(Debug, Clone)]
pub(crate) struct Placement {
    /// The drawing.
    pub motif: Motif,
    /// Position of the motif origin on the plate.
    pub center: V2,
    /// Rotation, radians counter-clockwise.
    pub angle: f64,
    /// Mirror `v → −v` (applied before the rotation).
    pub mirrored: bool,
    /// Warp of the motif frame (applied first).
    pub warp: Option<Warp>,
    /// Radius around `center` outside which the motif has no influence.
    reach: f64,
}

impl Placement {
    /// Places `motif`; `margin` is the footprint's extent beyond the creases (model units).
    pub fn new(
        motif: Motif,
        center: V2,
        angle: f64,
        mirrored: bool,
        warp: Option<Warp>,
        margin: f64,
    ) -> Self {
        // The warp moves points by at most max |w(p)| / |p| times over the motif's disc.
        let stretch = warp.as_ref().map_or(1.0, |w| {
            (0..64)
                .map(|k| {
                    let a = 2.0 * PI * k as f64 / 64.0;
                    let p = V2::new(a.cos(), a.sin()) * motif.radius;
                    w.apply(p).norm() / motif.radius
                })
                .fold(1.0, f64::max)
        });
        let reach = (motif.radius + margin) * stretch * 1.1;
        Placement {
            motif,
            center,
            angle,
            mirrored,
            warp,
            reach,
        }
    }

    /// Motif coordinates of the plate point `p`, or `None` when `p` is out of reach.
    pub fn to_motif(&self, p: V2) -> Option<V2> {
        let d = p - self.center;
        if d.norm_squared() > self.reach * self.reach {
            return None;
        }
        let (s, c) = self.angle.sin_cos();
        let mut local = V2::new(c * d.x + s * d.y, -s * d.x + c * d.y);
        if self.mirrored {
            local.y = -local.y;
        }
        Some(self.warp.as_ref().map_or(local, |w| w.invert(local)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn index_agrees_with_brute_force() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for motif in [leaf(), star(), wheel(), gothic_window()] {
            let cutoff = 0.018;
            let index = MotifIndex::new(&motif, cutoff);
            let r = motif.radius + 0.05;
            for _ in 0..20_000 {
                let p = V2::new(rng.random_range(-r..r), rng.random_range(-r..r));
                let brute = motif
                    .segments
                    .iter()
                    .map(|s| segment_distance_squared(p, *s))
                    .fold(f64::INFINITY, f64::min)
                    .sqrt();
                let expected = (brute < cutoff).then_some(brute);
                assert_eq!(index.crease_distance(&motif, p), expected, "{p}");
                assert_eq!(index.inside(&motif, p), motif.inside(p), "{p}");
            }
        }
    }

    #[test]
    fn leaf_junctions_are_well_separated() {
        // Landmarks: base, tip, stem end, widest point, then (root, end, midpoint) per vein.
        let marks = leaf().landmarks;
        let junctions = [0, 1, 2, 4, 5, 7, 8, 10, 11].map(|k| marks[k]);
        for (i, a) in junctions.iter().enumerate() {
            for b in &junctions[i + 1..] {
                // The straight distance bounds the distance along the creases from below.
                assert!(
                    (a - b).norm() >= 0.045 - 1e-12,
                    "{:?} {:?}",
                    a.as_slice(),
                    b.as_slice()
                );
            }
        }
    }

    #[test]
    fn warp_inverse_round_trips() {
        let warp = Warp {
            linear: Matrix2::new(1.25, 0.15, 0.0, 0.8),
            bumps: vec![(V2::new(0.04, 0.02), V2::new(0.006, -0.008), 0.05)],
        };
        for k in 0..100 {
            let a = k as f64 * 0.7;
            let p = V2::new(a.cos(), a.sin()) * (0.002 * k as f64);
            // Newton converges to the stopping tolerance (1e-14) on a near-affine map.
            assert!((warp.invert(warp.apply(p)) - p).norm() < 1e-12);
        }
    }
}
