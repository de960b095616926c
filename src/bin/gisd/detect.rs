//! `gisd detect FILE --discrete-only -o result.json`: the discrete symmetries (graph
//! matching over the feature graph).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use clap::Args;
use gisd::features::FeatureGraph;
use gisd::io::FileError;
use gisd::matching::DiscreteSymmetries;
use gisd::{Analysis, Stage};
use serde::Serialize;

use crate::features::kind_name;
use crate::{load, CliError, CommonArgs};

#[derive(Debug, Args)]
pub struct DetectArgs {
    /// Mesh or point cloud (.ply, .obj or .off)
    file: PathBuf,
    /// Stop after the graph matching and write its instance sets (required: the dense
    /// stage is not available yet)
    #[arg(long)]
    discrete_only: bool,
    /// Output JSON (`gisd-discrete/1`): the feature vertices (position, type), then per set
    /// its score and per instance its mirrored bit, vertex correspondences [start-instance
    /// vertex, vertex] and edge correspondences [start edge, edge, reversed]
    #[arg(short, long, value_name = "OUT.json")]
    output: PathBuf,
}

pub fn run(args: &DetectArgs, common: &CommonArgs) -> Result<(), CliError> {
    if !args.discrete_only {
        return Err(CliError::Usage(
            "dense symmetries are not available yet: pass --discrete-only".to_string(),
        ));
    }
    let input = load(&args.file)?;
    let kind = if input.is_mesh() { "mesh" } else { "points" };
    let vertices = input.vertex_count();
    let mut analysis = Analysis::new(input, common.params())?;
    common.run(&mut analysis, Stage::Matching)?;
    let found = analysis.matches()?;
    write_json(
        &args.output,
        &report(&analysis, analysis.features()?, found, vertices, kind),
    )?;
    common.status(format_args!(
        "wrote {} ({} sets, ε = {:.6})",
        args.output.display(),
        found.sets.len(),
        analysis.scale()
    ));
    Ok(())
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
    std::fs::write(path, text).map_err(|source| FileError::Io {
        path: path.to_path_buf(),
        source,
    })
}
