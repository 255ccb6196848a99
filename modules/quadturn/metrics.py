"""Summary metrics of a run, computed from the recorded time series (the same arrays the CSV holds).

Definitions (angles in degrees in the summary):

- analysis window: samples with ``t >= 2 T`` (T = the controller's step period), i.e. after the first two gait
  periods; metrics that need it are ``null`` when the run ended before; ``analysis_window_s`` is its length (first
  to last sample);
- ``turn_radius_m``: geometric least-squares circle fit (Gauss-Newton from the algebraic Kasa fit) of the trunk
  origin's xy path (``plant.pos[1]``, ``plant.pos[2]``) in the window; ``turn_radius_error_pct`` =
  100 (r_fit - r) / r against the controller's ``radius`` (``null`` for a straight trot). Both are ``null`` unless
  the window is at least :data:`MIN_WINDOW_PERIODS` periods long and the trunk's heading turned by at least
  :data:`MIN_ARC_DEG` in it (``swept_arc_deg``, |the unwrapped yaw's change| over the window): the thresholds of
  :func:`unmeasurable`;
- ``not_measured``: {metric: why} for every metric that is ``null`` because the run cannot support it (shown as
  "n/a (why)" in tables and reports; a sweep's percentiles leave such runs out and count the others);
- ``path_length_m``: length of the trunk's xy path over the whole run, sampled at the output interval, the
  in-step sway included; ``distance_m`` is the same number under its former name (kept for compatibility);
- ``progress_m``: how far the trunk got along its route over the whole run, the paper's "distance traveled": for
  a circle the angle swept about the desired circle's centre (``r`` to the commanded side of the trunk's pose at
  t = 0) times ``r``, signed + in the commanded sense; for a straight trot the displacement along the initial
  heading;
- ``stuck_since_s``: the start of the last stretch, at least :data:`STUCK_PERIODS` periods long and reaching the
  run's end, in which every :data:`STUCK_PERIODS`-period window after the first two periods gained less than
  :data:`STUCK_FRACTION` of the commanded stride per period of progress (``null``: never stuck); the run's
  status is then ``stuck`` instead of ``completed``;
- ``yaw_rate_rms_error_deg_s``: RMS over the window's whole gait periods of the trunk's yaw rate against the rate
  the commanded circle and the measured forward speed imply (``turn_dir`` v / r, v the trunk's displacement
  along its mean heading over the period per second; 0 for a straight trot), each rate taken over one period
  (the trot's own in-step yaw wobble cancels);
- ``cost_of_transport``: positive mechanical joint power sum_i max(tau_i dq_i, 0), integrated over the window
  (left Riemann sum at the output interval, from ``plant.tau`` and ``plant.dq``), over m g times the window's
  progress (``null`` without those columns or without forward progress);
- ``foot_slip_m_per_m``: distance the stance feet slid in the window (sum over the feet of ``plant.slip``, the
  contact point's tangential speed, times the output interval: a left Riemann sum of the plant's per-step value)
  per metre of the window's progress;
- ``roll_rms_deg`` / ``roll_max_deg``: RMS / max |.| of the roll about the bank reference, ``roll - (-theta_b)``
  (``ctrl.theta_b`` is signed + into a left turn; the reference roll is -theta_b), in the window;
- ``pitch_rms_deg`` / ``pitch_max_deg``: RMS / max |.| of the pitch in the window;
- straight runs (``turn_dir`` 0): ``heading_drift_deg`` = unwrapped yaw at the end minus yaw at the window start;
  ``lateral_drift_m`` = displacement over the window perpendicular to the heading at the window start (``null``
  for a turn, and for a window shorter than :data:`MIN_WINDOW_PERIODS` periods).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

STUCK_PERIODS = 5
"""A trunk is stuck once it gains less than :data:`STUCK_FRACTION` of the stride per period over this many."""
STUCK_FRACTION = 0.1
MIN_WINDOW_PERIODS = 4
"""Shortest analysis window (gait periods) of a radius fit and of the drifts: in a 1 s window (a 3 s run) the trot's
in-step sway is larger than the arc's sagitta, so a fit gives any radius (flat_turn: 0.18 m for r = 1.5 m)."""
MIN_ARC_DEG = 60.0
"""Least heading change (deg) over the window for a radius fit. Measured on flat_turn (60 s): the fit of the window
up to t against the whole window's is at 45 deg of swept heading -9.9 % (r = 1.5 m) / -2.5 % (r = 8 m), at 60 deg
-5.0 % / -0.8 %, at 75 deg +0.6 % (r = 1.5 m), part of it the controller's own settling; a quarter circle would
refuse the envelope's r = 8 m runs at the paper's stride, which turn 93 deg in their 58 s window. A falling trot
may trace any curve without turning (paper_fixed_impedance: 6 deg before its fall at 9.3 s)."""
ROUTE_KEYS = ("progress_m", "path_length_m", "stuck_since_s", "yaw_rate_rms_error_deg_s", "cost_of_transport",
              "foot_slip_m_per_m")
"""The route metrics, in the order the summary, sweep rows and reports list them."""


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


def route_progress(t: np.ndarray, x: np.ndarray, y: np.ndarray, yaw: np.ndarray, *, radius: float,
                   turn_dir: int) -> np.ndarray:
    """Progress along the route at every sample (m, 0 at the first): the angle swept about the desired circle's
    centre times ``radius`` (+ in the commanded sense), or for ``turn_dir`` 0 the displacement along the first
    heading."""
    if t.size == 0:
        return np.zeros(0)
    c, s = math.cos(yaw[0]), math.sin(yaw[0])
    if turn_dir == 0 or not math.isfinite(radius):
        return c * (x - x[0]) + s * (y - y[0])
    cx, cy = x[0] - turn_dir * radius * s, y[0] + turn_dir * radius * c
    ang = np.unwrap(np.arctan2(y - cy, x - cx))
    return turn_dir * (ang - ang[0]) * radius


def stuck_since(t: np.ndarray, s: np.ndarray, *, period: float, stride: float) -> float | None:
    """:data:`STUCK_PERIODS`-period windows from ``2 period`` on: the start of the final run of windows, reaching
    the last one, that each gained less than ``STUCK_FRACTION stride`` per period of progress ``s``."""
    span = STUCK_PERIODS * period
    if not (math.isfinite(stride) and stride > 0 and t.size) or t[-1] - 2.0 * period < span - 1e-9:
        return None
    starts = np.flatnonzero((t >= 2.0 * period - 1e-9) & (t <= t[-1] - span + 1e-9))
    ends = np.searchsorted(t, t[starts] + span - 1e-9)
    stalled = s[ends] - s[starts] < STUCK_FRACTION * stride * STUCK_PERIODS
    if not stalled[-1]:
        return None
    moving = np.flatnonzero(~stalled)
    return float(t[starts[moving[-1] + 1 if moving.size else 0]])


def summarize(cols: Mapping[str, np.ndarray], *, radius: float, turn_dir: int, period: float,
              stride: float = math.nan, mass: float = math.nan, gravity: float = 9.81) -> dict[str, object]:
    """Metrics from recorded columns keyed by column name (``time``, ``plant.pos[1]``, ``plant.rpy[1]``,
    ``ctrl.theta_b``, ...); ``stride`` (l_f) for ``stuck_since_s``, ``mass`` (kg) for ``cost_of_transport``."""
    t = np.asarray(cols["time"], dtype=float)
    x, y = np.asarray(cols["plant.pos[1]"]), np.asarray(cols["plant.pos[2]"])
    roll, pitch, yaw = (np.asarray(cols[f"plant.rpy[{i}]"]) for i in (1, 2, 3))
    theta_b = np.asarray(cols["ctrl.theta_b"]) if "ctrl.theta_b" in cols else np.zeros_like(t)
    w = t >= 2.0 * period - 1e-9
    out: dict[str, object] = {"analysis_start_s": 2.0 * period, "samples": int(t.size),
                              "window_samples": int(w.sum())}
    out["distance_m"] = float(np.sum(np.hypot(np.diff(x), np.diff(y)))) if t.size > 1 else 0.0
    prog = route_progress(t, x, y, yaw, radius=radius, turn_dir=turn_dir)
    out["progress_m"] = float(prog[-1]) if t.size else 0.0
    out["path_length_m"] = out["distance_m"]
    out["stuck_since_s"] = stuck_since(t, prog, period=period, stride=stride)
    out.update(_effort(cols, t, w, prog, x, y, yaw, radius=radius, turn_dir=turn_dir, period=period,
                       mass=mass * gravity))
    desired = radius if turn_dir != 0 else math.inf
    out["desired_radius_m"] = _clean(desired)
    enough = int(w.sum()) >= 3
    span = float(t[w][-1] - t[w][0]) if enough else 0.0
    arc = float(np.degrees(abs(np.unwrap(yaw[w])[-1] - np.unwrap(yaw[w])[0]))) if enough else 0.0
    out["analysis_window_s"], out["swept_arc_deg"] = span, arc
    why = unmeasurable(span, arc, period=period, samples=int(w.sum()))
    if enough:
        xc, yc, r = fit_circle(x[w], y[w]) if why["radius"] is None else (math.nan, math.nan, math.nan)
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
    if turn_dir == 0 and why["drift"] is None:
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
    out["not_measured"] = _reasons(out, why, cols, turn_dir=turn_dir)
    return out


def unmeasurable(window_s: float, arc_deg: float, *, period: float, samples: int) -> dict[str, str | None]:
    """Why a window of ``window_s`` seconds (``samples`` samples) in which the heading turned ``arc_deg`` cannot
    support a radius fit (``radius``), the drifts (``drift``) or any windowed metric (``window``); None: it can.
    The thresholds: :data:`MIN_WINDOW_PERIODS`, :data:`MIN_ARC_DEG`."""
    need = MIN_WINDOW_PERIODS * period
    window = None if samples >= 3 else f"no samples after {2 * period:g} s"
    short = window or (f"window {window_s:.3g} s < {need:g} s" if window_s < need - 1e-9 else None)
    arc = None if arc_deg >= MIN_ARC_DEG else f"turned {arc_deg:.0f}° < {MIN_ARC_DEG:g}°"
    return {"window": window, "drift": short, "radius": short or arc}


def _reasons(out: dict[str, object], why: dict[str, str | None], cols: Mapping[str, np.ndarray], *,
             turn_dir: int) -> dict[str, str]:
    """{metric: why it is null} for the metrics the run cannot support."""
    straight = "straight trot: no desired radius"
    reasons = {"turn_radius_m": why["radius"], "circle_center_xy": why["radius"],
               "turn_radius_error_pct": straight if turn_dir == 0 else why["radius"],
               **dict.fromkeys(("heading_drift_deg", "lateral_drift_m", "forward_distance_m"),
                               "not a straight trot" if turn_dir != 0 else why["drift"]),
               **dict.fromkeys(("roll_rms_deg", "roll_max_deg", "pitch_rms_deg", "pitch_max_deg",
                                "yaw_rate_mean_deg_s"), why["window"]),
               "yaw_rate_rms_error_deg_s": why["window"] or "window < 1 gait period"}
    for key, need in (("cost_of_transport", ("plant.tau[1]", "plant.dq[1]")),
                      ("foot_slip_m_per_m", ("plant.slip[1]",))):
        missing = [c.split("[")[0] for c in need if c not in cols]
        reasons[key] = why["window"] or (f"no {', '.join(missing)} recorded" if missing else
                                         "no progress in the window")
    return {k: v for k, v in reasons.items() if v is not None and out.get(k) is None}


def _effort(cols: Mapping[str, np.ndarray], t: np.ndarray, w: np.ndarray, prog: np.ndarray, x: np.ndarray,
            y: np.ndarray, yaw: np.ndarray, *, radius: float, turn_dir: int, period: float,
            mass: float) -> dict[str, float | None]:
    """Yaw-rate tracking, cost of transport and foot slip over the window ``w`` (``mass``: m g)."""
    out: dict[str, float | None] = {"yaw_rate_rms_error_deg_s": None, "cost_of_transport": None,
                                    "foot_slip_m_per_m": None}
    idx = np.flatnonzero(w)
    if idx.size < 3:
        return out
    tw = t[idx]
    yw = np.unwrap(yaw[idx])
    ends = np.unique(np.searchsorted(tw, np.arange(tw[0], tw[-1] + 1e-9, period) - 1e-9))
    if ends.size >= 2:
        a, b = ends[:-1], ends[1:]
        span = tw[b] - tw[a]
        head = 0.5 * (yw[a] + yw[b])
        v = ((x[idx][b] - x[idx][a]) * np.cos(head) + (y[idx][b] - y[idx][a]) * np.sin(head)) / span
        want = turn_dir * v / radius if turn_dir != 0 else np.zeros_like(v)
        out["yaw_rate_rms_error_deg_s"] = _clean(math.degrees(_rms((yw[b] - yw[a]) / span - want)))
    gain = float(prog[idx[-1]] - prog[idx[0]])
    if gain <= 0:
        return out
    dt = np.diff(tw)
    tau = [f"plant.tau[{i}]" for i in range(1, 13)]
    dq = [f"plant.dq[{i}]" for i in range(1, 13)]
    if all(k in cols for k in tau + dq) and math.isfinite(mass) and mass > 0:
        power = sum(np.maximum(np.asarray(cols[a])[idx] * np.asarray(cols[b])[idx], 0.0)
                    for a, b in zip(tau, dq, strict=True))
        out["cost_of_transport"] = _clean(float(np.sum(power[:-1] * dt)) / (mass * gain))
    slip = [f"plant.slip[{b}]" for b in range(1, 5)]
    if all(k in cols for k in slip):
        slid = sum(float(np.sum(np.asarray(cols[k])[idx][:-1] * dt)) for k in slip)
        out["foot_slip_m_per_m"] = _clean(slid / gain)
    return out
