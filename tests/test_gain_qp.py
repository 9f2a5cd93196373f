"""Tests of fall_diagram.gain_qp (the post-impact adaptive-gains QP), no Simulator.

Every test runs on a small floating-base biped written inline below; the HRP-4 variants
run when the project's model (models/hrp4/hrp4.urdf + models/package.xml) exists.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed
from pydrake.math import RigidTransform
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import JacobianWrtVariable, JointActuatorIndex
from pydrake.solvers import MathematicalProgram, Solve

from fall_diagram.gain_qp import (
    ContactPoint,
    GainQp,
    GainQpConfig,
    available_solvers,
    friction_cone_generators,
)
from fall_diagram.qp_core import contact_rotation, resolve_frame

REPO = Path(__file__).resolve().parents[1]
HRP4_URDF = REPO / "models" / "hrp4" / "hrp4.urdf"
HRP4_PACKAGE = REPO / "models" / "package.xml"
HRP4_URL = "package://fall_diagram_models/hrp4/hrp4.urdf"
HRP4_LEGS = [f"{s}_{j}" for s in "RL"
             for j in ("HIP_Y", "HIP_R", "HIP_P", "KNEE_P", "ANKLE_P", "ANKLE_R")]

# --------------------------------------------------------------------------------------
# The small test model: box torso on a floating base, two 3-joint (pitch) legs with box
# feet, one arm joint (actuated, not selected, damped); actuator order != velocity order.
# --------------------------------------------------------------------------------------

LEG_JOINTS = ["r_hip", "r_knee", "r_ankle", "l_hip", "l_knee", "l_ankle"]
FOOT_X = (-0.07, 0.13)  # sole corners in the foot frame (the sole is at z = -0.05)
FOOT_Y = (-0.05, 0.05)




DT = 0.005  # the control period of these tests (s): Delta T of eq. (11)


def make_gain_qp(plant, config=None, selected=None, **kw) -> GainQp:
    return GainQp(plant, config, control_period=DT, selected_joints=selected, **kw)


def HardCfg(**kw) -> GainQpConfig:
    """The paper's hard eq. (11) (no slack): these tests check its constraint semantics,
    with Clarabel unless a test names its solver (an interior-point method: DAQP, the
    "auto" choice, cycles on the reduced formulation of some of these hand-built states,
    docs/performance.md)."""
    kw.setdefault("contact_velocity_slack_weight", None)
    kw.setdefault("solver", "clarabel")
    return GainQpConfig(**kw)

def _leg(side: str, y: float, effort: float) -> str:
    return f"""
  <link name="{side}_thigh"><inertial><origin xyz="0 0 -0.175"/><mass value="3"/>
    <inertia ixx="0.03" iyy="0.03" izz="0.005" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="{side}_shin"><inertial><origin xyz="0 0 -0.175"/><mass value="2"/>
    <inertia ixx="0.02" iyy="0.02" izz="0.003" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="{side}_foot"><inertial><origin xyz="0.03 0 -0.025"/><mass value="1"/>
    <inertia ixx="0.001" iyy="0.004" izz="0.004" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="{side}_hip" type="revolute"><parent link="torso"/><child link="{side}_thigh"/>
    <origin xyz="0 {y} -0.2"/><axis xyz="0 1 0"/>
    <limit effort="{effort}" lower="-2" upper="1" velocity="10"/></joint>
  <joint name="{side}_knee" type="revolute"><parent link="{side}_thigh"/>
    <child link="{side}_shin"/><origin xyz="0 0 -0.35"/><axis xyz="0 1 0"/>
    <limit effort="{effort}" lower="0" upper="2.5" velocity="10"/></joint>
  <joint name="{side}_ankle" type="revolute"><parent link="{side}_shin"/>
    <child link="{side}_foot"/><origin xyz="0 0 -0.35"/><axis xyz="0 1 0"/>
    <limit effort="{effort}" lower="-1" upper="1" velocity="10"/></joint>"""


def _transmission(joint: str, rotor_inertia: float) -> str:
    return f"""
  <transmission type="SimpleTransmission" name="{joint}_tr">
    <actuator name="{joint}"><drake:rotor_inertia value="{rotor_inertia}"/></actuator>
    <joint name="{joint}"/><mechanicalReduction>1</mechanicalReduction></transmission>"""


def test_model_urdf(leg_effort: float = 200.0) -> str:
    """URDF text of the small biped (13 velocities, 7 actuators)."""
    s = f"""<?xml version="1.0"?>
<robot name="biped" xmlns:drake="http://drake.mit.edu">
  <link name="torso"><inertial><origin xyz="0 0 0"/><mass value="10"/>
    <inertia ixx="0.2" iyy="0.2" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="arm"><inertial><origin xyz="0 0 -0.2"/><mass value="1.5"/>
    <inertia ixx="0.01" iyy="0.01" izz="0.001" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="arm" type="revolute"><parent link="torso"/><child link="arm"/>
    <origin xyz="0 0.2 0.15"/><axis xyz="0 1 0"/>
    <limit effort="50" lower="-3" upper="3" velocity="10"/><dynamics damping="0.5"/></joint>
  {_leg("r", -0.1, leg_effort)}{_leg("l", 0.1, leg_effort)}"""
    for j in LEG_JOINTS:
        s += _transmission(j, 0.05)
    s += _transmission("arm", 0.0)
    return s + "\n</robot>\n"


test_model_urdf.__test__ = False  # not a test, a helper


def make_test_plant(leg_effort: float = 200.0) -> MultibodyPlant:
    plant = MultibodyPlant(0.0)
    Parser(plant).AddModelsFromString(test_model_urdf(leg_effort), "urdf")
    plant.Finalize()
    return plant


@dataclasses.dataclass
class Case:
    """A hand-built contact state: plant, context and the inputs of GainQp.solve()."""

    plant: MultibodyPlant
    ctx: object
    points: list
    selected: list
    q_ref: np.ndarray
    v_ref: np.ndarray
    q_posture: np.ndarray


def actuated_qv(plant, ctx):
    acts = [plant.get_joint_actuator(JointActuatorIndex(i)).joint()
            for i in range(plant.num_actuators())]
    q, v = plant.GetPositions(ctx), plant.GetVelocities(ctx)
    return (np.array([q[j.position_start()] for j in acts]),
            np.array([v[j.velocity_start()] for j in acts]))


def stacked_point_jacobian(plant, ctx, points):
    W = plant.world_frame()
    rows = []
    for c in points:
        frame = (plant.GetBodyByName(c.body_name).body_frame() if plant.HasBodyNamed(
            c.body_name) else plant.GetFrameByName(c.body_name))
        rows.append(plant.CalcJacobianTranslationalVelocity(
            ctx, JacobianWrtVariable.kV, frame, np.asarray(c.p_BC, float), W, W))
    return np.vstack(rows)


def _set_velocity_feet_fixed(plant, ctx, points, v_des, residual=0.0, seed=0):
    """v = v_des projected on the null space of the contact points (feet at rest), plus a
    small random residual contact velocity."""
    J = stacked_point_jacobian(plant, ctx, points)
    v = v_des - np.linalg.pinv(J) @ (J @ v_des)
    if residual:
        v += residual * np.random.default_rng(seed).normal(size=v.shape)
    plant.SetVelocities(ctx, v)


def biped_case(plant=None, moving=True, seed=0, knee=0.6) -> Case:
    plant = plant or make_test_plant()
    ctx = plant.CreateDefaultContext()
    th = knee / 2
    for s in "rl":
        plant.GetJointByName(f"{s}_hip").set_angle(ctx, -th)
        plant.GetJointByName(f"{s}_knee").set_angle(ctx, knee)
        plant.GetJointByName(f"{s}_ankle").set_angle(ctx, -th)
    plant.GetJointByName("arm").set_angle(ctx, 0.3)
    z = 0.2 + 2 * 0.35 * math.cos(th) + 0.05  # soles at z = 0
    plant.SetFreeBodyPose(ctx, plant.GetBodyByName("torso"), RigidTransform([0, 0, z]))
    points = [ContactPoint(f"{s}_foot", [x, y, -0.05]) for s in "rl" for x in FOOT_X
              for y in FOOT_Y]
    if moving:
        rng = np.random.default_rng(seed)
        v_des = rng.normal(scale=0.8, size=plant.num_velocities())
        v_des[:6] = [0.0, 0.1, 0.0, 0.1, 0.0, -1.2]  # [w_WB; v_WB]: falling torso
        _set_velocity_feet_fixed(plant, ctx, points, v_des, residual=0.002, seed=seed)
    qa, va = actuated_qv(plant, ctx)
    q_ref = qa - 0.02 * va  # the configuration "just before" (the joints are flexing)
    return Case(plant, ctx, points, list(LEG_JOINTS), q_ref, np.zeros_like(qa), q_ref.copy())


def hrp4_plant():
    if not (HRP4_URDF.exists() and HRP4_PACKAGE.exists()):
        pytest.skip("the project's HRP-4 model (models/hrp4/hrp4.urdf) is not there yet")
    plant = MultibodyPlant(0.0)
    parser = Parser(plant)
    parser.package_map().AddPackageXml(str(HRP4_PACKAGE))
    parser.AddModels(url=HRP4_URL)
    plant.Finalize()
    return plant


def hrp4_case(plant, moving=True, seed=0) -> Case:
    """Both soles flat on z = 0 (8 corner points of the 0.18 x 0.1 m soles), knees bent."""
    ctx = plant.CreateDefaultContext()
    for s in "RL":
        plant.GetJointByName(f"{s}_HIP_P").set_angle(ctx, -0.45)
        plant.GetJointByName(f"{s}_KNEE_P").set_angle(ctx, 0.9)
        plant.GetJointByName(f"{s}_ANKLE_P").set_angle(ctx, -0.45)
        plant.GetJointByName(f"{s}_ELBOW_P").set_angle(ctx, -0.5)
    plant.GetJointByName("R_SHOULDER_R").set_angle(ctx, -0.2)
    plant.GetJointByName("L_SHOULDER_R").set_angle(ctx, 0.2)
    body = plant.GetBodyByName("body")
    plant.SetFreeBodyPose(ctx, body, RigidTransform())
    W = plant.world_frame()
    X_WS = plant.CalcRelativeTransform(ctx, W, plant.GetFrameByName("r_sole"))
    plant.SetFreeBodyPose(ctx, body, RigidTransform([0, 0, -X_WS.translation()[2]]))
    points = [ContactPoint(f, [x, y, 0.0]) for f in ("r_sole", "l_sole")
              for x in (-0.09, 0.09) for y in (-0.05, 0.05)]
    if moving:
        rng = np.random.default_rng(seed)
        v_des = rng.normal(scale=0.5, size=plant.num_velocities())
        v_des[:6] = [0.0, 0.05, 0.0, 0.05, 0.0, -1.5]
        _set_velocity_feet_fixed(plant, ctx, points, v_des, residual=0.002, seed=seed)
    qa, va = actuated_qv(plant, ctx)
    q_ref = qa - 0.02 * va
    return Case(plant, ctx, points, list(HRP4_LEGS), q_ref, np.zeros_like(qa), q_ref.copy())


# --------------------------------------------------------------------------------------
# Independent checks (recomputed from the plant, not from GainQp's internals)
# --------------------------------------------------------------------------------------


def dynamics(plant, ctx):
    H = plant.CalcMassMatrix(ctx)
    C = plant.CalcBiasTerm(ctx) - plant.CalcGravityGeneralizedForces(ctx)
    v = plant.GetVelocities(ctx)
    for name in ("arm",):  # the test model's damped joint
        if plant.HasJointNamed(name):
            j = plant.GetJointByName(name)
            C[j.velocity_start()] += j.GetDampingVector(ctx)[0] * v[j.velocity_start()]
    return H, C


def check_solution(case: Case, qp: GainQp, sol, rtol=1e-6):
    plant, ctx = case.plant, case.ctx
    assert sol.success, sol.status
    H, C = dynamics(plant, ctx)
    J = stacked_point_jacobian(plant, ctx, case.points)
    f = sol.contact_forces_W.reshape(-1)
    # contact forces are G lambda with the generators of each point (the first tangent
    # along the point's body's x axis with tangents "body", the world's with "world")
    cfg = qp.config

    def tangent(c):
        if cfg.contact_tangents == "world":
            return None
        return resolve_frame(plant, c.body_name).CalcRotationMatrixInWorld(ctx).matrix()[:, 0]

    G = [friction_cone_generators(c.normal_W, cfg.friction_coefficient,
                                  cfg.num_generators, tangent(c)) for c in case.points]
    lam = sol.lambda_.reshape(len(case.points), cfg.num_generators)
    f2 = np.concatenate([G[i] @ lam[i] for i in range(len(case.points))])
    np.testing.assert_allclose(f, f2, atol=1e-9 * (1 + np.abs(f).max()))
    gen = H @ sol.qdd + C - J.T @ f  # = S^T tau
    # row-wise scale of the terms of the equation of motion
    scale = 1.0 + np.abs(H @ sol.qdd) + np.abs(C) + np.abs(J.T @ f)
    acts = [plant.get_joint_actuator(JointActuatorIndex(i)) for i in range(plant.num_actuators())]
    act_v = np.array([a.joint().velocity_start() for a in acts])
    effort = np.array([a.effort_limit() for a in acts])
    floating = np.setdiff1d(np.arange(plant.num_velocities()), act_v)
    # unactuated (floating-base) rows: zero generalized force
    assert np.all(np.abs(gen[floating]) <= rtol * scale[floating]), gen[floating]
    # selected rows (15): H_S qdd + C_S - (J^T G)_S lambda = diag(e) K + diag(edot) B
    names = [a.joint().name() for a in acts]
    iS = np.array([names.index(n) for n in case.selected])
    qa, va = actuated_qv(plant, ctx)
    e = case.q_ref - qa
    ed = case.v_ref - va
    tau_S = e[iS] * sol.K_S + ed[iS] * sol.B_S
    np.testing.assert_allclose(sol.tau_S, tau_S, rtol=1e-12, atol=1e-9)
    res_S = gen[act_v[iS]] - tau_S
    assert np.all(np.abs(res_S) <= rtol * scale[act_v[iS]]), res_S
    # predicted torques = the equation of motion on every actuated row
    assert np.all(np.abs(gen[act_v] - sol.tau) <= 1e-6 * scale[act_v])
    # torque limits (12), (15), and the bounds (13)
    tol = 1e-6 * (1 + effort)
    assert np.all(np.abs(sol.tau) <= effort + tol), (sol.tau, effort)
    assert np.all(sol.K_S >= -1e-6 * (1 + np.abs(sol.K_S).max()))
    assert np.all(sol.B_S >= -1e-6 * (1 + np.abs(sol.B_S).max()))
    assert np.all(sol.lambda_ >= -1e-6 * (1 + np.abs(sol.lambda_).max()))
    return H, C, J, f


def check_contact_velocity(case, qp, sol):
    """Eq. (11) in the configured mode."""
    plant, ctx, cfg = case.plant, case.ctx, qp.config
    W = plant.world_frame()
    v = plant.GetVelocities(ctx)
    dT = DT
    tol = 1e-6 + 1e-7 * np.abs(sol.qdd).max() * dT
    if cfg.contact_velocity_mode == "body":
        bodies = list(dict.fromkeys(c.body_name for c in case.points))
        for b in bodies:
            frame = plant.GetBodyByName(b).body_frame() if plant.HasBodyNamed(b) \
                else plant.GetFrameByName(b)
            P = np.mean([c.p_BC for c in case.points if c.body_name == b], axis=0)
            Jb = plant.CalcJacobianSpatialVelocity(ctx, JacobianWrtVariable.kV, frame, P, W, W)
            ab = plant.CalcBiasSpatialAcceleration(ctx, JacobianWrtVariable.kV, frame, P, W,
                                                   W).get_coeffs()
            v_next = Jb @ v + dT * (Jb @ sol.qdd + ab)
            if cfg.contact_tangents == "body":
                # the box in the body's contact frame (t1 along its x axis, n last)
                n = np.mean([c.normal_W for c in case.points if c.body_name == b], axis=0)
                R = contact_rotation(n, frame.CalcRotationMatrixInWorld(ctx).matrix()[:, 0])
                v_next = np.concatenate([R @ v_next[:3], R @ v_next[3:]])
            assert np.all(np.abs(v_next[:3]) <= cfg.contact_angular_velocity_bound + tol)
            assert np.all(np.abs(v_next[3:]) <= cfg.contact_velocity_bound + tol)
    else:
        for c in case.points:
            frame = plant.GetBodyByName(c.body_name).body_frame()
            p = np.asarray(c.p_BC, float)
            Jp = plant.CalcJacobianTranslationalVelocity(ctx, JacobianWrtVariable.kV, frame,
                                                         p, W, W)
            a = plant.CalcBiasTranslationalAcceleration(ctx, JacobianWrtVariable.kV, frame,
                                                        p, W, W).ravel()
            v_next = Jp @ v + dT * (Jp @ sol.qdd + a)
            if cfg.contact_velocity_mode == "normal":
                v_next = np.array([np.dot(c.normal_W, v_next)])
            elif cfg.contact_tangents == "body":
                v_next = contact_rotation(
                    c.normal_W, frame.CalcRotationMatrixInWorld(ctx).matrix()[:, 0]) @ v_next
            assert np.all(np.abs(v_next) <= cfg.contact_velocity_bound + tol), v_next


def static_stance_inputs(case: Case, K_nominal: float):
    """q_ref = q + tau_static / K_nominal, tau_static from a static inverse dynamics
    (min ||lambda||^2 subject to the floating-base rows at v = 0)."""
    plant, ctx = case.plant, case.ctx
    H, C = dynamics(plant, ctx)
    J = stacked_point_jacobian(plant, ctx, case.points)
    G = friction_cone_generators([0, 0, 1], 0.7, 4)
    JtG = np.hstack([J[3 * i:3 * i + 3].T @ G for i in range(len(case.points))])
    acts = [plant.get_joint_actuator(JointActuatorIndex(i)) for i in range(plant.num_actuators())]
    act_v = np.array([a.joint().velocity_start() for a in acts])
    floating = np.setdiff1d(np.arange(plant.num_velocities()), act_v)
    prog = MathematicalProgram()
    lam = prog.NewContinuousVariables(JtG.shape[1])
    prog.AddLinearEqualityConstraint(JtG[floating], C[floating], lam)
    prog.AddBoundingBoxConstraint(0, np.inf, lam)
    prog.AddQuadraticCost(np.eye(len(lam)), np.zeros(len(lam)), lam)
    res = Solve(prog)
    assert res.is_success()
    tau_static = (C - JtG @ res.GetSolution(lam))[act_v]
    qa, _ = actuated_qv(plant, ctx)
    q_ref = qa + tau_static / K_nominal
    return q_ref, tau_static


SOLVER_FORMULATIONS = [("clarabel", "full"), ("clarabel", "reduced"), ("daqp", "full"),
                       ("daqp", "reduced"), ("osqp", "reduced")]


def _require(solver):
    if solver not in available_solvers():
        pytest.skip(f"solver {solver} not available in this drake")


# --------------------------------------------------------------------------------------
# Tests
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("solver,formulation", SOLVER_FORMULATIONS)
def test_moving_contact_state_satisfies_equations(solver, formulation):
    _require(solver)
    case = biped_case()
    qp = make_gain_qp(case.plant, HardCfg(solver=solver, formulation=formulation),
                case.selected)
    sol = qp.solve(case.ctx, case.points, case.q_ref, case.v_ref, case.q_posture)
    check_solution(case, qp, sol)
    check_contact_velocity(case, qp, sol)
    assert sol.K_S.shape == (6,) and sol.B_S.shape == (6,) and sol.tau.shape == (7,)
    assert sol.contact_forces_W.shape == (8, 3)
    assert np.isfinite(sol.cost)
    assert 0 < sol.solve_time <= sol.total_time and 0 < sol.update_time <= sol.total_time
    # the legs are flexing under a falling torso: the QP needs damping somewhere
    assert sol.B_S.max() > 1.0


def test_solvers_and_formulations_agree():
    case = biped_case(seed=3)
    ref = None
    for solver, formulation in SOLVER_FORMULATIONS:
        if solver not in available_solvers():
            continue
        qp = make_gain_qp(case.plant, HardCfg(solver=solver, formulation=formulation),
                    case.selected)
        sol = qp.solve(case.ctx, case.points, case.q_ref, case.v_ref, case.q_posture)
        assert sol.success, (solver, formulation, sol.status)
        if ref is None:
            ref = sol
            continue
        # same optimal cost (the minimiser need not be unique: the two feet on the ground
        # close a kinematic loop, torque can move between parallel joints at ~no cost)
        assert abs(sol.cost - ref.cost) <= 1e-4 * (1 + abs(ref.cost)), (solver, formulation)


@pytest.mark.parametrize("mode", ["body", "3d", "normal"])
def test_contact_velocity_modes(mode):
    case = biped_case(seed=1)
    qp = make_gain_qp(case.plant, HardCfg(contact_velocity_mode=mode), case.selected)
    sol = qp.solve(case.ctx, case.points, case.q_ref, case.v_ref, case.q_posture)
    check_solution(case, qp, sol)
    check_contact_velocity(case, qp, sol)


@pytest.mark.parametrize("formulation", ["full", "reduced"])
def test_static_stance_forces_sum_to_weight(formulation):
    case = biped_case(moving=False)
    K_nom = 300.0
    q_ref, tau_static = static_stance_inputs(case, K_nom)
    qa, _ = actuated_qv(case.plant, case.ctx)
    com = case.plant.CalcCenterOfMassPositionInWorld(case.ctx)
    cfg = HardCfg(formulation=formulation, gain_weight=1e-9, lambda_weight=1e-9,
                  com_weight=1.0, com_kp=10.0)
    qp = make_gain_qp(case.plant, cfg, case.selected)
    case.q_ref = q_ref
    sol = qp.solve(case.ctx, case.points, q_ref, np.zeros_like(qa), qa, com_target=com)
    check_solution(case, qp, sol)
    mg = case.plant.CalcTotalMass(case.ctx) * 9.81
    assert abs(sol.contact_forces_W[:, 2].sum() - mg) <= 1e-3 * mg
    np.testing.assert_allclose(sol.contact_forces_W[:, :2].sum(axis=0), 0, atol=1e-3 * mg)
    # the posture task holds the joints (the floating base can still pitch a little
    # within the contact-velocity bounds of eq. (11): nothing in the cost sees it)
    qdd_joints = sol.qdd[qp.act_v]
    assert np.abs(qdd_joints).max() < 1e-2
    # the gravity torques of the legs come from K (v = 0: B has no effect and goes to 0);
    # they need not equal tau_static: with both feet down, internal forces of the closed
    # loop redistribute them
    assert np.abs(sol.tau_S).max() > 0.5 * np.abs(tau_static[:6]).max()
    assert sol.K_S.max() > 50
    assert sol.B_S.max() < 1.0  # only the (tiny) regularisation sees B here


def test_overdamping_and_gain_upper_bounds():
    case = biped_case(moving=False)
    q_ref, tau_static = static_stance_inputs(case, 300.0)
    qa, _ = actuated_qv(case.plant, case.ctx)
    case.q_ref = q_ref
    # Without bounds the stance needs K around 300: k_max = 200 must be active.
    cfg = HardCfg(overdamping_ratio=0.1, k_max=200.0, b_max=1000.0,
                       gain_weight=1e-9)
    qp = make_gain_qp(case.plant, cfg, case.selected)
    sol = qp.solve(case.ctx, case.points, q_ref, np.zeros_like(qa), qa)
    check_solution(case, qp, sol)
    assert np.all(sol.K_S <= 200.0 + 1e-6)
    assert sol.K_S.max() > 199.0  # the bound is active
    assert np.all(sol.B_S >= 0.1 * sol.K_S - 1e-6)
    assert sol.B_S.max() >= 0.1 * 199.0 - 1e-6
    # moving state: B >= c K too
    mc = biped_case(seed=2)
    cfg = HardCfg(overdamping_ratio=0.5, k_max=2000.0, b_max=2000.0)
    qp = make_gain_qp(mc.plant, cfg, mc.selected)
    sol = qp.solve(mc.ctx, mc.points, mc.q_ref, mc.v_ref, mc.q_posture)
    check_solution(mc, qp, sol)
    assert np.all(sol.B_S >= 0.5 * sol.K_S - 1e-6)
    assert np.all(sol.K_S <= 2000 + 1e-6) and np.all(sol.B_S <= 2000 + 1e-6)


@pytest.mark.parametrize("formulation", ["full", "reduced"])
def test_program_cached_and_updated_in_place(formulation):
    case = biped_case(seed=4)
    cfg = HardCfg(formulation=formulation)
    qp = make_gain_qp(case.plant, cfg, case.selected)
    s1 = qp.solve(case.ctx, case.points, case.q_ref, case.v_ref, case.q_posture)
    assert s1.success and s1.program_built and qp.num_builds == 1
    prog1 = qp.last_program.prog
    # a different state, same contact configuration: no rebuild, same program object
    other = biped_case(case.plant, seed=5)
    s2 = qp.solve(other.ctx, other.points, other.q_ref, other.v_ref, other.q_posture)
    assert s2.success and not s2.program_built and qp.num_builds == 1
    assert qp.last_program.prog is prog1 and s2.program_id == s1.program_id
    # ...and the in-place update gives what a freshly built program gives
    fresh = make_gain_qp(other.plant, cfg, other.selected).solve(
        other.ctx, other.points, other.q_ref, other.v_ref, other.q_posture)
    np.testing.assert_allclose(s2.qdd, fresh.qdd, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(s2.tau_S, fresh.tau_S, rtol=1e-5, atol=1e-5)
    assert not np.allclose(s1.tau_S, s2.tau_S)  # the update really changed the problem
    # a new contact configuration (only the right foot): rebuilt
    right = [c for c in case.points if c.body_name == "r_foot"]
    s3 = qp.solve(case.ctx, right, case.q_ref, case.v_ref, case.q_posture)
    assert s3.program_built and qp.num_builds == 2 and s3.program_id != s1.program_id
    assert qp.last_program.prog is not prog1
    # back to the first configuration: taken from the cache
    s4 = qp.solve(case.ctx, case.points, case.q_ref, case.v_ref, case.q_posture)
    assert not s4.program_built and qp.num_builds == 2 and qp.last_program.prog is prog1
    # a changed normal is a coefficient update, not a new program
    tilted = [dataclasses.replace(c, normal_W=[0.1, 0.0, 1.0]) for c in case.points]
    s5 = qp.solve(case.ctx, tilted, case.q_ref, case.v_ref, case.q_posture)
    assert not s5.program_built and qp.num_builds == 2
    assert not np.allclose(s5.contact_forces_W, s4.contact_forces_W)


def test_nan_inputs_fail_without_exception():
    case = biped_case()
    qp = make_gain_qp(case.plant, HardCfg(), case.selected)
    bad = case.q_ref.copy()
    bad[2] = np.nan
    sol = qp.solve(case.ctx, case.points, bad, case.v_ref, case.q_posture)
    assert not sol.success and sol.status == "nan_input" and sol.K_S is None
    sol = qp.solve(case.ctx, case.points, case.q_ref, case.v_ref, case.q_posture,
                   com_target=[0, np.inf, 0])
    assert not sol.success and sol.status == "nan_input"
    pts = list(case.points)
    pts[0] = ContactPoint(pts[0].body_name, [np.nan, 0, 0])
    assert qp.solve(case.ctx, pts, case.q_ref, case.v_ref, case.q_posture).status == \
        "nan_input"
    # wrong sizes / unknown bodies: failure, no exception
    assert not qp.solve(case.ctx, case.points, case.q_ref[:3], case.v_ref,
                        case.q_posture).success
    assert qp.solve(case.ctx, [ContactPoint("no_such_body")], case.q_ref, case.v_ref,
                    case.q_posture).status.startswith("bad_input")
    # NaN in the plant state (Drake's SetVelocities refuses NaN: write the state directly)
    case.ctx.get_mutable_continuous_state_vector().SetAtIndex(
        case.plant.num_positions() + 3, np.nan)
    sol = qp.solve(case.ctx, case.points, case.q_ref, case.v_ref, case.q_posture)
    assert not sol.success and sol.status == "nan_input"
    # still works afterwards
    ok = biped_case(case.plant)
    assert qp.solve(ok.ctx, ok.points, ok.q_ref, ok.v_ref, ok.q_posture).success


@pytest.mark.parametrize("solver", ["clarabel", "osqp", "daqp"])
def test_infeasible_contact_velocity_fails_without_exception(solver):
    _require(solver)
    plant = make_test_plant()
    case = biped_case(plant, moving=False)
    v = np.zeros(plant.num_velocities())
    v[3:6] = [0.5, 0.0, -2.0]  # whole robot, feet included, moving at 2 m/s
    plant.SetVelocities(case.ctx, v)
    cfg = HardCfg(solver=solver, contact_velocity_bound=0.0, qdd_bound=1.0)
    qp = make_gain_qp(plant, cfg, case.selected)
    sol = qp.solve(case.ctx, case.points, case.q_ref, case.v_ref, case.q_posture)
    assert not sol.success
    assert isinstance(sol.status, str) and sol.status and sol.status != "solved"
    assert sol.K_S is None and sol.qdd is None


@pytest.mark.parametrize("formulation", ["full", "reduced"])
def test_torque_limits_that_cannot_hold_gravity_fail(formulation):
    plant = make_test_plant(leg_effort=1.0)
    case = biped_case(plant, moving=False)
    q_ref, _ = static_stance_inputs(case, 300.0)
    qa, _ = actuated_qv(plant, case.ctx)
    cfg = HardCfg(formulation=formulation, qdd_bound=0.5)
    qp = make_gain_qp(plant, cfg, case.selected)
    sol = qp.solve(case.ctx, case.points, q_ref, np.zeros_like(qa), qa)
    assert not sol.success
    assert sol.status in ("infeasible", "dual_infeasible", "inaccurate") or \
        sol.status.startswith("solver_specific_error"), sol.status
    # with the generous default qdd box the same robot may collapse: feasible
    sol = make_gain_qp(plant, HardCfg(formulation=formulation), case.selected).solve(
        case.ctx, case.points, q_ref, np.zeros_like(qa), qa)
    assert sol.success
    assert np.all(np.abs(sol.tau[:6]) <= 1.0 + 1e-6)


def _two_ticks(a, b, **config):
    """A gain QP with `config` solved at case a, then at case b (the second tick sees the
    first's gains as the previous ones): (its solution at a, its solution at b), both
    successful, b's satisfying the QP's equations."""
    qp = make_gain_qp(a.plant, HardCfg(**config), a.selected)
    sa = qp.solve(a.ctx, a.points, a.q_ref, a.v_ref, a.q_posture)
    sb = qp.solve(b.ctx, b.points, b.q_ref, b.v_ref, b.q_posture)
    assert sa.success and sb.success
    check_solution(b, qp, sb)
    return sa, sb


def test_gain_rate_term_pulls_towards_previous_gains():
    a = biped_case(seed=6)
    b = biped_case(a.plant, seed=7)
    free = make_gain_qp(a.plant, HardCfg(), a.selected)
    # the term measures each gain over its bound: 1e3 makes a 10 % change of a gain cost 10
    sa, sb = _two_ticks(a, b, gain_rate_weight=1e3)
    fb = free.solve(b.ctx, b.points, b.q_ref, b.v_ref, b.q_posture)
    assert fb.success
    d_sticky = np.abs(sb.B_S - sa.B_S).sum() + np.abs(sb.K_S - sa.K_S).sum()
    d_free = np.abs(fb.B_S - sa.B_S).sum() + np.abs(fb.K_S - sa.K_S).sum()
    assert d_sticky < 0.5 * d_free


@pytest.mark.parametrize("formulation", ["full", "reduced"])
def test_torque_jump_term_keeps_the_torque_the_held_gains_give(formulation):
    """`torque_jump_weight` charges ((K - K_prev) e + (B - B_prev) edot) / tau_max at the
    tick's errors: heavy, the second tick's selected torques stay near what the first
    tick's gains give at the second tick's errors (a quarter of the jump without the term
    here: the equation of motion and the contact rows hold the rest), while the gains
    may still move along K e + B edot = const."""
    a = biped_case(seed=6)
    b = biped_case(a.plant, seed=7)
    plant = a.plant
    acts = [plant.get_joint_actuator(JointActuatorIndex(i)) for i in range(plant.num_actuators())]
    names = [x.joint().name() for x in acts]
    iS = np.array([names.index(n) for n in b.selected])
    qa, va = actuated_qv(plant, b.ctx)
    e, ed = (b.q_ref - qa)[iS], (b.v_ref - va)[iS]

    def jump(**kw):
        sa, sb = _two_ticks(a, b, formulation=formulation, **kw)
        held = sa.K_S * e + sa.B_S * ed
        return np.abs(sb.tau_S - held).max(), np.abs(sb.K_S - sa.K_S).max()

    free, _ = jump()
    held, _ = jump(torque_jump_weight=1e6)
    assert free > 1.0  # the two states want different torques (N m)
    assert held < 0.3 * free, (held, free)


def test_damping_rate_weight_holds_b_and_leaves_k_to_the_gain_rate_weight():
    """`damping_rate_weight` weighs B's change alone: with it 100 x the K weight, B moves
    less between two ticks than with one weight for both, and K moves more (the torque's
    change has to go somewhere)."""
    a = biped_case(seed=6)
    b = biped_case(a.plant, seed=7)

    def change(**kw):
        sa, sb = _two_ticks(a, b, gain_rate_weight=1e2, **kw)
        return np.abs(sb.K_S - sa.K_S).sum(), np.abs(sb.B_S - sa.B_S).sum()

    dk_one, db_one = change()
    dk_b, db_b = change(damping_rate_weight=1e4)
    assert db_one > 0
    assert db_b < 0.5 * db_one
    assert dk_b > dk_one


def _held_gains_case():
    """A biped QP built at one state and solved at another, with previous gains K0, B0:
    (solve(solve_kwargs, **config_kwargs), n, K0). For the terms on the gains' change."""
    a = biped_case(seed=6)
    b = biped_case(a.plant, seed=7)
    n = len(a.selected)
    K0, B0 = np.full(n, 600.0), np.full(n, 40.0)

    def solve(call: dict, **kw):
        qp = make_gain_qp(a.plant, HardCfg(k_max=2000.0, b_max=200.0, **kw), a.selected)
        sol = qp.solve(b.ctx, b.points, b.q_ref, b.v_ref, b.q_posture, gains_prev=(K0, B0),
                       **call)
        assert sol.success
        check_solution(b, qp, sol)
        return sol

    return solve, n, K0, a


def test_gain_trend_term_charges_a_turn_not_a_ramp():
    """`gain_trend_weight` centres each gain on the previous one moved on by its last
    change: a heavy weight continues the ramp (K_prev + dK), where the gain-rate term at
    the same weight holds the gain at K_prev, as the trend term does with no change."""
    solve_with, n, K0, _ = _held_gains_case()
    dK, dB = np.full(n, 150.0), np.zeros(n)  # (B is pinned by the torque at this state)

    def solve(trend, **kw):
        return solve_with({"gains_trend": trend}, **kw)

    ramp = solve((dK, dB), gain_trend_weight=1e8)
    held = solve((0 * dK, dB), gain_trend_weight=1e8)
    rate = solve((dK, dB), gain_rate_weight=1e8)
    free = solve((dK, dB))
    # the free QP moves the gains far from both centres, so the assertions below can fail
    assert np.abs(free.K_S - K0).max() > 300.0
    # the torque this state needs moves the gains off their centre (K e + B edot is
    # nearly fixed by the contact rows), alike for both centres: the ramp's gains are the
    # held ones moved on by the trend
    np.testing.assert_allclose(ramp.K_S - held.K_S, dK, rtol=0.3)
    # with no trend the term is the gain-rate term's
    np.testing.assert_allclose(held.K_S, rate.K_S, atol=1.0)
    np.testing.assert_allclose(held.B_S, rate.B_S, atol=0.1)
    # a per-joint factor of 0 (the controller's gain_trend_window) turns it off there
    half = np.arange(n) < n // 2
    part = solve((dK, dB, half.astype(float)), gain_trend_weight=1e8)
    np.testing.assert_allclose(part.K_S[half] - held.K_S[half], dK[half], rtol=0.3)
    assert np.abs(part.K_S[~half] - ramp.K_S[~half]).max() > 100.0


def test_gain_rate_window_weighs_the_joints_inside_it():
    """`gain_rate_window_weight` replaces the rate term's weight on the joints the caller
    marks inside the window (`rate_window`): those joints' gains are held as by the rate
    term at that weight, the others move as at `gain_rate_weight`; without the marks the
    term is the plain rate term. Both settings or neither."""
    solve_with, n, K0, a = _held_gains_case()

    def solve(window=None, **kw):
        return solve_with({"rate_window": window}, **kw)

    kw = dict(gain_rate_window=0.5, gain_rate_window_weight=1e8)
    held = solve(gain_rate_weight=1e8)
    free = solve()
    assert np.abs(free.K_S - K0).max() > 300.0  # so the holds below can fail
    half = np.arange(n) < n // 2
    part = solve(half.astype(float), **kw)
    # (within 25 N m/rad: the other joints' gains move the coupled optimum a little)
    np.testing.assert_allclose(part.K_S[half], held.K_S[half], atol=25.0)
    assert np.abs(part.K_S[~half] - held.K_S[~half]).max() > 100.0
    # all inside: the heavy rate term everywhere; none marked: the light one (0 here)
    np.testing.assert_allclose(solve(np.ones(n), **kw).K_S, held.K_S, atol=1.0)
    np.testing.assert_allclose(solve(None, **kw).K_S, free.K_S, atol=1.0)
    with pytest.raises(ValueError, match="gain_rate_window"):
        make_gain_qp(a.plant, HardCfg(gain_rate_window=0.5), a.selected)


def test_damping_tie_makes_one_scale_per_joint():
    """`damping_tie`: B / B_max = K / K_max on every selected joint, the solution still
    satisfying the QP's equations; the free QP splits them otherwise, so the check can
    fail. Refused with overdamping_ratio."""
    mc = biped_case(seed=2)

    def solve(**kw):
        qp = make_gain_qp(mc.plant, HardCfg(k_max=2000.0, b_max=200.0, **kw), mc.selected)
        sol = qp.solve(mc.ctx, mc.points, mc.q_ref, mc.v_ref, mc.q_posture)
        assert sol.success
        check_solution(mc, qp, sol)
        return sol

    free, tied = solve(), solve(damping_tie=True)
    assert np.abs(free.K_S / 2000.0 - free.B_S / 200.0).max() > 0.05
    np.testing.assert_allclose(tied.K_S / 2000.0, tied.B_S / 200.0, atol=1e-6)
    with pytest.raises(ValueError, match="damping_tie"):
        make_gain_qp(mc.plant, HardCfg(damping_tie=True, overdamping_ratio=0.1), mc.selected)


def test_engagement_floor_is_a_least_stiffness_dropped_only_when_infeasible():
    """K >= 0.2 K_max on the selected joints (the floor's torque fits the limits here, so
    it is not lowered); the paper's QP leaves joints below it. With a qdd box too small
    for the floor's torque the hard floor is infeasible: the tick is solved without it,
    and says so."""
    mc = biped_case(seed=2)

    def solve(**kw):
        qp = make_gain_qp(mc.plant, HardCfg(k_max=2000.0, b_max=2000.0, **kw), mc.selected)
        return qp, qp.solve(mc.ctx, mc.points, mc.q_ref, mc.v_ref, mc.q_posture)

    _, paper = solve()
    qp, floor = solve(engagement_floor=0.2)
    assert paper.success and floor.success and not floor.floor_dropped
    check_solution(mc, qp, floor)
    assert paper.K_S.min() < 0.1 * 400.0
    assert np.all(floor.K_S >= 400.0 - 1e-3)
    _, tight_paper = solve(qdd_bound=20.0)
    qp, tight = solve(qdd_bound=20.0, engagement_floor=0.2)
    assert tight_paper.success and tight.success and tight.floor_dropped
    check_solution(mc, qp, tight)


def test_constructor_validation():
    plant = make_test_plant()
    with pytest.raises(ValueError, match="no joint"):
        make_gain_qp(plant, HardCfg(), ["nope"])
    with pytest.raises(ValueError, match="duplicate"):
        make_gain_qp(plant, HardCfg(), ["r_knee", "r_knee"])
    with pytest.raises(ValueError):
        make_gain_qp(plant, HardCfg(solver="nosuchsolver"), ["r_knee"])
    with pytest.raises(ValueError):
        make_gain_qp(plant, HardCfg(contact_velocity_mode="x"), ["r_knee"])
    qp = make_gain_qp(plant, HardCfg(solver="gurobi"), ["r_knee"])  # unlicensed here
    if "gurobi" not in available_solvers():
        case = biped_case(plant)
        sol = qp.solve(case.ctx, case.points, case.q_ref, case.v_ref, case.q_posture)
        assert not sol.success and sol.status.startswith("solver_unavailable")


def test_config_yaml_round_trip():
    cfg = GainQpConfig(k_max=2000.0, overdamping_ratio=0.1, solver="osqp",
                       solver_options={"max_iter": 400, "eps_abs": 1e-5})
    text = yaml_dump_typed(cfg)
    back = yaml_load_typed(schema=GainQpConfig, data=text)
    assert back == cfg
    part = yaml_load_typed(schema=GainQpConfig,
                           data="posture_kv: 3.0\nb_max: 2000.0\nsolver: daqp\n")
    assert part.posture_kv == 3.0 and part.b_max == 2000.0 and part.k_max is None
    assert part.num_generators == 4 and part.friction_coefficient == 0.7


def test_friction_cone_generators():
    for n in ([0, 0, 1], [0.3, -0.2, 1.0], [1, 0, 0], [0, -1, 0]):
        n = np.asarray(n, float) / np.linalg.norm(n)
        G = friction_cone_generators(n, 0.7, 4)
        assert G.shape == (3, 4)
        np.testing.assert_allclose(np.linalg.norm(G, axis=0), 1.0)
        np.testing.assert_allclose(G.T @ n, 1 / math.sqrt(1 + 0.49))
        # the generators span the pyramid symmetrically around n
        np.testing.assert_allclose(G.sum(axis=1) / np.linalg.norm(G.sum(axis=1)), n,
                                   atol=1e-12)


# ---------------------------------------------------------------- HRP-4 variants


def test_hrp4_post_impact_state():
    plant = hrp4_plant()
    case = hrp4_case(plant)
    qp = make_gain_qp(plant, HardCfg(), case.selected)
    assert plant.num_velocities() == 36 and plant.num_actuators() == 30
    sol = qp.solve(case.ctx, case.points, case.q_ref, case.v_ref, case.q_posture)
    check_solution(case, qp, sol)
    check_contact_velocity(case, qp, sol)
    assert sol.K_S.shape == (12,)


def _turned_about_the_vertical(plant, ctx, psi: float):
    """A copy of ctx with the floating base (pose and velocity) turned by psi about the
    world's z axis through its origin; the joints as they were."""
    from pydrake.math import RotationMatrix

    turned = ctx.Clone()
    body = plant.GetBodyByName("body")
    Rz = RotationMatrix.MakeZRotation(psi)
    plant.SetFreeBodyPose(turned, body, RigidTransform(Rz) @ plant.GetFreeBodyPose(ctx, body))
    v = plant.GetVelocities(ctx).copy()
    v[0:3] = Rz.matrix() @ v[0:3]  # the floating joint's w_WB and v_WB, in the world
    v[3:6] = Rz.matrix() @ v[3:6]
    plant.SetVelocities(turned, v)
    return turned


@pytest.mark.parametrize("seed", [1, 2])
def test_hrp4_gains_are_the_same_at_every_heading(seed):
    """The defaults' gain QP (slack eq. (11) rows in "body" mode, one-sided, tangents from
    the bodies) on a landing whose soles rock (0.5 rad/s about a horizontal axis, above
    the angular bound's 0.1): the same state turned by 45 degrees about the vertical
    gives the same gains and torques, since the friction pyramids and every eq. (11) row,
    angular ones included, are in the contact bodies' frames. With the world's tangents
    (and rows in the world's axes) the same two states give other gains: the test sees a
    heading dependence where there is one."""
    plant = hrp4_plant()
    case = hrp4_case(plant, seed=seed)
    v = plant.GetVelocities(case.ctx).copy()
    v[0:3] += [0.4, -0.3, 0.0]  # the whole robot rocking: the soles turn too
    plant.SetVelocities(case.ctx, v)

    def solve(tangents, psi):
        qp = make_gain_qp(plant, GainQpConfig(contact_tangents=tangents), case.selected)
        sol = qp.solve(_turned_about_the_vertical(plant, case.ctx, psi), case.points,
                       case.q_ref, case.v_ref, case.q_posture)
        assert sol.success, sol.status
        return np.concatenate([sol.K_S, sol.B_S, sol.tau])

    assert GainQpConfig().contact_tangents == "body"
    a, b = solve("body", 0.0), solve("body", math.pi / 4)
    np.testing.assert_allclose(b, a, rtol=1e-5, atol=1e-5 * np.abs(a).max())
    a, b = solve("world", 0.0), solve("world", math.pi / 4)
    assert np.abs(b - a).max() > 0.01 * np.abs(a).max()


def test_hrp4_static_stance_forces_sum_to_weight():
    plant = hrp4_plant()
    case = hrp4_case(plant, moving=False)
    q_ref, _ = static_stance_inputs(case, 500.0)
    case.q_ref = q_ref
    qa, _ = actuated_qv(plant, case.ctx)
    com = plant.CalcCenterOfMassPositionInWorld(case.ctx)
    qp = make_gain_qp(plant, HardCfg(gain_weight=1e-9, lambda_weight=1e-9), case.selected)
    sol = qp.solve(case.ctx, case.points, q_ref, np.zeros_like(qa), qa, com_target=com)
    check_solution(case, qp, sol)
    mg = plant.CalcTotalMass(case.ctx) * 9.81
    assert abs(sol.contact_forces_W[:, 2].sum() - mg) <= 1e-3 * mg



def test_contact_velocity_slack_keeps_infeasible_tick_feasible():
    """Where the hard eq. (11) is infeasible (feet moving at 2 m/s, bound 0, tight qdd box
    relaxed), the default slack form solves, satisfies the equation of motion and the gain
    signs; where the hard form is feasible, both give the same optimum (slack ~ 0)."""
    plant = make_test_plant()
    case = biped_case(plant, moving=False)
    v = np.zeros(plant.num_velocities())
    v[3:6] = [0.5, 0.0, -8.0]  # stopping within Delta T needs 1600 m/s^2 > the qdd box
    plant.SetVelocities(case.ctx, v)
    hard = make_gain_qp(plant, HardCfg(contact_velocity_bound=0.0), case.selected)
    assert not hard.solve(case.ctx, case.points, case.q_ref, case.v_ref, case.q_posture).success
    soft = make_gain_qp(plant, GainQpConfig(contact_velocity_bound=0.0), case.selected)
    sol = soft.solve(case.ctx, case.points, case.q_ref, case.v_ref, case.q_posture)
    assert sol.success, sol.status
    assert np.all(sol.K_S >= -1e-9) and np.all(sol.B_S >= -1e-9)
    assert np.all(np.abs(sol.qdd) <= soft.config.qdd_bound + 1e-6)
    # feasible case: same optimum
    ok = biped_case(plant)
    a = make_gain_qp(plant, HardCfg(), ok.selected).solve(ok.ctx, ok.points, ok.q_ref, ok.v_ref,
                                                    ok.q_posture)
    b = make_gain_qp(plant, GainQpConfig(), ok.selected).solve(ok.ctx, ok.points, ok.q_ref,
                                                         ok.v_ref, ok.q_posture)
    assert a.success and b.success
    assert b.cost == pytest.approx(a.cost, rel=1e-3, abs=1e-6)


def test_com_task_acts_the_same_in_both_formulations():
    """The CoM task (tasks.ComTask in the QP's cost) accelerates the CoM towards its target,
    with the same optimum in the full and the reduced formulation; the floating-base rows
    make the CoM acceleration equal to the contact forces / m + g."""
    plant = make_test_plant()
    case = biped_case(plant)
    com = plant.CalcCenterOfMassPositionInWorld(case.ctx)
    target = com + np.array([0.05, -0.02, -0.03])
    sols = []
    for formulation in ("full", "reduced"):
        cfg = HardCfg(formulation=formulation, com_weight=10.0)
        qp = make_gain_qp(plant, cfg, case.selected)
        sol = qp.solve(case.ctx, case.points, case.q_ref, case.v_ref, case.q_posture, target)
        assert sol.success, sol.status
        sols.append(sol)
    a, b = sols
    assert a.cost == pytest.approx(b.cost, rel=1e-5, abs=1e-6)
    np.testing.assert_allclose(a.qdd, b.qdd, rtol=1e-4, atol=1e-4)
    Jcom = plant.CalcJacobianCenterOfMassTranslationalVelocity(
        case.ctx, JacobianWrtVariable.kV, plant.world_frame(), plant.world_frame())
    bias = plant.CalcBiasCenterOfMassTranslationalAcceleration(
        case.ctx, JacobianWrtVariable.kV, plant.world_frame(), plant.world_frame())
    a_com = Jcom @ a.qdd + bias
    m = plant.CalcTotalMass(case.ctx)
    np.testing.assert_allclose(a_com, a.contact_forces_W.sum(axis=0) / m + [0, 0, -9.81],
                               atol=1e-5)
    # without the CoM task the CoM acceleration is further from the task's set-point:
    # the task is what moved it
    free = make_gain_qp(plant, HardCfg(), case.selected).solve(
        case.ctx, case.points, case.q_ref, case.v_ref, case.q_posture)
    a_free = Jcom @ free.qdd + bias
    kp = 10.0
    a_star = kp * (target - com) - 2.0 * np.sqrt(kp) * (Jcom @ case.plant.GetVelocities(case.ctx))
    assert np.linalg.norm(a_com - a_star) < 0.9 * np.linalg.norm(a_free - a_star)


@pytest.mark.parametrize("formulation", ["full", "reduced"])
def test_gain_change_term_holds_gains_exactly_unless_moving_them_pays(formulation):
    """The L1 gain-change term (gain_change_weight): at the second tick the gains that
    were in use stay exactly at the first tick's values unless the tasks pay for the
    change, where the quadratic term of the same weight (and no term) moves every one of
    them a little; the first tick, with no previous gains, is the QP without the term."""
    a = biped_case(seed=6)
    b = biped_case(a.plant, seed=7)
    held = {}
    first = {}
    for name, extra in (("free", {}), ("quadratic", {"gain_rate_weight": 1e3}),
                        ("l1", {"gain_change_weight": 1e3})):
        qp = make_gain_qp(a.plant, HardCfg(formulation=formulation, **extra), a.selected)
        sa = qp.solve(a.ctx, a.points, a.q_ref, a.v_ref, a.q_posture)
        sb = qp.solve(b.ctx, b.points, b.q_ref, b.v_ref, b.q_posture)
        assert sa.success and sb.success, (name, sa.status, sb.status)
        check_solution(b, qp, sb)
        ga, gb = np.concatenate([sa.K_S, sa.B_S]), np.concatenate([sb.K_S, sb.B_S])
        used = ga > 0.1
        held[name] = int(np.count_nonzero(np.abs(gb - ga)[used] < 1e-6 * (1 + ga[used])))
        first[name] = sa.tau_S
    np.testing.assert_allclose(first["l1"], first["free"], rtol=1e-3, atol=1e-3)
    assert held["free"] == 0 and held["quadratic"] == 0, held
    assert held["l1"] >= 3, held


@pytest.mark.parametrize("formulation", ["full", "reduced"])
def test_pd_model_keeps_a_non_selected_torque_at_its_pd(formulation):
    """With pd_model the non-selected arm's torque is its PD's, kp e + kd edot, within
    pd_model_band x its 50 N m effort; without it the QP puts the arm's torque where its
    posture task wants it, away from that PD. A band no solution fits (the PD's torque
    beyond what the qdd box lets the arm take) is dropped, and the tick says so."""
    mc = biped_case(seed=3)
    plant = mc.plant
    arm = [plant.get_joint_actuator(JointActuatorIndex(i)).joint().name()
           for i in range(plant.num_actuators())].index("arm")
    qa, va = actuated_qv(plant, mc.ctx)
    q_ref = mc.q_ref.copy()
    q_ref[arm] = qa[arm] + 0.1  # the arm's PD pulls it 0.1 rad up: +30 N m - 2 kd edot
    kp = np.full(len(qa), np.nan)
    kd = np.full(len(qa), np.nan)
    kp[arm], kd[arm] = 300.0, 2.0
    tau_pd = np.clip(300.0 * 0.1 + 2.0 * (mc.v_ref[arm] - va[arm]), -50.0, 50.0)

    def solve(pd_model, **kw):
        qp = make_gain_qp(plant, HardCfg(formulation=formulation, pd_model_band=0.05, **kw),
                          mc.selected)
        return qp, qp.solve(mc.ctx, mc.points, q_ref, mc.v_ref, mc.q_posture,
                            pd_model=pd_model)

    qp, free = solve(None)
    assert free.success and not free.pd_model_dropped
    assert abs(free.tau[arm] - tau_pd) > 10.0
    qp, pd = solve((kp, kd))
    assert pd.success and not pd.pd_model_dropped
    check_solution(mc, qp, pd)
    assert abs(pd.tau[arm] - tau_pd) <= 0.05 * 50.0 + 1e-6
    # gains that leave every joint free: the same tick as without the model
    _, none = solve((np.full(len(qa), np.nan), np.full(len(qa), np.nan)))
    assert none.success and np.allclose(none.tau, free.tau, atol=1e-5)
    # the arm's PD at its effort (50 N m on its 0.07 kg m^2) needs more than a 100 rad/s^2 box
    kp[arm] = 1e4
    _, boxed = solve(None, qdd_bound=100.0)
    assert boxed.success
    qp, tight = solve((kp, kd), qdd_bound=100.0)
    assert tight.success and tight.pd_model_dropped
    check_solution(mc, qp, tight)


def test_fallback_solver_solves_a_tick_the_first_solver_fails():
    """`fallback_solver`: a tick the configured solver fails (here OSQP stopped after one
    iteration) is solved once more with the fallback; the answer satisfies the QP's
    equations and says it came from the fallback. Without it the same tick fails. An
    unavailable or unknown fallback is refused when the QP is built."""
    _require("osqp")
    case = biped_case()
    failing = dict(solver="osqp", formulation="reduced", solver_options={"max_iter": 1},
                   use_tuned_solver_defaults=False)
    qp = make_gain_qp(case.plant, HardCfg(**failing), case.selected)
    sol = qp.solve(case.ctx, case.points, case.q_ref, case.v_ref, case.q_posture)
    assert not sol.success and not sol.solver_fallback
    qp = make_gain_qp(case.plant, HardCfg(**failing, fallback_solver="clarabel"), case.selected)
    sol = qp.solve(case.ctx, case.points, case.q_ref, case.v_ref, case.q_posture)
    assert sol.success and sol.solver_fallback
    check_solution(case, qp, sol)
    with pytest.raises(ValueError, match="fallback_solver"):
        make_gain_qp(case.plant, HardCfg(fallback_solver="no_such_solver"), case.selected)


def test_gain_fall_weight_lets_gains_rise_and_holds_their_falls():
    """`gain_fall_weight` costs the squares of the gains' falls alone: between two ticks,
    against the same QP without it, the summed falls shrink by more than half, and every
    tick still satisfies the QP's equations. Set with gain_change_weight: refused."""
    a = biped_case(seed=6)
    b = biped_case(a.plant, seed=7)

    def falls(**kw):
        sa, sb = _two_ticks(a, b, **kw)
        return np.maximum(-np.concatenate([sb.K_S - sa.K_S, sb.B_S - sa.B_S]), 0.0).sum()

    free, held = falls(), falls(gain_fall_weight=1e4)
    assert free > 0
    assert held < 0.5 * free
    with pytest.raises(ValueError, match="gain_fall_weight"):
        make_gain_qp(a.plant, HardCfg(gain_fall_weight=1.0, gain_change_weight=1.0),
                     a.selected)


def test_friction_cone_tangents_from_a_body_axis_turn_the_pyramid_with_it():
    """`friction_cone_generators(..., tangent_W)` and `contact_rotation(..., tangent_W)`:
    the pyramid and the contact frame turned about the normal by the tangent's angle (the
    first generator leans along the tangent's projection on the contact plane); without a
    tangent, or with one along the normal, the world construction, whose pyramid on the
    floor has its edges along world x and y whatever the body's heading."""
    from fall_diagram.qp_core import contact_rotation, friction_cone_generators

    n = np.array([0.0, 0.0, 1.0])
    mu, ng = 0.7, 4
    world = friction_cone_generators(n, mu, ng)
    # the world pyramid's tangential parts lie along +-x and +-y
    tang = world[:2] / np.linalg.norm(world[:2], axis=0)
    np.testing.assert_allclose(np.sort(np.abs(tang).max(axis=0)), np.ones(ng), atol=1e-12)
    np.testing.assert_array_equal(friction_cone_generators(n, mu, ng, n), world)
    for a in (0.3, np.pi / 4, 2.0):
        c, s = np.cos(a), np.sin(a)
        Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        # a tilted body x axis: only its projection on the contact plane counts
        x_B = Rz @ np.array([np.cos(0.4), 0.0, np.sin(0.4)])
        g = friction_cone_generators(n, mu, ng, x_B)
        np.testing.assert_allclose(g, Rz @ friction_cone_generators(n, mu, ng, [1, 0, 0]),
                                   atol=1e-12)
        np.testing.assert_allclose(g[:, 0], (n + mu * Rz[:, 0]) / np.hypot(1.0, mu),
                                   atol=1e-12)
        R = contact_rotation(n, x_B)
        np.testing.assert_allclose(R[0], Rz[:, 0], atol=1e-12)
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
        np.testing.assert_allclose(R[2], n, atol=1e-12)
    # unit generators, inside the cone at its edge
    np.testing.assert_allclose(np.linalg.norm(g, axis=0), 1.0, atol=1e-12)
    np.testing.assert_allclose(g[2], 1.0 / np.hypot(1.0, mu), atol=1e-12)
