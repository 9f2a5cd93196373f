"""Closed loop of the pre-impact stage (paper IV): the forward push onto a flat floor, and
the sideways, backward, wall, table and two-obstacle falls."""

import functools

import numpy as np
import pytest

from conftest import SCENARIOS, joint_moved
from fall_diagram.layouts import PREIMPACT_STATUS
from fall_diagram.scenario import load_scenario


@functools.lru_cache(maxsize=None)
def forward_push(method: str = "adaptive"):
    from fall_diagram.simulate import run

    s = load_scenario(SCENARIOS / "push_forward.yaml")
    return run(s, method, duration=1.2, record=False)


def test_fall_detected_and_front_fall_planned_on_the_floor():
    m = forward_push().metrics
    assert m["fall_detected"] and 0.3 < m["detection_time_s"] < 0.45
    plan = m["landing_plan"]
    assert plan["front"] is True
    for hand in ("r_hand", "l_hand"):
        assert plan["hands"][hand]["surface"] == "floor"
        assert plan["hands"][hand]["bip"][0] > 0.5  # ahead of the robot, along the push


def test_hands_land_first_near_their_bips_together():
    m = forward_push().metrics
    times = m["impact_times_s"]
    assert min(times, key=times.get) in ("r_hand", "l_hand")
    assert abs(times["r_hand"] - times["l_hand"]) < 0.02  # relative-distance task
    for hand, d in m["first_hand_contact_to_bip_m"].items():
        assert d < 0.15, (hand, d)


def test_torso_faces_the_ground_at_impact():
    assert forward_push().metrics["torso_orientation_error_at_impact_rad"] < 0.2


def test_no_qp_failure_and_torques_within_limits():
    r = forward_push()
    m = r.metrics
    assert m["preimpact_qp_ticks"] > 50 and m["preimpact_qp_failures"] == 0
    assert m["qp_failures"] == 0
    assert m["max_applied_torque_ratio"] <= 1.0 + 1e-9
    # the PD's command follows the pre-impact QP's torques (within limits) at its ticks
    robot = r.fall.robot
    pre = r.logs["preimpact_status"]
    rows = np.flatnonzero(np.diff(np.concatenate([[0.0], pre[:, 0]])) > 0)
    t_first = min(m["impact_times_s"].values())
    rows = rows[r.logs["t"][rows] < t_first]
    ratio = np.abs(r.logs["tau_unclipped"][rows]) / robot.effort_limit
    assert np.max(ratio) <= 1.0 + 1e-6


def test_the_hands_impact_shakes_the_waist_less_with_adaptive_gains_than_with_stiff():
    """The waist's shock at the hands' landing (10 ms-averaged IMU acceleration, its
    magnitude: a fall onto the hands loads the waist mostly along its own x axis), over
    the landing and from 10 ms after it on, 0.33 s past the impact."""
    a, s = forward_push().metrics, forward_push("stiff").metrics
    assert a["impact_time_s"] == pytest.approx(s["impact_time_s"], abs=0.005)
    for key in ("peak_imu_accel_filtered_norm_mps2",
                "peak_imu_accel_filtered_norm_after_10ms_mps2"):
        assert a[key] < 0.95 * s[key], (key, a[key], s[key])
    # the z component alone is small here: the shock is in the waist's x-y plane
    assert s["peak_imu_accel_z_filtered_mps2"] < 0.2 * s["peak_imu_accel_filtered_norm_mps2"]


def test_ticks_up_to_the_landing_are_counted_from_the_detection():
    """landing_time_s is the first hand contact (the soles re-touching do not count), and
    the pre-impact ticks up to it are one per control period from the detection on."""
    r = forward_push()
    m = r.metrics
    hands = [t for b, t in m["impact_times_s"].items() if b.endswith("hand")]
    assert m["landing_time_s"] == pytest.approx(min(hands))
    period = r.fall.scenario.controller.control_period
    expected = (m["landing_time_s"] - m["detection_time_s"]) / period
    assert abs(m["preimpact_qp_ticks_to_landing"] - expected) <= 2
    assert m["preimpact_qp_ticks"] > m["preimpact_qp_ticks_to_landing"]


def test_the_landing_plan_can_be_fixed_at_the_landing():
    """reshaping.landing_plan_fixed_at_landing (an option, off by default): the BIPs move
    while the robot falls and stop at the first search after the landing (the first hand
    contact here); by default they keep moving."""
    from fall_diagram.simulate import run

    default = forward_push()
    s = load_scenario(SCENARIOS / "push_forward.yaml")
    s.controller.reshaping.landing_plan_fixed_at_landing = True
    r = run(s, "adaptive", duration=1.2, record=False)
    m = r.metrics
    period = r.fall.scenario.controller.reshaping.landing_search_period
    plans, t = r.logs["landing"], r.logs["t_landing"]
    before = (t > m["detection_time_s"] + period) & (t < m["landing_time_s"])
    after = t > m["landing_time_s"] + period + 1e-9
    assert after.sum() > 10  # the run goes on after the landing
    assert np.nanmax(np.ptp(plans[before], axis=0)) > 0.01
    np.testing.assert_array_equal(plans[after], np.broadcast_to(plans[after][0],
                                                                plans[after].shape))
    t0 = default.logs["t_landing"]
    moving = default.logs["landing"][t0 > default.metrics["landing_time_s"] + period + 1e-9]
    assert np.nanmax(np.ptp(moving, axis=0)) > 0.01


def _hands_at_first_hand_impact(r):
    times = {h: t for h, t in r.metrics["impact_times_s"].items() if h.endswith("hand")}
    if not times:
        return None
    t, x = r.logs["t"], r.logs["state"]
    k = int(np.searchsorted(t, min(times.values())))
    ctx = r.fall.plant.CreateDefaultContext()
    r.fall.plant.SetPositionsAndVelocities(ctx, x[k])
    return [r.fall.robot.frame(h).CalcPoseInWorld(ctx).translation() for h in ("r_hand", "l_hand")]


def test_reshaping_changes_the_fall():
    """Without the pre-impact stage the same push lands differently: the hands reach less
    far forward (or do not land first at all)."""
    from fall_diagram.simulate import run

    s = load_scenario(SCENARIOS / "push_forward.yaml")
    s.controller.reshaping.enabled = False
    plain = run(s, "adaptive", duration=1.2, record=False)
    assert "landing_plan" not in plain.metrics  # no pre-impact stage at all
    reshaped = _hands_at_first_hand_impact(forward_push())
    unshaped = _hands_at_first_hand_impact(plain)
    assert unshaped is None or min(p[0] for p in reshaped) > max(p[0] for p in unshaped) + 0.05


def test_self_collision_pairs_are_kept_apart():
    """Over the pre-impact stage of the forward fall, every damped pair stays apart (signed
    distance > 0, SceneGraph at the logged states), and the dampers were needed: some pair
    came inside their interaction distance."""
    r = forward_push()
    fall = r.fall
    reshaper = fall.preimpact.reshaper
    assert len(reshaper.pairs) == len(reshaper.config.self_collision_pairs) > 0
    t, x = r.logs["t"], r.logs["state"]
    start = r.metrics["detection_time_s"]
    end = min(r.metrics["impact_times_s"].get(h, np.inf) for h in ("r_hand", "l_hand"))
    context = fall.diagram.CreateDefaultContext()
    plant_context = fall.plant.GetMyMutableContextFromRoot(context)
    sg_context = fall.scene_graph.GetMyContextFromRoot(context)
    smallest = np.inf
    for k in np.flatnonzero((t >= start) & (t < end))[::10]:
        fall.plant.SetPositionsAndVelocities(plant_context, x[k])
        query = fall.scene_graph.get_query_output_port().Eval(sg_context)
        for a, b in reshaper.pairs:
            smallest = min(smallest, query.ComputeSignedDistancePairClosestPoints(a, b).distance)
    assert smallest > 0.0
    assert smallest < reshaper.qp.config.self_collision_interaction_distance


def test_failing_preimpact_qp_holds_references_and_the_fall_goes_on():
    """An impossible pre-impact QP (torque limits at 0.1 % and no relaxation): the ticks
    fail, are counted, the references are held, and the simulation completes."""
    from fall_diagram.simulate import run

    s = load_scenario(SCENARIOS / "push_forward.yaml")
    s.controller.reshaping.qp.torque_limit_scale = 0.001
    s.controller.reshaping.qp.relax_limits_on_failure = False
    r = run(s, "stiff", duration=0.8, record=False)
    m = r.metrics
    assert m["sim_time_s"] == pytest.approx(0.8)
    assert m["preimpact_qp_failures"] > 10
    pre = r.logs["preimpact_status"]
    ticks = PREIMPACT_STATUS.get(pre, "ticks")
    rows = np.flatnonzero(np.diff(np.concatenate([[0.0], ticks])) > 0)
    failed = rows[PREIMPACT_STATUS.get(pre[rows], "success") == 0]
    assert len(failed) == m["preimpact_qp_failures"]
    # the first failed tick is named: the fall's detection, not the start of the run
    assert m["preimpact_qp_first_failure_s"] == pytest.approx(
        r.logs["t_preimpact_status"][failed[0]])
    assert m["preimpact_qp_first_failure_s"] >= m["detection_time_s"]
    q_ref = r.logs["q_ref"]
    for k in failed[1:]:
        np.testing.assert_array_equal(q_ref[k], q_ref[k - 1])


def test_a_failing_landing_search_holds_its_plan_and_is_counted(monkeypatch):
    """A landing search that raises from its fifth call on (a fault injected into
    plan_landing): the simulation completes, the plan of the last good search is held
    (the logged landing vector stops changing), and the metrics count the failed searches
    and name the first one's time; a normal run counts none."""
    import fall_diagram.systems.landing_search as search
    from fall_diagram.simulate import run

    assert forward_push().metrics["landing_search_failures"] == 0
    assert forward_push().metrics["landing_search_first_failure_s"] is None
    calls = []
    real = search.plan_landing

    def failing(*args, **kwargs):
        calls.append(1)
        if len(calls) >= 5:
            raise RuntimeError("injected landing-search failure")
        return real(*args, **kwargs)

    monkeypatch.setattr(search, "plan_landing", failing)
    s = load_scenario(SCENARIOS / "push_forward.yaml")
    r = run(s, "stiff", duration=1.0, record=False)
    m = r.metrics
    assert m["sim_time_s"] == pytest.approx(1.0)
    assert m["landing_search_failures"] == len(calls) - 4 > 10
    period = s.controller.reshaping.landing_search_period
    assert m["landing_search_first_failure_s"] == pytest.approx(
        m["detection_time_s"] + 4 * period, abs=period + 1e-9)
    t, plans = r.logs["t_landing"], r.logs["landing"]
    held = plans[t > m["landing_search_first_failure_s"] + 1e-9]
    assert len(held) > 10 and np.all(held[:, 0] >= 0)  # a plan, not the invalid one
    np.testing.assert_array_equal(held, np.broadcast_to(held[0], held.shape))
    # the hands still head for the held plan's BIPs and land first
    assert m["first_contact_body"] in ("r_hand", "l_hand")


def test_table_fall_lands_the_hands_on_the_table_top():
    from fall_diagram.simulate import run

    s = load_scenario(SCENARIOS / "fall_table.yaml")
    r = run(s, "adaptive", duration=0.8, record=False)
    m = r.metrics
    assert {v["surface"] for v in m["landing_plan"]["hands"].values()} == {"table/top"}
    table = s.environment.boxes[0]
    x_near = table.center[0] - table.size[0] / 2
    top = table.center[2] + table.size[2] / 2
    hands = _hands_at_first_hand_impact(r)
    assert hands is not None
    for p in hands:
        assert p[0] > x_near + 0.05  # over the top, not against the near face
        assert p[2] > top  # the pad's centre above the top: it rests on it


def _table_behind(reach_surfaces: str, duration=None):
    from fall_diagram.simulate import run

    s = load_scenario(SCENARIOS / "fall_table_behind.yaml")
    s.controller.reshaping.reach_surfaces = reach_surfaces
    return run(s, "adaptive", duration=duration, record=False)


def test_a_backward_fall_onto_a_table_meets_it_with_the_hands_before_the_pelvis():
    """A 200 N backward push towards a table whose top is at the pelvis' height, 0.4 m
    behind. With the arms' reach on a surface behind the back (the default, "behind")
    the shoulders swing back from the detection and a hand meets the table first, the
    pelvis 30 ms later; with the reach on walls only the shoulders start 50 ms later and
    the pelvis meets the table's edge 0.17 s before the hands. Either way the shoulder
    pitch runs at its velocity limit (2.96 rad/s) for most of the 0.22 s from the
    detection to the table, so the hands meet its near face, not its top: what is left
    to gain is in the time, not in the task (docs/tasks.md, "Walls"). The default runs
    the whole scenario (2.4 s after the landing)."""
    on_run, off_run = _table_behind("behind"), _table_behind("walls", duration=1.0)
    on, off = on_run.metrics, off_run.metrics
    assert on["first_contact_body"] in ("r_hand", "l_hand"), on["guard_contact_times_s"]
    assert on["guard_contact_times_s"]["pelvis"] > on["landing_time_s"]
    assert off["first_contact_body"] == "pelvis", off["guard_contact_times_s"]
    assert not on["head_contact"], on["guard_contact_times_s"]
    assert on["preimpact_qp_failures"] == 0 and on["qp_failures"] == 0
    assert on["max_selected_torque_ratio"] <= 1.05
    # how: the shoulder pitch swings the arm back (positive) further by the landing
    moved = joint_moved((on_run, off_run), "L_SHOULDER_P", on["landing_time_s"])
    assert moved[0] > moved[1] + 0.07, moved


def _diagonal_push(soles_support: bool):
    """A 200 N push towards the front-left (45 degrees): the right foot lifts and re-touches
    the floor 0.4 s before the hands land (fall suite, pushes family)."""
    from fall_diagram.simulate import run

    s = load_scenario(SCENARIOS / "push_forward.yaml")
    s.pushes[0].force = [141.42, 141.42, 0.0]
    s.controller.soles_support_until_landing = soles_support
    return run(s, "adaptive", duration=2.0, record=False).metrics


def test_a_sole_retouch_in_a_detected_fall_is_a_support_not_an_impact():
    """With the rule (the default) the hands make the first impact, the waist never hits
    the floor and no stance starts; without it the re-touching sole is an impact 0.6 s
    before the hands land, and a feet-first one: its leg's compliance starts, and the
    stance takes the falling robot as landed on its feet (the comparison shows what the
    rule decides). What follows without the rule depends on the stance and the solver
    (the pelvis or torso landed before the stance's foot task; it does not now on drake
    1.51.1), so it is not asserted."""
    rule, old = _diagonal_push(True), _diagonal_push(False)
    assert old["first_impact_body"] in ("r_sole", "l_sole")
    assert old["impact_times_s"][old["first_impact_body"]] < 0.5
    assert old["stance_started_s"] is not None and old["stance_started_s"] < 0.6
    assert rule["first_impact_body"] in ("r_hand", "l_hand")
    assert rule["impact_time_s"] > 0.9  # the hands' landing, not the re-touch
    assert rule["stance_started_s"] is None
    assert not rule["torso_contact"] and not rule["head_contact"]


# Per fall: (scenario, the hand-to-BIP bound of the first hand to touch (m), the torso
# error bound at the first hand contact (rad)). The bounds sit 10-30 % above what the
# code reaches at 1d625f6 (sideways 0.13 m / 0.52 rad, wall 0.27 / 0.01, two obstacles
# 0.22 / 0.03, backward 0.10 / 0.02; the sideways torso was at 0.72 rad before the sole
# re-touch rule): where they exceed the targets (0.15 m, 0.3 rad) the target is
# not met (docs/reproduction.md). The wall's bound is 0.35 m since the hands approach the
# wall's plane ahead of the head (0.30 m at that change): they touch it before their
# shoulders' circle does, so below the BIP on it.
OTHER_FALLS = [
    ("push_sideways", 0.20, 0.65),
    ("fall_wall", 0.35, 0.10),
    ("fall_two_obstacles", 0.28, 0.10),
    ("push_backward", 0.15, 0.10),
]


@pytest.mark.parametrize("name, bip_bound, torso_bound", OTHER_FALLS,
                         ids=[f[0] for f in OTHER_FALLS])
def test_falls_in_other_directions_and_obstacles_land_on_the_hands(name, bip_bound,
                                                                   torso_bound):
    """The sideways push, the wall behind, the two obstacles and the backward push, for
    their whole scenario (1.6-1.9 s after the first hand contact): a hand makes the first
    impact, the head touches nothing, the first hand lands within bip_bound of its BIP (on
    its surface's plane), the torso is within torso_bound of its target at that contact,
    and no QP fails."""
    from fall_diagram.simulate import run

    m = run(load_scenario(SCENARIOS / f"{name}.yaml"), "adaptive", record=False).metrics
    assert m["first_impact_body"] in ("r_hand", "l_hand"), m["impact_times_s"]
    assert not m["head_contact"]
    first = m["first_impact_body"]
    assert m["first_hand_contact_to_bip_m"][first] <= bip_bound, m["first_hand_contact_to_bip_m"]
    assert m["torso_orientation_error_at_impact_rad"] <= torso_bound
    assert m["preimpact_qp_failures"] == 0 and m["qp_failures"] == 0
    assert m["max_selected_torque_ratio"] <= 1.05


def test_a_diagonal_backward_push_the_floor_dampers_slow_the_head_down():
    """Pushed back and to the right (225°, 300 N, a fall of the suite's push family): the
    hands land first near their BIPs, then the robot settles on its back and its head
    sinks towards the floor. With the head's floor dampers (reshaping.head_clearance_floor,
    the default) the neck and chest hold it up: it touches slower than without them, or
    not at all. The dampers act through the joints that follow the pre-impact stage after
    the landing, without the landing posture's margin (joint_limit_margin 0; with the
    default 0.1 rad the head of this fall stays off the floor with and without the
    dampers since aba05bb on drake 1.58, so that run cannot show them): at aba05bb,
    drake 1.58 with DAQP 0.12 against 0.19 m/s, drake 1.51.1 with Clarabel no contact
    against 0.21 (at 7580cd5, with the margin and without it, DAQP 0.23 against 0.43
    m/s and 0.20 against 0.29; Clarabel 0.20 against 0.37 and 0.16 against 0.26
    (before 7580cd5's front-or-back rule the head stayed off the floor with the margin and
    without the dampers: the old rule's plan turned to a front fall at 1.83 s, the robot
    lying on its back, and back at 2.07 s, and the tasks of that plan held the head up;
    the lateral-axis rule keeps the back fall). All four runs keep the post-impact stage as it was when this was
    measured: the chest and neck on the pre-impact stage after the landing
    (select_unchained_at_landing off; with the trunk in the gain QP's S, the default, the
    gain QP's own head dampers act instead: the next test), no recovery after the
    absorption and no head dampers in the gain QP (with those on, on drake 1.51.1 with
    Clarabel, this fall's head touches at 0.32 m/s with the floor dampers against 0.19
    without: the two kinds of damper, through the arms and through the trunk, do not
    add up)."""
    from fall_diagram.simulate import run

    def fall(floor_dampers: bool):
        s = load_scenario(SCENARIOS / "push_forward.yaml")
        s.pushes[0].force = [-212.13203435596424, -212.13203435596424, 0.0]
        s.duration = 3.0
        s.controller.reshaping.head_clearance_floor = floor_dampers
        s.controller.adaptive.select_unchained_at_landing = False
        s.controller.adaptive.recovery.enabled = False
        s.controller.adaptive.head_clearance_weight = 0.0
        s.controller.reshaping.qp.joint_limit_margin = 0.0
        return run(s, "adaptive", record=False).metrics

    assert load_scenario(SCENARIOS / "push_forward.yaml").controller.reshaping \
        .head_clearance_floor
    with_dampers, without = fall(True), fall(False)
    for m in (with_dampers, without):
        assert m["first_contact_body"] in ("r_hand", "l_hand"), m["impact_times_s"]
        assert m["first_hand_contact_to_bip_m"][m["first_contact_body"]] <= 0.15
        assert m["sim_time_s"] > m["landing_time_s"] + 1.5
    # the event this test is about: without the dampers the head lands on the floor
    assert without["head_contact"] and without["guard_contact_times_s"]["head"] > \
        without["landing_time_s"] + 0.5
    speed = with_dampers["head_impact_speed_mps"] if with_dampers["head_contact"] else 0.0
    assert speed < without["head_impact_speed_mps"], (speed, without["head_impact_speed_mps"])


def _daqp_available() -> bool:
    from fall_diagram.gain_qp import available_solvers

    return "daqp" in available_solvers()


@pytest.mark.xfail(condition=_daqp_available(), strict=True, reason=(
    "since aba05bb (eq. (11) rows in the contact frames) this fall's head touches faster "
    "with the gain QP's head dampers on drake 1.58 with DAQP: 0.73 against 0.57 m/s "
    "(docs/method.md, 'Recovery after the absorption')"))
def test_with_the_trunk_in_the_gain_qp_its_head_dampers_slow_the_head_down():
    """The same diagonal backward push with the defaults but the wrists in S (the
    paper's chains; the default stiff wrists keep this push's head off the floor with or
    without the dampers): the chest and neck are in the gain QP's S from the landing, and
    the head sinks onto the floor a second after it. The gain QP's head dampers
    (controller.adaptive.head_clearance_weight) slow it down on drake 1.51.1 with
    Clarabel: at aba05bb 0.28 m/s against 0.58 without them (at 7580cd5 0.60 against
    0.72). On drake 1.58 with DAQP they did (0.26 against 0.54 up to 7580cd5) and no longer
    do: 0.73 against 0.57 at aba05bb, so the test is an expected failure there (strict: it
    fails if the claim comes back, to have the mark removed). One fall, two solvers, two
    answers: the dampers' value is a question for the suite, not settled here."""
    from fall_diagram.simulate import run

    def fall(weight: float):
        s = load_scenario(SCENARIOS / "push_forward.yaml")
        s.pushes[0].force = [-212.13203435596424, -212.13203435596424, 0.0]
        s.duration = 3.0
        s.controller.adaptive.head_clearance_weight = weight
        # the wrists in S (the paper's chains): with the default stiff wrists this
        # push's head stays off the floor with or without the dampers
        s.controller.adaptive.stiff_motors = []
        return run(s, "adaptive", record=False).metrics

    default = load_scenario(SCENARIOS / "push_forward.yaml").controller.adaptive
    with_dampers, without = fall(default.head_clearance_weight), fall(0.0)
    assert default.head_clearance_weight > 0 and default.select_unchained_at_landing
    for m in (with_dampers, without):
        assert m["first_contact_body"] in ("r_hand", "l_hand"), m["impact_times_s"]
        assert m["sim_time_s"] > m["landing_time_s"] + 1.5
        assert m["qp_failures"] == 0
    assert without["head_contact"] and without["guard_contact_times_s"]["head"] > \
        without["landing_time_s"] + 0.5
    speed = with_dampers["head_impact_speed_mps"] if with_dampers["head_contact"] else 0.0
    assert speed < without["head_impact_speed_mps"], (speed, without)


def test_sole_corners_count_as_contacts_within_the_contact_height():
    """The pre-impact QP's sole contacts are the corners nearer the floor than
    reshaping.sole_corner_contact_height: a standing robot's 8 corners (its pads' bottoms
    at the floor), none once the robot is lifted by more than the height, all 8 again
    with a height above the lift."""
    from fall_diagram.diagram import MakeFallDiagram
    from fall_diagram.reshaping import touching_sole_points

    fall = MakeFallDiagram(load_scenario(SCENARIOS / "push_forward.yaml"), method="stiff")
    robot, plant = fall.robot, fall.plant
    soles = {k: robot.contact_points(k) for k, b in enumerate(robot.impact_bodies)
             if b.name.endswith("sole")}
    ctx = plant.CreateDefaultContext()
    x = fall.x0.copy()
    plant.SetPositionsAndVelocities(ctx, robot.model_instance, x)
    assert len(touching_sole_points(robot, ctx, soles, list(soles), 0.0, 0.002)) == 8
    x[6] += 0.001  # the floating base's z: the soles 1 mm above the floor
    plant.SetPositionsAndVelocities(ctx, robot.model_instance, x)
    assert len(touching_sole_points(robot, ctx, soles, list(soles), 0.0, 0.0)) == 0
    assert len(touching_sole_points(robot, ctx, soles, list(soles), 0.0, 0.002)) == 8


def _forward_push_frozen(freeze: str, method: str = "adaptive"):
    """The forward push for 2 s (the hands land at 0.87 s; 1.1 s after it) with a
    choice of which motors stop following the pre-impact stage at the landing."""
    from fall_diagram.simulate import run

    s = load_scenario(SCENARIOS / "push_forward.yaml")
    s.controller.freeze_at_landing = freeze
    # the adaptive trunk's own choice (in S from the landing), the recovery after the
    # absorption and the stiff wrists off (tests/test_recovery.py), so that the freeze
    # alone decides what the chest does after the landing (the wrists in S, as before the
    # stiff wrists: with them stiff this fall's chest stays off its stop either way)
    s.controller.adaptive.select_unchained_at_landing = False
    s.controller.adaptive.recovery.enabled = False
    s.controller.adaptive.stiff_motors = []
    return run(s, method, duration=2.0, record=False)


def test_after_the_landing_the_trunk_holds_its_posture_and_stays_off_its_stops():
    """With freeze_at_landing "unchained" the motors on no chain, the chest and neck,
    hold the posture of the step before the hands landed, and no leg or torso joint
    reaches a stop after the landing. Without it ("none", the default: it costs the table
    falls a third more 10 ms IMU peak, docs/method.md) the pre-impact QP, whose only
    contacts are the soles, keeps driving the chest while the hands carry it: its
    references move after the landing (up to 93473f8 on drake 1.58 with DAQP CHEST_P
    reached its stop in this fall; since then, as on drake 1.51.1 with Clarabel, it stays
    off it and only the wrists arrive)."""
    from fall_diagram.metrics import LEG_TORSO_GROUPS, stop_arrivals

    def after_landing(r):
        robot, logs, m = r.fall.robot, r.logs, r.metrics
        x = logs["state"]
        nq = robot.plant.num_positions()
        q, v = x[:, robot.q_index], x[:, nq + robot.v_index]
        k_land = int(np.searchsorted(logs["t"], m["landing_time_s"]))
        return robot, q, k_land, [(robot.motors[j], s) for k, j, s in
                                  stop_arrivals(q, v, robot.lower, robot.upper) if k >= k_land]

    frozen = _forward_push_frozen("unchained")
    robot, q, k, arrivals = after_landing(frozen)
    assert frozen.metrics["first_impact_body"] in ("r_hand", "l_hand")
    trunk = [robot.motor(m) for m in ("CHEST_P", "CHEST_Y", "NECK_Y", "NECK_P")]
    # from the first step after the landing on, the trunk's references are the posture of
    # the step before it (the impact monitor's frozen posture)
    held = frozen.logs["q_ref"][k + 1:, trunk]
    assert np.allclose(held, held[0], atol=1e-12)
    assert np.abs(held[0] - q[k - 1, trunk]).max() < 0.02
    assert not [a for a in arrivals if any(g in a[0] for g in LEG_TORSO_GROUPS)], arrivals
    free = _forward_push_frozen("none")
    _, _, k, arrivals = after_landing(free)
    chest = free.logs["q_ref"][k + 1:, robot.motor("CHEST_P")]
    assert np.ptp(chest) > 0.02, np.ptp(chest)


@pytest.mark.parametrize("which, expected", [
    ("walls", {"floor": False, "top": False, "back": True}),
    ("behind", {"floor": False, "top": False, "back": True}),
    ("obstacles", {"floor": False, "top": True, "back": True}),
    ("all", {"floor": True, "top": True, "back": True}),
])
def test_reach_surfaces_choose_the_hands_the_reach_task_drives(which, expected):
    """reshaping.reach_surfaces against the diagram's own surfaces: the floor, a box's top
    (a table's) and a box's vertical face (a wall's), each as a hand's planned surface,
    with its BIP ahead of the standing robot; "behind" adds the top when the BIP is
    behind the torso's frontal plane (a backward fall onto a table), not the floor."""
    from fall_diagram.diagram import MakeFallDiagram
    from fall_diagram.landing import HandLandingPlan

    s = load_scenario(SCENARIOS / "fall_wall.yaml")
    s.environment.boxes[0].landing_faces = ["top", "back"]
    s.controller.reshaping.reach_surfaces = which
    fd = MakeFallDiagram(s, method="adaptive")
    reshaper = fd.preimpact.reshaper
    plant = reshaper.robot.plant
    ctx = plant.GetMyContextFromRoot(fd.diagram.CreateDefaultContext())
    R_WT = reshaper.robot.frame("torso").CalcPoseInWorld(ctx).rotation()
    got, behind = {}, {}
    for i, surface in enumerate(reshaper.surfaces):
        for side, x in (("ahead", 1.0), ("behind", -1.0)):
            bip = np.array([x, 0.0, 0.8])
            plan = HandLandingPlan("r_hand", i, surface.name, bip, bip, True, True, 0.0)
            kind = "floor" if reshaper._is_floor(plan) else surface.name.split("/")[-1]
            (got if side == "ahead" else behind)[kind] = reshaper._reaches_for(plan, ctx, R_WT)
    assert got == expected
    if which == "behind":
        assert behind == {"floor": False, "top": True, "back": True}
    else:
        assert behind == expected


@pytest.mark.parametrize("end_at_landing", [False, True])
def test_a_landed_hands_tasks_end_with_end_hand_tasks_at_landing(end_at_landing):
    """reshaping.end_hand_tasks_at_landing: once the right hand's chain is released (its
    motors in the post-impact stage), its position, reach and wall-approach tasks and the
    hands' relative distance leave the pre-impact QP's task list; the left hand's stay,
    and the wall still brings the head's dampers and the landed brakes (the joints' and
    the torso's). Off: the list is the one before the landing plus the brakes."""
    from fall_diagram.diagram import MakeFallDiagram
    from fall_diagram.landing import HandLandingPlan, LandingPlan

    s = load_scenario(SCENARIOS / "fall_wall.yaml")
    s.controller.reshaping.end_hand_tasks_at_landing = end_at_landing
    s.controller.reshaping.landed_brake_torso_kv = 20.0  # the torso's brake on too
    fd = MakeFallDiagram(s, method="adaptive")
    reshaper = fd.preimpact.reshaper
    ctx = reshaper.robot.plant.GetMyContextFromRoot(fd.diagram.CreateDefaultContext())
    wall = next(i for i, surface in enumerate(reshaper.surfaces)
                if not reshaper._is_floor(HandLandingPlan("r_hand", i, surface.name,
                                                          np.zeros(3), np.zeros(3), True,
                                                          True, 0.0)))
    hands = {h: HandLandingPlan(h, wall, reshaper.surfaces[wall].name,
                                np.array([-0.6, y, 1.2]), np.array([-0.6, y, 1.2]), True,
                                False, 0.0)
             for h, y in (("r_hand", -0.2), ("l_hand", 0.2))}
    plan = LandingPlan(hands, np.zeros(3), np.array([0, 0, 1.0]), np.array([0, 0, 1.0]),
                       np.array([-1.0, 0, 0]), False)
    d_f = np.array([-1.0, 0.0, 0.0])
    names = lambda tasks: {t.name for t in tasks}  # noqa: E731
    before = names(reshaper.tasks_for(ctx, d_f, plan))
    assert {"r_hand_position", "r_hand_reach", "l_hand_position", "l_hand_reach",
            "hands_relative_distance"} <= before
    after = names(reshaper.tasks_for(ctx, d_f, plan, landed=True, landed_hands=["r_hand"]))
    assert {"landed_brake", "landed_torso_brake"} <= after
    assert "torso_orientation" not in after
    assert any(n.startswith("head_wall") for n in after)
    gone = {"r_hand_position", "r_hand_reach", "r_hand_wall_approach",
            "hands_relative_distance"}
    if end_at_landing:
        assert not gone & after and {"l_hand_position", "l_hand_reach"} <= after
    else:
        assert after == (before - {"torso_orientation"}) | {"landed_brake",
                                                             "landed_torso_brake"}


def test_body_tangents_make_the_push_the_same_whatever_the_robots_heading():
    """The QPs' friction pyramids and one-sided contact frames from each contact body's x
    axis (`contact_tangents: body`, the four QP configs' default): the forward push turned with
    the robot by 45 degrees about the vertical is the same fall (first hand and its time,
    stop arrivals, the 10 ms IMU peak within 10 %; the plant's friction is isotropic).
    With the world's axes (`world`, the default up to 93473f8) the 45-degree fall is another one (the other hand
    first, two stop arrivals: drake 1.58 with DAQP and 1.51.1 with Clarabel alike),
    docs/gain_qp.md."""
    from fall_diagram.campaign.parameters import load_with_parameters
    from fall_diagram.simulate import run

    def fall(degrees: float, tangents):
        # the robot and its push turned together (the campaigns' heading_deg)
        s = load_with_parameters(SCENARIOS / "push_forward.yaml", {"heading_deg": degrees})
        c = s.controller
        for qp in (c.reshaping.qp, c.flight.qp, c.adaptive.qp, c.adaptive.stance.qp):
            if tangents is None:  # the defaults
                assert qp.contact_tangents == "body"
            else:
                qp.contact_tangents = tangents
        s.duration = 1.6  # the landing at 0.87 s, its absorption and stop arrivals
        m = run(s, "adaptive", record=False).metrics
        assert m["qp_failures"] == 0 and m["preimpact_qp_failures"] == 0
        assert m["sim_time_s"] > m["first_contact_time_s"] + 0.7
        return m

    def outcome(m):
        return m["first_contact_body"], m["stop_arrivals"]

    body = [fall(degrees, None) for degrees in (0.0, 45.0)]
    assert outcome(body[0]) == outcome(body[1])
    assert abs(body[0]["first_contact_time_s"] - body[1]["first_contact_time_s"]) < 1.5e-3
    peaks = [m["peak_imu_accel_z_filtered_mps2"] for m in body]
    assert abs(peaks[0] - peaks[1]) < 0.1 * peaks[0], peaks
    world = [fall(degrees, "world") for degrees in (0.0, 45.0)]
    assert outcome(world[0]) != outcome(world[1])
