"""Build-on-first-use for quadturn's two small C hot paths (the plant step, the co-simulation algorithm).

Each C file is compiled with gcc into a shared library named by the hash of its source and flags, in the cache
folder ``$QUADTURN_CACHE_DIR`` (default ``~/.cache/quadturn``), and loaded with ctypes. The library is written to a
temporary name and renamed into place, so parallel processes (Dask workers) never load a half-written file. Without
gcc, or if the compile fails, :func:`load` raises :class:`NativeUnavailable` with the reason and callers fall back
to their Python implementation.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

from quadturn.resources import cache_dir

CFLAGS = ("-std=c99", "-O2", "-fPIC", "-shared", "-Wall", "-ffp-contract=off", "-fno-fast-math")
"""``-ffp-contract=off``: no fused multiply-add, so each product and sum rounds as the Python reference does."""


class NativeUnavailable(RuntimeError):
    """The C library cannot be built or loaded here (the message says why)."""


def library_path(source: Path) -> Path:
    """Where the library built from ``source`` lives in the cache."""
    digest = hashlib.sha256(source.read_bytes() + "\0".join(CFLAGS).encode()).hexdigest()[:16]
    return cache_dir() / f"{source.stem}-{digest}.so"


def build(source: Path) -> Path:
    """Compile ``source`` into the cache unless an identical build is there; returns the library path."""
    out = library_path(source)
    if out.is_file():
        return out
    cc = shutil.which(os.environ.get("CC", "gcc"))
    if cc is None:
        raise NativeUnavailable("no C compiler (gcc) on PATH")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{out.stem}-", suffix=".so", dir=out.parent)
    except OSError as e:
        raise NativeUnavailable(f"cannot write to the cache folder {out.parent} ({e.strerror}); set "
                                "QUADTURN_CACHE_DIR to a writable folder") from None
    os.close(fd)
    try:
        res = subprocess.run([cc, *CFLAGS, "-o", tmp, str(source), "-lm"], capture_output=True, text=True,
                             env={**os.environ, "LC_ALL": "C"})
        if res.returncode != 0:
            raise NativeUnavailable(f"compiling {source.name} failed: {res.stderr.strip()[:2000]}")
        os.replace(tmp, out)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return out


def load(source: Path) -> ctypes.PyDLL:
    """Build (if needed) and load ``source`` as a library called with the GIL held (like dartpy's own calls)."""
    try:
        return ctypes.PyDLL(str(build(source)))
    except OSError as e:
        raise NativeUnavailable(f"loading the library built from {source.name} failed: {e}") from None
