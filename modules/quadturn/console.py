"""The ``quadturn`` console script. Its first lines make SIGINT and SIGTERM interrupts (KeyboardInterrupt), before
anything heavy is imported, so that a Ctrl-C or a SIGTERM in any phase (start-up, set-up, running, writing) ends
the command with one line and exit 130; the commands themselves are :mod:`quadturn.cli`. The garbage collector
waits for the end of the start-up (:func:`start_up_done`); numpy's OpenBLAS gets one thread (:func:`one_blas_thread`).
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

        return cli.main()
    except KeyboardInterrupt:  # before the commands' own handling (importing, parsing the options)
        for s in SIGNALS:
            signal.signal(s, signal.SIG_IGN)
        print("quadturn: interrupted (nothing written)", file=sys.stderr)
        return 130
