"""Building the FMU: validation, modelDescription content, GUID, determinism, rebuild from sources, CLI."""

import math
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from fmu_models import TOY_DT, TOY_ID, TOY_TABLE, Slave, build_toy_fmu, built_toy_fmu, python_reference, toy_inputs

from quadturn.fmu.modeldescription import interface_guid, parse_unit
from quadturn.fmu.validation import info, validate
from quadturn.varspec import Variable, VariableTable


@pytest.fixture(scope="module")
def fmu():
    return built_toy_fmu()


def test_fmpy_validate_reports_no_problems(fmu):
    assert validate(fmu) == []
    res = subprocess.run([sys.executable, "-m", "fmpy", "validate", str(fmu)], capture_output=True, text=True)
    assert res.returncode == 0, res.stdout + res.stderr


def test_archive_layout(fmu):
    with zipfile.ZipFile(fmu) as zf:
        names = zf.namelist()
    assert names == sorted(names)
    assert f"binaries/linux64/{TOY_ID}.so" in names
    for f in ("fmi2Functions.c", "model.c", f"{TOY_ID}_casadi.c", "model.h", "config.h", "fmi2Functions.h",
              "fmi2FunctionTypes.h", "fmi2TypesPlatform.h"):
        assert f"sources/{f}" in names


def test_model_description_content(fmu):
    md = read_model_description(str(fmu))
    cs = md.coSimulation
    assert md.variableNamingConvention == "structured"
    assert cs.canHandleVariableCommunicationStepSize and cs.canGetAndSetFMUstate and cs.canSerializeFMUstate
    assert cs.providesDirectionalDerivative and not cs.needsExecutionTool
    ex = md.defaultExperiment
    assert (float(ex.startTime), float(ex.stepSize), float(ex.stopTime)) == (0.0, TOY_DT, 10.0)
    rad = next(u for u in md.unitDefinitions if u.name == "rad")
    assert rad.baseUnit.rad == 1
    assert rad.displayUnits[0].name == "deg" and math.isclose(rad.displayUnits[0].factor, 180 / math.pi)
    newton = next(u for u in md.unitDefinitions if u.name == "N")
    assert (newton.baseUnit.kg, newton.baseUnit.m, newton.baseUnit.s) == (1, 1, -2)
    v = {x.name: x for x in md.modelVariables}
    assert float(v["r[2]"].min) == -10.0 and float(v["r[2]"].max) == 10.0
    assert v["tau"].variability == "fixed" and v["gain[1]"].variability == "tunable"
    assert v["mode"].type == "Integer" and v["enable"].type == "Boolean"
    assert v["y[1]"].initial == "calculated" and v["y[1]"].start is None
    deps = {o.variable.name: sorted(d.name for d in o.dependencies) for o in md.outputs}
    assert deps["y[1]"] == ["r[1]"] and deps["y[2]"] == ["r[2]"]
    assert deps["e[1]"] == ["r[1]"] and deps["active"] == ["r[1]"]
    assert deps["z"] == [] and deps["count"] == []  # no direct feedthrough; d acts only through the state
    assert {u.variable.name for u in md.initialUnknowns} == {x.name for x in md.modelVariables
                                                            if x.causality == "output"}


def test_guid_changes_iff_the_interface_changes():
    g = interface_guid(TOY_TABLE, TOY_ID, TOY_DT)
    assert g == interface_guid(TOY_TABLE, TOY_ID, TOY_DT)
    assert g.startswith("{") and len(g) == 38
    vs = list(TOY_TABLE.variables)
    vs[1] = Variable("d", "input", "N", "another description", min=-5.0, max=5.0)
    assert interface_guid(VariableTable(tuple(vs), TOY_TABLE.n_state), TOY_ID, TOY_DT) == g
    vs[1] = Variable("d", "input", "N", "", min=-5.0, max=6.0)
    assert interface_guid(VariableTable(tuple(vs), TOY_TABLE.n_state), TOY_ID, TOY_DT) != g
    assert interface_guid(TOY_TABLE, TOY_ID, 2 * TOY_DT) != g
    assert interface_guid(TOY_TABLE, "other", TOY_DT) != g


def test_unit_parser():
    assert parse_unit("N.m.s/rad") == (1.0, {"kg": 1, "m": 2, "s": -1, "rad": -1})
    assert parse_unit("N/(m.rad)") == (1.0, {"kg": 1, "s": -2, "rad": -1})
    assert parse_unit("1/m") == (1.0, {"m": -1})
    assert parse_unit("deg/s")[0] == pytest.approx(math.pi / 180)
    with pytest.raises(ValueError):
        parse_unit("furlong")


def test_build_is_deterministic(fmu, tmp_path):
    again = build_toy_fmu(tmp_path)
    assert again.read_bytes() == fmu.read_bytes()


def _run_outputs(path, n=300):
    s = Slave(path)
    try:
        s.init({"mode": 1})
        ys = []
        for k in range(n):
            s.set_inputs(toy_inputs(np.array([k * TOY_DT]))[0])
            s.fmu.doStep(k * TOY_DT, TOY_DT)
            ys.append(s.outputs())
        return np.array(ys)
    finally:
        s.fmu.freeInstance()


@pytest.mark.skipif(not shutil.which("cmake"), reason="fmpy compile needs cmake")
def test_fmpy_compile_rebuilds_the_binary_from_sources(fmu, tmp_path):
    stripped = tmp_path / f"{TOY_ID}.fmu"
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(stripped, "w", zipfile.ZIP_DEFLATED) as dst:
        for item in src.infolist():
            if not item.filename.startswith("binaries/"):
                dst.writestr(item, src.read(item))
    res = subprocess.run([sys.executable, "-m", "fmpy", "compile", str(stripped.resolve())],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    with zipfile.ZipFile(stripped) as zf:
        assert f"binaries/linux64/{TOY_ID}.so" in zf.namelist()
    rebuilt, original = _run_outputs(stripped), _run_outputs(fmu)
    np.testing.assert_array_equal(rebuilt, original)
    np.testing.assert_allclose(original[:, :4], _reference_mode1(300)[:, :4], atol=1e-12)


def _reference_mode1(n):
    from fmu_models import start_params

    p = start_params()
    p[TOY_TABLE.offset("mode")[1]] = 1
    return python_reference(toy_inputs(np.arange(n) * TOY_DT), p)


def test_info_describes_the_fmu(fmu):
    text = info(fmu)
    md = read_model_description(str(fmu))
    assert md.guid in text and "providesDirectionalDerivative" in text and "r[1]" in text


def test_missing_wrapper_sources_fail_clearly(monkeypatch, tmp_path):
    import quadturn.resources as r

    monkeypatch.setattr(r, "PACKAGE", tmp_path / "x" / "quadturn")
    monkeypatch.setattr(r, "CHECKOUT", tmp_path)
    with pytest.raises(FileNotFoundError, match="fmus/casadi_cs"):
        r.wrapper_dir()


@pytest.mark.slow
def test_cli_build_prints_the_path_last_and_validates(tmp_path):
    exe = Path(sys.executable).parent / "quadturn"
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "quadturn.cli"]
    res = subprocess.run([*cmd, "fmu", "build", "--out", str(tmp_path)], capture_output=True, text=True,
                         timeout=300)
    assert res.returncode == 0, res.stderr
    path = Path(res.stdout.strip().splitlines()[-1])
    assert path == (tmp_path / "quadturn_ctrl.fmu").resolve() and path.is_file()
    res = subprocess.run([*cmd, "fmu", "validate", str(path)], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0 and "0 problem(s)" in res.stdout, res.stdout + res.stderr
    res = subprocess.run([*cmd, "fmu", "info", str(path)], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0 and "quadturn_ctrl" in res.stdout
    res = subprocess.run([*cmd, "fmu", "info", str(tmp_path / "missing.fmu")], capture_output=True, text=True)
    assert res.returncode == 2


def test_cli_validate_of_an_fmu_with_problems_is_exit_2(fmu, tmp_path):
    import zipfile

    bad = tmp_path / "bad.fmu"
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(bad, "w") as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == "modelDescription.xml":
                data = data.replace(b'variability="continuous"', b'variability="constant"', 1)
            dst.writestr(item, data)
    assert validate(bad)
    exe = Path(sys.executable).parent / "quadturn"
    res = subprocess.run([str(exe), "fmu", "validate", str(bad)], capture_output=True, text=True, timeout=120)
    assert res.returncode == 2 and "Traceback" not in res.stderr + res.stdout
    assert "illegal combination" in res.stdout + res.stderr
