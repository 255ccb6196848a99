"""Third-party FMI 2.0 masters. libcosim (the Open Simulation Platform's co-simulation library, through
``libcosimpy``) runs the controller FMU for 10 s with outputs equal to fmpy's bit for bit, and a two-FMU system
(controller -> the probe FMU of tests/test_master.py) whose connections carry the controller's outputs exactly;
ecos (``ecospy``) runs it for 10 s bit-equal to fmpy too."""

import importlib.util

import numpy as np
import pytest
from fmu_robots import ctrl_inputs
from test_master import build_probe

from quadturn.controller.variables import DT
from quadturn.fmu.controller_fmu import controller_fmu

pytestmark = pytest.mark.slow  # 10 s runs in third-party masters: scripts/test.sh --all, .ci/run


def _ecos():
    """ecospy's classes, or the reason it cannot be used here."""
    try:
        from ecospy import EcosSimulation, EcosSimulationStructure
    except ImportError:
        return "ecospy (PyPI, the test extra) not installed"
    except OSError as e:  # its library loads at import: libtbb.so.12 (Debian libtbb12) missing, say
        return f"ecospy's library cannot be loaded ({e})"
    return EcosSimulation, EcosSimulationStructure


needs_libcosim = pytest.mark.skipif(importlib.util.find_spec("libcosimpy") is None,
                                    reason="libcosimpy (PyPI, the test extra) not installed")

STEPS = round(10.0 / DT)


def _execution():
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level

    log_output_level(CosimLogLevel.ERROR)  # its default traces every FMI call
    return CosimExecution.from_step_size(round(DT * 1e9))  # nanoseconds


def _vrs(md, causality):
    return [v.valueReference for v in md.modelVariables if v.causality == causality and v.type == "Real"]


def _fmpy_outputs(fmu, n):
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(fmu))
    s = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(fmu)), modelIdentifier="quadturn_ctrl",
                  instanceName="ref")
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    ins, outs = _vrs(md, "input"), _vrs(md, "output")
    rows = []
    for k in range(n):
        s.setReal(ins, list(ctrl_inputs(k * DT)))
        s.doStep(k * DT, DT)
        rows.append(s.getReal(outs))
    s.terminate()
    s.freeInstance()
    return np.array(rows)


def _run(execution, ctrl, n, probe=None):
    """Step ``execution`` n times, overriding the controller's inputs before each step; (controller outputs,
    probe outputs) after each step."""
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver

    index, md = ctrl
    manipulator = CosimManipulator.create_override()
    execution.add_manipulator(manipulator)
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    ins, outs = _vrs(md, "input"), _vrs(md, "output")
    ys, ps = [], []
    for k in range(n):
        manipulator.slave_real_values(index, ins, list(ctrl_inputs(k * DT)))
        assert execution.step()
        ys.append(observer.last_real_values(index, outs))
        if probe is not None:
            ps.append(observer.last_real_values(probe[0], probe[1]))
    return np.array(ys), np.array(ps)


@needs_libcosim
def test_libcosim_runs_the_controller_fmu_for_10_s_bit_equal_to_fmpy():
    from fmpy import read_model_description
    from libcosimpy.CosimSlave import CosimLocalSlave

    fmu = controller_fmu()
    md = read_model_description(str(fmu))
    ex = _execution()
    index = ex.add_local_slave(CosimLocalSlave(fmu_path=str(fmu), instance_name="ctrl"))
    got, _ = _run(ex, (index, md), STEPS)
    want = _fmpy_outputs(fmu, STEPS)
    assert got.shape == want.shape == (STEPS, len(_vrs(md, "output")))
    assert got.tobytes() == want.tobytes()
    assert np.ptp(want[:, 0]) > 1.0


@needs_libcosim
def test_libcosim_two_fmu_system_controller_into_the_probe(tmp_path):
    """ctrl.q_ref[1..3] -> probe.u, ctrl.theta_b -> probe.w, probe gain 2: the controller still gives fmpy's bits,
    and the probe's y = 2 q_ref, z = theta_b of the previous step (libcosim's fixed-step algorithm transfers
    outputs after each step), exactly."""
    from fmpy import read_model_description
    from libcosimpy.CosimSlave import CosimLocalSlave

    fmu, probe = controller_fmu(), build_probe(tmp_path)
    md, mp = read_model_description(str(fmu)), read_model_description(str(probe))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    pv = {v.name: v.valueReference for v in mp.modelVariables}
    ex = _execution()
    c = ex.add_local_slave(CosimLocalSlave(fmu_path=str(fmu), instance_name="ctrl"))
    p = ex.add_local_slave(CosimLocalSlave(fmu_path=str(probe), instance_name="probe"))
    for i in (1, 2, 3):
        ex.connect_real_variables(c, vr[f"q_ref[{i}]"], p, pv[f"u[{i}]"])
    ex.connect_real_variables(c, vr["theta_b"], p, pv["w"])
    ex.real_initial_value(p, pv["gain"], 2.0)
    n = 2000
    probe_outs = [pv[name] for name in ("y[1]", "y[2]", "y[3]", "z", "n")]
    got, seen = _run(ex, (c, md), n, (p, probe_outs))
    want = _fmpy_outputs(fmu, n)
    assert got.tobytes() == want.tobytes()
    outs = _vrs(md, "output")
    q_ref = want[:, [outs.index(vr[f"q_ref[{i}]"]) for i in (1, 2, 3)]]
    theta_b = want[:, outs.index(vr["theta_b"])]
    assert np.array_equal(seen[1:, :3], 2.0 * q_ref[:-1]) and np.array_equal(seen[1:, 3], theta_b[:-1])
    assert np.array_equal(seen[:, 4], np.arange(n))  # the probe counts the steps it took before this one
    assert np.ptp(seen[:, 3]) > 0


@pytest.mark.skipif(isinstance(_ecos(), str), reason=str(_ecos()))
def test_ecos_runs_the_controller_fmu_for_10_s_bit_equal_to_fmpy():
    """Inputs set by name before each 1 ms step, outputs read after it."""
    from fmpy import read_model_description

    simulation, structure = _ecos()
    fmu = controller_fmu()
    md = read_model_description(str(fmu))
    ins = [v.name for v in md.modelVariables if v.causality == "input"]
    outs = [v.name for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
    ss = structure()
    ss.add_model("ctrl", str(fmu))
    rows = []
    with simulation(structure=ss, step_size=DT) as sim:
        sim.init()
        for k in range(STEPS):
            for name, value in zip(ins, ctrl_inputs(k * DT), strict=True):
                sim.set_real(f"ctrl::{name}", float(value))
            sim.step()
            rows.append([sim.get_real(f"ctrl::{name}") for name in outs])
        sim.terminate()
    got, want = np.array(rows), _fmpy_outputs(fmu, STEPS)
    assert got.shape == want.shape and got.tobytes() == want.tobytes()
