//! The per-vertex curvature table as CSV.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

use crate::curvature::Curvature;

use super::FileError;

/// Header of [`write_curvature_csv`]'s table.
pub const CURVATURE_CSV_HEADER: &str =
    "index,k1,k2,d1x,d1y,d1z,d2x,d2y,d2z,nx,ny,nz,crease,gaussian";

/// Writes one row per entry of `curvature` (row `index` = position in the slice) with the
/// columns of [`CURVATURE_CSV_HEADER`]; numbers are written with round-trip precision.
pub fn write_curvature_csv(
    path: impl AsRef<Path>,
    curvature: &[Curvature],
) -> Result<(), FileError> {
    let path = path.as_ref();
    let file = File::create(path).map_err(|e| FileError::io(path, e))?;
    let mut out = BufWriter::with_capacity(1 << 20, file);
    let mut write = || -> std::io::Result<()> {
        writeln!(out, "{CURVATURE_CSV_HEADER}")?;
        for (i, c) in curvature.iter().enumerate() {
            let (d1, d2, n) = (c.dir1, c.dir2, c.normal);
            writeln!(
                out,
                "{i},{},{},{},{},{},{},{},{},{},{},{},{},{}",
                c.k1, c.k2, d1.x, d1.y, d1.z, d2.x, d2.y, d2.z, n.x, n.y, n.z, c.crease, c.gaussian
            )?;
        }
        out.flush()
    };
    write().map_err(|e| FileError::io(path, e))
}
