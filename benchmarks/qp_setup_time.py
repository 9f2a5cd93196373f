"""Where a QP's solver call goes, in the closed loop: the solver's own setup and solve
against the wall time of Drake's Solve call (not a test).

    python benchmarks/qp_setup_time.py [SCENARIO.yaml ...] [--method adaptive]
        [--duration S] [--set KEY=VALUE ...]
    python benchmarks/qp_setup_time.py --synthetic 100,150,0 --synthetic 100,150,36

Default scenarios: drop_1m_paper_qp (2 s) and push_forward. Every solver the QPs make
(`fall_diagram.qp_core.make_solver`) is wrapped so that each Solve call is timed and its
solver details read: for DAQP `setup_time` (the factorisation of the Hessian and of the
constraints in its space, at every call: Drake's wrapper uses DAQP's one-shot API) and
`solve_time` (its active-set iterations), and the program's size (variables, inequality
and equality rows, the bounds aside). Prints one markdown row per scenario and QP (the
`who` its solver was made for): calls, medians (ms) and sizes. The wrapper adds about a
microsecond per call; the times are the machine's, so compare within one invocation.

`--synthetic N,M,NEQ` instead: a program of the project's shape (`qp_core.QpProgram`: one
dense inequality block of M rows, NEQ equality rows, bounds on the N variables) with
random dense data (seed 0) and a new linear cost at each of 300 calls, solved by DAQP;
the medians of the last 250.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from stage_probe import load  # noqa: E402

import fall_diagram.gain_qp as gain_qp  # noqa: E402
import fall_diagram.qp_core as qp_core  # noqa: E402
from fall_diagram.simulate import run  # noqa: E402

DEFAULTS = [("drop_1m_paper_qp", 2.0), ("push_forward", None)]


class TimedSolver:
    """A solver whose Solve calls are timed and recorded into `calls` under `who`."""

    def __init__(self, solver, who: str, calls: dict):
        self._solver, self._who, self._calls = solver, who, calls

    def Solve(self, prog, x0, options):  # noqa: N802 - Drake's name
        t0 = time.perf_counter()
        result = self._solver.Solve(prog, x0, options)
        wall = time.perf_counter() - t0
        d = result.get_solver_details()
        setup = float(getattr(d, "setup_time", np.nan))
        solve = float(getattr(d, "solve_time", np.nan))
        iters = float(getattr(d, "iterations", np.nan))
        rows = sum(b.evaluator().num_constraints() for b in prog.linear_constraints())
        eqs = sum(b.evaluator().num_constraints() for b in prog.linear_equality_constraints())
        self._calls.setdefault(self._who, []).append(
            (wall, setup, solve, iters, prog.num_vars(), rows, eqs))
        return result

    def __getattr__(self, name):
        return getattr(self._solver, name)


def synthetic(n: int, m: int, neq: int, calls: int = 300) -> None:
    """DAQP on a random dense program of n variables, m inequality and neq equality rows."""
    from pydrake.solvers import DaqpSolver, SolverOptions

    rng = np.random.default_rng(0)
    prog = qp_core.QpProgram([("x", n)], [("eq", neq)], [("in", m)])
    M = rng.standard_normal((n, n))
    prog.Q[:] = M @ M.T + n * np.eye(n)
    prog.A[:] = rng.standard_normal((m, n))
    prog.lb[:], prog.ub[:] = -1.0 - rng.random(m), 1.0 + rng.random(m)
    prog.Aeq[:] = rng.standard_normal((neq, n))
    prog.beq[:] = 0.1 * rng.standard_normal(neq)
    prog.xl[:], prog.xu[:] = -10.0, 10.0
    solver, options = TimedSolver(DaqpSolver(), "daqp", {}), SolverOptions()
    for _ in range(calls):
        prog.bq[:] = rng.standard_normal(n)
        prog.push()
        solver.Solve(prog.prog, None, options)
    med = np.nanmedian(np.array(solver._calls["daqp"][50:]), axis=0)
    print(f"| synthetic | DAQP | {calls - 50} | {med[0] * 1e3:.3f} | {med[1] * 1e3:.3f} | "
          f"{med[2] * 1e3:.3f} | {med[3]:.0f} | {n} | {m} | {neq} |")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("scenarios", nargs="*", type=Path)
    p.add_argument("--method", default="adaptive")
    p.add_argument("--duration", type=float, default=None)
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="a scenario field for every run (as fall-diagram's --set)")
    p.add_argument("--synthetic", action="append", default=[], metavar="N,M,NEQ",
                   help="a random program of this size instead of the scenarios")
    args = p.parse_args()
    header = ("| scenario | QP | calls | Solve wall (ms) | solver setup | solver solve | "
              "iterations | variables | inequality rows | equality rows |\n"
              "|---|---|---|---|---|---|---|---|---|---|")
    if args.synthetic:
        print(header)
        for size in args.synthetic:
            synthetic(*(int(v) for v in size.split(",")))
        return
    todo = ([(s, args.duration) for s in args.scenarios] if args.scenarios else
            [(REPO / "scenarios" / f"{n}.yaml", args.duration or d) for n, d in DEFAULTS])
    calls: dict = {}
    make = qp_core.make_solver

    def timed_make_solver(name, tuned, overrides, who):
        solver_name, solver, options, available = make(name, tuned, overrides, who)
        return solver_name, TimedSolver(solver, who, calls), options, available

    qp_core.make_solver = timed_make_solver
    gain_qp.make_solver = timed_make_solver
    print(header)
    for path, duration in todo:
        calls.clear()
        run(load(path, args.set), args.method, record=False, duration=duration)
        for who, rows in calls.items():
            a = np.array(rows)
            med = np.nanmedian(a, axis=0)
            print(f"| {path.stem} | {who} | {len(a)} | {med[0] * 1e3:.3f} | "
                  f"{med[1] * 1e3:.3f} | {med[2] * 1e3:.3f} | {med[3]:.0f} | "
                  f"{med[4]:.0f} | {med[5]:.0f} | {med[6]:.0f} |")


if __name__ == "__main__":
    main()
