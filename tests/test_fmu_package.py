"""What every FMU carries besides its code: file and folder modes, documentation/index.html generated from the
variables table, licenses/, FMI 3.0's time unit, and ranges that agree with the variables' meanings."""

import math
import os
import stat
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmu_models import TOY_TABLE, Slave, build_toy_fmu, built_toy_fmu
from fmu_robots import ROBOTS, ctrl_inputs, description
from lxml import html

from quadturn.controller.step import TABLE, table
from quadturn.controller.variables import DT
from quadturn.fmu.controller_fmu import controller_fmu
from quadturn.robot import default


@pytest.fixture(scope="module", params=ROBOTS)
def robot(request):
    """HUNTER, and each example-robot-data robot (slow): what every controller FMU carries, on each robot's."""
    return description(request.param)


@pytest.fixture(scope="module")
def fmus(robot):
    return {2: controller_fmu(fmi_version=2, robot=robot), 3: controller_fmu(fmi_version=3, robot=robot),
            "3s": controller_fmu(fmi_version=3, scalar=True, robot=robot)}


def test_entries_are_0644_files_and_0755_folders_each_folder_listed(fmus):
    for fmu in [*fmus.values(), built_toy_fmu(), built_toy_fmu(3)]:
        with zipfile.ZipFile(fmu) as zf:
            infos = zf.infolist()
        names = [i.filename for i in infos]
        folders = {n for n in names if n.endswith("/")}
        assert {"binaries/", "sources/", "documentation/", "licenses/"} <= folders
        for i in infos:
            mode = i.external_attr >> 16
            assert i.create_system == 3
            if i.filename in folders:
                assert (stat.S_ISDIR(mode), stat.S_IMODE(mode)) == (True, 0o755), i.filename
            else:
                assert (stat.S_ISREG(mode), stat.S_IMODE(mode)) == (True, 0o644), i.filename
                parent = i.filename.rpartition("/")[0]
                assert not parent or parent + "/" in folders


def test_fmu_files_and_the_cache_folder_get_the_modes_of_new_files(fmus, tmp_path):
    """mkstemp / mkdtemp make 0600 / 0700: the .fmu and its cache folder are chmodded to what the umask gives a new
    file (0644 and 0755 under 022), so another user or a container can read them; ``--out`` too."""
    mask = os.umask(0)
    os.umask(mask)
    for fmu in fmus.values():
        assert stat.S_IMODE(fmu.stat().st_mode) == 0o666 & ~mask
        assert stat.S_IMODE(fmu.parent.stat().st_mode) == 0o777 & ~mask
    exe = Path(sys.executable).with_name("quadturn")
    res = subprocess.run(["sh", "-c", f'umask 022 && exec "{exe}" fmu build --out "{tmp_path}"'],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    assert stat.S_IMODE((tmp_path / "quadturn_ctrl.fmu").stat().st_mode) == 0o644
    toy = build_toy_fmu(tmp_path / "toy")
    assert stat.S_IMODE(toy.stat().st_mode) == 0o666 & ~mask


def _rows(page, causality):
    """{name cell: [cells]} of the documentation table of ``causality``."""
    title = {"input": "Inputs", "parameter": "Parameters", "output": "Outputs"}[causality]
    table = page.xpath(f"//h3[text()='{title}']/following-sibling::table[1]")[0]
    rows = [[td.text_content() for td in tr.xpath("td")] for tr in table.xpath("tr")[1:]]
    return {r[0].split(" ")[0].split("[")[0]: r for r in rows}


@pytest.mark.parametrize("key", [2, 3, "3s"])
def test_documentation_lists_every_variable_with_unit_range_start_and_meaning(fmus, robot, key):
    from fmpy import read_model_description

    fmu = fmus[key]
    with zipfile.ZipFile(fmu) as zf:
        page = html.fromstring(zf.read("documentation/index.html"))
    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    text = page.text_content()
    assert "Turning Control for Quadruped Robots in Trotting on Irregular Terrain" in text
    assert "Connecting it to a plant" in text and "LF, RF, LH, RH" in text
    assert f"Built for the robot {(robot or default()).name};" in text
    assert "gcc" in page.xpath("//h2[text()='Binaries']/following-sibling::table[1]")[0].text_content()
    tab = table(robot)
    for causality in ("input", "parameter", "output"):
        rows = _rows(page, causality)
        assert sorted(rows) == sorted(v.name for v in tab.of(causality))
        for v in tab.of(causality):
            name, ref, _, unit, rng, start, variability, meaning = rows[v.name]
            assert meaning == v.description and variability == v.fmi_variability
            if v.type == "Real":
                assert unit.split(" ")[0] == v.unit
            first = v.name if key == 3 or v.size == 1 else f"{v.name}[1]"
            assert ref.split("–")[0] == str(vr[first])
            for bound in (v.min, v.max):
                if math.isfinite(bound) and v.type != "Boolean":
                    assert f"{bound:g}" in rng
            if causality != "output":
                assert f"{v.starts[0]:g}" in start
            else:
                assert start == "calculated"


def test_licenses_are_inside_every_fmu(fmus):
    for version, fmu in ((2, fmus[2]), (3, fmus[3]), (3, built_toy_fmu(3))):
        with zipfile.ZipFile(fmu) as zf:
            mit = zf.read("licenses/LICENSE.txt").decode()
            headers = zf.read(f"licenses/fmi{version}-headers.txt").decode()
            header_src = zf.read(f"sources/fmi{version}Functions.h").decode()
        assert "MIT License" in mit and "CasADi" in mit
        assert "2-Clause BSD" in headers and "Copyright" in headers
        body = headers.split("carry this license:\n\n", 1)[1].strip()
        assert body in header_src  # the header's own words, not a paraphrase


def test_fmi3_time_has_the_unit_s_defined_in_unit_definitions(fmus):
    from fmpy import read_model_description

    for fmu in (fmus[3], fmus["3s"], built_toy_fmu(3)):
        md = read_model_description(str(fmu))
        time = md.modelVariables[0]
        assert (time.name, time.causality, time.unit) == ("time", "independent", "s")
        s = next(u for u in md.unitDefinitions if u.name == "s")
        assert (s.baseUnit.s, s.baseUnit.m, s.baseUnit.kg) == (1, 0, 0)


@pytest.mark.parametrize("name", ROBOTS)
def test_ranges_agree_with_the_meanings(name):
    """f_n's meaning says why it may go below 0 and down to what; stated ranges ('in [0, 1)', 'clipped to',
    'at most') are the declared min/max; every start (the robot's geometry and scaled defaults) inside its range;
    the toy's too."""
    f_n = TABLE["f_n"]
    assert f_n.min == -1e5 and "below 0" in f_n.description and "-1e5" in f_n.description
    assert (TABLE["phase"].min, TABLE["phase"].max) == (0.0, 1.0)
    assert (TABLE["K_imp"].min, TABLE["K_imp"].max) == (TABLE["imp_K_min"].min, TABLE["imp_K_max"].max)
    assert (TABLE["r_est"].min, TABLE["r_est"].max) == (0.0, 1e4)
    assert (TABLE["ik_clamped"].min, TABLE["ik_clamped"].max) == (0.0, 1.0)
    assert (TABLE["comp_stage"].min, TABLE["comp_stage"].max) == (0.0, 2.0)
    for v in (*table(description(name)).variables, *TOY_TABLE.variables):
        assert v.min <= min(v.starts) <= max(v.starts) <= v.max or v.causality == "output", v.name


@pytest.mark.parametrize("mode", [0, 2])
def test_outputs_stay_inside_their_declared_ranges_over_10_s(fmus, robot, mode):
    s = Slave(fmus[2], f"range{mode}")
    outs = [v for v in TABLE.of("output")]
    lo = np.concatenate([[v.min] * v.size for v in outs])
    hi = np.concatenate([[v.max] * v.size for v in outs])
    seen_lo, seen_hi = np.full(len(lo), np.inf), np.full(len(lo), -np.inf)
    try:
        s.init({"mode": mode})
        for k in range(round(10.0 / DT)):
            s.set_inputs(ctrl_inputs(k * DT, robot))
            s.fmu.doStep(k * DT, DT)
            y = s.outputs()
            seen_lo, seen_hi = np.minimum(seen_lo, y), np.maximum(seen_hi, y)
    finally:
        s.fmu.freeInstance()
    assert np.all(seen_lo >= lo) and np.all(seen_hi <= hi)
    phase = TABLE.offset("phase")[1]
    assert seen_lo[phase] < 0.01 and seen_hi[phase] > 0.99  # the bounds are the ones actually swept
