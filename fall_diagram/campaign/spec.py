"""Campaign files: YAML -> typed dataclasses -> the list of resolved runs.

A campaign file holds one or more named campaigns at its top level (like scenario files)::

    fall_suite:
      methods: [stiff, oneshot, zero, adaptive]
      duration: 7.0
      families:
      - name: drops
        scenario: {file: ../drop_1m.yaml, name: drop_1m}
        samples: 100
        seed: 1
        random:
          drop_height: {uniform: [0.3, 1.5]}
      - name: pushes
        scenario: {file: ../push_forward.yaml}
        grid:
          push_azimuth_deg: [0.0, 90.0, 180.0, 270.0]
          push_force: [200.0, 300.0]

Each family takes its base scenario, and makes one fall per point of the full product of
its `grid` axes and per random sample (`samples` draws of every `random` axis, seeded by
`seed`); every fall runs with every method. The resolved scenario of a fall is the base
scenario's YAML mapping with the campaign's changes applied (``parameters.py``) and the
campaign's run settings (duration, stop_at_rest); its run id is derived from that text, so
the same campaign file gives the same runs, and a changed fall gets a new id.
"""

# No `from __future__ import annotations`: Drake's YAML loader reads the field types.
import copy
import dataclasses as dc
import hashlib
import itertools
import math
from pathlib import Path
from typing import Optional, Union

import numpy as np
from pydrake.common.yaml import yaml_dump, yaml_load, yaml_load_typed

from fall_diagram.campaign.parameters import PARAMETERS, apply_parameters
from fall_diagram.scenario import (
    METHODS,
    ScenarioError,
    _explain,
    _first_line,
    check_against_schema,
    load_scenario,
)

# A value of a grid axis or of `set`: a number, a word (a solver's name), or true/false.
Value = Union[bool, int, float, str]


class CampaignError(ScenarioError):
    """A mistake in a campaign file: the message names the file and the field."""


@dc.dataclass
class RandomAxis:
    # Draw uniformly from [low, high] ...
    uniform: Optional[list[float]] = None
    # ... or pick one of these values, each equally likely.
    choice: Optional[list[Value]] = None


@dc.dataclass
class ScenarioRef:
    # The base scenario file, relative to the campaign file.
    file: str = ""
    # The scenario's name in that file (needed when it holds several).
    name: Optional[str] = None


@dc.dataclass
class ObstacleConfig:
    # The box placed by the obstacle_* parameters (it replaces the base scenario's boxes):
    # size along its x (towards the robot's fall), y and z (m) ...
    size: list[float] = dc.field(default_factory=lambda: [0.1, 3.0, 2.0])
    # ... the faces offered to the landing search (its -x face, "back", faces the robot) ...
    landing_faces: list[str] = dc.field(default_factory=lambda: ["back"])
    friction: float = 0.8
    color: list[float] = dc.field(default_factory=lambda: [0.7, 0.7, 0.75, 1.0])
    name: str = "obstacle"


@dc.dataclass
class FamilyConfig:
    # Name of the family (a column of results.parquet, a section of the report).
    name: str = ""
    # Its base scenario.
    scenario: ScenarioRef = dc.field(default_factory=ScenarioRef)
    # Parameters with one value for every fall of the family.
    set: dict[str, Value] = dc.field(default_factory=dict)
    # Explicit values per parameter: one fall per point of their full product.
    grid: dict[str, list[Value]] = dc.field(default_factory=dict)
    # Random parameters: `samples` draws (per grid point), seeded by `seed`.
    random: dict[str, RandomAxis] = dc.field(default_factory=dict)
    samples: int = 1
    seed: int = 0
    # The box that the obstacle_* parameters place.
    obstacle: Optional[ObstacleConfig] = None
    # Methods of this family's falls; None: the campaign's.
    methods: Optional[list[str]] = None


@dc.dataclass
class CampaignConfig:
    # Gain strategies; every fall runs with each.
    methods: list[str] = dc.field(default_factory=lambda: list(METHODS))
    # Longest simulated time of a run (s); the run ends earlier at rest. None: each base
    # scenario's duration.
    duration: Optional[float] = 7.0
    # End each run once the robot is at rest (the scenario's stop_at_rest; docs/campaigns.md).
    stop_at_rest: bool = True
    # Wall-time limit of one run (s): a run over it is stopped and recorded as "timeout".
    run_time_limit: float = 600.0
    families: list[FamilyConfig] = dc.field(default_factory=list)


@dc.dataclass(frozen=True)
class RunSpec:
    """One run of a campaign: a resolved scenario and a method."""

    run_id: str  # "<family>-<fall hash>-<method>": the run's folder name
    fall_id: str  # "<family>-<fall hash>": the same for every method of one fall
    family: str
    sample: int  # the fall's number in its family
    params: tuple  # ((parameter, value), ...) of this fall
    method: str
    scenario_name: str
    scenario_yaml: str  # the resolved scenario file's text ({scenario_name: {...}})


@dc.dataclass
class Campaign:
    name: str
    file: str
    config: CampaignConfig
    runs: list[RunSpec]
    # command-line changes on top of the file (`sweep --set`, `--methods`), for the manifest
    overrides: dict = dc.field(default_factory=dict)

    @property
    def falls(self) -> int:
        return len({r.fall_id for r in self.runs})


def campaign_names(filename: Path) -> list[str]:
    if not filename.is_file():
        raise CampaignError(f"{filename}: no such campaign file")
    try:
        root = yaml_load(filename=str(filename), private=True)
    except Exception as e:  # noqa: BLE001 - yaml syntax errors
        raise CampaignError(f"{filename}: not valid YAML: {_first_line(e)}") from None
    if not isinstance(root, dict) or not root:
        raise CampaignError(f"{filename}: expected a mapping of campaign names to campaigns")
    return [k for k in root if not str(k).startswith("_")]


def parse_set_values(items: list[str]) -> dict:
    """{KEY: VALUE} of `sweep --set KEY=VALUE` items, each VALUE read as YAML (1.5, true,
    null, text); a CampaignError for a malformed item."""
    out = {}
    for item in items or []:
        key, sep, text = item.partition("=")
        if not sep or not key.strip():
            raise CampaignError(f"--set {item!r}: expected KEY=VALUE, e.g. "
                                "controller.adaptive.torque_guard=null")
        try:
            out[key.strip()] = yaml_load(data=f"value: {text}")["value"]
        except Exception as e:  # noqa: BLE001 - yaml syntax errors
            raise CampaignError(f"--set {item!r}: VALUE is not YAML: "
                                f"{str(e).splitlines()[0]}") from None
    return out


def load_campaign(filename: str | Path, name: str | None = None, *,
                  set_values: dict | None = None,
                  methods: list[str] | None = None,
                  families: list[str] | None = None) -> Campaign:
    """Loads, validates and resolves a campaign: every run, with its resolved scenario.
    Any mistake is a CampaignError naming the file and the field.

    set_values: parameters (or scenario field paths) set in every family on top of the
    file's (`fall-diagram sweep --set KEY=VALUE`): an ablation of the whole campaign.
    methods: the methods of every family instead of the file's (`sweep --methods`).
    families: only these of the file's families, by name (`sweep --families`); the falls
    of each are the same as in the whole campaign."""
    filename = Path(filename)
    names = campaign_names(filename)
    if name is None:
        # one campaign, or the one named after the file among several (table_falls.yaml's
        # table_falls beside its variants)
        if len(names) == 1:
            name = names[0]
        elif filename.stem in names:
            name = filename.stem
        else:
            raise CampaignError(f"{filename}: holds campaigns {names} and none named "
                                f"'{filename.stem}'; choose one with --campaign NAME")
    if name not in names:
        raise CampaignError(f"{filename}: no campaign named '{name}' (has {names})")
    raw = yaml_load(filename=str(filename), private=True).get(name) or {}
    where = f"{filename}: campaign '{name}'"
    problem = check_against_schema(raw, CampaignConfig, "")
    if problem:
        raise CampaignError(f"{where}: {problem}")
    try:
        config = yaml_load_typed(schema=CampaignConfig, filename=str(filename),
                                 child_name=name, defaults=CampaignConfig())
    except Exception as e:  # noqa: BLE001
        raise CampaignError(f"{where}: {_explain(e)}") from None
    overrides = {}
    if families is not None:
        names_ = [f.name for f in config.families]
        unknown = [f for f in families if f not in names_]
        if unknown:
            raise CampaignError(f"{where}: --families: no family named "
                                f"{', '.join(repr(f) for f in unknown)} (has "
                                f"{', '.join(names_)})")
        if not families:
            raise CampaignError(f"{where}: --families: name at least one of "
                                f"{', '.join(names_)}")
        overrides["families"] = [f.name for f in config.families if f.name in families]
    if methods is not None:
        config.methods = list(methods)
        for f in config.families:
            f.methods = None
        overrides["methods"] = list(methods)
    if set_values:
        for f in config.families:
            f.set.update(set_values)
        overrides["set"] = dict(set_values)
    _validate(config, where if not overrides else f"{where} (with {overrides})")
    runs = []
    for i, family in enumerate(config.families):
        if families is not None and family.name not in families:
            continue
        runs += _family_runs(config, family, filename.resolve().parent,
                             f"{where}: families[{i}] ('{family.name}')")
    ids = [r.run_id for r in runs]
    if len(set(ids)) != len(ids):
        dup = next(r for r in ids if ids.count(r) > 1)
        raise CampaignError(f"{where}: two falls resolve to the same scenario ({dup}): "
                            "remove the duplicate axis values")
    return Campaign(name=name, file=str(filename), config=config, runs=runs,
                    overrides=overrides)


def _check(cond: bool, where: str, field: str, what: str) -> None:
    if not cond:
        raise CampaignError(f"{where}: field '{field}': {what}")


def _validate(c: CampaignConfig, where: str) -> None:
    _check(len(c.methods) > 0, where, "methods", "empty: name at least one method")
    for m in c.methods:
        _check(m in METHODS, where, "methods", f"'{m}' is not one of {', '.join(METHODS)}")
    _check(len(set(c.methods)) == len(c.methods), where, "methods", "a method is listed twice")
    _check(c.duration is None or (math.isfinite(c.duration) and c.duration > 0), where,
           "duration", "must be a positive number")
    _check(c.run_time_limit > 0, where, "run_time_limit", "must be > 0")
    _check(len(c.families) > 0, where, "families", "empty: a campaign needs a family")
    seen = set()
    for i, f in enumerate(c.families):
        fw = f"families[{i}]"
        _check(bool(f.name) and f.name.replace("_", "").isalnum(), where, f"{fw}.name",
               f"'{f.name}': a name of letters, digits and _")
        _check(f.name not in seen, where, f"{fw}.name", f"'{f.name}' is used twice")
        seen.add(f.name)
        _check(bool(f.scenario.file), where, f"{fw}.scenario.file", "missing")
        _check(f.samples >= 1, where, f"{fw}.samples", "must be >= 1")
        for m in f.methods or []:
            _check(m in METHODS, where, f"{fw}.methods", f"'{m}' is not one of {', '.join(METHODS)}")
        _check(f.methods is None or len(f.methods) > 0, where, f"{fw}.methods",
               "empty: name at least one method (or leave it out for the campaign's)")
        for axis, values in f.grid.items():
            _check(len(values) > 0, where, f"{fw}.grid.{axis}", "empty axis: give values")
            _check(axis not in f.random and axis not in f.set, where, f"{fw}.grid.{axis}",
                   "also given in random or set")
        for axis, spec in f.random.items():
            field = f"{fw}.random.{axis}"
            _check((spec.uniform is None) != (spec.choice is None), where, field,
                   "give exactly one of uniform: [low, high] and choice: [values]")
            if spec.uniform is not None:
                _check(len(spec.uniform) == 2 and spec.uniform[0] <= spec.uniform[1], where,
                       field + ".uniform", "needs [low, high] with low <= high")
            else:
                _check(len(spec.choice) > 0, where, field + ".choice", "empty axis: give values")
            _check(axis not in f.set, where, field, "also given in set")
        for kind, axes in (("set", f.set), ("grid", f.grid), ("random", f.random)):
            for axis in axes:
                _check(axis in PARAMETERS or "." in axis, where, f"{fw}.{kind}.{axis}",
                       f"unknown parameter '{axis}' (known: {', '.join(PARAMETERS)}, or a "
                       "scenario field path such as controller.control_period)")


def _draw(spec: RandomAxis, rng: np.random.Generator):
    if spec.uniform is not None:
        low, high = spec.uniform
        return float(rng.uniform(low, high))
    value = spec.choice[int(rng.integers(len(spec.choice)))]
    return value.item() if hasattr(value, "item") else value


def _round(value):
    # drawn floats rounded to 6 significant digits: short, stable YAML and column values
    return float(f"{value:.6g}") if isinstance(value, float) else value


def fall_points(family: FamilyConfig) -> list[dict]:
    """The parameter values of each fall of a family, in order."""
    grid_axes = list(family.grid)
    points = []
    for combo in itertools.product(*(family.grid[a] for a in grid_axes)):
        base = dict(family.set)
        base.update(zip(grid_axes, combo))
        if not family.random:
            points.append(base)
            continue
        for s in range(family.samples):
            # one generator per (seed, grid point, sample): a draw does not depend on how
            # many samples come before it
            rng = np.random.default_rng([family.seed, len(points), s])
            point = dict(base)
            for axis in sorted(family.random):
                point[axis] = _round(_draw(family.random[axis], rng))
            points.append(point)
    return points


def _absolute_model_paths(raw: dict, base_dir: Path) -> None:
    model = raw.get("model") or {}
    if model.get("file") and not str(model["file"]).startswith("package://"):
        model["file"] = str((base_dir / model["file"]).resolve())
    if model.get("package_xmls"):
        model["package_xmls"] = [str((base_dir / p).resolve()) for p in model["package_xmls"]]


def _family_runs(c: CampaignConfig, family: FamilyConfig, campaign_dir: Path,
                 where: str) -> list[RunSpec]:
    scenario_file = (campaign_dir / family.scenario.file).resolve()
    try:
        base = load_scenario(scenario_file, family.scenario.name)
    except ScenarioError as e:
        raise CampaignError(f"{where}: field 'scenario': {e}") from None
    raw_base = yaml_load(filename=str(scenario_file), private=True)[base.name] or {}
    _absolute_model_paths(raw_base, scenario_file.parent)
    runs = []
    for i, point in enumerate(fall_points(family)):
        raw = copy.deepcopy(raw_base)
        # the campaign's run settings first, the fall's values over them: a family's `set`
        # (or `sweep --set`) of stop_at_rest.* or recording.* is what its runs get
        if c.duration is not None:
            raw["duration"] = float(c.duration)
        raw.setdefault("stop_at_rest", {})["enabled"] = bool(c.stop_at_rest)
        raw.setdefault("recording", {})["enabled"] = False
        try:
            apply_parameters(raw, point, family.obstacle)
        except ValueError as e:
            raise CampaignError(f"{where}: {e}") from None
        name = f"{family.name}_{i:03d}"
        text = yaml_dump({name: raw})
        try:
            load_scenario(data=text)  # every run's scenario is valid before anything runs
        except ScenarioError as e:
            values = ", ".join(f"{k}={v}" for k, v in point.items())
            raise CampaignError(f"{where}: fall {i} ({values}): {e}") from None
        digest = hashlib.sha256(yaml_dump(raw).encode()).hexdigest()[:10]
        fall_id = f"{family.name}-{digest}"
        params = tuple(sorted(point.items()))
        for method in family.methods or c.methods:
            runs.append(RunSpec(run_id=f"{fall_id}-{method}", fall_id=fall_id,
                                family=family.name, sample=i, params=params, method=method,
                                scenario_name=name, scenario_yaml=text))
    return runs
