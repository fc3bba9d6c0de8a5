"""What a plan's attachment is at its end: which prickle set holds which feature, measured on
the final configuration (world frame, m, deg), with the engage and release times (s).

A hook holds a feature when its tip lies within the capture distance of the feature's
surface and faces it within FACING_ANGLE_DEG (the contact test of planner.core.contacts).
"""

from __future__ import annotations

import numpy as np

from planner.core.contacts import holds, hook_feature_distances, point_segment_closest
from planner.core.engage import EngagedTrajectory
from planner.core.plan_types import Context
from planner.core.rounding import round_to_counts
from planner.core.shape_map import lengths_for_shapes


def prickle_set(hook_name: str) -> str:
    """The set a hook belongs to: ``ring_tip_7_hook2`` -> ``ring_tip_7``."""
    return hook_name.rsplit("_hook", 1)[0]


def hooks_on_feature(ctx: Context, q: np.ndarray, feature) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per hook at shape q (9,): surface distance (m), facing angle (deg), and whether it holds."""
    P, D = ctx.rw.prickles(q[None, :])
    surface, cos_f = hook_feature_distances(P, D, feature)
    surface, cos_f = surface[0], np.clip(cos_f[0], -1.0, 1.0)
    facing = np.rad2deg(np.arccos(cos_f))
    return surface, facing, holds(surface, cos_f, ctx.model.robot.prickles.capture_distance_m)


def _as_scheduled(ctx: Context, q: np.ndarray) -> np.ndarray:
    """The shape (9,) the schedule commands for q: the lengths that hold q (the robot's shape
    map, kinematic or statics), rounded to counts by the schedule's count-aware rule
    (planner/core/rounding.py), and the shape those counts give."""
    lengths = lengths_for_shapes(ctx, q[None, :])[0]
    return round_to_counts(ctx, lengths, q[None, :]).shapes.Q[0]


def attachment_shortfall(attachment: dict) -> str | None:
    """Why an attach plan did not do what it was asked (None when it did): without a release
    the hooks must hold the feature at the last knot; with one, when the engage ended, and no
    longer at the last knot."""
    if attachment["released"] and attachment["engaged"]:
        return (f"the release did not free feature {attachment['feature']}: {attachment['prickle']} still holds it, "
                f"{attachment['hook_distance_m'] * 1e3:.1f} mm from it at {attachment['facing_angle_deg']:.0f} deg")
    if attachment["released"] and not attachment["held_after_engage"]:
        when = "when the engage ended (before the release)"
    elif not attachment["released"] and not attachment["engaged"]:
        when = "at the end of the plan"
    else:
        return None
    return (f"no hook holds feature {attachment['feature']} {when}: the closest, {attachment['prickle']}, is "
            f"{attachment['hook_distance_m'] * 1e3:.1f} mm from it at {attachment['facing_angle_deg']:.0f} deg")


def attachment_record(ctx: Context, feature, eng: EngagedTrajectory) -> dict:
    """plan.json's ``attachment``: the state at the last knot of ``eng`` as the schedule
    commands it (its shape rounded to counts), after the release if there is one (a released
    plan says ``engaged: false``), plus when the engage and release ran."""
    names = ctx.model.prickle_names
    q_end = _as_scheduled(ctx, eng.Q[-1])
    surface, facing, held = hooks_on_feature(ctx, q_end, feature)
    held_after_engage = bool(hooks_on_feature(ctx, _as_scheduled(ctx, eng.Q[eng.engage_end]), feature)[2].any())
    candidates = np.flatnonzero(held) if held.any() else np.arange(len(names))
    best = int(candidates[np.argmin(surface[candidates])])
    P, _ = ctx.rw.prickles(q_end[None, :])
    t = eng.t
    return {
        "feature": feature.id,
        "engaged": bool(held.any()),
        "held_after_engage": held_after_engage,
        "prickle": names[best],
        "prickle_sets": sorted({prickle_set(names[h]) for h in np.flatnonzero(held)}),
        "engaged_prickles": [names[h] for h in np.flatnonzero(held)],
        "hook_distance_m": float(surface[best]),
        "facing_angle_deg": float(facing[best]),
        "point_m": point_segment_closest(P[0, best], feature.p0, feature.p1).tolist(),
        "engage_knot": int(eng.engage_start),
        "engage_t_s": [float(t[eng.engage_start]), float(t[eng.engage_end])],
        "released": eng.release_end is not None,
        "release_t_s": None if eng.release_end is None else [float(t[eng.engage_end]), float(t[eng.release_end])],
        "stroke_m": eng.stroke_m,
    }
