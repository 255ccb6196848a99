"""The 3D replay: its forward kinematics against DART's bodies, the frames a run records (own rate, the time series
untouched, the fall), the vendored three.js, and the panel in headless Chromium (drawn where the recorded trunk
is, two times differ, the plots linked, compare overlaid and side by side, --replay-only)."""

from __future__ import annotations

import hashlib
import json
import re
import subprocess
import sys
import time
from pathlib import Path

import browser
import numpy as np
import pytest

from quadturn import models, replay
from quadturn.master.observer import FRAMES_FILE, FrameRecorder, read_frames
from quadturn.plant import Plant
from quadturn.robot import LEGS

ROOT = Path(__file__).resolve().parents[1]
QUADTURN = str(Path(sys.executable).parent / "quadturn")
BODIES = ("hip", "thigh", "shank", "foot")
"""Child bodies of the abduction, hip-pitch and knee joints and the foot: their origins are the replay's points."""


def _q(*args, cwd=ROOT):
    return subprocess.run([QUADTURN, *args], capture_output=True, text=True, cwd=cwd, timeout=600)


def _dart_points(plant: Plant) -> np.ndarray:
    return np.array([[plant.skeleton.getBodyNode(f"{leg}_{b}").getWorldTransform().translation() for b in BODIES]
                     for leg in LEGS])


def test_forward_kinematics_equals_dart_bodies_for_recorded_frames():
    plant = Plant(base_xyz=(0.1, -0.2, 0.55), yaw0=0.7)  # dropped, kicked, pushed: contacts and large tilts
    rec = FrameRecorder(plant, every=7, h=plant.time_step, n_steps=700)
    rng = np.random.default_rng(3)
    amp, phase = 0.5 * np.array(plant.robot.effort_limit), rng.uniform(0, 2 * np.pi, 12)
    expected, rotations = [], []
    for k in range(700):
        if k % 7 == 0:
            rec.record(plant.time)
            expected.append(_dart_points(plant))
            rotations.append(plant._trunk.getWorldTransform().rotation())
        if k == 250:
            plant.push((30.0, 80.0, 0.0), 0.1)
        plant.set_tau(amp * np.sin(0.03 * k + phase))
        plant.step()
    f = rec.frames()
    assert len(f["time"]) == 100 and np.ptp(f["rpy"][:, 0]) > 0.3 and f["contact"].any()
    pts = replay.link_points(f["pos"], f["rpy"], f["q"])
    np.testing.assert_allclose(pts, np.array(expected), rtol=0, atol=1e-9)
    np.testing.assert_allclose(replay.rotation(f["rpy"]), np.array(rotations), rtol=0, atol=1e-9)
    quat = replay.quaternion(f["rpy"])
    x, y, z, w = quat.T
    from_quat = np.stack([np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
                          np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
                          np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1)], -2)
    np.testing.assert_allclose(from_quat, np.array(rotations), rtol=0, atol=1e-9)
    shipped = replay.frame_array(f).reshape(-1, 60)
    np.testing.assert_allclose(shipped[:, 8:56].reshape(-1, 4, 4, 3), np.array(expected), atol=1e-6)


@pytest.fixture(scope="module")
def folders(tmp_path_factory):
    """Two short paper_proposed runs (replay at 25 frames/s with outputs every 0.02 s, and no replay) and the fall of
    paper_fixed_impedance."""
    base = tmp_path_factory.mktemp("replay")
    out = {"on": base / "on", "off": base / "off", "fall": base / "fall"}
    common = ("run", "scenarios/paper_proposed.yaml", "--set", "duration=2.5", "--set", "outputs.interval=0.02", "-q")
    for name, sets in (("on", ("--set", "outputs.replay_rate=25")), ("off", ("--set", "outputs.replay_rate=0"))):
        res = _q(*common, *sets, "--out", str(out[name]))
        assert res.returncode == 0, res.stderr
    res = _q("run", "scenarios/paper_fixed_impedance.yaml", "-q", "--out", str(out["fall"]))
    assert res.returncode == 0, res.stderr
    return out


def test_frames_have_their_own_rate_and_leave_the_time_series_alone(folders):
    on, off = folders["on"], folders["off"]
    assert (on / "timeseries.csv").read_bytes() == (off / "timeseries.csv").read_bytes()
    assert not (off / FRAMES_FILE).exists() and "replay" not in json.loads((off / "summary.json").read_text())["files"]
    f = read_frames(on / FRAMES_FILE)
    assert json.loads((on / "summary.json").read_text())["files"]["replay"] == FRAMES_FILE
    np.testing.assert_allclose(np.diff(f["time"][:-1]), 0.04, atol=1e-12)  # and the state the run ended in:
    assert f["time"][0] == 0 and f["time"][-2:].tolist() == pytest.approx([2.48, 2.5])
    assert f["meta"]["rate_hz"] == pytest.approx(25) and f["meta"]["end_s"] == pytest.approx(2.5)
    assert f["q"].shape == (len(f["time"]), 12) and f["contact"].shape == (len(f["time"]), 4)
    csv = np.loadtxt(on / "timeseries.csv", delimiter=",", skiprows=1)
    rows = np.searchsorted(csv[:, 0], f["time"][:10])
    np.testing.assert_allclose(csv[rows, 1:4], f["pos"][:10], rtol=1e-8)  # the same plant state as the CSV rows
    assert f["meta"]["terrain"]["boxes"] and f["meta"]["terrain"]["ground_top"] == pytest.approx(0.0)


def test_the_fall_ends_low_and_tilted(folders):
    s = json.loads((folders["fall"] / "summary.json").read_text())
    f = read_frames(folders["fall"] / FRAMES_FILE)
    assert s["status"] == "fell" and f["meta"]["end_s"] == pytest.approx(s["sim_time_s"])
    assert s["sim_time_s"] < f["time"][-1] <= s["sim_time_s"] + 1.0  # then the plant alone, motors off, to the impact
    up_z = replay.rotation(f["rpy"][-1:])[0, 2, 2]
    assert f["pos"][-1, 2] < 0.25 and up_z < np.cos(0.5), (f["pos"][-1], f["rpy"][-1])  # standing: 0.38 m, level


def test_vendored_three_js_is_the_pinned_npm_file():
    table = (ROOT / "modules" / "quadturn" / "data" / "three.md").read_text()
    pins = dict(re.findall(r"\| `([^`]+)` \| npm `three@0\.147\.0`[^|]*\| `([0-9a-f]{64})` \|", table))
    assert set(pins) == {"three.min.js", "OrbitControls.js", "three-LICENSE"}
    for name, digest in pins.items():
        assert hashlib.sha256((ROOT / "modules" / "quadturn" / "data" / name).read_bytes()).hexdigest() == digest


chromium = pytest.mark.skipif(not browser.available(), reason="chromium/chromium-driver not installed")


def _bluish(rgb) -> bool:
    r, g, b = (int(v) for v in rgb)
    return b - r > 60 and b > g


def _show(s: browser.Session, f: dict, i: int) -> tuple[dict, np.ndarray]:
    """Set the replay to frame ``i`` of ``f``; where the panel's camera puts the recorded trunk position, and the
    screenshot."""
    p = s.js("const r = window.quadturnReplay; r.setTime(arguments[0]); return r.project(0, arguments[1]);",
             float(f["time"][i]), [float(v) for v in f["pos"][i]])
    time.sleep(0.2)
    return p, browser.png_rgb(s.screenshot())


@pytest.mark.slow
@chromium
def test_replay_draws_the_robot_where_the_frames_say(folders, tmp_path):
    with browser.chromium(tmp_path / "profile") as s:
        s.open(folders["on"] / "report.html")
        s.wait("return window.quadturnReplay && window.quadturnReplay.ready")
        s.js("document.getElementById('replay').scrollIntoView(); window.quadturnReplay.setCamera('fixed');")
        f = read_frames(folders["on"] / FRAMES_FILE)
        (p1, a1), (p2, a2) = _show(s, f, 10), _show(s, f, 60)
        assert not s.errors(), s.errors()
        view = (slice(int(p1["top"]), int(p1["top"] + p1["height"])), slice(int(p1["left"]),
                                                                            int(p1["left"] + p1["width"])))
        for p, img in ((p1, a1), (p2, a2)):
            x, y = round(p["x"]), round(p["y"])
            assert _bluish(img[y, x]), (p, img[y, x])
        assert abs(p1["x"] - p2["x"]) + abs(p1["y"] - p2["y"]) > 20, (p1, p2)
        for p in (p1, p2):  # the pictures differ where the robot is, at either time
            x, y = round(p["x"]), round(p["y"])
            patch = (slice(y - 15, y + 16), slice(x - 15, x + 16))
            assert np.abs(a1[patch].astype(int) - a2[patch].astype(int)).sum(axis=2).max() > 100
        assert (a1[view] != a2[view]).any(axis=2).mean() < 0.2  # a fixed camera: the rest stays

        state = s.js("const r = window.quadturnReplay; r.setTime(1.0); return [r.trunk(0), r.time()];")
        i = int(np.argmin(np.abs(f["time"] - 1.0)))
        np.testing.assert_allclose(state[0]["pos"], f["pos"][i], atol=1e-6)
        s.js("const r = window.quadturnReplay; r.setTime(0); r.setSpeed(0.25); r.play();"
             "window.qtStart = performance.now();")
        time.sleep(1.5)
        playing, t, wall = s.js("const r = window.quadturnReplay; return [r.playing(), r.time(),"
                                "(performance.now() - window.qtStart) / 1000];")
        # never ahead of 0.25x the page's clock; behind it by what late software frames cost on a loaded machine
        # (replay.js caps a frame's step at 1 s; measured 1.10 s of 1.13 after 5.2 s at load 7), at least 40 % of it
        assert playing and 0.4 * 0.25 * wall < t <= 0.25 * wall + 1e-6, (t, wall)


@pytest.mark.slow
@chromium
def test_replay_and_plots_share_a_time_cursor(folders, tmp_path):
    with browser.chromium(tmp_path / "profile") as s:
        s.open(folders["on"] / "report.html")
        s.wait("return window.quadturnReplay && window.quadturnReplay.ready && "
               "!!document.getElementById('fig1')._fullLayout")
        s.js("document.getElementById('fig1').emit('plotly_click', {points: [{x: 1.7}]});")
        assert s.js("return window.quadturnReplay.time();") == pytest.approx(1.7)
        lefts = []
        for t in (0.5, 1.7):
            line = s.js("window.quadturnReplay.setTime(arguments[0]);"
                        "const m = document.querySelector('#fig2 .qt-cursor'), fl = document.getElementById('fig2')"
                        "._fullLayout; return [+m.dataset.t, m.style.display, parseFloat(m.style.left), fl._size.l,"
                        "fl._size.l + fl._size.w];", t)
            assert line[0] == pytest.approx(t) and line[1] == "block" and line[3] < line[2] < line[4], line
            lefts.append(line[2])
        assert lefts[1] - lefts[0] > 50  # the line moves with the replay's time
        dots = s.js("return [...document.querySelectorAll('#fig0 .qt-cursor')].map(m => m.style.display);")
        assert dots == ["block"]
        s.js("const gd = document.getElementById('fig0'); const tr = gd._fullData.find(d => d.customdata);"
             "gd.emit('plotly_click', {points: [{x: 0, customdata: tr.customdata[40]}]});")
        t = s.js("return window.quadturnReplay.time();")
        csv = np.loadtxt(folders["on"] / "timeseries.csv", delimiter=",", skiprows=1, usecols=0)
        assert t == pytest.approx(csv[40])
        assert not s.errors(), s.errors()


@pytest.mark.slow
@chromium
def test_compare_overlays_runs_on_one_clock_and_replay_only(folders, tmp_path):
    both = tmp_path / "both.html"
    res = _q("report", str(folders["on"]), str(folders["fall"]), "--out", str(both))
    assert res.returncode == 0, res.stderr
    only = tmp_path / "only.html"
    res = _q("report", str(folders["fall"]), "--replay-only", "--out", str(only))
    assert res.returncode == 0, res.stderr
    html = only.read_text()
    assert "plotly.js" not in html and "<script src=" not in html and "quadturnReplay" in html
    assert only.stat().st_size < 1_000_000
    with browser.chromium(tmp_path / "profile") as s:
        s.open(both)
        s.wait("return window.quadturnReplay && window.quadturnReplay.ready")
        got = s.js("const r = window.quadturnReplay; r.setTime(2.0); return [r.runs, r.duration, r.trunk(0).index,"
                   "r.trunk(1).index, r.frameTime(0, r.trunk(0).index), r.frameTime(1, r.trunk(1).index)];")
        assert got[0] == 2 and got[1] > 3 and got[4] == pytest.approx(2.0, abs=0.04) and got[5] == pytest.approx(2.0,
                                                                                                                abs=0.04)
        keys = s.js("const r = window.quadturnReplay; r.setTime(1.0); const key = k => r.canvas.dispatchEvent("
                    "new KeyboardEvent('keydown', {key: k})); key('ArrowRight'); const t = r.time(); key(' ');"
                    "const p = r.playing(); key(' '); return [t, p, r.playing()];")
        rate = read_frames(folders["on"] / FRAMES_FILE)["meta"]["rate_hz"]
        assert keys[0] == pytest.approx(1.0 + 1 / rate, abs=1e-6) and keys[1] and not keys[2], keys  # one frame on
        s.js("document.getElementById('replay').scrollIntoView(); window.quadturnReplay.setSideBySide(true);"
             "window.quadturnReplay.setCamera('overview'); window.quadturnReplay.setTime(2.2);")
        img = browser.png_rgb(s.screenshot())
        assert img.std() > 10
        assert not s.errors(), s.errors()
        s.open(only)
        s.wait("return window.quadturnReplay && window.quadturnReplay.ready")
        end = s.js("const r = window.quadturnReplay; r.setTime(r.duration); return r.trunk(0);")
        assert end["pos"][2] < 0.25 and end["tilt"] > 0.5, end  # the fall, visible in the panel
        assert not s.errors(), s.errors()


ROBOTS = ("a1", "solo12", "anymal_c")


@pytest.mark.slow
@chromium
@pytest.mark.skipif(not models.example_robot_data(), reason=f"example-robot-data is not installed ({models.INSTALL})")
@pytest.mark.parametrize("name", ROBOTS)
def test_replay_draws_another_robot_with_its_own_geometry(name, tmp_path):
    """A straight trot of each example-robot-data robot: the frames are its legs (the description's FK), the
    panel draws its trunk box and feet, and the trunk is where the camera projects the recorded position."""
    out = tmp_path / name
    res = _q("run", "scenarios/straight_trot.yaml", "--set", "duration=1.5", "--set", f"robot.model={name}",
             "--set", "outputs.replay_rate=25", "-q", "--out", str(out))
    assert res.returncode == 0, res.stderr
    robot = models.resolve(name)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["robot"]["description"]["sha256"] == robot.sha256
    f = read_frames(out / FRAMES_FILE)
    rows = replay.frame_array(f, replay.run_robot(summary))
    np.testing.assert_array_equal(rows, replay.frame_array(f, robot))  # the summary's geometry is the description's
    assert not np.array_equal(rows, replay.frame_array(f))  # not the default robot's legs
    local = replay.leg_points(f["q"][:1], robot)[0]
    np.testing.assert_allclose(local[:, 0, 0], [robot.hip_x, robot.hip_x, -robot.hip_x, -robot.hip_x], atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(local[:, 3] - local[:, 2], axis=1), robot.shank, atol=1e-9)
    own = replay.robot_shapes(robot)
    _check_own_shapes(robot, own, f)
    with browser.chromium(tmp_path / "profile") as s:
        s.open(out / "report.html")
        s.wait("return window.quadturnReplay && window.quadturnReplay.ready")
        s.js("document.getElementById('replay').scrollIntoView(); window.quadturnReplay.setCamera('fixed');")
        cfg = s.js("return JSON.parse(document.querySelector('.qt-replay-data').textContent);")
        run = cfg["runs"][0]
        assert run["trunk"] == pytest.approx(list(robot.trunk_size)) and run["foot_radius"] == robot.foot_radius
        assert run["robot"] == robot.sha256 and len(cfg["robots"][robot.sha256]["shapes"]) == len(own["shapes"])
        assert s.js("return window.quadturnReplay.shapes(0);") == len(own["shapes"])  # each one drawn
        p, img = _show(s, f, 20)
        assert not s.errors(), s.errors()
        assert _bluish(img[round(p["y"]), round(p["x"])]), (p, img[round(p["y"]), round(p["x"])])


def _urdf_counts(robot) -> tuple[int, int, int]:
    """(collision primitives, visual meshes, collision meshes) of the robot's file, read from its XML."""
    import xml.etree.ElementTree as ET

    root = ET.parse(robot.urdf_path).getroot()
    prims = sum(1 for c in root.iter("collision") for g in c.iter("geometry")
                for k in g if k.tag in ("box", "sphere", "cylinder", "capsule"))
    meshes = sum(1 for v in root.iter("visual") for g in v.iter("geometry") for k in g if k.tag == "mesh")
    collision = sum(1 for c in root.iter("collision") for g in c.iter("geometry") for k in g if k.tag == "mesh")
    return prims, meshes, collision


def _check_own_shapes(robot, own, frames) -> None:
    """The file's shapes, each once (counted from its XML: primitives, visual meshes, collision meshes), the meshes
    decimated to the budget, and every foot sphere where the leg FK puts the foot: body pose (trunk frame) composed
    with the sphere's place on its body."""
    prims, meshes, collision = _urdf_counts(robot)
    kinds = [(s["kind"], s["visual"]) for s in own["shapes"]]
    assert len(kinds) - kinds.count(("mesh", True)) - kinds.count(("mesh", False)) == prims and not own["note"]
    assert kinds.count(("mesh", True)) == meshes and kinds.count(("mesh", False)) == collision
    assert sum(m["faces"] for m in own["meshes"]) <= replay.MESH_FACES
    assert {s["mesh"] for s in own["shapes"] if s["kind"] == "mesh"} == set(range(len(own["meshes"])))
    _check_own_spheres(robot, own, frames)


def _check_own_spheres(robot, own, frames) -> None:
    """Every foot sphere of ``own`` where the leg FK puts the foot: body pose (trunk frame) composed with the
    sphere's place on its body."""
    q = frames["q"][::5]
    poses = replay.body_poses(robot, q).reshape(len(q), 12, replay.POSE_FLOATS).astype(float)
    feet = replay.leg_points(q, robot)[:, :, 3]
    spheres = [s for s in own["shapes"] if s["kind"] == "sphere" and s["size"] == [robot.foot_radius]]
    for s in spheres:
        leg = (s["body"] - 1) // 3
        assert s["body"] == 3 * leg + 3  # on the body the knee moves
        for k in range(len(q)):
            x, y, z, w = poses[k, s["body"] - 1, 3:]
            rot = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
            np.testing.assert_allclose(poses[k, s["body"] - 1, :3] + rot @ np.array(s["pose"][:3]), feet[k, leg],
                                       atol=2e-6)
    assert len(spheres) in (0, 4)


def test_the_default_robot_is_drawn_as_before_and_meshes_need_trimesh(monkeypatch):
    """HUNTER's file has only its trunk box and foot spheres: the player's own drawing, nothing added to a report.
    Without trimesh a robot's visual meshes are left out with a note, its collision primitives stay."""
    from quadturn.robot import default

    assert replay.robot_shapes(default()) is None
    if not models.example_robot_data():
        pytest.skip(f"example-robot-data is not installed ({models.INSTALL})")
    robot = models.resolve("a1")
    with_meshes = replay.robot_shapes(robot)
    replay.robot_shapes.cache_clear()
    monkeypatch.setitem(sys.modules, "trimesh", None)
    try:
        without = replay.robot_shapes(robot)
    finally:
        replay.robot_shapes.cache_clear()
    assert "trimesh is not installed" in without["note"] and not without["meshes"]
    assert [s for s in with_meshes["shapes"] if s["kind"] != "mesh"] == without["shapes"]


@pytest.mark.skipif(not models.example_robot_data(), reason=f"example-robot-data is not installed ({models.INSTALL})")
@pytest.mark.parametrize("name", [*ROBOTS, "go2", "hyq"])
def test_a_robots_shapes_add_at_most_5_mb_to_a_60_s_report(name):
    """What a robot adds to a report: its shapes once and its 12 body poses per frame, for 60 s at the default 30
    frames/s (base64, as the page holds them)."""
    robot = models.resolve(name)
    shapes = len(json.dumps(replay.robot_shapes(robot), separators=(",", ":")))
    frames = 60 * 30 + 1
    poses = 4 * -(-frames * 12 * replay.POSE_FLOATS * 4 // 3)
    assert shapes + poses < 5_000_000, (shapes, poses)


def _file_primitives(robot, links) -> int:
    """Collision primitives of the file's ``links``, read from its XML."""
    import xml.etree.ElementTree as ET

    return sum(1 for link in ET.parse(robot.urdf_path).getroot().iter("link") if link.get("name") in links
               for c in link.iter("collision") for g in c.iter("geometry")
               for k in g if k.tag in ("box", "sphere", "cylinder", "capsule"))


@pytest.mark.slow
@pytest.mark.skipif(not models.example_robot_data(), reason=f"example-robot-data is not installed ({models.INSTALL})")
def test_replay_draws_the_collision_shapes_the_run_used(tmp_path):
    """With ``robot.collision: feet_and_trunk`` the replay's primitives are the file's on the feet and the trunk
    only, with ``primitives`` the description's trunk box and foot spheres (where the leg FK puts the feet); the
    visual meshes stay, marked visual, and the page says what each is; the report of such a run holds those shapes
    and draws each."""
    robot = models.resolve("a1")
    every = replay.robot_shapes(robot)
    visuals = [s for s in every["shapes"] if s["visual"]]
    assert visuals and all(s["kind"] == "mesh" for s in visuals) and every["collision"] == "all"
    feet_trunk = replay.robot_shapes(robot, "feet_and_trunk")
    prims = [s for s in feet_trunk["shapes"] if not s["visual"]]
    kept = {leg.foot_body for leg in robot.legs} | set(robot.trunk_bodies)
    assert 0 < len(prims) == _file_primitives(robot, kept) < len(every["shapes"]) - len(visuals)
    assert {s["body"] for s in prims} <= {0, 3, 6, 9, 12}
    assert [s for s in feet_trunk["shapes"] if s["visual"]] == visuals and feet_trunk["meshes"] == every["meshes"]
    own = replay.robot_shapes(robot, "primitives")
    prims = [s for s in own["shapes"] if not s["visual"]]
    assert sorted((s["kind"], s["body"], tuple(s["size"])) for s in prims) == sorted(
        [("box", 0, tuple(robot.trunk_size))] + [("sphere", b, (robot.foot_radius,)) for b in (3, 6, 9, 12)])
    out = tmp_path / "run"
    res = _q("run", "scenarios/straight_trot.yaml", "--set", "duration=0.5", "--set", "robot.model=a1",
             "--set", "robot.collision=primitives", "--set", "outputs.replay_rate=25", "-q", "--out", str(out))
    assert res.returncode == 0, res.stderr
    page = (out / "report.html").read_text()
    cfg = json.loads(re.search(r"class='qt-replay-data'>(.*?)</script>", page, re.S).group(1).replace("<\\/", "</"))
    key = f"{robot.sha256}/primitives"
    assert cfg["runs"][0]["robot"] == key and list(cfg["robots"]) == [key]
    assert cfg["robots"][key]["shapes"] == own["shapes"]
    assert "With robot.collision: primitives the primitives drawn are the ones the plant collided with" in page
    f = read_frames(out / FRAMES_FILE)
    _check_own_spheres(robot, own, f)
    if browser.available():
        with browser.chromium(tmp_path / "profile") as s:
            s.open(out / "report.html")
            s.wait("return window.quadturnReplay && window.quadturnReplay.ready")
            assert s.js("return window.quadturnReplay.shapes(0);") == len(own["shapes"])
            assert not s.errors(), s.errors()


def _xml_mesh_bodies(robot) -> tuple[list[int], set[str]]:
    """From the file's XML alone: the body (0 the trunk, 1-12 the leg bodies in quadturn's order) of each collision
    mesh, sorted, and every mesh file named (visual or collision): a link's body is the link a chain of fixed joints
    hangs it from."""
    import xml.etree.ElementTree as ET

    root = ET.parse(robot.urdf_path).getroot()
    parent = {j.find("child").get("link"): (j.find("parent").get("link"), j.get("type"), j.get("name"))
              for j in root.iter("joint")}
    moving = {name: k + 1 for k, name in enumerate(robot.file_joint_names)}

    def body(link: str) -> int:
        while link in parent:
            up, kind, joint = parent[link]
            if kind != "fixed":
                return moving[joint]
            link = up
        return 0

    bodies = sorted(body(link.get("name")) for link in root.iter("link") for c in link.iter("collision")
                    for g in c.iter("geometry") for k in g if k.tag == "mesh")
    files = {k.get("filename") for k in root.iter("mesh")}
    return bodies, files


@pytest.mark.slow
@chromium
@pytest.mark.skipif(not models.example_robot_data(), reason=f"example-robot-data is not installed ({models.INSTALL})")
@pytest.mark.parametrize("name", ["go2", "solo12"])
def test_collision_meshes_are_drawn_as_collision_shapes(name, tmp_path):
    """go2's and solo12's file give their legs and trunk collision meshes (the plant collides with them by default):
    the replay holds each, on the body the XML hangs it from, each mesh file once (solo12's collision meshes are its
    visual files, go2's their own convex ones), and headless Chromium draws every shape, the collision meshes
    see-through over the opaque visual ones. A 0.5 s run (go2 is an evaluation robot of issue 28: the run only has to
    run)."""
    robot = models.resolve(name)
    own = replay.robot_shapes(robot)
    bodies, files = _xml_mesh_bodies(robot)
    collision = [s for s in own["shapes"] if s["kind"] == "mesh" and not s["visual"]]
    assert sorted(s["body"] for s in collision) == bodies and len(bodies) > 0
    assert len(own["meshes"]) == len(files) and sum(m["faces"] for m in own["meshes"]) <= replay.MESH_FACES
    visual_files = {s["mesh"] for s in own["shapes"] if s["kind"] == "mesh" and s["visual"]}
    assert ({s["mesh"] for s in collision} == visual_files) == (name == "solo12")
    out = tmp_path / name
    res = _q("run", "scenarios/straight_trot.yaml", "--set", "duration=0.5", "--set", f"robot.model={name}",
             "--set", "outputs.replay_rate=25", "-q", "--out", str(out))
    assert res.returncode == 0, res.stderr
    page = (out / "report.html").read_text()
    cfg = json.loads(re.search(r"class='qt-replay-data'>(.*?)</script>", page, re.S).group(1).replace("<\\/", "</"))
    assert cfg["robots"][robot.sha256]["shapes"] == own["shapes"] and "collision meshes (decimated" in page
    f = read_frames(out / FRAMES_FILE)
    with browser.chromium(tmp_path / "profile") as s:
        s.open(out / "report.html")
        s.wait("return window.quadturnReplay && window.quadturnReplay.ready")
        s.js("document.getElementById('replay').scrollIntoView(); window.quadturnReplay.setCamera('fixed');")
        assert s.js("return window.quadturnReplay.shapes(0);") == len(own["shapes"])
        assert s.js("return window.quadturnReplay.seeThrough(0);") == sum(1 for x in own["shapes"] if not x["visual"])
        p, img = _show(s, f, 10)
        assert not s.errors(), s.errors()
        assert _bluish(img[round(p["y"]), round(p["x"])]), (p, img[round(p["y"]), round(p["x"])])
