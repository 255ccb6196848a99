"""The master as an FMI importer: hand-written C FMUs (FMI 2.0 and 3.0, tests/c_fmus.py) run beside the controller
and recorded every 1 ms equal ``fmpy.simulate_fmu`` on the same FMU at every time stamp, bit for bit (compared as
the run's float64 table), with their inputs connected to the plant, the controller and each other or left at their
start values; every FMI type; the refusals (clocks, incompatible connections, non-numeric recordings, mistyped
parameters) and the step-size warning."""

from __future__ import annotations

import math

import fmpy
import numpy as np
import pytest
from c_fmus import Var, build

from quadturn import scenario
from quadturn.master import Execution
from quadturn.master.execution import step_warning
from quadturn.master.slave import INTEGER_RANGES, Model

H = 0.001
N = 120  # rows: t = 0 .. 0.119 s
INTS3 = ("Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64", "UInt64")
DT_INTERNAL = 1e-4
A, X0 = 2.0, 1.0
ENUM2 = ('  <TypeDefinitions>\n    <SimpleType name="Mode"><Enumeration><Item name="off" value="1"/>'
         '<Item name="on" value="2"/><Item name="auto" value="3"/></Enumeration></SimpleType>\n  </TypeDefinitions>\n')
ENUM3 = ('  <TypeDefinitions>\n    <EnumerationType name="Mode"><Item name="off" value="1"/><Item name="on" value="2"/>'
         '<Item name="auto" value="3"/></EnumerationType>\n  </TypeDefinitions>\n')


def _real(v):
    return "Real" if v == 2 else "Float64"


def _int(v):
    return "Integer" if v == 2 else "Int32"


def integrator(d, v: int, fixed: float = DT_INTERNAL):
    """x' = -a x + u, x(0) = x0, by classical RK4 at a fixed internal step (FMI 3.0: ``fixedInternalStepSize``), as
    many as fit the communication step (fmpy passes h as t_{k+1} - t_k, which may differ from quadturn's constant h
    in the last bit: a result that depended on those bits would differ by about 1e-16)."""
    R = _real(v)
    step = f"""
    int n = (int)llround(h / {fixed!r});
    double dt = {fixed!r}, x = V_x[0], u = V_u[0], a = V_a[0];
    for (int i = 0; i < n; ++i) {{
        double k1 = -a * x + u, k2 = -a * (x + 0.5 * dt * k1) + u, k3 = -a * (x + 0.5 * dt * k2) + u,
               k4 = -a * (x + dt * k3) + u;
        x += dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
    }}
    V_x[0] = x;"""
    attrs = 'canHandleVariableCommunicationStepSize="true"' + (f' fixedInternalStepSize="{fixed!r}"' if v == 3 else "")
    return build(d, f"integrator{v}_{round(fixed * 1e6)}", v, [
        Var("u", R, "input", 0.0), Var("a", R, "parameter", A), Var("x0", R, "parameter", X0),
        Var("x", R, "output")], init="V_x[0] = V_x0[0];", step=step, cs_attrs=attrs)


def counter(d, v: int, reject_at: float | None = None):
    """n: the doSteps taken; odd: n is odd; FMI 3.0 also n in every integer type (modulo its range) and 2^40 + n
    as UInt64. With ``reject_at``, a doStep from that time is rejected (FMI 2.0 Discard, FMI 3.0 early return)."""
    outs = [Var("n", _int(v), "output"), Var("odd", "Boolean", "output")]
    calc = "V_odd[0] = V_n[0] % 2;"
    if v == 3:
        outs += [Var(f"n_{t}", t, "output") for t in INTS3] + [Var("big", "UInt64", "output")]
        calc += "".join(f" V_n_{t}[0] = V_n[0] % {min(INTEGER_RANGES[t][1], 10 ** 6)};" for t in INTS3)
        calc += " V_big[0] = (1ULL << 40) + (uint64_t)V_n[0];"
    step = "V_n[0] += 1;" if reject_at is None else f"if (t >= {reject_at!r} - 1e-12) return REJECT;\n    V_n[0] += 1;"
    return build(d, f"counter{v}" + ("_reject" if reject_at is not None else ""), v, outs, calc=calc, step=step)


def feedthrough(d, v: int):
    """Every type in, the same out (direct feedthrough), and String/Binary/Enumeration parameters measured. (No
    integer array input: fmpy 0.3's input table cannot hold one, its event search flattens it.)"""
    if v == 2:
        vs = [Var("u_r", "Real", "input", 0.5), Var("u_i", "Integer", "input", 3), Var("u_b", "Boolean", "input", True),
              Var("u_e", "Enumeration", "input", 1, extra='declaredType="Mode"'),
              Var("label", "String", "parameter", "Set me!", variability="tunable"),
              Var("mode", "Enumeration", "parameter", 2, extra='declaredType="Mode"'),
              Var("y_r", "Real", "output"), Var("y_i", "Integer", "output"), Var("y_b", "Boolean", "output"),
              Var("y_e", "Enumeration", "output", extra='declaredType="Mode"'), Var("y_len", "Integer", "output"),
              Var("y_mode", "Integer", "output"), Var("y_s", "String", "output")]
        calc = ("V_y_r[0] = V_u_r[0]; V_y_i[0] = V_u_i[0]; V_y_b[0] = V_u_b[0]; V_y_e[0] = V_u_e[0];"
                " V_y_len[0] = (int)strlen(V_label[0]); V_y_mode[0] = V_mode[0]; V_y_s[0] = V_label[0];")
        return build(d, "feedthrough2", 2, vs, calc=calc, types_xml=ENUM2)
    types = ("Float64", "Float32", *INTS3, "Boolean")
    vs = [Var("u_Float64", "Float64", "input", [0.1, 0.2, 0.3], size=3)]
    vs += [Var(f"u_{t}", t, "input", True if t == "Boolean" else 1) for t in types[1:]]
    vs += [Var("u_e", "Enumeration", "input", 1, extra='declaredType="Mode"'),
           Var("labels", "String", "parameter", ["ab", "cde"], size=2, variability="tunable"),
           Var("blob", "Binary", "parameter", "0102"),
           Var("mode", "Enumeration", "parameter", 2, extra='declaredType="Mode"'),
           Var("y_Float64", "Float64", "output", size=3)]
    vs += [Var(f"y_{t}", t, "output") for t in types[1:]]
    vs += [Var("y_e", "Enumeration", "output", extra='declaredType="Mode"'), Var("y_i16", "Int16", "output", size=2),
           Var("y_len", "UInt32", "output"), Var("y_bytes", "UInt32", "output"), Var("y_sum", "UInt32", "output"),
           Var("y_mode", "Int64", "output")]
    calc = "for (int j = 0; j < 3; ++j) V_y_Float64[j] = V_u_Float64[j];"
    calc += "".join(f" V_y_{t}[0] = V_u_{t}[0];" for t in types[1:])
    calc += (" V_y_e[0] = V_u_e[0]; V_y_i16[0] = V_u_Int16[0]; V_y_i16[1] = (int16_t)-V_u_Int16[0];"
             " V_y_len[0] = (uint32_t)(strlen(V_labels[0]) + strlen(V_labels[1]));"
             " V_y_bytes[0] = (uint32_t)V_blob[0].n;"
             " V_y_sum[0] = 0; for (size_t j = 0; j < V_blob[0].n; ++j) V_y_sum[0] += V_blob[0].p[j];"
             " V_y_mode[0] = V_mode[0];")
    return build(d, "feedthrough3", 3, vs, calc=calc, types_xml=ENUM3)


@pytest.fixture(scope="module", params=[2, 3], ids=["fmi2", "fmi3"])
def fmus(request, tmp_path_factory):
    d = tmp_path_factory.mktemp(f"cfmus{request.param}")
    v = request.param
    return v, {"integ": integrator(d, v), "count": counter(d, v), "ft": feedthrough(d, v),
               "reject": counter(d, v, reject_at=0.05)}


def _connections(v: int) -> list[str]:
    conns = ["plant.rpy[1] -> integ.u", "count.n -> ft.u_i" if v == 2 else "count.n -> ft.u_Int32",
             "count.odd -> ft.u_b" if v == 2 else "count.odd -> ft.u_Boolean", "count.n -> ft.u_e"]
    if v == 2:
        return [*conns, "ctrl.theta_b -> ft.u_r"]
    return [*conns, "plant.pos -> ft.u_Float64", "ctrl.theta_b -> ft.u_Float32",
            *(f"count.n_{t} -> ft.u_{t}" for t in INTS3 if t != "Int32")]


PARAMS = {2: {"integ": {"a": 3.0}, "ft": {"label": "hello", "mode": 3}},
          3: {"integ": {"a": 3.0}, "ft": {"labels": ["hello", "x"], "blob": "0a0b0c", "mode": 3}}}


def _run(v, paths, names, connect: bool, duration=N * H):
    fmus = {n: {"path": str(paths[n]), "parameters": PARAMS[v].get(n, {})} for n in names}
    sc = scenario.from_dict({"duration": duration, "fmus": fmus, "connections": _connections(v) if connect else [],
                             "outputs": {"interval": H, "replay_rate": 0,
                                         "signals": [f"{n}.{x}" for n in names for x in _recorded(paths[n])]}})
    ex = Execution(sc)
    return ex, ex.run()


def _recorded(path) -> list[str]:
    m = Model(path)
    return [n for n, vec in m.vectors.items() if vec.causality in ("input", "output") and vec.numeric]


def _columns(res) -> dict[str, np.ndarray]:
    table = res.recorder.table()
    return {c.name: table[:, j] for j, c in enumerate(res.recorder.columns)}


def _reference(path, cols: dict, owner: str, start: dict, rows: int) -> dict[str, np.ndarray]:
    """fmpy.simulate_fmu on ``path`` from 0 to (rows - 1) h at step h, its inputs at t_k those quadturn gave the FMU
    for the step from t_k (the row at t_{k+1} holds them); {quadturn column name: fmpy's values}."""
    m = Model(path)
    md = fmpy.read_model_description(str(path), validate=False)
    ins = [v for v in md.modelVariables if v.causality == "input"]
    signals = None
    if rows > 1 and any(f"{owner}.{v.name}" in cols or f"{owner}.{v.name}[1]" in cols for v in ins):
        dtype = [("time", np.float64)]
        for v in ins:
            size = m.lookup(v.name).size
            typ = np.float32 if v.type == "Float32" else np.float64 if v.type in ("Real", "Float64") else \
                np.bool_ if v.type == "Boolean" else np.int64
            dtype.append((v.name, typ, (size,)) if size > 1 else (v.name, typ))
        signals = np.zeros(rows - 1, dtype=dtype)
        signals["time"] = np.arange(rows - 1) * H
        for v in ins:
            vec = m.lookup(v.name)
            got = np.column_stack([cols[f"{owner}.{s.name}"][1:rows] for s in vec.scalars])
            signals[v.name] = got if vec.size > 1 else got[:, 0]
    outs = [n for n in _recorded(path)]
    r = fmpy.simulate_fmu(str(path), start_time=0.0, stop_time=(rows - 1) * H, step_size=H, output_interval=H,
                          output=outs, start_values=start,
                          input=signals, validate=False, early_return_allowed=True)
    _, first = np.unique(r["time"], return_index=True)  # a rejected step repeats its time: keep the first row
    r = r[first]
    out = {"time": np.asarray(r["time"], dtype=np.float64)}
    for name in outs:
        vec = m.lookup(name)
        vals = np.asarray(r[name]).astype(np.float64)
        for j, s in enumerate(vec.scalars):
            out[f"{owner}.{s.name}"] = vals[:, j] if vals.ndim > 1 else vals
    return out


def _assert_same(cols: dict, ref: dict, owner: str) -> None:
    n = len(ref["time"])
    assert len(cols["time"]) == n and cols["time"].tobytes() == ref["time"].tobytes()
    for key, want in ref.items():
        if key.startswith(owner + "."):
            got = cols[key]
            assert got.tobytes() == want.tobytes(), (key, np.flatnonzero(got != want)[:5], got[:5], want[:5])


@pytest.mark.parametrize("connect", [True, False], ids=["connected", "start-values"])
def test_recorded_outputs_equal_fmpy_at_every_time_stamp(fmus, connect):
    v, paths = fmus
    names = ["integ", "ft", "count"]  # stepped in this order, after the controller
    ex, res = _run(v, paths, names, connect)
    assert res.status == "completed" and not [w for w in res.warnings if "step" in w], res.warnings
    cols = _columns(res)
    for name in names:
        _assert_same(cols, _reference(paths[name], cols, name, PARAMS[v].get(name, {}), N), name)
    t = cols["time"]
    np.testing.assert_array_equal(cols["count.n"], np.round(t / H))  # at t_k: k steps taken
    np.testing.assert_array_equal(cols["count.odd"], np.round(t / H) % 2)
    if not connect:  # u = 0: x(t) = x0 exp(-a t), RK4 at 0.1 ms leaves about 1e-14
        np.testing.assert_allclose(cols["integ.x"], X0 * np.exp(-3.0 * t), rtol=1e-12, atol=0)
        return
    # The inputs an FMU holds at t_k are those of the step from t_{k-1}: the plant's and count's values at t_{k-1}
    # (count is stepped after ft: ft reads its output of the step before), the controller's at t_k (stepped first).
    k = np.arange(1, N)
    u_int = cols["ft.u_i" if v == 2 else "ft.u_Int32"]
    np.testing.assert_array_equal(u_int[k], cols["count.n"][k - 1])
    np.testing.assert_array_equal(cols["ft.u_r" if v == 2 else "ft.u_Float32"][k],
                                  cols["ctrl.theta_b"][k].astype(np.float64 if v == 2 else np.float32))
    y = cols["ft.y_i" if v == 2 else "ft.y_Int32"]
    np.testing.assert_array_equal(y, u_int)  # direct feedthrough
    if v == 3:
        np.testing.assert_array_equal(cols["ft.y_Float32"], cols["ft.u_Float32"])
        assert np.array_equal(cols["ft.u_Float32"], cols["ft.u_Float32"].astype(np.float32))
        np.testing.assert_array_equal(cols["count.big"], 2.0 ** 40 + cols["count.n"])


def test_parameters_of_every_type_reach_the_fmu(fmus):
    v, paths = fmus
    _, res = _run(v, paths, ["ft"], False, duration=0.005)
    cols = _columns(res)
    assert (cols["ft.y_mode"] == 3).all()
    if v == 2:
        assert (cols["ft.y_len"] == 5).all() and res.fmus["ft"]["parameters"]["label"] == "hello"
    else:
        assert (cols["ft.y_len"] == 6).all() and (cols["ft.y_bytes"] == 3).all() and (cols["ft.y_sum"] == 33).all()
        assert res.fmus["ft"]["parameters"]["labels"] == ["hello", "x"]
        assert res.fmus["ft"]["parameters"]["blob"] == "0a0b0c"
        one = {"ft": {"path": str(paths["ft"]), "parameters": {"labels[2]": "wxyz", "blob": "ff"}}}
        res = Execution(scenario.from_dict({"duration": 0.002, "fmus": one, "outputs": {
            "signals": ["ft.y_len", "ft.y_sum"], "interval": H, "replay_rate": 0}})).run()
        cols = _columns(res)  # one element of a String array set, the other kept: "ab" + "wxyz"
        assert (cols["ft.y_len"] == 6).all() and (cols["ft.y_sum"] == 255).all()
        assert res.fmus["ft"]["parameters"]["labels"] == ["ab", "wxyz"]


def test_a_rejected_step_ends_the_run_as_diverged_with_the_rows_fmpy_has(fmus):
    v, paths = fmus
    _, res = _run(v, paths, ["reject"], False)
    assert res.status == "diverged" and "t = 0.050 s" in res.reason, res.reason
    assert ("fmi2Discard" if v == 2 else "fmi3Discard") in res.reason and "step rejected" in res.reason
    cols = _columns(res)
    ref = _reference(paths["reject"], cols, "reject", {}, N)
    assert len(cols["time"]) == 51 and cols["time"][-1] == 50 * H  # the row at the rejected step's start
    _assert_same(cols, ref, "reject")


@pytest.mark.parametrize("conn, words", [
    ("ft.y_r -> integ.u", None), ("count.odd -> integ.u", None), ("count.n -> ft.u_b", "cannot drive"),
    ("integ.x -> ft.u_i", "cannot drive"), ("count.n -> ft.u_i", None),
])
def test_connection_types_fmi2(tmp_path, conn, words):
    paths = {"integ": integrator(tmp_path, 2), "count": counter(tmp_path, 2), "ft": feedthrough(tmp_path, 2)}
    fm = {n: {"path": str(p)} for n, p in paths.items()}
    sc = scenario.from_dict({"duration": 0.01, "fmus": fm, "connections": [conn]})
    if words is None:
        Execution(sc)
        return
    with pytest.raises(scenario.ScenarioError) as e:
        Execution(sc)
    assert e.value.field == "connections[0]" and words in e.value.message


@pytest.mark.parametrize("conn, ok", [
    ("count.n_Int8 -> ft.u_Int16", True), ("count.n_Int16 -> ft.u_Int8", False), ("count.n_UInt8 -> ft.u_Int8", False),
    ("count.n_UInt32 -> ft.u_Int64", True), ("count.n_Int64 -> ft.u_UInt64", False), ("count.odd -> ft.u_UInt8", True),
    ("count.n_UInt64 -> ft.u_Float32", True), ("ft.y_Float32 -> ft.u_Int32", False), ("count.n -> ft.u_Boolean", False),
    ("plant.pos[1] -> ft.u_Int32", False), ("ft.y_e -> ft.u_e", True),
])
def test_connection_types_fmi3(tmp_path_factory, conn, ok):
    d = tmp_path_factory.mktemp("types3")
    paths = {"count": counter(d, 3), "ft": feedthrough(d, 3)}
    sc = scenario.from_dict({"duration": 0.01, "fmus": {n: {"path": str(p)} for n, p in paths.items()},
                             "connections": [conn]})
    if ok:
        Execution(sc)
        return
    with pytest.raises(scenario.ScenarioError) as e:
        Execution(sc)
    assert e.value.field == "connections[0]" and "cannot drive" in e.value.message


@pytest.mark.parametrize("v", [2, 3])
def test_refusals_name_the_field(tmp_path, v):
    ft = feedthrough(tmp_path, v)
    label = "label" if v == 2 else "labels"

    def params(**values):
        return {"ft": {"path": str(ft), "parameters": values}}

    def refused(field, words, **extra):
        data = {"duration": 0.01, "fmus": {"ft": {"path": str(ft)}}, **extra}
        with pytest.raises(scenario.ScenarioError) as e:
            Execution(scenario.from_dict(data))
        assert e.value.field == field and words in e.value.message, e.value

    refused(f"fmus.ft.parameters.{label}", "expected a string", fmus=params(**{label: 3}))
    refused("fmus.ft.parameters.mode", "expected a number", fmus=params(mode="on"))
    refused("fmus.ft.parameters.mode", "whole number", fmus=params(mode=1.5))
    refused("outputs.signals[0]", "only numeric variables", outputs={"signals": [f"ft.{label}"]})
    refused("events[0].target", "events set numeric variables",
            events=[{"time": 0, "target": f"ft.{label}", "action": "set", "value": 1}])
    if v == 3:
        refused("fmus.ft.parameters.blob", "hexadecimal", fmus=params(blob="xyz"))
        refused("events[0].value", "outside", events=[{"time": 0, "target": "ft.u_UInt8", "action": "set",
                                                        "value": 300}])


def test_clocked_and_scheduled_fmus_are_refused(tmp_path):
    path = build(tmp_path, "clocked", 3, [Var("x", "Float64", "output")])
    import zipfile

    with zipfile.ZipFile(path) as z:
        xml = z.read("modelDescription.xml").decode()
        lib = z.read("binaries/x86_64-linux/clocked.so")
    clocked = xml.replace('    <Float64 name="x" valueReference="1"',
                          '    <Clock name="tick" valueReference="2" causality="input" variability="discrete" '
                          'intervalVariability="triggered"/>\n    <Float64 name="x" valueReference="1"')
    scheduled = xml.replace("<CoSimulation", "<ScheduledExecution")
    for name, text, words in (("clocked", clocked, "clocks are not supported"),
                              ("scheduled", scheduled, "Scheduled Execution is not supported")):
        p = tmp_path / f"{name}.fmu"
        with zipfile.ZipFile(p, "w") as z:
            z.writestr("modelDescription.xml", text)
            z.writestr("binaries/x86_64-linux/clocked.so", lib)
        with pytest.raises(scenario.ScenarioError) as e:
            Execution(scenario.from_dict({"duration": 0.01, "fmus": {"c": {"path": str(p)}}}))
        assert e.value.field == "fmus.c.path" and words in e.value.message and "2.0 or 3.0" in e.value.message


def test_the_step_warning_only_where_the_fmu_needs_a_fixed_step(tmp_path):
    assert step_warning(Model(integrator(tmp_path, 3, 1e-4)), H) is None  # 10 internal steps per step
    assert "fixed internal step size 0.0003" in step_warning(Model(integrator(tmp_path, 3, 3e-4)), H)
    hinted = build(tmp_path, "hinted", 2, [Var("x", "Real", "output")])
    assert step_warning(Model(hinted), H) is None  # a default experiment's step is a hint
    fixed = build(tmp_path, "fixed", 2, [Var("x", "Real", "output")],
                  cs_attrs='canHandleVariableCommunicationStepSize="false"')
    import zipfile

    with zipfile.ZipFile(fixed) as z:
        xml, lib = z.read("modelDescription.xml").decode(), z.read("binaries/linux64/fixed.so")
    with zipfile.ZipFile(fixed, "w") as z:
        z.writestr("modelDescription.xml", xml.replace("<ModelVariables>", '<DefaultExperiment stepSize="0.01"/>\n'
                                                       "  <ModelVariables>"))
        z.writestr("binaries/linux64/fixed.so", lib)
    assert "cannot handle a variable communication step" in step_warning(Model(fixed), H)
    assert step_warning(Model(fixed), 0.02) is None
    assert math.isclose(Model(fixed).step_size, 0.01)


def test_an_array_sized_by_a_structural_parameter_has_its_start_size(tmp_path):
    import zipfile

    path = build(tmp_path, "sized", 3, [Var("y", "Float64", "output", size=2)])
    with zipfile.ZipFile(path) as z:
        xml, lib = z.read("modelDescription.xml").decode(), z.read("binaries/x86_64-linux/sized.so")
    xml = xml.replace('<Dimension start="2"/>', '<Dimension valueReference="7"/>').replace(
        "  </ModelVariables>", '    <UInt64 name="n" valueReference="7" causality="structuralParameter" '
        'variability="fixed" start="2"/>\n  </ModelVariables>')
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("modelDescription.xml", xml)
        z.writestr("binaries/x86_64-linux/sized.so", lib)
    m = Model(path)
    assert m.lookup("y").size == 2 and [s.name for s in m.lookup("y").scalars] == ["y[1]", "y[2]"]


def test_the_cli_refuses_a_string_connection_in_one_line_exit_2(tmp_path, capsys):
    from quadturn.cli import main

    ft = feedthrough(tmp_path, 2)
    (tmp_path / "s.yaml").write_text(f"duration: 0.1\nfmus:\n  ft: {{path: {ft}}}\nconnections: [ft.y_s -> ft.u_r]\n")
    assert main(["run", str(tmp_path / "s.yaml"), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "connections[0]" in err and "String" in err and "Real" in err, err
    assert not (tmp_path / "o").exists()
