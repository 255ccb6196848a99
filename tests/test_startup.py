"""What a command's start-up does: the scenario's loading and an Execution's construction (the check before the
run included) import no CasADi once the controller FMU is built; the console reads the models' field docstrings
only for ``quadturn schema`` and gives OpenBLAS one thread; an FMU's modelDescription.xml is parsed once into the
cache (bad entries parsed again, concurrent writers safe); the installed command inlines plotly.js's bytes."""

import json
import subprocess
import sys
from pathlib import Path

from quadturn import scenario
from quadturn.fmu.controller_fmu import controller_fmu
from quadturn.scenario import Scenario
from quadturn.sweep.spec import SweepFile

PROBE = """
import json, sys
from quadturn import scenario
from quadturn.master import Execution
ex = Execution(scenario.load(scenario.find("flat_turn")))
print(json.dumps({"casadi": sorted(m for m in sys.modules if m.partition(".")[0] == "casadi"),
                  "feasibility": ex.feasibility, "checked": "quadturn.controller.feasibility" in sys.modules}))
"""


def test_loading_flat_turn_and_building_its_execution_imports_no_casadi():
    sc = scenario.load(scenario.find("flat_turn"))
    controller_fmu(robot=sc.robot_or_default())  # in the cache: a build imports CasADi
    out = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True, timeout=300, check=True)
    got = json.loads(out.stdout.splitlines()[-1])
    assert got["checked"] and got["feasibility"] == []  # the check ran (hunter: no warning)
    assert got["casadi"] == []


FIELDS = """
import json, sys
from quadturn.console import main
sys.argv = ["quadturn", *sys.argv[1:]]
main()
from quadturn.scenario import Scenario
from quadturn.sweep.spec import SweepFile
print(json.dumps([Scenario.model_fields["duration"].description, SweepFile.model_fields["scenario"].description]))
"""


def test_the_console_reads_field_docstrings_for_quadturn_schema_only():
    """Reading the models' field docstrings costs every start-up: only ``quadturn schema`` prints them (its bytes
    are compared with the models' own schema in tests/test_schema.py)."""
    def described(*argv):
        out = subprocess.run([sys.executable, "-c", FIELDS, *argv], capture_output=True, text=True, timeout=120)
        assert out.returncode == 0, out.stderr
        return json.loads(out.stdout.splitlines()[-1])

    assert described("list") == [None, None]
    got = described("schema")
    assert got == [Scenario.model_fields["duration"].description, SweepFile.model_fields["scenario"].description]
    assert all(got)


COLLECTOR = """
import gc, json, sys
from quadturn import console
from quadturn.console import main
sys.argv = ["quadturn", *sys.argv[1:]]
seen = []
gc.callbacks.append(lambda phase, info: seen.append(phase) if phase == "start" else None)
console.FAST_EXIT = ()  # the process goes on after main() to print what it saw
code = main()
print(json.dumps([code, gc.isenabled(), gc.get_freeze_count() > 0, len(seen) > 0]))
"""


def test_the_console_holds_the_garbage_collector_until_the_start_up_is_done(tmp_path):
    """``quadturn run`` collects again once its Execution is built, every other command before it starts; what the
    start-up made is frozen; in one's own process quadturn.cli.main leaves the collector alone."""
    import gc

    from quadturn import cli

    for argv in (["list"], ["run", "flat_turn", "--duration", "0.05", "--quiet", "--no-report", "--out",
                            str(tmp_path / "run")]):
        out = subprocess.run([sys.executable, "-c", COLLECTOR, *argv], capture_output=True, text=True, timeout=300)
        assert out.returncode == 0, out.stderr
        assert json.loads(out.stdout.splitlines()[-1]) == [0, True, True, True], argv
    frozen = gc.get_freeze_count()
    assert cli.main(["list"]) == 0 and gc.isenabled() and gc.get_freeze_count() == frozen


BLAS = """
import json, os, sys
from quadturn.console import main
sys.argv = ["quadturn", "list"]
main()
print(json.dumps([os.environ.get("OPENBLAS_NUM_THREADS"), "numpy" in sys.modules, len(os.listdir("/proc/self/task"))]))
"""


def test_the_console_gives_openblas_one_thread_unless_the_user_chose():
    """numpy's OpenBLAS starts a thread per core (each spins ~0.1 s of CPU) unless OPENBLAS_NUM_THREADS is set:
    the console sets 1 before numpy is imported, and leaves a count the user set (or OMP_NUM_THREADS) alone."""
    import os

    from quadturn.console import BLAS_THREADS

    clean = {k: v for k, v in os.environ.items() if k not in BLAS_THREADS}

    def threads(**env):
        out = subprocess.run([sys.executable, "-c", BLAS], capture_output=True, text=True, timeout=120,
                             env={**clean, **env})
        assert out.returncode == 0, out.stderr
        return json.loads(out.stdout.splitlines()[-1])

    assert threads() == ["1", True, 1]  # numpy imported, and no thread but the main one
    got = threads(OPENBLAS_NUM_THREADS="2")
    assert got[:2] == ["2", True] and got[2] >= 2
    assert threads(OMP_NUM_THREADS="2")[0] is None


def _reference(path):
    """What Model reads of a modelDescription, from fmpy's own parse of the file (no cache)."""
    from fmpy import read_model_description

    md = read_model_description(str(path), validate=False)
    return _fields(md)


def _fields(md):
    return (md.guid, md.fmiVersion, md.coSimulation.modelIdentifier, md.defaultExperiment.stepSize,
            [(v.name, v.valueReference, v.type, v.causality, v.variability, v.start, v.unit, v.min, v.max,
              v.description) for v in md.modelVariables])


def _entries(cache):
    return sorted((cache / "modeldescription").iterdir())


def test_a_model_description_is_parsed_once_and_a_bad_cache_entry_is_parsed_again(tmp_path, monkeypatch):
    """The cached parse equals fmpy's; an entry that is corrupt, truncated, foreign (another key's) or not a
    parse is not trusted: the description is parsed again and the entry replaced; an unwritable cache costs only
    the parse."""
    import pickle

    from quadturn.master.slave import Model, description_key, read_description

    fmu = controller_fmu()
    ref = _reference(fmu)
    cache = tmp_path / "cache"
    monkeypatch.setenv("QUADTURN_CACHE_DIR", str(cache))
    first = Model(fmu)
    (entry,) = _entries(cache)
    key = entry.stem
    assert _fields(pickle.loads(entry.read_bytes())[1]) == ref and pickle.loads(entry.read_bytes())[0] == key
    again = Model(fmu)  # from the entry
    assert (again.guid, again.scalars, again.vectors, again.arrays) == (first.guid, first.scalars, first.vectors,
                                                                          first.arrays)
    good = entry.read_bytes()
    other = read_description(fmu)
    other.guid = "{not-this-fmu}"
    for bad in (b"", b"not a pickle", good[: len(good) // 2], pickle.dumps(42),
                pickle.dumps((description_key(b"<other/>"), other))):
        entry.write_bytes(bad)
        assert _fields(read_description(fmu)) == ref
        assert pickle.loads(entry.read_bytes())[0] == key  # replaced by a good entry
    assert _entries(cache) == [entry]  # no temporary file left
    monkeypatch.setenv("QUADTURN_CACHE_DIR", str(tmp_path / "a-file" / "cache"))
    (tmp_path / "a-file").write_text("")
    assert _fields(read_description(fmu)) == ref


CONCURRENT = """
import sys, time
from pathlib import Path
from quadturn.master.slave import Model
while time.time() < float(sys.argv[2]):
    pass
print(len(Model(Path(sys.argv[1])).scalars))
"""


def test_concurrent_runs_write_one_whole_model_description_entry(tmp_path):
    """Four processes reading an FMU at the same instant into an empty cache: each gets the description, and the
    cache holds one entry that loads (written through a temporary file renamed into place)."""
    import os
    import pickle
    import time

    from quadturn.master.slave import Model

    fmu = controller_fmu()
    cache = tmp_path / "cache"
    env = {**os.environ, "QUADTURN_CACHE_DIR": str(cache)}
    start = time.time() + 3.0
    procs = [subprocess.Popen([sys.executable, "-c", CONCURRENT, str(fmu), str(start)], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True, env=env) for _ in range(4)]
    outs = [p.communicate(timeout=120) for p in procs]
    assert all(p.returncode == 0 for p in procs), [e for _, e in outs]
    assert {int(o.strip()) for o, _ in outs} == {len(Model(fmu).scalars)}
    (entry,) = _entries(cache)
    assert _fields(pickle.loads(entry.read_bytes())[1]) == _reference(fmu)


def test_the_installed_command_inlines_plotlyjs_and_reuses_the_cached_description(tmp_path):
    """The venv's ``quadturn`` script (a new process, as a user runs it): the report inlines the installed
    plotly.js byte for byte, and a second run reads the description from the cache and writes the same rows."""
    import os

    import plotly.offline

    controller_fmu()
    quadturn = Path(sys.executable).parent / "quadturn"
    env = {**os.environ}
    outs = []
    for k in range(2):
        out = tmp_path / f"run{k}"
        res = subprocess.run([str(quadturn), "run", "flat_turn", "--duration", "0.1", "--quiet", "--out", str(out)],
                             capture_output=True, text=True, timeout=300, env=env)
        assert res.returncode == 0, res.stderr
        outs.append(out)
    page = (outs[1] / "report.html").read_bytes()
    js = plotly.offline.get_plotlyjs().encode()
    assert page.count(js) == 1 and b"<script type='text/javascript'>" + js + b"</script></head><body>" in page
    assert (outs[0] / "timeseries.csv").read_bytes() == (outs[1] / "timeseries.csv").read_bytes()
    from quadturn.resources import cache_dir

    assert any((cache_dir() / "modeldescription").glob("*.pickle"))


def test_the_default_robot_is_derived_once_whatever_it_is_called():
    """The controller's table asks for the default robot without a name, a scenario under its model name: one
    derivation serves both; another name gives the same numbers under that name."""
    from dataclasses import replace

    from quadturn import models, robot

    assert models.resolve(models.DEFAULT) is robot.default()
    renamed = robot.describe(robot.default_urdf(), name="other")
    assert renamed.name == "other" and renamed == replace(robot.default(), name="other")


def test_an_fmu_whose_description_changed_is_parsed_again(tmp_path, monkeypatch):
    """The same file name with another modelDescription.xml (an FMU rebuilt in place): its own entry, not the
    cached parse of the old one."""
    import zipfile

    from quadturn.master.slave import read_description

    monkeypatch.setenv("QUADTURN_CACHE_DIR", str(tmp_path / "cache"))
    src = controller_fmu()
    fmu = tmp_path / "ctrl.fmu"
    fmu.write_bytes(src.read_bytes())
    old = read_description(fmu)
    with zipfile.ZipFile(src) as zin:
        members = {n: zin.read(n) for n in zin.namelist()}
    xml = members["modelDescription.xml"].decode()
    name = f'modelName="{old.modelName}"'
    assert name in xml
    members["modelDescription.xml"] = xml.replace(name, 'modelName="rebuilt in place"', 1).encode()
    with zipfile.ZipFile(fmu, "w") as zout:
        for name, data in members.items():
            zout.writestr(name, data)
    new = read_description(fmu)
    assert new.modelName == "rebuilt in place" and new.guid == old.guid
    assert len(_entries(tmp_path / "cache")) == 2


def test_quadturn_list_reads_each_description_without_deriving_a_robot():
    """``quadturn list`` shows each shipped scenario's description, the one its validated scenario has (base
    merged in), without validating it: no robot is derived, so neither DART nor the plant is imported."""
    probe = ("import json, sys\nfrom quadturn.console import main\nsys.argv = ['quadturn', 'list']\ncode = main()\n"
             "print(json.dumps([code, sorted(m for m in sys.modules if m.partition('.')[0] in ('dartpy', 'fmpy')), "
             "'quadturn.plant' in sys.modules]))")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout.splitlines()[-1]) == [0, [], False]
    shown = {line.split(None, 1)[0]: line.split(None, 1)[1] for line in out.stdout.splitlines()
             if line.startswith("  ") and len(line.split(None, 1)) == 2}
    listed = [p for p, _ in scenario.shipped()]
    assert len(listed) >= 5
    for path in listed:
        assert shown[path.stem] == scenario.load(path).description != ""


EXIT = """
import atexit, ctypes, os, sys, threading, time
from quadturn import console
sys.argv = ["quadturn", *sys.argv[1:]]


class Teardown:
    def __del__(self, write=os.write):  # late in the teardown, when the module's globals are gone
        write(2, b"interpreter teardown\\n")


held = Teardown()
atexit.register(lambda: print("atexit function ran"))
ctypes.CDLL(None).printf(b"printed by C\\n")  # stdout is a pipe: held in C's buffer until it is flushed
if "--thread" in sys.argv:
    sys.argv.remove("--thread")
    def outlive_main():  # until the interpreter's exit marks the main thread stopped, before it joins this one
        while threading.main_thread().is_alive():
            time.sleep(0.01)
        print("thread done", flush=True)

    threading.Thread(target=outlive_main).start()
sys.exit(console.main())
"""


def _exit_probe(tmp_path, *argv):
    scratch = tmp_path / "tmp"
    scratch.mkdir(exist_ok=True)
    import os

    out = subprocess.run([sys.executable, "-c", EXIT, *argv], capture_output=True, text=True, timeout=300,
                         env={**os.environ, "TMPDIR": str(scratch)})
    return out, sorted(p.name for p in scratch.iterdir())


def test_quadturn_run_ends_without_the_teardown_once_its_output_is_out(tmp_path):
    """``quadturn run`` skips the interpreter's teardown (:func:`quadturn.console.fast_exit`) but not what it does
    for the output: the exit code (0, and 2 for bad input), Python's and C's buffered output, the atexit functions
    (its scratch folder under $TMPDIR removed) and the run folder's files all as an ordinary exit leaves them."""
    out, left = _exit_probe(tmp_path, "run", "flat_turn", "--duration", "0.05", "--quiet", "--out",
                            str(tmp_path / "run"))
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert "printed by C" in lines and left == []  # C's buffer and Python's are flushed in no set order
    lines.remove("printed by C")
    assert len(lines) == 3 and lines[0].startswith("flat_turn: completed") and lines[2] == "atexit function ran"
    assert lines[1] == f"wrote {tmp_path / 'run'}/ (timeseries.csv, columns.json, summary.json, report.html)"
    assert "interpreter teardown" not in out.stderr  # the teardown was skipped
    rows = (tmp_path / "run" / "timeseries.csv").read_text().splitlines()
    assert len(rows) == 1 + 5 and rows[-1].startswith("0.040000,")  # 0.05 s at the 10 ms interval: t = 0..0.04
    assert json.loads((tmp_path / "run" / "summary.json").read_text())["steps"] == 50
    assert (tmp_path / "run" / "report.html").read_bytes().endswith(b"</body></html>\n")

    out, left = _exit_probe(tmp_path, "run", str(tmp_path / "missing.yaml"), "--quiet")
    assert out.returncode == 2 and out.stderr.startswith("quadturn: error: ") and left == []
    assert set(out.stdout.splitlines()) == {"atexit function ran", "printed by C"}


def test_quadturn_run_exits_the_ordinary_way_while_another_thread_runs(tmp_path):
    """A thread still running when the command returns is waited for, as the interpreter does: the ordinary exit,
    with its teardown."""
    out, left = _exit_probe(tmp_path, "--thread", "run", "flat_turn", "--duration", "0.05", "--quiet", "--no-report",
                            "--out", str(tmp_path / "run"))
    assert out.returncode == 0, out.stderr
    assert {"thread done", "atexit function ran", "printed by C"} <= set(out.stdout.splitlines()) and left == []
    assert "interpreter teardown" in out.stderr
