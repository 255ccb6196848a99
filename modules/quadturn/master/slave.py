"""One FMI 2.0 or 3.0 Co-Simulation FMU instance, driven through its raw C functions.

fmpy's ``FMU2Slave`` (``FMU3Slave``) loads the library and does the life-cycle calls (instantiate, setup,
initialisation); the hot loop calls ``fmi2SetReal``/``fmi2DoStep``/``fmi2GetReal`` through ctypes prototypes bound
to the same library, with preallocated value-reference and value arrays, and checks the returned status itself
(no per-call Python wrapper, list or array is built).

An FMI 3.0 FMU looks the same to the master: :class:`Model` flattens its arrays into scalars ``q[1]`` … in
modelDescription order (their value references are those positions, as an FMI 2.0 FMU of the same table numbers
them), and :class:`Slave` binds the fmi2-shaped calls to ``fmi3_adapter.c``, which turns each into one fmi3 call
on the arrays it touches. The version is read from modelDescription.xml.
"""

from __future__ import annotations

import ctypes
import functools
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


_FMI3_TYPES = {"Float64": "Real", "Int32": "Integer", "Boolean": "Boolean"}
ADAPTER = Path(__file__).with_name("fmi3_adapter.c")


class FmuError(RuntimeError):
    """An FMU call failed with Error or Fatal (an internal failure, not a result of the run)."""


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
        version = str(md.fmiVersion)
        if not (version.startswith("2.") or version.startswith("3.")):
            raise ValueError(f"FMI version {md.fmiVersion}: only FMI 2.0 and 3.0 are supported")
        if md.coSimulation is None:
            raise ValueError("not a Co-Simulation FMU (no <CoSimulation> element)")
        self.md = md
        self.fmi_version = int(version[0])
        self.guid = md.guid
        self.model_identifier = md.coSimulation.modelIdentifier
        step = md.defaultExperiment.stepSize if md.defaultExperiment is not None else None
        self.step_size = float(step) if step not in (None, "") else None
        self.scalars: dict[str, Scalar] = {}
        self.arrays: list[tuple[int, int, int]] = []
        """FMI 3.0: per scalar (value reference of its variable, index of its first scalar, its size)."""
        groups: dict[str, list[tuple[int, Scalar]]] = {}
        for v in md.modelVariables:
            unit = v.unit or (v.declaredType.unit if v.declaredType is not None else None) or ""
            for name, vr, typ, start in self._flatten(v):
                s = Scalar(name, vr, typ, v.causality, v.variability, unit or "", start, _float(v.min),
                           _float(v.max), v.description or "")
                self.scalars[name] = s
                m = _ELEMENT.match(name)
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

    def _flatten(self, v) -> list[tuple[str, int, str, float | None]]:
        """(name, value reference, type, start) of each scalar of a modelDescription variable."""
        if self.fmi_version == 2:
            return [(v.name, int(v.valueReference), v.type, _float(v.start))]
        if v.causality == "independent":
            return []
        if v.type not in _FMI3_TYPES:
            raise ValueError(f"variable {v.name}: type {v.type} is not supported (Float64, Int32, Boolean)")
        size = 1
        for d in v.dimensions:
            if d.start is None:
                raise ValueError(f"variable {v.name}: only arrays of fixed size are supported")
            size *= int(d.start)
        starts = str(v.start).split() if v.start not in (None, "") else [None] * size
        if len(starts) != size:
            raise ValueError(f"variable {v.name}: {len(starts)} start values for {size} elements")
        first = len(self.arrays)
        self.arrays.extend((int(v.valueReference), first, size) for _ in range(size))
        names = [f"{v.name}[{i + 1}]" for i in range(size)] if v.dimensions else [v.name]
        return [(name, first + i, _FMI3_TYPES[v.type], _float(start))
                for i, (name, start) in enumerate(zip(names, starts, strict=True))]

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

        self.model = model
        self.name = instance_name
        self.log: deque[str] = deque(maxlen=50)
        self._dir = tempfile.mkdtemp(prefix=f"quadturn_{instance_name}_")
        extract(str(model.path), unzipdir=self._dir)
        if model.fmi_version == 2:
            self._instantiate2()
        else:
            self._instantiate3()

    def _logged(self, status: int, message: bytes | None) -> None:
        text = message.decode(errors="replace") if message else ""
        self.log.append(f"[{STATUS[status] if 0 <= status < 6 else status}] {text}")

    def _instantiate2(self) -> None:
        from fmpy.fmi2 import (
            FMU2Slave,
            fmi2CallbackAllocateMemoryTYPE,
            fmi2CallbackFreeMemoryTYPE,
            fmi2CallbackFunctions,
            fmi2CallbackLoggerTYPE,
        )

        model = self.model
        self.fmu = FMU2Slave(guid=model.guid, unzipDirectory=self._dir, modelIdentifier=model.model_identifier,
                             instanceName=self.name)
        libc = ctypes.CDLL(None)
        calloc = libc.calloc
        calloc.restype, calloc.argtypes = ctypes.c_void_p, [ctypes.c_size_t, ctypes.c_size_t]
        free = libc.free
        free.argtypes = [ctypes.c_void_p]

        def logger(env, name, status, category, message):
            self._logged(status, message)

        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(logger)
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self._callbacks = cb
        self.fmu.instantiate(callbacks=cb)
        self._instantiated = True
        dll = self.fmu.dll
        self.c = self.fmu.component
        self._bind(dll, "fmi2SetReal", "fmi2GetReal", "fmi2SetInteger", "fmi2GetInteger", "fmi2SetBoolean",
                   "fmi2GetBoolean", "fmi2DoStep")

    def _instantiate3(self) -> None:
        from fmpy.fmi3 import FMU3Slave

        from quadturn import native

        model = self.model
        try:
            lib = _adapter()
        except native.NativeUnavailable as e:
            raise FmuError(f"{self.name}: FMI 3.0 FMUs need the C adapter fmi3_adapter.c: {e}") from None
        self.fmu = FMU3Slave(guid=model.guid, unzipDirectory=self._dir, modelIdentifier=model.model_identifier,
                             instanceName=self.name)
        self.fmu.instantiate(logMessage=lambda env, status, category, message: self._logged(status, message))
        self._instantiated = True
        dll = self.fmu.dll
        n = len(model.arrays)
        keep = self._adapter_data = {
            "vr3": (ctypes.c_uint * max(1, n))(*[a[0] for a in model.arrays]),
            "first": (ctypes.c_uint * max(1, n))(*[a[1] for a in model.arrays]),
            "size": (ctypes.c_uint * max(1, n))(*[a[2] for a in model.arrays]),
            "mirror": (ctypes.c_double * max(1, n))(*[_start_value(s) for s in model.scalars.values()]),
            "vrs": (ctypes.c_uint * max(1, n))(), "offset": (ctypes.c_uint * max(1, n))(),
            "touched": (ctypes.c_uint * max(1, n))(), "vals": (ctypes.c_double * max(1, n))(),
            "ivals": (ctypes.c_int * max(1, n))(), "bvals": (ctypes.c_bool * max(1, n))(),
        }
        a = self._adapter_struct = Qt3()
        a.inst = self.fmu.component
        for field, fname in (("set_f64", "fmi3SetFloat64"), ("get_f64", "fmi3GetFloat64"),
                             ("set_i32", "fmi3SetInt32"), ("get_i32", "fmi3GetInt32"),
                             ("set_bool", "fmi3SetBoolean"), ("get_bool", "fmi3GetBoolean"),
                             ("do_step", "fmi3DoStep")):
            setattr(a, field, ctypes.cast(getattr(dll, fname), ctypes.c_void_p).value)
        a.n = n
        for field, arr in keep.items():
            setattr(a, field, ctypes.addressof(arr))
        self.c = ctypes.addressof(a)
        self._bind(lib, "qt3_set_real", "qt3_get_real", "qt3_set_integer", "qt3_get_integer", "qt3_set_boolean",
                   "qt3_get_boolean", "qt3_do_step")

    def _bind(self, lib, set_real, get_real, set_integer, get_integer, set_boolean, get_boolean, do_step) -> None:
        self.set_real = _SET_REAL((set_real, lib))
        self.get_real = _SET_REAL((get_real, lib))
        self.set_integer = _SET_INT((set_integer, lib))
        self.get_integer = _SET_INT((get_integer, lib))
        self.set_boolean = _SET_INT((set_boolean, lib))
        self.get_boolean = _SET_INT((get_boolean, lib))
        self.do_step = _DO_STEP((do_step, lib))

    def last_log(self) -> str:
        return self.log[-1] if self.log else "(the FMU logged nothing)"

    def call(self, what: str) -> str:
        """``what`` (an FMI 2.0 call name, e.g. ``fmi2GetReal at t = 1 s``) in this FMU's own API: for FMI 3.0
        ``fmi3GetFloat64 at t = 1 s`` (the master reaches a 3.0 FMU through fmi3_adapter.c, under 2.0 names)."""
        if self.model.fmi_version == 2 or not what.startswith("fmi2"):
            return what
        head, sep, tail = what.partition(" ")
        name = head[4:].replace("Real", "Float64").replace("Integer", "Int32")
        return f"fmi3{name}{sep}{tail}"

    def status_name(self, status: int) -> str:
        """``fmi2Discard`` or ``fmi3Discard``: a status as this FMU's API spells it."""
        return f"fmi{self.model.fmi_version}{STATUS[min(status, 5)]}"

    def check(self, status: int, what: str) -> int:
        """Raise :class:`FmuError` for Error/Fatal; return the status otherwise."""
        if status >= ERROR:
            raise FmuError(f"{self.name}: {self.call(what)} returned {self.status_name(status)}: {self.last_log()}")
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
            if self.model.fmi_version == 2:
                self.fmu.setupExperiment(startTime=t0, stopTime=stop_time)
                self.fmu.enterInitializationMode()
            else:
                self.fmu.enterInitializationMode(startTime=t0, stopTime=stop_time)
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


class Qt3(ctypes.Structure):
    """The ``qt3`` struct of ``fmi3_adapter.c``."""

    _fields_ = [("inst", ctypes.c_void_p), *((f, ctypes.c_void_p) for f in (
        "set_f64", "get_f64", "set_i32", "get_i32", "set_bool", "get_bool", "do_step")),
        ("n", ctypes.c_size_t), *((f, ctypes.c_void_p) for f in (
            "vr3", "first", "size", "mirror", "vrs", "offset", "touched", "vals", "ivals", "bvals"))]


@functools.cache
def _adapter() -> ctypes.PyDLL:
    """The loaded fmi3 adapter library (raises :class:`~quadturn.native.NativeUnavailable`)."""
    from quadturn import native

    lib = native.load(ADAPTER)
    lib.qt3_sizeof.restype = ctypes.c_size_t
    if lib.qt3_sizeof() != ctypes.sizeof(Qt3):
        raise native.NativeUnavailable("qt3_sizeof: the C struct and its ctypes mirror differ in size")
    return lib


def _start_value(s: Scalar) -> float:
    return s.start if s.start is not None else 0.0


class RealBuffer:
    """Preallocated value references and values for one fmi2Set/GetReal call, with a numpy view of the values."""

    def __init__(self, vrs: list[int]):
        self.n = len(vrs)
        self.vr = (ctypes.c_uint * max(1, self.n))(*vrs)
        self.values = (ctypes.c_double * max(1, self.n))()
        self.array = np.ctypeslib.as_array(self.values)[: self.n]
