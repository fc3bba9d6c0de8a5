"""The planning pipeline: scene + robot + task + method -> a PlanResult.

Methods plug in through :func:`plan`; every method's trajectory is measured the same way
(:mod:`planner.evaluation`, :mod:`planner.metrics`) and discretised by the same schedule
writer. SI inside (m, rad, s); plan.json converts to the units its keys name.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from planner.contacts import ContactEvent, detect_contacts, first_contact
from planner.errors import PlanInputError, ScheduleRejected
from planner.evaluation import (
    AllowedContacts,
    Clearance,
    clearance,
    max_point_motion,
    prickle_capsules,
    within_limits,
)
from planner.heuristic import SECTION_INDEX, HeuristicOptions, heuristic_rows
from planner.metrics import compute_metrics
from planner.replay import replay_rows
from planner.robot_world import RobotInWorld
from planner.schedule import Schedule, discretise, violations
from tendril_model import Actuation, RobotDescription, TendrilModel

TASKS = ("circumnutate", "attach")
METHODS = ("optimal", "heuristic")
FINE_FACTOR = 4


@dataclass
class PlanRequest:
    """What to plan. ``options`` holds method options (see the method's options class)."""

    scene: Any
    robot: RobotDescription
    task: str
    method: str
    seed: int = 0
    dt: float = 0.1
    feature: str | None = None
    heuristic: HeuristicOptions = field(default_factory=HeuristicOptions)
    optimal: Any = None
    engage_mm: float = 10.0
    progress: Callable[[str], None] | None = None


@dataclass
class PlanResult:
    """A planned trajectory and its evaluation. Q is (K, 9) SI; lengths (K, 9) m."""

    request: PlanRequest
    t: np.ndarray
    Q: np.ndarray
    status: str
    message: str
    rw: RobotInWorld
    lengths: np.ndarray
    tip: np.ndarray
    backbone: np.ndarray
    clearance: Clearance
    metrics: dict
    attachment: dict | None
    contacts: list[ContactEvent]
    schedule: Schedule | None
    allowed: AllowedContacts
    reference_tip: np.ndarray | None = None
    extra: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.status == "ok"


class Context:
    """Model, actuation, robot-in-world and collision world for one request."""

    def __init__(self, request: PlanRequest) -> None:
        from scenes.collision import CollisionWorld

        self.model = TendrilModel(request.robot)
        self.act = Actuation(self.model)
        pose = request.scene.base_pose
        self.rw = RobotInWorld.from_pose(self.model, pose.position_m, pose.quaternion_xyzw)
        self.world = CollisionWorld(request.scene)
        self.features = request.scene.attachable_features()


def validate_request(req: PlanRequest) -> None:
    if req.task not in TASKS:
        raise PlanInputError(f"--task: expected one of {', '.join(TASKS)}, got {req.task!r}")
    if req.method not in METHODS:
        raise PlanInputError(f"--method: expected one of {', '.join(METHODS)}, got {req.method!r}")
    if req.dt <= 0:
        raise PlanInputError(f"--dt: expected a positive time step in s, got {req.dt}")
    if req.feature is not None and req.task != "attach":
        raise PlanInputError("--feature: only meaningful with --task attach")


class NoFeature(RuntimeError):
    """The attach task has no attachable feature to go for (exit 1: job ran, no result)."""


def choose_feature(ctx: Context, req: PlanRequest):
    """The named feature, or the nearest one along the entry direction ahead of the base."""
    if not ctx.features:
        raise NoFeature(f"{req.scene.source}: the scene has no attachable feature (bar, pipe, handrail) "
                        "for --task attach")
    if req.feature is not None:
        for f in ctx.features:
            if f.id == req.feature:
                return f
        raise PlanInputError(f"--feature: no attachable feature {req.feature!r} in {req.scene.source}; "
                             f"expected one of {', '.join(f.id for f in ctx.features)}")
    reachable = [f for f in ctx.features if reach_depth(ctx, f) is not None]
    if not reachable:
        raise NoFeature(f"{req.scene.source}: no attachable feature is reachable by growth from the base pose "
                        f"(features: {', '.join(f.id for f in ctx.features)}); pass --feature ID or --base-pose")
    return min(reachable, key=lambda f: reach_depth(ctx, f))


REACH_LATERAL_FRACTION = 0.75


def reach_depth(ctx: Context, feature) -> float | None:
    """Depth along the entry direction at which the feature crosses the robot's reach, or
    None when it does not: some point of its centre line must lie between the shortest and
    longest robot length along the entry axis, within ``REACH_LATERAL_FRACTION`` of the tip's
    longest length off the axis (what a tip bend with a gently bent middle covers; bars far
    off the axis need S-shaped robots that are rarely collision-free in a rack)."""
    secs = ctx.model.robot.sections
    L_min = sum(s.length_min_m for s in secs)
    L_max = sum(s.length_max_m for s in secs)
    lateral_max = REACH_LATERAL_FRACTION * secs[2].length_max_m
    base, ez = ctx.rw.position, ctx.rw.entry_direction
    u = np.linspace(0.0, 1.0, 201)[:, None]
    pts = feature.p0 + u * (feature.p1 - feature.p0)
    depth = (pts - base) @ ez
    lateral = np.linalg.norm((pts - base) - depth[:, None] * ez, axis=1)
    ok = (depth >= L_min * 0.9) & (depth <= L_max) & (lateral <= lateral_max)
    return float(depth[ok].min()) if ok.any() else None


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


def _heuristic_trajectory(ctx: Context, req: PlanRequest) -> tuple[np.ndarray, np.ndarray, dict]:
    opt = req.heuristic
    rows = heuristic_rows(ctx.model, opt)
    traj = replay_rows(ctx.act, rows, req.dt)
    info: dict[str, Any] = {"rows_mm": rows.tolist(), "row_knots": traj.row_knots.tolist()}
    return traj.t, traj.payout_m, info


def _engage_rows(ctx: Context, payout_mm: np.ndarray, engage_mm: float) -> np.ndarray:
    """Rows that shorten the prickle section: its three tendons by ``engage_mm`` at one rate.

    For the opposed design (B) the middle extends by the same amount while the tip
    compresses (the grasping motion of model.md section 1).
    """
    pk = ctx.model.robot.prickles
    goal = payout_mm.copy()
    if pk.design == "ring":
        j = SECTION_INDEX[pk.section]
        goal[list(ctx.model.robot.sections[j].motors)] -= engage_mm
    else:
        goal[list(ctx.model.robot.sections[2].motors)] -= engage_mm
        goal[list(ctx.model.robot.sections[1].motors)] += engage_mm
    return np.vstack([payout_mm, goal])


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
            t, payout = t[:k + 1], payout[:k + 1]
            engage = _engage_rows(ctx, payout[-1] * 1e3, req.engage_mm)
            tr = replay_rows(ctx.act, engage, req.dt)
            t = np.concatenate([t, t[-1] + tr.t[1:]])
            payout = np.vstack([payout, tr.payout_m[1:]])
            lengths = ctx.act.lengths_from_payout(payout)
            Q = ctx.model.evaluate_fast(ctx.model.q_from_lengths, lengths)[0]
            allowed = AllowedContacts([(c, feature.id) for c in prickle_capsules(ctx.rw)], start=k)
            from planner.contacts import point_segment_closest

            hook_idx = ctx.model.prickle_names.index(first.prickle)
            P, _ = ctx.rw.prickles(Q[k])
            point = point_segment_closest(P[0, hook_idx], feature.p0, feature.p1)
            attachment = {"feature": feature.id, "point_m": point.tolist(), "prickle": first.prickle,
                          "engage_knot": int(k)}
            contacts = [e for e in contacts if e.knot <= k]
    return finish(ctx, req, t, Q, lengths, status, message, attachment, contacts, allowed,
                  time.perf_counter() - t0, extra=info)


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


def plan(req: PlanRequest) -> PlanResult:
    """Run the requested method. Raises PlanInputError for bad requests, NoFeature when the
    attach task has nothing to attach to."""
    validate_request(req)
    ctx = Context(req)
    if req.method == "heuristic":
        return plan_heuristic(ctx, req)
    from planner.optimal import plan_optimal

    return plan_optimal(ctx, req)


__all__ = ["PlanRequest", "PlanResult", "plan", "NoFeature", "ScheduleRejected", "fine_check", "finish"]
