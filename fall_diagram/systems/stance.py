"""After a feet-first landing: stand. A balance controller takes over once the impact is
absorbed (the adaptive method only; the paper leaves what follows the absorption open)."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import Value
from pydrake.systems.framework import EventStatus

from fall_diagram.config import StanceConfig
from fall_diagram.landing import on_touched_face, surface_touched
from fall_diagram.layouts import STANCE_STATUS
from fall_diagram.preimpact_qp import PreImpactQp
from fall_diagram.reshaping import torque_references
from fall_diagram.robot import Robot
from fall_diagram.support import convex_hull_2d
from fall_diagram.systems.ticks import TickedController
from fall_diagram.tasks import (
    CapturePointTask,
    ComTask,
    JointLimitDamperTask,
    Plane,
    PlaneClearanceDamperTask,
    PostureTask,
    RelativeDistanceTask,
    SurfacePositionTask,
    VectorOrientationTask,
)


class StanceController(TickedController):
    """Once a feet-first landing is absorbed, a whole-body balance QP for every motor.

    .. pydrake_system::

        name: StanceController
        input_ports:
        - impact_times
        - kinematics
        - contact_forces
        - q_frozen
        output_ports:
        - q_stance
        - v_stance
        - stance
        - stance_status

    Feet first: the impact bodies that have touched are soles only, and no other robot
    body (head, torso, pelvis, elbows...) touches anything. The stance starts
    ``absorb_time`` after the first impact (and, with ``absorbed_com_velocity``, once the
    CoM has stopped descending for ``absorbed_hold``). From then on every tick solves the
    stance QP (``PreImpactQp`` with all four corners of each loaded sole as contacts): the
    horizontal CoM by the capture-point law (``tasks.CapturePointTask``: a ZMP inside the
    loaded soles that drives the capture point to the centre of both soles), the CoM's
    height held where the stance started, the torso's z axis up, every joint lightly
    towards the posture frozen at the impact (the initial one for joints that did not
    impact), and a sole in the air down flat onto the floor (a landing on one foot). With
    no sole loaded (a bounce) the QP has no contacts and brings the posture back for the
    next touchdown.
    The lean (``config.lean``): after a landing whose hands are on a wall (or any obstacle,
    ``lean_surfaces``) while a sole still carries the robot and no other body touches,
    the same QP takes the whole body ``lean_absorb_time`` after the first hand's impact,
    with the loaded hands' points on their face as contacts beside the loaded soles:
    the CoM, the torso's orientation and the posture held where the lean started, the
    head's dampers against that face, and a sole in the air down flat onto the floor (one
    sole and a hand are a line the body turns about; two soles and a hand are a polygon).
    A knee's impact, the head touching anything, or the CoM more than
    ``lean_max_descent`` below where the lean started ends it (docs/method.md, "Phases").
    ``q_stance``, ``v_stance`` make the stiff PD give the QP's torque at the tick
    (``reshaping.torque_references``); ``stance`` is 1 for every motor while the stance
    runs, in a lean but for the arms of hands still on their way (``lean_wait_for_hands``);
    ``CommandSelector`` then applies these references with the stiff gains. A new impact
    of a body other than a sole (but for a lean's hands) ends the stance for good (the
    robot is falling: the method's post-impact stage takes the new chain). A failed tick
    holds the last references and counts in ``stance_status`` (``layouts.STANCE_STATUS``).
    """

    def __init__(self, robot: Robot, config: StanceConfig, q_init: np.ndarray,
                 kp_stiff: np.ndarray, kd_stiff: np.ndarray, period: float,
                 impact_tick_step: float | None, contact_threshold: float,
                 floor_height: float, contact_faces=(), wall_normal_z_max: float = 0.5):
        super().__init__(len(robot.impact_bodies), period, impact_tick_step)
        self.robot = robot
        self.config = c = config
        self.q_init = np.asarray(q_init, dtype=float).copy()
        self.kp = np.asarray(kp_stiff, dtype=float)
        self.kd = np.asarray(kd_stiff, dtype=float)
        self._threshold = float(contact_threshold)
        self._floor = float(floor_height)
        nu = robot.nu
        self._kinematics_port = self.DeclareAbstractInputPort("kinematics", Value[object]())
        self._forces_port = self.DeclareVectorInputPort(
            "contact_forces", len(robot.contact_force_names))
        self._frozen_port = self.DeclareVectorInputPort("q_frozen", nu)
        self._status_index = self.DeclareDiscreteState(STANCE_STATUS.defaults())
        self._q_index = self.DeclareDiscreteState(self.q_init)
        self._v_index = self.DeclareDiscreteState(np.zeros(nu))
        self._mask_index = self.DeclareDiscreteState(np.zeros(nu))
        # [CoM target (3), posture target (nu), posture at the start (nu), the torso's
        # orientation at the start (9, R_WT row by row), the CoM's height at the start]
        # set when the stance starts
        self._T_com, self._T_posture = slice(0, 3), slice(3, 3 + nu)
        self._T_start, self._T_torso = slice(3 + nu, 3 + 2 * nu), slice(3 + 2 * nu, 12 + 2 * nu)
        self._T_start_z = 12 + 2 * nu  # ... and the CoM's height at the start
        self._target_index = self.DeclareDiscreteState(np.zeros(13 + 2 * nu))
        self.DeclareStateOutputPort("q_stance", self._q_index)
        self.DeclareStateOutputPort("v_stance", self._v_index)
        self.DeclareStateOutputPort("stance", self._mask_index)
        self.DeclareStateOutputPort("stance_status", self._status_index)
        self.qp = PreImpactQp(robot.plant, c.qp, control_period=period)
        self._soles = [k for k, b in enumerate(robot.impact_bodies) if b.name.endswith("sole")]
        self._sole_points = {k: robot.contact_points(k) for k in self._soles}
        # per sole: its body frame and its corners in that frame (3 x n), resolved once
        self._sole_corners = {
            k: (robot.plant.GetFrameByName(pts[0].body_name, robot.model_instance),
                np.array([p.p_BC for p in pts], dtype=float).T)
            for k, pts in self._sole_points.items()}
        self._others = [k for k in range(len(robot.impact_bodies)) if k not in self._soles]
        # the lean: the hands, their contact points and frames; the faces a body can touch
        self._hands = [k for k, b in enumerate(robot.impact_bodies) if b.name.endswith("hand")]
        self._hand_points = {k: robot.contact_points(k) for k in self._hands}
        # the radius of each hand point's sphere (the points are the spheres' centres)
        self._hand_radii = {
            k: np.array([sp.radius for sp in robot.contact_spheres.get(
                robot.impact_bodies[k].name, [])], dtype=float) for k in self._hands}
        self._hand_frames = {
            k: robot.plant.GetFrameByName(pts[0].body_name, robot.model_instance)
            for k, pts in self._hand_points.items() if pts}
        self._faces = list(contact_faces)
        self._wall_nz = float(wall_normal_z_max)  # a face with |n_z| below it is a wall
        self._hand_motors = {k: [robot.motor(m) for m in robot.impact_bodies[k].motors]
                             for k in self._hands}
        self._head_force = list(robot.contact_force_names).index("head")
        self.lean_com = ComTask(np.zeros(3), name="lean_com", weight=c.com_weight,
                                kp=c.lean_com_kp, model_instances=[robot.model_instance])
        # the torso held as it was: its z axis (tilt) and its x axis (heading: a body on
        # one sole and a hand turns about the vertical)
        self.lean_torso = [
            VectorOrientationTask(robot.frame("torso"), axis, axis, name=f"lean_torso_{tag}",
                                  weight=c.torso_weight, kp=c.lean_torso_kp)
            for tag, axis in (("z", [0.0, 0.0, 1.0]), ("x", [1.0, 0.0, 0.0]))]
        # the head's stopping dampers against the face leant on (tasks.PlaneClearanceDamperTask,
        # one per head collision sphere of the model), as in the pre-impact stage
        head = dict(robot.guard_bodies)["head"].body_frame()
        self.lean_head_dampers = [
            PlaneClearanceDamperTask(
                head, sphere.p_BS, Plane.from_point_normal([0, 0, 0], [1, 0, 0]),
                radius=sphere.radius, interaction_distance=c.lean_head_interaction_distance,
                safety_distance=c.lean_head_safety_distance, name=f"lean_head_clearance_{i}",
                weight=c.lean_head_clearance_weight)
            for i, sphere in enumerate(robot.contact_spheres.get("head", []))
        ] if c.lean_head_clearance_weight > 0 else []
        # joints heading for a stop brake before it (the gain QP's damper; a hand still in
        # the air when the lean starts, an ankle under a body that leans on)
        self.lean_limit_damper = [JointLimitDamperTask(
            name="lean_joint_limit_damper", weight=c.lean_joint_limit_weight)] \
            if c.lean_joint_limit_weight > 0 else []
        # per sole: the world (x, y) of its centre at the last tick it was loaded (NaN
        # before), where a sole that lifts during the stance is put back
        self._sole_xy_index = self.DeclareDiscreteState(np.full(2 * len(self._soles), np.nan))
        self.com_xy = CapturePointTask(
            float(np.linalg.norm(robot.plant.gravity_field().gravity_vector())),
            gain=c.capture_point_gain, margin=c.zmp_margin, name="stance_capture_point",
            weight=c.com_weight)
        self.com_z = ComTask(np.zeros(3), axes=(2,), name="stance_com_z",
                             weight=c.com_weight, kp=c.com_height_kp)
        self.torso = VectorOrientationTask(robot.frame("torso"), [0.0, 0.0, 1.0],
                                           [0.0, 0.0, 1.0], name="stance_torso",
                                           weight=c.torso_weight, kp=c.torso_kp,
                                           pitch_kp=c.torso_pitch_kp)
        self.posture = PostureTask(robot.to_actuators(self.q_init), name="stance_posture",
                                   weight=c.posture_weight, kp=c.posture_kp)
        self.air_posture = PostureTask(robot.to_actuators(self.q_init),
                                       name="stance_air_posture",
                                       weight=c.airborne_posture_weight,
                                       kp=c.airborne_posture_kp)
        # a sole in the air comes down flat onto the floor (a landing on one foot)
        floor = Plane.from_point_normal([0.0, 0.0, floor_height], [0.0, 0.0, 1.0])
        world = robot.plant.world_frame()
        self.foot_down = {
            k: (RelativeDistanceTask(robot.frame(robot.impact_bodies[k].body),
                                     [0.0, 0.0, 0.0], floor, world, [0.0, 0.0, floor_height],
                                     floor, name=f"stance_{robot.impact_bodies[k].name}_down",
                                     weight=c.foot_weight, kp=c.foot_kp),
                VectorOrientationTask(robot.frame(robot.impact_bodies[k].body),
                                      [0.0, 0.0, 1.0], [0.0, 0.0, 1.0],
                                      name=f"stance_{robot.impact_bodies[k].name}_flat",
                                      weight=c.foot_weight, kp=c.foot_kp))
            for k in self._soles}
        self.foot_hold = {
            k: SurfacePositionTask(self._sole_corners[k][0], self._sole_corners[k][1].mean(axis=1),
                                   floor, name=f"stance_{robot.impact_bodies[k].name}_hold",
                                   weight=c.foot_weight, kp=c.foot_kp)
            for k in self._soles}
        self.DeclareInitializationPublishEvent(self._initialize)

    def _initialize(self, context) -> EventStatus:
        self.qp.reset()
        return EventStatus.Succeeded()

    def feet_first(self, impact_times: np.ndarray, forces: np.ndarray) -> bool:
        """Only soles have impacted, and no body but the impact bodies touches anything."""
        if any(impact_times[k] >= 0 for k in self._others):
            return False
        nb = len(self.robot.impact_bodies)
        return not np.any(forces[nb:] > self._threshold)

    def _hand_on_face(self, k: int, ctx):
        """Hand k's contact points with the normal of the face they touch, and that face if
        it is one to lean on (config.lean_surfaces), else None; ([], None) without a face
        in reach."""
        points = self._hand_points.get(k, [])
        if not points:
            return [], None
        X_WH = self._hand_frames[k].CalcPoseInWorld(ctx)
        centroid = X_WH.multiply(np.mean([p.p_BC for p in points], axis=0))
        face = surface_touched(self._faces, centroid)
        if face is None:
            return [], None
        n = np.asarray(face.normal_W, dtype=float)
        # only the spheres on the face (within lean_contact_gap): a contact the QP may push
        # on where the hand does not touch turns the wrist until it does
        gaps = np.array([float(n @ (X_WH.multiply(p.p_BC) - face.vertices_W[0]))
                         for p in points]) - self._hand_radii[k]
        points = [p for p, g in zip(points, gaps) if g < self.config.lean_contact_gap]
        if not points:
            return [], None
        placed = on_touched_face(points, X_WH, [face])
        if self.config.lean_surfaces == "walls":
            return placed, face if abs(n[2]) < self._wall_nz else None
        # "obstacles": any face but the floor (a horizontal face at the floor's height)
        floor = n[2] > 0.9 and float(face.vertices_W[0][2]) < self._floor + 0.01
        return placed, None if floor else face

    def _lean_mask(self, impact_times: np.ndarray, t: float) -> np.ndarray:
        """The motors the lean drives: all but the arms of hands that have not touched, or
        touched less than lean_absorb_time ago (config.lean_wait_for_hands)."""
        mask = np.ones(self.robot.nu)
        if self.config.lean_wait_for_hands:
            for k, motors in self._hand_motors.items():
                if impact_times[k] < 0 or t - impact_times[k] < self.config.lean_absorb_time - 1e-9:
                    mask[motors] = 0.0
        return mask

    def _lean_holds(self, impact_times: np.ndarray, forces: np.ndarray, com_z=None,
                    start_z=None) -> bool:
        """The lean goes on: no impact body but the soles and hands has touched (a knee
        down is a fall), the head touches nothing, and the CoM (com_z, when given) is no
        more than lean_max_descent below where the lean started (start_z). The trunk and
        the arms' links may rest on the obstacle; a sole may lift for a while."""
        c = self.config
        if not c.lean:
            return False
        if any(impact_times[k] >= 0 for k in self._others if k not in self._hands):
            return False
        if forces[self._head_force] > self._threshold:
            return False
        return com_z is None or com_z >= start_z - c.lean_max_descent

    def _leaning(self, impact_times: np.ndarray, forces: np.ndarray, ctx) -> bool:
        """A lean can start: it holds (``_lean_holds``), a hand has touched, a sole carries
        load and a loaded hand is on a face to lean on."""
        if not self._lean_holds(impact_times, forces):
            return False
        if not any(impact_times[k] >= 0 for k in self._hands):
            return False
        if not any(forces[k] > self._threshold for k in self._soles):
            return False
        x_T = self.robot.frame("torso").CalcPoseInWorld(ctx).rotation().matrix()[:, 0]
        for k in self._hands:
            if forces[k] <= self._threshold:
                continue
            face = self._hand_on_face(k, ctx)[1]
            # lean_front_only: the face in front of the torso (its normal against the
            # torso's forward axis): the arms push forward; a back to the wall, the hands
            # behind it, slides down (docs/tasks.md, "Walls")
            if face is not None and not (self.config.lean_front_only
                                         and float(face.normal_W @ x_T) >= 0.0):
                return True
        return False

    def tick(self, context, discrete_state, impact_times) -> None:
        status = context.get_discrete_state(self._status_index).get_value().copy()
        if STANCE_STATUS.get(status, "ended") > 0.5:
            return
        touched = impact_times >= 0
        if not touched.any():
            return
        t = context.get_time()
        forces = self._forces_port.Eval(context)
        active = STANCE_STATUS.get(status, "active") > 0.5
        lean = STANCE_STATUS.get(status, "lean") > 0.5
        feet = self.feet_first(impact_times, forces)
        kinematics = None
        if not feet:
            kinematics = self._kinematics_port.Eval(context)
            if active and lean:  # the lean goes on while it holds
                start_z = context.get_discrete_state(self._target_index).get_value()[
                    self._T_start_z]
                lean = kinematics.finite and self._lean_holds(
                    impact_times, forces, float(kinematics.com()[2]), float(start_z))
            else:  # a lean may start: hands on an obstacle, a sole loaded
                lean = (not active and kinematics.finite
                        and self._leaning(impact_times, forces, kinematics.context))
        if not feet and not lean:
            if active:  # falling after all: the method's post-impact stage takes over
                discrete_state.get_mutable_vector(self._mask_index).SetFromVector(
                    np.zeros(self.robot.nu))
                discrete_state.get_mutable_vector(self._status_index).SetFromVector(
                    STANCE_STATUS.pack(status, active=0.0, ended=1.0))
            return
        if kinematics is None:
            kinematics = self._kinematics_port.Eval(context)
        if not kinematics.finite:
            return
        if not active:
            if lean:
                t_hand = min(impact_times[k] for k in self._hands if impact_times[k] >= 0)
                if t - t_hand < self.config.lean_absorb_time - 1e-9:
                    return
                status = STANCE_STATUS.pack(status, active=1.0, started_at=t, lean=1.0)
            else:
                status = self._absorbed(status, t, float(np.min(impact_times[touched])),
                                        kinematics)
            if STANCE_STATUS.get(status, "active") < 0.5:
                discrete_state.get_mutable_vector(self._status_index).SetFromVector(status)
                return
            frozen = self._frozen_port.Eval(context)
            q_now = self.robot.joint_positions(kinematics.x)
            R_WT = self.robot.frame("torso").CalcPoseInWorld(
                kinematics.context).rotation().matrix()
            targets = np.concatenate([kinematics.com(),
                                      q_now if lean else
                                      np.where(np.isnan(frozen), self.q_init, frozen),
                                      q_now, R_WT.reshape(-1), [kinematics.com()[2]]])
            discrete_state.get_mutable_vector(self._q_index).SetFromVector(q_now)
            discrete_state.get_mutable_vector(self._target_index).SetFromVector(targets)
            discrete_state.get_mutable_vector(self._mask_index).SetFromVector(
                np.ones(self.robot.nu))
        else:
            targets = context.get_discrete_state(self._target_index).get_value()
        if lean:
            # a hand's arm joins the lean lean_absorb_time after its own impact; until then
            # the method has it (the pre-impact stage, then its impact's compliance)
            mask = self._lean_mask(impact_times, t)
            joined = (mask > 0.5) & (discrete_state.get_vector(self._mask_index).get_value()
                                     < 0.5)
            if active and joined.any():
                targets = targets.copy()
                targets[self._T_posture][joined] = self.robot.joint_positions(
                    kinematics.x)[joined]
                discrete_state.get_mutable_vector(self._target_index).SetFromVector(targets)
            discrete_state.get_mutable_vector(self._mask_index).SetFromVector(mask)
            refs, sol = self._lean(kinematics, forces, targets, context, discrete_state)
        elif self.config.mode == "stiffen":
            started = STANCE_STATUS.get(status, "started_at")
            refs, sol = self._stiffen(t - started, targets), None
        elif not any(forces[k] > self._threshold for k in self._soles):
            # in the air (the landing bounced): back to the landing posture, soles flat,
            # for the next touchdown
            refs, sol = self._airborne(kinematics, targets)
            status = STANCE_STATUS.pack(
                status, airborne_ticks=STANCE_STATUS.get(status, "airborne_ticks") + 1)
        else:
            refs, sol = self._balance(kinematics, forces, targets, context, discrete_state)
        status = STANCE_STATUS.pack(
            status, ticks=STANCE_STATUS.get(status, "ticks") + 1,
            tick_ms=sol.total_time * 1e3 if sol is not None else 0.0)
        if refs is None:
            # hold the last references, still
            status = STANCE_STATUS.pack(status,
                                        failures=STANCE_STATUS.get(status, "failures") + 1)
            refs = (discrete_state.get_vector(self._q_index).get_value().copy(),
                    np.zeros(self.robot.nu))
        discrete_state.get_mutable_vector(self._q_index).SetFromVector(refs[0])
        discrete_state.get_mutable_vector(self._v_index).SetFromVector(refs[1])
        discrete_state.get_mutable_vector(self._status_index).SetFromVector(status)

    def _absorbed(self, status, t: float, t_impact: float, kinematics) -> np.ndarray:
        """The status with `active` set once the impact's transient is over: absorb_time
        after the first impact (and, with absorbed_com_velocity, once the CoM has stopped
        descending for absorbed_hold)."""
        c = self.config
        if t - t_impact < c.absorb_time - 1e-9:
            return status
        if c.absorbed_com_velocity is not None:
            since = STANCE_STATUS.get(status, "absorbed_since")
            if kinematics.com_velocity()[2] > c.absorbed_com_velocity:
                since = t if since < 0 else since
            else:
                since = -1.0
            status = STANCE_STATUS.pack(status, absorbed_since=since)
            if not (since >= 0 and t - since >= c.absorbed_hold - 1e-9):
                return status
        return STANCE_STATUS.pack(status, active=1.0, started_at=t)

    def _stiffen(self, elapsed: float, targets: np.ndarray):
        """(q_ref, v_ref) of the "stiffen" mode: from the posture at the stance's start to
        the frozen one along a minimum-jerk path of return_time."""
        goal, start = targets[self._T_posture], targets[self._T_start]
        T = self.config.return_time
        s = min(max(elapsed / T, 0.0), 1.0)
        shape = 10 * s**3 - 15 * s**4 + 6 * s**5
        rate = (30 * s**2 - 60 * s**3 + 30 * s**4) / T if s < 1.0 else 0.0
        return start + shape * (goal - start), rate * (goal - start)

    def _airborne(self, kinematics, targets):
        """(q_ref, v_ref) of a tick with no sole loaded, or None; and the solution: the QP
        without contacts, the posture towards the one frozen at the impact, the torso up
        and both soles flat."""
        robot = self.robot
        self.air_posture.set_target(robot.to_actuators(targets[self._T_posture]))
        tasks = [self.torso, self.air_posture] + [self.foot_down[k][1] for k in self._soles]
        sol = self.qp.solve(kinematics.context, (), tasks)
        if not sol.success:
            return None, sol
        q = robot.joint_positions(kinematics.x)
        v = robot.joint_velocities(kinematics.x)
        return torque_references(robot, q, v, sol, self.kp, self.kd, self.period), sol

    def _balance(self, kinematics, forces, targets, context, discrete_state):
        """(q_ref, v_ref) of this tick's stance QP, or None when it failed; and its
        solution. Stores where the loaded soles stand (``foot_hold_xy``)."""
        robot = self.robot
        ctx = kinematics.context
        soles = [k for k in self._soles if forces[k] > self._threshold]
        # a loaded sole is a flat contact, all its corners: a foot on its edge is the one
        # the balance must lay flat, not a pivot to keep
        points = [p for k in soles for p in self._sole_points[k]]
        if not points:
            return None, None
        # the CoM target: the centre of both whole soles (the robot stands on both feet: a
        # foot in the air is coming down, a foot on its heels is about to lie flat)
        corners_W = {k: (frame.CalcPoseInWorld(ctx) @ corners).T
                     for k, (frame, corners) in self._sole_corners.items()}
        centre = np.concatenate(list(corners_W.values())).mean(axis=0)
        loaded = np.concatenate([corners_W[k] for k in soles])
        self.com_xy.set_support(convex_hull_2d(loaded[:, :2]), self._floor,
                                centre[:2])
        self.com_z.set_target([0.0, 0.0, targets[self._T_com][2]])
        self.posture.set_target(robot.to_actuators(targets[self._T_posture]))
        tasks = [self.com_xy, self.com_z, self.torso, self.posture]
        return self._solve_on(kinematics, points, tasks, forces, soles, corners_W, context,
                              discrete_state)

    def _lean(self, kinematics, forces, targets, context, discrete_state):
        """(q_ref, v_ref) of this tick's lean QP, or None when it failed; and its solution.
        Without a loaded hand on a face to lean on, the feet-first balance."""
        ctx = kinematics.context
        hands, face = [], None
        for k in self._hands:
            if forces[k] > self._threshold:
                placed, on = self._hand_on_face(k, ctx)
                if on is not None:
                    hands += placed
                    face = on if face is None else face
        if not hands:
            if not any(forces[k] > self._threshold for k in self._soles):
                # nothing loaded for a moment (a sole lifting, a hand bouncing): hold
                return (discrete_state.get_vector(self._q_index).get_value().copy(),
                        np.zeros(self.robot.nu)), None
            return self._balance(kinematics, forces, targets, context, discrete_state)
        soles = [k for k in self._soles if forces[k] > self._threshold]
        corners_W = {k: (frame.CalcPoseInWorld(ctx) @ corners).T
                     for k, (frame, corners) in self._sole_corners.items()}
        # the hands alone when both soles are off the floor for a moment
        points = [p for k in soles for p in self._sole_points[k]] + hands
        # the CoM target trails a body that is pushed off it: at most lean_com_reach from
        # the CoM, so that the task brakes a sliding body instead of lifting it back
        com = kinematics.com()
        reach = self.config.lean_com_reach
        target = np.clip(targets[self._T_com], com - reach, com + reach)
        if not np.array_equal(target, targets[self._T_com]):
            targets = targets.copy()
            targets[self._T_com] = target
            discrete_state.get_mutable_vector(self._target_index).SetFromVector(targets)
        self.lean_com.set_target(target)
        R_WT0 = targets[self._T_torso].reshape(3, 3)
        for task, axis in zip(self.lean_torso, (2, 0)):
            e = np.zeros(3)
            e[axis] = 1.0
            task.set_targets(e, R_WT0[:, axis])
        self.posture.set_target(self.robot.to_actuators(targets[self._T_posture]))
        plane = Plane.from_point_normal(face.vertices_W[0], face.normal_W)
        for damper in self.lean_head_dampers:
            damper.set_surface(plane)
        tasks = [self.lean_com, *self.lean_torso, self.posture, *self.lean_head_dampers,
                 *self.lean_limit_damper]
        return self._solve_on(kinematics, points, tasks, forces, soles, corners_W, context,
                              discrete_state)

    def _solve_on(self, kinematics, points, tasks, forces, soles, corners_W, context,
                  discrete_state):
        """The stance QP on these contacts and tasks, plus a sole in the air brought down
        (and held where it last stood); (q_ref, v_ref) or None, and the solution."""
        robot = self.robot
        ctx = kinematics.context
        held = context.get_discrete_state(self._sole_xy_index).get_value().copy()
        for i, k in enumerate(self._soles):
            if k in soles:
                held[2 * i:2 * i + 2] = corners_W[k].mean(axis=0)[:2]
                continue
            tasks += self.foot_down[k]
            if self.config.foot_hold_xy and np.all(np.isfinite(held[2 * i:2 * i + 2])):
                self.foot_hold[k].set_target(target_xy=held[2 * i:2 * i + 2])
                tasks.append(self.foot_hold[k])
        discrete_state.get_mutable_vector(self._sole_xy_index).SetFromVector(held)
        try:
            sol = self.qp.solve(ctx, points, tasks)
        except Exception:  # noqa: BLE001 - a failed tick must never stop the run
            return None, None
        if not sol.success:
            return None, sol
        q = robot.joint_positions(kinematics.x)
        v = robot.joint_velocities(kinematics.x)
        return torque_references(robot, q, v, sol, self.kp, self.kd, self.period), sol
