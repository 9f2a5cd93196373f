#!/usr/bin/env bash
# Sets everything up and runs the test suite.   scripts/test.sh [PYTHON] [pytest args...]
# The test files run in parallel, one per worker at a time, on as many workers as the machine
# has cores (pytest-xdist, `--dist loadfile`: a file's module-scoped fixtures are built once);
# pass `-n 0` to run them in one process.
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
python=""
if [ $# -gt 0 ] && [[ "$1" != -* ]]; then python="$1"; shift; fi
venv="$("$here/scripts/setup.sh" $python | tail -n 1)"
cd "$here"
xdist=(-n auto --dist loadfile)
for arg in "$@"; do
  case "$arg" in -n|-n*|--numprocesses*) xdist=() ;; esac
done
exec "$venv/bin/python" -m pytest "${xdist[@]}" "$@"
