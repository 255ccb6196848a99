"""Sweep files: expansion, ids, rerun commands, random draws and the errors that exit 2 (no cluster needed)."""

from __future__ import annotations

import shlex
from pathlib import Path

import pytest

from quadturn import cli, scenario
from quadturn.sweep.spec import format_value, load_sweep

ROOT = Path(__file__).resolve().parents[1]
SWEEPS = ROOT / "scenarios" / "sweeps"
FLAT = ROOT / "scenarios" / "flat_turn.yaml"


def _write(tmp_path: Path, text: str, name: str = "s.yaml") -> Path:
    p = tmp_path / name
    p.write_text(text.replace("BASE", str(FLAT)))
    return p


def test_smoke_and_robustness_expand():
    smoke = load_sweep(SWEEPS / "smoke.yaml")
    assert len(smoke.runs) >= 4
    assert len({r.id for r in smoke.runs}) == len(smoke.runs)
    assert [r.id for r in load_sweep(SWEEPS / "smoke.yaml").runs] == [r.id for r in smoke.runs]
    rob = load_sweep(SWEEPS / "robustness.yaml")
    assert len(rob.runs) == rob.total == 1200
    combos = {(r.values["fmus.ctrl.parameters.mode"], r.values["terrain.max_height"]) for r in rob.runs}
    assert combos == {(m, h) for m in (0, 1, 2) for h in (0.02, 0.03)}
    assert sorted({r.seed for r in rob.runs}) == list(range(200))
    assert all("fmus.ctrl.parameters.radius=1.5" in r.overrides for r in rob.runs)
    # seed-major order: a limit keeps whole blocks of the first seeds
    sub = load_sweep(SWEEPS / "robustness.yaml", limit=12)
    assert [r.id for r in sub.runs] == [r.id for r in rob.runs[:12]]
    assert {r.seed for r in sub.runs} == {0, 1} and sub.total == 1200
    short = load_sweep(SWEEPS / "robustness.yaml", ["duration=5"], limit=6)
    assert "duration=5" in short.runs[0].overrides
    assert {r.id for r in short.runs}.isdisjoint(r.id for r in rob.runs)


def test_rerun_commands_parse_to_the_same_scenario():
    sw = load_sweep(SWEEPS / "smoke.yaml")
    parser = cli.build_parser()
    for run in sw.runs:
        argv = shlex.split(run.command)
        assert argv[:2] == ["quadturn", "run"]
        args = parser.parse_args(argv[1:])
        assert args.func is cli.cmd_run
        a = scenario.load(args.scenario, args.sets)
        b = scenario.load(sw.scenario, list(run.overrides))
        assert a.model_dump() == b.model_dump()
        for key, value in run.values.items():
            node = a.model_dump()
            for part in key.split("."):
                node = node[part]
            assert node == value or (isinstance(value, dict) and value.items() <= node.items())


@pytest.mark.parametrize("v", [1e-05, 0.1, 1.5, 3, -2, True, "x y", [1, 2.5], {"kind": "random", "seed": 3}, None])
def test_format_value_round_trips(v):
    import yaml

    assert yaml.safe_load(format_value(v)) == v


def test_random_draws_are_seeded_and_in_bounds(tmp_path):
    p = _write(tmp_path, """
scenario: BASE
set: {duration: 2}
grid: {fmus.ctrl.parameters.mode: [1, 2]}
random:
  n: 5
  seed: 7
  parameters:
    fmus.ctrl.parameters.imp_K: {uniform: [5000, 12000]}
    fmus.ctrl.parameters.geo_gain: {loguniform: [0.5, 5]}
    fmus.ctrl.parameters.comp_enable: {choice: [0, 1]}
seeds: [3, 4]
""")
    a, b = load_sweep(p), load_sweep(p)
    assert len(a.runs) == 2 * 5 * 2
    assert [r.id for r in a.runs] == [r.id for r in b.runs]
    ks = [r.values["fmus.ctrl.parameters.imp_K"] for r in a.runs]
    assert all(5000 <= k <= 12000 for k in ks) and len(set(ks)) == 5
    assert all(0.5 <= r.values["fmus.ctrl.parameters.geo_gain"] <= 5 for r in a.runs)
    assert {r.values["fmus.ctrl.parameters.comp_enable"] for r in a.runs} <= {0, 1}
    assert a.axes == ["fmus.ctrl.parameters.mode", "fmus.ctrl.parameters.imp_K", "fmus.ctrl.parameters.geo_gain",
                      "fmus.ctrl.parameters.comp_enable"]
    assert a.runs[0].overrides[-1] == "terrain.seed=3" and a.runs[-1].overrides[-1] == "terrain.seed=4"
    other = p.read_text().replace("seed: 7", "seed: 8")
    c = load_sweep(_write(tmp_path, other, "o.yaml"))
    assert [r.values["fmus.ctrl.parameters.imp_K"] for r in c.runs] != ks


BAD = [
    ("scenario: BASE\ngird: {duration: [1]}\n", "gird", "unknown key"),
    ("grid: {duration: [1]}\n", "scenario", "required"),
    ("scenario: nothere.yaml\n", "scenario", "not found"),
    ("scenario: BASE\ngrid: {duration: []}\n", "grid", "at least one value"),
    ("scenario: BASE\nrandom: {n: 2, parameters: {duration: {uniform: [3, 1]}}}\n", "random.parameters.duration",
     "lo <= hi"),
    ("scenario: BASE\nrandom: {n: 2, parameters: {duration: {normal: [3, 1]}}}\n", "random.parameters.duration",
     "unknown key"),
    ("scenario: BASE\nrandom: {n: 0, parameters: {duration: {choice: [1]}}}\n", "random.n", "greater than"),
    ("scenario: BASE\nseeds: {start: 0, count: 0}\n", "seeds", ""),
    ("scenario: BASE\nseeds: [1, 1]\n", "seeds", "distinct"),
    ("scenario: BASE\ngrid: {fmus.ctrl.paramters.radius: [1.0, 2.0]}\n", "grid.fmus.ctrl.paramters.radius",
     "unknown key"),
    ("scenario: BASE\ngrid: {fmus.ctrl.parameters.radiuss: [1.0]}\n", "grid.fmus.ctrl.parameters.radiuss",
     "unknown controller parameter"),
    ("scenario: BASE\ngrid: {terrain.heigth: [0.01]}\n", "grid.terrain.heigth", "unknown field"),
    ("scenario: BASE\nset: {duration: 2}\ngrid: {duration: [1, 2]}\n", "duration", "both fixed"),
    ("scenario: BASE\nset: {duration: -1}\n", "scenario", "duration"),
    ("scenario: BASE\ngrid:\n  events[0].time: [1]\n", "grid.events[0].time", "not an existing list element"),
    ("scenario: BASE\ngrid: {mode: [1, 1]}\n", "grid", ""),
    ("scenario: BASE\nlimit: 0\n", "limit", "greater than"),
    ("[1, 2]\n", "", "mapping"),
    ("scenario: [\n", "", "invalid YAML"),
]


@pytest.mark.parametrize("text,field,words", BAD)
def test_bad_sweep_files_exit_2_naming_the_field(tmp_path, capsys, text, field, words):
    p = _write(tmp_path, text)
    code = cli.main(["sweep", str(p), "--out", str(tmp_path / "out"), "-q"])
    err = capsys.readouterr().err
    assert code == 2, err
    assert str(p) in err
    assert f": {field}" in err if field else "error" in err
    assert words in err
    assert not (tmp_path / "out").exists()


def test_bad_options_exit_2(tmp_path, capsys):
    smoke = str(SWEEPS / "smoke.yaml")
    assert cli.main(["sweep", smoke, "--workers", "0", "-q"]) == 2
    assert "--workers" in capsys.readouterr().err
    assert cli.main(["sweep", smoke, "--workers", "2", "--scheduler", "tcp://127.0.0.1:1", "-q"]) == 2
    assert "--scheduler" in capsys.readouterr().err
    assert cli.main(["sweep", smoke, "--set", "duration", "-q"]) == 2
    assert "--set" in capsys.readouterr().err
    f = tmp_path / "file"
    f.write_text("x")
    assert cli.main(["sweep", smoke, "--out", str(f), "-q"]) == 2
    assert "--out" in capsys.readouterr().err


def test_list_prints_ids_and_commands(capsys):
    assert cli.main(["sweep", str(SWEEPS / "robustness.yaml"), "--limit", "3", "--list"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 3
    assert all(len(line.split()[0]) == 12 and "quadturn run" in line for line in lines)
