// A uniform grid over a MeshLab mesh's live vertices, for "which vertices are within r of
// this segment" queries (the feature-lines filter marks the vertices along gisd's lines).
#ifndef GISD_MESHLAB_VERTEX_GRID_H
#define GISD_MESHLAB_VERTEX_GRID_H

#include <common/ml_mesh_type.h>

#include <array>
#include <cstdint>
#include <vector>

/// Distance from `p` to the segment [`a`, `b`] (a point when `a` == `b`).
double pointSegmentDistance(const vcg::Point3d &p, const vcg::Point3d &a, const vcg::Point3d &b);

/// Live vertices of a mesh bucketed into cubes of side `cell`, sorted by cube.
class VertexGrid {
 public:
  /// Buckets the live vertices of `m` (which must outlive the grid); `cell` > 0, in model
  /// units.
  VertexGrid(const CMeshO &m, double cell);

  /// Calls `visit(i)` for the index `i` into `m.vert` of every live vertex within `radius`
  /// of the segment [`a`, `b`] (each vertex once per call).
  template <class Visit>
  void forEachNearSegment(const vcg::Point3d &a, const vcg::Point3d &b, double radius,
                          Visit &&visit) const {
    const Cube lo =
        cubeOf(vcg::Point3d(std::min(a[0], b[0]) - radius, std::min(a[1], b[1]) - radius,
                            std::min(a[2], b[2]) - radius));
    const Cube hi =
        cubeOf(vcg::Point3d(std::max(a[0], b[0]) + radius, std::max(a[1], b[1]) + radius,
                            std::max(a[2], b[2]) + radius));
    Cube c;
    for (c[0] = lo[0]; c[0] <= hi[0]; ++c[0])
      for (c[1] = lo[1]; c[1] <= hi[1]; ++c[1])
        for (c[2] = lo[2]; c[2] <= hi[2]; ++c[2])
          for (auto e = lowerBound(c); e != entries_.end() && e->cube == c; ++e)
            if (pointSegmentDistance(position(e->vertex), a, b) <= radius) visit(e->vertex);
  }

 private:
  using Cube = std::array<int64_t, 3>;
  struct Entry {
    Cube cube;
    uint32_t vertex;
  };

  Cube cubeOf(const vcg::Point3d &p) const;
  std::vector<Entry>::const_iterator lowerBound(const Cube &c) const;
  vcg::Point3d position(uint32_t vertex) const;

  const CMeshO &mesh_;
  double cell_;
  std::vector<Entry> entries_;
};

#endif
