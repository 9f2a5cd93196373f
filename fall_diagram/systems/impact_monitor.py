"""Which impact bodies (soles, knees, hands) touched, when, and the posture just before."""

from __future__ import annotations

import numpy as np
from pydrake.multibody.plant import ContactResults
from pydrake.systems.framework import LeafSystem

from fall_diagram.layouts import FALL_STATE
from fall_diagram.robot import Robot


class ImpactMonitor(LeafSystem):
    """Latches each impact body's first contact from the plant's contact results.

    .. pydrake_system::

        name: ImpactMonitor
        input_ports:
        - state
        - contact_results
        output_ports:
        - impact_times
        - q_frozen
        - contact_forces

    Runs at the plant step. An impact body touches when the normal force of the contacts
    involving it exceeds ``force_threshold``; it impacts when it touches after having been
    free for ``min_free_time`` (a sole resting on the floor at the start does not impact
    until it has left it; a body out of contact at the start counts as free from the
    start, so a sole whose pads reach the threshold a few steps in does not impact either).
    ``impact_times[k]`` is the time of body k's
    first touch (-1 before). ``q_frozen`` holds, for each motor of an impacted body's chain,
    the joint position at the plant step just before that chain's first impact (NaN for
    motors not frozen yet): the reference the compliant PD holds (paper V: "q_ref is set to
    the current configuration just before the impact"). ``contact_forces`` is the normal
    force on each impact body, then on each guard body (head, torso, pelvis: watched, never
    compliance impacts), then the total on all other robot bodies (N), in the order of
    ``robot.contact_force_names``.
    """

    def __init__(self, robot: Robot, force_threshold: float, period: float, inspector=None,
                 min_free_time: float = 0.05, contact_plant=None,
                 soles_support_until_landing: bool = False,
                 freeze_at_landing: str = "none"):
        """`contact_plant`: the plant whose contact results come in, when it is not
        robot.plant (series-elastic drives: the robot's bodies have the same indices).
        `soles_support_until_landing`: declares a `fall_state` input (`layouts.FALL_STATE`);
        once a fall is detected, a sole touching before any other impact body (a hand or a
        knee) has landed is a support: no impact, and it counts as touching, not free.
        `freeze_at_landing`: at the first impact of a body other than a sole, the motors
        on no chain ("unchained") or every motor ("all") are frozen too, at the same
        step's posture; "none": only the impacted body's chain."""
        super().__init__()
        self._robot = robot
        self._soles = np.array([k for k, b in enumerate(robot.impact_bodies)
                                if b.name.endswith("sole")], dtype=int)
        self._landing = np.array([k for k in range(len(robot.impact_bodies))
                                  if k not in self._soles], dtype=int)
        self._fall_port = (self.DeclareVectorInputPort("fall_state", FALL_STATE.size)
                           if soles_support_until_landing else None)
        self._contact_plant = robot.plant if contact_plant is None else contact_plant
        self._threshold = float(force_threshold)
        self._inspector = inspector
        nb = len(robot.impact_bodies)
        nx = robot.plant.num_positions() + robot.plant.num_velocities()
        self._state_port = self.DeclareVectorInputPort("state", nx)
        self._contact_port = self.DeclareAbstractInputPort(
            "contact_results", robot.plant.get_contact_results_output_port().Allocate()
        )
        self._times_index = self.DeclareDiscreteState(-np.ones(nb))
        self._frozen_index = self.DeclareDiscreteState(np.full(robot.nu, np.nan))
        self._last_q_index = self.DeclareDiscreteState(np.zeros(robot.nu))
        self._first_update_index = self.DeclareDiscreteState(np.ones(1))
        # time since which the body is out of contact (-1: touching, or resting since the
        # start): a body impacts when it touches after min_free_time out of contact, so the
        # soles of a standing robot that tips over its toes do not "impact" (a 1 m drop has
        # 0.45 s of flight; a foot re-landing after a step or a bounce has tens of ms)
        self._free_since_index = self.DeclareDiscreteState(-np.ones(nb))
        self._min_free_time = float(min_free_time)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.DeclareStateOutputPort("impact_times", self._times_index)
        self.DeclareStateOutputPort("q_frozen", self._frozen_index)
        self._forces_port = self.DeclareVectorOutputPort(
            "contact_forces", len(robot.contact_force_names), self._calc_forces,
            prerequisites_of_calc={self.input_port_ticket(self._contact_port.get_index())})
        # body index -> its slot in contact_forces: an impact or guard body's own, "other"
        # for the robot's other bodies, -1 for bodies that are not the robot's
        other = len(robot.contact_force_names) - 1
        self._slot_of_body = [-1] * max(robot.plant.num_bodies(),
                                        self._contact_plant.num_bodies())
        for b in robot.plant.GetBodyIndices(robot.model_instance):
            self._slot_of_body[int(b)] = other
        for b, k in robot.contact_force_body_index.items():
            self._slot_of_body[int(b)] = k
        self._motors_of_body = [
            np.array([robot.motor(m) for m in spec.motors], dtype=int)
            for spec in robot.impact_bodies
        ]
        if freeze_at_landing not in ("none", "unchained", "all"):
            raise ValueError(f"freeze_at_landing must be none, unchained or all, not "
                             f"{freeze_at_landing!r}")
        also = {"none": [], "all": range(robot.nu), "unchained": robot.unchained_motors()}
        for k in self._landing:
            self._motors_of_body[k] = np.union1d(
                self._motors_of_body[k], np.asarray(also[freeze_at_landing], dtype=int))

    def normal_forces(self, contact_results: ContactResults) -> np.ndarray:
        """Normal force magnitude per impact body, per guard body, then the rest of the
        robot (N): the layout of ``robot.contact_force_names``."""
        forces = np.zeros(len(self._robot.contact_force_names))
        slot = self._slot_of_body  # body index -> slot in forces, -1: not the robot's
        for i in range(contact_results.num_point_pair_contacts()):
            info = contact_results.point_pair_contact_info(i)
            fn = abs(float(info.contact_force() @ info.point_pair().nhat_BA_W))
            a, b = slot[int(info.bodyA_index())], slot[int(info.bodyB_index())]
            if a >= 0:
                forces[a] += fn
            if b >= 0:
                forces[b] += fn
        if self._inspector is not None:
            plant = self._contact_plant
            for i in range(contact_results.num_hydroelastic_contacts()):
                info = contact_results.hydroelastic_contact_info(i)
                surface = info.contact_surface()
                f = info.F_Ac_W().translational()
                n = np.mean([surface.face_normal(j) for j in range(surface.num_faces())], axis=0)
                fn = abs(float(np.dot(f, n / max(np.linalg.norm(n), 1e-12))))
                for gid in (surface.id_M(), surface.id_N()):
                    body = plant.GetBodyFromFrameId(self._inspector.GetFrameId(gid))
                    if body is not None and slot[int(body.index())] >= 0:
                        forces[slot[int(body.index())]] += fn
        return forces

    def _calc_forces(self, context, output) -> None:
        output.SetFromVector(self.normal_forces(self._contact_port.Eval(context)))

    def _update(self, context, discrete_state) -> None:
        # discrete_state starts as a copy of the context's: only the groups that change
        # are written (every step: last_q)
        t = context.get_time()
        q = self._robot.joint_positions(self._state_port.Eval(context))
        state = context.get_discrete_state()
        times = state.get_value(self._times_index)
        first = state.get_value(self._first_update_index)[0] > 0
        forces = self._forces_port.Eval(context)  # the cached output of this step
        touching = forces[: len(times)] > self._threshold
        free_since = state.get_value(self._free_since_index)
        if not first and np.array_equal(touching, free_since == -1.0):
            # every touching body was touching at the last step and every free one free:
            # no impact and no free time changes (the rules below leave the state as it
            # is), only the posture of this step is kept (most steps of a run)
            discrete_state.get_mutable_vector(self._last_q_index).SetFromVector(q)
            return
        if first:
            # out of contact at the start: free since the start, so that a sole settling
            # onto the floor in the first steps (its pads' force crosses the threshold a
            # step or two in at a small plant step) does not impact, while a body that
            # starts in the air (a drop) does when it lands after min_free_time
            free_since = np.where(touching, -1.0, t)
        support = np.zeros(len(times), dtype=bool)
        if self._fall_port is not None:
            fall = self._fall_port.Eval(context)
            if (FALL_STATE.get(fall, "detected") > 0.5
                    and not np.any(times[self._landing] >= 0)):
                support[self._soles] = True
        free = free_since != -1.0  # out of contact (or resting since the start) so far
        # a body that touches after min_free_time out of contact impacts, unless it is a
        # support (a sole before the landing) or has impacted already
        was_free = free & ((free_since < 0) | (t - free_since >= self._min_free_time))
        impact = touching & ~support & (times < 0) & was_free
        new_free = np.where(touching, -1.0, np.where(free, free_since, t))
        if impact.any():
            times = times.copy()
            frozen = state.get_value(self._frozen_index).copy()
            last_q = q if first else state.get_value(self._last_q_index)
            for k in np.flatnonzero(impact):
                times[k] = t
                motors = self._motors_of_body[k]
                not_yet = motors[np.isnan(frozen[motors])]
                frozen[not_yet] = last_q[not_yet]
            discrete_state.get_mutable_vector(self._times_index).SetFromVector(times)
            discrete_state.get_mutable_vector(self._frozen_index).SetFromVector(frozen)
        if first or not np.array_equal(new_free, free_since):
            discrete_state.get_mutable_vector(self._free_since_index).SetFromVector(new_free)
        discrete_state.get_mutable_vector(self._last_q_index).SetFromVector(q)
        if first:
            discrete_state.get_mutable_vector(self._first_update_index).SetFromVector([0.0])
