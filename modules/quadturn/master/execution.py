"""The execution: builds a checked co-simulation from a :class:`~quadturn.scenario.Scenario` and runs it.

The FMUs are initialised in scenario order (the controller first), each with its connected inputs at t = 0 set in
initialisation mode. Per communication step ``[t_k, t_k + h]`` (``t_k = k h``, Gauss-Seidel order):

1. the observer records a row if ``t_k`` is on the output grid: every signal as it stands at ``t_k``;
2. events due at ``t_k`` are applied (:mod:`quadturn.master.events`);
3. each FMU in scenario order: its connected inputs are gathered from the plant's output array and the FMUs'
   output buffers (of this step for those before it, of the step before for the others; one ``np.take`` per
   source into a ctypes array), overrides/biases applied, then ``fmi2SetReal``, ``fmi2DoStep(t_k, h)``,
   ``fmi2GetReal`` of its connected outputs (any numeric type, as doubles: :mod:`quadturn.master.slave`);
4. the plant gets its inputs (``plant.tau``) and takes ``h / plant_step`` steps.

Events, records and progress reports are Python; the steps between them run in C (``algorithm.c`` over the
plant's ``native.c``, bit-identical to the Python loop) when the plant steps natively, else in Python. The
backend used is in ``Execution.backend`` and the run's summary.

The run ends after ``duration`` or early when the plant reports a fall or a divergence, or an FMU rejects its
inputs or step with fmi2Discard (status ``diverged``), or when its ``stop`` check says so (status ``interrupted``:
asked about every :data:`STRETCH_WALL_S` of wall time, the stretches cut to match, which changes no result).
fmi2Error/fmi2Fatal raise :class:`FmuError`.
Everything that can be checked before the run (files, names, sizes, causalities, types, bounds) is checked in
:meth:`Execution.__init__` and raised as :class:`~quadturn.scenario.ScenarioError`.
"""

from __future__ import annotations

import math
import os
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from quadturn.files import FileProblem, check_regular
from quadturn.fmu.controller_fmu import controller_fmu
from quadturn.master import algorithm as _algorithm
from quadturn.master import checkpoint as _checkpoint
from quadturn.master import events as _events
from quadturn.master import sensing as _sensing
from quadturn.master.connections import Connection, ConnectionError_, Resolver, resolve
from quadturn.master.observer import FrameRecorder, Recorder, expand
from quadturn.master.slave import DISCARD, FmuError, Model, RealBuffer, Scalar, Slave, bounds, number_problem
from quadturn.native import NativeUnavailable
from quadturn.plant import PlantStatus
from quadturn.resources import CacheUnwritable
from quadturn.scenario import CTRL, PLANT, Scenario, ScenarioError, check_recording, controller_rule_values

ALWAYS_RECORDED = ("plant.pos", "plant.rpy", "ctrl.theta_b")
"""Recorded even when ``outputs.signals`` leaves them out (the summary's metrics need them)."""
STRETCH_WALL_S = 0.1
"""The wall time of a stretch of steps (aimed at, from the last rate): between two stretches the ``stop`` check runs
and the process's other threads get the GIL, which the native loop holds (a Dask worker's heartbeats and its watch
of its parent: a sweep killed with SIGKILL must not leave a worker running out a 300 s run)."""


@dataclass
class RunResult:
    """What a run produced; :mod:`quadturn.master.outputs` writes it."""

    scenario: Scenario
    status: str
    reason: str
    sim_time: float
    wall_time: float
    steps: int
    recorder: Recorder
    warnings: list[str]
    fmus: dict[str, dict[str, Any]]
    terrain: dict[str, Any]
    robot_mass: float
    connections: list[str] = field(default_factory=list)
    backend: str = "python"
    """Where the steps ran: ``native`` (C) or ``python`` (see :class:`Execution`)."""
    frames: FrameRecorder | None = None
    """The 3D replay's frames (None when ``outputs.replay_rate`` is 0)."""
    resumed_from: dict[str, Any] | None = None
    """The checkpoint the run started from (:meth:`~quadturn.master.checkpoint.Checkpoint.summary`)."""
    checkpoints: list[dict[str, Any]] = field(default_factory=list)
    """The checkpoints written: time, file (what ``on_checkpoint`` returned) and seconds to capture and write."""


class _Stop(Exception):
    """Ends the run as a result; ``k`` is the step it ended on (None: the driver's current step)."""

    def __init__(self, status: str, reason: str, k: int | None = None):
        self.status, self.reason, self.k = status, reason, k


class _InputRefused(Exception):
    def __init__(self, k: int, error: ValueError):
        self.k, self.error = k, error


class _Adjust:
    """Overrides and biases on an FMU's connected inputs (events), applied after the gather (arrays the C
    algorithm reads too)."""

    def __init__(self, n: int):
        self.flag = np.zeros(1, dtype=np.intc)
        self.mask = np.zeros(n, dtype=bool)
        self.override = np.zeros(n)
        self.bias = np.zeros(n)

    @property
    def active(self) -> bool:
        return bool(self.flag[0])

    @active.setter
    def active(self, value: bool) -> None:
        self.flag[0] = int(bool(value))


@dataclass
class _FmuPlan:
    name: str
    model: Model
    start: list[tuple[Scalar, float]]
    inputs: list[Scalar] = field(default_factory=list)
    outputs: list[Scalar] = field(default_factory=list)
    gathers: list[tuple[str, np.ndarray, int, int]] = field(default_factory=list)


def _typed(sc: Scenario, fld: str, s: Scalar, v: Any) -> float | str:
    """The start value ``v`` of scalar ``s`` checked against its type and bounds."""
    if s.family == "String":
        if not isinstance(v, str):
            raise ScenarioError(sc.file, fld, f"{s.name} is String: expected a string, got {v!r}")
        return v
    if s.family == "Binary":
        try:
            bytes.fromhex(v)
        except (TypeError, ValueError):
            raise ScenarioError(sc.file, fld, f"{s.name} is Binary: expected hexadecimal text (e.g. '0a1b'), "
                                f"got {v!r}") from None
        return v
    problem = number_problem(s, v)
    if problem is not None:
        raise ScenarioError(sc.file, fld, problem)
    lo, hi = bounds(s)
    if (lo is not None and v < lo) or (hi is not None and v > hi):
        raise ScenarioError(sc.file, fld, f"{s.name} = {v} outside [{lo}, {hi}] {s.unit}".rstrip())
    return int(v) if s.value_range is not None else float(v)


def _plant_error(sc: Scenario, e: Exception) -> ScenarioError:
    msg = str(e)
    head, _, rest = msg.partition(": ")
    robot_fields = {"q0", "base_xyz", "stance_height", "detector", "time_step"}
    if head in robot_fields:
        fld = "steps.plant" if head == "time_step" else f"robot.{head}"
        return ScenarioError(sc.file, fld, rest)
    if head.startswith("terrain"):
        return ScenarioError(sc.file, head, rest)
    return ScenarioError(sc.file, "robot", msg)


class Execution:
    """A checked, ready-to-run co-simulation of one scenario. ``run()`` once, then it is closed."""

    def __init__(self, scenario: Scenario, native: bool | None = None, fmu_files: dict[str, Path] | None = None,
                 resume: _checkpoint.Checkpoint | None = None, checkpoint_at: tuple[float, ...] | list[float] = ()):
        """``native``: run the hot loop in C (plant step and algorithm, bit-identical to Python): None = when
        available (the environment variable ``QUADTURN_NATIVE=0`` turns it off, ``=1`` requires it), True =
        required, False = the Python loop. ``fmu_files``: where the FMU of a name really is, in place of its
        ``path`` (a sweep worker's local copy of the bytes the client sent). ``resume``: start from this
        checkpoint (``scenario`` its own or a fork of it, :func:`~quadturn.master.checkpoint.check_fork`);
        ``checkpoint_at``: times (s) at which :meth:`run` hands a checkpoint to its ``on_checkpoint``."""
        from quadturn.plant import Plant, TerrainSpec

        sc = self.scenario = scenario
        self.h = sc.steps.communication
        self.n_steps = sc.n_steps
        self.warnings: list[str] = []
        self.models: dict[str, Model] = {}
        self.robot = sc.robot_or_default()
        for name in sc.fmus:
            fld = f"fmus.{name}.path"
            path = (fmu_files or {}).get(name) or sc.fmu_path(name)
            if path is None:
                if name != CTRL:
                    raise ScenarioError(sc.file, fld, "required: the FMU file of this extra FMU")
                try:
                    path = controller_fmu(robot=self.robot)
                except CacheUnwritable:
                    raise
                except Exception as e:
                    raise FmuError(f"building the controller FMU failed: {e}") from e
            try:
                check_regular(path, "FMU file not found")
            except FileProblem as e:
                raise ScenarioError(sc.file, fld, f"{e}: {path}") from None
            try:
                self.models[name] = Model(path)
            except Exception as e:
                raise ScenarioError(sc.file, fld, f"cannot use {path} as an FMI 2.0 or 3.0 Co-Simulation FMU: "
                                    f"{e}") from None
            warn = step_warning(self.models[name], self.h)
            if warn:
                self.warnings.append(f"{name}: {warn}")
        self.plans = {name: _FmuPlan(name, m, self._start_values(name, m)) for name, m in self.models.items()}

        ctrl_params = sc.ctrl_parameters()
        robot = sc.robot
        stance = robot.stance_height
        self.feasibility: list[str] = []  # what the robot cannot carry with the built-in controller's values
        if sc.fmus[CTRL].path is None:
            from quadturn.controller import feasibility, params
            from quadturn.robot import default as default_robot

            values = params.validate(ctrl_params, self.robot)
            if stance is None:
                stance = float(values["stance_height"])
            self.feasibility = feasibility.check(self.robot or default_robot(), values)
            self.warnings += self.feasibility
        try:
            self.terrain_spec = TerrainSpec.from_dict(dict(sc.terrain))
            kw = {} if stance is None else {"stance_height": stance}
            choice = native_choice(native)
            with warnings.catch_warnings():  # a Python fallback goes into the run's warnings instead
                warnings.simplefilter("ignore", RuntimeWarning)
                self.plant = Plant(terrain=self.terrain_spec, time_step=sc.steps.plant, detector=robot.detector,
                                   q0=robot.q0, base_xyz=robot.base_xyz, yaw0=robot.yaw0,
                                   fall_height=robot.fall_height, fall_angle=robot.fall_angle,
                                   native=choice, actuator=robot.actuator.model_dump(), robot=self.robot,
                                   collision=robot.collision, crop=robot.crop_flag,
                                   joint_friction=robot.joint_friction, **kw)
        except ValueError as e:
            raise _plant_error(sc, e) from None

        self.resolver = Resolver(self.plant.SIGNALS, self.plant.INPUTS, self.models)
        try:
            self.connections = resolve(sc.connections, self.resolver, sc.auto_connect)
            self.endpoints = expand(sc.outputs.signals, self.resolver, ALWAYS_RECORDED)
            start = {n: {s.name: v for s, v in p.start} for n, p in self.plans.items()}
            self.events, warns = _events.plan(sc.events, self.resolver, self.h, self.n_steps, start)
            rules = controller_rule_values(sc)
            if rules is not None:
                _events.check_controller(self.events, rules, self.robot)
        except ConnectionError_ as e:
            raise ScenarioError(sc.file, e.field, e.message) from None
        self.warnings += warns
        self._plan_wiring(self.connections)
        self.sensing = _sensing.plan(sc, self.resolver, self.plans)
        decim = round(sc.outputs.interval / self.h)
        self.decimation = decim
        n_rows = sc.n_rows
        check_recording(sc, 1 + sum(ep.size for ep in self.endpoints))
        self.backend, why = "python", None
        if self.plant.native:
            try:
                _algorithm.library()
                self.backend = "native"
            except NativeUnavailable as e:
                why = str(e)
        elif choice is None:  # not asked for Python: say why it is used
            why = self.plant.native_reason
        if why is not None:
            self.warnings.append(f"stepping in Python (about 2x slower): {why}")
        self.recorder = Recorder(self.endpoints, n_rows, self.plant.outputs,
                                 {k: v[2] for k, v in self.plant.SIGNALS.items()})
        rate = sc.outputs.replay_rate
        self.frames = (FrameRecorder(self.plant, round(1 / (rate * self.h)), self.h, self.n_steps) if rate > 0
                       else None)
        self.resume = resume
        self._forked: dict[str, list[str]] = {}
        self.checkpoint_steps = self._checkpoint_steps(checkpoint_at)
        if resume is not None or self.checkpoint_steps:
            _checkpoint.check_capable(sc, self.models)
            self._digests = {name: _checkpoint.sha256_file(m.path) for name, m in self.models.items()}
        if resume is not None:
            self._forked = _checkpoint.check_fork(resume, sc, self.models)
            self._check_resume_layout(resume)
        self._closed = False

    def _checkpoint_steps(self, times) -> list[int]:
        sc, h = self.scenario, self.h
        start = self.resume.step if self.resume is not None else 0
        steps = set()
        for t in times:
            if not (isinstance(t, int | float) and math.isfinite(t) and t >= 0):
                raise ScenarioError(sc.file, "--checkpoint-at", f"expected a time >= 0 s, got {t!r}")
            k = max(0, math.ceil(t / h - 1e-9))
            if k >= self.n_steps:
                raise ScenarioError(sc.file, "--checkpoint-at", f"{t:g} s is at or after the end of the run "
                                    f"({self.n_steps * h:g} s)")
            if k <= start and self.resume is not None:
                raise ScenarioError(sc.file, "--checkpoint-at", f"{t:g} s is not after the checkpoint the run "
                                    f"starts from (t = {self.resume.time:g} s)")
            steps.add(k)
        return sorted(steps)

    def _check_resume_layout(self, ck: _checkpoint.Checkpoint) -> None:
        """The checkpoint holds the state of this run at its step: every section this run's FMUs, plant, sensor
        models, recorder and frames need, of their dtypes and shapes (:func:`~quadturn.master.checkpoint.
        check_contents`), at the same frame rate."""
        every = ck.meta["master"]["frame_every"]
        if (self.frames.every if self.frames is not None else None) != every:
            raise ScenarioError(self.scenario.file, "duration", "changes the replay's frame interval from the "
                                "checkpoint's: keep the duration or set outputs.replay_rate as it was")
        k = ck.step
        layout: dict[str, tuple[str, tuple[int, ...] | None]] = {}
        for name, plan in self.plans.items():
            layout[f"fmu/{name}/state"] = ("|u1", None)
            if plan.model.fmi_version == 3:
                layout[f"fmu/{name}/mirror"] = ("<f8", (len(plan.model.arrays),))
            adj = _Adjust(len(plan.inputs))
            arrays = _checkpoint.master_sections(name, adj.mask, adj.override, adj.bias, np.zeros(len(plan.outputs)))
            layout.update({key: (a.dtype.str, a.shape) for key, a in arrays.items()})
        state = self.plant.save_state()
        arrays, _ = _checkpoint.plant_sections(state, "")
        for name, sense in self.sensing.items():
            arrays.update(_checkpoint.sensing_sections(name, sense)[0])
        layout.update({key: (a.dtype.str, a.shape) for key, a in arrays.items()})
        layout["recorder/rows"] = ("<f8", (-(-k // self.decimation), self.recorder.data.shape[1]))
        if self.frames is not None:
            layout["frames/rows"] = ("<f8", (-(-k // self.frames.every), self.frames.data.shape[1]))
        ring = state.actuator[2].shape[0] if state.actuator is not None else None
        _checkpoint.check_contents(ck, layout, self.h, _checkpoint.terrain_digest(self.terrain_spec), ring,
                                   self.sensing)

    # ------------------------------------------------------------------------------------------- checking
    def _start_values(self, name: str, model: Model) -> list[tuple[Scalar, float]]:
        sc = self.scenario
        out: list[tuple[Scalar, float]] = []
        for key, value in sc.fmus[name].parameters.items():
            fld = f"fmus.{name}.parameters.{key}"
            vec = model.lookup(key)
            if vec is None:
                known = ", ".join(model.names("parameter"))
                raise ScenarioError(sc.file, fld, f"{name} has no variable {key!r} (parameters: {known})")
            if any(s.causality != "parameter" for s in vec.scalars):
                raise ScenarioError(sc.file, fld, f"{key!r} is {'an' if vec.causality[0] in 'aeiou' else 'a'} "
                                    f"{vec.causality}, not a parameter (inputs are driven by connections or events)")
            vals = value if isinstance(value, list) else [value] * vec.size
            if len(vals) != vec.size:
                raise ScenarioError(sc.file, fld, f"{key} has {vec.size} elements, got {len(vals)} values")
            for s, v in zip(vec.scalars, vals, strict=True):
                out.append((s, _typed(sc, fld, s, v)))
        return out

    def _plan_wiring(self, conns: list[Connection]) -> None:
        """Lay out each FMU's input and output buffers so that every source is one contiguous gather."""
        order = list(self.plans)
        for c in conns:
            if c.source.owner != PLANT:
                outs = self.plans[c.source.owner].outputs
                for s in c.source.elements:
                    if s not in outs:
                        outs.append(s)
        self.plant_gathers: list[tuple[str, np.ndarray, int, int]] = []
        self.plant_targets: list[int] = []
        by_target: dict[str, list[tuple[Connection, int]]] = {}
        for c in conns:
            for j in range(c.target.size):
                by_target.setdefault(c.target.owner, []).append((c, j))
        for owner, items in by_target.items():
            sources = sorted({c.source.owner for c, _ in items},
                             key=lambda o: -1 if o == PLANT else order.index(o))
            dst_pos = 0
            gathers: list[tuple[str, np.ndarray, int, int]] = []
            for src in sources:
                idx = []
                for c, j in items:
                    if c.source.owner != src:
                        continue
                    el = c.source.elements[j]
                    idx.append(int(el) if src == PLANT else self.plans[src].outputs.index(el))
                    if owner != PLANT:
                        self.plans[owner].inputs.append(c.target.elements[j])
                    else:
                        self.plant_targets.append(int(c.target.elements[j]))
                gathers.append((src, np.array(idx, dtype=np.intp), dst_pos, dst_pos + len(idx)))
                dst_pos += len(idx)
            if owner == PLANT:
                self.plant_gathers = gathers
            else:
                self.plans[owner].gathers = gathers
        n_tau = self.plant.INPUTS["tau"][0]
        missing = sorted(set(range(n_tau)) - set(self.plant_targets))
        if missing:
            self.warnings.append(f"plant.tau elements {[m + 1 for m in missing]} are not driven (held at 0 N.m)")

    # ------------------------------------------------------------------------------------------- running
    def run(self, progress: Callable[[float], None] | None = None, progress_every: float = 0.25,
            stop: Callable[[], bool] | None = None,
            on_checkpoint: Callable[[_checkpoint.Checkpoint], Any] | None = None) -> RunResult:
        """Run to the end (or the fall); ``progress(t)`` is called every ``progress_every`` s of simulated time,
        ``stop()`` about every :data:`STRETCH_WALL_S` s of wall time (True: end here, status ``interrupted``),
        ``on_checkpoint(checkpoint)`` at each ``checkpoint_at`` step reached (what it returns, e.g. the file it
        wrote, is listed in the result's ``checkpoints``)."""
        if self._closed:
            raise RuntimeError("an Execution runs once")
        self._closed = True
        sc = self.scenario
        slaves: dict[str, Slave] = {}
        self._on_checkpoint = on_checkpoint
        self._written: list[dict[str, Any]] = []
        t_wall = time.perf_counter()
        try:
            for name, plan in self.plans.items():
                slave = slaves[name] = Slave(plan.model, name)
                if plan.start:
                    st = slave.write([s for s, _ in plan.start], [v for _, v in plan.start])
                    if st >= DISCARD:
                        raise FmuError(f"{name}: setting the start parameters returned {slave.status_name(st)}: "
                                       f"{slave.last_log()}")
            wiring = self._buffers(slaves)
            if self.resume is not None:
                for slave in slaves.values():
                    slave.initialize(0.0, self.n_steps * self.h)
                self._restore(slaves)
            else:
                self._initialize(*wiring[:2])
            fmu_info = {name: {"path": str(p.model.path), "guid": p.model.guid,
                               "model_identifier": p.model.model_identifier,
                               "parameters": self._parameters(slaves[name], p.model)}
                        for name, p in self.plans.items()}
            if self.resume is not None:  # the parameters as the run started, with those the fork changed
                for name, info in fmu_info.items():
                    start = dict(self.resume.meta["parameters"][name])
                    info["parameters"] = {**start, **{k: v for k, v in info["parameters"].items()
                                                      if k in self._forked.get(name, ())}}
            self._fmu_info = fmu_info
            self.recorder.bind(slaves)
            status, reason, k = self._loop(slaves, wiring, progress, max(1, round(progress_every / self.h)), stop)
            for m in self.checkpoint_steps[len(self._written):]:
                self.warnings.append(f"no checkpoint at t = {m * self.h:g} s: the run ended at t = {k * self.h:g} s")
            if self.frames is not None:
                self.frames.finish(k * self.h)
                if status == "fell":
                    self.frames.after_fall(self.plant, k * self.h)
        finally:
            for slave in slaves.values():
                slave.close()
        wall = time.perf_counter() - t_wall
        terrain = {"spec": self.terrain_spec.to_dict(),
                   "boxes": [[list(c), list(s), y] for c, s, y in self.terrain_spec.boxes()]}
        return RunResult(sc, status, reason, k * self.h, wall, k, self.recorder, self.warnings, fmu_info, terrain,
                         float(self.plant.mass), [f"{c.source.text} -> {c.target.text}" if c.field != "auto_connect"
                                                  else f"{c.source.text} -> {c.target.text} (auto)"
                                                  for c in self.connections], self.backend, self.frames,
                         self.resume.summary() if self.resume is not None else None, self._written)

    def _restore(self, slaves: dict[str, Slave]) -> None:
        """Put FMUs, plant, recorder and frames where the checkpoint was; then write the fork's changed tunable
        parameters (the master's event state is restored by :meth:`_loop`)."""
        ck = self.resume
        for slave in slaves.values():
            _checkpoint.restore_fmu(ck, slave)
        for name, keys in self._forked.items():
            plan = self.plans[name]
            scalars = {s for key in keys for s in plan.model.lookup(key).scalars}
            pick = [(s, v) for s, v in plan.start if s in scalars]
            st = slaves[name].write([s for s, _ in pick], [v for _, v in pick])
            if st >= DISCARD:
                raise FmuError(f"{name}: setting the changed parameters returned {slaves[name].status_name(st)}: "
                               f"{slaves[name].last_log()}")
        self.plant.restore_state(_checkpoint.plant_state(ck))
        for name, sense in self.sensing.items():
            _checkpoint.restore_sensing(ck, name, sense)
        self.recorder.restore(ck.sections["recorder/rows"])
        if self.frames is not None:
            frames = ck.sections["frames/rows"]
            self.frames.data[: frames.shape[0]] = frames
            self.frames.rows = frames.shape[0]

    def _capture(self, k: int, slaves: dict[str, Slave], adjust: dict[str, _Adjust],
                 arrays: dict[str, np.ndarray]) -> None:
        """Hand a checkpoint of the top of step ``k`` to ``on_checkpoint``."""
        from quadturn import __version__
        from quadturn.resources import package_fingerprint

        t0 = time.perf_counter()
        sc = self.scenario
        data = _checkpoint.resolved(sc)
        sections: dict[str, np.ndarray] = {}
        for name, slave in slaves.items():
            sections.update(_checkpoint.fmu_sections(slave))
            adj = adjust[name]
            sections.update(_checkpoint.master_sections(name, adj.mask, adj.override, adj.bias, arrays[name]))
        plant_arrays, plant_meta = _checkpoint.plant_sections(self.plant.save_state(),
                                                              _checkpoint.terrain_digest(self.terrain_spec))
        sections.update(plant_arrays)
        sensing = {}
        for name, sense in self.sensing.items():
            arrays, sensing[name] = _checkpoint.sensing_sections(name, sense)
            sections.update(arrays)
        sections["recorder/rows"] = self.recorder.table().copy()
        if self.frames is not None:
            sections["frames/rows"] = self.frames.data[: self.frames.rows].copy()
        meta = {"format_version": _checkpoint.FORMAT_VERSION, "time_s": k * self.h, "step": k, "name": sc.name,
                "scenario": data, "scenario_hash": _checkpoint.scenario_hash(data), "code": package_fingerprint(),
                "quadturn": __version__, "backend": self.backend,
                "fmus": {name: {"guid": m.guid, "sha256": self._digests[name], "fmi_version": m.fmi_version,
                                "model_identifier": m.model_identifier} for name, m in self.models.items()},
                "parameters": {name: info["parameters"] for name, info in self._fmu_info.items()},
                "plant": plant_meta, "sensing": sensing, "robot": sc.robot_description().geometry(),
                "master": {"adjust_active": {name: adj.active for name, adj in adjust.items()},
                           "frame_every": self.frames.every if self.frames is not None else None},
                "resumed_from": self.resume.summary() if self.resume is not None else None}
        ck = _checkpoint.Checkpoint(meta, sections)
        got = self._on_checkpoint(ck) if self._on_checkpoint is not None else None
        self._written.append({"time_s": k * self.h, "file": str(got) if got is not None else None,
                              "seconds": round(time.perf_counter() - t0, 4)})

    @staticmethod
    def _parameters(slave: Slave, model: Model) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for name in model.names("parameter"):
            vals = slave.read(list(model.vectors[name].scalars))
            vals = [int(v) if s.value_range is not None else v
                    for s, v in zip(model.vectors[name].scalars, vals, strict=True)]
            out[name] = vals if len(vals) > 1 else vals[0]
        return out

    def _buffers(self, slaves: dict[str, Slave]) -> tuple[list, dict, dict, dict]:
        """(per FMU (slave, input buffer, output buffer, gathers, adjust), the source arrays by owner, the adjusts
        and the input positions by FMU name)."""
        arrays: dict[str, np.ndarray] = {PLANT: self.plant.outputs}
        fmus = []
        adjust: dict[str, _Adjust] = {}
        positions: dict[str, dict[int, int]] = {}
        for name, plan in self.plans.items():
            ibuf = RealBuffer([s.vr for s in plan.inputs])
            obuf = RealBuffer([s.vr for s in plan.outputs])
            arrays[name] = obuf.array
            adj = adjust[name] = _Adjust(ibuf.n)
            positions[name] = {s.vr: i for i, s in enumerate(plan.inputs)}
            fmus.append((slaves[name], ibuf, obuf, plan.gathers, adj))
        return fmus, arrays, adjust, positions

    def _loop(self, slaves: dict[str, Slave], wiring, progress, progress_steps: int, stop) -> tuple[str, str, int]:
        """Drive the run: records, events and progress here in Python; the stretches between them in C
        (:mod:`quadturn.master.algorithm`) or, without a native plant, in :meth:`_python_backend`."""
        plant = self.plant
        h = self.h
        n = self.n_steps
        fmus, arrays, adjust, positions = wiring
        n_tau = plant.INPUTS["tau"][0]
        targets = np.array(self.plant_targets, dtype=np.intp)
        tau_groups = [(arrays[src], idx, targets[a:b]) for src, idx, a, b in self.plant_gathers]
        decim = self.decimation
        native = self.backend == "native"
        k = self.resume.step if self.resume is not None else 0
        if self.resume is not None:
            self._restore_master(adjust, arrays)
        rec = self.recorder
        if native:  # C records too: Python records only a row due at an event's step, before the event
            record, steps = self._native_backend(slaves, fmus, arrays, tau_groups, n_tau)
            next_rec = -1
            flush = self._algorithm.flush
        else:
            steps = self._python_backend(slaves, fmus, arrays, tau_groups, n_tau)
            next_rec = rec.rows * decim
            flush = rec.flush

            def record(k: int) -> None:
                rec.record(k * h)
        block = rec.data.shape[0]
        next_flush = (rec.flushed + block) * decim  # the step of the first row the block has no room for
        frames = self.frames  # recorded by C with the native backend
        next_frame = frames.rows * frames.every if frames is not None and not native else -1
        events = self.events
        ev_i = next((i for i, e in enumerate(events) if e.step >= k), len(events))
        next_ev = events[ev_i].step if ev_i < len(events) else -1
        next_prog = -(-k // progress_steps) * progress_steps if progress is not None else -1
        ck_steps = [*self.checkpoint_steps, -1]
        next_ck = ck_steps.pop(0)
        stretch = 64  # steps per stretch at most, adapted to STRETCH_WALL_S
        clock = time.perf_counter
        try:
            while k < n:
                if stop is not None and stop():
                    return "interrupted", f"stopped at t = {k * h:.3f} s", k
                if k == next_ck:
                    self._capture(k, slaves, adjust, arrays)
                    next_ck = ck_steps.pop(0)
                if k == next_frame:
                    frames.record(k * h)
                    next_frame += frames.every
                if k == next_flush:
                    flush()
                    next_flush += block * decim
                if k == next_rec or (native and k == next_ev):  # the row at t_k: before t_k's events
                    record(k)
                    next_rec += decim if k == next_rec else 0
                if k == next_ev:
                    while ev_i < len(events) and events[ev_i].step == k:
                        self._apply(events[ev_i], slaves, adjust, positions, k * h)
                        ev_i += 1
                    next_ev = events[ev_i].step if ev_i < len(events) else -1
                if k == next_prog:
                    progress(k * h)
                    next_prog += progress_steps
                k0, t0 = k, clock()
                due = (n, next_ev, next_rec, next_prog, next_frame, next_ck, next_flush)
                k, ps = steps(k, min(k + stretch, *(x for x in due if x > k)))
                rate = (k - k0) / max(clock() - t0, 1e-6)
                stretch = max(1, min(4 * stretch, int(rate * STRETCH_WALL_S)))
                if ps:
                    if ps == PlantStatus.FELL:
                        return "fell", f"the robot fell at t = {k * h:.3f} s", k
                    return "diverged", f"the plant state became non-finite at t = {k * h:.3f} s", k
        except _Stop as s:
            return s.status, s.reason, k if s.k is None else s.k
        except _InputRefused as e:
            return "diverged", f"non-finite plant input at t = {e.k * h:.3f} s: {e.error}", e.k
        if progress is not None:
            progress(n * h)
        return "completed", f"ran the full {n * h:g} s", k

    def _initialize(self, fmus, arrays: dict[str, np.ndarray]) -> None:
        """Initialise the FMUs in order, each with its connected inputs at t = 0 set in initialisation mode (from
        the plant and the FMUs before it, as initialised; events and sensor models act from the first step), and
        its connected outputs read after it."""
        for slave, ibuf, obuf, gathers, _adj in fmus:

            def inputs(slave=slave, ibuf=ibuf, gathers=gathers) -> None:
                if ibuf.n:
                    for src, idx, a, b in gathers:
                        np.take(arrays[src], idx, out=ibuf.array[a:b])
                    self._fmu_init_status(slave, slave.set_real(slave.c, ibuf.vr, ibuf.n, ibuf.values),
                                          "fmi2SetReal")

            slave.initialize(0.0, self.n_steps * self.h, inputs)
            if obuf.n:
                self._fmu_init_status(slave, slave.get_real(slave.c, obuf.vr, obuf.n, obuf.values), "fmi2GetReal")

    @staticmethod
    def _fmu_init_status(slave: Slave, st: int, what: str) -> None:
        if st >= DISCARD:
            raise FmuError(f"{slave.name}: {slave.call(what)} in initialisation returned {slave.status_name(st)}: "
                           f"{slave.last_log()}")

    def _restore_master(self, adjust: dict[str, _Adjust], arrays: dict[str, np.ndarray]) -> None:
        ck = self.resume
        for name, adj in adjust.items():
            adj.mask[:] = ck.sections[f"master/{name}/mask"]
            adj.override[:] = ck.sections[f"master/{name}/override"]
            adj.bias[:] = ck.sections[f"master/{name}/bias"]
            adj.active = ck.meta["master"]["adjust_active"][name]
            arrays[name][:] = ck.sections[f"fmu/{name}/outputs"]

    def _python_backend(self, slaves, fmus, arrays, tau_groups, n_tau):
        """``steps(k0, k1) -> (k, status)`` in Python: the reference (per step the FMU phase, then the plant)."""
        plant = self.plant
        h = self.h
        nsub = self.scenario.steps.substeps
        hot = []
        for slave, ibuf, obuf, gathers, adj in fmus:
            g = [(arrays[src], idx, ibuf.array[a:b]) for src, idx, a, b in gathers]
            sense = self.sensing.get(slave.name)
            hot.append((slave.name, slave.c, slave.set_real, slave.do_step, slave.get_real, ibuf.vr, ibuf.n,
                        ibuf.values, ibuf.array, obuf.vr, obuf.n, obuf.values, g, adj,
                        None if sense is None else sense.apply))
        tau = np.zeros(n_tau)
        direct = None
        if len(tau_groups) == 1 and np.array_equal(tau_groups[0][2], np.arange(n_tau)):
            src, idx, _ = tau_groups[0]
            if np.array_equal(idx, np.arange(idx[0], idx[0] + n_tau)) and src is not plant.outputs:
                direct = src[idx[0]: idx[0] + n_tau]
        set_tau = plant.set_tau  # the buffers below are float64 with n_tau values: set_input's checks are done
        pstep = plant.step
        take = np.take
        copyto = np.copyto
        add = np.add
        k_now = [0]

        def fmus_phase(k: int) -> None:
            t = k * h
            k_now[0] = k
            for name, c, set_real, do_step, get_real, ivr, ni, ival, iarr, ovr, no, oval, g, adj, sense in hot:
                if ni:
                    for src, idx, dst in g:
                        take(src, idx, out=dst)
                    if sense is not None:
                        sense(k, iarr)
                    if adj.active:
                        copyto(iarr, adj.override, where=adj.mask)
                        add(iarr, adj.bias, out=iarr)
                    st = set_real(c, ivr, ni, ival)
                    if st > 1:
                        self._fmu_status(slaves[name], st, "fmi2SetReal", k, h)
                st = do_step(c, t, h, 1)
                if st > 1:
                    self._fmu_status(slaves[name], st, "fmi2DoStep", k, h)
                if no:
                    st = get_real(c, ovr, no, oval)
                    if st > 1:
                        self._fmu_status(slaves[name], st, "fmi2GetReal", k, h)

        def plant_phase() -> int:
            try:
                if direct is not None:
                    set_tau(direct)
                elif tau_groups:
                    for src, idx, dst in tau_groups:
                        tau[dst] = src[idx]
                    set_tau(tau)
            except ValueError as e:  # plant.set_tau refuses a non-finite torque
                raise _InputRefused(k_now[0], e) from None
            ps = pstep()
            if nsub > 1 and not ps:
                for _ in range(nsub - 1):
                    ps = pstep()
                    if ps:
                        break
            return ps

        def steps(k0: int, k1: int) -> tuple[int, int]:
            for k in range(k0, k1):
                fmus_phase(k)
                ps = plant_phase()
                if ps:
                    return k + 1, ps
            return k1, 0

        return steps

    def _native_backend(self, slaves, fmus, arrays, tau_groups, n_tau):
        """(``record(k)``, the row due at step k if any, ``steps``) over
        :class:`~quadturn.master.algorithm.NativeAlgorithm`, whose steps record due rows at their start."""
        plant = self.plant
        h = self.h
        items = []
        for slave, ibuf, obuf, gathers, adj in fmus:
            sources: list[tuple[np.ndarray, int]] = [None] * ibuf.n
            for src, idx, a, _b in gathers:
                for m, i in enumerate(idx.tolist()):
                    sources[a + m] = (arrays[src], i)
            items.append((slave, ibuf, obuf, sources, adj))
        plant_sources: list[tuple[np.ndarray, int] | None] = []
        if tau_groups:
            plant_sources = [None] * n_tau
            for src, idx, dst in tau_groups:
                for i, j in zip(idx.tolist(), dst.tolist(), strict=True):
                    plant_sources[j] = (src, i)
        sensing = {i: self.sensing[slave.name] for i, (slave, *_) in enumerate(fmus) if slave.name in self.sensing}
        alg = self._algorithm = _algorithm.NativeAlgorithm(plant, items, plant_sources, self.scenario.steps.substeps,
                                                           h, self.recorder, self.decimation, sensing, self.frames)
        st = alg.struct
        names = [slave.name for slave, *_ in fmus]
        readers = [slave for slave, *_ in self.recorder._reads]
        activate = plant.activate_contact_parameters
        sync = alg.sync

        def check(r: int) -> int:
            sync()
            if r == _algorithm.RUN_PLANT:
                return st.plant_code
            if r == _algorithm.RUN_RECORD:
                rec = st.rec
                readers[rec.read_index].check(rec.read_status, _algorithm.READ_CALLS[rec.read_call])
            if r == _algorithm.RUN_FMU:
                self._fmu_status(slaves[names[st.fmu_index]], st.fmu_status, _algorithm.FMU_CALLS[st.fmu_call],
                                 st.k, h)
            if r == _algorithm.RUN_INPUT:
                try:
                    plant.set_tau(alg.u)  # raises the plant's own message for the refused value
                except ValueError as e:
                    raise _InputRefused(st.k, e) from None
            return 0

        sense_run = _algorithm.RUN_SENSE

        def refill() -> None:
            sensing[st.fmu_index].refill(st.k)

        def record(k: int) -> None:
            st.k = k
            alg.record_frame(k)
            check(alg.record(k))

        def steps(k0: int, k1: int) -> tuple[int, int]:
            activate()
            r = alg.steps(k0, k1)
            while r == sense_run:
                refill()
                r = alg.steps(st.k, k1)
            ps = check(r)
            return st.k, ps

        return record, steps

    @staticmethod
    def _fmu_status(slave: Slave, st: int, what: str, k: int, h: float) -> None:
        t = k * h
        if st == DISCARD:
            raise _Stop("diverged", f"{slave.name} answered {slave.call(what)} at t = {t:.3f} s with "
                                    f"{slave.status_name(DISCARD)}: {slave.last_log()}", k)
        slave.check(st, f"{what} at t = {t:.3f} s")

    def _apply(self, p: _events.Planned, slaves, adjust, positions, t: float) -> None:
        if p.owner == PLANT:
            self.plant.push(p.values[:3], float(p.values[3]))
            return
        slave = slaves[p.owner]
        adj = adjust[p.owner]
        pos = positions[p.owner]
        for s, v in zip(p.scalars, p.values, strict=True):
            i = pos.get(s.vr)
            if i is not None:
                if p.event.action == "set":
                    adj.mask[i] = True
                    adj.override[i] = v
                else:
                    adj.bias[i] += v
                adj.active = True
                continue
            cur = slave.read([s])[0]
            new = float(v) if p.event.action == "set" else cur + float(v)
            st = slave.write([s], [new])
            if st == DISCARD:
                raise _Stop("diverged", f"{p.field}: {slave.name} rejected {s.name} = {new} at t = {t:.3f} s: "
                                        f"{slave.last_log()}")


def step_warning(model: Model, h: float) -> str | None:
    """Why communication step ``h`` may not suit ``model``, where the FMU says it needs a fixed step (FMI 2.0
    ``canHandleVariableCommunicationStepSize="false"`` with a default step size, FMI 3.0 ``fixedInternalStepSize``)
    that ``h`` is not a whole multiple of; None otherwise (a default experiment's step size is only a hint)."""
    cs = model.md.coSimulation
    if model.fmi_version == 3 and getattr(cs, "fixedInternalStepSize", None) not in (None, ""):
        step, what = float(cs.fixedInternalStepSize), "fixed internal step size"
    elif cs.canHandleVariableCommunicationStepSize in (False, "false") and model.step_size:
        step, what = model.step_size, "step size (it cannot handle a variable communication step)"
    else:
        return None
    ratio = h / step
    if ratio >= 1 - 1e-9 and abs(ratio - round(ratio)) <= 1e-9 * ratio:
        return None
    return f"communication step {h} s is not a multiple of its {what} {step} s"


def native_choice(native: bool | None = None) -> bool | None:
    """``native`` unless None; then ``QUADTURN_NATIVE`` (0/false/no/off: False, 1/true/yes/on: True), else None."""
    if native is not None:
        return native
    env = os.environ.get("QUADTURN_NATIVE", "").strip().lower()
    if env in ("0", "false", "no", "off"):
        return False
    if env in ("1", "true", "yes", "on"):
        return True
    return None


def summary_time_info(result: RunResult) -> dict[str, float]:
    """Simulated and wall time; the real-time factor of the part this run simulated (from its checkpoint on)."""
    start = result.resumed_from["time_s"] if result.resumed_from is not None else 0.0
    rt = (result.sim_time - start) / result.wall_time if result.wall_time > 0 else math.inf
    return {"sim_time_s": round(result.sim_time, 9), "wall_time_s": round(result.wall_time, 3),
            "real_time_factor": round(rt, 3)}
