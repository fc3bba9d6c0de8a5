"""Measurement files for ``tendril calibrate``: loading, validation and hold-out splits.

The CSV (interfaces.md, "Measurements for tendril calibrate") has the header
``t_s,motor_0,...,motor_8,tip_x_mm,tip_y_mm,tip_z_mm``. Units: ``t_s`` in seconds (strictly
increasing), ``motor_k`` the commanded tendon pay-out of motor k in mm relative to the zero
reference (or encoder counts with ``counts=True``), ``tip_*_mm`` the measured tip position in
mm in the measurement frame. Rows are numbered 1-based in file order (the header is not a
row), which is also how ``--holdout rows:A-B`` counts them.

Every problem raises :class:`CalibrationDataError` (a :class:`RobotInputError`, so the CLI
exits 2) with one line naming the file, the row or column, and what was expected.
"""

from __future__ import annotations

import csv
import hashlib
import io
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tendril_model.errors import RobotInputError

N_MOTORS = 9
MOTOR_COLUMNS = tuple(f"motor_{k}" for k in range(N_MOTORS))
TIP_COLUMNS = ("tip_x_mm", "tip_y_mm", "tip_z_mm")
REQUIRED_COLUMNS = ("t_s", *MOTOR_COLUMNS, *TIP_COLUMNS)


class CalibrationDataError(RobotInputError):
    """A measurement file, a hold-out spec or a calibration option is invalid (exit 2)."""


@dataclass(frozen=True)
class Measurements:
    """One measurement file, validated. Times in s, motor columns in mm (or counts), tips in mm."""

    source: str
    sha256: str
    t_s: np.ndarray            # (n,) strictly increasing, s
    motors: np.ndarray         # (n, 9) as in the file: pay-out in mm, or counts when ``counts``
    tip_mm: np.ndarray         # (n, 3) measured tip, measurement frame, mm
    counts: bool
    extra_columns: tuple[str, ...] = ()

    @property
    def n(self) -> int:
        return len(self.t_s)

    def payout_m(self, counts_per_m: np.ndarray) -> np.ndarray:
        """(n, 9) pay-out per motor (motor order) in m.

        ``counts_per_m`` (9, motor order, with the count sign) converts counts when the file
        holds counts; otherwise the mm columns are scaled by 1e-3.
        """
        if self.counts:
            return self.motors / np.asarray(counts_per_m, dtype=float)
        return self.motors * 1e-3

    def moving_motors(self) -> np.ndarray:
        """(9,) bool: motors whose column is not constant."""
        return np.ptp(self.motors, axis=0) > 0


def load_measurements(path: str | Path, counts: bool = False) -> Measurements:
    """Read and validate a measurement CSV (see the module docstring)."""
    p = Path(path)
    try:
        raw = p.read_bytes()
    except FileNotFoundError:
        raise CalibrationDataError(f"{p}: file not found (expected a measurement CSV with header "
                                   f"{','.join(REQUIRED_COLUMNS[:2])},...,tip_z_mm)") from None
    except OSError as exc:
        raise CalibrationDataError(f"{p}: cannot read file ({exc.strerror})") from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise CalibrationDataError(f"{p}: not a UTF-8 text file (expected a measurement CSV)") from None
    return parse_measurements(text, source=str(p), counts=counts, sha256=hashlib.sha256(raw).hexdigest())


def parse_measurements(text: str, source: str = "<data>", counts: bool = False,
                       sha256: str | None = None) -> Measurements:
    """Validate CSV ``text`` (see the module docstring); ``source`` names it in errors."""
    sha = sha256 or hashlib.sha256(text.encode()).hexdigest()
    rows = [(line_no, r) for line_no, r in _csv_rows(text, source) if any(c.strip() for c in r)]
    if not rows:
        raise CalibrationDataError(f"{source}: empty file (expected the header {','.join(REQUIRED_COLUMNS)})")
    _, header = rows[0]
    columns = _column_index(header, source)
    body = rows[1:]
    if len(body) < 2:
        raise CalibrationDataError(f"{source}: {len(body)} data row(s); expected at least 2 measurement rows")
    values = np.empty((len(body), len(REQUIRED_COLUMNS)))
    for k, (line_no, r) in enumerate(body, start=1):
        if len(r) != len(header):
            raise CalibrationDataError(f"{source}: row {k} (line {line_no}): {len(r)} fields; expected "
                                       f"{len(header)} as in the header")
        for c, name in enumerate(REQUIRED_COLUMNS):
            values[k - 1, c] = _number(r[columns[name]], source, k, line_no, name)
    t = values[:, 0]
    _check_time(t, source)
    extra = tuple(h.strip() for h in header if h.strip() not in REQUIRED_COLUMNS)
    return Measurements(source=source, sha256=sha, t_s=t, motors=values[:, 1:1 + N_MOTORS],
                        tip_mm=values[:, 1 + N_MOTORS:], counts=counts, extra_columns=extra)


def _csv_rows(text: str, source: str) -> list[tuple[int, list[str]]]:
    reader = csv.reader(io.StringIO(text))
    out = []
    try:
        for r in reader:
            out.append((reader.line_num, r))
    except csv.Error as exc:
        raise CalibrationDataError(f"{source}: line {reader.line_num}: not valid CSV ({exc})") from None
    return out


def _column_index(header: list[str], source: str) -> dict[str, int]:
    names = [h.strip() for h in header]
    seen: dict[str, int] = {}
    for i, name in enumerate(names):
        if name in seen:
            raise CalibrationDataError(f"{source}: header: column {name!r} appears twice")
        seen[name] = i
    missing = [c for c in REQUIRED_COLUMNS if c not in seen]
    if missing:
        raise CalibrationDataError(f"{source}: header: missing column(s) {', '.join(missing)}; expected "
                                   f"t_s,motor_0,...,motor_8,tip_x_mm,tip_y_mm,tip_z_mm")
    return seen


def _number(cell: str, source: str, row: int, line_no: int, column: str) -> float:
    unit = "s" if column == "t_s" else ("mm" if column.startswith("tip_") else "mm or counts")
    try:
        v = float(cell)
    except ValueError:
        raise CalibrationDataError(f"{source}: row {row} (line {line_no}), column {column}: expected a number "
                                   f"({unit}), got {cell.strip()!r}") from None
    if not math.isfinite(v):
        raise CalibrationDataError(f"{source}: row {row} (line {line_no}), column {column}: expected a finite "
                                   f"number ({unit}), got {cell.strip()!r}")
    return v


def _check_time(t: np.ndarray, source: str) -> None:
    bad = np.flatnonzero(np.diff(t) <= 0)
    if bad.size:
        k = int(bad[0]) + 2  # 1-based row of the offending sample
        raise CalibrationDataError(f"{source}: row {k}, column t_s: time must be strictly increasing "
                                   f"(row {k - 1} has {t[k - 2]:g} s, row {k} has {t[k - 1]:g} s)")


# ----------------------------------------------------------------------------------------
# hold-out


@dataclass(frozen=True)
class Holdout:
    """How rows are split. ``folds`` holds one boolean mask (n,) of held-out rows per fold.

    * ``kind == "none"``: no folds; every row is a fit row.
    * ``kind == "rows"``: one fold; the main fit uses the other rows and the held-out RMS is
      that fit's error on the fold.
    * ``kind == "kfold"``: K contiguous blocks; the main fit uses every row, and the held-out
      RMS is cross-validated: each block predicted by a fit on the other blocks.
    """

    spec: str | None
    kind: str
    folds: tuple[np.ndarray, ...]

    def fit_mask(self, n: int) -> np.ndarray:
        """(n,) bool: rows used by the main fit."""
        if self.kind == "rows":
            return ~self.folds[0]
        return np.ones(n, dtype=bool)

    def describe(self) -> str:
        if self.kind == "none":
            return "no hold-out"
        if self.kind == "rows":
            rows = np.flatnonzero(self.folds[0]) + 1
            return f"rows {rows[0]}-{rows[-1]} held out"
        sizes = ", ".join(str(int(f.sum())) for f in self.folds)
        return f"{len(self.folds)}-fold blocked cross-validation (blocks of {sizes} rows)"


_ROWS = re.compile(r"rows:(\d+)-(\d+)")
_KFOLD = re.compile(r"kfold:(\d+)")


def parse_holdout(spec: str | None, n: int) -> Holdout:
    """``None``, ``rows:A-B`` (1-based, inclusive) or ``kfold:K`` (contiguous blocks) for n rows."""
    if spec is None or spec.strip() == "":
        return Holdout(None, "none", ())
    s = spec.strip()
    expected = "expected rows:A-B (1-based data rows, inclusive) or kfold:K (K >= 2 contiguous blocks)"
    m = _ROWS.fullmatch(s)
    if m:
        a, b = int(m.group(1)), int(m.group(2))
        if not 1 <= a <= b <= n:
            raise CalibrationDataError(f"--holdout {spec!r}: rows must satisfy 1 <= A <= B <= {n} (the data "
                                       f"has {n} rows)")
        if b - a + 1 >= n:
            raise CalibrationDataError(f"--holdout {spec!r}: holds out every row; leave rows to fit")
        mask = np.zeros(n, dtype=bool)
        mask[a - 1:b] = True
        return Holdout(s, "rows", (mask,))
    m = _KFOLD.fullmatch(s)
    if m:
        k = int(m.group(1))
        if not 2 <= k <= n:
            raise CalibrationDataError(f"--holdout {spec!r}: K must be within [2, {n}] (the data has {n} rows)")
        folds = []
        for block in np.array_split(np.arange(n), k):
            mask = np.zeros(n, dtype=bool)
            mask[block] = True
            folds.append(mask)
        return Holdout(s, "kfold", tuple(folds))
    raise CalibrationDataError(f"--holdout {spec!r}: unknown form; {expected}")
