// Every bad input through the C API gets its documented status and a message; panics,
// cancellation and accessors used too early are reported the same way.
#include "test_support.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <limits>
#include <regex>
#include <set>
#include <string>
#include <thread>
#include <vector>

using namespace gisd_test;

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

// A regular tetrahedron, counter-clockwise from outside.
const std::vector<double> kTetraXyz = {1, 1, 1, 1, -1, -1, -1, 1, -1, -1, -1, 1};
const std::vector<uint32_t> kTetraTriangles = {0, 1, 2, 0, 3, 1, 0, 2, 3, 1, 3, 2};

#define EXPECT_FAILS_WITH(call, expected)                                               \
  do {                                                                                  \
    const gisd_status status_ = (call);                                                 \
    EXPECT_EQ(status_, (expected)) << #call << " gave " << gisd_status_name(status_);   \
    EXPECT_STRNE(gisd_last_error_message(), "") << #call << " left no message";         \
  } while (0)

// A host's usual sequence — surface, analysis with default parameters, samples — on the
// given points (a mesh when `triangles` is not null). Returns the status of the first call
// that fails, or OK. Degenerate geometry may be caught by any of these calls.
gisd_status first_failure(const std::vector<double> &xyz, const std::vector<uint32_t> *triangles) {
  gisd_surface *raw_surface = nullptr;
  const gisd_status made =
      triangles ? gisd_surface_from_mesh(xyz.data(), xyz.size() / 3, triangles->data(),
                                         triangles->size() / 3, &raw_surface)
                : gisd_surface_from_points(xyz.data(), nullptr, xyz.size() / 3, &raw_surface);
  if (made != GISD_STATUS_OK) return made;
  const gisd::Surface surface(raw_surface);
  gisd_params params;
  if (const gisd_status s = gisd_params_default(GISD_PRESET_GENERALIZED, &params)) return s;
  gisd_analysis *raw_analysis = nullptr;
  if (const gisd_status s = gisd_analysis_new(surface.get(), &params, &raw_analysis)) return s;
  gisd::Analysis analysis(raw_analysis);
  return gisd_analysis_run(analysis.get(), GISD_STAGE_SAMPLES, nullptr, nullptr);
}

gisd::Surface tetrahedron() { return gisd::Surface::from_mesh(kTetraXyz, kTetraTriangles); }

gisd::Analysis analysis_of(const MeshArrays &mesh) {
  return gisd::Analysis(gisd::Surface::from_mesh(mesh.xyz, mesh.triangles), gisd::default_params());
}

}  // namespace

TEST(Library, VersionAndStatusNames) {
  EXPECT_TRUE(std::regex_match(gisd_version(), std::regex(R"(\d+\.\d+\.\d+.*)")))
      << gisd_version();
  std::set<std::string> names;
  for (int s = GISD_STATUS_OK; s <= GISD_STATUS_NOT_READY; ++s) {
    const std::string name = gisd_status_name(static_cast<gisd_status>(s));
    EXPECT_FALSE(name.empty()) << s;
    names.insert(name);
  }
  EXPECT_EQ(names.size(), 7u) << "status names are not distinct";
}

TEST(Library, ErrorMessageIsPerThread) {
  gisd_surface *out = nullptr;
  EXPECT_FAILS_WITH(gisd_surface_from_points(nullptr, nullptr, 10, &out),
                    GISD_STATUS_INVALID_ARGUMENT);
  std::string other_thread = "not run";
  std::thread([&] { other_thread = gisd_last_error_message(); }).join();
  EXPECT_EQ(other_thread, "");
}

TEST(BadInput, NullPointers) {
  gisd_surface *out = nullptr;
  const auto &xyz = kTetraXyz;
  const auto &tris = kTetraTriangles;
  EXPECT_FAILS_WITH(gisd_surface_from_mesh(nullptr, 4, tris.data(), 4, &out),
                    GISD_STATUS_INVALID_ARGUMENT);
  EXPECT_FAILS_WITH(gisd_surface_from_mesh(xyz.data(), 4, nullptr, 4, &out),
                    GISD_STATUS_INVALID_ARGUMENT);
  EXPECT_FAILS_WITH(gisd_surface_from_mesh(xyz.data(), 4, tris.data(), 4, nullptr),
                    GISD_STATUS_INVALID_ARGUMENT);
  EXPECT_FAILS_WITH(gisd_surface_from_points(nullptr, nullptr, 4, &out),
                    GISD_STATUS_INVALID_ARGUMENT);
  EXPECT_FAILS_WITH(gisd_surface_from_points(xyz.data(), nullptr, 4, nullptr),
                    GISD_STATUS_INVALID_ARGUMENT);
  EXPECT_FAILS_WITH(gisd_params_default(GISD_PRESET_GENERALIZED, nullptr),
                    GISD_STATUS_INVALID_ARGUMENT);

  gisd_params params;
  ASSERT_EQ(gisd_params_default(GISD_PRESET_GENERALIZED, &params), GISD_STATUS_OK);
  const gisd::Surface surface = tetrahedron();
  gisd_analysis *analysis = nullptr;
  EXPECT_FAILS_WITH(gisd_analysis_new(nullptr, &params, &analysis), GISD_STATUS_INVALID_ARGUMENT);
  EXPECT_FAILS_WITH(gisd_analysis_new(surface.get(), &params, nullptr),
                    GISD_STATUS_INVALID_ARGUMENT);
  EXPECT_FAILS_WITH(gisd_analysis_run(nullptr, GISD_STAGE_SAMPLES, nullptr, nullptr),
                    GISD_STATUS_INVALID_ARGUMENT);

  const double *xyz_out = nullptr;
  const double *normals_out = nullptr;
  const uint32_t *map = nullptr;
  const gisd_curvature *curvature = nullptr;
  std::size_t count = 0;
  double ms = 0.0;
  EXPECT_FAILS_WITH(gisd_analysis_samples(nullptr, &xyz_out, &normals_out, &count),
                    GISD_STATUS_INVALID_ARGUMENT);
  EXPECT_FAILS_WITH(gisd_analysis_vertex_to_sample(nullptr, &map, &count),
                    GISD_STATUS_INVALID_ARGUMENT);
  EXPECT_FAILS_WITH(gisd_analysis_vertex_curvature(nullptr, &curvature, &count),
                    GISD_STATUS_INVALID_ARGUMENT);
  EXPECT_FAILS_WITH(gisd_analysis_sample_curvature(nullptr, &curvature, &count),
                    GISD_STATUS_INVALID_ARGUMENT);
  EXPECT_FAILS_WITH(gisd_analysis_stage_time(nullptr, GISD_STAGE_SAMPLES, &ms),
                    GISD_STATUS_INVALID_ARGUMENT);

  // Freeing NULL is a no-op.
  gisd_surface_free(nullptr);
  gisd_analysis_free(nullptr);
}

TEST(BadInput, ZeroCounts) {
  // The header documents empty input as geometry that cannot be analysed ("fewer than 4
  // vertices", "no triangles").
  gisd_surface *out = nullptr;
  EXPECT_FAILS_WITH(gisd_surface_from_mesh(kTetraXyz.data(), 0, kTetraTriangles.data(), 4, &out),
                    GISD_STATUS_INVALID_GEOMETRY);
  EXPECT_FAILS_WITH(gisd_surface_from_mesh(kTetraXyz.data(), 4, kTetraTriangles.data(), 0, &out),
                    GISD_STATUS_INVALID_GEOMETRY);
  EXPECT_FAILS_WITH(gisd_surface_from_points(kTetraXyz.data(), nullptr, 0, &out),
                    GISD_STATUS_INVALID_GEOMETRY);
}

TEST(BadInput, OverflowingSizes) {
  // 3·n does not fit in size_t: must be rejected before any element is read.
  const std::size_t huge = std::numeric_limits<std::size_t>::max() / 3 + 1;
  gisd_surface *out = nullptr;
  EXPECT_FAILS_WITH(
      gisd_surface_from_mesh(kTetraXyz.data(), huge, kTetraTriangles.data(), 4, &out),
      GISD_STATUS_INVALID_ARGUMENT);
  EXPECT_FAILS_WITH(
      gisd_surface_from_mesh(kTetraXyz.data(), 4, kTetraTriangles.data(), huge, &out),
      GISD_STATUS_INVALID_ARGUMENT);
  EXPECT_FAILS_WITH(gisd_surface_from_points(kTetraXyz.data(), nullptr, huge, &out),
                    GISD_STATUS_INVALID_ARGUMENT);
}

TEST(BadInput, NonFiniteCoordinates) {
  for (const double bad : {kNaN, kInf, -kInf}) {
    std::vector<double> xyz = kTetraXyz;
    xyz[7] = bad;
    gisd_surface *out = nullptr;
    EXPECT_FAILS_WITH(gisd_surface_from_mesh(xyz.data(), 4, kTetraTriangles.data(), 4, &out),
                      GISD_STATUS_INVALID_GEOMETRY);
    EXPECT_FAILS_WITH(gisd_surface_from_points(xyz.data(), nullptr, 4, &out),
                      GISD_STATUS_INVALID_GEOMETRY);
    std::vector<double> normals = kTetraXyz;
    normals[2] = bad;
    EXPECT_FAILS_WITH(gisd_surface_from_points(kTetraXyz.data(), normals.data(), 4, &out),
                      GISD_STATUS_INVALID_GEOMETRY);
  }
}

TEST(BadInput, FaceIndexOutOfRange) {
  for (const uint32_t bad : {4u, std::numeric_limits<uint32_t>::max()}) {
    std::vector<uint32_t> triangles = kTetraTriangles;
    triangles[5] = bad;
    gisd_surface *out = nullptr;
    EXPECT_FAILS_WITH(gisd_surface_from_mesh(kTetraXyz.data(), 4, triangles.data(), 4, &out),
                      GISD_STATUS_INVALID_GEOMETRY);
  }
}

TEST(BadInput, TooFewPoints) {
  gisd_surface *out = nullptr;
  EXPECT_FAILS_WITH(gisd_surface_from_points(kTetraXyz.data(), nullptr, 3, &out),
                    GISD_STATUS_INVALID_GEOMETRY);
}

TEST(BadInput, CoincidentPoints) {
  std::vector<double> xyz;
  for (int i = 0; i < 100; ++i) xyz.insert(xyz.end(), {0.5, -2.0, 3.0});
  EXPECT_FAILS_WITH(first_failure(xyz, nullptr), GISD_STATUS_INVALID_GEOMETRY);
}

TEST(BadInput, CollinearPoints) {
  std::vector<double> xyz;
  for (int i = 0; i < 100; ++i) xyz.insert(xyz.end(), {1.0 + i, 2.0 + 2.0 * i, -0.5 * i});
  EXPECT_FAILS_WITH(first_failure(xyz, nullptr), GISD_STATUS_INVALID_GEOMETRY);
}

TEST(BadInput, ZeroAreaMesh) {
  // Triangles over collinear vertices.
  std::vector<double> line;
  std::vector<uint32_t> fan;
  for (uint32_t i = 0; i < 20; ++i) {
    line.insert(line.end(), {double(i), 0.0, 0.0});
    if (i >= 2) fan.insert(fan.end(), {0, i - 1, i});
  }
  EXPECT_FAILS_WITH(first_failure(line, &fan), GISD_STATUS_INVALID_GEOMETRY);
  // Triangles that repeat a vertex, over a non-degenerate vertex set.
  const std::vector<uint32_t> repeated = {0, 0, 1, 2, 3, 3, 1, 1, 1};
  EXPECT_FAILS_WITH(first_failure(kTetraXyz, &repeated), GISD_STATUS_INVALID_GEOMETRY);
}

TEST(BadInput, Parameters) {
  gisd_params params;
  EXPECT_FAILS_WITH(gisd_params_default(static_cast<gisd_preset>(99), &params),
                    GISD_STATUS_INVALID_ARGUMENT);
  const gisd::Surface surface = tetrahedron();
  const auto expect_rejected = [&](const char *what, auto &&spoil) {
    gisd_params p;
    ASSERT_EQ(gisd_params_default(GISD_PRESET_GENERALIZED, &p), GISD_STATUS_OK);
    spoil(p);
    gisd_analysis *analysis = nullptr;
    const gisd_status status = gisd_analysis_new(surface.get(), &p, &analysis);
    EXPECT_EQ(status, GISD_STATUS_INVALID_ARGUMENT) << what;
    EXPECT_STRNE(gisd_last_error_message(), "") << what;
    gisd_analysis_free(analysis);  // NULL when rejected; freed here if it was not
  };
  expect_rejected("struct_size 0", [](gisd_params &p) { p.struct_size = 0; });
  expect_rejected("negative scale", [](gisd_params &p) { p.scale = -1.0; });
  expect_rejected("NaN scale", [](gisd_params &p) { p.scale = kNaN; });
  expect_rejected("infinite scale", [](gisd_params &p) { p.scale = kInf; });
  expect_rejected("NaN sample spacing", [](gisd_params &p) { p.sample_spacing = kNaN; });
  expect_rejected("zero sample spacing", [](gisd_params &p) { p.sample_spacing = 0.0; });
  expect_rejected("zero topology k", [](gisd_params &p) { p.topology_k = 0; });
}

TEST(Boundary, PanicBecomesInternalError) {
  EXPECT_FAILS_WITH(gisd_selftest_panic(), GISD_STATUS_INTERNAL);
  // The library still works after the caught panic.
  EXPECT_EQ(tetrahedron().vertex_count(), 4u);
}

TEST(Accessors, NotReadyBeforeTheirStage) {
  gisd::Analysis analysis = analysis_of(to_arrays(icosphere(2)));
  const double *xyz = nullptr;
  const double *normals = nullptr;
  const uint32_t *map = nullptr;
  const gisd_curvature *curvature = nullptr;
  std::size_t count = 0;
  double ms = 0.0;
  EXPECT_FAILS_WITH(gisd_analysis_samples(analysis.get(), &xyz, &normals, &count),
                    GISD_STATUS_NOT_READY);
  EXPECT_FAILS_WITH(gisd_analysis_vertex_to_sample(analysis.get(), &map, &count),
                    GISD_STATUS_NOT_READY);
  EXPECT_FAILS_WITH(gisd_analysis_stage_time(analysis.get(), GISD_STAGE_SAMPLES, &ms),
                    GISD_STATUS_NOT_READY);

  ASSERT_EQ(gisd_analysis_run(analysis.get(), GISD_STAGE_SAMPLES, nullptr, nullptr),
            GISD_STATUS_OK)
      << gisd_last_error_message();
  EXPECT_EQ(gisd_analysis_samples(analysis.get(), &xyz, &normals, &count), GISD_STATUS_OK);
  EXPECT_FAILS_WITH(gisd_analysis_vertex_curvature(analysis.get(), &curvature, &count),
                    GISD_STATUS_NOT_READY);
  EXPECT_FAILS_WITH(gisd_analysis_sample_curvature(analysis.get(), &curvature, &count),
                    GISD_STATUS_NOT_READY);
  EXPECT_FAILS_WITH(gisd_analysis_stage_time(analysis.get(), GISD_STAGE_CURVATURE, &ms),
                    GISD_STATUS_NOT_READY);
}

namespace {

// Records what a progress callback saw; cancels on its first call when asked to.
struct ProgressLog {
  bool cancel = false;
  int calls = 0;
  bool fractions_in_range = true;
  bool stages_in_range = true;
};

int log_progress(gisd_stage stage, double fraction, void *user_data) {
  auto *log = static_cast<ProgressLog *>(user_data);
  ++log->calls;
  log->fractions_in_range &= fraction >= 0.0 && fraction <= 1.0;
  log->stages_in_range &= stage == GISD_STAGE_SAMPLES;
  return log->cancel ? 1 : 0;
}

}  // namespace

TEST(Progress, ReportsFractionsAndCancels) {
  const MeshArrays mesh = to_arrays(icosphere(3));
  {
    gisd::Analysis analysis = analysis_of(mesh);
    ProgressLog log;
    EXPECT_EQ(gisd_analysis_run(analysis.get(), GISD_STAGE_SAMPLES, log_progress, &log),
              GISD_STATUS_OK)
        << gisd_last_error_message();
    EXPECT_GT(log.calls, 0);
    EXPECT_TRUE(log.fractions_in_range);
    EXPECT_TRUE(log.stages_in_range);
  }
  gisd::Analysis analysis = analysis_of(mesh);
  ProgressLog log;
  log.cancel = true;
  EXPECT_FAILS_WITH(gisd_analysis_run(analysis.get(), GISD_STAGE_SAMPLES, log_progress, &log),
                    GISD_STATUS_CANCELLED);
  EXPECT_GT(log.calls, 0);
  const double *xyz = nullptr;
  const double *normals = nullptr;
  std::size_t count = 0;
  EXPECT_FAILS_WITH(gisd_analysis_samples(analysis.get(), &xyz, &normals, &count),
                    GISD_STATUS_NOT_READY);
  // A cancelled analysis can be run again.
  EXPECT_EQ(gisd_analysis_run(analysis.get(), GISD_STAGE_SAMPLES, nullptr, nullptr),
            GISD_STATUS_OK)
      << gisd_last_error_message();
  EXPECT_GT(gisd_analysis_sample_count(analysis.get()), 0u);
}

namespace {

// Runs `mesh` through the stages up to the feature graph and reads every result array,
// touching each value, so the sanitizer and valgrind runs check the whole path. Returns the
// status of the first failing call.
gisd_status run_and_read_everything(const MeshArrays &mesh, double scale) {
  gisd_surface *raw_surface = nullptr;
  if (const gisd_status s =
          gisd_surface_from_mesh(mesh.xyz.data(), mesh.vertex_count(), mesh.triangles.data(),
                                 mesh.triangle_count(), &raw_surface))
    return s;
  const gisd::Surface surface(raw_surface);
  gisd_params params;
  EXPECT_EQ(gisd_params_default(GISD_PRESET_GENERALIZED, &params), GISD_STATUS_OK);
  params.scale = scale;
  gisd_analysis *raw = nullptr;
  if (const gisd_status s = gisd_analysis_new(surface.get(), &params, &raw)) return s;
  gisd::Analysis analysis(raw);
  for (const gisd_stage stage : {GISD_STAGE_SAMPLES, GISD_STAGE_CURVATURE, GISD_STAGE_FEATURES}) {
    if (const gisd_status s = gisd_analysis_run(analysis.get(), stage, nullptr, nullptr)) return s;
  }
  double sum = 0.0;  // every value read; finite when the library kept its promise
  const double *xyz = nullptr;
  const double *normals = nullptr;
  std::size_t n = 0;
  EXPECT_EQ(gisd_analysis_samples(analysis.get(), &xyz, &normals, &n), GISD_STATUS_OK);
  for (std::size_t i = 0; i < 3 * n; ++i) sum += xyz[i] * 0.0 + normals[i] * 0.0;
  const gisd_curvature *curvature = nullptr;
  EXPECT_EQ(gisd_analysis_vertex_curvature(analysis.get(), &curvature, &n), GISD_STATUS_OK);
  EXPECT_EQ(n, mesh.vertex_count());
  for (std::size_t i = 0; i < n; ++i) sum += curvature[i].k1 * 0.0 + curvature[i].gaussian * 0.0;
  const gisd_feature_edge *edges = nullptr;
  EXPECT_EQ(gisd_analysis_feature_edges(analysis.get(), &edges, &n), GISD_STATUS_OK);
  const double *points = nullptr;
  std::size_t n_points = 0;
  EXPECT_EQ(gisd_analysis_feature_polylines(analysis.get(), &points, &n_points), GISD_STATUS_OK);
  for (std::size_t e = 0; e < n; ++e) {
    EXPECT_LE(edges[e].polyline_offset + edges[e].polyline_count, n_points);
    sum += edges[e].length * 0.0;
  }
  for (std::size_t i = 0; i < 3 * n_points; ++i) sum += points[i] * 0.0;
  EXPECT_EQ(sum, 0.0) << "a returned value is not finite";
  return GISD_STATUS_OK;
}

}  // namespace

// The valid-but-unusual inputs of the README's "Bad input" table, through every stage.
TEST(BadInput, UnusualButValidMeshesRunEveryStage) {
  const MeshArrays sphere = to_arrays(icosphere(2));
  const std::uint32_t n = sphere.vertex_count();
  std::vector<std::pair<std::string, MeshArrays>> cases;
  cases.emplace_back("as is", sphere);
  MeshArrays inverted = sphere;
  for (std::size_t t = 0; t < inverted.triangles.size(); t += 3)
    std::swap(inverted.triangles[t + 1], inverted.triangles[t + 2]);
  cases.emplace_back("all faces inverted", inverted);
  MeshArrays fin = sphere;
  fin.xyz.insert(fin.xyz.end(), {0.0, 0.0, 3.0});
  fin.triangles.insert(fin.triangles.end(), {fin.triangles[0], fin.triangles[1], n});
  cases.emplace_back("non-manifold fin", fin);
  MeshArrays isolated = sphere;
  isolated.xyz.insert(isolated.xyz.end(), {50.0, 0.0, 0.0, 7.0, 7.0, 7.0});
  cases.emplace_back("isolated vertices", isolated);
  MeshArrays twice = sphere;
  twice.triangles.insert(twice.triangles.end(), sphere.triangles.begin(), sphere.triangles.end());
  cases.emplace_back("every triangle twice", twice);
  for (const double factor : {1e30, 1e-30}) {
    MeshArrays scaled = sphere;
    for (double &c : scaled.xyz) c *= factor;
    cases.emplace_back("scaled by " + std::to_string(factor), scaled);
  }
  for (const auto &[name, mesh] : cases) {
    EXPECT_EQ(run_and_read_everything(mesh, 0.0), GISD_STATUS_OK)
        << name << ": " << gisd_last_error_message();
  }
}

TEST(BadInput, ScaleExtremes) {
  const MeshArrays sphere = to_arrays(icosphere(2));
  EXPECT_FAILS_WITH(run_and_read_everything(sphere, 1e6), GISD_STATUS_INVALID_ARGUMENT);
  EXPECT_FAILS_WITH(run_and_read_everything(sphere, 1e-6), GISD_STATUS_OUT_OF_MEMORY);
  EXPECT_FAILS_WITH(run_and_read_everything(sphere, -1.0), GISD_STATUS_INVALID_ARGUMENT);
  EXPECT_EQ(run_and_read_everything(sphere, 1.0), GISD_STATUS_OK) << gisd_last_error_message();
}

namespace {

// Cancels at the first report of `stage` at or past half way.
struct CancelAt {
  gisd_stage stage;
  bool cancelled = false;
};

int cancel_at(gisd_stage stage, double fraction, void *user_data) {
  auto *c = static_cast<CancelAt *>(user_data);
  c->cancelled |= stage == c->stage && fraction >= 0.5;
  return c->cancelled ? 1 : 0;
}

}  // namespace

// Cancel in the middle of each stage, then run again or free: no leak, no stale state.
TEST(Progress, CancelMidStageThenRunAgainOrFree) {
  const MeshArrays mesh = to_arrays(icosphere(3));
  for (const gisd_stage stage : {GISD_STAGE_SAMPLES, GISD_STAGE_CURVATURE, GISD_STAGE_FEATURES}) {
    for (const bool again : {true, false}) {
      gisd::Analysis analysis = analysis_of(mesh);
      CancelAt c{stage};
      EXPECT_FAILS_WITH(gisd_analysis_run(analysis.get(), GISD_STAGE_FEATURES, cancel_at, &c),
                        GISD_STATUS_CANCELLED);
      EXPECT_TRUE(c.cancelled);
      if (again) {
        EXPECT_EQ(gisd_analysis_run(analysis.get(), GISD_STAGE_FEATURES, nullptr, nullptr),
                  GISD_STATUS_OK)
            << gisd_last_error_message();
        const gisd_feature_vertex *v = nullptr;
        std::size_t n = 0;
        EXPECT_EQ(gisd_analysis_feature_vertices(analysis.get(), &v, &n), GISD_STATUS_OK);
      }
    }
  }
}
