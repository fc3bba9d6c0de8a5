"""The one engage (and, for the opposed design, release) motion after a plan reaches its
feature: pure section-length changes in configuration space at the motors' rate, so the
coupling is compensated by construction (distal tendons follow). Units: m, s.
"""

from __future__ import annotations

import numpy as np

from planner.core.plan_types import Context, PlanRequest
from tendril_model import SECTION_INDEX


def append_engage(ctx: Context, req: PlanRequest, t: np.ndarray, Q: np.ndarray, dt: float
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Engage (and for the opposed design, release) as pure length changes at the motors' rate.

    Ring: the prickle section shortens by ``engage_mm`` (equal change on its three tendons,
    so its bend is kept). Opposed: the middle extends while the tip compresses by the same
    amount (grasp), then the reverse (release). Distal tendons follow (compensated).
    """
    model = ctx.model
    pk = model.robot.prickles
    d = req.engage_mm * 1e-3
    moves: list[np.ndarray] = []
    if pk.design == "ring":
        j = SECTION_INDEX[pk.section]
        step = np.zeros(9)
        step[3 * j] = -d
        moves.append(step)
    else:
        grasp = np.zeros(9)
        grasp[3] = d
        grasp[6] = -d
        moves += [grasp, -grasp]
    v = min(ctx.act.rate_limit / np.abs(ctx.act.counts_per_m)) * 0.8
    q = Q[-1].copy()
    t_list, q_list = [t], [Q]
    t_last = t[-1]
    for mv in moves:
        goal = np.clip(q + mv, model.q_lower, model.q_upper)
        n = max(1, int(np.ceil(np.abs(goal - q).max() / (v * dt))))
        w = np.arange(1, n + 1)[:, None] / n
        seg = q[None, :] + w * (goal - q)[None, :]
        t_list.append(t_last + dt * np.arange(1, n + 1))
        q_list.append(seg)
        t_last = t_list[-1][-1]
        q = goal
    return np.concatenate(t_list), np.vstack(q_list)
