"""Post-impact adaptive-gains QP (Samy, Bouyarmane, Kheddar, ICRA 2017, section V).

Pure math: given a MultibodyPlant context (state already set by the caller), the contact
points, the frozen PD references and a posture target, choose for the selected joints S the
PD gains K_S, B_S together with the joint accelerations qdd and the friction-cone
coefficients lambda, by solving the QP of eqs. (10)-(15):

    min  w_p ||qdd_a + kp (q_a - q_post) + kv v_a||^2            posture task, eq. (1)
       + w_c ||J_com qdd + Jdot_com v - (kp_c (c* - c) - kv_c cdot)||^2   CoM task (optional)
       + w_lambda ||lambda||^2 + w_G (||K||^2 + ||B||^2)           eq. (14)
       + w_r (||K - K_prev||^2 + ||B - B_prev||^2)                 optional gain-rate term
    s.t. H_f qdd + C_f - (J^T G)_f lambda = 0                      unactuated rows of (10)
         H_S qdd + C_S - (J^T G)_S lambda = diag(e_S) K + diag(edot_S) B       (15)
         tau_lo_S <= diag(e_S) K + diag(edot_S) B <= tau_hi_S                  (12), (15)
         tau_lo_NS <= H_NS qdd + C_NS - (J^T G)_NS lambda <= tau_hi_NS         (15)
         (-vbar - V_c)/dT <= J_c qdd + Jdot_c v <= (vbar - V_c)/dT             (11)
         -qdd_bar <= qdd <= qdd_bar, lambda >= 0, K >= 0, B >= 0               (13)
         optional: K <= k_max, B <= b_max, B >= c K

Rows of (11) (config.contact_velocity_mode): "body" (default, the paper's S_M J with S_M =
I: the 6D spatial velocity of each contact body at the centroid of its points), "3d"
(every point's world velocity) or "normal" (every point's normal velocity).

All quantities are in Drake's generalized-velocity frame (floating base [w_WB; v_WB] in the
world frame); contact Jacobians, their bias accelerations, the friction generators and the
contact forces are all in the world frame.  See docs/gain_qp.md.

Two equivalent formulations are implemented (config.formulation):
  "full" (default): the paper's decision vector x = (qdd, lambda, k, b), the unactuated and
      selected rows as equality constraints.
  "reduced": qdd is eliminated with the full equation of motion,
      qdd = H^-1 (S^T tau + J^T G lambda - C), tau = [0_f; diag(e)K + diag(edot)B; tau_NS],
      decision vector x = (lambda, k, b, t_NS), tau_NS = effort_NS * t_NS.  The unactuated
      and selected rows hold by construction, the NS torque box is a simple bound; the
      cost and the constraints become dense.
In both, the gains are scaled decision variables: K = k_scale * k, B = b_scale * b.

The MathematicalProgram is built once per contact configuration and cached; every tick
only updates coefficients and bounds in place.  solve() never raises: failures are
reported with success=False and a status string.
"""

import dataclasses
import math
import time
from collections import OrderedDict
from typing import Optional, Union

import numpy as np
from pydrake.multibody.tree import JacobianWrtVariable, JointActuatorIndex
from pydrake.solvers import MathematicalProgram

from fall_diagram.qp_common import (  # noqa: F401 - available_solvers is public API here
    QpSolverConfig,
    available_solvers,
    make_solver,
    resolve_solver_name,
    solve_program,
)

__all__ = [
    "ContactPoint",
    "GainQp",
    "GainQpConfig",
    "GainQpSolution",
    "available_solvers",
    "friction_cone_generators",
]


# --------------------------------------------------------------------------------------
# Configuration and data types
# --------------------------------------------------------------------------------------


@dataclasses.dataclass
class GainQpConfig(QpSolverConfig):
    """Every weight, bound and solver option of the gain QP (SI units)."""

    # Number of generators of the linearized friction cone per contact point (Ng).
    num_generators: int = 4
    # Coulomb friction coefficient mu of the linearized cone.
    friction_coefficient: float = 0.7
    # Weight of the posture set-point task on the actuated joints (eq. 1, 14).
    posture_weight: float = 1.0
    # Stiffness kp of the posture task (1/s^2); high: joint limits are kept by this task.
    posture_kp: float = 100.0
    # Damping kv of the posture task (1/s); None means 2 sqrt(posture_kp).
    posture_kv: Optional[float] = None
    # Weight of the CoM set-point task (active only when solve() gets a com_target).
    com_weight: float = 1.0
    # Stiffness of the CoM task (1/s^2).
    com_kp: float = 10.0
    # Damping of the CoM task (1/s); None means 2 sqrt(com_kp).
    com_kv: Optional[float] = None
    # Form of the CoM task's acceleration: "jacobian" = J_com qdd + Jdot_com v, as eq. (1)
    # writes it; "newton" = (sum of contact forces) / m + g, which the floating-base rows of
    # the equation of motion make equal to it (same optimum, tested; no CoM Jacobian, a
    # cost on lambda only; 7 % faster ticks in the closed-loop drop, docs/performance.md).
    com_task_form: str = "jacobian"
    # w_lambda: regularisation of the friction-cone coefficients (1/N^2).
    lambda_weight: float = 1e-6
    # w_G: regularisation of the gains, w_G (||K||^2 + ||B||^2) (SI gains).
    gain_weight: float = 1e-6
    # w_r: weight of ||K - K_prev||^2 + ||B - B_prev||^2 (previous successful tick); 0 = off.
    gain_rate_weight: float = 0.0
    # vbar of eq. (11): bound on the contact-point velocity after one control period (m/s);
    # keep it below g * control_period (0.049 m/s) or the QP may let the robot fall through
    # the floor for a tick (and then choose too-low gains).
    contact_velocity_bound: float = 0.01
    # Rows of eq. (11): "body" = the 6D spatial velocity (world) of each contact body at the
    # centroid of its contact points (the paper's S_M J, non-redundant); "3d" = the world
    # velocity of every contact point (12 rows, rank 6, for 4 points on one foot);
    # "normal" = only the normal component of every contact point.
    contact_velocity_mode: str = "body"
    # One-sided eq. (11) for compliant contacts: only the velocity *into* the surface must
    # fall to vbar within Delta T; along the surface and away from it, the next velocity may
    # stay at its current value when that exceeds vbar (a pad that rebounds, a sole that
    # rolls). False: the paper's two-sided bound, infeasible when a pad rebounds faster
    # than the torque limits can pull it back.
    contact_velocity_one_sided: bool = True
    # Weight of a slack on every row of eq. (11) (per (m/s^2)^2 or (rad/s^2)^2); None = hard
    # rows, the paper's form. A hard (11) is infeasible at ticks where the contact cannot
    # be stopped within Delta T by torques of the right sign (K, B >= 0); the slack keeps
    # the QP feasible and makes it approach the bound as closely as it can instead.
    contact_velocity_slack_weight: Optional[float] = 1.0e4
    # Angular counterpart of contact_velocity_bound in "body" mode (rad/s).
    contact_angular_velocity_bound: float = 0.1
    # Delta T of eq. (11), the control period (s).
    control_period: float = 0.005
    # Box on every generalized acceleration, eq. (13) (rad/s^2 or m/s^2); None = no box.
    qdd_bound: Optional[float] = 1000.0
    # Upper bound on every K (Nm/rad); None = unbounded (the authors' later code: 2000).
    k_max: Optional[float] = None
    # Upper bound on every B (Nm s/rad); None = unbounded (the authors' later code: 2000).
    b_max: Optional[float] = None
    # Over-damping ratio c: B >= c K (s); None = off (the authors' later code: 0.1).
    overdamping_ratio: Optional[float] = None
    # Decision-variable scaling: k = K / k_scale (Nm/rad per unit).
    k_scale: float = 100.0
    # Decision-variable scaling: b = B / b_scale (Nm s/rad per unit).
    b_scale: float = 10.0
    # Tiny Tikhonov term on every scaled decision variable (keeps the Hessian definite).
    regularization: float = 1e-8
    # "full" (the paper's X = (qdd, lambda, K, B), default) or "reduced" (qdd eliminated).
    formulation: str = "full"
    # Solver (the QpSolverConfig fields follow); the library default is Clarabel, the
    # scenario's "auto".
    solver: str = "clarabel"


@dataclasses.dataclass
class ContactPoint:
    """A contact point C fixed on a body (or on a named frame) of the plant."""

    # Name of the body; a frame name (e.g. "r_sole") is accepted too, then p_BC is in it.
    body_name: str
    # Position of the point in the body (frame) B, m.
    p_BC: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
    # Unit contact normal in the world frame (pointing into the robot).
    normal_W: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 1.0])


@dataclasses.dataclass
class GainQpSolution:
    """Result of one GainQp.solve() tick. Arrays are None when no solution exists."""

    success: bool
    status: str
    qdd: Optional[np.ndarray] = None  # (nv,) generalized accelerations
    lambda_: Optional[np.ndarray] = None  # (Nc*Ng,) friction-cone coefficients, N
    contact_forces_W: Optional[np.ndarray] = None  # (Nc, 3) force on the robot per point
    K_S: Optional[np.ndarray] = None  # (|S|,) Nm/rad, order of selected_joints
    B_S: Optional[np.ndarray] = None  # (|S|,) Nm s/rad, order of selected_joints
    tau_S: Optional[np.ndarray] = None  # (|S|,) diag(e_S) K + diag(edot_S) B, Nm
    tau: Optional[np.ndarray] = None  # (num_actuators,) predicted torques, actuator order
    cost: float = math.nan  # optimal cost, including the constant term
    iterations: Optional[int] = None  # solver iterations when the solver reports them
    dynamics_time: float = 0.0  # s, dynamics terms from the plant (part of update_time)
    update_time: float = 0.0  # s, dynamics terms + coefficient / bound updates
    solve_time: float = 0.0  # s, the solver call only (wall clock)
    solver_reported_time: Optional[float] = None  # s, as reported by the solver itself
    total_time: float = 0.0  # s, the whole solve() call
    constraint_violation: float = math.nan  # worst relative violation of the QP's constraints
    program_built: bool = False  # True when this tick built a new MathematicalProgram
    program_id: int = -1  # identity of the cached program used (build counter)


def friction_cone_generators(normal_W, mu: float, num_generators: int) -> np.ndarray:
    """Unit generators (3 x Ng) of the linearized cone around normal_W: normalise(n + mu t_k)."""
    n = np.asarray(normal_W, dtype=float).reshape(3)
    n = n / np.linalg.norm(n)
    # A tangent not parallel to n: cross with the world axis least aligned with n.
    a = np.zeros(3)
    a[int(np.argmin(np.abs(n)))] = 1.0
    t1 = np.cross(n, a)
    t1 /= np.linalg.norm(t1)
    t2 = np.cross(n, t1)
    th = 2.0 * np.pi * np.arange(num_generators) / num_generators
    g = n[:, None] + mu * (np.outer(t1, np.cos(th)) + np.outer(t2, np.sin(th)))
    return g / np.linalg.norm(g, axis=0)


def _contact_rotation(normal_W) -> np.ndarray:
    """Rows (t1, t2, n): world -> a contact frame whose z is the unit normal."""
    n = np.asarray(normal_W, dtype=float)
    n = n / np.linalg.norm(n)
    a = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    t1 = np.cross(n, a)
    t1 /= np.linalg.norm(t1)
    return np.vstack([t1, np.cross(n, t1), n])



# --------------------------------------------------------------------------------------
# One cached program
# --------------------------------------------------------------------------------------


class _Program:
    """A MathematicalProgram for one contact configuration, updated in place each tick.

    Holds the coefficient buffers (A, lb, ub, Aeq, beq, Q, b) whose constant entries are
    written once here; every tick rewrites only the state-dependent entries.
    """

    def __init__(self, o: "GainQp", key, frames_groups, nc: int, build_id: int):
        cfg = o.config
        self.key = key
        self.build_id = build_id
        # list of (frame, P (3 x n_f), rows of Jc, centroid of the points in the frame)
        self.frames_groups = frames_groups
        self.nc = nc
        ng = cfg.num_generators
        self.nl = nl = nc * ng
        self.nbodies = len(frames_groups)
        self.ncv = {"3d": 3 * nc, "normal": nc, "body": 6 * self.nbodies}[o._cv_mode]
        nS, nNS, nv, nF = o.nS, o.nNS, o.nv, o.nF
        sK, sB = cfg.k_scale, cfg.b_scale
        if o._reduced:  # x = (lambda, k, b, t_NS)
            n = nl + 2 * nS + nNS
            self.iq = None
            self.il = slice(0, nl)
            self.ik = slice(nl, nl + nS)
            self.ib = slice(nl + nS, nl + 2 * nS)
            self.it = slice(nl + 2 * nS, n)
        else:  # x = (qdd, lambda, k, b)
            n = nv + nl + 2 * nS
            self.iq = slice(0, nv)
            self.il = slice(nv, nv + nl)
            self.ik = slice(nv + nl, nv + nl + nS)
            self.ib = slice(nv + nl + nS, n)
            self.it = None
        self.isl = None
        if cfg.contact_velocity_slack_weight is not None:  # x = (..., slack of eq. 11)
            self.isl = slice(n, n + self.ncv)
            n += self.ncv
        self.n = n
        # Rows of the general linear constraint:
        #   [NS dynamics (full)] [tau_S box] [contact velocity] [qdd box (reduced)] [B >= cK]
        r = 0
        self.r_ns = None
        if not o._reduced and nNS:
            self.r_ns = slice(r, r + nNS)
            r += nNS
        self.r_tau = slice(r, r + nS)
        r += nS
        self.r_cv = slice(r, r + self.ncv)
        r += self.ncv
        self.r_qdd = None
        if o._reduced and o._qdd_box:
            self.r_qdd = slice(r, r + nv)
            r += nv
        self.r_od = None
        if cfg.overdamping_ratio is not None and nS:
            self.r_od = slice(r, r + nS)
            r += nS
        self.m = r
        iS = np.arange(nS)
        self.tau_rows = self.r_tau.start + iS
        self.k_cols = self.ik.start + iS
        self.b_cols = self.ib.start + iS
        # Fortran order: Drake's UpdateCoefficients takes column-major matrices without a copy.
        A = np.zeros((r, n), order="F")
        lb = np.full(r, -np.inf)
        ub = np.full(r, np.inf)
        lb[self.r_tau] = o.tau_lo_S
        ub[self.r_tau] = o.tau_hi_S
        if self.r_od is not None:  # b_scale b - c k_scale k >= 0
            A[self.r_od.start + iS, self.k_cols] = -cfg.overdamping_ratio * sK
            A[self.r_od.start + iS, self.b_cols] = sB
            lb[self.r_od] = 0.0
        if self.r_ns is not None:
            lb[self.r_ns] = o.tau_lo_NS
            ub[self.r_ns] = o.tau_hi_NS
        if self.r_qdd is not None:
            lb[self.r_qdd] = -cfg.qdd_bound
            ub[self.r_qdd] = cfg.qdd_bound
        self.A, self.lb, self.ub = A, lb, ub
        self.lb0, self.ub0 = lb.copy(), ub.copy()
        prog = MathematicalProgram()
        self.prog = prog
        x = prog.NewContinuousVariables(n, "x")
        self.x = x
        # Dense placeholder coefficients: the sparsity pattern is whatever each tick writes.
        self.lin = prog.AddLinearConstraint(np.ones((r, n)), lb, ub, x) if r else None
        self.eq = None
        self.neq = 0
        if not o._reduced:
            self.neq = nF + nS
            self.Aeq = np.zeros((self.neq, n), order="F")
            self.beq = np.zeros(self.neq)
            self.eq_S_rows = nF + iS
            self.eq = prog.AddLinearEqualityConstraint(
                np.ones((self.neq, n)), np.zeros(self.neq), x)
        # Simple bounds (constant per program).
        xl = np.full(n, -np.inf)
        xu = np.full(n, np.inf)
        xl[self.il] = 0.0
        xl[self.ik] = 0.0
        xl[self.ib] = 0.0
        xu[self.ik] = o.k_max_S / sK
        xu[self.ib] = o.b_max_S / sB
        if o._reduced:
            fin = np.isfinite(o.effort[o.act_NS])
            xl[self.it] = np.where(fin, -1.0, -np.inf)
            xu[self.it] = np.where(fin, 1.0, np.inf)
        elif o._qdd_box:
            xl[self.iq] = -cfg.qdd_bound
            xu[self.iq] = cfg.qdd_bound
        self.xl, self.xu = xl, xu
        self.bbox = prog.AddBoundingBoxConstraint(xl, xu, x)
        # Constant diagonal of the Hessian (regularisers of eq. 14, scaled variables).
        dg = np.full(n, 2.0 * cfg.regularization)
        dg[self.il] += 2.0 * cfg.lambda_weight
        dg[self.ik] += 2.0 * cfg.gain_weight * sK * sK
        dg[self.ib] += 2.0 * cfg.gain_weight * sB * sB
        if self.isl is not None:
            dg[self.isl] += 2.0 * cfg.contact_velocity_slack_weight
        self.dg = dg
        self.diag = np.diag_indices(n)
        self.Q = np.zeros((n, n))
        self.bq = np.zeros(n)
        self.Q_base = None
        if not o._reduced:  # posture Hessian is constant in the full formulation
            Qb = np.zeros((n, n))
            ia = self.iq.start + o.act_v
            Qb[ia, ia] += 2.0 * cfg.posture_weight
            Qb[self.diag] += dg
            self.Q_base = Qb
            self.posture_cols = ia
        self.cost = prog.AddQuadraticCost(np.eye(n), np.zeros(n), 0.0, x, is_convex=True)
        self.M = np.zeros((nv, n)) if o._reduced else None
        # Friction-cone generators, recomputed only when the normals change.
        self.normals = None
        self.G = None  # (nc, 3, ng)
        self.Gb = np.zeros((3 * nc, nl))  # block-diagonal generator matrix
        self.Nb = np.zeros((nc, 3 * nc))  # block-diagonal normal rows (normal-only mode)
        self.x_prev = None  # warm start (scaled variables)
        # rows of eq. (11) along the contact normal (one-sided mode keeps them two-sided
        # below: no sinking)
        self.normal_rows = {"3d": np.arange(nc) * 3 + 2, "normal": np.arange(nc),
                            "body": np.arange(self.nbodies) * 6 + 5}[o._cv_mode]
        self.R3 = None
        self.Jc = np.empty((3 * nc, nv))
        self.Jdv = np.empty(3 * nc)
        if o._cv_mode == "body":
            self.Jb = np.empty((6 * self.nbodies, nv))
            self.Jbdv = np.empty(6 * self.nbodies)
            vb = np.empty(6 * self.nbodies)
            for i in range(self.nbodies):
                vb[6 * i:6 * i + 3] = cfg.contact_angular_velocity_bound
                vb[6 * i + 3:6 * i + 6] = cfg.contact_velocity_bound
            self.vbar_rows = vb
        else:
            self.vbar_rows = np.full(self.ncv, cfg.contact_velocity_bound)

    def set_normals(self, normals: np.ndarray, mu: float, ng: int) -> None:
        if self.normals is not None and np.array_equal(normals, self.normals):
            return
        self.normals = normals.copy()
        self.R3 = np.zeros((3 * self.nc, 3 * self.nc))
        for i in range(self.nc):
            self.R3[3 * i:3 * i + 3, 3 * i:3 * i + 3] = _contact_rotation(normals[i])
        self.R_body = [_contact_rotation(normals[rows[::3] // 3].mean(axis=0))
                       for (_, _, rows, _) in self.frames_groups]
        self.G = np.stack([friction_cone_generators(n_, mu, ng) for n_ in normals])
        for i in range(self.nc):
            self.Gb[3 * i:3 * i + 3, ng * i:ng * (i + 1)] = self.G[i]
            self.Nb[i, 3 * i:3 * i + 3] = normals[i]


# --------------------------------------------------------------------------------------
# The QP
# --------------------------------------------------------------------------------------


class GainQp:
    """The post-impact adaptive-gains QP (paper eqs. 10-15) for one plant.

    plant: a finalized MultibodyPlant (double). selected_joints: names of the joints S
    whose gains are chosen (each single-dof and actuated), in the order of K_S and B_S.
    Construction raises ValueError on a bad configuration; solve() never raises.
    """

    def __init__(self, plant, config: Optional[GainQpConfig] = None,
                 selected_joints: Optional[list[str]] = None,
                 k_max_S: Optional[np.ndarray] = None, b_max_S: Optional[np.ndarray] = None):
        """k_max_S, b_max_S: optional per-joint upper bounds on K, B (order of
        selected_joints), combined with the scalar config.k_max, config.b_max."""
        self.plant = plant
        self.config = cfg = config if config is not None else GainQpConfig()
        if not plant.is_finalized():
            raise ValueError("GainQp: the plant must be finalized")
        if cfg.formulation not in ("reduced", "full"):
            raise ValueError(f"GainQp: unknown formulation {cfg.formulation!r}")
        if cfg.contact_velocity_mode not in ("3d", "normal", "body"):
            raise ValueError(
                f"GainQp: unknown contact_velocity_mode {cfg.contact_velocity_mode!r}")
        if cfg.num_generators < 3:
            raise ValueError("GainQp: num_generators must be >= 3")
        if cfg.k_scale <= 0 or cfg.b_scale <= 0:
            raise ValueError("GainQp: k_scale and b_scale must be > 0")
        if cfg.control_period <= 0:
            raise ValueError("GainQp: control_period must be > 0")
        self._reduced = cfg.formulation == "reduced"
        self._cv_mode = cfg.contact_velocity_mode
        self._qdd_box = cfg.qdd_bound is not None and math.isfinite(cfg.qdd_bound)
        self.nv = nv = plant.num_velocities()
        self.na = na = plant.num_actuators()
        names, joint_names, act_v, act_q, effort = [], [], [], [], []
        for i in range(na):
            act = plant.get_joint_actuator(JointActuatorIndex(i))
            j = act.joint()
            if j.num_velocities() != 1:
                raise ValueError(f"GainQp: actuator {act.name()} is not on a 1-dof joint")
            names.append(act.name())
            joint_names.append(j.name())
            act_v.append(j.velocity_start())
            act_q.append(j.position_start())
            effort.append(act.effort_limit())
        self.actuator_names = tuple(names)
        self.actuated_joint_names = tuple(joint_names)
        self.act_v = np.array(act_v, dtype=int)
        self.act_q = np.array(act_q, dtype=int)
        self.effort = np.array(effort, dtype=float)
        selected_joints = list(selected_joints or [])
        if len(set(selected_joints)) != len(selected_joints):
            raise ValueError("GainQp: duplicate names in selected_joints")
        sel = []
        for name in selected_joints:
            if name not in joint_names:
                if not plant.HasJointNamed(name):
                    raise ValueError(f"GainQp: no joint named {name!r}")
                raise ValueError(f"GainQp: joint {name!r} is not actuated (or not 1-dof)")
            sel.append(joint_names.index(name))
        self.selected_joints = tuple(selected_joints)
        self.act_S = np.array(sel, dtype=int)  # actuator indices of S
        self.act_NS = np.array([i for i in range(na) if i not in set(sel)], dtype=int)
        self.nS, self.nNS = len(self.act_S), len(self.act_NS)
        self.v_S = self.act_v[self.act_S]
        self.v_NS = self.act_v[self.act_NS]
        self.v_F = np.array(sorted(set(range(nv)) - set(act_v)), dtype=int)  # unactuated
        self.nF = len(self.v_F)
        self.k_max_S = np.full(self.nS, np.inf if cfg.k_max is None else cfg.k_max)
        self.b_max_S = np.full(self.nS, np.inf if cfg.b_max is None else cfg.b_max)
        for bound, given, name in ((self.k_max_S, k_max_S, "k_max_S"),
                                   (self.b_max_S, b_max_S, "b_max_S")):
            if given is not None:
                given = np.asarray(given, dtype=float).reshape(-1)
                if given.shape != (self.nS,) or np.any(given < 0):
                    raise ValueError(f"GainQp: {name} needs {self.nS} values >= 0")
                np.minimum(bound, given, out=bound)
        self.tau_lo_S, self.tau_hi_S = -self.effort[self.act_S], self.effort[self.act_S]
        self.tau_lo_NS, self.tau_hi_NS = -self.effort[self.act_NS], self.effort[self.act_NS]
        e_ns = self.effort[self.act_NS]
        # tau_NS = t_scale * t (reduced formulation): |t| <= 1 is the effort box.
        self.t_scale = np.where(np.isfinite(e_ns) & (e_ns > 0), e_ns, 100.0)
        self._damped = []
        if cfg.include_joint_damping:
            from pydrake.multibody.tree import JointIndex
            for ji in plant.GetJointIndices() if hasattr(plant, "GetJointIndices") else \
                    [JointIndex(i) for i in range(plant.num_joints())]:
                j = plant.get_joint(ji)
                if j.num_velocities() > 0 and np.any(j.default_damping_vector() != 0):
                    self._damped.append(j)
        self.kv = cfg.posture_kv if cfg.posture_kv is not None \
            else 2.0 * math.sqrt(cfg.posture_kp)
        self.com_kv = cfg.com_kv if cfg.com_kv is not None else 2.0 * math.sqrt(cfg.com_kp)
        if cfg.com_task_form not in ("newton", "jacobian"):
            raise ValueError(f"GainQp: unknown com_task_form {cfg.com_task_form!r}")
        self.mass = plant.CalcTotalMass(plant.CreateDefaultContext())
        self.gravity_W = np.asarray(plant.gravity_field().gravity_vector(), dtype=float)
        self._world = plant.world_frame()
        self._solver_name, self._solver, self._options, self.solver_available = make_solver(
            cfg.solver, cfg.use_tuned_solver_defaults, cfg.solver_options, "GainQp")
        self._cache: OrderedDict = OrderedDict()
        self.num_builds = 0  # number of MathematicalPrograms built so far
        self.num_ticks = 0
        self.K_prev: Optional[np.ndarray] = None  # last successful gains (SI)
        self.B_prev: Optional[np.ndarray] = None
        self.last_program: Optional[_Program] = None

    # ---------------------------------------------------------------------------------
    def reset(self) -> None:
        """Forget warm starts and the previous gains (the cached programs stay)."""
        self.K_prev = None
        self.B_prev = None
        for p in self._cache.values():
            p.x_prev = None

    def clear_cache(self) -> None:
        """Drop every cached program (the next solve() builds a new one)."""
        self._cache.clear()
        self.last_program = None

    @property
    def num_cached_programs(self) -> int:
        return len(self._cache)

    # ---------------------------------------------------------------------------------
    def _resolve_frame(self, name: str):
        plant = self.plant
        if plant.HasBodyNamed(name):
            return plant.GetBodyByName(name).body_frame()
        if plant.HasFrameNamed(name):
            return plant.GetFrameByName(name)
        raise ValueError(f"no body or frame named {name!r}")

    def contact_key(self, contact_points, p_all=None):
        """Cache key of a contact configuration: the (body, p_BC) pairs and the selected set."""
        if p_all is None:
            p_all = np.array([np.asarray(c.p_BC, dtype=float).reshape(3)
                              for c in contact_points]).reshape(-1, 3)
        names = tuple(c.body_name for c in contact_points)
        return (names, np.ascontiguousarray(p_all, dtype=float).tobytes(), self.selected_joints)

    def _get_program(self, contact_points, p_all):
        key = self.contact_key(contact_points, p_all)
        prog = self._cache.get(key)
        if prog is not None:
            if next(reversed(self._cache)) is not key:
                self._cache.move_to_end(key)
            return prog, False
        groups: OrderedDict = OrderedDict()
        for i, (name, p) in enumerate(zip(key[0], p_all)):
            groups.setdefault(name, []).append((i, p))
        frames_groups = []
        for name, lst in groups.items():
            frame = self._resolve_frame(name)
            P = np.array([p for _, p in lst], dtype=float).T.copy()
            idx = np.array([i for i, _ in lst], dtype=int)
            rows = (3 * idx[:, None] + np.arange(3)[None, :]).ravel()
            frames_groups.append((frame, P, rows, P.mean(axis=1)))
        self.num_builds += 1
        prog = _Program(self, key, frames_groups, len(contact_points), self.num_builds)
        self._cache[key] = prog
        while len(self._cache) > max(1, self.config.max_cached_programs):
            self._cache.popitem(last=False)
        return prog, True

    # ---------------------------------------------------------------------------------
    def _add_newton_com_cost(self, prog, Q, bq, a_com) -> None:
        """w_c || F lambda / m + g - a_com* ||^2 (F: the sum of the points' forces)."""
        F = prog.Gb.reshape(prog.nc, 3, -1).sum(axis=0) / self.mass  # (3, nl)
        r0 = self.gravity_W - a_com
        w2 = 2.0 * self.config.com_weight
        il = prog.il
        Q[il, il] += w2 * (F.T @ F)
        bq[il] += w2 * (F.T @ r0)

    @staticmethod
    def _fail(status, t0, **kw) -> GainQpSolution:
        sol = GainQpSolution(success=False, status=status, **kw)
        sol.total_time = time.perf_counter() - t0
        return sol

    def solve(self, plant_context, contact_points, q_ref, v_ref, q_posture,
              com_target=None) -> GainQpSolution:
        """One control tick at the state stored in plant_context.

        contact_points: sequence of ContactPoint. q_ref, v_ref, q_posture: per actuator
        (plant actuator order); e = q_ref - q, edot = v_ref - v on the actuated joints.
        com_target: world CoM set-point (3,), or None for no CoM task. Never raises.
        """
        t0 = time.perf_counter()
        self.num_ticks += 1
        try:
            return self._solve(plant_context, contact_points, q_ref, v_ref, q_posture,
                               com_target, t0)
        except Exception as exc:  # noqa: BLE001 - the caller keeps its last gains
            return self._fail(f"exception: {type(exc).__name__}: {exc}", t0)

    def _solve(self, ctx, contact_points, q_ref, v_ref, q_posture, com_target, t0):
        cfg = self.config
        plant = self.plant
        na = self.na
        # ---------------- inputs
        try:
            contact_points = list(contact_points)
            nc = len(contact_points)
            q_ref = np.asarray(q_ref, dtype=float).reshape(na)
            v_ref = np.asarray(v_ref, dtype=float).reshape(na)
            q_posture = np.asarray(q_posture, dtype=float).reshape(na)
            com = np.zeros(3) if com_target is None else \
                np.asarray(com_target, dtype=float).reshape(3)
            pn = np.array([(c.p_BC, c.normal_W) for c in contact_points],
                          dtype=float).reshape(nc, 2, 3)
        except (ValueError, TypeError, AttributeError) as exc:
            return self._fail(f"bad_input: {exc}", t0)
        q = plant.GetPositions(ctx)
        v = plant.GetVelocities(ctx)
        if not np.isfinite(np.concatenate((q, v, q_ref, v_ref, q_posture, com,
                                           pn.ravel()))).all():
            return self._fail("nan_input", t0)
        if nc == 0:
            return self._fail("no_contact_points", t0)
        p_all = pn[:, 0]
        normals = pn[:, 1]
        nn = np.sqrt(np.einsum("ij,ij->i", normals, normals))
        if nn.min() < 1e-9:
            return self._fail("bad_input: zero contact normal", t0)
        normals = normals / nn[:, None]
        com_target = None if com_target is None else com
        if not self.solver_available:
            return self._fail(f"solver_unavailable: {cfg.solver}", t0)
        try:
            prog, built = self._get_program(contact_points, p_all)
        except ValueError as exc:
            return self._fail(f"bad_input: {exc}", t0)

        # ---------------- dynamics terms, all in Drake's generalized velocity / world frame
        t_dyn0 = time.perf_counter()
        W = self._world
        kV = JacobianWrtVariable.kV
        H = plant.CalcMassMatrix(ctx)  # includes reflected rotor inertia
        C = plant.CalcBiasTerm(ctx) - plant.CalcGravityGeneralizedForces(ctx)
        for j in self._damped:
            s0, m_ = j.velocity_start(), j.num_velocities()
            C[s0:s0 + m_] += j.GetDampingVector(ctx) * v[s0:s0 + m_]
        Jc, Jdv = prog.Jc, prog.Jdv
        body_mode = self._cv_mode == "body"
        for i, (frame, P, rows, centroid) in enumerate(prog.frames_groups):
            Jc[rows] = plant.CalcJacobianTranslationalVelocity(ctx, kV, frame, P, W, W)
            if body_mode:
                prog.Jb[6 * i:6 * i + 6] = plant.CalcJacobianSpatialVelocity(
                    ctx, kV, frame, centroid, W, W)
                prog.Jbdv[6 * i:6 * i + 6] = plant.CalcBiasSpatialAcceleration(
                    ctx, kV, frame, centroid, W, W).get_coeffs()
            else:
                Jdv[rows] = plant.CalcBiasTranslationalAcceleration(
                    ctx, kV, frame, P, W, W).T.ravel()
        use_com = com_target is not None and cfg.com_weight > 0
        newton = cfg.com_task_form == "newton"
        if use_com:
            com = plant.CalcCenterOfMassPositionInWorld(ctx)
            if newton:
                # CoM set-point task: F lambda / m + g = a_com* (F sums the points' forces)
                comdot = plant.CalcCenterOfMassTranslationalVelocityInWorld(ctx)
                a_com = cfg.com_kp * (com_target - com) - self.com_kv * comdot
            else:
                Jcom = plant.CalcJacobianCenterOfMassTranslationalVelocity(ctx, kV, W, W)
                acom_bias = plant.CalcBiasCenterOfMassTranslationalAcceleration(ctx, kV, W, W)
                # CoM set-point task: J_com qdd = y_com
                y_com = (cfg.com_kp * (com_target - com) - self.com_kv * (Jcom @ v)) - acom_bias
        t_dyn1 = time.perf_counter()

        # ---------------- coefficient updates
        prog.set_normals(normals, cfg.friction_coefficient, cfg.num_generators)
        if cfg.contact_velocity_one_sided and body_mode:
            # express the linear rows in each contact body's frame (t1, t2, n), n last
            for i, R in enumerate(prog.R_body):
                prog.Jb[6 * i + 3:6 * i + 6] = R @ prog.Jb[6 * i + 3:6 * i + 6]
                prog.Jbdv[6 * i + 3:6 * i + 6] = R @ prog.Jbdv[6 * i + 3:6 * i + 6]
        JtG = Jc.T @ prog.Gb  # (nv, Nc*Ng): generalized force of lambda
        if body_mode:
            Jcv, bcv = prog.Jb, prog.Jbdv
        elif self._cv_mode == "3d":
            Jcv, bcv = Jc, Jdv
        else:
            Jcv = prog.Nb @ Jc
            bcv = prog.Nb @ Jdv
        if cfg.contact_velocity_one_sided and self._cv_mode == "3d":
            Jcv, bcv = prog.R3 @ Jc, prog.R3 @ Jdv  # rows (t1, t2, n) per point
        vcv = Jcv @ v
        vbar, dT = prog.vbar_rows, cfg.control_period
        if cfg.contact_velocity_one_sided:
            lo_v = np.minimum(-vbar, vcv)
            lo_v[prog.normal_rows] = -vbar[prog.normal_rows]  # no sinking into the surface
            cv_lo = (lo_v - vcv) / dT - bcv
            cv_hi = (np.maximum(vbar, vcv) - vcv) / dT - bcv
        else:
            cv_lo = (-vbar - vcv) / dT - bcv
            cv_hi = (vbar - vcv) / dT - bcv
        qa = q[self.act_q]
        va = v[self.act_v]
        e = q_ref - qa
        ed = v_ref - va
        eS, edS = e[self.act_S], ed[self.act_S]
        sK, sB = cfg.k_scale, cfg.b_scale
        ekS, ebS = eS * sK, edS * sB
        # posture set-point task (eq. 1) on the actuated rows: qdd_a = y_post
        y_post = -cfg.posture_kp * (qa - q_posture) - self.kv * va
        wp = cfg.posture_weight
        A, lb, ub, Q, bq = prog.A, prog.lb, prog.ub, prog.Q, prog.bq
        A[prog.tau_rows, prog.k_cols] = ekS
        A[prog.tau_rows, prog.b_cols] = ebS
        if self._reduced:
            # qdd = M x + m0 (full equation of motion solved for qdd)
            Hinv = np.linalg.inv(H)
            M = prog.M
            M[:, prog.il] = Hinv @ JtG
            HS = Hinv[:, self.v_S]
            M[:, prog.ik] = HS * ekS
            M[:, prog.ib] = HS * ebS
            M[:, prog.it] = Hinv[:, self.v_NS] * self.t_scale
            m0 = -(Hinv @ C)
            A[prog.r_cv] = Jcv @ M
            if prog.isl is not None:
                A[prog.r_cv, prog.isl] = np.eye(prog.ncv)
            off = Jcv @ m0
            lb[prog.r_cv] = cv_lo - off
            ub[prog.r_cv] = cv_hi - off
            if prog.r_qdd is not None:
                A[prog.r_qdd] = M
                lb[prog.r_qdd] = prog.lb0[prog.r_qdd] - m0
                ub[prog.r_qdd] = prog.ub0[prog.r_qdd] - m0
            Ma = M[self.act_v]
            ya = y_post - m0[self.act_v]
            np.matmul(Ma.T, Ma, out=Q)
            Q *= 2.0 * wp
            np.matmul(Ma.T, ya, out=bq)
            bq *= -2.0 * wp
            c0 = wp * float(ya @ ya)
            if use_com and newton:
                self._add_newton_com_cost(prog, Q, bq, a_com)
                c0 += cfg.com_weight * float((self.gravity_W - a_com) @ (self.gravity_W - a_com))
            elif use_com:
                Mc = Jcom @ M
                yc = y_com - Jcom @ m0
                Q += (2.0 * cfg.com_weight) * (Mc.T @ Mc)
                bq -= (2.0 * cfg.com_weight) * (Mc.T @ yc)
                c0 += cfg.com_weight * float(yc @ yc)
            Q[prog.diag] += prog.dg
        else:
            iq, il = prog.iq, prog.il
            if prog.r_ns is not None:
                A[prog.r_ns, iq] = H[self.v_NS]
                A[prog.r_ns, il] = -JtG[self.v_NS]
                lb[prog.r_ns] = self.tau_lo_NS - C[self.v_NS]
                ub[prog.r_ns] = self.tau_hi_NS - C[self.v_NS]
            A[prog.r_cv, iq] = Jcv
            if prog.isl is not None:
                A[prog.r_cv, prog.isl] = np.eye(prog.ncv)
            lb[prog.r_cv] = cv_lo
            ub[prog.r_cv] = cv_hi
            Aeq, beq, nF = prog.Aeq, prog.beq, self.nF
            Aeq[:nF, iq] = H[self.v_F]
            Aeq[:nF, il] = -JtG[self.v_F]
            beq[:nF] = -C[self.v_F]
            Aeq[nF:, iq] = H[self.v_S]
            Aeq[nF:, il] = -JtG[self.v_S]
            Aeq[prog.eq_S_rows, prog.k_cols] = -ekS
            Aeq[prog.eq_S_rows, prog.b_cols] = -ebS
            beq[nF:] = -C[self.v_S]
            Q[:] = prog.Q_base
            bq[:] = 0.0
            bq[prog.posture_cols] = -2.0 * wp * y_post
            c0 = wp * float(y_post @ y_post)
            if use_com and newton:
                self._add_newton_com_cost(prog, Q, bq, a_com)
                c0 += cfg.com_weight * float((self.gravity_W - a_com) @ (self.gravity_W - a_com))
            elif use_com:
                Q[iq, iq] += (2.0 * cfg.com_weight) * (Jcom.T @ Jcom)
                bq[iq] -= (2.0 * cfg.com_weight) * (Jcom.T @ y_com)
                c0 += cfg.com_weight * float(y_com @ y_com)
        wr = cfg.gain_rate_weight
        if wr > 0 and self.K_prev is not None:
            Q[prog.k_cols, prog.k_cols] += 2.0 * wr * sK * sK
            Q[prog.b_cols, prog.b_cols] += 2.0 * wr * sB * sB
            bq[prog.ik] -= 2.0 * wr * sK * self.K_prev
            bq[prog.ib] -= 2.0 * wr * sB * self.B_prev
            c0 += wr * float(self.K_prev @ self.K_prev + self.B_prev @ self.B_prev)
        if not (np.isfinite(Q).all() and np.isfinite(bq).all() and np.isfinite(A).all()
                and not np.isnan(lb).any() and not np.isnan(ub).any()):
            return self._fail("nan_input", t0, program_built=built, program_id=prog.build_id)
        # Q is symmetric: pass its (F-contiguous) transpose to avoid a copy.
        prog.cost.evaluator().UpdateCoefficients(Q.T, bq, c0, is_convex=True)
        if prog.lin is not None:
            prog.lin.evaluator().UpdateCoefficients(A, lb, ub)
        if prog.eq is not None:
            prog.eq.evaluator().UpdateCoefficients(prog.Aeq, prog.beq)
        t_upd1 = time.perf_counter()

        # ---------------- solve
        common = dict(dynamics_time=t_dyn1 - t_dyn0, update_time=t_upd1 - t_dyn0,
                      program_built=built, program_id=prog.build_id)
        status, xs = solve_program(self._solver, self._options, prog, cfg.warm_start,
                                   cfg.violation_tolerance, common)
        self.last_program = prog
        if xs is None:
            common.pop("optimal_cost", None)
            return self._fail(status, t0, **common)
        optimal_cost = common.pop("optimal_cost")
        lam = xs[prog.il]
        K = xs[prog.ik] * sK
        Bg = xs[prog.ib] * sB
        tauS = eS * K + edS * Bg
        tau = np.empty(na)
        tau[self.act_S] = tauS
        if self._reduced:
            qdd = M @ xs + m0
            tau[self.act_NS] = xs[prog.it] * self.t_scale
        else:
            qdd = xs[prog.iq].copy()
            tau[self.act_NS] = H[self.v_NS] @ qdd + C[self.v_NS] - JtG[self.v_NS] @ lam
        forces = (prog.Gb @ lam).reshape(prog.nc, 3)
        self.K_prev, self.B_prev = K.copy(), Bg.copy()
        sol = GainQpSolution(
            success=True, status=status, qdd=qdd, lambda_=lam.copy(), contact_forces_W=forces,
            K_S=K, B_S=Bg, tau_S=tauS, tau=tau, cost=optimal_cost, **common)
        sol.total_time = time.perf_counter() - t0
        return sol
