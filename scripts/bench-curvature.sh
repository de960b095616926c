#!/usr/bin/env bash
# The curvature benchmark (issue 3): builds gisd_bench_curvature (CMake, release) and runs
# CGAL's jet fitting and gisd's curvature stage on the same analytic and CGAL meshes, a
# 1M-vertex sphere and 20k / 1M-point clouds in random order, printing one table.
#
#   bash scripts/bench-curvature.sh [FILTER]     (FILTER: only inputs whose name contains it)
#
# Needs what scripts/test.sh installs (CMake, OpenMesh, CGAL, Eigen, GoogleTest); fetches
# CGAL's data set first. Takes a few minutes; compare ratios within one run on a shared
# machine, not absolute times.
set -euo pipefail

repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="$repo/build"
bash "$repo/scripts/fetch-cgal-data.sh" "$repo/data/cgal"
cmake -S "$repo" -B "$build" -DCMAKE_BUILD_TYPE=Release -DGISD_BUILD_TESTS=ON \
    -DGISD_CGAL_DATA_DIR="$repo/data/cgal" > /dev/null
cmake --build "$build" -j "${GISD_JOBS:-2}" --target gisd_bench_curvature
"$build/cpp_tests/gisd_bench_curvature" "$repo/data/cgal" "$@"
