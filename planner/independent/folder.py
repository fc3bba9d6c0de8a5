"""Reading a plan folder for the independent check: plan.json, schedule.csv and the scene.

No units of its own: times in s, counts in encoder counts, the scene in m (world frame), the
clearance rule in m. Every reader is the check's own except the scene's file formats
(scenes.loaders), the one piece it shares with the acceptance path.
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from planner.independent.errors import IndependentInputError
from scenes.model import Scene
from scenes.record import load_recorded_scene

HEADER = ["step", "t_s"] + [f"motor_{m}" for m in range(9)]


def read_plan(folder: Path) -> dict:
    path = folder / "plan.json"
    try:
        plan = json.loads(path.read_text())
    except FileNotFoundError:
        raise IndependentInputError(f"{path}: file not found (expected a plan folder)") from None
    except (OSError, json.JSONDecodeError) as exc:
        raise IndependentInputError(f"{path}: not readable JSON ({exc})") from None
    if not isinstance(plan, dict) or plan.get("format") != "tendril-plan/1":
        raise IndependentInputError(f"{path}: format: expected \"tendril-plan/1\"")
    return plan


@dataclass
class Rows:
    """schedule.csv as numbers: times (K,) s, counts (K, 9) as floats, and what is wrong with
    the cells (a count that is not a whole finite number, a time that is not finite)."""

    t_s: np.ndarray
    counts: np.ndarray
    problems: list[str]


def _cell(text: str, where: str, whole: bool, problems: list[str]) -> float:
    try:
        v = float(text)
    except ValueError:
        problems.append(f"{where}: {text!r} is not a number")
        return math.nan
    if not math.isfinite(v) or (whole and v != math.floor(v)):
        problems.append(f"{where}: {text.strip()!r} is not a {'whole ' if whole else ''}finite number")
    return v


def read_rows(path: Path) -> Rows:
    """schedule.csv (step,t_s,motor_0..motor_8); a wrong header or row length is bad input."""
    try:
        lines = [row for row in csv.reader(path.read_text().splitlines()) if row]
    except OSError as exc:
        raise IndependentInputError(f"{path}: cannot read ({exc.strerror or exc})") from None
    if not lines or [c.strip() for c in lines[0]] != HEADER:
        raise IndependentInputError(f"{path}: header: expected {','.join(HEADER)}")
    problems: list[str] = []
    t, counts = [], []
    for i, row in enumerate(lines[1:], start=2):
        if len(row) != len(HEADER):
            raise IndependentInputError(f"{path}: line {i}: expected {len(HEADER)} columns, got {len(row)}")
        if row[0].strip() != str(i - 2):
            problems.append(f"{path.name} line {i}: step {row[0].strip()!r}, expected {i - 2}")
        t.append(_cell(row[1], f"{path.name} line {i} t_s", False, problems))
        counts.append([_cell(x, f"{path.name} line {i} motor_{m}", True, problems) for m, x in enumerate(row[2:])])
    if not t:
        raise IndependentInputError(f"{path}: expected at least one schedule row")
    return Rows(np.array(t), np.array(counts, float), problems)


def load_planned_scene(plan: dict) -> Scene:
    """The scene as planned, from plan.json's load record (scenes.record: the recorded
    source, units, --attachable marks, base pose and every file's sha256). Raises
    scenes.record.SceneRecordMismatch naming what no longer matches the record."""
    return load_recorded_scene(plan)
