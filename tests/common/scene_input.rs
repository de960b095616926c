//! Scenes as the integration tests feed them to the library.

use gisd::scenes::{self, Scene, SceneOptions};

/// Scene `name` at 100 000 vertices generated with seed `seed` (its noise and spikes):
/// fine enough to resolve the creases at the scene's ε (see `Scene::scale`).
pub fn scene_100k(name: &str, seed: u64) -> Scene {
    scenes::generate(
        name,
        &SceneOptions {
            vertices: 100_000,
            seed,
        },
    )
    .unwrap()
}

/// The scene's vertex coordinates (x, y, z per vertex) and triangle indices, flat, as the
/// C API takes them.
#[allow(dead_code)]
pub fn flat_mesh(scene: &Scene) -> (Vec<f64>, Vec<u32>) {
    let xyz = scene
        .positions
        .iter()
        .flat_map(|p| [p.x, p.y, p.z])
        .collect();
    (xyz, scene.triangles.iter().flatten().copied().collect())
}
