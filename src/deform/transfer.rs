//! Attribute transfer, the paper's "painting" (Fig. 7.4): per-vertex values given on one
//! instance of a dense symmetry set are carried to another instance through the
//! deformations that map the urshape onto each of them.
//!
//! Every *target* vertex `y` pulls its value, so each target vertex is reached exactly once
//! (pushing the source vertices forward would leave holes wherever the target is sampled
//! more densely than the source):
//! 1. its preimage in the urshape, `x = f_t⁻¹(y)`: the urshape sample `u` whose image
//!    `f_t(u)` is nearest to `y` is refined by Newton steps on `f_t(x) = y` with the
//!    Jacobian at `u` (forward differences, computed once per urshape sample: the chord
//!    method, since the deformation varies little within a sample spacing), so `x` is exact
//!    up to the deformation's smoothness instead of the sample spacing; a step is taken only
//!    while it reduces `|f_t(x) − y|` and stays within `max_distance`·ε of `u` (a trust
//!    region: far from the urshape the map is extrapolated);
//! 2. its spot on the source instance, `p = f_s(x)`;
//! 3. the value of the source vertex nearest to `p`.
//!
//! **Nearest, not blended:** values may be labels or colours with sharp borders, where any
//! blend invents values nobody painted; carrying a source vertex's value unchanged keeps
//! labels valid, colours exact and a transfer from an instance to itself the identity. The
//! position error it adds is at most half the source's vertex spacing.
//!
//! **Unassigned vertices:** a target vertex farther than `max_distance`·ε from every deformed
//! urshape sample (it lies beyond the part of the instance the urshape covers), or whose
//! spot `p` is farther than that from every source vertex (the source instance does not
//! reach there), gets no value: `None` in [`transfer_map`]'s result, NaN in
//! [`transfer_values`]'s.

use nalgebra::{Matrix3, Point3, Vector3};

use super::Deformation;
use crate::error::{ensure_arg, Error, Result};
use crate::progress::{par_map, Progress};
use crate::spatial::PointIndex;

/// Options of [`transfer_map`].
#[derive(Debug, Clone, PartialEq)]
pub struct TransferOptions {
    /// A target vertex gets a value only when it lies within this distance of a deformed
    /// urshape sample and its spot on the source instance within this distance of a source
    /// vertex, in ε, > 0. Default 1 (the urshape samples are at most about ε apart, so
    /// every vertex on the instance is that close to one).
    pub max_distance: f64,
}

impl Default for TransferOptions {
    fn default() -> Self {
        TransferOptions { max_distance: 1.0 }
    }
}

impl TransferOptions {
    /// Checks every field; the message names the first offending one.
    pub fn validate(&self) -> Result<()> {
        let d = self.max_distance;
        ensure_arg(d.is_finite() && d > 0.0 && d <= 1e6, || {
            format!("transfer.max_distance must be finite, > 0 and <= 1e6, got {d}")
        })
    }
}

/// One side of a transfer: an instance of a dense symmetry set.
#[derive(Debug, Clone, Copy)]
pub struct TransferInstance<'a> {
    /// Maps the urshape onto the instance ([`super::DenseInstance::deformation`]).
    pub deformation: &'a Deformation,
    /// The instance's vertices, indices into the positions passed to [`transfer_map`].
    pub vertices: &'a [u32],
}

/// Newton steps at most when inverting a deformation (two or three suffice: the initial
/// guess is within a sample spacing and the deformation is smooth at that scale).
const NEWTON_STEPS: usize = 4;
/// Newton steps stop at a residual below this, in ε (far below the vertex spacing).
const NEWTON_TOLERANCE: f64 = 1e-3;
/// Vertices or samples checked between two progress reports.
const CHECK_EVERY: usize = 1 << 16;
/// Forward-difference step of the Jacobian, in ε (a fraction of the grid spacing, 2 ε by
/// default, so it resolves the deformation's variation).
const JACOBIAN_STEP: f64 = 0.25;

/// For every vertex of `target` (in the order of `target.vertices`), the position in
/// `source.vertices` of the source vertex whose value it takes, or `None` when it is
/// unassigned (see the module docs). `positions` are the caller's vertices, `urshape` the
/// urshape's sample positions (both model units), `scale` ε in model units. When source
/// and target have the same vertices (one instance onto itself) every vertex maps to
/// itself.
///
/// Runs in parallel in `progress`'s pool, reporting to it (every ~20 ms of work, from the
/// calling thread); the result does not depend on the number of threads. Cost:
/// O((|urshape| + |source| + |target|) log n).
///
/// Errors: `InvalidArgument` for bad options, a non-positive or non-finite scale, a vertex
/// index out of range, or non-finite positions; `Cancelled` when `progress` cancels.
pub fn transfer_map(
    positions: &[Point3<f64>],
    urshape: &[Point3<f64>],
    source: TransferInstance,
    target: TransferInstance,
    scale: f64,
    opts: &TransferOptions,
    progress: &mut Progress,
) -> Result<Vec<Option<u32>>> {
    opts.validate()?;
    ensure_arg(scale.is_finite() && scale > 0.0, || {
        format!("the scale must be finite and > 0, got {scale}")
    })?;
    let finite = |p: &Point3<f64>| p.coords.iter().all(|c| c.is_finite());
    for chunk in urshape.chunks(CHECK_EVERY) {
        progress.report(0.0)?;
        ensure_arg(chunk.iter().all(finite), || {
            "urshape samples must be finite".into()
        })?;
    }
    let vertex = |v: u32| match positions.get(v as usize) {
        Some(p) if finite(p) => Ok(*p),
        Some(_) => Err(Error::InvalidArgument(format!("vertex {v} is not finite"))),
        None => Err(Error::InvalidArgument(format!(
            "vertex {v} out of range ({} vertices)",
            positions.len()
        ))),
    };
    // In pieces between reports (tens of ms for millions of vertices).
    let mut points = |vertices: &[u32]| -> Result<Vec<Point3<f64>>> {
        let mut out = Vec::with_capacity(vertices.len());
        for chunk in vertices.chunks(CHECK_EVERY) {
            progress.report(0.0)?;
            for &v in chunk {
                out.push(vertex(v)?);
            }
        }
        Ok(out)
    };
    let source_points = points(source.vertices)?;
    let target_points = points(target.vertices)?;
    if source.vertices == target.vertices {
        progress.report(1.0)?;
        return Ok((0..target_points.len() as u32).map(Some).collect());
    }
    let radius = opts.max_distance * scale;
    // Shares of the work: the urshape's Jacobians (four deformation evaluations per
    // sample) and its images' index, the source's index, then the target vertices (a
    // nearest-neighbour query and up to five evaluations each).
    let inverse = Inverse::new(
        target.deformation,
        urshape,
        scale,
        &mut progress.sub(0.0, 0.4),
    )?;
    let source_index = PointIndex::with_progress(&source_points, &mut progress.sub(0.4, 0.5))?;
    par_map(target_points.len(), &mut progress.sub(0.5, 1.0), |i| {
        let p = source
            .deformation
            .evaluate(&inverse.preimage(&target_points[i], radius)?);
        let nb = source_index
            .nearest(&p)
            .filter(|nb| nb.distance <= radius)?;
        Some(nb.index)
    })
}

/// `f⁻¹` near the deformed urshape: per urshape sample `u` its image `f(u)` and the inverse
/// Jacobian `Df(u)⁻¹`, with the images indexed.
struct Inverse<'a> {
    f: &'a Deformation,
    urshape: &'a [Point3<f64>],
    /// Per urshape sample `f(u)` and `Df(u)⁻¹` (`None` where the Jacobian is singular).
    samples: Vec<(Point3<f64>, Option<Matrix3<f64>>)>,
    /// Index over the images `f(u)`.
    index: PointIndex,
    /// Newton iterations stop below this residual, model units.
    tolerance: f64,
}

impl<'a> Inverse<'a> {
    /// The inverse of `f` near `urshape`, reporting to `progress`; `Err(Cancelled)` when it
    /// cancels.
    fn new(
        f: &'a Deformation,
        urshape: &'a [Point3<f64>],
        scale: f64,
        progress: &mut Progress,
    ) -> Result<Self> {
        let h = JACOBIAN_STEP * scale;
        let samples = par_map(urshape.len(), &mut progress.sub(0.0, 0.8), |i| {
            let u = &urshape[i];
            let fu = f.evaluate(u);
            if f.is_identity() {
                return (fu, Some(Matrix3::identity()));
            }
            let column = |e: Vector3<f64>| (f.evaluate(&(u + e * h)) - fu) / h;
            let jacobian = Matrix3::from_columns(&[
                column(Vector3::x()),
                column(Vector3::y()),
                column(Vector3::z()),
            ]);
            (fu, jacobian.try_inverse())
        })?;
        let images: Vec<Point3<f64>> = samples.iter().map(|s| s.0).collect();
        progress.report(0.8)?;
        Ok(Inverse {
            f,
            urshape,
            index: PointIndex::with_progress(&images, &mut progress.sub(0.8, 1.0))?,
            samples,
            tolerance: NEWTON_TOLERANCE * scale,
        })
    }

    /// `x` with `f(x) ≈ y`, or `None` when `y` is farther than `radius` from every deformed
    /// urshape sample. Newton steps (with the Jacobian of the nearest such sample `u`: the
    /// chord method) are taken while they reduce the residual and stay within `radius` of
    /// `u`.
    fn preimage(&self, y: &Point3<f64>, radius: f64) -> Option<Point3<f64>> {
        let nb = self.index.nearest(y).filter(|nb| nb.distance <= radius)?;
        if self.f.is_identity() {
            return Some(*y);
        }
        let k = nb.index as usize;
        let (image, inverse_jacobian) = self.samples[k];
        let (u, mut x, mut fx) = (self.urshape[k], self.urshape[k], image);
        let Some(inverse_jacobian) = inverse_jacobian else {
            return Some(u);
        };
        let mut residual = nb.distance;
        for _ in 0..NEWTON_STEPS {
            if residual <= self.tolerance {
                break;
            }
            let next = x + inverse_jacobian * (y - fx);
            if (next - u).norm() > radius {
                break;
            }
            let f_next = self.f.evaluate(&next);
            let r = (y - f_next).norm();
            if r >= residual {
                break;
            }
            (x, fx, residual) = (next, f_next, r);
        }
        Some(x)
    }
}

/// Checks per-vertex values before a transfer: `dim` > 0 numbers per source vertex
/// (`source_count` of them), all finite.
///
/// Errors: `InvalidArgument` naming the first problem.
pub fn check_values(values: &[f64], dim: usize, source_count: usize) -> Result<()> {
    ensure_arg(dim > 0, || "the value dimension must be > 0".into())?;
    ensure_arg(source_count.checked_mul(dim) == Some(values.len()), || {
        format!(
            "{} values for {source_count} source vertices of dimension {dim}",
            values.len()
        )
    })?;
    match values.iter().position(|v| !v.is_finite()) {
        Some(i) => Err(Error::InvalidArgument(format!(
            "value {} of source vertex {} is {} (values must be finite)",
            i % dim,
            i / dim,
            values[i]
        ))),
        None => Ok(()),
    }
}

/// The values of [`transfer_map`]'s result `map`: `values` holds `dim` finite numbers per
/// source vertex (in the order of the source's vertices, `source_count` of them); the
/// result `dim` per target vertex, NaN for an unassigned one.
///
/// Errors: `InvalidArgument` for values that fail [`check_values`] or a `map` pointing past
/// the source.
pub fn transfer_values(
    map: &[Option<u32>],
    values: &[f64],
    dim: usize,
    source_count: usize,
) -> Result<Vec<f64>> {
    check_values(values, dim, source_count)?;
    ensure_arg(
        map.iter().flatten().all(|&s| (s as usize) < source_count),
        || "the transfer map points past the source vertices".into(),
    )?;
    let mut out = vec![f64::NAN; map.len() * dim];
    for (row, s) in out.chunks_exact_mut(dim).zip(map) {
        if let Some(s) = s {
            let s = *s as usize * dim;
            row.copy_from_slice(&values[s..s + dim]);
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// [`transfer_map`] between two instances whose deformations are the identity.
    fn identity_map(
        positions: &[Point3<f64>],
        urshape: &[Point3<f64>],
        source: &[u32],
        target: &[u32],
        scale: f64,
        opts: &TransferOptions,
    ) -> Result<Vec<Option<u32>>> {
        let id = Deformation::identity();
        let side = |vertices| TransferInstance {
            deformation: &id,
            vertices,
        };
        transfer_map(
            positions,
            urshape,
            side(source),
            side(target),
            scale,
            opts,
            &mut Progress::none(),
        )
    }

    fn grid(n: usize, step: f64) -> Vec<Point3<f64>> {
        (0..n * n)
            .map(|i| Point3::new((i % n) as f64 * step, (i / n) as f64 * step, 0.0))
            .collect()
    }

    #[test]
    fn identity_deformations_carry_values_to_the_nearest_vertex() {
        // Source: a 10×10 grid at spacing 0.1; target: the same patch at 0.05, as separate
        // vertices of one "mesh"; both deformations are the identity.
        let mut positions = grid(10, 0.1);
        let fine = grid(19, 0.05);
        positions.extend(fine.iter().copied());
        let source: Vec<u32> = (0..100).collect();
        let target: Vec<u32> = (100..100 + fine.len() as u32).collect();
        let opts = TransferOptions::default();
        let map = identity_map(&positions, &fine, &source, &target, 0.1, &opts).unwrap();
        for (t, m) in target.iter().zip(&map) {
            let y = positions[*t as usize];
            let best = source
                .iter()
                .map(|&s| (positions[s as usize] - y).norm())
                .fold(f64::INFINITY, f64::min);
            let got = (positions[source[m.unwrap() as usize] as usize] - y).norm();
            // Ties (a fine vertex halfway between two coarse ones) may pick either.
            assert!((got - best).abs() < 1e-12, "{t}: {got} vs {best}");
        }
        let values: Vec<f64> = source
            .iter()
            .flat_map(|&s| [s as f64, -(s as f64)])
            .collect();
        let carried = transfer_values(&map, &values, 2, source.len()).unwrap();
        assert_eq!(carried.len(), 2 * target.len());
        assert!(carried.chunks(2).all(|v| v[0] == -v[1]));
        // An instance onto itself: the identity.
        let same = identity_map(&positions, &fine, &source, &source, 0.1, &opts).unwrap();
        assert!(same.iter().enumerate().all(|(i, m)| *m == Some(i as u32)));
    }

    #[test]
    fn a_mirrored_bent_instance_maps_every_vertex_back_to_its_own_source() {
        use crate::deform::grid::SparseGrid;
        use crate::deform::Basis;
        // Source: a 41×41 plane grid at spacing 0.025 (ε = 0.1) with the identity; target:
        // its image under a mirrored, bent map given on a grid of spacing 2 ε; urshape
        // samples: every other vertex along both axes. The nearest deformed urshape sample
        // is then up to 1.4 vertex spacings off, so only an exact preimage (the Newton steps)
        // finds each target vertex's own source vertex.
        let source_points = grid(41, 0.025);
        let bend =
            |p: &Point3<f64>| Point3::new(1.0 - p.x + 0.2 * p.y * p.y, p.y, p.z + 0.1 * p.x * p.x);
        let n = source_points.len() as u32;
        let source: Vec<u32> = (0..n).collect();
        let target: Vec<u32> = (n..2 * n).collect();
        let urshape: Vec<Point3<f64>> = source_points
            .iter()
            .enumerate()
            .filter(|(i, _)| (i % 41) % 2 == 0 && (i / 41) % 2 == 0)
            .map(|(_, p)| *p)
            .collect();
        for basis in [Basis::Trilinear, Basis::Wendland] {
            let nodes = SparseGrid::new(
                source_points.iter().copied(),
                0.2,
                &crate::progress::Ticker::default(),
            )
            .unwrap();
            let displacements = (0..nodes.len() as u32)
                .map(|k| {
                    let q = nodes.position(k);
                    bend(&q) - q
                })
                .collect();
            let f = Deformation::new(nodes, displacements, basis);
            let mut positions = source_points.clone();
            positions.extend(source_points.iter().map(|p| f.evaluate(p)));
            let id = Deformation::identity();
            let map = transfer_map(
                &positions,
                &urshape,
                TransferInstance {
                    deformation: &id,
                    vertices: &source,
                },
                TransferInstance {
                    deformation: &f,
                    vertices: &target,
                },
                0.1,
                &TransferOptions::default(),
                &mut Progress::none(),
            )
            .unwrap();
            let wrong = (0..n).filter(|&i| map[i as usize] != Some(i)).count();
            assert_eq!(
                wrong, 0,
                "{basis:?}: {wrong} of {n} vertices mapped elsewhere"
            );
        }
    }

    #[test]
    fn vertices_beyond_the_urshape_or_the_source_are_unassigned() {
        let mut positions = grid(10, 0.1);
        positions.push(Point3::new(0.45, 0.45, 0.5)); // above the patch, 5 ε off
        positions.push(Point3::new(0.45, 0.45, 0.05)); // 0.5 ε off: assigned
        let source: Vec<u32> = (0..100).collect();
        let opts = TransferOptions::default();
        let map = identity_map(
            &positions,
            &positions[..100],
            &source,
            &[100, 101],
            0.1,
            &opts,
        )
        .unwrap();
        assert_eq!(map[0], None);
        assert!(map[1].is_some());
        let carried = transfer_values(&map, &vec![1.0; 100], 1, 100).unwrap();
        assert!(carried[0].is_nan() && carried[1] == 1.0);
    }

    #[test]
    fn bad_arguments_are_reported() {
        let positions = grid(3, 0.1);
        let opts = TransferOptions::default();
        let all: Vec<u32> = (0..9).collect();
        let run = |s: &[u32], t: &[u32], scale: f64, opts: &TransferOptions| {
            identity_map(&positions, &positions, s, t, scale, opts)
        };
        assert!(run(&all, &[9], 0.1, &opts).is_err());
        assert!(run(&all, &[0], 0.0, &opts).is_err());
        assert!(run(&all, &[0], 0.1, &TransferOptions { max_distance: -1.0 }).is_err());
        let map = run(&all, &[0, 1], 0.1, &opts).unwrap();
        assert!(transfer_values(&map, &[0.0; 9], 0, 9).is_err());
        assert!(transfer_values(&map, &[0.0; 8], 1, 9).is_err());
        let mut nan = [0.0; 9];
        nan[4] = f64::NAN;
        assert!(transfer_values(&map, &nan, 1, 9).is_err());
        assert!(transfer_values(&[Some(9)], &[0.0; 9], 1, 9).is_err());
    }
}
