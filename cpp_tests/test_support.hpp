// Shared pieces of the C++ tests: an OpenMesh mesh type, conversion to the flat arrays the
// C API takes, generated test meshes and CGAL data paths. gisd itself comes through gisd.hpp
// (with its OpenMesh adapter), which also owns the handles of the C API tests.
#pragma once

#include <OpenMesh/Core/IO/MeshIO.hh>
#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>

#define GISD_WITH_OPENMESH
#include <gisd.hpp>

#include <cstdint>
#include <string>
#include <vector>

namespace gisd_test {

struct MeshTraits : OpenMesh::DefaultTraits {
  using Point = OpenMesh::Vec3d;
  using Normal = OpenMesh::Vec3d;
};
using Mesh = OpenMesh::TriMesh_ArrayKernelT<MeshTraits>;

// A triangle mesh as the C API takes it: #V×3 coordinates, #T×3 vertex indices.
struct MeshArrays {
  std::vector<double> xyz;
  std::vector<std::uint32_t> triangles;

  std::size_t vertex_count() const { return xyz.size() / 3; }
  std::size_t triangle_count() const { return triangles.size() / 3; }
};

// Flattens an OpenMesh triangle mesh (vertex order kept, faces' winding kept).
MeshArrays to_arrays(const Mesh &mesh);

// Total area of the triangles.
double surface_area(const MeshArrays &mesh);

// Unit sphere: an icosahedron refined by `levels` Loop subdivisions (10·4^levels + 2
// vertices), projected onto the sphere, with float32-exact coordinates.
Mesh icosphere(int levels);

// Torus around the z axis with tube centre radius `major` and tube radius `minor`, on a
// regular nu × nv parameter grid, with float32-exact coordinates.
Mesh torus(double major, double minor, int nu, int nv);

// Writes `mesh` as OFF into the test's temporary folder and reads it back, so the test
// sees exactly what a file-based host would.
Mesh round_trip_off(const Mesh &mesh, const std::string &name);

// Reads a mesh file; fails the calling test (gtest fatal failure) when it cannot.
Mesh read_mesh(const std::string &path);

// Path of a file of CGAL's data set, e.g. cgal_data("meshes/elephant.off"). The folder
// comes from the GISD_CGAL_DATA environment variable (set by ctest).
std::string cgal_data(const std::string &relative);

}  // namespace gisd_test
