//! Attribute transfer ("painting", issue 7) through the C API on the relief scenes: every
//! instance of the detected leaf set is painted with its own vertex positions and carried
//! to every other instance; the carried positions are compared with the ground-truth
//! corresponding spot from the scene generator's per-instance motif parametrisation.

#[path = "common/scene_input.rs"]
mod scene_input;

use std::ptr::{null, null_mut};

use gisd::evaluation::evaluate;
use gisd::ffi::analysis::*;
use gisd::ffi::params::{gisd_params, gisd_params_default, gisd_preset};
use gisd::ffi::status::gisd_status;
use gisd::ffi::surface::{gisd_surface, gisd_surface_free, gisd_surface_from_mesh};
use gisd::output::{Instance, SymmetryReport, SymmetrySet};
use gisd::scenes::Scene;
use gisd::spatial::PointIndex;
use nalgebra::Point3;

/// A scene analysed through the C API up to `GISD_STAGE_SYMMETRIES`.
struct Detected {
    scene: Scene,
    surface: *mut gisd_surface,
    analysis: *mut gisd_analysis,
}

impl Drop for Detected {
    fn drop(&mut self) {
        // SAFETY: both handles are live and owned here.
        unsafe {
            gisd_analysis_free(self.analysis);
            gisd_surface_free(self.surface);
        }
    }
}

/// `name` at 100 000 vertices with the automatic ε, the size at which the matching finds
/// the three leaves (see tests/deform.rs), run up to `until`.
fn analyse(name: &str, until: gisd_stage) -> Detected {
    let scene = scene_input::scene_100k(name, 0);
    let (xyz, tri) = scene_input::flat_mesh(&scene);
    let mut d = Detected {
        scene,
        surface: null_mut(),
        analysis: null_mut(),
    };
    let mut params = std::mem::MaybeUninit::<gisd_params>::uninit();
    // SAFETY: valid arrays of the stated sizes and writable outputs.
    unsafe {
        let status = gisd_surface_from_mesh(
            xyz.as_ptr(),
            xyz.len() / 3,
            tri.as_ptr(),
            tri.len() / 3,
            &mut d.surface,
        );
        assert_eq!(status, gisd_status::Ok);
        gisd_params_default(gisd_preset::Generalized as i32, params.as_mut_ptr());
        let status = gisd_analysis_new(d.surface, params.as_ptr(), &mut d.analysis);
        assert_eq!(status, gisd_status::Ok);
        let status = gisd_analysis_run(d.analysis, until as i32, None, null_mut());
        assert_eq!(status, gisd_status::Ok);
    }
    d
}

/// The caller vertices of instance `k` of symmetry `set`.
fn vertices(a: *const gisd_analysis, set: usize, k: usize) -> &'static [u32] {
    let (mut ptr, mut count) = (null(), 0usize);
    // SAFETY: a live analysis and writable outputs; the array lives as long as the analysis,
    // which outlives every use in these tests.
    unsafe {
        assert_eq!(
            gisd_analysis_instance_vertices(a, set, k, &mut ptr, &mut count),
            gisd_status::Ok
        );
        std::slice::from_raw_parts(ptr, count)
    }
}

/// The index of the symmetry that best matches the scene's leaf group, and its instances'
/// vertices.
fn leaf_set(d: &Detected) -> (usize, Vec<&'static [u32]>) {
    let a = d.analysis;
    // SAFETY: a live analysis.
    let sets = unsafe { gisd_analysis_symmetry_count(a) };
    let mut report = SymmetryReport::empty(d.scene.positions.len(), "mesh");
    for set in 0..sets {
        // SAFETY: a live analysis.
        let n = unsafe { gisd_analysis_instance_count(a, set) };
        let instances = (0..n)
            .map(|k| Instance {
                vertices: vertices(a, set, k).to_vec(),
                mirrored: false,
                residual: 0.0,
            })
            .collect();
        report.symmetries.push(SymmetrySet {
            score: 1.0,
            instances,
        });
    }
    let eval = evaluate(&d.scene.ground_truth, &report);
    let set = eval.groups[0].chosen_set.expect("the leaf set is found");
    let n = report.symmetries[set].instances.len();
    (set, (0..n).map(|k| vertices(a, set, k)).collect())
}

/// The ground-truth leaf most of `vertices` show.
fn ground_truth_instance(scene: &Scene, vertices: &[u32]) -> u32 {
    let mut votes = vec![0usize; scene.ground_truth.groups[0].instances.len()];
    for m in vertices.iter().filter_map(|&v| scene.motif_uv[v as usize]) {
        votes[m.instance as usize] += 1;
    }
    (0..votes.len() as u32)
        .max_by_key(|&k| votes[k as usize])
        .unwrap()
}

/// Positions of `vertices`, x y z consecutive.
fn flat_positions(scene: &Scene, vertices: &[u32]) -> Vec<f64> {
    vertices
        .iter()
        .flat_map(|&v| {
            let p = scene.positions[v as usize];
            [p.x, p.y, p.z]
        })
        .collect()
}

/// Paints every instance of the leaf set with its own positions and carries them to every
/// other instance; checks issue 7's criterion against the ground truth.
fn check_painting(d: &Detected) {
    let scene = &d.scene;
    let eps = scene.scale;
    let (set, instances) = leaf_set(d);
    let leaves: Vec<u32> = instances
        .iter()
        .map(|v| ground_truth_instance(scene, v))
        .collect();
    // Per ground-truth leaf, its vertices indexed by motif coordinate: the vertex showing
    // a given motif point is the ground-truth corresponding spot.
    let gt = &scene.ground_truth.groups[0].instances;
    let by_uv: Vec<PointIndex> = gt
        .iter()
        .map(|leaf| {
            let uv: Vec<Point3<f64>> = leaf
                .iter()
                .map(|&v| {
                    let m = scene.motif_uv[v as usize].unwrap().uv;
                    Point3::new(m[0], m[1], 0.0)
                })
                .collect();
            PointIndex::new(&uv)
        })
        .collect();
    for (s, source) in instances.iter().enumerate() {
        let values = flat_positions(scene, source);
        for (t, target) in instances.iter().enumerate().filter(|&(t, _)| t != s) {
            let mut out = vec![0.0; 3 * target.len()];
            let start = std::time::Instant::now();
            // SAFETY: `values` and `out` hold 3 doubles per source / target vertex.
            let status = unsafe {
                gisd_analysis_transfer(d.analysis, set, s, t, values.as_ptr(), 3, out.as_mut_ptr())
            };
            assert_eq!(status, gisd_status::Ok);
            let elapsed = start.elapsed();
            let (mut painted, mut close, mut errors) = (0usize, 0usize, Vec::new());
            for (&v, carried) in target.iter().zip(out.chunks_exact(3)) {
                if carried[0].is_nan() {
                    assert!(carried.iter().all(|c| c.is_nan()));
                    continue;
                }
                painted += 1;
                // Target vertices off the ground-truth leaf (the detection's imprecision)
                // have no corresponding spot; they count as misses.
                let Some(m) = scene.motif_uv[v as usize].filter(|m| m.instance == leaves[t]) else {
                    continue;
                };
                let leaf = leaves[s] as usize;
                let nb = by_uv[leaf]
                    .nearest(&Point3::new(m.uv[0], m.uv[1], 0.0))
                    .unwrap();
                let spot = scene.positions[gt[leaf][nb.index as usize] as usize];
                let error = (Point3::new(carried[0], carried[1], carried[2]) - spot).norm();
                close += usize::from(error <= 2.0 * eps);
                errors.push(error / eps);
            }
            errors.sort_by(f64::total_cmp);
            eprintln!(
                "{} {s} -> {t}: {painted}/{} painted, {close} within 2 ε ({:.1}%), median \
                 error {:.2} ε, 90th percentile {:.2} ε, {elapsed:.2?}",
                scene.name,
                target.len(),
                100.0 * close as f64 / painted as f64,
                errors[errors.len() / 2],
                errors[errors.len() * 9 / 10]
            );
            // Issue 7: at least 90% of the painted target vertices within 2 ε of their
            // corresponding spot (ε the scene's, stricter than the analysis's automatic ε).
            assert!(10 * close >= 9 * painted, "{s} -> {t}: {close}/{painted}");
            // And the transfer paints nearly every target vertex (only rim vertices beyond
            // the deformed urshape or the source instance stay unassigned).
            assert!(10 * painted >= 9 * target.len(), "{s} -> {t}: {painted}");
        }
    }
}

#[test]
fn painting_relief_rigid_lands_on_the_corresponding_spots() {
    let d = analyse("relief-rigid", gisd_stage::Symmetries);
    check_painting(&d);
    check_errors(&d);
}

#[test]
fn painting_relief_bent_lands_on_the_corresponding_spots() {
    check_painting(&analyse("relief-bent", gisd_stage::Symmetries));
}

/// Onto itself the transfer copies; bad arguments get a status and leave `out` alone.
fn check_errors(d: &Detected) {
    let a = d.analysis;
    let source = vertices(a, 0, 0);
    let target = vertices(a, 0, 1);
    let values: Vec<f64> = (0..2 * source.len()).map(|i| i as f64).collect();
    let mut out = vec![-1.0; 2 * source.len()];
    // SAFETY: `values` and `out` hold 2 doubles per vertex of instance 0.
    let status =
        unsafe { gisd_analysis_transfer(a, 0, 0, 0, values.as_ptr(), 2, out.as_mut_ptr()) };
    assert_eq!(status, gisd_status::Ok);
    assert_eq!(out, values);

    let mut out = vec![-1.0; 2 * target.len()];
    let call = |a: *const gisd_analysis,
                set: usize,
                s: usize,
                t: usize,
                values: *const f64,
                dim: usize,
                out: &mut [f64]| {
        // SAFETY: `values` NULL or 2 doubles per vertex of instance 0 (the `nan` copy too);
        // `out` 2 doubles per vertex of instance 1 — the calls with other sizes fail first.
        unsafe { gisd_analysis_transfer(a, set, s, t, values, dim, out.as_mut_ptr()) }
    };
    let invalid = gisd_status::InvalidArgument;
    let v = values.as_ptr();
    assert_eq!(call(null(), 0, 0, 1, v, 2, &mut out), invalid);
    assert_eq!(call(a, 99, 0, 1, v, 2, &mut out), invalid);
    assert_eq!(call(a, 0, 99, 1, v, 2, &mut out), invalid);
    assert_eq!(call(a, 0, 0, 99, v, 2, &mut out), invalid);
    assert_eq!(call(a, 0, 0, 1, v, 0, &mut out), invalid);
    assert_eq!(call(a, 0, 0, 1, null(), 2, &mut out), invalid);
    let mut nan = values.clone();
    nan[7] = f64::INFINITY;
    assert_eq!(call(a, 0, 0, 1, nan.as_ptr(), 2, &mut out), invalid);
    // SAFETY: `values` holds 2 doubles per vertex of instance 0; `out` is NULL.
    let status = unsafe { gisd_analysis_transfer(a, 0, 0, 1, v, 2, null_mut()) };
    assert_eq!(status, invalid);
    assert!(out.iter().all(|&o| o == -1.0), "out was written on failure");
    // The message names the offending value.
    // SAFETY: a live analysis; values and out as above.
    let message = unsafe {
        call(a, 0, 0, 1, nan.as_ptr(), 2, &mut out);
        std::ffi::CStr::from_ptr(gisd::ffi::status::gisd_last_error_message())
    };
    let message = message.to_str().unwrap();
    assert!(message.contains("value 1 of source vertex 3"), "{message}");
}

#[test]
fn transfer_before_the_symmetries_stage_is_not_ready() {
    let d = analyse("relief-rigid", gisd_stage::Samples);
    let mut out = [0.0; 3];
    // SAFETY: a live analysis; `out` is writable (the call fails before reading `values`).
    let status = unsafe {
        gisd_analysis_transfer(d.analysis, 0, 0, 1, [0.0; 3].as_ptr(), 1, out.as_mut_ptr())
    };
    assert_eq!(status, gisd_status::NotReady);
}
