"""The heuristic method: the paper's staircase replayed at the motors' rate, then (attach) the
engage motion once a prickle meets the target feature. SI inside (m, s).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from planner.core.acceptance import finish
from planner.core.attachment import attachment_record
from planner.core.contacts import ContactEvent, detect_contacts, first_contact
from planner.core.cycles import add_sweep_metrics
from planner.core.engage import append_engage
from planner.core.evaluation import AllowedContacts, limit_violations, prickle_capsules
from planner.core.plan_types import Context, PlanRequest, PlanResult
from planner.core.targets import choose_feature
from planner.heuristic.cycles import cycle_bounds
from planner.heuristic.replay import replay_rows
from planner.heuristic.sequence import HeuristicOptions, heuristic_rows
from tendril_model.compiled import TOTAL_COMPILE_S


@dataclass
class HeuristicTrajectory:
    """The paper's sequence as the motors run it, stopped before it leaves the robot's limits.

    ``rows_mm`` (n, 9): the whole sequence (pay-out per motor, mm, as in the paper), from
    the zero reference (a non-extensible variant's preload row follows it);
    ``rows_used``: how many of them the trajectory runs; ``t`` (K,) s and ``payout_m``
    (K, 9) m: the replayed knots; ``row_knots``: the knot at which each used row is reached;
    ``stop``: why the sequence was stopped early (None when it ran to its end).
    """

    rows_mm: np.ndarray
    rows_used: int
    t: np.ndarray
    payout_m: np.ndarray
    row_knots: np.ndarray
    stop: str | None


def heuristic_trajectory(ctx: Context, opt: HeuristicOptions, dt: float) -> HeuristicTrajectory:
    """Replay the sequence at the motors' rate and stop it at the last row before any knot's
    actual shape would leave the robot's limits: the shape the knot's rounded counts command
    through the coupling (not one section's own pay-out), as the schedule will carry it."""
    rows = heuristic_rows(ctx.model, opt)
    if np.any(rows[0] != 0.0):  # the robot starts at the zero reference, then moves to the preload
        rows = np.vstack([np.zeros(9), rows])
    traj = replay_rows(ctx.act, rows, dt)
    counts = ctx.act.counts_from_lengths(ctx.act.lengths_from_payout(traj.payout_m))
    Q = ctx.model.evaluate_fast(ctx.model.q_from_lengths, ctx.act.lengths_from_counts(counts))[0]
    bad = limit_violations(ctx.model, Q)
    if not bad:
        return HeuristicTrajectory(rows, len(rows), traj.t, traj.payout_m, traj.row_knots, None)
    k, words = bad[0]
    used = max(1, int(np.searchsorted(traj.row_knots, k)))  # rows fully reached before knot k
    kept = replay_rows(ctx.act, rows[:used], dt)
    stop = (f"heuristic stopped after row {used - 1} of {len(rows) - 1}: the next row would break a limit, {words}, "
            f"at t = {traj.t[k]:.1f} s")
    return HeuristicTrajectory(rows, used, kept.t, kept.payout_m, kept.row_knots, stop)


def _heuristic_trajectory(ctx: Context, req: PlanRequest) -> tuple[np.ndarray, np.ndarray, dict]:
    opt = req.heuristic or HeuristicOptions()
    ht = heuristic_trajectory(ctx, opt, req.dt)
    info: dict[str, Any] = {"rows_mm": ht.rows_mm.tolist(), "rows_used": ht.rows_used,
                            "row_knots": ht.row_knots.tolist(), "stopped": ht.stop,
                            "cycle_bounds_s": cycle_bounds(ht, opt, len(heuristic_rows(ctx.model, opt)))}
    return ht.t, ht.payout_m, info


def plan_heuristic(ctx: Context, req: PlanRequest) -> PlanResult:
    t0, c0 = time.perf_counter(), TOTAL_COMPILE_S[0]  # solve_time_s leaves the one-off C builds out
    t, payout, info = _heuristic_trajectory(ctx, req)
    lengths = ctx.act.lengths_from_payout(payout)
    Q = ctx.model.evaluate_fast(ctx.model.q_from_lengths, lengths)[0]
    allowed = AllowedContacts()
    attachment = None
    contacts: list[ContactEvent] = []
    status, message = "ok", info["stopped"] or ""
    feature = choose_feature(ctx, req) if req.task == "attach" else None
    P, D = ctx.rw.prickles(Q)
    features = [feature] if feature is not None else ctx.features
    contacts = detect_contacts(t, P, D, features, ctx.model.prickle_names, ctx.model.robot.prickles.capture_distance_m)
    first = first_contact(contacts)
    if req.task == "attach":
        if first is None:
            capture_mm = ctx.model.robot.prickles.capture_distance_m * 1e3
            reason = f"no prickle came within {capture_mm:g} mm of feature {feature.id} while circumnutating"
            status, message = "infeasible", "; ".join(m for m in (reason, message) if m)
        else:
            k = first.knot
            eng = append_engage(ctx, req, t[:k + 1], Q[:k + 1], req.dt, feature)
            t, Q = eng.t, eng.Q
            lengths = ctx.model.evaluate_fast(ctx.model.tendon_lengths, Q)[0]
            allowed = AllowedContacts([(c, feature.id) for c in prickle_capsules(ctx.rw)], start=k)
            attachment = attachment_record(ctx, feature, eng)
            attachment["first_contact_prickle"] = first.prickle
            contacts = [e for e in contacts if e.knot <= k]
    circ_end = float(t[first.knot]) if req.task == "attach" and first is not None else float(t[-1])
    result = finish(ctx, req, t, Q, lengths, status, message, attachment, contacts, allowed,
                    time.perf_counter() - t0 - (TOTAL_COMPILE_S[0] - c0), extra=info)
    add_sweep_metrics(result.metrics, result.t, result.tip, ctx.rw.entry_direction, info["cycle_bounds_s"], circ_end)
    return result


def heuristic_seed(ctx: Context, req: PlanRequest) -> tuple[np.ndarray, np.ndarray]:
    """The paper's sequence replayed in its own time: (t (K,) s, Q (K, 9)), a seed for other methods."""
    t, payout, _ = _heuristic_trajectory(ctx, req)
    Q = ctx.model.evaluate_fast(ctx.model.q_from_lengths, ctx.act.lengths_from_payout(payout))[0]
    return t, Q
