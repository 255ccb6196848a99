"""Each equation of the paper against values computed by hand or by an independent numpy expression."""

import math

import casadi as ca
import numpy as np
import pytest

from quadturn.controller import compensation, constants, impedance, posture, trajectory, turning

H, B, R = 0.6, 0.35, 1.5


def test_steering_angles_eq4_by_hand():
    alpha, beta = turning.steering_angles(H, B, R)
    assert alpha == pytest.approx(math.atan(0.6 / 2.65), abs=1e-15)
    assert beta == pytest.approx(math.atan(0.6 / 3.35), abs=1e-15)
    assert math.degrees(alpha) == pytest.approx(12.758, abs=1e-3)
    assert math.degrees(beta) == pytest.approx(10.154, abs=1e-3)


def test_leg_steer_opposite_phase_4ws():
    alpha, beta = turning.steering_angles(H, B, R)
    k = 1.0 / R  # left turn: left legs inner
    assert float(turning.leg_steer(k, H, B, fore=1, side=1)) == pytest.approx(alpha, abs=1e-14)  # LF
    assert float(turning.leg_steer(k, H, B, fore=-1, side=1)) == pytest.approx(-alpha, abs=1e-14)  # LH
    assert float(turning.leg_steer(k, H, B, fore=1, side=-1)) == pytest.approx(beta, abs=1e-14)  # RF
    assert float(turning.leg_steer(k, H, B, fore=-1, side=-1)) == pytest.approx(-beta, abs=1e-14)  # RH
    # right turn mirrors: right legs inner, fore legs rotate clockwise
    assert float(turning.leg_steer(-k, H, B, fore=1, side=-1)) == pytest.approx(-alpha, abs=1e-14)
    assert float(turning.leg_steer(0.0, H, B, fore=1, side=1)) == 0.0


def test_rotation_eq4_keeps_z_and_norm():
    x, y, z = turning.rotate_z(0.3, 0.05, 0.0, -0.36)
    assert (x, y) == pytest.approx((0.05 * math.cos(0.3), 0.05 * math.sin(0.3)), abs=1e-15)
    assert z == -0.36


def test_differential_stride_eqs5_to_7():
    lf, v = 0.1, 0.1  # stride per period T = 1 s
    v_o = v * B / (2 * R)  # eq. 6
    w = v / R
    assert (v + v_o) / (R + B / 2) == pytest.approx(w) and (v - v_o) / (R - B / 2) == pytest.approx(w)  # eq. 5
    k = 1 / R
    assert float(turning.leg_stride(lf, k, B, side=-1)) == pytest.approx(lf + v_o * 1.0, abs=1e-15)  # outer
    assert float(turning.leg_stride(lf, k, B, side=1)) == pytest.approx(lf - v_o * 1.0, abs=1e-15)  # inner
    assert float(turning.stride_change(lf, -k, B)) == pytest.approx(0.1 * 0.35 / 3.0, abs=1e-15)


def test_bank_angle_eq10():
    assert float(turning.bank_angle(0.1, 1.0, 1 / 1.5)) == pytest.approx(math.atan(0.01 / (9.81 * 1.5)), rel=1e-14)
    assert float(turning.bank_angle(0.2, 0.5, -1 / 0.75)) == pytest.approx(-math.atan(0.16 / (9.81 * 0.75)))


def test_arc_radius_from_path_length_and_heading_change():
    r, dpsi = 1.5, 0.4  # four periods on a circle
    chord = 2 * r * math.sin(dpsi / 2)
    arc = float(turning.arc_length(chord, dpsi))
    assert arc == pytest.approx(r * dpsi, rel=1e-14)
    assert float(turning.arc_length(0.3, 0.0)) == 0.3
    assert float(turning.arc_radius(4 * arc, 4 * dpsi, 1.0)) == pytest.approx(r, rel=1e-14)
    assert float(turning.arc_radius(1.0, -0.5, -1.0)) == pytest.approx(2.0)  # right turn
    assert float(turning.arc_radius(1.0, -0.5, 1.0)) == 1e4  # curving the wrong way
    assert float(turning.wrap_angle(3 * math.pi / 2)) == pytest.approx(-math.pi / 2)


def test_circle_following_of_the_stepwise_compensation_figs15_16():
    cx, cy = compensation.circle_centre(1.0, 2.0, math.pi / 2, 1.5, 1.0)  # heading +y, left turn: centre at -x
    assert (float(cx), float(cy)) == pytest.approx((-0.5, 2.0), abs=1e-15)
    cx, cy = compensation.circle_centre(1.0, 2.0, 0.0, 1.5, -1.0)  # heading +x, right turn: centre at -y
    assert (float(cx), float(cy)) == pytest.approx((1.0, 0.5), abs=1e-15)
    a0, a1 = 0.1, 0.3  # a chord of the unit circle about the origin, counter-clockwise: no error
    d, e = compensation.circle_errors(math.cos(a0), math.sin(a0), math.cos(a1), math.sin(a1), 0.0, 0.0, 1.0, 1.0)
    assert (float(d), float(e)) == pytest.approx((0.0, 0.0), abs=1e-15)
    d, e = compensation.circle_errors(1.0, 0.0, 1.1, 0.1, 0.0, 0.0, 1.0, 1.0)  # heading 45 deg: outward
    assert float(d) == pytest.approx(math.hypot(1.1, 0.1) - 1.0, abs=1e-15)
    assert float(e) == pytest.approx(math.pi / 4 - (math.atan2(0.05, 1.05) + math.pi / 2), abs=1e-14)
    d, e = compensation.circle_errors(1.0, 0.0, 1.0, -0.2, 0.0, 0.0, 1.0, -1.0)  # clockwise along x = 1: outward
    assert float(d) == pytest.approx(math.hypot(1.0, 0.2) - 1.0, abs=1e-15)
    assert float(e) == pytest.approx(-(-math.pi / 2 - (math.atan2(-0.1, 1.0) - math.pi / 2)), abs=1e-14)
    # a caught trunk's heading error, by its yaw: at (1, 0) on the unit circle the counter-clockwise tangent is +y
    assert float(compensation.yaw_error(1.0, 0.0, math.pi / 2, 0.0, 0.0, 1.0)) == pytest.approx(0.0, abs=1e-15)
    assert float(compensation.yaw_error(1.0, 0.0, math.pi / 2 + 0.2, 0.0, 0.0, 1.0)) == pytest.approx(0.2, abs=1e-15)
    assert float(compensation.yaw_error(1.0, 0.0, -math.pi / 2 + 0.2, 0.0, 0.0, -1.0)) == pytest.approx(-0.2, abs=1e-15)
    # at (0, 1) the tangent is pi: a yaw of -3 rad is 2 pi - 3 - pi = 0.1416 rad into the circle, wrapped
    assert float(compensation.yaw_error(0.0, 1.0, -3.0, 0.0, 0.0, 1.0)) == pytest.approx(math.pi - 3.0, abs=1e-14)
    assert float(compensation.correction(0.1, 0.05, 0.2, 0.5)) == pytest.approx(0.075 - 0.075 + 0.025, abs=1e-15)
    g = 0.7  # the gains put the three poles of the linearised loop (d3 + 3g d2 + 3g^2 d1 + g^3 d = 0) at -g
    np.testing.assert_allclose(np.roots([1.0, 3 * g, 3 * g * g, g**3]).real, -g, atol=1e-4)
    less, more = compensation.stage_bounds(0.3, 1.0 / 1.5)  # r = 1.5 m: the path curvature within [-0.3, 0.667 + 0.3]
    assert (float(less), float(more)) == pytest.approx((0.3 + 1.0 / 1.5, 0.3), abs=1e-15)
    u1, u2 = compensation.stage_split(0.5, 0.9, 0.4)
    assert (float(u1), float(u2)) == pytest.approx((0.4, 0.1), abs=1e-15)
    u1, u2 = compensation.stage_split(-1.0, 0.9, 0.4)
    assert (float(u1), float(u2)) == pytest.approx((-0.9, -0.1), abs=1e-15)
    u1, u2 = compensation.stage_split(-0.5, 0.9, 0.4)
    assert (float(u1), float(u2)) == (-0.5, 0.0)
    assert float(compensation.lateral_shift(0.1, 1.0, 0.05, 0.03)) == pytest.approx(-0.005, abs=1e-16)
    assert float(compensation.lateral_shift(0.1, -1.0, 0.05, 0.03)) == pytest.approx(0.005, abs=1e-16)
    assert float(compensation.lateral_shift(10.0, 1.0, 0.05, 0.03)) == -0.03


def _tustin_numpy(f, m, k, dt, n):
    bb = 2 * np.sqrt(m * k)
    a = np.array([[0.0, 1.0], [-k / m, -bb / m]])
    i2 = np.eye(2)
    lhs, rhs = i2 - a * dt / 2, i2 + a * dt / 2
    x, out = np.zeros(2), []
    for _ in range(n):
        x = np.linalg.solve(lhs, rhs @ x + np.array([0.0, dt / m]) * f)
        out.append(x.copy())
    return np.array(out)


def test_admittance_eq11_matches_numpy_and_continuous_solution():
    m, k, f, dt, n = 1.0, 8000.0, 100.0, 0.001, 400
    b = float(impedance.critical_damping(m, k))
    assert b == pytest.approx(2 * math.sqrt(8000.0))
    d, dd, hist = 0.0, 0.0, []
    for _ in range(n):
        d, dd = impedance.admittance_step(d, dd, f, m, k, b, dt)
        hist.append(d)
    ref = _tustin_numpy(f, m, k, dt, n)[:, 0]
    np.testing.assert_allclose(hist, ref, rtol=0, atol=1e-15)
    # critically damped step response: delta(t) = f/K (1 - (1 + w t) e^{-w t}), no overshoot
    wn = math.sqrt(k / m)
    t = dt * np.arange(1, n + 1)
    exact = f / k * (1 - (1 + wn * t) * np.exp(-wn * t))
    assert np.max(np.abs(np.array(hist) - exact)) < 2e-3 * f / k
    assert max(hist) <= f / k * (1 + 1e-9)
    assert hist[-1] == pytest.approx(f / k, rel=1e-4)


def test_variable_stiffness_eq13():
    kw = dict(stiffness=8000.0, vsz=60000.0, isz=500.0, roll=0.02, roll_ref=-0.005, k_min=1000.0, k_max=40000.0)
    left = float(impedance.variable_stiffness(side=1, **kw))
    right = float(impedance.variable_stiffness(side=-1, **kw))
    assert left == pytest.approx(8000 - (60000 * 0.025 + 500))
    assert right == pytest.approx(8000 + (60000 * 0.025 + 500))
    kw["roll"] = 1.0
    assert float(impedance.variable_stiffness(side=1, **kw)) == 1000.0
    assert float(impedance.variable_stiffness(side=-1, **kw)) == 40000.0


def test_geometric_offset_eq12_and_interpolation():
    assert float(posture.geometric_offset(B, 0.05, 0.01)) == pytest.approx(0.175 * math.sin(0.04), rel=1e-15)
    ts = 0.02
    vals = [float(posture.interpolate_samples(1.0, 2.0, e, ts)) for e in (0.0, 0.01, 0.02)]
    assert vals == pytest.approx([1.0, 1.5, 2.0])
    eps = 1e-7  # zero slope at both samples: C1 across sample instants
    assert (float(posture.interpolate_samples(1.0, 2.0, eps, ts)) - 1.0) / eps < 1e-3
    assert (2.0 - float(posture.interpolate_samples(1.0, 2.0, ts - eps, ts))) / eps < 1e-3


def _z(psi, hf=0.08, c3=-0.36):
    return float(trajectory.foot_trajectory(psi, 0.1, hf, 0.0, 0.0, c3)[2])


def test_half_ellipse_eqs1_to_3_shape():
    c3, hf = -0.36, 0.08
    assert _z(0.0) == pytest.approx(c3 + hf, abs=1e-15)  # swing apex: h_f is the maximum foot height
    for psi in np.linspace(0.5 * math.pi + 0.07, 1.5 * math.pi - 0.07, 25):  # stance: flat at c3
        assert _z(psi) == pytest.approx(c3, abs=1e-15)
    for psi in np.linspace(-1.4, 1.4, 25):  # swing away from the cubic pieces: the upper half-ellipse
        assert _z(psi) == pytest.approx(c3 + hf * math.cos(psi), abs=1e-15)
    zs = np.array([_z(p) for p in np.linspace(0, 2 * math.pi, 2001)])
    assert zs.min() >= c3 - 1e-15 and zs.max() <= c3 + hf + 1e-15
    x = float(trajectory.foot_trajectory(0.5 * math.pi, 0.1, hf, 0.02, 0.0, c3)[0])
    assert x == pytest.approx(0.05 + 0.02)  # eq. 1 with c1


def test_half_ellipse_is_c1_at_liftoff_and_touchdown():
    psi = ca.SX.sym("psi")
    z = trajectory.foot_trajectory(psi, 0.1, 0.08, 0.0, 0.0, -0.36)[2]
    dz = ca.Function("dz", [psi], [ca.jacobian(z, psi)])
    for knot in (0.5 * math.pi, -0.5 * math.pi):
        for edge in (knot - trajectory.BLEND, knot + trajectory.BLEND):
            left, right = float(dz(edge - 1e-9)), float(dz(edge + 1e-9))
            assert abs(left - right) < 1e-6, (edge, left, right)
    # the plain half-ellipse would jump in slope by h_f at touch-down; ours does not
    grid = np.linspace(-math.pi, math.pi, 20001)
    slope = np.diff([_z(g) for g in grid]) / np.diff(grid)
    assert np.max(np.abs(np.diff(slope))) < 0.01


def test_trot_phasing_diagonal_pairs_antiphase():
    th = trajectory.TROT_PHASE
    assert th["LF"] == th["RH"] and th["RF"] == th["LH"]
    assert abs(th["LF"] - th["RF"]) == pytest.approx(math.pi)


def test_stumble_reflex_detection_window_by_hand():
    lift_off = -0.5 * math.pi
    obstructed = lambda psi, f: bool(trajectory.obstructed(psi, f, 20.0))  # noqa: E731
    assert not obstructed(lift_off + 0.1, 100.0)  # still unloading after lift-off
    assert obstructed(lift_off + 0.3, 100.0) and obstructed(-0.1, 21.0)
    assert not obstructed(lift_off + 0.3, 19.0)  # below the force threshold
    assert not obstructed(0.1, 100.0)  # past mid-swing: an early touchdown, not an obstruction
    assert not obstructed(math.pi, 500.0) and not obstructed(-0.75 * math.pi, 500.0)  # stance
    assert obstructed(2 * math.pi + lift_off + 0.3, 100.0)  # the phase is wrapped
    fade = lambda psi: float(trajectory.lift_fade(psi))  # noqa: E731
    assert fade(lift_off + 0.01) == 1.0 and fade(0.0) == 1.0
    assert fade(0.25 * math.pi) == pytest.approx(0.5, abs=1e-15)  # smoothstep(1/2)
    assert fade(0.5 * math.pi - 1e-9) == pytest.approx(0.0, abs=1e-8) and fade(math.pi) == 0.0


def test_stumble_reflex_counts_rises_and_resets_by_hand():
    dt, lift_max, psi = 1e-3, 0.04, -0.5 * math.pi + 0.3
    hold = round(trajectory.REFLEX_HOLD / dt)
    assert hold == 100

    def step(lift, blocked, f, phase=psi, active=True):
        out = trajectory.reflex_lift(lift, blocked, phase, f, 20.0, lift_max, dt, active)
        return float(out[0]), float(out[1])

    lift, blocked = 0.0, 0.0
    for k in range(hold - 1):  # 99 ms of obstruction, every third sample free (a chattering contact): no lift
        lift, blocked = step(lift, blocked, 100.0)
        if k % 2 == 1:
            lift, blocked = step(lift, blocked, 0.0)
    assert lift == 0.0 and blocked == pytest.approx(0.099, abs=1e-12)  # the free samples did not restart it
    lift, blocked = step(lift, blocked, 100.0)  # the 100th obstructed sample: rises by lift_max dt / REFLEX_RISE
    assert lift == pytest.approx(lift_max * dt / trajectory.REFLEX_RISE, abs=1e-15)
    assert blocked == pytest.approx(0.1, abs=1e-12)
    lift, blocked = step(lift, blocked, 0.0)  # once past the hold it keeps rising while the foot is free
    assert lift == pytest.approx(2 * lift_max * dt / trajectory.REFLEX_RISE, abs=1e-15)
    for _ in range(60):
        lift, blocked = step(lift, blocked, 100.0)
    assert lift == lift_max  # capped
    lift, blocked = step(lift, blocked, 0.0, phase=0.3)  # past mid-swing: nothing counts, the lift is held
    assert lift == lift_max and blocked == pytest.approx(0.16, abs=1e-12)
    assert step(lift, blocked, 0.0, phase=math.pi) == (0.0, 0.0)  # reset in stance
    assert step(0.0, 0.0, 100.0, active=False) == (0.0, 0.0)  # nothing counts during the start-up ramp


def test_ellipse_centre_moves_with_the_stride_by_hand():
    assert constants.ellipse_centre(-0.0364, 0.164, 0.1) == -0.0364  # the paper's stride: foot_x as it is
    assert float(constants.ellipse_centre(-0.0364, 0.164, 0.2)) == pytest.approx(-0.0364 + 0.0164, abs=1e-15)
    assert float(constants.ellipse_centre(-0.0364, 0.164, 0.05)) == pytest.approx(-0.0364 - 0.0082, abs=1e-15)


def test_line_errors_by_hand():
    """The straight trot's line (a left-turn circle of infinite radius): d = + to the right of the line, e_psi = +
    pointing left, for a line through (1, 2) heading 30 deg."""
    yaw = math.radians(30.0)
    ax, ay = 1.0, 2.0
    left = np.array([-math.sin(yaw), math.cos(yaw)])
    along = np.array([math.cos(yaw), math.sin(yaw)])
    for offset in (0.1, -0.1):  # a chord parallel to the line, offset to its left (+) or right (-)
        p0 = np.array([ax, ay]) + offset * left + 0.3 * along
        p1 = p0 + 0.2 * along
        d, e = compensation.line_errors(*p0, *p1, ax, ay, yaw)
        assert (float(d), float(e)) == pytest.approx((-offset, 0.0), abs=1e-14)
    for tilt in (10.0, -10.0):  # a chord from the anchor at tilt deg to the line: e_psi = tilt, d by numpy
        heading = yaw + math.radians(tilt)
        p1 = np.array([ax, ay]) + 0.5 * np.array([math.cos(heading), math.sin(heading)])
        d, e = compensation.line_errors(ax, ay, *p1, ax, ay, yaw)
        assert float(e) == pytest.approx(math.radians(tilt), abs=1e-14)
        assert float(d) == pytest.approx(-float(np.dot(p1 - [ax, ay], left)), abs=1e-14)
        assert float(d) == pytest.approx(-0.5 * math.sin(math.radians(tilt)), abs=1e-14)
    # the heading error wraps: a chord heading 175 deg against a line heading -175 deg points 10 deg right
    d, e = compensation.line_errors(0.0, 0.0, -1.0, math.tan(math.radians(5.0)), 0.0, 0.0, math.radians(-175.0))
    assert float(e) == pytest.approx(math.radians(-10.0), abs=1e-13)
    assert float(compensation.line_yaw_error(math.radians(179.0), math.radians(-179.0))) == pytest.approx(
        math.radians(-2.0), abs=1e-13)
    # it is the limit of the left circle tangent to the line at the anchor: at r = 1e4 m the errors agree
    cx, cy = compensation.circle_centre(ax, ay, yaw, 1e4, 1.0)
    p0 = np.array([ax, ay]) + 0.05 * left + 0.3 * along
    p1 = p0 + 0.2 * np.array([math.cos(yaw + 0.02), math.sin(yaw + 0.02)])
    dc, ec = compensation.circle_errors(*p0, *p1, cx, cy, 1e4, 1.0)
    dl, el = compensation.line_errors(*p0, *p1, ax, ay, yaw)
    assert (float(dl), float(el)) == pytest.approx((float(dc), float(ec)), abs=1e-4)
