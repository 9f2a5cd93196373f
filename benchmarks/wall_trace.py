"""Where the body is against a wall after the landing, from one kept run.

    python benchmarks/wall_trace.py RUN_DIR [--start T0] [--end T1] [--step DT]

RUN_DIR: a run folder of `fall-diagram sweep ... --keep-logs` (its `scenario.yaml`,
`metrics.json` and `log.npz`) with a wall among its landing faces. Per time from T0 (default: the
landing) to T1 (default: 0.05 s after the head's first contact, or the run's end): the
torso's roll, pitch and yaw, the head's height and distance to the wall's face, each
hand's distance to it, the soles' positions and which of them carry load (above the
impact threshold). docs/tasks.md ("Walls", the late head contacts) reads walls samples 0
and 15 with it.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from pydrake.math import RollPitchYaw  # noqa: E402

from fall_diagram.diagram import MakeFallDiagram  # noqa: E402
from fall_diagram.scenario import load_scenario  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("--start", type=float, default=None)
    ap.add_argument("--end", type=float, default=None)
    ap.add_argument("--step", type=float, default=0.1)
    args = ap.parse_args(argv)
    scenario = load_scenario(args.run / "scenario.yaml")
    metrics = json.loads((args.run / "metrics.json").read_text())
    logs = np.load(args.run / "log.npz")
    fall = MakeFallDiagram(scenario, method=metrics.get("method", "adaptive"))
    robot, plant = fall.robot, fall.robot.plant
    ctx = plant.CreateDefaultContext()
    # the first vertical landing surface of the diagram (the search's own map)
    wall = next((w for w in fall.surfaces if abs(w.normal_W[2]) < 0.5), None)
    if wall is None:
        raise SystemExit(f"{args.run}: the scenario offers no wall to land on")
    face, normal = np.asarray(wall.vertices_W[0]), np.asarray(wall.normal_W)
    head = dict(robot.guard_bodies)["head"].body_frame()
    names = [str(n) for n in logs["contact_force_names"]]
    soles = [names.index(s) for s in ("r_sole", "l_sole")]
    threshold = scenario.controller.impact_force_threshold
    t, x, forces = logs["t"], logs["state"], logs["contact_forces"]
    t_head = metrics["guard_contact_times_s"].get("head")
    t0 = args.start if args.start is not None else (metrics.get("landing_time_s") or 0.0)
    t1 = args.end if args.end is not None else (
        t_head + 0.05 if t_head is not None else float(t[-1]))
    print(f"{args.run.name}: landing {metrics.get('landing_time_s')}, guard contacts "
          f"{metrics['guard_contact_times_s']}, impacts {metrics['impact_times_s']}")
    for time in np.arange(t0, t1 + 1e-9, args.step):
        i = min(int(np.searchsorted(t, time)), len(t) - 1)
        plant.SetPositionsAndVelocities(ctx, x[i])
        rpy = RollPitchYaw(robot.frame("torso").CalcPoseInWorld(ctx).rotation()).vector()
        p_head = head.CalcPoseInWorld(ctx).translation()
        hands = [normal @ (robot.frame(h).CalcPoseInWorld(ctx).translation() - face)
                 for h in ("r_hand", "l_hand")]
        feet = [robot.frame(s).CalcPoseInWorld(ctx).translation()[:2]
                for s in ("r_sole", "l_sole")]
        loaded = "".join(s[0] if forces[i, k] > threshold else "-"
                         for s, k in zip(("r", "l"), soles))
        print(f"t={t[i]:.2f} torso rpy {np.round(rpy, 2)} head z {p_head[2]:.2f} "
              f"to wall {normal @ (p_head - face):+.2f} | hands to wall {hands[0]:+.2f} "
              f"{hands[1]:+.2f} | soles {np.round(feet[0], 2)} {np.round(feet[1], 2)} "
              f"loaded {loaded}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
