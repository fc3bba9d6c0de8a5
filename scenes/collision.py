"""Collision world: batched signed distance between robot capsule chains and a Scene.

World frame, metres.  Sign convention: d signed (negative = penetrating); the normal is a
unit vector pointing FROM the obstacle TO the robot; ``witness_robot`` lies on the capsule
surface, ``witness_scene`` on the obstacle, and ``witness_robot - witness_scene = d * normal``.

Backend: boxes, spheres, capsules and cylinders use the exact vectorised kernels of
:mod:`scenes.kernels` (python-fcl's GJK over-estimates capsule-box distance, collision.md
§2) behind a numpy AABB broad phase (:mod:`scenes.aabb`: per knot, then per capsule, in
bounded blocks).  Convex mesh pieces, surface BVHs (non-solid meshes) and cones are fcl
entries (:mod:`scenes.fcl_world`): bounding volumes built once per world give numpy lower
bounds on every candidate pair's distance, and only the pairs whose bound is within the query
distance get the narrow phase and the workarounds of :mod:`scenes.fcl_adapter` (nearest bound
first for ``min_distance``), each entry's fcl object made on first use.  Primitives and meshes
may be mixed.

``min_distance`` is exact and its cost does not grow with the distance to the obstacles: the
primitive search radius starts at each knot's AABB lower bound and grows from there, and the
fcl search of a knot is pruned by the best distance found so far (the primitives' minimum).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from functools import partial

import fcl
import numpy as np

from . import kernels as K
from .aabb import AabbTable, CapsuleBoxes, capsule_boxes
from .fcl_adapter import mesh_to_bvh, mesh_to_convex, sanitize
from .fcl_world import FclScene
from .model import Scene

_PRIM = ("box", "sphere", "capsule", "cylinder")
#: Narrow-phase block size for the numpy kernels (pairs); bounds their temporary memory.
NARROW_BLOCK = 1 << 14
#: First search distance beyond a knot's AABB lower bound in ``min_distance`` (m); grown x4.
MIN_DISTANCE_START_M = 0.05
#: ``min_distance`` over many knots: every this many knots (and the last) is searched as
#: above; the nearest pairs found there bound the other knots' distances from above (they
#: are real pairs), and each knot then needs only the pairs within that bound.
SEED_STRIDE = 16
#: Fewer knots than this are searched directly (seeding would not pay).
SEED_MIN_KNOTS = 64
#: Relative and absolute slack (m) on a seeded bound: the box gap of the pair that realises a
#: distance may round a little above it; a larger bound only admits more pairs.
_SEED_SLACK = (1e-9, 1e-12)
_CORNERS = np.array([[x, y, z] for x in (-1.0, 1.0) for y in (-1.0, 1.0) for z in (-1.0, 1.0)])


class _Arrays:
    """Vertices (N, 3) and faces (F, 3) under the attribute names of a trimesh."""

    def __init__(self, vertices: np.ndarray, faces: np.ndarray) -> None:
        self.vertices, self.faces = vertices, faces


def _mesh_object(local: _Arrays, centre: np.ndarray, surface: bool) -> tuple[object, fcl.CollisionObject]:
    """(geometry, object) of a mesh piece stored relative to ``centre`` (world, m): a surface
    BVH or a convex piece, placed at ``centre``."""
    g = mesh_to_bvh(local) if surface else mesh_to_convex(local)
    return g, fcl.CollisionObject(g, fcl.Transform(centre))


def _cone_object(radius: float, length: float, R: np.ndarray, c: np.ndarray) -> tuple[object, fcl.CollisionObject]:
    """(geometry, object) of a cone (fcl.Cone: centred on its local origin, axis z), world pose (R, c)."""
    g = fcl.Cone(radius, length)
    return g, fcl.CollisionObject(g, fcl.Transform(R, c))


@dataclass
class ContactBatch:
    """Pairs (knot, capsule, object) with signed distance below the margin, sorted by
    (knot, capsule, object).  World frame, metres; normal from obstacle to robot."""

    knot: np.ndarray
    capsule: np.ndarray
    distance: np.ndarray
    witness_robot: np.ndarray
    witness_scene: np.ndarray
    normal: np.ndarray
    object_index: np.ndarray
    object_ids: list[str]
    attachable: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    deep: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))

    def __len__(self) -> int:
        return int(len(self.distance))

    @property
    def object_id(self) -> list[str]:
        """Object id per contact row."""
        return [self.object_ids[i] for i in self.object_index]



class CollisionWorld:
    """Collision queries of robot capsule chains against a scene (world frame, metres)."""

    def __init__(self, scene: Scene) -> None:
        self.scene = scene
        self.object_ids = [o.id for o in scene.objects]
        self.attachable = np.array([bool(o.attachable) for o in scene.objects], dtype=bool)
        self._id_index = {oid: i for i, oid in enumerate(self.object_ids)}
        prim: dict[str, dict[str, list]] = {t: {"obj": [], "lo": [], "hi": []} for t in _PRIM}
        f_make, f_surf, f_verts, f_pts, f_obj, f_lo, f_hi = [], [], [], [], [], [], []
        for i, o in enumerate(scene.objects):
            R = o.pose.rotation
            c = o.pose.position_m
            if o.shape in _PRIM:
                e = prim[o.shape]
                lo, hi = o.bounds()
                e["obj"].append(i)
                e["lo"].append(lo)
                e["hi"].append(hi)
            if o.shape == "box":
                e.setdefault("c", []).append(c)
                e.setdefault("R", []).append(R)
                e.setdefault("h", []).append(0.5 * o.size)
            elif o.shape == "sphere":
                e.setdefault("c", []).append(c)
                e.setdefault("rad", []).append(float(o.radius))
            elif o.shape == "capsule":
                hl = 0.5 * float(o.length)
                e.setdefault("q0", []).append(c - hl * R[:, 2])
                e.setdefault("q1", []).append(c + hl * R[:, 2])
                e.setdefault("rad", []).append(float(o.radius))
            elif o.shape == "cylinder":
                e.setdefault("c", []).append(c)
                e.setdefault("R", []).append(R)
                e.setdefault("rad", []).append(float(o.radius))
                e.setdefault("hl", []).append(0.5 * float(o.length))
            elif o.shape == "cone":
                # fcl.Cone is centred on its local origin, axis z
                f_make.append(partial(_cone_object, float(o.radius), float(o.length), R, c))
                f_surf.append(False)
                f_verts.append(None)
                half = np.array([o.radius, o.radius, 0.5 * o.length], float)
                f_pts.append(c + (_CORNERS * half) @ R.T)  # the cone's box (bounding volumes)
                lo, hi = o.bounds()
                f_obj.append(i)
                f_lo.append(lo)
                f_hi.append(hi)
            elif o.shape == "mesh":
                surf = not (o.solid and o.convex_pieces)
                pieces = [o.mesh] if surf else o.convex_pieces
                for pc in pieces:
                    # geometry relative to its AABB centre, placed there; the fcl object is
                    # made when a pair first reaches the narrow phase (scenes.fcl_world)
                    centre = 0.5 * (pc.bounds[0] + pc.bounds[1])
                    local = _Arrays(np.asarray(pc.vertices, float) + (-centre), np.asarray(pc.faces))
                    f_make.append(partial(_mesh_object, local, centre, surf))
                    f_surf.append(surf)
                    f_verts.append(None if surf else np.asarray(pc.vertices, float))
                    f_pts.append(np.asarray(pc.vertices, float))
                    f_obj.append(i)
                    f_lo.append(pc.bounds[0])
                    f_hi.append(pc.bounds[1])
            elif o.shape not in _PRIM:
                raise ValueError(f"unsupported shape {o.shape}")
        self._prim: dict[str, tuple[np.ndarray, dict]] = {}
        lo_all, hi_all, type_all, local_all, obj_all = [], [], [], [], []
        for t, e in prim.items():
            if not e["obj"]:
                continue
            data = {k: np.asarray(v, float) for k, v in e.items() if k not in ("obj", "lo", "hi")}
            j = len(self._prim)
            self._prim[t] = (np.asarray(e["obj"], int), data)
            lo_all.append(np.asarray(e["lo"], float))
            hi_all.append(np.asarray(e["hi"], float))
            type_all.append(np.full(len(e["obj"]), j))
            local_all.append(np.arange(len(e["obj"])))
            obj_all.append(np.asarray(e["obj"], int))
        self._type_names = list(self._prim.keys())
        cat = (lambda xs, shape: np.concatenate(xs) if xs else np.zeros(shape))  # noqa: E731
        self._ptab = AabbTable(cat(lo_all, (0, 3)), cat(hi_all, (0, 3)))
        self._p_type = cat(type_all, 0).astype(int)
        self._p_local = cat(local_all, 0).astype(int)
        self._p_obj = cat(obj_all, 0).astype(int)
        self._ftab = AabbTable(np.asarray(f_lo, float).reshape(-1, 3), np.asarray(f_hi, float).reshape(-1, 3))
        self._fcl = FclScene(f_make, f_surf, f_verts, self._ftab.lo, self._ftab.hi, f_pts) if f_make else None
        self._f_obj = np.asarray(f_obj, int)
        # all-entry AABB table (primitives then fcl entries), kept for diagnostics (_broad)
        self._all_lo = np.concatenate([self._ptab.lo, self._ftab.lo])
        self._all_hi = np.concatenate([self._ptab.hi, self._ftab.hi])
        if len(self._all_lo):
            self._diag = float(np.linalg.norm(self._all_hi.max(0) - self._all_lo.min(0)))
        else:
            self._diag = 0.0

    # ------------------------------------------------------------------ helpers
    @staticmethod
    def _prep(a, b, radius) -> tuple[np.ndarray, np.ndarray, np.ndarray, int, int]:
        a = np.asarray(a, dtype=float)
        b = np.asarray(b, dtype=float)
        if a.ndim == 2:
            a, b = a[None], b[None]
        if a.shape != b.shape or a.ndim != 3 or a.shape[2] != 3:
            raise ValueError(f"a and b must be (K, C, 3); got {a.shape} and {b.shape}")
        Kn, C = a.shape[:2]
        r = np.broadcast_to(np.asarray(radius, dtype=float), (Kn, C)).reshape(-1)
        return a.reshape(-1, 3), b.reshape(-1, 3), r, Kn, C

    def _broad(self, P0, P1, r, Kn, C, margin, seg_mask=None):
        """(seg, entry) candidate pairs of the primitive entries whose AABBs (capsule inflated
        by r + margin) overlap (diagnostics and benchmarks; the queries stream blocks)."""
        lo, hi = capsule_boxes(P0, P1, r)
        knots = np.arange(Kn) if seg_mask is None else np.nonzero(seg_mask.reshape(Kn, C).any(axis=1))[0]
        blocks = list(self._ptab.pairs(lo, hi, C, np.full(Kn, float(margin)), knots))
        if not blocks:
            return np.zeros(0, int), np.zeros(0, int)
        seg = np.concatenate([x[0] for x in blocks])
        ent = np.concatenate([x[1] for x in blocks])
        if seg_mask is not None:
            keep = seg_mask[seg]
            seg, ent = seg[keep], ent[keep]
        return seg, ent

    def _narrow(self, P0, P1, r, seg, ent):
        """Exact numpy narrow phase of primitive pairs (seg, entry), in bounded blocks:
        (d, w_robot, w_scene, n, object index)."""
        n = len(seg)
        d = np.empty(n)
        wr = np.empty((n, 3))
        ws = np.empty((n, 3))
        nn = np.empty((n, 3))
        obj = self._p_obj[ent] if n else np.zeros(0, int)
        types = self._p_type[ent]
        local = self._p_local[ent]
        for j, tname in enumerate(self._type_names):
            mj = np.nonzero(types == j)[0]
            D = self._prim[tname][1]
            for b0 in range(0, len(mj), NARROW_BLOCK):
                m = mj[b0:b0 + NARROW_BLOCK]
                li = local[m]
                s = seg[m]
                p0, p1, rr = P0[s], P1[s], r[s]
                if tname == "box":
                    res = K.capsule_box(p0, p1, rr, D["c"][li], D["R"][li], D["h"][li])
                elif tname == "sphere":
                    res = K.capsule_sphere(p0, p1, rr, D["c"][li], D["rad"][li])
                elif tname == "capsule":
                    res = K.capsule_capsule(p0, p1, rr, D["q0"][li], D["q1"][li], D["rad"][li])
                else:
                    res = K.capsule_cylinder(p0, p1, rr, D["c"][li], D["R"][li], D["rad"][li], D["hl"][li])
                d[m], wr[m], ws[m], nn[m] = res
        return d, wr, ws, nn, obj

    def _sanitize(self, P0, P1, r, seg, d, wr, ws, nn):
        deep = ~np.isfinite(d) | (d < -r[seg])
        bad = deep | ~np.all(np.isfinite(nn), axis=1) | (np.linalg.norm(np.nan_to_num(nn), axis=1) < 1e-12)
        for i in np.nonzero(bad)[0]:
            s = seg[i]
            v = P1[s] - P0[s]
            t = np.clip(float((ws[i] - P0[s]) @ v) / max(float(v @ v), 1e-300), 0, 1)
            axis_pt = P0[s] + t * v
            d[i], nn[i], deep[i] = sanitize(d[i], nn[i], ws[i], axis_pt, float(r[s]))
        return deep

    def _contacts(self, a, b, radius, margin, exclude=()):
        P0, P1, r, Kn, C = self._prep(a, b, radius)
        margin = float(margin)
        lo, hi = capsule_boxes(P0, P1, r)
        parts = []
        for seg, ent in self._ptab.pairs(lo, hi, C, np.full(Kn, margin), np.arange(Kn)):
            d, wr, ws, nn, obj = self._narrow(P0, P1, r, seg, ent)
            keep = ~(d >= margin)
            parts.append((seg[keep], d[keep], wr[keep], ws[keep], nn[keep], obj[keep]))
        if self._fcl is not None:
            fp = self._fcl.within(P0, P1, r, C, margin)
            parts.append((fp.seg, fp.d, fp.wr, fp.ws, fp.n, self._f_obj[fp.entry]))
        if parts:
            seg, d, wr, ws, nn, obj = (np.concatenate([p[i] for p in parts]) for i in range(6))
            wr, ws, nn = wr.reshape(-1, 3), ws.reshape(-1, 3), nn.reshape(-1, 3)
        else:
            seg, obj = np.zeros(0, int), np.zeros(0, int)
            d, wr, ws, nn = np.zeros(0), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3))
        deep = self._sanitize(P0, P1, r, seg, d, wr, ws, nn)
        # reduce several entries of one object (convex pieces) to the minimum
        if len(seg):
            order = np.lexsort((d, obj, seg))
            seg, d, wr, ws, nn, obj, deep = (x[order] for x in (seg, d, wr, ws, nn, obj, deep))
            first = np.ones(len(seg), bool)
            first[1:] = (seg[1:] != seg[:-1]) | (obj[1:] != obj[:-1])
            keep = first & (d < margin)
            seg, d, wr, ws, nn, obj, deep = (x[keep] for x in (seg, d, wr, ws, nn, obj, deep))
        excl = list(exclude)
        if excl and len(seg):
            cap = seg % C
            mask = np.ones(len(seg), bool)
            for ci, oid in excl:
                oi = self._id_index.get(oid)
                if oi is not None:
                    mask &= ~((cap == int(ci)) & (obj == oi))
            seg, d, wr, ws, nn, obj, deep = (x[mask] for x in (seg, d, wr, ws, nn, obj, deep))
        return seg, d, wr, ws, nn, obj, deep, Kn, C

    def _prim_min(self, P0, P1, r, Kn, C, cutoff):
        """Per-knot minimum over the primitive entries: (best (K,), object (K,), capsule (K,)).
        Each knot's search distance starts MIN_DISTANCE_START_M beyond its AABB lower bound
        and grows x4 until a pair closer than it is found (or ``cutoff`` is reached), so the
        work does not depend on how far the robot is from the scene. Over many knots without a
        cutoff, :meth:`_prim_min_seeded` gives the same result with fewer pairs."""
        return self._prim_min_entry(P0, P1, r, Kn, C, cutoff)[:3]

    def _prim_min_entry(self, P0, P1, r, Kn, C, cutoff):
        """:meth:`_prim_min` and the entry realising each knot's minimum (-1 where none)."""
        if len(self._ptab) and Kn >= SEED_MIN_KNOTS and not np.isfinite(cutoff):
            return self._prim_min_seeded(P0, P1, r, Kn, C)
        return self._prim_min_grow(P0, P1, r, Kn, C, cutoff)

    @staticmethod
    def _boxes(P0, P1, r, C) -> CapsuleBoxes:
        """The capsules' boxes for :meth:`AabbTable.pairs` (capsule, group and knot level)."""
        return CapsuleBoxes(*capsule_boxes(P0, P1, r), C)

    def _best_pairs(self, P0, P1, r, C, margin, knots, best, bo, bc, be, tie=None, boxes=None) -> None:
        """Fold every pair within ``margin`` (per knot, m) of the ``knots`` into the per-knot
        minimum (best, object, capsule, entry; in place). Ties go to the pair found first
        (the lower entry, then the lower capsule, as the pair blocks come). ``tie`` (K,), if
        given: set to a knot's distance where two pairs were found at that distance (a tie
        at the end when it equals ``best``). ``boxes``: :meth:`_boxes` of the capsules, if known."""
        boxes = boxes if boxes is not None else self._boxes(P0, P1, r, C)
        for seg, ent in self._ptab.pairs(boxes, None, C, margin, knots):
            d, _wr, _ws, _nn, obj = self._narrow(P0, P1, r, seg, ent)
            d = np.where(np.isfinite(d), d, -r[seg])
            k = seg // C
            order = np.lexsort((d, k))
            k_s, d_s = k[order], d[order]
            first = np.ones(len(k_s), bool)
            first[1:] = k_s[1:] != k_s[:-1]
            kk = k_s[first]
            if tie is not None:
                at = np.nonzero(first)[0]
                twin = at[(at + 1 < len(k_s))]
                twin = twin[(k_s[np.minimum(twin + 1, len(k_s) - 1)] == k_s[twin])
                            & (d_s[np.minimum(twin + 1, len(k_s) - 1)] == d_s[twin])]
                tie[k_s[twin]] = d_s[twin]
                again = d_s[first] == best[kk]
                tie[kk[again]] = best[kk[again]]
            better = d_s[first] < best[kk]
            best[kk[better]] = d_s[first][better]
            bo[kk[better]] = obj[order][first][better]
            bc[kk[better]] = (seg[order][first] % C)[better]
            be[kk[better]] = ent[order][first][better]

    def _prim_min_seeded(self, P0, P1, r, Kn, C):
        """:meth:`_prim_min_grow` without a cutoff, the same result: the knots every
        :data:`SEED_STRIDE` are searched first (by this same method when they are many, else
        by the growing search); each knot's distance is then at most that
        of the nearest pair (entry, capsule) of the seeded knots on either side, evaluated at
        this knot; with that bound (a little slack added) as its margin, one pass over the
        pairs within it finds the minimum and its pair; where pairs tie at the minimum, the
        one the growing search meets first (:meth:`_break_ties`). A knot the pass leaves
        unresolved is searched the growing way. (The result does not depend on the seeds:
        any real pair's distance bounds a knot's minimum from above.) Returns (best, object,
        capsule, entry)."""
        seeds = np.unique(np.r_[np.arange(0, Kn, SEED_STRIDE), Kn - 1])
        rows = (seeds[:, None] * C + np.arange(C)[None, :]).ravel()
        _, _, s_cap, s_ent = self._prim_min_entry(P0[rows], P1[rows], r[rows], len(seeds), C, np.inf)
        # each knot's bound: the seed pairs of the seeded knots at or before and at or after it
        ks = np.arange(Kn)
        before = np.searchsorted(seeds, ks, side="right") - 1
        after = np.searchsorted(seeds, ks, side="left")
        knot = np.repeat(ks, 2)
        pick = np.stack([before, after], axis=1).ravel()
        ok = s_ent[pick] >= 0
        knot, pick = knot[ok], pick[ok]
        bound = np.full(Kn, np.inf)
        if len(knot):
            seg = knot * C + s_cap[pick]
            d = self._narrow(P0, P1, r, seg, s_ent[pick])[0]
            d = np.where(np.isfinite(d), d, -r[seg])
            np.minimum.at(bound, knot, d)
        rel, abs_ = _SEED_SLACK
        margin = bound + rel * np.abs(bound) + abs_
        best, tie = np.full(Kn, np.inf), np.full(Kn, np.nan)
        bo, bc, be = np.full(Kn, -1), np.full(Kn, -1), np.full(Kn, -1)
        known = np.nonzero(np.isfinite(margin))[0]
        boxes = self._boxes(P0, P1, r, C)
        self._best_pairs(P0, P1, r, C, margin, known, best, bo, bc, be, tie, boxes=boxes)
        tied = np.nonzero((tie == best) & (best <= margin))[0]
        if len(tied):
            self._break_ties(P0, P1, r, C, margin, tied, best, bo, bc, be, boxes)
        left = np.nonzero(~(best <= margin))[0]  # no bound, or (never expected) nothing within it
        if len(left):
            rows = (left[:, None] * C + np.arange(C)[None, :]).ravel()
            b2, o2, c2, e2 = self._prim_min_grow(P0[rows], P1[rows], r[rows], len(left), C, np.inf)
            best[left], bo[left], bc[left], be[left] = b2, o2, c2, e2
        return best, bo, bc, be

    def _lower_bound(self, lo, hi, klo, khi, C):
        """Per knot, the AABB lower bound of its distance to the primitives (m): its box's gap,
        and for a knot farther than MIN_DISTANCE_START_M its capsules' boxes' smallest gap."""
        lb = self._ptab.nearest_gap(klo, khi)
        far = np.nonzero(lb > MIN_DISTANCE_START_M)[0]
        if len(far):
            # a knot's box is loose around a long robot: bound far knots capsule by capsule
            rows = (far[:, None] * C + np.arange(C)[None, :]).ravel()
            lb[far] = self._ptab.nearest_gap(lo[rows], hi[rows]).reshape(len(far), C).min(axis=1)
        return lb

    def _break_ties(self, P0, P1, r, C, margin, knots, best, bo, bc, be, boxes) -> None:
        """For ``knots`` where several pairs are at the minimum distance ``best``: the pair the
        growing search reports (in place in bo, bc, be). It meets them in the order of its steps
        (a pair enters the first step whose margin, the knot's lower bound + 0.05 m x 4^i,
        holds its box gap), then of its pair blocks (entry, then capsule), and keeps the first.

        The lower bound is :meth:`_lower_bound`'s: the knot box's gap, and for a far knot the
        smallest capsule box gap, which is the smallest among the pairs within ``margin``
        (the tied pairs are among them, and a smaller gap is within the margin too)."""
        lb = np.full(len(best), np.nan)
        lb[knots] = self._ptab.nearest_gap(boxes.knot_lo[knots], boxes.knot_hi[knots])
        cap_gap = np.full(len(best), np.inf)
        hits = []
        for seg, ent, gap in self._ptab.pairs(boxes, None, C, margin, knots, with_gap=True):
            k = seg // C
            np.minimum.at(cap_gap, k, gap)
            d, _wr, _ws, _nn, obj = self._narrow(P0, P1, r, seg, ent)
            d = np.where(np.isfinite(d), d, -r[seg])
            hit = np.nonzero(d == best[k])[0]
            hits.append((seg[hit], ent[hit], obj[hit], k[hit], gap[hit]))
        far = knots[lb[knots] > MIN_DISTANCE_START_M]
        lb[far] = cap_gap[far]
        seg, ent, obj, k, gap = (np.concatenate([h[i] for h in hits]) for i in range(5))
        step = np.full(len(seg), -1)
        delta = np.full(len(seg), MIN_DISTANCE_START_M)
        i = 0
        while (step < 0).any():
            step[(step < 0) & (gap <= lb[k] + delta)] = i
            delta *= 4.0
            i += 1
        n_ent = len(self._ptab)
        kval = (step * n_ent + ent) * C + seg % C  # (step, entry, capsule) of a pair, as one number
        order = np.lexsort((kval, k))
        k_s = k[order]
        first = np.ones(len(k_s), bool)
        first[1:] = k_s[1:] != k_s[:-1]
        kk = k_s[first]
        bo[kk] = obj[order][first]
        bc[kk] = (seg[order][first] % C)
        be[kk] = ent[order][first]

    def _prim_min_grow(self, P0, P1, r, Kn, C, cutoff):
        """The growing search of :meth:`_prim_min`: (best, object, capsule, entry), per knot."""
        best = np.full(Kn, np.inf)
        bo = np.full(Kn, -1)
        bc = np.full(Kn, -1)
        be = np.full(Kn, -1)
        if len(self._ptab) == 0 or Kn == 0:
            return best, bo, bc, be
        boxes = self._boxes(P0, P1, r, C)
        klo, khi = boxes.knot_lo, boxes.knot_hi
        lb = self._lower_bound(boxes.lo, boxes.hi, klo, khi, C)
        ext = np.linalg.norm(khi - klo, axis=1)
        delta = np.full(Kn, MIN_DISTANCE_START_M)
        unresolved = lb < cutoff
        while unresolved.any():
            m = np.minimum(lb + delta, cutoff)
            knots = np.nonzero(unresolved)[0]
            self._best_pairs(P0, P1, r, C, m, knots, best, bo, bc, be, boxes=boxes)
            done = (best < m) | (m >= cutoff) | (delta > self._diag + ext + 1.0)
            unresolved &= ~done
            delta *= 4.0
        return best, bo, bc, be

    # ------------------------------------------------------------------ public API
    def query(
        self,
        a: np.ndarray,
        b: np.ndarray,
        radius: np.ndarray | float,
        margin: float,
        exclude: Iterable[tuple[int, str]] = (),
    ) -> ContactBatch:
        """All (knot, capsule, object) pairs with signed distance < ``margin`` (metres).

        ``a``, ``b``: (K, C, 3) capsule axis endpoints (world, metres); ``radius``: (C,) or (K, C)
        metres; ``exclude``: (capsule index, object id) pairs to skip (allowed contacts).  Rows
        are sorted by (knot, capsule, object index)."""
        seg, d, wr, ws, nn, obj, deep, Kn, C = self._contacts(a, b, radius, margin, exclude)
        return ContactBatch(
            knot=seg // C if len(seg) else np.zeros(0, int),
            capsule=seg % C if len(seg) else np.zeros(0, int),
            distance=d,
            witness_robot=wr,
            witness_scene=ws,
            normal=nn,
            object_index=obj,
            object_ids=list(self.object_ids),
            attachable=self.attachable[obj] if len(obj) else np.zeros(0, bool),
            deep=deep,
        )

    def min_distance(
        self,
        a: np.ndarray,
        b: np.ndarray,
        radius: np.ndarray | float,
        cutoff: float = np.inf,
        return_argmin: bool = False,
    ):
        """Per-knot minimum signed distance (K,) over capsules and objects, metres.  Values
        >= ``cutoff`` may be reported as ``cutoff``; an empty scene gives ``cutoff`` (inf).
        With ``return_argmin``, also returns (object_index (K,), capsule (K,)), -1 where none
        was found below the search radius."""
        P0, P1, r, Kn, C = self._prep(a, b, radius)
        cutoff = float(cutoff)
        best, bo, bc = self._prim_min(P0, P1, r, Kn, C, cutoff)
        if self._fcl is not None and Kn:
            fp = self._fcl.nearest(P0, P1, r, C, np.arange(Kn), np.minimum(best, cutoff))
            if len(fp.seg):
                d = np.where(np.isfinite(fp.d), fp.d, -r[fp.seg])
                k = fp.seg // C
                order = np.lexsort((fp.entry, fp.seg, d, k))
                k_s = k[order]
                first = np.ones(len(k_s), bool)
                first[1:] = k_s[1:] != k_s[:-1]
                kk = k_s[first]
                d_f = d[order][first]
                better = d_f < best[kk]
                best[kk[better]] = d_f[better]
                bo[kk[better]] = self._f_obj[fp.entry[order][first]][better]
                bc[kk[better]] = (fp.seg[order][first] % C)[better]
        out = np.minimum(best, cutoff)
        if return_argmin:
            return out, bo, bc
        return out

    def in_collision(self, a: np.ndarray, b: np.ndarray, radius: np.ndarray | float, margin: float = 0.0) -> np.ndarray:
        """(K,) bool: does any capsule of the knot have clearance < ``margin`` (metres)?"""
        seg, d, *_rest, Kn, C = self._contacts(a, b, radius, margin)
        out = np.zeros(Kn, bool)
        out[seg // C] = True
        return out


__all__ = ["CollisionWorld", "ContactBatch"]
