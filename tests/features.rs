//! Feature-graph tests: analytic shapes with known crease networks, the relief scenes'
//! motif instances, and the intrinsic graph under an isometric bend.

use gisd::curvature::{self, CurvatureOptions};
use gisd::features::{self, FeatureGraph, FeatureOptions, VertexKind};
use gisd::progress::Progress;
use gisd::surface::{self, SampledSurface, SamplingOptions, SurfaceInput};
use nalgebra::{Point3, Vector3};

/// Samples `input` at scale `scale` and estimates curvature there.
fn prepare(input: &SurfaceInput, scale: f64) -> (SampledSurface, Vec<curvature::Curvature>) {
    let s = surface::sample(
        input,
        scale,
        7,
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

/// A closed surface from a map of the cube [−1, 1]³'s surface: each face is an `n × n`
/// grid over the given 1D coordinates (ascending, from −1 to 1), mapped through `f`.
fn cube_mesh(coords: &[f64], f: impl Fn(Vector3<f64>) -> Point3<f64>) -> SurfaceInput {
    let m = coords.len();
    let mut positions = Vec::new();
    let mut triangles = Vec::new();
    // Faces as (normal axis, sign); the grid axes (a, b) are chosen so a × b = outward.
    for axis in 0..3 {
        for sign in [1.0, -1.0] {
            let (a, b) = ((axis + 1) % 3, (axis + 2) % 3);
            let base = positions.len() as u32;
            for &u in coords {
                for &v in coords {
                    let mut p = Vector3::zeros();
                    p[axis] = sign;
                    p[a] = u;
                    p[b] = v * sign;
                    positions.push(f(p));
                }
            }
            let at = |i: usize, j: usize| base + (i * m + j) as u32;
            for i in 0..m - 1 {
                for j in 0..m - 1 {
                    triangles.push([at(i, j), at(i + 1, j), at(i + 1, j + 1)]);
                    triangles.push([at(i, j), at(i + 1, j + 1), at(i, j + 1)]);
                }
            }
        }
    }
    // The faces share their border vertices only geometrically; the Poisson sampler works
    // on triangles, so duplicated border vertices are harmless.
    SurfaceInput::from_mesh(positions, triangles).unwrap()
}

/// 1D grid coordinates on [−1, 1]: `coarse` steps in the middle, `fine` steps in each band
/// of width `band` at the ends (where the rounding lives).
fn graded(coarse: usize, fine: usize, band: f64) -> Vec<f64> {
    let mut c = Vec::new();
    for i in 0..fine {
        c.push(-1.0 + band * i as f64 / fine as f64);
    }
    for i in 0..coarse {
        c.push(-1.0 + band + (2.0 - 2.0 * band) * i as f64 / coarse as f64);
    }
    for i in 0..=fine {
        c.push(1.0 - band + band * i as f64 / fine as f64);
    }
    c
}

/// The box [−a, a]³ with edges and corners rounded by radius `r`: the cube point `p` is
/// mapped to `clamp(p) + r·(p − clamp(p))/|p − clamp(p)|`, clamp to [−(a − r), a − r]³.
fn rounded_box(a: f64, r: f64) -> SurfaceInput {
    let inner = a - r;
    let band = r / a;
    cube_mesh(&graded(24, 12, band), |p| {
        let p = p * a;
        let c = p.map(|x| x.clamp(-inner, inner));
        let d = p - c;
        Point3::from(c + d * (r / d.norm()))
    })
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
        // Straight edges: |mean geodesic curvature| far below 1/length.
        assert!(
            e.curvature.abs() * expected < 0.5,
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
