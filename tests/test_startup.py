"""What a run imports: the scenario's loading and an Execution's construction (the check before the run
included) import no CasADi once the controller FMU is built."""

import json
import subprocess
import sys

from quadturn import scenario
from quadturn.fmu.controller_fmu import controller_fmu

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
