//! How fast each stage stops when the progress callback cancels (issue 10: within 100 ms of
//! work), on a mid-size scene, as a mesh and as a point cloud.
//!
//! ```text
//! cargo run --release --example cancel_latency -- [VERTICES] [THREADS] [PRESET] [LAST] [CANCEL]
//! ```
//!
//! For every stage it prints, over one uncancelled run: the number of progress reports and
//! the three longest gaps between two consecutive ones (the longest is the worst case: a
//! cancel request waits at most this long for the next check) with the fractions reported
//! on either side of each (which step it is), and over runs cancelled after 5 %, 15 %, …,
//! 95 % of the stage's work (the stages before it run once): the longest time from the
//! callback's non-zero return to `run` returning. Work inside `Progress::polled` keeps reporting while it runs, so for
//! those stages the last column is the one that counts.
//!
//! Gaps and latencies are process CPU time on Linux (work done, whatever else loads the
//! machine; with one worker thread that is the time one core needs), wall clock elsewhere;
//! stage durations are wall clock. PRESET `isometric` runs the isometric preset (geodesic
//! distances in the matching) instead of the default `generalized` one. LAST (a stage name,
//! e.g. `sampling`) stops at that stage, for inputs of millions of vertices whose later
//! stages would take long (the k-d trees over the samples are built in the sampling stage).
//! CANCEL (stage names separated by commas, `all` by default, `none`) limits the cancelled
//! runs to those stages: at millions of vertices each costs about five runs of its stage,
//! while one uncancelled run profiles every stage up to LAST.

use std::sync::Arc;
use std::time::{Duration, Instant};

use gisd::params::Preset;
use gisd::scenes::{self, SceneOptions};
use gisd::surface::SurfaceInput;
use gisd::{Analysis, Error, Params, Stage};

/// Work done by the process so far: its CPU time on Linux, wall-clock time elsewhere.
fn work_clock() -> Duration {
    #[cfg(target_os = "linux")]
    {
        #[repr(C)]
        struct Timespec {
            seconds: i64,
            nanoseconds: i64,
        }
        extern "C" {
            fn clock_gettime(clock: i32, time: *mut Timespec) -> i32;
        }
        /// `CLOCK_PROCESS_CPUTIME_ID` of Linux.
        const PROCESS_CPU_TIME: i32 = 2;
        let mut t = Timespec {
            seconds: 0,
            nanoseconds: 0,
        };
        // SAFETY: `clock_gettime` writes one `struct timespec` (two 64-bit fields on the
        // 64-bit Linux targets) to the valid, writable `t`.
        if unsafe { clock_gettime(PROCESS_CPU_TIME, &mut t) } == 0 {
            return Duration::new(t.seconds as u64, t.nanoseconds as u32);
        }
    }
    static START: std::sync::OnceLock<Instant> = std::sync::OnceLock::new();
    START.get_or_init(Instant::now).elapsed()
}

/// Stage timing of one uncancelled run.
struct Profile {
    duration: Duration,
    /// The stage's work (see [`work_clock`]).
    work: Duration,
    reports: usize,
    /// The [`GAPS_SHOWN`] longest gaps, longest first, each with the stage fractions
    /// reported before and after it (0 before the first report).
    gaps: Vec<(Duration, f64, f64)>,
}

/// Gaps between reports shown per stage: the longest, and the next ones to show which
/// steps come close.
const GAPS_SHOWN: usize = 3;

/// The last stage measured (LAST on the command line, the last implemented one by default).
static LAST: std::sync::OnceLock<Stage> = std::sync::OnceLock::new();

fn last() -> Stage {
    *LAST
        .get()
        .unwrap_or(&gisd::pipeline::LAST_IMPLEMENTED_STAGE)
}

fn stages() -> impl Iterator<Item = Stage> {
    Stage::ALL.into_iter().filter(|&s| s <= last())
}

/// Per stage: duration, reports and the longest gap between reports (from the stage's start
/// to its first report, between reports, and from the last report to the stage's end).
fn profile(input: &Arc<SurfaceInput>, params: &Params) -> Vec<Profile> {
    let mut a = Analysis::new(Arc::clone(input), params.clone()).expect("valid input");
    let mut times: Vec<(Stage, Instant, Duration, f64)> = Vec::new();
    let start = (Instant::now(), work_clock());
    let mut cb = |stage: Stage, fraction: f64| {
        times.push((stage, Instant::now(), work_clock(), fraction));
        true
    };
    a.run(last(), Some(&mut cb)).expect("the run succeeds");
    let mut stage_start = start;
    stages()
        .map(|stage| {
            let own: Vec<(Instant, Duration, f64)> = times
                .iter()
                .filter(|t| t.0 == stage)
                .map(|t| (t.1, t.2, t.3))
                .collect();
            let end = *own.last().expect("every stage reports");
            let mut previous = (stage_start.1, 0.0);
            let mut gaps = Vec::with_capacity(own.len());
            for &(_, work, fraction) in &own {
                gaps.push((work - previous.0, previous.1, fraction));
                previous = (work, fraction);
            }
            gaps.sort_by_key(|g| std::cmp::Reverse(g.0));
            gaps.truncate(GAPS_SHOWN);
            let p = Profile {
                duration: end.0 - stage_start.0,
                work: end.1 - stage_start.1,
                reports: own.len(),
                gaps,
            };
            stage_start = (end.0, end.1);
            p
        })
        .collect()
}

/// Fractions of a stage's work after which [`cancel_latency`] cancels it (at the next
/// report: by work rather than by reported fraction, so that cancels also land inside
/// `Progress::polled` work, whose fraction moves in steps).
const CANCEL_AT: [f64; 10] = [0.05, 0.15, 0.25, 0.35, 0.45, 0.55, 0.65, 0.75, 0.85, 0.95];

/// The longest time from the callback cancelling `stage` (whose uncancelled run did `work`)
/// after one of [`CANCEL_AT`] of its work to `run` returning (the stages before it run
/// once, uncancelled).
fn cancel_latency(
    input: &Arc<SurfaceInput>,
    params: &Params,
    stage: Stage,
    work: Duration,
) -> Duration {
    let mut a = Analysis::new(Arc::clone(input), params.clone()).expect("valid input");
    if let Some(before) = stages().take_while(|&s| s < stage).last() {
        a.run(before, None).expect("the run succeeds");
    }
    CANCEL_AT
        .iter()
        .map(|&fraction| {
            let mut cancelled_at = None;
            let mut started = None;
            let mut cb = |s: Stage, f: f64| {
                let now = work_clock();
                let started = *started.get_or_insert(now);
                // A run doing less work than the profiled one is cancelled at its end.
                if s == stage && (now - started >= work.mul_f64(fraction) || f >= 1.0) {
                    cancelled_at.get_or_insert(now);
                    false
                } else {
                    true
                }
            };
            let r = a.run(stage, Some(&mut cb));
            let returned = work_clock();
            assert_eq!(r, Err(Error::Cancelled), "{stage:?} at {fraction}");
            returned - cancelled_at.expect("the callback cancelled")
        })
        .max()
        .unwrap_or_default()
}

fn ms(d: Duration) -> String {
    format!("{:.1}", d.as_secs_f64() * 1e3)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let vertices: usize = args.first().map_or(Ok(200_000), |v| v.parse())?;
    let threads: usize = args.get(1).map_or(Ok(1), |v| v.parse())?;
    let preset = match args.get(2).map(String::as_str) {
        None | Some("generalized") => Preset::Generalized,
        Some("isometric") => Preset::Isometric,
        Some(other) => return Err(format!("unknown preset '{other}'").into()),
    };
    let stage_named = |name: &str| {
        Stage::ALL
            .into_iter()
            .find(|s| s.name() == name)
            .ok_or_else(|| format!("unknown stage '{name}'"))
    };
    if let Some(name) = args.get(3) {
        LAST.set(stage_named(name)?).expect("set once");
    }
    let cancelled: Vec<Stage> = match args.get(4).map(String::as_str) {
        None | Some("all") => stages().collect(),
        Some("none") => Vec::new(),
        Some(names) => names
            .split(',')
            .map(stage_named)
            .collect::<Result<_, _>>()?,
    };
    println!("{vertices} vertices, {threads} worker thread(s), {preset:?} preset");
    println!(
        "| input | stage | stage ms (wall) | reports | longest gaps ms (between fractions) | \
         cancel → return ms (worst of 10) |"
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
            ..Params::preset(preset)
        };
        // `Analysis::new` chooses ε (scale 0: automatic) and cannot be cancelled.
        let began = work_clock();
        let scale = Analysis::new(Arc::clone(&input), params.clone())?.scale();
        println!(
            "| {name} | new (automatic ε = {scale:.3e}) | — | — | {} | — |",
            ms(work_clock() - began)
        );
        for (stage, p) in stages().zip(profile(&input, &params)) {
            let latency = if cancelled.contains(&stage) {
                ms(cancel_latency(&input, &params, stage, p.work))
            } else {
                "—".into()
            };
            let gaps: Vec<String> = p
                .gaps
                .iter()
                .map(|&(gap, from, to)| format!("{} ({from:.3}–{to:.3})", ms(gap)))
                .collect();
            println!(
                "| {name} | {} | {} | {} | {} | {} |",
                stage.name(),
                ms(p.duration),
                p.reports,
                gaps.join(", "),
                latency
            );
        }
    }
    Ok(())
}
