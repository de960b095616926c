#!/usr/bin/env bash
# The Python binding's tests (bindings/python/tests) against this tree's release library:
#
#   bash scripts/test-python.sh [PYTEST ARGS...]
#
# Builds target/release/libgisd.so (a no-op when current), makes a virtual environment in
# target/python-venv (or, where venv is unavailable, installs for the user) with numpy and
# pytest from PyPI when they are missing, and runs pytest. PYTHON picks the interpreter
# (default python3). Called by scripts/test.sh.
set -euo pipefail

repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$repo"
python="${PYTHON:-python3}"
venv="$repo/target/python-venv"

printf '\n==== Python binding (pytest)\n'
start=$SECONDS

cargo build --release --lib

# A venv without pip (Debian's python3 without python3-venv leaves one) is made again.
if ! "$venv/bin/python" -m pip --version > /dev/null 2>&1; then
    rm -rf "$venv"
    "$python" -m venv "$venv" > /dev/null 2>&1 || rm -rf "$venv"
fi
if [[ -x "$venv/bin/python" ]]; then
    python="$venv/bin/python"
else
    echo "test-python.sh: '$python -m venv' is unavailable; installing with pip --user"
    user=(--user)
    # PEP 668 interpreters (Debian 12) refuse user installs without it.
    export PIP_BREAK_SYSTEM_PACKAGES=1
fi
if ! "$python" -c 'import numpy, pytest' 2> /dev/null; then
    "$python" -m pip install --quiet --disable-pip-version-check ${user[@]+"${user[@]}"} numpy pytest
fi

export GISD_LIBRARY="$repo/target/release/libgisd.so"
export PYTHONPATH="$repo/bindings/python${PYTHONPATH:+:$PYTHONPATH}"
# No bytecode caches in the source tree.
export PYTHONDONTWRITEBYTECODE=1
"$python" -m pytest -p no:cacheprovider bindings/python/tests "$@"
printf -- '---- done in %ds\n' $((SECONDS - start))
