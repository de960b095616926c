// Checks a PLY written by meshlabserver after one of gisd's filters against gisd's C API run
// on the same mesh (the PLY's own float coordinates, triangles and normals, which is exactly
// what the plugin handed to gisd):
//
//   gisd_meshlab_check curvature OUT.ply QUALITY [OPTIONS]   QUALITY: k1, k2, gaussian, crease
//   gisd_meshlab_check features OUT.ply [OPTIONS]
//   gisd_meshlab_check symmetries OUT.ply GT.json [OPTIONS]
//   OPTIONS: --preset generalized|isometric|intrinsic  --scale E  --seed S  --line-width W
//            --mls-support X  --crease-threshold X  --crease-seed-factor X
//            --gaussian-threshold X  --min-edge-score X  --residual-threshold X
//            --min-instance-fraction X   (the .mlx script's values; 0 or absent = the preset's)
//
// curvature: every vertex quality must equal float(field) of gisd_analysis_vertex_curvature.
// features: the selection flags and colours must be those the filter's rule gives, recomputed
// here by brute force (every vertex against every polyline segment and graph vertex).
// symmetries: the colours must be those of the C API's instances, the quality must hold the
// attributes as the .mlx script copies them (q = gisd_symmetry * 1024 + gisd_instance), and
// every instance must lie in one part of the scene (a ground-truth instance or a distractor
// of GT.json, written by `gisd scene`), and the best set must reach every ground-truth
// instance.
// Exit status 0 when all agree, 1 on a mismatch, 2 on bad arguments or input.
#include <gisd.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iterator>
#include <map>
#include <memory>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "feature_style.h"
#include "symmetry_style.h"

namespace {

/// The vertex properties and triangles of a binary little-endian PLY.
struct PlyMesh {
  /// Every vertex property by name, converted to double.
  std::map<std::string, std::vector<double>> vertex;
  std::vector<uint32_t> triangles;
  size_t vertexCount = 0;

  const std::vector<double> &property(const std::string &name) const {
    const auto it = vertex.find(name);
    if (it == vertex.end()) throw std::runtime_error("the PLY has no vertex property " + name);
    return it->second;
  }
};

size_t typeSize(const std::string &type) {
  static const std::map<std::string, size_t> sizes{
      {"char", 1},  {"uchar", 1},   {"int8", 1},   {"uint8", 1},  {"short", 2}, {"ushort", 2},
      {"int16", 2}, {"uint16", 2},  {"int", 4},    {"uint", 4},   {"int32", 4}, {"uint32", 4},
      {"float", 4}, {"float32", 4}, {"double", 8}, {"float64", 8}};
  const auto it = sizes.find(type);
  if (it == sizes.end()) throw std::runtime_error("unknown PLY type " + type);
  return it->second;
}

double readValue(std::istream &in, const std::string &type) {
  unsigned char bytes[8];
  const size_t size = typeSize(type);
  if (!in.read(reinterpret_cast<char *>(bytes), std::streamsize(size)))
    throw std::runtime_error("the PLY is truncated");
  auto as = [&bytes](auto value) {
    std::memcpy(&value, bytes, sizeof value);
    return double(value);
  };
  if (type == "char" || type == "int8") return as(int8_t());
  if (type == "uchar" || type == "uint8") return as(uint8_t());
  if (type == "short" || type == "int16") return as(int16_t());
  if (type == "ushort" || type == "uint16") return as(uint16_t());
  if (type == "int" || type == "int32") return as(int32_t());
  if (type == "uint" || type == "uint32") return as(uint32_t());
  if (type == "float" || type == "float32") return as(float());
  return as(double());
}

/// Reads what meshlabserver writes: binary little endian, vertices then triangles (x86-64).
PlyMesh readPly(const std::string &path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("cannot open " + path);
  struct Property {
    std::string name, type, countType;  // countType non-empty for a list
  };
  struct Element {
    std::string name;
    size_t count;
    std::vector<Property> properties;
  };
  std::vector<Element> elements;
  std::string line;
  std::getline(in, line);
  if (line != "ply") throw std::runtime_error(path + " is not a PLY file");
  while (std::getline(in, line) && line != "end_header") {
    std::istringstream words(line);
    std::string keyword;
    words >> keyword;
    if (keyword == "format") {
      std::string format;
      words >> format;
      if (format != "binary_little_endian")
        throw std::runtime_error("only binary_little_endian PLY is read, not " + format);
    } else if (keyword == "element") {
      Element e;
      words >> e.name >> e.count;
      elements.push_back(e);
    } else if (keyword == "property") {
      if (elements.empty()) throw std::runtime_error("PLY property before any element");
      Property p;
      words >> p.type;
      if (p.type == "list") words >> p.countType >> p.type;
      words >> p.name;
      elements.back().properties.push_back(p);
    }
  }
  PlyMesh mesh;
  for (const Element &e : elements) {
    if (e.name == "vertex") mesh.vertexCount = e.count;
    for (size_t i = 0; i < e.count; ++i) {
      for (const Property &p : e.properties) {
        if (p.countType.empty()) {
          const double value = readValue(in, p.type);
          if (e.name == "vertex") mesh.vertex[p.name].push_back(value);
          continue;
        }
        const size_t n = size_t(readValue(in, p.countType));
        if (e.name == "face" && n != 3) throw std::runtime_error("a face is not a triangle");
        for (size_t k = 0; k < n; ++k) {
          const double value = readValue(in, p.type);
          if (e.name == "face") mesh.triangles.push_back(uint32_t(value));
        }
      }
    }
  }
  return mesh;
}

/// The filter's parameters. MeshLab's float parameters are single precision: the plugin hands
/// gisd double(float(value)), and so does this checker.
struct Options {
  gisd_preset preset = GISD_PRESET_GENERALIZED;
  double scale = 0.0;
  uint64_t seed = 0;
  double lineWidth = 0.5;
  /// gisd_params fields the script overrides, with their values.
  std::vector<std::pair<double gisd_params::*, double>> overrides;
};

struct AnalysisDeleter {
  void operator()(gisd_analysis *a) const { gisd_analysis_free(a); }
};
using Analysis = std::unique_ptr<gisd_analysis, AnalysisDeleter>;

void check(gisd_status status, const char *what) {
  if (status != GISD_STATUS_OK)
    throw std::runtime_error(std::string(what) + ": " + gisd_status_name(status) + ": " +
                             gisd_last_error_message());
}

std::vector<double> positions(const PlyMesh &mesh) {
  const auto &x = mesh.property("x"), &y = mesh.property("y"), &z = mesh.property("z");
  std::vector<double> xyz;
  xyz.reserve(3 * mesh.vertexCount);
  for (size_t i = 0; i < mesh.vertexCount; ++i) {
    xyz.push_back(x[i]);
    xyz.push_back(y[i]);
    xyz.push_back(z[i]);
  }
  return xyz;
}

/// The PLY's normals when every vertex has a finite non-zero one (the plugin's rule for point
/// clouds), else none.
std::vector<double> usableNormals(const PlyMesh &mesh) {
  if (!mesh.vertex.count("nx")) return {};
  const auto &x = mesh.property("nx"), &y = mesh.property("ny"), &z = mesh.property("nz");
  std::vector<double> normals;
  normals.reserve(3 * mesh.vertexCount);
  for (size_t i = 0; i < mesh.vertexCount; ++i) {
    const double squared = x[i] * x[i] + y[i] * y[i] + z[i] * z[i];
    if (!std::isfinite(squared) || squared == 0.0) return {};
    normals.insert(normals.end(), {x[i], y[i], z[i]});
  }
  return normals;
}

/// gisd's analysis of the PLY's mesh (or point cloud, when it has no faces), run up to
/// `until` with the filter's parameters.
Analysis analyse(const PlyMesh &mesh, const Options &options, gisd_stage until) {
  const std::vector<double> xyz = positions(mesh);
  gisd_surface *surface = nullptr;
  if (mesh.triangles.empty()) {
    const std::vector<double> normals = usableNormals(mesh);
    check(gisd_surface_from_points(xyz.data(), normals.empty() ? nullptr : normals.data(),
                                   mesh.vertexCount, &surface),
          "gisd_surface_from_points");
  } else {
    check(gisd_surface_from_mesh(xyz.data(), mesh.vertexCount, mesh.triangles.data(),
                                 mesh.triangles.size() / 3, &surface),
          "gisd_surface_from_mesh");
  }
  gisd_params params;
  check(gisd_params_default(options.preset, &params), "gisd_params_default");
  params.scale = options.scale;
  params.seed = options.seed;
  for (const auto &[field, value] : options.overrides) params.*field = value;
  gisd_analysis *analysis = nullptr;
  const gisd_status status = gisd_analysis_new(surface, &params, &analysis);
  gisd_surface_free(surface);
  check(status, "gisd_analysis_new");
  Analysis owned(analysis);
  check(gisd_analysis_run(analysis, until, nullptr, nullptr), "gisd_analysis_run");
  return owned;
}

int checkCurvature(const PlyMesh &mesh, const std::string &field, const Options &options) {
  const Analysis analysis = analyse(mesh, options, GISD_STAGE_CURVATURE);
  const gisd_curvature *curvature = nullptr;
  size_t count = 0;
  check(gisd_analysis_vertex_curvature(analysis.get(), &curvature, &count),
        "gisd_analysis_vertex_curvature");
  const std::map<std::string, double gisd_curvature::*> fields{
      {"k1", &gisd_curvature::k1},
      {"k2", &gisd_curvature::k2},
      {"gaussian", &gisd_curvature::gaussian},
      {"crease", &gisd_curvature::crease}};
  const auto member = fields.find(field);
  if (member == fields.end()) throw std::invalid_argument("unknown quality field " + field);

  const auto &quality = mesh.property("quality");
  // The plugin stores float(field) of the same gisd computation on the same float
  // coordinates (gisd is deterministic for any thread count): the values must be identical,
  // so the tolerance is 0. The spread guards against a vacuous pass (all zeros).
  double maxDifference = 0.0, lo = INFINITY, hi = -INFINITY;
  size_t mismatches = 0;
  for (size_t i = 0; i < count; ++i) {
    const double expected = double(float(curvature[i].*member->second));
    const double difference = std::abs(quality[i] - expected);
    maxDifference = std::max(maxDifference, difference);
    if (difference > 0.0) ++mismatches;
    lo = std::min(lo, expected);
    hi = std::max(hi, expected);
  }
  std::printf(
      "curvature %s: %zu vertices, quality in [%g, %g], max |PLY - C API| = %g, "
      "%zu mismatches\n",
      field.c_str(), count, lo, hi, maxDifference, mismatches);
  return mismatches == 0 && count == mesh.vertexCount && hi > lo ? 0 : 1;
}

double pointSegmentDistance(const double *p, const double *a, const double *b) {
  double ab[3], ap[3], length2 = 0.0, dot = 0.0;
  for (int c = 0; c < 3; ++c) {
    ab[c] = b[c] - a[c];
    ap[c] = p[c] - a[c];
    length2 += ab[c] * ab[c];
    dot += ap[c] * ab[c];
  }
  const double t = length2 > 0.0 ? std::min(std::max(dot / length2, 0.0), 1.0) : 0.0;
  double d2 = 0.0;
  for (int c = 0; c < 3; ++c) d2 += (ap[c] - t * ab[c]) * (ap[c] - t * ab[c]);
  return std::sqrt(d2);
}

int checkFeatures(const PlyMesh &mesh, const Options &options) {
  const Analysis analysis = analyse(mesh, options, GISD_STAGE_FEATURES);
  const gisd_feature_vertex *vertices = nullptr;
  const gisd_feature_edge *edges = nullptr;
  const double *polylines = nullptr;
  size_t vertexCount = 0, edgeCount = 0, pointCount = 0;
  check(gisd_analysis_feature_vertices(analysis.get(), &vertices, &vertexCount), "vertices");
  check(gisd_analysis_feature_edges(analysis.get(), &edges, &edgeCount), "edges");
  check(gisd_analysis_feature_polylines(analysis.get(), &polylines, &pointCount), "polylines");

  const double radius = options.lineWidth * gisd_analysis_scale(analysis.get());
  const double markerRadius = feature_style::markerWidthFactor * radius;
  // Vertices this close to a threshold may fall either way: the plugin computes the same
  // distances in another order of operations (rounding ~1e-16 relative).
  const double ambiguity = 1e-9 * radius;
  const std::vector<double> xyz = positions(mesh);
  const auto &flags = mesh.property("flags");
  const auto &red = mesh.property("red"), &green = mesh.property("green"),
             &blue = mesh.property("blue");
  // vcg's BaseVertex flag bit for "selected" (vcg/simplex/vertex/base.h: SELECTED = 0x0020).
  constexpr int selectedBit = 0x20;

  size_t selected = 0, painted = 0, wrongSelection = 0, wrongColor = 0, ambiguous = 0;
  for (size_t i = 0; i < mesh.vertexCount; ++i) {
    const double *p = &xyz[3 * i];
    double lineDistance = INFINITY;
    // The intrinsic preset's edges are geodesics between peaks, not crease lines.
    for (size_t e = 0; e < (options.preset == GISD_PRESET_INTRINSIC ? 0 : edgeCount); ++e) {
      const double *points = polylines + 3 * edges[e].polyline_offset;
      const size_t n = edges[e].polyline_count;
      for (size_t k = 0; k < n; ++k)
        lineDistance =
            std::min(lineDistance,
                     pointSegmentDistance(p, points + 3 * k, points + 3 * std::min(k + 1, n - 1)));
    }
    bool unsure = std::abs(lineDistance - radius) <= ambiguity;
    const bool onLine = lineDistance <= radius;
    feature_style::Rgb expected = onLine ? feature_style::line : feature_style::background;
    for (size_t f = 0; f < vertexCount; ++f) {
      const double d = pointSegmentDistance(p, vertices[f].position, vertices[f].position);
      unsure = unsure || std::abs(d - markerRadius) <= ambiguity;
      if (d <= markerRadius) expected = feature_style::vertexColor(vertices[f]);
    }
    if (unsure) {
      ++ambiguous;
      continue;
    }
    const bool isSelected = (int(flags[i]) & selectedBit) != 0;
    selected += isSelected;
    painted += !(expected == feature_style::background);
    wrongSelection += isSelected != onLine;
    const feature_style::Rgb color{uint8_t(red[i]), uint8_t(green[i]), uint8_t(blue[i])};
    wrongColor += !(color == expected);
  }
  std::printf(
      "features: %zu graph vertices, %zu edges; of %zu mesh vertices %zu selected, "
      "%zu painted; %zu wrong selections, %zu wrong colours, %zu within %g of a "
      "threshold\n",
      vertexCount, edgeCount, mesh.vertexCount, selected, painted, wrongSelection, wrongColor,
      ambiguous, ambiguity);
  // painted > 0 guards against a vacuous pass (no features at all).
  return wrongSelection == 0 && wrongColor == 0 && painted > 0 ? 0 : 1;
}

/// The vertex lists under `key` in a `gisd scene` JSON file: every array of integer arrays
/// following a "key" (the instances of each group, or the distractors).
std::vector<std::vector<uint32_t>> readParts(const std::string &text, const std::string &key) {
  std::vector<std::vector<uint32_t>> parts;
  const std::string quoted = "\"" + key + "\"";
  for (size_t at = text.find(quoted); at != std::string::npos; at = text.find(quoted, at)) {
    at = text.find('[', at + quoted.size());
    if (at == std::string::npos) throw std::runtime_error("no list after " + quoted);
    int depth = 0;
    std::string number;
    for (; at < text.size(); ++at) {
      const char c = text[at];
      if (c >= '0' && c <= '9') {
        number += c;
        continue;
      }
      if (!number.empty()) {
        if (depth != 2) throw std::runtime_error("a number outside a vertex list of " + quoted);
        parts.back().push_back(uint32_t(std::stoul(number)));
        number.clear();
      }
      if (c == '[' && ++depth == 2) parts.emplace_back();
      if (c == '[' && depth > 2) throw std::runtime_error(quoted + " nested too deep");
      if (c == ']' && --depth == 0) break;
    }
  }
  return parts;
}

/// Least share of a found instance's vertices in the ground-truth instance it lies in:
/// instances may reach tight_margin (2 ε) past the relief around a part's creases onto the
/// base. Measured 2026-12-13: 93.8% to 100%. Instances on distractors are false groupings
/// of the matching (a fragment of a leaf matched to a piece of the pentagram); they are
/// counted and printed, not held to this (measured: one, 62% in the distractor).
constexpr double minPurity = 0.8;

int checkSymmetries(const PlyMesh &mesh, const std::string &gtPath, const Options &options) {
  const Analysis analysis = analyse(mesh, options, GISD_STAGE_SYMMETRIES);
  const gisd_analysis *a = analysis.get();
  // The plugin's rule: the first set containing a vertex wins; instances are labelled
  // through all sets in order.
  constexpr int none = -1;
  std::vector<int> setOf(mesh.vertexCount, none), instanceOf(mesh.vertexCount, none);
  std::vector<symmetry_style::Rgb> color(mesh.vertexCount, symmetry_style::background);
  const size_t symmetryCount = gisd_analysis_symmetry_count(a);
  uint32_t label = 0;
  for (size_t s = 0; s < symmetryCount; ++s) {
    for (size_t i = 0; i < gisd_analysis_instance_count(a, s); ++i, ++label) {
      const uint32_t *vertices = nullptr;
      size_t count = 0;
      check(gisd_analysis_instance_vertices(a, s, i, &vertices, &count), "instance vertices");
      for (size_t k = 0; k < count; ++k) {
        const uint32_t v = vertices[k];
        if (setOf[v] != none) continue;
        setOf[v] = int(s);
        instanceOf[v] = int(i);
        color[v] = symmetry_style::labelColor(label);
      }
    }
  }

  const auto &red = mesh.property("red"), &green = mesh.property("green"),
             &blue = mesh.property("blue"), &quality = mesh.property("quality");
  // The .mlx script's quality: exact in float for ids below 1024.
  constexpr int idBase = 1024;
  size_t wrongColor = 0, wrongAttribute = 0, labelled = 0;
  // Found groups (set, instance) → their vertices, from the PLY.
  std::map<std::pair<int, int>, std::vector<uint32_t>> groups;
  for (size_t v = 0; v < mesh.vertexCount; ++v) {
    const symmetry_style::Rgb c{uint8_t(red[v]), uint8_t(green[v]), uint8_t(blue[v])};
    wrongColor += !(c == color[v]);
    wrongAttribute += quality[v] != double(setOf[v] * idBase + instanceOf[v]);
    if (setOf[v] == none) continue;
    ++labelled;
    groups[{setOf[v], instanceOf[v]}].push_back(uint32_t(v));
  }
  if (label >= uint32_t(idBase)) throw std::runtime_error("too many instances for the check");

  std::ifstream in(gtPath);
  if (!in) throw std::runtime_error("cannot open " + gtPath);
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  // Scene parts 0 .. truthCount - 1 are the ground-truth instances, then the distractors.
  std::vector<std::vector<uint32_t>> parts = readParts(text, "instances");
  const size_t truthCount = parts.size();
  for (auto &distractor : readParts(text, "distractors")) parts.push_back(std::move(distractor));
  if (truthCount < 2) throw std::runtime_error(gtPath + " has fewer than two instances");
  std::vector<int> partOf(mesh.vertexCount, none);
  for (size_t t = 0; t < parts.size(); ++t)
    for (uint32_t v : parts[t]) {
      if (v >= mesh.vertexCount) throw std::runtime_error("a ground-truth vertex out of range");
      partOf[v] = int(t);
    }

  size_t impure = 0, inDistractors = 0;
  std::map<int, std::vector<bool>> truthFoundBySet;  // set → ground-truth instances it hits
  for (const auto &[id, vertices] : groups) {
    std::map<int, size_t> counts;
    for (uint32_t v : vertices) ++counts[partOf[v]];
    int dominant = none;
    size_t best = 0;
    for (const auto &[t, n] : counts)
      if (t != none && n > best) dominant = t, best = n;
    const double purity = double(best) / double(vertices.size());
    const bool distractor = dominant >= int(truthCount);
    impure += !distractor && purity < minPurity;
    inDistractors += distractor;
    std::vector<bool> &found = truthFoundBySet[id.first];
    found.resize(truthCount, false);
    if (dominant != none && !distractor && purity >= minPurity) found[size_t(dominant)] = true;
    std::printf("symmetry %d instance %d: %zu vertices, %.1f%% in %s %d\n", id.first, id.second,
                vertices.size(), 100.0 * purity,
                distractor ? "distractor" : "ground-truth instance",
                distractor ? dominant - int(truthCount) : dominant);
  }
  const std::vector<bool> &best = truthFoundBySet[0];
  const size_t bestCovers = size_t(std::count(best.begin(), best.end(), true));
  std::printf(
      "symmetries: %zu sets, %u instances, %zu of %zu vertices labelled; %zu wrong colours, "
      "%zu wrong attributes; %zu instances below %.0f%% in their ground-truth instance, %zu "
      "in distractors; the best set has instances in %zu of the %zu ground-truth instances\n",
      symmetryCount, label, labelled, mesh.vertexCount, wrongColor, wrongAttribute, impure,
      100.0 * minPurity, inDistractors, bestCovers, truthCount);
  // Several instances of one set may lie in one ground-truth instance (the leaves are
  // mirror-symmetric themselves, and gisd finds their halves), so distinctness is not
  // required; the best set must reach every ground-truth instance.
  return wrongColor == 0 && wrongAttribute == 0 && impure == 0 && bestCovers == truthCount ? 0 : 1;
}

Options parseOptions(int argc, char **argv, int first) {
  const std::map<std::string, double gisd_params::*> overridable{
      {"--mls-support", &gisd_params::mls_support},
      {"--crease-threshold", &gisd_params::crease_threshold},
      {"--crease-seed-factor", &gisd_params::crease_seed_factor},
      {"--gaussian-threshold", &gisd_params::gaussian_threshold},
      {"--min-edge-score", &gisd_params::min_edge_score},
      {"--residual-threshold", &gisd_params::residual_threshold},
      {"--min-instance-fraction", &gisd_params::min_instance_fraction}};
  const auto asFloat = [](const std::string &text) { return double(std::stof(text)); };
  Options options;
  for (int i = first; i < argc; i += 2) {
    if (i + 1 >= argc) throw std::invalid_argument(std::string("no value for ") + argv[i]);
    const std::string name = argv[i], value = argv[i + 1];
    if (name == "--preset") {
      const std::map<std::string, gisd_preset> presets{{"generalized", GISD_PRESET_GENERALIZED},
                                                       {"isometric", GISD_PRESET_ISOMETRIC},
                                                       {"intrinsic", GISD_PRESET_INTRINSIC}};
      const auto it = presets.find(value);
      if (it == presets.end()) throw std::invalid_argument("unknown preset " + value);
      options.preset = it->second;
    } else if (name == "--scale") {
      options.scale = asFloat(value);
    } else if (name == "--seed") {
      options.seed = std::stoull(value);
    } else if (name == "--line-width") {
      options.lineWidth = asFloat(value);
    } else if (overridable.count(name)) {
      if (asFloat(value) != 0.0)
        options.overrides.emplace_back(overridable.at(name), asFloat(value));
    } else {
      throw std::invalid_argument("unknown option " + name);
    }
  }
  return options;
}

}  // namespace

int main(int argc, char **argv) {
  try {
    const std::string mode = argc > 2 ? argv[1] : "";
    if (mode == "curvature" && argc > 3)
      return checkCurvature(readPly(argv[2]), argv[3], parseOptions(argc, argv, 4));
    if (mode == "features") return checkFeatures(readPly(argv[2]), parseOptions(argc, argv, 3));
    if (mode == "symmetries" && argc > 3)
      return checkSymmetries(readPly(argv[2]), argv[3], parseOptions(argc, argv, 4));
    std::fprintf(stderr,
                 "usage: %s curvature OUT.ply k1|k2|gaussian|crease [OPTIONS]\n"
                 "       %s features OUT.ply [OPTIONS]\n"
                 "       %s symmetries OUT.ply GT.json [OPTIONS]\n",
                 argv[0], argv[0], argv[0]);
  } catch (const std::exception &e) {
    std::fprintf(stderr, "gisd_meshlab_check: %s\n", e.what());
  }
  return 2;
}
