"""Detection latency, landing accuracy and impact spread of every fall scenario.

    python benchmarks/fall_scenarios.py [--method adaptive] [files ...]

Runs each scenario (default: every scenarios/*.yaml with pushes) and prints the markdown
table of docs/reproduction.md's pre-impact section. Not a test.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from fall_diagram.scenario import load_scenario, scenario_names  # noqa: E402
from fall_diagram.simulate import run  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def fmt(v, spec="{:.3f}"):
    return "–" if v is None else spec.format(v)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--method", default="adaptive")
    p.add_argument("files", nargs="*")
    args = p.parse_args()
    files = [Path(f) for f in args.files] or sorted((ROOT / "scenarios").glob("*.yaml"))
    print("| scenario | detection latency (s) | first impacts | plan (surface, admissible) | "
          "front | hand contact to BIP (m) r / l | torso error at impact (rad) | "
          "impact spread (s) | pre-impact QP ticks / failures / relaxed | gain QP failures |"
          " saturated fraction |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for f in files:
        for name in scenario_names(f):
            s = load_scenario(f, name)
            if not s.pushes:
                continue
            m = run(s, args.method, record=False).metrics
            push = min(p.start for p in s.pushes)
            lat = m["detection_time_s"] - push if m.get("fall_detected") else None
            times = sorted(m["impact_times_s"].items(), key=lambda kv: kv[1])[:3]
            first = ", ".join(f"{b} {t:.3f}" for b, t in times)
            plan = m.get("landing_plan") or {}
            hands = plan.get("hands") or {}
            surf = ", ".join(sorted({f"{v['surface']} ({'yes' if v['admissible'] else 'no'})"
                                     for v in hands.values()}))
            d = m.get("first_hand_contact_to_bip_m") or {}
            dd = f"{fmt(d.get('r_hand'))} / {fmt(d.get('l_hand'))}"
            print(f"| {name} | {fmt(lat)} | {first} | {surf} | {plan.get('front')} | {dd} | "
                  f"{fmt(m.get('torso_orientation_error_at_impact_rad'))} | "
                  f"{fmt(m.get('impact_spread_s'))} | {m.get('preimpact_qp_ticks')} / "
                  f"{m.get('preimpact_qp_failures')} / {m.get('preimpact_qp_limits_relaxed')} | "
                  f"{m.get('qp_failures', '–')} | {m['torque_saturated_fraction']:.3f} |",
                  flush=True)


if __name__ == "__main__":
    main()
