"""Robot models by name (scenario layer): ``hunter``, the paper's robot shipped with quadturn, and the quadrupeds of
the ``example-robot-data`` package (``pip install quadturn[robots]``) under the names its loaders use; any other
``robot.model`` is a URDF file. Everything below the scenario takes the :class:`~quadturn.robot.RobotDescription`
this module resolves."""

from __future__ import annotations

import sys
from pathlib import Path

from quadturn.robot import RobotDescription, RobotError, default_urdf, describe

DEFAULT = "hunter"
"""The default ``robot.model``: the paper's robot (every shipped result)."""
EXAMPLE_ROBOT_DATA = "example-robot-data"
EXAMPLE_ROBOTS = {
    "a1": "robots/a1_description/urdf/a1.urdf",
    "go1": "robots/go1_description/urdf/go1.urdf",
    "go2": "robots/go2_description/urdf/go2.urdf",
    "b1": "robots/b1_description/urdf/b1.urdf",
    "laikago": "robots/laikago_description/urdf/laikago.urdf",
    "solo12": "robots/solo_description/robots/solo12.urdf",
    "anymal_c": "robots/anymal_c_simple_description/urdf/anymal.urdf",
    "anymal": "robots/anymal_b_simple_description/robots/anymal.urdf",
    "hyq": "robots/hyq_description/robots/hyq_no_sensors.urdf",
}
"""Names of example-robot-data's quadrupeds (as its loaders name them) -> file under its share folder."""
INSTALL = "pip install 'quadturn[robots]' (or: pip install 'example-robot-data>=6,<7')"


def names() -> list[str]:
    """Every robot name ``robot.model`` takes."""
    return [DEFAULT, *EXAMPLE_ROBOTS]


def example_robot_data() -> Path | None:
    """example-robot-data's share folder (it installs under ``site-packages/cmeel.prefix``), None when missing."""
    for entry in sys.path:
        share = Path(entry or ".") / "cmeel.prefix" / "share" / EXAMPLE_ROBOT_DATA
        if (share / "robots").is_dir():
            return share
    return None


def resolve(model: str = DEFAULT, packages: dict[str, str] | None = None, legs: dict[str, list[str]] | None = None,
            base_dir: str | Path | None = None) -> RobotDescription:
    """The description of ``model`` (a name of :func:`names` or a URDF path, relative to ``base_dir``), package://
    roots in ``packages`` (relative to ``base_dir`` too). Raises :class:`~quadturn.robot.RobotError`."""
    base = Path(base_dir) if base_dir is not None else Path.cwd()
    roots = {k: str((base / Path(v).expanduser()).resolve()) for k, v in (packages or {}).items()}
    leg_names = tuple(sorted((k, tuple(v)) for k, v in (legs or {}).items()))
    if model == DEFAULT:
        return describe(default_urdf(), tuple(sorted(roots.items())), leg_names, DEFAULT)
    if model in EXAMPLE_ROBOTS:
        share = example_robot_data()
        if share is None:
            raise RobotError(model, f"robot {model!r} comes from the example-robot-data package, not installed: "
                                    f"{INSTALL}")
        roots.setdefault(EXAMPLE_ROBOT_DATA, str(share))
        return describe(share / EXAMPLE_ROBOTS[model], tuple(sorted(roots.items())), leg_names, model)
    path = Path(model).expanduser()
    if not path.is_absolute():
        path = base / path
    if path.suffix.lower() != ".urdf" and not path.exists():
        raise RobotError(model, f"unknown robot: a URDF file or one of {', '.join(names())}")
    return describe(path.resolve(), tuple(sorted(roots.items())), leg_names, "")
