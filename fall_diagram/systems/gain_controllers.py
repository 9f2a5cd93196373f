"""Controllers that feed the PdActuator's q_ref, v_ref, kp, kd: the baseline gain strategies.

Every controller shares the same ports (``GainController``), so a strategy, including the
adaptive-gains QP controller, plugs into the diagram in the same place.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import LeafSystem

from fall_diagram.robot import Robot


class GainController(LeafSystem):
    """Base class: periodic controller with the PD's references and gains as its state.

    .. pydrake_system::

        name: GainController
        input_ports:
        - state
        - impact_times
        - q_frozen
        output_ports:
        - q_ref
        - v_ref
        - kp
        - kd

    The outputs are discrete state updated every ``period`` (zero-order hold between ticks),
    starting at t = 0 with ``q_init`` and the stiff gains. With ``impact_tick_step`` (the
    plant step), an extra tick runs at the first step after a new impact body touches,
    as an impact-detection interrupt would: the gains switch within a plant step of the
    impact instead of up to a control period later. Subclasses implement
    ``compute(context, discrete_state, x, impact_times, q_frozen, nominal) ->
    (q_ref, v_ref, kp, kd)``.
    """

    def __init__(self, robot: Robot, q_init: np.ndarray, kp_stiff: np.ndarray,
                 kd_stiff: np.ndarray, period: float, impact_tick_step: float | None = None,
                 reshaper=None):
        super().__init__()
        self.robot = robot
        nu = robot.nu
        nx = robot.plant.num_positions() + robot.plant.num_velocities()
        self.q_init = np.asarray(q_init, dtype=float).copy()
        self.kp_stiff = np.asarray(kp_stiff, dtype=float).copy()
        self.kd_stiff = np.asarray(kd_stiff, dtype=float).copy()
        self.period = float(period)
        self.state_port = self.DeclareVectorInputPort("state", nx)
        self.impact_times_port = self.DeclareVectorInputPort(
            "impact_times", len(robot.impact_bodies)
        )
        self.q_frozen_port = self.DeclareVectorInputPort("q_frozen", nu)
        self.contact_forces_port = self.DeclareVectorInputPort(
            "contact_forces", len(robot.contact_force_names)
        )
        # The pre-impact stage (paper IV-C): from the detected fall on, the references of the
        # motors that have not touched yet follow the reshaping QP.
        self.reshaper = reshaper
        if reshaper is not None:
            from pydrake.common.value import Value

            from fall_diagram.landing import LandingPlan

            self.fall_state_port = self.DeclareVectorInputPort("fall_state", 5)
            from pydrake.geometry import QueryObject

            # SceneGraph's query, for the self-collision dampers of the pre-impact QP
            self.query_port = self.DeclareAbstractInputPort("query", Value[QueryObject]())
            self.landing_plan_port = self.DeclareAbstractInputPort(
                "landing_plan", Value[object](LandingPlan.invalid()))
            # [ticks, failures, last success (1/0/-1 idle), tick_ms, limits relaxed count]
            self._pre_index = self.DeclareDiscreteState(np.array([0, 0, -1, 0, 0], float))
            self._ref_index = self.DeclareDiscreteState(np.concatenate([self.q_init,
                                                                        np.zeros(nu)]))
            self.DeclareStateOutputPort("preimpact_status", self._pre_index)
        self._q_ref_index = self.DeclareDiscreteState(self.q_init)
        self._v_ref_index = self.DeclareDiscreteState(np.zeros(nu))
        self._kp_index = self.DeclareDiscreteState(self.kp_stiff)
        self._kd_index = self.DeclareDiscreteState(self.kd_stiff)
        # number of impact bodies seen at the last tick, to detect a new impact
        self._seen_index = self.DeclareDiscreteState(np.zeros(1))
        self._step = impact_tick_step if impact_tick_step else self.period
        self._ticks_per_period = int(round(self.period / self._step))
        self.DeclarePeriodicDiscreteUpdateEvent(self._step, 0.0, self._update)
        self.DeclareStateOutputPort("q_ref", self._q_ref_index)
        self.DeclareStateOutputPort("v_ref", self._v_ref_index)
        self.DeclareStateOutputPort("kp", self._kp_index)
        self.DeclareStateOutputPort("kd", self._kd_index)

    @staticmethod
    def references(q_frozen: np.ndarray, nominal) -> tuple[np.ndarray, np.ndarray]:
        """(q_ref, v_ref): where a chain touched, its posture frozen just before the impact
        and v_ref = 0 (paper V); elsewhere the nominal references (the initial posture, or
        the reshaping stage's while falling)."""
        frozen = ~np.isnan(q_frozen)
        return (np.where(frozen, q_frozen, nominal[0]), np.where(frozen, 0.0, nominal[1]))

    def _reshape(self, context, discrete_state, x, impact_times):
        """One tick of the pre-impact stage: this tick's nominal (q_ref, v_ref)."""
        if self.reshaper is None:
            return self.q_init, np.zeros(self.robot.nu)
        fall = self.fall_state_port.Eval(context)
        ref = context.get_discrete_state(self._ref_index).get_value()
        nu = self.robot.nu
        nominal = (ref[:nu].copy(), ref[nu:].copy())
        if fall[0] < 0.5 or not self.reshaper.config.enabled:
            return nominal
        plan = self.landing_plan_port.Eval(context)
        forces = self.contact_forces_port.Eval(context)
        soles = [k for k, b in enumerate(self.robot.impact_bodies)
                 if b.name.endswith("sole") and forces[k] > self.reshaper.contact_threshold]
        query = self.query_port.Eval(context) if self.reshaper.pairs else None
        try:
            result, sol = self.reshaper.step(x, fall[2:5], plan, soles, query)
        except Exception:  # noqa: BLE001 - a failed tick must never stop the fall
            result, sol = None, None
        pre = context.get_discrete_state(self._pre_index).get_value().copy()
        pre[0] += 1
        pre[2] = 1.0 if result is not None else 0.0
        pre[3] = sol.total_time * 1e3 if sol is not None else 0.0
        if result is None:
            pre[1] += 1  # failed: hold the last references
        else:
            nominal = result
            pre[4] += 1 if getattr(sol, "limits_relaxed", False) else 0
        discrete_state.get_mutable_vector(self._pre_index).SetFromVector(pre)
        discrete_state.get_mutable_vector(self._ref_index).SetFromVector(
            np.concatenate(nominal))
        return nominal

    def compute(self, context, discrete_state, x, impact_times, q_frozen, nominal):
        """(q_ref, v_ref, kp, kd) of this tick; a subclass may also write its own discrete
        state into discrete_state."""
        raise NotImplementedError

    def _update(self, context, discrete_state) -> None:
        impact_times = self.impact_times_port.Eval(context)
        n_touched = float(np.count_nonzero(impact_times >= 0))
        n_seen = context.get_discrete_state(self._seen_index).get_value()[0]
        step_number = int(round(context.get_time() / self._step))
        if step_number % self._ticks_per_period != 0 and n_touched == n_seen:
            return  # not a control tick: hold the outputs
        discrete_state.get_mutable_vector(self._seen_index).SetFromVector([n_touched])
        x = self.state_port.Eval(context)
        nominal = self._reshape(context, discrete_state, x, impact_times)
        q_ref, v_ref, kp, kd = self.compute(context, discrete_state, x, impact_times,
                                            self.q_frozen_port.Eval(context), nominal)
        discrete_state.get_mutable_vector(self._q_ref_index).SetFromVector(q_ref)
        discrete_state.get_mutable_vector(self._v_ref_index).SetFromVector(v_ref)
        discrete_state.get_mutable_vector(self._kp_index).SetFromVector(kp)
        discrete_state.get_mutable_vector(self._kd_index).SetFromVector(kd)


class BaselineGainController(GainController):
    """stiff, oneshot and zero: fixed gains that switch, at most once per motor, at impact.

    ``kp_low``/``kd_low`` are the gains of the compliant motors: the stiff gains for
    ``stiff`` (nothing switches), predefined low gains for ``oneshot``, zeros for ``zero``.
    With ``scope == "all"`` every motor switches at the first impact of any body; with
    ``"chains"`` only the motors of the chains whose bodies touched.
    """

    def __init__(self, robot: Robot, q_init, kp_stiff, kd_stiff, kp_low, kd_low,
                 scope: str, period: float, impact_tick_step: float | None = None,
                 reshaper=None):
        super().__init__(robot, q_init, kp_stiff, kd_stiff, period, impact_tick_step, reshaper)
        if scope not in ("all", "chains"):
            raise ValueError(f"scope must be 'all' or 'chains', not '{scope}'")
        self.kp_low = np.asarray(kp_low, dtype=float).copy()
        self.kd_low = np.asarray(kd_low, dtype=float).copy()
        self.scope = scope

    def compliant_motors(self, impact_times: np.ndarray) -> np.ndarray:
        """Boolean mask of the motors on low gains."""
        touched = np.flatnonzero(impact_times >= 0)
        mask = np.zeros(self.robot.nu, dtype=bool)
        if len(touched) == 0:
            return mask
        if self.scope == "all":
            mask[:] = True
        else:
            mask[self.robot.chain_motors_of_bodies(list(touched))] = True
        return mask

    def compute(self, context, discrete_state, x, impact_times, q_frozen, nominal):
        mask = self.compliant_motors(impact_times)
        kp = np.where(mask, self.kp_low, self.kp_stiff)
        kd = np.where(mask, self.kd_low, self.kd_stiff)
        return (*self.references(q_frozen, nominal), kp, kd)
