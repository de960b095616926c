//! Cancellation latency of one large alignment (issue 10): aligns a sphere of N samples
//! (default 2M, Fibonacci points, ε = two spacings) onto itself from eight landmark pairs and
//! cancels its ticker after 0.2–13 s of work (process CPU time), printing the work done between
//! the cancel and `align`'s return.
//!
//! ```text
//! RAYON_NUM_THREADS=1 cargo run --release --example align_cancel -- [N]
//! ```
//!

#[path = "common/resources.rs"]
mod resources;

use gisd::deform::{align, DeformOptions, InitialConstraints, PointPair, Target};
use gisd::progress::Ticker;
use gisd::spatial::PointIndex;
use nalgebra::{Point3, Vector3};
use std::time::Duration;
fn main() {
    let n: usize = std::env::args()
        .nth(1)
        .map_or(2_000_000, |v| v.parse().unwrap());
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    let pts: Vec<Point3<f64>> = (0..n)
        .map(|i| {
            let y = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
            let r = (1.0 - y * y).sqrt();
            let t = golden * i as f64;
            Point3::new(r * t.cos(), y, r * t.sin())
        })
        .collect();
    let normals: Vec<Vector3<f64>> = pts.iter().map(|p| p.coords).collect();
    let spacing = (4.0 * std::f64::consts::PI / n as f64).sqrt();
    let index = PointIndex::new(&pts);
    let target = Target {
        positions: &pts,
        normals: &normals,
        index: &index,
        scale: 2.0 * spacing,
    };
    let initial = InitialConstraints {
        points: (0..8)
            .map(|k| {
                let p = pts[k * n / 8];
                PointPair {
                    source: p,
                    target: p,
                }
            })
            .collect(),
        polylines: vec![],
    };
    for delay in [200u64, 1000, 2500, 4000, 6000, 8000, 10000, 13000] {
        let ticker = Ticker::default();
        let cancel_at = Duration::from_millis(delay);
        let base = work_clock();
        let (cancelled_at, returned_at, cancelled) = std::thread::scope(|s| {
            let canceller = s.spawn(|| {
                while work_clock() - base < cancel_at {
                    std::thread::sleep(Duration::from_millis(1));
                }
                ticker.cancel();
                work_clock()
            });
            let r = align(
                &pts,
                &normals,
                &target,
                &initial,
                &DeformOptions::default(),
                None,
                &ticker,
            );
            let returned = work_clock();
            (canceller.join().unwrap(), returned, r.is_err())
        });
        println!(
            "cancel after {delay} ms of work: cancelled {cancelled}, latency {:.1} ms of work",
            (returned_at.saturating_sub(cancelled_at)).as_secs_f64() * 1e3
        );
    }
    println!("peak resident memory {:.0} MiB", resources::peak_rss_mib());
}

/// Process CPU time (the work of every thread, independent of the machine's load).
fn work_clock() -> Duration {
    Duration::from_secs_f64(resources::cpu_ms() * 1e-3)
}
