#!/usr/bin/env bash
# The project's one test command (the README's, and what .ci/run calls):
#
#   bash scripts/test.sh
#
# On a Debian machine with only the Rust toolchain it first installs the Debian packages the
# C++ build needs (as root, or through sudo), then fetches CGAL's data set, and runs in order:
# rustfmt, clippy, the Rust tests, the CMake build and the C++ tests (ctest). Stops at the
# first failure. GISD_JOBS sets the build parallelism (default 2).
set -euo pipefail

repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$repo"
jobs="${GISD_JOBS:-2}"
build="$repo/build"

# Debian packages of the C++ side: compiler and build tools, the libraries the tests link
# (OpenMesh, CGAL with Eigen, GoogleTest) and binutils for `nm`.
packages=(g++ make cmake binutils pkg-config libopenmesh-dev libcgal-dev libeigen3-dev libgtest-dev)

if [[ -t 1 ]]; then bold=$'\033[1m' plain=$'\033[0m'; else bold='' plain=''; fi
section() {
    printf '\n%s==== %s%s\n' "$bold" "$*" "$plain"
}
section_start=$SECONDS
finish_section() {
    printf -- '---- done in %ds\n' $((SECONDS - section_start))
    section_start=$SECONDS
}

# shellcheck source=lib.sh
source "$(dirname "${BASH_SOURCE[0]}")/lib.sh"

section "Debian packages"
missing=()
for package in "${packages[@]}"; do
    if ! dpkg -s "$package" 2> /dev/null | grep -q '^Status: install ok installed'; then
        missing+=("$package")
    fi
done
# The CGAL data set is downloaded through apt: its package must be known to apt.
if ((${#missing[@]})) || ! apt-cache show libcgal-demo > /dev/null 2>&1; then
    as_root apt-get update
fi
if ((${#missing[@]})); then
    echo "installing: ${missing[*]}"
    as_root env DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends "${missing[@]}"
else
    echo "all present: ${packages[*]}"
fi
finish_section

section "Rust components"
for component in rustfmt clippy; do
    tool=${component/rustfmt/fmt}
    if ! cargo "$tool" --version > /dev/null 2>&1; then
        rustup component add "$component"
    fi
done
cargo --version
cargo fmt --version
cargo clippy --version
finish_section

section "CGAL data set"
bash scripts/fetch-cgal-data.sh "$repo/data/cgal"
finish_section

section "cargo fmt --check"
cargo fmt --check
finish_section

section "cargo clippy --all-targets -- -D warnings"
cargo clippy --all-targets -- -D warnings
finish_section

section "cargo test --release"
# The CGAL data was fetched above: tests that use it must not skip.
GISD_REQUIRE_CGAL_DATA=1 cargo test --release
finish_section

section "CMake configure and build ($build)"
bash scripts/meshlab-setup.sh "$build/meshlab-source"
cmake -S "$repo" -B "$build" -DCMAKE_BUILD_TYPE=Release -DGISD_BUILD_TESTS=ON \
    -DGISD_BUILD_MESHLAB_PLUGIN=ON \
    -DGISD_CGAL_DATA_DIR="$repo/data/cgal"
cmake --build "$build" -j "$jobs"
finish_section

section "ctest"
ctest --test-dir "$build" --output-on-failure -j "$jobs"
finish_section

bash scripts/test-python.sh

bash scripts/hardening.sh
printf '\n%sAll tests passed.%s\n' "$bold" "$plain"
