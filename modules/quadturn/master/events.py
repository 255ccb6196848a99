"""Scenario events (libcosim's manipulator): timed ``set``/``bias`` of FMU variables and ``push`` on the trunk.

An event at time ``t_e`` is applied at the first communication point ``t_k = k h >= t_e`` (k = ceil(t_e / h), with
a 1e-9 relative tolerance so that 0.3 lands on step 300 at h = 1 ms), before the FMUs read their inputs for the
step that starts at ``t_k``: the outputs of that step already see it. Events at the same point apply in file
order.

- ``set`` / ``bias`` on an FMU input or tunable parameter. On a connected input they act on the value the
  connection delivers: ``set`` overrides it from then on (the connection is cut for that element), ``bias`` adds
  to it from then on (biases accumulate). On an unconnected input or a parameter they write the FMU variable once
  (``bias`` adds to its current value). Integer variables take whole numbers.
- ``push`` calls :meth:`quadturn.plant.Plant.push`: a world-frame force on the trunk for ``duration`` s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from quadturn.master.connections import ConnectionError_, Resolver
from quadturn.master.slave import Scalar, bounds, number_problem
from quadturn.scenario import CTRL, PLANT, Event


@dataclass
class Planned:
    """A checked event: when (step index), what, and on which scalars."""

    step: int
    event: Event
    field: str
    owner: str
    scalars: tuple[Scalar, ...]
    values: np.ndarray


def _values(ev: Event, n: int, field: str, scalars: tuple[Scalar, ...]) -> np.ndarray:
    v = ev.value
    if not all(s.numeric for s in scalars):
        raise ConnectionError_(f"{field}.target", f"{ev.target} is {scalars[0].type}: events set numeric variables "
                               "(a String or Binary parameter is set in fmus.<name>.parameters)")
    arr = np.array([float(v)] * n if not isinstance(v, list) else [float(a) for a in v])
    if arr.size != n:
        raise ConnectionError_(f"{field}.value", f"{ev.target} has {n} element(s), got {arr.size} value(s)")
    if not np.isfinite(arr).all():
        raise ConnectionError_(f"{field}.value", "must be finite")
    for s, a in zip(scalars, v if isinstance(v, list) else [v] * n, strict=True):
        # a set writes the value itself, a bias adds a number; plan() checks what results against [min, max]
        problem = f"{s.name}: a bias adds a number, got {a!r}" if ev.action == "bias" and isinstance(a, bool) \
            else number_problem(s, a if ev.action == "set" else float(a))
        if problem is not None:
            raise ConnectionError_(f"{field}.value", problem)
    return arr


def plan(events: list[Event], resolver: Resolver, h: float, n_steps: int,
         start_params: dict[str, dict[str, float]]) -> tuple[list[Planned], list[str]]:
    """Check the events against the FMUs and order them by application step; returns (planned, warnings).

    ``start_params`` maps FMU name -> {scalar name: value at start}; ``set``/``bias`` on parameters are replayed in
    time order to check every value against the variable's [min, max] before the run."""
    planned: list[Planned] = []
    warnings: list[str] = []
    for i, ev in enumerate(events):
        field = f"events[{i}]"
        step = max(0, math.ceil(ev.time / h - 1e-9))
        if ev.action == "push":
            planned.append(Planned(step, ev, field, PLANT, (), np.array([*ev.force, ev.duration], dtype=float)))
        else:
            try:
                ep = resolver.any_signal(ev.target)
            except ValueError as e:
                raise ConnectionError_(f"{field}.target", str(e)) from None
            if ep.owner == PLANT:
                raise ConnectionError_(f"{field}.target", f"{ev.target}: plant signals cannot be set; events on "
                                       "the plant are pushes (target: plant, action: push)")
            for s in ep.elements:
                if s.causality == "output" or (s.causality == "parameter" and s.variability != "tunable") \
                        or s.causality not in ("input", "parameter"):
                    what = f"a {s.variability} parameter" if s.causality == "parameter" else f"an {s.causality}" \
                        if s.causality in ("output", "input") else f"a {s.causality} variable"
                    raise ConnectionError_(f"{field}.target", f"{ev.target} is {what}: events can change inputs "
                                           "and tunable parameters")
            planned.append(Planned(step, ev, field, ep.owner, ep.elements,
                                   _values(ev, len(ep.elements), field, ep.elements)))
        if step >= n_steps:
            warnings.append(f"{field} at t = {ev.time} s is at or after the end of the run: never applied")
    planned.sort(key=lambda p: p.step)  # stable: same step keeps file order
    current = {k: dict(v) for k, v in start_params.items()}
    for p in planned:
        if p.owner == PLANT:
            continue
        for s, v in zip(p.scalars, p.values, strict=True):
            if s.causality == "parameter":
                cur = current.setdefault(p.owner, {}).get(s.name, s.start if s.start is not None else 0.0)
                new = v if p.event.action == "set" else cur + v
                current[p.owner][s.name] = new
            elif p.event.action == "set":
                new = v
            else:
                continue
            lo, hi = bounds(s)
            if (lo is not None and new < lo) or (hi is not None and new > hi):
                raise ConnectionError_(f"{p.field}.value", f"{s.name} would become {new}, outside "
                                       f"[{lo}, {hi}] {s.unit}".rstrip())
    return planned, warnings


def check_controller(planned: list[Planned], base: dict[str, object], robot=None) -> None:
    """Replay parameter events of the default controller through its own rules
    (:func:`quadturn.controller.params.validate`, with ``robot``'s defaults), e.g. r > b/2 after a change of
    radius."""
    from quadturn.controller import params

    defaults = params.defaults(robot)
    values = dict(base)
    for p in planned:
        if p.owner != CTRL or not any(s.causality == "parameter" for s in p.scalars):
            continue
        for s, v in zip(p.scalars, p.values, strict=True):
            name, _, idx = s.name.partition("[")
            if name not in values:
                values[name] = defaults[name]
            cur = values[name]
            if idx:
                j = int(idx.rstrip("]")) - 1
                vec = list(cur) if isinstance(cur, list | tuple) else [cur] * len(defaults[name])
                vec[j] = v if p.event.action == "set" else vec[j] + v
                values[name] = vec
            else:
                values[name] = v if p.event.action == "set" else float(cur) + v
        try:
            params.validate(values, robot)
        except ValueError as e:
            raise ConnectionError_(f"{p.field}.value", str(e)) from None
