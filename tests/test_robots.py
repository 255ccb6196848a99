"""Any quadruped from its URDF (issue 27): the description derived from the structure against numbers read by hand
from each file, leg FK/IK against DART's forward kinematics, a straight trot of 20 s per robot, a robot of one's own
written here, and the bad models refused with exit 2 naming the file and what."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from quadturn import models
from quadturn.robot import FORE, KNEE_BACK, KNEE_FORWARD, SIDE, RobotError, default, default_urdf, describe
from quadturn.variants import variant

QUADTURN = str(Path(sys.executable).parent / "quadturn")
ROOT_BASE = Path(__file__).resolve().parents[1] / "scenarios" / "_base.yaml"
HAVE_ERD = models.example_robot_data() is not None
needs_erd = pytest.mark.skipif(not HAVE_ERD, reason=f"example-robot-data is not installed ({models.INSTALL})")

# Read by hand from each file (joint origins, foot sphere): a1.urdf, solo12.urdf, anymal.urdf (ANYmal C simple).
BY_HAND = {
    "a1": dict(hip_x=0.1805, hip_y=0.047, abd_offset=0.0838, thigh=0.2, shank=0.2, foot_radius=0.02,
               knees=(KNEE_BACK,) * 4, offsets=(0.0, 0.0, 0.0)),
    "solo12": dict(hip_x=0.1946, hip_y=0.0875, abd_offset=0.014 + 0.03745 + 0.008, thigh=0.16, shank=0.16,
                   knees=(KNEE_BACK, KNEE_BACK, KNEE_FORWARD, KNEE_FORWARD), offsets=(0.0, 0.0, 0.0)),
    # HAA at x 0.2999, HFE 0.0599 further along the abduction axis; lateral 0.08381 + 0.1003 + 0.01305; the knee
    # 0.285 below the HFE; the foot sphere 0.0225 above the foot frame at (0.08795, -0.33797) from the knee.
    "anymal_c": dict(hip_x=0.2999 + 0.0599, hip_y=0.104, abd_offset=0.08381 + 0.1003 + 0.01305, thigh=0.285,
                     shank=math.hypot(0.08795, 0.33797 - 0.0225), foot_radius=0.03,
                     knees=(KNEE_BACK, KNEE_BACK, KNEE_FORWARD, KNEE_FORWARD),
                     offsets=(0.0, 0.0, -math.atan2(0.08795, 0.33797 - 0.0225))),
}


# hyq_no_sensors.urdf, read by hand: each HAA joint at (+-0.3735, +-0.207, 0), turned by rpy (0, pi/2, pi) on the left
# (its z axis along the trunk's -x) and (0, pi/2, 0) on the right (+x); the HFE joint 0.08 along the HAA frame's x,
# which is the trunk's -z: 0.08 below the abduction axis; the KFE 0.35 and the foot frame 0.346 further along the
# leg, all in the leg's plane through the abduction axis (no lateral offset); foot spheres of radius 0.02175; the
# fore knees' limits [-2.443, -0.349] (back), the hind ones' [0.349, 2.443] (forward). The file writes pi/2 with 12
# digits (1.57079632679): positions carry 0.08 x 5e-12 of it, hence 1e-9 rather than 1e-12. HyQ is not a tuning
# robot of issue 28: its tests check its geometry, kinematics and FMU and that a 1 s run runs, no locomotion.
HYQ = dict(hip_x=0.3735, hip_y=0.207, hip_drop=0.08, abd_offset=0.0, thigh=0.35, shank=0.346, foot_radius=0.02175,
           knees=(KNEE_BACK, KNEE_BACK, KNEE_FORWARD, KNEE_FORWARD))


def _run(*args, cwd=None, timeout=600):
    return subprocess.run([QUADTURN, *args], capture_output=True, text=True, cwd=cwd, timeout=timeout)


def test_default_robot_derived_from_structure():
    r = default()
    assert (r.hip_x, r.hip_y, r.abd_offset, r.thigh, r.shank, r.foot_radius) == (0.3, 0.125, 0.05, 0.22, 0.22, 0.02)
    assert r.total_mass == pytest.approx(24.0, abs=1e-12) and r.trunk_mass == 18.0 and r.trunk_size == (0.6, 0.25, 0.1)
    assert r.knees == (KNEE_BACK,) * 4
    assert r.signs == (1.0,) * 12 and r.offsets == (0.0,) * 12
    assert r.file_joint_names[:3] == ["LF_abd", "LF_hip_pitch", "LF_knee"]
    assert r.body_width == pytest.approx(0.35) and r.body_length == 0.6


@needs_erd
@pytest.mark.parametrize("name", sorted(BY_HAND))
def test_geometry_against_numbers_read_from_the_file(name):
    r = models.resolve(name)
    want = BY_HAND[name]
    for key in ("hip_x", "hip_y", "abd_offset", "thigh", "shank", "foot_radius"):
        if key in want:
            assert getattr(r, key) == pytest.approx(want[key], abs=1e-12), key
    assert r.knees == want["knees"]
    for leg in r.legs:
        assert leg.signs == (1.0, 1.0, 1.0)
        fore = FORE[leg.name]
        assert leg.offsets == pytest.approx((0.0, 0.0, fore * want["offsets"][2]), abs=1e-12)


@needs_erd
def test_hyq_geometry_against_numbers_read_from_the_file():
    """HyQ's hip-pitch joints sit 0.08 m below its abduction axes: the description carries the drop, the rest as
    for every robot; its left abduction axes are the trunk's -x (sign -1), the mass is the file's."""
    r = models.resolve("hyq")
    for key in ("hip_x", "hip_y", "hip_drop", "abd_offset", "thigh", "shank", "foot_radius"):
        assert getattr(r, key) == pytest.approx(HYQ[key], abs=1e-9), key
    assert r.hip_z == 0.0 and r.knees == HYQ["knees"]
    for leg in r.legs:
        assert leg.signs == (-SIDE[leg.name], 1.0, 1.0) and leg.offsets == pytest.approx((0.0,) * 3, abs=1e-11)
        assert leg.joints == tuple(f"{leg.name.lower()}_{j}_joint" for j in ("haa", "hfe", "kfe"))
        assert leg.foot_body == f"{leg.name.lower()}_foot"
    root = ET.parse(r.urdf_path).getroot()
    assert r.total_mass == pytest.approx(sum(float(m.get("value")) for m in root.iter("mass")), abs=1e-9)
    lf = [j for j in root.iter("joint") if j.get("name") == "lf_kfe_joint"][0].find("limit")
    assert (r.joint_lower[2], r.joint_upper[2]) == (float(lf.get("lower")), float(lf.get("upper")))
    assert r.body_width == pytest.approx(2 * 0.207, abs=1e-9) and r.body_length == pytest.approx(0.747, abs=1e-9)
    # the stance is below the abduction axis: the same leg below the hip-pitch joint as any robot's, plus the drop
    assert r.nominal_stance == pytest.approx(0.818181818181818 * (0.35 + 0.346) + 0.08, abs=1e-9)
    q = r.nominal_q(r.nominal_stance)
    l1, l2 = r.thigh, r.shank
    for j in range(4):
        hip, knee = q[3 * j + 1], q[3 * j + 2]
        assert q[3 * j] == 0.0 and -l1 * math.cos(hip) - l2 * math.cos(hip + knee) == pytest.approx(
            -(r.nominal_stance - r.hip_drop), abs=1e-12)
        assert -l1 * math.sin(hip) - l2 * math.sin(hip + knee) == pytest.approx(0.0, abs=1e-12)


def _foot_in_trunk(plant, robot, q):
    pos = plant.skeleton.getPositions()
    pos[:6] = 0.0
    pos[plant._idx] = q
    plant.skeleton.setPositions(pos)
    return np.array([bn.getWorldTransform().multiply(np.array(leg.foot_point)) for bn, leg in
                     zip(plant._feet, robot.legs, strict=True)])


@pytest.mark.parametrize("name", ["hunter", *([*sorted(BY_HAND), "hyq"] if HAVE_ERD else [])])
def test_leg_fk_and_ik_match_dart(name):
    """Joint angles drawn over each leg's workspace (inside the limits, on the leg's knee branch): the controller's
    leg FK (CasADi, and numpy as the replay draws it) equals DART's foot position to 1e-9, and the IK returns the
    angles where the foot is below the abduction axis (the IK's branch) and inside its reach (HyQ: the hip-pitch
    joint 0.08 m below that axis)."""
    _check_fk_ik(models.resolve(name))


def test_a_leg_with_raised_hips_and_a_hip_drop_of_its_own_matches_dart(tmp_path):
    """HUNTER's file with its abduction joints 0.03 m above the trunk origin and its hip-pitch joints 0.04 m below
    the abduction axes (a leg like HyQ's, written here): the description reads both, and the FK/IK checks hold."""
    text = _hunter_text()
    for side in ("0.125", "-0.125"):
        text = text.replace(f'<origin xyz="0.3 {side} 0" rpy="0 0 0"/>', f'<origin xyz="0.3 {side} 0.03" rpy="0 0 0"/>')
        text = text.replace(f'<origin xyz="-0.3 {side} 0" rpy="0 0 0"/>',
                            f'<origin xyz="-0.3 {side} 0.03" rpy="0 0 0"/>')
    for side in ("0.05", "-0.05"):
        text = text.replace(f'<origin xyz="0 {side} 0" rpy="0 0 0"/>', f'<origin xyz="0 {side} -0.04" rpy="0 0 0"/>')
    robot = describe(_write(tmp_path, text, "dropped.urdf"))
    assert (robot.hip_z, robot.hip_drop, robot.thigh, robot.shank) == (0.03, 0.04, 0.22, 0.22)
    assert robot.nominal_stance == pytest.approx(0.818181818181818 * 0.44 + 0.04, abs=1e-12)
    _check_fk_ik(robot)


def _check_fk_ik(robot) -> None:
    from quadturn.controller.kinematics import leg_functions
    from quadturn.plant import Plant
    from quadturn.replay import leg_points

    plant = Plant(robot=robot, native=False)
    rng = np.random.default_rng(27)
    lo, hi = np.array(robot.joint_lower), np.array(robot.joint_upper)
    for _ in range(50):
        q = []
        for leg in robot.legs:
            abd = rng.uniform(max(lo[0], -0.5), min(hi[0], 0.5))
            knee = leg.knee * rng.uniform(0.3, 2.4)
            hip = rng.uniform(-1.0, 1.0)
            q += [abd, hip, knee]
        q = np.clip(np.array(q), lo, hi)
        feet = _foot_in_trunk(plant, robot, q)
        # the numpy path of the same FK (the replay's legs)
        np.testing.assert_allclose(leg_points(q[None], robot)[0, :, 3], feet, atol=1e-9, rtol=0)
        for j, leg in enumerate(robot.legs):
            side = SIDE[leg.name]
            fk, ik, _ = leg_functions(robot.thigh, robot.shank, robot.abd_offset, side, leg.knee, robot.hip_drop)
            hip = np.array([FORE[leg.name] * robot.hip_x, side * robot.hip_y, robot.hip_z])
            p = np.asarray(fk(q[3 * j: 3 * j + 3])).ravel() + hip
            np.testing.assert_allclose(p, feet[j], atol=1e-9, rtol=0)
            back, clamped = ik(p - hip)
            q1, q2 = q[3 * j + 1], q[3 * j + 2]
            below = -robot.thigh * math.cos(q1) - robot.shank * math.cos(q1 + q2) - robot.hip_drop < 0  # z' < 0
            if float(clamped) == 0.0 and abs(q2) > 1e-6 and below:
                np.testing.assert_allclose(np.asarray(back).ravel(), q[3 * j: 3 * j + 3], atol=1e-9, rtol=0)


TROT = """description: "straight trot"
base: _base.yaml
duration: 20
terrain: {kind: flat}
robot: {model: MODEL}
fmus: {ctrl: {parameters: {mode: 2, turn_dir: 0}}}
outputs: {replay_rate: 0}
"""


def _trot(tmp_path, model: str, name: str = "trot") -> dict:
    scen = tmp_path / f"{name}.yaml"
    scen.write_text(TROT.replace("MODEL", model))
    out = tmp_path / f"{name}_out"
    res = _run("run", str(scen), "--out", str(out))
    assert res.returncode == 0, res.stderr[-2000:]
    summary = json.loads((out / "summary.json").read_text())
    ts = np.genfromtxt(out / "timeseries.csv", delimiter=",", names=True)
    return summary, ts


@pytest.mark.slow
@needs_erd
@pytest.mark.parametrize("name", sorted(BY_HAND))
def test_straight_trot_20s_without_falling(tmp_path, name):
    summary, ts = _trot(tmp_path, name)
    # issue 26's stuck status: a1 ran the 20 s standing but from 10.73 s gained less than 10 % of the stride per
    # period (progress 1.09 m along its heading, path 5.24 m): it trots, but not straight on
    assert summary["status"] in ("completed", "stuck") and summary["sim_time_s"] == 20.0, summary.get("message")
    assert summary["distance_m"] > 1.0  # it walks, not only stands
    z = ts[ts.dtype.names[3]]  # plant.pos[3]
    r = models.resolve(name)
    assert z.min() > 0.5 * r.leg_length * 0.818


def _own_robot(folder: Path) -> Path:
    """HUNTER with 25 % longer shanks, 40 % more trunk mass, the hind knees forward and joint names of its own."""
    names: dict[str, str] = {}

    def rename(name: str) -> str:
        names[name] = f"j{len(names):02d}_{name.partition('_')[0].lower()}"
        return names[name]

    return variant(folder / "own.urdf", "own", length={"shank": 1.25}, mass={"trunk": 1.4},
                   hind_knees_forward=True, rename=rename)


@pytest.mark.slow
def test_a_robot_of_ones_own_runs_with_no_code_change(tmp_path):
    path = _own_robot(tmp_path)
    r = describe(path)
    assert r.shank == pytest.approx(0.275, abs=1e-12) and r.thigh == 0.22
    assert r.trunk_mass == pytest.approx(25.2, abs=1e-12)
    assert r.knees == (KNEE_BACK, KNEE_BACK, KNEE_FORWARD, KNEE_FORWARD)
    assert r.legs[2].joints[0].startswith("j") and r.legs[2].joints[0].endswith("_lh")
    shown = _run("robot", "show", str(path))
    assert shown.returncode == 0, shown.stderr
    assert "knee forward" in shown.stdout and "shank 0.275 m" in shown.stdout
    summary, _ = _trot(tmp_path, str(path), "own")
    assert summary["status"] == "completed", summary.get("message")


@pytest.mark.slow
@needs_erd
def test_hyq_is_shown_and_a_one_second_run_runs(tmp_path):
    """``robot show hyq`` prints its description with the hip drop; a 1 s straight trot runs and writes its outputs
    (status only: HyQ is an evaluation robot of issue 28, no locomotion measured here)."""
    shown = _run("robot", "show", "hyq")
    assert shown.returncode == 0, shown.stderr
    out = shown.stdout
    assert "robot hyq:" in out and "hip-pitch joints 0.08 m below the abduction axes" in out
    assert "thigh 0.35 m, shank 0.346 m; foot radius 0.02175 m" in out and "lateral offset to the foot 0 m" in out
    assert out.count("knee back") == 2 and out.count("knee forward") == 2 and "LF: joints abd=lf_haa_joint" in out
    assert f"stance {0.818181818181818 * 0.696 + 0.08:.4g} m" in out
    scen = tmp_path / "hyq.yaml"
    scen.write_text(TROT.replace("MODEL", "hyq").replace("duration: 20", "duration: 1"))
    res = _run("run", str(scen), "--out", str(tmp_path / "out"))
    assert res.returncode == 0, res.stderr[-2000:]
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["status"] == "completed" and summary["robot"]["description"]["hip_drop"] == pytest.approx(0.08)
    assert all((tmp_path / "out" / f).is_file() for f in ("timeseries.csv", "summary.json", "report.html"))


def _write(tmp_path: Path, text: str, name: str = "bad.urdf") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def _hunter_text() -> str:
    return default_urdf().read_text()


def _bad_models(tmp_path: Path) -> dict[str, tuple[Path, str]]:
    text = _hunter_text()
    no_knee = ET.fromstring(text)
    for j in no_knee.findall("joint"):
        if j.get("name") == "LF_knee":
            j.set("type", "fixed")
    bad_inertia = text.replace('<inertia ixx="0.0025" ixy="0" ixz="0" iyy="0.0025" iyz="0" izz="0.00016"/>',
                               '<inertia ixx="0.0025" ixy="0" ixz="0" iyy="-0.0025" iyz="0" izz="0.00016"/>', 1)
    limits = text.replace('<limit lower="-2.7" upper="0.0" effort="40" velocity="20"/>',
                          '<limit lower="-0.5" upper="0.0" effort="40" velocity="20"/>', 1)
    mesh = text.replace('<collision><geometry><box size="0.6 0.25 0.1"/></geometry></collision>',
                        '<collision><geometry><mesh filename="meshes/trunk.stl"/></geometry></collision>')
    package = text.replace('<collision><geometry><box size="0.6 0.25 0.1"/></geometry></collision>',
                           '<collision><geometry><mesh filename="package://my_robot/meshes/trunk.stl"/></geometry>'
                           '</collision>')
    return {
        "missing": (tmp_path / "nowhere.urdf", "no such file"),
        "malformed": (_write(tmp_path, text[:500], "malformed.urdf"), "not well-formed XML"),
        "two joints": (_write(tmp_path, ET.tostring(no_knee, encoding="unicode"), "twojoints.urdf"),
                       "expected 3 in one chain"),
        "inertia": (_write(tmp_path, bad_inertia, "inertia.urdf"), "not positive definite"),
        "limits": (_write(tmp_path, limits, "limits.urdf"), "exclude the nominal stance"),
        "mesh": (_write(tmp_path, mesh, "mesh.urdf"), "mesh meshes/trunk.stl not found"),
        "package": (_write(tmp_path, package, "package.urdf"), "no root given for package 'my_robot'"),
    }


@pytest.mark.slow
def test_bad_models_are_refused_naming_file_and_what(tmp_path):
    for kind, (path, what) in _bad_models(tmp_path).items():
        with pytest.raises(RobotError) as e:
            describe(path)
        assert str(path) in str(e.value) and what in str(e.value), kind
        res = _run("robot", "show", str(path))
        assert res.returncode == 2, kind
        line = res.stderr.strip().splitlines()[-1]
        assert line.startswith(f"quadturn: error: {path}") and what in line and "Traceback" not in res.stderr, kind


def test_bad_model_in_a_scenario_exits_2_and_writes_nothing(tmp_path):
    path, what = _bad_models(tmp_path)["limits"]
    scen = tmp_path / "bad.yaml"
    scen.write_text(TROT.replace("MODEL", str(path)))
    out = tmp_path / "out"
    res = _run("run", str(scen), "--out", str(out))
    assert res.returncode == 2
    assert "robot.model" in res.stderr and what in res.stderr and "Traceback" not in res.stderr
    assert not out.exists()


def test_unknown_name_and_missing_package(tmp_path, monkeypatch):
    with pytest.raises(RobotError, match="unknown robot"):
        models.resolve("no_such_robot")
    monkeypatch.setattr(models, "example_robot_data", lambda: None)
    with pytest.raises(RobotError, match=r"pip install 'quadturn\[robots\]'"):
        models.resolve("a1")


@pytest.mark.slow
@needs_erd
@pytest.mark.parametrize("name", [*sorted(BY_HAND), "hyq"])
def test_controller_fmu_per_robot_validates_and_names_the_robot(name):
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu

    from quadturn.controller import params
    from quadturn.fmu.controller_fmu import controller_fmu

    r = models.resolve(name)
    path = controller_fmu(robot=r)
    assert validate_fmu(str(path)) == []
    md = read_model_description(str(path))
    assert r.sha256 in md.description and name in md.description
    starts = {v.name: float(v.start) for v in md.modelVariables if v.causality == "parameter" and "[" not in v.name}
    expected = params.defaults(r)
    for key in ("thigh", "shank", "hip_x", "body_width", "stance_height", "period"):
        assert starts[key] == pytest.approx(expected[key], rel=1e-15), key
    assert expected["thigh"] == r.thigh
    assert expected["stance_height"] == pytest.approx(0.818181818 * r.leg_length + r.hip_drop)
    assert controller_fmu(robot=r) == path and controller_fmu() != path


@pytest.mark.slow
def test_checkpoint_refuses_an_edited_robot(tmp_path):
    """A checkpoint records the robot's file hash: resuming after the URDF changed is refused naming robot.model
    (exit 2, nothing written); with the file as it was it resumes byte for byte."""
    path = _own_robot(tmp_path)
    scen = tmp_path / "own.yaml"
    scen.write_text(TROT.replace("MODEL", "own.urdf").replace("duration: 20", "duration: 2"))
    full = tmp_path / "full"
    res = _run("run", str(scen), "--checkpoint-at", "1", "--no-report", "-q", "--out", str(full), cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    ck = full / "checkpoint-1s.ckpt"
    again = tmp_path / "again"
    res = _run("run", "--from", str(ck), "--no-report", "-q", "--out", str(again), cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert (again / "timeseries.csv").read_bytes() == (full / "timeseries.csv").read_bytes()
    path.write_text(path.read_text().replace('<mass value="25.2', '<mass value="26.0'))
    out = tmp_path / "edited"
    res = _run("run", "--from", str(ck), "--no-report", "-q", "--out", str(out), cwd=tmp_path)
    assert res.returncode == 2, res.stderr
    line = res.stderr.strip().splitlines()[-1]
    assert "robot.model" in line and "is not the robot of the checkpoint" in line and "Traceback" not in res.stderr
    assert not out.exists()


def test_sweep_varies_the_robot_and_sends_it_as_data(tmp_path):
    """A sweep over robot.model: each task carries its robot's URDF (and meshes) as bytes, so a worker that never
    saw the client's files runs it; without them the same task fails naming the missing file."""
    import shutil

    from quadturn.sweep.runner import prepare, run_task
    from quadturn.sweep.spec import load_sweep

    models_dir = tmp_path / "models"
    models_dir.mkdir()
    _own_robot(models_dir)
    scen = models_dir / "trot.yaml"
    scen.write_text(TROT.replace("MODEL", "own.urdf").replace("base: _base.yaml", f"base: {ROOT_BASE}"))
    spec = tmp_path / "sweep.yaml"
    spec.write_text(f"description: robots\nscenario: {scen}\nset: {{duration: 1}}\n"
                    "grid:\n  robot.model: [hunter, own.urdf]\n")
    sweep = load_sweep(spec)
    prep = prepare(sweep, sweep.runs, timeseries=False)
    assert not prep.errors, prep.errors
    tasks = list(prep.tasks.values())
    assert tasks[0]["robot"] is None and set(tasks[1]["robot"]["files"]) == {"robot/own.urdf"}
    shutil.rmtree(models_dir)  # the worker has none of the client's files
    rows = [run_task(t, prep.blobs) for t in tasks]
    assert [r["status"] for r in rows] == ["completed", "completed"], rows
    lost = run_task({**tasks[1], "robot": None}, prep.blobs)
    assert lost["status"] == "error" and "own.urdf" in lost["error"]


@needs_erd
def test_a_named_robot_travels_with_its_meshes(tmp_path):
    from quadturn import scenario
    from quadturn.sweep.runner import _local_robot, robot_files

    sc = scenario.from_dict({"duration": 1, "robot": {"model": "a1"}}, None, "a1")
    blobs: dict[str, bytes] = {}
    sent = robot_files(sc, blobs, {})
    desc = sc.robot_description()
    assert len(sent["files"]) == 1 + len(set(desc.meshes))
    assert all(k.startswith("packages/example-robot-data/robots/a1_description/") for k in sent["files"]
               if k != "robot/a1.urdf")
    urdf, roots = _local_robot(sent, blobs)
    copy = describe(urdf, tuple(sorted(roots.items())))
    assert copy.sha256 == desc.sha256 and copy.key() == desc.key().replace(repr(desc.name), repr(copy.name))


@needs_erd
@pytest.mark.parametrize("name, collision, shapes", [("a1", "feet_and_trunk", {"SphereShape": 4, "BoxShape": 2}),
                                                     ("solo12", "primitives", {"SphereShape": 4, "BoxShape": 1})])
def test_collision_options_keep_what_they_say_and_the_robot_stands(name, collision, shapes):
    from quadturn.controller import params
    from quadturn.plant import Plant

    robot = models.resolve(name)
    plant = Plant(robot=robot, collision=collision)
    kinds: dict[str, int] = {}
    for i in range(plant.skeleton.getNumBodyNodes()):
        for sn in plant.skeleton.getBodyNode(i).getShapeNodes():
            if sn.hasCollisionAspect():
                kinds[sn.getShape().getType()] = kinds.get(sn.getShape().getType(), 0) + 1
    assert kinds == shapes
    gains = params.defaults(robot)
    kp, kd = np.tile(gains["kp"], 4), np.tile(gains["kd"], 4)
    q0 = plant.read("q").copy()
    for _ in range(1000):
        plant.set_tau(kp * (q0 - plant.read("q")) - kd * plant.read("dq"))
        assert plant.step() == 0
    assert plant.read("f_n").sum() == pytest.approx(plant.mass * 9.81, rel=0.02)
    assert plant.read("contact").tolist() == [1.0] * 4


@pytest.mark.parametrize("name", ["hunter", *(["a1"] if HAVE_ERD else [])])
def test_the_plant_keeps_only_colliding_shape_nodes(name):
    """The plant's skeleton holds no shape node without a collision aspect, with every ``robot.collision``
    option: with ``all`` one per ``<collision>`` of the file (counted from its XML), the description's collision
    shapes, body for body; ``primitives`` the 4 foot spheres and the trunk box. Its file skeleton (the replay's)
    still has the ``<visual>`` shapes, and the plant's mass is the file's."""
    from quadturn.plant import Plant
    from quadturn.plant.plant import robot_skeleton

    robot = models.resolve(name)
    root = ET.parse(robot.urdf_path).getroot()
    collisions = sum(len(link.findall("collision")) for link in root.findall("link"))
    visuals = sum(len(link.findall("visual")) for link in root.findall("link"))
    file_skel = robot_skeleton(robot)
    assert visuals > 0 and sum(file_skel.getBodyNode(i).getNumShapeNodes()
                               for i in range(file_skel.getNumBodyNodes())) == collisions + visuals
    for collision in ("all", "feet_and_trunk", "primitives"):
        plant = Plant(robot=robot, collision=collision, native=False)
        skel = plant.skeleton
        nodes = [(skel.getBodyNode(i).getName(), sn.getShape().getType(), sn.hasCollisionAspect())
                 for i in range(skel.getNumBodyNodes()) for sn in skel.getBodyNode(i).getShapeNodes()]
        assert all(c for _, _, c in nodes), collision
        if collision == "all":
            assert len(nodes) == collisions == len(robot.collision_shapes)
            assert [(b, t) for b, t, _ in nodes] == list(robot.collision_shapes)
        if collision == "primitives":
            assert sorted(t for _, t, _ in nodes) == ["BoxShape"] + ["SphereShape"] * 4
        assert plant.mass == pytest.approx(robot.total_mass, rel=1e-12)


@pytest.mark.slow
@needs_erd
@pytest.mark.parametrize("name", ["anymal_c", "solo12"])
def test_foot_pos_is_the_foot_point_and_the_native_step_reproduces_it(name):
    """``plant.foot_pos`` is the description's foot point (ANYmal C's contact sphere centre, 12 cm below its foot
    link's centre of mass), the point the controller's leg FK places: DART's transform of it, and the leg FK of the
    plant's joint angles from the trunk pose. The C step reproduces the Python step bit for bit on such a robot,
    with the static/dynamic friction on (the slip is judged at the foot's sphere, with the body's velocity)."""
    from quadturn.controller import params
    from quadturn.controller.kinematics import leg_functions
    from quadturn.plant import Plant, TerrainSpec

    robot = models.resolve(name)
    terrain = TerrainSpec.flat()  # the default contact: NSGS and the pair 0.9 / 0.6, the friction switch on
    ref, nat = Plant(terrain, robot=robot, native=False), Plant(terrain, robot=robot, native=True)
    gains = params.defaults(robot)
    kp, kd = np.tile(gains["kp"], 4), np.tile(gains["kd"], 4)
    q0 = ref.read("q").copy()
    touched, states = 0, set()
    for k in range(600):
        tau = kp * (q0 - ref.read("q") + 0.3 * math.sin(0.05 * k)) - kd * ref.read("dq")  # legs swaying 0.3 rad
        ref.set_tau(tau)
        nat.set_tau(tau)
        assert ref.step() == nat.step()
        assert np.array_equal(ref.outputs, nat.outputs) and np.array_equal(ref.foot_slip, nat.foot_slip), k
        assert np.array_equal(ref.foot_friction, nat.foot_friction), k
        touched = max(touched, int(ref.read("contact").sum()))
        states |= set(ref.foot_friction.tolist())
    assert touched >= 2 and states == {0.6, 0.9}  # on the ground, feet sticking and sliding
    feet = ref.read("foot_pos").reshape(4, 3)
    dart_feet = [bn.getWorldTransform().multiply(np.array(leg.foot_point)) for bn, leg in zip(ref._feet, robot.legs,
                                                                                              strict=True)]
    np.testing.assert_allclose(feet, dart_feet, atol=1e-12, rtol=0)
    trunk = ref._trunk.getWorldTransform()
    q = ref.read("q")
    for j, leg in enumerate(robot.legs):
        fk = leg_functions(robot.thigh, robot.shank, robot.abd_offset, SIDE[leg.name], leg.knee)[0]
        hip = np.array([FORE[leg.name] * robot.hip_x, SIDE[leg.name] * robot.hip_y, robot.hip_z])
        np.testing.assert_allclose(trunk.multiply(np.asarray(fk(q[3 * j: 3 * j + 3])).ravel() + hip), feet[j],
                                   atol=1e-9, rtol=0)
    coms = np.array([bn.getCOM() for bn in ref._feet])
    if name == "anymal_c":
        assert np.linalg.norm(coms - feet, axis=1).min() > 0.1  # what foot_pos was before


@pytest.mark.parametrize("name", ["hunter", *(["a1", "anymal_c", "go2"] if HAVE_ERD else [])])
def test_welded_bodies_merged_are_the_same_rigid_bodies(name):
    """``collision: feet_and_trunk`` merges every welded body into its parent (ANYmal C: 78 bodies -> 13): the mass
    matrix, the gravity forces and the foot points of the merged skeleton equal the file's at random joint angles and
    trunk poses (the DOFs matched by name)."""
    from quadturn.plant import Plant

    robot = models.resolve(name)
    full, merged = Plant(robot=robot, native=False), Plant(robot=robot, collision="feet_and_trunk", native=False)
    assert merged.bodies == 13 and full.bodies > 13 and merged.mass == pytest.approx(full.mass, rel=1e-14)
    names = [full.skeleton.getDof(i).getName() for i in range(18)]
    perm = [[merged.skeleton.getDof(i).getName() for i in range(18)].index(n) for n in names]
    rng = np.random.default_rng(5)
    for _ in range(5):
        q = rng.uniform(-0.6, 0.6, 18)
        full.skeleton.setPositions(q)
        qm = np.zeros(18)
        qm[perm] = q
        merged.skeleton.setPositions(qm)
        m_full, m_merged = full.skeleton.getMassMatrix(), merged.skeleton.getMassMatrix()[np.ix_(perm, perm)]
        np.testing.assert_allclose(m_merged, m_full, rtol=0, atol=1e-13 * np.abs(m_full).max())
        g_full, g_merged = full.skeleton.getGravityForces(), merged.skeleton.getGravityForces()[perm]
        np.testing.assert_allclose(g_merged, g_full, rtol=0, atol=1e-13 * np.abs(g_full).max())
        feet = [[bn.getWorldTransform().multiply(np.array(fp)) for bn, fp in zip(p._feet, p._foot_points,
                                                                                 strict=True)] for p in (full, merged)]
        np.testing.assert_allclose(feet[1], feet[0], rtol=0, atol=1e-12)


@pytest.mark.parametrize("name", ["hunter", *(["a1", "anymal_c"] if HAVE_ERD else [])])
def test_mass_is_the_files_inertials_and_a_link_without_one_is_massless(name):
    """The total mass is the sum of the file's ``<mass>`` values (read from its XML), in the description and in the
    plant with every option; A1's and ANYmal C's root frame ``base`` has no ``<inertial>`` and weighs nothing (DART's
    own default would give it 1 kg and 1 kg m^2 about each axis)."""
    from quadturn.plant import Plant

    robot = models.resolve(name)
    root = ET.parse(robot.urdf_path).getroot()
    total = sum(float(link.find("inertial/mass").get("value")) for link in root.findall("link")
                if link.find("inertial") is not None)
    assert robot.total_mass == pytest.approx(total, rel=1e-12)
    for collision in ("all", "feet_and_trunk"):
        plant = Plant(robot=robot, collision=collision, native=False)
        assert plant.mass == pytest.approx(total, rel=1e-12), collision
    bare = [link.get("name") for link in root.findall("link") if link.find("inertial") is None]
    assert bare == ([] if name == "hunter" else ["base"])
    plant = Plant(robot=robot, native=False)
    for body in bare:
        bn = plant.skeleton.getBodyNode(body)
        assert bn.getMass() == 0.0 and not np.asarray(bn.getInertia().getMoment()).any()


@pytest.mark.slow
@needs_erd
@pytest.mark.parametrize("name", ["a1", "anymal_c"])
def test_loading_and_merging_print_no_dart_warnings(name):
    """A1's and ANYmal C's massless frames (no ``<inertial>``, ``<mass value="0"/>``) and the bodies merged into
    their parents load and step with nothing on stderr (DART writes to file descriptor 2: a subprocess sees it)."""
    code = ("from quadturn import models\nfrom quadturn.plant import Plant\n"
            f"robot = models.resolve({name!r})\n"
            "for collision in ('all', 'feet_and_trunk', 'primitives'):\n"
            "    Plant(robot=robot, collision=collision).step()\n")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0 and res.stdout == "" and res.stderr == "", res.stderr[-3000:]


def test_only_the_zero_mass_warnings_of_massless_links_are_silenced(tmp_path, capfd):
    """parse_skeleton silences DART's zero-mass warning for a link the file makes massless, and nothing else: a
    negative mass's warning and any other line written to stderr meanwhile go through."""
    from quadturn.robot import dart_output_without, massless_links, parse_skeleton

    def link(name, mass):
        inertial = "" if mass is None else (f'<inertial><mass value="{mass}"/>'
                                            '<inertia ixx="1e-3" iyy="1e-3" izz="1e-3" ixy="0" ixz="0" iyz="0"/>'
                                            '</inertial>')
        return f'<link name="{name}">{inertial}</link>'

    joints = "".join(f'<joint name="j{k}" type="fixed"><parent link="body"/><child link="{n}"/></joint>'
                     for k, n in enumerate(("camera", "bare", "odd")))
    urdf = tmp_path / "r.urdf"
    urdf.write_text(f'<robot name="r">{link("body", 1.0)}{link("camera", 0)}{link("bare", None)}'
                    f'{link("odd", -1.0)}{joints}</robot>')
    assert massless_links(urdf.read_bytes()) == {"camera", "bare"}
    capfd.readouterr()
    assert parse_skeleton(urdf) is not None
    err = capfd.readouterr().err
    assert "BodyNode [odd]" in err and "[camera]" not in err and "[bare]" not in err
    with dart_output_without(lambda line: "drop" in line):
        os.write(2, b"drop this\nkeep this\n")
    assert capfd.readouterr().err == "keep this\n"
