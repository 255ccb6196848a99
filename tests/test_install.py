"""quadturn as an installed package: a wheel in a fresh venv, used from empty folders, and sweeps on a Dask
cluster whose workers see neither the checkout nor the client's folders.

The fresh venv gets the wheel with a plain ``pip install`` (dependencies from the package index, as a user
would). Where the tests run as root and ``unshare`` works, the workers run in a private mount namespace with a
tmpfs over the checkout and over the client's output folder, so a task that needs a client path fails.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import pandas as pd
import pytest
from setuptools import find_packages

from quadturn.sweep.spec import load_sweep

pytestmark = pytest.mark.slow  # wheels built and installed into fresh venvs: scripts/test.sh --all, .ci/run

ROOT = Path(__file__).resolve().parents[1]
SMOKE = ROOT / "scenarios" / "sweeps" / "smoke.yaml"
METRICS = ["id", "status", "turn_radius_m", "turn_radius_error_pct", "roll_rms_deg", "pitch_rms_deg", "distance_m",
           "sim_time_s"]


def _pip(*args: str, cwd: Path | None = None) -> None:
    res = subprocess.run([*args, "--quiet", "--disable-pip-version-check"], cwd=cwd, capture_output=True, text=True,
                         timeout=900)
    assert res.returncode == 0, res.stdout + res.stderr


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    """``python -m build``: the sdist, then the wheel built from the sdist (so both carry every file)."""
    dist = tmp_path_factory.mktemp("dist")
    res = subprocess.run([sys.executable, "-m", "build", "--outdir", str(dist), str(ROOT)], capture_output=True,
                         text=True, timeout=900)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    (whl,) = dist.glob("quadturn-*.whl")
    return whl


@pytest.fixture(scope="module")
def venv(wheel, tmp_path_factory) -> Path:
    """A fresh venv with the wheel installed (not editable) and nothing from the checkout."""
    root = tmp_path_factory.mktemp("venv") / "v"
    subprocess.run([sys.executable, "-m", "venv", str(root)], check=True, timeout=300)
    _pip(str(root / "bin" / "python"), "-m", "pip", "install", str(wheel))
    return root


def _env(tmp: Path, name: str) -> dict[str, str]:
    """An environment with its own HOME and cache: nothing of the developer's machine but the installed venv."""
    home = tmp / f"home-{name}"
    home.mkdir(exist_ok=True)
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PYTHON", "QUADTURN", "VIRTUAL_ENV"))}
    return {**env, "HOME": str(home), "QUADTURN_CACHE_DIR": str(home / "cache"), "PYTHONNOUSERSITE": "1"}


def _q(venv: Path, cwd: Path, env: dict[str, str], *args: str, timeout: float = 600) -> subprocess.CompletedProcess:
    return subprocess.run([str(venv / "bin" / "quadturn"), *args], cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=timeout)


def test_the_wheel_holds_every_package_and_file_the_commands_need(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    for pkg in find_packages(str(ROOT / "modules")):
        assert f"{pkg.replace('.', '/')}/__init__.py" in names, f"{pkg} is missing from pyproject's packages"
    shipped = {p.relative_to(ROOT / "scenarios").as_posix() for p in (ROOT / "scenarios").rglob("*.yaml")}
    assert shipped and {n.removeprefix("quadturn/_scenarios/") for n in names if "_scenarios/" in n} == shipped
    for name in ("quadturn/_wrapper/fmi2Functions.c", "quadturn/_wrapper/model.h", "quadturn/data/hunter.urdf",
                 "quadturn/master/algorithm.c", "quadturn/plant/native.c"):
        assert name in names
    assert not any("fmus/build" in n or n.endswith((".fmu", ".so")) for n in names)


def test_installed_commands_work_from_an_empty_folder(venv, tmp_path):
    env = _env(tmp_path, "user")
    work = tmp_path / "empty"
    work.mkdir()
    py = subprocess.run([str(venv / "bin" / "python"), "-c", "import quadturn; print(quadturn.__file__)"], cwd=work,
                        env=env, capture_output=True, text=True, check=True)
    assert Path(py.stdout.strip()).is_relative_to(venv)
    res = _q(venv, work, env, "--version")
    assert res.returncode == 0 and res.stdout.startswith("quadturn ")
    res = _q(venv, work, env, "list")
    assert res.returncode == 0, res.stderr
    assert "paper_proposed" in res.stdout and "smoke" in res.stdout and str(ROOT) not in res.stdout
    res = _q(venv, work, env, "fmu", "build")
    assert res.returncode == 0, res.stderr
    fmu = Path(res.stdout.strip().splitlines()[-1])
    assert fmu.is_file() and fmu.is_relative_to(Path(env["QUADTURN_CACHE_DIR"]))
    again = _q(venv, work, env, "fmu", "build", "--out", "copy")
    assert again.returncode == 0 and Path(again.stdout.strip().splitlines()[-1]) == (work / "copy" /
                                                                                      "quadturn_ctrl.fmu")
    assert (work / "copy" / "quadturn_ctrl.fmu").read_bytes() == fmu.read_bytes()
    res = _q(venv, work, env, "run", "paper_proposed", "--set", "duration=2", "-q", "--out", "r")
    assert res.returncode == 0, res.stderr
    summary = json.loads((work / "r" / "summary.json").read_text())
    assert summary["status"] == "completed" and summary["sim_time_s"] == pytest.approx(2.0)
    assert summary["backend"] == "native", summary["warnings"]  # the C sources came with the wheel
    # a user's own scenario next to nothing: its base is found among the shipped ones
    (work / "my.yaml").write_text("base: _base.yaml\nduration: 1\nterrain: {kind: flat}\n")
    res = _q(venv, work, env, "run", "./my.yaml", "-q", "--out", "mine", "--no-report")
    assert res.returncode == 0, res.stderr
    assert sorted(p.name for p in work.iterdir() if not p.name.startswith(".")) == ["copy", "mine", "my.yaml", "r"]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _isolation_works() -> bool:
    if os.geteuid() != 0 or shutil.which("unshare") is None:
        return False
    return subprocess.run(["unshare", "-m", "true"], capture_output=True).returncode == 0


class _Cluster:
    """``dask scheduler`` and ``dask worker`` from the installed venv, the workers in an empty folder and, where
    possible, in a mount namespace that hides ``hidden`` (the checkout, the client's folders)."""

    def __init__(self, venv: Path, tmp: Path, hidden: list[Path], nworkers: int = 2):
        self.port = _free_port()
        self.address = f"tcp://127.0.0.1:{self.port}"
        dask = str(venv / "bin" / "dask")
        env = _env(tmp, "worker")
        self.procs = [subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", str(self.port),
                                        "--dashboard-address", ":0"], cwd=tmp, env=env,
                                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
        work = tmp / "worker-cwd"
        work.mkdir(exist_ok=True)
        cmd = [dask, "worker", self.address, "--nworkers", str(nworkers), "--nthreads", "1",
               "--local-directory", str(work), "--no-dashboard"]
        self.isolated = _isolation_works()
        if self.isolated:
            mounts = " && ".join(f"mount -t tmpfs none '{p}'" for p in hidden)
            cmd = ["unshare", "-m", "sh", "-c", f"mount --make-rprivate / && {mounts} && exec \"$@\"", "sh", *cmd]
        self.procs.append(subprocess.Popen(cmd, cwd=work, env=env, stdout=subprocess.DEVNULL,
                                           stderr=subprocess.DEVNULL))
        self._wait(nworkers)

    def _wait(self, n: int) -> None:
        from distributed import Client

        deadline = time.monotonic() + 120
        with Client(self.address, timeout="60s") as c:
            while len(c.scheduler_info()["workers"]) < n:
                assert time.monotonic() < deadline, "the workers did not connect"
                assert all(p.poll() is None for p in self.procs), "a cluster process died"
                time.sleep(0.2)

    def close(self) -> None:
        for p in reversed(self.procs):
            p.send_signal(signal.SIGTERM)
        for p in reversed(self.procs):
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                p.kill()


@pytest.fixture(scope="module")
def cluster(venv, tmp_path_factory):
    tmp = tmp_path_factory.mktemp("cluster")
    client_dir = tmp / "client"
    client_dir.mkdir()
    c = _Cluster(venv, tmp, [ROOT, client_dir])
    c.client_dir = client_dir
    yield c
    c.close()


def _table(folder: Path) -> pd.DataFrame:
    return pd.read_csv(folder / "results.csv")[METRICS].sort_values("id").reset_index(drop=True)


def test_remote_workers_without_the_checkout_run_the_smoke_sweep(venv, cluster, tmp_path):
    env = _env(tmp_path, "client")
    out = cluster.client_dir / "smoke"
    res = _q(venv, cluster.client_dir, env, "sweep", "smoke", "--scheduler", cluster.address, "--out", str(out),
             "--timeseries", "-q")
    assert res.returncode == 0, res.stdout + res.stderr
    remote = _table(out)
    assert (remote["status"] == "completed").all(), pd.read_csv(out / "results.csv")[["id", "error"]]
    assert len(remote) == len(load_sweep(SMOKE).runs)
    workers = {json.loads(line)["worker"] for line in (out / "runs.jsonl").read_text().splitlines()}
    assert len(workers) == 2
    # the same sweep on a LocalCluster of the same installation gives the same metrics and time series bytes
    local = tmp_path / "local"
    res = _q(venv, tmp_path, env, "sweep", "smoke", "--out", str(local), "--workers", "2", "--timeseries", "-q")
    assert res.returncode == 0, res.stdout + res.stderr
    pd.testing.assert_frame_equal(remote, _table(local))
    for rid in remote["id"]:
        assert (out / "runs" / rid / "timeseries.csv").read_bytes() == \
            (local / "runs" / rid / "timeseries.csv").read_bytes()
    if not cluster.isolated:
        pytest.skip("ran, but without a mount namespace hiding the checkout (needs root and unshare)")
    from distributed import Client

    with Client(cluster.address, timeout="30s") as c:
        seen = c.run(os.listdir, str(ROOT))
    assert len(seen) == 2 and all(v == [] for v in seen.values())  # the workers saw an empty checkout


def test_remote_sweep_interrupted_and_resumed_runs_each_id_once(venv, cluster, tmp_path):
    env = _env(tmp_path, "client")
    sweep = cluster.client_dir / "nine.yaml"
    flat = ROOT / "scenarios" / "flat_turn.yaml"
    sweep.write_text(f"scenario: {flat}\nset: {{duration: 3, outputs.interval: 0.05}}\n"
                     "grid: {fmus.ctrl.parameters.mode: [0, 1, 2]}\nseeds: [0, 1, 2]\n")
    out = cluster.client_dir / "nine"
    runs = out / "runs.jsonl"
    cmd = [str(venv / "bin" / "quadturn"), "sweep", str(sweep), "--scheduler", cluster.address, "--out", str(out),
           "-q"]
    proc = subprocess.Popen(cmd, cwd=cluster.client_dir, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and (not runs.is_file() or not runs.read_text().count("\n")):
            time.sleep(0.05)
        proc.send_signal(signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, stdout + stderr
    assert "Traceback" not in stderr and stderr.count("\n") <= 2, stderr
    done = [json.loads(line)["id"] for line in runs.read_text().splitlines()]
    assert 1 <= len(done) < 9
    res = subprocess.run(cmd, cwd=cluster.client_dir, env=env, capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stdout + res.stderr
    ids = [json.loads(line)["id"] for line in runs.read_text().splitlines()]
    assert ids[: len(done)] == done and len(ids) == len(set(ids)) == 9
    assert sorted(ids) == sorted(r.id for r in load_sweep(sweep).runs)
