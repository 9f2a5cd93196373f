"""Post-impact adaptive-gains QP (Samy, Bouyarmane, Kheddar, ICRA 2017, section V).

Pure math: given a MultibodyPlant context (state already set by the caller), the contact
points, the frozen PD references and a posture target, choose for the selected joints S the
PD gains K_S, B_S together with the joint accelerations qdd and the friction-cone
coefficients lambda, by solving the QP of eqs. (10)-(15):

    min  w_p ||qdd_a + kp (q_a - q_post) + kv v_a||^2            posture task, eq. (1)
       + w_c ||J_com qdd + Jdot_com v - (kp_c (c* - c) - kv_c cdot)||^2   CoM task (optional)
         (both are fall_diagram.tasks objects: PostureTask, ComTask)
       + w_lambda ||lambda||^2 + w_G (||K||^2 + ||B||^2)           eq. (14)
       + w_r (||K - K_prev||^2 + ||B - B_prev||^2)                 optional gain-rate term
       + w_t (||K - 2 K_prev + K_prev2||^2 + (the same for B))       optional curvature term
       + w_j ||((K - K_prev) e_S + (B - B_prev) edot_S) / tau_max||^2  optional torque jump
    s.t. H_f qdd + C_f - (J^T G)_f lambda = 0                      unactuated rows of (10)
         H_S qdd + C_S - (J^T G)_S lambda = diag(e_S) K + diag(edot_S) B       (15)
         tau_lo_S <= diag(e_S) K + diag(edot_S) B <= tau_hi_S                  (12), (15)
         tau_lo_NS <= H_NS qdd + C_NS - (J^T G)_NS lambda <= tau_hi_NS         (15)
         (narrowed to +- pd_model_band x effort around a PD's torque on the joints that
         solve()'s pd_model gives gains for)
         (-vbar - V_c)/dT <= J_c qdd + Jdot_c v <= (vbar - V_c)/dT             (11)
         -qdd_bar <= qdd <= qdd_bar, lambda >= 0, K >= 0, B >= 0               (13)
         optional: K <= k_max, B <= b_max, B >= c K, B / B_n = K / K_n,
         K / K_max >= engagement floor (or K / K_max + B / B_max, engagement_mode)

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
reported with success=False and a status string. The shared parts (actuator map, contact
sets, dynamics terms, program cache, solver call) are fall_diagram.qp_core; the rows of
eq. (11) are fall_diagram.qp_constraints.ContactVelocityRows.
"""

import dataclasses
import math
import time
from typing import Optional

import numpy as np

from fall_diagram.config import CONTACT_TANGENTS, GainQpConfig
from fall_diagram.qp_constraints import ContactVelocityRows
from fall_diagram.qp_core import (
    ActuatorMap,
    ContactPoint,
    ContactSet,
    ProgramCache,
    QpProgram,
    add_task_costs,
    available_solvers,
    check_contact_inputs,
    damped_joints,
    dynamics_terms,
    friction_cone_generators,
    make_solver,
    solve_program,
    task_terms,
)
from fall_diagram.tasks import ComTask, PostureTask

__all__ = [
    "ContactPoint",
    "GainQp",
    "GainQpConfig",
    "GainQpSolution",
    "available_solvers",
    "friction_cone_generators",
]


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
    floor_dropped: bool = False  # the engagement floor was dropped to solve this tick
    hold_rows_dropped: bool = False  # the hold rows were dropped too
    pd_model_dropped: bool = False  # the non-selected joints' PD band was dropped
    solver_fallback: bool = False  # the tick was solved again with config.fallback_solver


class _Program(QpProgram):
    """The gain QP for one contact configuration.

    "full": x = (qdd, lambda, k, b, slack); equalities: the unactuated and the selected
    rows of the equation of motion; inequalities: the non-selected torque box, the PD
    torque box of S, eq. (11), B >= c K. "reduced": x = (lambda, k, b, t_NS, slack), qdd
    = M x + m0; inequalities: the PD torque box, eq. (11), the qdd box, B >= c K. The gains
    are scaled variables, K = k_scale k, B = b_scale b."""

    def __init__(self, o: "GainQp", contacts: ContactSet, build_id: int):
        cfg = o.config
        self.contacts = contacts
        self.velocity_rows = ContactVelocityRows(
            contacts, cfg.contact_velocity_mode, cfg.contact_velocity_one_sided,
            cfg.contact_velocity_bound, cfg.contact_angular_velocity_bound)
        ncv = self.velocity_rows.rows
        nS, nNS, nv, nF = o.nS, o.nNS, o.nv, o.actuators.nF
        nl = contacts.nc * cfg.num_generators
        reduced = o._reduced
        slack = ncv if cfg.contact_velocity_slack_weight is not None else 0
        od = nS if cfg.overdamping_ratio is not None else 0
        tie = nS if cfg.damping_tie else 0
        nch = nS if (cfg.gain_change_weight > 0 or cfg.gain_fall_weight > 0) else 0
        super().__init__(
            [("qdd", 0 if reduced else nv), ("lam", nl), ("k", nS), ("b", nS),
             ("t", nNS if reduced else 0), ("slack", slack), ("dk", nch), ("db", nch)],
            [] if reduced else [("floating", nF), ("selected", nS)],
            [("ns", 0 if reduced else nNS), ("tau_S", nS), ("cv", ncv),
             ("qdd_box", nv if reduced and o._qdd_box else 0), ("overdamping", od),
             ("tie", tie),
             ("tau_hold", 2 * (2 if cfg.hold_acceleration_gain is not None else 1) * nS
              if cfg.hold_torque_rows else 0),
             ("engaged", nS if cfg.engagement_floor is not None else 0),
             ("change", 4 * nch)],
            build_id)
        sK, sB = cfg.k_scale, cfg.b_scale
        iS = np.arange(nS)
        ik, ib, il = self.var("k"), self.var("b"), self.var("lam")
        self.tau_rows = self.ineq("tau_S").start + iS
        self.k_cols, self.b_cols = ik.start + iS, ib.start + iS
        self.lb[self.ineq("tau_S")] = o.tau_lo_S
        self.ub[self.ineq("tau_S")] = o.tau_hi_S
        hold = self.ineq("tau_hold")
        self.hold_rows = np.arange(hold.start, hold.stop).reshape(-1, nS)  # one row set per vertex
        if cfg.hold_torque_rows:
            self.lb[hold] = np.tile(o.tau_lo_S, len(self.hold_rows))
            self.ub[hold] = np.tile(o.tau_hi_S, len(self.hold_rows))
        if cfg.engagement_floor is not None:  # K / K_n + B / B_n >= floor (per tick)
            r = self.ineq("engaged").start + iS
            self.A[r, self.k_cols] = sK / o.k_norm
            if cfg.engagement_mode == "either":
                self.A[r, self.b_cols] = sB / o.b_norm
            self.lb[r] = cfg.engagement_floor
        if od:  # b_scale b - c k_scale k >= 0
            r = self.ineq("overdamping").start + iS
            self.A[r, self.k_cols] = -cfg.overdamping_ratio * sK
            self.A[r, self.b_cols] = sB
            self.lb[r] = 0.0
        if tie:  # B / B_n - K / K_n = 0
            r = self.ineq("tie").start + iS
            self.A[r, self.k_cols] = -sK / o.k_norm
            self.A[r, self.b_cols] = sB / o.b_norm
            self.lb[r] = 0.0
            self.ub[r] = 0.0
        if nch:  # dk -+ (K - K_prev) / K_n >= 0, db likewise (bounds set per tick)
            r = self.ineq("change").start + iS
            for m, (cols, col_s, sc, nrm) in enumerate(
                    ((self.k_cols, self.var("dk").start + iS, sK, o.k_norm),
                     (self.b_cols, self.var("db").start + iS, sB, o.b_norm))):
                for side, sign in enumerate((1.0, -1.0)):
                    rows = r + (2 * m + side) * nS
                    self.A[rows, col_s] = 1.0
                    self.A[rows, cols] = -sign * sc / nrm
        if nNS and not reduced:
            self.lb[self.ineq("ns")] = o.tau_lo_NS
            self.ub[self.ineq("ns")] = o.tau_hi_NS
        if reduced and o._qdd_box:
            self.lb[self.ineq("qdd_box")] = -cfg.qdd_bound
            self.ub[self.ineq("qdd_box")] = cfg.qdd_bound
        self.lb0, self.ub0 = self.lb.copy(), self.ub.copy()
        if not reduced:
            self.eq_S_rows = self.eq("selected").start + iS
        if slack:  # the slack enters eq. (11) as + s, constant
            self.A[self.ineq("cv"), self.var("slack")] = np.eye(ncv)
        # simple bounds (constant per program)
        self.xl[il] = 0.0
        self.xl[ik] = 0.0
        self.xl[ib] = 0.0
        self.xu[ik] = o.k_max_S / sK
        self.xu[ib] = o.b_max_S / sB
        if reduced:
            fin = np.isfinite(o.effort_NS)
            self.xl[self.var("t")] = np.where(fin, -1.0, -np.inf)
            self.xu[self.var("t")] = np.where(fin, 1.0, np.inf)
        elif o._qdd_box:
            self.xl[self.var("qdd")] = -cfg.qdd_bound
            self.xu[self.var("qdd")] = cfg.qdd_bound
        # constant diagonal of the Hessian (regularisers of eq. 14, scaled variables)
        dg = np.full(self.n, 2.0 * cfg.regularization)
        dg[il] += 2.0 * cfg.lambda_weight
        dg[ik] += 2.0 * cfg.gain_weight * sK * sK
        dg[ib] += 2.0 * cfg.gain_weight * sB * sB
        if slack:
            dg[self.var("slack")] += 2.0 * cfg.contact_velocity_slack_weight
        if nch:
            self.xl[self.var("dk")] = 0.0
            self.xl[self.var("db")] = 0.0
            dg[self.var("dk")] += 2.0 * cfg.gain_fall_weight
            dg[self.var("db")] += 2.0 * cfg.gain_fall_weight
        self.dg = dg
        self.M = np.zeros((nv, self.n)) if reduced else None
        self.m0 = np.zeros(nv) if reduced else None


def gain_rate_window_problem(cfg: GainQpConfig) -> str | None:
    """What is wrong with the config's gain_rate_window and gain_rate_window_weight (both
    or neither; a window > 0 s, a weight >= 0; gain_rate_window_feet_first only with
    them), or None."""
    window, weight = cfg.gain_rate_window, cfg.gain_rate_window_weight
    if (window is None) != (weight is None) or (
            window is not None and not (window > 0 and weight >= 0)):
        return ("gain_rate_window (s, > 0) and gain_rate_window_weight (>= 0) go together, "
                f"not {window} and {weight}")
    if cfg.gain_rate_window_feet_first and window is None:
        return "gain_rate_window_feet_first needs gain_rate_window and its weight"
    return None


class GainQp:
    """The post-impact adaptive-gains QP (paper eqs. 10-15) for one plant.

    plant: a finalized MultibodyPlant (double). selected_joints: names of the joints S
    whose gains are chosen (each single-dof and actuated), in the order of K_S and B_S.
    Construction raises ValueError on a bad configuration; solve() never raises.
    """

    def __init__(self, plant, config: Optional[GainQpConfig] = None, *,
                 control_period: float,
                 selected_joints: Optional[list[str]] = None,
                 k_max_S: Optional[np.ndarray] = None, b_max_S: Optional[np.ndarray] = None):
        """control_period: Delta T of eq. (11), the period of the controller's ticks (s).
        k_max_S, b_max_S: optional per-joint upper bounds on K, B (order of
        selected_joints), combined with the scalar config.k_max, config.b_max."""
        self.plant = plant
        self.config = cfg = config if config is not None else GainQpConfig()
        self.control_period = float(control_period)
        if not plant.is_finalized():
            raise ValueError("GainQp: the plant must be finalized")
        if cfg.formulation not in ("reduced", "full"):
            raise ValueError(f"GainQp: unknown formulation {cfg.formulation!r}")
        if cfg.contact_velocity_mode not in ("3d", "normal", "body"):
            raise ValueError(
                f"GainQp: unknown contact_velocity_mode {cfg.contact_velocity_mode!r}")
        if cfg.num_generators < 3:
            raise ValueError("GainQp: num_generators must be >= 3")
        if cfg.contact_tangents not in CONTACT_TANGENTS:
            raise ValueError(f"GainQp: contact_tangents must be one of {CONTACT_TANGENTS}")
        if cfg.engagement_mode not in ("either", "stiffness"):
            raise ValueError(f"GainQp: unknown engagement_mode {cfg.engagement_mode!r}")
        if cfg.k_scale <= 0 or cfg.b_scale <= 0:
            raise ValueError("GainQp: k_scale and b_scale must be > 0")
        if not self.control_period > 0:
            raise ValueError("GainQp: control_period must be > 0")
        self._reduced = cfg.formulation == "reduced"
        self._qdd_box = cfg.qdd_bound is not None and math.isfinite(cfg.qdd_bound)
        self.nv = plant.num_velocities()
        self.actuators = a = ActuatorMap(plant, "GainQp")
        self.na = a.na
        self.actuator_names = a.names
        self.actuated_joint_names = a.joint_names
        self.act_v, self.act_q, self.effort = a.act_v, a.act_q, a.effort
        selected_joints = list(selected_joints or [])
        self.act_S = a.actuators_of_joints(selected_joints, plant)
        self.selected_joints = tuple(selected_joints)
        in_S = set(self.act_S.tolist())
        self.act_NS = np.array([i for i in range(a.na) if i not in in_S], dtype=int)
        self.nS, self.nNS = len(self.act_S), len(self.act_NS)
        self.v_S = a.act_v[self.act_S]
        self.v_NS = a.act_v[self.act_NS]
        self.k_max_S = np.full(self.nS, np.inf if cfg.k_max is None else cfg.k_max)
        self.b_max_S = np.full(self.nS, np.inf if cfg.b_max is None else cfg.b_max)
        for bound, given, name in ((self.k_max_S, k_max_S, "k_max_S"),
                                   (self.b_max_S, b_max_S, "b_max_S")):
            if given is not None:
                given = np.asarray(given, dtype=float).reshape(-1)
                if given.shape != (self.nS,) or np.any(given < 0):
                    raise ValueError(f"GainQp: {name} needs {self.nS} values >= 0")
                np.minimum(bound, given, out=bound)
        # the gain-rate term measures each gain over its upper bound (or over the scaling)
        self.k_norm = np.where(np.isfinite(self.k_max_S), self.k_max_S, cfg.k_scale)
        self.b_norm = np.where(np.isfinite(self.b_max_S), self.b_max_S, cfg.b_scale)
        self.tau_lo_S, self.tau_hi_S = -a.effort[self.act_S], a.effort[self.act_S]
        self.tau_lo_NS, self.tau_hi_NS = -a.effort[self.act_NS], a.effort[self.act_NS]
        self.effort_NS = a.effort[self.act_NS]
        # tau_NS = t_scale * t (reduced formulation): |t| <= 1 is the effort box.
        self.t_scale = np.where(np.isfinite(self.effort_NS) & (self.effort_NS > 0),
                                self.effort_NS, 100.0)
        self._damped = damped_joints(plant) if cfg.include_joint_damping else []
        # the paper's eq. (14) tasks
        self.posture = PostureTask(np.zeros(a.na), name="posture", weight=cfg.posture_weight,
                                   kp=cfg.posture_kp, kv=cfg.posture_kv)
        self.com = ComTask(np.zeros(3), name="com", weight=cfg.com_weight, kp=cfg.com_kp,
                           kv=cfg.com_kv)
        self._solver_name, self._solver, self._options, self.solver_available = make_solver(
            cfg.solver, cfg.use_tuned_solver_defaults, cfg.solver_options, "GainQp")
        if cfg.damping_tie and cfg.overdamping_ratio is not None:
            raise ValueError("GainQp: damping_tie and overdamping_ratio both tie B to K: "
                             "set one of them")
        if cfg.gain_change_weight > 0 and cfg.gain_fall_weight > 0:
            raise ValueError("GainQp: gain_change_weight and gain_fall_weight share their "
                             "slacks: set one of them")
        problem = gain_rate_window_problem(cfg)
        if problem:
            raise ValueError(f"GainQp: {problem}")
        self._fallback = None
        if cfg.fallback_solver is not None:
            _, solver, options, available = make_solver(
                cfg.fallback_solver, True, {}, "GainQp fallback_solver")
            if not available:
                raise ValueError(f"GainQp: fallback_solver {cfg.fallback_solver!r} is not "
                                 f"available in this drake ({', '.join(available_solvers())})")
            self._fallback = (solver, options)
        self._cache = ProgramCache(cfg.max_cached_programs)
        self.num_ticks = 0
        self.K_prev: Optional[np.ndarray] = None  # last successful gains (SI)
        self.B_prev: Optional[np.ndarray] = None
        self.dK_prev: Optional[np.ndarray] = None  # the last successful tick's change
        self.dB_prev: Optional[np.ndarray] = None
        self._trend_scale: Optional[np.ndarray] = None  # this tick's per-joint factor
        self._rate_window: Optional[np.ndarray] = None  # this tick's joints in the window
        self.last_program: Optional[_Program] = None

    # ---------------------------------------------------------------------------------
    @property
    def num_builds(self) -> int:
        return self._cache.builds

    @property
    def num_cached_programs(self) -> int:
        return len(self._cache)

    def reset(self) -> None:
        """Forget warm starts and the previous gains (the cached programs stay)."""
        self.K_prev = None
        self.B_prev = None
        self.dK_prev = None
        self.dB_prev = None
        for p in self._cache.values():
            p.x_prev = None

    def clear_cache(self) -> None:
        """Drop every cached program (the next solve() builds a new one)."""
        self._cache.clear()
        self.last_program = None

    def _program(self, contact_points):
        key = (ContactSet.key(contact_points), self.selected_joints)
        return self._cache.get(key, lambda build_id: _Program(
            self, ContactSet(self.plant, contact_points, self.config.num_generators,
                             self.config.contact_tangents),
            build_id))

    @staticmethod
    def _fail(status, t0, **kw) -> GainQpSolution:
        sol = GainQpSolution(success=False, status=status, **kw)
        sol.total_time = time.perf_counter() - t0
        return sol

    def solve(self, plant_context, contact_points, q_ref, v_ref, q_posture,
              com_target=None, gains_prev=None, tasks=(), hold=None,
              pd_model=None, gains_trend=None, rate_window=None) -> GainQpSolution:
        """One control tick at the state stored in plant_context.

        contact_points: sequence of ContactPoint. q_ref, v_ref, q_posture: per actuator
        (plant actuator order); e = q_ref - q, edot = v_ref - v on the actuated joints.
        com_target: world CoM set-point (3,), or None for no CoM task. gains_prev: (K, B)
        of the previous tick for the gain-rate term (a controller passes its own state);
        None: this object's last successful solve. tasks: more set-point tasks
        (fall_diagram.tasks) in the cost, beside the posture and CoM ones. hold: (T,
        qdd_prev per actuator) for the rows of config.hold_torque_rows: the torque at the
        end of a hold of T s, the accelerations qdd_prev predicting edot's change, and
        optionally a third element, the measured accelerations per actuator that
        config.hold_acceleration_gain scales into the rows' uncertainty (None: those rows
        are off this tick). pd_model: (kp, kd) per actuator, the gains of a PD on q_ref,
        v_ref that drives a non-selected joint (NaN: a joint whose torque is free, as
        everywhere without pd_model); that joint's torque stays within
        config.pd_model_band x its effort of the PD's torque at this state (clipped to the
        effort). gains_trend: (dK, dB), the change of the previous tick's gains from the
        tick before (zero where there is none), for the curvature term
        (config.gain_trend_weight), and optionally a third element, a per-joint factor
        on that term's weights (0: off for the joint this tick); None: this object's last
        successful change. rate_window: per selected joint, 1 where the joint is inside
        config.gain_rate_window (its rate term then weighs config.gain_rate_window_weight),
        0 elsewhere; None: no joint is. Never raises.
        """
        t0 = time.perf_counter()
        self.num_ticks += 1
        try:
            if gains_prev is not None:
                self.K_prev = np.asarray(gains_prev[0], dtype=float).reshape(self.nS)
                self.B_prev = np.asarray(gains_prev[1], dtype=float).reshape(self.nS)
            self._trend_scale = None
            self._rate_window = (None if rate_window is None else
                                 np.asarray(rate_window, dtype=float).reshape(self.nS) > 0.5)
            if gains_trend is not None:
                self.dK_prev = np.asarray(gains_trend[0], dtype=float).reshape(self.nS)
                self.dB_prev = np.asarray(gains_trend[1], dtype=float).reshape(self.nS)
                if len(gains_trend) > 2 and gains_trend[2] is not None:
                    self._trend_scale = np.asarray(gains_trend[2], dtype=float).reshape(self.nS)
            return self._solve(plant_context, contact_points, q_ref, v_ref, q_posture,
                               com_target, t0, tasks, hold, pd_model)
        except Exception as exc:  # noqa: BLE001 - the caller keeps its last gains
            return self._fail(f"exception: {type(exc).__name__}: {exc}", t0)

    def _solve(self, ctx, contact_points, q_ref, v_ref, q_posture, com_target, t0,
               extra_tasks=(), hold=None, pd_model=None):
        cfg = self.config
        plant = self.plant
        na = self.na
        try:
            q_ref = np.asarray(q_ref, dtype=float).reshape(na)
            v_ref = np.asarray(v_ref, dtype=float).reshape(na)
            q_posture = np.asarray(q_posture, dtype=float).reshape(na)
            com = None if com_target is None else \
                np.asarray(com_target, dtype=float).reshape(3)
            points, _, normals = check_contact_inputs(contact_points)
        except ValueError as exc:
            if "non-finite" in str(exc):
                return self._fail("nan_input", t0)
            return self._fail(f"bad_input: {exc}", t0)
        except (TypeError, AttributeError) as exc:
            return self._fail(f"bad_input: {exc}", t0)
        q = plant.GetPositions(ctx)
        v = plant.GetVelocities(ctx)
        refs = np.concatenate((q, v, q_ref, v_ref, q_posture,
                               com if com is not None else np.zeros(0)))
        if not np.isfinite(refs).all():
            return self._fail("nan_input", t0)
        if not self.solver_available:
            return self._fail(f"solver_unavailable: {cfg.solver}", t0)
        try:
            prog, built = self._program(points)
        except ValueError as exc:
            return self._fail(f"bad_input: {exc}", t0)

        # ---------------- dynamics terms, all in Drake's generalized velocity / world frame
        t_dyn0 = time.perf_counter()
        H, C = dynamics_terms(plant, ctx, self._damped)
        contacts = prog.contacts
        contacts.update_jacobians(plant, ctx)
        normals_changed = contacts.set_normals(normals, cfg.friction_coefficient, ctx)
        Acv, cv_lo, cv_hi = prog.velocity_rows.update(plant, ctx, v, self.control_period,
                                                      normals_changed)
        self.posture.set_target(q_posture)
        tasks = [self.posture]
        if com is not None and cfg.com_weight > 0:
            self.com.set_target(com)
            tasks.append(self.com)
        try:
            terms, _ = task_terms([*tasks, *extra_tasks], plant, ctx, "GainQp")
        except ValueError as exc:
            return self._fail(str(exc), t0)
        t_dyn1 = time.perf_counter()

        # ---------------- coefficient updates
        JtG = contacts.Jc.T @ contacts.Gb  # (nv, Nc*Ng): generalized force of lambda
        a = self.actuators
        e = q_ref - q[a.act_q]
        ed = v_ref - v[a.act_v]
        eS, edS = e[self.act_S], ed[self.act_S]
        ns_lo, ns_hi, banded = self._ns_box(pd_model, e, ed)
        ekS, ebS = eS * cfg.k_scale, edS * cfg.b_scale
        prog.A[prog.tau_rows, prog.k_cols] = ekS
        prog.A[prog.tau_rows, prog.b_cols] = ebS
        errors, speeds = np.abs(eS), np.abs(edS)
        hold_rows = prog.ineq("tau_hold")  # their box again (a failed tick may drop it)
        prog.lb[hold_rows], prog.ub[hold_rows] = prog.lb0[hold_rows], prog.ub0[hold_rows]
        if cfg.hold_torque_rows:
            e_end, ed_end = self._hold_rows(prog, hold, eS, edS)
            errors, speeds = np.maximum(errors, e_end), np.maximum(speeds, ed_end)
        if cfg.engagement_floor is not None:
            # each gain alone at the floor keeps 0.9 x the limit at every row: the floor
            # never forces one gain (the QP's tasks choose between K and B)
            dearer = self.k_norm * errors
            if cfg.engagement_mode == "either":
                dearer = np.maximum(dearer, self.b_norm * speeds)
            prog.lb[prog.ineq("engaged")] = np.minimum(
                cfg.engagement_floor, 0.9 * self.tau_hi_S / np.maximum(dearer, 1e-12))
        prog.Q[:] = 0.0
        prog.bq[:] = 0.0
        prog.c0 = 0.0
        if self._reduced:
            self._reduced_rows(prog, H, C, JtG, ekS, ebS, Acv, cv_lo, cv_hi, ns_lo, ns_hi)
            add_task_costs(prog, terms, prog.M, prog.m0, slice(0, prog.n))
        else:
            self._full_rows(prog, H, C, JtG, ekS, ebS, Acv, cv_lo, cv_hi, ns_lo, ns_hi)
            add_task_costs(prog, terms, None, None, prog.var("qdd"))
        prog.Q[prog.diag] += prog.dg
        self._gain_rate_cost(prog)
        self._gain_trend_cost(prog)
        self._gain_change_cost(prog)
        self._torque_jump_cost(prog, ekS, ebS, eS, edS)
        if not prog.finite():
            return self._fail("nan_input", t0, program_built=built, program_id=prog.build_id)
        prog.push()
        t_upd1 = time.perf_counter()

        # ---------------- solve
        common = dict(dynamics_time=t_dyn1 - t_dyn0, update_time=t_upd1 - t_dyn0,
                      program_built=built, program_id=prog.build_id)
        status, xs = solve_program(self._solver, self._options, prog, cfg.warm_start,
                                   cfg.violation_tolerance, common)
        # the rows beyond the paper never fail a tick: without the PD band of the
        # non-selected joints (the effort box again), then without the floor (it may force
        # a torque the rest of the QP cannot carry), then without the hold rows too (two
        # nearly equal rows per joint when the measured acceleration is ~0 can stall an
        # active-set solver), the tick is the paper's QP
        for flag in ("pd_model_dropped", "floor_dropped", "hold_rows_dropped"):
            if xs is not None:
                break
            if flag == "pd_model_dropped":
                if not banded:
                    continue
                if self._reduced:
                    self._ns_bounds_reduced(prog, self.tau_lo_NS, self.tau_hi_NS)
                else:
                    self._ns_rows_full(prog, C, self.tau_lo_NS, self.tau_hi_NS)
            else:
                rows = prog.ineq("engaged" if flag == "floor_dropped" else "tau_hold")
                if rows.stop == rows.start:
                    continue
                prog.lb[rows], prog.ub[rows] = -np.inf, np.inf
            prog.push()
            status, xs = solve_program(self._solver, self._options, prog,
                                       cfg.warm_start, cfg.violation_tolerance, common)
            common[flag] = True
        if xs is None and self._fallback is not None:
            # the paper's QP (as the chain above left it), once more with the other solver
            status, xs = solve_program(*self._fallback, prog, False,
                                       cfg.violation_tolerance, common)
            common["solver_fallback"] = True
        self.last_program = prog
        if xs is None:
            common.pop("optimal_cost", None)
            return self._fail(status, t0, **common)
        optimal_cost = common.pop("optimal_cost")
        return self._solution(prog, xs, status, optimal_cost, H, C, JtG, eS, edS, common, t0)

    # ---------------------------------------------------------------------------------
    def _ns_box(self, pd_model, e, ed):
        """(lo, hi, banded): this tick's torque box of the non-selected joints, the effort
        box, narrowed to +- pd_model_band x effort around the PD torque kp e + kd edot
        (clipped to the effort) where pd_model gives a joint finite gains."""
        lo, hi = self.tau_lo_NS, self.tau_hi_NS
        if pd_model is None or not self.nNS:
            return lo, hi, False
        kp = np.asarray(pd_model[0], dtype=float).reshape(self.na)[self.act_NS]
        kd = np.asarray(pd_model[1], dtype=float).reshape(self.na)[self.act_NS]
        m = np.isfinite(kp) & np.isfinite(kd)
        if not m.any():
            return lo, hi, False
        with np.errstate(invalid="ignore"):
            tau = np.clip(kp * e[self.act_NS] + kd * ed[self.act_NS], lo, hi)
            band = self.config.pd_model_band * self.effort_NS
            lo = np.where(m, np.maximum(lo, tau - band), lo)
            hi = np.where(m, np.minimum(hi, tau + band), hi)
        return lo, hi, True

    def _ns_rows_full(self, prog, C, lo, hi) -> None:
        rows = prog.ineq("ns")
        prog.lb[rows] = lo - C[self.v_NS]
        prog.ub[rows] = hi - C[self.v_NS]

    def _ns_bounds_reduced(self, prog, lo, hi) -> None:
        t = prog.var("t")
        prog.xl[t] = lo / self.t_scale
        prog.xu[t] = hi / self.t_scale

    def _full_rows(self, prog, H, C, JtG, ekS, ebS, Acv, cv_lo, cv_hi, ns_lo, ns_hi) -> None:
        """x = (qdd, lambda, k, b, slack): the unactuated and selected rows of eq. (10)
        as equalities, the NS torque box and eq. (11) as inequalities."""
        iq, il = prog.var("qdd"), prog.var("lam")
        v_F = self.actuators.v_F
        if self.nNS:
            rows = prog.ineq("ns")
            prog.A[rows, iq] = H[self.v_NS]
            prog.A[rows, il] = -JtG[self.v_NS]
            self._ns_rows_full(prog, C, ns_lo, ns_hi)
        rows = prog.ineq("cv")
        prog.A[rows, iq] = Acv
        prog.lb[rows] = cv_lo
        prog.ub[rows] = cv_hi
        F, S = prog.eq("floating"), prog.eq("selected")
        prog.Aeq[F, iq] = H[v_F]
        prog.Aeq[F, il] = -JtG[v_F]
        prog.beq[F] = -C[v_F]
        prog.Aeq[S, iq] = H[self.v_S]
        prog.Aeq[S, il] = -JtG[self.v_S]
        prog.Aeq[prog.eq_S_rows, prog.k_cols] = -ekS
        prog.Aeq[prog.eq_S_rows, prog.b_cols] = -ebS
        prog.beq[S] = -C[self.v_S]

    def _reduced_rows(self, prog, H, C, JtG, ekS, ebS, Acv, cv_lo, cv_hi, ns_lo,
                      ns_hi) -> None:
        """x = (lambda, k, b, t_NS, slack): qdd = M x + m0 from the full equation of
        motion, qdd = H^-1 (S^T tau + J^T G lambda - C); eq. (11) and the qdd box as rows
        in x (prog.M, prog.m0 hold the map)."""
        Hinv = np.linalg.inv(H)
        M = prog.M
        M[:, prog.var("lam")] = Hinv @ JtG
        HS = Hinv[:, self.v_S]
        M[:, prog.var("k")] = HS * ekS
        M[:, prog.var("b")] = HS * ebS
        M[:, prog.var("t")] = Hinv[:, self.v_NS] * self.t_scale
        self._ns_bounds_reduced(prog, ns_lo, ns_hi)
        prog.m0[:] = -(Hinv @ C)
        m0 = prog.m0
        rows = prog.ineq("cv")
        slack = prog.var("slack")
        prog.A[rows] = Acv @ M
        if slack.stop > slack.start:
            prog.A[rows, slack] = np.eye(slack.stop - slack.start)
        off = Acv @ m0
        prog.lb[rows] = cv_lo - off
        prog.ub[rows] = cv_hi - off
        box = prog.ineq("qdd_box")
        if box.stop > box.start:
            prog.A[box] = M
            prog.lb[box] = prog.lb0[box] - m0
            prog.ub[box] = prog.ub0[box] - m0

    def _hold_rows(self, prog, hold, eS, edS) -> None:
        """K e_s + B edot_s in the torque box at two instants s of the hold: its end T and
        its start, the first plant step the new gains act on (hold[3], when given and
        shorter than T; the tick reads the state one step before its gains act), with
        e_s = e + edot s - qdd_prev s^2 / 2, edot_s = edot - qdd_prev s (qdd_prev: the
        previous tick's accelerations; at the end to first order, e + edot T, as before
        the start rows existed).
        With hold_acceleration_gain, two rows per joint and instant: the joint's
        acceleration qdd_prev +- a (a: the gain times the measured acceleration); the
        torque is linear in that acceleration, so the two ends bound the interval. Rows of
        an instant not asked for are free (zero). Off (free rows) without `hold`. Returns
        (|e|, |edot|), the largest over the rows (per selected joint)."""
        cfg = self.config
        rows = prog.hold_rows  # (instants x acceleration vertices) row sets, end first
        for r in rows:
            prog.A[r, prog.k_cols] = 0.0
            prog.A[r, prog.b_cols] = 0.0
        if hold is None:
            return np.zeros(self.nS), np.zeros(self.nS)
        T, qdd_prev = hold[0], hold[1]
        qdd_S = np.asarray(qdd_prev, dtype=float).reshape(self.na)[self.act_S]
        measured = hold[2] if len(hold) > 2 and hold[2] is not None else None
        first = hold[3] if len(hold) > 3 and hold[3] is not None else None
        a = np.zeros(self.nS)
        if cfg.hold_acceleration_gain is not None and measured is not None:
            a = cfg.hold_acceleration_gain * np.abs(
                np.asarray(measured, dtype=float).reshape(self.na)[self.act_S])
        signs = (1.0, -1.0) if cfg.hold_acceleration_gain is not None else (0.0,)
        instants = [(T, False)]
        if first is not None and 0.0 < first < T - 1e-12:
            instants.append((float(first), True))
        e_max, ed_max = np.zeros(self.nS), np.zeros(self.nS)
        for k, (s_, quadratic) in enumerate(instants):
            eT = eS + edS * s_ - (0.5 * qdd_S * s_ * s_ if quadratic else 0.0)
            edT = edS - qdd_S * s_
            for r, sign in zip(rows[k * len(signs):(k + 1) * len(signs)], signs):
                er, edr = eT - sign * 0.5 * a * s_ * s_, edT - sign * a * s_
                prog.A[r, prog.k_cols] = er * cfg.k_scale
                prog.A[r, prog.b_cols] = edr * cfg.b_scale
                e_max = np.maximum(e_max, np.abs(er))
                ed_max = np.maximum(ed_max, np.abs(edr))
        return e_max, ed_max

    def _gain_quadratic(self, prog, wk, wb, k_centre, b_centre) -> None:
        """wk ||(K - k_centre) / K_n||^2 + wb ||(B - b_centre) / B_n||^2 (SI centres; the
        weights scalars or per joint), each gain over its norm (its upper bound, or the
        scaling)."""
        cfg = self.config
        ck = cfg.k_scale / self.k_norm  # d(K/K_n)/dk
        cb = cfg.b_scale / self.b_norm
        kc, bc = k_centre / self.k_norm, b_centre / self.b_norm
        prog.Q[prog.k_cols, prog.k_cols] += 2.0 * wk * ck * ck
        prog.Q[prog.b_cols, prog.b_cols] += 2.0 * wb * cb * cb
        prog.bq[prog.var("k")] -= 2.0 * wk * ck * kc
        prog.bq[prog.var("b")] -= 2.0 * wb * cb * bc
        prog.c0 += float(np.sum(wk * kc * kc) + np.sum(wb * bc * bc))

    def _gain_rate_cost(self, prog) -> None:
        """w_r ||(K - K_prev) / K_n||^2 + w_rB ||(B - B_prev) / B_n||^2 (w_rB:
        damping_rate_weight, or w_r), the previous successful tick's gains."""
        cfg = self.config
        wr = cfg.gain_rate_weight
        wb = wr if cfg.damping_rate_weight is None else cfg.damping_rate_weight
        inside = self._rate_window
        if inside is not None and inside.any() and cfg.gain_rate_window_weight is not None:
            ww = float(cfg.gain_rate_window_weight)
            wr, wb = np.where(inside, ww, wr), np.where(inside, ww, wb)
        if (np.any(wr > 0) or np.any(wb > 0)) and self.K_prev is not None:
            self._gain_quadratic(prog, wr, wb, self.K_prev, self.B_prev)

    def _gain_trend_cost(self, prog) -> None:
        """w_t ||(K - K_prev - dK_prev) / K_n||^2 + w_tB ||(B - B_prev - dB_prev) / B_n||^2
        (w_tB: damping_trend_weight, or w_t, each times this tick's per-joint factor):
        the squared second difference of each gain's profile, centred on the previous
        gains moved on by their last change (clipped to the gains' box)."""
        cfg = self.config
        wt = cfg.gain_trend_weight
        wtb = wt if cfg.damping_trend_weight is None else cfg.damping_trend_weight
        if not ((wt > 0 or wtb > 0) and self.K_prev is not None):
            return
        dk = 0.0 if self.dK_prev is None else self.dK_prev
        db = 0.0 if self.dB_prev is None else self.dB_prev
        if self._trend_scale is not None:
            wt, wtb = wt * self._trend_scale, wtb * self._trend_scale
        self._gain_quadratic(prog, wt, wtb, np.clip(self.K_prev + dk, 0.0, self.k_max_S),
                             np.clip(self.B_prev + db, 0.0, self.b_max_S))

    def _torque_jump_cost(self, prog, ekS, ebS, eS, edS) -> None:
        """w_j ||((K - K_prev) e + (B - B_prev) edot) / tau_max||^2 on the selected
        joints: the jump of each PD torque at this tick, against the torque the held gains
        give at this tick's errors (the previous successful tick's gains)."""
        wj = self.config.torque_jump_weight
        if not (wj > 0 and self.K_prev is not None):
            return
        tn = np.maximum(np.abs(self.tau_hi_S), 1e-9)
        a, c = ekS / tn, ebS / tn  # d(tau / tau_n)/dk, /db
        held = (self.K_prev * eS + self.B_prev * edS) / tn
        kc, bc = prog.k_cols, prog.b_cols
        prog.Q[kc, kc] += 2.0 * wj * a * a
        prog.Q[bc, bc] += 2.0 * wj * c * c
        prog.Q[kc, bc] += 2.0 * wj * a * c
        prog.Q[bc, kc] += 2.0 * wj * a * c
        prog.bq[prog.var("k")] -= 2.0 * wj * a * held
        prog.bq[prog.var("b")] -= 2.0 * wj * c * held
        prog.c0 += float(wj * np.sum(held * held))

    def _gain_change_cost(self, prog) -> None:
        """w_c sum(|K - K_prev| / K_n + |B - B_prev| / B_n) through the slacks dk, db of
        the rows dk -+ (K - K_prev) / K_n >= 0 (off, -inf, until there is a previous
        tick). With gain_fall_weight instead, w_f (||dk||^2 + ||db||^2) on the rows
        dk + (K - K_prev) / K_n >= 0 alone: the falls' squares; the rises' rows are off."""
        wc, wf = self.config.gain_change_weight, self.config.gain_fall_weight
        if not (wc > 0 or wf > 0):
            return
        rows = prog.ineq("change")
        prog.bq[prog.var("dk")] += wc
        prog.bq[prog.var("db")] += wc
        if self.K_prev is None:
            prog.lb[rows] = -np.inf
            return
        nS, r0 = self.nS, rows.start
        kp, bp = self.K_prev / self.k_norm, self.B_prev / self.b_norm
        for m, prev in enumerate((-kp, kp, -bp, bp)):
            rise = m % 2 == 0
            prog.lb[r0 + m * nS:r0 + (m + 1) * nS] = -np.inf if (rise and wf > 0) else prev

    def _solution(self, prog, xs, status, optimal_cost, H, C, JtG, eS, edS, common, t0):
        cfg = self.config
        lam = xs[prog.var("lam")]
        K = xs[prog.var("k")] * cfg.k_scale
        Bg = xs[prog.var("b")] * cfg.b_scale
        tauS = eS * K + edS * Bg
        tau = np.empty(self.na)
        tau[self.act_S] = tauS
        if self._reduced:
            qdd = prog.M @ xs + prog.m0
            tau[self.act_NS] = xs[prog.var("t")] * self.t_scale
        else:
            qdd = xs[prog.var("qdd")].copy()
            tau[self.act_NS] = H[self.v_NS] @ qdd + C[self.v_NS] - JtG[self.v_NS] @ lam
        if self.K_prev is not None:
            self.dK_prev, self.dB_prev = K - self.K_prev, Bg - self.B_prev
        self.K_prev, self.B_prev = K.copy(), Bg.copy()
        sol = GainQpSolution(
            success=True, status=status, qdd=qdd, lambda_=lam.copy(),
            contact_forces_W=prog.contacts.forces(lam), K_S=K, B_S=Bg, tau_S=tauS, tau=tau,
            cost=optimal_cost, **common)
        sol.total_time = time.perf_counter() - t0
        return sol
