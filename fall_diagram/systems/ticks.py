"""The controllers' tick schedule: every control period, at the first plant step after a
new impact (an impact-detection interrupt), and at any plant step a subclass asks for one
(``wants_tick``: the adaptive gains' torque guard)."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import LeafSystem


class TickedController(LeafSystem):
    """A LeafSystem whose ``tick(context, discrete_state, impact_times)`` runs every
    ``period`` and, with ``impact_tick_step`` (the plant step), also at the first step after
    a new impact body touches, and at every step for ``impact_window`` seconds after each
    impact; the rest of the time its discrete state (and so its outputs) hold. Declares
    the ``impact_times`` input (``ImpactMonitor``). ``hold_after(t)`` is how long the
    outputs of a tick at t will be held."""

    def __init__(self, num_impact_bodies: int, period: float,
                 impact_tick_step: float | None = None, impact_window: float = 0.0):
        super().__init__()
        self.period = float(period)
        self.impact_window = float(impact_window) if impact_tick_step else 0.0
        self.impact_times_port = self.DeclareVectorInputPort("impact_times", num_impact_bodies)
        # number of impact bodies seen at the last tick, to detect a new impact
        self._seen_index = self.DeclareDiscreteState(np.zeros(1))
        self._step = impact_tick_step if impact_tick_step else self.period
        self._ticks_per_period = int(round(self.period / self._step))
        self.DeclarePeriodicDiscreteUpdateEvent(self._step, 0.0, self._maybe_tick)

    def tick(self, context, discrete_state, impact_times: np.ndarray) -> None:
        raise NotImplementedError

    def wants_tick(self, context, discrete_state, impact_times: np.ndarray) -> bool:
        """Called at every step the schedule does not tick (with ``impact_tick_step``):
        True runs a tick now (an event-triggered tick). Default: never."""
        return False

    def in_window(self, t: float, impact_times: np.ndarray) -> bool:
        """Whether t is within impact_window of the latest impact."""
        touched = impact_times[impact_times >= 0]
        return bool(self.impact_window > 0 and len(touched)
                    and t - touched.max() < self.impact_window - 1e-9)

    def hold_after(self, t: float, impact_times: np.ndarray) -> float:
        """How long the outputs of a tick at t are held: to the next tick."""
        if self.in_window(t, impact_times):
            return self._step
        step_number = int(round(t / self._step))
        to_next = self._ticks_per_period - step_number % self._ticks_per_period
        return to_next * self._step

    def _maybe_tick(self, context, discrete_state) -> None:
        impact_times = self.impact_times_port.Eval(context)
        n_touched = float(np.count_nonzero(impact_times >= 0))
        t = context.get_time()
        if int(round(t / self._step)) % self._ticks_per_period != 0:
            n_seen = context.get_discrete_state(self._seen_index).get_value()[0]
            if (n_touched == n_seen
                    and not (self.impact_window > 0 and self.in_window(t, impact_times))
                    and not self.wants_tick(context, discrete_state, impact_times)):
                return  # not a control tick: hold
        discrete_state.get_mutable_vector(self._seen_index).SetFromVector([n_touched])
        self.tick(context, discrete_state, impact_times)
