"""The count-aware rounding rule (planner/core/rounding.py; docs/statics.md §8).

References independent of the rule's path: every one of the 2^9 floor/ceil count vectors of
a knot solved exactly through the model's CasADi ``q_from_lengths`` (the VM, not the compiled
twin the rule uses) and compared on the backbone; the limits through
``planner.core.evaluation.limit_violations``; the rate limit through
``planner.core.schedule.violations``. Kinematic default robot, SI.
"""

from __future__ import annotations

from itertools import product

import numpy as np
import pytest

from planner.core.evaluation import limit_violations
from planner.core.plan_types import Context, PlanRequest
from planner.core.rounding import COMBINATIONS, round_to_counts
from planner.core.schedule import Schedule, csv_text, violations
from scenes.loaders import load_scene
from tendril_model import load_default_robot, round_counts


@pytest.fixture(scope="module")
def ctx() -> Context:
    return Context(PlanRequest(scene=load_scene("builtin:iss-rack"), robot=load_default_robot(), task="attach",
                               method="optimal"))


def shapes(ctx: Context, K: int, seed: int = 0, bend_max_rad: float = 0.9, base_bend_rad: float = 0.0) -> np.ndarray:
    """K shapes (K, 9) inside the limits: lengths mid-range, middle and tip bends up to
    ``bend_max_rad``, the base's up to ``base_bend_rad`` (straight by default, as on the rack)."""
    rng = np.random.default_rng(seed)
    Q = np.zeros((K, 9))
    for j, sec in enumerate(ctx.model.robot.sections):
        Q[:, 3 * j] = sec.length_min_m + (sec.length_max_m - sec.length_min_m) * rng.uniform(0.2, 0.8, K)
        ang, mag = rng.uniform(0, 2 * np.pi, K), rng.uniform(0, bend_max_rad if j else base_bend_rad, K)
        Q[:, 3 * j + 1], Q[:, 3 * j + 2] = mag * np.cos(ang), mag * np.sin(ang)
    return Q


def deviation(ctx: Context, counts: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """(N,) backbone deviation (m) of the counts' shapes (CasADi VM) from shapes Q."""
    q = ctx.model.evaluate(ctx.model.q_from_lengths, ctx.act.lengths_from_counts(counts))[0]
    return np.linalg.norm(ctx.rw.backbone(q) - ctx.rw.backbone(Q), axis=-1).max(axis=1)


def test_the_candidate_order_starts_at_nearest_and_covers_every_combination():
    assert COMBINATIONS.shape == (512, 9) and not COMBINATIONS[0].any()
    assert len({tuple(r) for r in COMBINATIONS}) == 512
    assert np.all(np.diff(COMBINATIONS.sum(axis=1)) >= 0)        # fewer changed motors first


def test_chosen_counts_are_the_brute_force_optimum_and_never_worse_than_nearest(ctx):
    Q = shapes(ctx, 6)
    L = ctx.model.evaluate(ctx.model.tendon_lengths, Q)[0]
    r = round_to_counts(ctx, L, Q)
    x = ctx.act.counts_exact(L)
    near = round_counts(x)
    np.testing.assert_array_equal(r.nearest, near)
    assert np.all(np.abs(r.counts - x) < 1.0)                          # floor or ceil, motor by motor
    f = np.floor(x).astype(np.int64)
    brute = np.full(len(Q), np.inf)
    for bits in product((0, 1), repeat=9):
        c = f + np.array(bits)[None, :] * (x != f)
        assert not limit_violations(ctx.model, ctx.model.evaluate(ctx.model.q_from_lengths,
                                                                    ctx.act.lengths_from_counts(c))[0])
        brute = np.minimum(brute, deviation(ctx, c, Q))
    got, e_near = deviation(ctx, r.counts, Q), deviation(ctx, near, Q)
    np.testing.assert_allclose(got, r.error_m, atol=1e-12)            # the reported figure is the true one
    np.testing.assert_allclose(e_near, r.nearest_error_m, atol=1e-12)
    np.testing.assert_allclose(got, brute, atol=1e-10)                # the optimum over the candidate set
    assert np.all(got <= e_near + 1e-12)
    assert np.all(got < e_near - 1e-5)                                # and it matters here: > 10 um a knot


def test_limits_hold_after_rounding_where_nearest_breaks_them(ctx):
    """Shapes on a length or bend limit (one section at a time): nearest rounding pushes many
    outside; the rule never, and never breaks a limit nearest keeps (the guarantee of
    docs/statics.md §8: a section length within its limits before rounding stays within)."""
    K = 120
    Q = shapes(ctx, K, seed=3, bend_max_rad=0.6)
    rng = np.random.default_rng(4)
    for k in range(K):
        j = 1 + k % 2
        sec = ctx.model.robot.sections[j]
        kind = (k // 2) % 3
        if kind == 0:
            Q[k, 3 * j] = sec.length_min_m + rng.uniform(0, 5e-6)
        elif kind == 1:
            Q[k, 3 * j] = sec.length_max_m - rng.uniform(0, 5e-6)
        else:
            b = Q[k, 3 * j + 1:3 * j + 3]
            Q[k, 3 * j + 1:3 * j + 3] = b / np.linalg.norm(b) * (sec.bend_max_rad - rng.uniform(0, 1e-5))
    assert not limit_violations(ctx.model, Q)
    L = ctx.model.evaluate(ctx.model.tendon_lengths, Q)[0]
    r = round_to_counts(ctx, L, Q)

    def bad(counts: np.ndarray) -> set[int]:
        q = ctx.model.evaluate(ctx.model.q_from_lengths, ctx.act.lengths_from_counts(counts))[0]
        return {k for k in range(K) if limit_violations(ctx.model, q[k:k + 1])}

    crossed = bad(r.nearest)
    assert len(crossed) > K // 4                                      # nearest rounding crosses the limits
    assert bad(r.counts) == set()
    # limits first: where nearest rounding keeps them, the rule is also at least as close
    kept = np.array([k not in crossed for k in range(K)])
    assert np.all(r.error_m[kept] <= r.nearest_error_m[kept] + 1e-12)


def test_a_bent_base_keeps_its_fixed_length(ctx):
    """The base's three tendons carry two degrees of freedom: its length is the mean of their
    lengths, so nearest rounding changes it (outside the fixed length's 1e-9 m tolerance) in
    a quarter of these knots; the rule picks counts whose sum keeps it."""
    Q = shapes(ctx, 40, seed=8, base_bend_rad=0.3)
    L = ctx.model.evaluate(ctx.model.tendon_lengths, Q)[0]
    r = round_to_counts(ctx, L, Q)
    s0 = ctx.model.robot.sections[0].length_min_m

    def base_length(counts: np.ndarray) -> np.ndarray:
        return ctx.model.evaluate(ctx.model.q_from_lengths, ctx.act.lengths_from_counts(counts))[0][:, 0]

    crossed = np.abs(base_length(r.nearest) - s0) > 1e-9
    assert crossed.mean() > 0.15
    assert np.abs(base_length(r.counts) - s0).max() < 1e-9
    assert np.all(r.error_m[~crossed] <= r.nearest_error_m[~crossed] + 1e-12)


def test_the_rate_limit_holds_where_nearest_keeps_it(ctx):
    """Rows whose steps are as fast as nearest rounding's counts allow: the rule's choices
    would move some motor 1-2 counts faster, so those rows go back to nearest rounding, and
    no step breaks a rate limit that nearest rounding keeps."""
    K = 40
    Q0, Q1 = shapes(ctx, 1, seed=5)[0], shapes(ctx, 1, seed=6)[0]
    Q = Q0 + np.linspace(0.0, 1.0, K)[:, None] * (Q1 - Q0) * 0.02
    L = ctx.model.evaluate(ctx.model.tendon_lengths, Q)[0]
    near = round_counts(ctx.act.counts_exact(L))
    jump = np.abs(np.diff(near, axis=0)).max(axis=1)
    t = np.concatenate([[0.0], np.cumsum(np.maximum(jump, 1) / ctx.act.rate_limit.min())])
    assert not violations(ctx.act, Schedule(t, near))
    free = round_to_counts(ctx, L, Q)                                  # no rate pass
    assert violations(ctx.act, Schedule(t, free.counts)), "the case must need the rate pass"
    r = round_to_counts(ctx, L, Q, t)
    assert not violations(ctx.act, Schedule(t, r.counts))
    assert r.reverted.any() and not r.reverted.all()
    np.testing.assert_array_equal(r.counts[r.reverted], near[r.reverted])
    assert np.all(r.error_m <= r.nearest_error_m + 1e-12)


def test_rounding_is_deterministic(ctx):
    Q = shapes(ctx, 30, seed=7)
    L = ctx.model.evaluate(ctx.model.tendon_lengths, Q)[0]
    t = np.arange(30) * 0.5
    a = round_to_counts(ctx, L, Q, t)
    b = round_to_counts(ctx, L.copy(), Q.copy(), t.copy())
    assert csv_text(Schedule(t, a.counts)) == csv_text(Schedule(t, b.counts))
    np.testing.assert_array_equal(a.error_m, b.error_m)


def test_integer_counts_are_kept_exactly(ctx):
    """Lengths that are whole counts (the zero reference, a row of the heuristic) have one
    candidate: the rule cannot move them."""
    L = ctx.act.lengths_from_counts(np.array([[0, 0, 0, 0, 0, 0, 0, 0, 0], [0, 0, 0, 40, -20, -20, 5, 0, -5]]))
    r = round_to_counts(ctx, L)
    np.testing.assert_array_equal(r.counts, r.nearest)
    assert r.error_m.max() < 1e-12
