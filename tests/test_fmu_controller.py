"""The controller FMU quadturn_ctrl against the CasADi evaluation of ctrl_step: HUNTER's, and each
example-robot-data robot's (its own geometry, defaults and knee directions) when that package is installed."""

import struct

import numpy as np
import pytest
from fmu_models import Slave
from fmu_robots import ROBOTS, ctrl_inputs, description

from quadturn.controller import params
from quadturn.controller.step import ctrl_init, ctrl_step
from quadturn.controller.variables import DT
from quadturn.fmu.controller_fmu import CONTROLLER_ID, build_controller_fmu, controller_fmu
from quadturn.fmu.validation import validate


@pytest.fixture(scope="module", params=ROBOTS)
def robot(request):
    return description(request.param)


@pytest.fixture(scope="module")
def fmu(robot):
    return controller_fmu(robot=robot)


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
            u = ctrl_inputs(k * DT, robot)
            x_next, y = step(x, u, p)
            x = np.array(x_next).ravel()
            s.set_inputs(u)
            s.fmu.doStep(k * DT, DT)
            y_fmu = s.outputs()
            worst = max(worst, float(np.max(np.abs(y_fmu - np.array(y).ravel()))))
        assert worst <= 1e-12
    finally:
        s.fmu.freeInstance()


def test_directional_derivative_of_torques_matches_finite_differences(fmu, robot):
    s = Slave(fmu)
    try:
        s.init({"mode": 2})
        for k in range(300):
            s.set_inputs(ctrl_inputs(k * DT, robot))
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


def _state(s):
    st = s.fmu.getFMUstate()
    try:
        return bytes(s.fmu.serializeFMUstate(st))
    finally:
        s.fmu.freeFMUstate(st)


def _steps(s, k0, n, robot):
    ys = []
    for k in range(k0, k0 + n):
        s.set_inputs(ctrl_inputs(k * DT, robot))
        s.fmu.doStep(k * DT, DT)
        ys.append(s.outputs())
    return np.array(ys)


def test_a_saved_state_continues_bit_for_bit_and_bad_states_calls_and_values_are_refused(fmu, robot):
    """getFMUstate / serialize / deserialize mid-trot: the restored instance and a twin restored from the bytes
    continue exactly as the original did; a truncated, a bit-flipped and another FMU's state, a step before
    initialization and a NaN input are refused with a log line and leave the state byte-identical."""
    from fmpy.fmi1 import FMICallException

    a, twin, fresh = Slave(fmu, "a"), Slave(fmu, "twin"), Slave(fmu, "fresh")
    try:
        for s in (a, twin):
            s.init({"mode": 1})
        _steps(a, 0, 400, robot)
        blob = _state(a)
        magic, version, size = struct.unpack("<III", blob[:12])
        assert (magic, version, len(blob)) == (0x51544653, 2, 12 + 64 + size + 8)
        ahead = _steps(a, 400, 300, robot)
        assert np.ptp(ahead[:, 0]) > 0  # the torques move
        a.fmu.setFMUstate(a.fmu.deSerializeFMUstate(blob))
        twin.fmu.setFMUstate(twin.fmu.deSerializeFMUstate(blob))
        assert _state(a) == _state(twin) == blob
        again, other = _steps(a, 400, 300, robot), _steps(twin, 400, 300, robot)
        assert again.tobytes() == ahead.tobytes() == other.tobytes()

        def refused(s, fragment, fn, *args, status=3):
            before, n = _state(s), len(s.log)
            with pytest.raises(FMICallException) as e:
                fn(*args)
            assert e.value.status == status and any(fragment in m for _, m in s.log[n:]), s.log[n:]
            assert _state(s) == before

        flipped = bytearray(blob)
        flipped[100] ^= 0x10
        refused(a, "checksum mismatch", a.fmu.deSerializeFMUstate, bytes(flipped))
        refused(a, f"{len(blob) - 1} bytes, expected {len(blob)}", a.fmu.deSerializeFMUstate, blob[:-1])
        if robot is not None:  # HUNTER's state: same layout, another FMU
            hunter = Slave(controller_fmu(), "hunter")
            try:
                hunter.init()
                refused(a, "not a serialized state of this FMU", a.fmu.deSerializeFMUstate, _state(hunter))
            finally:
                hunter.fmu.freeInstance()
        refused(fresh, "not allowed in state Instantiated", fresh.fmu.doStep, 0.0, DT)
        refused(a, "f_n[3] = nan", a.fmu.setReal, a.vrs(["f_n[3]"]), [float("nan")], status=2)  # discard
    finally:
        for s in (a, twin, fresh):
            s.fmu.freeInstance()
