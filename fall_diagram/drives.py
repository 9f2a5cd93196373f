"""Drive models (docs/impact_physics.md, "The drives").

``rigid``: the model file's drives, each rotor's inertia reflected on its joint (Drake's
``JointActuator`` rotor inertia): the gear is infinitely stiff.

``series_elastic``: each motor's rotor is a body of its own behind the gear's torsional
stiffness. For every motor joint J (parent P, child C) the simulation plant gets, in a model
instance ``rotors``:
- a rotor body on its own revolute joint from J's frame on P, coaxial with J, carrying the
  motor's actuator and the reflected rotor inertia (the rotor's inertia seen through the
  gear, the same figure as the rigid model's);
- a ``LinearBushingRollPitchYaw`` between the rotor body and J's frame on C whose only
  stiffness and damping act about J's axis: the gear's torsional stiffness k and damping b.
J itself keeps no actuator input and no rotor inertia. The link angle q is J's, the motor
angle theta_m the rotor joint's, and the gear torque k (theta_m - q) + b (thetadot_m - qdot).
The PD acts on the motor-side angle (HRP-class drives read motor-side encoders).

The controllers and QPs keep the rigid model (a separate control plant): they see the link
state and assume theta_m = q.
"""

from __future__ import annotations

import dataclasses as dc

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.tree import (
    FixedOffsetFrame,
    JointActuatorIndex,
    LinearBushingRollPitchYaw,
    RevoluteJoint,
    SpatialInertia,
    UnitInertia,
)
from pydrake.systems.framework import BasicVector, LeafSystem

# Harmonic Drive CSF component sets, reduction ratio 100 (Harmonic Drive LLC, "Cup Type
# Component Sets & Housed Units, CSF & CSG Series" catalogue, rating table and torsional
# stiffness table): size -> (momentary peak torque N m, torsional stiffness K3 N m/rad,
# the slope above the second reference torque T2, where impacts load the gear). Figures as
# transcribed from memory of that catalogue, not checked against a copy in this project:
# check them before relying on the numbers (docs/impact_physics.md).
HARMONIC_DRIVE_CSF = {
    11: (25.0, 0.29e4),
    14: (54.0, 0.71e4),
    17: (108.0, 1.6e4),
    20: (147.0, 2.9e4),
    25: (284.0, 5.7e4),
    32: (647.0, 12.0e4),
}


def instance_indices(plant, instance) -> tuple[dict[int, int], dict[int, int]]:
    """Plant-level position and velocity index -> index in `instance`'s own state vectors.
    A model instance's coordinates need not be contiguous in the plant (rotors attached to
    the robot's links interleave with its joints)."""
    nq, nv = plant.num_positions(), plant.num_velocities()
    q = plant.GetPositionsFromArray(instance, np.arange(nq, dtype=float)).astype(int)
    v = plant.GetVelocitiesFromArray(instance, np.arange(nv, dtype=float)).astype(int)
    return ({int(g): i for i, g in enumerate(q)}, {int(g): i for i, g in enumerate(v)})


def drive_size(effort_limit: float) -> int:
    """The smallest CSF size whose momentary peak torque covers a joint's torque limit."""
    for size, (peak, _) in sorted(HARMONIC_DRIVE_CSF.items()):
        if peak >= effort_limit:
            return size
    return max(HARMONIC_DRIVE_CSF)


@dc.dataclass
class Drive:
    motor: str  # HRP-4 motor name
    stiffness: float  # k, N m/rad
    damping: float  # b, N m s/rad
    rotor_inertia: float  # reflected, kg m^2
    size: int | None  # CSF size the stiffness comes from (None: set by the scenario)


@dc.dataclass
class SeriesElasticDrives:
    """What `add_series_elastic_drives` added: the rotor model instance and, per robot
    actuator (in the robot instance's actuator order), the drive and the rotor joint's
    position / velocity index in the rotor instance's state."""

    instance: object
    drives: list[Drive]
    rotor_q: np.ndarray = dc.field(default_factory=lambda: np.zeros(0, dtype=int))
    rotor_v: np.ndarray = dc.field(default_factory=lambda: np.zeros(0, dtype=int))
    _joints: list = dc.field(default_factory=list)  # rotor joints
    _links: list = dc.field(default_factory=list)  # the motor joints they drive

    def resolve_indices(self, plant) -> None:
        """After Finalize: instance-level indices of the rotor joints."""
        q_of, v_of = instance_indices(plant, self.instance)
        self.rotor_q = np.array([q_of[j.position_start()] for j in self._joints])
        self.rotor_v = np.array([v_of[j.velocity_start()] for j in self._joints])

    @property
    def stiffness(self) -> np.ndarray:
        return np.array([d.stiffness for d in self.drives])

    @property
    def damping(self) -> np.ndarray:
        return np.array([d.damping for d in self.drives])


def add_series_elastic_drives(plant, instance, motor_of_joint: dict[str, str], config
                              ) -> SeriesElasticDrives:
    """Before Finalize: a rotor body, joint, actuator and gear spring per actuated joint of
    `instance` (see the module docstring). `motor_of_joint`: model joint name -> HRP-4 motor
    name; `config`: the scenario's `actuators`."""
    rotors = plant.AddModelInstance("rotors")
    out = SeriesElasticDrives(instance=rotors, drives=[])
    actuators = [plant.get_joint_actuator(JointActuatorIndex(a))
                 for a in range(plant.num_actuators())]
    actuators = [a for a in actuators if a.model_instance() == instance]
    for act in actuators:
        joint = act.joint()
        motor = motor_of_joint.get(joint.name(), joint.name())
        axis = np.asarray(joint.revolute_axis(), dtype=float)
        k_axis = int(np.argmax(np.abs(axis)))
        if not np.allclose(np.abs(axis), np.eye(3)[k_axis]):
            raise ValueError(f"joint '{joint.name()}': the series-elastic drive needs a joint "
                             f"axis along x, y or z of its frames, not {axis}")
        I_r = act.default_rotor_inertia() * act.default_gear_ratio() ** 2
        if I_r <= 0:
            raise ValueError(f"joint '{joint.name()}' has no rotor inertia: a series-elastic "
                             "drive needs the rotor's reflected inertia in the model")
        size = drive_size(act.effort_limit())
        k = float(config.gear_stiffness.get(motor, HARMONIC_DRIVE_CSF[size][1]))
        if motor in config.gear_stiffness:
            size = None
        b = 2.0 * config.damping_ratio * np.sqrt(k * I_r)
        act.set_default_rotor_inertia(0.0)
        # a light rotor body: the inertia that matters is the reflected one on its joint
        rotor = plant.AddRigidBody(f"{joint.name()}_rotor", rotors, SpatialInertia(
            mass=1e-3, p_PScm_E=np.zeros(3), G_SP_E=UnitInertia(1e-4, 1e-4, 1e-4)))
        rjoint = plant.AddJoint(RevoluteJoint(f"{joint.name()}_rotor", joint.frame_on_parent(),
                                              rotor.body_frame(), axis))
        ract = plant.AddJointActuator(f"{joint.name()}_motor", rjoint, act.effort_limit())
        ract.set_default_rotor_inertia(I_r)
        ract.set_default_gear_ratio(1.0)
        # the bushing's frames have their z axis along the joint's: a deflection is then the
        # bushing's yaw, which has no gimbal lock at any angle (a pitch would at 90 degrees)
        R_JF = (RotationMatrix.MakeYRotation(np.pi / 2) if k_axis == 0 else
                RotationMatrix.MakeXRotation(-np.pi / 2) if k_axis == 1 else RotationMatrix())
        A = plant.AddFrame(FixedOffsetFrame(f"{joint.name()}_gear_motor_side", rotor.body_frame(),
                                            RigidTransform(R_JF)))
        C = plant.AddFrame(FixedOffsetFrame(f"{joint.name()}_gear_link_side",
                                            joint.frame_on_child(), RigidTransform(R_JF)))
        plant.AddForceElement(LinearBushingRollPitchYaw(
            A, C, [0.0, 0.0, k], [0.0, 0.0, b], np.zeros(3), np.zeros(3)))
        out.drives.append(Drive(motor, k, b, I_r, size))
        out._joints.append(rjoint)
        out._links.append(joint)
    return out


class MotorSideState(LeafSystem):
    """The robot's state with each motor joint's position and velocity replaced by its
    rotor's: what the PD of a series-elastic drive sees (motor-side encoders)."""

    def __init__(self, nq: int, nv: int, q_index, v_index, drives: SeriesElasticDrives):
        super().__init__()
        self._nq = nq
        self._q, self._v = np.asarray(q_index), np.asarray(v_index)
        self._rq, self._rv = drives.rotor_q, drives.rotor_v
        self._state = self.DeclareVectorInputPort("state", nq + nv)
        n_rot = len(drives.rotor_q) + len(drives.rotor_v)
        self._rotor = self.DeclareVectorInputPort("rotor_state", n_rot)
        self.DeclareVectorOutputPort("motor_side_state", BasicVector(nq + nv), self._calc)

    def _calc(self, context, output) -> None:
        x = self._state.Eval(context).copy()
        r = self._rotor.Eval(context)
        nq_r = len(self._rq)
        x[self._q] = r[self._rq]
        x[self._nq + self._v] = r[nq_r + self._rv]
        output.SetFromVector(x)


def highest_mode_frequency(plant, context, drives: SeriesElasticDrives,
                           kp: np.ndarray | None = None) -> tuple[float, str]:
    """The highest natural frequency (rad/s) of the gear springs (and, when given, of the PD
    stiffness on the rotors) against the full mass matrix at `context`, and the motor whose
    rotor moves most in that mode: what the explicit plant step must resolve."""
    M = plant.CalcMassMatrix(context)
    nv = plant.num_velocities()
    K = np.zeros((nv, nv))
    rot = [j.velocity_start() for j in drives._joints]
    for i, d in enumerate(drives.drives):
        pair = [rot[i], drives._links[i].velocity_start()]
        K[np.ix_(pair, pair)] += d.stiffness * np.array([[1.0, -1.0], [-1.0, 1.0]])
        if kp is not None:
            K[rot[i], rot[i]] += kp[i]
    # K v = w^2 M v through the Cholesky factor of M
    Li = np.linalg.inv(np.linalg.cholesky(M))
    w2, vecs = np.linalg.eigh(Li @ K @ Li.T)
    mode = Li.T @ vecs[:, -1]
    motor = drives.drives[int(np.argmax(np.abs(mode[rot])))].motor
    return float(np.sqrt(max(w2[-1], 0.0))), motor
