//! Geomview OFF reader (ASCII).
//!
//! No well-kept Rust crate reads OFF, so this is a small parser of our own. It accepts the
//! header keywords `OFF`, `COFF`, `NOFF`, `CNOFF`, `STOFF`, … (any of the `ST`, `C`, `N`
//! prefixes; `4OFF`, `nOFF` and binary OFF are rejected with a clear message), or no
//! keyword at all; the counts `#vertices #faces [#edges]` on the keyword's line or the next
//! one; `#` comments anywhere; one vertex (`x y z [nx ny nz] [colour] [s t]`) or face
//! (`n i1 … in [colour]`) per line. Polygons are fan-triangulated; with `N` in the keyword
//! the vertex normals are kept.

use nalgebra::{Point3, Vector3};

use super::text::{Line, Lines};
use super::{capped_capacity, fan_triangulate, MeshData, ParseError};

/// Parses an OFF file held in memory.
pub fn parse(bytes: &[u8]) -> Result<MeshData, ParseError> {
    let mut lines = Lines::new(bytes);
    let mut first = next_line(&mut lines, "the OFF header")?;
    let has_normals = match first.tokens.clone().next() {
        Some(word) if word.ends_with("OFF") => {
            first.tokens.next();
            header_has_normals(word, &mut first)?
        }
        _ => false, // the keyword is optional: this line holds the counts
    };
    let mut counts = if first.tokens.clone().next().is_some() {
        first
    } else {
        next_line(&mut lines, "the vertex and face counts")?
    };
    let n_vertices: usize = counts.parse("vertex count")?;
    let n_faces: usize = counts.parse("face count")?;
    if n_vertices > u32::MAX as usize {
        return Err(ParseError::at_line(
            counts.number,
            format!("{n_vertices} vertices are more than 32-bit indices can address"),
        ));
    }

    let mut positions = Vec::with_capacity(capped_capacity(n_vertices, bytes.len(), 6));
    let mut normals = Vec::new();
    if has_normals {
        normals.reserve(positions.capacity());
    }
    for i in 0..n_vertices {
        let mut line = next_line(&mut lines, &format!("vertex {i} of {n_vertices}"))?;
        positions.push(Point3::from(line.parse3("vertex coordinate")?));
        if has_normals {
            normals.push(Vector3::from(line.parse3("vertex normal")?));
        }
    }

    let mut triangles = Vec::with_capacity(capped_capacity(n_faces, bytes.len(), 8));
    let mut polygon = Vec::new();
    for i in 0..n_faces {
        let mut line = next_line(&mut lines, &format!("face {i} of {n_faces}"))?;
        let size: usize = line.parse("face size")?;
        if size < 3 {
            return Err(ParseError::at_line(
                line.number,
                format!("face {i} has {size} vertices (at least 3 needed)"),
            ));
        }
        polygon.clear();
        for _ in 0..size {
            let index: u32 = line.parse("vertex index")?;
            if index as usize >= n_vertices {
                return Err(ParseError::at_line(
                    line.number,
                    format!("face {i}: vertex index {index} out of range ({n_vertices} vertices)"),
                ));
            }
            polygon.push(index);
        }
        fan_triangulate(&polygon, &mut triangles);
    }

    let normals = has_normals.then_some(normals);
    Ok(MeshData {
        positions,
        normals,
        triangles,
    })
}

/// Checks the keyword (`[ST][C][N]OFF`) and returns whether vertices carry normals.
fn header_has_normals(word: &str, line: &mut Line) -> Result<bool, ParseError> {
    let unsupported = |what: &str| {
        Err(ParseError::at_line(
            line.number,
            format!("{what} OFF files are not supported (header '{word}')"),
        ))
    };
    if line.tokens.clone().next() == Some("BINARY") {
        return unsupported("binary");
    }
    let mut prefix = word.strip_suffix("OFF").unwrap_or(word);
    prefix = prefix.strip_prefix("ST").unwrap_or(prefix);
    prefix = prefix.strip_prefix('C').unwrap_or(prefix);
    let has_normals = prefix.starts_with('N');
    prefix = prefix.strip_prefix('N').unwrap_or(prefix);
    match prefix {
        "" => Ok(has_normals),
        "4" | "n" | "4n" => unsupported("4-D or n-D"),
        _ => Err(ParseError::at_line(
            line.number,
            format!("unknown OFF header '{word}'"),
        )),
    }
}

/// The next non-blank line, or an error saying the file ended while `what` was expected.
fn next_line<'a>(lines: &mut Lines<'a>, what: &str) -> Result<Line<'a>, ParseError> {
    match lines.next() {
        Some(line) => line,
        None => Err(ParseError::at_line(
            lines.number() + 1,
            format!("unexpected end of file: expected {what}"),
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_on_the_keyword_line_and_header_variants() {
        let m = parse(b"OFF 3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n").unwrap();
        assert_eq!(m.triangles, vec![[0, 1, 2]]);
        let m = parse(b"COFF\n3 1 3\n0 0 0 255 0 0 255\n1 0 0 0 255 0 255\n0 1 0 0 0 255 255\n3 0 1 2 9 9 9\n")
            .unwrap();
        assert_eq!(m.positions[1], Point3::new(1.0, 0.0, 0.0));
        let m = parse(b"NOFF\n2 0 0\n0 0 0 0 0 1\n1 0 0 0 0 -1\n").unwrap();
        assert_eq!(m.normals.unwrap()[1], Vector3::new(0.0, 0.0, -1.0));
        let m = parse(b"2 0\n0 0 0\n1 2 3\n").unwrap();
        assert_eq!(m.positions[1], Point3::new(1.0, 2.0, 3.0));
    }

    #[test]
    fn rejects_what_it_cannot_read() {
        for (text, expect) in [
            (&b"OFF BINARY\n"[..], "binary"),
            (b"4OFF\n1 0 0\n0 0 0 0\n", "4-D"),
            (b"XOFF\n1 0 0\n", "unknown OFF header"),
            (
                b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n2 0 1\n",
                "line 6: face 0 has 2",
            ),
            (
                b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n",
                "out of range",
            ),
            (
                b"OFF\n3 1 0\n0 0 0\n1 0 0\n",
                "line 5: unexpected end of file: expected vertex 2",
            ),
            (
                b"OFF\n1 0 0\n0 zero 0\n",
                "line 3: bad vertex coordinate 'zero'",
            ),
            (b"OFF\n-1 0 0\n", "bad vertex count"),
        ] {
            let err = parse(text).expect_err(expect);
            assert!(
                err.message.contains(expect),
                "{err} does not contain {expect}"
            );
        }
    }
}
