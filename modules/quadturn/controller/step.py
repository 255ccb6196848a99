"""The whole controller as one discrete-time step, ``ctrl_step(x, u, p) -> (x_next, y)`` at DT = 1 ms.

Composes the trajectory (eqs. 1-3, 7, 14), 4WS steering (eq. 4), differential stride (eqs. 5-7), banked roll
(eq. 10), admittance / variable impedance (eqs. 11, 13), geometric roll compensation (eq. 12), the stepwise
turning-error compensation (Figs. 15-16) and the leg inverse kinematics, then a saturated joint PD (with two
balance terms added to the paper, off by default: a pitch integral, ``pitch_level``, and a stance-leg load
feed-forward, ``load_ff``). Every branch,
the controller mode included, is a ``casadi.if_else`` so the generated C holds the whole controller.

Choices the paper leaves open, each documented where it is made:
- a start-up ramp: stride and foot height rise from 0 by a cubic over the first step period (its argument is the
  period count plus the phase, so no clock is kept);
- turning is a curvature kappa = dir / r, changed by a cubic ramp over ``ramp_time`` (eq. 7's l̄_f(t)), plus the
  stage-1 correction, changed by a cubic over one sample interval of the loop; steering, stride change and bank
  all follow kappa, so a change of r or direction during a run is continuous;
- a mode change fades the geometric term in or out linearly over ``ramp_time``;
- the turning error is measured against the desired circle (:mod:`quadturn.controller.compensation`), anchored
  on the trunk's pose at the first sample of period 2 (period 1 is the start-up ramp) and again whenever r or the
  direction changes; a straight trot (turn_dir 0, added to the paper) follows a line anchored at the end of period
  2, as a left-turn circle of infinite radius (kappa_d = 0, steering sign +1, pole line_gain; ``radial_error`` is
  then its lateral offset); it is updated at the end of each step (``comp_updates`` = 2: phases 0.5 and 1 of the
  period; 1: once per period) from the ``pos`` and ``rpy`` inputs, each sample's chord spanning the last whole
  period so the in-step sway cancels; a crab correction (added to the paper, a line only; off with line_crab = 0)
  steers every foot the same way by the integral of the crab angle, the trunk's one-period mean yaw minus its
  chord's heading, so the chord the loop holds on the line runs along the trunk;
- stage 1 adds the correction to the curvature of eqs. (4)-(7), up to comp_threshold (1/m) tighter and down to
  a path curvature of -comp_threshold (turning out of the circle); stage 2 turns the excess into the lateral
  shift m̄ of eq. (14), reached by a cubic over one sample interval and bounded by shift_max (the leg workspace); the
  integral term is clipped to half the tightening bound (anti-windup); a sample whose chord is shorter than l_f
  (the trunk caught on a bump) takes its heading error from the trunk yaw and holds the integral. The paper sizes m̄ as
  r_a - r_d; in DART a held lateral shift acts on the path's curvature, strongly and one-sidedly (with a 3 cm shift
  at r = 3 m the trunk ran straight when the feet moved toward the turn centre), so m̄ is sized from the excess
  curvature correction by a small shift_gain;
- ``r_est`` reports the path length over the heading change of the last four periods (display only, Fig. 15's
  r_a; :func:`quadturn.controller.turning.arc_radius`);
- c1 of eq. (1) moves forward with the stride from its value at the paper's l_f = 0.1 m
  (:func:`quadturn.controller.constants.ellipse_centre`);
- a stumble reflex (not in the paper; the proposed mode only, so the fixed and variable impedance modes keep the
  paper's feedback; off with reflex_lift = 0): a foot that meets a contact force for 100 ms of its early swing
  (the side of a box; the count goes on through gaps) is lifted up to reflex_lift higher for the rest of that swing
  (:func:`quadturn.controller.trajectory.reflex_lift`), faded out before touchdown. Without it a swinging foot that
  starts against a box face stays pinned there by the face's friction: the trunk pivots on it or pitches over;
- the PD's velocity target is the backward difference of q_ref.
"""

from __future__ import annotations

import math
from functools import cache

import casadi as ca

from quadturn.controller import compensation, constants, impedance, kinematics, posture, trajectory, turning
from quadturn.controller.variables import (
    DT,
    INPUTS,
    MODE_PROPOSED,
    MODE_VARIABLE,
    OUTPUTS,
    PARAMETERS,
    ROLL_SAMPLE,
    parameters,
)
from quadturn.robot import FORE, LEGS, SIDE
from quadturn.varspec import VariableTable

ROLL_TICKS = round(ROLL_SAMPLE / DT)
PITCH_LEVEL_MAX = 0.1
"""Bound of the trunk-levelling term pitch_level / T * integral of the pitch (rad, as the pitch term's sin(pitch))."""
CRAB_MAX = 0.1
"""Bound of the straight trot's crab correction, the same-phase steering of every foot (rad)."""
POSE_HISTORY = 4
"""Step periods in the window of the displayed radius estimate r_est (per-period arc and heading change kept)."""
COMP_START = 1
"""Completed step periods before the first heading-error update (period 1 is the start-up ramp)."""

STATE = (
    ("tick", 1, 0.0),
    ("k_from", 1, 0.0),
    ("k_to", 1, 0.0),
    ("k_s", 1, 1.0),
    ("c_from", 1, 0.0),
    ("c_to", 1, 0.0),
    ("c_s", 1, 1.0),
    ("delta", 4, 0.0),
    ("ddelta", 4, 0.0),
    ("o_prev", 1, 0.0),
    ("o_cur", 1, 0.0),
    ("o_ticks", 1, ROLL_TICKS - 1),
    ("geo_w", 1, None),
    ("p_prev", 2, 0.0),
    ("yaw_prev", 1, 0.0),
    ("p_prev2", 2, 0.0),
    ("yaw_prev2", 1, 0.0),
    ("arc_hist", POSE_HISTORY, 0.0),
    ("dyaw_hist", POSE_HISTORY, 0.0),
    ("centre", 2, 0.0),
    ("k_anchor", 1, 0.0),
    ("line", 3, 0.0),
    ("line_set", 1, 0.0),
    ("integral", 1, 0.0),
    ("u_corr", 1, 0.0),
    ("m_from", 1, 0.0),
    ("m_to", 1, 0.0),
    ("m_s", 1, 1.0),
    ("periods", 1, 0.0),
    ("lift", 4, 0.0),
    ("blocked", 4, 0.0),
    ("qref_prev", 12, 0.0),
    ("pitch_int", 1, 0.0),
    ("yaw_acc", 1, 0.0),
    ("yaw_acc_prev", 1, 0.0),
    ("crab_n", 1, 0.0),
    ("crab", 1, 0.0),
    ("r_from", 1, 0.0),
    ("r_to", 1, 0.0),
    ("r_s", 1, 1.0),
)
"""Internal state x: (name, size, initial value); geo_w starts at 1 in the proposed mode and 0 otherwise."""

N_STATE = sum(n for _, n, _ in STATE)
TABLE = VariableTable(INPUTS + PARAMETERS + OUTPUTS, n_state=N_STATE)
"""The default robot's table; :func:`table` gives any robot's (same layout, its own start values)."""
KNEES_BACK = (-1.0,) * 4


def table(robot=None) -> VariableTable:
    """The variables table with ``robot``'s parameter defaults (:func:`quadturn.controller.variables.parameters`)."""
    if robot is None:
        return TABLE
    return VariableTable(INPUTS + parameters(robot) + OUTPUTS, n_state=N_STATE)


def _split(vec, layout):
    out, k = {}, 0
    for name, n, *_ in layout:
        out[name] = vec[k] if n == 1 else vec[k : k + n]
        k += n
    return out


def _sym_layout(variables):
    return [(v.name, v.size) for v in variables]


@cache
def ctrl_init() -> ca.Function:
    """``ctrl_init(p) -> x0``: the initial internal state for parameters p."""
    p = ca.SX.sym("p", TABLE.size("parameter"))
    par = _split(p, _sym_layout(PARAMETERS))
    parts = []
    for name, n, value in STATE:
        if name == "geo_w":
            parts.append(ca.if_else(par["mode"] == MODE_PROPOSED, 1.0, 0.0))
        else:
            parts.append(ca.DM.ones(n) * value)
    return ca.Function("ctrl_init", [p], [ca.vertcat(*parts)], ["p"], ["x0"])


def _ramp(start, target, s):
    return start + (target - start) * trajectory.smoothstep(s)


def _retarget(s, nx, name, target, rate, allowed=None):
    """A value that moves to ``target`` by a cubic, ``rate`` of the way per step, restarting from where it is when
    the target changes (only while ``allowed``, if given); its state is ``<name>_from``, ``_to`` and ``_s``.
    Writes the next state into ``nx`` and returns the value."""
    start, end, progress = s[f"{name}_from"], s[f"{name}_to"], s[f"{name}_s"]
    go = ca.fabs(target - end) > 1e-12
    if allowed is not None:
        go = ca.logic_and(allowed, go)
    nx[f"{name}_from"] = ca.if_else(go, _ramp(start, end, progress), start)
    nx[f"{name}_to"] = ca.if_else(go, target, end)
    nx[f"{name}_s"] = ca.fmin(ca.if_else(go, 0.0, progress) + rate, 1.0)
    return _ramp(nx[f"{name}_from"], nx[f"{name}_to"], nx[f"{name}_s"])


@cache
def ctrl_step(knees: tuple[float, ...] = KNEES_BACK, hip_drop: float = 0.0) -> ca.Function:
    """``ctrl_step(x, u, p) -> (x_next, y)``; layouts from :data:`STATE` and :data:`TABLE`; ``knees``: the knee
    direction of each leg (:data:`quadturn.robot.LEGS` order, -1 backward, +1 forward), and ``hip_drop``: the
    hip-pitch joints' depth below the abduction axes (m, :attr:`quadturn.robot.RobotDescription.hip_drop`), part
    of the robot's structure, so fixed in the generated code (a drop of 0 adds no term)."""
    x = ca.SX.sym("x", N_STATE)
    u = ca.SX.sym("u", TABLE.size("input"))
    p = ca.SX.sym("p", TABLE.size("parameter"))
    s = _split(x, STATE)
    i = _split(u, _sym_layout(INPUTS))
    P = _split(p, _sym_layout(PARAMETERS))
    nx = {}

    h, b, d = P["body_length"], P["body_width"], P["abd_offset"]
    period, mode = P["period"], P["mode"]
    roll, pitch, yaw = i["rpy"][0], i["rpy"][1], i["rpy"][2]
    enable = ca.if_else(P["comp_enable"] > 0.5, 1.0, 0.0)
    direction = ca.if_else(P["turn_dir"] > 0.5, 1.0, ca.if_else(P["turn_dir"] < -0.5, -1.0, 0.0))

    # Stepwise compensation (Figs. 15-16): the curvature correction, updated once per step below, split into the
    # stage-1 part u1 (stride and steering) and the stage-2 excess u2 (lateral shift).
    # A straight trot (direction 0) follows a line as the limit of a left-turn circle: kappa_d = 0 in the bounds and
    # a steering sign of +1 (quadturn.controller.compensation.line_errors).
    kappa_d = 1.0 / P["radius"]
    straight = ca.fabs(direction) < 0.5
    comp_on = enable > 0.5
    steer_sign = ca.if_else(straight, 1.0, direction)
    less, more = compensation.stage_bounds(P["comp_threshold"], ca.if_else(straight, 0.0, kappa_d))
    u1, _ = compensation.stage_split(s["u_corr"], less, more)

    # Curvature (eq. 7's l̄_f(t) and eq. 4's rotation follow it): the commanded dir / r by a cubic over ramp_time,
    # plus the stage-1 correction by a cubic over one sample interval of the loop (T / comp_updates).
    k_max = 1.0 / (0.55 * b)
    twice = P["comp_updates"] > 1.5
    updates = ca.if_else(twice, 2.0, 1.0)
    k_user = _retarget(s, nx, "k", direction * ca.fmin(kappa_d, k_max), DT / P["ramp_time"])
    k_corr = _retarget(s, nx, "c", enable * u1, DT * updates / period)
    kappa = ca.fmin(ca.fmax(k_user + steer_sign * k_corr, -k_max), k_max)

    # Gait clock, phase and start-up amplitude. The phase counts whole samples (N = round(T / DT) per period), so
    # the gait is exactly periodic in floating point.
    n_period = ca.fmax(ca.floor(period / DT + 0.5), 1.0)
    phase = s["tick"] / n_period
    amp = trajectory.smoothstep(s["periods"] + phase)
    wrap = s["tick"] + 1.0 >= n_period
    nx["tick"] = ca.if_else(wrap, 0.0, s["tick"] + 1.0)

    # Banked roll (eq. 10) as the roll reference: leaning into the turn is a negative roll for a left turn.
    theta_b = turning.bank_angle(P["stride"], period, kappa)
    roll_ref = -theta_b

    # Geometric roll compensation (eq. 12) on 20 ms samples, cubic-interpolated (Fig. 11), faded by mode.
    sample = s["o_ticks"] + 1.0 >= ROLL_TICKS
    nx["o_prev"] = ca.if_else(sample, s["o_cur"], s["o_prev"])
    nx["o_cur"] = ca.if_else(sample, posture.geometric_offset(b, roll, roll_ref), s["o_cur"])
    nx["o_ticks"] = ca.if_else(sample, 0.0, s["o_ticks"] + 1.0)
    o_interp = posture.interpolate_samples(nx["o_prev"], nx["o_cur"], nx["o_ticks"] * DT, ROLL_SAMPLE)
    w_target = ca.if_else(mode == MODE_PROPOSED, 1.0, 0.0)
    rate = DT / P["ramp_time"]
    nx["geo_w"] = ca.fmin(ca.fmax(w_target, s["geo_w"] - rate), s["geo_w"] + rate)
    o_geo = P["geo_gain"] * nx["geo_w"] * o_interp

    # Stepwise turning-error compensation (Figs. 15-16): once per step, the trunk's radial and heading errors
    # against the desired circle (anchored after the start-up and whenever r or the direction changes) update the
    # correction; the shift of eq. (14) takes its stage-2 excess, by a cubic over one sample interval.
    # Samples of the loop: at the end of each period, and with comp_updates = 2 also at mid-period (the pair
    # switch). Each sample's chord spans the last whole period (from the pose one or two samples back), so the
    # in-step sway cancels in its direction either way.
    n_half = ca.floor(0.5 * n_period)
    sampled = ca.logic_or(wrap, ca.logic_and(twice, s["tick"] + 1.0 == n_half))
    p_ago = ca.if_else(twice, s["p_prev2"], s["p_prev"])
    yaw_ago = ca.if_else(twice, s["yaw_prev2"], s["yaw_prev"])
    dyaw = turning.wrap_angle(yaw - yaw_ago)
    chord = ca.sqrt((i["pos"][0] - p_ago[0]) ** 2 + (i["pos"][1] - p_ago[1]) ** 2)
    arc = turning.arc_length(chord, dyaw)
    nx["p_prev"] = ca.if_else(sampled, i["pos"][:2], s["p_prev"])
    nx["yaw_prev"] = ca.if_else(sampled, yaw, s["yaw_prev"])
    nx["p_prev2"] = ca.if_else(sampled, s["p_prev"], s["p_prev2"])
    nx["yaw_prev2"] = ca.if_else(sampled, s["yaw_prev"], s["yaw_prev2"])
    nx["arc_hist"] = ca.if_else(wrap, ca.vertcat(arc, s["arc_hist"][: POSE_HISTORY - 1]), s["arc_hist"])
    nx["dyaw_hist"] = ca.if_else(wrap, ca.vertcat(dyaw, s["dyaw_hist"][: POSE_HISTORY - 1]), s["dyaw_hist"])
    nx["periods"] = s["periods"] + ca.if_else(wrap, 1.0, 0.0)
    update = ca.logic_and(sampled, ca.logic_and(comp_on, s["periods"] >= COMP_START))
    k_signed = direction * kappa_d
    anchor = ca.logic_and(update, ca.fabs(s["k_anchor"] - k_signed) > 1e-12)
    # The line is anchored at a period's end (phase 0, the start of the metrics' window after two periods), so its
    # heading is the trunk's yaw at the gait phase the drifts are measured from; samples before it do nothing.
    line_wait = ca.logic_and(straight, s["line_set"] < 0.5)
    anchor_line = ca.logic_and(update, ca.logic_and(line_wait, wrap))
    # A sample whose chord over the last period is shorter than l_f, half the nominal travel (the trunk caught on a
    # bump, pivoting), has no usable chord direction: its heading error is the trunk yaw's, and the integral holds.
    step = ca.logic_and(update, ca.logic_not(ca.logic_or(anchor, line_wait)))
    follow = ca.logic_and(step, chord >= P["stride"])
    gain = ca.if_else(straight, P["line_gain"], P["comp_gain"]) / ca.fmax(2.0 * P["stride"], 0.02)
    px, py = i["pos"][0], i["pos"][1]
    cx, cy = compensation.circle_centre(px, py, yaw, P["radius"], direction)
    nx["centre"] = ca.if_else(anchor, ca.vertcat(cx, cy), s["centre"])
    nx["k_anchor"] = ca.if_else(comp_on, ca.if_else(anchor, k_signed, s["k_anchor"]), 0.0)
    nx["line"] = ca.if_else(anchor_line, ca.vertcat(px, py, yaw), s["line"])
    nx["line_set"] = ca.if_else(ca.logic_and(comp_on, straight), ca.if_else(anchor_line, 1.0, s["line_set"]), 0.0)
    ax, ay, a_yaw = s["line"][0], s["line"][1], s["line"][2]
    d_c, e_c = compensation.circle_errors(p_ago[0], p_ago[1], px, py, s["centre"][0], s["centre"][1],
                                          P["radius"], direction)
    d_l, e_l = compensation.line_errors(p_ago[0], p_ago[1], px, py, ax, ay, a_yaw)
    d_r, e_chord = ca.if_else(straight, d_l, d_c), ca.if_else(straight, e_l, e_c)
    e_yaw = ca.if_else(straight, compensation.line_yaw_error(yaw, a_yaw),
                       compensation.yaw_error(px, py, yaw, s["centre"][0], s["centre"][1], direction))
    e_psi = ca.if_else(follow, e_chord, e_yaw)
    i_max = 0.5 * more / ca.fmax(gain ** 3, 1e-12)
    integral = ca.fmin(ca.fmax(s["integral"] + ca.if_else(follow, d_r * arc / updates, 0.0), -i_max), i_max)
    nx["integral"] = ca.if_else(comp_on, integral, 0.0)
    u_new = ca.if_else(step, compensation.correction(d_r, e_psi, integral, gain), gain ** 3 * integral)
    nx["u_corr"] = ca.if_else(comp_on, ca.if_else(update, u_new, s["u_corr"]), 0.0)
    _, u2_next = compensation.stage_split(nx["u_corr"], less, more)
    anchored = ca.logic_and(comp_on, ca.fabs(nx["k_anchor"]) > 0.0)
    on_line = ca.logic_and(comp_on, ca.logic_and(straight, nx["line_set"] > 0.5))
    stage = ca.if_else(ca.logic_or(anchored, on_line), ca.if_else(ca.fabs(u2_next) > 0.0, 2.0, 1.0), 0.0)
    r_anchor = 1.0 / ca.fmax(ca.fabs(nx["k_anchor"]), 1e-12)
    lateral = compensation.line_offset(nx["p_prev"][0], nx["p_prev"][1], nx["line"][0], nx["line"][1], nx["line"][2])
    radial = ca.if_else(anchored, ca.norm_2(nx["p_prev"] - nx["centre"]) - r_anchor,
                        ca.if_else(on_line, lateral, 0.0))
    r_est = ca.if_else(nx["periods"] >= POSE_HISTORY + 1,
                       turning.arc_radius(ca.sum1(nx["arc_hist"]), ca.sum1(nx["dyaw_hist"]), direction), 0.0)
    shift_to = ca.if_else(comp_on, compensation.lateral_shift(u2_next, steer_sign, P["shift_gain"], P["shift_max"]),
                          0.0)
    m_shift = enable * _retarget(s, nx, "m", shift_to, DT * updates / period,
                                 allowed=ca.logic_or(sampled, ca.logic_not(comp_on)))
    # Crab correction of a straight trot (added to the paper; off with line_crab = 0): the trunk's yaw over the last
    # period (the integral of its offset from the line's heading over the two sample intervals, or over the one with
    # comp_updates = 1) against the chord's heading; their difference, the crab angle, steers every foot the same
    # way (a same-phase rotation of eq. 4's, by a cubic over one sample interval) until the chord runs along the
    # trunk. It updates once the line has been set for a whole period, and only where the line following steps.
    acc = s["yaw_acc"] + compensation.line_yaw_error(yaw, a_yaw) * DT
    nx["yaw_acc"] = ca.if_else(sampled, 0.0, acc)
    nx["yaw_acc_prev"] = ca.if_else(sampled, acc, s["yaw_acc_prev"])
    mean_yaw = ca.if_else(twice, s["yaw_acc_prev"] + acc, acc) / (n_period * DT)
    crab_ready = ca.logic_and(follow, ca.logic_and(straight, s["crab_n"] + 1.0 >= updates))
    nx["crab_n"] = ca.if_else(anchor_line, 0.0, ca.if_else(ca.logic_and(sampled, on_line),
                                                             ca.fmin(s["crab_n"] + 1.0, 2.0), s["crab_n"]))
    crab = ca.fmin(ca.fmax(s["crab"] + P["line_crab"] * (mean_yaw - e_l), -CRAB_MAX), CRAB_MAX)
    nx["crab"] = ca.if_else(on_line, ca.if_else(crab_ready, crab, s["crab"]), 0.0)
    crab_steer = _retarget(s, nx, "r", nx["crab"], DT * updates / period)

    # Trunk levelling (added to the paper, all modes; off with pitch_level = 0): the integral of the pitch after the
    # start-up ramp, whose lift pitch_level / T * integral adds to the pitch term's sin(pitch) on z̄ of eq. (3),
    # bounded to PITCH_LEVEL_MAX (anti-windup).
    i_pitch = PITCH_LEVEL_MAX * period / ca.fmax(P["pitch_level"], 1e-12)
    nx["pitch_int"] = ca.fmin(ca.fmax(s["pitch_int"] + ca.if_else(s["periods"] >= 1.0, pitch * DT, 0.0), -i_pitch),
                              i_pitch)
    level = P["pitch_level"] * nx["pitch_int"] / period
    # Load feed-forward (added to the paper, all modes; off with load_ff = 0): J(q)^T f added to the joint PD, f each
    # leg's share of load_ff m g along gravity in the trunk frame, the share its stance weight over the legs' sum
    # (1 in the stance of eqs. (1)-(3), 0 in swing, a cubic across touch-down and lift-off).
    psis = [2.0 * math.pi * phase + trajectory.TROT_PHASE[leg] for leg in LEGS]
    stance_w = [trajectory.stance_weight(psi) for psi in psis]
    share = ca.fmax(sum(stance_w), 1.0)
    g_trunk = ca.vertcat(-ca.sin(pitch), ca.sin(roll) * ca.cos(pitch), ca.cos(roll) * ca.cos(pitch))
    weight = P["load_ff"] * P["mass"] * constants.GRAVITY

    # Per leg: impedance, trajectory, steering, posture offsets, inverse kinematics.
    reflex = ca.if_else(mode == MODE_PROPOSED, P["reflex_lift"], 0.0)
    delta_n, ddelta_n, k_imp, q_ref, foot_ref, steer, clamped, lift_n, blocked_n = [], [], [], [], [], [], [], [], []
    tau_ff = []
    for j, leg in enumerate(LEGS):
        side, fore = SIDE[leg], FORE[leg]
        k_var = impedance.variable_stiffness(P["imp_K"], P["imp_vsz"], P["imp_isz"], roll, roll_ref, side,
                                             P["imp_K_min"], P["imp_K_max"])
        k_i = ca.if_else(mode >= MODE_VARIABLE, k_var, P["imp_K"])
        b_i = impedance.critical_damping(P["imp_M"], k_i)
        dl, ddl = impedance.admittance_step(s["delta"][j], s["ddelta"][j], i["f_n"][j], P["imp_M"], k_i, b_i, DT)
        psi = psis[j]
        stride_i = amp * turning.leg_stride(P["stride"], kappa, b, side)
        c2 = side * d
        c1 = constants.ellipse_centre(P["foot_x"], P["foot_x_slope"], P["stride"])
        fx, fy, fz = trajectory.foot_trajectory(psi, stride_i, amp * P["foot_height"], c1, c2,
                                                -P["stance_height"], m_shift)
        lift, blocked = trajectory.reflex_lift(s["lift"][j], s["blocked"][j], psi, i["f_n"][j], P["reflex_force"],
                                               reflex, DT, s["periods"] >= 1.0)
        fz = fz + lift * trajectory.lift_fade(psi)
        phi = turning.leg_steer(kappa, h, b, fore, side) + crab_steer
        rx, ry, rz = turning.rotate_z(phi, fx - c1, fy - c2 - m_shift, fz)
        rx, ry = rx + c1, ry + c2 + m_shift
        rz = rz + dl + side * o_geo - fore * P["pitch_gain"] * 0.5 * h * ca.sin(pitch) - fore * 0.5 * h * level
        q0, q1, q2, cl = kinematics.leg_ik(rx, ry, rz, P["thigh"], P["shank"], d, side, knees[j], drop=hip_drop)
        jac = kinematics.leg_jacobian(i["q"][3 * j : 3 * j + 3], P["thigh"], P["shank"], d, side, drop=hip_drop)
        tau_ff.append(jac.T @ (-weight * stance_w[j] / share * g_trunk))
        delta_n.append(dl)
        ddelta_n.append(ddl)
        k_imp.append(k_i)
        q_ref += [q0, q1, q2]
        foot_ref += [rx + fore * P["hip_x"], ry + side * P["hip_y"], rz]
        steer.append(phi)
        clamped.append(cl)
        lift_n.append(lift)
        blocked_n.append(blocked)

    q_ref = ca.vertcat(*q_ref)
    nx["delta"], nx["ddelta"] = ca.vertcat(*delta_n), ca.vertcat(*ddelta_n)
    nx["lift"], nx["blocked"] = ca.vertcat(*lift_n), ca.vertcat(*blocked_n)
    started = ca.logic_or(s["periods"] > 0.5, s["tick"] > 0.5)
    dq_ref = ca.if_else(started, (q_ref - s["qref_prev"]) / DT, ca.DM.zeros(12))
    nx["qref_prev"] = q_ref
    kp, kd, tmax = (ca.repmat(P[k], 4, 1) for k in ("kp", "kd", "tau_max"))
    pd = kp * (q_ref - i["q"]) + kd * (dq_ref - i["dq"])
    tau = ca.fmin(ca.fmax(ca.if_else(P["load_ff"] > 0.0, pd + ca.vertcat(*tau_ff), pd), -tmax), tmax)

    x_next = ca.vertcat(*[nx[name] for name, _, _ in STATE])
    y = {
        "tau": tau, "q_ref": q_ref, "foot_ref": ca.vertcat(*foot_ref), "delta": nx["delta"],
        "K_imp": ca.vertcat(*k_imp), "theta_b": theta_b, "O_geo": o_geo, "r_est": r_est,
        "comp_stage": stage, "radial_error": radial, "m_shift": m_shift, "phase": phase, "kappa": kappa,
        "stride_delta": turning.stride_change(amp * P["stride"], kappa, b), "steer": ca.vertcat(*steer),
        "ik_clamped": ca.vertcat(*clamped), "lift": nx["lift"],
    }
    y_vec = ca.vertcat(*[y[v.name] for v in OUTPUTS])
    # The legs and the terms built per leg repeat subexpressions (the wrapped phase, c1, sin/cos of psi): CasADi's
    # common-subexpression elimination evaluates each once, with the same bits.
    return ca.Function("ctrl_step", [x, u, p], [x_next, y_vec], ["x", "u", "p"], ["x_next", "y"], {"cse": True})
