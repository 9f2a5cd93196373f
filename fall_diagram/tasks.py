"""Set-point tasks of the pre-impact whole-body QP (Samy, Bouyarmane, Kheddar, ICRA 2017, IV).

Each task is a small object (dairlib OSC style) with a name, a weight, the set-point gains
kp, kv, an active flag and optional per-row weights (the diagonal of the paper's selection
matrix S_M). ``evaluate(plant, context)`` returns a :class:`TaskTerm` with

    g        the task error (m,),
    J        the Jacobian of g in Drake's generalized velocities: g_dot = J v  (m x nv),
    Jdot_v   the velocity-product term: g_ddot = J qdd + Jdot_v               (m,),
    g_dot    = J v                                                             (m,),

and ``desired_acceleration(term) = -kp g - kv g_dot``. The QP cost of a task is

    weight * sum_i row_weight_i (J qdd + Jdot_v - desired)_i^2
      = weight * || S_M (kp g + kv g_dot + J qdd + Jdot_v) ||^2        (paper eq. 1, x 2)

so the closed loop of a perfectly tracked task is g_ddot + kv g_dot + kp g = 0.

Sign convention: J is always the Jacobian *of g* (not of the controlled quantity y), so
the cost is invariant under g -> -g (with J, Jdot_v flipped too) and the choice between
g = y - y* and g = y* - y is immaterial to the QP. Here g = y* - y for the vector
orientation task (the paper's eq. 3) and g = y - y* for every other task. The paper's eq.
(4) Jacobian is the one of u = R u_B (u_dot = J_u q_dot); the Jacobian of g_vo = u* - u is
its negative.

All quantities are in the world frame with Drake's generalized velocity (floating base
[w_WB; v_WB] in the world). See docs/tasks.md.
"""

import dataclasses
import math
from typing import Optional, Sequence, Union

import numpy as np
from pydrake.multibody.tree import JacobianWrtVariable, JointActuatorIndex

from fall_diagram.support import project_into_polygon, shrink_polygon

__all__ = [
    "CapturePointTask",
    "ComTask",
    "PostureTask",
    "ReachDirectionTask",
    "RelativeDistanceTask",
    "Plane",
    "SurfacePositionTask",
    "Task",
    "TaskTerm",
    "VectorOrientationTask",
    "skew",
    "vector_orientation_candidates",
    "vector_orientation_targets",
]

_kV = JacobianWrtVariable.kV


def skew(a) -> np.ndarray:
    """[a]x: skew(a) @ b == cross(a, b)."""
    x, y, z = np.asarray(a, dtype=float).reshape(3)
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def _cross(a, b) -> np.ndarray:
    """cross(a, b) of two 3-vectors (np.cross is slow on tiny arrays)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]])


def _unit(a, what: str) -> np.ndarray:
    a = np.asarray(a, dtype=float).reshape(3)
    n = float(np.linalg.norm(a))
    if not math.isfinite(n) or n < 1e-12:
        raise ValueError(f"{what} must be a finite non-zero 3-vector, got {a}")
    return a / n


def _vec3(a, what: str) -> np.ndarray:
    a = np.asarray(a, dtype=float).reshape(3)
    if not np.isfinite(a).all():
        raise ValueError(f"{what} must be finite, got {a}")
    return a.copy()


@dataclasses.dataclass
class TaskTerm:
    """One evaluation of a task at a state: g, its Jacobian J (g_dot = J v), Jdot v, g_dot."""

    g: np.ndarray  # (m,) task error
    J: np.ndarray  # (m, nv) Jacobian of g w.r.t. the generalized velocities
    Jdot_v: np.ndarray  # (m,) Jdot v: g_ddot = J qdd + Jdot_v
    g_dot: np.ndarray  # (m,) = J v

    @property
    def dim(self) -> int:
        return int(self.g.shape[0])



class _FrameRef:
    """A frame given by name (body or frame name) or as a Frame, resolved once per plant."""

    def __init__(self, spec):
        if not isinstance(spec, str) and not hasattr(spec, "body"):
            raise TypeError(f"expected a frame name or a Frame, got {spec!r}")
        self.spec = spec
        self._plant = None
        self._frame = None

    @property
    def name(self) -> str:
        return self.spec if isinstance(self.spec, str) else self.spec.name()

    def get(self, plant):
        if self._plant is plant:
            return self._frame
        if isinstance(self.spec, str):
            if plant.HasBodyNamed(self.spec):
                frame = plant.GetBodyByName(self.spec).body_frame()
            elif plant.HasFrameNamed(self.spec):
                frame = plant.GetFrameByName(self.spec)
            else:
                raise ValueError(f"no body or frame named {self.spec!r}")
        else:
            frame = self.spec
        self._plant, self._frame = plant, frame
        return frame


# --------------------------------------------------------------------------------------
# Base class
# --------------------------------------------------------------------------------------


class Task:
    """A set-point task (eq. 1). Subclasses implement ``dim`` and ``evaluate``.

    weight: scalar weight w of the task in the QP cost. kp (1/s^2), kv (1/s): set-point
    gains; kv None means critical damping 2 sqrt(kp). active: inactive tasks are skipped
    by the QP. row_weights: optional per-row weights (m,), the diagonal of S_M^T S_M.
    """

    default_name = "task"

    def __init__(self, name: Optional[str] = None, weight: float = 1.0, kp: float = 10.0,
                 kv: Optional[float] = None, active: bool = True,
                 row_weights: Optional[Sequence[float]] = None):
        self.name = name if name is not None else self.default_name
        self.weight = float(weight)
        self.kp = float(kp)
        self._kv = None if kv is None else float(kv)
        self.active = bool(active)
        self.row_weights = None if row_weights is None else \
            np.asarray(row_weights, dtype=float).reshape(-1).copy()
        if self.weight < 0 or self.kp < 0 or (self._kv is not None and self._kv < 0):
            raise ValueError(f"task {self.name}: weight, kp and kv must be >= 0")
        if self.row_weights is not None and np.any(self.row_weights < 0):
            raise ValueError(f"task {self.name}: row_weights must be >= 0")

    # gains ----------------------------------------------------------------------------
    @property
    def kv(self) -> float:
        return 2.0 * math.sqrt(self.kp) if self._kv is None else self._kv

    @kv.setter
    def kv(self, value: Optional[float]) -> None:
        self._kv = None if value is None else float(value)

    # interface ------------------------------------------------------------------------
    @property
    def dim(self) -> int:
        raise NotImplementedError

    def evaluate(self, plant, context) -> TaskTerm:
        raise NotImplementedError

    def desired_acceleration(self, term: TaskTerm) -> np.ndarray:
        """g_ddot* = -kp g - kv g_dot."""
        return -self.kp * term.g - self.kv * term.g_dot

    def row_weight_vector(self, dim: Optional[int] = None) -> np.ndarray:
        """weight * row_weights (or weight * ones): the per-row weights of the cost."""
        m = self.dim if dim is None else dim
        if self.row_weights is None:
            return np.full(m, self.weight)
        if self.row_weights.shape != (m,):
            raise ValueError(f"task {self.name}: {self.row_weights.shape[0]} row_weights "
                             f"for a {m}-dimensional task")
        return self.weight * self.row_weights

    def residual(self, term: TaskTerm, qdd) -> np.ndarray:
        """J qdd + Jdot_v - desired (the vector whose weighted squared norm is the cost)."""
        return term.J @ np.asarray(qdd, dtype=float) + term.Jdot_v \
            - self.desired_acceleration(term)

    def cost(self, term: TaskTerm, qdd) -> float:
        r = self.residual(term, qdd)
        return float(self.row_weight_vector(term.dim) @ (r * r))

    def __repr__(self) -> str:
        return (f"{type(self).__name__}(name={self.name!r}, weight={self.weight}, "
                f"kp={self.kp}, kv={self.kv}, active={self.active})")


# --------------------------------------------------------------------------------------
# Vector orientation (eqs. 3-5)
# --------------------------------------------------------------------------------------


class VectorOrientationTask(Task):
    """Align a body-fixed unit vector u_B with a world target u* (paper eqs. 3-5).

    g = u* - R_WB u_B (3 rows). With u = R_WB u_B and w the angular velocity of B in W:
    u_dot = w x u, so g_dot = u x w and J = [u]x J_w (J_w = the world angular-velocity
    Jacobian of B) = R_WB [u_B]x J_B^ang, the negative of the paper's eq. (4) (which is the
    Jacobian of u). Jdot_v = -(a_vp x u + w x (w x u)), a_vp = the angular velocity-product
    acceleration (CalcBiasSpatialAcceleration): the negative of eq. (5) written in world.
    """

    default_name = "vector_orientation"

    def __init__(self, body_frame, u_B, u_target_W, pitch_kp: Optional[float] = None,
                 forward_B=(1.0, 0.0, 0.0), **kw):
        """pitch_kp: the stiffness (1/s^2, critically damped) of the error's component
        along the body's heading (forward_B projected on the plane normal to u_target_W:
        a forward or backward lean of u), kp the rest (a sideways lean); None: kp for
        all."""
        super().__init__(**kw)
        self.frame = _FrameRef(body_frame)
        self.u_B = _unit(u_B, "u_B")
        self.u_target_W = _unit(u_target_W, "u_target_W")
        if pitch_kp is not None and pitch_kp < 0:
            raise ValueError(f"task {self.name}: pitch_kp must be >= 0")
        self.pitch_kp = None if pitch_kp is None else float(pitch_kp)
        self.forward_B = _unit(forward_B, "forward_B")
        self._heading = None  # the last evaluate()'s heading (world), with pitch_kp

    @property
    def dim(self) -> int:
        return 3

    def set_targets(self, u_B=None, u_target_W=None) -> None:
        if u_B is not None:
            self.u_B = _unit(u_B, "u_B")
        if u_target_W is not None:
            self.u_target_W = _unit(u_target_W, "u_target_W")

    def evaluate(self, plant, context) -> TaskTerm:
        B = self.frame.get(plant)
        W = plant.world_frame()
        u = B.CalcRotationMatrixInWorld(context).matrix() @ self.u_B
        Jw = plant.CalcJacobianAngularVelocity(context, _kV, B, W, W)
        w = Jw @ plant.GetVelocities(context)
        a_vp = plant.CalcBiasSpatialAcceleration(
            context, _kV, B, np.zeros(3), W, W).rotational()
        J = skew(u) @ Jw
        Jdot_v = -(_cross(a_vp, u) + _cross(w, _cross(w, u)))
        if self.pitch_kp is not None:
            f = B.CalcRotationMatrixInWorld(context).matrix() @ self.forward_B
            f = f - float(f @ self.u_target_W) * self.u_target_W
            n = float(np.linalg.norm(f))
            self._heading = f / n if n > 1e-9 else None
        return TaskTerm(g=self.u_target_W - u, J=J, Jdot_v=Jdot_v, g_dot=_cross(u, w))

    def desired_acceleration(self, term: TaskTerm) -> np.ndarray:
        """-kp g - kv g_dot; with pitch_kp, the components along the heading with
        pitch_kp and 2 sqrt(pitch_kp) instead."""
        out = super().desired_acceleration(term)
        h = self._heading
        if self.pitch_kp is None or h is None:
            return out
        kv_p = 2.0 * math.sqrt(self.pitch_kp)
        along = -(self.pitch_kp * float(h @ term.g) + kv_p * float(h @ term.g_dot))
        return out + (along - float(h @ out)) * h


def _horizontal(a, up) -> np.ndarray:
    return a - float(a @ up) * up


def vector_orientation_candidates(d_f_W, torso_R_WT, up_W=(0.0, 0.0, 1.0),
                                  lateral_axis_T=(0.0, 1.0, 0.0),
                                  forward_axis_T=(1.0, 0.0, 0.0)):
    """The four (u_B, u_target_W, front) combinations of the paper's Fig. 3.

    u_B = +-lateral_axis_T (perpendicular to the torso sagittal plane, torso coordinates);
    u_target = +-t with t = normalise(up x d_h), d_h the projection of d_f on the ground
    plane D_0 (so u_target is in D_0 and u_target . d_f = 0). An upright torso whose front
    faces d_f has its lateral (+y, left) axis along up x d_f, hence front = (sign of u_B
    == sign of u_target). The combinations come in physically equivalent pairs
    ((+y, +t) ~ (-y, -t): front; (+y, -t) ~ (-y, +t): back), with equal errors.
    If d_f has no horizontal component, the torso's current forward (then up) axis,
    projected on D_0, is used instead of d_f (the current heading is kept).
    torso_R_WT: RotationMatrix or 3x3 array.
    """
    up = _unit(up_W, "up_W")
    R = torso_R_WT.matrix() if hasattr(torso_R_WT, "matrix") else \
        np.asarray(torso_R_WT, dtype=float).reshape(3, 3)
    y_T = _unit(lateral_axis_T, "lateral_axis_T")
    x_T = _unit(forward_axis_T, "forward_axis_T")
    z_T = _cross(x_T, y_T)
    d = np.asarray(d_f_W, dtype=float).reshape(3)
    if not np.isfinite(d).all():
        raise ValueError(f"d_f_W must be finite, got {d}")
    for cand in (d, R @ x_T, R @ z_T):
        d_h = _horizontal(cand, up)
        if np.linalg.norm(d_h) > 1e-6:
            break
    else:  # unreachable for a proper rotation, kept for safety
        d_h = _horizontal(np.array([1.0, 0.0, 0.0]), up)
    t = _cross(up, d_h)
    t /= np.linalg.norm(t)
    return [(y_T.copy(), t.copy(), True), (-y_T, -t, True),
            (y_T.copy(), -t, False), (-y_T, t.copy(), False)]


def vector_orientation_targets(d_f_W, torso_R_WT, front: Optional[bool] = None,
                               up_W=(0.0, 0.0, 1.0), lateral_axis_T=(0.0, 1.0, 0.0),
                               forward_axis_T=(1.0, 0.0, 0.0)):
    """(u_B, u_target_W) of the vector orientation task for a front or back fall (IV-C.1).

    front=True: the torso front faces the fall direction d_f (u_B = +y_T, u* = up x d_f);
    front=False: the torso back faces it (u_B = +y_T, u* = -(up x d_f)); front=None: the
    nearer of the two (the one with the smaller current error |u* - R_WT u_B|; ties go to
    front). u_B is always returned as +lateral_axis_T (the (-y, -t) twin of each solution
    gives the same error and the same motion). See vector_orientation_candidates.
    """
    cands = vector_orientation_candidates(d_f_W, torso_R_WT, up_W, lateral_axis_T,
                                          forward_axis_T)
    (u_f, t_f, _), _, (u_b, t_b, _), _ = cands
    if front is None:
        R = torso_R_WT.matrix() if hasattr(torso_R_WT, "matrix") else \
            np.asarray(torso_R_WT, dtype=float).reshape(3, 3)
        front = float((R @ u_f) @ t_f) >= 0.0
    return (u_f, t_f) if front else (u_b, t_b)


def reachable_orientation_target(u_target_W, feet_forward_W, max_yaw: Optional[float],
                                 up_W=(0.0, 0.0, 1.0)) -> tuple[np.ndarray, float]:
    """(u*, excess): a vector-orientation target u* (a horizontal torso lateral axis, as
    vector_orientation_targets returns) turned about the vertical towards the feet's
    heading until the torso's implied heading (u* = up x heading) is within max_yaw of
    the feet's forward axis, and by how much (rad) it was turned (0: reachable as asked).

    The torso can turn only as far as its yaw joints reach over the feet on the ground
    (HRP-4: HIP_Y 0.785 + CHEST_Y 0.611 rad); a target beyond that drives them into their
    limits (beyond the paper, whose falls are front or back). max_yaw None: u* as given."""
    u = _unit(u_target_W, "u_target_W")
    if max_yaw is None:
        return u, 0.0
    up = _unit(up_W, "up_W")
    heading = np.cross(u, up)  # the torso forward axis whose lateral axis is u
    f = np.asarray(feet_forward_W, dtype=float) - (np.dot(feet_forward_W, up)) * up
    if np.linalg.norm(f) < 1e-9 or np.linalg.norm(heading) < 1e-9:
        return u, 0.0
    f = f / np.linalg.norm(f)
    heading = heading / np.linalg.norm(heading)
    angle = math.atan2(float(np.cross(f, heading) @ up), float(f @ heading))
    clipped = max(-max_yaw, min(max_yaw, angle))
    c, s_ = math.cos(clipped), math.sin(clipped)
    h = c * f + s_ * np.cross(up, f)
    return np.cross(up, h), abs(angle - clipped)


# --------------------------------------------------------------------------------------
# Surfaces, relative distance (eqs. 6-9), end-effector position in a surface frame
# --------------------------------------------------------------------------------------


@dataclasses.dataclass
class Plane:
    """A fixed plane of a task: origin_W on it, R_WS whose third column is the unit normal
    (a landing surface, ``landing.Surface``, is a bounded polygon; a task needs only its
    plane)."""

    origin_W: np.ndarray
    R_WS: np.ndarray

    @property
    def normal_W(self) -> np.ndarray:
        return self.R_WS[:, 2]

    @staticmethod
    def from_point_normal(point_W, normal_W, x_hint_W=(1.0, 0.0, 0.0)) -> "Plane":
        """Plane through point_W with normal normal_W; x axis = x_hint projected on it."""
        n = _unit(normal_W, "normal_W")
        x = np.asarray(x_hint_W, dtype=float).reshape(3)
        x = x - float(x @ n) * n
        if np.linalg.norm(x) < 1e-6:
            a = np.zeros(3)
            a[int(np.argmin(np.abs(n)))] = 1.0
            x = a - float(a @ n) * n
        x /= np.linalg.norm(x)
        return Plane(_vec3(point_W, "point_W"), np.column_stack([x, _cross(n, x), n]))

    @staticmethod
    def coerce(s) -> "Plane":
        """A Plane, a (point_W, normal_W) pair, or an object with origin_W and R_WS."""
        if isinstance(s, Plane):
            return s
        if hasattr(s, "R_WS") and hasattr(s, "origin_W"):
            return Plane.from_rotation(s.origin_W, s.R_WS)
        point, normal = s
        return Plane.from_point_normal(point, normal)

    @staticmethod
    def from_rotation(origin_W, R_WS) -> "Plane":
        R = R_WS.matrix() if hasattr(R_WS, "matrix") else \
            np.asarray(R_WS, dtype=float).reshape(3, 3)
        if not np.isfinite(R).all() or np.abs(R.T @ R - np.eye(3)).max() > 1e-6:
            raise ValueError("R_WS must be a rotation matrix")
        return Plane(_vec3(origin_W, "origin_W"), R.copy())


class RelativeDistanceTask(Task):
    """Equalise the normal distances of two impact bodies to their surfaces (eqs. 6-9).

    d_i = u_i . (p_i - s_i) - r_i, with p_i a point fixed in body (frame) b_i, s_i a point
    on the plane s_i and u_i its unit normal. g = d_1 - d_2 - target (1 row, target 0 by
    default: both impacts at the same time). J = u_1^T J_1 - u_2^T J_2 (J_i the world
    translational Jacobian of p_i), Jdot_v = u_1 . a_vp,1 - u_2 . a_vp,2 (eq. 9).

    The paper's p_i is "the closest point of body b_i to surface s_i". Here p_i is a fixed
    point of the body (e.g. the centre of the hand's collision sphere) and r_i an optional
    radius: for a sphere of radius r_i centred at p_i, u_i . (p_i - s_i) - r_i IS the
    distance of the sphere's closest point to the plane, exactly (and its derivatives are
    those of the centre's normal distance). r_i = 0 (default) gives the fixed point's
    normal distance.
    """

    default_name = "relative_distance"

    def __init__(self, frame1, p1_B, surface1, frame2, p2_B, surface2,
                 radius1: float = 0.0, radius2: float = 0.0, target: float = 0.0, **kw):
        super().__init__(**kw)
        self.frame1 = _FrameRef(frame1)
        self.frame2 = _FrameRef(frame2)
        self.p1_B = _vec3(p1_B, "p1_B")
        self.p2_B = _vec3(p2_B, "p2_B")
        self.surface1 = Plane.coerce(surface1)
        self.surface2 = Plane.coerce(surface2)
        self.radius1 = float(radius1)
        self.radius2 = float(radius2)
        self.target = float(target)

    @property
    def dim(self) -> int:
        return 1

    def set_surfaces(self, surface1=None, surface2=None) -> None:
        if surface1 is not None:
            self.surface1 = Plane.coerce(surface1)
        if surface2 is not None:
            self.surface2 = Plane.coerce(surface2)

    @staticmethod
    def _side(plant, context, frame_ref, p_B, surface, radius):
        F = frame_ref.get(plant)
        W = plant.world_frame()
        n = surface.normal_W
        p_W = plant.CalcPointsPositions(context, F, p_B.reshape(3, 1), W).reshape(3)
        Jt = plant.CalcJacobianTranslationalVelocity(context, _kV, F, p_B, W, W)
        a_vp = plant.CalcBiasTranslationalAcceleration(context, _kV, F, p_B, W, W).reshape(3)
        return float(n @ (p_W - surface.origin_W)) - radius, n @ Jt, float(n @ a_vp)

    def distances(self, plant, context) -> tuple:
        """(d_1, d_2)."""
        d1 = self._side(plant, context, self.frame1, self.p1_B, self.surface1, self.radius1)
        d2 = self._side(plant, context, self.frame2, self.p2_B, self.surface2, self.radius2)
        return d1[0], d2[0]

    def evaluate(self, plant, context) -> TaskTerm:
        v = plant.GetVelocities(context)
        d1, j1, b1 = self._side(plant, context, self.frame1, self.p1_B, self.surface1,
                                self.radius1)
        d2, j2, b2 = self._side(plant, context, self.frame2, self.p2_B, self.surface2,
                                self.radius2)
        J = (j1 - j2).reshape(1, -1)
        return TaskTerm(g=np.array([d1 - d2 - self.target]), J=J,
                        Jdot_v=np.array([b1 - b2]), g_dot=J @ v)


class SurfacePositionTask(Task):
    """Position of a body point in a surface frame, x and y only (IV-C.3).

    y = [x_S, y_S]^T (p_W - o_W), g = y - target_xy (2 rows); the normal coordinate z is
    left to the relative-distance task. J = [x_S, y_S]^T J_p, Jdot_v = [x_S, y_S]^T a_vp.
    """

    default_name = "surface_position"

    def __init__(self, frame, p_B, surface, target_xy=(0.0, 0.0), **kw):
        super().__init__(**kw)
        self.frame = _FrameRef(frame)
        self.p_B = _vec3(p_B, "p_B")
        self.surface = Plane.coerce(surface)
        self.target_xy = self._xy(target_xy)

    @staticmethod
    def _xy(t) -> np.ndarray:
        t = np.asarray(t, dtype=float).reshape(2)
        if not np.isfinite(t).all():
            raise ValueError(f"target_xy must be finite, got {t}")
        return t.copy()

    @property
    def dim(self) -> int:
        return 2

    def set_target(self, target_xy=None, surface=None) -> None:
        if surface is not None:
            self.surface = Plane.coerce(surface)
        if target_xy is not None:
            self.target_xy = self._xy(target_xy)

    def set_target_point_W(self, point_W) -> None:
        """Target = the in-plane coordinates of a world point (e.g. the BIP)."""
        p = _vec3(point_W, "point_W")
        self.target_xy = self.surface.R_WS[:, :2].T @ (p - self.surface.origin_W)

    def evaluate(self, plant, context) -> TaskTerm:
        F = self.frame.get(plant)
        W = plant.world_frame()
        Rt = self.surface.R_WS[:, :2].T  # (2, 3)
        p_W = plant.CalcPointsPositions(context, F, self.p_B.reshape(3, 1), W).reshape(3)
        Jp = plant.CalcJacobianTranslationalVelocity(context, _kV, F, self.p_B, W, W)
        a_vp = plant.CalcBiasTranslationalAcceleration(context, _kV, F, self.p_B, W, W)
        J = Rt @ Jp
        return TaskTerm(g=Rt @ (p_W - self.surface.origin_W) - self.target_xy, J=J,
                        Jdot_v=Rt @ a_vp.reshape(3), g_dot=J @ plant.GetVelocities(context))


def _unit_vector_kinematics(d, d_dot, d_bias, Jd):
    """u = d / |d| of a vector whose rate is d_dot = Jd v and whose acceleration is
    d_ddot = Jd qdd + d_bias: (u, u_dot, Ju, u_bias) with u_dot = Ju v and u_ddot =
    Ju qdd + u_bias. P = I - u u^T: u_dot = P d_dot / r, u_ddot = P d_ddot / r -
    2 u_dot (u . d_dot) / r - u (u_dot . d_dot) / r."""
    r = float(np.linalg.norm(d))
    u = d / r
    P = np.eye(3) - np.outer(u, u)
    u_dot = P @ d_dot / r
    u_bias = (P @ d_bias - 2.0 * u_dot * float(u @ d_dot) - u * float(u_dot @ d_dot)) / r
    return u, u_dot, P @ Jd / r, u_bias


class ReachDirectionTask(Task):
    """Point an arm at a world target: the unit vector u from a base point (the shoulder)
    to a tip point (the hand) towards u*, the unit vector from the base to the target
    (beyond the paper; docs/tasks.md). g = u* - u (3 rows).

    A rotation of the arm about the shoulder moves u at 1/r per metre of the hand
    whatever the arm's posture, where the hand's own position has directions the arm
    moves only slowly (the vertical of a hanging arm). Both unit vectors move with the
    base point (u* through the base alone), and J, Jdot v are those of u* - u
    (`_unit_vector_kinematics`).
    """

    default_name = "reach_direction"

    def __init__(self, tip_frame, base_frame, target_W=(0.0, 0.0, 0.0), **kw):
        super().__init__(**kw)
        self.tip = _FrameRef(tip_frame)
        self.base = _FrameRef(base_frame)
        self.target_W = _vec3(target_W, "target_W")

    @property
    def dim(self) -> int:
        return 3

    def set_target_point_W(self, point_W) -> None:
        self.target_W = _vec3(point_W, "point_W")

    def evaluate(self, plant, context) -> TaskTerm:
        W = plant.world_frame()
        v = plant.GetVelocities(context)
        zero = np.zeros(3)
        p, J, a = [], [], []
        for ref in (self.tip, self.base):
            F = ref.get(plant)
            p.append(F.CalcPoseInWorld(context).translation())
            J.append(plant.CalcJacobianTranslationalVelocity(context, _kV, F, zero, W, W))
            a.append(plant.CalcBiasTranslationalAcceleration(
                context, _kV, F, zero, W, W).reshape(3))
        arm, to_target = p[0] - p[1], self.target_W - p[1]
        for what, d in (("its tip and base points coincide", arm),
                        ("the target is at the base point", to_target)):
            if float(np.linalg.norm(d)) < 1e-6:
                raise ValueError(f"task {self.name}: {what}")
        Ja = J[0] - J[1]
        u, u_dot, Ju, u_bias = _unit_vector_kinematics(arm, Ja @ v, a[0] - a[1], Ja)
        s, s_dot, Js, s_bias = _unit_vector_kinematics(to_target, -J[1] @ v, -a[1], -J[1])
        return TaskTerm(g=s - u, J=Js - Ju, Jdot_v=s_bias - u_bias, g_dot=s_dot - u_dot)


class SelectedJointsTask(Task):
    """Another task driven by a subset of the joints only (mc_rtc's "active joints"):
    the inner task's g, g_dot and Jdot_v, with the Jacobian's columns outside
    `velocity_indices` set to zero. The QP then asks only those joints for the task's
    acceleration; what the other joints do still moves g (g_dot is the true rate), but
    the task does not ask them to. The weight, gains and name are this task's own."""

    default_name = "selected_joints"

    def __init__(self, inner: Task, velocity_indices, **kw):
        super().__init__(**kw)
        self.inner = inner
        idx = np.asarray(velocity_indices, dtype=int).reshape(-1)
        if idx.size == 0:
            raise ValueError(f"task {self.name}: no joints selected")
        self.velocity_indices = idx

    @property
    def dim(self) -> int:
        return self.inner.dim

    def evaluate(self, plant, context) -> TaskTerm:
        term = self.inner.evaluate(plant, context)
        J = np.zeros_like(term.J)
        J[:, self.velocity_indices] = term.J[:, self.velocity_indices]
        return TaskTerm(g=term.g, J=J, Jdot_v=term.Jdot_v, g_dot=term.g_dot)


# --------------------------------------------------------------------------------------
# Posture and CoM
# --------------------------------------------------------------------------------------


def _joint_rows(plant, joints) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(position indices, velocity indices, selection Jacobian, zeros) of single-dof
    joints: one task row per joint (read-only arrays)."""
    iq = np.array([j.position_start() for j in joints], dtype=int)
    iv = np.array([j.velocity_start() for j in joints], dtype=int)
    J = np.zeros((len(joints), plant.num_velocities()))
    J[np.arange(len(joints)), iv] = 1.0
    zero = np.zeros(len(joints))
    J.flags.writeable = zero.flags.writeable = False
    return iq, iv, J, zero


class PostureTask(Task):
    """Joint posture: g = q_j - q*_j on a set of single-dof joints, J = selection rows.

    q_target: {joint name: value} (those joints), or a sequence with one value per
    actuator in the plant's actuator order (every actuated joint). joint_weights: the
    per-joint row weights, same forms ({name: w} entries missing from it weigh 1).
    """

    default_name = "posture"

    def __init__(self, q_target, joint_weights=None, **kw):
        if "row_weights" in kw:
            raise TypeError("PostureTask: use joint_weights, not row_weights")
        super().__init__(**kw)
        self._joint_weights_spec = joint_weights
        self.set_target(q_target)
        self._plant = None

    def set_target(self, q_target) -> None:
        """New targets, same form and joints as at construction (dimension unchanged)."""
        first = not hasattr(self, "q_target")
        if isinstance(q_target, dict):
            if first:
                self.joint_names = list(q_target)
            elif self.joint_names is None or set(q_target) != set(self.joint_names):
                raise ValueError("PostureTask.set_target: not the joints of the task")
            vals = np.array([float(q_target[k]) for k in self.joint_names])
        else:
            vals = np.asarray(q_target, dtype=float).reshape(-1)
            if first:
                self.joint_names = None
            elif self.joint_names is not None or vals.shape != self.q_target.shape:
                raise ValueError("PostureTask.set_target: not the joints of the task")
        if not np.isfinite(vals).all():
            raise ValueError("PostureTask: q_target must be finite")
        self.q_target = vals

    @property
    def dim(self) -> int:
        return int(self.q_target.shape[0])

    def _resolve(self, plant) -> None:
        if self._plant is plant:
            return
        if self.joint_names is not None:
            joints = [plant.GetJointByName(n) for n in self.joint_names]
        else:
            na = plant.num_actuators()
            if self.q_target.shape[0] != na:
                raise ValueError(f"PostureTask: {self.q_target.shape[0]} targets for "
                                 f"{na} actuators")
            joints = [plant.get_joint_actuator(JointActuatorIndex(i)).joint()
                      for i in range(na)]
        for j in joints:
            if j.num_positions() != 1 or j.num_velocities() != 1:
                raise ValueError(f"PostureTask: joint {j.name()} is not single-dof")
        self.iq, self.iv, self._J, self._zero = _joint_rows(plant, joints)
        w = self._joint_weights_spec
        if w is None:
            self.row_weights = None
        elif isinstance(w, dict):
            names = [j.name() for j in joints]
            unknown = set(w) - set(names)
            if unknown:
                raise ValueError(f"PostureTask: joint_weights for joints not in the task: "
                                 f"{sorted(unknown)}")
            self.row_weights = np.array([float(w.get(n, 1.0)) for n in names])
        else:
            self.row_weights = np.asarray(w, dtype=float).reshape(len(joints)).copy()
        if self.row_weights is not None and np.any(self.row_weights < 0):
            raise ValueError("PostureTask: joint_weights must be >= 0")
        self._plant = plant

    def row_weight_vector(self, dim: Optional[int] = None) -> np.ndarray:
        if self._plant is None and self._joint_weights_spec is not None:
            raise RuntimeError("PostureTask: evaluate() once before row_weight_vector()")
        return super().row_weight_vector(dim)

    def evaluate(self, plant, context) -> TaskTerm:
        self._resolve(plant)
        q = plant.GetPositions(context)
        v = plant.GetVelocities(context)
        return TaskTerm(g=q[self.iq] - self.q_target, J=self._J, Jdot_v=self._zero,
                        g_dot=v[self.iv])


class _StoppingDamperTask(Task):
    """What the stopping dampers share (JointLimitDamperTask, PlaneClearanceDamperTask):
    the interaction, safety and minimum distances, and rows whose desired acceleration
    and per-row weights are set by evaluate() (self._desired, self._w) instead of the
    set-point law."""

    def __init__(self, interaction_distance: float, safety_distance: float,
                 min_distance: float, **kw):
        super().__init__(**kw)
        self.interaction_distance = float(interaction_distance)
        self.safety_distance = float(safety_distance)
        self.min_distance = float(min_distance)
        if not (0.0 <= self.safety_distance < self.interaction_distance):
            raise ValueError(f"task {self.name}: need 0 <= safety_distance < "
                             "interaction_distance")
        if not self.min_distance > 0:
            raise ValueError(f"task {self.name}: min_distance must be > 0")
        self._desired = None
        self._w = None

    def desired_acceleration(self, term: TaskTerm) -> np.ndarray:
        return self._desired

    def row_weight_vector(self, dim: Optional[int] = None) -> np.ndarray:
        if self._w is None:
            raise RuntimeError(f"task {self.name}: evaluate() before row_weight_vector()")
        return self.weight * self._w


class JointLimitDamperTask(_StoppingDamperTask):
    """Joints heading for a position limit decelerate so as to stop before it (beyond the
    paper, whose section V note rules out hard joint-limit constraints after an impact).

    One row per actuated single-dof joint: g = q_j, J = selection (the set-point law is
    replaced by the stopping deceleration below). For a joint moving towards a
    limit at distance d < interaction_distance, the row asks for the constant deceleration
    that stops it at safety_distance from the limit, qdd* = -v |v| / (2 max(d - d_s,
    min_distance)), with the row weight weight * clip((d_i - d) / (d_i - d_s), 0, 1)^2: 0
    at the interaction distance, the full weight inside the safety distance. Joints
    moving away from their limits, or far from them, weigh 0. A soft task, so it never
    makes the QP infeasible; the QP trades it against the others (with the PD gains as
    the only actuation of a selected joint, K e + B edot >= 0 can only resist a joint
    moving away from its frozen reference, which is the case that reaches a stop)."""

    default_name = "joint_limit_damper"

    def __init__(self, interaction_distance: float = 0.2, safety_distance: float = 0.05,
                 min_distance: float = 0.005, **kw):
        super().__init__(interaction_distance, safety_distance, min_distance, **kw)
        self.velocity_indices = None  # set_joints(): the rows that may weigh; None: all
        self._plant = None

    @property
    def dim(self) -> int:
        return 0 if self._plant is None else len(self.iq)

    def set_joints(self, velocity_indices=None) -> None:
        """Only the joints at these velocity indices get rows that weigh (None: every
        actuated joint); the task's dimension does not change."""
        self.velocity_indices = None if velocity_indices is None else \
            np.asarray(velocity_indices, dtype=int).copy()

    def _resolve(self, plant) -> None:
        if self._plant is plant:
            return
        joints = [plant.get_joint_actuator(JointActuatorIndex(i)).joint()
                  for i in range(plant.num_actuators())]
        joints = [j for j in joints if j.num_positions() == 1 and j.num_velocities() == 1]
        self.iq, self.iv, self._J, self._zero = _joint_rows(plant, joints)
        self.lower = plant.GetPositionLowerLimits()[self.iq]
        self.upper = plant.GetPositionUpperLimits()[self.iq]
        self._plant = plant

    def evaluate(self, plant, context) -> TaskTerm:
        self._resolve(plant)
        q = plant.GetPositions(context)[self.iq]
        v = plant.GetVelocities(context)[self.iv]
        d = np.where(v > 0, self.upper - q, q - self.lower)  # to the limit it heads for
        d_i, d_s = self.interaction_distance, self.safety_distance
        with np.errstate(invalid="ignore"):
            closeness = np.clip((d_i - d) / (d_i - d_s), 0.0, 1.0)
        closeness[~np.isfinite(d)] = 0.0
        closeness[v == 0] = 0.0
        self._w = closeness * closeness
        if self.velocity_indices is not None:
            self._w[~np.isin(self.iv, self.velocity_indices)] = 0.0
        self._desired = -v * np.abs(v) / (2.0 * np.maximum(d - d_s, self.min_distance))
        self._desired[self._w == 0] = 0.0
        return TaskTerm(g=q.copy(), J=self._J, Jdot_v=self._zero, g_dot=v)

class PlaneClearanceDamperTask(_StoppingDamperTask):
    """A body sphere heading for a plane decelerates so as to stop before it (beyond the
    paper: keeps the head off a wall the robot falls against).

    One row: g = n . (p - o) - radius, the signed distance of a sphere (centre p fixed in
    the body) to the plane (origin o, unit normal n); J = n^T J_p, Jdot_v = n . a_vp. While
    the sphere approaches (g_dot < 0) inside the interaction distance, the row asks for the
    constant deceleration that stops it at the safety distance, g_ddot* = g_dot^2 /
    (2 max(g - d_s, min_distance)), with the weight weight * clip((d_i - g) / (d_i - d_s),
    0, 1)^2 (0 at the interaction distance); otherwise the row weighs 0. A soft task, as
    JointLimitDamperTask: it never makes the QP infeasible."""

    default_name = "plane_clearance_damper"

    def __init__(self, frame, p_B, surface, radius: float = 0.0,
                 interaction_distance: float = 0.4, safety_distance: float = 0.05,
                 min_distance: float = 0.005, **kw):
        super().__init__(interaction_distance, safety_distance, min_distance, **kw)
        self.frame = _FrameRef(frame)
        self.p_B = _vec3(p_B, "p_B")
        self.surface = Plane.coerce(surface)
        self.radius = float(radius)

    @property
    def dim(self) -> int:
        return 1

    def set_surface(self, surface) -> None:
        self.surface = Plane.coerce(surface)

    def evaluate(self, plant, context) -> TaskTerm:
        F = self.frame.get(plant)
        W = plant.world_frame()
        n = self.surface.normal_W
        p_W = plant.CalcPointsPositions(context, F, self.p_B.reshape(3, 1), W).reshape(3)
        Jp = plant.CalcJacobianTranslationalVelocity(context, _kV, F, self.p_B, W, W)
        a_vp = plant.CalcBiasTranslationalAcceleration(context, _kV, F, self.p_B, W, W)
        J = (n @ Jp).reshape(1, -1)
        g = float(n @ (p_W - self.surface.origin_W)) - self.radius
        g_dot = float(J[0] @ plant.GetVelocities(context))
        d_i, d_s = self.interaction_distance, self.safety_distance
        closeness = min(1.0, max(0.0, (d_i - g) / (d_i - d_s))) if g_dot < 0 else 0.0
        self._w = np.array([closeness * closeness])
        self._desired = np.array([g_dot * g_dot / (2.0 * max(g - d_s, self.min_distance))
                                  if closeness > 0 else 0.0])
        return TaskTerm(g=np.array([g]), J=J, Jdot_v=np.array([float(n @ a_vp.reshape(3))]),
                        g_dot=np.array([g_dot]))


class ComTask(Task):
    """Centre of mass position: g = (c - c*)[axes], J = J_com[axes] (world).

    axes: the controlled world axes (indices 0, 1, 2). model_instances: the model
    instances (indices or names) whose CoM is controlled; None = the whole plant (pass the
    robot's instance when the plant also holds massive environment bodies).
    """

    default_name = "com"

    def __init__(self, target_W, axes: Sequence[int] = (0, 1, 2),
                 model_instances: Optional[Sequence[Union[int, str]]] = None, **kw):
        super().__init__(**kw)
        self.axes = np.array(sorted(set(int(a) for a in axes)), dtype=int)
        if self.axes.size == 0 or self.axes.min() < 0 or self.axes.max() > 2:
            raise ValueError(f"ComTask: axes must be a non-empty subset of (0, 1, 2), "
                             f"got {axes}")
        self.target_W = _vec3(target_W, "target_W")
        self._instances_spec = None if model_instances is None else list(model_instances)
        self._plant = None
        self._instances = None

    @property
    def dim(self) -> int:
        return int(self.axes.size)

    def set_target(self, target_W) -> None:
        self.target_W = _vec3(target_W, "target_W")

    def _resolve(self, plant):
        if self._plant is not plant:
            if self._instances_spec is None:
                self._instances = None
            else:
                self._instances = [plant.GetModelInstanceByName(m) if isinstance(m, str)
                                   else m for m in self._instances_spec]
            self._plant = plant
        return self._instances

    def evaluate(self, plant, context) -> TaskTerm:
        inst = self._resolve(plant)
        W = plant.world_frame()
        if inst is None:
            c = plant.CalcCenterOfMassPositionInWorld(context)
            Jc = plant.CalcJacobianCenterOfMassTranslationalVelocity(context, _kV, W, W)
            a = plant.CalcBiasCenterOfMassTranslationalAcceleration(context, _kV, W, W)
        else:
            c = plant.CalcCenterOfMassPositionInWorld(context, inst)
            Jc = plant.CalcJacobianCenterOfMassTranslationalVelocity(
                context, inst, _kV, W, W)
            a = plant.CalcBiasCenterOfMassTranslationalAcceleration(
                context, inst, _kV, W, W)
        ax = self.axes
        J = Jc[ax]
        self.last_com = np.asarray(c, dtype=float).reshape(3)
        return TaskTerm(g=(c - self.target_W)[ax], J=J, Jdot_v=np.asarray(a).reshape(3)[ax],
                        g_dot=J @ plant.GetVelocities(context))


class ComRelativePositionTask(ComTask):
    """A body point's position relative to the centre of mass: g = (p - c) - d* (world,
    3 rows), J = J_p - J_com, Jdot_v = a_p - a_com.

    In flight the CoM's acceleration is gravity whatever the joints do, so this is how a
    contactless QP places a foot where the CoM will be at touchdown (``FlightController``).
    ``set_target(d)`` gives the offset d* (world)."""

    default_name = "com_relative_position"

    def __init__(self, frame, p_B, offset_W=(0.0, 0.0, 0.0), model_instances=None, **kw):
        super().__init__(np.zeros(3), axes=(0, 1, 2), model_instances=model_instances, **kw)
        self.frame = _FrameRef(frame)
        self.p_B = _vec3(p_B, "p_B")
        self.offset_W = _vec3(offset_W, "offset_W")

    def set_target(self, offset_W) -> None:
        self.offset_W = _vec3(offset_W, "offset_W")

    def evaluate(self, plant, context) -> TaskTerm:
        com = super().evaluate(plant, context)  # target_W stays 0: g = c
        F = self.frame.get(plant)
        W = plant.world_frame()
        p_W = plant.CalcPointsPositions(context, F, self.p_B.reshape(3, 1), W).reshape(3)
        Jp = plant.CalcJacobianTranslationalVelocity(context, _kV, F, self.p_B, W, W)
        a_vp = plant.CalcBiasTranslationalAcceleration(context, _kV, F, self.p_B, W, W)
        J = Jp - com.J
        return TaskTerm(g=p_W - com.g - self.offset_W, J=J,
                        Jdot_v=a_vp.reshape(3) - com.Jdot_v,
                        g_dot=J @ plant.GetVelocities(context))


class CapturePointTask(ComTask):
    """Horizontal CoM acceleration from a capture-point law whose ZMP stays in the support.

    With omega = sqrt(g / h) (h: the CoM's height over the floor), the capture point (the
    divergent component of the linear inverted pendulum) is xi = c + c_dot / omega. The ZMP
    command zmp = xi + gain (xi - xi_ref) drives xi to xi_ref at the rate gain * omega; it
    is projected into the support polygon shrunk by `margin`, and the task asks for the
    pendulum's acceleration with that ZMP, c_ddot* = omega^2 (c - zmp). The request is one
    the contact forces can give (the ZMP is inside the support), unlike a CoM set point's
    kp (c* - c), which near a sole edge asks for a ZMP outside it. Where the capture point
    is already outside the support, the projected ZMP only slows the divergence: a step
    would be needed. ``set_support`` gives the polygon (CCW, world xy), the floor height
    and xi_ref each tick; ``last_zmp`` and ``last_clipped`` tell what the last request was.
    """

    default_name = "capture_point"

    def __init__(self, gravity: float, gain: float = 1.0, margin: float = 0.015,
                 model_instances=None, **kw):
        kw.setdefault("kp", 0.0)
        super().__init__(np.zeros(3), axes=(0, 1), model_instances=model_instances, **kw)
        if gravity <= 0 or gain < 0 or margin < 0:
            raise ValueError(f"task {self.name}: gravity > 0, gain >= 0 and margin >= 0")
        self.gravity = float(gravity)
        self.gain = float(gain)
        self.margin = float(margin)
        self._support = np.zeros((0, 2))
        self._floor = 0.0
        self._xi_ref = np.zeros(2)
        self.last_zmp = np.full(2, np.nan)
        self.last_clipped = False

    def set_support(self, polygon_xy: np.ndarray, floor_height: float, xi_ref) -> None:
        self._support = shrink_polygon(np.asarray(polygon_xy, dtype=float).reshape(-1, 2),
                                       self.margin)
        self._floor = float(floor_height)
        self._xi_ref = np.asarray(xi_ref, dtype=float).reshape(2)

    def omega(self) -> float:
        return math.sqrt(self.gravity / max(self.last_com[2] - self._floor, 0.05))

    def desired_acceleration(self, term: TaskTerm) -> np.ndarray:
        if len(self._support) == 0:
            raise ValueError(f"task {self.name}: set_support() before the first solve")
        w = self.omega()
        c, c_dot = self.last_com[:2], term.g_dot
        xi = c + c_dot / w
        command = xi + self.gain * (xi - self._xi_ref)
        zmp = project_into_polygon(self._support, command)
        self.last_zmp = zmp
        self.last_clipped = bool(np.linalg.norm(zmp - command) > 1e-9)
        return w * w * (c - zmp)
