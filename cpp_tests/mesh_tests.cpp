// Meshes through the C API: generated ones (written to OFF and read back by OpenMesh) and
// CGAL's data meshes. Checks counts, the Poisson-disk samples and the vertex → sample map
// against brute-force oracles.
#include "test_support.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>

using namespace gisd_test;

namespace {

// Densest packing of disks of diameter r in the plane: 2/√3 ≈ 1.155 samples per r² of area.
// 8% more allows for curvature at the sampling scale (Euclidean balls cut slightly less than
// a disk out of a curved surface).
constexpr double kMaxSamplesPerArea = 1.25;
// A maximal Poisson-disk set covers the surface by disks of radius r; the thinnest covering
// of the plane needs 1.209/π ≈ 0.385 samples per r². 10% less allows for the last few gaps
// that dart throwing with a finite number of attempts leaves open.
constexpr double kMinSamplesPerArea = 0.35;
// Covering radius of a maximal Poisson-disk set is r; half again allows for those gaps. A
// vertex farther than this from every sample means a hole in the sampling.
constexpr double kMaxVertexDistance = 1.5;
// gisd's documented area-based estimate of the sample count (`poisson::SAMPLE_AREA` in
// src/surface/poisson.rs): one sample per 1.78 r² of surface. Issue 2 asks for the count to
// be within 10% of it on every mesh.
constexpr double kAreaPerSample = 1.78;
constexpr double kEstimateTolerance = 0.10;
// Brute-force oracles look at every k-th point only, at most this many, to stay fast.
constexpr std::size_t kOracleQueries = 2000;

struct Vec {
  double x, y, z;
};

Vec at(const double *xyz, std::size_t i) { return {xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]}; }

double distance(Vec a, Vec b) {
  return std::sqrt((a.x - b.x) * (a.x - b.x) + (a.y - b.y) * (a.y - b.y) +
                   (a.z - b.z) * (a.z - b.z));
}

// Distance from q to the nearest of `count` points, skipping index `skip`.
double nearest_distance(Vec q, const double *xyz, std::size_t count,
                        std::size_t skip = std::numeric_limits<std::size_t>::max()) {
  double best = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < count; ++i) {
    if (i != skip) best = std::min(best, distance(q, at(xyz, i)));
  }
  return best;
}

// Everything a host sees of one analysis run up to GISD_STAGE_SAMPLES.
struct Sampled {
  AnalysisPtr analysis;
  gisd_params params{};
  const double *xyz = nullptr;
  const double *normals = nullptr;
  std::size_t count = 0;
};

Sampled sample(const MeshArrays &mesh, uint32_t threads = 0) {
  Sampled out;
  SurfacePtr surface = surface_of(mesh);
  EXPECT_EQ(gisd_params_default(GISD_PRESET_GENERALIZED, &out.params), GISD_STATUS_OK);
  out.params.threads = threads;
  gisd_analysis *raw_analysis = nullptr;
  EXPECT_EQ(gisd_analysis_new(surface.get(), &out.params, &raw_analysis), GISD_STATUS_OK)
      << gisd_last_error_message();
  out.analysis.reset(raw_analysis);
  // The analysis keeps what it needs: the surface may go first.
  surface.reset();
  if (!out.analysis) return out;
  EXPECT_EQ(gisd_analysis_run(out.analysis.get(), GISD_STAGE_SAMPLES, nullptr, nullptr),
            GISD_STATUS_OK)
      << gisd_last_error_message();
  EXPECT_EQ(gisd_analysis_samples(out.analysis.get(), &out.xyz, &out.normals, &out.count),
            GISD_STATUS_OK)
      << gisd_last_error_message();
  return out;
}

// The checks every mesh gets: counts, sample spacing and density, unit normals, and the
// vertex → sample map against a brute-force nearest-sample oracle.
void check_mesh(const MeshArrays &mesh) {
  ASSERT_GT(mesh.vertex_count(), 0u);
  {
    gisd_surface *raw = nullptr;
    ASSERT_EQ(gisd_surface_from_mesh(mesh.xyz.data(), mesh.vertex_count(), mesh.triangles.data(),
                                     mesh.triangle_count(), &raw),
              GISD_STATUS_OK)
        << gisd_last_error_message();
    SurfacePtr surface(raw);
    EXPECT_EQ(gisd_surface_vertex_count(surface.get()), mesh.vertex_count());
    EXPECT_EQ(gisd_surface_triangle_count(surface.get()), mesh.triangle_count());
  }

  const Sampled s = sample(mesh);
  ASSERT_NE(s.xyz, nullptr);
  ASSERT_NE(s.normals, nullptr);
  const double scale = gisd_analysis_scale(s.analysis.get());
  ASSERT_TRUE(std::isfinite(scale) && scale > 0.0) << scale;
  EXPECT_EQ(gisd_analysis_sample_count(s.analysis.get()), s.count);

  const double r = s.params.sample_spacing * scale;
  const double area = surface_area(mesh);
  EXPECT_GE(double(s.count), kMinSamplesPerArea * area / (r * r)) << "r = " << r;
  EXPECT_LE(double(s.count), kMaxSamplesPerArea * area / (r * r)) << "r = " << r;
  const double estimate = area / (kAreaPerSample * r * r);
  EXPECT_NEAR(double(s.count), estimate, kEstimateTolerance * estimate) << "r = " << r;

  for (std::size_t i = 0; i < s.count; ++i) {
    // f64 normalisation leaves errors near 1e-16; 1e-9 only catches unnormalised normals.
    ASSERT_NEAR(distance(at(s.normals, i), {0, 0, 0}), 1.0, 1e-9) << "sample " << i;
  }
  const std::size_t sample_stride = std::max<std::size_t>(1, s.count / kOracleQueries);
  for (std::size_t i = 0; i < s.count; i += sample_stride) {
    // Poisson-disk samples are at least r apart; 1e-9 relative for rounding only.
    ASSERT_GE(nearest_distance(at(s.xyz, i), s.xyz, s.count, i), r * (1.0 - 1e-9))
        << "sample " << i;
  }

  const uint32_t *map = nullptr;
  std::size_t map_count = 0;
  ASSERT_EQ(gisd_analysis_vertex_to_sample(s.analysis.get(), &map, &map_count), GISD_STATUS_OK)
      << gisd_last_error_message();
  ASSERT_EQ(map_count, mesh.vertex_count());
  const double *vertices = mesh.xyz.data();
  for (std::size_t v = 0; v < map_count; ++v) {
    ASSERT_LT(map[v], s.count) << "vertex " << v;
    ASSERT_LE(distance(at(vertices, v), at(s.xyz, map[v])), kMaxVertexDistance * r)
        << "vertex " << v;
  }
  const std::size_t vertex_stride = std::max<std::size_t>(1, map_count / kOracleQueries);
  for (std::size_t v = 0; v < map_count; v += vertex_stride) {
    const Vec p = at(vertices, v);
    // The map names a nearest sample; ties may go either way (1e-12 relative).
    ASSERT_LE(distance(p, at(s.xyz, map[v])),
              nearest_distance(p, s.xyz, s.count) * (1.0 + 1e-12))
        << "vertex " << v;
  }

  double milliseconds = -1.0;
  EXPECT_EQ(gisd_analysis_stage_time(s.analysis.get(), GISD_STAGE_SAMPLES, &milliseconds),
            GISD_STATUS_OK);
  EXPECT_GE(milliseconds, 0.0);
}

// Signed volume enclosed by a closed mesh: positive when its triangles wind outward.
double signed_volume(const MeshArrays &mesh) {
  double six_volume = 0.0;
  for (std::size_t t = 0; t < mesh.triangle_count(); ++t) {
    const Vec a = at(mesh.xyz.data(), mesh.triangles[3 * t]);
    const Vec b = at(mesh.xyz.data(), mesh.triangles[3 * t + 1]);
    const Vec c = at(mesh.xyz.data(), mesh.triangles[3 * t + 2]);
    six_volume += a.x * (b.y * c.z - b.z * c.y) - a.y * (b.x * c.z - b.z * c.x) +
                  a.z * (b.x * c.y - b.y * c.x);
  }
  return six_volume / 6.0;
}

}  // namespace

TEST(GeneratedMeshes, IcosphereRoundTripsThroughOff) {
  const Mesh generated = icosphere(5);
  const Mesh mesh = round_trip_off(generated, "icosphere");
  ASSERT_EQ(mesh.n_vertices(), 10u * 1024u + 2u);
  const MeshArrays before = to_arrays(generated);
  const MeshArrays after = to_arrays(mesh);
  // Float-exact coordinates survive OpenMesh's float OFF reader bit for bit.
  EXPECT_EQ(before.xyz, after.xyz);
  EXPECT_EQ(before.triangles, after.triangles);
  // Inscribed polyhedron of the unit sphere: volume just below 4π/3 (0.1% at this size).
  EXPECT_NEAR(signed_volume(after), 4.0 * M_PI / 3.0, 1e-3 * 4.0 * M_PI / 3.0);
  check_mesh(after);
}

TEST(GeneratedMeshes, Torus) {
  const MeshArrays mesh = to_arrays(round_trip_off(torus(1.0, 0.3, 256, 80), "torus"));
  ASSERT_EQ(mesh.vertex_count(), 256u * 80u);
  // Volume 2π²Rr² = 1.7765; the inscribed polyhedron loses < 0.2% at this resolution.
  EXPECT_NEAR(signed_volume(mesh), 2.0 * M_PI * M_PI * 0.09, 2e-3 * 1.7765);
  check_mesh(mesh);
}

TEST(GeneratedMeshes, InputIsCopied) {
  MeshArrays mesh = to_arrays(icosphere(3));
  gisd_surface *raw = nullptr;
  ASSERT_EQ(gisd_surface_from_mesh(mesh.xyz.data(), mesh.vertex_count(), mesh.triangles.data(),
                                   mesh.triangle_count(), &raw),
            GISD_STATUS_OK)
      << gisd_last_error_message();
  SurfacePtr surface(raw);
  std::fill(mesh.xyz.begin(), mesh.xyz.end(), std::numeric_limits<double>::quiet_NaN());
  std::fill(mesh.triangles.begin(), mesh.triangles.end(), ~0u);
  gisd_params params;
  ASSERT_EQ(gisd_params_default(GISD_PRESET_GENERALIZED, &params), GISD_STATUS_OK);
  gisd_analysis *analysis = nullptr;
  ASSERT_EQ(gisd_analysis_new(surface.get(), &params, &analysis), GISD_STATUS_OK)
      << gisd_last_error_message();
  AnalysisPtr owner(analysis);
  EXPECT_EQ(gisd_analysis_run(analysis, GISD_STAGE_SAMPLES, nullptr, nullptr), GISD_STATUS_OK)
      << gisd_last_error_message();
  EXPECT_GT(gisd_analysis_sample_count(analysis), 0u);
}

TEST(GeneratedMeshes, SamplesDoNotDependOnThreadCount) {
  const MeshArrays mesh = to_arrays(icosphere(4));
  const Sampled one = sample(mesh, 1);
  const Sampled two = sample(mesh, 2);
  ASSERT_GT(one.count, 0u);
  ASSERT_EQ(one.count, two.count);
  EXPECT_TRUE(std::equal(one.xyz, one.xyz + 3 * one.count, two.xyz));
  EXPECT_TRUE(std::equal(one.normals, one.normals + 3 * one.count, two.normals));
}

class CgalMeshes : public ::testing::TestWithParam<const char *> {};

TEST_P(CgalMeshes, SampledThroughTheCApi) {
  check_mesh(to_arrays(read_mesh(cgal_data(std::string("meshes/") + GetParam()))));
}

INSTANTIATE_TEST_SUITE_P(DataSet, CgalMeshes,
                         ::testing::Values("elephant.off", "armadillo.off", "fandisk.off"),
                         [](const auto &info) {
                           std::string name = info.param;
                           return name.substr(0, name.find('.'));
                         });
