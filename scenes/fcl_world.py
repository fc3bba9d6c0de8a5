"""FCL broad phase for the scene's mesh pieces and cones.  World frame, metres.

The scene's fcl objects (convex pieces, surface BVHs, cones) are built once and registered in
one python-fcl ``DynamicAABBTreeCollisionManager``.  A query puts the robot capsules of a
batch of knots in a second manager and runs one manager-vs-manager ``distance`` call: FCL's
tree traversal hands the Python callback only the (capsule, object) pairs whose AABBs lie
closer than the distance the callback returns, and the callback runs the narrow phase with the
python-fcl workarounds of :mod:`scenes.fcl_adapter` on exactly those pairs.

Callback objects are fresh wrappers (python-fcl #87), so pairs are identified by our own maps:
every scene object is placed by a translation unique to it (its geometry is stored relative to
its AABB centre) and every robot capsule by its centre, so ``getTranslation()`` names the pair;
where a translation is shared, the geometry objects that ``fcl.distance`` reports in its
result (``DistanceResult.o1/o2``, the very Python objects registered here) decide.  FCL
calls back leaf pairs whose *parents'* boxes are close enough, so the callback first tests the
pair's own AABB gap and skips the narrow phase when it cannot matter.

Convention: d signed (negative = penetrating), unit normal from obstacle to robot, witnesses in
the world frame (see :mod:`scenes.collision`).
"""

from __future__ import annotations

from dataclasses import dataclass

import fcl
import numpy as np

from .fcl_adapter import LOWER_BOUND_SLACK_M, capsule_vs_fcl

_REQ = fcl.DistanceRequest(enable_nearest_points=True, enable_signed_distance=True)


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


def capsule_frames(P0: np.ndarray, P1: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Vectorised capsule placement: centres (N, 3), lengths (N,) and the quaternions
    [w, x, y, z] (N, 4) of the smallest rotation taking local +z onto P1 - P0 (world, m)."""
    v = P1 - P0
    L = np.linalg.norm(v, axis=1)
    u = v / np.maximum(L, 1e-300)[:, None]
    q = np.stack([1.0 + u[:, 2], -u[:, 1], u[:, 0], np.zeros(len(u))], axis=1)
    flip = u[:, 2] < -1 + 1e-12  # z -> -z: half turn about x
    q[flip] = [0.0, 1.0, 0.0, 0.0]
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return 0.5 * (P0 + P1), L, q


def _key(t: np.ndarray) -> bytes:
    return np.ascontiguousarray(t, dtype=float).tobytes()


def _unique_keys(keys: list[bytes], values: list[int]) -> dict[bytes, int]:
    """key -> value, leaving out keys that occur more than once (ambiguous)."""
    out: dict[bytes, int] = {}
    dup: set[bytes] = set()
    for k, v in zip(keys, values, strict=True):
        if k in out:
            dup.add(k)
        out[k] = v
    for k in dup:
        del out[k]
    return out


def _gap2(alo, ahi, blo, bhi) -> float:
    """Squared Euclidean gap of two boxes given as 3-tuples (m^2); 0 when they meet."""
    g = 0.0
    for i in range(3):
        x = blo[i] - ahi[i]
        y = alo[i] - bhi[i]
        x = x if x > y else y
        if x > 0.0:
            g += x * x
    return g


class RobotObjects:
    """fcl objects of robot capsules (world frame, metres), made in one pass; a capsule shorter
    than 1e-9 m becomes a sphere.  ``geom_index`` maps ``id(geometry)`` to the capsule row,
    ``keys[j]`` is the translation key of object j."""

    def __init__(self, P0: np.ndarray, P1: np.ndarray, r: np.ndarray, rows: np.ndarray) -> None:
        c, L, q = capsule_frames(P0[rows], P1[rows])
        self.rows = rows
        self.objects: list[fcl.CollisionObject] = []
        self.is_sphere: list[bool] = []
        self.geom_index: dict[int, int] = {}
        self._geoms = []
        row_list = rows.tolist()
        rad = r[rows].tolist()
        length = L.tolist()
        quat = q.tolist()
        c = np.ascontiguousarray(c, dtype=float)
        for j, s in enumerate(row_list):
            sphere = length[j] < 1e-9
            g = fcl.Sphere(rad[j]) if sphere else fcl.Capsule(rad[j], length[j])
            # translation-only Transform + setQuatRotation: same pose, a third of the cost
            o = fcl.CollisionObject(g, fcl.Transform(c[j]))
            if not sphere:
                o.setQuatRotation(quat[j])
            self._geoms.append(g)
            self.geom_index[id(g)] = s
            self.objects.append(o)
            self.is_sphere.append(sphere)
        raw = c.tobytes()
        self.keys = [raw[24 * j:24 * j + 24] for j in range(len(row_list))]  # == _key(getTranslation())
        lo = (np.minimum(P0[rows], P1[rows]) - r[rows][:, None]).tolist()
        hi = (np.maximum(P0[rows], P1[rows]) + r[rows][:, None]).tolist()
        self.box = dict(zip(row_list, zip(lo, hi, strict=True), strict=True))
        self._local = {s: j for j, s in enumerate(row_list)}

    def robot(self, seg: int) -> tuple[fcl.CollisionObject, bool]:
        """(fcl object, is_sphere) of capsule row ``seg``."""
        j = self._local[seg]
        return self.objects[j], self.is_sphere[j]

    def key_map(self, sel: slice) -> dict[bytes, int]:
        """Translation key -> capsule row for the objects ``sel`` (unique keys only)."""
        return _unique_keys(self.keys[sel], self.rows[sel].tolist())

    def manager(self, sel: slice | None = None) -> fcl.DynamicAABBTreeCollisionManager:
        """A broad-phase manager holding these objects (or the slice ``sel`` of them)."""
        m = fcl.DynamicAABBTreeCollisionManager()
        m.registerObjects(self.objects if sel is None else self.objects[sel])
        m.setup()
        return m


class FclScene:
    """The scene's fcl entries in one DynamicAABBTreeCollisionManager, built once.

    ``objects[i]`` is an fcl CollisionObject placed in the world frame; ``surface[i]`` marks a
    BVH surface (mesh workarounds), ``verts[i]`` the world hull vertices of a convex piece (safe
    lower bound), None otherwise; ``lo``/``hi`` (N, 3) their world AABBs (metres)."""

    def __init__(self, objects: list[fcl.CollisionObject], geoms: list, surface: list[bool],
                 verts: list[np.ndarray | None], lo: np.ndarray, hi: np.ndarray) -> None:
        self.objects = objects
        self.surface = surface
        self.verts = verts
        self._geoms = geoms
        self.geom_index = {id(g): i for i, g in enumerate(geoms)}
        self.key_index = _unique_keys([_key(o.getTranslation()) for o in objects], list(range(len(objects))))
        self.box = list(zip(np.asarray(lo, float).tolist(), np.asarray(hi, float).tolist(), strict=True))
        self.manager = fcl.DynamicAABBTreeCollisionManager()
        self.manager.registerObjects(objects)
        self.manager.setup()

    def __len__(self) -> int:
        return len(self.objects)

    # ------------------------------------------------------------------ narrow phase
    def pair(self, P0: np.ndarray, P1: np.ndarray, r: np.ndarray, seg: int, entry: int,
             robot: tuple[fcl.CollisionObject, bool] | None = None, raw=None):
        """Narrow phase of one (capsule row, entry) pair with all workarounds:
        (d, w_robot, w_scene, n).  ``robot``/``raw``: see :func:`capsule_vs_fcl`."""
        return capsule_vs_fcl(P0[seg], P1[seg], float(r[seg]), self.objects[entry], self.surface[entry],
                              self.verts[entry], robot, raw)

    def _identify(self, o1, o2, robots: RobotObjects, keys: dict[bytes, int]):
        """(capsule row, entry, raw) of a callback pair.  ``raw`` is the raw fcl result with the
        robot first when it had to be computed to identify the pair, else None."""
        seg = keys.get(_key(o1.getTranslation()))
        if seg is not None:
            ent = self.key_index.get(_key(o2.getTranslation()))
            if ent is not None:
                return seg, ent, None
        res = fcl.DistanceResult()
        fcl.distance(o1, o2, _REQ, res)
        g1, g2 = id(res.o1), id(res.o2)
        seg = robots.geom_index.get(g1, robots.geom_index.get(g2))
        ent = self.geom_index.get(g2, self.geom_index.get(g1))
        if seg is None or ent is None:
            raise RuntimeError("fcl broad phase: cannot identify a callback pair")
        return seg, ent, None

    def _callback_pair(self, o1, o2, robots: RobotObjects, keys: dict[bytes, int], P0, P1, r, thr: float):
        """(capsule row, entry, d, w_robot, w_scene, n) of a callback pair, or None when the
        pair's own AABB gap is >= ``thr`` (m) and it cannot matter."""
        seg, ent, raw = self._identify(o1, o2, robots, keys)
        alo, ahi = robots.box[seg]
        blo, bhi = self.box[ent]
        if thr > 0.0 and _gap2(alo, ahi, blo, bhi) >= thr * thr:
            return None
        return (seg, ent, *self.pair(P0, P1, r, seg, ent, robots.robot(seg), raw))

    # ------------------------------------------------------------------ queries
    def within(self, P0: np.ndarray, P1: np.ndarray, r: np.ndarray, rows: np.ndarray, margin: float,
               chunk: int = 8192) -> FclPairs:
        """All (capsule row, entry) pairs among ``rows`` with signed distance < ``margin`` (m).
        One manager-vs-manager call per ``chunk`` capsules (bounded memory); FCL prunes every
        pair whose AABB gap is >= margin + LOWER_BOUND_SLACK_M (so that it drops no pair whose
        reported convex lower bound could still fall below the margin)."""
        out: list = []
        thr = float(margin)
        fcl_thr = max(thr, 0.0) + LOWER_BOUND_SLACK_M
        for k0 in range(0, len(rows), chunk):
            robots = RobotObjects(P0, P1, r, rows[k0:k0 + chunk])
            keys = robots.key_map(slice(None))
            mgr = robots.manager()

            def cb(o1, o2, _data, robots=robots, keys=keys):
                row = self._callback_pair(o1, o2, robots, keys, P0, P1, r, fcl_thr)
                if row is not None and row[2] < thr:
                    out.append(row)
                return False, fcl_thr

            mgr.distance(self.manager, None, cb)
        return FclPairs.from_rows(out)

    def nearest(self, P0: np.ndarray, P1: np.ndarray, r: np.ndarray, C: int, knots: np.ndarray,
                upper: np.ndarray) -> FclPairs:
        """Per knot, the pairs that can realise the knot's minimum: one manager-vs-manager call
        per knot whose callback returns the best distance found so far (never below 0: AABB
        gaps are >= 0, a penetrating pair must not prune the other overlapping ones; plus
        LOWER_BOUND_SLACK_M), so FCL only hands over pairs whose AABB gap is below it.  The running minimum starts at
        ``upper[k]`` (a known upper bound, e.g. from the primitives), lowered by the exact
        distance of the pair that realised the previous knot's minimum (dense trajectories
        move little between knots).  Returns every evaluated pair whose distance is at most
        its knot's running bound; the smallest per knot is the knot's minimum."""
        out: list = []
        segs = (knots[:, None] * C + np.arange(C)[None, :]).ravel()
        chunk = max(1, 8192 // max(C, 1))
        prev: tuple[int, int] | None = None  # (capsule index, entry) of the last knot's minimum
        for k0 in range(0, len(knots), chunk):
            kk = knots[k0:k0 + chunk]
            robots = RobotObjects(P0, P1, r, segs[k0 * C:(k0 + len(kk)) * C])
            for j, k in enumerate(kk.tolist()):
                sel = slice(j * C, (j + 1) * C)
                best = [float(upper[k])]
                found: list = [None]
                if prev is not None:
                    seg = k * C + prev[0]
                    row = (seg, prev[1], *self.pair(P0, P1, r, seg, prev[1], robots.robot(seg)))
                    if row[2] <= best[0]:
                        best[0] = row[2]
                        found[0] = row
                        out.append(row)
                keys = robots.key_map(sel)
                mgr = robots.manager(sel)

                def cb(o1, o2, _data, best=best, found=found, robots=robots, keys=keys):
                    thr = max(best[0], 0.0) + LOWER_BOUND_SLACK_M
                    row = self._callback_pair(o1, o2, robots, keys, P0, P1, r, thr)
                    if row is not None and row[2] <= best[0]:
                        best[0] = row[2]
                        found[0] = row
                        out.append(row)
                    return False, max(best[0], 0.0) + LOWER_BOUND_SLACK_M

                mgr.distance(self.manager, None, cb)
                prev = (found[0][0] % C, found[0][1]) if found[0] is not None else None
        return FclPairs.from_rows(out)
