"""``quadturn sweep FILE``: run a parameter sweep / Monte Carlo study on dask.distributed.

The client alone writes into ``--out`` (default ``reports/sweeps/<sweep name>/``): ``runs.jsonl`` (appended as
runs finish), ``sweep.json`` (the plan: ids, overrides, commands), ``results.csv``, ``summary.md`` and
``report.html``, and with ``--timeseries`` one ``runs/<id>/`` folder per run (sent back by the workers). A
non-empty ``--out`` must be a sweep's own folder; rerunning into it skips the runs done.
Exit 0 when the sweep ran (whatever the runs did), 2 for a bad sweep file or option or a cluster that cannot be
used as configured (TLS files, address, no answer: see :mod:`quadturn.sweep.cluster`), 130 when interrupted.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from quadturn.sweep.cluster import DEFAULT_TIMEOUT


def _common() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(add_help=False)
    p.add_argument("--quiet", "-q", action="store_true", help="no progress bar, only the final lines")
    p.add_argument("--debug", action="store_true", help="show the traceback of an internal failure")
    return p


def _sweep_arg(text: str) -> Path:
    from quadturn.scenario import find

    return find(text, kind="sweep")


def add_sweep_parser(sub, common: argparse.ArgumentParser | None = None) -> argparse.ArgumentParser:
    """Register the ``sweep`` subcommand on an argparse subparsers object."""
    p = sub.add_parser("sweep", parents=[common if common is not None else _common()],
                       help="run a parameter sweep / Monte Carlo terrain study on dask.distributed",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("file", type=_sweep_arg,
                   help="sweep YAML file (see quadturn.sweep.spec) or the name of a shipped sweep ('quadturn list')")
    p.add_argument("--out", type=Path, default=None,
                   help="output folder (default reports/sweeps/<sweep name>/); runs already in it are skipped")
    p.add_argument("--workers", type=int, default=None,
                   help="process workers of the embedded LocalCluster (default: one per core)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="use the dask cluster at this scheduler address (e.g. tls://host:8786) instead")
    tls = p.add_argument_group("TLS (default: dask's own configuration, e.g. DASK_DISTRIBUTED__COMM__TLS__*)")
    tls.add_argument("--tls-ca-file", default=None, metavar="PEM", help="the cluster's CA certificate")
    tls.add_argument("--tls-cert", default=None, metavar="PEM", help="this client's certificate (signed by the CA)")
    tls.add_argument("--tls-key", default=None, metavar="PEM",
                     help="this client's private key (omit when it is in --tls-cert's file)")
    tls.add_argument("--security", default=None, metavar="YAML",
                     help="dask's distributed.comm.tls settings as a YAML file (ca-file, client: {cert, key}, "
                          "...; optionally require-encryption); the --tls-* options win over it")
    tls.add_argument("--connect-timeout", type=float, default=DEFAULT_TIMEOUT, metavar="SECONDS",
                     help=f"how long to wait for the scheduler's answer (default {DEFAULT_TIMEOUT:g})")
    p.add_argument("--timeseries", action="store_true", help="also write each run's folder under runs/<id>/")
    p.add_argument("--limit", type=int, default=None, help="run only the first N planned runs (overrides limit:)")
    p.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                   help="extra fixed override for every run (e.g. --set duration=10); part of each run's id")
    p.add_argument("--retry-errors", action="store_true", help="rerun runs whose recorded status is error")
    p.add_argument("--summary-md", type=Path, default=None, metavar="PATH",
                   help="also write the grouped summary (markdown table) to PATH (replacing only such a file "
                        "quadturn wrote)")
    p.add_argument("--group-by", action="append", default=None, metavar="COLUMN",
                   help="summary grouping column, repeatable (default: mode and every grid path)")
    p.add_argument("--list", action="store_true", help="print the planned runs (id and command) and exit")
    p.set_defaults(func=cmd_sweep)
    return p


SWEEP_KIND = "sweep"


def _check_out(out: Path, file: Path) -> None:
    """A sweep writes into a new or empty folder, or resumes in one of its own (marked, or from before markers:
    holding ``sweep.json``); anything else is refused before anything runs."""
    from quadturn.master.outputs import MARKER, folder_kind
    from quadturn.scenario import ScenarioError

    if out.is_symlink() or (out.exists() and not out.is_dir()):
        raise ScenarioError(file, "--out", f"{out} exists and is not a folder")
    if not out.is_dir() or not any(out.iterdir()):
        return
    kind = folder_kind(out)
    if kind == SWEEP_KIND or (kind is None and (out / "sweep.json").is_file() and not (out / MARKER).exists()):
        return
    what = f"a quadturn {kind} folder" if kind else "files quadturn's sweeps did not write"
    raise ScenarioError(file, "--out", f"{out} holds {what}; give a new folder or a sweep's own folder to resume "
                        "(nothing was written)")


def _security(args: argparse.Namespace):
    """The TLS settings of the command (None: dask's configuration), checked, and the scheduler reached once,
    before anything is written (a security loader configured in dask is left to dask)."""
    import dask

    from quadturn.sweep.cluster import check, probe, security_from

    security = security_from(args.tls_ca_file, args.tls_cert, args.tls_key, args.security,
                             local=not args.scheduler)
    if security is not None or not dask.config.get("distributed.client.security-loader"):
        check(security, args.scheduler)
        if args.scheduler:
            probe(args.scheduler, security, args.connect_timeout)
    return security


def cmd_sweep(args: argparse.Namespace) -> int:
    from quadturn.master.outputs import mark
    from quadturn.resources import write_atomic
    from quadturn.scenario import ScenarioError
    from quadturn.sweep.results import RUNS_FILE, write_outputs
    from quadturn.sweep.runner import run_sweep
    from quadturn.sweep.spec import load_sweep

    if args.workers is not None and args.workers < 1:
        raise ScenarioError(args.file, "--workers", f"needs a positive number, got {args.workers}")
    if args.workers is not None and args.scheduler:
        raise ScenarioError(args.file, "--workers", "not with --scheduler (the cluster has its own workers)")
    if args.limit is not None and args.limit < 1:
        raise ScenarioError(args.file, "--limit", f"needs a positive number, got {args.limit}")
    if not args.connect_timeout > 0:
        raise ScenarioError(args.file, "--connect-timeout", f"needs a positive number, got {args.connect_timeout}")
    sweep = load_sweep(args.file, args.sets, args.limit)
    if args.list:
        for run in sweep.runs:
            print(f"{run.id}  {run.command}")
        return 0
    out = args.out if args.out is not None else Path("reports") / "sweeps" / sweep.name
    _check_out(out, args.file)
    security = _security(args)
    if args.summary_md is not None:
        from quadturn.master.outputs import file_refusal

        why = file_refusal(args.summary_md)
        if why is not None:
            raise ScenarioError(args.file, "--summary-md", f"{args.summary_md} {why}")
    out.mkdir(parents=True, exist_ok=True)
    mark(out, SWEEP_KIND)
    plan = {"file": str(sweep.file.resolve()), "scenario": str(sweep.scenario), "fixed": sweep.fixed,
            "planned": len(sweep.runs), "total": sweep.total,
            "runs": [{"index": r.index, "id": r.id, "values": r.values, "seed": r.seed,
                      "overrides": list(r.overrides), "command": r.command} for r in sweep.runs]}
    write_atomic(out / "sweep.json", (json.dumps(plan, indent=1) + "\n").encode("utf-8"))
    if not args.quiet:
        limited = f" (first {len(sweep.runs)} of {sweep.total})" if len(sweep.runs) < sweep.total else ""
        from quadturn.sweep.runner import default_workers

        n = min(args.workers or default_workers(), len(sweep.runs))
        where = args.scheduler or f"a LocalCluster of {n} process worker{'s' if n != 1 else ''}" + (
            " over TLS" if security is not None and security.require_encryption else "")
        print(f"sweep {sweep.name}: {len(sweep.runs)} runs{limited} on {where} -> {out}/", file=sys.stderr)
    outcome = run_sweep(sweep, out, workers=args.workers, scheduler=args.scheduler, security=security,
                        connect_timeout=args.connect_timeout, timeseries=args.timeseries, progress=not args.quiet,
                        retry_errors=args.retry_errors)
    skipped = f"; {outcome.skipped} skipped (already in {RUNS_FILE})" if outcome.skipped else ""
    res = write_outputs(sweep, out, summary_md=args.summary_md, group_by=args.group_by, skipped_text=skipped)
    mark(out, SWEEP_KIND)
    df = res["table"]
    counts = df["status"].value_counts().to_dict() if not df.empty else {}
    status = ", ".join(f"{n} {s}" for s, n in counts.items()) or "none"
    print(f"sweep {sweep.name}: ran {outcome.ran} run{'s' if outcome.ran != 1 else ''}, skipped {outcome.skipped} "
          f"already done; {len(df)}/{len(sweep.runs)} runs have results ({status})")
    if res["extra_rows"]:
        print(f"note: {res['extra_rows']} rows in {out / RUNS_FILE} are not runs of this sweep (left out)")
    print(f"wrote {out}/ (results.csv, report.html, summary.md, runs.jsonl, sweep.json"
          f"{', runs/' if args.timeseries else ''})")
    if args.summary_md is not None:
        print(f"wrote {args.summary_md}")
    if outcome.interrupted:
        n = outcome.ran
        print(f"quadturn sweep: interrupted after {n} run{'s' if n != 1 else ''}; rerun the same command to resume",
              file=sys.stderr)
        return 130
    return 0
