/* An installed gisd used from C: the header and library versions agree, and the curvature of
 * a sampled unit sphere is 1. Prints "consumer: ok" and exits 0 on success. */
#include <gisd.h>
#include <math.h>
#include <stdio.h>
#include <string.h>

#define N 4000

int main(void) {
  static double xyz[3 * N];
  gisd_surface *surface = NULL;
  gisd_analysis *analysis = NULL;
  const gisd_curvature *c = NULL;
  size_t count = 0, i;
  double mean = 0.0;
  if (strcmp(gisd_version(), GISD_VERSION_STRING) != 0) {
    fprintf(stderr, "library %s, header %s\n", gisd_version(), GISD_VERSION_STRING);
    return 1;
  }
  /* Fibonacci sphere: nearly uniform points; the outward normal of each is its position. */
  for (i = 0; i < N; ++i) {
    const double z = 1.0 - 2.0 * ((double)i + 0.5) / N;
    const double r = sqrt(1.0 - z * z);
    const double a = 2.399963229728653 * (double)i;
    xyz[3 * i] = r * cos(a);
    xyz[3 * i + 1] = r * sin(a);
    xyz[3 * i + 2] = z;
  }
  if (gisd_surface_from_points(xyz, xyz, N, &surface) != GISD_STATUS_OK ||
      gisd_analysis_new(surface, NULL, &analysis) != GISD_STATUS_OK ||
      gisd_analysis_run(analysis, GISD_STAGE_CURVATURE, NULL, NULL) != GISD_STATUS_OK ||
      gisd_analysis_vertex_curvature(analysis, &c, &count) != GISD_STATUS_OK || count != N) {
    fprintf(stderr, "gisd: %s\n", gisd_last_error_message());
    return 1;
  }
  for (i = 0; i < count; ++i) mean += 0.5 * (c[i].k1 + c[i].k2) / (double)count;
  gisd_analysis_free(analysis);
  gisd_surface_free(surface);
  /* The fit's bias on a unit sphere sampled this densely is well under 5%. */
  if (fabs(mean - 1.0) > 0.05) {
    fprintf(stderr, "mean curvature %g, expected 1\n", mean);
    return 1;
  }
  printf("consumer: ok (gisd %s, mean curvature %.4f)\n", gisd_version(), mean);
  return 0;
}
