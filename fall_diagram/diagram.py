"""MakeFallDiagram: scenario -> one Drake Diagram (plant, PD actuator, controller, IMU, logs)."""

from __future__ import annotations

import dataclasses as dc

import numpy as np
from pydrake.geometry import (
    AddContactMaterial,
    Box,
    Meshcat,
    MeshcatVisualizer,
    MeshcatVisualizerParams,
    ProximityProperties,
    Role,
)
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.plant import (
    AddMultibodyPlant,
    CoulombFriction,
    MultibodyPlant,
)
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput, VectorLogSink
from pydrake.systems.sensors import Accelerometer

from fall_diagram.robot import IMU_BODY, IMU_OFFSET, SOLE_FRAMES, Robot, default_gains, make_parser
from fall_diagram.scenario import Scenario, ScenarioError, resolve_path
from fall_diagram.systems.gain_controllers import BaselineGainController, GainController
from fall_diagram.systems.impact_monitor import ImpactMonitor
from fall_diagram.systems.fall_detector import FallDetector
from fall_diagram.systems.pd_actuator import PdActuator
from fall_diagram.systems.pushes import Pushes
from fall_diagram.systems.rest_detector import RestDetector

GRAVITY = 9.81


@dc.dataclass
class FallDiagram:
    """The built diagram and handles to its parts (for simulation, logs and tests)."""

    diagram: Diagram
    plant: MultibodyPlant
    scene_graph: object
    robot: Robot
    controller: GainController
    monitor: ImpactMonitor
    pd: PdActuator
    loggers: dict[str, VectorLogSink]
    scenario: Scenario
    method: str
    x0: np.ndarray
    surfaces: list = dc.field(default_factory=list)
    detector: FallDetector | None = None
    rest: RestDetector | None = None
    meshcat: Meshcat | None = None
    visualizer: MeshcatVisualizer | None = None

    def set_initial_state(self, root_context) -> None:
        plant_context = self.plant.GetMyMutableContextFromRoot(root_context)
        self.plant.SetPositionsAndVelocities(plant_context, self.robot.model_instance, self.x0)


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


def _environment_properties(env, friction: float) -> ProximityProperties:
    props = ProximityProperties()
    AddContactMaterial(
        friction=CoulombFriction(friction, friction),
        point_stiffness=env.floor_stiffness,
        properties=props,
    )
    # SAP's linear dissipation; Drake combines a pair's stiffnesses in series and adds their
    # relaxation times, so the robot's pads set the contact's compliance on a stiff floor.
    props.AddProperty("material", "relaxation_time", env.floor_relaxation_time)
    return props


def _add_environment(plant: MultibodyPlant, scenario: Scenario) -> list:
    """The floor and the scenario's boxes, welded to the world; returns the landing
    surfaces (the paper's map of planar surfaces, IV step 2)."""
    from fall_diagram.landing import Surface, box_surfaces

    env = scenario.environment
    props = _environment_properties(env, env.floor_friction)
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
    h = env.floor_half_size
    surfaces = [Surface.from_rectangle(
        "floor", [0.0, 0.0, env.floor_height], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], 2 * h, 2 * h,
        env.floor_friction)]
    for box in env.boxes:
        X_WB = RigidTransform(RollPitchYaw(box.rpy), box.center)
        shape = Box(*box.size)
        plant.RegisterCollisionGeometry(plant.world_body(), X_WB, shape, f"env/{box.name}",
                                        _environment_properties(env, box.friction))
        plant.RegisterVisualGeometry(plant.world_body(), X_WB, shape,
                                     f"env/{box.name}_visual", np.array(box.color))
        if box.landing_faces:
            surfaces += box_surfaces(box.name, X_WB, box.size, box.friction,
                                     faces=tuple(box.landing_faces))
    return surfaces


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


def _make_reshaper(robot: Robot, scenario: Scenario, q_init: np.ndarray, surfaces):
    """The pre-impact stage, when the scenario detects falls and reshapes."""
    from fall_diagram.reshaping import Reshaper
    from fall_diagram.systems.adaptive_controller import body_contact_points

    c = scenario.controller
    if not (scenario.fall_detection.enabled and c.reshaping.enabled):
        return None
    soles = {k: body_contact_points(robot, k) for k, b in enumerate(robot.impact_bodies)
             if b.name.endswith("sole")}
    kp, kd = stiff_gains(robot, scenario)
    return Reshaper(robot, c.reshaping, q_init, c.control_period, soles, surfaces,
                    c.impact_force_threshold, kp, kd, scenario.environment.floor_height)


def _make_controller(robot: Robot, scenario: Scenario, method: str, q_init: np.ndarray,
                     reshaper=None):
    c = scenario.controller
    kp, kd = stiff_gains(robot, scenario)
    step = scenario.plant.time_step if c.impact_triggered_tick else None
    if method == "stiff":
        return BaselineGainController(robot, q_init, kp, kd, kp, kd, "all", c.control_period,
                                      None, reshaper)
    if method == "zero":
        zeros = np.zeros(robot.nu)
        return BaselineGainController(
            robot, q_init, kp, kd, zeros, zeros, c.zero.scope, c.control_period, step, reshaper
        )
    if method == "oneshot":
        o = c.oneshot
        try:
            kp_low = robot.motor_vector(o.kp, kp * o.kp_scale, what="joint in controller.oneshot.kp")
            kd_low = robot.motor_vector(o.kd, kd * o.kd_scale, what="joint in controller.oneshot.kd")
        except KeyError as e:
            raise ScenarioError(f"scenario '{scenario.name}': {e.args[0]}") from None
        return BaselineGainController(
            robot, q_init, kp, kd, kp_low, kd_low, o.scope, c.control_period, step, reshaper
        )
    if method == "adaptive":
        from fall_diagram.systems.adaptive_controller import AdaptiveGainController

        return AdaptiveGainController(robot, q_init, kp, kd, c, scenario, reshaper)
    raise ScenarioError(f"unknown method '{method}'")


def MakeFallDiagram(
    scenario: Scenario, *, method: str | None = None, meshcat: Meshcat | None = None
) -> FallDiagram:
    """Builds the fall diagram of a scenario; `method` overrides controller.method.

    With a `meshcat`, a MeshcatVisualizer is added (the caller starts the recording).
    """
    method = method or scenario.controller.method
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlant(scenario.plant, builder)
    plant.set_name("plant")
    model_instance = _add_robot(plant, scenario)
    surfaces = _add_environment(plant, scenario)
    plant.Finalize()
    try:
        robot = Robot(plant, model_instance, scenario.model.name_map, scene_graph)
    except (ValueError, KeyError) as e:
        raise ScenarioError(f"scenario '{scenario.name}': field 'model': {e}") from None
    x0 = initial_state(robot, scenario)
    q_init = robot.joint_positions(x0)  # the robot is the plant's only model with state
    dt = scenario.plant.time_step

    pd = builder.AddNamedSystem("pd_actuator", PdActuator.for_robot(robot))
    monitor = builder.AddNamedSystem(
        "impact_monitor",
        ImpactMonitor(robot, scenario.controller.impact_force_threshold, dt,
                      scene_graph.model_inspector()),
    )
    reshaper = _make_reshaper(robot, scenario, q_init, surfaces)
    controller = builder.AddNamedSystem(
        "controller", _make_controller(robot, scenario, method, q_init, reshaper)
    )
    state = plant.get_state_output_port(model_instance)
    builder.Connect(state, pd.GetInputPort("state"))
    builder.Connect(state, monitor.GetInputPort("state"))
    builder.Connect(state, controller.GetInputPort("state"))
    builder.Connect(plant.get_contact_results_output_port(), monitor.GetInputPort("contact_results"))
    for name in ("impact_times", "q_frozen", "contact_forces"):
        if controller.HasInputPort(name):
            builder.Connect(monitor.GetOutputPort(name), controller.GetInputPort(name))
    for name in ("q_ref", "v_ref", "kp", "kd"):
        builder.Connect(controller.GetOutputPort(name), pd.GetInputPort(name))
    builder.Connect(pd.GetOutputPort("actuation"), plant.get_actuation_input_port(model_instance))
    if scenario.pushes:
        try:
            pushes = [(robot.body(p.body).index(), p.point, p.force, p.start, p.duration)
                      for p in scenario.pushes]
        except ValueError as e:
            raise ScenarioError(f"scenario '{scenario.name}': field 'pushes': {e}") from None
        pusher = builder.AddNamedSystem("pushes", Pushes(pushes))
        builder.Connect(pusher.GetOutputPort("spatial_forces"),
                        plant.get_applied_spatial_force_input_port())
    detector = builder.AddNamedSystem(
        "fall_detector",
        FallDetector(robot, scenario.fall_detection, scenario.controller.control_period,
                     scenario.environment.floor_height,
                     scenario.controller.impact_force_threshold),
    )
    builder.Connect(state, detector.GetInputPort("state"))
    builder.Connect(monitor.GetOutputPort("contact_forces"), detector.GetInputPort("contact_forces"))
    landing = None
    if controller.HasInputPort("fall_state"):
        from fall_diagram.arm_workspace import load_arm_workspace
        from fall_diagram.landing import DEFAULT_FRAMES
        from fall_diagram.systems.landing_search import LandingPointSearch

        landing = builder.AddNamedSystem("landing_search", LandingPointSearch(
            plant, surfaces, load_arm_workspace(), front=scenario.controller.reshaping.front,
            model_instance=model_instance, ground_height=scenario.environment.floor_height,
            frame_names={k: robot.model_name(v) for k, v in DEFAULT_FRAMES.items()}))
        builder.Connect(state, landing.GetInputPort("state"))
        builder.Connect(detector.GetOutputPort("fall_state"), landing.GetInputPort("fall_state"))
        builder.Connect(detector.GetOutputPort("fall_state"), controller.GetInputPort("fall_state"))
        builder.Connect(landing.GetOutputPort("landing_plan"),
                        controller.GetInputPort("landing_plan"))
        builder.Connect(scene_graph.get_query_output_port(), controller.GetInputPort("query"))
        try:
            reshaper.set_geometry_pairs(scene_graph.model_inspector())
        except ValueError as e:
            raise ScenarioError(f"scenario '{scenario.name}': field "
                                f"'controller.reshaping.self_collision_pairs': {e}") from None

    last_push_end = max((p.start + p.duration for p in scenario.pushes), default=0.0)
    rest = builder.AddNamedSystem("rest_detector", RestDetector(
        robot, scenario.stop_at_rest, scenario.controller.control_period, last_push_end))
    builder.Connect(state, rest.GetInputPort("state"))
    builder.Connect(monitor.GetOutputPort("impact_times"), rest.GetInputPort("impact_times"))

    imu = builder.AddNamedSystem(
        "waist_imu",
        Accelerometer(robot.body(IMU_BODY), RigidTransform(IMU_OFFSET), [0.0, 0.0, -GRAVITY]),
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
    log("imu", imu.get_measurement_output_port())
    log("tau_unclipped", pd.GetOutputPort("tau_unclipped"))
    log("actuation", pd.GetOutputPort("actuation"))
    log("kp", controller.GetOutputPort("kp"))
    log("kd", controller.GetOutputPort("kd"))
    log("q_ref", controller.GetOutputPort("q_ref"))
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
        sink = LogVectorOutput(controller.GetOutputPort("preimpact_status"), builder, dt)
        sink.set_name("log_preimpact_status")
        loggers["preimpact_status"] = sink
    if controller.HasOutputPort("qp_status"):
        # at the plant step: impact-triggered ticks fall between control periods
        sink = LogVectorOutput(controller.GetOutputPort("qp_status"), builder, dt)
        sink.set_name("log_qp_status")
        loggers["qp_status"] = sink

    visualizer = None
    if meshcat is not None:
        params = MeshcatVisualizerParams()
        params.role = Role.kIllustration
        params.publish_period = 1.0 / scenario.recording.frames_per_second
        visualizer = MeshcatVisualizer.AddToBuilder(builder, scene_graph, meshcat, params)
    diagram = builder.Build()
    diagram.set_name(f"fall_diagram[{scenario.name}:{method}]")
    return FallDiagram(
        diagram=diagram, plant=plant, scene_graph=scene_graph, robot=robot,
        controller=controller, monitor=monitor, pd=pd, loggers=loggers, scenario=scenario,
        method=method, x0=x0, surfaces=surfaces, detector=detector, rest=rest, meshcat=meshcat,
        visualizer=visualizer,
    )
