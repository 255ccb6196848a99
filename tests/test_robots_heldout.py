"""The held-out evaluation of the scaling rules (issue 28): robots_heldout.yaml's runs in metres on the generated
robots, its missing-file error, and the held-out goal check (quadturn.sweep.results.HELDOUT_GOAL)."""

import json
import shutil
from pathlib import Path

import pandas as pd
import pytest

from quadturn import scenario
from quadturn.cli import main
from quadturn.scenario import ScenarioError
from quadturn.sweep import results
from quadturn.sweep.spec import load_sweep
from quadturn.variants import write_heldout

ROOT = Path(__file__).resolve().parents[1]
P = "fmus.ctrl.parameters."
HUNTER_L = 0.6  # HUNTER's fore-to-hind hip distance, 2 x 0.3 m (its r = 1.5 m turn is r = 2.5 L)
HELDOUT_L = {"hunter_half": 0.5 * HUNTER_L, "longleg": 0.8 * HUNTER_L}  # every length x 1/2; the trunk's x 0.8


def _layout(tmp_path: Path, urdfs: bool = True) -> Path:
    """The sweep file and its base scenario in a copy of the repository's layout, the URDFs in reports/robots/."""
    (tmp_path / "scenarios" / "sweeps").mkdir(parents=True)
    shutil.copy(ROOT / "scenarios" / "robot_turn.yaml", tmp_path / "scenarios")
    sweep = shutil.copy(ROOT / "scenarios" / "sweeps" / "robots_heldout.yaml", tmp_path / "scenarios" / "sweeps")
    if urdfs:
        write_heldout(tmp_path / "reports" / "robots")
    return Path(sweep)


def test_heldout_sweep_expands_to_96_runs_in_each_robots_metres(tmp_path):
    sweep = load_sweep(_layout(tmp_path))
    assert len(sweep.runs) == 3 * 2 * 4 * 2 * 2  # terrains x robots x radii x directions x strides
    got = []
    for run in sweep.runs:
        data = sweep.raw()
        for o in run.overrides:
            scenario.apply_override(data, o)
        sc = sweep.validate(data)
        p = sc.ctrl_parameters()
        got.append((Path(sc.robot.model).stem, json.dumps(sc.terrain, sort_keys=True), p["radius"], p["turn_dir"],
                    p["mode"], p["comp_enable"], sc.duration))
    assert {g[0] for g in got[:32]} == set(HELDOUT_L) and {json.loads(g[1])["kind"] for g in got[:32]} == {"flat"}
    assert {json.loads(g[1])["kind"] for g in got[32:]} == {"random"}
    assert len({g[1] for g in got}) == 1 + 2 * 2  # flat, and two seeds per robot (heights in its own metres)
    for name, length in HELDOUT_L.items():
        radii = sorted({round(g[2], 12) for g in got if g[0] == name})
        assert radii == pytest.approx([f * length for f in (1.5, 2.5, 5, 10)], rel=1e-9)
    assert {g[3:] for g in got} == {(1, 2, 1, 60.0), (-1, 2, 1, 60.0)}
    words = [results.run_label(sweep, run) for run in sweep.runs]
    assert len(set(words)) == len(words) and "flat, robot hunter_half.urdf, r = 1.5 L left, stride 1 x default" in words


def test_heldout_sweep_without_its_urdfs_exits_2_naming_the_generator(tmp_path, capsys):
    path = _layout(tmp_path, urdfs=False)
    with pytest.raises(ScenarioError) as e:
        load_sweep(path)
    assert e.value.field == "needs.../../reports/robots/hunter_half.urdf"
    assert "run `python scripts/heldout_robots.py reports/robots` first" in e.value.message
    assert main(["sweep", str(path), "--out", str(tmp_path / "out"), "-q"]) == 2
    err = capsys.readouterr().err
    assert "heldout_robots.py" in err and "Traceback" not in err and not (tmp_path / "out").exists()


def _rows():
    """Two held-out robots, r = 2.5 L left, the compensation on only: hunter_half meets the held-out goal on flat
    ground (1.5 and 1.9 %) and misses it on bumps (1, 1.5, 6 %: p90 over 5 %); longleg has a run that did not
    complete (counted 100 %)."""
    rows = []
    for robot, terrain, errs, status in (("hunter_half", {"kind": "flat"}, (1.5, -1.9), "completed"),
                                         ("hunter_half", {"kind": "random", "max_height": 0.04}, (1.0, 1.5, 6.0),
                                          "completed"),
                                         ("longleg", {"kind": "flat"}, (0.2, 0.3), "fell")):
        for i, err in enumerate(errs):
            rows.append({"robot": json.dumps({"model": f"../reports/robots/{robot}.urdf"}), "relative.radius": 2.5,
                         P + "turn_dir": 1, "relative.stride": 1, "relative.terrain": json.dumps(terrain),
                         "status": status if i else "completed", "turn_radius_error_pct": err})
    return pd.DataFrame(rows)


def test_heldout_goal_check_names_misses_without_a_compensation_criterion(tmp_path):
    env = results.envelope(_rows(), ("robot", "radius", "bumps"), columns=results.RELATIVE)
    assert list(zip(env["robot"], env["bumps"], strict=True)) == [
        ("hunter_half", "flat"), ("hunter_half", "4 % stance"), ("longleg", "flat")]
    assert env["off_p50"].isna().all() and env["vs_off_max"].isna().all()  # no run with the compensation off
    misses = results.envelope_goal(env, **results.HELDOUT_GOAL)
    assert len(misses) == 2
    assert misses[0].startswith("robot hunter_half, radius 2.5, bumps 4 % stance: p90 5.10 % > 5 %")  # 1.5 + 0.8 x 4.5
    assert misses[1] == ("robot longleg, radius 2.5, bumps flat: 1 of 2 completed; p50 50.10 % > 2 %; "
                         "p90 90.02 % > 5 %")
    assert results.envelope_goal(env, **results.ROBOT_GOAL)[0].startswith(
        "robot hunter_half, radius 2.5, bumps flat: p50 1.70 % > 1 %")  # the tuning robots' goal is tighter
    _rows().to_csv(tmp_path / results.RESULTS_FILE, index=False)
    text = results.heldout_envelope_report(tmp_path)
    half = (tmp_path / "robots_heldout_hunter_half.md").read_text()
    assert "goal missed in 1 of 2 cells" in half and "p50 <= 2 %, p90 <= 5 %)" in half and "on - off" not in half
    assert "goal missed in 1 of 1 cells" in (tmp_path / "robots_heldout_longleg.md").read_text()
    assert text.startswith("hunter_half:") and "| 2.5 | +1 | flat | 1 | 2 | 2 | 1.70 / 1.86 |" in half
