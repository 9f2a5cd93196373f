"""The pre-impact stage (paper IV-C) as its own system: the references the stiff PD tracks
while the robot falls, for every method."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import Value
from pydrake.geometry import QueryObject
from pydrake.systems.framework import EventStatus

from fall_diagram.landing import LandingPlan
from fall_diagram.layouts import FALL_STATE, PREIMPACT_STATUS
from fall_diagram.reshaping import Reshaper
from fall_diagram.robot import Robot
from fall_diagram.systems.ticks import TickedController


class PreImpactController(TickedController):
    """From the detected fall on, each tick solves the pre-impact QP (``Reshaper``) and
    outputs the nominal references of every motor.

    .. pydrake_system::

        name: PreImpactController
        input_ports:
        - kinematics
        - impact_times
        - fall_state
        - landing_plan
        - contact_forces
        - query
        output_ports:
        - q_nominal
        - v_nominal
        - preimpact_status

    Before a fall is detected the references are the initial posture (q_init, 0). Each tick
    after it: task targets from the fall direction and the landing plan, the QP at the
    measured state (contacts: the touching sole corners; self-collision dampers from
    SceneGraph's ``query``), references that make the stiff PD give the QP's torque at the
    tick (``Reshaper.step``). A failed tick holds the last references and counts in
    ``preimpact_status`` (``layouts.PREIMPACT_STATUS``). The post-impact stage decides,
    chain by chain, where these references apply (``CommandSelector``): a chain that has
    touched holds its frozen posture instead, and the QP drops that chain's joint limits
    and the self-collision dampers its joints move (they are not this stage's to keep).
    It ticks with the gain controllers (every control period, and at the first plant step
    after a new impact), reading the inputs of the same instant; the two stages share no
    tick and no state (docs/method.md).
    """

    def __init__(self, robot: Robot, reshaper: Reshaper, q_init: np.ndarray, period: float,
                 impact_tick_step: float | None):
        super().__init__(len(robot.impact_bodies), period, impact_tick_step)
        self.robot = robot
        self.reshaper = reshaper
        nu = robot.nu
        self.q_init = np.asarray(q_init, dtype=float).copy()
        self._kinematics_port = self.DeclareAbstractInputPort("kinematics", Value[object]())
        self._fall_port = self.DeclareVectorInputPort("fall_state", FALL_STATE.size)
        self._plan_port = self.DeclareAbstractInputPort(
            "landing_plan", Value[object](LandingPlan.invalid()))
        self._forces_port = self.DeclareVectorInputPort(
            "contact_forces", len(robot.contact_force_names))
        self._query_port = self.DeclareAbstractInputPort("query", Value[QueryObject]())
        self._status_index = self.DeclareDiscreteState(PREIMPACT_STATUS.defaults())
        self._q_index = self.DeclareDiscreteState(self.q_init)
        self._v_index = self.DeclareDiscreteState(np.zeros(nu))
        self.DeclareStateOutputPort("q_nominal", self._q_index)
        self.DeclareStateOutputPort("v_nominal", self._v_index)
        self.DeclareStateOutputPort("preimpact_status", self._status_index)
        self._soles = [k for k, b in enumerate(robot.impact_bodies) if b.name.endswith("sole")]
        # a new simulation starts from no warm start and no damping state
        self.DeclareInitializationPublishEvent(self._initialize)

    def _initialize(self, context) -> EventStatus:
        self.reshaper.reset()
        return EventStatus.Succeeded()

    def tick(self, context, discrete_state, impact_times) -> None:
        fall = self._fall_port.Eval(context)
        if FALL_STATE.get(fall, "detected") < 0.5:
            return  # standing: hold the initial posture
        kinematics = self._kinematics_port.Eval(context)
        plan = self._plan_port.Eval(context)
        forces = self._forces_port.Eval(context)
        soles = [k for k in self._soles if forces[k] > self.reshaper.contact_threshold]
        # the landed bodies touching now (not soles): contacts too with landed_contacts
        landed = ([k for k in self.reshaper.landed_points
                   if impact_times[k] >= 0 and forces[k] > self.reshaper.contact_threshold]
                  if self.reshaper.config.landed_contacts else [])
        query = self._query_port.Eval(context) if self.reshaper.pairs else None
        result, sol = None, None
        if kinematics.finite:
            try:
                released = self.robot.chain_motors_of_bodies(
                    list(np.flatnonzero(impact_times >= 0)))
                result, sol = self.reshaper.step(kinematics, FALL_STATE.get(fall, "d_f"), plan,
                                                 soles, query, released, landed)
            except Exception:  # noqa: BLE001 - a failed tick must never stop the fall
                result, sol = None, None
        status = context.get_discrete_state(self._status_index).get_value()
        status = PREIMPACT_STATUS.pack(
            status, ticks=PREIMPACT_STATUS.get(status, "ticks") + 1,
            success=1.0 if result is not None else 0.0,
            tick_ms=sol.total_time * 1e3 if sol is not None else 0.0)
        if result is None:  # failed: hold the last references
            status = PREIMPACT_STATUS.pack(
                status, failures=PREIMPACT_STATUS.get(status, "failures") + 1)
        else:
            if getattr(sol, "limits_relaxed", False):
                status = PREIMPACT_STATUS.pack(
                    status, limits_relaxed=PREIMPACT_STATUS.get(status, "limits_relaxed") + 1)
            discrete_state.get_mutable_vector(self._q_index).SetFromVector(result[0])
            discrete_state.get_mutable_vector(self._v_index).SetFromVector(result[1])
        discrete_state.get_mutable_vector(self._status_index).SetFromVector(status)
