/*
 * gisd — generalized intrinsic symmetry detection (Berner et al.), C++17 API.
 *
 * A header-only layer over the C API of gisd.h, which stays the reference for what each call
 * does (units, conventions, errors, thread safety):
 * - gisd::Surface and gisd::Analysis own their C handles (RAII, move-only);
 * - a failing call throws gisd::Error, which carries the gisd_status and the library's
 *   message (gisd_last_error_message());
 * - arrays the library returns are gisd::Span / gisd::Points views into the analysis, never
 *   copies: they stay valid until the analysis they came from is destroyed (moving a
 *   gisd::Analysis moves the ownership, not the arrays, so they stay valid then too);
 * - progress callbacks are any C++ callable; exceptions they throw cancel the run and are
 *   rethrown from Analysis::run().
 *
 * OpenMesh: define GISD_WITH_OPENMESH before including this header (or pass
 * -DGISD_WITH_OPENMESH) to get gisd::surface_from_openmesh(), which converts any OpenMesh
 * triangle mesh. Without it the header needs nothing but gisd.h and the standard library.
 *
 *   gisd::Analysis analysis(gisd::Surface::from_mesh(xyz, triangles));
 *   analysis.run(GISD_STAGE_CURVATURE, [](gisd::Stage, double f) { show(f); });
 *   for (const gisd::Curvature &c : analysis.vertex_curvature()) use(c.k1, c.k2);
 *
 * Thread safety is that of the C API: distinct objects may be used from different threads;
 * one Analysis may be read from several threads, but not while run() is running.
 */
#ifndef GISD_HPP
#define GISD_HPP

#include <array>
#include <cstddef>
#include <cstdint>
#include <exception>
#include <memory>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "gisd.h"

#ifdef GISD_WITH_OPENMESH
#include <OpenMesh/Core/Mesh/TriMeshT.hh>
#endif

namespace gisd {

/** The C types under C++ names; their fields are documented in gisd.h. */
using Status = gisd_status;
using Stage = gisd_stage;
using Preset = gisd_preset;
using Params = gisd_params;
using Curvature = gisd_curvature;
using FeatureKind = gisd_feature_kind;
using FeatureVertex = gisd_feature_vertex;
using FeatureEdge = gisd_feature_edge;
using MatchEdge = gisd_match_edge;
/** A point or vector (x, y, z), model units. */
using Vec3 = std::array<double, 3>;

/** Version of the library loaded at run time, e.g. "0.1.0" (GISD_VERSION_STRING is the
 *  header's). */
inline std::string version() { return gisd_version(); }

/** What every failing call throws: the status and the library's message. */
class Error : public std::runtime_error {
 public:
  Error(Status status, const std::string &message) : std::runtime_error(message), status_(status) {}

  /** The C status of the failed call (never GISD_STATUS_OK). */
  Status status() const noexcept { return status_; }

 private:
  Status status_;
};

namespace detail {

/** Throws gisd::Error with the thread's last error message unless `status` is OK. */
inline void check(gisd_status status) {
  if (status != GISD_STATUS_OK) throw Error(status, gisd_last_error_message());
}

/** Throws an INVALID_ARGUMENT gisd::Error raised on the C++ side. */
[[noreturn]] inline void invalid(const std::string &message) {
  throw Error(GISD_STATUS_INVALID_ARGUMENT, message);
}

struct SurfaceFree {
  void operator()(gisd_surface *s) const noexcept { gisd_surface_free(s); }
};
struct AnalysisFree {
  void operator()(gisd_analysis *a) const noexcept { gisd_analysis_free(a); }
};

}  // namespace detail

/** A read-only or mutable view of `size()` consecutive `T`s (std::span's subset, for C++17).
 *  Views returned by gisd::Analysis are valid as long as the analysis is. */
template <class T>
class Span {
 public:
  using element_type = T;
  using value_type = std::remove_cv_t<T>;
  using iterator = T *;

  constexpr Span() noexcept = default;
  constexpr Span(T *data, std::size_t size) noexcept : data_(data), size_(size) {}
  /** A view of a contiguous container (std::vector, std::array, ...); a temporary one only
   *  for read-only views (as function arguments). */
  template <class Container,
            class = std::enable_if_t<
                std::is_convertible_v<decltype(std::declval<Container &>().data()), T *> &&
                (std::is_const_v<T> || std::is_lvalue_reference_v<Container>)>>
  constexpr Span(Container &&c) noexcept : data_(c.data()), size_(c.size()) {}

  constexpr T *data() const noexcept { return data_; }
  constexpr std::size_t size() const noexcept { return size_; }
  constexpr bool empty() const noexcept { return size_ == 0; }
  constexpr T *begin() const noexcept { return data_; }
  constexpr T *end() const noexcept { return data_ + size_; }
  /** Element `i`, unchecked (i < size()). */
  constexpr T &operator[](std::size_t i) const noexcept { return data_[i]; }
  /** Element `i`; throws std::out_of_range past the end. */
  T &at(std::size_t i) const {
    if (i >= size_) throw std::out_of_range("gisd::Span::at: index out of range");
    return data_[i];
  }
  /** Elements [offset, offset + count); throws std::out_of_range past the end. */
  Span subspan(std::size_t offset, std::size_t count) const {
    if (offset > size_ || count > size_ - offset) {
      throw std::out_of_range("gisd::Span::subspan: range out of bounds");
    }
    return Span(data_ + offset, count);
  }

 private:
  T *data_ = nullptr;
  std::size_t size_ = 0;
};

/** A read-only view of `size()` points stored as consecutive x, y, z doubles (the layout
 *  of every coordinate array of the C API). */
class Points {
 public:
  constexpr Points() noexcept = default;
  constexpr Points(const double *xyz, std::size_t count) noexcept : xyz_(xyz), count_(count) {}

  /** Number of points. */
  constexpr std::size_t size() const noexcept { return count_; }
  constexpr bool empty() const noexcept { return count_ == 0; }
  /** Point `i` (i < size(), unchecked). */
  Vec3 operator[](std::size_t i) const noexcept {
    return {xyz_[3 * i], xyz_[3 * i + 1], xyz_[3 * i + 2]};
  }
  /** The 3 × size() coordinates. */
  constexpr Span<const double> flat() const noexcept { return {xyz_, 3 * count_}; }
  /** Points [offset, offset + count); throws std::out_of_range past the end. */
  Points subrange(std::size_t offset, std::size_t count) const {
    if (offset > count_ || count > count_ - offset) {
      throw std::out_of_range("gisd::Points::subrange: range out of bounds");
    }
    return Points(xyz_ + 3 * offset, count);
  }

 private:
  const double *xyz_ = nullptr;
  std::size_t count_ = 0;
};

/** An instance of a graph-matching set. */
struct MatchInstance {
  /** True when it maps the start instance with reversed orientation (a reflection). */
  bool mirrored;
  /** The set's score (> 0; higher is more significant). */
  double score;
};

/** An instance of a dense symmetry. */
struct Instance {
  /** True when it is a mirror image of the urshape. */
  bool mirrored;
  /** RMS point-to-plane distance of the urshape mapped onto it, model units (0 for the
   *  start instance). */
  double residual;
};

/** A vertex correspondence of a matched instance: (start-instance feature vertex, this
 *  instance's feature vertex), indices into Analysis::feature_vertices(). */
struct VertexPair {
  std::uint32_t start;
  std::uint32_t vertex;
};
static_assert(sizeof(VertexPair) == 2 * sizeof(std::uint32_t), "VertexPair must be two uint32_t");

/** The defaults of `preset` (gisd_params_default); change fields, then pass to Analysis. */
inline Params default_params(Preset preset = GISD_PRESET_GENERALIZED) {
  Params p{};
  detail::check(gisd_params_default(preset, &p));
  return p;
}

/** A point cloud or triangle mesh given to gisd (gisd_surface): the input is copied, so
 *  the caller's arrays may change or go right after construction. Immutable; move-only. */
class Surface {
 public:
  /** A point cloud of xyz.size() / 3 points (x, y, z consecutive, model units), with
   *  outward normals of the same layout or none (then gisd estimates them). */
  static Surface from_points(Span<const double> xyz, Span<const double> normals = {}) {
    if (xyz.size() % 3 != 0) detail::invalid("gisd::Surface::from_points: xyz.size() % 3 != 0");
    if (!normals.empty() && normals.size() != xyz.size()) {
      detail::invalid("gisd::Surface::from_points: normals.size() != xyz.size()");
    }
    gisd_surface *s = nullptr;
    detail::check(gisd_surface_from_points(xyz.data(), normals.empty() ? nullptr : normals.data(),
                                           xyz.size() / 3, &s));
    return Surface(s);
  }

  /** A triangle mesh: xyz.size() / 3 vertices, triangles.size() / 3 triangles of 0-based
   *  vertex indices, counter-clockwise seen from outside. */
  static Surface from_mesh(Span<const double> xyz, Span<const std::uint32_t> triangles) {
    if (xyz.size() % 3 != 0) detail::invalid("gisd::Surface::from_mesh: xyz.size() % 3 != 0");
    if (triangles.size() % 3 != 0) {
      detail::invalid("gisd::Surface::from_mesh: triangles.size() % 3 != 0");
    }
    gisd_surface *s = nullptr;
    detail::check(gisd_surface_from_mesh(xyz.data(), xyz.size() / 3, triangles.data(),
                                         triangles.size() / 3, &s));
    return Surface(s);
  }

  /** Takes ownership of a handle from the C API (not NULL). */
  explicit Surface(gisd_surface *owned) : handle_(owned) {
    if (!owned) detail::invalid("gisd::Surface: NULL handle");
  }

  /** Number of the caller's vertices (points). */
  std::size_t vertex_count() const noexcept { return gisd_surface_vertex_count(get()); }
  /** Number of the caller's triangles (0 for a point cloud). */
  std::size_t triangle_count() const noexcept { return gisd_surface_triangle_count(get()); }

  /** The C handle, still owned by this object (NULL after a move). */
  const gisd_surface *get() const noexcept { return handle_.get(); }
  /** Gives up ownership: the caller frees the handle with gisd_surface_free. */
  gisd_surface *release() noexcept { return handle_.release(); }

 private:
  std::unique_ptr<gisd_surface, detail::SurfaceFree> handle_;
};

/** One analysis of one surface (gisd_analysis): runs the pipeline's stages and owns their
 *  results, which the accessors return as views. Move-only. */
class Analysis {
 public:
  /** An analysis of `surface` with `params` (default_params() when omitted); no stage runs
   *  yet. The analysis shares the surface's data: `surface` may be destroyed afterwards. */
  explicit Analysis(const Surface &surface) : Analysis(surface, nullptr) {}
  Analysis(const Surface &surface, const Params &params) : Analysis(surface, &params) {}

  /** Takes ownership of a handle from the C API (not NULL). */
  explicit Analysis(gisd_analysis *owned) : handle_(owned) {
    if (!owned) detail::invalid("gisd::Analysis: NULL handle");
  }

  /** Runs every stage up to `until` that has not run yet (gisd_analysis_run). */
  void run(Stage until) {
    detail::check(gisd_analysis_run(handle_.get(), until, nullptr, nullptr));
  }

  /** As run(until), reporting progress to `progress(Stage stage, double fraction)`, called
   *  on this thread. It returns void (never cancels) or something convertible to bool:
   *  true cancels the run (like the C callback's non-zero), which then throws gisd::Error
   *  with GISD_STATUS_CANCELLED. An exception thrown by `progress` cancels the run too and
   *  is rethrown here instead. */
  template <class Progress>
  void run(Stage until, Progress &&progress) {
    struct Context {
      Progress &callback;
      std::exception_ptr error;
    } context{progress, nullptr};
    const gisd_progress_fn trampoline = [](gisd_stage stage, double fraction,
                                           void *user_data) -> int {
      auto &c = *static_cast<Context *>(user_data);
      try {
        if constexpr (std::is_void_v<decltype(c.callback(stage, fraction))>) {
          c.callback(stage, fraction);
          return 0;
        } else {
          return static_cast<bool>(c.callback(stage, fraction)) ? 1 : 0;
        }
      } catch (...) {
        c.error = std::current_exception();
        return 1;
      }
    };
    const gisd_status status = gisd_analysis_run(handle_.get(), until, trampoline, &context);
    if (context.error) std::rethrow_exception(context.error);
    detail::check(status);
  }

  /** ε, the analysis scale, model units. */
  double scale() const noexcept { return gisd_analysis_scale(get()); }
  /** Number of samples (0 before GISD_STAGE_SAMPLES). */
  std::size_t sample_count() const noexcept { return gisd_analysis_sample_count(get()); }
  /** Wall-clock time `stage` took, milliseconds; throws NOT_READY before it ran. */
  double stage_time(Stage stage) const {
    double ms = 0.0;
    detail::check(gisd_analysis_stage_time(get(), stage, &ms));
    return ms;
  }

  /** Sample positions (model units); GISD_STAGE_SAMPLES. */
  Points sample_positions() const { return samples().first; }
  /** Unit outward sample normals; GISD_STAGE_SAMPLES. */
  Points sample_normals() const { return samples().second; }
  /** Index of the nearest sample of each caller vertex; GISD_STAGE_SAMPLES. */
  Span<const std::uint32_t> vertex_to_sample() const {
    return array(gisd_analysis_vertex_to_sample);
  }
  /** Curvature at each caller vertex, in input order; GISD_STAGE_CURVATURE. */
  Span<const Curvature> vertex_curvature() const { return array(gisd_analysis_vertex_curvature); }
  /** Curvature at each sample; GISD_STAGE_CURVATURE. */
  Span<const Curvature> sample_curvature() const { return array(gisd_analysis_sample_curvature); }
  /** Feature-graph vertices; GISD_STAGE_FEATURES. */
  Span<const FeatureVertex> feature_vertices() const {
    return array(gisd_analysis_feature_vertices);
  }
  /** Feature-graph edges; GISD_STAGE_FEATURES. */
  Span<const FeatureEdge> feature_edges() const { return array(gisd_analysis_feature_edges); }
  /** The points of every edge's polyline, edge after edge; GISD_STAGE_FEATURES. */
  Points feature_polylines() const {
    const double *xyz = nullptr;
    std::size_t count = 0;
    detail::check(gisd_analysis_feature_polylines(get(), &xyz, &count));
    return Points(xyz, count);
  }
  /** The polyline of `edge` (from its `from` to its `to` vertex); GISD_STAGE_FEATURES. */
  Points polyline(const FeatureEdge &edge) const {
    return feature_polylines().subrange(edge.polyline_offset, edge.polyline_count);
  }

  /** Number of instance sets of the graph matching, best first (0 before
   *  GISD_STAGE_MATCHING). */
  std::size_t match_set_count() const noexcept { return gisd_analysis_match_set_count(get()); }
  /** Number of instances of matched set `set` (instance 0 is the start instance; 0 for a set
   *  out of range). */
  std::size_t match_instance_count(std::size_t set) const noexcept {
    return gisd_analysis_match_instance_count(get(), set);
  }
  /** Whether matched instance `instance` of `set` is mirrored, and the set's score (> 0);
   *  GISD_STAGE_MATCHING. */
  MatchInstance match_instance(std::size_t set, std::size_t instance) const {
    std::uint32_t mirrored = 0;
    double score = 0.0;
    detail::check(gisd_analysis_match_instance(get(), set, instance, &mirrored, &score));
    return {mirrored != 0, score};
  }
  /** The vertex correspondences of a matched instance, ascending by `start`;
   *  GISD_STAGE_MATCHING. */
  Span<const VertexPair> match_vertices(std::size_t set, std::size_t instance) const {
    const std::uint32_t *pairs = nullptr;
    std::size_t count = 0;
    detail::check(gisd_analysis_match_vertices(get(), set, instance, &pairs, &count));
    return Span<const VertexPair>(reinterpret_cast<const VertexPair *>(pairs), count);
  }
  /** The edge correspondences of a matched instance; GISD_STAGE_MATCHING. */
  Span<const MatchEdge> match_edges(std::size_t set, std::size_t instance) const {
    const MatchEdge *edges = nullptr;
    std::size_t count = 0;
    detail::check(gisd_analysis_match_edges(get(), set, instance, &edges, &count));
    return Span<const MatchEdge>(edges, count);
  }

  /** Number of dense symmetries, best first (0 before GISD_STAGE_SYMMETRIES). */
  std::size_t symmetry_count() const noexcept { return gisd_analysis_symmetry_count(get()); }
  /** Number of instances of dense symmetry `symmetry` (instance 0 is the start instance, the
   *  urshape's; 0 for a symmetry out of range). */
  std::size_t instance_count(std::size_t symmetry) const noexcept {
    return gisd_analysis_instance_count(get(), symmetry);
  }
  /** The score of the matched set `symmetry` grew from (> 0); GISD_STAGE_SYMMETRIES. */
  double symmetry_score(std::size_t symmetry) const {
    double score = 0.0;
    detail::check(gisd_analysis_symmetry_score(get(), symmetry, &score));
    return score;
  }
  /** Whether instance `instance` of `symmetry` is a mirror image of the urshape, and its
   *  residual (model units); GISD_STAGE_SYMMETRIES. */
  Instance instance(std::size_t symmetry, std::size_t instance) const {
    std::uint32_t mirrored = 0;
    double residual = 0.0;
    detail::check(gisd_analysis_instance(get(), symmetry, instance, &mirrored, &residual));
    return {mirrored != 0, residual};
  }
  /** The caller vertices of an instance, ascending (disjoint within one symmetry);
   *  GISD_STAGE_SYMMETRIES. */
  Span<const std::uint32_t> instance_vertices(std::size_t symmetry, std::size_t instance) const {
    const std::uint32_t *indices = nullptr;
    std::size_t count = 0;
    detail::check(gisd_analysis_instance_vertices(get(), symmetry, instance, &indices, &count));
    return Span<const std::uint32_t>(indices, count);
  }
  /** The deformation mapping the urshape onto instance `instance` of `symmetry`, applied to
   *  `xyz` (x, y, z consecutive, model units); returns the mapped points in the same layout.
   *  GISD_STAGE_SYMMETRIES. */
  std::vector<double> instance_deform(std::size_t symmetry, std::size_t instance,
                                      Span<const double> xyz) const {
    if (xyz.size() % 3 != 0) detail::invalid("gisd::Analysis::instance_deform: xyz.size() % 3 != 0");
    std::vector<double> out(xyz.size());
    detail::check(gisd_analysis_instance_deform(get(), symmetry, instance, xyz.data(),
                                                xyz.size() / 3, out.data()));
    return out;
  }
  /** Attribute transfer: `values` (`dim` per vertex of instance `source`, in the order of
   *  its instance_vertices) carried to instance `target` of `symmetry`; returns `dim` values
   *  per target vertex, NaN for those nothing maps near (see gisd_analysis_transfer).
   *  GISD_STAGE_SYMMETRIES. */
  std::vector<double> transfer(std::size_t symmetry, std::size_t source, std::size_t target,
                               Span<const double> values, std::size_t dim) const {
    // dim 0 is reported by the C call.
    if (dim != 0 && values.size() != dim * instance_vertices(symmetry, source).size())
      detail::invalid("gisd::Analysis::transfer: values.size() != dim * source vertices");
    std::vector<double> out(dim * instance_vertices(symmetry, target).size());
    detail::check(gisd_analysis_transfer(get(), symmetry, source, target, values.data(), dim,
                                         out.data()));
    return out;
  }

  /** The C handle, still owned by this object (NULL after a move). */
  const gisd_analysis *get() const noexcept { return handle_.get(); }
  gisd_analysis *get() noexcept { return handle_.get(); }
  /** Gives up ownership: the caller frees the handle with gisd_analysis_free. */
  gisd_analysis *release() noexcept { return handle_.release(); }

 private:
  Analysis(const Surface &surface, const Params *params) {
    gisd_analysis *a = nullptr;
    detail::check(gisd_analysis_new(surface.get(), params, &a));
    handle_.reset(a);
  }

  std::pair<Points, Points> samples() const {
    const double *xyz = nullptr;
    const double *normals = nullptr;
    std::size_t count = 0;
    detail::check(gisd_analysis_samples(get(), &xyz, &normals, &count));
    return {Points(xyz, count), Points(normals, count)};
  }

  /** The array of a C accessor `f(analysis, &data, &count)`. */
  template <class T>
  Span<const T> array(gisd_status (*f)(const gisd_analysis *, const T **, std::size_t *)) const {
    const T *data = nullptr;
    std::size_t count = 0;
    detail::check(f(get(), &data, &count));
    return Span<const T>(data, count);
  }

  std::unique_ptr<gisd_analysis, detail::AnalysisFree> handle_;
};

#ifdef GISD_WITH_OPENMESH
/** The gisd surface of an OpenMesh triangle mesh (any kernel and point type): gisd vertex i
 *  is OpenMesh vertex i, so per-vertex results index like mesh.vertex_handle(i). Faces
 *  keep their winding (OpenMesh's counter-clockwise front side is gisd's outside). Deleted
 *  faces are skipped; deleted vertices must be removed first (mesh.garbage_collection()). */
template <class Kernel>
Surface surface_from_openmesh(const OpenMesh::TriMeshT<Kernel> &mesh) {
  std::vector<double> xyz;
  xyz.reserve(3 * mesh.n_vertices());
  for (const auto v : mesh.all_vertices()) {
    if (mesh.has_vertex_status() && mesh.status(v).deleted()) {
      detail::invalid(
          "gisd::surface_from_openmesh: the mesh has deleted vertices (call "
          "garbage_collection() first)");
    }
    const auto &p = mesh.point(v);
    xyz.insert(xyz.end(), {double(p[0]), double(p[1]), double(p[2])});
  }
  std::vector<std::uint32_t> triangles;
  triangles.reserve(3 * mesh.n_faces());
  for (const auto f : mesh.faces()) {
    for (const auto v : mesh.fv_range(f)) {
      triangles.push_back(static_cast<std::uint32_t>(v.idx()));
    }
  }
  return Surface::from_mesh(xyz, triangles);
}
#endif  // GISD_WITH_OPENMESH

}  // namespace gisd

#endif  // GISD_HPP
