// An installed gisd used from C++ through gisd.hpp: RAII handles, spans and exceptions.
// Prints "consumer: ok" and exits 0 on success.
#include <cmath>
#include <cstdio>
#include <gisd.hpp>
#include <vector>

int main() {
  std::vector<double> xyz;
  for (int i = 0; i < 4000; ++i) {
    const double z = 1.0 - 2.0 * (i + 0.5) / 4000.0;
    const double r = std::sqrt(1.0 - z * z);
    xyz.insert(xyz.end(),
               {r * std::cos(2.399963229728653 * i), r * std::sin(2.399963229728653 * i), z});
  }
  try {
    gisd::Analysis analysis(gisd::Surface::from_points(xyz, xyz));
    double last = -1.0;
    analysis.run(GISD_STAGE_CURVATURE, [&](gisd::Stage, double f) { last = f; });
    double mean = 0.0;
    for (const gisd::Curvature &c : analysis.vertex_curvature()) mean += 0.5 * (c.k1 + c.k2);
    mean /= static_cast<double>(analysis.vertex_curvature().size());
    // As in consumer.c: the fit's bias on this sphere is well under 5%.
    if (std::abs(mean - 1.0) > 0.05 || last != 1.0) {
      std::fprintf(stderr, "mean curvature %g, last progress %g\n", mean, last);
      return 1;
    }
    try {
      gisd::Surface::from_points(std::vector<double>(12, NAN));
      std::fprintf(stderr, "NaN points were accepted\n");
      return 1;
    } catch (const gisd::Error &e) {
      if (e.status() != GISD_STATUS_INVALID_GEOMETRY) throw;
    }
    std::printf("consumer: ok (gisd %s, mean curvature %.4f)\n", gisd::version().c_str(), mean);
  } catch (const gisd::Error &e) {
    std::fprintf(stderr, "gisd: %s\n", e.what());
    return 1;
  }
  return 0;
}
