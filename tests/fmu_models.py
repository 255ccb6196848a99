"""A small reusable test model for FMU work: a discrete first-order filter with saturation and modes.

``toy_init(p) -> x0`` and ``toy_step(x, u, p) -> (x_next, y)`` with :data:`TOY_TABLE` and sample time
:data:`TOY_DT`. Vector inputs, fixed and tunable Real/Integer/Boolean parameters, Real/Integer/Boolean outputs,
outputs with and without direct feedthrough. :func:`build_toy_fmu` builds it as an FMU (model identifier
:data:`TOY_ID`).
"""

from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np

from quadturn.varspec import Variable, VariableTable

TOY_ID = "toy_filter"
TOY_DT = 0.01

TOY_TABLE = VariableTable((
    Variable("r", "input", "rad", "Filter reference", size=2, min=-10.0, max=10.0, display_unit="deg"),
    Variable("d", "input", "N", "Disturbance added to the state in mode 1", min=-5.0, max=5.0),
    Variable("tau", "parameter", "s", "Filter time constant", start=0.2, min=1e-3, max=100.0),
    Variable("x_init", "parameter", "rad", "Initial filter state", size=2, start=(0.5, -0.25), min=-10.0,
             max=10.0),
    Variable("gain", "parameter", "1", "Reference gain per channel", size=2, start=(1.0, 2.0), min=0.0, max=10.0,
             variability="tunable"),
    Variable("limit", "parameter", "rad", "Output saturation", start=1.5, min=0.0, max=100.0,
             variability="tunable"),
    Variable("mode", "parameter", "1", "0 filter, 1 filter + disturbance, 2 hold", start=0, min=0, max=2,
             type="Integer", variability="tunable"),
    Variable("enable", "parameter", "1", "Flag output enabled", start=1, type="Boolean", variability="tunable"),
    Variable("y", "output", "rad", "Saturated filter output", size=2, display_unit="deg"),
    Variable("e", "output", "rad/s", "Tracking error rate (r - x)/tau", size=2),
    Variable("count", "output", "1", "Number of samples taken", type="Integer"),
    Variable("active", "output", "1", "Enable and |r1 - x1| > 0.1", type="Boolean"),
    Variable("z", "output", "m", "2*x2 (no direct feedthrough)"),
), n_state=3)

def toy_init() -> ca.Function:
    p = ca.SX.sym("p", TOY_TABLE.size("parameter"))
    return ca.Function("toy_init", [p], [ca.vertcat(p[1], p[2], 0)])

def toy_step() -> ca.Function:
    x = ca.SX.sym("x", TOY_TABLE.n_state)
    u = ca.SX.sym("u", TOY_TABLE.size("input"))
    p = ca.SX.sym("p", TOY_TABLE.size("parameter"))
    r, d = u[0:2], u[2]
    tau, gain, limit, mode, enable = p[0], p[3:5], p[5], p[6], p[7]
    xf = x[0:2]
    a = TOY_DT / tau
    filt = xf + a * (gain * r - xf)
    nxt = ca.if_else(mode == 0, filt, ca.if_else(mode == 1, filt + d, xf))
    y = ca.fmin(ca.fmax(filt, -limit), limit)
    e = (r - xf) / tau
    active = ca.logic_and(enable != 0, ca.fabs(r[0] - xf[0]) > 0.1)
    outs = ca.vertcat(y, e, x[2], active, 2 * x[1])
    return ca.Function("toy_step", [x, u, p], [ca.vertcat(nxt, x[2] + 1), outs])

def toy_inputs(t: np.ndarray) -> np.ndarray:
    """Synthetic inputs (rows: time) that stay inside the input bounds."""
    return np.column_stack([1.2 * np.sin(1.3 * t), 0.8 * np.cos(0.7 * t) + 0.3 * np.sign(np.sin(2 * t)),
                            0.05 * np.sin(5 * t)])

def python_reference(u_seq: np.ndarray, params: np.ndarray | None = None) -> np.ndarray:
    """y after each of len(u_seq) substeps, from the CasADi Functions in Python (y_k = g(x_k, u_k))."""
    init, step = toy_init(), toy_step()
    p = start_params() if params is None else params
    x = init(p)
    ys = []
    for u in u_seq:
        x, y = step(x, u, p)
        ys.append(np.asarray(y).ravel())
    return np.array(ys)

def start_params() -> np.ndarray:
    return np.array([s for v in TOY_TABLE.of("parameter") for s in v.starts])

def build_toy_fmu(out_dir: str | Path, fmi_version: int = 2) -> Path:
    from quadturn.fmu import build_fmu

    return build_fmu(toy_init(), toy_step(), TOY_TABLE, TOY_ID, out_dir, dt=TOY_DT,
                     description="Toy discrete filter for FMU tests", stop_time=10.0, fmi_version=fmi_version)



_BUILT: dict[str, Path] = {}


def built_toy_fmu(fmi_version: int = 2) -> Path:
    """The toy FMU (FMI 2.0 or 3.0), built once per process into a temporary folder."""
    key = f"toy{fmi_version}"
    if key not in _BUILT:
        import tempfile

        _BUILT[key] = build_toy_fmu(tempfile.mkdtemp(prefix="toy_fmu_"), fmi_version)
    return _BUILT[key]


class Slave:
    """An fmpy FMU2Slave with a capturing logger and name-based access; ``log`` holds (status, message)."""

    def __init__(self, fmu: Path, instance_name: str = "inst", unzip_dir: str | None = None):
        import ctypes

        from fmpy import extract, read_model_description
        from fmpy.fmi2 import (
            FMU2Slave,
            fmi2CallbackAllocateMemoryTYPE,
            fmi2CallbackFreeMemoryTYPE,
            fmi2CallbackFunctions,
            fmi2CallbackLoggerTYPE,
        )

        self.md = read_model_description(str(fmu))
        self.unzip_dir = unzip_dir or extract(str(fmu))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.type = {v.name: v.type for v in self.md.modelVariables}
        self.log: list[tuple[int, str]] = []
        libc = ctypes.CDLL(None)
        libc.calloc.restype = ctypes.c_void_p
        libc.calloc.argtypes = [ctypes.c_size_t, ctypes.c_size_t]
        libc.free.argtypes = [ctypes.c_void_p]

        def logger(env, name, status, category, message):
            self.log.append((status, message.decode()))

        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(logger)
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(libc.calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(libc.free)
        self._cb = cb
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self.unzip_dir,
                             modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=instance_name)
        self.fmu.instantiate(callbacks=cb)

    def vrs(self, names):
        return [self.vr[n] for n in names]

    def init(self, start: dict[str, float] | None = None, t0: float = 0.0) -> None:
        self.fmu.setupExperiment(startTime=t0)
        self.fmu.enterInitializationMode()
        for name, value in (start or {}).items():
            self.set(name, value)
        self.fmu.exitInitializationMode()

    def set(self, name: str, value) -> None:
        t = self.type[name]
        if t == "Real":
            self.fmu.setReal([self.vr[name]], [float(value)])
        elif t == "Integer":
            self.fmu.setInteger([self.vr[name]], [int(value)])
        else:
            self.fmu.setBoolean([self.vr[name]], [bool(value)])

    def get(self, name: str):
        t = self.type[name]
        getter = {"Real": self.fmu.getReal, "Integer": self.fmu.getInteger, "Boolean": self.fmu.getBoolean}[t]
        return getter([self.vr[name]])[0]

    def _by_type(self, causality: str) -> dict[str, tuple[list[int], list[int]]]:
        groups: dict[str, tuple[list[int], list[int]]] = {}
        k = 0
        for v in self.md.modelVariables:
            if v.causality == causality:
                pos, vrs = groups.setdefault(v.type, ([], []))
                pos.append(k)
                vrs.append(v.valueReference)
                k += 1
        return groups

    def outputs(self) -> np.ndarray:
        """All outputs as floats, in y-vector order."""
        if not hasattr(self, "_out_groups"):
            self._out_groups = self._by_type("output")
            self._ny = sum(len(p) for p, _ in self._out_groups.values())
        y = np.empty(self._ny)
        getters = {"Real": self.fmu.getReal, "Integer": self.fmu.getInteger, "Boolean": self.fmu.getBoolean}
        for t, (pos, vrs) in self._out_groups.items():
            y[pos] = np.array(getters[t](vrs), dtype=float)
        return y

    def set_inputs(self, u) -> None:
        """Set all (Real) inputs from a vector in u order."""
        if not hasattr(self, "_in_vrs"):
            groups = self._by_type("input")
            assert set(groups) <= {"Real"}
            self._in_vrs = groups["Real"][1]
        self.fmu.setReal(self._in_vrs, [float(v) for v in u])

    def free(self) -> None:
        self.fmu.terminate()
        self.fmu.freeInstance()
