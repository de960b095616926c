//! Bad input, end to end (issue 10): one table of hostile surfaces and scales, each run
//! through the C API and through the CLI up to the last implemented stage
//! (`gisd::pipeline::LAST_IMPLEMENTED_STAGE`), and truncated / corrupt mesh files through the
//! readers and the CLI. Every case either fails with its documented status and a message
//! naming the problem, or succeeds with outputs that pass the per-stage sanity checks of
//! [`check_stage`] (finite values, unit normals, indices in range). The README's "Bad input"
//! section is this table.
//!
//! When a later stage is implemented, add its arm to [`check_stage`] and its subcommand to
//! [`cli_command`]: the table then runs through it as well.

#[path = "common/surface_shapes.rs"]
mod surface_shapes;

use std::ffi::{c_int, CStr};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::ptr::{null, null_mut};

use gisd::ffi::analysis::*;
use gisd::ffi::curvature::gisd_curvature;
use gisd::ffi::params::*;
use gisd::ffi::status::*;
use gisd::ffi::surface::*;
use gisd::io::{parse_mesh, MeshFormat};
use gisd::pipeline::LAST_IMPLEMENTED_STAGE;
use gisd::Stage;
use nalgebra::Point3;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A surface as the C API takes it.
#[derive(Clone)]
enum Input {
    Mesh {
        xyz: Vec<f64>,
        triangles: Vec<u32>,
    },
    Points {
        xyz: Vec<f64>,
        normals: Option<Vec<f64>>,
    },
}

/// Where a case is expected to fail.
#[derive(Debug, Clone, Copy, PartialEq)]
enum At {
    /// `gisd_surface_from_mesh` / `gisd_surface_from_points`.
    Surface,
    /// `gisd_analysis_new` (parameters, automatic scale).
    Analysis,
    /// `gisd_analysis_run` of this stage.
    Run(Stage),
}

/// A case's documented outcome.
#[derive(Debug, Clone, Copy)]
enum Expect {
    /// Every stage up to the last implemented one succeeds and passes [`check_stage`].
    Valid,
    /// Fails at `At` with the status, the message containing the text.
    Fails(At, gisd_status, &'static str),
}

struct Case {
    name: &'static str,
    input: Input,
    /// ε in model units (0 = automatic).
    scale: f64,
    expect: Expect,
    /// The CLI's exit code and message when the file form of the input behaves otherwise
    /// (the readers check face indices; a file without faces is a point cloud).
    in_file: Option<(i32, &'static str)>,
}

impl Case {
    fn in_file(self, code: i32, needle: &'static str) -> Case {
        Case {
            in_file: Some((code, needle)),
            ..self
        }
    }
}

fn flat(points: &[Point3<f64>]) -> Vec<f64> {
    points.iter().flat_map(|p| [p.x, p.y, p.z]).collect()
}

/// The level-2 unit icosphere (162 vertices, 320 triangles).
fn sphere_mesh() -> (Vec<f64>, Vec<u32>) {
    let m = surface_shapes::icosphere(1.0, 2);
    (
        flat(&m.positions),
        m.triangles.into_iter().flatten().collect(),
    )
}

fn mesh(xyz: Vec<f64>, triangles: Vec<u32>) -> Input {
    Input::Mesh { xyz, triangles }
}

/// The sphere mesh with its coordinates changed by `f`.
fn sphere_with(f: impl Fn(&mut Vec<f64>)) -> Input {
    let (mut xyz, tri) = sphere_mesh();
    f(&mut xyz);
    mesh(xyz, tri)
}

/// The sphere mesh with its triangles changed by `f` (which may add vertices).
fn sphere_faces(f: impl Fn(&mut Vec<f64>, &mut Vec<u32>)) -> Input {
    let (mut xyz, mut tri) = sphere_mesh();
    f(&mut xyz, &mut tri);
    mesh(xyz, tri)
}

/// Reverses the winding of every `k`-th triangle (the first of each run of `k`).
fn invert_every(triangles: &mut [u32], k: usize) {
    for f in triangles.chunks_mut(3 * k) {
        f.swap(1, 2);
    }
}

/// 600 random points on the unit sphere.
fn sphere_cloud() -> Vec<f64> {
    flat(&surface_shapes::sphere_points(
        600,
        1.0,
        Point3::origin(),
        3,
    ))
}

fn points(xyz: Vec<f64>) -> Input {
    Input::Points { xyz, normals: None }
}

/// The sphere cloud with radial normals changed by `f`.
fn cloud_with_normals(f: impl Fn(&mut Vec<f64>)) -> Input {
    let xyz = sphere_cloud();
    let mut normals = xyz.clone();
    f(&mut normals);
    Input::Points {
        xyz,
        normals: Some(normals),
    }
}

/// `n` copies of one point.
fn coincident(n: usize) -> Vec<f64> {
    (0..n).flat_map(|_| [0.5, -2.0, 3.0]).collect()
}

/// `n` points on one line.
fn collinear(n: usize) -> Vec<f64> {
    (0..n)
        .flat_map(|i| [1.0 + i as f64, 2.0 + 2.0 * i as f64, -0.5 * i as f64])
        .collect()
}

/// The flat grid `[0, 1]²`, 24 × 24 quads.
fn plane_mesh() -> (Vec<f64>, Vec<u32>) {
    let m = surface_shapes::grid(1.0, 24);
    (
        flat(&m.positions),
        m.triangles.into_iter().flatten().collect(),
    )
}

use gisd_status::{InvalidArgument, InvalidGeometry, OutOfMemory};
use Expect::{Fails, Valid};

/// The table (mirrored in the README's "Bad input" section).
fn cases() -> Vec<Case> {
    let case = |name, input, scale, expect| Case {
        name,
        input,
        scale,
        expect,
        in_file: None,
    };
    let (sphere_xyz, sphere_tri) = sphere_mesh();
    let n = (sphere_xyz.len() / 3) as u32;
    vec![
        // --- counts ---
        case(
            "empty mesh",
            mesh(vec![], vec![]),
            0.0,
            Fails(At::Surface, InvalidGeometry, "at least 4 vertices"),
        ),
        case(
            "mesh without triangles",
            mesh(sphere_xyz.clone(), vec![]),
            0.0,
            Fails(At::Surface, InvalidGeometry, "at least one triangle"),
        )
        .in_file(0, ""),
        case(
            "empty point cloud",
            points(vec![]),
            0.0,
            Fails(At::Surface, InvalidGeometry, "at least 4 vertices"),
        ),
        case(
            "3 points",
            points(sphere_cloud()[..9].to_vec()),
            0.0,
            Fails(At::Surface, InvalidGeometry, "at least 4 vertices"),
        ),
        // --- non-finite values ---
        case(
            "NaN coordinate",
            sphere_with(|x| x[40] = f64::NAN),
            0.0,
            Fails(
                At::Surface,
                InvalidGeometry,
                "vertex 13 has a non-finite coordinate",
            ),
        ),
        case(
            "+Inf coordinate",
            sphere_with(|x| x[0] = f64::INFINITY),
            0.0,
            Fails(
                At::Surface,
                InvalidGeometry,
                "vertex 0 has a non-finite coordinate",
            ),
        ),
        case(
            "-Inf point",
            points({
                let mut p = sphere_cloud();
                p[5] = f64::NEG_INFINITY;
                p
            }),
            0.0,
            Fails(
                At::Surface,
                InvalidGeometry,
                "vertex 1 has a non-finite coordinate",
            ),
        ),
        case(
            "NaN normal",
            cloud_with_normals(|n| n[7] = f64::NAN),
            0.0,
            Fails(
                At::Surface,
                InvalidGeometry,
                "normal 2 is zero or not finite",
            ),
        ),
        case(
            "zero normal",
            cloud_with_normals(|n| n[3..6].fill(0.0)),
            0.0,
            Fails(
                At::Surface,
                InvalidGeometry,
                "normal 1 is zero or not finite",
            ),
        ),
        // --- face indices ---
        case(
            "face index = vertex count",
            sphere_faces(|x, t| t[5] = (x.len() / 3) as u32),
            0.0,
            Fails(
                At::Surface,
                InvalidGeometry,
                "triangle 1 has vertex indices",
            ),
        )
        .in_file(
            4,
            "line 166: face 1: vertex index 162 out of range (162 vertices)",
        ),
        case(
            "face index UINT32_MAX",
            sphere_faces(|_, t| t[0] = u32::MAX),
            0.0,
            Fails(
                At::Surface,
                InvalidGeometry,
                "triangle 0 has vertex indices",
            ),
        )
        .in_file(4, "vertex index 4294967295 out of range"),
        // --- degenerate extent ---
        case(
            "all mesh vertices coincident",
            mesh(
                coincident(20),
                (2..20u32).flat_map(|i| [0, i - 1, i]).collect(),
            ),
            0.0,
            Fails(At::Surface, InvalidGeometry, "coincident"),
        ),
        case(
            "all points coincident",
            points(coincident(100)),
            0.0,
            Fails(At::Surface, InvalidGeometry, "coincident"),
        ),
        case(
            "all points collinear",
            points(collinear(100)),
            0.0,
            Fails(At::Surface, InvalidGeometry, "one line"),
        ),
        case(
            "mesh over collinear vertices",
            mesh(
                collinear(20),
                (2..20u32).flat_map(|i| [0, i - 1, i]).collect(),
            ),
            0.0,
            Fails(At::Surface, InvalidGeometry, "one line"),
        ),
        case(
            "every triangle repeats a vertex",
            sphere_faces(|_, t| {
                for f in t.chunks_mut(3) {
                    f[2] = f[1];
                }
            }),
            0.0,
            Fails(At::Surface, InvalidGeometry, "zero total area"),
        ),
        case(
            "unit sphere 1e20 away from the origin",
            sphere_with(|x| x.iter_mut().for_each(|c| *c += 1e20)),
            0.0,
            Fails(At::Surface, InvalidGeometry, "coincident"),
        ),
        // --- valid but unusual geometry ---
        case(
            "coplanar mesh (flat grid, no features)",
            {
                let (x, t) = plane_mesh();
                mesh(x, t)
            },
            0.0,
            Valid,
        ),
        case(
            "coplanar point cloud (no features)",
            points(plane_mesh().0),
            0.0,
            Valid,
        ),
        case(
            "every point given twice",
            points(sphere_cloud().repeat(2)),
            0.0,
            Valid,
        ),
        case(
            "unwelded mesh (3 own vertices per triangle)",
            {
                let xyz = sphere_tri
                    .iter()
                    .flat_map(|&v| sphere_xyz[3 * v as usize..3 * v as usize + 3].to_vec())
                    .collect();
                mesh(xyz, (0..sphere_tri.len() as u32).collect())
            },
            0.0,
            Valid,
        ),
        case(
            "every triangle twice",
            sphere_faces(|_, t| t.extend_from_within(..)),
            0.0,
            Valid,
        ),
        case(
            "all faces inverted",
            sphere_faces(|_, t| invert_every(t, 1)),
            0.0,
            Valid,
        ),
        case(
            "every other face inverted",
            sphere_faces(|_, t| invert_every(t, 2)),
            0.0,
            Valid,
        ),
        case(
            "non-manifold fin on an edge",
            sphere_faces(|x, t| {
                x.extend([0.0, 0.0, 3.0]);
                t.extend([t[0], t[1], n]);
            }),
            0.0,
            Valid,
        ),
        case(
            "isolated vertices far away",
            sphere_faces(|x, _| {
                x.extend([50.0, 0.0, 0.0, 0.0, -50.0, 0.0, 7.0, 7.0, 7.0]);
            }),
            0.0,
            Valid,
        ),
        case(
            "tiny separate component",
            sphere_faces(|x, t| {
                x.extend([5.0, 5.0, 5.0, 5.001, 5.0, 5.0, 5.0, 5.001, 5.0]);
                t.extend([n, n + 1, n + 2]);
            }),
            0.0,
            Valid,
        ),
        case(
            "coordinates ~1e30",
            sphere_with(|x| x.iter_mut().for_each(|c| *c *= 1e30)),
            0.0,
            Valid,
        ),
        case(
            "coordinates ~1e-30",
            sphere_with(|x| x.iter_mut().for_each(|c| *c *= 1e-30)),
            0.0,
            Valid,
        ),
        case(
            "point cloud ~1e30",
            points(sphere_cloud().iter().map(|c| c * 1e30).collect()),
            0.0,
            Valid,
        ),
        case(
            "point cloud ~1e-30",
            points(sphere_cloud().iter().map(|c| c * 1e-30).collect()),
            0.0,
            Valid,
        ),
        // --- the scale ε ---
        case("ε = 0 (automatic)", sphere_with(|_| ()), 0.0, Valid),
        case(
            "ε < 0",
            sphere_with(|_| ()),
            -0.1,
            Fails(At::Analysis, InvalidArgument, "scale"),
        ),
        case(
            "ε = NaN",
            sphere_with(|_| ()),
            f64::NAN,
            Fails(At::Analysis, InvalidArgument, "scale"),
        ),
        case(
            "ε = +Inf",
            sphere_with(|_| ()),
            f64::INFINITY,
            Fails(At::Analysis, InvalidArgument, "scale"),
        ),
        case(
            "ε = 1e6 × the model",
            sphere_with(|_| ()),
            1e6,
            Fails(At::Run(Stage::Samples), InvalidArgument, "too large"),
        ),
        case(
            "ε = 1e-6 × the model (mesh)",
            sphere_with(|_| ()),
            1e-6,
            Fails(At::Run(Stage::Samples), OutOfMemory, "max_samples"),
        ),
        case(
            "ε = 1e-300 (mesh)",
            sphere_with(|_| ()),
            1e-300,
            Fails(At::Run(Stage::Samples), OutOfMemory, "max_samples"),
        ),
        case(
            "ε = 1e-300 (point cloud)",
            points(sphere_cloud()),
            1e-300,
            Fails(At::Run(Stage::Samples), InvalidArgument, "too small"),
        ),
        case(
            "ε far below the point spacing",
            points(sphere_cloud()),
            1e-3,
            Valid,
        ),
        case("ε = the model size", sphere_with(|_| ()), 1.0, Valid),
    ]
}

fn last_error() -> String {
    // SAFETY: gisd returns a valid NUL-terminated string, read before the next gisd call.
    unsafe { CStr::from_ptr(gisd_last_error_message()) }
        .to_string_lossy()
        .into_owned()
}

fn default_params() -> gisd_params {
    let mut p = std::mem::MaybeUninit::<gisd_params>::uninit();
    // SAFETY: gisd_params_default writes every field of a writable struct.
    unsafe {
        assert_eq!(
            gisd_params_default(gisd_preset::Generalized as c_int, p.as_mut_ptr()),
            gisd_status::Ok
        );
        p.assume_init()
    }
}

/// A C array returned by an accessor as a slice (empty for a NULL pointer).
///
/// # Safety
/// `data` must be NULL or point to `len` records that live as long as the analysis.
unsafe fn slice<'a, T>(data: *const T, len: usize) -> &'a [T] {
    if data.is_null() {
        assert_eq!(len, 0);
        &[]
    } else {
        // SAFETY: forwarded contract.
        unsafe { std::slice::from_raw_parts(data, len) }
    }
}

fn finite(values: &[f64]) -> bool {
    values.iter().all(|v| v.is_finite())
}

/// Unit length, to rounding (normals are normalised in double precision).
fn unit(v: &[f64]) -> bool {
    ((v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt() - 1.0).abs() < 1e-9
}

fn curvature_ok(c: &gisd_curvature) -> bool {
    finite(&[c.k1, c.k2, c.crease, c.gaussian])
        && unit(&c.normal)
        && unit(&c.dir1)
        && unit(&c.dir2)
        && c.k1.abs() >= c.k2.abs()
}

/// The results of `stage` pass their sanity checks: finite values, unit normals, indices in
/// range, counts consistent with the input. Panics with `name` otherwise.
fn check_stage(name: &str, a: *const gisd_analysis, stage: Stage, vertices: usize) {
    // SAFETY: `a` is a live analysis that has run `stage`; the arrays hold `count` records
    // and stay valid while it lives.
    unsafe {
        let mut count = 0;
        match stage {
            Stage::Samples => {
                let (mut xyz, mut normals) = (null(), null());
                assert_eq!(
                    gisd_analysis_samples(a, &mut xyz, &mut normals, &mut count),
                    gisd_status::Ok
                );
                assert!(count >= 4, "{name}: {count} samples");
                let n = count;
                assert!(finite(slice(xyz, 3 * n)), "{name}: non-finite sample");
                assert!(
                    slice(normals, 3 * n).chunks(3).all(unit),
                    "{name}: sample normal"
                );
                let mut map = null();
                assert_eq!(
                    gisd_analysis_vertex_to_sample(a, &mut map, &mut count),
                    gisd_status::Ok
                );
                assert_eq!(count, vertices, "{name}");
                assert!(
                    slice(map, count).iter().all(|&s| (s as usize) < n),
                    "{name}: map"
                );
            }
            Stage::Curvature => {
                let mut c = null();
                assert_eq!(
                    gisd_analysis_vertex_curvature(a, &mut c, &mut count),
                    gisd_status::Ok
                );
                assert_eq!(count, vertices, "{name}");
                let bad = slice(c, count).iter().position(|c| !curvature_ok(c));
                assert_eq!(
                    bad,
                    None,
                    "{name}: vertex curvature {:?}",
                    bad.map(|i| *c.add(i))
                );
                assert_eq!(
                    gisd_analysis_sample_curvature(a, &mut c, &mut count),
                    gisd_status::Ok
                );
                assert_eq!(count, gisd_analysis_sample_count(a), "{name}");
                let bad = slice(c, count).iter().position(|c| !curvature_ok(c));
                assert_eq!(
                    bad,
                    None,
                    "{name}: sample curvature {:?}",
                    bad.map(|i| *c.add(i))
                );
            }
            Stage::Features => {
                let samples = gisd_analysis_sample_count(a);
                let (mut v, mut e, mut p) = (null(), null(), null());
                assert_eq!(
                    gisd_analysis_feature_vertices(a, &mut v, &mut count),
                    gisd_status::Ok
                );
                let v = slice(v, count);
                assert!(
                    v.iter().all(|v| finite(&v.position)
                        && unit(&v.normal)
                        && (v.sample as usize) < samples),
                    "{name}: feature vertex"
                );
                assert_eq!(
                    gisd_analysis_feature_polylines(a, &mut p, &mut count),
                    gisd_status::Ok
                );
                let p = slice(p, 3 * count);
                let points = count;
                assert!(finite(p), "{name}: polyline point");
                assert_eq!(
                    gisd_analysis_feature_edges(a, &mut e, &mut count),
                    gisd_status::Ok
                );
                for e in slice(e, count) {
                    assert!(
                        (e.from as usize) < v.len() && (e.to as usize) < v.len(),
                        "{name}"
                    );
                    assert!(
                        e.polyline_count >= 2 && e.polyline_offset + e.polyline_count <= points,
                        "{name}: {e:?}"
                    );
                    assert!(
                        finite(&[e.length, e.curvature]) && e.length >= 0.0,
                        "{name}"
                    );
                    assert!(
                        unit(&e.tangent_from) && unit(&e.tangent_to),
                        "{name}: {e:?}"
                    );
                }
            }
            Stage::Matching => {
                let (mut v, mut e) = (null(), null());
                assert_eq!(
                    gisd_analysis_feature_vertices(a, &mut v, &mut count),
                    gisd_status::Ok
                );
                let n_vertices = count as u32;
                assert_eq!(
                    gisd_analysis_feature_edges(a, &mut e, &mut count),
                    gisd_status::Ok
                );
                let n_edges = count as u32;
                for set in 0..gisd_analysis_match_set_count(a) {
                    let instances = gisd_analysis_match_instance_count(a, set);
                    assert!(
                        instances >= 2,
                        "{name}: set {set} has {instances} instances"
                    );
                    for i in 0..instances {
                        let (mut mirrored, mut score) = (7, f64::NAN);
                        assert_eq!(
                            gisd_analysis_match_instance(a, set, i, &mut mirrored, &mut score),
                            gisd_status::Ok
                        );
                        assert!(
                            mirrored <= 1 && score.is_finite() && score > 0.0,
                            "{name}: {score}"
                        );
                        let (mut pairs, mut edges) = (null(), null());
                        assert_eq!(
                            gisd_analysis_match_vertices(a, set, i, &mut pairs, &mut count),
                            gisd_status::Ok
                        );
                        assert!(
                            slice(pairs, 2 * count).iter().all(|&v| v < n_vertices),
                            "{name}"
                        );
                        assert_eq!(
                            gisd_analysis_match_edges(a, set, i, &mut edges, &mut count),
                            gisd_status::Ok
                        );
                        assert!(
                            slice(edges, count).iter().all(|e| e.start_edge < n_edges
                                && e.edge < n_edges
                                && e.reversed <= 1),
                            "{name}"
                        );
                    }
                }
            }
            Stage::Symmetries => check_symmetries(name, a, vertices),
        }
    }
}

/// The dense symmetries pass their sanity checks: counts consistent, each instance's
/// vertices ascending, in range and disjoint from the other instances of its symmetry,
/// scores and residuals finite, deformations finite on samples and far away; indices out of
/// range and NULL out-pointers are rejected. Panics with `name` otherwise.
///
/// # Safety
/// `a` must be a live analysis that has run `Stage::Symmetries`.
unsafe fn check_symmetries(name: &str, a: *const gisd_analysis, vertices: usize) {
    use gisd_status::{InvalidArgument, Ok};
    // SAFETY: forwarded contract; every array holds the counts passed or returned.
    unsafe {
        let (mut xyz, mut normals, mut samples) = (null(), null(), 0);
        assert_eq!(
            gisd_analysis_samples(a, &mut xyz, &mut normals, &mut samples),
            Ok
        );
        let xyz = slice(xyz, 3 * samples);
        // Three samples and one point far outside the model (where the deformation
        // continues constantly).
        let probe: Vec<f64> = [0, samples / 2, samples - 1]
            .iter()
            .flat_map(|&i| xyz[3 * i..3 * i + 3].to_vec())
            .chain([1e3, -1e3, 1e3])
            .collect();
        let points = probe.len() / 3;
        let symmetries = gisd_analysis_symmetry_count(a);
        for sym in 0..symmetries {
            let mut score = f64::NAN;
            assert_eq!(gisd_analysis_symmetry_score(a, sym, &mut score), Ok);
            assert!(score.is_finite() && score > 0.0, "{name}: score {score}");
            let instances = gisd_analysis_instance_count(a, sym);
            assert!(instances >= 2, "{name}: {instances} instances");
            let mut owner = vec![usize::MAX; vertices];
            for i in 0..instances {
                let (mut mirrored, mut residual) = (7, f64::NAN);
                assert_eq!(
                    gisd_analysis_instance(a, sym, i, &mut mirrored, &mut residual),
                    Ok
                );
                assert!(mirrored <= 1, "{name}: mirrored {mirrored}");
                assert!(
                    residual.is_finite() && residual >= 0.0 && (i > 0 || residual == 0.0),
                    "{name}: instance {i} residual {residual}"
                );
                let (mut indices, mut count) = (null(), 0);
                assert_eq!(
                    gisd_analysis_instance_vertices(a, sym, i, &mut indices, &mut count),
                    Ok
                );
                let indices = slice(indices, count);
                assert!(!indices.is_empty(), "{name}: empty instance {i}");
                assert!(
                    indices.windows(2).all(|w| w[0] < w[1]),
                    "{name}: instance {i} not ascending"
                );
                for &v in indices {
                    let v = v as usize;
                    assert!(v < vertices, "{name}: vertex {v} of {vertices}");
                    assert_eq!(owner[v], usize::MAX, "{name}: vertex {v} in two instances");
                    owner[v] = i;
                }
                let mut out = vec![f64::NAN; probe.len()];
                assert_eq!(
                    gisd_analysis_instance_deform(
                        a,
                        sym,
                        i,
                        probe.as_ptr(),
                        points,
                        out.as_mut_ptr()
                    ),
                    Ok
                );
                assert!(finite(&out), "{name}: deformation {out:?}");
                if i == 0 {
                    assert_eq!(out, probe, "{name}: instance 0 is the identity");
                }
                // In place gives the same values.
                let mut in_place = probe.clone();
                let p = in_place.as_mut_ptr();
                assert_eq!(gisd_analysis_instance_deform(a, sym, i, p, points, p), Ok);
                assert_eq!(in_place, out, "{name}: in place");
            }
            let (mut mirrored, mut residual) = (0, 0.0);
            assert_eq!(
                gisd_analysis_instance(a, sym, instances, &mut mirrored, &mut residual),
                InvalidArgument,
                "{name}: instance out of range"
            );
        }
        // Out of range symmetries; NULL out-pointers (for symmetry 0, which may also be out of
        // range: either way the status is INVALID_ARGUMENT).
        let n = symmetries;
        let (mut score, mut mirrored, mut residual) = (0.0, 0, 0.0);
        let (mut indices, mut count) = (null(), 0);
        let mut out = vec![0.0; probe.len()];
        assert_eq!(gisd_analysis_instance_count(a, n), 0, "{name}");
        let rejected = [
            gisd_analysis_symmetry_score(a, n, &mut score),
            gisd_analysis_instance(a, n, 0, &mut mirrored, &mut residual),
            gisd_analysis_instance_vertices(a, n, 0, &mut indices, &mut count),
            gisd_analysis_instance_deform(a, n, 0, probe.as_ptr(), points, out.as_mut_ptr()),
            gisd_analysis_symmetry_score(a, 0, null_mut()),
            gisd_analysis_instance(a, 0, 0, null_mut(), &mut residual),
            gisd_analysis_instance(a, 0, 0, &mut mirrored, null_mut()),
            gisd_analysis_instance_vertices(a, 0, 0, null_mut(), &mut count),
            gisd_analysis_instance_vertices(a, 0, 0, &mut indices, null_mut()),
            gisd_analysis_instance_deform(a, 0, 0, null(), points, out.as_mut_ptr()),
            gisd_analysis_instance_deform(a, 0, 0, probe.as_ptr(), points, null_mut()),
        ];
        assert!(
            rejected.iter().all(|&s| s == InvalidArgument),
            "{name}: {rejected:?}"
        );
        assert!(indices.is_null() && count == 0, "{name}: outputs cleared");
        if symmetries > 0 {
            check_transfer(name, a);
        }
    }
}

/// Attribute transfer over symmetry 0 (which has at least two instances): a copy onto the
/// source itself returns the values exactly, a transfer onto instance 1 gives finite
/// values or NaN; every bad argument is `INVALID_ARGUMENT` with a message naming it, and
/// leaves `out` unchanged.
///
/// # Safety
/// `a` must be a live analysis that has run `Stage::Symmetries` and found a symmetry.
unsafe fn check_transfer(name: &str, a: *const gisd_analysis) {
    use gisd_status::{InvalidArgument, Ok};
    // SAFETY: forwarded contract; `values` and `out` hold `dim` × the instances' vertex
    // counts (or are NULL where a case says so).
    unsafe {
        let count = |i: usize| {
            let (mut indices, mut n) = (null(), 0);
            assert_eq!(
                gisd_analysis_instance_vertices(a, 0, i, &mut indices, &mut n),
                Ok
            );
            n
        };
        let (sources, targets) = (count(0), count(1));
        let instances = gisd_analysis_instance_count(a, 0);
        let symmetries = gisd_analysis_symmetry_count(a);
        // Two numbers per vertex, distinct per vertex.
        let values: Vec<f64> = (0..2 * sources).map(|i| i as f64 * 0.5).collect();
        let mut out = vec![0.0; 2 * sources];
        let to = |out: &mut [f64], target, values: &[f64]| {
            gisd_analysis_transfer(a, 0, 0, target, values.as_ptr(), 2, out.as_mut_ptr())
        };
        assert_eq!(to(&mut out, 0, &values), Ok, "{name}: {}", last_error());
        assert_eq!(out, values, "{name}: a transfer onto the source copies");
        let mut out = vec![0.0; 2 * targets];
        assert_eq!(to(&mut out, 1, &values), Ok, "{name}: {}", last_error());
        assert!(
            out.chunks(2).all(
                |v| v[0].is_nan() == v[1].is_nan() && (v[0].is_nan() || values.contains(&v[0]))
            ),
            "{name}: transferred values are source values or NaN"
        );

        let (mut nan, mut inf) = (values.clone(), values.clone());
        nan[2 * (sources / 2) + 1] = f64::NAN;
        inf[0] = f64::NEG_INFINITY;
        let (v, o) = (values.as_ptr(), out.as_mut_ptr());
        let before = out.clone();
        let nan_message = format!("value 1 of source vertex {} is NaN", sources / 2);
        let cases: [(&str, &dyn Fn() -> gisd_status, &str); 10] = [
            (
                "NULL analysis",
                &|| gisd_analysis_transfer(null(), 0, 0, 1, v, 2, o),
                "`analysis`",
            ),
            (
                "NULL values",
                &|| gisd_analysis_transfer(a, 0, 0, 1, null(), 2, o),
                "`values` is NULL",
            ),
            (
                "NULL out",
                &|| gisd_analysis_transfer(a, 0, 0, 1, v, 2, null_mut()),
                "`out` is NULL",
            ),
            (
                "dim 0",
                &|| gisd_analysis_transfer(a, 0, 0, 1, v, 0, o),
                "`dim` must be > 0",
            ),
            (
                "dim overflowing",
                &|| gisd_analysis_transfer(a, 0, 0, 1, v, usize::MAX, o),
                "overflow",
            ),
            (
                "symmetry out of range",
                &|| gisd_analysis_transfer(a, symmetries, 0, 1, v, 2, o),
                "symmetry",
            ),
            (
                "source out of range",
                &|| gisd_analysis_transfer(a, 0, instances, 1, v, 2, o),
                "instance",
            ),
            (
                "target out of range",
                &|| gisd_analysis_transfer(a, 0, 0, usize::MAX, v, 2, o),
                "instance",
            ),
            (
                "NaN value",
                &|| gisd_analysis_transfer(a, 0, 0, 1, nan.as_ptr(), 2, o),
                &nan_message,
            ),
            (
                "-Inf value",
                &|| gisd_analysis_transfer(a, 0, 0, 1, inf.as_ptr(), 2, o),
                "value 0 of source vertex 0 is -inf",
            ),
        ];
        for (case, call, needle) in cases {
            let status = call();
            let message = last_error();
            assert_eq!(
                status, InvalidArgument,
                "{name}: transfer, {case}: {message}"
            );
            assert!(
                message.contains(needle),
                "{name}: transfer, {case}: '{message}' does not mention '{needle}'"
            );
            assert!(
                out.iter()
                    .zip(&before)
                    .all(|(x, y)| x.to_bits() == y.to_bits()),
                "{name}: transfer, {case}: `out` changed"
            );
        }
    }
}

/// Runs `case` through the C API stage by stage; returns where and how it failed, if it did.
fn through_c_api(case: &Case) -> Option<(At, gisd_status, String)> {
    let mut s = null_mut();
    // SAFETY: the arrays hold the counts passed; `s` is writable.
    let status = unsafe {
        match &case.input {
            Input::Mesh { xyz, triangles } => gisd_surface_from_mesh(
                xyz.as_ptr(),
                xyz.len() / 3,
                triangles.as_ptr(),
                triangles.len() / 3,
                &mut s,
            ),
            Input::Points { xyz, normals } => gisd_surface_from_points(
                xyz.as_ptr(),
                normals.as_ref().map_or(null(), |n| n.as_ptr()),
                xyz.len() / 3,
                &mut s,
            ),
        }
    };
    if status != gisd_status::Ok {
        assert!(s.is_null(), "{}: no surface on failure", case.name);
        return Some((At::Surface, status, last_error()));
    }
    // SAFETY: `s` is a live surface.
    let vertices = unsafe { gisd_surface_vertex_count(s) };
    let mut params = default_params();
    params.scale = case.scale;
    let mut a = null_mut();
    // SAFETY: live surface, valid params, writable out-pointer; the surface may be freed
    // right after.
    let (status, message) = unsafe {
        let status = gisd_analysis_new(s, &params, &mut a);
        let message = last_error();
        gisd_surface_free(s);
        (status, message)
    };
    if status != gisd_status::Ok {
        return Some((At::Analysis, status, message));
    }
    let mut failure = None;
    for stage in Stage::ALL
        .into_iter()
        .filter(|&s| s <= LAST_IMPLEMENTED_STAGE)
    {
        // SAFETY: a live analysis, no callback.
        let status =
            unsafe { gisd_analysis_run(a, gisd_stage::from(stage) as c_int, None, null_mut()) };
        if status != gisd_status::Ok {
            failure = Some((At::Run(stage), status, last_error()));
            break;
        }
        check_stage(case.name, a, stage, vertices);
    }
    // SAFETY: a live analysis, freed once.
    unsafe { gisd_analysis_free(a) };
    failure
}

/// Runs `check` on every case, each isolated (a panic is one case's failure), and fails
/// with the list of cases that did not behave as documented.
fn for_every_case(check: impl Fn(&Case) -> Result<(), String>) {
    let failures: Vec<String> = cases()
        .iter()
        .filter_map(|case| {
            let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| check(case)));
            match outcome {
                Ok(Ok(())) => None,
                Ok(Err(e)) => Some(format!("{}: {e}", case.name)),
                Err(_) => Some(format!("{}: panicked (see above)", case.name)),
            }
        })
        .collect();
    assert!(
        failures.is_empty(),
        "{} cases failed:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

#[test]
fn every_case_through_the_c_api() {
    for_every_case(|case| match (case.expect, through_c_api(case)) {
        (Valid, None) => Ok(()),
        (Fails(at, status, needle), Some((got_at, got_status, message)))
            if (got_at, got_status) == (at, status) && message.contains(needle) =>
        {
            Ok(())
        }
        (expect, got) => Err(format!("expected {expect:?}, got {got:?}")),
    });
}

/// The table's surfaces grow no dense symmetry, so [`check_symmetries`] is also run where
/// one is found: two rounded boxes at ε = 0.05 (their rounded edges are congruent crease
/// lines; a single box maps onto itself as a whole, which is not reported).
#[test]
fn dense_symmetries_of_a_rounded_box_pass_their_checks() {
    let m = surface_shapes::two_rounded_boxes(1.0, 0.06, 12);
    let xyz = flat(&m.positions);
    let triangles: Vec<u32> = m.triangles.into_iter().flatten().collect();
    let mut params = default_params();
    params.scale = 0.05;
    let (mut s, mut a) = (null_mut(), null_mut());
    // SAFETY: arrays of the stated lengths, valid params, writable out-pointers; each
    // handle is freed once.
    unsafe {
        let ok = |status| assert_eq!(status, gisd_status::Ok, "{}", last_error());
        ok(gisd_surface_from_mesh(
            xyz.as_ptr(),
            xyz.len() / 3,
            triangles.as_ptr(),
            triangles.len() / 3,
            &mut s,
        ));
        ok(gisd_analysis_new(s, &params, &mut a));
        gisd_surface_free(s);
        // Attribute transfer before the symmetries stage: NOT_READY, `out` unchanged.
        ok(gisd_analysis_run(
            a,
            gisd_stage::from(Stage::Matching) as c_int,
            None,
            null_mut(),
        ));
        let (values, mut out) = ([1.0; 3], [0.0; 3]);
        assert_eq!(
            gisd_analysis_transfer(a, 0, 0, 0, values.as_ptr(), 1, out.as_mut_ptr()),
            gisd_status::NotReady
        );
        assert!(last_error().contains("deformation"), "{}", last_error());
        assert_eq!(out, [0.0; 3]);
        ok(gisd_analysis_run(
            a,
            gisd_stage::from(Stage::Symmetries) as c_int,
            None,
            null_mut(),
        ));
        assert!(gisd_analysis_symmetry_count(a) >= 1, "no symmetry to check");
        check_symmetries("rounded box", a, xyz.len() / 3);
        gisd_analysis_free(a);
    }
}

/// The CLI subcommand that runs every stage up to `stage` on a file and writes its result.
fn cli_command(stage: Stage, dir: &Path) -> Vec<String> {
    match stage {
        Stage::Samples => vec!["info".into()],
        Stage::Curvature => {
            vec![
                "curvature".into(),
                "-o".into(),
                dir.join("k.csv").display().to_string(),
            ]
        }
        Stage::Features => {
            vec![
                "features".into(),
                "-o".into(),
                dir.join("f.ply").display().to_string(),
            ]
        }
        Stage::Matching => vec![
            "detect".into(),
            "--discrete-only".into(),
            "-o".into(),
            dir.join("m.json").display().to_string(),
        ],
        Stage::Symmetries => vec![
            "detect".into(),
            "-o".into(),
            dir.join("s.json").display().to_string(),
            "--ply".into(),
            dir.join("s.ply").display().to_string(),
        ],
    }
}

/// The CLI's exit code for a library status (see `gisd --help`).
fn exit_code(status: gisd_status) -> i32 {
    match status {
        gisd_status::Ok => 0,
        gisd_status::InvalidArgument => 5,
        gisd_status::InvalidGeometry => 6,
        gisd_status::OutOfMemory => 7,
        gisd_status::Cancelled => 8,
        gisd_status::Internal | gisd_status::NotReady => 1,
    }
}

fn scratch(test: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("bad_input")
        .join(test);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// `input` as an OFF file (meshes) or an OBJ file (point clouds, with `vn` normals); values
/// in Rust's shortest round-trip notation (`NaN`, `inf` for non-finite ones).
fn write_input(input: &Input, dir: &Path) -> PathBuf {
    use std::fmt::Write;
    let mut text = String::new();
    let path = match input {
        Input::Mesh { xyz, triangles } => {
            writeln!(text, "OFF\n{} {} 0", xyz.len() / 3, triangles.len() / 3).unwrap();
            for p in xyz.chunks(3) {
                writeln!(text, "{:?} {:?} {:?}", p[0], p[1], p[2]).unwrap();
            }
            for t in triangles.chunks(3) {
                writeln!(text, "3 {} {} {}", t[0], t[1], t[2]).unwrap();
            }
            dir.join("input.off")
        }
        Input::Points { xyz, normals } => {
            for p in xyz.chunks(3) {
                writeln!(text, "v {:?} {:?} {:?}", p[0], p[1], p[2]).unwrap();
            }
            for n in normals.iter().flat_map(|n| n.chunks(3)) {
                writeln!(text, "vn {:?} {:?} {:?}", n[0], n[1], n[2]).unwrap();
            }
            dir.join("input.obj")
        }
    };
    std::fs::write(&path, text).unwrap();
    path
}

fn gisd(args: &[String]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_gisd"))
        .args(args)
        .output()
        .expect("gisd runs")
}

#[test]
fn every_case_through_the_cli() {
    let dir = scratch("cases");
    for_every_case(|case| {
        let file = write_input(&case.input, &dir);
        let mut args = cli_command(LAST_IMPLEMENTED_STAGE, &dir);
        args.insert(1, file.display().to_string());
        args.extend([
            "--quiet".into(),
            "--scale".into(),
            format!("{:?}", case.scale),
        ]);
        let out = gisd(&args);
        let stderr = String::from_utf8_lossy(&out.stderr);
        let (code, needle) = match (case.in_file, case.expect) {
            (Some(file), _) => file,
            (None, Valid) => (0, ""),
            (None, Fails(_, status, needle)) => (exit_code(status), needle),
        };
        let ok = out.status.code() == Some(code)
            && (code == 0 || stderr.starts_with("gisd: error: ") && stderr.contains(needle));
        if ok {
            Ok(())
        } else {
            Err(format!(
                "expected exit {code} and {needle:?}, got {:?}: {stderr}",
                out.status.code()
            ))
        }
    });
}

/// Small valid files of every format the readers take: the level-0 icosphere (12 vertices,
/// 20 triangles) as OFF, OBJ, ASCII PLY and binary PLY (both byte orders), and an OBJ point
/// cloud with normals.
fn sample_files(dir: &Path) -> Vec<(&'static str, MeshFormat, Vec<u8>)> {
    let m = surface_shapes::icosphere(1.0, 0);
    let mut off = format!("OFF\n{} {} 0\n", m.positions.len(), m.triangles.len());
    let mut obj = String::from("# icosphere\n");
    let mut cloud = String::new();
    for p in &m.positions {
        off += &format!("{} {} {}\n", p.x, p.y, p.z);
        obj += &format!("v {} {} {}\n", p.x, p.y, p.z);
        cloud += &format!("v {} {} {}\nvn {} {} {}\n", p.x, p.y, p.z, p.x, p.y, p.z);
    }
    for t in &m.triangles {
        off += &format!("3 {} {} {}\n", t[0], t[1], t[2]);
        obj += &format!("f {} {} {}\n", t[0] + 1, t[1] + 1, t[2] + 1);
    }
    let ply = |encoding| {
        let path = dir.join("sample.ply");
        gisd::io::write_ply(
            &path,
            &gisd::io::PlyOutput {
                positions: &m.positions,
                normals: None,
                colors: None,
                scalars: &[],
                triangles: &m.triangles,
                encoding,
                precision: gisd::io::Precision::Double,
            },
        )
        .unwrap();
        std::fs::read(&path).unwrap()
    };
    let little = ply(gisd::io::PlyEncoding::BinaryLittleEndian);
    // The same file big-endian: swap every 8-byte double and 4-byte integer of the payload
    // (vertices: 3 doubles; faces: a u8 count and 3 u32 indices).
    let header_end = little
        .windows(11)
        .position(|w| w == b"end_header\n")
        .unwrap()
        + 11;
    let header = String::from_utf8(little[..header_end].to_vec()).unwrap();
    let mut big = header
        .replace("binary_little_endian", "binary_big_endian")
        .into_bytes();
    let vertices = m.positions.len() * 24;
    let payload = &little[header_end..];
    big.extend(
        payload[..vertices]
            .chunks(8)
            .flat_map(|c| c.iter().rev().copied()),
    );
    for face in payload[vertices..].chunks(13) {
        big.push(face[0]);
        big.extend(face[1..].chunks(4).flat_map(|c| c.iter().rev().copied()));
    }
    vec![
        ("OFF", MeshFormat::Off, off.into_bytes()),
        ("OBJ mesh", MeshFormat::Obj, obj.into_bytes()),
        (
            "OBJ points with normals",
            MeshFormat::Obj,
            cloud.into_bytes(),
        ),
        (
            "ASCII PLY",
            MeshFormat::Ply,
            ply(gisd::io::PlyEncoding::Ascii),
        ),
        ("binary little-endian PLY", MeshFormat::Ply, little),
        ("binary big-endian PLY", MeshFormat::Ply, big),
    ]
}

/// Parses `bytes` and, when they parse, validates the surface: must return (an error or a
/// value), never panic.
fn parse_and_validate(bytes: &[u8], format: MeshFormat) -> Result<(), String> {
    let data = parse_mesh(bytes, format).map_err(|e| e.message)?;
    data.into_surface().map(|_| ()).map_err(|e| e.to_string())
}

#[test]
fn every_truncation_and_seeded_corruption_of_a_file_is_an_error_or_a_surface() {
    let dir = scratch("corrupt");
    let mut rng = ChaCha8Rng::seed_from_u64(10);
    for (name, format, bytes) in sample_files(&dir) {
        assert_eq!(
            parse_and_validate(&bytes, format),
            Ok(()),
            "{name}: the intact file"
        );
        let mut failures = 0;
        for len in 0..bytes.len() {
            failures += usize::from(parse_and_validate(&bytes[..len], format).is_err());
        }
        // Text files cut at a line end can be complete meshes with fewer faces (OBJ); every
        // cut of a counted format (OFF, PLY) inside its data is an error.
        assert!(
            failures * 2 > bytes.len(),
            "{name}: only {failures} truncations failed"
        );
        for _ in 0..2000 {
            let mut b = bytes.clone();
            for _ in 0..rng.random_range(1..4) {
                let i = rng.random_range(0..b.len());
                match rng.random_range(0..4) {
                    0 => b[i] = rng.random(),
                    1 => b[i] = b"0123456789-.e \n"[rng.random_range(0..15)],
                    2 => drop(b.remove(i)),
                    _ => b.insert(i, rng.random()),
                }
            }
            let _ = parse_and_validate(&b, format);
        }
    }
}

/// Malformed files through `gisd info`: each exits with its documented code (4 malformed,
/// 6 geometry that cannot be analysed) and a message naming the file and the problem, at
/// once (a header count far beyond the file's size reserves nothing).
#[test]
fn malformed_files_through_the_cli() {
    let dir = scratch("files");
    let files = sample_files(&dir);
    let ascii_ply = &files[3].2;
    let binary_ply = &files[4].2;
    let tetra = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\n";
    let cases: Vec<(&str, Vec<u8>, i32, &str)> = vec![
        (
            "empty.off",
            vec![],
            4,
            "unexpected end of file: expected the OFF header",
        ),
        ("empty.ply", vec![], 4, "bad PLY header"),
        ("empty.obj", vec![], 6, "at least 4 vertices, got 0"),
        (
            "cut.off",
            b"OFF\n4 1 0\n0 0 0\n1 0 0\n0 1".to_vec(),
            4,
            "line 5: missing vertex coordinate",
        ),
        (
            "cut.ply",
            binary_ply[..binary_ply.len() - 7].to_vec(),
            4,
            "face",
        ),
        (
            "no_header_end.ply",
            String::from_utf8_lossy(ascii_ply)
                .replace("end_header\n", "")
                .into_bytes(),
            4,
            "bad PLY header",
        ),
        (
            "counts_beyond_u32.ply",
            String::from_utf8_lossy(ascii_ply)
                .replace("element vertex 12", "element vertex 1000000000000000")
                .into_bytes(),
            4,
            "more than 32-bit indices can address",
        ),
        (
            "count_beyond_file.ply",
            String::from_utf8_lossy(ascii_ply)
                .replace("element vertex 12", "element vertex 1000000000")
                .into_bytes(),
            4,
            "unexpected end of file",
        ),
        (
            "count_beyond_file.off",
            b"OFF\n1000000000 1000000000 0\n0 0 0\n".to_vec(),
            4,
            "expected vertex 1 of 1000000000",
        ),
        (
            "negative_count.off",
            b"OFF\n-5 1 0\n".to_vec(),
            4,
            "bad vertex count '-5'",
        ),
        (
            "huge_polygon.off",
            b"OFF\n4 1 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n1000000000 0 1 2\n".to_vec(),
            4,
            "line 7: missing vertex index",
        ),
        (
            "random_bytes.ply",
            (0..500u32)
                .map(|i| (i.wrapping_mul(2654435761) >> 13) as u8)
                .collect(),
            4,
            "bad PLY header",
        ),
        (
            "index_zero.obj",
            format!("{tetra}f 0 1 2\n").into_bytes(),
            4,
            "line 5: face corner '0': vertex index 0 out of range (4 defined so far)",
        ),
        (
            "index_beyond.obj",
            format!("{tetra}f 1 2 9\n").into_bytes(),
            4,
            "vertex index 9 out of range",
        ),
        (
            "relative_index_before_start.obj",
            format!("{tetra}f -1 -2 -9\n").into_bytes(),
            4,
            "vertex index -9 out of range",
        ),
        (
            "word_for_a_number.obj",
            b"v 0 0 0\nv 1 x 0\n".to_vec(),
            4,
            "line 2: bad vertex coordinate 'x'",
        ),
        (
            "nan.off",
            b"OFF\n4 1 0\n0 0 0\n1 0 0\n0 1 0\n0 0 nan\n3 0 1 2\n".to_vec(),
            6,
            "vertex 3 has a non-finite coordinate",
        ),
        (
            "overflowing_number.obj",
            format!("{tetra}v 1e999 0 0\n").into_bytes(),
            6,
            "vertex 4 has a non-finite coordinate",
        ),
    ];
    for (name, bytes, code, needle) in cases {
        let path = dir.join(name);
        std::fs::write(&path, bytes).unwrap();
        let out = gisd(&["info".into(), path.display().to_string(), "--quiet".into()]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(code), "{name}: {stderr}");
        assert!(
            stderr.starts_with("gisd: error: ") && stderr.contains(name) && stderr.contains(needle),
            "{name}: {stderr:?} lacks {needle:?}"
        );
    }
}

/// Regression (found by the C++ bad-input tests: RAII owners freed the handles before the
/// test read the message): `gisd_*_free` and the count queries return no status, so a
/// success of theirs must not erase the reason of the call that failed before them.
#[test]
fn the_last_error_survives_frees_and_counts() {
    let (xyz, tri) = sphere_mesh();
    let mut s = null_mut();
    // SAFETY: valid arrays, writable out-pointers; every handle freed once.
    unsafe {
        assert_eq!(
            gisd_surface_from_mesh(
                xyz.as_ptr(),
                xyz.len() / 3,
                tri.as_ptr(),
                tri.len() / 3,
                &mut s
            ),
            gisd_status::Ok
        );
        let mut params = default_params();
        params.scale = -1.0;
        let mut a = null_mut();
        assert_eq!(
            gisd_analysis_new(s, &params, &mut a),
            gisd_status::InvalidArgument
        );
        let reason = last_error();
        assert!(reason.contains("scale"), "{reason}");
        assert_eq!(gisd_surface_vertex_count(s), xyz.len() / 3);
        assert_eq!(gisd_analysis_sample_count(a), 0);
        gisd_analysis_free(a);
        gisd_surface_free(s);
        assert_eq!(last_error(), reason);
        // A call returning a status clears it on success.
        assert_eq!(
            gisd_params_default(gisd_preset::Generalized as c_int, &mut params),
            gisd_status::Ok
        );
        assert_eq!(last_error(), "");
    }
}

/// The documented result of an inverted mesh: inward normals and negated curvature (the
/// sign convention follows the normals), i.e. the unit sphere reads as κ1 = κ2 = −1.
#[test]
fn inverted_faces_give_inward_normals_and_negative_curvature() {
    let (xyz, mut tri) = sphere_mesh();
    invert_every(&mut tri, 1);
    let (mut s, mut a) = (null_mut(), null_mut());
    // SAFETY: valid arrays and out-pointers; the returned array holds `count` records while
    // the analysis lives; every handle freed once.
    unsafe {
        assert_eq!(
            gisd_surface_from_mesh(
                xyz.as_ptr(),
                xyz.len() / 3,
                tri.as_ptr(),
                tri.len() / 3,
                &mut s
            ),
            gisd_status::Ok
        );
        assert_eq!(gisd_analysis_new(s, null(), &mut a), gisd_status::Ok);
        let until = gisd_stage::Curvature as c_int;
        assert_eq!(
            gisd_analysis_run(a, until, None, null_mut()),
            gisd_status::Ok
        );
        let (mut c, mut count) = (null(), 0);
        assert_eq!(
            gisd_analysis_vertex_curvature(a, &mut c, &mut count),
            gisd_status::Ok
        );
        for (v, c) in slice(c, count).iter().enumerate() {
            let p = &xyz[3 * v..3 * v + 3];
            let inward = -(0..3).map(|k| c.normal[k] * p[k]).sum::<f64>();
            // The coarse level-2 icosphere at its automatic ε measures κ between −1.08 and
            // −1.37 and normal·(−radial) ≥ 0.991: the signs are checked with that margin.
            assert!(inward > 0.98, "vertex {v}: normal·(−radial) = {inward}");
            assert!(c.k1 < -0.9 && c.k2 < -0.9, "vertex {v}: {c:?}");
        }
        gisd_analysis_free(a);
        gisd_surface_free(s);
    }
}
