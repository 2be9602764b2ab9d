#!/usr/bin/env bash
# Create (or reuse) the Python venv at .venv with the packages in tools/requirements.txt.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
py=${PYTHON:-python3}
if [ ! -x "$root/.venv/bin/python" ]; then
  "$py" -m venv "$root/.venv"
fi
"$root/.venv/bin/python" -m pip install -q --disable-pip-version-check -r "$root/tools/requirements.txt"
