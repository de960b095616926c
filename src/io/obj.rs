//! Wavefront OBJ reader (geometry only).
//!
//! A small parser of our own rather than `tobj`: tobj renumbers vertices in the order
//! faces first use them and drops vertices no face uses, so per-vertex results could not
//! be given back in the file's vertex order and a point-cloud OBJ (only `v` lines) would
//! read as empty; it also parses coordinates as 32-bit floats by default.
//!
//! Reads `v x y z [w | r g b]` (extra values ignored), `vn x y z`, and
//! `f v1 v2 v3 …` faces whose corners are `v`, `v/vt`, `v//vn` or `v/vt/vn` (1-based,
//! negative = relative to the vertices so far), fan-triangulating polygons; every other
//! statement (`vt`, `l`, `p`, `o`, `g`, `s`, `usemtl`, `mtllib`, …) is ignored. Normals
//! are kept per vertex when every vertex gets one: from the faces' `vn` references, or,
//! in a file without faces, from `vn` lines given one per `v` line.

use nalgebra::{Point3, Vector3};

use super::text::{Line, Lines};
use super::{fan_triangulate, MeshData, ParseError};

/// Parses an OBJ file held in memory.
pub fn parse(bytes: &[u8]) -> Result<MeshData, ParseError> {
    let mut positions: Vec<Point3<f64>> = Vec::new();
    let mut file_normals: Vec<Vector3<f64>> = Vec::new();
    // Per vertex: index into `file_normals` from the first face corner naming one.
    let mut vertex_normal: Vec<Option<u32>> = Vec::new();
    let mut triangles = Vec::new();
    let mut polygon = Vec::new();
    for line in Lines::new(bytes) {
        let mut line = line?;
        match line.tokens.next() {
            Some("v") => {
                positions.push(Point3::from(line.parse3("vertex coordinate")?));
                vertex_normal.push(None);
            }
            Some("vn") => file_normals.push(Vector3::from(line.parse3("normal coordinate")?)),
            Some("f") => {
                polygon.clear();
                while let Some(corner) = line.tokens.next() {
                    let (v, n) = parse_corner(corner, &line, positions.len(), file_normals.len())?;
                    if let (Some(n), Some(slot)) = (n, vertex_normal.get_mut(v as usize)) {
                        slot.get_or_insert(n);
                    }
                    polygon.push(v);
                }
                if polygon.len() < 3 {
                    return Err(ParseError::at_line(
                        line.number,
                        format!("face with {} vertices (at least 3 needed)", polygon.len()),
                    ));
                }
                fan_triangulate(&polygon, &mut triangles);
            }
            _ => {}
        }
    }
    if positions.len() > u32::MAX as usize {
        return Err(ParseError::new(format!(
            "{} vertices are more than 32-bit indices can address",
            positions.len()
        )));
    }
    let normals = if triangles.is_empty() {
        (!file_normals.is_empty() && file_normals.len() == positions.len()).then_some(file_normals)
    } else {
        vertex_normal
            .iter()
            .map(|n| n.and_then(|n| file_normals.get(n as usize).copied()))
            .collect()
    };
    Ok(MeshData {
        positions,
        normals,
        triangles,
    })
}

/// Parses one face corner `v[/vt[/vn]]` into a 0-based vertex index and normal index.
fn parse_corner(
    corner: &str,
    line: &Line,
    n_vertices: usize,
    n_normals: usize,
) -> Result<(u32, Option<u32>), ParseError> {
    let mut parts = corner.split('/');
    let v = resolve(parts.next(), n_vertices, "vertex", corner, line)?;
    let _texture = parts.next();
    let n = match parts.next() {
        Some("") | None => None,
        some => Some(resolve(some, n_normals, "normal", corner, line)?),
    };
    if parts.next().is_some() {
        return Err(ParseError::at_line(
            line.number,
            format!("bad face corner '{corner}'"),
        ));
    }
    Ok((v, n))
}

/// A 1-based or negative (relative) OBJ index into `count` items, as a 0-based index.
fn resolve(
    token: Option<&str>,
    count: usize,
    what: &str,
    corner: &str,
    line: &Line,
) -> Result<u32, ParseError> {
    let bad =
        |why: String| ParseError::at_line(line.number, format!("face corner '{corner}': {why}"));
    let token = token.unwrap_or("");
    let index: i64 = token
        .parse()
        .map_err(|_| bad(format!("bad {what} index '{token}'")))?;
    let count_i = i64::try_from(count).unwrap_or(i64::MAX);
    let resolved = if index > 0 {
        index - 1
    } else {
        count_i.saturating_add(index)
    };
    if index == 0 || resolved < 0 || resolved >= count_i {
        return Err(bad(format!(
            "{what} index {index} out of range ({count} defined so far)"
        )));
    }
    u32::try_from(resolved).map_err(|_| bad(format!("{what} index {index} too large")))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn corners_in_every_form_and_relative_indices() {
        let text = b"v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\n\
                     f 1/1/1 2//1 -2/1 4\n";
        let m = parse(text).unwrap();
        assert_eq!(m.triangles, vec![[0, 1, 2], [0, 2, 3]]);
        // Vertex 3 has no normal reference, so normals are not per vertex.
        assert_eq!(m.normals, None);
    }

    #[test]
    fn point_cloud_keeps_parallel_normals() {
        let m = parse(b"v 0 0 0\nvn 0 0 1\nv 1 0 0\nvn 1 0 0\n").unwrap();
        assert!(m.is_point_cloud());
        assert_eq!(m.normals.unwrap()[1], Vector3::new(1.0, 0.0, 0.0));
    }

    #[test]
    fn rejects_bad_faces() {
        for (text, expect) in [
            (&b"v 0 0 0\nv 1 0 0\nf 1 2\n"[..], "line 3: face with 2"),
            (
                b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n",
                "vertex index 4 out of range",
            ),
            (
                b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 0\n",
                "vertex index 0 out of range",
            ),
            (
                b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 -4\n",
                "vertex index -4 out of range",
            ),
            (
                b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3//1\n",
                "normal index 1 out of range",
            ),
            (
                b"v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nf 1 2 3/1/1/1\n",
                "bad face corner",
            ),
            (b"v 0 0\n", "line 1: missing vertex coordinate"),
            (b"v 0 0 x\n", "bad vertex coordinate 'x'"),
        ] {
            let err = parse(text).expect_err(expect);
            assert!(
                err.message.contains(expect),
                "{err} does not contain {expect}"
            );
        }
    }
}
