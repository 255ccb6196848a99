"""Summary metrics of a run, computed from the recorded time series (the same arrays the CSV holds).

Definitions (angles in degrees in the summary):

- analysis window: samples with ``t >= 2 T`` (T = the controller's step period), i.e. after the first two gait
  periods; metrics that need it are ``null`` when the run ended before;
- ``turn_radius_m``: geometric least-squares circle fit (Gauss-Newton from the algebraic Kasa fit) of the trunk
  origin's xy path (``plant.pos[1]``, ``plant.pos[2]``) in the window; ``turn_radius_error_pct`` =
  100 (r_fit - r) / r against the controller's ``radius`` (``null`` for a straight trot);
- ``distance_m``: length of the trunk's xy path over the whole run, sampled at the output interval;
- ``roll_rms_deg`` / ``roll_max_deg``: RMS / max |.| of the roll about the bank reference, ``roll - (-theta_b)``
  (``ctrl.theta_b`` is signed + into a left turn; the reference roll is -theta_b), in the window;
- ``pitch_rms_deg`` / ``pitch_max_deg``: RMS / max |.| of the pitch in the window;
- straight runs (``turn_dir`` 0): ``heading_drift_deg`` = unwrapped yaw at the end minus yaw at the window start;
  ``lateral_drift_m`` = displacement over the window perpendicular to the heading at the window start.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np


def fit_circle(x: np.ndarray, y: np.ndarray, iterations: int = 50) -> tuple[float, float, float]:
    """Least-squares circle (xc, yc, r) through points: Kasa's algebraic fit refined by Gauss-Newton on the
    geometric distances. Returns r = inf for (nearly) collinear points."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    if x.size < 3:
        return math.nan, math.nan, math.nan
    mx, my = x.mean(), y.mean()
    u, v = x - mx, y - my
    scale = max(float(np.sqrt(np.mean(u * u + v * v))), 1e-12)
    u, v = u / scale, v / scale
    a = np.column_stack([u, v, np.ones_like(u)])
    b = u * u + v * v
    sol, *_ = np.linalg.lstsq(a, b, rcond=None)
    cu, cv = sol[0] / 2, sol[1] / 2
    r2 = sol[2] + cu * cu + cv * cv
    if not math.isfinite(r2) or r2 <= 0 or math.hypot(cu, cv) > 1e6:
        return math.inf, math.inf, math.inf
    r = math.sqrt(r2)
    for _ in range(iterations):
        du, dv = u - cu, v - cv
        d = np.sqrt(du * du + dv * dv)
        d = np.where(d < 1e-12, 1e-12, d)
        res = d - r
        jac = np.column_stack([-du / d, -dv / d, -np.ones_like(d)])
        step, *_ = np.linalg.lstsq(jac, -res, rcond=None)
        cu, cv, r = cu + step[0], cv + step[1], r + step[2]
        if np.abs(step).max() < 1e-12:
            break
    if r > 1e6:
        return math.inf, math.inf, math.inf
    return float(mx + cu * scale), float(my + cv * scale), float(abs(r) * scale)


def _rms(a: np.ndarray) -> float:
    return float(np.sqrt(np.mean(a * a))) if a.size else math.nan


def _clean(v: float) -> float | None:
    return None if v is None or not math.isfinite(v) else float(v)


def summarize(cols: Mapping[str, np.ndarray], *, radius: float, turn_dir: int, period: float) -> dict[str, object]:
    """Metrics from recorded columns keyed by column name (``time``, ``plant.pos[1]``, ``plant.rpy[1]``,
    ``ctrl.theta_b``, ...)."""
    t = np.asarray(cols["time"], dtype=float)
    x, y = np.asarray(cols["plant.pos[1]"]), np.asarray(cols["plant.pos[2]"])
    roll, pitch, yaw = (np.asarray(cols[f"plant.rpy[{i}]"]) for i in (1, 2, 3))
    theta_b = np.asarray(cols["ctrl.theta_b"]) if "ctrl.theta_b" in cols else np.zeros_like(t)
    w = t >= 2.0 * period - 1e-9
    out: dict[str, object] = {"analysis_start_s": 2.0 * period, "samples": int(t.size),
                              "window_samples": int(w.sum())}
    out["distance_m"] = float(np.sum(np.hypot(np.diff(x), np.diff(y)))) if t.size > 1 else 0.0
    desired = radius if turn_dir != 0 else math.inf
    out["desired_radius_m"] = _clean(desired)
    enough = int(w.sum()) >= 3
    if enough:
        xc, yc, r = fit_circle(x[w], y[w])
        out["turn_radius_m"] = _clean(r)
        out["circle_center_xy"] = [xc, yc] if math.isfinite(r) else None
        out["turn_radius_error_pct"] = _clean(100.0 * (r - radius) / radius) if turn_dir != 0 else None
        rel = np.degrees(roll[w] + theta_b[w])
        out["roll_rms_deg"] = _rms(rel)
        out["roll_max_deg"] = float(np.abs(rel).max())
        p = np.degrees(pitch[w])
        out["pitch_rms_deg"] = _rms(p)
        out["pitch_max_deg"] = float(np.abs(p).max())
        yw = np.unwrap(yaw[w])
        out["yaw_rate_mean_deg_s"] = _clean(float(np.degrees(yw[-1] - yw[0]) / (t[w][-1] - t[w][0]))) \
            if t[w][-1] > t[w][0] else None
    else:
        for key in ("turn_radius_m", "circle_center_xy", "turn_radius_error_pct", "roll_rms_deg", "roll_max_deg",
                    "pitch_rms_deg", "pitch_max_deg", "yaw_rate_mean_deg_s"):
            out[key] = None
    if turn_dir == 0 and enough:
        yw = np.unwrap(yaw[w])
        out["heading_drift_deg"] = float(np.degrees(yw[-1] - yw[0]))
        h0 = yw[0]
        dx, dy = x[w][-1] - x[w][0], y[w][-1] - y[w][0]
        out["lateral_drift_m"] = float(-math.sin(h0) * dx + math.cos(h0) * dy)
        out["forward_distance_m"] = float(math.cos(h0) * dx + math.sin(h0) * dy)
    else:
        out["heading_drift_deg"] = None
        out["lateral_drift_m"] = None
        out["forward_distance_m"] = None
    return out
