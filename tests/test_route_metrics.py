"""The route metrics of issue 26 (progress, path length, stuck, yaw-rate tracking, cost of transport, foot slip):
known answers on constructed motions, each recomputed with numpy from a real run's timeseries.csv, a run stuck
against a box, and the status, sweep and report plumbing."""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest
from test_cli import ROOT
from test_cli import _run as quadturn

from quadturn import metrics

V, R, T, STRIDE, MASS = 0.1, 1.5, 1.0, 0.1, 24.0
DT = 0.01


def _circle(duration: float = 30.0, sway: float = 0.02, yaw_wobble: float = 0.0, slip: float = 0.0,
            hold_from: float = math.inf) -> dict[str, np.ndarray]:
    """A trunk on the r = 1.5 m left circle at 0.1 m/s (centre (0, 1.5), from the origin heading +x) with a radial
    sway of ``sway`` m at the step frequency, its yaw off the circle's tangent by ``yaw_wobble`` cos(pi t) rad,
    every foot in contact and sliding at ``slip`` m/s, the first six joints each doing 1 W; held still from
    ``hold_from``."""
    t = np.arange(0.0, duration + 1e-9, DT)
    moving = np.minimum(t, hold_from)
    phi = V * moving / R
    rad = R + sway * np.sin(2 * math.pi * 2.0 * t)
    cols = {"time": t, "plant.pos[1]": rad * np.sin(phi), "plant.pos[2]": R - rad * np.cos(phi),
            "plant.rpy[1]": np.zeros_like(t), "plant.rpy[2]": np.zeros_like(t),
            "plant.rpy[3]": np.angle(np.exp(1j * (phi + yaw_wobble * np.cos(math.pi * t))))}
    for b in range(1, 5):
        cols[f"plant.slip[{b}]"] = np.full_like(t, slip)
    for i in range(1, 13):
        cols[f"plant.tau[{i}]"] = np.full_like(t, 2.0 if i <= 6 else -2.0)
        cols[f"plant.dq[{i}]"] = np.full_like(t, 0.5)
    return cols


def _summ(cols, turn_dir: int = 1) -> dict:
    return metrics.summarize(cols, radius=R, turn_dir=turn_dir, period=T, stride=STRIDE, mass=MASS)


def test_progress_is_the_angle_about_the_centre_times_r_and_the_sway_goes_to_the_path_length():
    s = _summ(_circle())
    assert s["progress_m"] == pytest.approx(V * 30.0, rel=1e-9)  # radial sway does not move the angle
    assert s["path_length_m"] == s["distance_m"] > 1.5 * s["progress_m"]
    still = _summ(_circle(sway=0.0))
    assert still["path_length_m"] == pytest.approx(V * 30.0, rel=1e-4)  # chords of the arc


def test_straight_progress_is_along_the_first_heading():
    t = np.arange(0.0, 20.0 + 1e-9, DT)
    h = 0.3
    x, y = V * t * math.cos(h) - 0.05 * t * math.sin(h), V * t * math.sin(h) + 0.05 * t * math.cos(h)
    cols = {"time": t, "plant.pos[1]": x, "plant.pos[2]": y, "plant.rpy[1]": 0 * t, "plant.rpy[2]": 0 * t,
            "plant.rpy[3]": np.full_like(t, h)}
    s = metrics.summarize(cols, radius=R, turn_dir=0, period=T, stride=STRIDE, mass=MASS)
    assert s["progress_m"] == pytest.approx(V * 20.0, rel=1e-9)
    assert s["path_length_m"] == pytest.approx(math.hypot(V, 0.05) * 20.0, rel=1e-9)
    assert s["yaw_rate_rms_error_deg_s"] == pytest.approx(0.0, abs=1e-9)
    assert s["cost_of_transport"] is None and s["foot_slip_m_per_m"] is None  # columns not recorded


def test_yaw_rate_tracking_rms_against_the_circle():
    """The yaw swings by 2 A from one whole period to the next: its rate is off the circle's by 2 A / T each
    period (the heading's cos A shortens the forward speed by 5e-5 of it)."""
    a = 0.01
    assert _summ(_circle(yaw_wobble=a))["yaw_rate_rms_error_deg_s"] == pytest.approx(math.degrees(2 * a / T),
                                                                                      rel=1e-3)
    assert _summ(_circle())["yaw_rate_rms_error_deg_s"] < 1e-3  # the step sway cancels over whole periods


def test_cost_of_transport_and_foot_slip_of_a_dragged_robot():
    s = _summ(_circle(slip=0.05))
    window = 30.0 - 2 * T  # the analysis window, from 2 T
    gain = V * window
    assert s["cost_of_transport"] == pytest.approx(6 * 1.0 * window / (MASS * 9.81 * gain), rel=1e-3)
    assert s["foot_slip_m_per_m"] == pytest.approx(4 * 0.05 * window / gain, rel=1e-3)


def test_a_trunk_held_in_place_is_stuck_from_when_its_windows_stop_gaining():
    """Held from 20 s: a 5 s window from t gains 0.1 (20 - t) m, below 10 % of 5 strides (0.05 m) from 19.5 s."""
    s = _summ(_circle(hold_from=20.0))
    assert s["stuck_since_s"] == pytest.approx(19.5, abs=DT + 1e-9)
    assert _summ(_circle())["stuck_since_s"] is None
    paused = _circle(duration=40.0, hold_from=20.0)  # held 10 s, then on again: a stall, not stuck
    t = paused["time"]
    phi = V * np.where(t < 20.0, t, np.where(t < 30.0, 20.0, t - 10.0)) / R
    paused["plant.pos[1]"], paused["plant.pos[2]"] = R * np.sin(phi), R - R * np.cos(phi)
    assert _summ(paused)["stuck_since_s"] is None
    assert _summ(_circle(duration=6.0))["stuck_since_s"] is None  # shorter than 2 T + 5 T


def _from_csv(folder) -> tuple[dict, pd.DataFrame]:
    s = json.loads((folder / "summary.json").read_text())
    df = pd.read_csv(folder / "timeseries.csv")
    df.columns = [c.rsplit(" [", 1)[0] for c in df.columns]
    return s, df


def _numpy_progress(df: pd.DataFrame, r: float, d: int) -> np.ndarray:
    x, y, yaw = (df[c].to_numpy() for c in ("plant.pos[1]", "plant.pos[2]", "plant.rpy[3]"))
    if d == 0:
        return (x - x[0]) * np.cos(yaw[0]) + (y - y[0]) * np.sin(yaw[0])
    c = np.array([x[0], y[0]]) + d * r * np.array([-np.sin(yaw[0]), np.cos(yaw[0])])
    a = np.unwrap(np.arctan2(y - c[1], x - c[0]))
    return d * r * (a - a[0])


def test_the_summary_agrees_with_the_metrics_recomputed_from_the_csv(tmp_path):
    out = tmp_path / "run"
    assert quadturn("run", "flat_turn", "--duration", "8", "--no-report", "--out", str(out)).returncode == 0
    s, df = _from_csv(out)
    p = s["parameters"]
    r, d, period = p["radius"], p["turn_dir"], p["period"]
    t = df["time"].to_numpy()
    x, y = df["plant.pos[1]"].to_numpy(), df["plant.pos[2]"].to_numpy()
    prog = _numpy_progress(df, r, d)
    assert s["progress_m"] == pytest.approx(prog[-1], rel=1e-6) and 1.2 < s["progress_m"] < 1.7
    assert s["path_length_m"] == s["distance_m"] == pytest.approx(np.hypot(np.diff(x), np.diff(y)).sum(), rel=1e-6)
    assert s["status"] == "completed" and s["stuck_since_s"] is None
    w = np.flatnonzero(t >= 2 * period - 1e-9)
    k = w[::round(period / s["output_interval_s"])]  # whole periods
    yaw = np.unwrap(df["plant.rpy[3]"].to_numpy()[w])
    yaw = yaw[::round(period / s["output_interval_s"])]
    mid = 0.5 * (yaw[1:] + yaw[:-1])
    v = (np.diff(x[k]) * np.cos(mid) + np.diff(y[k]) * np.sin(mid)) / np.diff(t[k])
    err = np.diff(yaw) / np.diff(t[k]) - d * v / r
    assert s["yaw_rate_rms_error_deg_s"] == pytest.approx(np.degrees(np.sqrt(np.mean(err ** 2))), rel=1e-6)
    gain = prog[w[-1]] - prog[w[0]]
    power = sum(np.maximum(df[f"plant.tau[{i}]"] * df[f"plant.dq[{i}]"], 0).to_numpy() for i in range(1, 13))
    energy = float(np.sum(power[w][:-1] * np.diff(t[w])))
    assert s["cost_of_transport"] == pytest.approx(energy / (s["robot"]["mass_kg"] * 9.81 * gain), rel=1e-6)
    slid = sum(float(np.sum(df[f"plant.slip[{b}]"].to_numpy()[w][:-1] * np.diff(t[w]))) for b in range(1, 5))
    assert s["foot_slip_m_per_m"] == pytest.approx(slid / gain, rel=1e-6)
    assert 0.1 < s["cost_of_transport"] < 2.0 and 0.0 < s["foot_slip_m_per_m"] < 1.0
    assert (df[[f"plant.slip[{b}]" for b in range(1, 5)]].to_numpy()[df[[f"plant.contact[{b}]" for b in
                                                                          range(1, 5)]].to_numpy() == 0] == 0).all()


WALL = "terrain={kind: random, seed: 2, max_height: 0.2, min_size: 0.8, max_size: 1.0, density: 0.3, extent: 4, " \
       "clear_radius: 0.5}"
"""20 cm boxes: the straight trot walks into one and stays there (measured: stuck from 8.84 s)."""


@pytest.mark.slow
def test_a_trot_caught_on_a_box_is_stuck_and_the_csv_says_from_when(tmp_path):
    out = tmp_path / "wall"
    assert quadturn("run", "straight_trot", "--duration", "20", "--set", WALL, "--no-report",
                    "--out", str(out)).returncode == 0
    s, df = _from_csv(out)
    assert s["status"] == "stuck" and "from t = " in s["end_reason"]
    t, prog = df["time"].to_numpy(), _numpy_progress(df, 0.0, 0)
    starts = np.flatnonzero((t >= 2.0 - 1e-9) & (t <= t[-1] - 5.0 + 1e-9))
    gains = prog[np.searchsorted(t, t[starts] + 5.0 - 1e-9)] - prog[starts]
    stalled = gains < 0.1 * 0.1 * 5
    since = t[starts][np.flatnonzero(~stalled)[-1] + 1]
    assert s["stuck_since_s"] == pytest.approx(since) and 2.0 < since < 15.0
    assert stalled[starts >= np.searchsorted(t, since)].all()


def test_sweep_tables_count_stuck_runs_apart():
    from quadturn.sweep.results import grouped, markdown

    df = pd.DataFrame({"mode": [2, 2, 2], "status": ["completed", "stuck", "fell"],
                       "turn_radius_error_pct": [0.1, 0.2, None], "roll_rms_deg": [1.0, 1.0, 2.0],
                       "pitch_rms_deg": [1.0, 1.0, 1.0], "progress_m": [12.0, 3.0, 1.0]})
    g = grouped(df, ["mode"])
    assert g.loc[0, "completed"] == 1 and g.loc[0, "stuck"] == 1 and g.loc[0, "fell"] == 1
    assert g.loc[0, "progress_p50"] == 12.0  # over the completed runs
    md = markdown(g, ["mode"])
    assert "| stuck |" in md and "| 1 | 1 |" in md.splitlines()[2].replace("33.3 % ", "")


def test_the_report_and_compare_list_the_route_metrics():
    from quadturn.report import METRICS

    keys = [k for k, _, _ in METRICS]
    for k in metrics.ROUTE_KEYS:
        assert k in keys
    assert (ROOT / "scenarios").is_dir()


@pytest.mark.parametrize("duration", [3.0, 10.0, 17.0, 18.0, 30.0])
def test_a_radius_needs_the_window_and_the_arc_or_says_why(duration):
    """The trunk turns V / R rad/s: after the 2 s before the window, 60 deg take 15.7 s of window."""
    cols = _circle(duration=duration)
    s = _summ(cols)
    window = duration - 2 * T
    arc = math.degrees(V * window / R)
    assert s["analysis_window_s"] == pytest.approx(window) and s["swept_arc_deg"] == pytest.approx(arc, rel=1e-6)
    w = cols["time"] >= 2 * T - 1e-9
    if window < metrics.MIN_WINDOW_PERIODS * T:
        why = f"window {window:.3g} s < {metrics.MIN_WINDOW_PERIODS} s"
    elif arc < metrics.MIN_ARC_DEG:
        why = f"turned {arc:.0f}° < {metrics.MIN_ARC_DEG:g}°"
    else:
        why = None
    assert (duration >= 18.0) == (why is None)
    if why is None:
        assert s["turn_radius_m"] == metrics.fit_circle(cols["plant.pos[1]"][w], cols["plant.pos[2]"][w])[2]
        assert s["turn_radius_m"] == pytest.approx(R, rel=0.01)
        assert "turn_radius_m" not in s["not_measured"]
    else:
        assert s["turn_radius_m"] is None and s["turn_radius_error_pct"] is None and s["circle_center_xy"] is None
        assert s["not_measured"]["turn_radius_m"] == s["not_measured"]["turn_radius_error_pct"] == why
    assert s["not_measured"]["heading_drift_deg"] == "not a straight trot" and s["lateral_drift_m"] is None
    assert s["roll_rms_deg"] is not None  # the window's other metrics stay


@pytest.mark.parametrize("duration", [3.0, 8.0])
def test_drifts_need_a_straight_trot_and_the_window(duration):
    t = np.arange(0.0, duration + 1e-9, DT)
    cols = {"time": t, "plant.pos[1]": V * t, "plant.pos[2]": 0.01 * t, "plant.rpy[1]": 0 * t,
            "plant.rpy[2]": 0 * t, "plant.rpy[3]": 0.002 * t}
    s = metrics.summarize(cols, radius=R, turn_dir=0, period=T, stride=STRIDE, mass=MASS)
    assert s["not_measured"]["turn_radius_error_pct"] == "straight trot: no desired radius"
    if duration - 2 * T < metrics.MIN_WINDOW_PERIODS * T:
        assert s["heading_drift_deg"] is None and s["not_measured"]["lateral_drift_m"].startswith("window ")
    else:
        assert s["heading_drift_deg"] == pytest.approx(math.degrees(0.002 * (duration - 2 * T)))
        h0, span = 0.002 * 2 * T, duration - 2 * T  # perpendicular to the heading at the window start
        assert s["lateral_drift_m"] == pytest.approx(-math.sin(h0) * V * span + math.cos(h0) * 0.01 * span)
        assert "lateral_drift_m" not in s["not_measured"]


def test_sweep_percentiles_count_only_the_runs_that_have_the_metric():
    from quadturn.sweep.results import grouped, markdown

    why = json.dumps({"turn_radius_error_pct": "turned 9° < 60°"})
    err = [1.0, -3.0, None, 2.0, None, None, 5.0]
    df = pd.DataFrame({"mode": [2, 2, 2, 2, 1, 1, 1], "status": ["completed"] * 6 + ["fell"],
                       "turn_radius_error_pct": err, "roll_rms_deg": [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0],
                       "pitch_rms_deg": [1.0] * 7, "progress_m": [10.0, 11.0, 12.0, 13.0, 1.0, 2.0, 3.0],
                       "not_measured": ["", "", why, "", why, why, ""]})
    g = grouped(df, ["mode"]).set_index("mode")
    assert (g.loc[2, "radius_err_n"], g.loc[2, "completed"]) == (3, 4)
    assert g.loc[2, "radius_err_p50"] == pytest.approx(np.percentile([1.0, 3.0, 2.0], 50))
    assert g.loc[2, "radius_err_p90"] == pytest.approx(np.percentile([1.0, 3.0, 2.0], 90))
    assert (g.loc[1, "radius_err_n"], g.loc[1, "radius_err_why"]) == (0, "turned 9° < 60°")  # the fall's 5 % aside
    assert g.loc[1, "roll_rms_n"] == 2 and g.loc[1, "roll_rms_p50"] == pytest.approx(5.5)
    md = markdown(g.reset_index(), ["mode"])
    rows = {line.split(" | ")[0].lstrip("| "): line for line in md.splitlines() if line.startswith("| ")}
    assert "2.00 / 2.80 (n = 3 of 4)" in rows["proposed (mode 2)"]
    assert "n/a (turned 9° < 60°; n = 0 of 2)" in rows["variable impedance (mode 1)"]
    assert "pitch RMS p50 (°): 1.00" not in md  # differs in n between the groups: stays a column
    assert md.startswith("Same in every group: stuck: 0; diverged: 0; error: 0.")
