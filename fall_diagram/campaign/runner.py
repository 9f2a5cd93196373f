"""The unit of work of a campaign: one resolved scenario, one method -> a result record.

``run_task`` is a pure function of its task (it builds its own diagram, simulates,
computes the metrics; nothing global is read or written), so every engine calls the same
function, in a worker process or a Ray task, and a result can be regenerated from its
run folder's scenario.yaml alone (``fall-diagram run scenario.yaml --method M`` gives the
same metrics). It never raises: a failure is a status and an error text.
"""

from __future__ import annotations

import io
import time
import traceback

import numpy as np

from fall_diagram.campaign.spec import RunSpec
from fall_diagram.scenario import ScenarioError, load_scenario
from fall_diagram.simulate import SimulationError, run

# status of a finished run
OK = "ok"
ERROR = "error"  # the run raised (a bad scenario for this fall, a bug)
DIVERGED = "diverged"  # the state became non-finite
FAILED = "failed"  # Drake's simulator raised
TIMEOUT = "timeout"  # over the campaign's run_time_limit
CRASHED = "crashed"  # the worker process died (killed, out of memory, a segfault)
STATUSES = (OK, ERROR, DIVERGED, FAILED, TIMEOUT, CRASHED)


def make_task(spec: RunSpec, run_time_limit: float, keep_logs: bool) -> dict:
    """The picklable task of one run (what crosses to a worker)."""
    return {"run_id": spec.run_id, "scenario_yaml": spec.scenario_yaml,
            "scenario_name": spec.scenario_name, "method": spec.method,
            "run_time_limit": float(run_time_limit), "keep_logs": bool(keep_logs)}


def _npz_bytes(result) -> bytes:
    robot = result.fall.robot
    buffer = io.BytesIO()
    np.savez_compressed(buffer, motors=np.array(robot.motors),
                        contact_force_names=np.array(robot.contact_force_names),
                        **result.logs)
    return buffer.getvalue()


def run_task(task: dict) -> dict:
    """Runs one task; returns {run_id, status, error, metrics, wall_time_s, log_npz}."""
    start = time.perf_counter()
    out = {"run_id": task["run_id"], "status": OK, "error": None, "metrics": None,
           "log_npz": None}
    try:
        scenario = load_scenario(data=task["scenario_yaml"],
                                 scenario_name=task["scenario_name"])
        result = run(scenario, task["method"], record=False,
                     wall_time_limit=task["run_time_limit"])
        out["metrics"] = result.metrics
        if task.get("keep_logs"):
            out["log_npz"] = _npz_bytes(result)
    except SimulationError as e:
        out["status"] = {"diverged": DIVERGED, "timeout": TIMEOUT}.get(e.kind, FAILED)
        out["error"] = str(e)
    except ScenarioError as e:
        out["status"], out["error"] = ERROR, str(e)
    except Exception as e:  # noqa: BLE001 - a campaign records a failed run and goes on
        last = traceback.extract_tb(e.__traceback__)[-1]
        out["status"] = ERROR
        out["error"] = (f"{type(e).__name__}: {' '.join(str(e).split())[:300]} "
                        f"({last.filename.split('/')[-1]}:{last.lineno})")
    out["wall_time_s"] = time.perf_counter() - start
    return out
