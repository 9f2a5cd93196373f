"""One row per family and method of a campaign folder: the outcomes the gain ablations of
docs/reproduction.md ("The gain-rate weight over the families") compare.

    python benchmarks/family_outcomes.py out/fall_suite out/b_1e8 [--methods adaptive]

Columns: K / B reversals per second (median of the runs' per-joint medians), stop
arrivals per fall (mean, any joint), runs with a leg or torso stop arrival, head contact,
the 10 ms IMU peak along z and as a magnitude (median), the z peak after the first 10 ms
(median), the largest selected torque over its limit, runs with gain QP failures, and for
drops landed standing / toppled. The suite's families first, then any other the folder has. Reads only results.parquet. Not a test.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import pandas as pd

FAMILIES = ("drops", "pushes", "walls", "tables")  # the suite's, first; then the others


def rows(folder: Path, methods: list[str] | None) -> list[str]:
    r = pd.read_parquet(folder / "results.parquet")
    r = r[r["status"] == "ok"]
    for col in ("gain_K_reversals_per_s_median", "gain_B_reversals_per_s_median",
                "max_selected_torque_ratio", "qp_failures"):
        if col not in r:  # a folder without the adaptive method has no gain metrics
            r = r.assign(**{col: float("nan")})
    out = []
    found = list(r["family"].unique())
    for fam in [f for f in FAMILIES if f in found] + [f for f in found if f not in FAMILIES]:
        for method in (methods or sorted(r["method"].unique())):
            g = r[(r["family"] == fam) & (r["method"] == method)]
            if not len(g):
                continue
            drops = (f"{int(g['landed_standing'].sum())} / {int(g['toppled'].sum())}"
                     if fam == "drops" else "–")
            out.append(
                f"| {folder.name} | {fam} ({len(g)}) | {method} | "
                f"{g['gain_K_reversals_per_s_median'].median():.1f} / "
                f"{g['gain_B_reversals_per_s_median'].median():.1f} | "
                f"{g['stop_arrivals'].mean():.2f} | "
                f"{int((g['stop_arrivals_legs_torso'] > 0).sum())} | "
                f"{int(g['head_contact'].sum())} | "
                f"{g['peak_imu_accel_z_filtered_mps2'].median():.0f} / "
                f"{g['peak_imu_accel_filtered_norm_mps2'].median():.0f} | "
                f"{g['peak_imu_accel_z_filtered_after_10ms_mps2'].median():.0f} | "
                f"{g['max_selected_torque_ratio'].max():.3f} | "
                f"{int((g['qp_failures'] > 0).sum()) if g['qp_failures'].notna().any() else '–'}"
                f" | {drops} |")
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("folders", nargs="+", type=Path)
    p.add_argument("--methods", default=None, help="comma-separated (default: all)")
    a = p.parse_args()
    methods = a.methods.split(",") if a.methods else None
    print("| folder | family (runs) | method | K / B reversals per s (median) | stop arrivals "
          "per fall | runs with a leg/torso stop arrival | head contact | 10 ms IMU peak "
          "z / magnitude, median | z after 10 ms, median | largest selected τ / τ_max | "
          "runs with gain QP failures | drops: landed standing / toppled |")
    print("|" + "---|" * 12)
    for f in a.folders:
        for line in rows(f, methods):
            print(line)


if __name__ == "__main__":
    main()
