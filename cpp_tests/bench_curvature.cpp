// Curvature benchmark: CGAL's degree-2 jet fitting (k = 24, one thread, its own k-d tree
// and k-NN search included) against gisd's curvature stage (gisd_analysis_stage_time, ε =
// r24/2 as in curvature_cgal_tests) on 1 thread and on all threads, on the same inputs in
// one run. Prints one table row per input; mean errors only for the analytic shapes. Meshes
// are sampled with gisd_params.mesh_vertex_samples = 1 (the vertices are the first
// Poisson-disk candidates, so a vertex that becomes a sample shares its fit) and
// clean_meshes = 0 (the raw vertices, as CGAL sees them: by default a mesh that measures
// noisy, as the armadillo does at this ε, is smoothed before sampling, and its vertices then
// all get fits of their own).
// Inputs under 100k vertices are timed best of 3 (both estimators), larger ones once.
//
//   gisd_bench_curvature CGAL_DATA_DIR [FILTER]   (see scripts/bench-curvature.sh)
//
// With FILTER only the inputs whose name contains it run (e.g. "cloud", "elephant").
#include "curvature_support.hpp"

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <numeric>
#include <optional>
#include <random>

using namespace gisd_test;

namespace {

constexpr unsigned kCgalNeighbours = 24;

// One input: a mesh (gisd through gisd_surface_from_mesh) or a point cloud with normals.
struct Input {
  std::string name;
  MeshArrays arrays;
  std::vector<std::array<double, 3>> normals;
  bool cloud = false;
  std::optional<AnalyticShape> shape;
};

Input from_shape(AnalyticShape shape) {
  Input in;
  in.name = shape.name + " mesh";
  in.arrays = to_arrays(shape.mesh);
  in.normals = vertex_normals(shape.mesh);
  in.shape = std::move(shape);
  return in;
}

// The unit sphere's vertices as a point cloud in random order, with exact normals.
Input sphere_cloud(int n) {
  AnalyticShape shape = cube_sphere(n);
  const MeshArrays arrays = to_arrays(shape.mesh);
  std::vector<std::size_t> order(arrays.vertex_count());
  std::iota(order.begin(), order.end(), 0);
  std::shuffle(order.begin(), order.end(), std::mt19937_64(1));
  Input in;
  in.name = "sphere cloud, random order";
  in.cloud = true;
  AnalyticShape shuffled;
  shuffled.name = shape.name;
  for (const std::size_t i : order) {
    const double *p = &arrays.xyz[3 * i];
    in.arrays.xyz.insert(in.arrays.xyz.end(), {p[0], p[1], p[2]});
    in.normals.push_back({p[0], p[1], p[2]});
    shuffled.exact.push_back(shape.exact[i]);
    shuffled.scored.push_back(shape.scored[i]);
  }
  in.shape = std::move(shuffled);
  return in;
}

Input from_file(const std::string &dir, const std::string &name) {
  const Mesh mesh = read_mesh(dir + "/meshes/" + name + ".off");
  Input in;
  in.name = name;
  in.arrays = to_arrays(mesh);
  in.normals = vertex_normals(mesh);
  return in;
}

GisdResult run_gisd(const Input &in, double scale, std::uint32_t threads) {
  return in.cloud ? gisd_cloud_curvature(in.arrays.xyz, in.normals, scale, threads)
                  : gisd_mesh_curvature(in.arrays, scale, threads, /*vertex_samples=*/true,
                                        /*raw=*/true);
}

bool same_values(const GisdResult &a, const GisdResult &b) {
  return std::equal(a.values.begin(), a.values.end(), b.values.begin(), b.values.end(),
                    [](const Principal &x, const Principal &y) {
                      return x.k_max == y.k_max && x.k_min == y.k_min && x.dir_max == y.dir_max;
                    });
}

// Inputs below this many vertices are timed best of kRepeats runs (each estimator alike),
// which filters out most of the noise of a shared machine; larger ones run once.
constexpr std::size_t kRepeatBelow = 100000;
constexpr int kRepeats = 3;

// Only inputs whose name contains this run (all when empty).
std::string g_filter;

void run(const Input &in) {
  if (in.name.find(g_filter) == std::string::npos) return;
  const int repeats = in.arrays.vertex_count() < kRepeatBelow ? kRepeats : 1;
  CgalResult cgal = cgal_jet_fitting(in.arrays.xyz, in.normals, kCgalNeighbours);
  const double scale = cgal.mean_radius / 2.0;
  GisdResult one = run_gisd(in, scale, 1);
  GisdResult all = run_gisd(in, scale, 0);
  for (int r = 1; r < repeats; ++r) {
    cgal.milliseconds = std::min(
        cgal.milliseconds,
        cgal_jet_fitting(in.arrays.xyz, in.normals, kCgalNeighbours).milliseconds);
    one.milliseconds = std::min(one.milliseconds, run_gisd(in, scale, 1).milliseconds);
    all.milliseconds = std::min(all.milliseconds, run_gisd(in, scale, 0).milliseconds);
  }
  const double n = static_cast<double>(in.arrays.vertex_count());
  std::printf("%-28s %8zu %9.0f %9.1f %9.1f %7.2f %7.2f %7.2f %6.2f %6.2f %5s", in.name.c_str(),
              in.arrays.vertex_count(), cgal.milliseconds, one.milliseconds, all.milliseconds,
              cgal.milliseconds / one.milliseconds, cgal.milliseconds / all.milliseconds,
              one.milliseconds / all.milliseconds, 1e3 * cgal.milliseconds / n,
              1e3 * one.milliseconds / n, same_values(one, all) ? "yes" : "NO");
  if (in.shape) {
    const MeanError c = mean_error(*in.shape, cgal.values);
    const MeanError g = mean_error(*in.shape, one.values);
    std::printf("  %8.2e %8.2e | %8.2e %8.2e", c.k_max, c.k_min, g.k_max, g.k_min);
  }
  std::printf("\n");
  std::fflush(stdout);
}

}  // namespace

int main(int argc, char **argv) {
  if (argc != 2 && argc != 3) {
    std::fprintf(stderr,
                 "usage: %s CGAL_DATA_DIR [FILTER] (the folder of scripts/fetch-cgal-data.sh; "
                 "only inputs whose name contains FILTER)\n",
                 argv[0]);
    return 2;
  }
  const std::string data = argv[1];
  if (argc == 3) g_filter = argv[2];
  std::printf("CGAL: Monge_via_jet_fitting degree 2/2, k = %u, 1 thread (k-d tree + k-NN incl.)\n",
              kCgalNeighbours);
  std::printf("gisd: curvature stage (gisd_analysis_stage_time), eps = r24/2, 1 thread / all,\n"
              "      meshes with mesh_vertex_samples = 1, clean_meshes = 0\n");
  std::printf("%-28s %8s %9s %9s %9s %7s %7s %7s %6s %6s %5s  %17s | %17s\n", "input", "vertices",
              "CGAL ms", "gisd 1t", "gisd all", "C/g1", "C/gall", "g1/gall", "C us", "g1 us",
              "same", "CGAL err max,min", "gisd err max,min");
  try {
    run(from_shape(cube_sphere(58)));
    run(from_shape(cylinder(180, 112)));
    run(from_shape(torus_1_03(260, 78)));
    for (const char *name : {"fandisk", "armadillo", "elephant"}) run(from_file(data, name));
    run(from_shape(cube_sphere(408)));
    run(sphere_cloud(58));
    run(sphere_cloud(408));
  } catch (const std::exception &e) {
    std::fprintf(stderr, "gisd_bench_curvature: %s\n", e.what());
    return 1;
  }
  return 0;
}
