"""The pre-impact QP's planned accelerations against the realised ones, tick by tick.

    python benchmarks/preimpact_plan.py scenarios/push_forward.yaml --set push_force=200 \
        --from 0.40 --to 0.54 [--set controller.reshaping.sole_corner_contact_height=0.0]

Runs the scenario (method adaptive, recording off; `--set KEY=VALUE` as `fall-diagram
sweep --set`) and, at every pre-impact QP tick in [--from, --to] (every --every-th one),
prints the number of sole contact points the QP held, its planned floating-base
accelerations (angular wx, wy, wz and linear vx, vy, vz, world frame, Drake's v) and one
joint's (--joint), each against the realised acceleration (the logged velocities
differenced over the control period after the tick), and the contact point with the
largest planned vertical force. Used for "Where the pushes' stop arrivals come from" in
docs/reproduction.md.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from stage_probe import load  # noqa: E402

from fall_diagram import preimpact_qp  # noqa: E402
from fall_diagram.simulate import run  # noqa: E402
from fall_diagram.systems.preimpact import PreImpactController  # noqa: E402

BASE = ("wx", "wy", "wz", "vx", "vy", "vz")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("scenario", type=Path)
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument("--from", dest="t0", type=float, required=True)
    p.add_argument("--to", dest="t1", type=float, required=True)
    p.add_argument("--every", type=int, default=4, help="print every n-th tick")
    p.add_argument("--joint", default="CHEST_P")
    args = p.parse_args()
    now, plans = {}, []
    tick, solve = PreImpactController.tick, preimpact_qp.PreImpactQp.solve

    def wrapped_tick(self, context, discrete_state, impact_times):
        now["t"] = context.get_time()
        try:
            return tick(self, context, discrete_state, impact_times)
        finally:
            now.pop("t", None)

    def wrapped_solve(self, ctx, contact_points=(), tasks=None, *a, **k):
        sol = solve(self, ctx, contact_points, tasks, *a, **k)
        t = now.get("t", -1.0)
        if sol.success and args.t0 - 1e-9 <= t <= args.t1 + 1e-9:
            f = np.asarray(sol.contact_forces_W).reshape(-1, 3)
            top = (f"{contact_points[int(np.argmax(f[:, 2]))].body_name} "
                   f"{np.round(contact_points[int(np.argmax(f[:, 2]))].p_BC, 2).tolist()} "
                   f"{f[:, 2].max():.0f} N") if len(f) else "-"
            plans.append((t, len(contact_points), sol.qdd.copy(), top))
        return sol

    PreImpactController.tick = wrapped_tick
    preimpact_qp.PreImpactQp.solve = wrapped_solve
    scenario = load(args.scenario, args.set)
    r = run(scenario, "adaptive", duration=args.t1 + 0.05, record=False)
    robot = r.fall.robot
    t, x = r.logs["t"], r.logs["state"]
    v = x[:, robot.plant.num_positions():]
    vj = robot.v_index[robot.motor(args.joint)]
    period = scenario.controller.control_period
    print(f"planned / realised accelerations (rad/s², m/s²), {args.joint} last")
    for tk, n_points, qdd, top in plans[::args.every]:
        i = np.searchsorted(t, tk + 1e-9)
        j = np.searchsorted(t, tk + period + 1e-9)
        real = (v[j] - v[i]) / (t[j] - t[i])
        cells = " ".join(f"{n} {qdd[k]:+.1f}/{real[k]:+.1f}" for k, n in enumerate(BASE))
        print(f"t={tk:.3f} points={n_points} {cells} {args.joint} {qdd[vj]:+.1f}/"
              f"{real[vj]:+.1f}; largest planned normal force: {top}")


if __name__ == "__main__":
    main()
