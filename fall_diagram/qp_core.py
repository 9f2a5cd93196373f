"""One core for the two whole-body QPs (pre-impact, section IV; adaptive gains, section V).

What both QPs share lives here:
- ``ActuatorMap``: the plant's actuators on single-dof joints, their velocity and position
  indices, effort limits, the unactuated (floating-base) rows.
- ``ContactPoint``, ``friction_cone_generators``, ``contact_rotation``, ``rigid_basis`` and
  ``ContactSet``: contact points grouped by body, their Jacobians and friction cones.
- ``dynamics_terms``: H and C (bias minus gravity plus joint damping) of the equation of
  motion, H qdd + C = S^T tau + J^T G lambda.
- ``QpProgram``: a MathematicalProgram with named variable blocks and named row blocks,
  built once per structure and updated in place every tick; ``ProgramCache`` keeps them.
- ``add_task_costs``: the set-point tasks of ``fall_diagram.tasks`` (eq. 1) as cost terms,
  for a formulation whose accelerations are qdd = M x + m0.
- the solver plumbing: solver choice and options, one checked solver call with a warm
  start (``solve_program``).

The constraint groups (contact rows of eq. 11, contact accelerations, joint-limit bounds,
self-collision dampers) are objects in ``fall_diagram.qp_constraints``. Everything is in
Drake's generalized-velocity frame (floating base [w_WB; v_WB] in the world); Jacobians,
friction generators and contact forces are in the world frame.
"""

import dataclasses
import time
from collections import OrderedDict
from typing import Callable, Optional, Sequence

import numpy as np
import pydrake.solvers as _ps
from pydrake.multibody.tree import JacobianWrtVariable, JointActuatorIndex, JointIndex
from pydrake.solvers import MathematicalProgram, SolutionResult, SolverOptions

from fall_diagram.config import CONTACT_TANGENTS

KV = JacobianWrtVariable.kV


# --------------------------------------------------------------------------------------
# Actuators
# --------------------------------------------------------------------------------------


class ActuatorMap:
    """The plant's actuators, each on a single-dof joint, in actuator order."""

    def __init__(self, plant, who: str):
        self.nv = plant.num_velocities()
        self.na = plant.num_actuators()
        names, joint_names, act_v, act_q, effort = [], [], [], [], []
        for i in range(self.na):
            act = plant.get_joint_actuator(JointActuatorIndex(i))
            joint = act.joint()
            if joint.num_velocities() != 1:
                raise ValueError(f"{who}: actuator {act.name()} is not on a 1-dof joint")
            names.append(act.name())
            joint_names.append(joint.name())
            act_v.append(joint.velocity_start())
            act_q.append(joint.position_start())
            effort.append(act.effort_limit())
        self.names = tuple(names)
        self.joint_names = tuple(joint_names)
        self.act_v = np.array(act_v, dtype=int)  # velocity index of each actuator
        self.act_q = np.array(act_q, dtype=int)  # position index of each actuator
        self.effort = np.array(effort, dtype=float)
        self.v_F = np.array(sorted(set(range(self.nv)) - set(act_v)), dtype=int)  # unactuated
        self.nF = len(self.v_F)
        self._who = who

    def actuators_of_joints(self, joint_names: Sequence[str], plant) -> np.ndarray:
        """Actuator indices of named joints (ValueError for a missing or unactuated one)."""
        if len(set(joint_names)) != len(joint_names):
            raise ValueError(f"{self._who}: duplicate joint names")
        out = []
        for name in joint_names:
            if name not in self.joint_names:
                if not plant.HasJointNamed(name):
                    raise ValueError(f"{self._who}: no joint named {name!r}")
                raise ValueError(f"{self._who}: joint {name!r} is not actuated (or not 1-dof)")
            out.append(self.joint_names.index(name))
        return np.array(out, dtype=int)


def damped_joints(plant) -> list:
    """The joints with a non-zero damping in the model (their d v enters C)."""
    joints = [plant.get_joint(JointIndex(i)) for i in range(plant.num_joints())]
    return [j for j in joints
            if j.num_velocities() > 0 and np.any(j.default_damping_vector() != 0)]


def dynamics_terms(plant, ctx, damped: Sequence = ()) -> tuple[np.ndarray, np.ndarray]:
    """(H, C) at the state in ctx: H qdd + C = S^T tau + J^T G lambda, with C the bias
    term minus the gravity forces plus the joints' viscous damping. H includes the
    reflected rotor inertia of the drives."""
    H = plant.CalcMassMatrix(ctx)
    C = plant.CalcBiasTerm(ctx) - plant.CalcGravityGeneralizedForces(ctx)
    if damped:
        v = plant.GetVelocities(ctx)
        for j in damped:
            s0, m = j.velocity_start(), j.num_velocities()
            C[s0:s0 + m] += j.GetDampingVector(ctx) * v[s0:s0 + m]
    return H, C


# --------------------------------------------------------------------------------------
# Contacts
# --------------------------------------------------------------------------------------


@dataclasses.dataclass
class ContactPoint:
    """A contact point C fixed on a body (or on a named frame) of the plant."""

    # Name of the body; a frame name (e.g. "r_sole") is accepted too, then p_BC is in it.
    body_name: str
    # Position of the point in the body (frame) B, m.
    p_BC: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
    # Unit contact normal in the world frame (pointing into the robot).
    normal_W: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 1.0])


def _tangent(n: np.ndarray, tangent_W) -> Optional[np.ndarray]:
    """tangent_W projected on the plane normal to n and normalised; None when it is None or
    (nearly) along n."""
    if tangent_W is None:
        return None
    t = np.asarray(tangent_W, dtype=float).reshape(3)
    t = t - float(t @ n) * n
    nt = float(np.linalg.norm(t))
    return t / nt if nt > 1e-6 else None


def friction_cone_generators(normal_W, mu: float, num_generators: int,
                             tangent_W=None) -> np.ndarray:
    """Unit generators (3 x Ng) of the linearized cone around normal_W: normalise(n + mu t_k).

    The first generator leans along tangent_W projected on the contact plane (a body's x
    axis: the pyramid turns with the body); None, or a tangent along n: the world
    construction (n crossed with the world axis least aligned with n)."""
    n = np.asarray(normal_W, dtype=float).reshape(3)
    n = n / np.linalg.norm(n)
    t1 = _tangent(n, tangent_W)
    if t1 is None:
        # A tangent not parallel to n: cross with the world axis least aligned with n.
        a = np.zeros(3)
        a[int(np.argmin(np.abs(n)))] = 1.0
        t1 = np.cross(n, a)
        t1 /= np.linalg.norm(t1)
    t2 = np.cross(n, t1)
    th = 2.0 * np.pi * np.arange(num_generators) / num_generators
    g = n[:, None] + mu * (np.outer(t1, np.cos(th)) + np.outer(t2, np.sin(th)))
    return g / np.linalg.norm(g, axis=0)


def contact_rotation(normal_W, tangent_W=None) -> np.ndarray:
    """Rows (t1, t2, n): world -> a contact frame whose z is the unit normal; t1 along
    tangent_W projected on the contact plane, or (None) from the world axes."""
    n = np.asarray(normal_W, dtype=float)
    n = n / np.linalg.norm(n)
    t1 = _tangent(n, tangent_W)
    if t1 is None:
        a = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        t1 = np.cross(n, a)
        t1 /= np.linalg.norm(t1)
    return np.vstack([t1, np.cross(n, t1), n])


def rigid_basis(P: np.ndarray) -> np.ndarray:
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


def resolve_frame(plant, name: str):
    """The body frame of a body, or a named frame (ValueError when neither exists)."""
    if plant.HasBodyNamed(name):
        return plant.GetBodyByName(name).body_frame()
    if plant.HasFrameNamed(name):
        return plant.GetFrameByName(name)
    raise ValueError(f"no body or frame named {name!r}")


class ContactSet:
    """Contact points grouped by the frame they are fixed in.

    ``groups``: one (frame, P (3 x k) points in the frame, rows (3k,) of these points in
    the stacked translational Jacobian, centroid of P) per frame, in first-seen order.
    ``Gb`` (3 nc x nc Ng) is the block-diagonal matrix of the friction generators, ``Jc``
    (3 nc x nv) and ``Jdv`` (3 nc) the stacked world translational Jacobians and bias
    accelerations of the points (``update_jacobians``)."""

    def __init__(self, plant, contact_points: Sequence[ContactPoint], num_generators: int,
                 tangents: str):
        if tangents not in CONTACT_TANGENTS:
            raise ValueError(f"contact_tangents must be one of {CONTACT_TANGENTS}, not "
                             f"{tangents!r}")
        self.nc = len(contact_points)
        self.ng = int(num_generators)
        self.tangents = tangents
        # each point's cone tangent (world; the x axis of its frame, "body"), or None
        self.tangents_W: Optional[np.ndarray] = None
        grouped: OrderedDict = OrderedDict()
        for i, c in enumerate(contact_points):
            grouped.setdefault(c.body_name, []).append(
                (i, np.asarray(c.p_BC, dtype=float).reshape(3)))
        self.groups = []
        for name, points in grouped.items():
            frame = resolve_frame(plant, name)
            P = np.array([p for _, p in points], dtype=float).T.copy()
            idx = np.array([i for i, _ in points], dtype=int)
            rows = (3 * idx[:, None] + np.arange(3)[None, :]).ravel()
            self.groups.append((frame, P, rows, P.mean(axis=1)))
        nv = plant.num_velocities()
        self.Jc = np.zeros((3 * self.nc, nv))
        self.Jdv = np.zeros(3 * self.nc)
        self.Gb = np.zeros((3 * self.nc, self.nc * self.ng))
        self.normals: Optional[np.ndarray] = None

    @staticmethod
    def key(contact_points: Sequence[ContactPoint]) -> tuple:
        """What makes two contact sets the same structure: the (frame, point) pairs."""
        p = np.array([np.asarray(c.p_BC, dtype=float).reshape(3)
                      for c in contact_points]).reshape(-1, 3)
        return (tuple(c.body_name for c in contact_points),
                np.ascontiguousarray(p, dtype=float).tobytes())

    def set_normals(self, normals: np.ndarray, mu: float, ctx=None) -> bool:
        """Recomputes the friction generators when the normals change, and with tangents
        "body" at every call (the bodies turn; needs the plant context ctx); True if they
        were recomputed."""
        if self.tangents == "body":
            if ctx is None:
                raise ValueError("ContactSet: tangents 'body' need the plant context")
            t = np.empty((self.nc, 3))
            for frame, _, rows, _ in self.groups:
                t[rows[::3] // 3] = frame.CalcRotationMatrixInWorld(ctx).matrix()[:, 0]
            self.tangents_W = t
        elif self.normals is not None and np.array_equal(normals, self.normals):
            return False
        self.normals = normals.copy()
        ng = self.ng
        for i in range(self.nc):
            self.Gb[3 * i:3 * i + 3, ng * i:ng * (i + 1)] = friction_cone_generators(
                normals[i], mu, ng, None if self.tangents_W is None else self.tangents_W[i])
        return True

    def update_jacobians(self, plant, ctx) -> None:
        W = plant.world_frame()
        for frame, P, rows, _ in self.groups:
            self.Jc[rows] = plant.CalcJacobianTranslationalVelocity(ctx, KV, frame, P, W, W)
            self.Jdv[rows] = plant.CalcBiasTranslationalAcceleration(
                ctx, KV, frame, P, W, W).T.ravel()

    def forces(self, lam: np.ndarray) -> np.ndarray:
        """(nc, 3) world forces on the robot at the points for cone coefficients lam."""
        return (self.Gb @ lam).reshape(self.nc, 3)


def check_contact_inputs(contact_points) -> tuple[list, np.ndarray, np.ndarray]:
    """(points, p (nc, 3), unit normals (nc, 3)) of a sequence of ContactPoint; raises
    ValueError for a malformed point, a non-finite value or a zero normal."""
    points = list(contact_points or [])
    nc = len(points)
    pn = np.array([(c.p_BC, c.normal_W) for c in points], dtype=float).reshape(nc, 2, 3)
    if not np.isfinite(pn).all():
        raise ValueError("non-finite contact point")
    normals = pn[:, 1]
    if nc:
        nn = np.sqrt(np.einsum("ij,ij->i", normals, normals))
        if nn.min() < 1e-9:
            raise ValueError("zero contact normal")
        normals = normals / nn[:, None]
    return points, pn[:, 0], normals


# --------------------------------------------------------------------------------------
# Programs
# --------------------------------------------------------------------------------------


class QpProgram:
    """A MathematicalProgram over x with named variable blocks and named row blocks:

        min  1/2 x^T Q x + bq^T x + c0
        s.t. Aeq x = beq            (equality blocks)
             lb <= A x <= ub        (inequality blocks)
             xl <= x <= xu          (bounds)

    built once with dense placeholder coefficients, then updated in place each tick from
    the buffers below (``push``). ``var(name)`` and ``eq(name)`` / ``ineq(name)`` are the
    slices of the blocks; ``x_prev`` is the warm start of the next solve."""

    def __init__(self, variables: Sequence[tuple[str, int]],
                 equalities: Sequence[tuple[str, int]] = (),
                 inequalities: Sequence[tuple[str, int]] = (), build_id: int = 0):
        self.build_id = build_id
        self._var, self.n = self._slices(variables)
        self._eq, self.neq = self._slices(equalities)
        self._ineq, self.m = self._slices(inequalities)
        n = self.n
        # Fortran order: Drake's UpdateCoefficients takes column-major matrices as they are.
        self.A = np.zeros((self.m, n), order="F")
        self.lb = np.full(self.m, -np.inf)
        self.ub = np.full(self.m, np.inf)
        self.Aeq = np.zeros((self.neq, n), order="F")
        self.beq = np.zeros(self.neq)
        self.xl = np.full(n, -np.inf)
        self.xu = np.full(n, np.inf)
        self.Q = np.zeros((n, n))
        self.bq = np.zeros(n)
        self.c0 = 0.0
        self.diag = np.diag_indices(n)
        prog = MathematicalProgram()
        self.prog = prog
        self.x = prog.NewContinuousVariables(n, "x")
        self.lin = prog.AddLinearConstraint(np.ones((self.m, n)), self.lb, self.ub, self.x) \
            if self.m else None
        self.eq_binding = prog.AddLinearEqualityConstraint(
            np.ones((self.neq, n)), np.zeros(self.neq), self.x) if self.neq else None
        self.bbox = prog.AddBoundingBoxConstraint(self.xl, self.xu, self.x)
        self.cost = prog.AddQuadraticCost(np.eye(n), np.zeros(n), 0.0, self.x, is_convex=True)
        self.x_prev: Optional[np.ndarray] = None

    @staticmethod
    def _slices(blocks) -> tuple[dict, int]:
        out, start = {}, 0
        for name, size in blocks:
            out[name] = slice(start, start + int(size))
            start += int(size)
        return out, start

    def var(self, name: str) -> Optional[slice]:
        return self._var.get(name)

    def eq(self, name: str) -> Optional[slice]:
        return self._eq.get(name)

    def ineq(self, name: str) -> Optional[slice]:
        return self._ineq.get(name)

    def finite(self) -> bool:
        """Whether every coefficient is a number (bounds may be infinite)."""
        return bool(np.isfinite(self.Q).all() and np.isfinite(self.bq).all()
                    and np.isfinite(self.A).all() and np.isfinite(self.Aeq).all()
                    and np.isfinite(self.beq).all() and not np.isnan(self.lb).any()
                    and not np.isnan(self.ub).any() and not np.isnan(self.xl).any()
                    and not np.isnan(self.xu).any() and np.isfinite(self.c0))

    def push(self) -> None:
        """Writes the buffers into the program's bindings (in place)."""
        # Q is symmetric: its (F-contiguous) transpose avoids a copy
        self.cost.evaluator().UpdateCoefficients(self.Q.T, self.bq, self.c0, is_convex=True)
        if self.lin is not None:
            self.lin.evaluator().UpdateCoefficients(self.A, self.lb, self.ub)
        if self.eq_binding is not None:
            self.eq_binding.evaluator().UpdateCoefficients(self.Aeq, self.beq)
        self.bbox.evaluator().set_bounds(self.xl, self.xu)


class ProgramCache:
    """Programs by structure key, least recently used dropped beyond ``max_size``."""

    def __init__(self, max_size: int):
        self.max_size = max(1, int(max_size))
        self._programs: OrderedDict = OrderedDict()
        self.builds = 0  # programs built so far

    def get(self, key, build: Callable[[int], object]):
        """(program, built): the cached program of `key`, or build(build_id) stored."""
        prog = self._programs.get(key)
        if prog is not None:
            self._programs.move_to_end(key)
            return prog, False
        self.builds += 1
        prog = build(self.builds)
        self._programs[key] = prog
        while len(self._programs) > self.max_size:
            self._programs.popitem(last=False)
        return prog, True

    def values(self):
        return self._programs.values()

    def clear(self) -> None:
        self._programs.clear()

    def __len__(self) -> int:
        return len(self._programs)


def add_task_costs(prog: QpProgram, terms: Sequence[tuple], M: np.ndarray, m0: np.ndarray,
                   cols: slice) -> None:
    """Adds sum_k || sqrt(W_k) (J_k qdd + Jdot_k v - a*_k) ||^2 to prog's cost, for the
    formulation's accelerations qdd = M x[cols] + m0 (M = identity, m0 = 0 when qdd is a
    variable block). terms: (J (m x nv), rhs = a* - Jdot v (m,), w (m,)) per task."""
    if not terms:
        return
    J = np.vstack([t[0] for t in terms])
    y = np.concatenate([t[1] for t in terms])
    w = np.concatenate([t[2] for t in terms])
    if M is None:  # qdd is the variable block itself
        JM, r = J, y
    else:
        JM, r = J @ M, y - J @ m0
    WJ = JM * w[:, None]
    prog.Q[cols, cols] += 2.0 * (JM.T @ WJ)
    prog.bq[cols] -= 2.0 * (WJ.T @ r)
    prog.c0 += float(r @ (w * r))


def task_terms(tasks: Sequence, plant, ctx, who: str) -> tuple[list, list]:
    """Evaluates the active tasks: ([(J, a* - Jdot v, row weights)], [(name, task, term)]).
    Raises ValueError naming a task that cannot be evaluated."""
    terms, used = [], []
    seen: dict = {}
    for task in tasks:
        if not task.active or task.weight <= 0:
            continue
        try:
            term = task.evaluate(plant, ctx)
            desired = task.desired_acceleration(term)
            w = task.row_weight_vector(term.dim)
        except Exception as exc:  # noqa: BLE001 - reported as a failed tick
            raise ValueError(f"task_error: {task.name}: {type(exc).__name__}: {exc}") from None
        name = task.name
        if name in seen:
            seen[name] += 1
            name = f"{name}#{seen[name]}"
        else:
            seen[name] = 0
        terms.append((term.J, desired - term.Jdot_v, w))
        used.append((name, task, term))
    return terms, used


# --------------------------------------------------------------------------------------
# Solvers
# --------------------------------------------------------------------------------------

SOLVER_CLASSES = {
    "clarabel": "ClarabelSolver",
    "osqp": "OsqpSolver",
    "daqp": "DaqpSolver",
    "scs": "ScsSolver",
    "gurobi": "GurobiSolver",
    "mosek": "MosekSolver",
    "snopt": "SnoptSolver",
    "ipopt": "IpoptSolver",
    "nlopt": "NloptSolver",
}

# Tolerances tuned for this problem size (docs/gain_qp.md); the configs' solver_options
# override them.
TUNED_DEFAULTS = {
    "clarabel": {},
    "osqp": {"eps_abs": 1e-6, "eps_rel": 1e-6, "polishing": 1, "max_iter": 20000,
             "adaptive_rho_interval": 25},
    "daqp": {},
    "scs": {"eps_abs": 1e-6, "eps_rel": 1e-6},
}


def available_solvers() -> list[str]:
    """Solver names (the configs' `solver`) available and enabled in this drake."""
    out = []
    for name, cls_name in SOLVER_CLASSES.items():
        cls = getattr(_ps, cls_name, None)
        if cls is None:
            continue
        try:
            s = cls()
            if s.available() and s.enabled():
                out.append(name)
        except Exception:  # noqa: BLE001 - probing only
            pass
    return out


STATUS_NAMES = {
    SolutionResult.kSolutionFound: "solved",
    SolutionResult.kInfeasibleConstraints: "infeasible",
    SolutionResult.kInfeasibleOrUnbounded: "infeasible",
    SolutionResult.kUnbounded: "unbounded",
    SolutionResult.kDualInfeasible: "dual_infeasible",
    SolutionResult.kIterationLimit: "iteration_limit",
    SolutionResult.kInvalidInput: "invalid_input",
    SolutionResult.kSolverSpecificError: "solver_specific_error",
}


def status_name(result) -> str:
    r = result.get_solution_result()
    return STATUS_NAMES.get(r, str(r).split(".")[-1])


def details_info(result):
    """(iterations, solver_reported_time, solver_status_text) from the solver details."""
    try:
        d = result.get_solver_details()
    except Exception:  # noqa: BLE001
        return None, None, ""
    it = None
    for attr in ("iterations", "iter"):
        if hasattr(d, attr):
            try:
                it = int(getattr(d, attr))
            except Exception:  # noqa: BLE001
                pass
            break
    t = None
    for attr in ("solve_time", "optimizer_time", "run_time"):
        if hasattr(d, attr):
            try:
                t = float(getattr(d, attr))
            except Exception:  # noqa: BLE001
                pass
            break
    st = ""
    for attr in ("status", "status_val", "exitflag", "scs_status", "rescode", "info"):
        if hasattr(d, attr):
            st = f"{attr}={getattr(d, attr)}"
            break
    return it, t, st


def resolve_solver_name(name: str) -> str:
    """ "auto" -> the fastest available solver for these QPs (benchmarks/bench_gain_qp.py):
    DAQP (drake >= 1.52), else Clarabel."""
    name = name.lower()
    if name != "auto":
        return name
    return "daqp" if "daqp" in available_solvers() else "clarabel"


def make_solver(name: str, use_tuned_defaults: bool, overrides: dict, who: str):
    """(solver name, solver or None, SolverOptions, available) for a config's solver field.
    Raises ValueError naming `who` for an unknown name."""
    solver_name = resolve_solver_name(name)
    if solver_name not in SOLVER_CLASSES:
        raise ValueError(f"{who}: unknown solver {name!r}; one of {sorted(SOLVER_CLASSES)}")
    cls = getattr(_ps, SOLVER_CLASSES[solver_name], None)
    solver = cls() if cls is not None else None
    available = bool(solver is not None and solver.available() and solver.enabled())
    options = SolverOptions()
    if solver is not None:
        sid = solver.solver_id()
        opts = dict(TUNED_DEFAULTS.get(solver_name, {})) if use_tuned_defaults else {}
        opts.update(overrides)
        for key, value in opts.items():
            options.SetOption(sid, key, value)
    return solver_name, solver, options, available


def solve_program(solver, options, prog: QpProgram, warm_start: bool, violation_tolerance,
                  common: dict):
    """One solver call on a program: (status, x or None).

    Warm-starts from prog.x_prev (reset on failure); checks a "solved" answer against the
    program's buffers: worse than `violation_tolerance` (relative to 1 + |value|) is
    "inaccurate". Fills solve_time, solver_reported_time, iterations,
    constraint_violation and optimal_cost into `common`."""
    x0 = prog.x_prev if (warm_start and prog.x_prev is not None) else None
    ts0 = time.perf_counter()
    result = solver.Solve(prog.prog, x0, options)
    ts1 = time.perf_counter()
    status = status_name(result)
    iters, rep_t, det = details_info(result)
    common.update(solve_time=ts1 - ts0, solver_reported_time=rep_t, iterations=iters)
    if not result.is_success():
        prog.x_prev = None
        if status == "solver_specific_error" and det:
            status = f"{status} ({det})"
        return status, None
    xs = result.get_x_val()
    common["optimal_cost"] = float(result.get_optimal_cost())
    if not np.isfinite(xs).all():
        prog.x_prev = None
        return "non_finite_solution", None
    with np.errstate(invalid="ignore"):
        viol = float(np.max(np.maximum(prog.xl - xs, xs - prog.xu) / (1.0 + np.abs(xs)),
                            initial=0.0))
        if prog.m:
            Ax = prog.A @ xs
            viol = max(viol, float(np.max(np.maximum(prog.lb - Ax, Ax - prog.ub)
                                          / (1.0 + np.abs(Ax)))))
        if prog.neq:
            Ax = prog.Aeq @ xs
            viol = max(viol, float(np.max(np.abs(Ax - prog.beq) / (1.0 + np.abs(Ax)))))
    viol = max(viol, 0.0)
    common["constraint_violation"] = viol
    if violation_tolerance is not None and viol > violation_tolerance:
        prog.x_prev = None
        return "inaccurate", None
    prog.x_prev = xs.copy()
    return status, xs
