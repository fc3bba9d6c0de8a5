"""The metrics that plan.json names, computed the same way for every method.

Definitions (docs/metrics.md repeats them):

* ``min_clearance_m``: minimum over knots of the signed distance between the robot's
  capsule chain and the scene (negative = penetration), allowed contacts excluded.
* ``collision_free``: ``min_clearance_m > 0`` at every knot of the plan.
* ``tip_path_length_m``: length of the polyline through the tip positions (world frame).
* ``mean_squared_jerk``: mean of |d^3 p_tip / dt^3|^2 (m^2/s^6), third differences of the
  tip position resampled uniformly every ``JERK_DT`` s (linear interpolation of the knots).
* ``max_strain_rate_per_s``: max over steps and tendons of |L_dot / L| (1/s).
* ``attached``: the plan ends with a prickle engaged on an attachable feature.
* ``time_to_contact_s``: time of the first prickle contact, or null.
* ``explored_area_m2``: area of the convex hull of the tip positions projected on the
  plane normal to the entry direction (monotone chain hull, shoelace area summed with
  ``math.fsum``; numpy only: scipy.spatial would cost ~0.5 s to import on every plan).
* ``solve_time_s``: wall-clock time of planning (not reproducible; not in the schedule).
"""

from __future__ import annotations

import math

import numpy as np

JERK_DT = 0.1


def tip_path_length(tip: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(tip, axis=0), axis=1).sum()) if len(tip) > 1 else 0.0


def mean_squared_jerk(t: np.ndarray, tip: np.ndarray, dt: float = JERK_DT) -> float:
    if len(t) < 2 or t[-1] - t[0] < 4 * dt:
        return 0.0
    tu = np.arange(t[0], t[-1] + 1e-12, dt)
    pu = np.column_stack([np.interp(tu, t, tip[:, i]) for i in range(3)])
    jerk = np.diff(pu, n=3, axis=0) / dt**3
    return float(np.mean(np.sum(jerk**2, axis=1)))


def max_strain_rate(t: np.ndarray, lengths: np.ndarray) -> float:
    if len(t) < 2:
        return 0.0
    rate = np.diff(np.log(lengths), axis=0) / np.diff(t)[:, None]
    return float(np.max(np.abs(rate)))


def explored_area(tip: np.ndarray, entry_direction: np.ndarray) -> float:
    n = np.asarray(entry_direction, float)
    n = n / np.linalg.norm(n)
    helper = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(n, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    uv = np.column_stack([tip @ e1, tip @ e2])
    return convex_hull_area(uv)


def convex_hull_area(points: np.ndarray) -> float:
    """Area of the convex hull of 2-D ``points`` (N, 2), in their unit squared; 0 for fewer
    than three points or collinear ones. Andrew's monotone chain, then the shoelace sum."""
    pts = np.unique(np.asarray(points, dtype=float).reshape(-1, 2), axis=0)  # sorted by (u, v)
    if len(pts) < 3:
        return 0.0
    P = [(float(u), float(v)) for u, v in pts]

    def chain(seq: list[tuple[float, float]]) -> list[tuple[float, float]]:
        h: list[tuple[float, float]] = []
        for p in seq:
            while len(h) >= 2 and ((h[-1][0] - h[-2][0]) * (p[1] - h[-2][1])
                                   - (h[-1][1] - h[-2][1]) * (p[0] - h[-2][0])) <= 0.0:
                h.pop()
            h.append(p)
        return h

    hull = chain(P)[:-1] + chain(P[::-1])[:-1]
    if len(hull) < 3:
        return 0.0
    terms = [a[0] * b[1] - b[0] * a[1] for a, b in zip(hull, hull[1:] + hull[:1], strict=True)]
    return 0.5 * abs(math.fsum(terms))


def compute_metrics(t: np.ndarray, tip: np.ndarray, lengths: np.ndarray, clearance: np.ndarray,
                    entry_direction: np.ndarray, attached: bool, time_to_contact: float | None,
                    solve_time_s: float) -> dict:
    """All plan.json metrics; inputs are world-frame metres and seconds."""
    min_clear = float(np.min(clearance)) if len(clearance) else float("inf")
    return {
        "solve_time_s": float(solve_time_s),
        "min_clearance_m": min_clear,
        "collision_free": bool(min_clear > 0.0),
        "tip_path_length_m": tip_path_length(tip),
        "mean_squared_jerk": mean_squared_jerk(t, tip),
        "max_strain_rate_per_s": max_strain_rate(t, lengths),
        "attached": bool(attached),
        "time_to_contact_s": None if time_to_contact is None else float(time_to_contact),
        "explored_area_m2": explored_area(tip, entry_direction),
    }
