"""The master with a small probe FMU: connections (plant -> FMU, FMU -> FMU, single elements), events at the exact
communication step (set/bias on parameters and connected inputs, push), early end on a fall.

A row at t_k holds every variable as it stands at t_k, before t_k's events: an FMU's values after the doStep that
ended at t_k (the inputs it holds are those set for that step, from t_{k-1}), after initialisation at t = 0 (with
the inputs at t = 0)."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from quadturn import scenario
from quadturn.master import Execution
from quadturn.varspec import Variable, VariableTable

PROBE_TABLE = VariableTable((
    Variable("u", "input", "rad", "Three inputs", size=3, min=-10.0, max=10.0),
    Variable("w", "input", "1", "One more input", min=-100.0, max=100.0),
    Variable("gain", "parameter", "1", "Gain on u", start=1.0, min=-5.0, max=5.0, variability="tunable"),
    Variable("offset", "parameter", "1", "Fixed offset on w", start=0.0, min=-10.0, max=10.0),
    Variable("y", "output", "rad", "gain * u", size=3),
    Variable("z", "output", "1", "w + offset"),
    Variable("n", "output", "1", "Steps taken before this one"),
), n_state=1)


def build_probe(out_dir, fmi_version: int = 2):
    """The probe FMU (:data:`PROBE_TABLE`) built into ``out_dir`` as FMI ``fmi_version``."""
    from quadturn.fmu import build_fmu

    x = ca.SX.sym("x", 1)
    u = ca.SX.sym("u", 4)
    p = ca.SX.sym("p", 2)
    init = ca.Function("probe_init", [p], [ca.SX(1, 1)])
    step = ca.Function("probe_step", [x, u, p], [x + 1, ca.vertcat(p[0] * u[0:3], u[3] + p[1], x)])
    return build_fmu(init, step, PROBE_TABLE, "probe", out_dir, dt=0.001, fmi_version=fmi_version)


@pytest.fixture(scope="module")
def probe_fmu(tmp_path_factory):
    return build_probe(tmp_path_factory.mktemp("probe"))


def _scenario(probe, **extra):
    data = {"duration": 0.3, "fmus": {"probe": {"path": str(probe), "parameters": {"offset": 0.5}}},
            "connections": ["plant.rpy -> probe.u", "ctrl.theta_b -> probe.w"],
            "outputs": {"interval": 0.001, "signals": ["plant.rpy", "plant.q[3]", "ctrl.theta_b", "probe.y",
                                                       "probe.z", "probe.n", "probe.gain", "probe.u"]}}
    data.update(extra)
    return scenario.from_dict(data, "test.yaml")


def _cols(result):
    rec = result.recorder
    return {c.name: rec.table()[:, j] for j, c in enumerate(rec.columns)}


def test_connections_and_events_at_the_exact_step(probe_fmu):
    events = [{"time": 0.1, "target": "probe.gain", "action": "set", "value": 2.0},
              {"time": 0.1505, "target": "probe.gain", "action": "bias", "value": 1.0},
              {"time": 0.2, "target": "probe.u[2]", "action": "bias", "value": 0.25}]
    res = Execution(_scenario(probe_fmu, events=events)).run()
    assert res.status == "completed" and res.steps == 300
    c = _cols(res)
    t = c["time"]
    assert len(t) == 300 and t[0] == 0.0
    k = np.arange(300)
    np.testing.assert_allclose(t, k * 0.001, atol=1e-12)
    # gain: 1 before step 100, 2 from step 100, 3 from step 151 (first point >= 0.1505): rows one later
    gain = np.where(k < 101, 1.0, np.where(k < 152, 2.0, 3.0))
    np.testing.assert_array_equal(c["probe.gain"], gain)
    prev = np.maximum(k - 1, 0)  # the step whose inputs the FMU holds at t_k (at t = 0: those of initialisation)
    u_expected = np.column_stack([c[f"plant.rpy[{i}]"][prev] for i in (1, 2, 3)])
    u_expected[k >= 201, 1] += 0.25  # bias on a connected input, from step 200
    u = np.column_stack([c[f"probe.u[{i}]"] for i in (1, 2, 3)])
    np.testing.assert_array_equal(u, u_expected)
    y = np.column_stack([c[f"probe.y[{i}]"] for i in (1, 2, 3)])
    np.testing.assert_allclose(y, gain[:, None] * u_expected, rtol=1e-15, atol=0)
    # FMU -> FMU: probe (stepped after ctrl) sees ctrl.theta_b of the same step, plus its fixed offset 0.5
    np.testing.assert_allclose(c["probe.z"], c["ctrl.theta_b"] + 0.5, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(c["probe.n"], prev)
    assert abs(c["plant.rpy[1]"]).max() > 0  # the plant really moved


def test_set_overrides_a_connected_input_and_element_connection(probe_fmu):
    sc = _scenario(probe_fmu, connections=["plant.rpy -> probe.u", "plant.q[3] -> probe.w"],
                   events=[{"time": 0.05, "target": "probe.u[1]", "action": "set", "value": 0.7}])
    c = _cols(Execution(sc).run())
    k = np.arange(len(c["time"]))
    prev = np.maximum(k - 1, 0)
    np.testing.assert_array_equal(c["probe.u[1]"], np.where(k < 51, c["plant.rpy[1]"][prev], 0.7))
    np.testing.assert_allclose(c["probe.z"], c["plant.q[3]"][prev] + 0.5, rtol=0, atol=1e-15)


def test_push_moves_the_trunk_sideways():
    def lateral(events):
        sc = scenario.from_dict({"duration": 0.4, "fmus": {"ctrl": {"parameters": {"turn_dir": 0}}},
                                 "outputs": {"interval": 0.01, "signals": ["plant.vel"]}, "events": events})
        return _cols(Execution(sc).run())["plant.vel[2]"]

    base = lateral([])
    pushed = lateral([{"time": 0.1, "target": "plant", "action": "push", "force": [0, 200, 0], "duration": 0.1}])
    np.testing.assert_array_equal(pushed[:10], base[:10])  # rows before t = 0.1 identical
    assert pushed[20] - base[20] > 0.2  # 200 N for 0.1 s on ~24 kg: ~0.8 m/s less what the legs resist


def test_fall_is_a_result_not_an_exception():
    sc = scenario.from_dict({"duration": 1.0, "robot": {"fall_height": 0.6}})
    res = Execution(sc).run()
    assert res.status == "fell" and res.steps < 10 and "fell" in res.reason


@pytest.mark.parametrize("conn, field, words", [
    (["plant.rpy -> probe.nope"], "connections[0]", "unknown variable 'nope'"),
    (["plant.pos -> probe.w"], "connections[0]", "size mismatch"),
    (["probe.u -> ctrl.rpy"], "connections[0]", "must be an output"),
    (["plant.rpy -> probe.y"], "connections[0]", "must be an input"),
    (["plant.rpy -> probe.u", "plant.pos -> probe.u"], "connections[1]", "already driven"),
    (["plant.bogus -> probe.w"], "connections[0]", "unknown plant signal"),
    (["ctrl.q_ref[13] -> probe.w"], "connections[0]", "outside 1..12"),
])
def test_bad_connections_are_scenario_errors(probe_fmu, conn, field, words):
    with pytest.raises(scenario.ScenarioError) as e:
        Execution(_scenario(probe_fmu, connections=conn))
    assert e.value.field == field and words in e.value.message


@pytest.mark.parametrize("events, field, words", [
    ([{"time": 0, "target": "probe.offset", "action": "set", "value": 1}], "events[0].target", "fixed parameter"),
    ([{"time": 0, "target": "probe.y", "action": "set", "value": 1}], "events[0].target", "output"),
    ([{"time": 0, "target": "probe.gain", "action": "set", "value": 9}], "events[0].value", "outside"),
    ([{"time": 0, "target": "probe.gain", "action": "bias", "value": 3},
      {"time": 0.1, "target": "probe.gain", "action": "bias", "value": 3}], "events[1].value", "outside"),
    ([{"time": 0, "target": "ctrl.radius", "action": "set", "value": 0.1}], "events[0].value", "b/2"),
    ([{"time": 0, "target": "probe.u", "action": "set", "value": [1, 2]}], "events[0].value", "3 element"),
])
def test_bad_events_are_scenario_errors(probe_fmu, events, field, words):
    with pytest.raises(scenario.ScenarioError) as e:
        Execution(_scenario(probe_fmu, events=events))
    assert e.value.field == field and words in e.value.message


def test_fmu_parameter_checks(probe_fmu):
    bad = {"duration": 0.1, "fmus": {"probe": {"path": str(probe_fmu), "parameters": {"offset": 50}}}}
    with pytest.raises(scenario.ScenarioError, match="outside"):
        Execution(scenario.from_dict(bad))
    bad["fmus"]["probe"]["parameters"] = {"u": 1.0}
    with pytest.raises(scenario.ScenarioError, match="not a parameter"):
        Execution(scenario.from_dict(bad))


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_each_fmus_library_is_unloaded_exactly_once(tmp_path, monkeypatch, fmi_version):
    """fmpy's freeInstance unloads the FMU's library; a second dlclose of the handle (quadturn's close did one after
    it) reads the dynamic linker's freed link_map, and in a long-lived worker, once that memory is reused, corrupts
    what lives there."""
    import fmpy.fmi1

    closed = []
    real = fmpy.fmi1.freeLibrary
    monkeypatch.setattr(fmpy.fmi1, "freeLibrary", lambda handle: (closed.append(handle), real(handle))[1])
    probe = build_probe(tmp_path, fmi_version)
    res = Execution(_scenario(probe, duration=0.01)).run()
    assert res.status == "completed"
    assert len(closed) == 2 and len(set(closed)) == 2, [hex(h) for h in closed]  # the probe's and the controller's
