//! Feature-graph tests: analytic shapes with known crease networks, the relief scenes'
//! motif instances, and the intrinsic graph under an isometric bend.

#[path = "common/cgal_data.rs"]
mod cgal_data;
#[path = "common/mesh_noise.rs"]
mod mesh_noise;
#[path = "common/surface_shapes.rs"]
mod surface_shapes;

use gisd::curvature::{self, CurvatureOptions};
use gisd::features::{self, FeatureGraph, FeatureOptions, VertexKind};
use gisd::progress::Progress;
use gisd::scenes::{self, Scene, SceneOptions};
use gisd::spatial::PointIndex;
use gisd::surface::{self, Dijkstra, SampledSurface, SamplingOptions, SurfaceInput};
use nalgebra::Point3;

/// Samples `input` at scale `scale` (sampling seed 7) and estimates curvature there.
fn prepare(input: &SurfaceInput, scale: f64) -> (SampledSurface, Vec<curvature::Curvature>) {
    prepare_seeded(input, scale, 7)
}

/// Samples `input` at scale `scale` with sampling seed `seed` and estimates curvature there.
fn prepare_seeded(
    input: &SurfaceInput,
    scale: f64,
    seed: u64,
) -> (SampledSurface, Vec<curvature::Curvature>) {
    let s = surface::sample(
        input,
        scale,
        seed,
        &SamplingOptions::default(),
        &mut Progress::none(),
    )
    .unwrap();
    let k = curvature::estimate(
        &s.positions,
        &s.normals,
        scale,
        &CurvatureOptions::default(),
        &mut Progress::none(),
    )
    .unwrap();
    (s, k)
}

/// The shared rounded box (`tests/common/surface_shapes.rs`, 12 grid steps per rounding
/// band) as a surface.
fn rounded_box(a: f64, r: f64) -> SurfaceInput {
    let m = surface_shapes::rounded_box(a, r, 12);
    SurfaceInput::from_mesh(m.positions, m.triangles).unwrap()
}

#[test]
fn rounded_box_has_eight_corners_and_twelve_edges() {
    let (a, r, scale) = (1.0, 0.06, 0.05);
    let (s, k) = prepare(&rounded_box(a, r), scale);
    // The same graph over a factor 10 of the crease threshold (paper: 10–100).
    for threshold in [0.03, 0.1, 0.3] {
        let opts = FeatureOptions {
            crease_threshold: threshold,
            ..FeatureOptions::default()
        };
        let g = features::extrinsic(&s, &k, &opts, &mut Progress::none()).unwrap();
        check_box(&g, a, r, scale);
    }
}

/// Asserts that `g` is the crease graph of the rounded box.
fn check_box(g: &FeatureGraph, a: f64, r: f64, scale: f64) {
    let crossings = g
        .vertices
        .iter()
        .filter(|v| v.kind == VertexKind::Crossing)
        .count();
    assert_eq!(
        (g.vertices.len(), crossings, g.edges.len()),
        (8, 8, 12),
        "{}",
        summary(g)
    );
    // Each corner vertex sits near a box corner, the crease lines' meeting point
    // (inner + r/√3 per axis); within 2ε (the junction blob's centre is found on the
    // shrunk lines, which round the corner).
    let corner = a - r + r / 3f64.sqrt();
    let adjacency = g.adjacency();
    for (i, v) in g.vertices.iter().enumerate() {
        let expect = v.position.coords.map(|x| corner.copysign(x));
        assert!(
            (v.position.coords - expect).norm() < 2.0 * scale,
            "{:?}",
            v.position
        );
        assert_eq!(adjacency.degree(i as u32), 3);
    }
    // Edge length: the ridge runs 2(a − r) along the cylinder and an arc of
    // r·acos(√(2/3)) on each corner sphere. 5% tolerance (the issue's): Dijkstra paths over
    // shrunk points zig-zag a little, shrinking cuts the corners.
    let expected = 2.0 * (a - r) + 2.0 * r * (2f64 / 3.0).sqrt().acos();
    for e in &g.edges {
        assert!(
            (e.length / expected - 1.0).abs() < 0.05,
            "length {} vs {expected}",
            e.length
        );
        // Straight edges: the mean geodesic curvature times the length (the net turning)
        // stays below 0.3 rad, against π/2 for a quarter circle; the end tangents of the
        // interior see the shrunk line's wobble (measured up to 0.12 rad over the three
        // thresholds).
        assert!(
            e.curvature.abs() * expected < 0.3,
            "curvature {} of {:?}",
            e.curvature,
            g.edges.iter().map(|e| e.curvature).collect::<Vec<_>>()
        );
        for t in &e.tangents {
            assert!((t.norm() - 1.0).abs() < 1e-9);
        }
    }
}

/// One line of statistics for assertion messages.
fn summary(g: &FeatureGraph) -> String {
    let lengths: Vec<String> = g.edges.iter().map(|e| format!("{:.3}", e.length)).collect();
    format!(
        "{} vertices, {} edges, {} line points; lengths [{}]",
        g.vertices.len(),
        g.edges.len(),
        g.line_points.len(),
        lengths.join(" ")
    )
}

#[test]
fn plane_and_sphere_have_no_lines() {
    let scale = 0.05;
    let sphere = {
        let m = surface_shapes::icosphere(1.0, 5);
        SurfaceInput::from_mesh(m.positions, m.triangles).unwrap()
    };
    // 60 × 60 vertices 1/30 apart.
    let plane = {
        let m = surface_shapes::grid(59.0 / 30.0, 59);
        SurfaceInput::from_mesh(m.positions, m.triangles).unwrap()
    };
    for (name, input) in [("sphere", sphere), ("plane", plane)] {
        let (s, k) = prepare(&input, scale);
        let g =
            features::extrinsic(&s, &k, &FeatureOptions::default(), &mut Progress::none()).unwrap();
        assert!(g.line_points.is_empty(), "{name}: {}", summary(&g));
        assert!(g.vertices.is_empty() && g.edges.is_empty(), "{name}");
    }
}

/// Scene vertex count of the scene tests: ε ≈ 0.005, so the leaves' junctions (≥ 0.05
/// apart) are more than two sphere radii apart.
const SCENE_VERTICES: usize = 100_000;

/// Scene `name` at [`SCENE_VERTICES`] vertices and its mesh as a surface.
fn scene_input(name: &str) -> (Scene, SurfaceInput) {
    let scene = scenes::generate(
        name,
        &SceneOptions {
            vertices: SCENE_VERTICES,
            seed: 0,
        },
    )
    .unwrap();
    let input = SurfaceInput::from_mesh(scene.positions.clone(), scene.triangles.clone()).unwrap();
    (scene, input)
}

/// A relief scene, sampled at the automatic ε with sampling seed `seed`, with its
/// curvature.
fn scene(name: &str, seed: u64) -> (Scene, SampledSurface, Vec<curvature::Curvature>) {
    let (scene, input) = scene_input(name);
    let scale = surface::auto_scale(&input, &SamplingOptions::default());
    let (s, k) = prepare_seeded(&input, scale, seed);
    (scene, s, k)
}

/// A relief scene, sampled at the scene's own ε ([`Scene::scale`]) with sampling seed
/// `seed`, with its curvature.
fn scene_at_its_scale(name: &str, seed: u64) -> (Scene, SampledSurface, Vec<curvature::Curvature>) {
    let (scene, input) = scene_input(name);
    let (s, k) = prepare_seeded(&input, scene.scale, seed);
    (scene, s, k)
}

/// For every feature vertex, the scene vertex nearest to it.
fn scene_vertices(scene: &Scene, g: &FeatureGraph) -> Vec<u32> {
    let index = PointIndex::new(&scene.positions);
    g.vertices
        .iter()
        .map(|v| index.nearest(&v.position).unwrap().index)
        .collect()
}

#[test]
fn bent_relief_preserves_intrinsic_edge_lengths() {
    // Same grid vertex = same material point in both scenes, and the bend is isometric up
    // to the 0.9% stretch of the ridge tops: every intrinsic edge of the flat relief must
    // have the same geodesic length between the same material points of the bent one.
    let (rigid_scene, rigid_s, rigid_k) = scene("relief-rigid", 7);
    let (bent_scene, bent_s, _) = scene("relief-bent", 7);
    let opts = FeatureOptions::default();
    let rigid = features::intrinsic(&rigid_s, &rigid_k, &opts, &mut Progress::none()).unwrap();
    assert!(rigid.vertices.len() > 50, "{}", summary(&rigid));
    assert!(rigid.edges.len() >= rigid.vertices.len() * opts.peak_neighbours / 2);
    // Each peak's material point on the bent scene: its sample's barycentric coordinates in
    // the flat triangle it was drawn from, applied to the same triangle of the bent mesh
    // (snapping it to the nearest bent sample instead moves each end by up to a sample
    // spacing, 0.5ε: measured mean 1.6%, p90 3.6% for that alone).
    let bent_point = |sample: u32| {
        let t = rigid_scene.triangles[rigid_s.origin[sample as usize] as usize];
        let [a, b, c] = t.map(|v| rigid_scene.positions[v as usize]);
        let (e0, e1, d) = (b - a, c - a, rigid_s.positions[sample as usize] - a);
        let (m00, m01, m11) = (e0.dot(&e0), e0.dot(&e1), e1.dot(&e1));
        let det = m00 * m11 - m01 * m01;
        let v = (m11 * d.dot(&e0) - m01 * d.dot(&e1)) / det;
        let w = (m00 * d.dot(&e1) - m01 * d.dot(&e0)) / det;
        let [a, b, c] = t.map(|v| bent_scene.positions[v as usize].coords);
        Point3::from(a * (1.0 - v - w) + b * v + c * w)
    };
    let bent_index = PointIndex::new(&bent_s.positions);
    let bent_mls = curvature::MlsSurface {
        positions: &bent_s.positions,
        index: &bent_index,
        scale: bent_s.scale,
        support: CurvatureOptions::default().support,
        min_neighbours: CurvatureOptions::default().min_neighbours,
    };
    let mut dijkstra = Dijkstra::new(&bent_s.topology);
    // Edges of at least 10ε: the ends' material points are found to a fraction of a
    // sample spacing, which must stay small against the length.
    let min_length = 10.0 * rigid_s.scale;
    let mut errors: Vec<f64> = rigid
        .edges
        .iter()
        .filter(|e| e.length >= min_length)
        .map(|e| {
            // The bent geodesic the way the graph measures its own: the Dijkstra path
            // between the nearest samples, ends moved onto the material points, straightened
            // on the surface.
            let ends = [e.path[0], e.path[e.path.len() - 1]].map(bent_point);
            let [a, b] = ends.map(|p| bent_index.nearest(&p).unwrap().index);
            dijkstra.run(&[a], 2.0 * e.length);
            let path = dijkstra.path_to(b).unwrap();
            let mut points: Vec<Point3<f64>> =
                path.iter().map(|&s| bent_s.positions[s as usize]).collect();
            let normals: Vec<_> = path.iter().map(|&s| bent_s.normals[s as usize]).collect();
            let n = points.len();
            (points[0], points[n - 1]) = (ends[0], ends[1]);
            features::straighten(&bent_mls, &mut points, &normals, 4);
            let length: f64 = points.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
            (length / e.length - 1.0).abs()
        })
        .collect();
    errors.sort_by(f64::total_cmp);
    assert!(errors.len() >= 50, "{} edges compared", errors.len());
    let mean = errors.iter().sum::<f64>() / errors.len() as f64;
    let p90 = errors[errors.len() * 9 / 10];
    // The 2% for 90% of the edges, 1% on average. Measured at sampling seeds 7, 0,
    // 1: mean 0.50–0.53%, p90 1.0–1.1%, worst 2.2–2.9% (with raw Dijkstra lengths between
    // nearest samples on both sides: mean 1.6%, p90 3.6%); what is left is the ridge tops'
    // stretch and the two samplings' remaining wiggle.
    assert!(mean < 0.01 && p90 < 0.02, "mean {mean}, p90 {p90}");
}

/// The feature subgraph inside one ground-truth region: degree histogram (degrees in the
/// whole graph, capped at 7) and the lengths of the edges with both ends inside.
struct Subgraph {
    histogram: [usize; 8],
    total_length: f64,
    /// Lengths of the edges with both ends inside, ascending, model units.
    lengths: Vec<f64>,
}

/// The subgraphs of `g` in the instances of the first group (the leaves, the windows) and
/// in the distractors of `scene`.
fn subgraphs(scene: &Scene, g: &FeatureGraph) -> (Vec<Subgraph>, Vec<Subgraph>) {
    let at = scene_vertices(scene, g);
    let adjacency = g.adjacency();
    let of = |region: &[u32]| {
        let inside = |v: u32| region.binary_search(&at[v as usize]).is_ok();
        let mut histogram = [0; 8];
        for v in 0..g.vertices.len() as u32 {
            if inside(v) {
                histogram[adjacency.degree(v).min(7)] += 1;
            }
        }
        let mut lengths: Vec<f64> = g
            .edges
            .iter()
            .filter(|e| inside(e.from) && inside(e.to))
            .map(|e| e.length)
            .collect();
        lengths.sort_by(f64::total_cmp);
        Subgraph {
            histogram,
            total_length: lengths.iter().sum(),
            lengths,
        }
    };
    let leaves = scene.ground_truth.groups[0]
        .instances
        .iter()
        .map(|r| of(r))
        .collect();
    let distractors = scene
        .ground_truth
        .distractors
        .iter()
        .map(|r| of(r))
        .collect();
    (leaves, distractors)
}

#[test]
fn relief_leaves_give_equal_subgraphs_and_distractors_differ() {
    // Four sampling seeds: the junctions must not come and go with the sampling.
    for (name, seed) in ["relief-rigid", "relief-bent", "relief-general"]
        .into_iter()
        .flat_map(|name| [7, 0, 1, 2].map(|seed| (name, seed)))
    {
        let (scene, s, k) = scene_at_its_scale(name, seed);
        let opts = FeatureOptions::default();
        let g = features::extrinsic(&s, &k, &opts, &mut Progress::none()).unwrap();
        // Kinds follow degrees (gap closing joins lines to dead ends; a vertex left alone on
        // a closed line, degree 2, keeps its kind).
        let adjacency = g.adjacency();
        for (v, vertex) in g.vertices.iter().enumerate() {
            let (degree, kind) = (adjacency.degree(v as u32), vertex.kind);
            assert!(
                degree != 1 || kind == VertexKind::DeadEnd,
                "{name}: {vertex:?}"
            );
            assert!(
                degree < 3 || kind == VertexKind::Crossing,
                "{name}: {vertex:?}"
            );
        }
        let (leaves, distractors) = subgraphs(&scene, &g);
        let report = |x: &Subgraph| format!("{:?} {:?}", x.histogram, x.lengths);
        let all: Vec<String> = leaves.iter().chain(&distractors).map(report).collect();
        let general = name == "relief-general";
        let name = format!("{name} seed {seed}");
        // A leaf is 9 junctions and ends: the stem's end, 7 junctions of degree 3 (the
        // stem, the three vein roots on the midrib, the three vein tips on the outline) and
        // the midrib's tip, where it meets the outline, of degree 4.
        let mut expected = [0; 8];
        (expected[1], expected[3], expected[4]) = (1, 7, 1);
        // The same degrees in every leaf (the test), exactly, also in the distorted
        // leaves of relief-general: its leaf scaled by ~1.35 has a wide crest whose foot
        // valleys pass the threshold, which the band-foot pruning removes (without it: 1–9
        // dead ends per leaf).
        for (i, leaf) in leaves.iter().enumerate() {
            assert_eq!(leaf.histogram, expected, "{name} leaf {i}: {all:?}");
        }
        if !general {
            // Rigid and bent leaves are isometric copies: edge lengths agree rank by rank,
            // relative to each leaf's total, within two sphere radii (each end vertex sits
            // somewhere in its junction's blob, which reaches a sphere radius along each
            // branch), and the totals within 5%.
            let tolerance = 2.0 * opts.sphere_radius * s.scale;
            let first = &leaves[0];
            for (i, leaf) in leaves.iter().enumerate().skip(1) {
                let ratio = first.total_length / leaf.total_length;
                assert!((ratio - 1.0).abs() < 0.05, "{name} leaf {i}: {all:?}");
                assert_eq!(leaf.lengths.len(), first.lengths.len(), "{name}: {all:?}");
                for (a, b) in first.lengths.iter().zip(&leaf.lengths) {
                    assert!(
                        (a - b * ratio).abs() <= tolerance,
                        "{name} leaf {i}: {all:?}"
                    );
                }
            }
        }
        // Distractors (the pentagram, the wheel) have other degrees than the leaves.
        for (d, distractor) in distractors.iter().enumerate() {
            assert!(
                distractor.histogram[3..] != expected[3..],
                "{name} distractor {d}: {all:?}"
            );
        }
    }
}

#[test]
fn windows_give_equal_subgraphs() {
    // Four sampling seeds: the junctions of the tracery (the mullion crossing the transom
    // and the circle) must not come and go with the sampling. A window is 7 junctions: the
    // apex, the sill's midpoint and the two springing points of degree 3, the transom's and
    // the circle's two crossings with the mullion of degree 4 (the sill's corners are bends).
    for (name, seed) in ["windows-folded", "windows-general"]
        .into_iter()
        .flat_map(|name| (0..4).map(move |seed| (name, seed)))
    {
        let (scene, s, k) = scene_at_its_scale(name, seed);
        // The default options bridge X-junctions (`FeatureOptions::bridge_distance`):
        // without bridges, 17 of these 32 windows lose or split junctions.
        let opts = FeatureOptions::default();
        let g = features::extrinsic(&s, &k, &opts, &mut Progress::none()).unwrap();
        let (windows, _) = subgraphs(&scene, &g);
        let report = |x: &Subgraph| format!("{:?} {:?}", x.histogram, x.lengths);
        let all: Vec<String> = windows.iter().map(report).collect();
        let name = format!("{name} seed {seed}");
        let mut expected = [0; 8];
        (expected[3], expected[4]) = (4, 3);
        for (i, w) in windows.iter().enumerate() {
            // The same degrees in every window (the test), exactly.
            assert_eq!(w.histogram, expected, "{name} window {i}: {all:?}");
        }
        if name.starts_with("windows-general") {
            continue; // stretched and sheared: lengths differ by design
        }
        // The folded window is an isometric copy: the edges' lengths agree rank by rank,
        // relative to each window's total, within two sphere radii (each end vertex sits
        // somewhere in its junction's blob, which reaches a sphere radius along each
        // branch; measured: at most 5ε), and the totals within 5% (measured: at most 2%).
        let tolerance = 2.0 * opts.sphere_radius * s.scale;
        let first = &windows[0];
        for (i, w) in windows.iter().enumerate().skip(1) {
            let ratio = first.total_length / w.total_length;
            assert!((ratio - 1.0).abs() < 0.05, "{name} window {i}: {all:?}");
            assert_eq!(w.lengths.len(), first.lengths.len(), "{name}: {all:?}");
            for (a, b) in first.lengths.iter().zip(&w.lengths) {
                assert!(
                    (a - b * ratio).abs() <= tolerance,
                    "{name} window {i}: {all:?}"
                );
            }
        }
    }
}

/// A flat square plate [−1, 1]² (normal +z) with a ridge of height `h` and half-width `w`
/// along the circle of radius `radius` about the origin and along the x axis.
fn circle_and_diameter(radius: f64, h: f64, w: f64, n: usize) -> SurfaceInput {
    let height = |x: f64, y: f64| {
        let d = ((x * x + y * y).sqrt() - radius).abs().min(y.abs());
        h * (-(d / w).powi(2)).exp()
    };
    // The shared grid over [0, 2]², moved to [−1, 1]² and lifted by the ridge.
    let mut m = surface_shapes::grid(2.0, n as u32 - 1);
    for p in &mut m.positions {
        let (x, y) = (p.x - 1.0, p.y - 1.0);
        *p = Point3::new(x, y, height(x, y));
    }
    SurfaceInput::from_mesh(m.positions, m.triangles).unwrap()
}

#[test]
fn circle_arcs_have_signed_geodesic_curvature() {
    // The diameter along x meets the circle (radius 0.5) in two crossings; the two half
    // circles join the same pair of crossings and, walked from the lower vertex index to
    // the higher, one turns left (κg = +1/R) and one right (−1/R) seen from +z. Three
    // sampling seeds: the estimate must not hinge on one sampling's wobble.
    let (radius, scale) = (0.5, 0.02);
    let input = circle_and_diameter(radius, 0.02, 0.02, 301);
    for seed in [0, 1, 2] {
        let (s, k) = prepare_seeded(&input, scale, seed);
        let g =
            features::extrinsic(&s, &k, &FeatureOptions::default(), &mut Progress::none()).unwrap();
        check_circle_arcs(&g, radius, seed);
    }
}

/// Asserts that `g` (of [`circle_and_diameter`]) has the two crossings and the two half
/// circles of radius `radius`, with their lengths and signed geodesic curvatures.
fn check_circle_arcs(g: &FeatureGraph, radius: f64, seed: u64) {
    let on_circle = |p: &Point3<f64>| ((p.x * p.x + p.y * p.y).sqrt() - radius).abs() < 0.1;
    let arcs: Vec<_> = g
        .edges
        .iter()
        .filter(|e| e.length > 1.2 && e.polyline.iter().all(on_circle))
        .collect();
    assert_eq!(arcs.len(), 2, "seed {seed}: {}", summary(g));
    // The two crossings (the detector leaves holes there, which gap closing must fill).
    let crossings = g
        .vertices
        .iter()
        .filter(|v| v.kind == VertexKind::Crossing)
        .count();
    assert_eq!(crossings, 2, "seed {seed}: {}", summary(g));
    for e in arcs {
        // 3% of the half-circle length πR: the end vertices sit within about an ε of the
        // crossings (0.02 / 1.57 ≈ 1.3% per end).
        let half = std::f64::consts::PI * radius;
        assert!(
            (e.length / half - 1.0).abs() < 0.03,
            "seed {seed}: length {} vs {half}",
            e.length
        );
        let mid = e.polyline[e.polyline.len() / 2];
        let (a, b) = (e.polyline[0], e.polyline[e.polyline.len() - 1]);
        // Counter-clockwise (turning left) seen from +z when the middle lies right of the
        // chord a → b.
        let ccw = (b - a).cross(&(mid - a)).z < 0.0;
        let expected = if ccw { 1.0 } else { -1.0 } / radius;
        // 10%: the turning is that of the two end tangents of the edge's interior, each
        // fitted to a few wobbly line points (measured: at most 3.7% off over seeds 0–15).
        assert!(
            (e.curvature / expected - 1.0).abs() < 0.1,
            "seed {seed}: curvature {} vs {expected}",
            e.curvature
        );
    }
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    let (s, k) = prepare(&rounded_box(1.0, 0.06), 0.05);
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let mut p = Progress::new(None, gisd::Stage::Features, Some(std::sync::Arc::new(pool)));
        let opts = FeatureOptions::default();
        (
            features::extrinsic(&s, &k, &opts, &mut p).unwrap(),
            features::intrinsic(&s, &k, &opts, &mut p).unwrap(),
        )
    };
    assert!(run(1) == run(3));
}

#[test]
fn bad_input_is_rejected() {
    let (s, k) = prepare(&rounded_box(1.0, 0.06), 0.05);
    let mut p = Progress::none();
    let err = features::extrinsic(&s, &k[1..], &FeatureOptions::default(), &mut p);
    assert!(matches!(err, Err(gisd::Error::InvalidArgument(_))));
    for opts in [
        FeatureOptions {
            crease_threshold: f64::NAN,
            ..FeatureOptions::default()
        },
        FeatureOptions {
            sphere_radius: 0.0,
            ..FeatureOptions::default()
        },
        FeatureOptions {
            scales: Vec::new(),
            ..FeatureOptions::default()
        },
        FeatureOptions {
            peak_neighbours: 0,
            ..FeatureOptions::default()
        },
    ] {
        let err = features::intrinsic(&s, &k, &opts, &mut p);
        assert!(
            matches!(err, Err(gisd::Error::InvalidArgument(_))),
            "{opts:?}"
        );
    }
    // Cancellation from the progress callback.
    let mut cancel = |_: gisd::Stage, _: f64| false;
    let mut p = Progress::new(Some(&mut cancel), gisd::Stage::Features, None);
    let err = features::extrinsic(&s, &k, &FeatureOptions::default(), &mut p);
    assert_eq!(err, Err(gisd::Error::Cancelled));
}

#[test]
fn scales_are_combined_side_by_side() {
    // At ε and 2ε the rounded box gives its 8 corners each; the combined graph holds both,
    // and no edge joins vertices of different scales.
    let scale = 0.05;
    let (s, k) = prepare(&rounded_box(1.0, 0.06), scale);
    let opts = FeatureOptions {
        scales: vec![1.0, 2.0],
        ..FeatureOptions::default()
    };
    let g = features::extrinsic(&s, &k, &opts, &mut Progress::none()).unwrap();
    for eps in [scale, 2.0 * scale] {
        let count = g.vertices.iter().filter(|v| v.scale == eps).count();
        assert_eq!(count, 8, "at {eps}: {}", summary(&g));
    }
    for e in &g.edges {
        assert_eq!(
            g.vertices[e.from as usize].scale,
            g.vertices[e.to as usize].scale
        );
    }
}

#[test]
fn noisy_input_gets_its_features_at_a_coarser_scale() {
    // Input the sampling smoothed as noisy: the multipliers are raised so that the measured
    // noise σ̂ is at most `max_relative_noise` (0.25) of the features' scale, by at most
    // `max_noise_scale` (1.25); input that was not smoothed keeps them whatever σ̂ says.
    let scale = 0.05;
    let (mut s, k) = prepare(&rounded_box(1.0, 0.06), scale);
    let opts = FeatureOptions::default();
    let extract = |s: &SampledSurface, scales: Vec<f64>| {
        let opts = FeatureOptions {
            scales,
            ..FeatureOptions::default()
        };
        features::extrinsic(s, &k, &opts, &mut Progress::none()).unwrap()
    };
    // The references, extracted from the surface as sampled (not smoothed).
    let factor = 0.3 * scale / (opts.max_relative_noise * scale);
    assert!((factor - 1.2).abs() < 1e-12);
    let (plain, at_factor, capped) = (
        extract(&s, vec![1.0]),
        extract(&s, vec![factor]),
        extract(&s, vec![1.25]),
    );
    assert_eq!(plain.vertices.len(), 8, "{}", summary(&plain));
    assert!(at_factor.vertices.iter().all(|v| v.scale == factor * scale));
    s.noise = 0.3 * scale;
    assert!(extract(&s, vec![1.0]) == plain, "not smoothed: at ε");
    s.smoothed = true;
    for (noise, expected, what) in [
        (0.3, &at_factor, "σ̂ = 0.3 ε: at 1.2 ε"),
        (0.5, &capped, "σ̂ = 0.5 ε: at 1.25 ε, the cap"),
        (0.2, &plain, "σ̂ = 0.2 ε: at ε"),
    ] {
        s.noise = noise * scale;
        let g = extract(&s, vec![1.0]);
        assert!(g == *expected, "{what}: {}", summary(&g));
    }
}

/// CGAL's `fandisk.off` (issue 5): the number of feature-graph vertices changes by at most
/// 10% under a different sampling seed and under 0.1% normal noise (vertices moved along
/// their normals by Gaussian noise of 0.1% of the bounding-box diagonal): checked over
/// sampling seeds 0–9, clean and noisy, every pair of the 20 graphs.
///
/// ε is 0.4 × the automatic one (0.8 × the median edge length, 1/95 of the diagonal):
/// at the automatic ε the fandisk's parallel creases (fillet pairs 1–2 ε apart) fall into
/// one sphere test, its central junctions fuse into one crossing of degree 8 with triple
/// parallel edges, and the count flickers between 12 and 15 over the seeds (8–13 since the
/// band-foot pruning drops one of each ridge/valley pair there). At 0.4 × it is
/// 22 at every seed, 23–24 with the noise (measured with `cargo run --release --example
/// mesh_features -- data/cgal/meshes/fandisk.off scale=0.4 threshold=0.3`). The noise is
/// then 0.17 ε, so the mesh measures as noisy and is smoothed before sampling: every
/// sample must stay within the input's bounding box (before the smoothing and the outlier
/// projection were guarded against ill-conditioned quadric fits, a few vertices were
/// thrown up to 1.4 model units away and the noisy graphs had 40–44 vertices).
/// `scripts/test.sh` fetches the data before `cargo test`; without it (a bare `cargo
/// test`) the test says so and checks nothing, unless `GISD_REQUIRE_CGAL_DATA` is set (as
/// the test command does).
#[test]
fn fandisk_graph_is_stable_under_resampling_and_noise() {
    let Some(data) = cgal_data::cgal_data("meshes/fandisk.off") else {
        return;
    };
    let path = data.join("meshes/fandisk.off");
    let mesh = gisd::io::read_mesh(&path).unwrap();
    let input = SurfaceInput::from_mesh(mesh.positions, mesh.triangles).unwrap();
    let scale = 0.4 * surface::auto_scale(&input, &SamplingOptions::default());
    let noisy_input = mesh_noise::with_normal_noise(&input, 1e-3, 11);
    let positions = &input.positions;
    // The input's bounding box, grown by 2 ε: the guarded smoothing and outlier
    // projection move a vertex by at most 1.5 ε and 2 ε (measured: up to 1.4 ε beyond
    // the box, vertices at sharp edges pushed out by fits across the edge).
    let margin = 2.0 * scale;
    let (lo, hi) = positions.iter().fold(
        (Point3::from([f64::MAX; 3]), Point3::from([f64::MIN; 3])),
        |(lo, hi), p| (lo.inf(p), hi.sup(p)),
    );
    let mut counts = Vec::new();
    for (label, input) in [("clean", &input), ("noisy", &noisy_input)] {
        for seed in 0..10 {
            let (s, k) = prepare_seeded(input, scale, seed);
            let outside = s
                .positions
                .iter()
                .filter(|p| (0..3).any(|a| p[a] < lo[a] - margin || p[a] > hi[a] + margin))
                .count();
            assert_eq!(
                outside,
                0,
                "fandisk, {label}, seed {seed}: samples thrown off, worst {} eps",
                s.positions
                    .iter()
                    .map(|p| (0..3)
                        .map(|a| (lo[a] - p[a]).max(p[a] - hi[a]))
                        .fold(0.0, f64::max))
                    .fold(0.0, f64::max)
                    / scale
            );
            let g = features::extrinsic(&s, &k, &FeatureOptions::default(), &mut Progress::none())
                .unwrap();
            eprintln!("fandisk, {label}, sampling seed {seed}: {}", summary(&g));
            counts.push(g.vertices.len());
        }
    }
    let (min, max) = (counts.iter().min().unwrap(), counts.iter().max().unwrap());
    // The fandisk's crease network has about 20 corners and ends.
    assert!(
        *min >= 15,
        "fandisk: only {min} feature vertices ({counts:?})"
    );
    assert!(
        *max as f64 <= 1.10 * *min as f64,
        "fandisk: feature vertex counts (clean seeds 0-9, then noisy) {counts:?} differ by more than 10%"
    );
}

#[test]
fn rounded_box_intrinsic_peaks_are_its_corners() {
    // The 8 corners carry π/2 of total curvature each (Gauss–Bonnet), the rounded edges
    // and the faces none; the pointwise K of the square-window fit shows phantom curvature
    // on the edges (measured: 70–77 peaks when it decided them). Two sampling seeds.
    let (a, r, scale) = (1.0, 0.06, 0.05);
    let input = rounded_box(a, r);
    for seed in [7, 8] {
        let (s, k) = prepare_seeded(&input, scale, seed);
        let opts = FeatureOptions::default();
        let g = features::intrinsic(&s, &k, &opts, &mut Progress::none()).unwrap();
        assert_eq!(g.vertices.len(), 8, "seed {seed}: {}", summary(&g));
        // Each peak elliptic and within r of its corner's surface point (inner + r/√3 per
        // axis): the corner's curvature is spread over its sphere patch of radius ~r.
        let corner = a - r + r / 3f64.sqrt();
        for v in &g.vertices {
            assert_eq!(
                (v.kind, v.sign),
                (VertexKind::Peak, 1),
                "seed {seed}: {v:?}"
            );
            let expect = v.position.coords.map(|x| corner.copysign(x));
            assert!(
                (v.position.coords - expect).norm() < r,
                "seed {seed}: {:?}",
                v.position
            );
        }
        // 8 peaks, each joined to all 7 others (peak_neighbours = 8).
        assert_eq!(g.edges.len(), 28, "seed {seed}: {}", summary(&g));
    }
}

#[test]
fn plane_and_cylinder_have_no_intrinsic_peaks() {
    let scale = 0.05;
    // 60 × 60 vertices 1/30 apart.
    let plane = {
        let m = surface_shapes::grid(59.0 / 30.0, 59);
        SurfaceInput::from_mesh(m.positions, m.triangles).unwrap()
    };
    // An open tube of radius 2ε (κ·ε = 1/2) and length 2: the shared grid wrapped around
    // the z axis. Thin enough for the pointwise square-window K to show phantom peaks
    // (measured: 4 when it decided them; 9 at radius 1.5ε).
    let radius = 2.0 * scale;
    let cylinder = {
        let mut m = surface_shapes::grid(1.0, 60);
        for p in &mut m.positions {
            let phi = std::f64::consts::TAU * p.x;
            *p = Point3::new(radius * phi.cos(), radius * phi.sin(), 2.0 * p.y);
        }
        SurfaceInput::from_mesh(m.positions, m.triangles).unwrap()
    };
    for (name, input) in [("plane", plane), ("cylinder", cylinder)] {
        let (s, k) = prepare(&input, scale);
        let g =
            features::intrinsic(&s, &k, &FeatureOptions::default(), &mut Progress::none()).unwrap();
        assert!(g.vertices.is_empty(), "{name}: {}", summary(&g));
        assert!(g.edges.is_empty(), "{name}");
    }
}
