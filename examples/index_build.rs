//! `PointIndex` (trees of at most `TREE_POINTS` points over a Morton-sorted copy, built
//! between progress reports) against one kiddo tree over the same points, as the index
//! was before: build time, the longest gap between two reports of the build (issue 10: a
//! cancel is seen within 100 ms of work) and query times, on sphere points as a surface's
//! samples (Morton order) and in random order (a point cloud's vertices), one thread.
//!
//! ```text
//! cargo run --release --example index_build -- [POINTS...]
//! ```
//!
//! Times are process CPU time (work done, whatever else loads the machine), the best of
//! three builds; queries: 200 000 points near the sphere, `nearest`, `nearest_k` with k = 16
//! and `within` a radius of 2 mean spacings. The single tree's results are checked to be
//! the index's (same distances).

#[allow(dead_code)]
#[path = "common/resources.rs"]
mod resources;

use std::num::NonZeroUsize;
use std::sync::Arc;
use std::time::Duration;

use gisd::progress::{Progress, Stage};
use gisd::spatial::{morton_order, PointIndex};
use kiddo::{ImmutableKdTree, SquaredEuclidean};
use nalgebra::Point3;
use rand::seq::SliceRandom;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// CPU time of the whole process so far.
fn cpu() -> Duration {
    Duration::from_secs_f64(resources::cpu_ms() * 1e-3)
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

/// `n` points of the unit sphere (Fibonacci lattice) in a seeded random order.
fn sphere(n: usize) -> Vec<Point3<f64>> {
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    let mut points: Vec<Point3<f64>> = (0..n)
        .map(|i| {
            let z = 1.0 - (2.0 * i as f64 + 1.0) / n as f64;
            let s = (1.0 - z * z).sqrt();
            let phi = golden * i as f64;
            Point3::new(s * phi.cos(), s * phi.sin(), z)
        })
        .collect();
    points.shuffle(&mut ChaCha8Rng::seed_from_u64(7));
    points
}

/// The three queries of the comparison on `index` (the queries' squared-distance sums, so
/// that the work cannot be optimised away and the two indexes can be compared).
trait Queries {
    fn nearest(&self, q: &Point3<f64>) -> f64;
    fn nearest_k(&self, q: &Point3<f64>, k: usize) -> f64;
    fn within(&self, q: &Point3<f64>, r: f64) -> f64;
}

impl Queries for PointIndex {
    fn nearest(&self, q: &Point3<f64>) -> f64 {
        self.nearest(q).map_or(0.0, |n| n.distance)
    }
    fn nearest_k(&self, q: &Point3<f64>, k: usize) -> f64 {
        self.nearest_k(q, k).iter().map(|n| n.distance).sum()
    }
    fn within(&self, q: &Point3<f64>, r: f64) -> f64 {
        self.within(q, r).iter().map(|n| n.distance).sum()
    }
}

/// One kiddo tree, queried as `PointIndex` queried its single tree (square roots, `within`
/// sorted by index).
impl Queries for ImmutableKdTree<f64, 3> {
    fn nearest(&self, q: &Point3<f64>) -> f64 {
        let r = self
            .query(&[q.x, q.y, q.z])
            .nearest_one::<SquaredEuclidean<f64>>()
            .execute();
        r.distance.sqrt()
    }
    fn nearest_k(&self, q: &Point3<f64>, k: usize) -> f64 {
        let k = NonZeroUsize::new(k).expect("k > 0");
        let found = self
            .query(&[q.x, q.y, q.z])
            .nearest_n::<SquaredEuclidean<f64>>(k)
            .execute();
        found.iter().map(|r| r.distance.sqrt()).sum()
    }
    fn within(&self, q: &Point3<f64>, r: f64) -> f64 {
        let found = self
            .query(&[q.x, q.y, q.z])
            .within::<SquaredEuclidean<f64>>(r * r)
            .unsorted()
            .execute();
        let mut found: Vec<(u32, f64)> = found
            .into_iter()
            .map(|r| (r.item, r.distance.sqrt()))
            .collect();
        found.sort_unstable_by_key(|n| n.0);
        found.iter().map(|n| n.1).sum()
    }
}

/// Per query kind: the CPU time of all queries and the sum of their answers.
fn time_queries(index: &dyn Queries, queries: &[Point3<f64>], r: f64) -> [(Duration, f64); 3] {
    let run = |f: &dyn Fn(&Point3<f64>) -> f64| {
        let start = cpu();
        let sum: f64 = queries.iter().map(f).sum();
        (cpu() - start, sum)
    };
    [
        run(&|q| index.nearest(q)),
        run(&|q| index.nearest_k(q, 16)),
        run(&|q| index.within(q, r)),
    ]
}

/// The best of three `build`s: its CPU time and the longest gap between the reports it
/// makes through the sink it is given (from the start to the first, between reports, from
/// the last to the end).
fn best_build<T>(mut build: impl FnMut(&mut Progress) -> T) -> (T, Duration, Duration, usize) {
    let pool = Arc::new(
        rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .expect("a one-thread pool"),
    );
    let mut best: Option<(T, Duration, Duration, usize)> = None;
    for _ in 0..3 {
        let mut reports = Vec::new();
        let mut cb = |_: Stage, _: f64| {
            reports.push(cpu());
            true
        };
        let mut progress = Progress::new(Some(&mut cb), Stage::Samples, Some(pool.clone()));
        let start = cpu();
        let built = build(&mut progress);
        let end = cpu();
        drop(progress);
        let times: Vec<Duration> = [start]
            .into_iter()
            .chain(reports.iter().copied())
            .chain([end])
            .collect();
        let gap = times
            .windows(2)
            .map(|w| w[1] - w[0])
            .max()
            .unwrap_or_default();
        if best.as_ref().is_none_or(|b| end - start < b.1) {
            best = Some((built, end - start, gap, reports.len()));
        }
    }
    best.expect("three builds")
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let sizes: Vec<usize> = std::env::args()
        .skip(1)
        .map(|a| a.parse())
        .collect::<Result<_, _>>()?;
    let sizes = if sizes.is_empty() {
        vec![200_000, 1_000_000, 2_000_000, 4_000_000]
    } else {
        sizes
    };
    println!(
        "| points | order | one tree: build ms | index: build ms, reports, longest gap ms | \
         query time index / one tree: nearest, nearest_k(16), within(2 spacings) |"
    );
    println!("|---|---|---|---|---|");
    for n in sizes {
        let random = sphere(n);
        let samples: Vec<Point3<f64>> = morton_order(&random)
            .iter()
            .map(|&i| random[i as usize])
            .collect();
        let spacing = (4.0 * std::f64::consts::PI / n as f64).sqrt();
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let queries: Vec<Point3<f64>> = (0..200_000)
            .map(|_| {
                let p = random[rng.random_range(0..n)];
                let mut j = || (rng.random::<f64>() - 0.5) * spacing;
                p + nalgebra::Vector3::new(j(), j(), j())
            })
            .collect();
        for (order, points) in [("samples (Morton)", &samples), ("random", &random)] {
            let coords: Vec<[f64; 3]> = points.iter().map(|p| [p.x, p.y, p.z]).collect();
            let (tree, tree_ms, _, _) = best_build(|_| {
                ImmutableKdTree::<f64, 3>::new_from_slice(&coords).expect("fits u32")
            });
            let (index, index_ms, gap, reports) = best_build(|progress| {
                PointIndex::with_progress(points, progress).expect("not cancelled")
            });
            let one = time_queries(&tree, &queries, 2.0 * spacing);
            let split = time_queries(&index, &queries, 2.0 * spacing);
            for (a, b) in one.iter().zip(&split) {
                // Sums of the same distances in the same order, up to tie order in k-NN.
                assert!((a.1 - b.1).abs() <= 1e-9 * a.1.abs(), "{} vs {}", a.1, b.1);
            }
            let ratio = |k: usize| split[k].0.as_secs_f64() / one[k].0.as_secs_f64();
            println!(
                "| {n} | {order} | {:.0} | {:.0}, {reports}, {:.1} | {:.2}, {:.2}, {:.2} |",
                ms(tree_ms),
                ms(index_ms),
                ms(gap),
                ratio(0),
                ratio(1),
                ratio(2)
            );
        }
    }
    Ok(())
}
