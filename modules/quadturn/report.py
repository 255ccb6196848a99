"""Self-contained HTML report of one or more runs (plotly.js inlined once; opens offline).

Figures after the paper: top view of trunk and feet against the desired circle with the terrain drawn (Fig. 18),
body angles roll/pitch/yaw (Fig. 19), stiffness K_i with the roll (Fig. 20), foot trajectory trace x-z per leg in
the trunk frame (Fig. 21), lateral foot shift m(t) with the estimated radius (Fig. 22), and the metrics table.
Several runs (``quadturn compare``) are overlaid, one colour per run. Above the figures, the 3D replay of the runs
on one clock (:mod:`quadturn.replay`), linked to the time plots. Built from run folders (``timeseries.csv``,
``summary.json`` and ``replay.npz``), so a report can be rebuilt without re-running.
"""

from __future__ import annotations

import functools
import html
import io
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, ValidationError

from quadturn import metrics, replay
from quadturn.files import HTML_HEAD
from quadturn.resources import write_atomic

COLORS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2", "#17becf")
LEGS = ("LF", "RF", "LH", "RH")
LEG_DASH = ("solid", "dash", "dot", "dashdot")
MAX_POINTS = 4000
"""Per trace; longer series are decimated for the report (the CSV keeps every sample)."""

METRICS = (
    ("status", "status", ""), ("sim_time_s", "simulated time", "s"),
    ("progress_m", "progress along the route", "m"), ("path_length_m", "path length (with sway)", "m"),
    ("stuck_since_s", "stuck since", "s"),
    ("desired_radius_m", "desired radius", "m"), ("turn_radius_m", "fitted turning radius", "m"),
    ("turn_radius_error_pct", "radius error", "%"), ("roll_rms_deg", "roll about -θb, RMS", "deg"),
    ("roll_max_deg", "roll about -θb, max", "deg"), ("pitch_rms_deg", "pitch RMS", "deg"),
    ("pitch_max_deg", "pitch max", "deg"), ("yaw_rate_mean_deg_s", "mean yaw rate", "deg/s"),
    ("yaw_rate_rms_error_deg_s", "yaw-rate tracking RMS", "deg/s"), ("cost_of_transport", "cost of transport", ""),
    ("foot_slip_m_per_m", "foot slip per m of progress", "m/m"), ("heading_drift_deg", "heading drift", "deg"),
    ("lateral_drift_m", "lateral drift", "m"),
    ("mode", "controller mode", ""), ("wall_time_s", "wall time", "s"), ("real_time_factor", "real-time factor", ""),
)


@dataclass
class Run:
    label: str
    summary: dict[str, Any]
    data: Mapping[str, np.ndarray]
    """Columns by name without units (``plant.rpy[1]``): :func:`columns`, a recorder's
    :meth:`~quadturn.master.observer.Recorder.view`."""
    frames: dict[str, Any] | None = None
    """The replay's frames (:func:`quadturn.master.observer.read_frames`), None without ``replay.npz``."""
    notes: list[str] = field(default_factory=list)
    caption: str = ""
    """What this run differs in from the others of the report, in words (``quadturn compare``)."""

    def col(self, name: str) -> np.ndarray | None:
        return self.data.get(name)


def columns(names: list[str], table: np.ndarray) -> dict[str, np.ndarray]:
    """:attr:`Run.data` of a (rows x columns) ``table`` whose columns are ``names`` (views, no copy)."""
    return dict(zip(names, table.T, strict=True))


class RunFolderError(ValueError):
    """A run folder's file that the report cannot use: ``str()`` is ``FILE: problem`` (one line)."""

    def __init__(self, path: Path, problem: str):
        self.path = path
        super().__init__(f"{path}: {' '.join(problem.split())}")


class _Terrain(BaseModel):
    model_config = ConfigDict(extra="allow", defer_build=True)  # built for a run folder read, not at import
    boxes: list[tuple[tuple[float, float, float], tuple[float, float, float], float]] = []


class _Summary(BaseModel):
    """The fields of ``summary.json`` the report reads, with the types it needs (others are shown as text)."""

    model_config = ConfigDict(extra="allow", defer_build=True)
    scenario: str | None = None
    description: str | None = None
    status: str | None = None
    end_reason: str | None = None
    warnings: list[str] = []
    desired_radius_m: float | None = None
    turn_dir: float | None = None
    samples: int | None = None
    terrain: _Terrain | None = None


def _read(path: Path) -> bytes:
    from quadturn.files import FileProblem, read_bytes

    try:
        return read_bytes(path)
    except FileProblem as e:
        raise RunFolderError(path, str(e)) from None


def _summary(path: Path) -> dict[str, Any]:
    try:
        s = json.loads(_read(path))
    except ValueError as e:
        raise RunFolderError(path, f"not valid JSON ({e})") from None
    if not isinstance(s, dict):
        raise RunFolderError(path, f"expected a JSON object, got {type(s).__name__}")
    try:
        _Summary.model_validate(s)
    except ValidationError as e:
        err = e.errors(include_url=False)[0]
        field = ".".join(str(x) for x in err["loc"])
        raise RunFolderError(path, f"{field}: {err['msg']}, got {json.dumps(err.get('input'))[:80]}") from None
    return s


def _series(path: Path, samples: int | None):
    """``timeseries.csv`` as written by a run (a DataFrame): a header, whole rows of numbers, as many as the
    summary says."""
    import pandas as pd

    raw = _read(path)
    lines = raw.count(b"\n")
    if raw and not raw.endswith(b"\n"):
        raise RunFolderError(path, f"not a quadturn time series (cut mid-row: line {lines + 1} has no end)")
    try:
        df = pd.read_csv(io.BytesIO(raw))
    except (ValueError, UnicodeDecodeError) as e:  # pandas' ParserError and EmptyDataError are ValueErrors
        raise RunFolderError(path, f"not a quadturn time series ({e})") from None
    df.columns = [str(c).rsplit(" [", 1)[0] for c in df.columns]
    bad = [c for c in df.columns if not pd.api.types.is_numeric_dtype(df[c])]
    what = ("no 'time [s]' column" if "time" not in df.columns else "no rows" if df.empty else
            f"non-numeric column {bad[0]!r}" if bad else
            f"{len(df)} rows, its summary.json says {samples}" if samples is not None and samples != len(df) else
            f"row {len(df)} has fewer values than the header" if df.iloc[-1].isna().any() and
            raw.rstrip(b"\n").rsplit(b"\n", 1)[-1].count(b",") < len(df.columns) - 1 else None)
    if what is not None:
        raise RunFolderError(path, f"not a quadturn time series ({what})")
    return df


def _columns_note(path: Path, header: list[str]) -> str | None:
    """Why ``columns.json`` does not describe the time series' columns (None: it does, or there is none)."""
    if not path.exists():
        return None
    try:
        cols = json.loads(_read(path))
        names = [c["name"] for c in cols]
    except RunFolderError as e:
        return str(e)
    except (ValueError, TypeError, KeyError) as e:
        return f"{path}: not the column list of a run ({type(e).__name__}: {e}); the units are the CSV header's"
    if names != header:
        return f"{path}: lists {len(names)} columns, not those of timeseries.csv ({len(header)}); ignored"
    return None


def load_run(folder: str | Path, label: str | None = None) -> Run:
    """The run of a folder ``quadturn run`` wrote; :class:`RunFolderError` naming ``summary.json`` or
    ``timeseries.csv`` when it is missing, not a regular file, unreadable or damaged (cut mid-row, fewer rows than
    the summary says). A damaged ``columns.json`` or ``replay.npz`` is a note of the run instead (the report shows
    it; ``quadturn report`` prints it)."""
    folder = Path(folder)
    s = _summary(folder / "summary.json")
    samples = s.get("samples")
    df = _series(folder / "timeseries.csv", samples if isinstance(samples, int) else None)
    data = {c: df[c].to_numpy() for c in df.columns}
    run = attach_frames(Run(label or s.get("scenario") or folder.name, s, data), folder)
    note = _columns_note(folder / "columns.json", list(df.columns))
    if note is not None:
        run.notes.append(note)
    return run


def attach_frames(run: Run, folder: str | Path) -> Run:
    """``run`` with the replay frames of its ``folder`` (a note naming the file instead when its ``replay.npz`` is
    not a replay file)."""
    from quadturn.files import FileProblem, check_regular
    from quadturn.master.observer import FRAMES_FILE, read_frames

    path = Path(folder) / FRAMES_FILE
    if path.exists():
        try:
            run.frames = read_frames(check_regular(path))
        except FileProblem as e:
            run.notes.append(f"no 3D replay: {path}: {e}")
        except ValueError as e:
            run.notes.append(f"no 3D replay: {e}")
    return run


def _dec(n: int) -> slice:
    return slice(None, None, max(1, math.ceil(n / MAX_POINTS)))


class _Figure:
    """A plotly.js figure as plain JSON data, without plotly's graph objects (validating each property of five
    figures cost about 0.2 s of a run's start-up). With ``rows``/``cols`` a grid of x-y subplots laid out as
    ``plotly.subplots.make_subplots`` lays it out (cells from the top left, ``row_heights`` top to bottom, the
    titles above the cells, ``shared_x``: each column's x axes follow its bottom one, which alone shows tick
    labels); tests/test_report.py checks the layout against make_subplots' and the figures against plotly's
    validation."""

    def __init__(self, rows: int = 0, cols: int = 1, titles: tuple[str, ...] = (), shared_x: bool = False,
                 hspace: float = 0.0, vspace: float = 0.0, row_heights: tuple[float, ...] | None = None):
        self.data: list[dict[str, Any]] = []
        self.layout: dict[str, Any] = {}
        self.cols = cols
        if not rows:
            return
        widths = [(1.0 - hspace * (cols - 1)) / cols] * cols
        if row_heights is None:
            heights = [(1.0 - vspace * (rows - 1)) / rows] * rows
        else:
            total = float(sum(row_heights))
            heights = list(reversed([(1.0 - vspace * (rows - 1)) * (h / total) for h in row_heights]))
        notes = []
        for r in range(rows):
            below = rows - 1 - r
            y0 = sum(heights[:below]) + below * vspace
            ydom = [min(max(y, 0.0), 1.0) for y in (y0, y0 + heights[-1 - r])]
            for c in range(cols):
                x0 = sum(widths[:c]) + c * hspace
                xdom = [x0, x0 + widths[c]]
                k = self._suffix(r + 1, c + 1)
                xaxis = {"anchor": f"y{k}", "domain": xdom}
                if shared_x and r < rows - 1:
                    xaxis |= {"matches": f"x{self._suffix(rows, c + 1)}", "showticklabels": False}
                self.layout[f"xaxis{k}"] = xaxis
                self.layout[f"yaxis{k}"] = {"anchor": f"x{k}", "domain": ydom}
                notes.append((xdom, ydom))
        self.layout["annotations"] = [
            {"font": {"size": 16}, "showarrow": False, "text": text, "x": sum(xdom) / 2.0, "xanchor": "center",
             "xref": "paper", "y": ydom[1], "yanchor": "bottom", "yref": "paper"}
            for text, (xdom, ydom) in zip(titles, notes, strict=False) if text]

    def _suffix(self, row: int | None, col: int | None) -> str:
        k = 1 if row is None else (row - 1) * self.cols + col
        return "" if k == 1 else str(k)

    def add(self, trace: dict[str, Any], row: int | None = None, col: int | None = None) -> None:
        if row is not None:
            k = self._suffix(row, col)
            trace |= {"xaxis": f"x{k}", "yaxis": f"y{k}"}
        self.data.append(trace)

    def axis(self, which: str, title: str, row: int | None = None, col: int | None = None, **props) -> None:
        """Set the title (and ``props``) of the ``which`` (``"x"``/``"y"``) axis of a cell."""
        self.layout.setdefault(f"{which}axis{self._suffix(row, col)}", {}).update(title={"text": title}, **props)

    def spec(self, title: str, height: int) -> dict[str, Any]:
        """The figure's JSON data: numpy arrays as plotly.js typed arrays (what plotly's ``Figure.to_dict``
        sends), the report's margins and template."""
        from _plotly_utils.utils import convert_to_base64

        spec = {"data": self.data, "layout": {**self.layout, "title": {"text": title}, "height": height,
                                              "margin": {"l": 60, "r": 20, "t": 60, "b": 50},
                                              "template": _template()}}
        convert_to_base64(spec["data"])
        return spec


def _line(x, y, name, color, dash="solid", group=None, show=True, width=1.5) -> dict[str, Any]:
    d = _dec(len(x))
    return {"type": "scatter", "x": np.asarray(x)[d], "y": np.asarray(y)[d], "mode": "lines", "name": name,
            "legendgroup": group or name, "showlegend": show, "line": {"color": color, "dash": dash, "width": width}}


def fig_top_view(runs: list[Run]) -> dict[str, Any]:
    """Fig. 18: trunk path and foot contacts in the world xy plane, the desired circle, the terrain boxes."""
    fig = _Figure()
    drawn: set[str] = set()
    for run in runs:
        terrain = run.summary.get("terrain") or {}
        key = json.dumps(terrain.get("boxes", []))
        if key in drawn:
            continue
        drawn.add(key)
        for i, (c, size, yaw) in enumerate(terrain.get("boxes", [])):
            cx, cy, _ = c
            hx, hy = size[0] / 2, size[1] / 2
            cs, sn = math.cos(yaw), math.sin(yaw)
            pts = [(cx + cs * u - sn * v, cy + sn * u + cs * v) for u, v in
                   ((-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy), (-hx, -hy))]
            fig.add({"type": "scatter", "x": [p[0] for p in pts], "y": [p[1] for p in pts], "fill": "toself",
                     "mode": "lines", "line": {"color": "#7f7f7f", "width": 1}, "fillcolor": "rgba(127,127,127,0.35)",
                     "name": "terrain", "legendgroup": "terrain", "showlegend": i == 0,
                     "hovertext": f"box {i + 1}: height {size[2]:.3f} m", "hoverinfo": "text"})
    for k, run in enumerate(runs):
        color = COLORS[k % len(COLORS)]
        x, y = run.col("plant.pos[1]"), run.col("plant.pos[2]")
        if x is None:
            continue
        yaw = run.col("plant.rpy[3]")
        circle = replay.desired_circle(run.summary, x[0], y[0], yaw[0]) if yaw is not None and len(x) else None
        if circle is not None:
            th = np.linspace(0, 2 * np.pi, 361)
            cx, cy, r = circle
            fig.add({"type": "scatter", "x": cx + r * np.cos(th), "y": cy + r * np.sin(th), "mode": "lines",
                     "name": f"desired r = {r:g} m" + (f" ({run.label})" if len(runs) > 1 else ""),
                     "line": {"color": color, "dash": "dash", "width": 1}})
        trunk = _line(x, y, f"{run.label}: trunk", color, width=2.5)
        t = run.col("time")
        if t is not None:
            trunk["customdata"] = t[_dec(len(t))]
        fig.add(trunk)
        contact = [run.col(f"plant.contact[{i}]") for i in range(1, 5)]
        for i in range(len(LEGS)):
            fx, fy = run.col(f"plant.foot_pos[{3 * i + 1}]"), run.col(f"plant.foot_pos[{3 * i + 2}]")
            if fx is None:
                continue
            sel = contact[i] > 0.5 if contact[i] is not None else np.ones(len(fx), dtype=bool)
            fx, fy = fx[sel], fy[sel]
            d = _dec(len(fx))
            fig.add({"type": "scatter", "x": fx[d], "y": fy[d], "mode": "markers",
                     "name": f"{run.label}: feet in contact", "legendgroup": f"{run.label}feet", "showlegend": i == 0,
                     "marker": {"color": color, "size": 3, "opacity": 0.35}})
    fig.axis("x", "x [m]")
    fig.axis("y", "y [m]", scaleanchor="x", scaleratio=1)
    return fig.spec("Fig. 18 — top view: trunk path, foot contacts, desired circle, terrain", 620)


def fig_body_angles(runs: list[Run]) -> dict[str, Any]:
    """Fig. 19: roll (with the bank reference -θb), pitch, yaw."""
    fig = _Figure(3, 1, ("roll φr", "pitch φp", "yaw φy"), shared_x=True, vspace=0.05)
    for k, run in enumerate(runs):
        color = COLORS[k % len(COLORS)]
        t = run.col("time")
        for row in (1, 2, 3):
            a = run.col(f"plant.rpy[{row}]")
            if a is not None:
                fig.add(_line(t, np.degrees(np.unwrap(a) if row == 3 else a), run.label, color, group=run.label,
                              show=row == 1), row, 1)
        tb = run.col("ctrl.theta_b")
        if tb is not None:
            fig.add(_line(t, -np.degrees(tb), f"{run.label}: roll reference −θb", color, dash="dot", width=1), 1, 1)
    for row, name in ((1, "roll [deg]"), (2, "pitch [deg]"), (3, "yaw [deg]")):
        fig.axis("y", name, row, 1)
    fig.axis("x", "time [s]", 3, 1)
    return fig.spec("Fig. 19 — body angles", 720)


def fig_stiffness(runs: list[Run]) -> dict[str, Any]:
    """Fig. 20: stiffness K_i of each leg with the roll angle."""
    fig = _Figure(2, 1, ("stiffness K_i (eq. 13)", "roll φr"), shared_x=True, vspace=0.08, row_heights=(0.6, 0.4))
    for k, run in enumerate(runs):
        color = COLORS[k % len(COLORS)]
        t = run.col("time")
        for i, leg in enumerate(LEGS):
            kk = run.col(f"ctrl.K_imp[{i + 1}]")
            if kk is not None:
                fig.add(_line(t, kk, f"{run.label}: K {leg}", color, dash=LEG_DASH[i]), 1, 1)
        roll = run.col("plant.rpy[1]")
        if roll is not None:
            fig.add(_line(t, np.degrees(roll), f"{run.label}: roll", color, show=False), 2, 1)
    fig.axis("y", "K [N/m]", 1, 1)
    fig.axis("y", "roll [deg]", 2, 1)
    fig.axis("x", "time [s]", 2, 1)
    return fig.spec("Fig. 20 — variable impedance: K_i and roll", 620)


def fig_foot_trace(runs: list[Run]) -> dict[str, Any]:
    """Fig. 21: desired foot trajectory x-z per leg in the trunk frame (ctrl.foot_ref)."""
    fig = _Figure(1, 4, LEGS, hspace=0.05)
    for k, run in enumerate(runs):
        color = COLORS[k % len(COLORS)]
        for i in range(4):
            fx, fz = run.col(f"ctrl.foot_ref[{3 * i + 1}]"), run.col(f"ctrl.foot_ref[{3 * i + 3}]")
            if fx is not None:
                fig.add(_line(fx, fz, run.label, color, group=run.label, show=i == 0, width=1), 1, i + 1)
    for i in range(4):
        fig.axis("x", "x [m]", 1, i + 1)
    fig.axis("y", "z [m]", 1, 1)
    return fig.spec("Fig. 21 — trace of the foot trajectories (trunk frame)", 420)


def fig_lateral_shift(runs: list[Run]) -> dict[str, Any]:
    """Fig. 22: lateral foot shift m(t) (eq. 14), with the estimated radius and the compensation stage."""
    fig = _Figure(2, 1, ("lateral foot shift m (eq. 14)", "estimated radius r_est and stage"), shared_x=True,
                  vspace=0.08)
    for k, run in enumerate(runs):
        color = COLORS[k % len(COLORS)]
        t = run.col("time")
        m = run.col("ctrl.m_shift")
        if m is not None:
            fig.add(_line(t, 100 * m, run.label, color, group=run.label), 1, 1)
        r = run.col("ctrl.r_est")
        if r is not None:
            fig.add(_line(t, np.where(r > 0, r, np.nan), f"{run.label}: r_est", color, show=False), 2, 1)
        st = run.col("ctrl.comp_stage")
        if st is not None:
            fig.add(_line(t, st, f"{run.label}: stage", color, dash="dot", show=False, width=1), 2, 1)
    fig.axis("y", "m [cm]", 1, 1)
    fig.axis("y", "r_est [m] / stage", 2, 1)
    fig.axis("x", "time [s]", 2, 1)
    return fig.spec("Fig. 22 — stepwise turning-error compensation", 560)


def _fmt(v: Any, unit: str, why: str | None = None) -> str:
    if v is None:
        return f"<span class='na'>n/a ({html.escape(why)})</span>" if why else "—"
    if isinstance(v, float):
        return f"{v:.4g}" + (f" {unit}" if unit else "")
    return html.escape(str(v)) + (f" {unit}" if unit and not isinstance(v, str) else "")


def metrics_table(runs: list[Run]) -> str:
    """The metrics, one column per run (headed by its name and label); a metric the run cannot support is
    ``n/a (why)`` (the summary's ``not_measured``, :mod:`quadturn.metrics`)."""
    head = "".join(f"<th>{html.escape(r.label)}" + (f"<br><span class='cap'>{html.escape(r.caption)}</span>"
                                                     if r.caption else "") + "</th>" for r in runs)
    rows = []
    for key, label, unit in METRICS:
        cells = "".join(f"<td>{_fmt(r.summary.get(key), unit, (r.summary.get('not_measured') or {}).get(key))}"
                        "</td>" for r in runs)
        rows.append(f"<tr><th scope='row'>{html.escape(label)}</th>{cells}</tr>")
    return f"<table class='metrics'><thead><tr><th>metric</th>{head}</tr></thead><tbody>{''.join(rows)}</tbody></table>"


_CSS = """body{font-family:system-ui,sans-serif;margin:1.5em;color:#222}table.metrics{border-collapse:collapse;
margin:1em 0}table.metrics td,table.metrics th{border:1px solid #ccc;padding:.25em .6em;text-align:right}
table.metrics th[scope=row]{text-align:left;font-weight:normal}table.metrics th{max-width:16em}
.cap{font-weight:normal;font-size:.9em;color:#444}.na{color:#666}.note{color:#555;font-size:.9em}
.fig{margin:1.5em 0;border-top:1px solid #eee}"""

FIGURES = (fig_top_view, fig_body_angles, fig_stiffness, fig_foot_trace, fig_lateral_shift)
TIME_FIGURES = (fig_body_angles, fig_stiffness, fig_lateral_shift)
"""Figures over time: the replay's time is a line on them, a click on them moves the replay."""


def _replayed(runs: list[Run]) -> list[tuple[str, str, dict[str, Any], dict[str, Any]]]:
    """(label, colour, summary, frames) of the runs that have replay frames, in the plots' colours."""
    return [(r.label, COLORS[k % len(COLORS)], r.summary, r.frames) for k, r in enumerate(runs)
            if r.frames is not None and len(r.frames["time"])]


@functools.cache
def _template() -> dict[str, Any]:
    """plotly's ``plotly_white`` template as the figures' JSON holds it: the JSON file plotly ships and
    ``plotly.io.templates`` reads (building the template object cost 50 ms)."""
    import pkgutil

    return json.loads(pkgutil.get_data("plotly", "package_data/templates/plotly_white.json"))


def plotlyjs() -> bytes:
    """plotly.js as plotly ships it (the bytes of ``plotly.offline.get_plotlyjs()`` encoded in UTF-8): read as
    bytes, a report inlines its 4.8 MB without decoding them and encoding them back (25-30 ms of a run)."""
    import pkgutil

    return pkgutil.get_data("plotly", "package_data/plotly.min.js")


def build(runs: list[Run], path: str | Path, title: str | None = None) -> Path:
    """Write the self-contained report of ``runs`` to ``path``: the page's text around plotly.js, and plotly.js's
    own bytes between them (one page string would be copied and encoded whole, its 6 MB widened to 2 bytes a
    character by the first non-ASCII one), through a temporary file renamed into place
    (:func:`~quadturn.resources.write_atomic`): a write that fails or is cut short leaves the old page or none."""
    import plotly.io

    path = Path(path)
    title = title or ("quadturn: " + ", ".join(r.label for r in runs))
    replayed = _replayed(runs)
    divs, plots = [], []
    for i, make in enumerate(FIGURES):
        spec = make(runs)
        if replayed and (make in TIME_FIGURES or make is fig_top_view):
            plots.append({"id": f"fig{i}", "kind": "time" if make in TIME_FIGURES else "top"})
        div = plotly.io.to_html(spec, full_html=False, include_plotlyjs=False, div_id=f"fig{i}", validate=False)
        divs.append(f"<div class='fig'>{div}</div>")
    notes = []
    for r in runs:
        s = r.summary
        cap = f" ({html.escape(r.caption)})" if r.caption else ""
        notes.append(f"<li><b>{html.escape(r.label)}</b>{cap}: {html.escape(s.get('description') or '')} — "
                     f"{html.escape(str(s.get('end_reason', '')))}; seed {s.get('seed')}, "
                     f"file {html.escape(str(s.get('scenario_file')))}</li>")
        for w in [*s.get("warnings", []), *r.notes]:
            notes.append(f"<li class='note'>{html.escape(r.label)}: warning: {html.escape(w)}</li>")
    if replayed:
        panel = replay.panel(replayed, plots) + replay.scripts()
    else:
        panel = ("<p class='note'>No 3D replay: these runs recorded no replay frames (replay.npz; "
                 "outputs.replay_rate > 0 records them).</p>")
    head = (HTML_HEAD + f"<title>{html.escape(title)}</title><style>{_CSS}{replay.CSS}</style>"
            "<script type='text/javascript'>")
    body = (
        f"</script></head><body><h1>{html.escape(title)}</h1><ul>{''.join(notes)}</ul><h2>Metrics</h2>"
        f"{metrics_table(runs)}"
        "<p class='note'>Metrics after the first two gait periods; roll is measured about the bank reference −θb; "
        f"a turning radius needs a window of at least {metrics.MIN_WINDOW_PERIODS} gait periods in which the heading "
        f"turned at least {metrics.MIN_ARC_DEG:g}°, the drifts a straight trot. Definitions: quadturn.metrics.</p>"
    )
    write_atomic(path, (head.encode(), plotlyjs(), body.encode(), panel.encode(), *(d.encode() for d in divs),
                        b"</body></html>\n"))
    return path


def build_replay(runs: list[Run], path: str | Path, title: str | None = None) -> Path:
    """Write only the 3D replay of ``runs`` (self-contained, no plots) to ``path``, atomically as :func:`build`;
    ValueError when no run has replay frames."""
    replayed = _replayed(runs)
    if not replayed:
        raise ValueError("no replay frames (replay.npz) in these runs: rerun them with outputs.replay_rate > 0")
    path = Path(path)
    write_atomic(path, replay.page(replayed, title or ("quadturn replay: " + ", ".join(r.label for r in runs)))
                 .encode("utf-8"))
    return path


def build_from_folders(folders: list[Path], path: Path, labels: list[str] | None = None) -> Path:
    runs = [load_run(f, labels[i] if labels else None) for i, f in enumerate(folders)]
    return build(runs, path)
