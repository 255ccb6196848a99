"""Checkpoints of a whole co-simulation: the file format, and what a resumed or forked run may change.

A checkpoint holds everything the rest of a run depends on, at the top of communication step ``k`` (before that
step's events, FMU steps and record): every FMU's state serialized through its own FMI calls
(``fmi2SerializeFMUstate``), the plant's :class:`~quadturn.plant.plant.PlantState` (actuator model included),
the master's event overrides and biases, the sensor models' state and the FMUs' output buffers, the rows
recorded so far (and the replay's frames), and the resolved
scenario itself, so that ``quadturn run --from FILE`` needs no other file than the FMUs (checked by SHA-256).

File layout (little-endian)::

    MAGIC (8 bytes) | format version u32 | header length H u32 | payload length P u64
    header: H bytes of JSON (sorted keys): format_version, time_s, step, name, scenario, scenario_hash,
            code (the package fingerprint), quadturn version, fmus {name: guid, sha256, fmi_version, ...},
            plant, master and sensing scalars, sections [[name, dtype, shape, offset, nbytes], ...]
    payload: P bytes, the sections' raw bytes back to back
    SHA-256 (32 bytes) of everything before it

Reading checks magic, version, length, checksum, the section table, the code fingerprint, then the header's fields
and types (``_Header``) and its ``scenario_hash``; before a run resumes, :func:`check_contents` checks every section
against what the scenario, the FMUs and the plant need (the plant section carries a :func:`terrain_digest` of the
ground its state was taken on). Each failure is a :class:`CheckpointError` (a
:class:`~quadturn.scenario.ScenarioError`: exit 2) of one line naming the section.
"""

from __future__ import annotations

import copy
import functools
import hashlib
import json
import math
import os
import struct
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from quadturn.files import named
from quadturn.resources import default_mode
from quadturn.scenario import ScenarioError, apply_override, from_dict

MAGIC = b"QTCKPT\r\n"
FORMAT_VERSION = 1
SUFFIX = ".ckpt"
_FIXED = struct.Struct("<8sIIQ")
_SUM = 32
FORKABLE = ("description", "duration", "events", "fmus.<name>.parameters.<tunable parameter>")
"""What a run started from a checkpoint may change (see :func:`check_fork`)."""


class CheckpointError(ScenarioError):
    """A checkpoint that cannot be used: not one, damaged, or made by other code or for other FMUs."""

    def __init__(self, file: str | Path | None, message: str, field: str = ""):
        super().__init__(file, field, message)


class _Meta(BaseModel):
    """A checkpoint header's parts; their validators are built when a checkpoint is first written or read, not
    by every run's import (``defer_build``: 5 ms)."""

    model_config = ConfigDict(strict=True, allow_inf_nan=False, defer_build=True)


class _FmuInfo(_Meta):
    guid: str
    sha256: str
    fmi_version: int
    model_identifier: str


class _PlantMeta(_Meta):
    time: float
    push_steps: int = Field(ge=0)
    diverged: bool
    act_pos: int | None = Field(ge=0)
    terrain: str


class _SenseMeta(_Meta):
    k0: int
    primed: int = Field(ge=0, le=1)
    rng: list[list[Any]]


class _MasterMeta(_Meta):
    adjust_active: dict[str, bool]
    frame_every: int | None = Field(ge=1)


class _Header(_Meta):
    """The JSON header's fields with the types the resumed run reads (checked before anything is restored)."""

    step: int = Field(ge=0)
    time_s: float = Field(ge=0)
    name: str = Field(min_length=1)
    scenario: dict[str, Any]
    scenario_hash: str
    code: str
    fmus: dict[str, _FmuInfo]
    parameters: dict[str, dict[str, Any]]
    plant: _PlantMeta
    sensing: dict[str, _SenseMeta]
    master: _MasterMeta


def terrain_digest(spec) -> str:
    """SHA-256 of a :class:`~quadturn.plant.TerrainSpec` (the plant section says which ground its state is on)."""
    return scenario_hash(spec.to_dict())


def file_name(t: float) -> str:
    """``checkpoint-<t>s.ckpt``: the time in seconds, as short as it is exact to the microsecond."""
    text = f"{t:.6f}".rstrip("0").rstrip(".")
    return f"checkpoint-{text}s{SUFFIX}"


def sha256_file(path: Path) -> str:
    path = Path(path).resolve()
    st = path.stat()
    return _sha256(path, st.st_mtime_ns, st.st_size)


@functools.lru_cache(maxsize=64)
def _sha256(path: Path, mtime_ns: int, size: int) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def scenario_hash(data: dict[str, Any]) -> str:
    return hashlib.sha256(json.dumps(data, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


def resolved(sc) -> dict[str, Any]:
    """The scenario as a mapping that :func:`~quadturn.scenario.from_dict` turns back into it, FMU files as
    absolute paths (the default controller stays None)."""
    from quadturn import models

    data = sc.model_dump(mode="json")
    for name in sc.fmus:
        path = sc.fmu_path(name)
        data["fmus"][name]["path"] = None if path is None else str(path.resolve())
    base = Path(sc.file).parent if sc.file else Path.cwd()
    if sc.robot.model not in models.names():
        data["robot"]["model"] = str(sc.robot_description().urdf_path)
    data["robot"]["packages"] = {k: str((base / Path(v).expanduser()).resolve()) for k, v in sc.robot.packages.items()}
    return data


@dataclass
class Checkpoint:
    """A checkpoint in memory: ``meta`` (the JSON header) and ``sections`` (name -> array)."""

    meta: dict[str, Any]
    sections: dict[str, np.ndarray] = field(default_factory=dict)
    path: Path | None = None
    digest: str = ""
    """SHA-256 of the file's bytes (set by :meth:`from_bytes`)."""

    @property
    def step(self) -> int:
        return int(self.meta["step"])

    @property
    def time(self) -> float:
        return float(self.meta["time_s"])

    @property
    def where(self) -> str:
        return str(self.path) if self.path is not None else "<checkpoint>"

    def _parts(self) -> list:
        """The file's bytes before the checksum: the fixed header and JSON, then a view of each section."""
        meta = dict(self.meta)
        table, views, offset = [], [], 0
        for name, arr in self.sections.items():
            a = np.ascontiguousarray(arr)
            view = memoryview(a.reshape(-1)).cast("B")
            table.append([name, a.dtype.str, list(a.shape), offset, view.nbytes])
            views.append(view)
            offset += view.nbytes
        meta["sections"] = table
        head = json.dumps(meta, sort_keys=True, separators=(",", ":"), allow_nan=False).encode()
        return [_FIXED.pack(MAGIC, FORMAT_VERSION, len(head), offset) + head, *views]

    def to_bytes(self) -> bytes:
        parts = self._parts()
        h = hashlib.sha256()
        for part in parts:
            h.update(part)
        return b"".join([*parts, h.digest()])

    def write(self, path: Path) -> Path:
        """Write atomically (a temporary file beside ``path``, flushed to disk, renamed into place)."""
        path = Path(path)
        with named(path):
            self._write(path)
        self.path = path
        return path

    def _write(self, path: Path) -> None:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
        try:
            os.fchmod(fd, default_mode())
            h = hashlib.sha256()
            with os.fdopen(fd, "wb") as f:
                for part in self._parts():
                    f.write(part)
                    h.update(part)
                f.write(h.digest())
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise

    @classmethod
    def from_bytes(cls, blob: bytes, where: str | Path | None = None, check_code: bool = True) -> Checkpoint:
        """Parse and check a checkpoint's bytes (see the module docstring); raises :class:`CheckpointError`."""
        def bad(msg: str) -> CheckpointError:
            return CheckpointError(where, msg)

        if len(blob) < _FIXED.size or blob[:8] != MAGIC:
            raise bad("not a quadturn checkpoint (no checkpoint header)")
        _, version, n_head, n_payload = _FIXED.unpack_from(blob)
        if version != FORMAT_VERSION:
            raise bad(f"checkpoint format version {version}; this quadturn reads version {FORMAT_VERSION}")
        expected = _FIXED.size + n_head + n_payload + _SUM
        if len(blob) < expected:
            raise bad(f"truncated: {len(blob)} of the {expected} bytes its header announces")
        if len(blob) > expected:
            raise bad(f"corrupt: {len(blob) - expected} bytes after the end its header announces")
        if hashlib.sha256(blob[:-_SUM]).digest() != blob[-_SUM:]:
            raise bad("corrupt: checksum mismatch")
        try:
            meta = json.loads(blob[_FIXED.size:_FIXED.size + n_head])
            base = _FIXED.size + n_head
            sections = {}
            for name, dtype, shape, offset, nbytes in meta.pop("sections"):
                if offset < 0 or offset + nbytes > n_payload:
                    raise ValueError(f"section {name} outside the payload")
                arr = np.frombuffer(blob, dtype=np.dtype(dtype), count=nbytes // np.dtype(dtype).itemsize,
                                    offset=base + offset)
                sections[str(name)] = arr.reshape(shape).copy()
        except (ValueError, TypeError, KeyError, AttributeError, ZeroDivisionError, OverflowError) as e:
            raise bad(f"corrupt header ({e})") from None
        if check_code:
            from quadturn.resources import package_fingerprint

            if meta.get("code") != package_fingerprint():
                raise bad(f"made by other quadturn code (code fingerprint {meta.get('code')}; this installation's is "
                          f"{package_fingerprint()}): rerun the scenario to make a new checkpoint")
        try:
            _Header.model_validate(meta)
        except ValidationError as e:
            err = e.errors(include_url=False)[0]
            loc = ".".join(str(x) for x in err["loc"])
            got = "" if err["type"] == "missing" else f", got {json.dumps(err.get('input'))[:60]}"
            raise CheckpointError(where, f"{err['msg']}{got}", f"header.{loc}") from None
        if scenario_hash(meta["scenario"]) != meta["scenario_hash"]:
            raise CheckpointError(where, "its scenario is not the one its scenario_hash was computed from",
                                  "header.scenario")
        return cls(meta, sections, Path(where) if where is not None else None, hashlib.sha256(blob).hexdigest())

    @classmethod
    def read(cls, path: str | Path) -> Checkpoint:
        from quadturn.files import FileProblem, read_bytes

        path = Path(path)
        try:
            blob = read_bytes(path, missing="checkpoint file not found")
        except FileProblem as e:
            raise CheckpointError(path, str(e)) from None
        return cls.from_bytes(blob, path)

    def scenario(self, overrides: list[str] | tuple[str, ...] = ()):
        """The checkpoint's scenario with ``--set`` overrides applied (checked as a fork by the execution)."""
        data = copy.deepcopy(self.meta["scenario"])
        for assignment in overrides:
            try:
                apply_override(data, assignment)
            except ValueError as e:
                raise ScenarioError(self.where, assignment.partition("=")[0].strip(), str(e)) from None
        return from_dict(data, self.where, self.meta["name"])

    def summary(self) -> dict[str, Any]:
        """What a resumed run's summary says about where it started."""
        where = str(self.path.resolve()) if self.path is not None else self.where
        return {"checkpoint": where, "time_s": self.time, "step": self.step, "sha256": self.digest,
                "scenario_hash": self.meta["scenario_hash"]}


def _first_difference(a: Any, b: Any, path: str) -> str | None:
    if isinstance(a, dict) and isinstance(b, dict):
        for key in [*a, *(k for k in b if k not in a)]:
            sub = f"{path}.{key}" if path else str(key)
            if key not in a or key not in b:
                return sub
            d = _first_difference(a[key], b[key], sub)
            if d is not None:
                return d
        return None
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            d = _first_difference(x, y, f"{path}[{i}]")
            if d is not None:
                return d
        return None
    return None if a == b else path


def _event_step(ev: dict[str, Any], h: float) -> int:
    return max(0, math.ceil(ev["time"] / h - 1e-9))


def check_fork(ck: Checkpoint, sc, models: dict) -> dict[str, list[str]]:
    """Check that scenario ``sc`` continues ``ck``: same everything but what :data:`FORKABLE` lists, the events
    before the checkpoint as they were, the duration past it, the FMUs the same bytes (wherever they are now).
    Returns the tunable parameters that changed ({FMU name: parameter keys}, written into the FMUs after their
    states are restored). Raises :class:`~quadturn.scenario.ScenarioError` naming the field."""
    old, new = ck.meta["scenario"], resolved(sc)
    at = f"(the checkpoint at t = {ck.time:g} s fixes it)"
    h = new["steps"]["communication"]
    if sc.n_steps <= ck.step:
        raise ScenarioError(sc.file, "duration", f"{sc.duration:g} s ends before the checkpoint at t = {ck.time:g} s")
    robot = ck.meta.get("robot")
    if robot is not None:
        now = sc.robot_description()
        if now.sha256 != robot["sha256"]:
            raise ScenarioError(sc.file, "robot.model", f"{now.urdf_path} (SHA-256 {now.sha256[:12]}) is not the "
                                f"robot of the checkpoint: {robot['file']}, SHA-256 {robot['sha256'][:12]} {at}")
    for name, info in ck.meta["fmus"].items():
        if name not in models:
            raise ScenarioError(sc.file, f"fmus.{name}", f"the checkpoint has this FMU; the run has not {at}")
        model = models[name]
        digest = sha256_file(model.path)
        if digest != info["sha256"] or model.guid != info["guid"]:
            raise CheckpointError(ck.where, f"made with another FMU {name}: GUID {info['guid']}, SHA-256 "
                                  f"{info['sha256'][:12]} in the checkpoint; {model.path} has GUID {model.guid}, "
                                  f"SHA-256 {digest[:12]}", f"fmus.{name}")
    changed: dict[str, list[str]] = {}
    for name, cfg in new["fmus"].items():
        if name not in old["fmus"]:
            raise ScenarioError(sc.file, f"fmus.{name}", f"an FMU cannot be added {at}")
        before = old["fmus"][name]["parameters"]
        for key, value in cfg["parameters"].items():
            if key in before and before[key] == value:
                continue
            vec = models[name].lookup(key)
            if vec is not None and not vec.tunable:
                raise ScenarioError(sc.file, f"fmus.{name}.parameters.{key}", f"a fixed parameter cannot change "
                                    f"{at}; tunable ones can")
            changed.setdefault(name, []).append(key)
        gone = [k for k in before if k not in cfg["parameters"]]
        if gone:
            raise ScenarioError(sc.file, f"fmus.{name}.parameters.{gone[0]}", f"cannot be removed {at}")
    past_old = [e for e in old["events"] if _event_step(e, h) < ck.step]
    past_new = [e for e in new["events"] if _event_step(e, h) < ck.step]
    if past_old != past_new:
        i = next((j for j, e in enumerate(new["events"]) if _event_step(e, h) < ck.step and e not in past_old),
                 None)
        raise ScenarioError(sc.file, f"events[{i}]" if i is not None else "events",
                            f"the events before t = {ck.time:g} s cannot change (the checkpoint has applied them); "
                            "add or change only later ones")
    strip = {"description", "duration", "events"}
    a = {k: v for k, v in old.items() if k not in strip}
    b = {k: v for k, v in new.items() if k not in strip}
    for d in (a, b):
        d["fmus"] = {n: {k: v for k, v in c.items() if k not in ("parameters", "path")} for n, c in d["fmus"].items()}
    diff = _first_difference(a, b, "")
    if diff is not None:
        raise ScenarioError(sc.file, diff, f"cannot change {at}; a run from a checkpoint can change tunable "
                            "parameters, later events and pushes, and the duration")
    return changed


def check_fork_files(ck: Checkpoint, sc) -> dict[str, list[str]]:
    """:func:`check_fork` with the scenario's own FMU files (the built controller FMU for the default one)."""
    from quadturn.master.slave import Model
    from quadturn.scenario import CTRL

    models = {}
    for name in sc.fmus:
        path = sc.fmu_path(name)
        if path is None and name == CTRL:
            from quadturn.fmu.controller_fmu import controller_fmu

            path = controller_fmu(robot=sc.robot_or_default())
        if path is None or not path.is_file():
            raise ScenarioError(sc.file, f"fmus.{name}.path", f"FMU file not found: {path}")
        models[name] = _model(Model, path.resolve(), path.stat().st_mtime_ns)
    return check_fork(ck, sc, models)


@functools.lru_cache(maxsize=16)
def _model(cls, path: Path, mtime_ns: int):
    return cls(path)


def cached(scenario_path: Path, at: float, sets: list[str] | tuple[str, ...] = ()) -> Path:
    """A checkpoint at ``at`` of the scenario file with ``sets``, made by running it up to there once and kept in
    the per-user cache under a key of everything that decides its bytes (scenario, step, code, FMUs)."""
    import sys

    from quadturn.master.execution import Execution
    from quadturn.resources import cache_dir, package_fingerprint, writing_cache
    from quadturn.scenario import load

    sc = load(scenario_path, sets)
    ex = Execution(sc, checkpoint_at=[at])
    k = ex.checkpoint_steps[0]
    key = scenario_hash({"scenario": resolved(sc), "step": k, "code": package_fingerprint(), "fmus": ex._digests})
    path = cache_dir() / "checkpoints" / f"{sc.name}-{key[:16]}-{file_name(k * ex.h)}"
    if path.is_file():
        return path
    print(f"quadturn: making the checkpoint at t = {k * ex.h:g} s of {sc.name} (once; cached as {path})",
          file=sys.stderr)
    done: list[Path] = []
    with writing_cache():
        path.parent.mkdir(parents=True, exist_ok=True)
        res = ex.run(stop=lambda: bool(done), on_checkpoint=lambda ck: done.append(ck.write(path)))
    if not done:
        raise ScenarioError(sc.file, "", f"the run ended before t = {k * ex.h:g} s ({res.reason}): no checkpoint")
    return path


def check_capable(sc, models: dict) -> None:
    """Refuse FMUs that cannot serialize their state (``canGetAndSetFMUstate`` and ``canSerializeFMUstate``)."""
    for name, model in models.items():
        cs = model.md.coSimulation
        if not (cs.canGetAndSetFMUstate and cs.canSerializeFMUstate):
            raise ScenarioError(sc.file, f"fmus.{name}", "this FMU cannot serialize its state "
                                "(canGetAndSetFMUstate / canSerializeFMUstate): no checkpoint of this run")


def _mirror(slave) -> np.ndarray | None:
    """An FMI 3.0 slave's adapter mirror (the last values set, part of its state as the master sees it)."""
    if slave.model.fmi_version != 3:
        return None
    return np.ctypeslib.as_array(slave._adapter_data["mirror"])[: len(slave.model.arrays)]


def master_sections(name: str, mask: np.ndarray, override: np.ndarray, bias: np.ndarray,
                    outputs: np.ndarray) -> dict[str, np.ndarray]:
    """The master's state of FMU ``name``: its inputs' event overrides (mask, values), biases and its output
    buffer (copies)."""
    return {f"master/{name}/mask": mask.copy(), f"master/{name}/override": override.copy(),
            f"master/{name}/bias": bias.copy(), f"fmu/{name}/outputs": outputs.copy()}


def fmu_sections(slave) -> dict[str, np.ndarray]:
    """The FMU's state through its FMI calls (get, serialize, free) and, for FMI 3.0, the adapter's mirror."""
    from quadturn.master.slave import FmuError

    fmu = slave.fmu
    try:
        state = fmu.getFMUState()
        try:
            blob = fmu.serializeFMUState(state)
        finally:
            fmu.freeFMUState(state)
    except Exception as e:
        raise FmuError(f"{slave.name}: serializing its state failed ({e}): {slave.last_log()}") from None
    out = {f"fmu/{slave.name}/state": np.frombuffer(bytes(blob), dtype=np.uint8)}
    mirror = _mirror(slave)
    if mirror is not None:
        out[f"fmu/{slave.name}/mirror"] = mirror.copy()
    return out


def restore_fmu(ck: Checkpoint, slave) -> None:
    """Set the slave's state from the checkpoint (deserialize, set, free); a refusal is a CheckpointError."""
    fmu = slave.fmu
    try:
        state = fmu.deserializeFMUState(ck.sections[f"fmu/{slave.name}/state"].tobytes())
        try:
            fmu.setFMUState(state)
        finally:
            fmu.freeFMUState(state)
    except Exception as e:
        raise CheckpointError(ck.where, f"{slave.name} refused the state in the checkpoint ({e}): "
                              f"{slave.last_log()}", f"fmus.{slave.name}") from None
    mirror = _mirror(slave)
    if mirror is not None:
        mirror[:] = ck.sections[f"fmu/{slave.name}/mirror"]


_PLANT_ARRAYS = ("positions", "velocities", "forces", "push_force", "outputs")


_ACTUATOR = ("act_cmd", "act_state", "act_ring")
_FRICTION = ("fric_mu", "slip_speed")


def plant_sections(state, terrain: str) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """A :class:`~quadturn.plant.plant.PlantState` as sections and header scalars (with the actuator model's
    command, lag state and dead-time ring when it has one, each foot's friction coefficient and slip speed with
    static/dynamic friction, the cropped collision set's id order, and the :func:`terrain_digest` it is on)."""
    arrays = {f"plant/{k}": np.asarray(getattr(state, k), dtype=np.float64) for k in _PLANT_ARRAYS}
    meta = {"time": float(state.time), "push_steps": int(state.push_steps), "diverged": bool(state.diverged),
            "act_pos": None, "terrain": terrain, "crop_rev": int(state.crop_rev)}
    if state.actuator is not None:
        for k, a in zip(_ACTUATOR, state.actuator[:3], strict=True):
            arrays[f"plant/{k}"] = np.asarray(a, dtype=np.float64)
        meta["act_pos"] = int(state.actuator[3])
    if state.friction is not None:
        for k, a in zip(_FRICTION, state.friction, strict=True):
            arrays[f"plant/{k}"] = np.asarray(a, dtype=np.float64)
    return arrays, meta


def plant_state(ck: Checkpoint):
    from quadturn.plant.plant import PlantState

    p = ck.meta["plant"]
    act = None if p.get("act_pos") is None else (*(ck.sections[f"plant/{k}"].copy() for k in _ACTUATOR),
                                                  int(p["act_pos"]))
    fric = tuple(ck.sections[f"plant/{k}"].copy() for k in _FRICTION) if "plant/fric_mu" in ck.sections else None
    return PlantState(**{k: ck.sections[f"plant/{k}"].copy() for k in _PLANT_ARRAYS}, time=float(p["time"]),
                      push_steps=int(p["push_steps"]), diverged=bool(p["diverged"]), actuator=act, friction=fric,
                      crop_rev=int(p.get("crop_rev", 0)))


def check_contents(ck: Checkpoint, layout: dict[str, tuple[str, tuple[int, ...] | None]], h: float,
                   terrain: str, actuator_ring: int | None, sensing: dict) -> None:
    """Check that ``ck`` holds the state of the run about to resume from it, before anything is restored: the
    sections ``layout`` lists and no other ({name: (dtype, shape)}, shape None: any 1-D length >= 1; recorded
    rows as many as its step implies), finite plant state, its time that of its step, the plant on the
    scenario's terrain (``terrain``: its :func:`terrain_digest`), the actuator ring position within
    ``actuator_ring`` rows (None: no actuator model), and the sensor models' state of ``sensing`` ({FMU name:
    :class:`~quadturn.master.sensing.FmuSensing`}). :class:`CheckpointError` naming the section."""
    from quadturn.master.sensing import BLOCK

    def bad(section: str, msg: str) -> CheckpointError:
        return CheckpointError(ck.where, msg, section)

    k, meta = ck.step, ck.meta
    tol = 1e-9 * max(1.0, k * h)
    if abs(ck.time - k * h) > tol:
        raise bad("header.time_s", f"{ck.time!r} s is not the time of its step {k} ({k * h:g} s at {h:g} s steps)")
    p = meta["plant"]
    if abs(p["time"] - k * h) > 1e-6 + tol:
        raise bad("header.plant.time", f"the plant's time {p['time']!r} s is not the checkpoint's {ck.time:g} s")
    if p["diverged"]:
        raise bad("header.plant.diverged", "a diverged plant cannot continue")
    if p["terrain"] != terrain:
        raise bad("header.plant.terrain", "the plant's state was taken on another terrain than the scenario's "
                  "terrain")
    if (p["act_pos"] is None) != (actuator_ring is None) or (actuator_ring is not None
                                                              and p["act_pos"] >= actuator_ring):
        raise bad("header.plant.act_pos", f"{p['act_pos']!r} does not fit the scenario's actuator model ("
                  + ("none" if actuator_ring is None else f"a dead-time ring of {actuator_ring} rows") + ")")
    for name, (dtype, shape) in layout.items():
        a = ck.sections.get(name)
        if a is None:
            raise bad(name, "missing: the run needs this section")
        want = f"{np.dtype(dtype).name} of shape {shape if shape is not None else '(n,) with n >= 1'}"
        if name.endswith("/rows") and a.ndim == 2 and shape is not None and a.shape[1] == shape[1] \
                and a.shape[0] != shape[0]:
            raise bad(name, f"{a.shape[0]} rows where its step {k} implies {shape[0]}")
        if a.dtype.str != dtype or (a.shape != shape if shape is not None else (a.ndim != 1 or a.size == 0)):
            raise bad(name, f"expected {want}, got {a.dtype.name} of shape {a.shape}")
        if name.startswith("plant/") and not np.isfinite(a).all():
            raise bad(name, "holds non-finite values")
    extra = sorted(set(ck.sections) - set(layout))
    if extra:
        raise bad(extra[0], "not a section of this run's state")
    fmus = sorted(n.split("/")[1] for n in layout if n.startswith("fmu/") and n.endswith("/state"))
    for key, names in (("header.master.adjust_active", meta["master"]["adjust_active"]),
                       ("header.parameters", meta["parameters"]), ("header.fmus", meta["fmus"])):
        if sorted(names) != fmus:
            raise bad(key, f"names the FMUs {sorted(names)}; the run has {fmus}")
    if set(meta["sensing"]) != set(sensing):
        raise bad("header.sensing", f"has sensor models on {sorted(meta['sensing'])}; the scenario on "
                  f"{sorted(sensing)}")
    for name, sense in sensing.items():
        m = meta["sensing"][name]
        if m["k0"] % BLOCK or not max(-BLOCK, k - BLOCK) <= m["k0"] <= k:
            raise bad(f"header.sensing.{name}.k0", f"{m['k0']} is not the start of a noise block at step {k}")
        if not all(len(e) == 3 and isinstance(e[0], int) and isinstance(e[1], str) for e in m["rng"]):
            raise bad(f"header.sensing.{name}.rng", "expected [element, kind, state] entries")
        entries = {(j, kind): st for j, kind, st in m["rng"]}
        if len(entries) != len(m["rng"]) or set(entries) != set(sense._rng):
            raise bad(f"header.sensing.{name}.rng", f"{len(m['rng'])} generator states for the "
                      f"{len(sense._rng)} this run's sensor models draw from")
        for (j, kind), st in entries.items():
            try:
                type(sense._rng[j, kind].bit_generator)().state = st
            except (ValueError, TypeError, KeyError, OverflowError) as e:
                raise bad(f"header.sensing.{name}.rng", f"element {j} {kind}: not a generator state ({e})") \
                    from None


def sensing_sections(name: str, sense) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """A :class:`~quadturn.master.sensing.FmuSensing`'s state: delay ring, the noise block drawn, the random
    walk, and each generator's state (the header's part)."""
    arrays = {f"sense/{name}/{k}": getattr(sense, a).copy() for k, a in (("ring", "ring"), ("add", "add"),
                                                                         ("walk", "_walk"))}
    meta = {"k0": int(sense.k0[0]), "primed": int(sense.primed[0]),
            "rng": [[j, kind, g.bit_generator.state] for (j, kind), g in sense._rng.items()]}
    return arrays, meta


def restore_sensing(ck: Checkpoint, name: str, sense) -> None:
    """Put the sensing state back, in place (``algorithm.c`` reads these arrays)."""
    sense.ring[:] = ck.sections[f"sense/{name}/ring"]
    sense.add[:] = ck.sections[f"sense/{name}/add"]
    sense._walk[:] = ck.sections[f"sense/{name}/walk"]
    meta = ck.meta["sensing"][name]
    sense.k0[0], sense.primed[0] = meta["k0"], meta["primed"]
    for j, kind, state in meta["rng"]:
        sense._rng[j, kind].bit_generator.state = state
