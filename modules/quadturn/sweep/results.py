"""Sweep results: ``runs.jsonl`` (append-only, one JSON object per finished run), ``results.csv`` and the
grouped summary (success rate, |radius error| and roll RMS percentiles) as a markdown table.

A row's ``status`` is ``completed``, ``stuck`` (ran its duration, but the trunk stopped making progress:
:mod:`quadturn.metrics`), ``fell``, ``diverged`` or ``error``; success means ``completed``. Percentiles
are over the completed runs of a group where the metric exists, and say how many (``n = k of N``); a metric no
completed run of a group supports is ``n/a (why)`` (:data:`quadturn.metrics.MIN_ARC_DEG`, ...). Runs and groups are
labelled by what differs from the sweep's base (:func:`quadturn.labels.label`); the tables' columns that are the
same in every row are one line above the table.
"""

from __future__ import annotations

import json
import math
import os
from collections import Counter
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from quadturn import labels
from quadturn.master.outputs import jsonable
from quadturn.metrics import ROUTE_KEYS
from quadturn.resources import write_atomic

RUNS_FILE = "runs.jsonl"
RESULTS_FILE = "results.csv"

METRIC_COLUMNS = (
    "turn_radius_m", "desired_radius_m", "turn_radius_error_pct", "roll_rms_deg", "roll_max_deg", "pitch_rms_deg",
    "pitch_max_deg", "distance_m", "yaw_rate_mean_deg_s", "heading_drift_deg", "lateral_drift_m", "sim_time_s",
    "wall_time_s", "real_time_factor", "task_time_s", *ROUTE_KEYS, "analysis_window_s", "swept_arc_deg",
)
PERCENTILES = (("radius_err", "turn_radius_error_pct", "abs. radius error p50 / p90 (%)", True),
               ("roll_rms", "roll_rms_deg", "roll RMS p50 / p90 (°)", True),
               ("pitch_rms", "pitch_rms_deg", "pitch RMS p50 (°)", False),
               ("progress", "progress_m", "progress p50 (m)", False))
"""The grouped summary's percentiles: (prefix, metric, heading, with p90); |.| of the radius error."""


def append_row(path: Path, row: dict[str, Any]) -> None:
    """Append one row as a JSON line and flush it to disk."""
    line = json.dumps(jsonable(row), separators=(",", ":")) + "\n"
    with open(path, "a", encoding="utf-8") as f:
        f.write(line)
        f.flush()
        os.fsync(f.fileno())


def read_rows(path: Path) -> list[dict[str, Any]]:
    """Rows of a ``runs.jsonl``; a torn last line (an interrupted write) is ignored; a later row of the same id
    replaces an earlier one."""
    path = Path(path)
    if not path.is_file():
        return []
    rows: dict[str, dict[str, Any]] = {}
    for line in path.read_text(encoding="utf-8").splitlines():
        line = line.strip()
        if not line:
            continue
        try:
            row = json.loads(line)
        except json.JSONDecodeError:
            continue
        if isinstance(row, dict) and "id" in row and "status" in row:
            rows.pop(row["id"], None)
            rows[row["id"]] = row
    return list(rows.values())


def column_name(path: str, seed_path: str) -> str:
    return "seed" if path == seed_path else path


def context(sweep) -> dict[str, Any]:
    """The sweep's base: its scenario's mapping with the fixed overrides (what a label differs from)."""
    from quadturn.scenario import apply_override

    raw = sweep.raw()
    for s in sweep.fixed:
        apply_override(raw, s)
    return raw


def run_label(sweep, run, base: dict[str, Any] | None = None) -> str:
    """A run's label: its varied values and seed in words (:func:`quadturn.labels.label`)."""
    seed = {sweep.spec.seed_path: run.seed} if run.seed is not None else {}
    return labels.label({**run.values, **seed}, context(sweep) if base is None else base)


def table(sweep, rows: Iterable[dict[str, Any]]):
    """One pandas row per planned run that has a result, in plan order: id, index, label (what the run varies,
    in words), the varied values, seed, status, reason, error, mode, the summary metrics, not_measured (JSON
    {metric: why}, empty when all were measured), worker, finished_at, command."""
    import pandas as pd

    by_id = {r["id"]: r for r in rows}
    axes = sweep.axes
    base = context(sweep)
    records = []
    for run in sweep.runs:
        r = by_id.get(run.id)
        if r is None:
            continue
        rec: dict[str, Any] = {"id": run.id, "index": run.index, "label": run_label(sweep, run, base)}
        for a in axes:
            v = run.values.get(a)
            rec[a] = json.dumps(v) if isinstance(v, list | dict) else v
        seed = run.seed if run.seed is not None else r.get("terrain_seed")
        rec["seed"] = seed
        rec["status"] = r.get("status")
        rec["reason"] = r.get("reason", "")
        rec["error"] = r.get("error", "")
        rec["mode"] = r.get("mode")
        for k in METRIC_COLUMNS:
            rec[k] = r.get(k)
        rec["not_measured"] = json.dumps(r["not_measured"], ensure_ascii=False) if r.get("not_measured") else ""
        rec["worker"] = r.get("worker", "")
        rec["finished_at"] = r.get("finished_at", "")
        rec["command"] = run.command
        records.append(rec)
    cols = ["id", "index", "label", *axes, "seed", "status", "reason", "error", "mode", *METRIC_COLUMNS,
            "not_measured", "worker", "finished_at", "command"]
    df = pd.DataFrame.from_records(records, columns=cols)
    for k in METRIC_COLUMNS:
        df[k] = pd.to_numeric(df[k], errors="coerce")
    return df


def write_csv(df, path: Path) -> Path:
    write_atomic(Path(path), df.to_csv(index=False).encode("utf-8"))
    return Path(path)


def group_columns(sweep) -> list[str]:
    """Default grouping: the controller mode, then every other grid path (not seeds, not random draws)."""
    cols = ["mode"]
    for a in sweep.spec.grid:
        if a != "fmus.ctrl.parameters.mode":
            cols.append(a)
    return cols


def _pct(values, q: float) -> float:
    import numpy as np

    return float(np.percentile(values, q)) if len(values) else math.nan


def why_not(row: dict[str, Any] | Any, key: str) -> str | None:
    """Why a run's metric ``key`` is null (its ``not_measured``, a mapping or the CSV's JSON text), or None."""
    got = row.get("not_measured") if hasattr(row, "get") else None
    if isinstance(got, str):
        try:
            got = json.loads(got) if got else {}
        except ValueError:
            got = {}
    return got.get(key) if isinstance(got, dict) else None


def common_reason(df, key: str) -> str:
    """The most common reason (``not_measured``; the first seen of a tie) among the rows of ``df`` whose ``key``
    is null, or ``""``."""
    import pandas as pd

    rows = df[pd.to_numeric(df[key], errors="coerce").isna()] if key in df.columns else df
    reasons = [w for _, r in rows.iterrows() if (w := why_not(r, key))]
    return Counter(reasons).most_common(1)[0][0] if reasons else ""


def grouped(df, by: list[str]):
    """Per group: runs, completed, stuck, fell, diverged, error, success rate and, over the completed runs where
    the metric exists, |radius error| p50/p90 (%), roll RMS p50/p90 (deg), pitch RMS p50 (deg), progress p50 (m),
    each with ``<prefix>_n`` (how many runs it counted) and ``<prefix>_why`` (why the others have none: the most
    common reason)."""
    import pandas as pd

    out = []
    if df.empty:
        return pd.DataFrame(columns=[*by, "runs"])
    keys = by or [None]
    groups = df.groupby(by, dropna=False, sort=True) if by else [((), df)]
    for key, g in groups:
        key = key if isinstance(key, tuple) else (key,)
        ok = g[g["status"] == "completed"]
        rec = dict(zip(by, key, strict=True)) if keys != [None] else {}
        counts = g["status"].value_counts()
        rec.update(runs=len(g), completed=int(counts.get("completed", 0)), stuck=int(counts.get("stuck", 0)),
                   fell=int(counts.get("fell", 0)),
                   diverged=int(counts.get("diverged", 0)), error=int(counts.get("error", 0)),
                   success_rate=float(counts.get("completed", 0)) / len(g))
        for prefix, metric, _, p90 in PERCENTILES:
            col = ok[metric] if metric in ok.columns else pd.Series([math.nan] * len(ok), index=ok.index)
            col = pd.to_numeric(col, errors="coerce")
            vals = (col.abs() if prefix == "radius_err" else col).dropna().to_numpy()
            rec[f"{prefix}_p50"] = _pct(vals, 50)
            if p90:
                rec[f"{prefix}_p90"] = _pct(vals, 90)
            rec[f"{prefix}_n"] = len(vals)
            rec[f"{prefix}_why"] = common_reason(ok, metric)
        out.append(rec)
    return pd.DataFrame(out)


def _path(col: str) -> str:
    """The scenario path of a group column (``mode`` is the controller's)."""
    return labels.CTRL + "mode" if col == "mode" else col


def _f(v: float, digits: int = 2) -> str:
    return "—" if v is None or not math.isfinite(v) else f"{v:.{digits}f}"


def percentile_cell(r, prefix: str, p90: bool) -> str:
    """``p50 / p90 (n = k of N)`` over a group's completed runs, or ``n/a (why; n = 0 of N)``."""
    n, total = int(r[f"{prefix}_n"]), int(r["completed"])
    if total == 0:
        return "n/a (no completed run)"
    if n == 0:
        why = r.get(f"{prefix}_why") or "not measured"
        return f"n/a ({why}; n = 0 of {total})"
    value = f"{_f(r[f'{prefix}_p50'])} / {_f(r[f'{prefix}_p90'])}" if p90 else _f(r[f"{prefix}_p50"])
    return f"{value} (n = {n} of {total})"


def fold(head: list[str], rows: list[list[str]], keep: tuple[int, ...] = ()) -> tuple[list[str], list[list[str]],
                                                                                          list[str]]:
    """Columns whose cells are the same in every row (of two or more) out of the table: (head, rows, ``"head:
    cell"`` of each column taken out); the columns at ``keep`` stay."""
    if len(rows) < 2:
        return head, rows, []
    same = [i for i in range(len(head)) if i not in keep and len({r[i] for r in rows}) == 1]
    notes = [f"{head[i]}: {rows[0][i]}" for i in same if rows[0][i] != ""]
    cols = [i for i in range(len(head)) if i not in same]
    return [head[i] for i in cols], [[r[i] for i in cols] for r in rows], notes


def summary_cells(summary_df, by: list[str], base: dict[str, Any] | None = None) \
        -> tuple[list[str], list[list[str]], list[str], list[str]]:
    """The grouped summary as text cells: (head, rows, each row's full values as ``path = value`` text, the notes
    of the columns that are the same in every group). A group is labelled by the ``by`` values that differ between
    groups (:func:`quadturn.labels.label`); the ones that do not are the first note."""
    varying = [c for c in by if summary_df[c].astype(str).nunique() > 1] if len(summary_df) > 1 else list(by)
    fixed = [c for c in by if c not in varying]
    head = ["group", "runs", "success", "stuck", "fell", "diverged", "error", *(h for _, _, h, _ in PERCENTILES)]
    rows, full = [], []
    for _, r in summary_df.iterrows():
        cells = [labels.label({_path(c): r[c] for c in varying}, base) if varying else "all runs"]
        cells += [str(int(r["runs"])), f"{100 * r['success_rate']:.1f} %", str(int(r["stuck"])), str(int(r["fell"])),
                  str(int(r["diverged"])), str(int(r["error"]))]
        cells += [percentile_cell(r, prefix, p90) for prefix, _, _, p90 in PERCENTILES]
        rows.append(cells)
        full.append("; ".join(f"{_path(c)} = {r[c]}" for c in by))
    head, rows, notes = fold(head, rows, keep=(0,))
    if fixed:
        first = summary_df.iloc[0]
        notes.insert(0, labels.label({_path(c): first[c] for c in fixed}, base))
    return head, rows, full, notes


def markdown(summary_df, by: list[str], base: dict[str, Any] | None = None) -> str:
    """The grouped summary as a GitHub markdown table (:func:`summary_cells`), the columns that are the same in
    every group on one line above it."""
    head, rows, _, notes = summary_cells(summary_df, by, base)
    lines = [f"Same in every group: {'; '.join(notes)}.", ""] if notes else []
    lines += ["| " + " | ".join(head) + " |",
              "|" + "|".join("---" if h == "group" else "---:" for h in head) + "|"]
    lines += ["| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |" for cells in rows]
    return "\n".join(lines) + "\n"


def _bumps(terrain: Any, unit: str = "cm") -> str:
    """Terrain class of a run's ``terrain`` value: ``flat`` or the random bumps' height (``2 cm``; ``unit`` ``%
    stance``: a ``relative.terrain``'s height in % of the stance height)."""
    t = json.loads(terrain) if isinstance(terrain, str) else (terrain or {})
    if t.get("kind", "flat") == "flat":
        return "flat"
    return f"{100 * float(t.get('max_height', 0.02)):g} {unit}"


ENVELOPE_CELL = ("radius", "turn_dir", "bumps", "stride")
ABSOLUTE = {"radius": "fmus.ctrl.parameters.radius", "turn_dir": "fmus.ctrl.parameters.turn_dir",
            "stride": "fmus.ctrl.parameters.stride", "terrain": "terrain"}
"""The envelope's cell columns of a sweep in metres (envelope.yaml): cell name -> the sweep's grid path."""
RELATIVE = {"robot": "robot", "radius": "relative.radius", "turn_dir": "fmus.ctrl.parameters.turn_dir",
            "stride": "relative.stride", "terrain": "relative.terrain"}
"""The same of a sweep over robots in their own units (robots_envelope.yaml): r in L, the stride as a multiple of
the robot's default, bump heights in % of the stance height."""


def robot_name(v: Any) -> str:
    """The model of a run's ``robot`` value (a mapping, or its JSON text in ``results.csv``): a name, or a URDF
    file's stem (``../reports/robots/longleg.urdf``: ``longleg``)."""
    r = json.loads(v) if isinstance(v, str) and v.startswith("{") else v
    model = str(r.get("model", "hunter")) if isinstance(r, dict) else str(v)
    return Path(model).stem if model.lower().endswith(".urdf") else model


def envelope(df, by: tuple[str, ...] = ENVELOPE_CELL, *, comp: str = "fmus.ctrl.parameters.comp_enable",
             columns: dict[str, str] = ABSOLUTE):
    """The turning envelope per cell (``by``: any of radius, turn_dir, stride, bumps (the terrain class) and, for
    :data:`RELATIVE` ``columns``, robot): runs and completed runs with the compensation on, |radius error| p50/p90
    (%) with it on and off, and the median (``vs_off``) and the largest (``vs_off_max``) of |error on| - |error
    off| (percentage points) over the cell, each run against the same run with ``comp`` = 0 (a sweep that does not
    vary ``comp``: every run counts as on, the off columns are NaN). A run that did not
    complete counts as a 100 % error; a completed run whose radius was not measured
    (:data:`quadturn.metrics.MIN_ARC_DEG`) is left out. ``columns``: cell name -> the sweep's column; a cell column
    the sweep does not vary is left out of ``by``."""
    import pandas as pd

    unit = "% stance" if columns.get("terrain") == "relative.terrain" else "cm"
    d = df.rename(columns={v: k for k, v in columns.items() if v != k})
    d = d.assign(bumps=d["terrain"].map(lambda t: _bumps(t, unit)), err=d["turn_radius_error_pct"].abs())
    if "robot" in d.columns:
        d["robot"] = d["robot"].map(robot_name)
    d.loc[d["status"] != "completed", "err"] = 100.0
    by = tuple(c for c in by if c in d.columns)  # a sweep that does not vary one: one value, no column
    pair = [c for c in ("robot", "radius", "turn_dir", "stride", "terrain") if c in d.columns]
    on, off = (d[d[comp] == 1], d[d[comp] == 0]) if comp in d.columns else (d, d.iloc[:0])
    both = on.merge(off[[*pair, "err"]], on=pair, suffixes=("", "_off"), how="left")
    out = []
    for k, g in both.groupby(list(by), sort=False):
        k = k if isinstance(k, tuple) else (k,)
        diff = (g["err"] - g["err_off"]).dropna()
        out.append(dict(zip(by, k, strict=True), runs=len(g), completed=int((g["status"] == "completed").sum()),
                        p50=_pct(g["err"].dropna(), 50), p90=_pct(g["err"].dropna(), 90),
                        off_p50=_pct(g["err_off"].dropna(), 50),
                        off_p90=_pct(g["err_off"].dropna(), 90), vs_off=_pct(diff, 50),
                        vs_off_max=float(diff.max()) if len(diff) else math.nan))
    res = pd.DataFrame(out)
    order = {"turn_dir": lambda c: -c, "robot": lambda c: c.map({n: i for i, n in enumerate(dict.fromkeys(c))}),
             "bumps": lambda c: c.map(lambda b: 0.0 if b == "flat" else float(b.split()[0]))}
    return res.sort_values(list(by), key=lambda c: order.get(c.name, lambda x: x)(c)).reset_index(drop=True)


def envelope_markdown(env, *, relative: bool = False, worst: bool = False) -> str:
    """:func:`envelope` as a markdown table (``relative``: r in L and the stride as a multiple of the robot's
    default; ``worst``: also the largest on - off of each cell). Without a run with the compensation off (no
    ``off_p50`` in any cell) the columns of the comparison are left out."""
    names = {"robot": "robot", "radius": "r (L)" if relative else "r (m)", "turn_dir": "turn_dir",
             "bumps": "terrain", "stride": "stride (x default)" if relative else "stride (m)"}
    by = [c for c in names if c in env.columns]
    off = bool(env["off_p50"].notna().any())
    head = [*(names[c] for c in by), "runs", "completed", "abs. radius error p50 / p90 (%)",
            *(["comp. off p50 / p90 (%)", "on - off, median (pp)", *(["on - off, worst (pp)"] if worst else [])]
              if off else [])]
    fmt = {"robot": "{}", "radius": "{:g}", "turn_dir": "{:+d}", "bumps": "{}", "stride": "{:g}"}
    lines = ["| " + " | ".join(head) + " |",
             "|" + "|".join("---" if i < len(by) else "---:" for i in range(len(head))) + "|"]
    for _, r in env.iterrows():
        cells = [fmt[c].format(int(r[c]) if c == "turn_dir" else r[c]) for c in by]
        cells += [str(int(r["runs"])), str(int(r["completed"])), f"{_f(r['p50'])} / {_f(r['p90'])}"]
        if off:
            cells.append(f"{_f(r['off_p50'])} / {_f(r['off_p90'])}")
            cells += ["—" if not math.isfinite(r[k]) else f"{r[k]:+.2f}"
                      for k in ("vs_off", "vs_off_max")[:1 + worst]]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def envelope_goal(env, *, p50: float, p90: float, worse: float | None = None) -> list[str]:
    """The cells of :func:`envelope` that miss a goal, each as one line naming the cell and what it misses: not
    every run completed, |radius error| median over ``p50`` or p90 over ``p90`` (%), or (unless ``worse`` is
    None) a run with the compensation more than ``worse`` percentage points worse than without it. Empty: every
    cell meets it."""
    keys = [c for c in ("robot", "radius", "turn_dir", "bumps", "stride") if c in env.columns]
    misses = []
    for _, r in env.iterrows():
        why = []
        if r["completed"] < r["runs"]:
            why.append(f"{int(r['completed'])} of {int(r['runs'])} completed")
        if not math.isfinite(r["p50"]):
            why.append("|radius error| not measured (metrics.MIN_ARC_DEG: too short a run?)")
        else:
            if r["p50"] > p50:
                why.append(f"p50 {_f(r['p50'])} % > {p50:g} %")
            if r["p90"] > p90:
                why.append(f"p90 {_f(r['p90'])} % > {p90:g} %")
        if worse is not None and math.isfinite(r["vs_off_max"]) and r["vs_off_max"] > worse:
            why.append(f"compensation worse by {r['vs_off_max']:.2f} pp > {worse:g}")
        if why:
            misses.append(", ".join(f"{k} {r[k]}" for k in keys) + ": " + "; ".join(why))
    return misses


def mode_ordering(df, by: str = "robot"):
    """Per ``by`` value and controller mode (``mode``, the paper's 0 fixed, 1 variable, 2 proposed): runs,
    completed, mean |radius error| (%) counting a run that did not complete as 100 % (``score``), and per ``by``
    value whether fixed < variable < proposed holds (``ordered``: completed non-decreasing and score strictly
    decreasing from mode 0 to 2)."""
    import pandas as pd

    d = df.assign(err=pd.to_numeric(df["turn_radius_error_pct"], errors="coerce").abs())
    if by == "robot":
        d["robot"] = d["robot"].map(robot_name)
    d.loc[d["status"] != "completed", "err"] = 100.0
    out = []
    for key, g in d.groupby(by, sort=False):
        cells = {}
        for mode, m in g.groupby("mode", sort=True):
            cells[int(mode)] = (len(m), int((m["status"] == "completed").sum()), float(m["err"].dropna().mean()))
        rates = [cells[k][1] / cells[k][0] for k in (0, 1, 2) if k in cells]
        scores = [cells[k][2] for k in (0, 1, 2) if k in cells]
        ordered = (len(cells) == 3 and rates[0] <= rates[1] <= rates[2] and scores[0] > scores[1] > scores[2])
        for mode, (n, ok, score) in cells.items():
            out.append({by: key, "mode": mode, "runs": n, "completed": ok, "score": score, "ordered": ordered})
    return pd.DataFrame(out)


ROBOT_GOAL = {"p50": 1.0, "p90": 3.0, "worse": 0.5}
"""Issue 28's envelope goal per cell of a tuning robot: every run completed, |radius error| median <= 1 % and
p90 <= 3 %, no run with the compensation more than 0.5 percentage point worse than without it."""
HELDOUT_GOAL = {"p50": 2.0, "p90": 5.0, "worse": None}
"""Issue 28's goal per cell of a robot the rules were not tuned on (flat and 4 % bumps, the compensation on):
every run completed, |radius error| median <= 2 % and p90 <= 5 % (no on - off criterion)."""


def robot_envelope_report(out: Path, goal: dict[str, float | None] = ROBOT_GOAL, *, name: str = "robots_envelope",
                          title: str = "Issue 28's goal") -> str:
    """The envelope table per robot of a sweep over robots in their own units (:data:`RELATIVE`; its
    ``results.csv`` in ``out``) with the ``goal`` check (:func:`envelope_goal`: :data:`ROBOT_GOAL`,
    :data:`HELDOUT_GOAL`), written to ``out/<name>_<robot>.md``; returns the text of all robots."""
    import pandas as pd

    out = Path(out)
    env = envelope(pd.read_csv(out / RESULTS_FILE), ("robot", "radius", "turn_dir", "bumps", "stride"),
                   columns=RELATIVE)
    goal_words = (f"100 % completed, p50 <= {goal['p50']:g} %, p90 <= {goal['p90']:g} %"
                  + ("" if goal.get("worse") is None else f", on - off <= {goal['worse']:g} pp"))
    texts = []
    for robot, cells in env.groupby("robot", sort=False):
        md = envelope_markdown(cells.drop(columns="robot"), relative=True, worst=True)
        misses = envelope_goal(cells, **goal)
        check = (f"goal met in all {len(cells)} cells" if not misses else
                 f"goal missed in {len(misses)} of {len(cells)} cells:\n" + "\n".join(f"- {m}" for m in misses))
        text = f"{md}\n{title} ({goal_words}): {check}\n"
        (out / f"{name}_{robot}.md").write_text(text, encoding="utf-8")
        texts.append(f"{robot}:\n\n{text}")
    return "\n".join(texts)


def heldout_envelope_report(out: Path) -> str:
    """:func:`robot_envelope_report` of the held-out robots (robots_heldout.yaml) with the :data:`HELDOUT_GOAL`
    check, written to ``out/robots_heldout_<robot>.md``."""
    return robot_envelope_report(out, HELDOUT_GOAL, name="robots_heldout", title="Issue 28's held-out goal")


def mode_ordering_report(out: Path) -> str:
    """Per robot and controller mode of a sweep over robots (``results.csv`` in ``out``): the grouped summary
    (:func:`grouped`: completed, |radius error|, roll RMS, progress) and whether fixed < variable < proposed holds
    (:func:`mode_ordering`), written to ``out/robots_paper_table.md``; returns the text."""
    import pandas as pd

    out = Path(out)
    df = pd.read_csv(out / RESULTS_FILE)
    df["robot"] = df["robot"].map(robot_name)
    md = markdown(grouped(df, ["robot", "mode"]), ["robot", "mode"])
    lines = []
    for robot, g in mode_ordering(df).groupby("robot", sort=False):
        cells = "; ".join(f"{labels.MODE_NAMES[int(r['mode'])]} {int(r['completed'])} of {int(r['runs'])} completed, "
                          + ("n/a" if not math.isfinite(r["score"]) else f"{r['score']:.2f} %")
                          for _, r in g.iterrows())
        holds = "holds" if g["ordered"].iloc[0] else "does not hold"
        lines.append(f"- {robot}: fixed < variable < proposed {holds} ({cells})")
    text = (f"{md}\nOrdering (completed runs non-decreasing, mean |radius error| with a run that did not complete "
            "as 100 % strictly decreasing):\n" + "\n".join(lines) + "\n")
    (out / "robots_paper_table.md").write_text(text, encoding="utf-8")
    return text


def write_outputs(sweep, out: Path, *, summary_md: Path | None = None, group_by: list[str] | None = None,
                  report: bool = True, skipped_text: str = "") -> dict[str, Any]:
    """From ``out/runs.jsonl``: write ``results.csv``, ``summary.md`` (and ``summary_md`` if given, marked as
    quadturn's and replacing only such a file, :func:`quadturn.master.outputs.staged_file`) and
    ``report.html``; returns ``{"table": df, "summary": grouped df, "markdown": str, "extra_rows": n}`` where
    ``extra_rows`` counts rows in runs.jsonl that are not runs of this sweep (left out)."""
    from quadturn.sweep import report as _report

    out = Path(out)
    rows = read_rows(out / RUNS_FILE)
    planned = {r.id for r in sweep.runs}
    df = table(sweep, rows)
    write_csv(df, out / RESULTS_FILE)
    by = group_by if group_by is not None else group_columns(sweep)
    for col in by:
        if col not in df.columns:
            from quadturn.scenario import ScenarioError

            raise ScenarioError(sweep.file, "--group-by", f"unknown column {col!r} (columns: {', '.join(df.columns)})")
    summary_df = grouped(df, by)
    md = markdown(summary_df, by, context(sweep)) if not df.empty else "(no runs)\n"
    (out / "summary.md").write_text(md, encoding="utf-8")
    if summary_md is not None:
        from quadturn.files import TEXT_MARKER
        from quadturn.master.outputs import staged_file

        Path(summary_md).parent.mkdir(parents=True, exist_ok=True)
        with staged_file(Path(summary_md), option="--summary-md") as tmp:
            tmp.write_text(f"{TEXT_MARKER}\n{md}", encoding="utf-8")
    if report:
        _report.build(sweep, df, summary_df, by, out / "report.html", skipped_text=skipped_text)
    return {"table": df, "summary": summary_df, "markdown": md,
            "extra_rows": sum(1 for r in rows if r["id"] not in planned)}
