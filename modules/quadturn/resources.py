"""Where quadturn's own files are, in a source checkout and in an installed package alike.

The FMU wrapper's C sources live in the checkout's ``fmus/casadi_cs/`` and the shipped scenarios in
``scenarios/``; ``pyproject.toml`` maps both into the wheel as the data-only packages ``quadturn._wrapper`` and
``quadturn._scenarios``. An editable install (``pip install -e``) keeps using the checkout's folders. Files quadturn
builds (controller FMUs, the native libraries) go to the per-user cache :func:`cache_dir`.
"""

from __future__ import annotations

import errno
import functools
import hashlib
import os
import shutil
import tempfile
from collections.abc import Iterable
from contextlib import contextmanager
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


_UNWRITABLE = frozenset({errno.EACCES, errno.EPERM, errno.EROFS, errno.ENOSPC, errno.EDQUOT})


class CacheUnwritable(Exception):
    """The per-user cache folder cannot take a file quadturn must build (read-only, full, not permitted): a
    problem of the environment, not of quadturn (``str()`` is one line naming the folder and what to set)."""

    def __init__(self, folder: Path, strerror: str):
        self.folder = folder
        super().__init__(f"cache folder {folder}: {strerror}: set QUADTURN_CACHE_DIR to a writable folder with free "
                         "space (built FMUs and libraries, a few MB)")


@contextmanager
def writing_cache():
    """Around writes into :func:`cache_dir`: a file system that refuses them (read-only, full, no permission)
    raises :class:`CacheUnwritable`; a build that failed while the cache's disk has less than 16 MB free too."""
    try:
        yield
    except OSError as e:
        if e.errno in _UNWRITABLE:
            raise CacheUnwritable(cache_dir(), e.strerror or os.strerror(e.errno)) from None
        raise
    except Exception:
        folder = cache_dir()
        probe = next((p for p in (folder, *folder.parents) if p.exists()), folder)
        try:
            full = shutil.disk_usage(probe).free < 16 * 2**20
        except OSError:
            full = False
        if full:
            raise CacheUnwritable(folder, os.strerror(errno.ENOSPC)) from None
        raise


@functools.cache
def package_fingerprint() -> str:
    """Hash of this installation's plant, master, metrics and robot description sources (the URDF and the code
    that derives a description from one): what decides a run's numbers besides the scenario and the FMUs (sweep
    workers and checkpoints are checked against it)."""
    files = [*sorted(PACKAGE.glob("plant/*.[pc]*")), *sorted(PACKAGE.glob("master/*.[pc]*")),
             PACKAGE / "metrics.py", PACKAGE / "robot.py", PACKAGE / "models.py",
             *sorted(PACKAGE.glob("data/*.urdf"))]
    h = hashlib.sha1()
    for f in files:
        if f.is_file():
            h.update(f.name.encode() + b"\0" + f.read_bytes())
    return h.hexdigest()[:12]


def default_mode(folder: bool = False) -> int:
    """The mode a new file (0666) or folder (0777) gets under the process's umask (0644 / 0755 under 022);
    ``tempfile.mkstemp`` and ``mkdtemp`` make 0600 / 0700 instead."""
    mask = os.umask(0)
    os.umask(mask)
    return (0o777 if folder else 0o666) & ~mask


def write_atomic(path: Path, data: bytes | Iterable[bytes]) -> None:
    """Write ``data`` (bytes, or its parts in order: a large page is not joined first) to ``path`` through a
    unique temporary file beside it, closed, then renamed into place: readers (other processes, Dask workers) see
    the old file or the whole new one, and a failed or interrupted write leaves nothing behind. The file gets the
    mode of a new file (:func:`default_mode`), not mkstemp's 0600."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        os.fchmod(fd, default_mode())
        with os.fdopen(fd, "wb") as f:
            for part in (data,) if isinstance(data, bytes | bytearray | memoryview) else data:
                f.write(part)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
