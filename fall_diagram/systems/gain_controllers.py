"""The post-impact stage (paper V): the PD gains of each method, and the references the PD
holds, chain by chain.

Every method is a ``GainController`` with the same ports (kp, kd out), so a strategy,
including the adaptive-gains QP (``systems.adaptive_controller.AdaptiveGains``), plugs into
the diagram in the same place. ``CommandSelector`` makes the PD's command: the frozen
pre-impact posture on the chains that have touched, the nominal references (the initial
posture, or the pre-impact stage's) elsewhere, the method's gains (and, for adaptive, the
stance controller's references with the stiff gains once it has taken the robot).
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import Value
from pydrake.systems.framework import LeafSystem, ValueProducer

from fall_diagram.robot import Robot
from fall_diagram.systems.ticks import TickedController


class CommandSelector(LeafSystem):
    """The PD's command per motor: the frozen posture where its chain has touched, else
    the nominal reference; the method's gains; and, with ``overrides``, a later stage's
    references with the stiff gains where that stage has taken the motor.

    .. pydrake_system::

        name: CommandSelector
        input_ports:
        - q_nominal
        - v_nominal
        - q_frozen
        - kp_method
        - kd_method
        - q_override (with overrides)
        - v_override (with overrides)
        - override (with overrides)
        - q_recover (with recovery)
        output_ports:
        - q_ref
        - v_ref
        - kp
        - kd

    ``q_frozen`` (``ImpactMonitor``) is NaN for the motors whose chain has not touched:
    there q_ref, v_ref are the nominal references; elsewhere q_ref = q_frozen and v_ref = 0
    (paper V: "q_ref is set to the current configuration just before the impact and
    q_dot_ref is set to zero"). Where ``override`` > 0.5 (the stance after a feet-first
    landing, ``StanceController``), the override references and ``kp_override``,
    ``kd_override`` (the stiff gains) win. With ``recovery``, where ``q_recover`` is finite
    (the adaptive method's recovery after the absorption, ``AdaptiveGains``) q_ref is it and
    v_ref = 0, with the method's gains (the overrides still win). Direct feedthrough."""

    def __init__(self, nu: int, kp_override=None, kd_override=None, recovery: bool = False):
        super().__init__()
        self._q_port = self.DeclareVectorInputPort("q_nominal", nu)
        self._v_port = self.DeclareVectorInputPort("v_nominal", nu)
        self._frozen_port = self.DeclareVectorInputPort("q_frozen", nu)
        self._kp_port = self.DeclareVectorInputPort("kp_method", nu)
        self._kd_port = self.DeclareVectorInputPort("kd_method", nu)
        self.overrides = kp_override is not None
        if self.overrides:
            self._kp_over = np.asarray(kp_override, dtype=float).copy()
            self._kd_over = np.asarray(kd_override, dtype=float).copy()
            self._q_over_port = self.DeclareVectorInputPort("q_override", nu)
            self._v_over_port = self.DeclareVectorInputPort("v_override", nu)
            self._mask_port = self.DeclareVectorInputPort("override", nu)
        self.recovery = bool(recovery)
        if self.recovery:
            self._recover_port = self.DeclareVectorInputPort("q_recover", nu)
        # the four outputs come from one evaluation of the inputs per step
        self._command = self.DeclareCacheEntry(
            "command", ValueProducer(allocate=lambda: Value[object](()),
                                     calc=self._calc_command),
            {self.all_input_ports_ticket()})
        for k, name in enumerate(("q_ref", "v_ref", "kp", "kd")):
            self.DeclareVectorOutputPort(
                name, nu, lambda context, output, k=k: output.SetFromVector(
                    self._command.Eval(context)[k]),
                prerequisites_of_calc={self._command.ticket()})

    @staticmethod
    def select(q_nominal, v_nominal, q_frozen) -> tuple[np.ndarray, np.ndarray]:
        """(q_ref, v_ref) of the paper: frozen where a chain touched, nominal elsewhere."""
        frozen = ~np.isnan(q_frozen)
        return (np.where(frozen, q_frozen, q_nominal), np.where(frozen, 0.0, v_nominal))

    @staticmethod
    def recovered(q, v, q_recover) -> tuple[np.ndarray, np.ndarray]:
        """(q_ref, v_ref) with the recovery's references where q_recover is finite."""
        recovering = np.isfinite(q_recover)
        return np.where(recovering, q_recover, q), np.where(recovering, 0.0, v)

    def _calc_command(self, context, value) -> None:
        """(q_ref, v_ref, kp, kd)."""
        q, v = self.select(self._q_port.Eval(context), self._v_port.Eval(context),
                           self._frozen_port.Eval(context))
        kp, kd = self._kp_port.Eval(context), self._kd_port.Eval(context)
        if self.recovery:
            q, v = self.recovered(q, v, self._recover_port.Eval(context))
        if self.overrides:
            mask = self._mask_port.Eval(context) > 0.5
            if mask.any():
                q = np.where(mask, self._q_over_port.Eval(context), q)
                v = np.where(mask, self._v_over_port.Eval(context), v)
                kp = np.where(mask, self._kp_over, kp)
                kd = np.where(mask, self._kd_over, kd)
        value.set_value((q, v, kp, kd))


class GainController(TickedController):
    """Base class: the PD gains as discrete state, stiff until a method changes them.

    .. pydrake_system::

        name: GainController
        input_ports:
        - impact_times
        output_ports:
        - kp
        - kd

    The gains are updated every ``period`` and at the first plant step after a new impact
    (``TickedController``), zero-order held in between; at t = 0 they are the stiff ones.
    Subclasses implement ``gains(context, discrete_state, impact_times) -> (kp, kd)``."""

    def __init__(self, robot: Robot, kp_stiff: np.ndarray, kd_stiff: np.ndarray,
                 period: float, impact_tick_step: float | None = None,
                 impact_window: float = 0.0):
        super().__init__(len(robot.impact_bodies), period, impact_tick_step, impact_window)
        self.robot = robot
        self.kp_stiff = np.asarray(kp_stiff, dtype=float).copy()
        self.kd_stiff = np.asarray(kd_stiff, dtype=float).copy()
        self._kp_index = self.DeclareDiscreteState(self.kp_stiff)
        self._kd_index = self.DeclareDiscreteState(self.kd_stiff)
        self.DeclareStateOutputPort("kp", self._kp_index)
        self.DeclareStateOutputPort("kd", self._kd_index)

    def gains(self, context, discrete_state, impact_times) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError

    def tick(self, context, discrete_state, impact_times) -> None:
        kp, kd = self.gains(context, discrete_state, impact_times)
        discrete_state.get_mutable_vector(self._kp_index).SetFromVector(kp)
        discrete_state.get_mutable_vector(self._kd_index).SetFromVector(kd)


class BaselineGains(GainController):
    """stiff, oneshot and zero: fixed gains that switch, at most once per motor, at impact.

    ``kp_low``/``kd_low`` are the gains of the compliant motors: the stiff gains for
    ``stiff`` (nothing switches), predefined low gains for ``oneshot``, zeros for ``zero``.
    With ``scope == "all"`` every motor switches at the first impact of any body; with
    ``"chains"`` only the motors of the chains whose bodies touched.
    """

    def __init__(self, robot: Robot, kp_stiff, kd_stiff, kp_low, kd_low, scope: str,
                 period: float, impact_tick_step: float | None = None):
        super().__init__(robot, kp_stiff, kd_stiff, period, impact_tick_step)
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

    def gains(self, context, discrete_state, impact_times):
        mask = self.compliant_motors(impact_times)
        return (np.where(mask, self.kp_low, self.kp_stiff),
                np.where(mask, self.kd_low, self.kd_stiff))
