"""The controller's variables table: the one place that names, orders, bounds and documents its interface.

It drives ``ctrl_step``'s vector layout, the FMU's modelDescription.xml and the master's wiring. Leg order is
:data:`quadturn.robot.LEGS` (LF, RF, LH, RH); joint vectors are leg-major (abd, hip_pitch, knee per leg).
Modes: 0 fixed impedance (eq. 11), 1 variable impedance (eq. 13), 2 variable impedance + geometric roll
compensation (eqs. 12-13, the paper's proposed method).
"""

from __future__ import annotations

import dataclasses
import math

from quadturn.controller import scaling
from quadturn.robot import RobotDescription, default
from quadturn.varspec import Variable

DT = 0.001
"""Controller sample time (s): the paper's 1 ms."""
ROLL_SAMPLE = 0.02
"""Sample time of the roll angle for the geometric compensation (s), paper §IV-A."""

MODE_FIXED, MODE_VARIABLE, MODE_PROPOSED = 0, 1, 2

_R = default()
_PI = math.pi


def _inp(name, unit, size, desc, lo=-math.inf, hi=math.inf, disp=None):
    return Variable(name, "input", unit, desc, size=size, min=lo, max=hi, display_unit=disp)


def _out(name, unit, size, desc, disp=None, lo=-math.inf, hi=math.inf):
    return Variable(name, "output", unit, desc, size=size, min=lo, max=hi, display_unit=disp)


def _par(name, unit, start, desc, lo=-math.inf, hi=math.inf, size=1, type="Real", variability="fixed", disp=None):
    return Variable(name, "parameter", unit, desc, size=size, start=start, min=lo, max=hi, type=type,
                    variability=variability, display_unit=disp)


INPUTS = (
    _inp("rpy", "rad", 3, "Trunk roll, pitch, yaw (Fig. 3a, Z-Y-X Euler angles of the trunk in the world)",
         -2 * _PI, 2 * _PI, "deg"),
    _inp("rpy_rate", "rad/s", 3, "Time derivatives of roll, pitch, yaw", -100.0, 100.0, "deg/s"),
    _inp("pos", "m", 3, "Trunk origin position in the world (x, y used by the turning-radius estimate)",
         -1e4, 1e4),
    _inp("q", "rad", 12, "Measured joint angles, leg-major (abd, hip_pitch, knee) in LF, RF, LH, RH order",
         -2 * _PI, 2 * _PI, "deg"),
    _inp("dq", "rad/s", 12, "Measured joint velocities", -200.0, 200.0, "deg/s"),
    _inp("f_n", "N", 4, "Measured foot normal contact force per leg, the admittance's input (eq. 11): >= 0 from "
         "the plant; a sensor's noise or bias may take it below 0, accepted down to -1e5", -1e5, 1e5),
)

PARAMETERS = (
    _par("body_length", "m", _R.body_length, "h: fore-to-hind foot distance (4WS, eq. 4)", 0.05, 5.0),
    _par("body_width", "m", _R.body_width, "b: left-to-right foot distance (eqs. 4-6, 12)", 0.05, 5.0),
    _par("mass", "kg", _R.total_mass, "m: the robot's total mass (the load feed-forward's weight)", 0.01, 1e4),
    _par("hip_x", "m", _R.hip_x, "|x| of the abduction joints in the trunk frame", 0.0, 2.0),
    _par("hip_y", "m", _R.hip_y, "|y| of the abduction joints in the trunk frame", 0.0, 2.0),
    _par("abd_offset", "m", _R.abd_offset, "Lateral offset abduction axis to hip pitch joint", 0.0, 1.0),
    _par("thigh", "m", _R.thigh, "Thigh length l1", 0.01, 2.0),
    _par("shank", "m", _R.shank, "Shank length l2 (knee to foot centre)", 0.01, 2.0),
    _par("stance_height", "m", 0.36, "Nominal foot depth below the hip (-c3 of eq. 3)", 0.05, 2.0),
    _par("foot_x", "m", -0.0364, "c1 of eq. (1) at l_f = 0.1 m: ellipse centre along x from the hip (support under "
         "the CoM)", -0.2, 0.2),
    _par("foot_x_slope", "1", 0.164, "Change of c1 per metre of stride away from l_f = 0.1 m, where foot_x applies "
         "(added to the paper)", -2.0, 2.0),
    _par("stride", "m", 0.10, "l_f: stride (eq. 1)", 0.0, 0.5, variability="tunable"),
    _par("foot_height", "m", 0.08, "h_f: maximum foot height (eq. 3)", 0.0, 0.3),
    _par("period", "s", 1.0, "T: one step period (eqs. 1-3)", 0.05, 10.0),
    _par("radius", "m", 1.5, "r: desired turning radius (eqs. 4-6, 10)", 0.05, 1e4, variability="tunable"),
    _par("turn_dir", "1", 1, "Turning direction: +1 left (counter-clockwise), -1 right, 0 straight trot",
         -1, 1, type="Integer", variability="tunable"),
    _par("ramp_time", "s", 1.0, "Duration of the cubic ramp of stride change and steering (eq. 7)", 0.001, 100.0),
    _par("imp_M", "kg", 1.0, "M: admittance mass (eqs. 11, 13)", 1e-6, 1e4),
    _par("imp_K", "N/m", 11065.1, "K: admittance stiffness (eqs. 11, 13)", 1e-3, 1e8, variability="tunable"),
    _par("imp_vsz", "N/(m.rad)", 72053.8, "v_sz: stiffness slope on roll (eq. 13, Fig. 13)", 0.0, 1e9,
         variability="tunable"),
    _par("imp_isz", "N/m", 0.0, "i_sz: stiffness intercept per side (eq. 13, Fig. 13)", -1e8, 1e8,
         variability="tunable"),
    _par("imp_K_min", "N/m", 1000.0, "Lower bound of K_i (keeps the admittance stable)", 1e-3, 1e8),
    _par("imp_K_max", "N/m", 40000.0, "Upper bound of K_i", 1e-3, 1e9),
    _par("geo_gain", "1", 3.3524, "Gain on O_i of the geometric roll compensation (eq. 12, Fig. 14)", 0.0, 10.0,
         variability="tunable"),
    _par("comp_threshold", "1/m", 0.6, "Stage-1 bounds: tighten by up to it, turn out to a curvature of -it; the "
         "correction beyond is stage 2 (Fig. 15)", 0.0, 5.0, variability="tunable"),
    _par("comp_gain", "1", 0.45, "Pole of the circle following per step period (Figs. 15-16): g = "
         "comp_gain / (2 l_f), curvature correction 3g^2 d - 3g e_psi + g^3 (sum d ds)", 0.0, 2.0,
         variability="tunable"),
    _par("line_gain", "1", 0.3, "comp_gain's counterpart for the line of a straight trot (turn_dir 0, added to the "
         "paper): g = line_gain / (2 l_f); chosen on the tuning robots, where comp_gain's 0.45 turns a1 by 4.3 deg",
         0.0, 2.0, variability="tunable"),
    _par("line_crab", "1", 0.0, "Crab correction of the straight trot (turn_dir 0, added to the paper; 0 = off): "
         "at each update of the line following, a same-phase steering of every foot grows by line_crab times the "
         "trunk's one-period mean yaw minus its chord's heading, bounded to CRAB_MAX", 0.0, 2.0,
         variability="tunable"),
    _par("comp_enable", "1", 1, "Stepwise turning-error compensation on (1) or off (0); with turn_dir 0 it follows "
         "the line anchored after the start-up", 0, 1, type="Integer",
         variability="tunable"),
    _par("comp_updates", "1", 2, "Updates of the circle following per step period: 1 (end of period) or 2 (also "
         "at the pair switch)", 1, 2, type="Integer", variability="tunable"),
    _par("shift_gain", "m2", 0.02, "Stage-2 lateral foot shift per 1/m of curvature correction beyond the stage-1 "
         "bound (eq. 14)", 0.0, 1.0, variability="tunable"),
    _par("shift_max", "m", 0.03, "Bound of the lateral foot shift m (eq. 14), inside the leg workspace", 0.0, 0.2),
    _par("kp", "N.m/rad", (300.0, 300.0, 300.0), "Joint PD stiffness (abd, hip_pitch, knee)", 0.0, 1e5, size=3),
    _par("kd", "N.m.s/rad", (6.0, 6.0, 6.0), "Joint PD damping (abd, hip_pitch, knee)", 0.0, 1e4, size=3),
    _par("tau_max", "N.m", tuple(_R.effort_limit[:3]), "Joint torque limits (abd, hip_pitch, knee)", 0.0, 1e4,
         size=3),
    _par("pitch_gain", "1", 0.5511, "Gain of the pitch leg-height compensation (added to the paper, all modes)",
         0.0, 10.0, variability="tunable"),
    _par("pitch_level", "1", 0.0, "Pole per step period of the trunk-levelling integral on pitch (added to the "
         "paper, all modes): the pitch lift of pitch_gain grows by pitch_level / T times the integral of the pitch; "
         "0 = off", 0.0, 2.0, variability="tunable"),
    _par("load_ff", "1", 0.0, "Stance-leg load feed-forward (added to the paper, all modes): the joint torques "
         "J^T f of a foot force f carrying load_ff times the weight, shared by the legs in stance by the gait "
         "phase; 0 = off", 0.0, 1.5, variability="tunable"),
    _par("reflex_lift", "m", 0.04, "Stumble reflex: extra swing height of a foot obstructed in its early swing "
         "(added to the paper, proposed mode only; 0 = off; 0.04 frees a foot pinned against a box face)",
         0.0, 0.2),
    _par("reflex_force", "N", 20.0, "Stumble reflex: contact force on a swinging foot that marks an obstruction",
         0.0, 1e4),
    _par("mode", "1", MODE_PROPOSED, "0 fixed impedance, 1 variable impedance, 2 variable impedance + geometric",
         0, 2, type="Integer", variability="tunable"),
)

GEOMETRY = {
    "body_length": lambda r: r.body_length, "body_width": lambda r: r.body_width, "hip_x": lambda r: r.hip_x,
    "hip_y": lambda r: r.hip_y, "abd_offset": lambda r: r.abd_offset, "thigh": lambda r: r.thigh,
    "shank": lambda r: r.shank, "mass": lambda r: r.total_mass, "tau_max": lambda r: tuple(r.effort_limit[:3]),
}
"""Parameters that are the robot's geometry and limits, read from its description."""


def parameters(robot: RobotDescription) -> tuple[Variable, ...]:
    """:data:`PARAMETERS` with ``robot``'s geometry and limits (:data:`GEOMETRY`) and its gait, impedance, reflex
    and compensation defaults from the default robot's by the scaling rules
    (:mod:`quadturn.controller.scaling`). The default robot gets :data:`PARAMETERS`' values bit for bit."""
    rules = scaling.scaled(robot, _R, {v.name: (v.starts if v.size > 1 else v.starts[0]) for v in PARAMETERS
                                       if v.name in scaling.RULES})
    out = []
    for v in PARAMETERS:
        start = GEOMETRY[v.name](robot) if v.name in GEOMETRY else rules.get(v.name, v.start)
        out.append(dataclasses.replace(v, start=start) if start != v.start else v)
    return tuple(out)


OUTPUTS = (
    _out("tau", "N.m", 12, "Joint torque commands: PD on the IK targets, saturated at tau_max"),
    _out("q_ref", "rad", 12, "Joint angle targets from the inverse kinematics", "deg"),
    _out("foot_ref", "m", 12, "Desired foot positions in the trunk frame (x, y, z per leg)"),
    _out("delta", "m", 4, "Admittance offset delta per leg added to the desired z (eqs. 11, 13)"),
    _out("K_imp", "N/m", 4, "Stiffness K_i per leg (eq. 13), clipped to [imp_K_min, imp_K_max]", lo=1e-3, hi=1e9),
    _out("theta_b", "rad", 1, "Banked roll angle (eq. 10), signed into the turn", "deg"),
    _out("O_geo", "m", 1, "Geometric roll compensation gain*O_i, + on left legs, - on right (eq. 12)"),
    _out("r_est", "m", 1, "Estimated actual turning radius over the last 4 step periods (0 until the end of "
         "period 5, at most 1e4 for a straight path; display only)", lo=0.0, hi=1e4),
    _out("comp_stage", "1", 1, "Stepwise compensation stage: 0 off/settling, 1 stride+steering, 2 lateral shift "
         "(on a circle, or on the anchored line of a straight trot)",
         lo=0.0, hi=2.0),
    _out("radial_error", "m", 1, "Distance of the trunk outside the anchored desired circle at the last update of "
         "the compensation (r_a - r_d of Fig. 16; 0 while it is off); in a straight trot (turn_dir 0) its lateral "
         "offset from the anchored line, + to the right (the outside of a left-turn circle)"),
    _out("m_shift", "m", 1, "Lateral foot shift m (eq. 14), + to the left"),
    _out("phase", "1", 1, "Gait phase in [0, 1): fraction of the step period T", lo=0.0, hi=1.0),
    _out("kappa", "1/m", 1, "Curvature in use (dir/r after the cubic ramp and the stage-1 correction)"),
    _out("stride_delta", "m", 1, "Differential stride lbar_f (eq. 7), + on outer legs"),
    _out("steer", "rad", 4, "Steering rotation phi_alpha_beta per leg (eq. 4)", "deg"),
    _out("ik_clamped", "1", 4, "1 where the foot target lay outside the leg workspace and was projected (else 0)",
         lo=0.0, hi=1.0),
    _out("lift", "m", 4, "Stumble reflex's extra swing height per leg (0 unless a swinging foot was obstructed)"),
)
