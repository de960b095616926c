//! MLS smoothing of noisy input before sampling (the paper's own scans were "MLS filtered
//! for noise suppression", §7).
//!
//! The crease measure is a fourth-order quantity (κ1 times its second derivative across
//! the line): Gaussian noise of a few tenths of ε along the normal, which the quadric fits
//! at window ε leave in κ1 as ±0.2/ε, breaks crest lines into pieces (measured on
//! relief-rigid-noisy-points, σ = 0.29 ε: the crease measure of the crest samples fell from
//! a median of 3.5 to 0.9, half of them below the seed level). Each point is therefore
//! projected once onto the quadratic MLS surface of its neighbours with the Gaussian window
//! `exp(−|x|²/(window·ε)²)` (support `2·window·ε`, itself included, fitted in the weighted
//! principal frame), when the input's robust noise level σ̂ (from [`super::outliers`])
//! exceeds `noise_level`·ε. Clean input (σ̂ ≈ 0) is left exactly as it is; so is a point
//! with fewer than 2 others in its window; where the quadric disagrees with the
//! neighbours' plane by more than the window, the point goes onto the plane.

use std::cell::RefCell;

use nalgebra::Point3;

use super::outliers::HeightFit;
use crate::error::{ensure_arg, Result};
use crate::progress::{par_map, Progress};
use crate::spatial::{Neighbour, PointIndex};

/// Options of the MLS smoothing. Lengths are in units of ε.
#[derive(Debug, Clone, PartialEq)]
pub struct SmoothingOptions {
    /// Input whose robust noise level σ̂ exceeds this is smoothed, in ε, ≥ 0. Default 0.1.
    pub noise_level: f64,
    /// Size of the Gaussian window of the projection, in ε, ≥ 0 (0 = never smooth).
    /// Default 1.5 (on the noisy scenes 1 and 2 did worse).
    pub window: f64,
}

impl Default for SmoothingOptions {
    fn default() -> Self {
        SmoothingOptions {
            noise_level: 0.1,
            window: 1.5,
        }
    }
}

impl SmoothingOptions {
    /// Checks every field; the message names the first offending one.
    pub fn validate(&self) -> Result<()> {
        for (name, v) in [("noise_level", self.noise_level), ("window", self.window)] {
            ensure_arg(v.is_finite() && (0.0..=100.0).contains(&v), || {
                format!(
                    "sampling.smoothing_{name} must be finite and in [0, 100] (units of \
                     scale), got {v}"
                )
            })?;
        }
        Ok(())
    }
}

/// Every point of `positions` (model units) projected onto the quadratic MLS surface of its
/// neighbours at window `window` (model units, > 0), see the module docs. Reports
/// `progress`; fails with `Cancelled` when it asks to stop.
pub(crate) fn smooth(
    positions: &[Point3<f64>],
    window: f64,
    progress: &mut Progress,
) -> Result<Vec<Point3<f64>>> {
    thread_local! {
        static NEAR: RefCell<Vec<Neighbour>> = const { RefCell::new(Vec::new()) };
    }
    let index = PointIndex::with_progress(positions, &mut progress.sub(0.0, 0.05))?;
    let inv = 1.0 / (window * window);
    par_map(positions.len(), &mut progress.sub(0.05, 1.0), |i| {
        let p = positions[i];
        NEAR.with_borrow_mut(|near| {
            index.within_into(&p, 2.0 * window, near);
            if near.len() < 3 {
                // No surface to project onto (an outlier the outlier test left): a fit of
                // fewer than 3 points is the plane z = 0, which would throw `p` there.
                return p;
            }
            let weighted = near.iter().map(|nb| {
                let q = positions[nb.index as usize];
                (q, (-(nb.distance * nb.distance) * inv).exp())
            });
            let fit = HeightFit::new(weighted, window);
            let (curved, flat) = (fit.height(&p), fit.plane_height(&p));
            // The plane through the neighbours' centroid moves `p` by at most 2·window; a
            // quadric that disagrees with it by more than the window is ill-conditioned (a
            // few neighbours along a sharp edge of a coarse mesh) and would throw `p` off
            // the surface (measured: CGAL's fandisk with 0.1% noise at ε 0.8 × its median
            // edge length, vertices 112 ε away).
            let height = if (curved - flat).abs() <= window {
                curved
            } else {
                flat
            };
            p - fit.normal() * height
        })
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::surface::{sample, SamplingOptions, SurfaceInput};
    use nalgebra::Vector3;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// A Fibonacci sphere of radius 1 with Gaussian noise σ along the normal.
    fn noisy_sphere(n: usize, sigma: f64, seed: u64) -> Vec<Point3<f64>> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
        (0..n)
            .map(|i| {
                let z = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
                let (r, a) = ((1.0 - z * z).sqrt(), golden * i as f64);
                let (u, v): (f64, f64) = (rng.random(), rng.random());
                let g = (-2.0 * (1.0 - u).ln()).sqrt() * (std::f64::consts::TAU * v).cos();
                Point3::from(Vector3::new(r * a.cos(), r * a.sin(), z) * (1.0 + sigma * g))
            })
            .collect()
    }

    fn rms_off_sphere(points: &[Point3<f64>]) -> f64 {
        let sum: f64 = points.iter().map(|p| (p.coords.norm() - 1.0).powi(2)).sum();
        (sum / points.len() as f64).sqrt()
    }

    #[test]
    fn smoothing_removes_most_noise_and_little_shape() {
        // 20 000 points (spacing 0.025), ε = 0.05, σ = 0.3ε: the window of 1.5ε averages
        // ~100 points, so the noise falls by far more than 3×; on the clean sphere the
        // quadric fit's bias, O(w²κ²·w), stays below 1% of ε.
        let eps = 0.05;
        // The window chosen on the noisy scenes (see `SmoothingOptions::window`).
        let window = 1.5 * eps;
        let noisy = noisy_sphere(20_000, 0.3 * eps, 1);
        let before = rms_off_sphere(&noisy);
        let after = rms_off_sphere(&smooth(&noisy, window, &mut Progress::none()).unwrap());
        assert!(after < before / 3.0, "rms {before} → {after}");
        let clean = noisy_sphere(20_000, 0.0, 1);
        let moved = rms_off_sphere(&smooth(&clean, window, &mut Progress::none()).unwrap());
        assert!(moved < 0.01 * eps, "clean sphere moved off by {moved}");
    }

    #[test]
    fn sampling_cleans_noisy_clouds_and_leaves_clean_ones_alone() {
        let eps = 0.05;
        // Smoothing on, at the window chosen on the noisy scenes.
        let opts = SamplingOptions {
            smoothing: SmoothingOptions {
                window: 1.5,
                ..Default::default()
            },
            ..SamplingOptions::default()
        };
        // Clean: exactly the points a sampling without the cleaning keeps.
        let clean = noisy_sphere(20_000, 0.0, 2);
        let input = SurfaceInput::from_points(clean.clone(), None).unwrap();
        let plain = SamplingOptions {
            outliers: crate::surface::OutlierOptions {
                threshold: 0.0,
                ..Default::default()
            },
            ..SamplingOptions::default()
        };
        let a = sample(&input, eps, 0, &opts, &mut Progress::none()).unwrap();
        let b = sample(&input, eps, 0, &plain, &mut Progress::none()).unwrap();
        assert_eq!(a.positions, b.positions);
        // Noisy (σ = 0.3ε) with 200 points 3–6ε outside the sphere: none of them survives,
        // and the samples lie closer to the sphere than the input did.
        let mut points = noisy_sphere(20_000, 0.3 * eps, 3);
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        for k in (0..points.len()).step_by(100) {
            points[k] = Point3::from(points[k].coords * (1.0 + eps * rng.random_range(3.0..6.0)));
        }
        let input = SurfaceInput::from_points(points.clone(), None).unwrap();
        let s = sample(&input, eps, 0, &opts, &mut Progress::none()).unwrap();
        assert!(
            s.origin.iter().all(|&o| o % 100 != 0),
            "an outlier was kept"
        );
        let surface: Vec<Point3<f64>> = (0..points.len())
            .filter(|k| k % 100 != 0)
            .map(|k| points[k])
            .collect();
        let (before, after) = (rms_off_sphere(&surface), rms_off_sphere(&s.positions));
        assert!(after < before / 3.0, "rms {before} → {after}");
    }
}
