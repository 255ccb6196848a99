"""What a command's start-up does: the scenario's loading and an Execution's construction (the check before the
run included) import no CasADi once the controller FMU is built; the console reads the models' field docstrings
only for ``quadturn schema``."""

import json
import subprocess
import sys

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
from quadturn.console import main
sys.argv = ["quadturn", *sys.argv[1:]]
seen = []
gc.callbacks.append(lambda phase, info: seen.append(phase) if phase == "start" else None)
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
