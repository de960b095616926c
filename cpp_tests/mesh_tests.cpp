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

using gisd::Vec3;

double distance(const Vec3 &a, const Vec3 &b) {
  return std::sqrt((a[0] - b[0]) * (a[0] - b[0]) + (a[1] - b[1]) * (a[1] - b[1]) +
                   (a[2] - b[2]) * (a[2] - b[2]));
}

// Distance from q to the nearest of `points`, skipping index `skip`.
double nearest_distance(const Vec3 &q, const gisd::Points &points,
                        std::size_t skip = std::numeric_limits<std::size_t>::max()) {
  double best = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < points.size(); ++i) {
    if (i != skip) best = std::min(best, distance(q, points[i]));
  }
  return best;
}

// An analysis of `mesh` run up to GISD_STAGE_SAMPLES, with the parameters it got.
struct Sampled {
  gisd::Params params;
  gisd::Analysis analysis;
};

Sampled sample(const MeshArrays &mesh, uint32_t threads = 0) {
  gisd::Params params = gisd::default_params();
  params.threads = threads;
  // The surface is a temporary: the analysis keeps what it needs.
  gisd::Analysis analysis(gisd::Surface::from_mesh(mesh.xyz, mesh.triangles), params);
  analysis.run(GISD_STAGE_SAMPLES);
  return {params, std::move(analysis)};
}

// The checks every mesh gets: counts, sample spacing and density, unit normals, and the
// vertex → sample map against a brute-force nearest-sample oracle.
void check_mesh(const MeshArrays &mesh) {
  ASSERT_GT(mesh.vertex_count(), 0u);
  {
    const gisd::Surface surface = gisd::Surface::from_mesh(mesh.xyz, mesh.triangles);
    EXPECT_EQ(surface.vertex_count(), mesh.vertex_count());
    EXPECT_EQ(surface.triangle_count(), mesh.triangle_count());
  }

  const Sampled s = sample(mesh);
  const gisd::Points samples = s.analysis.sample_positions();
  const gisd::Points normals = s.analysis.sample_normals();
  const double scale = s.analysis.scale();
  ASSERT_TRUE(std::isfinite(scale) && scale > 0.0) << scale;
  EXPECT_EQ(s.analysis.sample_count(), samples.size());
  ASSERT_EQ(normals.size(), samples.size());

  const double r = s.params.sample_spacing * scale;
  const double area = surface_area(mesh);
  const double count = double(samples.size());
  EXPECT_GE(count, kMinSamplesPerArea * area / (r * r)) << "r = " << r;
  EXPECT_LE(count, kMaxSamplesPerArea * area / (r * r)) << "r = " << r;
  const double estimate = area / (kAreaPerSample * r * r);
  EXPECT_NEAR(count, estimate, kEstimateTolerance * estimate) << "r = " << r;

  for (std::size_t i = 0; i < normals.size(); ++i) {
    // f64 normalisation leaves errors near 1e-16; 1e-9 only catches unnormalised normals.
    ASSERT_NEAR(distance(normals[i], {0, 0, 0}), 1.0, 1e-9) << "sample " << i;
  }
  const std::size_t sample_stride = std::max<std::size_t>(1, samples.size() / kOracleQueries);
  for (std::size_t i = 0; i < samples.size(); i += sample_stride) {
    // Poisson-disk samples are at least r apart; 1e-9 relative for rounding only.
    ASSERT_GE(nearest_distance(samples[i], samples, i), r * (1.0 - 1e-9)) << "sample " << i;
  }

  const gisd::Span<const uint32_t> map = s.analysis.vertex_to_sample();
  ASSERT_EQ(map.size(), mesh.vertex_count());
  const gisd::Points vertices(mesh.xyz.data(), mesh.vertex_count());
  for (std::size_t v = 0; v < map.size(); ++v) {
    ASSERT_LT(map[v], samples.size()) << "vertex " << v;
    ASSERT_LE(distance(vertices[v], samples[map[v]]), kMaxVertexDistance * r) << "vertex " << v;
  }
  const std::size_t vertex_stride = std::max<std::size_t>(1, map.size() / kOracleQueries);
  for (std::size_t v = 0; v < map.size(); v += vertex_stride) {
    // The map names a nearest sample; ties may go either way (1e-12 relative).
    ASSERT_LE(distance(vertices[v], samples[map[v]]),
              nearest_distance(vertices[v], samples) * (1.0 + 1e-12))
        << "vertex " << v;
  }

  EXPECT_GE(s.analysis.stage_time(GISD_STAGE_SAMPLES), 0.0);
}

// Signed volume enclosed by a closed mesh: positive when its triangles wind outward.
double signed_volume(const MeshArrays &mesh) {
  const gisd::Points xyz(mesh.xyz.data(), mesh.vertex_count());
  double six_volume = 0.0;
  for (std::size_t t = 0; t < mesh.triangle_count(); ++t) {
    const Vec3 a = xyz[mesh.triangles[3 * t]];
    const Vec3 b = xyz[mesh.triangles[3 * t + 1]];
    const Vec3 c = xyz[mesh.triangles[3 * t + 2]];
    six_volume += a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0]) +
                  a[2] * (b[0] * c[1] - b[1] * c[0]);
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
  const gisd::Surface surface = gisd::Surface::from_mesh(mesh.xyz, mesh.triangles);
  std::fill(mesh.xyz.begin(), mesh.xyz.end(), std::numeric_limits<double>::quiet_NaN());
  std::fill(mesh.triangles.begin(), mesh.triangles.end(), ~0u);
  gisd::Analysis analysis(surface, gisd::default_params());
  analysis.run(GISD_STAGE_SAMPLES);
  EXPECT_GT(analysis.sample_count(), 0u);
}

TEST(GeneratedMeshes, SamplesDoNotDependOnThreadCount) {
  const MeshArrays mesh = to_arrays(icosphere(4));
  const Sampled one = sample(mesh, 1);
  const Sampled two = sample(mesh, 2);
  const gisd::Span<const double> xyz = one.analysis.sample_positions().flat();
  const gisd::Span<const double> normals = one.analysis.sample_normals().flat();
  ASSERT_GT(xyz.size(), 0u);
  ASSERT_EQ(xyz.size(), two.analysis.sample_positions().flat().size());
  EXPECT_TRUE(std::equal(xyz.begin(), xyz.end(), two.analysis.sample_positions().flat().begin()));
  EXPECT_TRUE(
      std::equal(normals.begin(), normals.end(), two.analysis.sample_normals().flat().begin()));
}

TEST(GeneratedMeshes, OpenMeshAdapterKeepsVerticesAndFaces) {
  const Mesh mesh = torus(1.0, 0.3, 64, 24);
  const MeshArrays arrays = to_arrays(mesh);
  const gisd::Surface adapted = gisd::surface_from_openmesh(mesh);
  EXPECT_EQ(adapted.vertex_count(), mesh.n_vertices());
  EXPECT_EQ(adapted.triangle_count(), mesh.n_faces());
  // Same input, same seed: the same samples as through the flat arrays.
  gisd::Analysis a(adapted);
  gisd::Analysis b(gisd::Surface::from_mesh(arrays.xyz, arrays.triangles));
  a.run(GISD_STAGE_SAMPLES);
  b.run(GISD_STAGE_SAMPLES);
  const gisd::Span<const double> pa = a.sample_positions().flat();
  const gisd::Span<const double> pb = b.sample_positions().flat();
  ASSERT_EQ(pa.size(), pb.size());
  EXPECT_TRUE(std::equal(pa.begin(), pa.end(), pb.begin()));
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
