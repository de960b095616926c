// Curvature benchmark: CGAL's degree-2 jet fitting (k = 24, one thread, its own k-d tree
// and k-NN search included) against gisd's curvature stage (gisd_analysis_stage_time, ε =
// r24/2 as in curvature_cgal_tests) on 1 thread and on all threads, on the same inputs in
// one run. Prints one table row per input; mean errors only for the analytic shapes. Meshes
// are sampled with gisd_params.mesh_vertex_samples = 1 (the vertices are the first
// Poisson-disk candidates, so a vertex that becomes a sample shares its fit) and
// clean_meshes = 0 (the raw vertices, as CGAL sees them: by default a mesh that measures
// noisy, as the armadillo does at this ε, is smoothed before sampling, and its vertices then
// all get fits of their own). The "dflt 1t" column times the meshes once more on one thread
// with the library's default sampling (area-weighted samples, cleaned when noisy), which
// fits every sample and then every vertex at its own position: about two fits per vertex.
// Inputs under 100k vertices are timed best of 3 (both estimators), larger ones once.
//
// The last lines compare the two clouds per point on one thread like with like, each run in
// a fresh process (this binary with --cloud-runs): glibc serves the 20k cloud's ~2 MB
// buffers from its heap, already mapped after a first run, while it maps every buffer over
// 32 MB anew and unmaps it when freed, so in the table the 1M cloud's single run pays for
// fresh pages its 20k counterpart's best of 3 does not. "cold" times each process's first
// run (fresh pages at both sizes); "warm" the best of its next runs with glibc told to keep
// freed memory (GLIBC_TUNABLES below: one arena, no mmap, no trim), so that both sizes
// reuse the pages of the run before. Both as the stage time and as the process's CPU time
// during the stage (on a shared machine the stage time includes waiting for a core).
//
//   gisd_bench_curvature CGAL_DATA_DIR [FILTER]   (see scripts/bench-curvature.sh)
//   gisd_bench_curvature --cloud-runs FILE SCALE RUNS   (a child, on a cloud the parent wrote)
//
// With FILTER only the inputs whose name contains it run (e.g. "cloud", "elephant").
#include "curvature_support.hpp"

#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <numeric>
#include <optional>
#include <random>
#include <sstream>
#include <stdexcept>

using namespace gisd_test;

namespace {

constexpr unsigned kCgalNeighbours = 24;
const char *const kCloudName = "sphere cloud, random order";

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
  in.name = kCloudName;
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

// gisd on a mesh with the library's default sampling (area-weighted samples, the mesh
// cleaned when it measures noisy) on one thread.
GisdResult run_gisd_default(const Input &in, double scale) {
  return gisd_mesh_curvature(in.arrays, scale, 1, /*vertex_samples=*/false, /*raw=*/false);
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

// Runs both estimators on `in` (if it passes the filter) and prints its row; returns the ε
// used (0 when filtered out).
double run(const Input &in) {
  if (in.name.find(g_filter) == std::string::npos) return 0.0;
  const int repeats = in.arrays.vertex_count() < kRepeatBelow ? kRepeats : 1;
  CgalResult cgal = cgal_jet_fitting(in.arrays.xyz, in.normals, kCgalNeighbours);
  const double scale = cgal.mean_radius / 2.0;
  GisdResult one = run_gisd(in, scale, 1);
  GisdResult all = run_gisd(in, scale, 0);
  double defaults = in.cloud ? 0.0 : run_gisd_default(in, scale).milliseconds;
  for (int r = 1; r < repeats; ++r) {
    cgal.milliseconds = std::min(
        cgal.milliseconds,
        cgal_jet_fitting(in.arrays.xyz, in.normals, kCgalNeighbours).milliseconds);
    one.milliseconds = std::min(one.milliseconds, run_gisd(in, scale, 1).milliseconds);
    all.milliseconds = std::min(all.milliseconds, run_gisd(in, scale, 0).milliseconds);
    if (!in.cloud) defaults = std::min(defaults, run_gisd_default(in, scale).milliseconds);
  }
  // A cloud has one sampling, the one timed as "gisd 1t".
  if (in.cloud) defaults = one.milliseconds;
  const double n = static_cast<double>(in.arrays.vertex_count());
  std::printf("%-28s %8zu %9.0f %9.1f %9.1f %7.2f %7.2f %7.2f %6.2f %6.2f %5s %9.1f %6.2f",
              in.name.c_str(), in.arrays.vertex_count(), cgal.milliseconds, one.milliseconds,
              all.milliseconds, cgal.milliseconds / one.milliseconds,
              cgal.milliseconds / all.milliseconds, one.milliseconds / all.milliseconds,
              1e3 * cgal.milliseconds / n, 1e3 * one.milliseconds / n,
              same_values(one, all) ? "yes" : "NO", defaults, cgal.milliseconds / defaults);
  if (in.shape) {
    const MeanError c = mean_error(*in.shape, cgal.values);
    const MeanError g = mean_error(*in.shape, one.values);
    std::printf("  %8.2e %8.2e | %8.2e %8.2e", c.k_max, c.k_min, g.k_max, g.k_min);
  }
  std::printf("\n");
  std::fflush(stdout);
  return scale;
}

// The cube sphere's n for the clouds of the table (6n² + 2 points).
constexpr int kSmallCloud = 58;
constexpr int kLargeCloud = 408;
// Fresh processes per cloud and condition (alternated), and runs in a warm one.
constexpr int kProcesses = 3;
constexpr int kWarmRuns = 3;
// glibc told to keep freed memory for the next run: one arena (the workers' allocations too),
// no mmap (buffers come from the heap) and no trimming of the heap's top.
const char *const kWarmTunables =
    "glibc.malloc.arena_max=1:glibc.malloc.mmap_max=0:glibc.malloc.trim_threshold=1099511627776";

// CPU time of this process so far (user + system, all threads), milliseconds.
double cpu_milliseconds() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  const auto ms = [](const timeval &t) { return t.tv_sec * 1e3 + t.tv_usec * 1e-3; };
  return ms(usage.ru_utime) + ms(usage.ru_stime);
}

// Child mode: gisd's curvature stage on one thread `runs` times at ε = `scale` on the cloud
// in `path` (`write_cloud`); prints each run's stage time and the process's CPU time during
// the stage (which, unlike the wall time, leaves out waiting for a core), milliseconds.
int cloud_runs(const char *path, double scale, int runs) {
  FILE *file = std::fopen(path, "rb");
  std::uint64_t n = 0;
  if (!file || std::fread(&n, sizeof n, 1, file) != 1) return 1;
  std::vector<double> xyz(3 * n);
  std::vector<double> normals(3 * n);
  const bool read = std::fread(xyz.data(), sizeof(double), 3 * n, file) == 3 * n &&
                    std::fread(normals.data(), sizeof(double), 3 * n, file) == 3 * n;
  std::fclose(file);
  if (!read) return 1;
  gisd::Params params = gisd::default_params();
  params.scale = scale;
  params.threads = 1;
  for (int r = 0; r < runs; ++r) {
    gisd::Analysis analysis(gisd::Surface::from_points(xyz, normals), params);
    analysis.run(GISD_STAGE_SAMPLES);
    const double cpu = cpu_milliseconds();
    analysis.run(GISD_STAGE_CURVATURE);
    std::printf("%.6f %.6f ", analysis.stage_time(GISD_STAGE_CURVATURE),
                cpu_milliseconds() - cpu);
  }
  std::printf("\n");
  return 0;
}

// Writes the positions and normals of `in` for `cloud_runs`.
void write_cloud(const Input &in, const std::string &path) {
  FILE *file = std::fopen(path.c_str(), "wb");
  const std::uint64_t n = in.normals.size();
  const bool written = file && std::fwrite(&n, sizeof n, 1, file) == 1 &&
                       std::fwrite(in.arrays.xyz.data(), sizeof(double), 3 * n, file) == 3 * n &&
                       std::fwrite(in.normals.data(), sizeof in.normals[0], n, file) == n;
  if (file) std::fclose(file);
  if (!written) throw std::runtime_error("cannot write " + path);
}

// A run's stage time and CPU time, milliseconds.
struct Times {
  double wall = 0.0;
  double cpu = 0.0;
};

// The times of each run of a child (`cloud_runs`) on the cloud in `path`, with
// GLIBC_TUNABLES set to `tunables` (unset when null).
std::vector<Times> child_runs(const std::string &path, double scale, int runs,
                               const char *tunables) {
  char self[4096];
  const ssize_t len = readlink("/proc/self/exe", self, sizeof self - 1);
  if (len <= 0) throw std::runtime_error("cannot find /proc/self/exe");
  self[len] = '\0';
  std::ostringstream cmd;
  cmd.precision(17);
  cmd << "env " << (tunables ? std::string("GLIBC_TUNABLES=") + tunables : "-u GLIBC_TUNABLES")
      << " '" << self << "' --cloud-runs '" << path << "' " << scale << ' ' << runs;
  FILE *pipe = popen(cmd.str().c_str(), "r");
  if (!pipe) throw std::runtime_error("cannot start " + cmd.str());
  std::vector<Times> times;
  Times t;
  while (std::fscanf(pipe, "%lf %lf", &t.wall, &t.cpu) == 2) times.push_back(t);
  if (pclose(pipe) != 0 || times.size() != static_cast<std::size_t>(runs))
    throw std::runtime_error("failed: " + cmd.str());
  return times;
}

// The 1M cloud's time per point over the 20k one's on one thread, cold and warm (see the top
// of the file), best of kProcesses fresh processes each, the sizes alternated.
void compare_clouds(const Input &small, double small_scale, const Input &large,
                    double large_scale) {
  const std::string dir = std::getenv("TMPDIR") ? std::getenv("TMPDIR") : "/tmp";
  const std::string stem = dir + "/gisd_bench_cloud_" + std::to_string(getpid());
  const std::string paths[2] = {stem + "_small", stem + "_large"};
  write_cloud(small, paths[0]);
  write_cloud(large, paths[1]);
  const double scales[2] = {small_scale, large_scale};
  const double points[2] = {static_cast<double>(small.normals.size()),
                            static_cast<double>(large.normals.size())};
  // Per size, µs per point: the best cold and warm wall and CPU times.
  Times cold[2] = {{1e300, 1e300}, {1e300, 1e300}};
  Times warm[2] = {cold[0], cold[1]};
  const auto keep_best = [](Times &best, const Times &t, double n) {
    best.wall = std::min(best.wall, t.wall * 1e3 / n);
    best.cpu = std::min(best.cpu, t.cpu * 1e3 / n);
  };
  try {
    for (int p = 0; p < kProcesses; ++p) {
      for (int s = 0; s < 2; ++s) {
        keep_best(cold[s], child_runs(paths[s], scales[s], 1, nullptr)[0], points[s]);
        const std::vector<Times> runs = child_runs(paths[s], scales[s], kWarmRuns, kWarmTunables);
        for (int r = 1; r < kWarmRuns; ++r) keep_best(warm[s], runs[r], points[s]);
      }
    }
  } catch (...) {
    for (const std::string &path : paths) std::remove(path.c_str());
    throw;
  }
  for (const std::string &path : paths) std::remove(path.c_str());
  std::printf("1M / 20k cloud per point, 1 thread, fresh processes (best of %d each, alternated),\n"
              "wall (stage time) and CPU time (us per point 1M / 20k):\n",
              kProcesses);
  const auto line = [](const char *what, const Times *t) {
    std::printf("  %-38s wall %5.2f (%.2f / %.2f)  CPU %5.2f (%.2f / %.2f)\n", what,
                t[1].wall / t[0].wall, t[1].wall, t[0].wall, t[1].cpu / t[0].cpu, t[1].cpu,
                t[0].cpu);
  };
  line("cold (first run)", cold);
  line(("warm (runs 2-" + std::to_string(kWarmRuns) + ", freed memory reused)").c_str(), warm);
  std::fflush(stdout);
}

}  // namespace

int main(int argc, char **argv) {
  if (argc == 5 && std::string(argv[1]) == "--cloud-runs") {
    return cloud_runs(argv[2], std::atof(argv[3]), std::atoi(argv[4]));
  }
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
              "      meshes with mesh_vertex_samples = 1, clean_meshes = 0 (one fit per vertex);\n"
              "      dflt 1t: meshes with the default sampling (area-weighted samples, cleaned\n"
              "      when noisy: about two fits per vertex), 1 thread\n");
  std::printf("%-28s %8s %9s %9s %9s %7s %7s %7s %6s %6s %5s %9s %6s  %17s | %17s\n", "input",
              "vertices", "CGAL ms", "gisd 1t", "gisd all", "C/g1", "C/gall", "g1/gall", "C us",
              "g1 us", "same", "dflt 1t", "C/dflt", "CGAL err max,min", "gisd err max,min");
  try {
    run(from_shape(cube_sphere(58)));
    run(from_shape(cylinder(180, 112)));
    run(from_shape(torus_1_03(260, 78)));
    for (const char *name : {"fandisk", "armadillo", "elephant"}) run(from_file(data, name));
    run(from_shape(cube_sphere(408)));
    if (std::string(kCloudName).find(g_filter) != std::string::npos) {
      const Input small = sphere_cloud(kSmallCloud), large = sphere_cloud(kLargeCloud);
      const double small_scale = run(small), large_scale = run(large);
      compare_clouds(small, small_scale, large, large_scale);
    }
  } catch (const std::exception &e) {
    std::fprintf(stderr, "gisd_bench_curvature: %s\n", e.what());
    return 1;
  }
  return 0;
}
