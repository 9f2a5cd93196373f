"""Fall detection (paper IV, step 1) and the fall direction of eq. (2)."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import Value
from pydrake.systems.framework import LeafSystem

from fall_diagram.layouts import FALL_STATE
from fall_diagram.robot import SOLE_FRAMES, Robot
from fall_diagram.support import convex_hull_2d, signed_distance_outside


class FallDetector(LeafSystem):
    """Detects the loss of balance and latches it; outputs the fall direction (eq. 2).

    .. pydrake_system::

        name: FallDetector
        input_ports:
        - kinematics
        - contact_forces
        output_ports:
        - fall_state

    Every ``period``: a fall is detected when (a) the instantaneous capture point
    xi = c + cdot / omega0 (omega0 = sqrt(g / z_c)) leaves the support polygon of the
    soles in contact by more than ``capture_point_margin``, or (b) the torso tilts more
    than ``tilt_threshold`` from vertical, or (c) the waist's angular speed exceeds
    ``angular_velocity_threshold``, with at least one sole touching (a robot in free fall,
    as in the drop test, is not "losing balance"). Detection latches at t_d.
    ``fall_state`` (``layouts.FALL_STATE``) = [detected, t_d, d_f (3)]: d_f is eq. (2), the
    horizontal direction of the projected CoM's displacement since t_d, once it exceeds
    ``direction_min_displacement``; before, the direction of the capture point from the
    support polygon's centre. ``kinematics`` is ``RobotKinematics``'s snapshot.
    """

    def __init__(self, robot: Robot, config, period: float, floor_height: float,
                 contact_threshold: float):
        super().__init__()
        self._robot = robot
        self._config = config
        self._floor = floor_height
        self._threshold = contact_threshold
        self._g = float(np.linalg.norm(robot.plant.gravity_field().gravity_vector()))
        self._kinematics_port = self.DeclareAbstractInputPort("kinematics", Value[object]())
        self._forces_port = self.DeclareVectorInputPort(
            "contact_forces", len(robot.contact_force_names)
        )
        self._fall_index = self.DeclareDiscreteState(FALL_STATE.defaults())
        # the CoM's horizontal position at t_d
        self._com_td_index = self.DeclareDiscreteState(np.zeros(2))
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.DeclareStateOutputPort("fall_state", self._fall_index)
        names = [b.name for b in robot.impact_bodies]
        self._soles = [(names.index(s), robot.contact_spheres.get(s, [])) for s in SOLE_FRAMES]

    def support_polygon(self, context_plant, forces) -> np.ndarray:
        points = []
        for k, spheres in self._soles:
            if forces[k] <= self._threshold:
                continue
            X_WS = self._robot.body(self._robot.impact_bodies[k].body).EvalPoseInWorld(
                context_plant)
            points += [(X_WS @ s.p_BS)[:2] for s in spheres]
        return convex_hull_2d(np.array(points)) if points else np.zeros((0, 2))

    def evaluate(self, kinematics, forces: np.ndarray):
        """(fallen?, capture point, support polygon, tilt, angular speed) for a kinematics
        snapshot (``systems.kinematics.Kinematics``)."""
        ctx, robot = kinematics.context, self._robot
        com = kinematics.com()
        comdot = kinematics.com_velocity()
        z = max(com[2] - self._floor, 0.05)
        xi = com[:2] + comdot[:2] / np.sqrt(self._g / z)
        polygon = self.support_polygon(ctx, forces)
        R_WT = robot.body("torso").EvalPoseInWorld(ctx).rotation().matrix()
        tilt = float(np.arccos(np.clip(R_WT[2, 2], -1.0, 1.0)))
        w = np.linalg.norm(robot.root.EvalSpatialVelocityInWorld(ctx).rotational())
        c = self._config
        supported = len(polygon) > 0
        fallen = supported and (
            signed_distance_outside(polygon, xi) > c.capture_point_margin
            or tilt > c.tilt_threshold or w > c.angular_velocity_threshold
        )
        return fallen, com, xi, polygon, tilt, w

    def _update(self, context, discrete_state) -> None:
        if not self._config.enabled:
            return
        fall = context.get_discrete_state(self._fall_index).get_value().copy()
        com_td = context.get_discrete_state(self._com_td_index).get_value().copy()
        kinematics = self._kinematics_port.Eval(context)
        if not kinematics.finite:
            return  # a non-finite state detects nothing (the simulation loop reports it)
        forces = self._forces_port.Eval(context)
        d_f = FALL_STATE.slice("d_f")
        if FALL_STATE.get(fall, "detected") < 0.5:
            fallen, com, xi, polygon, _, _ = self.evaluate(kinematics, forces)
            if not fallen:
                return
            fall = FALL_STATE.pack(fall, detected=1.0, t_d=context.get_time())
            com_td = com[:2].copy()
            centre = polygon.mean(axis=0) if len(polygon) else com[:2]
            d = xi - centre
            fall[d_f] = np.r_[d / max(np.linalg.norm(d), 1e-9), 0.0]
        else:
            d = kinematics.com()[:2] - com_td  # eq. (2)
            if np.linalg.norm(d) > self._config.direction_min_displacement:
                fall[d_f] = np.r_[d / np.linalg.norm(d), 0.0]
        discrete_state.get_mutable_vector(self._fall_index).SetFromVector(fall)
        discrete_state.get_mutable_vector(self._com_td_index).SetFromVector(com_td)
