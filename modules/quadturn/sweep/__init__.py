"""Parameter sweeps and Monte Carlo terrain studies on dask.distributed.

:mod:`~quadturn.sweep.spec` (the sweep file and its runs), :mod:`~quadturn.sweep.runner` (tasks, resume),
:mod:`~quadturn.sweep.results` (runs.jsonl, results.csv, grouped summary), :mod:`~quadturn.sweep.report`
(report.html), :mod:`~quadturn.sweep.cli` (``quadturn sweep``).
"""
