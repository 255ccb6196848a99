"""Labels a person reads: what a run differs in from its base, in words and units.

:func:`label` is the one labelling function of the sweep tables and report (a run or a group: its varied values),
``results.csv``'s ``label`` column and ``quadturn compare`` (what differs between the compared scenarios, from
:func:`differences`). A value is named by its dotted scenario path, as ``--set`` takes it::

    terrain {kind: random, seed: 5, max_height: 0.03, density: 4}  ->  "random, seed 5, bumps ≤ 3 cm, 4 boxes/m²"
    terrain {kind: flat}                                              ->  "flat"
    fmus.ctrl.parameters.radius 1.5 (turn_dir 1 here or in the base)  ->  "r = 1.5 m left"
    fmus.ctrl.parameters.mode 2                                       ->  "proposed (mode 2)"

Every terrain kind (flat, paper, random) and field, the ``relative`` values (r in body lengths L, heights in %
of the stance height), ``robot.model`` and the robot's options, the motor model, the
sensor models, events (a push: force, direction, duration), the controller's parameters (with the unit of
:data:`quadturn.controller.variables.PARAMETERS`), the steps, the duration and the seeds have words; any other
path is ``path = value``. The full values stay in the machine-readable columns and the HTML tooltips.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Iterable, Mapping
from typing import Any

MODE_NAMES = {0: "fixed impedance", 1: "variable impedance", 2: "proposed"}
"""The controller modes (``fmus.ctrl.parameters.mode``) by the paper's names."""
CTRL = "fmus.ctrl.parameters."
_EVENT = re.compile(r"events\[(\d+)\](?:\.(\w+))?$")
_WHOLE = ("terrain", "robot.actuator", "sensors", "events")
"""Paths whose value is compared and described as one (a terrain is one ground, not a list of fields)."""


def _num(v: Any) -> str:
    if isinstance(v, bool) or not isinstance(v, int | float):
        return _text(v)
    return f"{v:g}" if isinstance(v, float) else str(v)


def _text(v: Any) -> str:
    if isinstance(v, str):
        return v
    return json.dumps(v, separators=(", ", ": "))


def _length(v: Any) -> str:
    """A length in m, or in cm below 10 cm."""
    if isinstance(v, int | float) and not isinstance(v, bool) and 0 < abs(v) < 0.1:
        return f"{100 * v:.4g} cm"
    return f"{_num(v)} m"


def mode_name(v: Any) -> str:
    """``proposed (mode 2)``; an unknown mode as ``mode v``."""
    try:
        return f"{MODE_NAMES[int(v)]} (mode {int(v)})"
    except (KeyError, TypeError, ValueError):
        return f"mode {_text(v)}"


def _direction(v: Any) -> str:
    try:
        return {1: "left", -1: "right", 0: "straight"}[int(v)]
    except (KeyError, TypeError, ValueError):
        return f"turn_dir {_text(v)}"


_TERRAIN = {
    "seed": "seed {n}", "max_height": "bumps ≤ {len}", "density": "{n} boxes/m²", "extent": "{twice} m square",
    "min_size": "boxes ≥ {len}", "max_size": "boxes ≤ {len}", "clear_radius": "flat within {len}",
    "radius": "around r = {n} m", "direction": "{dir} turn", "bump_length": "bumps {len} long",
    "bump_width": "{len} wide", "bump_steps": "{n} steps", "bump_run": "{len} per step",
    "first_angle": "first bump at {deg}°", "bump_scale": "bumps x {n}", "ground_size": "{n} m ground",
    "friction": "μ = {n}",
    "friction_static": "μ static = {n}", "contact_solver": "{upper} contacts",
}
"""Words of each terrain field (:class:`quadturn.plant.terrain.TerrainSpec`): ``{n}`` the number, ``{len}`` a
length (cm below 10 cm), ``{twice}`` twice the number, ``{deg}`` radians in degrees, ``{dir}`` left/right."""


def _terrain_field(key: str, v: Any) -> str:
    if key not in _TERRAIN:
        return f"{key} = {_text(v)}"
    if key == "friction_static" and v is None:
        return "one μ"
    number = isinstance(v, int | float) and not isinstance(v, bool)
    return _TERRAIN[key].format(n=_num(v), len=_length(v), twice=_num(2 * v) if number else _text(v),
                                deg=f"{math.degrees(v):.4g}" if number else _text(v), dir=_direction(v),
                                upper=v.upper() if isinstance(v, str) else _text(v))


_TERRAIN_ORDER = tuple(_TERRAIN)


def terrain(t: Any) -> str:
    """A terrain mapping in words: its kind, then each field it gives (``random, seed 5, bumps ≤ 3 cm``)."""
    if not isinstance(t, Mapping):
        return f"terrain {_text(t)}"
    kind = t.get("kind", "flat")
    head = "paper terrain (Fig. 17)" if kind == "paper" else _text(kind)
    keys = sorted((k for k in t if k != "kind"), key=lambda k: (_TERRAIN_ORDER.index(k) if k in _TERRAIN_ORDER
                                                                else len(_TERRAIN_ORDER), str(k)))
    return ", ".join([head, *(_terrain_field(k, t[k]) for k in keys)])


_ROBOT_UNITS = {"max_height": "bumps ≤ {pct} % of stance", "bump_height": "tallest bump {pct} % of stance",
                "density": "{n} boxes/L²"}
"""Words of the ``relative.terrain`` fields that are not lengths (those are in body lengths L)."""


def relative_terrain(t: Any) -> str:
    """A ``relative.terrain`` mapping in words: heights in % of the stance height, lengths in L."""
    if not isinstance(t, Mapping):
        return f"terrain {_text(t)}"
    from quadturn.scenario import RELATIVE_LENGTHS

    parts = []
    for k, v in t.items():
        if k == "kind":
            continue
        if k in _ROBOT_UNITS and isinstance(v, int | float) and not isinstance(v, bool):
            parts.append(_ROBOT_UNITS[k].format(pct=f"{100 * v:g}", n=_num(v)))
        elif k in RELATIVE_LENGTHS:
            parts.append(f"{k} {_num(v)} L")
        else:
            parts.append(_terrain_field(k, v))
    kind = t.get("kind", "flat")
    return ", ".join(["paper-like terrain" if kind == "paper" else _text(kind), *parts])


def robot(r: Any) -> str:
    """A ``robot`` mapping in words: ``robot solo12, primitives collision shapes``."""
    if not isinstance(r, Mapping):
        return f"robot {_text(r)}"
    parts = [_PATHS["robot.model"](r.get("model", "hunter"))]
    parts += [_ROBOT[k].format(_num(v)) if k in _ROBOT else f"{k} = {_text(v)}" for k, v in r.items() if k != "model"]
    return ", ".join(parts)


def actuator(a: Any) -> str:
    """The motor model in words (``{}``: the ideal motor)."""
    if not isinstance(a, Mapping):
        return f"actuator {_text(a)}"
    parts = []
    if a.get("no_load_speed") is not None:
        parts.append(f"{_num(a['no_load_speed'])} rad/s no-load")
    if a.get("lag"):
        parts.append(f"lag {1000 * a['lag']:.4g} ms" if isinstance(a["lag"], int | float) else _text(a["lag"]))
    if a.get("delay"):
        parts.append(f"dead time {_num(a['delay'])} steps")
    parts += [f"{k} = {_text(v)}" for k, v in a.items() if k not in ("no_load_speed", "lag", "delay")]
    return "motor: " + ", ".join(parts) if parts else "ideal motor"


def sensors(models: Any) -> str:
    """Sensor models in words, by kind: ``noise rpy 0.0044, dq 0.02; delay 1 step on 5 inputs``."""
    if not isinstance(models, list):
        return f"sensors {_text(models)}"
    if not models:
        return "exact sensors"
    kinds: dict[str, list[tuple[str, Any]]] = {}
    for m in models:
        if not isinstance(m, Mapping):
            return f"sensors {_text(models)}"
        name = str(m.get("connection", "?")).removeprefix("ctrl.")
        kinds.setdefault(str(m.get("kind", "?")), []).append((name, m.get("value")))
    parts = []
    for kind, items in kinds.items():
        values = {_text(v) for _, v in items}
        def unit(v: Any, kind: str = kind) -> str:
            return (" step" if v == 1 else " steps") if kind == "delay" else ""

        if len(values) == 1 and len(items) > 1:
            parts.append(f"{kind} {_num(items[0][1])}{unit(items[0][1])} on {len(items)} inputs")
        else:
            parts.append(f"{kind} " + ", ".join(f"{n} {_num(v)}{unit(v)}" for n, v in items))
    return "sensors: " + "; ".join(parts)


def _push(force: Any = None, duration: Any = None) -> str:
    words = "push"
    if isinstance(force, list) and len(force) == 3 and all(isinstance(f, int | float) for f in force):
        words += f" {math.hypot(force[0], force[1], force[2]):.4g} N"
        if math.hypot(force[0], force[1]) > 0:
            words += f" toward {math.degrees(math.atan2(force[1], force[0])) % 360:.4g}°"
        if force[2]:
            words += f" ({_num(force[2])} N up)"
    elif force is not None:
        words += f" force {_text(force)}"
    if isinstance(duration, int | float) and not isinstance(duration, bool):
        words += f" for {duration:g} s"
        if isinstance(force, list) and len(force) == 3 and all(isinstance(f, int | float) for f in force):
            words += f" ({math.hypot(*force) * duration:.3g} N s)"
    return words


def event(e: Any) -> str:
    """One event in words (``push 200 N toward 90° for 0.1 s (20 N s) at 20 s``, ``at 30 s set ctrl.radius = 2``)."""
    if not isinstance(e, Mapping):
        return f"event {_text(e)}"
    at = f" at {_num(e.get('time'))} s" if "time" in e else ""
    if e.get("action") == "push":
        return _push(e.get("force"), e.get("duration")) + at
    how = {"set": "=", "bias": "+="}.get(str(e.get("action")), str(e.get("action")))
    return f"{at.strip() or 'event'}: {e.get('target', '?')} {how} {_num(e.get('value'))}"


def _parameter(name: str, v: Any) -> str:
    if name == "mode":
        return mode_name(v)
    if name == "comp_enable":
        return "compensation " + ("on" if v else "off")
    if name == "turn_dir":
        return _direction(v)
    from quadturn.controller.variables import PARAMETERS

    unit = next((p.unit for p in PARAMETERS if p.name == name), "1")
    return f"{name} = {_num(v)}" + (f" {unit}" if unit != "1" and not isinstance(v, str) else "")


_PATHS = {
    "duration": lambda v: f"{_num(v)} s run",
    "seed": lambda v: f"seed {_num(v)}",
    "robot.model": lambda v: f"robot {str(v).replace(chr(92), '/').rsplit('/', 1)[-1]}",
    "robot.actuator": actuator,
    "sensors": sensors,
    "terrain": terrain,
    "robot": robot,
    "relative.terrain": relative_terrain,
    "relative.stride": lambda v: f"stride {_num(v)} x default",
    "outputs.interval": lambda v: f"output every {_num(v)} s",
    "outputs.replay_rate": lambda v: "no replay" if not v else f"replay {_num(v)} frames/s",
    "steps.communication": lambda v: f"communication step {1000 * v:g} ms" if isinstance(v, int | float)
    else _text(v),
    "steps.plant": lambda v: f"plant step {1000 * v:g} ms" if isinstance(v, int | float) else _text(v),
    "events": lambda v: "no events" if v == [] else "; ".join(event(e) for e in v) if isinstance(v, list)
    else _text(v),
}
_ROBOT = {"detector": "{} collision detector", "crop": "crop {}", "collision": "{} collision shapes",
          "joint_friction": "joint friction {}", "yaw0": "start yaw {} rad", "fall_height": "falls below {} m",
          "fall_angle": "falls beyond {} rad",
          "stance_height": "stance {} m",
          "actuator.no_load_speed": "{} rad/s no-load", "actuator.lag": "motor lag {} s",
          "actuator.delay": "dead time {} steps"}


def decode(v: Any) -> Any:
    """A value as read back from a CSV or table cell: a JSON list or mapping string is parsed."""
    if isinstance(v, str) and v[:1] in "[{":
        try:
            return json.loads(v)
        except ValueError:
            return v
    return v


def _lookup(data: Mapping[str, Any] | None, path: str) -> Any:
    """The value at dotted ``path`` in nested ``data`` (None when absent)."""
    node: Any = data
    for part in path.split("."):
        if not isinstance(node, Mapping) or part not in node:
            return None
        node = node[part]
    return node


def label(changes: Mapping[str, Any], context: Mapping[str, Any] | None = None) -> str:
    """``changes`` ({dotted path: value}, in order) as one label, e.g. ``proposed (mode 2), random, seed 5, bumps
    ≤ 3 cm, 4 boxes/m², r = 1.5 m left``. ``context`` (the base scenario's nested mapping) supplies the turning
    direction of a changed radius; a radius and a direction given together are one part. Empty: ``base``."""
    changes = {k: decode(v) for k, v in changes.items()}
    parts: list[str] = []
    pushes: dict[int, dict[str, Any]] = {}
    for path, v in changes.items():
        if path.startswith(CTRL):
            name = path[len(CTRL):]
            if name == "radius":
                d = changes.get(CTRL + "turn_dir", _lookup(context, CTRL + "turn_dir"))
                parts.append(f"r = {_num(v)} m" + (f" {_direction(d)}" if d is not None else ""))
            elif name == "turn_dir" and (CTRL + "radius" in changes or "relative.radius" in changes):
                continue
            else:
                parts.append(_parameter(name, v))
        elif path == "relative.radius":
            d = changes.get(CTRL + "turn_dir", _lookup(context, CTRL + "turn_dir"))
            parts.append(f"r = {_num(v)} L" + (f" {_direction(d)}" if d is not None else ""))
        elif path in _PATHS:
            parts.append(_PATHS[path](v))
        elif path.startswith("terrain."):
            key = path[len("terrain."):]
            parts.append(_terrain_field(key, v) if key in _TERRAIN else f"terrain {key} = {_text(v)}")
        elif path.startswith("robot.") and path[len("robot."):] in _ROBOT:
            parts.append(_ROBOT[path[len("robot."):]].format(_num(v)))
        elif (m := _EVENT.match(path)) and (m.group(2) in (None, "force", "duration")):
            i = int(m.group(1))
            if m.group(2) is None:
                parts.append(event(v))
                continue
            if i not in pushes:
                pushes[i] = {}
                parts.append(f"\0push{i}")
            pushes[i][m.group(2)] = v
        else:
            parts.append(f"{path} = {_text(v)}")
    parts = [_push(**pushes[int(p[5:])]) if p.startswith("\0push") else p for p in parts]
    return ", ".join(parts) if parts else "base"


def _leaves(data: Any, prefix: str = "") -> dict[str, Any]:
    """Dotted path -> value of a nested mapping, the :data:`_WHOLE` paths and lists kept whole."""
    if not isinstance(data, Mapping) or prefix.rstrip(".") in _WHOLE:
        return {prefix.rstrip("."): data}
    out: dict[str, Any] = {}
    for k, v in data.items():
        out.update(_leaves(v, f"{prefix}{k}."))
    return out


def differences(scenarios: Iterable[Mapping[str, Any]], ignore: tuple[str, ...] = ("description",)) \
        -> list[dict[str, Any]]:
    """For each of several scenario mappings, {path: value} of the paths whose value is not the same in all
    (a path one of them lacks counts as differing), in the first one's order."""
    flat = [_leaves(s) for s in scenarios]
    paths = list(dict.fromkeys(p for f in flat for p in f))
    varied = [p for p in paths if p not in ignore
              and any(f.get(p, _MISSING) != flat[0].get(p, _MISSING) for f in flat[1:])]
    return [{p: f[p] for p in varied if p in f} for f in flat]


_MISSING = object()
