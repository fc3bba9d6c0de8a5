"""Replay of command rows as the hardware executes them: a timed trajectory.

Between rows every motor runs towards its own target at its rate limit (less one count
per step, the margin that keeps the rounded schedule inside the limit) and stops there;
the next row is sent when all motors have arrived. Row durations are rounded up to the
plan's time step ``dt`` so that row boundaries fall on knots. Units: pay-out in m
(internally), time in s.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.core.errors import PlanInputError
from tendril_model import Actuation


@dataclass
class TimedTrajectory:
    """Knots of a trajectory: times (K,), motor pay-out (K, 9, m, motor order), and the
    index of the knot at which each command row was reached."""

    t: np.ndarray
    payout_m: np.ndarray
    row_knots: np.ndarray


def replay_speed_m_per_s(act: Actuation, dt: float) -> np.ndarray:
    """Per-motor pay-out speed (m/s): the count-rate limit less one count per step. A step
    that leaves a motor fewer than 2 counts is bad input (PlanInputError, a ValueError):
    planner.options.check_time_steps refuses it before planning where it can."""
    counts_per_step = np.floor(act.rate_limit * dt) - 1.0
    if np.any(counts_per_step <= 0):
        rate = float(np.min(act.rate_limit))
        raise PlanInputError(f"the time step dt = {dt:.4g} s is too short for the motor rate limits: expected at "
                             f"least 2 counts per step at the slowest motor's {rate:g} counts/s, a step of "
                             f"{2 / rate:.4g} s or more (fewer --knots, a longer --period-s, or a longer --dt)")
    return counts_per_step / dt / np.abs(act.counts_per_m)


def replay_rows(act: Actuation, rows_mm: np.ndarray, dt: float, dwell_s: float = 0.0) -> TimedTrajectory:
    """Turn command rows (n, 9, mm) into a timed trajectory sampled every ``dt`` seconds."""
    rows = np.asarray(rows_mm, dtype=float) * 1e-3
    v = replay_speed_m_per_s(act, dt)
    samples = [rows[0]]
    row_knots = [0]
    for i in range(1, len(rows)):
        start, goal = rows[i - 1], rows[i]
        delta = goal - start
        duration = float(np.max(np.abs(delta) / v)) + dwell_s
        n = max(1, int(np.ceil(duration / dt - 1e-9)))
        tau = dt * np.arange(1, n + 1)[:, None]
        moved = np.sign(delta) * np.minimum(v * tau, np.abs(delta))
        samples.extend(start + moved)
        samples[-1] = goal.copy()
        row_knots.append(len(samples) - 1)
    payout = np.array(samples)
    t = dt * np.arange(len(payout))
    return TimedTrajectory(t=t, payout_m=payout, row_knots=np.array(row_knots))
