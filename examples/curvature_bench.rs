//! gisd's side of the curvature benchmark: sphere point clouds of 20k, 100k and 1M points,
//! timed on one thread and on all threads, plus a 1M-point cloud in random order.
//!
//! Run with `cargo run --release --example curvature_bench` (about a minute).

#[allow(dead_code)]
#[path = "../tests/common/analytic.rs"]
mod analytic;

use std::sync::Arc;
use std::time::Instant;

use gisd::curvature::{estimate, CurvatureOptions};
use gisd::progress::{Progress, Stage};
use nalgebra::{Point3, Vector3};
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// ε for a Fibonacci sphere of `n` points and radius 1: 1.6 × the mean spacing, so the
/// support (2ε) holds about 32 points.
fn scale_for(n: usize) -> f64 {
    1.6 * (4.0 * std::f64::consts::PI / n as f64).sqrt()
}

/// Best wall-clock time (ms) of `runs` runs of `estimate` on `threads` threads, and the
/// mean |κ − 1| over both principal curvatures of the last run.
fn time(p: &[Point3<f64>], n: &[Vector3<f64>], threads: usize, runs: usize) -> (f64, f64) {
    let pool = Arc::new(
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("thread pool"),
    );
    let opts = CurvatureOptions::default();
    let eps = scale_for(p.len());
    let mut best = f64::INFINITY;
    let mut err = 0.0;
    for _ in 0..runs {
        let mut progress = Progress::new(None, Stage::Curvature, Some(pool.clone()));
        let start = Instant::now();
        let c = estimate(p, n, eps, &opts, &mut progress).expect("estimate");
        best = best.min(start.elapsed().as_secs_f64() * 1e3);
        err = c
            .iter()
            .map(|c| (c.k1 - 1.0).abs() + (c.k2 - 1.0).abs())
            .sum::<f64>()
            / (2 * c.len()) as f64;
    }
    (best, err)
}

fn main() {
    let all = std::thread::available_parallelism().map_or(1, |n| n.get());
    println!("gisd curvature (estimate incl. crease and Gaussian passes), sphere R = 1, {all} threads available");
    println!(
        "{:>9} {:>10} {:>12} {:>12} {:>9} {:>12}",
        "points", "ms 1 thr", "ms all thr", "µs/pt 1 thr", "speed-up", "mean |Δκ|"
    );
    for (count, runs) in [(20_000, 5), (100_000, 3), (1_000_000, 1)] {
        let cloud = analytic::sphere(count, 1.0);
        let (t1, err) = time(&cloud.positions, &cloud.normals, 1, runs);
        let (ta, _) = time(&cloud.positions, &cloud.normals, all, runs);
        println!(
            "{count:>9} {t1:>10.1} {ta:>12.1} {:>12.2} {:>9.2} {err:>12.2e}",
            t1 * 1e3 / count as f64,
            t1 / ta
        );
    }
    // The Fibonacci lattice is generated in scan order along z; shuffle it.
    let cloud = analytic::sphere(1_000_000, 1.0);
    let mut order: Vec<usize> = (0..cloud.positions.len()).collect();
    order.shuffle(&mut ChaCha8Rng::seed_from_u64(7));
    let p: Vec<_> = order.iter().map(|&i| cloud.positions[i]).collect();
    let n: Vec<_> = order.iter().map(|&i| cloud.normals[i]).collect();
    let (sorted, _) = time(&cloud.positions, &cloud.normals, all, 1);
    let (random, _) = time(&p, &n, all, 1);
    println!(
        "1M points, all threads: scan order {sorted:.1} ms, random order {random:.1} ms ({:.2} µs/pt vs {:.2})",
        random * 1e3 / 1e6,
        sorted * 1e3 / 1e6
    );
}
