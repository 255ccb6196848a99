"""Sweeps on a TLS-only cluster (issue 35): ``dask scheduler`` and two ``dask worker`` processes of this venv with
certificates made here (``tests/tls_certs.py``), loopback only, killed by process group at the end. The smoke
sweep over tls:// gives the bytes of a LocalCluster; a client without certificates, with another CA's, over
tcp://, or facing a silent peer ends with exit 2 and one line naming the address, nothing written."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from quadturn import cli
from quadturn.sweep.results import METRIC_COLUMNS
from quadturn.sweep.spec import load_sweep

pytest.importorskip("cryptography")
import tls_certs  # noqa: E402  (needs cryptography)

ROOT = Path(__file__).resolve().parents[1]
SMOKE = ROOT / "scenarios" / "sweeps" / "smoke.yaml"
BIN = Path(sys.executable).parent
TIMING = {"wall_time_s", "real_time_factor", "task_time_s"}
METRICS = ["id", "status", *(c for c in METRIC_COLUMNS if c not in TIMING)]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _clean_env() -> dict[str, str]:
    """This process's environment without any dask setting (the CLI's own options under test decide)."""
    return {k: v for k, v in os.environ.items() if not k.startswith("DASK_")}


class TLSCluster:
    """A TLS-only scheduler (``require-encryption``) and one ``dask worker`` command with two processes, each
    started in a session of its own so that the whole process group can be ended."""

    def __init__(self, tmp: Path, nworkers: int = 2):
        certs = tmp / "certs"
        self.ca = tls_certs.authority(certs, "cluster")
        self.other = tls_certs.authority(certs, "other")
        self.client = self.ca.issue(certs, "client")
        self.stranger = self.other.issue(certs, "client")
        sched, worker = self.ca.issue(certs, "scheduler"), self.ca.issue(certs, "worker")
        self.port = _free_port()
        self.address = f"tls://127.0.0.1:{self.port}"
        env = {**_clean_env(), "DASK_DISTRIBUTED__COMM__REQUIRE_ENCRYPTION": "True"}
        logs = tmp / "logs"
        logs.mkdir()
        self.procs: list[subprocess.Popen] = []
        self._start([str(BIN / "dask"), "scheduler", "--host", "127.0.0.1", "--port", str(self.port),
                     "--protocol", "tls", "--dashboard-address", ":0", *_tls(self.ca, sched)], tmp, env,
                    logs / "scheduler.log")
        work = tmp / "worker-cwd"
        work.mkdir()
        self._start([str(BIN / "dask"), "worker", self.address, "--nworkers", str(nworkers), "--nthreads", "1",
                     "--local-directory", str(work), "--no-dashboard", *_tls(self.ca, worker)], work, env,
                    logs / "worker.log")
        self._wait(nworkers)

    def _start(self, cmd: list[str], cwd: Path, env: dict[str, str], log: Path) -> None:
        with log.open("wb") as f:
            self.procs.append(subprocess.Popen(cmd, cwd=cwd, env=env, stdout=subprocess.DEVNULL, stderr=f,
                                               start_new_session=True))

    def security(self):
        from distributed.security import Security

        return Security(tls_ca_file=str(self.ca.cert), tls_client_cert=str(self.client.cert),
                        tls_client_key=str(self.client.key), require_encryption=True)

    def _wait(self, n: int) -> None:
        from distributed import Client

        deadline = time.monotonic() + 90
        while True:
            assert all(p.poll() is None for p in self.procs), "a cluster process died"
            assert time.monotonic() < deadline, "the TLS cluster did not come up"
            try:
                with Client(self.address, security=self.security(), timeout="5s") as c:
                    while len(c.scheduler_info()["workers"]) < n:
                        assert time.monotonic() < deadline, "the workers did not connect"
                        time.sleep(0.2)
                return
            except OSError:
                time.sleep(0.3)

    def close(self) -> None:
        for p in reversed(self.procs):
            _signal_group(p, signal.SIGTERM)
        for p in reversed(self.procs):
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                _signal_group(p, signal.SIGKILL)
                p.wait(timeout=10)
        for p in self.procs:  # the group's children (the worker's nanny processes) too
            _signal_group(p, signal.SIGKILL)


def _signal_group(p: subprocess.Popen, sig: int) -> None:
    try:
        os.killpg(p.pid, sig)
    except ProcessLookupError:
        pass


def _tls(ca: tls_certs.Authority, pair: tls_certs.Pair) -> list[str]:
    return ["--tls-ca-file", str(ca.cert), "--tls-cert", str(pair.cert), "--tls-key", str(pair.key)]


def _group_gone(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return True
    return False


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    c = TLSCluster(tmp_path_factory.mktemp("tls"))
    try:
        yield c
    finally:
        c.close()
    deadline = time.monotonic() + 10
    while not all(_group_gone(p.pid) for p in c.procs):
        assert time.monotonic() < deadline, "a cluster process outlived the tests"
        time.sleep(0.1)


def _quadturn(args: list[str], cwd: Path, timeout: float = 60) -> subprocess.CompletedProcess:
    env = {**_clean_env(), "QUADTURN_CACHE_DIR": os.environ.get("QUADTURN_CACHE_DIR", str(cwd / ".cache"))}
    return subprocess.run([str(BIN / "quadturn"), *args], cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=timeout)


def _table(folder: Path) -> pd.DataFrame:
    return pd.read_csv(folder / "results.csv")[METRICS].sort_values("id").reset_index(drop=True)


@pytest.mark.slow
def test_smoke_sweep_over_tls_gives_the_bytes_of_a_local_cluster(cluster, tmp_path, monkeypatch):
    for k in [k for k in os.environ if k.startswith("DASK_")]:
        monkeypatch.delenv(k)
    tls_out, local_out = tmp_path / "tls", tmp_path / "local"
    short = ["--set", "duration=1"]  # the smoke sweep's six runs, shorter (the tests' time budget)
    code = cli.main(["sweep", str(SMOKE), "--scheduler", cluster.address, "--out", str(tls_out), "--timeseries",
                     "-q", *short, *_tls(cluster.ca, cluster.client)])
    assert code == 0
    remote = _table(tls_out)
    assert len(remote) == len(load_sweep(SMOKE).runs) and (remote["status"] == "completed").all()
    workers = {w for w in pd.read_json(tls_out / "runs.jsonl", lines=True)["worker"]}
    assert len(workers) == 2
    assert cli.main(["sweep", str(SMOKE), "--workers", "2", "--out", str(local_out), "--timeseries", "-q",
                     *short]) == 0
    pd.testing.assert_frame_equal(remote, _table(local_out))
    for rid in remote["id"]:
        assert (tls_out / "runs" / rid / "timeseries.csv").read_bytes() == \
            (local_out / "runs" / rid / "timeseries.csv").read_bytes()


def _refused(capfd, args: list[str], out: Path, *words: str) -> str:
    """``quadturn ARGS`` in this process: exit 2, exactly one line on stderr (file descriptor 2: dask's log
    handlers included) holding ``words``, and no ``out``."""
    code = cli.main(args)
    err = capfd.readouterr().err
    lines = err.strip().splitlines()
    assert code == 2, err
    assert len(lines) == 1 and lines[0].startswith("quadturn: error: "), err
    assert not out.exists()
    for w in words:
        assert w in lines[0], lines[0]
    return lines[0]


def test_clients_the_cluster_does_not_trust_are_refused_with_one_line(cluster, tmp_path, capfd):
    out = tmp_path / "out"
    base = ["sweep", str(SMOKE), "--out", str(out), "-q", "--connect-timeout", "5"]
    tcp = f"tcp://127.0.0.1:{cluster.port}"
    # no certificates at all (the issue's "TLS expects a ssl_context argument" TypeError)
    _refused(capfd, [*base, "--scheduler", cluster.address], out, cluster.address, "--tls-ca-file")
    # another CA's certificates: the client does not trust the scheduler
    _refused(capfd, [*base, "--scheduler", cluster.address, *_tls(cluster.other, cluster.stranger)], out,
             cluster.address, "not signed by the CA", str(cluster.other.cert))
    # the cluster's CA but a certificate another CA signed: the scheduler refuses the client (the client sees its
    # alert or, as often, only the closed connection: both say so)
    _refused(capfd, [*base, "--scheduler", cluster.address, *_tls(cluster.ca, cluster.stranger)], out,
             cluster.address, f"does not accept the client certificate {cluster.stranger.cert}")
    # tcp:// to the TLS-only scheduler, with certificates (the issue's "encryption required" RuntimeError) ...
    _refused(capfd, [*base, "--scheduler", tcp, *_tls(cluster.ca, cluster.client)], out, tcp, "tls://")
    # ... and without: the scheduler drops the plain connection
    line = _refused(capfd, [*base, "--scheduler", tcp], out, tcp, "tls://")
    assert line.endswith("(--debug shows the underlying exception)")
    assert cli.main([*base, "--scheduler", tcp, "--debug"]) == 2
    err = capfd.readouterr().err
    assert "Traceback" in err and "ConnectionResetError" in err and not out.exists()


@pytest.mark.slow
def test_a_port_where_nothing_listens_is_named(tmp_path, capfd):
    out = tmp_path / "out"
    address = f"tcp://127.0.0.1:{_free_port()}"
    t0 = time.monotonic()
    # distributed retries a refused connection until the timeout and then names the last attempt's error; with a
    # 1 s wait on a loaded machine its first attempt could still be under way (a timeout, not a refusal)
    _refused(capfd, ["sweep", str(SMOKE), "--out", str(out), "-q", "--scheduler", address, "--connect-timeout", "5"],
             out, address, "nothing listens there")
    assert time.monotonic() - t0 < 5 + 10


def test_a_scheduler_that_does_not_answer_is_an_error_within_the_timeout(tmp_path):
    """The installed command against a peer that accepts and stays silent (distributed alone waits forever
    for its handshake on tcp://)."""
    out = tmp_path / "out"
    with socket.socket() as silent:  # accepts connections (the kernel's backlog) and never says a word
        silent.bind(("127.0.0.1", 0))
        silent.listen()
        address = f"tcp://127.0.0.1:{silent.getsockname()[1]}"
        t0 = time.monotonic()
        res = _quadturn(["sweep", str(SMOKE), "--out", str(out), "-q", "--scheduler", address,
                         "--connect-timeout", "1.5"], tmp_path)
        elapsed = time.monotonic() - t0
    lines = res.stderr.strip().splitlines()
    assert res.returncode == 2 and len(lines) == 1, res.stderr
    assert address in lines[0] and "no answer within 1.5 s" in lines[0] and "--connect-timeout" in lines[0]
    assert not out.exists()
    assert elapsed < 1.5 + 15  # the bound holds (interpreter start-up and imports aside)


def test_tls_files_are_checked_before_anything_runs(tmp_path, capfd):
    certs = tmp_path / "certs"
    ca = tls_certs.authority(certs, "ca")
    a, b = ca.issue(certs, "a"), ca.issue(certs, "b")
    out = tmp_path / "out"
    base = ["sweep", str(SMOKE), "--out", str(out), "-q", "--scheduler", "tls://127.0.0.1:1"]
    missing = certs / "missing.crt"
    line = _refused(capfd, [*base, "--tls-ca-file", str(ca.cert), "--tls-cert", str(missing), "--tls-key",
                            str(a.key)], out, f"--tls-cert {missing}")
    assert line.endswith("no such file")
    _refused(capfd, [*base, *_tls(ca, tls_certs.Pair(a.cert, b.key))], out, str(a.cert), str(b.key),
             "the key does not belong to the certificate")
    _refused(capfd, [*base, "--tls-ca-file", str(a.key), "--tls-cert", str(a.cert), "--tls-key", str(a.key)], out,
             f"--tls-ca-file {a.key}", "not a PEM CA certificate")
    sec = tmp_path / "security.yaml"
    sec.write_text("ca-file: certs/ca-ca.crt\nclient: {cert: certs/ca-a.crt, key: certs/ca-a.key}\nkey-file: x\n")
    _refused(capfd, [*base, "--security", str(sec)], out, str(sec), "'key-file'")
    sec.write_text("ca-file: certs/ca-ca.crt\nmin-version: 1.1\n")  # dask knows 1.2 and 1.3 only
    _refused(capfd, [*base, "--security", str(sec)], out, str(sec), "min-version", "1.2, 1.3")
    sec.write_text("ca-file: certs/ca-ca.crt\nclient: {cert: certs/ca-a.crt, key: certs/nothing.key}\n")
    _refused(capfd, [*base, "--security", str(sec)], out, str(certs / "nothing.key"), "no such file")
    # plain tcp:// while --security requires encryption: found before any connection
    sec.write_text("ca-file: certs/ca-ca.crt\nclient: {cert: certs/ca-a.crt, key: certs/ca-a.key}\n")
    _refused(capfd, ["sweep", str(SMOKE), "--out", str(out), "-q", "--scheduler", "tcp://127.0.0.1:1", "--security",
                     str(sec)], out, "tcp://127.0.0.1:1", "encryption is required")


def test_security_file_and_dask_config_reach_the_client(cluster, tmp_path, monkeypatch):
    """The other two ways in: a ``--security`` file in dask's config layout, and dask's own configuration (as
    the DASK_DISTRIBUTED__COMM__TLS__* variables set it) with no option at all."""
    import dask

    sec = tmp_path / "security.yaml"
    sec.write_text(f"distributed:\n  comm:\n    require-encryption: true\n    tls:\n"
                   f"      ca-file: {cluster.ca.cert}\n"
                   f"      client: {{cert: {cluster.client.cert}, key: {cluster.client.key}}}\n")
    args = ["sweep", str(SMOKE), "--scheduler", cluster.address, "--limit", "1", "-q", "--set", "duration=0.5"]
    assert cli.main([*args, "--out", str(tmp_path / "file"), "--security", str(sec)]) == 0
    with dask.config.set({"distributed.comm.require-encryption": True, "distributed.comm.tls.ca-file":
                          str(cluster.ca.cert), "distributed.comm.tls.client.cert": str(cluster.client.cert),
                          "distributed.comm.tls.client.key": str(cluster.client.key)}):
        assert cli.main([*args, "--out", str(tmp_path / "config")]) == 0
    for name in ("file", "config"):
        assert (_table(tmp_path / name)["status"] == "completed").all()


def test_the_options_make_the_local_cluster_speak_tls(tmp_path):
    """Without --scheduler the same options give an embedded LocalCluster whose scheduler, workers and client
    use them (the client's certificate serving all three), so that even a local sweep is encrypted."""
    from quadturn.sweep.cluster import security_from
    from quadturn.sweep.runner import connect

    certs = tmp_path / "certs"
    ca = tls_certs.authority(certs, "ca")
    pair = ca.issue(certs, "local")
    security = security_from(str(ca.cert), str(pair.cert), str(pair.key), local=True)
    assert security.tls_worker_cert == security.tls_scheduler_cert == str(pair.cert)
    client, cluster = connect(1, None, security)
    try:
        assert cluster.scheduler_address.startswith("tls://127.0.0.1:")
        workers = client.scheduler_info()["workers"]
        assert len(workers) == 1 and all(w.startswith("tls://") for w in workers)
        assert client.submit(sum, [1, 2]).result() == 3
    finally:
        client.close()
        cluster.close()


def test_a_timed_out_connect_to_a_closed_port_is_still_named_a_refusal():
    """distributed's retries can run out while the last attempt is under way (a loaded machine): the error is a
    timeout, yet the port refuses; only a port that accepts is "no answer"."""
    from distributed.security import Security

    from quadturn.sweep.cluster import explain

    closed = f"tcp://127.0.0.1:{_free_port()}"
    assert "nothing listens there" in str(explain(TimeoutError(), closed, Security(), 5))
    with socket.socket() as silent:
        silent.bind(("127.0.0.1", 0))
        silent.listen()
        address = f"tcp://127.0.0.1:{silent.getsockname()[1]}"
        assert "no answer within 5 s" in str(explain(TimeoutError(), address, Security(), 5))
