"""ctrl_step run in Python (CasADi evaluation) in open loop with synthetic sensor inputs."""

import math

import numpy as np
import pytest

from quadturn.controller import params
from quadturn.controller.step import TABLE, ctrl_init, ctrl_step
from quadturn.controller.variables import DT, MODE_FIXED, MODE_PROPOSED, MODE_VARIABLE

STEP = ctrl_step()
NU = TABLE.size("input")


def _slice(causality, name):
    c, k, n = TABLE.offset(name)
    assert c == causality
    return slice(k, k + n)


def synthetic_inputs(t, radius=1.5, direction=1.0):
    """Trunk moving along a circle of ``radius`` at 0.1 m/s with a small roll oscillation; feet loaded in stance."""
    u = np.zeros(NU)
    w = 0.1 / radius * direction
    yaw = w * t
    u[_slice("input", "pos")] = [radius * math.sin(abs(w) * t), direction * radius * (1 - math.cos(w * t)), 0.38]
    u[_slice("input", "rpy")] = [0.01 * math.sin(2 * math.pi * t), 0.0, math.atan2(math.sin(yaw), math.cos(yaw))]
    u[_slice("input", "q")] = np.tile([0.0, 0.61, -1.22], 4)
    psi = [2 * math.pi * t + th for th in (-math.pi / 2, math.pi / 2, math.pi / 2, -math.pi / 2)]
    u[_slice("input", "f_n")] = [236.0 * max(0.0, -math.cos(a)) for a in psi]  # loaded in stance
    return u


def run(seconds, pvals=None, events=(), inputs=synthetic_inputs):
    """Run ctrl_step; ``events`` are (time, {param: value}). Returns the output matrix (steps x ny)."""
    pv = dict(pvals or {})
    p = params.vector(pv)
    x = np.array(ctrl_init()(p)).ravel()
    pending = sorted(events, key=lambda e: e[0])
    ys = []
    for k in range(int(round(seconds / DT))):
        t = k * DT
        while pending and pending[0][0] <= t + 1e-12:
            pv.update(pending.pop(0)[1])
            p = params.vector(pv)
        x_next, y = STEP(x, inputs(t), p)
        x = np.array(x_next).ravel()
        ys.append(np.array(y).ravel())
    return np.array(ys)


def col(ys, name):
    return ys[:, _slice("output", name)]


@pytest.fixture(scope="module")
def ten_seconds():
    return run(10.0)


def test_outputs_finite_and_torques_saturated(ten_seconds):
    assert np.all(np.isfinite(ten_seconds))
    tau = col(ten_seconds, "tau")
    tmax = np.tile(params.defaults()["tau_max"], 4)
    assert np.all(np.abs(tau) <= tmax + 1e-12)


def test_foot_targets_periodic_in_T_at_constant_r(ten_seconds):
    feet = col(ten_seconds, "foot_ref")
    n = int(round(1.0 / DT))
    a, b = feet[5 * n : 6 * n], feet[6 * n : 7 * n]
    # the admittance and roll terms follow periodic synthetic inputs, so the targets repeat to numerical precision
    np.testing.assert_allclose(a, b, atol=1e-9)


def test_inner_and_outer_legs_differ_as_the_paper_says(ten_seconds):
    feet = col(ten_seconds, "foot_ref")[4000:6000]
    x_span = {leg: np.ptp(feet[:, 3 * j]) for j, leg in enumerate(("LF", "RF", "LH", "RH"))}
    # left turn: left legs inner (shorter stride l_f - lbar), right legs outer (eq. 7); rotation shrinks x span
    alpha, beta = math.atan(0.6 / (3 - 0.35)), math.atan(0.6 / (3 + 0.35))
    lbar = 0.1 * 0.35 / 3
    assert x_span["LF"] == pytest.approx((0.1 - lbar) * math.cos(alpha), rel=1e-3)
    assert x_span["RF"] == pytest.approx((0.1 + lbar) * math.cos(beta), rel=1e-3)
    steer = col(ten_seconds, "steer")[-1]
    np.testing.assert_allclose(steer, [alpha, beta, -alpha, -beta], atol=1e-12)
    assert col(ten_seconds, "stride_delta")[-1, 0] == pytest.approx(lbar, abs=1e-12)
    assert col(ten_seconds, "theta_b")[-1, 0] == pytest.approx(math.atan(0.01 / (9.81 * 1.5)), rel=1e-12)


def test_swing_height_and_stance_depth(ten_seconds):
    z = col(ten_seconds, "foot_ref")[5000:7000, 2]
    delta = col(ten_seconds, "delta")[5000:7000, 0]
    o = col(ten_seconds, "O_geo")[5000:7000, 0]
    base = z - delta - o  # LF: remove the admittance offset and the geometric offset (+ on left legs)
    assert base.min() == pytest.approx(-0.36, abs=1e-9)
    assert base.max() == pytest.approx(-0.36 + 0.08, abs=1e-6)


def _max_jump(ys):
    return np.max(np.abs(np.diff(col(ys, "foot_ref"), axis=0)))


def test_continuous_across_change_of_radius_direction_and_mode(ten_seconds):
    steady = _max_jump(ten_seconds[3000:])
    for ev in ([(3.3, {"radius": 3.0})], [(3.3, {"turn_dir": -1})], [(3.3, {"turn_dir": 0})],
               [(3.3, {"mode": MODE_FIXED})], [(3.3, {"mode": MODE_VARIABLE})]):
        ys = run(5.0, events=ev)
        assert np.all(np.isfinite(ys))
        assert _max_jump(ys[3000:]) < 1.5 * steady, ev


def test_modes_change_stiffness_and_geometric_term():
    for mode in (MODE_FIXED, MODE_VARIABLE, MODE_PROPOSED):
        ys = run(2.0, {"mode": mode})
        k = col(ys, "K_imp")
        o = col(ys, "O_geo")
        if mode == MODE_FIXED:
            assert np.all(k == params.defaults()["imp_K"]) and np.all(o == 0.0)
        else:
            assert np.ptp(k) > 100.0
            assert np.all(o == 0.0) if mode == MODE_VARIABLE else np.ptp(o) > 1e-4


def test_stepwise_compensation_stages():
    ys = run(9.0)  # synthetic trunk on the desired circle: small error -> stage 1
    assert col(ys, "r_est")[-1, 0] == pytest.approx(1.5, rel=1e-9)
    assert col(ys, "comp_stage")[-1, 0] == 1.0
    wide = run(9.0, inputs=lambda t: synthetic_inputs(t, radius=2.0))  # 0.5 m too wide: above the 0.3 m threshold
    assert col(wide, "r_est")[-1, 0] == pytest.approx(2.0, rel=1e-9)
    assert col(wide, "comp_stage")[-1, 0] == 2.0
    m = col(wide, "m_shift")[:, 0]
    # first estimate at the end of period 6: m moves by shift_gain * error (0.5 m), feet to the right (-) for a
    # left turn that is too wide, then holds while the estimate waits for fresh poses
    d = params.defaults()
    assert d["comp_threshold"] < 0.5
    assert m[-1] == pytest.approx(-d["shift_gain"] * 0.5, abs=1e-12) and np.all(np.abs(m) <= d["shift_max"])
    assert np.max(np.abs(np.diff(m))) < 1e-4  # cubic ramp, no jump
    off = run(9.0, {"comp_enable": 0}, inputs=lambda t: synthetic_inputs(t, radius=2.0))
    assert np.all(col(off, "comp_stage") == 0.0) and np.all(col(off, "m_shift") == 0.0)


@pytest.mark.parametrize(
    "name,value,fragment",
    [("period", 0.0, "period"), ("radius", 0.17, "radius"), ("imp_M", 0.0, "imp_M"), ("imp_K", -1.0, "imp_K"),
     ("mode", 3, "mode"), ("mode", 1.5, "mode"), ("stride", float("nan"), "stride"), ("bogus", 1.0, "bogus"),
     ("kp", [1.0, 2.0], "kp"), ("imp_K_min", 50000.0, "imp_K_min")],
)
def test_bad_parameters_raise_naming_the_parameter(name, value, fragment):
    with pytest.raises(ValueError, match=fragment):
        params.vector({name: value})
