"""The push and obstacle families of a fall-suite folder, adaptive against stiff, fall by
fall: the 10 ms IMU peak (medians, the per-fall ratio's median, falls at or below
stiff's), runs with a leg or torso stop arrival, head contact per method.

    python benchmarks/push_families.py SUITE_FOLDER [--families pushes,walls,tables]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import pandas as pd


def summary(folder: Path, families: list[str]) -> list[str]:
    x = pd.read_parquet(folder / "results.parquet")
    x = x[x["status"] == "ok"].assign(fall=lambda d: d["run_id"].str.rsplit("-", n=1).str[0])
    lines = []
    for family in families:
        g = x[x["family"] == family]
        if g.empty:
            continue

        def wide(col):
            return g.pivot(index="fall", columns="method", values=col)

        peak = wide("peak_imu_accel_z_filtered_mps2").astype(float)
        stops = wide("stop_arrivals_legs_torso").astype(float) > 0
        head = wide("head_contact").astype(bool)
        ratio = peak["adaptive"] / peak["stiff"]
        lines.append(
            f"{family} ({len(peak)} falls): 10 ms peak median adaptive "
            f"{peak['adaptive'].median():.0f}, stiff {peak['stiff'].median():.0f} m/s^2; "
            f"ratio median {ratio.median():.2f}; at or below stiff "
            f"{int((peak['adaptive'] <= peak['stiff']).sum())}/{len(peak)}; leg/torso stop "
            f"arrival adaptive {int(stops['adaptive'].sum())}, stiff "
            f"{int(stops['stiff'].sum())}; head contact "
            + ", ".join(f"{m} {int(head[m].sum())}" for m in head.columns))
    return lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folder", type=Path)
    ap.add_argument("--families", default="pushes,walls,tables")
    args = ap.parse_args()
    for line in summary(args.folder, args.families.split(",")):
        print(line)


if __name__ == "__main__":
    main()
