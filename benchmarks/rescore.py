"""Recompute a campaign's metrics from its kept logs with the current metrics code.

    fall-diagram sweep CAMPAIGN.yaml --workers 2 --keep-logs --out DIR
    python benchmarks/rescore.py DIR [--columns gain_K_reversals_per_s_median ...]

For every run of DIR with a `log.npz`, rebuilds its diagram from the run's
`scenario.yaml` (the same scenario and method, no simulation) and calls
`fall_diagram.metrics.compute_metrics` on the logged signals; writes
DIR/results_rescored.parquet (the results' columns, the recomputed metrics in place of
the stored ones; wall time and real-time factor are the stored run's) and prints, per
method, the medians of the chosen columns before and after. Use it when a metric's
definition changed and the runs did not: the simulation is not repeated, so nothing but
the metric can differ.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from fall_diagram.diagram import MakeFallDiagram  # noqa: E402
from fall_diagram.metrics import compute_metrics  # noqa: E402
from fall_diagram.scenario import load_scenario  # noqa: E402

DEFAULT_COLUMNS = ("gain_K_reversals_per_s_median", "gain_B_reversals_per_s_median",
                   "gain_at_bound_fraction", "gain_zero_fraction",
                   "max_selected_torque_ratio")


def rescore_run(run: Path) -> dict:
    info = json.loads((run / "run.json").read_text())
    stored = json.loads((run / "metrics.json").read_text())
    scenario = load_scenario(run / "scenario.yaml")
    fall = MakeFallDiagram(scenario, method=info["method"])
    with np.load(run / "log.npz") as z:
        logs = {k: z[k] for k in z.files}
    m = compute_metrics(fall, logs, stored["wall_time_s"], stored["sim_time_s"])
    return {"run_id": run.name, **m}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("campaign_dir", type=Path)
    p.add_argument("--columns", nargs="*", default=list(DEFAULT_COLUMNS))
    args = p.parse_args()
    results = pd.read_parquet(args.campaign_dir / "results.parquet")
    runs = [r for r in sorted((args.campaign_dir / "runs").iterdir())
            if (r / "log.npz").exists()]
    if not runs:
        sys.exit(f"{args.campaign_dir}: no run has a log.npz (sweep with --keep-logs)")
    new = pd.DataFrame([rescore_run(r) for r in runs]).set_index("run_id")
    out = results.set_index("run_id")
    keep = [c for c in new.columns if c in out.columns and c not in
            ("wall_time_s", "realtime_factor")]
    before = out.loc[new.index, keep].copy()
    out.loc[new.index, keep] = new[keep]
    out.reset_index().to_parquet(args.campaign_dir / "results_rescored.parquet")
    print(f"{args.campaign_dir}: {len(runs)} runs rescored "
          f"-> {args.campaign_dir / 'results_rescored.parquet'}")
    for method, idx in out.loc[new.index].groupby("method").groups.items():
        for c in args.columns:
            if c not in out.columns:
                continue
            b = pd.to_numeric(before.loc[idx, c], errors="coerce").median()
            a = pd.to_numeric(out.loc[idx, c], errors="coerce").median()
            print(f"  {method}: {c} median {b:.4g} -> {a:.4g}")


if __name__ == "__main__":
    main()
