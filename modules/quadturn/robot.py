"""The robot's description, read once from the URDF (the single source of truth for leg geometry).

The controller's kinematic parameters (hip offsets, link lengths), the plant's model and the tests all take
their numbers from :func:`hunter`, so the two sides cannot disagree.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from functools import cache
from importlib import resources
from pathlib import Path

LEGS = ("LF", "RF", "LH", "RH")
"""Leg order used everywhere in quadturn (controller vectors, plant signals, FMU variables)."""
JOINTS = ("abd", "hip_pitch", "knee")
"""Joint order inside a leg: abduction (about x), hip pitch (about y), knee pitch (about y)."""
SIDE = {"LF": 1.0, "RF": -1.0, "LH": 1.0, "RH": -1.0}
"""+1 for left legs (+y), -1 for right legs."""
FORE = {"LF": 1.0, "RF": 1.0, "LH": -1.0, "RH": -1.0}
"""+1 for fore legs (+x), -1 for hind legs."""


def joint_names() -> list[str]:
    """The 12 actuated joint names in quadturn order (leg-major)."""
    return [f"{leg}_{j}" for leg in LEGS for j in JOINTS]


@dataclass(frozen=True)
class RobotDescription:
    """Numbers read from the URDF. Lengths in m, masses in kg, angles in rad, torques in N·m."""

    urdf_path: Path
    hip_x: float
    """|x| of the abduction joints from the trunk origin."""
    hip_y: float
    """|y| of the abduction joints from the trunk origin."""
    abd_offset: float
    """Lateral offset from the abduction axis to the hip-pitch joint (outward)."""
    thigh: float
    shank: float
    foot_radius: float
    total_mass: float
    trunk_mass: float
    trunk_size: tuple[float, float, float]
    joint_lower: tuple[float, ...]
    joint_upper: tuple[float, ...]
    effort_limit: tuple[float, ...]
    velocity_limit: tuple[float, ...]

    @property
    def body_length(self) -> float:
        """h of the paper: fore-to-hind distance of the feet at the nominal stance (2 hip_x)."""
        return 2.0 * self.hip_x

    @property
    def body_width(self) -> float:
        """b of the paper: left-to-right distance of the feet at the nominal stance."""
        return 2.0 * (self.hip_y + self.abd_offset)


def default_urdf() -> Path:
    return Path(str(resources.files("quadturn") / "data" / "hunter.urdf"))


def _xyz(elem: ET.Element | None) -> tuple[float, float, float]:
    if elem is None:
        return (0.0, 0.0, 0.0)
    x, y, z = (float(v) for v in elem.get("xyz", "0 0 0").split())
    return (x, y, z)


@cache
def hunter(urdf: str | Path | None = None) -> RobotDescription:
    """Parse the HUNTER-like URDF into a :class:`RobotDescription` (LF leg read, symmetry checked)."""
    path = Path(urdf) if urdf is not None else default_urdf()
    root = ET.parse(path).getroot()
    joints = {j.get("name"): j for j in root.findall("joint")}
    links = {lk.get("name"): lk for lk in root.findall("link")}

    def origin(name: str) -> tuple[float, float, float]:
        return _xyz(joints[name].find("origin"))

    lower, upper, effort, vel = [], [], [], []
    for name in joint_names():
        lim = joints[name].find("limit")
        lower.append(float(lim.get("lower")))
        upper.append(float(lim.get("upper")))
        effort.append(float(lim.get("effort")))
        vel.append(float(lim.get("velocity")))
    for leg in LEGS:
        hx, hy, _ = origin(f"{leg}_abd")
        if (hx > 0) != (FORE[leg] > 0) or (hy > 0) != (SIDE[leg] > 0):
            raise ValueError(f"{path}: {leg}_abd is not on the {leg} corner")
    hx, hy, _ = origin("LF_abd")
    _, d, _ = origin("LF_hip_pitch")
    l1 = -origin("LF_knee")[2]
    l2 = -origin("LF_foot_fixed")[2]
    foot = links["LF_foot"].find("collision/geometry/sphere")
    masses = {n: float(lk.find("inertial/mass").get("value")) for n, lk in links.items()}
    size = tuple(float(v) for v in links["trunk"].find("collision/geometry/box").get("size").split())
    return RobotDescription(
        urdf_path=path,
        hip_x=hx,
        hip_y=hy,
        abd_offset=d,
        thigh=l1,
        shank=l2,
        foot_radius=float(foot.get("radius")),
        total_mass=sum(masses.values()),
        trunk_mass=masses["trunk"],
        trunk_size=size,
        joint_lower=tuple(lower),
        joint_upper=tuple(upper),
        effort_limit=tuple(effort),
        velocity_limit=tuple(vel),
    )
