"""The quadturn controller as an FMU: ``ctrl_init``/``ctrl_step`` with the controller's variables table."""

from __future__ import annotations

import os
from pathlib import Path

from quadturn.fmu.build import build_fmu, default_build_dir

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
