"""Tests of fall_diagram.preimpact_qp (the pre-impact whole-body QP, paper IV), no Simulator.

The falling state is built by hand: HRP-4 with bent knees, rigidly tipped forward about the
toe line of both feet and rotating about it; the four toe points are the contacts."""

import dataclasses
import math

import numpy as np
import pytest
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.framework import DiagramBuilder

from fall_diagram.preimpact_qp import (
    ContactPoint,
    PreImpactQp,
    PreImpactQpConfig,
    PreImpactSolution,
    available_solvers,
    geometry_pairs_by_name,
)
from fall_diagram.robot import make_parser
from fall_diagram.tasks import (
    Plane,
    PostureTask,
    RelativeDistanceTask,
    SurfacePositionTask,
    VectorOrientationTask,
    vector_orientation_targets,
)

HRP4_URL = "package://fall_diagram_models/hrp4/hrp4.urdf"
kV = JacobianWrtVariable.kV
BENT = dict(R_HIP_P=-0.3, R_KNEE_P=0.6, R_ANKLE_P=-0.3, L_HIP_P=-0.3, L_KNEE_P=0.6,
            L_ANKLE_P=-0.3, R_SHOULDER_R=-0.15, L_SHOULDER_R=0.15, R_ELBOW_P=-0.3,
            L_ELBOW_P=-0.3)
# sole collision spheres (radius 0.01, centres at z = 0.01 in the sole frames): contacts
TOES = [("r_sole", (0.09, 0.04)), ("r_sole", (0.09, -0.06)),
        ("l_sole", (0.09, 0.06)), ("l_sole", (0.09, -0.04))]
HEELS = [("r_sole", (-0.09, 0.04)), ("r_sole", (-0.09, -0.06)),
         ("l_sole", (-0.09, 0.06)), ("l_sole", (-0.09, -0.04))]
FLOOR = Plane.from_point_normal([0, 0, 0], [0, 0, 1])
LEFT_ARM_UP = dict(L_SHOULDER_P=-0.6)  # hands at different heights (relative distance)


DT = 0.005  # the control period of these tests (s)


def make_pre_qp(plant, config=None, tasks=None, **kw) -> PreImpactQp:
    return PreImpactQp(plant, config, tasks, control_period=kw.pop("control_period", DT), **kw)


def contact_points(spec=TOES):
    return [ContactPoint(f, [x, y, 0.0], [0.0, 0.0, 1.0]) for f, (x, y) in spec]


def make_plant(time_step=0.001):
    plant = MultibodyPlant(time_step)
    make_parser(plant).AddModelsFromUrl(HRP4_URL)
    plant.Finalize()
    return plant


def set_joints(plant, q, values):
    for name, val in values.items():
        q[plant.GetJointByName(name).position_start()] = val


def tipping_state(plant, ctx, angle=0.25, rate=1.5, joints=None, joint_velocities=None):
    """Soles on the floor, then the whole robot rotated by `angle` about the toe line
    (world y) and rotating about it at `rate` rad/s: the toe points do not move."""
    q = plant.GetDefaultPositions().copy()
    set_joints(plant, q, dict(BENT, **(joints or {})))
    plant.SetPositions(ctx, q)
    plant.SetVelocities(ctx, np.zeros(plant.num_velocities()))
    base = plant.GetBodyByName("body")
    X_WS = plant.GetFrameByName("r_sole").CalcPoseInWorld(ctx)
    X_WB = base.EvalPoseInWorld(ctx)
    X_WB = RigidTransform([0, 0, -X_WS.translation()[2]]) @ X_WB
    plant.SetFreeBodyPose(ctx, base, X_WB)
    p0 = np.array([plant.GetFrameByName("r_sole").CalcPoseInWorld(ctx).translation()[0]
                   + 0.09, 0.0, 0.0])
    X_P = RigidTransform(p0)
    X_WB = X_P @ RigidTransform(RotationMatrix.MakeYRotation(angle)) @ X_P.inverse() @ X_WB
    plant.SetFreeBodyPose(ctx, base, X_WB)
    w = np.array([0.0, rate, 0.0])
    v = np.zeros(plant.num_velocities())
    v[:3] = w
    v[3:6] = np.cross(w, X_WB.translation() - p0)
    for name, val in (joint_velocities or {}).items():
        v[plant.GetJointByName(name).velocity_start()] = val
    plant.SetVelocities(ctx, v)
    return ctx


def standing_state(plant, ctx, seed=0):
    """Soles flat on the floor; a random velocity that keeps both feet still."""
    q = plant.GetDefaultPositions().copy()
    set_joints(plant, q, BENT)
    plant.SetPositions(ctx, q)
    base = plant.GetBodyByName("body")
    X_WS = plant.GetFrameByName("r_sole").CalcPoseInWorld(ctx)
    plant.SetFreeBodyPose(ctx, base, RigidTransform([0, 0, -X_WS.translation()[2]])
                          @ base.EvalPoseInWorld(ctx))
    W = plant.world_frame()
    Jf = np.vstack([plant.CalcJacobianSpatialVelocity(ctx, kV, plant.GetFrameByName(f),
                                                      np.zeros(3), W, W)
                    for f in ("r_sole", "l_sole")])
    _, s, Vt = np.linalg.svd(Jf)
    N = Vt[12:].T
    v = N @ np.random.default_rng(seed).normal(size=N.shape[1])
    plant.SetVelocities(ctx, 0.5 * v / np.linalg.norm(v))
    return ctx


def fall_tasks(plant, ctx, d_f=(math.cos(0.4), math.sin(0.4), 0.0)):
    """The four reshaping tasks of IV-C for a forward fall."""
    R_WT = plant.GetFrameByName("torso").CalcRotationMatrixInWorld(ctx)
    u_B, u_t = vector_orientation_targets(np.array(d_f), R_WT, front=True)
    crouch = dict(R_HIP_P=-0.6, R_KNEE_P=1.2, R_ANKLE_P=-0.6,
                  L_HIP_P=-0.6, L_KNEE_P=1.2, L_ANKLE_P=-0.6)  # bend the knees
    names = [plant.get_joint_actuator(i).joint().name()
             for i in plant.GetJointActuatorIndices()]
    q_post = np.array([crouch.get(n, 0.0) for n in names])
    return [
        VectorOrientationTask("torso", u_B, u_t, weight=100.0, kp=30.0),
        PostureTask(q_post, weight=1.0, kp=10.0),
        RelativeDistanceTask("r_hand", [0, 0, 0], FLOOR, "l_hand", [0, 0, 0], FLOOR,
                             radius1=0.045, radius2=0.045, weight=50.0, kp=30.0),
        SurfacePositionTask("r_hand", [0, 0, 0], FLOOR, target_xy=[0.6, -0.2], weight=50.0,
                            kp=30.0),
    ]


@pytest.fixture(scope="module")
def plant():
    return make_plant()


@pytest.fixture
def falling(plant):
    ctx = plant.CreateDefaultContext()
    tipping_state(plant, ctx, joints=LEFT_ARM_UP)
    return ctx


def solvers_for_accuracy():
    return [s for s in ("auto", "clarabel") if s == "auto" or s in available_solvers()]


def eom_residual(plant, ctx, sol, points):
    """Relative residual of H qdd + C = B tau + sum_i J_i^T f_i."""
    W = plant.world_frame()
    H = plant.CalcMassMatrix(ctx)
    C = plant.CalcBiasTerm(ctx) - plant.CalcGravityGeneralizedForces(ctx)
    Bt = plant.MakeActuationMatrix() @ sol.tau
    Jf = np.zeros(plant.num_velocities())
    for c, f in zip(points, sol.contact_forces_W):
        frame = plant.GetFrameByName(c.body_name)
        J = plant.CalcJacobianTranslationalVelocity(ctx, kV, frame, np.asarray(c.p_BC),
                                                    W, W)
        Jf += J.T @ f
    lhs = H @ sol.qdd + C
    rhs = Bt + Jf
    scale = np.linalg.norm(H @ sol.qdd) + np.linalg.norm(C) + np.linalg.norm(Bt) \
        + np.linalg.norm(Jf)
    return np.linalg.norm(lhs - rhs) / scale


# --------------------------------------------------------------------------------------
# Physics of the solution
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("formulation", ["eliminated", "tau"])
@pytest.mark.parametrize("solver", solvers_for_accuracy())
def test_equation_of_motion_and_limits(plant, falling, formulation, solver):
    pts = contact_points()
    qp = make_pre_qp(plant, PreImpactQpConfig(formulation=formulation, solver=solver),
                     fall_tasks(plant, falling))
    sol = qp.solve(falling, pts)
    assert isinstance(sol, PreImpactSolution)
    assert sol.success, sol.status
    assert eom_residual(plant, falling, sol, pts) < 1e-6
    # torques within the actuators' effort limits
    effort = plant.GetEffortUpperLimits()
    assert np.all(np.abs(sol.tau) <= effort * (1 + 1e-6) + 1e-9)
    # contact forces inside the (true) friction cone, pushing
    f = sol.contact_forces_W
    assert np.all(f[:, 2] >= -1e-6)
    assert np.all(np.linalg.norm(f[:, :2], axis=1) <= 0.7 * f[:, 2] + 1e-6)
    # the toe points (on the rotation axis) do not accelerate
    W = plant.world_frame()
    for c in pts:
        frame = plant.GetFrameByName(c.body_name)
        p = np.asarray(c.p_BC)
        a = plant.CalcJacobianTranslationalVelocity(falling, kV, frame, p, W, W) @ sol.qdd \
            + plant.CalcBiasTranslationalAcceleration(falling, kV, frame, p, W, W).ravel()
        assert np.linalg.norm(a) < 1e-6
    assert sol.constraint_violation < 1e-6
    assert sol.solve_time > 0 and sol.total_time >= sol.solve_time


def test_formulations_agree(plant, falling):
    pts = contact_points()
    tasks = fall_tasks(plant, falling)
    a = make_pre_qp(plant, PreImpactQpConfig(formulation="eliminated"), tasks).solve(
        falling, pts)
    b = make_pre_qp(plant, PreImpactQpConfig(formulation="tau"), tasks).solve(falling, pts)
    assert a.success and b.success
    assert a.cost == pytest.approx(b.cost, rel=1e-6)
    np.testing.assert_allclose(a.qdd, b.qdd, rtol=1e-4, atol=1e-4)
    # the torques split between the two legs (a closed chain through the floor) only by
    # the tiny torque / lambda regularisation: an interior-point solver (Clarabel, drake
    # 1.51) leaves ~0.1 Nm there; DAQP agrees to 1e-8
    effort = plant.GetEffortUpperLimits()
    assert np.all(np.abs(a.tau - b.tau) <= 1e-3 * effort + 1e-6)


@pytest.mark.parametrize("mode", ["horizon", "damper"])
def test_joint_limits_respected(plant, mode):
    """Two arm joints driven hard toward (and beyond) a limit they are near."""
    ctx = plant.CreateDefaultContext()
    tipping_state(plant, ctx, joints=dict(R_ELBOW_P=0.0, L_SHOULDER_R=-0.1),
                  joint_velocities=dict(R_ELBOW_P=1.5, L_SHOULDER_R=-1.0))
    q = plant.GetPositions(ctx)
    v = plant.GetVelocities(ctx)
    names = [plant.get_joint_actuator(i).joint().name()
             for i in plant.GetJointActuatorIndices()]
    q_post = np.array([q[plant.GetJointByName(n).position_start()] for n in names])
    q_post[names.index("R_ELBOW_P")] = 0.8
    q_post[names.index("L_SHOULDER_R")] = -1.0
    cfg = PreImpactQpConfig(joint_limit_mode=mode)
    qp = make_pre_qp(plant, cfg, [PostureTask(q_post, weight=100.0, kp=400.0)])
    sol = qp.solve(ctx, contact_points())
    assert sol.success, sol.status
    lo, hi = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
    vmax = plant.GetVelocityUpperLimits()
    tol = 1e-6
    for name in names:
        j = plant.GetJointByName(name)
        iq, iv = j.position_start(), j.velocity_start()
        qdd = sol.qdd[iv]
        if mode == "horizon":
            h = cfg.joint_limit_horizon
            q_h = q[iq] + v[iv] * h + 0.5 * qdd * h * h
            assert lo[iq] - tol <= q_h <= hi[iq] + tol, name
        else:
            dT, di, ds, xi = (DT, cfg.joint_damper_interaction_distance,
                              cfg.joint_damper_safety_distance, cfg.joint_damper_gain)
            v1 = v[iv] + dT * qdd
            if q[iq] - lo[iq] < di:
                assert v1 >= -xi * (q[iq] - lo[iq] - ds) / (di - ds) - tol, name
            if hi[iq] - q[iq] < di:
                assert v1 <= xi * (hi[iq] - q[iq] - ds) / (di - ds) + tol, name
        hv = DT
        assert abs(v[iv] + hv * qdd) <= vmax[iv] + tol, name
    # the limits actually bind: the elbow is stopped at its bound
    ie = plant.GetJointByName("R_ELBOW_P").velocity_start()
    assert sol.qdd[ie] == pytest.approx(sol.qdd_upper[ie], abs=1e-5)
    assert sol.qdd_upper[ie] < 0  # it must brake
    # without joint limits the posture task would take it further
    free = make_pre_qp(plant, dataclasses.replace(cfg, joint_limits=False),
                       qp.tasks).solve(ctx, contact_points())
    assert free.success and free.qdd[ie] > sol.qdd[ie] + 1.0


def test_tasks_reduce_their_error(plant, falling):
    """For each task alone: the QP's task acceleration points the way of the set-point
    dynamics (and gets closer to it than doing nothing)."""
    pts = contact_points()
    for task in fall_tasks(plant, falling):
        if isinstance(task, PostureTask):
            continue
        qp = make_pre_qp(plant, PreImpactQpConfig(), [task])
        sol = qp.solve(falling, pts)
        assert sol.success, (task.name, sol.status)
        term = sol.task_terms[task.name]
        gdd = term.J @ sol.qdd + term.Jdot_v
        des = task.desired_acceleration(term)
        assert float(gdd @ des) > 0, task.name
        assert np.linalg.norm(gdd - des) < 0.5 * np.linalg.norm(des), task.name


def test_closed_loop_reduces_errors_without_rebuild(plant):
    """Kinematic integration of the QP accelerations for 0.3 s (control period 5 ms):
    every reshaping task's error shrinks (a critically damped set point with kp = 30 from
    rest keeps (1 + 1.64) exp(-1.64) = 0.51 of its error after 0.3 s); the program is
    built once."""
    ctx = plant.CreateDefaultContext()
    tipping_state(plant, ctx, joints=LEFT_ARM_UP)
    tasks = fall_tasks(plant, ctx)
    qp = make_pre_qp(plant, PreImpactQpConfig(), tasks)
    pts = contact_points()
    e0 = {t.name: np.linalg.norm(t.evaluate(plant, ctx).g) for t in tasks}
    dt = 0.005
    ids = set()
    for _ in range(60):
        sol = qp.solve(ctx, pts)
        assert sol.success, sol.status
        ids.add(sol.program_id)
        v = plant.GetVelocities(ctx) + dt * sol.qdd
        q = plant.GetPositions(ctx) + dt * plant.MapVelocityToQDot(ctx, v)
        q[:4] /= np.linalg.norm(q[:4])
        plant.SetPositions(ctx, q)
        plant.SetVelocities(ctx, v)
    e1 = {t.name: np.linalg.norm(t.evaluate(plant, ctx).g) for t in tasks}
    for name in ("vector_orientation", "relative_distance", "surface_position"):
        assert e1[name] < 0.7 * e0[name], (name, e0[name], e1[name])
    assert qp.num_builds == 1 and len(ids) == 1
    # the toe points stayed on the floor line (drift of the explicit integration only)
    W = plant.world_frame()
    for c in pts:
        p = plant.CalcPointsPositions(ctx, plant.GetFrameByName(c.body_name),
                                      np.asarray(c.p_BC).reshape(3, 1), W).ravel()
        assert abs(p[2]) < 2e-3


# --------------------------------------------------------------------------------------
# Structure, caching, robustness
# --------------------------------------------------------------------------------------


def test_program_cache(plant, falling):
    qp = make_pre_qp(plant, PreImpactQpConfig(), fall_tasks(plant, falling))
    s1 = qp.solve(falling, contact_points())
    s2 = qp.solve(falling, contact_points())
    assert s1.program_built and not s2.program_built and s1.program_id == s2.program_id
    # task set changes do not rebuild
    s3 = qp.solve(falling, contact_points(), tasks=qp.tasks[:2])
    assert s3.success and not s3.program_built
    # another contact set builds once, coming back is a cache hit
    s4 = qp.solve(falling, contact_points(TOES + HEELS))
    s5 = qp.solve(falling, contact_points())
    assert s4.program_built and not s5.program_built and s5.program_id == s1.program_id
    assert qp.num_builds == 2 and qp.num_cached_programs == 2
    # airborne: no contact points at all
    s6 = qp.solve(falling, [])
    assert s6.success, s6.status
    assert s6.lambda_.size == 0 and s6.contact_forces_W.shape == (0, 3)
    # free fall: the floating-base rows give the gravity acceleration of the CoM
    W = plant.world_frame()
    acom = plant.CalcJacobianCenterOfMassTranslationalVelocity(falling, kV, W, W) @ s6.qdd \
        + plant.CalcBiasCenterOfMassTranslationalAcceleration(falling, kV, W, W)
    np.testing.assert_allclose(acom, [0, 0, -9.81], atol=1e-6)


def test_bad_inputs_never_raise(plant, falling):
    tasks = fall_tasks(plant, falling)
    qp = make_pre_qp(plant, PreImpactQpConfig(), tasks)
    ctx = plant.CreateDefaultContext()
    ctx.SetTimeStateAndParametersFrom(falling)
    x = plant.GetPositionsAndVelocities(ctx)
    x[9] = np.nan  # SetPositions refuses NaN: write the (discrete) state directly
    ctx.SetDiscreteState(0, x)
    sol = qp.solve(ctx, contact_points())
    assert not sol.success and sol.status == "nan_input" and sol.qdd is None
    sol = qp.solve(falling, [ContactPoint("no_such_body")])
    assert not sol.success and sol.status.startswith("bad_input")
    sol = qp.solve(falling, [ContactPoint("r_sole", [0, 0, 0], [0, 0, 0])])
    assert not sol.success and sol.status.startswith("bad_input")
    sol = qp.solve(falling, [ContactPoint("r_sole", [np.nan, 0, 0])])
    assert not sol.success and sol.status == "nan_input"
    sol = qp.solve(falling, contact_points(), self_collision_pairs=[(1, 2)])
    assert not sol.success and "query_object" in sol.status
    sol = qp.solve(falling, "not a list of contact points")
    assert not sol.success

    class Broken(PostureTask):
        def evaluate(self, plant, context):
            raise RuntimeError("boom")

    sol = qp.solve(falling, contact_points(), tasks=[Broken(np.zeros(30))])
    assert not sol.success and sol.status.startswith("task_error: posture")
    # the QP keeps working afterwards
    assert qp.solve(falling, contact_points()).success


def test_infeasible_gives_failure(plant, falling):
    # airborne with a tiny acceleration box: gravity cannot be followed
    for solver in {"auto", "clarabel"} & (set(available_solvers()) | {"auto"}):
        qp = make_pre_qp(plant, PreImpactQpConfig(qdd_bound=1.0, solver=solver))
        sol = qp.solve(falling, [])
        assert not sol.success and sol.qdd is None and sol.tau is None
        assert sol.status in ("infeasible", "inaccurate") or "error" in sol.status
        assert not sol.limits_relaxed


def test_relaxed_limits_fallback(plant):
    """The elbow rushes at its limit and the (scaled-down) torques cannot brake it in
    time: the hard-limit QP is infeasible; by default a second solve drops the limits."""
    ctx = plant.CreateDefaultContext()
    tipping_state(plant, ctx, joints=dict(R_ELBOW_P=0.0),
                  joint_velocities=dict(R_ELBOW_P=2.0))
    pts = contact_points()
    hard = make_pre_qp(plant, PreImpactQpConfig(torque_limit_scale=0.02,
                                                relax_limits_on_failure=False))
    sol = hard.solve(ctx, pts)
    assert not sol.success and sol.status == "infeasible"
    soft = make_pre_qp(plant, PreImpactQpConfig(torque_limit_scale=0.02))
    sol = soft.solve(ctx, pts)
    assert sol.success and sol.limits_relaxed and sol.status.endswith("_limits_relaxed")
    assert np.all(np.abs(sol.tau) <= 0.02 * plant.GetEffortUpperLimits() * (1 + 1e-6))
    assert eom_residual(plant, ctx, sol, pts) < 1e-6
    # the next tick tries the hard limits first again
    ok = soft.solve(ctx, pts, tasks=[])
    assert ok.limits_relaxed == (not hard.solve(ctx, pts, tasks=[]).success)
    # a released elbow (its chain in the post-impact stage) has no limit to keep: the hard
    # QP is feasible; releasing the other elbow does not help
    elbow = [plant.GetJointByName(n).velocity_start() for n in ("R_ELBOW_P", "L_ELBOW_P")]
    assert not hard.solve(ctx, pts, released_velocities=[elbow[1]]).success
    freed = hard.solve(ctx, pts, released_velocities=[elbow[0]])
    assert freed.success and not freed.limits_relaxed, freed.status
    assert np.all(np.abs(freed.tau) <= 0.02 * plant.GetEffortUpperLimits() * (1 + 1e-6))


def test_velocity_contact_mode(plant, falling):
    cfg = PreImpactQpConfig(contact_mode="velocity", contact_velocity_bound=0.01)
    pts = contact_points()
    sol = make_pre_qp(plant, cfg, fall_tasks(plant, falling)).solve(falling, pts)
    assert sol.success, sol.status
    assert eom_residual(plant, falling, sol, pts) < 1e-6
    W = plant.world_frame()
    v = plant.GetVelocities(falling)
    for c in pts:
        frame = plant.GetFrameByName(c.body_name)
        p = np.asarray(c.p_BC)
        J = plant.CalcJacobianTranslationalVelocity(falling, kV, frame, p, W, W)
        a = J @ sol.qdd + plant.CalcBiasTranslationalAcceleration(
            falling, kV, frame, p, W, W).ravel()
        v1 = J @ v + DT * a
        assert np.linalg.norm(v1) < 2 * cfg.contact_velocity_bound


def test_eight_contact_points_standing(plant):
    ctx = plant.CreateDefaultContext()
    standing_state(plant, ctx)
    pts = contact_points(TOES + HEELS)
    qp = make_pre_qp(plant, PreImpactQpConfig(), fall_tasks(plant, ctx))
    sol = qp.solve(ctx, pts)
    assert sol.success, sol.status
    assert eom_residual(plant, ctx, sol, pts) < 1e-6
    # 4 coplanar points per foot -> 6 non-redundant rows per foot
    assert qp.last_program.nr == 12
    assert sol.contact_forces_W[:, 2].sum() > 0


def test_config_yaml_roundtrip():
    cfg = PreImpactQpConfig(solver="clarabel", qdd_bound=500.0,
                            solver_options={"max_iter": 50}, self_collision_damping=0.3)
    text = yaml_dump_typed(cfg)
    back = yaml_load_typed(schema=PreImpactQpConfig, data=text)
    assert back == cfg
    # yaml_dump_typed omits None values; an explicit null sets an Optional to None
    off = yaml_load_typed(schema=PreImpactQpConfig, data="qdd_bound: null\n")
    assert off.qdd_bound is None
    partial = yaml_load_typed(schema=PreImpactQpConfig,
                              data="joint_limit_mode: damper\ncontact_velocity_gain: 5.0\n")
    assert partial.joint_limit_mode == "damper" and partial.contact_velocity_gain == 5.0
    assert partial.formulation == PreImpactQpConfig().formulation


def test_bad_config_raises(plant):
    for kw in (dict(formulation="x"), dict(contact_mode="x"), dict(joint_limit_mode="x"),
               dict(num_generators=2), dict(solver="nope"),
               dict(joint_damper_safety_distance=1.0)):
        with pytest.raises(ValueError):
            make_pre_qp(plant, PreImpactQpConfig(**kw))
    with pytest.raises(ValueError, match="control_period"):
        make_pre_qp(plant, control_period=0.0)


# --------------------------------------------------------------------------------------
# Self-collision avoidance
# --------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def scene():
    builder = DiagramBuilder()
    plant, sg = AddMultibodyPlantSceneGraph(builder, 0.001)
    make_parser(plant).AddModelsFromUrl(HRP4_URL)
    plant.Finalize()
    diagram = builder.Build()
    return plant, sg, diagram


ARM = dict(R_SHOULDER_P=-1.14, R_SHOULDER_R=0.16, R_SHOULDER_Y=1.36, R_ELBOW_P=-1.82)
ARM_JOINTS = list(ARM)


def test_self_collision_distance_jacobian_fd(scene):
    plant, sg, diagram = scene
    dctx = diagram.CreateDefaultContext()
    ctx = plant.GetMyMutableContextFromRoot(dctx)
    pairs = geometry_pairs_by_name(sg.model_inspector(), [("r_wrist_hand", "torso_torso"),
                                                          ("hrp4::r_wrist_hand",
                                                           "body_pelvis")])
    qp = make_pre_qp(plant)
    q = plant.GetDefaultPositions().copy()
    set_joints(plant, q, ARM)
    plant.SetPositions(ctx, q)
    rng = np.random.default_rng(1)
    v = rng.normal(size=plant.num_velocities())
    plant.SetVelocities(ctx, v)
    qo = plant.get_geometry_query_input_port().Eval(ctx)
    d, J, _ = qp.signed_distance_terms(ctx, qo, pairs)
    assert 0.0 < d[0] < 0.05
    eps = 1e-6
    dd = []
    for s in (1, -1):
        q2 = q + s * eps * plant.MapVelocityToQDot(ctx, v)
        q2[:4] /= np.linalg.norm(q2[:4])
        plant.SetPositions(ctx, q2)
        dd.append(qp.signed_distance_terms(
            ctx, plant.get_geometry_query_input_port().Eval(ctx), pairs)[0])
    fd = (dd[0] - dd[1]) / (2 * eps)
    np.testing.assert_allclose(fd, J @ v, rtol=1e-5, atol=1e-7)
    with pytest.raises(ValueError):
        geometry_pairs_by_name(sg.model_inspector(), [("r_wrist_hand", "no_such_geometry")])


def test_self_collision_damper(scene):
    """The right hand near the torso, moving toward it, a posture task pushing it in:
    with the pair the damper holds; without it the hand would approach faster."""
    plant, sg, diagram = scene
    dctx = diagram.CreateDefaultContext()
    ctx = plant.GetMyMutableContextFromRoot(dctx)
    tipping_state(plant, ctx, joints=ARM)
    pairs = geometry_pairs_by_name(sg.model_inspector(), [("r_wrist_hand", "torso_torso")])
    qp = make_pre_qp(plant, PreImpactQpConfig(self_collision_damping=0.1))
    qo = plant.get_geometry_query_input_port().Eval(ctx)
    d0, J0, _ = qp.signed_distance_terms(ctx, qo, pairs)
    # arm joint velocity and posture target along the direction that closes the gap
    iv = [plant.GetJointByName(n).velocity_start() for n in ARM_JOINTS]
    iq = [plant.GetJointByName(n).position_start() for n in ARM_JOINTS]
    g = J0[0, iv]
    dirn = -g / np.linalg.norm(g)
    v = plant.GetVelocities(ctx)
    v[iv] += 0.3 * dirn
    plant.SetVelocities(ctx, v)
    q = plant.GetPositions(ctx)
    post = {n: float(q[i] + 1.0 * dirn[k]) for k, (n, i) in enumerate(zip(ARM_JOINTS, iq))}
    tasks = [PostureTask(post, weight=100.0, kp=400.0)]
    qo = plant.get_geometry_query_input_port().Eval(ctx)
    d, J, b = qp.signed_distance_terms(ctx, qo, pairs)
    cfg = qp.config
    di, ds, xi, dT = (cfg.self_collision_interaction_distance,
                      cfg.self_collision_safety_distance, 0.1, DT)
    bound = -xi * (d[0] - ds) / (di - ds)
    ddot = float(J[0] @ v)

    def next_ddot(sol):
        return ddot + dT * float(J[0] @ sol.qdd + b[0])

    with_pairs = qp.solve(ctx, contact_points(), tasks, self_collision_pairs=pairs,
                          query_object=qo)
    assert with_pairs.success, with_pairs.status
    np.testing.assert_allclose(with_pairs.self_collision_distances, d)
    assert next_ddot(with_pairs) >= bound - 1e-6
    without = qp.solve(ctx, contact_points(), tasks)
    assert without.success
    assert next_ddot(without) < bound - 1e-3  # the damper was needed
    assert qp.num_builds == 2  # pairs change the structure
    # released right-arm joints (that chain touched): the pair's damper, which they move,
    # is off; released left-arm joints leave it on
    left = [plant.GetJointByName("L" + n[1:]).velocity_start() for n in ARM_JOINTS]
    kept = qp.solve(ctx, contact_points(), tasks, self_collision_pairs=pairs,
                    query_object=qo, released_velocities=left)
    assert kept.success and next_ddot(kept) >= bound - 1e-6
    dropped = qp.solve(ctx, contact_points(), tasks, self_collision_pairs=pairs,
                       query_object=qo, released_velocities=iv)
    assert dropped.success and next_ddot(dropped) < bound - 1e-3
    # automatic damping: feasible at entry, too
    auto = make_pre_qp(plant, PreImpactQpConfig()).solve(
        ctx, contact_points(), tasks, self_collision_pairs=pairs, query_object=qo)
    assert auto.success, auto.status


def test_torque_limits_bind(plant, falling):
    """With the effort limits scaled down the tasks saturate some actuators; the torque
    box holds exactly and the equation of motion still balances."""
    pts = contact_points()
    tasks = fall_tasks(plant, falling)
    effort = plant.GetEffortUpperLimits()
    for formulation in ("eliminated", "tau"):
        cfg = PreImpactQpConfig(formulation=formulation, torque_limit_scale=0.15)
        sol = make_pre_qp(plant, cfg, tasks).solve(falling, pts)
        assert sol.success, sol.status
        ratio = np.abs(sol.tau) / (0.15 * effort)
        assert ratio.max() <= 1 + 1e-6
        assert ratio.max() > 1 - 1e-6  # at least one actuator at its limit
        assert eom_residual(plant, falling, sol, pts) < 1e-6


def test_auto_formulation(plant):
    qp = make_pre_qp(plant)
    assert qp.formulation == ("eliminated" if qp.solver_name == "daqp" else "tau")
    if "clarabel" in available_solvers():
        assert make_pre_qp(plant, PreImpactQpConfig(solver="clarabel")).formulation == "tau"
    assert make_pre_qp(plant, PreImpactQpConfig(formulation="eliminated")).formulation \
        == "eliminated"
