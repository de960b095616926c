//! Cancellation latency and memory of one large alignment and of an attribute transfer
//! through it (issue 10).
//!
//! ```text
//! RAYON_NUM_THREADS=1 cargo run --release --example align_cancel -- [N]
//! ```
//!
//! 1. Aligns a sphere of N samples (default 2M, Fibonacci points, ε = two spacings) onto
//!    itself from eight landmark pairs, uncancelled, twice: the work of each run and the
//!    process's peak resident memory after the first (the alignment's peak: nothing else is
//!    large yet).
//! 2. Aligns it again, cancelling the ticker after 2 %, 12 %, …, 92 % and 98 % of the
//!    smaller of those works (the last half or so is the final Wendland pass), and prints
//!    the work done between the cancel and `align`'s return.
//! 3. Transfers a map from the N urshape samples to N other points on the sphere (a
//!    Fibonacci sphere offset by a quarter index, about half a spacing away, so every
//!    preimage takes Newton steps) through the alignment's deformation: the work, the
//!    number of progress reports and the longest work between two; then the same transfer
//!    cancelled by its callback at 5 %, 25 %, …, 85 % of that work, with the latency to
//!    `transfer_map`'s return.
//!
//! Work is process CPU time (the work of every thread, independent of the machine's load);
//! with one worker thread it is the time one core needs.

#[allow(dead_code)]
#[path = "common/resources.rs"]
mod resources;

use gisd::deform::{
    align, transfer_map, Alignment, DeformOptions, Deformation, InitialConstraints, PointPair,
    Target, TransferInstance, TransferOptions,
};
use gisd::progress::{Progress, Ticker};
use gisd::spatial::PointIndex;
use gisd::Stage;
use nalgebra::{Point3, Vector3};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

fn main() {
    let n: usize = std::env::args()
        .nth(1)
        .map_or(2_000_000, |v| v.parse().expect("N: a number of samples"));
    let pts = fibonacci_sphere(n, 0.0);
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
    let run = |ticker: &Ticker| {
        align(
            &pts,
            &normals,
            &target,
            &initial,
            &DeformOptions::default(),
            None,
            ticker,
        )
    };

    // The reference work is the faster of two uncancelled runs (the first also pays for
    // growing the process's heap, so the late cancels would come after a faster run's end).
    let timed = || {
        let base = work_clock();
        let alignment = run(&Ticker::default()).expect("the uncancelled alignment succeeds");
        (alignment, work_clock() - base)
    };
    let (alignment, first) = timed();
    let peak = resources::peak_rss_mib();
    let (_, second) = timed();
    let total = first.min(second);
    println!(
        "alignment of {n} samples ({} grid nodes): {:.1} and {:.1} s of work, peak resident \
         memory {peak:.0} MiB",
        alignment.deformation.node_count(),
        first.as_secs_f64(),
        second.as_secs_f64(),
    );
    for percent in [2u32, 12, 22, 32, 42, 52, 62, 72, 82, 92, 98] {
        let ticker = Ticker::default();
        let done = AtomicBool::new(false);
        let cancel_at = total * percent / 100;
        let base = work_clock();
        let (cancelled_at, returned_at, cancelled) = std::thread::scope(|s| {
            let canceller = s.spawn(|| {
                while work_clock() - base < cancel_at {
                    if done.load(Ordering::Relaxed) {
                        return None;
                    }
                    std::thread::sleep(Duration::from_millis(1));
                }
                ticker.cancel();
                Some(work_clock())
            });
            let r = run(&ticker);
            let returned = work_clock();
            done.store(true, Ordering::Relaxed);
            (canceller.join().unwrap(), returned, r.is_err())
        });
        match cancelled_at {
            Some(at) => println!(
                "alignment cancelled after {percent}% of its work: cancelled {cancelled}, \
                 latency {:.1} ms of work",
                returned_at.saturating_sub(at).as_secs_f64() * 1e3
            ),
            None => println!("alignment finished before {percent}% of its work"),
        }
    }
    transfer(&pts, &alignment, target.scale);
}

/// Part 3 of the module docs.
fn transfer(urshape: &[Point3<f64>], alignment: &Alignment, scale: f64) {
    let n = urshape.len();
    let mut positions = urshape.to_vec();
    positions.extend(fibonacci_sphere(n, 0.25));
    let (sources, targets): (Vec<u32>, Vec<u32>) =
        ((0..n as u32).collect(), (n as u32..2 * n as u32).collect());
    let identity = Deformation::identity();
    // Returns the map, the work at the cancelling callback (if it cancelled) and at the
    // return, the number of reports and the longest work between two.
    let run = |cancel_at: Option<Duration>| {
        let base = work_clock();
        let (mut last, mut reports, mut cancelled_at) = (Duration::ZERO, 0, None);
        // The longest work between two reports, and the fractions reported on either side.
        let (mut longest, mut previous, mut around) = (Duration::ZERO, 0.0, (0.0, 0.0));
        let mut callback = |_: Stage, fraction: f64| {
            let now = work_clock() - base;
            if now - last > longest {
                (longest, around) = (now - last, (previous, fraction));
            }
            (last, reports, previous) = (now, reports + 1, fraction);
            let go_on = cancel_at.is_none_or(|at| now < at);
            if !go_on {
                cancelled_at = Some(now);
            }
            go_on
        };
        let map = transfer_map(
            &positions,
            urshape,
            TransferInstance {
                deformation: &alignment.deformation,
                vertices: &sources,
            },
            TransferInstance {
                deformation: &identity,
                vertices: &targets,
            },
            scale,
            &TransferOptions::default(),
            &mut Progress::new(Some(&mut callback), Stage::Symmetries, None),
        );
        (
            map,
            cancelled_at,
            work_clock() - base,
            reports,
            (longest, around),
        )
    };
    let (map, _, total, reports, (longest, (from, to))) = run(None);
    let assigned = map
        .expect("the uncancelled transfer succeeds")
        .iter()
        .flatten()
        .count();
    println!(
        "transfer onto {n} vertices ({assigned} assigned): {:.1} s of work, {reports} progress \
         reports, longest work between two {:.1} ms (from {from:.3} to {to:.3})",
        total.as_secs_f64(),
        longest.as_secs_f64() * 1e3
    );
    for percent in [5u32, 25, 45, 65, 85] {
        let (map, cancelled_at, returned_at, _, _) = run(Some(total * percent / 100));
        let at = cancelled_at.expect("the callback cancels before the end");
        println!(
            "transfer cancelled after {percent}% of its work: cancelled {}, latency {:.1} ms of work",
            map.is_err(),
            (returned_at - at).as_secs_f64() * 1e3
        );
    }
}

/// `n` points on the unit sphere, the `i`-th at height `1 − 2(i + ½ + shift)/n`.
fn fibonacci_sphere(n: usize, shift: f64) -> Vec<Point3<f64>> {
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    (0..n)
        .map(|i| {
            let t = i as f64 + shift;
            let y = 1.0 - 2.0 * (t + 0.5) / n as f64;
            let r = (1.0 - y * y).sqrt();
            Point3::new(r * (golden * t).cos(), y, r * (golden * t).sin())
        })
        .collect()
}

/// Process CPU time (the work of every thread, independent of the machine's load).
fn work_clock() -> Duration {
    Duration::from_secs_f64(resources::cpu_ms() * 1e-3)
}
