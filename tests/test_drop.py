"""Integration tests of the 1 m drop: scenario -> diagram -> simulate -> assert on the logs."""

import numpy as np
import pytest

from conftest import drop_run, drop_scenario

G = 9.81


def test_free_fall_touchdown_time_and_speed():
    run = drop_run("stiff")
    m = run.metrics
    dt = run.fall.scenario.plant.time_step
    t_expected = np.sqrt(2 * 1.0 / G)  # 0.4515 s
    assert m["first_impact_body"] in ("r_sole", "l_sole")
    assert abs(m["impact_time_s"] - t_expected) <= dt + 1e-9, m["impact_time_s"]
    assert abs(m["impact_speed_mps"] - G * t_expected) <= 0.05, m["impact_speed_mps"]
    # both feet land together (symmetric drop)
    times = m["impact_times_s"]
    assert abs(times["r_sole"] - times["l_sole"]) <= dt + 1e-9


def test_free_fall_is_ballistic_and_holds_posture():
    """Before touchdown the base falls as z0 - g t^2 / 2 and the stiff PD holds the joints."""
    run = drop_run("stiff")
    t, x = run.logs["t"], run.logs["state"]
    before = t < 0.44
    z = x[before, 6]
    dt = run.fall.scenario.plant.time_step
    # the discrete plant's (semi-implicit Euler) free fall: z0 - g t (t + dt) / 2
    np.testing.assert_allclose(z, z[0] - 0.5 * G * t[before] * (t[before] + dt), atol=1e-6)
    q = x[before][:, run.fall.robot.q_index]
    assert np.max(np.abs(q - q[0])) < 1e-3
    # no energy from nowhere: the kinetic energy matches the lost potential energy
    plant = run.fall.plant
    ctx = plant.CreateDefaultContext()
    k = int(np.searchsorted(t, 0.44))
    plant.SetPositionsAndVelocities(ctx, x[k])
    ke = plant.CalcKineticEnergy(ctx)
    drop = x[0, 6] - x[k, 6]
    assert ke == pytest.approx(run.fall.robot.mass * G * drop, rel=0.01)


def _knee_max(run):
    robot = run.fall.robot
    return max(run.logs["state"][:, robot.q_index[robot.motor(j)]].max()
               for j in ("R_KNEE_P", "L_KNEE_P"))


def _knee_upper(run):
    robot = run.fall.robot
    return robot.upper[robot.motor("R_KNEE_P")]


@pytest.mark.parametrize("method", ["zero", "oneshot"])
def test_compliant_baselines_reach_knee_limit(method):
    from fall_diagram.metrics import LIMIT_TOLERANCE_RAD

    run = drop_run(method)
    assert _knee_upper(run) - _knee_max(run) < LIMIT_TOLERANCE_RAD
    assert run.metrics["joint_limit_margin_rad"]["R_KNEE_P"] < LIMIT_TOLERANCE_RAD


@pytest.mark.parametrize("compliant", ["zero", "oneshot"])
def test_stiff_stays_off_knee_limit_and_has_the_higher_acceleration(compliant):
    stiff, soft = drop_run("stiff"), drop_run(compliant)
    assert _knee_upper(stiff) - _knee_max(stiff) > 1.0
    assert (stiff.metrics["peak_imu_accel_z_filtered_mps2"]
            > soft.metrics["peak_imu_accel_z_filtered_mps2"])


def test_gains_switch_at_impact_only_on_the_selected_motors():
    run = drop_run("oneshot")
    robot = run.fall.robot
    t, kp = run.logs["t"], run.logs["kp"]
    t_imp = run.metrics["impact_time_s"]
    dt = run.fall.scenario.plant.time_step
    before = kp[t < t_imp]
    after = kp[t > t_imp + 3 * dt]
    legs = robot.chains["right_leg"] + robot.chains["left_leg"]
    others = [i for i in range(robot.nu) if i not in legs]
    assert np.all(before == before[0])
    assert np.all(after[:, legs] < before[0, legs])
    np.testing.assert_array_equal(after[:, others], np.broadcast_to(before[0, others],
                                                                     after[:, others].shape))
    # the frozen reference is the posture just before the impact
    q_ref = run.logs["q_ref"][t > t_imp + 3 * dt][0]
    k = int(np.searchsorted(t, t_imp)) - 1
    np.testing.assert_allclose(q_ref[legs], run.logs["state"][k, robot.q_index[legs]], atol=1e-9)


def test_zero_gains_are_zero_after_impact():
    run = drop_run("zero")
    t = run.logs["t"]
    after = t > run.metrics["impact_time_s"] + 0.003
    assert not np.any(run.logs["kp"][after]) and not np.any(run.logs["kd"][after])
    assert not np.any(run.logs["actuation"][after])


def test_metrics_have_the_documented_keys():
    m = drop_run("stiff").metrics
    for key in ("scenario", "method", "impact_time_s", "impact_speed_mps", "first_impact_body",
                "peak_imu_accel_z_mps2", "peak_imu_accel_norm_mps2",
                "peak_imu_accel_z_filtered_mps2", "peak_imu_jerk_mps3",
                "min_joint_limit_margin_rad", "joint_limit_margin_rad", "time_at_joint_limit_s",
                "max_torque_ratio", "torque_saturated_fraction", "peak_contact_force_N",
                "sim_time_s", "wall_time_s", "realtime_factor"):
        assert key in m, key
    assert m["sim_time_s"] == pytest.approx(1.2)
    assert set(m["peak_contact_force_N"]) >= {"r_sole", "l_sole", "r_knee", "r_hand"}


def test_standing_imu_reads_gravity():
    """Released at the floor, the robot stands: the waist IMU's proper acceleration is +g."""
    from fall_diagram.simulate import run

    s = drop_scenario(1.0)
    s.initial.drop_height = 0.0
    r = run(s, "stiff", record=False)
    a = r.logs["imu"][r.logs["t"] > 0.7]
    # at rest: |a| = g, nearly along the waist's z (the robot may lean a little)
    assert np.linalg.norm(a.mean(axis=0)) == pytest.approx(G, abs=0.05)
    assert a.mean(axis=0)[2] == pytest.approx(G, abs=0.05)
    assert np.std(a, axis=0).max() < 0.3  # a slow sway on the pads, no drift
    f = r.logs["contact_forces"][-1]
    assert f[0] + f[1] == pytest.approx(r.fall.robot.mass * G, rel=0.02)
