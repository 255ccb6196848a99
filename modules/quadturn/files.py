"""What quadturn owns on disk, and how it tells its own files and folders from anything else.

- Single files carry a marker in their first bytes: HTML pages :data:`HTML_GENERATOR` in their head, Markdown
  :data:`TEXT_MARKER` on its first line (:func:`carries_marker`).
- Owner locks: a writer holds an ``flock`` on a lock file for as long as it lives; the kernel releases it when the
  process dies (SIGKILL included), so :func:`lock` taking it proves the previous owner dead, whatever process now
  has its pid. The lock file records the owner (pid, start time) and what it is writing (:func:`record`), which
  tells a later command what to remove; a lock file quadturn did not record is never acted on.
- The per-process scratch folder :func:`scratch_dir` (FMU extractions, temporary builds) under
  ``$TMPDIR/quadturn-<uid>/``: removed when the process exits (and the root with the last one); the next quadturn
  process removes those of dead processes (their lock free).
- Reading the files a user names (scenario, base, sweep, checkpoint, FMU, run-folder files): each must be a regular
  file, checked before a byte is read, so that a FIFO, a device such as ``/dev/zero`` or a folder is refused at once
  instead of blocking or reading forever. Every such reader goes through :func:`check_regular` (when a library
  opens the file itself) or :func:`read_bytes`/:func:`read_text`, and turns :class:`FileProblem` into its own
  one-line error naming the file.
"""

from __future__ import annotations

import atexit
import errno
import fcntl
import json
import os
import shutil
import stat
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path

HTML_GENERATOR = "<meta name='generator' content='quadturn'>"
"""In the head of every HTML page quadturn writes."""
HTML_HEAD = "<!DOCTYPE html>\n<html lang='en'><head><meta charset='utf-8'>" + HTML_GENERATOR
"""How every HTML page quadturn writes begins."""
TEXT_MARKER = "<!-- written by quadturn -->"
"""The first line of a Markdown file quadturn writes outside its folders (``sweep --summary-md``)."""
_MARKERS = (HTML_GENERATOR.encode(), TEXT_MARKER.encode())
_HEAD = 4096


class OutputError(ValueError):
    """An output file or folder quadturn must not write; ``str()`` is one line naming it."""


def carries_marker(path: Path) -> bool:
    """Whether ``path`` is a regular file whose first bytes hold one of quadturn's markers."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_NOCTTY | os.O_CLOEXEC)  # a FIFO opens at once
    except (OSError, ValueError):
        return False
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            return False
        head = os.pread(fd, _HEAD, 0)
    except OSError:
        return False
    finally:
        os.close(fd)
    return any(m in head for m in _MARKERS)


def lock(path: Path, create: bool = True) -> int | None:
    """An exclusive ``flock`` on ``path`` (created when missing and ``create``) as an open file descriptor, or
    None when another process holds it (or, without ``create``, when there is no such file)."""
    while True:
        try:
            fd = os.open(path, os.O_RDWR | (os.O_CREAT if create else 0) | os.O_NOFOLLOW, 0o644)
        except FileNotFoundError:
            if create:
                raise
            return None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as e:
            os.close(fd)
            if e.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                return None
            raise
        try:
            if os.stat(path, follow_symlinks=False).st_ino == os.fstat(fd).st_ino:  # not unlinked meanwhile
                return fd
        except FileNotFoundError:
            pass
        os.close(fd)
        if not create:
            return None


def _started() -> float | None:
    """This process's start time (seconds since the epoch, from /proc), or None where /proc has none."""
    try:
        ticks = int(Path("/proc/self/stat").read_text().rsplit(")", 1)[1].split()[19])
        boot = next(float(line.split()[1]) for line in Path("/proc/stat").read_text().splitlines()
                    if line.startswith("btime "))
    except (OSError, ValueError, IndexError, StopIteration):
        return None
    return boot + ticks / os.sysconf("SC_CLK_TCK")


def record(fd: int, **what) -> None:
    """Write the owner record into the locked file ``fd``: pid, start time and ``what`` it is writing."""
    data = json.dumps({"written_by": "quadturn", "pid": os.getpid(), "started": _started(), **what}).encode()
    os.ftruncate(fd, 0)
    os.pwrite(fd, data + b"\n", 0)


def read_record(fd: int) -> dict | None:
    """The owner record of the locked file ``fd``, or None when it holds none of quadturn's."""
    try:
        m = json.loads(os.pread(fd, 1 << 16, 0))
    except (OSError, ValueError):
        return None
    return m if isinstance(m, dict) and m.get("written_by") == "quadturn" else None


def remove(path: Path) -> None:
    """Remove the file or folder ``path`` (not following a symbolic link); nothing when it is gone."""
    try:
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path, ignore_errors=True)
        else:
            path.unlink()
    except FileNotFoundError:
        pass


_SCRATCH: dict[int, tuple[Path, int]] = {}
_LOCK_NAME = ".lock"
_UNLOCKED_AGE_S = 600.0
"""A scratch folder with no lock file yet is left alone this long (its process may be about to take it)."""


def scratch_root() -> Path:
    """``$TMPDIR/quadturn-<uid>``: this user's folder of per-process scratch folders (created 0700)."""
    root = Path(tempfile.gettempdir()) / f"quadturn-{os.getuid()}"
    try:
        root.mkdir(mode=0o700)
    except FileExistsError:
        pass
    st = os.lstat(root)
    if not stat.S_ISDIR(st.st_mode) or st.st_uid != os.getuid():
        raise OSError(errno.EACCES, "exists and is not a folder of this user's; remove it or set TMPDIR",
                      str(root))
    return root


def remove_stale_scratch(root: Path) -> list[Path]:
    """Remove the scratch folders under ``root`` whose process has ended (their lock free); returns them."""
    removed = []
    for d in sorted(root.iterdir()):
        if d.is_symlink() or not d.is_dir():
            continue
        fd = lock(d / _LOCK_NAME, create=False)
        if fd is None:
            try:
                if (d / _LOCK_NAME).exists() or time.time() - d.stat().st_mtime < _UNLOCKED_AGE_S:
                    continue
            except OSError:
                continue
        try:
            shutil.rmtree(d, ignore_errors=True)
            removed.append(d)
        finally:
            if fd is not None:
                os.close(fd)
    return removed


def scratch_dir() -> Path:
    """This process's own scratch folder (``$TMPDIR/quadturn-<uid>/<pid>-*``), created on first use after
    removing those of dead processes; removed at exit."""
    pid = os.getpid()
    if pid in _SCRATCH:
        return _SCRATCH[pid][0]
    for attempt in range(3):  # another process may remove the root, found empty, in between
        root = scratch_root()
        remove_stale_scratch(root)
        try:
            folder = Path(tempfile.mkdtemp(prefix=f"{pid}-", dir=root))
            break
        except FileNotFoundError:
            if attempt == 2:
                raise
    fd = lock(folder / _LOCK_NAME)
    record(fd, scratch=folder.name)
    _SCRATCH[pid] = (folder, fd)
    atexit.register(_remove_scratch, pid)
    return folder


def _remove_scratch(pid: int) -> None:
    if os.getpid() != pid or pid not in _SCRATCH:  # a forked child leaves its parent's folder alone
        return
    folder, fd = _SCRATCH.pop(pid)
    shutil.rmtree(folder, ignore_errors=True)
    os.close(fd)
    try:
        folder.parent.rmdir()  # the root too, when this was the last one
    except OSError:
        pass


_KINDS = ((stat.S_ISDIR, "a folder"), (stat.S_ISFIFO, "a FIFO"), (stat.S_ISCHR, "a character device"),
          (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket"))


class FileProblem(ValueError):
    """Why a named file cannot be read: ``str()`` is the problem alone (one line), without the file's name."""


def _oserror(e: OSError, missing: str) -> FileProblem:
    if e.errno == errno.ENOENT:
        return FileProblem(missing)
    return FileProblem(f"cannot read the file: {e.strerror or e}")


def _kind(mode: int) -> str | None:
    """None for a regular file, else what the file is (``a FIFO``...)."""
    if stat.S_ISREG(mode):
        return None
    return next((what for test, what in _KINDS if test(mode)), "not a regular file")


def check_regular(path: str | Path, missing: str = "file not found") -> Path:
    """``path`` if it names a regular file (a symbolic link to one included), else :class:`FileProblem`
    (``missing`` when it does not exist, ``not a file (a FIFO)``...). Never opens the file."""
    try:
        st = os.stat(path)
    except OSError as e:
        raise _oserror(e, missing) from None
    except ValueError as e:  # a NUL byte
        raise FileProblem(f"cannot use it as a file name: {e}") from None
    what = _kind(st.st_mode)
    if what is not None:
        raise FileProblem(f"not a file ({what})")
    return Path(path)


def read_bytes(path: str | Path, limit: int | None = None, missing: str = "file not found") -> bytes:
    """The bytes of the regular file ``path``; :class:`FileProblem` for anything else, for a file larger than
    ``limit`` bytes, or one that cannot be read. The file is opened without blocking (a FIFO opens at once) and
    checked on its descriptor, so nothing can swap it between the check and the read."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_NOCTTY | os.O_CLOEXEC)
    except OSError as e:
        raise _oserror(e, missing) from None
    except ValueError as e:
        raise FileProblem(f"cannot use it as a file name: {e}") from None
    try:
        st = os.fstat(fd)
        what = _kind(st.st_mode)
        if what is not None:
            raise FileProblem(f"not a file ({what})")
        if limit is not None and st.st_size > limit:
            raise FileProblem(f"{st.st_size} bytes, over the {limit} byte limit of such a file")
        os.set_blocking(fd, True)
        with os.fdopen(fd, "rb", closefd=False) as f:
            data = f.read() if limit is None else f.read(limit + 1)
    except OSError as e:
        raise _oserror(e, missing) from None
    finally:
        os.close(fd)
    if limit is not None and len(data) > limit:  # grew while read
        raise FileProblem(f"over the {limit} byte limit of such a file")
    return data


def read_text(path: str | Path, limit: int | None = None, missing: str = "file not found") -> str:
    """:func:`read_bytes` decoded as UTF-8; :class:`FileProblem` ``not UTF-8 text`` when it is not."""
    try:
        return read_bytes(path, limit, missing).decode()
    except UnicodeDecodeError as e:
        raise FileProblem(f"not UTF-8 text (byte {e.start})") from None


@contextmanager
def named(path: str | Path):
    """Writing ``path``: an OSError inside that names no file (``write()`` on a full disk) is raised again
    naming it, so that the one-line error says which file could not be written."""
    try:
        yield
    except OSError as e:
        if e.filename is None and e.errno is not None:
            raise OSError(e.errno, e.strerror or os.strerror(e.errno), str(path)) from None
        raise
