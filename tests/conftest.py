"""Shared fixtures: scenario text, and one simulated drop per baseline method (module cache)."""

from __future__ import annotations

import functools
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SCENARIOS = REPO / "scenarios"

# A short drop with the paper's posture, without recording (tests that need the recording
# ask for it).
DROP_YAML = """
drop:
  duration: {duration}
  initial:
    drop_height: 1.0
    joint_positions: {{R_HIP_P: -0.15, R_KNEE_P: 0.30, R_ANKLE_P: -0.15,
                       L_HIP_P: -0.15, L_KNEE_P: 0.30, L_ANKLE_P: -0.15,
                       R_SHOULDER_R: -0.15, L_SHOULDER_R: 0.15,
                       R_ELBOW_P: -0.30, L_ELBOW_P: -0.30}}
  recording: {{enabled: false}}
  fall_detection: {{enabled: false}}
"""


def drop_scenario(duration: float = 1.2, extra: str = ""):
    from fall_diagram.scenario import load_scenario

    return load_scenario(data=DROP_YAML.format(duration=duration) + extra)


def passive_drop_energies(time_step: float, duration: float):
    """The drop with every joint's PD gains at 0 (method stiff): a ragdoll whose only
    forces are gravity, the compliant point contact of the floor and the pads, the model's
    joint damping and Drake's joint limits. Rows (t, KE, PE, the pads' elastic energy) at
    every plant step; the elastic term is the point model's 1/2 k d^2 per point pair (k
    the series combination of the two geometries' point stiffnesses, d the penetration).
    Used by tests/test_contact.py and benchmarks/passive_energy.py."""
    import numpy as np
    from pydrake.systems.analysis import Simulator

    from fall_diagram.diagram import MakeFallDiagram

    s = drop_scenario(duration)
    s.plant.time_step = time_step
    s.recording.enabled = False
    motors = MakeFallDiagram(s, method="stiff").robot.motors
    s.controller.stiff.kp = {m: 0.0 for m in motors}
    s.controller.stiff.kd = {m: 0.0 for m in motors}
    fall = MakeFallDiagram(s, method="stiff")
    plant, inspector = fall.plant, fall.scene_graph.model_inspector()
    simulator = Simulator(fall.diagram)
    context = simulator.get_mutable_context()
    fall.set_initial_state(context)
    pc = plant.GetMyContextFromRoot(context)

    def k_of(gid) -> float:
        return inspector.GetProximityProperties(gid).GetProperty(
            "material", "point_contact_stiffness")

    rows = []
    for t in np.arange(1, int(round(duration / time_step)) + 1) * time_step:
        simulator.AdvanceTo(float(t))
        results = plant.get_contact_results_output_port().Eval(pc)
        elastic = 0.0
        for i in range(results.num_point_pair_contacts()):
            pair = results.point_pair_contact_info(i).point_pair()
            k1, k2 = k_of(pair.id_A), k_of(pair.id_B)
            elastic += 0.5 * k1 * k2 / (k1 + k2) * pair.depth ** 2
        rows.append((t, plant.CalcKineticEnergy(pc), plant.CalcPotentialEnergy(pc), elastic))
    return np.array(rows)


# The paper's post-impact QP alone (section V): the adaptive method without the stance
# controller that takes over once a feet-first landing is absorbed.
PAPER_QP = ("  controller: {adaptive: {stance: {enabled: false}, torque_guard: null,\n"
            "                recovery: {enabled: false}, select_unchained_at_landing: false,\n"
            "                head_clearance_weight: 0.0, stiff_motors: [],\n"
            "                limit_damper_weight: 0.0, airborne_qp: false,\n"
            "                qp: {hold_torque_rows: false, engagement_floor: null,\n"
            "                     gain_rate_weight: 0.0}}}\n")


@functools.lru_cache(maxsize=None)
def drop_run(method: str, duration: float = 1.2, extra: str = ""):
    """One simulated drop per (method, duration, extra scenario text), shared by the tests
    of a session."""
    from fall_diagram.simulate import run

    return run(drop_scenario(duration, extra), method, record=False)


@pytest.fixture
def repo() -> Path:
    return REPO


def joint_moved(runs, joint: str, until: float) -> list:
    """Per run, how far `joint` moved from the run's fall detection to time `until`."""
    import numpy as np

    moved = []
    for r in runs:
        i = r.fall.robot.plant.GetJointByName(joint).position_start()
        t, x = r.logs["t"], r.logs["state"]
        k0 = int(np.searchsorted(t, r.metrics["detection_time_s"]))
        k1 = int(np.searchsorted(t, until))
        moved.append(x[k1, i] - x[k0, i])
    return moved
