"""Writing a run's folder: ``timeseries.csv``, ``columns.json``, ``summary.json``, ``report.html``.

Folders are written under a temporary name next to the destination and renamed into place at the end, so a
destination never holds a half-written run; an existing destination is replaced only after the new one is
complete.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import tempfile
from collections.abc import Callable
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from quadturn import metrics
from quadturn.master.execution import RunResult, summary_time_info
from quadturn.scenario import CTRL

SCHEMA_VERSION = 1


def jsonable(v: Any) -> Any:
    """``v`` with numpy scalars made plain and non-finite floats made None, ready for json.dumps."""
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, dict):
        return {k: jsonable(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [jsonable(x) for x in v]
    if hasattr(v, "item"):
        return jsonable(v.item())
    return v


def summary(result: RunResult) -> dict[str, Any]:
    """The summary of a run: status, timing, metrics (:mod:`quadturn.metrics`) and what was run."""
    sc = result.scenario
    rec = result.recorder
    data = rec.table()
    cols = {c.name: data[:, j] for j, c in enumerate(rec.columns)}
    p = result.fmus.get(CTRL, {}).get("parameters", {})
    m = metrics.summarize(cols, radius=float(p.get("radius", math.nan)), turn_dir=int(p.get("turn_dir", 1)),
                          period=float(p.get("period", 1.0)))
    out: dict[str, Any] = {
        "schema_version": SCHEMA_VERSION,
        "scenario": sc.name,
        "scenario_file": sc.file,
        "description": sc.description,
        "status": result.status,
        "end_reason": result.reason,
        **summary_time_info(result),
        "steps": result.steps,
        "backend": result.backend,
        "duration_s": sc.duration,
        "seed": sc.seed,
        **m,
        "mode": p.get("mode"),
        "turn_dir": p.get("turn_dir"),
        "parameters": p,
        "step_sizes_s": {"communication": sc.steps.communication, "plant": sc.steps.plant},
        "output_interval_s": sc.outputs.interval,
        "robot": {**sc.robot.model_dump(), "mass_kg": result.robot_mass},
        "terrain": result.terrain,
        "fmus": result.fmus,
        "connections": result.connections,
        "events": [e.model_dump(exclude_none=True) for e in sc.events],
        "warnings": result.warnings,
        "files": {"timeseries": "timeseries.csv", "columns": "columns.json", "report": "report.html"},
    }
    return jsonable(out)


@contextmanager
def staging(dest: Path):
    """Yield a fresh temporary folder next to ``dest``; on success rename it to ``dest`` (replacing an existing
    one), on failure delete it."""
    dest = Path(dest)
    dest.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{dest.name}.", suffix=".tmp", dir=dest.parent))
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o777 & ~umask)
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    old = None
    if dest.exists():
        old = dest.parent / f".{dest.name}.old-{os.getpid()}"
        shutil.rmtree(old, ignore_errors=True)
        dest.rename(old)
    tmp.rename(dest)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def write_run(result: RunResult, folder: Path, report: Callable[[Path], None] | None = None) -> dict[str, Any]:
    """Write the CSV, columns sidecar, summary and (unless ``report`` is False-y) the HTML report into
    ``folder``; returns the summary."""
    folder = Path(folder)
    rec = result.recorder
    rec.write_csv(folder / "timeseries.csv")
    rec.write_columns(folder / "columns.json")
    s = summary(result)
    (folder / "summary.json").write_text(json.dumps(s, indent=2, sort_keys=False) + "\n")
    if report is not None:
        report(folder)
    return s
