"""Run a scenario: build the diagram, simulate, record, log, compute metrics, write outputs."""

from __future__ import annotations

import dataclasses as dc
import json
import sys
import time
from pathlib import Path
from typing import Callable

import numpy as np
from pydrake.geometry import Meshcat, MeshcatParams
from pydrake.systems.analysis import Simulator

from fall_diagram.diagram import FallDiagram, MakeFallDiagram
from fall_diagram.metrics import compute_metrics
from fall_diagram.scenario import Scenario


class SimulationError(RuntimeError):
    """The simulation could not continue (NaN state, solver failure): names the time."""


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
) -> RunResult:
    """Simulates one scenario with one method; writes metrics.json, log.npz and
    recording.html into out_dir when given."""
    record = scenario.recording.enabled if record is None else record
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
            raise SimulationError(
                f"scenario '{scenario.name}', method '{fall.method}': simulation failed near "
                f"t = {context.get_time():.4f} s: {' '.join(str(e).split())[:400]}"
            ) from None
        x = fall.plant.GetPositionsAndVelocities(plant_context)
        if not np.all(np.isfinite(x)):
            raise SimulationError(
                f"scenario '{scenario.name}', method '{fall.method}': the plant state is not "
                f"finite at t = {context.get_time():.4f} s"
            )
        if progress is not None:
            progress(t, end)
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
