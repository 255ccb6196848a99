"""The ``quadturn`` console script. Its first lines make SIGINT and SIGTERM interrupts (KeyboardInterrupt), before
anything heavy is imported, so that a Ctrl-C or a SIGTERM in any phase (start-up, set-up, running, writing) ends
the command with one line and exit 130; the commands themselves are :mod:`quadturn.cli`. The garbage collector
waits for the end of the start-up (:func:`start_up_done`). Importing this module changes nothing (worker processes
spawned by the command import the script again as ``__mp_main__``)."""

import gc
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


def main() -> int:
    global _held
    for s in SIGNALS:
        signal.signal(s, interrupt)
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
