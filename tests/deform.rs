//! Dense-symmetry tests on the relief scenes, with initial correspondences from the scene
//! generator's ground truth (so they do not depend on the matching stage): the start
//! instance's feature-line points and landmarks, each paired with the vertex of the same
//! motif point in the other instance.

#[path = "common/scene_input.rs"]
mod scene_input;

use std::sync::Arc;

use gisd::deform::{
    self, DeformOptions, Deformation, DenseSymmetry, InitialConstraints, InstanceInput, PointPair,
    SymmetryInput, Target,
};
use gisd::evaluation::evaluate;
use gisd::output::{Instance, SymmetryReport, SymmetrySet};
use gisd::progress::{Progress, Stage, Ticker};
use gisd::scenes::{self, Scene, SceneOptions};
use gisd::spatial::PointIndex;
use gisd::surface::{SampledSurface, SurfaceInput};
use gisd::{Analysis, Params};
use nalgebra::{Matrix3, Point3, Vector3};

/// Vertices of the test scenes: the smallest size at which the ridges are resolved.
const VERTICES: usize = 30_000;

/// A scene with its sampled surface and the start instance's feature-line points.
struct Setup {
    scene: Scene,
    surface: SampledSurface,
    lines: Vec<Point3<f64>>,
}

fn setup(name: &str) -> Setup {
    let scene = scenes::generate(
        name,
        &SceneOptions {
            vertices: VERTICES,
            seed: 1,
        },
    )
    .unwrap();
    let input = SurfaceInput::from_mesh(scene.positions.clone(), scene.triangles.clone()).unwrap();
    let mut analysis = Analysis::new(Arc::new(input), Params::default()).unwrap();
    analysis.run(Stage::Features, None).unwrap();
    let graph = analysis.features().unwrap();
    let vertex_index = PointIndex::new(&scene.positions);
    let in_start = |p: &Point3<f64>| {
        let v = vertex_index.nearest(p).unwrap().index as usize;
        scene.motif_uv[v].is_some_and(|m| m.instance == 0)
    };
    let lines = graph
        .edges
        .iter()
        .flat_map(|e| e.polyline.iter().copied())
        .filter(in_start)
        .collect();
    Setup {
        surface: analysis.samples().unwrap().clone(),
        scene,
        lines,
    }
}

/// The vertex of instance `k` showing the motif point nearest to `uv`.
fn partner(scene: &Scene, k: u32, uv: [f64; 2]) -> u32 {
    let d = |v: u32| {
        let m = scene.motif_uv[v as usize].unwrap().uv;
        (m[0] - uv[0]).powi(2) + (m[1] - uv[1]).powi(2)
    };
    scene.ground_truth.groups[0].instances[k as usize]
        .iter()
        .copied()
        .min_by(|&a, &b| d(a).total_cmp(&d(b)))
        .unwrap()
}

/// The landmarks of the start instance paired with those of instance `k` (13 on a leaf:
/// junctions, ends and vein midpoints).
fn landmark_constraints(s: &Setup, k: u32) -> InitialConstraints {
    let marks = &s.scene.landmarks[0];
    let points = marks[0]
        .iter()
        .zip(&marks[k as usize])
        .map(|(&a, &b)| PointPair {
            source: s.scene.positions[a as usize],
            target: s.scene.positions[b as usize],
        })
        .collect();
    InitialConstraints {
        points,
        polylines: Vec::new(),
    }
}

/// Ground-truth constraints from the start instance to instance `k`: landmarks, and every
/// start-instance feature-line point paired with the vertex showing the same motif point.
fn constraints(s: &Setup, k: u32) -> InitialConstraints {
    let scene = &s.scene;
    let mut points = landmark_constraints(s, k).points;
    let vertex_index = PointIndex::new(&scene.positions);
    points.extend(s.lines.iter().map(|p| {
        let v = vertex_index.nearest(p).unwrap().index as usize;
        let uv = scene.motif_uv[v].unwrap().uv;
        PointPair {
            source: *p,
            target: scene.positions[partner(scene, k, uv) as usize],
        }
    }));
    InitialConstraints {
        points,
        polylines: Vec::new(),
    }
}

fn symmetry(s: &Setup) -> SymmetryInput {
    let n = s.scene.ground_truth.groups[0].instances.len() as u32;
    SymmetryInput {
        instances: (0..n)
            .map(|k| InstanceInput {
                // The relief layouts mirror the second leaf.
                mirrored: k == 1,
                constraints: if k == 0 {
                    InitialConstraints::default()
                } else {
                    constraints(s, k)
                },
            })
            .collect(),
        seed: Some(s.scene.positions[s.scene.landmarks[0][0][0] as usize]),
        detail: Vec::new(),
    }
}

/// The detection as a `gisd-symmetries/1` report over the scene's vertices.
fn report(s: &Setup, dense: &DenseSymmetry) -> SymmetryReport {
    let mut r = SymmetryReport::empty(s.scene.positions.len(), "mesh");
    let instances = dense
        .instances
        .iter()
        .map(|inst| {
            let mut member = vec![false; s.surface.len()];
            inst.samples.iter().for_each(|&t| member[t as usize] = true);
            Instance {
                vertices: (0..s.scene.positions.len() as u32)
                    .filter(|&v| member[s.surface.vertex_to_sample[v as usize] as usize])
                    .collect(),
                mirrored: inst.mirrored,
                residual: inst.residual,
            }
        })
        .collect();
    r.symmetries.push(SymmetrySet {
        score: 1.0,
        instances,
    });
    r
}

fn diagonal(scene: &Scene) -> f64 {
    let (lo, hi) = scene.positions.iter().fold(
        (
            Point3::from([f64::INFINITY; 3]),
            Point3::from([f64::NEG_INFINITY; 3]),
        ),
        |(lo, hi), p| (lo.inf(p), hi.sup(p)),
    );
    (hi - lo).norm()
}

/// Urshape samples: the samples nearest to the start instance's ground-truth vertices.
fn start_samples(s: &Setup) -> Vec<u32> {
    let gt = &s.scene.ground_truth.groups[0].instances[0];
    let mut v: Vec<u32> = gt
        .iter()
        .map(|&v| s.surface.vertex_to_sample[v as usize])
        .collect();
    v.sort_unstable();
    v.dedup();
    v
}

/// Signed volume change of `f` at `p` (finite-difference Jacobian determinant over steps
/// of `h`).
fn jacobian_determinant(f: &Deformation, p: &Point3<f64>, h: f64) -> f64 {
    let col = |e: Vector3<f64>| (f.evaluate(&(p + e * h)) - f.evaluate(&(p - e * h))) / (2.0 * h);
    Matrix3::from_columns(&[col(Vector3::x()), col(Vector3::y()), col(Vector3::z())]).determinant()
}

/// Deformable ICP from ground-truth correspondences: residual, accuracy of the map against
/// the ground-truth motif correspondence, and orientation (instance 1 is mirrored).
fn check_alignment(name: &str, landmarks_only: bool) {
    let s = setup(name);
    let index = PointIndex::new(&s.surface.positions);
    let target = Target::new(&s.surface, &index);
    let opts = DeformOptions::default();
    let diag = diagonal(&s.scene);
    let scale = s.surface.scale;
    let start = start_samples(&s);
    let source: Vec<Point3<f64>> = start
        .iter()
        .map(|&t| s.surface.positions[t as usize])
        .collect();
    let normals: Vec<_> = start
        .iter()
        .map(|&t| s.surface.normals[t as usize])
        .collect();
    let vertex_index = PointIndex::new(&s.scene.positions);
    let centre = s.scene.positions[s.scene.landmarks[0][0][3] as usize];
    for k in 1..s.scene.ground_truth.groups[0].instances.len() as u32 {
        let a = deform::align(
            &source,
            &normals,
            &target,
            &if landmarks_only {
                landmark_constraints(&s, k)
            } else {
                constraints(&s, k)
            },
            &opts,
            None,
            &Ticker::default(),
        )
        .unwrap();
        let f = &a.deformation;
        // Distance of each mapped urshape sample to the vertex showing the same motif point
        // in instance k (the dense ground truth), over samples with a motif coordinate.
        let errors: Vec<f64> = source
            .iter()
            .filter_map(|x| {
                let v = vertex_index.nearest(x).unwrap().index as usize;
                let m = s.scene.motif_uv[v].filter(|m| m.instance == 0)?;
                Some(
                    (f.evaluate(x) - s.scene.positions[partner(&s.scene, k, m.uv) as usize]).norm(),
                )
            })
            .collect();
        let rms = (errors.iter().map(|e| e * e).sum::<f64>() / errors.len() as f64).sqrt();
        let det = jacobian_determinant(f, &centre, scale);
        eprintln!(
            "{name} instance {k}: residual {:.5} ({:.3}% of diag), map error RMS {:.3} ε, det {det:.3}, \
             {} iterations, converged {}, matched {}/{}",
            a.residual,
            100.0 * a.residual / diag,
            rms / scale,
            a.iterations,
            a.converged,
            a.matched,
            source.len()
        );
        // Issue 7: RMS point-to-plane residual after ICP at most 0.5% of the diagonal.
        assert!(
            a.residual <= 0.005 * diag,
            "{name} {k}: residual {}",
            a.residual
        );
        // f maps the urshape onto the right spots of the instance: within one ε of the
        // ground-truth partner on average (the grid vertices that carry the ground truth
        // are 0.5 ε apart, the ridges ~1 ε wide, so tangential sliding is held to that).
        assert!(rms <= scale, "{name} {k}: map error {rms}");
        // Nearly every urshape sample keeps its closest point (the rest lie at the rim,
        // where the backgrounds around the two instances differ).
        assert!(a.matched as f64 >= 0.9 * source.len() as f64);
        // The layout mirrors instance 1 only: f reverses orientation there, and nowhere
        // does it collapse volume (the volumetric copies keep |det| near 1).
        let mirrored = k == 1;
        assert_eq!(det < 0.0, mirrored, "{name} {k}: det {det}");
        assert!((0.5..2.0).contains(&det.abs()), "{name} {k}: det {det}");
    }
}

/// Region growing over all instances: recall and precision against the ground truth.
fn check_growing(name: &str) {
    let s = setup(name);
    let index = PointIndex::new(&s.surface.positions);
    let opts = DeformOptions::default();
    let dense = deform::dense(
        &s.surface,
        &index,
        &s.surface.normals,
        &symmetry(&s),
        &opts,
        &mut Progress::none(),
    )
    .unwrap();
    let eval = evaluate(&s.scene.ground_truth, &report(&s, &dense));
    eprintln!("{name}: {eval}");
    for inst in &dense.instances {
        eprintln!(
            "  {} samples, residual {:.5}",
            inst.samples.len(),
            inst.residual
        );
    }
    let leaf = &eval.groups[0];
    // Issue 7's targets for the rigid and bent reliefs.
    assert!(leaf.recall >= 0.95, "{name}: recall {}", leaf.recall);
    assert!(
        leaf.precision >= 0.9,
        "{name}: precision {}",
        leaf.precision
    );
    assert_eq!(leaf.false_groupings, 0);
    assert_eq!(dense.urshape, dense.instances[0].samples);
    for (k, inst) in dense.instances.iter().enumerate() {
        assert_eq!(inst.mirrored, k == 1);
        // Every instance sample has its urshape partner, instances are disjoint.
        assert!(inst.correspondence.iter().all(|&(u, t)| {
            dense.urshape.binary_search(&u).is_ok() && inst.samples.binary_search(&t).is_ok()
        }));
    }
    let mut all: Vec<u32> = dense
        .instances
        .iter()
        .flat_map(|i| i.samples.clone())
        .collect();
    let total = all.len();
    all.sort_unstable();
    all.dedup();
    assert_eq!(all.len(), total, "instances overlap");
}

#[test]
fn relief_rigid_alignment() {
    check_alignment("relief-rigid", false);
}

#[test]
fn relief_bent_alignment() {
    check_alignment("relief-bent", false);
}

#[test]
fn relief_general_alignment() {
    check_alignment("relief-general", false);
}

#[test]
fn relief_bent_alignment_from_landmarks_only() {
    check_alignment("relief-bent", true);
}

#[test]
fn relief_general_alignment_from_landmarks_only() {
    check_alignment("relief-general", true);
}

#[test]
fn relief_rigid_growing() {
    check_growing("relief-rigid");
}

#[test]
fn dense_symmetries_do_not_depend_on_the_thread_count() {
    let s = setup("relief-rigid");
    let index = PointIndex::new(&s.surface.positions);
    let input = symmetry(&s);
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let d = pool
            .install(|| {
                deform::dense(
                    &s.surface,
                    &index,
                    &s.surface.normals,
                    &input,
                    &DeformOptions::default(),
                    &mut Progress::none(),
                )
            })
            .unwrap();
        let probe = s.surface.positions[0];
        d.instances
            .iter()
            .map(|i| {
                let p = i.deformation.evaluate(&probe);
                (
                    i.correspondence.clone(),
                    i.residual.to_bits(),
                    p.map(f64::to_bits),
                )
            })
            .collect::<Vec<_>>()
    };
    // Bit for bit: every reduction runs in a fixed order.
    assert!(run(1) == run(2));
}

#[test]
fn relief_bent_growing() {
    check_growing("relief-bent");
}

#[test]
fn dense_rejects_bad_sets() {
    // A flat 21×21 grid, sampled at ε = 0.1.
    let n = 21;
    let positions: Vec<Point3<f64>> = (0..n * n)
        .map(|i| Point3::new((i % n) as f64 * 0.05, (i / n) as f64 * 0.05, 0.0))
        .collect();
    let mut triangles = Vec::new();
    for j in 0..n - 1 {
        for i in 0..n - 1 {
            let a = (j * n + i) as u32;
            let n = n as u32;
            triangles.extend([[a, a + 1, a + n + 1], [a, a + n + 1, a + n]]);
        }
    }
    let input = SurfaceInput::from_mesh(positions, triangles).unwrap();
    let surface =
        gisd::surface::sample(&input, 0.1, 0, &Default::default(), &mut Progress::none()).unwrap();
    let index = PointIndex::new(&surface.positions);
    // Three non-collinear points translated by (0.5, 0.5, 0): on a plane, point-to-plane
    // terms say nothing tangential, so these fix the in-plane motion.
    let shift = Vector3::new(0.5, 0.5, 0.0);
    let pair = InitialConstraints {
        points: [[0.2, 0.2], [0.35, 0.2], [0.2, 0.3]]
            .iter()
            .map(|&[x, y]| PointPair {
                source: Point3::new(x, y, 0.0),
                target: Point3::new(x, y, 0.0) + shift,
            })
            .collect(),
        polylines: Vec::new(),
    };
    let set = |instances: Vec<InitialConstraints>, seed: Option<Point3<f64>>| SymmetryInput {
        instances: instances
            .into_iter()
            .map(|constraints| InstanceInput {
                mirrored: false,
                constraints,
            })
            .collect(),
        seed,
        detail: Vec::new(),
    };
    let none = InitialConstraints::default();
    let opts = DeformOptions::default();
    let bad = [
        set(vec![none.clone()], None),
        set(vec![none.clone(), none.clone()], None),
        set(
            vec![none.clone(), pair.clone()],
            Some(Point3::new(f64::NAN, 0.0, 0.0)),
        ),
    ];
    for (k, input) in bad.iter().enumerate() {
        let r = deform::dense(
            &surface,
            &index,
            &surface.normals,
            input,
            &opts,
            &mut Progress::none(),
        );
        assert!(
            matches!(r, Err(gisd::Error::InvalidArgument(_))),
            "case {k}: {:?}",
            r.map(|d| d.urshape.len())
        );
    }
    // A translation of a flat patch: the instance is the translated patch.
    let ok = deform::dense(
        &surface,
        &index,
        &surface.normals,
        &set(vec![none, pair], None),
        &opts,
        &mut Progress::none(),
    )
    .unwrap();
    for &(u, t) in &ok.instances[1].correspondence {
        let d = surface.positions[t as usize] - surface.positions[u as usize] - shift;
        // Snapped to the nearest sample: within one sample spacing of the exact image.
        assert!(d.norm() <= surface.spacing * 1.01, "{d:?}");
    }
    assert!(!ok.instances[1].samples.is_empty());
}

/// The whole pipeline through the C API on relief-rigid (100 000 vertices, automatic ε, at
/// which the matching finds the three leaves): recall and precision against the ground
/// truth, and the deformations evaluated through `gisd_analysis_instance_deform`.
#[test]
fn c_api_detects_and_deforms_the_relief_leaves() {
    use gisd::ffi::analysis::*;
    use gisd::ffi::params::{gisd_params, gisd_params_default, gisd_preset};
    use gisd::ffi::status::gisd_status;
    use gisd::ffi::surface::{gisd_surface, gisd_surface_free, gisd_surface_from_mesh};
    use std::ptr::{null, null_mut};

    let scene = scene_input::scene_100k("relief-rigid", 0);
    let (xyz, tri) = scene_input::flat_mesh(&scene);
    let mut s: *mut gisd_surface = null_mut();
    let mut a: *mut gisd_analysis = null_mut();
    let mut params = std::mem::MaybeUninit::<gisd_params>::uninit();
    // SAFETY: valid arrays of the stated sizes and writable outputs throughout.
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
        gisd_params_default(gisd_preset::Generalized as i32, params.as_mut_ptr());
        assert_eq!(
            gisd_analysis_new(s, params.as_ptr(), &mut a),
            gisd_status::Ok
        );
        assert_eq!(
            gisd_analysis_run(a, gisd_stage::Symmetries as i32, None, null_mut()),
            gisd_status::Ok
        );
        let sets = gisd_analysis_symmetry_count(a);
        assert!(sets >= 1);
        let mut report = SymmetryReport::empty(scene.positions.len(), "mesh");
        for set in 0..sets {
            let mut instances = Vec::new();
            for k in 0..gisd_analysis_instance_count(a, set) {
                let (mut ptr, mut count) = (null(), 0usize);
                assert_eq!(
                    gisd_analysis_instance_vertices(a, set, k, &mut ptr, &mut count),
                    gisd_status::Ok
                );
                let (mut mirrored, mut residual) = (0u32, 0.0f64);
                assert_eq!(
                    gisd_analysis_instance(a, set, k, &mut mirrored, &mut residual),
                    gisd_status::Ok
                );
                instances.push(Instance {
                    vertices: std::slice::from_raw_parts(ptr, count).to_vec(),
                    mirrored: mirrored == 1,
                    residual,
                });
            }
            let mut score = 0.0;
            assert_eq!(
                gisd_analysis_symmetry_score(a, set, &mut score),
                gisd_status::Ok
            );
            report.symmetries.push(SymmetrySet { score, instances });
        }
        let eval = evaluate(&scene.ground_truth, &report);
        eprintln!("{eval}");
        // Issue 7's targets for relief-rigid.
        assert!(eval.groups[0].recall >= 0.95, "{eval}");
        assert!(eval.groups[0].precision >= 0.9, "{eval}");
        let chosen = eval.groups[0].chosen_set.unwrap();
        let instances = &report.symmetries[chosen].instances;

        // f_k maps the start instance's vertices onto instance k: RMS point-to-plane
        // distance to instance k's nearest vertex within 0.5% of the diagonal (issue 7),
        // and every mapped vertex within 2 ε of instance k (it lands on the right leaf).
        let diag = diagonal(&scene);
        let scale = gisd_analysis_scale(a);
        let start: Vec<f64> = instances[0]
            .vertices
            .iter()
            .flat_map(|&v| {
                let p = scene.positions[v as usize];
                [p.x, p.y, p.z]
            })
            .collect();
        for (k, inst) in instances.iter().enumerate().skip(1) {
            let mut out = vec![0.0; start.len()];
            assert_eq!(
                gisd_analysis_instance_deform(
                    a,
                    0,
                    k,
                    start.as_ptr(),
                    start.len() / 3,
                    out.as_mut_ptr()
                ),
                gisd_status::Ok
            );
            let pts: Vec<Point3<f64>> = inst
                .vertices
                .iter()
                .map(|&v| scene.positions[v as usize])
                .collect();
            let index = PointIndex::new(&pts);
            let (mut sum, mut far) = (0.0, 0usize);
            for q in out.chunks_exact(3) {
                let q = Point3::new(q[0], q[1], q[2]);
                let nb = index.nearest(&q).unwrap();
                let v = inst.vertices[nb.index as usize] as usize;
                sum += scene.normals[v].dot(&(q - scene.positions[v])).powi(2);
                far += usize::from(nb.distance > 2.0 * scale);
            }
            let rms = (sum / (out.len() / 3) as f64).sqrt();
            eprintln!(
                "instance {k}: mapped RMS {rms:.5}, reported {:.5}, {far} far",
                inst.residual
            );
            assert!(rms <= 0.005 * diag, "instance {k}: {rms}");
            // Rim vertices of the urshape may map just beyond the grown instance.
            assert!(
                far * 20 <= out.len() / 3,
                "instance {k}: {far} mapped vertices off it"
            );
        }
        // Bad arguments get a status, not a crash.
        let mut out = [0.0; 3];
        assert_eq!(
            gisd_analysis_instance_deform(a, 0, 0, null(), 1, out.as_mut_ptr()),
            gisd_status::InvalidArgument
        );
        assert_eq!(
            gisd_analysis_instance_deform(a, 99, 0, start.as_ptr(), 1, out.as_mut_ptr()),
            gisd_status::InvalidArgument
        );
        assert_eq!(gisd_analysis_instance_count(a, 99), 0);
        assert_eq!(gisd_analysis_symmetry_count(null()), 0);
        gisd_analysis_free(a);
        gisd_surface_free(s);
    }
}
