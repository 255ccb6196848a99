"""quadturn: run quadruped turning co-simulations (DART plant + FMI 2.0 or 3.0 CS controller FMU) from YAML scenarios.

Exit codes: 0 the command ran (whatever the robot did: a fall is a result), 2 bad input (scenario, option, file,
an --out quadturn did not write), 1 internal failure (a short message; the traceback with --debug), 130
interrupted (the first Ctrl-C or SIGTERM stops the run and keeps what it computed; the second aborts).
"""

from __future__ import annotations

import argparse
import csv
import errno
import json
import os
import signal
import sys
import traceback
from contextlib import contextmanager
from datetime import UTC, datetime
from pathlib import Path

from quadturn import signals
from quadturn.console import start_up_done
from quadturn.fmu.cli import add_fmu_parser
from quadturn.sweep.cli import add_sweep_parser

EXIT_OK, EXIT_INTERNAL, EXIT_INPUT, EXIT_INTERRUPTED, EXIT_BROKEN_PIPE = 0, 1, 2, 130, 141


class InputError(Exception):
    """Bad user input outside a scenario file (e.g. an output folder that cannot be used)."""


class Parser(argparse.ArgumentParser):
    """argparse with bad options reported as bad input: one line naming the option and what was expected, exit
    2, no usage block (``--help`` shows it)."""

    def error(self, message: str):
        print(f"quadturn: error: {' '.join(message.split())} (see '{self.prog} --help')", file=sys.stderr)
        self.exit(EXIT_INPUT)


def _common() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(add_help=False)
    p.add_argument("--quiet", "-q", action="store_true", help="no progress bar, only the final line")
    p.add_argument("--debug", action="store_true", help="show the traceback of an internal failure")
    return p


def _sets(p: argparse.ArgumentParser) -> None:
    p.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scenario field by dotted path, value parsed as YAML "
                        "(e.g. --set duration=3 --set fmus.ctrl.parameters.radius=2.0 --set events[0].time=5)")


class _Progress:
    """A rich progress bar with simulated time and real-time factor (stderr; off when not a TTY or --quiet)."""

    def __init__(self, enabled: bool):
        self.enabled = enabled and sys.stderr.isatty()
        self._p = None

    def __enter__(self):
        if self.enabled:
            from rich.console import Console
            from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

            self._p = Progress(TextColumn("[bold]{task.description}"), BarColumn(),
                               TextColumn("t = {task.completed:7.2f} / {task.total:.2f} s"),
                               TextColumn("RTF {task.fields[rtf]}"), TimeElapsedColumn(),
                               console=Console(stderr=True), transient=False)
            self._p.__enter__()
        return self

    def __exit__(self, *exc):
        if self._p is not None:
            self._p.__exit__(*exc)

    def callback(self, name: str, total: float):
        if self._p is None:
            return None
        import time

        task = self._p.add_task(name, total=total, rtf="—")
        t0 = time.perf_counter()

        def update(t: float) -> None:
            wall = time.perf_counter() - t0
            self._p.update(task, completed=t, rtf=f"{t / wall:6.2f}x" if wall > 0 else "—")

        return update


def _default_out(name: str) -> Path:
    stamp = datetime.now(UTC).strftime("%Y%m%dT%H%M%SZ")
    return Path("reports") / f"{name}-{stamp}"


@contextmanager
def _staging(out: Path, scs: list, kind: str):
    """:func:`quadturn.master.outputs.staging` for ``--out``, checked against the scenarios' files (exit 2)."""
    from quadturn.master.outputs import OutputError, staging

    inputs = [p for sc in scs for p in (sc.file, *(sc.fmu_path(n) for n in sc.fmus))]
    tmp = None
    try:
        with staging(out, inputs, kind) as tmp:
            yield tmp
    except OutputError as e:
        raise InputError(f"--out {e}") from None
    except OSError as e:  # a file of the run that could not be written: named as it would have been in --out
        if e.errno not in _FILE_ERRNOS or tmp is None:
            raise
        name = out
        if e.filename is not None and Path(e.filename).is_relative_to(tmp):
            name = out / Path(e.filename).relative_to(tmp)
        raise InputError(f"--out {name}: cannot write it: {e.strerror}") from None


def _interrupted(stop, what: str) -> int:
    """Exit 130 (with one line on stderr) when a stop was asked for, else 0."""
    if not stop.requested:
        return EXIT_OK
    print(f"quadturn: interrupted{f' by {stop.signal}' if stop.signal else ''}: {what}", file=sys.stderr)
    return EXIT_INTERRUPTED


def _run_view(result, summary):
    from quadturn.report import Run

    return Run(result.scenario.name, summary, result.recorder.view(),
               result.frames.frames() if result.frames is not None else None)


def _execute(ex, folder: Path, progress: _Progress, report: bool = True, stop=None, on_checkpoint=None):
    """Run one execution (until ``stop()``, see :meth:`Execution.run`) and write its folder; returns (result,
    summary), or None when it was stopped before its first step (nothing to keep)."""
    from quadturn import report as _report
    from quadturn.files import named
    from quadturn.master.outputs import mark, write_run

    sc = ex.scenario
    result = ex.run(progress.callback(sc.name, sc.n_steps * sc.steps.communication), stop=stop,
                    on_checkpoint=on_checkpoint)
    first = ex.resume.step if ex.resume is not None else 0
    if result.status == "interrupted" and result.steps == first:
        return None
    holder = {}

    def make_report(d: Path) -> None:
        _report.build([_run_view(result, holder["s"])], d / "report.html", title=f"quadturn: {sc.name}")

    s = write_run(result, folder, None)
    holder["s"] = s
    if report:
        with named(folder / "report.html"):
            make_report(folder)
    mark(folder, "run")
    return result, s


def _warn(s: dict, shown: list[str] = ()) -> None:
    for w in s.get("warnings", []):
        if w not in shown:
            print(f"warning: {s['scenario']}: {w}", file=sys.stderr)


def _line(s: dict) -> str:
    rad = s.get("turn_radius_m")
    rad = f", r = {rad:.3f} m" if isinstance(rad, float) else ""
    start = f" from the checkpoint at t = {s['resumed_from']['time_s']:g} s" if "resumed_from" in s else ""
    return (f"{s['scenario']}: {s['status']} ({s['end_reason']}), {s['sim_time_s']:.2f} s simulated{start} in "
            f"{s['wall_time_s']:.1f} s (RTF {s['real_time_factor']:.1f}){rad}")


def _run_scenario(args: argparse.Namespace):
    """(scenario, checkpoint or None) of ``quadturn run``: the scenario file, or the checkpoint of ``--from``
    with the overrides (``--duration`` is ``--set duration=...``)."""
    from quadturn import scenario
    from quadturn.master.checkpoint import Checkpoint

    sets = [*args.sets, *([f"duration={args.duration!r}"] if args.duration is not None else [])]
    if (args.scenario is None) == (args.from_ is None):
        raise InputError("give a scenario or --from CHECKPOINT (one of them)")
    if args.from_ is None:
        return scenario.load(args.scenario, sets), None
    ck = Checkpoint.read(args.from_)
    return ck.scenario(sets), ck


def _write_checkpoint(folder: Path):
    """``on_checkpoint`` of a run writing into ``folder``: each checkpoint as its own file; returns its name."""
    from quadturn.master.checkpoint import file_name

    def write(ck) -> str:
        name = file_name(ck.time)
        ck.write(folder / name)
        return name

    return write


def cmd_run(args: argparse.Namespace) -> int:
    from quadturn.master import Execution
    from quadturn.master.interrupts import Interrupts

    sc, ck = _run_scenario(args)
    out = Path(args.out) if args.out else _default_out(sc.name)
    with Interrupts() as stop, _staging(out, [sc], "run") as tmp:
        ex = Execution(sc, resume=ck, checkpoint_at=args.checkpoint_at)
        start_up_done()
        for w in ex.feasibility:  # before the run: what the robot's description cannot carry
            print(f"warning: {sc.name}: {w}", file=sys.stderr)
        stop.keeping = True
        with _Progress(not args.quiet) as progress:
            got = _execute(ex, tmp, progress, not args.no_report, stop, _write_checkpoint(tmp))
        if got is None:
            raise KeyboardInterrupt
    result, s = got
    _warn(s, ex.feasibility)
    print(_line(s))
    names = [c["file"] for c in result.checkpoints]
    print(f"wrote {out}/ (timeseries.csv, columns.json, summary.json{', report.html' if not args.no_report else ''}"
          f"{''.join(', ' + n for n in names)})")
    return _interrupted(stop, f"kept the run up to t = {s['sim_time_s']:.3f} s in {out}/")


_worker_stop = None
"""A ``compare`` worker's :class:`~quadturn.master.interrupts.Interrupts`, following the parent's."""


def _compare_worker(state, parent: int) -> None:
    global _worker_stop
    from quadturn.master import interrupts

    _worker_stop = interrupts.worker(state, parent)


def _compare_one(task: tuple[str, list[str], str, bool]) -> tuple[dict, list[str], object] | None:
    """One scenario of a parallel ``compare``, in a worker process: (summary, column names, table), or None when
    the compare was interrupted before it started."""
    if _worker_stop():
        return None
    from quadturn import scenario
    from quadturn.master import Execution

    path, sets, folder, with_report = task
    got = _execute(Execution(scenario.load(path, sets)), Path(folder), _Progress(False), with_report, _worker_stop)
    if got is None:
        return None
    result, s = got
    rec = result.recorder
    return s, [c.name for c in rec.columns], rec.table()


def cmd_compare(args: argparse.Namespace) -> int:
    from quadturn import report, scenario
    from quadturn.master import Execution
    from quadturn.master.interrupts import Interrupts

    if args.workers < 1:
        raise InputError(f"--workers: expected a whole number >= 1, got {args.workers}")
    scs = [scenario.load(p, args.sets) for p in args.scenarios]
    captions = compare_labels(scs)
    names: list[str] = []
    for sc in scs:
        name, i = sc.name, 2
        while name in names:
            name, i = f"{sc.name}-{i}", i + 1
        names.append(name)
    out = Path(args.out)
    workers = min(args.workers, len(scs))
    state = None
    if workers > 1:
        import multiprocessing

        state = multiprocessing.get_context("spawn").RawValue("i", 0)  # the workers follow this process's count
    with Interrupts(state) as stop, _staging(out, scs, "compare") as tmp:
        executions = [Execution(sc) for sc in scs]  # every scenario is checked before any runs
        stop.keeping = True
        views: dict[str, object] = {}
        summaries: dict[str, dict] = {}

        def done(name: str, s: dict, view) -> None:
            summaries[name] = s
            view.label, view.caption = name, captions[names.index(name)]
            views[name] = view
            _warn(s)
            if not args.quiet:
                print(_line(s), flush=True)

        for name in names:
            (tmp / name).mkdir()
        if workers == 1:
            with _Progress(not args.quiet) as progress:
                for name, ex in zip(names, executions, strict=True):
                    got = _execute(ex, tmp / name, progress, not args.no_report, stop)
                    if got is None:
                        break
                    done(name, got[1], _run_view(*got))
        else:
            executions.clear()
            _compare_parallel(args, names, tmp, workers, state, done)
        ran = [n for n in names if n in summaries]
        if not ran:  # interrupted before any run had started
            raise KeyboardInterrupt
        for name in set(names) - set(ran):
            (tmp / name).rmdir()
        report.build([views[n] for n in ran], tmp / "report.html", title="quadturn compare: " + ", ".join(ran))
        keys = [k for k, _, _ in report.METRICS]
        with open(tmp / "summary.csv", "w", newline="") as f:
            rows = csv.writer(f, lineterminator="\n")
            rows.writerow(["scenario", "label", *keys])
            for name in ran:
                s = summaries[name]
                rows.writerow([name, captions[names.index(name)],
                               *("" if s.get(k) is None else str(s.get(k)) for k in keys)])
        (tmp / "summary.json").write_text(json.dumps({n: summaries[n] for n in ran}, indent=2) + "\n")
    print(f"wrote {out}/report.html (and {', '.join(ran)} folders, summary.csv, summary.json)")
    partial = [n for n in ran if summaries[n]["status"] == "interrupted"]
    skipped = [n for n in names if n not in ran]
    return _interrupted(stop, f"kept {', '.join(ran)} in {out}/" + (f" ({', '.join(partial)} partial)" if partial
                                                                      else "")
                        + (f"; not run: {', '.join(skipped)}" if skipped else ""))


def compare_labels(scs: list) -> list[str]:
    """Each compared scenario's label: what differs between them, in words (:func:`quadturn.labels.label`; the
    description aside); empty when they do not differ."""
    from quadturn import labels

    dumps = [sc.model_dump() for sc in scs]
    return [labels.label(d, dump) if d else "" for d, dump in zip(labels.differences(dumps), dumps, strict=True)]


def _compare_parallel(args: argparse.Namespace, names: list[str], tmp: Path, workers: int, state, done) -> None:
    """Run the scenarios in worker processes, calling ``done(name, summary, run view)`` as they finish. The
    workers stop with this process (``state``: the shared interrupt count); none is left running on return."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    from quadturn.master.interrupts import blocked
    from quadturn.report import Run, attach_frames, columns

    ctx = multiprocessing.get_context("spawn")  # no fork of a process holding DART and FMU libraries
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_compare_worker,
                               initargs=(state, os.getpid()))
    try:
        with blocked():  # the workers (started by submit) take no signal before they follow ``state``
            futures = {pool.submit(_compare_one, (str(path), list(args.sets), str(tmp / name), not args.no_report)):
                       name for path, name in zip(args.scenarios, names, strict=True)}
        for fut in as_completed(futures):
            got = fut.result()
            if got is not None:
                s, names_, table = got
                view = Run(s["scenario"], s, columns(names_, table))
                done(futures[fut], s, attach_frames(view, tmp / futures[fut]))
    except BaseException:  # an abort: end the workers now (SIGTERM), not after their set-up or writing
        for proc in list((getattr(pool, "_processes", None) or {}).values()):
            proc.terminate()
        raise
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def cmd_list(args: argparse.Namespace) -> int:
    from quadturn import scenario

    items = scenario.shipped()
    sweeps = scenario.shipped_sweeps()
    width = max((len(p.stem) for p, _ in [*items, *sweeps]), default=0)
    print(f"scenarios (quadturn run NAME; files in {scenario.shipped_dir()}):")
    for path, desc in items:
        print(f"  {path.stem:<{width}}  {desc}")
    print(f"sweeps (quadturn sweep NAME; files in {scenario.shipped_dir() / 'sweeps'}):")
    for path, desc in sweeps:
        print(f"  {path.stem:<{width}}  {desc}")
    from quadturn import models

    share = models.example_robot_data()
    print("robots (robot.model: NAME or a URDF file; quadturn robot show NAME):")
    print(f"  {models.DEFAULT:<{width}}  the paper's robot (shipped)")
    for name in models.EXAMPLE_ROBOTS:
        where = "example-robot-data" if share else f"needs {models.INSTALL}"
        print(f"  {name:<{width}}  {where}")
    return EXIT_OK


def _fmt(values, digits: int = 4) -> str:
    return "[" + ", ".join(f"{v:.{digits}g}" for v in values) + "]"


def cmd_robot_show(args: argparse.Namespace) -> int:
    """Print what quadturn derived from a robot's model (exit 2 naming the file and why it cannot run it)."""
    from quadturn import models
    from quadturn.controller import feasibility, params, scaling
    from quadturn.robot import JOINTS, RobotError, default

    packages = {}
    for item in args.package or []:
        name, sep, folder = item.partition("=")
        if not sep:
            raise InputError(f"--package {item!r}: expected NAME=FOLDER")
        packages[name] = folder
    try:
        r = models.resolve(args.model, packages)
    except RobotError as e:
        raise InputError(str(e)) from None
    p = params.defaults(None if args.model == models.DEFAULT else r)
    print(f"robot {r.name}: {r.urdf_path}")
    print(f"  sha256 {r.sha256}")
    print(f"  trunk {r.trunk_body!r} (floating root, {len(r.trunk_bodies) - 1} bodies welded to it), "
          f"{r.trunk_mass:.4g} kg, box {_fmt(r.trunk_size)} m; total mass {r.total_mass:.4g} kg")
    print(f"  hips at x = +-{r.hip_x:.6g}, y = +-{r.hip_y:.6g}, z = {r.hip_z:.6g} m; lateral offset to the foot "
          f"{r.abd_offset:.6g} m; thigh {r.thigh:.6g} m, shank {r.shank:.6g} m; foot radius {r.foot_radius:.6g} m")
    if r.hip_drop:
        print(f"  hip-pitch joints {r.hip_drop:.6g} m below the abduction axes (along the leg at abduction 0)")
    for i, leg in enumerate(r.legs):
        knee = "back" if leg.knee < 0 else "forward"
        lo, hi = r.joint_lower[3 * i: 3 * i + 3], r.joint_upper[3 * i: 3 * i + 3]
        print(f"  {leg.name}: joints {', '.join(f'{j}={n}' for j, n in zip(JOINTS, leg.joints, strict=True))}; "
              f"signs {_fmt(leg.signs, 2)}, zero offsets {_fmt(leg.offsets)} rad; knee {knee}; foot {leg.foot_body!r}"
              f" at {_fmt(leg.foot_point)}; limits {_fmt(lo)}..{_fmt(hi)} rad, effort "
              f"{_fmt(r.effort_limit[3 * i: 3 * i + 3])} N.m")
    print(f"  collision shapes: {len(r.collision_shapes)} "
          f"({', '.join(sorted({t for _, t in r.collision_shapes}))}); meshes: {len(r.meshes)}")
    print(f"  controller: b = {p['body_width']:.4g} m, h = {p['body_length']:.4g} m, stance {p['stance_height']:.4g} "
          f"m, stride {p['stride']:.4g} m, foot height {p['foot_height']:.4g} m, period {p['period']:.4g} s, "
          f"kp {_fmt(p['kp'])}, kd {_fmt(p['kd'])}, K {p['imp_K']:.4g} N/m, M {p['imp_M']:.4g} kg, "
          f"tau_max {_fmt(p['tau_max'])} N.m")
    print(f"  controller (more): c1 {p['foot_x']:.4g} m, reflex lift {p['reflex_lift']:.4g} m and force "
          f"{p['reflex_force']:.4g} N, comp_threshold {p['comp_threshold']:.4g} 1/m, shift gain "
          f"{p['shift_gain']:.4g} m2 and bound {p['shift_max']:.4g} m, ramp {p['ramp_time']:.4g} s")
    gr = scaling.groups(r, p)
    print(f"  groups: Froude {gr['froude']:.4g}, stance leg frequency {gr['omega_stance']:.4g} sqrt(g/l), static "
          f"sink {gr['sink']:.4g} l, stride {gr['stride_over_L']:.4g} L, tau_max / (m g l) abd {gr['tau_abd']:.4g} "
          f"hip {gr['tau_hip']:.4g} knee {gr['tau_knee']:.4g}")
    cand = scaling.candidate(r, default(), params.defaults())
    print("  candidate (issue 28, not the defaults): "
          + " ".join(f"--set fmus.ctrl.parameters.{k}={v:.4g}" for k, v in cand.items()))
    warns = feasibility.check(r, p)
    for w in warns:
        print(f"  warning: {w}")
    if not warns:
        print("  feasibility: no warning (torques, reach, joint limits, foot gap)")
    return EXIT_OK


def _report_run(folder: Path):
    """A run folder read for the report (:func:`quadturn.report.load_run`); InputError naming the file that is
    missing, not a regular file, unreadable or not what ``quadturn run`` writes."""
    from quadturn import report

    expected = "expected the --out folder of 'quadturn run'"
    for name in ("summary.json", "timeseries.csv"):
        if not (folder / name).exists():
            raise InputError(f"{folder}: not a run folder (no {name}); {expected}")
    try:
        return report.load_run(folder)
    except report.RunFolderError as e:
        raise InputError(f"{e}; {expected}") from None


def cmd_report(args: argparse.Namespace) -> int:
    from quadturn import report

    folders = [Path(f) for f in args.runs]
    runs = [_report_run(f) for f in folders]
    if args.out is None and len(folders) > 1:
        raise InputError("--out: required when several run folders are given")
    out = args.out if args.out is not None else folders[0] / ("replay.html" if args.replay_only else "report.html")
    if args.replay_only and not any(r.frames is not None for r in runs):
        why = next((n for r in runs for n in r.notes if n.startswith("no 3D replay: ")), None)
        raise InputError(f"--replay-only: {why}" if why else "--replay-only: no replay.npz in these run folders "
                         "(rerun them with outputs.replay_rate > 0)")
    from quadturn.master.outputs import OutputError, staged_file

    try:
        with staged_file(out, _own_report) as tmp:
            (report.build_replay if args.replay_only else report.build)(runs, tmp)
    except OutputError as e:
        raise InputError(str(e)) from None
    except OSError as e:
        raise InputError(f"--out {out}: cannot write it: {e.strerror or e}") from None
    _list_in_marks(out)
    for note in (n for r in runs for n in r.notes):  # a damaged optional file: the report is written without it
        print(f"warning: {note}", file=sys.stderr)
    print(f"wrote {out}")
    return EXIT_OK


def _own_report(path: Path) -> bool:
    """Whether the HTML file ``path`` is one quadturn wrote: its generator marker, or (a report from before the
    marker) an ``.html`` file listed in the marker of its quadturn folder."""
    from quadturn import files
    from quadturn.master.outputs import MARKER

    if files.carries_marker(path):
        return True
    try:
        m = json.loads((path.parent / MARKER).read_text())
        return path.suffix == ".html" and m.get("written_by") == "quadturn" and path.name in m.get("files", [])
    except (OSError, ValueError, AttributeError, TypeError):
        return False


def _list_in_marks(path: Path) -> None:
    """List ``path``, just written, in the marker of its folder and of a compare folder above it when quadturn
    wrote them, so that a later ``--out`` there may still replace them."""
    from quadturn.files import read_bytes
    from quadturn.master.outputs import MARKER

    for folder in (path.parent, path.parent.parent):
        rel = path.relative_to(folder).as_posix()
        try:
            m = json.loads(read_bytes(folder / MARKER))  # FileProblem (a FIFO...) is a ValueError
        except (OSError, ValueError):
            continue
        if not (isinstance(m, dict) and m.get("written_by") == "quadturn" and isinstance(m.get("files"), list)):
            continue
        files = {str(f) for f in m["files"]}
        if folder == path.parent or f"{path.parent.name}/{MARKER}" in files:
            m["files"] = sorted(files | {rel})
            (folder / MARKER).write_text(json.dumps(m) + "\n")


def _scenario_arg(text: str) -> Path:
    from quadturn.scenario import find

    return find(text)


def add_report_parser(sub, common) -> None:
    p = sub.add_parser("report", parents=[common],
                       help="(re)build report.html from run folders; several folders are overlaid")
    p.add_argument("runs", type=Path, nargs="+", help="run folders written by 'quadturn run' (or compare)")
    p.add_argument("--out", type=Path, default=None,
                   help="HTML file to write (default: RUN/report.html, or RUN/replay.html, for a single run folder)")
    p.add_argument("--replay-only", action="store_true",
                   help="write only the 3D replay (no plots; about 1 MB for 60 s), to share")
    p.set_defaults(func=cmd_report)


def add_run_parser(sub, common) -> None:
    p = sub.add_parser("run", parents=[common], help="run one scenario and write its outputs")
    p.add_argument("scenario", type=_scenario_arg, nargs="?", default=None,
                   help="scenario YAML file, or the name of a shipped scenario (see 'quadturn list'); not with --from")
    p.add_argument("--from", dest="from_", type=Path, default=None, metavar="CHECKPOINT",
                   help="resume the run a .ckpt file was taken from (byte-identical continuation); with --set or "
                        "--duration a fork: tunable parameters, later events and pushes, the duration may change")
    p.add_argument("--checkpoint-at", dest="checkpoint_at", type=float, action="append", default=[],
                   metavar="SECONDS", help="write checkpoint-<t>s.ckpt into the run folder at this time (repeatable)")
    p.add_argument("--duration", type=float, default=None, metavar="SECONDS",
                   help="the run's duration (the same as --set duration=SECONDS)")
    p.add_argument("--out", type=Path, default=None,
                   help="output folder (default reports/<scenario>-<UTC timestamp>/); an existing one is replaced only "
                        "if quadturn wrote it")
    p.add_argument("--no-report", action="store_true", help="skip report.html")
    _sets(p)
    p.set_defaults(func=cmd_run)


def add_compare_parser(sub, common) -> None:
    p = sub.add_parser("compare", parents=[common], help="run several scenarios and overlay them in one report")
    p.add_argument("scenarios", type=_scenario_arg, nargs="+",
                   help="scenario YAML files or names of shipped scenarios")
    p.add_argument("--out", type=Path, required=True, help="output folder (one sub-folder per scenario)")
    p.add_argument("--no-report", action="store_true", help="skip the per-scenario report.html files")
    p.add_argument("--workers", "-j", type=int, default=1,
                   help="scenarios run at once, each in its own process (default 1: one after the other, with a "
                        "progress bar); the outputs are the same bytes either way")
    _sets(p)
    p.set_defaults(func=cmd_compare)


def add_list_parser(sub, common) -> None:
    p = sub.add_parser("list", parents=[common], help="list the shipped scenarios and sweeps with their descriptions")
    p.set_defaults(func=cmd_list)


def cmd_schema(args: argparse.Namespace) -> int:
    import json

    from quadturn import schema

    print(json.dumps(schema.sweep_schema() if args.sweep else schema.scenario_schema(), indent=2))
    return EXIT_OK


def add_schema_parser(sub, common) -> None:
    p = sub.add_parser("schema", parents=[common], help="print the JSON Schema of scenario files (for editors)",
                       description="Print the JSON Schema of scenario files (or, with --sweep, of sweep files) on "
                                   "stdout, e.g. `quadturn schema > scenario.schema.json`, for an editor's YAML "
                                   "support (a `# yaml-language-server: $schema=scenario.schema.json` line).")
    p.add_argument("--sweep", action="store_true", help="the schema of sweep files instead")
    p.set_defaults(func=cmd_schema)


def _add_fmu(sub, common) -> None:
    add_fmu_parser(sub)


def add_robot_parser(sub, common) -> None:
    p = sub.add_parser("robot", parents=[common], help="what quadturn derives from a robot's URDF")
    rsub = p.add_subparsers(dest="robot_command", required=True, metavar="ACTION")
    show = rsub.add_parser("show", parents=[common], help="print the derived description and controller geometry")
    show.add_argument("model", help="a robot name (quadturn list) or a URDF file")
    show.add_argument("--package", action="append", metavar="NAME=FOLDER", help="root of package://NAME URIs")
    show.set_defaults(func=cmd_robot_show)


SUBCOMMANDS = [add_run_parser, add_compare_parser, add_report_parser, add_list_parser, _add_fmu, add_robot_parser,
               add_schema_parser]
"""Each adds one subcommand: ``add(subparsers, common_parent_parser)``. A ``sweep`` command appends its adder."""
SUBCOMMANDS.append(add_sweep_parser)


def build_parser() -> argparse.ArgumentParser:
    common = _common()
    from quadturn import __version__

    parser = Parser(prog="quadturn", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=f"quadturn {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for add in SUBCOMMANDS:
        add(sub, common)
    return parser


_FILE_ERRNOS = frozenset({errno.EACCES, errno.EPERM, errno.EROFS, errno.ENOSPC, errno.EDQUOT})
"""OSErrors reported as bad input (exit 2): a file that cannot be read, or a folder or disk that cannot be
written."""


def _finish(code: int, argv: list[str] | None) -> int:
    """``code``; once the program itself (``argv`` None) was interrupted, later signals are ignored: only its exit
    is left to interrupt."""
    if code == EXIT_INTERRUPTED and argv is None:
        for s in (signal.SIGINT, signal.SIGTERM):
            signal.signal(s, signal.SIG_IGN)
    return code


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)  # before the imports of the error classes: --version and --help need none
    debug = getattr(args, "debug", False)
    if args.func is not cmd_run:  # which calls it once its Execution is built
        start_up_done()
    try:
        code = _finish(args.func(args), argv)
        sys.stdout.flush()  # a closed pipe shows here, not in the interpreter's exit
        return code
    except BrokenPipeError:  # stdout's reader left (`| head -1`): the output files are already written
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_BROKEN_PIPE
    except (Exception, KeyboardInterrupt) as e:
        if isinstance(e, Exception) and signals.received is None:
            return _failure(e, debug)
        print("quadturn: interrupted (nothing written)", file=sys.stderr)  # or a failure the interrupt caused
        return _finish(EXIT_INTERRUPTED, argv)


def _failure(e: Exception, debug: bool) -> int:
    """Report a command's exception ``e`` in one line: bad input, the user's cluster or a file system that refused
    (exit 2), or quadturn's own failure (exit 1)."""
    from quadturn.files import OutputError
    from quadturn.resources import CacheUnwritable
    from quadturn.scenario import ScenarioError
    from quadturn.sweep.cluster import ClusterError

    if isinstance(e, (ScenarioError, InputError, OutputError, CacheUnwritable)):
        print(f"quadturn: error: {e}", file=sys.stderr)
        return EXIT_INPUT
    if isinstance(e, ClusterError):  # the user's cluster or TLS settings; dask's exception only with --debug
        if debug and e.__cause__ is not None:
            traceback.print_exception(e.__cause__)
        hint = " (--debug shows the underlying exception)" if e.__cause__ is not None and not debug else ""
        print(f"quadturn: error: {e}{hint}", file=sys.stderr)
        return EXIT_INPUT
    if isinstance(e, OSError) and e.errno in _FILE_ERRNOS:  # the file system refused: not quadturn's fault
        print(f"quadturn: error: {f'{e.filename}: ' if e.filename else ''}{e.strerror}", file=sys.stderr)
        return EXIT_INPUT
    if debug:
        traceback.print_exception(e)
    msg = " ".join(str(e).split())
    print(f"quadturn: internal failure: {type(e).__name__}: {msg[:500]}"
          + ("" if debug else " (run with --debug for the traceback)"), file=sys.stderr)
    return EXIT_INTERNAL


if __name__ == "__main__":
    raise SystemExit(main())
