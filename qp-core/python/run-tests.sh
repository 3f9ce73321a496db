#!/usr/bin/env bash
# Build and install the qp_core Python package into a fresh virtual
# environment, then run its pytest suite. CI runs this (.ci/run).
#
#   qp-core/python/run-tests.sh [VENV_DIR]   (default: target/python-test-venv)
#
# Needs python3 (>= 3.9, with venv), the Rust toolchain, PyPI and crates.io.
# The venv is recreated each time; the Rust build reuses the workspace's
# target directory. Set PYTHON to pick the interpreter (default: python3).
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(cd "$here/../.." && pwd)"
venv="${1:-$root/target/python-test-venv}"
python="${PYTHON:-python3}"

rm -rf "$venv"
"$python" -m venv "$venv"
[ -e "$venv/.gitignore" ] || printf '*\n' > "$venv/.gitignore"
"$venv/bin/python" -m pip install --quiet --upgrade pip
"$venv/bin/python" -m pip install --quiet -r "$here/tests/requirements.txt" "$here"
cd "$root"
"$venv/bin/python" -m pytest -q "$here/tests"
