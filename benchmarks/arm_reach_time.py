"""Whether the arms could have been faster: their joints' speeds between the fall's
detection and each hand's first contact, against the model's velocity limits.

    python benchmarks/arm_reach_time.py DIR [--families walls,tables] [--method adaptive]

DIR: a `fall-diagram sweep ... --keep-logs` folder (the fall suite's, say). For every
hand that touched in a run of the families, over [detection, that hand's first contact]:
the window's length, the fraction of its plant steps where the shoulder pitch runs at 95 %
or more of its velocity limit, the same for any of the arm's shoulder and elbow joints,
the largest |v| / v_max of the shoulder pitch, the pitch's rotation over the window
against the most its limit allows (v_max x window), the angle at the contact between
the shoulder-to-hand and shoulder-to-BIP directions (what the arm had left to turn, with
the plan of that moment), whether that angle exceeds what the pitch could still have
turned at its limit over the whole window (v_max x window - its rotation: a bound on the
pitch alone), and the hand's distance to its BIP at the
contact (the metric `first_hand_contact_to_bip_m`). Medians over the hands, split at
0.15 m (the issue's target): a hand that lands far from its BIP with its joints below
their limits was not speed-limited (the controller did not ask), one whose joints ran at
their limits for most of the window was. Not a test; the numbers are in docs/tasks.md,
"Walls".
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

AT_LIMIT = 0.95  # |v| / v_max at or above this: at the velocity limit


def hand_rows(run: Path, robot, ctx) -> list[dict]:
    m = json.loads((run / "metrics.json").read_text())
    t_d = m.get("detection_time_s")
    to_bip = m.get("first_hand_contact_to_bip_m") or {}
    if t_d is None or not to_bip:
        return []
    with np.load(run / "log.npz") as z:
        t, x, t_plan, plans = z["t"], z["state"], z["t_landing"], z["landing"]
    layout = landing_layout(HANDS)
    nq = robot.plant.num_positions()
    rows = []
    for hand in HANDS:
        t_c = (m.get("impact_times_s") or {}).get(hand)
        if t_c is None or hand not in to_bip or t_c <= t_d:
            continue
        window = (t >= t_d) & (t <= t_c)
        side = "R" if hand.startswith("r") else "L"
        joints = [f"{side}_SHOULDER_P", f"{side}_SHOULDER_R", f"{side}_SHOULDER_Y",
                  f"{side}_ELBOW_P"]
        ratios = []
        for name in joints:
            k = robot.motor(name)
            v_max = robot.plant.GetJointByName(name).velocity_upper_limits()[0]
            ratios.append(np.abs(x[window, nq + robot.v_index[k]]) / v_max)
        ratios = np.array(ratios)
        # the pitch's rotation over the window, against the most its velocity limit allows
        k = robot.motor(joints[0])
        v_max = robot.plant.GetJointByName(joints[0]).velocity_upper_limits()[0]
        rows_w = np.flatnonzero(window)
        dq = abs(x[rows_w[-1], robot.q_index[k]] - x[rows_w[0], robot.q_index[k]])
        # at the contact: the angle between the shoulder-to-hand direction and the
        # shoulder-to-BIP direction of the plan then (what the arm had left to turn)
        i = rows_w[-1]
        j = max(int(np.searchsorted(t_plan, t[i], side="right")) - 1, 0)
        bip = plans[j][layout.slice(f"{hand}.bip")]
        robot.plant.SetPositionsAndVelocities(ctx, x[i])
        p_s = robot.frame(hand.replace("hand", "shoulder")).CalcPoseInWorld(ctx).translation()
        p_h = robot.frame(hand).CalcPoseInWorld(ctx).translation()
        a, b = p_h - p_s, bip - p_s
        left = (float(np.arccos(np.clip(a @ b / np.linalg.norm(a) / np.linalg.norm(b), -1, 1)))
                if np.isfinite(bip).all() else np.nan)
        rows.append({"run": run.name, "hand": hand, "window": t_c - t_d,
                     "pitch_used": float(dq / (v_max * (t_c - t_d))), "angle_left": left,
                     # short even at the limit: more left than the pitch could still turn
                     # had it run at v_max over the whole window (a bound on the pitch
                     # alone; the shoulder roll and the torso's turn could add some)
                     "short": bool(left > v_max * (t_c - t_d) - dq),
                     "pitch_at_limit": float(np.mean(ratios[0] >= AT_LIMIT)),
                     "any_at_limit": float(np.mean(np.any(ratios >= AT_LIMIT, axis=0))),
                     "pitch_peak": float(ratios[0].max()), "to_bip": float(to_bip[hand])})
    return rows


def family_rows(folder: Path, family: str, method: str, row_fn) -> list[dict]:
    """The rows `row_fn(run, robot, ctx)` gives (a list of dicts, or one dict, or None) for
    every run of one family and method of a campaign folder that kept its log; the robot
    is built once, from the first such run's scenario (also torso_turn_time.py)."""
    rows, robot, ctx = [], None, None
    for run in sorted((folder / "runs").glob(f"{family}-*-{method}")):
        if not (run / "log.npz").exists():
            continue
        if robot is None:
            robot = MakeFallDiagram(load_scenario(run / "scenario.yaml"), method=method).robot
            ctx = robot.plant.CreateDefaultContext()
        got = row_fn(run, robot, ctx)
        rows += got if isinstance(got, list) else [got] if got is not None else []
    return rows


def split_rows(rows: list[dict], key: str, at: float, unit: str):
    """(label, rows) for the rows with `key` at most `at`, then above it (empty ones left
    out): the medians of a table split at a target."""
    for label, keep in ((f"<= {at:g} {unit}", lambda r: r[key] <= at),
                        (f"> {at:g} {unit}", lambda r: r[key] > at)):
        sel = [r for r in rows if keep(r)]
        if sel:
            yield label, sel


def median(rows: list[dict], key: str) -> float:
    return float(np.nanmedian([r[key] for r in rows]))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("dir", type=Path)
    p.add_argument("--families", default="walls,tables")
    p.add_argument("--method", default="adaptive")
    args = p.parse_args()
    print("| family | hands | to BIP | window (s) | shoulder pitch at its limit (share of the "
          "window) | any shoulder or elbow joint at its limit | shoulder pitch peak |v| / "
          "v_max | shoulder pitch rotation / (v_max x window) | angle left to the BIP at the "
          "contact (rad) | hands short even with the pitch at v_max over the whole window |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for family in args.families.split(","):
        rows = family_rows(args.dir, family, args.method, hand_rows)
        for label, sel in split_rows(rows, "to_bip", 0.15, "m"):
            print(f"| {family} | {len(sel)} | {label} | {median(sel, 'window'):.3f} | "
                  f"{median(sel, 'pitch_at_limit') * 100:.0f} % | "
                  f"{median(sel, 'any_at_limit') * 100:.0f} % | "
                  f"{median(sel, 'pitch_peak'):.2f} | {median(sel, 'pitch_used'):.2f} | "
                  f"{median(sel, 'angle_left'):.2f} | {sum(r['short'] for r in sel)} of "
                  f"{len(sel)} |")


if __name__ == "__main__":
    main()
