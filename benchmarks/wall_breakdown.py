"""Where a run's wall time goes: Drake's own step against the Python systems' callbacks.

    python benchmarks/wall_breakdown.py [--runs 3] [--methods stiff,adaptive] [SCENARIO.yaml ...]

Runs each scenario (default: scenarios/push_forward.yaml) with each method, recording off,
`--runs` times round-robin in this process, and times the simulator's AdvanceTo calls and,
inside them, every Python callback the diagram's systems run at the plant step or at their
ticks (wrapped with a timer). What AdvanceTo spends outside those callbacks is Drake's own
work (the plant's discrete step with SAP, SceneGraph, the IMU, the loggers). Medians over
the runs, per method: the total in AdvanceTo, in Drake, in each callback (s) and per call
(us). Nested callbacks (the ticks' QPs, the PD's upstream evaluations) are listed apart and
not added twice. Numbers go to docs/performance.md; compare within one invocation.
"""

from __future__ import annotations

import argparse
import collections
import functools
import statistics
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import pydrake.systems.analysis as analysis  # noqa: E402

from fall_diagram import simulate  # noqa: E402
from fall_diagram.campaign.sweep import versions  # noqa: E402
from fall_diagram.scenario import load_scenario  # noqa: E402
from fall_diagram.systems import (  # noqa: E402
    adaptive_controller,
    fall_detector,
    flight,
    gain_controllers,
    impact_monitor,
    kinematics,
    landing_search,
    pd_actuator,
    preimpact,
    pushes,
    rest_detector,
    stance,
    ticks,
)

# (class, method, top level): top-level callbacks are the ones Drake calls directly; their
# sum is the Python time inside AdvanceTo. The others run inside them.
CALLBACKS = [
    (ticks.TickedController, "_maybe_tick", True),
    (impact_monitor.ImpactMonitor, "_update", True),
    (pd_actuator.PdActuator, "_calc_tau_unclipped", True),
    (pd_actuator.PdActuator, "_calc_actuation", True),
    (landing_search.LandingPointSearch, "_update_plan", True),
    (landing_search.LandingPointSearch, "_calc_vector", True),
    (fall_detector.FallDetector, "_update", True),
    (rest_detector.RestDetector, "_update", True),
    (pushes.Pushes, "_calc", True),
    (adaptive_controller.AdaptiveGains, "tick", False),
    (adaptive_controller.AdaptiveGains, "wants_tick", False),
    (preimpact.PreImpactController, "tick", False),
    (flight.FlightController, "tick", False),
    (stance.StanceController, "tick", False),
    (impact_monitor.ImpactMonitor, "_calc_forces", False),
    (gain_controllers.CommandSelector, "_calc_command", False),
    (kinematics.RobotKinematics, "_calc", False),
]


class Timers:
    def __init__(self):
        self.total = collections.Counter()
        self.calls = collections.Counter()
        self.top = set()
        for cls, name, top in CALLBACKS:
            if not hasattr(cls, name):
                continue
            key = f"{cls.__name__}.{name}"
            if top:
                self.top.add(key)
            setattr(cls, name, self._wrap(getattr(cls, name), key))
        timers = self
        base = analysis.Simulator

        class TimedSimulator(base):
            def AdvanceTo(self, t):
                t0 = time.perf_counter()
                result = base.AdvanceTo(self, t)
                timers.total["AdvanceTo"] += time.perf_counter() - t0
                return result

        simulate.Simulator = TimedSimulator

    def _wrap(self, fn, key):
        timers = self

        @functools.wraps(fn)
        def timed(*args, **kwargs):
            t0 = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                timers.total[key] += time.perf_counter() - t0
                timers.calls[key] += 1
        return timed

    def reset(self):
        self.total.clear()
        self.calls.clear()


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("scenarios", nargs="*", type=Path,
                   default=[REPO / "scenarios" / "push_forward.yaml"])
    p.add_argument("--runs", type=int, default=3)
    p.add_argument("--methods", default="stiff,adaptive")
    args = p.parse_args()
    methods = args.methods.split(",")
    timers = Timers()
    print(f"versions: {versions()}")
    for path in args.scenarios:
        scenario = load_scenario(path)
        samples = {m: collections.defaultdict(list) for m in methods}
        for _ in range(args.runs):
            for method in methods:
                timers.reset()
                out = simulate.run(scenario, method=method, record=False)
                adv = timers.total["AdvanceTo"]
                python = sum(v for k, v in timers.total.items() if k in timers.top)
                s = samples[method]
                s["simulated (s)"].append(out.metrics.get("sim_time_s") or float("nan"))
                s["AdvanceTo (s)"].append(adv)
                s["Python callbacks (s)"].append(python)
                s["Drake's own (s)"].append(adv - python)
                for key, v in timers.total.items():
                    if key != "AdvanceTo":
                        s[key].append(v)
                        s[key + " calls"].append(timers.calls[key])
        print(f"\n{path.name}: medians of {args.runs} runs (s; per call in us)\n")
        keys = list(dict.fromkeys(k for m in methods for k in samples[m]
                                  if not k.endswith(" calls")))
        print("| | " + " | ".join(methods) + " |")
        print("|---|" + "---|" * len(methods))
        for key in keys:
            cells = []
            for m in methods:
                v = samples[m].get(key)
                if not v:
                    cells.append("-")
                    continue
                med = statistics.median(v)
                n = samples[m].get(key + " calls")
                cells.append(f"{med:.3f}" + (f" ({med / statistics.median(n) * 1e6:.0f} us x "
                                              f"{int(statistics.median(n))})" if n else ""))
            print(f"| {key} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    sys.exit(main())
