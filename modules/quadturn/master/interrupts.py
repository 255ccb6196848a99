"""Interrupts: once runs are under way, the first SIGINT or SIGTERM asks them to stop where they are and keep what
they computed (status ``interrupted``), the second aborts at once (KeyboardInterrupt: nothing kept); before that,
the first aborts.

An :class:`Interrupts` is the ``stop`` check of :meth:`~quadturn.master.Execution.run`. Its count may live in
shared memory (``multiprocessing`` ``RawValue("i")``): worker processes that check it (and take no signal of their
own, see :func:`worker`) stop and abort with the parent.
"""

from __future__ import annotations

import ctypes
import os
import signal
import threading
from contextlib import contextmanager

SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Interrupts:
    """Counts SIGINT/SIGTERM while installed (``with``); set :attr:`keeping` when the runs start."""

    def __init__(self, state=None):
        self.state = ctypes.c_int(0) if state is None else state
        self.keeping = False
        """True once there is something to keep: a first signal then asks for a stop instead of aborting."""
        self.signal: str | None = None
        """The name of the first signal received."""
        self._previous: dict[int, object] = {}

    def __enter__(self) -> Interrupts:
        if threading.current_thread() is threading.main_thread():
            for s in SIGNALS:
                self._previous[s] = signal.signal(s, self._handle)
        return self

    def __exit__(self, *exc) -> None:
        for s, handler in self._previous.items():
            signal.signal(s, handler)
        self._previous.clear()

    def _handle(self, signum: int, frame) -> None:
        if self.signal is None:
            self.signal = signal.Signals(signum).name
        self.state.value = 2 if self.state.value or not self.keeping else 1
        if self.state.value == 2:
            raise KeyboardInterrupt

    @property
    def requested(self) -> bool:
        return self.state.value > 0

    def __call__(self) -> bool:
        """True once a stop is asked for; raises KeyboardInterrupt once an abort is."""
        if self.state.value >= 2:
            raise KeyboardInterrupt
        return self.state.value > 0


@contextmanager
def blocked():
    """SIGINT and SIGTERM held back in this thread (delivered on exit); processes started meanwhile are born with
    them blocked."""
    old = signal.pthread_sigmask(signal.SIG_BLOCK, SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


PR_SET_PDEATHSIG = 1
"""prctl(2): the signal a process gets when the thread that started it ends (Linux)."""


def die_with_parent(parent: int) -> None:
    """End this process when ``parent`` (the process that started it, from its main thread) ends, SIGKILL
    included: ``prctl(PR_SET_PDEATHSIG, SIGKILL)`` on Linux, elsewhere a watchdog thread polling the parent's pid;
    at once when the parent is already gone."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        armed = libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0) == 0
    except (OSError, AttributeError):
        armed = False
    if os.getppid() != parent:
        os._exit(1)
    if not armed:
        threading.Thread(target=_watch, args=(parent,), daemon=True, name="quadturn-parent-watch").start()


def _watch(parent: int) -> None:
    import time

    while os.getppid() == parent:
        time.sleep(0.2)
    os._exit(1)


def worker(state, parent: int) -> Interrupts:
    """Set up a worker process started under :func:`blocked` by ``parent``: dies with it (:func:`die_with_parent`),
    in a process group of its own (a terminal's Ctrl-C goes to the parent only), SIGINT ignored, SIGTERM default;
    returns the check following the parent's ``state``."""
    die_with_parent(parent)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    os.setpgrp()
    signal.pthread_sigmask(signal.SIG_UNBLOCK, SIGNALS)
    return Interrupts(state)
