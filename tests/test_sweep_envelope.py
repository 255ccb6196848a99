"""The envelope summary of a sweep (quadturn.sweep.results.envelope): cells, percentiles, the comp-off pairing."""

import json

import numpy as np
import pandas as pd
import pytest

from quadturn.sweep import results

P = "fmus.ctrl.parameters."


def _rows():
    rows = []
    for seed, (on, off) in enumerate([(1.0, 3.0), (-2.0, 1.0), (0.5, -4.0)]):
        terrain = json.dumps({"kind": "random", "max_height": 0.03, "seed": seed})
        for comp, err in ((1, on), (0, off)):
            rows.append({P + "radius": 3.0, P + "turn_dir": -1, P + "stride": 0.1, "terrain": terrain,
                         P + "comp_enable": comp, "status": "completed", "turn_radius_error_pct": err})
    rows.append({P + "radius": 3.0, P + "turn_dir": -1, P + "stride": 0.1, "terrain": json.dumps({"kind": "flat"}),
                 P + "comp_enable": 1, "status": "fell", "turn_radius_error_pct": 0.1})
    return pd.DataFrame(rows)


def test_envelope_cells_percentiles_and_comp_off_pairing():
    env = results.envelope(_rows())
    assert list(env["bumps"]) == ["flat", "3 cm"]
    flat, bumps = env.iloc[0], env.iloc[1]
    assert (flat["runs"], flat["completed"], flat["p50"]) == (1, 0, 100.0)  # a fall counts as 100 %
    assert np.isnan(flat["vs_off"])  # no comp-off run to pair with
    assert (bumps["runs"], bumps["completed"]) == (3, 3)
    assert bumps["p50"] == pytest.approx(1.0) and bumps["p90"] == pytest.approx(np.percentile([1, 2, 0.5], 90))
    assert bumps["off_p50"] == pytest.approx(3.0)
    assert bumps["vs_off"] == pytest.approx(np.median([1 - 3, 2 - 1, 0.5 - 4]))
    md = results.envelope_markdown(results.envelope(_rows(), ("radius", "bumps")))
    assert md.splitlines()[0].startswith("| r (m) | terrain | runs |") and "| 3 | 3 cm | 3 | 3 | 1.00 / " in md


def _robot_rows():
    """Two robots in robot units (robots_envelope.yaml's columns): a1 meets issue 28's goal, solo12's
    compensation is 0.6 point worse than without it in one run and one of its runs fell."""
    rows = []
    for robot, errs in (({"model": "a1"}, [(0.2, 0.5), (0.4, 0.3)]),
                        ({"model": "solo12", "collision": "primitives"}, [(0.9, 0.3), (0.1, 0.2)])):
        for seed, (on, off) in enumerate(errs):
            terrain = json.dumps({"kind": "random", "max_height": 0.04, "seed": seed})
            for comp, err in ((1, on), (0, off)):
                rows.append({"robot": json.dumps(robot), "relative.radius": 2.5, P + "turn_dir": 1,
                             "relative.stride": 1, "relative.terrain": terrain, P + "comp_enable": comp,
                             "status": "completed", "turn_radius_error_pct": err})
    rows.append({**rows[-1], P + "comp_enable": 1, "relative.terrain": json.dumps({"kind": "flat"}),
                 "status": "fell"})
    return pd.DataFrame(rows)


def test_envelope_per_robot_in_robot_units_and_the_goal(tmp_path):
    env = results.envelope(_robot_rows(), ("robot", "radius", "bumps"), columns=results.RELATIVE)
    assert list(zip(env["robot"], env["bumps"], strict=True)) == [("a1", "4 % stance"), ("solo12", "flat"),
                                                                  ("solo12", "4 % stance")]
    a1, _, solo = (env.iloc[i] for i in range(3))
    assert a1["p50"] == pytest.approx(0.3) and a1["vs_off_max"] == pytest.approx(0.1)
    assert solo["vs_off_max"] == pytest.approx(0.6) and solo["vs_off"] == pytest.approx((0.6 - 0.1) / 2)
    misses = results.envelope_goal(env, p50=1.0, p90=3.0, worse=0.5)
    assert len(misses) == 2 and misses[0].startswith("robot solo12, radius 2.5, bumps flat: 0 of 1 completed")
    assert "compensation worse by 0.60 pp" in misses[1]
    _robot_rows().to_csv(tmp_path / results.RESULTS_FILE, index=False)
    text = results.robot_envelope_report(tmp_path)
    assert "a1:" in text and "goal met in all 1 cells" in (tmp_path / "robots_envelope_a1.md").read_text()
    assert "goal missed in 2 of 2 cells" in (tmp_path / "robots_envelope_solo12.md").read_text()


def test_mode_ordering_per_robot():
    rows = []
    for robot, by_mode in (("a1", {0: [None, None], 1: [3.0, None], 2: [1.0, 2.0]}),
                           ("hunter", {0: [1.0, 1.0], 1: [2.0, 2.0], 2: [0.5, 0.5]})):
        for mode, errs in by_mode.items():
            for e in errs:
                rows.append({"robot": json.dumps({"model": robot}), "mode": mode,
                             "status": "fell" if e is None else "completed", "turn_radius_error_pct": e})
    order = results.mode_ordering(pd.DataFrame(rows))
    a1 = order[order["robot"] == "a1"].set_index("mode")
    assert list(a1["completed"]) == [0, 1, 2] and list(a1["score"]) == pytest.approx([100.0, 51.5, 1.5])
    assert a1["ordered"].all() and not order[order["robot"] == "hunter"]["ordered"].any()
