//! Tests of the surface stage: input validation, Poisson-disk sampling, resampling,
//! normals, the topology graph and geodesics.

#[path = "common/surface_shapes.rs"]
mod surface_shapes;

use gisd::progress::Progress;
use gisd::spatial::PointIndex;
use gisd::surface::{self, SamplingOptions, SurfaceInput};
use surface_shapes::{cuboid, grid, icosphere, Mesh};

use std::sync::Arc;

use gisd::surface::{
    expected_sample_count, geodesic_distances, geodesic_voronoi, Dijkstra, SampledSurface,
    TopologyGraph,
};
use gisd::{Error, Stage};
use nalgebra::{Point3, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use surface_shapes::{sphere_points, torus_points, torus_tube_centre};

fn mesh_input(m: &Mesh) -> SurfaceInput {
    SurfaceInput::from_mesh(m.positions.clone(), m.triangles.clone()).unwrap()
}

fn sample_at(input: &SurfaceInput, scale: f64, seed: u64) -> SampledSurface {
    surface::sample(
        input,
        scale,
        seed,
        &SamplingOptions::default(),
        &mut Progress::none(),
    )
    .unwrap()
}

/// Scale that makes the default Poisson radius (0.5 ε) equal to `radius`.
fn scale_for_radius(radius: f64) -> f64 {
    radius / SamplingOptions::default().mesh_spacing
}

fn nearest_other_distance(points: &[Point3<f64>]) -> f64 {
    let index = PointIndex::new(points);
    points
        .iter()
        .map(|p| index.nearest_k(p, 2)[1].distance)
        .fold(f64::INFINITY, f64::min)
}

fn is_geometry(r: Result<SurfaceInput, Error>, needle: &str) {
    match r {
        Err(Error::InvalidGeometry(m)) => assert!(m.contains(needle), "message {m:?}"),
        other => panic!("expected InvalidGeometry containing {needle:?}, got {other:?}"),
    }
}

fn tetra() -> Vec<Point3<f64>> {
    vec![
        Point3::new(0.0, 0.0, 0.0),
        Point3::new(1.0, 0.0, 0.0),
        Point3::new(0.0, 1.0, 0.0),
        Point3::new(0.0, 0.0, 1.0),
    ]
}

#[test]
fn invalid_points_are_rejected_with_their_variant() {
    let mut p = tetra();
    p[2].y = f64::NAN;
    is_geometry(SurfaceInput::from_points(p, None), "vertex 2");
    let mut p = tetra();
    p[3].z = f64::INFINITY;
    is_geometry(SurfaceInput::from_points(p, None), "vertex 3");
    is_geometry(SurfaceInput::from_points(Vec::new(), None), "at least 4");
    is_geometry(
        SurfaceInput::from_points(tetra()[..3].to_vec(), None),
        "at least 4",
    );
    let same = vec![Point3::new(1e6, 2.0, 3.0); 10];
    is_geometry(SurfaceInput::from_points(same, None), "coincident");
    // On a line up to rounding noise far below the tolerance (1e-9 of the diagonal).
    let line: Vec<_> = (0..10)
        .map(|i| Point3::new(i as f64, 2.0 * i as f64, 1e-14 * (i % 2) as f64))
        .collect();
    is_geometry(SurfaceInput::from_points(line, None), "line");
    // An oblique line far from the origin: its covariance's second eigenvalue carries
    // rounding noise of ~1e-6 of the extent, which an eigenvalue test took for width.
    let oblique: Vec<_> = (0..100)
        .map(|i| Point3::new(1.0 + i as f64, 2.0 + 2.0 * i as f64, -0.5 * i as f64))
        .collect();
    is_geometry(SurfaceInput::from_points(oblique, None), "line");
    // Barely off the line (1e-6 of the diagonal) is a valid, if thin, surface.
    let thin: Vec<_> = (0..100)
        .map(|i| Point3::new(i as f64, 2.0 * i as f64, 2e-4 * (i % 2) as f64))
        .collect();
    assert!(SurfaceInput::from_points(thin, None).is_ok());
    // Coplanar input is a valid (flat) surface.
    let flat: Vec<_> = (0..16)
        .map(|i| Point3::new((i % 4) as f64, (i / 4) as f64, 0.0))
        .collect();
    assert!(SurfaceInput::from_points(flat, None).is_ok());
}

#[test]
fn invalid_normals_are_rejected_with_their_variant() {
    let n = vec![Vector3::z(); 3];
    assert!(matches!(
        SurfaceInput::from_points(tetra(), Some(n)),
        Err(Error::InvalidArgument(_))
    ));
    let mut n = vec![Vector3::z(); 4];
    n[1] = Vector3::zeros();
    is_geometry(SurfaceInput::from_points(tetra(), Some(n)), "normal 1");
    let mut n = vec![Vector3::z(); 4];
    n[3].x = f64::NAN;
    is_geometry(SurfaceInput::from_points(tetra(), Some(n)), "normal 3");
    let n = vec![Vector3::new(0.0, 0.0, 3.0); 4];
    let input = SurfaceInput::from_points(tetra(), Some(n)).unwrap();
    assert!(input
        .normals
        .unwrap()
        .iter()
        .all(|n| (n.norm() - 1.0).abs() < 1e-15));
}

#[test]
fn invalid_meshes_are_rejected_with_their_variant() {
    let tris = vec![[0, 1, 2], [0, 1, 3], [0, 2, 3], [1, 2, 3]];
    assert!(SurfaceInput::from_mesh(tetra(), tris.clone()).is_ok());
    is_geometry(
        SurfaceInput::from_mesh(tetra(), vec![[0, 1, 2], [0, 4, 3]]),
        "triangle 1",
    );
    is_geometry(SurfaceInput::from_mesh(tetra(), Vec::new()), "triangle");
    // Only degenerate triangles: zero total area.
    is_geometry(
        SurfaceInput::from_mesh(tetra(), vec![[0, 0, 1], [2, 3, 3]]),
        "zero total area",
    );
    let mut p = tetra();
    p[0].x = f64::NEG_INFINITY;
    is_geometry(SurfaceInput::from_mesh(p, tris), "vertex 0");
    // A zero-area triangle among good ones is accepted and receives no samples.
    let mut m = grid(1.0, 4);
    m.triangles.push([0, 0, 1]);
    let degenerate = m.triangles.len() as u32 - 1;
    let s = sample_at(&mesh_input(&m), scale_for_radius(0.05), 1);
    assert!(!s.origin.contains(&degenerate));
}

#[test]
fn invalid_options_and_scales_are_rejected() {
    let input = mesh_input(&grid(1.0, 4));
    type Spoil = fn(&mut SamplingOptions);
    let bad_options: [(&str, Spoil); 10] = [
        ("mesh_spacing", |o| o.mesh_spacing = 0.0),
        ("min_spacing", |o| o.min_spacing = f64::NAN),
        ("topology_k", |o| o.topology_k = 0),
        ("topology_max_edge", |o| o.topology_max_edge = -1.0),
        ("normal_k", |o| o.normal_k = 2),
        ("auto_scale_factor", |o| o.auto_scale_factor = f64::INFINITY),
        ("crease_angle_degrees", |o| o.crease_angle_degrees = 90.0),
        ("crease_angle_degrees", |o| {
            o.crease_angle_degrees = f64::NAN
        }),
        ("max_samples", |o| o.max_samples = 3),
        ("max_samples", |o| o.max_samples = u32::MAX as usize),
    ];
    for (field, spoil) in bad_options {
        let mut opts = SamplingOptions::default();
        spoil(&mut opts);
        match opts.validate() {
            Err(Error::InvalidArgument(m)) => assert!(m.contains(field), "{m}"),
            other => panic!("{field}: {other:?}"),
        }
        let r = surface::sample(&input, 0.1, 0, &opts, &mut Progress::none());
        assert!(matches!(r, Err(Error::InvalidArgument(_))));
    }
    assert!(SamplingOptions::default().validate().is_ok());
    let opts = SamplingOptions::default();
    for scale in [0.0, -1.0, f64::NAN, 100.0] {
        let r = surface::sample(&input, scale, 0, &opts, &mut Progress::none());
        assert!(
            matches!(r, Err(Error::InvalidArgument(_))),
            "scale {scale}: {r:?}"
        );
    }
    // A scale so small that the samples would exhaust memory hits the sample limit.
    let r = surface::sample(&input, 1e-9, 0, &opts, &mut Progress::none());
    assert!(
        matches!(&r, Err(Error::OutOfMemory(m)) if m.contains("max_samples")),
        "{r:?}"
    );
}

#[test]
fn max_samples_is_checked_before_sampling() {
    // The unit square at Poisson radius r gives about 1 / (1.78 r²) samples.
    let input = mesh_input(&grid(1.0, 8));
    let radius = 0.02; // about 1400 samples
    let limited = |max_samples| SamplingOptions {
        max_samples,
        ..SamplingOptions::default()
    };
    let scale = scale_for_radius(radius);
    let sample =
        |opts: &SamplingOptions| surface::sample(&input, scale, 1, opts, &mut Progress::none());
    let r = sample(&limited(1000));
    assert!(
        matches!(&r, Err(Error::OutOfMemory(m)) if m.contains("sampling.max_samples = 1000")),
        "{r:?}"
    );
    // The check uses the expected count + 10 % (the measured bound of the estimate), so a
    // limit that high always holds.
    let expected = surface::expected_sample_count(1.0, radius);
    let n = sample(&limited((expected * 1.1).ceil() as usize))
        .unwrap()
        .len();
    assert!(
        n as f64 <= expected * 1.1,
        "{n} samples, expected {expected}"
    );

    // Point clouds: the count after resampling is checked.
    let cloud =
        SurfaceInput::from_points(sphere_points(2000, 1.0, Point3::origin(), 5), None).unwrap();
    let kept = surface::sample(&cloud, 0.1, 0, &limited(2000), &mut Progress::none())
        .unwrap()
        .len();
    assert!(kept < 2000, "resampling at 0.025 thins 2000 random points");
    let exact = surface::sample(&cloud, 0.1, 0, &limited(kept), &mut Progress::none());
    assert_eq!(exact.map(|s| s.len()), Ok(kept));
    let r = surface::sample(&cloud, 0.1, 0, &limited(kept - 1), &mut Progress::none());
    assert!(matches!(r, Err(Error::OutOfMemory(_))), "{r:?}");
    // Far above the limit, it fails before the outlier test, with the same message.
    let r = surface::sample(&cloud, 0.1, 0, &limited(kept / 4), &mut Progress::none());
    assert!(
        matches!(&r, Err(Error::OutOfMemory(m)) if m.contains("max_samples")),
        "{r:?}"
    );
}

/// Checks the Poisson-disk guarantees on `m` at radius `r`: spacing ≥ r, count within 10 %
/// of the estimate, every vertex within 2r of a sample (near-maximal: a hole that large
/// needs an empty candidate disc, probability e^(−6π) ≈ 1e-8), unit normals equal to
/// `normal(p)`.
fn check_poisson(m: &Mesh, r: f64, normal: impl Fn(&Point3<f64>) -> Vector3<f64>) {
    let input = mesh_input(m);
    let s = sample_at(&input, scale_for_radius(r), 7);
    assert_eq!(s.spacing, r);
    // Spacing is an exact guarantee; 1e-12 allows for rounding of the distance itself.
    assert!(nearest_other_distance(&s.positions) >= r * (1.0 - 1e-12));
    let expected = expected_sample_count(m.area(), r);
    let n = s.positions.len() as f64;
    println!("{n} samples, area / (n r²) = {:.3}", m.area() / (n * r * r));
    assert!(
        (n / expected - 1.0).abs() < 0.1,
        "{n} samples, {expected} expected"
    );
    for (v, &si) in s.vertex_to_sample.iter().enumerate() {
        assert!((input.positions[v] - s.positions[si as usize]).norm() < 2.0 * r);
    }
    for (p, n) in s.positions.iter().zip(&s.normals) {
        // Face normals of a level-4 icosphere (edges ≈ 0.07 R) deviate from the radial
        // direction by at most the corner-to-centre angle of a face, ≈ 3° (cos > 0.997).
        assert!(n.dot(&normal(p)) > 0.997, "normal {n:?} at {p:?}");
    }
}

#[test]
fn poisson_sphere_spacing_count_and_normals() {
    check_poisson(&icosphere(1.0, 4), 0.03, |p| p.coords.normalize());
}

#[test]
fn poisson_plane_spacing_count_and_normals() {
    check_poisson(&grid(2.0, 16), 0.03, |_| Vector3::z());
}

#[test]
fn poisson_thin_box_spacing_count_and_normals() {
    // 1 × 1 × 0.05: opposite faces 1.7 r apart, so spacing holds across the thin walls.
    check_poisson(&cuboid(1.0, 1.0, 0.05), 0.03, |p| {
        let d = Vector3::new(p.x - 0.5, p.y - 0.5, (p.z - 0.025) * 20.0);
        let a = d.iamax();
        Vector3::ith(a, d[a].signum())
    });
}

#[test]
fn vertex_to_sample_matches_brute_force() {
    let m = icosphere(1.0, 3);
    let input = mesh_input(&m);
    let s = sample_at(&input, scale_for_radius(0.2), 3);
    for (v, p) in input.positions.iter().enumerate() {
        let best = s
            .positions
            .iter()
            .map(|q| (p - q).norm())
            .fold(f64::INFINITY, f64::min);
        let got = (p - s.positions[s.vertex_to_sample[v] as usize]).norm();
        assert!((got - best).abs() < 1e-12, "vertex {v}: {got} vs {best}");
    }
}

#[test]
fn pca_normals_of_a_sphere_point_cloud_point_outward() {
    let c = Point3::new(0.3, -1.0, 2.0);
    let points = sphere_points(20_000, 1.5, c, 11);
    let input = SurfaceInput::from_points(points, None).unwrap();
    let opts = SamplingOptions::default();
    let s = sample_at(&input, surface::auto_scale(&input, &opts), 0);
    let outward = s
        .positions
        .iter()
        .zip(&s.normals)
        .filter(|(p, n)| n.dot(&(*p - c)) > 0.0)
        .count();
    assert!(
        outward as f64 > 0.995 * s.len() as f64,
        "{outward} of {}",
        s.len()
    );
    // PCA over 12 neighbours of a densely sampled sphere is within a few degrees.
    let accurate = s
        .positions
        .iter()
        .zip(&s.normals)
        .filter(|(p, n)| n.dot(&(*p - c).normalize()) > 0.99)
        .count();
    assert!(accurate as f64 > 0.99 * s.len() as f64);
}

#[test]
fn pca_normals_of_a_torus_point_cloud_point_outward() {
    let (big, small) = (1.0, 0.35);
    let points = torus_points(30_000, big, small, 5);
    let input = SurfaceInput::from_points(points, None).unwrap();
    let opts = SamplingOptions::default();
    let s = sample_at(&input, surface::auto_scale(&input, &opts), 0);
    let outward = s
        .positions
        .iter()
        .zip(&s.normals)
        .filter(|(p, n)| n.dot(&(*p - torus_tube_centre(p, big))) > 0.0)
        .count();
    assert!(
        outward as f64 > 0.995 * s.len() as f64,
        "{outward} of {}",
        s.len()
    );
}

#[test]
fn given_normals_are_kept() {
    let points = sphere_points(3000, 1.0, Point3::origin(), 2);
    let normals: Vec<_> = points.iter().map(|p| p.coords * -2.0).collect();
    let input = SurfaceInput::from_points(points, Some(normals)).unwrap();
    let s = sample_at(&input, 0.1, 0);
    for (k, &o) in s.origin.iter().enumerate() {
        assert_eq!(s.positions[k], input.positions[o as usize]);
        assert!((s.normals[k] + input.positions[o as usize].coords).norm() < 1e-12);
    }
}

#[test]
fn resampling_keeps_spacing_and_maps_dropped_points() {
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let mut points = sphere_points(4000, 1.0, Point3::origin(), 4);
    // Near-duplicates, which resampling must drop.
    for i in 0..2000 {
        let jitter = Vector3::new(rng.random(), rng.random(), rng.random()) * 1e-3;
        points.push(points[i] + jitter);
    }
    let input = SurfaceInput::from_points(points, None).unwrap();
    let scale = 0.1;
    let s = sample_at(&input, scale, 0);
    let spacing = 0.25 * scale;
    assert_eq!(s.spacing, spacing);
    assert!(nearest_other_distance(&s.positions) >= spacing);
    assert!(s.len() < 4000, "the near-duplicates were dropped");
    for (v, &si) in s.vertex_to_sample.iter().enumerate() {
        // Greedy thinning drops a point only when a kept point lies within the spacing.
        assert!((input.positions[v] - s.positions[si as usize]).norm() < spacing);
    }
}

#[test]
fn topology_graph_is_symmetric_sorted_and_bounded() {
    let input = mesh_input(&icosphere(1.0, 4));
    let opts = SamplingOptions::default();
    let scale = 0.06;
    let s = sample_at(&input, scale, 1);
    let g = &s.topology;
    assert_eq!(g.vertex_count(), s.len());
    let index = PointIndex::new(&s.positions);
    let mut directed = 0;
    for i in 0..g.vertex_count() as u32 {
        let nb: Vec<_> = g.neighbours(i).collect();
        directed += nb.len();
        assert!(
            nb.windows(2).all(|w| w[0].0 < w[1].0),
            "sorted, no duplicates"
        );
        assert!(nb.len() >= opts.topology_k && nb.len() < g.vertex_count());
        for &(j, l) in &nb {
            assert_ne!(i, j);
            assert!(l <= opts.topology_max_edge * scale * (1.0 + 1e-6));
            let exact = (s.positions[i as usize] - s.positions[j as usize]).norm();
            assert!((l - exact).abs() <= 1e-6 * exact, "f32 lengths");
            let back = g.neighbours(j).find(|&(k, _)| k == i).expect("symmetric");
            assert_eq!(back.1, l);
        }
        // Contains the sample's own k nearest neighbours.
        for n in index.nearest_k(&s.positions[i as usize], opts.topology_k + 1) {
            assert!(n.index == i || nb.iter().any(|&(j, _)| j == n.index));
        }
    }
    assert_eq!(directed, 2 * g.edge_count());
    assert_eq!(g.components().0, 1);
}

#[test]
fn topology_graph_drops_long_edges_between_far_parts() {
    let mut points = sphere_points(2000, 1.0, Point3::origin(), 1);
    points.extend(sphere_points(2000, 1.0, Point3::new(5.0, 0.0, 0.0), 2));
    let input = SurfaceInput::from_points(points, None).unwrap();
    let s = sample_at(&input, 0.2, 0);
    let (count, label) = s.topology.components();
    assert_eq!(count, 2);
    for (p, &l) in s.positions.iter().zip(&label) {
        assert_eq!(
            l,
            label[0] ^ u32::from((p.x > 2.5) != (s.positions[0].x > 2.5))
        );
    }
}

/// All-pairs shortest paths by Floyd–Warshall over the vertices with `allowed`.
fn floyd(g: &TopologyGraph, allowed: impl Fn(u32) -> bool) -> Vec<Vec<f64>> {
    let n = g.vertex_count();
    let mut d = vec![vec![f64::INFINITY; n]; n];
    for (i, row) in d.iter_mut().enumerate() {
        row[i] = 0.0;
        for (j, l) in g.neighbours(i as u32) {
            if allowed(i as u32) && allowed(j) {
                row[j as usize] = l;
            }
        }
    }
    for k in 0..n {
        for i in 0..n {
            for j in 0..n {
                let via = d[i][k] + d[k][j];
                if via < d[i][j] {
                    d[i][j] = via;
                }
            }
        }
    }
    d
}

fn random_graph(n: usize, seed: u64) -> TopologyGraph {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let points: Vec<Point3<f64>> = (0..n)
        .map(|_| Point3::new(rng.random(), rng.random(), rng.random::<f64>() * 0.2))
        .collect();
    let index = PointIndex::new(&points);
    TopologyGraph::build(&points, &index, 6, 0.25, &mut Progress::none()).unwrap()
}

#[test]
fn dijkstra_matches_floyd_warshall() {
    let g = random_graph(250, 3);
    let all = floyd(&g, |_| true);
    // Distances are sums of the same f32-rounded edge lengths in a different order.
    let tol = 1e-9;
    let single = geodesic_distances(&g, 17);
    for v in 0..g.vertex_count() {
        assert!(single[v] == all[17][v] || (single[v] - all[17][v]).abs() < tol);
    }
    let sources = [4u32, 99, 180, 99];
    let (dist, label) = geodesic_voronoi(&g, &sources);
    for v in 0..g.vertex_count() {
        let best = sources
            .iter()
            .map(|&s| all[s as usize][v])
            .fold(f64::INFINITY, f64::min);
        if best.is_infinite() {
            assert!(dist[v].is_infinite() && label[v] == u32::MAX);
            continue;
        }
        assert!((dist[v] - best).abs() < tol);
        let own = all[sources[label[v] as usize] as usize][v];
        assert!((own - best).abs() < tol, "label is a nearest source");
        assert_ne!(label[v], 3, "duplicate source keeps its first index");
    }
    let mut d = Dijkstra::new(&g);
    for (source, radius) in [(17u32, 0.3), (200, 0.15), (17, 0.05)] {
        d.run(&[source], radius);
        let mut expected: Vec<u32> = (0..g.vertex_count() as u32)
            .filter(|&v| all[source as usize][v as usize] <= radius)
            .collect();
        let mut got = d.settled().to_vec();
        got.sort_unstable();
        expected.sort_unstable();
        assert_eq!(got, expected, "bounded run from {source}, radius {radius}");
        for &v in &got {
            let path = d.path_to(v).unwrap();
            assert_eq!((path[0], *path.last().unwrap()), (source, v));
            let length: f64 = path
                .windows(2)
                .map(|w| g.neighbours(w[0]).find(|&(j, _)| j == w[1]).unwrap().1)
                .sum();
            assert!((length - d.distance(v).unwrap()).abs() < tol);
        }
        let outside =
            (0..g.vertex_count() as u32).find(|&v| all[source as usize][v as usize] > radius);
        if let Some(v) = outside {
            assert_eq!(d.distance(v), None);
            assert_eq!(d.path_to(v), None);
        }
    }
    assert!((d.distance_between(3, 140, f64::INFINITY).unwrap() - all[3][140]).abs() < tol);
    let allowed = |v: u32| !v.is_multiple_of(3);
    let sub = floyd(&g, allowed);
    d.run_filtered(&[1], f64::INFINITY, allowed);
    for v in 0..g.vertex_count() as u32 {
        match d.distance(v) {
            Some(x) => assert!((x - sub[1][v as usize]).abs() < tol),
            None => assert!(sub[1][v as usize].is_infinite()),
        }
    }
}

/// Ratio of graph to true geodesic distance (mean, max) over samples with true distance in
/// [lo, hi] from the sample nearest `from`.
fn geodesic_ratio(
    s: &SampledSurface,
    from: Point3<f64>,
    lo: f64,
    hi: f64,
    truth: impl Fn(&Point3<f64>, &Point3<f64>) -> f64,
) -> (f64, f64, f64) {
    let source = PointIndex::new(&s.positions).nearest(&from).unwrap().index;
    let graph = geodesic_distances(&s.topology, source);
    let a = s.positions[source as usize];
    let ratios: Vec<f64> = s
        .positions
        .iter()
        .zip(&graph)
        .filter_map(|(p, &d)| {
            let t = truth(&a, p);
            (lo..=hi).contains(&t).then(|| d / t)
        })
        .collect();
    let mean = ratios.iter().sum::<f64>() / ratios.len() as f64;
    let min = ratios.iter().copied().fold(f64::INFINITY, f64::min);
    let max = ratios.iter().copied().fold(0.0, f64::max);
    println!("graph / true distance: min {min:.4}, mean {mean:.4}, max {max:.4}");
    (min, mean, max)
}

#[test]
fn geodesics_on_a_plane_approximate_euclidean_distance() {
    let s = sample_at(&mesh_input(&grid(1.0, 8)), scale_for_radius(0.01), 2);
    let (min, mean, max) = geodesic_ratio(&s, Point3::new(0.5, 0.5, 0.0), 0.2, 0.45, |a, b| {
        (a - b).norm()
    });
    // A graph path is never shorter than the straight line. Its zig-zag through a 12-NN
    // graph of Poisson samples (20–45 spacings away) adds about 1.5 % on average and about
    // 3 % in the worst direction (measured); the bounds leave room for other seeds.
    assert!(min >= 1.0 - 1e-6, "{min}");
    assert!(mean < 1.03 && max < 1.05, "{mean} {max}");
}

#[test]
fn geodesics_on_a_sphere_approximate_great_circles() {
    let r = 2.0;
    let s = sample_at(&mesh_input(&icosphere(r, 5)), scale_for_radius(0.04), 2);
    let (min, mean, max) = geodesic_ratio(&s, Point3::new(0.0, 0.0, r), 0.8, 5.5, |a, b| {
        r * a.coords.angle(&b.coords)
    });
    // Chords are shorter than arcs by (edge/R)²/24 < 0.01 %, so as on the plane the graph's
    // zig-zag dominates: about 1.5 % on average, about 3 % at most (measured).
    assert!(min > 0.99, "{min}");
    assert!(mean < 1.03 && max < 1.05, "{mean} {max}");
}

fn assert_identical(a: &SampledSurface, b: &SampledSurface) {
    assert_eq!(a.positions, b.positions);
    assert_eq!(a.normals, b.normals);
    assert_eq!(a.origin, b.origin);
    assert_eq!(a.vertex_to_sample, b.vertex_to_sample);
    assert_eq!(a.topology, b.topology);
}

fn sample_with_threads(input: &SurfaceInput, scale: f64, threads: usize) -> SampledSurface {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    let mut progress = Progress::new(None, Stage::Samples, Some(Arc::new(pool)));
    surface::sample(input, scale, 5, &SamplingOptions::default(), &mut progress).unwrap()
}

#[test]
fn sampling_is_deterministic_for_a_seed_and_any_thread_count() {
    let mesh = mesh_input(&icosphere(1.0, 4));
    let a = sample_at(&mesh, 0.05, 42);
    assert_identical(&a, &sample_at(&mesh, 0.05, 42));
    assert_ne!(a.positions, sample_at(&mesh, 0.05, 43).positions);
    assert_identical(
        &sample_with_threads(&mesh, 0.05, 1),
        &sample_with_threads(&mesh, 0.05, 2),
    );
    let cloud = SurfaceInput::from_points(torus_points(20_000, 1.0, 0.3, 8), None).unwrap();
    assert_identical(
        &sample_with_threads(&cloud, 0.05, 1),
        &sample_with_threads(&cloud, 0.05, 2),
    );
}

#[test]
fn progress_is_monotone_ends_at_one_and_cancels() {
    let input = mesh_input(&icosphere(1.0, 4));
    let opts = SamplingOptions::default();
    let mut seen = Vec::new();
    let mut cb = |stage: Stage, f: f64| {
        assert_eq!(stage, Stage::Samples);
        seen.push(f);
        true
    };
    let mut progress = Progress::new(Some(&mut cb), Stage::Samples, None);
    surface::sample(&input, 0.02, 0, &opts, &mut progress).unwrap();
    assert!(seen.windows(2).all(|w| w[0] <= w[1]));
    assert_eq!(seen.last(), Some(&1.0));
    assert!(seen.len() > 10);
    for stop_after in [1, 5, 20] {
        let mut calls = 0;
        let mut cb = |_: Stage, _: f64| {
            calls += 1;
            calls < stop_after
        };
        let mut progress = Progress::new(Some(&mut cb), Stage::Samples, None);
        let r = surface::sample(&input, 0.02, 0, &opts, &mut progress);
        assert!(matches!(r, Err(Error::Cancelled)));
        assert_eq!(calls, stop_after, "no report after the cancel");
    }
}

#[test]
fn auto_scale_is_twice_the_typical_spacing() {
    let m = grid(1.0, 10);
    let opts = SamplingOptions::default();
    // Median edge of the split quads: two sides 0.1 and one diagonal per triangle.
    assert!((surface::auto_scale(&mesh_input(&m), &opts) - 0.2).abs() < 1e-12);
    // The grid's nodes as a cloud: the 8th nearest other node is a diagonal one, h·√2
    // away, so the density spacing is h·√2·√(π/8) = h·√π/2 (the exact spacing is h).
    let cloud = SurfaceInput::from_points(m.positions.clone(), None).unwrap();
    let expected = 2.0 * 0.1 * std::f64::consts::PI.sqrt() / 2.0;
    assert!((surface::auto_scale(&cloud, &opts) - expected).abs() < 1e-12);
    // A random cloud: twice the density spacing 1/√ρ = √(4πr²/n), within 10% (the 8th
    // neighbour distance of a Poisson process spreads by about 1/√8 = 35% per point; its
    // median over 5000 points is far tighter).
    let (n, r) = (5000, 1.0);
    let points = surface_shapes::sphere_points(n, r, Point3::origin(), 3);
    let cloud = SurfaceInput::from_points(points, None).unwrap();
    let density_spacing = (4.0 * std::f64::consts::PI * r * r / n as f64).sqrt();
    let got = surface::auto_scale(&cloud, &opts) / (2.0 * density_spacing);
    assert!((got - 1.0).abs() < 0.1, "auto ε / (2/√ρ) = {got}");
}

/// The sample budget: on a mesh finer than `auto_max_samples` samples at twice its edge
/// length the automatic ε gives about that many samples (within 15%: the estimate uses the
/// Poisson-disk constant 1.78, measured 1.74–1.77, and strided triangle areas); a point
/// cloud of the same surface gets the same ε (within 10%: its area comes from the median
/// density spacing, within 10% on random points, see above, and enters as a square root).
#[test]
fn auto_scale_keeps_about_auto_max_samples_samples() {
    let budget = 5000;
    let opts = SamplingOptions {
        auto_max_samples: budget,
        ..SamplingOptions::default()
    };
    let unlimited = SamplingOptions {
        auto_max_samples: 0,
        ..opts.clone()
    };
    let roomy = SamplingOptions {
        auto_max_samples: 200_000,
        ..opts.clone()
    };
    let sphere = mesh_input(&icosphere(1.0, 6));
    let cloud =
        SurfaceInput::from_points(sphere_points(40_000, 1.0, Point3::origin(), 5), None).unwrap();
    let mesh_scale = surface::auto_scale(&sphere, &opts);
    let count = sample_at(&sphere, mesh_scale, 0).len() as f64 / budget as f64;
    assert!((count - 1.0).abs() < 0.15, "samples / budget = {count}");
    let cloud_scale = surface::auto_scale(&cloud, &opts);
    assert!(
        (cloud_scale / mesh_scale - 1.0).abs() < 0.1,
        "cloud ε {cloud_scale} against the mesh's {mesh_scale}"
    );
    for input in [&sphere, &cloud] {
        let resolution = surface::auto_scale(input, &unlimited);
        assert!(surface::auto_scale(input, &opts) > 1.5 * resolution);
        // Within the budget the resolution alone decides.
        assert_eq!(surface::auto_scale(input, &roomy), resolution);
    }
}

/// Timing print for a mesh of about a million vertices (not an assertion; run with
/// `cargo test --release --test surface -- --ignored --nocapture`).
#[test]
#[ignore]
fn timing_million_vertex_mesh() {
    let m = icosphere(1.0, 9); // 2.6 M vertices, 5.2 M triangles
    let input = mesh_input(&m);
    let opts = SamplingOptions::default();
    // About two million samples.
    let scale = scale_for_radius((m.area() / (2.0e6 * surface::poisson::SAMPLE_AREA)).sqrt());
    let start = std::time::Instant::now();
    let mut marks = Vec::new();
    let mut last = start.elapsed();
    let mut longest_gap = (std::time::Duration::ZERO, 0.0);
    let mut cb = |_s: gisd::Stage, f: f64| {
        let now = start.elapsed();
        if now - last > longest_gap.0 {
            longest_gap = (now - last, f);
        }
        last = now;
        if marks.last().is_none_or(|&(g, _)| f >= g + 0.1) {
            marks.push((f, now));
        }
        true
    };
    let mut progress = Progress::new(Some(&mut cb), gisd::Stage::Samples, None);
    let s = surface::sample(&input, scale, 1, &opts, &mut progress).unwrap();
    println!(
        "{} vertices, {} triangles -> {} samples in {:?}",
        input.vertex_count(),
        input.triangle_count(),
        s.positions.len(),
        start.elapsed()
    );
    for (f, t) in marks {
        println!("  {f:.2} at {t:?}");
    }
    println!(
        "  longest time between two progress reports: {:?}, ending at {:.3}",
        longest_gap.0, longest_gap.1
    );
}

#[test]
fn poisson_samples_lie_on_the_phong_surface_of_a_sphere() {
    // Level 3 (edges ≈ 0.13): the flat triangles' centroids lie up to 4.5e-3 inside the
    // unit sphere (the h²κ/8 sag). Phong placement with the vertex normals (exact on the
    // sphere) cancels the quadratic part of it; measured: samples at most 2.0e-4 and on
    // average 4.5e-5 off the sphere, normals within 0.3° of the radial direction.
    let m = icosphere(1.0, 3);
    let flat_sag = m
        .triangles
        .iter()
        .map(|t| {
            let c: Vector3<f64> = t.iter().map(|&v| m.positions[v as usize].coords).sum();
            1.0 - c.norm() / 3.0
        })
        .fold(0.0, f64::max);
    let s = sample_at(&mesh_input(&m), scale_for_radius(0.02), 3);
    let off: Vec<f64> = s
        .positions
        .iter()
        .map(|p| (p.coords.norm() - 1.0).abs())
        .collect();
    let max_off = off.iter().copied().fold(0.0, f64::max);
    let mean_off = off.iter().sum::<f64>() / off.len() as f64;
    println!(
        "flat sag {flat_sag:.3e}; samples off the sphere: max {max_off:.3e}, mean {mean_off:.3e}"
    );
    // The remaining error is of higher order in h: a tenth (max) and a fiftieth (mean) of
    // the flat sag leave a factor 2 of margin over the measured values.
    assert!(max_off < flat_sag / 10.0);
    assert!(mean_off < flat_sag / 50.0);
    for (p, n) in s.positions.iter().zip(&s.normals) {
        // Face normals deviate up to ≈ 6° here; the interpolated ones measured < 0.3°.
        assert!(
            n.dot(&p.coords.normalize()) > 0.5f64.to_radians().cos(),
            "normal {n:?} at {p:?}"
        );
    }
}

#[test]
fn poisson_samples_keep_sharp_edges_flat() {
    // The box's vertex normals (its corners' diagonals) deviate 54.7° from the face normals,
    // beyond the default 30° crease angle: no corner is displaced, every sample lies on its
    // face.
    let s = sample_at(
        &mesh_input(&cuboid(1.0, 1.0, 0.05)),
        scale_for_radius(0.03),
        5,
    );
    let extent = [1.0, 1.0, 0.05];
    for p in &s.positions {
        let off = (0..3)
            .map(|a| p[a].abs().min((p[a] - extent[a]).abs()))
            .fold(f64::INFINITY, f64::min);
        // Only rounding of the barycentric combination remains.
        assert!(off < 1e-12, "sample {p:?} off the box by {off:e}");
    }
}

/// The samples of `m` at radius `r` (seed 2) with the vertex round on or off.
fn sample_vertices_first(m: &Mesh, r: f64, vertices: bool) -> SampledSurface {
    let opts = SamplingOptions {
        mesh_vertex_samples: vertices,
        ..SamplingOptions::default()
    };
    surface::sample(
        &mesh_input(m),
        scale_for_radius(r),
        2,
        &opts,
        &mut Progress::none(),
    )
    .unwrap()
}

/// How many of `m`'s vertices are also (exactly) sample positions.
fn vertices_sampled(m: &Mesh, s: &SampledSurface) -> usize {
    m.positions
        .iter()
        .enumerate()
        .filter(|&(v, p)| s.positions[s.vertex_to_sample[v] as usize] == *p)
        .count()
}

#[test]
fn poisson_vertex_round_takes_the_smooth_vertices() {
    // Level 3 (edges ≈ 0.13 ≫ r): every vertex is a sample at its own position, with its
    // angle-weighted vertex normal, radial to within the mesh's discretisation (measured
    // ≤ 0.3°; the bound is the 0.5° of the Phong test above).
    let m = icosphere(1.0, 3);
    let s = sample_vertices_first(&m, 0.02, true);
    assert_eq!(vertices_sampled(&m, &s), m.positions.len());
    for (v, p) in m.positions.iter().enumerate() {
        let n = s.normals[s.vertex_to_sample[v] as usize];
        assert!(n.dot(&p.coords.normalize()) > 0.5f64.to_radians().cos());
    }
    assert!(nearest_other_distance(&s.positions) >= 0.02 * (1.0 - 1e-12));
    // Without the vertex round no sample falls on a vertex (Phong points of the interiors).
    let area_only = sample_vertices_first(&m, 0.02, false);
    assert_eq!(vertices_sampled(&m, &area_only), 0);
    // The box's corners are crease corners on every face: none is a candidate, and every
    // sample carries its face's normal.
    let b = cuboid(1.0, 1.0, 0.05);
    let s = sample_vertices_first(&b, 0.03, true);
    assert_eq!(vertices_sampled(&b, &s), 0);
    for n in &s.normals {
        assert!((n.amax() - 1.0).abs() < 1e-12, "normal {n:?}");
    }
}

#[test]
fn max_samples_holds_when_vertices_pack_densely() {
    // A square lattice 1.05 r apart: every vertex is a sample, one per 1.1 r², 1.6 times the
    // area rounds' estimate + 10 % that the check before sampling uses; the final count is
    // checked too.
    let m = grid(1.0, 40);
    let r = 0.025 / 1.05;
    let n = sample_vertices_first(&m, r, true).len();
    assert!(
        n as f64 > 1.1 * expected_sample_count(1.0, r),
        "{n} samples"
    );
    let limited = |max_samples| SamplingOptions {
        max_samples,
        mesh_vertex_samples: true,
        ..SamplingOptions::default()
    };
    let sample = |opts: &SamplingOptions| {
        surface::sample(
            &mesh_input(&m),
            scale_for_radius(r),
            2,
            opts,
            &mut Progress::none(),
        )
    };
    assert_eq!(sample(&limited(n)).map(|s| s.len()), Ok(n));
    let r = sample(&limited(n - 1));
    assert!(
        matches!(&r, Err(Error::OutOfMemory(m)) if m.contains("max_samples")),
        "{r:?}"
    );
}

/// The cleaning of a noisy mesh (outlier vertices moved onto the surface, then every
/// vertex projected onto the MLS surface) keeps its samples near the clean surface. Before
/// (measured at 100k vertices): the smoothing's fit of a vertex left alone in its window
/// (a spike the outlier test's projection left 5–10 ε up) was the plane z = 0, which threw
/// it up to 142 ε away; and isolated spikes projected onto their own wide-cap fits stayed
/// more than 5 ε off (68 vertices of windows-general-noisy, 29 of relief-rigid-noisy), so
/// 1.8% and 0.51% of the samples lay more than 2 ε off the clean surface. Now 0.2% and
/// 0.003% (the worst, windows-general-noisy, 28 ε: two spikes whose nearest inlier is on a
/// window's frame). Bound: 0.3% beyond 2 ε, the outlier test's radius, far above the
/// noise's 4σ of 0.4% of the diagonal (~0.5 ε here).
#[test]
fn cleaning_noisy_meshes_keeps_samples_on_the_surface() {
    use gisd::scenes::{self, SceneOptions};
    for name in ["windows-general", "relief-rigid"] {
        let opts = SceneOptions {
            vertices: 100_000,
            seed: 0,
        };
        let clean = scenes::generate(name, &opts).unwrap();
        let noisy = scenes::generate(&format!("{name}-noisy"), &opts).unwrap();
        let input = SurfaceInput::from_mesh(noisy.positions, noisy.triangles).unwrap();
        let eps = noisy.scale;
        let s = sample_at(&input, eps, 0);
        // The clean scene's vertices are about 0.4 ε apart: a sample on the surface is
        // within that of one.
        let index = PointIndex::new(&clean.positions);
        let off = s
            .positions
            .iter()
            .filter(|p| index.nearest(p).unwrap().distance > 2.0 * eps)
            .count();
        let fraction = off as f64 / s.positions.len() as f64;
        assert!(
            fraction <= 0.003,
            "{name}-noisy: {off} of {} samples more than 2 ε off the clean surface",
            s.positions.len()
        );
    }
}
