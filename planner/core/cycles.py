"""Per-cycle measures of a circumnutation (docs/metrics.md, "Per-cycle metrics"): how wide the
tip sweeps, how much area it covers and how far it grows in each cycle. SI (m, m², s).

The *start axis* is the line through the tip's first position along the entry direction.
A cycle is a time interval [b_c, b_{c+1}] s between consecutive cycle boundaries (the
method says where its cycles start: every period of the optimal loop, every three rows of
the paper's sequence). In each cycle:

* ``sweep radius`` (m): the RMS distance of the tip from the start axis over the cycle,
  sqrt(1/(b_{c+1} - b_c) ∫ r(t)² dt), the tip position interpolated linearly between knots
  and the integral taken by the midpoint rule on ``SAMPLES_PER_CYCLE`` equal sub-intervals;
* ``explored area`` (m²): the area of the convex hull of the tip positions in the cycle
  (the knots inside and the interpolated end points) projected on the plane normal to the
  entry direction;
* ``growth`` (m): the tip's advance along the entry direction from b_c to b_{c+1}.

The plan's ``sweep_radius_m`` is the sweep radius of its last complete cycle.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from planner.core.metrics import explored_area

SAMPLES_PER_CYCLE = 400


def _at(t: np.ndarray, tip: np.ndarray, times: np.ndarray) -> np.ndarray:
    """Tip positions (len(times), 3) interpolated linearly in time (held beyond the ends)."""
    return np.column_stack([np.interp(times, t, tip[:, i]) for i in range(3)])


def axis_offsets(tip: np.ndarray, entry_direction: np.ndarray, start: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(radial distance (K,) m from the start axis, axial advance (K,) m along it) of ``tip`` (K, 3)."""
    n = np.asarray(entry_direction, float)
    n = n / np.linalg.norm(n)
    d = np.asarray(tip, float) - np.asarray(start, float)
    axial = d @ n
    radial = np.linalg.norm(d - np.outer(axial, n), axis=1)
    return radial, axial


def cycle_metrics(t: np.ndarray, tip: np.ndarray, entry_direction: np.ndarray,
                  bounds_s: Sequence[float]) -> dict[str, list[float]]:
    """Per-cycle sweep radius, explored area and growth for the cycles between ``bounds_s``
    (increasing times, s, inside [t_0, t_end]); the start axis passes through ``tip[0]``."""
    t = np.asarray(t, float)
    tip = np.asarray(tip, float)
    b = [float(x) for x in bounds_s]
    out: dict[str, list[float]] = {"cycle_start_s": [], "cycle_duration_s": [], "cycle_sweep_radius_m": [],
                                   "cycle_explored_area_m2": [], "cycle_growth_m": []}
    if len(t) < 2 or len(b) < 2:
        return out
    start = tip[0]
    for lo, hi in zip(b[:-1], b[1:], strict=True):
        if hi <= lo:
            continue
        mid = lo + (np.arange(SAMPLES_PER_CYCLE) + 0.5) * (hi - lo) / SAMPLES_PER_CYCLE
        radial, _ = axis_offsets(_at(t, tip, mid), entry_direction, start)
        ends = _at(t, tip, np.array([lo, hi]))
        inside = tip[(t > lo) & (t < hi)]
        _, axial = axis_offsets(ends, entry_direction, start)
        out["cycle_start_s"].append(lo)
        out["cycle_duration_s"].append(hi - lo)
        out["cycle_sweep_radius_m"].append(float(np.sqrt(np.mean(radial**2))))
        out["cycle_explored_area_m2"].append(explored_area(np.vstack([ends[:1], inside, ends[1:]]), entry_direction))
        out["cycle_growth_m"].append(float(axial[1] - axial[0]))
    return out


def sweep_metrics(t: np.ndarray, tip: np.ndarray, entry_direction: np.ndarray,
                  bounds_s: Sequence[float]) -> dict:
    """:func:`cycle_metrics` plus ``cycles`` (their number) and ``sweep_radius_m`` (the last
    cycle's sweep radius, None without a complete cycle): the plan.json metrics."""
    per = cycle_metrics(t, tip, entry_direction, bounds_s)
    radii = per["cycle_sweep_radius_m"]
    return {"cycles": len(radii), "sweep_radius_m": radii[-1] if radii else None, **per}


def add_sweep_metrics(metrics: dict, t: np.ndarray, tip: np.ndarray, entry_direction: np.ndarray,
                      bounds_s: Sequence[float], t_end: float | None = None) -> dict:
    """``metrics`` updated with :func:`sweep_metrics` over the cycles that end by ``t_end``
    s (default: the plan's end), e.g. before an attach plan's engage motion."""
    end = float(t[-1]) if t_end is None else float(t_end)
    metrics.update(sweep_metrics(t, tip, entry_direction, [b for b in bounds_s if b <= end + 1e-9]))
    return metrics


def period_bounds(period_s: float, t_end: float, t_start: float = 0.0) -> list[float]:
    """Cycle boundaries every ``period_s`` from ``t_start`` up to ``t_end`` (complete cycles only)."""
    n = int(np.floor((t_end - t_start) / period_s + 1e-9))
    return [t_start + k * period_s for k in range(n + 1)]
