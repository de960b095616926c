// The bridge between a MeshLab mesh and gisd's C API: hands a CMeshO to gisd, runs the
// pipeline with MeshLab's progress callback, and maps results back to MeshLab's vertices.
#ifndef GISD_MESHLAB_GISD_MESH_H
#define GISD_MESHLAB_GISD_MESH_H

#include <common/ml_mesh_type.h>
#include <gisd.h>
#include <wrap/callback.h>

#include <QString>
#include <cstdint>
#include <memory>
#include <vector>

/// One gisd analysis of a MeshLab mesh. Deleted vertices and faces are left out of what gisd
/// sees; `gisdVertex` maps MeshLab's vertex indices to gisd's.
class GisdMeshAnalysis {
 public:
  /// Marks a MeshLab vertex that gisd does not see (a deleted one).
  static constexpr uint32_t NO_VERTEX = UINT32_MAX;

  /// Copies `m` into gisd (a triangle mesh, or a point cloud when `m` has no faces) and runs
  /// every stage up to `until`, reporting progress through `cb` (may be null).
  /// Returns false and sets `error` to gisd's message when anything fails.
  bool run(const CMeshO &m, const gisd_params &params, gisd_stage until, vcg::CallBackPos *cb,
           QString &error);

  /// The analysis after a successful `run`.
  const gisd_analysis *analysis() const { return analysis_.get(); }

  /// gisd's index of MeshLab vertex `i` (NO_VERTEX for a deleted vertex).
  uint32_t gisdVertex(size_t i) const { return gisdVertex_[i]; }

  /// The last gisd error as a message for MeshLab: "gisd: <status>: <reason>".
  static QString lastError(gisd_status status);

 private:
  struct SurfaceDeleter {
    void operator()(gisd_surface *s) const { gisd_surface_free(s); }
  };
  struct AnalysisDeleter {
    void operator()(gisd_analysis *a) const { gisd_analysis_free(a); }
  };

  std::unique_ptr<gisd_surface, SurfaceDeleter> surface_;
  std::unique_ptr<gisd_analysis, AnalysisDeleter> analysis_;
  std::vector<uint32_t> gisdVertex_;
};

#endif
