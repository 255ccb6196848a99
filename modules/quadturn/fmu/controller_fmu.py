"""The quadturn controller as an FMU: ``ctrl_init``/``ctrl_step`` with the controller's variables table.

The FMU (FMI 2.0 by default, or FMI 3.0) lives in the per-user cache (:func:`quadturn.resources.cache_dir`) under
``fmu/quadturn_ctrl-<key>/``, where the key hashes everything that makes its bytes: the FMI version and layout,
the controller, FMU packaging and robot description sources, the C wrapper and its license, the FMI headers, the
CasADi version, each platform's C compiler version and the stop time. A changed source gives a new key,
so a cached FMU is never stale, and parallel processes (Dask workers, ``compare --workers``) build into a
temporary folder renamed into place.
"""

from __future__ import annotations

import dataclasses
import hashlib
import os
import shutil
import tempfile
from pathlib import Path

from quadturn.fmu.build import (
    DEFAULT_PLATFORMS,
    HEADERS,
    LICENSE_FILE,
    build_fmu,
    compiler_version,
    fmi_headers_dir,
    resolve_platforms,
)
from quadturn.resources import PACKAGE, cache_dir, default_mode, wrapper_dir, writing_cache
from quadturn.robot import LEGS, RobotDescription, default
from quadturn.signals import check
from quadturn.varspec import VariableTable

CONTROLLER_ID = "quadturn_ctrl"
DEFAULT_STOP_TIME = 10.0
REFERENCE = ("Jeong Hoon Lee and Jong Hyeon Park, \"Turning Control for Quadruped Robots in Trotting on Irregular "
             "Terrain\"")


def documentation(robot: RobotDescription) -> tuple[tuple[str, str], ...]:
    """The controller's sections of the FMU's ``documentation/index.html`` (the variables table adds the rest)."""
    legs = ", ".join(LEGS)
    return (
        ("What it does",
         "One sample every 1 ms: the trot's half-ellipse foot trajectories (eqs. 1-3), 4WS steering (eq. 4) and "
         "the differential stride (eqs. 5-7) of a turn of radius r, the banked roll (eq. 10), the admittance of "
         "each leg on its measured foot force (eq. 11) with variable stiffness (eq. 13), the geometric roll "
         "compensation (eq. 12), the stepwise compensation of the turning error (Figs. 15-16, eq. 14), the legs' "
         "inverse kinematics and a joint PD, which gives the joint torques. The parameter mode picks 0 fixed "
         "impedance, 1 variable impedance, 2 variable impedance + geometric compensation (the paper's method)."),
        ("Reference", f"{REFERENCE}: the equation and figure numbers in the variables' meanings are the paper's."),
        ("Connecting it to a plant",
         f"Built for the robot {robot.name}; its geometry and joint limits are the fixed parameters' start "
         f"values. Legs are in the order {legs}; joint vectors are leg-major (abd, hip_pitch, knee per leg). "
         "Feed the inputs from the robot's sensors: the trunk's Z-Y-X Euler angles rpy (roll, pitch, yaw in the "
         "world) and their rates, the trunk origin pos in the world, the measured joint angles q and velocities "
         "dq, and each foot's normal contact force f_n. Connect the output tau to the joint torque actuators, in "
         "the same order as q. The controller samples at t0 + k * 1 ms: use a communication step that is a "
         "multiple of 1 ms (1 ms gives one sample per step; a longer step runs every pending sample with the "
         "inputs held). The other outputs are for logging (targets, stiffnesses, the turning estimate)."),
    )


def with_starts(table: VariableTable, starts: dict[str, float]) -> VariableTable:
    """``table`` with the parameters' start values in ``starts`` (KeyError naming what is not a parameter)."""
    unknown = set(starts) - {v.name for v in table.of("parameter")}
    if unknown:
        raise KeyError(f"not parameters: {', '.join(sorted(unknown))}")
    return VariableTable(tuple(dataclasses.replace(v, start=starts[v.name]) if v.name in starts else v
                               for v in table.variables), table.n_state)


def build_controller_fmu(out_dir: str | os.PathLike, stop_time: float = DEFAULT_STOP_TIME,
                         fmi_version: int = 2, robot: RobotDescription | None = None, *, scalar: bool = False,
                         platforms: tuple[str, ...] = DEFAULT_PLATFORMS, starts: dict[str, float] | None = None
                         ) -> Path:
    """Build ``<out_dir>/quadturn_ctrl.fmu`` (FMI ``fmi_version`` 2 or 3, ``scalar`` FMI 3.0 without arrays, a
    binary per platform) for ``robot`` (None: the default robot) deterministically: its geometry and defaults are
    the robot's (``starts`` replaces parameters' start values), its knee directions and hip drop fixed in the code,
    and its description names the robot and its model file's SHA-256. Returns its path."""
    from quadturn.controller.step import ctrl_init, ctrl_step, table
    from quadturn.controller.variables import DT

    desc = robot or default()
    return build_fmu(ctrl_init(), ctrl_step(desc.knees, desc.hip_drop), with_starts(table(robot), starts or {}),
                     CONTROLLER_ID, out_dir, dt=DT,
                     stop_time=stop_time, fmi_version=fmi_version, scalar=scalar, platforms=platforms,
                     documentation=documentation(desc),
                     description="Turning controller for a trotting quadruped (Lee & Park): trajectory, 4WS "
                                 "steering, banked roll, variable impedance, geometric roll compensation, IK, PD; "
                                 f"robot {desc.name} (URDF sha256 {desc.sha256})"
                                 + "".join(f"; start {k} = {v}" for k, v in sorted((starts or {}).items())))


def _sources() -> list[Path]:
    files = [*PACKAGE.glob("controller/*.py"), *PACKAGE.glob("fmu/*.py"), PACKAGE / "robot.py",
             PACKAGE / "varspec.py", *PACKAGE.glob("data/*.urdf"),
             *(p for p in wrapper_dir().iterdir() if p.suffix in (".c", ".h") or p.name == LICENSE_FILE),
             *(fmi_headers_dir() / name for names in HEADERS.values() for name in names)]
    return sorted(files, key=lambda p: (p.name, str(p)))


def source_key(stop_time: float = DEFAULT_STOP_TIME, fmi_version: int = 2,
               robot: RobotDescription | None = None, *, scalar: bool = False,
               platforms: tuple[str, ...] = DEFAULT_PLATFORMS) -> str:
    """16 hex digits of the SHA-256 of what makes the controller FMU's bytes (the robot's derived description
    included, so an edited URDF gives a new FMU; each platform's compiler version line)."""
    from importlib.metadata import version

    compilers = "\0".join(f"{p.name} {compiler_version(p.compiler()) or 'none'}" for p in resolve_platforms(platforms))
    h = hashlib.sha256(f"fmi {fmi_version}\0scalar {scalar}\0casadi {version('casadi')}\0{compilers}\0"
                       f"stop_time {stop_time!r}\0".encode())
    if robot is not None:
        h.update(b"robot\0" + robot.key().encode() + b"\0")
    for path in _sources():
        h.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()[:16]


def controller_fmu(stop_time: float = DEFAULT_STOP_TIME, fmi_version: int = 2,
                   robot: RobotDescription | None = None, *, scalar: bool = False,
                   platforms: tuple[str, ...] = DEFAULT_PLATFORMS) -> Path:
    """Path of the up-to-date controller FMU (FMI ``fmi_version`` 2 or 3, ``scalar``, the ``platforms``' binaries)
    for ``robot`` (None: the default) in the cache, built first if this source key has none. The folder and the
    .fmu are readable by others (0755 / 0644 under the usual umask)."""
    if fmi_version not in HEADERS:
        raise ValueError(f"FMI version {fmi_version!r}: 2 or 3")
    key = source_key(stop_time, fmi_version, robot, scalar=scalar, platforms=platforms)
    folder = cache_dir() / "fmu" / f"{CONTROLLER_ID}-{key}"
    path = folder / f"{CONTROLLER_ID}.fmu"
    if path.is_file():
        return path
    with writing_cache():
        folder.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{folder.name}.", dir=folder.parent))
        try:
            os.chmod(tmp, default_mode(folder=True))  # mkdtemp makes 0700
            build_controller_fmu(tmp, stop_time, fmi_version, robot, scalar=scalar, platforms=platforms)
            check()  # no FMU enters the cache after an interrupt, whether or not its exception got through
            try:
                tmp.rename(folder)
            except OSError:
                if not path.is_file():  # another process won the race with a complete folder, or a real failure
                    raise
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
    return path

