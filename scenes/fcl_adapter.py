"""python-fcl adapter: every measured python-fcl 0.7 quirk (docs/design collision.md §2) is
corrected here by a named function, so tests can show the raw bug and the fix side by side.

Frames: world, metres.  Sign convention of the wrapper: d signed (negative = penetrating),
normal from obstacle to robot, unit.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import fcl
import numpy as np

if TYPE_CHECKING:  # trimesh costs ~1 s to import; a primitive scene needs none
    import trimesh

_REQ = fcl.DistanceRequest(enable_nearest_points=True, enable_signed_distance=True)
#: The convex safe lower bound never lowers GJK's distance by more than this (m); since GJK
#: over-estimates, a reported convex distance is >= true distance - this.  The broad phase
#: widens its pruning distance by it, so pruning never drops a pair brute force would report.
LOWER_BOUND_SLACK_M = 1e-3
_Z = np.array([0.0, 0.0, 1.0])


def mesh_to_convex(m: trimesh.Trimesh) -> fcl.Convex:
    """fcl.Convex of a convex mesh (world-frame vertices)."""
    fs = np.concatenate((np.full((len(m.faces), 1), 3, dtype=np.int64), np.asarray(m.faces, dtype=np.int64)), axis=1)
    return fcl.Convex(np.asarray(m.vertices, dtype=float), len(fs), fs.ravel())


def mesh_to_bvh(m: trimesh.Trimesh) -> fcl.BVHModel:
    """fcl.BVHModel (a triangle *surface*) of a mesh."""
    bvh = fcl.BVHModel()
    bvh.beginModel(len(m.vertices), len(m.faces))
    bvh.addSubModel(np.asarray(m.vertices, dtype=float), np.asarray(m.faces, dtype=np.int64))
    bvh.endModel()
    return bvh


def capsule_pose(p0: np.ndarray, p1: np.ndarray) -> tuple[list[float], float, list[float]]:
    """Placement of the capsule p0 -> p1 (world, m) in plain floats (one pair: no numpy
    temporaries): centre, length and the quaternion [w, x, y, z] of the smallest rotation
    taking local +z onto p1 - p0 (a half turn about x when it points along -z)."""
    a0, a1, a2 = p0.tolist()
    b0, b1, b2 = p1.tolist()
    v0, v1, v2 = b0 - a0, b1 - a1, b2 - a2
    L = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
    c = [0.5 * (a0 + b0), 0.5 * (a1 + b1), 0.5 * (a2 + b2)]
    s = 1.0 / max(L, 1e-300)
    u0, u1, u2 = v0 * s, v1 * s, v2 * s
    if u2 < -1 + 1e-12:
        return c, L, [0.0, 1.0, 0.0, 0.0]
    w, x, y = 1.0 + u2, -u1, u0
    n = math.sqrt(w * w + x * x + y * y)
    return c, L, [w / n, x / n, y / n, 0.0]


def robot_object(p0: np.ndarray, p1: np.ndarray, r: float) -> tuple[fcl.CollisionObject, bool]:
    """fcl object for a robot capsule p0 -> p1 (world); a degenerate capsule (shorter than
    1e-9 m) becomes a sphere.  Returns (object, is_sphere)."""
    c, L, q = capsule_pose(np.asarray(p0, float), np.asarray(p1, float))
    if L < 1e-9:
        return fcl.CollisionObject(fcl.Sphere(float(r)), fcl.Transform(np.asarray(c))), True
    # translation-only Transform + setQuatRotation: the same pose as Transform(q, c), cheaper
    o = fcl.CollisionObject(fcl.Capsule(float(r), L), fcl.Transform(np.asarray(c)))
    o.setQuatRotation(q)
    return o, False


def raw_distance(o_robot: fcl.CollisionObject, o_obj: fcl.CollisionObject) -> tuple[float, np.ndarray, np.ndarray]:
    """Raw fcl.distance(robot, obstacle) with nearest points exactly as python-fcl returns them."""
    res = fcl.DistanceResult()
    d = fcl.distance(o_robot, o_obj, _REQ, res)
    return float(d), np.array(res.nearest_points[0], float), np.array(res.nearest_points[1], float)


def _dist_to_segment(x: np.ndarray, p0: np.ndarray, p1: np.ndarray) -> float:
    """Distance (m) of point x to the segment p0-p1 (plain float math: called once per pair)."""
    x0, x1, x2 = np.asarray(x, float).tolist()
    a0, a1, a2 = np.asarray(p0, float).tolist()
    b0, b1, b2 = np.asarray(p1, float).tolist()
    v0, v1, v2 = b0 - a0, b1 - a1, b2 - a2
    t = ((x0 - a0) * v0 + (x1 - a1) * v1 + (x2 - a2) * v2) / max(v0 * v0 + v1 * v1 + v2 * v2, 1e-300)
    t = min(max(t, 0.0), 1.0)
    e0, e1, e2 = x0 - (a0 + t * v0), x1 - (a1 + t * v1), x2 - (a2 + t * v2)
    return math.sqrt(e0 * e0 + e1 * e1 + e2 * e2)


def _norm(v: np.ndarray) -> float:
    v0, v1, v2 = np.asarray(v, float).tolist()
    return math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)


def fix_sphere_local_witness(p: np.ndarray, center: np.ndarray, radius: float) -> np.ndarray:
    """Workaround (collision.md §2): against a BVH, python-fcl returns the sphere's nearest
    point in the sphere's LOCAL frame.  If ``p`` is not on the world sphere but ``p + center``
    is, return ``p + center``."""
    if abs(_norm(p - center) - radius) > 1e-6 and abs(_norm(p) - radius) <= 1e-6:
        return p + center
    return p


def fix_witness_order(
    pa: np.ndarray, pb: np.ndarray, p0: np.ndarray, p1: np.ndarray, r: float
) -> tuple[np.ndarray, np.ndarray]:
    """Workaround (collision.md §2): with a BVH, nearest_points come back as [mesh point, shape
    point] whatever the argument order.  Return (robot point, obstacle point), choosing the
    assignment whose robot point lies on the robot capsule surface (|dist to axis| = r)."""
    ea = abs(_dist_to_segment(pa, p0, p1) - r)
    if ea <= 1e-9:  # pa is on the capsule surface: already [robot, obstacle] (Convex, shapes)
        return pa, pb
    eb = abs(_dist_to_segment(pb, p0, p1) - r)
    return (pb, pa) if eb < ea else (pa, pb)


def is_bogus_mesh_penetration(d: float, w_r: np.ndarray, w_s: np.ndarray) -> bool:
    """Workaround detector (collision.md §2): against a BVH with signed distance on, python-fcl
    reports penetration as exactly -1.0 (or ~0 with uninitialised witnesses, or a positive value
    for a capsule entirely inside).  A separated result is trusted only if it is positive and
    consistent with its witnesses."""
    if not np.isfinite(d) or d <= 0.0 or d == -1.0:
        return True
    return abs(_norm(w_r - w_s) - d) > 1e-6 + 1e-3 * d


def sanitize(
    d: float,
    n: np.ndarray,
    w_s: np.ndarray,
    axis_pt: np.ndarray,
    r: float,
    fallback: np.ndarray | None = None,
) -> tuple[float, np.ndarray, bool]:
    """Sanitiser (collision.md §3).  A non-finite d, or d < -r, is a deep collision (flagged;
    d clamped to -r if non-finite).  A non-finite or zero normal falls back to the direction
    from the obstacle witness to the robot axis point, then to ``fallback`` (else +z)."""
    deep = (not np.isfinite(d)) or d < -r
    if not np.isfinite(d):
        d = -r
    nn = float(np.linalg.norm(n)) if np.all(np.isfinite(n)) else 0.0
    if nn < 1e-12:
        v = axis_pt - w_s
        nv = float(np.linalg.norm(v)) if np.all(np.isfinite(v)) else 0.0
        if nv > 1e-12:
            n = v / nv
        else:
            n = fallback if fallback is not None else _Z.copy()
    else:
        n = n / nn
    return float(d), n, deep


def _fixed_distance(p0: np.ndarray, p1: np.ndarray, r: float, obj: fcl.CollisionObject,
                    robot: tuple[fcl.CollisionObject, bool] | None = None,
                    raw: tuple[float, np.ndarray, np.ndarray] | None = None,
                    ) -> tuple[float, np.ndarray, np.ndarray]:
    """fcl distance of the capsule p0-p1 (radius r) to ``obj`` with the witness workarounds
    applied: the sphere witness in world frame, then [robot point, scene point] order.
    ``robot``: an existing (fcl object, is_sphere) of this very capsule, else one is made;
    ``raw``: the already computed :func:`raw_distance` of that object against ``obj``."""
    o_r, is_sphere = robot if robot is not None else robot_object(p0, p1, r)
    d, pa, pb = raw if raw is not None else raw_distance(o_r, obj)
    if is_sphere:
        c = 0.5 * (p0 + p1)
        pa, pb = fix_sphere_local_witness(pa, c, r), fix_sphere_local_witness(pb, c, r)
    w_r, w_s = fix_witness_order(pa, pb, p0, p1, r)
    return d, w_r, w_s


def capsule_vs_fcl(
    p0: np.ndarray,
    p1: np.ndarray,
    r: float,
    obj: fcl.CollisionObject,
    surface: bool,
    convex_vertices: np.ndarray | None = None,
    robot: tuple[fcl.CollisionObject, bool] | None = None,
    raw: tuple[float, np.ndarray, np.ndarray] | None = None,
) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
    """Signed distance of a robot capsule against an fcl obstacle (fcl.Convex, fcl.Cone or a
    surface BVH), with all workarounds applied.  Returns (d, w_robot, w_scene, n).

    * Convex/primitive: fcl's GJK/EPA result; a separated distance is replaced by the safe
      lower bound along the witness direction n (separating-plane gap, exact given the hull
      vertices), which removes GJK's over-estimate.
    * Surface BVH: witnesses are re-ordered (:func:`fix_witness_order`), a sphere witness is
      brought to the world frame (:func:`fix_sphere_local_witness`); a bogus penetration
      (:func:`is_bogus_mesh_penetration`) is recomputed from the capsule *axis* (a thin
      capsule), d = d_axis - r, which is exact while the axis stays outside the surface; if the
      axis touches the surface, d = -r (deep, flagged by the sanitiser).

    ``robot``: optional pre-made (fcl object, is_sphere) of this capsule (the broad phase's
    own object) and ``raw``, its raw fcl result against ``obj`` (robot first); the re-queries
    with a thin capsule always make their own.
    """
    d, w_r, w_s = _fixed_distance(p0, p1, r, obj, robot, raw)
    if surface and is_bogus_mesh_penetration(d, w_r, w_s):
        thin = 1e-6
        da, q_r, q_s = _fixed_distance(p0, p1, thin, obj)
        if not is_bogus_mesh_penetration(da, q_r, q_s):
            dax = da + thin
            v = q_r - q_s
            n = v / max(float(np.linalg.norm(v)), 1e-300)
            axis_pt = q_s + dax * n
            return dax - r, axis_pt - r * n, q_s, n
        return -r, w_r, w_s, np.full(3, np.nan)
    v = w_r - w_s
    nv = _norm(v)
    if d > 0 and nv > 1e-12:
        n = v / nv
        if convex_vertices is not None:
            # safe lower bound: gap between supporting planes along n
            seg_min = min(float(p0 @ n), float(p1 @ n))
            d_lb = seg_min - float(np.max(convex_vertices @ n)) - r
            if d_lb < d:
                d = max(d_lb, d - LOWER_BOUND_SLACK_M)
                w_r = w_s + d * n
        return d, w_r, w_s, n
    if d <= 0 and convex_vertices is not None and r > 1e-6:
        # shallow penetration: re-query the capsule axis (thin capsule); while the axis is
        # outside, d = d_axis - r is exact and gets the same safe lower-bound treatment.
        da, wa, wsa, na = capsule_vs_fcl(p0, p1, 1e-9, obj, False, convex_vertices)
        if da > 0 and np.all(np.isfinite(na)):
            return da + 1e-9 - r, wsa + (da + 1e-9 - r) * na, wsa, na
    if d <= 0 and nv > 1e-12:
        # fcl (EPA) penetration: w_r - w_s points from robot to obstacle
        return d, w_r, w_s, -v / nv
    return d, w_r, w_s, np.full(3, np.nan)
