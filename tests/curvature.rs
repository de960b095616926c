//! Curvature stage against analytic surfaces (exact normals, seeded jitter).
//!
//! ε is 1.6 × the sample spacing h throughout unless a test says otherwise, so the support
//! (2ε) holds about π·3.2² ≈ 32 samples — the 25–40 the stage is designed for. Errors are
//! "mean relative": mean |κ − κ_true| over the region divided by the largest |κ_true| of
//! that curvature, so flat directions (κ2 = 0 on a cylinder) do not divide by zero.

mod common;

use std::sync::Arc;

use common::analytic::{self, Cloud, Truth};
use gisd::curvature::{estimate, estimate_with_queries, evaluate_at, Curvature, CurvatureOptions};
use gisd::progress::{Progress, Stage};
use gisd::Error;
use nalgebra::{Point3, Rotation3, Vector3};
use rand::seq::SliceRandom;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

const SPACING: f64 = 0.02;
const EPS: f64 = 1.6 * SPACING;

fn run(c: &Cloud, eps: f64) -> Vec<Curvature> {
    estimate(
        &c.positions,
        &c.normals,
        eps,
        &CurvatureOptions::default(),
        &mut Progress::none(),
    )
    .unwrap()
}

/// Mean errors over the selected samples, relative to the largest true magnitude of each
/// quantity: (κ_max, κ_min, K of the square-window pass). Principal curvatures are compared
/// as the algebraic max/min pair, which does not depend on the |κ1| ≥ |κ2| tie-break at
/// umbilics or at the saddle's centre.
#[derive(Debug)]
struct Errors {
    kmax: f64,
    kmin: f64,
    gaussian: f64,
}

fn errors(r: &[Curvature], truth: &[Truth], select: impl Fn(usize) -> bool) -> Errors {
    let idx: Vec<usize> = (0..r.len()).filter(|&i| select(i)).collect();
    assert!(idx.len() > 50, "test region too small: {}", idx.len());
    let mean_rel = |est: &dyn Fn(usize) -> f64, tru: &dyn Fn(usize) -> f64| {
        let scale = idx.iter().map(|&i| tru(i).abs()).fold(0.0, f64::max);
        let scale = if scale > 0.0 { scale } else { 1.0 };
        idx.iter().map(|&i| (est(i) - tru(i)).abs()).sum::<f64>() / idx.len() as f64 / scale
    };
    Errors {
        kmax: mean_rel(&|i| r[i].k1.max(r[i].k2), &|i| truth[i].k1.max(truth[i].k2)),
        kmin: mean_rel(&|i| r[i].k1.min(r[i].k2), &|i| truth[i].k1.min(truth[i].k2)),
        gaussian: mean_rel(&|i| r[i].gaussian, &|i| truth[i].gaussian()),
    }
}

/// Selects the samples of a test region.
type Region<'a> = Box<dyn Fn(usize) -> bool + 'a>;

/// A named cloud, its ε and the region where it is checked.
type Case<'a> = (&'a str, &'a Cloud, f64, Region<'a>);

fn assert_finite(r: &[Curvature]) {
    for c in r {
        let v = [c.k1, c.k2, c.crease, c.gaussian];
        assert!(v.iter().all(|x| x.is_finite()), "{c:?}");
        assert!(c
            .dir1
            .iter()
            .chain(c.dir2.iter())
            .chain(c.normal.iter())
            .all(|x| x.is_finite()));
        assert!(c.k1.abs() >= c.k2.abs());
    }
}

fn sphere_cloud(n: usize) -> (Cloud, f64) {
    let h = (4.0 * std::f64::consts::PI / n as f64).sqrt();
    (analytic::sphere(n, 1.0), 1.6 * h)
}

fn cylinder_cloud() -> Cloud {
    analytic::cylinder(0.5, 2.0, SPACING, 1)
}

fn torus_cloud() -> Cloud {
    analytic::torus(1.0, 0.3, SPACING, 2)
}

/// Away from the cylinder's open rims (the support there is one-sided).
fn cylinder_interior(c: &Cloud) -> impl Fn(usize) -> bool + '_ {
    |i| c.positions[i].z.abs() < 0.8
}

/// The saddle's centre region |(x, y)| < 0.3, away from the patch border.
fn saddle_centre(c: &Cloud) -> impl Fn(usize) -> bool + '_ {
    |i| c.positions[i].coords.xy().norm() < 0.3
}

#[test]
fn clean_analytic_surfaces_within_two_percent() {
    let (sphere, eps) = sphere_cloud(12_000);
    let cyl = cylinder_cloud();
    let torus = torus_cloud();
    let saddle = analytic::saddle(1.0, SPACING, 3);
    let cases: [Case; 4] = [
        ("sphere", &sphere, eps, Box::new(|_| true)),
        ("cylinder", &cyl, EPS, Box::new(cylinder_interior(&cyl))),
        ("torus", &torus, EPS, Box::new(|_| true)),
        ("saddle", &saddle, EPS, Box::new(saddle_centre(&saddle))),
    ];
    // κ: the bound for clean data. K comes from the unweighted square window,
    // whose error on jittered samples is larger than that of κ1κ2 (measured 0.03–1.2% of
    // max |K|); 3% leaves margin for the worst case (torus) without letting a wrong K
    // formula pass.
    check_cases(cases, 0.02, 0.03);
}

/// Estimates each case and asserts the mean relative errors of κ and of K.
fn check_cases(cases: [Case; 4], kappa_tol: f64, gaussian_tol: f64) {
    for (name, c, eps, select) in cases {
        let r = run(c, eps);
        assert_finite(&r);
        let e = errors(&r, &c.truth, select);
        println!("{name} (ε = {eps}): {e:?}");
        assert!(e.kmax <= kappa_tol && e.kmin <= kappa_tol, "{name}: {e:?}");
        assert!(e.gaussian <= gaussian_tol, "{name}: {e:?}");
    }
}

#[test]
fn plane_is_flat_to_rounding() {
    let c = analytic::plane(1.0, SPACING, 4);
    let r = run(&c, EPS);
    for x in &r {
        // An exact plane is fitted exactly; only rounding remains (scaled κ ~ 1e-15).
        assert!(
            x.k1.abs() * EPS < 1e-9 && x.gaussian.abs() * EPS * EPS < 1e-9,
            "{x:?}"
        );
        assert!(x.crease.abs() < 1e-9);
        assert!((x.normal - Vector3::z()).norm() < 1e-9);
    }
}

#[test]
fn noisy_surfaces_within_stated_tolerances() {
    // Noise along the normal with σ = 0.1% of the bounding-box diagonal. Curvature is a
    // second derivative, so noise is amplified by 1/ε²: ε is set to about a quarter of the
    // smallest radius of curvature, with denser samples (h = ε/4, ~200 per support) — the
    // usual trade of bias for variance.
    let n_sphere = (4.0 * std::f64::consts::PI / 0.0375f64.powi(2)) as usize;
    let sphere = analytic::sphere(n_sphere, 1.0).with_normal_noise(1e-3, 11);
    let cyl = analytic::cylinder(0.5, 2.0, 0.125 / 4.0, 1).with_normal_noise(1e-3, 12);
    let torus = analytic::torus(1.0, 0.3, 0.075 / 4.0, 2).with_normal_noise(1e-3, 13);
    let saddle = analytic::saddle(1.0, 0.1 / 4.0, 3).with_normal_noise(1e-3, 14);
    let cases: [Case; 4] = [
        ("sphere", &sphere, 0.15, Box::new(|_| true)),
        ("cylinder", &cyl, 0.125, Box::new(cylinder_interior(&cyl))),
        ("torus", &torus, 0.075, Box::new(|_| true)),
        ("saddle", &saddle, 0.1, Box::new(saddle_centre(&saddle))),
    ];
    // Measured: κ 3–8.4% (torus κ2 worst: its tube is only 4ε wide), K 10–22%; the
    // bounds are 1.5× the worst so another seed passes while a biased fit does not.
    check_cases(cases, 0.12, 0.35);
}

#[test]
fn error_decreases_under_refinement() {
    let mut last = f64::INFINITY;
    for n in [3_000, 12_000, 48_000] {
        let (c, eps) = sphere_cloud(n);
        let e = errors(&run(&c, eps), &c.truth, |_| true);
        println!("refine {n}: {e:?}");
        // ε shrinks by 2 per step; the quadratic fit's bias is O(ε²), so the error should
        // fall by about 4 — require at least 2.5.
        assert!(e.kmax < last / 2.5, "{n}: {e:?} vs previous {last}");
        last = e.kmax;
    }
}

/// Largest |angle| in degrees between estimated and true k1 directions (sign-agnostic).
fn max_direction_error(r: &[Curvature], truth: &[Truth], select: impl Fn(usize) -> bool) -> f64 {
    (0..r.len())
        .filter(|&i| select(i))
        .map(|i| {
            r[i].dir1
                .dot(&truth[i].dir1)
                .abs()
                .min(1.0)
                .acos()
                .to_degrees()
        })
        .fold(0.0, f64::max)
}

#[test]
fn principal_directions_on_cylinder_and_torus() {
    let cyl = cylinder_cloud();
    let r = run(&cyl, EPS);
    let a = max_direction_error(&r, &cyl.truth, cylinder_interior(&cyl));
    let torus = torus_cloud();
    let t = run(&torus, EPS);
    let b = max_direction_error(&t, &torus.truth, |_| true);
    println!("max direction error: cylinder {a:.3}°, torus {b:.3}°");
    // Measured ≤ 0.4°: κ1 and κ2 differ by ≥ 2.6/model unit on both, so the eigenvector
    // is well conditioned; 2° is "a few degrees" with margin.
    assert!(a < 2.0 && b < 2.0);
    for c in t.iter().chain(r.iter()) {
        // Right-handed orthonormal frame.
        assert!((c.dir1.cross(&c.dir2) - c.normal).norm() < 1e-12);
    }
}

fn assert_close(
    a: &[Curvature],
    b: &[Curvature],
    tol: f64,
    map_dir: impl Fn(&Vector3<f64>) -> Vector3<f64>,
) {
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(b) {
        let s = x.k1.abs().max(1.0);
        assert!(
            (x.k1 - y.k1).abs() <= tol * s && (x.k2 - y.k2).abs() <= tol * s,
            "{x:?} {y:?}"
        );
        assert!(
            (x.gaussian - y.gaussian).abs() <= tol * s * s,
            "{x:?} {y:?}"
        );
        assert!(
            (x.crease - y.crease).abs() <= tol * x.crease.abs().max(1.0),
            "{x:?} {y:?}"
        );
        assert!((map_dir(&x.normal) - y.normal).norm() <= tol);
        // dir1 is defined up to sign, and arbitrary where κ1 ≈ κ2.
        if (x.k1 - x.k2).abs() > 1e-3 * s {
            assert!(
                map_dir(&x.dir1).dot(&y.dir1).abs() >= 1.0 - tol,
                "{x:?} {y:?}"
            );
        }
    }
}

#[test]
fn invariant_under_rigid_motion_reordering_and_scaling() {
    let torus = torus_cloud();
    let base = run(&torus, EPS);

    // Rigid motion: rotate and translate samples and normals.
    let rot = Rotation3::from_euler_angles(0.3, -1.1, 2.0);
    let shift = Vector3::new(5.0, -3.0, 1.5);
    let moved = Cloud {
        positions: torus.positions.iter().map(|p| rot * p + shift).collect(),
        normals: torus.normals.iter().map(|n| rot * n).collect(),
        truth: torus.truth.clone(),
    };
    // Rounding of the moved coordinates changes the fits at the 1e-12 level.
    assert_close(&base, &run(&moved, EPS), 1e-9, |d| rot * d);

    // Reordering: the same samples shuffled give the same values (permuted).
    let mut perm: Vec<usize> = (0..torus.positions.len()).collect();
    perm.shuffle(&mut ChaCha8Rng::seed_from_u64(5));
    let shuffled = Cloud {
        positions: perm.iter().map(|&i| torus.positions[i]).collect(),
        normals: perm.iter().map(|&i| torus.normals[i]).collect(),
        truth: perm.iter().map(|&i| torus.truth[i]).collect(),
    };
    let r = run(&shuffled, EPS);
    let back: Vec<Curvature> = {
        let mut v = vec![Curvature::default(); r.len()];
        for (k, &i) in perm.iter().enumerate() {
            v[i] = r[k];
        }
        v
    };
    assert_close(&base, &back, 1e-12, |d| *d);

    // Scaling by s (and ε with it): κ scales by 1/s, K by 1/s², the crease measure is
    // dimensionless.
    let s = 7.5;
    let scaled = Cloud {
        positions: torus
            .positions
            .iter()
            .map(|p| Point3::from(p.coords * s))
            .collect(),
        normals: torus.normals.clone(),
        truth: torus.truth.clone(),
    };
    let rs = run(&scaled, EPS * s);
    let unscaled: Vec<Curvature> = rs
        .iter()
        .map(|c| Curvature {
            k1: c.k1 * s,
            k2: c.k2 * s,
            gaussian: c.gaussian * s * s,
            ..*c
        })
        .collect();
    assert_close(&base, &unscaled, 1e-9, |d| *d);
}

#[test]
fn same_result_on_one_and_two_threads() {
    let torus = torus_cloud();
    let mut results = Vec::new();
    for threads in [1, 2] {
        let pool = Arc::new(
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap(),
        );
        let mut p = Progress::new(None, Stage::Curvature, Some(pool.clone()));
        let s = estimate(
            &torus.positions,
            &torus.normals,
            EPS,
            &CurvatureOptions::default(),
            &mut p,
        )
        .unwrap();
        let mut p = Progress::new(None, Stage::Curvature, Some(pool));
        let q: Vec<Point3<f64>> = torus.positions.iter().step_by(7).copied().collect();
        let v = evaluate_at(
            &torus.positions,
            &torus.normals,
            &s,
            &q,
            EPS,
            &CurvatureOptions::default(),
            &mut p,
        )
        .unwrap();
        results.push((s, v));
    }
    // Bit-identical: every point is computed on its own, with neighbours in index order.
    assert_eq!(results[0], results[1]);
}

#[test]
fn crease_measure_peaks_on_ridge_and_valley_crests() {
    // A ridge of height ε and width 1.5ε at x = −1.5ε, a groove at x = +2.25ε.
    let s = 1.5 * EPS;
    let c = analytic::extruded_crease(1.0, SPACING, 0.3, EPS, s, 5);
    let r = run(&c, EPS);
    assert_finite(&r);
    // Mean crease measure in bins of width h/2 across the profile, |y| < 0.6.
    let bins = 40;
    let lo = -4.0 * s;
    let width = 8.0 * s / bins as f64;
    let mut sum = vec![(0.0, 0); bins];
    for (p, x) in c.positions.iter().zip(&r) {
        let b = ((p.x - lo) / width).floor();
        if p.y.abs() < 0.6 && b >= 0.0 && (b as usize) < bins {
            sum[b as usize].0 += x.crease;
            sum[b as usize].1 += 1;
        }
    }
    let mean: Vec<f64> = sum.iter().map(|&(s, n)| s / n.max(1) as f64).collect();
    let centre = |b: usize| lo + (b as f64 + 0.5) * width;
    let argmax =
        |range: std::ops::Range<usize>| range.max_by(|&a, &b| mean[a].total_cmp(&mean[b])).unwrap();
    // The ridge crest (x < 0 half) and the groove bottom (x > 0 half) are both maxima of
    // |κ1| across the line, so both carry the positive peak, within one bin (h/2·1.5).
    let ridge = argmax(0..bins / 2);
    let groove = argmax(bins / 2..bins);
    println!(
        "crease peaks: ridge {:.4} at x={:.4}, groove {:.4} at x={:.4}",
        mean[ridge],
        centre(ridge),
        mean[groove],
        centre(groove)
    );
    assert!((centre(ridge) - (-s)).abs() <= 1.5 * width);
    assert!((centre(groove) - 1.5 * s).abs() <= 1.5 * width);
    assert!(mean[ridge] > 0.05 && mean[groove] > 0.05);

    // Uniformly curved and flat surfaces: |κ1| has no maximum across any line.
    let (sphere, eps) = sphere_cloud(12_000);
    let cyl = cylinder_cloud();
    for (name, r, select) in [
        (
            "sphere",
            run(&sphere, eps),
            Box::new(|_: usize| true) as Region,
        ),
        (
            "cylinder",
            run(&cyl, EPS),
            Box::new(cylinder_interior(&cyl)),
        ),
    ] {
        let worst = (0..r.len())
            .filter(|&i| select(i))
            .map(|i| r[i].crease.abs())
            .fold(0.0, f64::max);
        println!("{name}: max |crease| {worst:.2e}");
        // Measured ~1e-6: κ1 is constant, only rounding and the fits' bias remain.
        assert!(worst < 1e-4, "{name}: {worst}");
    }
}

#[test]
fn evaluate_at_between_samples_matches_analytic_values() {
    let torus = torus_cloud();
    let opts = CurvatureOptions::default();
    let samples = run(&torus, EPS);
    // Random points on the analytic torus, generally not at samples.
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let (big_r, r) = (1.0, 0.3);
    let mut queries = Vec::new();
    let mut truth = Vec::new();
    for _ in 0..2000 {
        let theta: f64 = rng.random::<f64>() * std::f64::consts::TAU;
        let phi: f64 = rng.random::<f64>() * std::f64::consts::TAU;
        let ring = big_r + r * theta.cos();
        queries.push(Point3::new(
            ring * phi.cos(),
            ring * phi.sin(),
            r * theta.sin(),
        ));
        truth.push(Truth {
            k1: 1.0 / r,
            k2: theta.cos() / ring,
            dir1: Vector3::new(
                -theta.sin() * phi.cos(),
                -theta.sin() * phi.sin(),
                theta.cos(),
            ),
        });
    }
    let v = evaluate_at(
        &torus.positions,
        &torus.normals,
        &samples,
        &queries,
        EPS,
        &opts,
        &mut Progress::none(),
    )
    .unwrap();
    assert_finite(&v);
    let e = errors(&v, &truth, |_| true);
    println!("evaluate_at on torus: {e:?}");
    // Same bound as at the samples themselves (measured the same ~0.6%).
    assert!(
        e.kmax <= 0.02 && e.kmin <= 0.02 && e.gaussian <= 0.03,
        "{e:?}"
    );
    // Fitted at the query, not copied from the nearest sample: the values vary between
    // samples as the analytic κ2 does.
    let nearest_copy: Vec<Curvature> = queries
        .iter()
        .map(|q| {
            let i = (0..torus.positions.len())
                .min_by(|&a, &b| {
                    (torus.positions[a] - q)
                        .norm()
                        .total_cmp(&(torus.positions[b] - q).norm())
                })
                .unwrap();
            samples[i]
        })
        .collect();
    let copied = errors(&nearest_copy, &truth, |_| true);
    println!("nearest-sample copy: {copied:?}");
    assert!(e.kmin < copied.kmin, "{e:?} vs {copied:?}");
    // Evaluated at the samples themselves, it reproduces `estimate` (up to the rounding of
    // κ1 passed through model units).
    let at = evaluate_at(
        &torus.positions,
        &torus.normals,
        &samples,
        &torus.positions,
        EPS,
        &opts,
        &mut Progress::none(),
    )
    .unwrap();
    assert_close(&samples, &at, 1e-12, |d| *d);
}

#[test]
fn square_window_removes_the_radial_bias_on_a_straight_crease() {
    // z = profile(x), constant in y: K = 0 everywhere. On a regular grid there is no
    // sampling noise, so what remains is the bias of each window.
    let crest = |c: &Cloud, i: usize| c.positions[i].y.abs() < 0.6 && c.positions[i].x.abs() < 0.2;
    let mean_ratio = |c: &Cloud, r: &[Curvature], k: &dyn Fn(&Curvature) -> f64| {
        let idx: Vec<usize> = (0..r.len()).filter(|&i| crest(c, i)).collect();
        let k11: f64 = idx.iter().map(|&i| c.truth[i].k1.powi(2)).sum();
        idx.iter().map(|&i| k(&r[i]).abs()).sum::<f64>() / k11
    };
    let regular = analytic::extruded_crease(1.0, SPACING, 0.0, EPS, 1.5 * EPS, 5);
    let r = run(&regular, EPS);
    let radial = mean_ratio(&regular, &r, &|c| c.k1 * c.k2);
    let square = mean_ratio(&regular, &r, &|c| c.gaussian);
    println!("regular grid: mean |κ1κ2|/κ1² = {radial:.2e}, mean |K|/κ1² = {square:.2e}");
    // Measured 2.9e-3: the radial weights over the 3D ball make κ2 bend along the crease.
    assert!(radial > 1e-3);
    // Measured ~1e-16: over an aligned square every row spans the same range across the
    // crease, so the fit has no v² term; only rounding is left.
    assert!(square < 1e-9);

    // Jittered samples: the unweighted window is unbiased but noisier than the weighted
    // one (measured 2.4e-2 vs 8e-3 of κ1²); bound the noise.
    let jittered = analytic::extruded_crease(1.0, SPACING, 0.3, EPS, 1.5 * EPS, 5);
    let r = run(&jittered, EPS);
    let square = mean_ratio(&jittered, &r, &|c| c.gaussian);
    println!("jittered grid: mean |K|/κ1² = {square:.2e}");
    assert!(square < 0.05);
}

#[test]
fn sparse_or_degenerate_points_get_the_fallback() {
    // Three isolated points (no neighbours within 2ε) and a straight line of points
    // (singular fit).
    let mut positions = vec![
        Point3::new(0.0, 0.0, 0.0),
        Point3::new(10.0, 0.0, 0.0),
        Point3::new(0.0, 10.0, 0.0),
    ];
    positions.extend((0..30).map(|i| Point3::new(20.0 + 0.01 * i as f64, 5.0, 5.0)));
    let normals: Vec<Vector3<f64>> = (0..positions.len())
        .map(|_| Vector3::new(0.0, 0.0, 2.0))
        .collect();
    let r = estimate(
        &positions,
        &normals,
        0.02,
        &CurvatureOptions::default(),
        &mut Progress::none(),
    )
    .unwrap();
    for c in &r {
        assert_eq!((c.k1, c.k2, c.crease, c.gaussian), (0.0, 0.0, 0.0, 0.0));
        assert!(
            (c.normal - Vector3::z()).norm() < 1e-15,
            "input normal, normalised"
        );
        assert!(
            c.dir1.dot(&c.normal).abs() < 1e-15
                && (c.dir1.cross(&c.dir2) - c.normal).norm() < 1e-15
        );
    }
    let q = [Point3::new(5.0, 5.0, 5.0)];
    let v = evaluate_at(
        &positions,
        &normals,
        &r,
        &q,
        0.02,
        &CurvatureOptions::default(),
        &mut Progress::none(),
    )
    .unwrap();
    assert_eq!(v[0].k1, 0.0);
}

#[test]
fn bad_input_is_rejected_with_a_clear_error() {
    let c = analytic::plane(0.2, SPACING, 1);
    let opts = CurvatureOptions::default();
    let est = |p: &[Point3<f64>], n: &[Vector3<f64>], eps: f64, o: &CurvatureOptions| {
        estimate(p, n, eps, o, &mut Progress::none()).unwrap_err()
    };
    let msg = |e: Error| e.to_string();
    assert!(msg(est(&c.positions, &c.normals, 0.0, &opts)).contains("scale"));
    assert!(msg(est(&c.positions, &c.normals, f64::NAN, &opts)).contains("scale"));
    assert!(msg(est(&c.positions, &c.normals[1..], EPS, &opts)).contains("normals"));
    let mut p = c.positions.clone();
    p[3].y = f64::INFINITY;
    assert!(
        matches!(est(&p, &c.normals, EPS, &opts), Error::InvalidGeometry(m) if m.contains("sample 3"))
    );
    let mut n = c.normals.clone();
    n[4] = Vector3::zeros();
    assert!(
        matches!(est(&c.positions, &n, EPS, &opts), Error::InvalidGeometry(m) if m.contains("normal 4"))
    );
    for (o, field) in [
        (
            CurvatureOptions {
                support: -1.0,
                ..opts.clone()
            },
            "support",
        ),
        (
            CurvatureOptions {
                gaussian_window: f64::NAN,
                ..opts.clone()
            },
            "gaussian_window",
        ),
        (
            CurvatureOptions {
                min_neighbours: 3,
                ..opts.clone()
            },
            "min_neighbours",
        ),
    ] {
        assert!(matches!(o.validate(), Err(Error::InvalidArgument(m)) if m.contains(field)));
    }
    assert!(opts.validate().is_ok());
    let s = estimate(&c.positions, &c.normals, EPS, &opts, &mut Progress::none()).unwrap();
    let ev = |p: &[Point3<f64>], n: &[Vector3<f64>], s: &[Curvature], q: &[Point3<f64>]| {
        evaluate_at(p, n, s, q, EPS, &opts, &mut Progress::none()).unwrap_err()
    };
    assert!(msg(ev(&c.positions, &c.normals, &s[1..], &c.positions)).contains("sample_curvature"));
    assert!(matches!(
        ev(&[], &[], &[], &c.positions),
        Error::InvalidGeometry(_)
    ));
    assert!(
        matches!(ev(&c.positions, &c.normals, &s, &[Point3::new(f64::NAN, 0.0, 0.0)]), Error::InvalidGeometry(m) if m.contains("query 0"))
    );
    // Empty inputs are fine.
    assert!(estimate(&[], &[], EPS, &opts, &mut Progress::none())
        .unwrap()
        .is_empty());
}

#[test]
fn cancellation_stops_the_stage() {
    let (sphere, eps) = sphere_cloud(12_000);
    let mut calls = 0;
    let mut cb = |_: Stage, f: f64| {
        calls += 1;
        f < 0.3
    };
    let mut p = Progress::new(Some(&mut cb), Stage::Curvature, None);
    let r = estimate(
        &sphere.positions,
        &sphere.normals,
        eps,
        &CurvatureOptions::default(),
        &mut p,
    );
    assert_eq!(r, Err(Error::Cancelled));
    assert!(calls > 1);
}

#[test]
fn queries_on_samples_take_their_values_and_the_others_their_own_fit() {
    // Queries in shuffled order: every third sample's position, and points halfway between
    // two neighbouring samples (on no sample). The first must equal the sample's values
    // exactly (the same fit), the others the same query evaluated on its own (each fit
    // depends only on its centre), whatever the mix.
    let torus = torus_cloud();
    let opts = CurvatureOptions::default();
    let n = torus.positions.len();
    let mut queries: Vec<(Option<usize>, Point3<f64>)> = (0..n)
        .step_by(3)
        .map(|i| (Some(i), torus.positions[i]))
        .chain((0..n - 1).step_by(5).map(|i| {
            let mid = torus.positions[i] + (torus.positions[i + 1] - torus.positions[i]) * 0.5;
            (None, mid)
        }))
        .collect();
    queries.shuffle(&mut ChaCha8Rng::seed_from_u64(4));
    let points: Vec<Point3<f64>> = queries.iter().map(|q| q.1).collect();
    let (at_samples, at_queries) = estimate_with_queries(
        &torus.positions,
        &torus.normals,
        &points,
        None,
        EPS,
        &opts,
        &mut Progress::none(),
    )
    .unwrap();
    assert_eq!(at_samples, run(&torus, EPS));
    let alone = |q: &Point3<f64>| {
        let p = [*q];
        let one = evaluate_at(
            &torus.positions,
            &torus.normals,
            &at_samples,
            &p,
            EPS,
            &opts,
            &mut Progress::none(),
        );
        one.unwrap()[0]
    };
    for (k, (sample, q)) in queries.iter().enumerate() {
        match sample {
            Some(i) => assert_eq!(at_queries[k], at_samples[*i], "query {k} at sample {i}"),
            None if k % 10 == 0 => {
                // evaluate_at recovers the samples' κ1·ε from κ1 (one rounding each), which
                // only the crease measure reads.
                let (got, one) = (at_queries[k], alone(q));
                assert_eq!(
                    Curvature { crease: 0.0, ..got },
                    Curvature { crease: 0.0, ..one }
                );
                assert!((got.crease - one.crease).abs() <= 1e-12 * one.crease.abs().max(1e-3));
            }
            None => {}
        }
    }
    // Naming the sample of each query at a sample's position (and some other sample, out
    // of range or not at the query, for the others) changes nothing: the hint is checked.
    let hints: Vec<u32> = queries
        .iter()
        .enumerate()
        .map(|(k, q)| q.0.map_or(if k % 2 == 0 { k } else { usize::MAX }, |i| i) as u32)
        .collect();
    let (_, hinted) = estimate_with_queries(
        &torus.positions,
        &torus.normals,
        &points,
        Some(&hints),
        EPS,
        &opts,
        &mut Progress::none(),
    )
    .unwrap();
    assert_eq!(hinted, at_queries);
    let short = estimate_with_queries(
        &torus.positions,
        &torus.normals,
        &points,
        Some(&hints[1..]),
        EPS,
        &opts,
        &mut Progress::none(),
    );
    assert!(matches!(short, Err(Error::InvalidArgument(_))));
}
