"""Fall detection (paper IV step 1) and fall direction (eq. 2) on diagram outputs."""

import numpy as np
import pytest

from conftest import SCENARIOS
from fall_diagram.scenario import load_scenario
from fall_diagram.support import convex_hull_2d, signed_distance_outside


def standing(duration: float, push: str = "", method: str = "stiff"):
    from fall_diagram.simulate import run

    text = f"""
s:
  duration: {duration}
  initial:
    drop_height: 0.0
    joint_positions: {{R_HIP_P: -0.15, R_KNEE_P: 0.30, R_ANKLE_P: -0.15, L_HIP_P: -0.15,
                       L_KNEE_P: 0.30, L_ANKLE_P: -0.15}}
  recording: {{enabled: false}}
{push}"""
    return run(load_scenario(data=text), method, record=False)


def test_no_detection_while_standing_still():
    r = standing(3.0)
    assert r.metrics["fall_detected"] is False
    assert r.metrics["first_impact_body"] is None  # the resting soles are no impact


@pytest.mark.parametrize("direction", [(1, 0), (-1, 0), (0, 1)])
def test_push_is_detected_quickly_with_its_direction(direction):
    fx, fy = 250.0 * direction[0], 300.0 * direction[1]
    push = f"""  pushes:
  - {{body: torso, force: [{fx}, {fy}, 0.0], point: [0.0, 0.0, 0.2], start: 0.3, duration: 0.2}}
"""
    r = standing(0.8, push)
    m = r.metrics
    assert m["fall_detected"]
    latency = m["detection_time_s"] - 0.3
    assert 0.0 < latency <= 0.15, latency  # within 150 ms of the push's start
    d = np.array(m["fall_direction"][:2])
    assert d @ np.array(direction, dtype=float) > 0.9


def test_small_push_does_not_trigger():
    push = """  pushes:
  - {body: torso, force: [30.0, 0.0, 0.0], point: [0.0, 0.0, 0.2], start: 0.3, duration: 0.1}
"""
    assert standing(1.5, push).metrics["fall_detected"] is False


def test_drop_scenario_has_detection_off():
    s = load_scenario(SCENARIOS / "drop_1m.yaml")
    assert s.fall_detection.enabled is False


def test_support_polygon_geometry():
    square = convex_hull_2d(np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0.5]], float))
    assert len(square) == 4
    assert signed_distance_outside(square, np.array([0.5, 0.5])) == pytest.approx(-0.5)
    assert signed_distance_outside(square, np.array([1.5, 0.5])) == pytest.approx(0.5)
    assert signed_distance_outside(square, np.array([2.0, 2.0])) == pytest.approx(np.sqrt(2))
