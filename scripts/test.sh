#!/usr/bin/env bash
# Sets everything up and runs the test suite.   scripts/test.sh [PYTHON] [pytest args...]
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
python=""
if [ $# -gt 0 ] && [[ "$1" != -* ]]; then python="$1"; shift; fi
venv="$("$here/scripts/setup.sh" $python | tail -n 1)"
cd "$here"
exec "$venv/bin/python" -m pytest "$@"
