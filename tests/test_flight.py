"""A feet-first flight (FlightController): the soles land level and under the capture
point of the touchdown, for every method; a drop released upright at rest is unchanged."""

from __future__ import annotations

import functools

import numpy as np
import pytest


@functools.lru_cache(maxsize=None)
def tilted_run(method: str, flight: bool, duration: float):
    """A 0.6 m drop released tilted back by 0.08 rad and rolled by 0.04 rad, moving back
    and sideways: with the posture held, one heel lands first, 8 cm behind where the CoM
    can be caught."""
    from conftest import drop_scenario
    from fall_diagram.simulate import run

    s = drop_scenario(duration)  # the paper's drop posture
    s.initial.drop_height = 0.6
    s.initial.base_rpy = [0.04, -0.08, 0.0]
    s.initial.base_velocity = [-0.2, 0.1, 0.0]
    s.controller.flight.enabled = flight
    return run(s, method, record=False)


def touchdown(r):
    """At the last sample before the first impact: the largest sole tilt (rad), the soles'
    centre minus the capture point after the touchdown (xy, m), and the spread of the
    soles' corner heights (m)."""
    plant, robot = r.fall.plant, r.fall.robot
    k = int(np.searchsorted(r.logs["t"], r.metrics["impact_time_s"])) - 1
    ctx = plant.CreateDefaultContext()
    plant.SetPositionsAndVelocities(ctx, r.logs["state"][k])
    soles = [k for k, b in enumerate(robot.impact_bodies) if b.name.endswith("sole")]
    tilt, corners = 0.0, []
    for s in soles:
        X = robot.frame(robot.impact_bodies[s].body).CalcPoseInWorld(ctx)
        tilt = max(tilt, float(np.arccos(np.clip(X.rotation().matrix()[2, 2], -1, 1))))
        corners += [X @ np.asarray(p.p_BC) for p in robot.contact_points(s)]
    corners = np.array(corners)
    c = plant.CalcCenterOfMassPositionInWorld(ctx, [robot.model_instance])
    v = plant.CalcCenterOfMassTranslationalVelocityInWorld(ctx, [robot.model_instance])
    # where the capture point is just after an impulsive touchdown through the CoM: with
    # the feet dx ahead, the vertical impulse m V takes m V dx / h horizontally, and
    # c + (v - V dx / h) / omega = c + dx gives dx = v / (omega + V / h) (h: CoM over the
    # soles, omega = sqrt(g / h); V: the measured vertical speed at touchdown)
    h = float(c[2] - corners[:, 2].mean())
    target = c[:2] + v[:2] / (np.sqrt(9.81 / h) - v[2] / h)
    return tilt, corners[:, :2].mean(axis=0) - target, float(np.ptp(corners[:, 2]))


@pytest.mark.parametrize("method", ["stiff", "adaptive"])
def test_soles_land_level_under_the_capture_point(method):
    """The target is computed here from the measured state, not from the controller's own
    prediction."""
    r = tilted_run(method, True, 1.0)
    held = tilted_run(method, False, 1.0)
    tilt, miss, spread = touchdown(r)
    tilt0, miss0, spread0 = touchdown(held)
    # the posture held: the soles keep the body's tilt, one heel lands first
    assert tilt0 > 0.07 and spread0 > 0.015
    # placed in flight: level (within 0.02 rad, corners within 5 mm of each other) and
    # centred under the capture point within 2 cm
    assert tilt < 0.02, tilt
    assert spread < 0.005, spread
    assert np.linalg.norm(miss) < 0.02, miss
    assert np.linalg.norm(miss) < np.linalg.norm(miss0)
    assert r.metrics["flight_qp_ticks"] > 20 and r.metrics["flight_qp_failures"] == 0


def test_adaptive_stands_after_the_tilted_drop():
    """4.6 s after the touchdown, the adaptive robot stands (at rest) where the held posture
    sits down or falls over."""
    r = tilted_run("adaptive", True, 5.0)
    m = r.metrics
    assert m["landed_standing"], {k: m[k] for k in ("toppled", "final_torso_tilt_rad",
                                                     "stop_arrivals_legs_torso")}
    held = tilted_run("adaptive", False, 5.0)
    assert not held.metrics["landed_standing"]


def test_upright_drop_at_rest_is_unchanged():
    """Released upright at rest, the soles are at their targets: the flight QP runs and asks
    for nothing, so the paper's drop is the same with and without it."""
    from conftest import drop_scenario
    from fall_diagram.simulate import run

    on = run(drop_scenario(0.7), "stiff", record=False)
    off = run(drop_scenario(0.7, "  controller: {flight: {enabled: false}}\n"), "stiff",
              record=False)
    assert on.metrics["flight_qp_ticks"] > 50
    assert off.metrics["flight_qp_ticks"] == 0
    k = int(np.searchsorted(on.logs["t"], on.metrics["impact_time_s"]))
    np.testing.assert_allclose(on.logs["state"][:k], off.logs["state"][:k], atol=1e-6)
    assert on.metrics["peak_imu_accel_z_filtered_mps2"] == pytest.approx(
        off.metrics["peak_imu_accel_z_filtered_mps2"], rel=1e-4)


def test_chains_that_do_not_touch_keep_the_flight_posture():
    """At the touchdown the flight ends; the motors whose chain has not touched keep the
    reference the flight gave them (no jump back to the initial posture, which a stiff PD
    would chase at its torque limit through the whole landing)."""
    r = tilted_run("stiff", True, 1.0)
    robot, logs = r.fall.robot, r.logs
    t, q_ref = logs["t"], logs["q_ref"]
    impacts = logs["impact_times"][-1]
    first = float(impacts[impacts >= 0].min())
    touched = [k for k in range(len(impacts)) if 0 <= impacts[k] < first + 0.005]
    free = sorted(set(range(robot.nu)) - set(robot.chain_motors_of_bodies(touched)))
    assert free, "every chain touched within 5 ms: nothing to check"
    k = int(np.searchsorted(t, first))
    before, after = q_ref[k - 1, free], q_ref[k + 5:k + 30, free]
    moved = np.abs(before - q_ref[0, free]).max()
    assert moved > 0.02, f"the flight moved the free chains by only {moved:.3f} rad"
    jump = np.abs(after - before).max()
    assert jump < 0.2 * moved, (
        f"free chains' references jump by {jump:.3f} rad at the touchdown "
        f"(the flight had moved them by {moved:.3f} rad)")
