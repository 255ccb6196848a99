"""The quadturn controller as an FMU: ``ctrl_init``/``ctrl_step`` with the controller's variables table."""

from __future__ import annotations

import os
from pathlib import Path

from quadturn.fmu.build import build_fmu, default_build_dir, fmus_dir

CONTROLLER_ID = "quadturn_ctrl"


def controller_fmu_path(out_dir: str | os.PathLike | None = None) -> Path:
    """Where :func:`build_controller_fmu` puts the FMU (default: the git-ignored ``fmus/build/``)."""
    return (Path(out_dir) if out_dir is not None else default_build_dir()) / f"{CONTROLLER_ID}.fmu"


def build_controller_fmu(out_dir: str | os.PathLike | None = None, stop_time: float = 10.0) -> Path:
    """Build ``quadturn_ctrl.fmu`` deterministically; returns its path."""
    from quadturn.controller.step import TABLE, ctrl_init, ctrl_step
    from quadturn.controller.variables import DT

    return build_fmu(ctrl_init(), ctrl_step(), TABLE, CONTROLLER_ID, out_dir, dt=DT, stop_time=stop_time,
                     description="Turning controller for a trotting quadruped (Lee & Park): trajectory, 4WS "
                                 "steering, banked roll, variable impedance, geometric roll compensation, IK, PD")


def controller_fmu() -> Path:
    """Path of the default ``quadturn_ctrl.fmu``, (re)built first when missing or older than any of its sources
    (controller, FMU packaging, robot description, C wrapper)."""
    path = controller_fmu_path()
    if path.is_file():
        pkg = Path(__file__).resolve().parents[1]
        sources = [*pkg.glob("controller/*.py"), *pkg.glob("fmu/*.py"), pkg / "robot.py", pkg / "varspec.py",
                   *pkg.glob("data/*.urdf"), *(fmus_dir() / "casadi_cs").glob("*")]
        newest = max((p.stat().st_mtime for p in sources if p.is_file()), default=0.0)
        if newest <= path.stat().st_mtime:
            return path
    return build_controller_fmu()
