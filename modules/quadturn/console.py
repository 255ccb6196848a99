"""The ``quadturn`` console script. Its first lines make SIGINT and SIGTERM interrupts (KeyboardInterrupt), before
anything heavy is imported, so that a Ctrl-C or a SIGTERM in any phase (start-up, set-up, running, writing) ends
the command with one line and exit 130; the commands themselves are :mod:`quadturn.cli`. Importing this module
changes nothing (worker processes spawned by the command import the script again as ``__mp_main__``)."""

import signal
import sys

SIGNALS = (signal.SIGINT, signal.SIGTERM)


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def main() -> int:
    for s in SIGNALS:
        signal.signal(s, _interrupt)
    try:
        from quadturn import cli

        return cli.main()
    except KeyboardInterrupt:  # before the commands' own handling (importing, parsing the options)
        for s in SIGNALS:
            signal.signal(s, signal.SIG_IGN)
        print("quadturn: interrupted (nothing written)", file=sys.stderr)
        return 130
