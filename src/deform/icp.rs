//! Deformable ICP (paper §6): a first thin-plate alignment from sparse feature
//! correspondences, then closest-point iterations with point-to-plane quadrics.
//!
//! Constraint points, fixed for the whole run: the initial pairs' sources and every source
//! sample, each also displaced along its source normal by the grid spacing `h`. The copy of
//! a pair `x → y` is `x + h n_x → y + h n_y` with the same quadric, which keeps the volumetric
//! problem well constrained (on a flat patch, nothing else says how the normal direction
//! maps).
//!
//! 1. *Initial alignment:* the pairs (points, and polylines mapped proportionally by arc
//!    length) with identity quadrics; nothing else.
//! 2. *Iterations:* for every deformed source sample `f(x)` its nearest target sample `t`
//!    (ignored when farther than `max_pair_distance`·ε or when the deformed normal, from
//!    `f(x + h n) − f(x)`, is more than `max_normal_angle_degrees` off `n_t`) gives the
//!    point-to-plane constraint `x → p_t` with quadric `n_t n_tᵀ`, and its copy; the initial
//!    pairs stay in, together weighing `feature_weight` times all closest-point pairs, so
//!    features hold the tangential sliding that point-to-plane terms leave free on flat
//!    parts. Each solve is warm-started.
//! 3. *Convergence:* when the RMS motion of the deformed samples between two iterations is
//!    below `icp_tolerance`·ε, or when an iteration lowers the RMS point-to-plane residual by
//!    less than 1% (the samples then only slide along the surface, which changes nothing
//!    that matters; on flat parts point-to-plane terms cannot stop that sliding), or after
//!    `icp_iterations` iterations.
//! 4. *Final pass:* one solve with the last correspondences in the Wendland basis, to a
//!    10 times tighter CG tolerance.
//!
//! The reported residual is the RMS point-to-plane distance `|n_t · (f(x) − p_t)|` of the
//! final deformation over the accepted closest-point pairs.

use nalgebra::{Matrix3, Point3, Vector3};
use rayon::prelude::*;

use super::grid::{Basis, Deformation, SparseGrid};
use super::solve::{Constraints, Regulariser, Sym3, System};
use super::DeformOptions;
use crate::error::{ensure_arg, Result};
use crate::progress::{Progress, Ticker};
use crate::spatial::PointIndex;
use crate::surface::SampledSurface;

/// A point correspondence: `source` (on the urshape) should map to `target`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointPair {
    /// Position on the urshape, model units.
    pub source: Point3<f64>,
    /// Its partner on the target, model units.
    pub target: Point3<f64>,
}

/// A line correspondence: the source polyline maps onto the target polyline proportionally
/// by arc length (start to start, end to end).
#[derive(Debug, Clone, PartialEq)]
pub struct PolylinePair {
    /// Polyline on the urshape, model units.
    pub source: Vec<Point3<f64>>,
    /// Its partner on the target, same direction, model units.
    pub target: Vec<Point3<f64>>,
}

/// The sparse correspondences that start the alignment.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct InitialConstraints {
    /// Matched feature vertices.
    pub points: Vec<PointPair>,
    /// Matched feature lines.
    pub polylines: Vec<PolylinePair>,
}

impl InitialConstraints {
    /// All constraints as point pairs: the points, then every source polyline point paired
    /// with the target point at the same fraction of arc length. Polylines with fewer than
    /// two points or zero length on either side are skipped.
    pub fn pairs(&self) -> Vec<PointPair> {
        let mut out = self.points.clone();
        for line in &self.polylines {
            let (src, dst) = (arc_lengths(&line.source), arc_lengths(&line.target));
            let (Some(&ls), Some(&lt)) = (src.last(), dst.last()) else {
                continue;
            };
            if line.source.len() < 2 || line.target.len() < 2 || ls <= 0.0 || lt <= 0.0 {
                continue;
            }
            let mut seg = 0;
            for (p, s) in line.source.iter().zip(&src) {
                let at = s / ls * lt;
                while seg + 2 < dst.len() && dst[seg + 1] < at {
                    seg += 1;
                }
                let len = dst[seg + 1] - dst[seg];
                let f = if len > 0.0 {
                    ((at - dst[seg]) / len).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                let (a, b) = (line.target[seg], line.target[seg + 1]);
                out.push(PointPair {
                    source: *p,
                    target: a + (b - a) * f,
                });
            }
        }
        out
    }

    /// True when there is no constraint.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty() && self.polylines.iter().all(|l| l.source.is_empty())
    }
}

/// Cumulative arc length at every polyline point.
fn arc_lengths(line: &[Point3<f64>]) -> Vec<f64> {
    let mut acc = 0.0;
    let mut out = Vec::with_capacity(line.len());
    for (k, p) in line.iter().enumerate() {
        if k > 0 {
            acc += (p - line[k - 1]).norm();
        }
        out.push(acc);
    }
    out
}

/// The surface an urshape is aligned to: sample positions, unit normals and their index.
#[derive(Clone, Copy)]
pub struct Target<'a> {
    /// Sample positions, model units.
    pub positions: &'a [Point3<f64>],
    /// Unit normals, one per sample.
    pub normals: &'a [Vector3<f64>],
    /// Index over `positions`.
    pub index: &'a PointIndex,
    /// The analysis scale ε the target was sampled at, model units (all lengths of
    /// [`DeformOptions`] are in units of it).
    pub scale: f64,
}

impl<'a> Target<'a> {
    /// The samples of `surface`, indexed by `index` (built from `surface.positions`).
    pub fn new(surface: &'a SampledSurface, index: &'a PointIndex) -> Self {
        Target {
            positions: &surface.positions,
            normals: &surface.normals,
            index,
            scale: surface.scale,
        }
    }

    /// The nearest sample to `p` (the target is never empty).
    pub(crate) fn nearest(&self, p: &Point3<f64>) -> u32 {
        self.index.nearest(p).map_or(0, |nb| nb.index)
    }
}

/// Result of [`align`].
#[derive(Debug, Clone)]
pub struct Alignment {
    /// The final deformation (Wendland basis).
    pub deformation: Deformation,
    /// RMS point-to-plane residual over the accepted closest-point pairs, model units.
    pub residual: f64,
    /// Source samples with an accepted closest-point pair at the end.
    pub matched: usize,
    /// ICP iterations run.
    pub iterations: usize,
    /// True when a convergence criterion was met before the iteration limit.
    pub converged: bool,
}

/// Closest-point correspondences of the deformed source samples, and the RMS motion
/// since the previous deformed positions.
struct Correspondences {
    /// Per source sample: the target sample, or `None` when rejected.
    target: Vec<Option<u32>>,
    deformed: Vec<Point3<f64>>,
}

/// Aligns the urshape `source` (sample positions, model units, with unit `source_normals`)
/// to `target`, starting from `initial` (at least one pair) or, when given, from
/// `warm_start` (a previous deformation of the same urshape, e.g. before the domain grew),
/// at the target's scale ε. See the module docs for the algorithm. `ticker` is polled
/// once per conjugate-gradient iteration: when it is cancelled, `align` stops within one
/// iteration and returns `Err(Cancelled)`.
///
/// Errors: `InvalidArgument` for bad options, an empty or non-finite source, mismatched
/// lengths, non-finite constraints, or no constraint and no warm start; `InvalidGeometry`
/// when the grid would be too large.
pub fn align(
    source: &[Point3<f64>],
    source_normals: &[Vector3<f64>],
    target: &Target,
    initial: &InitialConstraints,
    opts: &DeformOptions,
    warm_start: Option<&Deformation>,
    ticker: &Ticker,
) -> Result<Alignment> {
    opts.validate()?;
    let scale = target.scale;
    ensure_arg(scale.is_finite() && scale > 0.0, || {
        format!("scale must be finite and > 0, got {scale}")
    })?;
    ensure_arg(!source.is_empty() && !target.positions.is_empty(), || {
        "deformable ICP needs a non-empty source and target".into()
    })?;
    ensure_arg(
        source.len() == source_normals.len() && target.positions.len() == target.normals.len(),
        || "one normal per source and target sample is needed".into(),
    )?;
    let finite = |p: &Point3<f64>| p.coords.iter().all(|c| c.is_finite());
    ensure_arg(
        source.iter().all(finite)
            && source_normals
                .iter()
                .all(|n| n.iter().all(|c| c.is_finite())),
        || "source positions and normals must be finite".into(),
    )?;
    let pairs = initial.pairs();
    ensure_arg(
        pairs.iter().all(|p| finite(&p.source) && finite(&p.target)),
        || "initial constraints must be finite".into(),
    )?;
    ensure_arg(!pairs.is_empty() || warm_start.is_some(), || {
        "deformable ICP needs at least one initial constraint or a warm start".into()
    })?;

    let h = opts.grid_spacing * scale;
    let np = pairs.len();
    let sources = {
        // Dropped at once: it is not needed again.
        let index = PointIndex::with_progress(source, &mut Progress::polling(ticker))?;
        let normal =
            |p: &Point3<f64>| source_normals[index.nearest(p).map_or(0, |nb| nb.index) as usize];
        let mut pairs_and_copies: Vec<Point3<f64>> = pairs.iter().map(|p| p.source).collect();
        pairs_and_copies.extend(pairs.iter().map(|p| p.source + normal(&p.source) * h));
        Sources {
            pairs: pairs_and_copies,
            samples: source,
            normals: source_normals,
            h,
        }
    };
    ticker.check()?;
    let grid = SparseGrid::new(sources.iter(), h, ticker)?;
    let regulariser = Regulariser::new(&grid, ticker)?;
    let mut pair_targets: Vec<Point3<f64>> = pairs.iter().map(|p| p.target).collect();
    pair_targets.extend(
        pairs
            .iter()
            .map(|p| p.target + target.normals[target.nearest(&p.target) as usize] * h),
    );

    let cg = (opts.cg_tolerance, opts.cg_max_iterations);
    let system = System::new(
        &grid,
        &regulariser,
        Basis::Trilinear,
        sources.iter(),
        ticker,
    )?;
    // The initial alignment's constraints: the pairs alone.
    let pairs_only = IcpConstraints {
        sources: &sources,
        pair_targets: &pair_targets,
        feature: Sym3::scaled_identity(1.0),
        matches: &[],
        target,
    };
    let mut d: Vec<Vector3<f64>> = match warm_start {
        Some(f) => (0..grid.len() as u32)
            .map(|n| {
                let x = grid.position(n);
                f.evaluate(&x) - x
            })
            .collect(),
        None => {
            // Start CG from the least-squares affine map of the pairs: the thin-plate
            // energy ignores affine parts, so CG then only resolves the (smaller) rest.
            let fit = fit_affine(sources.pairs.iter().zip(&pair_targets));
            (0..grid.len() as u32)
                .map(|n| {
                    let x = grid.position(n);
                    fit(&x) - x
                })
                .collect()
        }
    };
    if warm_start.is_none() {
        system.solve(&pairs_only, opts.lambda_reg, cg, &mut d, ticker);
        ticker.check()?;
    }
    // Features weigh `feature_weight` times all closest points together.
    let ns = source.len();
    let feature = Sym3::scaled_identity(opts.feature_weight * ns as f64 / np.max(1) as f64);

    let first = 2 * np;
    let cos_max = opts.max_normal_angle_degrees.to_radians().cos();
    let max_distance = opts.max_pair_distance * scale;
    let correspond = |system: &System, d: &[Vector3<f64>]| -> Correspondences {
        let (target, deformed): (Vec<Option<u32>>, Vec<Point3<f64>>) = (0..ns)
            .into_par_iter()
            .map(|i| {
                if ticker.is_cancelled() {
                    // Drained quickly; the caller's check discards the result.
                    return (None, Point3::origin());
                }
                let (a, b) = (first + 2 * i, first + 2 * i + 1);
                let p = sources.get(a) + system.displacement(a, d);
                let q = sources.get(b) + system.displacement(b, d);
                let t = target.nearest(&p);
                let (pt, nt) = (target.positions[t as usize], target.normals[t as usize]);
                let normal = (q - p).try_normalize(1e-12);
                let ok = (p - pt).norm() <= max_distance
                    && normal.is_some_and(|m| m.dot(&nt) >= cos_max);
                (ok.then_some(t), p)
            })
            .unzip();
        Correspondences { target, deformed }
    };

    // RMS point-to-plane residual over the accepted pairs, and their number.
    let residual = |c: &Correspondences| -> (f64, usize) {
        let values: Vec<f64> = c
            .target
            .iter()
            .zip(&c.deformed)
            .filter_map(|(t, p)| {
                let t = (*t)? as usize;
                Some(target.normals[t].dot(&(p - target.positions[t])))
            })
            .collect();
        (rms(values.iter().copied()), values.len())
    };

    let mut current = correspond(&system, &d);
    ticker.check()?;
    let mut current_residual = residual(&current).0;
    let mut iterations = 0;
    let mut converged = false;
    while iterations < opts.icp_iterations {
        ticker.check()?;
        system.solve(
            &IcpConstraints {
                feature,
                matches: &current.target,
                ..pairs_only
            },
            opts.lambda_reg,
            cg,
            &mut d,
            ticker,
        );
        ticker.check()?;
        iterations += 1;
        let next = correspond(&system, &d);
        ticker.check()?;
        let motion = rms(next
            .deformed
            .iter()
            .zip(&current.deformed)
            .map(|(a, b)| (a - b).norm()));
        // The motion and the residual each take tens of ms at 2M samples.
        ticker.check()?;
        let next_residual = residual(&next).0;
        current = next;
        let stalled = next_residual > (1.0 - MIN_IMPROVEMENT) * current_residual;
        current_residual = next_residual;
        if motion <= opts.icp_tolerance * scale || stalled {
            converged = true;
            break;
        }
    }

    // The residual above and freeing the trilinear system below each take tens of ms at
    // 2M samples.
    ticker.check()?;
    let matches = current.target;
    drop((current.deformed, system));
    ticker.check()?;
    let smooth = System::new(&grid, &regulariser, Basis::Wendland, sources.iter(), ticker)?;
    // The final solve starts from the last trilinear solution, already close, and stops at
    // the iterations' tolerance. Measured on relief-rigid at 100k vertices (`cargo run
    // --release --example eval_scenes -- relief-rigid`): a tenth of it spent 90% of the
    // stage's conjugate-gradient work here (123-block rows, ~400 iterations per solve) for a
    // largest instance residual of 0.079% of the diagonal; the same tolerance cut the work
    // 8.6× and the stage from 34 s to 11 s for 0.086%.
    smooth.solve(
        &IcpConstraints {
            feature,
            matches: &matches,
            ..pairs_only
        },
        opts.lambda_reg,
        cg,
        &mut d,
        ticker,
    );
    drop(matches);
    ticker.check()?;
    let last = correspond(&smooth, &d);
    ticker.check()?;
    drop(smooth);
    let (residual, matched) = residual(&last);
    Ok(Alignment {
        residual,
        matched,
        deformation: Deformation::new(grid, d, Basis::Wendland),
        iterations,
        converged,
    })
}

/// The constraint points (see the module docs): the pairs' sources and their copies, then
/// every source sample followed by its copy (so the points near one grid node lie close in
/// memory), computed on demand.
struct Sources<'a> {
    /// The pairs' sources, then their copies.
    pairs: Vec<Point3<f64>>,
    samples: &'a [Point3<f64>],
    normals: &'a [Vector3<f64>],
    /// Distance of a copy from its point, model units.
    h: f64,
}

impl Sources<'_> {
    /// Every constraint point, in order.
    fn iter(&self) -> impl ExactSizeIterator<Item = Point3<f64>> + Clone + '_ {
        (0..self.pairs.len() + 2 * self.samples.len()).map(|c| self.get(c))
    }

    /// Constraint point `c`.
    fn get(&self, c: usize) -> Point3<f64> {
        match c.checked_sub(self.pairs.len()) {
            None => self.pairs[c],
            Some(k) if k % 2 == 0 => self.samples[k / 2],
            Some(k) => self.samples[k / 2] + self.normals[k / 2] * self.h,
        }
    }
}

/// The constraints of one solve: identity quadrics of weight `feature` at the pairs and
/// their copies; point-to-plane ones at every sample with a closest-point match and its
/// copy (none when `matches` is empty).
struct IcpConstraints<'a> {
    sources: &'a Sources<'a>,
    /// The pairs' targets, then their copies'.
    pair_targets: &'a [Point3<f64>],
    feature: Sym3,
    /// Per source sample: its target sample, or `None` when rejected.
    matches: &'a [Option<u32>],
    target: &'a Target<'a>,
}

impl IcpConstraints<'_> {
    /// Sample `k / 2`'s match (its position and normal) when `c` is its point (`k` even) or
    /// its copy (`k` odd), `k = c − 2·#pairs`.
    fn matched(&self, k: usize) -> Option<(Point3<f64>, Vector3<f64>)> {
        let t = self.matches.get(k / 2).copied().flatten()? as usize;
        Some((self.target.positions[t], self.target.normals[t]))
    }
}

impl Constraints for IcpConstraints<'_> {
    fn quadric(&self, c: usize) -> Sym3 {
        match c.checked_sub(self.pair_targets.len()) {
            None => self.feature,
            Some(k) => self.matched(k).map_or(Sym3::ZERO, |(_, n)| Sym3::outer(&n)),
        }
    }

    fn pull(&self, c: usize) -> Vector3<f64> {
        let y = match c.checked_sub(self.pair_targets.len()) {
            None => self.pair_targets[c],
            Some(k) => match self.matched(k) {
                Some((p, _)) if k % 2 == 0 => p,
                Some((p, n)) => p + n * self.sources.h,
                None => return Vector3::zeros(),
            },
        };
        y - self.sources.get(c)
    }
}

/// The affine map `x ↦ A x + b` closest (least squares) to the pairs `(x, y)`, or the mean
/// translation when the sources do not span 3D.
fn fit_affine<'p>(
    pairs: impl Iterator<Item = (&'p Point3<f64>, &'p Point3<f64>)> + Clone,
) -> impl Fn(&Point3<f64>) -> Point3<f64> {
    let n = pairs.clone().count().max(1) as f64;
    let (cx, cy) = pairs
        .clone()
        .fold((Vector3::zeros(), Vector3::zeros()), |(a, b), (x, y)| {
            (a + x.coords / n, b + y.coords / n)
        });
    let (xx, yx) = pairs.fold((Matrix3::zeros(), Matrix3::zeros()), |(xx, yx), (x, y)| {
        let (dx, dy) = (x.coords - cx, y.coords - cy);
        (xx + dx * dx.transpose(), yx + dy * dx.transpose())
    });
    // A = (Σ dy dxᵀ)(Σ dx dxᵀ)⁻¹ when the sources span 3D (relative pivot check).
    let a = xx
        .cholesky()
        .filter(|c| {
            let d = c.l_dirty().diagonal();
            d.min() * d.min() > 1e-10 * d.max() * d.max()
        })
        .map_or(Matrix3::identity(), |c| {
            c.solve(&yx.transpose()).transpose()
        });
    move |p: &Point3<f64>| Point3::from(a * (p.coords - cx) + cy)
}

/// ICP stops when an iteration improves the residual by less than this fraction (see the
/// module docs).
const MIN_IMPROVEMENT: f64 = 0.01;

/// Root mean square of the values (0 for none).
pub(crate) fn rms(values: impl Iterator<Item = f64>) -> f64 {
    let (sum, n) = values.fold((0.0, 0usize), |(s, n), v| (s + v * v, n + 1));
    if n == 0 {
        0.0
    } else {
        (sum / n as f64).sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn polylines_map_proportionally_by_arc_length() {
        // Source: a straight line of length 2 with uneven spacing; target: an L of legs
        // 1 and 3 (length 4). Fraction t of the source maps to arc length 4t of the L.
        let source = vec![
            Point3::new(0.0, 0.0, 0.0),
            Point3::new(0.5, 0.0, 0.0),
            Point3::new(1.5, 0.0, 0.0),
            Point3::new(2.0, 0.0, 0.0),
        ];
        let target = vec![
            Point3::new(0.0, 0.0, 1.0),
            Point3::new(1.0, 0.0, 1.0),
            Point3::new(1.0, 3.0, 1.0),
        ];
        let c = InitialConstraints {
            points: vec![PointPair {
                source: Point3::origin(),
                target: Point3::new(9.0, 9.0, 9.0),
            }],
            polylines: vec![
                PolylinePair { source, target },
                // Degenerate lines are skipped.
                PolylinePair {
                    source: vec![Point3::origin()],
                    target: vec![Point3::origin(), Point3::new(1.0, 0.0, 0.0)],
                },
            ],
        };
        let pairs = c.pairs();
        let expected = [
            Point3::new(9.0, 9.0, 9.0),
            Point3::new(0.0, 0.0, 1.0),
            Point3::new(1.0, 0.0, 1.0),
            Point3::new(1.0, 2.0, 1.0),
            Point3::new(1.0, 3.0, 1.0),
        ];
        assert_eq!(pairs.len(), expected.len());
        for (p, e) in pairs.iter().zip(&expected) {
            assert!((p.target - e).norm() < 1e-12, "{:?} vs {e:?}", p.target);
        }
    }

    #[test]
    fn bad_input_is_rejected() {
        let pts = vec![Point3::origin(), Point3::new(1.0, 0.0, 0.0)];
        let nrm = vec![Vector3::z(); 2];
        let index = PointIndex::new(&pts);
        let target = |scale| Target {
            positions: &pts,
            normals: &nrm,
            index: &index,
            scale,
        };
        let one = InitialConstraints {
            points: vec![PointPair {
                source: pts[0],
                target: pts[1],
            }],
            polylines: Vec::new(),
        };
        let opts = DeformOptions::default();
        let run = |src: &[Point3<f64>], n: &[Vector3<f64>], c: &InitialConstraints, s: f64| {
            align(src, n, &target(s), c, &opts, None, &Ticker::default()).map(|_| ())
        };
        let nan = vec![Point3::new(f64::NAN, 0.0, 0.0), pts[1]];
        let mut bad_pair = one.clone();
        bad_pair.points[0].target.x = f64::INFINITY;
        let failures = [
            run(&pts, &nrm, &one, 0.0),
            run(&[], &[], &one, 0.1),
            run(&pts, &nrm[..1], &one, 0.1),
            run(&nan, &nrm, &one, 0.1),
            run(&pts, &nrm, &bad_pair, 0.1),
            run(&pts, &nrm, &InitialConstraints::default(), 0.1),
            run(&pts, &nrm, &one, 1e-9),
        ];
        for (k, f) in failures.iter().enumerate() {
            assert!(
                matches!(
                    f,
                    Err(crate::Error::InvalidArgument(_) | crate::Error::InvalidGeometry(_))
                ),
                "case {k}: {f:?}"
            );
        }
        assert!(run(&pts, &nrm, &one, 0.1).is_ok());
        let bad = DeformOptions {
            collision_fraction: 0.0,
            ..DeformOptions::default()
        };
        let err = bad.validate().unwrap_err().to_string();
        assert!(err.contains("collision_fraction"), "{err}");
    }
}
