//! The recall/precision metric of issue 4 on hand-made ground truths and on a real scene.

use gisd::evaluation::{evaluate, EvaluationReport, MIN_IOU};
use gisd::output::{Instance, SymmetryReport, SymmetrySet};
use gisd::scenes::{generate, GroundTruth, GroundTruthGroup, GroupKind, SceneOptions};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

const VERTICES: usize = 1000;

/// Three instances of 100 vertices (0..100, 100..200, 200..300) and one distractor
/// (500..600) on 1000 vertices.
fn truth() -> GroundTruth {
    GroundTruth {
        groups: vec![GroundTruthGroup {
            name: "motif".into(),
            kind: GroupKind::Rigid,
            instances: (0..3).map(|k| (k * 100..(k + 1) * 100).collect()).collect(),
        }],
        distractors: vec![(500..600).collect()],
    }
}

fn instance(vertices: impl IntoIterator<Item = u32>) -> Instance {
    let mut vertices: Vec<u32> = vertices.into_iter().collect();
    vertices.sort_unstable();
    Instance {
        vertices,
        mirrored: false,
        residual: 0.0,
    }
}

fn report(sets: Vec<Vec<Instance>>) -> SymmetryReport {
    let mut r = SymmetryReport::empty(VERTICES, "mesh");
    r.symmetries = sets
        .into_iter()
        .map(|instances| SymmetrySet {
            score: 1.0,
            instances,
        })
        .collect();
    r
}

fn run(sets: Vec<Vec<Instance>>) -> EvaluationReport {
    evaluate(&truth(), &report(sets))
}

#[test]
fn perfect_result_scores_one() {
    let gt = truth();
    let sets = vec![gt.groups[0]
        .instances
        .iter()
        .map(|i| instance(i.clone()))
        .collect()];
    let e = run(sets);
    let g = &e.groups[0];
    assert_eq!((g.found, g.instances, g.chosen_set), (3, 3, Some(0)));
    assert_eq!((g.recall, g.precision, g.false_groupings), (1.0, 1.0, 0));
}

#[test]
fn empty_result_scores_zero() {
    let g = &run(Vec::new()).groups[0];
    assert_eq!(
        (g.found, g.recall, g.precision, g.chosen_set),
        (0, 0.0, 0.0, None)
    );
    let g = &run(vec![Vec::new()]).groups[0];
    assert_eq!((g.found, g.recall, g.precision), (0, 0.0, 0.0));
}

#[test]
fn instances_split_into_halves_are_still_found() {
    let halves = (0..3)
        .flat_map(|k| {
            [
                instance(k * 100..k * 100 + 50),
                instance(k * 100 + 50..(k + 1) * 100),
            ]
        })
        .collect();
    let g = &run(vec![halves]).groups[0];
    assert_eq!((g.found, g.recall, g.precision), (3, 1.0, 1.0));
}

#[test]
fn a_single_half_alone_covers_too_little() {
    // 35 of 100 vertices: IoU 0.35 < MIN_IOU; 45 vertices: 0.45 ≥ MIN_IOU.
    const { assert!(0.35 < MIN_IOU && 0.45 >= MIN_IOU) };
    let small = vec![instance(0..35), instance(100..135), instance(200..235)];
    assert_eq!(run(vec![small]).groups[0].found, 0);
    let enough = vec![instance(0..45), instance(100..145), instance(200..235)];
    assert_eq!(run(vec![enough]).groups[0].found, 2);
}

#[test]
fn one_instance_per_set_counts_nothing() {
    let sets = (0..3)
        .map(|k| vec![instance(k * 100..(k + 1) * 100)])
        .collect();
    let g = &run(sets).groups[0];
    assert_eq!((g.found, g.recall, g.chosen_set), (0, 0.0, None));
}

#[test]
fn precision_counts_vertices_outside_the_instances() {
    // Each detected instance = its ground-truth instance + 20 background vertices:
    // IoU 100/120 (found), precision 300/360.
    let sets = vec![(0..3)
        .map(|k| instance((k * 100..(k + 1) * 100).chain(700 + k * 20..700 + (k + 1) * 20)))
        .collect()];
    let g = &run(sets).groups[0];
    assert_eq!(g.found, 3);
    assert!(
        (g.precision - 300.0 / 360.0).abs() < 1e-12,
        "{}",
        g.precision
    );
}

#[test]
fn mixing_with_a_distractor_is_a_false_grouping() {
    let sets = vec![
        vec![instance(0..100), instance(100..200), instance(500..600)],
        vec![instance(200..300), instance(0..100)],
    ];
    let g = &run(sets).groups[0];
    assert_eq!(g.false_groupings, 1);
    // Both sets find two instances; the clean one has the higher precision and is chosen.
    assert_eq!((g.found, g.chosen_set, g.precision), (2, Some(1), 1.0));
}

#[test]
fn the_set_finding_most_instances_is_chosen() {
    let sets = vec![
        vec![instance(0..100), instance(100..200)],
        vec![instance(0..100), instance(100..200), instance(200..300)],
    ];
    let g = &run(sets).groups[0];
    assert_eq!((g.found, g.chosen_set), (3, Some(1)));
}

#[test]
fn a_random_result_scores_low() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let sets = (0..10)
        .map(|_| {
            (0..4)
                .map(|_| instance((0..100).map(|_| rng.random_range(0..VERTICES as u32))))
                .collect()
        })
        .collect();
    let g = &run(sets).groups[0];
    // A random instance has ~10% of its vertices in any one ground-truth instance, far
    // below the 70% needed to lie in it.
    assert_eq!(g.found, 0);
    assert_eq!(g.recall, 0.0);
}

#[test]
fn out_of_range_detected_vertices_count_as_outside() {
    let sets = vec![vec![
        instance((0..100).chain([5000])),
        instance((100..200).chain([6000])),
    ]];
    let g = &run(sets).groups[0];
    assert_eq!(g.found, 2);
    assert!((g.precision - 200.0 / 202.0).abs() < 1e-12);
}

#[test]
fn scene_ground_truth_as_detection_is_perfect_for_every_group() {
    let scene = generate("windows-folded", &SceneOptions::default()).unwrap();
    let gt = &scene.ground_truth;
    let mut r = SymmetryReport::empty(scene.positions.len(), "mesh");
    r.symmetries = gt
        .groups
        .iter()
        .map(|g| SymmetrySet {
            score: 1.0,
            instances: g.instances.iter().map(|i| instance(i.clone())).collect(),
        })
        .collect();
    let e = evaluate(gt, &r);
    assert_eq!(e.groups.len(), 2);
    for (k, g) in e.groups.iter().enumerate() {
        // The whole windows do not lie in a half (only 50% inside), so each group picks
        // its own set.
        assert_eq!(
            (g.recall, g.precision, g.chosen_set),
            (1.0, 1.0, Some(k)),
            "{}",
            g.name
        );
    }
    let table = e.to_string();
    assert!(
        table.contains("window halves") && table.contains("8/8"),
        "{table}"
    );
}
