"""The heuristic method: the paper's staircase replayed at the motors' rate, then (attach) the
engage motion once a prickle meets the target feature. SI inside (m, s).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from planner.core.acceptance import finish
from planner.core.contacts import ContactEvent, detect_contacts, first_contact, point_segment_closest
from planner.core.engage import append_engage
from planner.core.evaluation import AllowedContacts, prickle_capsules
from planner.core.plan_types import Context, PlanRequest, PlanResult
from planner.core.targets import choose_feature
from planner.heuristic.replay import replay_rows
from planner.heuristic.sequence import HeuristicOptions, heuristic_rows


def _heuristic_trajectory(ctx: Context, req: PlanRequest) -> tuple[np.ndarray, np.ndarray, dict]:
    opt = req.heuristic or HeuristicOptions()
    rows = heuristic_rows(ctx.model, opt)
    traj = replay_rows(ctx.act, rows, req.dt)
    info: dict[str, Any] = {"rows_mm": rows.tolist(), "row_knots": traj.row_knots.tolist()}
    return traj.t, traj.payout_m, info


def plan_heuristic(ctx: Context, req: PlanRequest) -> PlanResult:
    t0 = time.perf_counter()
    t, payout, info = _heuristic_trajectory(ctx, req)
    lengths = ctx.act.lengths_from_payout(payout)
    Q = ctx.model.evaluate_fast(ctx.model.q_from_lengths, lengths)[0]
    allowed = AllowedContacts()
    attachment = None
    contacts: list[ContactEvent] = []
    status, message = "ok", ""
    feature = choose_feature(ctx, req) if req.task == "attach" else None
    P, D = ctx.rw.prickles(Q)
    features = [feature] if feature is not None else ctx.features
    contacts = detect_contacts(t, P, D, features, ctx.model.prickle_names, ctx.model.robot.prickles.capture_distance_m)
    first = first_contact(contacts)
    if req.task == "attach":
        if first is None:
            capture_mm = ctx.model.robot.prickles.capture_distance_m * 1e3
            status, message = "infeasible", (f"no prickle came within {capture_mm:g} mm of feature {feature.id} "
                                             "while circumnutating")
        else:
            k = first.knot
            t, Q = append_engage(ctx, req, t[:k + 1], Q[:k + 1], req.dt)
            lengths = ctx.model.evaluate_fast(ctx.model.tendon_lengths, Q)[0]
            allowed = AllowedContacts([(c, feature.id) for c in prickle_capsules(ctx.rw)], start=k)
            hook_idx = ctx.model.prickle_names.index(first.prickle)
            P, _ = ctx.rw.prickles(Q[k])
            point = point_segment_closest(P[0, hook_idx], feature.p0, feature.p1)
            attachment = {"feature": feature.id, "point_m": point.tolist(), "prickle": first.prickle,
                          "engage_knot": int(k)}
            contacts = [e for e in contacts if e.knot <= k]
    return finish(ctx, req, t, Q, lengths, status, message, attachment, contacts, allowed,
                  time.perf_counter() - t0, extra=info)




def heuristic_seed(ctx: Context, req: PlanRequest) -> tuple[np.ndarray, np.ndarray]:
    """The paper's sequence replayed in its own time: (t (K,) s, Q (K, 9)), a seed for other methods."""
    t, payout, _ = _heuristic_trajectory(ctx, req)
    Q = ctx.model.evaluate_fast(ctx.model.q_from_lengths, ctx.act.lengths_from_payout(payout))[0]
    return t, Q
