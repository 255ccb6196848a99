"""The console script's interrupt: SIGINT and SIGTERM raise KeyboardInterrupt where they land (:func:`interrupt`),
and the signal is also recorded here, because an extension can swallow that exception: CasADi's SWIG argument
conversion calls Python helpers (``DM_from_array``) and takes any exception they raise for "not this overload", so
a Ctrl-C landing there during an FMU build was lost and the build ran on to exit 0. Long native phases call
:func:`check` when they return; an error that follows a recorded signal is reported as the interrupt (a signal
inside ``import dartpy`` surfaces as pybind11's ImportError)."""

received: int | None = None
"""The first SIGINT or SIGTERM the console script's handler saw (None: none)."""


def interrupt(signum, frame):
    """The console script's handler: record ``signum``, raise KeyboardInterrupt."""
    global received
    if received is None:
        received = signum
    raise KeyboardInterrupt


def check() -> None:
    """Raise KeyboardInterrupt if the console script's handler saw a signal (whether or not its exception got
    through)."""
    if received is not None:
        raise KeyboardInterrupt
