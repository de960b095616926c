//! `gisd transfer FILE --values VALUES -o OUT`: attribute transfer ("painting", paper
//! Fig. 7.4): the per-vertex values of one instance of a detected symmetry carried to every
//! other instance of it.
//!
//! Values come as the vertex colours of a PLY with FILE's vertices (FILE painted in
//! MeshLab, say) or as a CSV table `index,NAME,...` with one row per vertex of FILE (the
//! format `gisd curvature` writes). The output is FILE's geometry with the values: vertices
//! of the other instances take the source instance's values carried through the
//! deformations ([`gisd::Analysis::transfer`]); every other vertex, and target vertices
//! nothing maps near, keeps its own.

use std::fs::File;
use std::io::{BufReader, BufWriter, Write};
use std::path::{Path, PathBuf};

use clap::Args;
use gisd::io::{
    write_ply, FileError, ParseError, PlyOutput, ScalarProperty, ScalarValues, VertexColors,
};
use gisd::surface::SurfaceInput;
use gisd::{Analysis, Stage};
use ply_rs_bw::parser::{Parser, Reader};
use ply_rs_bw::ply::{Property, PropertyAccess, PropertyAccessResult};

use crate::{extension, is_csv_output, load, CliError, CommonArgs};

#[derive(Debug, Args)]
pub struct TransferArgs {
    /// Mesh or point cloud (.ply, .obj or .off)
    file: PathBuf,
    /// Per-vertex values of FILE: a .ply with FILE's vertices in the same order and uchar
    /// vertex colours (red green blue, optionally alpha), e.g. FILE itself painted, or a
    /// .csv with a header `index,NAME,...` and one row per vertex of FILE, in any order
    #[arg(long, value_name = "VALUES")]
    values: PathBuf,
    /// Output: .ply (FILE with the values as vertex colours, or as one double property per
    /// CSV column; MeshLab reads a column named `quality` as vertex quality) or .csv (the
    /// values table, one row per vertex of FILE)
    #[arg(short, long, value_name = "OUT")]
    output: PathBuf,
    /// The detected symmetry whose instances are painted (0 = the best)
    #[arg(long, default_value_t = 0, value_name = "SET")]
    symmetry: usize,
    /// The instance of that symmetry whose values are carried (0 = its start instance)
    #[arg(long, default_value_t = 0, value_name = "I")]
    source: usize,
}

/// Per-vertex values: `names.len()` numbers per vertex, vertex-major.
struct Table {
    /// Column names (the colour channels for colours).
    names: Vec<String>,
    /// True when the values are 8-bit colours (written back as PLY colours).
    colours: bool,
    values: Vec<f64>,
}

impl Table {
    fn dim(&self) -> usize {
        self.names.len()
    }
}

pub fn run(args: &TransferArgs, common: &CommonArgs) -> Result<(), CliError> {
    let out_csv = is_csv_output(&args.output)?;
    let input = load(&args.file)?;
    let n = input.vertex_count();
    let mut table = match extension(&args.values).as_deref() {
        Some("ply") => read_colours(&args.values, n)?,
        Some("csv") => read_csv(&args.values, n, !out_csv)?,
        _ => {
            return Err(CliError::Usage(format!(
                "{}: the values must be a .ply (vertex colours) or a .csv table",
                args.values.display()
            )))
        }
    };
    let mut analysis = Analysis::new(input, common.params())?;
    common.run(&mut analysis, Stage::Symmetries)?;
    let (assigned, total, targets) = paint(&analysis, args, &mut table)?;
    common.status(format_args!(
        "carried instance {}'s values to {targets} instances of symmetry {}: {assigned} of \
         {total} vertices painted",
        args.source, args.symmetry
    ));
    if out_csv {
        write_csv(&args.output, &table)?;
    } else {
        write_table_ply(&args.output, analysis.input(), &table)?;
    }
    common.status(format_args!("wrote {}", args.output.display()));
    Ok(())
}

/// Writes `input` with `table` as vertex colours (colour tables) or as one double
/// property per column.
fn write_table_ply(path: &Path, input: &SurfaceInput, table: &Table) -> Result<(), FileError> {
    let dim = table.dim();
    // Colour values are carried unchanged, so they are still whole numbers in 0..=255.
    let rgb: Vec<[u8; 3]> = match (table.colours, dim) {
        (true, 3) => table
            .values
            .chunks_exact(3)
            .map(|c| [c[0] as u8, c[1] as u8, c[2] as u8])
            .collect(),
        _ => Vec::new(),
    };
    let rgba: Vec<[u8; 4]> = match (table.colours, dim) {
        (true, 4) => table
            .values
            .chunks_exact(4)
            .map(|c| [c[0] as u8, c[1] as u8, c[2] as u8, c[3] as u8])
            .collect(),
        _ => Vec::new(),
    };
    let colors = match (table.colours, dim) {
        (true, 3) => Some(VertexColors::Rgb(&rgb)),
        (true, _) => Some(VertexColors::Rgba(&rgba)),
        _ => None,
    };
    let columns: Vec<Vec<f64>> = match table.colours {
        true => Vec::new(),
        false => (0..dim)
            .map(|c| table.values.iter().skip(c).step_by(dim).copied().collect())
            .collect(),
    };
    let scalars: Vec<ScalarProperty> = table
        .names
        .iter()
        .zip(&columns)
        .map(|(name, values)| ScalarProperty {
            name,
            values: ScalarValues::Double(values),
        })
        .collect();
    write_ply(
        path,
        &PlyOutput {
            positions: &input.positions,
            normals: input.normals.as_deref(),
            colors,
            scalars: &scalars,
            triangles: &input.triangles,
            ..Default::default()
        },
    )
}

/// Carries the source instance's rows of `table` to every other instance of the symmetry;
/// returns (target vertices painted, target vertices, target instances).
fn paint(
    analysis: &Analysis,
    args: &TransferArgs,
    table: &mut Table,
) -> Result<(usize, usize, usize), CliError> {
    let dim = table.dim();
    let instances = analysis
        .symmetries()?
        .get(args.symmetry)
        .map(|s| s.vertices.clone())
        .ok_or_else(|| {
            CliError::Gisd(gisd::Error::InvalidArgument(format!(
                "--symmetry {} out of range: {} symmetries detected",
                args.symmetry,
                analysis.symmetries().map_or(0, <[_]>::len)
            )))
        })?;
    let source = instances.get(args.source).ok_or_else(|| {
        CliError::Gisd(gisd::Error::InvalidArgument(format!(
            "--source {} out of range: symmetry {} has {} instances",
            args.source,
            args.symmetry,
            instances.len()
        )))
    })?;
    let values: Vec<f64> = source
        .iter()
        .flat_map(|&v| &table.values[v as usize * dim..(v as usize + 1) * dim])
        .copied()
        .collect();
    let (mut assigned, mut total) = (0, 0);
    for (t, target) in instances.iter().enumerate() {
        if t == args.source {
            continue;
        }
        let carried = analysis.transfer(args.symmetry, args.source, t, &values, dim)?;
        for (&v, row) in target.iter().zip(carried.chunks_exact(dim)) {
            total += 1;
            // NaN marks a vertex nothing maps near: it keeps its own values.
            if !row[0].is_nan() {
                assigned += 1;
                table.values[v as usize * dim..(v as usize + 1) * dim].copy_from_slice(row);
            }
        }
    }
    Ok((assigned, total, instances.len() - 1))
}

/// A parse error in `path`.
fn malformed(path: &Path, message: impl Into<String>) -> FileError {
    FileError::Parse {
        path: path.to_path_buf(),
        source: ParseError::new(message),
    }
}

/// The uchar vertex colours of the PLY `path`, which must have `n` vertices.
fn read_colours(path: &Path, n: usize) -> Result<Table, FileError> {
    let file = File::open(path).map_err(|source| FileError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let mut reader = Reader::new(BufReader::new(file));
    let header = Parser::<Colour>::new()
        .read_header(&mut reader)
        .map_err(|e| malformed(path, format!("bad PLY header: {e}")))?;
    let vertex = header
        .elements
        .get("vertex")
        .ok_or_else(|| malformed(path, "no 'vertex' element"))?;
    if vertex.count != n {
        return Err(malformed(
            path,
            format!("{} vertices, but the mesh has {n}", vertex.count),
        ));
    }
    let channels: Vec<&str> = CHANNELS
        .into_iter()
        .filter(|c| vertex.properties.contains_key(*c))
        .collect();
    if channels.len() < 3 || channels[..3] != CHANNELS[..3] {
        return Err(malformed(path, "no vertex colours (red, green, blue)"));
    }
    // The elements before the vertices are skipped; those after are not read.
    for def in header.elements.values().take_while(|d| d.name != "vertex") {
        Parser::<Colour>::new()
            .read_payload_for_element(&mut reader, def, &header)
            .map_err(|e| malformed(path, e.to_string()))?;
    }
    let colours = Parser::<Colour>::new()
        .read_payload_for_element(&mut reader, vertex, &header)
        .map_err(|e| malformed(path, format!("vertex colours: {e}")))?;
    let dim = channels.len();
    Ok(Table {
        names: channels.iter().map(|c| c.to_string()).collect(),
        colours: true,
        values: colours
            .iter()
            .flat_map(|c| c.0[..dim].iter().map(|&b| f64::from(b)))
            .collect(),
    })
}

/// The PLY colour channels, in order.
const CHANNELS: [&str; 4] = ["red", "green", "blue", "alpha"];

/// One vertex's colour channels (other properties are skipped).
struct Colour([u8; 4]);

impl PropertyAccess for Colour {
    fn new() -> Self {
        Colour([0, 0, 0, 255])
    }

    fn set_property(&mut self, name: &str, property: Property) -> PropertyAccessResult {
        match (CHANNELS.iter().position(|&c| c == name), property) {
            (None, _) => PropertyAccessResult::Ignored,
            (Some(i), Property::UChar(v)) => {
                self.0[i] = v;
                PropertyAccessResult::Set
            }
            (Some(_), _) => PropertyAccessResult::UnsupportedType,
        }
    }
}

/// Vertex property names a PLY output cannot repeat.
const STANDARD_PROPERTIES: [&str; 10] = [
    "x", "y", "z", "nx", "ny", "nz", "red", "green", "blue", "alpha",
];

/// The CSV table `path`: header `index,NAME,...`, then one row `index,value,...` per vertex
/// of the mesh (`n`), in any order. With `for_ply` the names must also be usable as PLY
/// properties.
fn read_csv(path: &Path, n: usize, for_ply: bool) -> Result<Table, FileError> {
    let text = std::fs::read_to_string(path).map_err(|source| FileError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    let at = |line: usize, message: String| FileError::Parse {
        path: path.to_path_buf(),
        source: ParseError::at_line(line + 1, message),
    };
    let (_, header) = lines.next().ok_or_else(|| malformed(path, "empty table"))?;
    let mut names = header.split(',').map(|s| s.trim().to_string());
    if names.next().as_deref() != Some("index") {
        return Err(at(0, "the first column must be 'index'".into()));
    }
    let names: Vec<String> = names.collect();
    if names.is_empty() {
        return Err(at(0, "no value columns after 'index'".into()));
    }
    for (i, name) in names.iter().enumerate() {
        let bad = name.is_empty()
            || name.chars().any(|c| c.is_whitespace() || c.is_control())
            || names[..i].contains(name)
            || name == "index"
            || (for_ply && STANDARD_PROPERTIES.contains(&name.as_str()));
        if bad {
            return Err(at(
                0,
                format!("invalid or duplicate column name '{name}' (for a PLY output: not a standard vertex property)"),
            ));
        }
    }
    let dim = names.len();
    let mut values = vec![f64::NAN; n * dim];
    let mut seen = vec![false; n];
    for (line, row) in lines {
        let mut fields = row.split(',').map(str::trim);
        let index = fields
            .next()
            .and_then(|f| f.parse::<usize>().ok())
            .filter(|&v| v < n)
            .ok_or_else(|| at(line, format!("the index must be a vertex 0..{n}")))?;
        if std::mem::replace(&mut seen[index], true) {
            return Err(at(line, format!("a second row for vertex {index}")));
        }
        let slot = &mut values[index * dim..(index + 1) * dim];
        let mut count = 0;
        for (value, field) in slot.iter_mut().zip(fields.by_ref()) {
            *value = field
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| at(line, format!("'{field}' is not a finite number")))?;
            count += 1;
        }
        if count < dim || fields.next().is_some() {
            return Err(at(line, format!("expected {} columns", dim + 1)));
        }
    }
    if let Some(missing) = seen.iter().position(|&s| !s) {
        return Err(malformed(path, format!("no row for vertex {missing}")));
    }
    Ok(Table {
        names,
        colours: false,
        values,
    })
}

/// Writes `table` as CSV: `index,NAME,...`, one row per vertex, round-trip precision.
fn write_csv(path: &Path, table: &Table) -> Result<(), FileError> {
    let io = |source| FileError::Io {
        path: path.to_path_buf(),
        source,
    };
    let mut out = BufWriter::with_capacity(1 << 20, File::create(path).map_err(io)?);
    let mut write = || -> std::io::Result<()> {
        writeln!(out, "index,{}", table.names.join(","))?;
        for (i, row) in table.values.chunks_exact(table.dim()).enumerate() {
            write!(out, "{i}")?;
            for v in row {
                write!(out, ",{v}")?;
            }
            writeln!(out)?;
        }
        out.flush()
    };
    write().map_err(io)
}
