"""The batch folder: ``results.csv`` (appended row by row, fsynced; a torn last line is
cut off), ``batch.json`` (the specification a rerun must match) and the folder lock.

Units: the columns are SI (s, m, 1/s, m^2; jerk m^2/s^6), as their names say."""

from __future__ import annotations

import csv
import datetime
import fcntl
import io
import json
import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from planner.batch.tasks import (
    BATCH_FILES,
    BATCH_FORMAT,
    BOOL_COLUMNS,
    COLUMNS,
    FLOAT_COLUMNS,
    LOCK_NAME,
    MESSAGE_MAX_CHARS,
    RESULTS_NAME,
    SPEC_NAME,
    Batch,
)
from planner.core.errors import PlanInputError


# ----------------------------------------------------------------------------- results table
def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    text = str(value).replace("\r", " ").replace("\n", " | ")  # one physical line per row
    return text[:MESSAGE_MAX_CHARS]


def parse_row(raw: dict[str, str]) -> dict[str, Any]:
    """A results.csv row (strings) -> typed values (floats, bools, int seed; empty -> None)."""
    out: dict[str, Any] = {}
    for k, v in raw.items():
        if v == "":
            out[k] = None
        elif k in FLOAT_COLUMNS:
            out[k] = float(v)
        elif k in BOOL_COLUMNS:
            out[k] = v == "true"
        elif k == "seed":
            out[k] = int(v)
        else:
            out[k] = v
    return out


def read_results(path: Path) -> tuple[dict[str, dict[str, str]], int]:
    """Latest complete row per task id (later rows supersede earlier ones) and how many
    unreadable rows were ignored. A partly written last line (a crash mid-write) is ignored."""
    path = Path(path)
    if not path.exists():
        return {}, 0
    data = path.read_bytes()
    lines = data[: data.rfind(b"\n") + 1].decode("utf-8", errors="replace").splitlines()
    if not lines:
        return {}, 0
    header = next(csv.reader([lines[0]]))
    if header != list(COLUMNS):
        raise PlanInputError(f"{path}: header does not match the results table of this tendril batch; expected "
                             f"the columns {','.join(COLUMNS[:4])},...; use a new --out")
    rows: dict[str, dict[str, str]] = {}
    bad = 0
    for values in csv.reader(lines[1:]):
        if len(values) != len(COLUMNS) or not values[0]:
            bad += 1
            continue
        try:
            parse_row(dict(zip(COLUMNS, values, strict=True)))
        except ValueError:
            bad += 1
            continue
        rows[values[0]] = dict(zip(COLUMNS, values, strict=True))
    return rows, bad


class ResultsWriter:
    """Appends rows to results.csv: header once, then one fsynced line per row."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        repair_results(self.path)
        new = not self.path.exists() or self.path.stat().st_size == 0
        self._fh = open(self.path, "a", encoding="utf-8", newline="")
        if new:
            self._write([list(COLUMNS)])
            _fsync_dir(self.path.parent)

    def append(self, row: dict[str, Any]) -> None:
        self._write([[_cell(row.get(c)) for c in COLUMNS]])

    def _write(self, rows: list[list[str]]) -> None:
        buf = io.StringIO()
        csv.writer(buf, lineterminator="\n").writerows(rows)
        self._fh.write(buf.getvalue())
        self._fh.flush()
        os.fsync(self._fh.fileno())

    def close(self) -> None:
        self._fh.close()


def repair_results(path: Path) -> bool:
    """Cut a partly written last line off results.csv (returns whether it did)."""
    if not path.exists():
        return False
    with open(path, "r+b") as fh:
        data = fh.read()
        if not data or data.endswith(b"\n"):
            return False
        fh.truncate(data.rfind(b"\n") + 1)
        fh.flush()
        os.fsync(fh.fileno())
    return True


def _fsync_dir(folder: Path) -> None:
    fd = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


# ----------------------------------------------------------------------------- batch folder
def check_out_dir(out: Path, batch: Batch) -> None:
    """Refuse (PlanInputError) a --out that is a file, a folder of something else, or the
    folder of a different batch. Changes nothing."""
    if out.exists() and not out.is_dir():
        raise PlanInputError(f"--out {out}: expected a folder, found a file")
    if not out.is_dir():
        return
    entries = {p.name for p in out.iterdir() if not p.name.startswith(".")}  # our lock and temporary files
    if not entries:
        return
    if SPEC_NAME not in entries or entries - BATCH_FILES:
        raise PlanInputError(f"--out {out}: folder exists and is not a tendril batch folder (no {SPEC_NAME} or "
                             "other files in it); expected a new or empty folder, or the folder of this batch")
    stored = _read_spec(out / SPEC_NAME)
    if stored.get("task_ids_sha256") != batch.spec["task_ids_sha256"]:
        skip = {"n_tasks", "task_ids_sha256", "created_utc"}
        differ = [k for k in batch.spec if k not in skip and stored.get(k) != batch.spec[k]]
        raise PlanInputError(f"--out {out}: holds a different batch (differs in: {', '.join(differ) or 'task list'}); "
                             "expected the same scenes, task, methods, options and robot as the run that created "
                             "it, or a new --out")


def _read_spec(path: Path) -> dict:
    try:
        spec = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise PlanInputError(f"{path}: expected a readable batch.json ({exc})") from None
    if not isinstance(spec, dict) or spec.get("format") != BATCH_FORMAT:
        raise PlanInputError(f"{path}: field 'format': expected {BATCH_FORMAT!r}")
    return spec


@contextmanager
def folder_lock(out: Path) -> Iterator[None]:
    """Create the batch folder and hold its lock file (one writing command per folder). The
    lock file is removed when the lock is released, so a finished batch leaves none behind."""
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise PlanInputError(f"--out {out}: cannot create the folder ({exc.strerror})") from None
    path = out / LOCK_NAME
    fd = _lock_file(out, path)
    try:
        yield
    finally:
        path.unlink(missing_ok=True)  # while still held: a later opener creates and locks a new file
        os.close(fd)


def _lock_file(out: Path, path: Path) -> int:
    """Open and lock ``path``; retried when the file locked is no longer the one at ``path``
    (its holder finished and removed it between our open and our lock)."""
    while True:
        fd = os.open(path, os.O_CREAT | os.O_RDWR, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise PlanInputError(f"--out {out}: another tendril batch is writing this folder; expected one "
                                 "batch per folder at a time") from None
        try:
            if os.path.samestat(os.fstat(fd), os.stat(path)):
                return fd
        except FileNotFoundError:
            pass
        os.close(fd)


@contextmanager
def results_writer(out: Path, batch: Batch) -> Iterator[ResultsWriter]:
    """Under the folder lock: check the folder again, write batch.json once, open results.csv."""
    from planner.output.atomic import write_text_atomic

    check_out_dir(out, batch)
    if not (out / SPEC_NAME).exists():
        created = datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")
        write_text_atomic(out / SPEC_NAME, json.dumps({**batch.spec, "created_utc": created}, indent=1) + "\n")
    writer = ResultsWriter(out / RESULTS_NAME)
    try:
        yield writer
    finally:
        writer.close()


