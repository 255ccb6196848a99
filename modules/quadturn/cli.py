"""The ``quadturn`` command line: one subcommand per area."""

from __future__ import annotations

import argparse

from quadturn.fmu.cli import add_fmu_parser


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="quadturn", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    add_fmu_parser(sub)
    args = parser.parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    raise SystemExit(main())
