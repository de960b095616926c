//! End to end: the whole pipeline on the scenes, scored against their ground truth with
//! the scenes' metric (`gisd::evaluation`). relief-rigid runs through the C API in
//! `tests/deform.rs`; these cover the other scenes, a noisy point cloud and a noisy mesh at
//! 100k vertices, each scene's own ε and sampling seed 0, and every noisy variant over
//! seeds 0–5 (`eval_scenes` prints the same table for more scenes and seeds).

#[path = "common/scene_input.rs"]
mod scene_input;

use std::sync::Arc;

use gisd::evaluation::{evaluate, EvaluationReport};
use gisd::params::{Params, Preset};
use gisd::surface::SurfaceInput;
use gisd::{Analysis, Stage};

/// Runs `preset` on scene `name` and scores the result.
fn detect(name: &str, preset: Preset) -> EvaluationReport {
    detect_seed(name, preset, 0)
}

/// [`detect`] on the scene generated with seed `seed`, sampled and matched with that seed
/// too (as `eval_scenes --seeds`).
fn detect_seed(name: &str, preset: Preset, seed: u64) -> EvaluationReport {
    let scene = scene_input::scene_100k(name, seed);
    let surface = if scene.is_point_cloud() {
        SurfaceInput::from_points(scene.positions.clone(), Some(scene.normals.clone()))
    } else {
        SurfaceInput::from_mesh(scene.positions.clone(), scene.triangles.clone())
    }
    .unwrap();
    let params = Params {
        scale: scene.scale,
        seed,
        ..Params::preset(preset)
    };
    let mut analysis = Analysis::new(Arc::new(surface), params).unwrap();
    analysis.run(Stage::Symmetries, None).unwrap();
    evaluate(&scene.ground_truth, &analysis.symmetry_report().unwrap())
}

/// The targets for rigid and isometric scenes: recall ≥ 0.95 (every instance,
/// with three or four of them), precision ≥ 0.9, no set mixing motifs and distractors.
fn assert_found(eval: &EvaluationReport, group: usize) {
    let g = &eval.groups[group];
    assert!(g.recall >= 0.95, "{eval}");
    assert!(g.precision >= 0.9, "{eval}");
    assert_eq!(g.false_groupings, 0, "{eval}");
}

#[test]
fn relief_bent_is_found() {
    assert_found(&detect("relief-bent", Preset::Generalized), 0);
}

#[test]
fn windows_folded_windows_are_found() {
    // Group 0 is the whole windows; the window halves (group 1) are contained in them and
    // not reported as a set of their own.
    assert_found(&detect("windows-folded", Preset::Generalized), 0);
}

#[test]
fn relief_general_is_found_with_the_generalized_preset() {
    let eval = detect("relief-general", Preset::Generalized);
    let g = &eval.groups[0];
    // The target for general scenes: recall ≥ 0.8 (here: all three leaves).
    assert!(g.recall >= 0.8, "{eval}");
    assert_eq!(g.false_groupings, 0, "{eval}");
}

#[test]
fn relief_general_leaves_are_not_grouped_by_the_isometric_preset() {
    let eval = detect("relief-general", Preset::Isometric);
    // Each leaf is warped differently (anisotropic scale 0.78–1.25): no set may find two of
    // them.
    assert_eq!(eval.groups[0].found, 0, "{eval}");
}

#[test]
fn point_cloud_recall_is_within_0_1_of_the_mesh() {
    let mesh = detect("relief-rigid", Preset::Generalized);
    let cloud = detect("relief-rigid-points", Preset::Generalized);
    assert!(
        cloud.groups[0].recall >= mesh.groups[0].recall - 0.1,
        "mesh {mesh}\ncloud {cloud}"
    );
    assert_found(&cloud, 0);
}

#[test]
fn windows_general_finds_most_windows() {
    let eval = detect("windows-general", Preset::Generalized);
    let g = &eval.groups[0];
    // The target for general scenes: recall ≥ 0.8 (measured: all four windows at
    // sampling seeds 0–2, IoU 0.96, since the feature graph bridges the windows' crossings
    // and the matching prefers maps with consistent length ratios).
    assert!(g.recall >= 0.8, "{eval}");
    assert!(g.precision >= 0.9, "{eval}");
    assert_eq!(g.false_groupings, 0, "{eval}");
}

/// The target for noisy and point-cloud variants: within 0.1 of the clean recall
/// (1.0 on these scenes), so every instance with three or four of them, and no false
/// grouping. Measured (`eval_scenes`, sampling seeds 0–5): the noisy point clouds found
/// 101 of 102 instances, the noisy meshes 100 of 102 (at seeds 0–2: 45 of 51 before mesh
/// outliers went back into their rings, wrong maps were dropped by their feature agreement
/// and later passes could complete earlier sets, anchored; see `src/features/mod.rs` "Noisy
/// input", `src/deform/mod.rs` "Feature agreement", `Analysis::symmetries`). Each case here
/// failed before one of those: relief-bent-noisy-points (2 of 3 leaves before the features
/// of noisy input moved to 1.25 ε), windows-folded-noisy (3 of 4 windows then), relief-rigid-noisy (2 of 3
/// leaves before the ring repair and the feature agreement, one leaf matched tip to stem at
/// IoU 0.38; either alone finds all three).
fn assert_noisy_found(name: &str) {
    let eval = detect(name, Preset::Generalized);
    let g = &eval.groups[0];
    assert!(g.recall >= 0.9, "{name}: {eval}");
    assert!(g.precision >= 0.85, "{name}: {eval}");
    assert_eq!(g.false_groupings, 0, "{name}: {eval}");
}

#[test]
fn noisy_bent_relief_points_find_every_leaf() {
    assert_noisy_found("relief-bent-noisy-points");
}

#[test]
fn noisy_folded_windows_are_found() {
    assert_noisy_found("windows-folded-noisy");
}

#[test]
fn noisy_rigid_relief_finds_every_leaf() {
    assert_noisy_found("relief-rigid-noisy");
}

/// Its distorted leaf's graph has 7 vertices against 8–9: pass 0 pairs the other two (and
/// the leaf only with itself, a set the dense stage drops); the completion pass found it
/// only once the first leaf's own mirror self-map could no longer take that leaf's edges
/// (anchors, `matching::detect_anchored`); 2 of 3 before.
#[test]
fn noisy_general_relief_finds_every_leaf() {
    assert_noisy_found("relief-general-noisy");
}

/// The target for the noisy variants, over sampling seeds 0–5: mean recall within
/// 0.1 of the clean one (1.0 on every base scene at these seeds, `eval_scenes --seeds 0..6`),
/// no false grouping in any run. Single seeds may still miss an instance whose feature graph
/// the noise broke (relief-general-noisy seed 1: 2 of 3; windows-general-noisy and -points
/// seed 0: 3 of 4). Measured: 201 of 204 instances; 197 before completion passes anchored
/// the found motifs (relief-general-noisy 14 of 18 then, below the target).
#[test]
fn noisy_variants_stay_within_a_tenth_of_the_clean_recall() {
    for base in [
        "relief-rigid",
        "relief-bent",
        "relief-general",
        "windows-folded",
        "windows-general",
    ] {
        for name in [format!("{base}-noisy"), format!("{base}-noisy-points")] {
            let runs: Vec<EvaluationReport> = (0..6)
                .map(|seed| detect_seed(&name, Preset::Generalized, seed))
                .collect();
            let recall = runs.iter().map(|e| e.groups[0].recall).sum::<f64>() / 6.0;
            assert!(recall >= 0.9, "{name}: mean recall {recall:.3}");
            for (seed, eval) in runs.iter().enumerate() {
                assert_eq!(
                    eval.groups[0].false_groupings, 0,
                    "{name} seed {seed}: {eval}"
                );
            }
        }
    }
}
