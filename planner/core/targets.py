"""Which attachable feature an attach plan goes for, and whether growth can reach it.
Units: m; world frame.
"""

from __future__ import annotations

import numpy as np

from planner.core.errors import PlanInputError
from planner.core.plan_types import Context, NoFeature, PlanRequest
from scenes.features import explain_feature


def check_feature(scene, feature_id: str | None):
    """The attachable feature ``feature_id`` of ``scene`` (None when no id is given). Raises
    NoFeature when the scene has no attachable feature, PlanInputError for an id that is not
    one of them; both say why (the object's shape or diameter against the hookable range)."""
    features = scene.attachable_features()
    if not features:
        why = explain_feature(scene, feature_id) if feature_id is not None else explain_feature(scene)
        named = f" for --feature {feature_id}" if feature_id is not None else ""
        raise NoFeature(f"{scene.source}: the scene has no attachable feature (bar, pipe, handrail){named}: {why}")
    if feature_id is None:
        return None
    for f in features:
        if f.id == feature_id:
            return f
    raise PlanInputError(f"--feature: no attachable feature {feature_id!r} in {scene.source} "
                         f"({explain_feature(scene, feature_id)}); expected one of {', '.join(f.id for f in features)}")


def choose_feature(ctx: Context, req: PlanRequest):
    """The named feature, or the nearest one along the entry direction ahead of the base."""
    named = check_feature(req.scene, req.feature)
    if named is not None:
        return named
    reachable = [f for f in ctx.features if reach_depth(ctx, f) is not None]
    if not reachable:
        raise NoFeature(unreachable_message(ctx, req))
    return min(reachable, key=lambda f: reach_depth(ctx, f))


def unreachable_message(ctx: Context, req: PlanRequest) -> str:
    """Why no feature is reachable from this base pose, with the window a feature must lie in
    and what to change (m)."""
    secs = ctx.model.robot.sections
    lo, hi = 0.9 * sum(s.length_min_m for s in secs), sum(s.length_max_m for s in secs)
    lateral_max = REACH_LATERAL_FRACTION * secs[2].length_max_m
    base, ez = ctx.rw.position, ctx.rw.entry_direction
    where = []
    for f in ctx.features:
        mid = 0.5 * (f.p0 + f.p1) - base
        depth = float(mid @ ez)
        where.append(f"{f.id} {depth:.2f} m ahead, {float(np.linalg.norm(mid - depth * ez)):.2f} m off the axis")
    return (f"{req.scene.source}: no attachable feature is reachable by growth from the base pose at "
            f"{','.join(f'{x:.3f}' for x in base)} m, entry direction {','.join(f'{x:.2f}' for x in ez)} "
            f"(a feature must cross {lo:.2f}-{hi:.2f} m ahead along the entry axis, within {lateral_max:.3f} m of "
            f"it; {'; '.join(where)}): move the base with --base-pose x,y,z,qx,qy,qz,qw (the quaternion turns the "
            f"entry axis), or let --base-pose auto place it")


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


