"""How a fall ends: rest, stop arrivals, guard-body contacts, campaign parameters, nulls."""

import json
import math
import subprocess
import sys

import numpy as np
import pytest
from pydrake.math import RollPitchYaw

from conftest import REPO
from fall_diagram.campaign.parameters import apply_parameters
from fall_diagram.campaign.spec import ObstacleConfig
from fall_diagram.metrics import _reversals, stop_arrivals
from fall_diagram.scenario import load_scenario
from fall_diagram.simulate import run

STAND = """
s:
  duration: {duration}
  initial:
    drop_height: {height}
    joint_positions: {{R_HIP_P: -0.15, R_KNEE_P: 0.30, R_ANKLE_P: -0.15, L_HIP_P: -0.15,
                       L_KNEE_P: 0.30, L_ANKLE_P: -0.15}}
  fall_detection: {{enabled: false}}
  recording: {{enabled: false}}
  stop_at_rest: {{enabled: true}}
"""


def test_stop_arrivals_count_entries_at_speed_only():
    t = np.arange(0.0, 1.0, 0.001)
    lower, upper = np.array([-1.0, -1.0]), np.array([1.0, 1.0])
    q = np.zeros((len(t), 2))
    v = np.zeros_like(q)
    # joint 0 runs into its upper limit at 2 rad/s, stays there, leaves, comes back slowly
    q[:, 0] = np.clip(2.0 * (t - 0.2), 0.0, 0.995)
    v[:, 0] = np.where((t > 0.2) & (q[:, 0] < 0.995), 2.0, 0.0)
    back = t > 0.8
    q[back, 0] = 0.9 + 0.1 * (t[back] - 0.8) / 0.2  # creeps back in at 0.5 rad/s
    v[back, 0] = 0.5
    # joint 1 starts at its lower limit and rests there: no arrival
    q[:, 1] = -0.999
    arrivals = stop_arrivals(q, v, lower, upper)
    assert [(j, round(s, 2)) for _, j, s in arrivals] == [(0, 2.0), (0, 0.5)]
    assert t[arrivals[0][0]] == pytest.approx(0.2 + 0.98 / 2.0, abs=2e-3)
    # the same creep at 0.1 rad/s is a joint coming to rest against its stop
    v[back, 0] = 0.1
    assert len(stop_arrivals(q, v, lower, upper)) == 1


def test_gain_reversals_count_direction_changes_above_the_tolerance():
    assert _reversals(np.array([0.0, 1.0, 2.0, 3.0]), 0.1) == 0  # monotone
    assert _reversals(np.array([0.0, 1.0, 0.0, 1.0, 0.0]), 0.1) == 3
    # a plateau does not break a rise; a jitter below the tolerance is no reversal
    assert _reversals(np.array([0.0, 1.0, 1.0, 2.0, 2.05, 1.98, 3.0]), 0.1) == 0


def test_a_standing_robot_is_at_rest_after_the_settle_time():
    s = load_scenario(data=STAND.format(duration=3.0, height=0.0))
    m = run(s, "stiff", record=False).metrics
    assert m["at_rest_at_end"] and m["impact_time_s"] is None
    settle = s.stop_at_rest.settle_time
    assert settle <= m["sim_time_s"] <= settle + 2 * s.controller.control_period
    assert m["time_to_rest_s"] == pytest.approx(0.0, abs=0.01)
    assert m["toppled"] is False and m["feet_first"]


def test_a_drop_ends_at_rest_and_standing():
    """0.3 m feet first with the stiff gains: lands, sways, comes to rest well before
    the 6 s maximum; nothing moves at the end."""
    s = load_scenario(data=STAND.format(duration=6.0, height=0.3))
    r = run(s, "stiff", record=False)
    m = r.metrics
    assert m["first_impact_body"].endswith("sole")
    assert m["impact_time_s"] == pytest.approx(math.sqrt(0.6 / 9.81), abs=2e-3)
    assert m["at_rest_at_end"] and m["sim_time_s"] < 6.0 - 0.5
    assert m["time_to_rest_s"] > 0.0
    assert m["toppled"] is False and m["final_torso_tilt_rad"] < 0.1
    assert m["stop_arrivals"] == 0 and not m["head_contact"] and not m["torso_contact"]
    # from the start of the final stretch at rest, the waist stayed within its threshold
    t, x = r.logs["t"], r.logs["state"]
    rest_since = m["impact_time_s"] + m["time_to_rest_s"]
    assert t[-1] - rest_since >= s.stop_at_rest.settle_time - 1e-6
    k = int(np.searchsorted(t, rest_since))
    moved = np.linalg.norm(x[k:, 4:7] - x[k, 4:7], axis=1).max()
    assert moved < s.stop_at_rest.base_translation


@pytest.mark.parametrize("method", ["stiff", "adaptive"])
def test_a_run_that_goes_on_after_the_robot_settles_ends_at_rest(method):
    """The paper's 1 m drop to its 5 s end (the main job's runs: no stop at rest). After
    settling, adaptive's stance keeps straightening the waist slowly (a creep), stiff's
    robot keeps a decaying sway; at rest bounds the motion from the last settle_time
    block's mean pose, so both runs end at rest and standing, and each settle_time block
    since the rest began stayed within the thresholds."""
    s = load_scenario(REPO / "scenarios" / "drop_1m.yaml")
    assert not s.stop_at_rest.enabled
    r = run(s, method, record=False)
    m = r.metrics
    assert m["sim_time_s"] == pytest.approx(s.duration)
    assert m["at_rest_at_end"] and m["landed_standing"], {
        k: m[k] for k in ("toppled", "final_torso_tilt_rad", "stop_arrivals_legs_torso",
                          "guard_contact_times_s", "time_to_rest_s")}
    t, x = r.logs["t"], r.logs["state"]
    cfg = s.stop_at_rest
    rest_since = m["impact_time_s"] + m["time_to_rest_s"]
    assert t[-1] - rest_since >= cfg.settle_time
    for start in np.arange(rest_since, t[-1] - cfg.settle_time, cfg.settle_time):
        a, b = np.searchsorted(t, [start, start + cfg.settle_time])
        moved = np.linalg.norm(x[a:b, 4:7] - x[a, 4:7], axis=1).max()
        turned = 2.0 * np.arccos(np.clip(np.abs(x[a:b, :4] @ x[a, :4]), 0.0, 1.0)).max()
        assert moved < 2 * cfg.base_translation and turned < 2 * cfg.base_rotation, start


def test_head_and_torso_contacts_are_seen_with_their_speed():
    """Released lying face down 0.5 m up: the head and the trunk hit the floor at about
    free-fall speed (the soles touch first, 6 ms before)."""
    s = load_scenario(data="""
s:
  duration: 0.6
  initial: {drop_height: 0.5, base_rpy: [0.0, 1.5708, 0.0]}
  fall_detection: {enabled: false}
  recording: {enabled: false}
""")
    m = run(s, "stiff", record=False).metrics
    assert m["head_contact"] and m["torso_contact"]
    t_head = m["guard_contact_times_s"]["head"]
    assert m["head_impact_speed_mps"] == pytest.approx(9.81 * t_head, rel=0.1)
    assert m["torso_impact_speed_mps"] == pytest.approx(9.81 * t_head, rel=0.1)
    assert m["first_contact_time_s"] == pytest.approx(math.sqrt(1.0 / 9.81), abs=2e-3)
    assert m["toppled"] is None or m["first_impact_body"].endswith("sole")


def test_tilt_and_velocity_parameters():
    raw = {"initial": {"base_rpy": [0.0, 0.0, 0.3]}}
    apply_parameters(raw, {"base_tilt": 0.1, "base_tilt_azimuth_deg": 90.0,
                           "base_speed": 0.5, "base_velocity_azimuth_deg": -90.0})
    R = RollPitchYaw(raw["initial"]["base_rpy"]).ToRotationMatrix().matrix()
    z = R[:, 2]
    assert math.acos(z[2]) == pytest.approx(0.1)  # tilted by 0.1 rad ...
    assert math.degrees(math.atan2(z[1], z[0])) == pytest.approx(90.0)  # ... towards +y
    heading = R[:, 0]
    assert math.atan2(heading[1], heading[0]) == pytest.approx(0.3, abs=0.01)  # yaw kept
    assert raw["initial"]["base_velocity"] == pytest.approx([0.0, -0.5, 0.0], abs=1e-12)


def test_push_and_obstacle_parameters():
    raw = {"initial": {"base_xy": [0.2, 0.0]}, "pushes": [
        {"body": "torso", "force": [250.0, 0.0, 0.0], "start": 0.3, "duration": 0.2}]}
    wall = ObstacleConfig(size=[0.1, 3.0, 2.0], landing_faces=["back"])
    apply_parameters(raw, {"push_azimuth_deg": 90.0, "push_force": 100.0,
                           "push_height": 0.1, "obstacle_distance": 0.6,
                           "obstacle_bearing_deg": 30.0}, wall)
    push = raw["pushes"][0]
    assert push["force"] == pytest.approx([0.0, 100.0, 0.0], abs=1e-9)
    assert push["point"] == [0.0, 0.0, 0.1] and push["start"] == 0.3
    (box,) = raw["environment"]["boxes"]
    azimuth = math.radians(120.0)  # 30 degrees left of the push direction
    d = np.array(box["center"][:2]) - [0.2, 0.0]
    assert np.linalg.norm(d) == pytest.approx(0.6 + 0.05)  # near face 0.6 m from the waist
    assert math.atan2(d[1], d[0]) == pytest.approx(azimuth)
    assert box["rpy"][2] == pytest.approx(azimuth)  # its back (-x) face towards the robot
    assert box["center"][2] == pytest.approx(1.0) and box["landing_faces"] == ["back"]
    with pytest.raises(ValueError, match="obstacle"):
        apply_parameters({}, {"obstacle_distance": 0.5})
    with pytest.raises(ValueError, match="unknown parameter 'drop_hieght'"):
        apply_parameters({}, {"drop_hieght": 0.5})


NOFALL = """
nofall:
  duration: 1.0
  initial:
    drop_height: 0.0
    joint_positions: {R_HIP_P: -0.15, R_KNEE_P: 0.30, R_ANKLE_P: -0.15, L_HIP_P: -0.15,
                      L_KNEE_P: 0.30, L_ANKLE_P: -0.15}
  pushes:
  - {body: torso, force: [20.0, 0.0, 0.0], point: [0.0, 0.0, 0.2], start: 0.2, duration: 0.2}
  recording: {enabled: false}
  controller: {method: adaptive}
"""


@pytest.mark.parametrize("command", ["run", "compare"])
def test_a_push_without_a_fall_writes_nulls_and_exits_0(tmp_path, command):
    path = tmp_path / "nofall.yaml"
    path.write_text(NOFALL)
    args = ["run", path] if command == "run" else ["compare", path, "--methods",
                                                    "stiff,adaptive"]
    proc = subprocess.run([sys.executable, "-m", "fall_diagram.cli", *map(str, args),
                           "--out", str(tmp_path / "out")], capture_output=True, text=True,
                          cwd=REPO)
    assert proc.returncode == 0, proc.stderr
    assert "no impact" in proc.stdout and "Traceback" not in proc.stderr
    folder = tmp_path / "out" / ("adaptive" if command == "compare" else "")
    m = json.loads((folder / "metrics.json").read_text())
    assert m["impact_time_s"] is None and m["impact_speed_mps"] is None
    assert m["peak_imu_accel_z_filtered_after_10ms_mps2"] is None
    assert m["fall_detected"] is False and m["detection_time_s"] is None
    assert m["qp_ticks"] == 0 and m["qp_solve_ms_median"] is None
    assert m["toppled"] is False  # it stood the push
    if command == "compare":
        assert "| adaptive |" in (tmp_path / "out" / "comparison.md").read_text()
