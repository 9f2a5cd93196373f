"""Closed loop with the adaptive-gains QP (paper V) after the 1 m drop, and its fallback."""

import numpy as np
import pytest

from conftest import PAPER_QP, SCENARIOS, drop_run, drop_scenario
from fall_diagram.layouts import QP_STATUS
from fall_diagram.systems.adaptive_controller import AdaptiveGains
from fall_diagram.systems.kinematics import Kinematics


def tick_rows(run):
    ticks = QP_STATUS.get(run.logs["qp_status"], "ticks")
    return np.flatnonzero(np.diff(np.concatenate([[0.0], ticks])) > 0)


def test_adaptive_keeps_torques_within_limits_at_every_tick():
    run = drop_run("adaptive", extra=PAPER_QP)
    robot = run.fall.robot
    rows = tick_rows(run)
    assert len(rows) > 100  # the QP ran every control period after the impact
    legs = robot.chains["right_leg"] + robot.chains["left_leg"]
    tau = run.logs["tau_unclipped"][rows][:, legs]
    assert np.all(np.abs(tau) <= robot.effort_limit[legs] * (1 + 1e-6) + 1e-6)


def test_adaptive_gains_are_the_qps_not_the_stiff_ones():
    """After the impact the legs' gains are far below the stiff ones most of the time: the
    QP relaxes them (paper V)."""
    run = drop_run("adaptive", extra=PAPER_QP)
    ctrl = run.fall.gains
    t_imp = run.metrics["impact_time_s"]
    after = run.logs["t"] > t_imp + 0.01
    for joint in ("R_HIP_P", "R_KNEE_P", "R_ANKLE_P"):
        i = run.fall.robot.motor(joint)
        assert np.median(run.logs["kp"][after, i]) < 0.2 * ctrl.kp_stiff[i], joint


def test_adaptive_stays_off_knee_limit_and_is_softer_than_stiff():
    adaptive, stiff = drop_run("adaptive", extra=PAPER_QP), drop_run("stiff")
    robot = adaptive.fall.robot
    for knee in ("R_KNEE_P", "L_KNEE_P"):
        q = adaptive.logs["state"][:, robot.q_index[robot.motor(knee)]]
        assert robot.upper[robot.motor(knee)] - q.max() > 0.5
    for key in ("peak_imu_accel_z_filtered_mps2", "peak_imu_accel_z_filtered_after_10ms_mps2"):
        assert adaptive.metrics[key] < stiff.metrics[key], key
    assert adaptive.metrics["qp_failures"] == 0
    assert adaptive.metrics["qp_programs_built"] <= 4  # one per contact configuration


def test_qp_metrics_reported():
    m = drop_run("adaptive", extra=PAPER_QP).metrics
    for key in ("qp_failures", "qp_solve_ms_median", "qp_solve_ms_p99", "qp_tick_ms_median",
                "qp_tick_ms_p99"):
        assert key in m and m[key] is not None, key
    assert m["qp_tick_ms_median"] >= m["qp_solve_ms_median"] > 0


def test_infeasible_qp_falls_back_and_the_run_completes():
    """The paper's hard contact-velocity bound, made nearly impossible (0 m/s with a tiny
    qdd box): most ticks fail; the simulation still completes, failures are counted, and at
    each failed tick the legs hold the gains they had (the last feasible, or stiff)."""
    from fall_diagram.simulate import run

    s = drop_scenario(0.7, extra="""  controller:
    adaptive:
      qp: {contact_velocity_slack_weight: null, contact_velocity_bound: 0.0, qdd_bound: 0.1}
      stance: {enabled: false}
""")
    r = run(s, "adaptive", record=False)
    m = r.metrics
    assert m["sim_time_s"] == pytest.approx(0.7)
    assert m["qp_failures"] > 10
    rows = tick_rows(r)
    status = r.logs["qp_status"]
    failed = rows[QP_STATUS.get(status[rows], "success") == 0]
    assert len(failed) == m["qp_failures"]
    # the first failed tick is named, at or after the impact that starts the QP
    assert m["qp_first_failure_s"] == pytest.approx(r.logs["t_qp_status"][failed[0]])
    assert m["qp_first_failure_s"] >= m["impact_time_s"]
    from fall_diagram.cli import _summary
    assert f"failures (the first at {m['qp_first_failure_s']:.3f} s)" in _summary(m)
    legs = r.fall.robot.chains["right_leg"] + r.fall.robot.chains["left_leg"]
    for k in failed:
        np.testing.assert_array_equal(r.logs["kp"][k, legs], r.logs["kp"][k - 1, legs])
        np.testing.assert_array_equal(r.logs["kd"][k, legs], r.logs["kd"][k - 1, legs])


class SensorFault(AdaptiveGains):
    """Test-side fault injector: from FAULT_T on, the QP sees a non-finite state (a sensor
    fault), while the plant goes on."""

    FAULT_T = 0.55

    def kinematics(self, context):
        kinematics = super().kinematics(context)
        if context.get_time() < self.FAULT_T:
            return kinematics
        broken = Kinematics(kinematics.plant)
        broken.update(np.full_like(kinematics.x, np.nan))
        return broken


def test_nan_state_is_a_counted_failure_that_holds_the_last_gains(monkeypatch):
    from pydrake.systems.analysis import Simulator

    import fall_diagram.diagram
    from fall_diagram.diagram import MakeFallDiagram
    from fall_diagram.simulate import collect_logs

    monkeypatch.setattr(fall_diagram.diagram, "AdaptiveGains", SensorFault)
    fall = MakeFallDiagram(drop_scenario(0.7, PAPER_QP), method="adaptive")
    assert isinstance(fall.gains, SensorFault)
    sim = Simulator(fall.diagram)
    fall.set_initial_state(sim.get_mutable_context())
    sim.AdvanceTo(0.7)
    logs = collect_logs(fall, sim.get_context())
    s = logs["qp_status"]
    t = logs["t"]
    assert QP_STATUS.get(s[-1], "failures") > 10
    # before the fault the gains changed tick to tick; from it on they are held
    before = logs["kp"][(t > 0.46) & (t < SensorFault.FAULT_T)]
    assert np.ptp(before, axis=0).max() > 1.0
    held = logs["kp"][t > SensorFault.FAULT_T + 0.006]
    np.testing.assert_array_equal(held, np.broadcast_to(held[0], held.shape))


def test_qp_contacts_are_the_impacted_bodies_predefined_points():
    """Choice: the QP's contacts are each touching impact body's predefined points (4 sole
    corners in the sole plane), not the contact results' points."""
    from fall_diagram.diagram import MakeFallDiagram

    fall = MakeFallDiagram(drop_scenario(0.1), method="adaptive")
    ctrl, robot = fall.gains, fall.robot
    names = [b.name for b in robot.impact_bodies]
    r_sole = ctrl.contact_points[names.index("r_sole")]
    assert len(r_sole) == 4
    p = np.array([c.p_BC for c in r_sole])
    np.testing.assert_allclose(p[:, 2], 0.0, atol=1e-12)  # the sole plane
    np.testing.assert_allclose(sorted(set(np.round(np.abs(p[:, 0]), 6))), [0.09])
    assert all(c.body_name == "r_sole" for c in r_sole)
    # one point per knee and hand pad
    assert len(ctrl.contact_points[names.index("r_knee")]) == 1
    # during the drop the QP got 8 points with both feet down
    s = drop_run("adaptive", extra=PAPER_QP).logs["qp_status"]
    assert QP_STATUS.get(s, "num_contacts").max() == 8


def test_a_hand_on_a_wall_gets_the_walls_normal_in_the_gain_qp():
    """With contact_normals "surface" the gain QP's contact normal is the touched face's:
    a hand against a wall is pushed horizontally (its friction cone about the wall's
    normal, its one-sided velocity row into the wall), a sole on the floor upwards. A wall
    placed where the right hand is in the initial posture, 3 cm ahead of it."""
    from fall_diagram.diagram import MakeFallDiagram
    from fall_diagram.scenario import load_scenario

    def build(wall_x, normals="surface"):
        sc = load_scenario(SCENARIOS / "fall_wall.yaml")
        sc.environment.boxes[0].center = [wall_x, 0.0, 1.0]
        sc.controller.adaptive.contact_normals = normals
        fall = MakeFallDiagram(sc, method="adaptive")
        ctx = fall.plant.CreateDefaultContext()
        fall.plant.SetPositionsAndVelocities(ctx, fall.robot.model_instance, fall.x0)
        return fall, ctx

    fall, ctx = build(3.0)
    names = [b.name for b in fall.robot.impact_bodies]
    hand, sole = names.index("r_hand"), names.index("r_sole")
    X = fall.robot.body(fall.robot.impact_bodies[hand].body).EvalPoseInWorld(ctx)
    p_hand = X.multiply(np.mean([p.p_BC for p in fall.gains.contact_points[hand]], axis=0))
    assert p_hand[2] > 0.3  # in the air: no face within reach, world up
    np.testing.assert_allclose(fall.gains.touching_points(ctx, [hand])[0].normal_W, [0, 0, 1])
    # the wall's back face (it is 0.1 m thick) 3 cm ahead of the hand's contact point
    fall, ctx = build(p_hand[0] + 0.03 + 0.05)
    points = fall.gains.touching_points(ctx, [hand, sole])
    n_hand = [p.normal_W for p in points if p.body_name == fall.gains.contact_points[hand][0]
              .body_name]
    n_sole = [p.normal_W for p in points if p.body_name == fall.gains.contact_points[sole][0]
              .body_name]
    assert len(n_hand) == len(fall.gains.contact_points[hand]) and len(n_sole) == 4
    np.testing.assert_allclose(n_hand, [[-1.0, 0.0, 0.0]] * len(n_hand), atol=1e-12)
    np.testing.assert_allclose(n_sole, [[0.0, 0.0, 1.0]] * 4, atol=1e-12)
    # the default, "up": world up at the wall too
    fall, ctx = build(p_hand[0] + 0.03 + 0.05, "up")
    np.testing.assert_allclose([p.normal_W for p in fall.gains.touching_points(ctx, [hand])],
                               [[0.0, 0.0, 1.0]] * len(n_hand))


def test_fig5_knee_damping_rises_then_drops_to_zero_when_the_knee_turns():
    """The paper's Fig. 5: right after the impact the knee's error is ~0 and its velocity
    large, so the QP uses B; when the knee stops flexing and turns (its velocity changes
    sign) B falls to 0 and K carries the torque (B >= 0 cannot oppose the new velocity).
    The paper's QP alone (drop_1m_paper_qp.yaml): no stance controller, which takes over
    20 ms after the impact by default, and no hold rows or engagement floor (with the
    floor K >= 0.2 K_max carries the flexing knee and B damps its return instead;
    docs/method.md)."""
    from fall_diagram.simulate import run

    s = drop_scenario(0.75, extra=PAPER_QP)
    r = run(s, "adaptive", record=False)
    robot = r.fall.robot
    knee = robot.motor("R_KNEE_P")
    t = r.logs["t"]
    v = r.logs["state"][:, r.fall.plant.num_positions() + robot.v_index[knee]]
    rows = tick_rows(r)
    t_imp = r.metrics["impact_time_s"]
    assert r.metrics["stance_started_s"] is None
    adaptive_ticks = rows[t[rows] > t_imp]
    B = r.logs["kd"][adaptive_ticks, knee]
    K = r.logs["kp"][adaptive_ticks, knee]
    vt = v[adaptive_ticks]
    flexing = vt > 0.5
    turned = np.flatnonzero(vt < 0)
    assert flexing[:5].all() and len(turned), "the knee flexes, then turns back"
    first_turn = turned[0]
    assert B[:first_turn].max() > 20.0  # damping rises while the knee flexes
    assert np.all(B[first_turn:first_turn + 3] < 0.01 * B[:first_turn].max())
    assert np.all(K[first_turn:first_turn + 3] > 10.0)  # K takes over the torque


def test_the_adaptive_robot_stands_after_the_1m_drop():
    """5 s after the impact the robot still stands, at rest: the stance controller took
    over once the impact was absorbed, and no leg or torso joint hit a stop."""
    from fall_diagram.simulate import run

    s = drop_scenario(6.0, extra="  stop_at_rest: {enabled: true}\n")
    m = run(s, "adaptive", record=False).metrics
    assert m["stance_started_s"] is not None and not m["stance_ended_by_impact"]
    assert m["toppled"] is False and m["final_torso_tilt_rad"] < 0.1
    assert m["at_rest_at_end"]
    assert m["stop_arrivals_legs_torso"] == 0
    assert not m["torso_contact"] and not m["head_contact"]


PAPER_ROWS = ("  controller: {adaptive: {torque_guard: null, limit_damper_weight: 0.0, "
              "airborne_qp: false, "
              "qp: {hold_torque_rows: false, "
              "engagement_floor: null, gain_rate_weight: 0.0}}}\n")


def test_torque_promise_holds_between_ticks_in_tilted_moving_drops():
    """1.25-1.35 m drops released rolled by 0.1 rad and moving at 0.5 m/s: one sole lands
    first and the legs' velocities swing through the 5 ms holds. With the default gain QP
    the selected joints' commanded torque (K e + B edot at every plant step, from each
    joint's first tick after its impact) stays within 1.05 x its limit, and no loaded
    selected joint is servo-off. The paper's rows alone (limits at the ticks only) exceed
    it in some of the same drops, and leave joints servo-off."""
    from fall_diagram.simulate import run

    def metrics(height, extra):
        s = drop_scenario(0.7, extra=extra)
        s.initial.drop_height = height
        s.initial.base_rpy = [0.1, 0.0, 0.0]
        s.initial.base_velocity = [0.5, 0.0, 0.0]
        return run(s, "adaptive", record=False).metrics

    paper_exceeds = 0
    for height in (1.25, 1.31, 1.34):
        default, paper = metrics(height, ""), metrics(height, PAPER_ROWS)
        assert default["stance_started_s"] is not None  # the gain phase ran to its end
        assert default["max_selected_torque_ratio"] <= 1.05, (height, default)
        assert default["gain_zero_fraction"] <= 0.02, (height, default["gain_zero_fraction"])
        assert paper["gain_zero_fraction"] > 0.05, (height, paper["gain_zero_fraction"])
        paper_exceeds += paper["max_selected_torque_ratio"] > 1.05
    assert paper_exceeds >= 1, "the paper's rows keep the promise too: the test shows nothing"


def test_torque_guard_keeps_the_promise_when_the_hands_bounce():
    """The forward push: the hands land, bounce off and land again, and the arm joints'
    e and edot change within a 5 ms hold faster than the hold rows predict. With the
    defaults (the torque guard re-solves the QP at the plant steps where the held gains
    would exceed a limit, and a chain that bounced off gets the QP without contacts
    instead of its last gains) no selected joint's commanded torque exceeds 1.05 x its
    limit at any plant step after its first tick; with neither (the last gains held
    through the bounce, the QP at the control ticks only) the same fall exceeds it. On
    drake 1.58 with DAQP the guard itself also has to act (on drake 1.51.1 with Clarabel
    this fall's trajectory needs only the QP without contacts). The wrists are in S here
    (stiff_motors []), as the paper's chains have them: the bouncing hands turn them
    fastest, and with the default stiff wrists the guard has nothing to do in this fall
    (tests/test_recovery.py holds the promise at the defaults)."""
    from conftest import SCENARIOS
    from fall_diagram.gain_qp import available_solvers
    from fall_diagram.scenario import load_scenario
    from fall_diagram.simulate import run

    def metrics(off):
        s = load_scenario(SCENARIOS / "push_forward.yaml")
        s.controller.adaptive.stiff_motors = []
        if off:
            s.controller.adaptive.torque_guard = None
            s.controller.adaptive.airborne_qp = False
        return run(s, "adaptive", record=False).metrics

    guarded, unguarded = metrics(False), metrics(True)
    assert guarded["first_impact_body"].endswith("hand")
    assert guarded["qp_failures"] == 0
    assert guarded["max_selected_torque_ratio"] <= 1.05, guarded["max_selected_torque_ratio"]
    if "daqp" in available_solvers():
        assert guarded["qp_guard_ticks"] > 0
    assert unguarded["qp_guard_ticks"] == 0
    assert unguarded["max_selected_torque_ratio"] > 1.05, unguarded["max_selected_torque_ratio"]


def test_joint_limit_damper_keeps_a_swinging_hip_off_its_stop():
    """A drop of the fall suite (1.32 m, rolled 0.12 rad, 0.16 m/s): the touchdown swings
    L_HIP_R at about 6 rad/s towards its limit under the compliant gains. Without the
    gain QP's joint-limit damper it arrives at its stop (faster than 0.2 rad/s) in the
    first 0.1 s; with it (default) no leg or torso joint does, the robot stands upright
    2 s after the touchdown, and the
    10 ms IMU peak stays within 3 % of the run without the damper."""
    from fall_diagram.simulate import run

    def metrics(weight):
        s = drop_scenario(2.5)
        s.initial.drop_height = 1.32131
        s.initial.base_rpy = [-0.11920409209311343, 0.05029834107279259, -0.003002069680155872]
        s.initial.base_velocity = [0.15806960022820768, 0.006196286363185946, 0.0]
        if weight is not None:
            s.controller.adaptive.limit_damper_weight = weight
        return run(s, "adaptive", record=False).metrics

    damped, free = metrics(None), metrics(0.0)
    assert free["stop_arrivals_legs_torso"] >= 1
    assert "L_HIP_R" in [j for j, n in free["stop_arrivals_per_joint"].items() if n]
    assert damped["stop_arrivals_legs_torso"] == 0, damped["stop_arrivals_per_joint"]
    assert not damped["toppled"] and damped["final_torso_tilt_rad"] < 0.1
    p = "peak_imu_accel_z_filtered_mps2"
    assert abs(damped[p] / free[p] - 1.0) < 0.03, (damped[p], free[p])


SIDEWAYS_DROP = """
sideways_drop:
  duration: 3.0
  initial:
    drop_height: 0.64
    base_velocity: [0.33, 0.30, 0.0]
    joint_positions: {R_HIP_P: -0.15, R_KNEE_P: 0.30, R_ANKLE_P: -0.15,
                      L_HIP_P: -0.15, L_KNEE_P: 0.30, L_ANKLE_P: -0.15,
                      R_SHOULDER_R: -0.15, L_SHOULDER_R: 0.15,
                      R_ELBOW_P: -0.30, L_ELBOW_P: -0.30}
  recording: {enabled: false}
  fall_detection: {enabled: false}
"""


def test_a_foot_that_lifts_in_the_stance_comes_back_down_where_it_stood():
    """A 0.64 m drop moving at 0.45 m/s diagonally: after the landing one sole unloads.
    The stance puts it back down, where it stood, before the CoM diverges
    (`stance.foot_kp`/`foot_weight`, `foot_hold_xy`), and the robot stands on both feet.
    With the former foot task (kp 100, weight 10, no horizontal hold) the lifted foot
    hovered 10-15 mm over the floor and drifted sideways, and this drop toppled within
    3 s (the fall suite's drops: 6 toppled then, 0 now; docs/reproduction.md)."""
    from fall_diagram.scenario import load_scenario
    from fall_diagram.simulate import run

    r = run(load_scenario(data=SIDEWAYS_DROP), "adaptive", record=False)
    m, robot = r.metrics, r.fall.robot
    assert m["stance_started_s"] is not None and not m["stance_ended_by_impact"]
    assert m["toppled"] is False and m["final_torso_tilt_rad"] < 0.1
    assert m["stop_arrivals_legs_torso"] == 0
    soles = [k for k, b in enumerate(robot.impact_bodies) if b.name.endswith("sole")]
    forces = r.logs["contact_forces"]
    threshold = r.fall.scenario.controller.impact_force_threshold
    assert np.all(forces[-1, soles] > threshold)  # both feet carry the robot at the end
    # the feet did not walk: each sole's centre moved less than 3 cm from the stance's
    # start to the end
    plant = robot.plant
    ctx = plant.CreateDefaultContext()
    t = r.logs["t"]
    x = r.logs["state"]

    def sole_xy(i):
        plant.SetPositionsAndVelocities(ctx, x[i])
        return [robot.frame(robot.impact_bodies[k].name).CalcPoseInWorld(ctx)
                .translation()[:2] for k in soles]

    start = sole_xy(int(np.searchsorted(t, m["stance_started_s"])))
    end = sole_xy(len(t) - 1)
    for a, b in zip(start, end):
        assert np.linalg.norm(b - a) < 0.03


def test_contact_hold_keeps_a_bounced_off_body_in_the_gain_qp_contacts():
    """`controller.adaptive.contact_hold`: an impact body stays in the gain QP's contacts for
    that long after its last tick above the impact force threshold. In the forward push the
    pads cross the 5 N threshold on and off after the landing: at the default (0) every
    tick's contact points are those of the bodies above the threshold; with a 50 ms hold
    some ticks have more, and never those of a body untouched for longer than the hold."""
    from conftest import SCENARIOS
    from fall_diagram.layouts import QP_STATUS
    from fall_diagram.scenario import load_scenario
    from fall_diagram.simulate import run

    def ticks(hold):
        s = load_scenario(SCENARIOS / "push_forward.yaml")
        s.duration = 1.6  # the hands land at 0.87 s, a knee at 1.36 s
        s.controller.adaptive.contact_hold = hold
        result = run(s, "adaptive", record=False)
        logs, gains = result.logs, result.fall.gains
        t = logs["t"]
        n = QP_STATUS.get(logs["qp_status"], "ticks")
        rows = np.flatnonzero(np.diff(np.concatenate([[0.0], n])) > 0)
        # a tick's status shows at the sample after the step whose inputs it read
        seen = rows - 1
        points = np.array([len(p) for p in gains.contact_points])
        threshold = s.controller.impact_force_threshold
        nb = len(points)
        touched = logs["impact_times"][seen][:, :nb] >= 0
        above = (logs["contact_forces"][seen][:, :nb] > threshold) & touched
        # each body's last tick above the threshold, at each tick
        last = np.full(nb, -np.inf)
        within = np.zeros_like(above)
        for i, r in enumerate(seen):
            last = np.where(above[i], t[r], last)
            within[i] = touched[i] & (t[r] - last <= hold + 1e-9)
        used = QP_STATUS.get(logs["qp_status"], "num_contacts")[rows]
        active = QP_STATUS.get(logs["qp_status"], "active")[rows] > 0
        return used[active], (above @ points)[active], (within @ points)[active]

    used, now, held = ticks(0.0)
    assert len(used) > 50 and np.array_equal(used, now)
    used, now, held = ticks(0.05)
    assert np.array_equal(used, held)  # the held bodies' points, no others
    # the hold acted: ticks with a held body (at aba05bb 2 on drake 1.51.1 with Clarabel,
    # 3 or more on drake 1.58 with DAQP)
    assert np.count_nonzero(used > now) >= 1


def test_the_feet_first_rate_window_opens_only_at_a_landing_on_the_soles():
    """`gain_rate_window_feet_first`: the window of the heavy rate term opens at the soles'
    impacts when they come before any hand or knee (the legs' motors, for the window's
    length), and not at all in a fall that lands on a hand first, whose later sole
    impacts open nothing; without the option every impact opens it for its chain."""
    from fall_diagram.diagram import MakeFallDiagram

    extra = """
  controller:
    adaptive:
      qp: {gain_rate_window: 0.5, gain_rate_window_weight: 3.0e+7,
           gain_rate_window_feet_first: %s}
"""
    ctrl = MakeFallDiagram(drop_scenario(0.1, extra % "true"), method="adaptive").gains
    every = MakeFallDiagram(drop_scenario(0.1, extra % "false"), method="adaptive").gains
    robot = ctrl.robot
    names = [b.name for b in robot.impact_bodies]
    legs = np.array(robot.chain_motors_of_bodies([names.index("r_sole"),
                                                  names.index("l_sole")]))
    arm = np.array(robot.chain_motors_of_bodies([names.index("r_hand")]))
    sel = np.union1d(legs, arm)
    in_legs = np.isin(sel, legs)

    def times(**t):
        out = -np.ones(len(names))
        for name, value in t.items():
            out[names.index(name)] = value
        return out

    window = 0.5
    # a drop: the soles at 0.45 s, a hand later at 0.6 s
    drop = times(r_sole=0.45, l_sole=0.452, r_hand=0.6)
    inside = ctrl._in_window(0.7, drop, sel, window)
    assert inside[in_legs].all() and not inside[~in_legs].any()
    assert not ctrl._in_window(0.96, drop, sel, window).any()  # 0.5 s after the soles
    assert every._in_window(0.7, drop, sel, window).all()  # the hand's chain too
    # a push onto the hands: the hand at 1.0 s, the soles re-touch after it
    push = times(r_hand=1.0, r_sole=1.2, l_sole=1.3)
    assert not ctrl._in_window(1.25, push, sel, window).any()
    assert every._in_window(1.25, push, sel, window).all()
