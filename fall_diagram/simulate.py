"""Run a scenario: build the diagram, simulate, record, log, compute metrics, write outputs."""

from __future__ import annotations

import dataclasses as dc
import json
import os
import sys
import time
from pathlib import Path
from typing import Callable

import numpy as np
from pydrake.geometry import Meshcat, MeshcatParams
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import EventStatus

from fall_diagram.diagram import FallDiagram, MakeFallDiagram
from fall_diagram.layouts import REST_STATE
from fall_diagram.metrics import compute_metrics
from fall_diagram.scenario import Scenario


class SimulationError(RuntimeError):
    """The simulation could not continue: names the time. ``kind`` is "diverged" (the
    state is no longer finite), "failed" (Drake raised) or "timeout" (the run exceeded its
    wall-time limit)."""

    def __init__(self, message: str, kind: str = "failed"):
        super().__init__(message)
        self.kind = kind


@dc.dataclass
class RunResult:
    fall: FallDiagram
    metrics: dict
    logs: dict[str, np.ndarray]
    html: str | None


_MESHCAT: Meshcat | None = None


def shared_meshcat() -> Meshcat:
    """One headless Meshcat server per process (each owns a localhost port)."""
    global _MESHCAT
    if _MESHCAT is None:
        params = MeshcatParams()
        params.host = "localhost"
        _MESHCAT = Meshcat(params)
    return _MESHCAT


def collect_logs(fall: FallDiagram, context) -> dict[str, np.ndarray]:
    logs: dict[str, np.ndarray] = {}
    for name, sink in fall.loggers.items():
        log = sink.FindLog(context)
        logs[name] = log.data().T.copy()
        if name == "state":
            logs["t"] = log.sample_times().copy()
        else:
            logs[f"t_{name}"] = log.sample_times().copy()
    return logs


def run(
    scenario: Scenario,
    method: str | None = None,
    out_dir: Path | str | None = None,
    *,
    duration: float | None = None,
    record: bool | None = None,
    progress: Callable[[float, float], None] | None = None,
    wall_time_limit: float | None = None,
) -> RunResult:
    """Simulates one scenario with one method; writes metrics.json, log.npz and
    recording.html into out_dir when given.

    The run ends at ``duration`` (default: the scenario's), or earlier once the robot is at
    rest when the scenario's ``stop_at_rest.enabled`` is set. ``wall_time_limit`` (s): raise
    SimulationError(kind="timeout") once the run has taken longer than this."""
    record = scenario.recording.enabled if record is None else record
    if out_dir is not None:
        check_writable(Path(out_dir))
    meshcat = None
    if record:
        meshcat = shared_meshcat()
        meshcat.Delete()
        meshcat.DeleteRecording()
    fall = MakeFallDiagram(scenario, method=method, meshcat=meshcat)
    simulator = Simulator(fall.diagram)
    context = simulator.get_mutable_context()
    fall.set_initial_state(context)
    end = scenario.duration if duration is None else duration
    where = f"scenario '{scenario.name}', method '{fall.method}'"
    if scenario.stop_at_rest.enabled:
        rest_context = fall.rest.GetMyContextFromRoot(context)

        def stop_when_at_rest(root_context):
            if REST_STATE.get(fall.rest.rest_state(rest_context), "settled_at") >= 0:
                return EventStatus.ReachedTermination(fall.rest, "at rest")
            return EventStatus.Succeeded()

        simulator.set_monitor(stop_when_at_rest)
    if fall.visualizer is not None:
        fall.visualizer.StartRecording(False)
    wall_start = time.perf_counter()
    simulator.Initialize()
    plant_context = fall.plant.GetMyContextFromRoot(context)
    chunk = 0.05
    t = 0.0
    while t < end - 1e-12:
        t = min(end, t + chunk)
        try:
            simulator.AdvanceTo(t)
        except Exception as e:
            text = " ".join(str(e).split())
            x = fall.plant.GetPositionsAndVelocities(plant_context)
            # a NaN that Drake's solver met first is a diverged state, not a solver bug
            diverged = not np.all(np.isfinite(x)) or "NaN" in text
            raise SimulationError(
                f"{where}: simulation failed near t = {context.get_time():.4f} s"
                + (" (a non-finite value: the state diverged)" if diverged else "")
                + f": {text[:400]}", kind="diverged" if diverged else "failed") from None
        x = fall.plant.GetPositionsAndVelocities(plant_context)
        if not np.all(np.isfinite(x)):
            raise SimulationError(
                f"{where}: the plant state is not finite at t = {context.get_time():.4f} s",
                kind="diverged")
        if progress is not None:
            progress(context.get_time(), end)
        if context.get_time() < t - 1e-9:
            break  # the monitor ended the run: at rest
        if wall_time_limit is not None and time.perf_counter() - wall_start > wall_time_limit:
            raise SimulationError(
                f"{where}: exceeded its wall-time limit of {wall_time_limit:g} s at "
                f"t = {context.get_time():.4f} s", kind="timeout")
    wall_time = time.perf_counter() - wall_start
    html = None
    if fall.visualizer is not None:
        fall.visualizer.StopRecording()
        fall.visualizer.PublishRecording()
        html = meshcat.StaticHtml()
    logs = collect_logs(fall, context)
    metrics = compute_metrics(fall, logs, wall_time, context.get_time())
    result = RunResult(fall=fall, metrics=metrics, logs=logs, html=html)
    if out_dir is not None:
        write_outputs(result, Path(out_dir))
    return result


def check_writable(out_dir: Path) -> None:
    """Raises OutputError naming the folder when out_dir cannot be created or written."""
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        probe = out_dir / f".write-test-{os.getpid()}"
        probe.write_text("")
        probe.unlink()
    except OSError as e:
        raise OutputError(f"output folder '{out_dir}' is not writable: "
                          f"{e.strerror or e}") from None


class OutputError(OSError):
    """An output folder that cannot be written (the command line exits with status 2)."""


def write_outputs(result: RunResult, out_dir: Path) -> None:
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "metrics.json").write_text(json.dumps(result.metrics, indent=2) + "\n")
    robot = result.fall.robot
    np.savez_compressed(
        out_dir / "log.npz",
        motors=np.array(robot.motors),
        impact_bodies=np.array([b.name for b in robot.impact_bodies]),
        effort_limit=robot.effort_limit,
        lower=robot.lower,
        upper=robot.upper,
        q_index=robot.q_index,
        v_index=robot.v_index,
        **result.logs,
    )
    if result.html is not None:
        (out_dir / "recording.html").write_text(result.html)


def stderr_progress(label: str) -> Callable[[float, float], None]:
    """A one-line progress indication on stderr, shown only after a couple of seconds."""
    start = time.perf_counter()
    shown = [False]

    def report(t: float, end: float) -> None:
        elapsed = time.perf_counter() - start
        if elapsed < 2.0 and t < end:
            return
        if not sys.stderr.isatty() and t < end and int(t / end * 10) == int((t - 0.05) / end * 10):
            return  # in a log file: one line per 10 %
        shown[0] = True
        end_char = "\n" if t >= end or not sys.stderr.isatty() else "\r"
        sys.stderr.write(f"  {label}: t = {t:5.2f} / {end:.2f} s ({elapsed:5.1f} s wall){end_char}")
        sys.stderr.flush()

    return report
