"""How far the time-reachable rule moved the hands' BIPs in a campaign's runs.

    python benchmarks/reach_bip_moves.py DIR [--method adaptive]

DIR: a `fall-diagram sweep ... --keep-logs` folder run with
`controller.reshaping.bip_reach_speed` (docs/landing.md, "The time-reachable BIP"). For
each hand of each run with a landing plan, from the logged plan that the metrics score
(`landing_plan.time_s`: the last search before the first impact): whether its BIP differs
from the paper's (the log's `paper_bip`), and by how much the paper's lies above it and
away from it. Prints the counts and the medians.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from fall_diagram.landing import HANDS  # noqa: E402
from fall_diagram.layouts import landing_layout  # noqa: E402


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("dir", type=Path)
    p.add_argument("--method", default="adaptive")
    args = p.parse_args()
    layout = landing_layout(HANDS)
    hands, drops, shifts = 0, [], []
    for run in sorted((args.dir / "runs").glob(f"*-{args.method}")):
        plan = json.loads((run / "metrics.json").read_text()).get("landing_plan")
        if not plan or not (run / "log.npz").exists():
            continue
        logs = np.load(run / "log.npz")
        plans, t = logs["landing"], logs["t_landing"]
        if plans.shape[1] < layout.size:
            sys.exit(f"{run}: its log has no paper_bip (written before the field)")
        row = plans[int(np.argmin(np.abs(t - plan["time_s"])))]
        for hand in plan["hands"]:
            hands += 1
            bip, paper = layout.get(row, f"{hand}.bip"), layout.get(row, f"{hand}.paper_bip")
            if np.linalg.norm(bip - paper) > 1e-9:
                drops.append(float(paper[2] - bip[2]))
                shifts.append(float(np.linalg.norm(paper - bip)))
    if not hands:
        sys.exit(f"no run of method {args.method} with a landing plan and a log in {args.dir}")
    print(f"{len(drops)} of {hands} hands' BIPs moved by the time-reachable rule")
    if drops:
        print(f"the paper's BIP above the moved one: median {np.median(drops):.3f} m "
              f"(min {min(drops):.3f}, max {max(drops):.3f}); apart: median "
              f"{np.median(shifts):.3f} m")


if __name__ == "__main__":
    main()
