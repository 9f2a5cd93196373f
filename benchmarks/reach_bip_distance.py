"""How close each hand's BIP comes to its shoulder in a campaign's wall runs.

    python benchmarks/reach_bip_distance.py DIR [--method adaptive]

DIR: a `fall-diagram sweep ... --keep-logs` folder with wall falls (family `walls`). For
each run, from its logged landing plans (`landing_vector`) and states: the smallest
distance between a hand's BIP and that hand's shoulder frame before the landing (the first
contact of a body other than a sole) and over the whole run, and the hand, time and
impact time of the closest approach below 2 cm. The arms' reach task points the arm at
the BIP, so its direction is ill-defined where the two meet (docs/tasks.md, "Walls").
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from fall_diagram.diagram import MakeFallDiagram  # noqa: E402
from fall_diagram.landing import HANDS  # noqa: E402
from fall_diagram.layouts import landing_layout  # noqa: E402
from fall_diagram.scenario import load_scenario  # noqa: E402


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("dir", type=Path)
    p.add_argument("--method", default="adaptive")
    args = p.parse_args()
    layout = landing_layout(HANDS)
    robot = ctx = None
    before_all, whole_all = [], []
    for run in sorted((args.dir / "runs").glob(f"walls-*-{args.method}")):
        scenario = load_scenario(run / "scenario.yaml")
        if robot is None:
            robot = MakeFallDiagram(scenario, method=args.method).robot
            ctx = robot.plant.CreateDefaultContext()
        log = np.load(run / "log.npz", allow_pickle=True)
        metrics = json.loads((run / "metrics.json").read_text())
        landing = metrics.get("landing_time_s") or float("inf")
        t, x, t_plan, plans = log["t"], log["state"], log["t_landing"], log["landing"]
        before = whole = float("inf")
        closest = None
        for tk, row in zip(t_plan, plans):
            i = min(int(np.searchsorted(t, tk)), len(t) - 1)
            robot.plant.SetPositionsAndVelocities(ctx, x[i])
            for hand in HANDS:
                bip = row[layout.slice(f"{hand}.bip")]
                if not np.isfinite(bip).all():
                    continue
                shoulder = robot.frame(hand.replace("hand", "shoulder")).CalcPoseInWorld(
                    ctx).translation()
                d = float(np.linalg.norm(bip - shoulder))
                if d < 0.02 and d < whole:
                    closest = (hand, round(float(tk), 3),
                               metrics["impact_times_s"].get(hand))
                whole = min(whole, d)
                if tk <= landing:
                    before = min(before, d)
        before_all.append(before)
        whole_all.append(whole)
        print(f"{run.name}: landing {landing:.3f} s, before it {before:.3f} m, whole run "
              f"{whole:.3f} m" + (f", below 2 cm: {closest} (hand, time, its impact)"
                                  if closest else ""))
    print(f"{len(whole_all)} runs: smallest before the landing {min(before_all):.3f} m; "
          f"runs below 2 cm over the run {sum(w < 0.02 for w in whole_all)}")


if __name__ == "__main__":
    main()
