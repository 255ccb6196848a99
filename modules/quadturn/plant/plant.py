"""The DART plant: a quadruped from its URDF (a :class:`~quadturn.robot.RobotDescription`) on a
:class:`~quadturn.plant.TerrainSpec`.

Physics only. The master drives it with ``set_input("tau", ...)`` and ``step()`` and reads ``outputs`` (one
preallocated array, refreshed in place every step). Vectors follow quadturn's order: legs LF, RF, LH, RH
(:data:`quadturn.robot.LEGS`), joints abd, hip_pitch, knee within a leg, in quadturn's joint convention (the file's
joints turned onto it in DART: :mod:`quadturn.robot`); DART's own DOF order is mapped by joint name.

:meth:`Plant.step` runs in C (``native.c`` through :mod:`quadturn.plant.native`) when that passes its self-test
here, else :meth:`Plant.python_step`, the reference it reproduces bit for bit. Both share one state (the ctypes
``QtPlant``: held forces, pending push, divergence latch, fall limits) and write the same ``outputs``.
"""

from __future__ import annotations

import ctypes
import functools
import hashlib
import json
import math
import operator
import os
import platform
import shutil
import sys
import warnings
from dataclasses import dataclass
from enum import IntEnum
from pathlib import Path
from typing import Any

import dartpy as dart
import numpy as np

from quadturn import native as _native
from quadturn.plant import contact as _contact
from quadturn.plant import native as _cplant
from quadturn.plant.sensors import rotvec_from_rpy, rpy_from_rotvec, rpy_rates
from quadturn.plant.terrain import Terrain, TerrainSpec
from quadturn.resources import cache_dir, package_fingerprint, write_atomic
from quadturn.robot import RobotDescription, default, joint_names, massless_quiet, parse_skeleton

DETECTORS = {
    "dart": dart.collision.DARTCollisionDetector,
    "fcl": dart.collision.FCLCollisionDetector,
    "bullet": dart.collision.BulletCollisionDetector,
    "ode": dart.collision.OdeCollisionDetector,
}
"""Collision detectors that support the plant's shapes (spheres and boxes)."""
DEFAULT_DETECTOR = "dart"
"""Chosen with ``benchmarks/bench_plant.py``: all four cost the same within noise (31-35 µs per bare 1 ms step for
this robot on flat and paper terrain); DART's own detector handles exactly our shapes (spheres, boxes) and, unlike
FCL, gives bitwise-repeatable steps after :meth:`Plant.restore_state`."""
COLLISION = ("all", "feet_and_trunk", "primitives")
"""Which of the file's collision shapes the plant keeps (:class:`Plant`'s ``collision``)."""
JOINT_FRICTION = ("file", "off", "torque")
"""How the plant applies the file's joint Coulomb friction (:class:`Plant`'s ``joint_friction``)."""
FRICTION_WIDTH = 0.1
"""The speed w_s (rad/s) of ``joint_friction: torque``'s smoothing, -tau_c tanh(dq / w_s). Its slope at rest,
tau_c / w_s, is a damping applied explicitly (with the last step's dq): a joint of effective inertia I keeps its
sign of dq from one step to the next while h (tau_c / w_s) / I < 1 (and is stable below 2). go1's knees with the
feet in the air are the lightest of the file's friction joints (diag M^-1 = 333 kg^-1 m^-2): h = 1 ms, tau_c =
0.2 N m and w_s = 0.1 rad/s give 0.67, which leaves room for the controller's own damping."""
DEFAULT_STANCE_HEIGHT = 0.36
"""Default foot depth below the hip pitch joint in the standing crouch (m); the controller's nominal stance."""
GRAVITY = 9.81
CROP_EXACT = ("dart",)
"""Detectors with which :class:`Plant` crops by default (``crop=None``, a scenario's ``robot.crop: auto``): their
contacts come in the same order with the cropped collision set as with every box, by construction (DART's
detector: :meth:`Plant._setup_crop`). ODE's gave the same bytes too in every run measured (tests/test_crop.py,
docs/background/performance.md) but crops only when asked; FCL's and Bullet's broad phases do not."""
CROP_MARGIN = 0.25
"""How far (m, in x or y) the trunk may move from where the cropped collision set was chosen before it is chosen
again (:meth:`Plant._crop`)."""
CROP_PAD = 0.05
"""Added to the robot's reach (m) in the cropped collision set, for the detectors' contact margins."""
_NO_CONTACT = (0.0,) * 12
_SELF_TEST_STEPS = 600

SIGNALS: dict[str, tuple[int, str, str]] = {
    "pos": (3, "m", "Trunk origin in the world"),
    "rpy": (3, "rad", "Trunk roll, pitch, yaw: Z-Y-X Euler, R = Rz(yaw) Ry(pitch) Rx(roll); yaw in (-pi, pi]"),
    "rpy_rate": (3, "rad/s", "Time derivatives of roll, pitch, yaw"),
    "vel": (3, "m/s", "Trunk origin linear velocity (world)"),
    "omega": (3, "rad/s", "Trunk angular velocity (world)"),
    "q": (12, "rad", "Joint angles, leg-major (abd, hip_pitch, knee) in LF, RF, LH, RH order"),
    "dq": (12, "rad/s", "Joint velocities"),
    "f_n": (4, "N", "Per-foot normal contact force (>= 0) from the last step's contacts"),
    "f_t": (4, "N", "Per-foot tangential contact force magnitude"),
    "contact": (4, "1", "1 where the foot touched the terrain in the last step"),
    "foot_pos": (12, "m", "Foot points in the world (x, y, z per leg): the description's foot centre (the contact "
                 "sphere's centre), the point the controller's leg kinematics places"),
    "tau": (12, "N.m", "Joint torques applied in the last step (after saturation)"),
    "slip": (4, "m/s", "Per-foot tangential speed of its first contact's point in the last step (0 without contact)"),
}
"""Readable signals: name -> (size, unit, description), in the order they sit in :attr:`Plant.outputs`."""
INPUTS: dict[str, tuple[int, str, str]] = {
    "tau": (12, "N.m", "Joint torque commands in quadturn order; saturated at the URDF effort limits, held until set"),
}


class PlantStatus(IntEnum):
    """Result of :meth:`Plant.step`."""

    OK = 0
    FELL = 1
    """Trunk origin below ``fall_height``, |roll| or |pitch| beyond ``fall_angle``, or the trunk box on the terrain."""
    DIVERGED = 2
    """A position or velocity is not finite. Latched: later steps do nothing until :meth:`Plant.restore_state`."""


_STATUS = (PlantStatus.OK, PlantStatus.FELL, PlantStatus.DIVERGED)


@dataclass(frozen=True)
class PlantState:
    """Opaque snapshot taken by :meth:`Plant.save_state`."""

    positions: np.ndarray
    velocities: np.ndarray
    time: float
    forces: np.ndarray
    push_force: np.ndarray
    push_steps: int
    outputs: np.ndarray
    diverged: bool
    actuator: tuple | None = None
    """The actuator model's held command, lag state, dead-time ring and its slot (None: no model)."""
    friction: tuple | None = None
    """Static/dynamic friction: each foot's next coefficient and its slip speed (None: one coefficient)."""
    crop_rev: int = 0
    """Whether the frames NSGS's renewal renews (:meth:`Plant._cold_start`) hold their ids in reverse order (each
    renewal reverses them): a state restored into a plant with the other order would meet the pairs in another
    order."""


def _slices() -> dict[str, slice]:
    out, i = {}, 0
    for name, (n, _, _) in SIGNALS.items():
        out[name] = slice(i, i + n)
        i += n
    return out


class Plant:
    """A quadruped on a terrain, simulated by DART.

    Args:
        terrain: a :class:`TerrainSpec`, a mapping for :meth:`TerrainSpec.from_dict`, or None for flat ground.
        time_step: integration step (s).
        detector: collision detector, one of :data:`DETECTORS`.
        q0: 12 initial joint angles (quadturn order); default the standing crouch with the feet
            ``stance_height`` below the hip pitch joints, straight under them (hip_pitch = acos(d / (l1 + l2)),
            knee = -2 hip_pitch, abd = 0).
        base_xyz: initial trunk origin; default x = y = 0 and z such that the lowest foot just touches the terrain.
        yaw0: initial heading (rad); roll and pitch start at 0.
        fall_height: FELL when the trunk origin's world z is below this (m). Default 0.15 (standing: ~0.38).
        fall_angle: FELL when |roll| or |pitch| exceeds this (rad). Default 0.8 (46°).
        fall_on_trunk_contact: FELL when the trunk box touches the terrain. Default True.
        contact: DART contact parameters; default the paper's ground by
            :meth:`~quadturn.plant.contact.ContactParameters.from_spring_damper` at ``time_step``.
        stance_height: foot depth below the abduction axis for the default ``q0`` (m); None:
            :data:`DEFAULT_STANCE_HEIGHT` for the default robot, another robot's nominal stance
            (:attr:`quadturn.robot.RobotDescription.nominal_stance`).
        native: step in C (``plant/native.c``, bit-identical to the Python step): None = when available (else
            the Python step, with a warning saying why), True = required (raises
            :class:`~quadturn.native.NativeUnavailable`), False = never.
        actuator: motor model between the commanded and the applied torque, a mapping (None or empty: ideal):
            ``delay`` (whole plant steps, <= 50), ``lag`` (s, first-order time constant T: per step
            x += (1 - exp(-h/T)) (command - x)), ``no_load_speed`` (rad/s, one, three per leg or 12: while the
            torque drives the joint, |tau| <= tau_max (1 - |dq| / no_load_speed), dq of the last step), applied in
            that order every plant step to the saturated command.
        robot: the robot's :class:`~quadturn.robot.RobotDescription` (None: the default robot).
        collision: ``"all"`` keeps every collision shape of the file; ``"feet_and_trunk"`` only the feet's and the
            trunk's (its welded bodies included): thighs and shanks then pass through the terrain, and a robot with
            mesh legs steps faster; ``"primitives"`` only the description's foot spheres and trunk box in place of
            the file's shapes (a robot with mesh feet steps fastest so). Both also merge every body welded to
            another into it (:func:`merge_welded`: the same rigid bodies, fewer for DART to step). With every
            option the skeleton keeps only its colliding shape nodes (:func:`drop_visual`).
        crop: keep in the collision group only the terrain boxes within the robot's reach (:meth:`_setup_crop`:
            a step's cost independent of the field's size); None (default): with the detectors in
            :data:`CROP_EXACT` only, which then give the same bytes as with every box; True: with any detector
            (ODE's gave the same bytes in every run measured; FCL's and Bullet's broad phases meet the pairs in
            another order, so a run departs from the uncropped one by rounding first, and with NSGS by more);
            False: every box, every step.
        joint_friction: the file's joint Coulomb friction (``<dynamics friction>``, DART's per-DOF
            ``CoulombFriction``): ``"file"`` as DART solves it, one more row of the contact LCP per moving joint
            (exact sticking; with NSGS, slow to converge: docs/tutorials/own-robot.md); ``"off"`` none; ``"torque"``
            the same friction applied by the plant as a smooth torque -tau_c tanh(dq / w_s) on each joint (dq of the
            last step, w_s = :data:`FRICTION_WIDTH`), added to the held torque (the ``tau`` output stays the motor's).

    Attributes:
        outputs: flat float64 array of all :data:`SIGNALS`, refreshed in place by :meth:`step`.
        slices: signal name -> slice into ``outputs``.
        terrain: the built :class:`~quadturn.plant.terrain.Terrain` (``boxes()``, ``height_at(x, y)``).
        mass: total robot mass (kg).
        bodies: the number of bodies DART steps for the robot.
        time: simulated time (s).
        native: whether :meth:`step` runs in C; ``native_reason`` says why not when it does not.
    """

    SIGNALS = SIGNALS
    INPUTS = INPUTS

    def __init__(self, terrain: TerrainSpec | dict[str, Any] | None = None, time_step: float = 0.001,
                 detector: str = DEFAULT_DETECTOR, q0=None, base_xyz=None, yaw0: float = 0.0,
                 fall_height: float = 0.15, fall_angle: float = 0.8, fall_on_trunk_contact: bool = True,
                 contact: _contact.ContactParameters | None = None, stance_height: float | None = None,
                 native: bool | None = None, actuator: dict[str, Any] | None = None,
                 robot: RobotDescription | None = None, collision: str = "all", crop: bool | None = None,
                 joint_friction: str = "file"):
        if terrain is None:
            terrain = TerrainSpec.flat()
        elif isinstance(terrain, dict):
            terrain = TerrainSpec.from_dict(terrain)
        elif not isinstance(terrain, TerrainSpec):
            raise ValueError(f"terrain: expected a TerrainSpec or a mapping, got {type(terrain).__name__}")
        if detector not in DETECTORS:
            raise ValueError(f"detector: must be one of {', '.join(DETECTORS)}, got {detector!r}")
        if not (math.isfinite(time_step) and 0 < time_step <= 0.01):
            raise ValueError(f"time_step: must be in (0, 0.01] s, got {time_step!r}")
        self.robot = robot or default()
        if stance_height is None:
            stance_height = DEFAULT_STANCE_HEIGHT if robot is None else self.robot.nominal_stance
        self.detector = detector
        self.time_step = float(time_step)
        st = self._st = _cplant.QtPlant()  # the state both steps share (the C one reads it directly)
        self.fall_height = float(fall_height)
        self.fall_angle = float(fall_angle)
        self.fall_on_trunk_contact = bool(fall_on_trunk_contact)
        self._cparams = contact or _contact.ContactParameters.from_spring_damper(h=self.time_step)
        _contact.set_contact_parameters(self._cparams)

        self.world = dart.simulation.World()
        self.world.setTimeStep(self.time_step)
        self.world.setGravity(np.array([0.0, 0.0, -GRAVITY]))
        sleep = self.world.getDeactivationOptions()
        sleep.mEnabled = False  # DART 6.20 puts slow bodies to sleep by default: never for a controlled robot
        self.world.setDeactivationOptions(sleep)
        self.terrain = Terrain(terrain, lazy=True)
        if joint_friction not in JOINT_FRICTION:
            raise ValueError(f"joint_friction: must be one of {', '.join(JOINT_FRICTION)}, got {joint_friction!r}")
        self.skeleton = robot_skeleton(self.robot)
        file_friction = {dof.getName(): dof.getCoulombFriction() for dof in self.skeleton.getDofs()}
        if joint_friction != "file":
            self.skeleton = without_joint_friction(self.skeleton, self.robot)
        if collision not in COLLISION:
            raise ValueError(f"collision: must be one of {', '.join(COLLISION)}, got {collision!r}")
        merged: dict[str, tuple[str, np.ndarray]] = {}
        if collision != "all":
            keep_collision(self.skeleton, self.robot, collision)
            merged = merge_welded(self.skeleton)
        drop_visual(self.skeleton)
        self.bodies = self.skeleton.getNumBodyNodes()
        crop_on = self._crop_wanted(crop)
        if not crop_on:  # every box in the collision group: every box built
            self.terrain.build_all()
        # The detector first: adding 10 000 boxes to the world's default (FCL) group costs 1.5 s.
        self.world.getConstraintSolver().setCollisionDetector(DETECTORS[detector]())
        self.world.addSkeleton(self.terrain.skeleton)
        self.world.addSkeleton(self.skeleton)
        self._setup_contact_solver(terrain, crop_on)
        self.mass = float(self.skeleton.getMass())

        names = joint_names()
        dof_names = [self.skeleton.getDof(i).getName() for i in range(18)]
        self._idx = np.array([dof_names.index(n) for n in self.robot.file_joint_names], dtype=np.intp)
        self._setup_joint_friction(joint_friction, file_friction)
        self._trunk = self.skeleton.getBodyNode(self.robot.trunk_body)
        self._trunk_group = [self.skeleton.getBodyNode(n) for n in self.robot.trunk_bodies or (self.robot.trunk_body,)
                             if n not in merged]
        feet = [merged.get(leg.foot_body, (leg.foot_body, None)) for leg in self.robot.legs]
        self._feet = [self.skeleton.getBodyNode(body) for body, _ in feet]
        self._foot_points = tuple(tuple(float(v) for v in (leg.foot_point if pose is None else
                                                           (pose @ np.array([*leg.foot_point, 1.0]))[:3]))
                                  for leg, (_, pose) in zip(self.robot.legs, feet, strict=True))
        self._tau_max = np.array(self.robot.effort_limit, dtype=float)
        self._tau_min = -self._tau_max
        st.tau_max[:] = self._tau_max.tolist()
        st.tau_min[:] = self._tau_min.tolist()
        st.dof_of_joint[:] = self._idx.tolist()
        self._setup_actuator(actuator or {})
        self._joint_names = names
        self._shape_codes = self._collision_shape_codes()
        self._obj_codes: dict[Any, int] = {}
        self._setup_friction(terrain)

        self.slices = _slices()
        self.outputs = np.zeros(sum(n for n, _, _ in SIGNALS.values()))
        self._views = {k: self.outputs[s] for k, s in self.slices.items()}
        self._head = self.outputs[: self.slices["tau"].start]
        self._tau_view = self._views["tau"]
        self._slip_view = self._views["slip"]
        self._pick = operator.itemgetter(*self._idx.tolist())
        self._forces = np.ctypeslib.as_array(st.forces)
        self._push_force = np.ctypeslib.as_array(st.push_force)
        st.outputs = self.outputs.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        # Bound methods of the per-step DART calls (an attribute lookup on a pybind object costs as much as a call).
        skel = self.skeleton
        self._get_positions, self._get_velocities = skel.getPositions, skel.getVelocities
        self._set_forces, self._world_step = skel.setForces, self.world.step
        self._last_collision = self.world.getLastCollisionResult
        self._coms = tuple(bn.getCOM for bn in self._feet)
        # A foot whose point is its body's centre of mass (HUNTER's) is read as getCOM, else through its transform.
        self._at_com = tuple(np.array_equal(np.asarray(bn.getLocalCOM(), dtype=float), np.array(fp)) for bn, fp in
                             zip(self._feet, self._foot_points, strict=True))
        self._foot_com: list[float] = []
        st.foot_at_com[:] = [int(a) for a in self._at_com]
        st.foot_point[:] = [v for fp in self._foot_points for v in fp]
        # _contacts relies on every contact pairing one robot shape with one terrain shape.
        skel.disableSelfCollisionCheck()
        self._place(q0, base_xyz, yaw0, stance_height)
        self._setup_crop(crop_on)
        self.native, self.native_reason = False, "native=False"
        if native is not False:
            self._use_native(native)

    # ------------------------------------------------------------------ setup
    fall_height = property(lambda self: self._st.fall_height,
                           lambda self, v: setattr(self._st, "fall_height", float(v)),
                           doc="FELL when the trunk origin's world z is below this (m).")
    fall_angle = property(lambda self: self._st.fall_angle,
                          lambda self, v: setattr(self._st, "fall_angle", float(v)),
                          doc="FELL when |roll| or |pitch| exceeds this (rad).")
    fall_on_trunk_contact = property(lambda self: bool(self._st.fall_on_trunk_contact),
                                     lambda self, v: setattr(self._st, "fall_on_trunk_contact", int(bool(v))),
                                     doc="FELL when the trunk box touches the terrain.")
    _push_steps = property(lambda self: self._st.push_steps, lambda self, v: setattr(self._st, "push_steps", v))
    _diverged = property(lambda self: bool(self._st.diverged),
                         lambda self, v: setattr(self._st, "diverged", int(bool(v))))

    def _setup_actuator(self, a: dict[str, Any]) -> None:
        st = self._st
        unknown = set(a) - {"delay", "lag", "no_load_speed"}
        if unknown:
            raise ValueError(f"actuator: unknown field {sorted(unknown)[0]!r} (delay, lag, no_load_speed)")
        delay, lag, w0 = int(a.get("delay") or 0), float(a.get("lag") or 0.0), a.get("no_load_speed")
        if not 0 <= delay <= _cplant.ACT_MAX_DELAY:
            raise ValueError(f"actuator: delay must be 0..{_cplant.ACT_MAX_DELAY} plant steps, got {delay}")
        if not (math.isfinite(lag) and lag >= 0):
            raise ValueError(f"actuator: lag must be >= 0 s, got {lag}")
        speed = np.zeros(12) if w0 is None else np.resize(np.asarray(w0, dtype=float).reshape(-1), 12)
        if w0 is not None and (np.size(w0) not in (1, 3, 12) or not (np.isfinite(speed).all() and (speed > 0).all())):
            raise ValueError(f"actuator: no_load_speed must be 1, 3 or 12 values > 0 rad/s, got {w0!r}")
        st.act_on = int(delay > 0 or lag > 0 or w0 is not None)
        st.act_delay = delay
        st.act_alpha = 1.0 - math.exp(-self.time_step / lag) if lag > 0 else 1.0
        st.act_speed[:] = speed.tolist()
        self._act_cmd = np.ctypeslib.as_array(st.act_cmd)
        self._act_state = np.ctypeslib.as_array(st.act_state)
        self._act_ring = np.ctypeslib.as_array(st.act_ring).reshape(-1, 12)
        self._act_speed = speed.tolist()

    def _setup_joint_friction(self, mode: str, file_friction: dict[str, float]) -> None:
        """``joint_friction`` (:data:`JOINT_FRICTION`): the file's Coulomb friction of each joint (``file_friction``,
        by DOF name, as DART loaded it) into :attr:`coulomb_friction` (quadturn order); with ``off`` and ``torque``
        the skeleton has none (:func:`without_joint_friction`), and ``torque`` hands the file's values to
        :meth:`_joint_friction` (native.c's ``jf_*``)."""
        self.joint_friction = mode
        st = self._st
        self.coulomb_friction = np.array([file_friction[n] for n in self.robot.file_joint_names])
        self._jf_forces = np.ctypeslib.as_array(st.jf_forces)
        if mode == "torque":
            st.jf_on = 1
            st.jf_tau[:] = self.coulomb_friction.tolist()
            st.jf_width = FRICTION_WIDTH
            self._jf_pairs = tuple(zip(self._idx.tolist(), self.coulomb_friction.tolist(), strict=True))

    def _setup_contact_solver(self, spec: TerrainSpec, crop_on: bool) -> None:
        """The NSGS boxed-LCP solver (``spec.contact_solver``, the default), with DART's Dantzig as its fallback. DART
        warm-starts it from the previous step's contact impulses, which :meth:`save_state` cannot hold: every step
        drops them first (:meth:`_cold_start`), so that a step depends on the state alone."""
        self._st.lcp_reset = 0
        self._renewal: _cplant.Renewal | None = None
        if spec.contact_solver == "dantzig":
            return
        cs = self.world.getConstraintSolver()
        dantzig = cs.getBoxedLcpSolver()
        cs.setSecondaryBoxedLcpSolver(None)  # DART ignores a primary that is also the secondary
        nsgs = dart.constraint.NsgsFrictionSolver()
        options = nsgs.getOptions()
        options.tolerance = _contact.NSGS_TOLERANCE
        nsgs.setOptions(options)
        cs.setBoxedLcpSolver(nsgs)
        cs.setSecondaryBoxedLcpSolver(dantzig)
        self._lcp_group = cs.getCollisionGroup()
        sides = [[sn for b in range(skel.getNumBodyNodes())
                  for sn in skel.getBodyNode(b).getShapeNodes() if sn.hasCollisionAspect()]
                 for skel in (self.skeleton, self.terrain.skeleton)]
        # the robot's on a tie, and always with the cropped set (more boxes than robot shapes, some not built yet)
        self._lcp_frames = sides[0] if crop_on else min(sides, key=len)
        self._st.lcp_reset = 1
        try:  # DART's detector: the same renewal through its engine (native.py's Renewal)
            self._renewal = _cplant.Renewal(self)
        except _native.NativeUnavailable:
            self._renewal = None

    def _cold_start(self) -> None:
        """Drop DART's contact warm starts (native.c's too). DART seeds NSGS from the last step's impulses twice
        over: per constraint solver (forgotten when its collision group's content changes) and per pair of
        collision objects in the DART detector's persistent contact manifolds (forgotten with the object). Every
        contact pairs a robot shape with a terrain shape (one immobile terrain skeleton, no self-collision), so
        renewing one side of every pair suffices: each step every shape frame of the side with fewer (chosen once
        in :meth:`_setup_contact_solver`, the robot's on a tie: HUNTER's four feet and trunk unless the terrain
        has fewer than 5 shapes, e.g. bare ground) is taken out and put back, so that no contact of this step
        starts from an impulse of the last (the group's order is the same from the first step on). The codes'
        cache goes too: its keys would keep the old objects alive. Keeping any pair's manifold made a run depend
        on what ran before in the process (docs/background/fidelity.md, Friction and the contact solver).

        With DART's detector (the default) the frames stay in the group and keep their collision objects:
        :class:`~quadturn.plant.native.Renewal` does what their removal and re-adding does to the next step (ids,
        manifolds, the solver's warm-start cache) through DART's engine, the same bytes at a fraction of the cost;
        the other detectors take the frames out and put them back."""
        if self._renewal is not None:
            if self._st.lcp_stale:  # the group made new objects since (_rebuild, native.c's rebuild)
                self._renewal.refresh()
                self._st.lcp_stale = 0
            self._renewal.renew()
        else:
            self._obj_codes.clear()
            group = self._lcp_group
            for frame in self._lcp_frames:
                group.removeShapeFrame(frame)
            for frame in self._lcp_frames:
                group.addShapeFrame(frame)
        self._st.crop_rev ^= 1  # the frames' ids come back reversed (last in, first out: _setup_crop)
        self._st.crop_ids_rev ^= 1

    def _robot_frames(self) -> list:
        return [sn for b in range(self.skeleton.getNumBodyNodes())
                for sn in self.skeleton.getBodyNode(b).getShapeNodes() if sn.hasCollisionAspect()]

    def _crop_wanted(self, on: bool | None) -> bool:
        """Whether :meth:`_setup_crop` crops: ``on`` (None: the detector is in :data:`CROP_EXACT`), the terrain has
        more shape frames than the robot and every joint's reach is bounded."""
        if on is None:
            on = self.detector in CROP_EXACT
        return bool(on) and len(self.terrain.bump_nodes) + 1 > len(self._robot_frames()) and \
            reach(self.skeleton) is not None

    def _setup_crop(self, on: bool) -> None:
        """The cropped collision set (issue 34): the constraint solver's collision group holds, besides the ground
        and the robot, only the boxes whose footprint's bounding box overlaps the square of half side ``crop_half``
        (the robot's reach from its trunk origin, :func:`reach`, + :data:`CROP_PAD` + :data:`CROP_MARGIN`) around
        the point where :meth:`_crop` last chose them, chosen again when the trunk is more than
        :data:`CROP_MARGIN` away from it in x or y: every robot shape then lies within the square, so every box it
        can touch is in the group. Off (every box in the group) when the terrain has no more shape frames than the
        robot (nothing to gain; NSGS's renewal then takes the terrain's side) or a joint's reach is unbounded
        (:meth:`_crop_wanted`). A box's DART shape is made when it first enters the group (:meth:`Terrain.node
        <quadturn.plant.terrain.Terrain.node>`; native.c calls back for it): the group holds only the ground and the
        robot before the first choice, and the boxes far from every path are arrays only.

        With DART's detector, the same contacts in the same order as with every box: it visits the pairs by the ids its
        group gives the objects, and reuses a removed object's id last in, first out. Here every frame but the
        ground's leaves in descending id order, so that the ids come back ascending in the order of the uncropped
        group (ground, boxes by index, robot); NSGS's renewal reverses the robot's ids each step (``crop_rev``,
        part of the state), which :meth:`_rebuild` reproduces. ODE's detector meets the pairs in the order the
        frames were last added to its space (measured: NSGS's renewal puts the robot's back in the same order each
        step), so there the robot's frames always come back in their order (``crop_lifo`` 0), and a cropped run
        equals the uncropped one byte for byte with both solvers (tests/test_crop.py); FCL's and Bullet's broad
        phases give an order of their own (:data:`CROP_EXACT`)."""
        st = self._st
        st.crop_on = 0
        if not on:
            return
        nodes, robot, r = self.terrain.bump_nodes, self._robot_frames(), reach(self.skeleton)
        self._crop_grid, self._crop_robot = self.terrain.grid(), robot
        self._crop_group = self.world.getConstraintSolver().getCollisionGroup()
        n = len(nodes)
        self._c_crop = ((ctypes.c_long * n)(), (ctypes.c_long * n)(), (ctypes.c_ubyte * n)())
        st.crop_active, st.crop_new, st.crop_mark = (ctypes.cast(b, ctypes.POINTER(b._type_)) for b in self._c_crop)
        self._crop_active = np.ctypeslib.as_array(self._c_crop[0])
        st.crop_half = r + CROP_PAD + CROP_MARGIN
        st.crop_margin = CROP_MARGIN
        st.n_active = 0  # no box built yet: the ground and the robot, ids ascending (world.addSkeleton's order)
        st.crop_rev = st.crop_ids_rev = 0
        st.crop_lifo = int(self.detector == "dart")
        x, y = self._views["pos"][:2].tolist()
        st.crop_center[:] = (x, y)
        h = st.crop_half
        self._rebuild(self._crop_grid.query(x - h, y - h, x + h, y + h), 0)
        st.crop_on = 1

    def _crop(self) -> bool:
        """Choose the boxes in the collision group again when the trunk left the margin or the state was restored
        (native.c's ``crop``), and rebuild the group when they changed or after a restore. Returns whether it did:
        then the robot's collision objects are new, in the id order NSGS's renewal would have left."""
        st = self._st
        x, y = self._views["pos"][:2].tolist()
        cx, cy, m = st.crop_center[0], st.crop_center[1], st.crop_margin
        if abs(x - cx) <= m and abs(y - cy) <= m:
            return False
        st.crop_center[:] = (x, y)
        h = st.crop_half
        new = self._crop_grid.query(x - h, y - h, x + h, y + h)
        if not st.crop_force and new == self._crop_active[:st.n_active].tolist():
            return False
        self._rebuild(new, st.crop_rev ^ st.lcp_reset)
        return True

    def _rebuild(self, new: list[int], rev: int) -> None:
        """The group again: the robot's frames and the boxes leave in descending id order, the boxes ``new`` come
        back by index and then the robot's frames, their ids ascending (``rev`` 0) or descending (1, with DART's
        detector only: ``crop_lifo``, :meth:`_setup_crop`)."""
        st, group, nodes, robot = self._st, self._crop_group, self.terrain.bump_nodes, self._crop_robot
        for frame in (robot if st.crop_ids_rev else robot[::-1]):
            group.removeShapeFrame(frame)
        for i in self._crop_active[:st.n_active][::-1].tolist():
            group.removeShapeFrame(nodes[i])
        node = self.terrain.node
        for i in new:
            group.addShapeFrame(node(i))
        for frame in (robot[::-1] if rev and st.crop_lifo else robot):
            group.addShapeFrame(frame)
        self._crop_active[:len(new)] = new
        st.n_active = len(new)
        st.crop_rev = st.crop_ids_rev = rev
        st.crop_force = 0
        self._obj_codes.clear()
        st.lcp_stale = 1  # the robot's frames have new collision objects

    @property
    def collision_boxes(self) -> list[int]:
        """The terrain boxes (indices into ``terrain.boxes()``) in the collision group for the next step's
        contacts as last chosen (every box when the cropped set is off)."""
        if not self._st.crop_on:
            return list(range(len(self.terrain.bump_nodes)))
        return self._crop_active[:self._st.n_active].tolist()

    @property
    def contact_solver(self) -> str:
        """The boxed-LCP solver of the contacts: ``"nsgs"`` (quadturn's default) or ``"dantzig"`` (DART's)."""
        return "nsgs" if self._st.lcp_reset else "dantzig"

    def _setup_friction(self, spec: TerrainSpec) -> None:
        """The static/dynamic friction (``spec.friction_static``; by default the paper's 0.9 / 0.6): the terrain's
        shapes hold the static coefficient (:class:`~quadturn.plant.terrain.Terrain`), the trunk's the dynamic one,
        and each foot's the one :meth:`_slip` chose for its next step, so that DART's ``min`` of the pair gives every
        foot contact its own."""
        st = self._st
        self._fric_mu = np.ctypeslib.as_array(st.fric_mu)
        self._fric_applied = np.ctypeslib.as_array(st.fric_applied)
        self._slip_speed = np.ctypeslib.as_array(st.slip)
        self._foot_dynamics = [[sn.getDynamicsAspect() for sn in bn.getShapeNodes() if sn.hasDynamicsAspect()]
                               for bn in self._feet]
        self._slip_speed[:] = 0.0
        st.foot_radius = self.robot.foot_radius
        self._world_frame = dart.dynamics.Frame.World()
        self._com_velocities = tuple(bn.getCOMLinearVelocity for bn in self._feet)
        self._angular_velocities = tuple(bn.getAngularVelocity for bn in self._feet)
        if spec.friction_static is None:
            return
        mu_d = spec.friction
        st.fric_on = 1
        st.mu_static, st.mu_dynamic = spec.friction_static, mu_d
        st.stick_speed2 = _contact.STICK_SPEED * _contact.STICK_SPEED
        for sn in self._trunk.getShapeNodes():
            if sn.hasCollisionAspect():
                sn.getDynamicsAspect().setFrictionCoeff(mu_d)
        for aspects in self._foot_dynamics:
            for a in aspects:
                a.setFrictionCoeff(mu_d)
        self._fric_mu[:] = mu_d
        self._fric_applied[:] = mu_d

    @property
    def static_friction(self) -> bool:
        """Whether the static/dynamic friction is on (``terrain.friction_static``)."""
        return bool(self._st.fric_on)

    @property
    def foot_friction(self) -> np.ndarray:
        """Static/dynamic friction: the coefficient each foot's next step uses (a view, LF, RF, LH, RH)."""
        return self._fric_mu

    @property
    def foot_slip(self) -> np.ndarray:
        """Each foot's tangential speed after the last step (m/s) at its first contact's point, or without a contact
        at its sphere's lowest point (what the static/dynamic switch judges; the ``slip`` signal is 0 there)."""
        return self._slip_speed

    @property
    def actuated(self) -> bool:
        """Whether an actuator model sits between the command and the applied torque."""
        return bool(self._st.act_on)

    def _use_native(self, required: bool | None) -> None:
        try:
            reason = native_self_test()
            if reason is None and self._st.fric_on:
                reason = native_friction_self_test()
            if reason is None and self._st.lcp_reset:
                reason = native_nsgs_self_test()
            if reason is not None:
                raise _native.NativeUnavailable(reason)
            _cplant.bind(self, self._st)
        except _native.NativeUnavailable as e:
            self.native_reason = str(e)
            if required:
                raise
            warnings.warn(f"plant: stepping in Python (about 2x slower): {e}", RuntimeWarning, stacklevel=3)
            return
        lib = _cplant.library()
        self._c_ref = ctypes.byref(self._st)
        self._c_step = lib.qt_plant_step
        self._c_set_tau = lib.qt_plant_set_tau
        self.native, self.native_reason = True, ""

    def c_plant(self) -> tuple[ctypes.PyDLL, ctypes.c_void_p]:
        """(library, pointer to this plant's ``qt_plant``) for C callers such as the master's algorithm."""
        if not self.native:
            raise _native.NativeUnavailable(self.native_reason)
        return _cplant.library(), ctypes.cast(ctypes.pointer(self._st), ctypes.c_void_p)

    def _collision_shape_codes(self) -> dict[str, int]:
        codes: dict[str, int] = {}
        for i, bn in enumerate(self._feet):
            for sn in bn.getShapeNodes():
                if sn.hasCollisionAspect():
                    sn.getDynamicsAspect().setFrictionCoeff(_contact.ROBOT_FRICTION)
                    codes[sn.getName()] = i
        for bn in self._trunk_group:
            for sn in bn.getShapeNodes():
                if sn.hasCollisionAspect():
                    sn.getDynamicsAspect().setFrictionCoeff(_contact.ROBOT_FRICTION)
                    codes[sn.getName()] = 4
        return codes

    def default_q0(self, stance_height: float = DEFAULT_STANCE_HEIGHT) -> np.ndarray:
        """The standing crouch: feet ``stance_height`` straight below the hip pitch joints, knees as the robot's."""
        return self.robot.nominal_q(stance_height)

    def _place(self, q0, base_xyz, yaw0: float, stance_height: float) -> None:
        q = self.default_q0(stance_height) if q0 is None else np.asarray(q0, dtype=float).reshape(-1)
        if q.shape != (12,) or not np.isfinite(q).all():
            raise ValueError(f"q0: expected 12 finite joint angles, got {q0!r}")
        lo, hi = np.array(self.robot.joint_lower), np.array(self.robot.joint_upper)
        bad = np.flatnonzero((q < lo - 1e-12) | (q > hi + 1e-12))
        if bad.size:
            raise ValueError(f"q0: {self._joint_names[bad[0]]} = {q[bad[0]]} outside [{lo[bad[0]]}, {hi[bad[0]]}]")
        pos = np.zeros(18)
        pos[0:3] = rotvec_from_rpy(0.0, 0.0, float(yaw0))
        pos[self._idx] = q
        if base_xyz is None:
            self.skeleton.setPositions(pos)
            r = self.robot.foot_radius
            z = 0.0
            for bn, fp in zip(self._feet, self._foot_points, strict=True):
                x, y, fz = bn.getWorldTransform().multiply(np.array(fp, dtype=float))
                z = max(z, self.terrain.height_at(x, y) + r - fz)
            pos[3:6] = (0.0, 0.0, z)
        else:
            b = np.asarray(base_xyz, dtype=float).reshape(-1)
            if b.shape != (3,) or not np.isfinite(b).all():
                raise ValueError(f"base_xyz: expected 3 finite numbers, got {base_xyz!r}")
            pos[3:6] = b
        self.skeleton.setPositions(pos)
        self.skeleton.setVelocities(np.zeros(18))
        self.world.setTime(0.0)
        self._forces[:] = 0.0
        self._refresh(contacts=False)

    # ------------------------------------------------------------------ hot path
    @property
    def time(self) -> float:
        """Simulated time (s)."""
        return self.world.getTime()

    def set_input(self, name: str, value) -> None:
        """Set an input (only ``"tau"``: 12 torques, saturated at the effort limits, held until set again).

        Raises ValueError on a wrong name or size, or on a NaN/inf entry (naming the joint).
        """
        if name != "tau":
            raise ValueError(f"unknown input {name!r} (inputs: {', '.join(INPUTS)})")
        tau = np.asarray(value, dtype=float)
        if tau.shape != (12,):
            raise ValueError(f"tau: expected 12 values, got shape {tau.shape}")
        self.set_tau(tau)

    def set_tau(self, tau: np.ndarray) -> None:
        """:meth:`set_input` ``("tau", tau)`` for a float64 array of 12 values (not checked: the master's hot path).

        Raises ValueError on a NaN/inf entry, like :meth:`set_input`.
        """
        if self.native:  # native.c checks, saturates and stores
            if tau.dtype != np.float64 or not tau.flags.c_contiguous:
                tau = np.ascontiguousarray(tau, dtype=np.float64)
            code = self._c_set_tau(self._c_ref, tau.ctypes.data_as(ctypes.POINTER(ctypes.c_double)))
            if code:
                raise self._refused(tau, -code - 1)
            return
        if not math.isfinite(sum(tau.tolist())) and not np.isfinite(tau).all():  # the sum is the cheap test
            raise self._refused(tau, int(np.flatnonzero(~np.isfinite(tau))[0]))
        if self._st.act_on:
            np.minimum(tau, self._tau_max, out=self._act_cmd)
            np.maximum(self._act_cmd, self._tau_min, out=self._act_cmd)
            return
        view = self._tau_view
        np.minimum(tau, self._tau_max, out=view)
        np.maximum(view, self._tau_min, out=view)
        self._forces[self._idx] = view

    def _refused(self, tau: np.ndarray, i: int) -> ValueError:
        return ValueError(f"tau: non-finite torque {tau[i]} for joint {self._joint_names[i]}")

    def activate_contact_parameters(self) -> None:
        """Make this plant's contact parameters DART's process-wide ones again if another plant changed them."""
        if _contact._active is not self._cparams:
            _contact.set_contact_parameters(self._cparams)

    def push(self, force_xyz_world, duration: float) -> None:
        """Apply a world-frame force (N) at the trunk origin for ``duration`` s (whole steps, at least one)."""
        f = np.asarray(force_xyz_world, dtype=float).reshape(-1)
        if f.shape != (3,) or not np.isfinite(f).all():
            raise ValueError(f"push: expected 3 finite force components, got {force_xyz_world!r}")
        if not (math.isfinite(duration) and duration >= 0):
            raise ValueError(f"push: duration must be >= 0 s, got {duration!r}")
        self._push_force[:] = f
        self._push_steps = max(1, int(round(duration / self.time_step))) if duration > 0 else 0

    def step(self) -> PlantStatus:
        """Advance one time step with the held torques, refresh :attr:`outputs`, return the status. Never raises
        for a fall or a non-finite state."""
        if self.native:
            self.activate_contact_parameters()
            return _STATUS[self._c_step(self._c_ref)]
        return self.python_step()

    def python_step(self) -> PlantStatus:
        """:meth:`step` in Python: the reference that ``native.c`` reproduces bit for bit."""
        if self._diverged:
            return PlantStatus.DIVERGED
        self.activate_contact_parameters()
        if self._st.act_on:
            self._actuate()
        if self._st.fric_on:
            self._apply_friction()
        self._set_forces(self._joint_friction() if self._st.jf_on else self._forces)
        if self._push_steps:
            self._trunk.setExtForce(self._push_force)
            self._push_steps -= 1
        if not (self._st.crop_on and self._crop()) and self._st.lcp_reset:
            self._cold_start()
        self._world_step()
        return self._refresh()

    def _actuate(self) -> None:
        """The applied torques from the held command (native.c's ``actuate``): dead time, lag, speed line."""
        st = self._st
        cmd = self._act_cmd
        if st.act_delay:
            self._act_ring[st.act_pos] = cmd
            st.act_pos = (st.act_pos + 1) % (st.act_delay + 1)
            cmd = self._act_ring[st.act_pos]
        alpha, state, tau_max = st.act_alpha, self._act_state, self._tau_max
        dq = self._views["dq"].tolist()
        out = []
        for i, (c, x, w0, w) in enumerate(zip(cmd.tolist(), state.tolist(), self._act_speed, dq, strict=True)):
            s = x + alpha * (c - x) if alpha < 1.0 else c
            state[i] = s
            if w0 > 0.0 and s * w > 0.0:
                lim = float(tau_max[i]) * (1.0 - abs(w) / w0)
                if lim < 0.0:
                    lim = 0.0
                if s > lim:
                    s = lim
                elif s < -lim:
                    s = -lim
            out.append(s)
        self._tau_view[:] = out
        self._forces[self._idx] = out

    def _joint_friction(self) -> np.ndarray:
        """The forces DART gets with ``joint_friction: torque`` (native.c's ``jf_forces``): the held ones, each
        joint's less tau_c tanh(dq / w_s), dq of the last step."""
        out, tanh, width = self._jf_forces, math.tanh, self._st.jf_width
        out[:] = self._forces
        forces = self._forces.tolist()
        for (d, tau_c), v in zip(self._jf_pairs, self._views["dq"].tolist(), strict=True):
            out[d] = forces[d] - tau_c * tanh(v / width)
        return out

    def _apply_friction(self) -> None:
        """Give each foot's shapes the coefficient of its next step when it changed (native.c's
        ``apply_friction``; it calls BodyNode::setFrictionCoeff, which sets the same aspects)."""
        mu, applied = self._fric_mu, self._fric_applied
        for b, aspects in enumerate(self._foot_dynamics):
            m = float(mu[b])
            if m != applied[b]:
                for a in aspects:
                    a.setFrictionCoeff(m)
                applied[b] = m

    def _slip(self) -> None:
        """Per foot, the tangential speed of its first contact's point (the foot body's COM velocity plus
        omega x (point - COM), less its part along the contact normal), into ``slip`` (0 where ``contact`` is 0), and
        with the static/dynamic friction on, the coefficient of its next step: static below
        :data:`~quadturn.plant.contact.STICK_SPEED`, dynamic above it. A foot without a contact is judged by its
        sphere's lowest point (normal +z), so that a foot that the solver lifts for a step, or that lands at rest,
        keeps sticking (native.c's ``slip``; needs the refreshed foot_pos)."""
        codes = self._obj_codes
        first: list[Any] = [None] * 4
        for c in self._last_collision().getContacts():
            b = codes.get(c.collisionObject2)
            if b is None:
                b = codes[c.collisionObject2] = self._code_of(c.collisionObject2)
            if b == 5:
                b = codes.get(c.collisionObject1)
                if b is None:
                    b = codes[c.collisionObject1] = self._code_of(c.collisionObject1)
            if b < 4 and first[b] is None:
                first[b] = c
        st, wf, view = self._st, self._world_frame, self._slip_view
        com, foot = self._foot_com, self._views["foot_pos"].tolist()
        touching = self._views["contact"].tolist()
        for b, c in enumerate(first):
            if c is None:
                px, py, pz = foot[3 * b], foot[3 * b + 1], foot[3 * b + 2] - st.foot_radius
                nx, ny, nz = 0.0, 0.0, 1.0
            else:
                px, py, pz = c.point.tolist()
                nx, ny, nz = c.normal.tolist()
            vx, vy, vz = self._com_velocities[b](wf, wf).tolist()
            wx, wy, wz = self._angular_velocities[b](wf, wf).tolist()
            rx, ry, rz = px - com[3 * b], py - com[3 * b + 1], pz - com[3 * b + 2]
            ux, uy, uz = vx + (wy * rz - wz * ry), vy + (wz * rx - wx * rz), vz + (wx * ry - wy * rx)
            un = ux * nx + uy * ny + uz * nz
            tx, ty, tz = ux - un * nx, uy - un * ny, uz - un * nz
            s2 = tx * tx + ty * ty + tz * tz
            speed = math.sqrt(s2)
            st.slip[b] = speed
            view[b] = speed if touching[b] > 0.0 else 0.0
            if st.fric_on:
                st.fric_mu[b] = st.mu_static if s2 < st.stick_speed2 else st.mu_dynamic

    def _refresh(self, contacts: bool = True) -> PlantStatus:
        pl = self._get_positions().tolist()
        vl = self._get_velocities().tolist()
        if not math.isfinite(sum(pl) + sum(vl)):
            self._diverged = True
            self.outputs[: self.slices["tau"].start] = math.nan
            self._slip_view[:] = math.nan
            return PlantStatus.DIVERGED
        roll, pitch, yaw = rpy_from_rotvec(pl[0], pl[1], pl[2])
        dr, dp, dy = rpy_rates(pitch, yaw, vl[0], vl[1], vl[2])
        if contacts:
            forces, trunk_hit = self._contacts()
        else:
            forces, trunk_hit = _NO_CONTACT, False
        c0, c1, c2, c3 = self._coms
        pick = self._pick
        coms = self._foot_com = c0().tolist() + c1().tolist() + c2().tolist() + c3().tolist()
        # One write for every signal but tau (the layout of SIGNALS makes them contiguous).
        self._head[:] = ((pl[3], pl[4], pl[5], roll, pitch, yaw, dr, dp, dy, vl[3], vl[4], vl[5], vl[0], vl[1], vl[2])
                         + pick(pl) + pick(vl) + forces + tuple(coms if all(self._at_com) else self._feet_at(coms)))
        if contacts:
            self._slip()
        if (pl[5] < self.fall_height or abs(roll) > self.fall_angle or abs(pitch) > self.fall_angle
                or (trunk_hit and self.fall_on_trunk_contact)):
            return PlantStatus.FELL
        return PlantStatus.OK

    def _feet_at(self, coms: list[float]) -> list[float]:
        """The feet's points in the world (native.c's, operation for operation): R p + t of the foot body's world
        transform, or its centre of mass where the point is that."""
        out = []
        for b, (bn, (px, py, pz)) in enumerate(zip(self._feet, self._foot_points, strict=True)):
            if self._at_com[b]:
                out += coms[3 * b: 3 * b + 3]
                continue
            m = bn.getWorldTransform().matrix().tolist()
            out += [m[i][0] * px + m[i][1] * py + m[i][2] * pz + m[i][3] for i in range(3)]
        return out

    def _contacts(self) -> tuple[tuple[float, ...], bool]:
        """(f_n[4], f_t[4], contact[4]) from the last collision result, and whether the trunk touched the terrain.

        A contact's ``force`` is in world coordinates and acts on collisionObject1's body, so it is negated when the
        foot is object 2; its normal component ``force . normal`` is the same for either body (>= 0). Every contact
        pairs one robot shape with one terrain shape (self-collision is off and the world holds only the two
        skeletons), so object 2 is read first: when it is a foot, object 1 is the terrain and need not be read.
        """
        codes = self._obj_codes

        def code(obj) -> int:
            b = codes.get(obj)
            if b is None:
                b = codes[obj] = self._code_of(obj)
            return b

        acc = [0.0] * 16  # per foot: force on the foot (x, y, z, world) and the normal force
        trunk = False
        for c in self._last_collision().getContacts():
            b, sign = code(c.collisionObject2), -1.0  # a + (-1.0 f) is a - f, bit for bit
            if b == 5:
                b, sign = code(c.collisionObject1), 1.0
            if b == 4:
                trunk = True
            elif b < 4:
                fx, fy, fz = c.force.tolist()
                nx, ny, nz = c.normal.tolist()
                j = 4 * b
                acc[j] += sign * fx
                acc[j + 1] += sign * fy
                acc[j + 2] += sign * fz
                acc[j + 3] += fx * nx + fy * ny + fz * nz
        x0, y0, z0, n0, x1, y1, z1, n1, x2, y2, z2, n2, x3, y3, z3, n3 = acc
        t0 = x0 * x0 + y0 * y0 + z0 * z0 - n0 * n0
        t1 = x1 * x1 + y1 * y1 + z1 * z1 - n1 * n1
        t2 = x2 * x2 + y2 * y2 + z2 * z2 - n2 * n2
        t3 = x3 * x3 + y3 * y3 + z3 * z3 - n3 * n3
        sqrt = math.sqrt
        return ((n0, n1, n2, n3,
                 sqrt(t0) if t0 > 0.0 else 0.0, sqrt(t1) if t1 > 0.0 else 0.0,
                 sqrt(t2) if t2 > 0.0 else 0.0, sqrt(t3) if t3 > 0.0 else 0.0,
                 1.0 if n0 > 0.0 else 0.0, 1.0 if n1 > 0.0 else 0.0,
                 1.0 if n2 > 0.0 else 0.0, 1.0 if n3 > 0.0 else 0.0), trunk)

    def _code_of(self, obj) -> int:
        return self._shape_codes.get(obj.getShapeFrame().getName(), 5)

    # ------------------------------------------------------------------ state
    def read(self, name: str) -> np.ndarray:
        """A view of one signal in :attr:`outputs` (no copy)."""
        return self._views[name]

    def save_state(self) -> PlantState:
        """Snapshot everything that determines the future: positions, velocities, time, held torques, pending push,
        outputs and the divergence latch."""
        return PlantState(self.skeleton.getPositions().copy(), self.skeleton.getVelocities().copy(),
                          self.world.getTime(), self._forces.copy(), self._push_force.copy(), self._push_steps,
                          self.outputs.copy(), self._diverged,
                          (self._act_cmd.copy(), self._act_state.copy(), self._act_ring.copy(), self._st.act_pos)
                          if self._st.act_on else None,
                          (self._fric_mu.copy(), self._slip_speed.copy()) if self._st.fric_on else None,
                          self._st.crop_rev)

    def restore_state(self, s: PlantState) -> None:
        """Return exactly to a :meth:`save_state` snapshot of this plant."""
        if not isinstance(s, PlantState):
            raise ValueError(f"restore_state: expected a PlantState, got {type(s).__name__}")
        self.skeleton.setPositions(s.positions)
        self.skeleton.setVelocities(s.velocities)
        self.world.setTime(s.time)
        self._forces[:] = s.forces
        self._push_force[:] = s.push_force
        self._push_steps = s.push_steps
        self.outputs[:] = s.outputs
        self._diverged = s.diverged
        if s.actuator is not None:
            self._act_cmd[:], self._act_state[:], self._act_ring[:] = s.actuator[:3]
            self._st.act_pos = s.actuator[3]
        if s.friction is not None:
            self._fric_mu[:], self._slip_speed[:] = s.friction
        st = self._st
        if st.crop_on:  # the group is rebuilt at the next step, in the order the state's history left
            st.crop_center[:] = (math.nan, math.nan)
            st.crop_force = 1
            st.crop_rev = s.crop_rev
        elif st.lcp_reset and st.crop_ids_rev != s.crop_rev:  # one renewal more puts the ids in the state's order
            self._cold_start()
            st.n_cache = 0


def reach(skeleton) -> float | None:
    """A bound (m) on how far any collision shape of ``skeleton`` can be from its floating base's position (the
    ``pos`` signal), whatever its joint angles: along each chain, the lengths of the joints' offsets from the parent
    and child bodies add up, and each shape adds its offset and its bounding box's farthest corner. None when the
    skeleton has a joint other than revolute or weld below its free root, or a root with a parent offset."""
    root = skeleton.getRootBodyNode()
    joint = root.getParentJoint()
    if not np.array_equal(np.asarray(joint.getTransformFromParentBodyNode().matrix()), np.eye(4)):
        return None
    origin = {root.getName(): float(np.linalg.norm(joint.getTransformFromChildBodyNode().translation()))}
    out = 0.0
    for i in range(skeleton.getNumBodyNodes()):
        bn = skeleton.getBodyNode(i)
        if bn is not root:
            joint = bn.getParentJoint()
            if joint.getType() not in ("RevoluteJoint", "WeldJoint"):
                return None
            origin[bn.getName()] = (origin[bn.getParentBodyNode().getName()]
                                    + float(np.linalg.norm(joint.getTransformFromParentBodyNode().translation()))
                                    + float(np.linalg.norm(joint.getTransformFromChildBodyNode().translation())))
        for sn in bn.getShapeNodes():
            if sn.hasCollisionAspect():
                box = sn.getShape().getBoundingBox()
                corner = np.maximum(np.abs(np.asarray(box.getMin())), np.abs(np.asarray(box.getMax())))
                out = max(out, origin[bn.getName()] + float(np.linalg.norm(sn.getRelativeTransform().translation()))
                          + float(np.linalg.norm(corner)))
    return out


def robot_skeleton(robot: RobotDescription) -> Any:
    """The robot's DART skeleton from its URDF, each leg joint turned onto quadturn's convention (q = sign q_file +
    offset): its axis flipped where the sign is -1 and its parent-side frame turned by -offset about the axis, so the
    bodies move as the file's do; the position limits follow."""
    skeleton = parse_skeleton(Path(robot.urdf_path), robot.packages)
    if skeleton is None or skeleton.getNumDofs() != 18:
        raise RuntimeError(f"{robot.urdf_path}: expected a floating base with 12 joints")
    for leg in robot.legs:
        for k, (name, sign, offset) in enumerate(zip(leg.joints, leg.signs, leg.offsets, strict=True)):
            if sign == 1.0 and offset == 0.0:
                continue
            joint = skeleton.getJoint(name)
            axis = np.asarray(joint.getAxis(), dtype=float) * sign
            joint.setAxis(axis)
            if offset:
                t = joint.getTransformFromParentBodyNode()
                turn = dart.math.Isometry3()
                turn.set_rotation(dart.math.expMapRot(-offset * axis))
                joint.setTransformFromParentBodyNode(t.multiply(turn))
            i = 3 * robot.legs.index(leg) + k
            joint.setPositionLowerLimit(0, robot.joint_lower[i])
            joint.setPositionUpperLimit(0, robot.joint_upper[i])
    return skeleton


def without_joint_friction(skeleton, robot: RobotDescription) -> Any:
    """``skeleton`` (``robot``'s) with every DOF's Coulomb friction 0: DART's clone of it once they are set to 0
    (without the warnings for the file's massless links that the clone repeats). DART 6.20 keeps
    building a JointCoulombFrictionConstraint every step (its rows in the step's LCP, solved even without contact)
    for each joint its URDF loader gave a friction, after ``setCoulombFriction(0)`` and although the DOF reads back
    0 (its ``Joint::hasCoulombFriction`` reads a count the loaded joint keeps; go1: 12, about 25 µs a step under
    Dantzig, docs/tutorials/own-robot.md); a clone of such a joint builds none, as a joint loaded with 0."""
    for d in range(skeleton.getNumDofs()):
        skeleton.getDof(d).setCoulombFriction(0.0)
    with massless_quiet(Path(robot.urdf_path)):
        return skeleton.clone()


def keep_collision(skeleton, robot: RobotDescription, collision: str) -> None:
    """Keep of the robot's collision shapes what ``collision`` says (:data:`COLLISION`; the plant's and the
    replay's one rule): ``"all"`` every one; ``"feet_and_trunk"`` the foot bodies' and the trunk's; ``"primitives"``
    none of the file's but a sphere of the foot radius at each foot point and the trunk box. Visual shapes stay (the
    plant drops them after: :func:`drop_visual`)."""
    if collision == "all":
        return
    primitives = collision == "primitives"
    keep = set() if primitives else {leg.foot_body for leg in robot.legs} | set(robot.trunk_bodies)
    for i in range(skeleton.getNumBodyNodes()):
        bn = skeleton.getBodyNode(i)
        if bn.getName() not in keep:
            for sn in bn.getShapeNodes():
                if sn.hasCollisionAspect():
                    sn.removeCollisionAspect()
    if not primitives:
        return
    shapes = [(leg.foot_body, dart.dynamics.SphereShape(robot.foot_radius), leg.foot_point) for leg in robot.legs]
    shapes.append((robot.trunk_body, dart.dynamics.BoxShape(np.array(robot.trunk_size)), robot.trunk_centre))
    for body, shape, at in shapes:
        sn = skeleton.getBodyNode(body).createShapeNode(shape)
        sn.setRelativeTranslation(np.array(at, dtype=float))
        sn.createCollisionAspect()
        sn.createDynamicsAspect()


def _combined(a, b, pose: np.ndarray):
    """The inertia of rigid bodies ``a`` and ``b`` (``b``'s frame at ``pose`` in ``a``'s) as one, in ``a``'s frame:
    the masses added, the centre of mass their mean, each moment of inertia moved to it by the parallel-axis
    theorem. Built from mass, centre and a symmetric moment, as DART's checks want it exactly (the sum of DART's
    spatial tensors carries 1e-17 rounding where its structure needs exact zeros, and DART warns)."""
    rot = pose[:3, :3]
    ma, mb = a.getMass(), b.getMass()
    ca = np.asarray(a.getLocalCOM(), dtype=float)
    cb = rot @ np.asarray(b.getLocalCOM(), dtype=float) + pose[:3, 3]
    m = ma + mb
    c = (ma * ca + mb * cb) / m

    def shifted(mass, moment, d):
        return moment + mass * (d @ d * np.eye(3) - np.outer(d, d))

    moment = (shifted(ma, np.asarray(a.getMoment(), dtype=float), ca - c)
              + shifted(mb, rot @ np.asarray(b.getMoment(), dtype=float) @ rot.T, cb - c))
    return dart.dynamics.Inertia(m, c, (moment + moment.T) / 2)


def _shape_node_parts(sn) -> tuple:
    """What a copy of shape node ``sn`` needs (:func:`_add_shape_node`): its shape, visual colour (None: no visual
    aspect), whether it collides, and its dynamics (friction, restitution; None: no dynamics aspect)."""
    dyn = sn.getDynamicsAspect() if sn.hasDynamicsAspect() else None
    return (sn.getShape(), np.array(sn.getVisualAspect().getRGBA()) if sn.hasVisualAspect() else None,
            sn.hasCollisionAspect(), None if dyn is None else (dyn.getFrictionCoeff(), dyn.getRestitutionCoeff()))


def _add_shape_node(body, parts: tuple, pose, name: str | None = None):
    """A shape node of :func:`_shape_node_parts` ``parts`` on ``body`` at ``pose`` (an Isometry3 in ``body``'s
    frame), named ``name`` (None: DART's next name)."""
    shape, rgba, collides, dynamics = parts
    sn = body.createShapeNode(shape) if name is None else body.createShapeNode(shape, name)
    sn.setRelativeTransform(pose)
    if rgba is not None:
        sn.createVisualAspect().setRGBA(rgba)
    if collides:
        sn.createCollisionAspect()
    if dynamics is not None:
        d = sn.createDynamicsAspect()
        d.setFrictionCoeff(dynamics[0])
        d.setRestitutionCoeff(dynamics[1])
    return sn


def drop_visual(skeleton) -> int:
    """Remove from ``skeleton`` every shape node without a collision aspect: the file's visual shapes, and those
    whose collision :func:`keep_collision` took away. The plant is physics only (the replay draws the robot from
    its own skeleton of the file: :func:`quadturn.replay.robot_shapes`), and DART updates every shape node of a
    body that moves (go1 with ``primitives``: 82 shape nodes, 5 colliding). DART removes a body's shape nodes all
    at once only, so a body with one to drop has its colliding ones made again (:func:`_add_shape_node`), in their
    order, with their names, poses and aspects; the mass and inertia come from the file's ``<inertial>``, not from
    shapes. dartpy 6.20's ``removeAllShapeNodes`` removes about half of them per call (so it is called until none
    is left), and a Python handle on a removed node crashes when it is freed: none is held past the removal.
    Returns the number removed."""
    removed = 0
    for i in range(skeleton.getNumBodyNodes()):
        bn = skeleton.getBodyNode(i)
        n = bn.getNumShapeNodes()
        keep = [(_shape_node_parts(sn), dart.math.Isometry3(np.array(sn.getRelativeTransform().matrix(), dtype=float)),
                 sn.getName()) for sn in bn.getShapeNodes() if sn.hasCollisionAspect()]
        if len(keep) == n:
            continue
        removed += n - len(keep)
        while bn.getNumShapeNodes():
            bn.removeAllShapeNodes()
        for parts, pose, name in keep:
            _add_shape_node(bn, parts, pose, name)
    return removed


def merge_welded(skeleton) -> dict[str, tuple[str, np.ndarray]]:
    """Merge every body welded to another into that one (deepest first), as one rigid body: the inertias
    combined in the surviving body's frame (:func:`_combined`), the shape nodes and the moving
    children carried over with their transforms composed. The skeleton's degrees of freedom, mass and motion are the
    same; DART steps fewer bodies (ANYmal C's file: 78 -> 13). Returns each merged body's name -> (the body it is in
    now, its pose in that body's frame)."""
    into: dict[str, tuple[str, np.ndarray]] = {}
    names = [skeleton.getBodyNode(i).getName() for i in range(skeleton.getNumBodyNodes())]
    for name in reversed(names):  # DART numbers a parent before its children
        bn = skeleton.getBodyNode(name)
        parent = bn.getParentBodyNode()
        if parent is None or bn.getParentJoint().getType() != "WeldJoint":
            continue
        weld = bn.getParentJoint()
        rel = weld.getTransformFromParentBodyNode().multiply(weld.getTransformFromChildBodyNode().inverse())
        if bn.getMass() > 0.0:  # a massless frame adds nothing
            parent.setInertia(_combined(parent.getInertia(), bn.getInertia(), np.asarray(rel.matrix(), dtype=float)))
        for sn in bn.getShapeNodes():
            _add_shape_node(parent, _shape_node_parts(sn), rel.multiply(sn.getRelativeTransform()))
        for k in reversed(range(bn.getNumChildBodyNodes())):
            child = bn.getChildBodyNode(k)
            joint = child.getParentJoint()
            joint.setTransformFromParentBodyNode(rel.multiply(joint.getTransformFromParentBodyNode()))
            child.moveTo(parent)
        m = np.asarray(rel.matrix(), dtype=float)
        for merged, (body, pose) in list(into.items()):
            if body == name:
                into[merged] = (parent.getName(), m @ pose)
        into[name] = (parent.getName(), m)
        bn.remove()
    return into


@functools.cache
def native_self_test() -> str | None:
    """None when ``native.c`` reproduces :meth:`Plant.python_step` bit for bit here, else the reason (once per
    process, and a pass once per :func:`self_test_key`). Its output layout must be that of :data:`SIGNALS`; then a
    robot is dropped from 12 cm onto flat ground (the default terrain: Dantzig, one coefficient 0.6) under
    sinusoidal torques, pushed sideways from step 300 to 350, until it has collapsed onto its trunk
    (:data:`_SELF_TEST_STEPS` = 600 steps), every output and status compared, each foot's slip speed too."""
    return _self_test_once(TerrainSpec.flat())


@functools.cache
def native_friction_self_test() -> str | None:
    """:func:`native_self_test` with the static/dynamic friction on (0.9 / 0.6): the feet stick and slide, and
    each foot's coefficient must match too."""
    return _self_test_once(TerrainSpec.flat(friction_static=_contact.FRICTION_STATIC))


@functools.cache
def native_nsgs_self_test() -> str | None:
    """:func:`native_self_test` with the NSGS contact solver (``terrain.contact_solver``) and the
    static/dynamic friction (0.9 / 0.6), the two options together."""
    return _self_test_once(TerrainSpec.flat(contact_solver="nsgs", friction_static=_contact.FRICTION_STATIC))


def self_test_key(terrain: TerrainSpec) -> str:
    """What a self-test's verdict depends on, hashed: the terrain it drops the robot on, the sources of the plant
    (``native.c`` and its Python reference), the master, the robot description (:func:`package_fingerprint`) and
    the build flags (``quadturn/native.py``), the bytes of the built library (so whichever compiler made it), the
    compiler on PATH, dartpy's and numpy's versions and binaries (path, size, mtime), Python's version and the
    machine. Raises :class:`~quadturn.native.NativeUnavailable` when the library cannot be built."""
    loaded = Path(_cplant.library()._name)  # the file ctypes loaded (CDLL keeps its path)
    cc = shutil.which(os.environ.get("CC", "gcc"))
    binaries = [Path(dart.__file__), Path(np._core._multiarray_umath.__file__), *([Path(cc)] if cc else [])]
    libs = Path(dart.__file__).parent / "dartpy.libs"
    binaries += sorted(libs.iterdir()) if libs.is_dir() else []
    stats = [(str(b), b.stat().st_size, b.stat().st_mtime_ns) for b in binaries]
    material = {"terrain": terrain.to_dict(), "package": package_fingerprint(),
                "flags": hashlib.sha256(Path(_native.__file__).read_bytes()).hexdigest(),
                "library": hashlib.sha256(loaded.read_bytes()).hexdigest(),
                "dartpy": getattr(dart, "__version__", "?"), "numpy": np.__version__, "python": sys.version,
                "machine": platform.machine(), "binaries": stats}
    return hashlib.sha256(json.dumps(material, sort_keys=True).encode()).hexdigest()[:24]


def _self_test_once(terrain: TerrainSpec) -> str | None:
    """:func:`_self_test`, skipped when a pass with the same :func:`self_test_key` is recorded in the cache folder
    (``$QUADTURN_CACHE_DIR/selftest/``, beside the built libraries and FMUs); a pass is recorded there, a failure
    is not (it is found again, with its reason, by the next process)."""
    try:
        marker = cache_dir() / "selftest" / f"{self_test_key(terrain)}.passed"
    except _native.NativeUnavailable as e:
        return str(e)
    if marker.is_file():
        return None
    reason = _self_test(terrain)
    if reason is None:
        try:
            write_atomic(marker, b"")
        except OSError:
            pass  # an unwritable cache only costs the next process the test again
    return reason


def _self_test(terrain: TerrainSpec) -> str | None:
    try:
        lib = _cplant.library()
        starts = (ctypes.c_long * 14)()
        lib.qt_plant_layout(starts)
        expected = [sl.start for sl in _slices().values()] + [sum(n for n, _, _ in SIGNALS.values())]
        if list(starts) != expected:
            return f"native.c lays out the outputs at {list(starts)}, SIGNALS at {expected}"
        ref = Plant(terrain, native=False, base_xyz=(0.0, 0.0, 0.5))
        nat = Plant(terrain, native=False, base_xyz=(0.0, 0.0, 0.5))
        st = nat._st
        _cplant.bind(nat, st)
        amp = 0.25 * ref._tau_max
        phase = np.arange(12.0)
        checked = False
        for k in range(_SELF_TEST_STEPS):
            if k == 300:
                ref.push((0.0, 60.0, 0.0), 0.05)
                nat.push((0.0, 60.0, 0.0), 0.05)
            tau = amp * np.sin(0.02 * k + phase)
            ref.set_tau(tau)
            code = lib.qt_plant_set_tau(ctypes.byref(st), tau.ctypes.data_as(ctypes.POINTER(ctypes.c_double)))
            a = ref.python_step()
            if not checked:  # native.c reads contacts by offset: prove the layout before it does
                b = nat.python_step()
                if nat.world.getLastCollisionResult().getNumContacts():
                    _cplant.check_contact_layout(nat)
                    checked = True
            else:
                b = lib.qt_plant_step(ctypes.byref(st))
            if (code or a != b or not np.array_equal(ref.outputs, nat.outputs)
                    or not np.array_equal(ref.foot_friction, nat.foot_friction)
                    or not np.array_equal(ref.foot_slip, nat.foot_slip)):
                bad = [n for n, sl in ref.slices.items() if not np.array_equal(ref.outputs[sl], nat.outputs[sl])]
                bad += [n for n in ("foot_friction", "foot_slip")
                        if not np.array_equal(getattr(ref, n), getattr(nat, n))]
                return f"native self-test: step {k} differs from the Python step (status {a} vs {b}; {bad})"
        if not checked:
            return "native self-test: the robot never touched the ground"
        if not np.array_equal(ref.skeleton.getPositions(), nat.skeleton.getPositions()):
            return "native self-test: final positions differ"
    except _native.NativeUnavailable as e:
        return str(e)
    return None
