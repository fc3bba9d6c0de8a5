"""Clearance of capsule chains to the scene's fcl entries, exact where it matters.

World frame, m. For configurations (F) of capsules (C) and entries (N) the check needs (a)
every pair closer than its object's required distance (the clearance rule) and (b) the
smallest clearance per object kind over all configurations (the figures). The AABB gap of a
capsule and an entry is a lower bound on their distance, so a pair whose gap is at least
both its required distance and the best clearance of its kind found so far cannot change
either answer and is never given to fcl. In each block of configurations the pair of smallest gap of
each kind is evaluated first, then the pairs below the threshold in ascending order of gap.
Excused pairs (allowed contacts: capsule, entry, from a configuration on) are skipped.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from planner.independent.shapes_fcl import Entry, robot_capsule, signed_distance

CHUNK = 256          # configurations per block of AABB gaps


@dataclass
class Closest:
    distance: float = np.inf
    config: int = -1
    capsule: int = -1
    object_id: str | None = None


@dataclass
class ClearanceResult:
    """Per kind its closest pair; ``too_close``: (config, capsule, object id, distance m,
    required m) of every evaluated pair below its required distance less the tolerance."""

    by_kind: dict[str, Closest] = field(default_factory=dict)
    too_close: list[tuple[int, int, str, float, float]] = field(default_factory=list)
    pairs_evaluated: int = 0

    def overall(self) -> Closest:
        return min(self.by_kind.values(), key=lambda c: c.distance, default=Closest())


@dataclass(frozen=True)
class Excused:
    """Pairs (capsule index, entry index) excused from configuration ``first`` on."""

    pairs: frozenset[tuple[int, int]] = frozenset()
    first: int = 0


def _gaps2(A: np.ndarray, B: np.ndarray, r: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """(f, C, N) squared Euclidean gaps (m^2) between the capsules' AABBs and the entries' AABBs."""
    clo = np.minimum(A, B) - r[..., None]
    chi = np.maximum(A, B) + r[..., None]
    out = np.zeros((len(A), A.shape[1], len(lo)))
    for k in range(3):
        below = lo[None, None, :, k] - chi[:, :, None, k]
        sep = np.maximum(0.0, np.maximum(below, clo[:, :, None, k] - hi[None, None, :, k]))
        out += sep * sep
    return out


class _Search:
    def __init__(self, A, B, r, entries: list[Entry], required: np.ndarray, excused: Excused, tol: float,
                 extra: np.ndarray | None = None, uncertain: np.ndarray | None = None):
        self.A, self.B, self.r, self.entries, self.required, self.excused, self.tol = A, B, r, entries, required, \
            excused, tol
        # per (configuration, capsule) the k-sigma requirement (m), for the entries ``uncertain``
        self.extra = np.zeros(A.shape[:2]) if extra is None else extra
        self.uncertain = np.zeros(len(entries), bool) if uncertain is None else uncertain
        # the largest requirement of each entry anywhere: the gap threshold
        self.reach = np.where(self.uncertain, np.maximum(required, np.nanmax(self.extra, initial=0.0)), required) \
            if len(entries) else required
        self.lo = np.array([e.lower for e in entries])
        self.hi = np.array([e.upper for e in entries])
        self.kinds = sorted({e.kind for e in entries})
        self.kind_of = np.array([self.kinds.index(e.kind) for e in entries])
        self.kind_masks = [self.kind_of == k for k in range(len(self.kinds))]
        self.best = [Closest() for _ in self.kinds]
        self.result = ClearanceResult(dict(zip(self.kinds, self.best, strict=True)))
        self.capsules: dict[tuple[int, int], object] = {}
        self.done: set[tuple[int, int, int]] = set()

    def chunk_gaps(self, a: int) -> np.ndarray:
        b = min(a + CHUNK, len(self.A))
        g = _gaps2(self.A[a:b], self.B[a:b], self.r[a:b], self.lo, self.hi)
        if self.excused.pairs and b > self.excused.first:
            f0 = max(self.excused.first - a, 0)
            for c, e in self.excused.pairs:
                g[f0:, c, e] = np.inf
        return g

    def evaluate(self, f: int, c: int, e: int) -> None:
        if (f, c, e) in self.done:
            return
        self.done.add((f, c, e))
        cap = self.capsules.get((f, c))
        if cap is None:
            cap = self.capsules[(f, c)] = robot_capsule(self.A[f, c], self.B[f, c], float(self.r[f, c]))
        d = signed_distance(cap, self.entries[e])
        self.result.pairs_evaluated += 1
        best = self.best[self.kind_of[e]]
        if d < best.distance:
            best.distance, best.config, best.capsule, best.object_id = d, f, c, self.entries[e].object_id
        x = self.extra[f, c]
        # a NaN requirement stays NaN (max() would drop it), which no distance meets
        need = x if self.uncertain[e] and not x <= self.required[e] else self.required[e]
        if not d >= need - self.tol:
            self.result.too_close.append((f, c, self.entries[e].object_id, d, float(need)))

    def threshold2(self) -> np.ndarray:
        """(N,) squared gap below which a pair can still matter."""
        best = np.array([b.distance for b in self.best])[self.kind_of]
        return np.maximum(self.reach, best) ** 2

    def run_chunk(self, a: int) -> None:
        g = self.chunk_gaps(a)
        self.capsules.clear()
        # seed: the pair of smallest gap of each kind in this chunk
        cap = np.argmin(g, axis=1)                                   # (f, N) nearest capsule
        gfe = np.take_along_axis(g, cap[:, None, :], axis=1)[:, 0]   # (f, N) its gap
        for mask in self.kind_masks:
            sub = np.where(mask[None], gfe, np.inf)
            i = int(np.argmin(sub))
            if np.isfinite(sub.flat[i]):
                f, e = np.unravel_index(i, sub.shape)
                self.evaluate(a + int(f), int(cap[f, e]), int(e))
        thr = self.threshold2()
        f, c, e = np.nonzero(g < thr[None, None])
        gap = g[f, c, e]
        for i in np.argsort(gap, kind="stable"):
            ei = int(e[i])
            if gap[i] < max(self.reach[ei], self.best[self.kind_of[ei]].distance) ** 2:
                self.evaluate(a + int(f[i]), int(c[i]), ei)


def clearances(A: np.ndarray, B: np.ndarray, r: np.ndarray, entries: list[Entry], required: np.ndarray,
               excused: Excused = Excused(), tol: float = 0.0, extra: np.ndarray | None = None,
               uncertain: np.ndarray | None = None) -> ClearanceResult:
    """Capsule chains A, B (F, C, 3), radii r (F, C), world m, against ``entries``, each of
    which must be kept ``required`` (N,) m away (less ``tol`` m); the entries ``uncertain``
    (N,) bool at least ``extra`` (F, C) m from each capsule (the k-sigma part)."""
    s = _Search(np.asarray(A, float), np.asarray(B, float), np.asarray(r, float), entries,
                np.asarray(required, float), excused, tol, extra, uncertain)
    for a in range(0, len(A) if entries else 0, CHUNK):
        s.run_chunk(a)
    return s.result
