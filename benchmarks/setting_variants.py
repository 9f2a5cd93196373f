"""The 1 m drop and the forward push with settings a user may change in the scenario file
but the fall suite never does: the control period, the plant step, the contact model and
Drake's discrete contact approximation (docs/reproduction.md, "Falls outside the suite").

    python benchmarks/setting_variants.py [--workers 2] [--methods stiff,adaptive]

Each cell changes one field of the scenario as loaded, then checks the scenario again as
the loader does (`validate_scenario`), so that a value the loader would refuse is
refused here too. Per cell and method: whether the run finished, QP failures of any of
the controller's QPs, landed standing (drop) or the first body to touch (push), leg or
torso stop arrivals, head contact, the 10 ms IMU peak along z. One fall per cell: an
example of each setting, not evidence over falls. Not a test.
"""

from __future__ import annotations

import argparse
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

ROOT = Path(__file__).resolve().parents[1]

from impact_sensitivity import set_field  # noqa: E402 - this folder's script

SCENARIOS = ("drop_1m", "push_forward")

# (cell, {dotted scenario field: value}); the first cell is the scenario file as it is
CELLS = (
    ("scenario as it is (5 ms control, 1 ms plant, point, lagged)", {}),
    ("control period 2 ms", {"controller.control_period": 0.002}),
    ("control period 10 ms", {"controller.control_period": 0.01}),
    ("plant step 2.5 ms", {"plant.time_step": 0.0025}),
    ("hydroelastic_with_fallback", {"plant.contact_model": "hydroelastic_with_fallback"}),
    ("discrete approximation similar", {"plant.discrete_contact_approximation": "similar"}),
    ("discrete approximation sap", {"plant.discrete_contact_approximation": "sap"}),
)


def _one(job):
    scenario, cell, changes, method = job
    from fall_diagram.scenario import load_scenario, validate_scenario
    from fall_diagram.simulate import run

    path = ROOT / "scenarios" / f"{scenario}.yaml"
    s = load_scenario(path)
    for k, v in changes.items():
        set_field(s, k, v)
    try:
        validate_scenario(s, f"{path} with {changes}")
        m = run(s, method, record=False).metrics
    except Exception as e:  # a refused setting or a diverging run is the cell's result
        return scenario, cell, method, {"failed": " ".join(str(e).split())[:160]}
    failures = sum(int(m.get(k) or 0) for k in (
        "qp_failures", "preimpact_qp_failures", "stance_qp_failures", "flight_qp_failures"))
    return scenario, cell, method, {
        "failures": failures,
        "outcome": ("standing" if m.get("landed_standing") else "not standing")
        if m.get("feet_first") else f"first {m.get('first_contact_body')}",
        "stops": m.get("stop_arrivals_legs_torso"),
        "head": bool(m.get("head_contact")),
        "peak10": m.get("peak_imu_accel_z_filtered_mps2"),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--methods", default="stiff,adaptive")
    args = ap.parse_args()
    methods = args.methods.split(",")
    jobs = [(sc, c, ch, m) for sc in SCENARIOS for c, ch in CELLS for m in methods]
    with ProcessPoolExecutor(args.workers) as pool:
        results = list(pool.map(_one, jobs))
    print("| scenario | setting | method | QP failures | outcome | leg/torso stop arrivals "
          "| head contact | 10 ms IMU peak z (m/s²) |")
    print("|---|---|---|---|---|---|---|---|")
    for scenario, cell, method, r in results:
        if "failed" in r:
            print(f"| {scenario} | {cell} | {method} | run failed: {r['failed']} | | | | |")
            continue
        print(f"| {scenario} | {cell} | {method} | {r['failures']} | {r['outcome']} | "
              f"{r['stops']} | {'yes' if r['head'] else 'no'} | {r['peak10']:.0f} |")


if __name__ == "__main__":
    main()
