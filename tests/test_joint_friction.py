"""``robot.joint_friction`` (issue 27): ``file`` keeps DART's constraint rows (the file's values, every run unchanged),
``off`` removes every DOF's Coulomb friction, ``torque`` applies the file's as -tau_c tanh(dq / w_s) in both plants,
bit for bit; the schema refuses a bad value (exit 2, one line, nothing written) and a fork cannot change it."""

from __future__ import annotations

import hashlib
import json
import re
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from test_cli import QUADTURN, ROOT
from test_robots import HAVE_ERD

from quadturn import models
from quadturn.plant import Plant, TerrainSpec
from quadturn.plant.plant import FRICTION_WIDTH, JOINT_FRICTION

needs_erd = pytest.mark.skipif(not HAVE_ERD, reason=f"example-robot-data is not installed ({models.INSTALL})")


def _run(*args, cwd=None):
    return subprocess.run([QUADTURN, *map(str, args)], capture_output=True, text=True, cwd=cwd, timeout=600)


def _file_friction(robot) -> dict[str, float]:
    """Each joint's ``<dynamics friction>`` read from the URDF itself (0 where the file gives none)."""
    out = {}
    for j in ET.parse(robot.urdf_path).getroot().findall("joint"):  # not the transmissions' <joint>
        d = j.find("dynamics")
        out[j.get("name")] = float(d.get("friction", 0.0)) if d is not None else 0.0
    return out


@needs_erd
def test_each_choice_leaves_dart_the_friction_it_says():
    robot = models.resolve("go1")
    by_file = _file_friction(robot)
    expected = [by_file[n] for n in robot.file_joint_names]
    assert expected == [0.2] * 12
    for mode in JOINT_FRICTION:
        p = Plant(robot=robot, joint_friction=mode, native=False)
        dart = {p.skeleton.getDof(i).getName(): p.skeleton.getDof(i).getCoulombFriction()
                for i in range(p.skeleton.getNumDofs())}
        assert p.coulomb_friction.tolist() == expected, mode
        if mode == "file":
            assert [dart[n] for n in robot.file_joint_names] == expected
        else:  # off and torque: no DOF has a friction row in DART's LCP
            assert len(dart) == 18 and set(dart.values()) == {0.0}, mode


def test_a_bad_choice_is_refused_by_the_plant():
    with pytest.raises(ValueError, match="joint_friction: must be one of file, off, torque, got 'tanh'"):
        Plant(joint_friction="tanh", native=False)


@needs_erd
@pytest.mark.parametrize("native", [False, True], ids=["python", "native"])
def test_torque_is_the_smooth_coulomb_law_computed_by_hand(native):
    """The forces DART gets in a step with ``torque`` are the held torques less tau_c tanh(dq / w_s), dq the joint
    speeds the step starts from (the last refresh's), computed here in numpy."""
    robot = models.resolve("go1")
    p = Plant(robot=robot, joint_friction="torque", native=native)
    rng = np.random.default_rng(7)
    v = np.zeros(18)
    dq = rng.uniform(-0.4, 0.4, 12)
    dq[:3] = (0.0, 0.05, -1e-3)  # at rest, inside and at the smoothing width
    v[p._idx] = dq
    p.skeleton.setVelocities(v)
    p._refresh(contacts=False)
    assert p.read("dq").tolist() == dq.tolist()
    tau = rng.uniform(-5, 5, 12)
    p.set_input("tau", tau)
    sent = []
    if not native:
        p._set_forces = lambda f: (sent.append(np.array(f)), p.skeleton.setForces(f))
    p.step()
    got = sent[0] if not native else np.ctypeslib.as_array(p._st.jf_forces).copy()
    expected = np.zeros(18)
    expected[p._idx] = tau - 0.2 * np.tanh(dq / 0.1)
    assert FRICTION_WIDTH == 0.1
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-15)
    assert got[p._idx][0] == tau[0]  # no friction at rest
    assert p.read("tau").tolist() == tau.tolist()  # the output stays the motor's torque


def _sway_in_lockstep(a: Plant, b: Plant, steps: int, label: str) -> None:
    """Both plants get the same torques, a PD about ``a``'s start plus a sway: every step the same status and bytes."""
    q0 = a.read("q").copy()
    for k in range(steps):
        tau = 20.0 * (q0 - a.read("q")) - 0.5 * a.read("dq") + 2.0 * np.sin(0.03 * k + np.arange(12))
        a.set_tau(tau)
        b.set_tau(tau)
        assert a.step() == b.step()
        assert a.outputs.tobytes() == b.outputs.tobytes(), (label, k)


@needs_erd
@pytest.mark.parametrize("solver", ["dantzig", "nsgs"])
def test_native_and_python_plants_agree_bit_for_bit_for_go1(solver):
    robot = models.resolve("go1")
    spec = TerrainSpec.flat(contact_solver=solver, friction_static=0.9)
    ends = {}
    for mode in JOINT_FRICTION:
        a = Plant(spec, robot=robot, joint_friction=mode, native=False, collision="primitives")
        b = Plant(spec, robot=robot, joint_friction=mode, native=True, collision="primitives")
        assert b.native, b.native_reason
        _sway_in_lockstep(a, b, 300, mode)
        ends[mode] = a.read("pos").copy()
    # the friction acts: off departs from file, and torque departs from both
    assert not np.array_equal(ends["off"], ends["file"]) and not np.array_equal(ends["torque"], ends["file"])


def _lcp_solves(p: Plant, steps: int) -> int:
    """The boxed LCPs NSGS solves in ``steps`` steps of ``p`` swinging its joints (DART's FrictionSolveStats)."""
    lcp = p.world.getConstraintSolver().getBoxedLcpSolver()
    before = lcp.getStats().numSolves
    q0 = p.read("q").copy()
    for k in range(steps):
        p.set_tau(20.0 * (q0 - p.read("q")) + 2.0 * np.sin(0.05 * k + np.arange(12)))
        p.step()
    return lcp.getStats().numSolves - before


@needs_erd
def test_off_and_torque_leave_dart_no_joint_friction_constraint(capfd):
    """In the air (no contact) go1 moving its joints gives DART's constraint solver something to solve only through
    its joints' Coulomb friction constraints: one LCP a step with ``file``, none with ``off`` and ``torque``. DART
    6.20 kept one such constraint per joint its URDF loader had given a friction, after setCoulombFriction(0). The
    skeleton's copy repeats none of DART's warnings for go1's massless camera frames."""
    robot = models.resolve("go1")
    for mode in JOINT_FRICTION:
        p = Plant(TerrainSpec.flat(contact_solver="nsgs"), robot=robot, joint_friction=mode,
                  collision="primitives", base_xyz=(0.0, 0.0, 1.0))
        assert "zero mass" not in capfd.readouterr().err, mode
        assert _lcp_solves(p, 50) == (50 if mode == "file" else 0), mode
        assert p.read("foot_pos")[2::3].min() > 0.5  # no contact in these steps


@needs_erd
@pytest.mark.parametrize("solver", ["dantzig", "nsgs"])
def test_off_runs_as_the_file_with_its_frictions_at_zero(tmp_path, solver):
    """go1 with ``off`` steps bit for bit as go1 loaded from a copy of its file whose every friction reads 0."""
    robot = models.resolve("go1")
    copy = tmp_path / "go1.urdf"
    copy.write_text(re.sub(r'friction="[^"]*"', 'friction="0"', Path(robot.urdf_path).read_text()))
    bare = models.resolve(str(copy), packages=dict(robot.packages))
    assert bare.urdf_path != robot.urdf_path
    spec = TerrainSpec.flat(contact_solver=solver, friction_static=0.9)
    a = Plant(spec, robot=robot, joint_friction="off", collision="primitives")
    b = Plant(spec, robot=bare, joint_friction="file", collision="primitives")
    assert b.coulomb_friction.tolist() == [0.0] * 12 and a.coulomb_friction.tolist() == [0.2] * 12
    _sway_in_lockstep(a, b, 1000, "off")


def test_a_robot_without_joint_friction_runs_the_same_with_each_choice():
    outs = {}
    for mode in JOINT_FRICTION:
        p = Plant(TerrainSpec.flat(contact_solver="nsgs"), joint_friction=mode)
        assert p.coulomb_friction.tolist() == [0.0] * 12
        q0 = p.read("q").copy()
        for k in range(200):
            p.set_tau(300.0 * (q0 - p.read("q")) - 5.0 * p.read("dq") + np.sin(0.05 * k + np.arange(12)))
            p.step()
        outs[mode] = p.outputs.tobytes()
    assert outs["off"] == outs["file"] and outs["torque"] == outs["file"]


def test_hunters_flat_turn_bytes_are_unchanged(tmp_path):
    """flat_turn 4 s, measured before ``robot.joint_friction`` existed (and again with each choice)."""
    for mode in ("file", "torque"):
        out = tmp_path / mode
        res = _run("run", ROOT / "scenarios" / "flat_turn.yaml", "--duration", "4", "--set",
                   f"robot.joint_friction={mode}", "--no-report", "-q", "--out", out)
        assert res.returncode == 0, res.stderr
        assert hashlib.sha256((out / "timeseries.csv").read_bytes()).hexdigest() == (
            "86a9af075851b03e839ecf09084330c56b6f84bf579e17d8256602fb6bca3198"), mode


def test_yaml_off_is_off_and_true_is_refused():
    from quadturn import scenario

    sc = scenario.load(ROOT / "scenarios" / "flat_turn.yaml", ["robot.joint_friction=off"])
    assert sc.robot.joint_friction == "off"
    with pytest.raises(scenario.ScenarioError, match="robot.joint_friction"):
        scenario.load(ROOT / "scenarios" / "flat_turn.yaml", ["robot.joint_friction=on"])


def test_a_bad_value_exits_2_naming_the_file_and_field(tmp_path):
    scen = tmp_path / "bad.yaml"
    base = (ROOT / "scenarios" / "flat_turn.yaml").read_text().replace("base: _base.yaml",
                                                                       f"base: {ROOT / 'scenarios' / '_base.yaml'}")
    scen.write_text(base + "\nrobot:\n  joint_friction: smooth\n")
    out = tmp_path / "out"
    res = _run("run", scen, "--out", out)
    assert res.returncode == 2 and "Traceback" not in res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and str(scen) in lines[0] and "robot.joint_friction" in lines[0], res.stderr
    assert "file" in lines[0] and "torque" in lines[0]
    assert not out.exists()


def test_the_schema_documents_the_choices():
    res = _run("schema")
    assert res.returncode == 0, res.stderr
    schema = json.loads(res.stdout)
    robot = schema["$defs"]["Robot"]["properties"]["joint_friction"]
    assert robot["anyOf"] == [{"type": "string", "enum": list(JOINT_FRICTION)}, {"type": "boolean", "const": False}]
    assert robot["default"] == "file"
    assert "tanh" in robot["description"]


@pytest.mark.slow
@needs_erd
def test_a_go1_checkpoint_resumes_with_its_choice_and_refuses_another(tmp_path):
    """A checkpoint of go1 with ``torque`` resumes byte for byte (the plant rebuilt with the recorded choice); a
    resume that asks for another choice is refused naming robot.joint_friction, exit 2, nothing written."""
    scen = ROOT / "scenarios" / "straight_trot.yaml"
    full = tmp_path / "full"
    sets = ["--set", "robot.model=go1", "--set", "robot.joint_friction=torque", "--set", "robot.collision=primitives"]
    res = _run("run", scen, "--duration", "1", *sets, "--checkpoint-at", "0.5", "--no-report", "-q", "--out", full)
    assert res.returncode == 0, res.stderr
    ck = full / "checkpoint-0.5s.ckpt"
    again = tmp_path / "again"
    res = _run("run", "--from", ck, "--no-report", "-q", "--out", again)
    assert res.returncode == 0, res.stderr
    assert (again / "timeseries.csv").read_bytes() == (full / "timeseries.csv").read_bytes()
    other = tmp_path / "other"
    res = _run("run", "--from", ck, "--set", "robot.joint_friction=file", "--no-report", "-q", "--out", other)
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert "robot.joint_friction" in res.stderr.strip().splitlines()[-1]
    assert not other.exists()



def test_a_sweep_varies_it_and_refuses_a_bad_value(tmp_path):
    sweep = tmp_path / "jf.yaml"
    text = (f"description: joint friction\nscenario: {ROOT / 'scenarios' / 'flat_turn.yaml'}\nset:\n  duration: 0.2\n"
            "grid:\n  robot.joint_friction: [file, off, torque]\n")
    sweep.write_text(text)
    res = _run("sweep", sweep, "--list")
    assert res.returncode == 0, res.stderr
    runs = [line for line in res.stdout.splitlines() if "robot.joint_friction=" in line]
    assert [r.rsplit("=", 1)[1] for r in runs] == ["file", "false", "torque"]  # YAML's off, which the field reads
    sweep.write_text(text.replace("[file, off, torque]", "[file, smooth]"))
    out = tmp_path / "out"
    res = _run("sweep", sweep, "--list", "--out", out)
    assert res.returncode == 2 and "Traceback" not in res.stderr
    line = res.stderr.strip().splitlines()[-1]
    assert str(sweep) in line and "grid.robot.joint_friction" in line and "smooth" in line
    assert not out.exists()
