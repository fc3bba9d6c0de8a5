"""Batch evaluation on Dask (``tendril batch``, docs/batch.md).

A batch is the cartesian product scenes x option-sweep points x methods for one task. Each
(scene, method, options) run is one dask task: :func:`run_task` loads the scene and runs it
through :func:`planner.core.pipeline.plan` on a worker, and returns one flat row (plan status,
every plan.json metric, SI units). The driver (:func:`run_batch`) submits the tasks to a
``distributed.Client`` and appends each row to ``DIR/results.csv`` as its future completes
(flushed and fsynced), so a crash loses nothing finished; rerunning the same command skips
the task ids already in the table. A planning error is caught in the worker and recorded as
an ``error`` row; a worker that dies mid-task has its task rerun elsewhere by dask, and a
task that keeps killing workers ends as an ``error`` row (``KilledWorker``) while the rest
of the batch carries on.
"""

from __future__ import annotations

import concurrent.futures
import datetime
import logging
import os
import threading
from collections.abc import Callable, Iterator, Sequence
from contextlib import AbstractContextManager, ExitStack, contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

from planner.batch.results import ResultsWriter, check_out_dir, folder_lock, parse_row, read_results, results_writer
from planner.batch.tasks import (
    COLUMNS,
    CONNECT_TIMEOUT_S,
    DEFAULT_RETRIES,
    ERROR,
    PLANS_NAME,
    RESULTS_NAME,
    Batch,
    BatchTask,
    RunSettings,
    build_batch,
    parse_scenes,
    parse_sweeps,
)
from planner.batch.worker import error_row, error_text, run_task
from planner.core.errors import PlanInputError


# ----------------------------------------------------------------------------- driver
class Reporter(Protocol):
    """Progress display: ``start`` once, ``update`` per written row, ``stop`` at the end."""

    def start(self, total: int, skipped: int) -> None: ...

    def update(self, row: dict[str, Any]) -> None: ...

    def stop(self) -> None: ...


class NullReporter:
    def start(self, total: int, skipped: int) -> None:
        pass

    def update(self, row: dict[str, Any]) -> None:
        pass

    def stop(self) -> None:
        pass


@dataclass
class BatchOutcome:
    """What a run did. ``rows``: typed latest row of every task of the batch that has one,
    in task order; ``missing``: tasks still without a row (cancelled, interrupted)."""

    total: int
    skipped: int
    written: int
    cancelled: int
    rows: list[dict[str, Any]]
    ignored_rows: int = 0

    @property
    def missing(self) -> int:
        return self.total - len(self.rows)


def pending_tasks(batch: Batch, rows: dict[str, dict[str, str]], retry_errors: bool = False) -> list[BatchTask]:
    """Tasks without a row; with ``retry_errors`` also those whose latest row is ``error``."""
    return [t for t in batch.tasks
            if t.task_id not in rows or (retry_errors and rows[t.task_id]["status"] == ERROR)]


def run_batch(batch: Batch, out: Path, connect: Callable[[], AbstractContextManager], *, retry_errors: bool = False,
              retries: int = DEFAULT_RETRIES, settings: RunSettings | None = None,
              reporter: Reporter | None = None, runner: Callable[..., dict] = run_task) -> BatchOutcome:
    """Run the batch's unfinished tasks and return the outcome.

    ``connect()`` returns a context manager yielding a ``distributed.Client``; it is entered
    only when there is something to run, after the folder checks. ``runner(task, settings)``
    runs on the workers (default :func:`run_task`). Rows are appended to results.csv as
    their futures complete; a KeyboardInterrupt cancels the rest and propagates.
    """
    out = Path(out)
    reporter = reporter or NullReporter()
    settings = settings or RunSettings()
    check_out_dir(out, batch)
    rows, _ = read_results(out / RESULTS_NAME)
    written = cancelled = 0
    todo = pending_tasks(batch, rows, retry_errors)
    if todo:
        with ExitStack() as stack:
            locked = out.is_dir()  # lock an existing folder before starting a cluster; create a new one after
            if locked:
                stack.enter_context(folder_lock(out))
            client = stack.enter_context(connect())
            if not locked:
                stack.enter_context(folder_lock(out))
            writer = stack.enter_context(results_writer(out, batch))
            rows, _ = read_results(out / RESULTS_NAME)  # under the lock, after the repair
            todo = pending_tasks(batch, rows, retry_errors)
            reporter.start(len(batch.tasks), len(batch.tasks) - len(todo))
            try:
                written, cancelled = execute(client, todo, writer, settings=settings, retries=retries,
                                             reporter=reporter, runner=runner)
            finally:
                reporter.stop()
    rows, ignored = read_results(out / RESULTS_NAME)
    ordered = [parse_row(rows[t.task_id]) for t in batch.tasks if t.task_id in rows]
    return BatchOutcome(total=len(batch.tasks), skipped=len(batch.tasks) - len(todo), written=written,
                        cancelled=cancelled, rows=ordered, ignored_rows=ignored)


def execute(client, tasks: Sequence[BatchTask], writer: ResultsWriter, *, settings: RunSettings, retries: int,
            reporter: Reporter, runner: Callable[..., dict]) -> tuple[int, int]:
    """Submit ``tasks`` and write each row as its future completes; returns (written, cancelled)."""
    from distributed import as_completed

    futures = {client.submit(runner, t, settings, key=f"tendril-batch-{t.task_id}", retries=retries): t
               for t in tasks}
    written = cancelled = 0
    try:
        for fut in as_completed(list(futures)):
            task = futures.pop(fut)
            row = outcome_row(fut, task)
            fut.release()
            if row is None:
                cancelled += 1
                continue
            row["finished_utc"] = datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")
            writer.append(row)
            written += 1
            reporter.update(row)
    finally:
        if futures:
            client.cancel(list(futures))
    return written, cancelled


def outcome_row(fut, task: BatchTask) -> dict[str, Any] | None:
    """The row of a finished future: the runner's row, an ``error`` row when it erred or
    its workers kept dying (KilledWorker), None when it was cancelled (no outcome)."""
    from distributed import KilledWorker

    try:
        row = fut.result()
    except concurrent.futures.CancelledError:
        return None
    except KilledWorker as exc:
        last = getattr(getattr(exc, "last_worker", None), "address", None)
        return error_row(task, f"KilledWorker: {exc}", worker=last)
    except Exception as exc:
        return error_row(task, error_text(exc))
    if not isinstance(row, dict) or row.get("task_id") != task.task_id:
        return error_row(task, f"the runner returned {type(row).__name__}, not this task's row")
    return row


# ----------------------------------------------------------------------------- clusters
def default_workers() -> int:
    """One worker per core this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


@contextmanager
def open_client(scheduler: str | None = None, workers: int | None = None,
                retries: int = DEFAULT_RETRIES) -> Iterator[Any]:
    """A Client of the scheduler at ``scheduler``, or of a new LocalCluster on 127.0.0.1 with
    ``workers`` single-threaded worker processes (default one per core), in which a task
    is rerun after its worker dies up to ``retries`` times. Closed on exit."""
    import dask
    from distributed import Client, LocalCluster

    if scheduler:
        try:
            client = Client(scheduler, timeout=CONNECT_TIMEOUT_S)
        except Exception as exc:  # OSError/TimeoutError, or a malformed address
            raise PlanInputError(f"--scheduler {scheduler}: cannot connect ({exc}); expected the address of a "
                                 "running dask scheduler, e.g. tcp://host:8786") from None
        with client:
            yield client
        return
    config = {"distributed.scheduler.allowed-failures": retries, "distributed.scheduler.worker-saturation": 1.0}
    with dask.config.set(config):
        cluster = LocalCluster(n_workers=workers or default_workers(), threads_per_worker=1, processes=True,
                               host="127.0.0.1", dashboard_address=None, silence_logs=logging.ERROR,
                               preload=["planner.batch.driver"])  # dask_setup below
    try:
        with Client(cluster) as client:
            yield client
    finally:
        cluster.close()


def dask_setup(worker) -> None:
    """Worker preload of the local cluster: leave Ctrl-C to the driver, which closes the
    cluster cleanly (the workers share its terminal's process group)."""
    import signal

    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)


__all__ = ["Batch", "BatchTask", "BatchOutcome", "RunSettings", "build_batch", "run_batch", "run_task",
           "open_client", "parse_scenes", "parse_sweeps", "read_results", "COLUMNS", "DEFAULT_RETRIES", "PLANS_NAME",
           "RESULTS_NAME"]


