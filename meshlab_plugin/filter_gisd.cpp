#include "filter_gisd.h"

#include <vcg/complex/algorithms/stat.h>
#include <vcg/complex/algorithms/update/color.h>
#include <vcg/complex/algorithms/update/selection.h>

#include <algorithm>
#include <exception>

#include "feature_style.h"
#include "gisd_mesh.h"
#include "symmetry_style.h"
#include "vertex_grid.h"

namespace {

/// The three presets, in the order of the "preset" enum parameter (= gisd_preset values).
const QStringList presetNames{"generalized", "isometric", "intrinsic"};

/// What the curvature filter writes into the vertex quality, in the order of its enum.
enum QualityField { Q_K1, Q_K2, Q_GAUSSIAN, Q_CREASE };
const QStringList qualityNames{"k1 (largest |curvature|)", "k2", "Gaussian curvature K",
                               "crease measure"};

/// "preset default, ..." (or the one value when all presets agree) for the tool tips of
/// preset-dependent parameters.
template <class Field>
QString presetDefaults(Field field) {
  QStringList parts;
  QSet<QString> values;
  for (int p = 0; p < presetNames.size(); ++p) {
    gisd_params params;
    gisd_params_default(gisd_preset(p), &params);
    const QString value = QString::number(field(params));
    values << value;
    parts << QString("%1 %2").arg(presetNames[p], value);
  }
  return values.size() == 1 ? *values.begin() : parts.join(", ");
}

/// A RichFloat whose 0 stands for the chosen preset's default.
RichFloat presetFloat(const QString &name, const QString &label, const QString &help,
                      double gisd_params::*field) {
  return RichFloat(
      name, 0.0f, label,
      help + QString(" 0 = the preset's default (%1).")
                 .arg(presetDefaults([field](const gisd_params &p) { return p.*field; })));
}

/// Sets `field` from parameter `name` unless that is 0 (the preset's default).
void overrideField(const RichParameterList &parameters, const char *name, double &field) {
  const float value = parameters.getFloat(name);
  if (value != 0.0f) field = value;
}

/// The crease threshold parameter of the feature-lines and symmetry filters.
RichFloat creaseThreshold() {
  return presetFloat("creaseThreshold", "Crease threshold",
                     "Samples whose crease measure exceeds this are line candidates "
                     "(dimensionless).",
                     &gisd_params::crease_threshold);
}

/// Largest line half-width, in ε (wider bands select most of any model anyway).
constexpr float maxLineWidth = 10.0f;

vcg::Point3d toPoint(const double xyz[3]) { return vcg::Point3d(xyz[0], xyz[1], xyz[2]); }

Point3m toPoint3m(const double xyz[3]) {
  return Point3m(Scalarm(xyz[0]), Scalarm(xyz[1]), Scalarm(xyz[2]));
}

vcg::Color4b toColor(feature_style::Rgb c) { return vcg::Color4b(c.r, c.g, c.b, 255); }

}  // namespace

FilterGisdPlugin::FilterGisdPlugin() {
  typeList << FP_CURVATURE << FP_FEATURE_LINES << FP_DETECT_SYMMETRIES;
  for (FilterIDType id : types()) actionList << new QAction(filterName(id), this);
}

QString FilterGisdPlugin::pluginName() const { return "FilterGisd"; }

QString FilterGisdPlugin::filterName(FilterIDType filter) const {
  switch (filter) {
    case FP_CURVATURE:
      return "gisd: principal curvature (MLS)";
    case FP_FEATURE_LINES:
      return "gisd: feature lines";
    case FP_DETECT_SYMMETRIES:
      return "gisd: detect symmetries";
  }
  return QString();
}

QString FilterGisdPlugin::filterInfo(FilterIDType filter) const {
  const QString reference =
      "<br><br>gisd %1. See:<br><i>A. Berner et al.</i><br>"
      "<b>\"Generalized Intrinsic Symmetry Detection\"</b>.";
  switch (filter) {
    case FP_CURVATURE:
      return QString(
                 "Principal curvatures and directions of every vertex from gisd's moving "
                 "least squares fit at scale &epsilon;. The vertex quality becomes "
                 "k1, k2, the Gaussian curvature K (1/units, 1/units&sup2;) or the "
                 "dimensionless crease measure; the principal directions and curvatures go "
                 "into MeshLab's per-vertex curvature fields (shown by the \"Show Curvature\" "
                 "decoration). Works on meshes and point clouds.") +
             reference.arg(gisd_version());
    case FP_FEATURE_LINES:
      return QString(
                 "gisd's feature graph: crease lines (ridges and valleys) with their "
                 "crossings and dead ends, or Gaussian-curvature peaks for the intrinsic "
                 "preset. Vertices within the line half-width of a crease line are "
                 "selected and coloured red, the rest grey; around each graph vertex the "
                 "mesh is coloured by its kind: crossing blue, dead end green, elliptic "
                 "peak orange, hyperbolic peak purple.") +
             reference.arg(gisd_version());
    case FP_DETECT_SYMMETRIES:
      return QString(
                 "gisd's dense symmetry detection: the feature graph is matched against "
                 "itself, and each set of matching parts grown into regions by deformable "
                 "alignment. Every instance gets its own colour (grey: in no instance); the "
                 "per-vertex float attributes gisd_symmetry and gisd_instance hold the "
                 "vertex's set and instance (-1 for none; where sets overlap, the better "
                 "one wins). The log lists each set's instances, score, mirrored instances "
                 "and alignment residuals.") +
             reference.arg(gisd_version());
  }
  return QString();
}

FilterGisdPlugin::FilterClass FilterGisdPlugin::getClass(QAction *action) {
  switch (ID(action)) {
    case FP_CURVATURE:
      return FilterClass(Normal | Quality | VertexColoring);
    case FP_FEATURE_LINES:
      return FilterClass(Selection | VertexColoring);
    case FP_DETECT_SYMMETRIES:
      return VertexColoring;
  }
  return Generic;
}

MeshFilterInterface::FILTER_ARITY FilterGisdPlugin::filterArity(QAction *) const {
  return SINGLE_MESH;
}

int FilterGisdPlugin::getPreConditions(QAction *) const { return MeshModel::MM_NONE; }

int FilterGisdPlugin::postCondition(QAction *action) const {
  switch (ID(action)) {
    case FP_CURVATURE:
      return MeshModel::MM_VERTQUALITY | MeshModel::MM_VERTCURVDIR | MeshModel::MM_VERTCOLOR;
    case FP_FEATURE_LINES:
      return MeshModel::MM_VERTFLAGSELECT | MeshModel::MM_VERTCOLOR;
    case FP_DETECT_SYMMETRIES:
      return MeshModel::MM_VERTCOLOR;
  }
  return MeshModel::MM_NONE;
}

void FilterGisdPlugin::initParameterSet(QAction *action, MeshModel &,
                                        RichParameterList &parameters) {
  parameters.addParam(RichEnum("preset", GISD_PRESET_GENERALIZED, presetNames, "Preset",
                               "gisd's parameter preset: generalized (crease lines, coarse "
                               "tolerances), isometric (crease lines, strict) or intrinsic "
                               "(Gaussian-curvature peaks)."));
  parameters.addParam(RichFloat("scale", 0.0f, "Scale \xce\xb5 (model units)",
                                "The analysis scale \xce\xb5 in model units; 0 = automatic "
                                "(twice the median edge length, or density spacing of a point "
                                "cloud; for the symmetry filters raised to keep about 150000 "
                                "samples at most)."));
  parameters.addParam(RichInt("seed", 0, "Random seed",
                              "Seed of gisd's random choices (sampling); equal seeds give "
                              "equal results. At least 0."));
  parameters.addParam(presetFloat("mlsSupport", "MLS support (\xce\xb5)",
                                  "Curvature fit: neighbours farther than this from the fit "
                                  "centre are ignored, in \xce\xb5.",
                                  &gisd_params::mls_support));
  switch (ID(action)) {
    case FP_CURVATURE:
      parameters.addParam(RichEnum("quality", Q_K1, qualityNames, "Vertex quality",
                                   "What the vertex quality becomes: k1 (the principal "
                                   "curvature of largest magnitude), k2, the Gaussian "
                                   "curvature K or the crease measure."));
      parameters.addParam(RichBool("colorize", true, "Colour by quality",
                                   "Also colour the vertices by their quality (red-green-blue "
                                   "ramp between the 5th and 95th percentiles)."));
      break;
    case FP_FEATURE_LINES:
      parameters.addParam(creaseThreshold());
      parameters.addParam(presetFloat("creaseSeedFactor", "Crease seed factor",
                                      "Hysteresis: a line piece is kept only where a sample "
                                      "exceeds this multiple of the crease threshold, >= 1.",
                                      &gisd_params::crease_seed_factor));
      parameters.addParam(presetFloat("gaussianThreshold", "Peak threshold (|K| \xce\xb5\xc2\xb2)",
                                      "Intrinsic preset: Gaussian-curvature peaks need "
                                      "|K|\xc2\xb7\xce\xb5\xc2\xb2 above this.",
                                      &gisd_params::gaussian_threshold));
      parameters.addParam(RichFloat("lineWidth", 0.5f, "Line half-width (\xce\xb5)",
                                    "Vertices closer than this to a crease line are "
                                    "selected, in \xce\xb5; graph vertices are painted over "
                                    "twice this radius. In (0, 10]."));
      break;
    case FP_DETECT_SYMMETRIES:
      parameters.addParam(creaseThreshold());
      parameters.addParam(presetFloat("minEdgeScore", "Least match score",
                                      "Matching: feature-edge matches scoring below this are "
                                      "ignored, in [0, 1].",
                                      &gisd_params::min_edge_score));
      parameters.addParam(presetFloat("residualThreshold", "Residual threshold (\xce\xb5)",
                                      "Region growing: a point-to-plane distance above this "
                                      "is a mismatch, in \xce\xb5.",
                                      &gisd_params::residual_threshold));
      parameters.addParam(presetFloat("minInstanceFraction", "Least instance size",
                                      "Instances smaller than this fraction of the urshape "
                                      "are dropped, in (0, 1].",
                                      &gisd_params::min_instance_fraction));
      break;
  }
}

bool FilterGisdPlugin::applyFilter(QAction *action, MeshDocument &md,
                                   const RichParameterList &parameters, vcg::CallBackPos *cb) {
  bool ok = false;
  // Nothing may escape into MeshLab: gisd itself never throws, but std::vector may.
  try {
    MeshModel *m = md.mm();
    if (m == nullptr) {
      errorMessage = "gisd: no current mesh";
    } else {
      switch (ID(action)) {
        case FP_CURVATURE:
          ok = applyCurvature(*m, parameters, cb);
          break;
        case FP_FEATURE_LINES:
          ok = applyFeatureLines(*m, parameters, cb);
          break;
        case FP_DETECT_SYMMETRIES:
          ok = applySymmetries(*m, parameters, cb);
          break;
      }
    }
  } catch (const std::exception &e) {
    errorMessage = QString("gisd: %1").arg(e.what());
  }
  // meshlabserver prints the log but not errorMessage: log it too.
  if (!ok) Log(GLLogStream::WARNING, qUtf8Printable(errorMessage));
  return ok;
}

bool FilterGisdPlugin::gisdParams(const RichParameterList &parameters, gisd_params &out) {
  const int seed = parameters.getInt("seed");
  if (seed < 0) {
    errorMessage = QString("gisd: the seed must be at least 0, not %1").arg(seed);
    return false;
  }
  const gisd_status status = gisd_params_default(gisd_preset(parameters.getEnum("preset")), &out);
  if (status != GISD_STATUS_OK) {
    errorMessage = GisdMeshAnalysis::lastError(status);
    return false;
  }
  out.scale = parameters.getFloat("scale");
  out.seed = uint64_t(seed);
  overrideField(parameters, "mlsSupport", out.mls_support);
  return true;
}

void FilterGisdPlugin::logAnalysis(const GisdMeshAnalysis &analysis, gisd_stage until) {
  const gisd_analysis *a = analysis.analysis();
  QStringList times;
  for (int stage = GISD_STAGE_SAMPLES; stage <= until; ++stage) {
    double ms = 0.0;
    gisd_analysis_stage_time(a, gisd_stage(stage), &ms);
    times << QString::number(ms, 'f', 0);
  }
  Log("gisd: epsilon = %g, %zu samples, stage times %s ms", gisd_analysis_scale(a),
      gisd_analysis_sample_count(a), qUtf8Printable(times.join(" / ")));
}

bool FilterGisdPlugin::applyCurvature(MeshModel &m, const RichParameterList &parameters,
                                      vcg::CallBackPos *cb) {
  gisd_params params;
  if (!gisdParams(parameters, params)) return false;
  // Per-vertex curvature: the automatic scale follows the mesh resolution alone.
  params.auto_max_samples = 0;
  GisdMeshAnalysis analysis;
  if (!analysis.run(m.cm, params, GISD_STAGE_CURVATURE, cb, errorMessage)) return false;

  const gisd_curvature *curvature = nullptr;
  size_t count = 0;
  const gisd_status status =
      gisd_analysis_vertex_curvature(analysis.analysis(), &curvature, &count);
  if (status != GISD_STATUS_OK) {
    errorMessage = GisdMeshAnalysis::lastError(status);
    return false;
  }

  m.updateDataMask(MeshModel::MM_VERTQUALITY | MeshModel::MM_VERTCURVDIR);
  const int field = parameters.getEnum("quality");
  for (size_t i = 0; i < m.cm.vert.size(); ++i) {
    const uint32_t g = analysis.gisdVertex(i);
    if (g == GisdMeshAnalysis::NO_VERTEX) continue;
    const gisd_curvature &c = curvature[g];
    CVertexO &v = m.cm.vert[i];
    v.PD1() = toPoint3m(c.dir1);
    v.PD2() = toPoint3m(c.dir2);
    v.K1() = Scalarm(c.k1);
    v.K2() = Scalarm(c.k2);
    switch (field) {
      case Q_K1:
        v.Q() = Scalarm(c.k1);
        break;
      case Q_K2:
        v.Q() = Scalarm(c.k2);
        break;
      case Q_GAUSSIAN:
        v.Q() = Scalarm(c.gaussian);
        break;
      case Q_CREASE:
        v.Q() = Scalarm(c.crease);
        break;
    }
  }
  if (parameters.getBool("colorize")) {
    m.updateDataMask(MeshModel::MM_VERTCOLOR);
    vcg::Histogramf histogram;
    vcg::tri::Stat<CMeshO>::ComputePerVertexQualityHistogram(m.cm, histogram);
    vcg::tri::UpdateColor<CMeshO>::PerVertexQualityRamp(m.cm, histogram.Percentile(0.05f),
                                                        histogram.Percentile(0.95f));
  }
  logAnalysis(analysis, GISD_STAGE_CURVATURE);
  Log("gisd: vertex quality = %s", qUtf8Printable(qualityNames[field]));
  return true;
}

bool FilterGisdPlugin::applyFeatureLines(MeshModel &m, const RichParameterList &parameters,
                                         vcg::CallBackPos *cb) {
  gisd_params params;
  if (!gisdParams(parameters, params)) return false;
  overrideField(parameters, "creaseThreshold", params.crease_threshold);
  overrideField(parameters, "creaseSeedFactor", params.crease_seed_factor);
  overrideField(parameters, "gaussianThreshold", params.gaussian_threshold);
  const float lineWidth = parameters.getFloat("lineWidth");
  if (!(lineWidth > 0.0f && lineWidth <= maxLineWidth)) {
    errorMessage = QString("gisd: the line half-width must be in (0, %1] (in epsilon), not %2")
                       .arg(maxLineWidth)
                       .arg(lineWidth);
    return false;
  }
  GisdMeshAnalysis analysis;
  if (!analysis.run(m.cm, params, GISD_STAGE_FEATURES, cb, errorMessage)) return false;

  const gisd_analysis *a = analysis.analysis();
  const gisd_feature_vertex *vertices = nullptr;
  const gisd_feature_edge *edges = nullptr;
  const double *polylines = nullptr;
  size_t vertexCount = 0, edgeCount = 0, pointCount = 0;
  gisd_status status = gisd_analysis_feature_vertices(a, &vertices, &vertexCount);
  if (status == GISD_STATUS_OK) status = gisd_analysis_feature_edges(a, &edges, &edgeCount);
  if (status == GISD_STATUS_OK)
    status = gisd_analysis_feature_polylines(a, &polylines, &pointCount);
  if (status != GISD_STATUS_OK) {
    errorMessage = GisdMeshAnalysis::lastError(status);
    return false;
  }

  m.updateDataMask(MeshModel::MM_VERTCOLOR);
  vcg::tri::UpdateSelection<CMeshO>::VertexClear(m.cm);
  vcg::tri::UpdateColor<CMeshO>::PerVertexConstant(m.cm, toColor(feature_style::background));

  const double radius = lineWidth * gisd_analysis_scale(a);
  const double markerRadius = feature_style::markerWidthFactor * radius;
  // Cells no smaller than ε/2: a thin line must not make a segment span millions of cells.
  const VertexGrid grid(m.cm, std::max(markerRadius, 0.5 * gisd_analysis_scale(a)));
  int selected = 0;
  // The intrinsic preset's edges join peaks along geodesics: they are not creases.
  const size_t lineCount = params.preset == GISD_PRESET_INTRINSIC ? 0 : edgeCount;
  for (size_t e = 0; e < lineCount; ++e) {
    const double *points = polylines + 3 * edges[e].polyline_offset;
    const size_t n = edges[e].polyline_count;
    if (n == 0) continue;
    // Segment p joins points p and p + 1; a one-point polyline is a point.
    for (size_t p = 0; p + 1 < n || p == 0; ++p) {
      const vcg::Point3d from = toPoint(points + 3 * p);
      const vcg::Point3d to = toPoint(points + 3 * (n > 1 ? p + 1 : p));
      grid.forEachNearSegment(from, to, radius, [&](uint32_t i) {
        CVertexO &v = m.cm.vert[i];
        if (!v.IsS()) ++selected;
        v.SetS();
        v.C() = toColor(feature_style::line);
      });
    }
  }
  int counts[3] = {0, 0, 0};
  for (size_t f = 0; f < vertexCount; ++f) {
    const vcg::Point3d at = toPoint(vertices[f].position);
    const vcg::Color4b color = toColor(feature_style::vertexColor(vertices[f]));
    grid.forEachNearSegment(at, at, markerRadius, [&](uint32_t i) { m.cm.vert[i].C() = color; });
    ++counts[vertices[f].kind];
  }

  logAnalysis(analysis, GISD_STAGE_FEATURES);
  Log("gisd: feature graph: %d crossings, %d dead ends, %d peaks, %zu edges; %d vertices "
      "selected",
      counts[GISD_FEATURE_KIND_CROSSING], counts[GISD_FEATURE_KIND_DEAD_END],
      counts[GISD_FEATURE_KIND_PEAK], edgeCount, selected);
  return true;
}

bool FilterGisdPlugin::applySymmetries(MeshModel &m, const RichParameterList &parameters,
                                       vcg::CallBackPos *cb) {
  gisd_params params;
  if (!gisdParams(parameters, params)) return false;
  overrideField(parameters, "creaseThreshold", params.crease_threshold);
  overrideField(parameters, "minEdgeScore", params.min_edge_score);
  overrideField(parameters, "residualThreshold", params.residual_threshold);
  overrideField(parameters, "minInstanceFraction", params.min_instance_fraction);
  // Float attributes: the only per-vertex kind MeshLab's PLY exporter can write.
  using Handle = CMeshO::PerVertexAttributeHandle<float>;
  for (const char *name : {symmetry_style::setAttribute, symmetry_style::instanceAttribute}) {
    const Handle h = vcg::tri::Allocator<CMeshO>::FindPerVertexAttribute<float>(m.cm, name);
    if (vcg::tri::HasPerVertexAttribute(m.cm, name) &&
        !vcg::tri::Allocator<CMeshO>::IsValidHandle<float>(m.cm, h)) {
      errorMessage =
          QString("gisd: the mesh has a per-vertex attribute %1 that is not a float").arg(name);
      return false;
    }
  }
  GisdMeshAnalysis analysis;
  if (!analysis.run(m.cm, params, GISD_STAGE_SYMMETRIES, cb, errorMessage)) return false;
  const gisd_analysis *a = analysis.analysis();

  // gisd's vertex g is MeshLab's vertex meshlabVertex[g].
  std::vector<size_t> meshlabVertex;
  meshlabVertex.reserve(size_t(m.cm.vn));
  for (size_t i = 0; i < m.cm.vert.size(); ++i)
    if (analysis.gisdVertex(i) != GisdMeshAnalysis::NO_VERTEX) meshlabVertex.push_back(i);

  const auto attribute = [&m](const char *name) {
    Handle h = vcg::tri::Allocator<CMeshO>::GetPerVertexAttribute<float>(m.cm, name);
    for (CVertexO &v : m.cm.vert) h[v] = -1.0f;
    return h;
  };
  Handle setId = attribute(symmetry_style::setAttribute);
  Handle instanceId = attribute(symmetry_style::instanceAttribute);
  m.updateDataMask(MeshModel::MM_VERTCOLOR);
  vcg::tri::UpdateColor<CMeshO>::PerVertexConstant(m.cm, toColor(symmetry_style::background));

  const size_t symmetryCount = gisd_analysis_symmetry_count(a);
  uint32_t label = 0;
  for (size_t s = 0; s < symmetryCount; ++s) {
    double score = 0.0;
    gisd_status status = gisd_analysis_symmetry_score(a, s, &score);
    const size_t instanceCount = gisd_analysis_instance_count(a, s);
    QString mirrored, residuals;
    size_t painted = 0;
    for (size_t i = 0; i < instanceCount && status == GISD_STATUS_OK; ++i, ++label) {
      uint32_t isMirrored = 0;
      double residual = 0.0;
      const uint32_t *vertices = nullptr;
      size_t count = 0;
      status = gisd_analysis_instance(a, s, i, &isMirrored, &residual);
      if (status == GISD_STATUS_OK)
        status = gisd_analysis_instance_vertices(a, s, i, &vertices, &count);
      mirrored += isMirrored ? '1' : '0';
      residuals += QString(i ? " / %1" : "%1").arg(residual, 0, 'g', 3);
      const vcg::Color4b color = toColor(symmetry_style::labelColor(label));
      for (size_t k = 0; k < count; ++k) {
        CVertexO &v = m.cm.vert[meshlabVertex[vertices[k]]];
        if (setId[v] >= 0.0f) continue;
        setId[v] = float(s);
        instanceId[v] = float(i);
        v.C() = color;
        ++painted;
      }
    }
    if (status != GISD_STATUS_OK) {
      errorMessage = GisdMeshAnalysis::lastError(status);
      return false;
    }
    Log("gisd: symmetry %zu: %zu instances, score %.4g, mirrored %s, residuals %s (model "
        "units), %zu vertices coloured",
        s, instanceCount, score, qUtf8Printable(mirrored), qUtf8Printable(residuals), painted);
  }
  logAnalysis(analysis, GISD_STAGE_SYMMETRIES);
  Log("gisd: %zu symmetries, %u instances", symmetryCount, label);
  return true;
}

MESHLAB_PLUGIN_NAME_EXPORTER(FilterGisdPlugin)
