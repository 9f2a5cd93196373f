"""What a campaign axis changes in a scenario.

Each parameter edits the *raw* mapping of a scenario (the YAML data before typed loading),
so that the resolved scenario is the base scenario's own text plus the campaign's changes,
and is validated by the same loader as any scenario file. Parameters are applied in the
order of ``PARAMETERS`` (an obstacle's bearing is measured from the push direction, so the
push comes first; the heading turns the result, so it comes last); a name with a dot is a field path into the scenario
(``controller.adaptive.gain_weight``) and is applied last.
"""

from __future__ import annotations

import dataclasses as dc
import math
from pathlib import Path
from typing import Any, Callable

import numpy as np
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.common.yaml import yaml_dump, yaml_load
from pydrake.math import RollPitchYaw, RotationMatrix

from fall_diagram.config import Scenario
from fall_diagram.scenario import load_scenario


@dc.dataclass(frozen=True)
class Parameter:
    unit: str
    doc: str
    apply: Callable[[dict, Any, "Context"], None]


@dc.dataclass
class Context:
    """What a parameter may need besides its value: the other values of the run, the
    family's obstacle template."""

    values: dict[str, Any]
    obstacle: Any = None  # spec.ObstacleConfig or None


def _sub(raw: dict, *path: str) -> dict:
    """raw[path[0]][path[1]]..., creating empty mappings on the way."""
    node = raw
    for key in path:
        if node.get(key) is None:
            node[key] = {}
        node = node[key]
    return node


def _vector(node: dict, key: str, default: list[float]) -> list[float]:
    value = node.get(key)
    value = list(default) if value is None else [float(v) for v in value]
    node[key] = value
    return value


def _set_initial(field: str):
    def apply(raw, value, ctx):
        _sub(raw, "initial")[field] = float(value)
    return apply


def _set_component(field: str, index: int, size: int):
    def apply(raw, value, ctx):
        vector = _vector(_sub(raw, "initial"), field, [0.0] * size)
        vector[index] = float(value)
    return apply


def _magnitude(ctx: Context, name: str, default: float | None = None) -> float:
    """A magnitude (a speed, a force, a distance) paired with a direction: a negative one
    would turn the fall round without a word, so it is an error."""
    value = float(ctx.values[name] if default is None else ctx.values.get(name, default))
    if not value >= 0.0:  # also NaN
        raise ValueError(f"{name} is a magnitude, must be >= 0 (got {value}); "
                         "turn the direction instead")
    return value


def _tilt(raw, value, ctx):
    # the waist's z axis leans by `base_tilt` towards the horizontal direction
    # `base_tilt_azimuth_deg`; the yaw of the base scenario is kept
    if "base_tilt" not in ctx.values:
        raise ValueError("base_tilt_azimuth_deg needs base_tilt")
    tilt = float(ctx.values["base_tilt"])
    azimuth = math.radians(float(ctx.values.get("base_tilt_azimuth_deg", 0.0)))
    initial = _sub(raw, "initial")
    rpy = _vector(initial, "base_rpy", [0.0, 0.0, 0.0])
    axis = np.array([-math.sin(azimuth), math.cos(azimuth), 0.0])
    R_lean = RotationMatrix(AngleAxis(tilt, axis))
    R = R_lean @ RotationMatrix.MakeZRotation(rpy[2])
    initial["base_rpy"] = [float(a) for a in RollPitchYaw(R).vector()]


def _horizontal_velocity(raw, value, ctx):
    if "base_speed" not in ctx.values:
        raise ValueError("base_velocity_azimuth_deg needs base_speed")
    speed = _magnitude(ctx, "base_speed")
    azimuth = math.radians(float(ctx.values.get("base_velocity_azimuth_deg", 0.0)))
    v = _vector(_sub(raw, "initial"), "base_velocity", [0.0, 0.0, 0.0])
    v[0], v[1] = speed * math.cos(azimuth), speed * math.sin(azimuth)


DEFAULT_PUSH = {"body": "torso", "force": [0.0, 0.0, 0.0], "point": [0.0, 0.0, 0.2],
                "start": 0.3, "duration": 0.2}


def _first_push(raw: dict) -> dict:
    pushes = raw.get("pushes") or []
    if not pushes:
        pushes = [dict(DEFAULT_PUSH)]
    raw["pushes"] = pushes
    for key, default in DEFAULT_PUSH.items():
        pushes[0].setdefault(key, list(default) if isinstance(default, list) else default)
    return pushes[0]


def push_azimuth_rad(raw: dict) -> float | None:
    """The horizontal direction of the first push, or None without a horizontal push."""
    pushes = raw.get("pushes") or []
    if not pushes:
        return None
    f = [float(v) for v in pushes[0].get("force", [0.0, 0.0, 0.0])]
    return math.atan2(f[1], f[0]) if math.hypot(f[0], f[1]) > 0 else None


def _push_force(raw, value, ctx):
    push = _first_push(raw)
    f = [float(v) for v in push["force"]]
    old = math.hypot(f[0], f[1])
    azimuth = (math.radians(float(ctx.values["push_azimuth_deg"]))
               if "push_azimuth_deg" in ctx.values else
               (math.atan2(f[1], f[0]) if old > 0 else 0.0))
    magnitude = _magnitude(ctx, "push_force", old)
    push["force"] = [magnitude * math.cos(azimuth), magnitude * math.sin(azimuth), f[2]]


def _push_field(field: str):
    def apply(raw, value, ctx):
        _first_push(raw)[field] = float(value)
    return apply


def _push_height(raw, value, ctx):
    push = _first_push(raw)
    point = [float(v) for v in push["point"]]
    point[2] = float(value)
    push["point"] = point


def _floor_friction(raw, value, ctx):
    _sub(raw, "environment")["floor_friction"] = float(value)


def _time_step(raw, value, ctx):
    _sub(raw, "plant")["time_step"] = float(value)


def _solver(raw, value, ctx):
    for path in (("adaptive", "qp"), ("reshaping", "qp"), ("adaptive", "stance", "qp"),
                 ("flight", "qp")):
        _sub(raw, "controller", *path)["solver"] = str(value)


def _obstacle(raw, value, ctx):
    """One box (the family's `obstacle`) whose near face is `obstacle_distance` from the
    waist, on a bearing `obstacle_bearing_deg` from the push direction (from +x without a
    push), turned to face the robot; it replaces the base scenario's boxes."""
    o = ctx.obstacle
    if o is None:
        raise ValueError("needs the family's 'obstacle' (the box to place)")
    if "obstacle_distance" not in ctx.values:
        raise ValueError("the obstacle parameters need obstacle_distance")
    distance = _magnitude(ctx, "obstacle_distance")
    bearing = math.radians(float(ctx.values.get("obstacle_bearing_deg", 0.0)))
    azimuth = (push_azimuth_rad(raw) or 0.0) + bearing
    size = [float(v) for v in o.size]
    if "obstacle_height" in ctx.values:
        size[2] = float(ctx.values["obstacle_height"])
    xy = _vector(_sub(raw, "initial"), "base_xy", [0.0, 0.0])
    floor = float(_sub(raw, "environment").get("floor_height", 0.0))
    reach = distance + size[0] / 2.0
    center = [xy[0] + reach * math.cos(azimuth), xy[1] + reach * math.sin(azimuth),
              floor + size[2] / 2.0]
    # the box's -x face ("back") faces the robot
    _sub(raw, "environment")["boxes"] = [{
        "name": o.name, "center": center, "rpy": [0.0, 0.0, azimuth], "size": size,
        "friction": float(o.friction), "landing_faces": list(o.landing_faces),
        "color": list(o.color)}]


def _heading(raw, value, ctx):
    """Turns the whole resolved scenario about the world's vertical axis through its origin
    by `heading_deg` (after every other parameter): the robot's pose and velocity at
    release, every push's force (its point is in the body's frame) and every box. The
    plant's physics does not change under the turn (an isotropic floor, gravity along
    z): what changes with the heading is what the controllers take from the world's
    axes (docs/campaigns.md, "Headings")."""
    psi = math.radians(float(value))
    if not math.isfinite(psi):
        raise ValueError(f"must be a finite angle, not {value!r}")
    c, s = math.cos(psi), math.sin(psi)

    def turn(v):
        return [c * v[0] - s * v[1], s * v[0] + c * v[1], *v[2:]]

    initial = _sub(raw, "initial")
    rpy = _vector(initial, "base_rpy", [0.0, 0.0, 0.0])
    # R = Rz(yaw) Ry(pitch) Rx(roll), so Rz(psi) R adds psi to the yaw
    initial["base_rpy"] = [rpy[0], rpy[1], rpy[2] + psi]
    initial["base_xy"] = turn(_vector(initial, "base_xy", [0.0, 0.0]))
    initial["base_velocity"] = turn(_vector(initial, "base_velocity", [0.0, 0.0, 0.0]))
    for push in raw.get("pushes") or []:
        push["force"] = turn(_vector(push, "force", [0.0, 0.0, 0.0]))
    for box in _sub(raw, "environment").get("boxes") or []:
        box["center"] = turn(_vector(box, "center", [0.0, 0.0, 0.5]))
        r = _vector(box, "rpy", [0.0, 0.0, 0.0])
        box["rpy"] = [r[0], r[1], r[2] + psi]


PARAMETERS: dict[str, Parameter] = {
    "drop_height": Parameter("m", "lowest sole point above the floor at release",
                             _set_initial("drop_height")),
    "base_roll": Parameter("rad", "waist roll at release", _set_component("base_rpy", 0, 3)),
    "base_pitch": Parameter("rad", "waist pitch at release", _set_component("base_rpy", 1, 3)),
    "base_yaw": Parameter("rad", "waist yaw at release", _set_component("base_rpy", 2, 3)),
    "base_tilt": Parameter("rad", "waist tilt from vertical (with base_tilt_azimuth_deg)",
                           _tilt),
    "base_tilt_azimuth_deg": Parameter(
        "deg", "horizontal direction the waist leans towards (0 = +x)", _tilt),
    "base_vx": Parameter("m/s", "waist velocity x at release",
                         _set_component("base_velocity", 0, 3)),
    "base_vy": Parameter("m/s", "waist velocity y at release",
                         _set_component("base_velocity", 1, 3)),
    "base_vz": Parameter("m/s", "waist velocity z at release",
                         _set_component("base_velocity", 2, 3)),
    "base_speed": Parameter("m/s", "horizontal waist speed at release (with "
                            "base_velocity_azimuth_deg)", _horizontal_velocity),
    "base_velocity_azimuth_deg": Parameter("deg", "direction of the horizontal speed",
                                           _horizontal_velocity),
    "push_azimuth_deg": Parameter("deg", "direction of the first push (0 = +x, the robot's "
                                  "front; 90 = its left)", _push_force),
    "push_force": Parameter("N", "magnitude of the first push's horizontal force",
                            _push_force),
    "push_duration": Parameter("s", "duration of the first push", _push_field("duration")),
    "push_start": Parameter("s", "start time of the first push", _push_field("start")),
    "push_height": Parameter("m", "height of the push point above the torso link's origin",
                             _push_height),
    "floor_friction": Parameter("", "floor Coulomb friction", _floor_friction),
    "time_step": Parameter("s", "plant time step", _time_step),
    "solver": Parameter("", "QP solver of every QP (adaptive, pre-impact, stance, flight)",
                        _solver),
    "obstacle_distance": Parameter("m", "waist to the obstacle's near face", _obstacle),
    "obstacle_bearing_deg": Parameter("deg", "obstacle direction from the push direction",
                                      _obstacle),
    "obstacle_height": Parameter("m", "obstacle height (a table's top, a wall's height)",
                                 _obstacle),
    # last: it turns what the others set
    "heading_deg": Parameter("deg", "the whole scenario (robot, pushes, boxes) turned about "
                             "the vertical by this angle", _heading),
}


def apply_parameters(raw: dict, values: dict[str, Any], obstacle=None) -> None:
    """Applies the values of one run to a raw scenario mapping, in place. Raises
    ValueError (naming the parameter) for an unknown parameter or a missing partner."""
    ctx = Context(values=dict(values), obstacle=obstacle)
    done = set()
    for name, param in PARAMETERS.items():
        if name not in values or param.apply in done:
            continue
        try:
            param.apply(raw, values[name], ctx)
        except (ValueError, TypeError) as e:
            raise ValueError(f"parameter '{name}': {e}") from None
        done.add(param.apply)
    for name in sorted(values):
        if name in PARAMETERS:
            continue
        if "." not in name:
            raise ValueError(f"unknown parameter '{name}' (known: {', '.join(PARAMETERS)}, "
                             "or a scenario field path such as controller.control_period)")
        *path, leaf = name.split(".")
        node = raw
        for key in path:
            if node.get(key) is None:
                node[key] = {}
            node = node[key]
            if not isinstance(node, dict):
                raise ValueError(f"parameter '{name}': '{key}' is not a mapping")
        node[leaf] = values[name]


def load_with_parameters(filename, values: dict[str, Any]) -> Scenario:
    """The scenario of a one-scenario file with campaign parameter values applied (for
    example {"heading_deg": 45.0}: the same fall turned), validated like any scenario."""
    raw = yaml_load(filename=str(filename))
    if len(raw) != 1:
        raise ValueError(f"{filename}: holds {len(raw)} scenarios, not one")
    (name, body), = raw.items()
    apply_parameters(body, values)
    scenario = load_scenario(data=yaml_dump({name: body}))
    scenario.base_dir = str(Path(filename).resolve().parent)  # relative paths as from the file
    return scenario
