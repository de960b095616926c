//! Outlier detection before sampling: points far off the surface their neighbours describe.
//!
//! A single point a few ε off the surface (a scanner's stray return, a spike in a mesh)
//! corrupts every MLS fit whose window holds it, and with it the crease measure's higher
//! derivatives over a disc of about 2ε: 1% of such points leave no stretch of crease line
//! intact. Gaussian noise is what the fits average; these points must go first.
//!
//! **Test.** Each point's *residual* is its signed distance, along the fit normal, from a
//! quadratic height function fitted by least squares to the other points within
//! `radius`·ε (itself left out, so an outlier cannot pull the fit towards it), in the principal
//! frame (PCA) of those neighbours, trimmed twice: neighbours whose distance from the
//! previous fit (first their principal plane, then the quadric) exceeds 3 × (1.4826 · the
//! neighbours' median distance) and `min_distance`·ε are left out of the next (the floor
//! keeps the crest of a clean ridge, which a plane misses by more than its flanks), so a clump of outliers among the
//! neighbours (1% of points give clumps of four within a few spacings now and then) neither
//! hides a bad point nor condemns a good one. The noise level is robust: σ̂ = 1.4826 · the median
//! |residual| (the MAD about zero, which equals σ for Gaussian noise). A point is an outlier
//! when |residual| > max(`threshold`·σ̂, `min_distance`·ε): the MAD term adapts to the
//! input's noise, the floor keeps clean input intact (there σ̂ is only the quadric's misfit,
//! near zero on planes) — deviations below ε are detail below the analysis scale, for the
//! MLS fits to smooth, not outliers. A point with at most 3 others within the radius is
//! *isolated* and an outlier too: a point a few ε off the surface has no neighbours but
//! other outliers (the k nearest would be, and their principal frame would stand on edge).
//!
//! When more than half of the points would be outliers, the input is too sparse at this
//! scale to tell them from the surface, and the test abstains (nothing is an outlier).
//!
//! What the caller does with the result ([`super::sample`]): point-cloud outliers are
//! dropped; mesh outlier vertices are moved to the centroid of their inlier neighbours
//! ([`Outliers::moved_into_rings`]; with none, onto the surface as
//! [`Outliers::moved_onto_surface`] does: onto their fit, `position − residual·normal`, or,
//! where that lands more than ε from their nearest inlier's fitted tangent plane, onto that
//! plane), so the mesh keeps its connectivity and no hole opens.
//!
//! Per-point work runs in parallel ([`par_map`]); the result does not depend on the thread
//! count. Cost: one radius query, a 3×3 eigen-decomposition per fit and two 6×6
//! solves per point.

use std::cell::RefCell;

use nalgebra::{Matrix3, Matrix6, Point3, Vector3, Vector6};

use crate::error::{ensure_arg, Result};
use crate::progress::{par_map, Progress};
use crate::spatial::PointIndex;

/// A point with at most this many other points within the test's radius is isolated.
const MIN_NEIGHBOURS: usize = 3;
/// A trim that would leave fewer points than the quadric's unknowns is not made.
const QUADRIC_POINTS: usize = 6;
/// Most neighbours a point's fits use: of more within the radius, an even stride over
/// them (by index) keeps this many. The fits' cost grows with the input's density over ε:
/// the 2M-vertex relief at ε = 0.004 has about 660 vertices within 2 ε of each, and the
/// test took 90 s of its 2M-vertex sampling at that ε; the scenes at 100k vertices have
/// about 33, CGAL's meshes at their automatic ε about 50, and are unaffected.
const MAX_FIT_POINTS: usize = 128;
/// Neighbours deviating from the first fit by more than this many robust standard
/// deviations (of all neighbours' deviations) are left out of the second.
const TRIM: f64 = 3.0;
/// Scale of the MAD that makes it a consistent estimate of a Gaussian's σ: 1/Φ⁻¹(3/4).
const MAD_TO_SIGMA: f64 = 1.4826;
/// Points per progress report in the linear pass after the fits (about 1 ms).
const SCAN_STEP: usize = 1 << 17;

/// Options of the outlier test. Lengths are in units of ε.
#[derive(Debug, Clone, PartialEq)]
pub struct OutlierOptions {
    /// A point is an outlier when its distance from its neighbours' fit exceeds this many
    /// robust standard deviations σ̂ of all points' distances (and `min_distance`), > 0;
    /// 0 turns the test off. Default 5.
    pub threshold: f64,
    /// Distances below this are never outliers, in ε, ≥ 0. Default 1.
    pub min_distance: f64,
    /// Each point's quadric is fitted to the other points within this distance, in ε, in
    /// (0, 10]; a point with at most 3 of them is isolated, an outlier. Default 2 (the MLS
    /// support of the curvature stage).
    pub radius: f64,
}

impl Default for OutlierOptions {
    fn default() -> Self {
        OutlierOptions {
            threshold: 5.0,
            min_distance: 1.0,
            radius: 2.0,
        }
    }
}

impl OutlierOptions {
    /// Checks every field; the message names the first offending one.
    pub fn validate(&self) -> Result<()> {
        ensure_arg(
            self.threshold.is_finite() && (0.0..=1e3).contains(&self.threshold),
            || {
                format!(
                    "sampling.outlier_threshold must be finite and in [0, 1000] (0 = off), got {}",
                    self.threshold
                )
            },
        )?;
        ensure_arg(
            self.min_distance.is_finite() && (0.0..=1e3).contains(&self.min_distance),
            || {
                format!(
                    "sampling.outlier_min_distance must be finite and in [0, 1000] (units of \
                     scale), got {}",
                    self.min_distance
                )
            },
        )?;
        ensure_arg(
            self.radius.is_finite() && self.radius > 0.0 && self.radius <= 10.0,
            || {
                format!(
                    "sampling.outlier_radius must be in (0, 10] (units of scale), got {}",
                    self.radius
                )
            },
        )
    }
}

/// The outcome of [`detect`] for every point.
#[derive(Debug, Clone)]
pub struct Outliers {
    /// Signed distance of each point from its neighbours' fit along `normals`, model units.
    pub residuals: Vec<f64>,
    /// Unit normal of each point's fit (the least-variance direction of its neighbours;
    /// its sign is arbitrary).
    pub normals: Vec<Vector3<f64>>,
    /// The robust noise level σ̂ = 1.4826 · median |residual|, model units.
    pub sigma: f64,
    /// Points with |residual| above this are outliers, model units.
    pub cutoff: f64,
    /// Points with at most 3 other points within the test's radius: outliers whatever
    /// their residual (which then comes from a fit to the points within the radius beyond
    /// their 4th nearest).
    pub isolated: Vec<bool>,
}

/// Neighbours per point in [`Outliers::residual_correlation`].
pub const CORRELATION_NEIGHBOURS: usize = 3;

impl Outliers {
    /// True when point `i` is an outlier.
    pub fn is_outlier(&self, i: usize) -> bool {
        self.isolated[i] || self.residuals[i].abs() > self.cutoff
    }

    /// Number of outliers.
    pub fn count(&self) -> usize {
        (0..self.residuals.len())
            .filter(|&i| self.is_outlier(i))
            .count()
    }

    /// Point `i` moved onto its neighbours' fit.
    pub fn projected(&self, i: usize, p: &Point3<f64>) -> Point3<f64> {
        p - self.normals[i] * self.residuals[i]
    }

    /// Every point of `positions` (the points this test ran on), its outliers moved onto
    /// the surface: onto their own fit ([`Outliers::projected`]) where that lands within
    /// `scale` (ε, model units) of the fitted tangent plane of the nearest inlier (that
    /// inlier moved onto its own fit, with that fit's normal), else onto that plane. An
    /// isolated point's own fit is a wide cap of the surface beyond its 4th nearest
    /// neighbour, which a relief or a thin part bends, and a few neighbours along a sharp
    /// edge give an ill-conditioned quadric: at 100k vertices, 68 vertices of
    /// windows-general-noisy (spikes 5–12 ε high) and 29 of relief-rigid-noisy stayed more
    /// than 5 ε off the surface after their own fits, one 50 ε; with the check 2 and none.
    /// Inliers are left as they are. Reports `progress`; fails with `Cancelled` when it
    /// asks to stop.
    pub fn moved_onto_surface(
        &self,
        positions: &[Point3<f64>],
        scale: f64,
        progress: &mut Progress,
    ) -> Result<Vec<Point3<f64>>> {
        if self.count() == 0 {
            progress.report(1.0)?;
            return Ok(positions.to_vec());
        }
        let inliers: Vec<u32> = (0..positions.len() as u32)
            .filter(|&i| !self.is_outlier(i as usize))
            .collect();
        let inlier_positions: Vec<Point3<f64>> =
            inliers.iter().map(|&i| positions[i as usize]).collect();
        let index = PointIndex::with_progress(&inlier_positions, &mut progress.sub(0.0, 0.5))?;
        par_map(positions.len(), &mut progress.sub(0.5, 1.0), |i| {
            let p = positions[i];
            if !self.is_outlier(i) {
                return p;
            }
            let own = self.projected(i, &p);
            match index.nearest(&p) {
                Some(nb) => {
                    let q = inliers[nb.index as usize] as usize;
                    let n = self.normals[q];
                    let foot = self.projected(q, &positions[q]);
                    let tangent = p - n * (p - foot).dot(&n);
                    // The own fit where it agrees with the inlier's plane: it is exact on
                    // curved surfaces, the plane only to first order.
                    if (own - tangent).norm() <= scale {
                        own
                    } else {
                        tangent
                    }
                }
                _ => own,
            }
        })
    }

    /// A mesh's vertices `positions` (the points this test ran on) with its outliers
    /// repaired, and the vertices that left their ring: each moved to the centroid of its
    /// inlier neighbours over `triangles` (each neighbour counted once per triangle it shares
    /// with the vertex); an outlier with no inlier neighbour as in
    /// [`Outliers::moved_onto_surface`]. A spike displaced along a tilted normal (a ridge's
    /// flank) lands several spacings aside: its own fit drops it onto the surface there, far
    /// from its ring, and its triangles stay folded over their neighbours (relief-rigid-noisy
    /// at 100k vertices: 708 of 90k samples had normals pointing into the plate after the
    /// smoothing); when it lands near the surface its residual is small and it is no outlier
    /// at all (18 of its 952 spikes, 3–6 ε aside). So a vertex farther from its ring's
    /// centroid than the outlier cutoff and than the ring's longest edge (the edges opposite
    /// the vertex: a vertex inside its ring is closer) has left it and is moved back too. The
    /// ring's centroid is where the vertex belongs; it lies near the surface, which the
    /// smoothing that follows on noisy input puts it onto. Reports `progress`; fails with
    /// `Cancelled` when it asks to stop.
    pub fn moved_into_rings(
        &self,
        positions: &[Point3<f64>],
        triangles: &[[u32; 3]],
        scale: f64,
        progress: &mut Progress,
    ) -> Result<Vec<Point3<f64>>> {
        let mut moved = self.moved_onto_surface(positions, scale, &mut progress.sub(0.0, 0.6))?;
        let n = positions.len();
        // Every vertex's ring: the sum of its neighbours and the longest opposite edge.
        let mut rings = vec![(Vector3::zeros(), 0u32, 0.0f64); n];
        let mut step = progress.sub(0.6, 0.8);
        for (t, tri) in triangles.iter().enumerate() {
            let p = tri.map(|v| positions[v as usize]);
            for k in 0..3 {
                let (b, c) = ((k + 1) % 3, (k + 2) % 3);
                let ring = &mut rings[tri[k] as usize];
                ring.0 += p[b].coords + p[c].coords;
                ring.1 += 2;
                ring.2 = ring.2.max((p[b] - p[c]).norm());
            }
            if t % SCAN_STEP == SCAN_STEP - 1 {
                step.report(t as f64 / triangles.len() as f64)?;
            }
        }
        let repaired: Vec<bool> = (0..n)
            .map(|v| {
                let (sum, count, longest) = rings[v];
                self.is_outlier(v)
                    || (count > 0
                        && (positions[v].coords - sum / count as f64).norm()
                            > self.cutoff.max(longest))
            })
            .collect();
        let mut step = progress.sub(0.8, 1.0);
        for ring in rings.iter_mut() {
            *ring = (Vector3::zeros(), 0, 0.0);
        }
        for (t, tri) in triangles.iter().enumerate() {
            for (k, &a) in tri.iter().enumerate() {
                if !repaired[a as usize] {
                    continue;
                }
                for b in [tri[(k + 1) % 3], tri[(k + 2) % 3]] {
                    if !repaired[b as usize] {
                        let ring = &mut rings[a as usize];
                        ring.0 += positions[b as usize].coords;
                        ring.1 += 1;
                    }
                }
            }
            if t % SCAN_STEP == SCAN_STEP - 1 {
                step.report(t as f64 / triangles.len() as f64)?;
            }
        }
        for (v, &(sum, count, _)) in rings.iter().enumerate() {
            if repaired[v] && count > 0 {
                moved[v] = Point3::from(sum / count as f64);
            }
        }
        step.report(1.0)?;
        Ok(moved)
    }

    /// Correlation of the residual displacements (residual × fit normal) of neighbouring
    /// inliers of `positions` (the points this test ran on), each with its
    /// [`CORRELATION_NEIGHBOURS`] nearest: Σ dᵢ·dⱼ / Σ (|dᵢ|² + |dⱼ|²)/2 over those pairs.
    /// About 0.2 for noise (only the neighbours' shared fits correlate them), towards 1 for
    /// the misfit of detail a coarse mesh resolves (smooth, the same on neighbouring
    /// points); 0 when nothing was fitted. Computed on demand (one neighbour query per
    /// point), summed in point order, so the result does not depend on the thread count.
    /// Reports `progress` (ending with 1.0); fails with `Cancelled` when it asks to stop.
    pub fn residual_correlation(
        &self,
        positions: &[Point3<f64>],
        progress: &mut Progress,
    ) -> Result<f64> {
        let index = PointIndex::with_progress(positions, &mut progress.sub(0.0, 0.1))?;
        correlation(positions, &index, self, &mut progress.sub(0.1, 1.0))
    }
}

/// One thread's buffers for the fits of [`detect`], reused from point to point.
#[derive(Default)]
struct FitBuffers {
    /// The indices of the points within the radius, ascending.
    near: Vec<u32>,
    /// The fits' points: at most [`MAX_FIT_POINTS`] of `near`, in index order.
    others: Vec<Point3<f64>>,
    /// Height of each of `others` above the current fit.
    heights: Vec<f64>,
    /// A copy of `heights` for the median, which reorders it.
    deviations: Vec<f64>,
    /// The `others` kept by a trim, in order.
    kept: Vec<Point3<f64>>,
}

/// Runs the test of the module docs on `positions` (model units, finite, at least
/// 4) at scale `scale` (ε, model units, > 0). With `opts.threshold` = 0 nothing is an
/// outlier (the cutoff is infinite) and no fit is made. Reports `progress` (ending with
/// 1.0); fails with `Cancelled` when it asks to stop, `InvalidArgument` for bad options.
pub fn detect(
    positions: &[Point3<f64>],
    scale: f64,
    opts: &OutlierOptions,
    progress: &mut Progress,
) -> Result<Outliers> {
    opts.validate()?;
    ensure_arg(scale.is_finite() && scale > 0.0, || {
        format!("scale must be finite and > 0, got {scale}")
    })?;
    if opts.threshold == 0.0 {
        progress.report(1.0)?;
        return Ok(Outliers {
            residuals: vec![0.0; positions.len()],
            normals: vec![Vector3::z(); positions.len()],
            sigma: 0.0,
            cutoff: f64::INFINITY,
            isolated: vec![false; positions.len()],
        });
    }
    thread_local! {
        static BUFFERS: RefCell<FitBuffers> = RefCell::default();
    }
    let index = PointIndex::with_progress(positions, &mut progress.sub(0.0, 0.05))?;
    let radius = opts.radius * scale;
    let floor = opts.min_distance * scale;
    let fits = par_map(positions.len(), &mut progress.sub(0.05, 0.95), |i| {
        let p = positions[i];
        BUFFERS.with_borrow_mut(|b| {
            index.indices_within_into(&p, radius, &mut b.near);
            let isolated = b.near.len() <= MIN_NEIGHBOURS;
            if isolated {
                // Only for the fit an isolated point is moved onto: the points within the
                // radius beyond its 4th nearest, a wide cap of the surface below it.
                let reach = index.nearest_k(&p, MIN_NEIGHBOURS + 1);
                let far = reach.last().map_or(0.0, |nb| nb.distance);
                index.indices_within_into(&p, far + radius, &mut b.near);
            }
            b.near.retain(|&j| j as usize != i);
            // Gathered once, as every fit and trim below reads them again: read from the
            // input array (scattered) in each pass, and their heights evaluated anew, they
            // cost a fifth of a 1M-vertex mesh's sampling CPU time.
            let stride = b.near.len().div_ceil(MAX_FIT_POINTS).max(1);
            b.others.clear();
            b.others.extend(
                b.near
                    .iter()
                    .step_by(stride)
                    .map(|&j| positions[j as usize]),
            );
            // A plane cannot bend towards a clump of outliers the way a quadric can: it
            // decides the first trim, the quadric the second.
            let mut fit = HeightFit::plane(b.others.iter().copied(), scale);
            for _ in 0..2 {
                b.heights.clear();
                b.heights.extend(b.others.iter().map(|q| fit.height(q)));
                b.deviations.clone_from(&b.heights);
                let spread = (TRIM * MAD_TO_SIGMA * median_abs(&mut b.deviations)).max(floor);
                b.kept.clear();
                let inside = b.others.iter().zip(&b.heights);
                b.kept
                    .extend(inside.filter(|(_, h)| h.abs() <= spread).map(|(q, _)| *q));
                if b.kept.len() < QUADRIC_POINTS {
                    break;
                }
                fit = HeightFit::new(b.kept.iter().copied(), scale);
            }
            (fit.height(&p), fit.normal(), isolated)
        })
    })?;
    // The fits' outcomes split into the result's arrays in one pass, reporting as it goes
    // (at 2M points the arrays are 80 MB whose pages are touched here for the first time).
    let mut tail = progress.sub(0.95, 1.0);
    let n = fits.len();
    let (mut residuals, mut normals) = (Vec::with_capacity(n), Vec::with_capacity(n));
    let (mut isolated, mut surface) = (Vec::with_capacity(n), Vec::with_capacity(n));
    for (i, (residual, normal, alone)) in fits.into_iter().enumerate() {
        if i.is_multiple_of(SCAN_STEP) {
            tail.report(0.7 * i as f64 / n as f64)?;
        }
        residuals.push(residual);
        normals.push(normal);
        isolated.push(alone);
        if !alone {
            surface.push(residual.abs());
        }
    }
    tail.report(0.7)?;
    // One (linear) selection over the non-isolated points.
    let sigma = MAD_TO_SIGMA * median_abs(&mut surface);
    tail.report(0.9)?;
    let cutoff = (opts.threshold * sigma).max(opts.min_distance * scale);
    let mut found = Outliers {
        residuals,
        normals,
        isolated,
        sigma,
        cutoff,
    };
    if 2 * found.count() > positions.len() {
        // Too sparse at this scale to tell outliers from the surface: the test abstains.
        found.isolated.fill(false);
        found.cutoff = f64::INFINITY;
    }
    tail.report(1.0)?;
    Ok(found)
}

/// See [`Outliers::residual_correlation`].
fn correlation(
    positions: &[Point3<f64>],
    index: &PointIndex,
    found: &Outliers,
    progress: &mut Progress,
) -> Result<f64> {
    let displacement = |i: usize| found.normals[i] * found.residuals[i];
    let sums = par_map(positions.len(), progress, |i| {
        if found.is_outlier(i) {
            return (0.0, 0.0);
        }
        let d = displacement(i);
        index
            .nearest_k(&positions[i], CORRELATION_NEIGHBOURS + 1)
            .iter()
            .map(|nb| nb.index as usize)
            .filter(|&j| j != i && !found.is_outlier(j))
            .fold((0.0, 0.0), |(num, den), j| {
                let e = displacement(j);
                (
                    num + d.dot(&e),
                    den + 0.5 * (d.norm_squared() + e.norm_squared()),
                )
            })
    })?;
    let (num, den) = sums
        .iter()
        .fold((0.0, 0.0), |(a, b), &(n, d)| (a + n, b + d));
    Ok(if den > 0.0 { num / den } else { 0.0 })
}

/// The median of |values| (0 for none); reorders `values`.
fn median_abs(values: &mut [f64]) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    let mid = values.len() / 2;
    values
        .select_nth_unstable_by(mid, |a, b| a.abs().total_cmp(&b.abs()))
        .1
        .abs()
}

/// A quadratic height function fitted by weighted least squares to points around a spot,
/// in their weighted principal frame (coordinates divided by `scale` for conditioning); a
/// plane when the quadric is under-determined (fewer than 6 points) or too badly
/// conditioned to trust (e.g. all points on a line); the plane z = 0 for fewer than 3.
#[derive(Debug, Clone, Copy)]
pub(crate) struct HeightFit {
    centroid: Vector3<f64>,
    t1: Vector3<f64>,
    t2: Vector3<f64>,
    n: Vector3<f64>,
    /// Coefficients of 1, u, v, u², uv, v² (scaled units); `None` for the plane.
    quadric: Option<Vector6<f64>>,
    scale: f64,
}

/// Points with their weight (> 0), or points of weight 1.
pub(crate) trait Weighted: Copy {
    /// The point and its weight.
    fn split(self) -> (Point3<f64>, f64);
}

impl Weighted for (Point3<f64>, f64) {
    fn split(self) -> (Point3<f64>, f64) {
        self
    }
}

impl Weighted for Point3<f64> {
    fn split(self) -> (Point3<f64>, f64) {
        (self, 1.0)
    }
}

impl HeightFit {
    /// The quadric fitted to `points`.
    pub fn new<W: Weighted>(points: impl Iterator<Item = W> + Clone, scale: f64) -> Self {
        Self::fit(points, scale, true)
    }

    /// The plane fitted to `points` (their weighted principal plane).
    pub fn plane<W: Weighted>(points: impl Iterator<Item = W> + Clone, scale: f64) -> Self {
        Self::fit(points, scale, false)
    }

    fn fit<W: Weighted>(
        points: impl Iterator<Item = W> + Clone,
        scale: f64,
        quadric: bool,
    ) -> Self {
        let (count, weight, sum) =
            points
                .clone()
                .fold((0usize, 0.0, Vector3::zeros()), |acc, w| {
                    let (q, wq) = w.split();
                    (acc.0 + 1, acc.1 + wq, acc.2 + q.coords * wq)
                });
        let mut fit = HeightFit {
            centroid: Vector3::zeros(),
            t1: Vector3::x(),
            t2: Vector3::y(),
            n: Vector3::z(),
            quadric: None,
            scale,
        };
        if count < 3 || weight <= 0.0 {
            return fit;
        }
        fit.centroid = sum / weight;
        let cov = points.clone().fold(Matrix3::zeros(), |s, w| {
            let (q, wq) = w.split();
            let d = fit.local(&q);
            s + d * d.transpose() * wq
        });
        let eigen = cov.symmetric_eigen();
        let mut order = [0, 1, 2];
        order.sort_by(|&a, &b| eigen.eigenvalues[b].total_cmp(&eigen.eigenvalues[a]));
        let axis = |k: usize| -> Vector3<f64> { eigen.eigenvectors.column(order[k]).into_owned() };
        (fit.t1, fit.t2, fit.n) = (axis(0), axis(1), axis(2));
        if !quadric || count < QUADRIC_POINTS {
            return fit;
        }
        let (mut a, mut b) = (Matrix6::zeros(), Vector6::zeros());
        for w in points {
            let (q, wq) = w.split();
            let d = fit.local(&q);
            let phi = fit.basis(&d);
            a += phi * phi.transpose() * wq;
            b += phi * (d.dot(&fit.n) * wq);
        }
        if let Some(chol) = a.cholesky() {
            let pivots = chol.l_dirty().diagonal();
            if pivots.min() > 1e-6 * pivots.max() {
                fit.quadric = Some(chol.solve(&b));
            }
        }
        fit
    }

    /// Signed distance of `q` above the frame's plane (through the weighted centroid,
    /// normal [`HeightFit::normal`]), model units: the height the principal-plane fit
    /// ([`HeightFit::plane`]) of the same points gives, whatever the quadric.
    pub fn plane_height(&self, q: &Point3<f64>) -> f64 {
        self.local(q).dot(&self.n) * self.scale
    }

    /// Signed distance of `q` above the fit along [`HeightFit::normal`], model units:
    /// `q − height·normal` lies on it.
    pub fn height(&self, q: &Point3<f64>) -> f64 {
        let d = self.local(q);
        let surface = self.quadric.map_or(0.0, |c| c.dot(&self.basis(&d)));
        (d.dot(&self.n) - surface) * self.scale
    }

    /// The frame's unit normal (least-variance direction; its sign is arbitrary).
    pub fn normal(&self) -> Vector3<f64> {
        self.n
    }

    fn local(&self, q: &Point3<f64>) -> Vector3<f64> {
        (q.coords - self.centroid) / self.scale
    }

    fn basis(&self, d: &Vector3<f64>) -> Vector6<f64> {
        let (u, v) = (d.dot(&self.t1), d.dot(&self.t2));
        Vector6::new(1.0, u, v, u * u, u * v, v * v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn gaussian(rng: &mut ChaCha8Rng) -> f64 {
        let (u, v): (f64, f64) = (rng.random(), rng.random());
        (-2.0 * (1.0 - u).ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }

    /// A jittered 120 × 120 grid of spacing `h` on z = 0 with Gaussian noise σ along z; every
    /// point with probability 1% displaced by ±U(10σ, 30σ) instead (the scenes' recipe).
    /// Returns the points and which are displaced.
    fn noisy_plane(h: f64, sigma: f64, seed: u64) -> (Vec<Point3<f64>>, Vec<bool>) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut points = Vec::new();
        let mut truth = Vec::new();
        for i in 0..120 {
            for j in 0..120 {
                let jitter = |rng: &mut ChaCha8Rng| rng.random_range(-0.3..0.3) * h;
                let (x, y) = (
                    i as f64 * h + jitter(&mut rng),
                    j as f64 * h + jitter(&mut rng),
                );
                let outlier = rng.random::<f64>() < 0.01;
                let z = if outlier {
                    let sign = if rng.random::<bool>() { 1.0 } else { -1.0 };
                    sign * sigma * rng.random_range(10.0..30.0)
                } else {
                    sigma * gaussian(&mut rng)
                };
                points.push(Point3::new(x, y, z));
                truth.push(outlier);
            }
        }
        (points, truth)
    }

    fn detect_default(points: &[Point3<f64>], eps: f64) -> Outliers {
        detect(
            points,
            eps,
            &OutlierOptions::default(),
            &mut Progress::none(),
        )
        .unwrap()
    }

    #[test]
    fn finds_the_outliers_of_a_noisy_plane() {
        // ε = 2h, σ = 0.2ε: outliers lie 2–6ε off, the cutoff max(5σ̂, ε) ≈ ε.
        let (h, eps) = (0.01, 0.02);
        let sigma = 0.2 * eps;
        for seed in [1, 2] {
            let (points, truth) = noisy_plane(h, sigma, seed);
            let found = detect_default(&points, eps);
            // A leave-one-out residual has variance σ²(1 + v), v the variance (in σ²) of
            // the fit's value at the point: for a 6-parameter quadric over the ~50 points
            // within 2ε around it v ≈ 0.15, so σ̂ ≈ 1.07σ (measured 1.08).
            assert!(
                (1.0..1.15).contains(&(found.sigma / sigma)),
                "seed {seed}: σ̂ {} vs σ {sigma}",
                found.sigma
            );
            let hits = (0..points.len())
                .filter(|&i| truth[i] && found.is_outlier(i))
                .count();
            let outliers = truth.iter().filter(|&&t| t).count();
            let recall = hits as f64 / outliers as f64;
            let precision = hits as f64 / found.count() as f64;
            // Every outlier is at least 10σ off; an inlier beyond the cutoff (5σ) is a
            // 6e-7 event: at most the odd outlier next to another one may be missed.
            assert!(recall >= 0.98, "seed {seed}: recall {recall} of {outliers}");
            assert!(precision >= 0.99, "seed {seed}: precision {precision}");
            // Outliers moved onto their fit land within the noise of the plane, but for
            // the odd one in a clump of outliers, whose fit the clump tilts (measured 3 of
            // 158 at seed 1; at most 3%).
            let moved: Vec<f64> = (0..points.len())
                .filter(|&i| truth[i] && found.is_outlier(i))
                .map(|i| found.projected(i, &points[i]).z.abs())
                .collect();
            let off = moved.iter().filter(|&&z| z > 4.0 * sigma).count();
            assert!(
                off * 100 <= 3 * moved.len(),
                "seed {seed}: {off} of {} projected off",
                moved.len()
            );
        }
    }

    #[test]
    fn mesh_outliers_go_back_into_their_rings() {
        // The noisy plane as a grid mesh, its outliers also pushed 3 spacings along x (a
        // spike along a tilted normal): their own fits drop them onto the plane there, the
        // ring repair puts them back near their grid node.
        let (h, eps) = (0.01, 0.02);
        let sigma = 0.2 * eps;
        let (mut points, truth) = noisy_plane(h, sigma, 1);
        let nodes: Vec<Point3<f64>> = points.clone();
        for (p, &t) in points.iter_mut().zip(&truth) {
            if t {
                p.x += 3.0 * h;
            }
        }
        let n = 120u32;
        let triangles: Vec<[u32; 3]> = (0..n - 1)
            .flat_map(|i| (0..n - 1).map(move |j| (i, j)))
            .flat_map(|(i, j)| {
                let a = i * n + j;
                [[a, a + n, a + n + 1], [a, a + n + 1, a + 1]]
            })
            .collect();
        let found = detect_default(&points, eps);
        let own = found
            .moved_onto_surface(&points, eps, &mut Progress::none())
            .unwrap();
        let rings = found
            .moved_into_rings(&points, &triangles, eps, &mut Progress::none())
            .unwrap();
        let repaired: Vec<usize> = (0..points.len())
            .filter(|&i| truth[i] && found.is_outlier(i))
            .collect();
        assert!(repaired.len() > 100, "{} outliers found", repaired.len());
        let aside = |moved: &[Point3<f64>], i: usize| (moved[i] - nodes[i]).xy().norm();
        // Within a spacing of the node (the nodes are jittered by up to 0.3 h, a border
        // vertex's ring lies to one side of it), and within 2σ of the plane (the mean of
        // six noisy neighbours: σ/√6; measured at most 1.03σ).
        for &i in &repaired {
            assert!(aside(&own, i) > 2.0 * h, "vertex {i} was not pushed aside");
            assert!(aside(&rings, i) < h, "vertex {i}: {}", aside(&rings, i));
            assert!(
                rings[i].z.abs() < 2.0 * sigma,
                "vertex {i}: z {}",
                rings[i].z
            );
        }
        for i in (0..points.len()).filter(|&i| !found.is_outlier(i)) {
            assert_eq!(rings[i], points[i]);
        }
    }

    #[test]
    fn clean_curved_surfaces_keep_every_point() {
        // A sphere of radius 1 (Fibonacci lattice) at ε = 2 spacings, and a saddle z = x² − y²
        // over a grid: the quadric fits leave residuals far below the floor of ε.
        let n = 20_000;
        let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
        let sphere: Vec<Point3<f64>> = (0..n)
            .map(|i| {
                let z = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
                let (r, a) = ((1.0 - z * z).sqrt(), golden * i as f64);
                Point3::new(r * a.cos(), r * a.sin(), z)
            })
            .collect();
        let spacing = (4.0 * std::f64::consts::PI / n as f64).sqrt();
        let saddle: Vec<Point3<f64>> = (0..10_000)
            .map(|k| {
                let (x, y) = ((k % 100) as f64 / 99.0 - 0.5, (k / 100) as f64 / 99.0 - 0.5);
                Point3::new(x, y, x * x - y * y)
            })
            .collect();
        for (name, points, eps) in [("sphere", sphere, 2.0 * spacing), ("saddle", saddle, 0.02)] {
            let found = detect_default(&points, eps);
            assert_eq!(found.count(), 0, "{name}: cutoff {}", found.cutoff);
            assert!(found.sigma < 0.01 * eps, "{name}: σ̂ {}", found.sigma);
        }
    }

    #[test]
    fn off_and_bad_options() {
        let (points, _) = noisy_plane(0.01, 0.004, 3);
        let off = OutlierOptions {
            threshold: 0.0,
            ..Default::default()
        };
        let found = detect(&points, 0.02, &off, &mut Progress::none()).unwrap();
        assert_eq!(found.count(), 0);
        for bad in [
            OutlierOptions {
                threshold: f64::NAN,
                ..Default::default()
            },
            OutlierOptions {
                min_distance: -1.0,
                ..Default::default()
            },
            OutlierOptions {
                radius: 0.0,
                ..Default::default()
            },
        ] {
            assert!(detect(&points, 0.02, &bad, &mut Progress::none()).is_err());
        }
        assert!(detect(
            &points,
            0.0,
            &OutlierOptions::default(),
            &mut Progress::none()
        )
        .is_err());
    }
}
