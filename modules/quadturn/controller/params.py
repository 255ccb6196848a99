"""Controller parameters: defaults from the variables table, validation, packing into the vector p of ctrl_step."""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from quadturn.controller.variables import MODE_FIXED, MODE_PROPOSED, PARAMETERS, parameters
from quadturn.robot import RobotDescription

_BY_NAME = {v.name: v for v in PARAMETERS}


def _table(robot: RobotDescription | None):
    return PARAMETERS if robot is None else parameters(robot)


def defaults(robot: RobotDescription | None = None) -> dict[str, float | tuple[float, ...]]:
    """Parameter name -> default (a float, or a tuple for vector parameters) for ``robot`` (None: the default
    robot)."""
    return {v.name: (v.starts if v.size > 1 else v.starts[0]) for v in _table(robot)}


def validate(values: Mapping[str, object],
             robot: RobotDescription | None = None) -> dict[str, float | tuple[float, ...]]:
    """Merge ``values`` over ``robot``'s defaults and check them; raise ValueError naming the first bad parameter.

    Checks: known name, right size, finite, inside the table's [min, max], integers where the table says so, and
    the relations the equations need: T > 0 (eqs. 1-3), r > b/2 (eq. 4 and 6), M > 0 and K > 0 (eq. 11),
    K_min < K_max (eq. 13), stance depth inside the leg's reach."""
    merged = defaults(robot)
    for name, value in values.items():
        if name not in _BY_NAME:
            raise ValueError(f"unknown controller parameter {name!r}; known: {', '.join(_BY_NAME)}")
        var = _BY_NAME[name]
        arr = np.atleast_1d(np.asarray(value, dtype=float))
        if arr.size == 1 and var.size > 1:
            arr = np.full(var.size, arr[0])
        if arr.size != var.size:
            raise ValueError(f"parameter {name!r} needs {var.size} values, got {arr.size}")
        merged[name] = tuple(float(a) for a in arr) if var.size > 1 else float(arr[0])
    for name, var in _BY_NAME.items():
        for a in np.atleast_1d(merged[name]):
            if not math.isfinite(a):
                raise ValueError(f"parameter {name!r} must be finite, got {a}")
            if var.type != "Real" and a != round(a):
                raise ValueError(f"parameter {name!r} must be an integer, got {a}")
            if not var.min <= a <= var.max:
                raise ValueError(f"parameter {name!r} = {a} outside [{var.min}, {var.max}] ({var.unit})")
    m = merged

    def need(ok: bool, name: str, what: str) -> None:
        if not ok:
            raise ValueError(f"parameter {name!r} = {m[name]}: {what}")

    need(m["period"] > 0, "period", "the step period T must be > 0")
    need(m["radius"] > 0.5 * m["body_width"], "radius", f"r must exceed b/2 = {0.5 * m['body_width']} m")
    need(m["imp_M"] > 0, "imp_M", "the admittance mass M must be > 0")
    need(m["imp_K"] > 0, "imp_K", "the admittance stiffness K must be > 0")
    need(m["imp_K_min"] < m["imp_K_max"], "imp_K_min", "must be below imp_K_max")
    drop = robot.hip_drop if robot is not None else 0.0
    reach = m["thigh"] + m["shank"] + drop if drop else m["thigh"] + m["shank"]
    need(m["stance_height"] < reach, "stance_height",
         "must be below thigh + shank" + (f" + the hip drop {drop:.6g} m" if drop else ""))
    need(m["mode"] in (MODE_FIXED, 1, MODE_PROPOSED), "mode", "must be 0, 1 or 2")
    return merged


def vector(values: Mapping[str, object] | None = None, robot: RobotDescription | None = None) -> np.ndarray:
    """The validated parameter vector p in table order."""
    merged = validate(values or {}, robot)
    return np.concatenate([np.atleast_1d(np.asarray(merged[v.name], dtype=float)) for v in PARAMETERS])
