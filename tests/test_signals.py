"""The console script's interrupt survives an extension that swallows its KeyboardInterrupt (quadturn.signals)."""

import casadi as ca
import pytest

from quadturn import cli, signals
from quadturn.fmu.controller_fmu import controller_fmu


class _Interrupting:
    def __array__(self, *args, **kwargs):
        raise KeyboardInterrupt


def test_casadi_turns_a_keyboard_interrupt_in_its_argument_conversion_into_an_overload_error():
    """The premise: SWIG's overload resolution takes the exception of a Python helper it calls for "not this
    overload" (in an FMU build another overload then matched, and the Ctrl-C was lost)."""
    with pytest.raises(NotImplementedError, match="Wrong number or type of arguments"):
        ca.DM(_Interrupting())


def test_the_handler_records_the_signal_and_raises(monkeypatch):
    monkeypatch.setattr(signals, "received", None)
    signals.check()
    with pytest.raises(KeyboardInterrupt):
        signals.interrupt(15, None)
    with pytest.raises(KeyboardInterrupt):
        signals.interrupt(2, None)
    assert signals.received == 15
    with pytest.raises(KeyboardInterrupt):
        signals.check()


def test_an_fmu_build_after_a_swallowed_interrupt_stops_and_caches_nothing(monkeypatch, tmp_path):
    monkeypatch.setenv("QUADTURN_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setattr(signals, "received", 2)
    with pytest.raises(KeyboardInterrupt):
        controller_fmu()
    assert list((tmp_path / "cache" / "fmu").iterdir()) == []


@pytest.mark.parametrize("received,code,line", [
    (None, 2, "quadturn: error: "),
    (2, 130, "quadturn: interrupted (nothing written)"),
])
def test_a_failure_after_an_interrupt_is_reported_as_the_interrupt(monkeypatch, tmp_path, capsys, received, code,
                                                                   line):
    """A signal inside ``import dartpy`` surfaces as pybind11's ImportError; any error after a recorded signal is
    its consequence."""
    monkeypatch.setattr(signals, "received", received)
    assert cli.main(["run", str(tmp_path / "missing.yaml")]) == code
    err = capsys.readouterr().err
    assert err.startswith(line) and err.count("\n") == 1, err
