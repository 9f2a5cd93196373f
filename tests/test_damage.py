"""Damage metrics: the gear torque on a hand-built drive with a known answer, and the drive
metrics of a simulated drop (docs/campaigns.md, "Damage metrics")."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import RevoluteJoint, SpatialInertia, UnitInertia
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

from conftest import drop_run
from fall_diagram.metrics import gear_torques

H = 0.001


def _one_drive(link_inertia: float, rotor_inertia: float, gear_ratio: float, torque: float):
    """A link on a revolute joint about the vertical (no gravity torque), driven through a
    gear: a constant motor torque, 20 plant steps. Returns actuation and velocity logs."""
    builder = DiagramBuilder()
    plant = builder.AddSystem(MultibodyPlant(H))
    body = plant.AddRigidBody("link", SpatialInertia(
        mass=1.0, p_PScm_E=np.zeros(3),
        G_SP_E=UnitInertia(link_inertia, link_inertia, link_inertia)))
    joint = plant.AddJoint(RevoluteJoint("j", plant.world_frame(), body.body_frame(),
                                         [0.0, 0.0, 1.0]))
    actuator = plant.AddJointActuator("m", joint)
    actuator.set_default_rotor_inertia(rotor_inertia)
    actuator.set_default_gear_ratio(gear_ratio)
    plant.Finalize()
    source = builder.AddSystem(ConstantVectorSource([torque]))
    builder.Connect(source.get_output_port(), plant.get_actuation_input_port())
    state = LogVectorOutput(plant.get_state_output_port(), builder, H)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(20 * H)
    log = state.FindLog(simulator.get_context())
    x = log.data().T
    return np.full((len(x), 1), torque), x[:, 1:2], actuator.default_reflected_inertia()


def test_gear_torque_is_the_link_side_torque_of_a_known_drive():
    # reflected inertia rho^2 I_rotor = 100^2 * 2e-5 = 0.2 kg m^2 against a 0.05 kg m^2 link:
    # the motor's 10 N m accelerates both, and only the link's share goes through the gear
    I_link, I_rotor, rho, tau = 0.05, 2.0e-5, 100.0, 10.0
    u, v, I_r = _one_drive(I_link, I_rotor, rho, tau)
    assert I_r == pytest.approx(0.2)
    gear = gear_torques(u, v, H, np.array([I_r]))
    qdd = tau / (I_link + I_r)
    assert np.diff(v[:, 0]) / H == pytest.approx(np.full(len(v) - 1, qdd), rel=1e-9)
    assert gear[:, 0] == pytest.approx(np.full(len(v) - 1, tau * I_link / (I_link + I_r)),
                                       rel=1e-9)
    # a drive without rotor: the whole motor torque goes through the gear
    u, v, I_r = _one_drive(I_link, 0.0, 1.0, tau)
    assert gear_torques(u, v, H, np.array([I_r]))[:, 0] == pytest.approx(tau, rel=1e-9)


def test_drop_gear_torque_exceeds_the_motor_limit_at_impact():
    """At touchdown the rotor's deceleration passes through the gear whatever the gains: in
    the 1 m drop the knee's gear carries several times the motor's limit, the same for the
    stiff and servo-off runs (no gain acts in the first plant steps)."""
    stiff, zero = drop_run("stiff"), drop_run("zero")
    for r in (stiff, zero):
        m = r.metrics
        assert m["peak_joint_accel_radps2"] > 1000.0
        knee = m["peak_gear_torque_Nm"]["R_KNEE_P"]
        limit = r.fall.robot.effort_limit[r.fall.robot.motors.index("R_KNEE_P")]
        assert knee > 3.0 * limit
    # and beyond the rated momentary peak of the gear sized for the knee (CSF-25, 284 N m)
    assert stiff.metrics["peak_gear_torque_momentary_ratio"] > 2.0
    assert (stiff.metrics["peak_gear_torque_Nm"]["R_KNEE_P"]
            == pytest.approx(zero.metrics["peak_gear_torque_Nm"]["R_KNEE_P"], rel=0.05))
