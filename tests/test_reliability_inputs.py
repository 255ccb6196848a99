"""Issue 25, sections 2 and 3: inputs that would hang (YAML alias bombs, huge ``--set`` keys, special files) are
refused within 2 s; inputs that are the user's mistake (FMU parameter values of the wrong FMI type, an unusable
cache folder, a disk that fills, absurd sensor and actuator figures, damaged run folders) exit 2 with one line
naming the file and the field, or warn naming the file. Each class also runs through the installed ``quadturn``
command as a user runs it: exit code, one stderr line, no traceback, nothing written or left behind."""

from __future__ import annotations

import contextlib
import io
import os
import shutil
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest

from quadturn import scenario
from quadturn.cli import main
from quadturn.master.slave import Scalar, number_problem

ROOT = Path(__file__).resolve().parents[1]
FLAT = ROOT / "scenarios" / "flat_turn.yaml"
QUADTURN = str(Path(sys.executable).parent / "quadturn")
HANG_S = 2.0
"""Every hang class is refused within this (in-process wall time)."""


def _main(argv: list[str]) -> tuple[int, str, float]:
    err = io.StringIO()
    t0 = time.perf_counter()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(argv)
    return code, err.getvalue(), time.perf_counter() - t0


def _refused(folder: Path, argv: list[str], *words: str, within: float | None = None) -> str:
    """In-process: exit 2, one line holding every word, no traceback, nothing new in ``folder``."""
    before = sorted(p.name for p in folder.iterdir())
    code, err, wall = _main(argv)
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and lines[0].startswith("quadturn: error: "), err
    assert "Traceback" not in err
    for w in words:
        assert w in lines[0], (w, lines[0])
    assert sorted(p.name for p in folder.iterdir()) == before, "something was written"
    if within is not None:
        assert wall < within, f"took {wall:.2f} s"
    return lines[0]


def _cli(args: list[str], cwd: Path, env: dict | None = None, prefix: list[str] = ()) -> subprocess.CompletedProcess:
    return subprocess.run([*prefix, QUADTURN, *map(str, args)], capture_output=True, text=True, cwd=cwd, timeout=120,
                          env={**os.environ, **(env or {})})


def _one_line(res: subprocess.CompletedProcess, code: int = 2, *words: str) -> None:
    assert res.returncode == code, res.stderr
    assert res.stderr.count("\n") == 1 and "Traceback" not in res.stderr, res.stderr
    for w in words:
        assert w in res.stderr, (w, res.stderr)


def _scenario(folder: Path, text: str, name: str = "s.yaml") -> Path:
    p = folder / name
    p.write_text(f"base: {FLAT}\nduration: 0.05\n{text}")
    return p


def _laughs(levels: int, merge: bool = False) -> str:
    """A "billion laughs" document: each anchor holds nine aliases of the one before (or, with ``merge``, a
    mapping merging the one before twice under new keys)."""
    if merge:
        lines = ["  m0: &m0 {a: 1, b: 2}"]
        lines += [f"  m{i}: &m{i} {{<<: [*m{i - 1}, *m{i - 1}], k{i}: {i}}}" for i in range(1, levels)]
    else:
        lines = ['  a0: &a0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
        lines += [f"  a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 9) + "]" for i in range(1, levels)]
    return "junk:\n" + "\n".join(lines) + "\n"


# ------------------------------------------------------------------------------------ 2. inputs that hang
@pytest.mark.parametrize("levels,merge", [(9, False), (6, False), (40, True)], ids=["9 deep", "6 deep", "merge keys"])
def test_yaml_alias_bombs_are_refused_fast(tmp_path, levels, merge):
    p = _scenario(tmp_path, _laughs(levels, merge))
    _refused(tmp_path, ["run", str(p), "--out", str(tmp_path / "o"), "-q"], str(p), "aliases expand to more than "
             f"{scenario.MAX_YAML_NODES} values", within=HANG_S)


def test_alias_bombs_in_set_values_and_recursive_aliases(tmp_path):
    bomb = "{a: &a [1, 1, 1, 1, 1, 1, 1, 1, 1, 1], " + ", ".join(
        f"l{i}: &l{i} [" + ", ".join([f"*{'a' if i == 0 else f'l{i - 1}'}"] * 10) + "]" for i in range(6)) + "}"
    _refused(tmp_path, ["run", str(FLAT), "--set", f"description={bomb}", "--out", str(tmp_path / "o"), "-q"],
             "description", "aliases expand", within=HANG_S)
    p = _scenario(tmp_path, "junk: &r [1, *r]\n")
    _refused(tmp_path, ["run", str(p), "--out", str(tmp_path / "o"), "-q"], str(p), "refers to a value that holds it",
             within=HANG_S)


def test_a_scenario_with_a_few_anchors_still_loads_and_aliases_are_not_shared(tmp_path):
    p = _scenario(tmp_path, "fmus:\n  ctrl:\n    parameters: &p {kp: [310.0, 300.0, 300.0], radius: 1.6}\n"
                  "sensors:\n  - &n {connection: ctrl.rpy, kind: noise, value: 0.001}\n"
                  "  - {<<: *n, kind: bias, value: 0.002}\n")
    sc = scenario.load(p, ["fmus.ctrl.parameters.radius=1.7"])
    assert sc.ctrl_parameters()["kp"] == [310.0, 300.0, 300.0] and sc.ctrl_parameters()["radius"] == 1.7
    assert [(m.kind, m.value) for m in sc.sensors] == [("noise", 0.001), ("bias", 0.002)]
    data = scenario.parse_yaml("a: &x {k: 1}\nb: *x\n")
    assert data == {"a": {"k": 1}, "b": {"k": 1}} and data["a"] is not data["b"]


@pytest.mark.parametrize("key,words", [
    (".".join(["a"] * 60_000), "over the 1000 limit"),
    (".".join(["fmus"] * 25), "more than 20 parts"),
    ("events" + "[0]" * 25, "more than 20 parts"),
    ("x" * 5000, "over the 1000 limit"),
], ids=["60000 parts", "25 parts", "25 indices", "5000 characters"])
def test_set_keys_are_bounded(tmp_path, key, words):
    line = _refused(tmp_path, ["run", str(FLAT), "--set", f"{key}=1", "--out", str(tmp_path / "o"), "-q"], words,
                    within=HANG_S)
    assert len(line) < 1000


def _specials(tmp_path: Path) -> dict[str, Path]:
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    (tmp_path / "folder.yaml").mkdir()
    return {"a FIFO": fifo, "a character device": Path("/dev/zero"), "a folder": tmp_path / "folder.yaml"}


def test_special_files_are_refused_before_they_are_opened(tmp_path):
    """A FIFO (opening it would block), /dev/zero (reading never ends) or a folder, wherever the CLI reads a file:
    scenario, base, checkpoint, sweep, FMU, FMU commands."""
    work = tmp_path / "work"
    work.mkdir()
    out = ["--out", str(work / "o"), "-q"]
    base, fmu = work / "b.yaml", work / "f.yaml"
    for what, path in _specials(tmp_path).items():
        base.write_text(f"base: {path}\nduration: 1\n")
        fmu.write_text(f"base: {FLAT}\nduration: 0.05\nfmus: {{ctrl: {{path: {path}}}}}\n")
        cases = [(["run", str(path), *out], f"{path}: "), (["run", str(base), *out], f"{base}: base: "),
                 (["run", "--from", str(path), *out], f"{path}: "), (["sweep", str(path), "--list"], f"{path}: "),
                 (["fmu", "info", str(path)], f"{path}: "), (["run", str(fmu), *out], f"{fmu}: fmus.ctrl.path: ")]
        for argv, where in cases:
            _refused(work, argv, where, f"not a file ({what})", within=HANG_S)


def test_a_fifo_as_the_marker_of_an_out_folder(tmp_path):
    folder = tmp_path / "out"
    folder.mkdir()
    os.mkfifo(folder / ".quadturn")
    _refused(tmp_path, ["run", str(FLAT), "--duration", "0.05", "--out", str(folder), "-q"], f"--out {folder}",
             "which quadturn did not write", within=HANG_S)
    assert [p.name for p in folder.iterdir()] == [".quadturn"]


def test_a_yaml_file_over_the_size_limit(tmp_path):
    p = _scenario(tmp_path, "description: " + "x" * scenario.MAX_YAML_BYTES + "\n")
    _refused(tmp_path, ["run", str(p), "--out", str(tmp_path / "o"), "-q"], str(p), "over the 1048576 byte limit",
             within=HANG_S)


@pytest.mark.slow
def test_hang_classes_through_the_entry_point(tmp_path):
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    bomb = _scenario(tmp_path, _laughs(9))
    runs = [["run", bomb], ["run", fifo], ["run", "--from", fifo], ["run", "/dev/zero"],
            ["run", "flat_turn", "--set", ".".join(["a"] * 60_000) + "=1"]]
    for args in runs:
        t0 = time.perf_counter()
        res = _cli([*args, "--out", tmp_path / "o"], tmp_path)
        _one_line(res)
        assert time.perf_counter() - t0 < 30, "does not hang"  # the process' start-up included; 2 s in-process
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fifo", "s.yaml"]


# ------------------------------------------------------------------------------------ 3. FMU parameter types
def _s(typ: str, items=(), fmi_version: int = 2) -> Scalar:
    family = "Real" if typ in ("Real", "Float64") else "Boolean" if typ == "Boolean" else "Integer"
    return Scalar("v", 0, typ, "parameter", "fixed", "", None, None, None, "", family, 0, fmi_version, items)


@pytest.mark.parametrize("scalar,value,problem", [
    (_s("Real"), 1, None), (_s("Real"), 2.5, None), (_s("Real"), True, "expected a number, got true (a boolean)"),
    (_s("Real"), "1.5", "expected a number"), (_s("Float64", fmi_version=3), False, "a boolean"),
    (_s("Integer"), 3, None), (_s("Integer"), 3.0, None), (_s("Integer"), 2.5, "whole number"),
    (_s("Integer"), False, "a boolean"), (_s("UInt8", fmi_version=3), True, "a boolean"),
    (_s("Boolean"), True, None), (_s("Boolean"), 0, None), (_s("Boolean"), 1.0, None),
    (_s("Boolean"), 0.5, "whole number, 0 or 1"),
    (_s("Enumeration", items=(1, 2, 5)), 5, None), (_s("Enumeration", items=(1, 2, 5)), 3, "one of its items"),
    (_s("Enumeration"), 3, None), (_s("Enumeration", items=(1, 2)), True, "a boolean"),
])
def test_number_problem_follows_the_fmi_types(scalar, value, problem):
    got = number_problem(scalar, value)
    assert (got is None) if problem is None else (got is not None and problem in got), got


_EXTRA = b"""
    <ScalarVariable name="flag" valueReference="9001" causality="parameter" variability="fixed">
      <Boolean start="false"/>
    </ScalarVariable>
    <ScalarVariable name="gear" valueReference="9002" causality="parameter" variability="fixed">
      <Enumeration declaredType="Gear" start="1"/>
    </ScalarVariable>
    <ScalarVariable name="label" valueReference="9003" causality="parameter" variability="fixed">
      <String start="abc"/>
    </ScalarVariable>
    <ScalarVariable name="derived" valueReference="9004" causality="calculatedParameter" variability="fixed"
                    initial="calculated">
      <Real/>
    </ScalarVariable>
  </ModelVariables>"""
_TYPES = (b"<TypeDefinitions><SimpleType name=\"Gear\"><Enumeration><Item name=\"low\" value=\"1\"/>"
          b"<Item name=\"high\" value=\"2\"/></Enumeration></SimpleType></TypeDefinitions>\n  <ModelVariables>")


@pytest.fixture(scope="module")
def typed_fmu(tmp_path_factory) -> Path:
    """The controller FMU under another model name with a Boolean, an Enumeration, a String and a calculated
    parameter added to its modelDescription (checked before anything is instantiated)."""
    from quadturn.fmu.controller_fmu import controller_fmu

    out = tmp_path_factory.mktemp("typed") / "typed.fmu"
    with zipfile.ZipFile(controller_fmu()) as src, zipfile.ZipFile(out, "w") as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == "modelDescription.xml":
                data = data.replace(b'modelName="quadturn_ctrl"', b'modelName="typed"')
                data = data.replace(b"\n  </ModelVariables>", _EXTRA, 1).replace(b"<ModelVariables>", _TYPES, 1)
            dst.writestr(item, data)
    return out


@pytest.mark.parametrize("params,field,words", [
    ("{radius: true}", "radius", "radius is Real: expected a number, got true"),
    ("{mode: true}", "mode", "mode is Integer: expected a number"),
    ("{mode: 1.5}", "mode", "whole number"),
    ("{mode: 3000000000}", "mode", "outside [0.0, 2.0]"),
    ("{flag: 2}", "flag", "flag = 2 outside [0, 1]"),
    ("{flag: 0.5}", "flag", "flag is Boolean: needs a whole number, 0 or 1, got 0.5"),
    ("{gear: 3}", "gear", "expected one of its items [1, 2], got 3"),
    ("{gear: true}", "gear", "gear is Enumeration: expected a number"),
    ("{label: 1}", "label", "label is String: expected a string, got 1"),
    ("{derived: 1.0}", "derived", "'derived' is a calculatedParameter, not a parameter"),
    ("{kp: [300, true, 300]}", "kp", "a list of numbers, got [300, True, 300]"),
])
def test_fmu_parameters_are_checked_against_their_fmi_type(tmp_path, typed_fmu, params, field, words):
    p = _scenario(tmp_path, f"fmus: {{ctrl: {{path: {typed_fmu}, parameters: {params}}}}}\n")
    _refused(tmp_path, ["run", str(p), "--out", str(tmp_path / "o"), "-q"], f"{p}: fmus.ctrl.parameters.{field}: ",
             words)


@pytest.mark.parametrize("text,field,words", [
    ("fmus: {ctrl: {parameters: {radius: true}}}\n", "fmus.ctrl.parameters.radius", "expected a number, got true"),
    ("fmus: {ctrl: {parameters: {turn_dir: false}}}\n", "fmus.ctrl.parameters.turn_dir", "expected a number"),
    ("fmus: {ctrl: {parameters: {mode: 2.5}}}\n", "fmus.ctrl.parameters.mode", ""),
    ("events: [{time: 0.01, target: ctrl.radius, action: set, value: true}]\n", "events[0].value",
     "radius is Real: expected a number, got true"),
    ("events: [{time: 0.01, target: ctrl.radius, action: bias, value: true}]\n", "events[0].value",
     "a bias adds a number"),
    ("events: [{time: 0.01, target: ctrl.mode, action: set, value: 1.5}]\n", "events[0].value", "whole number"),
])
def test_the_built_controller_parameters_and_events(tmp_path, text, field, words):
    p = _scenario(tmp_path, text)
    _refused(tmp_path, ["run", str(p), "--out", str(tmp_path / "o"), "-q"], f"{p}: {field}: ", words)


def test_a_boolean_and_an_enumeration_of_the_right_kind_pass_the_check(tmp_path, typed_fmu):
    from quadturn.master import Execution

    p = _scenario(tmp_path, f"fmus: {{ctrl: {{path: {typed_fmu}, parameters: {{flag: true, gear: 2, mode: 1}}}}}}\n")
    ex = Execution(scenario.load(p))
    assert {s.name: v for s, v in ex.plans["ctrl"].start if s.name in ("flag", "gear", "mode")} == \
        {"flag": 1.0, "gear": 2.0, "mode": 1.0}


def test_fmu_parameter_types_through_the_entry_point(tmp_path, typed_fmu):
    p = _scenario(tmp_path, f"fmus: {{ctrl: {{path: {typed_fmu}, parameters: {{gear: 7}}}}}}\n")
    _one_line(_cli(["run", p, "--out", tmp_path / "o"], tmp_path), 2, f"{p}: fmus.ctrl.parameters.gear: ", "items")
    assert sorted(x.name for x in tmp_path.iterdir()) == ["s.yaml"]


# ------------------------------------------------------------------------------------ 3. the cache folder
def _on_tmpfs(folder: Path, options: str, args: list, cwd: Path, env: dict | None = None):
    """Run ``quadturn args`` with an empty tmpfs (``options``: ro, size=...) mounted on ``folder`` in a private
    mount namespace (no one else sees it); returns (result, the names left on the tmpfs afterwards)."""
    script = ('mount -t tmpfs -o "$1" none "$0" || exit 99; shift; "$@"; s=$?; echo "--- left on the tmpfs:"; '
              'ls -A "$0"; exit $s')
    res = subprocess.run(["unshare", "-m", "sh", "-c", script, str(folder), options, QUADTURN, *map(str, args)],
                         capture_output=True, text=True, cwd=cwd, timeout=300, env={**os.environ, **(env or {})})
    res.stdout, _, left = res.stdout.partition("--- left on the tmpfs:\n")
    return res, left.split()


def _can_unshare() -> bool:
    return sys.platform == "linux" and shutil.which("unshare") is not None and os.geteuid() == 0


needs_unshare = pytest.mark.skipif(not _can_unshare(), reason="needs root and unshare -m (a private tmpfs)")


@needs_unshare
@pytest.mark.parametrize("options,words", [("ro", "Read-only file system"), ("size=64k", "No space left")],
                         ids=["read-only", "full"])
@pytest.mark.slow
def test_an_unusable_cache_folder_is_bad_input_naming_it(tmp_path, options, words):
    cache = tmp_path / "cache"
    cache.mkdir()
    work = tmp_path / "work"
    work.mkdir()
    for args in (["run", FLAT, "--duration", "0.05", "--out", work / "o", "-q"], ["fmu", "build"]):
        res, left = _on_tmpfs(cache, options, args, work, {"QUADTURN_CACHE_DIR": str(cache)})
        _one_line(res, 2, f"cache folder {cache}: {words}", "set QUADTURN_CACHE_DIR")
        assert left in ([], ["fmu"]) and not list(work.iterdir())  # no file; the FMU's empty parent folder may stay


@needs_unshare
def test_a_read_only_cache_that_holds_the_builds_still_runs(tmp_path):
    from quadturn.fmu.controller_fmu import controller_fmu
    from quadturn.resources import cache_dir

    controller_fmu()  # the builds this run needs are in the cache (the plant's C step too, once a run has been)
    cache = tmp_path / "cache"
    cache.mkdir()
    script = ('mount -t tmpfs none "$0" && cp -r "$1"/. "$0" && mount -o remount,ro "$0" || exit 99; shift; '
              'exec "$@"')
    res = subprocess.run(["unshare", "-m", "sh", "-c", script, str(cache), str(cache_dir()), QUADTURN, "run",
                          str(FLAT), "--duration", "0.05", "--out", str(tmp_path / "o"), "-q", "--no-report"],
                         capture_output=True, text=True, timeout=300,
                         env={**os.environ, "QUADTURN_CACHE_DIR": str(cache)})
    assert res.returncode == 0 and (tmp_path / "o" / "summary.json").is_file(), res.stderr


@needs_unshare
def test_a_read_only_home_without_quadturn_cache_dir(tmp_path):
    home = tmp_path / "home"
    home.mkdir()
    env = {"HOME": str(home), "QUADTURN_CACHE_DIR": "", "XDG_CACHE_HOME": ""}
    res, _ = _on_tmpfs(home, "ro", ["run", FLAT, "--duration", "0.05", "--out", tmp_path / "o", "-q"], tmp_path, env)
    _one_line(res, 2, f"cache folder {home}/.cache/quadturn: Read-only file system", "set QUADTURN_CACHE_DIR")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["home"]


# ------------------------------------------------------------------------------------ 3. a disk that fills
@needs_unshare
@pytest.mark.parametrize("size,name", [("20k", "checkpoint-1s.ckpt"), ("100k", "timeseries.csv"),
                                       ("1m", "report.html")])
def test_a_disk_that_fills_during_a_run_names_the_file(tmp_path, size, name):
    disk = tmp_path / "disk"
    disk.mkdir()
    res, left = _on_tmpfs(disk, f"size={size}", ["run", FLAT, "--duration", "2", "--checkpoint-at", "1", "--out",
                                                 disk / "o", "-q"], tmp_path)
    _one_line(res, 2, f"--out {disk}/o/{name}: cannot write it: No space left on device")
    assert left == [], "the staging folder was left on the full disk"


# ------------------------------------------------------------------------------------ 3. sensor and actuator bounds
@pytest.mark.parametrize("text,field,words", [
    ("sensors: [{connection: ctrl.rpy, kind: quantization, value: 1.0e-320}]\n", "sensors[0].value",
     "a quantization of 1e-320 means nothing"),
    ("sensors: [{connection: ctrl.q, kind: quantization, value: [0.001, 1.0e+9, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0]}]\n",
     "sensors[0].value", "in [1e-12, 10000]"),
    ("sensors: [{connection: ctrl.rpy, kind: noise, value: 1.0e+300}]\n", "sensors[0].value", "at most 10000"),
    ("sensors: [{connection: ctrl.rpy, kind: random_walk, value: 1.0e+5}]\n", "sensors[0].value", "/sqrt(s)"),
    ("sensors: [{connection: ctrl.rpy, kind: bias, value: -1.0e+7}]\n", "sensors[0].value", "at most 1e+06"),
    ("sensors: [{connection: ctrl.rpy, kind: delay, value: 1.0e+9}]\n", "sensors[0].value", "0..1000"),
    ("robot: {actuator: {no_load_speed: 1.0e-320}}\n", "robot.actuator.no_load_speed", "[0.01, 100000]"),
    ("robot: {actuator: {no_load_speed: [21, 21, 1.0e+300]}}\n", "robot.actuator.no_load_speed", "[0.01, 100000]"),
    ("robot: {actuator: {lag: 1.0e-320}}\n", "robot.actuator.lag", "at least 1e-06 s"),
    ("robot: {actuator: {delay: 100000}}\n", "robot.actuator.delay", "less than or equal to 50"),
])
def test_sensor_and_actuator_figures_are_bounded_to_what_they_mean(tmp_path, text, field, words):
    p = _scenario(tmp_path, text)
    _refused(tmp_path, ["run", str(p), "--out", str(tmp_path / "o"), "-q"], f"{p}: {field}: ", words)


def test_sensor_figures_inside_the_bounds_still_run(tmp_path):
    p = _scenario(tmp_path, "sensors: [{connection: ctrl.rpy, kind: quantization, value: 1.0e-12},\n"
                            "          {connection: ctrl.rpy, kind: noise, value: 1.0e-3}]\n"
                            "robot: {actuator: {no_load_speed: 0.5, lag: 1.0e-6}}\n")
    code, err, _ = _main(["run", str(p), "--out", str(tmp_path / "o"), "-q", "--no-report"])
    assert code == 0, err


def test_sensor_bounds_through_the_entry_point(tmp_path):
    p = _scenario(tmp_path, "sensors: [{connection: ctrl.rpy, kind: quantization, value: 1.0e-320}]\n")
    _one_line(_cli(["run", p, "--out", tmp_path / "o"], tmp_path), 2, f"{p}: sensors[0].value: ", "1e-320")
    assert sorted(x.name for x in tmp_path.iterdir()) == ["s.yaml"]


# ------------------------------------------------------------------------------------ 3. damaged run folders
@pytest.fixture(scope="module")
def run_folder(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("damaged") / "run"
    code, err, _ = _main(["run", str(FLAT), "--set", "duration=0.3", "--out", str(out), "--no-report", "-q"])
    assert code == 0, err
    return out


def _damaged(tmp_path: Path, run_folder: Path, name: str, content: bytes | None) -> Path:
    folder = tmp_path / "run"
    shutil.copytree(run_folder, folder)
    if content is None:
        (folder / name).unlink()
        os.mkfifo(folder / name)
    else:
        (folder / name).write_bytes(content)
    return folder


def _cut(run_folder: Path, rows: int | None = None, byte: int | None = None) -> bytes:
    raw = (run_folder / "timeseries.csv").read_bytes()
    return raw[:byte] if byte is not None else b"".join(raw.splitlines(keepends=True)[: rows + 1])


@pytest.mark.parametrize("name,content,words", [
    ("timeseries.csv", lambda r: _cut(r, byte=len((r / "timeseries.csv").read_bytes()) // 2), "cut mid-row"),
    ("timeseries.csv", lambda r: _cut(r, rows=12), "12 rows, its summary.json says 30"),
    ("timeseries.csv", lambda r: None, "not a file (a FIFO)"),
    ("summary.json", lambda r: b'{"scenario": "x", "terrain": 5}', "terrain: Input should be"),
    ("summary.json", lambda r: b'{"scenario": "x", "warnings": "oops"}', "warnings: Input should be a valid list"),
    ("summary.json", lambda r: b'{"scenario": "x", "description": 5}', "description: Input should be a valid str"),
    ("summary.json", lambda r: b'{"scenario": "x", "terrain": {"boxes": [[1, 2]]}}', "terrain.boxes.0"),
    ("summary.json", lambda r: None, "not a file (a FIFO)"),
])
def test_report_refuses_a_damaged_run_folder(tmp_path, run_folder, name, content, words):
    folder = _damaged(tmp_path, run_folder, name, content(run_folder))
    before = sorted(p.name for p in folder.iterdir())
    _refused(tmp_path, ["report", str(folder)], f"{folder / name}: ", words, within=HANG_S * 5)
    assert sorted(p.name for p in folder.iterdir()) == before


@pytest.mark.parametrize("name,content,words", [
    ("replay.npz", np.random.default_rng(1).bytes(4000), "replay.npz: not a replay file"),
    ("replay.npz", b"PK\x03\x04" + bytes(200), "replay.npz: not a replay file"),
    ("columns.json", b"[1, 2]", "columns.json: not the column list of a run"),
    ("columns.json", b'[{"name": "time"}]', "columns.json: lists 1 columns, not those of timeseries.csv"),
])
def test_report_warns_naming_a_damaged_optional_file(tmp_path, run_folder, name, content, words):
    folder = _damaged(tmp_path, run_folder, name, content)
    code, err, _ = _main(["report", str(folder)])
    assert code == 0 and (folder / "report.html").is_file(), err
    assert any(line.startswith("warning: ") and words in line for line in err.splitlines()), err


def test_replay_only_names_the_damaged_replay(tmp_path, run_folder):
    folder = _damaged(tmp_path, run_folder, "replay.npz", b"random bytes, not a zip")
    _refused(folder, ["report", str(folder), "--replay-only"], f"{folder / 'replay.npz'}: not a replay file")


def test_damaged_run_folders_through_the_entry_point(tmp_path, run_folder):
    folder = _damaged(tmp_path, run_folder, "timeseries.csv", _cut(run_folder, byte=5000))
    _one_line(_cli(["report", folder], tmp_path), 2, f"{folder / 'timeseries.csv'}: ", "cut mid-row")
    assert not (folder / "report.html").exists()
    shutil.copy(run_folder / "timeseries.csv", folder / "timeseries.csv")
    (folder / "replay.npz").write_bytes(b"\x00" * 1000)
    res = _cli(["report", folder], tmp_path)
    assert res.returncode == 0 and "warning: " in res.stderr and "replay.npz" in res.stderr, res.stderr
    assert (folder / "report.html").is_file()
