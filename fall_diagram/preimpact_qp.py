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
from typing import Optional, Sequence

import numpy as np

from fall_diagram import qp_core as core
from fall_diagram.config import PreImpactQpConfig
from fall_diagram.qp_constraints import (
    ContactAccelerationRows,
    JointLimitBounds,
    SelfCollisionDampers,
)
from fall_diagram.qp_core import ContactPoint, available_solvers  # noqa: F401 - re-exported
from fall_diagram.tasks import Task

__all__ = [
    "ContactPoint",
    "PreImpactQp",
    "PreImpactQpConfig",
    "PreImpactSolution",
    "available_solvers",
    "geometry_pairs_by_name",
]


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
    # the tasks of the tick, for task_costs() (name, task, term)
    used_tasks: list = dataclasses.field(default_factory=list, repr=False)

    def task_costs(self) -> dict:
        """name -> the weighted cost of each task at this solution (for diagnostics: not
        computed in the control loop)."""
        return {name: task.cost(term, self.qdd) for name, task, term in self.used_tasks}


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


class _Program(core.QpProgram):
    """The pre-impact QP for one structure (contact points, number of pairs).

    Variables: qdd (nv), tau (na, "tau" formulation only), lambda (Nc Ng). Equalities: the
    equation of motion (every row for "tau", the unactuated rows for "eliminated"), the
    contact accelerations (acceleration mode). Inequalities: the torque box ("eliminated"),
    the contact velocities (velocity mode), the self-collision dampers."""

    def __init__(self, o: "PreImpactQp", contacts: core.ContactSet, npairs: int, build_id: int):
        cfg = o.config
        self.contacts = contacts
        self.contact_rows = ContactAccelerationRows(contacts)
        self.nr = nr = self.contact_rows.rows
        self.npairs = npairs
        nl = contacts.nc * cfg.num_generators
        tau_form, acc = o._tau_form, o._acc_mode
        nv, na = o.nv, o.actuators.na
        super().__init__(
            [("qdd", nv), ("tau", na if tau_form else 0), ("lam", nl)],
            [("dynamics", nv if tau_form else o.actuators.nF), ("contact", nr if acc else 0)],
            [("torque", 0 if tau_form else na), ("contact", 0 if acc else nr),
             ("pairs", npairs)],
            build_id)
        iq, it, il = self.var("qdd"), self.var("tau"), self.var("lam")
        if tau_form:  # -S^T tau in the dynamics rows, constant
            self.Aeq[o.actuators.act_v, it.start + np.arange(na)] = -1.0
            self.xl[it], self.xu[it] = -o.tau_max, o.tau_max
        self.xl[il] = 0.0
        dg = np.zeros(self.n)
        dg[iq] = 2.0 * cfg.qdd_weight
        dg[il] = 2.0 * cfg.lambda_weight
        if tau_form:
            dg[it] = 2.0 * cfg.torque_weight
        self.dg = dg
        self.xi = np.full(npairs, np.nan)  # automatic self-collision damping per pair


class PreImpactQp:
    """The pre-impact whole-body QP (paper IV) for one plant.

    plant: a finalized MultibodyPlant (double). tasks: the default task list of solve().
    Construction raises ValueError on a bad configuration; solve() never raises.
    """

    def __init__(self, plant, config: Optional[PreImpactQpConfig] = None,
                 tasks: Optional[Sequence[Task]] = None, *, control_period: float):
        """control_period: Delta T, the period of the controller's ticks (s): the step of
        the velocity-mode contact rows, of the joint-limit and self-collision dampers."""
        self.plant = plant
        self.config = cfg = config if config is not None else PreImpactQpConfig()
        self.control_period = float(control_period)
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
        if cfg.contact_tangents not in core.CONTACT_TANGENTS:
            raise ValueError(
                f"PreImpactQp: contact_tangents must be one of {core.CONTACT_TANGENTS}")
        if not self.control_period > 0:
            raise ValueError("PreImpactQp: control_period must be > 0")
        if not cfg.joint_limit_horizon > 0:
            raise ValueError("PreImpactQp: joint_limit_horizon must be > 0")
        if cfg.velocity_limit_horizon is not None and not cfg.velocity_limit_horizon > 0:
            raise ValueError("PreImpactQp: velocity_limit_horizon must be > 0")
        if not (cfg.joint_damper_interaction_distance > cfg.joint_damper_safety_distance):
            raise ValueError("PreImpactQp: joint damper d_i must exceed d_s")
        if not (cfg.self_collision_interaction_distance > cfg.self_collision_safety_distance):
            raise ValueError("PreImpactQp: self-collision d_i must exceed d_s")
        if min(cfg.qdd_weight, cfg.lambda_weight, cfg.torque_weight) < 0:
            raise ValueError("PreImpactQp: weights must be >= 0")
        self._solver_name, self._solver, self._options, self.solver_available = core.make_solver(
            cfg.solver, cfg.use_tuned_solver_defaults, cfg.solver_options, "PreImpactQp")
        self.formulation = cfg.formulation if cfg.formulation != "auto" else (
            "eliminated" if self._solver_name == "daqp" else "tau")
        self._tau_form = self.formulation == "tau"
        self._qdd_box = cfg.qdd_bound is not None and math.isfinite(cfg.qdd_bound)
        self._acc_mode = cfg.contact_mode == "acceleration"
        self.tasks = list(tasks or [])
        self.nv = plant.num_velocities()
        self.actuators = core.ActuatorMap(plant, "PreImpactQp")
        self.actuator_names = self.actuators.names
        self.tau_max = cfg.torque_limit_scale * self.actuators.effort
        self.limits = JointLimitBounds(plant, cfg, self.control_period)
        self.dampers = SelfCollisionDampers(plant, cfg, self.control_period)
        self._damped = core.damped_joints(plant) if cfg.include_joint_damping else []
        self._cache = core.ProgramCache(cfg.max_cached_programs)
        self.num_ticks = 0
        self.last_program: Optional[_Program] = None

    # ---------------------------------------------------------------------------------
    @property
    def solver_name(self) -> str:
        return self._solver_name

    @property
    def num_cached_programs(self) -> int:
        return len(self._cache)

    @property
    def num_builds(self) -> int:
        return self._cache.builds

    def reset(self) -> None:
        """Forget warm starts and self-collision damping state (programs stay cached)."""
        for p in self._cache.values():
            p.x_prev = None
            p.xi[:] = np.nan

    def clear_cache(self) -> None:
        self._cache.clear()
        self.last_program = None

    def signed_distance_terms(self, plant_context, query_object, pairs):
        """(d, J_d, Jdot_v_d) of robot geometry pairs (SelfCollisionDampers.distance_terms)."""
        return self.dampers.distance_terms(plant_context, query_object, pairs)

    def _program(self, contact_points, npairs: int):
        key = (core.ContactSet.key(contact_points), int(npairs))
        return self._cache.get(key, lambda build_id: _Program(
            self, core.ContactSet(self.plant, contact_points, self.config.num_generators,
                                  self.config.contact_tangents),
            npairs, build_id))

    # ---------------------------------------------------------------------------------
    @staticmethod
    def _fail(status, t0, **kw) -> PreImpactSolution:
        sol = PreImpactSolution(success=False, status=status, **kw)
        sol.total_time = time.perf_counter() - t0
        return sol

    def solve(self, plant_context, contact_points=(), tasks: Optional[Sequence[Task]] = None,
              self_collision_pairs=None, query_object=None,
              released_velocities: Optional[Sequence[int]] = None) -> PreImpactSolution:
        """One control tick at the state stored in plant_context.

        contact_points: sequence of ContactPoint (may be empty). tasks: the set-point tasks
        (None: the constructor's list); inactive or zero-weight tasks are skipped.
        self_collision_pairs: [(GeometryId, GeometryId)] of robot geometries (see
        geometry_pairs_by_name), needs query_object, a QueryObject evaluated at the same
        configuration as plant_context. released_velocities: plant velocity indices of
        joints that another controller drives now (the chains in their post-impact
        stage): their position and velocity bounds are off, and so is the damper of
        every pair whose distance they change (a nonzero entry of its Jacobian row); only
        the acceleration box and the torque limits stay on them. Never raises.
        """
        t0 = time.perf_counter()
        self.num_ticks += 1
        try:
            released = (np.zeros(0, dtype=int) if released_velocities is None
                        else np.asarray(released_velocities, dtype=int).reshape(-1))
            return self._solve(plant_context, contact_points, tasks, self_collision_pairs,
                               query_object, t0, released)
        except Exception as exc:  # noqa: BLE001 - the caller keeps its last command
            return self._fail(f"exception: {type(exc).__name__}: {exc}", t0)

    def _solve(self, ctx, contact_points, tasks, pairs, query_object, t0, released):
        cfg = self.config
        plant = self.plant
        try:
            points, _, normals = core.check_contact_inputs(contact_points)
            pairs = [tuple(p) for p in (pairs or [])]
            if any(len(p) != 2 for p in pairs):
                raise ValueError("self_collision_pairs must be pairs of GeometryId")
            tasks = list(self.tasks if tasks is None else tasks)
        except ValueError as exc:
            status = "nan_input" if "non-finite" in str(exc) else f"bad_input: {exc}"
            return self._fail(status, t0)
        except (TypeError, AttributeError) as exc:
            return self._fail(f"bad_input: {exc}", t0)
        if pairs and query_object is None:
            return self._fail("bad_input: self_collision_pairs need a query_object", t0)
        q = plant.GetPositions(ctx)
        v = plant.GetVelocities(ctx)
        if not (np.isfinite(q).all() and np.isfinite(v).all()):
            return self._fail("nan_input", t0)
        if not self.solver_available:
            return self._fail(f"solver_unavailable: {cfg.solver}", t0)
        try:
            prog, built = self._program(points, len(pairs))
        except ValueError as exc:
            return self._fail(f"bad_input: {exc}", t0)
        common = dict(program_built=built, program_id=prog.build_id)

        # ---------------- dynamics and contact terms (world frame, Drake's v)
        t_dyn0 = time.perf_counter()
        H, C = core.dynamics_terms(plant, ctx, self._damped)
        contacts = prog.contacts
        contacts.update_jacobians(plant, ctx)
        Ac, bc = prog.contact_rows.update(ctx)
        contacts.set_normals(normals, cfg.friction_coefficient, ctx)
        JtG = contacts.Jc.T @ contacts.Gb  # (nv, nl)
        t_dyn1 = time.perf_counter()

        # ---------------- tasks -> cost rows  (sum_k || sqrt(w_k) (J_k qdd - y_k) ||^2)
        try:
            terms, used = core.task_terms(tasks, plant, ctx, "PreImpactQp")
        except ValueError as exc:
            return self._fail(str(exc), t0, **common)
        t_task1 = time.perf_counter()

        # ---------------- coefficients
        self._costs(prog, terms, H, C, JtG)
        self._dynamics_rows(prog, H, C, JtG)
        self._contact_rows(prog, Ac, bc, v)
        qlo, qhi = self._acceleration_bounds(prog, q, v, released)
        dists = None
        if pairs:
            A_sc, lo_sc, dists = self.dampers.update(ctx, query_object, pairs, v, prog.xi)
            if len(released):
                moved = np.any(A_sc[:, released] != 0.0, axis=1)
                A_sc[moved] = 0.0
                lo_sc[moved] = -np.inf
            rows = prog.ineq("pairs")
            prog.A[rows] = 0.0
            prog.A[rows, prog.var("qdd")] = A_sc
            prog.lb[rows] = lo_sc
            prog.ub[rows] = np.inf
        if not prog.finite():
            return self._fail("nan_input", t0, **common)
        prog.push()
        common.update(dynamics_time=t_dyn1 - t_dyn0, task_time=t_task1 - t_dyn1,
                      update_time=time.perf_counter() - t0, qdd_lower=qlo.copy(),
                      qdd_upper=qhi.copy(), self_collision_distances=dists)

        # ---------------- solve
        status, xs, relaxed = self._solve_relaxing(prog, common, bool(pairs))
        if xs is None:
            return self._fail(status, t0, **common)
        return self._solution(prog, xs, status, relaxed, H, C, JtG, used, common, t0)

    # ---------------------------------------------------------------------------------
    def _costs(self, prog, terms, H, C, JtG) -> None:
        cfg = self.config
        iq = prog.var("qdd")
        prog.Q[:] = 0.0
        prog.bq[:] = 0.0
        prog.c0 = 0.0
        core.add_task_costs(prog, terms, None, None, iq)
        wtau = cfg.torque_weight
        if not self._tau_form and wtau > 0:
            # w_tau ||T x + Ca||^2 with T = [H_a, -(J^T G)_a] over (qdd, lambda)
            act_v = self.actuators.act_v
            Ca = C[act_v]
            T = np.hstack([H[act_v], -JtG[act_v]])
            prog.Q += (2.0 * wtau) * (T.T @ T)
            prog.bq += (2.0 * wtau) * (T.T @ Ca)
            prog.c0 += wtau * float(Ca @ Ca)
        prog.Q[prog.diag] += prog.dg

    def _dynamics_rows(self, prog, H, C, JtG) -> None:
        """H qdd + C = S^T tau + J^T G lambda: every row ("tau": -S^T tau is constant in
        Aeq) or the unactuated rows plus the torque box on the actuated ones
        ("eliminated")."""
        iq, il = prog.var("qdd"), prog.var("lam")
        rows = prog.eq("dynamics")
        if self._tau_form:
            prog.Aeq[rows, iq] = H
            prog.Aeq[rows, il] = -JtG
            prog.beq[rows] = -C
            return
        a = self.actuators
        prog.Aeq[rows, iq] = H[a.v_F]
        prog.Aeq[rows, il] = -JtG[a.v_F]
        prog.beq[rows] = -C[a.v_F]
        torque = prog.ineq("torque")
        if torque.stop > torque.start:
            prog.A[torque, iq] = H[a.act_v]
            prog.A[torque, il] = -JtG[a.act_v]
            prog.lb[torque] = -self.tau_max - C[a.act_v]
            prog.ub[torque] = self.tau_max - C[a.act_v]

    def _contact_rows(self, prog, Ac, bc, v) -> None:
        cfg = self.config
        iq = prog.var("qdd")
        vc = Ac @ v
        if self._acc_mode:
            rows = prog.eq("contact")
            prog.Aeq[rows, iq] = Ac
            prog.beq[rows] = -bc - cfg.contact_velocity_gain * vc
        else:
            rows = prog.ineq("contact")
            dT, vbar = self.control_period, cfg.contact_velocity_bound
            prog.A[rows, iq] = Ac
            prog.lb[rows] = (-vbar - vc) / dT - bc
            prog.ub[rows] = (vbar - vc) / dT - bc

    def _acceleration_bounds(self, prog, q, v, released=()):
        """Joint position / velocity limits and the acceleration box as bounds on qdd
        (the box wins over a joint-limit bound beyond it); the released velocities get
        the box only."""
        cfg = self.config
        qlo = np.full(self.nv, -np.inf)
        qhi = np.full(self.nv, np.inf)
        if self._qdd_box:
            qlo[:] = -cfg.qdd_bound
            qhi[:] = cfg.qdd_bound
        jlo, jhi = self.limits.bounds(q, v)
        vi = self.limits.v_index
        if len(released):
            off = np.zeros(self.nv, dtype=bool)
            off[np.asarray(released, dtype=int)] = True
            off = off[vi]
            jlo[off] = -np.inf
            jhi[off] = np.inf
        box_lo, box_hi = qlo[vi], qhi[vi]
        qlo[vi] = np.clip(jlo, box_lo, box_hi)
        qhi[vi] = np.clip(jhi, box_lo, box_hi)
        iq = prog.var("qdd")
        prog.xl[iq] = qlo
        prog.xu[iq] = qhi
        return qlo, qhi

    def _solve_relaxing(self, prog, common, has_pairs: bool):
        """(status, x, relaxed): one attempt; when it fails and the config allows it, a
        second without the joint position / velocity bounds and the self-collision
        dampers (the acceleration box, torque limits, dynamics and contacts stay)."""
        cfg = self.config
        status, xs = self._attempt(prog, common)
        if xs is not None or not cfg.relax_limits_on_failure or not (
                cfg.joint_limits or cfg.velocity_limits or has_pairs):
            return status, xs, False
        iq = prog.var("qdd")
        prog.xl[iq] = -cfg.qdd_bound if self._qdd_box else -np.inf
        prog.xu[iq] = cfg.qdd_bound if self._qdd_box else np.inf
        prog.bbox.evaluator().set_bounds(prog.xl, prog.xu)
        if has_pairs:
            rows = prog.ineq("pairs")
            prog.A[rows] = 0.0
            prog.lb[rows] = -np.inf
            prog.lin.evaluator().UpdateCoefficients(prog.A, prog.lb, prog.ub)
        first_status, first_time = status, common["solve_time"]
        status, xs = self._attempt(prog, common)
        common["solve_time"] += first_time
        if xs is None:
            return first_status, None, False
        return f"{status}_limits_relaxed", xs, True

    def _attempt(self, prog, common):
        """One solver call on prog: (status, x or None); fills the timings of common."""
        self.last_program = prog
        out = core.solve_program(self._solver, self._options, prog, self.config.warm_start,
                            self.config.violation_tolerance, common)
        common.pop("optimal_cost", None)  # this QP reports its cost with the constant term
        return out

    def _solution(self, prog, xs, status, relaxed, H, C, JtG, used, common, t0):
        iq, il = prog.var("qdd"), prog.var("lam")
        qdd = xs[iq].copy()
        lam = xs[il].copy()
        if self._tau_form:
            tau = xs[prog.var("tau")].copy()
        else:
            act_v = self.actuators.act_v
            tau = H[act_v] @ qdd + C[act_v] - JtG[act_v] @ lam
        sol = PreImpactSolution(
            success=True, status=status, qdd=qdd, tau=tau, lambda_=lam,
            contact_forces_W=prog.contacts.forces(lam),
            cost=0.5 * float(xs @ (prog.Q @ xs)) + float(prog.bq @ xs) + prog.c0,
            task_terms={name: term for name, _, term in used}, used_tasks=used,
            limits_relaxed=relaxed, **common)
        sol.total_time = time.perf_counter() - t0
        return sol
