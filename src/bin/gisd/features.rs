//! `gisd features FILE -o lines.ply [--json graph.json]`: the feature graph.

use std::path::{Path, PathBuf};

use clap::Args;
use gisd::features::{FeatureGraph, VertexKind};
use gisd::io::{
    label_color, write_ply, FileError, PlyOutput, ScalarProperty, ScalarValues, VertexColors,
};
use gisd::{Analysis, Stage};
use nalgebra::Point3;
use serde::Serialize;

use crate::{extension, load, CliError, CommonArgs};

#[derive(Debug, Args)]
pub struct FeaturesArgs {
    /// Mesh or point cloud (.ply, .obj or .off)
    file: PathBuf,
    /// Output .ply point cloud: the points of every edge's polyline (grey, `kind` −1,
    /// `edge` = its edge index) and the graph vertices coloured by type (`kind` 0 crossing,
    /// 1 dead end, 2 peak; `edge` −1)
    #[arg(short, long, value_name = "OUT.ply")]
    output: PathBuf,
    /// Also write the graph as JSON: vertices (position, type, sign) and edges (from, to,
    /// length, curvature, end tangents, polyline), lengths in model units
    #[arg(long, value_name = "FILE")]
    json: Option<PathBuf>,
}

pub fn run(args: &FeaturesArgs, common: &CommonArgs) -> Result<(), CliError> {
    if extension(&args.output).as_deref() != Some("ply") {
        return Err(CliError::Usage(format!(
            "{}: the output must end in .ply",
            args.output.display()
        )));
    }
    let mut analysis = Analysis::new(load(&args.file)?, common.params())?;
    common.run(&mut analysis, Stage::Features)?;
    let graph = analysis.features()?;
    write_graph_ply(&args.output, graph)?;
    if let Some(path) = &args.json {
        write_graph_json(path, graph)?;
    }
    common.status(format_args!(
        "wrote {} ({} vertices, {} edges, ε = {:.6})",
        args.output.display(),
        graph.vertices.len(),
        graph.edges.len(),
        analysis.scale()
    ));
    Ok(())
}

/// The C API's number of a vertex kind (`gisd_feature_kind`), also the PLY `kind` value.
fn kind_code(kind: VertexKind) -> u32 {
    match kind {
        VertexKind::Crossing => 0,
        VertexKind::DeadEnd => 1,
        VertexKind::Peak => 2,
    }
}

/// The JSON name of a vertex kind.
pub fn kind_name(kind: VertexKind) -> &'static str {
    match kind {
        VertexKind::Crossing => "crossing",
        VertexKind::DeadEnd => "dead_end",
        VertexKind::Peak => "peak",
    }
}

/// Colour of the polyline points in the PLY.
const LINE_COLOR: [u8; 3] = [160, 160, 160];

/// Writes the polyline points of every edge, then the graph vertices, as a PLY point cloud
/// with colours and the scalar properties `kind` and `edge`.
pub fn write_graph_ply(path: &Path, graph: &FeatureGraph) -> Result<(), FileError> {
    let line_points: usize = graph.edges.iter().map(|e| e.polyline.len()).sum();
    let n = line_points + graph.vertices.len();
    let mut positions: Vec<Point3<f64>> = Vec::with_capacity(n);
    let mut normals = Vec::with_capacity(n);
    let mut colors = Vec::with_capacity(n);
    let mut kinds = Vec::with_capacity(n);
    let mut edge_ids = Vec::with_capacity(n);
    for (i, e) in graph.edges.iter().enumerate() {
        positions.extend(&e.polyline);
        normals.extend(&e.normals);
        colors.resize(positions.len(), LINE_COLOR);
        kinds.resize(positions.len(), -1.0f32);
        edge_ids.resize(positions.len(), i as f32);
    }
    for v in &graph.vertices {
        positions.push(v.position);
        normals.push(v.normal);
        colors.push(label_color(kind_code(v.kind)));
        kinds.push(kind_code(v.kind) as f32);
        edge_ids.push(-1.0);
    }
    let scalars = [
        ScalarProperty {
            name: "kind",
            values: ScalarValues::Float(&kinds),
        },
        ScalarProperty {
            name: "edge",
            values: ScalarValues::Float(&edge_ids),
        },
    ];
    write_ply(
        path,
        &PlyOutput {
            positions: &positions,
            normals: Some(&normals),
            colors: Some(VertexColors::Rgb(&colors)),
            scalars: &scalars,
            ..Default::default()
        },
    )
}

#[derive(Serialize)]
struct JsonGraph {
    vertices: Vec<JsonVertex>,
    edges: Vec<JsonEdge>,
}

#[derive(Serialize)]
struct JsonVertex {
    position: [f64; 3],
    #[serde(rename = "type")]
    kind: &'static str,
    sign: i8,
}

#[derive(Serialize)]
struct JsonEdge {
    from: u32,
    to: u32,
    length: f64,
    curvature: f64,
    tangents: [[f64; 3]; 2],
    polyline: Vec<[f64; 3]>,
}

/// Writes the graph as JSON (see [`FeaturesArgs::json`]).
pub fn write_graph_json(path: &Path, graph: &FeatureGraph) -> Result<(), FileError> {
    let json = JsonGraph {
        vertices: graph
            .vertices
            .iter()
            .map(|v| JsonVertex {
                position: v.position.into(),
                kind: kind_name(v.kind),
                sign: v.sign,
            })
            .collect(),
        edges: graph
            .edges
            .iter()
            .map(|e| JsonEdge {
                from: e.from,
                to: e.to,
                length: e.length,
                curvature: e.curvature,
                tangents: e.tangents.map(Into::into),
                polyline: e.polyline.iter().map(|&p| p.into()).collect(),
            })
            .collect(),
    };
    let text = serde_json::to_vec(&json).map_err(|e| FileError::InvalidOutput {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    std::fs::write(path, text).map_err(|source| FileError::Io {
        path: path.to_path_buf(),
        source,
    })
}
