"""``tendril batch``: many scenes x option sweeps x methods on Dask (docs/batch.md).

Exit codes: 0 the batch ran (infeasible plans and ``error`` rows are measured outcomes, in
the table); 1 some tasks ended without a row (cancelled, e.g. the scheduler went away;
rerun to complete them); 2 bad input; 130 interrupted (finished rows are kept).

Units: as ``tendril plan`` (options in mm and s on the command line, SI in the results).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

from planner.batch.tasks import DEFAULT_RETRIES
from planner.cli.arguments import add_options, add_options_file, deprecation_lines, option_values, warn_line
from planner.core.errors import PlanInputError
from planner.output.atomic import check_output_path

EXIT_OK, EXIT_INCOMPLETE = 0, 1


class PlainReporter:
    """One line on stderr per finished task (``--quiet``, or when stderr is not a terminal)."""

    def __init__(self) -> None:
        self.total = self.done = self.errors = self.not_ok = 0
        self.t0 = time.perf_counter()

    def start(self, total: int, skipped: int) -> None:
        self.total, self.done = total, skipped
        self.t0 = time.perf_counter()
        sys.stderr.write(f"tendril batch: {total} tasks, {skipped} already in results.csv, "
                         f"running {total - skipped}\n")

    def update(self, row: dict[str, Any]) -> None:
        self._count(row)
        wall = row.get("wall_time_s")
        took = f" ({wall:.1f} s)" if isinstance(wall, float) else ""
        opts = "" if row.get("options") in (None, "{}") else f" {row['options']}"
        sys.stderr.write(f"[{self.done}/{self.total}] {row['status']:<10} {row['method']:<9} {row['scene']}{opts}"
                         f"{took}; {self.errors} errors, {time.perf_counter() - self.t0:.0f} s elapsed\n")
        sys.stderr.flush()

    def _count(self, row: dict[str, Any]) -> None:
        self.done += 1
        self.errors += row["status"] == "error"
        self.not_ok += row["status"] != "ok"

    def stop(self) -> None:
        pass


class RichReporter(PlainReporter):
    """A live progress bar on stderr: done/total, errors, not-ok plans, elapsed."""

    def start(self, total: int, skipped: int) -> None:
        from rich.console import Console
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

        self.total, self.done = total, skipped
        self.progress = Progress(TextColumn("tendril batch"), BarColumn(), MofNCompleteColumn(),
                                 TextColumn("{task.fields[errors]} errors, {task.fields[not_ok]} not ok"),
                                 TimeElapsedColumn(), console=Console(stderr=True))
        self.bar = self.progress.add_task("batch", total=total, completed=skipped, errors=0, not_ok=0)
        self.progress.start()

    def update(self, row: dict[str, Any]) -> None:
        self._count(row)
        self.progress.update(self.bar, completed=self.done, errors=self.errors, not_ok=self.not_ok)

    def stop(self) -> None:
        self.progress.stop()


def make_reporter(quiet: bool) -> PlainReporter:
    return PlainReporter() if quiet or not sys.stderr.isatty() else RichReporter()


def _connect(args: argparse.Namespace):
    """A context manager yielding the Client (announced on stderr when it is opened)."""
    from planner.batch.driver import default_workers, open_client

    def connect():
        if args.scheduler:
            sys.stderr.write(f"tendril batch: connecting to the dask scheduler at {args.scheduler}\n")
        else:
            n = args.workers or default_workers()
            workers = f"{n} worker" + ("s" if n != 1 else "")
            sys.stderr.write(f"tendril batch: starting a local dask cluster of {workers} on 127.0.0.1\n")
        return open_client(args.scheduler, args.workers, args.retries)

    return connect


def _check_run_options(args: argparse.Namespace) -> None:
    if args.scheduler and args.workers is not None:
        raise PlanInputError("--workers: only for the local cluster; expected either --scheduler or --workers")
    if args.workers is not None and args.workers < 1:
        raise PlanInputError(f"--workers: expected at least 1 worker, got {args.workers}")
    if args.retries < 0:
        raise PlanInputError(f"--retries: expected 0 or more, got {args.retries}")


def batch_from_args(args: argparse.Namespace):
    """The Batch the command line describes (option values: command line, then --options, then defaults)."""
    from planner.batch.tasks import build_batch

    return build_batch(option_values(args), scenes=args.scenes, methods=args.methods, sweeps=args.sweep or [])


def cmd_batch(args: argparse.Namespace) -> int:
    from planner.batch.driver import PLANS_NAME, RESULTS_NAME, RunSettings, run_batch  # lazy: dask
    from planner.batch.summary import format_summary, write_summary

    _check_run_options(args)
    check_output_path(args.out, "--out", folder=True)
    batch = batch_from_args(args)
    for line in deprecation_lines(args):
        warn_line(line)
    for note in batch.notes:
        sys.stderr.write(f"tendril batch: note: {note}\n")
    out = Path(args.out)
    settings = RunSettings(plans_dir=str((out / PLANS_NAME).resolve()) if args.keep_plans else None,
                           report=not args.no_report, c_header=args.c_header)
    t0 = time.perf_counter()
    try:
        outcome = run_batch(batch, out, _connect(args), retry_errors=args.retry_errors, retries=args.retries,
                            settings=settings, reporter=make_reporter(args.quiet))
    except KeyboardInterrupt:
        sys.stderr.write(f"tendril batch: interrupted; finished rows are in {out / RESULTS_NAME}; "
                         "rerun the same command to resume\n")
        raise
    summary = write_summary(out, outcome.rows, batch.methods, task=batch.task, total=outcome.total)
    print(format_summary(summary))
    errors = sum(r["status"] == "error" for r in outcome.rows)
    print(f"{outcome.total} tasks: ran {outcome.written}, skipped {outcome.skipped} already in {RESULTS_NAME}, "
          f"{errors} error rows, {outcome.missing} without a row; {time.perf_counter() - t0:.1f} s")
    print(f"wrote {out / RESULTS_NAME}, {out / 'summary.json'}, {out / 'summary.png'}")
    if outcome.missing:
        sys.stderr.write(f"tendril batch: {outcome.missing} tasks have no row (cancelled); rerun the same command "
                         "to complete them\n")
        return EXIT_INCOMPLETE
    return EXIT_OK


def register(sub) -> None:
    """Add ``tendril batch``."""
    p = sub.add_parser("batch", help="evaluate methods over many scenes and option sweeps on Dask",
                       description="Run every (scene, method, sweep point) as a dask task; rows go to "
                       "OUT/results.csv as they finish; rerunning resumes (docs/batch.md). Every option of "
                       "`tendril plan` gives the value every task uses.")
    add_options(p, exclude=("scene", "method"))
    add_options_file(p)
    b = p.add_argument_group("batch")
    b.add_argument("--scenes", "--scene", dest="scenes", nargs="+", action="extend", required=True,
                   metavar="SCENE", help="iss-rack:0-99 | iss-rack:0-3,7,10-12 | builtin:iss-rack?seed=N | "
                   "scene files | @LIST (one scene a line)")
    b.add_argument("--methods", default="optimal,heuristic", help="comma-separated: optimal, heuristic "
                   "(paired ratios are first / second) (default: optimal,heuristic)")
    b.add_argument("--sweep", action="append", metavar="NAME=V1,V2",
                   help="sweep a plan option (repeatable; cartesian product), e.g. period-s=10,20; ';' separates "
                   "values that contain commas (default: none)")
    b.add_argument("--out", required=True, help="batch folder: results.csv, batch.json, summary.json/png")
    b.add_argument("--scheduler", default=None, help="address of a running dask scheduler (default: start a "
                   "LocalCluster on 127.0.0.1)")
    b.add_argument("--workers", type=int, default=None, help="local cluster: worker processes (default: one per "
                   "core)")
    b.add_argument("--retries", type=int, default=DEFAULT_RETRIES, help="reruns of a task whose worker died "
                   "(local cluster) or that failed outside the planner, before it is an error row (default: "
                   f"{DEFAULT_RETRIES})")
    b.add_argument("--retry-errors", action="store_true", help="rerun the tasks whose row is 'error' (default: "
                   "skip them)")
    b.add_argument("--keep-plans", action="store_true", help="write each run's plan folder to OUT/plans/<task id>/ "
                   "(with the report unless --no-report) (default: off)")
    b.add_argument("--no-report", action="store_true", help="with --keep-plans: no report.html and plots "
                   "(default: write them)")
    b.add_argument("--c-header", action="store_true", help="with --keep-plans: also write schedule.h (default: off)")
    b.add_argument("--quiet", action="store_true", help="no live progress bar: plain lines on stderr (default: a "
                   "bar when stderr is a terminal)")
    p.set_defaults(func=cmd_batch)
