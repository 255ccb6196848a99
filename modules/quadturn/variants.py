"""Robots derived from a URDF by scaling its parts: held-out robots for the scaling rules, test robots.

The parts come from the file's structure, never from names (:func:`part`): the root link is the ``trunk``; below
it the links reached by one, two, three revolute joints are ``hip``, ``thigh``, ``shank``; a link welded below a
shank is a ``foot``; a link welded to another takes that one's part. Scaling a part by lengths (sx, sy, sz) and a
mass factor mu, for a body of uniform density deformed along its axes:

- every joint's origin in its parent link scales with the parent's lengths (so the trunk's lengths place the hips,
  the thigh's give the knee-to-hip distance, the shank's the foot's);
- a link's inertial origin and its shapes (box sizes, sphere radii by the mean of the three factors, cylinders)
  scale with its lengths; its mass by mu; its moments from its second moments per unit mass along each axis,
  <x^2> = (Iyy + Izz - Ixx) / (2 m): I'xx = mu m (sy^2 <y^2> + sz^2 <z^2>) and the products by mu sx sy (exact for a
  uniform body under an axis-wise scaling: mu lambda^2 for a uniform lambda, lambda^5 with mu = lambda^3);
- the joints' effort limits by ``effort`` (a torque ~ m g l: mu lambda for the same torque ratio tau / (m g l)),
  velocity limits by ``velocity`` (lambda^-1/2, the same in units of sqrt(g / l)); position limits are angles.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np

from quadturn.robot import default_urdf

PARTS = ("trunk", "hip", "thigh", "shank", "foot")
Scale = float | tuple[float, float, float]


def _vec(v: Scale) -> np.ndarray:
    return np.full(3, float(v)) if isinstance(v, (int, float)) else np.asarray(v, dtype=float)


def _num(x: float) -> str:
    return repr(float(x))


def part(root: ET.Element) -> dict[str, str]:
    """Each link's part (:data:`PARTS`), from the joint tree of the URDF ``root``."""
    parent_of = {j.find("child").get("link"): j for j in root.findall("joint")}
    out: dict[str, str] = {}

    def depth(link: str) -> tuple[int, bool]:
        j = parent_of.get(link)
        if j is None:
            return 0, False
        d, _ = depth(j.find("parent").get("link"))
        return (d + 1, False) if j.get("type") == "revolute" else (d, True)

    for link in root.findall("link"):
        d, welded = depth(link.get("name"))
        out[link.get("name")] = "foot" if d == 3 and welded else PARTS[min(d, 3)]
    return out


def _scale_xyz(elem: ET.Element | None, f: np.ndarray) -> None:
    if elem is not None and elem.get("xyz") is not None:
        elem.set("xyz", " ".join(_num(v) for v in np.array(elem.get("xyz").split(), dtype=float) * f))


def _scale_geometry(geo: ET.Element, f: np.ndarray) -> None:
    for shape in geo:
        if shape.tag == "box":
            shape.set("size", " ".join(_num(v) for v in np.array(shape.get("size").split(), dtype=float) * f))
        elif shape.tag == "sphere":
            shape.set("radius", _num(float(shape.get("radius")) * f.mean()))
        elif shape.tag == "cylinder":
            shape.set("radius", _num(float(shape.get("radius")) * 0.5 * (f[0] + f[1])))
            shape.set("length", _num(float(shape.get("length")) * f[2]))
        else:
            raise ValueError(f"variant: a <{shape.tag}> shape cannot be scaled (boxes, spheres, cylinders)")


def _scale_inertial(inertial: ET.Element, f: np.ndarray, mu: float) -> None:
    _scale_xyz(inertial.find("origin"), f)
    mass = inertial.find("mass")
    m = float(mass.get("value"))
    mass.set("value", _num(m * mu))
    t = inertial.find("inertia")
    i = {k: float(t.get(k, "0")) for k in ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")}
    second = np.array([i["iyy"] + i["izz"] - i["ixx"], i["ixx"] + i["izz"] - i["iyy"],
                       i["ixx"] + i["iyy"] - i["izz"]]) / 2.0  # m <x^2>, m <y^2>, m <z^2>
    s = second * f * f
    t.set("ixx", _num(mu * (s[1] + s[2])))
    t.set("iyy", _num(mu * (s[0] + s[2])))
    t.set("izz", _num(mu * (s[0] + s[1])))
    for k, (a, b) in (("ixy", (0, 1)), ("ixz", (0, 2)), ("iyz", (1, 2))):
        if i[k]:
            t.set(k, _num(mu * f[a] * f[b] * i[k]))


def variant(out: Path, name: str, *, source: Path | None = None, length: Mapping[str, Scale] | None = None,
            mass: Mapping[str, float] | None = None, effort: float = 1.0, velocity: float = 1.0,
            hind_knees_forward: bool = False, rename: Callable[[str], str] | None = None) -> Path:
    """Write to ``out`` the URDF ``source`` (the default robot's) named ``name``, each part (:data:`PARTS`)
    scaled by ``length`` (a factor or (sx, sy, sz)) and ``mass``, the joints' efforts by ``effort`` and velocities by
    ``velocity``; ``hind_knees_forward`` mirrors the hind knees' limits (an "X" with knees back in front);
    ``rename`` maps each joint's name. Returns ``out``."""
    tree = ET.parse(source or default_urdf())
    root = tree.getroot()
    root.set("name", name)
    parts = part(root)
    lf = {p: _vec((length or {}).get(p, 1.0)) for p in PARTS}
    mf = {p: float((mass or {}).get(p, 1.0)) for p in PARTS}
    links = {lk.get("name"): lk for lk in root.findall("link")}
    for lname, link in links.items():
        p = parts[lname]
        if link.find("inertial") is not None:
            _scale_inertial(link.find("inertial"), lf[p], mf[p])
        for shape in (*link.findall("visual"), *link.findall("collision")):
            _scale_xyz(shape.find("origin"), lf[p])
            _scale_geometry(shape.find("geometry"), lf[p])
    hips_x = {}
    for joint in root.findall("joint"):
        parent = joint.find("parent").get("link")
        _scale_xyz(joint.find("origin"), lf[parts[parent]])
        if parts[parent] == "trunk":
            hips_x[joint.find("child").get("link")] = float(joint.find("origin").get("xyz").split()[0])
    for joint in root.findall("joint"):
        limit = joint.find("limit")
        if limit is not None:
            for k, fac in (("effort", effort), ("velocity", velocity)):
                if limit.get(k) is not None:
                    limit.set(k, _num(float(limit.get(k)) * fac))
        child = joint.find("child").get("link")
        if hind_knees_forward and parts[child] == "shank" and joint.get("type") == "revolute":
            hip = child
            while hip not in hips_x:
                hip = next(j.find("parent").get("link") for j in root.findall("joint")
                           if j.find("child").get("link") == hip)
            if hips_x[hip] < 0:
                lo, hi = float(limit.get("lower")), float(limit.get("upper"))
                limit.set("lower", _num(-hi))
                limit.set("upper", _num(-lo))
        if rename is not None:
            joint.set("name", rename(joint.get("name")))
    out.parent.mkdir(parents=True, exist_ok=True)
    tree.write(out)
    return out


HALF = 0.5
LONG_TRUNK, LONG_LEG, LONG_MASS = 0.8, 0.8 * 1.4, 0.6

HELDOUT: dict[str, dict] = {
    "hunter_half": dict(length={p: HALF for p in PARTS}, mass={p: HALF ** 3 for p in PARTS},
                        effort=HALF ** 4, velocity=HALF ** -0.5),
    "longleg": dict(length={"trunk": (LONG_TRUNK, 1.0, 1.0), **{p: LONG_LEG for p in PARTS[1:]}},
                    mass={p: LONG_MASS for p in PARTS}, effort=LONG_MASS * LONG_LEG, velocity=LONG_LEG ** -0.5,
                    hind_knees_forward=True),
}
"""Held-out robots for the scaling rules (never tuned on): the default robot at half size (masses x 1/8, the same
density; efforts x 1/16, the same tau / (m g l)), and one of other proportions (a trunk 0.8 as long, legs 1.4 times
as long relative to it, 0.6 of the mass, the hind knees forward: an "X"; efforts x mass x leg length)."""


def write_heldout(folder: Path) -> dict[str, Path]:
    """Write every :data:`HELDOUT` robot to ``folder``/NAME.urdf; returns name -> file."""
    return {name: variant(Path(folder) / f"{name}.urdf", name, **kw) for name, kw in HELDOUT.items()}
