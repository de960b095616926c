#!/usr/bin/env bash
# Coverage-guided fuzzing of gisd: libFuzzer (the libfuzzer-sys crate) driving the targets in
# fuzz/fuzz_targets/: read_mesh (PLY/OBJ/OFF readers + validation), surface (the C API's
# surface constructors) and analysis (a small end-to-end run up to the last stage).
#
#   bash scripts/fuzz.sh                  # 50 s per target (what scripts/hardening.sh runs)
#   bash scripts/fuzz.sh 3600             # the long run: an hour per target
#   bash scripts/fuzz.sh 600 read_mesh    # one target
#
# Stable rustc only: the SanitizerCoverage instrumentation libFuzzer needs is requested with
# stable codegen flags (-Cpasses=sancov-module, -Cllvm-args=...), as cargo-fuzz does with
# `--sanitizer none`, so neither nightly nor cargo-fuzz is needed (Rust code is not built
# with AddressSanitizer: that needs -Zsanitizer; debug assertions and overflow checks are
# on instead). --target keeps the flags off build scripts and proc macros.
#
# New corpus entries go to fuzz/corpus/TARGET (not committed), the committed seeds are read
# from fuzz/seeds/TARGET. A crash, timeout (10 s) or memory blow-up (2 GB) fails the script
# and leaves the input in fuzz/artifacts/TARGET/; copy it to fuzz/seeds/TARGET/ under a name
# saying what it found before fixing it: tests/fuzz_regressions.rs replays every seed
# through the target's harness (fuzz/harness/TARGET.rs) in `cargo test`.
set -euo pipefail

repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$repo/fuzz"
seconds="${1:-50}"
shift || true
targets=("$@")
if ((${#targets[@]} == 0)); then
    targets=(read_mesh surface analysis)
fi

host="$(rustc -vV | sed -n 's/^host: //p')"
export RUSTFLAGS="-Cpasses=sancov-module -Cllvm-args=-sanitizer-coverage-level=4 \
-Cllvm-args=-sanitizer-coverage-inline-8bit-counters -Cllvm-args=-sanitizer-coverage-pc-table \
-Cllvm-args=-sanitizer-coverage-trace-compares --cfg fuzzing"
cargo build --release --target "$host" --bins
for target in "${targets[@]}"; do
    mkdir -p "corpus/$target" "artifacts/$target"
    corpora=("corpus/$target")
    if [[ -d "seeds/$target" ]]; then corpora+=("seeds/$target"); fi
    echo "fuzzing $target for ${seconds}s"
    # The fuzzer's own exit status decides (a fuzzer that fails to start or errors without
    # writing an artifact must not pass); grep only filters its output.
    status=0
    "target/$host/release/$target" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 \
        -max_len=4096 -print_final_stats=1 -artifact_prefix="artifacts/$target/" "${corpora[@]}" \
        > "artifacts/$target.log" 2>&1 || status=$?
    grep -E '^(#[0-9]+ +DONE|stat::number_of_executed_units|stat::peak_rss_mb|==|SUMMARY|.*(panicked|ERROR|Test unit written))' \
        "artifacts/$target.log" || true
    if compgen -G "artifacts/$target/*" > /dev/null; then
        echo "fuzz.sh: $target found a failing input:" artifacts/"$target"/* >&2
        exit 1
    fi
    if ((status != 0)); then
        echo "fuzz.sh: $target exited with status $status (log: fuzz/artifacts/$target.log)" >&2
        tail -20 "artifacts/$target.log" >&2
        exit 1
    fi
done
