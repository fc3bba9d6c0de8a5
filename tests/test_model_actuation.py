"""Tendon lengths <-> motor encoder counts."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from conftest import random_q

from tendril_model import Actuation, TendrilModel, round_counts


@pytest.fixture(scope="module")
def act(model: TendrilModel) -> Actuation:
    return Actuation(model)


def reversed_motors(doc: dict[str, Any]) -> None:
    """Another motor assignment, count sign, counts/mm and calibration gains."""
    doc["sections"][0]["motors"] = [8, 7, 6]
    doc["sections"][2]["motors"] = [2, 0, 1]
    doc["motors"]["count_sign"] = -1
    doc["motors"]["counts_per_mm"] = [38.2, 40.0, 12.5, 38.2, 100.0, 7.3, 38.2, 51.1, 20.0]
    doc["sections"][1]["calibration"].update(bending_gain=0.7, extension_gain=1.3)


def test_zero_reference_gives_zero_counts(act: Actuation, model: TendrilModel) -> None:
    c = act.counts_from_q(model.q_reference())
    assert c.dtype.kind == "i"
    np.testing.assert_array_equal(c, np.zeros((1, 9), dtype=np.int64))
    np.testing.assert_allclose(act.q_from_counts(np.zeros(9))[0], model.q_reference(), atol=1e-13)
    # the zero reference is the extensible sections at maximum compression, straight
    np.testing.assert_allclose(model.q_reference(), [0.616, 0, 0, 0.290, 0, 0, 0.098, 0, 0])


def test_counts_per_mm_and_motor_order(act: Actuation, model: TendrilModel) -> None:
    """Pay out tendon 2 of the tip by exactly 1 mm: only motor 7 moves, by 38.2 counts."""
    L0 = np.asarray(model.tendon_lengths(model.q_reference())).ravel()
    L = L0.copy()
    L[7] += 1e-3
    np.testing.assert_allclose(act.counts_exact(L)[0], [0, 0, 0, 0, 0, 0, 0, 38.2, 0], atol=1e-9)


@pytest.mark.parametrize("variant", ["default", "reversed"])
def test_count_round_trips(variant: str, act: Actuation, make_model: Callable) -> None:
    a = act if variant == "default" else Actuation(make_model(reversed_motors))
    m = a.model
    rng = np.random.default_rng(12)
    Q = random_q(m, rng, 300)
    (L,) = m.evaluate(m.tendon_lengths, Q)
    counts = a.counts_from_lengths(L)
    # lengths -> counts -> lengths: within half a count of each tendon
    L_back = a.lengths_from_counts(counts)
    half_count_m = 0.5 / np.abs(a.counts_per_m)[a.motor_of_tendon]
    assert np.all(np.abs(L_back - L) <= half_count_m * (1 + 1e-9))
    # counts -> lengths -> counts is exact
    np.testing.assert_array_equal(a.counts_from_lengths(L_back), counts)
    np.testing.assert_array_equal(a.counts_from_q(a.q_from_counts(counts)), counts)
    # q -> counts directly agrees with going through lengths
    np.testing.assert_array_equal(a.counts_from_q(Q), counts)
    # motor-order mapping: the count of motor k comes from the tendon driven by motor k
    exact = a.counts_exact(L)
    zero = a.zero_lengths()
    for t, mot in enumerate(a.motor_of_tendon):
        np.testing.assert_allclose(exact[:, mot], (L[:, t] - zero[t]) * a.counts_per_m[mot], rtol=1e-12,
                                   atol=1e-9)


def test_rounding_half_up_and_deterministic() -> None:
    x = np.array([0.5, 1.5, 2.5, -0.5, -1.5, -2.5, 0.49, -0.51, 3.0, -3.0])
    np.testing.assert_array_equal(round_counts(x), [1, 2, 3, 0, -1, -2, 0, -1, 3, -3])
    np.testing.assert_array_equal(round_counts(x), round_counts(x.copy()))
    assert round_counts(np.array([2.5])).dtype == np.int64


def test_rounding_just_below_one_half() -> None:
    """0.49999999999999994 (the double just below 0.5) is nearer 0 than 1; floor(x + 0.5)
    gets 1 because x + 0.5 rounds to 1.0 in floating point."""
    x = np.nextafter(0.5, 0.0)
    assert round_counts(np.array([x]))[0] == 0
    assert round_counts(np.array([-np.nextafter(0.5, 1.0)]))[0] == -1


def extreme_configurations(m: TendrilModel) -> np.ndarray:
    """For each tendon, the configurations that make it longest and shortest within the limits
    (every proximal section at its length limit and bent fully toward/away from the tendon)."""
    out = []
    for j in range(3):
        for th in m.robot.sections[j].tendon_angles_rad:
            n = np.array([np.cos(th), np.sin(th)])
            for sign in (1.0, -1.0):
                q = m.q_reference()
                for k in range(3):
                    q[3 * k] = m.q_upper[3 * k] if sign > 0 else m.q_lower[3 * k]
                    q[3 * k + 1:3 * k + 3] = -sign * m.bend_max[k] * n
                out.append(q)
    return np.array(out)


@pytest.mark.parametrize("variant", ["default", "reversed"])
def test_position_limits_contain_random_configurations(variant: str, act: Actuation,
                                                       make_model: Callable) -> None:
    a = act if variant == "default" else Actuation(make_model(reversed_motors))
    lo, hi = a.position_limits()
    assert np.all(lo < hi)
    Q = random_q(a.model, np.random.default_rng(5), 2000)
    c = a.counts_from_q(Q)
    assert np.all(c >= lo) and np.all(c <= hi)


@pytest.mark.parametrize("variant", ["default", "reversed"])
def test_position_limits_contain_extreme_configurations(variant: str, act: Actuation,
                                                        make_model: Callable) -> None:
    a = act if variant == "default" else Actuation(make_model(reversed_motors))
    lo, hi = a.position_limits()
    c = a.counts_from_q(extreme_configurations(a.model))
    exact = a.counts_exact(a.model.evaluate(a.model.tendon_lengths, extreme_configurations(a.model))[0])
    # the limits are tight: each motor reaches its bound at an extreme configuration (exact counts)
    np.testing.assert_allclose(exact.max(axis=0), np.maximum(hi, exact.max(axis=0)), atol=1.0)
    assert np.all(c >= lo), (c.min(axis=0), lo)
    assert np.all(c <= hi), (c.max(axis=0), hi)


def test_rate_limit(act: Actuation) -> None:
    doc = act.robot.document["motors"]["rate_limit_counts_per_s"]
    np.testing.assert_array_equal(act.rate_limit, np.asarray(doc, dtype=float))
    assert act.rate_limit.shape == (9,) and np.all(act.rate_limit > 0)
