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


def _build(args: argparse.Namespace) -> int:
    """Build (or reuse) the cached FMU; with ``--out`` copy it there (replacing only a controller FMU quadturn
    built; checked before building). The path used is printed last."""
    from quadturn.fmu.controller_fmu import CONTROLLER_ID, controller_fmu
    from quadturn.master.outputs import OutputError, file_refusal, staged_file

    robot = _robot(args)
    if robot is False:
        return 2
    out = None
    if args.out is not None:
        name = f"{CONTROLLER_ID}.fmu" if args.fmi == 2 else f"{CONTROLLER_ID}-fmi3.fmu"
        out = args.out / name if args.out.is_dir() or args.out.suffix != ".fmu" else args.out
        why = file_refusal(out, _is_controller_fmu)
        if why is not None:
            print(f"quadturn: error: --out {out}: {why}", file=sys.stderr)
            return 2
    path = controller_fmu(stop_time=args.stop_time, fmi_version=args.fmi, robot=robot)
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


def _fmi_option(parser: argparse.ArgumentParser, text: str) -> None:
    parser.add_argument("--fmi", type=int, choices=(2, 3), default=2, help=f"{text} (default 2)")


def add_fmu_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``fmu`` command with ``build``, ``validate`` and ``info`` to an argparse subparsers object."""
    fmu = subparsers.add_parser("fmu", help="build and check the controller FMU (FMI 2.0 or 3.0 Co-Simulation)")
    sub = fmu.add_subparsers(dest="fmu_command", required=True)
    b = sub.add_parser("build", help="build quadturn_ctrl.fmu; prints its path as the last line")
    b.add_argument("--out", type=Path, default=None, metavar="PATH",
                   help="also copy the FMU to PATH (a folder, or a file name ending in .fmu); by default it stays "
                        "in the per-user cache, keyed by the sources that made it")
    b.add_argument("--stop-time", type=float, default=10.0, help="DefaultExperiment stopTime (s)")
    _fmi_option(b, "the FMI version to build (--out DIR names the FMI 3.0 one quadturn_ctrl-fmi3.fmu)")
    b.add_argument("--robot", default=None, metavar="MODEL", help="the robot (a name or a URDF file; default hunter)")
    b.set_defaults(func=_build)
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
