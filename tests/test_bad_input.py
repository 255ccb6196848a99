"""Bad input exits 2 with one stderr line naming the file, the field and what was expected; no traceback and
nothing written or left behind. One test group per class of issue 12, section 3."""

from __future__ import annotations

import errno
import os
import shutil
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import pytest

from quadturn import scenario
from quadturn.cli import main

ROOT = Path(__file__).resolve().parents[1]
FLAT = ROOT / "scenarios" / "flat_turn.yaml"
PAPER = ROOT / "scenarios" / "paper_proposed.yaml"
QUADTURN = str(Path(sys.executable).parent / "quadturn")


def _refused(capsys, tmp_path: Path, argv: list[str], *words: str, before: set[str] | None = None) -> str:
    """Run the CLI in-process; assert exit 2, one line holding every word, no traceback, nothing new in
    ``tmp_path``. Returns the line."""
    before = {p.name for p in tmp_path.iterdir()} if before is None else before
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("quadturn: error: "), err
    assert "Traceback" not in err
    for w in words:
        assert w in lines[0], (w, lines[0])
    assert {p.name for p in tmp_path.iterdir()} == before, "something was written"
    return lines[0]


def _scenario(tmp_path: Path, text: str, name: str = "s.yaml", base: Path = FLAT) -> Path:
    p = tmp_path / name
    p.write_text(f"base: {base}\nduration: 0.05\n" + text)
    return p


def _run(capsys, tmp_path, text: str, field: str, *words: str, base: Path = FLAT) -> str:
    p = _scenario(tmp_path, text, base=base)
    return _refused(capsys, tmp_path, ["run", str(p), "--out", str(tmp_path / "out"), "--no-report", "-q"],
                    str(p), f": {field}: ", *words)


# ------------------------------------------------------------------------------- values no field can mean
@pytest.mark.parametrize("text,field,words", [
    ("outputs: {interval: .inf}\n", "outputs.interval", "finite"),
    ("events: [{time: .inf, target: ctrl.radius, action: set, value: 2}]\n", "events[0].time", "finite"),
    ("events: [{time: 0.01, target: plant, action: push, force: [.nan, 0, 0], duration: 0.1}]\n",
     "events[0].force[0]", "finite"),
    ("events: [{time: 0.01, target: plant, action: push, force: [1, 0, 0], duration: -.inf}]\n",
     "events[0].duration", "finite"),
    ("robot: {q0: [0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, .nan]}\n", "robot.q0[11]", "finite"),
    ("fmus: {ctrl: {parameters: {kp: [300, .inf, 300]}}}\n", "fmus.ctrl.parameters.kp", "finite"),
    ("steps: {communication: 1.0e-9, plant: 1.0e-9}\n", "steps.communication", "greater than or equal to 0.000001"),
    ("outputs: {interval: 1.0e+300}\n", "outputs.interval", "less than or equal to 100000"),
    ("seed: -1\n", "seed", "greater than or equal to 0"),
    ("seed: 1.5\n", "seed", "valid integer"),
    ("auto_connect: 1\n", "auto_connect", "valid boolean"),
    ("robot: {yaw0: '0.5'}\n", "robot.yaw0", "valid number"),
    ("robot: {fall_height: true}\n", "robot.fall_height", "valid number"),
    ("terrain: {kind: random, max_height: 1.0e+300}\n", "terrain.max_height", "<= 1000 m"),
    ("terrain: {kind: random, friction: 1.0e+9}\n", "terrain.friction", "(0, 10]"),
    ("terrain: {kind: random, seed: .inf}\n", "terrain.seed", "expected an integer, got inf"),
    ("events: [{time: 1.0e+305, target: plant, action: push, force: [1, 0, 0], duration: 0.1}]\n",
     "events[0].time", "less than or equal to 100000"),
    ("fmus: {ctrl: {parameters: {radius: 1" + "0" * 400 + "}}}\n", "fmus.ctrl.parameters.radius", "finite number"),
    ("events: [{time: 0.01, target: ctrl.radius, action: set, value: -1" + "0" * 400 + "}]\n", "events[0].value",
     "finite number"),
    ("terrain: {kind: random, max_height: 1" + "0" * 400 + "}\n", "terrain.max_height", "a float can hold"),
    ("fmus: {ctrl: {path: \"a\\0b.fmu\"}}\n", "fmus.ctrl.path", "NUL byte"),
    (f"fmus: {{ctrl: {{path: {'a' * 300}.fmu}}}}\n", "fmus.ctrl.path", "too long"),
])
def test_values_no_field_can_mean(capsys, tmp_path, text, field, words):
    _run(capsys, tmp_path, text, field, words)


def test_a_base_no_file_system_can_take(capsys, tmp_path):
    p = tmp_path / "s.yaml"
    p.write_text('base: "a\\0b.yaml"\nduration: 1\n')
    _refused(capsys, tmp_path, ["run", str(p), "--out", str(tmp_path / "o"), "-q"], f"{p}: base: ", "NUL byte")


@pytest.mark.parametrize("text,words", [
    ('description: "\\ud800"\n', "unpaired surrogate"),
    ('robot: {"co\\nlour\\x1e": red}\n', "co\\nlour\\x1e"),
])
def test_text_that_would_break_the_one_line(capsys, tmp_path, text, words):
    p = _scenario(tmp_path, text)
    _refused(capsys, tmp_path, ["run", str(p), "--out", str(tmp_path / "o"), "-q"], str(p), words)


def test_nan_push_is_refused_before_a_compare_runs_anything(capsys, tmp_path):
    bad = _scenario(tmp_path, "events: [{time: 0.5, target: plant, action: push, force: [.nan, 0, 0], "
                              "duration: 0.1}]\n", "bad.yaml")
    _refused(capsys, tmp_path, ["compare", str(FLAT), str(bad), "--set", "duration=0.6", "--out",
                                str(tmp_path / "cmp"), "--no-report", "-q"], str(bad), "events[0].force[0]")


def test_event_after_the_end_is_a_warning_not_an_error(capsys, tmp_path):
    p = _scenario(tmp_path, "events: [{time: 5.0, target: ctrl.radius, action: set, value: 2}]\n")
    assert main(["run", str(p), "--out", str(tmp_path / "o"), "--no-report", "-q"]) == 0
    assert "events[0] at t = 5.0 s is at or after the end of the run" in capsys.readouterr().err


def test_a_huge_recording_is_refused_with_its_size(capsys, tmp_path):
    p = tmp_path / "s.yaml"
    p.write_text(f"base: {FLAT}\nduration: 100000\noutputs: {{interval: 0.001}}\n")
    t0 = time.perf_counter()
    _refused(capsys, tmp_path, ["run", str(p), "--out", str(tmp_path / "o"), "-q"], str(p), ": outputs.interval: ",
             "100000000 rows", "GiB", "over the 2 GiB limit", "larger outputs.interval")
    assert time.perf_counter() - t0 < 10


def test_the_recording_check_counts_the_resolved_columns(capsys, tmp_path):
    """Few names, many columns: the lower bound passes at load, the execution refuses with the real count."""
    p = tmp_path / "s.yaml"
    p.write_text(f"base: {FLAT}\nduration: 20000\noutputs: {{interval: 0.001, signals: ['plant.*', 'ctrl.*']}}\n")
    assert scenario.load(p).n_rows == 20_000_000
    line = _refused(capsys, tmp_path, ["run", str(p), "--out", str(tmp_path / "o"), "-q"], str(p),
                    ": outputs.interval: ", "20000000 rows x ", "GiB")
    assert "at least" not in line and int(line.split(" rows x ")[1].split()[0]) > 100


def test_a_sweep_of_absurd_size_is_refused_before_expanding(capsys, tmp_path):
    values = "[" + ", ".join(str(1 + i / 100) for i in range(100)) + "]"
    p = tmp_path / "sw.yaml"
    p.write_text(f"scenario: {FLAT}\ngrid:\n" + "".join(f"  fmus.ctrl.parameters.{k}: {values}\n" for k in
                                                        ("radius", "imp_M", "geo_gain", "period"))
                 + "seeds: {start: 0, count: 1000}\n")
    t0 = time.perf_counter()
    _refused(capsys, tmp_path, ["sweep", str(p), "--out", str(tmp_path / "o"), "-q"], str(p),
             "100000000000 runs", "100 x 100 x 100 x 100 x 1000", "over the 100000 limit", "limit: N")
    assert time.perf_counter() - t0 < 5


def test_a_limit_makes_a_huge_sweep_affordable(capsys, tmp_path):
    p = tmp_path / "sw.yaml"
    p.write_text(f"scenario: {FLAT}\nset: {{duration: 0.05}}\nseeds: {{start: 0, count: 1000000}}\n"
                 "grid: {fmus.ctrl.parameters.mode: [0, 1, 2]}\n")
    assert main(["sweep", str(p), "--limit", "4", "--list"]) == 0
    assert len(capsys.readouterr().out.splitlines()) == 4


# ------------------------------------------------------------------------------- valid YAML, surely wrong
def test_duplicate_keys_are_refused_naming_key_and_line(capsys, tmp_path):
    p = _scenario(tmp_path, "fmus: {ctrl: {parameters: {mode: 2, mode: 0}}}\n")
    _refused(capsys, tmp_path, ["run", str(p), "--out", str(tmp_path / "o"), "-q"], str(p), "duplicate key 'mode'",
             "line 3")


def test_duplicate_keys_in_a_base_file(capsys, tmp_path):
    b = tmp_path / "_b.yaml"
    b.write_text("duration: 1\nseed: 1\nseed: 2\n")
    p = tmp_path / "s.yaml"
    p.write_text("base: _b.yaml\n")
    _refused(capsys, tmp_path, ["run", str(p), "--out", str(tmp_path / "o"), "-q"], str(b),
             "duplicate key 'seed' (first given at line 2)", "line 3")


def test_duplicate_keys_in_a_sweep_and_in_set_values(capsys, tmp_path):
    p = tmp_path / "sw.yaml"
    p.write_text(f"scenario: {FLAT}\ngrid: {{duration: [1]}}\ngrid: {{duration: [2]}}\n")
    _refused(capsys, tmp_path, ["sweep", str(p), "--out", str(tmp_path / "o"), "-q"], str(p), "duplicate key 'grid'")
    _refused(capsys, tmp_path, ["run", str(FLAT), "--set", "fmus.ctrl.parameters={mode: 2, mode: 0}", "--out",
                                str(tmp_path / "o"), "-q"], "fmus.ctrl.parameters", "duplicate key 'mode'")


def test_yaml_nested_absurdly_deep(capsys, tmp_path):
    p = tmp_path / "s.yaml"
    p.write_text(f"base: {FLAT}\nduration: 0.05\ndescription: " + "[" * 3000 + "]" * 3000 + "\n")
    _refused(capsys, tmp_path, ["run", str(p), "--out", str(tmp_path / "o"), "-q"], str(p), "nested more than")


# ------------------------------------------------------------------------------- the field the user wrote
def test_paper_terrain_errors_name_the_controller_parameter(capsys, tmp_path):
    _run(capsys, tmp_path, "fmus: {ctrl: {parameters: {radius: 0}}}\n", "fmus.ctrl.parameters.radius", "outside",
         base=PAPER)
    line = _run(capsys, tmp_path, "fmus: {ctrl: {parameters: {radius: 15}}}\n", "fmus.ctrl.parameters.radius",
                "does not cover the terrain", "as terrain.radius of the paper terrain", base=PAPER)
    assert "terrain.ground_size:" not in line


def test_terrain_seed_errors_are_quadturn_text(capsys, tmp_path):
    line = _run(capsys, tmp_path, "terrain: {kind: random, seed: -1}\n", "terrain.seed", "integer >= 0")
    assert "non-negative" not in line  # numpy's wording


def test_a_controller_rule_on_a_default_names_what_the_user_wrote(capsys, tmp_path):
    _run(capsys, tmp_path, "fmus: {ctrl: {parameters: {imp_K_max: 100}}}\n", "fmus.ctrl.parameters.imp_K_max",
         "below imp_K_max")


# ------------------------------------------------------------------------------- sweeps: every value up front
@pytest.mark.parametrize("text,field,words", [
    ("grid: {fmus.ctrl.parameters.mode: [0, 7]}\n", "grid.fmus.ctrl.parameters.mode", ("value 7", "outside [0, 2]")),
    ("grid: {terrain: [{kind: flat}, {kind: random, extent: -1}]}\n", "grid.terrain", ("terrain.extent",)),
    ("random: {n: 3, parameters: {fmus.ctrl.parameters.radius: {uniform: [1, 20000]}}}\n",
     "random.parameters.fmus.ctrl.parameters.radius", ("value 20000", "outside")),
    ("random: {n: 3, parameters: {fmus.ctrl.parameters.mode: {choice: [2, 1, 5]}}}\n",
     "random.parameters.fmus.ctrl.parameters.mode", ("value 5",)),
    ("seeds: [0, 1, 5]\nseed_path: fmus.ctrl.parameters.turn_dir\n", "seed_path", ("value 5", "turn_dir")),
    ("grid: {fmus.ctrl.parameters.radius: [1, .nan]}\n", "grid.fmus.ctrl.parameters.radius",
     ("value .nan", "finite")),
    ("seeds: 5\n", "seeds", ("a list of seeds or {start: S, count: N}",)),
    ("seeds: {start: 0, count: x}\n", "seeds.count", ("valid integer",)),
])
def test_every_sweep_value_is_checked_up_front(capsys, tmp_path, text, field, words):
    p = tmp_path / "sw.yaml"
    p.write_text(f"scenario: {FLAT}\nset: {{duration: 0.05}}\n{text}")
    _refused(capsys, tmp_path, ["sweep", str(p), "--out", str(tmp_path / "o"), "-q"], str(p), f": {field}: ", *words)


# ------------------------------------------------------------------------------- files
def _read_fails(monkeypatch, target: Path, exc: OSError) -> None:
    real = os.open

    def fake_open(path, *a, **k):
        if Path(path).resolve() == target.resolve():
            raise exc
        return real(path, *a, **k)

    monkeypatch.setattr(os, "open", fake_open)


def test_unreadable_scenario_and_base(capsys, tmp_path, monkeypatch):
    b = tmp_path / "_b.yaml"
    b.write_text("duration: 0.05\n")
    p = tmp_path / "s.yaml"
    p.write_text("base: _b.yaml\n")
    for target in (p, b):
        with monkeypatch.context() as m:
            _read_fails(m, target, PermissionError(errno.EACCES, "Permission denied", str(target)))
            _refused(capsys, tmp_path, ["run", str(p), "--out", str(tmp_path / "o"), "-q"], str(target),
                     "cannot read the file: Permission denied")


@pytest.mark.skipif(sys.platform != "linux" or os.geteuid() == 0, reason="root reads anything")
def test_unreadable_scenario_for_real(tmp_path):
    p = tmp_path / "s.yaml"
    p.write_text("duration: 0.05\n")
    p.chmod(0)
    res = subprocess.run([QUADTURN, "run", str(p), "--out", str(tmp_path / "o")], capture_output=True, text=True)
    assert res.returncode == 2 and "Permission denied" in res.stderr and res.stderr.count("\n") == 1


@pytest.mark.parametrize("code,text", [(errno.EROFS, "Read-only file system"), (errno.ENOSPC, "No space left")])
def test_out_on_a_read_only_or_full_file_system(capsys, tmp_path, monkeypatch, code, text):
    from quadturn.master import observer

    def write_csv(self, path):
        Path(path).write_text("time [s]\n")  # a part of the file, then the disk refuses
        raise OSError(code, os.strerror(code), str(path))

    monkeypatch.setattr(observer.Recorder, "write_csv", write_csv)
    _refused(capsys, tmp_path, ["run", str(FLAT), "--set", "duration=0.05", "--out", str(tmp_path / "o"), "-q"],
             "timeseries.csv", text)


@pytest.fixture(scope="module")
def run_folder(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("bad_input") / "run"
    assert main(["run", str(FLAT), "--set", "duration=0.05", "--out", str(out), "--no-report", "-q"]) == 0
    return out


@pytest.mark.parametrize("name,content,words", [
    ("summary.json", "{not json", "not valid JSON"),
    ("summary.json", "[1, 2]", "expected a JSON object, got list"),
    ("summary.json", b"\xff\xfe", "not valid JSON"),
    ("timeseries.csv", "", "not a quadturn time series"),
    ("timeseries.csv", "time [s],plant.pos[1] [m]\n", "no rows"),
    ("timeseries.csv", "a,b\n1,2\n", "no 'time [s]' column"),
    ("timeseries.csv", "time [s],x [m]\n0,abc\n", "non-numeric column 'x'"),
    ("timeseries.csv", b"\x00\xff\x00garbage", "not a quadturn time series"),
])
def test_report_on_a_broken_run_folder(capsys, tmp_path, run_folder, name, content, words):
    folder = tmp_path / "run"
    shutil.copytree(run_folder, folder)
    (folder / name).write_bytes(content if isinstance(content, bytes) else content.encode())
    before = {p.name for p in folder.iterdir()}
    _refused(capsys, tmp_path, ["report", str(folder)], str(folder / name), words)
    assert {p.name for p in folder.iterdir()} == before


def test_report_that_cannot_be_written_leaves_nothing(capsys, tmp_path, run_folder, monkeypatch):
    from quadturn import report

    def build(runs, path, title=None):
        Path(path).write_text("<html>")
        raise OSError(errno.ENOSPC, "No space left on device", str(path))

    monkeypatch.setattr(report, "build", build)
    _refused(capsys, tmp_path, ["report", str(run_folder), "--out", str(tmp_path / "r.html")], "--out",
             "r.html", "No space left on device")
    _refused(capsys, tmp_path, ["report", str(run_folder), "--out", str(tmp_path / "nowhere" / "r.html")],
             "folder", "does not exist")
    _refused(capsys, tmp_path, ["report", str(run_folder), "--out", str(tmp_path)], "is a folder")


def _zip(path: Path, files: dict[str, bytes]) -> Path:
    with zipfile.ZipFile(path, "w") as zf:
        for name, data in files.items():
            zf.writestr(name, data)
    return path


@pytest.mark.parametrize("command", ["info", "validate"])
def test_fmu_commands_on_a_file_that_is_not_an_fmu(capsys, tmp_path, command):
    junk = tmp_path / "junk.fmu"
    junk.write_bytes(b"not a zip")
    cases = [(junk, "not a zip file"), (tmp_path / "missing.fmu", "file not found"), (tmp_path, "not a file"),
             (_zip(tmp_path / "nomd.fmu", {"a.txt": b"x"}), "modelDescription.xml"),
             (_zip(tmp_path / "badxml.fmu", {"modelDescription.xml": b"<x"}), "Co-Simulation FMU")]
    before = {p.name for p in tmp_path.iterdir()}
    for path, words in cases:
        _refused(capsys, tmp_path, ["fmu", command, str(path)], str(path), words, before=before)


# ------------------------------------------------------------------------------- prebuilt controller FMUs
@pytest.fixture(scope="module")
def prebuilt(tmp_path_factory) -> Path:
    from quadturn.fmu.controller_fmu import controller_fmu

    folder = tmp_path_factory.mktemp("prebuilt")
    ctrl = shutil.copy(controller_fmu(), folder / "ctrl.fmu")
    foreign = folder / "foreign.fmu"
    with zipfile.ZipFile(ctrl) as src, zipfile.ZipFile(foreign, "w") as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == "modelDescription.xml":
                data = data.replace(b'modelName="quadturn_ctrl"', b'modelName="someone_else"')
            dst.writestr(item, data)
    return folder


@pytest.mark.parametrize("fmu,text,field,words", [
    ("ctrl.fmu", "parameters: {radius: 0.1}", "fmus.ctrl.parameters.radius", "r must exceed b/2"),
    ("ctrl.fmu", "parameters: {radius: 1.0e+5}", "fmus.ctrl.parameters.radius", "outside [0.05, 10000"),
    ("ctrl.fmu", "parameters: {imp_K_min: 9000, imp_K_max: 8000}", "fmus.ctrl.parameters.imp_K_min", "below"),
    ("foreign.fmu", "parameters: {radius: 1.0e+5}", "fmus.ctrl.parameters.radius", "outside [0.05, 10000"),
    ("foreign.fmu", "parameters: {mode: 1.5}", "fmus.ctrl.parameters.mode", "whole number"),
])
def test_prebuilt_controller_parameters_are_checked(capsys, tmp_path, prebuilt, fmu, text, field, words):
    _run(capsys, tmp_path, f"fmus: {{ctrl: {{path: {prebuilt / fmu}, {text}}}}}\n", field, words)


def test_prebuilt_controller_events_follow_the_rules(capsys, tmp_path, prebuilt):
    _run(capsys, tmp_path, f"fmus: {{ctrl: {{path: {prebuilt / 'ctrl.fmu'}}}}}\n"
         "events: [{time: 0.01, target: ctrl.radius, action: set, value: 0.1}]\n", "events[0].value", "b/2")


def test_a_foreign_fmu_only_gets_its_declared_bounds(tmp_path, prebuilt):
    p = _scenario(tmp_path, f"fmus: {{ctrl: {{path: {prebuilt / 'foreign.fmu'}, parameters: {{radius: 0.1}}}}}}\n")
    assert scenario.controller_rule_values(scenario.load(p)) is None
    assert scenario.load(p).ctrl_parameters() == {**scenario.load(FLAT).ctrl_parameters(), "radius": 0.1}


# ------------------------------------------------------------------------------- the real entry point
def test_through_the_entry_point(tmp_path):
    p = tmp_path / "s.yaml"
    p.write_text(f"base: {FLAT}\nduration: 0.05\nfmus: {{ctrl: {{parameters: {{mode: 2, mode: 0}}}}}}\n")
    junk = tmp_path / "junk.fmu"
    junk.write_bytes(b"x")
    for args in (["run", str(p), "--out", str(tmp_path / "o")], ["fmu", "info", str(junk)]):
        res = subprocess.run([QUADTURN, *args], capture_output=True, text=True, timeout=120)
        assert res.returncode == 2 and res.stdout == "" and res.stderr.count("\n") == 1, res.stderr
        assert "Traceback" not in res.stderr
    assert sorted(x.name for x in tmp_path.iterdir()) == ["junk.fmu", "s.yaml"]
