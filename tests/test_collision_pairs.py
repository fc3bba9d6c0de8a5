"""The primitive broad phase (scenes/aabb.py) and the seeded minimum (scenes/collision.py)
against brute force: the candidate pairs of ``AabbTable.pairs`` are exactly those whose knot
box and capsule box are within the margin, in (knot, entry, capsule) order, whatever the
capsule count (the capsule groups of ``CapsuleBoxes``); the seeded search over enough knots
to seed its seeds gives what the growing search gives."""

from __future__ import annotations

import numpy as np
import pytest

import scenes.collision as collision
from bench.bench_collision import robot_chains
from scenes import CollisionWorld, build_iss_rack
from scenes.aabb import GROUP, AabbTable, CapsuleBoxes, box_gap, capsule_boxes


def _gap(lo_a, hi_a, lo_b, hi_b) -> float:
    return float(box_gap(lo_a[None], hi_a[None], lo_b[None], hi_b[None])[0])


@pytest.mark.parametrize("C", [1, 3, GROUP, GROUP + 2, 17, 40])
def test_pairs_are_the_brute_force_pairs_in_order(C):
    rng = np.random.default_rng(C)
    K, N = 7, 20
    P0 = rng.normal(size=(K * C, 3))
    P1 = P0 + 0.1 * rng.normal(size=(K * C, 3))
    lo, hi = capsule_boxes(P0, P1, rng.uniform(0.001, 0.01, K * C))
    boxes = CapsuleBoxes(lo, hi, C)
    lo3, hi3 = lo.reshape(K, C, 3), hi.reshape(K, C, 3)
    np.testing.assert_array_equal(boxes.knot_lo, lo3.min(axis=1))
    np.testing.assert_array_equal(boxes.knot_hi, hi3.max(axis=1))
    for g in range(len(boxes.group_caps)):
        members = boxes.group_caps[g][boxes.group_valid[g]]
        np.testing.assert_array_equal(boxes.group_lo[:, g], lo3[:, members].min(axis=1))
        np.testing.assert_array_equal(boxes.group_hi[:, g], hi3[:, members].max(axis=1))
    e_lo = rng.normal(size=(N, 3))
    table = AabbTable(e_lo, e_lo + 0.3 * np.abs(rng.normal(size=(N, 3))))
    margin = rng.uniform(0.0, 1.0, K)
    want = [(k * C + c, e, _gap(lo3[k, c], hi3[k, c], table.lo[e], table.hi[e]))
            for k in range(K) for e in range(N) for c in range(C)
            if _gap(lo3[k].min(0), hi3[k].max(0), table.lo[e], table.hi[e]) <= margin[k]
            and _gap(lo3[k, c], hi3[k, c], table.lo[e], table.hi[e]) <= margin[k]]
    assert want  # the margins admit some pairs, and leave some out
    assert len(want) < K * N * C
    for given in ((lo, hi), (boxes, None)):
        got = [(int(s), int(e), float(g)) for S, E, G in table.pairs(*given, C, margin, np.arange(K), with_gap=True)
               for s, e, g in zip(S, E, G, strict=True)]
        assert got == want


def test_seeded_seeds_give_the_growing_result(monkeypatch):
    """Enough knots that the seeds are themselves searched by seeding (> 64 x 16)."""
    s = build_iss_rack(1)
    w = CollisionWorld(s)
    a, b, r = robot_chains(s, k=collision.SEED_MIN_KNOTS * collision.SEED_STRIDE + 100, seed=1)
    seeded = w.min_distance(a, b, r, return_argmin=True)
    with monkeypatch.context() as m:
        m.setattr(collision, "SEED_MIN_KNOTS", 10**9)
        grown = w.min_distance(a, b, r, return_argmin=True)
    for x, y in zip(seeded, grown, strict=True):
        np.testing.assert_array_equal(x, y)
