// gisd.hpp, the C++ layer: errors become gisd::Error with the C status and the library's
// message, progress callables cancel and their exceptions come back out of run(), handles
// move, and the views agree with the C arrays they wrap.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "test_support.hpp"

using namespace gisd_test;

namespace {

// Runs `f`, which must throw gisd::Error; returns it.
template <class F>
gisd::Error error_of(F &&f) {
  try {
    f();
  } catch (const gisd::Error &e) {
    return e;
  }
  ADD_FAILURE() << "no gisd::Error thrown";
  return gisd::Error(GISD_STATUS_OK, "");
}

}  // namespace

TEST(Wrapper, ErrorsCarryStatusAndMessage) {
  std::vector<double> xyz = to_arrays(icosphere(1)).xyz;
  xyz[4] = std::numeric_limits<double>::quiet_NaN();
  const gisd::Error nan = error_of([&] { gisd::Surface::from_points(xyz); });
  EXPECT_EQ(nan.status(), GISD_STATUS_INVALID_GEOMETRY);
  EXPECT_NE(std::string(nan.what()).find("gisd_surface_from_points"), std::string::npos)
      << nan.what();

  const gisd::Error shape = error_of([] { gisd::Surface::from_points(std::vector<double>(10)); });
  EXPECT_EQ(shape.status(), GISD_STATUS_INVALID_ARGUMENT);

  const gisd::Error preset = error_of([] { gisd::default_params(static_cast<gisd::Preset>(9)); });
  EXPECT_EQ(preset.status(), GISD_STATUS_INVALID_ARGUMENT);

  gisd::Params params = gisd::default_params();
  params.scale = -1.0;
  const gisd::Surface sphere = gisd::surface_from_openmesh(icosphere(2));
  const gisd::Error scale = error_of([&] { gisd::Analysis(sphere, params); });
  EXPECT_NE(std::string(scale.what()).find("scale"), std::string::npos) << scale.what();

  gisd::Analysis analysis(sphere);
  const gisd::Error early = error_of([&] { analysis.vertex_curvature(); });
  EXPECT_EQ(early.status(), GISD_STATUS_NOT_READY);
  EXPECT_EQ(error_of([&] { analysis.stage_time(GISD_STAGE_SAMPLES); }).status(),
            GISD_STATUS_NOT_READY);
}

TEST(Wrapper, ProgressCallablesCancelAndRethrow) {
  const gisd::Surface sphere = gisd::surface_from_openmesh(icosphere(3));
  gisd::Analysis analysis(sphere);
  int calls = 0;
  const gisd::Error cancelled = error_of([&] {
    analysis.run(GISD_STAGE_CURVATURE, [&](gisd::Stage stage, double) {
      ++calls;
      return stage == GISD_STAGE_CURVATURE;
    });
  });
  EXPECT_EQ(cancelled.status(), GISD_STATUS_CANCELLED);
  EXPECT_GT(calls, 0);
  // The samples stage finished before the cancellation.
  EXPECT_GT(analysis.sample_count(), 0u);

  struct Stop {};
  EXPECT_THROW(
      analysis.run(GISD_STAGE_CURVATURE, [](gisd::Stage, double) -> bool { throw Stop{}; }), Stop);
  EXPECT_EQ(error_of([&] { analysis.vertex_curvature(); }).status(), GISD_STATUS_NOT_READY);

  double last = -1.0;
  analysis.run(GISD_STAGE_CURVATURE, [&](gisd::Stage, double fraction) { last = fraction; });
  EXPECT_EQ(last, 1.0);
  EXPECT_EQ(analysis.vertex_curvature().size(), sphere.vertex_count());
}

TEST(Wrapper, MovedAnalysisKeepsItsViews) {
  gisd::Analysis first(gisd::surface_from_openmesh(icosphere(2)));
  first.run(GISD_STAGE_CURVATURE);
  const gisd::Span<const gisd::Curvature> view = first.vertex_curvature();
  const gisd::Analysis second = std::move(first);
  EXPECT_EQ(first.get(), nullptr);  // NOLINT(bugprone-use-after-move): documented state
  EXPECT_EQ(second.vertex_curvature().data(), view.data());
  EXPECT_THROW(view.at(view.size()), std::out_of_range);
  EXPECT_THROW(view.subspan(1, view.size()), std::out_of_range);
  EXPECT_EQ(view.subspan(1, view.size() - 1).size(), view.size() - 1);
}

TEST(Wrapper, PolylinesJoinTheirEdgesVertices) {
  gisd::Analysis analysis(gisd::surface_from_openmesh(read_mesh(cgal_data("meshes/fandisk.off"))));
  analysis.run(GISD_STAGE_FEATURES);
  const gisd::Span<const gisd::FeatureVertex> vertices = analysis.feature_vertices();
  const gisd::Span<const gisd::FeatureEdge> edges = analysis.feature_edges();
  ASSERT_FALSE(edges.empty()) << "fandisk has crease lines";
  std::size_t points = 0;
  for (const gisd::FeatureEdge &e : edges) {
    const gisd::Points line = analysis.polyline(e);
    ASSERT_GE(line.size(), 2u);
    points += line.size();
    for (int k = 0; k < 3; ++k) {
      // The polyline starts and ends exactly at the vertices (copied, not recomputed).
      EXPECT_EQ(line[0][k], vertices.at(e.from).position[k]);
      EXPECT_EQ(line[line.size() - 1][k], vertices.at(e.to).position[k]);
    }
  }
  EXPECT_EQ(points, analysis.feature_polylines().size());
}

TEST(Wrapper, SymmetryAccessorsReportTheirErrors) {
  // A sphere has no crease lines, so the pipeline runs through quickly and finds nothing:
  // every per-symmetry call is then out of range.
  gisd::Analysis analysis(gisd::surface_from_openmesh(icosphere(2)));
  const std::vector<double> origin = {0.0, 0.0, 0.0};
  EXPECT_EQ(error_of([&] { analysis.symmetry_score(0); }).status(), GISD_STATUS_NOT_READY);
  EXPECT_EQ(error_of([&] { analysis.instance(0, 0); }).status(), GISD_STATUS_NOT_READY);
  EXPECT_EQ(error_of([&] { analysis.instance_deform(0, 0, origin); }).status(),
            GISD_STATUS_NOT_READY);
  EXPECT_EQ(error_of([&] { analysis.match_instance(0, 0); }).status(), GISD_STATUS_NOT_READY);

  analysis.run(GISD_STAGE_SYMMETRIES);
  EXPECT_EQ(analysis.match_set_count(), 0u);
  EXPECT_EQ(analysis.symmetry_count(), 0u);
  EXPECT_EQ(analysis.instance_count(0), 0u);
  EXPECT_EQ(analysis.match_instance_count(0), 0u);
  EXPECT_EQ(error_of([&] { analysis.symmetry_score(0); }).status(), GISD_STATUS_INVALID_ARGUMENT);
  EXPECT_EQ(error_of([&] { analysis.instance(0, 0); }).status(), GISD_STATUS_INVALID_ARGUMENT);
  EXPECT_EQ(error_of([&] { analysis.instance_vertices(0, 0); }).status(),
            GISD_STATUS_INVALID_ARGUMENT);
  EXPECT_EQ(error_of([&] { analysis.instance_deform(0, 0, origin); }).status(),
            GISD_STATUS_INVALID_ARGUMENT);
  EXPECT_EQ(error_of([&] { analysis.match_vertices(0, 0); }).status(),
            GISD_STATUS_INVALID_ARGUMENT);
  EXPECT_EQ(error_of([&] { analysis.match_edges(0, 0); }).status(), GISD_STATUS_INVALID_ARGUMENT);
  // The shape check happens on the C++ side, before the C call.
  const gisd::Error shape =
      error_of([&] { analysis.instance_deform(0, 0, std::vector<double>(4)); });
  EXPECT_NE(std::string(shape.what()).find("% 3"), std::string::npos) << shape.what();
}

TEST(Wrapper, SymmetryViewsOfAPointCloud) {
  // Two copies of b9 (a point cloud of 22 300 points), the second moved along x by twice
  // its width, have one dense symmetry at the automatic scale (one b9 alone maps onto
  // itself as a whole, which the dense stage does not report).
  MeshArrays b9 = to_arrays(read_mesh(cgal_data("meshes/b9.ply")));
  double lo = b9.xyz[0], hi = b9.xyz[0];
  for (std::size_t i = 0; i < b9.xyz.size(); i += 3) {
    lo = std::min(lo, b9.xyz[i]);
    hi = std::max(hi, b9.xyz[i]);
  }
  const std::size_t single = b9.xyz.size();
  for (std::size_t i = 0; i < single; i += 3) {
    b9.xyz.insert(b9.xyz.end(), {b9.xyz[i] + 2.0 * (hi - lo), b9.xyz[i + 1], b9.xyz[i + 2]});
  }
  gisd::Analysis analysis(gisd::Surface::from_points(b9.xyz));
  analysis.run(GISD_STAGE_SYMMETRIES);
  ASSERT_GE(analysis.symmetry_count(), 1u);
  const std::size_t n = b9.xyz.size() / 3;
  const double eps = analysis.scale();
  EXPECT_GT(analysis.symmetry_score(0), 0.0);
  ASSERT_GE(analysis.instance_count(0), 2u);
  EXPECT_EQ(analysis.instance(0, 0).residual, 0.0);
  std::vector<bool> taken(n, false);
  for (std::size_t i = 0; i < analysis.instance_count(0); ++i) {
    const gisd::Span<const std::uint32_t> vertices = analysis.instance_vertices(0, i);
    ASSERT_FALSE(vertices.empty());
    EXPECT_GE(analysis.instance(0, i).residual, 0.0);
    for (std::size_t k = 0; k < vertices.size(); ++k) {
      ASSERT_LT(vertices[k], n);
      if (k > 0) {
        EXPECT_LT(vertices[k - 1], vertices[k]) << "ascending";
      }
      EXPECT_FALSE(taken[vertices[k]]) << "the instances of one symmetry are disjoint";
      taken[vertices[k]] = true;
    }
  }
  // Instance 0's deformation is the identity; instance 1's takes the urshape (instance 0's
  // points) onto instance 1: their median distance to its nearest point is below ε
  // (measured 0.23 ε: about half the point spacing plus the residual).
  std::vector<double> urshape;
  for (const std::uint32_t v : analysis.instance_vertices(0, 0)) {
    urshape.insert(urshape.end(), {b9.xyz[3 * v], b9.xyz[3 * v + 1], b9.xyz[3 * v + 2]});
  }
  EXPECT_EQ(analysis.instance_deform(0, 0, urshape), urshape);
  const std::vector<double> mapped = analysis.instance_deform(0, 1, urshape);
  const gisd::Span<const std::uint32_t> target = analysis.instance_vertices(0, 1);
  std::vector<double> gaps;
  for (std::size_t p = 0; p < mapped.size(); p += 3) {
    double best = std::numeric_limits<double>::infinity();
    for (const std::uint32_t v : target) {
      double d = 0.0;
      for (int k = 0; k < 3; ++k) d += std::pow(mapped[p + k] - b9.xyz[3 * v + k], 2);
      best = std::min(best, d);
    }
    gaps.push_back(std::sqrt(best));
  }
  std::nth_element(gaps.begin(), gaps.begin() + gaps.size() / 2, gaps.end());
  EXPECT_LT(gaps[gaps.size() / 2], eps);
}
