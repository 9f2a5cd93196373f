"""The picture of the Diagram in docs/method.md, from Drake's own GetGraphvizString.

    python scripts/diagram_picture.py [--scenario scenarios/push_forward.yaml] [--method adaptive]

Writes docs/img/diagram.dot and, where Graphviz's `dot` is installed (Debian package
graphviz), docs/img/diagram.svg and docs/img/diagram.png. The loggers are left out
(max_depth 1 keeps the plant and the scene graph as boxes).
"""

import argparse
import re
import shutil
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from fall_diagram.diagram import MakeFallDiagram  # noqa: E402
from fall_diagram.scenario import load_scenario  # noqa: E402


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenario", default=str(REPO / "scenarios" / "push_forward.yaml"))
    p.add_argument("--method", default="adaptive")
    args = p.parse_args()
    fall = MakeFallDiagram(load_scenario(args.scenario), method=args.method)
    dot = fall.diagram.GetGraphvizString(max_depth=1)
    # the loggers and their edges make the picture unreadable: drop them
    lines = dot.splitlines()
    loggers, current = set(), None
    for line in lines:
        m = re.match(r"(s\d+) \[", line)
        if m:
            current = m.group(1)
        if current and "name=log_" in line:
            loggers.add(current)
    keep, skipping = [], False
    for line in lines:
        m = re.match(r"(s\d+) \[", line)
        if m:
            skipping = m.group(1) in loggers
        if skipping:
            skipping = not line.rstrip().endswith(">];")
            continue
        if any(re.search(rf"\b{i}:", line) for i in loggers):
            continue
        keep.append(line)
    dot = "\n".join(keep) + "\n"
    out = REPO / "docs" / "img" / "diagram.dot"
    out.write_text(dot)
    print(f"wrote {out}")
    if shutil.which("dot"):
        for fmt in ("svg", "png"):
            target = out.with_suffix(f".{fmt}")
            subprocess.run(["dot", f"-T{fmt}", "-Gdpi=70", str(out), "-o", str(target)],
                           check=True)
            print(f"wrote {target}")
    else:
        print("Graphviz's dot is not installed: only the .dot file was written")


if __name__ == "__main__":
    main()
