#!/usr/bin/env bash
# Sets everything up and runs the main job: the 1 m drop of HRP-4 with every gain strategy.
# Writes out/drop_1m/comparison.md, the plots, and out/drop_1m/<method>/recording.html.
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
venv="$("$here/scripts/setup.sh" "$@" | tail -n 1)"
cd "$here"
exec "$venv/bin/fall-diagram" compare scenarios/drop_1m.yaml --out out/drop_1m
