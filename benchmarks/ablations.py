"""The 1 m drop with the gain QP alone (scenarios/drop_1m_paper_qp.yaml: no stance, no
hold rows, no engagement floor) and each of our additions to the paper's formulation
turned off, or the adaptive defaults' two gain rows turned on.

    python benchmarks/ablations.py [--duration 2.0]

Prints one row per variant: QP failures / ticks, largest K and B chosen, largest commanded
torque ratio, smallest joint-limit margin, when the torso first tilts past 1 rad (the
robot falling over), and the IMU peaks. These are the numbers behind the "beyond the
paper" notes of docs/reproduction.md and docs/gain_qp.md. Not a test.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from fall_diagram.scenario import load_scenario  # noqa: E402
from fall_diagram.simulate import run  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]

VARIANTS = {
    "drop_1m_paper_qp.yaml": {},
    "+ hold rows and engagement floor (the adaptive defaults' QP)": {
        "adaptive.qp.hold_torque_rows": True, "adaptive.qp.engagement_floor": 0.2,
    },
    "+ hold rows, engagement floor, gain-rate term, torque guard, joint-limit damper "
    "(the adaptive defaults)": {
        "adaptive.qp.hold_torque_rows": True, "adaptive.qp.engagement_floor": 0.2,
        "adaptive.qp.gain_rate_weight": 1.0e4, "adaptive.torque_guard": 1.02,
        "adaptive.limit_damper_weight": 1000.0,
    },
    "paper's two-sided hard eq. (11)": {
        "adaptive.qp.contact_velocity_one_sided": False,
        "adaptive.qp.contact_velocity_slack_weight": None,
    },
    "no per-joint K, B bounds": {
        "adaptive.k_max_stiff_ratio": 1.0e6, "adaptive.b_max_stability_ratio": 1.0e6,
    },
    "no CoM task": {"adaptive.com_task": False},
    "no impact-triggered tick": {"impact_triggered_tick": False},
    "SAP linear dissipation (approximation sap)": {"plant.discrete_contact_approximation": "sap"},
}


def apply(scenario, changes: dict) -> None:
    for key, value in changes.items():
        obj = scenario if key.startswith("plant.") else scenario.controller
        *path, last = key.split(".")
        for part in path:
            obj = getattr(obj, part)
        setattr(obj, last, value)


def torso_tilt_time(r, threshold: float = 1.0):
    plant, robot = r.fall.robot.plant, r.fall.robot
    ctx = plant.CreateDefaultContext()
    for t, x in zip(r.logs["t"][::10], r.logs["state"][::10]):
        plant.SetPositionsAndVelocities(ctx, x)
        if robot.frame("torso").CalcPoseInWorld(ctx).rotation().matrix()[2, 2] < np.cos(threshold):
            return float(t)
    return None


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--duration", type=float, default=2.0)
    args = p.parse_args()
    print("| variant | QP failures / ticks | max K (N m/rad) | max B (N m s/rad) | "
          "max tau_cmd/tau_max | min joint margin (rad) | torso tilt > 1 rad at (s) | "
          "peak a_z per sample | peak a_z 10 ms avg |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name, changes in VARIANTS.items():
        s = load_scenario(ROOT / "scenarios" / "drop_1m_paper_qp.yaml")
        apply(s, changes)
        r = run(s, "adaptive", duration=args.duration, record=False)
        m = r.metrics
        t_imp = m["impact_time_s"]
        after = r.logs["t"] > t_imp + 0.003
        legs = r.fall.robot.chains["right_leg"] + r.fall.robot.chains["left_leg"]
        kp = r.logs["kp"][after][:, legs]
        kd = r.logs["kd"][after][:, legs]
        tilt = torso_tilt_time(r)
        print(f"| {name} | {m['qp_failures']} / {m['qp_ticks']} | {kp.max():.0f} | "
              f"{kd.max():.0f} | {m['max_torque_ratio']:.2f} | "
              f"{m['min_joint_limit_margin_rad']:.3f} ({m['min_joint_limit_margin_joint']}) | "
              f"{'–' if tilt is None else f'{tilt:.2f}'} | {m['peak_imu_accel_z_mps2']:.0f} | "
              f"{m['peak_imu_accel_z_filtered_mps2']:.0f} |", flush=True)


if __name__ == "__main__":
    main()
