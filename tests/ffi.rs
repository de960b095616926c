//! The C ABI called the way a C host calls it: every entry point with bad arguments (each
//! gives its documented status and a message), the panic boundary, the thread-local last
//! error, parameter versioning, progress and cancellation, and an end-to-end run on an
//! icosphere.

#[path = "common/surface_shapes.rs"]
mod surface_shapes;

use std::ffi::{c_int, c_void, CStr};
use std::ptr::{null, null_mut};

use gisd::ffi::analysis::*;
use gisd::ffi::curvature::gisd_curvature;
use gisd::ffi::features::*;
use gisd::ffi::gisd_version;
use gisd::ffi::params::*;
use gisd::ffi::status::*;
use gisd::ffi::surface::*;

fn last_error() -> String {
    // SAFETY: gisd returns a valid NUL-terminated string, read before the next gisd call.
    unsafe { CStr::from_ptr(gisd_last_error_message()) }
        .to_str()
        .expect("messages are UTF-8")
        .to_owned()
}

/// Checks `status` and that the message is empty exactly on success and, on failure,
/// mentions `needle`.
#[track_caller]
fn check(status: gisd_status, expected: gisd_status, needle: &str) {
    let message = last_error();
    assert_eq!(status, expected, "message: {message}");
    if expected == gisd_status::Ok {
        assert_eq!(message, "");
    } else {
        assert!(
            message.contains(needle),
            "message {message:?} should mention {needle:?}"
        );
    }
}

/// The shared test icosphere (`levels` subdivisions, radius `r`, counter-clockwise seen
/// from outside) as the flat arrays the C API takes.
fn icosphere(levels: u32, r: f64) -> (Vec<f64>, Vec<u32>) {
    let m = surface_shapes::icosphere(r, levels);
    let xyz = m.positions.iter().flat_map(|p| [p.x, p.y, p.z]).collect();
    (xyz, m.triangles.into_iter().flatten().collect())
}

fn mesh(xyz: &[f64], triangles: &[u32]) -> (gisd_status, *mut gisd_surface) {
    let mut s = null_mut();
    // SAFETY: valid arrays of the stated lengths and a writable out-pointer.
    let status = unsafe {
        gisd_surface_from_mesh(
            xyz.as_ptr(),
            xyz.len() / 3,
            triangles.as_ptr(),
            triangles.len() / 3,
            &mut s,
        )
    };
    (status, s)
}

fn points(xyz: &[f64]) -> (gisd_status, *mut gisd_surface) {
    let mut s = null_mut();
    // SAFETY: a valid array of the stated length and a writable out-pointer.
    let status = unsafe { gisd_surface_from_points(xyz.as_ptr(), null(), xyz.len() / 3, &mut s) };
    (status, s)
}

/// A valid surface for tests of the later entry points.
fn sphere_surface() -> *mut gisd_surface {
    let (xyz, tri) = icosphere(3, 1.0);
    let (status, s) = mesh(&xyz, &tri);
    check(status, gisd_status::Ok, "");
    s
}

fn new_analysis(
    s: *const gisd_surface,
    params: *const gisd_params,
) -> (gisd_status, *mut gisd_analysis) {
    let mut a = null_mut();
    // SAFETY: a live surface (or a deliberately bad one where tested), params NULL or valid.
    let status = unsafe { gisd_analysis_new(s, params, &mut a) };
    (status, a)
}

fn run(a: *mut gisd_analysis, until: gisd_stage) -> gisd_status {
    // SAFETY: a live analysis, no callback.
    unsafe { gisd_analysis_run(a, until as c_int, None, null_mut()) }
}

fn defaults(preset: gisd_preset) -> gisd_params {
    let mut p = std::mem::MaybeUninit::<gisd_params>::uninit();
    // SAFETY: a writable gisd_params; gisd_params_default writes every field.
    unsafe {
        check(
            gisd_params_default(preset as c_int, p.as_mut_ptr()),
            gisd_status::Ok,
            "",
        );
        p.assume_init()
    }
}

#[test]
fn version_and_status_names() {
    let name = |s: c_int| {
        // SAFETY: gisd_status_name returns a static NUL-terminated string.
        unsafe { CStr::from_ptr(gisd_status_name(s)) }
            .to_str()
            .unwrap()
    };
    // SAFETY: gisd_version returns a static NUL-terminated string.
    let version = unsafe { CStr::from_ptr(gisd_version()) };
    assert_eq!(version.to_str().unwrap(), env!("CARGO_PKG_VERSION"));
    assert_eq!(name(gisd_status::Ok as c_int), "GISD_STATUS_OK");
    assert_eq!(
        name(gisd_status::InvalidGeometry as c_int),
        "GISD_STATUS_INVALID_GEOMETRY"
    );
    assert_eq!(
        name(gisd_status::NotReady as c_int),
        "GISD_STATUS_NOT_READY"
    );
    assert_eq!(name(7), "GISD_STATUS_UNKNOWN");
    assert_eq!(name(-1), "GISD_STATUS_UNKNOWN");
}

#[test]
fn panics_become_internal_errors() {
    check(
        gisd_selftest_panic(),
        gisd_status::Internal,
        "deliberate panic",
    );
    assert!(last_error().starts_with("gisd_selftest_panic: internal error"));
    // The library keeps working after a caught panic.
    let mut p = std::mem::MaybeUninit::<gisd_params>::uninit();
    // SAFETY: a writable gisd_params.
    let status = unsafe { gisd_params_default(0, p.as_mut_ptr()) };
    check(status, gisd_status::Ok, "");
}

#[test]
fn last_error_is_thread_local() {
    check(
        gisd_selftest_panic(),
        gisd_status::Internal,
        "deliberate panic",
    );
    let other = std::thread::spawn(last_error).join().unwrap();
    assert_eq!(other, "");
    assert!(
        last_error().contains("deliberate panic"),
        "this thread keeps its message"
    );
}

#[test]
fn surface_from_points_rejects_bad_arguments() {
    let xyz = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
    let mut s = null_mut();
    // SAFETY: each call passes valid memory where it claims to, NULL where tested.
    unsafe {
        check(
            gisd_surface_from_points(null(), null(), 4, &mut s),
            gisd_status::InvalidArgument,
            "`xyz` is NULL",
        );
        check(
            gisd_surface_from_points(xyz.as_ptr(), null(), 4, null_mut()),
            gisd_status::InvalidArgument,
            "`out` is NULL",
        );
        // Misaligned array.
        let odd = xyz.as_ptr().cast::<u8>().add(1).cast::<f64>();
        check(
            gisd_surface_from_points(odd, null(), 1, &mut s),
            gisd_status::InvalidArgument,
            "misaligned",
        );
        // Counts beyond the u32 indices are refused before anything is read.
        let huge = u32::MAX as usize + 1;
        check(
            gisd_surface_from_points(xyz.as_ptr(), null(), huge, &mut s),
            gisd_status::InvalidArgument,
            "n_points",
        );
        check(
            gisd_surface_from_points(xyz.as_ptr(), null(), usize::MAX / 2, &mut s),
            gisd_status::InvalidArgument,
            "n_points",
        );
    }
    assert!(s.is_null(), "out is NULL after a failure");
}

#[test]
fn surface_from_points_rejects_bad_geometry() {
    let tetra = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
    let (status, s) = points(&tetra);
    check(status, gisd_status::Ok, "");
    // SAFETY: a live surface, freed once.
    unsafe {
        assert_eq!(gisd_surface_vertex_count(s), 4);
        assert_eq!(gisd_surface_triangle_count(s), 0);
        gisd_surface_free(s);
    }
    check(points(&[]).0, gisd_status::InvalidGeometry, "");
    check(points(&tetra[..9]).0, gisd_status::InvalidGeometry, "");
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let mut xyz = tetra;
        xyz[4] = bad;
        check(points(&xyz).0, gisd_status::InvalidGeometry, "");
    }
    let coincident = [0.5; 3 * 8];
    check(points(&coincident).0, gisd_status::InvalidGeometry, "");
    let collinear: Vec<f64> = (0..8)
        .flat_map(|i| [i as f64, 2.0 * i as f64, -(i as f64)])
        .collect();
    check(points(&collinear).0, gisd_status::InvalidGeometry, "");
    // Given normals: zero or non-finite ones are invalid geometry.
    let mut s = null_mut();
    for bad in [0.0, f64::NAN] {
        let normals = [0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0, bad, bad, bad];
        // SAFETY: valid arrays of 4 points.
        let status =
            unsafe { gisd_surface_from_points(tetra.as_ptr(), normals.as_ptr(), 4, &mut s) };
        check(status, gisd_status::InvalidGeometry, "");
    }
}

#[test]
fn surface_from_mesh_rejects_bad_input() {
    let (xyz, tri) = icosphere(1, 1.0);
    let n = xyz.len() / 3;
    let mut s = null_mut();
    // SAFETY: each call passes valid memory where it claims to, NULL where tested.
    unsafe {
        check(
            gisd_surface_from_mesh(null(), n, tri.as_ptr(), tri.len() / 3, &mut s),
            gisd_status::InvalidArgument,
            "`xyz` is NULL",
        );
        check(
            gisd_surface_from_mesh(xyz.as_ptr(), n, null(), tri.len() / 3, &mut s),
            gisd_status::InvalidArgument,
            "`triangles` is NULL",
        );
        check(
            gisd_surface_from_mesh(xyz.as_ptr(), n, tri.as_ptr(), tri.len() / 3, null_mut()),
            gisd_status::InvalidArgument,
            "`out` is NULL",
        );
        // n_triangles * 3 overflows: refused before anything is read.
        check(
            gisd_surface_from_mesh(xyz.as_ptr(), n, tri.as_ptr(), usize::MAX / 2, &mut s),
            gisd_status::InvalidArgument,
            "overflows",
        );
        check(
            gisd_surface_from_mesh(xyz.as_ptr(), u32::MAX as usize + 1, tri.as_ptr(), 1, &mut s),
            gisd_status::InvalidArgument,
            "n_vertices",
        );
        // No triangles at all.
        check(
            gisd_surface_from_mesh(xyz.as_ptr(), n, tri.as_ptr(), 0, &mut s),
            gisd_status::InvalidGeometry,
            "",
        );
    }
    assert!(s.is_null());
    let mut out_of_range = tri.clone();
    out_of_range[7] = n as u32;
    check(
        mesh(&xyz, &out_of_range).0,
        gisd_status::InvalidGeometry,
        "",
    );
    let mut nan = xyz.clone();
    nan[5] = f64::NAN;
    check(mesh(&nan, &tri).0, gisd_status::InvalidGeometry, "");
    // Zero area: every triangle degenerate (one repeated vertex).
    let degenerate: Vec<u32> = tri.chunks(3).flat_map(|t| [t[0], t[1], t[0]]).collect();
    check(mesh(&xyz, &degenerate).0, gisd_status::InvalidGeometry, "");
    // Zero area: a flat strip of collinear vertices.
    let line: Vec<f64> = (0..6).flat_map(|i| [i as f64, 0.0, 0.0]).collect();
    check(
        mesh(&line, &[0, 1, 2, 2, 3, 4, 3, 4, 5]).0,
        gisd_status::InvalidGeometry,
        "",
    );
}

#[test]
fn null_and_foreign_handles() {
    // SAFETY: NULL is accepted everywhere; the foreign handle is a live object of the
    // other handle type, whose tag is at the same offset.
    unsafe {
        gisd_surface_free(null_mut());
        gisd_analysis_free(null_mut());
        assert_eq!(gisd_surface_vertex_count(null()), 0);
        assert_eq!(gisd_surface_triangle_count(null()), 0);
        assert_eq!(gisd_analysis_sample_count(null()), 0);
        assert_eq!(gisd_analysis_scale(null()), 0.0);
        check(
            run(null_mut(), gisd_stage::Samples),
            gisd_status::InvalidArgument,
            "`analysis` is NULL",
        );
        check(
            new_analysis(null(), null()).0,
            gisd_status::InvalidArgument,
            "`surface` is NULL",
        );

        let s = sphere_surface();
        check(
            gisd_analysis_new(s, null(), null_mut()),
            gisd_status::InvalidArgument,
            "`out` is NULL",
        );
        let foreign = s.cast::<gisd_analysis>();
        check(
            run(foreign, gisd_stage::Samples),
            gisd_status::InvalidArgument,
            "not a live gisd_analysis",
        );
        assert_eq!(gisd_analysis_sample_count(foreign), 0);
        assert!(last_error().contains("not a live gisd_analysis"));
        gisd_analysis_free(foreign);
        assert!(
            last_error().contains("not a live gisd_analysis"),
            "nothing freed"
        );
        assert_eq!(gisd_surface_vertex_count(s), 642, "the surface survives");
        gisd_surface_free(s);
    }
}

#[test]
fn params_defaults_and_versioning() {
    let p = defaults(gisd_preset::Isometric);
    assert_eq!(p.struct_size, size_of::<gisd_params>());
    assert_eq!(p.preset, gisd_preset::Isometric as c_int);
    assert_eq!(p.scale, 0.0, "automatic scale by default");
    // Each C field carries its Rust option's default (catches swapped fields).
    let rust = gisd::Params::preset(gisd::Preset::Isometric);
    let (sampling, curvature) = (&rust.sampling, &rust.curvature);
    assert_eq!(
        (
            p.sample_spacing,
            p.min_spacing,
            p.topology_max_edge,
            p.auto_scale_factor
        ),
        (
            sampling.mesh_spacing,
            sampling.min_spacing,
            sampling.topology_max_edge,
            sampling.auto_scale_factor
        )
    );
    assert_eq!(
        (
            p.topology_k as usize,
            p.normal_k as usize,
            p.min_neighbours as usize
        ),
        (
            sampling.topology_k,
            sampling.normal_k,
            curvature.min_neighbours
        )
    );
    assert_eq!(
        (p.mls_support, p.gaussian_window, p.crease_angle_degrees),
        (
            curvature.support,
            curvature.gaussian_window,
            sampling.crease_angle_degrees
        )
    );
    let mut out = p;
    // SAFETY: writable params; NULL where tested.
    unsafe {
        check(
            gisd_params_default(3, &mut out),
            gisd_status::InvalidArgument,
            "unknown gisd_preset 3",
        );
        check(
            gisd_params_default(0, null_mut()),
            gisd_status::InvalidArgument,
            "`out` is NULL",
        );
    }

    let s = sphere_surface();
    let accepts = |p: &gisd_params, expected: gisd_status, needle: &str| {
        let (status, a) = new_analysis(s, p);
        check(status, expected, needle);
        // SAFETY: a live analysis or NULL.
        unsafe { gisd_analysis_free(a) };
    };
    // An older caller's struct: only the fields up to `threads`, the rest unknown to it
    // (filled with garbage here: gisd must not read them).
    let mut old = defaults(gisd_preset::Generalized);
    old.struct_size = std::mem::offset_of!(gisd_params, sample_spacing);
    old.sample_spacing = -1.0;
    old.mls_support = f64::NAN;
    accepts(&old, gisd_status::Ok, "");
    // The same fields inside the declared size are read and validated.
    old.struct_size = size_of::<gisd_params>();
    accepts(&old, gisd_status::InvalidArgument, "");
    for size in [0, 1, 8, 13, size_of::<gisd_params>() + 8, usize::MAX] {
        let mut p = defaults(gisd_preset::Generalized);
        p.struct_size = size;
        accepts(&p, gisd_status::InvalidArgument, "struct_size");
    }
    // Every field reaches its option: an invalid value in each is rejected by name.
    type Spoil = fn(&mut gisd_params);
    let fields: [(Spoil, &str); 43] = [
        (|p| p.threads = 5000, "threads"),
        (|p| p.sample_spacing = 0.0, "mesh_spacing"),
        (|p| p.min_spacing = -1.0, "min_spacing"),
        (|p| p.topology_k = 0, "topology_k"),
        (|p| p.topology_max_edge = f64::NAN, "topology_max_edge"),
        (|p| p.normal_k = 1, "normal_k"),
        (|p| p.auto_scale_factor = f64::INFINITY, "auto_scale_factor"),
        (|p| p.crease_angle_degrees = 90.0, "crease_angle_degrees"),
        (|p| p.mls_support = 0.0, "support"),
        (|p| p.gaussian_window = -1.0, "gaussian_window"),
        (|p| p.min_neighbours = 3, "min_neighbours"),
        (|p| p.crease_threshold = 0.0, "crease_threshold"),
        (|p| p.shrink_radius = f64::NAN, "shrink_radius"),
        (|p| p.shrink_iterations = 101, "shrink_iterations"),
        (|p| p.sphere_radius = -1.0, "sphere_radius"),
        (|p| p.max_samples = 3, "max_samples"),
        (|p| p.crossing_merge = 0.0, "crossing_merge"),
        (|p| p.gap_extension = -1.0, "gap_extension"),
        (|p| p.min_spur_length = f64::INFINITY, "min_spur_length"),
        (|p| p.tangent_length = 0.0, "tangent_length"),
        (|p| p.curve_window = 2e3, "curve_window"),
        (|p| p.gaussian_threshold = 0.0, "gaussian_threshold"),
        (|p| p.peak_separation = -3.0, "peak_separation"),
        (|p| p.peak_neighbours = 0, "peak_neighbours"),
        (|p| p.feature_scales[0] = 0.0, "scales"),
        (|p| p.feature_scale_count = 5, "feature_scale_count"),
        (|p| p.crease_seed_factor = 0.5, "crease_seed_factor"),
        (|p| p.geodesic_product = 2, "geodesic_product"),
        (|p| p.min_relative_instance_size = 1.5, "min_relative_size"),
        (|p| p.relief_curvature = -1.0, "relief_curvature"),
        (|p| p.outlier_threshold = -1.0, "outlier_threshold"),
        (
            |p| p.outlier_min_distance = f64::NAN,
            "outlier_min_distance",
        ),
        (|p| p.outlier_radius = 0.0, "outlier_radius"),
        (|p| p.smoothing_noise_level = 1e3, "smoothing_noise_level"),
        (|p| p.smoothing_window = -1.0, "smoothing_window"),
        (|p| p.clean_meshes = 3, "clean_meshes"),
        (|p| p.bridge_distance = -1.0, "bridge_distance"),
        (|p| p.mesh_vertex_samples = 2, "mesh_vertex_samples"),
        (|p| p.sigma_dispersion = 0.0, "sigma_dispersion"),
        (|p| p.feature_max_relative_noise = 0.0, "max_relative_noise"),
        (|p| p.feature_max_noise_scale = 0.5, "max_noise_scale"),
        (|p| p.auto_max_samples = 2, "auto_max_samples"),
        (|p| p.min_feature_agreement = 1.5, "min_feature_agreement"),
    ];
    for (spoil, name) in fields {
        let mut p = defaults(gisd_preset::Generalized);
        spoil(&mut p);
        accepts(&p, gisd_status::InvalidArgument, name);
    }
    let mut p = defaults(gisd_preset::Generalized);
    p.preset = 42;
    accepts(&p, gisd_status::InvalidArgument, "unknown gisd_preset 42");
    for scale in [-1.0, f64::NAN, f64::INFINITY] {
        let mut p = defaults(gisd_preset::Generalized);
        p.scale = scale;
        accepts(&p, gisd_status::InvalidArgument, "scale");
    }
    // SAFETY: a live surface, freed once.
    unsafe { gisd_surface_free(s) };
}

#[test]
fn results_before_their_stage_are_not_ready() {
    let s = sphere_surface();
    let (status, a) = new_analysis(s, null());
    check(status, gisd_status::Ok, "");
    // SAFETY: the surface may be freed before the analysis (documented).
    unsafe { gisd_surface_free(s) };
    let mut xyz = null();
    let mut normals = null();
    let mut map = null();
    let mut curv: *const gisd_curvature = null();
    let mut count = 99;
    let mut ms = -1.0;
    // SAFETY: a live analysis and writable outputs (NULL where tested).
    unsafe {
        assert!(gisd_analysis_scale(a) > 0.0);
        assert_eq!(gisd_analysis_sample_count(a), 0);
        check(
            gisd_analysis_samples(a, &mut xyz, &mut normals, &mut count),
            gisd_status::NotReady,
            "sampling",
        );
        assert!(
            xyz.is_null() && normals.is_null() && count == 0,
            "outputs cleared"
        );
        check(
            gisd_analysis_vertex_to_sample(a, &mut map, &mut count),
            gisd_status::NotReady,
            "sampling",
        );
        check(
            gisd_analysis_vertex_curvature(a, &mut curv, &mut count),
            gisd_status::NotReady,
            "curvature",
        );
        check(
            gisd_analysis_sample_curvature(a, &mut curv, &mut count),
            gisd_status::NotReady,
            "curvature",
        );
        let mut vertices: *const gisd_feature_vertex = null();
        let mut edges: *const gisd_feature_edge = null();
        check(
            gisd_analysis_feature_vertices(a, &mut vertices, &mut count),
            gisd_status::NotReady,
            "features",
        );
        check(
            gisd_analysis_feature_edges(a, &mut edges, &mut count),
            gisd_status::NotReady,
            "features",
        );
        check(
            gisd_analysis_feature_polylines(a, &mut xyz, &mut count),
            gisd_status::NotReady,
            "features",
        );
        assert!(vertices.is_null() && edges.is_null() && count == 0);
        check(
            gisd_analysis_feature_polylines(a, &mut xyz, null_mut()),
            gisd_status::InvalidArgument,
            "`point_count` is NULL",
        );
        check(
            gisd_analysis_stage_time(a, 0, &mut ms),
            gisd_status::NotReady,
            "sampling",
        );
        assert_eq!(ms, 0.0);
        check(
            gisd_analysis_stage_time(a, 9, &mut ms),
            gisd_status::InvalidArgument,
            "unknown gisd_stage 9",
        );
        check(
            gisd_analysis_samples(a, null_mut(), &mut normals, &mut count),
            gisd_status::InvalidArgument,
            "`xyz` is NULL",
        );
        check(
            gisd_analysis_samples(a, &mut xyz, &mut normals, null_mut()),
            gisd_status::InvalidArgument,
            "`count` is NULL",
        );
        check(
            gisd_analysis_vertex_curvature(null(), &mut curv, &mut count),
            gisd_status::InvalidArgument,
            "`analysis` is NULL",
        );
        check(
            gisd_analysis_stage_time(a, 0, null_mut()),
            gisd_status::InvalidArgument,
            "`milliseconds` is NULL",
        );

        check(
            gisd_analysis_run(a, 17, None, null_mut()),
            gisd_status::InvalidArgument,
            "unknown gisd_stage 17",
        );
        assert_eq!(gisd_analysis_sample_count(a), 0);
        gisd_analysis_free(a);
    }
}

/// Records every progress report; cancels at the first report of `cancel_at` when set.
struct Recorder {
    reports: Vec<(gisd_stage, f64)>,
    cancel_at: Option<gisd_stage>,
}

unsafe extern "C" fn record(stage: gisd_stage, fraction: f64, user_data: *mut c_void) -> c_int {
    // SAFETY: `user_data` is the `Recorder` passed to `gisd_analysis_run` by the test.
    let r = unsafe { &mut *user_data.cast::<Recorder>() };
    r.reports.push((stage, fraction));
    c_int::from(r.cancel_at == Some(stage))
}

fn run_recorded(
    a: *mut gisd_analysis,
    until: gisd_stage,
    cancel_at: Option<gisd_stage>,
) -> (gisd_status, Recorder) {
    let mut r = Recorder {
        reports: Vec::new(),
        cancel_at,
    };
    // SAFETY: a live analysis; `record` receives the recorder, alive during the call.
    let status = unsafe { gisd_analysis_run(a, until as c_int, Some(record), (&raw mut r).cast()) };
    (status, r)
}

#[test]
fn progress_is_monotone_and_cancellation_is_clean() {
    let s = sphere_surface();
    let (status, a) = new_analysis(s, null());
    check(status, gisd_status::Ok, "");

    let (status, r) = run_recorded(a, gisd_stage::Curvature, Some(gisd_stage::Curvature));
    check(status, gisd_status::Cancelled, "cancelled");
    assert_eq!(r.reports.last().map(|r| r.0), Some(gisd_stage::Curvature));
    // SAFETY: live analysis and writable outputs.
    unsafe {
        assert!(
            gisd_analysis_sample_count(a) > 0,
            "the completed stage is kept"
        );
        let mut curv = null();
        let mut count = 0;
        check(
            gisd_analysis_vertex_curvature(a, &mut curv, &mut count),
            gisd_status::NotReady,
            "curvature",
        );
    }

    // Run again to the end: only the cancelled stage runs, monotone, ending at 1.0.
    let (status, r) = run_recorded(a, gisd_stage::Curvature, None);
    check(status, gisd_status::Ok, "");
    assert!(
        r.reports
            .iter()
            .all(|&(stage, _)| stage == gisd_stage::Curvature),
        "sampling is reused"
    );
    let fractions: Vec<f64> = r.reports.iter().map(|r| r.1).collect();
    assert!(
        fractions.iter().all(|f| (0.0..=1.0).contains(f)),
        "{fractions:?}"
    );
    assert!(fractions.windows(2).all(|w| w[0] <= w[1]), "{fractions:?}");
    assert_eq!(fractions.last(), Some(&1.0));

    // A fresh analysis reports both stages, each monotone and ending at 1.0.
    let (status, b) = new_analysis(s, null());
    check(status, gisd_status::Ok, "");
    let (status, r) = run_recorded(b, gisd_stage::Curvature, None);
    check(status, gisd_status::Ok, "");
    for stage in [gisd_stage::Samples, gisd_stage::Curvature] {
        let f: Vec<f64> = r
            .reports
            .iter()
            .filter(|r| r.0 == stage)
            .map(|r| r.1)
            .collect();
        assert!(
            !f.is_empty() && f.windows(2).all(|w| w[0] <= w[1]),
            "{stage:?}: {f:?}"
        );
        assert_eq!(f.last(), Some(&1.0), "{stage:?}");
    }
    // SAFETY: live handles, each freed once.
    unsafe {
        gisd_analysis_free(a);
        gisd_analysis_free(b);
        gisd_surface_free(s);
    }
}

#[test]
fn icosphere_end_to_end() {
    let (xyz, tri) = icosphere(5, 1.0);
    let n_vertices = xyz.len() / 3;
    let (status, s) = mesh(&xyz, &tri);
    check(status, gisd_status::Ok, "");
    let mut params = defaults(gisd_preset::Generalized);
    params.seed = 7;
    let (status, a) = new_analysis(s, &params);
    check(status, gisd_status::Ok, "");
    // SAFETY: the analysis keeps the surface's data.
    unsafe { gisd_surface_free(s) };
    check(run(a, gisd_stage::Samples), gisd_status::Ok, "");

    // SAFETY: a live analysis; the arrays gisd returns hold `count` records and stay valid
    // until the analysis is freed.
    unsafe {
        let n = gisd_analysis_sample_count(a);
        assert!(n > 0);
        let (mut p, mut nrm, mut count) = (null(), null(), 0);
        check(
            gisd_analysis_samples(a, &mut p, &mut nrm, &mut count),
            gisd_status::Ok,
            "",
        );
        assert_eq!(count, n);
        let p = std::slice::from_raw_parts(p, 3 * n);
        let nrm = std::slice::from_raw_parts(nrm, 3 * n);
        for (q, m) in p.chunks(3).zip(nrm.chunks(3)) {
            let r = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2]).sqrt();
            // Samples lie on the Phong triangles: the flat faces' sagitta (level-5
            // icosphere, edge ≈ 0.038: < 3e-4) is cancelled to second order, leaving a
            // residual ≈ 20× smaller (tests/surface.rs measures it); 1e-4 leaves margin.
            assert!((r - 1.0).abs() < 1e-4, "sample radius {r}");
            // Outward unit normal: face normals of such a fine mesh are within ~4° of radial.
            let dot = (q[0] * m[0] + q[1] * m[1] + q[2] * m[2]) / r;
            assert!(dot > 0.99, "normal·radial = {dot}");
        }

        let (mut map, mut count) = (null(), 0);
        check(
            gisd_analysis_vertex_to_sample(a, &mut map, &mut count),
            gisd_status::Ok,
            "",
        );
        assert_eq!(count, n_vertices);
        let map = std::slice::from_raw_parts(map, count);
        // Every vertex maps to its nearest sample (brute force).
        for (v, &m) in map.iter().enumerate() {
            assert!((m as usize) < n);
            let d2 = |i: usize| {
                (0..3)
                    .map(|k| (p[3 * i + k] - xyz[3 * v + k]).powi(2))
                    .sum::<f64>()
            };
            let best = (0..n).map(d2).fold(f64::INFINITY, f64::min);
            assert!(d2(m as usize) <= best + 1e-12, "vertex {v}");
        }

        let mut ms = -1.0;
        check(gisd_analysis_stage_time(a, 0, &mut ms), gisd_status::Ok, "");
        assert!(ms >= 0.0);

        check(run(a, gisd_stage::Curvature), gisd_status::Ok, "");
        let (mut curv, mut count) = (null(), 0);
        check(
            gisd_analysis_vertex_curvature(a, &mut curv, &mut count),
            gisd_status::Ok,
            "",
        );
        assert_eq!(count, n_vertices);
        let vertex = std::slice::from_raw_parts(curv, count);
        // The cached array is handed out again, unchanged.
        let mut again = null();
        check(
            gisd_analysis_vertex_curvature(a, &mut again, &mut count),
            gisd_status::Ok,
            "",
        );
        assert_eq!(again, curv);
        let mean =
            |f: &dyn Fn(&gisd_curvature) -> f64| vertex.iter().map(f).sum::<f64>() / count as f64;
        let (k1, k2) = (mean(&|c| c.k1), mean(&|c| c.k2));
        let (h, k) = (mean(&|c| (c.k1 + c.k2) / 2.0), mean(&|c| c.gaussian));
        // Unit sphere: k1 = k2 = 1, K = 1. A quadratic fit over a window of size ε is biased
        // by about (ε/R)² (ε ≈ 0.076 here: ~0.5% measured on the mean curvature); sorting by
        // magnitude pushes the sampling noise into k1 > k2, so each mean gets 1.5%.
        assert!((h - 1.0).abs() < 0.01, "mean (k1 + k2) / 2 = {h}");
        assert!(
            (k1 - 1.0).abs() < 0.015 && (k2 - 1.0).abs() < 0.015,
            "means {k1}, {k2}"
        );
        assert!((k - 1.0).abs() < 0.02, "mean K = {k}");
        for (v, c) in vertex.iter().enumerate() {
            // Per vertex the Poisson sampling adds noise (at most ~3% measured): 6%.
            assert!(
                (c.k1 - 1.0).abs() < 0.06 && (c.k2 - 1.0).abs() < 0.06,
                "vertex {v}: {c:?}"
            );
            assert!(c.k1.abs() >= c.k2.abs());
            let radial = &xyz[3 * v..3 * v + 3];
            let dot: f64 = (0..3).map(|k| c.normal[k] * radial[k]).sum();
            assert!(dot > 0.99, "vertex {v}: normal·radial = {dot}");
        }

        let (mut curv, mut count) = (null(), 0);
        check(
            gisd_analysis_sample_curvature(a, &mut curv, &mut count),
            gisd_status::Ok,
            "",
        );
        assert_eq!(count, n);
        gisd_analysis_free(a);
    }
}

#[test]
fn one_analysis_is_readable_from_many_threads() {
    let s = sphere_surface();
    let (status, a) = new_analysis(s, null());
    check(status, gisd_status::Ok, "");
    check(run(a, gisd_stage::Curvature), gisd_status::Ok, "");
    /// A handle shared for reading, which the header documents as safe.
    #[derive(Clone, Copy)]
    struct Shared(*const gisd_analysis);
    // SAFETY: concurrent reads of one analysis are documented as safe.
    unsafe impl Send for Shared {}
    let shared = Shared(a);
    let readers: Vec<_> = (0..4)
        .map(|_| {
            std::thread::spawn(move || {
                let shared = shared;
                let (mut curv, mut count) = (null(), 0);
                // SAFETY: a live analysis, only read while the threads run.
                let status =
                    unsafe { gisd_analysis_sample_curvature(shared.0, &mut curv, &mut count) };
                check(status, gisd_status::Ok, "");
                curv as usize
            })
        })
        .collect();
    let first_reads: Vec<usize> = readers.into_iter().map(|t| t.join().unwrap()).collect();
    assert!(
        first_reads.windows(2).all(|w| w[0] == w[1]),
        "one cached array"
    );
    // SAFETY: live handles, freed once, after the readers joined.
    unsafe {
        gisd_analysis_free(a);
        gisd_surface_free(s);
    }
}

/// The samples of an analysis, copied out.
fn copy_samples(a: *const gisd_analysis) -> Vec<f64> {
    let (mut xyz, mut normals, mut count) = (null(), null(), 0);
    // SAFETY: a live analysis; the arrays hold `3 * count` doubles while it lives.
    unsafe {
        check(
            gisd_analysis_samples(a, &mut xyz, &mut normals, &mut count),
            gisd_status::Ok,
            "",
        );
        let mut out = std::slice::from_raw_parts(xyz, 3 * count).to_vec();
        out.extend_from_slice(std::slice::from_raw_parts(normals, 3 * count));
        out
    }
}

#[test]
fn concurrent_analyses_match_a_sequential_one() {
    /// A surface shared by the threads, which only read it (documented as safe).
    #[derive(Clone, Copy)]
    struct Shared(*const gisd_surface);
    // SAFETY: concurrent reads of one surface are documented as safe.
    unsafe impl Send for Shared {}
    let s = sphere_surface();
    let analyse = move |surface: Shared, threads: u32| {
        let mut params = defaults(gisd_preset::Generalized);
        params.threads = threads;
        let (status, a) = new_analysis(surface.0, &params);
        check(status, gisd_status::Ok, "");
        check(run(a, gisd_stage::Samples), gisd_status::Ok, "");
        let samples = copy_samples(a);
        // SAFETY: a live analysis, freed once.
        unsafe { gisd_analysis_free(a) };
        samples
    };
    let sequential = analyse(Shared(s), 1);
    let shared = Shared(s);
    let workers: Vec<_> = [1, 2, 0, 2]
        .into_iter()
        .map(|threads| std::thread::spawn(move || analyse(shared, threads)))
        .collect();
    for w in workers {
        // Bit-identical: same seed, any thread count, any concurrency.
        assert!(w.join().unwrap() == sequential);
    }
    // SAFETY: a live surface, freed once after the workers joined.
    unsafe { gisd_surface_free(s) };
}

#[test]
fn point_cloud_end_to_end() {
    let (xyz, _) = icosphere(5, 1.0);
    // The exact normals of the unit sphere are the positions themselves.
    for normals in [null(), xyz.as_ptr()] {
        let mut s = null_mut();
        // SAFETY: arrays of `xyz.len() / 3` points; a writable out-pointer.
        let status =
            unsafe { gisd_surface_from_points(xyz.as_ptr(), normals, xyz.len() / 3, &mut s) };
        check(status, gisd_status::Ok, "");
        let (status, a) = new_analysis(s, null());
        check(status, gisd_status::Ok, "");
        check(run(a, gisd_stage::Curvature), gisd_status::Ok, "");
        let (mut curv, mut count) = (null(), 0);
        // SAFETY: live handles; the array holds `count` records while the analysis lives.
        unsafe {
            check(
                gisd_analysis_vertex_curvature(a, &mut curv, &mut count),
                gisd_status::Ok,
                "",
            );
            assert_eq!(count, xyz.len() / 3);
            let vertex = std::slice::from_raw_parts(curv, count);
            let h = vertex.iter().map(|c| (c.k1 + c.k2) / 2.0).sum::<f64>() / count as f64;
            // As for the mesh: the (ε/R)² bias of the quadratic fit, with ε ≈ 0.08.
            assert!((h - 1.0).abs() < 0.01, "mean curvature {h}");
            for (v, c) in vertex.iter().enumerate() {
                let dot: f64 = (0..3).map(|k| c.normal[k] * xyz[3 * v + k]).sum();
                assert!(
                    dot > 0.99,
                    "vertex {v}: estimated normals point outward, {dot}"
                );
            }
            gisd_analysis_free(a);
            gisd_surface_free(s);
        }
    }
}

/// A copy of the `n` records at `ptr` (which may be NULL when `n` is 0).
///
/// # Safety
/// `ptr` must point to `n` readable records when `n > 0`.
unsafe fn copy<T: Clone>(ptr: *const T, n: usize) -> Vec<T> {
    if n == 0 {
        return Vec::new();
    }
    // SAFETY: `n` readable records (contract above).
    unsafe { std::slice::from_raw_parts(ptr, n) }.to_vec()
}

/// The feature graph of `a` through the C API: vertices, edges and the shared polyline
/// points (x, y, z), after checking that the three arrays are consistent.
fn feature_graph(
    a: *const gisd_analysis,
) -> (Vec<gisd_feature_vertex>, Vec<gisd_feature_edge>, Vec<f64>) {
    let (mut v, mut nv, mut e, mut ne, mut p, mut np) = (null(), 0, null(), 0, null(), 0);
    // SAFETY: a live analysis that has run the feature stage; the arrays hold the returned
    // counts of records and stay valid until it is freed (copied here before that).
    unsafe {
        check(
            gisd_analysis_feature_vertices(a, &mut v, &mut nv),
            gisd_status::Ok,
            "",
        );
        check(
            gisd_analysis_feature_edges(a, &mut e, &mut ne),
            gisd_status::Ok,
            "",
        );
        check(
            gisd_analysis_feature_polylines(a, &mut p, &mut np),
            gisd_status::Ok,
            "",
        );
        let (v, e, p) = (copy(v, nv), copy(e, ne), copy(p, 3 * np));
        let mut next = 0;
        for edge in &e {
            assert!(edge.from < nv as u32 && edge.to < nv as u32, "{edge:?}");
            assert!(edge.length > 0.0 && edge.curvature.is_finite(), "{edge:?}");
            // The polylines are stored edge after edge, each from `from` to `to`.
            assert_eq!(edge.polyline_offset, next, "contiguous polylines");
            assert!(edge.polyline_count >= 2, "{edge:?}");
            next += edge.polyline_count;
            assert!(next <= np, "polyline range inside the point array");
            for t in [edge.tangent_from, edge.tangent_to] {
                let norm = (t[0] * t[0] + t[1] * t[1] + t[2] * t[2]).sqrt();
                assert!((norm - 1.0).abs() < 1e-9, "unit tangent, got {norm}");
            }
            let first = &p[3 * edge.polyline_offset..3 * edge.polyline_offset + 3];
            assert_eq!(
                first,
                &v[edge.from as usize].position[..],
                "starts at `from`"
            );
        }
        assert_eq!(next, np, "every point belongs to an edge");
        (v, e, p)
    }
}

/// ε of the rounded-box analyses.
const BOX_SCALE: f64 = 0.05;

/// A surface of the rounded box of half-size `half` and rounding `r` and a new analysis of
/// it at ε = [`BOX_SCALE`] with `preset` (not run yet).
fn rounded_box_analysis(
    half: f64,
    r: f64,
    preset: gisd_preset,
) -> (*mut gisd_surface, *mut gisd_analysis) {
    let m = surface_shapes::rounded_box(half, r, 12);
    let xyz: Vec<f64> = m.positions.iter().flat_map(|p| [p.x, p.y, p.z]).collect();
    let tri: Vec<u32> = m.triangles.into_iter().flatten().collect();
    let (status, s) = mesh(&xyz, &tri);
    check(status, gisd_status::Ok, "");
    let mut params = defaults(preset);
    params.scale = BOX_SCALE;
    let (status, a) = new_analysis(s, &params);
    check(status, gisd_status::Ok, "");
    (s, a)
}

#[test]
fn box_and_sphere_features_through_the_c_api() {
    // A rounded box gives one crossing per corner and one edge per box edge.
    let (half, r) = (1.0, 0.06);
    let (s, a) = rounded_box_analysis(half, r, gisd_preset::Generalized);
    check(run(a, gisd_stage::Curvature), gisd_status::Ok, "");
    let mut count = 7;
    let mut v = null();
    // SAFETY: a live analysis and writable outputs.
    unsafe {
        check(
            gisd_analysis_feature_vertices(a, &mut v, &mut count),
            gisd_status::NotReady,
            "features",
        );
    }
    check(run(a, gisd_stage::Features), gisd_status::Ok, "");
    let (vertices, edges, _) = feature_graph(a);
    let crossings = vertices
        .iter()
        .filter(|v| v.kind == gisd_feature_kind::Crossing)
        .count();
    assert_eq!((vertices.len(), crossings, edges.len()), (8, 8, 12));
    // Each ridge runs 2(half − r) along its cylinder and an arc of r·acos(√(2/3)) on each
    // corner sphere; 5% as in tests/features.rs (Dijkstra paths over the shrunk points
    // zig-zag a little, shrinking cuts the corners).
    let expected = 2.0 * (half - r) + 2.0 * r * (2f64 / 3.0).sqrt().acos();
    for e in &edges {
        assert!(
            (e.length / expected - 1.0).abs() < 0.05,
            "length {} vs {expected}",
            e.length
        );
    }
    // SAFETY: a live analysis, freed once.
    unsafe { gisd_analysis_free(a) };

    // The intrinsic preset: Gaussian-curvature peaks; the rounded corners have
    // |K|·ε² = 0.05²/0.06² ≈ 0.7, far above the 0.01 threshold.
    let mut params = defaults(gisd_preset::Intrinsic);
    params.scale = BOX_SCALE;
    let (status, a) = new_analysis(s, &params);
    check(status, gisd_status::Ok, "");
    check(run(a, gisd_stage::Features), gisd_status::Ok, "");
    let (vertices, _, _) = feature_graph(a);
    assert!(vertices
        .iter()
        .all(|v| v.kind == gisd_feature_kind::Peak && v.sign.abs() == 1));
    // Each corner has an elliptic peak within ε of the corner sphere's surface point (the
    // peak is a sample, ≤ ε/2 from any point). Further peaks of both signs appear along
    // the rounded edges, where the Gaussian window (1.15 ε) straddles the cylinder–plane
    // seams of a rounding only 1.2 ε wide; they are not asserted on.
    let corner = half - r + r / 3f64.sqrt();
    for i in 0..8 {
        let c = [0, 1, 2].map(|k| if i >> k & 1 == 1 { corner } else { -corner });
        let near = vertices.iter().any(|v| {
            let d: f64 = (0..3).map(|k| (v.position[k] - c[k]).powi(2)).sum();
            v.sign == 1 && d.sqrt() < params.scale
        });
        assert!(near, "no elliptic peak at the corner {c:?}");
    }
    // SAFETY: live handles, freed once.
    unsafe {
        gisd_analysis_free(a);
        gisd_surface_free(s);
    }

    // A sphere has no crease lines.
    let s = sphere_surface();
    let (status, a) = new_analysis(s, null());
    check(status, gisd_status::Ok, "");
    check(run(a, gisd_stage::Features), gisd_status::Ok, "");
    let (vertices, edges, points) = feature_graph(a);
    assert!(vertices.is_empty() && edges.is_empty() && points.is_empty());
    // SAFETY: live handles, freed once.
    unsafe {
        gisd_analysis_free(a);
        gisd_surface_free(s);
    }
}

#[test]
fn box_matches_through_the_c_api() {
    // The rounded box's feature graph (8 corners, 12 edges, all corners alike) maps onto
    // itself by the cube's symmetries: matching finds self-symmetric instances, and every
    // vertex correspondence preserves the distances between corners.
    let (half, r) = (1.0, 0.06);
    let (s, a) = rounded_box_analysis(half, r, gisd_preset::Isometric);
    check(run(a, gisd_stage::Features), gisd_status::Ok, "");
    let (mut mirrored, mut score) = (7, 7.0);
    // SAFETY: live handles, writable outputs; the arrays are read before the analysis is
    // freed.
    unsafe {
        assert_eq!(gisd_analysis_match_set_count(a), 0);
        check(
            gisd_analysis_match_instance(a, 0, 0, &mut mirrored, &mut score),
            gisd_status::NotReady,
            "matching",
        );
        check(run(a, gisd_stage::Matching), gisd_status::Ok, "");
        let (vertices, _, _) = feature_graph(a);
        let sets = gisd_analysis_match_set_count(a);
        assert!(sets >= 1, "no instance set on the box");
        for set in 0..sets {
            let instances = gisd_analysis_match_instance_count(a, set);
            assert!(instances >= 2, "set {set}: {instances} instances");
            let mut set_score = None;
            for instance in 0..instances {
                check(
                    gisd_analysis_match_instance(a, set, instance, &mut mirrored, &mut score),
                    gisd_status::Ok,
                    "",
                );
                assert!(mirrored <= 1 && score > 0.0);
                assert_eq!(*set_score.get_or_insert(score), score, "one score per set");
                let (mut pairs, mut count) = (null(), 0);
                check(
                    gisd_analysis_match_vertices(a, set, instance, &mut pairs, &mut count),
                    gisd_status::Ok,
                    "",
                );
                let pairs = copy(pairs, 2 * count);
                assert!(count >= 4, "k_min is 4");
                let pos = |v: u32| vertices[v as usize].position;
                let dist = |p: [f64; 3], q: [f64; 3]| {
                    (0..3).map(|k| (p[k] - q[k]).powi(2)).sum::<f64>().sqrt()
                };
                for p in pairs.chunks(2) {
                    assert!(p.iter().all(|&v| (v as usize) < vertices.len()));
                    if instance == 0 {
                        assert_eq!(p[0], p[1], "the start instance maps to itself");
                    }
                    for q in pairs.chunks(2) {
                        // Corners sit within 2ε of the box corners (tests/features.rs), so
                        // distances agree within 4ε; a wrong corner is ≥ 0.5 off.
                        let d = dist(pos(p[0]), pos(q[0])) - dist(pos(p[1]), pos(q[1]));
                        assert!(d.abs() < 4.0 * BOX_SCALE, "set {set}/{instance}: {d}");
                    }
                }
                let (mut edges, mut count) = (null(), 0);
                check(
                    gisd_analysis_match_edges(a, set, instance, &mut edges, &mut count),
                    gisd_status::Ok,
                    "",
                );
                for e in copy(edges, count) {
                    assert!(
                        e.reversed <= 1 && (e.edge as usize) < 12 && (e.start_edge as usize) < 12
                    );
                    if instance == 0 {
                        assert!(e.edge == e.start_edge && e.reversed == 0);
                    }
                }
            }
        }
        // Out of range and NULL arguments.
        assert_eq!(gisd_analysis_match_instance_count(a, sets), 0);
        let (mut pairs, mut count) = (null(), 7);
        check(
            gisd_analysis_match_vertices(a, sets, 0, &mut pairs, &mut count),
            gisd_status::InvalidArgument,
            "out of range",
        );
        assert!(pairs.is_null() && count == 0);
        check(
            gisd_analysis_match_edges(a, 0, 0, null_mut(), &mut count),
            gisd_status::InvalidArgument,
            "`edges` is NULL",
        );
        check(
            gisd_analysis_match_instance(a, 0, 0, null_mut(), &mut score),
            gisd_status::InvalidArgument,
            "`mirrored` is NULL",
        );
        gisd_analysis_free(a);
        gisd_surface_free(s);
    }
}

/// `gisd_params.max_samples`: an input that would need more samples fails with
/// OUT_OF_MEMORY and a message naming the limit, before anything is allocated; a limit
/// above the need changes nothing.
#[test]
fn max_samples_limits_the_sampling() {
    let s = sphere_surface();
    let mut p = defaults(gisd_preset::Generalized);
    p.max_samples = 100;
    let (status, a) = new_analysis(s, &p);
    check(status, gisd_status::Ok, "");
    check(
        run(a, gisd_stage::Samples),
        gisd_status::OutOfMemory,
        "max_samples",
    );
    p.max_samples = 10_000_000;
    let (status, b) = new_analysis(s, &p);
    check(status, gisd_status::Ok, "");
    check(run(b, gisd_stage::Samples), gisd_status::Ok, "");
    // SAFETY: handles made above, each freed once.
    unsafe {
        gisd_analysis_free(a);
        gisd_analysis_free(b);
        gisd_surface_free(s);
    }
}

/// Progress of a transfer: every report, cancelling at the first at or past `cancel_from`.
struct TransferRecorder {
    reports: Vec<(gisd_stage, f64)>,
    cancel_from: f64,
}

unsafe extern "C" fn record_transfer(
    stage: gisd_stage,
    fraction: f64,
    user_data: *mut c_void,
) -> c_int {
    // SAFETY: `user_data` is the `TransferRecorder` passed by the test, alive during the call.
    let r = unsafe { &mut *user_data.cast::<TransferRecorder>() };
    r.reports.push((stage, fraction));
    c_int::from(fraction >= r.cancel_from)
}

#[test]
fn transfer_with_progress_reports_and_cancels_cleanly() {
    // The relief scene at 40 000 vertices: its three leaves are found as one symmetry.
    let scene = gisd::scenes::generate("relief-rigid", &Default::default()).unwrap();
    let xyz: Vec<f64> = scene
        .positions
        .iter()
        .flat_map(|p| [p.x, p.y, p.z])
        .collect();
    let tri: Vec<u32> = scene.triangles.iter().flatten().copied().collect();
    let (status, s) = mesh(&xyz, &tri);
    check(status, gisd_status::Ok, "");
    let (status, a) = new_analysis(s, null());
    check(status, gisd_status::Ok, "");
    check(run(a, gisd_stage::Symmetries), gisd_status::Ok, "");
    // SAFETY: live handles, writable outputs of the stated sizes; every array is read
    // before the analysis is freed.
    unsafe {
        let (set, count) = (0..gisd_analysis_symmetry_count(a))
            .map(|set| (set, gisd_analysis_instance_count(a, set)))
            .find(|&(_, n)| n >= 2)
            .expect("a symmetry with two instances on the relief");
        let instance = |k: usize| {
            let (mut ptr, mut n) = (null(), 0usize);
            check(
                gisd_analysis_instance_vertices(a, set, k, &mut ptr, &mut n),
                gisd_status::Ok,
                "",
            );
            std::slice::from_raw_parts(ptr, n).to_vec()
        };
        let (source, target) = (instance(0), instance(count - 1));
        // Each source vertex carries its own index (distinct values, so the output names
        // the source vertex every target vertex took).
        let values: Vec<f64> = (0..source.len()).map(|i| i as f64).collect();
        let transfer = |cancel_from: f64, out: &mut Vec<f64>| {
            let mut r = TransferRecorder {
                reports: Vec::new(),
                cancel_from,
            };
            let status = gisd_analysis_transfer_with_progress(
                a,
                set,
                0,
                count - 1,
                values.as_ptr(),
                1,
                out.as_mut_ptr(),
                Some(record_transfer),
                (&raw mut r).cast(),
            );
            (status, r.reports)
        };

        // Cancelled half way (after the urshape's inverse and the source's index, before
        // the target vertices): CANCELLED, `out` untouched.
        let sentinel = -7.0;
        let mut out = vec![sentinel; target.len()];
        let (status, reports) = transfer(0.45, &mut out);
        check(status, gisd_status::Cancelled, "cancelled");
        assert!(
            reports.last().is_some_and(|r| r.1 >= 0.45 && r.1 < 1.0),
            "{reports:?}"
        );
        assert!(out.iter().all(|&v| v == sentinel), "out was written");

        // The analysis is still usable: an uncancelled transfer reports
        // GISD_STAGE_SYMMETRIES, monotone from 0 to 1.0, and gives exactly the output of
        // `gisd_analysis_transfer`.
        let (status, reports) = transfer(f64::INFINITY, &mut out);
        check(status, gisd_status::Ok, "");
        assert!(reports.iter().all(|r| r.0 == gisd_stage::Symmetries));
        let fractions: Vec<f64> = reports.iter().map(|r| r.1).collect();
        assert_eq!(fractions.first(), Some(&0.0), "{fractions:?}");
        assert!(fractions.windows(2).all(|w| w[0] <= w[1]), "{fractions:?}");
        assert_eq!(fractions.last(), Some(&1.0), "{fractions:?}");
        let mut plain = vec![sentinel; target.len()];
        check(
            gisd_analysis_transfer(a, set, 0, count - 1, values.as_ptr(), 1, plain.as_mut_ptr()),
            gisd_status::Ok,
            "",
        );
        assert_eq!(
            out.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
            plain.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
        );
        assert!(
            plain.iter().any(|v| !v.is_nan()),
            "some target vertex is assigned"
        );
        // NULL callback: the same transfer.
        let mut silent = vec![sentinel; target.len()];
        check(
            gisd_analysis_transfer_with_progress(
                a,
                set,
                0,
                count - 1,
                values.as_ptr(),
                1,
                silent.as_mut_ptr(),
                None,
                null_mut(),
            ),
            gisd_status::Ok,
            "",
        );
        assert_eq!(
            silent.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
            plain.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
        );
        // Bad arguments are those of `gisd_analysis_transfer`, named by the new function.
        check(
            gisd_analysis_transfer_with_progress(
                null(),
                set,
                0,
                1,
                values.as_ptr(),
                1,
                out.as_mut_ptr(),
                None,
                null_mut(),
            ),
            gisd_status::InvalidArgument,
            "analysis",
        );
        gisd_analysis_free(a);
        gisd_surface_free(s);
    }
}
