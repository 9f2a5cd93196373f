"""When and where a campaign's stop arrivals happen: before the landing, in its first
0.3 s, or later, per method and joint, and what the joint's drive was doing then.

    fall-diagram sweep CAMPAIGN.yaml --workers 2 --keep-logs --out DIR
    python benchmarks/stop_phases.py DIR [--joint CHEST_P] [--window 0.3]

Reads every run's `log.npz` (the sweep must have run with --keep-logs) and `metrics.json`.
A stop arrival is the metric's (docs/campaigns.md; `fall_diagram.metrics.stop_arrivals`).
The landing is the run's `landing_time_s` (the first contact of a body other than a
sole). Per method: arrivals per run in each phase, their median speed, the joints that
make most of them, and how many of the joint's arrivals came with the joint's commanded
torque braking it at 0.9 x its limit or more (a drive that cannot stop it). With
--joint, that joint's arrivals after the landing are counted per push azimuth sector
(8 sectors of 45 degrees, front = 0, from the run's first push force).
"""

from __future__ import annotations

import argparse
import collections
import json
import sys
from pathlib import Path

import numpy as np
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from pydrake.multibody.plant import MultibodyPlant  # noqa: E402

from fall_diagram.metrics import stop_arrivals  # noqa: E402
from fall_diagram.robot import Robot, make_parser  # noqa: E402

MODEL = Path(__file__).resolve().parents[1] / "models" / "hrp4" / "hrp4.urdf"
PHASES = ("before the landing", "first window after it", "later")


def robot_of_model() -> tuple[Robot, int]:
    plant = MultibodyPlant(0.001)
    instance = make_parser(plant).AddModels(str(MODEL))[0]
    plant.Finalize()
    return Robot(plant, instance), plant.num_positions()


def push_sector(run: Path) -> str:
    raw = yaml.safe_load((run / "scenario.yaml").read_text())
    pushes = next(iter(raw.values())).get("pushes") or []
    if not pushes:
        return "no push"
    f = pushes[0]["force"]
    az = np.degrees(np.arctan2(f[1], f[0])) % 360.0
    return f"{int(((az + 22.5) % 360.0) // 45.0) * 45:3d} deg"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("campaign_dir", type=Path)
    p.add_argument("--joint", default="", help="also count this joint's arrivals by sector")
    p.add_argument("--window", type=float, default=0.3, help="s after the landing")
    args = p.parse_args()
    robot, nq = robot_of_model()
    runs = sorted(d for d in (args.campaign_dir / "runs").iterdir() if (d / "log.npz").exists())
    if not runs:
        sys.exit(f"{args.campaign_dir}/runs has no run with a log.npz: sweep with --keep-logs")
    count = collections.defaultdict(lambda: collections.Counter())
    speeds = collections.defaultdict(lambda: collections.defaultdict(list))
    joints = collections.defaultdict(lambda: collections.defaultdict(collections.Counter))
    saturated = collections.defaultdict(collections.Counter)
    sectors = collections.defaultdict(collections.Counter)
    n_runs = collections.Counter()
    for run in runs:
        m = json.loads((run / "metrics.json").read_text())
        method = m["method"]
        n_runs[method] += 1
        log = np.load(run / "log.npz")
        t, x = log["t"], log["state"]
        q, v = x[:, robot.q_index], x[:, nq + robot.v_index]
        tau = log["tau_unclipped"]
        land = m["landing_time_s"] if m["landing_time_s"] is not None else np.inf
        for k, j, speed in stop_arrivals(q, v, robot.lower, robot.upper):
            phase = PHASES[0] if t[k] < land else (
                PHASES[1] if t[k] < land + args.window else PHASES[2])
            count[method][phase] += 1
            speeds[method][phase].append(speed)
            joints[method][phase][robot.motors[j]] += 1
            towards_upper = robot.upper[j] - q[k, j] < q[k, j] - robot.lower[j]
            braking = -tau[k - 1, j] if towards_upper else tau[k - 1, j]
            if braking >= 0.9 * robot.effort_limit[j]:
                saturated[method][phase] += 1
            if args.joint and robot.motors[j] == args.joint and phase != PHASES[0]:
                sectors[method][push_sector(run)] += 1
    print(f"{args.campaign_dir}: {len(runs)} runs with logs; window {args.window} s")
    for method in sorted(n_runs):
        n = n_runs[method]
        total = sum(count[method].values())
        print(f"\n{method}: {n} runs, {total / n:.2f} stop arrivals per run")
        for phase in PHASES:
            c = count[method][phase]
            s = np.median(speeds[method][phase]) if c else float("nan")
            top = ", ".join(f"{j} {c_j}" for j, c_j in joints[method][phase].most_common(5))
            print(f"  {phase}: {c / n:.2f} per run (median {s:.2f} rad/s; braking at >= 0.9 x "
                  f"the torque limit: {saturated[method][phase]}); {top}")
        if args.joint:
            by = ", ".join(f"{s}: {c}" for s, c in sorted(sectors[method].items()))
            print(f"  {args.joint} after the landing, by push sector: {by}")


if __name__ == "__main__":
    main()
