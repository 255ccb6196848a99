"""Interrupts: once runs are under way, the first SIGINT or SIGTERM asks them to stop where they are and keep what
they computed (status ``interrupted``), the second aborts at once (KeyboardInterrupt: nothing kept); before that,
the first aborts.

An :class:`Interrupts` is the ``stop`` check of :meth:`~quadturn.master.Execution.run`. Its count may live in
shared memory (``multiprocessing`` ``RawValue("i")``) so that worker processes follow the parent's: a worker's
own signals only ask for the stop, the parent's second one aborts them too.
"""

from __future__ import annotations

import ctypes
import signal
import threading

SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Interrupts:
    """Counts SIGINT/SIGTERM while installed (``with``, or :meth:`install` in a worker); set :attr:`keeping` when
    the runs start. ``escalate=False`` (a worker) never aborts on its own signals."""

    def __init__(self, state=None, escalate: bool = True):
        self.state = ctypes.c_int(0) if state is None else state
        self.escalate = escalate
        self.keeping = False
        """True once there is something to keep: a first signal then asks for a stop instead of aborting."""
        self.signal: str | None = None
        """The name of the first signal received here (None: none, or the stop came from the parent)."""
        self._previous: dict[int, object] = {}

    def install(self) -> Interrupts:
        if threading.current_thread() is threading.main_thread():
            for s in SIGNALS:
                self._previous[s] = signal.signal(s, self._handle)
        return self

    def __enter__(self) -> Interrupts:
        return self.install()

    def __exit__(self, *exc) -> None:
        for s, handler in self._previous.items():
            signal.signal(s, handler)
        self._previous.clear()

    def _handle(self, signum: int, frame) -> None:
        if self.signal is None:
            self.signal = signal.Signals(signum).name
        if not self.escalate:
            if self.state.value == 0:
                self.state.value = 1
            return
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
