"""Solver plumbing shared by the gain QP and the pre-impact QP: solver choice and options,
one solver call on a cached program with warm start and a check of the answer."""

import dataclasses
import time
from typing import Optional, Union

import numpy as np
import pydrake.solvers as _ps
from pydrake.solvers import SolutionResult, SolverOptions

@dataclasses.dataclass
class QpSolverConfig:
    """Solver fields common to GainQpConfig and PreImpactQpConfig (flat in their YAML)."""

    # Add joint damping (d * v) from the model to C.
    include_joint_damping: bool = True
    # Warm-start the solver with the previous solution of the same program.
    warm_start: bool = True
    # Solver: "auto" (DAQP where available, drake >= 1.52, else Clarabel), "clarabel",
    # "osqp", "daqp", "scs", "gurobi", "mosek", or the (slow) NLP solvers "snopt",
    # "ipopt", "nlopt"; whichever is available and enabled (available_solvers()).
    # (Drake's Clp returned wrong optima on these QPs: not offered.)
    solver: str = "auto"
    # Solver option overrides {name: value}, passed to SolverOptions for the chosen solver
    # (write floats with a decimal point: ints and floats are different option types).
    solver_options: dict[str, Union[int, float, str]] = dataclasses.field(
        default_factory=dict
    )
    # Use the built-in per-solver defaults (TUNED_DEFAULTS) before the overrides above.
    use_tuned_solver_defaults: bool = True
    # A "solved" answer whose worst constraint violation, relative to 1 + |value|, exceeds
    # this is reported as success=False, status "inaccurate"; None = no check.
    violation_tolerance: Optional[float] = 1e-4
    # Number of programs (contact configurations / structures) kept in the cache (LRU).
    max_cached_programs: int = 16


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

# Tolerances tuned for this problem size (see docs/gain_qp.md); overridden by
# the configs' solver_options.
TUNED_DEFAULTS = {
    "clarabel": {},
    "osqp": {
        "eps_abs": 1e-6,
        "eps_rel": 1e-6,
        "polishing": 1,
        "max_iter": 20000,
        "adaptive_rho_interval": 25,
    },
    "daqp": {},
    "scs": {"eps_abs": 1e-6, "eps_rel": 1e-6},
}


def available_solvers() -> list[str]:
    """Solver names (GainQpConfig.solver, PreImpactQpConfig.solver) that are available and enabled here."""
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
    if hasattr(d, "run_time"):  # OSQP: setup + solve + polish
        t = float(d.run_time)
    st = ""
    for attr in ("status", "status_val", "exitflag", "scs_status", "rescode", "info"):
        if hasattr(d, attr):
            st = f"{attr}={getattr(d, attr)}"
            break
    return it, t, st


def resolve_solver_name(name: str) -> str:
    """ "auto" -> the fastest available solver for this QP (benchmarks/bench_gain_qp.py):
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


def solve_program(solver, options, prog, warm_start: bool, violation_tolerance, common: dict):
    """One solver call on a cached program: (status, x or None).

    prog holds the MathematicalProgram (`prog.prog`), the previous solution for the warm
    start (`x_prev`, reset here on failure) and the coefficient buffers of its constraints
    (`xl, xu` bounds, `A, lb, ub, m` rows, `Aeq, beq, neq` equalities), against which a
    "solved" answer is checked: worse than `violation_tolerance` (relative to 1 + |value|)
    is "inaccurate". Fills the timings, the violation and "optimal_cost" into `common`."""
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
