"""The waist IMU and the commanded torques of some joints, per plant step, per method.

    python benchmarks/imu_trace.py scenarios/push_forward.yaml \
        --set push_azimuth_deg=180 --set push_force=200 \
        --methods stiff,adaptive --from 0.919 --to 0.927 --joints L_SHOULDER_P,L_ELBOW_P
    python benchmarks/imu_trace.py scenarios/push_forward.yaml --set push_force=200 --stops

Runs the scenario once per method (recording off; `--set KEY=VALUE` as `fall-diagram
sweep --set`, or on a campaign run's `scenario.yaml`) and prints, for every logged plant
step in [--from, --to]: the waist accelerometer's reading (x, y, z in the waist frame, and
its magnitude), the largest normal contact force and on which body, and each joint's
commanded (unclipped) PD torque and stiffness K. Then, per method, the run's 10 ms IMU
peaks along z and as a magnitude (docs/campaigns.md). With --stops, every stop arrival
(docs/campaigns.md) with its time, joint, limit and speed, and whether it came before the
landing. Used for "The pushes' 10 ms peak" and "Stops in the pre-impact stage" in
docs/reproduction.md.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from stage_probe import load  # noqa: E402

from fall_diagram.metrics import stop_arrivals  # noqa: E402
from fall_diagram.simulate import run  # noqa: E402


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("scenario", type=Path)
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument("--methods", default="stiff,adaptive")
    p.add_argument("--from", dest="t0", type=float, default=None)
    p.add_argument("--to", dest="t1", type=float, default=None)
    p.add_argument("--stops", action="store_true", help="list the stop arrivals")
    p.add_argument("--joints", default="")
    p.add_argument("--duration", type=float, default=None)
    args = p.parse_args()
    joints = [j for j in args.joints.split(",") if j]
    for method in args.methods.split(","):
        r = run(load(args.scenario, args.set), method, duration=args.duration, record=False)
        logs, robot, m = r.logs, r.fall.robot, r.metrics
        idx = [robot.motor(j) for j in joints]
        names = robot.contact_force_names
        t = logs["t"]
        print(f"== {method}: first impact {m['first_impact_body']} at {m['impact_time_s']} s, "
              f"landing at {m['landing_time_s']} s")
        if args.stops:
            x = logs["state"]
            q = x[:, robot.q_index]  # as fall_diagram.metrics reads them
            v = x[:, robot.plant.num_positions() + robot.v_index]
            landing = m["landing_time_s"] if m["landing_time_s"] is not None else np.inf
            for k, j, speed in stop_arrivals(q, v, robot.lower, robot.upper):
                limit = "upper" if robot.upper[j] - q[k, j] < q[k, j] - robot.lower[j] \
                    else "lower"
                when = "before" if t[k] < landing else "after"
                print(f"stop arrival: {robot.motors[j]} at {t[k]:.3f} s, {limit} limit, "
                      f"{speed:.2f} rad/s ({when} the landing)")
        if args.t0 is None or args.t1 is None:
            print()
            continue
        print("| t (s) | IMU x, y, z (m/s²) | magnitude | largest contact force (N) | "
              + " | ".join(f"{j} τ (N m), K" for j in joints) + " |")
        print("|---|---|---|---|" + "---|" * len(joints))
        for i in np.flatnonzero((t >= args.t0 - 1e-9) & (t <= args.t1 + 1e-9)):
            a = logs["imu"][i]
            f = logs["contact_forces"][i]
            k = int(np.argmax(f))
            cells = [f"{logs['tau_unclipped'][i, j]:+.1f}, {logs['kp'][i, j]:.0f}" for j in idx]
            print(f"| {t[i]:.3f} | {a[0]:+.1f}, {a[1]:+.1f}, {a[2]:+.1f} | "
                  f"{np.linalg.norm(a):.1f} | {f[k]:.0f} ({names[k]}) | "
                  + " | ".join(cells) + " |")
        print(f"10 ms IMU peak: z {m['peak_imu_accel_z_filtered_mps2']:.1f}, magnitude "
              f"{m['peak_imu_accel_filtered_norm_mps2']:.1f}; after the first 10 ms: z "
              f"{m['peak_imu_accel_z_filtered_after_10ms_mps2']:.1f}, magnitude "
              f"{m['peak_imu_accel_filtered_norm_after_10ms_mps2']:.1f} m/s²\n", flush=True)


if __name__ == "__main__":
    main()
