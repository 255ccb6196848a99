"""The plant's step in C (``native.c``), bound to a :class:`~quadturn.plant.Plant`'s DART objects.

dartpy exports DART's C++ symbols; ``native.c`` calls the handful it needs (World::step, DegreeOfFreedom
get/set, the last CollisionResult, BodyNode::getCOM / setExtForce, and for the foot slip and static/dynamic
friction DynamicsAspect::setFrictionCoeff / getCOMLinearVelocity and Frame::getAngularVelocity, for the NSGS
contact solver CollisionGroup::removeShapeFrame / addShapeFrame, or with DART's detector the group engine's,
the detector's and the solver's warm-start cache's calls of :class:`Renewal`) with the Itanium C++ ABI. The
object pointers come from pybind11's cpp-conduit (``_pybind11_conduit_v1_``, the supported way for foreign code to
get the C++ pointer behind a pybind11 object), and the Contact layout native.c assumes is checked against dartpy's
own view of a live contact before any native step runs. The plant then runs a self-test once per process: a
robot dropped on flat ground under zero torque and pushed, stepped natively and through the Python reference
(:meth:`Plant._refresh`), must give bit-identical outputs at every step; otherwise the plant keeps its Python step
and says why. A pass is recorded in the cache folder under a key of everything the verdict depends on
(:func:`quadturn.plant.plant.self_test_key`), so later processes skip it.
"""

from __future__ import annotations

import ctypes
import functools
import re
from pathlib import Path

import dartpy
import numpy as np

from quadturn import native

SOURCE = Path(__file__).with_name("native.c")
N_DOF, N_J, N_FEET, N_SHAPES, N_CACHE = 18, 12, 4, 64, 64
ACT_MAX_DELAY = 50
"""Longest actuator dead time native.c holds (plant steps)."""

_SYMBOLS = {
    "world_step": "_ZN4dart10simulation5World4stepEb",
    "skeleton_dof": "_ZN4dart8dynamics8Skeleton6getDofEm",
    "dof_position": "_ZNK4dart8dynamics15DegreeOfFreedom11getPositionEv",
    "dof_velocity": "_ZNK4dart8dynamics15DegreeOfFreedom11getVelocityEv",
    "dof_set_force": "_ZN4dart8dynamics15DegreeOfFreedom8setForceEd",
    "last_collision": "_ZNK4dart10simulation5World22getLastCollisionResultEv",
    "num_contacts": "_ZNK4dart9collision15CollisionResult14getNumContactsEv",
    "contact": "_ZNK4dart9collision15CollisionResult10getContactEm",
    "shape_frame": "_ZNK4dart9collision15CollisionObject13getShapeFrameEv",
    "com": "_ZNK4dart8dynamics8BodyNode6getCOMEPKNS0_5FrameE",
    "set_ext_force": "_ZN4dart8dynamics8BodyNode11setExtForceERKN5Eigen6MatrixIdLi3ELi1ELi0ELi3ELi1EEES6_bb",
    "set_friction": "_ZN4dart8dynamics14DynamicsAspect16setFrictionCoeffERKd",
    "com_velocity": "_ZNK4dart8dynamics8BodyNode20getCOMLinearVelocityEPKNS0_5FrameES4_",
    "angular_velocity": "_ZNK4dart8dynamics5Frame18getAngularVelocityEPKS1_S3_",
    "group_remove_frame": "_ZN4dart9collision14CollisionGroup16removeShapeFrameEPKNS_8dynamics10ShapeFrameE",
    "group_add_frame": "_ZN4dart9collision14CollisionGroup13addShapeFrameEPKNS_8dynamics10ShapeFrameE",
    "world_transform": "_ZNK4dart8dynamics5Frame17getWorldTransformEv",
    "engine_remove": "_ZN4dart9collision18DARTCollisionGroup31removeCollisionObjectFromEngineEPNS0_15CollisionObjectE",
    "engine_add": "_ZN4dart9collision18DARTCollisionGroup26addCollisionObjectToEngineEPNS0_15CollisionObjectE",
    "forget_manifolds":
        "_ZN4dart9collision21DARTCollisionDetector31notifyCollisionObjectDestroyingEPNS0_15CollisionObjectE",
    "find_warm_start": "_ZN4dart10constraint6detail25findContactWarmStartCacheEPKNS0_16ConstraintSolverE",
    "clear_warm_start": "_ZN4dart10constraint6detail21ContactWarmStartCache5clearEv",
}
"""qt_dart_api's members, in order, and the dartpy symbols behind them."""
_WORLD_FRAME = "_ZN4dart8dynamics5Frame5WorldEv"
_TYPEINFO = {
    "World": "_ZTIN4dart10simulation5WorldE",
    "Skeleton": "_ZTIN4dart8dynamics8SkeletonE",
    "BodyNode": "_ZTIN4dart8dynamics8BodyNodeE",
    "ShapeFrame": "_ZTIN4dart8dynamics10ShapeFrameE",
    "Frame": "_ZTIN4dart8dynamics5FrameE",
    "ConstraintSolver": "_ZTIN4dart10constraint16ConstraintSolverE",
    "DARTCollisionDetector": "_ZTIN4dart9collision21DARTCollisionDetectorE",
}
N_ASPECTS = 8
"""Most shapes with a DynamicsAspect a foot body may have for native.c."""
_ASPECT_TYPE_NAME = b"N4dart8dynamics14DynamicsAspectE"
"""DynamicsAspect's mangled type name: dartpy exports no type_info for it, and pybind11 finds a registered type by
the name (libstdc++ compares and hashes type_info by name), so :class:`_Dart` builds one with it. The feet's
coefficients go through the aspects, as Plant._apply_friction sets them: BodyNode::setFrictionCoeff sets the same
aspects, but DART's next step then costs 15-44 us more."""
_GROUP_TYPEINFO = {
    "DARTCollisionGroup": "_ZTIN4dart9collision18DARTCollisionGroupE",
    "FCLCollisionGroup": "_ZTIN4dart9collision17FCLCollisionGroupE",
    "BulletCollisionGroup": "_ZTIN4dart9collision20BulletCollisionGroupE",
    "OdeCollisionGroup": "_ZTIN4dart9collision17OdeCollisionGroupE",
}
"""The constraint solver's collision group, per detector (each derives from CollisionGroup alone: the same pointer,
which :func:`bind` checks through CollisionGroup::getNumShapeFrames)."""
_GROUP_SIZE = "_ZNK4dart9collision14CollisionGroup17getNumShapeFramesEv"
_GROUP_FRAME = "_ZNK4dart9collision14CollisionGroup13getShapeFrameEm"
GROUP_OBJECTS = (0x18, 8)
"""Where a CollisionGroup holds its collision objects: the byte offset of its ``std::vector<std::unique_ptr<
ObjectInfo>>`` (begin, end pointers), and of the object pointer in an ObjectInfo (after the ShapeFrame pointer), as
dartpy 6.20's ``CollisionGroup::getShapeFrame`` reads them; :class:`Renewal` checks both against DART's own
getters."""
CONTACT_LAYOUT = {"point": 0, "normal": 24, "force": 48, "collisionObject1": 72, "collisionObject2": 80}
"""Byte offsets of dart::collision::Contact's members (three Eigen::Vector3d, then two CollisionObject pointers):
the offsets native.c reads, set into each ``qt_plant``; the vectors are checked against dartpy's own view."""

_vp = ctypes.c_void_p
MAKE_BOX = ctypes.CFUNCTYPE(_vp, ctypes.c_long)
"""native.c's ``make_box``: a box's shape frame, made on first use."""


class _Api(ctypes.Structure):
    _fields_ = [(name, _vp) for name in _SYMBOLS]


class QtPlant(ctypes.Structure):
    """Mirror of native.c's ``qt_plant`` (checked against ``qt_plant_sizeof``)."""

    _fields_ = [
        ("api", _Api), ("world", _vp), ("dofs", _vp * N_DOF), ("feet", _vp * N_FEET), ("trunk", _vp),
        ("world_frame", _vp), ("shape_frames", _vp * N_SHAPES), ("shape_codes", ctypes.c_int * N_SHAPES),
        ("n_shapes", ctypes.c_int), ("contact_normal", ctypes.c_size_t), ("contact_force", ctypes.c_size_t),
        ("contact_obj1", ctypes.c_size_t), ("contact_obj2", ctypes.c_size_t), ("dof_of_joint", ctypes.c_long * N_J),
        ("tau_max", ctypes.c_double * N_J),
        ("tau_min", ctypes.c_double * N_J), ("fall_height", ctypes.c_double), ("fall_angle", ctypes.c_double),
        ("fall_on_trunk_contact", ctypes.c_int), ("forces", ctypes.c_double * N_DOF),
        ("push_force", ctypes.c_double * 3), ("push_steps", ctypes.c_long), ("diverged", ctypes.c_int),
        ("cache_obj", _vp * N_CACHE), ("cache_code", ctypes.c_int * N_CACHE), ("n_cache", ctypes.c_int),
        ("outputs", ctypes.POINTER(ctypes.c_double)),
        ("act_on", ctypes.c_int), ("act_delay", ctypes.c_long), ("act_pos", ctypes.c_long),
        ("act_alpha", ctypes.c_double), ("act_speed", ctypes.c_double * N_J), ("act_cmd", ctypes.c_double * N_J),
        ("act_state", ctypes.c_double * N_J), ("act_ring", ctypes.c_double * ((ACT_MAX_DELAY + 1) * N_J)),
        ("fric_on", ctypes.c_int), ("mu_static", ctypes.c_double), ("mu_dynamic", ctypes.c_double),
        ("stick_speed2", ctypes.c_double), ("fric_mu", ctypes.c_double * N_FEET),
        ("fric_applied", ctypes.c_double * N_FEET), ("slip", ctypes.c_double * N_FEET),
        ("foot_frames", _vp * N_FEET), ("contact_point", ctypes.c_size_t),
        ("lcp_reset", ctypes.c_int), ("lcp_group", _vp), ("lcp_frames", ctypes.POINTER(_vp)),
        ("n_lcp_frames", ctypes.c_long), ("foot_radius", ctypes.c_double),
        ("foot_at_com", ctypes.c_int * 4), ("foot_point", ctypes.c_double * 12), ("foot_com", ctypes.c_double * 12),
        ("crop_on", ctypes.c_int), ("crop_center", ctypes.c_double * 2), ("crop_half", ctypes.c_double),
        ("crop_margin", ctypes.c_double), ("crop_group", _vp), ("n_boxes", ctypes.c_long),
        ("box_aabb", ctypes.POINTER(ctypes.c_double)), ("box_frames", ctypes.POINTER(_vp)),
        ("grid_x0", ctypes.c_double), ("grid_y0", ctypes.c_double), ("grid_cell", ctypes.c_double),
        ("grid_nx", ctypes.c_long), ("grid_ny", ctypes.c_long), ("grid_start", ctypes.POINTER(ctypes.c_long)),
        ("grid_items", ctypes.POINTER(ctypes.c_long)), ("crop_active", ctypes.POINTER(ctypes.c_long)),
        ("n_active", ctypes.c_long), ("crop_new", ctypes.POINTER(ctypes.c_long)),
        ("crop_mark", ctypes.POINTER(ctypes.c_ubyte)), ("robot_frames", ctypes.POINTER(_vp)),
        ("n_robot_frames", ctypes.c_long), ("crop_rev", ctypes.c_int), ("crop_ids_rev", ctypes.c_int),
        ("crop_force", ctypes.c_int), ("make_box", MAKE_BOX), ("crop_lifo", ctypes.c_int),
        ("foot_aspects", _vp * (N_FEET * N_ASPECTS)), ("n_foot_aspects", ctypes.c_int * N_FEET),
        ("jf_on", ctypes.c_int), ("jf_tau", ctypes.c_double * N_J), ("jf_width", ctypes.c_double),
        ("jf_forces", ctypes.c_double * N_DOF),
        ("lcp_fast", ctypes.c_int), ("lcp_stale", ctypes.c_int), ("lcp_detector", _vp), ("lcp_solver", _vp),
        ("lcp_objects", ctypes.POINTER(_vp)), ("group_objects", ctypes.c_size_t), ("info_object", ctypes.c_size_t),
    ]


class _Dart:
    """dartpy's library, its resolved symbols and the pybind11 conduit (one per process)."""

    def __init__(self):
        self.lib = ctypes.CDLL(dartpy.__file__)
        try:
            self.addr = {k: ctypes.cast(getattr(self.lib, s), _vp).value for k, s in _SYMBOLS.items()}
            self.typeinfo = {k: ctypes.cast(getattr(self.lib, s), _vp).value for k, s in _TYPEINFO.items()}
            frame_world = self.lib[_WORLD_FRAME]
        except AttributeError as e:
            version = getattr(dartpy, "__version__", "?")
            raise native.NativeUnavailable(f"dartpy {version} lacks a symbol native.c needs: {e}") from None
        # a type_info for DynamicsAspect: the Itanium layout {vtable, name}, the vtable of an exported one
        self._aspect_name = ctypes.create_string_buffer(_ASPECT_TYPE_NAME)
        self._aspect_typeinfo = (_vp * 2)(ctypes.cast(self.typeinfo["Frame"], ctypes.POINTER(_vp))[0],
                                          ctypes.cast(self._aspect_name, _vp).value)
        self.typeinfo["DynamicsAspect"] = ctypes.addressof(self._aspect_typeinfo)
        frame_world.restype, frame_world.argtypes = _vp, []
        self.world_frame = frame_world()
        step = getattr(dartpy.simulation.World.step, "__func__", None)
        record = type(getattr(step, "__self__", None)).__name__
        m = re.fullmatch(r"pybind11_detail_function_record_v\d+_(.+)", record)
        if m is None or not hasattr(dartpy.simulation.World, "_pybind11_conduit_v1_"):
            raise native.NativeUnavailable("dartpy's pybind11 has no cpp-conduit (needs pybind11 >= 2.13)")
        self.abi = m.group(1).encode()
        api = ctypes.pythonapi
        self._capsule_new = api.PyCapsule_New
        self._capsule_new.restype, self._capsule_new.argtypes = ctypes.py_object, [_vp, ctypes.c_char_p, _vp]
        self._capsule_ptr = api.PyCapsule_GetPointer
        self._capsule_ptr.restype, self._capsule_ptr.argtypes = _vp, [ctypes.py_object, ctypes.c_char_p]
        self._capsule_name = api.PyCapsule_GetName
        self._capsule_name.restype, self._capsule_name.argtypes = ctypes.c_char_p, [ctypes.py_object]
        get_dof = self.lib[_SYMBOLS["skeleton_dof"]]
        get_dof.restype, get_dof.argtypes = _vp, [_vp, ctypes.c_size_t]
        self.get_dof = get_dof
        for k in ("last_collision", "num_contacts"):
            f = self.lib[_SYMBOLS[k]]
            f.restype, f.argtypes = (_vp if k == "last_collision" else ctypes.c_size_t), [_vp]
            setattr(self, k, f)
        contact = self.lib[_SYMBOLS["contact"]]
        contact.restype, contact.argtypes = _vp, [_vp, ctypes.c_size_t]
        self.contact = contact

    def group_pointer(self, group) -> int:
        """The C++ pointer behind the collision group ``group`` (a class of :data:`_GROUP_TYPEINFO`, whose
        type_info is resolved on first use)."""
        cls = type(group).__name__
        if cls not in _GROUP_TYPEINFO:
            raise native.NativeUnavailable(f"no typeinfo for the collision group {cls}")
        if cls not in self.typeinfo:
            try:
                self.typeinfo[cls] = ctypes.cast(getattr(self.lib, _GROUP_TYPEINFO[cls]), _vp).value
            except AttributeError as e:
                raise native.NativeUnavailable(f"dartpy lacks a symbol native.c needs: {e}") from None
        return self.pointer(group, cls)

    def pointer(self, obj, cls: str) -> int:
        """The C++ pointer (as ``cls``) behind a dartpy object, through pybind11's cpp-conduit."""
        cap = self._capsule_new(self.typeinfo[cls], b"St9type_info", None)
        res = obj._pybind11_conduit_v1_(self.abi, cap, b"raw_pointer_ephemeral")
        if res is None:
            raise native.NativeUnavailable(f"pybind11 conduit refused {type(obj).__name__} as {cls}")
        ptr = self._capsule_ptr(res, self._capsule_name(res))
        if not ptr:
            raise native.NativeUnavailable(f"pybind11 conduit gave a null {cls} pointer")
        return ptr


def _check_aspect(dart: _Dart, aspect, ptr: int) -> None:
    """DynamicsAspect::setFrictionCoeff through ``ptr`` must change what dartpy reads from ``aspect`` (then back)."""
    setf = dart.lib[_SYMBOLS["set_friction"]]
    setf.restype, setf.argtypes = None, [_vp, ctypes.POINTER(ctypes.c_double)]
    mu = aspect.getFrictionCoeff()
    probe = ctypes.c_double(mu + 0.125)
    setf(ptr, ctypes.byref(probe))
    seen = aspect.getFrictionCoeff()
    setf(ptr, ctypes.byref(ctypes.c_double(mu)))
    if seen != probe.value or aspect.getFrictionCoeff() != mu:
        raise native.NativeUnavailable("the DynamicsAspect pointer does not reach the aspect dartpy reads")


@functools.cache
def _dart() -> _Dart:
    return _Dart()


class Renewal:
    """NSGS's cold start (:meth:`Plant._cold_start <quadturn.plant.Plant._cold_start>`) with DART's own detector,
    without new collision objects: the same warm starts dropped, the same ids, for a fraction of the cost.

    Taking a shape frame out of the collision group and putting it back does four things that matter to the next
    step: the group's engine gives the frame's object its id back last in, first out (so renewing several frames
    reverses their ids, the order in which the detector meets the pairs); the destroyed object's persistent contact
    manifolds go (DARTCollisionDetector::notifyCollisionObjectDestroying, keyed by the object); the group's content
    version changes, which makes the constraint solver forget its ContactWarmStartCache; and a new object is made
    for the frame. :meth:`renew` does the first three directly on the live objects (the engine's
    ``removeCollisionObjectFromEngine`` / ``addCollisionObjectToEngine``, the detector's notification, the
    cache's ``clear``) and skips the rest: the new objects, and the content version, whose change also makes DART
    prepare the whole world for simulation again at the next step (measured: most of the renewal's cost). native.c's
    ``renew`` is the same calls in the same order. Raises :class:`~quadturn.native.NativeUnavailable` when the group
    is not DART's or dartpy's layout is not the one :data:`GROUP_OBJECTS` describes."""

    def __init__(self, plant):
        dart = _dart()
        cs = plant.world.getConstraintSolver()
        group = cs.getCollisionGroup()
        if type(group).__name__ != "DARTCollisionGroup":
            raise native.NativeUnavailable(f"the collision group is a {type(group).__name__}, not DART's")
        self.group = dart.group_pointer(group)
        self.detector = dart.pointer(cs.getCollisionDetector(), "DARTCollisionDetector")
        self.solver = dart.pointer(cs, "ConstraintSolver")
        frames = plant._lcp_frames
        self.frames = (_vp * len(frames))(*[dart.pointer(f, "ShapeFrame") for f in frames])
        self.objects = (_vp * len(frames))()
        f = {k: ctypes.cast(dart.addr[k], ctypes.CFUNCTYPE(None, _vp, _vp)) for k in
             ("engine_remove", "engine_add", "forget_manifolds")}
        self._remove, self._add, self._forget = f["engine_remove"], f["engine_add"], f["forget_manifolds"]
        self._find = ctypes.cast(dart.addr["find_warm_start"], ctypes.CFUNCTYPE(_vp, _vp))
        self._clear = ctypes.cast(dart.addr["clear_warm_start"], ctypes.CFUNCTYPE(None, _vp))
        self._frame_at = dart.lib[_GROUP_FRAME]
        self._frame_at.restype, self._frame_at.argtypes = _vp, [_vp, ctypes.c_size_t]
        self._size = dart.lib[_GROUP_SIZE]
        self._size.restype, self._size.argtypes = ctypes.c_size_t, [_vp]
        self._frame_of = dart.lib[_SYMBOLS["shape_frame"]]
        self._frame_of.restype, self._frame_of.argtypes = _vp, [_vp]
        self.refresh()

    def refresh(self) -> None:
        """Read each renewed frame's collision object from the group (after the group made new ones), checking the
        layout against DART's getters: each ObjectInfo's frame is ``getShapeFrame(i)``, and its object's frame."""
        at, off = GROUP_OBJECTS
        begin, end = (_vp * 2).from_address(self.group + at)
        n = (end - begin) // ctypes.sizeof(_vp) if begin and end else 0
        if n != self._size(self.group):
            raise native.NativeUnavailable("the collision group's ObjectInfo list is not where dartpy 6.20 keeps it")
        found = {}
        for i, info in enumerate((_vp * n).from_address(begin) if n else ()):
            frame, obj = _vp.from_address(info).value, _vp.from_address(info + off).value
            if frame != self._frame_at(self.group, i) or not obj or self._frame_of(obj) != frame:
                raise native.NativeUnavailable("a collision group's ObjectInfo is not laid out as dartpy 6.20's")
            found[frame] = obj
        missing = [f for f in self.frames if f not in found]
        if missing:
            raise native.NativeUnavailable(f"{len(missing)} renewed shape frames are not in the collision group")
        self.objects[:] = [found[f] for f in self.frames]

    def renew(self) -> None:
        """Drop the warm starts as taking the frames out and putting them back does (native.c's ``renew``)."""
        group, detector = self.group, self.detector
        for obj in self.objects:
            self._remove(group, obj)
            self._forget(detector, obj)
        for obj in self.objects:
            self._add(group, obj)
        cache = self._find(self.solver)
        if cache:
            self._clear(cache)


@functools.cache
def _setup() -> tuple[_Dart, ctypes.PyDLL]:
    dart = _dart()
    lib = native.load(SOURCE)
    lib.qt_plant_sizeof.restype = ctypes.c_size_t
    if lib.qt_plant_sizeof() != ctypes.sizeof(QtPlant):
        raise native.NativeUnavailable(f"qt_plant is {lib.qt_plant_sizeof()} bytes in C, "
                                       f"{ctypes.sizeof(QtPlant)} in its ctypes mirror")
    for name in ("qt_plant_step", "qt_plant_set_tau", "qt_plant_refresh"):
        getattr(lib, name).restype = ctypes.c_int
    lib.qt_plant_step.argtypes = [ctypes.POINTER(QtPlant)]
    lib.qt_plant_refresh.argtypes = [ctypes.POINTER(QtPlant), ctypes.c_int]
    lib.qt_plant_set_tau.argtypes = [ctypes.POINTER(QtPlant), ctypes.POINTER(ctypes.c_double)]
    lib.qt_plant_layout.argtypes, lib.qt_plant_layout.restype = [ctypes.POINTER(ctypes.c_long)], None
    return dart, lib


def library() -> ctypes.PyDLL:
    """The loaded native plant library (raises :class:`~quadturn.native.NativeUnavailable`)."""
    return _setup()[1]


def bind(plant, st: QtPlant) -> None:
    """Fill ``st``'s DART pointers for ``plant`` (its geometry, limits and state fields are the plant's)."""
    dart, _ = _setup()
    st.api = _Api(*[dart.addr[k] for k in _SYMBOLS])
    st.world = dart.pointer(plant.world, "World")
    skel = dart.pointer(plant.skeleton, "Skeleton")
    for i in range(N_DOF):
        st.dofs[i] = dart.get_dof(skel, i)
        if not st.dofs[i]:
            raise native.NativeUnavailable(f"Skeleton::getDof({i}) returned null")
    for i, bn in enumerate(plant._feet):
        st.feet[i] = dart.pointer(bn, "BodyNode")
        st.foot_frames[i] = dart.pointer(bn, "Frame")
        aspects = plant._foot_dynamics[i]
        if len(aspects) > N_ASPECTS:
            raise native.NativeUnavailable(f"more than {N_ASPECTS} shapes with dynamics on foot body {bn.getName()}")
        for j, a in enumerate(aspects):
            st.foot_aspects[i * N_ASPECTS + j] = ptr = dart.pointer(a, "DynamicsAspect")
            _check_aspect(dart, a, ptr)
        st.n_foot_aspects[i] = len(aspects)
    st.trunk = dart.pointer(plant._trunk, "BodyNode")
    st.world_frame = dart.world_frame
    n = 0
    for code, bn in [*enumerate(plant._feet), *((4, b) for b in plant._trunk_group)]:
        for sn in bn.getShapeNodes():
            if sn.hasCollisionAspect():
                if n == N_SHAPES:
                    raise native.NativeUnavailable(f"more than {N_SHAPES} robot collision shapes")
                st.shape_frames[n] = dart.pointer(sn, "ShapeFrame")
                st.shape_codes[n] = code
                n += 1
    st.n_shapes = n
    st.n_cache = 0
    if plant._st.lcp_reset or plant._st.crop_on:
        group = plant.world.getConstraintSolver().getCollisionGroup()
        st.lcp_group = st.crop_group = dart.group_pointer(group)
        try:
            size = dart.lib[_GROUP_SIZE]
        except AttributeError as e:
            raise native.NativeUnavailable(f"dartpy lacks a symbol native.c needs: {e}") from None
        size.restype, size.argtypes = ctypes.c_size_t, [_vp]
        if size(st.lcp_group) != group.getNumShapeFrames():
            raise native.NativeUnavailable(f"{type(group).__name__} is not a CollisionGroup at the same address")
    if plant._st.lcp_reset:
        frames = plant._lcp_frames
        plant._c_lcp_frames = (_vp * len(frames))(*[dart.pointer(f, "ShapeFrame") for f in frames])
        st.lcp_frames = ctypes.cast(plant._c_lcp_frames, ctypes.POINTER(_vp))
        st.n_lcp_frames = len(frames)
        renewal = plant._renewal
        st.lcp_fast = int(renewal is not None)
        if renewal is not None:
            renewal.refresh()
            st.lcp_detector, st.lcp_solver = renewal.detector, renewal.solver
            st.lcp_objects = ctypes.cast(renewal.objects, ctypes.POINTER(_vp))
            st.group_objects, st.info_object = GROUP_OBJECTS
            st.lcp_stale = 0
    if plant._st.crop_on:
        _bind_crop(plant, st, dart)
    lay = CONTACT_LAYOUT
    st.contact_point, st.contact_normal, st.contact_force = lay["point"], lay["normal"], lay["force"]
    st.contact_obj1, st.contact_obj2 = lay["collisionObject1"], lay["collisionObject2"]


def _bind_crop(plant, st: QtPlant, dart: _Dart) -> None:
    """The cropped collision set's arrays for native.c's ``crop``: the grid's (:class:`~quadturn.plant.terrain.
    BoxGrid`, held by the plant), each built box's and the robot's shape frames, and ``make_box``, which builds a
    box (:meth:`Terrain.node <quadturn.plant.terrain.Terrain.node>`) and stores its frame. ``make_box`` closes over
    the terrain, not the plant: the plant holds it (through ``st``), and a cycle back to the plant through the
    ctypes callback and the numpy views of ``st`` (which the garbage collector cannot traverse) kept every run's
    plant and DART world alive (0.3-0.5 MB a run in a sweep's worker, issue 30)."""
    grid = plant._crop_grid
    terrain = plant.terrain
    nodes, robot = terrain.bump_nodes, plant._crop_robot
    plant._c_boxes = boxes = (_vp * len(nodes))(*[None if sn is None else dart.pointer(sn, "ShapeFrame")
                                                   for sn in nodes])

    def make_box(i: int) -> int | None:
        try:
            boxes[i] = dart.pointer(terrain.node(i), "ShapeFrame")
        except Exception:  # noqa: BLE001 - C cannot take a Python exception: the step reports DIVERGED
            return None
        return boxes[i]

    plant._c_make_box = st.make_box = MAKE_BOX(make_box)
    plant._c_robot = (_vp * len(robot))(*[dart.pointer(sn, "ShapeFrame") for sn in robot])
    st.n_boxes, st.n_robot_frames = len(nodes), len(robot)
    st.box_frames = ctypes.cast(plant._c_boxes, ctypes.POINTER(_vp))
    st.robot_frames = ctypes.cast(plant._c_robot, ctypes.POINTER(_vp))
    st.box_aabb = grid.aabb.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
    st.grid_start = grid.start.ctypes.data_as(ctypes.POINTER(ctypes.c_long))
    st.grid_items = grid.items.ctypes.data_as(ctypes.POINTER(ctypes.c_long))
    st.grid_x0, st.grid_y0, st.grid_cell, st.grid_nx, st.grid_ny = grid.x0, grid.y0, grid.cell, grid.nx, grid.ny


def check_contact_layout(plant) -> None:
    """Compare the Contact members native.c reads by offset with dartpy's view of the same contacts (needs a
    step with contacts behind it). Raises :class:`~quadturn.native.NativeUnavailable` on a mismatch."""
    dart, _ = _setup()
    res_ptr = dart.last_collision(dart.pointer(plant.world, "World"))
    contacts = plant.world.getLastCollisionResult().getContacts()
    if dart.num_contacts(res_ptr) != len(contacts) or not contacts:
        raise native.NativeUnavailable(f"contact count: {dart.num_contacts(res_ptr)} natively, {len(contacts)} "
                                       "in dartpy (the check needs at least one)")
    for i, c in enumerate(contacts):
        base = dart.contact(res_ptr, i)
        for member in ("point", "normal", "force"):
            off = CONTACT_LAYOUT[member]
            raw = np.ctypeslib.as_array((ctypes.c_double * 3).from_address(base + off))
            if not np.array_equal(raw, getattr(c, member)):
                raise native.NativeUnavailable(f"dart::collision::Contact.{member} is not at byte {off}")
