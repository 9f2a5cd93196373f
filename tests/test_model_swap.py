"""A scenario can point to another robot description with a joint/link name map."""

import numpy as np
import pytest

from fall_diagram.hrp4_model import write_hrp4_urdf
from fall_diagram.robot import HRP4_MOTORS
from fall_diagram.scenario import ScenarioError, load_scenario

LINKS = ["body", "r_sole", "l_sole", "R_KNEE_P_LINK", "L_KNEE_P_LINK", "r_wrist", "l_wrist"]


def renamed(name: str) -> str:
    return "x_" + name.lower()


def test_renamed_model_runs_with_name_map(tmp_path):
    from fall_diagram.simulate import run

    name_map = {n: renamed(n) for n in HRP4_MOTORS + LINKS}
    write_hrp4_urdf(tmp_path / "other.urdf", name_map=name_map, visuals=False)
    text = "\n".join(f"      {k}: {v}" for k, v in name_map.items())
    (tmp_path / "s.yaml").write_text(
        "swap:\n  duration: 0.6\n  recording: {enabled: false}\n"
        "  initial: {joint_positions: {R_HIP_P: -0.15, R_KNEE_P: 0.3, R_ANKLE_P: -0.15,\n"
        "                              L_HIP_P: -0.15, L_KNEE_P: 0.3, L_ANKLE_P: -0.15}}\n"
        "  model:\n    file: other.urdf\n    name_map:\n" + text + "\n"
    )
    s = load_scenario(tmp_path / "s.yaml")
    r = run(s, "zero")
    robot = r.fall.robot
    assert robot.plant.GetJointByName("x_r_knee_p").name() == "x_r_knee_p"
    assert r.metrics["first_impact_body"] in ("r_sole", "l_sole")
    assert r.metrics["impact_time_s"] == pytest.approx(np.sqrt(2 / 9.81), abs=1.5e-3)
    knee = robot.q_index[robot.motor("R_KNEE_P")]
    assert r.logs["state"][-1, knee] > 1.0  # servo-off: the knee folds


def test_unmapped_model_is_a_clear_error(tmp_path):
    from fall_diagram.diagram import MakeFallDiagram

    write_hrp4_urdf(tmp_path / "other.urdf", name_map={"R_KNEE_P": "RKNEE"}, visuals=False)
    (tmp_path / "s.yaml").write_text("s:\n  model: {file: other.urdf}\n")
    with pytest.raises(ScenarioError, match="no joint 'R_KNEE_P'.*name_map"):
        MakeFallDiagram(load_scenario(tmp_path / "s.yaml"))
