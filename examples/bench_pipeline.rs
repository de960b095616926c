//! Pipeline benchmark over the scene size knob: time per stage and peak memory of every
//! stage the library implements (`pipeline::LAST_IMPLEMENTED_STAGE`), on relief-rigid at
//! 20k, 100k, 500k, 1M and 2M vertices, by default at the automatic ε (twice the sample
//! spacing, so the sample count grows with the vertex count, as for a finer scan).
//!
//!     cargo run --release --example bench_pipeline [-- [--scene NAME] [--scene-scale] SIZES…]
//!
//! (e.g. `-- 20000 100000`). `--scene` picks another scene (e.g. `grid`, the
//! many-instances plate); `--scene-scale` analyses at the scene's own ε (0.004, see
//! `Scene::scale`) instead of the automatic one, so every size resolves the same creases
//! and finds the same symmetries, and the sample count stops growing once the mesh is
//! finer than the resampling (0.25 ε). The `sets`/`inst.` columns count what was found.
//!
//! Each size runs in its own child process (this binary with `--child FILE`) that reads the
//! scene from a PLY file the parent wrote, so the peak resident set (`VmHWM`) is the
//! library's and the file reader's, not the scene generator's. Stage times are wall clock;
//! the CPU column (user + system time of the child, all threads) does not count waiting
//! for a core on a shared machine, and the last column is the CPU cost per vertex relative
//! to the smallest size: 1.0 everywhere is linear growth.

#[path = "common/child.rs"]
mod child;
#[allow(dead_code)]
#[path = "common/resources.rs"]
mod resources;

use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

use gisd::io::read_mesh;
use gisd::pipeline::LAST_IMPLEMENTED_STAGE;
use gisd::scenes::{self, SceneOptions};
use gisd::surface::SurfaceInput;
use gisd::{Analysis, Params, Stage};

/// Default sizes (vertices).
const SIZES: [usize; 5] = [20_000, 100_000, 500_000, 1_000_000, 2_000_000];

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if let Some((file, rest)) = child::child_args(&args) {
        child(file, rest[0].parse().expect("scale"));
        return;
    }
    let mut scene_name = "relief-rigid".to_string();
    let mut scene_scale = false;
    let mut sizes = Vec::new();
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--scene" => scene_name = it.next().expect("a scene name").clone(),
            "--scene-scale" => scene_scale = true,
            n => sizes.push(n.parse().expect("a vertex count")),
        }
    }
    if sizes.is_empty() {
        sizes = SIZES.to_vec();
    }
    println!(
        "{scene_name}, ε {}",
        if scene_scale {
            "of the scene"
        } else {
            "automatic"
        }
    );
    let children = child::Children::new();
    let stages: Vec<Stage> = Stage::ALL
        .iter()
        .copied()
        .filter(|&s| s <= LAST_IMPLEMENTED_STAGE)
        .collect();
    print!("{:>9} {:>8}", "vertices", "samples");
    for s in &stages {
        print!(" {:>11}", format!("{} ms", s.name()));
    }
    println!(
        " {:>9} {:>9} {:>9} {:>6} {:>4} {:>5}",
        "total ms", "CPU ms", "peak MiB", "rel.", "sets", "inst."
    );
    let mut first_per_vertex = None;
    for &n in &sizes {
        let scene = scenes::generate(
            &scene_name,
            &SceneOptions {
                vertices: n,
                seed: 0,
            },
        )
        .expect("scene");
        let vertices = scene.positions.len();
        let scale = if scene_scale { scene.scale } else { 0.0 };
        // Child output: samples, one time per stage (ms), total and CPU time (ms), peak RSS
        // (MiB), symmetry sets and instances.
        let values = children.run(&scene.positions, &scene.triangles, &[scale.to_string()]);
        let (samples, times) = (values[0], &values[1..=stages.len()]);
        let [total, cpu, rss, sets, instances] = [1, 2, 3, 4, 5].map(|k| values[stages.len() + k]);
        let per_vertex = cpu / vertices as f64;
        let rel = per_vertex / *first_per_vertex.get_or_insert(per_vertex);
        print!("{vertices:>9} {samples:>8}");
        for t in times {
            print!(" {t:>11.0}");
        }
        println!(" {total:>9.0} {cpu:>9.0} {rss:>9.0} {rel:>6.2} {sets:>4} {instances:>5}");
    }
}

/// Reads `file`, runs every implemented stage at ε = `scale` (0 = automatic) and prints the sample count,
/// each stage's time, the total and the CPU time in ms, and the peak RSS in MiB.
fn child(file: &Path, scale: f64) {
    let start = Instant::now();
    let mesh = read_mesh(file).expect("read scene");
    let input = SurfaceInput::from_mesh(mesh.positions, mesh.triangles).expect("surface");
    let params = Params {
        scale,
        ..Params::default()
    };
    let mut analysis = Analysis::new(Arc::new(input), params).expect("analysis");
    analysis.run(LAST_IMPLEMENTED_STAGE, None).expect("run");
    let total = start.elapsed().as_secs_f64() * 1e3;
    print!("{}", analysis.samples().expect("samples").positions.len());
    for s in Stage::ALL.iter().filter(|&&s| s <= LAST_IMPLEMENTED_STAGE) {
        let t = analysis
            .timings()
            .get(s)
            .map_or(0.0, |d| d.as_secs_f64() * 1e3);
        print!(" {t:.1}");
    }
    let found = analysis.symmetries().expect("symmetries");
    println!(
        " {total:.1} {:.1} {:.1} {} {}",
        resources::cpu_ms(),
        resources::peak_rss_mib(),
        found.len(),
        found.iter().map(|s| s.dense.instances.len()).sum::<usize>()
    );
}
