#!/usr/bin/env bash
# Prints the newest Python >= 3.11 found on this machine (PATH, then pyenv's versions).
# drake 1.58+ ships one abi3 wheel for every CPython >= 3.12; 3.11 gets drake 1.51.1.
set -u
best="" best_ver=0
candidates=(python3.14 python3.13 python3.12 python3.11 python3)
for root in "${PYENV_ROOT:-$HOME/.pyenv}"; do
  for p in "$root"/versions/3.1[1-9]*/bin/python3; do [ -x "$p" ] && candidates+=("$p"); done
done
for c in "${candidates[@]}"; do
  ver=$("$c" -c 'import sys; v = sys.version_info; print(v[0] * 100 + v[1] if v >= (3, 11) else 0)' 2>/dev/null) || continue
  [ -n "$ver" ] && [ "$ver" -gt "$best_ver" ] && { best="$(command -v "$c" || echo "$c")"; best_ver=$ver; }
done
[ -n "$best" ] || { echo "no Python >= 3.11 found" >&2; exit 1; }
echo "$best"
