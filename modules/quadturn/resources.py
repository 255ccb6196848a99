"""Where quadturn's own files are, in a source checkout and in an installed package alike.

The FMU wrapper's C sources live in the checkout's ``fmus/casadi_cs/`` and the shipped scenarios in
``scenarios/``; ``pyproject.toml`` maps both into the wheel as the data-only packages ``quadturn._wrapper`` and
``quadturn._scenarios``. An editable install (``pip install -e``) keeps using the checkout's folders. Files quadturn
builds (controller FMUs, the native libraries) go to the per-user cache :func:`cache_dir`.
"""

from __future__ import annotations

import functools
import hashlib
import os
import tempfile
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent
CHECKOUT = PACKAGE.parents[1]
"""The source checkout's root when quadturn runs from one (``modules/quadturn`` → the repository)."""


def _find(installed: str, checkout: str, probe: str) -> Path:
    for folder in (PACKAGE / installed, CHECKOUT / checkout):
        if (folder / probe).is_file():
            return folder
    raise FileNotFoundError(f"quadturn's {checkout}/ files are missing (looked for {probe} in "
                            f"{PACKAGE / installed} and {CHECKOUT / checkout}): reinstall the package")


def wrapper_dir() -> Path:
    """The generic FMI wrappers' C sources (``cs_core.c``, ``fmi2Functions.c``, ``fmi3Functions.c``, headers)."""
    return _find("_wrapper", "fmus/casadi_cs", "fmi2Functions.c")


def scenarios_dir() -> Path:
    """The shipped scenarios (``*.yaml``, bases ``_*.yaml``) with ``sweeps/`` under it."""
    return _find("_scenarios", "scenarios", "_base.yaml")


def cache_dir() -> Path:
    """Per-user cache for built files: ``$QUADTURN_CACHE_DIR``, else ``$XDG_CACHE_HOME/quadturn``, else
    ``~/.cache/quadturn``."""
    env = os.environ.get("QUADTURN_CACHE_DIR")
    if env:
        return Path(env)
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "quadturn"


@functools.cache
def package_fingerprint() -> str:
    """Hash of this installation's plant, master, metrics and robot description sources: what decides a run's
    numbers besides the scenario and the FMUs (sweep workers and checkpoints are checked against it)."""
    files = [*sorted(PACKAGE.glob("plant/*.[pc]*")), *sorted(PACKAGE.glob("master/*.[pc]*")),
             PACKAGE / "metrics.py", *sorted(PACKAGE.glob("data/*.urdf"))]
    h = hashlib.sha1()
    for f in files:
        if f.is_file():
            h.update(f.name.encode() + b"\0" + f.read_bytes())
    return h.hexdigest()[:12]


def write_atomic(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a unique temporary file beside it, renamed into place: readers (other
    processes, Dask workers) see the old file or the whole new one, and a failed write leaves nothing behind."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
