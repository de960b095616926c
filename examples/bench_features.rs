//! Feature-graph benchmark: time and peak memory of the feature stage alone (extrinsic
//! crease lines and graph, then the intrinsic peak graph) over the size knob, by default
//! 100k, 200k, 500k, 1M and 2M vertices of relief-rigid plates at the scene's ε (0.004).
//!
//!     cargo run --release --example bench_features [-- [--scene NAME] [--tile VERTICES] [--scale EPS] SIZES…]
//!
//! **Input.** A mesh scene at a fixed ε gives a sample count set by its area, not by its
//! vertex count (the Poisson radius is 0.5 ε): relief-rigid stays near 90k samples from 20k
//! to 2M vertices, the `grid` plate near 600k (measured with `--tile 0 --scene grid`: 588k
//! samples at 20k vertices, 609k at 500k and 2M; its line points grow from 12k to 38k up to
//! 500k vertices, where the mesh starts to resolve the ridges, and then stay), so above
//! that the stage does the same work at every size. At the automatic ε (twice the vertex
//! spacing) the samples do grow, but at 1M and 2M vertices ε is so much smaller than the
//! ridges that their creases are no longer found (see the pipeline benchmark), and the
//! stage measures nothing. Denser sampling at a fixed ε (a smaller Poisson radius) puts more
//! samples into every ε-neighbourhood, so each sample's work would grow with the size by
//! design. What grows the stage honestly is a larger surface at the same resolution: each
//! size is `SIZES / VERTICES` copies (`--tile`, default 100 000) of the scene side by side,
//! 0.1 model units apart (25 ε: no sampling or feature neighbourhood reaches across).
//! Samples, line points, and graph vertices and edges then grow in proportion to the size,
//! and every copy finds its creases (the graph of n copies has n times the vertices and
//! edges of one, within 2%: the copies' Poisson samples differ). `--tile 0` benchmarks the
//! scene itself at each size (the scene size knob as is), `--scale` sets ε in model units.
//!
//! **Measured.** Each size runs in its own child process (this binary with `--child FILE
//! EPS`) that reads the mesh from a PLY file, samples it and estimates the curvature (not
//! timed), then runs `features::extrinsic` and `features::intrinsic` with the default
//! options. Around each of the two: wall time, process CPU time (user + system, all
//! threads; it does not count waiting for a core on a shared machine), and the stage's own
//! peak memory: the free heap is returned to the system, the peak resident set (`VmHWM`) is
//! reset to the current one (`echo 5 > /proc/self/clear_refs`), and the peak after the
//! stage minus the resident set before it is reported. `index MiB` is the same peak for
//! building a `PointIndex` over the samples alone (the stage builds one for its MLS
//! projections); `RSS before` is what the mesh, samples and curvature hold at the start. The
//! two `rel.` columns are the stage's CPU time per sample relative to the first size: 1.0
//! everywhere is linear growth.

#[path = "common/child.rs"]
mod child;
#[path = "common/resources.rs"]
mod resources;

use std::path::Path;
use std::time::Instant;

use nalgebra::{Point3, Vector3};

use gisd::curvature;
use gisd::features;
use gisd::io::read_mesh;
use gisd::progress::Progress;
use gisd::scenes::{self, SceneOptions};
use gisd::spatial::PointIndex;
use gisd::surface::{self, SurfaceInput};
use gisd::Params;

/// Default sizes (vertices).
const SIZES: [usize; 5] = [100_000, 200_000, 500_000, 1_000_000, 2_000_000];

/// Default vertices per copy of the scene.
const TILE_VERTICES: usize = 100_000;

/// Space between copies, model units: 25 ε at the scenes' ε, beyond every neighbourhood of
/// the sampling (topology edges ≤ 3 ε) and of the feature stage (gap closing ≤ 8 ε).
const GAP: f64 = 0.1;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if let Some((file, rest)) = child::child_args(&args) {
        child(file, rest[0].parse().expect("ε"));
        return;
    }
    let mut scene_name = "relief-rigid".to_string();
    let mut tile = TILE_VERTICES;
    let mut scale = None;
    let mut sizes = Vec::new();
    let mut it = args.iter();
    while let Some(a) = it.next() {
        let mut value = || it.next().expect("a value after the option");
        match a.as_str() {
            "--scene" => scene_name = value().clone(),
            "--tile" => tile = value().parse().expect("a vertex count"),
            "--scale" => scale = Some(value().parse::<f64>().expect("ε in model units")),
            n => sizes.push(n.parse::<usize>().expect("a vertex count")),
        }
    }
    if sizes.is_empty() {
        sizes = SIZES.to_vec();
    }
    let generate = |vertices| {
        scenes::generate(&scene_name, &SceneOptions { vertices, seed: 0 }).expect("scene")
    };
    let base = (tile > 0).then(|| generate(tile));
    let eps = scale.unwrap_or_else(|| base.as_ref().map_or(0.004, |s| s.scale));
    match &base {
        Some(s) => println!(
            "{scene_name}, copies of {} vertices, ε {eps}",
            s.positions.len()
        ),
        None => println!("{scene_name}, ε {eps}"),
    }
    println!(
        "| copies | vertices | samples | line points | graph vertices | edges | extrinsic ms \
         | extrinsic CPU ms | rel. | extrinsic MiB | index MiB | RSS before MiB | peaks \
         | intrinsic ms | intrinsic CPU ms | rel. | intrinsic MiB |"
    );
    println!("|{}", "---:|".repeat(17));
    let children = child::Children::new();
    let mut first_per_sample = None;
    for &n in &sizes {
        let (copies, vertices, v) = match &base {
            Some(s) => {
                let copies = ((n as f64 / s.positions.len() as f64).round() as usize).max(1);
                let (positions, triangles) = tiled(&s.positions, &s.triangles, copies);
                let v = children.run(&positions, &triangles, &[eps.to_string()]);
                (copies, positions.len(), v)
            }
            None => {
                let s = generate(n);
                let v = children.run(&s.positions, &s.triangles, &[eps.to_string()]);
                (1, s.positions.len(), v)
            }
        };
        // Child output: samples, line points, graph vertices, edges; extrinsic wall, CPU
        // (ms) and peak (MiB); the sample index's peak and the resident set before the
        // stage (MiB); peaks; intrinsic wall, CPU (ms) and peak (MiB).
        let per_sample = [v[5] / v[0], v[11] / v[0]];
        let first = *first_per_sample.get_or_insert(per_sample);
        let rel = [0, 1].map(|i| per_sample[i] / first[i]);
        let counts = v[..4].iter().map(|c| format!(" {c} |")).collect::<String>();
        println!(
            "| {copies} | {vertices} |{counts} {:.0} | {:.0} | {:.2} | {:.0} | {:.0} | {:.0} \
             | {} | {:.0} | {:.0} | {:.2} | {:.0} |",
            v[4], v[5], rel[0], v[6], v[7], v[8], v[9], v[10], v[11], rel[1], v[12]
        );
    }
}

/// `copies` copies of the mesh in rows (about as many rows as columns), [`GAP`] apart.
fn tiled(
    positions: &[Point3<f64>],
    triangles: &[[u32; 3]],
    copies: usize,
) -> (Vec<Point3<f64>>, Vec<[u32; 3]>) {
    let (lo, hi) = positions.iter().fold(
        (Point3::from([f64::MAX; 3]), Point3::from([f64::MIN; 3])),
        |(lo, hi), p| (lo.inf(p), hi.sup(p)),
    );
    let columns = (copies as f64).sqrt().ceil() as usize;
    let step = (hi - lo).add_scalar(GAP);
    let mut out_positions = Vec::with_capacity(positions.len() * copies);
    let mut out_triangles = Vec::with_capacity(triangles.len() * copies);
    for c in 0..copies {
        let shift = Vector3::new(
            (c % columns) as f64 * step.x,
            (c / columns) as f64 * step.y,
            0.0,
        );
        let first = out_positions.len() as u32;
        out_positions.extend(positions.iter().map(|p| p + shift));
        out_triangles.extend(triangles.iter().map(|t| t.map(|i| i + first)));
    }
    (out_positions, out_triangles)
}

/// Reads `file`, samples it and estimates the curvature at ε = `eps`, then runs and
/// measures the extrinsic and the intrinsic feature stage; prints the numbers `main` reads.
fn child(file: &Path, eps: f64) {
    let mesh = read_mesh(file).expect("read the mesh");
    let input = SurfaceInput::from_mesh(mesh.positions, mesh.triangles).expect("surface");
    let params = Params::default();
    let none = &mut Progress::none();
    let samples =
        surface::sample(&input, eps, params.seed, &params.sampling, none).expect("samples");
    let k = curvature::estimate(
        &samples.positions,
        &samples.normals,
        eps,
        &params.curvature,
        none,
    )
    .expect("curvature");
    let opts = &params.features;
    // The stage's largest per-sample structure, an index over all samples (for the MLS
    // projections), measured alone.
    let meter = Meter::start();
    let index = PointIndex::new(&samples.positions);
    let index_mib = meter.stop()[2];
    drop(index);
    let meter = Meter::start();
    let rss_before = meter.rss;
    let ext = features::extrinsic(&samples, &k, opts, none).expect("extrinsic features");
    let ext_cost = meter.stop();
    let ext_counts = [ext.line_points.len(), ext.vertices.len(), ext.edges.len()];
    drop(ext);
    let meter = Meter::start();
    let int = features::intrinsic(&samples, &k, opts, none).expect("intrinsic features");
    let int_cost = meter.stop();
    println!(
        "{} {} {} {} {} {index_mib:.1} {rss_before:.1} {} {}",
        samples.len(),
        ext_counts[0],
        ext_counts[1],
        ext_counts[2],
        fmt(ext_cost),
        int.vertices.len(),
        fmt(int_cost)
    );
}

/// `[wall ms, CPU ms, peak MiB]` as the child prints them.
fn fmt(cost: [f64; 3]) -> String {
    format!("{:.1} {:.1} {:.1}", cost[0], cost[1], cost[2])
}

/// Wall time, process CPU time and resident set at the start of a measured stage.
struct Meter {
    wall: Instant,
    cpu: f64,
    /// Resident set, MiB.
    rss: f64,
}

impl Meter {
    /// Resets the peak resident set and starts the clocks; panics when the peak cannot be
    /// reset (the stage's peak could not be told from the process's).
    fn start() -> Self {
        resources::reset_peak_rss().expect("reset VmHWM through /proc/self/clear_refs");
        let rss = resources::rss_mib();
        assert!(
            resources::peak_rss_mib() - rss < 1.0,
            "VmHWM was not reset by /proc/self/clear_refs"
        );
        Meter {
            wall: Instant::now(),
            cpu: resources::cpu_ms(),
            rss,
        }
    }

    /// `[wall ms, CPU ms, peak MiB above the resident set at the start]`.
    fn stop(&self) -> [f64; 3] {
        [
            self.wall.elapsed().as_secs_f64() * 1e3,
            resources::cpu_ms() - self.cpu,
            resources::peak_rss_mib() - self.rss,
        ]
    }
}
