"""Campaigns end to end: the smoke campaign on the local pool and on Ray, resume, failures.

The smoke campaign (scenarios/campaigns/smoke.yaml, 8 runs) runs twice in full in this
module: once through the command line with 2 local workers, and once more, on a real local
Ray instance where Ray is installed and else through the API on the local pool; the rows
must be identical.
"""

import importlib.util
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import fall_diagram
from conftest import REPO
from fall_diagram.campaign.engines import LocalEngine
from fall_diagram.campaign.runner import CRASHED, DIVERGED, ERROR, OK, TIMEOUT
from fall_diagram.campaign.spec import CampaignError, load_campaign
from fall_diagram.campaign.sweep import run_campaign, source_hash
from fall_diagram.metrics import is_timing_key
from fall_diagram.scenario import load_scenario

SMOKE = REPO / "scenarios" / "campaigns" / "smoke.yaml"
SUITE = REPO / "scenarios" / "campaigns" / "fall_suite.yaml"


def cli(*args, check=True, **kw) -> subprocess.CompletedProcess:
    proc = subprocess.run([sys.executable, "-m", "fall_diagram.cli", *map(str, args)],
                          capture_output=True, text=True, cwd=REPO, **kw)
    if check and proc.returncode != 0:
        raise AssertionError(f"exit {proc.returncode}: {proc.stderr[-2000:]}")
    return proc


def science(df: pd.DataFrame) -> pd.DataFrame:
    """The rows without the columns that measure the machine (wall times, ms timings)."""
    keep = [c for c in df.columns if not is_timing_key(c) and c != "wall_time_run_s"]
    return df[keep].sort_values("run_id").reset_index(drop=True)


@pytest.fixture(scope="module")
def smoke_local(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("smoke_local")
    proc = cli("sweep", SMOKE, "--workers", 2, "--out", out)
    assert "8 runs done (0 not ok)" in proc.stdout
    assert "[8/8]" in proc.stderr and "ETA" in proc.stderr and "failed" in proc.stderr
    return out


def test_smoke_campaign_has_a_row_per_run(smoke_local):
    campaign = load_campaign(SMOKE)
    df = pd.read_parquet(smoke_local / "results.parquet")
    assert sorted(df["run_id"]) == sorted(r.run_id for r in campaign.runs)
    assert (df["status"] == OK).all(), df[["run_id", "status", "error"]]
    # one folder per run, with its metrics and its resolved scenario
    for run in campaign.runs:
        folder = smoke_local / "runs" / run.run_id
        assert (folder / "metrics.json").is_file() and (folder / "scenario.yaml").is_file()
        assert not (folder / "log.npz").exists()  # only with --keep-logs
    # the campaign parameters are columns, and every family ran its methods
    drops = df[df["family"] == "drops"]
    assert set(drops["method"]) == {"stiff", "oneshot", "zero", "adaptive"}
    assert (drops["p_drop_height"] == 0.6).all()
    # the drop was released at 0.6 m: impact at sqrt(2 h / g) within a couple of steps
    assert drops["impact_time_s"].to_numpy() == pytest.approx(math.sqrt(1.2 / 9.81), abs=3e-3)
    # a run ends when the fall is over (at rest) or at the 3 s maximum, never otherwise
    # (tests/test_outcomes.py checks runs that do come to rest)
    ended_early = df["sim_time_s"] < 3.0 - 1e-9
    assert df.loc[ended_early, "at_rest_at_end"].all()
    assert (df["sim_time_s"] <= 3.0 + 1e-9).all()
    # the push the robot stands: no impact, no fall, no QP tick -> nulls, not zeros
    nofall = df[df["family"] == "nofall"].iloc[0]
    assert not nofall["fall_detected"] and nofall["qp_ticks"] == 0
    assert pd.isna(nofall["impact_time_s"]) and pd.isna(nofall["qp_solve_ms_median"])
    assert nofall["toppled"] == False  # noqa: E712 - it stood: the metric applies
    # the report and its plots, and `report` rebuilds it from the Parquet file alone
    report = smoke_local / "report.md"
    assert "## Family `drops`" in report.read_text()
    report.unlink()
    cli("report", smoke_local)
    text = report.read_text()
    assert "## Family `pushes`" in text and "| adaptive |" in text
    # the code the campaign ran is named even where git cannot name it
    source = json.loads((smoke_local / "manifest.json").read_text())["versions"]["source"]
    assert source == source_hash() and f"(source hash {source})" in text.split("\n## ")[0]
    # and the command that made it, with the options the manifest records (no logs kept)
    made_by = text.split("Made by `")[1].split("`")[0]
    assert made_by.startswith("fall-diagram sweep ") and "--campaign smoke" in made_by
    assert "--keep-logs" not in made_by and f"--out {smoke_local}" in made_by
    # the adaptive runs' gain metrics, one row per family with gains: the drop's row
    gains = text.split("## Adaptive gains")[1].split("## The pre-impact stage")[0]
    # the falls with a pre-impact stage, per family and method: the push's and the wall's
    pre = text.split("## The pre-impact stage")[1].split("## Family")[0]
    assert "| pushes | stiff |" in pre and "| walls | adaptive |" in pre
    assert "| drops |" not in pre
    drop_row = next(line for line in gains.splitlines() if line.startswith("| drops |"))
    assert drop_row.startswith("| drops | adaptive | ")
    assert "| stiff |" not in gains  # a fixed-gain method has no gain metrics
    assert (smoke_local / "damage_boxplots.png").stat().st_size > 10_000
    assert "Note:" not in text
    # a session's note (runs reused from another folder, say) is printed under the header
    manifest = smoke_local / "manifest.json"
    original = manifest.read_text()
    data = json.loads(original)
    data["sessions"].append({"note": "runs copied from elsewhere"})
    manifest.write_text(json.dumps(data))
    try:
        cli("report", smoke_local)
        assert "Note: runs copied from elsewhere" in report.read_text().split("## All runs")[0]
    finally:
        manifest.write_text(original)


def test_kept_logs_and_the_report_names_the_sweep_options(tmp_path):
    """--keep-logs writes each run's log (its states, enough to trace the fall), and the
    report's "Made by" line gives back the options that made the folder."""
    out = tmp_path / "kept"
    cli("sweep", SMOKE, "--workers", 1, "--limit", 1, "--methods", "adaptive", "--set",
        "controller.adaptive.qp.gain_weight=2.0e-6", "--keep-logs", "--out", out)
    (run,) = list((out / "runs").iterdir())
    assert run.name.endswith("-adaptive")
    with np.load(run / "log.npz") as z:
        assert z["state"].shape[0] == len(z["t"]) > 100 and np.isfinite(z["state"]).all()
    made_by = (out / "report.md").read_text().split("Made by `")[1].split("`")[0]
    assert ("--methods adaptive --set controller.adaptive.qp.gain_weight=2.0e-06 "
            "--keep-logs") in made_by
    # and the runs were made with the value the --set gave
    scenario = load_scenario(run / "scenario.yaml")
    assert scenario.controller.adaptive.qp.gain_weight == 2.0e-6


def test_the_source_hash_names_the_code_in_a_copied_tree(tmp_path):
    """A copy of the package without git has the same hash; one changed line changes it."""
    package = Path(fall_diagram.__file__).resolve().parent
    copy = tmp_path / "fall_diagram"
    shutil.copytree(package, copy, ignore=shutil.ignore_patterns("__pycache__"))
    assert source_hash(copy) == source_hash()
    metrics = copy / "metrics.py"
    metrics.write_text(metrics.read_text() + "\n# a local change\n")
    assert source_hash(copy) != source_hash()


def test_a_campaign_run_is_the_same_as_fall_diagram_run(smoke_local, tmp_path):
    run_id = next(p.name for p in (smoke_local / "runs").iterdir()
                  if p.name.startswith("pushes") and p.name.endswith("adaptive"))
    folder = smoke_local / "runs" / run_id
    cli("run", folder / "scenario.yaml", "--method", "adaptive", "--no-recording",
        "--out", tmp_path)
    direct = json.loads((tmp_path / "metrics.json").read_text())
    campaign = json.loads((folder / "metrics.json").read_text())
    assert direct.keys() == campaign.keys()
    differ = [k for k in direct if not is_timing_key(k) and direct[k] != campaign[k]]
    assert differ == []
    assert direct["first_impact_body"] is not None  # the run reached its impacts


def test_a_second_run_of_the_campaign_gives_identical_rows(smoke_local, tmp_path):
    """The smoke campaign again, in other processes: on Ray where it is installed (so
    the Ray engine gives the local pool's rows), else on the local pool (one of the two
    suffices for the determinism check, and each costs a whole campaign)."""
    if importlib.util.find_spec("ray") is None:
        run_campaign(load_campaign(SMOKE), tmp_path, LocalEngine(2), stream=None)
        engine = "local"
    else:
        proc = cli("sweep", SMOKE, "--backend", "ray", "--workers", 2, "--out", tmp_path)
        assert "on ray with 2 workers" in proc.stderr
        engine = "ray"
    rows = pd.read_parquet(tmp_path / "results.parquet")
    # a run that did not finish (a timeout on a loaded machine) is named, not a frame diff
    assert (rows["status"] == "ok").all(), rows.loc[rows["status"] != "ok", ["run_id", "status"]]
    first = science(pd.read_parquet(smoke_local / "results.parquet"))
    second = science(rows)
    pd.testing.assert_frame_equal(first, second)
    assert json.loads((tmp_path / "manifest.json").read_text())["engine"] == engine


def test_resume_runs_only_the_missing_runs(tmp_path):
    """Kill a campaign once it has written 2 runs; --resume does only the rest."""
    args = [sys.executable, "-m", "fall_diagram.cli", "sweep", str(SMOKE), "--workers", "1",
            "--limit", "4", "--out", str(tmp_path)]
    proc = subprocess.Popen(args, cwd=REPO, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    runs = tmp_path / "runs"
    deadline = time.time() + 240
    while time.time() < deadline:
        done = [p for p in runs.glob("*/run.json")] if runs.is_dir() else []
        if len(done) >= 2:
            break
        time.sleep(0.2)
    os.killpg(proc.pid, signal.SIGKILL)  # the sweep and its worker, mid-run
    proc.wait()
    finished = {p.parent.name for p in runs.glob("*/run.json")}
    assert 2 <= len(finished) < 4
    proc = cli("sweep", SMOKE, "--workers", 1, "--limit", 4, "--out", tmp_path, check=False)
    assert proc.returncode == 2 and "--resume" in proc.stderr  # not silently mixed
    proc = cli("sweep", SMOKE, "--workers", 1, "--limit", 4, "--out", tmp_path, "--resume")
    assert f"{4 - len(finished)} runs done" in proc.stdout
    assert f"{len(finished)} already finished" in proc.stdout
    assert not any(p.name.startswith(".tmp") for p in runs.iterdir())
    df = pd.read_parquet(tmp_path / "results.parquet")
    assert len(df) == 4 and (df["status"] == OK).all()


FAILURES = """
failures:
  methods: [adaptive]
  duration: {duration}
  run_time_limit: 4.0
  families:
  - name: fine            # stands, at rest after 0.2 s: finishes well inside the limit
    scenario: {{file: {push}}}
    set: {{push_force: 0.0, push_start: 0.0, stop_at_rest.settle_time: 0.2}}
  - name: raises          # a knee outside its limits: the diagram builder raises
    scenario: {{file: {push}}}
    set: {{initial.joint_positions.R_KNEE_P: 5.0}}
  - name: diverges        # a push of 1e300 N: the state becomes non-finite
    scenario: {{file: {push}}}
    set: {{push_force: 1.0e+300, push_start: 0.05}}
  - name: slow            # a whole fall and 30 s lying on the floor: longer than the 4 s
    scenario: {{file: {push}}}   # limit (a fall with the pre-impact stage runs near real time)
    set: {{push_force: 250.0, stop_at_rest.enabled: false}}
"""


def test_failed_runs_are_recorded_and_the_campaign_goes_on(tmp_path):
    path = tmp_path / "failures.yaml"
    path.write_text(FAILURES.format(duration=30.0, push=REPO / "scenarios" / "push_forward.yaml"))
    out = tmp_path / "out"
    proc = cli("sweep", path, "--workers", 2, "--out", out)
    assert "4 runs done (3 not ok)" in proc.stdout
    df = pd.read_parquet(out / "results.parquet").set_index("family")
    assert df.loc["fine", "status"] == OK
    assert df.loc["raises", "status"] == ERROR and "R_KNEE_P" in df.loc["raises", "error"]
    assert df.loc["diverges", "status"] == DIVERGED and "diverged" in df.loc["diverges", "error"]
    assert df.loc["slow", "status"] == TIMEOUT and "wall-time limit" in df.loc["slow", "error"]
    # the family's set of stop_at_rest.enabled is what its run got, not the campaign's on
    slow = load_scenario(out / "runs" / df.loc["slow", "run_id"] / "scenario.yaml")
    assert not slow.stop_at_rest.enabled and slow.duration == 30.0
    # a failed run has its folder (its scenario, no metrics) and is listed in the report
    failed = out / "runs" / df.loc["raises", "run_id"]
    assert (failed / "scenario.yaml").is_file() and not (failed / "metrics.json").exists()
    assert df.loc["raises", "run_id"] in (out / "report.md").read_text()


def sleep_forever(task: dict) -> dict:  # a run stuck where it cannot check its clock
    time.sleep(3600)


def die(task: dict) -> dict:  # a worker that crashes (a segfault, the OOM killer)
    os._exit(3)


def echo(task: dict) -> dict:
    return {"run_id": task["run_id"], "status": OK, "error": None, "metrics": {"x": 1},
            "log_npz": None, "wall_time_s": 0.0}


def dispatch(task: dict) -> dict:
    return {"sleep": sleep_forever, "die": die}.get(task["run_id"], echo)(task)


def test_local_engine_kills_a_stuck_run_and_survives_a_crash():
    tasks = [{"run_id": name, "run_time_limit": 0.5} for name in ("sleep", "die", "a", "b")]
    results = {}
    LocalEngine(2, grace=0.5).run(tasks, lambda r: results.update({r["run_id"]: r}), dispatch)
    assert results["sleep"]["status"] == TIMEOUT and "killed" in results["sleep"]["error"]
    assert results["die"]["status"] == CRASHED and "exit code 3" in results["die"]["error"]
    assert results["a"]["status"] == results["b"]["status"] == OK  # replacement workers


@pytest.mark.parametrize("text,expected", [
    ("c:\n  familes: []\n", "unknown field 'familes'"),
    ("c:\n  methods: [stiff, bogus]\n  families: [{name: f, scenario: {file: x.yaml}}]\n",
     "field 'methods': 'bogus' is not one of"),
    ("c:\n  methods: []\n", "field 'methods': empty"),
    ("c:\n  families:\n  - {name: f, scenario: {file: ../drop_1m.yaml}, grid: {drop_height: []}}\n",
     "field 'families[0].grid.drop_height': empty axis"),
    ("c:\n  families:\n  - {name: f, scenario: {file: ../drop_1m.yaml}, grid: {drop_hieght: [1.0]}}\n",
     "field 'families[0].grid.drop_hieght': unknown parameter 'drop_hieght'"),
    ("c:\n  families:\n  - {name: f, scenario: {file: ../drop_1m.yaml},\n"
     "     random: {drop_height: {uniform: [2.0, 1.0]}}}\n", "low <= high"),
    ("c:\n  families:\n  - {name: f, scenario: {file: ../drop_1m.yaml},\n"
     "     random: {drop_height: {gauss: [1.0, 0.1]}}}\n", "unknown field 'families[0].random.drop_height.gauss'"),
    ("c:\n  families:\n  - {name: f, scenario: {file: ../nowhere.yaml}}\n", "no such scenario file"),
    ("c:\n  families:\n  - {name: f, scenario: {file: ../drop_1m.yaml}, grid: {time_step: [0.0]}}\n",
     "fall 0 (time_step=0.0)"),
    ("c:\n  families:\n  - {name: f, scenario: {file: ../drop_1m.yaml}, set: {obstacle_distance: 1.0}}\n",
     "needs the family's 'obstacle'"),
    ("c:\n  duration: soon\n", "field 'duration': expected a number"),
    # a negative magnitude would turn the fall round without a word
    ("c:\n  families:\n  - {name: f, scenario: {file: ../push_forward.yaml},\n"
     "     grid: {push_azimuth_deg: [90.0], push_force: [-250.0]}}\n",
     "push_force is a magnitude, must be >= 0"),
    ("c:\n  families:\n  - {name: f, scenario: {file: ../drop_1m.yaml}, set: {base_speed: -0.2}}\n",
     "base_speed is a magnitude"),
])
def test_bad_campaign_files_give_one_line(tmp_path, text, expected):
    path = tmp_path / "bad.yaml"
    path.write_text(text.replace("../", f"{REPO / 'scenarios'}/"))
    with pytest.raises(CampaignError) as info:
        load_campaign(path)
    assert expected in str(info.value) and "\n" not in str(info.value)
    assert str(path) in str(info.value)
    proc = cli("sweep", path, "--out", tmp_path / "out", check=False)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert proc.stderr.strip().count("\n") == 0 and expected in proc.stderr


def test_a_file_of_several_campaigns_defaults_to_the_one_named_after_it(tmp_path):
    body = ("  families:\n  - {name: f, scenario: {file: %s}, grid: {drop_height: [%s]}}\n")
    drop = REPO / "scenarios" / "drop_1m.yaml"
    text = "other:\n" + body % (drop, "0.5") + "many:\n" + body % (drop, "0.7, 0.9")
    named = tmp_path / "many.yaml"
    named.write_text(text)
    chosen = load_campaign(named)
    assert (chosen.name, chosen.falls) == ("many", 2)
    assert load_campaign(named, "other").falls == 1
    unnamed = tmp_path / "few.yaml"
    unnamed.write_text(text)
    with pytest.raises(CampaignError, match="none named 'few'; choose one with --campaign"):
        load_campaign(unnamed)


def test_the_fall_suite_is_stable_and_large():
    a, b = load_campaign(SUITE), load_campaign(SUITE)
    assert [r.run_id for r in a.runs] == [r.run_id for r in b.runs]  # same campaign, same runs
    assert a.falls >= 200 and len(a.runs) == 4 * a.falls
    families = {r.family for r in a.runs}
    assert families == {"drops", "pushes", "walls", "tables"}
    pushes = {dict(r.params)["push_azimuth_deg"] for r in a.runs if r.family == "pushes"}
    assert len(pushes) == 16
    heights = [dict(r.params)["drop_height"] for r in a.runs if r.family == "drops"]
    assert min(heights) >= 0.3 and max(heights) <= 1.5 and max(heights) - min(heights) > 1.0


def test_unwritable_output_folder_is_a_clear_error(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    proc = cli("sweep", SMOKE, "--out", blocker / "sub", check=False)
    assert proc.returncode == 2 and "not writable" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_sweep_set_and_methods_change_every_family():
    """`sweep --set KEY=VALUE --methods adaptive`: the whole suite as an ablation of one
    option: every family's falls carry the value (null included), only the methods asked
    for run, the change is recorded for the manifest, and a mistyped field is an error
    naming it."""
    from fall_diagram.campaign.spec import parse_set_values
    from fall_diagram.scenario import load_scenario

    suite = REPO / "scenarios" / "campaigns" / "fall_suite.yaml"
    plain = load_campaign(suite)
    changed = load_campaign(suite, set_values=parse_set_values(
        ["controller.adaptive.torque_guard=null", "controller.adaptive.limit_damper_weight=0"]),
        methods=["adaptive"])
    assert {r.method for r in changed.runs} == {"adaptive"}
    assert len(changed.runs) == plain.falls == changed.falls
    assert {r.family for r in changed.runs} == {r.family for r in plain.runs}
    for r in changed.runs:
        a = load_scenario(data=r.scenario_yaml).controller.adaptive
        assert a.torque_guard is None and a.limit_damper_weight == 0.0
    assert changed.overrides["set"]["controller.adaptive.torque_guard"] is None
    with pytest.raises(CampaignError, match="limit_dampr_weight"):
        load_campaign(suite, set_values={"controller.adaptive.limit_dampr_weight": 0.0})


def test_sweep_families_runs_only_those_families_with_the_same_falls():
    """`sweep --families walls,pushes`: only those families' runs, each the same run (id,
    scenario) as in the whole campaign, recorded for the manifest; an unknown family is
    an error naming it and the file's families."""
    whole = load_campaign(SUITE)
    part = load_campaign(SUITE, families=["walls", "pushes"])
    assert {r.family for r in part.runs} == {"walls", "pushes"}
    expected = {r.run_id: r.scenario_yaml for r in whole.runs
                if r.family in ("walls", "pushes")}
    assert {r.run_id: r.scenario_yaml for r in part.runs} == expected
    assert part.overrides["families"] == ["pushes", "walls"]
    with pytest.raises(CampaignError, match="no family named 'wall'.*has drops, pushes"):
        load_campaign(SUITE, families=["wall"])


def test_heading_turns_the_robot_its_pushes_and_its_boxes_together():
    """`heading_deg` turns the whole resolved fall about the vertical: every fall of the
    suite, at 90 degrees, has its robot's yaw 90 degrees further, its position, velocity
    and push forces turned, and its boxes where they were relative to the robot (centre
    in the robot's heading frame, box yaw relative to the robot's); roll and pitch, the
    push points and everything else unchanged."""
    suite = SUITE
    plain = {(r.family, r.sample): load_scenario(data=r.scenario_yaml)
             for r in load_campaign(suite, methods=["adaptive"]).runs}
    turned = load_campaign(suite, set_values={"heading_deg": 90.0}, methods=["adaptive"])
    assert len(turned.runs) == len(plain)

    def rot(v, psi):
        c, s = math.cos(psi), math.sin(psi)
        return np.array([c * v[0] - s * v[1], s * v[0] + c * v[1], *v[2:]])

    boxes = 0
    for r in turned.runs:
        a, b = plain[(r.family, r.sample)], load_scenario(data=r.scenario_yaml)
        np.testing.assert_allclose(b.initial.base_rpy[:2], a.initial.base_rpy[:2])
        assert b.initial.base_rpy[2] == pytest.approx(a.initial.base_rpy[2] + math.pi / 2)
        np.testing.assert_allclose(b.initial.base_xy, rot(a.initial.base_xy, math.pi / 2),
                                   atol=1e-12)
        np.testing.assert_allclose(b.initial.base_velocity,
                                   rot(a.initial.base_velocity, math.pi / 2), atol=1e-12)
        assert len(a.pushes) == len(b.pushes)
        for pa, pb in zip(a.pushes, b.pushes):
            np.testing.assert_allclose(pb.force, rot(pa.force, math.pi / 2), atol=1e-9)
            assert pb.point == pa.point and pb.body == pa.body
        assert len(a.environment.boxes) == len(b.environment.boxes)
        for ba, bb in zip(a.environment.boxes, b.environment.boxes):
            boxes += 1
            # where the box is seen from the robot, in the robot's heading frame
            rel_a = rot(np.subtract(ba.center[:2], a.initial.base_xy),
                        -a.initial.base_rpy[2])
            rel_b = rot(np.subtract(bb.center[:2], b.initial.base_xy),
                        -b.initial.base_rpy[2])
            np.testing.assert_allclose(rel_b, rel_a, atol=1e-9)
            assert bb.center[2] == pytest.approx(ba.center[2])
            assert (bb.rpy[2] - b.initial.base_rpy[2]) == pytest.approx(
                ba.rpy[2] - a.initial.base_rpy[2])
            assert bb.size == ba.size
        assert b.initial.joint_positions == a.initial.joint_positions
        assert b.controller == a.controller and b.initial.drop_height == a.initial.drop_height
    assert boxes == 60  # the walls' and the tables'
    with pytest.raises(CampaignError, match="heading_deg"):
        load_campaign(suite, set_values={"heading_deg": "north"})


def test_preimpact_table_counts_first_contacts_and_relaxed_ticks():
    """The report's pre-impact table from rows with known values: runs without a
    pre-impact stage are left out, the BIP distance is the median over every hand that
    touched (0.10, 0.30, 0.60 here: 0.30; the nearer hand's would give 0.35; the hand that
    did not touch is left out), the torso error
    counts only the falls whose target is within reach, relaxed ticks are summed."""
    from fall_diagram.campaign.report import preimpact_table

    rows = [
        dict(first_contact_body="r_hand", head_contact=False, bip_r=0.10, bip_l=0.30,
             beyond=0.0, err=0.2, relaxed=1, ticks=100, relaxed_l=0, ticks_l=20),
        dict(first_contact_body="torso", head_contact=True, bip_r=None, bip_l=0.60,
             beyond=0.3, err=1.0, relaxed=9, ticks=100, relaxed_l=1, ticks_l=30),
        dict(first_contact_body="l_hand", head_contact=False, bip_r=0.20, bip_l=0.05,
             beyond=0.0, err=0.4, relaxed=0, ticks=0, relaxed_l=0, ticks_l=0),  # no stage
    ]
    df = pd.DataFrame([{
        "status": OK, "family": "walls", "method": "adaptive",
        "first_contact_body": r["first_contact_body"], "head_contact": r["head_contact"],
        "first_hand_contact_to_bip_m.r_hand": r["bip_r"],
        "first_hand_contact_to_bip_m.l_hand": r["bip_l"],
        "torso_target_beyond_reach_rad": r["beyond"],
        "torso_orientation_error_at_impact_rad": r["err"], "preimpact_qp_failures": 0,
        "preimpact_qp_limits_relaxed": r["relaxed"], "preimpact_qp_ticks": r["ticks"],
        "preimpact_qp_limits_relaxed_to_landing": r["relaxed_l"],
        "preimpact_qp_ticks_to_landing": r["ticks_l"]} for r in rows])
    line = preimpact_table(df).strip().splitlines()[-1]
    cells = [c.strip() for c in line.strip("|").split("|")]
    assert cells == ["walls", "adaptive", "2", "1/2 (50 %)", "1/2 (50 %)", "1/2 (50 %)",
                     "0.30", "0.20 (1)", "0/2 (0 %)", "10/200 (5.0 %)", "1/50 (2.0 %)"]
    assert preimpact_table(df.iloc[2:]) == ""
    # the distance to the paper's BIP: no column while it is the BIP's ...
    same = df.assign(**{f"first_hand_contact_to_paper_bip_m.{h}":
                        df[f"first_hand_contact_to_bip_m.{h}"] for h in ("r_hand", "l_hand")})
    assert preimpact_table(same) == preimpact_table(df)
    # ... and its median over the hands after the BIP's where the rule moved a BIP
    moved = same.assign(**{"first_hand_contact_to_paper_bip_m.r_hand": [0.5, None, 0.5]})
    text = preimpact_table(moved).strip().splitlines()
    assert "hand to the paper's BIP" in text[0].split("|")[8]
    cells = [c.strip() for c in text[-1].strip("|").split("|")]
    assert cells[6:8] == ["0.30", "0.50"]  # (0.5, 0.3, 0.6) against (0.1, 0.3, 0.6)
