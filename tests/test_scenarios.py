"""Every scenario file loads and runs briefly; bad input gives a clear one-line error."""

import subprocess
import sys
from pathlib import Path

import pytest

from conftest import REPO, SCENARIOS
from fall_diagram.scenario import ScenarioError, load_scenario, scenario_names

SCENARIO_FILES = sorted(SCENARIOS.glob("*.yaml"))


def all_scenarios():
    for f in SCENARIO_FILES:
        for name in scenario_names(f):
            yield pytest.param(f, name, id=f"{f.stem}:{name}")


def test_there_are_scenarios():
    assert any(f.name == "drop_1m.yaml" for f in SCENARIO_FILES)


@pytest.mark.parametrize("path,name", list(all_scenarios()))
def test_scenario_runs_through_its_event(path, name):
    """Every shipped scenario, with the adaptive method, to its end (or to rest): the push
    or the drop happens, the robot touches down after it, and the run completes."""
    import dataclasses

    from fall_diagram.simulate import run

    scenario = load_scenario(path, name)
    scenario = dataclasses.replace(
        scenario, stop_at_rest=dataclasses.replace(scenario.stop_at_rest, enabled=True))
    m = run(scenario, "adaptive", record=False).metrics
    assert m["impact_time_s"] is not None  # the event happened: something touched down
    if scenario.pushes:
        push = min(p.start for p in scenario.pushes)
        assert m["detection_time_s"] is not None and m["detection_time_s"] > push
        assert m["impact_time_s"] > m["detection_time_s"]
    assert m["sim_time_s"] == pytest.approx(scenario.duration) or m["at_rest_at_end"]
    assert m["sim_time_s"] > m["impact_time_s"] + 0.5  # and well after it


def test_drop_1m_is_the_paper_experiment():
    s = load_scenario(SCENARIOS / "drop_1m.yaml", "drop_1m")
    assert s.initial.drop_height == 1.0 and s.duration == 5.0
    assert s.controller.control_period == 0.005
    assert s.initial.joint_positions["R_KNEE_P"] > 0  # knees slightly bent


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    "text,expected",
    [
        ("s:\n  durration: 1.0\n", "unknown field 'durration'"),
        ("s:\n  controller: {methd: stiff}\n", "unknown field 'controller.methd'"),
        ("s:\n  duration: fast\n", "field 'duration': expected a number"),
        ("s:\n  controller: {method: bogus}\n", "controller.method"),
        ("s:\n  model: {file: no_such_robot.urdf}\n", "no such model file"),
        ("s:\n  plant: {time_step: 0.001}\n  controller: {control_period: 0.0025}\n",
         "whole multiple"),
        ("s:\n  duration: -1\n", "duration"),
        ("s:\n  initial: {base_velocity: [.nan, 0.0, 0.0]}\n",
         "field 'initial.base_velocity[0]': expected a finite number"),
        ("s:\n  environment: {boxes: [{name: t, sise: [1.0, 1.0, 1.0]}]}\n",
         "unknown field 'environment.boxes[0].sise'"),
        ("s:\n  pushes: [{body: torso, force: [1.0, 2.0]}]\n", "pushes[0].force"),
        # the range checks name the scenario too
        ("s:\n  initial: {drop_height: -1.0}\n", "scenario 's': field 'initial.drop_height'"),
        ("s:\n  controller: {adaptive: {qp: {contact_tangents: bodies}}}\n",
         "field 'controller.adaptive.qp.contact_tangents': must be 'world' or 'body'"),
        ("s:\n  controller: {reshaping: {qp: {contact_tangents: x}}}\n",
         "field 'controller.reshaping.qp.contact_tangents'"),
        ("s:\n  environment: {floor_stiffness: 1e6}\n", "write e.g. 1.0e+6"),
        # the loader's fields: refused, not silently replaced
        ("s:\n  base_dir: /elsewhere\n", "field 'base_dir' is set by the loader"),
        ("s:\n  name: other\n", "field 'name' is set by the loader"),
        ("s:\n  controler: {}\n", "(known: actuators, controller, duration, environment,"),
        # Drake's own plant settings, checked at load time (not when the diagram is built)
        ("s:\n  plant: {contact_model: pointt}\n",
         "field 'plant.contact_model': Unknown contact_model: 'pointt'"),
        ("s:\n  plant: {discrete_contact_approximation: sapp}\n",
         "field 'plant.discrete_contact_approximation'"),
        ("s:\n  plant: {penetration_allowance: -0.001}\n", "field 'plant.penetration_allowance'"),
        ("s:\n  plant: {contact_surface_representation: mesh}\n",
         "field 'plant.contact_surface_representation'"),
    ],
)
def test_bad_input_names_file_and_field(tmp_path, text, expected):
    path = write(tmp_path, text)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    message = str(info.value)
    assert str(path) in message and expected in message, message
    assert "\n" not in message


def test_unknown_joint_name_is_reported(tmp_path):
    from fall_diagram.diagram import MakeFallDiagram

    path = write(tmp_path, "s:\n  initial: {joint_positions: {R_KNEE: 0.3}}\n")
    with pytest.raises(ScenarioError, match="R_KNEE"):
        MakeFallDiagram(load_scenario(path))


def test_a_push_on_a_missing_body_names_the_push(tmp_path):
    from fall_diagram.diagram import MakeFallDiagram

    path = write(tmp_path, "s:\n  pushes:\n  - {body: torso, force: [1.0, 0.0, 0.0]}\n"
                           "  - {body: torsoo, force: [1.0, 0.0, 0.0]}\n")
    with pytest.raises(ScenarioError, match=r"field 'pushes\[1\]\.body': the model has no "
                                            "link 'torsoo'"):
        MakeFallDiagram(load_scenario(path))


def test_joint_outside_limits_is_reported(tmp_path):
    from fall_diagram.diagram import MakeFallDiagram

    path = write(tmp_path, "s:\n  initial: {joint_positions: {R_KNEE_P: -0.5}}\n")
    with pytest.raises(ScenarioError, match="outside the joint limits"):
        MakeFallDiagram(load_scenario(path))


@pytest.mark.parametrize("controller, expected", [
    ("{impact_triggered_tick: false, adaptive: {torque_guard: 1.0}}",
     "needs controller.impact_triggered_tick"),
    ("{adaptive: {torque_guard: -1.0}}", "torque_guard must be > 0"),
    ("{adaptive: {limit_safety_distance: 0.5}}", "limit_safety_distance < limit_interaction"),
    ("{adaptive: {limit_damper_joints: some}}", "limit_damper_joints must be 'all' or"),
    ("{adaptive: {contact_normals: wall}}", "contact_normals must be 'up' or 'surface'"),
    ("{adaptive: {pd_model_joints: chest}}", "pd_model_joints must be 'none', 'unchained'"),
    ("{adaptive: {qp: {pd_model_band: -0.1}}}", "qp.pd_model_band must be >= 0"),
    ("{adaptive: {qp: {gain_rate_window: 0.3}}}", "qp.gain_rate_window .s, > 0. and gain_"),
    ("{adaptive: {qp: {gain_rate_window: 0.0, gain_rate_window_weight: 1.0}}}",
     "qp.gain_rate_window .s, > 0. and gain_"),
    ("{adaptive: {qp: {gain_rate_window_feet_first: true}}}",
     "qp.gain_rate_window_feet_first needs gain_rate_window"),
    ("{freeze_at_landing: trunk}", "controller.freeze_at_landing must be 'none', 'unchained'"),
    ("{adaptive: {head_clearance_weight: -1.0}}", "adaptive.head_clearance_weight must be"),
    ("{adaptive: {recovery: {enabled: true, bodies: [r_palm]}}}",
     "recovery.bodies.0.: 'r_palm' is not an impact body"),
])
def test_adaptive_settings_are_checked(tmp_path, controller, expected):
    from fall_diagram.diagram import MakeFallDiagram

    path = write(tmp_path, f"s:\n  controller: {controller}\n")
    with pytest.raises(ScenarioError, match=expected):
        MakeFallDiagram(load_scenario(path), method="adaptive")


@pytest.mark.parametrize("reshaping, field", [
    ("{orientation_max_yaw: -0.1}", "controller.reshaping.orientation_max_yaw"),
    ("{wall_approach_weight: -1.0}", "controller.reshaping.wall_approach_weight"),
    ("{reach_kp: -1.0}", "controller.reshaping.reach_kp"),
    ("{reach_surfaces: wall}", "controller.reshaping.reach_surfaces"),
    ("{landed_brake_kv: -1.0}", "controller.reshaping.landed_brake_kv"),
    ("{landed_brake_surfaces: floor}", "controller.reshaping.landed_brake_surfaces"),
    ("{wall_normal_z_max: 0.0}", "controller.reshaping.wall_normal_z_max"),
    ("{head_clearance_safety_distance: 0.5}", "controller.reshaping.head_clearance_safety"),
    ("{landing_search_period: null, landing_plan_fixed_at_landing: true}",
     "controller.reshaping.landing_plan_fixed_at_landing"),
    ("{bip_reach_speed: 0.0}", "controller.reshaping.bip_reach_speed"),
    ("{bip_reach_speed: .nan}", "controller.reshaping.bip_reach_speed"),
    ("{landing_search_period: null, bip_reach_speed: 2.96}",
     "controller.reshaping.bip_reach_speed"),
])
def test_preimpact_settings_are_checked(tmp_path, reshaping, field):
    path = write(tmp_path, f"s:\n  controller: {{reshaping: {reshaping}}}\n")
    with pytest.raises(ScenarioError, match=field):
        load_scenario(path)


@pytest.mark.parametrize("recovery, field", [
    ("{after: -0.1}", "controller.adaptive.recovery.after"),
    ("{speed: 0.0}", "controller.adaptive.recovery.speed"),
    ("{ramp_time: 0.0}", "controller.adaptive.recovery.ramp_time"),
])
def test_recovery_settings_are_checked(tmp_path, recovery, field):
    path = write(tmp_path, f"s:\n  controller: {{adaptive: {{recovery: {recovery}}}}}\n")
    with pytest.raises(ScenarioError, match=field):
        load_scenario(path)


@pytest.mark.parametrize("stance, field", [
    ("{lean_surfaces: tables}", "controller.adaptive.stance.lean_surfaces"),
    ("{lean_absorb_time: -0.01}", "controller.adaptive.stance.lean_absorb_time"),
    ("{lean_max_descent: 0.0}", "controller.adaptive.stance.lean_max_descent"),
    ("{lean_com_kp: -1.0}", "controller.adaptive.stance.lean_com_kp"),
    ("{lean_contact_gap: -0.01}", "controller.adaptive.stance.lean_contact_gap"),
    ("{lean_com_reach: 0.0}", "controller.adaptive.stance.lean_com_reach"),
    ("{lean_head_safety_distance: 0.5}", "controller.adaptive.stance.lean_head_safety"),
])
def test_lean_settings_are_checked(tmp_path, stance, field):
    path = write(tmp_path, f"s:\n  controller: {{adaptive: {{stance: {stance}}}}}\n")
    with pytest.raises(ScenarioError, match=field):
        load_scenario(path)


def test_several_scenarios_need_a_name(tmp_path):
    path = write(tmp_path, "a: {duration: 1.0}\nb: {duration: 2.0}\n")
    with pytest.raises(ScenarioError, match="--scenario"):
        load_scenario(path)
    assert load_scenario(path, "b").duration == 2.0
    with pytest.raises(ScenarioError, match="no scenario named 'c'"):
        load_scenario(path, "c")


@pytest.mark.parametrize("text, named", [
    ("s:\n  durration: 1.0\n", "durration"),  # found by the loader
    ("s:\n  initial: {joint_positions: {R_KNE_P: 0.3}}\n", "R_KNE_P"),  # by the builder
])
def test_cli_error_is_one_line_without_traceback(tmp_path, text, named):
    path = write(tmp_path, text)
    proc = subprocess.run(
        [sys.executable, "-m", "fall_diagram.cli", "run", str(path), "--out", str(tmp_path),
         "--no-recording"],  # Drake's Meshcat prints its own line
        capture_output=True, text=True, cwd=REPO,
    )
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert proc.stderr.strip().count("\n") == 0
    assert named in proc.stderr and str(path) in proc.stderr


def test_missing_scenario_file():
    with pytest.raises(ScenarioError, match="no such scenario file"):
        load_scenario(REPO / "scenarios" / "nope.yaml")


def test_diverging_simulation_names_the_time(tmp_path):
    """A push of 1e300 N makes the state non-finite: a one-line error naming the time."""
    path = write(tmp_path, """s:
  duration: 0.3
  initial: {drop_height: 0.0}
  recording: {enabled: false}
  pushes:
  - {body: torso, force: [1.0e+300, 0.0, 0.0], start: 0.1, duration: 0.1}
""")
    proc = subprocess.run(
        [sys.executable, "-m", "fall_diagram.cli", "run", str(path), "--out", str(tmp_path)],
        capture_output=True, text=True, cwd=REPO,
    )
    assert proc.returncode == 1
    assert "Traceback" not in proc.stderr
    assert "t = 0.1" in proc.stderr and proc.stderr.strip().count("\n") == 0
