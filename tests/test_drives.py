"""Series-elastic drives (fall_diagram.drives): the gear spring on a one-joint drive with known
answers, and the 1 m drop under both drive models."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import RevoluteJoint, SpatialInertia, UnitInertia
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

from fall_diagram.config import ActuatorsConfig
from fall_diagram.drives import add_series_elastic_drives
from fall_diagram.scenario import ScenarioError, load_scenario

H = 1e-4
K, I_ROTOR = 2.0e3, 0.05


def _one_drive(link_mass, com, I_link, gravity, torque, damping_ratio, q0, theta0, t_end,
               joint_damping=0.0):
    """One link on a revolute joint about y, driven through a series-elastic gear (k = 2e3
    N m/rad, reflected rotor inertia 0.05 kg m^2) by a constant motor torque. Returns the
    times, link angle and rotor angle."""
    builder = DiagramBuilder()
    plant = builder.AddSystem(MultibodyPlant(H))
    inst = plant.AddModelInstance("arm")
    link = plant.AddRigidBody("link", inst, SpatialInertia(
        mass=link_mass, p_PScm_E=com, G_SP_E=UnitInertia(I_link, I_link, I_link)
        .ShiftFromCenterOfMass(-np.asarray(com))))
    joint = plant.AddJoint(RevoluteJoint("J", plant.world_frame(), link.body_frame(),
                                         [0.0, 1.0, 0.0], joint_damping))
    act = plant.AddJointActuator("J", joint, 100.0)
    act.set_default_rotor_inertia(I_ROTOR)
    plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, -gravity])
    config = ActuatorsConfig(model="series_elastic", gear_stiffness={"J": K},
                             damping_ratio=damping_ratio)
    sea = add_series_elastic_drives(plant, inst, {}, config)
    plant.Finalize()
    sea.resolve_indices(plant)
    source = builder.AddSystem(ConstantVectorSource([torque]))
    builder.Connect(source.get_output_port(), plant.get_actuation_input_port(sea.instance))
    zero = builder.AddSystem(ConstantVectorSource([0.0]))
    builder.Connect(zero.get_output_port(), plant.get_actuation_input_port(inst))
    log = LogVectorOutput(plant.get_state_output_port(), builder, H)
    diagram = builder.Build()
    sim = Simulator(diagram)
    ctx = plant.GetMyMutableContextFromRoot(sim.get_mutable_context())
    joint.set_angle(ctx, q0)
    sea._joints[0].set_angle(ctx, theta0)
    sim.AdvanceTo(t_end)
    data = log.FindLog(sim.get_context())
    x = data.data()
    q = x[joint.position_start()]
    th = x[sea._joints[0].position_start()]
    return data.sample_times(), q, th, sea


def test_static_deflection_balances_gravity():
    """A 2 kg link, its centre of mass 0.2 m out, held by a 3 N m motor torque against
    gravity: at rest the gear's deflection carries the gravity torque, k (theta_m - q) =
    m g l sin(q) = motor torque, within 1 %."""
    m, l, g, tau = 2.0, 0.2, 9.81, 3.0
    # the link's bearing damps the swing; the gear damps the rotor against the link
    t, q, th, sea = _one_drive(m, [0.0, 0.0, -l], 0.01, g, tau, 0.7, 0.0, 0.0, 6.0,
                               joint_damping=0.5)
    q_end, th_end = q[-1], th[-1]
    assert np.abs(np.diff(q[-1000:])).max() < 1e-7  # at rest
    spring = K * (th_end - q_end)
    gravity = m * g * l * np.sin(q_end)
    assert spring == pytest.approx(gravity, rel=0.01)
    assert spring == pytest.approx(tau, rel=0.01)
    assert th_end - q_end == pytest.approx(tau / K, rel=0.01)


def test_free_vibration_rings_at_the_gear_frequency():
    """No gravity, no damping, no torque: a 0.01 rad initial deflection rings at
    sqrt(k (1 / I_r + 1 / I_link)), the rotor and the link swinging against each other."""
    I_link = 0.02
    t, q, th, _ = _one_drive(1.0, [0.0, 0.0, 0.0], I_link, 0.0, 0.0, 0.0, 0.0, 0.01, 0.5)
    d = th - q
    crossings = t[1:][np.diff(np.sign(d)) != 0]
    period = 2.0 * np.mean(np.diff(crossings))
    omega = np.sqrt(K * (1.0 / I_ROTOR + 1.0 / I_link))
    assert len(crossings) > 20
    assert 2.0 * np.pi / period == pytest.approx(omega, rel=0.05)
    # and the momentum the spring exchanges is conserved: I_r thetadot + I_l qdot = 0
    assert np.abs(I_ROTOR * np.diff(th) + I_link * np.diff(q)).max() / H < 1e-6


def _sea_drop(duration: float, h: float = 1.0e-4):
    s = load_scenario(data=f"""
sea:
  duration: {duration}
  initial:
    drop_height: 1.0
    joint_positions: {{R_HIP_P: -0.15, R_KNEE_P: 0.30, R_ANKLE_P: -0.15,
                       L_HIP_P: -0.15, L_KNEE_P: 0.30, L_ANKLE_P: -0.15}}
  plant: {{time_step: {h}}}
  actuators: {{model: series_elastic}}
  fall_detection: {{enabled: false}}
  recording: {{enabled: false}}
""")
    return s


def test_series_elastic_step_too_coarse_names_the_field():
    with pytest.raises(ScenarioError, match=r"plant\.time_step.*highest mode"):
        from fall_diagram.diagram import MakeFallDiagram
        MakeFallDiagram(_sea_drop(0.1, h=0.001), method="stiff")


def test_drop_under_series_elastic_drives():
    """The 1 m drop with the rotors behind their gears (0.1 ms step): the soles' impact at
    the free-fall time, adaptive softer than stiff over the first 10 ms with no QP failure,
    both standing 0.5 s after the touchdown, and the knee's gear spring carries at least
    its motor's limit at the touchdown in the stiff run (and almost nothing in free fall)."""
    from fall_diagram.metrics import spring_torques
    from fall_diagram.simulate import run

    s = _sea_drop(0.95)
    runs = {m: run(s, m, record=False) for m in ("stiff", "adaptive")}
    for r in runs.values():
        m = r.metrics
        assert m["impact_time_s"] == pytest.approx(0.4515, abs=0.002)
        assert m["final_torso_tilt_rad"] < 0.3
        assert "rotor_state" in r.logs
    a, st = runs["adaptive"].metrics, runs["stiff"].metrics
    assert a["peak_imu_accel_z_filtered_mps2"] < st["peak_imu_accel_z_filtered_mps2"]
    assert a["qp_failures"] == 0
    r = runs["stiff"]
    robot = r.fall.robot
    knee = robot.motors.index("R_KNEE_P")
    gear = spring_torques(r.fall, r.logs)[:, knee]
    assert np.abs(gear).max() > robot.effort_limit[knee]
    # before the touchdown the knee's gear carries almost nothing (free fall)
    t = r.logs["t"]
    assert np.abs(gear[t < 0.44]).max() < 0.05 * robot.effort_limit[knee]
