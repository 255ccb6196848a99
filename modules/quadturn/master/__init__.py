"""Co-simulation master: the DART plant and FMI 2.0 CS FMUs (through fmpy) stepped at a fixed communication step.

:class:`Execution` (the run loop), :mod:`~quadturn.master.connections` (name-based wiring, checked before the
run), :mod:`~quadturn.master.observer` (recording), :mod:`~quadturn.master.events` (timed set/bias/push),
:mod:`~quadturn.master.slave` (one FMU instance), :mod:`~quadturn.master.outputs` (the run folder).
"""

from quadturn.master.execution import Execution, RunResult, controller_fmu
from quadturn.master.slave import FmuError

__all__ = ["Execution", "FmuError", "RunResult", "controller_fmu"]
