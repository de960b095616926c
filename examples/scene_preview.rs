//! Writes a scene as an ASCII PLY coloured by ground truth, to look at in MeshLab.
//!
//! ```text
//! cargo run --release --example scene_preview -- relief-bent out.ply [VERTICES] [SEED]
//! ```
//!
//! Colours: grey background, one hue per instance of the first group (landmark vertices in
//! white), dark red distractors. Point-cloud variants are written without faces.

use std::fs::File;
use std::io::{BufWriter, Write};

use gisd::scenes::{self, SceneOptions};

/// Distinct colours for instances, cycled.
const PALETTE: [[u8; 3]; 8] = [
    [230, 25, 75],
    [60, 180, 75],
    [0, 130, 200],
    [245, 130, 48],
    [145, 30, 180],
    [70, 240, 240],
    [240, 50, 230],
    [210, 245, 60],
];

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (Some(name), Some(path)) = (args.first(), args.get(1)) else {
        eprintln!(
            "usage: scene_preview NAME OUT.ply [VERTICES] [SEED]\nscenes: {}",
            scenes::SCENE_NAMES.join(", ")
        );
        std::process::exit(2);
    };
    let mut opts = SceneOptions::default();
    if let Some(v) = args.get(2) {
        opts.vertices = v.parse()?;
    }
    if let Some(s) = args.get(3) {
        opts.seed = s.parse()?;
    }
    let start = std::time::Instant::now();
    let scene = scenes::generate(name, &opts)?;
    let generated = start.elapsed();

    let mut colour = vec![[128u8, 128, 128]; scene.positions.len()];
    for d in &scene.ground_truth.distractors {
        for &v in d {
            colour[v as usize] = [110, 20, 20];
        }
    }
    if let Some(group) = scene.ground_truth.groups.first() {
        for (k, inst) in group.instances.iter().enumerate() {
            for &v in inst {
                colour[v as usize] = PALETTE[k % PALETTE.len()];
            }
        }
        for &v in scene.landmarks[0].iter().flatten() {
            colour[v as usize] = [255, 255, 255];
        }
    }

    let mut out = BufWriter::new(File::create(path)?);
    writeln!(out, "ply\nformat ascii 1.0")?;
    writeln!(out, "element vertex {}", scene.positions.len())?;
    writeln!(out, "property float x\nproperty float y\nproperty float z")?;
    writeln!(
        out,
        "property float nx\nproperty float ny\nproperty float nz"
    )?;
    writeln!(
        out,
        "property uchar red\nproperty uchar green\nproperty uchar blue"
    )?;
    writeln!(out, "element face {}", scene.triangles.len())?;
    writeln!(out, "property list uchar int vertex_indices\nend_header")?;
    for ((p, n), c) in scene.positions.iter().zip(&scene.normals).zip(&colour) {
        writeln!(
            out,
            "{} {} {} {} {} {} {} {} {}",
            p.x, p.y, p.z, n.x, n.y, n.z, c[0], c[1], c[2]
        )?;
    }
    for t in &scene.triangles {
        writeln!(out, "3 {} {} {}", t[0], t[1], t[2])?;
    }
    out.flush()?;
    eprintln!(
        "{}: generated in {:.2?}, {} vertices, {} triangles, spacing {:.5}, groups {:?}",
        scene.name,
        generated,
        scene.positions.len(),
        scene.triangles.len(),
        scene.spacing,
        scene
            .ground_truth
            .groups
            .iter()
            .map(|g| (g.name.as_str(), g.instances.len()))
            .collect::<Vec<_>>()
    );
    Ok(())
}
