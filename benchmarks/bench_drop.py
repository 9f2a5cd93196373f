"""Wall time and real-time factor of the 2 s, 1 m drop per method (median of N runs).

    python benchmarks/bench_drop.py [--runs 5] [--methods stiff,oneshot,zero,adaptive]
        [--contact-model hydroelastic_with_fallback]

Runs every method once per round, round after round, so that the machine's load drifts
evenly over the methods; prints a markdown table (median, min, max; ratio to stiff) and the
plant step and contact model used. No recording (it is not part of the simulation cost).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from fall_diagram.scenario import load_scenario  # noqa: E402
from fall_diagram.simulate import run  # noqa: E402


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=int, default=5)
    p.add_argument("--methods", default="stiff,oneshot,zero,adaptive")
    p.add_argument("--scenario-file", default=str(Path(__file__).resolve().parents[1]
                                                   / "scenarios" / "drop_1m.yaml"))
    p.add_argument("--contact-model", default=None,
                   help="override plant.contact_model (point, hydroelastic_with_fallback)")
    args = p.parse_args()
    scenario = load_scenario(args.scenario_file)
    if args.contact_model:
        scenario.plant.contact_model = args.contact_model
    methods = args.methods.split(",")
    walls = {m: [] for m in methods}
    extra = {m: {} for m in methods}
    for _ in range(args.runs):
        for m in methods:
            t0 = time.perf_counter()
            r = run(scenario, m, record=False)
            walls[m].append(r.metrics["wall_time_s"])
            extra[m] = r.metrics
            _ = time.perf_counter() - t0
    print(f"scenario {scenario.name}: {scenario.duration} s simulated, plant step "
          f"{scenario.plant.time_step} s, {scenario.plant.contact_model} contact "
          f"({scenario.plant.discrete_contact_approximation}), control period "
          f"{scenario.controller.control_period} s, {args.runs} runs per method\n")
    print("| method | wall median (s) | min | max | real-time factor (median) | wall / stiff |")
    print("|---|---|---|---|---|---|")
    base = statistics.median(walls[methods[0]])
    for m in methods:
        med = statistics.median(walls[m])
        print(f"| {m} | {med:.3f} | {min(walls[m]):.3f} | {max(walls[m]):.3f} | "
              f"{scenario.duration / med:.2f} | {med / base:.2f} |")
    if "adaptive" in extra and "qp_tick_ms_median" in extra["adaptive"]:
        a = extra["adaptive"]
        print(f"\nadaptive QP in the closed loop (last run): {a['qp_ticks']} ticks, "
              f"{a['qp_failures']} failures, solver {scenario.controller.adaptive.qp.solver}")
        print("\n| per tick (ms) | median | p99 |\n|---|---|---|")
        for key, label in (("qp_dynamics_ms", "dynamics terms"),
                           ("qp_update_ms", "dynamics + in-place update"),
                           ("qp_solve_ms", "solver"), ("qp_tick_ms", "whole tick")):
            print(f"| {label} | {a[key + '_median']:.3f} | {a[key + '_p99']:.3f} |")


if __name__ == "__main__":
    main()
