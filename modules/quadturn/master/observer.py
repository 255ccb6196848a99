"""The observer: records chosen signals every ``interval`` into a block of :data:`CHUNK_ROWS` rows; full blocks go
to a scratch file (an unlinked temporary file, column by column), so that a run's memory does not grow with its
duration; CSV written at the end from the file and the block.

Signal names: ``plant.<signal>`` (vector or ``[i]`` element, 1-based), ``<fmu>.<variable>`` (any causality:
outputs, inputs, parameters of a numeric type; vectors expand to their elements), ``plant.*`` (every plant
signal) and ``<fmu>.*`` (every numeric output of that FMU). Rows are taken at the communication points ``t = 0,
interval, ...`` before ``duration`` (up to the step the run ended on), at the start of the step, before its events:
a row holds every signal as it stands at ``t``, the plant's state and each FMU's variables after the doStep that
ended at ``t`` (after initialisation at ``t = 0``), as FMI importers record them. The controller's command in the
row at ``t`` is the one computed from the inputs at ``t - h`` and held over ``[t - h, t]``.

CSV: header ``time [s],<column> [<unit>],...`` (a column is ``plant.rpy[1]``, ``ctrl.theta_b``...; unit ``1`` for
dimensionless), numbers as ``%.9g`` (time as ``%.6f``), ``\\n`` line ends; ``columns.json`` lists each column's
name, unit, source and description.
"""

from __future__ import annotations

import ctypes
import json
import math
import os
import tempfile
import zipfile
import zlib
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from quadturn.master.connections import ConnectionError_, Endpoint, Resolver
from quadturn.master.slave import RealBuffer, Scalar
from quadturn.scenario import PLANT

FLOAT_FMT = "%.9g"
TIME_FMT = "%.6f"
CHUNK_ROWS = 4096
"""Rows the recorder holds in memory at most (86 columns: 2.8 MB); the rows before are in its scratch file."""


@dataclass(frozen=True)
class Column:
    name: str
    unit: str
    description: str

    @property
    def header(self) -> str:
        return f"{self.name} [{self.unit or '1'}]"


def expand(names: list[str], resolver: Resolver, always: tuple[str, ...] = ()) -> list[Endpoint]:
    """Resolve signal names (wildcards expanded, duplicates dropped, ``always`` appended if missing)."""
    out: list[Endpoint] = []
    seen: set[str] = set()
    for i, name in enumerate([*names, *always]):
        field = f"outputs.signals[{i}]" if i < len(names) else "outputs.signals"
        try:
            if name.strip() == f"{PLANT}.*":
                eps = [resolver.plant(f"{PLANT}.{s}", resolver.signals, "signal") for s in resolver.signals]
            elif name.strip().endswith(".*"):
                owner = name.strip()[:-2]
                if owner not in resolver.models:
                    raise ValueError(resolver._owner_error(owner))
                model = resolver.models[owner]
                eps = [resolver.fmu(f"{owner}.{v}") for v in model.names("output") if model.vectors[v].numeric]
            else:
                eps = [resolver.any_signal(name)]
                bad = [s for s in eps[0].elements if isinstance(s, Scalar) and not s.numeric]
                if bad:
                    raise ValueError(f"{name.strip()} is {bad[0].type}: only numeric variables are recorded")
        except ValueError as e:
            if i >= len(names):
                continue
            raise ConnectionError_(field, str(e)) from None
        for ep in eps:
            labels = [lb for lb in ep.labels if lb not in seen]
            if len(labels) != len(ep.labels):
                keep = [j for j, lb in enumerate(ep.labels) if lb not in seen]
                ep = Endpoint(ep.text, ep.owner, ep.variable, tuple(ep.elements[j] for j in keep),
                              tuple(ep.units[j] for j in keep), tuple(ep.labels[j] for j in keep))
            if ep.elements:
                seen.update(ep.labels)
                out.append(ep)
    return out


class Recorder:
    """Preallocated (rows x columns) array; :meth:`record` fills one row with no allocation."""

    def __init__(self, endpoints: list[Endpoint], n_rows: int, plant_outputs: np.ndarray,
                 describe: dict[str, str]):
        self.columns: list[Column] = [Column("time", "s", "Simulation time")]
        self.data = np.zeros((max(1, min(n_rows, CHUNK_ROWS)), 1 + sum(ep.size for ep in endpoints)))
        """The block being filled: rows ``flushed`` .. ``rows - 1`` (C writes into it too)."""
        self.rows = 0
        """Rows recorded in all."""
        self.flushed = 0
        """Rows of them in the scratch file, in blocks of ``len(data)`` rows."""
        self._spill = None
        self.fmu_buffers: dict[str, tuple[RealBuffer, RealBuffer | None, list[Scalar]]] = {}
        col_sources: list[tuple[object, int]] = []  # (source key, index in source)
        fmu_scalars: dict[str, list[Scalar]] = {}
        for ep in endpoints:
            for el, unit, label in zip(ep.elements, ep.units, ep.labels, strict=True):
                if ep.owner == PLANT:
                    desc = describe.get(ep.variable, "")
                    col_sources.append((PLANT, int(el)))
                else:
                    s: Scalar = el
                    desc = s.description
                    lst = fmu_scalars.setdefault(ep.owner, [])
                    if s not in lst:
                        lst.append(s)
                    col_sources.append((ep.owner, lst.index(s)))
                self.columns.append(Column(label, unit, desc))
        arrays: dict[object, np.ndarray] = {PLANT: plant_outputs}
        self.reads: list[tuple] = []
        for owner, scalars in fmu_scalars.items():
            reals = [s for s in scalars if s.family == "Real"]
            rbuf = RealBuffer([s.vr for s in reals])
            order_r = np.array([scalars.index(s) for s in reals], dtype=np.intp)
            others = []
            for typ in ("Integer", "Boolean"):
                sel = [s for s in scalars if s.family == typ]
                if sel:
                    vrs = (ctypes.c_uint * len(sel))(*[s.vr for s in sel])
                    vals = (ctypes.c_int * len(sel))()
                    order = np.array([scalars.index(s) for s in sel], dtype=np.intp)
                    others.append((typ, vrs, vals, np.ctypeslib.as_array(vals), order))
            merged = np.zeros(len(scalars))
            self.reads.append((owner, rbuf, order_r, others, merged))
            arrays[owner] = merged
        # Contiguous runs of columns from the same source become one np.take.
        self.groups: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        j = 0
        while j < len(col_sources):
            key = col_sources[j][0]
            k = j
            while k < len(col_sources) and col_sources[k][0] == key:
                k += 1
            idx = np.array([c[1] for c in col_sources[j:k]], dtype=np.intp)
            self.groups.append((arrays[key], idx, slice(1 + j, 1 + k)))
            j = k

    def bind(self, slaves: dict) -> None:
        """Attach the FMU instances whose variables are read on record steps."""
        self._reads = [(slaves[owner], rbuf, order_r, others, merged)
                       for owner, rbuf, order_r, others, merged in self.reads]

    def record(self, t: float) -> None:
        for slave, rbuf, order_r, others, merged in self._reads:
            if rbuf.n:
                slave.check(slave.get_real(slave.c, rbuf.vr, rbuf.n, rbuf.values), "fmi2GetReal")
                merged[order_r] = rbuf.array
            for typ, vrs, vals, view, order in others:
                getter = slave.get_integer if typ == "Integer" else slave.get_boolean
                slave.check(getter(slave.c, vrs, len(order), vals), f"fmi2Get{typ}")
                merged[order] = view
        row = self.data[self.rows - self.flushed]
        row[0] = t
        for src, idx, sl in self.groups:
            np.take(src, idx, out=row[sl])
        self.rows += 1

    @property
    def full(self) -> bool:
        """Whether the block is full: :meth:`flush` before the next row."""
        return self.rows - self.flushed == self.data.shape[0]

    def flush(self) -> None:
        """Move the full block to the scratch file (column by column) and start a new one."""
        if not self.full:
            raise RuntimeError("the recorder's block is not full")
        if self._spill is None:
            from quadturn.files import scratch_dir

            self._spill = tempfile.TemporaryFile(dir=scratch_dir(), buffering=0)  # unbuffered: read with pread
        block = memoryview(np.ascontiguousarray(self.data.T)).cast("B")
        end = self.flushed * self.data.shape[1] * 8
        while block:
            n = os.pwrite(self._spill.fileno(), block, end)
            block, end = block[n:], end + n
        self.flushed = self.rows

    def restore(self, rows: np.ndarray) -> None:
        """Start again from the rows ``rows`` (a checkpoint's), as if they had been recorded."""
        if self._spill is not None:
            self._spill.close()
        self._spill, self.rows, self.flushed = None, 0, 0
        n = self.data.shape[0]
        for a in range(0, rows.shape[0], n):
            piece = rows[a:a + n]
            self.data[: piece.shape[0]] = piece
            self.rows += piece.shape[0]
            if self.full:
                self.flush()

    def _blocks(self) -> Iterator[np.ndarray]:
        """The rows recorded, as (rows x columns) blocks in order."""
        n, width = self.data.shape
        for b in range(self.flushed // n):
            raw = os.pread(self._spill.fileno(), n * width * 8, b * n * width * 8)
            yield np.frombuffer(raw, dtype=np.float64).reshape(width, n).T
        yield self.data[: self.rows - self.flushed]

    def column(self, j: int) -> np.ndarray:
        """Column ``j`` (0: the time) of every row recorded, read from the scratch file and the block."""
        n, width = self.data.shape
        parts = [np.frombuffer(os.pread(self._spill.fileno(), n * 8, (b * width + j) * n * 8), dtype=np.float64)
                 for b in range(self.flushed // n)]
        return np.concatenate([*parts, self.data[: self.rows - self.flushed, j]])

    def view(self) -> Mapping[str, np.ndarray]:
        """The columns by name (``time``, ``plant.rpy[1]``...), each read when asked for (:meth:`column`)."""
        return _Columns(self)

    def table(self) -> np.ndarray:
        """Every row recorded, one (rows x columns) array (in memory: checkpoints and tests)."""
        if self.flushed == 0:
            return self.data[: self.rows]
        return np.concatenate(list(self._blocks()))

    def write_csv(self, path: Path) -> None:
        header = ",".join(c.header for c in self.columns)
        fmt = [TIME_FMT] + [FLOAT_FMT] * (len(self.columns) - 1)
        with open(path, "w", newline="\n") as f:
            f.write(header + "\n")
            for block in self._blocks():
                np.savetxt(f, block, fmt=fmt, delimiter=",")

    def write_columns(self, path: Path) -> None:
        cols = [{"column": c.header, "name": c.name, "unit": c.unit or "1", "description": c.description}
                for c in self.columns]
        path.write_text(json.dumps(cols, indent=1) + "\n")


class _Columns(Mapping):
    """:meth:`Recorder.view`."""

    def __init__(self, rec: Recorder):
        self._rec = rec
        self._index = {c.name: j for j, c in enumerate(rec.columns)}

    def __getitem__(self, name: str) -> np.ndarray:
        return self._rec.column(self._index[name])

    def __iter__(self) -> Iterator[str]:
        return iter(self._index)

    def __len__(self) -> int:
        return len(self._index)


FRAMES_FILE = "replay.npz"
"""The run folder's file of :class:`FrameRecorder` frames."""
FRAME_SIGNALS = ("pos", "rpy", "q", "contact")
"""Plant signals of a replay frame, in this order after the time."""
MAX_FRAMES = 500_000
"""Frames a run records at most: a longer run records at a lower rate than asked."""
AFTER_FALL_S = 1.0
"""Seconds of the plant alone, motors off, the replay adds after a fall at most (:meth:`FrameRecorder.after_fall`)."""


class FrameRecorder:
    """The robot's pose for the report's 3D replay (:mod:`quadturn.replay`): :data:`FRAME_SIGNALS` every ``every``
    communication steps from t = 0 (``outputs.replay_rate``, a grid of its own, independent of the observer's) and
    the state the run ended in. The frames are taken between steps, where the plant's outputs hold its state at
    ``t``; ``meta["terrain"]`` is the ground as built in DART, ``meta["end_s"]`` the time the run ended (later
    frames: :meth:`after_fall`)."""

    def __init__(self, plant, every: int, h: float, n_steps: int):
        every = max(int(every), 1, -(-n_steps // MAX_FRAMES))
        sl = plant.slices
        self.sizes = {s: sl[s].stop - sl[s].start for s in FRAME_SIGNALS}
        self.idx = np.concatenate([np.arange(sl[s].start, sl[s].stop) for s in FRAME_SIGNALS])
        self.every, self.h, self.src = every, h, plant.outputs
        self.data = np.zeros((n_steps // every + 3 + math.ceil(AFTER_FALL_S / (every * h)), 1 + self.idx.size))
        self.rows = 0
        t = plant.terrain
        self.meta = {"rate_hz": 1.0 / (every * h), "signals": self.sizes,
                     "terrain": {"boxes": [[list(c), list(s), y] for c, s, y in t.boxes()],
                                 "ground_top": float(t.ground_top()), "ground_size": float(t.spec.ground_size)}}

    def record(self, t: float) -> None:
        row = self.data[self.rows]
        row[0] = t
        np.take(self.src, self.idx, out=row[1:])
        self.rows += 1

    def finish(self, t: float) -> None:
        """Add the final state at ``t`` (the end of the run) unless it is recorded already or not finite."""
        if (self.rows == 0 or t > self.data[self.rows - 1, 0]) and np.isfinite(self.src[self.idx]).all():
            self.record(t)
        self.meta["end_s"] = t

    def after_fall(self, plant, t: float) -> None:
        """After a run that ended with a fall at ``t``: step ``plant`` alone with zero joint torques (motors off, as
        a robot's fall detection would switch them) until its trunk hits the terrain, at most :data:`AFTER_FALL_S`,
        recording frames on the grid and the impact, so the replay shows the fall's end. Nothing of the run's
        results depends on it; call it after the run."""
        saved = plant.fall_height, plant.fall_angle, plant.fall_on_trunk_contact
        plant.fall_height, plant.fall_angle, plant.fall_on_trunk_contact = -math.inf, 4.0, True  # FELL: trunk hit
        try:
            plant.set_tau(np.zeros(plant.INPUTS["tau"][0]))
            per_frame = self.every * max(1, round(self.h / plant.time_step))
            for j in range(1, math.ceil(AFTER_FALL_S / (self.every * self.h)) * per_frame + 1):
                status = plant.step()
                if status == 2:  # PlantStatus.DIVERGED
                    return
                if status == 1 or j % per_frame == 0:
                    self.record(t + j * plant.time_step)
                if status == 1:  # PlantStatus.FELL: the trunk on the terrain
                    return
        finally:
            plant.fall_height, plant.fall_angle, plant.fall_on_trunk_contact = saved

    def frames(self) -> dict:
        """``{"time": (n,), "pos": (n, 3), "rpy": (n, 3), "q": (n, 12), "contact": (n, 4), "meta": {...}}``, the
        mapping :func:`read_frames` returns."""
        d = self.data[: self.rows]
        out: dict = {"time": d[:, 0].copy()}
        j = 1
        for s, n in self.sizes.items():
            out[s] = d[:, j:j + n].copy()
            j += n
        out["meta"] = self.meta
        return out

    def write(self, path: Path) -> None:
        write_frames(path, self.frames())


def write_frames(path: Path, frames: dict) -> None:
    """``frames`` (see :meth:`FrameRecorder.frames`) as an ``.npz`` (float64 arrays, ``meta`` as JSON text) whose
    bytes depend on the frames only."""
    arrays = {k: np.ascontiguousarray(v, dtype=np.float64) for k, v in frames.items() if k != "meta"}
    arrays["meta"] = np.array(json.dumps(frames["meta"], sort_keys=True))
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf:
        for name, arr in arrays.items():
            info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            with zf.open(info, "w") as f:
                np.lib.format.write_array(f, arr, allow_pickle=False)


def read_frames(path: Path) -> dict:
    """The frames :func:`write_frames` wrote; ValueError when the file is not such a file."""
    try:
        with np.load(path, allow_pickle=False) as z:
            out = {k: z[k] for k in z.files}
        out["meta"] = json.loads(str(out["meta"]))
    except (KeyError, EOFError, ValueError, OSError, zipfile.BadZipFile, zlib.error) as e:
        raise ValueError(f"{path}: not a replay file ({e})") from None
    sizes = out["meta"].get("signals") if isinstance(out["meta"], dict) else None
    if not (isinstance(sizes, dict) and all(isinstance(sizes.get(s), int) for s in FRAME_SIGNALS)):
        raise ValueError(f"{path}: not a replay file (its meta does not give the signals' sizes)")
    n = len(out.get("time", ()))
    for s, width in (("time", None), *((s, sizes[s]) for s in FRAME_SIGNALS)):
        a = out.get(s)
        if a is None or a.dtype != np.float64 or a.shape != ((n,) if width is None else (n, width)):
            raise ValueError(f"{path}: not a replay file (no {s!r} of {n} frames)")
    return out
