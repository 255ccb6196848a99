"""The scaling rules of the controller's defaults (controller/scaling.py), the feasibility warnings
(controller/feasibility.py) and the held-out robot generator (quadturn.variants)."""

from __future__ import annotations

import dataclasses
import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from quadturn import models
from quadturn.controller import feasibility, params, scaling
from quadturn.controller.constants import ellipse_centre
from quadturn.controller.variables import GEOMETRY, PARAMETERS
from quadturn.robot import KNEE_BACK, KNEE_FORWARD, default, default_urdf, describe
from quadturn.variants import HELDOUT, write_heldout

ROOT = Path(__file__).resolve().parents[1]
G = 9.81
REF = default()
SHIPPED = params.defaults()
"""The table's defaults: the default robot's tuned values."""
CHOICES = {"radius", "turn_dir", "mode", "comp_enable", "comp_updates"}
"""Parameters a scenario chooses: no rule."""


def _scaled_copy(length: float = 1.0, mass: float = 1.0, body: float = 1.0):
    """The default robot's description with its leg lengths x ``length``, hip distances x ``body`` and mass x
    ``mass`` (a synthetic description: no file)."""
    r = REF
    return dataclasses.replace(r, thigh=r.thigh * length, shank=r.shank * length, abd_offset=r.abd_offset * body,
                               hip_x=r.hip_x * body, hip_y=r.hip_y * body, total_mass=r.total_mass * mass)


def test_every_default_has_a_rule_the_geometry_or_is_a_choice():
    names = {v.name for v in PARAMETERS}
    assert set(scaling.RULES) | set(GEOMETRY) | CHOICES == names
    assert not set(scaling.RULES) & (set(GEOMETRY) | CHOICES)
    assert all(rule.group in scaling.GROUPS for rule in scaling.RULES.values())


def test_the_default_robots_shipped_values_come_out_of_the_rules_bit_for_bit():
    out = scaling.scaled(REF, REF, SHIPPED)
    for name in scaling.RULES:
        assert out[name] == SHIPPED[name] and type(out[name]) is type(SHIPPED[name]), name
    assert params.defaults(REF) == SHIPPED
    loaded = describe(default_urdf())  # the same file described again: the same values
    assert params.defaults(loaded) == SHIPPED


def test_constants_are_the_shipped_values_over_their_groups():
    pi = scaling.constants(REF, SHIPPED)
    leg, m, big_l = 0.44, 24.0, 0.6
    assert pi["stride"] == pytest.approx(0.1 / leg, rel=1e-15)
    assert pi["period"] == pytest.approx(1.0 / math.sqrt(leg / G), rel=1e-15)
    assert pi["imp_K"] == pytest.approx(11065.1 * leg / (m * G), rel=1e-15)
    assert pi["kp"] == pytest.approx(300.0 / (m * G * leg), rel=1e-15)
    assert pi["kd"] == pytest.approx(6.0 / (m * leg * math.sqrt(G * leg)), rel=1e-15)
    assert pi["comp_threshold"] == pytest.approx(0.6 * big_l, rel=1e-15)
    assert pi["shift_gain"] == pytest.approx(0.02 / (0.35 * big_l), rel=1e-15)
    assert pi["reflex_force"] == pytest.approx(20.0 / (m * G), rel=1e-15)
    assert pi["foot_x"] == pytest.approx(-0.0364 / leg, rel=1e-15)  # c1 at the default stride 0.1 m
    for name in ("geo_gain", "pitch_gain", "comp_gain", "line_gain", "line_crab", "foot_x_slope", "pitch_level",
                 "load_ff"):
        assert pi[name] == SHIPPED[name]
    assert SHIPPED["pitch_level"] == SHIPPED["load_ff"] == 0.0  # the trunk levelling and load feed-forward: off


def test_half_size_robot_by_hand():
    """Length x 0.5, mass x 0.125 (the same density): each rule's law."""
    half = params.defaults(_scaled_copy(0.5, 0.125, 0.5))
    s = SHIPPED
    expect = {"stride": 0.05, "foot_height": 0.04, "stance_height": 0.18, "reflex_lift": 0.02,
              "period": math.sqrt(0.5), "ramp_time": math.sqrt(0.5), "imp_M": 0.125, "reflex_force": 2.5,
              "imp_K": 11065.1 * 0.25, "imp_K_min": 250.0, "imp_K_max": 10000.0, "imp_vsz": 72053.8 * 0.25,
              "imp_isz": 0.0, "comp_threshold": 1.2, "shift_max": 0.015, "shift_gain": 0.005,
              "geo_gain": s["geo_gain"], "pitch_gain": s["pitch_gain"], "comp_gain": s["comp_gain"],
              "foot_x_slope": 0.164}
    for name, value in expect.items():
        assert half[name] == pytest.approx(value, rel=1e-12, abs=1e-15), name
    assert half["kp"] == pytest.approx((300.0 * 0.0625,) * 3, rel=1e-12)
    assert half["kd"] == pytest.approx((6.0 * 0.125 * 0.5 ** 1.5,) * 3, rel=1e-12)
    # c1 at the robot's own default stride is half the default robot's at its stride
    c1 = float(ellipse_centre(half["foot_x"], half["foot_x_slope"], half["stride"]))
    assert c1 == pytest.approx(-0.0364 * 0.5, rel=1e-12)
    assert float(ellipse_centre(half["foot_x"], 0.164, 1.5 * half["stride"])) == pytest.approx(
        0.5 * float(ellipse_centre(-0.0364, 0.164, 0.15)), rel=1e-12)
    ref, got = scaling.groups(REF, s), scaling.groups(_scaled_copy(0.5, 0.125, 0.5), half)
    for k in ("froude", "omega_stance", "sink", "stride_over_L"):
        assert got[k] == pytest.approx(ref[k], rel=1e-12), k


def test_body_length_alone_moves_only_the_curvature_and_shift_rules():
    """Hips twice as far apart (L, b x 2), legs and mass as they are: the threshold (a curvature ~ 1/L) halves, the
    shift bound (~ b) doubles, its gain (~ b L) x 4; the gait is unchanged."""
    wide = params.defaults(_scaled_copy(body=2.0))
    assert wide["comp_threshold"] == pytest.approx(0.3, rel=1e-12)
    assert wide["shift_max"] == pytest.approx(0.06, rel=1e-12)
    assert wide["shift_gain"] == pytest.approx(0.08, rel=1e-12)
    for name in ("stride", "period", "imp_K", "kp", "kd", "foot_x", "stance_height"):
        assert wide[name] == SHIPPED[name], name


def test_stride_is_capped_at_the_reference_fraction_of_the_body_length():
    """Hips at 0.6 of the distance, legs as they are (l = 1.22 L where the reference's is 0.73 L): the stride is
    0.1 x 0.6 = 0.06 m, not the l rule's 0.1 m; c1 at that stride is the l rule's (legs unchanged: the reference's
    c1 at its default stride, -0.0364 m); a longer body than the reference's keeps the l rule's stride."""
    short = params.defaults(_scaled_copy(body=0.6))
    assert short["stride"] == pytest.approx(0.06, rel=1e-12)
    assert float(ellipse_centre(short["foot_x"], short["foot_x_slope"], short["stride"])) == pytest.approx(
        -0.0364, rel=1e-12)
    assert params.defaults(_scaled_copy(body=1.5))["stride"] == SHIPPED["stride"]
    longer_legs = params.defaults(_scaled_copy(length=1.2))
    assert longer_legs["stride"] == pytest.approx(0.1, rel=1e-12)  # capped by L (unchanged), not 0.12
    assert longer_legs["foot_height"] == pytest.approx(0.08 * 1.2, rel=1e-12)


def _weak_knee(folder: Path) -> Path:
    text = default_urdf().read_text().replace('<limit lower="-2.7" upper="0.0" effort="40"',
                                              '<limit lower="-2.7" upper="0.0" effort="1"')
    path = folder / "weak_knee.urdf"
    path.write_text(text)
    return path


def test_feasibility_static_torque_by_hand(tmp_path):
    """The default robot's knee at its stance: (m g / 2) l2 sin(hip angle) (feet under the hips, l1 = l2)."""
    assert feasibility.check(REF, SHIPPED) == []
    weak = describe(_weak_knee(tmp_path))
    warns = feasibility.check(weak, params.defaults(weak))
    assert [w for w in warns if not w.startswith("torque: the knee")] == []
    assert len(warns) == 1 and "tau_max 1 N.m" in warns[0]
    under = dict(params.defaults(weak), foot_x=0.0, foot_x_slope=0.0, stride=0.0)  # every foot under its hip
    (knee,) = feasibility.check(weak, under)
    static = 0.5 * 24.0 * G * 0.22 * math.sin(math.acos(0.36 / 0.44))
    assert f"holds {static:.4g} N.m" in knee and f"= {2 * static:.4g} N.m > tau_max 1 N.m" in knee, (knee, static)


def test_feasibility_reach_stride_and_limits_warn_with_numbers():
    s = dict(SHIPPED)
    s.update(stance_height=0.43, stride=0.58, foot_height=0.01)
    warns = feasibility.check(REF, s)
    assert any(w.startswith("reach: a stance foot") and "0.4378 m" in w for w in warns), warns
    assert any(w.startswith("foot height: h_f 0.01 m") for w in warns), warns
    assert any(w.startswith("stride: at 1 x l_f = 0.58 m") and "0.02 m apart" in w for w in warns), warns
    longer = [w for w in feasibility.check(REF, dict(SHIPPED, stride=0.4)) if w.startswith("stride")]
    assert len(longer) == 1 and longer[0].startswith("stride: at 1.5 x l_f = 0.6 m"), longer
    deep = dict(SHIPPED, stance_height=0.2, foot_height=0.12)
    assert any(w.startswith("reach: the swing apex") for w in feasibility.check(REF, deep))
    lower = tuple(-0.3 if k % 3 == 1 else v for k, v in enumerate(REF.joint_lower))
    upper = tuple(0.3 if k % 3 == 1 else v for k, v in enumerate(REF.joint_upper))
    tight = dataclasses.replace(REF, joint_lower=lower, joint_upper=upper)  # hips limited to +-0.3 rad
    lim = [w for w in feasibility.check(tight, SHIPPED) if w.startswith("joint limits")]
    hip = REF.nominal_q(0.36)[1]
    assert abs(hip) == pytest.approx(math.acos(0.36 / 0.44), rel=1e-12)
    assert f"joint limits: LF hip_pitch at the nominal stance is {hip:.4g} rad, outside [-0.3, 0.3] rad" in lim, lim
    assert len(lim) == 4  # once per leg


def test_feasibility_warns_for_a_support_wide_for_the_body():
    """b = 2 (hip_y + abd_offset) over L = 2 hip_x: the default robot's 0.35 / 0.6 = 0.583 L is no warning, 0.46 m
    (0.767 L, about Solo-12's 0.755 L) neither, 0.5 m (0.833 L, about ANYmal C's 0.837 L) is."""
    assert not [w for w in feasibility.check(REF, SHIPPED) if w.startswith("support")]
    narrow = dataclasses.replace(REF, hip_y=0.18)
    assert not [w for w in feasibility.check(narrow, SHIPPED) if w.startswith("support")]
    [warn] = [w for w in feasibility.check(dataclasses.replace(REF, hip_y=0.2), SHIPPED) if w.startswith("support")]
    assert warn.startswith("support: the feet are 0.833 L apart side to side (b = 0.5 m") and "L = 0.6 m" in warn
    if models.example_robot_data():  # of the tuning robots only ANYmal C (b = 0.6023 m, L = 0.7196 m) warns
        for name, warned in (("anymal_c", True), ("a1", False), ("solo12", False)):
            robot = models.resolve(name)
            support = [w for w in feasibility.check(robot, params.defaults(robot)) if w.startswith("support")]
            assert bool(support) == warned, (name, support)
            assert not warned or support[0].startswith("support: the feet are 0.837 L apart"), support


def _run(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "quadturn.cli", *args], capture_output=True, text=True, cwd=cwd,
                          timeout=600)


def test_candidate_pitch_rule_keeps_the_default_robot_and_follows_l_over_l_squared():
    """Issue 28's candidate: 1 + pitch_gain ~ (l / L)^2 (the default robot's 0.5511 bit for bit; legs x 1.5 at the
    same hips: (1.5511) 1.5^2 - 1 by hand), line_crab 0.5; the defaults keep line_crab 0."""
    assert scaling.candidate(REF, REF, SHIPPED) == {"pitch_gain": SHIPPED["pitch_gain"], "line_crab": 0.5}
    longer = scaling.candidate(_scaled_copy(length=1.5), REF, SHIPPED)
    assert longer["pitch_gain"] == pytest.approx(1.5511 * 2.25 - 1.0, rel=1e-12)
    wider = scaling.candidate(_scaled_copy(length=2.0, body=2.0, mass=8.0), REF, SHIPPED)  # similar: unchanged
    assert wider["pitch_gain"] == pytest.approx(SHIPPED["pitch_gain"], rel=1e-12)
    assert SHIPPED["line_crab"] == 0.0


def test_robot_show_prints_the_warnings(tmp_path):
    weak = _run("robot", "show", str(_weak_knee(tmp_path)))
    assert weak.returncode == 0, weak.stderr
    assert "  warning: torque: the knee" in weak.stdout and "tau_max 1 N.m" in weak.stdout
    ok = _run("robot", "show", "hunter")
    assert ok.returncode == 0 and "warning:" not in ok.stdout and "feasibility: no warning" in ok.stdout
    assert ("candidate (issue 28, not the defaults): --set fmus.ctrl.parameters.pitch_gain=0.5511 "
            "--set fmus.ctrl.parameters.line_crab=0.5") in ok.stdout


@pytest.mark.slow
def test_a_run_warns_before_it_starts_and_in_the_summary(tmp_path):
    weak = _weak_knee(tmp_path)
    out = tmp_path / "run"
    res = _run("run", str(ROOT / "scenarios" / "straight_trot.yaml"), "--duration", "0.05", "--no-report",
               "--set", f"robot.model={weak}", "--out", str(out))
    assert res.returncode == 0, res.stderr
    lines = res.stderr.splitlines()
    knee = [i for i, line in enumerate(lines) if "warning: straight_trot: torque: the knee" in line]
    assert len(knee) == 1, res.stderr  # once, before the run, not again after it
    summary = json.loads((out / "summary.json").read_text())
    assert [w for w in summary["warnings"] if w.startswith("torque: the knee")] == [lines[knee[0]].split(": ", 2)[2]]


def test_heldout_robots_load_with_their_stated_laws(tmp_path):
    files = write_heldout(tmp_path)
    assert set(files) == set(HELDOUT) == {"hunter_half", "longleg"}
    half, long = describe(files["hunter_half"]), describe(files["longleg"])
    assert (half.thigh, half.shank, half.hip_x, half.hip_y, half.abd_offset) == pytest.approx(
        (0.11, 0.11, 0.15, 0.0625, 0.025), rel=1e-12)
    assert half.total_mass == pytest.approx(3.0, rel=1e-12) and half.foot_radius == pytest.approx(0.01)
    assert half.effort_limit[:3] == pytest.approx((30 / 16, 40 / 16, 40 / 16), rel=1e-12)
    assert half.velocity_limit[0] == pytest.approx(20 * math.sqrt(2), rel=1e-12)
    assert "0.003398" in files["hunter_half"].read_text()  # the trunk's ixx 0.10875 x 0.5^5
    assert long.hip_x == pytest.approx(0.24, rel=1e-12) and long.hip_y == pytest.approx(0.125, rel=1e-12)
    assert long.thigh == pytest.approx(0.22 * 1.12, rel=1e-12) and long.total_mass == pytest.approx(14.4)
    assert long.knees == (KNEE_BACK, KNEE_BACK, KNEE_FORWARD, KNEE_FORWARD)
    ref = scaling.groups(REF, SHIPPED)
    for r in (half, long):
        got = scaling.groups(r, params.defaults(r))
        for k in ("tau_hip", "tau_knee", "omega_stance"):
            assert got[k] == pytest.approx(ref[k], rel=1e-12), (r.name, k)
    assert feasibility.check(half, params.defaults(half)) == []
    # longleg's legs are 0.4928 / 0.48 = 1.03 L long: beyond the tuned proportions, the one warning
    [warn] = feasibility.check(long, params.defaults(long))
    assert warn.startswith("proportions: the legs are 1.03 L long") and "L = 0.48 m" in warn, warn
    # hunter_half keeps the gait's Froude number; longleg's legs (l = 1.03 L, the reference's 0.73 L) put its stride
    # at the cap 0.1 L / 0.6 = 0.08 m, not 0.1 x 1.12 = 0.112 m, so its Froude number is (0.08 / 0.112)^2 of it
    assert scaling.groups(half, params.defaults(half))["froude"] == pytest.approx(ref["froude"], rel=1e-12)
    assert params.defaults(long)["stride"] == pytest.approx(0.08, rel=1e-12)
    assert scaling.groups(long, params.defaults(long))["froude"] == pytest.approx(
        ref["froude"] * (0.08 / 0.112) ** 2, rel=1e-12)
    res = _run("robot", "show", str(files["longleg"]))
    assert res.returncode == 0 and "knee forward" in res.stdout, res.stderr


def test_heldout_script_writes_both(tmp_path):
    res = subprocess.run([sys.executable, str(ROOT / "scripts" / "heldout_robots.py"), str(tmp_path)],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["hunter_half.urdf", "longleg.urdf"]
    bad = subprocess.run([sys.executable, str(ROOT / "scripts" / "heldout_robots.py")], capture_output=True,
                         text=True, timeout=120)
    assert bad.returncode == 2 and "Usage" in bad.stderr


def test_readme_states_every_rule():
    """The README's rules table is the module's: rule, group, the default robot's value and the constant."""
    text = (ROOT / "README.md").read_text()
    pi = scaling.constants(REF, SHIPPED)
    for name, rule in scaling.RULES.items():
        v = SHIPPED[name]
        v = v[0] if isinstance(v, tuple) else v
        row = f"| `{name}` | {rule.group} | {v:.6g} | {pi[name]:.6g} | {rule.why} |"
        assert row in text, row
