"""After a feet-first landing: stand. A balance controller takes over once the impact is
absorbed (the adaptive method only; the paper leaves what follows the absorption open)."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import Value
from pydrake.systems.framework import EventStatus

from fall_diagram.config import StanceConfig
from fall_diagram.layouts import STANCE_STATUS
from fall_diagram.preimpact_qp import PreImpactQp
from fall_diagram.reshaping import torque_references
from fall_diagram.robot import Robot
from fall_diagram.support import convex_hull_2d
from fall_diagram.systems.ticks import TickedController
from fall_diagram.tasks import (
    CapturePointTask,
    ComTask,
    Plane,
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
    ``q_stance``, ``v_stance`` make the stiff PD give the QP's torque at the tick
    (``reshaping.torque_references``); ``stance`` is 1 for every motor while the stance
    runs (``CommandSelector`` then applies these references with the stiff gains). A new
    impact of a body other than a sole ends the stance for good (the robot is falling: the
    method's post-impact stage takes the new chain). A failed tick holds the last
    references and counts in ``stance_status`` (``layouts.STANCE_STATUS``).
    """

    def __init__(self, robot: Robot, config: StanceConfig, q_init: np.ndarray,
                 kp_stiff: np.ndarray, kd_stiff: np.ndarray, period: float,
                 impact_tick_step: float | None, contact_threshold: float,
                 floor_height: float):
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
        # [CoM height target, posture target (nu), posture at the start (nu)] fixed when the
        # stance starts
        self._target_index = self.DeclareDiscreteState(np.zeros(1 + 2 * nu))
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
        if not self.feet_first(impact_times, forces):
            if active:  # falling after all: the method's post-impact stage takes over
                discrete_state.get_mutable_vector(self._mask_index).SetFromVector(
                    np.zeros(self.robot.nu))
                discrete_state.get_mutable_vector(self._status_index).SetFromVector(
                    STANCE_STATUS.pack(status, active=0.0, ended=1.0))
            return
        kinematics = self._kinematics_port.Eval(context)
        if not kinematics.finite:
            return
        if not active:
            status = self._absorbed(status, t, float(np.min(impact_times[touched])),
                                    kinematics)
            if STANCE_STATUS.get(status, "active") < 0.5:
                discrete_state.get_mutable_vector(self._status_index).SetFromVector(status)
                return
            frozen = self._frozen_port.Eval(context)
            q_now = self.robot.joint_positions(kinematics.x)
            targets = np.concatenate([[kinematics.com()[2]],
                                      np.where(np.isnan(frozen), self.q_init, frozen), q_now])
            discrete_state.get_mutable_vector(self._q_index).SetFromVector(q_now)
            discrete_state.get_mutable_vector(self._target_index).SetFromVector(targets)
            discrete_state.get_mutable_vector(self._mask_index).SetFromVector(
                np.ones(self.robot.nu))
        else:
            targets = context.get_discrete_state(self._target_index).get_value()
        if self.config.mode == "stiffen":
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
        nu = self.robot.nu
        goal, start = targets[1:1 + nu], targets[1 + nu:]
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
        self.air_posture.set_target(robot.to_actuators(targets[1:1 + robot.nu]))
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
        self.com_z.set_target([0.0, 0.0, targets[0]])
        self.posture.set_target(robot.to_actuators(targets[1:1 + robot.nu]))
        tasks = [self.com_xy, self.com_z, self.torso, self.posture]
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
