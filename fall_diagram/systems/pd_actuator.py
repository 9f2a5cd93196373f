"""The port-level actuator model of the paper's eq. (10): tau = Kp e + Kd edot, saturated."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import LeafSystem


class PdActuator(LeafSystem):
    """Joint PD servo of a position-controlled humanoid, one entry per motor.

    .. pydrake_system::

        name: PdActuator
        input_ports:
        - state
        - q_ref
        - v_ref
        - kp
        - kd
        output_ports:
        - actuation
        - tau_unclipped

    ``tau_unclipped = kp * (q_ref - q) + kd * (v_ref - v)`` per motor, with q, v the motors'
    joint positions and velocities taken from the plant state; ``actuation`` is that torque
    clipped at each motor's effort limit and scattered into the plant's actuation order.
    Both outputs are direct feedthrough of every input; the PD runs at the plant step while
    q_ref, v_ref, kp, kd are held by the controller between its ticks.

    Args:
        q_index, v_index: each motor's index in the plant's positions / velocities.
        num_positions: plant nq (velocities start at nq in the state vector).
        effort_limit: each motor's effort limit (N m), > 0.
        actuator_index: each motor's index in the plant's actuation input.
    """

    def __init__(
        self,
        q_index: np.ndarray,
        v_index: np.ndarray,
        num_positions: int,
        num_velocities: int,
        effort_limit: np.ndarray,
        actuator_index: np.ndarray,
    ):
        super().__init__()
        self._q_index = np.asarray(q_index, dtype=int)
        self._v_state_index = num_positions + np.asarray(v_index, dtype=int)
        self._effort_limit = np.asarray(effort_limit, dtype=float)
        self._actuator_index = np.asarray(actuator_index, dtype=int)
        nu = len(self._q_index)
        if np.any(self._effort_limit <= 0):
            raise ValueError("effort limits must be > 0")
        self._state_port = self.DeclareVectorInputPort(
            "state", num_positions + num_velocities
        )
        self._q_ref_port = self.DeclareVectorInputPort("q_ref", nu)
        self._v_ref_port = self.DeclareVectorInputPort("v_ref", nu)
        self._kp_port = self.DeclareVectorInputPort("kp", nu)
        self._kd_port = self.DeclareVectorInputPort("kd", nu)
        self.DeclareVectorOutputPort("actuation", nu, self._calc_actuation)
        # cached: actuation reads it (one PD evaluation per step for both outputs)
        self._tau_port = self.DeclareVectorOutputPort("tau_unclipped", nu,
                                                      self._calc_tau_unclipped)

    def _calc_tau_unclipped(self, context, output) -> None:
        x = self._state_port.Eval(context)
        e = self._q_ref_port.Eval(context) - x[self._q_index]
        edot = self._v_ref_port.Eval(context) - x[self._v_state_index]
        output.SetFromVector(self._kp_port.Eval(context) * e + self._kd_port.Eval(context) * edot)

    def _calc_actuation(self, context, output) -> None:
        tau = np.clip(self._tau_port.Eval(context), -self._effort_limit, self._effort_limit)
        u = np.empty_like(tau)
        u[self._actuator_index] = tau
        output.SetFromVector(u)

    @staticmethod
    def for_robot(robot) -> "PdActuator":
        plant = robot.plant
        return PdActuator(
            robot.q_index, robot.v_index, plant.num_positions(), plant.num_velocities(),
            robot.effort_limit, robot.actuator_index,
        )
