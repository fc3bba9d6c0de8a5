"""Collision world: batched signed distance between robot capsule chains and a Scene.

World frame, metres.  Sign convention: d signed (negative = penetrating); the normal is a
unit vector pointing FROM the obstacle TO the robot; ``witness_robot`` lies on the capsule
surface, ``witness_scene`` on the obstacle, and ``witness_robot - witness_scene = d * normal``.

Backend: boxes, spheres, capsules and cylinders use the exact vectorised kernels of
:mod:`scenes.kernels` (python-fcl's GJK over-estimates capsule-box distance, collision.md
§2); convex mesh pieces and cones use python-fcl (``fcl.Convex``) through
:mod:`scenes.fcl_adapter`, non-solid meshes a surface BVH with the documented workarounds.
A numpy AABB broad phase (per knot, then per capsule, inflated by the margin) discards far
objects before any narrow-phase work.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

import fcl
import numpy as np

from . import kernels as K
from .fcl_adapter import capsule_vs_fcl, mesh_to_bvh, mesh_to_convex, sanitize
from .model import Scene

_TYPES = ("box", "sphere", "capsule", "cylinder", "fcl")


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


@dataclass
class _Entries:
    obj: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    data: dict


class CollisionWorld:
    """Collision queries of robot capsule chains against a scene (world frame, metres)."""

    def __init__(self, scene: Scene) -> None:
        self.scene = scene
        self.object_ids = [o.id for o in scene.objects]
        self.attachable = np.array([bool(o.attachable) for o in scene.objects], dtype=bool)
        self._id_index = {oid: i for i, oid in enumerate(self.object_ids)}
        ent: dict[str, dict[str, list]] = {t: {"obj": [], "lo": [], "hi": []} for t in _TYPES}
        for i, o in enumerate(scene.objects):
            R = o.pose.rotation
            c = o.pose.position_m
            lo, hi = o.bounds() if o.shape != "mesh" else (None, None)
            if o.shape == "box":
                e = ent["box"]
                e.setdefault("c", []).append(c)
                e.setdefault("R", []).append(R)
                e.setdefault("h", []).append(0.5 * o.size)
            elif o.shape == "sphere":
                e = ent["sphere"]
                e.setdefault("c", []).append(c)
                e.setdefault("rad", []).append(float(o.radius))
            elif o.shape == "capsule":
                e = ent["capsule"]
                hl = 0.5 * float(o.length)
                e.setdefault("q0", []).append(c - hl * R[:, 2])
                e.setdefault("q1", []).append(c + hl * R[:, 2])
                e.setdefault("rad", []).append(float(o.radius))
            elif o.shape == "cylinder":
                e = ent["cylinder"]
                e.setdefault("c", []).append(c)
                e.setdefault("R", []).append(R)
                e.setdefault("rad", []).append(float(o.radius))
                e.setdefault("hl", []).append(0.5 * float(o.length))
            elif o.shape == "cone":
                e = ent["fcl"]
                # fcl.Cone is centred on its local origin, axis z
                e.setdefault("o", []).append(
                    fcl.CollisionObject(fcl.Cone(float(o.radius), float(o.length)), fcl.Transform(R, c))
                )
                e.setdefault("surface", []).append(False)
                e.setdefault("verts", []).append(None)
            elif o.shape == "mesh":
                e = ent["fcl"]
                pieces = o.convex_pieces if (o.solid and o.convex_pieces) else [o.mesh]
                for pc in pieces:
                    surf = not (o.solid and o.convex_pieces)
                    geom = mesh_to_bvh(pc) if surf else mesh_to_convex(pc)
                    e.setdefault("o", []).append(fcl.CollisionObject(geom, fcl.Transform()))
                    e.setdefault("surface", []).append(surf)
                    e.setdefault("verts", []).append(None if surf else np.asarray(pc.vertices, float))
                    e["obj"].append(i)
                    e["lo"].append(pc.bounds[0])
                    e["hi"].append(pc.bounds[1])
                continue
            else:
                raise ValueError(f"unsupported shape {o.shape}")
            e["obj"].append(i)
            e["lo"].append(lo)
            e["hi"].append(hi)
        self._ent: dict[str, _Entries] = {}
        for t, e in ent.items():
            if not e["obj"]:
                continue
            data = {
                k: (np.asarray(v, float) if k not in ("o", "surface", "verts") else v)
                for k, v in e.items()
                if k not in ("obj", "lo", "hi")
            }
            self._ent[t] = _Entries(
                np.asarray(e["obj"], int), np.asarray(e["lo"], float), np.asarray(e["hi"], float), data
            )
        # all-entry AABB table for the broad phase
        self._all_lo = np.concatenate([x.lo for x in self._ent.values()]) if self._ent else np.zeros((0, 3))
        self._all_hi = np.concatenate([x.hi for x in self._ent.values()]) if self._ent else np.zeros((0, 3))
        self._all_type = (
            np.concatenate([np.full(len(x.obj), j) for j, x in enumerate(self._ent.values())])
            if self._ent
            else np.zeros(0, int)
        )
        self._all_local = (
            np.concatenate([np.arange(len(x.obj)) for x in self._ent.values()]) if self._ent else np.zeros(0, int)
        )
        self._type_names = list(self._ent.keys())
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
        """(seg, entry) candidate pairs whose AABBs (capsule inflated by r + margin) overlap."""
        if len(self._all_lo) == 0 or len(P0) == 0:
            return np.zeros(0, int), np.zeros(0, int)
        lo = np.minimum(P0, P1) - (r + margin)[:, None]
        hi = np.maximum(P0, P1) + (r + margin)[:, None]
        lo_k = lo.reshape(Kn, C, 3).min(axis=1)
        hi_k = hi.reshape(Kn, C, 3).max(axis=1)
        kk, ee = np.nonzero(
            np.all((lo_k[:, None, :] <= self._all_hi[None]) & (hi_k[:, None, :] >= self._all_lo[None]), axis=2)
        )
        if seg_mask is not None:
            keep = seg_mask.reshape(Kn, C).any(axis=1)[kk]
            kk, ee = kk[keep], ee[keep]
        if len(kk) == 0:
            return np.zeros(0, int), np.zeros(0, int)
        seg = (kk[:, None] * C + np.arange(C)[None, :]).ravel()
        ent = np.repeat(ee, C)
        ok = np.all((lo[seg] <= self._all_hi[ent]) & (hi[seg] >= self._all_lo[ent]), axis=1)
        if seg_mask is not None:
            ok &= seg_mask[seg]
        return seg[ok], ent[ok]

    def _narrow(self, P0, P1, r, seg, ent):
        n = len(seg)
        d = np.empty(n)
        wr = np.empty((n, 3))
        ws = np.empty((n, 3))
        nn = np.empty((n, 3))
        obj = np.empty(n, int)
        types = self._all_type[ent]
        local = self._all_local[ent]
        for j, tname in enumerate(self._type_names):
            m = np.nonzero(types == j)[0]
            if len(m) == 0:
                continue
            E = self._ent[tname]
            li = local[m]
            s = seg[m]
            p0, p1, rr = P0[s], P1[s], r[s]
            D = E.data
            if tname == "box":
                res = K.capsule_box(p0, p1, rr, D["c"][li], D["R"][li], D["h"][li])
            elif tname == "sphere":
                res = K.capsule_sphere(p0, p1, rr, D["c"][li], D["rad"][li])
            elif tname == "capsule":
                res = K.capsule_capsule(p0, p1, rr, D["q0"][li], D["q1"][li], D["rad"][li])
            elif tname == "cylinder":
                res = K.capsule_cylinder(p0, p1, rr, D["c"][li], D["R"][li], D["rad"][li], D["hl"][li])
            else:
                out = [
                    capsule_vs_fcl(p0[k], p1[k], float(rr[k]), D["o"][li[k]], D["surface"][li[k]], D["verts"][li[k]])
                    for k in range(len(m))
                ]
                res = (
                    np.array([o[0] for o in out]),
                    np.array([o[1] for o in out]).reshape(-1, 3),
                    np.array([o[2] for o in out]).reshape(-1, 3),
                    np.array([o[3] for o in out]).reshape(-1, 3),
                )
            d[m], wr[m], ws[m], nn[m] = res
            obj[m] = E.obj[li]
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
        seg, ent = self._broad(P0, P1, r, Kn, C, float(margin))
        d, wr, ws, nn, obj = self._narrow(P0, P1, r, seg, ent)
        deep = self._sanitize(P0, P1, r, seg, d, wr, ws, nn)
        # reduce several entries of one object (convex pieces) to the minimum
        if len(seg):
            order = np.lexsort((d, obj, seg))
            seg, d, wr, ws, nn, obj, deep = (
                seg[order],
                d[order],
                wr[order],
                ws[order],
                nn[order],
                obj[order],
                deep[order],
            )
            first = np.ones(len(seg), bool)
            first[1:] = (seg[1:] != seg[:-1]) | (obj[1:] != obj[:-1])
            keep = first & (d < margin)
            seg, d, wr, ws, nn, obj, deep = (
                seg[keep],
                d[keep],
                wr[keep],
                ws[keep],
                nn[keep],
                obj[keep],
                deep[keep],
            )
        excl = list(exclude)
        if excl and len(seg):
            cap = seg % C
            mask = np.ones(len(seg), bool)
            for ci, oid in excl:
                oi = self._id_index.get(oid)
                if oi is not None:
                    mask &= ~((cap == int(ci)) & (obj == oi))
            seg, d, wr, ws, nn, obj, deep = (
                seg[mask],
                d[mask],
                wr[mask],
                ws[mask],
                nn[mask],
                obj[mask],
                deep[mask],
            )
        return seg, d, wr, ws, nn, obj, deep, Kn, C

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
        best = np.full(Kn, np.inf)
        bo = np.full(Kn, -1)
        bc = np.full(Kn, -1)
        unresolved = np.ones(Kn, bool)
        m = min(0.05, cutoff) if np.isfinite(cutoff) else 0.05
        limit = min(cutoff, 2 * self._diag + 1.0 + float(np.max(np.linalg.norm(P0, axis=1), initial=0.0)))
        while unresolved.any() and len(self._all_lo):
            mask = np.repeat(unresolved, C)
            seg, ent = self._broad(P0, P1, r, Kn, C, m, seg_mask=mask)
            if len(seg):
                d, wr, ws, nn, obj = self._narrow(P0, P1, r, seg, ent)
                d = np.where(np.isfinite(d), d, -r[seg])
                k = seg // C
                order = np.lexsort((d, k))
                k_s, d_s = k[order], d[order]
                first = np.ones(len(k_s), bool)
                first[1:] = k_s[1:] != k_s[:-1]
                kk = k_s[first]
                better = d_s[first] < best[kk]
                best[kk[better]] = d_s[first][better]
                bo[kk[better]] = obj[order][first][better]
                bc[kk[better]] = (seg[order][first] % C)[better]
            unresolved &= ~(best < m)
            if m >= limit:
                break
            m = min(m * 4.0, limit)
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
