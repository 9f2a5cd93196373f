"""Shared fixtures: scenario text, and one simulated drop per baseline method (module cache)."""

from __future__ import annotations

import functools
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SCENARIOS = REPO / "scenarios"

# A short drop with the paper's posture, without recording (tests that need the recording
# ask for it).
DROP_YAML = """
drop:
  duration: {duration}
  initial:
    drop_height: 1.0
    joint_positions: {{R_HIP_P: -0.15, R_KNEE_P: 0.30, R_ANKLE_P: -0.15,
                       L_HIP_P: -0.15, L_KNEE_P: 0.30, L_ANKLE_P: -0.15,
                       R_SHOULDER_R: -0.15, L_SHOULDER_R: 0.15,
                       R_ELBOW_P: -0.30, L_ELBOW_P: -0.30}}
  recording: {{enabled: false}}
  fall_detection: {{enabled: false}}
"""


def drop_scenario(duration: float = 1.2, extra: str = ""):
    from fall_diagram.scenario import load_scenario

    return load_scenario(data=DROP_YAML.format(duration=duration) + extra)


# The paper's post-impact QP alone (section V): the adaptive method without the stance
# controller that takes over once a feet-first landing is absorbed.
PAPER_QP = ("  controller: {adaptive: {stance: {enabled: false}, torque_guard: null,\n"
            "                recovery: {enabled: false}, select_unchained_at_landing: false,\n"
            "                head_clearance_weight: 0.0, stiff_motors: [],\n"
            "                limit_damper_weight: 0.0, airborne_qp: false,\n"
            "                qp: {hold_torque_rows: false, engagement_floor: null,\n"
            "                     gain_rate_weight: 0.0}}}\n")


@functools.lru_cache(maxsize=None)
def drop_run(method: str, duration: float = 1.2, extra: str = ""):
    """One simulated drop per (method, duration, extra scenario text), shared by the tests
    of a session."""
    from fall_diagram.simulate import run

    return run(drop_scenario(duration, extra), method, record=False)


@pytest.fixture
def repo() -> Path:
    return REPO
