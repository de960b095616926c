#!/usr/bin/env bash
# The README's demo command: builds the gisd command-line tool and runs `gisd demo`, which
# analyses an embedded scene (no input file, no Debian packages needed). Its output files
# are written to the current folder.
#
#   bash scripts/demo.sh [extra arguments of `gisd demo`]
set -euo pipefail

repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
exec cargo run --release --manifest-path "$repo/Cargo.toml" --bin gisd -- demo "$@"
