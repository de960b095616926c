//! PLY: reading through `ply-rs-bw` (ASCII, binary little- and big-endian); writing with
//! a minimal encoder of our own that streams the caller's arrays (the crate's writer wants
//! every value behind a per-element, per-property-name lookup).
//!
//! Reading takes the `vertex` element's `x y z` (any numeric type) and, when all three are
//! present, its normals `nx ny nz`; faces come from the `face` element's `vertex_indices` (or
//! `vertex_index`) list of any integer type, fan-triangulated. Other elements and
//! properties are skipped. Elements are decoded one at a time straight into the output
//! arrays, so errors name the element (and the line of an ASCII file), and nothing is
//! allocated per vertex.
//!
//! Writing: [`write_ply`] emits positions, optional normals and RGB(A) colours, any number
//! of named per-vertex scalar properties (MeshLab loads them as per-vertex attributes, and
//! one named `quality` as per-vertex quality), and optional triangles.

use std::fs::File;
use std::io::{BufRead, BufWriter, Write};
use std::path::Path;

use nalgebra::{Point3, Vector3};
use ply_rs_bw::parser::{Parser, Reader};
use ply_rs_bw::ply::{ElementDef, Encoding, Property, PropertyAccess, PropertyAccessResult};

use super::{capped_capacity, fan_triangulate, FileError, MeshData, ParseError};

/// Parses a PLY file held in memory.
pub fn parse(bytes: &[u8]) -> Result<MeshData, ParseError> {
    let mut reader = Reader::new(bytes);
    let header = Parser::<Ignored>::new()
        .read_header(&mut reader)
        .map_err(|e| ParseError::new(format!("bad PLY header: {}", one_line(&e))))?;
    let vertex_def = header
        .elements
        .get("vertex")
        .ok_or_else(|| ParseError::new("no 'vertex' element in the PLY header"))?;
    for axis in ["x", "y", "z"] {
        if !vertex_def.properties.contains_key(axis) {
            return Err(ParseError::new(format!(
                "the 'vertex' element has no '{axis}' property"
            )));
        }
    }
    let n_vertices = vertex_def.count;
    if n_vertices > u32::MAX as usize {
        return Err(ParseError::new(format!(
            "{n_vertices} vertices are more than 32-bit indices can address"
        )));
    }
    let has_normals = ["nx", "ny", "nz"]
        .iter()
        .all(|n| vertex_def.properties.contains_key(*n));

    let mut out = MeshData::default();
    let mut normals = Vec::new();
    let mut body = ElementReader {
        line: reader.line().saturating_sub(1),
        reader,
        encoding: header.encoding,
        available: bytes.len(),
    };
    for (name, def) in &header.elements {
        match name.as_str() {
            "vertex" => {
                let cap = body.capacity(def);
                out.positions.reserve(cap);
                if has_normals {
                    normals.reserve(cap);
                }
                body.read_each::<Vertex>(def, |_, v| {
                    out.positions.push(Point3::new(v.0[0], v.0[1], v.0[2]));
                    if has_normals {
                        normals.push(Vector3::new(v.0[3], v.0[4], v.0[5]));
                    }
                    Ok(())
                })?;
            }
            "face" => {
                if !def.properties.contains_key("vertex_indices")
                    && !def.properties.contains_key("vertex_index")
                {
                    return Err(ParseError::new(
                        "the 'face' element has no 'vertex_indices' list",
                    ));
                }
                out.triangles.reserve(body.capacity(def));
                let triangles = &mut out.triangles;
                body.read_each::<Face>(def, |i, face| {
                    let polygon = face.0.map_err(|why| format!("face {i}: {why}"))?;
                    if polygon.len() < 3 {
                        return Err(format!(
                            "face {i} has {} vertices (at least 3 needed)",
                            polygon.len()
                        ));
                    }
                    if let Some(&bad) = polygon.iter().find(|&&v| v as usize >= n_vertices) {
                        return Err(format!(
                            "face {i}: vertex index {bad} out of range ({n_vertices} vertices)"
                        ));
                    }
                    fan_triangulate(&polygon, triangles);
                    Ok(())
                })?;
            }
            _ => body.read_each::<Ignored>(def, |_, _| Ok(()))?,
        }
    }
    out.normals = has_normals.then_some(normals);
    Ok(out)
}

/// Decodes the payload element by element.
struct ElementReader<'a> {
    reader: Reader<&'a [u8]>,
    encoding: Encoding,
    /// Size of the whole input, bounding reservations.
    available: usize,
    /// 1-based number of the last line read (ASCII only).
    line: usize,
}

impl ElementReader<'_> {
    /// Initial capacity for `def`'s elements: never more than the input could hold.
    fn capacity(&self, def: &ElementDef) -> usize {
        let min_bytes = match self.encoding {
            Encoding::Ascii => 2 * def.properties.len(),
            _ => def.properties.len(),
        };
        capped_capacity(def.count, self.available, min_bytes)
    }

    /// Reads every element of `def` as `E` and hands it to `f` with its index; errors name
    /// the element and, in ASCII files, the line (also before `f`'s own messages).
    fn read_each<E: PropertyAccess>(
        &mut self,
        def: &ElementDef,
        mut f: impl FnMut(usize, E) -> Result<(), String>,
    ) -> Result<(), ParseError> {
        if def.count > 0 && def.properties.is_empty() {
            return Err(ParseError::new(format!(
                "the '{}' element has no properties",
                def.name
            )));
        }
        let parser = Parser::<E>::new();
        let mut line = String::new();
        for i in 0..def.count {
            let element = match self.encoding {
                Encoding::Ascii => {
                    line.clear();
                    // Blank lines between elements are tolerated.
                    while line.trim().is_empty() {
                        line.clear();
                        self.line += 1;
                        match self.reader.get_mut().read_line(&mut line) {
                            Ok(0) => return Err(self.error(def, i, "unexpected end of file")),
                            Ok(_) => {}
                            Err(e) => return Err(self.error(def, i, e)),
                        }
                    }
                    parser.read_ascii_element(&line, def).map_err(|e| {
                        match e.kind() {
                            // Malformed numbers or too few values.
                            std::io::ErrorKind::InvalidInput => {
                                self.error(def, i, format!("cannot read '{}'", line.trim()))
                            }
                            _ => self.error(def, i, one_line(&e)),
                        }
                    })
                }
                binary => {
                    let reader = self.reader.get_mut();
                    match binary {
                        Encoding::BinaryBigEndian => parser.read_big_endian_element(reader, def),
                        _ => parser.read_little_endian_element(reader, def),
                    }
                    .map_err(|e| match e.kind() {
                        std::io::ErrorKind::UnexpectedEof => {
                            self.error(def, i, "unexpected end of file")
                        }
                        _ => self.error(def, i, one_line(&e)),
                    })
                }
            }?;
            f(i, element).map_err(|message| ParseError::new(self.location() + &message))?;
        }
        Ok(())
    }

    /// `line N: ` for ASCII payloads, nothing for binary ones.
    fn location(&self) -> String {
        match self.encoding {
            Encoding::Ascii => format!("line {}: ", self.line),
            _ => String::new(),
        }
    }

    /// An error about element `i` of `def`.
    fn error(&self, def: &ElementDef, i: usize, what: impl std::fmt::Display) -> ParseError {
        ParseError::new(format!(
            "{}'{}' element {i} of {}: {what}",
            self.location(),
            def.name,
            def.count
        ))
    }
}

/// A `ply-rs-bw` message on one line, without its parser-internal detail.
fn one_line(e: &impl std::fmt::Display) -> String {
    // The crate quotes whole lines, newline included: "String: 'text\n'".
    let text = e.to_string().replace("\n'", "'");
    let kept: Vec<&str> = text
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with("Error:"))
        .collect();
    kept.join(" ")
}

/// An element whose properties are all skipped.
struct Ignored;

impl PropertyAccess for Ignored {
    fn new() -> Self {
        Ignored
    }
}

/// `x y z nx ny nz` of one vertex.
struct Vertex([f64; 6]);

impl Vertex {
    fn slot(name: &str) -> Option<usize> {
        ["x", "y", "z", "nx", "ny", "nz"]
            .iter()
            .position(|&n| n == name)
    }

    fn set(&mut self, name: &str, value: f64) -> PropertyAccessResult {
        match Self::slot(name) {
            Some(i) => {
                self.0[i] = value;
                PropertyAccessResult::Set
            }
            None => PropertyAccessResult::Ignored,
        }
    }
}

impl PropertyAccess for Vertex {
    fn new() -> Self {
        Vertex([0.0; 6])
    }

    fn set_property(&mut self, name: &str, property: Property) -> PropertyAccessResult {
        let value = match property {
            Property::Char(v) => f64::from(v),
            Property::UChar(v) => f64::from(v),
            Property::Short(v) => f64::from(v),
            Property::UShort(v) => f64::from(v),
            Property::Int(v) => f64::from(v),
            Property::UInt(v) => f64::from(v),
            Property::Float(v) => f64::from(v),
            Property::Double(v) => v,
            // A list named like a coordinate cannot be one.
            _ if Self::slot(name).is_some() => return PropertyAccessResult::UnsupportedType,
            _ => return PropertyAccessResult::Ignored,
        };
        self.set(name, value)
    }

    fn set_float(&mut self, name: &str, value: f32) -> PropertyAccessResult {
        self.set(name, f64::from(value))
    }

    fn set_double(&mut self, name: &str, value: f64) -> PropertyAccessResult {
        self.set(name, value)
    }
}

/// The vertex indices of one face, or why they are invalid (e.g. negative).
struct Face(Result<Vec<u32>, String>);

impl PropertyAccess for Face {
    fn new() -> Self {
        Face(Err("no vertex index list".into()))
    }

    fn set_property(&mut self, name: &str, property: Property) -> PropertyAccessResult {
        if name != "vertex_indices" && name != "vertex_index" {
            return PropertyAccessResult::Ignored;
        }
        match property {
            Property::ListFloat(_) | Property::ListDouble(_) => {
                PropertyAccessResult::UnsupportedType
            }
            list => match list.to_u32_list() {
                Some(indices) => {
                    self.0 = Ok(indices);
                    PropertyAccessResult::Set
                }
                None if matches!(
                    list,
                    Property::ListChar(_) | Property::ListShort(_) | Property::ListInt(_)
                ) =>
                {
                    self.0 = Err("negative vertex index".into());
                    PropertyAccessResult::Set
                }
                None => PropertyAccessResult::UnsupportedType,
            },
        }
    }

    fn set_list_uint(&mut self, name: &str, value: Vec<u32>) -> PropertyAccessResult {
        if name != "vertex_indices" && name != "vertex_index" {
            return PropertyAccessResult::Ignored;
        }
        self.0 = Ok(value);
        PropertyAccessResult::Set
    }
}

/// PLY payload encoding for [`write_ply`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PlyEncoding {
    /// `binary_little_endian 1.0` (default: compact and fast).
    #[default]
    BinaryLittleEndian,
    /// `ascii 1.0` (human-readable; numbers written with round-trip precision).
    Ascii,
}

/// Floating-point width of positions and normals in a written PLY.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Precision {
    /// 32-bit `float` (default): what every PLY reader handles, and what other tools
    /// (OpenMesh, MeshLab) will see exactly.
    #[default]
    Single,
    /// 64-bit `double`: lossless.
    Double,
}

/// Values of one named per-vertex scalar property.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ScalarValues<'a> {
    /// Written as `float`.
    Float(&'a [f32]),
    /// Written as `double`.
    Double(&'a [f64]),
}

impl ScalarValues<'_> {
    fn len(&self) -> usize {
        match self {
            ScalarValues::Float(v) => v.len(),
            ScalarValues::Double(v) => v.len(),
        }
    }
}

/// A named per-vertex scalar property.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScalarProperty<'a> {
    /// Property name: non-empty, no whitespace, not one of the standard vertex properties.
    pub name: &'a str,
    /// One value per vertex.
    pub values: ScalarValues<'a>,
}

/// Per-vertex colours (8 bits per channel).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum VertexColors<'a> {
    /// `red green blue`.
    Rgb(&'a [[u8; 3]]),
    /// `red green blue alpha`.
    Rgba(&'a [[u8; 4]]),
}

/// What [`write_ply`] writes; every per-vertex array has one entry per position.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PlyOutput<'a> {
    /// Vertex positions (#V).
    pub positions: &'a [Point3<f64>],
    /// Per-vertex normals, written as `nx ny nz`.
    pub normals: Option<&'a [Vector3<f64>]>,
    /// Per-vertex colours.
    pub colors: Option<VertexColors<'a>>,
    /// Named per-vertex scalars, written after the standard properties in this order.
    pub scalars: &'a [ScalarProperty<'a>],
    /// Triangles (#F by 3); empty writes a point cloud (no `face` element).
    pub triangles: &'a [[u32; 3]],
    /// Payload encoding.
    pub encoding: PlyEncoding,
    /// Width of positions and normals.
    pub precision: Precision,
}

/// Writes `data` to `path` as PLY.
pub fn write_ply(path: impl AsRef<Path>, data: &PlyOutput) -> Result<(), FileError> {
    let path = path.as_ref();
    validate(data).map_err(|message| FileError::InvalidOutput {
        path: path.to_path_buf(),
        message,
    })?;
    let file = File::create(path).map_err(|e| FileError::io(path, e))?;
    let mut out = BufWriter::with_capacity(1 << 20, file);
    encode(&mut out, data)
        .and_then(|()| out.flush())
        .map_err(|e| FileError::io(path, e))
}

fn validate(data: &PlyOutput) -> Result<(), String> {
    let n = data.positions.len();
    let check = |what: &str, len: usize| {
        if len == n {
            Ok(())
        } else {
            Err(format!("{len} {what} for {n} vertices"))
        }
    };
    if let Some(normals) = data.normals {
        check("normals", normals.len())?;
    }
    match data.colors {
        Some(VertexColors::Rgb(c)) => check("colours", c.len())?,
        Some(VertexColors::Rgba(c)) => check("colours", c.len())?,
        None => {}
    }
    const RESERVED: [&str; 10] = [
        "x", "y", "z", "nx", "ny", "nz", "red", "green", "blue", "alpha",
    ];
    for (i, s) in data.scalars.iter().enumerate() {
        let name = s.name;
        if name.is_empty()
            || name.chars().any(|c| c.is_whitespace() || c.is_control())
            || RESERVED.contains(&name)
            || data.scalars[..i].iter().any(|t| t.name == name)
        {
            return Err(format!("invalid or duplicate property name '{name}'"));
        }
        check(&format!("values of '{name}'"), s.values.len())?;
    }
    if let Some(t) = data.triangles.iter().flatten().find(|&&v| v as usize >= n) {
        return Err(format!(
            "triangle vertex index {t} out of range ({n} vertices)"
        ));
    }
    Ok(())
}

fn encode(out: &mut impl Write, data: &PlyOutput) -> std::io::Result<()> {
    let real = match data.precision {
        Precision::Single => "float",
        Precision::Double => "double",
    };
    writeln!(out, "ply")?;
    match data.encoding {
        PlyEncoding::BinaryLittleEndian => writeln!(out, "format binary_little_endian 1.0")?,
        PlyEncoding::Ascii => writeln!(out, "format ascii 1.0")?,
    }
    writeln!(out, "comment written by gisd {}", env!("CARGO_PKG_VERSION"))?;
    writeln!(out, "element vertex {}", data.positions.len())?;
    for axis in ["x", "y", "z"] {
        writeln!(out, "property {real} {axis}")?;
    }
    if data.normals.is_some() {
        for axis in ["nx", "ny", "nz"] {
            writeln!(out, "property {real} {axis}")?;
        }
    }
    let channels: &[&str] = match data.colors {
        Some(VertexColors::Rgb(_)) => &["red", "green", "blue"],
        Some(VertexColors::Rgba(_)) => &["red", "green", "blue", "alpha"],
        None => &[],
    };
    for c in channels {
        writeln!(out, "property uchar {c}")?;
    }
    for s in data.scalars {
        let ty = match s.values {
            ScalarValues::Float(_) => "float",
            ScalarValues::Double(_) => "double",
        };
        writeln!(out, "property {ty} {}", s.name)?;
    }
    if !data.triangles.is_empty() {
        writeln!(out, "element face {}", data.triangles.len())?;
        writeln!(out, "property list uchar uint vertex_indices")?;
    }
    writeln!(out, "end_header")?;

    let mut sink = Sink {
        out,
        encoding: data.encoding,
        precision: data.precision,
        first: true,
    };
    for i in 0..data.positions.len() {
        sink.first = true;
        sink.reals(data.positions[i].coords.as_slice())?;
        if let Some(normals) = data.normals {
            sink.reals(normals[i].as_slice())?;
        }
        match data.colors {
            Some(VertexColors::Rgb(c)) => sink.bytes(&c[i])?,
            Some(VertexColors::Rgba(c)) => sink.bytes(&c[i])?,
            None => {}
        }
        for s in data.scalars {
            match s.values {
                ScalarValues::Float(v) => sink.f32(v[i])?,
                ScalarValues::Double(v) => sink.f64(v[i])?,
            }
        }
        sink.end_element()?;
    }
    for t in data.triangles {
        sink.first = true;
        sink.bytes(&[3])?;
        for &v in t {
            sink.u32(v)?;
        }
        sink.end_element()?;
    }
    Ok(())
}

/// Encodes scalars in the chosen encoding.
struct Sink<'w, W: Write> {
    out: &'w mut W,
    encoding: PlyEncoding,
    precision: Precision,
    /// No separator before the first value of an ASCII element.
    first: bool,
}

impl<W: Write> Sink<'_, W> {
    fn ascii(&mut self, value: impl std::fmt::Display) -> std::io::Result<()> {
        let sep = if self.first { "" } else { " " };
        self.first = false;
        write!(self.out, "{sep}{value}")
    }

    fn binary(&mut self, bytes: &[u8]) -> std::io::Result<()> {
        self.out.write_all(bytes)
    }

    fn reals(&mut self, values: &[f64]) -> std::io::Result<()> {
        for &v in values {
            match self.precision {
                Precision::Single => self.f32(v as f32)?,
                Precision::Double => self.f64(v)?,
            }
        }
        Ok(())
    }

    fn f32(&mut self, v: f32) -> std::io::Result<()> {
        match self.encoding {
            PlyEncoding::Ascii => self.ascii(v),
            PlyEncoding::BinaryLittleEndian => self.binary(&v.to_le_bytes()),
        }
    }

    fn f64(&mut self, v: f64) -> std::io::Result<()> {
        match self.encoding {
            PlyEncoding::Ascii => self.ascii(v),
            PlyEncoding::BinaryLittleEndian => self.binary(&v.to_le_bytes()),
        }
    }

    fn u32(&mut self, v: u32) -> std::io::Result<()> {
        match self.encoding {
            PlyEncoding::Ascii => self.ascii(v),
            PlyEncoding::BinaryLittleEndian => self.binary(&v.to_le_bytes()),
        }
    }

    fn bytes(&mut self, values: &[u8]) -> std::io::Result<()> {
        match self.encoding {
            PlyEncoding::Ascii => values.iter().try_for_each(|&v| self.ascii(v)),
            PlyEncoding::BinaryLittleEndian => self.binary(values),
        }
    }

    fn end_element(&mut self) -> std::io::Result<()> {
        match self.encoding {
            PlyEncoding::Ascii => writeln!(self.out),
            PlyEncoding::BinaryLittleEndian => Ok(()),
        }
    }
}
