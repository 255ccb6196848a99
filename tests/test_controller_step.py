"""ctrl_step run in Python (CasADi evaluation) in open loop with synthetic sensor inputs."""

import functools
import math

import numpy as np
import pytest

from quadturn.controller import params, trajectory
from quadturn.controller.step import TABLE, ctrl_init, ctrl_step
from quadturn.controller.variables import DT, MODE_FIXED, MODE_PROPOSED, MODE_VARIABLE

STEP = ctrl_step()
NU = TABLE.size("input")


def _slice(causality, name):
    c, k, n = TABLE.offset(name)
    assert c == causality
    return slice(k, k + n)


def synthetic_inputs(t, radius=1.5, direction=1.0, speed=0.1):
    """Trunk moving along a circle of ``radius`` at ``speed`` (m/s) with a small roll oscillation; feet loaded in
    stance."""
    u = np.zeros(NU)
    w = speed / radius * direction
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


def _swing_z(ys):
    """LF's target height without its admittance offset and geometric term."""
    return col(ys, "foot_ref")[:, 2] - col(ys, "delta")[:, 0] - col(ys, "O_geo")[:, 0]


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
    base = _swing_z(ten_seconds)[5000:7000]  # LF: the admittance offset and the geometric one (+ on left legs) removed
    assert base.min() == pytest.approx(-0.36, abs=1e-9)
    assert base.max() == pytest.approx(-0.36 + 0.08, abs=1e-6)


def _max_jump(ys):
    return np.max(np.abs(np.diff(col(ys, "foot_ref"), axis=0)))


@pytest.mark.slow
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


def _circle_following_numpy(inputs, seconds, radius, direction, g, thr, shift_gain, shift_max, stride, updates):
    """Independent reference of the stepwise compensation, sampled ``updates`` times per 1 s period (at its end,
    and with 2 also at mid-period): anchor at the first sample of period 2, then the PID on the radial error and
    the heading error of the chord over the last whole period, or of the trunk's yaw against the tangent at its
    position for a sample whose chord is shorter than the stride (the integral then held); stage 1 within
    [-(1/r + thr), thr]. Returns {sample step: (u, stage-2 shift target, radial error)}."""
    n = int(round(1.0 / DT)) // updates
    less = 1.0 / radius + thr
    poses, centre, integral, out, u = [], None, 0.0, {}, 0.0
    first = updates + 1  # the first sample after period 1 (the start-up ramp)
    for j, k in enumerate(range(n - 1, int(round(seconds / DT)), n), start=1):
        u_in = inputs(k * DT)
        p, yaw = u_in[_slice("input", "pos")][:2], u_in[_slice("input", "rpy")][2]
        p_ago, yaw_ago = poses[-updates] if len(poses) >= updates else (np.zeros(2), 0.0)
        poses.append((p, yaw))
        dyaw = math.atan2(math.sin(yaw - yaw_ago), math.cos(yaw - yaw_ago))
        half = abs(dyaw) / 2
        arc = np.linalg.norm(p - p_ago) * (half / math.sin(half) if half > 1e-6 else 1.0)
        if j < first:
            continue
        if j == first:
            centre = p + direction * radius * np.array([-math.sin(yaw), math.cos(yaw)])
            out[k] = (0.0, 0.0, 0.0)
            continue
        d = np.linalg.norm(p - centre) - radius
        if np.linalg.norm(p - p_ago) >= stride:
            mid = 0.5 * (p + p_ago) - centre
            e = math.atan2(p[1] - p_ago[1], p[0] - p_ago[0]) - (math.atan2(mid[1], mid[0]) + direction * math.pi / 2)
            i_max = 0.5 * thr / g**3
            integral = min(max(integral + d * arc / updates, -i_max), i_max)
        else:  # caught: no usable chord direction, the yaw against the tangent where the trunk is
            rel = p - centre
            e = yaw - (math.atan2(rel[1], rel[0]) + direction * math.pi / 2)
        e = direction * math.atan2(math.sin(e), math.cos(e))
        u = 3 * g * g * d - 3 * g * e + g**3 * integral
        u2 = u - min(max(u, -less), thr)
        out[k] = (u, min(max(-direction * shift_gain * u2, -shift_max), shift_max), d)
    return out


def _reference_gains(updates=None):
    """The default (g, comp_threshold, shift_gain, shift_max, stride, comp_updates) for
    :func:`_circle_following_numpy`."""
    d = params.defaults()
    return (d["comp_gain"] / (2 * d["stride"]), d["comp_threshold"], d["shift_gain"], d["shift_max"], d["stride"],
            updates or d["comp_updates"])


def test_loop_samples_once_per_step_by_default():
    assert params.defaults()["comp_updates"] == 2


@pytest.mark.slow
@pytest.mark.parametrize("updates", [1, 2])
def test_stepwise_compensation_stages(updates):
    d = params.defaults()
    gains = _reference_gains(updates)
    interval = 1000 // updates  # steps between samples; the correction's cubic spans one of them
    less = 1 / 1.5 + gains[1]
    on_circle = functools.partial(synthetic_inputs, speed=0.25)
    ys = run(9.0, {"comp_updates": updates}, inputs=on_circle)  # synthetic trunk on the desired circle: stage 1
    assert col(ys, "r_est")[-1, 0] == pytest.approx(1.5, rel=1e-9)
    anchor = 1000 + interval - 1
    assert col(ys, "comp_stage")[-1, 0] == 1.0 and np.all(col(ys, "comp_stage")[:anchor] == 0.0)
    assert col(ys, "comp_stage")[anchor, 0] == 1.0
    assert np.max(np.abs(col(ys, "radial_error"))) < 1e-12 and np.all(col(ys, "m_shift") == 0.0)
    np.testing.assert_allclose(col(ys, "kappa")[3000:, 0], 1 / 1.5, rtol=1e-9)
    for direction in (1, -1):  # the trunk runs a 3 m circle for a desired 1.5 m: too wide, stage 1 then stage 2
        inputs = functools.partial(synthetic_inputs, radius=3.0, direction=direction, speed=0.25)
        wide = run(9.0, {"turn_dir": direction, "comp_updates": updates}, inputs=inputs)
        ref = _circle_following_numpy(inputs, 9.0, 1.5, direction, *gains)
        assert len(ref) == 8 * updates
        kappa, m, stage = col(wide, "kappa")[:, 0], col(wide, "m_shift")[:, 0], col(wide, "comp_stage")[:, 0]
        for k, (u, shift, radial) in ref.items():
            u1 = min(max(u, -less), gains[1])
            if k + interval < len(kappa):  # at the end of its cubic (which starts one step later)
                assert kappa[k + interval] == pytest.approx(direction * (1 / 1.5 + u1), rel=1e-9)
                assert m[k + interval - 1] == pytest.approx(shift, abs=1e-12)
            assert col(wide, "radial_error")[k, 0] == pytest.approx(radial, abs=1e-12)
            assert stage[k] == (2.0 if u > gains[1] or u < -less else 1.0)
        assert 2.0 in stage and m[-1] * direction < 0  # too wide: the feet move away from the turn centre
        assert np.all(np.abs(m) <= d["shift_max"]) and np.max(np.abs(np.diff(m))) < 1e-4 * updates  # cubic ramp
    off = run(9.0, {"comp_enable": 0}, inputs=lambda t: synthetic_inputs(t, radius=3.0, speed=0.25))
    assert np.all(col(off, "comp_stage") == 0.0) and np.all(col(off, "m_shift") == 0.0)
    np.testing.assert_allclose(col(off, "kappa")[2000:, 0], 1 / 1.5, rtol=1e-12)


def test_compensation_steers_by_yaw_through_samples_without_travel():
    """The trunk, on a 3 m circle for a desired 1.5 m, is caught from t = 4 s to 6 s (pose frozen): the samples
    at 5.0, 5.5 and 6.0 s see chords over the last period shorter than l_f, so their heading error is the frozen
    yaw's against the tangent and the integral holds (all three give one correction, not the 4.5 s one); the one
    at 4.5 s (half a period of travel, 0.125 m) and the one at 6.5 s follow the chord."""
    gains = _reference_gains(2)

    def caught(t):
        return synthetic_inputs(4.0 if 4.0 <= t < 6.0 else t, radius=3.0, speed=0.25)

    ys = run(9.0, inputs=caught)
    ref = _circle_following_numpy(caught, 9.0, 1.5, 1.0, *gains)
    kappa = col(ys, "kappa")[:, 0]
    u = {round((k + 1) * DT, 3): v[0] for k, v in ref.items()}  # by sample time
    assert u[4.5] != u[4.0] and u[5.0] != u[4.5] and u[5.5] == u[5.0] and u[6.0] == u[5.0] and u[6.5] != u[5.0]
    for k, (uk, _, _) in ref.items():
        if k + 500 < len(kappa):
            assert kappa[k + 500] == pytest.approx(1 / 1.5 + min(max(uk, -(1 / 1.5 + gains[1])), gains[1]), rel=1e-9)
    np.testing.assert_allclose(kappa[5500:6500], kappa[5499], rtol=0, atol=1e-15)  # one target from 5.0 to 6.5 s


def test_straight_trot_follows_the_line_anchored_at_the_end_of_period_two():
    """turn_dir 0: the line is anchored on the trunk's pose at the end of period 2 (step 1999); a trunk whose path
    runs 0.01 rad left of its yaw of 0.3 rad drifts left of it, d = -s sin(0.01) (+ right), and each sample's
    correction is 3g^2 d - 3g e_psi + g^3 sum d ds with e_psi = +0.01 (+ left) and g = line_gain / (2 l_f),
    steered with the sign of a left turn; ``radial_error`` reports d."""
    d = params.defaults()
    g, thr = d["line_gain"] / (2 * d["stride"]), d["comp_threshold"]
    yaw0, crab, v = 0.3, 0.01, 0.25

    def pos(t):
        return np.array([v * t * math.cos(yaw0 + crab), v * t * math.sin(yaw0 + crab)])

    def crabbing(t):
        u = synthetic_inputs(t)
        u[_slice("input", "pos")] = [*pos(t), 0.38]
        u[_slice("input", "rpy")][2] = yaw0
        return u

    ys = run(9.0, {"turn_dir": 0}, inputs=crabbing)
    stage, kappa, radial = (col(ys, n)[:, 0] for n in ("comp_stage", "kappa", "radial_error"))
    assert np.all(stage[:1999] == 0.0) and np.all(stage[1999:] == 1.0) and np.all(col(ys, "m_shift") == 0.0)
    assert np.all(kappa[:2000] == 0.0) and radial[1999] == 0.0
    a, right = pos(1999 * DT), np.array([math.sin(yaw0), -math.cos(yaw0)])
    integral = 0.0
    for k in range(2499, 9000, 500):
        p1, p0 = pos(k * DT), pos((k - 1000) * DT)
        dk = float(np.dot(p1 - a, right))
        assert dk == pytest.approx(-v * (k - 1999) * DT * math.sin(crab), rel=1e-9)  # left of the line: d < 0
        integral += dk * float(np.linalg.norm(p1 - p0)) / 2
        u = 3 * g * g * dk - 3 * g * crab + g**3 * integral
        assert radial[k] == pytest.approx(dk, abs=1e-12)
        if k + 500 < len(kappa):
            assert kappa[k + 500] == pytest.approx(min(max(u, -thr), thr), rel=1e-9)
    assert kappa[-1] < 0.0  # turns right, back toward the line


def test_crab_correction_steers_every_foot_by_the_integral_of_the_crab_angle_and_only_on_a_line():
    """turn_dir 0 with line_crab 2: the trunk of the test above runs 0.01 rad left of its yaw, so each sample from the
    second after the line's anchor (step 1999) adds 2 x (mean yaw - chord heading) = -0.02 rad to a same-phase
    steering of all four feet, bounded to CRAB_MAX, each step reached by a cubic over one sample interval (500
    steps); the line following itself (kappa) is unchanged. In a turn, line_crab changes no output."""
    from quadturn.controller.step import CRAB_MAX

    yaw0, crab, v = 0.3, 0.01, 0.25

    def crabbing(t):
        u = synthetic_inputs(t)
        u[_slice("input", "pos")] = [v * t * math.cos(yaw0 + crab), v * t * math.sin(yaw0 + crab), 0.38]
        u[_slice("input", "rpy")][2] = yaw0
        return u

    off = run(7.0, {"turn_dir": 0}, inputs=crabbing)
    on = run(7.0, {"turn_dir": 0, "line_crab": 2.0}, inputs=crabbing)
    np.testing.assert_array_equal(col(on, "kappa"), col(off, "kappa"))
    steer = col(on, "steer") - col(off, "steer")
    np.testing.assert_allclose(steer - steer[:, :1], 0.0, atol=1e-15)  # the same angle on every foot
    assert np.all(steer[:2999] == 0.0)  # nothing before the second sample after the anchor
    for n, k in enumerate(range(2999, 7000, 500), start=1):
        assert steer[k + 499 if k + 499 < 7000 else -1, 0] == pytest.approx(max(-0.02 * n, -CRAB_MAX), abs=1e-12)
    assert steer[2999 + 250, 0] == pytest.approx(-0.02 * 0.5, abs=1e-4)  # half-way along the cubic
    turn_off, turn_on = run(4.0), run(4.0, {"line_crab": 2.0})
    np.testing.assert_array_equal(turn_on, turn_off)


@pytest.mark.parametrize(
    "name,value,fragment",
    [("period", 0.0, "period"), ("radius", 0.17, "radius"), ("imp_M", 0.0, "imp_M"), ("imp_K", -1.0, "imp_K"),
     ("mode", 3, "mode"), ("mode", 1.5, "mode"), ("stride", float("nan"), "stride"), ("bogus", 1.0, "bogus"),
     ("kp", [1.0, 2.0], "kp"), ("imp_K_min", 50000.0, "imp_K_min")],
)
def test_bad_parameters_raise_naming_the_parameter(name, value, fragment):
    with pytest.raises(ValueError, match=fragment):
        params.vector({name: value})


def _lf_pushed(duration):
    """synthetic_inputs with a 100 N contact on LF for ``duration`` s from 40 ms after each of its lift-offs (LF
    lifts off at whole seconds), as a foot that meets the side of a box."""

    def inputs(t):
        u = synthetic_inputs(t)
        if 0.04 <= t % 1.0 < 0.04 + duration:
            u[_slice("input", "f_n")][0] = 100.0
        return u

    return inputs


def _lf_chattering(t):
    """synthetic_inputs with LF's contact chattering from 40 ms after each lift-off: 100 N for 10 ms, free for 5 ms,
    as a foot held against a box face (the front feet that trapped r = 8 m on 3 cm seed 4)."""
    u = synthetic_inputs(t)
    k = round((t % 1.0) * 1000.0) - 40
    if 0 <= k < 300 and k % 15 < 10:
        u[_slice("input", "f_n")][0] = 100.0
    return u


def test_stumble_reflex_counts_a_chattering_contact_over_the_early_swing():
    lift = col(run(3.0, {"reflex_lift": 0.04}, inputs=_lf_chattering), "lift")[:, 0]
    n = int(round(1.0 / DT))
    t = np.arange(n) * DT  # LF lifts off at whole seconds: psi = 2 pi t - pi/2
    window = (2 * np.pi * t > trajectory.REFLEX_START) & (t < 0.25)  # REFLEX_START after lift-off to mid-swing
    k = np.round(t * 1000.0).astype(int) - 40
    hit = window & (k >= 0) & (k % 15 < 10)
    first = int(np.argmax(np.cumsum(hit) == 100))  # the 100th obstructed ms: 40 + 9 * 15 + 9 ms after lift-off
    assert first == 184
    for p in (1, 2):  # every period after the start-up one
        swing = lift[p * n : p * n + n // 2]
        assert np.all(swing[:first] == 0.0)
        assert swing[first] == pytest.approx(0.04 * DT / trajectory.REFLEX_RISE, abs=1e-15)
        assert np.all(swing[first + 40 :] == 0.04)  # risen in REFLEX_RISE = 40 ms, held to touchdown
        assert np.all(lift[p * n + n // 2 : (p + 1) * n] == 0.0)


@pytest.mark.slow
def test_stumble_reflex_lifts_an_obstructed_swing_and_lands_where_eq3_says():
    on = {"reflex_lift": 0.04}
    free = run(4.0, on)
    pinned = run(4.0, on, inputs=_lf_pushed(0.3))
    brief = run(4.0, on, inputs=_lf_pushed(0.03))
    # a contact shorter than the 100 ms hold (a trot's brief scuffs on flat ground) lifts nothing: only the
    # admittance (eq. 11) answers it
    np.testing.assert_allclose(_swing_z(brief), _swing_z(free), atol=1e-12)
    assert np.all(col(brief, "lift") == 0.0)
    lift = col(pinned, "lift")[:, 0]
    n = int(round(1.0 / DT))
    assert np.all(lift[:n] == 0.0)  # the start-up period: no reflex
    for k in (1, 2, 3):
        swing = lift[k * n : k * n + n // 2]
        assert swing.max() == 0.04  # reflex_lift, reached once the contact lasted 100 ms
        assert np.all(lift[k * n + n // 2 : (k + 1) * n] == 0.0)  # reset in stance
        assert np.all(col(pinned, "lift")[k * n : (k + 1) * n, 1:] == 0.0)  # the other legs are free
    # the foot target is eq. (3)'s plus the lift, faded from mid-swing to 0 at touchdown
    z, z_free = _swing_z(pinned), _swing_z(free)
    apex = 2 * n + n // 4  # LF's mid-swing
    assert z[apex] - z_free[apex] == pytest.approx(0.04, abs=1e-9)
    s = 0.004  # 1 ms before touchdown: (pi/2 - psi) / (pi/2) with pi/2 - psi = 2 pi DT / T
    assert z[2 * n + n // 2 - 1] - z_free[2 * n + n // 2 - 1] == pytest.approx(0.04 * (3 * s**2 - 2 * s**3), rel=1e-6)
    assert z[2 * n + n // 2] == pytest.approx(z_free[2 * n + n // 2], abs=1e-15)  # touchdown: eq. (3)'s height
    assert params.defaults()["reflex_lift"] == 0.04  # on by default
    off = run(4.0, {"reflex_lift": 0.0}, inputs=_lf_pushed(0.3))
    np.testing.assert_array_equal(col(off, "lift"), 0.0)
    for mode in (MODE_FIXED, MODE_VARIABLE):  # the paper's two control groups keep its feedback: no reflex
        np.testing.assert_array_equal(col(run(4.0, {"mode": mode}, inputs=_lf_pushed(0.3)), "lift"), 0.0)


def test_ellipse_centre_shifts_every_foot_target_by_the_scheduled_c1():
    fixed = run(3.0, {"stride": 0.2, "foot_x_slope": 0.0})
    moved = run(3.0, {"stride": 0.2, "foot_x_slope": 0.3})
    shift = col(moved, "foot_ref") - col(fixed, "foot_ref")
    np.testing.assert_allclose(shift[:, 0::3], 0.3 * (0.2 - 0.1), atol=1e-12)  # x: c1 + R(phi)(x - c1)
    np.testing.assert_allclose(shift[:, 1::3], 0.0, atol=1e-12)
    paper = run(1.0, {"foot_x_slope": 0.3})  # at the paper's stride the slope changes nothing
    np.testing.assert_array_equal(col(paper, "foot_ref"), col(run(1.0), "foot_ref"))


def _pitched(pitch):
    """synthetic_inputs with the trunk held at ``pitch`` (rad)."""
    def inputs(t):
        u = synthetic_inputs(t)
        u[_slice("input", "rpy")][1] = pitch
        return u
    return inputs


def test_pitch_level_integrates_the_pitch_after_the_start_up_and_is_bounded():
    """A trunk held 0.05 rad nose-down: the levelling lift pitch_level / T * integral of the pitch (from the end of
    period 1) lowers the fore feet and raises the hind ones by 0.5 h times it, up to PITCH_LEVEL_MAX = 0.1."""
    from quadturn.controller.step import PITCH_LEVEL_MAX

    off = run(3.0, {"pitch_level": 0.0}, inputs=_pitched(0.05))
    on = run(3.0, {"pitch_level": 2.0}, inputs=_pitched(0.05))
    t = np.arange(len(on)) * DT
    level = np.minimum(2.0 * 0.05 * np.maximum(np.round((t - 1.0) / DT) + 1.0, 0.0) * DT, PITCH_LEVEL_MAX)
    dz = col(on, "foot_ref")[:, 2::3] - col(off, "foot_ref")[:, 2::3]
    h = params.defaults()["body_length"]
    np.testing.assert_allclose(dz, np.outer(0.5 * h * level, [-1.0, -1.0, 1.0, 1.0]), atol=1e-12)
    assert dz[-1, 0] == pytest.approx(-0.5 * h * 0.1, abs=1e-12) and np.all(dz[: int(1.0 / DT) - 1] == 0.0)


def test_load_feed_forward_is_the_legs_jacobian_transpose_times_its_share_of_the_weight():
    """With the PD off (kp = kd = 0) the torques are the feed-forward alone: J(q)^T f per leg, f = -w_i load_ff m g
    R^T e_z, w_i the leg's stance weight over the legs' sum (at least 1); checked against numpy's complex-step
    Jacobian of the leg and the stance weight computed here."""
    from quadturn.controller import kinematics

    pv = {"load_ff": 0.5, "kp": (0.0,) * 3, "kd": (0.0,) * 3}
    ys = run(1.0, pv)
    p = params.defaults()
    a = math.sin(trajectory.STANCE_BLEND)
    q = np.array([0.0, 0.61, -1.22])
    for k in range(0, len(ys), 37):
        u = synthetic_inputs(k * DT)
        roll, pitch = u[_slice("input", "rpy")][:2]
        down = -np.array([-math.sin(pitch), math.sin(roll) * math.cos(pitch), math.cos(roll) * math.cos(pitch)])
        psi = 2 * math.pi * col(ys, "phase")[k, 0] + np.array([-0.5, 0.5, 0.5, -0.5]) * math.pi
        s = np.clip((a - np.cos(psi)) / (2 * a), 0.0, 1.0)
        w = s * s * (3 - 2 * s)
        for j, side in enumerate((1.0, -1.0, 1.0, -1.0)):
            jac = kinematics.leg_jac(q, p["thigh"], p["shank"], p["abd_offset"], side)
            f = 0.5 * p["mass"] * 9.81 * w[j] / max(w.sum(), 1.0) * down
            np.testing.assert_allclose(col(ys, "tau")[k, 3 * j : 3 * j + 3], jac.T @ f, atol=1e-9)
    assert np.all(run(0.3, {"kp": (0.0,) * 3, "kd": (0.0,) * 3})[:, _slice("output", "tau")] == 0.0)
