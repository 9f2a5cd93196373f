"""The fall suite's numbers behind docs/reproduction.md, "Over the fall suite", read from a
campaign folder's runs (metrics.json, run.json).

    python benchmarks/suite_breakdown.py out/fall_suite

Drops: where stiff lands standing and adaptive does not, and why; the adaptive drops
that do not land standing. Pushes: the first impact body, the time from a sole's
re-touch to the first hand or knee contact, pelvis contacts, and the 10 ms IMU peaks of
adaptive and stiff by first impact body. Not a test.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np


def runs(folder: Path, family: str) -> dict[str, dict[str, tuple[dict, dict]]]:
    out: dict[str, dict[str, tuple[dict, dict]]] = {}
    for f in sorted(folder.glob(f"runs/{family}-*/metrics.json")):
        run = json.loads((f.parent / "run.json").read_text())
        out.setdefault(run["fall_id"], {})[run["method"]] = (json.loads(f.read_text()),
                                                              run["params"])
    return out


def why(m: dict) -> str:
    if m["toppled"]:
        return "toppled"
    if (m["stop_arrivals_legs_torso"] or 0) > 0:
        return f"stop arrival ({m['max_stop_arrival_joint']}), torso {m['final_torso_tilt_rad']:.2f} rad"
    if not m["at_rest_at_end"]:
        return "not at rest at the end"
    return "trunk contact"


def drops(folder: Path) -> None:
    falls = runs(folder, "drops")
    stiff = [f for f, d in falls.items() if d["stiff"][0]["landed_standing"]]
    missed = [f for f in stiff if not falls[f]["adaptive"][0]["landed_standing"]]
    print(f"drops: stiff stands in {len(stiff)}, adaptive stands in "
          f"{len(stiff) - len(missed)} of those")
    for f in missed:
        m, p = falls[f]["adaptive"]
        print(f"  {f}: {why(m)}; {p}")
    down = [d["adaptive"] for d in falls.values() if not d["adaptive"][0]["landed_standing"]]
    large = sum(p["base_tilt"] > 0.1 or p["base_speed"] > 0.5 for _, p in down)
    print(f"adaptive does not land standing in {len(down)}: {large} with tilt > 0.1 rad or "
          f"speed > 0.5 m/s")
    for reason in sorted({why(m).split(" (")[0].split(",")[0] for m, _ in down}):
        print(f"  {reason}: {sum(why(m).startswith(reason) for m, _ in down)}")


def pushes(folder: Path) -> None:
    falls = [d for d in runs(folder, "pushes").values() if {"stiff", "adaptive"} <= set(d)]
    a = [d["adaptive"][0] for d in falls]
    s = [d["stiff"][0] for d in falls]
    sole = np.array([m["first_impact_body"].endswith("sole") for m in a])
    pa = np.array([m["peak_imu_accel_z_filtered_mps2"] for m in a])
    ps = np.array([m["peak_imu_accel_z_filtered_mps2"] for m in s])
    print(f"pushes: {len(a)}; 10 ms IMU peak median adaptive {np.median(pa):.0f}, stiff "
          f"{np.median(ps):.0f}")
    if not sole.any():  # the sole re-touch rule (docs/method.md) leaves none since d7666eb
        print("  first impact a sole in none")
    else:
        print(f"  first impact a sole in {sole.sum()}: adaptive {np.median(pa[sole]):.0f}, "
              f"stiff {np.median(ps[sole]):.0f}; elsewhere adaptive "
              f"{np.median(pa[~sole]):.0f}, stiff {np.median(ps[~sole]):.0f}")
        lead = [min(t for b, t in m["impact_times_s"].items() if "hand" in b or "knee" in b)
                - m["impact_time_s"] for m, first in zip(a, sole)
                if first and any("hand" in b or "knee" in b for b in m["impact_times_s"])]
        if lead:
            print(f"  sole re-touch to the first hand or knee contact, median "
                  f"{np.median(lead):.2f} s")

    def pelvis(ms):
        return sum("pelvis" in (m.get("guard_contact_times_s") or {}) for m in ms)

    print(f"  pelvis contact: adaptive {pelvis(a)}, stiff {pelvis(s)}")


if __name__ == "__main__":
    folder = Path(sys.argv[1])
    drops(folder)
    pushes(folder)
