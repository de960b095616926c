//! `gisd demo`: the pipeline on an embedded scene, with a summary table.
//!
//! The demo runs every stage the library implements on a generated scene and reports
//! what each produced; a stage's report and output files are added here as it lands.

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use clap::builder::PossibleValuesParser;
use clap::Args;
use gisd::curvature::Curvature;
use gisd::evaluation::evaluate;
use gisd::pipeline::LAST_IMPLEMENTED_STAGE;
use gisd::scenes::{self, Scene, SceneOptions, SCENE_NAMES};
use gisd::surface::SurfaceInput;
use gisd::{Analysis, Stage};

use crate::curvature::{write_curvature_ply, Quality};
use crate::detect::write_coloured_ply;
use crate::features::{kind_name, write_graph_ply};
use crate::{output_path, CliError, CommonArgs};

#[derive(Debug, Args)]
pub struct DemoArgs {
    /// Directory for the output files [default: the current directory]
    #[arg(long, value_name = "DIR")]
    out_dir: Option<PathBuf>,
    /// Scene to run on
    #[arg(long, default_value = "relief-rigid",
          value_parser = PossibleValuesParser::new(SCENE_NAMES.iter().copied()))]
    scene: String,
    /// Number of scene vertices (20 000 to 2 000 000); the scenes resolve their ridges from
    /// about 100 000 on
    #[arg(long, default_value_t = 100_000, value_name = "N")]
    vertices: usize,
}

pub fn run(args: &DemoArgs, common: &CommonArgs) -> Result<(), CliError> {
    let opts = SceneOptions {
        vertices: args.vertices,
        seed: common.seed,
    };
    let scene = scenes::generate(&args.scene, &opts)?;
    print_scene(&scene, common.seed);
    let surface = if scene.is_point_cloud() {
        SurfaceInput::from_points(scene.positions.clone(), Some(scene.normals.clone()))?
    } else {
        SurfaceInput::from_mesh(scene.positions.clone(), scene.triangles.clone())?
    };
    // Without --scale, the scene's own ε (at which its creases are resolved).
    let mut params = common.params();
    let given = common.scale.is_some_and(|s| s != 0.0);
    if !given {
        params.scale = scene.scale;
    }
    let mut analysis = Analysis::new(Arc::new(surface), params)?;
    common.run(&mut analysis, LAST_IMPLEMENTED_STAGE)?;

    let automatic = if given { "" } else { " (the scene's)" };
    println!("scale ε     {:.6}{automatic}", analysis.scale());
    println!("samples     {}", analysis.samples()?.positions.len());
    println!();
    println!("{:<12} {:>10}", "stage", "time");
    for (stage, time) in analysis.timings() {
        println!("{:<12} {:>10}", stage.name(), format_ms(*time));
    }

    if analysis.has_run(Stage::Curvature) {
        let values = &analysis.curvature()?.vertices;
        println!();
        print_curvature_stats(values);
        let path = output_path(args.out_dir.as_deref(), "demo-curvature.ply");
        write_curvature_ply(&path, analysis.input(), values, Quality::K1)?;
        println!();
        println!("wrote {}", path.display());
    }
    if analysis.has_run(Stage::Features) {
        let graph = analysis.features()?;
        let mut kinds = std::collections::BTreeMap::new();
        for v in &graph.vertices {
            *kinds.entry(kind_name(v.kind)).or_insert(0usize) += 1;
        }
        let kinds: Vec<String> = kinds.iter().map(|(k, n)| format!("{n} {k}")).collect();
        println!();
        println!(
            "features    {} vertices ({}), {} edges",
            graph.vertices.len(),
            kinds.join(", "),
            graph.edges.len()
        );
        let path = output_path(args.out_dir.as_deref(), "demo-features.ply");
        write_graph_ply(&path, graph)?;
        println!("wrote {}", path.display());
    }
    if analysis.has_run(Stage::Symmetries) {
        let report = analysis.symmetry_report()?;
        let instances: usize = report.symmetries.iter().map(|s| s.instances.len()).sum();
        println!();
        println!(
            "symmetries  {} sets, {instances} instances; against the scene's ground truth:",
            report.symmetries.len()
        );
        print!("{}", evaluate(&scene.ground_truth, &report));
        let path = output_path(args.out_dir.as_deref(), "demo-symmetries.ply");
        write_coloured_ply(&path, analysis.input(), &report)?;
        println!("wrote {} (one colour per instance)", path.display());
    }
    Ok(())
}

fn print_scene(scene: &Scene, seed: u64) {
    println!(
        "scene       {} (seed {seed}): {} vertices, {} triangles",
        scene.name,
        scene.positions.len(),
        scene.triangles.len()
    );
    let truth = &scene.ground_truth;
    let groups: Vec<String> = truth
        .groups
        .iter()
        .map(|g| format!("{} ({}, {} instances)", g.name, g.kind, g.instances.len()))
        .collect();
    println!(
        "truth       {}; {} distractors",
        groups.join(", "),
        truth.distractors.len()
    );
}

fn format_ms(d: Duration) -> String {
    format!("{:.1} ms", d.as_secs_f64() * 1e3)
}

/// Minimum, median, maximum and mean of each per-vertex curvature value.
fn print_curvature_stats(values: &[Curvature]) {
    println!(
        "{:<12} {:>12} {:>12} {:>12} {:>12}",
        "per vertex", "min", "median", "max", "mean"
    );
    for q in Quality::PROPERTIES {
        let mut v: Vec<f64> = values
            .iter()
            .map(|c| q.of(c))
            .filter(|x| x.is_finite())
            .collect();
        if v.is_empty() {
            continue;
        }
        v.sort_by(f64::total_cmp);
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        // `+ 0.0` turns -0 into 0 for printing.
        let [lo, median, hi] = [v[0], v[v.len() / 2], v[v.len() - 1]].map(|x| x + 0.0);
        println!(
            "{:<12} {lo:>12.4e} {median:>12.4e} {hi:>12.4e} {mean:>12.4e}",
            q.name()
        );
    }
}
