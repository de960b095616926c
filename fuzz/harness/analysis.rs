//! A small end-to-end analysis: up to 48 vertices (mesh or point cloud) from the bytes, a
//! scale, seed and preset from the bytes too, run through every stage up to the last
//! implemented one with one worker thread, at most 2 000 samples and a capped dense stage
//! (2 ICP iterations of at most 50 conjugate-gradient steps on a 4 ε grid, no domain growth:
//! with 5, 200, 2 ε and one growth a 48-vertex input took 0.9 s in release and over 10 s in
//! the instrumented build), so that one run takes at most ~100 ms in release. Must succeed
//! or fail with an error; every value it returns must be finite, and every dense instance's
//! vertices ascending and in range.
//!
//! Shared by the fuzz target and `tests/fuzz_regressions.rs`, which replays every input of
//! `fuzz/seeds/` through it.

use std::sync::Arc;

use gisd::pipeline::LAST_IMPLEMENTED_STAGE;
use gisd::surface::SurfaceInput;
use gisd::{Analysis, Params, Preset};
use nalgebra::Point3;

/// One fuzz input: returns normally or panics (a finding).
pub fn run(data: &[u8]) {
    run_with(data, true);
}

/// [`run`] with the dense stage capped as above, or (`capped` false) with its default
/// iteration counts, grid and domain growth.
pub fn run_with(data: &[u8], capped: bool) {
    if data.len() < 10 {
        return;
    }
    let (head, rest) = data.split_at(10);
    let mesh = head[0] & 1 == 1;
    let preset = [Preset::Generalized, Preset::Isometric, Preset::Intrinsic][head[0] as usize % 3];
    // ε: 0 (automatic) or 2^k for k in −16..16 times the byte's mantissa.
    let scale = match head[1] {
        0 => 0.0,
        b => f64::from(b) / 64.0 * 2f64.powi(i32::from(head[2] % 32) - 16),
    };
    let seed = u64::from_le_bytes(head[2..10].try_into().unwrap());
    // Coordinates: small integers (i8 / 16) make coincident, collinear and coplanar
    // configurations likely.
    let n = (rest.len() / 3).min(48);
    let positions: Vec<Point3<f64>> = rest[..3 * n]
        .chunks_exact(3)
        .map(|c| Point3::new(c[0] as i8 as f64, c[1] as i8 as f64, c[2] as i8 as f64) / 16.0)
        .collect();
    let triangles: Vec<[u32; 3]> = rest[3 * n..]
        .chunks_exact(3)
        .map(|c| [c[0], c[1], c[2]].map(|v| u32::from(v) % n.max(1) as u32))
        .collect();
    let input = if mesh {
        SurfaceInput::from_mesh(positions, triangles)
    } else {
        SurfaceInput::from_points(positions, None)
    };
    let Ok(input) = input else {
        return;
    };
    let mut params = Params::preset(preset);
    params.scale = scale;
    params.seed = seed;
    params.threads = 1;
    params.sampling.max_samples = 2_000;
    if capped {
        params.deform.icp_iterations = 2;
        params.deform.cg_max_iterations = 50;
        params.deform.grid_spacing = 4.0;
        params.deform.max_domain_growths = 0;
    }
    let Ok(mut analysis) = Analysis::new(Arc::new(input), params) else {
        return;
    };
    if analysis.run(LAST_IMPLEMENTED_STAGE, None).is_err() {
        return;
    }
    let samples = analysis.samples().unwrap();
    assert!(samples
        .positions
        .iter()
        .all(|p| p.iter().all(|c| c.is_finite())));
    let curvature = analysis.curvature().unwrap();
    assert!(curvature
        .samples
        .iter()
        .chain(&curvature.vertices)
        .all(|c| [c.k1, c.k2, c.crease, c.gaussian]
            .iter()
            .all(|v| v.is_finite())));
    let graph = analysis.features().unwrap();
    assert!(graph
        .edges
        .iter()
        .all(|e| e.length.is_finite() && e.curvature.is_finite()));
    let vertices = analysis.input().vertex_count();
    let finite = |p: &Point3<f64>| p.iter().all(|c| c.is_finite());
    for symmetry in analysis.symmetries().unwrap() {
        assert!(symmetry.score.is_finite() && symmetry.score > 0.0);
        assert_eq!(symmetry.vertices.len(), symmetry.dense.instances.len());
        for (instance, indices) in symmetry.dense.instances.iter().zip(&symmetry.vertices) {
            assert!(instance.residual.is_finite() && instance.residual >= 0.0);
            assert!(indices.windows(2).all(|w| w[0] < w[1]));
            assert!(indices.iter().all(|&v| (v as usize) < vertices));
            assert!(samples
                .positions
                .iter()
                .all(|p| finite(&instance.deformation.evaluate(p))));
        }
    }
}
