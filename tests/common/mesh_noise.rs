//! Gaussian noise along a mesh's vertex normals (shared by `tests/features.rs` and
//! `examples/mesh_features.rs`).

use gisd::surface::SurfaceInput;
use nalgebra::{Point3, Vector3};
use rand::{RngExt, SeedableRng};

/// `input` (a mesh) with every vertex moved along its area-weighted normal by Gaussian
/// noise of `fraction` × the bounding-box diagonal, seeded by `seed`.
pub fn with_normal_noise(input: &SurfaceInput, fraction: f64, seed: u64) -> SurfaceInput {
    let positions = &input.positions;
    let mut normals = vec![Vector3::zeros(); positions.len()];
    for t in &input.triangles {
        let [a, b, c] = t.map(|v| positions[v as usize]);
        let n = (b - a).cross(&(c - a));
        for &v in t {
            normals[v as usize] += n;
        }
    }
    let sigma = fraction * input.diagonal();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let noisy: Vec<Point3<f64>> = positions
        .iter()
        .zip(&normals)
        .map(|(p, n)| {
            // Box–Muller.
            let (u, v): (f64, f64) = (rng.random(), rng.random());
            let g = (-2.0 * (1.0 - u).ln()).sqrt() * (std::f64::consts::TAU * v).cos();
            p + n.normalize() * (g * sigma)
        })
        .collect();
    SurfaceInput::from_mesh(noisy, input.triangles.clone()).expect("same triangles")
}
