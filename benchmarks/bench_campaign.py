"""Campaign throughput: runs per minute with 1 and 2 workers, local and Ray, in one go.

    python benchmarks/bench_campaign.py                  # smoke + a 40-run slice of the suite
    python benchmarks/bench_campaign.py --backends local --slice 20

The slice is 10 falls spread evenly over the fall suite's families (each with its 4
methods), so that drops, pushes and obstacle falls all count. Every configuration runs the
same runs into a fresh folder; the table gives the wall time, runs per minute, and the
speed-up over 1 worker of the same backend (target on this 2-core machine: >= 0.8 x the
number of workers). Numbers go to docs/performance.md.
"""

from __future__ import annotations

import argparse
import dataclasses as dc
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from fall_diagram.campaign.engines import make_engine  # noqa: E402
from fall_diagram.campaign.spec import load_campaign  # noqa: E402
from fall_diagram.campaign.sweep import run_campaign, versions  # noqa: E402


def suite_slice(runs: int):
    suite = load_campaign(REPO / "scenarios" / "campaigns" / "fall_suite.yaml")
    falls = list(dict.fromkeys(r.fall_id for r in suite.runs))
    per_fall = len(suite.runs) // len(falls)
    n = max(1, runs // per_fall)
    chosen = {falls[int(i * len(falls) / n)] for i in range(n)}
    return dc.replace(suite, name=f"fall_suite[{n} falls]",
                      runs=[r for r in suite.runs if r.fall_id in chosen])


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--backends", default="local,ray")
    p.add_argument("--workers", default="1,2")
    p.add_argument("--slice", type=int, default=40, help="runs in the suite slice")
    args = p.parse_args()
    backends = args.backends.split(",")
    workers = [int(w) for w in args.workers.split(",")]
    campaigns = [load_campaign(REPO / "scenarios" / "campaigns" / "smoke.yaml"),
                 suite_slice(args.slice)]
    print(f"versions: {versions()}")
    rows = []
    for campaign in campaigns:
        for backend in backends:
            base = None
            for w in workers:
                with tempfile.TemporaryDirectory() as tmp:
                    start = time.perf_counter()
                    manifest = run_campaign(campaign, Path(tmp), make_engine(backend, w),
                                            stream=None)
                    wall = time.perf_counter() - start
                failed = manifest["sessions"][-1]["failed"]
                rate = 60.0 * len(campaign.runs) / wall
                base = rate if base is None else base
                rows.append((campaign.name, len(campaign.runs), backend, w, wall, rate,
                             rate / base, failed))
                print(f"  {campaign.name} {backend} x{w}: {wall:.1f} s, {rate:.1f} runs/min",
                      file=sys.stderr)
    print("\n| campaign | runs | backend | workers | wall (s) | runs/min | speed-up vs 1 worker "
          "| not ok |")
    print("|---|---|---|---|---|---|---|---|")
    for name, n, backend, w, wall, rate, speedup, failed in rows:
        print(f"| {name} | {n} | {backend} | {w} | {wall:.1f} | {rate:.1f} | {speedup:.2f} "
              f"| {failed} |")


if __name__ == "__main__":
    main()
