"""Scenario files: YAML -> typed dataclasses (pydrake.common.yaml.yaml_load_typed).

A scenario file holds one or more named scenarios at its top level::

    drop_1m:
      duration: 2.0
      initial: {drop_height: 1.0, joint_positions: {R_KNEE_P: 0.3, ...}}
      controller: {method: stiff}

Unknown keys and wrong types are rejected with a message naming the file, the scenario and
the field (`ScenarioError`). The schema and every default live in ``fall_diagram.config``.
"""



import dataclasses as dc
import math
import re
import typing
from pathlib import Path
from typing import Any

from pydrake.common.yaml import yaml_load, yaml_load_typed
from pydrake.multibody.plant import ApplyMultibodyPlantConfig, MultibodyPlant

from fall_diagram.config import CONTACT_TANGENTS, METHODS, Scenario
from fall_diagram.robot import HRP4_MOTORS

__all__ = ["METHODS", "Scenario", "ScenarioError", "load_scenario", "scenario_names",
           "check_against_schema", "validate_scenario", "resolve_path"]


class ScenarioError(ValueError):
    """A user mistake in a scenario file: the message names the file and the field."""


def scenario_names(filename: str | Path) -> list[str]:
    """The names of the scenarios in a file, in file order."""
    filename = Path(filename)
    if not filename.is_file():
        raise ScenarioError(f"{filename}: no such scenario file")
    try:
        root = yaml_load(filename=str(filename), private=True)
    except Exception as e:  # yaml syntax errors
        raise ScenarioError(f"{filename}: not valid YAML: {_first_line(e)}") from None
    if not isinstance(root, dict) or not root:
        raise ScenarioError(f"{filename}: expected a mapping of scenario names to scenarios")
    return [k for k in root if not str(k).startswith("_")]


def load_scenario(
    filename: str | Path | None = None,
    scenario_name: str | None = None,
    *,
    data: str | None = None,
) -> Scenario:
    """Loads and validates one named scenario from a file (or from YAML text in `data`).

    With no name, a file holding a single scenario gives that one.
    """
    if (filename is None) == (data is None):
        raise ValueError("give exactly one of filename and data")
    where = str(filename) if filename is not None else "<scenario text>"
    if data is not None:
        root = yaml_load(data=data, private=True)
        names = [k for k in root] if isinstance(root, dict) else []
    else:
        names = scenario_names(filename)
    if scenario_name is None:
        if len(names) != 1:
            raise ScenarioError(
                f"{where}: holds scenarios {names}; choose one with --scenario NAME"
            )
        scenario_name = names[0]
    if scenario_name not in names:
        raise ScenarioError(f"{where}: no scenario named '{scenario_name}' (has {names})")
    raw_root = yaml_load(data=data, private=True) if data is not None else yaml_load(
        filename=str(filename), private=True
    )
    raw = raw_root.get(scenario_name) or {}
    for key in LOADER_FIELDS:
        if isinstance(raw, dict) and key in raw:
            raise ScenarioError(
                f"{where}: scenario '{scenario_name}': field '{key}' is set by the loader, not "
                "the file (name: the scenario's key in the file; base_dir: the file's folder, "
                "which relative paths are read from)")
    problem = _control_period_hint(raw) or check_against_schema(raw, Scenario, "")
    if problem:
        raise ScenarioError(f"{where}: scenario '{scenario_name}': {problem}")
    try:
        kwargs: dict[str, Any] = dict(
            schema=Scenario, child_name=scenario_name, defaults=Scenario()
        )
        if data is not None:
            scenario = yaml_load_typed(data=data, **kwargs)
        else:
            scenario = yaml_load_typed(filename=str(filename), **kwargs)
    except Exception as e:
        raise ScenarioError(f"{where}: scenario '{scenario_name}': {_explain(e)}") from None
    scenario.name = scenario_name
    scenario.base_dir = str(Path(filename).resolve().parent) if filename else str(Path.cwd())
    validate_scenario(scenario, f"{where}: scenario '{scenario_name}'")
    return scenario


# Scenario fields the loader fills (the scenario's name, the folder of its file): a file
# that sets them is refused, and they are not listed among the fields a file may set.
LOADER_FIELDS = ("name", "base_dir")


def _control_period_hint(raw: dict) -> str | None:
    """The QPs run at controller.control_period: a period set on a QP gets that hint."""
    controller = raw.get("controller") or {}
    if not isinstance(controller, dict):
        return None
    adaptive = controller.get("adaptive") or {}
    reshaping = controller.get("reshaping") or {}
    for path, node in (("controller.adaptive", adaptive),
                       ("controller.adaptive.qp", (adaptive.get("qp") or {})
                        if isinstance(adaptive, dict) else {}),
                       ("controller.reshaping.qp", (reshaping.get("qp") or {})
                        if isinstance(reshaping, dict) else {})):
        if isinstance(node, dict) and "control_period" in node:
            return (f"field '{path}.control_period': set 'controller.control_period' "
                    "instead (both QPs run at the control period)")
    return None


def _fields(schema) -> dict[str, Any]:
    """Field name -> type of a dataclass or of a Drake config class bound with __fields__."""
    if dc.is_dataclass(schema):
        return typing.get_type_hints(schema)
    return {f.name: f.type for f in getattr(schema, "__fields__", ())}


def _type_name(t) -> str:
    return getattr(t, "__name__", str(t))


def _looks_like_float(text: str) -> bool:
    try:
        float(text)
        return True
    except ValueError:
        return False


def check_against_schema(value: Any, schema, path: str) -> str | None:
    """The first mismatch between raw YAML data and a schema type, as a message naming the
    dotted field path; None when the data fits. Drake's loader checks the same, but its
    messages do not name the field."""
    where = f"field '{path}'" if path else "the scenario"
    origin = typing.get_origin(schema)
    args = typing.get_args(schema)
    if origin is typing.Union or (origin is not None and str(origin) == "<class 'types.UnionType'>"):
        if value is None and type(None) in args:
            return None
        inner = [a for a in args if a is not type(None)]
        return check_against_schema(value, inner[0], path) if len(inner) == 1 else None
    fields = _fields(schema) if isinstance(schema, type) else {}
    if fields:
        if not isinstance(value, dict):
            return f"{where}: expected a mapping of {sorted(fields)}, got {value!r}"
        for key, item in value.items():
            sub = f"{path}.{key}" if path else str(key)
            if key not in fields:
                known = sorted(f for f in fields if path or f not in LOADER_FIELDS)
                return f"unknown field '{sub}' (known: {', '.join(known)})"
            problem = check_against_schema(item, fields[key], sub)
            if problem:
                return problem
        return None
    if origin in (list, tuple):
        if not isinstance(value, list):
            return f"{where}: expected a list, got {value!r}"
        for i, item in enumerate(value):
            problem = check_against_schema(item, args[0] if args else Any, f"{path}[{i}]")
            if problem:
                return problem
        return None
    if origin is dict:
        if not isinstance(value, dict):
            return f"{where}: expected a mapping, got {value!r}"
        for key, item in value.items():
            problem = check_against_schema(item, args[1] if args else Any, f"{path}.{key}")
            if problem:
                return problem
        return None
    if schema is float:
        ok = isinstance(value, (int, float)) and not isinstance(value, bool)
        if ok and not math.isfinite(value):
            return f"{where}: expected a finite number, got {value!r}"
        if not ok and isinstance(value, str) and _looks_like_float(value):
            return (f"{where}: expected a number, got the text {value!r} (YAML reads an "
                    f"exponent without a sign and a dot as text: write e.g. 1.0e+6)")
        return None if ok else f"{where}: expected a number, got {value!r}"
    if schema is int:
        ok = isinstance(value, int) and not isinstance(value, bool)
        return None if ok else f"{where}: expected an integer, got {value!r}"
    if schema is bool:
        return None if isinstance(value, bool) else f"{where}: expected true or false, got {value!r}"
    if schema is str:
        return None if isinstance(value, str) else f"{where}: expected a string, got {value!r}"
    return None


def _first_line(e: Exception) -> str:
    return str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__


def _explain(e: Exception) -> str:
    """Turns Drake's YAML messages into one line that names the field."""
    msg = " ".join(str(e).split())
    if "did not match any visited value entry" in msg:
        # e.g. "... key 'foo' did not match any visited value entry for <root> ..."
        m = re.search(r"key '([^']+)' did not match any visited value entry for ([^ ]+)", msg)
        if m:
            key, parent = m.groups()
            parent = "" if parent in ("<root>",) else f" in '{parent}'"
            return f"unknown field '{key}'{parent}"
    return msg


def _check(cond: bool, where: str, field: str, what: str) -> None:
    if not cond:
        raise ScenarioError(f"{where}: field '{field}': {what}")


# Words of Drake's messages for MultibodyPlantConfig fields that do not name the field
_PLANT_FIELD_WORDS = {"contact representation": "contact_surface_representation"}


def _check_plant_config(s: Scenario, where: str) -> None:
    """Drake's MultibodyPlantConfig, applied to a throwaway plant at load time: a value
    this Drake does not know (a contact model or approximation it has removed, a
    non-positive penetration allowance) is refused here, naming the file and the field,
    not when the diagram is built."""
    try:
        ApplyMultibodyPlantConfig(s.plant, MultibodyPlant(s.plant.time_step))
    except Exception as e:  # Drake's RuntimeError names the value, not the file
        msg = _first_line(e)
        names = [f.name for f in type(s.plant).__fields__]
        field = next((n for n in sorted(names, key=len, reverse=True) if n in msg), None)
        field = field or next((f for w, f in _PLANT_FIELD_WORDS.items() if w in msg), None)
        raise ScenarioError(
            f"{where}: field 'plant{'.' + field if field else ''}': {msg} (Drake's "
            "MultibodyPlantConfig)") from None


def validate_scenario(s: Scenario, where: str) -> None:
    """Range and consistency checks that the YAML types alone do not give."""
    c = s.controller
    _check(c.method in METHODS, where, "controller.method", f"'{c.method}' is not one of {METHODS}")
    _check(
        math.isfinite(s.duration) and s.duration > 0, where, "duration", "must be a positive number"
    )
    dt = s.plant.time_step
    _check(dt > 0, where, "plant.time_step", "must be > 0 (a discrete plant)")
    _check_plant_config(s, where)
    _check(c.control_period >= dt, where, "controller.control_period", "must be >= plant.time_step")
    ratio = c.control_period / dt
    _check(
        abs(ratio - round(ratio)) < 1e-6,
        where,
        "controller.control_period",
        f"must be a whole multiple of plant.time_step ({dt})",
    )
    _check(c.impact_force_threshold > 0, where, "controller.impact_force_threshold", "must be > 0")
    _check(c.adaptive.k_max_stiff_ratio > 0, where, "controller.adaptive.k_max_stiff_ratio",
           "must be > 0")
    _check(c.adaptive.b_max_stability_ratio > 0, where,
           "controller.adaptive.b_max_stability_ratio", "must be > 0 (above 1 the explicit PD "
           "may be unstable at the plant step)")
    for name, scope in (("oneshot", c.oneshot.scope), ("zero", c.zero.scope)):
        _check(scope in ("all", "chains"), where, f"controller.{name}.scope", "'all' or 'chains'")
    _check(
        len(s.initial.base_rpy) == 3, where, "initial.base_rpy", "needs 3 numbers (roll pitch yaw)"
    )
    _check(len(s.initial.base_xy) == 2, where, "initial.base_xy", "needs 2 numbers")
    _check(len(s.initial.base_velocity) == 3, where, "initial.base_velocity", "needs 3 numbers")
    _check(s.initial.drop_height >= 0, where, "initial.drop_height", "must be >= 0")
    for path, qp in (("controller.reshaping.qp", c.reshaping.qp), ("controller.flight.qp",
                     c.flight.qp), ("controller.adaptive.qp", c.adaptive.qp),
                     ("controller.adaptive.stance.qp", c.adaptive.stance.qp)):
        _check(qp.contact_tangents in CONTACT_TANGENTS, where, f"{path}.contact_tangents",
               f"must be 'world' or 'body', not {qp.contact_tangents!r}")
    _check(s.environment.floor_friction > 0, where, "environment.floor_friction", "must be > 0")
    _check(s.environment.floor_stiffness > 0, where, "environment.floor_stiffness", "must be > 0")
    for field in ("pad_stiffness", "pad_dissipation"):
        value = getattr(s.model, field)
        _check(value is None or value > 0 or (field == "pad_dissipation" and value == 0),
               where, f"model.{field}", "must be > 0" if field == "pad_stiffness" else ">= 0")
    _check(s.actuators.model in ("rigid", "series_elastic"), where, "actuators.model",
           "'rigid' or 'series_elastic'")
    _check(s.actuators.damping_ratio >= 0, where, "actuators.damping_ratio", "must be >= 0")
    for motor, k in s.actuators.gear_stiffness.items():
        _check(motor in HRP4_MOTORS, where, f"actuators.gear_stiffness.{motor}",
               "is not an HRP-4 motor name")
        _check(k > 0, where, f"actuators.gear_stiffness.{motor}", "must be > 0")
    _check(s.model.hydroelastic_modulus > 0, where, "model.hydroelastic_modulus", "must be > 0")
    _check(s.plant.contact_model in ("point", "hydroelastic_with_fallback"), where,
           "plant.contact_model",
           "'point' or 'hydroelastic_with_fallback' (hydroelastic pads on the soles, knees and "
           "hands, point contact elsewhere); strict 'hydroelastic' needs every geometry "
           "hydroelastic")
    _check(s.environment.floor_dissipation >= 0, where, "environment.floor_dissipation",
           "must be >= 0")
    _check(
        s.environment.floor_relaxation_time >= 0, where, "environment.floor_relaxation_time",
        "must be >= 0",
    )
    _check(s.recording.frames_per_second > 0, where, "recording.frames_per_second", "must be > 0")
    _check(s.recording.contact_newtons_per_meter > 0, where,
           "recording.contact_newtons_per_meter", "must be > 0")
    _check(len(s.recording.camera_offset) == 3, where, "recording.camera_offset",
           "needs 3 numbers (x y z, m)")
    _check(c.adaptive.stance.mode in ("balance", "stiffen"), where,
           "controller.adaptive.stance.mode", "'balance' or 'stiffen'")
    _check(c.adaptive.stance.return_time > 0, where, "controller.adaptive.stance.return_time",
           "must be > 0")
    _check(c.adaptive.stance.absorb_time >= 0, where, "controller.adaptive.stance.absorb_time",
           "must be >= 0")
    st = c.adaptive.stance
    _check(st.lean_surfaces in ("walls", "obstacles"), where,
           "controller.adaptive.stance.lean_surfaces", "must be 'walls' or 'obstacles'")
    _check(st.lean_absorb_time >= 0, where, "controller.adaptive.stance.lean_absorb_time",
           "must be >= 0 (s)")
    _check(st.lean_max_descent > 0, where, "controller.adaptive.stance.lean_max_descent",
           "must be > 0 (m)")
    _check(st.lean_com_kp >= 0 and st.lean_torso_kp >= 0, where,
           "controller.adaptive.stance.lean_com_kp / lean_torso_kp", "must be >= 0")
    _check(st.lean_contact_gap >= 0, where, "controller.adaptive.stance.lean_contact_gap",
           "must be >= 0 (m)")
    _check(st.lean_com_reach > 0, where, "controller.adaptive.stance.lean_com_reach",
           "must be > 0 (m)")
    _check(st.lean_head_clearance_weight >= 0 and st.lean_joint_limit_weight >= 0, where,
           "controller.adaptive.stance.lean_head_clearance_weight / lean_joint_limit_weight",
           "must be >= 0")
    _check(0 <= st.lean_head_safety_distance < st.lean_head_interaction_distance, where,
           "controller.adaptive.stance.lean_head_safety_distance",
           "needs 0 <= lean_head_safety_distance < lean_head_interaction_distance")
    _check(c.adaptive.contact_hold >= 0, where, "controller.adaptive.contact_hold",
           "must be >= 0 (s)")
    r = c.adaptive.recovery
    _check(r.after >= 0, where, "controller.adaptive.recovery.after", "must be >= 0 (s)")
    _check(r.speed > 0, where, "controller.adaptive.recovery.speed", "must be > 0 (rad/s)")
    _check(r.com_speed is None or r.com_speed > 0, where,
           "controller.adaptive.recovery.com_speed", "must be > 0 (m/s), or null")
    _check(r.ramp_time > 0, where, "controller.adaptive.recovery.ramp_time", "must be > 0 (s)")
    for i, name in enumerate(c.adaptive.stiff_motors):
        _check(name in HRP4_MOTORS, where, f"controller.adaptive.stiff_motors[{i}]",
               f"'{name}' is not an HRP-4 motor ({', '.join(HRP4_MOTORS)})")
    period = c.reshaping.landing_search_period
    _check(period is None or period > 0, where, "controller.reshaping.landing_search_period",
           "must be > 0 (or null: at every evaluation)")
    _check(period is not None or not c.reshaping.landing_plan_fixed_at_landing, where,
           "controller.reshaping.landing_plan_fixed_at_landing",
           "needs a landing_search_period (a search at every evaluation holds no plan to "
           "fix): set it false with a null period")
    speed = c.reshaping.bip_reach_speed
    _check(speed is None or (math.isfinite(speed) and speed > 0), where,
           "controller.reshaping.bip_reach_speed", "must be > 0 (rad/s), or null (off)")
    _check(speed is None or period is not None, where, "controller.reshaping.bip_reach_speed",
           "needs a landing_search_period (it keeps the arms' directions at the detection "
           "in the search's state)")
    yaw = c.reshaping.orientation_max_yaw
    _check(yaw is None or 0.0 <= yaw <= math.pi, where,
           "controller.reshaping.orientation_max_yaw", "must be in [0, pi] rad, or null")
    for field in ("wall_approach_weight", "wall_approach_kp", "reach_weight", "reach_kp"):
        _check(getattr(c.reshaping, field) >= 0, where, f"controller.reshaping.{field}",
               "must be >= 0")
    for field in ("landed_brake_weight", "landed_brake_kv", "landed_brake_torso_kv"):
        _check(getattr(c.reshaping, field) >= 0, where, f"controller.reshaping.{field}",
               "must be >= 0")
    _check(c.reshaping.landed_brake_surfaces in ("walls", "all"), where,
           "controller.reshaping.landed_brake_surfaces", "must be 'walls' or 'all'")
    _check(c.reshaping.reach_surfaces in ("walls", "behind", "obstacles", "all"), where,
           "controller.reshaping.reach_surfaces",
           "must be 'walls', 'behind', 'obstacles' or 'all'")
    _check(c.reshaping.head_clearance_weight >= 0, where,
           "controller.reshaping.head_clearance_weight", "must be >= 0")
    _check(0.0 <= c.reshaping.head_clearance_safety_distance
           < c.reshaping.head_clearance_interaction_distance, where,
           "controller.reshaping.head_clearance_safety_distance",
           "must be >= 0 and below head_clearance_interaction_distance")
    _check(0.0 < c.reshaping.wall_normal_z_max <= 1.0, where,
           "controller.reshaping.wall_normal_z_max", "must be in (0, 1]")
    rest = s.stop_at_rest
    for field in ("settle_time", "base_translation", "base_rotation", "com_translation"):
        _check(getattr(rest, field) > 0, where, f"stop_at_rest.{field}", "must be > 0")
    names = set()
    for i, box in enumerate(s.environment.boxes):
        f = f"environment.boxes[{i}]"
        _check(box.name not in names, where, f + ".name", f"'{box.name}' is used twice")
        names.add(box.name)
        _check(len(box.center) == 3, where, f + ".center", "needs 3 numbers")
        _check(len(box.rpy) == 3, where, f + ".rpy", "needs 3 numbers")
        _check(len(box.size) == 3 and min(box.size) > 0, where, f + ".size",
               "needs 3 positive numbers")
        _check(len(box.color) == 4, where, f + ".color", "needs 4 numbers (RGBA)")
        for face in box.landing_faces:
            _check(face in ("top", "bottom", "front", "back", "left", "right"), where,
                   f + ".landing_faces", f"unknown face '{face}'")
    for i, push in enumerate(s.pushes):
        f = f"pushes[{i}]"
        _check(len(push.force) == 3, where, f + ".force", "needs 3 numbers")
        _check(len(push.point) == 3, where, f + ".point", "needs 3 numbers")
        _check(push.duration > 0 and push.start >= 0, where, f, "start >= 0, duration > 0")
    model_file = s.model.file
    if not model_file.startswith("package://"):
        path = Path(s.base_dir) / model_file
        _check(path.is_file(), where, "model.file", f"no such model file: {path}")
    for pkg in s.model.package_xmls:
        path = Path(s.base_dir) / pkg
        _check(path.is_file(), where, "model.package_xmls", f"no such package.xml: {path}")


def resolve_path(s: Scenario, relative: str) -> Path:
    """A path from the scenario, relative to its file's folder."""
    return (Path(s.base_dir) / relative).resolve()
