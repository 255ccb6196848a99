"""Scenario files: the YAML schema (pydantic, unknown keys rejected), loading with a shared base and ``--set``.

A scenario is one mapping. Every field but ``duration`` has a default::

    description: "..."            # shown by `quadturn list`
    base: _paper_base.yaml        # optional: deep-merged under this file (this file wins; lists are replaced)
    duration: 60.0                # s, > 0 (required)
    seed: 0                       # seeds terrain kind "random" unless terrain.seed is given
    robot: {detector: dart, crop: auto, yaw0: 0.0, base_xyz: null, q0: null, stance_height: null,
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
    sensors:                      # sensor models on connections into FMU inputs (default: exact signals)
      - {connection: ctrl.rpy, kind: noise, value: 0.001}   # also bias, random_walk, quantization, delay
    # robot.actuator: {no_load_speed: 21.0, lag: 0.002, delay: 0}   # motor model (default: ideal)
    relative:                     # values in the robot's own units, resolved when its description is loaded
      radius: 2.5                 # fmus.ctrl.parameters.radius = 2.5 L (L: body length, fore-to-hind hips)
      stride: 1.5                 # fmus.ctrl.parameters.stride = 1.5 x the robot's default stride
      terrain: {kind: random, max_height: 0.04, extent: 21, density: 0.36, seed: 3}
                                  # terrain: heights x stance height, lengths x L, density per L^2

``relative`` (:class:`Relative`) is resolved into the absolute fields before anything is checked: the run records
(summary, report, checkpoints) and :func:`from_dict` reads back only the absolute values. A field given both ways
(``relative.radius`` and ``fmus.ctrl.parameters.radius``, ``relative.terrain`` and ``terrain``, also when one comes
from a base file) is an error: a scenario meant for any robot (``robot_turn.yaml``) sets neither absolutely.

Relative FMU paths are resolved against the scenario file's folder, then the working directory. Errors are
:class:`ScenarioError` with the file, the dotted field path and what is expected; ``str()`` is one line.

Every number is checked before the run: floats finite (no ``.nan``/``.inf``) and in range, no bool or string where
a number is meant, step sizes >= 1 µs, and the recording (rows x columns x 8 bytes) at most
:data:`MAX_RECORDING_BYTES`. YAML that is valid but surely wrong is refused too: a key given twice in one mapping,
nesting deeper than :data:`MAX_DEPTH`, aliases expanding beyond :data:`MAX_YAML_NODES` values, a file over
:data:`MAX_YAML_BYTES`, a ``--set`` key over :data:`MAX_KEY_LENGTH` characters. An event after the end of the run
is a warning (it is never applied), not an error: ``--set duration=...`` may shorten a scenario on purpose.
"""

from __future__ import annotations

import functools
import math
import os
import re
from pathlib import Path
from typing import Any, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, PrivateAttr, ValidationError, field_validator, model_validator

import quadturn
from quadturn.files import FileProblem, check_regular, read_text

CTRL = "ctrl"
"""Name of the controller FMU in ``fmus`` and in connection endpoints."""
PLANT = "plant"

DEFAULT_SIGNALS = (
    "plant.pos", "plant.rpy", "plant.vel", "plant.foot_pos", "plant.f_n", "plant.contact", "plant.slip", "plant.dq",
    "plant.tau",
    "ctrl.theta_b", "ctrl.K_imp", "ctrl.delta", "ctrl.O_geo", "ctrl.foot_ref", "ctrl.m_shift", "ctrl.r_est",
    "ctrl.comp_stage", "ctrl.kappa", "ctrl.stride_delta", "ctrl.phase",
)
"""Recorded when ``outputs.signals`` is not given: what the metrics and the paper's figures need."""
MAX_DURATION = 1e5
"""Longest run (s); no interval or event time may exceed it either."""
MAX_RECORDING_BYTES = 2 * 2**30
"""Largest recording a run may allocate (its rows x columns float64 array)."""
MAX_DEPTH = 20
"""Deepest nesting of mappings and lists accepted in a YAML file or ``--set`` value."""
MAX_SENSOR_DELAY = 1000
"""Longest sensor delay (communication steps)."""
SENSOR_BOUNDS = {"noise": (0.0, 1e4), "random_walk": (0.0, 1e4), "bias": (0.0, 1e6), "quantization": (1e-12, 1e4)}
"""Magnitudes a sensor model's figure may have besides 0, in the signal's unit (N, m, rad...): a quantum below
1e-12 rounds nothing and divides a reading to infinity as it nears 1e-308; a sigma of 1e4 already drowns any
signal a quadruped has."""
MAX_MESSAGE = 400
"""Characters of an error message kept (a huge value in the input is cut)."""
MAX_YAML_BYTES = 2**20
"""Largest scenario or sweep file read (PyYAML parses about 0.3 MB/s: a larger file would take seconds)."""
MAX_YAML_NODES = 100_000
"""Most values (scalars, lists, mappings) a YAML document may hold once its aliases are expanded (a "billion
laughs" document of a few hundred bytes expands to 10^9)."""
MAX_KEY_LENGTH = 1000
"""Longest ``--set`` key (characters); its dotted parts are at most :data:`MAX_DEPTH`."""


def _printable(text: str) -> str:
    """``text`` with every non-printable character (a newline, a control character) as its escape."""
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


class ScenarioError(ValueError):
    """A bad scenario: ``file``, dotted ``field`` path (may be empty) and ``message``; ``str()`` is one line."""

    def __init__(self, file: str | Path | None, field: str, message: str):
        self.file = str(file) if file is not None else "<scenario>"
        self.field = field if len(field) <= MAX_MESSAGE // 2 else field[: MAX_MESSAGE // 2] + "…"
        text = _printable(" ".join(str(message).split()))
        self.message = text if len(text) <= MAX_MESSAGE else text[:MAX_MESSAGE] + "…"
        where = _printable(self.file) + (f": {_printable(self.field)}" if field else "")
        super().__init__(f"{where}: {self.message}")


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False, validate_default=True,
                              use_attribute_docstrings=quadturn.FIELD_DOCSTRINGS)


def _file_name(text: str) -> str:
    """``text`` if the system can take it as a path (no NUL byte, no over-long name), else ValueError."""
    if "\0" in text:
        raise ValueError("expected a file name, got one with a NUL byte")
    if len(os.fsencode(text)) > 4095 or any(len(os.fsencode(part)) > 255 for part in Path(text).parts):
        raise ValueError("expected a file name, got one too long for the file system")
    return text


MAX_ACTUATOR_DELAY = 50
"""Longest actuator delay (plant steps)."""
MIN_NO_LOAD_SPEED, MAX_NO_LOAD_SPEED = 0.01, 1e5
"""No-load speeds (rad/s) a motor model may have: below 0.01 rad/s a joint cannot move, above 1e5 it is ideal."""


class Actuator(_Strict):
    """Motor model between the commanded and the applied joint torque (see :class:`quadturn.plant.Plant`); every
    field's default is the ideal motor of today's plant (torque = command, saturated at the URDF effort limit)."""

    no_load_speed: float | list[float] | None = None
    """Torque-speed line (back-EMF), rad/s: one value, three (abd, hip_pitch, knee of every leg) or twelve. While
    the torque drives the joint (tau dq > 0) it is bounded by tau_max (1 - |dq| / no_load_speed)."""
    lag: float = Field(default=0.0, ge=0, le=1.0)
    """Time constant of a first-order lag on the commanded torque (s); 0: none, else at least 1 µs (the shortest
    plant step)."""
    delay: int = Field(default=0, ge=0, le=MAX_ACTUATOR_DELAY)
    """Dead time on the commanded torque (whole plant steps); 0: none."""

    @field_validator("no_load_speed")
    @classmethod
    def _speeds(cls, v: float | list[float] | None) -> float | list[float] | None:
        vals = v if isinstance(v, list) else [] if v is None else [v]
        if isinstance(v, list) and len(v) not in (3, 12):
            raise ValueError(f"expected one value, 3 (abd, hip_pitch, knee) or 12, got {len(v)}")
        if any(not (isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)
                    and MIN_NO_LOAD_SPEED <= x <= MAX_NO_LOAD_SPEED) for x in vals):
            raise ValueError(f"no-load speeds must be > 0 rad/s, in [{MIN_NO_LOAD_SPEED:g}, {MAX_NO_LOAD_SPEED:g}], "
                             f"got {v!r}")
        return v

    @field_validator("lag")
    @classmethod
    def _lag(cls, v: float) -> float:
        if 0 < v < 1e-6:
            raise ValueError(f"a lag is 0 (none) or at least 1e-06 s (the shortest plant step), got {v!r}")
        return v

    @property
    def active(self) -> bool:
        return self.no_load_speed is not None or self.lag > 0 or self.delay > 0


SENSOR_KINDS = ("noise", "bias", "random_walk", "quantization", "delay")


class SensorModel(_Strict):
    """A sensor model on a connection into an FMU input, named by its target (``ctrl.rpy``, ``ctrl.q[3]``).

    ``value`` is one number for every element or a list, per ``kind``: ``noise`` white Gaussian noise of standard
    deviation value (unit of the signal); ``bias`` a constant offset; ``random_walk`` a drifting offset whose
    standard deviation grows as value·sqrt(t) (unit/sqrt(s)); ``quantization`` rounding to multiples of value;
    ``delay`` the source's value from value whole communication steps before. Seeded by the scenario's ``seed``."""

    connection: str
    """The connection's target, an FMU input or one element (``ctrl.rpy``, ``ctrl.q[3]``)."""
    kind: Literal["noise", "bias", "random_walk", "quantization", "delay"]
    """The model: noise, bias, random_walk, quantization or delay (see the class description)."""
    value: float | list[float]
    """The model's figure, one for every element or a list (unit of the signal; delay: communication steps)."""
    note: str = ""
    """Where the figure comes from (a datasheet, a paper)."""


def _or_boolean(schema: dict[str, Any]) -> None:
    """A field of words that YAML's booleans also give (:meth:`Robot._crop_word`), in the JSON Schema."""
    words = {"type": "string", "enum": schema.pop("enum")}
    schema.pop("type", None)
    schema["anyOf"] = [words, {"type": "boolean"}]


def _or_false(schema: dict[str, Any]) -> None:
    """A field of words whose ``off`` YAML also reads as false (:meth:`Robot._joint_friction_word`), in the JSON
    Schema."""
    words = {"type": "string", "enum": schema.pop("enum")}
    schema.pop("type", None)
    schema["anyOf"] = [words, {"type": "boolean", "const": False}]


class Robot(_Strict):
    """The robot and the plant's options (see :class:`quadturn.plant.Plant`)."""

    model: str = "hunter"
    """A robot name (:func:`quadturn.models.names`) or a URDF file (relative to the scenario's folder)."""
    packages: dict[str, str] = Field(default_factory=dict)
    """Roots of the URDF's package:// URIs: package name -> folder (relative to the scenario's folder)."""
    legs: dict[Literal["LF", "RF", "LH", "RH"], list[str]] | None = None
    """Optional: the file's joint names of a leg (abduction, hip, knee), where the structure is ambiguous."""
    collision: Literal["all", "feet_and_trunk", "primitives"] = "all"
    """The file's collision shapes the plant keeps: all, the feet's and the trunk's only (faster with mesh legs), or
    the description's foot spheres and trunk box instead (fastest with mesh feet)."""
    joint_friction: Literal["file", "off", "torque"] = Field(default="file", json_schema_extra=_or_false)
    """The file's joint Coulomb friction (URDF ``<dynamics friction>``): file = as DART solves it, a constraint row
    per moving joint in the contact LCP (exact sticking; slow under NSGS, e.g. go1's 0.2 N m); off = none; torque =
    the same friction as a smooth joint torque -tau_c tanh(dq / w_s) applied by the plant, w_s = 0.1 rad/s
    (:data:`quadturn.plant.plant.FRICTION_WIDTH`), as cheap as off. A robot whose file gives none runs the same
    with each. YAML's false means off."""
    detector: Literal["dart", "fcl", "bullet", "ode"] = "dart"
    """DART's collision detector."""
    crop: Literal["auto", "on", "off"] = Field(default="auto", json_schema_extra=_or_boolean)
    """Keep in the collision group only the terrain boxes within the robot's reach (a step's cost independent of
    the field's size; :meth:`quadturn.plant.Plant._setup_crop`): auto = with the ``dart`` detector only (the same
    bytes as with every box), on = with any detector (with fcl, bullet and ode the contacts come in another order:
    docs/background/performance.md gives the differences measured), off = every box, every step. YAML's true and
    false mean on and off."""
    yaw0: float = 0.0
    """Initial heading (rad); roll and pitch start at 0."""
    base_xyz: list[float] | None = Field(default=None, min_length=3, max_length=3)
    """Initial trunk origin (m); null: x = y = 0 and z such that the lowest foot just touches the terrain."""
    q0: list[float] | None = Field(default=None, min_length=12, max_length=12)
    """Initial joint angles (rad, leg-major LF, RF, LH, RH; abduction, hip, knee); null: the crouch of
    ``stance_height``."""
    stance_height: float | None = Field(default=None, gt=0)
    """Foot depth of the initial crouch (m); default the controller's ``stance_height`` parameter."""
    fall_height: float = Field(default=0.15, ge=0)
    """The run is a fall once the trunk origin's height is below this (m)."""
    fall_angle: float = Field(default=0.8, gt=0, le=math.pi)
    """The run is a fall once |roll| or |pitch| exceeds this (rad)."""
    actuator: Actuator = Field(default_factory=Actuator)
    """Motor model between the commanded and the applied torque (default: ideal)."""

    @field_validator("crop", mode="before")
    @classmethod
    def _crop_word(cls, v: Any) -> Any:
        """YAML 1.1 reads ``on``/``off`` (and ``true``/``false``) as booleans."""
        return {True: "on", False: "off"}.get(v, v) if isinstance(v, bool) else v

    @field_validator("joint_friction", mode="before")
    @classmethod
    def _joint_friction_word(cls, v: Any) -> Any:
        """YAML 1.1 reads ``off`` (and ``false``) as false."""
        return "off" if v is False else v

    @property
    def crop_flag(self) -> bool | None:
        """``crop`` as :class:`quadturn.plant.Plant` takes it (None: auto)."""
        return {"auto": None, "on": True, "off": False}[self.crop]


RELATIVE_LENGTHS = ("radius", "bump_length", "bump_width", "bump_run", "extent", "min_size", "max_size",
                    "clear_radius", "ground_size")
"""Terrain fields that ``relative.terrain`` gives in body lengths L."""
RELATIVE_HEIGHTS = ("max_height", "bump_height")
"""Terrain fields that ``relative.terrain`` gives as fractions of the stance height (``bump_height``: the paper
kind's tallest bump, which sets ``bump_scale``)."""
RELATIVE_OPTIONAL = ("clear_radius", "density")
"""Scaled terrain fields that may be 0."""


class Relative(_Strict):
    """Values in the robot's own units, each turned into its absolute field when the robot is loaded
    (:func:`resolve_relative`). L is the robot's body length (fore-to-hind hip distance,
    ``RobotDescription.body_length``); the stance height and the default stride are its controller's
    (``fmus.ctrl.parameters.stance_height`` if the scenario gives it, else the robot's default, as
    ``quadturn robot show`` prints)."""

    radius: float | None = Field(default=None, gt=0, le=1e4)
    """``fmus.ctrl.parameters.radius`` in body lengths L."""
    stride: float | None = Field(default=None, ge=0, le=100)
    """``fmus.ctrl.parameters.stride`` as a multiple of the robot's default stride."""
    terrain: dict[str, Any] | None = None
    """``terrain`` in robot units: ``max_height`` (random) and ``bump_height`` (paper: the tallest bump, the
    others in the paper's proportions) in stance heights, ``density`` in boxes per L², every length (extent,
    min_size, max_size, clear_radius, radius, bump_length, bump_width, bump_run, ground_size) in L; every other
    field (kind, seed, friction, first_angle, bump_steps...) as in ``terrain``, and a field not given keeps its
    default in m."""


class Steps(_Strict):
    """Fixed step sizes (s)."""

    communication: float = Field(default=0.001, ge=1e-6, le=1.0)
    """Communication step: the FMUs' doStep and the signal exchange (s)."""
    plant: float = Field(default=0.001, ge=1e-6, le=0.01)
    """Physics step of the plant (s); a whole divisor of the communication step."""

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
    """The .fmu file (relative to the scenario's folder, then the working directory); null for the controller:
    the built one."""
    parameters: dict[str, Any] = Field(default_factory=dict)
    """Start values of the FMU's parameters by name (the controller's: ``quadturn fmu info``)."""

    _path = field_validator("path")(lambda v: v if v is None else _file_name(v))


class Outputs(_Strict):
    """What the observer records, every ``interval`` s (a whole multiple of the communication step)."""

    interval: float = Field(default=0.01, gt=0, le=MAX_DURATION)
    """Recording interval (s), a whole multiple of the communication step."""
    signals: list[str] = Field(default_factory=lambda: list(DEFAULT_SIGNALS), min_length=1)
    """Signals recorded: ``plant.NAME``, ``FMU.VARIABLE`` or ``FMU.*``; default what the metrics and figures need."""
    replay_rate: float = Field(default=30.0, ge=0, le=1000)
    """Frames per second of simulated time of the report's 3D replay (``replay.npz``; 0: none)."""


class Event(_Strict):
    """A timed action, applied at the first communication point >= ``time`` (one at or after the end of the run
    is never applied: a warning).

    ``set``/``bias`` a variable of an FMU (an input or a tunable parameter; a vector takes one value for all
    elements or a list); ``push`` applies ``force`` (N, world frame) at the trunk for ``duration`` s (target
    ``plant``)."""

    time: float = Field(ge=0, le=MAX_DURATION)
    """When (s): applied at the first communication point at or after it."""
    target: str
    """``FMU.VARIABLE`` (an input or a tunable parameter; ``name[i]`` one element) or ``plant`` for a push."""
    action: Literal["set", "bias", "push"]
    """``set`` a value, ``bias`` add to it, ``push`` the trunk."""
    value: Any = None
    """``set``/``bias``: one value for all elements or a list."""
    force: list[float] | None = Field(default=None, min_length=3, max_length=3)
    """``push``: force at the trunk (N, world frame)."""
    duration: float | None = Field(default=None, ge=0)
    """``push``: how long it acts (s)."""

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
    """One line shown by ``quadturn list`` and in the report."""
    duration: float = Field(gt=0, le=MAX_DURATION)
    """Simulated time (s); required (here or in the base)."""
    seed: int = Field(default=0, ge=0)
    """Seeds what is random in the run (random terrain unless ``terrain.seed``, sensor models)."""
    robot: Robot = Field(default_factory=Robot)
    """The robot and the plant's options."""
    terrain: dict[str, Any] = Field(default_factory=lambda: {"kind": "flat"})
    """The ground (fields of ``quadturn.plant.TerrainSpec``)."""
    steps: Steps = Field(default_factory=Steps)
    """Fixed step sizes."""
    fmus: dict[str, FmuConfig] = Field(default_factory=lambda: {CTRL: FmuConfig()})
    """FMUs stepped in this order, ``ctrl`` (the controller) always first."""
    auto_connect: bool = True
    """Wire each unconnected controller input to the plant signal of the same name, and ``ctrl.tau -> plant.tau``."""
    connections: list[str] = Field(default_factory=list)
    """``SOURCE -> TARGET`` connections, whole vectors or single elements (1-based: ``ctrl.q_ref[3]``)."""
    outputs: Outputs = Field(default_factory=Outputs)
    """What is recorded, and how often."""
    events: list[Event] = Field(default_factory=list)
    """Timed actions: set or bias a variable, push the trunk."""
    sensors: list[SensorModel] = Field(default_factory=list)
    """Sensor models on connections into FMU inputs (default: exact signals)."""
    relative: Relative | None = Field(default=None, exclude=True)
    """Values in the robot's units (radius and stride of the controller, the terrain), resolved into the absolute
    fields when the robot is loaded; the run records only the absolute values."""
    name: str = Field(default="scenario", exclude=True)
    file: str | None = Field(default=None, exclude=True)
    _from_relative: dict[str, str] = PrivateAttr(default_factory=dict)
    """Absolute field path -> the ``relative`` path it was resolved from (errors name what the user wrote)."""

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

    @property
    def n_rows(self) -> int:
        """Rows the observer records: one every ``outputs.interval`` over the run."""
        decim = round(self.outputs.interval / self.steps.communication)
        return (self.n_steps + decim - 1) // decim

    def ctrl_parameters(self) -> dict[str, Any]:
        return dict(self.fmus[CTRL].parameters)

    def robot_description(self):
        """The :class:`~quadturn.robot.RobotDescription` of ``robot.model``; ScenarioError naming robot.model."""
        from quadturn import models
        from quadturn.robot import RobotError

        r = self.robot
        try:
            return models.resolve(r.model, r.packages, r.legs, Path(self.file).parent if self.file else None)
        except RobotError as e:
            raise ScenarioError(self.file, "robot.model", str(e)) from None

    def robot_or_default(self):
        """:meth:`robot_description`, None for the default robot (its FMU and plant need no description)."""
        from quadturn import models

        return None if self.robot.model == models.DEFAULT and not self.robot.legs else self.robot_description()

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


def _expanded_size(root: yaml.Node, limit: int) -> None:
    """Refuse a composed document whose values, with every alias expanded (a merge key ``<<`` included), would
    number more than ``limit``, or that refers to itself; ``yaml.constructor.ConstructorError``. Linear in the
    document: each node's expanded size is counted once."""
    sizes: dict[int, int] = {}
    open_: set[int] = set()
    stack: list[tuple[yaml.Node, bool]] = [(root, False)]
    while stack:
        node, done = stack.pop()
        key = id(node)
        kids = ([] if isinstance(node, yaml.ScalarNode) else node.value if isinstance(node, yaml.SequenceNode)
                else [n for pair in node.value for n in pair])
        if done:
            open_.discard(key)
            sizes[key] = 1 + sum(sizes[id(k)] for k in kids)
            if sizes[key] > limit:
                raise yaml.constructor.ConstructorError(
                    None, None, f"its aliases expand to more than {limit} values (anchors used as a "
                    "\"billion laughs\" bomb?)", node.start_mark)
        elif key in open_:
            raise yaml.constructor.ConstructorError(None, None, "an alias refers to a value that holds it",
                                                    node.start_mark)
        elif key not in sizes:
            open_.add(key)
            stack.append((node, True))
            stack += [(k, False) for k in kids if id(k) not in sizes]


class UniqueKeyLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` that refuses a key given twice in one mapping (plain YAML keeps the last silently) and
    a document whose aliases expand beyond :data:`MAX_YAML_NODES` values (counted before anything is built)."""

    def construct_document(self, node: yaml.Node) -> Any:
        _expanded_size(node, MAX_YAML_NODES)
        return super().construct_document(node)

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        seen: dict[Any, int] = {}
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":
                continue
            key = self.construct_object(key_node, deep=True)
            try:
                first = seen.get(key)
            except TypeError:  # unhashable: the SafeLoader says so below
                continue
            if first is not None:
                raise yaml.constructor.ConstructorError(
                    None, None, f"duplicate key {key!r} (first given at line {first + 1})", key_node.start_mark)
            seen[key] = key_node.start_mark.line
        return super().construct_mapping(node, deep)


def _check_tree(data: Any) -> None:
    """Refuse nesting deeper than :data:`MAX_DEPTH` and strings that are not Unicode text (an unpaired surrogate
    from a ``"\\ud800"`` escape); ValueError. Without recursion."""
    stack = [(data, 0)]
    while stack:
        node, d = stack.pop()
        if isinstance(node, str):
            try:
                node.encode()
            except UnicodeEncodeError:
                raise ValueError(f"invalid YAML: the string {node!r} holds an unpaired surrogate") from None
        elif isinstance(node, dict | list):
            if d >= MAX_DEPTH:
                raise ValueError(f"invalid YAML: nested more than {MAX_DEPTH} levels deep")
            stack += [(v, d + 1) for v in (node.values() if isinstance(node, dict) else node)]
            if isinstance(node, dict):
                stack += [(k, d + 1) for k in node]


def _unshared(node: Any) -> Any:
    """``node`` with every mapping and list its own (an alias gives the same object twice: an override of one
    place must not change the other). Depth is bounded by :func:`_check_tree`."""
    if isinstance(node, dict):
        return {k: _unshared(v) for k, v in node.items()}
    if isinstance(node, list):
        return [_unshared(v) for v in node]
    return node


def parse_yaml(text: str) -> Any:
    """Parse YAML like ``yaml.safe_load``, refusing duplicate keys, aliases expanding beyond
    :data:`MAX_YAML_NODES` values, nesting deeper than :data:`MAX_DEPTH` and strings that are not text; raises
    ValueError ``invalid YAML [at line L, column C]: problem``."""
    try:
        data = yaml.load(text, Loader=UniqueKeyLoader)
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        problem = getattr(e, "problem", None) or str(e)
        raise ValueError(f"invalid YAML{where}: {problem}") from None
    except RecursionError:
        raise ValueError(f"invalid YAML: nested more than {MAX_DEPTH} levels deep") from None
    except ValueError as e:  # a scalar Python cannot convert (an integer of more than 4300 digits)
        raise ValueError(f"invalid YAML: {e}") from None
    _check_tree(data)
    return _unshared(data)


def load_yaml_file(path: Path, missing: str = "file not found") -> Any:
    """Parse one YAML file (:func:`parse_yaml`) of at most :data:`MAX_YAML_BYTES`; a missing, special (a FIFO, a
    device, a folder), unreadable or too large file or invalid YAML raises :class:`ScenarioError` naming the file
    and line."""
    try:
        text = read_text(path, MAX_YAML_BYTES, missing)
    except FileProblem as e:
        problem = str(e)
        raise ScenarioError(path, "", f"invalid YAML: {problem}" if problem.startswith("not UTF-8") else problem) \
            from None
    try:
        return parse_yaml(text)
    except ValueError as e:
        raise ScenarioError(path, "", str(e)) from None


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
    try:
        base_path = (path.parent / _file_name(base)).resolve()
    except ValueError as e:
        raise ScenarioError(path, "base", str(e)) from None
    if not base_path.exists() and len(Path(base).parts) == 1 and (shipped_dir() / base).is_file():
        base_path = (shipped_dir() / base).resolve()
    if base_path in _seen:
        raise ScenarioError(path, "base", f"circular base chain through {base}")
    try:
        check_regular(base_path, missing="")
    except FileProblem as e:
        raise ScenarioError(path, "base", f"base file {base}: {e}" if str(e) else f"base file {base} not found next "
                            "to the scenario nor among the shipped scenarios") from None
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
        raise ValueError(f"--set {assignment[:MAX_KEY_LENGTH]!r}: expected key=value")
    if len(key) > MAX_KEY_LENGTH:
        raise ValueError(f"--set: a key of {len(key)} characters, over the {MAX_KEY_LENGTH} limit")
    if key.count(".") + key.count("[") >= MAX_DEPTH:
        raise ValueError(f"--set: a key of more than {MAX_DEPTH} parts (dots and [i] indices), expected a "
                         "field's dotted path")
    try:
        value = parse_yaml(text) if text.strip() else None
    except ValueError as e:
        shown = repr(text) if len(text) <= 80 else repr(text[:60]) + f"… ({len(text)} characters)"
        raise ValueError(f"--set {key}: cannot parse value {shown}: {e}") from None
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
    resolve_relative(sc, "terrain" in data)
    check_recording(sc)
    _check_ctrl_parameters(sc)
    _check_terrain(sc, _fill_terrain(sc))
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
    """A finite int or float (a bool is not a number; an int too large for a float is not finite)."""
    if not isinstance(v, int | float) or isinstance(v, bool):
        return False
    try:
        return math.isfinite(v)
    except OverflowError:
        return False


def _check_value(file: str | None, field: str, v: Any, text: bool = False) -> None:
    """A number, a boolean or a list of numbers; with ``text`` (FMU parameters: String and Binary variables,
    checked against the variable's type before the run) also a string or a list of strings."""
    if isinstance(v, bool) or _is_number(v) or (text and isinstance(v, str)):
        return
    if isinstance(v, list) and v and (all(_is_number(a) for a in v) or text and all(isinstance(a, str) for a in v)):
        return
    what = ", a string or a list of strings" if text else ""
    raise ScenarioError(file, field, f"expected a finite number, a boolean or a list of numbers{what}, got {v!r}")


def _check_values(sc: Scenario) -> None:
    for name, cfg in sc.fmus.items():
        for key, v in cfg.parameters.items():
            _check_value(sc.file, f"fmus.{name}.parameters.{key}", v, text=name != CTRL)  # ctrl: numbers only
    for i, ev in enumerate(sc.events):
        if ev.value is not None:
            _check_value(sc.file, f"events[{i}].value", ev.value)
    for i, m in enumerate(sc.sensors):
        _check_sensor(sc.file, f"sensors[{i}].value", m)
    ratio = sc.outputs.interval / sc.steps.communication
    if ratio < 1 - 1e-9 or abs(ratio - round(ratio)) > 1e-9 * ratio:
        raise ScenarioError(sc.file, "outputs.interval", f"{sc.outputs.interval} s must be a whole multiple of "
                            f"steps.communication ({sc.steps.communication} s)")
    if sc.steps.communication > sc.duration:
        raise ScenarioError(sc.file, "duration", f"{sc.duration} s is shorter than one communication step")


def resolve_relative(sc: Scenario, terrain_given: bool) -> None:
    """Turn ``sc.relative`` into absolute fields, in place (see :class:`Relative`): ``radius`` x L, ``stride`` x
    the robot's default stride, ``terrain`` through :func:`relative_terrain`; ``sc.relative`` becomes None.
    ``terrain_given``: the scenario's mapping (its base merged) has ``terrain``. ScenarioError for a field given
    both ways or a bad value."""
    rel = sc.relative
    if rel is None:
        return
    given = sc.ctrl_parameters()
    for key in ("radius", "stride"):
        if getattr(rel, key) is not None and key in given:
            raise ScenarioError(sc.file, f"relative.{key}", f"given with fmus.ctrl.parameters.{key} = "
                                f"{given[key]!r} (perhaps from a base file): give one of the two")
    if rel.terrain is not None and terrain_given:
        raise ScenarioError(sc.file, "relative.terrain", "given with terrain (perhaps from a base file): give one "
                            "of the two")
    from quadturn.controller.variables import parameters

    robot = sc.robot_description()
    defaults = {v.name: v.start for v in parameters(robot)}
    length = robot.body_length
    p = sc.fmus[CTRL].parameters
    if rel.radius is not None:
        p["radius"] = rel.radius * length
        sc._from_relative["fmus.ctrl.parameters.radius"] = "relative.radius"
    if rel.stride is not None:
        p["stride"] = rel.stride * defaults["stride"]
        sc._from_relative["fmus.ctrl.parameters.stride"] = "relative.stride"
    if rel.terrain is not None:
        stance = given.get("stance_height")
        stance = stance if _is_number(stance) and stance > 0 else defaults["stance_height"]
        sc.terrain = relative_terrain(sc.file, rel.terrain, length, stance)
        sc._from_relative.update({f"terrain.{k}": f"relative.terrain.{k}" for k in rel.terrain})
        sc._from_relative["terrain"] = "relative.terrain"
        if "bump_height" in rel.terrain:
            sc._from_relative["terrain.bump_scale"] = "relative.terrain.bump_height"
    sc.relative = None


def relative_terrain(file: str | None, t: Any, length: float, stance: float) -> dict[str, Any]:
    """The terrain mapping (m) of ``t`` given in robot units (:attr:`Relative.terrain`): body length ``length``
    (m), stance height ``stance`` (m). ScenarioError naming ``relative.terrain.<field>``."""
    from quadturn.plant.terrain import PAPER_BUMP_HEIGHTS

    if not isinstance(t, dict):
        raise ScenarioError(file, "relative.terrain", f"expected a mapping of terrain fields, got {t!r}")
    out: dict[str, Any] = {}
    for key, v in t.items():
        fld = f"relative.terrain.{key}"
        if key in (*RELATIVE_LENGTHS, *RELATIVE_HEIGHTS, "density"):
            unit = ("body lengths L" if key in RELATIVE_LENGTHS else "boxes per L²" if key == "density"
                    else "stance heights")
            low = 0 if key in RELATIVE_OPTIONAL else None
            if not _is_number(v) or (v < 0 if low == 0 else v <= 0):
                raise ScenarioError(file, fld, f"expected a number {'>=' if low == 0 else '>'} 0 ({unit}), "
                                    f"got {v!r}")
        if key in RELATIVE_LENGTHS:
            out[key] = v * length
        elif key == "max_height":
            out[key] = v * stance
        elif key == "density":
            out[key] = v / length**2
        elif key == "bump_height":
            if t.get("kind") != "paper":
                raise ScenarioError(file, fld, "is the paper kind's tallest bump (in stance heights); random "
                                    "boxes take max_height")
            if "bump_scale" in t:
                raise ScenarioError(file, fld, "given with relative.terrain.bump_scale: give one of the two")
            out["bump_scale"] = v * stance / max(PAPER_BUMP_HEIGHTS)
        else:
            out[key] = v
    return out


def _check_sensor(file: str | None, field: str, m: SensorModel) -> None:
    vals = m.value if isinstance(m.value, list) else [m.value]
    if not vals or not all(_is_number(v) for v in vals):
        raise ScenarioError(file, field, f"expected a finite number or a list of them, got {m.value!r}")
    if m.kind == "delay" and not all(v == round(v) and 0 <= v <= MAX_SENSOR_DELAY for v in vals):
        raise ScenarioError(file, field, f"a delay is a whole number of communication steps in "
                            f"0..{MAX_SENSOR_DELAY}, got {m.value!r}")
    if m.kind in ("noise", "random_walk", "quantization") and any(v < 0 for v in vals):
        raise ScenarioError(file, field, f"a {m.kind} figure must be >= 0, got {m.value!r}")
    lo, hi = SENSOR_BOUNDS.get(m.kind, (0.0, math.inf))
    bad = next((v for v in vals if v != 0 and not lo <= abs(v) <= hi), None)
    if bad is not None:
        span = f"at most {hi:g}" if lo == 0 else f"in [{lo:g}, {hi:g}]"
        raise ScenarioError(file, field, f"a {m.kind} of {bad!r} means nothing: expected 0 (none) or a magnitude "
                            f"{span} (the signal's unit{'/sqrt(s)' if m.kind == 'random_walk' else ''})")


def check_recording(sc: Scenario, columns: int | None = None) -> None:
    """Refuse a recording of more than :data:`MAX_RECORDING_BYTES` (rows x columns x 8 bytes). ``columns``: the
    recorded columns, time included, once the signals are resolved; None: a lower bound from the listed names."""
    n = columns if columns is not None else 1 + len({name.strip() for name in sc.outputs.signals})
    size = sc.n_rows * n * 8
    if size > MAX_RECORDING_BYTES:
        raise ScenarioError(sc.file, "outputs.interval",
                            f"recording {sc.n_rows} rows x {n}{'' if columns is not None else '+'} columns needs "
                            f"{'' if columns is not None else 'at least '}{size / 2**30:.1f} GiB, over the "
                            f"{MAX_RECORDING_BYTES / 2**30:g} GiB limit: use a larger outputs.interval (now "
                            f"{sc.outputs.interval:g} s), a shorter duration or fewer outputs.signals")


def _fill_terrain(sc: Scenario) -> dict[str, str]:
    """Fill the terrain fields that follow other fields; returns {terrain field: the field it came from}."""
    t = sc.terrain
    p = sc.ctrl_parameters()
    filled: dict[str, str] = {}
    if t.get("kind") == "paper":
        if "radius" not in t and isinstance(p.get("radius"), int | float):
            t["radius"] = float(p["radius"])
            filled["radius"] = "fmus.ctrl.parameters.radius"
        if "direction" not in t and p.get("turn_dir") in (1, -1):
            t["direction"] = int(p["turn_dir"])
            filled["direction"] = "fmus.ctrl.parameters.turn_dir"
    if t.get("kind") == "random" and "seed" not in t:
        t["seed"] = sc.seed
        filled["seed"] = "seed"
    return filled


def _check_terrain(sc: Scenario, filled: dict[str, str]) -> None:
    """Check the terrain, naming the field the user wrote: a filled-in value by its source, a ground too small
    for sizes the user chose by the first of those."""
    from quadturn.plant.terrain import TerrainError, TerrainSpec

    try:
        TerrainSpec.from_dict(dict(sc.terrain))
    except TerrainError as e:
        field = e.field
        if field not in sc.terrain and field not in filled:
            field = next((c for c in e.causes if c in sc.terrain), field)
        if field in filled:
            source = sc._from_relative.get(filled[field], filled[field])
            raise ScenarioError(sc.file, source, f"{e.message} (as terrain.{field} of the {sc.terrain['kind']} "
                                "terrain)") from None
        path = f"terrain.{field}" if field else "terrain"
        scaled = field in (*RELATIVE_LENGTHS, *RELATIVE_HEIGHTS, "density", "bump_scale")
        unit = " (in m, resolved from robot units)" if path in sc._from_relative and scaled else ""
        raise ScenarioError(sc.file, sc._from_relative.get(path, path), e.message + unit) from None


@functools.lru_cache(maxsize=16)
def _controller_starts(path: str, stamp: tuple[int, int]) -> dict[str, Any] | None:
    """Start values of the parameters of a prebuilt quadturn controller FMU (the model name and parameter table
    of :mod:`quadturn.controller.params`), else None. ``stamp`` (mtime, size) keys the cache."""
    from fmpy import read_model_description

    from quadturn.controller import params
    from quadturn.fmu.controller_fmu import CONTROLLER_ID

    try:
        md = read_model_description(path, validate=False)
    except Exception:  # not an FMU: the run names the file
        return None
    if md.modelName != CONTROLLER_ID:
        return None
    starts: dict[str, list[float]] = {}
    try:
        for v in md.modelVariables:
            if v.causality == "parameter":
                starts.setdefault(v.name.partition("[")[0], []).extend(  # FMI 3.0: an array's starts in one string
                    [float(x) for x in str(v.start).split()] if v.start is not None else [0.0])
    except ValueError:  # a start that is not a number: not the controller's table
        return None
    table = params.defaults()
    sizes = {k: len(v) if isinstance(v, tuple) else 1 for k, v in table.items()}
    if {k: len(v) for k, v in starts.items()} != sizes:
        return None
    return {k: vals if len(vals) > 1 else vals[0] for k, vals in starts.items()}


def controller_rule_values(sc: Scenario) -> dict[str, Any] | None:
    """The values the controller's own rules (:func:`quadturn.controller.params.validate`) apply to: the
    scenario's ``fmus.ctrl.parameters``, over the start values of ``fmus.ctrl.path`` when that is a prebuilt
    quadturn controller. None for another FMU: only the bounds its modelDescription declares apply (checked by
    the execution, as for every FMU)."""
    values = sc.ctrl_parameters()
    path = sc.fmu_path(CTRL)
    if path is None:
        return values
    try:
        st = check_regular(path).stat()
    except (FileProblem, OSError):  # a FIFO, a folder...: the execution names it
        return None
    starts = _controller_starts(str(path.resolve()), (st.st_mtime_ns, st.st_size))
    return None if starts is None else {**starts, **values}


def _check_ctrl_parameters(sc: Scenario) -> None:
    """Check the controller's parameters with its own rules, naming the parameter the user wrote (the one the
    rule names, else one the message mentions, else the whole mapping)."""
    from quadturn.controller import params

    values = controller_rule_values(sc)
    robot = sc.robot_or_default()
    if values is None:
        return
    try:
        params.validate(values, robot)
    except ValueError as e:
        written = sc.ctrl_parameters()
        m = re.search(r"parameter '(\w+)'", str(e))
        name = m.group(1) if m and m.group(1) in written else None
        name = name or next((k for k in written if re.search(rf"\b{re.escape(k)}\b", str(e))), None)
        field = f"fmus.ctrl.parameters.{name}" if name else "fmus.ctrl.parameters"
        raise ScenarioError(sc.file, sc._from_relative.get(field, field), str(e)) from None


def shipped_dir() -> Path:
    """The shipped scenarios' folder (the checkout's ``scenarios/`` or the installed package's copy)."""
    from quadturn.resources import scenarios_dir

    return scenarios_dir()


def find(arg: str | Path, kind: str = "scenario") -> Path:
    """The file a command-line argument names: an existing path as given, else a shipped scenario (or, with
    ``kind="sweep"``, a shipped sweep) of that name, with or without ``.yaml``. Anything else is returned as given,
    so loading it reports the missing file."""
    path = Path(arg)
    try:
        if path.exists() or len(path.parts) != 1:
            return path
        folder = shipped_dir() / ("sweeps" if kind == "sweep" else "")
        for candidate in (folder / path.name, folder / f"{path.name}.yaml"):
            if candidate.is_file() and not candidate.name.startswith("_"):
                return candidate
    except (OSError, ValueError):
        pass  # a name no file system can hold (too long, NUL byte): loading reports it
    return path


def shipped() -> list[tuple[Path, str]]:
    """(path, description) of every shipped scenario (files starting with ``_`` are bases, not listed): the
    ``description`` of the file with its base merged in, read without validating the scenario (``quadturn run``
    does, and the tests check every shipped one), so that listing them derives no robot and imports no DART."""
    out = []
    for path in sorted(shipped_dir().glob("*.yaml")):
        if path.name.startswith("_"):
            continue
        try:
            desc = read_yaml(path).get("description", "")
        except ScenarioError as e:
            desc = f"(invalid: {e.message})"
        out.append((path, desc if isinstance(desc, str) else str(desc)))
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
