"""The closed loop does what the paper claims, at the shipped tuning (issue 6 targets, full 60 s runs).

Each test fails when a tuned scenario regresses past its target. Metrics come from the master's summary (after the
first two gait periods)."""

from __future__ import annotations

from functools import cache
from pathlib import Path

import numpy as np
import pytest

from quadturn import metrics, models, scenario
from quadturn.controller import params
from quadturn.master import Execution
from quadturn.master.outputs import summary
from quadturn.sweep.results import mode_ordering
from quadturn.sweep.spec import format_value

pytestmark = pytest.mark.slow  # full-length runs: scripts/test.sh --all, .ci/run

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"


BEFORE_26 = ("terrain.contact_solver=dantzig", "terrain.friction_static=null", "fmus.ctrl.parameters.comp_gain=0.3",
             "fmus.ctrl.parameters.comp_threshold=0.3")
"""The contact and compensation of the tables before issue 26's switch (Dantzig, one coefficient 0.6, comp_gain and
comp_threshold 0.3), last among the overrides: the conditions the cases below were found under, which the
default's physics does not reproduce (each test says what the default gives)."""


def boxes_3cm(seed: int) -> str:
    """The override for the envelope's random terrain with boxes up to 3 cm, terrain seed ``seed``."""
    return f"terrain={{kind: random, extent: 6, density: 1.0, max_height: 0.03, seed: {seed}}}"


@cache
def run(name: str, *overrides: str):
    result = Execution(scenario.load(SCENARIOS / f"{name}.yaml", list(overrides))).run()
    return result, summary(result)


def _holds_heading_and_line(s):
    assert s["status"] == "completed"
    assert abs(s["heading_drift_deg"]) < 2.0
    assert abs(s["lateral_drift_m"]) / s["forward_distance_m"] < 0.02  # < 2 cm per metre travelled
    assert s["forward_distance_m"] > 10.0


@pytest.mark.parametrize("contact", [pytest.param((), id="default"), pytest.param(BEFORE_26, id="dantzig")])
def test_straight_trot_holds_heading_and_line(contact):
    """The line following of the straight trot (quadturn.controller.compensation.line_errors). Measured: the
    default (NSGS) 0.01 deg and 0.03 cm/m (without it -4.98 deg and 12 cm/m), Dantzig 1.19 deg and 0.02 cm/m."""
    _holds_heading_and_line(run("straight_trot", *contact)[1])


@pytest.mark.parametrize("direction", [1, -1])
def test_flat_turn_radius_within_one_percent_with_compensation(direction):
    _, s = run("flat_turn", f"fmus.ctrl.parameters.turn_dir={direction}")
    assert s["status"] == "completed"
    assert abs(s["turn_radius_error_pct"]) < 1.0
    assert s["turn_radius_m"] == pytest.approx(1.5, rel=0.01)


def test_paper_terrain_proposed_completes_accurately_and_level():
    _, s = run("paper_proposed")
    assert s["status"] == "completed"
    assert abs(s["turn_radius_error_pct"]) < 2.0
    assert s["roll_rms_deg"] < 1.5


def test_paper_terrain_variable_impedance_sways_more_and_gets_less_far_than_proposed():
    """The paper's Fig. 18 (b) against (c): variable impedance stays up for the whole run, sways more and travels a
    shorter distance along the route (progress) than the proposed controller, though its trunk's path, sway
    included, is the longer. (Measured with the default physics: 3.02 against 11.43 m of progress, 19.9 against
    13.9 m of path; variable impedance ends ``stuck`` from 49.5 s: docs/background/results.md.)"""
    _, var = run("paper_variable_impedance")
    _, prop = run("paper_proposed")
    assert prop["status"] == "completed" and var["status"] in ("completed", "stuck") and var["sim_time_s"] == 60.0
    assert var["roll_rms_deg"] > 3 * prop["roll_rms_deg"]
    assert var["progress_m"] < prop["progress_m"]
    assert var["path_length_m"] > prop["path_length_m"]


def test_paper_terrain_proposed_mirror_image_within_two_percent():
    _, s = run("paper_proposed", "fmus.ctrl.parameters.turn_dir=-1")
    assert s["status"] == "completed"
    assert abs(s["turn_radius_error_pct"]) < 2.0


def test_flat_turn_wide_radius_within_three_percent():
    _, s = run("flat_turn", "fmus.ctrl.parameters.radius=5.0")
    assert s["status"] == "completed"
    assert abs(s["turn_radius_error_pct"]) < 3.0


def test_right_turn_on_random_three_centimetre_terrain_within_three_percent():
    _, s = run("flat_turn", "fmus.ctrl.parameters.radius=3.0", "fmus.ctrl.parameters.turn_dir=-1", boxes_3cm(0))
    assert s["status"] == "completed"
    assert abs(s["turn_radius_error_pct"]) < 3.0


def test_compensation_on_not_worse_than_off_at_three_metres():
    _, on = run("flat_turn", "fmus.ctrl.parameters.radius=3.0")
    _, off = run("flat_turn", "fmus.ctrl.parameters.radius=3.0", "fmus.ctrl.parameters.comp_enable=0")
    assert on["status"] == off["status"] == "completed"
    assert abs(on["turn_radius_error_pct"]) <= abs(off["turn_radius_error_pct"]) + 0.5  # 0.5 %: run-to-run noise


def test_paper_variants_rank_as_in_the_paper():
    _, fixed = run("paper_fixed_impedance")
    _, variable = run("paper_variable_impedance")
    _, proposed = run("paper_proposed")
    # Fig. 18-19: fixed impedance worst (leaves the route), variable impedance in between, proposed best
    assert fixed["roll_rms_deg"] > variable["roll_rms_deg"] > 2 * proposed["roll_rms_deg"]
    assert fixed["status"] == "fell" and fixed["sim_time_s"] < variable["sim_time_s"]
    # fixed impedance falls before its heading turned enough for a radius (quadturn.metrics.MIN_ARC_DEG)
    assert fixed["turn_radius_error_pct"] is None and fixed["swept_arc_deg"] < metrics.MIN_ARC_DEG
    assert fixed["not_measured"]["turn_radius_error_pct"].startswith("turned ")
    assert abs(variable["turn_radius_error_pct"]) > 3 * abs(proposed["turn_radius_error_pct"])


def test_radius_change_reanchors_the_circle_and_stage_2_stays_in_workspace():
    # a low stage-1 bound (0.1 1/m on tightening) sends part of the correction to the lateral shift (stage 2); at
    # t = 12 s the desired radius jumps from 1.5 m to 2.5 m: the next update anchors the new circle, which the trunk
    # then follows (the samples are at each step's end: 12.5 s is the first after the jump)
    result, s = run("flat_turn", "duration=30", "fmus.ctrl.parameters.comp_threshold=0.1",
                    "outputs.signals=[ctrl.comp_stage, ctrl.m_shift, ctrl.ik_clamped, ctrl.radial_error]",
                    "events=[{time: 12.0, target: ctrl.radius, action: set, value: 2.5}]")
    assert s["status"] == "completed"
    rec = result.recorder
    cols = {c.name: rec.table()[:, j] for j, c in enumerate(rec.columns)}
    t, stage, m, radial = cols["time"], cols["ctrl.comp_stage"], cols["ctrl.m_shift"], cols["ctrl.radial_error"]
    assert np.all(stage[t < 1.45] == 0.0) and 1.0 in stage[t < 12.0] and 2.0 in stage[t > 13.0]
    assert np.max(np.abs(m)) > 0.0 and np.all(np.abs(m) <= params.defaults()["shift_max"] + 1e-12)
    assert np.all(np.stack([cols[f"ctrl.ik_clamped[{i}]"] for i in range(1, 5)]) == 0.0)  # targets reachable
    assert abs(radial[np.searchsorted(t, 12.45)]) < 0.1  # still on the 1.5 m circle until the next sample
    assert abs(radial[np.searchsorted(t, 12.6)]) < 1e-9  # then anchored on the 2.5 m one
    assert np.max(np.abs(radial[t > 20.0])) < 0.1  # and following it


def test_doubled_stride_on_three_centimetre_bumps_completes_with_c1_following_the_stride():
    # with c1 fixed at its paper-stride value this run falls (3 cm tuning seed 2009 of c1's slope, not an
    # evaluation seed; seed 2000, this test's case before the sixth round's reflex, no longer falls)
    # under the contact of then (BEFORE_26); with the default the fixed c1 completes too
    boxes = boxes_3cm(2009)
    stride = ("fmus.ctrl.parameters.radius=1.0", "fmus.ctrl.parameters.stride=0.2", boxes)
    _, s = run("flat_turn", *stride)
    assert s["status"] == "completed"
    assert abs(s["turn_radius_error_pct"]) < 3.0
    _, then = run("flat_turn", *stride, *BEFORE_26)
    _, fixed_c1 = run("flat_turn", *stride, "fmus.ctrl.parameters.foot_x_slope=0", *BEFORE_26)
    assert then["status"] == "completed" and fixed_c1["status"] == "fell"


def test_stumble_reflex_frees_front_feet_caught_on_box_faces():
    # r = 2.5 m right, 3 cm tuning seed 1001: without the reflex both front feet meet a box face in their early
    # swing at every step from t = 33.7 s to 47 s and the fitted radius ends 10.5 % tight; with it, +0.09 %.
    # (r = 8 m on seed 0, this test's case before the loop steered by yaw through a caught sample, no longer needs
    # the reflex: -0.52 % without it). Under the contact of then (BEFORE_26): with the default the feet are not caught
    # there (reflex off: -0.01 %)
    boxes = boxes_3cm(1001)
    caught = ("fmus.ctrl.parameters.radius=2.5", "fmus.ctrl.parameters.turn_dir=-1", boxes)
    _, off = run("flat_turn", *caught, "fmus.ctrl.parameters.reflex_lift=0", *BEFORE_26)
    _, on = run("flat_turn", *caught, *BEFORE_26)  # the default: reflex_lift = 0.04
    assert off["status"] == on["status"] == "completed"
    assert off["turn_radius_error_pct"] < -5.0
    assert abs(on["turn_radius_error_pct"]) < 3.0


def test_stumble_reflex_counts_a_chattering_front_foot_and_frees_the_trunk():
    # r = 8 m left, 3 cm evaluation seed 4, the paper's stride: from t = 13.5 s both front feet press on the faces
    # of one box through their swings, in contacts of at most 61 ms; the trunk then moved less than 1 cm per period
    # to the end. Without the reflex the fitted radius ends 59 % wide; with an uninterrupted 50 ms hold (the fifth
    # round's reflex) it lifted them by at most 12 of its 40 mm, from 18.7 s, and ended 56 % wide; counting the
    # whole early swing, it lifts RF at 12.6 s, before the trap, and the trunk walks on. Under the contact of then
    # (BEFORE_26): with the default the trunk is not trapped there (reflex off: completed)
    trapped = ("fmus.ctrl.parameters.radius=8.0", boxes_3cm(4))
    _, off = run("flat_turn", *trapped, "fmus.ctrl.parameters.reflex_lift=0", *BEFORE_26)
    _, on = run("flat_turn", *trapped, *BEFORE_26)
    assert off["status"] == "stuck" and on["status"] == "completed"  # the trunk stood still from about 13.5 s
    err = off["turn_radius_error_pct"]  # stuck early, it turns too little for a radius (issue 32), or one far off
    assert (err is None and off["not_measured"]["turn_radius_error_pct"].startswith("turned ")) or err > 20.0
    assert abs(on["turn_radius_error_pct"]) < 3.0


def test_caught_trunk_steers_by_yaw_and_keeps_its_circle():
    # r = 5 m, 3 cm evaluation seed 2, right: from t = 31.5 s a front foot carries 600-990 N and the trunk moves
    # less than l_f per period for 8 s; holding the (saturated) correction through it, as the fourth round did,
    # pivoted the trunk 12 degrees per step and the fitted radius ended 44 % tight
    _, s = run("flat_turn", "fmus.ctrl.parameters.radius=5.0", "fmus.ctrl.parameters.turn_dir=-1",
               boxes_3cm(2))
    assert s["status"] == "completed"
    assert abs(s["turn_radius_error_pct"]) < 3.0


def test_loop_sampled_per_step_settles_where_once_per_period_did_not():
    # flat ground, r = 0.75 m right with twice the paper's stride (the trunk turns 0.53 rad per period): sampled
    # once per period (the third round's loop, comp_gain 0.2) the radial error cycles by about 11 cm and the fitted
    # radius ends 3.6 % tight
    tight = ("fmus.ctrl.parameters.radius=0.75", "fmus.ctrl.parameters.turn_dir=-1", "fmus.ctrl.parameters.stride=0.2")
    _, per_step = run("flat_turn", *tight)
    once = ("fmus.ctrl.parameters.comp_updates=1", "fmus.ctrl.parameters.comp_gain=0.2")
    _, per_period = run("flat_turn", *tight, *once)
    assert per_step["status"] == per_period["status"] == "completed"
    assert abs(per_step["turn_radius_error_pct"]) < 2.0
    assert abs(per_period["turn_radius_error_pct"]) > 3.0


def _grid(sweep: str, path: str) -> list:
    """The values of grid path ``path`` in ``scenarios/sweeps/<sweep>.yaml`` (the robot studies' own terrains)."""
    return scenario.load_yaml_file(SCENARIOS / "sweeps" / f"{sweep}.yaml")["grid"][path]


def tuning(misses: dict[str, str] | None = None, directions: tuple[int, ...] = ()) -> list:
    """Issue 28's tuning robots as robots_envelope.yaml runs them (solo12 with its primitives, anymal_c with its feet
    and trunk as collision shapes), as pytest params (each with every turn direction of ``directions``): the
    example-robot-data ones skipped when that package is missing, a case of ``misses`` (its id, ``a1`` or ``a1-1``,
    -> what was measured) marked xfail(strict): a guard today's defaults miss."""
    out = []
    for r in _grid("robots_envelope", "robot"):
        for d in directions or (None,):
            pid = r["model"] if d is None else f"{r['model']}{d:+d}"
            marks = [] if r["model"] == models.DEFAULT else [pytest.mark.skipif(
                not models.example_robot_data(), reason=f"needs {models.INSTALL}")]
            if pid in (misses or {}):
                marks.append(pytest.mark.xfail(strict=True, reason=f"measured: {misses[pid]}"))
            out.append(pytest.param(r, *(() if d is None else (d,)), id=pid, marks=marks))
    return out


BUMPS_4 = next(t for t in _grid("robots_envelope", "relative.terrain")
               if t.get("max_height") == 0.04 and t["seed"] == 0)
"""The envelope's random boxes up to 4 % of the stance height, evaluation seed 0."""
PAPER_FIRST = _grid("robots_paper", "relative.terrain")[0]
"""The paper's terrain scaled to the robot, first evaluation placement (robots_paper.yaml)."""


A1_STRAIGHT = ("holds its line (0.07 cm/m) but its yaw turns 2.07 deg at the run's end: its one-period mean yaw "
               "has a standard deviation of 5.0 deg as its gait kicks it (yaw-rate RMS 22.8 deg/s, HUNTER's 9.4; both "
               "hind feet off the ground 26 % of the time, HUNTER's 11 %), which a yaw term (0.5 to 2) or a lower "
               "line_gain (0.15, 0.2) did not hold: README, tuning record")


@pytest.mark.parametrize("robot", tuning({"a1": A1_STRAIGHT}))
def test_straight_trot_holds_heading_and_line_on_each_tuning_robot(robot):
    """Issue 28's goal for the straight trot, 60 s on flat ground with the robot's defaults (the distance is the
    robot's own: 8.6-12.9 m). Measured (heading drift, lateral drift per metre, distance): hunter 0.01 deg / 0.03 cm
    / 12.4 m, a1 2.07 / 0.07 / 8.6, solo12 0.98 / 0.01 / 9.5, anymal_c (its feet and trunk as collision shapes,
    as the envelope runs it) -1.94 / 0.12 / 12.9; without the line following -4.98 / 12.3, -47.2 / 36.9, 0.71 /
    1.05, and anymal_c with every collision shape 20.8 / 19.3 (-1.13 / 0.04 with it). HUNTER shares
    test_straight_trot_holds_heading_and_line's run."""
    own = () if robot["model"] == models.DEFAULT else (f"robot={format_value(robot)}",)
    s = run("straight_trot", *own)[1]
    assert s["status"] == "completed" and s["forward_distance_m"] > 5.0
    assert abs(s["heading_drift_deg"]) < 2.0
    assert abs(s["lateral_drift_m"]) / s["forward_distance_m"] < 0.02  # < 2 cm per metre travelled


def robot_turn(robot: dict, *overrides: str):
    """The summary of scenarios/robot_turn.yaml (r = 2.5 L, 60 s, the robot's scaled defaults) on ``robot``."""
    return run("robot_turn", f"robot={format_value(robot)}", "relative.radius=2.5", "duration=60", *overrides)[1]


@pytest.mark.parametrize(("robot", "direction"), tuning(directions=(1, -1)))
def test_tuning_robot_flat_turn_at_two_and_a_half_body_lengths_within_three_percent(robot, direction):
    s = robot_turn(robot, f"fmus.ctrl.parameters.turn_dir={direction}")
    assert s["status"] == "completed"
    assert abs(s["turn_radius_error_pct"]) < 3.0


@pytest.mark.parametrize("robot", tuning({"a1": "completed, radius error +3.49 % (r = 2.5 L left, seed 0)"}))
def test_tuning_robot_turn_on_four_percent_bumps_within_three_percent(robot):
    s = robot_turn(robot, f"relative.terrain={format_value(BUMPS_4)}")
    assert s["status"] == "completed"
    assert abs(s["turn_radius_error_pct"]) < 3.0


@pytest.mark.parametrize("robot", tuning({
    "hunter": "fixed impedance fell at 9.4 s and variable impedance ended stuck (2.30 % at 60 s): both count "
              "100 %, so the mean |radius error| is not strictly decreasing (proposed completed, -0.06 %)",
    "a1": "fixed impedance fell at 3.9 s and variable impedance at 10.1 s: both count 100 %, so the mean |radius "
          "error| is not strictly decreasing (proposed completed, +2.73 %)"}))
def test_tuning_robot_modes_rank_as_in_the_paper_on_its_scaled_terrain(robot):
    import pandas as pd

    paper = f"relative.terrain={format_value(PAPER_FIRST)}"
    rows = [{**robot_turn(robot, paper, f"fmus.ctrl.parameters.mode={mode}"), "robot": robot["model"], "mode": mode}
            for mode in (0, 1, 2)]
    ranks = mode_ordering(pd.DataFrame(rows)[["robot", "mode", "status", "turn_radius_error_pct"]])
    assert len(ranks) == 3 and ranks["ordered"].all(), ranks.to_string()
