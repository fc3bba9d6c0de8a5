"""The robot file's limits applied to a schedule: motor rates and count ranges on the rows,
section lengths and bends on every checked configuration.

Counts in encoder counts, times in s, lengths in m, bends in rad (messages in mm and deg).
"""

from __future__ import annotations

import numpy as np

from planner.independent.robot_file import RobotSpec
from planner.independent.tendons import count_limits

#: A count step is within the rate limit when |dc| <= rate * dt + this (counts): the times in
#: schedule.csv carry 6 decimals.
RATE_SLACK_COUNTS = 1e-6


def row_problems(robot: RobotSpec, t: np.ndarray, counts: np.ndarray) -> list[str]:
    """Times that do not increase, moves faster than a motor's rate limit, counts outside the
    range the shape limits can need; the first row of each kind per motor."""
    out: list[str] = []
    dt = np.diff(t)
    if len(dt) and not np.all(dt > 0):
        k = int(np.nonzero(~(dt > 0))[0][0]) + 1
        out.append(f"row {k}: t = {t[k]:g} s does not come after {t[k - 1]:g} s")
        return out
    lo, hi = count_limits(robot)
    for m in range(counts.shape[1]):
        c = counts[:, m]
        if len(dt):
            allow = robot.rate_limit[m] * dt + RATE_SLACK_COUNTS
            bad = np.nonzero(~(np.abs(np.diff(c)) <= allow))[0]
            if len(bad):
                k = int(bad[0])
                out.append(f"rate: motor_{m} moves {abs(c[k + 1] - c[k]):g} counts in {dt[k]:.6g} s from row {k} "
                           f"to {k + 1}; its limit {robot.rate_limit[m]:g} counts/s allows {allow[k]:.6g} "
                           f"({len(bad)} rows)")
        bad = np.nonzero(~((c >= lo[m]) & (c <= hi[m])))[0]
        if len(bad):
            out.append(f"counts: motor_{m} row {int(bad[0])}: {c[bad[0]]:g} outside [{lo[m]:g}, {hi[m]:g}]")
    return out


def outside_count_range(robot: RobotSpec, counts: np.ndarray) -> bool:
    """Whether some count lies outside the range the shape limits can need (or is not a
    number): such a row commands no shape the robot can take, so nothing is integrated for it."""
    lo, hi = count_limits(robot)
    return not bool(np.all((counts >= lo) & (counts <= hi)))


def shape_problems(robot: RobotSpec, t: np.ndarray, Q: np.ndarray, length_tol: float, bend_tol: float
                   ) -> list[str]:
    """Section lengths outside [min, max] (by more than ``length_tol`` m) and bends above the
    limit (by more than ``bend_tol`` rad), first checked configuration of each."""
    out = []
    for j, sec in enumerate(robot.sections):
        s, bend = Q[:, 3 * j], np.hypot(Q[:, 3 * j + 1], Q[:, 3 * j + 2])
        bad = np.nonzero(~((s >= sec.length_min - length_tol) & (s <= sec.length_max + length_tol)))[0]
        if len(bad):
            k = int(bad[0])
            out.append(f"length: {sec.name} {s[k] * 1e3:.4f} mm at t = {t[k]:.3f} s outside "
                       f"[{sec.length_min * 1e3:g}, {sec.length_max * 1e3:g}] mm")
        bad = np.nonzero(~(bend <= sec.bend_max + bend_tol))[0]
        if len(bad):
            k = int(bad[0])
            out.append(f"bend: {sec.name} {np.rad2deg(bend[k]):.3f} deg at t = {t[k]:.3f} s above "
                       f"{np.rad2deg(sec.bend_max):g} deg")
    return out


def margins(robot: RobotSpec, Q: np.ndarray) -> tuple[float, float]:
    """Smallest distance (m) of an extensible section's length from its limits, and smallest
    bend margin (rad) of any section, over shapes Q."""
    length, bend = np.inf, np.inf
    for j, sec in enumerate(robot.sections):
        s = Q[:, 3 * j]
        if sec.extensible and len(s):
            length = min(length, float(np.min(np.minimum(s - sec.length_min, sec.length_max - s))))
        if len(s):
            bend = min(bend, float(np.min(sec.bend_max - np.hypot(Q[:, 3 * j + 1], Q[:, 3 * j + 2]))))
    return length, bend
