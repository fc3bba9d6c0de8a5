"""Brute-force reference for :class:`scenes.collision.CollisionWorld`: every capsule against
every entry through the same narrow phase, no broad phase, no pruning.  World frame, metres.

Slow on purpose (a Python loop over every capsule-mesh pair); used by tests and by
``bench/bench_mesh.py`` to check and to time the broad phase.
"""

from __future__ import annotations

import numpy as np

from .collision import NARROW_BLOCK, CollisionWorld
from .fcl_world import RobotObjects


def all_pairs(world: CollisionWorld, a: np.ndarray, b: np.ndarray, radius) -> tuple[np.ndarray, ...]:
    """Signed distance of every (capsule row, object): returns (d (K*C, N_obj), K, C), the
    minimum over an object's pieces, +inf for an object with no entry.  Metres."""
    P0, P1, r, Kn, C = world._prep(a, b, radius)
    n_obj = len(world.object_ids)
    D = np.full((Kn * C, n_obj), np.inf)
    n_p = len(world._ptab)
    if n_p:
        seg_all = np.repeat(np.arange(Kn * C), n_p)
        ent_all = np.tile(np.arange(n_p), Kn * C)
        for i in range(0, len(seg_all), NARROW_BLOCK):
            seg, ent = seg_all[i:i + NARROW_BLOCK], ent_all[i:i + NARROW_BLOCK]
            d, _wr, _ws, _n, obj = world._narrow(P0, P1, r, seg, ent)
            d = np.where(np.isfinite(d), d, -r[seg])
            np.minimum.at(D, (seg, obj), d)
    fs = world._fcl
    if fs is not None:
        robots = RobotObjects(P0, P1, r)
        for seg in range(Kn * C):
            rob = robots.robot(seg)
            for e in range(len(fs)):
                d = fs.pair(P0, P1, r, seg, e, rob)[0]
                d = d if np.isfinite(d) else -r[seg]
                o = world._f_obj[e]
                if d < D[seg, o]:
                    D[seg, o] = d
    return D, Kn, C


def min_distance(world: CollisionWorld, a: np.ndarray, b: np.ndarray, radius) -> tuple[np.ndarray, np.ndarray,
                                                                                         np.ndarray]:
    """Brute-force per-knot minimum (K,), its object index (K,) and capsule (K,)."""
    D, Kn, C = all_pairs(world, a, b, radius)
    if D.shape[1] == 0:
        return np.full(Kn, np.inf), np.full(Kn, -1), np.full(Kn, -1)
    Dk = D.reshape(Kn, C * D.shape[1])
    flat = np.argmin(Dk, axis=1)
    best = Dk[np.arange(Kn), flat]
    cap, obj = np.divmod(flat, D.shape[1])
    return best, obj, cap


def query_pairs(world: CollisionWorld, a: np.ndarray, b: np.ndarray, radius, margin: float) -> np.ndarray:
    """Brute-force (knot, capsule, object, distance) rows with distance < margin, sorted
    like :meth:`CollisionWorld.query` (by knot, capsule, object).  Array (M, 4)."""
    D, Kn, C = all_pairs(world, a, b, radius)
    seg, obj = np.nonzero(D < margin)
    return np.column_stack([seg // C, seg % C, obj, D[seg, obj]])
