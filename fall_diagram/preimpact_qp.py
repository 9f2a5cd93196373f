"""Pre-impact whole-body QP (Samy, Bouyarmane, Kheddar, ICRA 2017, section IV).

Pure math: given a MultibodyPlant context holding the measured state, the contact points
still touching the ground (the feet while the robot tips over; none when airborne), the
set-point tasks of :mod:`fall_diagram.tasks` and optionally robot geometry pairs for
self-collision avoidance, choose the generalized accelerations qdd, the actuator torques
tau and the friction-cone coefficients lambda by solving

    min  sum_k w_k || S_k (J_k qdd + Jdot_k v + kp_k g_k + kv_k gdot_k) ||^2     eq. (1)
       + w_tau ||tau||^2 + w_lambda ||lambda||^2 + w_qdd ||qdd||^2
    s.t. H qdd + C = S^T tau + J_c^T G lambda        (floating rows: zero actuation)
         -tau_max <= tau <= tau_max                  (actuator effort limits)
         qdd_lo(q, v) <= qdd <= qdd_hi(q, v)         (joint position + velocity limits)
         P_c (J_c qdd + Jdot_c v) = -k_c P_c J_c v    (contact points, or the
                                                      velocity-bound form of the gain QP)
         J_d qdd >= b_d(d, ddot)                     (self-collision velocity dampers)
         lambda >= 0

The paper's first priority level (constraints: joint, velocity and torque limits,
self-collision avoidance, the equation of motion) and second level (set-point tasks in a
weighted sum) map one to one onto the constraints and the cost above.

Two equivalent formulations (config.formulation, "auto" = "eliminated" with DAQP, "tau"
otherwise):
  "eliminated": x = (qdd, lambda); tau = H_a qdd + C_a - (J^T G)_a lambda is
      substituted (actuated rows of the equation of motion), the unactuated rows stay as
      equality constraints, the torque box becomes linear inequality rows.
  "tau": x = (qdd, tau, lambda); the full equation of motion is an equality, the torque
      box is a simple bound.

All quantities are in Drake's generalized-velocity frame (floating base [w_WB; v_WB] in
the world frame); Jacobians, friction generators and contact forces are in the world.

The MathematicalProgram is built once per structure (the contact points and the number of
self-collision pairs) and cached; each tick only updates coefficients and bounds in place
(the task set does not enter the structure: the cost Hessian is dense anyway). solve()
never raises. See docs/tasks.md.
"""

import dataclasses
import math
import time
from collections import OrderedDict
from typing import Optional, Sequence, Union

import numpy as np
from pydrake.multibody.tree import JacobianWrtVariable, JointActuatorIndex, JointIndex
from pydrake.solvers import MathematicalProgram

from fall_diagram.gain_qp import ContactPoint, friction_cone_generators
from fall_diagram.qp_common import (  # noqa: F401 - available_solvers re-exported
    QpSolverConfig,
    available_solvers,
    make_solver,
    solve_program,
)
from fall_diagram.tasks import Task

__all__ = [
    "ContactPoint",
    "PreImpactQp",
    "PreImpactQpConfig",
    "PreImpactSolution",
    "available_solvers",
    "geometry_pairs_by_name",
]

_kV = JacobianWrtVariable.kV


# --------------------------------------------------------------------------------------
# Configuration and data types
# --------------------------------------------------------------------------------------


@dataclasses.dataclass
class PreImpactQpConfig(QpSolverConfig):
    """Every weight, bound and option of the pre-impact QP (SI units)."""

    # "eliminated" (x = (qdd, lambda), tau substituted), "tau" (x = (qdd, tau, lambda)) or
    # "auto": "eliminated" with DAQP, "tau" with any other solver (the faster of the two
    # for each, docs/tasks.md).
    formulation: str = "auto"
    # Number of generators of the linearized friction cone per contact point (Ng).
    num_generators: int = 4
    # Coulomb friction coefficient mu of the linearized cone.
    friction_coefficient: float = 0.7
    # Contact rows: "acceleration" = the contact points do not accelerate,
    # P (J_c qdd + Jdot_c v) = -contact_velocity_gain P J_c v (equality); "velocity" = the
    # gain QP's eq. (11): |P (J_c v + dT (J_c qdd + Jdot_c v))| <= contact_velocity_bound.
    # P: an orthonormal basis of the rigid-motion subspace of each body's points (6 rows
    # for >= 3 non-collinear points, 5 for a line (an edge: free to roll about it), 3 for
    # a single point), so redundant points never make redundant rows.
    contact_mode: str = "acceleration"
    # k_c (1/s) of the acceleration mode: damps a residual contact-point velocity.
    contact_velocity_gain: float = 0.0
    # vbar of the velocity mode (m/s).
    contact_velocity_bound: float = 0.01
    # Delta T: the control period (s); the step of the velocity-mode contact rows, of the
    # joint-limit damper and of the self-collision dampers.
    control_period: float = 0.005
    # w_tau: regularisation of the actuator torques (1/(N m)^2).
    torque_weight: float = 1e-5
    # w_lambda: regularisation of the friction-cone coefficients (1/N^2).
    lambda_weight: float = 1e-6
    # w_qdd: regularisation of the generalized accelerations (keeps the Hessian definite).
    qdd_weight: float = 1e-6
    # Box on every generalized acceleration (rad/s^2 or m/s^2); None = no box.
    qdd_bound: Optional[float] = 1000.0
    # The torque box is torque_limit_scale * the actuators' effort limits.
    torque_limit_scale: float = 1.0
    # Joint position limits as acceleration bounds (every single-dof joint with limits).
    joint_limits: bool = True
    # "horizon": q_min + m <= q + v h + qdd h^2 / 2 <= q_max - m (h = joint_limit_horizon,
    # m = joint_limit_margin); "damper": the velocity damper of the next velocity,
    # v + qdd dT >= -xi (d - d_s) / (d_i - d_s) when d = q - q_min < d_i (and mirrored).
    joint_limit_mode: str = "horizon"
    # h of the horizon mode (s).
    joint_limit_horizon: float = 0.1
    # Margin m inside the joint limits (rad), both modes (added to d_s in damper mode).
    joint_limit_margin: float = 0.0
    # d_i of the damper mode (rad): the damper acts closer than this to a limit.
    joint_damper_interaction_distance: float = 0.1
    # d_s of the damper mode (rad): the damper stops the joint at this distance.
    joint_damper_safety_distance: float = 0.01
    # xi of the damper mode (rad/s): allowed approach speed at d = d_i.
    joint_damper_gain: float = 0.5
    # Joint velocity limits as acceleration bounds: |v + qdd h_v| <= scale * v_max.
    velocity_limits: bool = True
    # h_v (s); None = control_period.
    velocity_limit_horizon: Optional[float] = None
    # scale applied to the model's velocity limits.
    velocity_limit_scale: float = 1.0
    # Self-collision dampers (pairs given to solve()): d_i (m), active below it.
    self_collision_interaction_distance: float = 0.05
    # d_s (m): the damper stops the approach at this distance.
    self_collision_safety_distance: float = 0.01
    # xi (m/s): ddot + dT d_ddot >= -xi (d - d_s) / (d_i - d_s); None = automatic: set
    # on entry into the interaction zone to the approach speed (d_i - d_s)/(d - d_s) + the
    # offset below, so that the damper is feasible when it switches on (Tasks' CollisionConstr).
    self_collision_damping: Optional[float] = None
    # xi offset of the automatic damping (m/s).
    self_collision_damping_offset: float = 0.1
    # When the QP fails (infeasible, inaccurate), solve it once more without the joint
    # position / velocity limit bounds and the self-collision dampers (the acceleration
    # box, torque limits, dynamics and contacts kept); such a solution has
    # limits_relaxed = True and status "<status>_limits_relaxed". False: the paper's hard
    # constraints, the tick fails.
    relax_limits_on_failure: bool = True
    # (the solver fields: QpSolverConfig, solver "auto" by default)


@dataclasses.dataclass
class PreImpactSolution:
    """Result of one PreImpactQp.solve() tick. Arrays are None when no solution exists."""

    success: bool
    status: str
    qdd: Optional[np.ndarray] = None  # (nv,) generalized accelerations
    tau: Optional[np.ndarray] = None  # (num_actuators,) torques, plant actuator order
    lambda_: Optional[np.ndarray] = None  # (Nc*Ng,) friction-cone coefficients, N
    contact_forces_W: Optional[np.ndarray] = None  # (Nc, 3) force on the robot per point
    cost: float = math.nan  # optimal cost, including the constant term
    task_costs: dict = dataclasses.field(default_factory=dict)  # name -> weighted cost
    task_terms: dict = dataclasses.field(default_factory=dict)  # name -> TaskTerm
    qdd_lower: Optional[np.ndarray] = None  # (nv,) acceleration bounds used this tick
    qdd_upper: Optional[np.ndarray] = None
    self_collision_distances: Optional[np.ndarray] = None  # (num pairs,) signed, m
    iterations: Optional[int] = None  # solver iterations when the solver reports them
    dynamics_time: float = 0.0  # s, H, C, contact Jacobians (part of update_time)
    task_time: float = 0.0  # s, evaluating the tasks (part of update_time)
    update_time: float = 0.0  # s, everything before the solver call
    solve_time: float = 0.0  # s, the solver call only (wall clock)
    solver_reported_time: Optional[float] = None  # s, as reported by the solver itself
    total_time: float = 0.0  # s, the whole solve() call
    constraint_violation: float = math.nan  # worst relative violation of the constraints
    program_built: bool = False  # True when this tick built a new MathematicalProgram
    program_id: int = -1  # identity of the cached program used (build counter)
    # True when the first attempt failed and this solution ignores the joint position /
    # velocity limits and the self-collision dampers (config.relax_limits_on_failure)
    limits_relaxed: bool = False


def geometry_pairs_by_name(inspector, pairs: Sequence[tuple]) -> list:
    """[(GeometryId, GeometryId)] of named proximity geometries.

    Names are the inspector's ("hrp4::r_wrist_hand") or their part after the last "::"
    ("r_wrist_hand"); only geometries with a proximity role are considered.
    Raises ValueError for a name that matches none or several.
    """
    by_name: dict = {}
    for gid in inspector.GetAllGeometryIds():
        if inspector.GetProximityProperties(gid) is None:
            continue
        full = inspector.GetName(gid)
        for key in {full, full.split("::")[-1]}:
            by_name.setdefault(key, []).append(gid)

    def one(name):
        ids = by_name.get(name, [])
        if len(ids) != 1:
            raise ValueError(f"{len(ids)} proximity geometries named {name!r}")
        return ids[0]

    return [(one(a), one(b)) for a, b in pairs]


def _rigid_basis(P: np.ndarray) -> np.ndarray:
    """(k, 3, r) orthonormal basis of the point-velocity space of a rigid body.

    P: (3, k) points in the body frame. Point velocities are M [w; v_c] with block
    M_i = [-[p_i - c]x, I]; the basis spans range(M) (r = 6, 5 or 3)."""
    k = P.shape[1]
    r_ = P - P.mean(axis=1, keepdims=True)
    M = np.zeros((3 * k, 6))
    for i in range(k):
        x, y, z = r_[:, i]
        M[3 * i:3 * i + 3, :3] = -np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
        M[3 * i:3 * i + 3, 3:] = np.eye(3)
    U, s, _ = np.linalg.svd(M, full_matrices=False)
    r = int(np.sum(s > 1e-6 * s[0]))
    return U[:, :r].reshape(k, 3, r).copy()


# --------------------------------------------------------------------------------------
# One cached program
# --------------------------------------------------------------------------------------


class _Program:
    """A MathematicalProgram for one structure, updated in place each tick."""

    def __init__(self, o: "PreImpactQp", key, groups, nc: int, npairs: int, build_id: int):
        cfg = o.config
        self.key = key
        self.build_id = build_id
        self.groups = groups  # list of (frame, P (3 x k), Jc rows (3k,), basis (k,3,r))
        self.nc = nc
        self.npairs = npairs
        ng = cfg.num_generators
        self.nl = nl = nc * ng
        self.nr = nr = sum(b.shape[2] for _, _, _, b in groups)  # contact rows
        nv, na, nF = o.nv, o.na, o.nF
        tau_form = o._tau_form
        self.iq = slice(0, nv)
        if tau_form:
            self.it = slice(nv, nv + na)
            self.il = slice(nv + na, nv + na + nl)
        else:
            self.it = None
            self.il = slice(nv, nv + nl)
        self.n = n = nv + (na if tau_form else 0) + nl
        acc = o._acc_mode
        # equality rows: [dynamics (all rows for "tau", unactuated for "eliminated")]
        #                [contact rows (acceleration mode)]
        ndyn = nv if tau_form else nF
        self.r_dyn = slice(0, ndyn)
        self.r_ceq = slice(ndyn, ndyn + (nr if acc else 0))
        self.neq = self.r_ceq.stop
        # inequality rows: [torque box (eliminated)] [contact rows (velocity)] [pairs]
        r = 0
        self.r_tau = None
        if not tau_form and na:
            self.r_tau = slice(0, na)
            r = na
        self.r_cin = slice(r, r + (0 if acc else nr))
        r = self.r_cin.stop
        self.r_sc = slice(r, r + npairs)
        self.m = r + npairs
        self.Aeq = np.zeros((self.neq, n), order="F")
        self.beq = np.zeros(self.neq)
        if tau_form:  # -S^T tau in the dynamics rows, constant
            self.Aeq[o.act_v, self.it.start + np.arange(na)] = -1.0
        self.A = np.zeros((self.m, n), order="F")
        self.lb = np.full(self.m, -np.inf)
        self.ub = np.full(self.m, np.inf)
        prog = MathematicalProgram()
        self.prog = prog
        x = prog.NewContinuousVariables(n, "x")
        self.x = x
        self.eq = prog.AddLinearEqualityConstraint(
            np.ones((self.neq, n)), np.zeros(self.neq), x) if self.neq else None
        self.lin = prog.AddLinearConstraint(
            np.ones((self.m, n)), np.full(self.m, -1.0), np.full(self.m, 1.0), x) \
            if self.m else None
        xl = np.full(n, -np.inf)
        xu = np.full(n, np.inf)
        xl[self.il] = 0.0
        if tau_form:
            xl[self.it] = -o.tau_max
            xu[self.it] = o.tau_max
        self.xl, self.xu = xl, xu
        self.bbox = prog.AddBoundingBoxConstraint(xl, xu, x)
        dg = np.zeros(n)
        dg[self.iq] = 2.0 * cfg.qdd_weight
        dg[self.il] = 2.0 * cfg.lambda_weight
        if tau_form:
            dg[self.it] = 2.0 * cfg.torque_weight
        self.dg = dg
        self.diag = np.diag_indices(n)
        self.Q = np.zeros((n, n))
        self.bq = np.zeros(n)
        self.cost = prog.AddQuadraticCost(np.eye(n), np.zeros(n), 0.0, x, is_convex=True)
        self.Jc = np.zeros((3 * nc, nv))
        self.Jdv = np.zeros(3 * nc)
        self.Ac = np.zeros((nr, nv))
        self.bc = np.zeros(nr)
        self.normals = None
        self.Gb = np.zeros((3 * nc, nl))
        self.x_prev = None
        self.pair_ids = None
        self.xi = np.full(npairs, np.nan)  # automatic self-collision damping per pair

    def set_normals(self, normals: np.ndarray, mu: float, ng: int) -> None:
        if self.normals is not None and np.array_equal(normals, self.normals):
            return
        self.normals = normals.copy()
        for i in range(self.nc):
            self.Gb[3 * i:3 * i + 3, ng * i:ng * (i + 1)] = \
                friction_cone_generators(normals[i], mu, ng)


# --------------------------------------------------------------------------------------
# The QP
# --------------------------------------------------------------------------------------


class PreImpactQp:
    """The pre-impact whole-body QP (paper IV) for one plant.

    plant: a finalized MultibodyPlant (double). tasks: the default task list of solve().
    Construction raises ValueError on a bad configuration; solve() never raises.
    """

    def __init__(self, plant, config: Optional[PreImpactQpConfig] = None,
                 tasks: Optional[Sequence[Task]] = None):
        self.plant = plant
        self.config = cfg = config if config is not None else PreImpactQpConfig()
        if not plant.is_finalized():
            raise ValueError("PreImpactQp: the plant must be finalized")
        if cfg.formulation not in ("auto", "eliminated", "tau"):
            raise ValueError(f"PreImpactQp: unknown formulation {cfg.formulation!r}")
        if cfg.contact_mode not in ("acceleration", "velocity"):
            raise ValueError(f"PreImpactQp: unknown contact_mode {cfg.contact_mode!r}")
        if cfg.joint_limit_mode not in ("horizon", "damper"):
            raise ValueError(f"PreImpactQp: unknown joint_limit_mode "
                             f"{cfg.joint_limit_mode!r}")
        if cfg.num_generators < 3:
            raise ValueError("PreImpactQp: num_generators must be >= 3")
        for name in ("control_period", "joint_limit_horizon"):
            if not getattr(cfg, name) > 0:
                raise ValueError(f"PreImpactQp: {name} must be > 0")
        if cfg.velocity_limit_horizon is not None and not cfg.velocity_limit_horizon > 0:
            raise ValueError("PreImpactQp: velocity_limit_horizon must be > 0")
        if not (cfg.joint_damper_interaction_distance > cfg.joint_damper_safety_distance):
            raise ValueError("PreImpactQp: joint damper d_i must exceed d_s")
        if not (cfg.self_collision_interaction_distance > cfg.self_collision_safety_distance):
            raise ValueError("PreImpactQp: self-collision d_i must exceed d_s")
        if min(cfg.qdd_weight, cfg.lambda_weight, cfg.torque_weight) < 0:
            raise ValueError("PreImpactQp: weights must be >= 0")
        self._solver_name, self._solver, self._options, self.solver_available = make_solver(
            cfg.solver, cfg.use_tuned_solver_defaults, cfg.solver_options, "PreImpactQp")
        self.formulation = cfg.formulation if cfg.formulation != "auto" else (
            "eliminated" if self._solver_name == "daqp" else "tau")
        self._tau_form = self.formulation == "tau"
        self._qdd_box = cfg.qdd_bound is not None and math.isfinite(cfg.qdd_bound)
        self._acc_mode = cfg.contact_mode == "acceleration"
        self.tasks = list(tasks or [])
        self.nv = nv = plant.num_velocities()
        self.na = na = plant.num_actuators()
        act_v, effort, names = [], [], []
        for i in range(na):
            act = plant.get_joint_actuator(JointActuatorIndex(i))
            j = act.joint()
            if j.num_velocities() != 1:
                raise ValueError(f"PreImpactQp: actuator {act.name()} is not on a 1-dof joint")
            names.append(act.name())
            act_v.append(j.velocity_start())
            effort.append(act.effort_limit())
        self.actuator_names = tuple(names)
        self.act_v = np.array(act_v, dtype=int)
        self.tau_max = cfg.torque_limit_scale * np.array(effort, dtype=float)
        self.v_F = np.array(sorted(set(range(nv)) - set(act_v)), dtype=int)
        self.nF = len(self.v_F)
        # single-dof joints with limits (position and / or velocity)
        qlo, qhi = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
        vlo, vhi = plant.GetVelocityLowerLimits(), plant.GetVelocityUpperLimits()
        jq, jv = [], []
        joints = [plant.get_joint(JointIndex(i)) for i in range(plant.num_joints())]
        for j in joints:
            if j.num_positions() == 1 and j.num_velocities() == 1:
                jq.append(j.position_start())
                jv.append(j.velocity_start())
        self.jl_q = np.array(jq, dtype=int)
        self.jl_v = np.array(jv, dtype=int)
        m = cfg.joint_limit_margin
        self.q_min = qlo[self.jl_q] + m
        self.q_max = qhi[self.jl_q] - m
        self.v_min = cfg.velocity_limit_scale * vlo[self.jl_v]
        self.v_max = cfg.velocity_limit_scale * vhi[self.jl_v]
        self._damped = []
        if cfg.include_joint_damping:
            for j in joints:
                if j.num_velocities() > 0 and np.any(j.default_damping_vector() != 0):
                    self._damped.append(j)
        self._world = plant.world_frame()
        self._cache: OrderedDict = OrderedDict()
        self._geom_cache: dict = {}
        self.num_builds = 0
        self.num_ticks = 0
        self.last_program: Optional[_Program] = None

    # ---------------------------------------------------------------------------------
    @property
    def solver_name(self) -> str:
        return self._solver_name

    @property
    def num_cached_programs(self) -> int:
        return len(self._cache)

    def reset(self) -> None:
        """Forget warm starts and self-collision damping state (programs stay cached)."""
        for p in self._cache.values():
            p.x_prev = None
            p.xi[:] = np.nan

    def clear_cache(self) -> None:
        self._cache.clear()
        self.last_program = None

    def _resolve_frame(self, name: str):
        plant = self.plant
        if plant.HasBodyNamed(name):
            return plant.GetBodyByName(name).body_frame()
        if plant.HasFrameNamed(name):
            return plant.GetFrameByName(name)
        raise ValueError(f"no body or frame named {name!r}")

    def structure_key(self, contact_points, npairs: int = 0, p_all=None):
        """Cache key: the contact (frame, p_BC) pairs and the number of self-collision pairs."""
        if p_all is None:
            p_all = np.array([np.asarray(c.p_BC, dtype=float).reshape(3)
                              for c in contact_points]).reshape(-1, 3)
        names = tuple(c.body_name for c in contact_points)
        return (names, np.ascontiguousarray(p_all, dtype=float).tobytes(), int(npairs))

    def _get_program(self, contact_points, p_all, npairs):
        key = self.structure_key(contact_points, npairs, p_all)
        prog = self._cache.get(key)
        if prog is not None:
            self._cache.move_to_end(key)
            return prog, False
        grouped: OrderedDict = OrderedDict()
        for i, (name, p) in enumerate(zip(key[0], p_all)):
            grouped.setdefault(name, []).append((i, p))
        groups = []
        for name, lst in grouped.items():
            frame = self._resolve_frame(name)
            P = np.array([p for _, p in lst], dtype=float).T.copy()
            idx = np.array([i for i, _ in lst], dtype=int)
            rows = (3 * idx[:, None] + np.arange(3)[None, :]).ravel()
            groups.append((frame, P, rows, _rigid_basis(P)))
        self.num_builds += 1
        prog = _Program(self, key, groups, len(contact_points), npairs, self.num_builds)
        self._cache[key] = prog
        while len(self._cache) > max(1, self.config.max_cached_programs):
            self._cache.popitem(last=False)
        return prog, True

    def _geometry(self, inspector, gid):
        """(body frame, X_BG) of a geometry, cached."""
        g = self._geom_cache.get(gid)
        if g is None:
            body = self.plant.GetBodyFromFrameId(inspector.GetFrameId(gid))
            if body is None:
                raise ValueError(f"geometry {gid} is not on a body of the plant")
            g = (body.body_frame(), inspector.GetPoseInFrame(gid))
            self._geom_cache[gid] = g
        return g

    # ---------------------------------------------------------------------------------
    @staticmethod
    def _fail(status, t0, **kw) -> PreImpactSolution:
        sol = PreImpactSolution(success=False, status=status, **kw)
        sol.total_time = time.perf_counter() - t0
        return sol

    def solve(self, plant_context, contact_points=(), tasks: Optional[Sequence[Task]] = None,
              self_collision_pairs=None, query_object=None) -> PreImpactSolution:
        """One control tick at the state stored in plant_context.

        contact_points: sequence of ContactPoint (may be empty). tasks: the set-point tasks
        (None: the constructor's list); inactive or zero-weight tasks are skipped.
        self_collision_pairs: [(GeometryId, GeometryId)] of robot geometries (see
        geometry_pairs_by_name), needs query_object, a QueryObject evaluated at the same
        configuration as plant_context. Never raises.
        """
        t0 = time.perf_counter()
        self.num_ticks += 1
        try:
            return self._solve(plant_context, contact_points, tasks, self_collision_pairs,
                               query_object, t0)
        except Exception as exc:  # noqa: BLE001 - the caller keeps its last command
            return self._fail(f"exception: {type(exc).__name__}: {exc}", t0)

    def _joint_limit_bounds(self, q, v):
        """(lo, hi) of qdd on the limited single-dof joints."""
        cfg = self.config
        qj, vj = q[self.jl_q], v[self.jl_v]
        lo = np.full(qj.shape, -np.inf)
        hi = np.full(qj.shape, np.inf)
        with np.errstate(invalid="ignore"):
            if cfg.joint_limits:
                if cfg.joint_limit_mode == "horizon":
                    h = cfg.joint_limit_horizon
                    lo_p = 2.0 * (self.q_min - qj - vj * h) / (h * h)
                    hi_p = 2.0 * (self.q_max - qj - vj * h) / (h * h)
                else:
                    di = cfg.joint_damper_interaction_distance
                    ds = cfg.joint_damper_safety_distance
                    xi, dT = cfg.joint_damper_gain, cfg.control_period
                    d_lo = qj - self.q_min
                    d_hi = self.q_max - qj
                    lo_p = np.where(d_lo < di, (-xi * (d_lo - ds) / (di - ds) - vj) / dT,
                                    -np.inf)
                    hi_p = np.where(d_hi < di, (xi * (d_hi - ds) / (di - ds) - vj) / dT,
                                    np.inf)
                lo_p = np.where(np.isnan(lo_p), -np.inf, lo_p)
                hi_p = np.where(np.isnan(hi_p), np.inf, hi_p)
            else:
                lo_p = lo.copy()
                hi_p = hi.copy()
            if cfg.velocity_limits:
                hv = cfg.velocity_limit_horizon or cfg.control_period
                lo = np.maximum(lo_p, (self.v_min - vj) / hv)
                hi = np.minimum(hi_p, (self.v_max - vj) / hv)
                lo = np.where(np.isnan(lo), lo_p, lo)
                hi = np.where(np.isnan(hi), hi_p, hi)
            else:
                lo, hi = lo_p, hi_p
        # conflicting position and velocity bounds (a state already beyond a limit): the
        # position bounds win; conflicting position bounds: their midpoint
        bad = lo > hi
        if bad.any():
            lo[bad], hi[bad] = lo_p[bad], hi_p[bad]
            bad = lo > hi
            mid = 0.5 * (lo + hi)
            lo[bad] = hi[bad] = mid[bad]
        return lo, hi

    def _solve(self, ctx, contact_points, tasks, pairs, query_object, t0):
        cfg = self.config
        plant = self.plant
        nv = self.nv
        W = self._world
        # ---------------- inputs
        try:
            contact_points = list(contact_points or [])
            nc = len(contact_points)
            pn = np.array([(c.p_BC, c.normal_W) for c in contact_points],
                          dtype=float).reshape(nc, 2, 3)
            pairs = [tuple(p) for p in (pairs or [])]
            if any(len(p) != 2 for p in pairs):
                raise ValueError("self_collision_pairs must be pairs of GeometryId")
            tasks = list(self.tasks if tasks is None else tasks)
        except (ValueError, TypeError, AttributeError) as exc:
            return self._fail(f"bad_input: {exc}", t0)
        if pairs and query_object is None:
            return self._fail("bad_input: self_collision_pairs need a query_object", t0)
        q = plant.GetPositions(ctx)
        v = plant.GetVelocities(ctx)
        if not (np.isfinite(q).all() and np.isfinite(v).all() and np.isfinite(pn).all()):
            return self._fail("nan_input", t0)
        normals = pn[:, 1]
        nn = np.sqrt(np.einsum("ij,ij->i", normals, normals))
        if nc and nn.min() < 1e-9:
            return self._fail("bad_input: zero contact normal", t0)
        normals = normals / nn[:, None] if nc else normals
        if not self.solver_available:
            return self._fail(f"solver_unavailable: {cfg.solver}", t0)
        try:
            prog, built = self._get_program(contact_points, pn[:, 0], len(pairs))
        except ValueError as exc:
            return self._fail(f"bad_input: {exc}", t0)
        common = dict(program_built=built, program_id=prog.build_id)

        # ---------------- dynamics and contact terms (world frame, Drake's v)
        t_dyn0 = time.perf_counter()
        H = plant.CalcMassMatrix(ctx)
        C = plant.CalcBiasTerm(ctx) - plant.CalcGravityGeneralizedForces(ctx)
        for j in self._damped:
            s0, m_ = j.velocity_start(), j.num_velocities()
            C[s0:s0 + m_] += j.GetDampingVector(ctx) * v[s0:s0 + m_]
        Jc, Jdv, Ac, bc = prog.Jc, prog.Jdv, prog.Ac, prog.bc
        r0 = 0
        for frame, P, rows, basis in prog.groups:
            Jc[rows] = plant.CalcJacobianTranslationalVelocity(ctx, _kV, frame, P, W, W)
            Jdv[rows] = plant.CalcBiasTranslationalAcceleration(
                ctx, _kV, frame, P, W, W).T.ravel()
            R = frame.CalcRotationMatrixInWorld(ctx).matrix()
            k, _, r = basis.shape
            Pw = np.einsum("ab,kbr->kar", R, basis).reshape(3 * k, r).T  # (r, 3k)
            Ac[r0:r0 + r] = Pw @ Jc[rows]
            bc[r0:r0 + r] = Pw @ Jdv[rows]
            r0 += r
        prog.set_normals(normals, cfg.friction_coefficient, cfg.num_generators)
        JtG = Jc.T @ prog.Gb  # (nv, nl)
        t_dyn1 = time.perf_counter()

        # ---------------- tasks -> cost rows  (sum_k || sqrt(w_k) (J_k qdd - y_k) ||^2)
        task_rows, task_rhs, task_w, used = [], [], [], []
        names_seen: dict = {}
        for task in tasks:
            if not task.active or task.weight <= 0:
                continue
            try:
                term = task.evaluate(plant, ctx)
                des = task.desired_acceleration(term)
                w = task.row_weight_vector(term.dim)
            except Exception as exc:  # noqa: BLE001
                return self._fail(f"task_error: {task.name}: {type(exc).__name__}: {exc}",
                                  t0, **common)
            name = task.name
            if name in names_seen:
                names_seen[name] += 1
                name = f"{name}#{names_seen[name]}"
            else:
                names_seen[name] = 0
            task_rows.append(term.J)
            task_rhs.append(des - term.Jdot_v)
            task_w.append(w)
            used.append((name, task, term))
        t_task1 = time.perf_counter()

        # ---------------- coefficients
        iq, il = prog.iq, prog.il
        Q, bq = prog.Q, prog.bq
        Q[:] = 0.0
        bq[:] = 0.0
        c0 = 0.0
        if task_rows:
            At = np.vstack(task_rows)
            yt = np.concatenate(task_rhs)
            wt = np.concatenate(task_w)
            WA = At * wt[:, None]
            Q[iq, iq] = 2.0 * (At.T @ WA)
            bq[iq] = -2.0 * (WA.T @ yt)
            c0 = float(yt @ (wt * yt))
        Ha = H[self.act_v]
        Ca = C[self.act_v]
        wtau = cfg.torque_weight
        Aeq, beq, A, lb, ub = prog.Aeq, prog.beq, prog.A, prog.lb, prog.ub
        if self._tau_form:
            Aeq[prog.r_dyn, iq] = H
            Aeq[prog.r_dyn, il] = -JtG
            beq[prog.r_dyn] = -C
        else:
            Aeq[prog.r_dyn, iq] = H[self.v_F]
            Aeq[prog.r_dyn, il] = -JtG[self.v_F]
            beq[prog.r_dyn] = -C[self.v_F]
            if prog.r_tau is not None:
                A[prog.r_tau, iq] = Ha
                A[prog.r_tau, il] = -JtG[self.act_v]
                lb[prog.r_tau] = -self.tau_max - Ca
                ub[prog.r_tau] = self.tau_max - Ca
            if wtau > 0:
                # w_tau ||T x + Ca||^2 with T = [H_a, -(J^T G)_a]
                T = np.hstack([Ha, -JtG[self.act_v]])
                Q[:prog.n, :prog.n] += (2.0 * wtau) * (T.T @ T)
                bq += (2.0 * wtau) * (T.T @ Ca)
                c0 += wtau * float(Ca @ Ca)
        Q[prog.diag] += prog.dg
        vc = Ac @ v
        if self._acc_mode:
            Aeq[prog.r_ceq, iq] = Ac
            beq[prog.r_ceq] = -bc - cfg.contact_velocity_gain * vc
        else:
            dT, vbar = cfg.control_period, cfg.contact_velocity_bound
            A[prog.r_cin, iq] = Ac
            lb[prog.r_cin] = (-vbar - vc) / dT - bc
            ub[prog.r_cin] = (vbar - vc) / dT - bc
        # joint position / velocity limits and the acceleration box -> simple bounds on qdd
        qlo = np.full(nv, -np.inf)
        qhi = np.full(nv, np.inf)
        if cfg.qdd_bound is not None and math.isfinite(cfg.qdd_bound):
            qlo[:] = -cfg.qdd_bound
            qhi[:] = cfg.qdd_bound
        jlo, jhi = self._joint_limit_bounds(q, v)
        # the acceleration box wins over a joint-limit bound beyond it
        box_lo, box_hi = qlo[self.jl_v], qhi[self.jl_v]
        qlo[self.jl_v] = np.clip(jlo, box_lo, box_hi)
        qhi[self.jl_v] = np.clip(jhi, box_lo, box_hi)
        xl, xu = prog.xl, prog.xu
        xl[iq] = qlo
        xu[iq] = qhi
        # self-collision velocity dampers
        dists = None
        if pairs:
            dists = self._self_collision_rows(prog, ctx, pairs, query_object, v)
        if not (np.isfinite(Q).all() and np.isfinite(bq).all() and np.isfinite(Aeq).all()
                and np.isfinite(beq).all() and np.isfinite(A).all()
                and not np.isnan(lb).any() and not np.isnan(ub).any()
                and not np.isnan(xl).any() and not np.isnan(xu).any()):
            return self._fail("nan_input", t0, **common)
        prog.cost.evaluator().UpdateCoefficients(Q.T, bq, c0, is_convex=True)
        if prog.eq is not None:
            prog.eq.evaluator().UpdateCoefficients(Aeq, beq)
        if prog.lin is not None:
            prog.lin.evaluator().UpdateCoefficients(A, lb, ub)
        prog.bbox.evaluator().set_bounds(xl, xu)
        t_upd1 = time.perf_counter()
        common.update(dynamics_time=t_dyn1 - t_dyn0, task_time=t_task1 - t_dyn1,
                      update_time=t_upd1 - t0, qdd_lower=qlo.copy(), qdd_upper=qhi.copy(),
                      self_collision_distances=dists)

        # ---------------- solve
        status, xs = self._attempt(prog, common)
        relaxed = False
        if xs is None and cfg.relax_limits_on_failure and (
                cfg.joint_limits or cfg.velocity_limits or pairs):
            # second attempt without the joint position / velocity bounds and the
            # self-collision dampers (the acceleration box, torque limits, dynamics and
            # contacts stay)
            xl[iq] = -cfg.qdd_bound if self._qdd_box else -np.inf
            xu[iq] = cfg.qdd_bound if self._qdd_box else np.inf
            prog.bbox.evaluator().set_bounds(xl, xu)
            if pairs:
                A[prog.r_sc] = 0.0
                lb[prog.r_sc] = -np.inf
                prog.lin.evaluator().UpdateCoefficients(A, lb, ub)
            first_status, first_time = status, common["solve_time"]
            status, xs = self._attempt(prog, common)
            common["solve_time"] += first_time
            if xs is None:
                status = first_status
            else:
                relaxed = True
                status = f"{status}_limits_relaxed"
        if xs is None:
            return self._fail(status, t0, **common)
        prog.x_prev = xs.copy()
        qdd = xs[iq].copy()
        lam = xs[il].copy()
        if self._tau_form:
            tau = xs[prog.it].copy()
        else:
            tau = Ha @ qdd + Ca - JtG[self.act_v] @ lam
        forces = (prog.Gb @ lam).reshape(prog.nc, 3)
        task_costs = {name: task.cost(term, qdd) for name, task, term in used}
        sol = PreImpactSolution(
            success=True, status=status, qdd=qdd, tau=tau, lambda_=lam,
            contact_forces_W=forces, cost=0.5 * float(xs @ (Q @ xs)) + float(bq @ xs) + c0,
            task_costs=task_costs, task_terms={name: term for name, _, term in used},
            limits_relaxed=relaxed, **common)
        sol.total_time = time.perf_counter() - t0
        return sol

    def _attempt(self, prog, common):
        """One solver call on prog: (status, x or None); fills the timings of common."""
        self.last_program = prog
        out = solve_program(self._solver, self._options, prog, self.config.warm_start,
                            self.config.violation_tolerance, common)
        common.pop("optimal_cost", None)  # this QP reports its cost with the constant term
        return out

    def signed_distance_terms(self, plant_context, query_object, pairs):
        """(d, J_d, Jdot_v_d) of robot geometry pairs [(GeometryId A, GeometryId B)].

        d: (np,) signed distances (SceneGraph, unfiltered); J_d: (np, nv), d_dot = J_d v,
        the witness-point Jacobians along the witness normal n (from B toward A):
        J_d = n^T (J_Ca - J_Cb) with the witness points Ca, Cb fixed in their bodies;
        Jdot_v_d = n . (a_vp,Ca - a_vp,Cb) (the rotation of n is neglected). Raises on a
        geometry that is not on a body of the plant or a shape pair SceneGraph cannot
        handle.
        """
        plant, W = self.plant, self._world
        ctx = plant_context
        inspector = query_object.inspector()
        npairs = len(pairs)
        d = np.empty(npairs)
        J = np.empty((npairs, self.nv))
        b = np.empty(npairs)
        for i, (ga, gb) in enumerate(pairs):
            sdp = query_object.ComputeSignedDistancePairClosestPoints(ga, gb)
            n = np.asarray(sdp.nhat_BA_W, dtype=float).reshape(3)
            if sdp.id_A == ga:
                p_a, p_b = sdp.p_ACa, sdp.p_BCb
            else:  # returned in the other order: the normal points toward gb
                p_a, p_b = sdp.p_BCb, sdp.p_ACa
                n = -n
            fa, X_a = self._geometry(inspector, ga)
            fb, X_b = self._geometry(inspector, gb)
            pa = X_a.multiply(np.asarray(p_a, dtype=float).reshape(3))
            pb = X_b.multiply(np.asarray(p_b, dtype=float).reshape(3))
            Ja = plant.CalcJacobianTranslationalVelocity(ctx, _kV, fa, pa, W, W)
            Jb = plant.CalcJacobianTranslationalVelocity(ctx, _kV, fb, pb, W, W)
            ba = plant.CalcBiasTranslationalAcceleration(ctx, _kV, fa, pa, W, W).reshape(3)
            bb = plant.CalcBiasTranslationalAcceleration(ctx, _kV, fb, pb, W, W).reshape(3)
            d[i] = float(sdp.distance)
            J[i] = n @ (Ja - Jb)
            b[i] = float(n @ (ba - bb))
        return d, J, b

    def _self_collision_rows(self, prog, ctx, pairs, query_object, v):
        """Write the damper rows J_d qdd >= lb_d; returns the signed distances."""
        cfg = self.config
        A, lb, ub = prog.A, prog.lb, prog.ub
        di = cfg.self_collision_interaction_distance
        ds = cfg.self_collision_safety_distance
        dT = cfg.control_period
        ids = tuple(pairs)
        if prog.pair_ids != ids:
            prog.pair_ids = ids
            prog.xi[:] = np.nan
        d, Jd, bd = self.signed_distance_terms(ctx, query_object, pairs)
        ddot = Jd @ v
        rows = np.arange(prog.r_sc.start, prog.r_sc.stop)
        A[rows, :] = 0.0
        ub[rows] = np.inf
        lb[rows] = -np.inf
        for i in range(len(pairs)):
            if not (d[i] < di and np.isfinite(Jd[i]).all()):
                prog.xi[i] = np.nan
                continue
            if cfg.self_collision_damping is not None:
                xi = cfg.self_collision_damping
            else:
                if np.isnan(prog.xi[i]):  # entering the interaction zone
                    gap = d[i] - ds
                    prog.xi[i] = cfg.self_collision_damping_offset + (
                        max(0.0, -ddot[i]) * (di - ds) / gap if gap > 1e-6 else 0.0)
                xi = prog.xi[i]
            A[rows[i], prog.iq] = Jd[i]
            lb[rows[i]] = (-xi * (d[i] - ds) / (di - ds) - ddot[i]) / dT - bd[i]
        return d
