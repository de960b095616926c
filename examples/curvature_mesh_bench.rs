//! gisd's curvature stage on meshes, without CGAL: for each mesh file, the stage's process
//! CPU time and wall time on one and on two threads, with area-weighted Poisson samples
//! (the default) and with the vertices as the first candidates (`mesh_vertex_samples`), at
//! the CGAL comparison's ε = r24/2 (r24 the mean distance to the 24th nearest vertex).
//!
//! ```text
//! cargo run --release --example curvature_mesh_bench -- [--repeats N] MESH...
//! ```
//!
//! Each configuration is sampled once and its curvature stage (`estimate_with_queries` on
//! the samples, the caller's vertices as queries, as the pipeline calls it) timed best of N
//! (default 15): the best wall time filters out most interference from other jobs, and the
//! 2-thread ratio needs a machine where nothing else runs.

use std::sync::Arc;
use std::time::Instant;

use gisd::curvature::estimate_with_queries;
use gisd::io::read_mesh;
use gisd::progress::{Progress, Stage};
use gisd::spatial::PointIndex;
use gisd::surface::{self, SurfaceInput};
use gisd::Params;

/// CPU time (user + system) of the whole process so far, in ms.
fn cpu_ms() -> f64 {
    // SAFETY: `rusage` is plain integers, for which all-zero bytes are a valid value.
    let mut u: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: getrusage only writes the struct it is given.
    unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut u) };
    let ms = |t: libc::timeval| t.tv_sec as f64 * 1e3 + t.tv_usec as f64 * 1e-3;
    ms(u.ru_utime) + ms(u.ru_stime)
}

/// The mean distance from a vertex to its 24th nearest other vertex.
fn r24(input: &SurfaceInput) -> f64 {
    let index = PointIndex::new(&input.positions);
    let sum: f64 = input
        .positions
        .iter()
        .map(|p| index.nearest_k(p, 25)[24].distance)
        .sum();
    sum / input.positions.len() as f64
}

fn main() {
    let mut args = std::env::args().skip(1);
    let mut repeats = 15;
    let mut paths = Vec::new();
    while let Some(a) = args.next() {
        match a.as_str() {
            "--repeats" => repeats = args.next().expect("N").parse().expect("a count"),
            _ => paths.push(a),
        }
    }
    println!(
        "{:<24} {:>8} {:>7} {:>8} {:>8} {:>9} {:>9} {:>9} {:>8}",
        "mesh",
        "vertices",
        "vertex",
        "samples",
        "on samp",
        "1t cpu ms",
        "1t wall",
        "2t wall",
        "1t / 2t"
    );
    for path in &paths {
        let mesh = read_mesh(path).unwrap_or_else(|e| panic!("{path}: {e}"));
        let input = mesh
            .into_surface()
            .unwrap_or_else(|e| panic!("{path}: {e}"));
        let scale = r24(&input) / 2.0;
        for vertex_samples in [false, true] {
            let mut params = Params::default();
            params.sampling.mesh_vertex_samples = vertex_samples;
            let s = surface::sample(&input, scale, 0, &params.sampling, &mut Progress::none())
                .expect("sampling");
            let on_samples = input
                .positions
                .iter()
                .enumerate()
                .filter(|&(v, p)| s.positions[s.vertex_to_sample[v] as usize] == *p)
                .count();
            let mut best = [(f64::INFINITY, f64::INFINITY); 2];
            for (threads, best) in [1, 2].into_iter().zip(&mut best) {
                let pool = Arc::new(
                    rayon::ThreadPoolBuilder::new()
                        .num_threads(threads)
                        .build()
                        .expect("a thread pool"),
                );
                for _ in 0..repeats {
                    let (cpu, wall) = (cpu_ms(), Instant::now());
                    let mut progress = Progress::new(None, Stage::Curvature, Some(pool.clone()));
                    let result = estimate_with_queries(
                        &s.positions,
                        &s.normals,
                        &input.positions,
                        Some(&s.vertex_to_sample),
                        scale,
                        &params.curvature,
                        &mut progress,
                    )
                    .expect("curvature");
                    std::hint::black_box(result);
                    best.0 = best.0.min(cpu_ms() - cpu);
                    best.1 = best.1.min(wall.elapsed().as_secs_f64() * 1e3);
                }
            }
            let name = std::path::Path::new(path)
                .file_name()
                .map_or(path.clone(), |f| f.to_string_lossy().into_owned());
            println!(
                "{:<24} {:>8} {:>7} {:>8} {:>8} {:>9.1} {:>9.1} {:>9.1} {:>8.2}",
                name,
                input.vertex_count(),
                if vertex_samples { "yes" } else { "no" },
                s.len(),
                on_samples,
                best[0].0,
                best[0].1,
                best[1].1,
                best[0].1 / best[1].1
            );
        }
    }
}
