"""The forward push with the robot and the push turned together about the vertical: the
same fall at every heading when the QPs' contact tangents turn with the bodies, another
one every 45 degrees with the world's (docs/gain_qp.md).

    python benchmarks/heading_invariance.py [--degrees 0,22.5,45,67.5,90,135,180] [--tangents world,body]
        [--num-generators 4]

One run per (tangents, heading) of scenarios/push_forward.yaml, method adaptive, recording
off: the scenario turned by the heading (the campaigns' `heading_deg`), and
`contact_tangents` set in the four QP configs. Prints the first contact, its time, the
10 ms IMU peak along z, the stop arrivals and the final torso tilt. Not a test (the test
is tests/test_preimpact_closed_loop.py::test_body_tangents_make_the_push_the_same_whatever_the_robots_heading).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from fall_diagram.campaign.parameters import load_with_parameters  # noqa: E402
from fall_diagram.simulate import run  # noqa: E402


def fall(degrees: float, tangents: str, num_generators: int) -> dict:
    s = load_with_parameters(REPO / "scenarios" / "push_forward.yaml",
                             {"heading_deg": degrees})
    c = s.controller
    for qp in (c.reshaping.qp, c.flight.qp, c.adaptive.qp, c.adaptive.stance.qp):
        qp.contact_tangents = tangents
        qp.num_generators = num_generators
    return run(s, "adaptive", record=False).metrics


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--degrees", default="0,22.5,45,67.5,90,135,180")
    ap.add_argument("--tangents", default="world,body")
    ap.add_argument("--num-generators", type=int, default=4)
    args = ap.parse_args()
    print("| tangents | heading (deg) | first contact | at (s) | 10 ms IMU peak z (m/s²) "
          "| stop arrivals | final torso tilt (rad) |")
    print("|---|---|---|---|---|---|---|")
    for tangents in args.tangents.split(","):
        for deg in (float(d) for d in args.degrees.split(",")):
            m = fall(deg, tangents, args.num_generators)
            print(f"| {tangents} | {deg:g} | {m['first_contact_body']} | "
                  f"{m['first_contact_time_s']:.3f} | "
                  f"{m['peak_imu_accel_z_filtered_mps2']:.1f} | {m['stop_arrivals']} | "
                  f"{m['final_torso_tilt_rad']:.3f} |", flush=True)


if __name__ == "__main__":
    main()
