"""The adaptive method's recovery after the absorption (controller.adaptive.recovery)
and its stiff wrists (controller.adaptive.stiff_motors): in closed loop, the forward push
onto the hands, run 1.6 s past the landing (the scenario's 2.5 s)."""

import functools

import numpy as np

from conftest import SCENARIOS
from fall_diagram.scenario import load_scenario


@functools.lru_cache(maxsize=None)
def forward_push_recovering():
    from fall_diagram.simulate import run

    s = load_scenario(SCENARIOS / "push_forward.yaml")
    s.controller.adaptive.recovery.enabled = True
    s.controller.adaptive.select_unchained_at_landing = True
    return s, run(s, "adaptive", record=False)


@functools.lru_cache(maxsize=None)
def forward_push_without_recovery():
    from fall_diagram.simulate import run

    s = load_scenario(SCENARIOS / "push_forward.yaml")
    s.controller.adaptive.recovery.enabled = False
    s.controller.adaptive.select_unchained_at_landing = False
    s.controller.freeze_at_landing = "none"
    return run(s, "adaptive", record=False)


def _state(result):
    robot, logs = result.fall.robot, result.logs
    nq = robot.plant.num_positions()
    x = logs["state"]
    return robot, logs, x[:, robot.q_index], x[:, nq + robot.v_index]


def test_each_landed_arm_recovers_once_still_to_the_stiff_gains_on_the_reached_posture():
    """Each arm whose hand landed leaves the gain QP once its hand touched `after` ago and
    its motors are slower than `speed`; from the end of the ramp on its gains are the
    stiff ones and its references the posture it had at the start, which it then holds
    (the body lies on the hands: a compliant arm drifts into its stops there)."""
    from fall_diagram.diagram import stiff_gains

    s, r = forward_push_recovering()
    robot, logs, q, v = _state(r)
    t, rec = logs["t"], s.controller.adaptive.recovery
    starts = logs["recovery_times"][-1]
    impacts = logs["impact_times"][-1]
    kp_stiff, kd_stiff = stiff_gains(robot, s)
    arms = [k for k, b in enumerate(robot.impact_bodies) if b.name.endswith("hand")]
    assert all(impacts[k] >= 0 for k in arms), impacts
    kept_stiff = set(s.controller.adaptive.stiff_motors)  # out of S: nothing to recover
    for k in arms:
        motors = [robot.motor(m) for m in robot.impact_bodies[k].motors
                  if m not in kept_stiff]
        t0 = starts[motors]
        assert np.all(t0 == t0[0]) and t0[0] >= impacts[k] + rec.after - 1e-9, (t0, impacts)
        i0 = int(np.argmin(np.abs(t - t0[0])))
        # the tick reads the state of the plant step after it (docs/method.md)
        assert min(np.abs(v[i, motors]).max() for i in (i0, i0 + 1)) < rec.speed
        before = (t > impacts[k] + 0.01) & (t < t0[0])
        assert np.any(logs["kp"][before][:, motors] < 0.5 * kp_stiff[motors]), \
            "the arm was not compliant before the recovery"
        done = np.flatnonzero(t > t0[0] + rec.ramp_time + s.controller.control_period)
        assert len(done) > 0.5 / s.plant.time_step, "too little of the run after the ramp"
        assert np.allclose(logs["kp"][done][:, motors], kp_stiff[motors])
        assert np.allclose(logs["kd"][done][:, motors], kd_stiff[motors])
        q_ref = logs["q_ref"][done][:, motors]
        assert np.ptp(q_ref, axis=0).max() < 1e-12
        assert np.abs(q_ref[0] - q[i0 + 1, motors]).max() < 2e-3
        # the stiff PD's deflection under the trunk's weight; the paper's gains (the QP to
        # the end) let the same arm go on moving from where it was at t0
        held = np.abs(q[done][:, motors] - q_ref[0]).max()
        _, _, q_free, _ = _state(forward_push_without_recovery())
        drift = np.abs(q_free[done][:, motors] - q_free[i0 + 1, motors]).max()
        assert held < 0.1 and held < drift, (held, drift)
    assert r.metrics["recovered_motors"] == int(np.count_nonzero(starts >= 0))
    assert r.metrics["recovery_started_s"] == float(starts[starts >= 0].min())


def test_the_trunk_selected_at_the_landing_complies_then_recovers_off_its_stops():
    """With select_unchained_at_landing the chest and neck join the gain QP at the
    landing, on the posture frozen then (their gains are the QP's, below stiff), recover
    after the landed chains, and reach no stop; the default run's chest (the pre-impact
    stage's references after the landing) does reach CHEST_P's stop in this fall on
    drake 1.58 with DAQP (tests/test_preimpact_closed_loop.py)."""
    from fall_diagram.diagram import stiff_gains
    from fall_diagram.metrics import stop_arrivals

    s, r = forward_push_recovering()
    robot, logs, q, v = _state(r)
    t, m = logs["t"], r.metrics
    kp_stiff, _ = stiff_gains(robot, s)
    trunk = [robot.motor(n) for n in ("CHEST_P", "CHEST_Y", "NECK_Y", "NECK_P")]
    starts = logs["recovery_times"][-1]
    landing = m["landing_time_s"]
    assert np.all(starts[trunk] > landing + s.controller.adaptive.recovery.after - 1e-9)
    between = (t > landing + 0.01) & (t < starts[trunk].min())
    assert np.any(logs["kp"][between][:, trunk] < 0.5 * kp_stiff[trunk])
    k_land = int(np.searchsorted(t, landing))
    arrivals = [robot.motors[j] for k, j, _ in stop_arrivals(q, v, robot.lower, robot.upper)
                if k >= k_land and j in trunk]
    assert not arrivals, arrivals
    assert m["qp_failures"] == 0


@functools.lru_cache(maxsize=None)
def forward_push_compliant_wrists():
    from fall_diagram.simulate import run

    s = load_scenario(SCENARIOS / "push_forward.yaml")
    s.controller.adaptive.stiff_motors = []  # the paper's S: the whole arm chain
    return run(s, "adaptive", record=False)


def test_stiff_wrists_keep_the_hands_impact_off_the_wrist_stops_at_the_same_waist_shock():
    """The default keeps the wrists stiff after the hands land (out of the gain QP's S).
    In the forward push, with the wrists in S as the paper's chains have them, both
    wrists' pitch reaches its stop about 0.1 s after the hands land, at more than 3 rad/s
    (5.4-5.7 on drake 1.58 with DAQP and on 1.51.1 with Clarabel), the drive braking at
    its 12.4 N m; with the defaults no joint of either arm does, and the waist's 10 ms IMU
    peak stays within 5 % (126 against 125 m/s²): the wrist's compliance bought no
    softness. Over the suite's pushes, walls and tables: docs/reproduction.md."""
    from fall_diagram.metrics import stop_arrivals

    s, r = forward_push_recovering()
    free = forward_push_compliant_wrists()
    wrists = {"R_WRIST_P", "L_WRIST_P"}
    assert wrists <= set(s.controller.adaptive.stiff_motors)

    def arm_arrivals(result):
        robot, logs, q, v = _state(result)
        k_land = int(np.searchsorted(logs["t"], result.metrics["landing_time_s"]))
        arms = {m for b in robot.impact_bodies if b.name.endswith("hand") for m in b.motors}
        return [(robot.motors[j], speed) for k, j, speed
                in stop_arrivals(q, v, robot.lower, robot.upper)
                if k >= k_land and robot.motors[j] in arms]

    for m in (r.metrics, free.metrics):
        assert m["first_contact_body"] in ("r_hand", "l_hand"), m["impact_times_s"]
        assert m["sim_time_s"] > m["landing_time_s"] + 1.5
        assert m["qp_failures"] == 0
    compliant = arm_arrivals(free)
    assert {j for j, speed in compliant if speed > 3.0} >= wrists, compliant
    assert arm_arrivals(r) == []
    # the torque promise over the selected joints (the wrists, stiff, are not in S: their
    # unclipped stiff PD torque is no QP's promise)
    assert r.metrics["max_selected_torque_ratio"] <= 1.05, r.metrics["max_selected_torque_ratio"]
    peak, peak_free = (x.metrics["peak_imu_accel_filtered_norm_mps2"] for x in (r, free))
    assert abs(peak / peak_free - 1.0) < 0.05, (peak, peak_free)
