"""The C hot path (plant/native.c, master/algorithm.c) against the Python reference: bit-identical recordings,
statuses and messages for the same scenario, including events, pushes, plant substeps, falls, FMU refusals and
non-finite plant inputs; the fallback to Python when the native path is unavailable; the build helper."""

from __future__ import annotations

import ctypes
import math
import os
import warnings
from types import SimpleNamespace

import casadi as ca
import numpy as np
import pytest
import yaml
from test_master import _scenario, probe_fmu  # noqa: F401  (fixture)

from quadturn import native, scenario
from quadturn.master import Execution
from quadturn.plant import Plant
from quadturn.plant import native as cplant
from quadturn.plant import plant as plant_module
from quadturn.varspec import Variable, VariableTable

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _both(sc):
    nat, py = Execution(sc, native=True), Execution(sc, native=False)
    assert (nat.backend, py.backend) == ("native", "python")
    return nat.run(), py.run()


def _same(a, b):
    assert (a.status, a.reason, a.steps) == (b.status, b.reason, b.steps)
    assert a.recorder.columns == b.recorder.columns
    ta, tb = a.recorder.table(), b.recorder.table()
    assert ta.shape == tb.shape and ta.shape[0] > 0
    assert ta.tobytes() == tb.tobytes()
    fa, fb = a.frames, b.frames  # the replay's frames: recorded in C by the native loop, in Python by the other
    assert (fa is None) == (fb is None)
    if fa is not None:
        assert fa.rows == fb.rows and fa.rows > 0
        assert fa.data[: fa.rows].tobytes() == fb.data[: fb.rows].tobytes()


def test_native_self_test_passes_here():
    assert plant_module._self_test(plant_module.TerrainSpec.flat()) is None  # run, whatever the cache holds
    assert plant_module.native_self_test() is None
    assert Plant().native


def test_self_test_pass_is_cached_by_what_it_depends_on(tmp_path, monkeypatch):
    """A pass is recorded under $QUADTURN_CACHE_DIR/selftest/ and spares the next process the test; a failure is
    not recorded; the key changes with each thing the verdict depends on."""
    monkeypatch.setenv("QUADTURN_CACHE_DIR", str(tmp_path / "cache"))
    runs = []
    real = plant_module._self_test
    monkeypatch.setattr(plant_module, "_self_test", lambda t: runs.append(t) or real(t))
    flat = plant_module.TerrainSpec.flat()
    assert plant_module._self_test_once(flat) is None and plant_module._self_test_once(flat) is None
    assert len(runs) == 1
    assert [p.name for p in (tmp_path / "cache" / "selftest").iterdir()] == [
        f"{plant_module.self_test_key(flat)}.passed"]
    monkeypatch.setattr(plant_module, "_self_test", lambda t: runs.append(t) or "forced failure")
    sticky = plant_module.TerrainSpec.flat(friction_static=None)  # another contact than the default pair
    assert plant_module._self_test_once(sticky) == plant_module._self_test_once(sticky) == "forced failure"
    assert len(runs) == 3 and plant_module._self_test_once(flat) is None and len(runs) == 3

    key = plant_module.self_test_key(flat)
    assert plant_module.self_test_key(sticky) != key
    other_lib = tmp_path / "other.so"
    other_lib.write_bytes(b"another build")
    compiler = tmp_path / "bin" / "gcc"
    compiler.parent.mkdir()
    compiler.write_text("#!/bin/sh\n")
    compiler.chmod(0o755)
    changes = [(plant_module, "package_fingerprint", lambda: "another native.c"),
               (cplant, "library", lambda: SimpleNamespace(_name=str(other_lib))),
               (plant_module.dart, "__version__", "6.99.0"), (plant_module.np, "__version__", "9.9.9")]
    for obj, name, value in changes:
        with monkeypatch.context() as m:
            m.setattr(obj, name, value)
            assert plant_module.self_test_key(flat) != key, name
    with monkeypatch.context() as m:
        m.setenv("PATH", f"{compiler.parent}:{os.environ['PATH']}")
        assert plant_module.self_test_key(flat) != key, "compiler"
    assert plant_module.self_test_key(flat) == key


def test_paper_run_with_events_is_bit_identical(tmp_path):
    f = tmp_path / "events.yaml"
    f.write_text(yaml.safe_dump({
        "base": os.path.join(ROOT, "scenarios", "paper_proposed.yaml"), "duration": 6.0,
        "outputs": {"interval": 0.002},
        "events": [{"time": 2.0, "target": "plant", "action": "push", "force": [0, 80, 0], "duration": 0.05},
                   {"time": 3.0005, "target": "ctrl.radius", "action": "set", "value": 2.0},
                   {"time": 4.0, "target": "ctrl.rpy[1]", "action": "bias", "value": 0.01}]}))
    sc = scenario.load(f)
    a, b = _both(sc)
    assert a.status == "completed" and a.backend == "native" and b.backend == "python"
    _same(a, b)
    cols = [c.name for c in a.recorder.columns]
    assert "plant.foot_pos[1]" in cols and "plant.f_n[1]" in cols


def test_fall_is_bit_identical():
    a, b = _both(scenario.load(os.path.join(ROOT, "scenarios", "paper_fixed_impedance.yaml"), ["duration=12"]))
    _same(a, b)
    assert a.status == "fell" and 2.0 < a.steps * 1e-3 < 12.0  # falls mid-run (5.67 s with the shipped tuning)


def test_plant_substeps_are_bit_identical():
    a, b = _both(scenario.load(os.path.join(ROOT, "scenarios", "flat_turn.yaml"),
                               ["duration=3", "steps.plant=0.0005"]))
    _same(a, b)
    assert a.status == "completed"


def test_probe_fmu_connections_and_events_are_bit_identical(probe_fmu):  # noqa: F811
    events = [{"time": 0.1, "target": "probe.gain", "action": "set", "value": 2.0},
              {"time": 0.2, "target": "probe.u[2]", "action": "bias", "value": 0.25},
              {"time": 0.25, "target": "probe.u[1]", "action": "set", "value": 0.7}]
    a, b = _both(_scenario(probe_fmu, events=events))
    _same(a, b)
    assert a.status == "completed"


def test_fmu_discard_stops_the_run_the_same_way(probe_fmu):  # noqa: F811
    # the probe's input w is bounded to [-100, 100]: a bias of 500 at 0.1 s makes its fmi2SetReal discard
    sc = _scenario(probe_fmu, events=[{"time": 0.1, "target": "probe.w", "action": "bias", "value": 500.0}])
    a, b = _both(sc)
    _same(a, b)
    assert a.status == "diverged" and "fmi2SetReal at t = 0.100 s with fmi2Discard" in a.reason
    assert a.steps == 100  # the step the FMU refused, not the start of the stretch it was in


def test_an_fmi3_fmu_is_named_in_fmi3_terms(tmp_path):
    """The probe built as FMI 3.0 and refusing the same bias: its diverged reason and its FmuError name the FMI 3.0
    calls and statuses (the master reaches it through fmi_adapter.c, under FMI 2.0 names), on both backends."""
    from test_master import build_probe

    from quadturn.master.slave import FmuError, Model, Slave

    probe3 = build_probe(tmp_path, fmi_version=3)
    sc = _scenario(probe3, events=[{"time": 0.1, "target": "probe.w", "action": "bias", "value": 500.0}])
    a, b = _both(sc)
    _same(a, b)
    assert a.status == "diverged" and "probe answered fmi3SetFloat64 at t = 0.100 s with fmi3Discard" in a.reason
    assert "fmi2" not in a.reason
    slave = Slave(Model(probe3), "probe")
    try:
        assert slave.call("fmi2GetInteger at t = 1.000 s") == "fmi3GetInt32 at t = 1.000 s"
        with pytest.raises(FmuError, match=r"^probe: fmi3DoStep returned fmi3Error: "):
            slave.check(3, "fmi2DoStep")
    finally:
        slave.close()


@pytest.fixture(scope="module")
def count_fmu(tmp_path_factory):
    """An FMU whose output is the number of steps it has taken."""
    from quadturn.fmu import build_fmu

    table = VariableTable((Variable("out", "output", "N.m", "Steps taken before this one"),), n_state=1)
    x = ca.SX.sym("x", 1)
    init = ca.Function("count_init", [ca.SX.sym("p", 0)], [ca.SX(1, 1)])
    step = ca.Function("count_step", [x, ca.SX.sym("u", 0), ca.SX.sym("p", 0)], [x + 1, x])
    return build_fmu(init, step, table, "count", tmp_path_factory.mktemp("count"), dt=0.001)


def test_non_finite_plant_input_is_a_diverged_result(count_fmu, monkeypatch):
    """Our FMUs never output non-finite values, other tools' may: here fmi2GetReal of the counting FMU is wrapped
    to answer inf from its 50th step on (both backends call the FMU through the same function pointer)."""
    from quadturn.master import execution, slave

    class Faulty(slave.Slave):
        def __init__(self, model, name):
            super().__init__(model, name)
            if name == "count":
                real = self.get_real

                def get_real(c, vr, n, values):
                    st = real(c, vr, n, values)
                    if values[0] >= 50:
                        values[0] = math.inf
                    return st

                self.get_real = slave._SET_REAL(get_real)

    monkeypatch.setattr(execution, "Slave", Faulty)
    sc = scenario.from_dict({"duration": 0.2, "fmus": {"ctrl": {}, "count": {"path": str(count_fmu)}},
                             "connections": ["count.out -> plant.tau[2]"]}, "count.yaml")
    a, b = _both(sc)
    _same(a, b)
    assert a.status == "diverged" and a.steps == 50
    assert a.reason == "non-finite plant input at t = 0.050 s: tau: non-finite torque inf for joint LF_hip_pitch"
    assert "ctrl.tau[1] -> plant.tau[1] (auto)" in a.connections  # two sources feed the plant input
    assert "count.out -> plant.tau[2]" in a.connections and "ctrl.tau[2] -> plant.tau[2] (auto)" not in a.connections


def test_recorder_read_failure_raises_the_same_error(monkeypatch):
    """A recorded Integer variable whose fmi2GetInteger fails (fmi2Error) after five calls: an FmuError from both
    backends, with the same message, after the same rows."""
    from quadturn.master import execution, slave

    class Faulty(slave.Slave):
        def __init__(self, model, name):
            super().__init__(model, name)
            real, calls = self.get_integer, [0]

            def get_integer(c, vr, n, values):
                calls[0] += 1
                return real(c, vr, n, values) if calls[0] <= 5 else 3

            self.get_integer = slave._SET_INT(get_integer)

    monkeypatch.setattr(execution, "Slave", Faulty)
    sc = scenario.from_dict({"duration": 0.2, "outputs": {"interval": 0.01, "signals": ["ctrl.mode"]}}, "r.yaml")
    errors, rows = [], []
    for native_ in (True, False):
        ex = Execution(sc, native=native_)
        with pytest.raises(slave.FmuError) as e:
            ex.run()
        errors.append(str(e.value))
        rows.append(ex.recorder.rows)
    assert errors[0] == errors[1] and errors[0].startswith("ctrl: fmi2GetInteger returned fmi2Error")
    assert rows[0] == rows[1] > 0  # the rows recorded before the failing read


def test_fmu_discard_mid_stretch_reports_its_step(probe_fmu, count_fmu):  # noqa: F811
    """The counting FMU drives the probe's input w (bounded to 100): the probe discards at step 101, inside a
    stretch of steps run without a stop (records every 7 steps)."""
    sc = scenario.from_dict({"duration": 0.3, "outputs": {"interval": 0.007},
                             "fmus": {"ctrl": {}, "count": {"path": str(count_fmu)},
                                      "probe": {"path": str(probe_fmu)}},
                             "connections": ["count.out -> probe.w", "plant.rpy -> probe.u"]}, "mid.yaml")
    a, b = _both(sc)
    _same(a, b)
    assert a.status == "diverged" and a.steps == 101
    assert "probe answered fmi2SetReal at t = 0.101 s with fmi2Discard" in a.reason


def test_plant_set_tau_saturates_and_refuses_like_python():
    nat, py = Plant(native=True), Plant(native=False)
    tau = np.array([50.0, -50.0, 39.0, -1e9, 1e9, 0.5, -0.0, 29.999, 30.001, -31.0, 40.0, -40.0])
    nat.set_tau(tau)
    py.set_tau(tau)
    expected = np.clip(tau, -nat._tau_max, nat._tau_max)
    assert nat.read("tau").tobytes() == py.read("tau").tobytes() == expected.tobytes()
    assert nat._forces.tobytes() == py._forces.tobytes()
    assert nat.step() == py.python_step()
    assert nat.outputs.tobytes() == py.outputs.tobytes()
    strided = np.zeros(24)
    strided[::2] = tau[::-1]
    for p in (nat, py):
        p.set_input("tau", strided[::2])  # a non-contiguous view
    expected = np.clip(tau[::-1], -nat._tau_max, nat._tau_max)
    assert nat.read("tau").tobytes() == py.read("tau").tobytes() == expected.tobytes()
    bad = tau.copy()
    bad[7] = np.nan
    for p in (nat, py):
        with pytest.raises(ValueError, match="non-finite torque nan for joint LH_hip_pitch"):
            p.set_tau(bad)
        assert p.read("tau").tobytes() == expected.tobytes()  # nothing changed


@pytest.mark.parametrize("detector", ["dart", "bullet", "ode"])
def test_native_step_matches_python_for_each_detector(detector):
    """Two fresh plants on the paper terrain under the same sinusoidal torques: the C step and the Python step
    give the same bits at every step, whichever collision detector fills the contacts."""
    terrain = {"kind": "paper", "radius": 1.5}
    nat = Plant(terrain=terrain, detector=detector, native=True)
    py = Plant(terrain=terrain, detector=detector, native=False)
    phase = np.arange(12.0)
    touching = 0
    for k in range(400):
        tau = 0.2 * nat._tau_max * np.sin(0.03 * k + phase)
        nat.set_tau(tau)
        py.set_tau(tau)
        assert nat.step() == py.step()
        assert nat.outputs.tobytes() == py.outputs.tobytes(), k
        touching += py.read("contact").sum() > 0
    assert touching > 100


def test_state_save_restore_round_trip_natively():
    p = Plant(terrain={"kind": "paper", "radius": 1.5})
    p.set_tau(np.full(12, 2.0))
    for _ in range(50):
        p.step()
    s = p.save_state()
    p.push((10.0, 0.0, 0.0), 0.02)
    first = [p.step() for _ in range(40)], p.outputs.copy()
    p.restore_state(s)
    p.push((10.0, 0.0, 0.0), 0.02)
    again = [p.step() for _ in range(40)], p.outputs.copy()
    assert first[0] == again[0] and first[1].tobytes() == again[1].tobytes()


def test_fallback_to_python_when_the_native_step_is_unavailable(monkeypatch):
    monkeypatch.setattr(plant_module, "native_self_test", lambda: "forced by the test")
    with pytest.warns(RuntimeWarning, match="stepping in Python .*forced by the test"):
        p = Plant()
    assert not p.native and p.native_reason == "forced by the test"
    with pytest.raises(native.NativeUnavailable, match="forced by the test"):
        Plant(native=True)
    sc = scenario.from_dict({"duration": 0.05})
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the execution records the reason instead of warning
        ex = Execution(sc)
    assert ex.backend == "python" and any("forced by the test" in w for w in ex.warnings)
    assert ex.run().backend == "python"


def test_environment_variable_selects_the_backend(monkeypatch):
    sc = scenario.from_dict({"duration": 0.01})
    monkeypatch.setenv("QUADTURN_NATIVE", "0")
    ex = Execution(sc)
    assert ex.backend == "python" and not ex.warnings
    monkeypatch.setenv("QUADTURN_NATIVE", "1")
    assert Execution(sc).backend == "native"


def test_contact_layout_check_reads_the_same_contacts():
    p = Plant(native=False)
    for _ in range(5):
        p.python_step()
    n = p.world.getLastCollisionResult().getNumContacts()
    assert n > 0
    cplant.check_contact_layout(p)
    fresh = Plant(native=False, base_xyz=(0.0, 0.0, 2.0))
    with pytest.raises(native.NativeUnavailable, match="needs at least one"):
        cplant.check_contact_layout(fresh)


def test_build_caches_by_source_and_reports_compiler_errors(tmp_path, monkeypatch):
    monkeypatch.setenv("QUADTURN_CACHE_DIR", str(tmp_path / "cache"))
    src = tmp_path / "twice.c"
    src.write_text("double twice(double x) { return 2.0 * x; }\n")
    lib = native.load(src)
    lib.twice.restype, lib.twice.argtypes = ctypes.c_double, [ctypes.c_double]
    assert lib.twice(1.25) == 2.5
    path = native.library_path(src)
    assert path.parent == tmp_path / "cache" and path.is_file()
    mtime = path.stat().st_mtime_ns
    assert native.build(src) == path and path.stat().st_mtime_ns == mtime  # not rebuilt
    src.write_text("double twice(double x) { return 2.0 * x }\n")
    with pytest.raises(native.NativeUnavailable, match="(?s)compiling twice.c failed: .*error: expected"):
        native.build(src)
    assert sorted(p.name for p in (tmp_path / "cache").iterdir()) == [path.name]  # no partial file left
    ro = tmp_path / "read-only"
    ro.mkdir()
    ro.chmod(0o500)
    monkeypatch.setenv("QUADTURN_CACHE_DIR", str(ro / "cache"))
    if os.access(ro, os.W_OK):  # root ignores permissions
        monkeypatch.setenv("QUADTURN_CACHE_DIR", "/proc/quadturn-cache")
    with pytest.raises(native.NativeUnavailable, match="cannot write to the cache folder"):
        native.build(src)
    monkeypatch.setenv("QUADTURN_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setenv("CC", "no-such-compiler")
    src.write_text("int one(void) { return 1; }\n")
    with pytest.raises(native.NativeUnavailable, match="no C compiler"):
        native.build(src)
