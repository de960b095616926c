// How the detect-symmetries filter labels and paints the mesh: shared by the plugin and its
// test checker.
#ifndef GISD_MESHLAB_SYMMETRY_STYLE_H
#define GISD_MESHLAB_SYMMETRY_STYLE_H

#include <cmath>
#include <cstdint>

#include "feature_style.h"

namespace symmetry_style {

/// An opaque vertex colour (the feature filter's).
using Rgb = feature_style::Rgb;

/// Vertices in no instance.
constexpr Rgb background{160, 160, 160};

/// Per-vertex float attributes (MeshLab's PLY exporter writes float ones only): the vertex's
/// symmetry set and its instance in that set, -1 for none. Where instances of several sets
/// overlap, the earlier (better) set wins.
constexpr const char *setAttribute = "gisd_symmetry";
constexpr const char *instanceAttribute = "gisd_instance";

/// The colour of instance label `label` (instances numbered through all sets, best set
/// first): the palette of `gisd detect --ply` (gisd::io::label_color), hues advancing by the
/// golden ratio at saturation 0.65 and value 0.95.
inline Rgb labelColor(uint32_t label) {
  const double goldenRatioConjugate = 0.6180339887498949;
  const double h = std::fmod(double(label) * goldenRatioConjugate, 1.0), s = 0.65, v = 0.95;
  const double sector = std::floor(h * 6.0), f = h * 6.0 - sector;
  const double p = v * (1.0 - s), q = v * (1.0 - s * f), t = v * (1.0 - s * (1.0 - f));
  // HSV to RGB: (r, g, b) by the hue's sextant.
  const double rgb[6][3] = {{v, t, p}, {q, v, p}, {p, v, t}, {p, q, v}, {t, p, v}, {v, p, q}};
  const double *c = rgb[int(sector) % 6];
  const auto byte = [](double x) {
    return uint8_t(std::fmin(std::fmax(std::round(x * 255.0), 0.0), 255.0));
  };
  return Rgb{byte(c[0]), byte(c[1]), byte(c[2])};
}

}  // namespace symmetry_style

#endif
