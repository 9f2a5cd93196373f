"""What carries the robot after a landing on an obstacle, and how the lean ends, from the
kept runs of campaign folders (`fall-diagram sweep ... --keep-logs`).

    python benchmarks/wall_support.py out/walls out/walls_lean [--start 0.2] [--end 1.0]
        [--by-azimuth]

Per folder, over its runs (each run from `landing_time_s` + START to + END, from its
`log.npz` contact forces): the soles' and the hands' share of the robot's total contact
force (the median per run, then the median and the 10th / 90th percentiles over the
runs); the runs in which one sole alone is loaded (above the impact threshold) at more
samples than both, and of those the ones that end on the floor (final torso tilt above 1
rad), against the others; then head contacts, the runs ending up (tilt below 1 rad) and,
for runs with the lean (`stance_status` with `lean` set), the leans that held to the
end and the head contacts among those and among the others. With --by-azimuth, the same
per half of the push azimuths as well (forward: within 90 degrees of the robot's front,
the run's `p_push_azimuth_deg`; backward). docs/method.md ("Phases")
and docs/tasks.md ("Walls", the lean) read the walls family with it. Not a test.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from fall_diagram.layouts import STANCE_STATUS  # noqa: E402
from fall_diagram.scenario import load_scenario  # noqa: E402


def run_row(run: Path, start: float, end: float) -> dict | None:
    metrics = json.loads((run / "metrics.json").read_text())
    logs = np.load(run / "log.npz")
    landing = metrics.get("landing_time_s")
    if landing is None:
        return None
    threshold = load_scenario(run / "scenario.yaml").controller.impact_force_threshold
    names = [str(n) for n in logs["contact_force_names"]]
    soles = [names.index(n) for n in ("r_sole", "l_sole")]
    hands = [names.index(n) for n in ("r_hand", "l_hand")]
    t, forces = logs["t"], logs["contact_forces"]
    window = (t > landing + start) & (t < landing + end)
    f = forces[window]
    total = f.sum(axis=1) + 1e-9
    loaded = f[:, soles] > threshold
    status = logs["stance_status"]
    # (runs of code before the lean have a shorter stance status: no lean)
    lean = bool(len(status)) and status.shape[1] == STANCE_STATUS.size and bool(
        np.any(status[:, STANCE_STATUS.index("lean")] > 0.5))
    ended = lean and STANCE_STATUS.get(status[-1], "ended") > 0.5
    return dict(
        sole_share=float(np.median(f[:, soles].sum(axis=1) / total)),
        hand_share=float(np.median(f[:, hands].sum(axis=1) / total)),
        one_sole=int(np.sum(loaded.sum(axis=1) == 1)) > int(np.sum(loaded.all(axis=1))),
        down=metrics["final_torso_tilt_rad"] > 1.0,
        head=bool(metrics["head_contact"]), lean=lean, held=lean and not ended,
        forward=abs(float(json.loads((run / "run.json").read_text())["params"].get(
            "push_azimuth_deg", 0.0))) <= 90.0)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folders", nargs="+", type=Path)
    ap.add_argument("--start", type=float, default=0.2)
    ap.add_argument("--end", type=float, default=1.0)
    ap.add_argument("--by-azimuth", action="store_true")
    args = ap.parse_args(argv)
    for folder in args.folders:
        rows = [r for r in (run_row(d, args.start, args.end)
                            for d in sorted((folder / "runs").iterdir())
                            if (d / "log.npz").is_file()) if r is not None]
        if not rows:
            print(f"{folder}: no kept runs with a landing")
            continue
        report(folder.name, rows)
        if args.by_azimuth:
            for half, forward in (("forward", True), ("backward", False)):
                part = [r for r in rows if r["forward"] == forward]
                if part:
                    report(f"{folder.name} {half}", part)
    return 0


def report(name: str, rows: list[dict]) -> None:
    share = np.array([r["sole_share"] for r in rows])
    hand = np.array([r["hand_share"] for r in rows])
    one = [r for r in rows if r["one_sole"]]
    other = [r for r in rows if not r["one_sole"]]
    print(f"{name}: {len(rows)} runs; soles' share median {np.median(share):.2f} (p10 "
          f"{np.quantile(share, 0.1):.2f}, p90 {np.quantile(share, 0.9):.2f}), hands' "
          f"{np.median(hand):.2f}; one sole alone in {len(one)} (on the floor at the end: "
          f"{sum(r['down'] for r in one)}), the others {len(other)} "
          f"({sum(r['down'] for r in other)}); head contact {sum(r['head'] for r in rows)}, "
          f"up at the end {sum(not r['down'] for r in rows)}")
    leans = [r for r in rows if r["lean"]]
    if leans:
        held = [r for r in leans if r["held"]]
        print(f"  lean in {len(leans)}: held to the end {len(held)} (head contact "
              f"{sum(r['head'] for r in held)}), ended {len(leans) - len(held)} (head "
              f"contact {sum(r['head'] for r in leans if not r['held'])})")


if __name__ == "__main__":
    raise SystemExit(main())
