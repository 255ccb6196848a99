"""``quadturn fmu build|validate|info``: build and check the controller FMU (CasADi imported only when a command
runs)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def _is_controller_fmu(path: Path) -> bool:
    """Whether ``path`` is a controller FMU quadturn built: its modelDescription names the model and quadturn as
    the generation tool."""
    import zipfile

    from quadturn.fmu.controller_fmu import CONTROLLER_ID

    try:
        with zipfile.ZipFile(path) as zf:
            md = zf.read("modelDescription.xml")
    except (OSError, KeyError, zipfile.BadZipFile):
        return False
    return f'modelName="{CONTROLLER_ID}"'.encode() in md and b'generationTool="quadturn' in md


def _robot(args: argparse.Namespace):
    """The description of ``--robot`` (None: the default robot; False after printing why it cannot be read)."""
    from quadturn import models
    from quadturn.robot import RobotError

    if getattr(args, "robot", None) in (None, models.DEFAULT):
        return None
    try:
        return models.resolve(args.robot)
    except RobotError as e:
        print(f"quadturn: error: {e}", file=sys.stderr)
        return False


def out_name(fmi_version: int, scalar: bool = False) -> str:
    """The file name ``--out DIR`` gives the controller FMU of this FMI version and layout."""
    from quadturn.fmu.controller_fmu import CONTROLLER_ID

    return CONTROLLER_ID + ("" if fmi_version == 2 else "-fmi3") + ("-scalar" if scalar else "") + ".fmu"


def _build(args: argparse.Namespace) -> int:
    """Build (or reuse) the cached FMU; with ``--out`` copy it there (replacing only a controller FMU quadturn
    built; checked before building). The path used is printed last."""
    from quadturn.fmu.controller_fmu import controller_fmu
    from quadturn.master.outputs import OutputError, file_refusal, staged_file

    robot = _robot(args)
    if robot is False:
        return 2
    if args.scalar and args.fmi != 3:
        print("quadturn: error: --scalar: only with --fmi 3 (FMI 2.0 variables are scalars already)",
              file=sys.stderr)
        return 2
    platforms = _platform_names(args.platforms)
    if platforms is None:
        return 2
    out = None
    if args.out is not None:
        name = out_name(args.fmi, args.scalar)
        out = args.out / name if args.out.is_dir() or args.out.suffix != ".fmu" else args.out
        why = file_refusal(out, _is_controller_fmu)
        if why is not None:
            print(f"quadturn: error: --out {out}: {why}", file=sys.stderr)
            return 2
    path = controller_fmu(stop_time=args.stop_time, fmi_version=args.fmi, robot=robot, scalar=args.scalar,
                          platforms=platforms)
    if out is not None:
        try:
            out.parent.mkdir(parents=True, exist_ok=True)
            with staged_file(out, _is_controller_fmu) as tmp:
                tmp.write_bytes(path.read_bytes())
        except OutputError as e:
            print(f"quadturn: error: {e}", file=sys.stderr)
            return 2
        except OSError as e:
            print(f"quadturn: error: --out: cannot write {out} ({e.strerror})", file=sys.stderr)
            return 2
        path = out
    print(path.resolve())
    return 0


def _platform_names(text: str | None) -> tuple[str, ...] | None:
    """The platforms ``--platforms`` names (None after printing why not: an unknown name or a missing compiler)."""
    from quadturn.fmu.build import DEFAULT_PLATFORMS, missing_compilers, resolve_platforms

    names = DEFAULT_PLATFORMS if text is None else [x.strip() for x in text.split(",")]
    try:
        platforms = resolve_platforms(x for x in names if x)
    except ValueError as e:
        print(f"quadturn: error: --platforms {text!r}: {e}", file=sys.stderr)
        return None
    missing = missing_compilers(platforms)
    if missing:
        print(f"quadturn: error: --platforms: no compiler for {'; '.join(missing)}", file=sys.stderr)
        return None
    return tuple(p.name for p in platforms)


def _crosscheck(args: argparse.Namespace) -> int:
    """Write the FMI cross-check kit into ``--out`` (a new folder or an earlier kit, replaced whole)."""
    from quadturn.fmu.crosscheck import write_kit
    from quadturn.master.outputs import OutputError, staging

    platforms = _platform_names(args.platforms)
    if platforms is None:
        return 2
    try:
        with staging(args.out, kind="crosscheck", replaces=("crosscheck",)) as tmp:
            folders = [f.relative_to(tmp) for f in write_kit(tmp, platforms)]
    except OutputError as e:
        print(f"quadturn: error: --out {e}", file=sys.stderr)
        return 2
    for folder in folders:
        print(args.out.resolve() / folder)
    return 0


def _fmu_problem(path: Path) -> str | None:
    """Why ``path`` cannot be read as an FMI 2.0 or 3.0 Co-Simulation FMU (one line), or None."""
    from quadturn.files import FileProblem, check_regular
    from quadturn.master.slave import Model

    try:
        check_regular(path)
    except FileProblem as e:
        return str(e)
    try:
        Model(path)
    except Exception as e:
        return "cannot read it as an FMI 2.0 or 3.0 Co-Simulation FMU: " + " ".join(str(e).split())
    return None


def _checked(args: argparse.Namespace) -> Path | None:
    """The FMU a command names (default: the controller FMU), or None after printing why it cannot be read."""
    from quadturn.fmu.controller_fmu import controller_fmu

    robot = _robot(args)
    if robot is False:
        return None
    path = args.path or controller_fmu(fmi_version=args.fmi, robot=robot)
    problem = _fmu_problem(path)
    if problem is not None:
        print(f"quadturn: error: {path}: {problem}", file=sys.stderr)
        return None
    return path


def _validate(args: argparse.Namespace) -> int:
    from quadturn.fmu.validation import validate

    path = _checked(args)
    if path is None:
        return 2
    problems = validate(path)
    for p in problems:
        print(p)
    print(f"{path}: {len(problems)} problem(s)")
    return 2 if problems else 0  # an FMU with problems is bad input, not an internal failure


def _info(args: argparse.Namespace) -> int:
    from quadturn.fmu.validation import info

    path = _checked(args)
    if path is None:
        return 2
    print(info(path))
    return 0


def _platforms_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--platforms", default=None, metavar="LIST",
                        help="comma-separated binaries to build: linux64 (gcc), win64 (Debian's "
                             "gcc-mingw-w64-x86-64), aarch64-linux (Debian's gcc-aarch64-linux-gnu); FMI 3.0 tuples "
                             "(x86_64-linux, x86_64-windows) are accepted too (default linux64; sources/ are always "
                             "in the FMU)")


def _fmi_option(parser: argparse.ArgumentParser, text: str) -> None:
    parser.add_argument("--fmi", type=int, choices=(2, 3), default=2, help=f"{text} (default 2)")


def add_fmu_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``fmu`` command with ``build``, ``crosscheck``, ``validate`` and ``info`` to an argparse subparsers
    object."""
    fmu = subparsers.add_parser("fmu", help="build and check the controller FMU (FMI 2.0 or 3.0 Co-Simulation)")
    sub = fmu.add_subparsers(dest="fmu_command", required=True)
    b = sub.add_parser("build", help="build quadturn_ctrl.fmu; prints its path as the last line")
    b.add_argument("--out", type=Path, default=None, metavar="PATH",
                   help="also copy the FMU to PATH (a folder, or a file name ending in .fmu); by default it stays "
                        "in the per-user cache, keyed by the sources that made it")
    b.add_argument("--stop-time", type=float, default=10.0, help="DefaultExperiment stopTime (s)")
    _fmi_option(b, "the FMI version to build (--out DIR names the FMI 3.0 one quadturn_ctrl-fmi3.fmu)")
    b.add_argument("--scalar", action="store_true",
                   help="FMI 3.0 with every array element its own scalar variable under its FMI 2.0 name, for "
                        "importers without arrays (--out DIR names it quadturn_ctrl-fmi3-scalar.fmu)")
    _platforms_option(b)
    b.add_argument("--robot", default=None, metavar="MODEL", help="the robot (a name or a URDF file; default hunter)")
    b.set_defaults(func=_build)
    c = sub.add_parser("crosscheck", help="write an FMI cross-check kit (fmus/2.0/cs/<platform>/quadturn/<version>/"
                                          "<model>/) for three experiments; prints each model folder")
    c.add_argument("--out", type=Path, required=True, metavar="DIR",
                   help="a new folder (or an earlier kit, replaced whole)")
    _platforms_option(c)
    c.set_defaults(func=_crosscheck)
    for name, func, text in (("validate", _validate, "check an FMU with fmpy and archive checks"),
                             ("info", _info, "describe an FMU")):
        p = sub.add_parser(name, help=text)
        p.add_argument("path", nargs="?", type=Path, default=None, help="FMU (default: the built controller FMU)")
        _fmi_option(p, "the FMI version of the default controller FMU (a given FMU says its own)")
        p.add_argument("--robot", default=None, metavar="MODEL", help="the robot of the default controller FMU")
        p.set_defaults(func=func)
    return fmu


def main(argv: list[str] | None = None) -> int:
    """Run the ``fmu`` commands standalone (``python -m quadturn.fmu.cli build``)."""
    parser = argparse.ArgumentParser(prog="quadturn")
    add_fmu_parser(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["fmu", *(sys.argv[1:] if argv is None else argv)])
    return args.func(args)


if __name__ == "__main__":
    raise SystemExit(main())
