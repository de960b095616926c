/*
 * analyse_ply: runs gisd's pipeline on a PLY file through the C API and prints what it
 * found: the scale, the samples, the curvature range, the feature graph and the dense
 * symmetries with their instances.
 *
 *   analyse_ply FILE.ply [generalized|isometric|intrinsic]
 *
 * A PLY with faces is analysed as a triangle mesh (polygons are split into fans), one
 * without as a point cloud (with its nx, ny, nz normals when present). ASCII and binary
 * (little- and big-endian) PLY are read. Exit status: 0 on success, 1 when the file cannot
 * be read, 2 for bad arguments, 3 when gisd reports an error (its message is printed).
 *
 * Plain C99 and the C API of gisd.h only: build it with
 *   cc -std=c99 analyse_ply.c $(pkg-config --cflags --libs gisd) -o analyse_ply
 * or in CMake with find_package(gisd) and target_link_libraries(... gisd::gisd).
 */
#include <gisd.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* ---- a small PLY reader -------------------------------------------------------------- */

enum ply_format { PLY_ASCII, PLY_BINARY_LE, PLY_BINARY_BE };
enum ply_type { T_NONE, T_I8, T_U8, T_I16, T_U16, T_I32, T_U32, T_F32, T_F64 };

/* One property of an element: a scalar, or a list (count type `count`, items `type`). */
struct ply_property {
  char name[64];
  enum ply_type type;
  enum ply_type count; /* T_NONE for a scalar */
};

struct ply_element {
  char name[64];
  size_t n;
  size_t n_props;
  struct ply_property props[32];
};

/* What the analysis needs: vertex positions (and normals when all three are present) and
 * triangles. */
struct mesh {
  double *xyz;
  double *normals;
  size_t n_vertices;
  uint32_t *triangles;
  size_t n_triangles;
};

static enum ply_type ply_type_of(const char *s) {
  static const struct {
    const char *name;
    enum ply_type type;
  } names[] = {{"char", T_I8},   {"int8", T_I8},     {"uchar", T_U8},   {"uint8", T_U8},
               {"short", T_I16}, {"int16", T_I16},   {"ushort", T_U16}, {"uint16", T_U16},
               {"int", T_I32},   {"int32", T_I32},   {"uint", T_U32},   {"uint32", T_U32},
               {"float", T_F32}, {"float32", T_F32}, {"double", T_F64}, {"float64", T_F64}};
  size_t i;
  for (i = 0; i < sizeof names / sizeof names[0]; ++i) {
    if (strcmp(s, names[i].name) == 0) return names[i].type;
  }
  return T_NONE;
}

static size_t ply_type_size(enum ply_type t) {
  static const size_t sizes[] = {0, 1, 1, 2, 2, 4, 4, 4, 8};
  return sizes[t];
}

/* Reads one value of type `t`; returns 0 at the end of the file or on malformed input. */
static int ply_read(FILE *f, enum ply_format format, enum ply_type t, double *out) {
  unsigned char b[8];
  size_t size = ply_type_size(t);
  size_t i;
  if (format == PLY_ASCII) return fscanf(f, "%lf", out) == 1;
  if (fread(b, 1, size, f) != size) return 0;
  {
    /* Byte order of this machine: reverse when it differs from the file's. */
    const uint16_t one = 1;
    const int little = *(const unsigned char *)&one == 1;
    if (little != (format == PLY_BINARY_LE)) {
      for (i = 0; i < size / 2; ++i) {
        unsigned char c = b[i];
        b[i] = b[size - 1 - i];
        b[size - 1 - i] = c;
      }
    }
  }
  {
    /* Type punning through a union is well defined in C99; memcpy fills it from the bytes. */
    union {
      int8_t i8;
      uint8_t u8;
      int16_t i16;
      uint16_t u16;
      int32_t i32;
      uint32_t u32;
      float f32;
      double f64;
    } v;
    memcpy(&v, b, size);
    switch (t) {
      case T_I8: *out = v.i8; break;
      case T_U8: *out = v.u8; break;
      case T_I16: *out = v.i16; break;
      case T_U16: *out = v.u16; break;
      case T_I32: *out = v.i32; break;
      case T_U32: *out = v.u32; break;
      case T_F32: *out = v.f32; break;
      case T_F64: *out = v.f64; break;
      default: return 0;
    }
  }
  return 1;
}

/* Appends triangle (a, b, c), growing the array as needed. */
static int push_triangle(struct mesh *m, size_t *capacity, uint32_t a, uint32_t b, uint32_t c) {
  if (m->n_triangles == *capacity) {
    size_t grown = *capacity ? 2 * *capacity : 1024;
    uint32_t *t = realloc(m->triangles, 3 * grown * sizeof *t);
    if (!t) return 0;
    m->triangles = t;
    *capacity = grown;
  }
  m->triangles[3 * m->n_triangles] = a;
  m->triangles[3 * m->n_triangles + 1] = b;
  m->triangles[3 * m->n_triangles + 2] = c;
  ++m->n_triangles;
  return 1;
}

/* Reads the elements' data: vertices' x y z (nx ny nz), faces' vertex_indices; other
 * elements and properties are read and dropped. */
static int read_body(FILE *f, enum ply_format format, const struct ply_element *elements,
                     size_t n_elements, struct mesh *m) {
  size_t capacity = 0;
  size_t e, i, p, k;
  for (e = 0; e < n_elements; ++e) {
    const struct ply_element *el = &elements[e];
    const int is_vertex = strcmp(el->name, "vertex") == 0;
    const int is_face = strcmp(el->name, "face") == 0;
    int slot[32]; /* vertex: 0-2 position, 3-5 normal, -1 other */
    int normals = 0;
    for (p = 0; p < el->n_props; ++p) {
      static const char *const wanted[] = {"x", "y", "z", "nx", "ny", "nz"};
      slot[p] = -1;
      for (k = 0; is_vertex && k < 6; ++k) {
        if (strcmp(el->props[p].name, wanted[k]) == 0) slot[p] = (int)k;
      }
      normals += slot[p] >= 3;
    }
    if (is_vertex) {
      if (el->n > SIZE_MAX / (3 * sizeof(double)) - 1) return 0;
      m->n_vertices = el->n;
      m->xyz = calloc(3 * el->n + 1, sizeof *m->xyz);
      m->normals = normals == 3 ? calloc(3 * el->n + 1, sizeof *m->normals) : NULL;
      if (!m->xyz || (normals == 3 && !m->normals)) return 0;
    }
    for (i = 0; i < el->n; ++i) {
      for (p = 0; p < el->n_props; ++p) {
        const struct ply_property *prop = &el->props[p];
        double v, count;
        if (prop->count == T_NONE) {
          if (!ply_read(f, format, prop->type, &v)) return 0;
          if (is_vertex && slot[p] >= 0 && slot[p] < 3) m->xyz[3 * i + slot[p]] = v;
          if (is_vertex && slot[p] >= 3 && m->normals) m->normals[3 * i + slot[p] - 3] = v;
          continue;
        }
        if (!ply_read(f, format, prop->count, &count) || count < 0) return 0;
        {
          const int indices = is_face && (strcmp(prop->name, "vertex_indices") == 0 ||
                                          strcmp(prop->name, "vertex_index") == 0);
          uint32_t first = 0, previous = 0;
          for (k = 0; k < (size_t)count; ++k) {
            if (!ply_read(f, format, prop->type, &v)) return 0;
            if (!indices) continue;
            if (v < 0 || v > UINT32_MAX) return 0;
            if (k == 0) first = (uint32_t)v;
            if (k >= 2 && !push_triangle(m, &capacity, first, previous, (uint32_t)v)) return 0;
            previous = (uint32_t)v;
          }
        }
      }
    }
  }
  return 1;
}

/* Reads `path` into `m`; prints the reason and returns 0 (with `m` empty) on failure. */
static int read_ply(const char *path, struct mesh *m) {
  char line[512], word[64], a[64], b[64], c[64];
  struct ply_element *elements = NULL;
  size_t n_elements = 0;
  enum ply_format format = PLY_ASCII;
  int read_ok = 0;
  FILE *f = fopen(path, "rb");
  memset(m, 0, sizeof *m);
  if (!f) {
    perror(path);
    return 0;
  }
  if (!fgets(line, sizeof line, f) || strncmp(line, "ply", 3) != 0) goto bad;
  elements = calloc(16, sizeof *elements);
  if (!elements) goto bad;
  while (fgets(line, sizeof line, f)) {
    if (sscanf(line, "%63s", word) != 1) continue;
    if (strcmp(word, "end_header") == 0) {
      read_ok = read_body(f, format, elements, n_elements, m);
      break;
    } else if (strcmp(word, "format") == 0 && sscanf(line, "%*s %63s", a) == 1) {
      if (strcmp(a, "ascii") == 0)
        format = PLY_ASCII;
      else if (strcmp(a, "binary_little_endian") == 0)
        format = PLY_BINARY_LE;
      else if (strcmp(a, "binary_big_endian") == 0)
        format = PLY_BINARY_BE;
      else
        goto bad;
    } else if (strcmp(word, "element") == 0) {
      unsigned long n;
      if (n_elements == 16 || sscanf(line, "%*s %63s %lu", a, &n) != 2) goto bad;
      strcpy(elements[n_elements].name, a);
      elements[n_elements++].n = n;
    } else if (strcmp(word, "property") == 0) {
      struct ply_element *el = n_elements ? &elements[n_elements - 1] : NULL;
      struct ply_property *prop;
      if (!el || el->n_props == 32) goto bad;
      prop = &el->props[el->n_props++];
      if (sscanf(line, "%*s list %63s %63s %63s", a, b, c) == 3) {
        prop->count = ply_type_of(a);
        prop->type = ply_type_of(b);
        strcpy(prop->name, c);
        if (prop->count == T_NONE || prop->type == T_NONE) goto bad;
      } else if (sscanf(line, "%*s %63s %63s", a, b) == 2) {
        prop->count = T_NONE;
        prop->type = ply_type_of(a);
        strcpy(prop->name, b);
        if (prop->type == T_NONE) goto bad;
      } else {
        goto bad;
      }
    }
  }
bad:
  if (!read_ok) {
    fprintf(stderr, "%s: not a PLY file this reader understands, or truncated\n", path);
    free(m->xyz);
    free(m->normals);
    free(m->triangles);
    memset(m, 0, sizeof *m);
  }
  free(elements);
  fclose(f);
  return read_ok;
}

/* ---- the analysis -------------------------------------------------------------------- */

/* Prints `call`'s failure with gisd's message; returns whether it succeeded. */
static int ok(gisd_status status, const char *call) {
  if (status == GISD_STATUS_OK) return 1;
  fprintf(stderr, "%s failed (%s): %s\n", call, gisd_status_name(status),
          gisd_last_error_message());
  return 0;
}

/* Progress on stderr: one line per stage. */
static int report(gisd_stage stage, double fraction, void *user_data) {
  int *last = user_data;
  if (fraction >= 1.0 && *last != (int)stage) {
    static const char *const names[] = {"samples", "curvature", "features", "matching",
                                        "symmetries"};
    fprintf(stderr, "  %s done\n", names[stage]);
    *last = (int)stage;
  }
  return 0;
}

static void print_curvature(const gisd_analysis *analysis) {
  const gisd_curvature *c = NULL;
  size_t n = 0, i;
  double lo = 0.0, hi = 0.0, mean_abs = 0.0;
  if (!ok(gisd_analysis_sample_curvature(analysis, &c, &n), "gisd_analysis_sample_curvature")) {
    return;
  }
  for (i = 0; i < n; ++i) {
    if (i == 0 || c[i].k1 < lo) lo = c[i].k1;
    if (i == 0 || c[i].k1 > hi) hi = c[i].k1;
    mean_abs += c[i].k1 < 0 ? -c[i].k1 : c[i].k1;
  }
  printf("curvature: k1 in [%g, %g], mean |k1| %g (1/model units)\n", lo, hi,
         n ? mean_abs / (double)n : 0.0);
}

static void print_features(const gisd_analysis *analysis) {
  const gisd_feature_vertex *v = NULL;
  const gisd_feature_edge *e = NULL;
  size_t n_v = 0, n_e = 0, i;
  size_t kinds[3] = {0, 0, 0};
  double length = 0.0;
  if (!ok(gisd_analysis_feature_vertices(analysis, &v, &n_v), "gisd_analysis_feature_vertices") ||
      !ok(gisd_analysis_feature_edges(analysis, &e, &n_e), "gisd_analysis_feature_edges")) {
    return;
  }
  for (i = 0; i < n_v; ++i) ++kinds[v[i].kind];
  for (i = 0; i < n_e; ++i) length += e[i].length;
  printf(
      "feature graph: %lu vertices (%lu crossings, %lu dead ends, %lu peaks), %lu edges, "
      "total length %g\n",
      (unsigned long)n_v, (unsigned long)kinds[GISD_FEATURE_KIND_CROSSING],
      (unsigned long)kinds[GISD_FEATURE_KIND_DEAD_END],
      (unsigned long)kinds[GISD_FEATURE_KIND_PEAK], (unsigned long)n_e, length);
  for (i = 0; i < n_e && i < 10; ++i) {
    printf("  edge %lu: %u -> %u, length %g, geodesic curvature %g, %lu polyline points\n",
           (unsigned long)i, e[i].from, e[i].to, e[i].length, e[i].curvature,
           (unsigned long)e[i].polyline_count);
  }
  if (n_e > 10) printf("  ... %lu more edges\n", (unsigned long)(n_e - 10));
}

/* The dense symmetries, best first, with each instance's size, orientation and residual. */
static int print_symmetries(const gisd_analysis *analysis) {
  const size_t n_s = gisd_analysis_symmetry_count(analysis);
  size_t s, i;
  printf("symmetries: %lu\n", (unsigned long)n_s);
  for (s = 0; s < n_s; ++s) {
    const size_t n_i = gisd_analysis_instance_count(analysis, s);
    double score = 0.0;
    if (!ok(gisd_analysis_symmetry_score(analysis, s, &score), "gisd_analysis_symmetry_score")) {
      return 0;
    }
    printf("  symmetry %lu: score %g, %lu instances\n", (unsigned long)s, score,
           (unsigned long)n_i);
    for (i = 0; i < n_i; ++i) {
      const uint32_t *vertices = NULL;
      size_t n_v = 0;
      uint32_t mirrored = 0;
      double residual = 0.0;
      if (!ok(gisd_analysis_instance(analysis, s, i, &mirrored, &residual),
              "gisd_analysis_instance") ||
          !ok(gisd_analysis_instance_vertices(analysis, s, i, &vertices, &n_v),
              "gisd_analysis_instance_vertices")) {
        return 0;
      }
      printf("    instance %lu: %lu vertices (first %lu)%s, residual %g model units\n",
             (unsigned long)i, (unsigned long)n_v, n_v ? (unsigned long)vertices[0] : 0UL,
             mirrored ? ", mirrored" : "", residual);
    }
  }
  return 1;
}

int main(int argc, char **argv) {
  static const char *const presets[] = {"generalized", "isometric", "intrinsic"};
  gisd_preset preset = GISD_PRESET_GENERALIZED;
  struct mesh m;
  gisd_surface *surface = NULL;
  gisd_analysis *analysis = NULL;
  gisd_params params;
  int last_stage = -1;
  int status = 3;
  if (argc < 2 || argc > 3) {
    fprintf(stderr, "usage: %s FILE.ply [generalized|isometric|intrinsic]\n", argv[0]);
    return 2;
  }
  if (argc == 3) {
    int p;
    for (p = 0; p < 3 && strcmp(argv[2], presets[p]) != 0; ++p) continue;
    if (p == 3) {
      fprintf(stderr, "unknown preset '%s'\n", argv[2]);
      return 2;
    }
    preset = (gisd_preset)p;
  }
  if (!read_ply(argv[1], &m)) return 1;
  printf("gisd %s: %s, %lu vertices, %lu triangles, preset %s\n", gisd_version(), argv[1],
         (unsigned long)m.n_vertices, (unsigned long)m.n_triangles, presets[preset]);

  if (!(m.n_triangles
            ? ok(gisd_surface_from_mesh(m.xyz, m.n_vertices, m.triangles, m.n_triangles, &surface),
                 "gisd_surface_from_mesh")
            : ok(gisd_surface_from_points(m.xyz, m.normals, m.n_vertices, &surface),
                 "gisd_surface_from_points")) ||
      !ok(gisd_params_default(preset, &params), "gisd_params_default") ||
      !ok(gisd_analysis_new(surface, &params, &analysis), "gisd_analysis_new")) {
    goto done;
  }
  /* The analysis keeps what it needs of the surface, and the input was copied. */
  gisd_surface_free(surface);
  surface = NULL;
  free(m.xyz);
  free(m.normals);
  free(m.triangles);
  memset(&m, 0, sizeof m);

  if (!ok(gisd_analysis_run(analysis, GISD_STAGE_SYMMETRIES, report, &last_stage),
          "gisd_analysis_run")) {
    goto done;
  }
  printf("scale: %g model units, %lu samples\n", gisd_analysis_scale(analysis),
         (unsigned long)gisd_analysis_sample_count(analysis));
  print_curvature(analysis);
  print_features(analysis);
  if (print_symmetries(analysis)) status = 0;
done:
  gisd_analysis_free(analysis);
  gisd_surface_free(surface);
  free(m.xyz);
  free(m.normals);
  free(m.triangles);
  return status;
}
