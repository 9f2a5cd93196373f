"""MakeFallDiagram: scenario -> one Drake Diagram (plant, PD actuator, controller, IMU, logs)."""

from __future__ import annotations

import dataclasses as dc

import numpy as np
from pydrake.geometry import (
    AddCompliantHydroelasticProperties,
    AddContactMaterial,
    AddRigidHydroelasticProperties,
    Box,
    Meshcat,
    MeshcatVisualizer,
    MeshcatVisualizerParams,
    ProximityProperties,
    Role,
    RoleAssign,
    Sphere,
)
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.meshcat import ContactVisualizer, ContactVisualizerParams
from pydrake.multibody.plant import (
    AddMultibodyPlant,
    CoulombFriction,
    MultibodyPlant,
)
from pydrake.multibody.tree import JointActuatorIndex
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput, VectorLogSink
from pydrake.systems.sensors import Accelerometer

from fall_diagram.arm_workspace import load_arm_workspace
from fall_diagram.drives import (
    MotorSideState,
    SeriesElasticDrives,
    add_series_elastic_drives,
    highest_mode_frequency,
    instance_indices,
)
from fall_diagram.gain_qp import gain_rate_window_problem
from fall_diagram.landing import DEFAULT_FRAMES, HANDS, Surface, box_surfaces
from fall_diagram.reshaping import Reshaper
from fall_diagram.robot import (
    HRP4_IMPACT_BODIES,
    HRP4_MOTORS,
    IMU_BODY,
    IMU_OFFSET,
    SOLE_FRAMES,
    Robot,
    default_gains,
    make_parser,
)
from fall_diagram.scenario import Scenario, ScenarioError, resolve_path
from fall_diagram.systems.adaptive_controller import AdaptiveGains
from fall_diagram.systems.fall_detector import FallDetector
from fall_diagram.systems.flight import FlightController
from fall_diagram.systems.gain_controllers import BaselineGains, CommandSelector, GainController
from fall_diagram.systems.impact_monitor import ImpactMonitor
from fall_diagram.systems.kinematics import RobotKinematics
from fall_diagram.systems.landing_search import LandingPointSearch
from fall_diagram.systems.pd_actuator import PdActuator
from fall_diagram.systems.preimpact import PreImpactController
from fall_diagram.systems.pushes import Pushes
from fall_diagram.systems.rest_detector import RestDetector
from fall_diagram.systems.stance import StanceController


@dc.dataclass
class FallDiagram:
    """The built diagram and handles to its parts (for simulation, logs and tests)."""

    diagram: Diagram
    plant: MultibodyPlant
    scene_graph: object
    robot: Robot
    gains: GainController  # the method (paper V)
    monitor: ImpactMonitor
    pd: PdActuator
    loggers: dict[str, VectorLogSink]
    scenario: Scenario
    method: str
    x0: np.ndarray
    surfaces: list = dc.field(default_factory=list)
    detector: FallDetector | None = None
    rest: RestDetector | None = None
    preimpact: PreImpactController | None = None  # the pre-impact stage (paper IV-C)
    stance: StanceController | None = None  # adaptive: standing after a landing
    flight: FlightController | None = None  # a feet-first flight: soles placed for touchdown
    meshcat: Meshcat | None = None
    visualizer: MeshcatVisualizer | None = None
    # actuators.model series_elastic: the rotors (fall_diagram.drives), and the diagram that
    # owns the controllers' rigid plant (robot.plant)
    drives: SeriesElasticDrives | None = None
    control_diagram: Diagram | None = None

    def set_initial_state(self, root_context) -> None:
        plant_context = self.plant.GetMyMutableContextFromRoot(root_context)
        self.plant.SetPositionsAndVelocities(plant_context, self.plant.GetModelInstanceByName(
            self.robot.plant.GetModelInstanceName(self.robot.model_instance)), self.x0)
        if self.drives is not None:  # each rotor at its joint's angle and speed: no deflection
            nq = self.robot.plant.num_positions()
            d = self.drives
            x = np.zeros(len(d.rotor_q) + len(d.rotor_v))
            x[d.rotor_q] = self.x0[self.robot.q_index]
            x[len(d.rotor_q) + d.rotor_v] = self.x0[nq + self.robot.v_index]
            self.plant.SetPositionsAndVelocities(plant_context, d.instance, x)


# What the recording's camera must see: the robot at its waist and head heights (m above the
# release point), there and on a circle of CAMERA_SIGHT_RADIUS (m) around it, where the
# hands land in the first moments of a fall.
CAMERA_SIGHT_HEIGHTS = (0.6, 1.3)
CAMERA_SIGHT_RADIUS = 0.4


def segment_hits_box(a: np.ndarray, b: np.ndarray, box) -> bool:
    """Whether the segment a-b (world, m) passes through the box (`BoxConfig`: centre, rpy,
    size): the slab test in the box's frame."""
    X_WB = RigidTransform(RollPitchYaw(box.rpy), box.center)
    X_BW = X_WB.inverse()
    p, q = X_BW @ np.asarray(a, float), X_BW @ np.asarray(b, float)
    d, half = q - p, 0.5 * np.asarray(box.size, float)
    lo, hi = 0.0, 1.0
    for k in range(3):
        if abs(d[k]) < 1e-12:
            if abs(p[k]) > half[k]:
                return False
            continue
        t0, t1 = sorted(((-half[k] - p[k]) / d[k], (half[k] - p[k]) / d[k]))
        lo, hi = max(lo, t0), min(hi, t1)
        if lo > hi:
            return False
    return True


def camera_position(base: np.ndarray, offset, boxes, clear_of_boxes: bool = True) -> np.ndarray:
    """The recording's camera: `base + offset`, or, with `clear_of_boxes` and a box in a
    line of sight to the robot (CAMERA_SIGHT_HEIGHTS above `base` and on the circle of
    CAMERA_SIGHT_RADIUS around it), the offset turned about the vertical through `base`, by
    15 degree steps alternately either way, to the first direction with every line of sight
    clear (the offset as given when none is)."""
    base, offset = np.asarray(base, float), np.asarray(offset, float)
    ring = [(0.0, 0.0)] + [(CAMERA_SIGHT_RADIUS * np.cos(a), CAMERA_SIGHT_RADIUS * np.sin(a))
                           for a in np.radians(np.arange(0.0, 360.0, 45.0))]
    targets = [base + [x, y, h] for x, y in ring for h in CAMERA_SIGHT_HEIGHTS]
    turns = [0.0] + [s * k * 15.0 for k in range(1, 13) for s in (1.0, -1.0)][:-1]
    for deg in turns if clear_of_boxes and boxes else [0.0]:
        c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
        camera = base + [c * offset[0] - s * offset[1], s * offset[0] + c * offset[1], offset[2]]
        if not any(segment_hits_box(camera, t, box) for t in targets for box in boxes):
            return camera
    return base + offset


def _add_robot(plant: MultibodyPlant, scenario: Scenario):
    model = scenario.model
    parser = make_parser(plant, [resolve_path(scenario, p) for p in model.package_xmls])
    url = model.file
    try:
        if url.startswith("package://"):
            instances = parser.AddModelsFromUrl(url)
        else:
            instances = parser.AddModels(str(resolve_path(scenario, url)))
    except Exception as e:
        raise ScenarioError(
            f"scenario '{scenario.name}': field 'model.file': Drake could not load '{url}': "
            + " ".join(str(e).split())[:300]
        ) from None
    if len(instances) != 1:
        raise ScenarioError(f"field 'model.file': '{url}' holds {len(instances)} models, not 1")
    return instances[0]


def _override_pads(plant: MultibodyPlant, scene_graph, instance, model) -> None:
    """model.pad_stiffness / pad_dissipation replace the model file's contact material on
    every robot collision geometry (before the plant is finalized)."""
    values = {"point_contact_stiffness": model.pad_stiffness,
              "hunt_crossley_dissipation": model.pad_dissipation}
    values = {k: v for k, v in values.items() if v is not None}
    if not values:
        return
    inspector = scene_graph.model_inspector()
    for body_index in plant.GetBodyIndices(instance):
        for gid in plant.GetCollisionGeometriesForBody(plant.get_body(body_index)):
            props = ProximityProperties(inspector.GetProximityProperties(gid))
            for key, value in values.items():
                props.UpdateProperty("material", key, float(value))
            scene_graph.AssignRole(plant.get_source_id(), gid, props, RoleAssign.kReplace)


HYDROELASTIC_MODELS = ("hydroelastic_with_fallback",)


def _hydroelastic_pads(plant: MultibodyPlant, scene_graph, instance, scenario) -> None:
    """With `plant.contact_model: hydroelastic_with_fallback`, the collision geometries of
    the impact bodies (soles, knees, hands) become compliant hydroelastic spheres of modulus
    `model.hydroelastic_modulus`; the rest of the robot keeps point contact. The floor and
    the boxes are rigid hydroelastic (`_environment_properties`)."""
    if scenario.plant.contact_model not in HYDROELASTIC_MODELS:
        return
    inspector = scene_graph.model_inspector()
    names = scenario.model.name_map
    for spec in HRP4_IMPACT_BODIES:
        body = plant.GetBodyByName(names.get(spec.body, spec.body), instance)
        for gid in plant.GetCollisionGeometriesForBody(body):
            shape = inspector.GetShape(gid)
            if not isinstance(shape, Sphere):
                raise ScenarioError(
                    f"scenario '{scenario.name}': field 'plant.contact_model': hydroelastic pads "
                    f"need sphere collision geometry, and '{inspector.GetName(gid)}' is a "
                    f"{type(shape).__name__}")
            props = ProximityProperties(inspector.GetProximityProperties(gid))
            # a mesh resolution of half the radius: a fifth gives the same 1 m drop within 1 %
            # (per-sample IMU peak 3815 vs 3778 m/s^2) at half the speed (docs/impact_physics.md)
            AddCompliantHydroelasticProperties(shape.radius() / 2.0,
                                               scenario.model.hydroelastic_modulus, props)
            scene_graph.AssignRole(plant.get_source_id(), gid, props, RoleAssign.kReplace)


def _control_plant(scenario: Scenario):
    """A plant with the robot alone and its rigid drives (the model file's), for the
    controllers when the simulation's drives are series-elastic. Returns the diagram that
    owns it (keep it alive), the plant, the robot's instance and the SceneGraph."""
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlant(scenario.plant, builder)
    plant.set_name("control_plant")
    instance = _add_robot(plant, scenario)
    _override_pads(plant, scene_graph, instance, scenario.model)
    plant.Finalize()
    return builder.Build(), plant, instance, scene_graph


# Series-elastic drives: the explicit plant step must resolve the gear springs' highest mode
# with omega * time_step at most this. 0.91 diverged in the servo-off 1 m drop (0.25 ms step),
# 0.45 ran (0.125 ms); explicit integration alone is stable up to 2 (docs/impact_physics.md).
GEAR_MODE_STEP_LIMIT = 0.5


def _check_gear_modes(plant, instance, sea, x0, scenario) -> None:
    context = plant.CreateDefaultContext()
    plant.SetPositionsAndVelocities(context, instance, x0)
    omega, motor = highest_mode_frequency(plant, context, sea)
    h = scenario.plant.time_step
    if omega * h > GEAR_MODE_STEP_LIMIT:
        raise ScenarioError(
            f"scenario '{scenario.name}': field 'plant.time_step': the series-elastic drives' "
            f"highest mode ({omega:.0f} rad/s, {motor}'s gear) needs a plant step of at most "
            f"{GEAR_MODE_STEP_LIMIT / omega:.2e} s (omega h <= {GEAR_MODE_STEP_LIMIT}), not {h:g} s")


def _check_same_layout(plant, instance, control_plant, control_instance) -> None:
    """The simulation plant's robot state must read as the control plant's: every joint's
    coordinates at the same place of the robot's state vector."""
    q_of, v_of = instance_indices(plant, instance)
    for j in control_plant.GetJointIndices(control_instance):
        cj = control_plant.get_joint(j)
        sj = plant.GetJointByName(cj.name(), instance)
        same = (all(q_of[sj.position_start() + k] == cj.position_start() + k
                    for k in range(cj.num_positions()))
                and all(v_of[sj.velocity_start() + k] == cj.velocity_start() + k
                        for k in range(cj.num_velocities())))
        if not same:
            raise RuntimeError(f"series-elastic drives: joint '{cj.name()}' has another "
                               "place in the simulation plant's robot state")


def _environment_properties(env, friction: float, hydroelastic: bool = False
                            ) -> ProximityProperties:
    props = ProximityProperties()
    AddContactMaterial(
        friction=CoulombFriction(friction, friction),
        point_stiffness=env.floor_stiffness,
        dissipation=env.floor_dissipation,
        properties=props,
    )
    # SAP's linear dissipation; Drake combines a pair's stiffnesses in series and adds their
    # relaxation times, so the robot's pads set the contact's compliance on a stiff floor.
    props.AddProperty("material", "relaxation_time", env.floor_relaxation_time)
    if hydroelastic:
        AddRigidHydroelasticProperties(props)
    return props


def _add_environment(plant: MultibodyPlant, scenario: Scenario) -> list:
    """The floor and the scenario's boxes, welded to the world; returns the landing
    surfaces (the paper's map of planar surfaces, IV step 2)."""
    env = scenario.environment
    hydro = scenario.plant.contact_model in HYDROELASTIC_MODELS
    props = _environment_properties(env, env.floor_friction, hydro)
    # A thick box rather than a HalfSpace: same point contact, and no deformable-contact
    # warning from Drake.
    X_WF = RigidTransform([0.0, 0.0, env.floor_height - 0.5])
    plant.RegisterCollisionGeometry(plant.world_body(), X_WF, Box(20.0, 20.0, 1.0), "floor", props)
    plant.RegisterVisualGeometry(
        plant.world_body(),
        RigidTransform([0.0, 0.0, env.floor_height - 0.005]),
        Box(4.0, 4.0, 0.01),
        "floor_visual",
        np.array([0.75, 0.75, 0.72, 1.0]),
    )
    surfaces = [_floor_surface(env)]
    for box in env.boxes:
        X_WB = RigidTransform(RollPitchYaw(box.rpy), box.center)
        shape = Box(*box.size)
        plant.RegisterCollisionGeometry(plant.world_body(), X_WB, shape, f"env/{box.name}",
                                        _environment_properties(env, box.friction, hydro))
        plant.RegisterVisualGeometry(plant.world_body(), X_WB, shape,
                                     f"env/{box.name}_visual", np.array(box.color))
        if box.landing_faces:
            surfaces += box_surfaces(box.name, X_WB, box.size, box.friction,
                                     faces=tuple(box.landing_faces))
    return surfaces


def _floor_surface(env) -> Surface:
    h = env.floor_half_size
    return Surface.from_rectangle(
        "floor", [0.0, 0.0, env.floor_height], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], 2 * h, 2 * h,
        env.floor_friction)


def contact_surfaces(scenario: Scenario) -> list:
    """Every face a body can touch: the floor and each box's faces but its bottom (the
    landing surfaces are only the faces offered to the search). The post-impact QP takes
    a touching body's contact normal from the face it is on (`surface_touched`)."""
    env = scenario.environment
    out = [_floor_surface(env)]
    for box in env.boxes:
        out += box_surfaces(box.name, RigidTransform(RollPitchYaw(box.rpy), box.center),
                            box.size, box.friction)
    return out


def initial_state(robot: Robot, scenario: Scenario) -> np.ndarray:
    """Robot state at release: joint posture, base pose with the lowest sole point at the
    drop height, base velocity."""
    plant = robot.plant
    init = scenario.initial
    context = plant.CreateDefaultContext()
    try:
        # joints not listed start at 0, or at the nearest limit when 0 is outside (knees)
        q_default = np.clip(0.0, robot.lower, robot.upper)
        q_motor = robot.motor_vector(
            init.joint_positions, q_default, what="joint in initial.joint_positions"
        )
    except KeyError as e:
        raise ScenarioError(f"scenario '{scenario.name}': field 'initial.joint_positions': {e.args[0]}") from None
    outside = [
        f"{m}={q:.3f} (limits {lo:.3f}..{hi:.3f})"
        for m, q, lo, hi in zip(robot.motors, q_motor, robot.lower, robot.upper)
        if not lo <= q <= hi
    ]
    if outside:
        raise ScenarioError(
            f"scenario '{scenario.name}': field 'initial.joint_positions': outside the joint "
            f"limits: {', '.join(outside)}"
        )
    q = plant.GetPositions(context, robot.model_instance).copy()
    # The model instance's positions start with the floating base (7) then the joints in
    # plant order; robot.q_index is global, which equals the instance's for a single robot.
    q[robot.q_index] = q_motor
    plant.SetPositions(context, robot.model_instance, q)
    X_WB = RigidTransform(RollPitchYaw(init.base_rpy), [init.base_xy[0], init.base_xy[1], 0.0])
    plant.SetFreeBodyPose(context, robot.root, X_WB)
    lowest = np.inf
    for name in SOLE_FRAMES:
        spheres = robot.contact_spheres.get(name, [])
        X_WS = robot.body(name).EvalPoseInWorld(context)
        for s in spheres:
            lowest = min(lowest, (X_WS @ s.p_BS)[2] - s.radius)
        if not spheres:
            lowest = min(lowest, X_WS.translation()[2])
    dz = scenario.environment.floor_height + init.drop_height - lowest
    X_WB = RigidTransform(X_WB.rotation(), X_WB.translation() + [0.0, 0.0, dz])
    plant.SetFreeBodyPose(context, robot.root, X_WB)
    v = np.zeros(plant.num_velocities())
    v[3:6] = init.base_velocity  # floating base: [w_WB; v_WB]
    plant.SetVelocities(context, robot.model_instance, v)
    return plant.GetPositionsAndVelocities(context, robot.model_instance).copy()


def stiff_gains(robot: Robot, scenario: Scenario) -> tuple[np.ndarray, np.ndarray]:
    kp = np.array([default_gains(m)[0] for m in robot.motors])
    kd = np.array([default_gains(m)[1] for m in robot.motors])
    table = scenario.controller.stiff
    try:
        kp = robot.motor_vector(table.kp, kp, what="joint in controller.stiff.kp")
        kd = robot.motor_vector(table.kd, kd, what="joint in controller.stiff.kd")
    except KeyError as e:
        raise ScenarioError(f"scenario '{scenario.name}': {e.args[0]}") from None
    return kp, kd


def has_preimpact_stage(scenario: Scenario) -> bool:
    """The pre-impact stage runs when the scenario detects falls and reshapes."""
    return scenario.fall_detection.enabled and scenario.controller.reshaping.enabled


def _make_reshaper(robot: Robot, scenario: Scenario, q_init: np.ndarray, surfaces,
                   kp: np.ndarray, kd: np.ndarray) -> Reshaper:
    c = scenario.controller
    soles = {k: robot.contact_points(k) for k, b in enumerate(robot.impact_bodies)
             if b.name.endswith("sole")}
    landed = {k: robot.contact_points(k) for k, b in enumerate(robot.impact_bodies)
              if not b.name.endswith("sole")}
    return Reshaper(robot, c.reshaping, q_init, c.control_period, soles, surfaces,
                    c.impact_force_threshold, kp, kd, scenario.environment.floor_height,
                    landed_points=landed, contact_faces=contact_surfaces(scenario))


def _recovery(robot: Robot, scenario: Scenario):
    """AdaptiveGains' recovery argument from controller.adaptive.recovery (None: off)."""
    r = scenario.controller.adaptive.recovery
    if not r.enabled:
        return None
    names = [b.name for b in robot.impact_bodies]
    for i, name in enumerate(r.bodies):
        if name not in names:
            raise ScenarioError(f"scenario '{scenario.name}': controller.adaptive.recovery."
                                f"bodies[{i}]: '{name}' is not an impact body "
                                f"({', '.join(names)})")
    bodies = [names.index(n) for n in r.bodies] if r.bodies else range(len(names))
    return (r.after, r.speed, r.ramp_time, tuple(bodies), r.com_speed)


def _make_gains(robot: Robot, scenario: Scenario, method: str) -> GainController:
    """The method's gain controller (paper V): explicit values from the scenario."""
    c = scenario.controller
    kp, kd = stiff_gains(robot, scenario)
    step = scenario.plant.time_step if c.impact_triggered_tick else None
    if method == "stiff":
        return BaselineGains(robot, kp, kd, kp, kd, "all", c.control_period, None)
    if method == "zero":
        zeros = np.zeros(robot.nu)
        return BaselineGains(robot, kp, kd, zeros, zeros, c.zero.scope, c.control_period, step)
    if method == "oneshot":
        o = c.oneshot
        try:
            kp_low = robot.motor_vector(o.kp, kp * o.kp_scale, what="joint in controller.oneshot.kp")
            kd_low = robot.motor_vector(o.kd, kd * o.kd_scale, what="joint in controller.oneshot.kd")
        except KeyError as e:
            raise ScenarioError(f"scenario '{scenario.name}': {e.args[0]}") from None
        return BaselineGains(robot, kp, kd, kp_low, kd_low, o.scope, c.control_period, step)
    if method == "adaptive":
        a = c.adaptive
        if a.torque_guard is not None and not a.torque_guard > 0:
            raise ScenarioError(f"scenario '{scenario.name}': controller.adaptive.torque_guard "
                                f"must be > 0 or null, not {a.torque_guard}")
        if a.limit_damper_weight < 0 or (a.limit_damper_weight > 0 and not (
                0.0 <= a.limit_safety_distance < a.limit_interaction_distance)):
            raise ScenarioError(
                f"scenario '{scenario.name}': controller.adaptive.limit_damper_weight must be "
                ">= 0, and 0 <= limit_safety_distance < limit_interaction_distance (got "
                f"{a.limit_damper_weight}, {a.limit_safety_distance}, "
                f"{a.limit_interaction_distance})")
        if a.head_clearance_weight < 0 or (a.head_clearance_weight > 0 and not (
                0.0 <= a.head_clearance_safety_distance
                < a.head_clearance_interaction_distance)):
            raise ScenarioError(
                f"scenario '{scenario.name}': controller.adaptive.head_clearance_weight must "
                "be >= 0, and 0 <= head_clearance_safety_distance < "
                "head_clearance_interaction_distance")
        if a.contact_normals not in ("up", "surface"):
            raise ScenarioError(f"scenario '{scenario.name}': controller.adaptive."
                                "contact_normals must be 'up' or 'surface', not "
                                f"'{a.contact_normals}'")
        if a.limit_damper_joints not in ("all", "selected"):
            raise ScenarioError(f"scenario '{scenario.name}': controller.adaptive."
                                "limit_damper_joints must be 'all' or 'selected', not "
                                f"'{a.limit_damper_joints}'")
        if a.pd_model_joints not in ("none", "unchained", "non_selected"):
            raise ScenarioError(f"scenario '{scenario.name}': controller.adaptive."
                                "pd_model_joints must be 'none', 'unchained' or "
                                f"'non_selected', not '{a.pd_model_joints}'")
        if not a.qp.pd_model_band >= 0:
            raise ScenarioError(f"scenario '{scenario.name}': controller.adaptive.qp."
                                f"pd_model_band must be >= 0, not {a.qp.pd_model_band}")
        problem = gain_rate_window_problem(a.qp)  # the gain QPs are built at impacts
        if problem:
            raise ScenarioError(f"scenario '{scenario.name}': controller.adaptive.qp."
                                f"{problem}")
        if a.torque_guard is not None and step is None:
            raise ScenarioError(
                f"scenario '{scenario.name}': controller.adaptive.torque_guard runs at plant "
                "steps between ticks and needs controller.impact_triggered_tick: true (or "
                "set torque_guard: null)")
        plant = robot.plant
        drive_inertia = np.array([
            plant.get_joint_actuator(JointActuatorIndex(int(i))).default_reflected_inertia()
            for i in robot.actuator_index])
        # K <= a fraction of the stiff Kp; B <= a fraction of the explicit PD's stability
        # limit at the plant step, 2 I_drive / time_step
        b_max = a.b_max_stability_ratio * 2.0 * drive_inertia / scenario.plant.time_step
        faces = contact_surfaces(scenario)
        return AdaptiveGains(robot, kp, kd, a.qp, c.control_period, step,
                             c.impact_force_threshold, a.k_max_stiff_ratio * kp, b_max,
                             a.com_task, a.torso_weight, a.torso_kp, a.impact_window,
                             a.stiff_motors, a.torque_guard, a.airborne_qp,
                             limit_damper=(a.limit_damper_weight, a.limit_interaction_distance,
                                           a.limit_safety_distance, a.limit_damper_joints),
                             contact_surfaces=faces if a.contact_normals == "surface" else (),
                             pd_model_joints=a.pd_model_joints,
                             recovery=_recovery(robot, scenario),
                             select_unchained_at_landing=a.select_unchained_at_landing,
                             head_dampers=(a.head_clearance_weight,
                                           a.head_clearance_interaction_distance,
                                           a.head_clearance_safety_distance),
                             head_surfaces=faces, contact_hold=a.contact_hold)
    raise ScenarioError(f"unknown method '{method}'")


def MakeFallDiagram(
    scenario: Scenario, *, method: str | None = None, meshcat: Meshcat | None = None
) -> FallDiagram:
    """Builds the fall diagram of a scenario; `method` overrides controller.method.

    With a `meshcat`, a MeshcatVisualizer is added (the caller starts the recording).
    """
    method = method or scenario.controller.method
    c = scenario.controller
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlant(scenario.plant, builder)
    plant.set_name("plant")
    model_instance = _add_robot(plant, scenario)
    _override_pads(plant, scene_graph, model_instance, scenario.model)
    _hydroelastic_pads(plant, scene_graph, model_instance, scenario)
    sea = None
    if scenario.actuators.model == "series_elastic":
        names = {scenario.model.name_map.get(m, m): m for m in HRP4_MOTORS}
        try:
            sea = add_series_elastic_drives(plant, model_instance, names, scenario.actuators)
        except ValueError as e:
            raise ScenarioError(f"scenario '{scenario.name}': field 'actuators.model': {e}"
                                ) from None
    surfaces = _add_environment(plant, scenario)
    plant.Finalize()
    control = None
    if sea is None:
        robot_plant, robot_instance, robot_sg = plant, model_instance, scene_graph
    else:
        # the controllers' model: the same robot with rigid drives, in a plant of its own
        sea.resolve_indices(plant)
        control, robot_plant, robot_instance, robot_sg = _control_plant(scenario)
    try:
        robot = Robot(robot_plant, robot_instance, scenario.model.name_map, robot_sg)
    except (ValueError, KeyError) as e:
        raise ScenarioError(f"scenario '{scenario.name}': field 'model': {e}") from None
    if sea is not None:
        _check_same_layout(plant, model_instance, robot_plant, robot_instance)
    x0 = initial_state(robot, scenario)
    if sea is not None:
        _check_gear_modes(plant, model_instance, sea, x0, scenario)
    q_init = robot.joint_positions(x0)  # the robot is the plant's only model with state
    dt = scenario.plant.time_step
    step = dt if c.impact_triggered_tick else None
    kp_stiff, kd_stiff = stiff_gains(robot, scenario)

    state = plant.get_state_output_port(model_instance)
    kinematics = builder.AddNamedSystem("kinematics", RobotKinematics(robot.plant))
    builder.Connect(state, kinematics.GetInputPort("state"))
    kin = kinematics.GetOutputPort("kinematics")
    if c.freeze_at_landing not in ("none", "unchained", "all"):
        raise ScenarioError(f"scenario '{scenario.name}': controller.freeze_at_landing must "
                            f"be 'none', 'unchained' or 'all', not '{c.freeze_at_landing}'")
    freeze = c.freeze_at_landing
    if method == "adaptive" and c.adaptive.select_unchained_at_landing and freeze == "none":
        freeze = "unchained"  # the adaptive trunk complies on its posture at the landing
    pd = builder.AddNamedSystem("pd_actuator", PdActuator.for_robot(robot))
    monitor = builder.AddNamedSystem(
        "impact_monitor",
        ImpactMonitor(robot, c.impact_force_threshold, dt, scene_graph.model_inspector(),
                      contact_plant=plant,
                      soles_support_until_landing=c.soles_support_until_landing,
                      freeze_at_landing=freeze),
    )
    if sea is None:
        builder.Connect(state, pd.GetInputPort("state"))
    else:
        motor_side = builder.AddNamedSystem("motor_side_state", MotorSideState(
            robot.plant.num_positions(), robot.plant.num_velocities(), robot.q_index,
            robot.v_index, sea))
        builder.Connect(state, motor_side.GetInputPort("state"))
        builder.Connect(plant.get_state_output_port(sea.instance),
                        motor_side.GetInputPort("rotor_state"))
        builder.Connect(motor_side.GetOutputPort("motor_side_state"), pd.GetInputPort("state"))
    builder.Connect(state, monitor.GetInputPort("state"))
    builder.Connect(plant.get_contact_results_output_port(), monitor.GetInputPort("contact_results"))
    detector = builder.AddNamedSystem(
        "fall_detector",
        FallDetector(robot, scenario.fall_detection, c.control_period,
                     scenario.environment.floor_height, c.impact_force_threshold),
    )
    builder.Connect(kin, detector.GetInputPort("kinematics"))
    builder.Connect(monitor.GetOutputPort("contact_forces"), detector.GetInputPort("contact_forces"))
    if c.soles_support_until_landing:
        builder.Connect(detector.GetOutputPort("fall_state"), monitor.GetInputPort("fall_state"))

    # the pre-impact stage (paper IV-C) gives the nominal references, or the initial posture
    landing = preimpact = None
    if has_preimpact_stage(scenario):
        landing = builder.AddNamedSystem("landing_search", LandingPointSearch(
            plant, surfaces, load_arm_workspace(), front=c.reshaping.front,
            model_instance=model_instance, ground_height=scenario.environment.floor_height,
            frame_names={k: robot.model_name(v)
                         for k, v in {**DEFAULT_FRAMES, **{h: h for h in HANDS}}.items()},
            foot_points=robot.sole_points(), period=c.reshaping.landing_search_period,
            reach_speed=c.reshaping.bip_reach_speed,
            landing_mask=([not n.endswith("sole") for n in robot.contact_force_names]
                          if c.reshaping.landing_plan_fixed_at_landing else None),
            contact_threshold=c.impact_force_threshold))
        builder.Connect(kin, landing.GetInputPort("kinematics"))
        builder.Connect(detector.GetOutputPort("fall_state"), landing.GetInputPort("fall_state"))
        if c.reshaping.landing_plan_fixed_at_landing:
            builder.Connect(monitor.GetOutputPort("contact_forces"),
                            landing.GetInputPort("contact_forces"))
        reshaper = _make_reshaper(robot, scenario, q_init, surfaces, kp_stiff, kd_stiff)
        try:
            reshaper.set_geometry_pairs(scene_graph.model_inspector())
        except ValueError as e:
            raise ScenarioError(f"scenario '{scenario.name}': field "
                                f"'controller.reshaping.self_collision_pairs': {e}") from None
        preimpact = builder.AddNamedSystem("preimpact", PreImpactController(
            robot, reshaper, q_init, c.control_period, step))
        builder.Connect(kin, preimpact.GetInputPort("kinematics"))
        builder.Connect(monitor.GetOutputPort("impact_times"), preimpact.GetInputPort("impact_times"))
        builder.Connect(detector.GetOutputPort("fall_state"), preimpact.GetInputPort("fall_state"))
        builder.Connect(landing.GetOutputPort("landing_plan"), preimpact.GetInputPort("landing_plan"))
        builder.Connect(monitor.GetOutputPort("contact_forces"),
                        preimpact.GetInputPort("contact_forces"))
        builder.Connect(scene_graph.get_query_output_port(), preimpact.GetInputPort("query"))
        q_nominal = preimpact.GetOutputPort("q_nominal")
        v_nominal = preimpact.GetOutputPort("v_nominal")
    else:
        q_nominal = builder.AddNamedSystem("q_init", ConstantVectorSource(q_init)).get_output_port()
        v_nominal = builder.AddNamedSystem(
            "v_init", ConstantVectorSource(np.zeros(robot.nu))).get_output_port()

    # a feet-first flight (a drop): the soles placed for the touchdown, every method
    flight = None
    if c.flight.enabled:
        flight = builder.AddNamedSystem("flight", FlightController(
            robot, c.flight, q_init, kp_stiff, c.control_period, step,
            c.impact_force_threshold, dt, scenario.environment.floor_height))
        builder.Connect(monitor.GetOutputPort("impact_times"), flight.GetInputPort("impact_times"))
        builder.Connect(kin, flight.GetInputPort("kinematics"))
        builder.Connect(monitor.GetOutputPort("contact_forces"),
                        flight.GetInputPort("contact_forces"))
        builder.Connect(q_nominal, flight.GetInputPort("q_upstream"))
        builder.Connect(v_nominal, flight.GetInputPort("v_upstream"))
        q_nominal = flight.GetOutputPort("q_nominal")
        v_nominal = flight.GetOutputPort("v_nominal")

    # the post-impact stage (paper V): the method's gains; for adaptive, after a feet-first
    # landing, the stance controller (beyond the paper)
    gains = builder.AddNamedSystem("gains", _make_gains(robot, scenario, method))
    builder.Connect(monitor.GetOutputPort("impact_times"), gains.GetInputPort("impact_times"))
    stance = None
    if isinstance(gains, AdaptiveGains) and c.adaptive.stance.enabled:
        stance = builder.AddNamedSystem("stance", StanceController(
            robot, c.adaptive.stance, q_init, kp_stiff, kd_stiff, c.control_period, step,
            c.impact_force_threshold, scenario.environment.floor_height,
            contact_faces=contact_surfaces(scenario),
            wall_normal_z_max=c.reshaping.wall_normal_z_max))
        builder.Connect(monitor.GetOutputPort("impact_times"), stance.GetInputPort("impact_times"))
        builder.Connect(kin, stance.GetInputPort("kinematics"))
        builder.Connect(monitor.GetOutputPort("contact_forces"),
                        stance.GetInputPort("contact_forces"))
        builder.Connect(monitor.GetOutputPort("q_frozen"), stance.GetInputPort("q_frozen"))
        stance_mask = stance.GetOutputPort("stance")
    else:
        stance_mask = builder.AddNamedSystem(
            "no_stance", ConstantVectorSource(np.zeros(robot.nu))).get_output_port()
    if isinstance(gains, AdaptiveGains):
        builder.Connect(kin, gains.GetInputPort("kinematics"))
        builder.Connect(monitor.GetOutputPort("q_frozen"), gains.GetInputPort("q_frozen"))
        builder.Connect(monitor.GetOutputPort("contact_forces"), gains.GetInputPort("contact_forces"))
        builder.Connect(q_nominal, gains.GetInputPort("q_nominal"))
        builder.Connect(v_nominal, gains.GetInputPort("v_nominal"))
        builder.Connect(stance_mask, gains.GetInputPort("stance"))
    # the PD's command: frozen or nominal references, the method's gains, the stance's
    selector = builder.AddNamedSystem("command", CommandSelector(
        robot.nu, *((kp_stiff, kd_stiff) if stance is not None else (None, None)),
        recovery=isinstance(gains, AdaptiveGains)))
    builder.Connect(q_nominal, selector.GetInputPort("q_nominal"))
    builder.Connect(v_nominal, selector.GetInputPort("v_nominal"))
    builder.Connect(monitor.GetOutputPort("q_frozen"), selector.GetInputPort("q_frozen"))
    builder.Connect(gains.GetOutputPort("kp"), selector.GetInputPort("kp_method"))
    builder.Connect(gains.GetOutputPort("kd"), selector.GetInputPort("kd_method"))
    if stance is not None:
        builder.Connect(stance.GetOutputPort("q_stance"), selector.GetInputPort("q_override"))
        builder.Connect(stance.GetOutputPort("v_stance"), selector.GetInputPort("v_override"))
        builder.Connect(stance_mask, selector.GetInputPort("override"))
    if isinstance(gains, AdaptiveGains):
        builder.Connect(gains.GetOutputPort("q_recover"), selector.GetInputPort("q_recover"))
    for name in ("q_ref", "v_ref", "kp", "kd"):
        builder.Connect(selector.GetOutputPort(name), pd.GetInputPort(name))
    if sea is None:
        builder.Connect(pd.GetOutputPort("actuation"),
                        plant.get_actuation_input_port(model_instance))
    else:  # the motors drive the rotors; the link joints carry no actuator input
        builder.Connect(pd.GetOutputPort("actuation"), plant.get_actuation_input_port(sea.instance))
        idle = builder.AddNamedSystem("link_joints_unactuated",
                                      ConstantVectorSource(np.zeros(robot.nu)))
        builder.Connect(idle.get_output_port(), plant.get_actuation_input_port(model_instance))
    if scenario.pushes:
        pushes = []
        for i, p in enumerate(scenario.pushes):
            try:
                body = robot.body(p.body)
            except ValueError as e:
                raise ScenarioError(
                    f"scenario '{scenario.name}': field 'pushes[{i}].body': {e}") from None
            pushes.append((body.index(), p.point, p.force, p.start, p.duration))
        pusher = builder.AddNamedSystem("pushes", Pushes(pushes))
        builder.Connect(pusher.GetOutputPort("spatial_forces"),
                        plant.get_applied_spatial_force_input_port())

    last_push_end = max((p.start + p.duration for p in scenario.pushes), default=0.0)
    rest = builder.AddNamedSystem("rest_detector", RestDetector(
        robot, scenario.stop_at_rest, c.control_period, last_push_end))
    builder.Connect(kin, rest.GetInputPort("kinematics"))
    builder.Connect(monitor.GetOutputPort("impact_times"), rest.GetInputPort("impact_times"))

    imu = builder.AddNamedSystem(
        "waist_imu",
        Accelerometer(robot.body(IMU_BODY), RigidTransform(IMU_OFFSET),
                      plant.gravity_field().gravity_vector()),
    )
    builder.Connect(plant.get_body_poses_output_port(), imu.get_body_poses_input_port())
    builder.Connect(
        plant.get_body_spatial_velocities_output_port(), imu.get_body_velocities_input_port()
    )
    builder.Connect(
        plant.get_body_spatial_accelerations_output_port(),
        imu.get_body_accelerations_input_port(),
    )

    loggers = {}

    def log(name, port):
        sink = LogVectorOutput(port, builder, dt)
        sink.set_name(f"log_{name}")
        loggers[name] = sink

    log("state", state)
    if sea is not None:
        log("rotor_state", plant.get_state_output_port(sea.instance))
    log("imu", imu.get_measurement_output_port())
    log("tau_unclipped", pd.GetOutputPort("tau_unclipped"))
    log("actuation", pd.GetOutputPort("actuation"))
    log("kp", selector.GetOutputPort("kp"))
    log("kd", selector.GetOutputPort("kd"))
    log("q_ref", selector.GetOutputPort("q_ref"))
    log("contact_forces", monitor.GetOutputPort("contact_forces"))
    log("impact_times", monitor.GetOutputPort("impact_times"))
    log("fall_state", detector.GetOutputPort("fall_state"))
    period = scenario.controller.control_period
    sink = LogVectorOutput(rest.GetOutputPort("rest_state"), builder, period)
    sink.set_name("log_rest_state")
    loggers["rest_state"] = sink
    if landing is not None:  # the plan is computed on demand: log it at the control rate
        sink = LogVectorOutput(landing.GetOutputPort("landing_vector"), builder, period)
        sink.set_name("log_landing")
        loggers["landing"] = sink
        if landing.HasOutputPort("landing_status"):
            sink = LogVectorOutput(landing.GetOutputPort("landing_status"), builder, period)
            sink.set_name("log_landing_status")
            loggers["landing_status"] = sink
        sink = LogVectorOutput(preimpact.GetOutputPort("preimpact_status"), builder, dt)
        sink.set_name("log_preimpact_status")
        loggers["preimpact_status"] = sink
    if flight is not None:
        sink = LogVectorOutput(flight.GetOutputPort("flight_status"), builder, dt)
        sink.set_name("log_flight_status")
        loggers["flight_status"] = sink
    if stance is not None:
        sink = LogVectorOutput(stance.GetOutputPort("stance_status"), builder, dt)
        sink.set_name("log_stance_status")
        loggers["stance_status"] = sink
    if isinstance(gains, AdaptiveGains):
        # at the plant step: impact-triggered ticks fall between control periods
        sink = LogVectorOutput(gains.GetOutputPort("qp_status"), builder, dt)
        sink.set_name("log_qp_status")
        loggers["qp_status"] = sink
        if gains.recovers:  # latched start times: the last row is all the metrics read
            sink = LogVectorOutput(gains.GetOutputPort("recovery_times"), builder, period)
            sink.set_name("log_recovery_times")
            loggers["recovery_times"] = sink

    visualizer = None
    if meshcat is not None:
        params = MeshcatVisualizerParams()
        params.role = Role.kIllustration
        params.publish_period = 1.0 / scenario.recording.frames_per_second
        visualizer = MeshcatVisualizer.AddToBuilder(builder, scene_graph, meshcat, params)
        rec = scenario.recording
        if rec.contact_forces:
            # arrows of the contact forces, recorded with the animation
            cparams = ContactVisualizerParams()
            cparams.publish_period = params.publish_period
            cparams.newtons_per_meter = rec.contact_newtons_per_meter
            ContactVisualizer.AddToBuilder(builder, plant, meshcat, cparams)
        # the camera framed on the robot's release point, turned clear of the boxes
        base = np.array([*scenario.initial.base_xy, scenario.environment.floor_height])
        camera = camera_position(base, rec.camera_offset, scenario.environment.boxes,
                                 rec.camera_clear_of_boxes)
        meshcat.SetCameraPose(camera, base + [0.0, 0.0, 0.6])
    diagram = builder.Build()
    diagram.set_name(f"fall_diagram[{scenario.name}:{method}]")
    return FallDiagram(
        diagram=diagram, plant=plant, scene_graph=scene_graph, robot=robot, gains=gains,
        monitor=monitor, pd=pd, loggers=loggers, scenario=scenario, method=method, x0=x0,
        surfaces=surfaces, detector=detector, rest=rest, preimpact=preimpact, stance=stance,
        flight=flight, meshcat=meshcat, visualizer=visualizer, drives=sea,
        control_diagram=control,
    )
