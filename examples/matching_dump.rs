//! Prints the discrete symmetries found per scene against the ground truth, for tuning the
//! matching options.
//!
//! ```text
//! cargo run --release --example matching_dump -- [VERTICES] [PRESET] [OPTION=VALUE...] [SCENE...]
//! ```
//!
//! `PRESET` is `generalized`, `isometric` or `intrinsic` ([`Params::preset`]). Options:
//! `length`, `geodesic`, `angle` (σ values: ε, ε, degrees), `curvature` (σ, 1/ε), `mode`
//! (`ignore`, `value`, `sign`), `trials`, `kmin`, `skip`, `score` (`sum`, `product`),
//! `crease`, `seed_factor`, `bridge`, `noise_scale` (the features' crease_threshold, crease_seed_factor,
//! bridge_distance, max_noise_scale), `dispersion` (sigma_dispersion), `pairs` (1: also every graph vertex and
//! every instance's vertex pairs in the coordinates of the motif instance they lie in), `seed` (matching seed), `sampling_seed`, `scene_seed` (the scene's noise; `eval_scenes` --seeds S sets it and `sampling_seed` to S), `structure` (0/1), `penalty` (structure
//! penalty), `relative` (min_relative_size), `product` (geodesic_product, 0/1), `f32`
//! (1: positions rounded to float32, as a scene read back from its PLY), `scene_scale` (1:
//! ε = the scene's own, as `eval_scenes`; default automatic).
//!
//! For each scene: the feature graph size and matching time, then per set its score and
//! per instance the mirrored bit, the vertex and edge counts, the share of the set's
//! subgraph it maps (vertices and start edges, as `min_relative_size`) and where its feature vertices lie
//! (`leaf 0`, `distractor 1`, `-` outside every region, as counts).

use std::collections::BTreeMap;

use gisd::matching::{self, CurvatureCriterion, SetScore};
use gisd::params::{Params, Preset};
use gisd::progress::Progress;
use gisd::scenes::{self, Scene, SceneOptions};
use gisd::spatial::PointIndex;
use gisd::surface::SurfaceInput;
use gisd::{Analysis, Stage};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let vertices = args.first().map_or(Ok(100_000), |v| v.parse())?;
    let preset = match args.get(1).map(String::as_str) {
        Some("isometric") => Preset::Isometric,
        Some("intrinsic") => Preset::Intrinsic,
        _ => Preset::Generalized,
    };
    let mut params = Params::preset(preset);
    let (mut seed, mut sampling_seed, mut scene_seed) = (0u64, 0u64, 0u64);
    let (mut f32_round_trip, mut scene_scale, mut pairs) = (false, false, false);
    let mut names: Vec<&str> = Vec::new();
    let (m, f) = (&mut params.matching, &mut params.features);
    for arg in args.iter().skip(2) {
        match arg.split_once('=') {
            Some(("crease", v)) => f.crease_threshold = v.parse()?,
            Some(("seed_factor", v)) => f.crease_seed_factor = v.parse()?,
            Some(("bridge", v)) => f.bridge_distance = v.parse()?,
            Some(("noise_scale", v)) => f.max_noise_scale = v.parse()?,
            Some(("dispersion", v)) => m.sigma_dispersion = v.parse()?,
            Some(("length", v)) => m.sigma_length = v.parse()?,
            Some(("geodesic", v)) => m.sigma_geodesic = v.parse()?,
            Some(("angle", v)) => m.sigma_angle_degrees = v.parse()?,
            Some(("curvature", v)) => m.sigma_curvature = v.parse()?,
            Some(("mode", v)) => {
                m.curvature = match v {
                    "ignore" => CurvatureCriterion::Ignore,
                    "sign" => CurvatureCriterion::Sign,
                    _ => CurvatureCriterion::Value,
                }
            }
            Some(("trials", v)) => m.trials = v.parse()?,
            Some(("kmin", v)) => m.k_min = v.parse()?,
            Some(("skip", v)) => m.max_skip = v.parse()?,
            Some(("structure", v)) => m.match_structure = v == "1",
            Some(("penalty", v)) => m.structure_penalty = v.parse()?,
            Some(("relative", v)) => m.min_relative_size = v.parse()?,
            Some(("product", v)) => m.geodesic_product = v == "1",
            Some(("score", v)) => {
                m.set_score = match v {
                    "product" => SetScore::Product,
                    "elements" => SetScore::Elements,
                    _ => SetScore::Sum,
                }
            }
            Some(("seed", v)) => seed = v.parse()?,
            Some(("sampling_seed", v)) => sampling_seed = v.parse()?,
            Some(("scene_seed", v)) => scene_seed = v.parse()?,
            Some(("f32", v)) => f32_round_trip = v == "1",
            Some(("scene_scale", v)) => scene_scale = v == "1",
            Some(("pairs", v)) => pairs = v == "1",
            Some((k, _)) => return Err(format!("unknown option {k}").into()),
            None => names.push(arg),
        }
    }
    if names.is_empty() {
        names = vec![
            "relief-rigid",
            "relief-bent",
            "relief-general",
            "windows-folded",
        ];
    }
    params.seed = sampling_seed;
    let scene_opts = SceneOptions {
        vertices,
        seed: scene_seed,
    };
    for name in names {
        let scene = scenes::generate(name, &scene_opts)?;
        let mut positions = scene.positions.clone();
        if f32_round_trip {
            for p in &mut positions {
                p.coords = p.coords.map(|c| c as f32 as f64);
            }
        }
        let input = if scene.is_point_cloud() {
            SurfaceInput::from_points(positions, Some(scene.normals.clone()))?
        } else {
            SurfaceInput::from_mesh(positions, scene.triangles.clone())?
        };
        let mut params = params.clone();
        if scene_scale {
            params.scale = scene.scale;
        }
        let mut analysis = Analysis::new(std::sync::Arc::new(input), params.clone())?;
        analysis.run(Stage::Features, None)?;
        let graph = analysis.features()?;
        let surface = analysis.samples()?;
        let t = std::time::Instant::now();
        let found = matching::detect(
            graph,
            surface,
            &params.matching,
            seed,
            &mut Progress::none(),
        )?;
        println!(
            "== {name}: {} vertices, {} edges, matching {:.1} ms, {} sets",
            graph.vertices.len(),
            graph.edges.len(),
            t.elapsed().as_secs_f64() * 1e3,
            found.sets.len()
        );
        let index = PointIndex::new(&scene.positions);
        let region = regions(&scene, &index, graph);
        let mut per_region: BTreeMap<&str, usize> = BTreeMap::new();
        for r in &region {
            *per_region.entry(r.as_str()).or_default() += 1;
        }
        let counts: Vec<String> = per_region.iter().map(|(r, n)| format!("{r}:{n}")).collect();
        println!("  graph vertices per region: {}", counts.join(" "));
        for (k, set) in found.sets.iter().enumerate() {
            let instances: Vec<String> = set
                .instances
                .iter()
                .map(|i| {
                    let mut where_: BTreeMap<&str, usize> = BTreeMap::new();
                    for &(_, v) in &i.vertices {
                        *where_.entry(region[v as usize].as_str()).or_default() += 1;
                    }
                    let w: Vec<String> = where_.iter().map(|(r, n)| format!("{r}:{n}")).collect();
                    let mut start_edges: Vec<u32> = i.edges.iter().map(|e| e.start_edge).collect();
                    start_edges.sort_unstable();
                    start_edges.dedup();
                    let subgraph = set.instances[0].vertices.len() + set.instances[0].edges.len();
                    format!(
                        "{}{}v/{}e ({:.2}) [{}]",
                        if i.mirrored { "M " } else { "" },
                        i.vertices.len(),
                        i.edges.len(),
                        (i.vertices.len() + start_edges.len()) as f64 / subgraph.max(1) as f64,
                        w.join(" ")
                    )
                })
                .collect();
            println!(
                "  set {k} score {:.3}: {}",
                set.score,
                instances.join(" | ")
            );
            if pairs {
                print_pairs(&scene, &index, graph, set);
            }
        }
    }
    Ok(())
}

/// Every instance's vertex pairs as positions relative to the centroid of the first
/// ground-truth group's instance each lies in (x, y; model units).
/// `index` is over the scene's vertices.
fn print_pairs(
    scene: &Scene,
    index: &PointIndex,
    graph: &gisd::features::FeatureGraph,
    set: &matching::InstanceSet,
) {
    let group = &scene.ground_truth.groups[0];
    let centroids: Vec<nalgebra::Point3<f64>> = group
        .instances
        .iter()
        .map(|inst| {
            let sum = inst.iter().fold(nalgebra::Vector3::zeros(), |s, &v| {
                s + scene.positions[v as usize].coords
            });
            (sum / inst.len().max(1) as f64).into()
        })
        .collect();
    let local = |v: u32| {
        let p = graph.vertices[v as usize].position;
        let nb = index.nearest(&p).unwrap().index;
        let k = group
            .instances
            .iter()
            .position(|i| i.binary_search(&nb).is_ok());
        match k {
            Some(k) => format!(
                "{k}({:+.3},{:+.3})",
                p.x - centroids[k].x,
                p.y - centroids[k].y
            ),
            None => format!("-({:+.3},{:+.3})", p.x, p.y),
        }
    };
    for v in 0..graph.vertices.len() as u32 {
        println!(
            "    vertex {v} = {} degree {}",
            local(v),
            graph
                .edges
                .iter()
                .filter(|e| e.from == v || e.to == v)
                .count()
        );
    }
    for (i, inst) in set.instances.iter().enumerate() {
        let list: Vec<String> = inst
            .vertices
            .iter()
            .map(|&(a, b)| format!("{}->{}", local(a), local(b)))
            .collect();
        println!("    instance {i}: {}", list.join(" "));
    }
}

/// The ground-truth region (first group's instances, then distractors) of every feature
/// vertex, by its nearest scene vertex.
/// `index` is over the scene's vertices.
fn regions(scene: &Scene, index: &PointIndex, graph: &gisd::features::FeatureGraph) -> Vec<String> {
    let gt = &scene.ground_truth;
    let mut label: Vec<Option<String>> = vec![None; scene.positions.len()];
    for g in gt.groups.iter().take(1) {
        for (i, inst) in g.instances.iter().enumerate() {
            for &v in inst {
                label[v as usize] = Some(format!("{}{i}", &g.name[..1]));
            }
        }
    }
    for (i, d) in gt.distractors.iter().enumerate() {
        for &v in d {
            label[v as usize] = Some(format!("d{i}"));
        }
    }
    graph
        .vertices
        .iter()
        .map(|v| {
            let nb = index.nearest(&v.position).unwrap().index;
            label[nb as usize].clone().unwrap_or_else(|| "-".into())
        })
        .collect()
}
