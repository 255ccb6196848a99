"""The installed ``quadturn`` command the CLI benchmarks run (``bench_cli.py``, ``bench_memory.py``), and their
``--command`` option for another install measured in the same run."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

INSTALLED = Path(sys.executable).parent / "quadturn"
"""The console script of the venv whose Python runs the benchmark."""


def add_option(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("--command", type=Path, action="append", default=[],
                    help="a quadturn console script to measure besides the installed one (repeatable)")


def commands(args: argparse.Namespace, prog: str) -> list[Path]:
    """The installed command, then those of ``--command``; exits naming one that is not a file."""
    out = [INSTALLED, *args.command]
    for c in out:
        if not c.is_file():
            sys.exit(f"{prog}: {c}: no such command")
    return out
