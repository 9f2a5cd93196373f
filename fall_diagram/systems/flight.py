"""A feet-first flight (a drop): place the soles for the touchdown, for every method."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import Value
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import BasicVector, EventStatus

from fall_diagram.config import FlightConfig
from fall_diagram.layouts import FLIGHT_STATUS
from fall_diagram.preimpact_qp import PreImpactQp
from fall_diagram.robot import Robot
from fall_diagram.systems.ticks import TickedController
from fall_diagram.tasks import ComRelativePositionTask, PostureTask, VectorOrientationTask


class FlightController(TickedController):
    """While the robot falls feet first through the air, a contactless whole-body QP puts
    the soles where it can stand on them at touchdown.

    .. pydrake_system::

        name: FlightController
        input_ports:
        - impact_times
        - kinematics
        - contact_forces
        - q_upstream
        - v_upstream
        output_ports:
        - q_nominal
        - v_nominal
        - flight_status

    In flight (nothing has touched anything since the start, the CoM descends faster
    than ``min_descent_speed`` and, when it starts, the waist is within ``max_tilt`` of
    upright) each tick solves ``PreImpactQp`` without contacts. Tasks:
    each sole's centre at an offset from the CoM, the offset it has in the initial posture
    with the waist upright (turned by the waist's yaw), shifted horizontally by
    ``capture_point_gain * v / (omega + V / h)``, so that the soles land level, under the
    capture point the robot will have just after the touchdown (v: the CoM's horizontal
    velocity, constant in flight; h: the CoM's height over the soles in that posture;
    omega = sqrt(g / h); V: the vertical touchdown speed, predicted from the soles' height).
    Why V / h: the touchdown's impulse (m V, 170 N s for a 1 m drop) goes from the feet
    through the CoM; with the feet dx ahead of the CoM it also takes m V dx / h of
    horizontal momentum, so the capture point after the impact is
    c + (v - V dx / h) / omega, which is over the feet for dx = v / (omega + V / h): a
    third to a half of the linear pendulum's v / omega for 0.3-1.5 m drops. Each
    sole's z axis up; every joint lightly towards the upstream posture. In the air the
    CoM's acceleration is gravity whatever the joints do, and the QP's floating-base rows
    carry the conservation of angular momentum: a tilted body stays tilted, and the legs
    swing under the CoM. The references follow the tick's plan until the next tick,
    q_ref(t) = q_k + tau/Kp + v_k dt + qdd dt^2 / 2 and v_ref(t) = v_k + qdd dt, so that
    along the plan the stiff PD gives the QP's torque tau: with a held reference, the PD's
    Kp v dt would brake every moving joint (in the air the torques the QP asks for are a
    few N m, less than that error). Before a flight the outputs are the upstream
    references (the pre-impact stage's, or the initial posture), unchanged (direct
    feedthrough). When a flight ends (the first impact's tick, or the CoM no longer
    descending) the upstream references take over with the flight's last offset from them,
    q_up + (q_plan(t_end) - q_up(t_end)), v_up: the chains that have not touched keep the
    posture the flight gave them instead of jumping back (a waist bent 0.33 rad to swing
    the feet forward would otherwise be pulled back at the torque limit for the whole
    landing; the touched chains hold their frozen posture anyway, paper V). A failed tick
    holds the last references.

    A drop released upright at rest already has its soles at their targets: the flight QP
    then asks for no motion, and the paper's drop is unchanged.
    """

    def __init__(self, robot: Robot, config: FlightConfig, q_init: np.ndarray,
                 kp_stiff: np.ndarray, period: float,
                 impact_tick_step: float | None, contact_threshold: float,
                 plant_step: float, floor_height: float):
        super().__init__(len(robot.impact_bodies), period, impact_tick_step)
        # a tick at t_k reads the plant state of t_k + plant_step, the state the PD first
        # acts on with the tick's output: the plan starts there
        self._plant_step = float(plant_step)
        self._floor = float(floor_height)
        self.robot = robot
        self.config = c = config
        self.kp = np.asarray(kp_stiff, dtype=float)
        self._threshold = float(contact_threshold)
        nu = robot.nu
        self._kinematics_port = self.DeclareAbstractInputPort("kinematics", Value[object]())
        self._forces_port = self.DeclareVectorInputPort(
            "contact_forces", len(robot.contact_force_names))
        self._q_up = self.DeclareVectorInputPort("q_upstream", nu)
        self._v_up = self.DeclareVectorInputPort("v_upstream", nu)
        self._status_index = self.DeclareDiscreteState(FLIGHT_STATUS.defaults())
        # the plan of the last tick: [t_k, q_k + tau/Kp, v_k, qdd_k] (per motor)
        self._plan_index = self.DeclareDiscreteState(
            np.concatenate([[0.0], np.asarray(q_init, dtype=float), np.zeros(2 * nu)]))
        # after a flight: the flight's last reference minus the upstream one, per motor
        self._offset_index = self.DeclareDiscreteState(np.zeros(nu))
        self.DeclareVectorOutputPort("q_nominal", nu, self._calc_q)
        self.DeclareVectorOutputPort("v_nominal", nu, self._calc_v)
        self.DeclareStateOutputPort("flight_status", self._status_index)
        self.qp = PreImpactQp(robot.plant, c.qp, control_period=period)
        plant = robot.plant
        self._soles = [k for k, b in enumerate(robot.impact_bodies) if b.name.endswith("sole")]
        # the sole centres (the mean of each sole's corners, in its frame) and their offsets
        # from the CoM in the initial posture, the waist upright at the origin
        ctx = plant.CreateDefaultContext()
        q = plant.GetPositions(ctx)
        q[robot.q_index] = q_init
        plant.SetPositions(ctx, q)
        plant.SetFreeBodyPose(ctx, robot.root, RigidTransform())
        com = plant.CalcCenterOfMassPositionInWorld(ctx, [robot.model_instance])
        self._offsets = {}
        self._corners = {}  # per sole: (its frame, its corners in that frame, 3 x n)
        self.feet, self.flat = {}, {}
        for k in self._soles:
            body = robot.impact_bodies[k]
            frame = robot.frame(body.body)
            corners = np.array([p.p_BC for p in robot.contact_points(k)])
            self._corners[k] = (frame, corners.T)
            centre = corners.mean(axis=0)
            p_W = frame.CalcPoseInWorld(ctx) @ centre
            self._offsets[k] = p_W - com
            self.feet[k] = ComRelativePositionTask(
                frame, centre, self._offsets[k], model_instances=[robot.model_instance],
                name=f"flight_{body.name}", weight=c.foot_weight, kp=c.foot_kp)
            self.flat[k] = VectorOrientationTask(
                frame, [0.0, 0.0, 1.0], [0.0, 0.0, 1.0], name=f"flight_{body.name}_flat",
                weight=c.flat_weight, kp=c.flat_kp)
        self.height = max(-float(np.mean([self._offsets[k][2] for k in self._soles])), 0.05)
        self.gravity = float(np.linalg.norm(plant.gravity_field().gravity_vector()))
        self.omega = float(np.sqrt(self.gravity / self.height))
        self.posture = PostureTask(robot.to_actuators(q_init), name="flight_posture",
                                   weight=c.posture_weight, kp=c.posture_kp)
        self.DeclareInitializationPublishEvent(self._initialize)

    def _initialize(self, context) -> EventStatus:
        self.qp.reset()
        return EventStatus.Succeeded()

    def _active(self, context) -> bool:
        """The plan applies: from a flight tick to the tick that ends the flight (at most
        one plant step after an impact)."""
        status = context.get_discrete_state(self._status_index).get_value()
        return FLIGHT_STATUS.get(status, "active") > 0.5

    def _offset(self, context) -> np.ndarray:
        return context.get_discrete_state(self._offset_index).get_value()

    def _plan(self, context) -> tuple[np.ndarray, np.ndarray]:
        """(q_ref, v_ref) at the context's time along the last tick's plan."""
        nu = self.robot.nu
        plan = context.get_discrete_state(self._plan_index).get_value()
        dt = max(context.get_time() - plan[0], 0.0)
        q0, v0, a = plan[1:1 + nu], plan[1 + nu:1 + 2 * nu], plan[1 + 2 * nu:]
        return q0 + v0 * dt + 0.5 * a * dt * dt, v0 + a * dt

    def _calc_q(self, context, output: BasicVector) -> None:
        output.SetFromVector(self._plan(context)[0] if self._active(context)
                             else self._q_up.Eval(context) + self._offset(context))

    def _calc_v(self, context, output: BasicVector) -> None:
        output.SetFromVector(self._plan(context)[1] if self._active(context)
                             else self._v_up.Eval(context))

    def in_flight(self, kinematics, started: bool) -> bool:
        """(Nothing having touched yet:) the CoM descends faster than min_descent_speed
        and, to start, the waist is within max_tilt of upright (feet first). Once started
        the flight goes on to the touchdown: the waist's tilt changes as the legs swing,
        and dropping the placement mid-air would jump the references."""
        if kinematics.com_velocity()[2] >= -self.config.min_descent_speed:
            return False
        if started:
            return True
        R = kinematics.plant.EvalBodyPoseInWorld(kinematics.context,
                                                 self.robot.root).rotation().matrix()
        return bool(R[2, 2] > np.cos(self.config.max_tilt))

    def targets(self, kinematics) -> dict[int, np.ndarray]:
        """Each sole centre's offset from the CoM for this tick (world)."""
        R = kinematics.plant.EvalBodyPoseInWorld(
            kinematics.context, self.robot.root).rotation().matrix()
        Rz = RotationMatrix.MakeZRotation(float(np.arctan2(R[1, 0], R[0, 0]))).matrix()
        shift = np.zeros(3)
        shift[:2] = self.config.capture_point_gain * kinematics.com_velocity()[:2] / (
            self.omega + self.touchdown_speed(kinematics) / self.height)
        return {k: Rz @ d + shift for k, d in self._offsets.items()}

    def touchdown_speed(self, kinematics) -> float:
        """The CoM's vertical speed at touchdown, predicted ballistically from the lowest
        sole corner's height over the floor."""
        ctx = kinematics.context
        z = min(float((frame.CalcPoseInWorld(ctx) @ corners)[2].min())
                for frame, corners in self._corners.values())
        vz = float(kinematics.com_velocity()[2])
        return float(np.sqrt(vz * vz + 2.0 * self.gravity * max(z - self._floor, 0.0)))

    def tick(self, context, discrete_state, impact_times) -> None:
        status = context.get_discrete_state(self._status_index).get_value().copy()
        kinematics = self._kinematics_port.Eval(context)
        forces = self._forces_port.Eval(context)
        if FLIGHT_STATUS.get(status, "over") > 0.5:
            return
        started = FLIGHT_STATUS.get(status, "active") > 0.5
        contact = bool(np.any(impact_times >= 0) or np.any(forces > self._threshold))
        if contact or not kinematics.finite or not self.in_flight(kinematics, started):
            # the first contact (a touchdown, or a robot standing from the start) ends the
            # flight stage for good: a robot pushed off its feet is the pre-impact stage's
            if started:  # hand over: the upstream references carry the flight's offset
                discrete_state.get_mutable_vector(self._offset_index).SetFromVector(
                    self._plan(context)[0] - self._q_up.Eval(context))
            discrete_state.get_mutable_vector(self._status_index).SetFromVector(
                FLIGHT_STATUS.pack(status, active=0.0, over=1.0 if contact else 0.0))
            return
        for k, d in self.targets(kinematics).items():
            self.feet[k].set_target(d)
        self.posture.set_target(self.robot.to_actuators(self._q_up.Eval(context)))
        tasks = [self.posture] + [t for k in self._soles for t in (self.feet[k], self.flat[k])]
        sol = self.qp.solve(kinematics.context, (), tasks)
        status = FLIGHT_STATUS.pack(status, ticks=FLIGHT_STATUS.get(status, "ticks") + 1,
                                    tick_ms=sol.total_time * 1e3)
        plan = discrete_state.get_mutable_vector(self._plan_index)
        nu = self.robot.nu
        if sol.success:
            q = self.robot.joint_positions(kinematics.x)
            v = self.robot.joint_velocities(kinematics.x)
            qdd = sol.qdd[self.robot.v_index]
            tau = sol.tau[self.robot.actuator_index]
            plan.SetFromVector(np.concatenate([[context.get_time() + self._plant_step],
                                               q + tau / np.maximum(self.kp, 1e-9), v, qdd]))
            status = FLIGHT_STATUS.pack(status, active=1.0)
        else:  # hold still where the last plan ends (the upstream posture before the first)
            q_end = self._plan(context)[0] if started else self._q_up.Eval(context)
            plan.SetFromVector(np.concatenate([[context.get_time()], q_end, np.zeros(2 * nu)]))
            status = FLIGHT_STATUS.pack(status, active=1.0,
                                        failures=FLIGHT_STATUS.get(status, "failures") + 1)
        discrete_state.get_mutable_vector(self._status_index).SetFromVector(status)

