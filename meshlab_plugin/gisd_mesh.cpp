#include "gisd_mesh.h"

#include <algorithm>
#include <cmath>

namespace {

/// What `progress` needs: MeshLab's callback and the number of stages of the run.
struct ProgressTarget {
  vcg::CallBackPos *cb;
  int stageCount;
};

const char *stageLabel(gisd_stage stage) {
  switch (stage) {
    case GISD_STAGE_SAMPLES:
      return "gisd: sampling";
    case GISD_STAGE_CURVATURE:
      return "gisd: curvature";
    case GISD_STAGE_FEATURES:
      return "gisd: feature lines";
    case GISD_STAGE_MATCHING:
      return "gisd: matching";
    case GISD_STAGE_SYMMETRIES:
      return "gisd: symmetries";
  }
  return "gisd";
}

/// gisd's progress callback: each stage gets an equal share of MeshLab's 0..100 bar. MeshLab
/// 2020.09 has no cancel button (its callbacks always return true), so gisd is never
/// cancelled from here.
int progress(gisd_stage stage, double fraction, void *userData) {
  const auto *target = static_cast<const ProgressTarget *>(userData);
  const int percent = int(100.0 * (int(stage) + fraction) / target->stageCount);
  target->cb(std::min(percent, 100), stageLabel(stage));
  return 0;
}

/// True when every live vertex has a finite, non-zero normal: a point cloud loaded with
/// normals. Point clouds without them get (0, 0, 0) from MeshLab; gisd then estimates them.
bool hasUsableNormals(const CMeshO &m) {
  for (const CVertexO &v : m.vert) {
    if (v.IsD()) continue;
    const Point3m &n = v.cN();
    const float squared = n.SquaredNorm();
    if (!std::isfinite(squared) || squared == 0.0f) return false;
  }
  return true;
}

}  // namespace

// C++14: the constant is odr-used (gisdVertex_.assign takes it by reference).
constexpr uint32_t GisdMeshAnalysis::NO_VERTEX;

QString GisdMeshAnalysis::lastError(gisd_status status) {
  return QString("gisd: %1: %2").arg(gisd_status_name(status), gisd_last_error_message());
}

bool GisdMeshAnalysis::run(const CMeshO &m, const gisd_params &params, gisd_stage until,
                           vcg::CallBackPos *cb, QString &error) {
  analysis_.reset();
  surface_.reset();
  gisdVertex_.assign(m.vert.size(), NO_VERTEX);

  std::vector<double> xyz;
  xyz.reserve(3 * size_t(m.vn));
  uint32_t live = 0;
  for (size_t i = 0; i < m.vert.size(); ++i) {
    const CVertexO &v = m.vert[i];
    if (v.IsD()) continue;
    gisdVertex_[i] = live++;
    for (int c = 0; c < 3; ++c) xyz.push_back(v.cP()[c]);
  }

  gisd_surface *surface = nullptr;
  gisd_status status;
  if (m.fn == 0) {
    std::vector<double> normals;
    if (hasUsableNormals(m)) {
      normals.reserve(xyz.size());
      for (const CVertexO &v : m.vert)
        if (!v.IsD())
          for (int c = 0; c < 3; ++c) normals.push_back(v.cN()[c]);
    }
    status = gisd_surface_from_points(xyz.data(), normals.empty() ? nullptr : normals.data(), live,
                                      &surface);
  } else {
    std::vector<uint32_t> triangles;
    triangles.reserve(3 * size_t(m.fn));
    const CVertexO *first = m.vert.data();
    for (const CFaceO &f : m.face) {
      if (f.IsD()) continue;
      for (int c = 0; c < 3; ++c) triangles.push_back(gisdVertex_[f.cV(c) - first]);
    }
    status =
        gisd_surface_from_mesh(xyz.data(), live, triangles.data(), triangles.size() / 3, &surface);
  }
  if (status != GISD_STATUS_OK) {
    error = lastError(status);
    return false;
  }
  surface_.reset(surface);

  gisd_analysis *analysis = nullptr;
  status = gisd_analysis_new(surface, &params, &analysis);
  if (status != GISD_STATUS_OK) {
    error = lastError(status);
    return false;
  }
  analysis_.reset(analysis);

  ProgressTarget target{cb, int(until) + 1};
  status = gisd_analysis_run(analysis, until, cb ? progress : nullptr, &target);
  if (status != GISD_STATUS_OK) {
    error = lastError(status);
    analysis_.reset();
    return false;
  }
  return true;
}
