"""The adaptive-gains controller: the paper's section V QP solved every control tick."""
from __future__ import annotations

import numpy as np
from pydrake.common.value import Value
from pydrake.multibody.tree import JointActuatorIndex
from pydrake.systems.framework import EventStatus

from fall_diagram.config import GainQpConfig
from fall_diagram.gain_qp import GainQp
from fall_diagram.landing import on_touched_face
from fall_diagram.layouts import QP_STATUS
from fall_diagram.qp_core import ContactPoint
from fall_diagram.robot import Robot
from fall_diagram.systems.gain_controllers import CommandSelector, GainController
from fall_diagram.tasks import (
    JointLimitDamperTask,
    Plane,
    PlaneClearanceDamperTask,
    VectorOrientationTask,
)


class AdaptiveGains(GainController):
    """``GainController`` whose gains on the impacted chains come from the gain QP.

    .. pydrake_system::

        name: AdaptiveGains
        input_ports:
        - impact_times
        - kinematics
        - q_frozen
        - contact_forces
        - q_nominal
        - v_nominal
        - stance
        output_ports:
        - kp
        - kd
        - qp_status
        - q_recover
        - recovery_times

    Before any impact it is the stiff controller. From a body's impact on, the motors of its
    chain enter the selected set S: their references are frozen at the posture just before
    the impact (``CommandSelector``) and their K, B are the QP's decision variables every
    control tick (paper eqs. 10-15). Joints outside S keep the stiff gains. The QP's
    contacts are the predefined points (sole corners, knee and hand pads) of the impacted
    bodies that are touching now (normal force above ``contact_threshold``; none when the
    impacted chains have bounced off: the same QP without contacts); its posture
    task holds every joint at its reference (frozen on S, the nominal one elsewhere). A
    failed tick (infeasible, numerical trouble, a non-finite state) keeps the last
    successful gains of each selected motor, or the stiff gains for a motor that has none
    yet, and is counted in ``qp_status`` (``layouts.QP_STATUS``).

    Args:
        k_max, b_max: per-motor upper bounds of K and B.
        com_task: the QP's CoM task over the touching bodies (paper eq. 14).
        stiff_motors: motor names kept out of S (stiff gains) whatever touches.
        limit_damper: (weight, interaction distance, safety distance, "all" or
            "selected" joints) of the QP's joint-limit damper task
            (``tasks.JointLimitDamperTask``); weight 0: none.
        airborne_qp: with no touching contact point, solve the QP without contacts
            (True) or hold the last gains (False).
        torque_guard: between ticks, at every plant step (needs impact_tick_step), the
            held gains' PD torque on S is predicted one step ahead from the measured
            state and the acceleration over the last step; where it exceeds
            torque_guard x the motor's limit (or already does now), the QP solves at
            this step instead of at the next control tick (an event-triggered tick,
            counted in ``qp_status`` as ``guard_ticks``). None: off.
        pd_model_joints: the non-selected motors whose torque the QP takes as their
            stiff PD's (``GainQp.solve``'s pd_model, within the config's
            ``pd_model_band``) instead of free: "none", "unchained" (the motors on no
            chain, HRP-4's chest and neck) or "non_selected" (every motor outside S). A
            motor that the stance controller drives stays free. The joint-limit damper's
            "selected" joints then include them.
        select_unchained_at_landing: from the first impact of a body other than a sole
            on, the motors on no chain (HRP-4's chest and neck) are in S too, on their
            frozen posture (``q_frozen``: the diagram's ImpactMonitor freezes them at
            the landing, ``freeze_at_landing`` "unchained"); they recover with the
            touched bodies other than the soles, once their own speed is low too.
        head_dampers: (weight, interaction distance, safety distance) of the head's
            stopping dampers (``tasks.PlaneClearanceDamperTask``, one per head collision
            sphere) against the face of ``head_surfaces`` nearest in front of the sphere,
            when one is within the interaction distance; weight 0 (or no surfaces): none.
        recovery: (after, speed, ramp_time, body indices, com_speed) or None (off): a
            motor leaves S once every touched impact body whose chain holds it has
            touched ``after`` s ago or more, every motor of those chains moves slower
            than ``speed`` (rad/s) and the CoM slower than ``com_speed`` (m/s; None: no
            CoM condition); for it the PD torque then blends, over ``ramp_time`` (a smoothstep
            s), from the last QP gains on the frozen posture to the stiff gains on the
            posture it has at that tick: K = (1 - s) K0 + s K_stiff, B likewise, and the
            reference ``q_recover`` = ((1 - s) K0 q_frozen + s K_stiff q_start) / K, so
            that K (q_recover - q) is exactly the blend of the two springs. A recovered
            motor stays stiff on q_start to the end (a later impact on its chain does
            not release it). ``recovery_times``: each motor's start (-1: none).
    """

    def __init__(self, robot: Robot, kp_stiff, kd_stiff, qp_config: GainQpConfig,
                 period: float, impact_tick_step: float | None, contact_threshold: float,
                 k_max: np.ndarray, b_max: np.ndarray, com_task: bool,
                 torso_weight: float = 0.0, torso_kp: float = 50.0,
                 impact_window: float = 0.0, stiff_motors=(),
                 torque_guard: float | None = None, airborne_qp: bool = True,
                 limit_damper=(0.0, 0.2, 0.05, "all"), contact_surfaces=(),
                 pd_model_joints: str = "none", recovery=None,
                 select_unchained_at_landing: bool = False, head_dampers=(0.0, 0.4, 0.05),
                 head_surfaces=(), contact_hold: float = 0.0):
        super().__init__(robot, kp_stiff, kd_stiff, period, impact_tick_step, impact_window)
        self._guard = None if torque_guard is None or not impact_tick_step else float(
            torque_guard)
        self._h = float(impact_tick_step) if impact_tick_step else 0.0
        self._airborne_qp = bool(airborne_qp)
        self._stiff_motors = frozenset(robot.motor(m) for m in stiff_motors)
        self._qp_config = qp_config
        self._threshold = float(contact_threshold)
        self._contact_hold = float(contact_hold)
        self.k_max = np.asarray(k_max, dtype=float).copy()
        self.b_max = np.asarray(b_max, dtype=float).copy()
        self._com_task = bool(com_task)
        self._tasks = []
        if torso_weight > 0:
            self._tasks.append(VectorOrientationTask(
                robot.frame("torso"), [0.0, 0.0, 1.0], [0.0, 0.0, 1.0], name="torso_upright",
                weight=torso_weight, kp=torso_kp))
        self._damper = None
        if limit_damper[0] > 0:
            self._damper = JointLimitDamperTask(
                interaction_distance=limit_damper[1], safety_distance=limit_damper[2],
                weight=limit_damper[0])
            self._tasks.append(self._damper)
        self._damper_selected_only = len(limit_damper) > 3 and limit_damper[3] == "selected"
        self._head_dampers = []
        self._head_reach = float(head_dampers[1])
        self._head_frame = dict(robot.guard_bodies)["head"].body_frame()
        self._head_surfaces = list(head_surfaces)
        if head_dampers[0] > 0:
            self._head_dampers = [PlaneClearanceDamperTask(
                self._head_frame, sphere.p_BS,
                Plane.from_point_normal([0.0, 0.0, 0.0], [0, 0, 1.0]),  # set per tick
                radius=sphere.radius, interaction_distance=head_dampers[1],
                safety_distance=head_dampers[2], name=f"head_clearance_{i}",
                weight=head_dampers[0])
                for i, sphere in enumerate(robot.contact_spheres.get("head", []))]
        nu = robot.nu
        if pd_model_joints not in ("none", "unchained", "non_selected"):
            raise ValueError(f"unknown pd_model_joints {pd_model_joints!r}: use none, "
                             "unchained or non_selected")
        unchained = set(robot.unchained_motors())
        self._pd_mask = np.array([
            pd_model_joints == "non_selected"
            or (pd_model_joints == "unchained" and i in unchained) for i in range(nu)])
        self._kinematics_port = self.DeclareAbstractInputPort("kinematics", Value[object]())
        self._frozen_port = self.DeclareVectorInputPort("q_frozen", nu)
        self._forces_port = self.DeclareVectorInputPort(
            "contact_forces", len(robot.contact_force_names))
        self._q_nominal_port = self.DeclareVectorInputPort("q_nominal", nu)
        self._v_nominal_port = self.DeclareVectorInputPort("v_nominal", nu)
        self._stance_port = self.DeclareVectorInputPort("stance", nu)
        self._status_index = self.DeclareDiscreteState(QP_STATUS.defaults())
        # each selected motor's last successful gains (NaN: none yet)
        self._last_kp_index = self.DeclareDiscreteState(np.full(nu, np.nan))
        self._last_kd_index = self.DeclareDiscreteState(np.full(nu, np.nan))
        # and the change of those gains at that tick (0: none), for the curvature term
        self._dkp_index = self.DeclareDiscreteState(np.zeros(nu))
        self._dkd_index = self.DeclareDiscreteState(np.zeros(nu))
        # the last successful tick's joint accelerations (actuator order), for the hold rows
        self._qdd_index = self.DeclareDiscreteState(np.zeros(nu))
        # the last tick's time and joint velocities (actuator order; time < 0: none yet),
        # for the accelerations measured over a hold (GainQpConfig.hold_acceleration_gain)
        self._v_prev_index = self.DeclareDiscreteState(np.concatenate([[-1.0], np.zeros(nu)]))
        # the torque guard's previous step: time and motor velocities (time < 0: none yet),
        # and the selected motors of the last tick (1.0 where selected)
        self._v_step_index = self.DeclareDiscreteState(np.concatenate([[-1.0], np.zeros(nu)]))
        self._selected_index = self.DeclareDiscreteState(np.zeros(nu))
        # each impact body's last tick above the contact threshold (s; -1: none yet), for
        # the contact hold
        self._last_touch_index = self.DeclareDiscreteState(-np.ones(len(robot.impact_bodies)))
        self.DeclareStateOutputPort("qp_status", self._status_index)
        # the recovery after the absorption: each motor's start time (-1: none), posture at
        # the start, gains at the start, and the reference of this tick (NaN: none)
        self._recovery = None
        if recovery is not None:
            after, speed, ramp, bodies, com_speed = recovery
            self._recovery = (float(after), float(speed), float(ramp), frozenset(bodies),
                              None if com_speed is None else float(com_speed))
        self._rec_t_index = self.DeclareDiscreteState(np.full(nu, -1.0))
        self._rec_q_index = self.DeclareDiscreteState(np.full(nu, np.nan))
        self._rec_k_index = self.DeclareDiscreteState(np.zeros(nu))
        self._rec_b_index = self.DeclareDiscreteState(np.zeros(nu))
        self._q_recover_index = self.DeclareDiscreteState(np.full(nu, np.nan))
        self.DeclareStateOutputPort("q_recover", self._q_recover_index)
        self.DeclareStateOutputPort("recovery_times", self._rec_t_index)
        self._body_motors = [np.array(robot.chain_motors_of_bodies([k]), dtype=int)
                             for k in range(len(robot.impact_bodies))]
        self._unchained = (np.array(robot.unchained_motors(), dtype=int)
                           if select_unchained_at_landing else np.zeros(0, dtype=int))
        self._landing_bodies = np.array([k for k, b in enumerate(robot.impact_bodies)
                                         if not b.name.endswith("sole")], dtype=int)
        self._qps: dict[tuple[int, ...], GainQp] = {}  # one QP per selected set S
        self.contact_points = [robot.contact_points(k) for k in range(len(robot.impact_bodies))]
        # the environment's faces: a touching body's contact normal is its face's (none,
        # contact_normals "up": every normal is world up, the floor's)
        self._surfaces = list(contact_surfaces)
        self._impact_bodies = [robot.body(b.body) for b in robot.impact_bodies]
        # each actuator's velocity index (for the accelerations of the hold rows)
        self._act_v = np.array([robot.plant.get_joint_actuator(JointActuatorIndex(i)).joint()
                                .velocity_start() for i in range(nu)], dtype=int)
        # a new simulation starts from no warm start
        self.DeclareInitializationPublishEvent(self._initialize)

    def _chain_motors(self, touched) -> list[int]:
        """The motors the touched impact bodies select (with the unchained ones once a
        body other than a sole has touched, if they are selected at the landing)."""
        motors = set(self.robot.chain_motors_of_bodies(list(touched)))
        if len(self._unchained) and np.isin(touched, self._landing_bodies).any():
            motors.update(int(m) for m in self._unchained)
        return sorted(motors)

    @property
    def recovers(self) -> bool:
        """Whether the recovery after the absorption is on."""
        return self._recovery is not None

    def _initialize(self, context) -> EventStatus:
        for qp in self._qps.values():
            qp.reset()
        return EventStatus.Succeeded()

    def qp_for(self, selected: tuple[int, ...]) -> GainQp:
        """The gain QP of a selected set of motors (built on first use)."""
        qp = self._qps.get(selected)
        if qp is None:
            joints = [self.robot.model_name(self.robot.motors[i]) for i in selected]
            sel = np.array(selected, dtype=int)
            qp = GainQp(self.robot.plant, self._qp_config, control_period=self.period,
                        selected_joints=joints, k_max_S=self.k_max[sel],
                        b_max_S=self.b_max[sel])
            self._qps[selected] = qp
        return qp

    def kinematics(self, context):
        """The kinematics snapshot this tick's QP sees (the input port's)."""
        return self._kinematics_port.Eval(context)

    def _measured_accelerations(self, context, discrete_state, kinematics) -> np.ndarray:
        """|dv| / dt per actuator since the last tick (zeros at the first one); stores
        this tick's velocities for the next."""
        prev = context.get_discrete_state(self._v_prev_index).get_value()
        t = context.get_time()
        v = np.zeros(self.robot.nu)
        if kinematics.finite:
            v = kinematics.plant.GetVelocities(kinematics.context)[self._act_v]
        a = np.zeros(self.robot.nu)
        if prev[0] >= 0 and t > prev[0] and kinematics.finite:
            a = np.abs(v - prev[1:]) / (t - prev[0])
        discrete_state.get_mutable_vector(self._v_prev_index).SetFromVector(
            np.concatenate([[t], v]))
        return a

    def _motor_state(self, kinematics) -> tuple[np.ndarray, np.ndarray]:
        x = kinematics.x
        nq = self.robot.plant.num_positions()
        return x[self.robot.q_index], x[nq + self.robot.v_index]

    def wants_tick(self, context, discrete_state, impact_times) -> bool:
        """The torque guard (see the class docstring)."""
        if self._guard is None:
            return False
        sel = context.get_discrete_state(self._selected_index).get_value() > 0.5
        if not np.any(sel):  # nothing selected: nothing to guard (the ticks store v)
            return False
        kinematics = self.kinematics(context)
        if not kinematics.finite:
            return False
        q, v = self._motor_state(kinematics)
        t = context.get_time()
        prev = context.get_discrete_state(self._v_step_index).get_value()
        discrete_state.get_mutable_vector(self._v_step_index).SetFromVector(
            np.concatenate([[t], v]))
        if prev[0] < 0 or not t > prev[0]:
            return False
        state = context.get_discrete_state()
        kp = state.get_value(self._kp_index)[sel]
        kd = state.get_value(self._kd_index)[sel]
        q_ref = self._frozen_port.Eval(context)[sel]
        if not np.all(np.isfinite(q_ref)):
            return False
        # Drake's discrete step: v+ = v + h a, q+ = q + h v+ (a: as over the last step)
        v_next = v[sel] + (v[sel] - prev[1:][sel]) * (self._h / (t - prev[0]))
        e_next = q_ref - q[sel] - self._h * v_next
        limit = self._guard * self.robot.effort_limit[sel]
        now = np.abs(kp * (q_ref - q[sel]) - kd * v[sel])
        ahead = np.abs(kp * e_next - kd * v_next)
        if not np.any(np.maximum(now, ahead) > limit):
            return False
        status = discrete_state.get_vector(self._status_index).get_value()
        discrete_state.get_mutable_vector(self._status_index).SetFromVector(QP_STATUS.pack(
            status.copy(), guard_ticks=QP_STATUS.get(status, "guard_ticks") + 1))
        return True

    def gains(self, context, discrete_state, impact_times):
        """The QP's gains on S, then the recovery's blend on the motors that left it."""
        recovering = self._start_recovery(context, discrete_state, impact_times)
        kp, kd = self._qp_gains(context, discrete_state, impact_times, recovering)
        if not recovering.any():
            return kp, kd
        t0 = discrete_state.get_value(self._rec_t_index)
        q0 = discrete_state.get_value(self._rec_q_index)
        k0 = discrete_state.get_value(self._rec_k_index)
        b0 = discrete_state.get_value(self._rec_b_index)
        q_frozen = self._frozen_port.Eval(context)
        u = np.clip((context.get_time() - t0) / self._recovery[2], 0.0, 1.0)
        s = u * u * (3.0 - 2.0 * u)
        K = (1.0 - s) * k0 + s * self.kp_stiff
        B = (1.0 - s) * b0 + s * self.kd_stiff
        q_frozen = np.where(np.isnan(q_frozen), q0, q_frozen)
        with np.errstate(invalid="ignore", divide="ignore"):
            q_rec = np.where(K > 0, ((1.0 - s) * k0 * q_frozen + s * self.kp_stiff * q0) / K,
                             q0)
        kp = np.where(recovering, K, kp)
        kd = np.where(recovering, B, kd)
        discrete_state.get_mutable_vector(self._q_recover_index).SetFromVector(
            np.where(recovering, q_rec, np.nan))
        return kp, kd

    def _start_recovery(self, context, discrete_state, impact_times) -> np.ndarray:
        """Starts the recovery of the motors that qualify at this tick (see the class
        docstring); returns the mask of the motors recovering."""
        t0 = context.get_discrete_state(self._rec_t_index).get_value().copy()
        recovering = t0 >= 0
        if self._recovery is None:
            return recovering
        after, speed, _, bodies, com_speed = self._recovery
        touched = np.flatnonzero(impact_times >= 0)
        kinematics = self.kinematics(context)
        if not len(touched) or not kinematics.finite:
            return recovering
        if com_speed is not None and np.linalg.norm(kinematics.com_velocity()) >= com_speed:
            return recovering
        t = context.get_time()
        q, v = self._motor_state(kinematics)
        stance = self._stance_port.Eval(context) > 0.5
        ready = {int(k): (int(k) in bodies and t - impact_times[k] >= after - 1e-9
                          and np.all(np.abs(v[self._body_motors[k]]) < speed))
                 for k in touched}
        landed = [int(k) for k in touched if k in self._landing_bodies]
        trunk_still = bool(np.all(np.abs(v[self._unchained]) < speed))
        start = np.zeros(self.robot.nu, dtype=bool)
        for m in self._chain_motors(touched):
            if recovering[m] or stance[m] or m in self._stiff_motors:
                continue
            if m in self._unchained:  # the trunk: with the landed bodies, once still
                start[m] = trunk_still and all(ready[k] for k in landed)
            else:
                start[m] = all(ready[int(k)] for k in touched if m in self._body_motors[k])
        if not start.any():
            return recovering
        kp_now = context.get_discrete_state(self._kp_index).get_value()
        kd_now = context.get_discrete_state(self._kd_index).get_value()
        for index, values in ((self._rec_t_index, np.full(self.robot.nu, t)),
                              (self._rec_q_index, q), (self._rec_k_index, kp_now),
                              (self._rec_b_index, kd_now)):
            vector = discrete_state.get_mutable_vector(index)
            vector.SetFromVector(np.where(start, values, vector.get_value()))
        return recovering | start

    def _qp_gains(self, context, discrete_state, impact_times, recovering):
        robot = self.robot
        kp, kd = self.kp_stiff.copy(), self.kd_stiff.copy()
        measured = None
        if self._qp_config.hold_acceleration_gain is not None:
            measured = self._measured_accelerations(context, discrete_state,
                                                    self.kinematics(context))
        guarded = discrete_state.get_mutable_vector(self._selected_index)
        guarded.SetFromVector(np.zeros(robot.nu))
        if self._guard is not None:
            kin = self.kinematics(context)
            if kin.finite:
                discrete_state.get_mutable_vector(self._v_step_index).SetFromVector(
                    np.concatenate([[context.get_time()], self._motor_state(kin)[1]]))
        forces = self._forces_port.Eval(context)
        last_touch = discrete_state.get_mutable_vector(self._last_touch_index)
        if self._contact_hold > 0:  # only the hold reads it
            above = forces[: len(last_touch.get_value())] > self._threshold
            last_touch.SetFromVector(np.where(above, context.get_time(),
                                              last_touch.get_value()))
        touched = np.flatnonzero(impact_times >= 0)
        if len(touched) == 0:
            return kp, kd
        # (from the update buffer: the torque guard may have counted this tick)
        status = discrete_state.get_vector(self._status_index).get_value().copy()
        last_kp = context.get_discrete_state(self._last_kp_index).get_value().copy()
        last_kd = context.get_discrete_state(self._last_kd_index).get_value().copy()
        kinematics = self.kinematics(context)
        q_ref, v_ref = CommandSelector.select(
            self._q_nominal_port.Eval(context), self._v_nominal_port.Eval(context),
            self._frozen_port.Eval(context))
        selected = tuple(m for m in self._chain_motors(touched)
                         if m not in self._stiff_motors and not recovering[m])
        if recovering.any():  # the posture task's references: the recovery's
            q_ref, v_ref = CommandSelector.recovered(
                q_ref, v_ref, context.get_discrete_state(self._q_recover_index).get_value())
        if not selected:
            return kp, kd
        sel = np.array(selected, dtype=int)
        stance = self._stance_port.Eval(context) > 0.5
        if np.all(stance[sel]):
            return kp, kd  # the stance controller drives them (CommandSelector)
        # a body in contact at this tick, or within contact_hold of its last tick above the
        # threshold (a pad that bounces off for a tick or two stays in the QP's contacts)
        t_now = context.get_time()
        held = last_touch.get_value()
        in_contact = [k for k in touched if forces[k] > self._threshold
                      or (self._contact_hold > 0 and held[k] >= 0
                          and t_now - held[k] <= self._contact_hold + 1e-9)]
        modelled = self._pd_mask & ~stance
        modelled[sel] = False
        pd_model = None
        if modelled.any():
            pd_model = (robot.to_actuators(np.where(modelled, self.kp_stiff, np.nan)),
                        robot.to_actuators(np.where(modelled, self.kd_stiff, np.nan)))
        if self._damper is not None and self._damper_selected_only:
            self._damper.set_joints(self._act_v[np.union1d(sel, np.flatnonzero(modelled))])
        mask = np.zeros(robot.nu)
        mask[sel] = 1.0
        guarded.SetFromVector(mask)
        points = self.touching_points(kinematics.context, in_contact)
        solution = None
        airborne = not points  # the chains bounced off: no contact for the QP
        # the gains' last change, for the curvature term (GainQpConfig.gain_trend_weight)
        dkp = context.get_discrete_state(self._dkp_index).get_value().copy()
        dkd = context.get_discrete_state(self._dkd_index).get_value().copy()
        if kinematics.finite and (points or self._airborne_qp):  # else: hold, no failure
            prev = (last_kp[sel], last_kd[sel]) if np.isfinite(last_kp[sel]).all() else None
            qdd_prev = context.get_discrete_state(self._qdd_index).get_value()
            solution = self.qp_for(selected).solve(
                kinematics.context, points, robot.to_actuators(q_ref),
                robot.to_actuators(v_ref), robot.to_actuators(q_ref),
                self._com_target(kinematics, in_contact), gains_prev=prev,
                tasks=self._tasks + self._active_head_dampers(kinematics.context),
                hold=(self.hold_after(context.get_time(), impact_times), qdd_prev, measured,
                      self._h or None), pd_model=pd_model,
                gains_trend=(dkp[sel], dkd[sel], self._trend_scale(t_now, impact_times, sel)),
                rate_window=self._in_window(t_now, impact_times, sel,
                                            self._qp_config.gain_rate_window))
        ok = solution is not None and solution.success
        if ok:  # K, B >= 0 hold to the solver's tolerance: clip its -1e-10s
            new_kp = np.maximum(solution.K_S, 0.0)
            new_kd = np.maximum(solution.B_S, 0.0)
            known = np.isfinite(last_kp[sel])  # (a joint's first tick in S: no change)
            dkp[sel] = np.where(known, new_kp - last_kp[sel], 0.0)
            dkd[sel] = np.where(known, new_kd - last_kd[sel], 0.0)
            last_kp[sel] = new_kp
            last_kd[sel] = new_kd
            discrete_state.get_mutable_vector(self._qdd_index).SetFromVector(
                solution.qdd[self._act_v])
        elif not (airborne and not self._airborne_qp):
            status = QP_STATUS.pack(status, failures=QP_STATUS.get(status, "failures") + 1)
        if not ok:  # the gains are held: their last change is none
            dkp[sel], dkd[sel] = 0.0, 0.0
        discrete_state.get_mutable_vector(self._dkp_index).SetFromVector(dkp)
        discrete_state.get_mutable_vector(self._dkd_index).SetFromVector(dkd)
        # selected motors: this tick's gains, else the last feasible ones, else stiff
        have = sel[np.isfinite(last_kp[sel])]
        kp[have], kd[have] = last_kp[have], last_kd[have]
        status = QP_STATUS.pack(
            status, active=1.0,
            success=1.0 if ok else (-1.0 if airborne and not self._airborne_qp else 0.0),
            ticks=QP_STATUS.get(status, "ticks") + 1, num_selected=len(selected),
            num_contacts=len(points))
        if solution is not None:
            status = QP_STATUS.pack(
                status, solve_ms=solution.solve_time * 1e3,
                update_ms=solution.update_time * 1e3, tick_ms=solution.total_time * 1e3,
                iterations=solution.iterations if solution.iterations is not None else -1,
                program_built=1.0 if solution.program_built else 0.0,
                dynamics_ms=solution.dynamics_time * 1e3)
        else:
            status = QP_STATUS.pack(status, solve_ms=0.0, update_ms=0.0, tick_ms=0.0)
        discrete_state.get_mutable_vector(self._status_index).SetFromVector(status)
        discrete_state.get_mutable_vector(self._last_kp_index).SetFromVector(last_kp)
        discrete_state.get_mutable_vector(self._last_kd_index).SetFromVector(last_kd)
        return kp, kd

    def _trend_scale(self, t: float, impact_times: np.ndarray, sel: np.ndarray):
        """1 for the selected motors within GainQpConfig.gain_trend_window of the first
        impact of a body that selects them (the unchained ones: of the landing), else 0;
        None when the window is off."""
        return self._in_window(t, impact_times, sel, self._qp_config.gain_trend_window)

    def _in_window(self, t: float, impact_times: np.ndarray, sel: np.ndarray,
                   window: float | None):
        """1 for the selected motors within `window` (s) of the first impact of a body
        that selects them (the unchained ones: of the landing), else 0; None when the
        window is None. With the config's gain_rate_window_feet_first, only the soles
        that touched before any other impact body open it (for their chains' motors)."""
        if window is None:
            return None
        first = np.full(self.robot.nu, np.inf)
        touched = np.flatnonzero(impact_times >= 0)
        landed = impact_times[self._landing_bodies]
        landed = landed[landed >= 0]
        feet_first = self._qp_config.gain_rate_window_feet_first
        if feet_first:
            landing = landed.min() if len(landed) else np.inf
            touched = [k for k in touched
                       if k not in self._landing_bodies and impact_times[k] < landing]
        for k in touched:
            m = self._body_motors[k]
            first[m] = np.minimum(first[m], impact_times[k])
        if len(self._unchained) and len(landed) and not feet_first:
            first[self._unchained] = np.minimum(first[self._unchained], landed.min())
        age = t - first[sel]  # inf where no body that opens the window selects the motor
        return (np.isfinite(age) & (age < window)).astype(float)

    def touching_points(self, ctx, in_contact: list[int]) -> list[ContactPoint]:
        """The contact points of the touching impact bodies, each body's with the normal of
        the face it is on (`landing.surface_touched` at the centroid of its points; world
        up where no face is within reach)."""
        points = []
        for k in in_contact:
            mine = self.contact_points[k]
            if not self._surfaces or not mine:
                points += mine
                continue
            points += on_touched_face(mine, self._impact_bodies[k].EvalPoseInWorld(ctx),
                                      self._surfaces)
        return points

    def _active_head_dampers(self, ctx) -> list:
        """The head dampers whose sphere is within reach in front of a face (its centre
        on the face's free side, projecting inside the face's polygon), each set to the
        nearest such face's plane."""
        if not self._head_dampers or not self._head_surfaces:
            return []
        X = self._head_frame.CalcPoseInWorld(ctx)
        out = []
        for damper in self._head_dampers:
            p_W = X.multiply(damper.p_B)
            best, best_d = None, self._head_reach + damper.radius
            for face in self._head_surfaces:
                d = face.signed_distance_to_plane(p_W)
                if 0.0 < d < best_d and face.contains(p_W):
                    best, best_d = face, d
            if best is not None:
                damper.set_surface(Plane.from_point_normal(best.vertices_W[0], best.normal_W))
                out.append(damper)
        return out

    def _com_target(self, kinematics, in_contact: list[int]):
        """CoM set-point (paper eq. 14's CoM task): horizontally over the centre of the
        touching impact bodies (the support), vertically where it is now, so that on z
        only the task's damping acts (it asks the QP to stop the CoM's fall, not to lift
        it). None (no CoM task) when the scenario turns it off."""
        if not self._com_task or not in_contact:
            return None
        ctx = kinematics.context
        p_support = np.mean([
            self.robot.body(self.robot.impact_bodies[k].body).EvalPoseInWorld(ctx).translation()
            for k in in_contact], axis=0)
        return np.array([p_support[0], p_support[1], kinematics.com()[2]])


def first_failure_time(t, failures) -> float | None:
    """The time of the first logged sample whose failure counter is above zero (a QP's
    first failed tick), or None: the tick a user looks at first."""
    if t is None or not len(failures):
        return None
    failed = np.flatnonzero(np.asarray(failures) > 0)
    return float(np.asarray(t)[failed[0]]) if len(failed) else None


def qp_status_metrics(logs: dict[str, np.ndarray]) -> dict:
    """QP metrics from the logged qp_status (one row per plant step)."""
    s = logs["qp_status"]
    ticks = QP_STATUS.get(s, "ticks")
    new_tick = np.flatnonzero(np.diff(np.concatenate([[0.0], ticks])) > 0)
    rows = s[new_tick]
    solved = rows[QP_STATUS.get(rows, "success") == 1]
    m = {
        "qp_ticks": int(ticks[-1]) if len(ticks) else 0,
        "qp_failures": int(QP_STATUS.get(s[-1], "failures")) if len(s) else 0,
        "qp_first_failure_s": first_failure_time(logs.get("t_qp_status"),
                                                 QP_STATUS.get(s, "failures")),
        "qp_guard_ticks": int(QP_STATUS.get(s[-1], "guard_ticks")) if len(s) else 0,
    }

    def stats(name: str, data: np.ndarray) -> None:
        m[f"{name}_median"] = float(np.median(data)) if len(data) else None
        m[f"{name}_p99"] = float(np.percentile(data, 99)) if len(data) else None

    for field in ("solve_ms", "update_ms", "dynamics_ms", "tick_ms"):
        stats(f"qp_{field}", QP_STATUS.get(solved, field))
    m["qp_programs_built"] = int(QP_STATUS.get(rows, "program_built").sum()) if len(rows) else 0
    return m
