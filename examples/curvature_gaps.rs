//! The curvature stage's longest gap between two progress reports (issue 10: a cancel is
//! seen within 100 ms of work), on a sphere point cloud in random order, one worker thread,
//! with the samples themselves as queries (a point cloud's vertices) and with other points
//! (a mesh's vertices).
//!
//! ```text
//! cargo run --release --example curvature_gaps -- [POINTS]
//! ```
//!
//! Gaps are process CPU time (work done, whatever else loads the machine), from the call to
//! its first report, between reports and from the last report to the return.

#[allow(dead_code)]
#[path = "../tests/common/analytic.rs"]
mod analytic;

use std::sync::Arc;
use std::time::Duration;

use gisd::curvature::{estimate_with_queries, CurvatureOptions};
use gisd::progress::{Progress, Stage};
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// CPU time of the whole process so far.
fn cpu() -> Duration {
    let mut t = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime only writes the timespec it is given.
    unsafe { libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut t) };
    Duration::new(t.tv_sec as u64, t.tv_nsec as u32)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let n: usize = std::env::args()
        .nth(1)
        .map_or(Ok(2_000_000), |v| v.parse())?;
    let pool = Arc::new(rayon::ThreadPoolBuilder::new().num_threads(1).build()?);
    let sphere = analytic::sphere(n, 1.0);
    let mut order: Vec<usize> = (0..n).collect();
    order.shuffle(&mut ChaCha8Rng::seed_from_u64(7));
    let positions: Vec<_> = order.iter().map(|&i| sphere.positions[i]).collect();
    let normals: Vec<_> = order.iter().map(|&i| sphere.normals[i]).collect();
    let other = analytic::sphere(n * 5 / 4, 1.0).positions;
    // 1.6 × the mean spacing, as in the curvature benchmark.
    let scale = 1.6 * (4.0 * std::f64::consts::PI / n as f64).sqrt();
    for (name, queries) in [("samples", &positions), ("other points", &other)] {
        let mut reports = Vec::new();
        let mut cb = |_: Stage, f: f64| {
            reports.push((cpu(), f));
            true
        };
        let mut progress = Progress::new(Some(&mut cb), Stage::Curvature, Some(pool.clone()));
        let start = cpu();
        let opts = CurvatureOptions::default();
        estimate_with_queries(
            &positions,
            &normals,
            queries,
            None,
            scale,
            &opts,
            &mut progress,
        )?;
        let end = cpu();
        let mut previous = (start, 0.0);
        let mut longest = (Duration::ZERO, 0.0, 0.0);
        for &(t, f) in reports.iter().chain([(end, 1.0)].iter()) {
            if t - previous.0 > longest.0 {
                longest = (t - previous.0, previous.1, f);
            }
            previous = (t, f);
        }
        println!(
            "{n} points, queries = {name}: {:.0} ms CPU, {} reports, longest gap {:.1} ms \
             (between fractions {:.3} and {:.3})",
            (end - start).as_secs_f64() * 1e3,
            reports.len(),
            longest.0.as_secs_f64() * 1e3,
            longest.1,
            longest.2
        );
    }
    Ok(())
}
