"""The one engage motion (and, on request, the release) after a plan reaches its feature.

Attaching and detaching both change the length of the prickle-carrying section (the paper):
ring design (A): the prickle section shortens, pulling the proximally facing hooks onto the
bar; opposed design (B): the middle extends while the tip compresses by the same amount, so
the two hook sets close on the bar between them. Both are pure section-length changes in
configuration space, so the coupling is compensated by construction (distal tendons follow),
run at 0.8 x the slowest motor's speed limit. The stroke (at most ``engage_mm``) ends where
the hooks hold the bar best: the position closest to the bar surface at which some hook
still holds it (within the capture distance, facing it), or where one seats on it (within
``SEAT_DISTANCE_M``). A kinematic plan cannot push a hook through, or drag it past, the bar
it holds; the hardware's further pull only tensions the hooks. The release reverses the
stroke and goes on (at most ``engage_mm`` further) until no hook holds the bar, with
``RELEASE_CLEARANCE_M`` beyond the capture distance. Units: m, s; world frame for features.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.core.contacts import FACING_ANGLE_DEG, holds, hook_feature_distances
from planner.core.plan_types import Context, PlanRequest
from tendril_model import SECTION_INDEX

SEAT_DISTANCE_M = 0.0005  # a hook tip this close to the bar surface sits on it [ASSUMED]
# The stroke aims this far inside the facing cone, so that rounding to counts (a few
# hundredths of a degree) cannot turn a holding hook into one that does not.
HOLD_FACING_MARGIN_DEG = 2.0
STROKE_SAMPLES = 201      # stroke positions tried between 0 and engage_mm
ENGAGE_SPEED_FRACTION = 0.8
RELEASE_CLEARANCE_M = 0.001  # a released hook ends at least this far beyond the capture distance


@dataclass
class EngagedTrajectory:
    """The trajectory with the engage (and release) appended: times (K,) s, shapes (K, 9);
    the knots where the engage starts and ends, and where the release ends (None without)."""

    t: np.ndarray
    Q: np.ndarray
    engage_start: int
    engage_end: int
    release_end: int | None
    stroke_m: float


def engaging_hooks(model) -> np.ndarray:
    """Indices of the hooks the engage stroke drives onto a bar: every hook of the ring
    design; for the opposed design the middle set, which the stroke carries distally onto
    a bar between it and the tip set."""
    names = model.prickle_names
    if model.robot.prickles.design == "ring":
        return np.arange(len(names))
    return np.array([h for h, n in enumerate(names) if n.startswith("middle_set")])


def engage_direction(ctx: Context) -> np.ndarray:
    """Unit change of the shape (9,) per metre of stroke for the robot's prickle design."""
    pk = ctx.model.robot.prickles
    step = np.zeros(9)
    if pk.design == "ring":
        step[3 * SECTION_INDEX[pk.section]] = -1.0
    else:
        step[3 * SECTION_INDEX["middle"]] = 1.0
        step[3 * SECTION_INDEX["tip"]] = -1.0
    return step


def seated_stroke(ctx: Context, q: np.ndarray, feature, engage_m: float) -> float:
    """The stroke (m, in [0, engage_m]) along the engage direction from ``q`` at which the
    engaging hooks hold ``feature`` best: the first seat (a holding hook within
    SEAT_DISTANCE_M), else the holding position closest to the surface; ``engage_m`` when
    no position holds."""
    lim = ctx.act.planning_limits
    e = np.linspace(0.0, engage_m, STROKE_SAMPLES)
    Qs = np.clip(q[None, :] + e[:, None] * engage_direction(ctx)[None, :], lim.q_lower, lim.q_upper)
    P, D = ctx.rw.prickles(Qs)
    hooks = engaging_hooks(ctx.model)
    surface, cos_f = hook_feature_distances(P[:, hooks], D[:, hooks], feature)
    held = holds(surface, cos_f, ctx.model.robot.prickles.capture_distance_m,
                 FACING_ANGLE_DEG - HOLD_FACING_MARGIN_DEG)
    if not held.any():
        return float(engage_m)
    best = np.where(held, surface, np.inf).min(axis=1)  # (S,) closest holding hook per stroke
    seated = np.flatnonzero(best <= SEAT_DISTANCE_M)
    return float(e[seated[0]] if len(seated) else e[int(np.argmin(best))])


def release_stroke(ctx: Context, q: np.ndarray, feature, limit_m: float) -> float:
    """How far (m, at most ``limit_m``) to go on against the engage direction from ``q`` (the
    configuration where the engage began) until no hook holds ``feature`` any more, with
    RELEASE_CLEARANCE_M to spare; ``limit_m`` when that is not reached."""
    lim = ctx.act.planning_limits
    e = np.linspace(0.0, limit_m, STROKE_SAMPLES)
    Qs = np.clip(q[None, :] - e[:, None] * engage_direction(ctx)[None, :], lim.q_lower, lim.q_upper)
    P, D = ctx.rw.prickles(Qs)
    surface, cos_f = hook_feature_distances(P, D, feature)
    near = holds(surface, cos_f, ctx.model.robot.prickles.capture_distance_m + RELEASE_CLEARANCE_M)
    free = np.flatnonzero(~near.any(axis=1))
    return float(e[free[0]] if len(free) else limit_m)


def _ramp(ctx: Context, q: np.ndarray, goal: np.ndarray, t0: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Knots after ``t0`` moving linearly from q to goal at the engage speed."""
    v = min(ctx.act.rate_limit / np.abs(ctx.act.counts_per_m)) * ENGAGE_SPEED_FRACTION
    n = max(1, int(np.ceil(np.abs(goal - q).max() / (v * dt))))
    w = np.arange(1, n + 1)[:, None] / n
    return t0 + dt * np.arange(1, n + 1), q[None, :] + w * (goal - q)[None, :]


def append_engage(ctx: Context, req: PlanRequest, t: np.ndarray, Q: np.ndarray, dt: float, feature
                  ) -> EngagedTrajectory:
    """Append the engage stroke (seated on ``feature``, at most ``req.engage_mm``) and, with
    ``req.release``, its reverse."""
    lim = ctx.act.planning_limits
    q = Q[-1].copy()
    stroke = seated_stroke(ctx, q, feature, req.engage_mm * 1e-3)
    goal = np.clip(q + stroke * engage_direction(ctx), lim.q_lower, lim.q_upper)
    t_e, Q_e = _ramp(ctx, q, goal, float(t[-1]), dt)
    ts, Qs = [t, t_e], [Q, Q_e]
    release_end = None
    if req.release:
        away = release_stroke(ctx, q, feature, req.engage_mm * 1e-3)
        free = np.clip(q - away * engage_direction(ctx), lim.q_lower, lim.q_upper)
        t_r, Q_r = _ramp(ctx, goal, free, float(t_e[-1]), dt)
        ts.append(t_r)
        Qs.append(Q_r)
        release_end = len(t) + len(t_e) + len(t_r) - 1
    return EngagedTrajectory(np.concatenate(ts), np.vstack(Qs), len(t) - 1, len(t) + len(t_e) - 1, release_end,
                             stroke)
