"""Injected faults: the ``--fault KIND[:motor=M][,t=SECONDS]`` spec and the state each one must
end in (firmware/README.md, "Faults"), with the time (s, simulated) within which the controller
must reach it after the fault. Motor indices 0-8; times in s from the schedule's first row.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from planner.core.errors import PlanInputError

KINDS = ("stall", "encoder-loss", "snap", "jam", "serial-loss", "late-row")


@dataclass(frozen=True)
class Expected:
    """The documented outcome: the stop state, the events that may cause it, the time bound (s)."""

    state: str
    events: tuple[str, ...]
    within_s: float
    what: str


#: The documented outcome of each fault. serial-loss's bound adds the rows already buffered
#: (at most LEAD_ROWS rows: see expected_within_s).
EXPECTED = {
    "stall": Expected("controlled-stop", ("tracking", "no-motion"), 1.0,
                      "the motor's gearbox locks; tracking error or saturated drive without motion"),
    "encoder-loss": Expected("controlled-stop", ("tracking", "no-motion"), 1.0,
                             "the encoder stops counting; saturated drive without counts, or tracking error"),
    "snap": Expected("controlled-stop", ("slack",), 0.1, "the tendon's tension drops to zero: slack"),
    "jam": Expected("e-stop", ("over-tension",), 1.5, "the tendon catches and its tension rises: over-tension"),
    "serial-loss": Expected("controlled-stop", ("hold-timeout",), 1.0,
                            "the link goes dead: the buffered rows run out, HOLD, then the hold timeout"),
    "late-row": Expected("done", ("row-late", "row-arrived"), 0.31,
                         "one row arrives late: HOLD until it comes (within_s: the HOLD's length), then done"),
}


@dataclass(frozen=True)
class FaultSpec:
    kind: str
    motor: int | None
    t_s: float | None


def parse_fault(text: str) -> FaultSpec:
    """``stall``, ``stall:motor=3``, ``snap:motor=2,t=10.5``, ``late-row,t=4`` -> FaultSpec."""
    m = re.fullmatch(r"([a-z-]+)(?:[:,](.*))?", text.strip())
    if not m or m.group(1) not in KINDS:
        raise PlanInputError(f"--fault {text!r}: expected KIND[:motor=M][,t=SECONDS] with KIND one of "
                             f"{', '.join(KINDS)}")
    motor: int | None = None
    t: float | None = None
    for part in filter(None, (m.group(2) or "").split(",")):
        key, _, value = part.partition("=")
        try:
            if key == "motor" and 0 <= int(value) <= 8:
                motor = int(value)
                continue
            if key == "t" and float(value) >= 0.0 and np.isfinite(float(value)):
                t = float(value)
                continue
        except ValueError:
            pass
        raise PlanInputError(f"--fault {text!r}: {part!r}: expected motor=0..8 or t=SECONDS (>= 0)")
    return FaultSpec(m.group(1), motor, t)


def default_motor_and_time(counts: np.ndarray, t_s: np.ndarray) -> tuple[int, float]:
    """The motor that moves most over the schedule, and the time (s from row 0) at which its
    fastest row starts: a fault there is one the motion shows."""
    steps = np.abs(np.diff(counts, axis=0)) / np.diff(t_s)[:, None]
    motor = int(np.argmax(np.abs(np.diff(counts, axis=0)).sum(axis=0)))
    k = int(np.argmax(steps[:, motor]))
    return motor, float(t_s[k] - t_s[0])


def expected_within_s(kind: str, row_dt_s: float, lead_rows: int) -> float:
    """The time bound (s) of ``kind`` for rows ``row_dt_s`` apart streamed ``lead_rows`` ahead."""
    base = EXPECTED[kind].within_s
    return base + (lead_rows + 1) * row_dt_s if kind == "serial-loss" else base
