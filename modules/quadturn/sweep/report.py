"""The sweep's self-contained ``report.html`` (plotly.js inlined once, opens offline): status counts and success
rate per controller mode, metric distributions per mode, metrics against each varied parameter, the grouped
summary, the worst runs with the command that reruns each alone, and every run.

Made to be read in a 1280 px window: runs and groups are labelled in words (:mod:`quadturn.labels`, the full values
in the label's tooltip), labels and "n/a (why)" cells wrap, the columns that are the same in every row are one line
above their table, and a metric no run measured is left out of the figures with the reason."""

from __future__ import annotations

import html
import math
from pathlib import Path
from typing import Any

from quadturn import labels, metrics
from quadturn.files import HTML_HEAD
from quadturn.resources import write_atomic
from quadturn.sweep.results import common_reason, context, fold, summary_cells, why_not

COLORS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b")
STATUS_COLORS = {"completed": "#2ca02c", "stuck": "#bcbd22", "fell": "#ff7f0e", "diverged": "#9467bd",
                 "error": "#d62728"}
DIST_METRICS = (
    ("turn_radius_error_pct", "radius error (%)"), ("roll_rms_deg", "roll RMS about −θb (°)"),
    ("roll_max_deg", "roll max (°)"), ("pitch_rms_deg", "pitch RMS (°)"), ("progress_m", "progress (m)"),
    ("path_length_m", "path length (m)"), ("yaw_rate_rms_error_deg_s", "yaw-rate tracking RMS (°/s)"),
    ("cost_of_transport", "cost of transport"), ("foot_slip_m_per_m", "foot slip (m per m)"),
    ("task_time_s", "task wall time (s)"),
)
RUN_METRICS = (
    ("turn_radius_m", "fitted r (m)"), ("turn_radius_error_pct", "radius error (%)"), ("roll_rms_deg", "roll RMS (°)"),
    ("roll_max_deg", "roll max (°)"), ("pitch_rms_deg", "pitch RMS (°)"), ("progress_m", "progress (m)"),
    ("path_length_m", "path length (m)"), ("stuck_since_s", "stuck since (s)"),
    ("yaw_rate_rms_error_deg_s", "yaw-rate RMS (°/s)"), ("cost_of_transport", "cost of transport"),
    ("foot_slip_m_per_m", "foot slip (m/m)"), ("sim_time_s", "simulated (s)"), ("task_time_s", "task time (s)"),
)
"""The metrics columns of the run tables (metric, heading)."""
WORST_METRICS = ("turn_radius_error_pct", "roll_rms_deg", "progress_m", "sim_time_s")
WORST = 15
_BAD = {"error": 0, "diverged": 1, "fell": 2, "stuck": 3, "completed": 4}


def _mode_label(v: Any) -> str:
    return labels.mode_name(v)


def worst_runs(df, n: int = WORST):
    """Runs that failed first (error, diverged, fell; earliest end first), then the largest |radius error| (runs
    whose radius was not measured after those that were)."""
    if df.empty:
        return df
    d = df.assign(_bad=df["status"].map(_BAD).fillna(-1),
                  _err=-df["turn_radius_error_pct"].abs().fillna(-math.inf), _t=df["sim_time_s"].fillna(0.0))
    return d.sort_values(["_bad", "_t", "_err"]).head(n).drop(columns=["_bad", "_err", "_t"])


def _fig_status(df):
    import plotly.graph_objects as go

    modes = sorted(df["mode"].map(_mode_label).unique())
    fig = go.Figure()
    for status, color in STATUS_COLORS.items():
        counts = [int(((df["mode"].map(_mode_label) == m) & (df["status"] == status)).sum()) for m in modes]
        if any(counts):
            fig.add_bar(x=modes, y=counts, name=status, marker_color=color)
    rates = []
    for m in modes:
        g = df[df["mode"].map(_mode_label) == m]
        rates.append(f"{100 * (g['status'] == 'completed').mean():.1f} % success" if len(g) else "")
    totals = [int((df["mode"].map(_mode_label) == m).sum()) for m in modes]
    fig.add_scatter(x=modes, y=totals, mode="text", text=rates, textposition="top center", showlegend=False)
    fig.update_layout(barmode="stack", title="Runs by status and controller mode (success = completed)",
                      yaxis_title="runs")
    return fig


def unmeasured(df, keys) -> dict[str, str]:
    """{metric: why} of the ``keys`` no completed run of ``df`` has (why: the most common reason of its runs)."""
    ok = df[df["status"] == "completed"]
    out = {}
    for key in keys:
        if key in ok.columns and not ok[key].notna().any():
            out[key] = common_reason(ok, key) or "no completed run"
    return out


def _fig_distributions(df):
    from plotly.subplots import make_subplots

    missing = unmeasured(df, [k for k, _ in DIST_METRICS])
    shown = [(k, t) for k, t in DIST_METRICS if k not in missing]
    if not shown:
        return None
    rows = -(-len(shown) // 3)
    fig = make_subplots(rows=rows, cols=3, subplot_titles=[t for _, t in shown])
    ok = df[df["status"] == "completed"]
    modes = sorted(ok["mode"].map(_mode_label).unique())
    for i, (key, _) in enumerate(shown):
        for j, m in enumerate(modes):
            vals = ok.loc[ok["mode"].map(_mode_label) == m, key].dropna()
            fig.add_histogram(x=vals, name=m, legendgroup=m, showlegend=i == 0, opacity=0.6,
                              marker_color=COLORS[j % len(COLORS)], row=i // 3 + 1, col=i % 3 + 1)
    fig.update_layout(barmode="overlay", height=310 * rows,
                      title="Metric distributions of the completed runs, per mode")
    return fig


def _fig_parameters(df, axes: list[str]):
    """Radius error and roll RMS against each numeric varied parameter (completed runs)."""
    import pandas as pd
    from plotly.subplots import make_subplots

    numeric = [a for a in axes if a != "fmus.ctrl.parameters.mode"
               and pd.to_numeric(df[a], errors="coerce").notna().any() and df[a].nunique() > 1]
    if not numeric:
        return None
    ok = df[df["status"] == "completed"]
    keys = [(k, t) for k, t in (("turn_radius_error_pct", "radius error (%)"), ("roll_rms_deg", "roll RMS (°)"))
            if k not in unmeasured(df, [k])]
    if not keys:
        return None
    fig = make_subplots(rows=len(keys), cols=len(numeric), shared_yaxes="rows",
                        subplot_titles=[a.rsplit(".", 1)[-1] for a in numeric])
    modes = sorted(df["mode"].map(_mode_label).unique())
    for c, a in enumerate(numeric, start=1):
        for j, m in enumerate(modes):
            g = ok[ok["mode"].map(_mode_label) == m]
            x = pd.to_numeric(g[a], errors="coerce")
            for r, (key, _) in enumerate(keys, start=1):
                fig.add_scatter(x=x, y=g[key], mode="markers", name=m, legendgroup=m,
                                showlegend=c == 1 and r == 1, marker={"color": COLORS[j % len(COLORS)], "size": 5},
                                text=g["label"] if "label" in g.columns else g["id"], row=r, col=c)
    for r, (_, title) in enumerate(keys, start=1):
        fig.update_yaxes(title_text=title, row=r, col=1)
    fig.update_layout(height=280 * len(keys) + 100, title="Metrics against the varied parameters (completed runs)")
    return fig


def _metric_cell(r, key: str) -> tuple[str, str]:
    """(text, css class) of a run's metric: the number, ``n/a (why)`` or ``—`` (``stuck since``: never)."""
    v = r.get(key)
    if v is None or (isinstance(v, float) and math.isnan(v)):
        why = why_not(r, key)
        return (f"n/a ({why})", "na") if why else ("never" if key == "stuck_since_s" else "—", "")
    return (f"{v:.4g}" if isinstance(v, float) else str(v)), ""


def _tooltip(r, axes: list[str]) -> str:
    """A run's full values: id, index, each varied value as the sweep file writes it, the seed."""
    lines = [f"run {r.get('id')} (#{r.get('index')})"]
    lines += [f"{a} = {r.get(a)}" for a in axes if a in r]
    if r.get("seed") is not None and not (isinstance(r.get("seed"), float) and math.isnan(r.get("seed"))):
        lines.append(f"seed = {r.get('seed')}")
    return "\n".join(lines)


def _html_table(head: list[str], rows: list[list[tuple[str, str]]], notes: list[str], *,
                titles: list[str] | None = None, after: list[str] | None = None, what: str = "row") -> str:
    """A table of text cells ((text, css class); the first column is the label, ``titles`` its tooltips), the
    ``notes`` (columns the same in every row) on a line above it, ``after`` a full-width row after each row (HTML;
    none where it is empty)."""
    status = head.index("status") if "status" in head else -1
    body = []
    for i, cells in enumerate(rows):
        tds = []
        for j, (text, cls) in enumerate(cells):
            attrs = f" class='{cls}'" if cls else ""
            if j == 0:
                attrs = " class='label'" + (f" title='{html.escape(titles[i])}'" if titles else "")
            if j == status:
                text = f"<b style='color:{STATUS_COLORS.get(text, '#222')}'>{html.escape(text)}</b>"
            else:
                text = html.escape(text)
            tds.append(f"<td{attrs}>{text}</td>")
        body.append("<tr>" + "".join(tds) + "</tr>")
        if after and after[i]:
            body.append(f"<tr class='cmd'><td colspan='{len(head)}'>{after[i]}</td></tr>")
    line = f"<p class='const'>Same in every {what}: {html.escape('; '.join(notes))}.</p>" if notes else ""
    return (f"{line}<table><thead><tr>{''.join(f'<th>{html.escape(h)}</th>' for h in head)}</tr></thead>"
            f"<tbody>{''.join(body)}</tbody></table>")


def _below(r, commands: bool) -> str:
    """The full-width row under a run: its error, then (``commands``) the command that reruns it."""
    error = r.get("error")
    parts = [f"<span class='err'>{html.escape(str(error))}</span>"] if isinstance(error, str) and error else []
    if commands:
        parts.append(f"<code>{html.escape(str(r.get('command')))}</code>")
    return "<br>".join(parts)


def runs_table(df, axes: list[str], keys: tuple[str, ...], *, text: tuple[str, ...] = (),
               commands: bool = False) -> str:
    """The runs of ``df`` as a table: label (tooltip: the full values), status, the metrics ``keys``, the ``text``
    columns; the columns the same in every run on a line above; below a run, its error and (``commands``) the
    command that reruns it alone."""
    names = dict(RUN_METRICS)
    head = ["run", "status", *(names.get(k, k) for k in keys), *text]
    rows, titles = [], []
    for _, r in df.iterrows():
        cells = [(str(r.get("label") or r.get("id")), ""), (str(r.get("status")), "")]
        cells += [_metric_cell(r, k) for k in keys]
        cells += [("" if r.get(c) is None or (isinstance(r.get(c), float) and math.isnan(r.get(c))) else
                   str(r.get(c)), "text") for c in text]
        rows.append(cells)
        titles.append(_tooltip(r, axes))
    plain = [[c for c, _ in cells] for cells in rows]
    head2, _, notes = fold(head, plain, keep=(0,))
    cols = [head.index(h) for h in head2]
    rows = [[cells[i] for i in cols] for cells in rows]
    after = [_below(r, commands) for _, r in df.iterrows()]
    return _html_table(head2, rows, notes, titles=titles, after=after, what="run")


def _summary_html(summary_df, by: list[str], base: dict[str, Any] | None = None) -> str:
    head, rows, full, notes = summary_cells(summary_df, by, base)
    cells = [[(c, "na" if c.startswith("n/a") else "") for c in row] for row in rows]
    return _html_table(head, cells, notes, titles=full, what="group")


_CSS = """body{font-family:system-ui,sans-serif;margin:1.5em;color:#222;max-width:100%}table{border-collapse:collapse;
margin:.5em 0 1em;font-size:.85em}td,th{border:1px solid #ccc;padding:.2em .4em;text-align:right;vertical-align:top;
white-space:nowrap}th{white-space:normal;max-width:9em}th:first-child{text-align:left}td.label{text-align:left;white-space:normal;min-width:12em;
max-width:26em}td.text{text-align:left;white-space:normal;max-width:22em;overflow-wrap:anywhere}td.na{color:#666;
white-space:normal;max-width:10em}tr.cmd td{text-align:left;white-space:normal;overflow-wrap:anywhere;border-top:0;
font-size:.9em;color:#444}.err{color:#d62728}.note,.const{color:#555;font-size:.9em}.const{margin:.3em 0}
.fig{margin:1.5em 0;border-top:1px solid #eee}"""


def build(sweep, df, summary_df, by: list[str], path: Path, *, skipped_text: str = "") -> Path:
    """Write the sweep report for the results table ``df`` (see :func:`quadturn.sweep.results.table`)."""
    import plotly.offline

    path = Path(path)
    title = f"quadturn sweep: {sweep.name}"
    base = context(sweep)
    divs = []
    if not df.empty:
        figs = [_fig_status(df), _fig_distributions(df), _fig_parameters(df, sweep.axes)]
        for i, fig in enumerate(f for f in figs if f is not None):
            fig.update_layout(template="plotly_white", margin={"l": 60, "r": 20, "t": 70, "b": 50})
            divs.append(f"<div class='fig'>{fig.to_html(full_html=False, include_plotlyjs=False, div_id=f'fig{i}')}"
                        "</div>")
        missing = unmeasured(df, [k for k, _ in DIST_METRICS])
        if missing:
            names = dict(DIST_METRICS)
            divs.append("<p class='note'>Not in the figures, as no completed run measured them: "
                        + html.escape("; ".join(f"{names[k]}: n/a ({w})" for k, w in missing.items())) + ".</p>")
    counts = df["status"].value_counts().to_dict() if not df.empty else {}
    status_line = ", ".join(f"{n} {s}" for s, n in counts.items())
    axes = sweep.axes
    keys = tuple(k for k, _ in RUN_METRICS if k in df.columns)
    need = metrics.MIN_WINDOW_PERIODS
    page = (
        HTML_HEAD +
        f"<title>{html.escape(title)}</title><style>{_CSS}</style>"
        f"<script type='text/javascript'>{plotly.offline.get_plotlyjs()}</script></head><body>"
        f"<h1>{html.escape(title)}</h1>"
        f"<p>{html.escape(sweep.spec.description)}</p>"
        f"<p>Sweep file <code>{html.escape(str(sweep.file))}</code>, base scenario "
        f"<code>{html.escape(str(sweep.scenario))}</code>; fixed overrides: "
        f"<code>{html.escape(' '.join(sweep.fixed) or 'none')}</code>.</p>"
        f"<p>{len(df)} of {len(sweep.runs)} planned runs have results ({html.escape(status_line or 'none')})"
        f"{html.escape(skipped_text)}.</p>"
        "<h2>Summary per group</h2>"
        f"{_summary_html(summary_df, by, base) if not summary_df.empty else '<p>no runs</p>'}"
        "<p class='note'>Success = the run completed its duration without falling or diverging. Percentiles over "
        "the completed runs where the metric exists (n = how many of the group's completed runs); metrics after the "
        f"first two gait periods; a turning radius needs a window of at least {need} gait periods in which the "
        f"heading turned at least {metrics.MIN_ARC_DEG:g}°, else it is n/a (quadturn.metrics). Labels: what differs "
        "from the sweep's base; the full values are in each label's tooltip.</p>"
        f"{''.join(divs)}"
        f"<h2>Worst runs</h2><p class='note'>Failed runs first (error, diverged, fell; earliest end first), then the "
        f"largest |radius error|. Below each, the command that reruns it alone.</p>"
        f"{runs_table(worst_runs(df), axes, WORST_METRICS, text=('reason',), commands=True)}"
        f"<details><summary><b>All runs</b> ({len(df)})</summary>"
        f"{runs_table(df, axes, keys)}</details>"
        "</body></html>\n"
    )
    write_atomic(path, page.encode("utf-8"))
    return path
