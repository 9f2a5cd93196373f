"""What a controller stage asks for and gets, and where the bodies are, at given times.

    python benchmarks/stage_probe.py SCENARIO.yaml --times 0.47,0.55,0.6 --stage preimpact
    python benchmarks/stage_probe.py SCENARIO.yaml --times 0.6,1.0 --stage stance \
        --set controller.adaptive.stance.foot_kp=100.0
    python benchmarks/stage_probe.py SCENARIO.yaml --times 1.0,1.5,2.0 --bodies

Runs the scenario once (recording off; `--method`, default adaptive; `--duration`; `--set KEY=VALUE` as
`fall-diagram sweep --set`, e.g. on a campaign run's `scenario.yaml`). With `--stage`, at
the stage's first QP tick at or after each time: every task's weights, error g, desired
acceleration and the acceleration the QP's solution gives it (J qdd + Jdot v), the
capture-point task's CoM, capture point, reference and ZMP command, and the qdd, bounds
and torque of `--joints`. With `--bodies`, from the run's log: the robot's CoM, its soles,
hands, head and torso in the world at each time; with `--gains MOTOR,...`, each motor's
K, B, position and velocity at each time. Used for the diagnoses in
docs/reproduction.md.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from pydrake.common.yaml import yaml_dump, yaml_load

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from fall_diagram import preimpact_qp, simulate  # noqa: E402
from fall_diagram.campaign.parameters import apply_parameters  # noqa: E402
from fall_diagram.campaign.spec import parse_set_values  # noqa: E402
from fall_diagram.scenario import load_scenario, scenario_names  # noqa: E402
from fall_diagram.systems import preimpact, stance  # noqa: E402
from fall_diagram.tasks import CapturePointTask  # noqa: E402

STAGES = {"preimpact": preimpact.PreImpactController, "stance": stance.StanceController}


def load(path: Path, set_items: list[str]):
    name = scenario_names(path)[0]
    raw = yaml_load(filename=str(path))
    body = raw[name]
    apply_parameters(body, parse_set_values(set_items))
    scenario = load_scenario(data=yaml_dump({name: body}))
    scenario.base_dir = str(path.resolve().parent)  # relative paths as from the file
    return scenario


def _fmt(a) -> str:
    return np.array2string(np.round(np.asarray(a, dtype=float).reshape(-1)[:3], 3),
                           separator=", ")


def probe_stage(stage: str, times: list[float], joints: list[str]) -> None:
    """Wraps the stage's tick and PreImpactQp.solve: prints the tasks at the first tick at
    or after each time."""
    cls = STAGES[stage]
    pending = sorted(times)
    now = {}
    tick, solve = cls.tick, preimpact_qp.PreImpactQp.solve

    def wrapped_tick(self, context, discrete_state, impact_times):
        now["t"], now["robot"] = context.get_time(), self.robot
        try:
            return tick(self, context, discrete_state, impact_times)
        finally:
            now.pop("t", None)

    def wrapped_solve(self, ctx, contact_points=(), tasks=None, *args, **kwargs):
        sol = solve(self, ctx, contact_points, tasks, *args, **kwargs)
        t = now.get("t")
        if t is None or not pending or t < pending[0] - 1e-9 or not tasks or not sol.success:
            return sol
        while pending and pending[0] <= t + 1e-9:
            pending.pop(0)
        robot = now["robot"]
        print(f"--- {stage} tick at t = {t:.3f} s ({sol.status}, "
              f"{len(contact_points)} contact points)")
        for name in joints:
            j = robot.motor(name)
            vi = robot.v_index[j]
            print(f"  {name}: qdd {sol.qdd[vi]:+.1f}, bounds [{sol.qdd_lower[vi]:+.1f}, "
                  f"{sol.qdd_upper[vi]:+.1f}], tau {sol.tau[robot.actuator_index[j]]:+.1f}")
        for task in tasks:
            if not task.active:
                continue
            term = task.evaluate(self.plant, ctx)
            desired = task.desired_acceleration(term)
            got = term.J @ sol.qdd + term.Jdot_v
            extra = ""
            if isinstance(task, CapturePointTask):
                c = task.last_com[:2]
                xi = c + term.g_dot / task.omega()
                extra = (f"  CoM {_fmt(c)} xi {_fmt(xi)} xi_ref {_fmt(task._xi_ref)} "
                         f"ZMP {_fmt(task.last_zmp)} clipped {task.last_clipped} support x "
                         f"[{task._support[:, 0].min():.3f}, {task._support[:, 0].max():.3f}]")
            print(f"  {task.name:28s} w {_fmt(task.row_weight_vector(term.dim))} "
                  f"g {_fmt(term.g)} desired {_fmt(desired)} got {_fmt(got)}{extra}")
        return sol

    cls.tick = wrapped_tick
    preimpact_qp.PreImpactQp.solve = wrapped_solve


def print_bodies(run, times: list[float]) -> None:
    robot = run.fall.robot
    plant = robot.plant
    ctx = plant.CreateDefaultContext()
    t, x = run.logs["t"], run.logs["state"]
    names = [b.name for b in robot.impact_bodies if b.name.endswith("sole")] + [
        "r_hand", "l_hand", "torso"]
    head = dict(robot.guard_bodies)["head"].body_frame()
    for time in times:
        i = min(int(np.searchsorted(t, time)), len(t) - 1)
        plant.SetPositionsAndVelocities(ctx, x[i])
        com = plant.CalcCenterOfMassPositionInWorld(ctx, [robot.model_instance])
        cells = [f"t={t[i]:.3f}", f"CoM {_fmt(com)}"]
        cells += [f"{n} {_fmt(robot.frame(n).CalcPoseInWorld(ctx).translation())}"
                  for n in names]
        cells.append(f"head {_fmt(head.CalcPoseInWorld(ctx).translation())}")
        print("  ".join(cells))


def print_gains(run, times: list[float], motors: list[str]) -> None:
    """Each motor's K, B, position and velocity at the plant step of each time (the log)."""
    robot = run.fall.robot
    plant = robot.plant
    t, x = run.logs["t"], run.logs["state"]
    nq = plant.num_positions()
    for time in times:
        i = min(int(np.searchsorted(t, time)), len(t) - 1)
        cells = [f"t={t[i]:.3f}"]
        for name in motors:
            j = robot.motors.index(name)
            joint = plant.GetJointByName(robot.model_name(name))
            cells.append(f"{name} K {run.logs['kp'][i, j]:.1f} B {run.logs['kd'][i, j]:.2f} "
                         f"q {x[i, joint.position_start()]:.3f} "
                         f"v {x[i, nq + joint.velocity_start()]:+.3f}")
        print("  ".join(cells))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("scenario", type=Path)
    p.add_argument("--times", required=True, help="comma-separated times (s)")
    p.add_argument("--method", default="adaptive")
    p.add_argument("--duration", type=float, help="simulated time (s; default the scenario's)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument("--stage", choices=sorted(STAGES))
    p.add_argument("--joints", default="", help="comma-separated motors to print (--stage)")
    p.add_argument("--bodies", action="store_true")
    p.add_argument("--gains", default="", help="comma-separated motors: K, B, q, v from the log")
    args = p.parse_args()
    times = [float(v) for v in args.times.split(",")]
    scenario = load(args.scenario, args.set)
    if args.stage:
        probe_stage(args.stage, times, [j for j in args.joints.split(",") if j])
    run = simulate.run(scenario, method=args.method, duration=args.duration, record=False)
    if args.bodies:
        print_bodies(run, times)
    if args.gains:
        print_gains(run, times, args.gains.split(","))
    m = run.metrics
    print(f"first impact {m.get('first_impact_body')} at {m.get('impact_time_s')} s; "
          f"toppled {m.get('toppled')}; final torso tilt {m.get('final_torso_tilt_rad')}; "
          f"head contact {m.get('head_contact')}")


if __name__ == "__main__":
    sys.exit(main())
