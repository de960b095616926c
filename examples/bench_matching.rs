//! Matching time against feature-graph size and trial count.
//!
//! ```text
//! cargo run --release --example bench_matching -- [PRESET] [SCENE:VERTICES...]
//! ```
//!
//! `PRESET` is `generalized` (default), `isometric` or `intrinsic`. Default scenes:
//! `relief-rigid:100000 windows-folded:100000 grid:300000 grid:700000`. For each scene the
//! feature graph is built once; then the matching runs with 16, 64 and 256 trials per set
//! (the machine's default thread pool). Prints one table row per run: graph size, trials,
//! sets found, matching time, and the time relative to the first row (the machine is
//! shared, so compare ratios within one run).

use std::time::Instant;

use gisd::matching;
use gisd::params::{Params, Preset};
use gisd::progress::Progress;
use gisd::scenes::{self, SceneOptions};
use gisd::surface::SurfaceInput;
use gisd::{Analysis, Stage};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let preset = match args.first().map(String::as_str) {
        Some("isometric") => Some(Preset::Isometric),
        Some("intrinsic") => Some(Preset::Intrinsic),
        Some("generalized") => Some(Preset::Generalized),
        _ => None,
    };
    if preset.is_some() {
        args.remove(0);
    }
    let params = Params::preset(preset.unwrap_or(Preset::Generalized));
    if args.is_empty() {
        args = [
            "relief-rigid:100000",
            "windows-folded:100000",
            "grid:300000",
            "grid:700000",
        ]
        .map(String::from)
        .to_vec();
    }
    println!(
        "{:<16} {:>8} {:>9} {:>7} {:>7} {:>6} {:>5} {:>11} {:>7}",
        "scene",
        "vertices",
        "samples",
        "f.verts",
        "f.edges",
        "trials",
        "sets",
        "matching ms",
        "ratio"
    );
    let mut reference = None;
    for arg in &args {
        let (name, vertices) = arg.split_once(':').unwrap_or((arg, "100000"));
        let scene = scenes::generate(
            name,
            &SceneOptions {
                vertices: vertices.parse()?,
                seed: 0,
            },
        )?;
        let input = SurfaceInput::from_mesh(scene.positions.clone(), scene.triangles.clone())?;
        let mut analysis = Analysis::new(std::sync::Arc::new(input), params.clone())?;
        analysis.run(Stage::Features, None)?;
        let graph = analysis.features()?;
        let surface = analysis.samples()?;
        for trials in [16, 64, 256] {
            let opts = matching::MatchingOptions {
                trials,
                ..params.matching.clone()
            };
            let start = Instant::now();
            let found = matching::detect(graph, surface, &opts, 0, &mut Progress::none())?;
            let ms = start.elapsed().as_secs_f64() * 1e3;
            let ratio = ms / *reference.get_or_insert(ms);
            println!(
                "{:<16} {:>8} {:>9} {:>7} {:>7} {:>6} {:>5} {:>11.1} {:>7.2}",
                name,
                scene.positions.len(),
                surface.len(),
                graph.vertices.len(),
                graph.edges.len(),
                trials,
                found.sets.len(),
                ms,
                ratio
            );
        }
    }
    Ok(())
}
