//! Concurrency, determinism and cancellation through the C API (issue 10), over every stage
//! up to `gisd::pipeline::LAST_IMPLEMENTED_STAGE`:
//!
//! - eight threads running analyses on distinct handles at once give bit-identical results
//!   to sequential runs;
//! - eight threads reading every result of one analysis at once (racing on the lazily built
//!   C copies) see the same arrays;
//! - the same input and seed give bit-identical results across runs and for 1 and 2 worker
//!   threads;
//! - a progress callback returning non-zero in the middle of any stage gives
//!   `GISD_STATUS_CANCELLED`; the stages before it are kept, the analysis runs again to the
//!   same results, and progress is monotone within each stage and ends at 1.0.
//! - so does a cancel reaching work that runs under `Progress::polled` (isometric matching,
//!   dense stage).
//!
//! When a later stage is implemented, add its arrays to [`results`].
//! `examples/cancel_latency.rs` measures how fast each stage stops.

#[path = "common/surface_shapes.rs"]
mod surface_shapes;

use std::ffi::{c_int, c_void, CStr};
use std::ptr::{null, null_mut};
use std::sync::{Arc, Barrier};

use gisd::ffi::analysis::*;
use gisd::ffi::params::*;
use gisd::ffi::status::*;
use gisd::ffi::surface::*;
use gisd::pipeline::LAST_IMPLEMENTED_STAGE;
use gisd::Stage;

/// The stages this version runs, in order.
fn stages() -> impl Iterator<Item = Stage> {
    Stage::ALL
        .into_iter()
        .filter(|&s| s <= LAST_IMPLEMENTED_STAGE)
}

fn last_error() -> String {
    // SAFETY: gisd returns a valid NUL-terminated string, read before the next gisd call.
    unsafe { CStr::from_ptr(gisd_last_error_message()) }
        .to_string_lossy()
        .into_owned()
}

#[track_caller]
fn ok(status: gisd_status) {
    assert_eq!(status, gisd_status::Ok, "{}", last_error());
}

/// A handle shared between threads for the uses the header documents as thread-safe
/// (reading a surface or a finished analysis).
struct Shared<T>(*mut T);
impl<T> Clone for Shared<T> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<T> Copy for Shared<T> {}
// SAFETY: only used for the concurrent reads documented as safe.
unsafe impl<T> Send for Shared<T> {}

/// Two rounded boxes: their rounded edges are crease lines and the boxes repeat, so every
/// stage has a non-trivial result (about 42 000 samples at ε = 0.05).
fn rounded_box() -> Shared<gisd_surface> {
    let m = surface_shapes::two_rounded_boxes(1.0, 0.06, 12);
    let xyz: Vec<f64> = m.positions.iter().flat_map(|p| [p.x, p.y, p.z]).collect();
    let tri: Vec<u32> = m.triangles.into_iter().flatten().collect();
    let mut s = null_mut();
    // SAFETY: arrays of the stated lengths, writable out-pointer.
    ok(unsafe {
        gisd_surface_from_mesh(
            xyz.as_ptr(),
            xyz.len() / 3,
            tri.as_ptr(),
            tri.len() / 3,
            &mut s,
        )
    });
    Shared(s)
}

fn params(threads: u32) -> gisd_params {
    let mut p = std::mem::MaybeUninit::<gisd_params>::uninit();
    // SAFETY: gisd_params_default writes every field of a writable struct.
    let mut p = unsafe {
        ok(gisd_params_default(
            gisd_preset::Generalized as c_int,
            p.as_mut_ptr(),
        ));
        p.assume_init()
    };
    p.scale = 0.05;
    p.seed = 11;
    p.threads = threads;
    p
}

fn new_analysis(s: Shared<gisd_surface>, threads: u32) -> *mut gisd_analysis {
    let mut a = null_mut();
    // SAFETY: a live surface (only read), valid params, writable out-pointer.
    ok(unsafe { gisd_analysis_new(s.0, &params(threads), &mut a) });
    a
}

/// Appends the bit patterns of `values` to `out`.
fn bits(out: &mut Vec<u64>, values: impl IntoIterator<Item = f64>) {
    out.extend(values.into_iter().map(f64::to_bits));
}

/// Every result of every implemented stage, as bit patterns (so NaN, −0 and any last-bit
/// difference count), read through the C accessors. `stage` arrays that are not ready yet
/// are `None`.
fn results(a: *const gisd_analysis) -> Vec<Option<Vec<u64>>> {
    stages()
        .map(|stage| {
            let mut out = Vec::new();
            // SAFETY: a live analysis that is not being run or freed; each array holds
            // `count` records while it lives and is copied out here.
            unsafe {
                let mut count = 0;
                let status = match stage {
                    Stage::Samples => {
                        let (mut xyz, mut normals, mut map) = (null(), null(), null());
                        let s = gisd_analysis_samples(a, &mut xyz, &mut normals, &mut count);
                        if s == gisd_status::Ok {
                            bits(&mut out, slice(xyz, 3 * count).iter().copied());
                            bits(&mut out, slice(normals, 3 * count).iter().copied());
                            ok(gisd_analysis_vertex_to_sample(a, &mut map, &mut count));
                            out.extend(slice(map, count).iter().map(|&m| u64::from(m)));
                        }
                        s
                    }
                    Stage::Curvature => {
                        let mut c = null();
                        let s = gisd_analysis_vertex_curvature(a, &mut c, &mut count);
                        if s == gisd_status::Ok {
                            let mut curvature = slice(c, count).to_vec();
                            ok(gisd_analysis_sample_curvature(a, &mut c, &mut count));
                            curvature.extend_from_slice(slice(c, count));
                            for c in curvature {
                                bits(&mut out, [c.k1, c.k2, c.crease, c.gaussian]);
                                bits(&mut out, c.normal.into_iter().chain(c.dir1).chain(c.dir2));
                            }
                        }
                        s
                    }
                    Stage::Features => {
                        let (mut v, mut e, mut p) = (null(), null(), null());
                        let s = gisd_analysis_feature_vertices(a, &mut v, &mut count);
                        if s == gisd_status::Ok {
                            for v in slice(v, count) {
                                bits(&mut out, v.position.into_iter().chain(v.normal));
                                out.extend([v.kind as u64, v.sign as u64, u64::from(v.sample)]);
                            }
                            ok(gisd_analysis_feature_edges(a, &mut e, &mut count));
                            for e in slice(e, count) {
                                out.extend([u64::from(e.from), u64::from(e.to)]);
                                bits(&mut out, [e.length, e.curvature]);
                                bits(&mut out, e.tangent_from.into_iter().chain(e.tangent_to));
                                out.extend([e.polyline_offset as u64, e.polyline_count as u64]);
                            }
                            ok(gisd_analysis_feature_polylines(a, &mut p, &mut count));
                            bits(&mut out, slice(p, 3 * count).iter().copied());
                        }
                        s
                    }
                    Stage::Matching => {
                        let sets = gisd_analysis_match_set_count(a);
                        let (mut mirrored, mut score) = (0, 0.0);
                        // Ready: instance 0 of set 0 exists, or there is no set (an index
                        // out of range, not NOT_READY).
                        let s = gisd_analysis_match_instance(a, 0, 0, &mut mirrored, &mut score);
                        if s == gisd_status::Ok || (sets == 0 && s == gisd_status::InvalidArgument)
                        {
                            for set in 0..sets {
                                for i in 0..gisd_analysis_match_instance_count(a, set) {
                                    ok(gisd_analysis_match_instance(
                                        a,
                                        set,
                                        i,
                                        &mut mirrored,
                                        &mut score,
                                    ));
                                    out.push(u64::from(mirrored));
                                    bits(&mut out, [score]);
                                    let (mut pairs, mut edges) = (null(), null());
                                    ok(gisd_analysis_match_vertices(
                                        a, set, i, &mut pairs, &mut count,
                                    ));
                                    out.extend(
                                        slice(pairs, 2 * count).iter().map(|&v| u64::from(v)),
                                    );
                                    ok(gisd_analysis_match_edges(
                                        a, set, i, &mut edges, &mut count,
                                    ));
                                    for e in slice(edges, count) {
                                        out.extend(
                                            [e.start_edge, e.edge, e.reversed].map(u64::from),
                                        );
                                    }
                                }
                            }
                            gisd_status::Ok
                        } else {
                            s
                        }
                    }
                    Stage::Symmetries => {
                        let symmetries = gisd_analysis_symmetry_count(a);
                        let mut score = 0.0;
                        // Ready: symmetry 0 exists, or there is none (an index out of range,
                        // not NOT_READY).
                        let s = gisd_analysis_symmetry_score(a, 0, &mut score);
                        if s == gisd_status::Ok
                            || (symmetries == 0 && s == gisd_status::InvalidArgument)
                        {
                            // The deformations at a few points on and one far off the model.
                            let probe = [
                                0.5, 0.0, 0.0, -0.3, 0.5, 0.2, 0.1, -0.2, -0.5, 9.0, 9.0, 9.0,
                            ];
                            let mut moved = [0.0; 12];
                            for sym in 0..symmetries {
                                ok(gisd_analysis_symmetry_score(a, sym, &mut score));
                                bits(&mut out, [score]);
                                for i in 0..gisd_analysis_instance_count(a, sym) {
                                    let (mut mirrored, mut residual) = (0, 0.0);
                                    ok(gisd_analysis_instance(
                                        a,
                                        sym,
                                        i,
                                        &mut mirrored,
                                        &mut residual,
                                    ));
                                    out.push(u64::from(mirrored));
                                    bits(&mut out, [residual]);
                                    let mut indices = null();
                                    ok(gisd_analysis_instance_vertices(
                                        a,
                                        sym,
                                        i,
                                        &mut indices,
                                        &mut count,
                                    ));
                                    out.extend(slice(indices, count).iter().map(|&v| u64::from(v)));
                                    ok(gisd_analysis_instance_deform(
                                        a,
                                        sym,
                                        i,
                                        probe.as_ptr(),
                                        probe.len() / 3,
                                        moved.as_mut_ptr(),
                                    ));
                                    bits(&mut out, moved);
                                }
                            }
                            gisd_status::Ok
                        } else {
                            s
                        }
                    }
                };
                match status {
                    gisd_status::Ok => Some(out),
                    gisd_status::NotReady => None,
                    other => panic!("{stage:?}: {other:?} {}", last_error()),
                }
            }
        })
        .collect()
}

/// A C array as a slice (empty for NULL).
///
/// # Safety
/// `data` must be NULL or point to `len` records that outlive the slice's use.
unsafe fn slice<'a, T>(data: *const T, len: usize) -> &'a [T] {
    if data.is_null() {
        &[]
    } else {
        // SAFETY: forwarded contract.
        unsafe { std::slice::from_raw_parts(data, len) }
    }
}

/// Runs a fresh analysis of `s` with `threads` workers to the last stage; its results.
fn analyse(s: Shared<gisd_surface>, threads: u32) -> Vec<Option<Vec<u64>>> {
    let a = new_analysis(s, threads);
    // SAFETY: a live analysis, no callback; freed once after reading.
    unsafe {
        ok(gisd_analysis_run(
            a,
            gisd_stage::from(LAST_IMPLEMENTED_STAGE) as c_int,
            None,
            null_mut(),
        ));
        let r = results(a);
        gisd_analysis_free(a);
        r
    }
}

#[test]
fn runs_are_bit_identical_across_runs_thread_counts_and_concurrent_analyses() {
    let s = rounded_box();
    let reference = analyse(s, 1);
    // Every stage ran; those up to the feature graph have something to compare (the
    // matching's instance sets may be empty).
    assert!(reference.iter().all(Option::is_some));
    assert!(reference[..=Stage::Features as usize]
        .iter()
        .all(|r| r.as_ref().is_some_and(|v| !v.is_empty())));
    // The dense stage grows a symmetry on the box (one of two instances at this ε), so the
    // comparison covers instances and deformations, not an empty list.
    assert!(reference[Stage::Symmetries as usize]
        .as_ref()
        .is_some_and(|v| !v.is_empty()));
    assert!(analyse(s, 1) == reference, "a second run differs");
    assert!(analyse(s, 2) == reference, "2 worker threads differ from 1");
    // Eight analyses at once on distinct handles (sharing the surface, read only), with
    // 1 or 2 workers each; a barrier makes them start together.
    let start = Arc::new(Barrier::new(8));
    let workers: Vec<_> = (0..8)
        .map(|i| {
            let start = Arc::clone(&start);
            std::thread::spawn(move || {
                start.wait();
                analyse(s, 1 + i % 2)
            })
        })
        .collect();
    for (i, w) in workers.into_iter().enumerate() {
        assert!(
            w.join().unwrap() == reference,
            "concurrent analysis {i} differs"
        );
    }
    // SAFETY: a live surface, freed once after every worker joined.
    unsafe { gisd_surface_free(s.0) };
}

#[test]
fn one_finished_analysis_is_read_by_eight_threads_at_once() {
    let s = rounded_box();
    let a = Shared(new_analysis(s, 0));
    // SAFETY: live handles; the run finishes before any reader starts.
    unsafe {
        ok(gisd_analysis_run(
            a.0,
            gisd_stage::from(LAST_IMPLEMENTED_STAGE) as c_int,
            None,
            null_mut(),
        ));
        gisd_surface_free(s.0);
    }
    // The first reads race on building the cached C copies of the results.
    let start = Arc::new(Barrier::new(8));
    let readers: Vec<_> = (0..8)
        .map(|_| {
            let start = Arc::clone(&start);
            std::thread::spawn(move || {
                let a = a;
                start.wait();
                let r = results(a.0);
                let mut first = null();
                let mut count = 0;
                // SAFETY: a live analysis, only read while the readers run.
                ok(unsafe { gisd_analysis_vertex_curvature(a.0, &mut first, &mut count) });
                (r, first as usize)
            })
        })
        .collect();
    let seen: Vec<_> = readers.into_iter().map(|r| r.join().unwrap()).collect();
    assert!(
        seen.iter().all(|r| r.0 == seen[0].0),
        "readers saw different results"
    );
    assert!(
        seen.iter().all(|r| r.1 == seen[0].1),
        "one cached array for everyone"
    );
    // SAFETY: a live analysis, freed once after the readers joined.
    unsafe { gisd_analysis_free(a.0) };
}

/// Progress as seen by the callback, and when to cancel.
struct Recorder {
    reports: Vec<(gisd_stage, f64)>,
    /// Cancel at the first report of this stage at or past this fraction.
    cancel: Option<(gisd_stage, f64)>,
}

unsafe extern "C" fn record(stage: gisd_stage, fraction: f64, user_data: *mut c_void) -> c_int {
    // SAFETY: `user_data` is the `Recorder` the test passed, alive during the run.
    let r = unsafe { &mut *user_data.cast::<Recorder>() };
    r.reports.push((stage, fraction));
    c_int::from(r.cancel.is_some_and(|(s, f)| s == stage && fraction >= f))
}

fn run_recorded(
    a: *mut gisd_analysis,
    cancel: Option<(gisd_stage, f64)>,
) -> (gisd_status, Recorder) {
    let mut r = Recorder {
        reports: Vec::new(),
        cancel,
    };
    // SAFETY: a live analysis; the recorder outlives the call.
    let status = unsafe {
        gisd_analysis_run(
            a,
            gisd_stage::from(LAST_IMPLEMENTED_STAGE) as c_int,
            Some(record),
            (&raw mut r).cast(),
        )
    };
    (status, r)
}

/// Each stage's reports are in [0, 1], non-decreasing and end with 1.0; stages come in
/// pipeline order.
#[track_caller]
fn check_progress(reports: &[(gisd_stage, f64)], expected: &[gisd_stage]) {
    let mut order: Vec<gisd_stage> = reports.iter().map(|r| r.0).collect();
    order.dedup();
    assert_eq!(order, expected, "stages in order, each once");
    for &stage in expected {
        let f: Vec<f64> = reports
            .iter()
            .filter(|r| r.0 == stage)
            .map(|r| r.1)
            .collect();
        assert!(
            f.iter().all(|f| (0.0..=1.0).contains(f)),
            "{stage:?}: {f:?}"
        );
        assert!(
            f.windows(2).all(|w| w[0] <= w[1]),
            "{stage:?} not monotone: {f:?}"
        );
        assert_eq!(f.last(), Some(&1.0), "{stage:?} does not end at 1.0");
    }
}

#[test]
fn cancelling_mid_stage_is_clean_and_the_analysis_runs_again() {
    let s = rounded_box();
    let a = new_analysis(s, 0);
    let (status, uncancelled) = run_recorded(a, None);
    assert_eq!(status, gisd_status::Ok, "{}", last_error());
    let reference = results(a);
    // SAFETY: a live analysis, freed once.
    unsafe { gisd_analysis_free(a) };
    let all: Vec<gisd_stage> = stages().map(gisd_stage::from).collect();
    for (k, stage) in stages().enumerate() {
        let cancel_at = gisd_stage::from(stage);
        // The middle one of the stage's reports strictly inside (0, 1): a stage's progress
        // may jump (the Symmetries stage from its first pass to 1.0 when no second pass is
        // needed), and cancelling at the final 1.0 is not mid-stage.
        let inside: Vec<f64> = uncancelled
            .reports
            .iter()
            .filter(|r| r.0 == cancel_at && r.1 > 0.0 && r.1 < 1.0)
            .map(|r| r.1)
            .collect();
        assert!(!inside.is_empty(), "{stage:?} reports nothing mid-stage");
        let fraction = inside[inside.len() / 2];
        let a = new_analysis(s, 0);
        let (status, r) = run_recorded(a, Some((cancel_at, fraction)));
        assert_eq!(
            status,
            gisd_status::Cancelled,
            "{stage:?}: {}",
            last_error()
        );
        assert!(last_error().contains("cancelled"), "{}", last_error());
        let &(last_stage, last_fraction) = r.reports.last().unwrap();
        assert_eq!(last_stage, cancel_at, "nothing reported after the cancel");
        assert!(
            (fraction..1.0).contains(&last_fraction),
            "{stage:?} cancelled at {last_fraction}"
        );
        // The stages before are kept, the cancelled one and later ones are not ready.
        let partial = results(a);
        assert!(
            partial[..k] == reference[..k],
            "{stage:?}: earlier stages kept"
        );
        assert!(
            partial[k..].iter().all(Option::is_none),
            "{stage:?}: nothing after"
        );
        // Run again: only the remaining stages run, to the same results.
        let (status, r) = run_recorded(a, None);
        assert_eq!(status, gisd_status::Ok, "{}", last_error());
        check_progress(&r.reports, &all[k..]);
        assert!(results(a) == reference, "{stage:?}: the re-run differs");
        // SAFETY: a live analysis, freed once.
        unsafe { gisd_analysis_free(a) };
    }
    // A cancelled analysis may be freed right away (leak and double-free checks: valgrind
    // and ASan runs of the C++ tests, scripts/hardening.sh).
    let a = new_analysis(s, 0);
    assert_eq!(
        run_recorded(a, Some((all[0], 0.0))).0,
        gisd_status::Cancelled
    );
    // SAFETY: live handles, each freed once.
    unsafe {
        gisd_analysis_free(a);
        gisd_surface_free(s.0);
    }
}

#[test]
fn progress_of_an_uncancelled_run_is_monotone_and_complete() {
    let s = rounded_box();
    let a = new_analysis(s, 2);
    let (status, r) = run_recorded(a, None);
    assert_eq!(status, gisd_status::Ok, "{}", last_error());
    let all: Vec<gisd_stage> = stages().map(gisd_stage::from).collect();
    check_progress(&r.reports, &all);
    // Cancellation granularity: the per-sample stages report repeatedly, not only at their
    // end (the matching's work depends on the graph and may be tiny; its cancellation is
    // tested in tests/matching.rs).
    for &stage in &all[..=Stage::Features as usize] {
        let n = r.reports.iter().filter(|x| x.0 == stage).count();
        assert!(n >= 5, "{stage:?} reports only {n} times");
    }
    // SAFETY: live handles, each freed once.
    unsafe {
        gisd_analysis_free(a);
        gisd_surface_free(s.0);
    }
}

/// A cancel on a stage's final progress report (fraction 1.0) cancels that stage: the run
/// returns `Cancelled` and the stage counts as not run (regression: its result used to be
/// kept without a timing).
#[test]
fn cancelling_on_the_final_report_keeps_nothing_of_the_stage() {
    let m = surface_shapes::icosphere(1.0, 3);
    let input = gisd::surface::SurfaceInput::from_mesh(m.positions, m.triangles).unwrap();
    let mut analysis = gisd::Analysis::new(Arc::new(input), gisd::Params::default()).unwrap();
    let mut cancel_at_end =
        |stage: gisd::Stage, fraction: f64| !(stage == gisd::Stage::Curvature && fraction >= 1.0);
    let result = analysis.run(gisd::Stage::Curvature, Some(&mut cancel_at_end));
    assert!(matches!(result, Err(gisd::Error::Cancelled)), "{result:?}");
    assert!(analysis.has_run(gisd::Stage::Samples));
    assert!(!analysis.has_run(gisd::Stage::Curvature));
    assert!(!analysis.timings().contains_key(&gisd::Stage::Curvature));
    // Run again without cancelling: the stage completes.
    analysis.run(gisd::Stage::Curvature, None).unwrap();
    assert!(analysis.has_run(gisd::Stage::Curvature));
}

/// A cancel that reaches work running under `Progress::polled` (the isometric matching's
/// geodesic distances, the dense stage's alignments and region growing) as it starts stops
/// that work: `Cancelled`, nothing of the stage kept, and the re-run gives the uncancelled
/// result. (The matching's second report is the one its geodesic step makes before it
/// starts; the dense stage's first is its first alignment's.)
#[test]
fn cancelling_polled_work_is_clean_and_the_analysis_runs_again() {
    use gisd::params::Preset;
    use gisd::{Analysis, Error, Params};
    let m = surface_shapes::two_rounded_boxes(1.0, 0.06, 12);
    let input = gisd::surface::SurfaceInput::from_mesh(m.positions, m.triangles).unwrap();
    let input = Arc::new(input);
    let params = Params {
        scale: 0.05,
        ..Params::preset(Preset::Isometric)
    };
    let mut reference = Analysis::new(Arc::clone(&input), params.clone()).unwrap();
    reference.run(Stage::Symmetries, None).unwrap();
    let expected = reference.symmetry_report().unwrap().symmetries;
    assert!(
        !expected.is_empty(),
        "the boxes have a dense symmetry to compare"
    );
    for (stage, nth) in [
        (Stage::Matching, 2),
        (Stage::Symmetries, 1),
        (Stage::Symmetries, 3),
    ] {
        let mut a = Analysis::new(Arc::clone(&input), params.clone()).unwrap();
        let mut seen = 0;
        let mut cancel = |s: Stage, _f: f64| {
            seen += usize::from(s == stage);
            seen < nth
        };
        let result = a.run(Stage::Symmetries, Some(&mut cancel));
        assert_eq!(result, Err(Error::Cancelled), "{stage:?}, report {nth}");
        assert!(!a.has_run(stage), "{stage:?}: nothing of the stage is kept");
        a.run(Stage::Symmetries, None).unwrap();
        assert_eq!(
            a.matches(),
            reference.matches(),
            "{stage:?}: matching re-run"
        );
        assert_eq!(
            a.symmetry_report().unwrap().symmetries,
            expected,
            "{stage:?}: dense re-run"
        );
    }
}

/// The automatic ε of a point cloud (chosen in `gisd_analysis_new`, which cannot be
/// cancelled) indexes at most 2¹⁸ points: above that, a seeded random subsample, whose
/// density spacing scaled by √(m/n) agrees with the whole cloud's (the measure up to 2¹⁸
/// points: r₈·√(π/8) over 20 000 evenly strided points, computed here with an index over
/// every point).
#[test]
fn automatic_scale_of_a_large_cloud_comes_from_a_subsample_that_agrees() {
    use gisd::spatial::PointIndex;
    use gisd::surface::{auto_scale, SamplingOptions, SurfaceInput};
    use nalgebra::{Point3, Vector3};
    use rand::{RngExt, SeedableRng};
    // Uniform random points on the unit sphere: the subsample is a random cloud like the
    // whole, so both measure the same statistic.
    let n = 600_000;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let points: Vec<Point3<f64>> = (0..n)
        .map(|_| loop {
            let v = Vector3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            );
            let r = v.norm();
            if (0.1..=1.0).contains(&r) {
                break Point3::from(v / r);
            }
        })
        .collect();
    let index = PointIndex::new(&points);
    let mut spacings: Vec<f64> = points
        .iter()
        .step_by(n / 20_000)
        .map(|p| index.nearest_k(p, 9)[8].distance * (std::f64::consts::PI / 8.0).sqrt())
        .collect();
    let mid = spacings.len() / 2;
    let whole = *spacings.select_nth_unstable_by(mid, f64::total_cmp).1;
    // The density spacing alone, without the sample budget.
    let opts = SamplingOptions {
        auto_max_samples: 0,
        ..SamplingOptions::default()
    };
    let input = SurfaceInput::from_points(points, None).unwrap();
    let measured = auto_scale(&input, &opts) / opts.auto_scale_factor;
    // Both are medians over 20 000 points of r₈, whose relative spread is about 1/(2√8):
    // each median is within 0.2 % (one standard error) of its expectation, and the
    // subsample's r₈ spans 1.5 times the distance on a sphere whose radius is 100 times
    // larger (curvature: well below 0.1 %); 1.5 % leaves room for the odd outlier.
    assert!(
        (measured / whole - 1.0).abs() < 0.015,
        "subsample {measured} vs whole cloud {whole}"
    );
    // Not the whole cloud's value by chance: the subsample is a different point set.
    assert_ne!(measured, whole);
}
