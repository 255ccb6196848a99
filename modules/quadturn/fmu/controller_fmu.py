"""The quadturn controller as an FMU: ``ctrl_init``/``ctrl_step`` with the controller's variables table.

The FMU (FMI 2.0 by default, or FMI 3.0) lives in the per-user cache (:func:`quadturn.resources.cache_dir`) under
``fmu/quadturn_ctrl-<key>/``, where the key hashes everything that makes its bytes: the FMI version, the
controller, FMU packaging and robot description sources, the C wrapper, the FMI headers, the CasADi version, the
C compiler and the stop time. A changed source gives a new key,
so a cached FMU is never stale, and parallel processes (Dask workers, ``compare --workers``) build into a
temporary folder renamed into place.
"""

from __future__ import annotations

import functools
import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

from quadturn.fmu.build import HEADERS, build_fmu, fmi_headers_dir
from quadturn.resources import PACKAGE, cache_dir, wrapper_dir, writing_cache
from quadturn.robot import RobotDescription, default

CONTROLLER_ID = "quadturn_ctrl"
DEFAULT_STOP_TIME = 10.0


def build_controller_fmu(out_dir: str | os.PathLike, stop_time: float = DEFAULT_STOP_TIME,
                         fmi_version: int = 2, robot: RobotDescription | None = None) -> Path:
    """Build ``<out_dir>/quadturn_ctrl.fmu`` (FMI ``fmi_version`` 2 or 3) for ``robot`` (None: the default
    robot) deterministically: its geometry and defaults are the robot's, its knee directions fixed in the code, and
    its description names the robot and its model file's SHA-256. Returns its path."""
    from quadturn.controller.step import ctrl_init, ctrl_step, table
    from quadturn.controller.variables import DT

    desc = robot or default()
    return build_fmu(ctrl_init(), ctrl_step(desc.knees), table(robot), CONTROLLER_ID, out_dir, dt=DT,
                     stop_time=stop_time, fmi_version=fmi_version,
                     description="Turning controller for a trotting quadruped (Lee & Park): trajectory, 4WS "
                                 "steering, banked roll, variable impedance, geometric roll compensation, IK, PD; "
                                 f"robot {desc.name} (URDF sha256 {desc.sha256})")


def _sources() -> list[Path]:
    files = [*PACKAGE.glob("controller/*.py"), *PACKAGE.glob("fmu/*.py"), PACKAGE / "robot.py",
             PACKAGE / "varspec.py", *PACKAGE.glob("data/*.urdf"),
             *(p for p in wrapper_dir().iterdir() if p.suffix in (".c", ".h")),
             *(fmi_headers_dir() / name for names in HEADERS.values() for name in names)]
    return sorted(files, key=lambda p: (p.name, str(p)))


@functools.cache
def _compiler() -> str:
    try:
        res = subprocess.run([os.environ.get("CC", "gcc"), "--version"], capture_output=True, text=True, timeout=30)
        return res.stdout.splitlines()[0] if res.returncode == 0 and res.stdout else "no gcc"
    except (OSError, subprocess.SubprocessError):
        return "no gcc"


def source_key(stop_time: float = DEFAULT_STOP_TIME, fmi_version: int = 2,
               robot: RobotDescription | None = None) -> str:
    """16 hex digits of the SHA-256 of what makes the controller FMU's bytes (the robot's derived description
    included, so an edited URDF gives a new FMU)."""
    import casadi

    h = hashlib.sha256(f"fmi {fmi_version}\0casadi {casadi.__version__}\0{_compiler()}\0stop_time {stop_time!r}\0"
                       .encode())
    if robot is not None:
        h.update(b"robot\0" + robot.key().encode() + b"\0")
    for path in _sources():
        h.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()[:16]


def controller_fmu(stop_time: float = DEFAULT_STOP_TIME, fmi_version: int = 2,
                   robot: RobotDescription | None = None) -> Path:
    """Path of the up-to-date controller FMU (FMI ``fmi_version`` 2 or 3) for ``robot`` (None: the default) in the
    cache, built first if this source key has none."""
    if fmi_version not in HEADERS:
        raise ValueError(f"FMI version {fmi_version!r}: 2 or 3")
    folder = cache_dir() / "fmu" / f"{CONTROLLER_ID}-{source_key(stop_time, fmi_version, robot)}"
    path = folder / f"{CONTROLLER_ID}.fmu"
    if path.is_file():
        return path
    with writing_cache():
        folder.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{folder.name}.", dir=folder.parent))
        try:
            build_controller_fmu(tmp, stop_time, fmi_version, robot)
            try:
                tmp.rename(folder)
            except OSError:
                if not path.is_file():  # another process won the race with a complete folder, or a real failure
                    raise
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
    return path
