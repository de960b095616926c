//! Mesh and point-cloud files: reading PLY, OBJ and OFF, writing PLY and CSV.
//!
//! [`read_mesh`] picks the reader from the file extension (case-insensitive) and returns
//! a [`MeshData`]: vertex positions, optional per-vertex normals, and triangles (polygons
//! are fan-triangulated). A file without faces is a point cloud. Vertices keep the order
//! of the file, so every per-vertex result the library gives back indexes the caller's
//! own vertices.
//!
//! - PLY (ASCII, binary little- and big-endian) through `ply-rs-bw`, see [`ply`];
//! - OBJ and OFF with small parsers of our own, see [`obj`] and [`off`] (why: in their
//!   module docs).
//!
//! Readers never panic on any input bytes and never reserve memory from a count in a
//! header beyond what the input could hold; every problem comes back as a [`FileError`]
//! naming the file and, where it can, the line or element. [`parse_mesh`] reads from
//! memory (tests, fuzzing).
//!
//! Writers: [`write_ply`] (positions, normals, faces, colours and any named per-vertex
//! scalar properties), [`write_curvature_csv`] (the per-vertex curvature table), and
//! [`label_color`] for colouring instances.

mod csv;
pub mod obj;
pub mod off;
pub mod ply;
mod text;

use std::fmt;
use std::path::{Path, PathBuf};

use nalgebra::{Point3, Vector3};

use crate::error::{Error, Result};
use crate::surface::SurfaceInput;

pub use csv::{write_curvature_csv, CURVATURE_CSV_HEADER};
pub use ply::{
    write_ply, PlyEncoding, PlyOutput, Precision, ScalarProperty, ScalarValues, VertexColors,
};

/// A mesh or point cloud as read from a file.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct MeshData {
    /// Vertex positions in file order (#V).
    pub positions: Vec<Point3<f64>>,
    /// Per-vertex normals (#V) when the file has them, as stored (not normalised).
    pub normals: Option<Vec<Vector3<f64>>>,
    /// Triangles as vertex indices (#F by 3), polygons fan-triangulated; empty for a point
    /// cloud.
    pub triangles: Vec<[u32; 3]>,
}

impl MeshData {
    /// True when the file had no faces.
    pub fn is_point_cloud(&self) -> bool {
        self.triangles.is_empty()
    }

    /// The library's validated surface: a triangle mesh when there are faces (the file's
    /// normals are then not used: mesh normals come from the faces), a point cloud (with
    /// the file's normals, if any) otherwise.
    pub fn into_surface(self) -> Result<SurfaceInput> {
        if self.triangles.is_empty() {
            SurfaceInput::from_points(self.positions, self.normals)
        } else {
            SurfaceInput::from_mesh(self.positions, self.triangles)
        }
    }
}

/// The mesh file formats [`read_mesh`] understands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MeshFormat {
    /// Stanford PLY, ASCII or binary.
    Ply,
    /// Wavefront OBJ.
    Obj,
    /// Geomview OFF (also COFF, NOFF, CNOFF, STOFF).
    Off,
}

impl MeshFormat {
    /// The format named by the extension of `path` (case-insensitive), if any.
    pub fn from_path(path: &Path) -> Option<Self> {
        let ext = path.extension()?.to_str()?.to_ascii_lowercase();
        match ext.as_str() {
            "ply" => Some(MeshFormat::Ply),
            "obj" => Some(MeshFormat::Obj),
            "off" => Some(MeshFormat::Off),
            _ => None,
        }
    }
}

/// What is wrong with the content of a file, and where (line or element number when
/// known).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ParseError {
    /// Human-readable description, starting with the location when there is one.
    pub message: String,
}

impl ParseError {
    /// An error without a location.
    pub fn new(message: impl Into<String>) -> Self {
        ParseError {
            message: message.into(),
        }
    }

    /// An error at 1-based line `line` of a text file.
    pub fn at_line(line: usize, message: impl fmt::Display) -> Self {
        ParseError {
            message: format!("line {line}: {message}"),
        }
    }
}

impl fmt::Display for ParseError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for ParseError {}

/// Why a file could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum FileError {
    /// The operating system refused: missing file, no permission, disk full, ….
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The file's content is malformed, truncated or inconsistent.
    #[error("{}: {source}", path.display())]
    Parse {
        /// The file.
        path: PathBuf,
        /// What is wrong, and where.
        source: ParseError,
    },
    /// The extension names no format this module reads or writes.
    #[error("{}: unsupported file type (expected {expected})", path.display())]
    UnsupportedFormat {
        /// The file.
        path: PathBuf,
        /// The extensions that would have been accepted, e.g. ".ply, .obj or .off".
        expected: &'static str,
    },
    /// The data handed to a writer is inconsistent (e.g. an array of the wrong length).
    #[error("{}: cannot write: {message}", path.display())]
    InvalidOutput {
        /// The file.
        path: PathBuf,
        /// What is inconsistent.
        message: String,
    },
}

impl FileError {
    pub(crate) fn io(path: &Path, source: std::io::Error) -> Self {
        FileError::Io {
            path: path.to_path_buf(),
            source,
        }
    }
}

impl From<FileError> for Error {
    /// File problems are problems with the caller's argument.
    fn from(e: FileError) -> Self {
        Error::InvalidArgument(e.to_string())
    }
}

/// Reads a mesh or point cloud, choosing the format from the extension of `path`.
pub fn read_mesh(path: impl AsRef<Path>) -> std::result::Result<MeshData, FileError> {
    let path = path.as_ref();
    let format = MeshFormat::from_path(path).ok_or_else(|| FileError::UnsupportedFormat {
        path: path.to_path_buf(),
        expected: ".ply, .obj or .off",
    })?;
    let bytes = std::fs::read(path).map_err(|e| FileError::io(path, e))?;
    parse_mesh(&bytes, format).map_err(|source| FileError::Parse {
        path: path.to_path_buf(),
        source,
    })
}

/// Parses the content of a mesh file held in memory.
pub fn parse_mesh(bytes: &[u8], format: MeshFormat) -> std::result::Result<MeshData, ParseError> {
    match format {
        MeshFormat::Ply => ply::parse(bytes),
        MeshFormat::Obj => obj::parse(bytes),
        MeshFormat::Off => off::parse(bytes),
    }
}

/// A distinct, saturated colour for an integer label (instance, symmetry set): hues
/// advance by the golden ratio, so consecutive labels are far apart on the colour wheel
/// and no two of the first few hundred labels look alike.
pub fn label_color(label: u32) -> [u8; 3] {
    const GOLDEN_RATIO_CONJUGATE: f64 = 0.618_033_988_749_894_9;
    let hue = (f64::from(label) * GOLDEN_RATIO_CONJUGATE).fract();
    hsv_to_rgb(hue, 0.65, 0.95)
}

/// HSV (all in [0, 1]) to 8-bit RGB.
fn hsv_to_rgb(h: f64, s: f64, v: f64) -> [u8; 3] {
    let sector = (h * 6.0).floor();
    let f = h * 6.0 - sector;
    let (p, q, t) = (v * (1.0 - s), v * (1.0 - s * f), v * (1.0 - s * (1.0 - f)));
    let (r, g, b) = match sector as u8 % 6 {
        0 => (v, t, p),
        1 => (q, v, p),
        2 => (p, v, t),
        3 => (p, q, v),
        4 => (t, p, v),
        _ => (v, p, q),
    };
    let byte = |c: f64| (c * 255.0).round().clamp(0.0, 255.0) as u8;
    [byte(r), byte(g), byte(b)]
}

/// Initial capacity for `count` items announced by a header when each item needs at least
/// `min_bytes` of the `available` input bytes: never more than the input could hold, so a
/// lying header cannot trigger a huge allocation.
pub(crate) fn capped_capacity(count: usize, available: usize, min_bytes: usize) -> usize {
    count.min(available / min_bytes.max(1))
}

/// Appends the fan triangulation (v0, vi, vi+1) of `polygon` (at least 3 vertices).
pub(crate) fn fan_triangulate(polygon: &[u32], out: &mut Vec<[u32; 3]>) {
    if let Some((&first, rest)) = polygon.split_first() {
        out.extend(rest.windows(2).map(|w| [first, w[0], w[1]]));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn label_colors_are_distinct_and_saturated() {
        let colors: Vec<[u8; 3]> = (0..64).map(label_color).collect();
        let l1 = |a: &[u8; 3], b: &[u8; 3]| -> i32 {
            a.iter()
                .zip(b)
                .map(|(&x, &y)| (x as i32 - y as i32).abs())
                .sum()
        };
        for (i, a) in colors.iter().enumerate() {
            // Saturation 0.65, value 0.95: the largest channel is 242, the smallest 85.
            let (max, min) = (*a.iter().max().unwrap(), *a.iter().min().unwrap());
            assert!(max == 242 && min == 85, "label {i}: {a:?}");
            for (j, b) in colors[..i].iter().enumerate() {
                // Golden-ratio hues of n labels are at least about 1/(2.6 n) apart on the
                // wheel (three-distance theorem), i.e. ≥ 0.05 for 8 labels and ≥ 0.006 for
                // 64; one hue unit spans 6 × 157 channel steps. Bounds with some margin:
                let bound = if i < 8 { 80 } else { 6 };
                assert!(l1(a, b) >= bound, "labels {i} and {j}: {a:?} {b:?}");
            }
        }
    }

    #[test]
    fn fan_triangulation_of_a_pentagon() {
        let mut t = Vec::new();
        fan_triangulate(&[4, 5, 6, 7, 8], &mut t);
        assert_eq!(t, vec![[4, 5, 6], [4, 6, 7], [4, 7, 8]]);
    }

    #[test]
    fn formats_from_extensions() {
        assert_eq!(
            MeshFormat::from_path(Path::new("a/B.PLY")),
            Some(MeshFormat::Ply)
        );
        assert_eq!(
            MeshFormat::from_path(Path::new("x.Obj")),
            Some(MeshFormat::Obj)
        );
        assert_eq!(
            MeshFormat::from_path(Path::new("x.off")),
            Some(MeshFormat::Off)
        );
        assert_eq!(MeshFormat::from_path(Path::new("x.stl")), None);
        assert_eq!(MeshFormat::from_path(Path::new("off")), None);
    }
}
