"""The gain QP's solver work in one closed-loop fall, per option set (not a test).

    python benchmarks/gain_qp_iterations.py scenarios/push_forward.yaml \
        [--variant NAME KEY=VALUE ...]...

Runs the scenario with method adaptive (recording off) once per variant, the variants
one after the other in this process, and prints for the gain QP's successful ticks the
median DAQP (or other solver) iterations, the solver's own reported solve time, the wall
time of the Solve call, the 10 ms IMU peak, the median B reversals per second and the
run's real-time factor. KEY is a scenario field path or a
campaign parameter (as in `fall-diagram sweep --set`), VALUE is YAML. Without --variant:
the defaults and each of this revision's options off (torque guard, joint-limit damper,
gain-rate term) and all three off. Numbers go to docs/performance.md; compare within one
invocation only.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from pydrake.common.yaml import yaml_dump, yaml_load  # noqa: E402

from fall_diagram import gain_qp  # noqa: E402
from fall_diagram.campaign.parameters import apply_parameters  # noqa: E402
from fall_diagram.campaign.spec import _absolute_model_paths, parse_set_values  # noqa: E402
from fall_diagram.scenario import load_scenario, scenario_names  # noqa: E402
from fall_diagram.simulate import run  # noqa: E402

OFF = {"guard": "controller.adaptive.torque_guard=null",
       "damper": "controller.adaptive.limit_damper_weight=0",
       "rate": "controller.adaptive.qp.gain_rate_weight=0"}
DEFAULT_VARIANTS = [
    ("defaults", []),
    ("no torque guard", [OFF["guard"]]),
    ("no joint-limit damper", [OFF["damper"]]),
    ("no gain-rate term", [OFF["rate"]]),
    ("none of the three", list(OFF.values())),
    ("damper on all joints", ["controller.adaptive.limit_damper_joints=all"]),
]


class Ticks:
    """Records (wall solve time, reported solve time, iterations) of every successful
    gain-QP tick (wraps GainQp.solve)."""

    def __init__(self):
        self.rows = []
        original = gain_qp.GainQp.solve

        def solve(qp, *args, **kw):
            sol = original(qp, *args, **kw)
            if sol.success:
                self.rows.append((sol.solve_time, sol.solver_reported_time or np.nan,
                                  -1 if sol.iterations is None else sol.iterations))
            return sol

        gain_qp.GainQp.solve = solve


def scenario_with(path: Path, items: list[str]):
    name = scenario_names(path)[0]
    raw = yaml_load(filename=str(path), private=True)[name] or {}
    apply_parameters(raw, parse_set_values(items))
    _absolute_model_paths(raw, path.parent)  # as a campaign resolves a family's scenario
    return load_scenario(data=yaml_dump({name: raw}))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("scenario", type=Path)
    p.add_argument("--variant", nargs="+", action="append", metavar=("NAME", "KEY=VALUE"),
                   help="a variant: its name, then its KEY=VALUE settings")
    args = p.parse_args()
    variants = [(v[0], v[1:]) for v in args.variant] if args.variant else DEFAULT_VARIANTS
    ticks = Ticks()
    print(f"{args.scenario}, method adaptive\n")
    print("| variant | gain QP ticks | iterations (median) | solver-reported solve (ms, "
          "median) | Solve call wall (ms, median) | 10 ms IMU peak (m/s²) | B reversals / s (median) "
          "| real-time factor |")
    print("|---|---|---|---|---|---|---|---|")
    for name, items in variants:
        ticks.rows.clear()
        m = run(scenario_with(args.scenario, items), "adaptive", record=False).metrics
        a = np.array(ticks.rows, dtype=float).reshape(-1, 3)
        print(f"| {name} | {len(a)} | {np.median(a[:, 2]):.0f} | "
              f"{1e3 * np.nanmedian(a[:, 1]):.3f} | {1e3 * np.median(a[:, 0]):.3f} | "
              f"{m['peak_imu_accel_z_filtered_mps2']:.1f} | "
              f"{m['gain_B_reversals_per_s_median']:.1f} | {m['realtime_factor']:.2f} |",
              flush=True)


if __name__ == "__main__":
    main()
