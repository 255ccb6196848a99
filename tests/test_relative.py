"""Scenario values in the robot's own units (``relative:``, quadturn.scenario.Relative): the absolute values they
resolve to, computed by hand (HUNTER: L = 0.6 m, stance 0.36 m, stride 0.1 m; a1 from ``quadturn robot show``),
the paper terrain's ``bump_scale``, every bad input (exit 2 naming the file and the field), the round trip of the
resolved scenario, a sweep over robots and radii, and a robot's defaults alone."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from quadturn import models, scenario
from quadturn.cli import main
from quadturn.master.checkpoint import resolved
from quadturn.plant.terrain import PAPER_BUMP_HEIGHTS, TerrainError, TerrainSpec
from quadturn.sweep.spec import load_sweep

NEEDS_ROBOTS = pytest.mark.skipif(not models.example_robot_data(), reason=f"needs {models.INSTALL}")
RANDOM = "{kind: random, max_height: 0.04, extent: 12, max_size: 0.8, min_size: 0.2, clear_radius: 1, " \
         "density: 0.4, seed: 3}"


def _write(tmp_path, text, name="s.yaml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def _relative(tmp_path, robot="hunter", extra=""):
    return _write(tmp_path, f"duration: 1\nrobot: {{model: {robot}}}\nrelative:\n  radius: 2.5\n  stride: 1.5\n"
                            f"  terrain: {RANDOM}\nfmus: {{ctrl: {{parameters: {{turn_dir: 1}}}}}}\n{extra}")


def _expected(length, stance, stride):
    """The brief's example in metres, by hand: radius 2.5 L, stride 1.5 x, heights x stance, lengths x L,
    density per L^2."""
    return ({"turn_dir": 1, "radius": 2.5 * length, "stride": 1.5 * stride},
            {"kind": "random", "max_height": 0.04 * stance, "extent": 12 * length, "max_size": 0.8 * length,
             "min_size": 0.2 * length, "clear_radius": 1 * length, "density": 0.4 / length**2, "seed": 3})


def _check(sc, params, terrain):
    assert sc.ctrl_parameters() == pytest.approx(params, rel=1e-12)
    assert sc.terrain.keys() == terrain.keys()
    assert {k: v for k, v in sc.terrain.items() if k != "kind"} == \
        pytest.approx({k: v for k, v in terrain.items() if k != "kind"}, rel=1e-12)
    assert sc.terrain["kind"] == terrain["kind"] and sc.relative is None


def test_hunter_values_resolve_to_metres_by_hand(tmp_path):
    sc = scenario.load(_relative(tmp_path))
    _check(sc, *_expected(0.6, 0.36, 0.1))
    assert sc.ctrl_parameters()["radius"] == pytest.approx(1.5) and sc.terrain["density"] == pytest.approx(1 / 0.9)


@NEEDS_ROBOTS
def test_a1_values_resolve_with_the_numbers_robot_show_prints(tmp_path, capsys):
    assert main(["robot", "show", "a1"]) == 0
    text = capsys.readouterr().out
    hip_x = float(re.search(r"hips at x = \+-([\d.]+)", text).group(1))
    m = re.search(r"h = ([\d.]+) m, stance ([\d.]+) m, stride ([\d.]+) m", text)
    length, stance, stride = (float(g) for g in m.groups())
    assert hip_x == 0.1805 and length == pytest.approx(2 * hip_x)  # L: the fore-to-hind hip distance
    sc = scenario.load(_relative(tmp_path, "a1"))
    params, terrain = _expected(2 * hip_x, stance, stride)
    assert sc.ctrl_parameters()["radius"] == pytest.approx(0.9025, rel=1e-12)
    # stance and stride as printed (4 significant digits)
    assert sc.ctrl_parameters()["stride"] == pytest.approx(params["stride"], rel=1e-3)
    assert sc.terrain["max_height"] == pytest.approx(terrain["max_height"], rel=1e-3)
    assert sc.terrain["extent"] == pytest.approx(12 * 0.361, rel=1e-12)
    assert sc.terrain["density"] == pytest.approx(0.4 / 0.361**2, rel=1e-12)


def test_paper_bump_scale_default_is_the_paper_and_scales_heights():
    heights = [b[1][2] for b in TerrainSpec.paper().boxes()]
    assert heights == list(PAPER_BUMP_HEIGHTS)  # bit for bit: HUNTER's paper terrain unchanged
    scaled = [b[1][2] for b in TerrainSpec.paper(bump_scale=0.5, bump_steps=2).boxes()]
    assert scaled == pytest.approx(np.repeat(np.array(PAPER_BUMP_HEIGHTS) * 0.5, 2) * np.tile([1, 0.5], 4))
    for bad in (0.0, -1.0, 1e3, float("nan")):
        with pytest.raises(TerrainError) as e:
            TerrainSpec.paper(bump_scale=bad)
        assert e.value.field == "bump_scale"


def test_paper_terrain_in_robot_units(tmp_path):
    path = _write(tmp_path, "duration: 1\nrelative:\n  radius: 2.5\n  terrain: {kind: paper, bump_height: 0.04, "
                            "bump_length: 0.667, bump_width: 1.167, first_angle: 0.5}\n")
    sc = scenario.load(path)
    t = dict(sc.terrain)
    assert t.pop("kind") == "paper" and t == pytest.approx({"bump_scale": 0.04 * 0.36 / 0.02, "bump_length": 0.4002,
                                                            "bump_width": 0.7002, "first_angle": 0.5, "radius": 1.5})
    tops = [b[1][2] for b in TerrainSpec.from_dict(sc.terrain).boxes()]
    assert tops == pytest.approx([0.017 * 0.72, 0.02 * 0.72, 0.015 * 0.72, 0.017 * 0.72])
    assert max(tops) == pytest.approx(0.04 * 0.36)  # the tallest bump: 4 % of the stance height


BAD = {
    "negative_radius": ("relative: {radius: -1}\n", "relative.radius", "greater than 0"),
    "string_stride": ("relative: {stride: fast}\n", "relative.stride", "valid number"),
    "bool_radius": ("relative: {radius: true}\n", "relative.radius", "valid number"),
    "unknown_key": ("relative: {radiuss: 2}\n", "relative.radiuss", "unknown key"),
    "unknown_terrain_key": ("relative: {terrain: {kind: random, bumpiness: 2}}\n", "relative.terrain.bumpiness",
                            "unknown field"),
    "negative_height": ("relative: {terrain: {kind: random, max_height: -0.04}}\n", "relative.terrain.max_height",
                        "stance heights"),
    "string_extent": ("relative: {terrain: {kind: random, extent: wide}}\n", "relative.terrain.extent",
                      "body lengths L"),
    "negative_density": ("relative: {terrain: {kind: random, density: -1}}\n", "relative.terrain.density",
                         "boxes per L"),
    "bump_height_on_random": ("relative: {terrain: {kind: random, bump_height: 0.04}}\n",
                              "relative.terrain.bump_height", "paper kind"),
    "sizes_resolved": ("relative: {terrain: {kind: random, min_size: 0.9, max_size: 0.5}}\n",
                       "relative.terrain.min_size", "exceeds max_size"),
    "terrain_not_mapping": ("relative: {terrain: [1, 2]}\n", "relative.terrain", "valid dictionary"),
    "radius_both_ways": ("relative: {radius: 2.5}\nfmus: {ctrl: {parameters: {radius: 1.5}}}\n", "relative.radius",
                         "fmus.ctrl.parameters.radius"),
    "stride_both_ways": ("relative: {stride: 1}\nfmus: {ctrl: {parameters: {stride: 0.1}}}\n", "relative.stride",
                         "fmus.ctrl.parameters.stride"),
    "terrain_both_ways": ("relative: {terrain: {kind: flat}}\nterrain: {kind: flat}\n", "relative.terrain",
                          "given with terrain"),
    "radius_too_small": ("relative: {radius: 0.1}\n", "relative.radius", "b/2"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_relative_values_exit_2_naming_file_and_field(case, tmp_path, capsys):
    text, field, words = BAD[case]
    path = _write(tmp_path, "duration: 1\n" + text)
    code = main(["run", str(path), "--out", str(tmp_path / "out"), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "Traceback" not in err, err
    assert f"{path}: {field}: " in err and words in err, err
    assert not (tmp_path / "out").exists()


def test_a_base_file_value_conflicts_too(tmp_path):
    _write(tmp_path, "duration: 1\nfmus: {ctrl: {parameters: {radius: 1.5}}}\n", "_b.yaml")
    path = _write(tmp_path, "base: _b.yaml\nrelative: {radius: 2.5}\n")
    with pytest.raises(scenario.ScenarioError) as e:
        scenario.load(path)
    assert e.value.field == "relative.radius" and "fmus.ctrl.parameters.radius = 1.5" in e.value.message
    with pytest.raises(scenario.ScenarioError) as e:  # a shipped HUNTER scenario sets its paper radius
        scenario.load(scenario.find("flat_turn"), ["relative.radius=2.5"])
    assert e.value.field == "relative.radius"


def test_resolved_scenario_round_trips_to_the_same_run(tmp_path):
    sc = scenario.load(_relative(tmp_path, extra="outputs: {interval: 0.01, replay_rate: 0}\n"),
                       ["duration=0.3"])
    data = resolved(sc)
    assert "relative" not in data and data["fmus"]["ctrl"]["parameters"]["radius"] == sc.ctrl_parameters()["radius"]
    again = scenario.from_dict(json.loads(json.dumps(data)), sc.file, sc.name)
    assert again.model_dump() == sc.model_dump() and resolved(again) == data
    copy = _write(tmp_path, json.dumps(data), "resolved.yaml")  # JSON is YAML
    outs = []
    for i, path in enumerate((sc.file, copy)):
        out = tmp_path / f"o{i}"
        args = ["run", str(path), "--out", str(out), "--no-report", "-q"] + (["--set", "duration=0.3"] if i == 0
                                                                             else [])
        assert main(args) == 0
        outs.append(out)
    assert (outs[0] / "timeseries.csv").read_bytes() == (outs[1] / "timeseries.csv").read_bytes()
    s = json.loads((outs[0] / "summary.json").read_text())
    assert s["parameters"]["radius"] == pytest.approx(1.5) and s["parameters"]["stride"] == pytest.approx(0.15)
    assert s["terrain"]["spec"]["extent"] == pytest.approx(7.2) and s["terrain"]["spec"]["seed"] == 3


@NEEDS_ROBOTS
def test_sweep_over_robots_and_relative_radii_expands_to_absolute_radii(tmp_path):
    path = _write(tmp_path, f"scenario: {scenario.find('robot_turn').resolve()}\nset: {{duration: 1}}\n"
                            "grid:\n  robot.model: [hunter, a1]\n  relative.radius: [1.5, 10]\n", "sw.yaml")
    sweep = load_sweep(path)
    radii = []
    for run in sweep.runs:
        data = sweep.raw()
        for o in run.overrides:
            scenario.apply_override(data, o)
        radii.append((run.values["robot.model"], sweep.validate(data).ctrl_parameters()["radius"]))
    assert radii == [("hunter", pytest.approx(0.9)), ("hunter", pytest.approx(6.0)),
                     ("a1", pytest.approx(1.5 * 0.361)), ("a1", pytest.approx(3.61))]


@NEEDS_ROBOTS
def test_a_sweep_over_robot_mappings_runs_each_robot(tmp_path):
    """The grid axis of robot mappings (solo12 needs other options than the rest) reaches the workers with each
    robot's files (the sweep sends them along)."""
    path = _write(tmp_path, f"scenario: {scenario.find('robot_turn').resolve()}\nset: {{duration: 0.05}}\n"
                            "grid:\n  robot: [{model: hunter}, {model: a1, collision: feet_and_trunk}]\n", "sw.yaml")
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out), "--workers", "1", "-q"]) == 0
    rows = [json.loads(line) for line in (out / "runs.jsonl").read_text().splitlines()]
    assert [r["status"] for r in rows] == ["completed", "completed"], rows


@NEEDS_ROBOTS
def test_defaults_alone_run_with_the_robots_scaled_defaults(tmp_path):
    """A scenario of only robot.model, terrain, duration, radius and turn_dir (no base) runs the proposed
    controller with the robot's own defaults (quadturn.controller.variables.parameters), none of HUNTER's."""
    from quadturn.controller.variables import parameters

    path = _write(tmp_path, "robot: {model: a1}\nterrain: {kind: flat}\nduration: 0.2\n"
                            "fmus: {ctrl: {parameters: {radius: 0.9, turn_dir: -1}}}\n")
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out), "--no-report", "-q"]) == 0
    got = json.loads((out / "summary.json").read_text())["parameters"]
    want = {v.name: list(v.start) if isinstance(v.start, tuple) else v.start for v in parameters(models.resolve("a1"))}
    want.update(radius=0.9, turn_dir=-1)
    assert got == want and got["mode"] == 2
    hunter = {v.name: v.start for v in parameters(models.resolve("hunter"))}
    assert got["stance_height"] != hunter["stance_height"] and got["stride"] != hunter["stride"]


def test_shipped_robot_studies_use_robot_units():
    """The robot studies set no absolute radius, stride or terrain (they would pin HUNTER's numbers on others)."""
    sc = scenario.load(scenario.find("robot_turn"))
    assert sc.ctrl_parameters() == {"turn_dir": 1, "radius": pytest.approx(1.5)} and sc.terrain == {"kind": "flat"}
    for name in ("robots_envelope", "robots_tuning", "robots_paper", "robots_heldout"):
        text = scenario.find(name, "sweep").read_text()
        assert "fmus.ctrl.parameters.radius" not in text and "fmus.ctrl.parameters.stride" not in text
        assert "\n  terrain" not in text and "relative.terrain" in text
