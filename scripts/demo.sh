#!/usr/bin/env bash
# The README's demo command: builds the gisd command-line tool and runs `gisd demo`, which
# analyses an embedded scene (no input file, no Debian packages needed).
#
#   bash scripts/demo.sh [extra arguments of `gisd demo`]
set -euo pipefail

cd "$(dirname "${BASH_SOURCE[0]}")/.."
exec cargo run --release --bin gisd -- demo "$@"
