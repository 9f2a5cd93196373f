"""Support-polygon geometry in the floor plane: the convex hull of the loaded contact
points, the signed distance of a point to it, and the projection of a point into it (the
fall detector's capture-point test and the stance's ZMP command)."""

from __future__ import annotations

import numpy as np


def convex_hull_2d(points: np.ndarray) -> np.ndarray:
    """Counter-clockwise convex hull of 2-D points (monotone chain)."""
    pts = sorted(set(map(tuple, np.round(np.asarray(points, dtype=float), 12))))
    if len(pts) <= 2:
        return np.array(pts, dtype=float).reshape(-1, 2)

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower, upper = [], []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1], dtype=float)


def signed_distance_outside(polygon: np.ndarray, p: np.ndarray) -> float:
    """Distance of p outside a CCW convex polygon (negative inside: minus the distance to
    the nearest edge)."""
    if len(polygon) < 3:
        return float(np.min(np.linalg.norm(polygon - p, axis=1))) if len(polygon) else np.inf
    worst = -np.inf
    outside = 0.0
    for i in range(len(polygon)):
        a, b = polygon[i], polygon[(i + 1) % len(polygon)]
        edge = b - a
        n = np.array([edge[1], -edge[0]]) / np.linalg.norm(edge)  # outward for CCW
        d = float(n @ (p - a))
        worst = max(worst, d)
        if d > 0:
            # distance to the segment
            s = np.clip((p - a) @ edge / (edge @ edge), 0.0, 1.0)
            outside = max(outside, float(np.linalg.norm(p - (a + s * edge))))
    return outside if worst > 0 else worst


def shrink_polygon(polygon: np.ndarray, margin: float) -> np.ndarray:
    """The CCW convex polygon with every edge moved inwards by `margin` (m): the
    intersections of consecutive offset edges. A polygon narrower than 2 margin shrinks
    to its vertex centroid."""
    n = len(polygon)
    centroid = np.mean(polygon, axis=0)
    if n < 3 or margin <= 0.0:
        return np.asarray(polygon, dtype=float)
    if signed_distance_outside(polygon, centroid) > -margin:
        return centroid.reshape(1, 2)
    lines = []
    for i in range(n):
        a, b = polygon[i], polygon[(i + 1) % n]
        e = (b - a) / np.linalg.norm(b - a)
        normal = np.array([e[1], -e[0]])  # outward
        lines.append((a - margin * normal, e))
    out = []
    for i in range(n):
        (p0, d0), (p1, d1) = lines[i - 1], lines[i]
        A = np.column_stack([d0, -d1])
        if abs(np.linalg.det(A)) < 1e-12:  # parallel consecutive edges
            out.append(p1)
            continue
        s = np.linalg.solve(A, p1 - p0)
        out.append(p0 + s[0] * d0)
    return np.array(out)


def project_into_polygon(polygon: np.ndarray, p: np.ndarray) -> np.ndarray:
    """The point of a CCW convex polygon nearest to p (p itself when inside)."""
    p = np.asarray(p, dtype=float)
    if len(polygon) == 1:
        return polygon[0].copy()
    if len(polygon) >= 3 and signed_distance_outside(polygon, p) <= 0.0:
        return p.copy()
    best, best_d = None, np.inf
    for i in range(len(polygon)):
        a, b = polygon[i], polygon[(i + 1) % len(polygon)]
        edge = b - a
        s = np.clip((p - a) @ edge / max(edge @ edge, 1e-18), 0.0, 1.0)
        q = a + s * edge
        d = float(np.linalg.norm(p - q))
        if d < best_d:
            best, best_d = q, d
    return best
