"""The ``quadturn`` console script. Its first lines make SIGINT and SIGTERM interrupts (KeyboardInterrupt), before
anything heavy is imported, so that a Ctrl-C or a SIGTERM in any phase (start-up, set-up, running, writing) ends
the command with one line and exit 130; the commands themselves are :mod:`quadturn.cli`. The garbage collector
waits for the end of the start-up (:func:`start_up_done`); numpy's OpenBLAS gets one thread (:func:`one_blas_thread`);
``quadturn run`` ends without the interpreter's teardown once its output is out (:func:`fast_exit`).
Importing this module changes nothing (worker processes spawned by the command import the script again as
``__mp_main__``)."""

import gc
import os
import signal
import sys

from quadturn.signals import interrupt

SIGNALS = (signal.SIGINT, signal.SIGTERM)
_held = False
"""Whether :func:`main` holds the cyclic garbage collector off (until :func:`start_up_done`)."""


def start_up_done() -> None:
    """The end of a command's start-up (its imports; for ``quadturn run`` the built Execution): what it made moves
    to the garbage collector's permanent generation (``gc.freeze``), and the collector, held off by :func:`main`
    since its first line, runs again. Start-up allocates hundreds of thousands of long-lived objects and hardly any
    garbage: the collector's passes over them cost a 1 s run 50-80 ms. Nothing happens when :func:`main` did not
    hold it (``quadturn.cli.main`` called from one's own code, a second call)."""
    global _held
    if _held:
        _held = False
        gc.freeze()
        gc.enable()


BLAS_THREADS = ("OPENBLAS_NUM_THREADS", "GOTO_NUM_THREADS", "OMP_NUM_THREADS")
"""The variables OpenBLAS reads for its thread count, in its order."""


def one_blas_thread() -> None:
    """``OPENBLAS_NUM_THREADS=1`` unless one of :data:`BLAS_THREADS` is set (the user's choice stands), before numpy
    is imported. numpy's OpenBLAS starts a thread per core on import, and each one spins on its queue for about
    0.1 s before it sleeps: 50 ms of CPU of every command, taken from the main thread on a busy machine. quadturn's
    linear algebra is 3x3 to 6x6 (the report's poses, the metrics' fits), which OpenBLAS runs on one thread
    anyway; the variable is inherited by the processes the command starts (compare and sweep workers: one
    BLAS thread each beside their siblings)."""
    if not any(os.environ.get(v) for v in BLAS_THREADS):
        os.environ["OPENBLAS_NUM_THREADS"] = "1"


def main() -> int:
    global _held
    for s in SIGNALS:
        signal.signal(s, interrupt)
    one_blas_thread()
    if gc.isenabled():
        gc.disable()
        _held = True
    try:
        import quadturn

        quadturn.FIELD_DOCSTRINGS = sys.argv[1:2] == ["schema"]  # only its JSON Schema shows them
        from quadturn import cli

        code = cli.main()
    except KeyboardInterrupt:  # before the commands' own handling (importing, parsing the options)
        for s in SIGNALS:
            signal.signal(s, signal.SIG_IGN)
        print("quadturn: interrupted (nothing written)", file=sys.stderr)
        return 130
    if sys.argv[1:2] in FAST_EXIT:
        fast_exit(code)
    return code


FAST_EXIT = (["run"],)
"""The commands whose process ends through :func:`fast_exit`: ``quadturn run`` has written its folder (staged, each
file closed, then renamed into place) and printed its lines when :func:`quadturn.cli.main` returns."""


def fast_exit(code: int) -> None:
    """End the process with ``code`` now, without the interpreter's teardown (freeing each of the hundreds of
    thousands of objects the start-up made, then the C libraries' exit handlers and C++ static destructors: 20-30
    ms of a 1 s run). What the teardown does for the command's output is done first: stdout and stderr flushed,
    the functions registered with :mod:`atexit` run (quadturn's scratch folder removed, logging's and the
    libraries' own, ``weakref.finalize`` callbacks), then C's stdio buffers flushed (``fflush(NULL)``: what DART or
    an FMU printed through ``printf`` or ``std::cout``). Nothing of a run is written through a destructor: its
    files are closed and renamed into place before :func:`quadturn.cli.main` returns. Returns, leaving the
    ordinary exit to do it all, while another Python thread is alive (the interpreter would wait for it) or when
    a flush fails (the ordinary exit reports it)."""
    import atexit
    import threading

    if threading.active_count() > 1 or not isinstance(code, int):
        return
    try:
        _flush()
    except (OSError, ValueError):
        return
    atexit._run_exitfuncs()  # and clears them: the ordinary exit, if it still comes, does not run them again
    try:
        _flush()
        import ctypes

        ctypes.CDLL(None).fflush(None)
    except (OSError, ValueError):
        return
    os._exit(code)


def _flush() -> None:
    for stream in (sys.stdout, sys.stderr):
        if stream is not None:
            stream.flush()
