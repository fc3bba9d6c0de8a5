"""Broad phase for the scene's fcl entries (convex mesh pieces, surface BVHs, cones).  World
frame, metres.

Each fcl entry of the scene has its fcl object made once, the first time a pair with it reaches
the narrow phase, and three bounding volumes made once from its vertices: its world AABB, an
oriented box (principal axes of the vertices) and a capsule around its longest principal axis.
For a robot capsule, the largest of the three gaps (AABB gap, gap of the capsule's box in the
oriented box's frame, capsule-capsule gap; numpy, vectorised over pairs) is a **lower bound** on
its distance to the entry.  Only pairs whose lower bound lies within the query distance reach
the narrow phase (:func:`scenes.fcl_adapter.capsule_vs_fcl`, with every python-fcl
workaround), in ascending order of their bound for the minimum-distance search, so that the
first pair evaluated is nearly always the minimum and the rest are pruned.

Exactness: the narrow phase reports d >= true distance - ``LOWER_BOUND_SLACK_M`` (GJK
over-estimates, the convex safe lower bound lowers it by at most the slack), and the bounds
are <= the true distance, so a pair whose bound is >= a distance + slack cannot report less
than that distance: pruning drops no pair that brute force (:mod:`scenes.brute`, every pair
through the same narrow phase) would report lower.

Convention: d signed (negative = penetrating), unit normal from obstacle to robot, witnesses in
the world frame (see :mod:`scenes.collision`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import fcl
import numpy as np

from .aabb import AabbTable, CapsuleBoxes, box_gap, capsule_boxes
from .fcl_adapter import LOWER_BOUND_SLACK_M, capsule_vs_fcl, robot_object
from .kernels import closest_segment_segment

#: First search distance beyond a knot's AABB lower bound in :meth:`FclScene.nearest` (m);
#: grown x4 until the knot's minimum is known to lie within it.
NEAREST_START_M = 0.05
#: Knots searched together in :meth:`FclScene.nearest` (bounds the candidate pairs held).
NEAREST_CHUNK = 256


@dataclass
class FclPairs:
    """Narrow-phase results of the pairs the broad phase returned (one row per pair):
    capsule row ``seg`` (index into the flattened (K*C) capsules), scene entry ``entry``,
    signed distance ``d`` (m), witnesses ``wr``/``ws`` and normal ``n`` (world)."""

    seg: np.ndarray
    entry: np.ndarray
    d: np.ndarray
    wr: np.ndarray
    ws: np.ndarray
    n: np.ndarray

    @staticmethod
    def empty() -> FclPairs:
        z3 = np.zeros((0, 3))
        return FclPairs(np.zeros(0, int), np.zeros(0, int), np.zeros(0), z3, z3.copy(), z3.copy())

    @staticmethod
    def from_rows(rows: list[tuple[int, int, float, np.ndarray, np.ndarray, np.ndarray]]) -> FclPairs:
        if not rows:
            return FclPairs.empty()
        return FclPairs(
            np.array([x[0] for x in rows], int),
            np.array([x[1] for x in rows], int),
            np.array([x[2] for x in rows], float),
            np.array([x[3] for x in rows], float).reshape(-1, 3),
            np.array([x[4] for x in rows], float).reshape(-1, 3),
            np.array([x[5] for x in rows], float).reshape(-1, 3),
        )


class RobotObjects:
    """fcl objects of the robot capsules P0 -> P1 of radii r (world frame, metres), each made
    the first time it is asked for (most capsules never reach the narrow phase), placed by
    :func:`scenes.fcl_adapter.capsule_pose`.  A capsule shorter than 1e-9 m becomes a sphere."""

    def __init__(self, P0: np.ndarray, P1: np.ndarray, r: np.ndarray) -> None:
        self._P0, self._P1, self._r = P0, P1, r
        self._made: dict[int, tuple[fcl.CollisionObject, bool]] = {}

    def robot(self, seg: int) -> tuple[fcl.CollisionObject, bool]:
        """(fcl object, is_sphere) of capsule row ``seg``."""
        hit = self._made.get(seg)
        if hit is None:
            hit = self._made[seg] = robot_object(self._P0[seg], self._P1[seg], float(self._r[seg]))
        return hit


def _bounding_volumes(points: list[np.ndarray]) -> tuple[np.ndarray, ...]:
    """Per entry, from the world points it lies within: an oriented box (centre (N, 3),
    rotation local->world (N, 3, 3), half sides (N, 3)) on the points' principal axes and a
    capsule (axis ends (N, 3), (N, 3), radius (N,)) along the longest principal axis, spanning
    the points' extent along it, radius the largest distance of a point from the axis."""
    n = len(points)
    oc, oR, oh = np.zeros((n, 3)), np.tile(np.eye(3), (n, 1, 1)), np.zeros((n, 3))
    q0, q1, qr = np.zeros((n, 3)), np.zeros((n, 3)), np.zeros(n)
    for i, p in enumerate(points):
        p = np.asarray(p, float).reshape(-1, 3)
        mean = p.mean(axis=0)
        x = p - mean
        _w, R = np.linalg.eigh(x.T @ x)  # columns: principal axes, longest last
        loc = x @ R
        lo, hi = loc.min(axis=0), loc.max(axis=0)
        oc[i] = mean + R @ (0.5 * (lo + hi))
        oR[i] = R
        oh[i] = 0.5 * (hi - lo)
        a = R[:, 2]
        q0[i], q1[i] = mean + lo[2] * a, mean + hi[2] * a
        qr[i] = float(np.sqrt(np.max(loc[:, 0] ** 2 + loc[:, 1] ** 2)))
    return oc, oR, oh, q0, q1, qr


class FclScene:
    """The scene's fcl entries and their bounding volumes, built once.

    ``make[i]()`` makes entry i's (geometry, fcl CollisionObject placed in the world frame);
    it is called the first time a pair with entry i reaches the narrow phase (a robot works
    near a few of a scene's objects, and making a convex piece's fcl object costs about 2 µs
    per vertex).  ``surface[i]`` marks a BVH surface (mesh workarounds), ``verts[i]`` the world
    hull vertices of a convex piece (safe lower bound), None otherwise; ``lo``/``hi`` (N, 3)
    their world AABBs and ``points[i]`` world points the entry lies within (its vertices, or
    its box corners), for the oriented box and the bounding capsule (metres)."""

    def __init__(self, make: list[Callable[[], tuple[object, fcl.CollisionObject]]], surface: list[bool],
                 verts: list[np.ndarray | None], lo: np.ndarray, hi: np.ndarray,
                 points: list[np.ndarray]) -> None:
        self._make = make
        self._objects: list[fcl.CollisionObject | None] = [None] * len(make)
        self._geoms: list[object | None] = [None] * len(make)  # kept alive with their objects
        self.surface = surface
        self.verts = verts
        self.table = AabbTable(lo, hi)
        self._oc, self._oR, self._oh, self._q0, self._q1, self._qr = _bounding_volumes(points)

    def __len__(self) -> int:
        return len(self._make)

    def object(self, entry: int) -> fcl.CollisionObject:
        """Entry ``entry``'s fcl object (made on first use)."""
        o = self._objects[entry]
        if o is None:
            self._geoms[entry], o = self._make[entry]()
            self._objects[entry] = o
        return o

    @property
    def built(self) -> int:
        """How many entries' fcl objects have been made so far."""
        return sum(o is not None for o in self._objects)

    # ------------------------------------------------------------------ narrow phase
    def pair(self, P0: np.ndarray, P1: np.ndarray, r: np.ndarray, seg: int, entry: int,
             robot: tuple[fcl.CollisionObject, bool] | None = None):
        """Narrow phase of one (capsule row, entry) pair with all workarounds:
        (d, w_robot, w_scene, n).  ``robot``: see :func:`capsule_vs_fcl`."""
        return capsule_vs_fcl(P0[seg], P1[seg], float(r[seg]), self.object(entry), self.surface[entry],
                              self.verts[entry], robot)

    # ------------------------------------------------------------------ bounds
    def lower_bound(self, P0: np.ndarray, P1: np.ndarray, r: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                    seg: np.ndarray, ent: np.ndarray) -> np.ndarray:
        """(M,) lower bound (m) on the distance of capsule rows ``seg`` to entries ``ent``: the
        largest of the AABB gap (capsule boxes ``lo``/``hi``), the gap of the capsule's box in
        the entry's oriented-box frame and the gap to the entry's bounding capsule."""
        g = box_gap(lo[seg], hi[seg], self.table.lo[ent], self.table.hi[ent])
        R, c, h = self._oR[ent], self._oc[ent], self._oh[ent]
        rr = r[seg][:, None]
        l0 = np.einsum("nji,nj->ni", R, P0[seg] - c)
        l1 = np.einsum("nji,nj->ni", R, P1[seg] - c)
        np.maximum(g, box_gap(np.minimum(l0, l1) - rr, np.maximum(l0, l1) + rr, -h, h), out=g)
        _s, _t, cp, cq = closest_segment_segment(P0[seg], P1[seg], self._q0[ent], self._q1[ent])
        dc = np.linalg.norm(cp - cq, axis=1) - r[seg] - self._qr[ent]
        return np.maximum(g, dc, out=g)

    def _candidates(self, P0, P1, r, boxes: CapsuleBoxes, C: int, radius: np.ndarray, inner: np.ndarray,
                    knots: np.ndarray, limit: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(seg, entry, bound) of the pairs of ``knots`` whose AABB gap lies in
        (``inner[k]``, ``radius[k]``] and whose lower bound is below ``limit[k]`` (per knot
        index, m), in bounded blocks; ``boxes`` the capsules' boxes."""
        parts = []
        lo, hi = boxes.lo, boxes.hi
        for seg, ent, g in self.table.pairs(boxes, None, C, radius, knots, with_gap=True):
            k = seg // C
            keep = (g > inner[k]) & (g < limit[k])
            if not keep.any():
                continue
            seg, ent = seg[keep], ent[keep]
            lb = self.lower_bound(P0, P1, r, lo, hi, seg, ent)
            keep = lb < limit[k[keep]]
            parts.append((seg[keep], ent[keep], lb[keep]))
        if not parts:
            return np.zeros(0, int), np.zeros(0, int), np.zeros(0)
        return tuple(np.concatenate([p[i] for p in parts]) for i in range(3))

    # ------------------------------------------------------------------ queries
    def within(self, P0: np.ndarray, P1: np.ndarray, r: np.ndarray, C: int, margin: float) -> FclPairs:
        """All (capsule row, entry) pairs with signed distance < ``margin`` (m) among the
        capsules (K*C rows, C per knot).  Knots, then capsules, are culled by AABB gap; pairs
        whose lower bound is >= margin + LOWER_BOUND_SLACK_M are pruned (their reported
        distance cannot fall below the margin); the rest get the narrow phase."""
        thr = float(margin)
        prune = max(thr, 0.0) + LOWER_BOUND_SLACK_M
        Kn = len(P0) // max(C, 1)
        if not Kn or not len(self):
            return FclPairs.empty()
        lo, hi = capsule_boxes(P0, P1, r)
        out: list = []
        robots = RobotObjects(P0, P1, r)
        for seg, ent, g in self.table.pairs(lo, hi, C, np.full(Kn, prune), np.arange(Kn), with_gap=True):
            keep = g < prune
            seg, ent = seg[keep], ent[keep]
            keep = self.lower_bound(P0, P1, r, lo, hi, seg, ent) < prune
            for s, e in zip(seg[keep].tolist(), ent[keep].tolist(), strict=True):
                row = (s, e, *self.pair(P0, P1, r, s, e, robots.robot(s)))
                if row[2] < thr:
                    out.append(row)
        return FclPairs.from_rows(out)

    def nearest(self, P0: np.ndarray, P1: np.ndarray, r: np.ndarray, C: int, knots: np.ndarray,
                upper: np.ndarray) -> FclPairs:
        """Per knot of ``knots``, the pairs that can realise the knot's minimum.

        The knot's running minimum starts at ``upper[k]`` (a known bound, e.g. the primitives'
        minimum, or inf).  The search goes out in rings of AABB gap around each knot
        (NEAREST_START_M beyond the knot's AABB lower bound, then x4), and within a ring the
        pairs get the narrow phase in ascending order of their lower bound while that bound is
        below the running minimum (never below 0, so that one penetrating pair does not prune
        the other overlapping ones) plus LOWER_BOUND_SLACK_M.  A knot is done when that
        pruning distance lies inside the searched ring.  Knots go in chunks of
        NEAREST_CHUNK (bounded memory).  Returns every evaluated pair whose distance (a
        non-finite one counted as -r) is at most its knot's running minimum; the smallest per
        knot is the knot's minimum."""
        knots = np.asarray(knots, int)
        out: list = []
        if not len(knots) or not len(self):
            return FclPairs.empty()
        Kn = len(P0) // C
        lo, hi = capsule_boxes(P0, P1, r)
        boxes = CapsuleBoxes(lo, hi, C)  # once for every ring's pairs
        best = np.full(Kn, np.inf)
        best[knots] = upper[knots]
        lo3, hi3 = lo.reshape(Kn, C, 3), hi.reshape(Kn, C, 3)
        lb = np.full(Kn, np.inf)
        ext = np.zeros(Kn)
        klo, khi = lo3[knots].min(axis=1), hi3[knots].max(axis=1)
        lb[knots] = self.table.nearest_gap(klo, khi)
        ext[knots] = np.linalg.norm(khi - klo, axis=1)
        # a knot's box is loose around a long robot: bound the knots that are far for their
        # size capsule by capsule (the first ring then holds few pairs whatever the distance)
        far = knots[lb[knots] > np.maximum(NEAREST_START_M, ext[knots])]
        if len(far):
            rows = (far[:, None] * C + np.arange(C)[None, :]).ravel()
            lb[far] = self.table.nearest_gap(lo[rows], hi[rows]).reshape(len(far), C).min(axis=1)
        span = float(np.linalg.norm(self.table.hi.max(0) - self.table.lo.min(0)))
        inner = np.full(Kn, -1.0)  # AABB gap already searched, per knot
        robots = RobotObjects(P0, P1, r)
        slack = LOWER_BOUND_SLACK_M
        isfinite = math.isfinite
        for c0 in range(0, len(knots), NEAREST_CHUNK):
            kn = knots[c0:c0 + NEAREST_CHUNK]
            active = kn[lb[kn] < np.maximum(best[kn], 0.0) + slack]
            delta = NEAREST_START_M
            while len(active):
                limit = np.maximum(best, 0.0) + slack
                radius = np.minimum(lb + delta, limit)
                seg, ent, bnd = self._candidates(P0, P1, r, boxes, C, radius, inner, active, limit)
                if len(seg):
                    k = seg // C
                    order = np.lexsort((ent, seg, bnd, k))
                    k_s = k[order]
                    seg_l, ent_l, bnd_l = seg[order].tolist(), ent[order].tolist(), bnd[order].tolist()
                    starts = np.flatnonzero(np.r_[True, k_s[1:] != k_s[:-1]]).tolist() + [len(k_s)]
                    for a, b in zip(starts[:-1], starts[1:], strict=True):
                        kk = int(k_s[a])
                        bk = float(best[kk])
                        for i in range(a, b):
                            if bnd_l[i] >= (bk if bk > 0.0 else 0.0) + slack:
                                break
                            sg, e = seg_l[i], ent_l[i]
                            row = (sg, e, *self.pair(P0, P1, r, sg, e, robots.robot(sg)))
                            d = row[2] if isfinite(row[2]) else -float(r[sg])
                            if d <= bk:
                                bk = d
                                out.append(row)
                        best[kk] = bk
                inner[active] = radius[active]
                limit = np.maximum(best, 0.0) + slack
                done = (limit[active] <= radius[active]) | (delta > span + ext[active] + 1.0)
                active = active[~done]
                delta *= 4.0
        return FclPairs.from_rows(out)
