//! Mesh file I/O: round trips, hand-written files of every format, and bad input (errors,
//! never panics).

use std::path::{Path, PathBuf};

use gisd::io::{
    parse_mesh, read_mesh, write_ply, FileError, MeshData, MeshFormat, PlyEncoding, PlyOutput,
    Precision, ScalarProperty, ScalarValues, VertexColors,
};
use nalgebra::{Point3, Vector3};
use ply_rs_bw::parser::Parser;
use ply_rs_bw::ply::{DefaultElement, Property};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A fresh scratch directory for one test.
fn scratch(test: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("io").join(test);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A cube (8 vertices, 12 triangles, outward counter-clockwise) with float32-exact
/// coordinates and unit normals pointing away from its centre.
fn cube() -> MeshData {
    let positions: Vec<Point3<f64>> = (0..8)
        .map(|i| {
            let c = |bit: u32| if i & (1 << bit) != 0 { 0.75 } else { -0.5 };
            Point3::new(c(0), c(1), c(2))
        })
        .collect();
    let centre = Point3::new(0.125, 0.125, 0.125);
    let normals = positions.iter().map(|p| (p - centre).normalize()).collect();
    let quads = [
        [0, 2, 3, 1],
        [4, 5, 7, 6],
        [0, 1, 5, 4],
        [2, 6, 7, 3],
        [0, 4, 6, 2],
        [1, 3, 7, 5],
    ];
    let triangles = quads
        .iter()
        .flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]])
        .collect();
    MeshData {
        positions,
        normals: Some(normals),
        triangles,
    }
}

/// `m`'s normals rounded to float32, as a float PLY stores them.
fn normals_f32(m: &MeshData) -> Option<Vec<Vector3<f64>>> {
    m.normals
        .as_ref()
        .map(|n| n.iter().map(|v| v.map(|c| c as f32 as f64)).collect())
}

fn as_output<'a>(m: &'a MeshData, encoding: PlyEncoding) -> PlyOutput<'a> {
    PlyOutput {
        positions: &m.positions,
        normals: m.normals.as_deref(),
        triangles: &m.triangles,
        encoding,
        ..Default::default()
    }
}

#[test]
fn ply_round_trips_in_both_encodings_and_precisions() {
    let dir = scratch("ply_round_trip");
    let m = cube();
    for encoding in [PlyEncoding::BinaryLittleEndian, PlyEncoding::Ascii] {
        for precision in [Precision::Single, Precision::Double] {
            let path = dir.join(format!("cube-{encoding:?}-{precision:?}.ply"));
            let out = PlyOutput {
                precision,
                ..as_output(&m, encoding)
            };
            write_ply(&path, &out).unwrap();
            let back = read_mesh(&path).unwrap();
            assert_eq!(back.positions, m.positions, "{path:?}");
            assert_eq!(back.triangles, m.triangles, "{path:?}");
            let expected = match precision {
                Precision::Single => normals_f32(&m),
                Precision::Double => m.normals.clone(),
            };
            assert_eq!(back.normals, expected, "{path:?}");
        }
    }
}

#[test]
fn point_cloud_ply_keeps_normals_and_has_no_face_element() {
    let dir = scratch("ply_points");
    let m = MeshData {
        triangles: Vec::new(),
        ..cube()
    };
    let path = dir.join("points.PLY");
    write_ply(&path, &as_output(&m, PlyEncoding::BinaryLittleEndian)).unwrap();
    let back = read_mesh(&path).unwrap();
    assert!(back.is_point_cloud());
    assert_eq!(back.positions, m.positions);
    assert_eq!(back.normals, normals_f32(&m));
    let header = std::fs::read(&path).unwrap();
    assert!(!String::from_utf8_lossy(&header).contains("element face"));
}

#[test]
fn ply_colours_and_scalars_read_back_through_an_independent_parser() {
    let dir = scratch("ply_attributes");
    let m = cube();
    let colors: Vec<[u8; 4]> = (0..8u8).map(|i| [i, 2 * i, 255 - i, 128]).collect();
    let k1: Vec<f32> = (0..8).map(|i| i as f32 * 0.5 - 1.0).collect();
    let quality: Vec<f64> = (0..8).map(|i| 1.0 / (i as f64 + 3.0)).collect();
    let scalars = [
        ScalarProperty {
            name: "k1",
            values: ScalarValues::Float(&k1),
        },
        ScalarProperty {
            name: "quality",
            values: ScalarValues::Double(&quality),
        },
    ];
    for encoding in [PlyEncoding::BinaryLittleEndian, PlyEncoding::Ascii] {
        let path = dir.join(format!("attributes-{encoding:?}.ply"));
        let out = PlyOutput {
            colors: Some(VertexColors::Rgba(&colors)),
            scalars: &scalars,
            ..as_output(&m, encoding)
        };
        write_ply(&path, &out).unwrap();
        let mut file = std::fs::File::open(&path).unwrap();
        let ply = Parser::<DefaultElement>::new().read_ply(&mut file).unwrap();
        let vertices = &ply.payload["vertex"];
        assert_eq!(vertices.len(), 8);
        for (i, v) in vertices.iter().enumerate() {
            assert_eq!(v["red"], Property::UChar(colors[i][0]));
            assert_eq!(v["blue"], Property::UChar(colors[i][2]));
            assert_eq!(v["alpha"], Property::UChar(128));
            assert_eq!(v["k1"], Property::Float(k1[i]));
            assert_eq!(v["quality"], Property::Double(quality[i]));
        }
        let faces = &ply.payload["face"];
        assert_eq!(faces.len(), 12);
        assert_eq!(
            faces[1]["vertex_indices"],
            Property::ListUInt(m.triangles[1].to_vec())
        );
    }
}

#[test]
fn writer_rejects_inconsistent_data() {
    let dir = scratch("ply_invalid");
    let m = cube();
    let short = [1.0f32; 7];
    let scalars = [ScalarProperty {
        name: "k1",
        values: ScalarValues::Float(&short),
    }];
    let bad_name = [ScalarProperty {
        name: "red",
        values: ScalarValues::Float(&[0.0; 8]),
    }];
    let bad_triangle = [[0, 1, 8]];
    let cases = [
        PlyOutput {
            scalars: &scalars,
            ..as_output(&m, PlyEncoding::Ascii)
        },
        PlyOutput {
            scalars: &bad_name,
            ..as_output(&m, PlyEncoding::Ascii)
        },
        PlyOutput {
            triangles: &bad_triangle,
            ..as_output(&m, PlyEncoding::Ascii)
        },
        PlyOutput {
            normals: Some(&m.normals.as_ref().unwrap()[..3]),
            ..as_output(&m, PlyEncoding::Ascii)
        },
    ];
    for out in cases {
        let path = dir.join("bad.ply");
        let err = write_ply(&path, &out).unwrap_err();
        assert!(matches!(err, FileError::InvalidOutput { .. }), "{err}");
        assert!(!path.exists(), "nothing is written for invalid data");
    }
}

/// OBJ text of `m` (vertices, normals, faces with `v//vn` corners).
fn to_obj(m: &MeshData) -> String {
    let mut s = String::from("# cube\no cube\n");
    for p in &m.positions {
        s += &format!("v {} {} {}\n", p.x, p.y, p.z);
    }
    for n in m.normals.iter().flatten() {
        s += &format!("vn {} {} {}\n", n.x, n.y, n.z);
    }
    for t in &m.triangles {
        let c = |v: u32| format!("{0}//{0}", v + 1);
        s += &format!("f {} {} {}\n", c(t[0]), c(t[1]), c(t[2]));
    }
    s
}

/// NOFF text of `m`.
fn to_off(m: &MeshData) -> String {
    let mut s = format!(
        "NOFF\n# cube\n{} {} 0\n",
        m.positions.len(),
        m.triangles.len()
    );
    for (p, n) in m.positions.iter().zip(m.normals.iter().flatten()) {
        s += &format!("{} {} {} {} {} {}\n", p.x, p.y, p.z, n.x, n.y, n.z);
    }
    for t in &m.triangles {
        s += &format!("3 {} {} {}\n", t[0], t[1], t[2]);
    }
    s
}

#[test]
fn obj_and_off_round_trip_exactly() {
    let dir = scratch("text_round_trip");
    let m = cube();
    for (name, text) in [("cube.obj", to_obj(&m)), ("cube.Off", to_off(&m))] {
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        // Rust prints f64 with round-trip precision, so the text formats are exact.
        assert_eq!(read_mesh(&path).unwrap(), m, "{name}");
    }
}

#[test]
fn hand_written_ascii_files_with_quads_comments_and_normals() {
    // The same unit square as two triangles, in every format, with CRLF line ends in OBJ.
    let square = [
        Point3::new(0.0, 0.0, 0.0),
        Point3::new(1.0, 0.0, 0.0),
        Point3::new(1.0, 1.0, 0.0),
        Point3::new(0.0, 1.0, 0.0),
    ];
    let up = Vector3::new(0.0, 0.0, 1.0);
    let ply = "ply\nformat ascii 1.0\ncomment a quad\nelement vertex 4\n\
               property double x\nproperty double y\nproperty double z\n\
               property float nx\nproperty float ny\nproperty float nz\n\
               property uchar flags\nelement face 1\nproperty uchar intensity\n\
               property list uchar int vertex_index\nend_header\n\
               0 0 0 0 0 1 7\n1 0 0 0 0 1 7\n1 1 0 0 0 1 7\n0 1 0 0 0 1 7\n9 4 0 1 2 3\n";
    let obj = "# a quad\r\nv 0 0 0\r\nv 1 0 0\r\nv 1 1 0 1.0\r\nv 0 1 0 # last\r\n\
               vn 0 0 1\r\nvt 0 0\r\ng quad\r\ns off\r\nf 1/1/1 2/1/1 3/1/1 4/1/1\r\n";
    let off = "OFF # keyword\n# counts follow\n\n4 1 4\n0 0 0\n1 0 0 # vertex 1\n1 1 0\n\
               0 1 0\n4 0 1 2 3 255 0 0\n";
    for (format, text, normals) in [
        (MeshFormat::Ply, ply, true),
        (MeshFormat::Obj, obj, true),
        (MeshFormat::Off, off, false),
    ] {
        let m = parse_mesh(text.as_bytes(), format).unwrap_or_else(|e| panic!("{format:?}: {e}"));
        assert_eq!(m.positions, square, "{format:?}");
        assert_eq!(m.triangles, vec![[0, 1, 2], [0, 2, 3]], "{format:?}");
        assert_eq!(m.normals, normals.then(|| vec![up; 4]), "{format:?}");
    }
}

/// A binary PLY of two triangles (one quad face) with float coordinates and a `ushort`
/// index list, in either byte order.
fn binary_quad_ply(big_endian: bool) -> Vec<u8> {
    let order = if big_endian { "big" } else { "little" };
    let mut bytes = format!(
        "ply\nformat binary_{order}_endian 1.0\nelement vertex 4\nproperty float x\n\
         property float y\nproperty float z\nelement face 1\n\
         property list uchar ushort vertex_indices\nend_header\n"
    )
    .into_bytes();
    for p in [
        [0.0f32, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [1.0, 1.0, 0.0],
        [0.0, 1.0, 0.5],
    ] {
        for c in p {
            bytes.extend(if big_endian {
                c.to_be_bytes()
            } else {
                c.to_le_bytes()
            });
        }
    }
    bytes.push(4);
    for i in [0u16, 1, 2, 3] {
        bytes.extend(if big_endian {
            i.to_be_bytes()
        } else {
            i.to_le_bytes()
        });
    }
    bytes
}

#[test]
fn binary_ply_in_both_byte_orders() {
    for big_endian in [false, true] {
        let m = parse_mesh(&binary_quad_ply(big_endian), MeshFormat::Ply).unwrap();
        assert_eq!(m.positions[3], Point3::new(0.0, 1.0, 0.5));
        assert_eq!(m.triangles, vec![[0, 1, 2], [0, 2, 3]]);
        assert_eq!(m.normals, None);
    }
}

/// Small valid files of every format and encoding.
fn samples(test: &str) -> Vec<(&'static str, MeshFormat, Vec<u8>)> {
    let m = cube();
    let dir = scratch(test);
    let ply = |encoding| {
        let path = dir.join("s.ply");
        write_ply(&path, &as_output(&m, encoding)).unwrap();
        std::fs::read(&path).unwrap()
    };
    vec![
        (
            "binary PLY",
            MeshFormat::Ply,
            ply(PlyEncoding::BinaryLittleEndian),
        ),
        ("ASCII PLY", MeshFormat::Ply, ply(PlyEncoding::Ascii)),
        ("big-endian PLY", MeshFormat::Ply, binary_quad_ply(true)),
        ("OBJ", MeshFormat::Obj, to_obj(&m).into_bytes()),
        ("OFF", MeshFormat::Off, to_off(&m).into_bytes()),
    ]
}

#[test]
fn every_truncation_is_an_error_or_the_whole_file() {
    for (name, format, bytes) in samples("truncation") {
        let full = parse_mesh(&bytes, format).unwrap();
        for len in 0..bytes.len() {
            match parse_mesh(&bytes[..len], format) {
                Err(e) => assert!(!e.message.is_empty()),
                // OBJ has no counts: a cut at a line end is a smaller valid file.
                Ok(m) if format == MeshFormat::Obj => {
                    assert!(m.positions.len() <= full.positions.len());
                    assert!(m.triangles.len() <= full.triangles.len());
                }
                // PLY and OFF announce their counts, so only a cut inside the trailing
                // newline (or the last index of a one-digit face) leaves a complete file.
                Ok(m) => {
                    assert!(len + 2 >= bytes.len(), "{name}: cut at {len} accepted");
                    assert_eq!(m.positions, full.positions, "{name}: cut at {len}");
                }
            }
        }
    }
}

#[test]
fn corrupted_bytes_never_panic() {
    // 2000 random corruptions per file (1–8 bytes overwritten or the file cut); any
    // outcome but a panic or a runaway allocation is fine.
    let mut rng = ChaCha8Rng::seed_from_u64(10);
    for (_, format, bytes) in samples("corruption") {
        for _ in 0..2000 {
            let mut b = bytes.clone();
            for _ in 0..rng.random_range(1..=8) {
                let i = rng.random_range(0..b.len());
                b[i] = match rng.random_range(0..4) {
                    0 => b'9',
                    1 => b'-',
                    2 => b'\n',
                    _ => rng.random(),
                };
            }
            b.truncate(rng.random_range(b.len() / 2..=b.len()));
            let _ = parse_mesh(&b, format);
        }
    }
}

#[test]
fn inconsistent_files_name_the_problem() {
    let ply_header = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n\
                      property float y\nproperty float z\nelement face 1\n\
                      property list uchar int vertex_indices\nend_header\n";
    let cases: &[(MeshFormat, String, &str)] = &[
        (
            MeshFormat::Ply,
            format!("{ply_header}0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n"),
            "line 13: face 0: vertex index 3 out of range (3 vertices)",
        ),
        (
            MeshFormat::Ply,
            format!("{ply_header}0 0 0\n1 zz 0\n0 1 0\n3 0 1 2\n"),
            "line 11: 'vertex' element 1 of 3: cannot read '1 zz 0'",
        ),
        (
            MeshFormat::Ply,
            ply_header.replace("uchar int", "uchar float") + "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n",
            "'vertex_indices' with declared type List(UChar, Float) is unsupported",
        ),
        (
            MeshFormat::Ply,
            format!("{ply_header}0 0 0\n1 0 0\n0 1 0\n3 0 -1 2\n"),
            "face 0: negative vertex index",
        ),
        (
            MeshFormat::Ply,
            format!("{ply_header}0 0 0\n1 0 0\n"),
            "'vertex' element 2 of 3: unexpected end of file",
        ),
        (
            MeshFormat::Ply,
            format!("{ply_header}0 0 0\n1 0 0\n0 1 0\n2 0 1\n"),
            "face 0 has 2 vertices",
        ),
        (
            MeshFormat::Ply,
            ply_header.replace("property float z\n", ""),
            "no 'z' property",
        ),
        (
            MeshFormat::Ply,
            "ply\nformat ascii 1.0\nelement vertex 4000000000\nproperty float x\n\
             property float y\nproperty float z\nend_header\n0 0 0\n"
                .to_string(),
            "'vertex' element 1 of 4000000000: unexpected end of file",
        ),
        (MeshFormat::Ply, "solid stl\n".to_string(), "bad PLY header"),
        (
            MeshFormat::Off,
            "OFF\n4000000000 0 0\n0 0 0\n".to_string(),
            "line 4: unexpected end of file: expected vertex 1 of 4000000000",
        ),
        (
            MeshFormat::Obj,
            "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n".to_string(),
            "line 4: face corner '4': vertex index 4 out of range",
        ),
    ];
    for (format, text, expect) in cases {
        let err = parse_mesh(text.as_bytes(), *format).unwrap_err();
        assert!(
            err.message.contains(expect),
            "{format:?}: '{err}' lacks '{expect}'"
        );
    }
}

#[test]
fn file_errors_name_the_path() {
    let dir = scratch("file_errors");
    let missing = dir.join("missing.off");
    let err = read_mesh(&missing).unwrap_err();
    assert!(matches!(err, FileError::Io { .. }), "{err}");
    assert!(err.to_string().contains("missing.off"), "{err}");

    let stl = dir.join("mesh.stl");
    std::fs::write(&stl, "solid\n").unwrap();
    let err = read_mesh(&stl).unwrap_err();
    assert!(matches!(err, FileError::UnsupportedFormat { .. }), "{err}");

    let bad = dir.join("bad.off");
    std::fs::write(&bad, "OFF\n1 0 0\n0 0\n").unwrap();
    let err = read_mesh(&bad).unwrap_err();
    assert!(matches!(err, FileError::Parse { .. }), "{err}");
    assert!(err.to_string().contains("bad.off: line 3:"), "{err}");
    // Library callers get it as an invalid argument with the same message.
    let lib: gisd::Error = err.into();
    assert!(matches!(lib, gisd::Error::InvalidArgument(ref m) if m.contains("bad.off")));
}
