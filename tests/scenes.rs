//! Scene generator: validity of every scene, determinism, mesh topology, landmark
//! correspondence, isometry of the bent relief, noise statistics, size knob.

use std::cmp::Reverse;
use std::collections::{BinaryHeap, HashMap};

use gisd::scenes::{
    generate, GroundTruth, Scene, SceneOptions, MAX_VERTICES, MIN_VERTICES, SCENE_NAMES,
};
use gisd::Error;

fn opts(vertices: usize, seed: u64) -> SceneOptions {
    SceneOptions { vertices, seed }
}

fn scene(name: &str) -> Scene {
    generate(name, &opts(30_000, 7)).unwrap()
}

#[test]
fn bad_arguments_are_rejected_with_the_valid_names() {
    match generate("relief", &SceneOptions::default()) {
        Err(Error::InvalidArgument(msg)) => {
            assert!(
                msg.contains("relief-bent") && msg.contains("grid-noisy-points"),
                "{msg}"
            )
        }
        other => panic!("expected InvalidArgument, got {other:?}"),
    }
    for v in [0, MIN_VERTICES - 1, MAX_VERTICES + 1] {
        assert!(matches!(
            generate("grid", &opts(v, 0)),
            Err(Error::InvalidArgument(_))
        ));
    }
}

#[test]
fn every_scene_is_consistent() {
    for &name in SCENE_NAMES {
        let s = generate(name, &opts(MIN_VERTICES, 3)).unwrap();
        let n = s.positions.len();
        assert_eq!(s.name, name);
        assert_eq!(s.normals.len(), n);
        assert_eq!(s.motif_uv.len(), n);
        assert_eq!(s.is_point_cloud(), name.ends_with("-points"), "{name}");
        assert!(s
            .positions
            .iter()
            .all(|p| p.coords.iter().all(|c| c.is_finite())));
        // Unit normals to rounding.
        assert!(
            s.normals.iter().all(|m| (m.norm() - 1.0).abs() < 1e-9),
            "{name}"
        );

        let gt = &s.ground_truth;
        let expected_groups = if name.starts_with("windows") { 2 } else { 1 };
        assert_eq!(gt.groups.len(), expected_groups, "{name}");
        // Instances of a group, and distractors, are non-empty, ascending, in range and
        // pairwise disjoint (within a group and against the distractors).
        for group in &gt.groups {
            let mut owner = vec![usize::MAX; n];
            let regions = group.instances.iter().chain(&gt.distractors);
            for (k, region) in regions.enumerate() {
                assert!(
                    region.len() > 20,
                    "{name}: region {k} has {} vertices",
                    region.len()
                );
                assert!(
                    region.windows(2).all(|w| w[0] < w[1]),
                    "{name}: not ascending"
                );
                for &v in region {
                    assert_eq!(owner[v as usize], usize::MAX, "{name}: vertex {v} twice");
                    owner[v as usize] = k;
                }
            }
        }
        // Footprints lie inside the plate: no region touches the mesh border.
        if !s.is_point_cloud() {
            let border: Vec<u32> = edge_uses(&s.triangles)
                .iter()
                .filter(|(_, &(a, b))| a + b == 1)
                .flat_map(|(&(a, b), _)| [a, b])
                .collect();
            let regions: Vec<&Vec<u32>> = gt.groups[0]
                .instances
                .iter()
                .chain(&gt.distractors)
                .collect();
            for v in border {
                assert!(
                    regions.iter().all(|r| r.binary_search(&v).is_err()),
                    "{name}: border vertex {v} in a footprint"
                );
            }
        }
        // Landmarks: same count in every instance, each inside its instance.
        assert_eq!(s.landmarks.len(), gt.groups.len());
        for (marks, group) in s.landmarks.iter().zip(&gt.groups) {
            assert_eq!(marks.len(), group.instances.len());
            assert!(marks[0].len() >= 5, "{name}: {} landmarks", marks[0].len());
            for (m, inst) in marks.iter().zip(&group.instances) {
                assert_eq!(m.len(), marks[0].len());
                assert!(m.iter().all(|v| inst.binary_search(v).is_ok()), "{name}");
            }
        }
        // motif_uv is set exactly on the first group's instances.
        let first = &gt.groups[0];
        let covered: usize = first.instances.iter().map(Vec::len).sum();
        assert_eq!(s.motif_uv.iter().filter(|m| m.is_some()).count(), covered);
        for (k, inst) in first.instances.iter().enumerate() {
            assert!(inst
                .iter()
                .all(|&v| s.motif_uv[v as usize].is_some_and(|m| m.instance as usize == k)));
        }
    }
}

#[test]
fn scenes_are_deterministic_for_a_seed() {
    for name in ["relief-general-noisy-points", "windows-general-noisy"] {
        let a = generate(name, &opts(MIN_VERTICES, 11)).unwrap();
        let b = generate(name, &opts(MIN_VERTICES, 11)).unwrap();
        let c = generate(name, &opts(MIN_VERTICES, 12)).unwrap();
        assert_eq!(a.positions, b.positions);
        assert_eq!(a.normals, b.normals);
        assert_eq!(a.ground_truth, b.ground_truth);
        assert_eq!(a.landmarks, b.landmarks);
        assert_ne!(a.positions, c.positions, "the seed must drive the noise");
    }
}

#[test]
fn requested_vertex_count_is_met_within_5_percent() {
    for (name, v) in [
        ("relief-rigid", MIN_VERTICES),
        ("windows-folded", 55_555),
        ("grid-noisy-points", 123_457),
        ("relief-bent-points", 250_000),
    ] {
        let n = generate(name, &opts(v, 0)).unwrap().positions.len();
        let err = (n as f64 / v as f64 - 1.0).abs();
        assert!(err <= 0.05, "{name}: asked {v}, got {n}");
    }
}

#[test]
fn ground_truth_json_has_the_issue_format_and_round_trips() {
    let gt = scene("windows-folded").ground_truth;
    let json: serde_json::Value = serde_json::from_str(&gt.to_json()).unwrap();
    let keys: Vec<&String> = json.as_object().unwrap().keys().collect();
    assert_eq!(keys, ["distractors", "groups"]);
    let group = &json["groups"][1];
    assert_eq!(group["name"], "window halves");
    assert_eq!(group["kind"], "isometric");
    assert_eq!(group["instances"].as_array().unwrap().len(), 8);
    assert_eq!(GroundTruth::from_json(&gt.to_json()).unwrap(), gt);
    assert!(matches!(
        GroundTruth::from_json("{\"groups\": 3}"),
        Err(Error::InvalidArgument(_))
    ));
}

/// Undirected edges of a triangle list with the number of triangles using each.
fn edge_uses(triangles: &[[u32; 3]]) -> HashMap<(u32, u32), (usize, usize)> {
    // (uses as a→b with a < b, uses as b→a)
    let mut edges: HashMap<(u32, u32), (usize, usize)> = HashMap::new();
    for t in triangles {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            let e = edges.entry((a.min(b), a.max(b))).or_default();
            if a < b {
                e.0 += 1;
            } else {
                e.1 += 1;
            }
        }
    }
    edges
}

#[test]
fn meshes_are_oriented_discs_without_degenerate_triangles() {
    // Clean meshes only: the outlier spikes of noisy meshes may legitimately fold triangles
    // (their connectivity is the same grid).
    for name in [
        "relief-rigid",
        "relief-bent",
        "relief-general",
        "windows-folded",
        "windows-general",
        "grid",
    ] {
        let s = scene(name);
        let (v, f) = (s.positions.len(), s.triangles.len());
        let edges = edge_uses(&s.triangles);
        // Consistently oriented manifold: each directed edge at most once.
        assert!(edges.values().all(|&(a, b)| a <= 1 && b <= 1), "{name}");
        let boundary = edges.values().filter(|&&(a, b)| a + b == 1).count();
        // A disc: Euler characteristic V − E + F = 1, and the boundary is a union of
        // loops (as many boundary edges as boundary vertices).
        assert_eq!(v as i64 - edges.len() as i64 + f as i64, 1, "{name}");
        let mut on_boundary = vec![false; v];
        for (&(a, b), &(x, y)) in &edges {
            if x + y == 1 {
                on_boundary[a as usize] = true;
                on_boundary[b as usize] = true;
            }
        }
        assert_eq!(
            on_boundary.iter().filter(|&&b| b).count(),
            boundary,
            "{name}"
        );
        // Non-degenerate and outward: every face normal agrees with its vertex normals, and
        // no triangle is smaller than a tenth of a flat grid cell half (the warps shrink
        // area by at most ~0.7×, noise hardly at all).
        let min_area = 0.1 * 0.5 * s.spacing * s.spacing;
        for t in &s.triangles {
            let [a, b, c] = t.map(|i| s.positions[i as usize]);
            let n = (b - a).cross(&(c - a));
            assert!(
                0.5 * n.norm() > min_area,
                "{name}: degenerate triangle {t:?}"
            );
            let vn = t
                .iter()
                .map(|&i| s.normals[i as usize])
                .sum::<nalgebra::Vector3<f64>>();
            assert!(n.dot(&vn) > 0.0, "{name}: triangle {t:?} faces inward");
        }
    }
    // The flat plate's normals point up (+z) away from the relief.
    let flat = scene("relief-rigid");
    let up = flat.normals.iter().filter(|n| n.z > 0.99).count();
    assert!(up as f64 > 0.8 * flat.normals.len() as f64);
}

/// Mesh edges as adjacency lists.
fn adjacency(s: &Scene) -> Vec<Vec<u32>> {
    let mut adj: Vec<Vec<u32>> = vec![Vec::new(); s.positions.len()];
    for &(a, b) in edge_uses(&s.triangles).keys() {
        adj[a as usize].push(b);
        adj[b as usize].push(a);
    }
    adj
}

/// Mesh-edge Dijkstra distances from `source` to all vertices.
fn dijkstra(s: &Scene, adj: &[Vec<u32>], source: u32) -> Vec<f64> {
    let mut dist = vec![f64::INFINITY; s.positions.len()];
    let mut heap = BinaryHeap::new();
    dist[source as usize] = 0.0;
    heap.push(Reverse((0u64, source)));
    while let Some(Reverse((d_bits, v))) = heap.pop() {
        let d = f64::from_bits(d_bits);
        if d > dist[v as usize] {
            continue;
        }
        for &w in &adj[v as usize] {
            let nd = d + (s.positions[w as usize] - s.positions[v as usize]).norm();
            if nd < dist[w as usize] {
                dist[w as usize] = nd;
                // Non-negative f64 bit patterns order like the values.
                heap.push(Reverse((nd.to_bits(), w)));
            }
        }
    }
    dist
}

/// Geodesic distance between every pair of landmarks of every leaf instance.
fn landmark_geodesics(s: &Scene) -> Vec<f64> {
    let adj = adjacency(s);
    let mut out = Vec::new();
    for marks in &s.landmarks[0] {
        for (k, &a) in marks.iter().enumerate() {
            let d = dijkstra(s, &adj, a);
            out.extend(marks[k + 1..].iter().map(|&b| d[b as usize]));
        }
    }
    out
}

#[test]
fn bent_relief_preserves_landmark_geodesics_and_general_relief_does_not() {
    let rigid = landmark_geodesics(&scene("relief-rigid"));
    let bent = landmark_geodesics(&scene("relief-bent"));
    let general = landmark_geodesics(&scene("relief-general"));
    assert_eq!(rigid.len(), bent.len());
    let rel = |a: &[f64]| -> Vec<f64> {
        rigid
            .iter()
            .zip(a)
            .map(|(r, x)| (x - r).abs() / r)
            .collect()
    };
    let bent_err = rel(&bent);
    let worst = bent_err.iter().cloned().fold(0.0, f64::max);
    // The mid-surface bend is exactly isometric; only the ridge tops (height 0.01) stretch,
    // by at most height × peak curvature (0.9) = 0.9%.
    assert!(worst < 0.01, "bent: worst relative geodesic change {worst}");
    let mut general_err = rel(&general);
    general_err.sort_by(f64::total_cmp);
    let median = general_err[general_err.len() / 2];
    // Scales of 0.78–1.25 with shear change typical distances by ≥ 10%.
    assert!(
        median > 0.05,
        "general: median relative change only {median}"
    );
}

#[test]
fn landmarks_correspond_across_instances_including_the_mirrored_one() {
    let s = scene("relief-rigid");
    let p = |v: u32| s.positions[v as usize];
    let marks = &s.landmarks[0];
    // Landmark k is the vertex nearest to one motif point: within h/√2 in the plane, so
    // pairwise distances agree between rigid instances within 2h (plus ridge slope).
    let tol = 2.5 * s.spacing;
    for inst in &marks[1..] {
        for k in 0..inst.len() {
            for l in k + 1..inst.len() {
                let d0 = (p(marks[0][k]) - p(marks[0][l])).norm();
                let d = (p(inst[k]) - p(inst[l])).norm();
                assert!((d - d0).abs() < tol, "landmarks {k},{l}: {d} vs {d0}");
            }
        }
    }
    // Orientation of the landmark triangle (tip, base, first vein end) seen from +z:
    // instance 1 is mirrored, so its orientation is reversed.
    let orient = |m: &Vec<u32>| {
        let (a, b, c) = (p(m[0]), p(m[1]), p(m[5]));
        ((b - a).cross(&(c - a))).z.signum()
    };
    assert_eq!(orient(&marks[0]), orient(&marks[2]));
    assert_eq!(orient(&marks[0]), -orient(&marks[1]));
}

#[test]
fn window_halves_split_each_window_into_mirror_images() {
    let s = scene("windows-folded");
    let [windows, halves] = [&s.ground_truth.groups[0], &s.ground_truth.groups[1]];
    for (k, w) in windows.instances.iter().enumerate() {
        let (l, r) = (&halves.instances[2 * k], &halves.instances[2 * k + 1]);
        let mut both: Vec<u32> = l.iter().chain(r).copied().collect();
        both.sort_unstable();
        assert_eq!(&both, w, "halves of window {k} do not tile it");
        // The halves are mirror images: sizes agree up to one grid column (the window's
        // axis falls between columns), i.e. the footprint's height 0.46 / h vertices.
        let column = 0.46 / s.spacing;
        let diff = (l.len() as f64 - r.len() as f64).abs();
        assert!(
            diff <= 1.1 * column,
            "window {k}: halves {} vs {}",
            l.len(),
            r.len()
        );
    }
    // Left-half landmark k and right-half landmark k are mirror points: equal height above
    // the sill, opposite sides of the mullion (the first three windows are flat).
    let marks = &s.landmarks[1];
    let p = |v: u32| s.positions[v as usize];
    for (&left, &right) in marks[0].iter().zip(&marks[1]) {
        let (l, r) = (p(left), p(right));
        assert!((l.y - r.y).abs() < 1.5 * s.spacing);
        let mullion = p(s.landmarks[0][0][5]).x; // window 0's sill-mullion junction
        assert!((l.x - mullion) * (r.x - mullion) < 0.0);
        assert!(((l.x - mullion) + (r.x - mullion)).abs() < 2.0 * s.spacing);
    }
}

#[test]
fn noise_has_the_documented_statistics() {
    let clean = scene("relief-rigid");
    let noisy = scene("relief-rigid-noisy");
    let diag = 1.0f64.hypot(0.6); // bbox diagonal of the flat plate (ridges add < 0.1%)
    let sigma = 0.001 * diag;
    let d: Vec<f64> = clean
        .positions
        .iter()
        .zip(&clean.normals)
        .zip(&noisy.positions)
        .map(|((c, n), x)| (x - c).dot(n))
        .collect();
    let outliers = d.iter().filter(|x| x.abs() > 8.0 * sigma).count();
    let inliers: Vec<f64> = d
        .iter()
        .copied()
        .filter(|x| x.abs() <= 8.0 * sigma)
        .collect();
    let rms = (inliers.iter().map(|x| x * x).sum::<f64>() / inliers.len() as f64).sqrt();
    // 30k samples: the RMS estimate is within ~1% of σ; 3% allows the ridge-height effect
    // on the bbox diagonal.
    assert!((rms / sigma - 1.0).abs() < 0.03, "rms {rms} vs σ {sigma}");
    // 1% outliers of 30k: ±0.25% is > 4 binomial standard deviations.
    let frac = outliers as f64 / d.len() as f64;
    assert!((frac - 0.01).abs() < 0.0025, "outlier fraction {frac}");

    // Point clouds: 1% extra outliers after the surface points, in no instance.
    let pts = scene("relief-rigid-noisy-points");
    let surface = clean.positions.len();
    assert_eq!(
        pts.positions.len(),
        surface + (0.01 * surface as f64).round() as usize
    );
    let max_gt = pts.ground_truth.groups[0]
        .instances
        .iter()
        .flatten()
        .max()
        .unwrap();
    assert!((*max_gt as usize) < surface);
}

#[test]
fn point_cloud_ground_truth_matches_the_mesh() {
    // The jitter moves nodes by ≤ 0.2 h: footprint sizes change only along their borders.
    let mesh = scene("relief-bent");
    let pts = scene("relief-bent-points");
    for (a, b) in mesh.ground_truth.groups[0]
        .instances
        .iter()
        .zip(&pts.ground_truth.groups[0].instances)
    {
        let ratio = a.len() as f64 / b.len() as f64;
        assert!((ratio - 1.0).abs() < 0.02, "{} vs {}", a.len(), b.len());
    }
    // On the flat plate the jitter is the in-plane displacement: ≤ 0.2·√2 h.
    let (flat, flat_pts) = (scene("relief-rigid"), scene("relief-rigid-points"));
    let moved = flat
        .positions
        .iter()
        .zip(&flat_pts.positions)
        .map(|(a, b)| (a - b).xy().norm())
        .fold(0.0, f64::max);
    assert!(moved < 0.3 * flat.spacing, "jitter {moved}");
}

#[test]
fn motif_coordinates_give_dense_correspondence() {
    let s = scene("relief-rigid");
    let uv = |v: u32| s.motif_uv[v as usize].unwrap().uv;
    let instances = &s.ground_truth.groups[0].instances;
    let h = s.spacing;
    for inst in &instances[1..] {
        for &v in inst.iter().step_by(17) {
            let m = uv(v);
            let (u, d) = instances[0]
                .iter()
                .map(|&u| (u, (uv(u)[0] - m[0]).hypot(uv(u)[1] - m[1])))
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .unwrap();
            // Rigid instances: motif coordinates are an isometric image of the grid, so the
            // nearest one is within half a cell diagonal (footprint borders aside: 1 h).
            assert!(d <= 1.0 * h, "vertex {v}: nearest motif point {d} away");
            // The same material point has the same relief height, up to the steepest ridge
            // slope (≈ 1.43) times that offset.
            let dz = (s.positions[v as usize].z - s.positions[u as usize].z).abs();
            assert!(dz <= 1.5 * d + 1e-12, "vertex {v}: heights differ by {dz}");
        }
    }
}

/// Euclidean distances between all landmark pairs of instance `i` of group `g`.
fn landmark_distances(s: &Scene, g: usize, i: usize) -> Vec<f64> {
    let marks = &s.landmarks[g][i];
    let p = |v: u32| s.positions[v as usize];
    let mut out = Vec::new();
    for (k, &a) in marks.iter().enumerate() {
        out.extend(marks[k + 1..].iter().map(|&b| (p(a) - p(b)).norm()));
    }
    out
}

#[test]
fn flat_windows_are_congruent_and_general_windows_are_not() {
    let folded = scene("windows-folded");
    let tol = 2.5 * folded.spacing; // nearest-vertex landmarks, as for the leaves
    let w0 = landmark_distances(&folded, 0, 0);
    for i in 1..3 {
        for (a, b) in w0.iter().zip(landmark_distances(&folded, 0, i)) {
            assert!((a - b).abs() < tol, "flat window {i}: {b} vs {a}");
        }
    }
    let general = scene("windows-general");
    let (first, last) = (
        landmark_distances(&general, 0, 0),
        landmark_distances(&general, 0, 3),
    );
    let mut rel: Vec<f64> = first
        .iter()
        .zip(&last)
        .map(|(a, b)| (a - b).abs() / a)
        .collect();
    rel.sort_by(f64::total_cmp);
    // The stretch along x grows from 0.94 to 1.22 and the vertical scale falls from 1.08 to
    // 0.87 between the first and the last window.
    assert!(
        rel[rel.len() / 2] > 0.1,
        "median change {}",
        rel[rel.len() / 2]
    );
}
