#!/usr/bin/env bash
# Runs an .mlx script with meshlabserver under Xvfb (MeshLab needs a GL context even
# headless) and then a check command on the output PLY:
#
#   run-filter.sh MESHLABSERVER INPUT SCRIPT OUTPUT.ply [CHECK COMMAND...]
#   run-filter.sh --expect-error REGEX MESHLABSERVER INPUT SCRIPT OUTPUT.ply
#
# With --expect-error the script must fail the ordinary way (meshlabserver's exit(-1), status
# 255, not a crash: 128 + signal) and meshlabserver's log must match REGEX.
set -euo pipefail

expected_error=''
if [[ "${1:-}" == --expect-error ]]; then
    expected_error="$2"
    shift 2
fi
meshlabserver="$1" input="$2" script="$3" output="$4"
shift 4

rm -f "$output"
log="$output.log"
status=0
xvfb-run -a "$meshlabserver" -i "$input" -o "$output" -m vc vq vf vn -s "$script" > "$log" 2>&1 ||
    status=$?
# meshlabserver prints progress without newlines; show the log's lines, one per line.
tr '\r' '\n' < "$log" | grep -v '^$' | tail -n 15

if [[ -n "$expected_error" ]]; then
    if ((status != 255)); then
        echo "run-filter: expected meshlabserver's failure status 255, got $status" >&2
        exit 1
    fi
    if ! grep -Eq "$expected_error" "$log"; then
        echo "run-filter: the log does not match '$expected_error'" >&2
        exit 1
    fi
    echo "run-filter: failed as expected (exit status $status)"
    exit 0
fi
if ((status != 0)); then
    echo "run-filter: meshlabserver exited with status $status" >&2
    exit 1
fi
if [[ ! -s "$output" ]]; then
    echo "run-filter: meshlabserver wrote no $output" >&2
    exit 1
fi
if (($#)); then
    "$@"
fi
