"""The robot's description, derived from a URDF's structure (the single source of truth for leg geometry).

The controller's kinematic parameters (hip offsets, link lengths, knee directions), the plant's model and the tests
all take their numbers from a :class:`RobotDescription`, so the two sides cannot disagree. :func:`describe` loads the
file with DART (fixed joints become welded bodies, as DART does) and reads what quadturn needs from the structure,
never from names: the trunk is the floating root with every body welded to it; the four legs are the four chains of
three revolute joints leaving it, ending in a foot (the lowest collision sphere below the knee, else the chain's
last link); left/right and fore/hind come from the hips' positions, abduction/hip/knee from the axes.

quadturn's joint convention (the plant's ``q``, the controller's): abduction about the trunk's +x, hip and knee
pitch about +y, every angle 0 with the leg straight down. A file joint maps onto it as
``q = sign * q_file + offset`` (:attr:`Leg.signs`, :attr:`Leg.offsets`); the plant flips the axis and turns the
joint's parent frame in DART accordingly, so the physics is the file's.
"""

from __future__ import annotations

import hashlib
import math
import os
import re
import sys
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from functools import cache
from importlib import resources
from pathlib import Path

import numpy as np

LEGS = ("LF", "RF", "LH", "RH")
"""Leg order used everywhere in quadturn (controller vectors, plant signals, FMU variables)."""
JOINTS = ("abd", "hip_pitch", "knee")
"""Joint order inside a leg: abduction (about x), hip pitch (about y), knee pitch (about y)."""
SIDE = {"LF": 1.0, "RF": -1.0, "LH": 1.0, "RH": -1.0}
"""+1 for left legs (+y), -1 for right legs."""
FORE = {"LF": 1.0, "RF": 1.0, "LH": -1.0, "RH": -1.0}
"""+1 for fore legs (+x), -1 for hind legs."""
KNEE_BACK, KNEE_FORWARD = -1.0, 1.0
"""Knee directions: the knee bends backward (q_knee <= 0) or forward (q_knee >= 0)."""
GEOMETRY_TOL = 1e-9
"""Largest difference (m, rad) between legs that quadturn still treats as the one geometry it controls."""
AXIS_TOL = 1e-6
"""Largest deviation of a joint axis from the trunk's x or y axis (cosine)."""
NOMINAL_STANCE = 0.818181818181818
"""The nominal stance depth as a fraction of thigh + shank (the controller's default stance_height)."""


class RobotError(ValueError):
    """A model quadturn cannot run: ``file`` and ``message``; ``str()`` is one line."""

    def __init__(self, file: str | Path, message: str):
        self.file, self.message = str(file), " ".join(str(message).split())
        super().__init__(f"{self.file}: {self.message}")


def joint_names() -> list[str]:
    """quadturn's 12 canonical joint names in quadturn order (leg-major): ``LF_abd``, ..., ``RH_knee``."""
    return [f"{leg}_{j}" for leg in LEGS for j in JOINTS]


@dataclass(frozen=True)
class Leg:
    """One leg as found in the file."""

    name: str
    """LF, RF, LH or RH."""
    joints: tuple[str, str, str]
    """The file's joint names: abduction, hip pitch, knee."""
    foot_body: str
    """The body (link) whose collision shape touches the ground."""
    foot_point: tuple[float, float, float]
    """Centre of the foot in the foot body's frame."""
    signs: tuple[float, float, float]
    """+1 where the file's axis is quadturn's (x, y, y), -1 where it is the opposite."""
    offsets: tuple[float, float, float]
    """quadturn's angle of each joint at the file's zero (rad)."""
    knee: float
    """:data:`KNEE_BACK` or :data:`KNEE_FORWARD`."""


@dataclass(frozen=True)
class RobotDescription:
    """Numbers derived from the URDF. Lengths in m, masses in kg, angles in rad (quadturn's joint convention),
    torques in N·m. Joint vectors are in quadturn order (leg-major, :data:`LEGS` x :data:`JOINTS`)."""

    urdf_path: Path
    hip_x: float
    """|x| of the hip-pitch joints from the trunk origin (the abduction axis is along x)."""
    hip_y: float
    """|y| of the abduction axes from the trunk origin."""
    abd_offset: float
    """Lateral offset from the abduction axis to the foot (outward), along the leg."""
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
    name: str = ""
    sha256: str = ""
    """SHA-256 of the model file's bytes."""
    packages: tuple[tuple[str, str], ...] = ()
    """Roots of the file's package:// URIs, (name, folder)."""
    trunk_body: str = "trunk"
    trunk_bodies: tuple[str, ...] = ()
    """The trunk and every body welded to it (collision shapes that make a fall when they touch the terrain)."""
    hip_z: float = 0.0
    """z of the abduction axes in the trunk frame."""
    legs: tuple[Leg, ...] = field(default=())
    link_masses: tuple[tuple[str, float], ...] = ()
    collision_shapes: tuple[tuple[str, str], ...] = ()
    """(body, DART shape type) of every collision shape."""
    meshes: tuple[str, ...] = ()
    """Every mesh file the model refers to, resolved."""
    trunk_centre: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Centre of the box of :attr:`trunk_size` in the trunk frame."""
    hip_drop: float = 0.0
    """Depth of the hip-pitch joint below the abduction axis, along the leg with abduction 0 (m; 0 where the two
    axes meet, as on most robots; some legs carry the hip-pitch joint on a link below the abduction axis)."""

    @property
    def body_length(self) -> float:
        """h of the paper: fore-to-hind distance of the feet at the nominal stance (2 hip_x)."""
        return 2.0 * self.hip_x

    @property
    def body_width(self) -> float:
        """b of the paper: left-to-right distance of the feet at the nominal stance."""
        return 2.0 * (self.hip_y + self.abd_offset)

    @property
    def leg_length(self) -> float:
        return self.thigh + self.shank

    @property
    def knees(self) -> tuple[float, ...]:
        """Knee direction per leg (:data:`LEGS` order)."""
        return tuple(leg.knee for leg in self.legs)

    @property
    def file_joint_names(self) -> list[str]:
        """The file's 12 actuated joint names in quadturn order."""
        return [j for leg in self.legs for j in leg.joints]

    @property
    def signs(self) -> tuple[float, ...]:
        return tuple(s for leg in self.legs for s in leg.signs)

    @property
    def offsets(self) -> tuple[float, ...]:
        return tuple(o for leg in self.legs for o in leg.offsets)

    @property
    def nominal_stance(self) -> float:
        """The default stance depth below the abduction axis: :data:`NOMINAL_STANCE` of the leg below the hip-pitch
        joint, plus :attr:`hip_drop`."""
        depth = NOMINAL_STANCE * self.leg_length
        return depth + self.hip_drop if self.hip_drop else depth

    def nominal_q(self, stance_height: float) -> np.ndarray:
        """The standing crouch: every foot ``stance_height`` below its abduction axis, straight below its hip-pitch
        joint (``stance_height - hip_drop`` below it), abduction 0."""
        l1, l2 = self.thigh, self.shank
        drop = self.hip_drop
        given, stance_height = stance_height, stance_height - drop if drop else stance_height
        c = (stance_height ** 2 - l1 * l1 - l2 * l2) / (2 * l1 * l2)
        if not (0 < stance_height < l1 + l2 and -1.0 <= c <= 1.0):
            raise ValueError(f"stance_height: must be in ({abs(l1 - l2) + drop}, {l1 + l2 + drop}) m, got "
                             f"{given!r}")
        out = []
        for leg in self.legs:
            if l1 == l2:  # hip = acos(h / 2 l), knee = -2 hip (knee back)
                hip = -leg.knee * math.acos(stance_height / (l1 + l2))
                knee = -2.0 * hip
            else:
                knee = leg.knee * math.acos(c)
                hip = -math.atan2(l2 * math.sin(knee), l1 + l2 * math.cos(knee))
            out += [0.0, hip, knee]
        return np.array(out)

    def geometry(self) -> dict:
        """What a report draws and names: the robot, its file's hash and the leg and trunk geometry."""
        return {"name": self.name, "file": str(self.urdf_path), "sha256": self.sha256, "hip_x": self.hip_x,
                "hip_y": self.hip_y, "hip_z": self.hip_z, "abd_offset": self.abd_offset, "thigh": self.thigh,
                "shank": self.shank, "foot_radius": self.foot_radius, "trunk_size": list(self.trunk_size),
                "trunk_centre": list(self.trunk_centre),
                "knees": list(self.knees), "mass_kg": self.total_mass,
                **({"hip_drop": self.hip_drop} if self.hip_drop else {})}

    def key(self) -> str:
        """What the description says, as text (hashed into the controller FMU's cache key)."""
        fields = {k: v for k, v in self.__dict__.items() if k not in ("urdf_path", "packages", "meshes")}
        return repr(sorted(fields.items()))


def default_urdf() -> Path:
    """The packaged default robot (the paper's)."""
    return Path(str(resources.files("quadturn") / "data" / "hunter.urdf"))


def default() -> RobotDescription:
    """The description of :func:`default_urdf`: the controller's table defaults are this robot's."""
    return describe(default_urdf())


_PACKAGE = re.compile(r"package://([^/\s\"']+)/([^\s\"']*)")


def _check_file(path: Path, packages: dict[str, str]) -> tuple[bytes, list[str]]:
    """The file's bytes and its resolved mesh files; RobotError for a missing or malformed file, a package://
    root not given, a missing mesh."""
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise RobotError(path, "no such file (robot.model: a URDF file or a robot name)") from None
    except OSError as e:
        raise RobotError(path, f"cannot be read: {e.strerror or e}") from None
    try:
        root = ET.fromstring(data)
    except ET.ParseError as e:
        raise RobotError(path, f"not well-formed XML: {e}") from None
    if root.tag != "robot":
        raise RobotError(path, f"not a URDF: the root element is <{root.tag}>, expected <robot>")
    meshes = []
    for elem in root.iter("mesh"):
        uri = elem.get("filename", "")
        m = _PACKAGE.fullmatch(uri)
        if m:
            if m.group(1) not in packages:
                raise RobotError(path, f"{uri}: no root given for package {m.group(1)!r} (robot.packages: "
                                       f"{{{m.group(1)}: FOLDER}})")
            mesh = Path(packages[m.group(1)]) / m.group(2)
        elif uri.startswith("file://"):
            mesh = Path(uri[7:])
        else:
            mesh = path.parent / uri
        if not mesh.is_file():
            raise RobotError(path, f"mesh {uri} not found (looked for {mesh})")
        meshes.append(str(mesh))
    return data, meshes


def loader(packages: tuple[tuple[str, str], ...] = ()):
    """DART's URDF loader for a robot's file (:func:`parse_skeleton`): the package:// roots ``packages``, and a
    link without ``<inertial>`` massless, as the URDF means it (DART's own default gives such a link 1 kg and a
    moment of inertia of 1 kg m^2 about each axis: A1's and ANYmal C's root frame ``base``, welded to the trunk, had
    22-63 times the trunk's own moments so)."""
    import dartpy as dart

    out = dart.utils.DartLoader()
    for name, folder in packages:
        out.addPackageDirectory(name, str(folder))
    options = out.getOptions()
    options.mDefaultInertia = _MASSLESS()
    out.setOptions(options)
    return out


_ZERO_MASS = re.compile(r"\[BodyNode\] A negative or zero mass \[0\] is set to BodyNode \[([^\]]+)\]")
"""DART's warning, once per such link and load, that a link has mass 0."""
_ZERO_MOMENT = re.compile(r"\[Inertia::verifyMoment\] Invalid entry for \((\d),\1\): 0\. Value should be positive"
                          r"|\[Inertia::setMoment\] Passing in an invalid moment of inertia matrix")
"""DART's warnings that a zero moment of inertia is not positive (the only way it takes one)."""


@contextmanager
def dart_output_without(drop: Callable[[str], bool]):
    """DART writes its warnings to file descriptor 2: inside, those lines go to a temporary file, and at the end
    every line for which ``drop`` is false goes on to stderr as it came; only the dropped lines are silenced."""
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            yield
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            kept = [line for line in tmp.read().decode(errors="replace").splitlines(keepends=True) if not drop(line)]
            if kept:
                sys.stderr.write("".join(kept))
                sys.stderr.flush()


def massless_links(data: bytes) -> frozenset[str]:
    """The links of a URDF (its bytes) that weigh nothing: no ``<inertial>``, or a ``<mass value="0"/>`` (sensor
    and camera frames, collision-only links)."""
    try:
        links = ET.fromstring(data).iter("link")
    except ET.ParseError:
        return frozenset()
    out = set()
    for link in links:
        mass = link.find("inertial/mass")
        try:
            if link.find("inertial") is None or (mass is not None and float(mass.get("value", "nan")) == 0.0):
                out.add(link.get("name", ""))
        except ValueError:
            continue
    return frozenset(out)


def massless_quiet(path: Path):
    """Within it, DART's warning that a mass of 0 is set is silenced for the links the URDF at ``path`` makes
    massless (:func:`massless_links`): the file means it, and merging them
    (:func:`quadturn.plant.plant.merge_welded`) adds nothing. Every other line of DART's output is kept."""
    massless = massless_links(path.read_bytes())

    def expected(line: str) -> bool:
        m = _ZERO_MASS.search(line)
        return m is not None and m.group(1) in massless

    return dart_output_without(expected)


def parse_skeleton(path: Path, packages: tuple[tuple[str, str], ...] = ()):
    """DART's skeleton of the URDF at ``path`` (:func:`loader`; None when DART cannot build one), without DART's
    warnings for the links the file makes massless (:func:`massless_quiet`)."""
    with massless_quiet(path):
        return loader(packages).parseSkeleton(str(path.resolve()))


@cache
def _MASSLESS():
    """A zero mass and moment (once per process), without DART's warnings that a zero moment is not positive (the
    only way it takes one)."""
    import dartpy as dart

    with dart_output_without(lambda line: _ZERO_MOMENT.search(line) is not None):
        return dart.dynamics.Inertia(0.0, np.zeros(3), np.zeros((3, 3)))


def _transform(t) -> np.ndarray:
    return np.asarray(t.matrix(), dtype=float)


def _frames(skel) -> dict[str, np.ndarray]:
    """Each body's pose in the trunk (root) frame at the file's zero, composed from the joints' local transforms
    only (so that a translation along an unrotated axis is the file's number, bit for bit)."""
    poses: dict[str, np.ndarray] = {}
    for i in range(skel.getNumBodyNodes()):
        bn = skel.getBodyNode(i)
        parent = bn.getParentBodyNode()
        if parent is None:
            poses[bn.getName()] = np.eye(4)
            continue
        j = bn.getParentJoint()
        rel = _mul(_transform(j.getTransformFromParentBodyNode()),
                   np.linalg.inv(_transform(j.getTransformFromChildBodyNode())))
        poses[bn.getName()] = _mul(poses[parent.getName()], rel)
    return poses


def _mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a @ b for 4x4 rigid transforms, skipping identity factors (keeps the file's numbers exact)."""
    if np.array_equal(a, np.eye(4)):
        return b.copy()
    if np.array_equal(b, np.eye(4)):
        return a.copy()
    if np.array_equal(a[:3, :3], np.eye(3)) and np.array_equal(b[:3, :3], np.eye(3)):
        out = np.eye(4)
        out[:3, 3] = [x + y if y != 0.0 else x for x, y in zip(a[:3, 3].tolist(), b[:3, 3].tolist(), strict=True)]
        return out
    return a @ b


def _welded_group(bn) -> list:
    """``bn`` and every body welded to it, depth first."""
    out = [bn]
    for k in range(bn.getNumChildBodyNodes()):
        child = bn.getChildBodyNode(k)
        if child.getParentJoint().getType() == "WeldJoint":
            out += _welded_group(child)
    return out


def _moving_children(group: list) -> list:
    return [bn.getChildBodyNode(k) for bn in group for k in range(bn.getNumChildBodyNodes())
            if bn.getChildBodyNode(k).getParentJoint().getType() != "WeldJoint"]


def _translation(v) -> np.ndarray:
    out = np.eye(4)
    out[:3, 3] = v
    return out


def _rel(skel, top, body_name) -> np.ndarray:
    """Pose of body ``body_name`` in the frame of body ``top`` (an ancestor), from the joints' local transforms."""
    bn = skel.getBodyNode(body_name) if isinstance(body_name, str) else body_name
    chain = []
    while bn.getName() != top.getName():
        chain.append(bn)
        bn = bn.getParentBodyNode()
    out = np.eye(4)
    for b in reversed(chain):
        j = b.getParentJoint()
        out = _mul(out, _mul(_transform(j.getTransformFromParentBodyNode()),
                             np.linalg.inv(_transform(j.getTransformFromChildBodyNode()))))
    return out


def _rot(frame: np.ndarray, v: np.ndarray) -> list[float]:
    """``v`` (in ``frame``'s axes) in the trunk's axes (untouched when the frame is not rotated)."""
    r = frame[:3, :3]
    return [float(x) for x in (v if np.array_equal(r, np.eye(3)) else r @ v)]


def _axis(joint) -> np.ndarray:
    return np.asarray(joint.getAxis(), dtype=float)


def _zero(v: float) -> float:
    return 0.0 if abs(v) < 1e-12 else v


def describe(model: str | Path, packages: tuple[tuple[str, str], ...] = (),
             legs: tuple[tuple[str, tuple[str, str, str]], ...] = (), name: str = "") -> RobotDescription:
    """Derive the description of the URDF ``model`` (package:// roots in ``packages``; ``legs`` names the
    joints of a leg where the structure alone is ambiguous), named ``name`` (default: the URDF's robot name).
    Raises :class:`RobotError` naming the file and why quadturn cannot run it. Derived once per process whatever
    the name (a run asked for the default robot under its model name and without one: 10 ms each)."""
    desc = _describe(model, packages, legs)
    return desc if not name or name == desc.name else replace(desc, name=name)


@cache
def _describe(model: str | Path, packages: tuple[tuple[str, str], ...] = (),
              legs: tuple[tuple[str, tuple[str, str, str]], ...] = ()) -> RobotDescription:

    path = Path(model)
    pk = dict(packages)
    data, meshes = _check_file(path, pk)
    skel = parse_skeleton(path, tuple(pk.items()))
    if skel is None:
        raise RobotError(path, "DART could not build a robot from it (see its log above)")
    fail = lambda msg: RobotError(path, msg)  # noqa: E731
    root = skel.getRootBodyNode()
    if skel.getRootJoint().getType() != "FreeJoint":
        raise fail(f"the trunk {root.getName()!r} is not a floating root (its joint is "
                   f"{skel.getRootJoint().getType()})")
    trunk_group = _welded_group(root)
    poses = _frames(skel)
    pose = poses.__getitem__
    chains = _moving_children(trunk_group)
    if len(chains) != 4:
        raise fail(f"not a quadruped: {len(chains)} chains of joints leave the trunk {root.getName()!r}, expected 4 "
                   "(a 12-joint quadruped: four legs of abduction, hip and knee)")
    by_name = dict(legs)
    found = []
    for first in chains:
        bodies, joints, group = [], [], [first]
        for _ in range(3):
            bn = group[0] if not bodies else None
            if bn is None:
                nxt = _moving_children(bodies[-1])
                if len(nxt) != 1:
                    raise fail(f"the leg of joint {joints[0].getName()!r} has {len(joints)} joints before "
                               f"{'a branch' if nxt else 'its end'}, expected 3 in one chain")
                bn = nxt[0]
            j = bn.getParentJoint()
            if j.getType() != "RevoluteJoint":
                raise fail(f"joint {j.getName()!r} is a {j.getType()}, expected revolute (leg of "
                           f"{joints[0].getName() if joints else j.getName()!r})")
            joints.append(j)
            bodies.append(_welded_group(bn))
        if _moving_children(bodies[-1]):
            raise fail(f"the leg of joint {joints[0].getName()!r} has more than 3 joints")
        found.append((joints, bodies))
    if skel.getNumDofs() != 18:
        raise fail(f"not a 12-joint quadruped: {skel.getNumDofs() - 6} actuated degrees of freedom")
    desc_legs, geo = {}, {}
    for joints, bodies in found:
        hip = pose(joints[0].getChildBodyNode().getName())
        corner = ("L" if hip[1, 3] > 0 else "R") + ("F" if hip[0, 3] > 0 else "H")
        if hip[0, 3] == 0 or hip[1, 3] == 0:
            raise fail(f"joint {joints[0].getName()!r} sits on the trunk's axis, not at a corner")
        if corner in desc_legs:
            raise fail(f"two legs at the {corner} corner ({desc_legs[corner][0][0]} and {joints[0].getName()})")
        if corner in by_name and tuple(j.getName() for j in joints) != tuple(by_name[corner]):
            raise fail(f"robot.legs.{corner} names {list(by_name[corner])}, the structure gives "
                       f"{[j.getName() for j in joints]}")
        desc_legs[corner] = ([j.getName() for j in joints], joints, bodies)
    for corner, (names, joints, bodies) in desc_legs.items():
        side, fore = (1.0 if corner[0] == "L" else -1.0), (1.0 if corner[1] == "F" else -1.0)
        frames = [pose(j.getChildBodyNode().getName()) for j in joints]
        signs = []
        for k, (j, fr, want) in enumerate(zip(joints, frames, ((1, 0, 0), (0, 1, 0), (0, 1, 0)), strict=True)):
            a = fr[:3, :3] @ _axis(j)
            c = float(np.dot(a, want))
            if abs(abs(c) - 1.0) > AXIS_TOL:
                raise fail(f"joint {j.getName()!r}: axis {np.round(a, 6).tolist()} in the trunk frame is not along "
                           f"the trunk's {'x' if k == 0 else 'y'} (the {JOINTS[k]} of leg {corner})")
            signs.append(1.0 if c > 0 else -1.0)
        foot_body, foot_local, radius = _foot(path, bodies[2], pose)
        rel_f = _mul(_rel(skel, joints[2].getChildBodyNode(), foot_body), _translation(foot_local))
        v_h = _rot(frames[0], _rel(skel, joints[0].getChildBodyNode(), joints[1].getChildBodyNode())[:3, 3])
        v_k = _rot(frames[1], _rel(skel, joints[1].getChildBodyNode(), joints[2].getChildBodyNode())[:3, 3])
        v_f = _rot(frames[2], rel_f[:3, 3])
        drop = _zero(-v_h[2])
        l1 = math.hypot(v_k[0], v_k[2])
        l2 = math.hypot(v_f[0], v_f[2])
        a1 = _zero(math.atan2(-v_k[0], -v_k[2]))
        a2 = _zero(math.atan2(-v_f[0], -v_f[2]) - a1)
        d = _zero(side * (v_h[1] + v_k[1] + v_f[1]))
        p_abd = frames[0][:3, 3]
        offsets = (0.0, a1, a2)
        lo, hi, eff, vel = [], [], [], []
        for j, s, o in zip(joints, signs, offsets, strict=True):
            a, b = float(j.getPositionLowerLimit(0)), float(j.getPositionUpperLimit(0))
            a, b = (a, b) if s > 0 else (-b, -a)
            lo.append(a + o if o else a)
            hi.append(b + o if o else b)
            eff.append(float(j.getForceUpperLimit(0)))
            vel.append(float(j.getVelocityUpperLimit(0)))
        if lo[2] >= -GEOMETRY_TOL and hi[2] > GEOMETRY_TOL:
            knee = KNEE_FORWARD
        elif hi[2] <= GEOMETRY_TOL:
            knee = KNEE_BACK
        else:  # both directions allowed: the knees point toward the trunk's middle (Solo's and ANYmal's "X")
            knee = KNEE_BACK if fore > 0 else KNEE_FORWARD
        geo[corner] = dict(hip_x=abs(float(frames[1][0, 3])), hip_y=abs(float(p_abd[1])), hip_z=float(p_abd[2]),
                           d=d, drop=drop, l1=l1, l2=l2, r=radius, lo=lo, hi=hi, eff=eff, vel=vel)
        desc_legs[corner] = Leg(corner, tuple(names), foot_body, tuple(float(v) for v in foot_local),
                                tuple(signs), offsets, knee)
    ref = geo["LF"]
    for corner in LEGS[1:]:
        for k in ("hip_x", "hip_y", "hip_z", "d", "drop", "l1", "l2", "r"):
            if abs(geo[corner][k] - ref[k]) > GEOMETRY_TOL:
                raise fail(f"leg {corner}'s {k} is {geo[corner][k]:.6g}, LF's {ref[k]:.6g}: quadturn controls legs "
                           "of one geometry (mirrored)")
    if d_bad := [c for c in LEGS if geo[c]["d"] < 0]:
        raise fail(f"leg {d_bad[0]}: the foot sits inward of its abduction axis")
    _check_inertia(path, skel, desc_legs, found)
    ordered = tuple(desc_legs[c] for c in LEGS)
    lower = tuple(v for c in LEGS for v in geo[c]["lo"])
    upper = tuple(v for c in LEGS for v in geo[c]["hi"])
    masses = {skel.getBodyNode(i).getName(): float(skel.getBodyNode(i).getMass())
              for i in range(skel.getNumBodyNodes())}
    xml_links = [lk.get("name") for lk in ET.fromstring(data).findall("link")]
    order = [n for n in xml_links if n in masses] + [n for n in masses if n not in xml_links]
    shapes = tuple((skel.getBodyNode(i).getName(), sn.getShape().getType())
                   for i in range(skel.getNumBodyNodes()) for sn in skel.getBodyNode(i).getShapeNodes()
                   if sn.hasCollisionAspect())
    trunk_box = _trunk_box(trunk_group, pose)
    desc = RobotDescription(
        urdf_path=path, hip_x=ref["hip_x"], hip_y=ref["hip_y"], abd_offset=ref["d"], thigh=ref["l1"],
        shank=ref["l2"], foot_radius=ref["r"], total_mass=sum(masses[n] for n in order),
        trunk_mass=sum(float(b.getMass()) for b in trunk_group),
        trunk_size=trunk_box[0], trunk_centre=trunk_box[1], joint_lower=lower, joint_upper=upper,
        effort_limit=tuple(v for c in LEGS for v in geo[c]["eff"]),
        velocity_limit=tuple(v for c in LEGS for v in geo[c]["vel"]),
        name=ET.fromstring(data).get("name", path.stem), sha256=hashlib.sha256(data).hexdigest(),
        packages=tuple(sorted(pk.items())), trunk_body=root.getName(),
        trunk_bodies=tuple(b.getName() for b in trunk_group), hip_z=ref["hip_z"], legs=ordered,
        link_masses=tuple((n, masses[n]) for n in order), collision_shapes=shapes, meshes=tuple(meshes),
        hip_drop=ref["drop"])
    q = desc.nominal_q(desc.nominal_stance)
    bad = np.flatnonzero((q < np.array(lower) - 1e-12) | (q > np.array(upper) + 1e-12))
    if bad.size:
        i = int(bad[0])
        leg = ordered[i // 3]
        raise fail(f"joint {leg.joints[i % 3]!r}: its limits [{lower[i]:.4g}, {upper[i]:.4g}] rad (quadturn's "
                   f"convention) exclude the nominal stance's {q[i]:.4g} rad")
    return desc


def _foot(path: Path, group: list, pose) -> tuple[str, tuple[float, float, float], float]:
    """(foot body, centre in its frame, radius) below the knee: the lowest collision sphere, else the last link's
    origin with the depth of its collision shapes below it."""
    best = None
    for bn in group:
        for sn in bn.getShapeNodes():
            if sn.hasCollisionAspect() and sn.getShape().getType() == "SphereShape":
                local = np.asarray(sn.getRelativeTransform().translation(), dtype=float)
                z = (pose(bn.getName()) @ np.array([*local, 1.0]))[2]
                if best is None or z < best[0]:
                    best = (z, bn.getName(), tuple(local.tolist()), float(sn.getShape().getRadius()))
    if best is not None:
        return best[1], best[2], best[3]
    last = group[-1]
    depth = None
    for bn in group:
        for sn in bn.getShapeNodes():
            if sn.hasCollisionAspect():
                box = sn.getShape().getBoundingBox()
                t = np.linalg.inv(pose(last.getName())) @ pose(bn.getName()) @ _transform(sn.getRelativeTransform())
                lo, hi = np.asarray(box.getMin()), np.asarray(box.getMax())
                corners = np.array([[x, y, z, 1.0] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                                    for z in (lo[2], hi[2])])
                zmin = float((corners @ t.T)[:, 2].min())
                depth = -zmin if depth is None else max(depth, -zmin)
    if depth is None:
        raise RobotError(path, f"no foot: the leg ending in {last.getName()!r} has no collision shape below the knee")
    return last.getName(), (0.0, 0.0, 0.0), max(depth, 0.0)


def _trunk_box(group: list, pose) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """Size and centre of the box around the trunk's collision shapes (the box itself when it is the only one)."""
    shapes = [(bn, sn) for bn in group for sn in bn.getShapeNodes() if sn.hasCollisionAspect()]
    if len(shapes) == 1 and shapes[0][1].getShape().getType() == "BoxShape":
        t = pose(shapes[0][0].getName()) @ _transform(shapes[0][1].getRelativeTransform())
        return (tuple(float(v) for v in shapes[0][1].getShape().getSize()),
                tuple(_zero(float(v)) for v in t[:3, 3]))
    pts = []
    for bn, sn in shapes:
        box = sn.getShape().getBoundingBox()
        lo, hi = np.asarray(box.getMin()), np.asarray(box.getMax())
        t = pose(bn.getName()) @ _transform(sn.getRelativeTransform())
        pts += [(t @ np.array([x, y, z, 1.0]))[:3] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                for z in (lo[2], hi[2])]
    if not pts:
        return (0.1, 0.1, 0.05), (0.0, 0.0, 0.0)
    arr = np.array(pts)
    return (tuple(float(v) for v in arr.max(axis=0) - arr.min(axis=0)),
            tuple(float(v) for v in (arr.max(axis=0) + arr.min(axis=0)) / 2))


def _check_inertia(path: Path, skel, desc_legs, found) -> None:
    """Every moving leg body (a revolute joint's child with the bodies welded to it: one rigid body, in DART's
    dynamics as in the plant's merge) has mass and a positive definite inertia about its centre of mass. A welded
    frame may be massless, or carry a token mass with a singular inertia (foot frames of 1e-6 kg and a rank-one
    moment), when the body it is part of is sound; the link named is the first of the group whose own inertia is not
    positive definite."""
    for joints, bodies in found:
        for j, group in zip(joints, bodies, strict=True):
            parts = []
            for bn in group:
                m = float(bn.getMass())
                if m > 0:
                    pose = _rel(skel, group[0], bn)
                    moment = np.asarray(bn.getInertia().getMoment(), dtype=float)
                    com = pose[:3, :3] @ np.asarray(bn.getLocalCOM(), dtype=float) + pose[:3, 3]
                    parts.append((bn, m, com, pose[:3, :3] @ moment @ pose[:3, :3].T))
            total = sum(m for _, m, _, _ in parts)
            if total <= 0:
                raise RobotError(path, f"link {j.getChildBodyNode().getName()!r} (moved by {j.getName()!r}) has "
                                       "zero mass")
            centre = sum(m * c for _, m, c, _ in parts) / total
            merged = sum(i + m * (np.dot(c - centre, c - centre) * np.eye(3) - np.outer(c - centre, c - centre))
                         for _, m, c, i in parts)
            if np.allclose(merged, merged.T) and np.linalg.eigvalsh(0.5 * (merged + merged.T)).min() > 0:
                continue
            bad = next((bn for bn, _, _, i in parts if not np.allclose(i, i.T) or np.linalg.eigvalsh(i).min() <= 0),
                       group[0])
            inertia = np.asarray(bad.getInertia().getMoment(), dtype=float)
            raise RobotError(path, f"link {bad.getName()!r}: its inertia {np.round(inertia, 9).tolist()} is not "
                                   "positive definite")
