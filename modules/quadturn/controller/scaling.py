"""Scaling rules: every gait, impedance, reflex and compensation default of a robot from its description alone.

Each default is a constant multiple of one characteristic quantity of the description (:data:`GROUPS`): the leg
length l = thigh + shank, the fore-to-hind hip distance L (``body_length``, h of eq. 4), the foot width b (eqs. 4-6,
12), the total mass m and g. The constant, the dimensionless group ``value / group``, is the reference robot's (the
tuned one, the table's defaults): :data:`RULES` names the group of each parameter and why, :func:`constants` gives
the constants. A rule keeps the reference robot's dimensionless groups on every robot:

- lengths along the stride and the height follow l (the stride l_f and h_f of eqs. 1 and 3, the stance depth -c3,
  c1, the reflex's lift): a geometrically similar gait, the same joint angles;
- except that the stride is at most the reference robot's fraction of L (the smaller of the l rule and the
  reference's stride times L / L_reference): at r = k L the trunk turns l_f / (k L) per step, so a robot whose legs
  are long for its body (l = 1.11 L, where the reference's l is 0.73 L) would turn further per step than the tuned
  robot ever did, and the 4WS steering of eq. 4 (angles ~ L / r) and the stepwise compensation's loop per step
  (Figs. 15-16) with it; the smaller of the two keeps both the leg's excursion and the turn per step within the
  reference's (its Froude number is then below the reference's);
- the period T (eqs. 1-3) and the ramp time (eq. 7) follow sqrt(l/g): with l_f ~ l the gait's Froude number
  Fr = v^2 / (g l), v = 2 l_f / T, is the reference robot's;
- the admittance's stiffnesses (K, K_min, K_max and v_sz, i_sz of eq. 13) follow m g / l: the stance leg's natural
  frequency sqrt(K / (m/2)) in units of sqrt(g / l), equivalently its static sink m g / (4 K l), is the reference
  robot's; the admittance mass M (eq. 11) follows m, so sqrt(K / M) is the same multiple of sqrt(g / l) too;
- the joint PD follows the weight's torque: kp ~ m g l (the same sag angle under the stance torque ~ m g l) and
  kd ~ m l sqrt(g l) (the same damping ratio kd / (2 sqrt(kp I)) with the leg's inertia I ~ m l^2);
- forces follow m g (the reflex's force threshold);
- the compensation's threshold is a curvature (1/m, Fig. 15): it follows 1/L, the unit of the radii (r = k L), not
  1/l; its lateral shift (eq. 14) moves the support sideways, so its bound follows b (the same fraction of the
  support's half width) and its gain, a shift per curvature, b L;
- gains on quantities the controller already scales are dimensionless and not scaled: geo_gain multiplies O_i =
  b/2 sin(...) of eq. 12, pitch_gain the lift 0.5 h sin(pitch), comp_gain and line_gain are poles per step period,
  and foot_x_slope is a length per length.

c1 (``foot_x``) is the ellipse centre at the absolute stride :data:`~quadturn.controller.constants.FOOT_X_STRIDE`
(eq. 1 with the slope added to the paper): the rule scales c1 at the robot's own default stride by l, so c1 at k
times the default stride is the reference robot's at k times its stride, scaled by l. The reference robot's c1 is
not its centre of mass's position: its centre of mass lies midway between its hips (x = 0), its c1 is -0.0364 m (the
trot in DART needs the support behind it), so a rule through the centre of mass's position would not reproduce the
tuned value; c1 follows the plain length rule.

Each rule is evaluated as ``reference value * group(robot) / group(reference)``: for the reference robot the ratio
is exactly 1, so its values are the table's bit for bit.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass

from quadturn.controller.constants import FOOT_X_STRIDE
from quadturn.controller.constants import GRAVITY as G
from quadturn.robot import RobotDescription


@dataclass(frozen=True)
class Group:
    """A characteristic quantity of a robot's description (``unit``), the denominator of a dimensionless group."""

    unit: str
    of: Callable[[RobotDescription], float]


GROUPS: dict[str, Group] = {
    "l": Group("m", lambda r: r.leg_length),
    "b": Group("m", lambda r: r.body_width),
    "b L": Group("m2", lambda r: r.body_width * r.body_length),
    "1/L": Group("1/m", lambda r: 1.0 / r.body_length),
    "sqrt(l/g)": Group("s", lambda r: math.sqrt(r.leg_length / G)),
    "m": Group("kg", lambda r: r.total_mass),
    "m g": Group("N", lambda r: r.total_mass * G),
    "m g/l": Group("N/m", lambda r: r.total_mass * G / r.leg_length),
    "m g l": Group("N.m", lambda r: r.total_mass * G * r.leg_length),
    "m l sqrt(g l)": Group("N.m.s", lambda r: r.total_mass * r.leg_length
                                     * math.sqrt(G * r.leg_length)),
    "1": Group("1", lambda r: 1.0),
}
"""The characteristic quantities the rules use (l = thigh + shank, L = body_length, b = body_width, m = total
mass)."""


@dataclass(frozen=True)
class Rule:
    """A default is ``group`` times a dimensionless constant (:func:`constants`); ``why`` the reason."""

    group: str
    why: str


RULES: dict[str, Rule] = {
    "stride": Rule("l", "l_f of eq. 1: a stride the same fraction of the leg, at most the reference's fraction of L"),
    "foot_height": Rule("l", "h_f of eq. 3: swing clearance the same fraction of the leg (bumps are % of stance)"),
    "stance_height": Rule("l", "-c3 of eq. 3: the same joint angles at the nominal stance"),
    "foot_x": Rule("l", "c1 of eq. 1 at the robot's default stride ~ l (see the module docstring)"),
    "foot_x_slope": Rule("1", "m of c1 per m of stride: dimensionless"),
    "period": Rule("sqrt(l/g)", "T of eqs. 1-3: with l_f ~ l, the same Froude number v^2/(g l), v = 2 l_f/T"),
    "ramp_time": Rule("sqrt(l/g)", "cubic ramp of eq. 7: the same number of step periods"),
    "imp_M": Rule("m", "M of eq. 11: the same fraction of the mass (sqrt(K/M) ~ sqrt(g/l))"),
    "imp_K": Rule("m g/l", "K of eq. 11: the same natural frequency sqrt(K/(m/2))/sqrt(g/l), static sink m g/(4 K l)"),
    "imp_K_min": Rule("m g/l", "bound of K_i (eq. 13): as K"),
    "imp_K_max": Rule("m g/l", "bound of K_i (eq. 13): as K"),
    "imp_vsz": Rule("m g/l", "v_sz of eq. 13: stiffness per rad of roll, as K"),
    "imp_isz": Rule("m g/l", "i_sz of eq. 13: a stiffness, as K"),
    "kp": Rule("m g l", "joint stiffness: the same sag angle under the stance torque ~ m g l"),
    "kd": Rule("m l sqrt(g l)", "joint damping: the same damping ratio kd/(2 sqrt(kp I)), I ~ m l^2"),
    "geo_gain": Rule("1", "gain on O_i = b/2 sin(phi_r - theta_b) of eq. 12, already a length of the robot"),
    "pitch_gain": Rule("1", "gain on the lift 0.5 h sin(pitch), already a length of the robot"),
    "pitch_level": Rule("1", "pole per step period of the pitch integral: dimensionless"),
    "load_ff": Rule("1", "fraction of the weight the stance legs' feed-forward carries: dimensionless"),
    "reflex_lift": Rule("l", "extra swing height: as h_f"),
    "reflex_force": Rule("m g", "contact force that marks an obstruction: the same fraction of the weight"),
    "comp_threshold": Rule("1/L", "a curvature (Fig. 15): the radii are in units of L"),
    "comp_gain": Rule("1", "pole of the circle following per step period: dimensionless"),
    "line_gain": Rule("1", "pole of the straight trot's line following per step period: dimensionless"),
    "line_crab": Rule("1", "crab correction per update of the line following: an angle per angle, dimensionless"),
    "shift_gain": Rule("b L", "lateral shift (eq. 14) per curvature: a shift ~ b per curvature ~ 1/L"),
    "shift_max": Rule("b", "bound of the lateral shift m of eq. 14: the same fraction of the support's half width"),
}
"""The scaling rule of every default that is not the robot's geometry or limits (:data:`quadturn.controller.
variables.GEOMETRY`) or a choice of the scenario (radius, turn_dir, mode, comp_enable, comp_updates)."""


def constants(reference: RobotDescription, values: Mapping[str, float | tuple[float, ...]]) -> dict[str, float]:
    """The dimensionless constant ``value / group(reference)`` of each rule (the first element of a vector),
    ``values`` the reference robot's defaults; for foot_x the constant of c1 at the default stride."""
    out = {}
    for name, rule in RULES.items():
        v = values[name]
        v = v[0] if isinstance(v, tuple) else v
        if name == "foot_x":
            v = v + values["foot_x_slope"] * (values["stride"] - FOOT_X_STRIDE)
        out[name] = v / GROUPS[rule.group].of(reference)
    return out


def scaled(robot: RobotDescription, reference: RobotDescription,
           values: Mapping[str, float | tuple[float, ...]]) -> dict[str, float | tuple[float, ...]]:
    """``robot``'s default of every parameter of :data:`RULES` from the reference robot's ``values`` (each
    rule: value times group(robot) / group(reference); the reference robot gets ``values`` bit for bit)."""
    out: dict[str, float | tuple[float, ...]] = {}
    for name, rule in RULES.items():
        group = GROUPS[rule.group].of
        f = group(robot) / group(reference)
        v = values[name]
        out[name] = tuple(a * f for a in v) if isinstance(v, tuple) else v * f
    if robot.hip_drop:  # the stance depth is below the abduction axis: the same leg below the hip-pitch joint
        out["stance_height"] = out["stance_height"] + robot.hip_drop
    out["stride"] = min(out["stride"], values["stride"] * (robot.body_length / reference.body_length))
    slope = values["foot_x_slope"]
    c1 = (values["foot_x"] + slope * (values["stride"] - FOOT_X_STRIDE)) * (robot.leg_length / reference.leg_length)
    out["foot_x"] = c1 - slope * (out["stride"] - FOOT_X_STRIDE)
    return out


def groups(robot: RobotDescription, values: Mapping[str, float | tuple[float, ...]]) -> dict[str, float]:
    """The dimensionless groups of ``robot`` with the defaults ``values``: the gait's Froude number, the stance
    leg's natural frequency in units of sqrt(g/l), the static sink as a fraction of l, each joint's torque limit
    over m g l (abduction, hip, knee), the stride over L."""
    m, lg = robot.total_mass, robot.leg_length
    v = 2.0 * values["stride"] / values["period"]
    k = values["imp_K"]
    out = {"froude": v * v / (G * lg), "omega_stance": math.sqrt(k / (0.5 * m)) / math.sqrt(G / lg),
           "sink": m * G / (4.0 * k * lg), "stride_over_L": values["stride"] / robot.body_length}
    tau = values["tau_max"]
    for j, name in enumerate(("abd", "hip", "knee")):
        out[f"tau_{name}"] = tau[j] / (m * G * lg)
    return out


CANDIDATE_LINE_CRAB = 0.5
"""line_crab of :func:`candidate` (chosen on the four tuning robots' straight trots; README, tuning record)."""


def candidate(robot: RobotDescription, reference: RobotDescription,
              values: Mapping[str, float | tuple[float, ...]]) -> dict[str, float]:
    """Issue 28's candidate rules, not the defaults (the tuning sweep has not been run on them; README, tuning
    record): the stance legs' pitch stiffness k_v L^2 / 2 (1 + pitch_gain) over gravity's toppling moment per radian
    m g h_c kept at the reference robot's, with k_v ~ m g / l (imp_K's rule) and h_c ~ l, so 1 + pitch_gain follows
    (l / L)^2; with it the straight trot's crab correction line_crab :data:`CANDIDATE_LINE_CRAB` (0 on the
    defaults). The reference robot gets its own pitch_gain bit for bit."""
    ratio = (robot.leg_length / robot.body_length) / (reference.leg_length / reference.body_length)
    gain = values["pitch_gain"] + (1.0 + values["pitch_gain"]) * (ratio * ratio - 1.0)
    return {"pitch_gain": gain, "line_crab": CANDIDATE_LINE_CRAB}
