"""The worker side of a batch: run one task through the planner and return its row
(plan status and every plan.json metric, SI units). Never raises for a planning problem."""

from __future__ import annotations

import json
import os
import threading
import time
import traceback
import warnings
from pathlib import Path
from typing import Any

from planner.batch.tasks import (
    COLUMNS,
    ERROR,
    EXTRA_METRIC_COLUMNS,
    METRIC_COLUMNS,
    NO_FEATURE,
    BatchTask,
    RunSettings,
    scene_fingerprint,
)
from planner.core.errors import PlanInputError
from planner.options import load_plan_scene

# ----------------------------------------------------------------------------- worker side
# This worker process's built OCPs, reused by its later tasks; a worker may run tasks in
# threads, and a cache is not thread-safe, so plans take the lock.
_PLAN_LOCK = threading.Lock()
_PROBLEMS: Any = None


def worker_problem_cache():
    """The ProblemCache this worker process owns (created on first use)."""
    global _PROBLEMS
    if _PROBLEMS is None:
        from planner.optimal.cache import ProblemCache

        _PROBLEMS = ProblemCache()
    return _PROBLEMS


def run_task(task: BatchTask, settings: RunSettings | None = None) -> dict[str, Any]:
    """Run one task (on a dask worker) and return its row. Never raises for a planning
    problem: an exception becomes an ``error`` row with its message, and an attach task
    without a feature to go for a ``no_feature`` row."""
    from planner.core.plan_types import NoFeature

    settings = settings or RunSettings()
    start = time.perf_counter()
    row = base_row(task)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            res = _plan_task(task)
        except NoFeature as exc:
            row.update(status=NO_FEATURE, message=str(exc))
        except Exception as exc:  # recorded in the row; the batch carries on
            row.update(status=ERROR, message=error_text(exc))
        else:
            row.update(result_fields(res))
            if settings.plans_dir:
                row["message"] = _join(row["message"], _keep_plan(res, task, settings))
    notes = dict.fromkeys(f"warning: {w.message}" for w in caught)
    row["message"] = _join(row["message"], *notes)
    row["wall_time_s"] = time.perf_counter() - start
    row["worker"] = _worker_address()
    return row


def _plan_task(task: BatchTask):
    from planner.core.plan_types import PlanRequest
    from planner.methods import plan
    from tendril_model import parse_robot

    if task.scene_sha256 is not None and scene_fingerprint(task.scene) != task.scene_sha256:
        raise PlanInputError(f"{task.scene}: the scene file differs from the one the batch was started with "
                             f"(sha256 {task.scene_sha256[:12]}...); keep one copy on every machine")
    robot = parse_robot(task.robot, source=f"robot {task.robot_sha256[:12]}")
    scene = load_plan_scene(task.scene, task.units, task.base_pose, task.attachable, robot)
    req = PlanRequest(scene=scene, robot=robot, task=task.task, method=task.method, seed=task.seed, dt=task.dt,
                      feature=task.feature, heuristic=task.heuristic, optimal=task.optimal, engage_mm=task.engage_mm,
                      release=task.release, **({"safety": task.safety} if task.safety is not None else {}))
    with _PLAN_LOCK:
        return plan(req, worker_problem_cache())


def _keep_plan(res, task: BatchTask, settings: RunSettings) -> str:
    from planner.output.plan_folder import write_plan_folder

    try:
        write_plan_folder(res, Path(settings.plans_dir) / task.task_id, c_header=settings.c_header,
                          report=settings.report)
    except Exception as exc:  # the measured row is kept; only the folder is missing
        return f"plan folder not written: {error_text(exc)}"
    return ""


def base_row(task: BatchTask) -> dict[str, Any]:
    """A row with the task's columns filled and every result column empty."""
    row: dict[str, Any] = dict.fromkeys(COLUMNS)
    row.update(task_id=task.task_id, scene=task.scene, seed=task.seed, method=task.method, task=task.task,
               options=task.options, message="")
    return row


def result_fields(res) -> dict[str, Any]:
    """Status, message, metrics and attached feature of a PlanResult, as row columns."""
    from planner.output.plan_folder import json_safe

    m = res.metrics
    out: dict[str, Any] = {k: m.get(k) for k in METRIC_COLUMNS + EXTRA_METRIC_COLUMNS}
    extra = {k: v for k, v in m.items() if k not in out}
    out["metrics_extra"] = json.dumps(json_safe(extra), separators=(",", ":")) if extra else None
    out.update(status=res.status, message=res.message or "")
    out["attached_feature"] = res.attachment["feature"] if res.attachment and m.get("attached") else None
    return out


def error_text(exc: BaseException) -> str:
    """``Type: message (at file:line in function)``, one line."""
    text = f"{type(exc).__name__}: {exc}"
    tb = traceback.extract_tb(exc.__traceback__) if exc.__traceback__ else []
    if tb:
        fr = tb[-1]
        text += f" (at {Path(fr.filename).name}:{fr.lineno} in {fr.name})"
    return text


def _join(*parts: str) -> str:
    return "; ".join(p for p in parts if p)


def _worker_address() -> str:
    try:
        from distributed import get_worker

        return get_worker().address
    except (ImportError, ValueError):
        return f"local:{os.getpid()}"


def error_row(task: BatchTask, message: str, worker: str | None = None) -> dict[str, Any]:
    """The row of a task that raised outside the planner or kept killing its workers."""
    row = base_row(task)
    row.update(status=ERROR, message=message, worker=worker)
    return row


