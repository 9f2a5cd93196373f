"""How low must oneshot's fixed gains be for the knee to reach its limit after the 1 m drop?

    python benchmarks/sweep_oneshot.py [--scales 0.002,0.005,0.01,0.02,0.05]

For each kp_scale (kd_scale = 10 x kp_scale, as the default pair 0.002 / 0.02) prints the
right knee's maximum, its margin to the limit, and the peak IMU accelerations. Not a test:
the numbers go to docs/reproduction.md.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from fall_diagram.scenario import load_scenario  # noqa: E402
from fall_diagram.simulate import run  # noqa: E402


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scales", default="0.002,0.005,0.01,0.02,0.05")
    p.add_argument("--scenario-file", default=str(Path(__file__).resolve().parents[1]
                                                   / "scenarios" / "drop_1m.yaml"))
    args = p.parse_args()
    print("| kp_scale | kd_scale | R knee max (rad) | margin to limit (rad) | "
          "peak a_z 10 ms avg | peak a_z avg from impact+10 ms |")
    print("|---|---|---|---|---|---|")
    for scale in (float(x) for x in args.scales.split(",")):
        s = load_scenario(args.scenario_file)
        s.controller.oneshot.kp_scale = scale
        s.controller.oneshot.kd_scale = 10 * scale
        r = run(s, "oneshot", record=False)
        robot = r.fall.robot
        i = robot.motor("R_KNEE_P")
        q = r.logs["state"][:, robot.q_index[i]].max()
        m = r.metrics
        print(f"| {scale:g} | {10 * scale:g} | {q:.3f} | {robot.upper[i] - q:.3f} | "
              f"{m['peak_imu_accel_z_filtered_mps2']:.0f} | "
              f"{m['peak_imu_accel_z_filtered_after_10ms_mps2']:.0f} |")


if __name__ == "__main__":
    main()
