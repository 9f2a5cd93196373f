"""The robot as the controller sees it: motors, limits, kinematic chains and impact bodies.

Names are HRP-4's (the reference description's); a scenario's `model.name_map` translates
them to the names of another model file. Everything else (indices, limits) is read from the
MultibodyPlant, never assumed.
"""

from __future__ import annotations

import dataclasses as dc
import importlib.resources
from pathlib import Path

import numpy as np
from pydrake.geometry import Sphere
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import JointActuatorIndex, ModelInstanceIndex

from fall_diagram.hrp4_model import MOTOR_JOINTS
from fall_diagram.qp_core import ContactPoint

# The 30 motors of HRP-4, in the reference description's order (one home: the model's table).
HRP4_MOTORS = list(MOTOR_JOINTS)

# HRP-class default PD gains (Kp Nm/rad, Kd Nm s/rad) by joint group: JVRC-1's published
# simulation gains (isri-aist/jvrc_mj_description, pdgains/PDgains_sim.dat); HRP-4's own
# gains are not public. See docs/model.md.
_GROUP_GAINS = {
    "HIP": (5000.0, 30.0),
    "KNEE": (6000.0, 50.0),
    "ANKLE": (3000.0, 20.0),
    "CHEST": (5000.0, 32.0),
    "NECK": (1000.0, 21.0),
    "SHOULDER": (1100.0, 70.0),
    "ELBOW": (1200.0, 80.0),
    "WRIST": (500.0, 24.0),
}


def default_gains(joint: str) -> tuple[float, float]:
    """(Kp, Kd) of an HRP-4 joint from its group name (HIP, KNEE, ... in the joint name)."""
    for group, gains in _GROUP_GAINS.items():
        if group in joint:
            return gains
    raise KeyError(f"no default gains for joint '{joint}'")


# Kinematic chains whose motors comply when one of their bodies touches. A chain runs from the
# impact body up to the root, stopping at the first branching joint: an arm chain does not
# take CHEST_P/CHEST_Y, which carry both arms and the head (see docs/method.md).
HRP4_CHAINS = {
    "right_leg": ["R_HIP_Y", "R_HIP_R", "R_HIP_P", "R_KNEE_P", "R_ANKLE_P", "R_ANKLE_R"],
    "left_leg": ["L_HIP_Y", "L_HIP_R", "L_HIP_P", "L_KNEE_P", "L_ANKLE_P", "L_ANKLE_R"],
    "right_arm": [
        "R_SHOULDER_P", "R_SHOULDER_R", "R_SHOULDER_Y", "R_ELBOW_P",
        "R_WRIST_Y", "R_WRIST_P", "R_WRIST_R",
    ],
    "left_arm": [
        "L_SHOULDER_P", "L_SHOULDER_R", "L_SHOULDER_Y", "L_ELBOW_P",
        "L_WRIST_Y", "L_WRIST_P", "L_WRIST_R",
    ],
}  # fmt: skip


@dc.dataclass(frozen=True)
class ImpactBodySpec:
    name: str  # short name used in logs and metrics
    body: str  # HRP-4 link carrying the body's collision geometry
    chain: str  # the chain (HRP4_CHAINS key) whose motors comply when it touches
    # motors of the chain that this body's impact selects (a knee selects the hip and knee
    # only: the ankle is below the knee contact)
    motors: tuple[str, ...]


HRP4_IMPACT_BODIES = (
    ImpactBodySpec("r_sole", "r_sole", "right_leg", tuple(HRP4_CHAINS["right_leg"])),
    ImpactBodySpec("l_sole", "l_sole", "left_leg", tuple(HRP4_CHAINS["left_leg"])),
    ImpactBodySpec("r_knee", "R_KNEE_P_LINK", "right_leg", tuple(HRP4_CHAINS["right_leg"][:4])),
    ImpactBodySpec("l_knee", "L_KNEE_P_LINK", "left_leg", tuple(HRP4_CHAINS["left_leg"][:4])),
    ImpactBodySpec("r_hand", "r_wrist", "right_arm", tuple(HRP4_CHAINS["right_arm"])),
    ImpactBodySpec("l_hand", "l_wrist", "left_arm", tuple(HRP4_CHAINS["left_arm"])),
)

# Bodies that must not hit anything in a fall: watched (contact force, first contact, speed)
# but never compliance impact bodies. (name in logs and metrics, HRP-4 link.)
HRP4_GUARD_BODIES = (("head", "NECK_P_LINK"), ("torso", "torso"), ("pelvis", "body"))

ROOT_BODY = "body"
IMU_BODY = "body"
# Waist accelerometer site in the waist body (reference description, AccelerometerJoint).
IMU_OFFSET = (-0.0325, 0.0, 0.1095)
SOLE_FRAMES = ("r_sole", "l_sole")


def models_package_xml() -> Path:
    """The models' package.xml, from the installed package data or the source tree."""
    try:
        path = Path(str(importlib.resources.files("fall_diagram.models") / "package.xml"))
        if path.is_file():
            return path
    except ModuleNotFoundError:
        pass
    path = Path(__file__).resolve().parents[1] / "models" / "package.xml"
    if path.is_file():
        return path
    raise FileNotFoundError(
        "fall_diagram's models/package.xml was not found (neither installed package data "
        "nor the source tree): reinstall the package"
    )


def make_parser(plant: MultibodyPlant, extra_package_xmls: list[Path] = ()) -> Parser:
    parser = Parser(plant)
    parser.package_map().AddPackageXml(str(models_package_xml()))
    for xml in extra_package_xmls:
        parser.package_map().AddPackageXml(str(xml))
    return parser


@dc.dataclass
class ContactSphere:
    """A collision sphere of an impact body, in that body's frame."""

    p_BS: np.ndarray
    radius: float


class Robot:
    """Indices, limits, chains and impact bodies of the robot in a finalized plant."""

    def __init__(
        self,
        plant: MultibodyPlant,
        model_instance: ModelInstanceIndex,
        name_map: dict[str, str] | None = None,
        scene_graph=None,
    ):
        self.plant = plant
        self.model_instance = model_instance
        self.name_map = dict(name_map or {})
        self.motors = list(HRP4_MOTORS)
        self.nu = plant.num_actuators()
        if self.nu != len(self.motors):
            raise ValueError(
                f"the model has {self.nu} actuators; HRP-4 has {len(self.motors)} motors "
                f"({', '.join(self.motors)}): map the names with model.name_map"
            )
        # Motor i of HRP4_MOTORS -> actuator index, joint, q/v indices in the plant.
        self.actuator_index = np.zeros(self.nu, dtype=int)
        self.q_index = np.zeros(self.nu, dtype=int)
        self.v_index = np.zeros(self.nu, dtype=int)
        self.effort_limit = np.zeros(self.nu)
        # the drive's reflected rotor inertia (kg m^2, on the joint side), from the model
        self.reflected_inertia = np.zeros(self.nu)
        self.lower = np.zeros(self.nu)
        self.upper = np.zeros(self.nu)
        joint_to_actuator = {}
        for a in range(self.nu):
            act = plant.get_joint_actuator(JointActuatorIndex(a))
            joint_to_actuator[act.joint().name()] = a
        for i, motor in enumerate(self.motors):
            jname = self.model_name(motor)
            if not plant.HasJointNamed(jname, model_instance):
                raise ValueError(
                    f"the model has no joint '{jname}' (HRP-4 motor '{motor}'): "
                    "add it to model.name_map"
                )
            joint = plant.GetJointByName(jname, model_instance)
            if jname not in joint_to_actuator:
                raise ValueError(f"joint '{jname}' has no actuator in the model")
            self.actuator_index[i] = joint_to_actuator[jname]
            self.q_index[i] = joint.position_start()
            self.v_index[i] = joint.velocity_start()
            self.lower[i] = joint.position_lower_limits()[0]
            self.upper[i] = joint.position_upper_limits()[0]
            act = plant.get_joint_actuator(JointActuatorIndex(int(self.actuator_index[i])))
            self.effort_limit[i] = act.effort_limit()
            self.reflected_inertia[i] = act.default_reflected_inertia()
        if not np.all(np.isfinite(self.effort_limit)):
            bad = [m for m, e in zip(self.motors, self.effort_limit) if not np.isfinite(e)]
            raise ValueError(f"joints without effort limits in the model: {bad}")
        self.chains = {c: [self.motors.index(m) for m in ms] for c, ms in HRP4_CHAINS.items()}
        self.impact_bodies = list(HRP4_IMPACT_BODIES)
        self.impact_body_index = {}  # plant BodyIndex -> impact body number
        for k, spec in enumerate(self.impact_bodies):
            self.impact_body_index[int(self.body(spec.body).index())] = k
        self.guard_bodies = [(name, self.body(link)) for name, link in HRP4_GUARD_BODIES]
        # Layout of the ImpactMonitor's contact_forces vector: the impact bodies, then the
        # guard bodies, then the rest of the robot ("other").
        self.contact_force_names = ([b.name for b in self.impact_bodies]
                                    + [name for name, _ in self.guard_bodies] + ["other"])
        self.contact_force_body_index = dict(self.impact_body_index)
        for g, (_, body) in enumerate(self.guard_bodies):
            self.contact_force_body_index[int(body.index())] = len(self.impact_bodies) + g
        self.root = self.body(ROOT_BODY)
        self.mass = plant.CalcTotalMass(plant.CreateDefaultContext(), [model_instance])
        self.contact_spheres: dict[str, list[ContactSphere]] = {}
        if scene_graph is not None:
            self._find_contact_spheres(scene_graph)

    # --- names -------------------------------------------------------------------------
    def model_name(self, hrp4_name: str) -> str:
        return self.name_map.get(hrp4_name, hrp4_name)

    def body(self, hrp4_name: str):
        name = self.model_name(hrp4_name)
        if not self.plant.HasBodyNamed(name, self.model_instance):
            raise ValueError(f"the model has no link '{name}' (HRP-4 link '{hrp4_name}')")
        return self.plant.GetBodyByName(name, self.model_instance)

    def frame(self, hrp4_name: str):
        name = self.model_name(hrp4_name)
        if self.plant.HasFrameNamed(name, self.model_instance):
            return self.plant.GetFrameByName(name, self.model_instance)
        return self.body(hrp4_name).body_frame()

    def feet_forward_W(self, ctx) -> np.ndarray:
        """The mean of the soles' forward (x) axes in the world, at the state in a plant
        context (the heading from which the yaw joints turn the torso)."""
        return np.mean([self.frame(s).CalcPoseInWorld(ctx).rotation().matrix()[:, 0]
                        for s in SOLE_FRAMES], axis=0)

    def yaw_reach(self) -> float:
        """How far (rad) the torso can turn about the vertical over planted feet: the
        smaller one-sided range of the two hip yaws plus that of the chest yaw (HRP-4:
        0.785 + 0.611)."""
        def one_sided(name):
            i = self.motor(name)
            return min(abs(self.lower[i]), abs(self.upper[i]))
        return min(one_sided("R_HIP_Y"), one_sided("L_HIP_Y")) + one_sided("CHEST_Y")

    def motor(self, name: str) -> int:
        try:
            return self.motors.index(name)
        except ValueError:
            raise KeyError(f"'{name}' is not an HRP-4 motor") from None

    def motor_vector(self, values: dict[str, float], default: np.ndarray | float = 0.0,
                     what: str = "joint") -> np.ndarray:
        """A per-motor vector from a {joint name: value} mapping; unknown names are errors."""
        out = np.broadcast_to(np.asarray(default, dtype=float), (self.nu,)).copy()
        for name, value in values.items():
            if name not in self.motors:
                raise KeyError(f"unknown {what} '{name}' (HRP-4 motors: {', '.join(self.motors)})")
            out[self.motors.index(name)] = float(value)
        return out

    # --- state helpers -----------------------------------------------------------------
    def joint_positions(self, x: np.ndarray) -> np.ndarray:
        return np.asarray(x)[self.q_index]

    def joint_velocities(self, x: np.ndarray) -> np.ndarray:
        return np.asarray(x)[self.plant.num_positions() + self.v_index]

    def to_actuators(self, motor_vector: np.ndarray) -> np.ndarray:
        """A per-motor vector (HRP4_MOTORS order) in the plant's actuator order."""
        out = np.empty(self.nu)
        out[self.actuator_index] = motor_vector
        return out

    def unchained_motors(self) -> list[int]:
        """Motor indices on no chain (HRP-4: the chest and neck), which no impact selects."""
        on_chain = {m for motors in self.chains.values() for m in motors}
        return [i for i in range(self.nu) if i not in on_chain]

    def chain_motors_of_bodies(self, bodies: list[int]) -> list[int]:
        """Motor indices selected by a set of impact bodies (union, in motor order)."""
        selected = set()
        for k in bodies:
            selected.update(self.motor(m) for m in self.impact_bodies[k].motors)
        return sorted(selected)

    def contact_points(self, k: int) -> list[ContactPoint]:
        """Predefined contact points of impact body k, in its frame: the bottom of each sole
        corner sphere (the sole plane), the centre of a knee or hand pad sphere."""
        spec = self.impact_bodies[k]
        points = []
        for sphere in self.contact_spheres.get(spec.name, []):
            p = np.array(sphere.p_BS, dtype=float)
            if spec.name.endswith("sole"):
                p = p - np.array([0.0, 0.0, sphere.radius])
            points.append(ContactPoint(body_name=self.model_name(spec.body), p_BC=p.tolist()))
        return points

    def sole_points(self) -> dict[str, np.ndarray]:
        """The sole corners (the contact spheres' bottoms, in the sole frames) of each sole:
        the candidate base points of the landing search's stick (paper IV-B)."""
        names = [b.name for b in self.impact_bodies]
        return {self.model_name(s): np.array([c.p_BC for c in self.contact_points(
            names.index(s))]) for s in SOLE_FRAMES}

    def _find_contact_spheres(self, scene_graph) -> None:
        """The collision spheres of the impact bodies and of the guard bodies (head,
        torso, pelvis), by their short names."""
        inspector = scene_graph.model_inspector()
        named = [(spec.name, self.body(spec.body)) for spec in self.impact_bodies]
        for name, body in named + list(self.guard_bodies):
            spheres = []
            for gid in self.plant.GetCollisionGeometriesForBody(body):
                shape = inspector.GetShape(gid)
                X_BG = inspector.GetPoseInFrame(gid)
                if isinstance(shape, Sphere):
                    spheres.append(ContactSphere(X_BG.translation().copy(), shape.radius()))
                else:
                    spheres.append(ContactSphere(X_BG.translation().copy(), 0.0))
            self.contact_spheres[name] = spheres
