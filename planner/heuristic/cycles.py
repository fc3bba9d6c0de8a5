"""Where the cycles of the paper's sequence start, in the replayed trajectory's time (s)."""

from __future__ import annotations

from typing import Protocol

import numpy as np

from planner.heuristic.sequence import HeuristicOptions


class Replayed(Protocol):
    """What the cycle bounds read of a replayed sequence (planner.heuristic.method.HeuristicTrajectory)."""

    rows_mm: np.ndarray
    row_knots: np.ndarray
    t: np.ndarray


def cycle_bounds(ht: Replayed, opt: HeuristicOptions, sequence_rows: int) -> list[float]:
    """Times (s) at which the replayed sequence's complete cycles start and the last one ends.

    A cycle is three steps: three rows of the extensible staircase, six (times the sub-steps)
    of the clean variant, and of the literal one (whose first cycle has five rows, nothing
    to release before the first pull). A non-extensible variant's cycles start at its
    preload row. ``sequence_rows``: the length of the sequence before the trajectory put
    the zero reference in front of it (planner.heuristic.method)."""
    offset = len(ht.rows_mm) - sequence_rows
    if opt.variant == "extensible":
        rows = [offset + 3 * c for c in range(opt.cycles + 1)]
    elif opt.variant == "clean":
        rows = [offset + 6 * opt.clean_substeps * c for c in range(opt.cycles + 1)]
    else:
        rows = [offset] + [offset + 6 * c - 1 for c in range(1, opt.cycles + 1)]
    knots = ht.row_knots
    return [float(ht.t[knots[r]]) for r in rows if r < len(knots)]
