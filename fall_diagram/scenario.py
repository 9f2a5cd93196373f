"""Scenario files: YAML -> typed dataclasses (pydrake.common.yaml.yaml_load_typed).

A scenario file holds one or more named scenarios at its top level::

    drop_1m:
      duration: 2.0
      initial: {drop_height: 1.0, joint_positions: {R_KNEE_P: 0.3, ...}}
      controller: {method: stiff}

Unknown keys and wrong types are rejected with a message naming the file, the scenario and
the field (`ScenarioError`). Every tunable number has its default here, with a comment.
"""



import dataclasses as dc
import math
import typing
from pathlib import Path
from typing import Any

from pydrake.common.yaml import yaml_load, yaml_load_typed
from pydrake.multibody.plant import MultibodyPlantConfig

from fall_diagram.gain_qp import GainQpConfig
from fall_diagram.reshaping import ReshapingConfig

METHODS = ("stiff", "oneshot", "zero", "adaptive")


class ScenarioError(ValueError):
    """A user mistake in a scenario file: the message names the file and the field."""


def _default_plant_config() -> MultibodyPlantConfig:
    # Discrete plant at 1 ms, point contact, Drake's SAP solver with its "lagged" convex
    # approximation: Hunt-Crossley dissipation, so an impact force grows from zero instead of
    # jumping (docs/method.md). The stiff explicit PD is stable at this step thanks to the
    # drives' reflected inertia.
    return MultibodyPlantConfig(
        time_step=0.001,
        contact_model="point",
        discrete_contact_approximation="lagged",
        penetration_allowance=0.001,
        stiction_tolerance=0.0001,
    )


@dc.dataclass
class ModelConfig:
    # Robot description: a package:// URL, or a path relative to the scenario file.
    file: str = "package://fall_diagram_models/hrp4/hrp4.urdf"
    # Extra package.xml files (paths relative to the scenario file) for package:// URLs.
    package_xmls: list[str] = dc.field(default_factory=list)
    # HRP-4 joint / link name (as in the reference description) -> name in `file`, for a
    # model whose names differ. Names not listed are used as they are.
    name_map: dict[str, str] = dc.field(default_factory=dict)


@dc.dataclass
class InitialConfig:
    # Height (m) of the lowest sole point above the floor at release.
    drop_height: float = 1.0
    # Base (waist) orientation at release, roll-pitch-yaw (rad).
    base_rpy: list[float] = dc.field(default_factory=lambda: [0.0, 0.0, 0.0])
    # Base horizontal position (m).
    base_xy: list[float] = dc.field(default_factory=lambda: [0.0, 0.0])
    # Joint positions (rad) by HRP-4 joint name; joints not listed start at 0.
    joint_positions: dict[str, float] = dc.field(default_factory=dict)
    # Base linear velocity in world (m/s) at release.
    base_velocity: list[float] = dc.field(default_factory=lambda: [0.0, 0.0, 0.0])


@dc.dataclass
class BoxConfig:
    # Name (unique): geometry "env/<name>", landing surfaces "<name>/<face>".
    name: str = "box"
    # Centre (m) and orientation (roll pitch yaw, rad) in the world.
    center: list[float] = dc.field(default_factory=lambda: [0.0, 0.0, 0.5])
    rpy: list[float] = dc.field(default_factory=lambda: [0.0, 0.0, 0.0])
    # Size along the box's x, y, z (m).
    size: list[float] = dc.field(default_factory=lambda: [1.0, 1.0, 1.0])
    # Coulomb friction.
    friction: float = 0.8
    # Faces offered to the landing-point search as candidate impact surfaces: any of top,
    # front (+x), back (-x), left (+y), right (-y), bottom.
    landing_faces: list[str] = dc.field(default_factory=lambda: ["top"])
    # Display colour (RGBA).
    color: list[float] = dc.field(default_factory=lambda: [0.55, 0.45, 0.35, 1.0])


@dc.dataclass
class EnvironmentConfig:
    # Height (m) of the floor plane.
    floor_height: float = 0.0
    # Coulomb friction of the floor (static = dynamic).
    floor_friction: float = 0.8
    # Point-contact stiffness of the floor (N/m): much stiffer than the robot's pads, whose
    # compliance (models/hrp4, docs/model.md) then sets the contact's.
    floor_stiffness: float = 1.0e7
    # SAP dissipation time scale of the floor (s); added to the pads' own.
    floor_relaxation_time: float = 0.0
    # Half-size (m) of the floor rectangle offered to the landing search.
    floor_half_size: float = 10.0
    # Tables, walls, boxes, steps: welded boxes, collision geometry and landing surfaces.
    boxes: list[BoxConfig] = dc.field(default_factory=list)


@dc.dataclass
class PushConfig:
    # HRP-4 link pushed.
    body: str = "torso"
    # Force (N) in the world frame, applied at `point` ...
    force: list[float] = dc.field(default_factory=lambda: [0.0, 0.0, 0.0])
    # ... a point of the body, in the body frame (m).
    point: list[float] = dc.field(default_factory=lambda: [0.0, 0.0, 0.0])
    # Start time and duration (s).
    start: float = 0.1
    duration: float = 0.1


@dc.dataclass
class FallDetectionConfig:
    # Run the fall detector (IV step 1). Off: never detects (the drop test needs none).
    enabled: bool = True
    # A fall when the capture point leaves the support polygon (feet in contact) by more
    # than this (m) ...
    capture_point_margin: float = 0.02
    # ... or the torso tilts more than this from vertical (rad) ...
    tilt_threshold: float = 0.35
    # ... or the waist's angular speed exceeds this (rad/s).
    angular_velocity_threshold: float = 2.0
    # Minimum horizontal CoM displacement (m) for eq. (2)'s direction; before that, the
    # direction of the capture point from the support polygon's centre.
    direction_min_displacement: float = 0.005


@dc.dataclass
class GainTable:
    # Per-joint overrides (Nm/rad); joints not listed use the HRP-class defaults of
    # fall_diagram.robot.DEFAULT_GAINS (JVRC-1 figures, see docs/model.md).
    kp: dict[str, float] = dc.field(default_factory=dict)
    # Per-joint overrides (Nm s/rad).
    kd: dict[str, float] = dc.field(default_factory=dict)


@dc.dataclass
class OneshotConfig:
    # Predefined static low gains switched on at impact (the paper's ref. [1]; its values
    # are not published), as a fraction of the stiff gains (docs/reproduction.md has the
    # sweep: at 1 % and above the legs of this model hold the 1 m drop) ...
    kp_scale: float = 0.002
    kd_scale: float = 0.02
    # ... or per-joint absolute values (Nm/rad, Nm s/rad), which take precedence.
    kp: dict[str, float] = dc.field(default_factory=dict)
    kd: dict[str, float] = dc.field(default_factory=dict)
    # "chains": only the motors of the chains whose bodies touched (like the adaptive QP's
    # selected joints); "all": every motor switches at the first impact.
    scope: str = "chains"


@dc.dataclass
class ZeroConfig:
    # Servo-off at impact: "all" motors at the first impact, or only the impacted "chains".
    scope: str = "all"


@dc.dataclass
class ControllerConfig:
    # Gain strategy: stiff | oneshot | zero | adaptive.
    method: str = "stiff"
    # Period (s) of the controller (gains and references); the PD runs at the plant step.
    control_period: float = 0.005
    # Run an extra controller tick at the first plant step after a new impact (an
    # impact-detection interrupt), rather than waiting up to a control period.
    impact_triggered_tick: bool = True
    # Normal force (N) above which an impact body counts as touching.
    impact_force_threshold: float = 5.0
    # Default high gains (all methods before impact; non-selected joints after).
    stiff: GainTable = dc.field(default_factory=GainTable)
    oneshot: OneshotConfig = dc.field(default_factory=OneshotConfig)
    zero: ZeroConfig = dc.field(default_factory=ZeroConfig)
    # The pre-impact stage (paper IV-C): reshaping tasks in the whole-body QP, for every
    # method, from the detected fall until each chain's impact.
    reshaping: ReshapingConfig = dc.field(default_factory=ReshapingConfig)
    # The adaptive-gains QP (paper section V); its control_period is this control_period.
    # solver "auto": DAQP where Drake has it (>= 1.52), else Clarabel (docs/performance.md).
    adaptive: GainQpConfig = dc.field(default_factory=lambda: GainQpConfig(solver="auto"))
    # Adaptive gains never exceed this fraction of each joint's stiff Kp (the paper relaxes
    # the default high gains; above them the held gain over-reacts between ticks).
    adaptive_k_max_stiff_ratio: float = 1.0
    # The adaptive QP's CoM task (paper eq. 14): CoM over the touching bodies' centre,
    # damped vertically; off: posture task only.
    adaptive_com_task: bool = True
    # ... and B stays below this fraction of the explicit PD's stability limit at the plant
    # step, 2 I_drive / time_step (I_drive: the joint's reflected drive inertia).
    adaptive_b_max_stability_ratio: float = 0.5


@dc.dataclass
class RecordingConfig:
    # Record the run in Meshcat and write recording.html.
    enabled: bool = True
    # Frames per second of the recorded animation.
    frames_per_second: float = 60.0


@dc.dataclass
class StopAtRestConfig:
    # End the run once the robot has been at rest for `settle_time`, after its last impact
    # and after the last push has ended; `duration` is then the maximum. Campaign runs turn
    # it on (docs/campaigns.md). At rest: over the stretch, the waist and the CoM stay
    # within the thresholds below of where they were at its start (net motion, so that
    # the contact chatter of a robot lying on the floor does not count as motion).
    enabled: bool = False
    # How long the robot must stay put (s). An unstable stance diverges with a time
    # constant of about sqrt(z_com / g) = 0.25 s: it cannot stay put this long.
    settle_time: float = 1.0
    # Largest displacement of the waist over the stretch (m).
    base_translation: float = 0.01
    # Largest rotation of the waist over the stretch (rad).
    base_rotation: float = 0.02
    # Largest displacement of the centre of mass over the stretch (m).
    com_translation: float = 0.01


@dc.dataclass
class Scenario:
    # Simulated time (s).
    duration: float = 2.0
    model: ModelConfig = dc.field(default_factory=ModelConfig)
    initial: InitialConfig = dc.field(default_factory=InitialConfig)
    environment: EnvironmentConfig = dc.field(default_factory=EnvironmentConfig)
    # Drake's MultibodyPlantConfig (time_step, contact_model, discrete_contact_approximation, ...).
    plant: MultibodyPlantConfig = dc.field(default_factory=_default_plant_config)
    controller: ControllerConfig = dc.field(default_factory=ControllerConfig)
    # External pushes that start a fall (ExternallyAppliedSpatialForce).
    pushes: list[PushConfig] = dc.field(default_factory=list)
    fall_detection: FallDetectionConfig = dc.field(default_factory=FallDetectionConfig)
    recording: RecordingConfig = dc.field(default_factory=RecordingConfig)
    # End the run when the fall is over (at rest), before `duration`.
    stop_at_rest: StopAtRestConfig = dc.field(default_factory=StopAtRestConfig)
    # Output directory (relative to the current directory) when the command line gives none.
    output_dir: str = "out"
    # Filled by the loader: the scenario's name and the folder of its file (for relative paths).
    name: str = ""
    base_dir: str = ""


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
    problem = check_against_schema(raw, Scenario, "")
    if not problem and "control_period" in ((raw.get("controller") or {}).get("adaptive") or {}):
        problem = ("field 'controller.adaptive.control_period': set "
                   "'controller.control_period' instead (the QP runs at the control period)")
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
    validate_scenario(scenario, where)
    return scenario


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
                return f"unknown field '{sub}' (known: {', '.join(sorted(fields))})"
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
        import re

        m = re.search(r"key '([^']+)' did not match any visited value entry for ([^ ]+)", msg)
        if m:
            key, parent = m.groups()
            parent = "" if parent in ("<root>",) else f" in '{parent}'"
            return f"unknown field '{key}'{parent}"
    return msg


def _check(cond: bool, where: str, field: str, what: str) -> None:
    if not cond:
        raise ScenarioError(f"{where}: field '{field}': {what}")


def validate_scenario(s: Scenario, where: str) -> None:
    """Range and consistency checks that the YAML types alone do not give."""
    c = s.controller
    _check(c.method in METHODS, where, "controller.method", f"'{c.method}' is not one of {METHODS}")
    _check(
        math.isfinite(s.duration) and s.duration > 0, where, "duration", "must be a positive number"
    )
    dt = s.plant.time_step
    _check(dt > 0, where, "plant.time_step", "must be > 0 (a discrete plant)")
    _check(c.control_period >= dt, where, "controller.control_period", "must be >= plant.time_step")
    ratio = c.control_period / dt
    _check(
        abs(ratio - round(ratio)) < 1e-6,
        where,
        "controller.control_period",
        f"must be a whole multiple of plant.time_step ({dt})",
    )
    _check(c.impact_force_threshold > 0, where, "controller.impact_force_threshold", "must be > 0")
    _check(c.adaptive_k_max_stiff_ratio > 0, where, "controller.adaptive_k_max_stiff_ratio",
           "must be > 0")
    _check(c.adaptive_b_max_stability_ratio > 0, where,
           "controller.adaptive_b_max_stability_ratio", "must be > 0 (above 1 the explicit PD "
           "may be unstable at the plant step)")
    for name, scope in (("oneshot", c.oneshot.scope), ("zero", c.zero.scope)):
        _check(scope in ("all", "chains"), where, f"controller.{name}.scope", "'all' or 'chains'")
    _check(
        len(s.initial.base_rpy) == 3, where, "initial.base_rpy", "needs 3 numbers (roll pitch yaw)"
    )
    _check(len(s.initial.base_xy) == 2, where, "initial.base_xy", "needs 2 numbers")
    _check(len(s.initial.base_velocity) == 3, where, "initial.base_velocity", "needs 3 numbers")
    _check(s.initial.drop_height >= 0, where, "initial.drop_height", "must be >= 0")
    _check(s.environment.floor_friction > 0, where, "environment.floor_friction", "must be > 0")
    _check(s.environment.floor_stiffness > 0, where, "environment.floor_stiffness", "must be > 0")
    _check(
        s.environment.floor_relaxation_time >= 0, where, "environment.floor_relaxation_time",
        "must be >= 0",
    )
    _check(s.recording.frames_per_second > 0, where, "recording.frames_per_second", "must be > 0")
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
