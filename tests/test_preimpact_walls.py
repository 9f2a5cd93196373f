"""Closed loop of the pre-impact stage (paper IV) with a wall: falls against a wall behind,
ahead and to the side, the arms' reach, the time-reachable BIP, the torso brake and the
lean after the landing (split from test_preimpact_closed_loop.py so that the test files
run in parallel)."""

import numpy as np
import pytest

from conftest import SCENARIOS, joint_moved
from fall_diagram.scenario import load_scenario


def _wall_behind(wall_tasks: bool, trunk_in_s: bool = True, landed_contacts: bool = False,
                 reach: bool = True, brake: bool = True, duration: float = 2.0):
    """A 188 N push to the back-left towards a wall 0.88 m away (fall suite, walls family,
    sample 2), for `duration` s: the hands land at 0.71 s."""
    from fall_diagram.simulate import run

    s = load_scenario(SCENARIOS / "fall_wall.yaml")
    s.environment.boxes[0].center = [-0.85819, -0.36709, 1.0]
    s.environment.boxes[0].rpy = [0.0, 0.0, -2.73740]
    s.pushes[0].force = [-149.594, -113.927, 0.0]
    s.controller.adaptive.select_unchained_at_landing = trunk_in_s
    s.controller.reshaping.landed_contacts = landed_contacts
    if not reach:
        s.controller.reshaping.reach_weight = 0.0
    if not brake:
        s.controller.reshaping.landed_brake_weight = 0.0
    if not wall_tasks:
        s.controller.reshaping.wall_approach_weight = 0.0
        s.controller.reshaping.head_clearance_weight = 0.0
    return run(s, "adaptive", duration=duration, record=False).metrics


def test_a_backward_fall_against_a_wall_lands_on_the_hands_not_the_head():
    """With the wall tasks (the default: the hands approach the wall's plane by their arms,
    the head's stopping damper) a hand touches the wall first and the head never does;
    with both off the head hits the wall first, faster than 2 m/s (the comparison shows
    that the tasks, not the geometry, keep the head off). After the landing: with the
    trunk in the gain QP's S (the default) the robot slides off the wall 0.4 s after the
    landing and its pelvis and torso reach the floor (the pre-impact stage, which still
    drives the legs, plans them for a chest that no longer follows it; docs/
    reproduction.md, "Recovery after the absorption"); with the trunk following the
    pre-impact stage nothing but the hands touches, and so with the trunk in S when the
    pre-impact QP takes the landed hands as contacts (reshaping.landed_contacts, an
    option): its plan for the legs then has the body carried by the hands on the wall.
    The two options' runs are without the arms' reach task and the landed brake
    (reshaping.reach_weight and landed_brake_weight 0, the code they were measured on).
    The default run goes on 2.3 s after the landing: without the landed brake its body
    turns off the hands on the wall and the head hits the floor at 2.5 s, with it the
    head touches nothing (docs/tasks.md, "Walls")."""
    on = _wall_behind(True, duration=3.0)
    off = _wall_behind(False, trunk_in_s=False, reach=False, brake=False)
    unbraked = _wall_behind(True, brake=False, duration=3.0)
    assert unbraked["first_contact_body"] in ("r_hand", "l_hand")
    assert 2.0 < unbraked["guard_contact_times_s"]["head"] < 3.0, unbraked["guard_contact_times_s"]
    assert on["first_contact_body"] in ("r_hand", "l_hand"), on["guard_contact_times_s"]
    assert on["landing_plan"]["hands"]["r_hand"]["surface"] == "wall/back"
    assert not on["head_contact"]
    assert on["guard_contact_times_s"].get("torso", 9.9) > on["landing_time_s"] + 0.5
    assert on["preimpact_qp_failures"] == 0 and on["qp_failures"] == 0
    following = _wall_behind(True, trunk_in_s=False, reach=False, brake=False)
    assert not following["head_contact"] and not following["torso_contact"]
    landed = _wall_behind(True, landed_contacts=True, reach=False, brake=False)
    assert landed["first_contact_body"] in ("r_hand", "l_hand")
    assert not landed["head_contact"] and not landed["torso_contact"], \
        landed["guard_contact_times_s"]
    assert landed["preimpact_qp_failures"] == 0 and landed["qp_failures"] == 0
    assert off["first_contact_body"] == "head" and off["head_impact_speed_mps"] > 2.0
    # the same post-impact stage (the trunk following the pre-impact stage) for both
    assert following["peak_imu_accel_z_filtered_mps2"] < off["peak_imu_accel_z_filtered_mps2"]


def _wall_ahead_left(reach: bool):
    """A 236 N push 67 degrees to the left of the robot's front towards a wall 0.69 m away
    (fall suite, walls family, sample 6), for 1.5 s: the hands land at 0.57 s (0.68 s
    without the reach task) and the run goes on 0.9 s after it."""
    from fall_diagram.simulate import run

    s = load_scenario(SCENARIOS / "fall_wall.yaml")
    s.environment.boxes[0].center = [0.36259, 0.63919, 1.0]
    s.environment.boxes[0].rpy = [0.0, 0.0, 1.05479]
    s.pushes[0].force = [91.691, 217.149, 0.0]
    if not reach:
        s.controller.reshaping.reach_weight = 0.0
    return run(s, "adaptive", duration=1.5, record=False)


def test_the_arms_reach_for_a_close_wall_before_the_head_meets_it():
    """The arms' reach task (the default) against none, on a fall diagonally forward onto
    a close wall. Without it the hands stay low as the body turns towards the wall (the
    hand-position task's vertical row barely moves a hanging arm), the chest pitches
    towards the wall, the left hand touches it at 0.68 s and the head 0.09 s later. With
    it the arms turn towards their BIPs from the detection: the left hand touches 0.1 s
    earlier, while the body is more upright and the head farther from the wall, and the
    head touches nothing up to 0.9 s after the landing. The hands still touch low (0.35
    and 0.44 m from their BIPs against 0.49 and 0.51): in the 0.2 s from the detection
    to the wall the arms turn by 0.1-0.4 rad."""
    with_reach, without = _wall_ahead_left(True), _wall_ahead_left(False)
    on, off = with_reach.metrics, without.metrics
    assert on["first_contact_body"] in ("r_hand", "l_hand"), on["guard_contact_times_s"]
    assert off["first_contact_body"] in ("r_hand", "l_hand")
    assert on["landing_time_s"] < off["landing_time_s"] - 0.05
    assert not on["head_contact"], on["guard_contact_times_s"]
    assert off["head_contact"]
    assert off["guard_contact_times_s"]["head"] < off["landing_time_s"] + 0.2
    assert on["preimpact_qp_failures"] == 0 and on["qp_failures"] == 0
    # how: the left arm, on the wall's side, abducts towards it between the detection
    # and the landing (L_SHOULDER_R +0.27 rad against +0.02 without the task)
    moved = joint_moved((with_reach, without), "L_SHOULDER_R", on["landing_time_s"])
    assert moved[0] > moved[1] + 0.15, moved


def test_a_time_reachable_bip_brings_the_hands_to_it_later_and_lower():
    """The time-reachable BIP (`bip_reach_speed`, an option, off: docs/landing.md). On the
    wall 0.8 m ahead of fall_wall.yaml the shoulder circles' BIPs (about 1.06 m up) are
    out of the arms' reach in the fall's time; the rule moves them down the wall to where
    an arm turning at 2.96 rad/s from its hanging direction meets it. The hands land
    there, and later than at the default, whose hands aim at the paper's BIPs and so rise
    higher and faster and meet the wall sooner (the reason the option is off: over the
    walls family its falls land later, with more early head contacts)."""
    from fall_diagram.simulate import run

    s = load_scenario(SCENARIOS / "fall_wall.yaml")
    default = run(s, "adaptive", duration=0.9, record=False).metrics
    s.controller.reshaping.bip_reach_speed = 2.96
    m = run(s, "adaptive", duration=0.9, record=False).metrics
    assert m["first_contact_body"] in ("r_hand", "l_hand")
    for hand in ("r_hand", "l_hand"):
        hp = m["landing_plan"]["hands"][hand]
        assert hp["paper_bip"][2] - hp["bip"][2] > 0.2, hp
        assert m["first_hand_contact_to_bip_m"][hand] < 0.1
        assert m["first_hand_contact_to_paper_bip_m"][hand] > 0.25
        assert "paper_bip" not in default["landing_plan"]["hands"][hand]
        assert default["first_hand_contact_to_paper_bip_m"][hand] == pytest.approx(
            default["first_hand_contact_to_bip_m"][hand])
    assert m["landing_time_s"] > default["landing_time_s"] + 0.03


def _wall_behind_left(torso_kv: float):
    """A 164 N push 113 degrees to the left of the robot's front towards a wall 0.65 m
    away (fall suite, walls family, sample 0), for 3 s: the left hand lands at 0.60 s."""
    from fall_diagram.simulate import run

    s = load_scenario(SCENARIOS / "fall_wall.yaml")
    s.environment.boxes[0].center = [-0.10719, 0.69098, 1.0]
    s.environment.boxes[0].rpy = [0.0, 0.0, 1.72469]
    s.pushes[0].force = [-64.315, 150.631, 0.0]
    s.controller.reshaping.landed_brake_torso_kv = torso_kv
    return run(s, "adaptive", duration=3.0, record=False)


def _torso_yaw(r, times) -> list:
    from pydrake.math import RollPitchYaw

    plant = r.fall.robot.plant
    ctx = plant.CreateDefaultContext()
    t, x = r.logs["t"], r.logs["state"]
    out = []
    for time in times:
        plant.SetPositionsAndVelocities(ctx, x[int(np.searchsorted(t, time))])
        R = r.fall.robot.frame("torso").CalcPoseInWorld(ctx).rotation()
        out.append(float(RollPitchYaw(R).yaw_angle()))
    return out


def test_after_a_landing_on_a_wall_the_torso_brake_stops_the_body_turning():
    """With the torso's brake after the landing (`landed_brake_torso_kv` 20, an option)
    against without it, on a fall backward and to the left onto a wall: the torso
    orientation task turned the body before the landing, and without the brake it goes on
    turning (on one sole, its hands sliding on the wall) by 0.5 rad from 1.0 to 1.5 s,
    until a hand leaves the wall and the body falls along it, the head meeting it at 2.0 s
    above 2 m/s. With the brake the turn stops within 0.15 rad, and the robot stays up
    against the wall to the end, its head and torso touching nothing."""
    on_run, off_run = _wall_behind_left(20.0), _wall_behind_left(0.0)
    on, off = on_run.metrics, off_run.metrics
    assert on["first_contact_body"] == off["first_contact_body"] == "l_hand"
    yaw_on = _torso_yaw(on_run, (1.0, 1.5, 2.9))
    yaw_off = _torso_yaw(off_run, (1.0, 1.5))
    assert abs(yaw_on[2] - yaw_on[0]) < 0.15, yaw_on
    assert abs(yaw_off[1] - yaw_off[0]) > 0.35, yaw_off
    assert not on["head_contact"] and not on["torso_contact"], on["guard_contact_times_s"]
    assert on["final_torso_tilt_rad"] < 0.5
    assert off["head_contact"] and off["final_torso_tilt_rad"] > 1.0
    assert on["preimpact_qp_failures"] == 0 and on["qp_failures"] == 0
    assert on["max_selected_torque_ratio"] <= 1.05


def _wall_ahead(lean: bool, duration: float = 3.5):
    """A 183 N push straight ahead towards a wall 0.78 m away (fall suite, walls family,
    sample 27): both hands land on the wall at 0.67 s, the robot on its left sole."""
    from fall_diagram.simulate import run

    s = load_scenario(SCENARIOS / "fall_wall.yaml")
    s.environment.boxes[0].center = [0.82217, 0.08857, 1.0]
    s.environment.boxes[0].rpy = [0.0, 0.0, 0.10732]
    s.pushes[0].force = [182.174, 12.068, 0.0]
    s.controller.adaptive.stance.lean = lean
    return run(s, "adaptive", duration=duration, record=False)


def test_a_lean_on_the_wall_after_the_landing_keeps_the_robot_up():
    """The lean (`controller.adaptive.stance.lean`, an option): 30 ms after the first hand
    meets the wall the stance QP takes the body with the loaded soles and hands as its
    contacts and puts the lifted sole down. Without it the robot stands on one sole with
    its hands on the wall (up to 93473f8 the stance hip drifted and it fell back onto the
    floor, torso at 2.9 s; since the QPs' pyramids and rows turn with the bodies it is
    still up on one sole at 3.5 s, the other sole unloaded); with it the robot ends on
    both feet, nothing but its soles and hands touching (on drake 1.58 with DAQP a hand
    still leans on the wall at the end; on drake 1.51.1 with Clarabel, since aba05bb, the
    robot stands off it)."""
    from fall_diagram.layouts import STANCE_STATUS

    on_run, off_run = _wall_ahead(True), _wall_ahead(False)
    on, off = on_run.metrics, off_run.metrics
    assert on["first_contact_body"] == off["first_contact_body"] == "l_hand"
    assert off["stance_started_s"] is None
    names = list(off_run.fall.robot.contact_force_names)
    last_off = off_run.logs["contact_forces"][-1]
    # without the lean one sole carries the robot and the other is off the floor
    assert min(last_off[names.index("r_sole")], last_off[names.index("l_sole")]) < 5.0, \
        last_off
    t_hand = min(on["impact_times_s"]["l_hand"], on["impact_times_s"]["r_hand"])
    # at the first tick 30 ms after the hand's impact where a sole carries load
    assert t_hand + 0.03 - 1e-9 <= on["stance_started_s"] < t_hand + 0.1
    status = on_run.logs["stance_status"][-1]
    assert STANCE_STATUS.get(status, "lean") == 1.0 and not on["stance_ended_by_impact"]
    assert on["guard_contact_times_s"] == {}, on["guard_contact_times_s"]
    assert on["final_torso_tilt_rad"] < 0.5
    # the end: both soles carry the robot
    last = on_run.logs["contact_forces"][-1]
    assert last[names.index("r_sole")] > 50 and last[names.index("l_sole")] > 50, last
    assert on["stance_qp_failures"] == 0 and on["qp_failures"] == 0


def test_a_landing_on_the_floor_starts_no_lean():
    """The floor is not a face to lean on: in the forward push the hands land on the floor
    at 0.87 s and the lean, switched on, never starts."""
    from fall_diagram.simulate import run

    s = load_scenario(SCENARIOS / "push_forward.yaml")
    s.controller.adaptive.stance.lean = True
    m = run(s, "adaptive", duration=1.5, record=False).metrics
    assert m["first_contact_body"] in ("r_hand", "l_hand") and m["impact_time_s"] < 1.2
    assert m["stance_started_s"] is None


def test_a_back_to_the_wall_starts_no_lean_unless_asked():
    """`lean_front_only` (the lean's default): falling back onto a wall behind the robot
    (walls sample 2, hands behind the back at 0.71 s) starts no lean; without the rule the
    same fall leans within 0.1 s of the hands' impact."""
    from fall_diagram.simulate import run

    def lean_start(front_only: bool):
        s = load_scenario(SCENARIOS / "fall_wall.yaml")
        s.environment.boxes[0].center = [-0.85819, -0.36709, 1.0]
        s.environment.boxes[0].rpy = [0.0, 0.0, -2.73740]
        s.pushes[0].force = [-149.594, -113.927, 0.0]
        s.controller.adaptive.stance.lean = True
        s.controller.adaptive.stance.lean_front_only = front_only
        m = run(s, "adaptive", duration=1.0, record=False).metrics
        return m["stance_started_s"], min(m["impact_times_s"].get(h, 9.0)
                                          for h in ("r_hand", "l_hand"))

    started, t_hand = lean_start(True)
    assert started is None and t_hand < 0.8
    started, t_hand = lean_start(False)
    assert started is not None and t_hand < started < t_hand + 0.1
