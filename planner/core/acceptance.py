"""Evaluation and acceptance of a planned trajectory: limits, clearance at 4x the knot
resolution (the check ``tendril verify`` repeats from the schedule), the schedule's limits,
metrics, and the assembled PlanResult. SI inside (m, rad, s).
"""

from __future__ import annotations

import numpy as np

from planner.core.contacts import ContactEvent, first_contact
from planner.core.evaluation import AllowedContacts, Clearance, clearance, max_point_motion, within_limits
from planner.core.metrics import compute_metrics
from planner.core.plan_types import Context, PlanRequest, PlanResult
from planner.core.schedule import discretise, violations

FINE_FACTOR = 4
MAX_FINE_CONFIGURATIONS = 200_000


class Unverifiable(RuntimeError):
    """The motion between rows is too large to check densely (more than the cap)."""


def _fine_times(t: np.ndarray, motion: np.ndarray, r_min: float, factor: int) -> np.ndarray:
    """Subdivide each interval ``factor`` times, and more where the robot moves more than
    ``r_min`` per check (each interval by its own motion)."""
    per = np.maximum(factor, np.ceil(motion / r_min).astype(int) * factor)
    if per.sum() > MAX_FINE_CONFIGURATIONS:
        raise Unverifiable(f"the motion between rows needs {int(per.sum())} checked configurations "
                           f"(cap {MAX_FINE_CONFIGURATIONS})")
    parts = [t[i] + (t[i + 1] - t[i]) * np.arange(n) / n for i, n in enumerate(per)]
    return np.append(np.concatenate(parts), t[-1]) if parts else t.copy()


def fine_check(ctx: Context, t: np.ndarray, lengths: np.ndarray, allowed: AllowedContacts,
               factor: int = FINE_FACTOR) -> tuple[np.ndarray, np.ndarray, Clearance]:
    """Clearance at ``factor`` x the plan's resolution, motors interpolated linearly between
    knots as the hardware does; an interval where a backbone point moves more than the
    smallest capsule radius between checks is subdivided further, on its own. Returns
    (t_fine, Q_fine, clearance). Raises Unverifiable above MAX_FINE_CONFIGURATIONS."""
    r_min = min(s.outer_radius_m for s in ctx.model.robot.sections)
    if len(t) > 1:
        Q = ctx.model.evaluate_fast(ctx.model.q_from_lengths, lengths)[0]
        # bound the motion of a sub-interval by the knot-to-knot motion (near-linear map)
        motion = max_point_motion(ctx.rw, Q)
        tf = _fine_times(t, motion, r_min, factor)
    else:
        tf = t.copy()
    Lf = np.column_stack([np.interp(tf, t, lengths[:, i]) for i in range(lengths.shape[1])])
    Qf = ctx.model.evaluate_fast(ctx.model.q_from_lengths, Lf)[0]
    fine_allowed = AllowedContacts(allowed.pairs, int(np.searchsorted(tf, t[allowed.start]))
                                   if allowed.pairs else 0)
    return tf, Qf, clearance(ctx.rw, ctx.world, Qf, fine_allowed)


def finish(ctx: Context, req: PlanRequest, t: np.ndarray, Q: np.ndarray, lengths: np.ndarray, status: str,
           message: str, attachment: dict | None, contacts: list[ContactEvent], allowed: AllowedContacts,
           solve_time: float, reference_tip: np.ndarray | None = None, extra: dict | None = None) -> PlanResult:
    """Evaluate a trajectory (limits, clearance at 4x, schedule) and assemble the result."""
    extra = dict(extra or {})
    tip = ctx.rw.tip(Q)
    backbone = ctx.rw.backbone(Q)
    clear = clearance(ctx.rw, ctx.world, Q, allowed)
    problems: list[str] = []
    lim = within_limits(ctx.model, Q)
    if lim:
        problems.append("limit: " + lim[0])
    try:
        tf, _Qf, fine = fine_check(ctx, t, lengths, allowed)
    except Unverifiable as exc:
        tf, fine = t, clear
        problems.append(f"unverifiable: {exc}")
    extra["fine_check"] = {"knots": int(len(tf)), "min_clearance_m": float(fine.distance.min())}
    if fine.distance.min() <= 0.0:
        k = fine.worst()
        problems.append(f"collision: penetrates {fine.object_id[k]} by {-fine.distance[k] * 1e3:.1f} mm "
                        f"at t = {tf[k]:.2f} s")
    sched = discretise(ctx.act, t, lengths)
    v = violations(ctx.act, sched)
    if v:
        problems.append("schedule: " + v[0])
    if problems and status == "ok":
        status = "infeasible"
        message = "; ".join(problems)
    elif problems:
        message = "; ".join([message, *problems]) if message else "; ".join(problems)
    attached = attachment is not None and status == "ok"
    first = first_contact(contacts)
    metrics = compute_metrics(t, tip, lengths, clear.distance, ctx.rw.entry_direction, attached,
                              None if first is None else first.t_s, solve_time)
    metrics["collision_free"] = bool(metrics["collision_free"] and fine.distance.min() > 0.0)
    return PlanResult(request=req, t=t, Q=Q, status=status, message=message, rw=ctx.rw, lengths=lengths,
                      tip=tip, backbone=backbone, clearance=clear, metrics=metrics, attachment=attachment,
                      contacts=contacts, schedule=sched if status == "ok" else None, allowed=allowed,
                      reference_tip=reference_tip, extra=extra)


