"""Tests of fall_diagram.tasks: J and Jdot v of every task checked against finite differences
on random HRP-4 configurations, plus the vector-orientation target selection (Fig. 3)."""

import math

import numpy as np
import pytest
from pydrake.math import RollPitchYaw, RotationMatrix
from pydrake.multibody.plant import MultibodyPlant

from fall_diagram.robot import make_parser
from fall_diagram.tasks import (
    ComRelativePositionTask,
    ComTask,
    JointLimitDamperTask,
    Plane,
    PlaneClearanceDamperTask,
    PostureTask,
    ReachDirectionTask,
    RelativeDistanceTask,
    SelectedJointsTask,
    SurfacePositionTask,
    Task,
    TaskTerm,
    VectorOrientationTask,
    reachable_orientation_target,
    vector_orientation_candidates,
    vector_orientation_targets,
)

HRP4_URL = "package://fall_diagram_models/hrp4/hrp4.urdf"
# Finite-difference tolerance: |fd - analytic| <= FD_RTOL * max(|analytic|, FD_FLOOR)
# (central differences with step FD_EPS: truncation ~eps^2, round-off ~1e-16/eps).
FD_EPS = 1e-6
FD_RTOL = 1e-5
FD_FLOOR = 1e-2


@pytest.fixture(scope="module")
def hrp4():
    plant = MultibodyPlant(0.0)
    make_parser(plant).AddModelsFromUrl(HRP4_URL)
    plant.Finalize()
    return plant


def random_state(plant, rng):
    """Random unit-quaternion base pose, joints inside their limits, random velocities."""
    q = np.zeros(plant.num_positions())
    quat = rng.normal(size=4)
    q[:4] = quat / np.linalg.norm(quat)
    q[4:7] = rng.uniform(-1.0, 1.0, 3)
    lo, hi = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
    j = np.isfinite(lo) & np.isfinite(hi)
    q[j] = rng.uniform(lo[j], hi[j])
    v = rng.normal(size=plant.num_velocities())
    return q, v


def _shifted(plant, ctx, q, dv, eps):
    """q advanced by eps along the generalized velocity dv (quaternion renormalised)."""
    plant.SetPositions(ctx, q)
    qd = plant.MapVelocityToQDot(ctx, dv)
    q2 = q + eps * qd
    q2[:4] /= np.linalg.norm(q2[:4])
    return q2


def check_task_fd(plant, task, seeds=range(5)):
    ctx = plant.CreateDefaultContext()
    worst_J = worst_Jd = 0.0
    for seed in seeds:
        rng = np.random.default_rng(seed)
        q, v = random_state(plant, rng)
        plant.SetPositions(ctx, q)
        plant.SetVelocities(ctx, v)
        term = task.evaluate(plant, ctx)
        assert isinstance(term, TaskTerm)
        m = task.dim
        assert term.g.shape == (m,) and term.J.shape == (m, plant.num_velocities())
        assert term.Jdot_v.shape == (m,) and term.g_dot.shape == (m,)
        np.testing.assert_allclose(term.g_dot, term.J @ v, rtol=1e-12, atol=1e-12)
        # J against central differences of g(q) along random velocity directions
        for _ in range(3):
            dv = rng.normal(size=plant.num_velocities())
            gp = task.evaluate(plant, _set(plant, ctx, _shifted(plant, ctx, q, dv, FD_EPS),
                                           v)).g
            gm = task.evaluate(plant, _set(plant, ctx, _shifted(plant, ctx, q, dv, -FD_EPS),
                                           v)).g
            fd = (gp - gm) / (2 * FD_EPS)
            an = term.J @ dv
            err = np.linalg.norm(fd - an) / max(np.linalg.norm(an), FD_FLOOR)
            worst_J = max(worst_J, err)
        # Jdot v against central differences of J(q) v along v (v held constant)
        tp = task.evaluate(plant, _set(plant, ctx, _shifted(plant, ctx, q, v, FD_EPS), v))
        tm = task.evaluate(plant, _set(plant, ctx, _shifted(plant, ctx, q, v, -FD_EPS), v))
        fd = (tp.J @ v - tm.J @ v) / (2 * FD_EPS)
        err = np.linalg.norm(fd - term.Jdot_v) / max(np.linalg.norm(term.Jdot_v), FD_FLOOR)
        worst_Jd = max(worst_Jd, err)
    assert worst_J < FD_RTOL, f"{task.name}: J relative FD error {worst_J:.2e}"
    assert worst_Jd < FD_RTOL, f"{task.name}: Jdot v relative FD error {worst_Jd:.2e}"
    return worst_J, worst_Jd


def _set(plant, ctx, q, v):
    plant.SetPositions(ctx, q)
    plant.SetVelocities(ctx, v)
    return ctx


def _tilted_surface():
    R = RotationMatrix(RollPitchYaw(0.3, -0.2, 0.5)).matrix()
    return Plane.from_rotation([0.4, -0.1, 0.2], R)


# --------------------------------------------------------------------------------------
# Finite differences
# --------------------------------------------------------------------------------------


def test_vector_orientation_fd(hrp4):
    task = VectorOrientationTask("torso", [0, 1, 0], [0.3, -0.8, 0.1])
    check_task_fd(hrp4, task)
    # another body and a non-axis body vector
    check_task_fd(hrp4, VectorOrientationTask("r_hand", [0.2, 0.5, -0.7], [0, 0, -1]))


def test_relative_distance_fd(hrp4):
    floor = Plane.from_point_normal([0, 0, 0], [0, 0, 1])
    task = RelativeDistanceTask("r_hand", [0.01, 0.0, -0.02], floor,
                                "l_knee", [0.0, 0.03, 0.0], _tilted_surface(),
                                radius1=0.045, radius2=0.05)
    check_task_fd(hrp4, task)


def test_reach_direction_fd(hrp4):
    check_task_fd(hrp4, ReachDirectionTask("r_hand", "r_shoulder", [0.6, -0.3, 1.2]))
    check_task_fd(hrp4, ReachDirectionTask("l_hand", "l_shoulder", [-0.4, 0.5, 0.3]))


def test_reach_direction_task_raises_a_hanging_arm_to_its_target(hrp4):
    """The task's closed loop g_ddot = -kp g - kv g_dot (kp 400: a time constant of
    0.05 s) by the arm's joints alone (least squares, accelerations within 200 rad/s^2),
    from a hanging arm to a target in front at shoulder height: in 0.3 s the arm points
    at it and the hand has risen to the shoulder's height."""
    ctx = hrp4.CreateDefaultContext()
    q = hrp4.GetPositions(ctx)
    q[6] = 1.0  # the free base's z
    for name, value in (("R_ELBOW_P", -0.4), ("R_SHOULDER_R", -0.15)):
        q[hrp4.GetJointByName(name).position_start()] = value
    hrp4.SetPositions(ctx, q)
    hand, shoulder = (hrp4.GetFrameByName(n) for n in ("r_hand", "r_shoulder"))
    p_s = shoulder.CalcPoseInWorld(ctx).translation()
    z0 = hand.CalcPoseInWorld(ctx).translation()[2]
    task = ReachDirectionTask("r_hand", "r_shoulder", p_s + [0.6, 0.0, 0.0], kp=400.0)
    arm = [hrp4.GetJointByName(n).velocity_start() for n in
           ("R_SHOULDER_P", "R_SHOULDER_R", "R_SHOULDER_Y", "R_ELBOW_P")]
    dt = 0.002
    for _ in range(150):
        term = task.evaluate(hrp4, ctx)
        qdd = np.zeros(hrp4.num_velocities())
        qdd[arm] = np.clip(np.linalg.lstsq(
            term.J[:, arm], task.desired_acceleration(term) - term.Jdot_v, rcond=None)[0],
            -200.0, 200.0)
        v = hrp4.GetVelocities(ctx) + dt * qdd
        hrp4.SetVelocities(ctx, v)
        hrp4.SetPositions(ctx, hrp4.GetPositions(ctx) + dt * hrp4.MapVelocityToQDot(ctx, v))
    p_h = hand.CalcPoseInWorld(ctx).translation()
    u = (p_h - p_s) / np.linalg.norm(p_h - p_s)
    assert math.acos(min(1.0, u[0])) < 0.1  # the arm points at the target
    assert p_h[2] - z0 > 0.4 and abs(p_h[2] - p_s[2]) < 0.1


def test_surface_position_fd(hrp4):
    task = SurfacePositionTask("l_hand", [0.0, 0.02, -0.01], _tilted_surface(),
                               target_xy=[0.1, -0.2])
    check_task_fd(hrp4, task)


def test_posture_fd(hrp4):
    na = hrp4.num_actuators()
    rng = np.random.default_rng(3)
    task = PostureTask(rng.uniform(-0.3, 0.3, na), joint_weights=rng.uniform(0.5, 2, na))
    check_task_fd(hrp4, task)
    task2 = PostureTask({"R_KNEE_P": 0.8, "L_KNEE_P": 0.8}, joint_weights={"R_KNEE_P": 2.0})
    check_task_fd(hrp4, task2)
    np.testing.assert_allclose(task2.row_weight_vector(), [2.0, 1.0])


def test_com_fd(hrp4):
    check_task_fd(hrp4, ComTask([0.1, 0.0, 0.6]))
    check_task_fd(hrp4, ComTask([0.1, 0.0, 0.6], axes=(0, 1), model_instances=["hrp4"]))


def test_com_relative_position_fd_and_value(hrp4):
    task = ComRelativePositionTask("r_sole", [0.02, 0.01, 0.0], [0.0, -0.08, -0.8],
                                   model_instances=["hrp4"])
    check_task_fd(hrp4, task)
    ctx = hrp4.CreateDefaultContext()
    p = hrp4.GetFrameByName("r_sole").CalcPoseInWorld(ctx) @ np.array([0.02, 0.01, 0.0])
    c = hrp4.CalcCenterOfMassPositionInWorld(ctx)
    np.testing.assert_allclose(task.evaluate(hrp4, ctx).g, p - c - [0.0, -0.08, -0.8],
                               atol=1e-12)


# --------------------------------------------------------------------------------------
# Values and conventions
# --------------------------------------------------------------------------------------


def test_values_at_default_state(hrp4):
    ctx = hrp4.CreateDefaultContext()
    W = hrp4.world_frame()
    # vector orientation: g = u* - R u_B (paper eq. 3)
    vo = VectorOrientationTask("torso", [0, 1, 0], [1, 0, 0])
    t = vo.evaluate(hrp4, ctx)
    np.testing.assert_allclose(t.g, [1, -1, 0], atol=1e-12)
    # relative distance: normal distances minus radii
    floor = Plane.from_point_normal([0, 0, 0], [0, 0, 1])
    wall = Plane.from_point_normal([1.0, 0, 0], [-1, 0, 0])
    rd = RelativeDistanceTask("r_hand", [0, 0, 0], floor, "l_hand", [0, 0, 0], wall,
                              radius1=0.04, radius2=0.0)
    p1 = hrp4.GetFrameByName("r_hand").CalcPoseInWorld(ctx).translation()
    p2 = hrp4.GetFrameByName("l_hand").CalcPoseInWorld(ctx).translation()
    d1, d2 = rd.distances(hrp4, ctx)
    assert d1 == pytest.approx(p1[2] - 0.04)
    assert d2 == pytest.approx(1.0 - p2[0])
    assert rd.evaluate(hrp4, ctx).g[0] == pytest.approx(d1 - d2)
    # surface position: x, y in the surface frame
    sp = SurfacePositionTask("r_hand", [0, 0, 0], wall, target_xy=[0, 0])
    R = wall.R_WS
    np.testing.assert_allclose(sp.evaluate(hrp4, ctx).g, (R.T @ (p1 - wall.origin_W))[:2])
    sp.set_target_point_W(p1)
    np.testing.assert_allclose(sp.evaluate(hrp4, ctx).g, [0, 0], atol=1e-12)
    # CoM
    com = ComTask([0, 0, 0], axes=(2,))
    c = hrp4.CalcCenterOfMassPositionInWorld(ctx)
    np.testing.assert_allclose(com.evaluate(hrp4, ctx).g, [c[2]])
    del W


def test_desired_acceleration_and_cost():
    class Dummy(Task):
        @property
        def dim(self):
            return 2

    task = Dummy(weight=3.0, kp=16.0, row_weights=[1.0, 0.5])
    assert task.kv == pytest.approx(8.0)  # critical damping by default
    term = TaskTerm(g=np.array([1.0, -2.0]), J=np.eye(2), Jdot_v=np.array([0.5, 0.0]),
                    g_dot=np.array([0.1, 0.2]))
    des = task.desired_acceleration(term)
    np.testing.assert_allclose(des, -16.0 * term.g - 8.0 * term.g_dot)
    # eq. (1): the cost vanishes when J qdd + Jdot v = -kp g - kv gdot
    qdd = des - term.Jdot_v
    assert task.cost(term, qdd) == pytest.approx(0.0, abs=1e-12)
    assert task.cost(term, qdd + [1.0, 1.0]) == pytest.approx(3.0 * (1.0 + 0.5))
    task.kv = 1.0
    assert task.kv == 1.0
    with pytest.raises(ValueError):
        Dummy(weight=-1)


def test_posture_set_target_keeps_joints(hrp4):
    task = PostureTask({"R_KNEE_P": 0.5, "L_KNEE_P": 0.4})
    task.set_target({"L_KNEE_P": 0.1, "R_KNEE_P": 0.2})
    np.testing.assert_allclose(task.q_target, [0.2, 0.1])
    with pytest.raises(ValueError):
        task.set_target({"R_KNEE_P": 0.5})
    with pytest.raises(ValueError):
        task.set_target([0.1, 0.2])


# --------------------------------------------------------------------------------------
# Vector orientation targets (Fig. 3)
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("yaw", [0.0, 0.7, -2.0, math.pi])
def test_vector_orientation_targets(yaw):
    d_f = np.array([math.cos(0.3), math.sin(0.3), -0.2])  # fall direction, not horizontal
    R = RotationMatrix(RollPitchYaw(0.1, 0.2, yaw))
    cands = vector_orientation_candidates(d_f, R)
    assert len(cands) == 4
    for u_B, u_t, _ in cands:
        assert abs(u_B @ [1, 0, 0]) < 1e-12 and abs(u_B @ [0, 0, 1]) < 1e-12  # lateral
        assert abs(np.linalg.norm(u_t) - 1) < 1e-12
        assert abs(u_t[2]) < 1e-12  # in the ground plane D_0
        assert abs(u_t @ d_f) < 1e-12  # orthogonal to the fall direction
    # front fall: the upright torso's front faces d_f  <=> y_T // up x d_f
    u_B, u_t = vector_orientation_targets(d_f, R, front=True)
    np.testing.assert_allclose(u_B, [0, 1, 0])
    t = np.cross([0, 0, 1], d_f)
    np.testing.assert_allclose(u_t, t / np.linalg.norm(t), atol=1e-12)
    facing = RotationMatrix.MakeZRotation(0.3)  # torso x along d_f's heading
    assert np.allclose(facing.matrix() @ u_B, u_t)
    u_B2, u_t2 = vector_orientation_targets(d_f, R, front=False)
    np.testing.assert_allclose(u_t2, -u_t)
    assert np.allclose(RotationMatrix.MakeZRotation(0.3 + math.pi).matrix() @ u_B2, u_t2)
    # nearer solution: front iff the torso's current lateral axis has a positive
    # component on up x d_f
    u_B3, u_t3 = vector_orientation_targets(d_f, R, front=None)
    err = lambda ub, ut: np.linalg.norm(ut - R.matrix() @ ub)  # noqa: E731
    assert err(u_B3, u_t3) <= min(err(ub, ut) for ub, ut, _ in cands) + 1e-12


def test_vector_orientation_targets_vertical_fall_direction():
    R = RotationMatrix.MakeZRotation(0.4)
    u_B, u_t = vector_orientation_targets([0, 0, -1], R, front=True)
    # keeps the current heading: the error is already zero
    np.testing.assert_allclose(R.matrix() @ u_B, u_t, atol=1e-12)


def test_vector_orientation_task_moves_toward_target(hrp4):
    """Integrating the task's closed loop g_ddot = -kp g - kv gdot with a free base."""
    ctx = hrp4.CreateDefaultContext()
    task = VectorOrientationTask("torso", [0, 1, 0], [0.5, 0.8, 0.0], kp=20.0)
    dt = 0.01
    e0 = np.linalg.norm(task.evaluate(hrp4, ctx).g)
    for _ in range(200):  # 2 s, kp = 20: e^-9 (1 + 9) ~ 1e-3
        term = task.evaluate(hrp4, ctx)
        qdd = np.linalg.lstsq(term.J, task.desired_acceleration(term) - term.Jdot_v,
                              rcond=None)[0]
        v = hrp4.GetVelocities(ctx) + dt * qdd
        hrp4.SetVelocities(ctx, v)
        q = hrp4.GetPositions(ctx) + dt * hrp4.MapVelocityToQDot(ctx, v)
        q[:4] /= np.linalg.norm(q[:4])
        hrp4.SetPositions(ctx, q)
    assert np.linalg.norm(task.evaluate(hrp4, ctx).g) < 0.01 * e0


def test_vector_orientation_pitch_kp_acts_on_the_lean_along_the_heading_alone(hrp4):
    """With pitch_kp the torso-upright task's desired acceleration has pitch_kp (and its
    critical damping) along the torso's heading (its forward axis projected on the
    horizontal plane) and kp across it: a torso leaning forward and sideways at once is
    asked to straighten its forward lean at the slower rate."""
    ctx = hrp4.CreateDefaultContext()
    rng = np.random.default_rng(4)
    q, v = random_state(hrp4, rng)
    R = RotationMatrix(RollPitchYaw(0.25, 0.4, 0.7))  # lean sideways and forward, turned
    q[:4] = R.ToQuaternion().wxyz()
    _set(hrp4, ctx, q, v)
    plain = VectorOrientationTask("torso", [0, 0, 1], [0, 0, 1], kp=50.0)
    slow = VectorOrientationTask("torso", [0, 0, 1], [0, 0, 1], kp=50.0, pitch_kp=10.0)
    a, b = plain.evaluate(hrp4, ctx), slow.evaluate(hrp4, ctx)
    np.testing.assert_allclose(a.g, b.g)
    np.testing.assert_allclose(a.J, b.J)
    f = hrp4.GetFrameByName("torso").CalcRotationMatrixInWorld(ctx).matrix()[:, 0]
    h = np.array([f[0], f[1], 0.0]) / np.linalg.norm(f[:2])
    lat = np.cross([0.0, 0.0, 1.0], h)
    da, db = plain.desired_acceleration(a), slow.desired_acceleration(b)
    assert abs(h @ a.g) > 0.1 and abs(lat @ a.g) > 0.1  # both leans are there
    np.testing.assert_allclose(h @ db, -10.0 * (h @ b.g) - 2 * np.sqrt(10.0) * (h @ b.g_dot))
    np.testing.assert_allclose(lat @ db, lat @ da)
    np.testing.assert_allclose(db[2], da[2])
    assert abs(h @ db - h @ da) > 0.1 * abs(h @ da)
    with pytest.raises(ValueError, match="pitch_kp"):
        VectorOrientationTask("torso", [0, 0, 1], [0, 0, 1], pitch_kp=-1.0)


def test_joint_limit_damper_stops_joints_before_their_limits(hrp4):
    """A joint heading for a limit inside the interaction distance is asked for the
    deceleration that, held, stops it at the safety distance (simulated here in 1 ms
    steps); its row weighs more the closer it is; a joint moving away, or far from its
    limits, weighs 0. The Jacobian matches finite differences."""
    task = JointLimitDamperTask(interaction_distance=0.3, safety_distance=0.05, weight=10.0)
    check_task_fd(hrp4, task)
    ctx = hrp4.CreateDefaultContext()
    knee = hrp4.GetJointByName("R_KNEE_P")
    hip = hrp4.GetJointByName("R_HIP_P")
    upper = knee.position_upper_limits()[0]
    weights = []
    for d in (0.25, 0.15):
        q = hrp4.GetPositions(ctx).copy()
        v = np.zeros(hrp4.num_velocities())
        q[knee.position_start()] = upper - d
        v[knee.velocity_start()] = 3.0  # towards the upper limit
        v[hip.velocity_start()] = 3.0  # the hip far from its limits
        hrp4.SetPositions(ctx, q)
        hrp4.SetVelocities(ctx, v)
        term = task.evaluate(hrp4, ctx)
        w = task.row_weight_vector(term.dim)
        a = task.desired_acceleration(term)
        row = int(np.flatnonzero(term.J[:, knee.velocity_start()])[0])
        hip_row = int(np.flatnonzero(term.J[:, hip.velocity_start()])[0])
        assert w[hip_row] == 0.0
        assert 0.0 < w[row] <= 10.0
        weights.append(w[row])
        qk, vk, dt = upper - d, 3.0, 1e-3
        while vk > 0:  # hold the asked deceleration
            vk += a[row] * dt
            qk += vk * dt
        assert upper - 0.05 - 0.01 < qk < upper - 0.05 + 0.01, (d, qk)
        # the same joint moving away from that limit: no row
        v[knee.velocity_start()] = -3.0
        hrp4.SetVelocities(ctx, v)
        term = task.evaluate(hrp4, ctx)
        assert task.row_weight_vector(term.dim)[row] == 0.0
    assert weights[1] > weights[0]
    # restricted to other joints (the gain QP's selected set without the knee): no row
    task.set_joints([hip.velocity_start()])
    v[knee.velocity_start()] = 3.0
    hrp4.SetVelocities(ctx, v)
    term = task.evaluate(hrp4, ctx)
    assert task.row_weight_vector(term.dim)[row] == 0.0 and term.dim == len(w)


def test_plane_clearance_damper_stops_the_head_before_a_wall(hrp4):
    """The head sphere approaching a wall inside the interaction distance is asked for the
    deceleration that, held, stops it at the safety distance (simulated in 1 ms steps); the
    row weighs more the closer it is and 0 when the head moves away or is far; the
    Jacobian and Jdot v match finite differences."""
    wall = Plane.from_point_normal([0.3, 0.0, 1.0], [-1.0, 0.0, 0.0])  # ahead, facing us
    task = PlaneClearanceDamperTask("NECK_P_LINK", [0.02, 0.0, 0.0], wall, radius=0.09,
                                    interaction_distance=0.4, safety_distance=0.05,
                                    weight=300.0)
    check_task_fd(hrp4, task)
    ctx = hrp4.CreateDefaultContext()
    q = hrp4.GetPositions(ctx).copy()
    q[:4] = [1.0, 0.0, 0.0, 0.0]
    head = hrp4.GetBodyByName("NECK_P_LINK")
    weights = []
    for gap in (0.3, 0.15):
        hrp4.SetPositions(ctx, q)
        x_head = head.EvalPoseInWorld(ctx).translation()[0] + 0.02
        q_b = q.copy()
        q_b[4] += 0.3 - (x_head + 0.09) - gap  # base shifted: the sphere `gap` from the wall
        hrp4.SetPositions(ctx, q_b)
        v = np.zeros(hrp4.num_velocities())
        v[3] = 2.0  # the floating base's x velocity (world): towards the wall
        hrp4.SetVelocities(ctx, v)
        term = task.evaluate(hrp4, ctx)
        assert abs(term.g[0] - gap) < 1e-9 and abs(term.g_dot[0] + 2.0) < 1e-9
        w = task.row_weight_vector(term.dim)[0]
        assert 0.0 < w <= 300.0
        weights.append(w)
        a = float(task.desired_acceleration(term)[0])
        g, gd, dt = gap, -2.0, 1e-3
        while gd < 0:
            gd += a * dt
            g += gd * dt
        assert 0.04 < g < 0.06, (gap, g)
        hrp4.SetVelocities(ctx, -v)  # moving away: no row
        term = task.evaluate(hrp4, ctx)
        assert task.row_weight_vector(term.dim)[0] == 0.0
        assert task.desired_acceleration(term)[0] == 0.0
    assert weights[1] > weights[0]
    hrp4.SetPositions(ctx, q)
    hrp4.SetVelocities(ctx, np.zeros(hrp4.num_velocities()))


def test_selected_joints_task_asks_only_its_joints(hrp4):
    """The wrapped task's error and rate are unchanged; its Jacobian keeps only the selected
    columns (the right arm's), so the QP asks only them for the task."""
    wall = Plane.from_point_normal([0.5, 0.0, 1.0], [-1.0, 0.0, 0.0])
    inner = RelativeDistanceTask("r_hand", [0, 0, 0], wall, "world", [0.5, 0.0, 1.0], wall)
    arm = [hrp4.GetJointByName(j).velocity_start()
           for j in ("R_SHOULDER_P", "R_SHOULDER_R", "R_SHOULDER_Y", "R_ELBOW_P")]
    task = SelectedJointsTask(inner, arm, weight=30.0, kp=100.0)
    ctx = hrp4.CreateDefaultContext()
    rng = np.random.default_rng(3)
    q, v = random_state(hrp4, rng)
    hrp4.SetPositions(ctx, q)
    hrp4.SetVelocities(ctx, v)
    full, term = inner.evaluate(hrp4, ctx), task.evaluate(hrp4, ctx)
    np.testing.assert_array_equal(term.g, full.g)
    np.testing.assert_array_equal(term.g_dot, full.g_dot)
    np.testing.assert_array_equal(term.J[:, arm], full.J[:, arm])
    others = np.setdiff1d(np.arange(hrp4.num_velocities()), arm)
    assert np.all(term.J[:, others] == 0.0) and np.any(full.J[:, others] != 0.0)
    assert task.dim == 1 and task.weight == 30.0
    with pytest.raises(ValueError, match="no joints"):
        SelectedJointsTask(inner, [])


def test_reachable_orientation_target_turns_a_side_fall_target_towards_the_feet():
    """A sideways fall's target (torso facing +y, feet facing +x: 90 degrees of yaw) is
    turned to 1 rad from the feet, and the excess reported; a target within reach, or no
    limit, is left as it is; a back fall's target is measured from the feet the same way."""
    up = np.array([0.0, 0.0, 1.0])
    feet = np.array([1.0, 0.0, 0.05])  # a little tilted: only the heading counts
    u_side = np.cross(up, [0.0, 1.0, 0.0])  # lateral axis of a torso facing +y
    u, excess = reachable_orientation_target(u_side, feet, 1.0)
    heading = np.cross(u, up)
    assert abs(math.atan2(heading[1], heading[0]) - 1.0) < 1e-12
    assert abs(excess - (math.pi / 2 - 1.0)) < 1e-12 and abs(np.linalg.norm(u) - 1) < 1e-12
    u_ok = np.cross(up, [math.cos(0.5), -math.sin(0.5), 0.0])  # 0.5 rad to the right
    u, excess = reachable_orientation_target(u_ok, feet, 1.0)
    np.testing.assert_allclose(u, u_ok, atol=1e-12)
    assert excess == 0.0
    u, excess = reachable_orientation_target(u_side, feet, None)
    np.testing.assert_allclose(u, u_side)
    assert excess == 0.0
    # facing backwards-left (heading 135 degrees from the feet): turned to 1 rad
    u_back = np.cross(up, [-1.0, 1.0, 0.0] / np.sqrt(2.0))
    u, excess = reachable_orientation_target(u_back, feet, 1.0)
    heading = np.cross(u, up)
    assert abs(math.atan2(heading[1], heading[0]) - 1.0) < 1e-12
    assert abs(excess - (0.75 * math.pi - 1.0)) < 1e-12
