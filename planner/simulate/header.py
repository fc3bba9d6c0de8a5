"""The format-2 schedule.h the controller runs (docs/interfaces.md "schedule.h format 2"):
the one ``tendril schedule export`` writes, from the bytes ``tendril verify`` checked
(planner.core.verify.Verdict.check), with the tension bands the supervisor holds: per-row
bands around a statics plan's predicted tensions, else the fixed band [slack threshold, the
robot's tension_max_n]. Tensions in N, counts relative to the zero reference.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np

from planner.core.schedule import STREAM_BLOCK_ROWS, c_header_text
from planner.core.verify import Verdict
from planner.simulate import assumed
from tendril_model import RobotDescription


def bands(robot: RobotDescription, statics_tension_n: np.ndarray | None) -> dict:
    """HeaderCheck's band fields (N, motor order)."""
    top = float(robot.statics.tension_max_n)
    fixed = {"tension_min_n": (assumed.SLACK_THRESHOLD_N,) * 9, "tension_max_n": (top,) * 9}
    if statics_tension_n is None:
        return fixed
    T = np.asarray(statics_tension_n, dtype=float)
    w = np.maximum(assumed.BAND_ABS_N, assumed.BAND_REL * T)
    return {**fixed, "row_tension_min_n": np.clip(T - w, 0.0, top), "row_tension_max_n": np.clip(T + w, 0.0, top)}


def statics_tension(folder: Path) -> np.ndarray | None:
    """A statics plan's predicted tensions (rows, 9, N, motor order) from schedule.json (verify
    checks them against the statics model's prediction from the counts), else None."""
    meta = read_json(Path(folder) / "schedule.json")
    return np.asarray(meta["tension_n"], dtype=float) if meta.get("tension_model") == "statics" else None


def header_text(verdict: Verdict, statics_tension_n: np.ndarray | None, name: str = "tendril_schedule",
                streamed: bool = False) -> str:
    """schedule.h (format 2) of a verified plan folder: ``verdict`` is verify's (PASS), its
    hashes and limits of the bytes it checked; plus the tension bands. ``streamed``: the
    streamed header (no row arrays; the per-block table, STREAM_BLOCK_ROWS rows a block)."""
    if not verdict.ok or verdict.check is None or verdict.schedule is None or verdict.robot is None:
        raise ValueError("a schedule.h is written only for a schedule that verify passed")
    check = dataclasses.replace(verdict.check, **bands(verdict.robot, statics_tension_n))
    return c_header_text(verdict.schedule, verdict.robot, name, check=check,
                         streamed_block_rows=STREAM_BLOCK_ROWS if streamed else None)


def read_json(path: Path) -> dict:
    return json.loads(Path(path).read_text())
