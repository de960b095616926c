//! Dense-symmetry tests on the relief scenes, with initial correspondences from the scene
//! generator's ground truth (so they do not depend on the matching stage): the start
//! instance's feature-line points and landmarks, each paired with the vertex of the same
//! motif point in the other instance.

use std::sync::Arc;

use gisd::deform::{
    self, DeformOptions, DenseSymmetry, InitialConstraints, InstanceInput, PointPair,
    SymmetryInput, Target,
};
use gisd::evaluation::evaluate;
use gisd::output::{Instance, SymmetryReport, SymmetrySet};
use gisd::progress::{Progress, Stage};
use gisd::scenes::{self, Scene, SceneOptions};
use gisd::spatial::PointIndex;
use gisd::surface::{SampledSurface, SurfaceInput};
use gisd::{Analysis, Params};
use nalgebra::Point3;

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

/// Ground-truth constraints from the start instance to instance `k`: landmarks, and every
/// start-instance feature-line point paired with the vertex showing the same motif point.
fn constraints(s: &Setup, k: u32) -> InitialConstraints {
    let scene = &s.scene;
    let marks = &scene.landmarks[0];
    let mut points: Vec<PointPair> = marks[0]
        .iter()
        .zip(&marks[k as usize])
        .map(|(&a, &b)| PointPair {
            source: scene.positions[a as usize],
            target: scene.positions[b as usize],
        })
        .collect();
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
                mirrored: false,
                constraints: if k == 0 {
                    InitialConstraints::default()
                } else {
                    constraints(s, k)
                },
            })
            .collect(),
        seed: Some(s.scene.positions[s.scene.landmarks[0][0][0] as usize]),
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

fn check_scene(name: &str, grow: bool) {
    let s = setup(name);
    let index = PointIndex::new(&s.surface.positions);
    let target = Target::new(&s.surface, &index);
    let opts = DeformOptions::default();
    let diag = diagonal(&s.scene);
    let start: Vec<u32> = {
        let gt = &s.scene.ground_truth.groups[0].instances[0];
        let mut v: Vec<u32> = gt
            .iter()
            .map(|&v| s.surface.vertex_to_sample[v as usize])
            .collect();
        v.sort_unstable();
        v.dedup();
        v
    };
    let source: Vec<Point3<f64>> = start
        .iter()
        .map(|&t| s.surface.positions[t as usize])
        .collect();
    let normals: Vec<_> = start
        .iter()
        .map(|&t| s.surface.normals[t as usize])
        .collect();
    for k in 1..s.scene.ground_truth.groups[0].instances.len() as u32 {
        let a = deform::align(
            &source,
            &normals,
            &target,
            &constraints(&s, k),
            s.surface.scale,
            &opts,
            None,
        )
        .unwrap();
        eprintln!(
            "{name} instance {k}: residual {:.5} ({:.3}% of diag), {} iterations, converged {}, matched {}/{}",
            a.residual,
            100.0 * a.residual / diag,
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
        // Nearly every urshape sample finds its closest point (the rest lie at the
        // footprint's rim, where the normals of the two instances' backgrounds differ).
        assert!(a.matched as f64 >= 0.9 * source.len() as f64);
    }
    if grow {
        let dense = deform::dense(
            &s.surface,
            &index,
            &symmetry(&s),
            &opts,
            &mut Progress::none(),
        )
        .unwrap();
        let eval = evaluate(&s.scene.ground_truth, &report(&s, &dense));
        eprintln!("{name}: {eval}");
        for inst in &dense.instances {
            eprintln!(
                "  samples {} residual {:.5}",
                inst.samples.len(),
                inst.residual
            );
        }
    }
}

#[test]
fn relief_rigid() {
    check_scene("relief-rigid", true);
}

#[test]
fn relief_bent() {
    check_scene("relief-bent", true);
}

#[test]
fn relief_general() {
    check_scene("relief-general", false);
}
