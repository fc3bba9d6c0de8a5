"""Attach set-up for the optimal planner: the hook's standoff point beside the bar, whether a
hook there can engage it, and the inverse kinematics that places the hook. Robot base frame
for targets, world frame for features; SI (m, rad).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from planner.core.contacts import FACING_ANGLE_DEG
from planner.core.engage import engaging_hooks
from planner.core.plan_types import Context
from planner.optimal.params import Q_SCALE

FACING_TARGET_DEG = FACING_ANGLE_DEG - 5.0  # attach aims inside the contact test's facing cone


def hook_target(ctx: Context, feature, q_guess: np.ndarray, d_safe_target: float
                ) -> tuple[np.ndarray, int, np.ndarray]:
    """Standoff point (robot frame) for an engaging hook just beyond the bar, and which hook.

    The backbone should pass the bar on the entry-axis side, at the bar radius plus the
    tip's outer radius plus the target safety distance from its axis; the hook, reaching
    the collar radius towards the bar, then sits a little short of the bar axis and on the
    side it faces from (distal of the bar for a proximally facing hook, proximal for a
    distally facing one), facing back onto the bar (within the capture distance).
    Returns (target (3,), hook index, closest bar-axis point (3,)).
    """
    model = ctx.model
    Rt, pos = ctx.rw.rotation.T, ctx.rw.position
    p0 = Rt @ (feature.p0 - pos)
    p1 = Rt @ (feature.p1 - pos)
    # closest point of the bar's centre line to the entry axis (robot z)
    u = np.linspace(0, 1, 2001)[:, None]
    pts = p0 + u * (p1 - p0)
    c = pts[np.argmin(np.linalg.norm(pts[:, :2], axis=1))]
    out = np.array([c[0], c[1], 0.0])
    out = out / np.linalg.norm(out) if np.linalg.norm(out) > 1e-9 else np.array([1.0, 0.0, 0.0])
    r_bar = 0.5 * feature.diameter_m
    tip_r = model.robot.sections[2].outer_radius_m
    # backbone clear of the bar by the target safety distance plus 4 mm for the bend of the
    # tip near its end
    backbone_off = r_bar + tip_r + d_safe_target + 0.004
    P, D = model.evaluate(model.prickles, q_guess)
    radial = P[0] - model.evaluate(model.tip_pose, q_guess)[0][0][:, None]
    radial[2] = 0.0
    candidates = engaging_hooks(model)
    hook = int(candidates[np.argmax(out @ radial[:, candidates])])
    faces = -1.0 if D[0][2, hook] < 0 else 1.0  # -1: the hook faces proximally (-z)
    hook_reach = float(np.linalg.norm(radial[:, hook]))  # how far the hook tip stands off the backbone
    lateral = max(backbone_off - hook_reach, 0.0)
    # beyond the bar axis, against the way the hook faces, by enough to face it within
    # FACING_TARGET_DEG, and no closer than a millimetre outside its surface
    axial = max(lateral / np.tan(np.deg2rad(FACING_TARGET_DEG)), 0.001 + r_bar - lateral if lateral < r_bar else 0.001)
    target = c - out * lateral - faces * np.array([0.0, 0.0, axial])
    return target, hook, c


def standoff_problem(ctx: Context, feature, target: np.ndarray, c_axis: np.ndarray) -> str | None:
    """Why a hook at the standoff point could not engage the bar (None when it can): its tip
    must lie within the capture distance of the bar surface and face it (FACING_ANGLE_DEG),
    given that the backbone must stay clear of the bar. The hook faces along the robot
    axis, towards the bar's side of the target."""
    pk = ctx.model.robot.prickles
    v = c_axis - target
    dist = float(np.linalg.norm(v)) - 0.5 * feature.diameter_m
    facing = np.degrees(np.arctan2(np.linalg.norm(v[:2]), abs(v[2])))
    if dist > pk.capture_distance_m or facing > FACING_ANGLE_DEG:
        return (f"a {feature.diameter_m * 1e3:.0f} mm bar is too thick for the prickles: with the backbone clear "
                f"of it, the hook tip stays {dist * 1e3:.1f} mm from its surface at {facing:.0f} deg "
                f"(capture {pk.capture_distance_m * 1e3:g} mm within {FACING_ANGLE_DEG:g} deg)")
    return None


def solve_ik(ctx: Context, target: np.ndarray, hook: int, q_seed: np.ndarray, moving: np.ndarray,
             feature=None) -> tuple[np.ndarray, float]:
    """Configuration placing hook ``hook`` near ``target`` (robot frame), near q_seed.

    A small IPOPT problem over the moving components. With ``feature``, the hook must also
    engage it: its tip between 0.5 mm and (capture - 0.5 mm) from the bar surface and facing
    the bar axis within FACING_TARGET_DEG, with its actual direction at that configuration.
    Returns (q, distance from the target in m); the engagement is checked by the caller.
    """
    model = ctx.model
    q = ca.SX.sym("q", 9)
    P, D = model.prickles(q)
    hook_pt, hook_dir = P[:, hook], D[:, hook]
    scale = Q_SCALE
    f = ca.sumsqr((hook_pt - target) / 1e-3) + 1e-3 * ca.sumsqr((q - q_seed) / scale)
    g = [q[3 * j + 1] ** 2 + q[3 * j + 2] ** 2 for j in range(1, 3)]
    bmax = [ctx.act.planning_limits.bend_max_rad[j] ** 2 for j in range(1, 3)]
    lbg, ubg = [-np.inf] * 2, bmax
    if feature is not None:
        Rt, pos = ctx.rw.rotation.T, ctx.rw.position
        p0 = Rt @ (feature.p0 - pos)
        axis = Rt @ feature.axis
        rel = hook_pt - p0
        to_axis = ca.dot(rel, axis) * axis - rel          # from the hook tip to the bar axis
        d_axis = ca.sqrt(ca.sumsqr(to_axis) + 1e-18)
        r_bar = 0.5 * feature.diameter_m
        cap = model.robot.prickles.capture_distance_m
        g += [d_axis - r_bar, ca.dot(hook_dir, to_axis) / d_axis]
        lbg += [0.0005, np.cos(np.deg2rad(FACING_TARGET_DEG))]
        ubg += [cap - 0.0005, 1.0]
    solver = ca.nlpsol("ik", "ipopt", {"x": q, "f": f, "g": ca.vertcat(*g)},
                       {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes", "ipopt.max_iter": 300})
    lo = ctx.act.planning_limits.q_lower.copy()
    hi = ctx.act.planning_limits.q_upper.copy()
    lo[~moving] = q_seed[~moving]
    hi[~moving] = q_seed[~moving]
    sol = solver(x0=np.clip(q_seed, lo, hi), lbx=lo, ubx=hi, lbg=lbg, ubg=ubg)
    q_sol = np.asarray(sol["x"]).ravel()
    miss = float(np.linalg.norm(np.asarray(model.prickles(q_sol)[0])[:, hook] - target))
    return q_sol, miss
