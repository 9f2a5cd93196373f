"""Contact parameters: every one is explicit and reaches the plant (docs/impact_physics.md).

A Drake default that quietly enters a result is a defect: the floor once set no Hunt-Crossley
dissipation, so the default from the plant's penetration allowance (about 50 s/m) made the
sole-floor pair's 1.84 s/m instead of the pads' value.
"""

from __future__ import annotations

import pytest
from pydrake.geometry import Role

from fall_diagram.diagram import MakeFallDiagram
from fall_diagram.scenario import ScenarioError, load_scenario

# the properties the point-contact models read (stiffness and Hunt-Crossley dissipation for
# "lagged"/"similar", relaxation time for "sap", friction for all)
MATERIAL = ("point_contact_stiffness", "hunt_crossley_dissipation", "relaxation_time",
            "coulomb_friction")

SCENARIO = """
contact:
  duration: 0.1
  environment:
    floor_stiffness: 2.0e+7
    floor_dissipation: 0.9
    floor_friction: 0.6
    floor_relaxation_time: 0.002
    boxes:
      - {name: step, center: [1.0, 0.0, 0.05], size: [0.4, 0.4, 0.1], friction: 0.5}
"""


def _material(fd):
    inspector = fd.scene_graph.model_inspector()
    out = {}
    for gid in inspector.GetAllGeometryIds(Role.kProximity):
        props = inspector.GetProximityProperties(gid)
        out[inspector.GetName(gid)] = {
            key: props.GetProperty("material", key) if props.HasProperty("material", key)
            else None for key in MATERIAL}
    return out


def _combined_dissipation(k1, d1, k2, d2):
    # Drake's rule for a pair (multibody/plant/contact_properties.cc): each geometry's
    # dissipation weighted by the other's stiffness
    return (k2 * d1 + k1 * d2) / (k1 + k2)


def test_every_collision_geometry_sets_every_contact_parameter():
    fd = MakeFallDiagram(load_scenario(data=SCENARIO), method="stiff")
    material = _material(fd)
    assert len(material) == 17 + 2  # the robot, the floor and the step
    missing = {name: [k for k, v in m.items() if v is None]
               for name, m in material.items() if None in m.values()}
    assert not missing, f"contact parameters left to Drake's defaults: {missing}"


def test_scenario_contact_parameters_reach_the_scene_graph():
    fd = MakeFallDiagram(load_scenario(data=SCENARIO), method="stiff")
    material = _material(fd)
    floor, step = material["floor"], material["env/step"]
    assert floor["point_contact_stiffness"] == 2.0e7
    assert floor["hunt_crossley_dissipation"] == 0.9
    assert floor["relaxation_time"] == 0.002
    assert floor["coulomb_friction"].dynamic_friction() == 0.6
    assert step["coulomb_friction"].static_friction() == 0.5
    assert step["hunt_crossley_dissipation"] == 0.9
    sole = material["hrp4::r_sole_toe_left"]
    # the model file's pads (models/hrp4): 3e5 N/m, 1.8 s/m
    assert sole["point_contact_stiffness"] == 3.0e5
    assert sole["hunt_crossley_dissipation"] == 1.8


def test_pad_overrides_replace_every_robot_geometry():
    s = load_scenario(data=SCENARIO)
    s.model.pad_stiffness = 1.5e5
    s.model.pad_dissipation = 0.7
    material = _material(MakeFallDiagram(s, method="stiff"))
    robot = {n: m for n, m in material.items() if n.startswith("hrp4::")}
    assert len(robot) == 17
    assert {m["point_contact_stiffness"] for m in robot.values()} == {1.5e5}
    assert {m["hunt_crossley_dissipation"] for m in robot.values()} == {0.7}


def test_default_pair_dissipation_is_the_pads():
    material = _material(MakeFallDiagram(load_scenario(data="d:\n  duration: 0.1\n"),
                                         method="stiff"))
    sole, floor = material["hrp4::r_sole_heel_right"], material["floor"]
    d = _combined_dissipation(sole["point_contact_stiffness"], sole["hunt_crossley_dissipation"],
                              floor["point_contact_stiffness"], floor["hunt_crossley_dissipation"])
    assert d == pytest.approx(sole["hunt_crossley_dissipation"], rel=1e-12)


@pytest.mark.parametrize("text, field", [
    ("s:\n  model: {pad_stiffness: 0.0}\n", "model.pad_stiffness"),
    ("s:\n  model: {pad_dissipation: -1.0}\n", "model.pad_dissipation"),
    ("s:\n  environment: {floor_dissipation: -0.1}\n", "environment.floor_dissipation"),
])
def test_bad_contact_parameters_name_the_field(text, field):
    with pytest.raises(ScenarioError, match=field.replace(".", r"\.")):
        load_scenario(data=text)


HYDRO = """
hydro:
  duration: {duration}
  initial: {{drop_height: {height}}}
  plant: {{contact_model: hydroelastic_with_fallback}}
  fall_detection: {{enabled: false}}
  recording: {{enabled: false}}
"""


def test_hydroelastic_pads_carry_the_standing_robot():
    """Standing on hydroelastic sole spheres: the contact results hold hydroelastic surfaces
    between the soles and the floor, and they carry the robot's weight."""
    from pydrake.systems.analysis import Simulator

    s = load_scenario(data=HYDRO.format(duration=0.5, height=0.0))
    fd = MakeFallDiagram(s, method="stiff")
    simulator = Simulator(fd.diagram)
    fd.set_initial_state(simulator.get_mutable_context())
    simulator.AdvanceTo(0.5)
    plant_context = fd.plant.GetMyContextFromRoot(simulator.get_context())
    results = fd.plant.get_contact_results_output_port().Eval(plant_context)
    assert results.num_hydroelastic_contacts() >= 2
    assert results.num_point_pair_contacts() == 0  # nothing but the soles touches
    forces = fd.monitor.normal_forces(results)
    weight = fd.plant.CalcTotalMass(plant_context) * 9.81
    assert forces[0] + forces[1] == pytest.approx(weight, rel=0.05)


def test_drop_under_hydroelastic_contact():
    """The 1 m drop under hydroelastic pads: the soles' impact starts the post-impact stage
    at the free-fall touchdown time, adaptive is softer than stiff over the first 10 ms,
    and both still stand 1 s after the touchdown."""
    from fall_diagram.simulate import run

    s = load_scenario(data=HYDRO.format(duration=1.5, height=1.0))
    runs = {m: run(s, m, record=False).metrics for m in ("stiff", "adaptive")}
    for m in runs.values():
        assert m["first_impact_body"] in ("r_sole", "l_sole")
        assert m["impact_time_s"] == pytest.approx(0.4515, abs=0.002)
        assert m["final_torso_tilt_rad"] < 0.3
    a, st = runs["adaptive"], runs["stiff"]
    assert a["peak_imu_accel_z_filtered_mps2"] < st["peak_imu_accel_z_filtered_mps2"]
    assert a["qp_failures"] == 0


def test_a_passive_drop_makes_no_energy():
    """The 1 m drop with every PD gain at 0 (a ragdoll: gravity, the compliant contact,
    joint damping, Drake's joint limits): its mechanical energy (kinetic + gravity + the
    pads' elastic point-contact energy) never rises by more than 1 % of the released
    energy above its running minimum. At the impact the point model's elastic term is not
    SAP's own regularised contact, which stores a little more or less in a step (3.3 J of
    675 J at 1 ms, docs/impact_physics.md "No energy from nowhere"); from 50 ms after it
    the bound is 1 J (0.3 J measured) while the body settles, and it ends nearly at rest
    with most of the energy dissipated."""
    import numpy as np

    from conftest import passive_drop_energies

    a = passive_drop_energies(0.001, 2.0)
    t, E = a[:, 0], a[:, 1] + a[:, 2] + a[:, 3]
    rise = E - np.minimum.accumulate(E)
    assert rise.max() < 0.01 * E[0], (rise.max(), t[rise.argmax()])
    late = t > 0.5
    rise_late = E[late] - np.minimum.accumulate(E[late])
    assert rise_late.max() < 1.0, (rise_late.max(), t[late][rise_late.argmax()])
    assert E[-1] < 0.3 * E[0] and a[-1, 1] < 1.0
