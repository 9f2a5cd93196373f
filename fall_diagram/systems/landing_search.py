"""The search of landing points (paper IV-B) as a Drake system: a thin wrapper of
``fall_diagram.landing.plan_landing``."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from pydrake.common.value import Value
from pydrake.systems.framework import LeafSystem

from fall_diagram.landing import (
    DEFAULT_FRAMES,
    HAND_SHOULDER,
    HANDS,
    ArmWorkspace,
    LandingPlan,
    Surface,
    model_frame,
    plan_landing,
    reach_in_time,
)
from fall_diagram.layouts import FALL_STATE, LANDING_STATUS, landing_layout


class LandingPointSearch(LeafSystem):
    """Landing points of the hands on the environment's surfaces, once a fall is detected.

    .. pydrake_system::

        name: LandingPointSearch
        input_ports:
        - kinematics
        - fall_state
        - contact_forces (with landing_mask)
        output_ports:
        - landing_plan
        - landing_vector
        - landing_status (with a period)

    ``kinematics`` is ``RobotKinematics``'s snapshot of the plant state. ``fall_state`` is
    ``layouts.FALL_STATE``: (detected (0/1), detection time t_d, d_f x, y, z), d_f the fall
    direction of eq. (2).

    ``landing_plan`` (abstract) holds a ``fall_diagram.landing.LandingPlan``. Before the
    fall is detected (detected < 0.5), or while d_f has no horizontal part, it holds
    ``LandingPlan.invalid()`` (``valid`` False, falsy): Drake >= 1.5x's nanobind values
    cannot hold None; ``LandingPointSearch.plan(context)`` returns None then.

    ``landing_vector`` (24) is ``layouts.landing_layout(HANDS)``: for r_hand then l_hand,
    surface index (-1 none), MPIP x y z, BIP x y z, admissible (0/1), front (0/1), then
    each hand's paper BIP x y z; NaN points and 0 flags when there is no plan. For
    logging.

    With ``period`` None, both outputs are direct feedthrough, recomputed whenever an input
    changes (Drake caches them otherwise). With a ``period`` (``controller.reshaping.
    landing_search_period``), the search runs every period and its plan is held in between
    (abstract state): a consumer that ticks at the same instant reads the plan of the
    previous search.

    With ``landing_mask`` (a period is needed), a ``contact_forces`` input
    (``ImpactMonitor``'s, ``robot.contact_force_names``) fixes the plan at the landing: once
    an entry in the mask (the bodies other than the soles) carries more than
    ``contact_threshold`` while a plan is held, the search stops and that plan stays. The
    falling-stick model behind the search (IV-B) describes the robot before its first
    contact; after it the pre-impact stage still needs the BIPs of the hands that have not
    touched, not new ones.

    A search that raises (a state the kinematics cannot take, a degenerate geometry)
    never stops the simulation. With a ``period`` the previous plan is held and the
    failure is counted in ``landing_status`` (``layouts.LANDING_STATUS``: failures and
    the time of the first; the metrics report both); without one the output is
    ``LandingPlan.invalid()`` for that evaluation (the reshaping keeps its orientation
    task only) and nothing is counted: an output's calculation cannot write state.

    With ``reach_speed`` (rad/s; a period is needed), each hand's BIP is the nearest point
    its arm can reach in time (``fall_diagram.landing.reach_in_time``; beyond the paper):
    the search keeps each arm's direction at the detection in the torso's frame
    (abstract state) and lets it turn at ``reach_speed`` from there until the hand's
    predicted contact.

    Args:
        plant: the finalized plant whose state the ``state`` port carries.
        surfaces: the environment's impact surfaces.
        workspace: the arm polyhedra (``fall_diagram.arm_workspace.load_arm_workspace()``).
        front: force a front (True) or back (False) fall; None: by the torso's heading.
        model_instance, frame_names, foot_points (the robot's sole corners,
            ``Robot.sole_points()``), orientation, ground_height: passed to plan_landing.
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
        foot_points: dict | None = None,
        orientation: str = "fall",
        ground_height: float = 0.0,
        period: float | None = None,
        landing_mask: Sequence[bool] | None = None,
        contact_threshold: float = 0.0,
        reach_speed: float | None = None,
    ):
        super().__init__()
        if reach_speed is not None and not (period is not None and reach_speed > 0.0):
            raise ValueError("LandingPointSearch: reach_speed needs a period and must be > 0")
        self._reach_speed = None if reach_speed is None else float(reach_speed)
        names = dict(DEFAULT_FRAMES)
        names.update(frame_names or {})
        self._frame = ({k: model_frame(plant, names.get(k, k), model_instance)
                        for k in ("torso", *HANDS, *HAND_SHOULDER.values())}
                       if reach_speed is not None else {})
        self._plant = plant
        self._surfaces = list(surfaces)
        self._workspace = workspace
        self._options = {
            "front": front,
            "model_instance": model_instance,
            "frame_names": frame_names,
            "foot_points": foot_points,
            "orientation": orientation,
            "ground_height": float(ground_height),
        }
        self._kinematics_port = self.DeclareAbstractInputPort("kinematics", Value[object]())
        self._fall_port = self.DeclareVectorInputPort("fall_state", FALL_STATE.size)
        if period is None:  # on demand: the plan at the inputs of each evaluation
            self._plan_port = self.DeclareAbstractOutputPort(
                "landing_plan", lambda: Value[object](LandingPlan.invalid()), self._calc_plan
            )
        else:  # every period, held in between (the search costs ~2 ms a call)
            self._plan_index = self.DeclareAbstractState(Value[object](LandingPlan.invalid()))
            self.DeclarePeriodicUnrestrictedUpdateEvent(period, 0.0, self._update_plan)
            self._plan_port = self.DeclareStateOutputPort("landing_plan", self._plan_index)
            # each arm's (shoulder to hand) unit direction in the torso frame at the first
            # search after the detection ({} before it); with reach_speed only
            self._arm_index = (self.DeclareAbstractState(Value[object]({}))
                               if reach_speed is not None else None)
            self._status_index = self.DeclareDiscreteState(LANDING_STATUS.defaults())
        # with a landing mask (and a period): the plan is fixed at the landing, the first
        # search at which an entry of contact_forces in the mask is above the threshold
        self._landing_mask = (None if landing_mask is None or period is None
                              else np.asarray(landing_mask, dtype=bool))
        self._contact_threshold = float(contact_threshold)
        self._forces_port = (
            self.DeclareVectorInputPort("contact_forces", len(self._landing_mask))
            if self._landing_mask is not None else None)
        # 1 once the plan is fixed (a hand bouncing off after its touch-down does not
        # restart the search)
        self._fixed_index = (self.DeclareDiscreteState(np.zeros(1))
                             if self._landing_mask is not None else None)
        self._vector_port = self.DeclareVectorOutputPort(
            "landing_vector", landing_layout(HANDS).size, self._calc_vector
        )
        if period is not None:  # searches that raised (their plan held), for the log
            self.DeclareStateOutputPort("landing_status", self._status_index)

    @property
    def surfaces(self) -> list[Surface]:
        return list(self._surfaces)

    def compute_plan(self, kinematics, fall_state: np.ndarray) -> LandingPlan:
        """The plan for a kinematics snapshot and a fall state (what landing_plan gives)."""
        fs = np.asarray(fall_state, dtype=float)
        if not FALL_STATE.get(fs, "detected") >= 0.5 or not kinematics.finite:
            return LandingPlan.invalid()
        d_f = FALL_STATE.get(fs, "d_f")
        g = np.asarray(self._plant.gravity_field().gravity_vector(), dtype=float)
        up = -g / np.linalg.norm(g)
        if not np.all(np.isfinite(d_f)) or np.linalg.norm(d_f - np.dot(d_f, up) * up) < 1e-9:
            return LandingPlan.invalid()
        o = self._options
        return plan_landing(
            self._plant, kinematics.context, self._surfaces, d_f, self._workspace,
            front=o["front"], model_instance=o["model_instance"],
            frame_names=o["frame_names"], foot_points=o["foot_points"],
            orientation=o["orientation"], ground_height=o["ground_height"],
        )  # fmt: skip

    def _arm_directions(self, kinematics) -> tuple[np.ndarray, dict, dict, dict]:
        """R_WT, and per hand: the shoulder point, the shoulder-to-hand unit direction and
        length, in the world."""
        ctx = kinematics.context
        R_WT = self._frame["torso"].CalcPoseInWorld(ctx).rotation().matrix()
        shoulders, dirs, lengths = {}, {}, {}
        for h in HANDS:
            s = self._frame[HAND_SHOULDER[h]].CalcPoseInWorld(ctx).translation()
            d = self._frame[h].CalcPoseInWorld(ctx).translation() - s
            shoulders[h], lengths[h] = s, float(np.linalg.norm(d))
            dirs[h] = d / lengths[h]
        return R_WT, shoulders, dirs, lengths

    def _reach_limited(self, plan: LandingPlan, kinematics, fs, context, state) -> LandingPlan:
        """The plan with the time-reachable BIPs (``reach_in_time``); records the arms'
        directions at the first valid plan."""
        R_WT, shoulders, dirs, lengths = self._arm_directions(kinematics)
        arms = context.get_abstract_state(self._arm_index).get_value()
        if not arms:
            arms = {h: R_WT.T @ dirs[h] for h in HANDS}
            state.get_mutable_abstract_state(self._arm_index).set_value(arms)
        g = np.asarray(self._plant.gravity_field().gravity_vector(), dtype=float)
        return reach_in_time(
            plan, self._surfaces, shoulders, {h: R_WT @ arms[h] for h in HANDS}, lengths,
            kinematics.com(), kinematics.com_velocity(),
            context.get_time() - FALL_STATE.get(fs, "t_d"), self._reach_speed, g)

    def _search(self, context, state=None) -> LandingPlan:
        kinematics = self._kinematics_port.Eval(context)
        fs = self._fall_port.Eval(context)
        plan = self.compute_plan(kinematics, fs)
        if plan and self._reach_speed is not None and state is not None:
            plan = self._reach_limited(plan, kinematics, fs, context, state)
        return plan

    def _plan_now(self, context) -> LandingPlan:
        try:
            return self._search(context)
        except Exception:  # noqa: BLE001 - no plan at this evaluation: the reshaping
            return LandingPlan.invalid()  # then keeps its orientation task only

    def _calc_plan(self, context, output) -> None:
        output.set_value(self._plan_now(context))

    def _update_plan(self, context, state) -> None:
        if self._landing_mask is not None:
            if context.get_discrete_state(self._fixed_index).get_value()[0] > 0.5:
                return
            held = context.get_abstract_state(self._plan_index).get_value()
            forces = self._forces_port.Eval(context)
            if held and (forces[self._landing_mask] > self._contact_threshold).any():
                # landed: the falling-stick model is over, the plan stays
                state.get_mutable_discrete_state(self._fixed_index).SetFromVector([1.0])
                return
        try:
            plan = self._search(context, state)
        except Exception:  # noqa: BLE001 - the search failed: hold the plan, count it
            status = state.get_mutable_discrete_state(self._status_index)
            v = status.get_value().copy()
            if v[LANDING_STATUS.index("failures")] == 0:
                v[LANDING_STATUS.index("first_failure_s")] = context.get_time()
            v[LANDING_STATUS.index("failures")] += 1
            status.SetFromVector(v)
            return
        state.get_mutable_abstract_state(self._plan_index).set_value(plan)

    def _calc_vector(self, context, output) -> None:
        plan = self._plan_port.Eval(context)
        output.SetFromVector(plan.vector(HANDS))

    def plan(self, context) -> LandingPlan | None:
        """The landing_plan output, or None when there is no plan yet."""
        plan = self._plan_port.Eval(context)
        return plan if plan else None
