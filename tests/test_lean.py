"""Which faces the lean leans on (controller.adaptive.stance.lean_surfaces): the stance
controller's classification of a hand's contact, on faces placed around the hand of the
robot in its initial posture. The closed-loop lean is in test_preimpact_closed_loop.py."""

import numpy as np
import pytest

from conftest import SCENARIOS
from fall_diagram.diagram import MakeFallDiagram, initial_state
from fall_diagram.landing import Surface
from fall_diagram.scenario import load_scenario


def _square(name, centre, normal, half=0.2):
    """A square face around centre with this normal (counter-clockwise about it)."""
    n = np.asarray(normal, dtype=float)
    u = np.cross(n, [0.0, 0.0, 1.0]) if abs(n[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(n, u)
    corners = [np.asarray(centre) + half * (a * u + b * v)
               for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
    return Surface(name, np.array(corners), n)


@pytest.fixture(scope="module")
def stance_and_hand():
    s = load_scenario(SCENARIOS / "fall_wall.yaml")
    s.controller.adaptive.stance.lean = True
    fall = MakeFallDiagram(s, method="adaptive")
    stance = fall.diagram.GetSubsystemByName("stance")
    robot = fall.robot
    ctx = robot.plant.CreateDefaultContext()
    robot.plant.SetPositionsAndVelocities(ctx, initial_state(robot, s))
    k = next(i for i, b in enumerate(robot.impact_bodies) if b.name == "r_hand")
    point = stance._hand_points[k][0]
    centre = stance._hand_frames[k].CalcPoseInWorld(ctx).multiply(point.p_BC)
    return stance, ctx, k, centre, float(stance._hand_radii[k][0])


@pytest.mark.parametrize("which", ["walls", "obstacles"])
def test_a_hand_leans_on_a_wall_and_on_an_obstacle_top_only_where_asked(stance_and_hand,
                                                                          which):
    stance, ctx, k, p, r = stance_and_hand
    stance.config.lean_surfaces = which
    floor = stance._floor
    try:
        wall = _square("wall", p + [r, 0.0, 0.0], [-1.0, 0.0, 0.0])
        top = _square("top", p - [0.0, 0.0, r], [0.0, 0.0, 1.0])
        far_top = _square("far_top", p - [0.0, 0.0, r + 0.03], [0.0, 0.0, 1.0])
        stance._faces = [wall]
        placed, face = stance._hand_on_face(k, ctx)
        assert face is wall and np.allclose(placed[0].normal_W, [-1.0, 0.0, 0.0])
        stance._faces = [top]
        assert (stance._hand_on_face(k, ctx)[1] is top) == (which == "obstacles")
        # the same face at the floor's height is the floor: never leant on
        stance._floor = float(p[2] - r)
        assert stance._hand_on_face(k, ctx)[1] is None
        stance._floor = floor
        # a face 3 cm below the hand's sphere: in reach of the face search (0.1 m),
        # beyond the contact gap (1 cm): not a contact
        stance._faces = [far_top]
        assert stance._hand_on_face(k, ctx) == ([], None)
    finally:
        stance.config.lean_surfaces = "walls"
        stance._floor = floor
