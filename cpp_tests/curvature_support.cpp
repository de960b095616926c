#include "curvature_support.hpp"

#include <CGAL/Monge_via_jet_fitting.h>
#include <CGAL/Orthogonal_k_neighbor_search.h>
#include <CGAL/Search_traits_3.h>
#include <CGAL/Simple_cartesian.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>
#include <tuple>

namespace gisd_test {

namespace {

using Kernel = CGAL::Simple_cartesian<double>;
using Point3 = Kernel::Point_3;
using KnnSearch = CGAL::Orthogonal_k_neighbor_search<CGAL::Search_traits_3<Kernel>>;
using JetFitting = CGAL::Monge_via_jet_fitting<Kernel>;

constexpr double kCylinderRadius = 0.5;
// Points closer than this to a rim of the cylinder are not scored.
constexpr double kCylinderRimMargin = 0.25;

OpenMesh::Vec3d float_exact(const OpenMesh::Vec3d &p) {
  return {double(float(p[0])), double(float(p[1])), double(float(p[2]))};
}

// gisd's record in CGAL's k_max >= k_min convention (gisd orders by magnitude).
Principal from_gisd(const gisd_curvature &c) {
  const bool first_is_max = c.k1 >= c.k2;
  const double *d = first_is_max ? c.dir1 : c.dir2;
  return {std::max(c.k1, c.k2), std::min(c.k1, c.k2), {d[0], d[1], d[2]}};
}

// Runs the curvature stage of an analysis of `surface` and reads the vertex records.
GisdResult run_gisd(const gisd::Surface &surface, double scale, std::uint32_t threads,
                    bool vertex_samples = false, bool raw = false) {
  gisd::Params params = gisd::default_params();
  params.scale = scale;
  params.threads = threads;
  params.mesh_vertex_samples = vertex_samples ? 1 : 0;
  if (raw) params.clean_meshes = 0;
  gisd::Analysis analysis(surface, params);
  analysis.run(GISD_STAGE_CURVATURE);
  GisdResult out;
  out.scale = analysis.scale();
  out.samples = analysis.sample_count();
  out.milliseconds = analysis.stage_time(GISD_STAGE_CURVATURE);
  const gisd::Span<const gisd::Curvature> records = analysis.vertex_curvature();
  out.values.reserve(records.size());
  for (const gisd::Curvature &c : records) out.values.push_back(from_gisd(c));
  return out;
}

// Clips every value to the [1 %, 99 %] percentile range of the series.
void clip_to_percentiles(std::vector<double> &values) {
  std::vector<double> sorted = values;
  std::sort(sorted.begin(), sorted.end());
  const auto at = [&](double q) {
    return sorted[static_cast<std::size_t>(q * static_cast<double>(sorted.size() - 1))];
  };
  const double lo = at(0.01);
  const double hi = at(0.99);
  for (double &v : values) v = std::clamp(v, lo, hi);
}

}  // namespace

AnalyticShape cube_sphere(int n) {
  AnalyticShape shape;
  shape.name = "sphere";
  // Lattice points (i, j, k) in [0, n]³ on the cube's surface, shared between faces.
  std::map<std::tuple<int, int, int>, Mesh::VertexHandle> vertices;
  const auto vertex = [&](int i, int j, int k) -> Mesh::VertexHandle {
    const auto key = std::make_tuple(i, j, k);
    const auto found = vertices.find(key);
    if (found != vertices.end()) return found->second;
    // Equal-angle warp of the cube coordinates, then onto the sphere.
    const auto warp = [n](int c) { return std::tan(M_PI / 4.0 * (2.0 * c / n - 1.0)); };
    const OpenMesh::Vec3d p(warp(i), warp(j), warp(k));
    const auto handle = shape.mesh.add_vertex(float_exact(p.normalized()));
    vertices.emplace(key, handle);
    return handle;
  };
  for (int axis = 0; axis < 3; ++axis) {
    for (int side = 0; side <= n; side += n) {
      for (int a = 0; a < n; ++a) {
        for (int b = 0; b < n; ++b) {
          // Corner (a + da, b + db) of the face's cell, as a lattice point.
          const auto corner = [&](int da, int db) {
            std::array<int, 3> c{};
            c[axis] = side;
            c[(axis + 1) % 3] = a + da;
            c[(axis + 2) % 3] = b + db;
            return vertex(c[0], c[1], c[2]);
          };
          std::array<Mesh::VertexHandle, 4> quad = {corner(0, 0), corner(1, 0), corner(1, 1),
                                                    corner(0, 1)};
          // (axis+1, axis+2) is counter-clockwise seen from outside on the far side only.
          if (side == 0) std::reverse(quad.begin(), quad.end());
          shape.mesh.add_face(quad[0], quad[1], quad[2]);
          shape.mesh.add_face(quad[0], quad[2], quad[3]);
        }
      }
    }
  }
  shape.exact.resize(shape.mesh.n_vertices());
  for (const auto v : shape.mesh.vertices()) {
    // Any tangent is a principal direction of the sphere; dir_max is not compared.
    shape.exact[v.idx()] = {1.0, 1.0, {0.0, 0.0, 0.0}};
  }
  shape.scored.assign(shape.mesh.n_vertices(), true);
  return shape;
}

AnalyticShape cylinder(int nu, int nz) {
  AnalyticShape shape;
  shape.name = "cylinder";
  std::vector<Mesh::VertexHandle> handles;
  for (int j = 0; j < nz; ++j) {
    const double z = -1.0 + 2.0 * j / (nz - 1);
    for (int i = 0; i < nu; ++i) {
      const double u = 2.0 * M_PI * i / nu;
      const auto p = float_exact({kCylinderRadius * std::cos(u), kCylinderRadius * std::sin(u), z});
      handles.push_back(shape.mesh.add_vertex(p));
      shape.exact.push_back({1.0 / kCylinderRadius, 0.0, {-std::sin(u), std::cos(u), 0.0}});
      shape.scored.push_back(std::abs(p[2]) <= 1.0 - kCylinderRimMargin);
    }
  }
  // (∂p/∂u × ∂p/∂z) points outward.
  const auto at = [&](int i, int j) { return handles[j * nu + i % nu]; };
  for (int j = 0; j + 1 < nz; ++j) {
    for (int i = 0; i < nu; ++i) {
      shape.mesh.add_face(at(i, j), at(i + 1, j), at(i + 1, j + 1));
      shape.mesh.add_face(at(i, j), at(i + 1, j + 1), at(i, j + 1));
    }
  }
  return shape;
}

namespace {

constexpr double kTorusMajor = 1.0;
constexpr double kTorusMinor = 0.3;

// Exact principal curvatures of the torus R = 1, r = 0.3 at a point p on it.
Principal torus_curvature(const double *p) {
  const double rho = std::hypot(p[0], p[1]);
  // Around the tube: 1/r; along the ring: cos v / ρ with cos v = (ρ − R) / r.
  const double cos_v = (rho - kTorusMajor) / kTorusMinor;
  const double ring = cos_v / rho;
  // The tube direction: the tube's circle through p lies in the plane of z and the
  // radial direction; its tangent is (−sin v · radial, cos v).
  const double sin_v = p[2] / kTorusMinor;
  return {1.0 / kTorusMinor, ring, {-sin_v * p[0] / rho, -sin_v * p[1] / rho, cos_v}};
}

}  // namespace

AnalyticShape torus_1_03(int nu, int nv) {
  AnalyticShape shape;
  shape.name = "torus";
  shape.mesh = torus(kTorusMajor, kTorusMinor, nu, nv);
  for (const auto v : shape.mesh.vertices()) {
    const auto &p = shape.mesh.point(v);
    const double xyz[3] = {p[0], p[1], p[2]};
    shape.exact.push_back(torus_curvature(xyz));
  }
  shape.scored.assign(shape.mesh.n_vertices(), true);
  return shape;
}

AnalyticShape at_points(const AnalyticShape &shape, const std::vector<double> &xyz) {
  AnalyticShape out;
  out.name = shape.name;
  for (std::size_t i = 0; i < xyz.size() / 3; ++i) {
    const double *p = &xyz[3 * i];
    if (shape.name == "sphere") {
      out.exact.push_back({1.0, 1.0, {0.0, 0.0, 0.0}});
      out.scored.push_back(true);
    } else if (shape.name == "cylinder") {
      out.exact.push_back({1.0 / kCylinderRadius, 0.0, {-p[1], p[0], 0.0}});
      out.scored.push_back(std::abs(p[2]) <= 1.0 - kCylinderRimMargin);
    } else if (shape.name == "torus") {
      out.exact.push_back(torus_curvature(p));
      out.scored.push_back(true);
    } else {
      throw std::invalid_argument("at_points: no exact curvature for shape " + shape.name);
    }
  }
  return out;
}

std::vector<std::array<double, 3>> vertex_normals(const Mesh &input) {
  Mesh mesh = input;
  mesh.request_face_normals();
  mesh.request_vertex_normals();
  mesh.update_normals();
  std::vector<std::array<double, 3>> out;
  out.reserve(mesh.n_vertices());
  for (const auto v : mesh.vertices()) {
    const auto &n = mesh.normal(v);
    out.push_back({n[0], n[1], n[2]});
  }
  return out;
}

CgalResult cgal_jet_fitting(const std::vector<double> &xyz,
                            const std::vector<std::array<double, 3>> &normals, unsigned k) {
  const std::size_t n = xyz.size() / 3;
  std::vector<Point3> points;
  points.reserve(n);
  for (std::size_t i = 0; i < n; ++i) points.emplace_back(xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]);

  // Index of each position, to look up the normals of the neighbours the search returns.
  std::map<std::tuple<double, double, double>, std::size_t> index_of;
  for (std::size_t i = 0; i < n; ++i) index_of.emplace(std::make_tuple(points[i].x(), points[i].y(), points[i].z()), i);
  const auto dot = [&normals](std::size_t a, std::size_t b) {
    return normals[a][0] * normals[b][0] + normals[a][1] * normals[b][1] +
           normals[a][2] * normals[b][2];
  };

  CgalResult out;
  out.values.resize(n);
  out.single_sheet.assign(n, true);
  const auto start = std::chrono::steady_clock::now();
  KnnSearch::Tree tree(points.begin(), points.end());
  tree.build();
  std::vector<Point3> neighbourhood;
  neighbourhood.reserve(k);
  double radius_sum = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    // The fit is made at the first point of the range: the point itself, then the k − 1
    // others (the search's first result is the point itself, at distance 0).
    neighbourhood.clear();
    neighbourhood.push_back(points[i]);
    KnnSearch search(tree, points[i], k);
    bool skipped_self = false;
    double farthest_sq = 0.0;
    for (const auto &[p, distance_sq] : search) {
      farthest_sq = std::max(farthest_sq, distance_sq);
      if (!skipped_self && distance_sq == 0.0) {
        skipped_self = true;
        continue;
      }
      if (neighbourhood.size() < k) neighbourhood.push_back(p);
    }
    radius_sum += std::sqrt(farthest_sq);
    JetFitting fitting;
    auto form = fitting(neighbourhood.begin(), neighbourhood.end(), 2, 2);
    // Oriented by the inward normal, CGAL's Monge coefficients take gisd's sign (+1/R on
    // a sphere with outward normals).
    const auto &nv = normals[i];
    form.comply_wrt_given_normal(Kernel::Vector_3(-nv[0], -nv[1], -nv[2]));
    const auto d = form.maximal_principal_direction();
    out.values[i] = {form.principal_curvatures(0), form.principal_curvatures(1),
                     {d.x(), d.y(), d.z()}};
  }
  out.milliseconds =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  out.mean_radius = radius_sum / static_cast<double>(n);
  // Outside the timing: the same neighbourhoods again, for the single-sheet flags.
  for (std::size_t i = 0; i < n; ++i) {
    KnnSearch search(tree, points[i], k);
    for (const auto &[p, distance_sq] : search) {
      const std::size_t j = index_of.at(std::make_tuple(p.x(), p.y(), p.z()));
      if (dot(i, j) <= 0.0) out.single_sheet[i] = false;
    }
  }
  return out;
}

GisdResult gisd_mesh_curvature(const MeshArrays &mesh, double scale, std::uint32_t threads,
                               bool vertex_samples, bool raw) {
  return run_gisd(gisd::Surface::from_mesh(mesh.xyz, mesh.triangles), scale, threads,
                  vertex_samples, raw);
}

GisdResult gisd_cloud_curvature(const std::vector<double> &xyz,
                                const std::vector<std::array<double, 3>> &normals,
                                double scale, std::uint32_t threads) {
  const gisd::Span<const double> flat_normals(normals.front().data(), 3 * normals.size());
  return run_gisd(gisd::Surface::from_points(xyz, flat_normals), scale, threads);
}

SamplePoints gisd_mesh_samples(const MeshArrays &mesh, double scale) {
  gisd::Params params = gisd::default_params();
  params.scale = scale;
  params.mesh_vertex_samples = 0;
  gisd::Analysis analysis(gisd::Surface::from_mesh(mesh.xyz, mesh.triangles), params);
  analysis.run(GISD_STAGE_SAMPLES);
  const gisd::Points positions = analysis.sample_positions();
  const gisd::Points normals = analysis.sample_normals();
  SamplePoints out;
  const gisd::Span<const double> flat = positions.flat();
  out.xyz.assign(flat.begin(), flat.end());
  for (std::size_t i = 0; i < normals.size(); ++i) {
    const gisd::Vec3 n = normals[i];
    out.normals.push_back({n[0], n[1], n[2]});
  }
  return out;
}

MeanError mean_error(const AnalyticShape &shape, const std::vector<Principal> &values) {
  MeanError sum;
  std::size_t count = 0;
  for (std::size_t i = 0; i < values.size(); ++i) {
    if (!shape.scored[i]) continue;
    sum.k_max += std::abs(values[i].k_max - shape.exact[i].k_max);
    sum.k_min += std::abs(values[i].k_min - shape.exact[i].k_min);
    ++count;
  }
  return {sum.k_max / static_cast<double>(count), sum.k_min / static_cast<double>(count)};
}

double clipped_pearson(std::vector<double> a, std::vector<double> b) {
  clip_to_percentiles(a);
  clip_to_percentiles(b);
  const double n = static_cast<double>(a.size());
  double mean_a = 0.0, mean_b = 0.0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    mean_a += a[i] / n;
    mean_b += b[i] / n;
  }
  double ab = 0.0, aa = 0.0, bb = 0.0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    ab += (a[i] - mean_a) * (b[i] - mean_b);
    aa += (a[i] - mean_a) * (a[i] - mean_a);
    bb += (b[i] - mean_b) * (b[i] - mean_b);
  }
  return ab / std::sqrt(aa * bb);
}

double median_direction_angle(const std::vector<Principal> &reference,
                              const std::vector<Principal> &other) {
  std::vector<double> anisotropy;
  for (const auto &r : reference) anisotropy.push_back(r.k_max - r.k_min);
  std::vector<double> sorted = anisotropy;
  std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
  const double threshold = sorted[sorted.size() / 2];
  std::vector<double> angles;
  for (std::size_t i = 0; i < reference.size(); ++i) {
    if (anisotropy[i] < threshold) continue;
    const auto &a = reference[i].dir_max;
    const auto &b = other[i].dir_max;
    const double dot = std::abs(a[0] * b[0] + a[1] * b[1] + a[2] * b[2]);
    const double norms = std::sqrt((a[0] * a[0] + a[1] * a[1] + a[2] * a[2]) *
                                   (b[0] * b[0] + b[1] * b[1] + b[2] * b[2]));
    angles.push_back(std::acos(std::min(1.0, dot / norms)) * 180.0 / M_PI);
  }
  std::nth_element(angles.begin(), angles.begin() + angles.size() / 2, angles.end());
  return angles[angles.size() / 2];
}

}  // namespace gisd_test
