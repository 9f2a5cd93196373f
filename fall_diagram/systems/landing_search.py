"""The search of landing points (paper IV-B) as a Drake system: a thin wrapper of
``fall_diagram.landing.plan_landing``."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from pydrake.common.value import Value
from pydrake.systems.framework import LeafSystem

from fall_diagram.landing import (
    HAND_VECTOR_SIZE,
    HANDS,
    ArmWorkspace,
    LandingPlan,
    Surface,
    plan_landing,
)

FALL_STATE_SIZE = 5  # detected (0/1), detection time t_d, d_f x, y, z


class LandingPointSearch(LeafSystem):
    """Landing points of the hands on the environment's surfaces, once a fall is detected.

    .. pydrake_system::

        name: LandingPointSearch
        input_ports:
        - state
        - fall_state
        output_ports:
        - landing_plan
        - landing_vector

    ``state`` is the plant's state vector (nq + nv). ``fall_state`` is (detected (0/1),
    detection time t_d, d_f x, y, z), d_f the fall direction of eq. (2).

    ``landing_plan`` (abstract) holds a ``fall_diagram.landing.LandingPlan``. Before the
    fall is detected (detected < 0.5), or while d_f has no horizontal part, it holds
    ``LandingPlan.invalid()`` (``valid`` False, falsy): Drake >= 1.5x's nanobind values
    cannot hold None; ``LandingPointSearch.plan(context)`` returns None then.

    ``landing_vector`` (18) is, for r_hand then l_hand (``HAND_VECTOR_FIELDS``): surface
    index (-1 none), MPIP x y z, BIP x y z, admissible (0/1), front (0/1); NaN points and
    0 flags when there is no plan. For logging.

    Both outputs are direct feedthrough, recomputed whenever an input changes (Drake caches
    them otherwise). The calcs are pure functions of the inputs: the plant context they set
    is a scratch copy owned by this system, not part of its state.

    Args:
        plant: the finalized plant whose state the ``state`` port carries.
        surfaces: the environment's impact surfaces.
        workspace: the arm polyhedra (``fall_diagram.arm_workspace.load_arm_workspace()``).
        front: force a front (True) or back (False) fall; None: by the torso's heading.
        model_instance, frame_names, orientation, ground_height: passed to plan_landing.
    """

    def __init__(
        self,
        plant,
        surfaces: Sequence[Surface],
        workspace: ArmWorkspace,
        *,
        front: bool | None = None,
        model_instance=None,
        frame_names: dict[str, str] | None = None,
        orientation: str = "fall",
        ground_height: float = 0.0,
    ):
        super().__init__()
        self._plant = plant
        self._plant_context = plant.CreateDefaultContext()
        self._surfaces = list(surfaces)
        self._workspace = workspace
        self._options = {
            "front": front,
            "model_instance": model_instance,
            "frame_names": frame_names,
            "orientation": orientation,
            "ground_height": float(ground_height),
        }
        nx = plant.num_positions() + plant.num_velocities()
        self._state_port = self.DeclareVectorInputPort("state", nx)
        self._fall_port = self.DeclareVectorInputPort("fall_state", FALL_STATE_SIZE)
        self._plan_port = self.DeclareAbstractOutputPort(
            "landing_plan", lambda: Value[object](LandingPlan.invalid()), self._calc_plan
        )
        self._vector_port = self.DeclareVectorOutputPort(
            "landing_vector", HAND_VECTOR_SIZE * len(HANDS), self._calc_vector
        )

    @property
    def surfaces(self) -> list[Surface]:
        return list(self._surfaces)

    def compute_plan(self, x: np.ndarray, fall_state: np.ndarray) -> LandingPlan:
        """The plan for a plant state and a fall state (what the landing_plan port gives)."""
        fs = np.asarray(fall_state, dtype=float)
        if not fs[0] >= 0.5:
            return LandingPlan.invalid()
        d_f = fs[2:5]
        g = np.asarray(self._plant.gravity_field().gravity_vector(), dtype=float)
        up = -g / np.linalg.norm(g)
        if not np.all(np.isfinite(d_f)) or np.linalg.norm(d_f - np.dot(d_f, up) * up) < 1e-9:
            return LandingPlan.invalid()
        self._plant.SetPositionsAndVelocities(self._plant_context, np.asarray(x, dtype=float))
        o = self._options
        return plan_landing(
            self._plant, self._plant_context, self._surfaces, d_f, self._workspace,
            front=o["front"], model_instance=o["model_instance"],
            frame_names=o["frame_names"], orientation=o["orientation"],
            ground_height=o["ground_height"],
        )  # fmt: skip

    def _calc_plan(self, context, output) -> None:
        x = self._state_port.Eval(context)
        fs = self._fall_port.Eval(context)
        try:
            plan = self.compute_plan(x, fs)
        except Exception:  # noqa: BLE001 - no plan this tick (e.g. a NaN state): the
            plan = LandingPlan.invalid()  # reshaping then keeps its orientation task only
        output.set_value(plan)

    def _calc_vector(self, context, output) -> None:
        plan = self._plan_port.Eval(context)
        output.SetFromVector(plan.vector(HANDS))

    def plan(self, context) -> LandingPlan | None:
        """The landing_plan output, or None when there is no plan yet."""
        plan = self._plan_port.Eval(context)
        return plan if plan else None
