"""`quadturn schema`: the JSON Schemas of scenario and sweep files accept every shipped file, refuse what the CLI
refuses (a sample), describe every field, and are what the CLI prints."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import jsonschema
import pytest
import yaml

from quadturn import scenario, schema
from quadturn.controller.variables import PARAMETERS

QUADTURN = str(Path(sys.executable).parent / "quadturn")
SCENARIO = schema.scenario_schema()
SWEEP = schema.sweep_schema()


def _validator(s):
    return jsonschema.Draft202012Validator(s)


def _fields(s: dict):
    """(where, property schema) of every property in ``s`` and its $defs, recursing into inline objects."""
    def walk(where, node):
        for name, prop in node.get("properties", {}).items():
            yield f"{where}.{name}", prop
            if prop.get("type") == "object" or "properties" in prop:
                yield from walk(f"{where}.{name}", prop)
    yield from walk("", s)
    for name, d in s.get("$defs", {}).items():
        yield from walk(name, d)


@pytest.mark.parametrize("kind", ["scenario", "sweep"])
def test_schemas_are_valid_json_schema(kind):
    jsonschema.Draft202012Validator.check_schema(SCENARIO if kind == "scenario" else SWEEP)


@pytest.mark.parametrize("path", [p for p, _ in scenario.shipped()] + sorted(scenario.shipped_dir().glob("_*.yaml")),
                         ids=lambda p: p.name)
def test_every_shipped_scenario_validates(path):
    errors = [e.message for e in _validator(SCENARIO).iter_errors(yaml.safe_load(path.read_text()))]
    assert not errors, errors


@pytest.mark.parametrize("path", [p for p, _ in scenario.shipped_sweeps()], ids=lambda p: p.name)
def test_every_shipped_sweep_validates(path):
    errors = [e.message for e in _validator(SWEEP).iter_errors(yaml.safe_load(path.read_text()))]
    assert not errors, errors


@pytest.mark.parametrize("kind", ["scenario", "sweep"])
def test_every_field_is_described(kind):
    bare = [where for where, prop in _fields(SCENARIO if kind == "scenario" else SWEEP)
            if not prop.get("description")]
    assert not bare


def test_controller_parameters_carry_the_variables_table():
    props = SCENARIO["properties"]["fmus"]["properties"]["ctrl"]["properties"]["parameters"]["properties"]
    assert list(props) == [v.name for v in PARAMETERS]
    radius = next(v for v in PARAMETERS if v.name == "radius")
    assert props["radius"]["default"] == radius.starts[0]
    assert props["radius"]["minimum"] == radius.min and props["radius"]["maximum"] == radius.max
    assert f"[{radius.unit}]" in props["radius"]["description"]


BAD_SCENARIOS = {
    "unknown top-level key": {"duration": 1.0, "durations": 2.0},
    "no duration, no base": {"seed": 1},
    "duration <= 0": {"duration": 0.0},
    "duration a string": {"duration": "long"},
    "bad detector": {"duration": 1.0, "robot": {"detector": "physx"}},
    "bad crop": {"duration": 1.0, "robot": {"crop": "maybe"}},
    "q0 of 11 angles": {"duration": 1.0, "robot": {"q0": [0.0] * 11}},
    "unknown terrain kind": {"duration": 1.0, "terrain": {"kind": "lava"}},
    "unknown terrain field": {"duration": 1.0, "terrain": {"kind": "flat", "bumpiness": 3}},
    "unknown controller parameter": {"duration": 1.0, "fmus": {"ctrl": {"parameters": {"raduis": 1.5}}}},
    "controller parameter out of range": {"duration": 1.0, "fmus": {"ctrl": {"parameters": {"radius": -1.0}}}},
    "bad event action": {"duration": 1.0, "events": [{"time": 0.5, "target": "ctrl.radius", "action": "toggle",
                                                       "value": 1}]},
    "bad sensor kind": {"duration": 1.0, "sensors": [{"connection": "ctrl.rpy", "kind": "jitter", "value": 0.1}]},
    "plant step too long": {"duration": 1.0, "steps": {"plant": 0.5}},
}


@pytest.mark.parametrize("crop", ["auto", "on", "off", True, False])
def test_schema_takes_robot_crop_as_the_cli_does(crop):
    """YAML reads on/off as booleans: the schema takes them as the CLI does (tests/test_crop.py)."""
    assert not list(_validator(SCENARIO).iter_errors({"duration": 1.0, "robot": {"crop": crop}}))


@pytest.mark.parametrize("case", list(BAD_SCENARIOS))
def test_schema_refuses_what_the_cli_refuses(case, tmp_path):
    data = BAD_SCENARIOS[case]
    assert list(_validator(SCENARIO).iter_errors(data)), f"the schema accepts {case}"
    f = tmp_path / "bad.yaml"
    f.write_text(yaml.safe_dump(data))
    r = subprocess.run([QUADTURN, "run", str(f), "--out", str(tmp_path / "out")],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2, (case, r.stderr)
    assert r.stderr.startswith("quadturn: error:") and "Traceback" not in r.stderr
    assert not (tmp_path / "out").exists()


BAD_SWEEPS = {
    "unknown key": {"scenario": "../flat_turn.yaml", "grids": {}},
    "seeds a string": {"scenario": "../flat_turn.yaml", "seeds": "all"},
    "limit 0": {"scenario": "../flat_turn.yaml", "limit": 0},
    "distribution of two kinds": {"scenario": "../flat_turn.yaml",
                                  "random": {"n": 2, "parameters": {"seed": {"uniform": [0, 1], "choice": [1]}}}},
}


@pytest.mark.parametrize("case", list(BAD_SWEEPS))
def test_sweep_schema_refuses(case):
    assert list(_validator(SWEEP).iter_errors(BAD_SWEEPS[case])), f"the schema accepts {case}"


@pytest.mark.parametrize("flag", [[], ["--sweep"]])
def test_cli_prints_the_schema(flag):
    r = subprocess.run([QUADTURN, "schema", *flag], capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout) == (SWEEP if flag else SCENARIO)
