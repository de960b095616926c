//! Recall and precision of the whole pipeline on the test scenes: a table, not a test.
//!
//! `cargo run --release --example eval_scenes -- [--vertices N] [--seeds A..B]
//! [--preset generalized|isometric] [--f32] [--verbose] [--scale E] [--json DIR] [--deform KEY=VALUE]...
//! [--features KEY=VALUE]... [--matching KEY=VALUE]... [SCENE ...]` (`--verbose`: also every detected instance's size,
//! mirrored bit, residual and best-overlapping ground-truth instance; `--f32`:
//! positions rounded to float32, as a scene read back from its PLY; `--json`: each run's
//! `gisd-symmetries/1` document written to `DIR/SCENE-SEED.json`; `--deform`: a
//! [`gisd::deform::DeformOptions`] field for tuning, one of `lambda_reg`,
//! `residual_threshold`, `collision_fraction`, `tight_margin`, `domain_margin`,
//! `max_domain_growths`, `max_pair_distance`, `feature_weight`, `relief_curvature`,
//! `min_feature_agreement`;
//! `--matching`: `trials` or `min_relative_size` of [`gisd::matching::MatchingOptions`];
//! `--features`: `crease_threshold`, `crease_seed_factor`, `bridge_distance`, `scale` (a
//! single multiplier in `scales`), `max_relative_noise` or `max_noise_scale` of
//! [`gisd::features::FeatureOptions`]) runs sampling → symmetries at each scene's
//! own ε (`--scale E`: ε = E in model units, 0 = automatic) for every scene (default: all five base scenes) and sampling seed, and prints per
//! ground-truth group the recall, precision and false groupings of
//! [`gisd::evaluation::evaluate`], the mean IoU of the found instances, the largest instance
//! residual (RMS point-to-plane, % of the bounding-box diagonal) and the dense stage's time.

use std::sync::Arc;

use gisd::evaluation::evaluate;
use gisd::params::{Params, Preset};
use gisd::scenes::{self, SceneOptions, SCENE_NAMES};
use gisd::surface::SurfaceInput;
use gisd::{Analysis, Stage};
use nalgebra::Vector3;

fn main() {
    let mut args = std::env::args().skip(1);
    let mut vertices = 100_000;
    let mut seeds = 0..1u64;
    let mut preset = Preset::Generalized;
    let mut names = Vec::new();
    let mut f32_round_trip = false;
    let mut verbose = false;
    let mut scale: Option<f64> = None;
    let mut json_dir: Option<std::path::PathBuf> = None;
    let mut overrides: Vec<(String, f64)> = Vec::new();
    while let Some(a) = args.next() {
        match a.as_str() {
            "--vertices" => vertices = args.next().expect("N").parse().expect("a count"),
            "--seeds" => {
                let s = args.next().expect("A..B");
                let (a, b) = s.split_once("..").expect("A..B");
                seeds = a.parse().expect("A")..b.parse().expect("B");
            }
            "--f32" => f32_round_trip = true,
            "--json" => json_dir = Some(args.next().expect("DIR").into()),
            "--scale" => scale = Some(args.next().expect("E").parse().expect("a length")),
            "--verbose" => verbose = true,
            "--deform" | "--features" | "--matching" => {
                let group = a.trim_start_matches("--");
                let kv = args.next().expect("KEY=VALUE");
                let (k, v) = kv.split_once('=').expect("KEY=VALUE");
                overrides.push((format!("{group}.{k}"), v.parse().expect("a number")));
            }
            "--preset" => {
                preset = match args.next().expect("preset").as_str() {
                    "isometric" => Preset::Isometric,
                    "intrinsic" => Preset::Intrinsic,
                    _ => Preset::Generalized,
                }
            }
            _ => names.push(a),
        }
    }
    if names.is_empty() {
        names = SCENE_NAMES.iter().map(|s| s.to_string()).collect();
    }
    println!(
        "{:<24} {:>4} {:<14} {:>6} {:>7} {:>9} {:>6} {:>5} {:>9} {:>9}",
        "scene",
        "seed",
        "group",
        "found",
        "recall",
        "precision",
        "IoU",
        "false",
        "res %diag",
        "dense s"
    );
    for name in &names {
        for seed in seeds.clone() {
            let mut scene =
                scenes::generate(name, &SceneOptions { vertices, seed }).expect("scene");
            if f32_round_trip {
                // As read back from a float32 PLY (what `gisd scene` writes).
                for p in &mut scene.positions {
                    p.coords = p.coords.map(|c| c as f32 as f64);
                }
            }
            let surface = if scene.is_point_cloud() {
                SurfaceInput::from_points(scene.positions.clone(), Some(scene.normals.clone()))
            } else {
                SurfaceInput::from_mesh(scene.positions.clone(), scene.triangles.clone())
            }
            .expect("surface");
            let mut params = Params::preset(preset);
            params.scale = scale.unwrap_or(scene.scale);
            params.seed = seed;
            for (k, v) in &overrides {
                let d = &mut params.deform;
                let f = &mut params.features;
                match k.as_str() {
                    "features.crease_threshold" => f.crease_threshold = *v,
                    "features.bridge_distance" => f.bridge_distance = *v,
                    "features.crease_seed_factor" => f.crease_seed_factor = *v,
                    "features.scale" => f.scales = vec![*v],
                    "features.max_relative_noise" => f.max_relative_noise = *v,
                    "features.max_noise_scale" => f.max_noise_scale = *v,
                    "deform.lambda_reg" => d.lambda_reg = *v,
                    "deform.residual_threshold" => d.residual_threshold = *v,
                    "deform.collision_fraction" => d.collision_fraction = *v,
                    "deform.tight_margin" => d.tight_margin = *v,
                    "deform.domain_margin" => d.domain_margin = *v,
                    "deform.max_domain_growths" => d.max_domain_growths = *v as usize,
                    "deform.max_pair_distance" => d.max_pair_distance = *v,
                    "deform.feature_weight" => d.feature_weight = *v,
                    "deform.relief_curvature" => d.relief_curvature = *v,
                    "deform.min_feature_agreement" => d.min_feature_agreement = *v,
                    "matching.trials" => params.matching.trials = *v as usize,
                    "matching.min_relative_size" => params.matching.min_relative_size = *v,
                    _ => panic!("unknown option {k}"),
                }
            }
            let mut analysis = Analysis::new(Arc::new(surface), params).expect("analysis");
            analysis.run(Stage::Symmetries, None).expect("run");
            let report = analysis.symmetry_report().expect("report");
            if let Some(dir) = &json_dir {
                let text = serde_json::to_vec_pretty(&report).expect("JSON");
                std::fs::write(dir.join(format!("{name}-{seed}.json")), text).expect("write");
            }
            let dense = analysis.timings()[&Stage::Symmetries].as_secs_f64();
            let eval = evaluate(&scene.ground_truth, &report);
            let (lo, hi) = scene.positions.iter().fold(
                (
                    Vector3::repeat(f64::INFINITY),
                    Vector3::repeat(f64::NEG_INFINITY),
                ),
                |(lo, hi), p| (lo.inf(&p.coords), hi.sup(&p.coords)),
            );
            let residual = report
                .symmetries
                .iter()
                .flat_map(|s| s.instances.iter().map(|i| i.residual))
                .fold(0.0, f64::max)
                / (hi - lo).norm();
            if verbose {
                print_instances(&scene.ground_truth, &report);
            }
            for (g, group) in eval.groups.iter().zip(&scene.ground_truth.groups) {
                let iou = group_iou(
                    &group.instances,
                    g.chosen_set.map(|s| &report.symmetries[s]),
                );
                println!(
                    "{:<24} {:>4} {:<14} {:>3}/{:<2} {:>7.3} {:>9.3} {:>6.2} {:>5} {:>9.3} {:>9.1}",
                    name,
                    seed,
                    g.name,
                    g.found,
                    g.instances,
                    g.recall,
                    g.precision,
                    iou,
                    g.false_groupings,
                    100.0 * residual,
                    dense
                );
            }
        }
    }
}

/// Per detected set and instance: vertex count, mirrored bit, residual (model units) and
/// the ground-truth instance or distractor it overlaps most, with that IoU.
fn print_instances(truth: &gisd::scenes::GroundTruth, report: &gisd::output::SymmetryReport) {
    let mut regions: Vec<(String, std::collections::HashSet<u32>)> = Vec::new();
    for g in &truth.groups {
        for (k, i) in g.instances.iter().enumerate() {
            regions.push((format!("{} {k}", g.name), i.iter().copied().collect()));
        }
    }
    for (k, d) in truth.distractors.iter().enumerate() {
        regions.push((format!("distractor {k}"), d.iter().copied().collect()));
    }
    for (s, set) in report.symmetries.iter().enumerate() {
        for (k, inst) in set.instances.iter().enumerate() {
            let best = regions
                .iter()
                .map(|(name, r)| {
                    let inter = inst.vertices.iter().filter(|v| r.contains(v)).count();
                    (
                        inter as f64 / (r.len() + inst.vertices.len() - inter) as f64,
                        name,
                    )
                })
                .max_by(|a, b| a.0.total_cmp(&b.0));
            let (iou, name) = best.map_or((0.0, "-"), |(iou, n)| (iou, n.as_str()));
            println!(
                "    set {s} instance {k}: {} vertices{} residual {:.2e}, best {name} (IoU {iou:.2})",
                inst.vertices.len(),
                if inst.mirrored { " mirrored" } else { "" },
                inst.residual
            );
        }
    }
}

/// Mean over the ground-truth instances of the best IoU of one detected instance of `set`.
fn group_iou(truth: &[Vec<u32>], set: Option<&gisd::output::SymmetrySet>) -> f64 {
    let Some(set) = set else { return 0.0 };
    let mut sum = 0.0;
    for t in truth {
        let t: std::collections::HashSet<u32> = t.iter().copied().collect();
        let best = set
            .instances
            .iter()
            .map(|d| {
                let inter = d.vertices.iter().filter(|v| t.contains(v)).count();
                inter as f64 / (t.len() + d.vertices.len() - inter) as f64
            })
            .fold(0.0, f64::max);
        sum += best;
    }
    sum / truth.len() as f64
}
