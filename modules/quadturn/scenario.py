"""Scenario files: the YAML schema (pydantic, unknown keys rejected), loading with a shared base and ``--set``.

A scenario is one mapping. Every field but ``duration`` has a default::

    description: "..."            # shown by `quadturn list`
    base: _paper_base.yaml        # optional: deep-merged under this file (this file wins; lists are replaced)
    duration: 60.0                # s, > 0 (required)
    seed: 0                       # seeds terrain kind "random" unless terrain.seed is given
    robot: {detector: dart, yaw0: 0.0, base_xyz: null, q0: null, stance_height: null,
            fall_height: 0.15, fall_angle: 0.8}
    terrain: {kind: flat}         # quadturn.plant.TerrainSpec fields; kind "paper" takes radius and direction
                                  # from fmus.ctrl.parameters (radius, turn_dir) unless given here
    steps: {communication: 0.001, plant: 0.001}   # s; plant <= communication, a whole divisor of it
    fmus:                         # FMI 2.0 CS FMUs stepped in this order; "ctrl" (the controller) always first
      ctrl: {path: null, parameters: {radius: 1.5, mode: 2}}   # path null: the built quadturn_ctrl.fmu
    auto_connect: true            # wire each unconnected ctrl input to the plant signal of the same name, and
                                  # ctrl.tau -> plant.tau unless plant.tau is driven by a listed connection
    connections: ["plant.rpy -> ctrl.rpy", "ctrl.tau -> plant.tau"]   # "SOURCE -> TARGET", whole vectors or
                                  # single elements (1-based, FMI style: "ctrl.q_ref[3]")
    outputs: {interval: 0.01, signals: [plant.pos, ctrl.K_imp, "ctrl.*"]}
    events:
      - {time: 20.0, target: ctrl.radius, action: set, value: 2.0}
      - {time: 30.0, target: ctrl.rpy[1], action: bias, value: 0.02}
      - {time: 40.0, target: plant, action: push, force: [0, 30, 0], duration: 0.2}

Relative FMU paths are resolved against the scenario file's folder, then the working directory. Errors are
:class:`ScenarioError` with the file, the dotted field path and what is expected; ``str()`` is one line.
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

CTRL = "ctrl"
"""Name of the controller FMU in ``fmus`` and in connection endpoints."""
PLANT = "plant"

DEFAULT_SIGNALS = (
    "plant.pos", "plant.rpy", "plant.vel", "plant.foot_pos", "plant.f_n", "plant.contact",
    "ctrl.theta_b", "ctrl.K_imp", "ctrl.delta", "ctrl.O_geo", "ctrl.foot_ref", "ctrl.m_shift", "ctrl.r_est",
    "ctrl.comp_stage", "ctrl.kappa", "ctrl.stride_delta", "ctrl.phase",
)
"""Recorded when ``outputs.signals`` is not given: what the metrics and the paper's figures need."""


class ScenarioError(ValueError):
    """A bad scenario: ``file``, dotted ``field`` path (may be empty) and ``message``; ``str()`` is one line."""

    def __init__(self, file: str | Path | None, field: str, message: str):
        self.file = str(file) if file is not None else "<scenario>"
        self.field = field
        self.message = " ".join(str(message).split())
        super().__init__(f"{self.file}: {field}: {self.message}" if field else f"{self.file}: {self.message}")


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=False, validate_default=True)


def _finite(v: float) -> float:
    if not math.isfinite(v):
        raise ValueError("must be a finite number")
    return v


class Robot(_Strict):
    """Plant options (see :class:`quadturn.plant.Plant`)."""

    detector: Literal["dart", "fcl", "bullet", "ode"] = "dart"
    yaw0: float = 0.0
    base_xyz: list[float] | None = Field(default=None, min_length=3, max_length=3)
    q0: list[float] | None = Field(default=None, min_length=12, max_length=12)
    stance_height: float | None = Field(default=None, gt=0)
    """Foot depth of the initial crouch (m); default the controller's ``stance_height`` parameter."""
    fall_height: float = Field(default=0.15, ge=0)
    fall_angle: float = Field(default=0.8, gt=0, le=math.pi)

    _fin = field_validator("yaw0", "fall_height", "fall_angle")(_finite)


class Steps(_Strict):
    """Fixed step sizes (s)."""

    communication: float = Field(default=0.001, gt=0, le=1.0)
    plant: float = Field(default=0.001, gt=0, le=0.01)

    @model_validator(mode="after")
    def _divides(self) -> Steps:
        ratio = self.communication / self.plant
        if self.plant > self.communication * (1 + 1e-12) or abs(ratio - round(ratio)) > 1e-9 * ratio:
            raise ValueError(f"plant step {self.plant} s must be <= the communication step {self.communication} s "
                             "and divide it a whole number of times")
        return self

    @property
    def substeps(self) -> int:
        return round(self.communication / self.plant)


class FmuConfig(_Strict):
    """One FMU: its file (``None`` for the controller: the built ``quadturn_ctrl.fmu``) and start parameters."""

    path: str | None = None
    parameters: dict[str, Any] = Field(default_factory=dict)


class Outputs(_Strict):
    """What the observer records, every ``interval`` s (a whole multiple of the communication step)."""

    interval: float = Field(default=0.01, gt=0)
    signals: list[str] = Field(default_factory=lambda: list(DEFAULT_SIGNALS), min_length=1)


class Event(_Strict):
    """A timed action, applied at the first communication point >= ``time``.

    ``set``/``bias`` a variable of an FMU (an input or a tunable parameter; a vector takes one value for all
    elements or a list); ``push`` applies ``force`` (N, world frame) at the trunk for ``duration`` s (target
    ``plant``)."""

    time: float = Field(ge=0)
    target: str
    action: Literal["set", "bias", "push"]
    value: Any = None
    force: list[float] | None = Field(default=None, min_length=3, max_length=3)
    duration: float | None = Field(default=None, ge=0)

    @model_validator(mode="after")
    def _shape(self) -> Event:
        if self.action == "push":
            if self.target != PLANT:
                raise ValueError(f"a push acts on the trunk: target must be 'plant', got {self.target!r}")
            if self.force is None or self.duration is None:
                raise ValueError("a push needs force: [fx, fy, fz] (N) and duration (s)")
            if self.value is not None:
                raise ValueError("a push takes force and duration, not value")
        else:
            if self.value is None:
                raise ValueError(f"action {self.action!r} needs a value")
            if self.force is not None or self.duration is not None:
                raise ValueError(f"action {self.action!r} takes a value, not force/duration")
        return self


class Scenario(_Strict):
    """A whole co-simulation run. ``name`` and ``file`` are filled in by :func:`load`."""

    description: str = ""
    duration: float = Field(gt=0, le=1e5)
    seed: int = Field(default=0, ge=0)
    robot: Robot = Field(default_factory=Robot)
    terrain: dict[str, Any] = Field(default_factory=lambda: {"kind": "flat"})
    steps: Steps = Field(default_factory=Steps)
    fmus: dict[str, FmuConfig] = Field(default_factory=lambda: {CTRL: FmuConfig()})
    auto_connect: bool = True
    connections: list[str] = Field(default_factory=list)
    outputs: Outputs = Field(default_factory=Outputs)
    events: list[Event] = Field(default_factory=list)
    name: str = Field(default="scenario", exclude=True)
    file: str | None = Field(default=None, exclude=True)

    _fin = field_validator("duration")(_finite)

    @field_validator("fmus")
    @classmethod
    def _ctrl_first(cls, v: dict[str, FmuConfig]) -> dict[str, FmuConfig]:
        for key in v:
            if not re.fullmatch(r"[A-Za-z_]\w*", key) or key == PLANT:
                raise ValueError(f"FMU name {key!r} must be an identifier other than 'plant'")
        return {CTRL: v.get(CTRL, FmuConfig()), **{k: c for k, c in v.items() if k != CTRL}}

    @property
    def n_steps(self) -> int:
        """Communication steps in ``duration`` (rounded to the nearest whole step)."""
        return max(1, round(self.duration / self.steps.communication))

    def ctrl_parameters(self) -> dict[str, Any]:
        return dict(self.fmus[CTRL].parameters)

    def fmu_path(self, name: str) -> Path | None:
        """The resolved FMU file of ``fmus.<name>`` (None: the default controller FMU)."""
        p = self.fmus[name].path
        if p is None:
            return None
        path = Path(p).expanduser()
        if not path.is_absolute() and self.file is not None:
            near = Path(self.file).parent / path
            if near.exists() or not path.exists():
                path = near
        return path


# ---------------------------------------------------------------------------------------------------- loading
def _loc(loc: tuple[Any, ...]) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out


def _pydantic_error(file: str | Path | None, err: ValidationError) -> ScenarioError:
    errors = err.errors(include_url=False)
    e = errors[0]
    loc = tuple(e["loc"])
    msg = e["msg"].removeprefix("Value error, ")
    if e["type"] == "missing":
        msg = "required field is missing"
    elif e["type"] == "extra_forbidden":
        parent = _loc(loc[:-1])
        msg = f"unknown key {loc[-1]!r}" + (f" in {parent}" if parent else "")
    elif "input" in e and e["type"] not in ("value_error",) and not isinstance(e["input"], dict | list):
        msg += f", got {e['input']!r}"
    extra = len(errors) - 1
    if extra:
        msg += f" (and {extra} more error{'s' if extra > 1 else ''})"
    return ScenarioError(file, _loc(loc), msg)


def _merge(base: dict[str, Any], top: dict[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for k, v in top.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def load_yaml_file(path: Path, missing: str = "file not found") -> Any:
    """Parse one YAML file; a missing file or invalid YAML raises :class:`ScenarioError` naming the file and line."""
    if not path.is_file():
        raise ScenarioError(path, "", missing if not path.exists() else "not a file")
    try:
        return yaml.safe_load(path.read_text())
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        problem = getattr(e, "problem", None) or str(e)
        raise ScenarioError(path, "", f"invalid YAML{where}: {problem}") from None
    except UnicodeDecodeError:
        raise ScenarioError(path, "", "invalid YAML: not UTF-8 text") from None


def read_yaml(path: Path, _seen: tuple[Path, ...] = ()) -> dict[str, Any]:
    """The raw mapping of a scenario file with its ``base`` chain merged in (``base`` removed)."""
    data = load_yaml_file(path)
    if data is None:
        raise ScenarioError(path, "", "empty file: expected a mapping with at least 'duration'")
    if not isinstance(data, dict):
        raise ScenarioError(path, "", f"expected a mapping at the top level, got {type(data).__name__}")
    base = data.pop("base", None)
    if base is None:
        return data
    if not isinstance(base, str):
        raise ScenarioError(path, "base", f"expected a file name, got {base!r}")
    base_path = (path.parent / base).resolve()
    if not base_path.is_file() and len(Path(base).parts) == 1 and (shipped_dir() / base).is_file():
        base_path = (shipped_dir() / base).resolve()
    if base_path in _seen:
        raise ScenarioError(path, "base", f"circular base chain through {base}")
    if not base_path.is_file():
        raise ScenarioError(path, "base", f"base file {base} not found next to the scenario")
    return _merge(read_yaml(base_path, (*_seen, path.resolve())), data)


_KEY = re.compile(r"([^.\[\]]+)|\[(\d+)\]")


def _path_parts(key: str) -> list[str | int]:
    parts: list[str | int] = []
    for chunk in key.split("."):
        if not chunk:
            raise ValueError("empty path element")
        pos = 0
        for m in _KEY.finditer(chunk):
            if m.start() != pos:
                raise ValueError(f"bad path element {chunk!r}")
            parts.append(m.group(1) if m.group(1) is not None else int(m.group(2)))
            pos = m.end()
        if pos != len(chunk):
            raise ValueError(f"bad path element {chunk!r}")
    return parts


def apply_override(data: dict[str, Any], assignment: str) -> None:
    """Apply one ``key=value`` (dotted path; ``events[0].time`` or ``events.0.time`` index lists; the value is
    parsed as a YAML scalar or flow collection) to the raw mapping, in place. Raises ValueError."""
    key, sep, text = assignment.partition("=")
    key = key.strip()
    if not sep or not key:
        raise ValueError(f"--set {assignment!r}: expected key=value")
    try:
        value = yaml.safe_load(text) if text.strip() else None
    except yaml.YAMLError:
        raise ValueError(f"--set {key}: cannot parse value {text!r} as YAML") from None
    parts = [int(p) if isinstance(p, str) and p.isdigit() else p for p in _path_parts(key)]
    node: Any = data
    for i, part in enumerate(parts):
        last = i == len(parts) - 1
        where = _loc(tuple(parts[: i + 1]))
        if isinstance(part, int):
            if not isinstance(node, list) or not -len(node) <= part < len(node):
                raise ValueError(f"--set {key}: {where} is not an existing list element")
            if last:
                node[part] = value
            else:
                node = node[part]
        else:
            if not isinstance(node, dict):
                raise ValueError(f"--set {key}: {_loc(tuple(parts[:i]))} is not a mapping")
            if last:
                node[part] = value
            else:
                if node.get(part) is None:
                    node[part] = {}
                node = node[part]


def from_dict(data: dict[str, Any], file: str | Path | None = None, name: str | None = None) -> Scenario:
    """Validate a raw mapping; raise :class:`ScenarioError`."""
    try:
        sc = Scenario.model_validate(data)
    except ValidationError as e:
        raise _pydantic_error(file, e) from None
    sc.file = str(file) if file is not None else None
    sc.name = name or (Path(file).stem if file is not None else "scenario")
    _check_values(sc)
    _fill_terrain(sc)
    _check_terrain(sc)
    _check_ctrl_parameters(sc)
    return sc


def load(path: str | Path, overrides: list[str] | tuple[str, ...] = ()) -> Scenario:
    """Read, merge the base, apply ``--set`` overrides, validate. Raises :class:`ScenarioError`."""
    path = Path(path)
    data = read_yaml(path)
    for assignment in overrides:
        try:
            apply_override(data, assignment)
        except ValueError as e:
            raise ScenarioError(path, assignment.partition("=")[0].strip(), str(e)) from None
    return from_dict(data, path, path.stem)


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def _check_value(file: str | None, field: str, v: Any) -> None:
    if isinstance(v, bool) or _is_number(v):
        return
    if isinstance(v, list) and v and all(_is_number(a) for a in v):
        return
    raise ScenarioError(file, field, f"expected a finite number, a boolean or a list of numbers, got {v!r}")


def _check_values(sc: Scenario) -> None:
    for name, cfg in sc.fmus.items():
        for key, v in cfg.parameters.items():
            _check_value(sc.file, f"fmus.{name}.parameters.{key}", v)
    for i, ev in enumerate(sc.events):
        if ev.value is not None:
            _check_value(sc.file, f"events[{i}].value", ev.value)
    ratio = sc.outputs.interval / sc.steps.communication
    if ratio < 1 - 1e-9 or abs(ratio - round(ratio)) > 1e-9 * ratio:
        raise ScenarioError(sc.file, "outputs.interval", f"{sc.outputs.interval} s must be a whole multiple of "
                            f"steps.communication ({sc.steps.communication} s)")
    if sc.steps.communication > sc.duration:
        raise ScenarioError(sc.file, "duration", f"{sc.duration} s is shorter than one communication step")


def _fill_terrain(sc: Scenario) -> None:
    t = sc.terrain
    p = sc.ctrl_parameters()
    if t.get("kind") == "paper":
        if "radius" not in t and isinstance(p.get("radius"), int | float):
            t["radius"] = float(p["radius"])
        if "direction" not in t and p.get("turn_dir") in (1, -1):
            t["direction"] = int(p["turn_dir"])
    if t.get("kind") == "random" and "seed" not in t:
        t["seed"] = sc.seed


def _check_terrain(sc: Scenario) -> None:
    from quadturn.plant import TerrainSpec

    try:
        TerrainSpec.from_dict(dict(sc.terrain))
    except ValueError as e:
        msg = str(e)
        m = re.match(r"terrain(\.\w+)?: (.*)", msg)
        field, text = (("terrain" + (m.group(1) or "")), m.group(2)) if m else ("terrain", msg)
        unknown = re.match(r"unknown field '(\w+)'", text)
        if unknown:
            field = f"terrain.{unknown.group(1)}"
        raise ScenarioError(sc.file, field, text) from None


def _check_ctrl_parameters(sc: Scenario) -> None:
    """Check the controller's parameters with its own rules (only for the default controller FMU)."""
    if sc.fmus[CTRL].path is not None:
        return
    from quadturn.controller import params

    values = {k: v for k, v in sc.ctrl_parameters().items()}
    try:
        params.validate(values)
    except ValueError as e:
        m = re.search(r"parameter '(\w+)'", str(e))
        field = f"fmus.ctrl.parameters.{m.group(1)}" if m else "fmus.ctrl.parameters"
        raise ScenarioError(sc.file, field, str(e)) from None


def shipped_dir() -> Path:
    """The shipped scenarios' folder (the checkout's ``scenarios/`` or the installed package's copy)."""
    from quadturn.resources import scenarios_dir

    return scenarios_dir()


def find(arg: str | Path, kind: str = "scenario") -> Path:
    """The file a command-line argument names: an existing path as given, else a shipped scenario (or, with
    ``kind="sweep"``, a shipped sweep) of that name, with or without ``.yaml``. Anything else is returned as given,
    so loading it reports the missing file."""
    path = Path(arg)
    if path.exists() or len(path.parts) != 1:
        return path
    folder = shipped_dir() / ("sweeps" if kind == "sweep" else "")
    for candidate in (folder / path.name, folder / f"{path.name}.yaml"):
        if candidate.is_file() and not candidate.name.startswith("_"):
            return candidate
    return path


def shipped() -> list[tuple[Path, str]]:
    """(path, description) of every shipped scenario (files starting with ``_`` are bases, not listed)."""
    out = []
    for path in sorted(shipped_dir().glob("*.yaml")):
        if path.name.startswith("_"):
            continue
        try:
            desc = load(path).description
        except ScenarioError as e:
            desc = f"(invalid: {e.message})"
        out.append((path, desc))
    return out


def shipped_sweeps() -> list[tuple[Path, str]]:
    """(path, description) of every shipped sweep file."""
    out = []
    for path in sorted((shipped_dir() / "sweeps").glob("*.yaml")):
        try:
            data = yaml.safe_load(path.read_text()) or {}
            desc = str(data.get("description", "")) if isinstance(data, dict) else ""
        except yaml.YAMLError:
            desc = "(invalid YAML)"
        out.append((path, desc))
    return out
