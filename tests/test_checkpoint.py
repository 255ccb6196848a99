"""Checkpoints: a run resumed from one continues byte for byte (both backends, across them, with the probe FMU
beside the controller, in a new process through the CLI); a fork differs only after what it changed; what a
fork may not change and every kind of bad checkpoint are refused (exit 2, one line, nothing written)."""

from __future__ import annotations

import json
import os
import struct
import subprocess

import numpy as np
import pytest
from test_cli import QUADTURN, ROOT
from test_master import _scenario, probe_fmu  # noqa: F401  (fixture)

from quadturn import scenario
from quadturn.master import Execution
from quadturn.master.checkpoint import FORMAT_VERSION, Checkpoint, CheckpointError, file_name
from quadturn.scenario import ScenarioError

AT = 12.0
EVENTS = [{"time": 5.0, "target": "probe.gain", "action": "set", "value": 2.0},
          {"time": 8.0, "target": "probe.u[2]", "action": "bias", "value": 0.25},
          {"time": 9.0, "target": "plant", "action": "push", "force": [0, 30, 0], "duration": 0.1},
          {"time": 15.0, "target": "plant", "action": "push", "force": [20, 0, 0], "duration": 0.1},
          {"time": 20.0, "target": "ctrl.radius", "action": "set", "value": 2.0}]


def _probe_scenario(probe, **extra):
    return _scenario(probe, duration=30.0, events=EVENTS, outputs={
        "interval": 0.01, "signals": ["plant.pos", "plant.rpy", "plant.q", "ctrl.theta_b", "ctrl.K_imp", "probe.y",
                                      "probe.z", "probe.n", "probe.gain", "probe.u"]}, **extra)


@pytest.fixture(scope="module")
def full_runs(probe_fmu):  # noqa: F811
    """{native: (result, checkpoint)} of the 30 s probe scenario with a checkpoint at 12 s."""
    out = {}
    for native in (True, False):
        got = []
        res = Execution(_probe_scenario(probe_fmu), native=native, checkpoint_at=[AT]).run(on_checkpoint=got.append)
        assert res.status == "completed" and len(got) == 1
        out[native] = (res, Checkpoint.from_bytes(got[0].to_bytes(), "mem.ckpt"))
    return out


@pytest.mark.parametrize("made, resumed", [(True, True), (False, False), (True, False), (False, True)],
                         ids=["native", "python", "native-to-python", "python-to-native"])
def test_resume_continues_byte_for_byte(full_runs, made, resumed):
    full, ck = full_runs[made]
    assert ck.step == 12000 and ck.time == AT
    res = Execution(ck.scenario(), native=resumed, resume=ck).run()
    assert (res.status, res.steps) == (full.status, full.steps)
    a, b = full.recorder.table(), res.recorder.table()
    assert a.shape == b.shape and a.tobytes() == b.tobytes()
    fa, fb = full.frames.frames(), res.frames.frames()
    assert all(fa[k].tobytes() == fb[k].tobytes() for k in fa if k != "meta")
    assert res.resumed_from["step"] == 12000
    cols = {c.name: j for j, c in enumerate(res.recorder.columns)}
    # the probe's own state went on: at t_k it has taken k steps and outputs the count before the last one
    np.testing.assert_array_equal(b[:, cols["probe.n"]], np.maximum(np.arange(3000) * 10 - 1, 0))


def test_both_backends_write_the_same_checkpoint(full_runs):
    a, b = full_runs[True][1], full_runs[False][1]
    assert a.sections.keys() == b.sections.keys()
    assert all(a.sections[k].tobytes() == b.sections[k].tobytes() for k in a.sections)
    assert {k: v for k, v in a.meta.items() if k != "backend"} == {k: v for k, v in b.meta.items() if k != "backend"}


def test_fork_with_a_push_differs_only_after_it(full_runs):
    full, ck = full_runs[True]
    events = [*EVENTS, {"time": 14.0, "target": "plant", "action": "push", "force": [0, -60, 0], "duration": 0.2}]
    res = Execution(ck.scenario([f"events={json.dumps(events)}"]), resume=ck).run()
    a, b = full.recorder.table(), res.recorder.table()
    t = a[:, 0]
    before = t <= 14.0  # the row at 14.0 is taken before the plant feels the push
    assert a[before].tobytes() == b[before].tobytes()
    assert not np.array_equal(a[~before][:5, 1:], b[~before][:5, 1:])


def test_fork_of_a_tunable_parameter_and_the_duration(full_runs):
    full, ck = full_runs[True]
    res = Execution(ck.scenario(["fmus.probe.parameters.gain=3.0", "duration=20"]), resume=ck).run()
    assert res.steps == 20000 and res.fmus["probe"]["parameters"]["gain"] == 3.0
    cols = {c.name: j for j, c in enumerate(res.recorder.columns)}
    b = res.recorder.table()
    assert b[1200:, cols["probe.gain"]].tolist() == [3.0] * 800 and b[1199, cols["probe.gain"]] == 2.0
    assert b[:1200].tobytes() == full.recorder.table()[:1200].tobytes()


@pytest.mark.parametrize("assignment, field", [
    ("terrain={kind: random, seed: 3, max_height: 0.02}", "terrain"), ("robot.fall_angle=0.7", "robot.fall_angle"),
    ("robot.joint_friction=off", "robot.joint_friction"),
    ("fmus.probe.parameters.offset=0.1", "fmus.probe.parameters.offset"), ("steps.communication=0.002", "steps"),
    ("duration=11", "duration"), ("events=[]", "events"), ("seed=4", "seed")])
def test_fork_refuses_what_cannot_change_after_the_start(full_runs, assignment, field):
    ck = full_runs[True][1]
    with pytest.raises(ScenarioError) as e:
        Execution(ck.scenario([assignment]), resume=ck)
    assert e.value.field == field or e.value.field.startswith(field + "."), str(e.value)


def test_checkpoint_times_are_checked(probe_fmu):  # noqa: F811
    sc = _probe_scenario(probe_fmu)
    for bad in (30.0, 45.0, -1.0):
        with pytest.raises(ScenarioError, match="--checkpoint-at"):
            Execution(sc, checkpoint_at=[bad])


def _rewrite(blob: bytes, **meta) -> bytes:
    ck = Checkpoint.from_bytes(blob, check_code=False)
    for key, value in meta.items():
        node, *path = key.split("/")
        target = ck.meta
        for p in [node, *path][:-1]:
            target = target[p]
        target[[node, *path][-1]] = value
    return ck.to_bytes()


def test_bad_bytes_are_refused_in_one_line(full_runs):
    blob = full_runs[True][1].to_bytes()
    flipped = bytearray(blob)
    flipped[len(blob) // 2] ^= 1
    version = bytearray(blob)
    version[8:12] = struct.pack("<I", FORMAT_VERSION + 1)
    cases = {b"": "not a quadturn checkpoint", b"hello world, not a checkpoint": "not a quadturn checkpoint",
             blob[:-100]: "truncated", blob + b"x": "after the end", bytes(flipped): "checksum mismatch",
             bytes(version): f"format version {FORMAT_VERSION + 1}", _rewrite(blob, code="0123456789ab"): "other "
             "quadturn code"}
    for data, what in cases.items():
        with pytest.raises(CheckpointError, match=what) as e:
            Checkpoint.from_bytes(data, "x.ckpt")
        assert "\n" not in str(e.value)


def test_file_names():
    assert file_name(12.0) == "checkpoint-12s.ckpt" and file_name(0.0005) == "checkpoint-0.0005s.ckpt"


# ------------------------------------------------------------------------------------------- the CLI, end to end
def _cli(*args, cwd, env=None):
    return subprocess.run([QUADTURN, *map(str, args)], capture_output=True, text=True, cwd=cwd, timeout=600,
                          env={**os.environ, **(env or {})})


@pytest.fixture(scope="module")
def cli_run(tmp_path_factory):
    """A 30 s flat_turn run through the CLI with a checkpoint at 12 s (and one at 20 s)."""
    base = tmp_path_factory.mktemp("ckpt_cli")
    res = _cli("run", "flat_turn", "--duration", "30", "--checkpoint-at", "12", "--checkpoint-at", "20",
               "--no-report", "-q", "--out", base / "full", cwd=base)
    assert res.returncode == 0, res.stderr
    return base


@pytest.mark.slow
@pytest.mark.parametrize("native", ["1", "0"])
def test_cli_resume_writes_the_same_timeseries(cli_run, native):
    base = cli_run
    assert sorted(p.name for p in (base / "full").glob("*.ckpt")) == ["checkpoint-12s.ckpt", "checkpoint-20s.ckpt"]
    out = base / f"resumed{native}"
    res = _cli("run", "--from", base / "full" / "checkpoint-12s.ckpt", "--no-report", "-q", "--out", out, cwd=base,
               env={"QUADTURN_NATIVE": native})
    assert res.returncode == 0, res.stderr
    assert (out / "timeseries.csv").read_bytes() == (base / "full" / "timeseries.csv").read_bytes()
    assert (out / "replay.npz").read_bytes() == (base / "full" / "replay.npz").read_bytes()
    s = json.loads((out / "summary.json").read_text())
    full = json.loads((base / "full" / "summary.json").read_text())
    assert s["resumed_from"]["checkpoint"] == str(base / "full" / "checkpoint-12s.ckpt")
    assert s["resumed_from"]["time_s"] == 12.0 and [c["time_s"] for c in full["checkpoints"]] == [12.0, 20.0]
    assert s["turn_radius_m"] == full["turn_radius_m"] and s["steps"] == full["steps"]


@pytest.mark.slow
def test_cli_refuses_bad_checkpoints_and_writes_nothing(cli_run, tmp_path):
    blob = (cli_run / "full" / "checkpoint-12s.ckpt").read_bytes()
    other_fmu = _rewrite(blob, **{"fmus/ctrl/sha256": "0" * 64})
    cases = {"truncated.ckpt": (blob[: len(blob) // 3], "truncated"),
             "corrupt.ckpt": (blob[:5000] + bytes([blob[5000] ^ 0xFF]) + blob[5001:], "checksum mismatch"),
             "version.ckpt": (blob[:8] + struct.pack("<I", 99) + blob[12:], "format version 99"),
             "code.ckpt": (_rewrite(blob, code="feedfacecafe"), "other quadturn code"),
             "fmu.ckpt": (other_fmu, "another FMU ctrl"),
             "text.ckpt": (b"duration: 3\n", "not a quadturn checkpoint")}
    for name, (data, _) in cases.items():
        (tmp_path / name).write_bytes(data)
    (tmp_path / "work").mkdir()
    for name, (_, what) in [*cases.items(), ("missing.ckpt", (None, "not found"))]:
        res = _cli("run", "--from", tmp_path / name, "--out", tmp_path / "work" / "out", "-q", cwd=tmp_path)
        assert res.returncode == 2, (name, res.stderr)
        lines = res.stderr.strip().splitlines()
        assert len(lines) == 1 and what in lines[0] and "Traceback" not in res.stderr, (name, res.stderr)
        assert not list((tmp_path / "work").iterdir()), name  # nothing written, no staging left
    res = _cli("run", "--from", cli_run / "full" / "checkpoint-12s.ckpt", "--set", "terrain.kind=paper", "--out",
               tmp_path / "work" / "out", "-q", cwd=tmp_path)
    assert res.returncode == 2 and "terrain" in res.stderr and not list((tmp_path / "work").iterdir())
    res = _cli("run", "flat_turn", "--from", cli_run / "full" / "checkpoint-12s.ckpt", cwd=tmp_path)
    assert res.returncode == 2 and "one of them" in res.stderr


def test_shipped_scenario_round_trips_through_the_checkpoint(cli_run):
    ck = Checkpoint.read(cli_run / "full" / "checkpoint-12s.ckpt")
    sc = ck.scenario()
    assert sc.name == "flat_turn" and sc.duration == 30.0
    assert sc.model_dump() == scenario.load(ROOT / "scenarios" / "flat_turn.yaml", ["duration=30.0"]).model_dump()


# ------------------------------------------------------------------------------------------- sweeps from a checkpoint
@pytest.mark.slow
def test_sweep_from_a_checkpoint(cli_run, tmp_path):
    from quadturn.sweep.results import read_rows
    from quadturn.sweep.runner import run_sweep
    from quadturn.sweep.spec import load_sweep

    ck = cli_run / "full" / "checkpoint-12s.ckpt"
    f = tmp_path / "fork.yaml"
    f.write_text(f"from: {ck}\ngrid: {{fmus.ctrl.parameters.radius: [1.5, 2.0]}}\n")
    sweep = load_sweep(f)
    assert sweep.runs[0].command.startswith(f"quadturn run --from {ck}")
    outcome = run_sweep(sweep, tmp_path / "out", workers=1, timeseries=True, progress=False)
    assert outcome.counts["completed"] == 2
    rows = {r["values"]["fmus.ctrl.parameters.radius"]: r for r in read_rows(tmp_path / "out" / "runs.jsonl")}
    same = (tmp_path / "out" / "runs" / rows[1.5]["id"] / "timeseries.csv").read_bytes()
    other = (tmp_path / "out" / "runs" / rows[2.0]["id"] / "timeseries.csv").read_bytes()
    full = (cli_run / "full" / "timeseries.csv").read_bytes()
    assert same == full and other != full
    head = full.index(b"\n12.000000,")  # the rows before the checkpoint are the checkpoint's
    assert other[:head] == full[:head]
    for grid, field in (("terrain.max_height: [0.02]", "grid.terrain.max_height"),
                        ("steps.plant: [0.0005]", "grid.steps.plant"),
                        ("fmus.ctrl.parameters.kd: [[1, 1, 1]]", "grid.fmus.ctrl.parameters.kd")):
        f.write_text(f"from: {ck}\ngrid: {{{grid}}}\n")
        with pytest.raises(ScenarioError) as e:
            load_sweep(f)
        assert e.value.field == field and "checkpoint" in e.value.message
    f.write_text(f"from: {ck}\nscenario: {ROOT / 'scenarios' / 'flat_turn.yaml'}\n")
    with pytest.raises(ScenarioError, match="not both"):
        load_sweep(f)
    (tmp_path / "bad.ckpt").write_bytes(b"nope")
    f.write_text("from: bad.ckpt\n")
    with pytest.raises(ScenarioError, match="not a quadturn checkpoint") as e:
        load_sweep(f)
    assert e.value.field == "from"


def test_shipped_push_recovery_sweep_plans_from_its_checkpoint():
    from quadturn.sweep.spec import load_sweep

    sweep = load_sweep(ROOT / "scenarios" / "sweeps" / "push_recovery.yaml")
    assert len(sweep.runs) == 32 and sweep.checkpoint.time == 20.0
    assert sweep.runs[0].command.startswith("quadturn run --from ")


@pytest.mark.slow
def test_fmi3_controller_resumes_byte_for_byte():
    from quadturn.fmu.controller_fmu import controller_fmu

    events = ("events=[{time: 1.0, target: 'ctrl.rpy[1]', action: bias, value: 0.01}, "
              "{time: 4.0, target: 'ctrl.rpy[2]', action: set, value: 0.0}]")
    sc = scenario.load(ROOT / "scenarios" / "flat_turn.yaml",
                       ["duration=6", f"fmus.ctrl.path={controller_fmu(fmi_version=3)}", events])
    got = []
    full = Execution(sc, checkpoint_at=[2.5]).run(on_checkpoint=got.append)
    ck = Checkpoint.from_bytes(got[0].to_bytes(), "m.ckpt")
    assert ck.meta["fmus"]["ctrl"]["fmi_version"] == 3 and "fmu/ctrl/mirror" in ck.sections
    for native in (True, False):
        res = Execution(ck.scenario(), native=native, resume=ck).run()
        assert res.recorder.table().tobytes() == full.recorder.table().tobytes()


def test_sensor_and_actuator_models_resume_byte_for_byte():
    sensors = ("sensors=[{connection: ctrl.rpy, kind: noise, value: 0.002}, {connection: ctrl.rpy, kind: "
               "random_walk, value: 0.001}, {connection: ctrl.rpy, kind: delay, value: 3}, {connection: ctrl.q, "
               "kind: quantization, value: 0.0005}, {connection: 'ctrl.rpy[1]', kind: bias, value: 0.01}]")
    actuator = "robot.actuator={no_load_speed: [20, 20, 15], lag: 0.004, delay: 2}"
    sc = scenario.load(ROOT / "scenarios" / "flat_turn.yaml", ["duration=4", sensors, actuator])
    for made in (True, False):
        got = []
        full = Execution(sc, native=made, checkpoint_at=[2.5005]).run(on_checkpoint=got.append)
        ck = Checkpoint.from_bytes(got[0].to_bytes(), "m.ckpt")
        assert "plant/act_ring" in ck.sections and "sense/ctrl/ring" in ck.sections
        for resumed in (True, False):
            res = Execution(ck.scenario(), native=resumed, resume=ck).run()
            assert res.recorder.table().tobytes() == full.recorder.table().tobytes(), (made, resumed)


def test_an_fmu_that_cannot_serialize_its_state_is_refused():
    from types import SimpleNamespace

    from quadturn.master.checkpoint import check_capable

    fmu = SimpleNamespace(md=SimpleNamespace(coSimulation=SimpleNamespace(canGetAndSetFMUstate=True,
                                                                          canSerializeFMUstate=False)))
    with pytest.raises(ScenarioError, match="cannot serialize its state") as e:
        check_capable(scenario.from_dict({"duration": 1.0}, "x.yaml"), {"other": fmu})
    assert e.value.field == "fmus.other"
