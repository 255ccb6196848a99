"""The robots the controller-FMU tests run on, and synthetic sensor inputs that suit each.

:data:`ROBOTS` parametrizes a test over HUNTER (always) and the example-robot-data robots the issue names (marked
slow, skipped with the install command when that package is missing). :func:`description` gives what the CLI's
FMU build path takes (``controller_fmu(robot=models.resolve(name))``; None for HUNTER, the default)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadturn import models
from quadturn.controller import params
from quadturn.controller.step import TABLE

OTHERS = ("a1", "solo12", "anymal_c")
ROBOTS = [models.DEFAULT, *(pytest.param(n, marks=[pytest.mark.slow, pytest.mark.skipif(
    not models.example_robot_data(), reason=f"needs {models.INSTALL}")]) for n in OTHERS)]


def description(name: str):
    """The robot description the CLI builds the FMU for (None: the default robot, HUNTER)."""
    return None if name == models.DEFAULT else models.resolve(name)


def _sl(name):
    _, k, n = TABLE.offset(name)
    return slice(k, k + n)


def ctrl_inputs(t, robot=None):
    """Synthetic sensor values: trunk on a 1.5 m circle at 0.1 m/s, small roll and joint oscillations about the
    robot's standing crouch, a trot's normal forces of half its weight per stance foot (HUNTER: 0.38 m, the crouch
    (0, 0.61, -1.22) rad, 236 N)."""
    if robot is None:
        z, q0, f = 0.38, np.tile([0.0, 0.61, -1.22], 4), 236.0
    else:
        z = float(params.defaults(robot)["stance_height"])
        q0, f = robot.nominal_q(z), 9.81 * robot.total_mass / 2
    u = np.zeros(TABLE.size("input"))
    w = 0.1 / 1.5
    u[_sl("pos")] = [1.5 * math.sin(w * t), 1.5 * (1 - math.cos(w * t)), z]
    u[_sl("rpy")] = [0.02 * math.sin(2 * math.pi * t), 0.01 * math.cos(3 * t), math.atan2(math.sin(w * t),
                                                                                          math.cos(w * t))]
    u[_sl("rpy_rate")] = [0.04 * math.pi * math.cos(2 * math.pi * t), -0.03 * math.sin(3 * t), w]
    u[_sl("q")] = q0 + 0.05 * math.sin(5 * t)
    u[_sl("dq")] = 0.25 * math.cos(5 * t)
    psi = [2 * math.pi * t + th for th in (-math.pi / 2, math.pi / 2, math.pi / 2, -math.pi / 2)]
    u[_sl("f_n")] = [f * max(0.0, -math.cos(a)) for a in psi]
    return u
