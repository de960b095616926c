// How the feature-lines filter paints the mesh: shared by the plugin and its test checker.
#ifndef GISD_MESHLAB_FEATURE_STYLE_H
#define GISD_MESHLAB_FEATURE_STYLE_H

#include <gisd.h>

#include <cstdint>

namespace feature_style {

/// An opaque vertex colour.
struct Rgb {
  uint8_t r, g, b;
};

constexpr bool operator==(Rgb x, Rgb y) { return x.r == y.r && x.g == y.g && x.b == y.b; }

/// Vertices away from every feature.
constexpr Rgb background{200, 200, 200};
/// Vertices within the line half-width of a feature-graph edge (these are also selected).
constexpr Rgb line{220, 30, 30};
/// Around feature-graph vertices, by kind.
constexpr Rgb crossing{30, 80, 230};
constexpr Rgb deadEnd{20, 170, 60};
constexpr Rgb ellipticPeak{255, 160, 0};
constexpr Rgb hyperbolicPeak{160, 40, 200};

/// Feature-graph vertices are painted within this multiple of the line half-width.
constexpr double markerWidthFactor = 2.0;

/// The colour of a feature-graph vertex.
inline Rgb vertexColor(const gisd_feature_vertex &v) {
  switch (v.kind) {
    case GISD_FEATURE_KIND_CROSSING:
      return crossing;
    case GISD_FEATURE_KIND_DEAD_END:
      return deadEnd;
    case GISD_FEATURE_KIND_PEAK:
      break;
  }
  return v.sign > 0 ? ellipticPeak : hyperbolicPeak;
}

}  // namespace feature_style

#endif
