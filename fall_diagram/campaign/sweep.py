"""`fall-diagram sweep`: run a campaign's missing runs on an engine, write as they arrive."""

from __future__ import annotations

import datetime
import hashlib
import platform
import subprocess
import sys
import time
from pathlib import Path
from typing import Callable, TextIO

from fall_diagram.campaign import store
from fall_diagram.campaign.runner import OK, make_task, run_task
from fall_diagram.campaign.spec import Campaign

# results.parquet is rewritten from the run folders this often during a campaign (s).
RESULTS_EVERY_S = 120.0


class Progress:
    """One line per finished run: done / total, failures so far, rate and ETA."""

    def __init__(self, total: int, already: int, stream: TextIO | None = sys.stderr):
        self.total, self.done, self.failed = total, already, 0
        self.new = 0
        self.start = time.perf_counter()
        self.stream = stream

    def __call__(self, record: dict) -> None:
        self.done += 1
        self.new += 1
        if record["status"] != OK:
            self.failed += 1
        if self.stream is None:
            return
        elapsed = time.perf_counter() - self.start
        rate = self.new / elapsed if elapsed > 0 else 0.0
        left = (self.total - self.done) / rate if rate > 0 else float("inf")
        eta = str(datetime.timedelta(seconds=int(left))) if left != float("inf") else "?"
        status = record["status"] + (f" ({record['error'][:80]})" if record["error"] else "")
        self.stream.write(f"[{self.done:>{len(str(self.total))}}/{self.total}] "
                          f"{self.failed} failed, {60 * rate:.1f} runs/min, ETA {eta}  "
                          f"{record['run_id']}: {status}\n")
        self.stream.flush()


def code_version() -> str | None:
    """The git commit of the package's checkout ("+dirty" with local changes), if any."""
    here = Path(__file__).resolve().parent
    try:
        commit = subprocess.run(["git", "-C", str(here), "rev-parse", "--short", "HEAD"],
                                capture_output=True, text=True, timeout=10)
        if commit.returncode != 0:
            return None
        dirty = subprocess.run(["git", "-C", str(here), "status", "--porcelain", "--",
                                str(here.parent)], capture_output=True, text=True, timeout=10)
        return commit.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        return None


def source_hash(root: Path | None = None) -> str:
    """The first 12 hex digits of a SHA-256 over the package's Python files (path and
    content, in path order): names the code a campaign ran where git cannot (a copied
    tree, a wheel), and tells two dirty checkouts apart."""
    root = Path(__file__).resolve().parents[1] if root is None else Path(root)
    h = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        h.update(path.relative_to(root).as_posix().encode() + b"\0")
        h.update(path.read_bytes() + b"\0")
    return h.hexdigest()[:12]


def versions() -> dict:
    from importlib.metadata import PackageNotFoundError, version

    out = {"python": platform.python_version(), "code": code_version(),
           "source": source_hash()}
    for package in ("drake", "numpy", "fall_diagram", "ray"):
        try:
            out[package] = version(package)
        except PackageNotFoundError:
            out[package] = None
    return out


def run_campaign(campaign: Campaign, out: Path, engine, *, resume: bool = False,
                 retry_failed: bool = False, limit: int | None = None,
                 keep_logs: bool = False, stream: TextIO | None = sys.stderr,
                 fn: Callable[[dict], dict] = run_task) -> dict:
    """Runs the campaign's runs that have no folder in `out` yet (all of them without
    `resume`, which then requires an empty or new folder), writes each run's folder as it
    arrives, then results.parquet (the first `limit` runs, or all) and manifest.json.
    Returns the manifest."""
    out.mkdir(parents=True, exist_ok=True)
    store.clean_partial(out)
    runs = campaign.runs[:limit] if limit is not None else campaign.runs
    done = store.finished_runs(out)
    if done and not resume:
        raise FileExistsError(f"{out} already holds {len(done)} runs: pass --resume to "
                              "run only the missing ones, or choose another --out")
    if retry_failed:
        done = {k: v for k, v in done.items() if v["status"] == OK}
    todo = [r for r in runs if r.run_id not in done]
    by_id = {r.run_id: r for r in todo}
    manifest = store.read_manifest(out)
    manifest.update({
        "campaign": campaign.name, "campaign_file": str(campaign.file),
        "runs": len(runs), "falls": len({r.fall_id for r in runs}),
        "methods": campaign.config.methods,
        "families": [f.name for f in campaign.config.families],
        "overrides": campaign.overrides,
        "engine": engine.name, "workers": getattr(engine, "workers", None),
        "versions": versions(), "host": platform.node(),
    })
    manifest.setdefault("sessions", []).append({
        "started": datetime.datetime.now().isoformat(timespec="seconds"),
        "runs_to_do": len(todo), "skipped_finished": len(runs) - len(todo),
        "keep_logs": bool(keep_logs)})
    store.write_manifest(out, manifest)
    progress = Progress(len(runs), len(runs) - len(todo), stream)
    if stream is not None:
        stream.write(f"campaign {campaign.name}: {len(runs)} runs ({len(todo)} to do) on "
                     f"{engine.name} with {getattr(engine, 'workers', None) or 'all'} "
                     f"workers -> {out}\n")
    start = time.perf_counter()
    last_table = [start]
    run_ids = [r.run_id for r in runs]

    def on_result(result: dict) -> None:
        record = store.write_run(out, by_id[result["run_id"]], result)
        progress(record)
        if time.perf_counter() - last_table[0] > RESULTS_EVERY_S:  # a partial table
            store.write_results(out, run_ids)
            last_table[0] = time.perf_counter()

    tasks = [make_task(r, campaign.config.run_time_limit, keep_logs) for r in todo]
    if tasks:
        engine.run(tasks, on_result, fn)
    wall = time.perf_counter() - start
    store.write_results(out, run_ids)
    session = manifest["sessions"][-1]
    session.update({"wall_time_s": wall, "runs_done": progress.new,
                    "failed": progress.failed})
    manifest["wall_time_s"] = sum(s.get("wall_time_s", 0.0) for s in manifest["sessions"])
    store.write_manifest(out, manifest)
    return manifest
