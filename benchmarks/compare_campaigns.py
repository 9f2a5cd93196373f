"""Do two runs of a campaign agree? Outcomes per method, fall by fall.

    python benchmarks/compare_campaigns.py A_DIR B_DIR [--methods adaptive]
        [--match params --ignore solver,time_step]

Matches the runs of two campaign folders by (family, sample, method): the same fall drawn
from the same campaign file, whatever else changed (the code, the solver, the plant step,
an option under study). With --match params, by (family, method, the fall's parameters
but those in --ignore): a slice of a campaign against the campaign itself (the slice's
grid has other sample numbers), the slice setting one more parameter. For each method, prints the fraction of matched falls whose
outcome agrees: toppled, any stop arrival, any leg or torso stop arrival, head contact,
torso contact, a QP failure; then the medians of the main metrics in each folder. This is
how a change that must not change results is checked against the fall suite
(docs/performance.md, docs/fall_suite.md).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import pandas as pd

OUTCOMES = {
    "toppled": lambda d: d["toppled"],
    "stop arrival": lambda d: pd.to_numeric(d["stop_arrivals"]) > 0,
    "leg/torso stop arrival": lambda d: pd.to_numeric(d["stop_arrivals_legs_torso"]) > 0,
    "head contact": lambda d: d["head_contact"],
    "torso contact": lambda d: d["torso_contact"],
    "QP failure": lambda d: (_count(d, "qp_failures") + _count(d, "preimpact_qp_failures")) > 0,
}


def _count(d: pd.DataFrame, column: str) -> pd.Series:
    """A count column as numbers (0 where absent: a campaign without that QP)."""
    if column not in d:
        return pd.Series(0.0, index=d.index)
    return pd.to_numeric(d[column]).fillna(0)
METRICS = ("peak_imu_accel_z_filtered_mps2", "peak_imu_accel_z_filtered_after_10ms_mps2",
           "max_torque_ratio", "final_torso_tilt_rad")


def load(folder: Path, match: str = "sample", ignore=()) -> pd.DataFrame:
    df = pd.read_parquet(folder / "results.parquet")
    df = df[df["status"] == "ok"]
    if match == "sample":
        return df.set_index(["family", "sample", "method"])
    skip = {f"p_{name}" for name in ignore}
    params = sorted(c for c in df.columns if c.startswith("p_") and c not in skip)
    key = df[params].apply(lambda row: ";".join(
        f"{c[2:]}={float(v):.6g}" for c, v in row.items() if pd.notna(v)), axis=1)
    return df.assign(sample=key).set_index(["family", "sample", "method"])


def compare(a: pd.DataFrame, b: pd.DataFrame, methods=None) -> str:
    common = a.index.intersection(b.index)
    a, b = a.loc[common], b.loc[common]
    methods = methods or list(dict.fromkeys(common.get_level_values("method")))
    lines = ["| method | falls | " + " | ".join(OUTCOMES) + " |",
             "|---|---|" + "---|" * len(OUTCOMES)]
    for method in methods:
        am = a.xs(method, level="method")
        bm = b.xs(method, level="method")
        cells = []
        for fn in OUTCOMES.values():
            x, y = fn(am), fn(bm)
            both = x.notna() & y.notna()
            same = (x[both].astype(bool) == y[both].astype(bool))
            cells.append(f"{same.mean() * 100:.0f} % ({int(same.sum())}/{int(both.sum())})"
                         if both.any() else "–")
        lines.append(f"| {method} | {len(am)} | " + " | ".join(cells) + " |")
    same = pd.Series(True, index=common)
    for name in ("toppled", "stop arrival", "leg/torso stop arrival", "head contact"):
        x, y = OUTCOMES[name](a), OUTCOMES[name](b)
        # an outcome that one side does not define (toppled: feet-first landings only)
        # is compared where both define it, as in the table above
        same &= x.isna() | y.isna() | (x.astype("boolean") == y.astype("boolean")).fillna(False)
    lines += ["", f"Runs with the same topple, stop arrival, leg/torso stop arrival and head "
              f"contact: {int(same.sum())} / {len(same)} ({same.mean() * 100:.0f} %)"]
    differ = same.index[~same.to_numpy()]
    if len(differ):
        lines += ["", "The runs that differ (A -> B):", ""]
        for idx in differ:
            changes = []
            for name in ("toppled", "stop arrival", "leg/torso stop arrival", "head contact"):
                x, y = OUTCOMES[name](a.loc[[idx]]).iloc[0], OUTCOMES[name](b.loc[[idx]]).iloc[0]
                if pd.notna(x) and pd.notna(y) and bool(x) != bool(y):
                    changes.append(f"{name} {bool(x)} -> {bool(y)}")
            run = a.loc[[idx]]["run_id"].iloc[0] if "run_id" in a else "/".join(map(str, idx))
            lines.append(f"- {run} ({idx[1]}): " + ", ".join(changes))
    lines += ["", "| method | metric | median A | median B |", "|---|---|---|---|"]
    for method in methods:
        am = a.xs(method, level="method")
        bm = b.xs(method, level="method")
        for col in METRICS:
            if col in am and col in bm:
                lines.append(f"| {method} | {col} | {pd.to_numeric(am[col]).median():.3f} | "
                             f"{pd.to_numeric(bm[col]).median():.3f} |")
    return "\n".join(lines)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("a", type=Path)
    p.add_argument("b", type=Path)
    p.add_argument("--methods", help="comma-separated (default: all in both)")
    p.add_argument("--match", choices=("sample", "params"), default="sample")
    p.add_argument("--ignore", default="", help="comma-separated parameters (--match params)")
    args = p.parse_args()
    ignore = [x for x in args.ignore.split(",") if x]
    a, b = load(args.a, args.match, ignore), load(args.b, args.match, ignore)
    print(f"A = {args.a} ({len(a)} runs ok), B = {args.b} ({len(b)} runs ok), "
          f"{len(a.index.intersection(b.index))} matched\n")
    print(compare(a, b, args.methods.split(",") if args.methods else None))


if __name__ == "__main__":
    sys.exit(main())
