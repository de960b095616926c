//! Feature-graph vertex counts of one mesh over sampling seeds, clean and with noise along
//! the normals, for checking the graph's stability (issue 5's fandisk test).
//!
//! ```text
//! cargo run --release --example mesh_features -- FILE [OPTION=VALUE...]
//! ```
//!
//! Options: `seeds` (sampling seeds `a..b`, default `0..10`), `threshold`
//! (crease_threshold, default 0.1), `scale` (multiplier of the automatic ε), `noise` (σ of
//! the normal noise as a fraction of the bounding-box diagonal, default 0.001; 0 = clean
//! only), `sphere` (sphere_radius), `merge` (crossing_merge), `bridge` (bridge_distance), `seed_factor` (crease_seed_factor),
//! `spur` (min_spur_length), `clean` (sampling's clean_meshes: 0 never, 1 always, 2 when
//! noisy, the default), `noise_level` (smoothing's noise_level), `window`
//! (smoothing's window), `verbose` (1 = every vertex with its kind and degree), `dump`
//! (a file that receives `LABEL SEED v|p KIND X Y Z` lines: every vertex and polyline point).

#[path = "../tests/common/mesh_noise.rs"]
mod mesh_noise;

use gisd::curvature::{self, CurvatureOptions};
use gisd::features::{self, FeatureOptions};
use gisd::progress::Progress;
use gisd::surface::{self, MeshCleaning, SamplingOptions, SurfaceInput};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let path = args
        .first()
        .ok_or("usage: mesh_features FILE [OPTION=VALUE...]")?;
    let mut opts = FeatureOptions {
        crease_threshold: 0.1,
        ..Default::default()
    };
    let (mut seeds, mut scale_factor, mut noise, mut verbose) = (0..10u64, 1.0, 1e-3, false);
    let mut sampling = SamplingOptions::default();
    let mut dump: Option<std::io::BufWriter<std::fs::File>> = None;
    for arg in &args[1..] {
        match arg.split_once('=') {
            Some(("seeds", v)) => {
                let (a, b) = v.split_once("..").ok_or("seeds=a..b")?;
                seeds = a.parse()?..b.parse()?;
            }
            Some(("threshold", v)) => opts.crease_threshold = v.parse()?,
            Some(("scale", v)) => scale_factor = v.parse()?,
            Some(("noise", v)) => noise = v.parse()?,
            Some(("sphere", v)) => opts.sphere_radius = v.parse()?,
            Some(("merge", v)) => opts.crossing_merge = v.parse()?,
            Some(("seed_factor", v)) => opts.crease_seed_factor = v.parse()?,
            Some(("bridge", v)) => opts.bridge_distance = v.parse()?,
            Some(("spur", v)) => opts.min_spur_length = v.parse()?,
            Some(("clean", v)) => {
                sampling.clean_meshes = match v {
                    "0" => MeshCleaning::Never,
                    "1" => MeshCleaning::Always,
                    _ => MeshCleaning::WhenNoisy,
                }
            }
            Some(("noise_level", v)) => sampling.smoothing.noise_level = v.parse()?,
            Some(("window", v)) => sampling.smoothing.window = v.parse()?,
            Some(("verbose", v)) => verbose = v == "1",
            Some(("dump", v)) => dump = Some(std::io::BufWriter::new(std::fs::File::create(v)?)),
            _ => return Err(format!("unknown option {arg}").into()),
        }
    }
    let mesh = gisd::io::read_mesh(std::path::Path::new(path))?;
    let input = SurfaceInput::from_mesh(mesh.positions, mesh.triangles)?;
    let scale = surface::auto_scale(&input, &sampling) * scale_factor;
    let mut inputs = vec![("clean", input.clone())];
    if noise > 0.0 {
        inputs.push(("noisy", mesh_noise::with_normal_noise(&input, noise, 11)));
    }
    println!("{path}: eps {scale:.5}");
    for (label, input) in &inputs {
        let mut counts = Vec::new();
        for seed in seeds.clone() {
            let s = surface::sample(input, scale, seed, &sampling, &mut Progress::none())?;
            let k = curvature::estimate(
                &s.positions,
                &s.normals,
                scale,
                &CurvatureOptions::default(),
                &mut Progress::none(),
            )?;
            let g = features::extrinsic(&s, &k, &opts, &mut Progress::none())?;
            counts.push(g.vertices.len());
            if let Some(out) = dump.as_mut() {
                use std::io::Write;
                for v in &g.vertices {
                    let p = v.position;
                    writeln!(out, "{label} {seed} v {:?} {} {} {}", v.kind, p.x, p.y, p.z)?;
                }
                for p in g.edges.iter().flat_map(|e| &e.polyline) {
                    writeln!(out, "{label} {seed} p line {} {} {}", p.x, p.y, p.z)?;
                }
            }
            if verbose {
                let adjacency = g.adjacency();
                println!("  {label} seed {seed}: {} vertices", g.vertices.len());
                for (i, v) in g.vertices.iter().enumerate() {
                    let p = v.position / scale;
                    println!(
                        "    {i}: {:?} degree {} at ({:.1}, {:.1}, {:.1}) eps",
                        v.kind,
                        adjacency.degree(i as u32),
                        p.x,
                        p.y,
                        p.z
                    );
                }
            }
        }
        println!("  {label}: vertex counts over seeds {seeds:?}: {counts:?}");
    }
    Ok(())
}
