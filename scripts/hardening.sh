#!/usr/bin/env bash
# Issue 10's checks that need more than `cargo test` (called by scripts/test.sh after ctest,
# so the regular CMake build in build/ exists; runs on its own too):
#
#   1. every `unsafe` block carries a `// SAFETY:` comment (clippy's
#      undocumented_unsafe_blocks lint, denied);
#   2. a bounded fuzzing run: 50 s per target, 3 targets (scripts/fuzz.sh; the long run is
#      `bash scripts/fuzz.sh 3600`);
#   3. the C++ tests of the C API (bad_input_tests, mesh_tests) built with
#      -DGISD_SANITIZE=address,undefined in target/cmake-sanitize and run: any
#      AddressSanitizer, LeakSanitizer or UndefinedBehaviorSanitizer report fails;
#   4. the same tests of the regular build under valgrind memcheck: any error or leak
#      (definite, indirect or possible) fails; scripts/valgrind.supp holds the three
#      suppressions, each with its reason.
#
# curvature_cgal_tests is left out of 3 and 4: it calls the same C API entry points as
# mesh_tests, on 20k-vertex meshes through CGAL's jet fitting, which would take most of the
# time budget under memcheck without exercising anything new on gisd's side.
#
# GISD_JOBS sets the build parallelism (default 2). Needs root or sudo to install valgrind
# when it is missing.
set -euo pipefail

repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$repo"
# shellcheck source=lib.sh
source scripts/lib.sh
jobs="${GISD_JOBS:-2}"
tests=(bad_input_tests mesh_tests)
export GISD_CGAL_DATA="$repo/data/cgal"
bash scripts/fetch-cgal-data.sh "$GISD_CGAL_DATA" > /dev/null

step_start=$SECONDS
step() {
    printf '\n==== hardening: %s\n' "$*"
}
done_step() {
    printf -- '---- done in %ds\n' $((SECONDS - step_start))
    step_start=$SECONDS
}

step "SAFETY comments on every unsafe block"
cargo clippy --all-targets -- -D warnings -D clippy::undocumented_unsafe_blocks
done_step

step "fuzzing, 50 s per target"
bash scripts/fuzz.sh 50
done_step

step "C++ tests under AddressSanitizer + UndefinedBehaviorSanitizer"
sanitize="$repo/target/cmake-sanitize"
cmake -S "$repo" -B "$sanitize" -DCMAKE_BUILD_TYPE=Release -DGISD_BUILD_TESTS=ON \
    -DGISD_SANITIZE=address,undefined -DGISD_CGAL_DATA_DIR="$repo/data/cgal" > /dev/null
cmake --build "$sanitize" -j "$jobs" --target "${tests[@]}"
for t in "${tests[@]}"; do
    ASAN_OPTIONS=detect_leaks=1:abort_on_error=1:strict_string_checks=1 \
        UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
        "$sanitize/cpp_tests/$t" --gtest_brief=1
done
done_step

step "C++ tests under valgrind memcheck"
if ! command -v valgrind > /dev/null; then
    as_root env DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends valgrind
fi
cmake --build "$repo/build" -j "$jobs" --target "${tests[@]}"
for t in "${tests[@]}"; do
    valgrind --tool=memcheck --leak-check=full --show-leak-kinds=definite,indirect,possible \
        --errors-for-leak-kinds=definite,indirect,possible --error-exitcode=99 \
        --suppressions="$repo/scripts/valgrind.supp" --quiet \
        "$repo/build/cpp_tests/$t" --gtest_brief=1
done
done_step
