"""The toy FMU driven through fmpy: outputs vs CasADi, stepping policy, FMU state, derivatives, errors."""

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.fmi1 import FMICallException
from fmu_models import (
    TOY_DT,
    TOY_TABLE,
    Slave,
    built_toy_fmu,
    python_reference,
    start_params,
    toy_inputs,
)

DISCARD, ERROR = 2, 3


@pytest.fixture(scope="module")
def fmu():
    return built_toy_fmu()


@pytest.fixture
def slave(fmu):
    s = Slave(fmu)
    yield s
    s.fmu.freeInstance()


def _pindex(name):
    return TOY_TABLE.offset(name)[1]


@pytest.mark.parametrize("mode", [0, 1, 2])
def test_outputs_equal_casadi_over_10_s(slave, mode):
    n = int(round(10.0 / TOY_DT))
    u_seq = toy_inputs(np.arange(n) * TOY_DT)
    p = start_params()
    p[_pindex("mode")] = mode
    ref = python_reference(u_seq, p)
    slave.init({"mode": mode})
    ys = []
    for k in range(n):
        slave.set_inputs(u_seq[k])
        slave.fmu.doStep(k * TOY_DT, TOY_DT)
        ys.append(slave.outputs())
    np.testing.assert_allclose(np.array(ys), ref, rtol=0, atol=1e-12)
    assert slave.get("count") == n - 1  # the output of substep k is computed from x_k, x_k[2] = k


def test_outputs_valid_after_initialization(slave):
    slave.init({"r[1]": 0.3})
    u = np.array([0.3, 0.0, 0.0])
    ref = python_reference(u[None, :])[0]
    np.testing.assert_array_equal(slave.outputs(), ref)


def test_step_not_a_multiple_of_dt_carries_the_remainder(slave):
    slave.init()
    t = 0.0
    counts = []
    for h in [2.5 * TOY_DT, 2.5 * TOY_DT, 0.4 * TOY_DT, 0.7 * TOY_DT, 3 * TOY_DT]:
        slave.fmu.doStep(t, h)
        t += h
        # 'count' of the last substep is (substeps done - 1)
        counts.append(slave.get("count") + 1)
    assert counts == [2, 5, 5, 6, 9]
    assert slave.fmu.getRealStatus(2) == pytest.approx(t, abs=1e-15)  # fmi2LastSuccessfulTime


def test_outputs_follow_inputs_set_between_steps(slave):
    """Outputs are step(x_prev, u, p).y at the current u: direct feedthrough is visible at once."""
    slave.init()
    slave.fmu.doStep(0.0, 3 * TOY_DT)
    e_before, z_before = slave.get("e[1]"), slave.get("z")
    slave.set("r[1]", 1.0)
    assert slave.get("e[1]") == pytest.approx(e_before + 1.0 / 0.2, abs=1e-12)
    assert slave.get("z") == z_before  # no direct feedthrough


def _run(slave, k0, n):
    ys = []
    for k in range(k0, k0 + n):
        slave.set_inputs(toy_inputs(np.array([k * TOY_DT]))[0])
        slave.fmu.doStep(k * TOY_DT, TOY_DT)
        ys.append(slave.outputs())
    return np.array(ys)


def test_get_set_fmu_state_reproduces_bit_for_bit(fmu, slave):
    slave.init({"mode": 1})
    _run(slave, 0, 50)
    state = slave.fmu.getFMUState()
    first = _run(slave, 50, 100)
    slave.fmu.setFMUState(state)
    again = _run(slave, 50, 100)
    np.testing.assert_array_equal(first, again)

    blob = slave.fmu.serializeFMUState(state)
    slave.fmu.freeFMUState(state)
    fresh = Slave(fmu, "fresh")
    try:
        fresh.fmu.setFMUState(fresh.fmu.deserializeFMUState(blob))
        np.testing.assert_array_equal(_run(fresh, 50, 100), first)
    finally:
        fresh.fmu.freeInstance()


def test_deserialize_rejects_foreign_bytes(slave):
    slave.init()
    blob = bytearray(slave.fmu.serializeFMUState(slave.fmu.getFMUState()))
    with pytest.raises(FMICallException):
        slave.fmu.deserializeFMUState(bytes(blob[:-1]))
    blob[20] ^= 0xFF  # inside the GUID
    with pytest.raises(FMICallException):
        slave.fmu.deserializeFMUState(bytes(blob))
    assert any("not a serialized state" in m or "bytes, expected" in m for _, m in slave.log)


def test_directional_derivative_matches_finite_differences(slave):
    slave.init({"mode": 0, "limit": 100.0})
    _run(slave, 0, 20)
    outs = ["y[1]", "y[2]", "e[1]", "e[2]", "z"]
    knowns = ["r[1]", "r[2]", "d", "gain[1]", "gain[2]"]
    y_vr, k_vr = slave.vrs(outs), slave.vrs(knowns)
    state = slave.fmu.getFMUState()
    y0 = np.array(slave.fmu.getReal(y_vr))
    eps = 1e-6
    for j, name in enumerate(knowns):
        seed = np.zeros(len(knowns))
        seed[j] = 1.0
        dy = np.array(slave.fmu.getDirectionalDerivative(y_vr, k_vr, list(seed)))
        slave.set(name, slave.get(name) + eps)
        fd = (np.array(slave.fmu.getReal(y_vr)) - y0) / eps
        slave.fmu.setFMUState(state)
        np.testing.assert_allclose(dy, fd, atol=1e-6)
    assert any(abs(v) > 0 for v in slave.fmu.getDirectionalDerivative(y_vr[:1], k_vr[:1], [1.0]))
    with pytest.raises(FMICallException):  # a fixed parameter is not a known
        slave.fmu.getDirectionalDerivative(y_vr, [slave.vr["tau"]], [1.0])


def test_simulate_fmu_with_an_input_table(fmu):
    t = np.arange(0.0, 2.0 + TOY_DT / 2, TOY_DT)
    u = toy_inputs(t)
    signals = np.array(list(zip(t, u[:, 0], u[:, 1], u[:, 2], strict=True)),
                       dtype=[("time", float), ("r[1]", float), ("r[2]", float), ("d", float)])
    res = simulate_fmu(str(fmu.resolve()), stop_time=2.0, output_interval=TOY_DT, input=signals,
                       start_values={"mode": 1, "gain[2]": 1.5})
    assert len(res) == len(t)
    p = start_params()
    p[_pindex("mode")] = 1
    p[_pindex("gain") + 1] = 1.5
    ref = python_reference(u[:-1], p)
    np.testing.assert_allclose(res["y[1]"][1:], ref[:, 0], atol=1e-12)
    np.testing.assert_allclose(res["e[2]"][1:], ref[:, 3], atol=1e-12)


def _expect(slave, status, fragment, fn, *args):
    n = len(slave.log)
    with pytest.raises(FMICallException) as exc:
        fn(*args)
    assert exc.value.status == status
    assert any(fragment in m for _, m in slave.log[n:]), slave.log[n:]


def test_illegal_call_sequences_are_errors_with_a_log(slave):
    f = slave.fmu
    _expect(slave, ERROR, "not allowed in state Instantiated", f.doStep, 0.0, TOY_DT)
    _expect(slave, ERROR, "not allowed in state Instantiated", f.getReal, [0])
    _expect(slave, ERROR, "not allowed in state Instantiated", f.exitInitializationMode)
    slave.init()
    _expect(slave, ERROR, "not allowed in state StepComplete", f.enterInitializationMode)
    _expect(slave, ERROR, "not allowed in state StepComplete", f.setupExperiment)
    f.doStep(0.0, TOY_DT)
    _expect(slave, ERROR, "differs from the FMU time", f.doStep, 0.5, TOY_DT)
    _expect(slave, ERROR, "invalid communication step size", f.doStep, TOY_DT, -1.0)
    f.terminate()
    _expect(slave, ERROR, "not allowed in state Terminated", f.doStep, TOY_DT, TOY_DT)
    f.reset()
    slave.init()
    f.doStep(0.0, TOY_DT)  # usable again after reset


def test_bad_values_are_rejected_and_leave_the_instance_unchanged(slave):
    f = slave.fmu
    slave.init()
    f.doStep(0.0, TOY_DT)
    before = slave.outputs()
    vr_r = slave.vr["r[1]"]
    _expect(slave, DISCARD, "rejected r[1] = nan", f.setReal, [vr_r], [float("nan")])
    _expect(slave, DISCARD, "rejected d = inf", f.setReal, [slave.vr["d"]], [float("inf")])
    _expect(slave, DISCARD, "rejected r[2] = 11", f.setReal, [vr_r, vr_r + 1], [1.0, 11.0])
    _expect(slave, DISCARD, "rejected mode = 3", f.setInteger, [slave.vr["mode"]], [3])
    _expect(slave, ERROR, "fixed parameter", f.setReal, [slave.vr["tau"]], [0.5])
    _expect(slave, ERROR, "is an output", f.setReal, [slave.vr["y[1]"]], [0.0])
    _expect(slave, ERROR, "is of type Integer, not Real", f.setReal, [slave.vr["mode"]], [1.0])
    _expect(slave, ERROR, "unknown value reference", f.getReal, [10_000])
    np.testing.assert_array_equal(slave.outputs(), before)
    assert slave.get("r[1]") == 0.0  # the partially valid call above set nothing
    f.doStep(TOY_DT, TOY_DT)  # the instance is still usable
    slave.set("limit", 0.1)  # tunable parameters are settable in step mode
    assert abs(slave.get("y[1]")) <= 0.1


def test_non_applicable_functions_are_errors_with_a_log(slave):
    import ctypes

    f = slave.fmu
    slave.init()
    _expect(slave, ERROR, "canInterpolateInputs", f.setRealInputDerivatives, [0], [1], [0.0])
    _expect(slave, ERROR, "maxOutputDerivativeOrder", f.getRealOutputDerivatives, [slave.vr["y[1]"]], [1])
    _expect(slave, ERROR, "never runs asynchronously", f.cancelStep)
    lib = f.dll
    lib.fmi2SetTime.argtypes = [ctypes.c_void_p, ctypes.c_double]
    n = len(slave.log)
    assert lib.fmi2SetTime(f.component, ctypes.c_double(1.0)) == ERROR
    assert "Co-Simulation only" in slave.log[n][1]
    lib.fmi2DoStep.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int]
    assert lib.fmi2DoStep(None, 0.0, 0.01, 1) == ERROR  # NULL instance: no crash
    lib.fmi2GetReal.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t, ctypes.c_void_p]
    assert lib.fmi2GetReal(f.component, None, 2, None) == ERROR
    assert "is NULL" in slave.log[-1][1]


def test_wrong_guid_is_refused(fmu):
    s = Slave(fmu, "ok")
    s.fmu.freeInstance()
    s.md.guid = "{00000000-0000-0000-0000-000000000000}"
    from fmpy.fmi2 import FMU2Slave

    bad = FMU2Slave(guid=s.md.guid, unzipDirectory=s.unzip_dir, modelIdentifier="toy_filter", instanceName="bad")
    with pytest.raises(Exception, match="Failed to instantiate"):
        bad.instantiate(callbacks=s._cb)
    assert any("does not match" in m for _, m in s.log)


def test_instances_are_independent(fmu):
    a, b = Slave(fmu, "a"), Slave(fmu, "b")
    try:
        a.init({"mode": 0})
        b.init({"mode": 2, "x_init[1]": 3.0})
        ya = _run(a, 0, 30)
        yb = _run(b, 0, 30)
        p = start_params()
        np.testing.assert_allclose(ya, python_reference(toy_inputs(np.arange(30) * TOY_DT), p), atol=1e-12)
        p[_pindex("mode")], p[_pindex("x_init")] = 2, 3.0
        np.testing.assert_allclose(yb, python_reference(toy_inputs(np.arange(30) * TOY_DT), p), atol=1e-12)
    finally:
        a.fmu.freeInstance()
        b.fmu.freeInstance()
