//! `gisd scene NAME -o FILE.ply --gt FILE.gt.json`: a synthetic scene with ground truth.

use std::path::PathBuf;

use clap::builder::PossibleValuesParser;
use clap::Args;
use gisd::io::{write_ply, FileError, PlyOutput};
use gisd::scenes::{self, SceneOptions, SCENE_NAMES};

use crate::{extension, CliError, CommonArgs};

#[derive(Debug, Args)]
pub struct SceneArgs {
    /// Scene to generate
    #[arg(value_parser = PossibleValuesParser::new(SCENE_NAMES.iter().copied()))]
    name: String,
    /// Output mesh or point cloud (.ply, binary, with normals)
    #[arg(short, long, value_name = "FILE.ply")]
    output: PathBuf,
    /// Output ground truth (JSON: groups of instances as vertex indices into the PLY)
    #[arg(long, value_name = "FILE.gt.json")]
    gt: PathBuf,
    /// Number of vertices (20 000 to 2 000 000)
    #[arg(long, default_value_t = SceneOptions::default().vertices, value_name = "N")]
    vertices: usize,
}

pub fn run(args: &SceneArgs, common: &CommonArgs) -> Result<(), CliError> {
    if extension(&args.output).as_deref() != Some("ply") {
        return Err(CliError::Usage(format!(
            "{}: the scene output must end in .ply",
            args.output.display()
        )));
    }
    let opts = SceneOptions {
        vertices: args.vertices,
        seed: common.seed,
    };
    let scene = scenes::generate(&args.name, &opts)?;
    let out = PlyOutput {
        positions: &scene.positions,
        normals: Some(&scene.normals),
        triangles: &scene.triangles,
        ..Default::default()
    };
    write_ply(&args.output, &out)?;
    std::fs::write(&args.gt, scene.ground_truth.to_json()).map_err(|e| FileError::Io {
        path: args.gt.clone(),
        source: e,
    })?;
    common.status(format_args!(
        "wrote {} ({} vertices, {} triangles) and {}; analyse with --scale {}",
        args.output.display(),
        scene.positions.len(),
        scene.triangles.len(),
        args.gt.display(),
        scene.scale
    ));
    Ok(())
}
