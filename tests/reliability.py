"""Helpers of the reliability tests: the installed ``quadturn`` command run as a user runs it, in a folder of its
own with a private ``$TMPDIR`` (so that the scratch folders seen are its own), and the process table checked with
psutil."""

from __future__ import annotations

import os
import signal
import subprocess
import threading
import time
from pathlib import Path

import psutil
from test_cli import QUADTURN, ROOT

FLAT = ROOT / "scenarios" / "flat_turn.yaml"
SIGTERM_BIT = 1 << (signal.SIGTERM - 1)


def env_for(folder: Path) -> dict[str, str]:
    """The environment of a command run in ``folder``: ``TMPDIR`` under it (created)."""
    tmp = folder / "tmpdir"
    tmp.mkdir(exist_ok=True)
    return {**os.environ, "TMPDIR": str(tmp)}


def scratch(folder: Path) -> list[str]:
    """The per-process scratch folders under ``folder``'s private TMPDIR."""
    root = folder / "tmpdir" / f"quadturn-{os.getuid()}"
    return sorted(p.name for p in root.iterdir()) if root.is_dir() else []


def run(args, cwd: Path, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([QUADTURN, *map(str, args)], capture_output=True, text=True, cwd=cwd, env=env_for(cwd),
                          timeout=timeout)


def start(args, cwd: Path) -> subprocess.Popen:
    """Start a command with its stdout and stderr on pipes (not a terminal: no progress bar)."""
    return subprocess.Popen([QUADTURN, *map(str, args)], cwd=cwd, env=env_for(cwd), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def wait_for(condition, timeout: float = 120, every: float = 0.005) -> bool:
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            return False
        time.sleep(every)
    return True


def handles_sigterm(pid: int) -> bool:
    """Whether the process has a handler of its own for SIGTERM (``SigCgt`` in /proc): the console script's first
    lines ran."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("SigCgt:"):
                return bool(int(line.split()[1], 16) & SIGTERM_BIT)
    except OSError:
        pass
    return False


def descendants(pid: int) -> list[psutil.Process]:
    try:
        return psutil.Process(pid).children(recursive=True)
    except psutil.NoSuchProcess:
        return []


def command_line(p: psutil.Process) -> str:
    """``p``'s command line, or "" for a process that exited or became a zombie meanwhile."""
    try:
        return " ".join(p.cmdline())
    except psutil.Error:
        return ""


def alive(procs: list[psutil.Process]) -> list[psutil.Process]:
    """Those of ``procs`` still running (a zombie, dead but not yet reaped by its new parent, is not)."""
    left = []
    for p in procs:
        try:
            if p.is_running() and p.status() != psutil.STATUS_ZOMBIE:
                left.append(p)
        except psutil.NoSuchProcess:
            pass
    return left


def in_folder(folder: Path) -> list[int]:
    """Processes (other than zombies) whose working folder is ``folder``: the command and anything it started."""
    pids = []
    for p in psutil.process_iter(["pid", "cwd", "status"]):
        if p.info["cwd"] == str(folder) and p.info["status"] != psutil.STATUS_ZOMBIE:
            pids.append(p.info["pid"])
    return pids


def none_left(procs: list[psutil.Process], folder: Path, timeout: float = 5) -> bool:
    return wait_for(lambda: not alive(procs) and not in_folder(folder), timeout, every=0.05)


def kill_and_read(proc: subprocess.Popen, timeout: float = 10) -> tuple[list[psutil.Process], float | None]:
    """SIGKILL ``proc``; (its descendants just before, seconds until a reader of its stdout and stderr got EOF, or
    None when it got none within ``timeout``). The descendants are killed at the end should any remain, so that
    a failing test leaves none."""
    kids = descendants(proc.pid)
    t0 = time.monotonic()
    proc.kill()
    done = threading.Event()

    def read() -> None:
        proc.stdout.read()
        proc.stderr.read()
        done.set()

    threading.Thread(target=read, daemon=True).start()
    took = time.monotonic() - t0 if done.wait(timeout) else None
    proc.wait()
    return kids, took


def end(procs: list[psutil.Process]) -> None:
    """Kill what a failed test left of ``procs`` (by their ids)."""
    for p in alive(procs):
        try:
            p.kill()
        except psutil.NoSuchProcess:
            pass


def one_line(stderr: str) -> str:
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in stderr, stderr
    return lines[0]
