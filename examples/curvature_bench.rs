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

/// CPU time (user + system) of the whole process so far, in ms. On a machine shared with
/// other jobs the wall-clock time includes waiting for a core; the CPU time does not.
fn cpu_ms() -> f64 {
    // SAFETY: `rusage` is plain integers, for which all-zero bytes are a valid value.
    let mut u: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: getrusage only writes the struct it is given.
    unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut u) };
    let ms = |t: libc::timeval| t.tv_sec as f64 * 1e3 + t.tv_usec as f64 * 1e-3;
    ms(u.ru_utime) + ms(u.ru_stime)
}

/// Timing of one configuration.
struct Timing {
    /// Best wall-clock time of the runs, ms.
    wall: f64,
    /// CPU time of the best run, ms.
    cpu: f64,
    /// Mean |κ − 1| over both principal curvatures.
    error: f64,
}

/// Best of `runs` runs of `estimate` on `threads` threads.
fn time(p: &[Point3<f64>], n: &[Vector3<f64>], threads: usize, runs: usize) -> Timing {
    let pool = Arc::new(
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("thread pool"),
    );
    let opts = CurvatureOptions::default();
    let eps = scale_for(p.len());
    let mut best = Timing {
        wall: f64::INFINITY,
        cpu: 0.0,
        error: 0.0,
    };
    for _ in 0..runs {
        let mut progress = Progress::new(None, Stage::Curvature, Some(pool.clone()));
        let (start, cpu) = (Instant::now(), cpu_ms());
        let c = estimate(p, n, eps, &opts, &mut progress).expect("estimate");
        let wall = start.elapsed().as_secs_f64() * 1e3;
        if wall < best.wall {
            best = Timing {
                wall,
                cpu: cpu_ms() - cpu,
                error: c
                    .iter()
                    .map(|c| (c.k1 - 1.0).abs() + (c.k2 - 1.0).abs())
                    .sum::<f64>()
                    / (2 * c.len()) as f64,
            };
        }
    }
    best
}

fn main() {
    let all = std::thread::available_parallelism().map_or(1, |n| n.get());
    println!("gisd curvature (estimate incl. crease and Gaussian passes), sphere R = 1, {all} threads available");
    println!(
        "{:>9} {:>10} {:>12} {:>12} {:>14} {:>9} {:>11}",
        "points", "ms 1 thr", "ms all thr", "µs/pt 1 thr", "CPU µs/pt 1 t", "speed-up", "mean |Δκ|"
    );
    for (count, runs) in [(20_000, 5), (100_000, 3), (1_000_000, 1)] {
        let cloud = analytic::sphere(count, 1.0);
        let one = time(&cloud.positions, &cloud.normals, 1, runs);
        let many = time(&cloud.positions, &cloud.normals, all, runs);
        let per_point = |ms: f64| ms * 1e3 / count as f64;
        println!(
            "{count:>9} {:>10.1} {:>12.1} {:>12.2} {:>14.2} {:>9.2} {:>11.2e}",
            one.wall,
            many.wall,
            per_point(one.wall),
            per_point(one.cpu),
            one.wall / many.wall,
            one.error
        );
    }
    // The Fibonacci lattice is generated in scan order along z; shuffle it.
    let cloud = analytic::sphere(1_000_000, 1.0);
    let mut order: Vec<usize> = (0..cloud.positions.len()).collect();
    order.shuffle(&mut ChaCha8Rng::seed_from_u64(7));
    let p: Vec<_> = order.iter().map(|&i| cloud.positions[i]).collect();
    let n: Vec<_> = order.iter().map(|&i| cloud.normals[i]).collect();
    let sorted = time(&cloud.positions, &cloud.normals, 1, 1);
    let random = time(&p, &n, 1, 1);
    println!(
        "1M points, 1 thread: scan order {:.1} ms ({:.2} CPU µs/pt), random order {:.1} ms ({:.2} CPU µs/pt)",
        sorted.wall,
        sorted.cpu * 1e-3,
        random.wall,
        random.cpu * 1e-3
    );
}
