// Shared pieces of the curvature comparison test and benchmark: analytic meshes with their
// exact principal curvatures, CGAL's degree-2 jet fitting on k nearest vertices, gisd's
// curvature through the C API, and the statistics comparing them.
//
// Every principal pair is written in CGAL's convention, k_max >= k_min, with gisd's sign:
// positive where the surface bends away from its outward normal (+1/R on a sphere).
#pragma once

#include "test_support.hpp"

#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace gisd_test {

// Principal curvatures (k_max >= k_min) and the unit direction of k_max at one point.
struct Principal {
  double k_max = 0.0;
  double k_min = 0.0;
  std::array<double, 3> dir_max{};
};

// A generated mesh with its exact curvature at every vertex; only the vertices flagged
// `scored` (away from rims) enter the error statistics.
struct AnalyticShape {
  std::string name;
  Mesh mesh;
  std::vector<Principal> exact;
  std::vector<bool> scored;
};

// Unit sphere from a cube whose faces carry n × n equal-angle grids (6n² + 2 vertices),
// float32-exact coordinates.
AnalyticShape cube_sphere(int n);
// Open cylinder of radius 0.5 along z, z in [-1, 1], nu vertices around, nz rows; vertices
// closer than 0.25 to a rim are not scored.
AnalyticShape cylinder(int nu, int nz);
// Torus R = 1, r = 0.3 on an nu × nv grid (gisd_test::torus).
AnalyticShape torus_1_03(int nu, int nv);

// The exact curvature (and scoring) of `shape` (sphere, cylinder or torus above) at other
// points `xyz` on it, e.g. its samples.
AnalyticShape at_points(const AnalyticShape &shape, const std::vector<double> &xyz);

// Unit outward vertex normals (area-weighted face normals, OpenMesh).
std::vector<std::array<double, 3>> vertex_normals(const Mesh &mesh);

// Result of CGAL's jet fitting at every point.
struct CgalResult {
  std::vector<Principal> values;
  // Mean distance from a point to its k-th nearest point (itself being the first).
  double mean_radius = 0.0;
  // Per point: every one of its k nearest points has a normal within 90° of its own, so
  // the neighbourhood is one sheet over the fitted plane, as the Monge form assumes (not
  // both sides of a thin part).
  std::vector<bool> single_sheet;
  // Wall time of the k-d tree, the k-NN queries and the fits, milliseconds.
  double milliseconds = 0.0;
};

// CGAL::Monge_via_jet_fitting, jet degree 2, Monge degree 2, at every point, on its k
// nearest points (itself included) found with CGAL's Orthogonal_k_neighbor_search; the Monge
// form is oriented by `normals` (outward). Single-threaded.
CgalResult cgal_jet_fitting(const std::vector<double> &xyz,
                            const std::vector<std::array<double, 3>> &normals, unsigned k);

// Result of gisd's curvature stage at every caller vertex.
struct GisdResult {
  std::vector<Principal> values;
  // ε used (model units) and the number of samples.
  double scale = 0.0;
  std::size_t samples = 0;
  // gisd_analysis_stage_time of GISD_STAGE_CURVATURE, milliseconds.
  double milliseconds = 0.0;
};

// gisd on a mesh: ε = `scale` (0 = automatic), `threads` workers (0 = all cores), the
// vertices as the first Poisson-disk candidates when `vertex_samples`
// (gisd_params.mesh_vertex_samples), the mesh never cleaned (clean_meshes = 0: the raw
// vertices, as CGAL sees them) when `raw`, else cleaned when it measures noisy (default).
GisdResult gisd_mesh_curvature(const MeshArrays &mesh, double scale, std::uint32_t threads,
                               bool vertex_samples, bool raw = false);
// gisd on a point cloud with the given outward normals.
GisdResult gisd_cloud_curvature(const std::vector<double> &xyz,
                                const std::vector<std::array<double, 3>> &normals,
                                double scale, std::uint32_t threads);

// gisd's Poisson-disk samples of a mesh at ε = `scale` (positions and unit normals) from the
// area-weighted rounds only (mesh_vertex_samples = 0): irregular points, none at a vertex.
struct SamplePoints {
  std::vector<double> xyz;
  std::vector<std::array<double, 3>> normals;
};
SamplePoints gisd_mesh_samples(const MeshArrays &mesh, double scale);

// Mean |k_max − exact| and |k_min − exact| over the scored vertices.
struct MeanError {
  double k_max = 0.0;
  double k_min = 0.0;
};
MeanError mean_error(const AnalyticShape &shape, const std::vector<Principal> &values);

// Pearson correlation of a and b after clipping each to its own 1–99 % percentile range.
double clipped_pearson(std::vector<double> a, std::vector<double> b);

// Median angle in degrees between the k_max directions (modulo sign) over the points whose
// reference anisotropy |k_max − k_min| is in the top half.
double median_direction_angle(const std::vector<Principal> &reference,
                              const std::vector<Principal> &other);

}  // namespace gisd_test
