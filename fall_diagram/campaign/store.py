"""A campaign's folder: one folder per finished run, results.parquet, manifest.json.

    DIR/runs/<run_id>/run.json        the run record: ids, family, parameters, method,
                                      status, error (what a row of results.parquet holds
                                      besides the metrics)
    DIR/runs/<run_id>/metrics.json    the run's metrics (runs that finished: status ok)
    DIR/runs/<run_id>/scenario.yaml   the resolved scenario (fall-diagram run reproduces it)
    DIR/runs/<run_id>/log.npz         the logs, with --keep-logs
    DIR/results.parquet               one row per run
    DIR/manifest.json                 the campaign, engine, versions, wall time

A run folder is written under a temporary name and renamed when complete, so a killed
campaign leaves only whole folders (and temporary ones, removed on the next start), and
``finished_runs`` is the list of folders that have a run.json.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from fall_diagram.campaign.spec import RunSpec

RUNS = "runs"
RESULTS = "results.parquet"
MANIFEST = "manifest.json"
# Row columns before the parameters (p_<name>) and the metrics.
ID_COLUMNS = ("run_id", "fall_id", "family", "sample", "method", "status", "error",
              "wall_time_run_s")


def run_dir(out: Path, run_id: str) -> Path:
    return out / RUNS / run_id


def clean_partial(out: Path) -> int:
    """Removes the temporary folders of runs that were in flight when a campaign was
    killed; returns how many."""
    runs = out / RUNS
    if not runs.is_dir():
        return 0
    partial = [p for p in runs.iterdir() if p.name.startswith(".tmp-")]
    for p in partial:
        shutil.rmtree(p, ignore_errors=True)
    return len(partial)


def finished_runs(out: Path) -> dict[str, dict]:
    """run_id -> run record of every complete run folder."""
    runs = out / RUNS
    done = {}
    if runs.is_dir():
        for p in runs.iterdir():
            record = p / "run.json"
            if not p.name.startswith(".") and record.is_file():
                done[p.name] = json.loads(record.read_text())
    return done


def _json_default(value):
    if hasattr(value, "item"):
        return value.item()
    raise TypeError(f"{type(value).__name__} is not JSON serialisable")


def write_run(out: Path, spec: RunSpec, result: dict) -> dict:
    """Writes one run's folder atomically; returns its run record."""
    record = {"run_id": spec.run_id, "fall_id": spec.fall_id, "family": spec.family,
              "sample": spec.sample, "method": spec.method, "params": dict(spec.params),
              "status": result["status"], "error": result["error"],
              "wall_time_run_s": result.get("wall_time_s")}
    final = run_dir(out, spec.run_id)
    tmp = final.parent / f".tmp-{spec.run_id}-{os.getpid()}"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    (tmp / "scenario.yaml").write_text(spec.scenario_yaml)
    if result.get("metrics") is not None:
        (tmp / "metrics.json").write_text(
            json.dumps(result["metrics"], indent=2, default=_json_default) + "\n")
    if result.get("log_npz") is not None:
        (tmp / "log.npz").write_bytes(result["log_npz"])
    (tmp / "run.json").write_text(json.dumps(record, indent=2, default=_json_default) + "\n")
    if final.exists():  # a run done again (--retry-failed)
        shutil.rmtree(final)
    os.replace(tmp, final)
    return record


def _scalar(value) -> bool:
    return value is None or isinstance(value, (bool, int, float, str))


def flatten_metrics(metrics: dict) -> dict:
    """The scalar metrics, and the scalar entries of mappings (`name.key`) and of short
    lists (`name.0`); nested structures (the landing plan) stay in metrics.json only."""
    flat = {}
    for key, value in metrics.items():
        if _scalar(value):
            flat[key] = value
        elif isinstance(value, dict) and all(_scalar(v) for v in value.values()):
            flat.update({f"{key}.{k}": v for k, v in value.items()})
        elif isinstance(value, (list, tuple)) and len(value) <= 6 and all(
                _scalar(v) for v in value):
            flat.update({f"{key}.{i}": v for i, v in enumerate(value)})
    return flat


def row(out: Path, record: dict) -> dict:
    """One row of results.parquet from a run folder."""
    r = {k: record.get(k) for k in ID_COLUMNS}
    r.update({f"p_{k}": v for k, v in record["params"].items()})
    metrics_file = run_dir(out, record["run_id"]) / "metrics.json"
    if metrics_file.is_file():
        r.update(flatten_metrics(json.loads(metrics_file.read_text())))
    return r


def _column_type(values: list) -> pa.DataType:
    kinds = {type(v) for v in values if v is not None}
    if not kinds:
        return pa.null()
    if kinds <= {bool}:
        return pa.bool_()
    if kinds <= {int}:
        return pa.int64()
    if kinds <= {int, float}:
        return pa.float64()
    return pa.string()


def rows_table(rows: list[dict]) -> pa.Table:
    """A typed Arrow table (ID columns, then p_* parameters, then metrics, sorted)."""
    keys: dict[str, None] = dict.fromkeys(ID_COLUMNS)
    for r in rows:
        keys.update(dict.fromkeys(k for k in r if k.startswith("p_")))
    rest = sorted({k for r in rows for k in r} - set(keys))
    columns = {}
    for k in [*keys, *rest]:
        values = [r.get(k) for r in rows]
        kind = _column_type(values)
        if kind == pa.string():
            values = [None if v is None else str(v) for v in values]
        elif kind == pa.float64():
            values = [None if v is None else float(v) for v in values]
        columns[k] = pa.array(values, type=kind)
    return pa.table(columns)


def write_results(out: Path, run_ids: list[str] | None = None) -> pa.Table:
    """Writes results.parquet from the run folders (those of run_ids, in that order, or
    every finished run); returns the table."""
    done = finished_runs(out)
    ids = [i for i in run_ids if i in done] if run_ids is not None else sorted(done)
    table = rows_table([row(out, done[i]) for i in ids])
    tmp = out / f".{RESULTS}.tmp"
    pq.write_table(table, tmp)
    os.replace(tmp, out / RESULTS)
    return table


def write_manifest(out: Path, manifest: dict) -> None:
    tmp = out / f".{MANIFEST}.tmp"
    tmp.write_text(json.dumps(manifest, indent=2, default=_json_default) + "\n")
    os.replace(tmp, out / MANIFEST)


def read_manifest(out: Path) -> dict:
    path = out / MANIFEST
    return json.loads(path.read_text()) if path.is_file() else {}

