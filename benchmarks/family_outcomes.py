"""One row per family and method of a campaign folder: the outcomes the gain ablations of
docs/reproduction.md ("The gain-rate weight over the families") compare.

    python benchmarks/family_outcomes.py out/fall_suite out/b_1e8 [--methods adaptive]
    python benchmarks/family_outcomes.py out/out_of_suite --per-fall stiff

Columns: K / B reversals per second (median of the runs' per-joint medians), stop
arrivals per fall (mean, any joint), runs with a leg or torso stop arrival, head contact
(with, in brackets, those within 0.3 s of the landing and the fastest head speed),
the 10 ms IMU peak along z and as a magnitude (median), the z peak after the first 10 ms
(median), the largest selected torque over its limit, runs with gain QP failures, and for
drops landed standing / toppled (the suite's drops, and any family whose falls all land
feet first). The suite's families first, then any other the folder has. Reads only
results.parquet. With --per-fall METHOD: adaptive against METHOD on the same falls
(in how many its 10 ms IMU peaks and leg or torso stop arrivals are at or below METHOD's,
head contacts, and for drops whether it stands wherever METHOD does). Not a test.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import pandas as pd

FAMILIES = ("drops", "pushes", "walls", "tables")  # the suite's, first; then the others


EARLY_HEAD_S = 0.3  # a head contact this soon after the landing is "early"


def _head_cell(g: pd.DataFrame) -> str:
    """Head contacts: the count, then (early ones, by EARLY_HEAD_S after the landing, the
    first contact of a body other than a sole; the fastest head speed) where any."""
    head = g[g["head_contact"].fillna(False).astype(bool)]
    if not len(head):
        return "0"
    # (a family without a pre-impact stage, drops, has no landing time: none is early)
    landing = head["landing_time_s"] if "landing_time_s" in head else float("nan")
    after = head["guard_contact_times_s.head"] - landing
    return (f"{len(head)} ({int((after <= EARLY_HEAD_S).sum())}; "
            f"{head['head_impact_speed_mps'].max():.1f} m/s)")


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
            # a drop family: the suite's, or any whose every fall lands feet first
            is_drop = fam == "drops" or bool(g["feet_first"].fillna(False).astype(bool).all())
            drops = (f"{int(g['landed_standing'].fillna(False).astype(bool).sum())} / "
                     f"{int(g['toppled'].fillna(False).astype(bool).sum())}"
                     if is_drop else "–")
            out.append(
                f"| {folder.name} | {fam} ({len(g)}) | {method} | "
                f"{g['gain_K_reversals_per_s_median'].median():.1f} / "
                f"{g['gain_B_reversals_per_s_median'].median():.1f} | "
                f"{g['stop_arrivals'].mean():.2f} | "
                f"{int((g['stop_arrivals_legs_torso'] > 0).sum())} | "
                f"{_head_cell(g)} | "
                f"{g['peak_imu_accel_z_filtered_mps2'].median():.0f} / "
                f"{g['peak_imu_accel_filtered_norm_mps2'].median():.0f} | "
                f"{g['peak_imu_accel_z_filtered_after_10ms_mps2'].median():.0f} | "
                f"{g['max_selected_torque_ratio'].max():.3f} | "
                f"{int((g['qp_failures'] > 0).sum()) if g['qp_failures'].notna().any() else '–'}"
                f" | {drops} |")
    return out


def per_fall(folder: Path, against: str = "stiff") -> list[str]:
    """adaptive against `against` fall by fall (the same falls of one folder)."""
    r = pd.read_parquet(folder / "results.parquet")
    r = r[r["status"] == "ok"]
    out = []
    for fam in r["family"].unique():
        g = r[r["family"] == fam]

        def col(name, g=g):
            t = g.pivot(index="fall_id", columns="method", values=name)
            return t.dropna(subset=[c for c in ("adaptive", against) if c in t])

        if not {"adaptive", against} <= set(g["method"]):
            continue
        cells = []
        for name, label in (("peak_imu_accel_z_filtered_mps2", "10 ms z"),
                            ("peak_imu_accel_filtered_norm_mps2", "10 ms magnitude"),
                            ("peak_imu_accel_filtered_norm_after_10ms_mps2",
                             "magnitude after 10 ms")):
            t = col(name)
            cells.append(f"{int((t['adaptive'] <= t[against]).sum())} of {len(t)} "
                         f"({(t['adaptive'] / t[against]).median():.2f})")
        t = col("stop_arrivals_legs_torso")
        cells.append(f"{int((t['adaptive'] <= t[against]).sum())} of {len(t)}")
        h = col("head_contact").astype(bool)
        cells.append(f"{int(h['adaptive'].sum())} / {int(h[against].sum())} / "
                     f"{int((h['adaptive'] & ~h[against]).sum())}")
        st = g.pivot(index="fall_id", columns="method", values="landed_standing")
        if st[against].notna().all():
            st = st.fillna(False).astype(bool)
            cells.append(f"{int((st[against] & st['adaptive']).sum())} of "
                         f"{int(st[against].sum())}")
        else:
            cells.append("–")
        out.append(f"| {folder.name} | {fam} | " + " | ".join(cells) + " |")
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("folders", nargs="+", type=Path)
    p.add_argument("--methods", default=None, help="comma-separated (default: all)")
    p.add_argument("--per-fall", metavar="METHOD", default=None,
                   help="instead: adaptive against METHOD fall by fall (e.g. stiff)")
    a = p.parse_args()
    if a.per_fall:
        m = a.per_fall
        print(f"| folder | family | 10 ms IMU peak z at or below {m}'s (median ratio) | "
              f"10 ms magnitude | magnitude after 10 ms | leg/torso stop arrivals at or "
              f"below {m}'s | head contact: adaptive / {m} / adaptive only | where {m} "
              "lands standing, adaptive does too |")
        print("|" + "---|" * 8)
        for f in a.folders:
            for line in per_fall(f, m):
                print(line)
        return
    methods = a.methods.split(",") if a.methods else None
    print("| folder | family (runs) | method | K / B reversals per s (median) | stop arrivals "
          "per fall | runs with a leg/torso stop arrival | head contact (early; fastest) | "
          "10 ms IMU peak z / magnitude, median | z after 10 ms, median | largest selected "
          "τ / τ_max | runs with gain QP failures | drops: landed standing / toppled |")
    print("|" + "---|" * 12)
    for f in a.folders:
        for line in rows(f, methods):
            print(line)


if __name__ == "__main__":
    main()
