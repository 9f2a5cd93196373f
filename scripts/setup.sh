#!/usr/bin/env bash
# Creates (or reuses) a virtual environment for one Python and installs fall_diagram into it
# with its test dependencies. Prints the environment's folder on the last line.
#   scripts/setup.sh [PYTHON]      (default: the newest Python >= 3.11 found)
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
python="${1:-$("$here/scripts/find_python.sh")}"
ver=$("$python" -c 'import sys; print(f"{sys.version_info[0]}.{sys.version_info[1]}")')
venv="$here/.venv-$ver"
if [ ! -x "$venv/bin/python" ]; then
  echo "creating $venv with $python (Python $ver)" >&2
  "$python" -m venv "$venv"
fi
"$venv/bin/python" -m pip install --quiet --upgrade pip >&2
# setuptools tells every editable install whose packages are mapped from other folders
# (fall_diagram.models <- models/) that folders named like a package may shadow it: an
# InformationOnly notice, not a problem of this project (the models/ folder is not a
# package name); filtered by its message so that setup is quiet and other warnings show.
PYTHONWARNINGS="ignore:Editable installation" \
  "$venv/bin/python" -m pip install --quiet -e "$here[test]" >&2
echo "$venv"
