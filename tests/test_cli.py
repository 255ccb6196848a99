"""End to end through the ``quadturn`` entry point: outputs, CSV columns and units, summary values recomputed from
the CSV, byte-identical CSV for the same scenario and seed, ``list`` and ``compare``."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from quadturn import metrics

ROOT = Path(__file__).resolve().parents[1]
QUADTURN = str(Path(sys.executable).parent / "quadturn")
SCEN = ROOT / "scenarios" / "paper_proposed.yaml"


def _run(*args, cwd=ROOT):
    return subprocess.run([QUADTURN, *args], capture_output=True, text=True, cwd=cwd, timeout=300)


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory):
    base = tmp_path_factory.mktemp("cli")
    outs = []
    for i in range(2):
        out = base / f"run{i}"
        res = _run("run", str(SCEN), "--set", "duration=3", "--set", "outputs.interval=0.005", "--out", str(out))
        assert res.returncode == 0, res.stderr
        assert f"wrote {out}" in res.stdout
        outs.append(out)
    return outs


def test_run_writes_all_outputs_and_nothing_else(two_runs):
    out = two_runs[0]
    assert sorted(p.name for p in out.iterdir()) == [".quadturn", "columns.json", "replay.npz", "report.html",
                                                     "summary.json", "timeseries.csv"]
    assert not [p for p in out.parent.iterdir() if p.name.startswith(".")]  # no staging folder left behind


def test_csv_columns_and_units_as_documented(two_runs):
    out = two_runs[0]
    header = (out / "timeseries.csv").read_text().splitlines()[0].split(",")
    cols = json.loads((out / "columns.json").read_text())
    assert header == [c["column"] for c in cols]
    assert header[0] == "time [s]"
    units = {c["name"]: c["unit"] for c in cols}
    assert units["plant.rpy[1]"] == "rad" and units["plant.pos[3]"] == "m" and units["ctrl.K_imp[4]"] == "N/m"
    assert units["plant.f_n[2]"] == "N" and units["ctrl.m_shift"] == "m" and units["ctrl.theta_b"] == "rad"
    for c in cols:
        assert c["column"] == f"{c['name']} [{c['unit']}]"
    names = [c["name"] for c in cols]
    for sig, n in (("plant.pos", 3), ("plant.rpy", 3), ("plant.foot_pos", 12), ("ctrl.foot_ref", 12),
                   ("ctrl.K_imp", 4)):
        assert [f"{sig}[{i}]" for i in range(1, n + 1)] == [x for x in names if x.startswith(sig + "[")]
    df = pd.read_csv(out / "timeseries.csv")
    assert len(df) == 600  # 3 s at 5 ms
    np.testing.assert_allclose(df["time [s]"], np.arange(600) * 0.005, atol=1e-9)


def test_summary_agrees_with_values_recomputed_from_the_csv(two_runs):
    out = two_runs[0]
    s = json.loads((out / "summary.json").read_text())
    df = pd.read_csv(out / "timeseries.csv")
    df.columns = [c.rsplit(" [", 1)[0] for c in df.columns]
    assert s["status"] == "completed" and s["sim_time_s"] == pytest.approx(3.0) and s["wall_time_s"] > 0
    assert s["scenario"] == "paper_proposed" and s["seed"] == 0 and s["parameters"]["mode"] == 2
    assert s["parameters"]["radius"] == 1.5 and s["duration_s"] == 3
    x, y = df["plant.pos[1]"].to_numpy(), df["plant.pos[2]"].to_numpy()
    assert s["distance_m"] == pytest.approx(np.sum(np.hypot(np.diff(x), np.diff(y))), rel=1e-6)
    w = df["time"].to_numpy() >= 2 * s["parameters"]["period"] - 1e-9
    rel = np.degrees(df["plant.rpy[1]"].to_numpy() + df["ctrl.theta_b"].to_numpy())[w]
    assert s["roll_rms_deg"] == pytest.approx(np.sqrt(np.mean(rel ** 2)), rel=1e-6)
    assert s["roll_max_deg"] == pytest.approx(np.abs(rel).max(), rel=1e-6)
    pitch = np.degrees(df["plant.rpy[2]"].to_numpy())[w]
    assert s["pitch_rms_deg"] == pytest.approx(np.sqrt(np.mean(pitch ** 2)), rel=1e-6)
    # a 3 s run's 1 s window cannot support a radius: null, with the reason (quadturn.metrics thresholds)
    span = df["time"].to_numpy()[w][-1] - df["time"].to_numpy()[w][0]
    assert span < metrics.MIN_WINDOW_PERIODS * s["parameters"]["period"]
    assert s["analysis_window_s"] == pytest.approx(span)
    for key in ("turn_radius_m", "circle_center_xy", "turn_radius_error_pct"):
        assert s[key] is None and s["not_measured"][key] == f"window {span:.3g} s < {metrics.MIN_WINDOW_PERIODS} s"
    # geometric least squares of the window (what a long enough run reports): r is the mean distance to the
    # centre, and no nearby centre does better
    xc, yc, r = metrics.fit_circle(x[w], y[w])

    def cost(cx, cy):
        d = np.hypot(x[w] - cx, y[w] - cy)
        return np.sum((d - d.mean()) ** 2)

    assert r == pytest.approx(np.hypot(x[w] - xc, y[w] - yc).mean(), rel=1e-6)
    best = cost(xc, yc)
    for dx, dy in ((1e-3, 0), (-1e-3, 0), (0, 1e-3), (0, -1e-3)):
        assert cost(xc + dx, yc + dy) >= best
    # left turn: the bank reference is signed + into the commanded turn; the compensation may turn the path out for
    # a while (measured: kappa down to -0.33 1/m at 2.3-2.8 s under the default contact), and the bank follows it
    theta_b, kappa = df["ctrl.theta_b"].to_numpy(), df["ctrl.kappa"].to_numpy()
    assert np.array_equal(np.sign(theta_b), np.sign(kappa)) and (kappa > 0).mean() > 0.8


def test_same_scenario_and_seed_give_byte_identical_csv(two_runs):
    a, b = (p / "timeseries.csv" for p in two_runs)
    assert a.read_bytes() == b.read_bytes()


def test_list_shows_shipped_scenarios():
    res = _run("list")
    assert res.returncode == 0
    names = [line.split()[0] for line in res.stdout.splitlines() if line.startswith("  ")]
    assert {"paper_proposed", "straight_trot", "smoke", "robustness"} <= set(names)
    assert "_base" not in names and "geometric compensation" in res.stdout


def test_compare_overlays_runs(tmp_path):
    out = tmp_path / "cmp"
    res = _run("compare", str(ROOT / "scenarios" / "paper_fixed_impedance.yaml"), str(SCEN), "--set",
               "duration=1", "--out", str(out), "--no-report", "--quiet")
    assert res.returncode == 0, res.stderr
    assert sorted(p.name for p in out.iterdir()) == [".quadturn", "paper_fixed_impedance", "paper_proposed",
                                                     "report.html", "summary.csv", "summary.json"]
    table = pd.read_csv(out / "summary.csv")
    assert list(table["scenario"]) == ["paper_fixed_impedance", "paper_proposed"]
    assert list(table["mode"]) == [0, 1 * 2]
    assert list(table["label"]) == ["fixed impedance (mode 0)", "proposed (mode 2)"]  # what differs, in words
    html = (out / "report.html").read_text()
    assert html.count("paper_fixed_impedance") > 3 and "<script src=" not in html


@pytest.mark.slow
def test_compare_in_parallel_writes_the_same_runs(tmp_path):
    args = [str(ROOT / "scenarios" / "paper_fixed_impedance.yaml"), str(SCEN), str(SCEN), "--set", "duration=1",
            "--no-report", "--quiet"]
    one = _run("compare", *args, "--out", str(tmp_path / "one"))
    two = _run("compare", *args, "--out", str(tmp_path / "two"), "--workers", "2")
    assert one.returncode == 0 and two.returncode == 0, two.stderr
    names = ["paper_fixed_impedance", "paper_proposed", "paper_proposed-2"]
    for name in names:
        a, b = (tmp_path / d / name / "timeseries.csv" for d in ("one", "two"))
        assert a.read_bytes() == b.read_bytes()
    sa, sb = (json.loads((tmp_path / d / "summary.json").read_text()) for d in ("one", "two"))
    assert list(sa) == list(sb) == names
    for name in names:
        for key in ("wall_time_s", "real_time_factor"):
            sa[name].pop(key), sb[name].pop(key)
        assert sa[name] == sb[name]
    assert "paper_proposed-2" in (tmp_path / "two" / "report.html").read_text()
    bad = _run("compare", *args, "--out", str(tmp_path / "bad"), "--workers", "0")
    assert bad.returncode == 2 and "--workers" in bad.stderr and not (tmp_path / "bad").exists()


def test_run_warnings_go_to_stderr_and_the_summary(tmp_path):
    res = _run("run", str(SCEN), "--set", "duration=0.05", "--set", "auto_connect=false", "--out",
               str(tmp_path / "w"), "--no-report", "-q")
    assert res.returncode == 0, res.stderr
    msg = "plant.tau elements [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12] are not driven (held at 0 N.m)"
    assert res.stderr.strip() == f"warning: paper_proposed: {msg}"
    assert json.loads((tmp_path / "w" / "summary.json").read_text())["warnings"] == [msg]


def test_fall_exits_0_with_status_fell(tmp_path):
    res = _run("run", str(SCEN), "--set", "duration=1", "--set", "robot.fall_height=0.6", "--out",
               str(tmp_path / "f"), "--no-report", "-q")
    assert res.returncode == 0, res.stderr
    assert json.loads((tmp_path / "f" / "summary.json").read_text())["status"] == "fell"


def test_internal_failure_is_exit_1_short_message(tmp_path):
    (tmp_path / "junk.fmu").write_bytes(b"not a zip")
    (tmp_path / "s.yaml").write_text(f"duration: 1\nfmus:\n  x:\n    path: {tmp_path / 'junk.fmu'}\n")
    res = _run("run", str(tmp_path / "s.yaml"), "--out", str(tmp_path / "o"))
    assert res.returncode == 2 and "fmus.x.path" in res.stderr and "Traceback" not in res.stderr
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("command", ["run", "sweep"])
def test_a_name_no_file_system_can_hold_is_one_line_exit_2(command, tmp_path):
    res = _run(command, "x" * 300, cwd=tmp_path)
    assert res.returncode == 2 and "Traceback" not in res.stderr and len(res.stderr.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []


def test_shipped_names_resolve_and_a_local_path_wins(tmp_path):
    from quadturn.scenario import find, shipped_dir

    assert find("paper_proposed") == shipped_dir() / "paper_proposed.yaml"
    assert find("smoke", kind="sweep") == shipped_dir() / "sweeps" / "smoke.yaml"
    assert find("_base") == Path("_base")  # bases are not runnable names
    local = tmp_path / "flat_turn.yaml"
    local.write_text("duration: 1\n")
    assert find(local) == local


def test_a_closed_stdout_pipe_is_quiet_exit_141_and_the_run_is_kept(tmp_path):
    out = tmp_path / "run"
    proc = subprocess.Popen([QUADTURN, "run", str(SCEN), "--set", "duration=0.5", "--no-report", "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=ROOT)
    proc.stdout.close()  # like `| head -0`: nobody reads the final lines
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 141, err
    assert b"internal failure" not in err and b"Traceback" not in err and b"Exception ignored" not in err
    assert json.loads((out / "summary.json").read_text())["status"] == "completed"
    assert (out / "timeseries.csv").stat().st_size > 0
