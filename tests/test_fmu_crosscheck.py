"""``quadturn fmu crosscheck``: the FMI cross-check kit's layout, and that fmpy simulating each kit FMU with its own
``_in.csv`` and ``_ref.opt`` reproduces its ``_ref.csv``."""

import csv
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from quadturn import __version__

pytestmark = pytest.mark.slow  # three FMUs built and simulated: scripts/test.sh --all, .ci/run

MODELS = ("quadturn_ctrl_straight", "quadturn_ctrl_turn", "quadturn_ctrl_params")


@pytest.fixture(scope="module")
def kit(tmp_path_factory):
    out = tmp_path_factory.mktemp("kit") / "kit"
    res = subprocess.run([str(Path(sys.executable).with_name("quadturn")), "fmu", "crosscheck", "--out", str(out)],
                         capture_output=True, text=True, timeout=900)
    assert res.returncode == 0, res.stderr
    base = out / "fmus" / "2.0" / "cs" / "linux64" / "quadturn" / __version__
    assert [Path(line) for line in res.stdout.split()] == [base / m for m in MODELS]
    return out, base


def _read(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], np.array([[float(x) for x in r] for r in rows[1:]])


def test_layout_follows_the_cross_check_rules(kit):
    from fmpy import read_model_description

    out, base = kit
    assert sorted(p.name for p in base.iterdir()) == sorted(MODELS)
    for m in MODELS:
        folder = base / m
        assert sorted(p.name for p in folder.iterdir()) == sorted(
            [f"{m}.fmu", f"{m}_in.csv", f"{m}_ref.csv", f"{m}_ref.opt", "ReadMe.md"])  # no fmuCheck here
        md = read_model_description(str(folder / f"{m}.fmu"))
        kinds = {v.name: v.causality for v in md.modelVariables}
        ref_names, ref = _read(folder / f"{m}_ref.csv")
        in_names, inputs = _read(folder / f"{m}_in.csv")
        assert ref_names[0] == in_names[0] == "time" and 1 < len(ref_names) <= 11
        assert all(kinds[n] == "output" for n in ref_names[1:])
        assert sorted(in_names[1:]) == sorted(n for n, k in kinds.items() if k == "input")
        assert (folder / f"{m}_ref.csv").read_text().startswith('"time",')  # comma separated, names quoted
        assert (folder / f"{m}_ref.csv").stat().st_size < 1_000_000
        bounds = {v.name: (float(v.min), float(v.max)) for v in md.modelVariables if v.causality == "input"}
        for j, n in enumerate(in_names[1:], start=1):
            assert bounds[n][0] <= inputs[:, j].min() and inputs[:, j].max() <= bounds[n][1], n
        opt = dict(line.split(",") for line in (folder / f"{m}_ref.opt").read_text().splitlines())
        assert {k: float(v) for k, v in opt.items()} == {"StartTime": 0.0, "StopTime": 10.0, "StepSize": 0.01,
                                                          "RelTol": 1e-4}
        assert np.array_equal(ref[:, 0], inputs[:, 0]) and len(ref) == 1001
        assert "FMU Compliance Checker" in (folder / "ReadMe.md").read_text()


@pytest.mark.parametrize("model", MODELS)
def test_fmpy_with_the_kits_inputs_and_options_reproduces_the_reference(kit, model):
    from fmpy import simulate_fmu
    from fmpy.util import read_csv

    folder = kit[1] / model
    opt = {k: float(v) for k, v in (line.split(",") for line in (folder / f"{model}_ref.opt").read_text()
                                    .splitlines())}
    names, ref = _read(folder / f"{model}_ref.csv")
    res = simulate_fmu(str((folder / f"{model}.fmu").resolve()), start_time=opt["StartTime"],
                       stop_time=opt["StopTime"], output_interval=opt["StepSize"],
                       input=read_csv(str(folder / f"{model}_in.csv")), output=names[1:])
    got = np.column_stack([res[n] for n in names[1:]])
    assert got.shape == ref[:, 1:].shape and got.tobytes() == ref[:, 1:].tobytes()  # repr() round-trips doubles
    assert np.max(np.abs(res["time"] - ref[:, 0])) < 1e-12


def test_the_three_experiments_are_the_straight_gait_the_turn_and_the_parameter_change(kit):
    from fmpy import read_model_description

    base = kit[1]
    kappa = {}
    for m in MODELS:
        names, ref = _read(base / m / f"{m}_ref.csv")
        kappa[m] = ref[-1, names.index("kappa")]
    assert kappa["quadturn_ctrl_straight"] == 0.0
    assert kappa["quadturn_ctrl_turn"] > 0.0 and kappa["quadturn_ctrl_params"] < 0.0  # left, right
    starts = {v.name: v.start for v in read_model_description(str(base / MODELS[2] / f"{MODELS[2]}.fmu"))
              .modelVariables}
    assert (starts["mode"], starts["turn_dir"], float(starts["radius"])) == ("0", "-1", 2.0)


def test_a_foreign_folder_and_an_unknown_platform_are_refused(kit, tmp_path):
    from quadturn.fmu.cli import main

    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("keep")
    assert main(["crosscheck", "--out", str(foreign)]) == 2
    assert [p.name for p in foreign.iterdir()] == ["notes.txt"]
    assert main(["crosscheck", "--out", str(tmp_path / "k"), "--platforms", "sparc"]) == 2
    assert not (tmp_path / "k").exists()
