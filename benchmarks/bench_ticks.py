"""Where a control tick goes: both QPs' tick breakdown and the real-time factor per scenario.

    python benchmarks/bench_ticks.py [--runs 3] [--method adaptive] [--scenarios a,b]
    python benchmarks/bench_ticks.py --baseline /path/to/another/checkout   # both, and ratios

For every scenario file in scenarios/ (recording off, one process, one core), runs the
method `--runs` times round-robin and reports the median real-time factor, and, from the
last run, the median and p99 of the gain QP's and the pre-impact QP's tick parts (ms):
dynamics terms, everything before the solver call (dynamics + coefficient updates), the
solver call, and the whole tick. Numbers go to docs/performance.md; compare within one
invocation only (the machine is noisy). With --baseline, the same runs of another checkout
of the project (its own fall_diagram, through PYTHONPATH) alternate with this one's, and a
last table gives this checkout's real-time factor over the baseline's.
"""

from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from fall_diagram import preimpact_qp  # noqa: E402
from fall_diagram.campaign.sweep import versions  # noqa: E402
from fall_diagram.scenario import load_scenario, scenario_names  # noqa: E402
from fall_diagram.simulate import run  # noqa: E402


class PreImpactTimes:
    """Records the parts of every pre-impact QP tick (wraps PreImpactQp.solve)."""

    def __init__(self):
        self.rows = []
        self._orig = preimpact_qp.PreImpactQp.solve
        recorder = self

        def solve(qp, *args, **kw):
            sol = recorder._orig(qp, *args, **kw)
            if sol.success:
                recorder.rows.append((sol.dynamics_time, sol.task_time, sol.update_time,
                                      sol.solve_time, sol.total_time))
            return sol

        preimpact_qp.PreImpactQp.solve = solve


def stats(values) -> str:
    v = np.asarray(values, dtype=float) * 1e3
    if not len(v):
        return "– | –"
    return f"{np.median(v):.3f} | {np.percentile(v, 99):.3f}"


def rtf_of(src: str | None, scenarios: str, method: str) -> dict:
    """{scenario: real-time factor} of one run of every scenario with the checkout `src`
    (None: this one) and its own scenario files, in a fresh process."""
    import json
    import os
    import subprocess

    env = dict(os.environ)
    if src:
        env["PYTHONPATH"] = src
    code = (
        "import json, sys; from pathlib import Path\n"
        "from fall_diagram.scenario import load_scenario, scenario_names\n"
        "from fall_diagram.simulate import run\n"
        f"names = {scenarios!r}.split(',') if {scenarios!r} else None\n"
        "out = {}\n"
        f"for f in sorted(Path({str(Path(src or REPO) / 'scenarios')!r}).glob('*.yaml')):\n"
        "    for n in scenario_names(f):\n"
        "        if names and n not in names: continue\n"
        f"        m = run(load_scenario(f, n), {method!r}, record=False).metrics\n"
        "        out[n] = m['realtime_factor']\n"
        "print(json.dumps(out))\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=env, cwd="/")
    if proc.returncode != 0:
        raise RuntimeError(proc.stderr[-2000:])
    return json.loads(proc.stdout.strip().splitlines()[-1])


def compare(baseline: str, runs: int, scenarios: str, method: str) -> None:
    mine, theirs = {}, {}
    for _ in range(runs):  # alternate, so that the machine's drift hits both alike
        for src, store in ((None, mine), (baseline, theirs)):
            for name, rtf in rtf_of(src, scenarios, method).items():
                store.setdefault(name, []).append(rtf)
    print(f"\nReal-time factor, this checkout against {baseline} ({runs} alternating runs, "
          f"medians):\n")
    print("| scenario | baseline | this | ratio |")
    print("|---|---|---|---|")
    for name in mine:
        a, b = statistics.median(theirs[name]), statistics.median(mine[name])
        print(f"| {name} | {a:.2f} | {b:.2f} | {b / a:.2f} |")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=int, default=3)
    p.add_argument("--method", default="adaptive")
    p.add_argument("--scenarios", default="", help="comma-separated scenario names")
    p.add_argument("--baseline", help="another checkout of the project to compare with")
    args = p.parse_args()
    if args.baseline:
        compare(args.baseline, args.runs, args.scenarios, args.method)
        return
    cases = []
    for f in sorted((REPO / "scenarios").glob("*.yaml")):
        for name in scenario_names(f):
            if not args.scenarios or name in args.scenarios.split(","):
                cases.append(load_scenario(f, name))
    pre = PreImpactTimes()
    rtf = {s.name: [] for s in cases}
    last = {}
    for _ in range(args.runs):
        for s in cases:
            pre.rows.clear()
            r = run(s, args.method, record=False)
            rtf[s.name].append(r.metrics["realtime_factor"])
            last[s.name] = (r.metrics, list(pre.rows))
    print(f"versions: {versions()}; method {args.method}, {args.runs} runs per scenario, "
          "recording off\n")
    print("| scenario | simulated (s) | real-time factor, median | min | max |")
    print("|---|---|---|---|---|")
    for s in cases:
        v = rtf[s.name]
        print(f"| {s.name} | {s.duration} | {statistics.median(v):.2f} | {min(v):.2f} | "
              f"{max(v):.2f} |")
    print("\nGain QP tick (ms, last run): median | p99 of each part\n")
    print("| scenario | ticks | dynamics med | p99 | before the solver med | p99 | solver med "
          "| p99 | whole tick med | p99 |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for s in cases:
        m = last[s.name][0]
        if not m.get("qp_ticks"):
            continue
        cells = [f"{m[f'qp_{k}_ms_median']:.3f} | {m[f'qp_{k}_ms_p99']:.3f}"
                 for k in ("dynamics", "update", "solve", "tick")]
        print(f"| {s.name} | {m['qp_ticks']} | " + " | ".join(cells) + " |")
    print("\nPre-impact QP tick (ms, last run): median | p99 of each part\n")
    print("| scenario | ticks | dynamics med | p99 | tasks med | p99 | before the solver med "
          "| p99 | solver med | p99 | whole tick med | p99 |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for s in cases:
        rows = last[s.name][1]
        if not rows:
            continue
        cols = list(zip(*rows))
        print(f"| {s.name} | {len(rows)} | " + " | ".join(stats(c) for c in cols) + " |")


if __name__ == "__main__":
    main()
