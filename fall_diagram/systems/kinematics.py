"""One source of robot kinematics per tick: the plant state in one plant context, shared.

Every controller-side system (fall detector, landing search, pre-impact stage, adaptive
gains, rest detector) needs the robot's kinematics at the same state within a tick. Rather
than each keeping a plant context of its own and writing the state into it (four
contexts, four kinematics passes per tick), ``RobotKinematics`` outputs one abstract
``Kinematics`` snapshot. Drake caches the output on the state input: it is computed once
per state, whoever asks first, and every consumer reads the same plant context, whose own
caches (poses, velocities) are then computed once too.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import Value
from pydrake.systems.framework import LeafSystem


class Kinematics:
    """The robot at one state: a plant context holding it, and what the consumers share.

    Read-only for its consumers: they evaluate plant quantities in ``context`` (poses,
    Jacobians, mass matrix) and never write into it. ``com()`` and ``com_velocity()`` are
    memoised for the snapshot."""

    def __init__(self, plant):
        self.plant = plant
        self.context = plant.CreateDefaultContext()
        self.x = np.zeros(plant.num_positions() + plant.num_velocities())
        self.finite = True
        self._com = None
        self._comdot = None

    def __deepcopy__(self, memo) -> "Kinematics":
        # Drake clones an output port's value into each context's cache: the copy shares
        # the plant and gets a context of its own
        copy = Kinematics(self.plant)
        copy.update(self.x)
        return copy

    def update(self, x: np.ndarray) -> None:
        self.x = np.array(x, dtype=float)
        self.finite = bool(np.all(np.isfinite(self.x)))
        # a non-finite state is kept out of the plant context (its consumers check finite)
        self.plant.SetPositionsAndVelocities(self.context,
                                             self.x if self.finite else np.nan_to_num(self.x))
        self._com = self._comdot = None

    @property
    def q(self) -> np.ndarray:
        return self.x[:self.plant.num_positions()]

    @property
    def v(self) -> np.ndarray:
        return self.x[self.plant.num_positions():]

    def com(self) -> np.ndarray:
        if self._com is None:
            self._com = self.plant.CalcCenterOfMassPositionInWorld(self.context)
        return self._com

    def com_velocity(self) -> np.ndarray:
        if self._comdot is None:
            self._comdot = self.plant.CalcCenterOfMassTranslationalVelocityInWorld(self.context)
        return self._comdot


class RobotKinematics(LeafSystem):
    """The plant state as a shared kinematics snapshot.

    .. pydrake_system::

        name: RobotKinematics
        input_ports:
        - state
        output_ports:
        - kinematics

    ``kinematics`` is a ``Kinematics`` (abstract) at the ``state`` input: the plant's full
    state vector (the robot is the plant's only model with state)."""

    def __init__(self, plant):
        super().__init__()
        self._plant = plant
        nx = plant.num_positions() + plant.num_velocities()
        self._state_port = self.DeclareVectorInputPort("state", nx)
        self.DeclareAbstractOutputPort(
            "kinematics", lambda: Value[object](Kinematics(plant)), self._calc,
            prerequisites_of_calc={self.input_port_ticket(self._state_port.get_index())})

    def _calc(self, context, output) -> None:
        output.get_mutable_value().update(self._state_port.Eval(context))
