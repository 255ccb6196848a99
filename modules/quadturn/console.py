"""The ``quadturn`` console script. Its first lines make SIGINT and SIGTERM interrupts (KeyboardInterrupt), before
anything heavy is imported, so that a Ctrl-C or a SIGTERM in any phase (start-up, set-up, running, writing) ends
the command with one line and exit 130; the commands themselves are :mod:`quadturn.cli`."""

import signal
import sys


def _interrupt(signum, frame):
    raise KeyboardInterrupt


for _s in (signal.SIGINT, signal.SIGTERM):
    signal.signal(_s, _interrupt)


def main() -> int:
    try:
        from quadturn import cli

        return cli.main()
    except KeyboardInterrupt:  # before the commands' own handling (importing, parsing the options)
        for s in (signal.SIGINT, signal.SIGTERM):
            signal.signal(s, signal.SIG_IGN)
        print("quadturn: interrupted (nothing written)", file=sys.stderr)
        return 130
