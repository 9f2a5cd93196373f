"""External pushes that start a fall, as ExternallyAppliedSpatialForce on the plant."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.systems.framework import LeafSystem


class Pushes(LeafSystem):
    """Constant world-frame forces on robot bodies during [start, start + duration).

    .. pydrake_system::

        name: Pushes
        output_ports:
        - spatial_forces

    ``pushes``: (BodyIndex, p_BoBq_B point in the body, f_W force, start, duration).
    """

    def __init__(self, pushes):
        super().__init__()
        self._pushes = [(b, np.asarray(p, float), np.asarray(f, float), float(t0), float(d))
                        for b, p, f, t0, d in pushes]
        self.DeclareAbstractOutputPort(
            "spatial_forces",
            lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]),
            self._calc,
        )

    def _calc(self, context, output) -> None:
        t = context.get_time()
        forces = []
        for body_index, p_B, f_W, start, duration in self._pushes:
            if start <= t < start + duration:
                force = ExternallyAppliedSpatialForce()
                force.body_index = body_index
                force.p_BoBq_B = p_B
                force.F_Bq_W = SpatialForce(np.zeros(3), f_W)
                forces.append(force)
        output.set_value(forces)
