"""The controller FMU quadturn_ctrl against the CasADi evaluation of ctrl_step: HUNTER's, and each
example-robot-data robot's (its own geometry, defaults and knee directions) when that package is installed."""

import math

import numpy as np
import pytest
from fmu_models import Slave

from quadturn import models
from quadturn.controller import params
from quadturn.controller.step import TABLE, ctrl_init, ctrl_step
from quadturn.controller.variables import DT
from quadturn.fmu.controller_fmu import CONTROLLER_ID, build_controller_fmu
from quadturn.fmu.validation import validate

NU = TABLE.size("input")


ROBOTS = ["hunter", *(pytest.param(n, marks=[pytest.mark.slow, pytest.mark.skipif(not models.example_robot_data(),
                                                                                   reason=f"needs {models.INSTALL}")])
                      for n in ("a1", "solo12", "anymal_c"))]


@pytest.fixture(scope="module", params=ROBOTS)
def robot(request):
    return None if request.param == models.DEFAULT else models.resolve(request.param)


@pytest.fixture(scope="module")
def fmu(tmp_path_factory, robot):
    return build_controller_fmu(tmp_path_factory.mktemp("ctrl"), robot=robot)


def _sl(name):
    _, k, n = TABLE.offset(name)
    return slice(k, k + n)


def ctrl_inputs(t):
    """Synthetic sensor values: trunk on a 1.5 m circle at 0.1 m/s, small roll and joint oscillations."""
    u = np.zeros(NU)
    w = 0.1 / 1.5
    u[_sl("pos")] = [1.5 * math.sin(w * t), 1.5 * (1 - math.cos(w * t)), 0.38]
    u[_sl("rpy")] = [0.02 * math.sin(2 * math.pi * t), 0.01 * math.cos(3 * t), math.atan2(math.sin(w * t),
                                                                                          math.cos(w * t))]
    u[_sl("rpy_rate")] = [0.04 * math.pi * math.cos(2 * math.pi * t), -0.03 * math.sin(3 * t), w]
    u[_sl("q")] = np.tile([0.0, 0.61, -1.22], 4) + 0.05 * math.sin(5 * t)
    u[_sl("dq")] = 0.25 * math.cos(5 * t)
    psi = [2 * math.pi * t + th for th in (-math.pi / 2, math.pi / 2, math.pi / 2, -math.pi / 2)]
    u[_sl("f_n")] = [236.0 * max(0.0, -math.cos(a)) for a in psi]
    return u


def test_controller_fmu_validates_and_builds_deterministically(fmu, robot, tmp_path):
    assert fmu.name == f"{CONTROLLER_ID}.fmu"
    assert validate(fmu) == []
    assert build_controller_fmu(tmp_path, robot=robot).read_bytes() == fmu.read_bytes()


@pytest.mark.parametrize("mode", [0, 1, 2])
def test_outputs_equal_casadi_over_10_s_in_each_mode(fmu, robot, mode):
    n = int(round((10.0 if robot is None else 2.0) / DT))  # another robot: 2 s (its FMU differs only in data)
    p = params.vector({"mode": mode}, robot)
    step = ctrl_step() if robot is None else ctrl_step(robot.knees)
    x = np.array(ctrl_init()(p)).ravel()
    s = Slave(fmu, f"ctrl{mode}")
    try:
        s.init({"mode": mode})
        worst = 0.0
        for k in range(n):
            u = ctrl_inputs(k * DT)
            x_next, y = step(x, u, p)
            x = np.array(x_next).ravel()
            s.set_inputs(u)
            s.fmu.doStep(k * DT, DT)
            y_fmu = s.outputs()
            worst = max(worst, float(np.max(np.abs(y_fmu - np.array(y).ravel()))))
        assert worst <= 1e-12
    finally:
        s.fmu.freeInstance()


def test_directional_derivative_of_torques_matches_finite_differences(fmu):
    s = Slave(fmu)
    try:
        s.init({"mode": 2})
        for k in range(300):
            s.set_inputs(ctrl_inputs(k * DT))
            s.fmu.doStep(k * DT, DT)
        outs = [f"tau[{i}]" for i in range(1, 13)] + ["K_imp[1]", "delta[1]"]
        knowns = ["q[2]", "dq[2]", "rpy[1]", "f_n[1]", "imp_K"]
        y_vr, k_vr = s.vrs(outs), s.vrs(knowns)
        state = s.fmu.getFMUstate()
        y0 = np.array(s.fmu.getReal(y_vr))
        for j, name in enumerate(knowns):
            seed = [0.0] * len(knowns)
            seed[j] = 1.0
            dy = np.array(s.fmu.getDirectionalDerivative(y_vr, k_vr, seed))
            h = 1e-6 * max(1.0, abs(s.get(name)))
            s.set(name, s.get(name) + h)
            fd = (np.array(s.fmu.getReal(y_vr)) - y0) / h
            s.fmu.setFMUstate(state)
            np.testing.assert_allclose(dy, fd, rtol=1e-4, atol=1e-4 * max(1.0, float(np.max(np.abs(dy)))))
    finally:
        s.fmu.freeInstance()


def test_fixed_parameter_after_init_and_out_of_range_input_are_rejected(fmu):
    from fmpy.fmi1 import FMICallException

    s = Slave(fmu)
    try:
        s.init()
        with pytest.raises(FMICallException) as e:
            s.set("period", 0.5)
        assert e.value.status == 3 and "fixed parameter" in s.log[-1][1]
        with pytest.raises(FMICallException) as e:
            s.set("f_n[2]", float("nan"))
        assert e.value.status == 2 and "f_n[2] = nan" in s.log[-1][1]
        s.set("radius", 2.0)  # tunable
        s.fmu.doStep(0.0, 5 * DT)
    finally:
        s.fmu.freeInstance()
