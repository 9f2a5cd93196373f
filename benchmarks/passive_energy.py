"""Energy through the impact of a passive robot: no energy from nowhere.

    python benchmarks/passive_energy.py [--steps 0.001,0.0025,0.005] [--duration 0.9]

The 1 m drop (tests' drop posture) with every joint's PD gains at 0 (`controller.stiff.kp`
and `.kd` set to 0 for every motor, method `stiff`): a ragdoll whose only forces are
gravity, the floor's and the pads' compliant point contact (Hunt-Crossley, SAP's `lagged`
approximation), the model's joint damping and Drake's joint limits. Its mechanical energy
E = KE + PE (gravity) + the pads' elastic energy (1/2 k d^2 per point pair, k the series
combination of the two geometries' point stiffnesses, d the penetration) must not rise.
Per plant step: E at release, at the end, the largest rise of E above its running
minimum (and when), the same for KE + PE alone (the energy the pads give back as the body
rebounds). The elastic term is the point model's, not SAP's own (its regularised contact
stores a little more or less at a step), so the numbers are bounds to read, given in
docs/impact_physics.md; tests/test_contact.py holds the 1 ms drop to looser ones.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "tests"))

from conftest import passive_drop_energies  # noqa: E402


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", default="0.001,0.0025,0.005")
    p.add_argument("--duration", type=float, default=0.9)
    args = p.parse_args()
    print("| plant step (s) | E at release (J) | E at the end (J) | largest rise of E above its "
          "running minimum (J, at t) | of KE + PE alone (J, at t) |")
    print("|---|---|---|---|---|")
    for step in (float(v) for v in args.steps.split(",")):
        a = passive_drop_energies(step, args.duration)
        E, M = a[:, 1] + a[:, 2] + a[:, 3], a[:, 1] + a[:, 2]
        rise, rise_m = E - np.minimum.accumulate(E), M - np.minimum.accumulate(M)
        print(f"| {step:g} | {E[0]:.1f} | {E[-1]:.1f} | {rise.max():.1f} "
              f"({a[rise.argmax(), 0]:.3f} s) | {rise_m.max():.1f} "
              f"({a[rise_m.argmax(), 0]:.3f} s) |")


if __name__ == "__main__":
    main()
