//! `gisd detect FILE -o result.json [--ply coloured.ply]`: the dense symmetries
//! (`gisd-symmetries/1`), or with `--discrete-only` the discrete ones (graph matching over
//! the feature graph, `gisd-discrete/1`).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use clap::Args;
use gisd::features::FeatureGraph;
use gisd::io::{label_color, write_ply, FileError, PlyOutput, VertexColors};
use gisd::matching::DiscreteSymmetries;
use gisd::output::SymmetryReport;
use gisd::surface::SurfaceInput;
use gisd::{Analysis, Stage};
use serde::Serialize;

use crate::features::kind_name;
use crate::{load, CliError, CommonArgs};

#[derive(Debug, Args)]
pub struct DetectArgs {
    /// Mesh or point cloud (.ply, .obj or .off)
    file: PathBuf,
    /// Stop after the graph matching and write its instance sets
    #[arg(long)]
    discrete_only: bool,
    /// Output JSON: `gisd-symmetries/1` (per symmetry its score and per instance its
    /// vertices, indices into FILE's vertices, mirrored bit and residual), or with
    /// --discrete-only `gisd-discrete/1` (the feature vertices (position, type), then per set
    /// its score and per instance its mirrored bit, vertex correspondences [start-instance
    /// vertex, vertex] and edge correspondences [start edge, edge, reversed])
    #[arg(short, long, value_name = "OUT.json")]
    output: PathBuf,
    /// Also write FILE coloured by instance (one colour per instance of every symmetry,
    /// the first symmetry's instances on top; grey elsewhere)
    #[arg(long, value_name = "OUT.ply", conflicts_with = "discrete_only")]
    ply: Option<PathBuf>,
    /// Write every stage time in `timings_ms` as 0, so that runs with the same input, seed
    /// and options give byte-identical JSON whatever the thread count
    #[arg(long)]
    no_timings: bool,
}

pub fn run(args: &DetectArgs, common: &CommonArgs) -> Result<(), CliError> {
    if !args.discrete_only {
        return run_dense(args, common);
    }
    let input = load(&args.file)?;
    let kind = if input.is_mesh() { "mesh" } else { "points" };
    let vertices = input.vertex_count();
    let mut analysis = Analysis::new(input, common.params())?;
    common.run(&mut analysis, Stage::Matching)?;
    let found = analysis.matches()?;
    let mut discrete = report(&analysis, analysis.features()?, found, vertices, kind);
    if args.no_timings {
        discrete.timings_ms.values_mut().for_each(|t| *t = 0.0);
    }
    write_json(&args.output, &discrete)?;
    common.status(format_args!(
        "wrote {} ({} sets, ε = {:.6})",
        args.output.display(),
        found.sets.len(),
        analysis.scale()
    ));
    Ok(())
}

/// `gisd detect` without `--discrete-only`: the whole pipeline.
fn run_dense(args: &DetectArgs, common: &CommonArgs) -> Result<(), CliError> {
    let input = load(&args.file)?;
    let mut analysis = Analysis::new(input, common.params())?;
    common.run(&mut analysis, Stage::Symmetries)?;
    let mut report = analysis.symmetry_report()?;
    if args.no_timings {
        report.timings_ms.values_mut().for_each(|t| *t = 0.0);
    }
    let text = serde_json::to_vec_pretty(&report).map_err(|e| FileError::InvalidOutput {
        path: args.output.clone(),
        message: e.to_string(),
    })?;
    write_file(&args.output, &text)?;
    let instances: usize = report.symmetries.iter().map(|s| s.instances.len()).sum();
    common.status(format_args!(
        "wrote {} ({} symmetries, {instances} instances, ε = {:.6})",
        args.output.display(),
        report.symmetries.len(),
        analysis.scale()
    ));
    if let Some(path) = &args.ply {
        write_coloured_ply(path, analysis.input(), &report)?;
        common.status(format_args!("wrote {}", path.display()));
    }
    Ok(())
}

/// Writes the input with one colour per detected instance (grey elsewhere); where
/// instances of several symmetries overlap, the earlier (better) symmetry's colour wins.
pub(crate) fn write_coloured_ply(
    path: &Path,
    input: &SurfaceInput,
    report: &SymmetryReport,
) -> Result<(), FileError> {
    const GREY: [u8; 3] = [160, 160, 160];
    let mut colors = vec![GREY; input.vertex_count()];
    let mut coloured = vec![false; input.vertex_count()];
    let instances = report.symmetries.iter().flat_map(|s| &s.instances);
    for (label, inst) in instances.enumerate() {
        for &v in &inst.vertices {
            if let Some(done) = coloured.get_mut(v as usize).filter(|d| !**d) {
                *done = true;
                colors[v as usize] = label_color(label as u32);
            }
        }
    }
    write_ply(
        path,
        &PlyOutput {
            positions: &input.positions,
            normals: input.normals.as_deref(),
            colors: Some(VertexColors::Rgb(&colors)),
            triangles: &input.triangles,
            ..Default::default()
        },
    )
}

/// Value of the `format` key.
const FORMAT: &str = "gisd-discrete/1";

#[derive(Serialize)]
struct Report {
    format: &'static str,
    input: Input,
    scale: f64,
    feature_vertices: Vec<Vertex>,
    sets: Vec<Set>,
    timings_ms: BTreeMap<&'static str, f64>,
}

#[derive(Serialize)]
struct Input {
    vertices: usize,
    kind: &'static str,
}

#[derive(Serialize)]
struct Vertex {
    position: [f64; 3],
    #[serde(rename = "type")]
    kind: &'static str,
}

#[derive(Serialize)]
struct Set {
    score: f64,
    instances: Vec<Instance>,
}

#[derive(Serialize)]
struct Instance {
    mirrored: bool,
    vertices: Vec<[u32; 2]>,
    edges: Vec<(u32, u32, bool)>,
}

/// The JSON document of the matching results.
fn report(
    analysis: &Analysis,
    graph: &FeatureGraph,
    found: &DiscreteSymmetries,
    vertices: usize,
    kind: &'static str,
) -> Report {
    Report {
        format: FORMAT,
        input: Input { vertices, kind },
        scale: analysis.scale(),
        feature_vertices: graph
            .vertices
            .iter()
            .map(|v| Vertex {
                position: v.position.into(),
                kind: kind_name(v.kind),
            })
            .collect(),
        sets: found
            .sets
            .iter()
            .map(|s| Set {
                score: s.score,
                instances: s
                    .instances
                    .iter()
                    .map(|i| Instance {
                        mirrored: i.mirrored,
                        vertices: i.vertices.iter().map(|&(a, b)| [a, b]).collect(),
                        edges: i
                            .edges
                            .iter()
                            .map(|e| (e.start_edge, e.edge, e.reversed))
                            .collect(),
                    })
                    .collect(),
            })
            .collect(),
        timings_ms: analysis
            .timings()
            .iter()
            .map(|(s, t)| (s.name(), t.as_secs_f64() * 1e3))
            .collect(),
    }
}

/// Writes `report` as JSON to `path`.
fn write_json(path: &Path, report: &Report) -> Result<(), FileError> {
    let text = serde_json::to_vec_pretty(report).map_err(|e| FileError::InvalidOutput {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    write_file(path, &text)
}

/// Writes `text` to `path`.
fn write_file(path: &Path, text: &[u8]) -> Result<(), FileError> {
    std::fs::write(path, text).map_err(|source| FileError::Io {
        path: path.to_path_buf(),
        source,
    })
}
