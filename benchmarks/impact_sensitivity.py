"""How the 1 m drop's impact depends on modelling choices nobody measured on the robot:
pad stiffness and dissipation, floor dissipation, plant step, contact model
(docs/impact_physics.md).

    python benchmarks/impact_sensitivity.py [--workers 2] [--duration 5.0]
    python benchmarks/impact_sensitivity.py --restitution

The first form runs scenarios/drop_1m.yaml for stiff, zero and adaptive in each cell and
prints, per cell and method: the per-sample and 10 ms IMU peaks, the peak sole force, the
knee's peak gear torque over its motor limit, the smallest knee margin, whether the robot
landed standing, and whether the methods keep the base cell's order of 10 ms peaks. The
second prints the restitution of one pad landing on the floor (a 5 kg body on one pad
sphere, the real MultibodyPlant and contact parameters) against the Hunt-Crossley
dissipation and the landing speed. Not a test.
"""

from __future__ import annotations

import argparse
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

ROOT = Path(__file__).resolve().parents[1]
METHODS = ("stiff", "zero", "adaptive")

# (cell, {dotted scenario field: value}); the base cell is the scenario file's defaults
CELLS = (
    ("base (pads 3e5 N/m, 1.8 s/m; floor 1e7 N/m, 1.8 s/m; 1 ms)", {}),
    ("pad dissipation 0.4 s/m", {"model.pad_dissipation": 0.4, "environment.floor_dissipation": 0.4}),
    ("pad dissipation 0.9 s/m", {"model.pad_dissipation": 0.9, "environment.floor_dissipation": 0.9}),
    ("pad dissipation 3.6 s/m", {"model.pad_dissipation": 3.6, "environment.floor_dissipation": 3.6}),
    ("pad stiffness 1.5e5 N/m", {"model.pad_stiffness": 1.5e5}),
    ("pad stiffness 6e5 N/m", {"model.pad_stiffness": 6.0e5}),
    ("floor dissipation 50 s/m (about Drake's default)", {"environment.floor_dissipation": 50.0}),
    ("plant step 0.5 ms", {"plant.time_step": 0.0005}),
    ("plant step 0.25 ms", {"plant.time_step": 0.00025}),
    ("hydroelastic pads (soles, knees, hands: 6e8 Pa)",
     {"plant.contact_model": "hydroelastic_with_fallback"}),
    ("plant step 0.1 ms", {"plant.time_step": 0.0001}),
    ("series-elastic drives (CSF K3 gear stiffness), 0.1 ms",
     {"actuators.model": "series_elastic", "plant.time_step": 0.0001}),
)


def set_field(scenario, key: str, value) -> None:
    """Sets a dotted field ("plant.time_step") of a loaded Scenario (also used by
    setting_variants.py)."""
    obj = scenario
    *path, last = key.split(".")
    for part in path:
        obj = getattr(obj, part)
    setattr(obj, last, value)


def _one(job):
    cell, changes, method, duration = job
    from fall_diagram.scenario import load_scenario
    from fall_diagram.simulate import run

    s = load_scenario(ROOT / "scenarios" / "drop_1m.yaml")
    s.duration = duration
    s.recording.enabled = False
    for k, v in changes.items():
        set_field(s, k, v)
    try:
        m = run(s, method, record=False).metrics
    except Exception as e:  # a run that diverges is a result of its cell
        return cell, method, {"failed": " ".join(str(e).split())[:120]}
    robot_knee = m["peak_gear_torque_Nm"]["R_KNEE_P"]
    margins = m["joint_limit_margin_rad"]
    return cell, method, {
        "peak": m["peak_imu_accel_z_mps2"],
        "peak10": m["peak_imu_accel_z_filtered_mps2"],
        "after10": m["peak_imu_accel_z_filtered_after_10ms_mps2"],
        "sole": max(m["peak_contact_force_N"]["r_sole"], m["peak_contact_force_N"]["l_sole"]),
        "knee_gear": robot_knee,
        "knee_margin": min(margins["R_KNEE_P"], margins["L_KNEE_P"]),
        "standing": m["landed_standing"],
    }


def restitution(dissipation: float, speed: float, time_step: float) -> float:
    """Rebound / landing speed of a 5 kg body on one pad sphere (models/hrp4's pad
    stiffness) landing on the floor box (1e7 N/m), both with this Hunt-Crossley
    dissipation, in a MultibodyPlant with the project's contact approximation."""
    from pydrake.geometry import AddContactMaterial, Box, ProximityProperties, SceneGraph, Sphere
    from pydrake.math import RigidTransform
    from pydrake.multibody.math import SpatialVelocity
    from pydrake.multibody.plant import (
        CoulombFriction,
        DiscreteContactApproximation,
        MultibodyPlant,
    )
    from pydrake.multibody.tree import SpatialInertia
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder

    from fall_diagram.hrp4_model import PAD_STIFFNESS, SOLE_SPHERE_RADIUS

    builder = DiagramBuilder()
    plant = builder.AddSystem(MultibodyPlant(time_step))
    plant.set_discrete_contact_approximation(DiscreteContactApproximation.kLagged)
    sg = builder.AddSystem(SceneGraph())
    plant.RegisterAsSourceForSceneGraph(sg)
    builder.Connect(plant.get_geometry_pose_output_port(), sg.get_source_pose_port(
        plant.get_source_id()))
    builder.Connect(sg.get_query_output_port(), plant.get_geometry_query_input_port())

    def props(k):
        p = ProximityProperties()
        AddContactMaterial(dissipation=dissipation, point_stiffness=k,
                           friction=CoulombFriction(0.8, 0.8), properties=p)
        return p

    body = plant.AddRigidBody("b", SpatialInertia.SolidSphereWithMass(5.0, 0.05))
    plant.RegisterCollisionGeometry(body, RigidTransform(), Sphere(SOLE_SPHERE_RADIUS), "pad",
                                    props(PAD_STIFFNESS))
    plant.RegisterCollisionGeometry(plant.world_body(), RigidTransform([0, 0, -0.5]),
                                    Box(2, 2, 1), "floor", props(1.0e7))
    plant.mutable_gravity_field().set_gravity_vector([0, 0, 0])  # the pad's own rebound
    plant.Finalize()
    diagram = builder.Build()
    sim = Simulator(diagram)
    ctx = plant.GetMyMutableContextFromRoot(sim.get_mutable_context())
    plant.SetFreeBodyPose(ctx, body, RigidTransform([0, 0, SOLE_SPHERE_RADIUS + 1e-4]))
    plant.SetFreeBodySpatialVelocity(ctx, body, SpatialVelocity(np.zeros(3), [0, 0, -speed]))
    sim.AdvanceTo(0.1)
    return float(plant.EvalBodySpatialVelocityInWorld(ctx, body).translational()[2]) / speed


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--duration", type=float, default=5.0)
    ap.add_argument("--restitution", action="store_true")
    args = ap.parse_args(argv)

    if args.restitution:
        speeds = (1.0, 2.0, 4.43)
        print("| Hunt-Crossley d (s/m) | plant step | " + " | ".join(
            f"e at {v:g} m/s" for v in speeds) + " |")
        print("|---|---|" + "---|" * len(speeds))
        for d in (0.4, 0.9, 1.8, 3.6):
            for h in (1e-3, 1e-4):
                print(f"| {d:g} | {h * 1e3:g} ms | " + " | ".join(
                    f"{restitution(d, v, h):.2f}" for v in speeds) + " |")
        return 0

    jobs = [(c, ch, m, args.duration) for c, ch in CELLS for m in METHODS]
    with ProcessPoolExecutor(args.workers) as pool:
        out = list(pool.map(_one, jobs))
    res = {(c, m): r for c, m, r in out}
    base = CELLS[0][0]

    def order(cell):
        if any("failed" in res[(cell, m)] for m in METHODS):
            return None
        return tuple(sorted(METHODS, key=lambda m: res[(cell, m)]["peak10"]))

    print("| cell | method | IMU peak (m/s²) | 10 ms peak | after 10 ms | peak sole force (kN) "
          "| knee gear τ (N m) | min knee margin (rad) | landed standing | 10 ms order as base |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for cell, _ in CELLS:
        for m in METHODS:
            r = res[(cell, m)]
            if "failed" in r:
                print(f"| {cell} | {m} | failed: {r['failed']} | | | | | | | |")
                continue
            print(f"| {cell} | {m} | {r['peak']:.0f} | {r['peak10']:.0f} | "
                  f"{r['after10']:.0f} | {r['sole'] / 1e3:.1f} | {r['knee_gear']:.0f} | "
                  f"{r['knee_margin']:.3f} | {'yes' if r['standing'] else 'no'} | "
                  + ("" if m != METHODS[0] else
                     ("–" if order(cell) is None else "yes" if order(cell) == order(base)
                      else "no: " + " < ".join(order(cell)))) + " |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
