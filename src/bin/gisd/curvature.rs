//! `gisd curvature FILE -o OUT.ply|OUT.csv`: per-vertex MLS curvature.

use std::path::{Path, PathBuf};

use clap::{Args, ValueEnum};
use gisd::curvature::Curvature;
use gisd::io::{write_curvature_csv, write_ply, PlyOutput, ScalarProperty, ScalarValues};
use gisd::surface::SurfaceInput;
use gisd::{Analysis, Stage};

use crate::{is_csv_output, load, CliError, CommonArgs};

#[derive(Debug, Args)]
pub struct CurvatureArgs {
    /// Mesh or point cloud (.ply, .obj or .off)
    file: PathBuf,
    /// Output: .ply (the input with per-vertex properties k1, k2, gaussian, crease, quality
    /// and the fitted normals) or .csv (one row per input vertex)
    #[arg(short, long, value_name = "OUT")]
    output: PathBuf,
    /// Which value the PLY's `quality` property repeats (MeshLab colours by quality)
    #[arg(long, value_enum, default_value_t = Quality::K1)]
    quality: Quality,
}

/// A per-vertex curvature value (also: the one written as PLY `quality`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Quality {
    /// Principal curvature of largest magnitude
    K1,
    /// The other principal curvature
    K2,
    /// Gaussian curvature
    Gaussian,
    /// Crease measure
    Crease,
    /// Mean curvature (k1 + k2) / 2
    Mean,
}

impl Quality {
    /// The values written as PLY properties of their own, in this order.
    pub const PROPERTIES: [Quality; 4] =
        [Quality::K1, Quality::K2, Quality::Gaussian, Quality::Crease];

    /// Property name.
    pub fn name(self) -> &'static str {
        match self {
            Quality::K1 => "k1",
            Quality::K2 => "k2",
            Quality::Gaussian => "gaussian",
            Quality::Crease => "crease",
            Quality::Mean => "mean",
        }
    }

    /// The value at `c`.
    pub fn of(self, c: &Curvature) -> f64 {
        match self {
            Quality::K1 => c.k1,
            Quality::K2 => c.k2,
            Quality::Gaussian => c.gaussian,
            Quality::Crease => c.crease,
            Quality::Mean => 0.5 * (c.k1 + c.k2),
        }
    }
}

pub fn run(args: &CurvatureArgs, common: &CommonArgs) -> Result<(), CliError> {
    let csv = is_csv_output(&args.output)?;
    // Per-vertex curvature is a local measure: its automatic ε follows the input's
    // resolution alone (as jet fitting over a fixed neighbour count), however many samples
    // that gives; the symmetry stages' sample budget does not apply.
    let mut params = common.params();
    params.sampling.auto_max_samples = 0;
    let mut analysis = Analysis::new(load(&args.file)?, params)?;
    common.run(&mut analysis, Stage::Curvature)?;
    let values = &analysis.curvature()?.vertices;
    if csv {
        write_curvature_csv(&args.output, values)?;
    } else {
        write_curvature_ply(&args.output, analysis.input(), values, args.quality)?;
    }
    common.status(format_args!(
        "wrote {} ({} vertices, ε = {:.6})",
        args.output.display(),
        values.len(),
        analysis.scale()
    ));
    Ok(())
}

/// Writes `surface` (vertices, triangles) with one curvature per vertex: the fitted normals
/// and the properties k1, k2, gaussian, crease and quality, as single-precision floats.
pub fn write_curvature_ply(
    path: &Path,
    surface: &SurfaceInput,
    values: &[Curvature],
    quality: Quality,
) -> Result<(), CliError> {
    let column = |q: Quality| -> Vec<f32> { values.iter().map(|c| q.of(c) as f32).collect() };
    let mut columns: Vec<(&str, Vec<f32>)> = Quality::PROPERTIES
        .iter()
        .map(|&q| (q.name(), column(q)))
        .collect();
    columns.push(("quality", column(quality)));
    let scalars: Vec<ScalarProperty> = columns
        .iter()
        .map(|(name, v)| ScalarProperty {
            name,
            values: ScalarValues::Float(v),
        })
        .collect();
    let normals: Vec<_> = values.iter().map(|c| c.normal).collect();
    let out = PlyOutput {
        positions: &surface.positions,
        normals: Some(&normals),
        scalars: &scalars,
        triangles: &surface.triangles,
        ..Default::default()
    };
    write_ply(path, &out)?;
    Ok(())
}
