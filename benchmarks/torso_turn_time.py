"""Whether the torso could have turned further before the first hand contact: its
orientation error at the detection and at the contact, and its yaw joints' torques and
speeds in between, against their limits.

    python benchmarks/torso_turn_time.py DIR [--families pushes,walls,tables]

DIR: a `fall-diagram sweep ... --keep-logs` folder (the fall suite's, say). For every
adaptive fall whose torso target the yaw joints can reach (`torso_target_beyond_reach_rad`
0, docs/tasks.md), over [detection, first hand contact]: the window's length; the torso
error (the angle between the torso's y axis and the paper's target z x d_f, as the
metric `torso_orientation_error_at_impact_rad` computes it at the contact) at both ends,
and at the contact its yaw part and the tilt of the torso's y axis out of the horizontal;
and the shares of the window's plant steps with CHEST_Y, or either HIP_Y, commanding
99 % or more of its torque limit (the actuation, after the PD's saturation), and with
CHEST_Y at 95 % or more of its velocity limit, and with CHEST_Y, or either HIP_Y, within
0.12 rad of a position limit (the pre-impact QP keeps 0.1 rad off them). Medians over the
falls, split at the issue's 0.3 rad. Not a test; the numbers are in docs/tasks.md.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from arm_reach_time import family_rows, median, split_rows  # noqa: E402 - this folder's

from fall_diagram.layouts import FALL_STATE  # noqa: E402
from fall_diagram.metrics import torso_target  # noqa: E402

YAW_JOINTS = ("CHEST_Y", "R_HIP_Y", "L_HIP_Y")


def torso_error(robot, ctx, x, d_f, front) -> tuple[float, float, float]:
    """The metric's torso error at one state (fall_diagram.metrics), and its two parts:
    the yaw part (the angle between the torso's y axis projected on the horizontal plane
    and the horizontal target: what the yaw joints turn) and the tilt of that axis out of
    the horizontal plane (the torso's roll about the fall direction, which they do not)."""
    robot.plant.SetPositionsAndVelocities(ctx, robot.model_instance, x)
    R = robot.frame("torso").CalcPoseInWorld(ctx).rotation().matrix()
    target = torso_target(d_f, front)
    y = R[:, 1]
    flat = np.array([y[0], y[1], 0.0])
    yaw = (float(np.arccos(np.clip(flat @ target / np.linalg.norm(flat), -1.0, 1.0)))
           if np.linalg.norm(flat) > 1e-9 else np.pi / 2)
    tilt = float(np.arcsin(np.clip(abs(y[2]), 0.0, 1.0)))
    return float(np.arccos(np.clip(y @ target, -1.0, 1.0))), yaw, tilt


def fall_row(run: Path, robot, ctx) -> dict | None:
    m = json.loads((run / "metrics.json").read_text())
    t_d = m.get("detection_time_s")
    hands = {h: v for h, v in (m.get("impact_times_s") or {}).items()
             if h.endswith("hand") and v is not None}
    if t_d is None or not hands or m.get("torso_target_beyond_reach_rad") != 0.0:
        return None
    t_c = min(hands.values())
    with np.load(run / "log.npz") as z:
        t, x, fall, u = z["t"], z["state"], z["fall_state"], z["actuation"]
    i0 = min(int(np.searchsorted(t, t_d)) + 1, len(t) - 1)  # the first step that knows d_f
    i1 = min(int(np.searchsorted(t, t_c)), len(t) - 1)
    if i1 <= i0:
        return None
    front = (m.get("landing_plan") or {}).get("front")
    e0, _, _ = torso_error(robot, ctx, x[i0], FALL_STATE.get(fall[i0], "d_f"), front)
    e1, yaw1, tilt1 = torso_error(robot, ctx, x[i1], FALL_STATE.get(fall[i1], "d_f"), front)
    nq = robot.plant.num_positions()
    at_torque, at_speed = {}, None
    for name in YAW_JOINTS:
        k = robot.motor(name)
        at_torque[name] = np.abs(u[i0:i1 + 1, k]) >= 0.99 * robot.effort_limit[k]
        if name == "CHEST_Y":
            v_max = robot.plant.GetJointByName(name).velocity_upper_limits()[0]
            at_speed = np.abs(x[i0:i1 + 1, nq + robot.v_index[k]]) >= 0.95 * v_max
    # within the pre-impact QP's joint-limit margin (0.1 rad) of a position limit, +0.02
    near = {}
    for name in YAW_JOINTS:
        k = robot.motor(name)
        q = x[i0:i1 + 1, robot.q_index[k]]
        near[name] = (q < robot.lower[k] + 0.12) | (q > robot.upper[k] - 0.12)
    return {"window": t[i1] - t[i0], "e0": e0, "e1": e1, "yaw1": yaw1, "tilt1": tilt1,
            "chest_near": float(np.mean(near["CHEST_Y"])),
            "hip_near": float(np.mean(near["R_HIP_Y"] | near["L_HIP_Y"])),
            "chest_torque": float(np.mean(at_torque["CHEST_Y"])),
            "hip_torque": float(np.mean(at_torque["R_HIP_Y"] | at_torque["L_HIP_Y"])),
            "chest_speed": float(np.mean(at_speed))}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("dir", type=Path)
    p.add_argument("--families", default="pushes,walls,tables")
    args = p.parse_args()
    print("| family | falls | error at the first hand contact | window (s) | torso error at "
          "the detection (rad) | at the contact (rad) | its yaw part / its axis's tilt at the "
          "contact (rad) | CHEST_Y at its torque limit | a HIP_Y at its torque limit | "
          "CHEST_Y at its velocity limit | CHEST_Y within 0.12 rad of a position limit | a "
          "HIP_Y within 0.12 rad of one |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for family in args.families.split(","):
        rows = family_rows(args.dir, family, "adaptive", fall_row)
        for label, sel in split_rows(rows, "e1", 0.3, "rad"):
            print(f"| {family} | {len(sel)} | {label} | {median(sel, 'window'):.3f} | "
                  f"{median(sel, 'e0'):.2f} | {median(sel, 'e1'):.2f} | "
                  f"{median(sel, 'yaw1'):.2f} / {median(sel, 'tilt1'):.2f} | "
                  + " | ".join(f"{median(sel, k) * 100:.0f} %" for k in (
                      "chest_torque", "hip_torque", "chest_speed", "chest_near", "hip_near"))
                  + " |")

if __name__ == "__main__":
    main()
