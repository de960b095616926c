//! The `gisd` binary end to end: info, curvature (PLY and CSV), scene, demo, and the exit
//! codes and messages of bad invocations.

#[path = "common/cgal_data.rs"]
mod cgal_data;
#[path = "common/surface_shapes.rs"]
mod surface_shapes;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use gisd::io::{read_mesh, write_ply, PlyOutput, CURVATURE_CSV_HEADER};
use nalgebra::{Point3, Vector3};
use ply_rs_bw::parser::Parser;
use ply_rs_bw::ply::{DefaultElement, Property};

/// A fresh scratch directory for one test.
fn scratch(test: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("cli")
        .join(test);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Runs `gisd` with `args` (never with a terminal, so no progress bars).
fn gisd(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_gisd"))
        .args(args)
        .output()
        .expect("gisd runs")
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Asserts `o` failed with exit code `code` and a `gisd: error:` message containing
/// every string of `expect`.
fn assert_fails(o: &Output, code: i32, expect: &[&str]) {
    let err = stderr(o);
    assert_eq!(o.status.code(), Some(code), "stderr: {err}");
    for e in expect {
        assert!(err.contains(e), "'{err}' lacks '{e}'");
    }
}

fn assert_ok(o: &Output) {
    assert!(o.status.success(), "exit {:?}: {}", o.status, stderr(o));
}

/// The unit icosphere of `levels` subdivisions.
fn icosphere(levels: u32) -> (Vec<Point3<f64>>, Vec<[u32; 3]>) {
    let m = surface_shapes::icosphere(1.0, levels);
    (m.positions, m.triangles)
}

/// Writes the icosphere of `levels` subdivisions as OFF (level 4: 2562 vertices, 5120
/// triangles, edges ≈ 0.08; level 5: 10242 vertices).
fn write_sphere_off(path: &Path, levels: u32) -> (Vec<Point3<f64>>, Vec<[u32; 3]>) {
    let (v, f) = icosphere(levels);
    write_off(path, &v, &f);
    (v, f)
}

/// Writes a triangle mesh as ASCII OFF.
fn write_off(path: &Path, positions: &[Point3<f64>], triangles: &[[u32; 3]]) {
    let mut s = format!("OFF\n{} {} 0\n", positions.len(), triangles.len());
    for p in positions {
        s += &format!("{} {} {}\n", p.x, p.y, p.z);
    }
    for t in triangles {
        s += &format!("3 {} {} {}\n", t[0], t[1], t[2]);
    }
    std::fs::write(path, s).unwrap();
}

/// The numbers of a CSV table after its header line.
fn csv_rows(text: &str) -> Vec<Vec<f64>> {
    text.lines()
        .skip(1)
        .map(|l| {
            l.split(',')
                .map(|s| s.parse().unwrap_or_else(|_| panic!("not a number: {s}")))
                .collect()
        })
        .collect()
}

#[test]
fn info_reports_mesh_size_extent_scale_and_samples() {
    let dir = scratch("info");
    let path = dir.join("sphere.off");
    let (v, f) = write_sphere_off(&path, 4);
    let file = path.to_str().unwrap();

    let o = gisd(&["info", file]);
    assert_ok(&o);
    let text = stdout(&o);
    for line in [
        "kind       mesh",
        "vertices   2562",
        "triangles  5120",
        "(automatic)",
    ] {
        assert!(text.contains(line), "{text} lacks {line}");
    }

    let json = |args: &[&str]| -> serde_json::Value {
        let o = gisd(args);
        assert_ok(&o);
        serde_json::from_slice(&o.stdout).expect("--json prints JSON")
    };
    let auto = json(&["info", file, "--json"]);
    assert_eq!(auto["vertices"], v.len());
    assert_eq!(auto["triangles"], f.len());
    assert_eq!(auto["kind"], "mesh");
    assert_eq!(auto["scale_automatic"], true);
    // The icosphere's extreme vertices lie on the unit sphere, close to the axes.
    for i in 0..3 {
        let hi = auto["bounding_box"]["max"][i].as_f64().unwrap();
        let lo = auto["bounding_box"]["min"][i].as_f64().unwrap();
        assert!(
            (0.95..=1.0).contains(&hi) && (-1.0..=-0.95).contains(&lo),
            "{auto}"
        );
    }
    let diagonal = auto["diagonal"].as_f64().unwrap();
    assert!((diagonal - 12f64.sqrt()).abs() < 0.1, "{diagonal}");
    assert!(auto["scale"].as_f64().unwrap() > 0.0);

    // An explicit ε is used as given; a coarser ε gives fewer samples.
    let fine = json(&["info", file, "--json", "--scale", "0.1"]);
    let coarse = json(&["info", "--scale", "0.2", file, "--json"]);
    assert_eq!(fine["scale"], 0.1);
    assert_eq!(fine["scale_automatic"], false);
    let (n_fine, n_coarse) = (
        fine["samples"].as_u64().unwrap(),
        coarse["samples"].as_u64().unwrap(),
    );
    // Poisson-disk samples at spacing ∝ ε: about 4× fewer at 2× ε; "fewer by at least 2×"
    // leaves room for the sampler's boundary effects.
    assert!(
        n_coarse > 0 && 2 * n_coarse < n_fine,
        "{n_fine} vs {n_coarse}"
    );
}

#[test]
fn info_on_a_point_cloud_with_normals() {
    let dir = scratch("info_points");
    let (v, _) = icosphere(3);
    let normals: Vec<Vector3<f64>> = v.iter().map(|p| p.coords).collect();
    let path = dir.join("points.ply");
    let out = PlyOutput {
        positions: &v,
        normals: Some(&normals),
        ..Default::default()
    };
    write_ply(&path, &out).unwrap();
    let o = gisd(&["info", path.to_str().unwrap(), "--json"]);
    assert_ok(&o);
    let info: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(info["kind"], "points");
    assert_eq!(info["vertices"], v.len());
    assert_eq!(info["triangles"], 0);
    assert!(info["samples"].as_u64().unwrap() > 0);
}

#[test]
fn curvature_csv_of_the_unit_sphere() {
    let dir = scratch("curvature_csv");
    let sphere = dir.join("sphere.off");
    let (v, _) = write_sphere_off(&sphere, 5);
    let run = |threads: &str| {
        let csv = dir.join(format!("k{threads}.CSV"));
        let o = gisd(&[
            "curvature",
            sphere.to_str().unwrap(),
            "-o",
            csv.to_str().unwrap(),
            "--threads",
            threads,
            "-q",
        ]);
        assert_ok(&o);
        assert_eq!(stderr(&o), "", "--quiet prints nothing");
        std::fs::read_to_string(&csv).unwrap()
    };
    let text = run("2");
    assert_eq!(text, run("1"), "results do not depend on the thread count");
    assert_eq!(text.lines().next(), Some(CURVATURE_CSV_HEADER));
    let rows = csv_rows(&text);
    assert_eq!(rows.len(), v.len(), "one row per input vertex");
    let (mut err_k1, mut err_k2, mut err_gauss) = (0.0, 0.0, 0.0);
    for (i, r) in rows.iter().enumerate() {
        assert_eq!(r.len(), 14);
        assert_eq!(r[0], i as f64);
        let (d1, d2, n) = (
            Vector3::new(r[3], r[4], r[5]),
            Vector3::new(r[6], r[7], r[8]),
            Vector3::new(r[9], r[10], r[11]),
        );
        // Unit, mutually orthogonal frame; the normal points outward (along the position).
        for (a, b) in [(d1, d2), (d1, n), (d2, n)] {
            assert!(a.dot(&b).abs() < 1e-6, "row {i}: frame not orthogonal");
        }
        assert!((n.norm() - 1.0).abs() < 1e-6 && (d1.norm() - 1.0).abs() < 1e-6);
        assert!(
            n.dot(&v[i].coords) > 0.99,
            "row {i}: normal {n:?} not outward"
        );
        err_k1 += (r[1] - 1.0).abs();
        err_k2 += (r[2] - 1.0).abs();
        err_gauss += (r[13] - 1.0).abs();
    }
    let n = rows.len() as f64;
    // The unit sphere has κ1 = κ2 = K = 1. The curvature issue asks for a mean relative
    // error ≤ 2% on clean analytic meshes; K (a product, from the noisier square-window
    // second pass) gets the sum of two such errors, 3%.
    for (name, err, tol) in [
        ("k1", err_k1, 0.02),
        ("k2", err_k2, 0.02),
        ("gaussian", err_gauss, 0.03),
    ] {
        assert!(err / n < tol, "mean |{name} − 1| = {}", err / n);
    }
}

#[test]
fn curvature_of_a_point_cloud_with_normals_from_obj() {
    let dir = scratch("curvature_points");
    let (v, _) = icosphere(5);
    // Points on the unit sphere, each followed by its outward normal.
    let text: String = v
        .iter()
        .map(|p| format!("v {0} {1} {2}\nvn {0} {1} {2}\n", p.x, p.y, p.z))
        .collect();
    let obj = dir.join("points.obj");
    std::fs::write(&obj, text).unwrap();
    let csv = dir.join("k.csv");
    let o = gisd(&[
        "curvature",
        obj.to_str().unwrap(),
        "-o",
        csv.to_str().unwrap(),
    ]);
    assert_ok(&o);
    let text = std::fs::read_to_string(&csv).unwrap();
    let k: Vec<(f64, f64)> = csv_rows(&text).iter().map(|r| (r[1], r[2])).collect();
    assert_eq!(k.len(), v.len(), "one row per point");
    // The points lie exactly on the sphere and the given normals fix the sign: only the
    // fit's own bias remains (measured ≈ 0.4% at the automatic ε), so 1%.
    let mean_err = k
        .iter()
        .map(|(k1, k2)| (k1 - 1.0).abs() + (k2 - 1.0).abs())
        .sum::<f64>()
        / (2.0 * k.len() as f64);
    assert!(mean_err < 0.01, "mean |κ − 1| = {mean_err}");
}

#[test]
fn curvature_ply_keeps_the_mesh_and_adds_properties() {
    let dir = scratch("curvature_ply");
    let sphere = dir.join("sphere.off");
    let (v, f) = write_sphere_off(&sphere, 5);
    let ply = dir.join("k.ply");
    let o = gisd(&[
        "curvature",
        sphere.to_str().unwrap(),
        "-o",
        ply.to_str().unwrap(),
        "--quality",
        "mean",
    ]);
    assert_ok(&o);
    assert!(
        stderr(&o).contains("wrote"),
        "status message: {}",
        stderr(&o)
    );

    let back = read_mesh(&ply).unwrap();
    assert_eq!(back.triangles, f);
    // Positions are written as float32.
    for (a, b) in back.positions.iter().zip(&v) {
        assert!((a - b).norm() < 1e-6);
    }
    let normals = back.normals.expect("fitted normals are written");
    assert!(normals.iter().zip(&v).all(|(n, p)| n.dot(&p.coords) > 0.99));

    let mut file = std::fs::File::open(&ply).unwrap();
    let parsed = Parser::<DefaultElement>::new().read_ply(&mut file).unwrap();
    let value = |e: &DefaultElement, name: &str| match e[name] {
        Property::Float(x) => x as f64,
        ref other => panic!("{name} is {other:?}"),
    };
    let vertices = &parsed.payload["vertex"];
    assert_eq!(vertices.len(), v.len());
    let mut mean_err = 0.0;
    for e in vertices {
        let (k1, k2) = (value(e, "k1"), value(e, "k2"));
        // `quality` repeats the mean curvature (float32 arithmetic on float32 values).
        assert!((value(e, "quality") - 0.5 * (k1 + k2)).abs() < 1e-6);
        value(e, "gaussian");
        value(e, "crease");
        mean_err += (k1 - 1.0).abs();
    }
    // Same tolerance and reason as in the CSV test.
    assert!(mean_err / (v.len() as f64) < 0.02);
}

#[test]
fn scene_writes_a_mesh_and_its_ground_truth() {
    let dir = scratch("scene");
    let (ply, gt) = (dir.join("relief.ply"), dir.join("relief.gt.json"));
    let o = gisd(&[
        "scene",
        "relief-rigid",
        "-o",
        ply.to_str().unwrap(),
        "--gt",
        gt.to_str().unwrap(),
        "--vertices",
        "20000",
        "--seed",
        "3",
    ]);
    assert_ok(&o);
    let mesh = read_mesh(&ply).unwrap();
    // The scene generator meets the requested count within 1%.
    let n = mesh.positions.len();
    assert!((19_800..=20_200).contains(&n), "{n} vertices");
    assert!(!mesh.triangles.is_empty());
    let truth: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&gt).unwrap()).unwrap();
    let groups = truth["groups"].as_array().unwrap();
    assert!(!groups.is_empty());
    for instance in groups[0]["instances"].as_array().unwrap() {
        let indices = instance.as_array().unwrap();
        assert!(!indices.is_empty());
        assert!(indices.iter().all(|i| (i.as_u64().unwrap() as usize) < n));
    }
}

#[test]
fn demo_runs_without_input_and_writes_its_ply() {
    let dir = scratch("demo");
    let o = gisd(&[
        "demo",
        "--out-dir",
        dir.to_str().unwrap(),
        "--vertices",
        "20000",
    ]);
    assert_ok(&o);
    let text = stdout(&o);
    for word in [
        "relief-rigid",
        "samples",
        "sampling",
        "curvature",
        "k1",
        "wrote",
    ] {
        assert!(text.contains(word), "{text} lacks {word}");
    }
    let mesh = read_mesh(dir.join("demo-curvature.ply")).unwrap();
    assert!((19_800..=20_200).contains(&mesh.positions.len()));
    assert!(text.contains("features"), "{text} lacks the feature graph");
    read_mesh(dir.join("demo-features.ply")).unwrap();
}

#[test]
fn features_writes_the_graph_as_ply_and_json() {
    let dir = scratch("features");
    let input = dir.join("box.off");
    let m = surface_shapes::rounded_box(1.0, 0.06, 12);
    write_off(&input, &m.positions, &m.triangles);
    let (ply, json) = (dir.join("lines.ply"), dir.join("graph.json"));
    let o = gisd(&[
        "features",
        input.to_str().unwrap(),
        "-o",
        ply.to_str().unwrap(),
        "--json",
        json.to_str().unwrap(),
        "--scale",
        "0.05",
    ]);
    assert_ok(&o);

    let graph: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let (vertices, edges) = (
        graph["vertices"].as_array().unwrap(),
        graph["edges"].as_array().unwrap(),
    );
    // The rounded box: a crossing at each corner, an edge along each box edge
    // (tests/features.rs checks the geometry).
    assert_eq!((vertices.len(), edges.len()), (8, 12));
    for v in vertices {
        assert_eq!(v["type"], "crossing");
        assert_eq!(v["sign"], 0);
        assert_eq!(v["position"].as_array().unwrap().len(), 3);
    }
    let mut polyline_points = 0;
    for e in edges {
        for end in ["from", "to"] {
            assert!(e[end].as_u64().unwrap() < 8);
        }
        assert!(e["length"].as_f64().unwrap() > 0.0);
        assert!(e["curvature"].as_f64().unwrap().is_finite());
        assert_eq!(e["tangents"].as_array().unwrap().len(), 2);
        let polyline = e["polyline"].as_array().unwrap();
        // Each polyline starts at its `from` vertex.
        assert_eq!(
            polyline[0],
            vertices[e["from"].as_u64().unwrap() as usize]["position"]
        );
        polyline_points += polyline.len();
    }

    // The PLY holds every polyline point (kind −1, its edge index) and then the vertices.
    let mut file = std::fs::File::open(&ply).unwrap();
    let parsed = Parser::<DefaultElement>::new().read_ply(&mut file).unwrap();
    let points = &parsed.payload["vertex"];
    assert_eq!(points.len(), polyline_points + vertices.len());
    let value = |e: &DefaultElement, name: &str| match e[name] {
        Property::Float(x) => x,
        ref other => panic!("{name} is {other:?}"),
    };
    let kinds: Vec<f32> = points.iter().map(|e| value(e, "kind")).collect();
    let line = kinds.iter().filter(|&&k| k == -1.0).count();
    assert_eq!(line, polyline_points);
    assert!(kinds[line..].iter().all(|&k| k == 0.0), "crossings last");
    let max_edge = points.iter().map(|e| value(e, "edge")).fold(-1.0, f32::max);
    assert_eq!(max_edge, 11.0);
}

#[test]
fn bad_invocations_exit_with_their_documented_codes() {
    let dir = scratch("bad");
    let sphere = dir.join("sphere.off");
    write_sphere_off(&sphere, 4);
    let sphere = sphere.to_str().unwrap();
    let out = dir.join("out.ply");
    let out = out.to_str().unwrap();

    // Usage errors (clap): code 2.
    assert_eq!(gisd(&[]).status.code(), Some(2));
    assert_eq!(gisd(&["frobnicate"]).status.code(), Some(2));
    assert_eq!(gisd(&["curvature", sphere]).status.code(), Some(2));
    assert_eq!(
        gisd(&["info", sphere, "--threads", "many"]).status.code(),
        Some(2)
    );
    assert_eq!(
        gisd(&["scene", "no-such-scene", "-o", out, "--gt", "x.json"])
            .status
            .code(),
        Some(2)
    );
    assert_fails(
        &gisd(&["curvature", sphere, "-o", "k.txt"]),
        2,
        &["gisd: error:", "k.txt", ".ply or .csv"],
    );

    // Files that cannot be read: 3; malformed or unsupported: 4.
    let missing = dir.join("missing.ply");
    assert_fails(
        &gisd(&["info", missing.to_str().unwrap()]),
        3,
        &["gisd: error:", "missing.ply"],
    );
    let truncated = dir.join("truncated.off");
    std::fs::write(&truncated, "OFF\n3 1 0\n0 0 0\n1 0 0\n").unwrap();
    assert_fails(
        &gisd(&["info", truncated.to_str().unwrap()]),
        4,
        &["truncated.off", "line 5", "unexpected end of file"],
    );
    assert_fails(&gisd(&["info", "mesh.stl"]), 4, &["unsupported file type"]);
}

#[test]
fn invalid_parameters_geometry_and_outputs_exit_with_their_codes() {
    let dir = scratch("bad_values");
    let sphere = dir.join("sphere.off");
    write_sphere_off(&sphere, 4);
    let unwritable = dir.join("no-such-dir").join("k.csv");
    assert_fails(
        &gisd(&[
            "curvature",
            sphere.to_str().unwrap(),
            "-o",
            unwritable.to_str().unwrap(),
        ]),
        3,
        &["k.csv"],
    );
    assert_fails(
        &gisd(&["info", sphere.to_str().unwrap(), "--scale", "-1"]),
        5,
        &["gisd: error: invalid argument", "scale"],
    );
    // Eight points on a line: no surface to analyse.
    let line = dir.join("line.obj");
    let text: String = (0..8).map(|i| format!("v {i} 0 0\n")).collect();
    std::fs::write(&line, text).unwrap();
    assert_fails(
        &gisd(&["info", line.to_str().unwrap()]),
        6,
        &["gisd: error: invalid geometry", "line.obj"],
    );
}

/// `gisd info --json` on CGAL's data set (issue 2: elephant, armadillo, fandisk and the point
/// set building.ply): the sample count of each mesh is within 10% of the documented
/// area-based estimate. `scripts/test.sh` fetches the data before `cargo test`; without it
/// (a bare `cargo test`) the test says so and checks nothing, unless
/// `GISD_REQUIRE_CGAL_DATA` is set (as the test command does).
#[test]
fn info_on_cgal_data() {
    let Some(data) = cgal_data::cgal_data("meshes/elephant.off") else {
        return;
    };
    for file in [
        "meshes/elephant.off",
        "meshes/armadillo.off",
        "meshes/fandisk.off",
        "points_3/building.ply",
    ] {
        let path = data.join(file);
        let o = gisd(&["info", "--json", path.to_str().unwrap()]);
        assert_ok(&o);
        let info: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
        let samples = info["samples"].as_u64().unwrap() as f64;
        let vertices = info["vertices"].as_u64().unwrap() as f64;
        let scale = info["scale"].as_f64().unwrap();
        assert!(scale > 0.0 && samples >= 4.0, "{file}: {info}");
        if info["kind"] == "mesh" {
            let m = read_mesh(&path).unwrap();
            let surface = gisd::surface::SurfaceInput::from_mesh(m.positions, m.triangles).unwrap();
            let r = gisd::surface::SamplingOptions::default().mesh_spacing * scale;
            let estimate = gisd::surface::expected_sample_count(surface.area(), r);
            assert!(
                (samples - estimate).abs() <= 0.1 * estimate,
                "{file}: {samples} samples, estimate {estimate:.0}"
            );
        } else {
            // Points are resampled: never more samples than points.
            assert!(samples <= vertices, "{file}: {info}");
        }
    }
}

#[test]
fn detect_discrete_only_writes_the_instance_sets() {
    let dir = scratch("detect");
    let (mesh, gt, out) = (dir.join("r.ply"), dir.join("r.gt.json"), dir.join("r.json"));
    let p = |p: &Path| p.to_str().unwrap().to_string();
    assert_ok(&gisd(&[
        "scene",
        "relief-rigid",
        "-o",
        &p(&mesh),
        "--gt",
        &p(&gt),
        "--vertices",
        "100000",
        "-q",
    ]));
    let run = |threads: &str| {
        assert_ok(&gisd(&[
            "detect",
            &p(&mesh),
            "--discrete-only",
            "-o",
            &p(&out),
            "--preset",
            "isometric",
            "--seed",
            "3",
            "--threads",
            threads,
            "-q",
        ]));
        let text = std::fs::read_to_string(&out).unwrap();
        serde_json::from_str::<serde_json::Value>(&text).unwrap()
    };
    let json = run("1");
    assert_eq!(json["format"], "gisd-discrete/1");
    assert_eq!(json["input"]["kind"], "mesh");
    let features = json["feature_vertices"].as_array().unwrap().len();
    let sets = json["sets"].as_array().unwrap();
    assert!(!sets.is_empty(), "the three leaves form a set");
    for set in sets {
        assert!(set["score"].as_f64().unwrap() > 0.0);
        let instances = set["instances"].as_array().unwrap();
        assert!(instances.len() >= 2);
        for i in instances {
            let pairs = i["vertices"].as_array().unwrap();
            assert!(pairs.len() >= 4, "k_min is 4");
            for pair in pairs {
                assert!(pair
                    .as_array()
                    .unwrap()
                    .iter()
                    .all(|v| (v.as_u64().unwrap() as usize) < features));
            }
            assert!(i["mirrored"].is_boolean());
        }
    }
    // The same sets with two threads.
    assert_eq!(run("2")["sets"], json["sets"]);
}

/// Writes scene `name` (`vertices`, seed 0) with `gisd scene` to `dir/name.ply` and returns
/// the same scene generated in-process (for its ground truth and motif coordinates).
fn scene_file(dir: &Path, name: &str, vertices: usize) -> (gisd::scenes::Scene, PathBuf) {
    let mesh = dir.join(format!("{name}.ply"));
    let gt = dir.join(format!("{name}.gt.json"));
    assert_ok(&gisd(&[
        "scene",
        name,
        "-o",
        mesh.to_str().unwrap(),
        "--gt",
        gt.to_str().unwrap(),
        "--vertices",
        &vertices.to_string(),
        "-q",
    ]));
    let opts = gisd::scenes::SceneOptions { vertices, seed: 0 };
    (gisd::scenes::generate(name, &opts).unwrap(), mesh)
}

#[test]
fn transfer_carries_a_csv_table_to_the_other_leaves() {
    let dir = scratch("transfer-csv");
    // 100k vertices at the automatic ε, where the detection finds the three leaves (at 40k
    // it finds half leaves, mapped onto each other by the leaf's own mirror symmetry).
    let (scene, mesh) = scene_file(&dir, "relief-rigid", 100_000);
    let (values, out) = (dir.join("xyz.csv"), dir.join("out.csv"));
    let mut table = String::from("index,x,y,z\n");
    for (i, p) in scene.positions.iter().enumerate().rev() {
        table += &format!("{i},{},{},{}\n", p.x, p.y, p.z);
    }
    std::fs::write(&values, table).unwrap();
    let p = |p: &Path| p.to_str().unwrap().to_string();
    assert_ok(&gisd(&[
        "transfer",
        &p(&mesh),
        "--values",
        &p(&values),
        "-o",
        &p(&out),
        "--threads",
        "2",
        "-q",
    ]));
    let text = std::fs::read_to_string(&out).unwrap();
    assert!(text.starts_with("index,x,y,z\n"));
    let rows = csv_rows(&text);
    assert_eq!(rows.len(), scene.positions.len());
    // Painted vertices hold the position of the source vertex they took their values from;
    // it lies on another leaf, within 2 ε of the spot showing the same motif point.
    let index = gisd::spatial::PointIndex::new(&scene.positions);
    let gt = &scene.ground_truth.groups[0].instances;
    let (mut painted, mut on_leaves, mut close) = (0usize, 0usize, 0usize);
    let mut sources = vec![0usize; gt.len()];
    for (v, row) in rows.iter().enumerate() {
        assert_eq!(row[0] as usize, v);
        let carried = Point3::new(row[1], row[2], row[3]);
        if carried == scene.positions[v] {
            continue;
        }
        painted += 1;
        // Carried unchanged (no blend): exactly some vertex's position.
        let s = index.nearest(&carried).unwrap();
        assert!(s.distance < 1e-12, "vertex {v} got a blend");
        let (Some(target), Some(source)) = (scene.motif_uv[v], scene.motif_uv[s.index as usize])
        else {
            continue;
        };
        sources[source.instance as usize] += 1;
        on_leaves += 1;
        let spot = gt[source.instance as usize]
            .iter()
            .map(|&u| {
                let m = scene.motif_uv[u as usize].unwrap().uv;
                let d = (m[0] - target.uv[0]).powi(2) + (m[1] - target.uv[1]).powi(2);
                (d, u)
            })
            .min_by(|a, b| a.0.total_cmp(&b.0))
            .unwrap()
            .1;
        close +=
            usize::from((scene.positions[spot as usize] - carried).norm() <= 2.0 * scene.scale);
    }
    // One leaf is the source and paints the other two, most of their vertices.
    let source = (0..gt.len()).max_by_key(|&k| sources[k]).unwrap();
    let others: usize = (0..gt.len())
        .filter(|&k| k != source)
        .map(|k| gt[k].len())
        .sum();
    eprintln!(
        "{painted} painted ({on_leaves} from leaf to leaf) of {others} vertices on the other \
         leaves, {close} within 2 ε"
    );
    assert!(2 * painted >= others, "{painted} of {others}");
    // Issue 7's criterion (ε the scene's, smaller than the automatic one used here), over
    // the vertices that have a corresponding spot: painted from a leaf onto a leaf (the
    // instances reach past the leaves' ground-truth outline onto the plate's rim, where no
    // motif point is defined).
    assert!(10 * close >= 9 * on_leaves, "{close} of {on_leaves}");
}

/// `(red, green, blue)` of every vertex of the PLY `path`.
fn ply_colours(path: &Path) -> Vec<[u8; 3]> {
    let mut f = std::fs::File::open(path).unwrap();
    let ply = Parser::<DefaultElement>::new().read_ply(&mut f).unwrap();
    ply.payload["vertex"]
        .iter()
        .map(|v| {
            let c = |name: &str| match v[name] {
                Property::UChar(c) => c,
                ref other => panic!("{name}: {other:?}"),
            };
            [c("red"), c("green"), c("blue")]
        })
        .collect()
}

#[test]
fn transfer_paints_vertex_colours_into_a_ply() {
    let dir = scratch("transfer-ply");
    // Small and coarse (ε = 0.008 resolves the ridges of the 20k-vertex mesh): the
    // detection takes a few seconds.
    let (scene, mesh) = scene_file(&dir, "relief-rigid", 20_000);
    let (painted, out) = (dir.join("painted.ply"), dir.join("out.ply"));
    // Each leaf its own colour, grey elsewhere.
    let mut colours = vec![[128u8, 128, 128]; scene.positions.len()];
    for (k, leaf) in scene.ground_truth.groups[0].instances.iter().enumerate() {
        for &v in leaf {
            colours[v as usize] = gisd::io::label_color(k as u32);
        }
    }
    write_ply(
        &painted,
        &PlyOutput {
            positions: &scene.positions,
            colors: Some(gisd::io::VertexColors::Rgb(&colours)),
            triangles: &scene.triangles,
            ..Default::default()
        },
    )
    .unwrap();
    let p = |p: &Path| p.to_str().unwrap().to_string();
    assert_ok(&gisd(&[
        "transfer",
        &p(&mesh),
        "--values",
        &p(&painted),
        "-o",
        &p(&out),
        "--scale",
        "0.008",
        "-q",
    ]));
    let got = ply_colours(&out);
    let back = read_mesh(&out).unwrap();
    assert_eq!(back.triangles, scene.triangles, "the mesh is kept");
    let changed: Vec<usize> = (0..got.len()).filter(|&v| got[v] != colours[v]).collect();
    // The source leaf's colour spreads over the other two leaves.
    let leaf_colour = |c: [u8; 3]| (0..3).find(|&k| gisd::io::label_color(k) == c);
    let mut spread = [0usize; 3];
    for &v in &changed {
        if let Some(k) = leaf_colour(got[v]) {
            spread[k as usize] += 1;
        }
    }
    let source = (0..3).max_by_key(|&k| spread[k]).unwrap();
    let others: usize = scene.ground_truth.groups[0]
        .instances
        .iter()
        .enumerate()
        .filter(|&(k, _)| k != source)
        .map(|(_, leaf)| leaf.len())
        .sum();
    eprintln!(
        "{} changed, {spread:?} per leaf colour, {others} on the other leaves",
        changed.len()
    );
    // No vertex takes another leaf's colour; most changed vertices take the source leaf's
    // (the rest: the grey of the plate around it, which its instance reaches 2 ε into;
    // measured 1552 of 1727).
    assert_eq!(spread.iter().sum::<usize>(), spread[source], "{spread:?}");
    assert!(
        changed
            .iter()
            .all(|&v| leaf_colour(got[v]).is_some() || got[v] == [128, 128, 128]),
        "only leaf colours and grey are carried"
    );
    assert!(
        20 * spread[source] >= 17 * changed.len(),
        "{spread:?} of {}",
        changed.len()
    );
    assert!(2 * spread[source] >= others, "{spread:?} of {others}");

    // The same painting as a CSV column (leaf number, -1 elsewhere) written as a PLY
    // property: the same vertices change, to the same leaf (the detection is deterministic).
    let (labels, out) = (dir.join("leaf.csv"), dir.join("leaf.ply"));
    let leaf_of = |c: [u8; 3]| leaf_colour(c).map_or(-1.0, f64::from);
    let table: String = colours
        .iter()
        .enumerate()
        .map(|(v, &c)| format!("{v},{}\n", leaf_of(c)))
        .collect();
    std::fs::write(&labels, format!("index,leaf\n{table}")).unwrap();
    assert_ok(&gisd(&[
        "transfer",
        &p(&mesh),
        "--values",
        &p(&labels),
        "-o",
        &p(&out),
        "--scale",
        "0.008",
        "-q",
    ]));
    let mut f = std::fs::File::open(&out).unwrap();
    let ply = Parser::<DefaultElement>::new().read_ply(&mut f).unwrap();
    let leaf: Vec<f64> = ply.payload["vertex"]
        .iter()
        .map(|v| match v["leaf"] {
            Property::Double(l) => l,
            ref other => panic!("leaf: {other:?}"),
        })
        .collect();
    assert_eq!(leaf.len(), got.len());
    for v in 0..got.len() {
        assert_eq!(leaf[v], leaf_of(got[v]), "vertex {v}");
    }
}

#[test]
fn transfer_rejects_bad_values_files() {
    let dir = scratch("transfer-errors");
    let mesh = dir.join("sphere.off");
    let (positions, _) = write_sphere_off(&mesh, 2);
    let n = positions.len();
    let p = |p: &Path| p.to_str().unwrap().to_string();
    let run = |values: &Path, out: &str| {
        gisd(&["transfer", &p(&mesh), "--values", &p(values), "-o", out])
    };
    let out = p(&dir.join("out.ply"));
    let csv = dir.join("v.csv");
    let full: String = (0..n).map(|i| format!("{i},{i}\n")).collect();
    assert_fails(
        &run(&csv, &p(&dir.join("out.txt"))),
        2,
        &["must end in .ply or .csv"],
    );
    assert_fails(&run(&dir.join("v.txt"), &out), 2, &["v.txt", ".csv table"]);
    for (table, message) in [
        (
            format!("vertex,q\n{full}"),
            "first column must be 'index'".to_string(),
        ),
        ("index\n0\n".to_string(), "no value columns".to_string()),
        (
            format!("index,red\n{full}"),
            "column name 'red'".to_string(),
        ),
        (
            format!("index,q\n{}", &full[full.find('\n').unwrap() + 1..]),
            "no row for vertex 0".to_string(),
        ),
        (
            format!("index,q\n{full}0,1\n"),
            "a second row for vertex 0".to_string(),
        ),
        (format!("index,q\n{full}{n},1\n"), format!("vertex 0..{n}")),
        (
            "index,q\n0,nan\n".to_string(),
            "'nan' is not a finite number".to_string(),
        ),
        (
            "index,q\n0,1,2\n".to_string(),
            "expected 2 columns".to_string(),
        ),
    ] {
        std::fs::write(&csv, table).unwrap();
        assert_fails(&run(&csv, &out), 4, &["v.csv", &message]);
    }
    // A PLY needs colours and the mesh's vertex count.
    let ply = dir.join("v.ply");
    write_ply(
        &ply,
        &PlyOutput {
            positions: &positions,
            ..Default::default()
        },
    )
    .unwrap();
    assert_fails(&run(&ply, &out), 4, &["no vertex colours"]);
    let grey = vec![[9u8; 3]; n - 1];
    write_ply(
        &ply,
        &PlyOutput {
            positions: &positions[1..],
            colors: Some(gisd::io::VertexColors::Rgb(&grey)),
            ..Default::default()
        },
    )
    .unwrap();
    assert_fails(
        &run(&ply, &out),
        4,
        &[&format!("{} vertices, but the mesh has {n}", n - 1)],
    );
}

#[test]
fn detect_json_is_identical_with_one_and_two_threads() {
    let dir = scratch("detect-threads");
    // 40k vertices at the automatic ε: two symmetry sets, a few seconds per run.
    let (_, mesh) = scene_file(&dir, "relief-rigid", 40_000);
    let run = |threads: &str| {
        let out = dir.join(format!("r{threads}.json"));
        assert_ok(&gisd(&[
            "detect",
            mesh.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "--seed",
            "5",
            "--threads",
            threads,
            "--no-timings",
            "-q",
        ]));
        std::fs::read_to_string(&out).unwrap()
    };
    let (one, two) = (run("1"), run("2"));
    let json: serde_json::Value = serde_json::from_str(&one).unwrap();
    assert!(!json["symmetries"].as_array().unwrap().is_empty());
    assert!(json["timings_ms"]
        .as_object()
        .unwrap()
        .values()
        .all(|t| t == 0.0));
    assert!(one == two, "the results depend on the thread count");
}
