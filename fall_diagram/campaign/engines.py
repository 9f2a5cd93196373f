"""Engines: the same run function on a local process pool or on Ray tasks.

An engine owns no science: it takes picklable tasks, calls ``fn(task)`` (by default
``runner.run_task``) somewhere, and hands each result dict to ``on_result`` in the parent
process, as it arrives. Only the parent writes files.

Both engines keep at most ``workers`` runs in flight, so that a run's wall-time limit
counts from its start. A run over its limit is stopped by the run itself (the simulation
loop checks the wall clock every 50 ms of simulated time); one that does not return
within the limit plus a grace period (a call stuck inside a solver) is killed.
"""

from __future__ import annotations

import collections
import multiprocessing as mp
import multiprocessing.connection
import os
import time
from typing import Callable

from fall_diagram.campaign.runner import CRASHED, TIMEOUT, run_task

# Worker processes run one simulation each on one core: no BLAS / OpenMP thread pools.
SINGLE_THREAD_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1",
                     "MKL_NUM_THREADS": "1", "NUMEXPR_NUM_THREADS": "1",
                     "VECLIB_MAXIMUM_THREADS": "1"}


class EngineError(ValueError):
    """An engine that cannot run here (Ray missing, a bad option)."""


# An engine kills a run that has not stopped itself this long after its limit (s).
GRACE_S = 30.0


def hard_limit(run_time_limit: float, grace: float = GRACE_S) -> float:
    """When an engine kills a run that did not stop itself (s)."""
    return 1.2 * run_time_limit + grace


def _failure(task: dict, status: str, error: str, wall: float) -> dict:
    return {"run_id": task["run_id"], "status": status, "error": error, "metrics": None,
            "log_npz": None, "wall_time_s": wall}


READY = "ready"


def _worker_main(conn, fn) -> None:
    """A local worker: say it is ready (its imports done), then receive a task and send
    its result, until told to stop (None)."""
    conn.send(READY)
    while True:
        try:
            task = conn.recv()
        except EOFError:
            return
        if task is None:
            return
        conn.send(fn(task))


class LocalEngine:
    """A pool of spawned worker processes, each running one task at a time."""

    name = "local"

    def __init__(self, workers: int = 1, grace: float = GRACE_S):
        if workers < 1:
            raise EngineError("--workers must be >= 1")
        self.workers = int(workers)
        self.grace = float(grace)

    def _spawn(self, ctx, fn):
        parent, child = ctx.Pipe()
        saved = {k: os.environ.get(k) for k in SINGLE_THREAD_ENV}
        os.environ.update(SINGLE_THREAD_ENV)  # inherited by the spawned process only
        try:
            proc = ctx.Process(target=_worker_main, args=(child, fn), daemon=True)
            proc.start()
        finally:
            for k, v in saved.items():
                if v is None:
                    os.environ.pop(k, None)
                else:
                    os.environ[k] = v
        child.close()
        return {"proc": proc, "conn": parent, "task": None, "started": 0.0, "ready": False}

    def run(self, tasks: list[dict], on_result: Callable[[dict], None],
            fn: Callable[[dict], dict] = run_task) -> None:
        ctx = mp.get_context("spawn")
        pending = collections.deque(tasks)
        pool = [self._spawn(ctx, fn) for _ in range(min(self.workers, len(tasks)))]
        try:
            while pending or any(w["task"] is not None for w in pool):
                for w in pool:
                    if w["ready"] and w["task"] is None and pending:
                        w["task"], w["started"] = pending.popleft(), time.perf_counter()
                        w["conn"].send(w["task"])
                waiting = [w for w in pool if w["task"] is not None or not w["ready"]]
                ready = mp.connection.wait([w["conn"] for w in waiting], timeout=0.5)
                now = time.perf_counter()
                for i, w in enumerate(pool):
                    if not w["ready"]:
                        if w["conn"] in ready:
                            try:
                                w["ready"] = w["conn"].recv() == READY
                            except (EOFError, OSError):
                                raise RuntimeError("a campaign worker process died while "
                                                   "starting (its imports failed?)") from None
                        continue
                    if w["task"] is None:
                        continue
                    task, wall = w["task"], now - w["started"]
                    if w["conn"] in ready:
                        try:
                            result = w["conn"].recv()
                        except (EOFError, OSError):
                            code = w["proc"].exitcode
                            w["proc"].join(timeout=5)
                            result = _failure(task, CRASHED, "the worker process died "
                                              f"(exit code {w['proc'].exitcode if code is None else code})",
                                              wall)
                            pool[i] = self._spawn(ctx, fn)
                        else:
                            w["task"] = None
                        on_result(result)
                    elif wall > hard_limit(task["run_time_limit"], self.grace):
                        w["proc"].kill()
                        w["proc"].join(timeout=5)
                        pool[i] = self._spawn(ctx, fn)
                        on_result(_failure(task, TIMEOUT, f"killed after {wall:.0f} s: over "
                                           f"its run_time_limit of {task['run_time_limit']:g} s",
                                           wall))
        finally:
            for w in pool:
                try:
                    w["conn"].send(None)
                except (OSError, BrokenPipeError):
                    pass
            for w in pool:
                w["proc"].join(timeout=5)
                if w["proc"].is_alive():
                    w["proc"].kill()


class RayEngine:
    """The run function as Ray tasks, on a local Ray instance or a cluster.

    Without ``address`` it starts a local Ray instance with ``workers`` CPUs; with one it
    joins that cluster and keeps ``workers`` runs in flight (default: the cluster's CPUs).
    The cluster's nodes must have fall_diagram installed (docs/campaigns.md)."""

    name = "ray"

    def __init__(self, workers: int | None = None, address: str | None = None,
                 grace: float = GRACE_S):
        try:
            import ray  # noqa: F401 - optional dependency
        except ImportError:
            raise EngineError("--backend ray needs Ray: pip install 'fall_diagram[ray]'") from None
        self.address = address
        self.workers = workers
        self.grace = float(grace)

    def run(self, tasks: list[dict], on_result: Callable[[dict], None],
            fn: Callable[[dict], dict] = run_task) -> None:
        import ray

        started_here = not ray.is_initialized()
        if started_here:
            kwargs = dict(include_dashboard=False, log_to_driver=False,
                          runtime_env={"env_vars": dict(SINGLE_THREAD_ENV)})
            if self.address:
                ray.init(address=self.address, **kwargs)
            else:
                ray.init(num_cpus=self.workers or 1, **kwargs)
        try:
            workers = self.workers or max(1, int(ray.cluster_resources().get("CPU", 1)))
            remote = ray.remote(num_cpus=1, max_retries=0)(fn)
            pending = collections.deque(tasks)
            inflight: dict = {}  # ObjectRef -> (task, start)
            while pending or inflight:
                while pending and len(inflight) < workers:
                    task = pending.popleft()
                    inflight[remote.remote(task)] = (task, time.perf_counter())
                done, _ = ray.wait(list(inflight), num_returns=1, timeout=0.5)
                now = time.perf_counter()
                for ref in done:
                    task, start = inflight.pop(ref)
                    try:
                        result = ray.get(ref)
                    except Exception as e:  # noqa: BLE001 - a lost worker, a killed task
                        result = _failure(task, CRASHED, f"Ray task failed: "
                                          f"{type(e).__name__}: {str(e).splitlines()[0][:300]}",
                                          now - start)
                    on_result(result)
                for ref, (task, start) in list(inflight.items()):
                    if now - start > hard_limit(task["run_time_limit"], self.grace):
                        ray.cancel(ref, force=True)
                        del inflight[ref]
                        on_result(_failure(task, TIMEOUT, f"cancelled after {now - start:.0f} s:"
                                           f" over its run_time_limit of "
                                           f"{task['run_time_limit']:g} s", now - start))
        finally:
            if started_here:
                ray.shutdown()


def make_engine(backend: str, workers: int | None, address: str | None = None):
    if backend == "local":
        if address:
            raise EngineError("--ray-address needs --backend ray")
        return LocalEngine(workers or 1)
    if backend == "ray":
        return RayEngine(workers, address)
    raise EngineError(f"unknown backend '{backend}' (local or ray)")
