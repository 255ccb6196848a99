"""Writing a run's folder: ``timeseries.csv``, ``columns.json``, ``summary.json``, ``report.html``, and the
output folders of quadturn's commands in general.

Every folder quadturn writes holds a :data:`MARKER` file listing what it wrote. :func:`staging` replaces an
existing destination only when it is empty or holds nothing but what a quadturn command of an accepted kind wrote
(folders of the same files written before the marker existed are recognised too); anything else, the working
folder or one of its parents, a folder holding an input of the run, or a destination another quadturn command is
writing (a lock file beside it) is refused with :class:`OutputError` before anything is computed
(:func:`check_out`). The new folder is written under a temporary name beside the destination and renamed into
place only when complete; every other exit removes the temporary folder and the parents it created.

Single files (a report's HTML, ``fmu build --out``, ``sweep --summary-md``) follow the same rule through
:func:`staged_file`: a new file, an empty one or one quadturn wrote (a marker in it, :mod:`quadturn.files`) is
replaced, anything else refused. A killed writer's staging stays until the next writer beside it: the lock file
(``flock``, released by the kernel when its holder dies) records the staging's name, and a writer that takes a free
lock removes what it records (:func:`remove_stale`).
"""

from __future__ import annotations

import json
import math
import os
import secrets
import shutil
from collections.abc import Callable, Iterable
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from quadturn import files, metrics
from quadturn.files import OutputError, named, read_bytes
from quadturn.master.execution import RunResult, summary_time_info
from quadturn.master.interrupts import blocked
from quadturn.master.observer import FRAMES_FILE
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
    cols = result.recorder.view()
    p = result.fmus.get(CTRL, {}).get("parameters", {})
    m = metrics.summarize(cols, radius=float(p.get("radius", math.nan)), turn_dir=int(p.get("turn_dir", 1)),
                          period=float(p.get("period", 1.0)), stride=float(p.get("stride", math.nan)),
                          mass=result.robot_mass)
    status, reason = result.status, result.reason
    if status == "completed" and m["stuck_since_s"] is not None:
        status, reason = "stuck", (f"ran the full {result.sim_time:g} s, but from t = {m['stuck_since_s']:g} s the "
                                   f"trunk gained less than {metrics.STUCK_FRACTION:.0%} of the stride per period")
    out: dict[str, Any] = {
        "schema_version": SCHEMA_VERSION,
        "scenario": sc.name,
        "scenario_file": sc.file,
        "description": sc.description,
        "status": status,
        "end_reason": reason,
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
        "robot": {**sc.robot.model_dump(), "mass_kg": result.robot_mass,
                  "description": sc.robot_description().geometry()},
        "terrain": result.terrain,
        "fmus": result.fmus,
        "connections": result.connections,
        "events": [e.model_dump(exclude_none=True) for e in sc.events],
        "warnings": result.warnings,
        **({"resumed_from": result.resumed_from} if result.resumed_from is not None else {}),
        **({"checkpoints": result.checkpoints} if result.checkpoints else {}),
        "files": {"timeseries": "timeseries.csv", "columns": "columns.json", "report": "report.html",
                  **({"replay": FRAMES_FILE} if result.frames is not None else {})},
    }
    return jsonable(out)


MARKER = ".quadturn"
"""Written into every output folder: ``{"written_by": "quadturn", "kind": ..., "files": [relative paths]}``."""
REPLACES = ("run", "compare")
"""The kinds of folder ``run`` and ``compare`` replace (a sweep's folder, say, is not theirs to delete)."""
_LEGACY_FILES = frozenset({"timeseries.csv", "columns.json", "summary.json", "report.html", "summary.csv"})


def mark(folder: Path, kind: str) -> None:
    """Write ``folder``'s :data:`MARKER`, listing every file in it, as a folder of this ``kind`` (run, compare...)."""
    folder = Path(folder)
    files, _, _ = _contents(folder)
    files = sorted((files - {MARKER}) | {MARKER})
    (folder / MARKER).write_text(json.dumps({"written_by": "quadturn", "kind": kind, "files": files}) + "\n")


def _contents(folder: Path) -> tuple[set[str], set[str], list[str]]:
    """(files, folders, other entries such as symbolic links) under ``folder``, as relative POSIX paths."""
    files: set[str] = set()
    dirs: set[str] = set()
    other: list[str] = []
    for root, dirnames, filenames in os.walk(folder):
        rel = Path(root).relative_to(folder)
        for name in sorted(dirnames + filenames):
            path, r = Path(root) / name, (rel / name).as_posix()
            if path.is_symlink() or not (path.is_file() or path.is_dir()):
                other.append(r)
            elif path.is_dir():
                dirs.add(r)
            else:
                files.add(r)
        dirnames[:] = [d for d in dirnames if not (Path(root) / d).is_symlink()]
    return files, dirs, other


def _written(folder: Path, files: set[str]) -> tuple[str | None, set[str]]:
    """(kind, files quadturn wrote) by ``folder``'s marker, or for a folder from before markers the run and compare
    files by name (kind None when neither)."""
    try:
        m = json.loads(read_bytes(folder / MARKER))  # a FIFO there is refused, not waited on
        if m.get("written_by") == "quadturn" and isinstance(m.get("files"), list):
            return str(m.get("kind")), {str(f) for f in m["files"]}
    except (OSError, ValueError, AttributeError):
        pass
    if MARKER in files or "summary.json" not in files:
        return None, set()
    return "run", {f for f in files if f.count("/") <= 1 and f.rsplit("/", 1)[-1] in _LEGACY_FILES}


def folder_kind(folder: Path) -> str | None:
    """The kind of quadturn folder ``folder`` is by its marker (run, compare, sweep...), None when it has none."""
    kind, _ = _written(Path(folder), set())
    return kind


def _refusal(folder: Path, replaces: Iterable[str]) -> str | None:
    """Why the existing ``folder`` may not be replaced (None: it may)."""
    if folder.is_symlink():
        return "is a symbolic link (give the folder it points to, or another one)"
    if not folder.is_dir():
        return "exists and is not a folder"
    files, dirs, other = _contents(folder)
    if not files and not dirs and not other:
        return None
    kind, written = _written(folder, files)
    listed_dirs = {p.as_posix() for f in written for p in Path(f).parents} - {"."}
    alien_dirs = dirs - listed_dirs
    foreign = [f"{d}/" if d in dirs else d for d in sorted({*other, *(files - written), *alien_dirs},
                                                            key=lambda d: (d in dirs, d))
               if not any(p.as_posix() in alien_dirs for p in Path(d).parents)]
    if kind is None or foreign:
        more = f" and {len(foreign) - 1} more" if len(foreign) > 1 else ""
        return (f"holds {foreign[0] if foreign else 'files'}{more}, which quadturn did not write; choose another "
                "folder (nothing was replaced)")
    if kind not in replaces:
        return f"holds a quadturn {kind}, not replaced by this command; choose another folder"
    return None


def check_out(dest: Path, inputs: Iterable[Path | str | None] = (), replaces: Iterable[str] = REPLACES) -> Path:
    """Check, before anything is computed, that ``dest`` may be written (see the module docstring); ``inputs`` are
    files the run reads. Returns ``dest``'s real path; raises :class:`OutputError`."""
    dest = Path(dest)
    if dest.is_symlink():
        raise OutputError(f"{dest}: is a symbolic link (give the folder it points to, or another one)")
    real = Path(os.path.realpath(dest))
    cwd = Path(os.path.realpath(Path.cwd()))
    if real == cwd or real in cwd.parents:
        raise OutputError(f"{dest}: is the working folder or one of its parents; give a new or quadturn-written "
                          "folder")
    for f in inputs:
        if f is not None and real in Path(os.path.realpath(f)).parents:
            raise OutputError(f"{dest}: holds {f}, which this run reads; choose another folder")
    above = real.parent
    while not above.exists():
        above = above.parent
    if not above.is_dir():
        raise OutputError(f"{dest}: {above} is not a folder")
    if real.exists() or real.is_symlink():
        why = _refusal(real, replaces)
        if why is not None:
            raise OutputError(f"{dest}: {why}")
    return real


def _make_parents(folder: Path, dest: Path) -> list[Path]:
    """Create ``folder`` and its missing parents; returns those created, deepest first."""
    missing: list[Path] = []
    p = folder
    while not p.exists():
        missing.append(p)
        p = p.parent
    made: list[Path] = []
    for d in reversed(missing):
        try:
            d.mkdir()
        except FileExistsError:
            continue
        except OSError as e:
            _remove_empty(made)
            raise OutputError(f"{dest}: cannot create {d}: {e.strerror}") from None
        made.insert(0, d)
    return made


def _remove_empty(folders: list[Path]) -> None:
    for d in folders:
        try:
            d.rmdir()
        except OSError:
            return


def _lock(real: Path, dest: Path) -> tuple[int, Path]:
    """An exclusive lock on ``real`` (the lock file ``.<name>.lock`` beside it), or :class:`OutputError`; what a
    dead writer of ``real`` left (its recorded staging) is removed first, and so is that of dead writers of its
    siblings (:func:`remove_stale`)."""
    path = _lock_path(real)
    try:
        fd = files.lock(path)
    except OSError as e:
        raise OutputError(f"{dest}: cannot write beside it: {e.strerror}") from None
    if fd is None:
        raise OutputError(f"{dest}: another quadturn command is writing it; wait for it or choose another "
                          "one")
    _recover(real.parent, files.read_record(fd))
    if str(real.parent) not in _swept:  # once a process per folder (a sweep stages thousands of run folders)
        remove_stale(real.parent)
        _swept.add(str(real.parent))
    return fd, path


_swept: set[str] = set()


def _lock_path(real: Path) -> Path:
    return real.parent / f".{real.name}.lock"


def _staging_name(real: Path) -> str:
    return f".{real.name}.{os.getpid()}-{secrets.token_hex(4)}.tmp"


def _recover(folder: Path, rec: dict | None) -> list[Path]:
    """Undo what the dead writer of ``rec`` (its lock's record) left in ``folder``: its staging removed, a
    destination it had moved aside put back (or, when the new one was in place, removed). Only names of the
    writer's own pattern (``.<dest>.*.tmp``, ``.<dest>.old-<pid>``) are touched; returns what was removed."""
    if rec is None or not isinstance(rec.get("dest"), str):
        return []
    dest = rec["dest"]
    removed: list[Path] = []
    staged, old = rec.get("staging"), rec.get("old")
    if (isinstance(staged, str) and "/" not in staged and staged.startswith(f".{dest}.") and staged.endswith(".tmp")
            and (folder / staged).exists()):
        files.remove(folder / staged)
        removed.append(folder / staged)
    if (isinstance(old, str) and "/" not in old and old.startswith(f".{dest}.old-")
            and (folder / old).exists() and "/" not in dest):
        if (folder / dest).exists() or (folder / dest).is_symlink():
            files.remove(folder / old)
            removed.append(folder / old)
        else:
            (folder / old).rename(folder / dest)
    return removed


def remove_stale(folder: Path) -> list[Path]:
    """Remove from ``folder`` what dead quadturn writers left (their lock files free and recorded by
    quadturn): staging folders and files, destinations moved aside; returns what was removed. The staging of a
    live writer, and anything not recorded in a quadturn lock, stay."""
    removed: list[Path] = []
    try:
        locks = sorted(p for p in Path(folder).glob(".*.lock") if p.is_file() and not p.is_symlink())
    except OSError:
        return removed
    for path in locks:
        try:
            fd = files.lock(path, create=False)
        except OSError:
            continue
        if fd is None:  # its writer is alive
            continue
        try:
            rec = files.read_record(fd)
            if rec is not None and path.name == f".{rec.get('dest')}.lock":  # a lock speaks only for its own dest
                removed += _recover(Path(folder), rec)
                path.unlink()
        finally:
            os.close(fd)
    return removed


def _unlock(lock: tuple[int, Path]) -> None:
    os.unlink(lock[1])
    os.close(lock[0])


@contextmanager
def staging(dest: Path, inputs: Iterable[Path | str | None] = (), kind: str = "run",
            replaces: Iterable[str] = REPLACES):
    """Yield a fresh temporary folder beside ``dest``; when the block succeeds, mark it as a ``kind`` folder and
    rename it to ``dest`` (replacing what :func:`check_out` allows). On any other exit nothing of it is left: no
    temporary folder, lock file or created parent. Raises :class:`OutputError` before the block runs."""
    dest = Path(dest)
    replaces = tuple(replaces)
    real = check_out(dest, inputs, replaces)
    made = _make_parents(real.parent, dest)
    lock = tmp = old = None
    done = False
    try:
        lock = _lock(real, dest)
        check_out(dest, inputs, replaces)  # again: another command may have written it before we held the lock
        tmp = real.parent / _staging_name(real)
        old = real.parent / f".{real.name}.old-{os.getpid()}"
        files.record(lock[0], dest=real.name, staging=tmp.name, old=old.name)
        tmp.mkdir()
        yield tmp
        mark(tmp, kind)
        with blocked():
            if real.exists() or real.is_symlink():
                why = _refusal(real, replaces)
                if why is not None:  # changed while we ran
                    raise OutputError(f"{dest}: {why}")
                real.rename(old)
            tmp.rename(real)
            done = True
    finally:
        with blocked():
            if old is not None and done:
                shutil.rmtree(old, ignore_errors=True)
            elif old is not None and old.exists() and not real.exists():  # interrupted between the renames
                old.rename(real)
            if tmp is not None and not done:
                shutil.rmtree(tmp, ignore_errors=True)
            if lock is not None:
                _unlock(lock)
            if not done:
                _remove_empty(made)


def file_refusal(path: Path, owned=files.carries_marker) -> str | None:
    """Why the single file ``path`` may not be written (None: it may): only a new file, an empty one or one
    ``owned(path)`` tells quadturn wrote is replaced."""
    if path.is_symlink():
        return "is a symbolic link (give the file it points to, or another name)"
    if not path.exists():
        return None
    if path.is_dir():
        return "is a folder; expected the file to write"
    if not path.is_file():
        return "exists and is not a regular file"
    if path.stat().st_size == 0 or owned(path):
        return None
    return "exists and quadturn did not write it; choose another file name (nothing was replaced)"


def check_file_out(dest: Path, owned=files.carries_marker, option: str = "--out") -> Path:
    """Check, before anything is computed, that the single file ``dest`` may be written (:func:`file_refusal`;
    its folder must exist); returns ``dest``; raises :class:`OutputError` naming ``option`` and the file."""
    dest = Path(dest)
    why = file_refusal(dest, owned)
    if why is None and not dest.parent.is_dir():
        why = f"folder {dest.parent} does not exist"
    if why is not None:
        raise OutputError(f"{option} {dest}: {why}")
    return dest


@contextmanager
def staged_file(dest: Path, owned=files.carries_marker, option: str = "--out"):
    """Yield a temporary path beside the single file ``dest``; when the block succeeds, rename it onto ``dest``
    (replacing only what :func:`check_file_out` allows, checked again under ``dest``'s lock). On any other exit
    nothing of it is left; a later writer beside it removes what a killed one left."""
    dest = Path(check_file_out(dest, owned, option))
    lock = tmp = None
    try:
        try:
            lock = _lock(dest, dest)
        except OutputError as e:
            raise OutputError(f"{option} {e}") from None
        check_file_out(dest, owned, option)
        tmp = dest.parent / _staging_name(dest)
        files.record(lock[0], dest=dest.name, staging=tmp.name)
        yield tmp
        with blocked():
            why = file_refusal(dest, owned)
            if why is not None:  # written by something else while we ran
                raise OutputError(f"{option} {dest}: {why}")
            os.replace(tmp, dest)
    finally:
        with blocked():
            if tmp is not None:
                files.remove(tmp)
            if lock is not None:
                _unlock(lock)


def write_run(result: RunResult, folder: Path, report: Callable[[Path], None] | None = None) -> dict[str, Any]:
    """Write the CSV, columns sidecar, summary and (unless ``report`` is False-y) the HTML report into
    ``folder``; returns the summary."""
    folder = Path(folder)
    rec = result.recorder
    s = summary(result)
    files = [("timeseries.csv", rec.write_csv), ("columns.json", rec.write_columns),
             *([(FRAMES_FILE, result.frames.write)] if result.frames is not None else []),
             ("summary.json", lambda p: p.write_text(json.dumps(s, indent=2, sort_keys=False) + "\n"))]
    for name, write in files:
        with named(folder / name):
            write(folder / name)
    if report is not None:
        report(folder)
    return s
