"""One FMI 2.0 Co-Simulation FMU instance, driven through its raw C functions.

fmpy's ``FMU2Slave`` loads the library and does the life-cycle calls (instantiate, setup, initialisation); the hot
loop calls ``fmi2SetReal``/``fmi2DoStep``/``fmi2GetReal`` through ctypes prototypes bound to the same library,
with preallocated value-reference and value arrays, and checks the returned status itself (no per-call Python
wrapper, list or array is built).
"""

from __future__ import annotations

import ctypes
import re
import shutil
import tempfile
from collections import deque
from dataclasses import dataclass
from pathlib import Path

import numpy as np

OK, WARNING, DISCARD, ERROR, FATAL, PENDING = range(6)
STATUS = ("OK", "Warning", "Discard", "Error", "Fatal", "Pending")

_c_vr_p = ctypes.POINTER(ctypes.c_uint)
_SET_REAL = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, _c_vr_p, ctypes.c_size_t, ctypes.POINTER(ctypes.c_double))
_SET_INT = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, _c_vr_p, ctypes.c_size_t, ctypes.POINTER(ctypes.c_int))
_DO_STEP = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int)

_ELEMENT = re.compile(r"^(.*)\[(\d+)\]$")


class FmuError(RuntimeError):
    """An FMU call failed with fmi2Error or fmi2Fatal (an internal failure, not a result of the run)."""


@dataclass(frozen=True)
class Scalar:
    """One FMI scalar variable."""

    name: str
    vr: int
    type: str
    causality: str
    variability: str
    unit: str
    start: float | None
    min: float | None
    max: float | None
    description: str


@dataclass(frozen=True)
class Vector:
    """A variable as the scenario names it: ``q`` (the scalars ``q[1]`` … ``q[12]``) or a plain scalar."""

    name: str
    scalars: tuple[Scalar, ...]

    @property
    def size(self) -> int:
        return len(self.scalars)

    @property
    def causality(self) -> str:
        return self.scalars[0].causality

    @property
    def type(self) -> str:
        return self.scalars[0].type

    @property
    def unit(self) -> str:
        return self.scalars[0].unit

    @property
    def tunable(self) -> bool:
        return self.causality == "parameter" and self.scalars[0].variability == "tunable"


def _float(v) -> float | None:
    if v is None or v == "":
        return None
    if isinstance(v, str):
        if v.lower() == "true":
            return 1.0
        if v.lower() == "false":
            return 0.0
    return float(v)


def _convert(typ: str, x: float) -> float | int:
    if typ == "Real":
        return float(x)
    return int(round(x)) if typ == "Integer" else int(bool(x))


class Model:
    """The interface of an FMU file read from its modelDescription.xml (no instance)."""

    def __init__(self, path: Path):
        from fmpy import read_model_description

        self.path = Path(path)
        md = read_model_description(str(self.path), validate=False)
        if not str(md.fmiVersion).startswith("2."):
            raise ValueError(f"FMI version {md.fmiVersion}: only FMI 2.0 is supported")
        if md.coSimulation is None:
            raise ValueError("not a Co-Simulation FMU (no <CoSimulation> element)")
        self.md = md
        self.guid = md.guid
        self.model_identifier = md.coSimulation.modelIdentifier
        step = md.defaultExperiment.stepSize if md.defaultExperiment is not None else None
        self.step_size = float(step) if step not in (None, "") else None
        self.scalars: dict[str, Scalar] = {}
        groups: dict[str, list[tuple[int, Scalar]]] = {}
        for v in md.modelVariables:
            unit = v.unit or (v.declaredType.unit if v.declaredType is not None else None) or ""
            s = Scalar(v.name, int(v.valueReference), v.type, v.causality, v.variability, unit or "",
                       _float(v.start), _float(v.min), _float(v.max), v.description or "")
            self.scalars[v.name] = s
            m = _ELEMENT.match(v.name)
            if m:
                groups.setdefault(m.group(1), []).append((int(m.group(2)), s))
        self.vectors: dict[str, Vector] = {}
        for base, items in groups.items():
            items.sort(key=lambda it: it[0])
            if [i for i, _ in items] == list(range(1, len(items) + 1)) and base not in self.scalars:
                self.vectors[base] = Vector(base, tuple(s for _, s in items))
        for name, s in self.scalars.items():
            if not _ELEMENT.match(name) or _ELEMENT.match(name).group(1) not in self.vectors:
                self.vectors[name] = Vector(name, (s,))

    def lookup(self, name: str) -> Vector | None:
        """``q`` (whole vector), ``q[3]`` (one element) or a scalar name; None if unknown."""
        if name in self.vectors:
            return self.vectors[name]
        if name in self.scalars:
            s = self.scalars[name]
            return Vector(name, (s,))
        return None

    def names(self, causality: str | None = None) -> list[str]:
        return [n for n, v in self.vectors.items() if causality is None or v.causality == causality]


class Slave:
    """An instantiated FMU. Life cycle: ``Slave(model, name)`` -> ``set_start(...)`` -> ``initialize(t0)`` ->
    hot-loop calls -> ``close()``."""

    def __init__(self, model: Model, instance_name: str):
        from fmpy import extract
        from fmpy.fmi2 import (
            FMU2Slave,
            fmi2CallbackAllocateMemoryTYPE,
            fmi2CallbackFreeMemoryTYPE,
            fmi2CallbackFunctions,
            fmi2CallbackLoggerTYPE,
        )

        self.model = model
        self.name = instance_name
        self.log: deque[str] = deque(maxlen=50)
        self._dir = tempfile.mkdtemp(prefix=f"quadturn_{instance_name}_")
        extract(str(model.path), unzipdir=self._dir)
        self.fmu = FMU2Slave(guid=model.guid, unzipDirectory=self._dir, modelIdentifier=model.model_identifier,
                             instanceName=instance_name)
        libc = ctypes.CDLL(None)
        calloc = libc.calloc
        calloc.restype, calloc.argtypes = ctypes.c_void_p, [ctypes.c_size_t, ctypes.c_size_t]
        free = libc.free
        free.argtypes = [ctypes.c_void_p]

        def logger(env, name, status, category, message):
            text = message.decode(errors="replace") if message else ""
            self.log.append(f"[{STATUS[status] if 0 <= status < 6 else status}] {text}")

        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(logger)
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self._callbacks = cb
        self.fmu.instantiate(callbacks=cb)
        self._instantiated = True
        dll = self.fmu.dll
        self.c = self.fmu.component
        self.set_real = _SET_REAL(("fmi2SetReal", dll))
        self.get_real = _SET_REAL(("fmi2GetReal", dll))
        self.set_integer = _SET_INT(("fmi2SetInteger", dll))
        self.get_integer = _SET_INT(("fmi2GetInteger", dll))
        self.set_boolean = _SET_INT(("fmi2SetBoolean", dll))
        self.get_boolean = _SET_INT(("fmi2GetBoolean", dll))
        self.do_step = _DO_STEP(("fmi2DoStep", dll))

    def last_log(self) -> str:
        return self.log[-1] if self.log else "(the FMU logged nothing)"

    def check(self, status: int, what: str) -> int:
        """Raise :class:`FmuError` for Error/Fatal; return the status otherwise."""
        if status >= ERROR:
            raise FmuError(f"{self.name}: {what} returned fmi2{STATUS[min(status, 5)]}: {self.last_log()}")
        return status

    def write(self, scalars: list[Scalar], values: list[float]) -> int:
        """Set scalars of any type (setup and events, not the hot loop); returns the worst status."""
        worst = OK
        for typ, setter, ctype in (("Real", self.set_real, ctypes.c_double), ("Integer", self.set_integer,
                                   ctypes.c_int), ("Boolean", self.set_boolean, ctypes.c_int)):
            pick = [(s.vr, v) for s, v in zip(scalars, values, strict=True) if s.type == typ]
            if not pick:
                continue
            vrs = (ctypes.c_uint * len(pick))(*[p[0] for p in pick])
            vals = (ctype * len(pick))(*[_convert(typ, p[1]) for p in pick])
            worst = max(worst, self.check(setter(self.c, vrs, len(pick), vals), f"fmi2Set{typ}"))
        return worst

    def read(self, scalars: list[Scalar]) -> list[float]:
        """Get scalars of any type as floats (setup and events)."""
        out = [0.0] * len(scalars)
        for typ, getter, ctype in (("Real", self.get_real, ctypes.c_double), ("Integer", self.get_integer,
                                   ctypes.c_int), ("Boolean", self.get_boolean, ctypes.c_int)):
            idx = [i for i, s in enumerate(scalars) if s.type == typ]
            if not idx:
                continue
            vrs = (ctypes.c_uint * len(idx))(*[scalars[i].vr for i in idx])
            vals = (ctype * len(idx))()
            self.check(getter(self.c, vrs, len(idx), vals), f"fmi2Get{typ}")
            for j, i in enumerate(idx):
                out[i] = float(vals[j])
        return out

    def initialize(self, t0: float, stop_time: float) -> None:
        try:
            self.fmu.setupExperiment(startTime=t0, stopTime=stop_time)
            self.fmu.enterInitializationMode()
            self.fmu.exitInitializationMode()
        except Exception as e:
            raise FmuError(f"{self.name}: initialisation failed ({e}): {self.last_log()}") from None

    def close(self) -> None:
        if getattr(self, "_instantiated", False):
            self._instantiated = False
            try:
                self.fmu.terminate()
            except Exception:
                pass
            try:
                self.fmu.freeInstance()
            finally:
                self.fmu.freeLibrary()
        shutil.rmtree(self._dir, ignore_errors=True)


class RealBuffer:
    """Preallocated value references and values for one fmi2Set/GetReal call, with a numpy view of the values."""

    def __init__(self, vrs: list[int]):
        self.n = len(vrs)
        self.vr = (ctypes.c_uint * max(1, self.n))(*vrs)
        self.values = (ctypes.c_double * max(1, self.n))()
        self.array = np.ctypeslib.as_array(self.values)[: self.n]
