"""One FMI 2.0 or 3.0 Co-Simulation FMU instance, driven through its raw C functions.

fmpy's ``FMU2Slave`` (``FMU3Slave``) loads the library and does the life-cycle calls (instantiate, setup,
initialisation); the hot loop calls ``fmi2SetReal``/``fmi2DoStep``/``fmi2GetReal`` through ctypes prototypes bound
to the same library, with preallocated value-reference and value arrays, and checks the returned status itself
(no per-call Python wrapper, list or array is built).

Every numeric variable of any FMI type looks the same to the master: a Real scalar set and got as a double
(``family`` "Real"). An FMI 2.0 FMU whose numeric variables are all Real (or have no Integer, Boolean or
Enumeration input or output) is called directly, its Integer and Boolean parameters through ``fmi2SetInteger``
/``fmi2SetBoolean``. Any other FMU goes through ``fmi_adapter.c``: :class:`Model` numbers its numeric scalars
(FMI 3.0 arrays flattened into ``q[1]`` … in modelDescription order, as an FMI 2.0 FMU of the same table numbers
them) and the adapter turns each fmi2-shaped call into one typed fmi2/fmi3 call per type on the variables it
touches. String and Binary variables (``family`` of that name) are set and read through fmpy (setup, parameters).
Refused: FMI 1.0, Model Exchange or Scheduled Execution only, clocks and clocked variables, arrays of variable size.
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

from quadturn.files import scratch_dir

OK, WARNING, DISCARD, ERROR, FATAL, PENDING = range(6)
STATUS = ("OK", "Warning", "Discard", "Error", "Fatal", "Pending")

_c_vr_p = ctypes.POINTER(ctypes.c_uint)
_SET_REAL = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, _c_vr_p, ctypes.c_size_t, ctypes.POINTER(ctypes.c_double))
_SET_INT = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, _c_vr_p, ctypes.c_size_t, ctypes.POINTER(ctypes.c_int))
_DO_STEP = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int)

_ELEMENT = re.compile(r"^(.*)\[(\d+)\]$")


FLOATS = ("Real", "Float64", "Float32")
INTEGER_RANGES = {"Int8": (-2 ** 7, 2 ** 7 - 1), "UInt8": (0, 2 ** 8 - 1), "Int16": (-2 ** 15, 2 ** 15 - 1),
                  "UInt16": (0, 2 ** 16 - 1), "Int32": (-2 ** 31, 2 ** 31 - 1), "UInt32": (0, 2 ** 32 - 1),
                  "Int64": (-2 ** 63, 2 ** 63 - 1), "UInt64": (0, 2 ** 64 - 1), "Integer": (-2 ** 31, 2 ** 31 - 1),
                  "Boolean": (0, 1)}
"""The values each FMI integer type holds (FMI 2.0 ``Integer`` is 32 bits; ``Enumeration``: see :func:`value_range`)."""
_CODES = {"Float64": 0, "Real": 0, "Float32": 1, "Int8": 2, "UInt8": 3, "Int16": 4, "UInt16": 5, "Int32": 6,
          "UInt32": 7, "Int64": 8, "UInt64": 9, "Boolean": 10}
"""Type codes of ``fmi_adapter.c`` (FMI 2.0 Integer and both versions' Enumeration: their C type's code)."""
_SETTERS = ("Float64", "Float32", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64", "UInt64", "Boolean")
ADAPTER = Path(__file__).with_name("fmi_adapter.c")

class FmuError(RuntimeError):
    """An FMU call failed with Error or Fatal (an internal failure, not a result of the run)."""


@dataclass(frozen=True)
class Scalar:
    """One FMI scalar variable: ``type`` as the modelDescription declares it (``Real``, ``Float32``, ``UInt16``,
    ``Enumeration``, ``String``...), ``family`` how the master calls it (``Real``: the double view, ``Integer``/
    ``Boolean``: fmi2Set/GetInteger/Boolean of a directly called FMI 2.0 FMU, ``String``, ``Binary``), ``vr`` the
    reference its calls use (the FMI value reference, or the adapter's scalar index) and ``ref`` its variable's
    FMI value reference. ``start``: a float for numbers, a str for String, hex text for Binary."""

    name: str
    vr: int
    type: str
    causality: str
    variability: str
    unit: str
    start: float | str | None
    min: float | None
    max: float | None
    description: str
    family: str = "Real"
    ref: int = -1
    fmi_version: int = 2
    items: tuple[int, ...] = ()
    """An Enumeration's item values (its declared type's; empty when it declares none)."""

    @property
    def numeric(self) -> bool:
        return self.family not in ("String", "Binary")

    @property
    def is_float(self) -> bool:
        return self.type in FLOATS

    @property
    def value_range(self) -> tuple[int, int] | None:
        """The values an integer or Boolean variable holds (None: a float, String or Binary)."""
        if self.type == "Enumeration":
            return INTEGER_RANGES["Int32" if self.fmi_version == 2 else "Int64"]
        return INTEGER_RANGES.get(self.type)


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
    def numeric(self) -> bool:
        return all(s.numeric for s in self.scalars)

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


def _convert(family: str, x: float) -> float | int:
    if family == "Real":
        return float(x)
    return int(round(x)) if family == "Integer" else int(bool(x))


def _start(v, text):
    if v.type in ("String", "Binary"):
        return None if text is None else str(text)
    return _float(text)


DESCRIPTION_FORMAT = 1
"""Version of the cached parses of :func:`read_description` (part of their key)."""


def description_key(xml: bytes) -> str:
    """What fmpy's parse of a ``modelDescription.xml`` depends on, hashed: its bytes, fmpy's version (its classes
    are what is pickled), Python's version and :data:`DESCRIPTION_FORMAT`."""
    import hashlib
    import sys

    import fmpy

    h = hashlib.sha256(f"fmpy {fmpy.__version__}\0python {sys.version_info[:2]}\0format {DESCRIPTION_FORMAT}\0"
                       .encode())
    h.update(xml)
    return h.hexdigest()[:32]


def read_description(path: Path):
    """fmpy's ``read_model_description(path, validate=False)`` of the FMU ``path``, through a cache of parses in
    ``$QUADTURN_CACHE_DIR/modeldescription/`` keyed by :func:`description_key`: the controller FMU's 51 kB take
    fmpy (and lxml's import) 15-20 ms to parse, its pickle 2 ms to load. An entry is trusted only if it loads
    and holds its own key (a corrupt, truncated or misplaced file is parsed again and replaced); entries are
    written atomically (concurrent runs see a whole file or none); an unwritable cache only costs the parse."""
    import io
    import pickle
    import zipfile

    from fmpy import read_model_description

    from quadturn.resources import cache_dir, write_atomic

    if str(path).lower().endswith(".xml"):  # fmpy reads a bare modelDescription.xml too
        return read_model_description(str(path), validate=False)
    with zipfile.ZipFile(path) as zf:  # the errors of fmpy's own reading (BadZipFile, KeyError)
        xml = zf.read("modelDescription.xml")
    key = description_key(xml)
    entry = cache_dir() / "modeldescription" / f"{key}.pickle"
    try:
        got_key, md = pickle.loads(entry.read_bytes())
        if got_key == key:
            return md
    except Exception:  # noqa: BLE001 - missing, unreadable, truncated or foreign: parsed again below
        pass
    only = io.BytesIO()  # the bytes hashed, not the file again (it may have changed since)
    with zipfile.ZipFile(only, "w") as zf:
        zf.writestr("modelDescription.xml", xml)
    md = read_model_description(only, validate=False)
    try:
        write_atomic(entry, pickle.dumps((key, md), protocol=pickle.HIGHEST_PROTOCOL))
    except OSError:
        pass
    return md


class Model:
    """The interface of an FMU file read from its modelDescription.xml (no instance)."""

    def __init__(self, path: Path):
        from quadturn.files import check_regular

        self.path = check_regular(path)  # a FIFO would block the zip reader
        md = read_description(self.path)
        version = str(md.fmiVersion)
        if not (version.startswith("2.") or version.startswith("3.")):
            raise ValueError(f"FMI version {md.fmiVersion}: only FMI 2.0 and 3.0 are supported")
        if md.coSimulation is None:
            if getattr(md, "scheduledExecution", None) is not None:
                raise ValueError("Scheduled Execution is not supported: the master runs Co-Simulation FMUs")
            raise ValueError("not a Co-Simulation FMU (no <CoSimulation> element)")
        self.md = md
        self.fmi_version = int(version[0])
        clocked = [v.name for v in md.modelVariables if v.type == "Clock" or getattr(v, "clocks", None)]
        if clocked:
            raise ValueError(f"clocks are not supported (clock or clocked variable {clocked[0]!r}): the master has "
                             "no event mode")
        self.guid = md.guid
        self.model_identifier = md.coSimulation.modelIdentifier
        step = md.defaultExperiment.stepSize if md.defaultExperiment is not None else None
        self.step_size = float(step) if step not in (None, "") else None
        self.adapted = self.fmi_version == 3 or any(
            v.type in ("Integer", "Boolean", "Enumeration") and v.causality in ("input", "output")
            for v in md.modelVariables)
        """Called through ``fmi_adapter.c`` (every numeric scalar in the Real family, ``vr`` its index)."""
        self.scalars: dict[str, Scalar] = {}
        self.arrays: list[tuple[int, int, int, int]] = []
        """Adapted: per numeric scalar (value reference of its variable, index of its first scalar, its size, its
        type code)."""
        self._sizes = {int(v.valueReference): v.start for v in md.modelVariables}
        groups: dict[str, list[tuple[int, Scalar]]] = {}
        for v in md.modelVariables:
            unit = v.unit or (v.declaredType.unit if v.declaredType is not None else None) or ""
            items = tuple(int(it.value) for it in v.declaredType.items) \
                if v.type == "Enumeration" and v.declaredType is not None else ()
            for name, vr, start in self._flatten(v):
                family = v.type if v.type in ("String", "Binary") else "Real" if self.adapted or v.type == "Real" \
                    else "Boolean" if v.type == "Boolean" else "Integer"
                s = Scalar(name, vr, v.type, v.causality, v.variability, unit or "", start, _float(v.min),
                           _float(v.max), v.description or "", family, int(v.valueReference), self.fmi_version,
                           items)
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

    def _flatten(self, v) -> list[tuple[str, int, float | str | None]]:
        """(name, reference for the master's calls, start) of each scalar of a modelDescription variable."""
        if v.causality == "independent":
            return []
        size = 1
        for d in getattr(v, "dimensions", None) or ():
            n = d.start if d.start is not None else self._sizes.get(d.valueReference)
            if n in (None, ""):
                raise ValueError(f"variable {v.name}: only arrays of fixed size are supported")
            size *= int(n)
        if v.type in ("String", "Binary") or self.fmi_version == 2:
            starts = [v.start] * size
        else:
            starts = str(v.start).split() if v.start not in (None, "") else [None] * size
        if len(starts) != size:
            raise ValueError(f"variable {v.name}: {len(starts)} start values for {size} elements")
        names = [f"{v.name}[{i + 1}]" for i in range(size)] if getattr(v, "dimensions", None) else [v.name]
        if v.type in ("String", "Binary"):
            refs = [-1] * size
        elif self.adapted:
            first = len(self.arrays)
            code = _CODES.get(v.type, _CODES["Int32" if self.fmi_version == 2 else "Int64"])
            self.arrays.extend((int(v.valueReference), first, size, code) for _ in range(size))
            refs = list(range(first, first + size))
        else:
            refs = [int(v.valueReference)]
        return [(name, ref, _start(v, start)) for name, ref, start in zip(names, refs, starts, strict=True)]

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


def _runtime_member(name: str) -> bool:
    """The members of an FMU an instance may use: all but its ``sources/`` and ``documentation/`` (FMI 2.0 and 3.0:
    for building and reading it; skipping them halves the extraction of the controller FMU, 7 -> 4 ms)."""
    return not name.startswith(("sources/", "documentation/"))


class Slave:
    """An instantiated FMU. Life cycle: ``Slave(model, name)`` -> ``set_start(...)`` -> ``initialize(t0)`` ->
    hot-loop calls -> ``close()``."""

    def __init__(self, model: Model, instance_name: str):
        from fmpy import extract

        self.model = model
        self.name = instance_name
        self.log: deque[str] = deque(maxlen=50)
        self._dir = tempfile.mkdtemp(prefix=f"{instance_name}_", dir=scratch_dir())  # removed at exit at the latest
        extract(str(model.path), unzipdir=self._dir, include=_runtime_member)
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
        if model.adapted:
            self._adapt({"Float64": "fmi2{}Real", "Int32": "fmi2{}Integer", "Boolean": "fmi2{}Boolean"},
                        "fmi2DoStep")
        else:
            self._bind(dll, "fmi2SetReal", "fmi2GetReal", "fmi2SetInteger", "fmi2GetInteger", "fmi2SetBoolean",
                       "fmi2GetBoolean", "fmi2DoStep")

    def _instantiate3(self) -> None:
        from fmpy.fmi3 import FMU3Slave

        model = self.model
        self.fmu = FMU3Slave(guid=model.guid, unzipDirectory=self._dir, modelIdentifier=model.model_identifier,
                             instanceName=self.name)
        self.fmu.instantiate(logMessage=lambda env, status, category, message: self._logged(status, message))
        self._instantiated = True
        self.c = self.fmu.component
        self._adapt({t: f"fmi3{{}}{t}" for t in _SETTERS}, "fmi3DoStep")

    def _adapt(self, functions: dict[str, str], do_step: str) -> None:
        """Bind the calls to ``fmi_adapter.c`` over this FMU's ``functions`` (type -> name with ``{}`` for Set/Get)."""
        from quadturn import native

        try:
            lib = _adapter()
        except native.NativeUnavailable as e:
            raise FmuError(f"{self.name}: this FMU needs the C adapter fmi_adapter.c: {e}") from None
        model, dll = self.model, self.fmu.dll
        n = max(1, len(model.arrays))
        numeric = [s for s in model.scalars.values() if s.numeric]
        keep = self._adapter_data = {
            "vr": (ctypes.c_uint * n)(*[a[0] for a in model.arrays]),
            "first": (ctypes.c_uint * n)(*[a[1] for a in model.arrays]),
            "size": (ctypes.c_uint * n)(*[a[2] for a in model.arrays]),
            "type": (ctypes.c_ubyte * n)(*[a[3] for a in model.arrays]),
            "mirror": (ctypes.c_double * n)(*[_start_value(s) for s in numeric]),
            "vrs": (ctypes.c_uint * n)(), "offset": (ctypes.c_uint * n)(), "touched": (ctypes.c_uint * n)(),
            "vals": (ctypes.c_double * n)(), "buf": (ctypes.c_double * n)(),
        }
        a = self._adapter_struct = QtAdapter()
        a.version, a.inst = model.fmi_version, self.fmu.component
        for code, typ in enumerate(_SETTERS):
            name = functions.get(typ)
            if name is not None:
                a.set[code] = ctypes.cast(getattr(dll, name.format("Set")), ctypes.c_void_p).value
                a.get[code] = ctypes.cast(getattr(dll, name.format("Get")), ctypes.c_void_p).value
        a.do_step = ctypes.cast(getattr(dll, do_step), ctypes.c_void_p).value
        a.n = len(model.arrays)
        for field, arr in keep.items():
            setattr(a, field, ctypes.addressof(arr))
        self.c = ctypes.addressof(a)
        self._bind(lib, "qt_set_real", "qt_get_real", None, None, None, None, "qt_do_step")

    def _bind(self, lib, set_real, get_real, set_integer, get_integer, set_boolean, get_boolean, do_step) -> None:
        self.set_real = _SET_REAL((set_real, lib))
        self.get_real = _SET_REAL((get_real, lib))
        if set_integer is not None:  # a directly called FMI 2.0 FMU
            self.set_integer = _SET_INT((set_integer, lib))
            self.get_integer = _SET_INT((get_integer, lib))
            self.set_boolean = _SET_INT((set_boolean, lib))
            self.get_boolean = _SET_INT((get_boolean, lib))
        self.do_step = _DO_STEP((do_step, lib))

    def last_log(self) -> str:
        return self.log[-1] if self.log else "(the FMU logged nothing)"

    def call(self, what: str) -> str:
        """``what`` (an FMI 2.0 call name, e.g. ``fmi2GetReal at t = 1 s``) in this FMU's own API: for FMI 3.0
        ``fmi3GetFloat64 at t = 1 s`` (the master reaches a 3.0 FMU through fmi_adapter.c, under 2.0 names)."""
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

    def _numeric_families(self, set_: bool):
        if not self.model.adapted:
            return (("Real", self.set_real if set_ else self.get_real, ctypes.c_double),
                    ("Integer", self.set_integer if set_ else self.get_integer, ctypes.c_int),
                    ("Boolean", self.set_boolean if set_ else self.get_boolean, ctypes.c_int))
        return (("Real", self.set_real if set_ else self.get_real, ctypes.c_double),)

    def write(self, scalars: list[Scalar], values: list) -> int:
        """Set scalars of any type (setup and events, not the hot loop): numbers, str for String, hex text or
        bytes for Binary; returns the worst status."""
        worst = OK
        for fam, setter, ctype in self._numeric_families(True):
            pick = [(s.vr, v) for s, v in zip(scalars, values, strict=True) if s.family == fam]
            if not pick:
                continue
            vrs = (ctypes.c_uint * len(pick))(*[p[0] for p in pick])
            vals = (ctype * len(pick))(*[_convert(fam, p[1]) for p in pick])
            worst = max(worst, self.check(setter(self.c, vrs, len(pick), vals), f"fmi2Set{fam}"))
        for fam in ("String", "Binary"):
            new = {s.name: v for s, v in zip(scalars, values, strict=True) if s.family == fam}
            if new:
                worst = max(worst, self._write_text(fam, new))
        return worst

    def _write_text(self, family: str, new: dict) -> int:
        """String/Binary values through fmpy, whole variables (FMI 3.0 arrays: the other elements as they are)."""
        elements = self._whole(family, {self.model.scalars[n].ref for n in new})
        refs = list(dict.fromkeys(s.ref for s in elements))
        current = self.read(elements) if len(elements) > len(new) else [None] * len(elements)
        vals = [new.get(s.name, cur) for s, cur in zip(elements, current, strict=True)]
        if family == "Binary":
            vals = [bytes.fromhex(v) if isinstance(v, str) else bytes(v) for v in vals]
        from fmpy.fmi1 import FMICallException

        try:
            getattr(self.fmu, f"set{family}")(refs, vals)
        except FMICallException as e:
            return self.check(e.status, f"fmi{self.model.fmi_version}Set{family}")
        return OK

    def _whole(self, family: str, refs: set[int]) -> list[Scalar]:
        """Every element of the ``family`` variables with these value references, in modelDescription order."""
        return [s for s in self.model.scalars.values() if s.family == family and s.ref in refs]

    def read(self, scalars: list[Scalar]) -> list:
        """Get scalars of any type: numbers as floats, String as str, Binary as hex text (setup and events)."""
        out: list = [0.0] * len(scalars)
        for fam, getter, ctype in self._numeric_families(False):
            idx = [i for i, s in enumerate(scalars) if s.family == fam]
            if not idx:
                continue
            vrs = (ctypes.c_uint * len(idx))(*[scalars[i].vr for i in idx])
            vals = (ctype * len(idx))()
            self.check(getter(self.c, vrs, len(idx), vals), f"fmi2Get{fam}")
            for j, i in enumerate(idx):
                out[i] = float(vals[j])
        for fam in ("String", "Binary"):
            idx = [i for i, s in enumerate(scalars) if s.family == fam]
            if not idx:
                continue
            elements = self._whole(fam, {scalars[i].ref for i in idx})
            refs = list(dict.fromkeys(s.ref for s in elements))
            from fmpy.fmi1 import FMICallException

            try:
                get = getattr(self.fmu, f"get{fam}")
                got = get(refs) if self.model.fmi_version == 2 else get(refs, len(elements))
            except FMICallException as e:
                self.check(max(e.status, ERROR), f"fmi{self.model.fmi_version}Get{fam}")
            by_name = {s.name: (g.hex() if fam == "Binary" else g.decode() if isinstance(g, bytes) else g)
                       for s, g in zip(elements, got, strict=True)}
            for i in idx:
                out[i] = by_name[scalars[i].name]
        return out

    def initialize(self, t0: float, stop_time: float, inputs=None) -> None:
        """Setup, initialisation mode (where ``inputs()``, if given, sets the inputs at ``t0``), step mode."""
        try:
            if self.model.fmi_version == 2:
                self.fmu.setupExperiment(startTime=t0, stopTime=stop_time)
                self.fmu.enterInitializationMode()
            else:
                self.fmu.enterInitializationMode(startTime=t0, stopTime=stop_time)
            if inputs is not None:
                inputs()
            self.fmu.exitInitializationMode()
        except FmuError:
            raise
        except Exception as e:
            raise FmuError(f"{self.name}: initialisation failed ({e}): {self.last_log()}") from None

    def close(self) -> None:
        if getattr(self, "_instantiated", False):
            self._instantiated = False
            try:
                self.fmu.terminate()
            except Exception:
                pass
            # fmpy's freeInstance also unloads the library (fmpy 0.3.x: fmi2 and fmi3): a second dlclose of the
            # same handle reads the dynamic linker's freed link_map and, once that memory is reused, unloads or
            # corrupts whatever lives there; so the library is freed here only when freeInstance did not get there.
            freed = False
            try:
                self.fmu.freeInstance()
                freed = True
            finally:
                if not freed:
                    self.fmu.freeLibrary()
        shutil.rmtree(self._dir, ignore_errors=True)


class QtAdapter(ctypes.Structure):
    """The ``qt_adapter`` struct of ``fmi_adapter.c``."""

    _fields_ = [("version", ctypes.c_long), ("inst", ctypes.c_void_p), ("set", ctypes.c_void_p * len(_SETTERS)),
                ("get", ctypes.c_void_p * len(_SETTERS)), ("do_step", ctypes.c_void_p), ("n", ctypes.c_size_t),
                *((f, ctypes.c_void_p) for f in ("vr", "first", "size", "type", "mirror", "vrs", "offset", "touched",
                                                 "vals", "buf"))]


@functools.cache
def _adapter() -> ctypes.PyDLL:
    """The loaded adapter library (raises :class:`~quadturn.native.NativeUnavailable`)."""
    from quadturn import native

    lib = native.load(ADAPTER)
    lib.qt_adapter_sizeof.restype = ctypes.c_size_t
    if lib.qt_adapter_sizeof() != ctypes.sizeof(QtAdapter):
        raise native.NativeUnavailable("qt_adapter_sizeof: the C struct and its ctypes mirror differ in size")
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


def number_problem(s: Scalar, v: object) -> str | None:
    """Why ``v``, a value a scenario gives a numeric scalar (a start value, an event's set), is not of its FMI
    type: a string, a boolean where the type is not Boolean (``true`` is no Real), a fraction or a boolean other
    than 0/1 for an integer type, an Enumeration value none of its items has. None when it is (bounds aside:
    :func:`bounds`)."""
    if isinstance(v, str) or not isinstance(v, int | float):
        return f"{s.name} is {s.type}: expected a number, got {v!r}"
    if isinstance(v, bool) and s.type != "Boolean":
        return f"{s.name} is {s.type}: expected a number, got {str(v).lower()} (a boolean)"
    if s.value_range is not None and v != round(v):
        return f"{s.name} is {s.type}: needs a whole number{', 0 or 1' if s.type == 'Boolean' else ''}, got {v}"
    if s.type == "Enumeration" and s.items and int(v) not in s.items:
        return f"{s.name} is an Enumeration: expected one of its items {list(s.items)}, got {v}"
    return None


def bounds(s: Scalar) -> tuple[float | None, float | None]:
    """The [min, max] a numeric scalar's values must lie in: its own, within what its type holds."""
    lo, hi = s.min, s.max
    rng = s.value_range
    if rng is not None:
        lo = rng[0] if lo is None else max(lo, rng[0])
        hi = rng[1] if hi is None else min(hi, rng[1])
    return lo, hi
