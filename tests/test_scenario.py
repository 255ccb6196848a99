"""Scenario files: every bad input is one stderr line naming the file and the field, exit 2, nothing written;
``--set`` overrides; the shared base; the shipped scenarios validate."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from quadturn import scenario
from quadturn.cli import main

ROOT = Path(__file__).resolve().parents[1]

BAD = {
    "missing_field": ("seed: 1\n", "duration", "required field is missing"),
    "wrong_type": ("duration: 1.0\nseed: lots\n", "seed", "valid integer"),
    "unknown_key": ("duration: 1.0\nrobot:\n  colour: red\n", "robot.colour", "unknown key 'colour'"),
    "unknown_connection_variable": ("duration: 1.0\nconnections: ['plant.rpy -> ctrl.rpyy']\n", "connections[0]",
                                    "unknown variable 'rpyy'"),
    "missing_fmu_file": ("duration: 1.0\nfmus:\n  other:\n    path: nowhere/missing.fmu\n", "fmus.other.path",
                         "FMU file not found"),
    "negative_duration": ("duration: -3\n", "duration", "greater than 0"),
    "invalid_yaml": ("duration: [1.0\nseed: 2\n", "", "invalid YAML"),
    "empty_file": ("", "", "empty file"),
    "bad_ctrl_parameter": ("duration: 1\nfmus:\n  ctrl:\n    parameters:\n      radius: 0.1\n",
                           "fmus.ctrl.parameters.radius", "b/2"),
    "bad_terrain": ("duration: 1\nterrain:\n  kind: paper\n  bumpp: 2\n", "terrain.bumpp", "unknown field"),
    "bad_event": ("duration: 1\nevents:\n  - {time: 0.5, target: ctrl.tau, action: set, value: 1}\n",
                  "events[0].target", "output"),
    "bad_steps": ("duration: 1\nsteps: {communication: 0.001, plant: 0.0007}\n", "steps", "divide"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_scenario_one_line_exit_2_nothing_written(case, tmp_path, capsys):
    text, field, words = BAD[case]
    path = tmp_path / f"{case}.yaml"
    path.write_text(text)
    out = tmp_path / "out"
    code = main(["run", str(path), "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert str(path) in lines[0] and words in lines[0]
    if field:
        assert f": {field}: " in lines[0]
    assert "Traceback" not in err
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == [path.name]


def test_bad_scenario_through_the_real_entry_point(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text("duration: 1\nbogus: 3\n")
    res = subprocess.run([str(Path(sys.executable).parent / "quadturn"), "run", str(path), "--out",
                          str(tmp_path / "o")], capture_output=True, text=True)
    assert res.returncode == 2 and res.stdout == ""
    assert res.stderr.count("\n") == 1 and "bogus" in res.stderr and "Traceback" not in res.stderr
    assert not (tmp_path / "o").exists()


def test_set_overrides_by_dotted_path(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text("duration: 5\nevents:\n  - {time: 1, target: ctrl.radius, action: set, value: 2}\n")
    sc = scenario.load(path, ["duration=3", "fmus.ctrl.parameters.radius=2.0", "events[0].time=2.5",
                              "robot.base_xyz=[0, 0, 0.5]", "outputs.signals=[plant.pos]"])
    assert sc.duration == 3 and sc.ctrl_parameters()["radius"] == 2.0 and sc.events[0].time == 2.5
    assert sc.robot.base_xyz == [0, 0, 0.5] and sc.outputs.signals == ["plant.pos"]
    with pytest.raises(scenario.ScenarioError) as e:
        scenario.load(path, ["robot.colour=red"])
    assert e.value.field == "robot.colour"
    with pytest.raises(scenario.ScenarioError) as e:
        scenario.load(path, ["events[3].time=1"])
    assert "events[3]" in str(e.value)
    with pytest.raises(scenario.ScenarioError) as e:
        scenario.load(path, ["duration"])
    assert "key=value" in str(e.value)


def test_base_is_merged_and_this_file_wins(tmp_path):
    (tmp_path / "_b.yaml").write_text("duration: 9\nfmus:\n  ctrl:\n    parameters: {radius: 2.0, mode: 1}\n")
    (tmp_path / "s.yaml").write_text("base: _b.yaml\nfmus:\n  ctrl:\n    parameters: {mode: 2}\n")
    sc = scenario.load(tmp_path / "s.yaml")
    assert sc.duration == 9 and sc.ctrl_parameters() == {"radius": 2.0, "mode": 2} and sc.name == "s"
    (tmp_path / "loop.yaml").write_text("base: loop.yaml\nduration: 1\n")
    with pytest.raises(scenario.ScenarioError, match="circular"):
        scenario.load(tmp_path / "loop.yaml")


def test_paper_terrain_follows_the_controller_radius(tmp_path):
    (tmp_path / "s.yaml").write_text("duration: 1\nterrain: {kind: paper}\n"
                                     "fmus: {ctrl: {parameters: {radius: 2.5, turn_dir: -1}}}\n")
    sc = scenario.load(tmp_path / "s.yaml")
    assert sc.terrain == {"kind": "paper", "radius": 2.5, "direction": -1}


def test_shipped_scenarios_validate_and_differ_where_they_should():
    shipped = {p.stem: p for p, _ in scenario.shipped()}
    assert {"paper_fixed_impedance", "paper_variable_impedance", "paper_proposed", "flat_turn",
            "straight_trot"} <= set(shipped)
    loaded = {k: scenario.load(p) for k, p in shipped.items()}
    for sc in loaded.values():
        assert sc.duration == 60.0 and sc.description
    assert [loaded[f"paper_{k}"].ctrl_parameters()["mode"] for k in
            ("fixed_impedance", "variable_impedance", "proposed")] == [0, 1, 2]
    for k in ("paper_fixed_impedance", "paper_variable_impedance", "paper_proposed"):
        assert loaded[k].terrain["kind"] == "paper" and loaded[k].ctrl_parameters()["radius"] == 1.5
    assert loaded["flat_turn"].terrain["kind"] == "flat" and loaded["flat_turn"].ctrl_parameters()["radius"] == 1.5
    assert loaded["straight_trot"].ctrl_parameters()["turn_dir"] == 0
