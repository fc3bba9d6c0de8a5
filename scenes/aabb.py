"""Numpy AABB broad phase for the primitive entries of a scene.  World frame, metres.

Capsules are the segments P0 -> P1 inflated by r.  Candidate pairs are generated in bounded
blocks (knot chunks, then pair blocks), so memory does not grow with the number of knots or
with the search distance.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

#: Largest number of (knot, entry) AABB tests held at once.
KNOT_BLOCK = 1 << 17
#: Largest number of (capsule, entry) candidate pairs handed out at once.
PAIR_BLOCK = 1 << 16


def capsule_boxes(P0: np.ndarray, P1: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World AABBs (lo, hi), each (N, 3), of capsules P0 -> P1 of radius r (metres)."""
    return np.minimum(P0, P1) - r[:, None], np.maximum(P0, P1) + r[:, None]


def box_gap(lo_a: np.ndarray, hi_a: np.ndarray, lo_b: np.ndarray, hi_b: np.ndarray) -> np.ndarray:
    """Euclidean distance between boxes (broadcasting over leading axes; 0 where they meet)."""
    out = None
    for i in range(3):
        g = np.maximum(lo_b[..., i] - hi_a[..., i], lo_a[..., i] - hi_b[..., i])
        np.maximum(g, 0.0, out=g)
        g *= g
        out = g if out is None else np.add(out, g, out=out)
    return np.sqrt(out, out=out)


class AabbTable:
    """World AABBs (lo, hi) of N entries (metres)."""

    def __init__(self, lo: np.ndarray, hi: np.ndarray) -> None:
        self.lo = np.asarray(lo, float).reshape(-1, 3)
        self.hi = np.asarray(hi, float).reshape(-1, 3)

    def __len__(self) -> int:
        return len(self.lo)

    def nearest_gap(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """(M,) smallest Euclidean gap from each query box to any entry box (inf if empty)."""
        out = np.full(len(lo), np.inf)
        if len(self) == 0:
            return out
        step = max(1, KNOT_BLOCK // len(self))
        for i in range(0, len(lo), step):
            g = box_gap(lo[i:i + step, None, :], hi[i:i + step, None, :], self.lo[None], self.hi[None])
            out[i:i + step] = g.min(axis=1)
        return out

    def pairs(
        self,
        seg_lo: np.ndarray | CapsuleBoxes,
        seg_hi: np.ndarray | None,
        C: int,
        margin: np.ndarray,
        knots: np.ndarray,
        with_gap: bool = False,
    ) -> Iterator[tuple[np.ndarray, ...]]:
        """Blocks of (capsule row, entry) pairs whose boxes lie within the Euclidean gap
        ``margin[k]`` (m) of the capsule's knot; only knots in ``knots``.  Capsule rows are
        k * C + c.  (A pair left out has distance > its gap > margin.)  With ``with_gap``,
        blocks of (capsule row, entry, box gap (m)).  ``seg_lo`` may be a
        :class:`CapsuleBoxes` of the capsules (``seg_hi`` then None), reused across calls.

        The knot's box (all its capsules) is tested first, then each group of
        :data:`GROUP` consecutive capsules, then the capsules; a group's box holds its
        capsules' boxes, so its gap is never larger (exactly, in floating point) and the
        pairs, their order (knot, entry, capsule) and their blocks are those of the capsule
        test alone."""
        boxes = seg_lo if isinstance(seg_lo, CapsuleBoxes) else CapsuleBoxes(seg_lo, seg_hi, C)
        if len(self) == 0 or len(knots) == 0:
            return
        C = boxes.C
        step = max(1, KNOT_BLOCK // len(self))
        for i in range(0, len(knots), step):
            kn = knots[i:i + step]
            g = box_gap(boxes.knot_lo[kn][:, None, :], boxes.knot_hi[kn][:, None, :], self.lo[None], self.hi[None])
            kk, ee = np.nonzero(g <= margin[kn][:, None])
            kk = kn[kk]
            pstep = max(1, PAIR_BLOCK // C)
            for j in range(0, len(kk), pstep):
                kb, eb = kk[j:j + pstep], ee[j:j + pstep]
                mb = margin[kb]
                elo, ehi = self.lo[eb][:, None, :], self.hi[eb][:, None, :]
                gg = box_gap(boxes.group_lo[kb], boxes.group_hi[kb], elo, ehi)        # (n, G)
                pi, gi = np.nonzero(gg <= mb[:, None])
                if not len(pi):
                    continue
                seg = kb[pi][:, None] * C + boxes.group_caps[gi]                       # (m, GROUP)
                gap = box_gap(boxes.lo[seg], boxes.hi[seg], elo[pi], ehi[pi])
                ok = (gap <= mb[pi][:, None]) & boxes.group_valid[gi]
                if ok.any():
                    ent = np.broadcast_to(eb[pi][:, None], seg.shape)
                    yield (seg[ok], ent[ok], gap[ok]) if with_gap else (seg[ok], ent[ok])


#: Consecutive capsules per group in the middle level of :meth:`AabbTable.pairs`.
GROUP = 8


class CapsuleBoxes:
    """World AABBs of K knots x C capsules (rows k * C + c; metres) and the boxes
    :meth:`AabbTable.pairs` tests before them: per knot, and per group of :data:`GROUP`
    consecutive capsules (the last group may be shorter; ``group_valid`` marks its real
    members, ``group_caps`` (G, GROUP) the capsule index of each member)."""

    def __init__(self, lo: np.ndarray, hi: np.ndarray, C: int) -> None:
        self.lo, self.hi, self.C = lo, hi, int(C)
        G = -(-self.C // GROUP)
        self.group_lo = _group_reduce(np.minimum, lo.reshape(-1, self.C, 3), GROUP)
        self.group_hi = _group_reduce(np.maximum, hi.reshape(-1, self.C, 3), GROUP)
        self.knot_lo = _group_reduce(np.minimum, self.group_lo, G)[:, 0]
        self.knot_hi = _group_reduce(np.maximum, self.group_hi, G)[:, 0]
        caps = np.arange(G)[:, None] * GROUP + np.arange(GROUP)[None, :]
        self.group_valid = caps < self.C
        self.group_caps = np.minimum(caps, self.C - 1)


def _group_reduce(op: np.ufunc, x: np.ndarray, size: int) -> np.ndarray:
    """``op`` (np.minimum or np.maximum) over groups of ``size`` consecutive rows of axis 1
    of x (K, n, 3), the last group padded with the last row (which changes no minimum or
    maximum): (K, ceil(n / size), 3)."""
    G = -(-x.shape[1] // size)
    if size * G != x.shape[1]:
        x = np.concatenate([x, np.repeat(x[:, -1:], size * G - x.shape[1], axis=1)], axis=1)
    x4 = x.reshape(x.shape[0], G, size, 3)
    out = x4[:, :, 0].copy()
    for i in range(1, size):
        op(out, x4[:, :, i], out=out)
    return out
