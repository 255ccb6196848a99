"""The sweep's self-contained ``report.html`` (plotly.js inlined once, opens offline): status counts and success
rate per controller mode, metric distributions per mode, metrics against each varied parameter, the grouped
summary, the worst runs with the command that reruns each alone, and every run."""

from __future__ import annotations

import html
import math
from pathlib import Path
from typing import Any

from quadturn.files import HTML_HEAD
from quadturn.resources import write_atomic
from quadturn.sweep.results import MODE_NAMES, _cell, _f, _label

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
WORST = 15
_BAD = {"error": 0, "diverged": 1, "fell": 2, "stuck": 3, "completed": 4}


def _mode_label(v: Any) -> str:
    try:
        return MODE_NAMES.get(int(v), str(v))
    except (TypeError, ValueError):
        return "unknown"


def worst_runs(df, n: int = WORST):
    """Runs that failed first (error, diverged, fell; earliest end first), then the largest |radius error|."""
    if df.empty:
        return df
    d = df.assign(_bad=df["status"].map(_BAD).fillna(-1), _err=-df["turn_radius_error_pct"].abs().fillna(math.inf),
                  _t=df["sim_time_s"].fillna(0.0))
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


def _fig_distributions(df):
    from plotly.subplots import make_subplots

    rows = -(-len(DIST_METRICS) // 3)
    fig = make_subplots(rows=rows, cols=3, subplot_titles=[t for _, t in DIST_METRICS])
    ok = df[df["status"] == "completed"]
    modes = sorted(ok["mode"].map(_mode_label).unique())
    for i, (key, _) in enumerate(DIST_METRICS):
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
    fig = make_subplots(rows=2, cols=len(numeric), shared_yaxes="rows",
                        subplot_titles=[a.rsplit(".", 1)[-1] for a in numeric])
    modes = sorted(df["mode"].map(_mode_label).unique())
    for c, a in enumerate(numeric, start=1):
        for j, m in enumerate(modes):
            g = ok[ok["mode"].map(_mode_label) == m]
            x = pd.to_numeric(g[a], errors="coerce")
            for r, key in ((1, "turn_radius_error_pct"), (2, "roll_rms_deg")):
                fig.add_scatter(x=x, y=g[key], mode="markers", name=m, legendgroup=m,
                                showlegend=c == 1 and r == 1, marker={"color": COLORS[j % len(COLORS)], "size": 5},
                                text=g["id"], row=r, col=c)
    fig.update_yaxes(title_text="radius error (%)", row=1, col=1)
    fig.update_yaxes(title_text="roll RMS (°)", row=2, col=1)
    fig.update_layout(height=560, title="Metrics against the varied parameters (completed runs)")
    return fig


def _table(df, cols: list[str], code: tuple[str, ...] = ("command",)) -> str:
    head = "".join(f"<th>{html.escape(c)}</th>" for c in cols)
    body = []
    for _, r in df.iterrows():
        cells = []
        for c in cols:
            v = r[c]
            if c in code:
                cells.append(f"<td class='cmd'><code>{html.escape(str(v))}</code></td>")
            elif c == "status":
                color = STATUS_COLORS.get(str(v), "#222")
                cells.append(f"<td style='color:{color}'><b>{html.escape(str(v))}</b></td>")
            elif c in ("reason", "error"):
                cells.append(f"<td class='text'>{html.escape('' if v is None else str(v))}</td>")
            elif isinstance(v, float):
                cells.append(f"<td>{'—' if math.isnan(v) else f'{v:.4g}'}</td>")
            else:
                cells.append(f"<td>{html.escape('' if v is None else str(v))}</td>")
        body.append("<tr>" + "".join(cells) + "</tr>")
    return f"<table><thead><tr>{head}</tr></thead><tbody>{''.join(body)}</tbody></table>"


def _summary_html(summary_df, by: list[str]) -> str:
    head = [*(_label(c) for c in by), "runs", "success", "fell", "diverged", "error", "abs. radius error p50 (%)",
            "p90 (%)", "roll RMS p50 (°)", "p90 (°)", "pitch RMS p50 (°)"]
    rows = []
    for _, r in summary_df.iterrows():
        cells = [_cell(c, r[c]) for c in by]
        cells += [str(int(r["runs"])), f"{100 * r['success_rate']:.1f} %", str(int(r["fell"])),
                  str(int(r["diverged"])), str(int(r["error"])), _f(r["radius_err_p50"]), _f(r["radius_err_p90"]),
                  _f(r["roll_rms_p50"]), _f(r["roll_rms_p90"]), _f(r["pitch_rms_p50"])]
        rows.append("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in cells) + "</tr>")
    return ("<table><thead><tr>" + "".join(f"<th>{html.escape(h)}</th>" for h in head) + "</tr></thead><tbody>"
            + "".join(rows) + "</tbody></table>")


_CSS = """body{font-family:system-ui,sans-serif;margin:1.5em;color:#222}table{border-collapse:collapse;margin:1em 0;
font-size:.9em}td,th{border:1px solid #ccc;padding:.2em .5em;text-align:right;vertical-align:top;white-space:nowrap}
th{white-space:normal}td.cmd,td.text{text-align:left;white-space:normal;min-width:16em}
td.cmd{font-size:.85em;min-width:48em;overflow-wrap:anywhere}.note{color:#555;font-size:.9em}
.fig{margin:1.5em 0;border-top:1px solid #eee}"""


def build(sweep, df, summary_df, by: list[str], path: Path, *, skipped_text: str = "") -> Path:
    """Write the sweep report for the results table ``df`` (see :func:`quadturn.sweep.results.table`)."""
    import plotly.offline

    path = Path(path)
    title = f"quadturn sweep: {sweep.name}"
    divs = []
    if not df.empty:
        figs = [_fig_status(df), _fig_distributions(df), _fig_parameters(df, sweep.axes)]
        for i, fig in enumerate(f for f in figs if f is not None):
            fig.update_layout(template="plotly_white", margin={"l": 60, "r": 20, "t": 70, "b": 50})
            divs.append(f"<div class='fig'>{fig.to_html(full_html=False, include_plotlyjs=False, div_id=f'fig{i}')}"
                        "</div>")
    counts = df["status"].value_counts().to_dict() if not df.empty else {}
    status_line = ", ".join(f"{n} {s}" for s, n in counts.items())
    axes = sweep.axes
    worst_cols = ["id", "status", *axes, "seed", "mode", "turn_radius_error_pct", "roll_rms_deg", "sim_time_s",
                  "reason", "error", "command"]
    all_cols = ["id", "index", *axes, "seed", "status", "mode", "turn_radius_m", "turn_radius_error_pct",
                "roll_rms_deg", "roll_max_deg", "pitch_rms_deg", "progress_m", "path_length_m", "stuck_since_s",
                "yaw_rate_rms_error_deg_s", "cost_of_transport", "foot_slip_m_per_m", "sim_time_s", "task_time_s",
                "error"]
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
        f"{_summary_html(summary_df, by) if not summary_df.empty else '<p>no runs</p>'}"
        "<p class='note'>Success = the run completed its duration without falling or diverging. Percentiles over "
        "the completed runs; metrics after the first two gait periods (quadturn.metrics).</p>"
        f"{''.join(divs)}"
        f"<h2>Worst runs</h2><p class='note'>Failed runs first (error, diverged, fell; earliest end first), then the "
        f"largest |radius error|. Each command reruns that run alone.</p>"
        f"{_table(worst_runs(df), [c for c in worst_cols if c in df.columns])}"
        f"<details><summary><b>All runs</b> ({len(df)})</summary>"
        f"{_table(df, [c for c in all_cols if c in df.columns])}</details>"
        "</body></html>\n"
    )
    write_atomic(path, page.encode("utf-8"))
    return path
