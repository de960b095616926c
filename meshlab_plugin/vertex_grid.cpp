#include "vertex_grid.h"

#include <algorithm>
#include <cmath>

double pointSegmentDistance(const vcg::Point3d &p, const vcg::Point3d &a, const vcg::Point3d &b) {
  const vcg::Point3d ab = b - a;
  const double length2 = ab.SquaredNorm();
  const double t = length2 > 0.0 ? std::min(std::max(((p - a) * ab) / length2, 0.0), 1.0) : 0.0;
  return (p - (a + ab * t)).Norm();
}

VertexGrid::VertexGrid(const CMeshO &m, double cell) : mesh_(m), cell_(cell) {
  entries_.reserve(size_t(m.vn));
  for (size_t i = 0; i < m.vert.size(); ++i)
    if (!m.vert[i].IsD()) entries_.push_back({cubeOf(position(uint32_t(i))), uint32_t(i)});
  std::sort(entries_.begin(), entries_.end(), [](const Entry &x, const Entry &y) {
    return x.cube < y.cube || (x.cube == y.cube && x.vertex < y.vertex);
  });
}

VertexGrid::Cube VertexGrid::cubeOf(const vcg::Point3d &p) const {
  return {int64_t(std::floor(p[0] / cell_)), int64_t(std::floor(p[1] / cell_)),
          int64_t(std::floor(p[2] / cell_))};
}

std::vector<VertexGrid::Entry>::const_iterator VertexGrid::lowerBound(const Cube &c) const {
  return std::lower_bound(entries_.begin(), entries_.end(), c,
                          [](const Entry &e, const Cube &key) { return e.cube < key; });
}

vcg::Point3d VertexGrid::position(uint32_t vertex) const {
  const Point3m &p = mesh_.vert[vertex].cP();
  return vcg::Point3d(p[0], p[1], p[2]);
}
