"""Sensor models on the connections into an FMU: delay, bias, random walk, white noise and quantisation.

Per communication step ``k`` and sensed input element, after the gather and before the events' overrides::

    v = x[k - d]                     # delay d steps (a ring buffer; before step d: the first value)
    v = v + a[k]                     # a = (bias + random walk) + white noise, drawn per block of steps
    v = floor(v / q + 0.5) q         # quantisation, when q > 0

The additive term is drawn in Python, :data:`BLOCK` steps at a time, from one seeded ``numpy`` Generator per
element and kind (scenario ``seed`` and the element's name), into the array both backends read: ``algorithm.c``
asks for the next block when it reaches its end, so the C and the Python loop give the same bits.
"""

from __future__ import annotations

import ctypes
import math
import zlib

import numpy as np

from quadturn.scenario import PLANT, Scenario, ScenarioError

BLOCK = 1000
"""Steps of noise drawn at once."""
_KIND_CODE = {"noise": 1, "random_walk": 2}


class QtSense(ctypes.Structure):
    """Mirror of ``algorithm.c``'s ``qt_sense``."""

    _fields_ = [("n", ctypes.c_size_t), ("index", ctypes.c_void_p), ("delay", ctypes.c_void_p),
                ("roff", ctypes.c_void_p), ("ring", ctypes.c_void_p), ("quant", ctypes.c_void_p),
                ("add", ctypes.c_void_p), ("k0", ctypes.c_void_p), ("rows", ctypes.c_long),
                ("primed", ctypes.c_void_p)]


class FmuSensing:
    """The sensor models on one FMU's inputs: ``index`` their positions in its input buffer, per element the
    delay (steps), quantum, bias and the noise and random-walk sigmas; ``labels`` name the elements (seeds)."""

    def __init__(self, index, delay, quant, bias, noise, walk, labels, seed: int, h: float):
        self.index = np.asarray(index, dtype=np.intp)
        self.delay = np.asarray(delay, dtype=np.int_)
        self.quant = np.asarray(quant, dtype=np.float64)
        self.bias = np.asarray(bias, dtype=np.float64)
        self.noise = np.asarray(noise, dtype=np.float64)
        self.walk_sigma = np.asarray(walk, dtype=np.float64) * math.sqrt(h)
        n = self.index.size
        self.roff = np.concatenate(([0], np.cumsum(self.delay + 1)[:-1])).astype(np.int_)
        self.ring = np.zeros(int(np.sum(self.delay + 1)) or 1)
        self.add = np.zeros((BLOCK, n))
        self.k0 = np.array([-BLOCK], dtype=np.int_)
        self.primed = np.zeros(1, dtype=np.intc)
        self._walk = np.zeros(n)
        self._rng = {(j, kind): np.random.default_rng([seed, zlib.crc32(lab.encode()), code])
                     for j, lab in enumerate(labels) for kind, code in _KIND_CODE.items()}
        self._dmask = self.delay > 0
        self._qmask = self.quant > 0
        self.struct = QtSense(n, self.index.ctypes.data, self.delay.ctypes.data, self.roff.ctypes.data,
                              self.ring.ctypes.data, self.quant.ctypes.data, self.add.ctypes.data,
                              self.k0.ctypes.data, BLOCK, self.primed.ctypes.data)

    def refill(self, k: int) -> None:
        """Draw the block of steps holding ``k`` (blocks come in order, from the first)."""
        k0 = (k // BLOCK) * BLOCK
        if k0 != self.k0[0] + BLOCK:
            raise RuntimeError(f"sensor noise block at step {k0} after the one at {self.k0[0]}")
        for j in range(self.index.size):
            col = np.full(BLOCK, self.bias[j])
            if self.walk_sigma[j] > 0:
                inc = self.walk_sigma[j] * self._rng[j, "random_walk"].standard_normal(BLOCK)
                w = np.cumsum(np.concatenate(([self._walk[j]], inc)))[1:]
                self._walk[j] = w[-1]
                col = col + w
            if self.noise[j] > 0:
                col = col + self.noise[j] * self._rng[j, "noise"].standard_normal(BLOCK)
            self.add[:, j] = col
        self.k0[0] = k0

    def apply(self, k: int, inputs: np.ndarray) -> None:
        """The models on the gathered ``inputs`` of step ``k``, in place (``algorithm.c``'s reference)."""
        if not self.k0[0] <= k < self.k0[0] + BLOCK:
            self.refill(k)
        v = inputs[self.index]
        dm = self._dmask
        if dm.any():
            d1 = self.delay[dm] + 1
            off = self.roff[dm]
            if not self.primed[0]:
                self.ring[np.repeat(off, d1) + np.concatenate([np.arange(n) for n in d1])] = np.repeat(v[dm], d1)
                self.primed[0] = 1
            self.ring[off + k % d1] = v[dm]
            v[dm] = self.ring[off + (k + 1) % d1]
        v = v + self.add[k - self.k0[0]]
        qm = self._qmask
        if qm.any():
            v[qm] = np.floor(v[qm] / self.quant[qm] + 0.5) * self.quant[qm]
        inputs[self.index] = v


def plan(sc: Scenario, resolver, plans) -> dict[str, FmuSensing]:
    """The scenario's ``sensors`` resolved against the connected inputs of each FMU (``plans``: name ->
    ``_FmuPlan``); raises :class:`~quadturn.scenario.ScenarioError` naming the entry's field."""
    per: dict[str, dict[int, dict[str, tuple[float, str]]]] = {}
    for i, m in enumerate(sc.sensors):
        fld = f"sensors[{i}].connection"
        try:
            ep = resolver.target(m.connection)
        except ValueError as e:
            raise ScenarioError(sc.file, fld, str(e)) from None
        if ep.owner == PLANT:
            raise ScenarioError(sc.file, fld, "sensor models act on connections into an FMU; the motors' model is "
                                "robot.actuator")
        inputs = plans[ep.owner].inputs
        vals = m.value if isinstance(m.value, list) else [m.value] * ep.size
        if len(vals) != ep.size:
            raise ScenarioError(sc.file, f"sensors[{i}].value", f"{m.connection} has {ep.size} elements, got "
                                f"{len(vals)} values")
        for s, v in zip(ep.elements, vals, strict=True):
            if s not in inputs:
                raise ScenarioError(sc.file, fld, f"{ep.owner}.{s.name} is not driven by a connection")
            models = per.setdefault(ep.owner, {}).setdefault(inputs.index(s), {})
            if m.kind in models:
                raise ScenarioError(sc.file, f"sensors[{i}].kind", f"{ep.owner}.{s.name} already has a {m.kind} "
                                    f"model ({models[m.kind][1]})")
            models[m.kind] = (float(v), f"sensors[{i}]")
    out = {}
    for name, elems in per.items():
        idx = sorted(elems)
        get = [{k: v for k, (v, _) in elems[j].items()} for j in idx]
        labels = [f"{name}.{plans[name].inputs[j].name}" for j in idx]
        out[name] = FmuSensing(idx, [int(g.get("delay", 0)) for g in get], [g.get("quantization", 0.0) for g in get],
                               [g.get("bias", 0.0) for g in get], [g.get("noise", 0.0) for g in get],
                               [g.get("random_walk", 0.0) for g in get], labels, sc.seed, sc.steps.communication)
    return out
