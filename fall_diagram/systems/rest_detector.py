"""When is the fall over? The robot at rest for a settle time after its last impact."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import Value
from pydrake.systems.framework import LeafSystem

from fall_diagram.layouts import REST_STATE
from fall_diagram.robot import Robot

REST = {name: REST_STATE.index(name) for name in REST_STATE.names}


class RestDetector(LeafSystem):
    """Tells when the robot has come to rest after its last impact.

    .. pydrake_system::

        name: RestDetector
        input_ports:
        - kinematics
        - impact_times
        output_ports:
        - rest_state

    At rest means that the body stays put: every ``period``, the waist pose and the centre
    of mass are compared with those at the start of the current stretch; the stretch goes
    on while the waist has moved less than ``base_translation`` (m) and turned less than
    ``base_rotation`` (rad) and the CoM has moved less than ``com_translation`` (m).
    Otherwise, and at every new impact, a new stretch starts here. No stretch starts before
    ``not_before`` (the end of the last push). Once a stretch has lasted ``settle_time``,
    ``settled_at`` holds the time; the simulation loop ends the run there when the
    scenario asks for it (``stop_at_rest.enabled``). A run that goes on after that keeps
    the robot at rest while it stays within the thresholds of the mean pose of the last
    ``settle_time`` block: the comparison point moves on every ``settle_time``, so that a
    settled robot's slow creep (the 1 m drop's waist pitch converging at 0.3 degree per
    second in the stance) is not taken for motion however long the run goes on, while a
    sway about a fixed pose averages out of the mean. Measured from the stretch's start,
    that creep left rest after 3.6 s, and whether a run ended at rest depended on its
    duration; measured from the instantaneous pose at each block's start, a stiff robot's
    decaying sway left rest 0.2 s after settling.

    The thresholds bound the *net* motion over the stretch (its mean speed), not the
    instantaneous speeds: a robot lying on the floor keeps a chatter of 0.05-0.2 rad/s at
    its contacts in Drake's discrete contact solver that moves it nowhere, while a slow
    topple or a slide moves it steadily. Light joints are left out on purpose: servo-off
    wrists and neck joints of a robot lying on the floor wander by up to 0.9 rad per
    second, driven by that chatter, without moving the body (docs/campaigns.md).
    ``rest_state`` follows ``layouts.REST_STATE``.
    """

    def __init__(self, robot: Robot, config, period: float, not_before: float = 0.0):
        super().__init__()
        self._config = config
        self._not_before = float(not_before)
        q0 = robot.root.floating_positions_start()  # [quaternion wxyz; p_WB]
        self._base_index = np.arange(q0, q0 + 7)
        self._kinematics_port = self.DeclareAbstractInputPort("kinematics", Value[object]())
        self._impacts_port = self.DeclareVectorInputPort("impact_times",
                                                         len(robot.impact_bodies))
        self._rest_index = self.DeclareDiscreteState(REST_STATE.defaults())
        # [0:10] the pose the motion is measured from: where the stretch began, and once
        # settled the mean pose of the last settle_time block; [10] the current block's
        # start time; [11:21] the sum of the block's poses; [21] their number
        self._start_index = self.DeclareDiscreteState(np.zeros(22))
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.DeclareStateOutputPort("rest_state", self._rest_index)

    def rest_state(self, context) -> np.ndarray:
        """This system's rest_state (``layouts.REST_STATE``) in its own context."""
        return context.get_discrete_state(self._rest_index).get_value()

    def pose(self, kinematics) -> np.ndarray:
        """[waist quaternion, waist position, CoM] of a kinematics snapshot."""
        return np.concatenate([kinematics.x[self._base_index], kinematics.com()])

    def stayed(self, start: np.ndarray, now: np.ndarray) -> bool:
        """Whether `now` is within the thresholds of `start` (both from ``pose``)."""
        c = self._config
        turned = 2.0 * np.arccos(min(1.0, abs(float(start[:4] @ now[:4]))))
        return bool(np.linalg.norm(now[4:7] - start[4:7]) < c.base_translation
                    and turned < c.base_rotation
                    and np.linalg.norm(now[7:10] - start[7:10]) < c.com_translation)

    @staticmethod
    def _new_block(anchor: np.ndarray, now: np.ndarray, t: float) -> np.ndarray:
        """The detector's second state group for a block that starts at t."""
        return np.concatenate([anchor, [t], now, [1.0]])

    def _update(self, context, discrete_state) -> None:
        t = context.get_time()
        rest = context.get_discrete_state(self._rest_index).get_value().copy()
        start = context.get_discrete_state(self._start_index).get_value()
        now = self.pose(self._kinematics_port.Eval(context))
        impacts = float(np.count_nonzero(self._impacts_port.Eval(context) >= 0))
        if t < self._not_before - 1e-9:
            rest[REST["at_rest"]] = 0.0
            rest[REST["rest_since"]] = rest[REST["settled_at"]] = -1.0
        elif (rest[REST["rest_since"]] >= 0 and impacts == rest[REST["impacts_seen"]]
              and self.stayed(start, now)):
            rest[REST["at_rest"]] = 1.0
            settle = self._config.settle_time - 1e-9
            if rest[REST["settled_at"]] < 0 and t - rest[REST["rest_since"]] >= settle:
                rest[REST["settled_at"]] = t
            block = start.copy()
            block[11:21] += now
            block[21] += 1.0
            if rest[REST["settled_at"]] >= 0 and t - block[10] >= settle:
                # settled, and this block lasted settle_time: the next one is measured from
                # its mean pose (a sway averages out, a creep moves the mean along)
                mean = block[11:21] / block[21]
                mean[:4] /= max(np.linalg.norm(mean[:4]), 1e-12)
                block = self._new_block(mean, now, t)
            discrete_state.get_mutable_vector(self._start_index).SetFromVector(block)
        else:  # moving, or a new impact: a new stretch starts here
            rest[REST["at_rest"]] = 0.0
            rest[REST["rest_since"]] = t
            rest[REST["settled_at"]] = -1.0
            discrete_state.get_mutable_vector(self._start_index).SetFromVector(
                self._new_block(now, now, t))
        rest[REST["impacts_seen"]] = impacts
        discrete_state.get_mutable_vector(self._rest_index).SetFromVector(rest)
