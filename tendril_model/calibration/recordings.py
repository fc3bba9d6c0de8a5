"""Motion-capture recordings in the opencr-mujoco system-identification format.

Header: ``timestamp, pattern_label, servo_<id>_mm (one per tendon, any order), tip_x, tip_y,
tip_z``. Units: ``timestamp`` in s (Unix time, non-decreasing), ``servo_<id>_mm`` the tendon
displacement at the servo in mm (sign as the hardware counts it), ``tip_*`` the tracked tip in
mm in the tracker's frame. Rows are numbered 1-based in file order; blank lines are skipped.
Every problem raises :class:`~tendril_model.calibration.data.CalibrationDataError` (exit 2)
with one line naming the file, the row or column and what was expected.
"""

from __future__ import annotations

import hashlib
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tendril_model.calibration.data import CalibrationDataError, _csv_rows

SERVO = re.compile(r"servo_(\w+?)_mm")
TIP = ("tip_x", "tip_y", "tip_z")
HEADER_HINT = "timestamp,pattern_label,servo_<id>_mm (x9),tip_x,tip_y,tip_z"


@dataclass(frozen=True)
class Recording:
    """One recording file, validated: times (s), labels, servo columns (mm), tips (mm)."""

    source: str
    sha256: str
    t_s: np.ndarray              # (n,)
    labels: tuple[str, ...]      # (n,)
    servo_ids: tuple[str, ...]   # (m,) in file order
    servo_mm: np.ndarray         # (n, m)
    tip_mm: np.ndarray           # (n, 3) tracker frame

    @property
    def n(self) -> int:
        return len(self.t_s)

    def hold(self) -> np.ndarray:
        """(n,) bool: rows whose label ends in ``_hold`` (dwell samples)."""
        return np.array([lab.endswith("_hold") for lab in self.labels])


def _number(cell: str, source: str, row: int, line_no: int, column: str) -> float:
    unit = "s" if column == "timestamp" else "mm"
    try:
        v = float(cell)
    except ValueError:
        v = math.nan
    if not math.isfinite(v):
        raise CalibrationDataError(f"{source}: row {row} (line {line_no}), column {column}: expected a finite number "
                                   f"({unit}), got {cell.strip()!r}")
    return v


def is_recording_header(text: str) -> bool:
    """Does this CSV text start with a recordings header (``timestamp`` and ``servo_*_mm``)?"""
    first = next((line for line in text.splitlines() if line.strip()), "")
    names = [h.strip() for h in first.split(",")]
    return "timestamp" in names and any(SERVO.fullmatch(h) for h in names)


def read_text(path: str | Path, what: str) -> tuple[str, str]:
    """(text, sha256) of a UTF-8 CSV file; one-line errors naming ``what`` (the option)."""
    p = Path(path)
    try:
        raw = p.read_bytes()
    except FileNotFoundError:
        raise CalibrationDataError(f"{what} {p}: file not found (expected a CSV)") from None
    except OSError as exc:
        raise CalibrationDataError(f"{what} {p}: cannot read file ({exc.strerror})") from None
    try:
        return raw.decode("utf-8-sig"), hashlib.sha256(raw).hexdigest()
    except UnicodeDecodeError:
        raise CalibrationDataError(f"{what} {p}: not a UTF-8 text file (expected a CSV)") from None


def load_recording(path: str | Path, what: str = "--data") -> Recording:
    """Read and validate a recordings CSV (see the module docstring)."""
    text, sha = read_text(path, what)
    return parse_recording(text, str(path), sha)


def parse_recording(text: str, source: str = "<data>", sha256: str | None = None) -> Recording:
    """Validate recordings CSV ``text``; ``source`` names it in errors."""
    rows = [(ln, r) for ln, r in _csv_rows(text, source) if any(c.strip() for c in r)]
    if not rows:
        raise CalibrationDataError(f"{source}: empty file (expected the header {HEADER_HINT})")
    header = [h.strip() for h in rows[0][1]]
    servo_cols = [i for i, h in enumerate(header) if SERVO.fullmatch(h)]
    missing = [c for c in ("timestamp", "pattern_label", *TIP) if c not in header]
    if missing or not servo_cols:
        miss = ", ".join(missing + ([] if servo_cols else ["servo_<id>_mm"]))
        raise CalibrationDataError(f"{source}: header: missing column(s) {miss}; expected {HEADER_HINT}")
    if len(set(header)) != len(header):
        dup = next(h for h in header if header.count(h) > 1)
        raise CalibrationDataError(f"{source}: header: column {dup!r} appears twice")
    body = rows[1:]
    if len(body) < 2:
        raise CalibrationDataError(f"{source}: {len(body)} data row(s); expected at least 2 rows")
    numeric = ["timestamp", *(header[i] for i in servo_cols), *TIP]
    idx = [header.index(c) for c in numeric]
    values = np.empty((len(body), len(numeric)))
    labels = []
    for k, (ln, r) in enumerate(body, start=1):
        if len(r) != len(header):
            raise CalibrationDataError(f"{source}: row {k} (line {ln}): {len(r)} fields; expected {len(header)} "
                                       f"as in the header")
        for c, (name, i) in enumerate(zip(numeric, idx, strict=True)):
            values[k - 1, c] = _number(r[i], source, k, ln, name)
        labels.append(r[header.index("pattern_label")].strip())
    t = values[:, 0]
    bad = np.flatnonzero(np.diff(t) < 0)
    if bad.size:
        k = int(bad[0]) + 2
        raise CalibrationDataError(f"{source}: row {k}, column timestamp: time must not decrease (row {k - 1} has "
                                   f"{t[k - 2]:.6f} s, row {k} has {t[k - 1]:.6f} s)")
    m = len(servo_cols)
    return Recording(source=source, sha256=sha256 or hashlib.sha256(text.encode()).hexdigest(), t_s=t,
                     labels=tuple(labels), servo_ids=tuple(SERVO.fullmatch(header[i]).group(1) for i in servo_cols),
                     servo_mm=values[:, 1:1 + m], tip_mm=values[:, 1 + m:])
