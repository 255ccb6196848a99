"""The 3D replay of a run inside its report: the robot, the terrain, the desired circle and the trunk's path so far,
played back in the browser on one clock for all runs of a report.

A run records its frames at ``outputs.replay_rate`` into ``replay.npz``
(:class:`quadturn.master.observer.FrameRecorder`: trunk position and roll/pitch/yaw, joint angles, foot contacts,
and the terrain as built in DART). The legs are placed here, in Python, by :func:`link_points`: the controller's
leg kinematics (:func:`quadturn.controller.kinematics.leg_fk`) with the URDF's geometry
(:func:`quadturn.robot.default`), the one description both the controller and DART use; ``tests/test_replay.py``
checks it against DART's body positions. The browser only draws what Python computed: per frame the trunk pose
and 16 link end points, float32, base64 (:data:`FLOATS_PER_FRAME`).

A robot whose file has shapes beyond its trunk box and foot spheres is also drawn with them (:func:`robot_shapes`):
its collision primitives, its collision meshes and its visual meshes (STL, DAE, OBJ; loaded and decimated with
trimesh and fast-simplification, the ``robots`` extra, to :data:`MESH_FACES` faces per robot, a file used for both
once), each on its body, placed per frame by :func:`body_poses` (DART's forward kinematics of the recorded joint
angles, the plant's skeleton).

The viewer is three.js 0.147.0 from npm, vendored in ``data/`` (see ``data/three.md``) and inlined with a small
player (``data/replay.js``), so a report stays one file that opens offline.
"""

from __future__ import annotations

import base64
import html
import json
import math
from functools import cache
from importlib import resources
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np

from quadturn.files import HTML_HEAD
from quadturn.robot import FORE, LEGS, SIDE, RobotDescription, default

FLOATS_PER_FRAME = 60
"""Time, trunk position (3) and orientation quaternion (x, y, z, w), per leg the abduction joint, hip-pitch joint,
knee and foot centre (4 x 4 x 3, world), foot contacts (4)."""
MAX_FRAMES = 4000
"""Frames per run put into a report at most (a longer run is shown at a lower frame rate)."""
SPEEDS = (0.25, 0.5, 1.0, 2.0, 4.0)
VENDOR = ("three.min.js", "OrbitControls.js")
MESH_FACES = 60000
"""Triangles of all of a robot's meshes (visual and collision) together in a report at most (each mesh file once,
decimated in proportion to its size): about 1.1 MB of a report's bytes."""
MESH_SUFFIXES = (".stl", ".dae", ".obj")
MESH_MIN_FACES = 100
"""A mesh is not decimated below this."""
POSE_FLOATS = 7
"""Per leg body and frame: position (3) and orientation quaternion (x, y, z, w) in the trunk frame."""


def rotation(rpy: np.ndarray) -> np.ndarray:
    """(n, 3, 3) trunk rotations R = Rz(yaw) Ry(pitch) Rx(roll) of (n, 3) roll, pitch, yaw."""
    r, p, y = (np.asarray(rpy, dtype=float)[:, i] for i in range(3))
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.stack([np.stack([cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr], -1),
                     np.stack([sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr], -1),
                     np.stack([-sp, cp * sr, cp * cr], -1)], -2)


def quaternion(rpy: np.ndarray) -> np.ndarray:
    """(n, 4) unit quaternions (x, y, z, w) of :func:`rotation`."""
    h = np.asarray(rpy, dtype=float) / 2
    cr, sr, cp, sp, cy, sy = (f(h[:, i]) for i in range(3) for f in (np.cos, np.sin))
    return np.stack([sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy,
                     cr * cp * cy + sr * sp * sy], -1)


def leg_points(q: np.ndarray, robot: RobotDescription | None = None) -> np.ndarray:
    """(n, 4, 4, 3): per leg (:data:`~quadturn.robot.LEGS`) the abduction joint, hip-pitch joint, knee and foot
    centre in the trunk frame, for (n, 12) joint angles; :func:`~quadturn.controller.kinematics.leg_fk` with the
    thigh, the shank or both set to zero gives the joints along the leg (the hip-pitch joint ``hip_drop`` below the
    abduction axis)."""
    from quadturn.controller.kinematics import leg_fk

    robot = robot or default()
    q = np.asarray(q, dtype=float)
    out = np.zeros((len(q), 4, 4, 3))
    lengths = ((0.0, 0.0), (robot.thigh, 0.0), (robot.thigh, robot.shank))
    drop = getattr(robot, "hip_drop", 0.0)
    for j, leg in enumerate(LEGS):
        out[:, j] = (FORE[leg] * robot.hip_x, SIDE[leg] * robot.hip_y, getattr(robot, "hip_z", 0.0))
        for m, (l1, l2) in enumerate(lengths, start=1):
            p = leg_fk(q[:, 3 * j], q[:, 3 * j + 1], q[:, 3 * j + 2], l1, l2, robot.abd_offset, SIDE[leg], np, drop)
            for c in range(3):
                out[:, j, m, c] += np.broadcast_to(np.asarray(p[c], dtype=float).reshape(-1), (len(q),))
    return out


def link_points(pos: np.ndarray, rpy: np.ndarray, q: np.ndarray, robot: RobotDescription | None = None) -> np.ndarray:
    """(n, 4, 4, 3): :func:`leg_points` in the world, for the trunk at ``pos`` (n, 3) with angles ``rpy`` (n, 3)."""
    local = leg_points(q, robot)
    return np.asarray(pos, dtype=float)[:, None, None, :] + np.einsum("nij,nlmj->nlmi", rotation(rpy), local)


def _leg_bodies(skel, robot: RobotDescription) -> list:
    """The 12 bodies the leg joints move (quadturn order), each with the bodies welded to it."""
    from quadturn.robot import _welded_group

    return [_welded_group(skel.getJoint(name).getChildBodyNode()) for leg in robot.legs for name in leg.joints]


def _pose(m: np.ndarray) -> list[float]:
    import dartpy as dart

    qt = dart.math.Quaternion(np.ascontiguousarray(m[:3, :3]))
    return [*(float(v) for v in m[:3, 3]), qt.x(), qt.y(), qt.z(), qt.w()]


def _shape(shape) -> dict[str, Any] | None:
    kind = shape.getType()
    if kind == "BoxShape":
        return {"kind": "box", "size": [float(v) for v in shape.getSize()]}
    if kind == "SphereShape":
        return {"kind": "sphere", "size": [float(shape.getRadius())]}
    if kind == "CylinderShape":
        return {"kind": "cylinder", "size": [float(shape.getRadius()), float(shape.getHeight())]}
    if kind == "CapsuleShape":
        return {"kind": "capsule", "size": [float(shape.getRadius()), float(shape.getHeight())]}
    if kind == "EllipsoidShape":
        return {"kind": "ellipsoid", "size": [float(v) / 2 for v in shape.getDiameters()]}
    return None


def _decimated(path: str, faces: int) -> dict[str, Any]:
    """One mesh file as float32 vertices and uint32 faces (base64), decimated to about ``faces`` triangles."""
    import trimesh

    mesh = trimesh.load(path, force="mesh", process=False)
    if len(mesh.faces) > faces:
        mesh = mesh.simplify_quadric_decimation(face_count=faces)
    v = np.asarray(mesh.vertices, dtype=np.float32)
    f = np.asarray(mesh.faces, dtype=np.uint32)
    return {"v": base64.b64encode(v.tobytes()).decode("ascii"), "f": base64.b64encode(f.tobytes()).decode("ascii"),
            "faces": int(len(f))}


def _primitives_only(robot: RobotDescription, shapes: list[dict[str, Any]]) -> bool:
    """Whether ``shapes`` are what the player draws anyway: the trunk box and the foot spheres."""
    want = sorted([("box", tuple(robot.trunk_size))] + [("sphere", (robot.foot_radius,))] * 4)
    return sorted((s["kind"], tuple(s["size"])) for s in shapes) == want


@cache
def robot_shapes(robot: RobotDescription, collision: str = "all") -> dict[str, Any] | None:
    """The shapes of ``robot`` for the player: the collision primitives and meshes the plant keeps with
    ``robot.collision: collision`` (:func:`quadturn.plant.plant.keep_collision`) and the file's visual meshes; None
    when they are only its trunk box and foot spheres (what the player draws for every robot). ``shapes``: each
    collision shape and visual mesh on its body (0 the trunk, 1-12 the leg bodies of :func:`body_poses`), its pose in
    that body's frame (position, quaternion x y z w), a mesh by index into ``meshes`` with its scale, ``visual`` true
    for a visual mesh (drawn for looks only: the plant never collides with it), false for a collision shape (a
    collision mesh is drawn see-through, as the primitives); ``meshes``: each mesh file once, decimated
    (:data:`MESH_FACES` for all together); ``collision``: the option; ``note``: what was left out (no trimesh: the
    meshes)."""
    from quadturn.plant.plant import keep_collision, robot_skeleton

    skel = robot_skeleton(robot)
    keep_collision(skel, robot, collision)
    skel.setPositions(np.zeros(skel.getNumDofs()))
    groups = [[skel.getBodyNode(n) for n in robot.trunk_bodies or (robot.trunk_body,)], *_leg_bodies(skel, robot)]
    shapes, mesh_files = [], {}
    for k, group in enumerate(groups):
        inv = np.linalg.inv(np.asarray(group[0].getWorldTransform().matrix()))
        for bn in group:
            for sn in bn.getShapeNodes():
                shape = sn.getShape()
                at = _pose(inv @ np.asarray(sn.getWorldTransform().matrix()))
                if sn.hasCollisionAspect() and (d := _shape(shape)) is not None:
                    shapes.append({**d, "body": k, "pose": at, "visual": False})
                is_mesh = shape.getType() == "MeshShape" and Path(shape.getMeshPath()).suffix.lower() in MESH_SUFFIXES
                for visual in [v for v, aspect in ((False, sn.hasCollisionAspect()), (True, sn.hasVisualAspect()))
                               if aspect and is_mesh]:
                    idx = mesh_files.setdefault(shape.getMeshPath(), len(mesh_files))
                    shapes.append({"kind": "mesh", "mesh": idx, "scale": [float(v) for v in shape.getScale()],
                                   "body": k, "pose": at, "visual": visual})
    if not mesh_files and _primitives_only(robot, shapes):
        return None
    meshes, note = [], ""
    if mesh_files:
        try:
            import trimesh
        except ImportError:
            trimesh = None
        if trimesh is None:
            shapes = [s for s in shapes if s["kind"] != "mesh"]
            from quadturn.models import INSTALL

            note = f"meshes not drawn: trimesh is not installed ({INSTALL})"
        else:
            sizes = {path: len(trimesh.load(path, force="mesh", process=False).faces) for path in mesh_files}
            total = sum(sizes.values())
            for path in mesh_files:
                faces = max(MESH_MIN_FACES, int(MESH_FACES * sizes[path] / total)) if total > MESH_FACES else total
                meshes.append(_decimated(path, faces))
    return {"shapes": shapes, "meshes": meshes, "collision": collision, "note": note}


def body_poses(robot: RobotDescription, q: np.ndarray) -> np.ndarray:
    """(n, 12 x :data:`POSE_FLOATS`) float32: per frame, each leg body's pose in the trunk frame (position, then
    quaternion x, y, z, w) for (n, 12) joint angles, from DART's forward kinematics of the plant's skeleton."""
    from quadturn.plant.plant import robot_skeleton

    skel = robot_skeleton(robot)
    bodies = [g[0] for g in _leg_bodies(skel, robot)]
    root = skel.getRootBodyNode()
    dofs = [skel.getDof(i).getName() for i in range(skel.getNumDofs())]
    idx = np.array([dofs.index(n) for n in robot.file_joint_names])
    pos = np.zeros(skel.getNumDofs())
    out = np.zeros((len(q), 12 * POSE_FLOATS), dtype=np.float32)
    for i, row in enumerate(np.asarray(q, dtype=float)):
        pos[idx] = row
        skel.setPositions(pos)
        inv = np.linalg.inv(np.asarray(root.getWorldTransform().matrix()))
        out[i] = [v for bn in bodies for v in _pose(inv @ np.asarray(bn.getWorldTransform().matrix()))]
    return out


def run_description(summary: dict[str, Any]) -> RobotDescription | None:
    """The description of the robot a run's summary names, None when it cannot be had again (a file that moved
    or changed since: its SHA-256 is not the summary's)."""
    from quadturn import models

    rob = summary.get("robot") or {}
    geo = rob.get("description")
    if not isinstance(geo, dict) or not rob.get("model"):
        return None
    base = Path(summary["scenario_file"]).parent if summary.get("scenario_file") else None
    try:
        robot = models.resolve(rob["model"], rob.get("packages") or None, rob.get("legs") or None, base)
    except (ValueError, OSError):
        try:
            robot = models.resolve(geo["file"], rob.get("packages") or None, rob.get("legs") or None, base)
        except (ValueError, OSError, KeyError):
            return None
    return robot if robot.sha256 == geo.get("sha256") else None


def desired_circle(summary: dict[str, Any], x0: float, y0: float, yaw0: float) -> tuple[float, float, float] | None:
    """(cx, cy, r) of the circle a run starting at (x0, y0) heading ``yaw0`` is asked to trot (None: no turn)."""
    r, tdir = summary.get("desired_radius_m"), summary.get("turn_dir") or 0
    if not r or not tdir or not all(math.isfinite(v) for v in (x0, y0, yaw0)):
        return None
    return x0 - tdir * r * math.sin(yaw0), y0 + tdir * r * math.cos(yaw0), float(r)


def frame_index(frames: dict[str, Any]) -> np.ndarray:
    """Indices of the frames put into a report: every finite one, at most :data:`MAX_FRAMES` (the last kept)."""
    keep = np.isfinite(np.column_stack([np.asarray(frames[k], dtype=float) for k in
                                        ("time", "pos", "rpy", "q", "contact")])).all(axis=1)
    idx = np.flatnonzero(keep)
    if len(idx) > MAX_FRAMES:
        idx = np.unique(np.append(idx[:: math.ceil(len(idx) / MAX_FRAMES)], idx[-1]))
    return idx


def frame_array(frames: dict[str, Any], robot: RobotDescription | None = None) -> np.ndarray:
    """(n, :data:`FLOATS_PER_FRAME`) float32 rows the player reads, at most :data:`MAX_FRAMES` (the last kept),
    rows with a non-finite value left out."""
    t, pos, rpy, q, contact = (np.asarray(frames[k], dtype=float) for k in ("time", "pos", "rpy", "q", "contact"))
    idx = frame_index(frames)
    t, pos, rpy, q, contact = t[idx], pos[idx], rpy[idx], q[idx], contact[idx]
    pts = link_points(pos, rpy, q, robot).reshape(len(idx), 48)
    return np.column_stack([t, pos, quaternion(rpy), pts, contact]).astype(np.float32)


def run_robot(summary: dict[str, Any]) -> Any:
    """The geometry a run's summary records (``robot.description``), as the attributes :func:`leg_points` reads;
    the default robot's for a summary written before robots were described."""
    geo = (summary.get("robot") or {}).get("description")
    if not isinstance(geo, dict):
        return default()
    return SimpleNamespace(**{k: geo[k] for k in ("hip_x", "hip_y", "abd_offset", "thigh", "shank", "foot_radius")},
                           trunk_size=tuple(geo["trunk_size"]), trunk_centre=tuple(geo.get("trunk_centre", (0, 0, 0))),
                           hip_drop=float(geo.get("hip_drop", 0.0)), hip_z=float(geo.get("hip_z", 0.0)))


def _run_config(label: str, color: str, summary: dict[str, Any], frames: dict[str, Any],
                robots: dict[str, Any]) -> dict[str, Any]:
    """One run for the player; the shapes of its robot go into ``robots`` (by the file's SHA-256 and, other than
    ``all``, the run's ``robot.collision``: once per robot and option)."""
    robot = run_robot(summary)
    a = frame_array(frames, robot)
    own: dict[str, Any] = {}
    desc = run_description(summary) if len(a) else None
    collision = str((summary.get("robot") or {}).get("collision") or "all")
    if desc is not None and (shapes := robot_shapes(desc, collision)) is not None:
        key = desc.sha256 if collision == "all" else f"{desc.sha256}/{collision}"
        robots.setdefault(key, shapes)
        q = np.asarray(frames["q"], dtype=float)[frame_index(frames)]
        own = {"robot": key, "bodies": base64.b64encode(body_poses(desc, q).tobytes()).decode("ascii")}
    circle = None
    if len(a):
        x0, y0 = float(frames["pos"][0][0]), float(frames["pos"][0][1])
        circle = desired_circle(summary, x0, y0, float(frames["rpy"][0][2]))
    end = summary.get("end_reason") or summary.get("status") or ""
    return {"label": label, "color": color, "rate": float(frames["meta"].get("rate_hz", 0)), "frames": len(a),
            "status": str(summary.get("status") or ""), "end": str(end), "end_s": frames["meta"].get("end_s"),
            "circle": circle, "trunk": list(robot.trunk_size), "trunk_centre": list(robot.trunk_centre),
            "foot_radius": robot.foot_radius,
            "terrain": frames["meta"].get("terrain") or {}, **own,
            "data": base64.b64encode(a.tobytes()).decode("ascii")}


def config(runs: list[tuple[str, str, dict[str, Any], dict[str, Any]]], plots: list[dict] | None = None,
           robot: RobotDescription | None = None) -> dict[str, Any]:
    """What the player reads: ``runs`` as (label, colour, summary, frames); ``plots``: the report's plotly
    figures to link (``{"id": div id, "kind": "time" | "top"}``: a line at the replay's time on a plot over time,
    a dot per run on the top view; a click on them moves the replay)."""
    robot = robot or default()
    robots: dict[str, Any] = {}
    cfg_runs = [_run_config(*r, robots) for r in runs]
    terrains: list[dict[str, Any]] = []
    for k, r in enumerate(cfg_runs):
        t = r.pop("terrain")
        for known in terrains:
            if {x: known[x] for x in t} == t:
                known["runs"].append(k)
                break
        else:
            terrains.append({**t, "runs": [k]})
    return {"runs": cfg_runs, "terrains": terrains, "trunk": list(robot.trunk_size),
            "foot_radius": robot.foot_radius, "speeds": list(SPEEDS), "plots": plots or [], "robots": robots}


@cache
def _asset(name: str) -> str:
    return (resources.files("quadturn") / "data" / name).read_text(encoding="utf-8")


def scripts() -> str:
    """The inlined ``<script>`` tags of three.js, its OrbitControls and the player (once per page, after every
    :func:`panel`)."""
    return "".join(f"<script>{_asset(n)}</script>" for n in (*VENDOR, "replay.js"))


CSS = """.qt-replay{margin:1.5em 0}.qt-bar{display:flex;flex-wrap:wrap;gap:.4em 1em;align-items:center;margin:.4em 0}
.qt-bar input[type=range]{flex:1;min-width:14em}.qt-clock{font-variant-numeric:tabular-nums;min-width:12em}
.qt-view{position:relative;width:100%;height:560px;border:1px solid #ddd;background:#f3f5f7}
.qt-view canvas{display:block}.qt-legend span.sw{display:inline-block;width:.9em;height:.9em;margin:0 .3em 0 1em;
vertical-align:-.1em}.qt-replay .note{color:#555;font-size:.9em}"""


def panel(runs: list[tuple[str, str, dict[str, Any], dict[str, Any]]], plots: list[dict] | None = None) -> str:
    """The replay panel's HTML (markup and its data); :func:`scripts` must follow it on the page."""
    cfg = config(runs, plots)
    several = len(cfg["runs"]) > 1
    speeds = "".join(f"<option value='{s:g}'{' selected' if s == 1 else ''}>{s:g}x</option>" for s in SPEEDS)
    cams = "".join(f"<option value='{k}'>follow {html.escape(r['label'])}</option>" for k, r in enumerate(cfg["runs"]))
    legend = "".join(f"<span class='sw' style='background:{r['color']}'></span>{html.escape(r['label'])} "
                     f"<span class='qt-status' data-run='{k}'></span>" for k, r in enumerate(cfg["runs"]))
    side = "<label><input type='checkbox' class='qt-side'> side by side</label>" if several else ""
    data = json.dumps(cfg, separators=(",", ":")).replace("</", "<\\/")
    return (
        "<section class='qt-replay' id='replay'><h2>3D replay</h2>"
        "<div class='qt-bar'><button type='button' class='qt-play'>▶ play</button>"
        f"<label>speed <select class='qt-speed'>{speeds}</select></label>"
        "<input type='range' class='qt-time' min='0' max='1' step='any' value='0' aria-label='time'>"
        "<span class='qt-clock'></span>"
        f"<label>camera <select class='qt-camera'>{cams}<option value='-1'>fixed</option>"
        f"<option value='-2'>overview</option></select></label>{side}</div>"
        "<div class='qt-view'></div>"
        f"<div class='qt-legend'>{legend}</div>"
        "<p class='note'>Drag to orbit, scroll to zoom, right-drag to pan; in the view, space plays or pauses and the "
        "arrow keys step one frame. Trunk and legs from the recorded trunk pose "
        "and joint angles; a foot in contact is orange and ringed on the ground, in swing grey; dashed: the desired "
        "circle; the line on the ground: the trunk's path so far"
        + ("; click a time plot below to jump there, the plots show the replay's time" if plots else "") + "."
        + (" A robot of its own file is drawn with its shapes: visual meshes (decimated), collision primitives "
           "and collision meshes (decimated; see-through where it has visual meshes)." if cfg["robots"] else "")
        + "".join(f" With robot.collision: {c} the primitives drawn are the ones the plant collided with, and the "
                  "see-through meshes; the opaque meshes are the file's visuals, for looks only." for c in
                  sorted({r["collision"] for r in cfg["robots"].values()} - {"all"}))
        + "".join(f" {html.escape(r['note'])}." for r in cfg["robots"].values() if r["note"]) + "</p>"
        f"<script type='application/json' class='qt-replay-data'>{data}</script></section>"
    )


def page(runs: list[tuple[str, str, dict[str, Any], dict[str, Any]]], title: str) -> str:
    """A self-contained HTML page holding only the replay (``quadturn report --replay-only``)."""
    return (HTML_HEAD +
            f"<title>{html.escape(title)}</title><style>body{{font-family:system-ui,sans-serif;margin:1.5em;"
            f"color:#222}}{CSS}</style></head><body><h1>{html.escape(title)}</h1>{panel(runs)}{scripts()}"
            "</body></html>\n")
