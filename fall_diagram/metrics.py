"""Per-run metrics from the logs (written to metrics.json; other tools read these keys)."""

from __future__ import annotations

import numpy as np

from fall_diagram.drives import HARMONIC_DRIVE_CSF, drive_size
from fall_diagram.landing import HANDS
from fall_diagram.layouts import (
    FALL_STATE,
    FLIGHT_STATUS,
    LANDING_STATUS,
    PREIMPACT_STATUS,
    QP_STATUS,
    REST_STATE,
    STANCE_STATUS,
    landing_layout,
)
from fall_diagram.support import convex_hull_2d, signed_distance_outside
from fall_diagram.systems.adaptive_controller import first_failure_time, qp_status_metrics
from fall_diagram.tasks import reachable_orientation_target

# A joint is "at its limit" when closer than this to a position limit (rad): the mechanical
# stop of the simulation is a stiff constraint that the joint may slightly overrun.
LIMIT_TOLERANCE_RAD = 0.02
# Window of the moving average of the IMU acceleration (s): per-sample peaks depend on the
# step and the contact model, the 10 ms average far less (see docs/reproduction.md).
FILTER_WINDOW_S = 0.010
# Start of the "after the impact transient" window, after the first impact (s).
POST_IMPACT_SKIP_S = 0.010
# the peak joint acceleration at impact is taken over the first impact's first 50 ms
IMPACT_ACCEL_WINDOW_S = 0.050
# A joint that enters the LIMIT_TOLERANCE_RAD band of a limit faster than this (rad/s)
# arrives at its mechanical stop; slower, it rests against it.
STOP_ARRIVAL_SPEED_RADPS = 0.2
# Torso tilt from vertical (rad) above which a feet-first landing has toppled.
TOPPLE_TILT_RAD = 1.0
# Motor joints whose stop arrivals count as the legs' and torso's.
LEG_TORSO_GROUPS = ("HIP", "KNEE", "ANKLE", "CHEST")
# Metrics that measure the machine, not the fall: the only keys that may differ between
# two runs of the same resolved scenario.
TIMING_KEYS = ("wall_time_s", "realtime_factor")
TIMING_SUFFIXES = ("_ms_median", "_ms_p99")


def is_timing_key(key: str) -> bool:
    return key in TIMING_KEYS or key.endswith(TIMING_SUFFIXES)


def moving_average(x: np.ndarray, window: int) -> np.ndarray:
    """Centered moving average along axis 0 (same length; the edges average what exists)."""
    x = np.asarray(x, dtype=float)
    if window <= 1:
        return x.copy()
    kernel = np.ones(window)
    num = np.apply_along_axis(lambda c: np.convolve(c, kernel, mode="same"), 0, x)
    den = np.convolve(np.ones(len(x)), kernel, mode="same")
    return num / (den[:, None] if x.ndim > 1 else den)


def _peak_abs(x: np.ndarray) -> float:
    return float(np.max(np.abs(x))) if len(x) else 0.0


def compute_metrics(fall, logs: dict[str, np.ndarray], wall_time_s: float,
                    sim_time_s: float | None = None) -> dict:
    """Metrics of a finished run. `fall` is the FallDiagram, `logs` the arrays of log.npz."""
    robot = fall.robot
    plant = robot.plant  # the robot's model (series-elastic drives: the control plant)
    scenario = fall.scenario
    t = logs["t"]
    dt = float(np.median(np.diff(t))) if len(t) > 1 else scenario.plant.time_step
    x = logs["state"]
    q = x[:, robot.q_index]
    names = [b.name for b in robot.impact_bodies]

    m: dict = {"scenario": scenario.name, "method": fall.method}
    impact_times = logs["impact_times"][-1]
    touched = {n: float(ti) for n, ti in zip(names, impact_times) if ti >= 0}
    m["impact_times_s"] = touched
    if touched:
        first = min(touched, key=touched.get)
        t_imp = touched[first]
        m["first_impact_body"] = first
        m["impact_time_s"] = t_imp
        # speed of the first impacting body at the last logged sample before its impact
        k = int(np.searchsorted(t, t_imp) - 1)
        k = max(k, 0)
        ctx = plant.CreateDefaultContext()
        plant.SetPositionsAndVelocities(ctx, robot.model_instance, x[k])
        spec = robot.impact_bodies[names.index(first)]
        V = robot.body(spec.body).EvalSpatialVelocityInWorld(ctx)
        m["impact_speed_mps"] = float(np.linalg.norm(V.translational()))
        m["capture_point_outside_feet_m"] = capture_point_outside_feet(fall, ctx)
    else:
        m["first_impact_body"] = None
        m["impact_time_s"] = None
        m["impact_speed_mps"] = None
        m["capture_point_outside_feet_m"] = None

    a = logs["imu"]
    window = max(1, int(round(FILTER_WINDOW_S / dt)))
    a_f = moving_average(a, window)
    m["peak_imu_accel_z_mps2"] = _peak_abs(a[:, 2])
    m["peak_imu_accel_norm_mps2"] = float(np.max(np.linalg.norm(a, axis=1)))
    m["peak_imu_accel_z_filtered_mps2"] = _peak_abs(a_f[:, 2])
    # the magnitude of the 10 ms-averaged proper acceleration: the waist's shock whatever
    # its direction (a fall onto the hands loads the waist mostly along its x axis, where
    # the z peak above does not see it; docs/campaigns.md)
    a_norm = np.linalg.norm(a_f, axis=1)
    m["peak_imu_accel_filtered_norm_mps2"] = float(a_norm.max()) if len(a_norm) else None
    m["rms_imu_accel_z_mps2"] = float(np.sqrt(np.mean(a[:, 2] ** 2)))
    # jerk of the 10 ms average: a per-sample derivative would mostly measure the step
    jerk = np.gradient(a_f, dt, axis=0) if len(t) > 2 else np.zeros_like(a_f)
    m["peak_imu_jerk_mps3"] = float(np.max(np.linalg.norm(jerk, axis=1)))
    # The same peaks from 10 ms after the first impact on: the first plant steps of an
    # impact are the same for every method (no gain acts before the impact-triggered
    # tick), and in a drop the foot's stop on its pad dominates the peaks above.
    m["peak_imu_accel_z_filtered_after_10ms_mps2"] = None
    m["peak_imu_accel_filtered_norm_after_10ms_mps2"] = None
    m["peak_imu_jerk_after_10ms_mps3"] = None
    if m["impact_time_s"] is not None:
        late = t > m["impact_time_s"] + POST_IMPACT_SKIP_S
        if np.any(late):
            m["peak_imu_accel_z_filtered_after_10ms_mps2"] = _peak_abs(a_f[late, 2])
            m["peak_imu_accel_filtered_norm_after_10ms_mps2"] = float(a_norm[late].max())
            m["peak_imu_jerk_after_10ms_mps3"] = float(np.max(np.linalg.norm(jerk[late],
                                                                             axis=1)))

    margin = np.minimum(q - robot.lower, robot.upper - q)
    per_joint = margin.min(axis=0)
    m["min_joint_limit_margin_rad"] = float(per_joint.min())
    m["min_joint_limit_margin_joint"] = robot.motors[int(np.argmin(per_joint))]
    m["joint_limit_margin_rad"] = {n: float(v) for n, v in zip(robot.motors, per_joint)}
    at_limit = margin < LIMIT_TOLERANCE_RAD
    m["time_at_joint_limit_s"] = float(np.any(at_limit, axis=1).sum() * dt)
    m["time_at_joint_limit_per_joint_s"] = {
        n: float(s * dt) for n, s in zip(robot.motors, at_limit.sum(axis=0)) if s > 0
    }

    tau_cmd = logs["tau_unclipped"]
    ratio = np.abs(tau_cmd) / robot.effort_limit
    m["max_torque_ratio"] = float(ratio.max())
    m["max_torque_ratio_joint"] = robot.motors[int(np.argmax(ratio.max(axis=0)))]
    m["torque_saturated_fraction"] = float(np.mean(np.any(ratio > 1.0, axis=1)))
    applied = logs["actuation"][:, robot.actuator_index]
    m["max_applied_torque_ratio"] = float((np.abs(applied) / robot.effort_limit).max())

    m.update(drive_metrics(fall, logs, dt, m["impact_time_s"]))

    f = logs["contact_forces"]
    m["peak_contact_force_N"] = {
        n: float(v) for n, v in zip(robot.contact_force_names, f.max(axis=0))
    }
    robot_bodies = robot.contact_force_names
    k_max = int(np.argmax(f.max(axis=0))) if len(f) else 0
    m["peak_contact_force_max_N"] = float(f.max()) if len(f) else 0.0
    m["peak_contact_force_body"] = robot_bodies[k_max] if len(f) and f.max() > 0 else None
    m["contact_impulse_Ns"] = {
        n: float(v) for n, v in zip(robot.contact_force_names, f.sum(axis=0) * dt)
    }

    if "fall_state" in logs and len(logs["fall_state"]):
        fs = logs["fall_state"][-1]
        detected = FALL_STATE.get(fs, "detected") > 0.5
        m["fall_detected"] = bool(detected)
        m["detection_time_s"] = float(FALL_STATE.get(fs, "t_d")) if detected else None
        m["fall_direction"] = ([float(v) for v in FALL_STATE.get(fs, "d_f")] if detected
                               else None)
    if "landing" in logs:
        m.update(_landing_metrics(fall, logs, touched))
    # searches of landing points that raised (the plan held; a search period is needed)
    m.update(landing_search_failures=0, landing_search_first_failure_s=None)
    if "landing_status" in logs and len(logs["landing_status"]):
        last = logs["landing_status"][-1]
        m["landing_search_failures"] = int(LANDING_STATUS.get(last, "failures"))
        if m["landing_search_failures"]:
            m["landing_search_first_failure_s"] = float(
                LANDING_STATUS.get(last, "first_failure_s"))
    if "preimpact_status" in logs and len(logs["preimpact_status"]):
        status = logs["preimpact_status"]
        pre = status[-1]
        m["preimpact_qp_ticks"] = int(PREIMPACT_STATUS.get(pre, "ticks"))
        m["preimpact_qp_failures"] = int(PREIMPACT_STATUS.get(pre, "failures"))
        m["preimpact_qp_first_failure_s"] = first_failure_time(
            logs.get("t_preimpact_status"), PREIMPACT_STATUS.get(status, "failures"))
        m["preimpact_qp_limits_relaxed"] = int(PREIMPACT_STATUS.get(pre, "limits_relaxed"))
        ticks = PREIMPACT_STATUS.get(status, "ticks")
        rows = np.flatnonzero(np.diff(np.concatenate([[0.0], ticks])) > 0)
        ms = PREIMPACT_STATUS.get(status[rows], "tick_ms")
        m["preimpact_qp_tick_ms_median"] = float(np.median(ms)) if len(ms) else None
        m["preimpact_qp_tick_ms_p99"] = float(np.percentile(ms, 99)) if len(ms) else None
    m["impact_spread_s"] = (float(max(touched.values()) - min(touched.values()))
                            if touched else None)
    m.update(_outcome_metrics(fall, logs, m, touched))
    if "preimpact_status" in logs and len(logs["preimpact_status"]):
        m.update(_preimpact_until_landing(logs, m))
    m["landed_standing"] = landed_standing(m)
    # The stance's keys are in every run's metrics (a campaign's table has one set of
    # columns): no stance controller, or none that started, is None / 0.
    m.update(flight_qp_ticks=0, flight_qp_failures=0, flight_qp_first_failure_s=None)
    if "flight_status" in logs and len(logs["flight_status"]):
        fl = logs["flight_status"][-1]
        m["flight_qp_ticks"] = int(FLIGHT_STATUS.get(fl, "ticks"))
        m["flight_qp_failures"] = int(FLIGHT_STATUS.get(fl, "failures"))
        m["flight_qp_first_failure_s"] = first_failure_time(
            logs.get("t_flight_status"), FLIGHT_STATUS.get(logs["flight_status"], "failures"))
    m.update(stance_started_s=None, stance_ended_by_impact=None, stance_qp_ticks=0,
             stance_qp_failures=0, stance_airborne_ticks=0, stance_qp_first_failure_s=None)
    if "stance_status" in logs and len(logs["stance_status"]):
        st = logs["stance_status"][-1]
        started = STANCE_STATUS.get(st, "started_at")
        if started >= 0:
            m["stance_started_s"] = float(started)
            m["stance_ended_by_impact"] = bool(STANCE_STATUS.get(st, "ended") > 0.5)
        m["stance_qp_ticks"] = int(STANCE_STATUS.get(st, "ticks"))
        m["stance_qp_failures"] = int(STANCE_STATUS.get(st, "failures"))
        m["stance_qp_first_failure_s"] = first_failure_time(
            logs.get("t_stance_status"), STANCE_STATUS.get(logs["stance_status"], "failures"))
        m["stance_airborne_ticks"] = int(STANCE_STATUS.get(st, "airborne_ticks"))
    # the adaptive recovery after the absorption: its first start and how many motors
    m.update(recovery_started_s=None, recovered_motors=0)
    if "recovery_times" in logs and len(logs["recovery_times"]):
        rt = logs["recovery_times"][-1]
        if np.any(rt >= 0):
            m["recovery_started_s"] = float(rt[rt >= 0].min())
            m["recovered_motors"] = int(np.count_nonzero(rt >= 0))
    if "qp_status" in logs:
        m.update(qp_status_metrics(logs))
        m.update(gain_metrics(fall, logs, m))  # cut at the stance's start

    sim_time = float(sim_time_s) if sim_time_s is not None else float(t[-1] - t[0])
    m["sim_time_s"] = sim_time
    m["wall_time_s"] = float(wall_time_s)
    m["realtime_factor"] = float(sim_time / wall_time_s) if wall_time_s > 0 else None
    m["plant_time_step_s"] = scenario.plant.time_step
    m["contact_model"] = (
        f"{scenario.plant.contact_model}/{scenario.plant.discrete_contact_approximation}"
    )
    m["control_period_s"] = scenario.controller.control_period
    return m


def gear_torques(actuation: np.ndarray, v: np.ndarray, dt: float,
                 reflected_inertia: np.ndarray) -> np.ndarray:
    """Torque through each gear (rigid drive model): the motor torque minus the torque
    that accelerates the rotor, tau_m - I_r qdd. Rows are samples n = 0..N-2: actuation
    u_n and the plant step's acceleration (v_{n+1} - v_n) / dt, which u_n produced."""
    qdd = np.diff(v, axis=0) / dt
    return actuation[:-1] - reflected_inertia * qdd


def spring_torques(fall, logs: dict) -> np.ndarray:
    """Series-elastic drives: the gear's torque k (theta_m - q) + b (thetadot_m - qdot) per
    sample and HRP-4 motor (the torque the gear applies to its rotor's link)."""
    robot, d = fall.robot, fall.drives
    nq = robot.plant.num_positions()
    a = robot.actuator_index  # motor i -> actuator (and drive) number
    x, r = logs["state"], logs["rotor_state"]
    th, thd = r[:, d.rotor_q[a]], r[:, len(d.rotor_q) + d.rotor_v[a]]
    q, qd = x[:, robot.q_index], x[:, nq + robot.v_index]
    return d.stiffness[a] * (th - q) + d.damping[a] * (thd - qd)


def gear_torque_log(fall, logs: dict, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """(times, gear torque per sample and HRP-4 motor) of a run: the spring's with
    series-elastic drives, tau_m - I_r qdd with rigid ones."""
    if fall.drives is not None and "rotor_state" in logs:
        return logs["t"], spring_torques(fall, logs)
    robot = fall.robot
    v = logs["state"][:, robot.plant.num_positions() + robot.v_index]
    u = logs["actuation"][:, robot.actuator_index]
    return logs["t"][:-1], gear_torques(u, v, dt, robot.reflected_inertia)


def drive_metrics(fall, logs: dict, dt: float, t_impact: float | None) -> dict:
    """Damage figures of the drives: peak gear (transmission) torque per joint against
    the motor's torque limit, and the peak joint acceleration in the 50 ms after the first
    impact (docs/campaigns.md, "Damage metrics")."""
    robot = fall.robot
    x = logs["state"]
    v = x[:, robot.plant.num_positions() + robot.v_index]
    m: dict = {}
    if len(x) < 2:
        return dict(peak_gear_torque_Nm={}, peak_gear_torque_ratio=None,
                    peak_gear_torque_joint=None, peak_gear_torque_momentary_ratio=None,
                    peak_gear_torque_momentary_joint=None, peak_joint_accel_radps2=None,
                    peak_joint_accel_joint=None)
    peak = np.abs(gear_torque_log(fall, logs, dt)[1]).max(axis=0)
    ratio = peak / robot.effort_limit
    m["peak_gear_torque_Nm"] = {n: float(p) for n, p in zip(robot.motors, peak)}
    m["peak_gear_torque_ratio"] = float(ratio.max())
    m["peak_gear_torque_joint"] = robot.motors[int(np.argmax(ratio))]
    # against the rated momentary peak torque of the gear sized for the joint (the smallest
    # Harmonic Drive CSF size that covers its torque limit, fall_diagram.drives)
    rated = np.array([HARMONIC_DRIVE_CSF[drive_size(e)][0] for e in robot.effort_limit])
    over = peak / rated
    m["peak_gear_torque_momentary_ratio"] = float(over.max())
    m["peak_gear_torque_momentary_joint"] = robot.motors[int(np.argmax(over))]
    qdd = np.abs(np.diff(v, axis=0) / dt)
    t = logs["t"][:-1]
    if t_impact is None:
        m["peak_joint_accel_radps2"] = m["peak_joint_accel_joint"] = None
    else:
        w = (t >= t_impact - dt) & (t <= t_impact + IMPACT_ACCEL_WINDOW_S)
        per_joint = qdd[w].max(axis=0) if np.any(w) else np.zeros(robot.nu)
        m["peak_joint_accel_radps2"] = float(per_joint.max())
        m["peak_joint_accel_joint"] = robot.motors[int(np.argmax(per_joint))]
    return m


def stop_arrivals(q: np.ndarray, v: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                  tolerance: float = LIMIT_TOLERANCE_RAD,
                  min_speed: float = STOP_ARRIVAL_SPEED_RADPS) -> list[tuple[int, int, float]]:
    """Arrivals at a position limit: (sample, joint, speed) for every sample at which a
    joint enters the `tolerance` band of one of its limits while moving towards it faster
    than `min_speed` (its speed at the sample before). A joint resting at a limit, or
    starting there, makes no arrival. q, v: (samples, joints)."""
    out = []
    if len(q) < 2:
        return out
    for margin, towards in ((q - lower, -v), (upper - q, v)):
        at = margin < tolerance
        k, j = np.nonzero(at[1:] & ~at[:-1])
        speed = towards[k, j]  # sample k is the last one outside the band
        keep = speed > min_speed
        out += [(int(a) + 1, int(b), float(c)) for a, b, c in zip(k[keep], j[keep], speed[keep])]
    return sorted(out)


# A gain change smaller than this fraction of its bound is no change (for reversals).
GAIN_CHANGE_TOLERANCE = 0.01


def reversal_indices(values: np.ndarray, tolerance: float) -> np.ndarray:
    """Indices (into `values`) where the sequence turns, ignoring steps not larger than
    `tolerance`: at index i the step from sample i goes the other way."""
    steps = np.diff(values)
    big = np.flatnonzero(np.abs(steps) > tolerance)
    if len(big) < 2:
        return np.zeros(0, dtype=int)
    return big[np.flatnonzero(np.diff(np.sign(steps[big])) != 0) + 1]


def _reversals(values: np.ndarray, tolerance: float) -> int:
    """Direction changes of a sequence, ignoring changes smaller than `tolerance`."""
    return len(reversal_indices(values, tolerance))


def selected_gain_windows(fall, logs: dict, m: dict):
    """The selected joints' QP ticks after each joint's impact and before rest (and before
    a stance took over, and before the joint's recovery): yields (j, rows, bodies, end_j)
    per motor j with at least two such ticks, `rows` the log samples of its ticks,
    `bodies` the indices of the impact bodies whose chain it is on, `end_j` the window's
    end (s). Motors kept stiff (`controller.adaptive.stiff_motors`) are not in the QP's S
    and are skipped."""
    t = logs["t"]
    ticks = QP_STATUS.get(logs["qp_status"], "ticks")
    rows = np.flatnonzero(np.diff(np.concatenate([[0.0], ticks])) > 0)
    impact_times = logs["impact_times"][-1]
    t_imp = logs.get("t_impact_times", t)
    if not len(rows) or not np.any(impact_times >= 0):
        return
    robot = fall.robot
    end = t[-1]
    if m.get("at_rest_at_end") and m.get("time_to_rest_s") is not None:
        end = (m.get("impact_time_s") or 0.0) + m["time_to_rest_s"]
    if m.get("stance_started_s") is not None:
        end = min(end, m["stance_started_s"])
    recovery = logs.get("recovery_times")
    recovered = (recovery[-1] if recovery is not None and len(recovery)
                 else np.full(robot.nu, -1.0))
    kept_stiff = set(fall.scenario.controller.adaptive.stiff_motors)
    for j in range(robot.nu):
        bodies = [k for k, b in enumerate(robot.impact_bodies)
                  if robot.motors[j] in b.motors and impact_times[k] >= 0]
        if not bodies or robot.motors[j] in kept_stiff:
            continue
        # the QP's gains end where the joint's recovery starts (the blend is not the QP's)
        end_j = min(end, recovered[j]) if recovered[j] >= 0 else end
        # from the first tick after the monitor reported the impact (the sample where the
        # logged impact time first appears): the tick at that sample still ran on the
        # earlier impact times (simultaneous discrete updates), with the stiff gains
        start = min(t_imp[int(np.argmax(logs["impact_times"][:, k] >= 0))] for k in bodies)
        mine = rows[(t[rows] > start + 1e-9) & (t[rows] < end_j)]
        if len(mine) >= 2:
            yield j, mine, bodies, end_j


def gain_metrics(fall, logs: dict, m: dict) -> dict:
    """What the adaptive gains do on the selected joints, at the QP's ticks after each
    joint's impact and before rest (and before a stance took over): direction reversals of
    K and of B per joint per second (median over the joints), the fraction of joint-ticks
    with K or B at a bound, and the fraction of loaded joint-ticks (the joint's impact
    body touching) with K = B = 0 (a servo-off joint). A gain change below
    GAIN_CHANGE_TOLERANCE of its bound does not count as a reversal."""
    out = {"gain_K_reversals_per_s_median": None, "gain_B_reversals_per_s_median": None,
           "gain_at_bound_fraction": None, "gain_zero_fraction": None,
           "max_selected_torque_ratio": None}
    gains = fall.gains
    robot = fall.robot
    t = logs["t"]
    kp, kd = logs["kp"], logs["kd"]
    forces = logs["contact_forces"]
    threshold = fall.scenario.controller.impact_force_threshold
    k_rev, b_rev, at_bound, zero, loaded_ticks, ticks_total = [], [], 0, 0, 0, 0
    worst = 0.0
    tau = np.abs(logs["tau_unclipped"]) / robot.effort_limit
    for j, mine, bodies, end_j in selected_gain_windows(fall, logs, m):
        K, B = kp[mine, j], kd[mine, j]
        duration = t[mine[-1]] - t[mine[0]]
        if duration > 0:
            k_rev.append(_reversals(K, GAIN_CHANGE_TOLERANCE * gains.k_max[j]) / duration)
            b_rev.append(_reversals(B, GAIN_CHANGE_TOLERANCE * gains.b_max[j]) / duration)
        tol_k, tol_b = 1e-6 * gains.k_max[j], 1e-6 * gains.b_max[j]
        at_bound += int(np.count_nonzero((K < tol_k) | (K > gains.k_max[j] - tol_k)
                                         | (B < tol_b) | (B > gains.b_max[j] - tol_b)))
        ticks_total += len(mine)
        loaded = np.any(forces[mine][:, bodies] > threshold, axis=1)
        loaded_ticks += int(np.count_nonzero(loaded))
        zero += int(np.count_nonzero(loaded & (K < tol_k) & (B < tol_b)))
        # from the joint's first QP tick after its impact (the plant step between the
        # impact and that tick is the impact's detection latency: stiff gains still)
        steps = (t >= t[mine[0]]) & (t < end_j)
        if np.any(steps):
            worst = max(worst, float(tau[steps, j].max()))
    if ticks_total:
        out["gain_K_reversals_per_s_median"] = float(np.median(k_rev)) if k_rev else None
        out["gain_B_reversals_per_s_median"] = float(np.median(b_rev)) if b_rev else None
        out["gain_at_bound_fraction"] = at_bound / ticks_total
        out["gain_zero_fraction"] = zero / loaded_ticks if loaded_ticks else None
        # the torque promise at every plant step from the first QP tick, not only at ticks
        out["max_selected_torque_ratio"] = worst
    return out


def _speed_at(fall, x: np.ndarray, body) -> float:
    ctx = fall.robot.plant.CreateDefaultContext()
    fall.robot.plant.SetPositionsAndVelocities(ctx, fall.robot.model_instance, x)
    return float(np.linalg.norm(body.EvalSpatialVelocityInWorld(ctx).translational()))


def capture_point_outside_feet(fall, ctx) -> float:
    """How far (m) the capture point xi = c + c_dot / omega (omega = sqrt(g / h), h: the CoM's
    height over the floor) lies outside the feet's polygon (the convex hull of both soles'
    corners, projected on the floor) at the state in ctx; negative inside. At touchdown it
    says whether the landing can be held without a step: outside, no ZMP under the feet
    stops the linear inverted pendulum (only a hip motion's angular momentum or a step can)."""
    plant, robot = fall.robot.plant, fall.robot
    c = plant.CalcCenterOfMassPositionInWorld(ctx)
    c_dot = plant.CalcCenterOfMassTranslationalVelocityInWorld(ctx)
    g = float(np.linalg.norm(plant.gravity_field().gravity_vector()))
    h = max(float(c[2]) - fall.scenario.environment.floor_height, 1e-3)
    xi = c[:2] + c_dot[:2] / np.sqrt(g / h)
    corners = []
    for k, spec in enumerate(robot.impact_bodies):
        if spec.name.endswith("sole"):
            X_WB = robot.body(spec.body).EvalPoseInWorld(ctx)
            corners += [(X_WB @ np.asarray(p.p_BC))[:2] for p in robot.contact_points(k)]
    return float(signed_distance_outside(convex_hull_2d(np.array(corners)), xi))


def landed_standing(m: dict) -> bool | None:
    """A feet-first landing that ends standing: not toppled, no leg or torso joint at its
    stop, at rest at the end, and no head, torso or pelvis contact (a robot sitting on its
    pelvis has not toppled by the torso's tilt, but it is not standing). None when the
    first impact was not a sole's."""
    if m.get("toppled") is None:
        return None
    return bool(not m["toppled"] and m["stop_arrivals_legs_torso"] == 0
                and m["at_rest_at_end"] and not m["guard_contact_times_s"])


def _outcome_metrics(fall, logs: dict, m: dict, touched: dict) -> dict:
    """How the fall ended: toppled, at rest, stop arrivals, head and torso contacts."""
    robot, scenario = fall.robot, fall.scenario
    t, x = logs["t"], logs["state"]
    out: dict = {}
    ctx = fall.robot.plant.CreateDefaultContext()
    fall.robot.plant.SetPositionsAndVelocities(ctx, robot.model_instance, x[-1])
    R_WT = robot.body("torso").EvalPoseInWorld(ctx).rotation().matrix()
    tilt = float(np.arccos(np.clip(R_WT[2, 2], -1.0, 1.0)))
    out["final_torso_tilt_rad"] = tilt
    out["final_base_height_m"] = float(robot.root.EvalPoseInWorld(ctx).translation()[2]
                                       - scenario.environment.floor_height)
    # toppled applies to feet-first landings: the first impact is a sole (or there is no
    # impact at all: a robot that stood its push) and no fall was detected before it
    first = m.get("first_impact_body")
    t_first = m.get("impact_time_s")
    detected = m.get("detection_time_s")
    feet_first = (first is None or first.endswith("sole")) and (
        detected is None or (t_first is not None and detected >= t_first))
    out["feet_first"] = bool(feet_first)
    out["toppled"] = bool(tilt > TOPPLE_TILT_RAD) if feet_first else None

    rest = logs["rest_state"][-1] if len(logs.get("rest_state", ())) else None
    settle = scenario.stop_at_rest.settle_time
    t_end = float(t[-1]) if len(t) else 0.0
    rest_since = REST_STATE.get(rest, "rest_since") if rest is not None else -1.0
    rested = rest_since >= 0 and (t_end - rest_since >= settle - 1e-6
                                  or REST_STATE.get(rest, "settled_at") >= 0)
    out["at_rest_at_end"] = bool(rested)
    out["time_to_rest_s"] = float(rest_since - (t_first or 0.0)) if rested else None

    q = x[:, robot.q_index]
    v = x[:, robot.plant.num_positions() + robot.v_index]
    arrivals = stop_arrivals(q, v, robot.lower, robot.upper)
    out["stop_arrivals"] = len(arrivals)
    per_joint: dict[str, int] = {}
    for _, j, _ in arrivals:
        per_joint[robot.motors[j]] = per_joint.get(robot.motors[j], 0) + 1
    out["stop_arrivals_per_joint"] = per_joint
    out["stop_arrivals_legs_torso"] = int(sum(
        n for joint, n in per_joint.items() if any(g in joint for g in LEG_TORSO_GROUPS)))
    fastest = max(arrivals, key=lambda a: a[2]) if arrivals else None
    out["max_stop_arrival_speed_radps"] = fastest[2] if fastest else None
    out["max_stop_arrival_joint"] = robot.motors[fastest[1]] if fastest else None

    # head, torso and pelvis: first contact and the body's speed at the sample before
    f = logs["contact_forces"]
    threshold = scenario.controller.impact_force_threshold
    names = robot.contact_force_names
    contact_times = {}
    speeds = {}
    for name, body in robot.guard_bodies:
        hit = np.flatnonzero(f[:, names.index(name)] > threshold)
        if len(hit):
            k = int(hit[0])
            contact_times[name] = float(t[k])
            speeds[name] = _speed_at(fall, x[max(k - 1, 0)], body)
    hit = np.flatnonzero(f[:, names.index("other")] > threshold)
    if len(hit):
        contact_times["other"] = float(t[int(hit[0])])
    out["guard_contact_times_s"] = contact_times
    out["head_contact"] = "head" in contact_times
    out["head_impact_speed_mps"] = speeds.get("head")
    trunk = [n for n in ("torso", "pelvis") if n in contact_times]
    out["torso_contact"] = bool(trunk)
    first_trunk = min(trunk, key=contact_times.get) if trunk else None
    out["torso_impact_speed_mps"] = speeds.get(first_trunk) if first_trunk else None
    everything = {**touched, **contact_times}
    first_contact = min(everything, key=everything.get) if everything else None
    out["first_contact_body"] = first_contact
    out["first_contact_time_s"] = everything[first_contact] if first_contact else None
    return out


def _preimpact_until_landing(logs: dict, m: dict) -> dict:
    """The pre-impact QP's ticks and relaxed ticks up to the landing: the first contact of
    a body other than a sole (hands, knees, trunk, head, anything else; a sole re-touching
    the floor does not end the fall). After it the QP still runs for the chains that have
    not touched, but with a model that has none of the new contacts."""
    times = [ti for n, ti in {**m["impact_times_s"], **m["guard_contact_times_s"]}.items()
             if not n.endswith("sole")]
    t_land = min(times) if times else None
    status = logs["preimpact_status"]
    t = logs.get("t_preimpact_status", logs["t"])
    k = len(status) - 1 if t_land is None else int(np.searchsorted(t, t_land) - 1)
    row = status[max(k, 0)]
    return {"landing_time_s": t_land,
            "preimpact_qp_ticks_to_landing": int(PREIMPACT_STATUS.get(row, "ticks")),
            "preimpact_qp_limits_relaxed_to_landing":
                int(PREIMPACT_STATUS.get(row, "limits_relaxed"))}



def torso_target(d_f, front) -> np.ndarray | None:
    """The torso's lateral axis the metrics score against (the paper's IV-C.1 target):
    z x d_f, horizontal, reversed for a back fall (front False; None counts as front), or
    None for a fall direction without a horizontal part."""
    target = np.cross([0.0, 0.0, 1.0], d_f)
    if not np.linalg.norm(target) > 1e-9:
        return None
    target = target / np.linalg.norm(target)
    return target if (front is None or front) else -target


def _landing_metrics(fall, logs: dict, touched: dict) -> dict:
    """The landing plan at the first impact, each hand's first contact vs its BIP, the
    torso orientation error at the first impact (paper IV-B, IV-C)."""
    out: dict = {}
    t_plan, plans = logs["t_landing"], logs["landing"]
    first_hand = landing_layout(HANDS).slice(f"{HANDS[0]}.surface_index").start
    valid = np.flatnonzero(plans[:, first_hand] >= 0) if len(plans) else np.array([], int)
    if len(valid) == 0:
        out["landing_plan"] = None
        return out
    first_impact = min(touched.values()) if touched else t_plan[-1]
    before = valid[t_plan[valid] <= first_impact]
    k = before[-1] if len(before) else valid[0]
    plan = {}
    surfaces = fall.surfaces
    layout = landing_layout(HANDS)
    for hand in HANDS:
        surface = int(layout.get(plans[k], f"{hand}.surface_index"))
        if surface < 0:
            continue
        plan[hand] = {"surface": surfaces[surface].name,
                      "mpip": layout.get(plans[k], f"{hand}.mpip").tolist(),
                      "bip": layout.get(plans[k], f"{hand}.bip").tolist(),
                      "admissible": bool(layout.get(plans[k], f"{hand}.admissible") > 0.5)}
        # the shoulder circle's BIP, where the time-reachable rule moved the BIP
        # (controller.reshaping.bip_reach_speed; logs before the field have no such rule)
        if plans.shape[1] >= layout.size:
            paper = layout.get(plans[k], f"{hand}.paper_bip")
            if np.linalg.norm(paper - np.asarray(plan[hand]["bip"])) > 1e-9:
                plan[hand]["paper_bip"] = paper.tolist()
        out_front = bool(layout.get(plans[k], f"{hand}.front") > 0.5)
    out["landing_plan"] = {"time_s": float(t_plan[k]), "hands": plan,
                           "front": out_front if plan else None}
    robot, plant = fall.robot, fall.robot.plant
    t, x = logs["t"], logs["state"]
    ctx = plant.CreateDefaultContext()
    dist, paper_dist = {}, {}
    for hand, hp in plan.items():
        if hand not in touched:
            continue
        j = min(int(np.searchsorted(t, touched[hand])), len(t) - 1)
        plant.SetPositionsAndVelocities(ctx, robot.model_instance, x[j])
        p = robot.frame(hand).CalcPoseInWorld(ctx).translation()
        # the hand's pad centre, projected on the plane of its surface, vs the BIP
        s = surfaces[[sf.name for sf in surfaces].index(hp["surface"])]
        n = np.asarray(s.normal_W, dtype=float)
        for key, into in (("bip", dist), ("paper_bip", paper_dist)):
            d = p - np.asarray(hp.get(key, hp["bip"]))
            into[hand] = float(np.linalg.norm(d - (d @ n) * n))
    out["first_hand_contact_to_bip_m"] = dist
    # the same against the paper's BIP (the shoulder circle's): equal to the above unless
    # the time-reachable rule moved a BIP
    out["first_hand_contact_to_paper_bip_m"] = paper_dist
    if touched:
        j = min(int(np.searchsorted(t, min(touched.values()))), len(t) - 1)
        plant.SetPositionsAndVelocities(ctx, robot.model_instance, x[j])
        R = robot.frame("torso").CalcPoseInWorld(ctx).rotation().matrix()
        target = torso_target(FALL_STATE.get(logs["fall_state"][j], "d_f"),
                              out["landing_plan"]["front"])
        if target is not None:
            out["torso_orientation_error_at_impact_rad"] = float(
                np.arccos(np.clip(R[:, 1] @ target, -1.0, 1.0)))
            # against the nearest target the yaw joints can reach over the feet
            # (Robot.yaw_reach), and how far beyond that reach the paper's target was
            reachable, excess = reachable_orientation_target(
                target, robot.feet_forward_W(ctx), robot.yaw_reach())
            out["torso_orientation_error_reachable_rad"] = float(
                np.arccos(np.clip(R[:, 1] @ reachable, -1.0, 1.0)))
            out["torso_target_beyond_reach_rad"] = float(excess)
    return out
