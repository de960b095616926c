//! How fast each stage stops when the progress callback cancels (issue 10: within 100 ms of
//! work), on a mid-size scene, as a mesh and as a point cloud.
//!
//! ```text
//! cargo run --release --example cancel_latency -- [VERTICES] [THREADS]
//! ```
//!
//! For every stage it prints, over one uncancelled run: the number of progress reports and
//! the longest gap between two consecutive ones (the worst case: a cancel request waits at
//! most this long for the next check) with the fractions reported on either side of it
//! (which step it is), and over runs cancelled at 10 %, 50 % and 90 % of the
//! stage: the longest time from the callback's non-zero return to `run` returning. Wall
//! clock on a shared machine: read the numbers against the stage's own duration.

use std::sync::Arc;
use std::time::{Duration, Instant};

use gisd::scenes::{self, SceneOptions};
use gisd::surface::SurfaceInput;
use gisd::{Analysis, Error, Params, Stage};

/// Stage timing of one uncancelled run.
struct Profile {
    duration: Duration,
    reports: usize,
    longest_gap: Duration,
    /// The stage fractions reported before and after the longest gap (0 before the first).
    gap_between: (f64, f64),
}

fn stages() -> impl Iterator<Item = Stage> {
    Stage::ALL
        .into_iter()
        .filter(|&s| s <= gisd::pipeline::LAST_IMPLEMENTED_STAGE)
}

/// Per stage: duration, reports and the longest gap between reports (from the stage's start
/// to its first report, between reports, and from the last report to the stage's end).
fn profile(input: &Arc<SurfaceInput>, params: &Params) -> Vec<Profile> {
    let mut a = Analysis::new(Arc::clone(input), params.clone()).expect("valid input");
    let mut times: Vec<(Stage, Instant, f64)> = Vec::new();
    let start = Instant::now();
    let mut cb = |stage: Stage, fraction: f64| {
        times.push((stage, Instant::now(), fraction));
        true
    };
    a.run(gisd::pipeline::LAST_IMPLEMENTED_STAGE, Some(&mut cb))
        .expect("the run succeeds");
    let mut stage_start = start;
    stages()
        .map(|stage| {
            let own: Vec<(Instant, f64)> = times
                .iter()
                .filter(|t| t.0 == stage)
                .map(|t| (t.1, t.2))
                .collect();
            let end = own.last().expect("every stage reports").0;
            let mut previous = (stage_start, 0.0);
            let mut longest_gap = Duration::ZERO;
            let mut gap_between = (0.0, 0.0);
            for &t in &own {
                if t.0 - previous.0 > longest_gap {
                    longest_gap = t.0 - previous.0;
                    gap_between = (previous.1, t.1);
                }
                previous = t;
            }
            let p = Profile {
                duration: end - stage_start,
                reports: own.len(),
                longest_gap,
                gap_between,
            };
            stage_start = end;
            p
        })
        .collect()
}

/// Time from the callback cancelling at `fraction` of `stage` to `run` returning.
fn cancel_latency(
    input: &Arc<SurfaceInput>,
    params: &Params,
    stage: Stage,
    fraction: f64,
) -> Duration {
    let mut a = Analysis::new(Arc::clone(input), params.clone()).expect("valid input");
    let mut cancelled_at = None;
    let mut cb = |s: Stage, f: f64| {
        if s == stage && f >= fraction {
            cancelled_at.get_or_insert_with(Instant::now);
            false
        } else {
            true
        }
    };
    let r = a.run(stage, Some(&mut cb));
    let returned = Instant::now();
    assert_eq!(r, Err(Error::Cancelled), "{stage:?} at {fraction}");
    returned - cancelled_at.expect("the callback cancelled")
}

fn ms(d: Duration) -> String {
    format!("{:.1}", d.as_secs_f64() * 1e3)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let vertices: usize = args.first().map_or(Ok(200_000), |v| v.parse())?;
    let threads: usize = args.get(1).map_or(Ok(1), |v| v.parse())?;
    println!("{vertices} vertices, {threads} worker thread(s)");
    println!(
        "| input | stage | stage ms | reports | longest gap ms (between fractions) | \
         cancel → return ms (10/50/90 %) |"
    );
    println!("|---|---|---|---|---|---|");
    for name in ["relief-rigid", "relief-rigid-points"] {
        let scene = scenes::generate(name, &SceneOptions { vertices, seed: 0 })?;
        let input = Arc::new(if scene.is_point_cloud() {
            SurfaceInput::from_points(scene.positions, None)?
        } else {
            SurfaceInput::from_mesh(scene.positions, scene.triangles)?
        });
        let params = Params {
            threads,
            ..Params::default()
        };
        for (stage, p) in stages().zip(profile(&input, &params)) {
            let latencies: Vec<String> = [0.1, 0.5, 0.9]
                .iter()
                .map(|&f| ms(cancel_latency(&input, &params, stage, f)))
                .collect();
            println!(
                "| {name} | {} | {} | {} | {} ({:.3}–{:.3}) | {} |",
                stage.name(),
                ms(p.duration),
                p.reports,
                ms(p.longest_gap),
                p.gap_between.0,
                p.gap_between.1,
                latencies.join(" / ")
            );
        }
    }
    Ok(())
}
