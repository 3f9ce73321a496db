#!/usr/bin/env bash
# Create a Python venv for benches/python and install its requirements.
#
#   benches/python/setup-venv.sh [VENV_DIR]     (default: .venv at the repo root)
#
# Needs only python3 (3.11 or newer) and access to PyPI. Set PYTHON to pick
# the interpreter (default: python3).
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(cd "$here/../.." && pwd)"
venv="${1:-$root/.venv}"
python="${PYTHON:-python3}"

"$python" - <<'PY'
import sys
if sys.version_info < (3, 11):
    sys.exit(f"setup-venv.sh: Python >= 3.11 needed, found {sys.version.split()[0]}")
PY

"$python" -m venv "$venv"
# Keep the venv out of git wherever it is (Python < 3.13 does not do this).
[ -e "$venv/.gitignore" ] || printf '*\n' > "$venv/.gitignore"
"$venv/bin/python" -m pip install --upgrade pip
"$venv/bin/python" -m pip install -r "$here/requirements.txt"
"$venv/bin/python" -c "import qpsolvers, qpbenchmark; print('solvers:', ', '.join(qpsolvers.available_solvers))"
echo "venv ready: $venv  (run e.g. $venv/bin/python $here/mpc_success.py DIR)"
