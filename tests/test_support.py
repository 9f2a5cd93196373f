"""Support-polygon geometry and the capture-point law of the stance (pure math)."""

from __future__ import annotations

import numpy as np
import pytest

from fall_diagram.support import (
    convex_hull_2d,
    project_into_polygon,
    shrink_polygon,
    signed_distance_outside,
)
from fall_diagram.tasks import CapturePointTask, TaskTerm

SQUARE = convex_hull_2d(np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float))


def test_shrinking_moves_every_edge_inwards_by_the_margin():
    inner = shrink_polygon(SQUARE, 0.1)
    assert sorted(map(tuple, np.round(inner, 9))) == [(0.1, 0.1), (0.1, 0.9), (0.9, 0.1),
                                                      (0.9, 0.9)]
    # a polygon narrower than twice the margin is its centroid
    strip = convex_hull_2d(np.array([[0, 0], [1, 0], [1, 0.1], [0, 0.1]], float))
    assert np.allclose(shrink_polygon(strip, 0.1), [[0.5, 0.05]])


def test_projection_is_the_nearest_point_of_the_polygon():
    assert np.allclose(project_into_polygon(SQUARE, [0.3, 0.6]), [0.3, 0.6])
    assert np.allclose(project_into_polygon(SQUARE, [1.5, 0.5]), [1.0, 0.5])
    assert np.allclose(project_into_polygon(SQUARE, [2.0, -1.0]), [1.0, 0.0])
    rng = np.random.default_rng(0)
    for p in rng.uniform(-2, 3, size=(50, 2)):
        q = project_into_polygon(SQUARE, p)
        assert signed_distance_outside(SQUARE, q) <= 1e-12
        # no point of the polygon is nearer than q
        grid = np.stack(np.meshgrid(np.linspace(0, 1, 41), np.linspace(0, 1, 41)), -1)
        d = np.linalg.norm(grid.reshape(-1, 2) - p, axis=1).min()
        assert np.linalg.norm(q - p) <= d + 1e-9


def _pendulum(task, c0, cd0, h=0.8, T=3.0, dt=1e-3):
    """Integrates the linear inverted pendulum c_ddot = task's request (the ZMP it asks
    for is where the floor pushes)."""
    c, cd = np.array(c0, float), np.array(cd0, float)
    for _ in range(int(T / dt)):
        task.last_com = np.array([c[0], c[1], h])
        a = task.desired_acceleration(TaskTerm(g=c, J=np.zeros((2, 1)), Jdot_v=np.zeros(2),
                                               g_dot=cd))
        cd = cd + a * dt
        c = c + cd * dt
    return c, cd


@pytest.mark.parametrize("start", [(0.07, 0.0, 0.0, 0.0), (0.02, -0.03, -0.15, 0.1)])
def test_capture_point_law_brings_a_capturable_pendulum_to_rest_over_the_reference(start):
    # a 0.18 x 0.26 m support around the origin (two HRP-4 soles), CoM 0.8 m high
    feet = convex_hull_2d(np.array([[-0.09, -0.13], [0.09, -0.13], [0.09, 0.13],
                                    [-0.09, 0.13]]))
    task = CapturePointTask(9.81, gain=1.0, margin=0.015)
    task.set_support(feet, 0.0, [0.0, 0.0])
    c0, cd0 = np.array(start[:2]), np.array(start[2:])
    w = np.sqrt(9.81 / 0.8)
    assert signed_distance_outside(feet, c0 + cd0 / w) < -0.015  # capturable
    c, cd = _pendulum(task, c0, cd0)
    assert np.linalg.norm(c) < 2e-3 and np.linalg.norm(cd) < 2e-3


def test_a_capture_point_beyond_the_heel_cannot_be_held_by_the_feet():
    """The documented limit: once the capture point is outside the (shrunk) support, the
    ZMP at the edge only slows the divergence; a step (or a hip motion) would be needed."""
    feet = convex_hull_2d(np.array([[-0.09, -0.13], [0.09, -0.13], [0.09, 0.13],
                                    [-0.09, 0.13]]))
    task = CapturePointTask(9.81, gain=1.0, margin=0.015)
    task.set_support(feet, 0.0, [0.0, 0.0])
    c, _ = _pendulum(task, [-0.07, 0.0], [-0.1, 0.0], T=1.5)
    assert c[0] < -0.3  # falls backwards
