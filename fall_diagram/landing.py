"""Search of landing points (paper IV-B) and the fall direction (paper IV-A, eq. 2).

Pure geometry on numpy arrays: no Simulator, no Diagram. ``plan_landing`` reads the points
it needs (feet, shoulders, torso) from a MultibodyPlant context; everything else takes plain
world-frame points and vectors. The method, and every choice it makes, is in
docs/landing.md.

Pipeline, once per control tick after the fall is detected:

1. ``fall_direction``: d_f from the CoM displacement since detection (eq. 2).
2. ``StickModel``: the robot as a rigid stick from the base point p0 to the mid-shoulder
   point, rotating in the vertical plane through p0 spanned by d_f and gravity, about the
   horizontal axis through p0 normal to that plane.
3. ``StickModel.shoulder_circle``: each shoulder's circular trajectory about that axis.
4. ``most_probable_impact_points``: the first forward intersection of each shoulder circle
   with each surface plane (MPIP).
5. ``closest_point``: each MPIP's best impact point (BIP) on its surface polygon.
6. ``select_landing``: the arm-workspace polyhedron (front or back) placed with its centroid
   on the MPIP; the highest admissible BIP, else the BIP nearest its MPIP.
"""

from __future__ import annotations

import dataclasses as dc
import json
import math
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

import numpy as np

from fall_diagram.layouts import LANDING_HAND

HANDS = ("r_hand", "l_hand")
# hand -> (arm key in the workspace data, shoulder frame)
HAND_ARM = {"r_hand": "right", "l_hand": "left"}
HAND_SHOULDER = {"r_hand": "r_shoulder", "l_hand": "l_shoulder"}
DEFAULT_GRAVITY = (0.0, 0.0, -9.81)

# Frames plan_landing reads (HRP-4 names; override with plan_landing(frame_names=...)).
DEFAULT_FRAMES = {
    "torso": "torso",
    "r_shoulder": "r_shoulder",
    "l_shoulder": "l_shoulder",
    "r_sole": "r_sole",
    "l_sole": "l_sole",
}



def _vec3(v, what: str = "vector") -> np.ndarray:
    a = np.asarray(v, dtype=float).reshape(-1)
    if a.shape != (3,):
        raise ValueError(f"{what} must have 3 components, got shape {np.shape(v)}")
    return a


def _unit(v, what: str = "vector", tol: float = 1e-12) -> np.ndarray:
    a = _vec3(v, what)
    n = float(np.linalg.norm(a))
    if not n > tol:
        raise ValueError(f"{what} has zero length")
    return a / n


def _up(gravity_W) -> np.ndarray:
    """The unit vertical, opposite to gravity."""
    return -_unit(gravity_W, "gravity")


def height(p_W, gravity_W=DEFAULT_GRAVITY) -> float:
    """The vertical coordinate of a point: its component along -gravity."""
    return float(np.dot(_vec3(p_W, "point"), _up(gravity_W)))


def rotation_about_axis(axis_W, angle: float) -> np.ndarray:
    """Rotation matrix of ``angle`` (rad, right-handed) about the unit ``axis_W``."""
    a = _unit(axis_W, "axis")
    K = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    return np.eye(3) + math.sin(angle) * K + (1.0 - math.cos(angle)) * (K @ K)


# --- fall direction (IV-A) --------------------------------------------------------------


def fall_direction(
    com_now_W,
    com_at_detection_W,
    previous=None,
    gravity_W=DEFAULT_GRAVITY,
    tol: float = 1e-9,
) -> np.ndarray | None:
    """Paper eq. (2): the unit direction of the CoM displacement since fall detection.

    Both CoM positions are projected on the plane normal to gravity (the paper's D_0; the
    plane's offset cancels in the difference), so the result is horizontal. When the
    projected displacement is shorter than ``tol`` (m) the direction is undefined: returns
    ``previous`` (made horizontal and unit) if given, else None.
    """
    up = _up(gravity_W)
    d = _vec3(com_now_W, "com_now_W") - _vec3(com_at_detection_W, "com_at_detection_W")
    d = d - np.dot(d, up) * up
    n = float(np.linalg.norm(d))
    if n > tol:
        return d / n
    if previous is None:
        return None
    p = _vec3(previous, "previous")
    p = p - np.dot(p, up) * up
    n = float(np.linalg.norm(p))
    return p / n if n > tol else None


# --- surfaces ---------------------------------------------------------------------------


@dc.dataclass
class Surface:
    """A planar convex impact surface of the environment (paper IV-B, "step 2)").

    Attributes:
        name: label used in logs.
        vertices_W: (N, 3) polygon vertices in the world frame, counter-clockwise seen from
            the normal side (from the free space above the surface).
        normal_W: unit normal pointing to the free side.
        friction: Coulomb friction coefficient (carried for the later stages; the landing
            search does not use it).
    """

    name: str
    vertices_W: np.ndarray
    normal_W: np.ndarray
    friction: float = 0.7

    def __post_init__(self):
        V = np.asarray(self.vertices_W, dtype=float)
        if V.ndim != 2 or V.shape[1] != 3 or V.shape[0] < 3:
            raise ValueError(f"surface '{self.name}': vertices_W must be (N >= 3, 3)")
        n = _unit(self.normal_W, f"surface '{self.name}' normal")
        scale = max(1.0, float(np.max(np.abs(V))))
        off = (V - V[0]) @ n
        if np.max(np.abs(off)) > 1e-6 * scale:
            raise ValueError(
                f"surface '{self.name}': vertices are not in one plane normal to normal_W"
            )
        # Convex and counter-clockwise about n: every turn (e_i x e_{i+1}) . n >= 0.
        E = np.roll(V, -1, axis=0) - V
        turns = np.cross(E, np.roll(E, -1, axis=0)) @ n
        if np.any(turns < -1e-9 * scale**2) or np.sum(turns) <= 0.0:
            raise ValueError(
                f"surface '{self.name}': the polygon is not convex and counter-clockwise seen "
                "from the normal side"
            )
        self.vertices_W = V
        self.normal_W = n
        self.friction = float(self.friction)

    @property
    def offset(self) -> float:
        """d of the plane n . x = d."""
        return float(np.dot(self.normal_W, self.vertices_W[0]))

    @property
    def centroid_W(self) -> np.ndarray:
        return self.vertices_W.mean(axis=0)

    def signed_distance_to_plane(self, p_W) -> float:
        """Distance of a point from the surface plane, positive on the free side."""
        return float(np.dot(self.normal_W, _vec3(p_W, "point"))) - self.offset

    def contains(self, p_W, tol: float = 1e-9) -> bool:
        """Whether the projection of a point on the plane lies in the polygon."""
        p = _vec3(p_W, "point")
        V = self.vertices_W
        E = np.roll(V, -1, axis=0) - V
        # inward edge normals: n x e (counter-clockwise polygon)
        inward = np.cross(self.normal_W, E)
        return bool(
            np.all(np.einsum("ij,ij->i", inward, p - V) >= -tol * np.linalg.norm(E, axis=1))
        )

    @staticmethod
    def from_rectangle(
        name: str,
        center,
        x_axis,
        y_axis,
        size_x: float,
        size_y: float,
        friction: float = 0.7,
    ) -> Surface:
        """A rectangle of ``size_x`` by ``size_y`` centred at ``center``.

        ``x_axis`` and ``y_axis`` span the plane (y is re-orthogonalized against x); the
        normal is x cross y.
        """
        c = _vec3(center, "center")
        ex = _unit(x_axis, "x_axis")
        ey = _vec3(y_axis, "y_axis")
        ey = _unit(ey - np.dot(ey, ex) * ex, "y_axis (orthogonal to x_axis)")
        hx, hy = 0.5 * float(size_x), 0.5 * float(size_y)
        if not (hx > 0 and hy > 0):
            raise ValueError(f"surface '{name}': sizes must be > 0")
        V = np.array(
            [
                c - hx * ex - hy * ey,
                c + hx * ex - hy * ey,
                c + hx * ex + hy * ey,
                c - hx * ex + hy * ey,
            ]
        )
        return Surface(name, V, np.cross(ex, ey), friction)


# face -> (in-plane x, in-plane y, normal) as box-frame axis indices with signs; x cross y
# is the outward normal.
_BOX_FACES = {
    "top": ((0, 1), (1, 1), (2, 1)),
    "bottom": ((1, 1), (0, 1), (2, -1)),
    "front": ((1, 1), (2, 1), (0, 1)),
    "back": ((2, 1), (1, 1), (0, -1)),
    "left": ((2, 1), (0, 1), (1, 1)),
    "right": ((0, 1), (2, 1), (1, -1)),
}


def _as_matrix(X_WB) -> np.ndarray:
    if hasattr(X_WB, "GetAsMatrix4"):
        return np.asarray(X_WB.GetAsMatrix4(), dtype=float)
    M = np.asarray(X_WB, dtype=float)
    if M.shape != (4, 4):
        raise ValueError("X_WB must be a RigidTransform or a 4x4 homogeneous matrix")
    return M


def box_surfaces(
    name: str,
    X_WB,
    size,
    friction: float = 0.7,
    faces: Sequence[str] = ("top", "front", "back", "left", "right"),
) -> list[Surface]:
    """Faces of a box as Surfaces with outward normals, named ``"{name}/{face}"``.

    ``X_WB`` (RigidTransform or 4x4) places the box centre; ``size`` is its full extent along
    the box x (front/back), y (left/right) and z (top/bottom) axes. No bottom face unless
    asked for: it faces the ground.
    """
    M = _as_matrix(X_WB)
    R, p = M[:3, :3], M[:3, 3]
    s = np.asarray(size, dtype=float).reshape(3)
    out = []
    for face in faces:
        if face not in _BOX_FACES:
            raise ValueError(f"unknown box face '{face}' (one of {', '.join(_BOX_FACES)})")
        (ix, sx), (iy, sy), (iz, sz) = _BOX_FACES[face]
        center = p + sz * 0.5 * s[iz] * R[:, iz]
        out.append(
            Surface.from_rectangle(
                f"{name}/{face}", center, sx * R[:, ix], sy * R[:, iy], s[ix], s[iy], friction
            )
        )
    return out


def closest_point(surface: Surface, p_W) -> np.ndarray:
    """The point of the surface polygon closest to ``p_W`` (paper IV-B: the BIP of an MPIP).

    Projects on the plane; a projection inside the polygon is the answer, otherwise the
    closest point of the polygon's boundary (the polygon is convex).
    """
    p = _vec3(p_W, "point")
    n = surface.normal_W
    q = p - (np.dot(n, p) - surface.offset) * n
    if surface.contains(q):
        return q
    V = surface.vertices_W
    E = np.roll(V, -1, axis=0) - V
    t = np.einsum("ij,ij->i", q - V, E) / np.einsum("ij,ij->i", E, E)
    C = V + np.clip(t, 0.0, 1.0)[:, None] * E
    return C[int(np.argmin(np.linalg.norm(C - q, axis=1)))].copy()


def surface_touched(surfaces: Sequence[Surface], p_W, reach: float = 0.1) -> Surface | None:
    """The surface a contact at ``p_W`` is on: the one whose polygon is nearest to the
    point, if it is within ``reach`` (m); None otherwise. The post-impact QP takes its
    normal as the contact's (a hand on a wall is pushed horizontally, not up)."""
    p = _vec3(p_W, "point")
    best, best_d = None, float(reach)
    for s in surfaces:
        d = float(np.linalg.norm(closest_point(s, p) - p))
        if d <= best_d:
            best, best_d = s, d
    return best


def on_touched_face(points: Sequence, X_WB, surfaces: Sequence[Surface]) -> list:
    """The contact points (``qp_core.ContactPoint``, all on one body whose world pose is
    X_WB) with the normal of the surface their centroid touches (``surface_touched``);
    unchanged where no surface is within reach or none is given."""
    points = list(points)
    if not points or not surfaces:
        return points
    centroid = X_WB.multiply(np.mean([p.p_BC for p in points], axis=0))
    surface = surface_touched(surfaces, centroid)
    if surface is None:
        return points
    n = surface.normal_W.tolist()
    return [dc.replace(p, p_BC=list(p.p_BC), normal_W=n) for p in points]


# --- the falling stick (IV-B) ------------------------------------------------------------


@dc.dataclass
class Circle:
    """A point's circular trajectory: p(theta) = center + radius (cos theta e1 + sin theta e2).

    theta is the rotation (rad) about ``axis_W`` from the current position ``start_W``
    (theta = 0); e1 points from the centre to the start, e2 = axis x e1 is the direction
    of motion at the start.
    """

    center_W: np.ndarray
    axis_W: np.ndarray
    radius: float
    start_W: np.ndarray

    @property
    def e1(self) -> np.ndarray:
        if self.radius <= 0.0:
            return np.zeros(3)
        return (self.start_W - self.center_W) / self.radius

    @property
    def e2(self) -> np.ndarray:
        return np.cross(self.axis_W, self.e1)

    def point(self, theta: float) -> np.ndarray:
        return self.center_W + self.radius * (math.cos(theta) * self.e1 + math.sin(theta) * self.e2)

    def tangent(self, theta: float) -> np.ndarray:
        """dp/dtheta."""
        return self.radius * (-math.sin(theta) * self.e1 + math.cos(theta) * self.e2)


class StickModel:
    """The falling robot as a rigid stick (paper IV-B, Fig. 2), fitted to the current state.

    The stick runs from the base point ``p0_W`` (a contact point, or the projection on the
    ground of the nearest foot point) to the mid-shoulder point ``p_top_W``. It lives in the
    vertical plane through p0 spanned by the fall direction d_f (made horizontal and unit)
    and gravity, and rotates about the axis through p0 normal to that plane,

        axis = normalize(up x d_f),  up = -gravity / |gravity|,

    with the sign chosen so that a positive rotation moves the top of an upright stick
    towards d_f and then downwards (axis x up = d_f). Re-fit it every tick.
    """

    def __init__(self, p0_W, p_top_W, d_f_W, gravity_W=DEFAULT_GRAVITY):
        self.p0_W = _vec3(p0_W, "p0_W").copy()
        self.p_top_W = _vec3(p_top_W, "p_top_W").copy()
        self.gravity_W = _vec3(gravity_W, "gravity_W").copy()
        self.up_W = _up(self.gravity_W)
        d = _vec3(d_f_W, "d_f_W")
        d = d - np.dot(d, self.up_W) * self.up_W
        self.d_f_W = _unit(d, "d_f_W (horizontal part)")
        self.axis_W = _unit(np.cross(self.up_W, self.d_f_W), "stick axis")

    @property
    def length(self) -> float:
        """|top - p0|: the stick length (paper: "distance between the latter point and the
        middle of the two shoulders")."""
        return float(np.linalg.norm(self.p_top_W - self.p0_W))

    @property
    def top_in_plane_W(self) -> np.ndarray:
        """The stick's top in its plane: the top projected on the stick plane, at the stick's
        length from p0 (equal to p_top_W when the top is in the plane)."""
        r = self.p_top_W - self.p0_W
        r_in = r - np.dot(r, self.axis_W) * self.axis_W
        n = float(np.linalg.norm(r_in))
        if n < 1e-12:
            return self.p0_W + self.length * self.up_W
        return self.p0_W + self.length * r_in / n

    @property
    def angle_from_vertical(self) -> float:
        """The stick's inclination in its plane (rad), positive towards d_f."""
        r = self.p_top_W - self.p0_W
        return math.atan2(float(np.dot(r, self.d_f_W)), float(np.dot(r, self.up_W)))

    def rotation(self, theta: float) -> np.ndarray:
        """The rigid rotation of the falling stick by theta about its axis."""
        return rotation_about_axis(self.axis_W, theta)

    def rotate_point(self, p_W, theta: float) -> np.ndarray:
        return self.p0_W + self.rotation(theta) @ (_vec3(p_W, "point") - self.p0_W)

    def shoulder_circle(self, p_shoulder_W) -> Circle:
        """A point's trajectory when the robot rotates rigidly with the stick: a circle in
        the plane normal to the axis, centred at the point's projection on the axis."""
        p = _vec3(p_shoulder_W, "p_shoulder_W")
        c = self.p0_W + np.dot(p - self.p0_W, self.axis_W) * self.axis_W
        return Circle(c, self.axis_W.copy(), float(np.linalg.norm(p - c)), p.copy())

    def impact_frame(self, theta: float, front: bool) -> np.ndarray:
        """R_WF: the fall-aligned frame the arm polyhedra are placed in at rotation theta.

        z_F is the stick direction rotated by theta (the upper body along the stick), y_F
        the stick axis for a front fall (the torso faces d_f, its left is the axis) or its
        opposite for a back fall, x_F = y_F x z_F (the torso's forward axis). At theta = 0
        with an upright stick and d_f = +x: identity for a front fall.
        """
        r = self.top_in_plane_W - self.p0_W
        n = float(np.linalg.norm(r))
        z = self.rotation(theta) @ (r / n if n > 1e-12 else self.up_W)
        y = self.axis_W if front else -self.axis_W
        x = np.cross(y, z)
        return np.column_stack([x, y, z])


# --- MPIP and BIP ------------------------------------------------------------------------


@dc.dataclass
class ImpactPoint:
    """A most probable impact point: where a shoulder circle meets a surface plane."""

    surface_index: int
    surface_name: str
    angle: float  # rotation (rad) from the current position to the intersection
    mpip_W: np.ndarray


def circle_plane_intersections(
    circle: Circle,
    normal_W,
    offset: float,
    max_angle: float = math.pi,
    entering_only: bool = True,
    eps: float = 1e-9,
) -> list[float]:
    """Rotation angles theta in (0, max_angle] where the circle meets the plane n . x = d,
    increasing. With ``entering_only`` only crossings from the free side (n . x > d) into
    the plane are kept (n . dp/dtheta <= 0), tangent touches included."""
    if circle.radius <= eps:
        return []
    n = _unit(normal_W, "normal")
    A = float(np.dot(n, circle.e1))
    B = float(np.dot(n, circle.e2))
    C = (float(offset) - float(np.dot(n, circle.center_W))) / circle.radius
    rho = math.hypot(A, B)
    if rho < eps or abs(C) > rho * (1.0 + eps):
        return []  # circle parallel to the plane, or missing it
    phi = math.atan2(B, A)
    alpha = math.acos(max(-1.0, min(1.0, C / rho)))
    out = []
    for theta in {phi - alpha, phi + alpha}:
        theta = theta % (2.0 * math.pi)
        if theta <= eps:
            theta += 2.0 * math.pi  # the current position is not "forward"
        if theta > max_angle + eps:
            continue
        if entering_only and float(np.dot(n, circle.tangent(theta))) > eps * circle.radius:
            continue
        out.append(theta)
    return sorted(out)


def most_probable_impact_points(
    circle: Circle,
    surfaces: Sequence[Surface],
    max_angle: float = math.pi,
    entering_only: bool = True,
) -> list[ImpactPoint]:
    """The MPIPs of one shoulder (paper IV-B): for each surface plane, the first forward
    intersection of the shoulder's circle with it (rotation in (0, max_angle]), none when
    the circle misses the plane. The intersection may lie outside the surface polygon."""
    out = []
    for i, s in enumerate(surfaces):
        thetas = circle_plane_intersections(
            circle, s.normal_W, s.offset, max_angle=max_angle, entering_only=entering_only
        )
        if thetas:
            theta = thetas[0]
            p = circle.point(theta)
            # snap onto the plane (removes the round-off of the trigonometry)
            p = p - (np.dot(s.normal_W, p) - s.offset) * s.normal_W
            out.append(ImpactPoint(i, s.name, theta, p))
    return out


# --- arm workspace polyhedra -------------------------------------------------------------


@dc.dataclass
class Polyhedron:
    """A convex polyhedron {x : A x <= b} with its vertices and volume centroid.

    Coordinates: the hand point relative to its shoulder frame, in the torso frame (x
    forward, y left, z up), for the arm workspace polyhedra.
    """

    vertices: np.ndarray  # (V, 3)
    A: np.ndarray  # (F, 3), unit rows
    b: np.ndarray  # (F,)
    centroid: np.ndarray  # (3,)
    volume: float = float("nan")

    def __post_init__(self):
        self.vertices = np.asarray(self.vertices, dtype=float).reshape(-1, 3)
        self.A = np.asarray(self.A, dtype=float).reshape(-1, 3)
        self.b = np.asarray(self.b, dtype=float).reshape(-1)
        self.centroid = _vec3(self.centroid, "centroid")
        self.volume = float(self.volume)
        if self.A.shape[0] != self.b.shape[0]:
            raise ValueError("polyhedron: A and b have different numbers of rows")

    def contains(self, points, tol: float = 1e-9) -> np.ndarray | bool:
        """Whether points (3,) or (N, 3) satisfy A x <= b + tol."""
        P = np.asarray(points, dtype=float)
        inside = np.all(P.reshape(-1, 3) @ self.A.T <= self.b + tol, axis=1)
        return bool(inside[0]) if P.ndim == 1 else inside

    def to_dict(self) -> dict:
        return {
            "num_vertices": int(self.vertices.shape[0]),
            "num_faces": int(self.A.shape[0]),
            "volume": self.volume,
            "centroid": self.centroid.tolist(),
            "vertices": self.vertices.tolist(),
            "A": self.A.tolist(),
            "b": self.b.tolist(),
        }

    @staticmethod
    def from_dict(d: Mapping) -> Polyhedron:
        return Polyhedron(
            d["vertices"], d["A"], d["b"], d["centroid"], d.get("volume", float("nan"))
        )

    @staticmethod
    def box(lower, upper) -> Polyhedron:
        """An axis-aligned box (for tests and hand-made workspaces)."""
        lo, hi = _vec3(lower, "lower"), _vec3(upper, "upper")
        A = np.vstack([np.eye(3), -np.eye(3)])
        b = np.concatenate([hi, -lo])
        V = np.array(
            [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
        )
        return Polyhedron(V, A, b, 0.5 * (lo + hi), float(np.prod(hi - lo)))


def polyhedron_volume_centroid(vertices, A, b, tol: float = 1e-7) -> tuple[float, np.ndarray]:
    """Volume and volume centroid of a convex polyhedron from its vertices and facets.

    Each facet (a row of A x <= b, duplicates of one plane counted once) is the polygon of
    the vertices on it, fanned into tetrahedra with an interior point.
    """
    V = np.asarray(vertices, dtype=float).reshape(-1, 3)
    A = np.asarray(A, dtype=float).reshape(-1, 3)
    b = np.asarray(b, dtype=float).reshape(-1)
    A, b = dedupe_halfspaces(A, b)
    interior = V.mean(axis=0)
    vol = 0.0
    moment = np.zeros(3)
    for a, bi in zip(A, b):
        F = V[np.abs(V @ a - bi) <= tol]
        if len(F) < 3:
            continue
        fc = F.mean(axis=0)
        e1 = F[int(np.argmax(np.linalg.norm(F - fc, axis=1)))] - fc
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(a, e1)
        F = F[np.argsort(np.arctan2((F - fc) @ e2, (F - fc) @ e1))]
        for j in range(1, len(F) - 1):
            v = (
                abs(
                    np.linalg.det(np.array([F[0] - interior, F[j] - interior, F[j + 1] - interior]))
                )
                / 6.0
            )
            vol += v
            moment += v * (interior + F[0] + F[j] + F[j + 1]) / 4.0
    if vol <= 0.0:
        return 0.0, interior
    return vol, moment / vol


def dedupe_halfspaces(A, b, tol: float = 1e-9) -> tuple[np.ndarray, np.ndarray]:
    """Rows of A x <= b normalized to unit normals, near-duplicate planes removed."""
    A = np.asarray(A, dtype=float).reshape(-1, 3)
    b = np.asarray(b, dtype=float).reshape(-1)
    n = np.linalg.norm(A, axis=1)
    keep = n > 0
    A, b = A[keep] / n[keep, None], b[keep] / n[keep]
    Ab = np.column_stack([A, b])
    keep = np.ones(len(Ab), dtype=bool)
    for i in range(1, len(Ab)):
        keep[i] = not np.any(np.all(np.abs(Ab[:i][keep[:i]] - Ab[i]) <= tol, axis=1))
    return A[keep], b[keep]


@dc.dataclass
class ArmWorkspace:
    """The arms' reachable-workspace polyhedra (paper IV-B), split by the coronal plane.

    ``polyhedra[arm][side]`` with arm "right"/"left" and side "front"/"back";
    ``arm_info[arm]`` what else the data file says of an arm (joints, limits, frames);
    ``metadata`` how the data was made (command, model hash, samples).
    """

    polyhedra: dict[str, dict[str, Polyhedron]]
    metadata: dict = dc.field(default_factory=dict)
    arm_info: dict[str, dict] = dc.field(default_factory=dict)

    def polyhedron(self, hand: str, front: bool) -> Polyhedron:
        arm = HAND_ARM.get(hand, hand)
        return self.polyhedra[arm]["front" if front else "back"]

    def to_dict(self) -> dict:
        d = dict(self.metadata)
        d["arms"] = {}
        for arm, sides in self.polyhedra.items():
            entry = dict(self.arm_info.get(arm, {}))
            entry.update({side: p.to_dict() for side, p in sides.items()})
            d["arms"][arm] = entry
        return d

    @staticmethod
    def from_dict(d: Mapping) -> ArmWorkspace:
        polyhedra, info = {}, {}
        for arm, entry in d["arms"].items():
            polyhedra[arm] = {side: Polyhedron.from_dict(entry[side]) for side in ("front", "back")}
            info[arm] = {k: v for k, v in entry.items() if k not in ("front", "back")}
        meta = {k: v for k, v in d.items() if k != "arms"}
        return ArmWorkspace(polyhedra, meta, info)

    @staticmethod
    def from_json(path: str | Path) -> ArmWorkspace:
        with open(path) as f:
            return ArmWorkspace.from_dict(json.load(f))

    @staticmethod
    def boxes(front_lower, front_upper, back_lower, back_upper) -> ArmWorkspace:
        """The same box polyhedra for both arms (for tests and hand-made workspaces)."""
        f = Polyhedron.box(front_lower, front_upper)
        b = Polyhedron.box(back_lower, back_upper)
        return ArmWorkspace({arm: {"front": f, "back": b} for arm in ("right", "left")})


# --- selection ---------------------------------------------------------------------------


@dc.dataclass
class LandingCandidate:
    """One (MPIP, BIP) pair of a hand, with the polyhedron test."""

    surface_index: int
    surface_name: str
    angle: float
    mpip_W: np.ndarray
    bip_W: np.ndarray
    distance: float  # |BIP - MPIP|
    height: float  # vertical coordinate of the BIP
    inside: bool  # segment MPIP->BIP inside the placed polyhedron


def _nan3() -> np.ndarray:
    return np.full(3, np.nan)


@dc.dataclass
class HandLandingPlan:
    """The landing point chosen for one hand.

    ``admissible`` is True when the polyhedron rule chose it (the segment MPIP->BIP lies in
    the placed workspace polyhedron), False when it is the nearest-BIP fallback. A hand
    with no MPIP at all has ``surface_index`` -1 and NaN points.
    """

    hand: str
    surface_index: int
    surface_name: str | None
    mpip_W: np.ndarray
    bip_W: np.ndarray
    admissible: bool
    front: bool
    distance: float
    angle: float = float("nan")
    candidates: tuple[LandingCandidate, ...] = ()
    # The paper's BIP (the shoulder circle's) when the time-reachable rule moved bip_W
    # (``reach_in_time``); None when bip_W is the paper's.
    paper_bip_W: np.ndarray | None = None

    @property
    def found(self) -> bool:
        return self.surface_index >= 0

    @property
    def reach_limited(self) -> bool:
        """Whether bip_W is the time-reachable point instead of the paper's BIP."""
        return self.paper_bip_W is not None

    def vector(self) -> np.ndarray:
        """The values of layouts.LANDING_HAND (9)."""
        return LANDING_HAND.pack(surface_index=float(self.surface_index), mpip=self.mpip_W,
                                 bip=self.bip_W, admissible=float(self.admissible),
                                 front=float(self.front))

    def paper_bip(self) -> np.ndarray:
        """The paper's BIP: bip_W unless the time-reachable rule moved it."""
        return self.bip_W if self.paper_bip_W is None else self.paper_bip_W


@dc.dataclass
class LandingPlan:
    """Landing points of both hands, with the stick they come from.

    ``valid`` is False for the placeholder the LeafSystem outputs before a fall is detected
    (``bool(plan)`` is ``plan.valid``).
    """

    hands: dict[str, HandLandingPlan]
    p0_W: np.ndarray
    top_W: np.ndarray
    axis_W: np.ndarray
    d_f_W: np.ndarray
    front: bool
    valid: bool = True

    def __bool__(self) -> bool:
        return self.valid

    @staticmethod
    def invalid() -> LandingPlan:
        return LandingPlan({}, _nan3(), _nan3(), _nan3(), _nan3(), False, valid=False)

    def vector(self, hands: Sequence[str] = HANDS) -> np.ndarray:
        """layouts.landing_layout(hands): LANDING_HAND per hand, concatenated (18 for the
        two hands), then each hand's paper BIP ("<hand>.paper_bip": equal to its BIP unless
        the time-reachable rule moved it); a missing hand (or an invalid plan) gives
        surface index -1, NaN points, 0 flags."""
        return np.concatenate(
            [self.hands[h].vector() if h in self.hands else LANDING_HAND.defaults()
             for h in hands]
            + [self.hands[h].paper_bip() if h in self.hands else np.full(3, np.nan)
               for h in hands])


def placed_contains(
    polyhedron: Polyhedron, anchor_W, R_WF: np.ndarray, points_W, tol: float = 1e-9
) -> np.ndarray | bool:
    """Whether world points lie in the polyhedron placed with its centroid on ``anchor_W``
    and its axes along the columns of ``R_WF``."""
    P = np.asarray(points_W, dtype=float)
    local = polyhedron.centroid + (P.reshape(-1, 3) - _vec3(anchor_W, "anchor")) @ np.asarray(R_WF)
    inside = polyhedron.contains(local, tol)
    return bool(inside[0]) if P.ndim == 1 else inside


def landing_candidates(
    circle: Circle,
    surfaces: Sequence[Surface],
    polyhedron: Polyhedron,
    frame_at: Callable[[float], np.ndarray],
    gravity_W=DEFAULT_GRAVITY,
    entering_only: bool = True,
    tol: float = 1e-9,
) -> list[LandingCandidate]:
    """MPIP, BIP and polyhedron test for every surface one shoulder circle meets.

    ``frame_at(theta)`` gives R_WF, the orientation of the polyhedron placed at an MPIP
    reached after a rotation theta. The polyhedron is convex, so the segment MPIP->BIP is
    inside iff both endpoints are (the MPIP is the placed centroid, inside by construction,
    and is tested anyway).
    """
    up = _up(gravity_W)
    out = []
    for ip in most_probable_impact_points(circle, surfaces, entering_only=entering_only):
        bip = closest_point(surfaces[ip.surface_index], ip.mpip_W)
        R_WF = frame_at(ip.angle)
        inside = placed_contains(polyhedron, ip.mpip_W, R_WF, np.vstack([ip.mpip_W, bip]), tol)
        out.append(
            LandingCandidate(
                surface_index=ip.surface_index,
                surface_name=ip.surface_name,
                angle=ip.angle,
                mpip_W=ip.mpip_W,
                bip_W=bip,
                distance=float(np.linalg.norm(bip - ip.mpip_W)),
                height=float(np.dot(bip, up)),
                inside=bool(np.all(inside)),
            )
        )
    return out


def select_landing(
    candidates: Sequence[LandingCandidate], height_tol: float = 1e-9
) -> tuple[LandingCandidate | None, bool]:
    """The paper's choice among a hand's BIPs: the highest admissible BIP (ties: the
    nearest to its MPIP); if none is admissible, the BIP nearest its MPIP. Returns
    (candidate or None when there is none, admissible)."""
    if not candidates:
        return None, False
    admissible = [c for c in candidates if c.inside]
    if admissible:
        top = max(c.height for c in admissible)
        best = min(
            (c for c in admissible if c.height >= top - height_tol), key=lambda c: c.distance
        )
        return best, True
    return min(candidates, key=lambda c: c.distance), False


def plan_hand(
    hand: str,
    stick: StickModel,
    p_shoulder_W,
    surfaces: Sequence[Surface],
    workspace: ArmWorkspace,
    front: bool,
    orientation: str = "fall",
    R_WT=None,
    entering_only: bool = True,
    tol: float = 1e-9,
) -> HandLandingPlan:
    """One hand's landing point from its shoulder point and the stick.

    ``orientation`` of the placed polyhedron: "fall" (``StickModel.impact_frame``, default)
    or "torso" (the current torso orientation ``R_WT`` rotated with the stick to the impact:
    R(axis, theta) R_WT).
    """
    poly = workspace.polyhedron(hand, front)
    if orientation == "fall":

        def frame_at(theta: float) -> np.ndarray:
            return stick.impact_frame(theta, front)
    elif orientation == "torso":
        if R_WT is None:
            raise ValueError("orientation 'torso' needs R_WT")
        R0 = np.asarray(R_WT, dtype=float).reshape(3, 3)

        def frame_at(theta: float) -> np.ndarray:
            return stick.rotation(theta) @ R0
    else:
        raise ValueError(f"orientation must be 'fall' or 'torso', got '{orientation}'")
    circle = stick.shoulder_circle(p_shoulder_W)
    cands = landing_candidates(
        circle, surfaces, poly, frame_at, stick.gravity_W, entering_only=entering_only, tol=tol
    )
    best, ok = select_landing(cands)
    if best is None:
        return HandLandingPlan(hand, -1, None, _nan3(), _nan3(), False, front, float("nan"))
    return HandLandingPlan(
        hand, best.surface_index, best.surface_name, best.mpip_W.copy(), best.bip_W.copy(),
        ok, front, best.distance, best.angle, tuple(cands),
    )  # fmt: skip


def is_front_fall(R_WT, d_f_W, up_W=(0.0, 0.0, 1.0)) -> bool:
    """Front fall when the torso's lateral axis (y) is nearer the front fall's target for
    it, up x d_f, than the back fall's, -(up x d_f): the nearer of the orientation task's
    two targets (IV-C.1, Fig. 3; docs/landing.md). For an upright torso this is its
    forward axis (x) pointing along d_f; unlike x, y stays put as the torso pitches into
    a front or back fall, where x tips towards the vertical and its horizontal part, by
    which the choice was made before, shrinks to noise late in a fall."""
    R = np.asarray(R_WT, dtype=float).reshape(3, 3)
    target = np.cross(np.asarray(up_W, dtype=float), _vec3(d_f_W, "d_f"))
    return bool(np.dot(R[:, 1], target) > 0.0)


def plan_landing_from_points(
    p0_W,
    shoulders_W: Mapping[str, np.ndarray],
    d_f_W,
    surfaces: Sequence[Surface],
    workspace: ArmWorkspace,
    R_WT=None,
    front: bool | None = None,
    gravity_W=DEFAULT_GRAVITY,
    orientation: str = "fall",
    entering_only: bool = True,
    tol: float = 1e-9,
) -> LandingPlan:
    """``plan_landing`` on plain points: the base point, the shoulder point of each hand
    ({"r_hand": p_r_shoulder, "l_hand": p_l_shoulder}) and the torso orientation R_WT
    (needed when ``front`` is None, for the front/back rule, or for orientation "torso")."""
    shoulders = {h: _vec3(p, f"shoulder of {h}") for h, p in shoulders_W.items()}
    top = np.mean(list(shoulders.values()), axis=0)
    stick = StickModel(p0_W, top, d_f_W, gravity_W)
    if front is None:
        if R_WT is None:
            raise ValueError("give R_WT or front")
        front = is_front_fall(R_WT, stick.d_f_W, stick.up_W)
    hands = {
        h: plan_hand(h, stick, p, surfaces, workspace, bool(front), orientation, R_WT,
                     entering_only, tol)
        for h, p in shoulders.items()
    }  # fmt: skip
    return LandingPlan(
        hands, stick.p0_W, stick.p_top_W, stick.axis_W, stick.d_f_W, bool(front), valid=True
    )


# --- the time-reachable BIP (beyond the paper) --------------------------------------------


def pendulum_rotation_time(
    phi0: float, omega0: float, dtheta: float, g: float, length: float, steps: int = 32
) -> float:
    """Time (s) a point-mass inverted pendulum on a fixed pivot takes to turn by a further
    ``dtheta`` (rad, >= 0) from the inclination ``phi0`` (rad from the vertical, positive
    towards the fall) at the rate ``omega0`` (rad/s): phi'' = (g / l) sin phi, so
    phi'^2 = omega0^2 + (2 g / l) (cos phi0 - cos phi), t = int dphi / phi'. With
    phi = phi0 + dtheta s^2 the integrand has no singularity at a start from rest; the
    midpoint rule in s. A negative ``omega0`` (the body still swinging back) counts as 0.
    inf when the pendulum stops before it gets there (it does not pass the vertical)."""
    if not dtheta > 0.0:
        return 0.0
    w0 = max(float(omega0), 0.0)
    sv = (np.arange(steps) + 0.5) / steps
    phi = float(phi0) + float(dtheta) * sv * sv
    rate2 = w0 * w0 + 2.0 * g / float(length) * (math.cos(phi0) - np.cos(phi))
    if np.any(rate2 <= 0.0):
        return math.inf
    return float(np.sum(2.0 * float(dtheta) * sv / np.sqrt(rate2)) / steps)


def stick_rotation_state(stick: StickModel, com_W, com_velocity_W) -> tuple[float, float, float]:
    """(phi0, omega0, length) of the CoM about the stick's axis: its inclination from the
    vertical in the stick's plane (positive towards d_f), its rotation rate about the axis
    (positive along the fall) and its distance from the axis (the point-mass pendulum of
    ``pendulum_rotation_time``)."""
    r = _vec3(com_W, "com") - stick.p0_W
    r = r - np.dot(r, stick.axis_W) * stick.axis_W
    length = float(np.linalg.norm(r))
    if length < 1e-9:
        raise ValueError("the CoM is on the stick's axis")
    phi0 = math.atan2(float(np.dot(r, stick.d_f_W)), float(np.dot(r, stick.up_W)))
    omega0 = float(np.dot(stick.axis_W, np.cross(r, _vec3(com_velocity_W, "com velocity"))))
    return phi0, omega0 / length**2, length


def reach_in_time(
    plan: LandingPlan,
    surfaces: Sequence[Surface],
    shoulders_W: Mapping[str, np.ndarray],
    arm_directions_W: Mapping[str, np.ndarray],
    arm_lengths: Mapping[str, float],
    com_W,
    com_velocity_W,
    elapsed: float,
    arm_speed: float,
    gravity_W=DEFAULT_GRAVITY,
    scan: int = 8,
    bisections: int = 6,
) -> LandingPlan:
    """The plan with each hand's BIP moved to the nearest point its arm can reach in time
    (beyond the paper; docs/landing.md, "The time-reachable BIP").

    The arm may turn its direction (shoulder to hand) at most ``arm_speed`` (rad/s) from
    the direction it had at the fall's detection, ``arm_directions_W[hand]`` (carried with
    the torso to now), over the time from the detection (``elapsed``, s) to the hand's
    contact. A candidate direction u(beta) turns that one by beta towards the paper's BIP
    (seen from the shoulder now); the hand at ``arm_lengths[hand]`` along it, rotated
    rigidly with the stick, meets the BIP's surface plane after a rotation theta(beta),
    which the CoM's point-mass pendulum about the stick's axis (``stick_rotation_state``,
    ``pendulum_rotation_time``) turns in t(beta). The paper's BIP stays where
    beta* <= arm_speed (elapsed + t(beta*)); elsewhere the largest such beta (a scan of
    ``scan`` steps, then ``bisections`` halvings) gives the crossing, whose nearest point
    of the surface polygon is the new BIP (the paper's is kept in ``paper_bip_W``). The
    surface, MPIP and admissibility stay the paper's. A hand with no crossing at any beta
    keeps the paper's BIP."""
    if not plan:
        return plan
    g = _vec3(gravity_W, "gravity")
    stick = StickModel(plan.p0_W, plan.top_W, plan.d_f_W, g)
    phi0, omega0, length = stick_rotation_state(stick, com_W, com_velocity_W)
    g_norm = float(np.linalg.norm(g))
    speed = float(arm_speed)
    hands = dict(plan.hands)
    for hand, hp in plan.hands.items():
        if not hp.found or hand not in arm_directions_W:
            continue
        surface = surfaces[hp.surface_index]
        s = _vec3(shoulders_W[hand], "shoulder")
        u0 = _unit(arm_directions_W[hand], "arm direction")
        arm = float(arm_lengths[hand])
        to_bip = hp.bip_W - s
        if not np.linalg.norm(to_bip) > 1e-9:
            continue
        u_star = to_bip / np.linalg.norm(to_bip)
        beta_star = math.acos(max(-1.0, min(1.0, float(u0 @ u_star))))
        w = u_star - (u_star @ u0) * u0
        if beta_star < 1e-6 or not np.linalg.norm(w) > 1e-9:
            continue
        w = w / np.linalg.norm(w)

        def crossing(beta: float):
            q = s + arm * (math.cos(beta) * u0 + math.sin(beta) * w)
            circle = stick.shoulder_circle(q)
            thetas = circle_plane_intersections(circle, surface.normal_W, surface.offset)
            return (thetas[0], circle.point(thetas[0])) if thetas else None

        def feasible(beta: float):
            c = crossing(beta)
            if c is None:
                return False, None
            t = pendulum_rotation_time(phi0, omega0, c[0], g_norm, length)
            return beta <= speed * (float(elapsed) + t), c

        ok, _ = feasible(beta_star)
        if ok:
            continue
        betas = beta_star * np.arange(scan) / scan
        best = None
        for k in range(scan - 1, -1, -1):
            ok, c = feasible(float(betas[k]))
            if ok:
                lo, hi, best = float(betas[k]), float(betas[k + 1]) if k + 1 < scan else beta_star, c
                break
        if best is None:
            continue
        for _ in range(bisections):
            mid = 0.5 * (lo + hi)
            ok, c = feasible(mid)
            if ok:
                lo, best = mid, c
            else:
                hi = mid
        p = best[1] - (np.dot(surface.normal_W, best[1]) - surface.offset) * surface.normal_W
        hands[hand] = dc.replace(hp, bip_W=closest_point(surface, p), paper_bip_W=hp.bip_W.copy())
    return dc.replace(plan, hands=hands)


def nearest_foot_base_point(
    foot_points_W: np.ndarray,
    d_f_W,
    gravity_W=DEFAULT_GRAVITY,
    ground_height: float = 0.0,
    contact_tol: float = 0.01,
) -> np.ndarray:
    """The stick's base when no contact point is given: the foot point nearest the ground
    projected on it (paper IV-B). Points within ``contact_tol`` of the lowest count as
    equally near; among them the ones furthest along d_f (within ``contact_tol``: the edge
    the robot tips over), averaged. The ground is the plane normal to gravity at height
    ``ground_height``."""
    P = np.asarray(foot_points_W, dtype=float).reshape(-1, 3)
    up = _up(gravity_W)
    h = P @ up
    near = P[h <= h.min() + contact_tol]
    d = _vec3(d_f_W, "d_f")
    d = _unit(d - np.dot(d, up) * up, "d_f (horizontal part)")
    s = near @ d
    p = near[s >= s.max() - contact_tol].mean(axis=0)
    return p - (np.dot(p, up) - ground_height) * up


def model_frame(plant, name: str, model_instance=None):
    """The plant's frame `name`, in `model_instance` when given."""
    if model_instance is not None:
        return plant.GetFrameByName(name, model_instance)
    return plant.GetFrameByName(name)


def plan_landing(
    plant,
    context,
    surfaces: Sequence[Surface],
    d_f,
    workspace: ArmWorkspace,
    front: bool | None = None,
    base_point=None,
    *,
    model_instance=None,
    frame_names: Mapping[str, str] | None = None,
    foot_points: Mapping[str, np.ndarray] | None = None,
    ground_height: float,
    orientation: str = "fall",
    entering_only: bool = True,
    tol: float = 1e-9,
) -> LandingPlan:
    """The landing plan of both hands from a MultibodyPlant context (paper IV-B).

    Args:
        plant, context: a finalized plant holding the robot and a context of it.
        surfaces: the environment's impact surfaces.
        d_f: the fall direction (eq. 2; made horizontal).
        workspace: the arm polyhedra (``fall_diagram.arm_workspace.load_arm_workspace()``).
        front: force a front (True) or back (False) fall; None: front when the torso's x
            axis points along d_f.
        base_point: the stick's base (a contact point); None: ``nearest_foot_base_point``
            of the sole corners ``foot_points`` ({sole frame: (k, 3) points in it}, the
            robot's, ``Robot.sole_points()``) on the ground plane at ``ground_height``.
        model_instance, frame_names: where to find the frames (DEFAULT_FRAMES keys).
        orientation: placed-polyhedron orientation, "fall" or "torso" (see plan_hand).
    """
    names = dict(DEFAULT_FRAMES)
    names.update(frame_names or {})
    gravity = np.asarray(plant.gravity_field().gravity_vector(), dtype=float)

    def X(key: str):
        return model_frame(plant, names[key], model_instance).CalcPoseInWorld(context)

    shoulders = {h: X(HAND_SHOULDER[h]).translation() for h in HANDS}
    R_WT = X("torso").rotation().matrix()
    if base_point is None:
        if not foot_points:
            raise ValueError("plan_landing needs base_point or foot_points")
        pts = []
        for sole, P in foot_points.items():
            X_WS = model_frame(plant, names.get(sole, sole), model_instance).CalcPoseInWorld(context)
            pts.append(X_WS.multiply(np.asarray(P, dtype=float).reshape(-1, 3).T).T)
        base_point = nearest_foot_base_point(np.vstack(pts), d_f, gravity, ground_height)
    return plan_landing_from_points(
        base_point, shoulders, d_f, surfaces, workspace, R_WT, front, gravity,
        orientation, entering_only, tol,
    )  # fmt: skip


__all__ = [
    "ArmWorkspace", "Circle", "HandLandingPlan", "ImpactPoint", "LandingCandidate",
    "LandingPlan", "Polyhedron", "StickModel", "Surface", "box_surfaces",
    "circle_plane_intersections", "closest_point", "fall_direction", "height",
    "is_front_fall", "landing_candidates", "model_frame", "most_probable_impact_points",
    "nearest_foot_base_point", "pendulum_rotation_time", "placed_contains",
    "plan_hand", "plan_landing", "plan_landing_from_points", "polyhedron_volume_centroid",
    "reach_in_time", "rotation_about_axis", "select_landing", "stick_rotation_state",
]  # fmt: skip
