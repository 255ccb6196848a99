"""The FMI 3.0 Co-Simulation FMU: validation, equality with the FMI 2.0 FMU, derivatives, refusals, the master."""

import ctypes
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmu_models import TOY_DT, built_toy_fmu
from fmu_robots import ROBOTS, ctrl_inputs, description

from quadturn.controller.step import TABLE
from quadturn.controller.variables import DT
from quadturn.fmu.controller_fmu import controller_fmu
from quadturn.fmu.modeldescription import fmi3_value_references
from quadturn.fmu.validation import info, validate

OK, WARNING, DISCARD, ERROR = range(4)
MODES = (0, 1, 2)


@pytest.fixture(scope="module", params=ROBOTS)
def robot_name(request):
    """HUNTER, and each example-robot-data robot (slow): the tests of the controller FMUs run on each robot's."""
    return request.param


@pytest.fixture(scope="module")
def robot(robot_name):
    return description(robot_name)


@pytest.fixture(scope="module")
def ctrl2(robot):
    return controller_fmu(fmi_version=2, robot=robot)


@pytest.fixture(scope="module")
def ctrl3(robot):
    return controller_fmu(fmi_version=3, robot=robot)


class Slave3:
    """An fmpy FMU3Slave with a capturing logger and name-based access to whole arrays."""

    def __init__(self, fmu, name="inst"):
        from fmpy import extract, read_model_description
        from fmpy.fmi3 import FMU3Slave

        self.md = read_model_description(str(fmu))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.log: list[tuple[int, str]] = []
        self.fmu = FMU3Slave(guid=self.md.guid, unzipDirectory=extract(str(fmu)),
                             modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        self.fmu.instantiate(logMessage=lambda env, status, cat, msg: self.log.append((status, msg.decode())))

    def init(self, params=None):
        for k, v in (params or {}).items():
            (self.fmu.setInt32 if isinstance(v, int) else self.fmu.setFloat64)([self.vr[k]], [v])
        self.fmu.enterInitializationMode(startTime=0.0)
        self.fmu.exitInitializationMode()

    def call(self, fname, *args):
        """The raw status of an fmi3 call (fmpy raises on errors)."""
        return getattr(self.fmu.dll, fname)(self.fmu.component, *args)

    def close(self):
        self.fmu.freeInstance()  # unloads the library too


def _vrs(names):
    return (ctypes.c_uint * len(names))(*names)


def _f64(values):
    return (ctypes.c_double * len(values))(*values)


def test_toy_and_controller_fmi3_validate_with_no_problems(ctrl3):
    from fmpy.validation import validate_fmu

    for fmu in (built_toy_fmu(3), ctrl3):
        assert validate_fmu(str(fmu)) == []
        assert validate(fmu) == []
        with zipfile.ZipFile(fmu) as zf:
            names = zf.namelist()
            md = zf.read("modelDescription.xml").decode()
        assert "binaries/x86_64-linux/quadturn_ctrl.so" in names or "binaries/x86_64-linux/toy_filter.so" in names
        assert "sources/buildDescription.xml" in names and "sources/cs_core.c" in names
        assert 'providesAdjointDerivatives="true"' in md and 'canHandleVariableCommunicationStepSize="true"' in md
    text = info(ctrl3)
    assert "FMI 3.0 Co-Simulation" in text and "q[12]: Float64 [rad]" in text and "mode: Int32" in text
    assert 'displayUnit="deg"' in zipfile.ZipFile(ctrl3).read("modelDescription.xml").decode()


def test_value_references_are_one_table_with_the_fmi2_fmu(ctrl2, ctrl3):
    from fmpy import read_model_description

    md2, md3 = read_model_description(str(ctrl2)), read_model_description(str(ctrl3))
    vrs = fmi3_value_references(TABLE)
    by_name = {v.name: v for v in md3.modelVariables}
    assert by_name["time"].causality == "independent" and by_name["time"].valueReference == 0
    for v in TABLE.variables:
        v3 = by_name[v.name]
        assert v3.valueReference == vrs[v.name]
        assert [d.start for d in v3.dimensions] == ([v.size] if v.size > 1 else [])
        assert v3.type == {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean"}[v.type]
    assert len(md2.modelVariables) == sum(v.size for v in TABLE.variables)


def _run(fmu, version, mode, n_steps, scalar=False, robot=None):
    """Outputs (n_steps x ny) of the controller FMU under ctrl_inputs, through fmpy (``scalar``: the FMI 3.0 FMU
    whose variables are the FMI 2.0 scalars)."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    from fmpy.fmi3 import FMU3Slave

    md = read_model_description(str(fmu))
    cls = FMU2Slave if version == 2 else FMU3Slave
    s = cls(guid=md.guid, unzipDirectory=extract(str(fmu)), modelIdentifier="quadturn_ctrl", instanceName="c")
    s.instantiate()
    vr = {v.name: v.valueReference for v in md.modelVariables}
    if version == 2 or scalar:
        ins = [vr[n] for v in TABLE.of("input") for n in v.scalar_names()]
        outs = [vr[n] for v in TABLE.of("output") for n in v.scalar_names()]
    else:
        ins = [vr[v.name] for v in TABLE.of("input")]
        outs = [vr[v.name] for v in TABLE.of("output")]
    if version == 2:
        s.setInteger([vr["mode"]], [mode])
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
    else:
        s.setInt32([vr["mode"]], [mode])
        s.enterInitializationMode(startTime=0.0)
    s.exitInitializationMode()
    n_out = TABLE.size("output")
    rows = np.empty((n_steps, n_out))
    for k in range(n_steps):
        u = list(ctrl_inputs(k * DT, robot))
        if version == 2:
            s.setReal(ins, u)
            s.doStep(k * DT, DT)
            rows[k] = s.getReal(outs)
        else:
            s.setFloat64(ins, u)
            s.doStep(k * DT, DT)
            rows[k] = s.getFloat64(outs, nValues=n_out)
    s.terminate()
    s.freeInstance()  # unloads the library too
    return rows


@pytest.mark.parametrize("mode", MODES)
def test_fmi3_outputs_equal_fmi2_bit_for_bit_over_10_s(ctrl2, ctrl3, robot, mode):
    n = round(10.0 / DT)
    a, b = _run(ctrl2, 2, mode, n, robot=robot), _run(ctrl3, 3, mode, n, robot=robot)
    assert a.tobytes() == b.tobytes()
    assert np.ptp(a[:, 0]) > 0  # the torques move


@pytest.fixture(scope="module")
def ctrl3s(robot):
    return controller_fmu(fmi_version=3, scalar=True, robot=robot)


def test_scalar_fmi3_fmu_declares_the_fmi2_scalars(ctrl2, ctrl3, ctrl3s):
    """``--scalar``: one FMI 3.0 scalar per array element, with the FMI 2.0 FMU's names, types' FMI 3.0
    spelling, units, ranges and starts; value references 1, 2, ... in FMI 2.0 order (0 is time); no Dimension."""
    from fmpy import read_model_description

    assert validate(ctrl3s) == []
    md2, md3 = read_model_description(str(ctrl2)), read_model_description(str(ctrl3s))
    assert md3.fmiVersion == "3.0" and md3.guid not in (md2.guid, read_model_description(str(ctrl3)).guid)
    assert md3.modelVariables[0].name == "time" and md3.modelVariables[0].unit == "s"
    v3 = [v for v in md3.modelVariables if v.name != "time"]
    assert [v.name for v in v3] == [v.name for v in md2.modelVariables]
    assert [v.valueReference for v in v3] == [v.valueReference + 1 for v in md2.modelVariables]
    fmi3_type = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean"}
    for a, b in zip(md2.modelVariables, v3, strict=True):
        assert (b.type, b.unit, b.min, b.max, b.start, b.causality, b.variability, b.dimensions) == (
            fmi3_type[a.type], a.unit, a.min, a.max, a.start, a.causality, a.variability, [])
    deps2 = {o.variable.name: sorted(d.name for d in o.dependencies) for o in md2.outputs}
    deps3 = {o.variable.name: sorted(d.name for d in o.dependencies) for o in md3.outputs}
    assert deps3 == deps2 and sum(map(len, deps3.values())) > 0


@pytest.mark.parametrize("mode", MODES)
def test_scalar_fmi3_outputs_equal_the_array_fmu_bit_for_bit_over_10_s(ctrl3, ctrl3s, robot, mode):
    n = round(10.0 / DT)
    a, b = _run(ctrl3, 3, mode, n, robot=robot), _run(ctrl3s, 3, mode, n, scalar=True, robot=robot)
    assert a.tobytes() == b.tobytes()
    assert np.ptp(a[:, 0]) > 0


def test_simulate_fmu_runs_both_versions_with_equal_results(ctrl2, ctrl3):
    from fmpy import simulate_fmu

    kw = {"stop_time": 10.0, "output_interval": 0.01, "start_values": {"mode": 1, "radius": 2.0}}
    r2, r3 = simulate_fmu(str(ctrl2), **kw), simulate_fmu(str(ctrl3), **kw)
    assert len(r2) == len(r3) == 1001
    for v in TABLE.of("output"):
        col3 = r3[v.name].reshape(len(r3), -1)
        col2 = np.column_stack([r2[n] for n in v.scalar_names()])
        assert col2.astype(float).tobytes() == col3.astype(float).tobytes(), v.name


def _knowns_unknowns():
    knowns = [v for v in TABLE.of("input")] + [v for v in TABLE.of("parameter")
                                                if v.type == "Real" and v.fmi_variability == "tunable"]
    unknowns = [v for v in TABLE.of("output") if v.type == "Real"]
    return knowns, unknowns


def test_directional_and_adjoint_derivatives_agree_and_match_finite_differences(ctrl3, robot):
    vrs = fmi3_value_references(TABLE)
    knowns, unknowns = _knowns_unknowns()
    kv, uv = [vrs[v.name] for v in knowns], [vrs[v.name] for v in unknowns]
    nk, nu = sum(v.size for v in knowns), sum(v.size for v in unknowns)
    s = Slave3(ctrl3)
    try:
        # the balance terms switched on: at their default of 0 each is off, a kink the derivative cannot see across
        s.init({"mode": 2, "load_ff": 0.5, "pitch_level": 0.2})
        ins = [vrs[v.name] for v in TABLE.of("input")]
        for k in range(700):
            s.fmu.setFloat64(ins, list(ctrl_inputs(k * DT, robot)))
            s.fmu.doStep(k * DT, DT)
        s.fmu.setFloat64([vrs["f_n"]], [40.0, 55.0, 70.0, 85.0])  # away from the kink of a foot off the ground
        rng = np.random.default_rng(16)
        x0 = np.array(s.fmu.getFloat64(kv, nValues=nk))
        y0 = np.array(s.fmu.getFloat64(uv, nValues=nu))
        for _ in range(5):
            u, v = rng.standard_normal(nk), rng.standard_normal(nu)
            ju = np.array(s.fmu.getDirectionalDerivative(uv, kv, list(u), nSensitivity=nu))
            jtv = np.array(s.fmu.getAdjointDerivative(uv, kv, list(v), nSensitivity=nk))
            lhs, rhs = float(v @ ju), float(jtv @ u)
            assert lhs == pytest.approx(rhs, rel=1e-10, abs=1e-10 * float(np.abs(v).sum() * np.abs(ju).max()))
        offset = 0
        for var in knowns:  # finite differences, one known element at a time (central, relative step 1e-6)
            for i in range(var.size):
                seed = np.zeros(nk)
                seed[offset + i] = 1.0
                col = np.array(s.fmu.getDirectionalDerivative(uv, kv, list(seed), nSensitivity=nu))
                row_sum = np.array(s.fmu.getAdjointDerivative(uv, kv, [1.0] * nu, nSensitivity=nk))[offset + i]
                assert row_sum == pytest.approx(col.sum(), rel=1e-12, abs=1e-12 * max(1.0, np.abs(col).sum()))
                h = 1e-6 * max(1.0, abs(x0[offset + i]))
                # central where the variable's range allows it, one-sided at a bound (a parameter at its min of 0)
                ends = (min(x0[offset + i] + h, var.max), max(x0[offset + i] - h, var.min))
                ys = []
                for end in ends:
                    s.fmu.setFloat64(kv, list(x0 + (end - x0[offset + i]) * seed))
                    ys.append(np.array(s.fmu.getFloat64(uv, nValues=nu)))
                s.fmu.setFloat64(kv, list(x0))
                fd = (ys[0] - ys[1]) / (ends[0] - ends[1])
                np.testing.assert_allclose(col, fd, rtol=1e-3, atol=1e-3 * max(1.0, float(np.abs(col).max())),
                                           err_msg=var.name)
            offset += var.size
        assert np.array_equal(np.array(s.fmu.getFloat64(uv, nValues=nu)), y0)
    finally:
        s.close()


def test_toy_adjoint_is_the_transpose_of_the_directional_derivative():
    s = Slave3(built_toy_fmu(3))
    try:
        s.init()
        r, d, gain = s.vr["r"], s.vr["d"], s.vr["gain"]
        y, e, z = s.vr["y"], s.vr["e"], s.vr["z"]
        s.fmu.setFloat64([r], [0.3, -0.2])
        s.fmu.doStep(0.0, TOY_DT)
        jac = np.array([s.fmu.getDirectionalDerivative([y, e, z], [r, d, gain], list(col), nSensitivity=5)
                        for col in np.eye(5)]).T
        jt = np.array([s.fmu.getAdjointDerivative([y, e, z], [r, d, gain], list(row), nSensitivity=5)
                       for row in np.eye(5)])
        np.testing.assert_array_equal(jac, jt)  # rows of J from the adjoint, columns from the forward mode
        assert jac[4].tolist() == [0.0] * 5  # z = 2 x2 has no direct feedthrough
    finally:
        s.close()


def test_bad_values_illegal_sequences_and_wrong_token_are_refused_with_a_log_line():
    from fmpy import extract, read_model_description
    from fmpy.fmi1 import FMICallException
    from fmpy.fmi3 import FMU3Slave

    fmu = built_toy_fmu(3)
    s = Slave3(fmu)
    try:
        r, tau, mode, enable, y = (s.vr[n] for n in ("r", "tau", "mode", "enable", "y"))

        def refused(status, fragment, fname, *args):
            n = len(s.log)
            assert s.call(fname, *args) == status
            assert any(fragment in m for _, m in s.log[n:]), s.log[n:]

        refused(ERROR, "not allowed in state Instantiated", "fmi3DoStep", 0.0, TOY_DT, True,
                *(ctypes.byref(ctypes.c_bool()) for _ in range(3)), ctypes.byref(ctypes.c_double()))
        refused(ERROR, "not allowed in state Instantiated", "fmi3GetFloat64", _vrs([y]), 1, _f64([0, 0]), 2)
        refused(ERROR, "not allowed in state Instantiated", "fmi3ExitInitializationMode")
        refused(DISCARD, "rejected r[1] = nan", "fmi3SetFloat64", _vrs([r]), 1, _f64([float("nan"), 0.0]), 2)
        refused(DISCARD, "rejected tau = 1000", "fmi3SetFloat64", _vrs([tau]), 1, _f64([1000.0]), 1)
        refused(DISCARD, "rejected mode = 7", "fmi3SetInt32", _vrs([mode]), 1, (ctypes.c_int32 * 1)(7), 1)
        refused(ERROR, "values has 1 values, the variables have 2", "fmi3SetFloat64", _vrs([r]), 1, _f64([1.0]), 1)
        refused(ERROR, "unknown value reference 99", "fmi3SetFloat64", _vrs([99]), 1, _f64([1.0]), 1)
        refused(ERROR, "is of type Int32, not Float64", "fmi3SetFloat64", _vrs([mode]), 1, _f64([1.0]), 1)
        refused(ERROR, "time is the independent variable", "fmi3SetFloat64", _vrs([0]), 1, _f64([1.0]), 1)
        refused(ERROR, "is an output", "fmi3SetFloat64", _vrs([y]), 1, _f64([0.0, 0.0]), 2)
        refused(ERROR, "no Event Mode", "fmi3EnterEventMode")
        refused(ERROR, "argument values is NULL", "fmi3SetFloat64", _vrs([r]), 1, None, 2)
        refused(ERROR, "is before startTime", "fmi3EnterInitializationMode", False, 0.0, 1.0, True, 0.5)
        s.fmu.setBoolean([enable], [False])
        s.init()
        refused(ERROR, "fixed parameter", "fmi3SetFloat64", _vrs([tau]), 1, _f64([0.5]), 1)
        refused(ERROR, "differs from the FMU time", "fmi3DoStep", 1.0, TOY_DT, True,
                *(ctypes.byref(ctypes.c_bool()) for _ in range(3)), ctypes.byref(ctypes.c_double()))
        refused(ERROR, "an output argument", "fmi3DoStep", 0.0, TOY_DT, True, None, None, None, None)
        assert s.fmu.getFloat64([0]) == [0.0] and s.fmu.getBoolean([s.vr["active"]]) == [False]
        s.fmu.doStep(0.0, 3 * TOY_DT)
        assert s.fmu.getFloat64([0]) == [pytest.approx(3 * TOY_DT)] and s.fmu.getInt32([s.vr["count"]]) == [2]
        state = s.fmu.getFMUState()
        blob = s.fmu.serializeFMUState(state)
        bad = bytearray(blob)
        bad[100] ^= 1
        n = len(s.log)
        with pytest.raises(FMICallException):
            s.fmu.deserializeFMUState(bytes(bad))
        assert any("checksum mismatch" in m for _, m in s.log[n:])
        s.fmu.doStep(3 * TOY_DT, TOY_DT)
        s.fmu.setFMUState(s.fmu.deserializeFMUState(blob))
        assert s.fmu.getInt32([s.vr["count"]]) == [2]
        s.fmu.freeFMUState(state)
    finally:
        s.close()

    md = read_model_description(str(fmu))
    other = FMU3Slave(guid="{00000000-0000-0000-0000-000000000000}", unzipDirectory=extract(str(fmu)),
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName="wrong")
    log = []
    with pytest.raises(Exception, match="Failed to instantiate"):
        other.instantiate(logMessage=lambda env, status, cat, msg: log.append(msg.decode()))
    assert any("instantiation token" in m and "does not match" in m for m in log), log
    other.freeLibrary()


HOST_C = r"""
#include <dlfcn.h>
#include <malloc.h>
#include <stdio.h>
#include <string.h>
#include "fmi3Functions.h"

static int n_logged = 0;
static void logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message) {
    (void)env; (void)status; (void)category; (void)message;
    n_logged++;
}

#define LOAD(name) name##TYPE *name = (name##TYPE *)dlsym(lib, #name); if (!name) return 10;

int main(int argc, char **argv) {
    void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    const char *token = argv[2];
    fmi3ValueReference vr_r = 1, vr_y = 9, vr_count = 11;
    fmi3Boolean ev, term, early;
    fmi3Float64 last, r[2], y[2];
    fmi3Int32 count;
    size_t before = 0, after;
    int k;
    if (!lib) { fprintf(stderr, "%s\n", dlerror()); return 3; }
    LOAD(fmi3InstantiateCoSimulation) LOAD(fmi3EnterInitializationMode) LOAD(fmi3ExitInitializationMode)
    LOAD(fmi3SetFloat64) LOAD(fmi3GetFloat64) LOAD(fmi3GetInt32) LOAD(fmi3DoStep) LOAD(fmi3Terminate)
    LOAD(fmi3FreeInstance)
    if (fmi3InstantiateCoSimulation("x", "wrong", "", 0, 0, 0, 0, NULL, 0, NULL, logger, NULL) || n_logged != 1)
        return 20;
    fmi3Instance a = fmi3InstantiateCoSimulation("host", token, "", 0, 0, 0, 0, NULL, 0, NULL, logger, NULL);
    if (!a) return 21;
    if (fmi3DoStep(a, 0.0, 0.01, 1, &ev, &term, &early, &last) != fmi3Error) return 22;
    if (fmi3EnterInitializationMode(a, 0, 0.0, 0.0, 1, 100.0) != fmi3OK) return 23;
    if (fmi3ExitInitializationMode(a) != fmi3OK) return 24;
    for (k = 0; k < N_STEPS; k++) {
        r[0] = 0.001 * k; r[1] = -0.5 + 0.0005 * k;
        if (fmi3SetFloat64(a, &vr_r, 1, r, 2) != fmi3OK) return 25;
        if (fmi3DoStep(a, k * 0.01, 0.01, 1, &ev, &term, &early, &last) != fmi3OK || ev || term || early) return 26;
        if (fmi3GetFloat64(a, &vr_y, 1, y, 2) != fmi3OK) return 27;
        printf("%.17g %.17g\n", y[0], y[1]);
    }
    if (fmi3GetInt32(a, &vr_count, 1, &count, 1) != fmi3OK || count != N_STEPS - 1) return 28;
    if (fmi3Terminate(a) != fmi3OK) return 29;
    fmi3FreeInstance(a);
    for (k = 0; k < 10 + N_CYCLES; k++) { /* the heap in use after 10 warm-up cycles and after all */
        fmi3Instance b;
        if (k == 10) before = mallinfo2().uordblks;
        b = fmi3InstantiateCoSimulation("cycle", token, "", 0, 0, 0, 0, NULL, 0, NULL, logger, NULL);
        if (!b || fmi3EnterInitializationMode(b, 0, 0.0, 0.0, 0, 0.0) != fmi3OK) return 30;
        fmi3FreeInstance(b);
    }
    after = mallinfo2().uordblks;
    fprintf(stderr, "heap %zu -> %zu\n", before, after);
    return after == before ? 0 : 31;
}
"""


def test_c_host_runs_1000_steps_through_fmi3_calls_only_and_matches_the_fmi2_fmu(tmp_path):
    from fmpy import extract, read_model_description

    from quadturn.fmu.build import fmi_headers_dir

    fmu3, fmu2 = built_toy_fmu(3), built_toy_fmu(2)
    md = read_model_description(str(fmu3))
    assert {v.name: v.valueReference for v in md.modelVariables}["y"] == 9
    (tmp_path / "host.c").write_text(HOST_C)
    res = subprocess.run(["gcc", "-std=c99", "-O1", "-Wall", "-Werror", "-DN_STEPS=1000", "-DN_CYCLES=1000",
                          f"-I{fmi_headers_dir()}", "-o", "host", "host.c", "-ldl"], cwd=tmp_path, capture_output=True,
                         text=True)
    assert res.returncode == 0, res.stderr
    lib = f"{extract(str(fmu3))}/binaries/x86_64-linux/toy_filter.so"
    run = subprocess.run([str(tmp_path / "host"), lib, md.guid], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, (run.returncode, run.stderr)
    got = np.array([[float(x) for x in line.split()] for line in run.stdout.splitlines()])

    from fmu_models import Slave

    s = Slave(fmu2)
    try:
        s.fmu.setupExperiment(startTime=0.0)
        s.fmu.enterInitializationMode()
        s.fmu.exitInitializationMode()
        want = []
        for k in range(1000):
            s.fmu.setReal([s.vr["r[1]"], s.vr["r[2]"]], [0.001 * k, -0.5 + 0.0005 * k])
            s.fmu.doStep(k * 0.01, 0.01)
            want.append(s.fmu.getReal([s.vr["y[1]"], s.vr["y[2]"]]))
    finally:
        s.fmu.freeInstance()
    assert got.shape == (1000, 2) and got.tobytes() == np.array(want).tobytes()


@pytest.mark.skipif(shutil.which("valgrind") is None, reason="valgrind not installed")
def test_c_host_is_clean_under_valgrind(tmp_path):
    from fmpy import extract, read_model_description

    from quadturn.fmu.build import fmi_headers_dir

    fmu3 = built_toy_fmu(3)
    md = read_model_description(str(fmu3))
    (tmp_path / "host.c").write_text(HOST_C)
    subprocess.run(["gcc", "-std=c99", "-g", "-DN_STEPS=50", "-DN_CYCLES=20", f"-I{fmi_headers_dir()}", "-o", "host",
                    "host.c", "-ldl"], cwd=tmp_path, check=True)
    lib = f"{extract(str(fmu3))}/binaries/x86_64-linux/toy_filter.so"
    run = subprocess.run(["valgrind", "--error-exitcode=99", "--leak-check=full", "--errors-for-leak-kinds=definite",
                          str(tmp_path / "host"), lib, md.guid], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-3000:]


def test_master_slave_partial_array_sets_and_reads_match_fmi2(ctrl2, ctrl3, robot):
    """slave.Slave: partial array sets (one element), events' read-modify-write and reads of any type."""
    from quadturn.controller import params
    from quadturn.master.slave import Model, Slave

    kp0 = params.defaults(robot)["kp"]
    results = []
    for fmu in (ctrl2, ctrl3):
        m = Model(fmu)
        s = Slave(m, "ctrl")
        try:
            kp = m.lookup("kp")
            assert s.write([kp.scalars[1]], [250.0]) == OK
            assert s.write([m.scalars["mode"]], [1]) == OK
            s.initialize(0.0, 1.0)
            assert s.read(list(kp.scalars)) == [kp0[0], 250.0, kp0[2]]
            assert s.write([m.scalars["f_n[3]"]], [float("nan")]) == DISCARD
            assert s.write([m.scalars["f_n[3]"]], [50.0]) == OK
            buf = (ctypes.c_double * 1)()
            for k in range(50):
                assert s.do_step(s.c, k * DT, DT, 1) == OK
            vec = [sc for name in ("tau", "comp_stage", "ik_clamped", "mode", "f_n") for sc in m.lookup(name).scalars]
            results.append(s.read(vec))
            assert s.get_real(s.c, (ctypes.c_uint * 1)(m.scalars["tau[1]"].vr), 1, buf) == OK
        finally:
            s.close()
    assert results[0] == results[1]


def test_quadturn_run_gives_the_same_timeseries_with_either_fmu(tmp_path, ctrl2, ctrl3, robot_name, robot):
    from quadturn.controller import params

    kp = [f"{v:.6g}" for v in np.array(params.defaults(robot)["kp"]) * [280 / 300, 310 / 300, 1.0]]
    out = {}
    for version, fmu in ((2, ctrl2), (3, ctrl3)):
        folder = tmp_path / f"fmi{version}"
        res = subprocess.run([str(Path(sys.executable).with_name("quadturn")), "run", "flat_turn", "--quiet",
                              "--no-report", "--set", "duration=2", "--set", f"fmus.ctrl.path={fmu}",
                              "--set", f"robot.model={robot_name}",
                              "--set", f"fmus.ctrl.parameters.kp=[{', '.join(kp)}]", "--out", str(folder)],
                             capture_output=True, text=True, timeout=600)
        assert res.returncode == 0, res.stderr
        out[version] = (folder / "timeseries.csv").read_bytes()
    assert out[2] == out[3] and len(out[2]) > 1000


@pytest.mark.slow
def test_cli_builds_validates_and_describes_both_versions(tmp_path):
    from quadturn.fmu.cli import main

    assert main(["build", "--fmi", "3", "--out", str(tmp_path)]) == 0
    assert main(["build", "--out", str(tmp_path)]) == 0
    assert main(["build", "--fmi", "3", "--scalar", "--out", str(tmp_path)]) == 0
    assert main(["build", "--scalar", "--out", str(tmp_path)]) == 2  # FMI 2.0 is scalar already
    assert sorted(p.name for p in tmp_path.iterdir()) == ["quadturn_ctrl-fmi3-scalar.fmu", "quadturn_ctrl-fmi3.fmu",
                                                          "quadturn_ctrl.fmu"]
    for path in tmp_path.iterdir():
        assert main(["validate", str(path)]) == 0
        assert main(["info", str(path)]) == 0
    assert main(["validate", "--fmi", "3"]) == 0
