"""Feasibility of a robot's gait before a run: what its description and the controller's values cannot carry.

Each check is static and geometric, at the nominal stance (every foot under its hip, :meth:`quadturn.robot.
RobotDescription.nominal_q`) and the stride's extreme foot positions (eqs. 1 and 3: x = c1 +- l_f/2, z = -stance; the
swing apex x = c1, z = -stance + h_f), with the leg kinematics of the controller
(:mod:`quadturn.controller.kinematics`, evaluated in numpy: a run imports no CasADi). Each warning names the number
and the limit. They are warnings, not errors: a run still shows what the robot does.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from quadturn.controller.constants import GRAVITY as G
from quadturn.controller.constants import ellipse_centre
from quadturn.controller.kinematics import NUMPY, REACH_MAX, REACH_MIN, leg_ik, leg_jac
from quadturn.robot import JOINTS, SIDE, RobotDescription

TORQUE_MARGIN = 2.0
"""Needed torque over the static one (weight on two legs): the default robot's flat turn at r = 2.5 L (10 s) has
its knee's 99th percentile |tau| at 2.5 times the static 14.9 N.m and touches its 40 N.m limit."""
BUMP = 0.06
"""The bump height the reach is checked for, as a fraction of the stance height (the envelope's largest)."""
LEG_OVER_BODY = 1.0
"""Above this leg length l = thigh + shank in units of L (the fore-to-hind hip distance) the rules leave their tuned
proportions: the turning envelope's goal was met (or missed by at most 0.64 point of median) at l = 0.73, 0.82 and
0.85 L and missed in 36 of 48 cells at 1.11 L (README, Your robot); the stride is then capped by L
(:mod:`quadturn.controller.scaling`)."""
SUPPORT_OVER_BODY = 0.8
"""Above this support width b (the feet's left-to-right distance) in units of L the radius reads wide at tight
turns: at r = 1.5 L the envelope's medians were 0.03-0.23 % at b = 0.58 L (the default robot), 0.31-0.88 % at
0.76 L (Solo-12) and 1.04-1.65 % at 0.84 L (ANYmal C, all 12 cells over the goal's 1 %). Between the
compensation's samples, the pair switches, ANYmal C's trunk bulges 12-24 mm outward of the circle it is held on at
the samples (r = 2 L: +0.78 %; README, Measured on every robot)."""
STRIDE_FACTOR = 1.5
"""The largest stride of the envelope, in default strides: the fore-to-hind foot gap is checked there too."""


def check(robot: RobotDescription, values: Mapping[str, float | tuple[float, ...]]) -> list[str]:
    """The warnings for ``robot`` run with the controller's ``values`` (validated, every parameter); [] when none."""
    out: list[str] = []
    h, hf, lf = float(values["stance_height"]), float(values["foot_height"]), float(values["stride"])
    l1, l2 = robot.thigh, robot.shank
    c1 = float(ellipse_centre(values["foot_x"], values["foot_x_slope"], lf))
    tau_max = values["tau_max"]
    weight = 0.5 * robot.total_mass * G
    reach_max, reach_min = REACH_MAX * (l1 + l2), max(REACH_MIN * (l1 + l2), abs(l1 - l2) * 1.01)
    drop = robot.hip_drop
    below_hip = (lambda z: z - drop) if drop else (lambda z: z)  # depth below the abduction axis -> hip pitch
    deep = 1.0 + BUMP
    ext = float(np.hypot(abs(c1) + 0.5 * lf, below_hip(deep * h)))
    if ext > reach_max:
        out.append(f"reach: a stance foot at the stride's end in a {BUMP:.0%}-of-stance hole is {ext:.4g} m from "
                   f"the hip, beyond the leg's reach {reach_max:.4g} m ({REACH_MAX} (thigh + shank))")
    short = below_hip(h - hf - BUMP * h)
    if short < reach_min:
        out.append(f"reach: the swing apex over a {BUMP:.0%}-of-stance bump needs the foot {short:.4g} m below "
                   f"the hip, inside the leg's shortest {reach_min:.4g} m")
    if hf < BUMP * h:
        out.append(f"foot height: h_f {hf:.4g} m is below a {BUMP:.0%}-of-stance bump ({BUMP * h:.4g} m)")
    points = {"the nominal stance": (0.0, h), "the stride's front end": (c1 + 0.5 * lf, h),
              "the stride's rear end": (c1 - 0.5 * lf, h), "the swing apex": (c1, h - hf)}
    need = np.zeros(3)
    limit_warned = set()
    d = robot.abd_offset
    for i, leg in enumerate(robot.legs):
        side = SIDE[leg.name]
        for where, (x, depth) in points.items():
            q = np.array(leg_ik(x, side * d, -depth, l1, l2, d, side, leg.knee, m=NUMPY, drop=drop)[:3],
                         dtype=float)
            if where != "the swing apex":
                j = leg_jac(q, l1, l2, d, side, drop)
                need = np.maximum(need, np.abs(j.T @ np.array([0.0, 0.0, weight])))
            for k in range(3):
                lo, hi = robot.joint_lower[3 * i + k], robot.joint_upper[3 * i + k]
                if not lo - 1e-9 <= q[k] <= hi + 1e-9 and (leg.name, k) not in limit_warned:
                    limit_warned.add((leg.name, k))
                    out.append(f"joint limits: {leg.name} {JOINTS[k]} at {where} is {q[k]:.4g} rad, outside "
                               f"[{lo:.4g}, {hi:.4g}] rad")
    for k in range(3):
        if TORQUE_MARGIN * need[k] > tau_max[k]:
            out.append(f"torque: the {JOINTS[k]} holds {need[k]:.4g} N.m with the weight on two legs (the stance, "
                       f"the stride's ends), x {TORQUE_MARGIN:g} margin = {TORQUE_MARGIN * need[k]:.4g} N.m > "
                       f"tau_max {tau_max[k]:.4g} N.m, where the PD saturates")
    ratio = (l1 + l2) / robot.body_length
    if ratio > LEG_OVER_BODY:
        out.append(f"proportions: the legs are {ratio:.3g} L long (thigh + shank over the fore-to-hind hip distance "
                   f"L = {robot.body_length:.4g} m), beyond the {LEG_OVER_BODY:g} L up to which the scaled defaults "
                   f"met the turning envelope: expect radius errors of several % (README, Your robot)")
    width = robot.body_width / robot.body_length
    if width > SUPPORT_OVER_BODY:
        out.append(f"support: the feet are {width:.3g} L apart side to side (b = {robot.body_width:.4g} m over the "
                   f"fore-to-hind hip distance L = {robot.body_length:.4g} m), beyond the {SUPPORT_OVER_BODY:g} L up "
                   f"to which the scaled defaults met the turning envelope's median: expect the radius 1-1.7 % wide "
                   f"at r = 1.5 L (README, Your robot)")
    gap = 2.0 * robot.foot_radius
    for factor in (1.0, STRIDE_FACTOR):
        free = robot.body_length - factor * lf
        if free < gap:
            out.append(f"stride: at {factor:g} x l_f = {factor * lf:.4g} m the same side's fore and hind feet come "
                       f"{free:.4g} m apart, less than two foot radii {gap:.4g} m (L = {robot.body_length:.4g} m)")
            break
    return out
