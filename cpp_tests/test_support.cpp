#include "test_support.hpp"

#include <OpenMesh/Tools/Subdivider/Uniform/LoopT.hh>
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <stdexcept>

namespace gisd_test {

namespace {

// Rounds to the nearest floats: OpenMesh's OFF reader parses coordinates as float, so only
// float-exact coordinates survive a file round trip unchanged. The floats are volatile
// because GCC 12 at -O2 -DNDEBUG drops the double → float → double round trip of the first
// two components here (its SLP vectoriser; -fno-tree-slp-vectorize also avoids it).
OpenMesh::Vec3d float_exact(double x, double y, double z) {
  const std::array<volatile float, 3> rounded = {float(x), float(y), float(z)};
  return OpenMesh::Vec3d(rounded[0], rounded[1], rounded[2]);
}

}  // namespace

MeshArrays to_arrays(const Mesh &mesh) {
  MeshArrays out;
  out.xyz.reserve(3 * mesh.n_vertices());
  for (const auto v : mesh.vertices()) {
    const auto &p = mesh.point(v);
    out.xyz.insert(out.xyz.end(), {p[0], p[1], p[2]});
  }
  out.triangles.reserve(3 * mesh.n_faces());
  for (const auto f : mesh.faces()) {
    for (const auto v : f.vertices()) {
      out.triangles.push_back(static_cast<std::uint32_t>(v.idx()));
    }
  }
  return out;
}

double surface_area(const MeshArrays &mesh) {
  double area = 0.0;
  for (std::size_t t = 0; t < mesh.triangle_count(); ++t) {
    std::array<OpenMesh::Vec3d, 3> p;
    for (int k = 0; k < 3; ++k) {
      const double *q = &mesh.xyz[3 * mesh.triangles[3 * t + k]];
      p[k] = {q[0], q[1], q[2]};
    }
    area += 0.5 * OpenMesh::cross(p[1] - p[0], p[2] - p[0]).norm();
  }
  return area;
}

Mesh icosphere(int levels) {
  const double t = (1.0 + std::sqrt(5.0)) / 2.0;
  const std::array<OpenMesh::Vec3d, 12> corners = {{
      {-1, t, 0}, {1, t, 0}, {-1, -t, 0}, {1, -t, 0}, {0, -1, t}, {0, 1, t},
      {0, -1, -t}, {0, 1, -t}, {t, 0, -1}, {t, 0, 1}, {-t, 0, -1}, {-t, 0, 1},
  }};
  // Counter-clockwise seen from outside.
  const int faces[20][3] = {
      {0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11}, {1, 5, 9}, {5, 11, 4},
      {11, 10, 2}, {10, 7, 6}, {7, 1, 8},  {3, 9, 4},  {3, 4, 2},   {3, 2, 6}, {3, 6, 8},
      {3, 8, 9},  {4, 9, 5},  {2, 4, 11},  {6, 2, 10}, {8, 6, 7},   {9, 8, 1},
  };
  Mesh mesh;
  std::vector<Mesh::VertexHandle> handles;
  for (const auto &c : corners) handles.push_back(mesh.add_vertex(c));
  for (const auto &f : faces) mesh.add_face(handles[f[0]], handles[f[1]], handles[f[2]]);

  OpenMesh::Subdivider::Uniform::LoopT<Mesh, double> loop;
  loop.attach(mesh);
  loop(levels);
  loop.detach();
  for (const auto v : mesh.vertices()) {
    const OpenMesh::Vec3d p = mesh.point(v) / mesh.point(v).norm();
    mesh.set_point(v, float_exact(p[0], p[1], p[2]));
  }
  return mesh;
}

Mesh torus(double major, double minor, int nu, int nv) {
  Mesh mesh;
  std::vector<Mesh::VertexHandle> handles;
  for (int i = 0; i < nu; ++i) {
    const double u = 2.0 * M_PI * i / nu;
    for (int j = 0; j < nv; ++j) {
      const double v = 2.0 * M_PI * j / nv;
      const double rho = major + minor * std::cos(v);
      handles.push_back(
          mesh.add_vertex(float_exact(rho * std::cos(u), rho * std::sin(u), minor * std::sin(v))));
    }
  }
  // (∂p/∂u × ∂p/∂v) points outward, so (u, v)-ordered quads are counter-clockwise.
  const auto at = [&](int i, int j) { return handles[(i % nu) * nv + (j % nv)]; };
  for (int i = 0; i < nu; ++i) {
    for (int j = 0; j < nv; ++j) {
      mesh.add_face(at(i, j), at(i + 1, j), at(i + 1, j + 1));
      mesh.add_face(at(i, j), at(i + 1, j + 1), at(i, j + 1));
    }
  }
  return mesh;
}

Mesh round_trip_off(const Mesh &mesh, const std::string &name) {
  const std::string path = ::testing::TempDir() + name + ".off";
  if (!OpenMesh::IO::write_mesh(mesh, path, OpenMesh::IO::Options::Default,
                                std::numeric_limits<float>::max_digits10)) {
    throw std::runtime_error("OpenMesh cannot write " + path);
  }
  return read_mesh(path);
}

Mesh read_mesh(const std::string &path) {
  Mesh mesh;
  if (!OpenMesh::IO::read_mesh(mesh, path)) {
    throw std::runtime_error("OpenMesh cannot read " + path);
  }
  return mesh;
}

std::string cgal_data(const std::string &relative) {
  const char *root = std::getenv("GISD_CGAL_DATA");
  if (root == nullptr || *root == '\0') {
    throw std::runtime_error(
        "GISD_CGAL_DATA is not set: run the tests through ctest, or point it at the folder "
        "filled by scripts/fetch-cgal-data.sh");
  }
  return std::string(root) + "/" + relative;
}

}  // namespace gisd_test
