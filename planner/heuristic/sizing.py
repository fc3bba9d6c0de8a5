"""The size of the paper's sweep: per-cycle measures of the replayed sequence, and the step
that gives it a chosen sweep radius (``--match optimal``, docs/metrics.md "Matched size").

The sequence is open-loop (the motors run the rows whatever the scene), so its sweep is a
property of the robot and the options alone: it is measured here in the robot base frame
(entry direction +z), without a scene. SI inside; steps in mm as the paper gives them.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from planner.core.cycles import sweep_metrics
from planner.heuristic.cycles import cycle_bounds
from planner.heuristic.method import heuristic_trajectory
from planner.heuristic.sequence import HeuristicOptions, heuristic_rows
from tendril_model import Actuation, TendrilModel

#: The step search: a geometric grid of this many steps between these bounds (mm), then bisection.
STEP_GRID_MM = (0.05, 40.0)
STEP_GRID_POINTS = 48
BISECTIONS = 40
Z_AXIS = np.array([0.0, 0.0, 1.0])


@dataclass
class _RobotOnly:
    """What :func:`heuristic_trajectory` reads of a plan context: the model and its actuation."""

    model: TendrilModel
    act: Actuation


def heuristic_sweep(model: TendrilModel, act: Actuation, opt: HeuristicOptions, dt: float) -> dict:
    """Per-cycle sweep radius, area and growth (planner.core.cycles) of the sequence as the
    motors replay it at time step ``dt`` s, in the robot base frame."""
    ht = heuristic_trajectory(_RobotOnly(model, act), opt, dt)  # type: ignore[arg-type]
    Q = model.evaluate_fast(model.q_from_lengths, act.lengths_from_payout(ht.payout_m))[0]
    tip = model.evaluate_fast(model.tip_pose, Q)[0]
    return sweep_metrics(ht.t, tip, Z_AXIS, cycle_bounds(ht, opt, len(heuristic_rows(model, opt))))


def _radius(model: TendrilModel, act: Actuation, opt: HeuristicOptions, dt: float, step_mm: float) -> float:
    r = heuristic_sweep(model, act, replace(opt, step_mm=step_mm), dt)["sweep_radius_m"]
    return float("nan") if r is None else float(r)


def match_step(model: TendrilModel, act: Actuation, opt: HeuristicOptions, dt: float, target_m: float
               ) -> tuple[HeuristicOptions, dict]:
    """The options with the step (mm) whose last complete cycle sweeps at ``target_m`` (m)
    from the start axis, and a record of the search.

    The sweep radius is measured on a geometric grid of steps (``STEP_GRID_MM``); the first
    grid interval where it crosses the target is bisected. Without a crossing (the robot
    cannot sweep that wide, or that narrow) the grid step closest to the target is taken
    and the record says ``reached: false``."""
    grid = np.geomspace(*STEP_GRID_MM, STEP_GRID_POINTS)
    radii = np.array([_radius(model, act, opt, dt, s) for s in grid])
    err = radii - target_m
    cross = [i for i in range(len(grid) - 1)
             if np.isfinite(err[i]) and np.isfinite(err[i + 1]) and err[i] <= 0.0 <= err[i + 1]]
    if cross:
        lo, hi = grid[cross[0]], grid[cross[0] + 1]
        for _ in range(BISECTIONS):
            mid = float(np.sqrt(lo * hi))
            lo, hi = (mid, hi) if _radius(model, act, opt, dt, mid) < target_m else (lo, mid)
        step, reached = float(np.sqrt(lo * hi)), True
    else:
        finite = np.where(np.isfinite(err), np.abs(err), np.inf)
        step, reached = float(grid[int(np.argmin(finite))]), False
    sized = replace(opt, step_mm=step)
    sweep = heuristic_sweep(model, act, sized, dt)
    record = {"step_mm": {"given": opt.step_mm, "chosen": step}, "target_sweep_radius_m": target_m,
              "sweep_radius_m": sweep["sweep_radius_m"], "cycle_sweep_radius_m": sweep["cycle_sweep_radius_m"],
              "cycles": sweep["cycles"], "reached": reached}
    return sized, record
