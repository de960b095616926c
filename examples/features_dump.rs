//! Prints feature-graph statistics per scene, for tuning the feature options.
//!
//! ```text
//! cargo run --release --example features_dump -- [VERTICES] [CREASE_THRESHOLD] [OPTION=VALUE...] [SCENE...]
//! ```
//!
//! Options: `seed_factor` (crease_seed_factor), `bridge` (bridge_distance), `sphere`
//! (sphere_radius), `shrink` (shrink_radius), `iterations`, `gap` (gap_extension), `spur`
//! (min_spur_length), `gauss` (gaussian_threshold), `scale` (multiplier of the automatic ε),
//! `scales` (the features' own multipliers, comma-separated), `noise` (max_relative_noise),
//! `noise_scale` (max_noise_scale), `seed` (sampling seed), `scene_seed` (the scene's noise; `eval_scenes --seeds S` sets both to S), `crease_angle` (sampling's
//! `crease_angle_degrees`; 0 = flat-triangle sampling), `vertex_samples` (1: sampling's
//! `mesh_vertex_samples`), `scene_eps` (1 = the scene's own ε,
//! as `eval_scenes` and the scene tests use, instead of the automatic one), `smoothing`
//! (sampling's smoothing window; 0 = off), `outliers` (sampling's outlier threshold; 0 =
//! off).
//!
//! For each scene: sample count, ε, the measured noise σ̂ (in ε; "smoothed" when the sampling
//! smoothed the input), the crease measure's quantiles, line points, vertex and edge counts
//! by kind, the vertex-degree histogram, and for every ground-truth instance and distractor
//! the feature vertices inside it (degree multiset) and its edges' lengths (model units,
//! sorted), for the extrinsic and the intrinsic graph; then, for the extrinsic graph, every
//! instance's feature vertices as degree@(motif coordinates).

use gisd::curvature::{self, CurvatureOptions};
use gisd::features::{self, FeatureGraph, FeatureOptions, VertexKind};
use gisd::progress::Progress;
use gisd::scenes::{self, Scene, SceneOptions};
use gisd::spatial::PointIndex;
use gisd::surface::{self, SamplingOptions, SurfaceInput};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let vertices = args.first().map_or(Ok(40_000), |v| v.parse())?;
    let mut opts = FeatureOptions::default();
    if let Some(t) = args.get(1) {
        opts.crease_threshold = t.parse()?;
    }
    let mut scale_factor = 1.0;
    let mut seed = 0;
    let mut scene_seed = 0;
    let mut scene_eps = false;
    let mut sampling = SamplingOptions::default();
    let mut names: Vec<&str> = Vec::new();
    for arg in args.iter().skip(2) {
        match arg.split_once('=') {
            Some(("seed_factor", v)) => opts.crease_seed_factor = v.parse()?,
            Some(("bridge", v)) => opts.bridge_distance = v.parse()?,
            Some(("sphere", v)) => opts.sphere_radius = v.parse()?,
            Some(("shrink", v)) => opts.shrink_radius = v.parse()?,
            Some(("iterations", v)) => opts.shrink_iterations = v.parse()?,
            Some(("gap", v)) => opts.gap_extension = v.parse()?,
            Some(("spur", v)) => opts.min_spur_length = v.parse()?,
            Some(("gauss", v)) => opts.gaussian_threshold = v.parse()?,
            Some(("scale", v)) => scale_factor = v.parse()?,
            Some(("scales", v)) => {
                opts.scales = v.split(',').map(str::parse).collect::<Result<_, _>>()?
            }
            Some(("noise", v)) => opts.max_relative_noise = v.parse()?,
            Some(("noise_scale", v)) => opts.max_noise_scale = v.parse()?,
            Some(("seed", v)) => seed = v.parse()?,
            Some(("scene_seed", v)) => scene_seed = v.parse()?,
            Some(("crease_angle", v)) => sampling.crease_angle_degrees = v.parse()?,
            Some(("vertex_samples", v)) => sampling.mesh_vertex_samples = v == "1",
            Some(("scene_eps", v)) => scene_eps = v == "1",
            Some(("smoothing", v)) => sampling.smoothing.window = v.parse()?,
            Some(("outliers", v)) => sampling.outliers.threshold = v.parse()?,
            Some((k, _)) => return Err(format!("unknown option {k}").into()),
            None => names.push(arg),
        }
    }
    let names: Vec<&str> = if !names.is_empty() {
        names
    } else {
        vec![
            "relief-rigid",
            "relief-bent",
            "relief-general",
            "windows-folded",
            "windows-general",
        ]
    };
    let scene_opts = SceneOptions {
        vertices,
        seed: scene_seed,
    };
    for name in names {
        let scene = scenes::generate(name, &scene_opts)?;
        let input = if scene.is_point_cloud() {
            SurfaceInput::from_points(scene.positions.clone(), Some(scene.normals.clone()))?
        } else {
            SurfaceInput::from_mesh(scene.positions.clone(), scene.triangles.clone())?
        };
        let eps = if scene_eps {
            scene.scale
        } else {
            surface::auto_scale(&input, &sampling)
        };
        let scale = eps * scale_factor;
        let start = std::time::Instant::now();
        let s = surface::sample(&input, scale, seed, &sampling, &mut Progress::none())?;
        let k = curvature::estimate(
            &s.positions,
            &s.normals,
            scale,
            &CurvatureOptions::default(),
            &mut Progress::none(),
        )?;
        let before = start.elapsed();
        let mut crease: Vec<f64> = k.iter().map(|c| c.crease).collect();
        crease.sort_by(f64::total_cmp);
        let quantile = |q: f64| crease[((crease.len() - 1) as f64 * q) as usize];
        println!(
            "  crease measure quantiles 0.5 / 0.75 / 0.9 / 0.99: {:.3} / {:.3} / {:.3} / {:.3}",
            quantile(0.5),
            quantile(0.75),
            quantile(0.9),
            quantile(0.99)
        );
        let t = std::time::Instant::now();
        let ext = features::extrinsic(&s, &k, &opts, &mut Progress::none())?;
        let t_ext = t.elapsed();
        let t = std::time::Instant::now();
        let int = features::intrinsic(&s, &k, &opts, &mut Progress::none())?;
        let t_int = t.elapsed();
        println!(
            "== {name}: {} samples, eps {scale:.5}, noise {:.3} eps{}, sampling+curvature \
             {:.2?}, extrinsic {t_ext:.2?}, intrinsic {t_int:.2?}",
            s.len(),
            s.noise / scale,
            if s.smoothed { " (smoothed)" } else { "" },
            before
        );
        report("extrinsic", &scene, &ext);
        report("intrinsic", &scene, &int);
    }
    Ok(())
}

/// Prints the statistics of `graph` on `scene`.
fn report(label: &str, scene: &Scene, graph: &FeatureGraph) {
    let adjacency = graph.adjacency();
    let count = |kind| graph.vertices.iter().filter(|v| v.kind == kind).count();
    let mut histogram = [0usize; 8];
    for v in 0..graph.vertices.len() {
        histogram[adjacency.degree(v as u32).min(7)] += 1;
    }
    println!(
        "  {label}: {} line points, {} vertices ({} crossings, {} dead ends, {} peaks), {} \
         edges, degree histogram 0..7+ {:?}",
        graph.line_points.len(),
        graph.vertices.len(),
        count(VertexKind::Crossing),
        count(VertexKind::DeadEnd),
        count(VertexKind::Peak),
        graph.edges.len(),
        histogram
    );
    // Region of every scene vertex: instance k of the first group, or distractor d.
    let mut region = vec![None; scene.positions.len()];
    let mut names = Vec::new();
    if let Some(group) = scene.ground_truth.groups.first() {
        for (k, inst) in group.instances.iter().enumerate() {
            for &v in inst {
                region[v as usize] = Some(names.len());
            }
            names.push(format!("{} {k}", group.name));
        }
    }
    for (d, dis) in scene.ground_truth.distractors.iter().enumerate() {
        for &v in dis {
            region[v as usize] = Some(names.len());
        }
        names.push(format!("distractor {d}"));
    }
    let index = PointIndex::new(&scene.positions);
    let vertex_region: Vec<Option<usize>> = graph
        .vertices
        .iter()
        .map(|v| {
            index
                .nearest(&v.position)
                .and_then(|nb| region[nb.index as usize])
        })
        .collect();
    for (r, name) in names.iter().enumerate() {
        let mut degrees: Vec<usize> = (0..graph.vertices.len())
            .filter(|&v| vertex_region[v] == Some(r))
            .map(|v| adjacency.degree(v as u32))
            .collect();
        degrees.sort_unstable();
        let mut lengths: Vec<f64> = graph
            .edges
            .iter()
            .filter(|e| {
                vertex_region[e.from as usize] == Some(r) && vertex_region[e.to as usize] == Some(r)
            })
            .map(|e| e.length)
            .collect();
        lengths.sort_by(f64::total_cmp);
        let lengths: Vec<String> = lengths.iter().map(|l| format!("{l:.3}")).collect();
        println!(
            "    {name}: {} vertices, degrees {degrees:?}, {} edges [{}]",
            degrees.len(),
            lengths.len(),
            lengths.join(" ")
        );
    }
    if label == "extrinsic" {
        print_motif_vertices(scene, graph, &index);
    }
}

/// Prints, per instance of the scene's first group, the feature vertices inside it as
/// (degree, motif coordinates), sorted along the motif's first axis: the same material
/// junction has the same coordinates in every instance.
fn print_motif_vertices(scene: &Scene, graph: &FeatureGraph, index: &PointIndex) {
    let adjacency = graph.adjacency();
    let Some(group) = scene.ground_truth.groups.first() else {
        return;
    };
    for k in 0..group.instances.len() as u32 {
        let mut found: Vec<(usize, [f64; 2])> = graph
            .vertices
            .iter()
            .enumerate()
            .filter_map(|(v, vertex)| {
                let nb = index.nearest(&vertex.position)?;
                let mp = scene.motif_uv[nb.index as usize]?;
                (mp.instance == k).then(|| (adjacency.degree(v as u32), mp.uv))
            })
            .collect();
        found.sort_by(|a, b| a.1[0].total_cmp(&b.1[0]));
        let list: Vec<String> = found
            .iter()
            .map(|(d, uv)| format!("{d}@({:.3},{:.3})", uv[0], uv[1]))
            .collect();
        println!("    {} {k} motif vertices: {}", group.name, list.join(" "));
    }
}
