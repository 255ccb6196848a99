"""The co-simulation algorithm's hot loop in C (``algorithm.c``), set up from the execution's wiring.

:class:`NativeAlgorithm` holds the ``qt_algorithm`` struct: per FMU its fmi2 function pointers, value references,
value buffers and one source pointer per connected input; for the plant its C ``set_input``/``step`` and a source
pointer per driven input. The buffers are the ones the Python master and recorder already use, so events, the
recorder and the probes of the benchmark see the same memory.
"""

from __future__ import annotations

import ctypes
import functools
from pathlib import Path

import numpy as np

from quadturn import native

SOURCE = Path(__file__).with_name("algorithm.c")
RUN_DONE, RUN_PLANT, RUN_INPUT, RUN_FMU, RUN_RECORD, RUN_SENSE = range(6)
FMU_CALLS = ("fmi2SetReal", "fmi2DoStep", "fmi2GetReal")
READ_CALLS = ("fmi2GetReal", "fmi2GetInteger", "fmi2GetBoolean")

_vp = ctypes.c_void_p
_dp = ctypes.POINTER(ctypes.c_double)


class QtFmu(ctypes.Structure):
    _fields_ = [("c", _vp), ("set_real", _vp), ("get_real", _vp), ("do_step", _vp), ("ivr", _vp),
                ("ni", ctypes.c_size_t), ("ival", _vp), ("isrc", _vp), ("adj_active", _vp), ("adj_mask", _vp),
                ("adj_override", _vp), ("adj_bias", _vp), ("ovr", _vp), ("no", ctypes.c_size_t), ("oval", _vp),
                ("sense", _vp)]


class QtRead(ctypes.Structure):
    _fields_ = [("c", _vp), ("get_real", _vp), ("get_int", _vp * 2), ("rvr", _vp), ("nr", ctypes.c_size_t),
                ("rval", _vp), ("rorder", _vp), ("ivr", _vp * 2), ("ni", ctypes.c_size_t * 2), ("ival", _vp * 2),
                ("iorder", _vp * 2), ("merged", _vp)]


class QtRecorder(ctypes.Structure):
    _fields_ = [("next", ctypes.c_long), ("every", ctypes.c_long), ("rows", ctypes.c_long),
                ("max_rows", ctypes.c_long), ("data", _vp), ("ncols", ctypes.c_size_t), ("src", _vp),
                ("n_reads", ctypes.c_long), ("reads", _vp), ("read_index", ctypes.c_long),
                ("read_call", ctypes.c_long), ("read_status", ctypes.c_long)]


class QtAlgorithm(ctypes.Structure):
    _fields_ = [("set_input", _vp), ("step", _vp), ("plant", _vp), ("nu", ctypes.c_size_t), ("u", _vp),
                ("usrc", _vp), ("substeps", ctypes.c_long), ("h", ctypes.c_double), ("n_fmus", ctypes.c_long),
                ("fmus", _vp), ("rec", QtRecorder), ("frames", QtRecorder), ("k", ctypes.c_long),
                ("fmu_index", ctypes.c_long), ("fmu_call", ctypes.c_long), ("fmu_status", ctypes.c_long),
                ("plant_code", ctypes.c_int)]


@functools.cache
def library() -> ctypes.PyDLL:
    """The loaded algorithm library (raises :class:`~quadturn.native.NativeUnavailable`)."""
    lib = native.load(SOURCE)
    for name, mirror in (("qt_algorithm_sizeof", QtAlgorithm), ("qt_fmu_sizeof", QtFmu),
                         ("qt_read_sizeof", QtRead)):
        getattr(lib, name).restype = ctypes.c_size_t
        if getattr(lib, name)() != ctypes.sizeof(mirror):
            raise native.NativeUnavailable(f"{name}: the C struct and its ctypes mirror differ in size")
    ref = ctypes.POINTER(QtAlgorithm)
    lib.qt_steps.argtypes = [ref, ctypes.c_long, ctypes.c_long]
    lib.qt_record.argtypes = [ref, ctypes.c_long]
    lib.qt_steps.restype = lib.qt_record.restype = ctypes.c_int
    lib.qt_record_frame.argtypes, lib.qt_record_frame.restype = [ref, ctypes.c_long], None
    return lib


def _address(arr: np.ndarray, i: int) -> int:
    return arr.ctypes.data + i * arr.itemsize


def _fn(f) -> int:
    return ctypes.cast(f, _vp).value


class NativeAlgorithm:
    """``qt_algorithm`` for one run. ``fmus`` items: (slave, in_buf, out_buf, sources, adjust) where ``sources``
    lists, per input value, the (array, index) it is read from; ``plant_sources`` the same for the plant input
    (None: an undriven element, held at 0), or an empty list when the plant input is never set. The recorder
    (a bound :class:`~quadturn.master.observer.Recorder`) takes a row every ``every`` steps from step 0; its
    ``rows`` is kept up to date by :meth:`sync`. ``sensing``: the sensor models of an FMU by its position in
    ``fmus`` (:class:`~quadturn.master.sensing.FmuSensing`). ``frames`` (a
    :class:`~quadturn.master.observer.FrameRecorder`, or None) is recorded on its own grid, its ``rows`` kept up to
    date by :meth:`sync` too."""

    def __init__(self, plant, fmus: list[tuple], plant_sources: list[tuple[np.ndarray, int] | None],
                 substeps: int, h: float, recorder, every: int, sensing: dict | None = None, frames=None):
        self.lib = lib = library()
        plib, pptr = plant.c_plant()
        self._keep: list[object] = []
        self._zero = np.zeros(1)
        a = self.struct = QtAlgorithm()
        a.set_input, a.step, a.plant = _fn(plib.qt_plant_set_tau), _fn(plib.qt_plant_step), pptr.value
        self._keep.append(pptr)
        a.nu = len(plant_sources)
        self.u = np.zeros(max(1, len(plant_sources)))
        a.u = self.u.ctypes.data
        a.usrc = self._pointers(plant_sources)
        a.substeps, a.h = int(substeps), float(h)
        arr = (QtFmu * max(1, len(fmus)))()
        for f, (slave, ibuf, obuf, sources, adj) in zip(arr, fmus, strict=False):
            f.c = slave.c
            f.set_real, f.get_real, f.do_step = _fn(slave.set_real), _fn(slave.get_real), _fn(slave.do_step)
            f.ivr, f.ni, f.ival = ctypes.addressof(ibuf.vr), ibuf.n, ctypes.addressof(ibuf.values)
            f.isrc = self._pointers(sources)
            f.adj_active, f.adj_mask = adj.flag.ctypes.data, adj.mask.ctypes.data
            f.adj_override, f.adj_bias = adj.override.ctypes.data, adj.bias.ctypes.data
            f.ovr, f.no, f.oval = ctypes.addressof(obuf.vr), obuf.n, ctypes.addressof(obuf.values)
        for i, sens in (sensing or {}).items():
            arr[i].sense = ctypes.addressof(sens.struct)
            self._keep.append(sens)
        a.n_fmus, a.fmus = len(fmus), ctypes.addressof(arr)
        self._keep.append(arr)
        self._bind_recorder(recorder, every)
        self._bind_frames(frames)
        self.ref = ctypes.byref(a)
        self.steps, self.record = functools.partial(lib.qt_steps, self.ref), functools.partial(lib.qt_record, self.ref)
        self.record_frame = functools.partial(lib.qt_record_frame, self.ref)

    def _bind_frames(self, frames) -> None:
        """The frames' recorder: a row of ``frames.src[frames.idx]`` every ``frames.every`` steps from its next row
        (none without ``frames``)."""
        r = self.struct.frames
        self._frames = frames
        if frames is None:
            r.next = -1
            return
        data = frames.data
        if not (data.flags.c_contiguous and data.dtype == np.float64):
            raise ValueError("the frames' table must be a C-contiguous float64 array")
        r.next, r.every, r.rows, r.max_rows = frames.rows * frames.every, int(frames.every), frames.rows, data.shape[0]
        r.data, r.ncols = data.ctypes.data, data.shape[1] - 1
        r.src = self._pointers([(frames.src, i) for i in frames.idx.tolist()])

    def _bind_recorder(self, recorder, every: int) -> None:
        r = self.struct.rec
        data = recorder.data
        if not (data.flags.c_contiguous and data.dtype == np.float64):
            raise ValueError("the recorder's table must be a C-contiguous float64 array")
        r.next, r.every, r.rows, r.max_rows = (recorder.rows * every, int(every), recorder.rows - recorder.flushed,
                                               data.shape[0])
        r.data, r.ncols = data.ctypes.data, data.shape[1] - 1
        cols: list[tuple[np.ndarray, int]] = [None] * (data.shape[1] - 1)
        for src, idx, sl in recorder.groups:
            for m, i in enumerate(idx.tolist()):
                cols[sl.start - 1 + m] = (src, i)
        r.src = self._pointers(cols)
        reads = (QtRead * max(1, len(recorder._reads)))()
        for d, (slave, rbuf, order_r, others, merged) in zip(reads, recorder._reads, strict=False):
            d.c, d.get_real, d.merged = slave.c, _fn(slave.get_real), merged.ctypes.data
            d.rvr, d.nr, d.rval = ctypes.addressof(rbuf.vr), rbuf.n, ctypes.addressof(rbuf.values)
            d.rorder = self._keep_array(order_r)
            for typ, vrs, vals, _view, order in others:
                m = 0 if typ == "Integer" else 1
                d.get_int[m] = _fn(slave.get_integer if m == 0 else slave.get_boolean)
                d.ivr[m], d.ni[m], d.ival[m] = ctypes.addressof(vrs), len(order), ctypes.addressof(vals)
                d.iorder[m] = self._keep_array(order)
        r.n_reads, r.reads = len(recorder._reads), ctypes.addressof(reads)
        self._keep.append(reads)
        self._recorder = recorder

    def sync(self) -> None:
        """Bring the Python recorder's (and frames') row count up to what C recorded (into its block)."""
        self._recorder.rows = self._recorder.flushed + self.struct.rec.rows
        if self._frames is not None:
            self._frames.rows = self.struct.frames.rows

    def flush(self) -> None:
        """:meth:`~quadturn.master.observer.Recorder.flush` the recorder's full block; C fills the new one."""
        self.sync()
        self._recorder.flush()
        self.struct.rec.rows = 0

    def _keep_array(self, a: np.ndarray) -> int:
        a = np.ascontiguousarray(a, dtype=np.intp)
        self._keep.append(a)
        return a.ctypes.data

    def _pointers(self, sources: list[tuple[np.ndarray, int] | None]) -> int:
        ptrs = (_vp * max(1, len(sources)))(*[_address(s[0], s[1]) if s is not None else self._zero.ctypes.data
                                              for s in sources])
        self._keep.append(ptrs)
        return ctypes.addressof(ptrs)
