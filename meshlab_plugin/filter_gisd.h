// gisd's MeshLab filters (MeshLab 2020.09, MeshFilterInterface): MLS principal curvature,
// feature lines and dense symmetries, computed by gisd's C API on the current mesh.
#ifndef GISD_MESHLAB_FILTER_GISD_H
#define GISD_MESHLAB_FILTER_GISD_H

#include <common/interfaces.h>
#include <gisd.h>

class GisdMeshAnalysis;

/// The plugin: one QAction per filter, identified by `FilterId`. A filter is its id, its case
/// in each of the switches below, and an apply function that runs GisdMeshAnalysis up to the
/// stage it needs and writes the results into the mesh.
class FilterGisdPlugin : public QObject, public MeshFilterInterface {
  Q_OBJECT
  MESHLAB_PLUGIN_IID_EXPORTER(MESH_FILTER_INTERFACE_IID)
  Q_INTERFACES(MeshFilterInterface)

 public:
  /// The filters, in menu order.
  enum FilterId { FP_CURVATURE, FP_FEATURE_LINES, FP_DETECT_SYMMETRIES };

  FilterGisdPlugin();

  QString pluginName() const override;
  QString filterName(FilterIDType filter) const override;
  QString filterInfo(FilterIDType filter) const override;
  FilterClass getClass(QAction *action) override;
  FILTER_ARITY filterArity(QAction *action) const override;
  int getPreConditions(QAction *action) const override;
  int postCondition(QAction *action) const override;
  void initParameterSet(QAction *action, MeshModel &m, RichParameterList &parameters) override;
  bool applyFilter(QAction *action, MeshDocument &md, const RichParameterList &parameters,
                   vcg::CallBackPos *cb) override;

 private:
  /// gisd's parameters from the filter's (preset, ε, seed, the overrides given); false with
  /// errorMessage set when one is out of range.
  bool gisdParams(const RichParameterList &parameters, gisd_params &out);
  bool applyCurvature(MeshModel &m, const RichParameterList &parameters, vcg::CallBackPos *cb);
  bool applyFeatureLines(MeshModel &m, const RichParameterList &parameters, vcg::CallBackPos *cb);
  bool applySymmetries(MeshModel &m, const RichParameterList &parameters, vcg::CallBackPos *cb);
  /// Logs ε, the sample count and each stage's time of a finished analysis.
  void logAnalysis(const GisdMeshAnalysis &analysis, gisd_stage until);
};

#endif
