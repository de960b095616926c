//! `gisd info FILE`: size, extent, scale and sample count of a mesh or point cloud.

use std::path::PathBuf;

use clap::Args;
use gisd::{Analysis, Stage};
use serde::Serialize;

use crate::{load, CliError, CommonArgs};

#[derive(Debug, Args)]
pub struct InfoArgs {
    /// Mesh or point cloud (.ply, .obj or .off)
    file: PathBuf,
    /// Print a JSON object instead of text
    #[arg(long)]
    json: bool,
}

/// What `gisd info` reports (also its `--json` document).
#[derive(Debug, Serialize)]
struct Info {
    file: String,
    /// `"mesh"` or `"points"`.
    kind: &'static str,
    vertices: usize,
    /// After fan-triangulating polygons.
    triangles: usize,
    bounding_box: BoundingBox,
    /// Length of the bounding-box diagonal.
    diagonal: f64,
    /// ε in model units.
    scale: f64,
    /// True when ε was chosen automatically.
    scale_automatic: bool,
    /// Samples after sampling and resampling at ε.
    samples: usize,
}

#[derive(Debug, Serialize)]
struct BoundingBox {
    min: [f64; 3],
    max: [f64; 3],
}

pub fn run(args: &InfoArgs, common: &CommonArgs) -> Result<(), CliError> {
    let mut analysis = Analysis::new(load(&args.file)?, common.params())?;
    common.run(&mut analysis, Stage::Samples)?;
    let surface = analysis.input();
    let (min, max) = surface.bounding_box();
    let info = Info {
        file: args.file.display().to_string(),
        kind: if surface.is_mesh() { "mesh" } else { "points" },
        vertices: surface.vertex_count(),
        triangles: surface.triangles.len(),
        bounding_box: BoundingBox {
            min: min.coords.into(),
            max: max.coords.into(),
        },
        diagonal: surface.diagonal(),
        scale: analysis.scale(),
        scale_automatic: common.scale.is_none_or(|s| s == 0.0),
        samples: analysis.samples()?.positions.len(),
    };
    if args.json {
        let text = serde_json::to_string_pretty(&info)
            .map_err(|e| gisd::Error::Internal(format!("cannot encode JSON: {e}")))?;
        println!("{text}");
    } else {
        print_text(&info);
    }
    Ok(())
}

fn print_text(info: &Info) {
    let v = |p: [f64; 3]| format!("{:.6} {:.6} {:.6}", p[0], p[1], p[2]);
    let automatic = if info.scale_automatic {
        " (automatic)"
    } else {
        ""
    };
    println!("file       {}", info.file);
    println!("kind       {}", info.kind);
    println!("vertices   {}", info.vertices);
    println!("triangles  {}", info.triangles);
    println!("bbox min   {}", v(info.bounding_box.min));
    println!("bbox max   {}", v(info.bounding_box.max));
    println!("diagonal   {:.6}", info.diagonal);
    println!("scale ε    {:.6}{automatic}", info.scale);
    println!("samples    {}", info.samples);
}
