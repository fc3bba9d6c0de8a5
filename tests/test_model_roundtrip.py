"""Lengths <-> q round trips (with calibration gains) and what the gains do."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from conftest import random_q

from tendril_model import TendrilModel


def gains_edit(doc: dict[str, Any]) -> None:
    doc["sections"][0]["calibration"]["bending_gain"] = 0.7
    doc["sections"][1]["calibration"].update(bending_gain=0.5, extension_gain=1.8, zero_length_mm=300.0)
    doc["sections"][2]["calibration"].update(bending_gain=1.25, extension_gain=0.6, zero_length_mm=110.0)


@pytest.fixture(scope="module", params=["default", "gains"])
def any_model(request: pytest.FixtureRequest, model: TendrilModel, make_model: Callable) -> TendrilModel:
    return model if request.param == "default" else make_model(gains_edit)


def test_q_lengths_q(any_model: TendrilModel) -> None:
    m = any_model
    Q = random_q(m, np.random.default_rng(1), 200)
    (L,) = m.evaluate(m.tendon_lengths, Q)
    (Q2,) = m.evaluate(m.q_from_lengths, L)
    scale = np.abs(Q).max(axis=0) + 1.0  # bends are compared on a 1 rad scale
    np.testing.assert_allclose((Q2 - Q) / scale, 0.0, atol=1e-12)


def test_lengths_q_lengths(any_model: TendrilModel) -> None:
    m = any_model
    Q = random_q(m, np.random.default_rng(2), 200)
    (L,) = m.evaluate(m.tendon_lengths, Q)
    L = L + np.random.default_rng(3).normal(scale=1e-3, size=L.shape)  # arbitrary lengths
    (Qm,) = m.evaluate(m.q_from_lengths, L)
    (L2,) = m.evaluate(m.tendon_lengths, Qm)
    np.testing.assert_allclose(L2, L, rtol=1e-12, atol=0)


def test_q_from_lengths_is_an_inverse_of_M(any_model: TendrilModel) -> None:
    """Independent check: the linear map L(q) inverted with numpy's solver."""
    m = any_model
    q = random_q(m, np.random.default_rng(4), 1)[0]
    L = np.asarray(m.tendon_lengths(q)).ravel()
    L0 = np.asarray(m.tendon_lengths(np.zeros(9))).ravel()
    # L is affine in q: recover its matrix from unit probes and invert with numpy
    G = np.column_stack([np.asarray(m.tendon_lengths(e)).ravel() - L0 for e in np.eye(9)])
    np.testing.assert_allclose(np.linalg.solve(G, L - L0), np.asarray(m.q_from_lengths(L)).ravel(),
                               rtol=1e-11, atol=1e-13)


def test_bending_gain_halves_the_bend(model: TendrilModel, make_model: Callable) -> None:
    def half(doc: dict[str, Any]) -> None:
        for sec in doc["sections"]:
            sec["calibration"]["bending_gain"] = 0.5

    m_half = make_model(half)
    q = np.array([0.616, 0.3, -0.2, 0.35, 0.5, 0.1, 0.12, -0.4, 0.6])
    L = np.asarray(model.tendon_lengths(q)).ravel()
    q_half = np.asarray(m_half.q_from_lengths(L)).ravel()
    np.testing.assert_allclose(q_half[0::3], q[0::3], rtol=1e-13)
    np.testing.assert_allclose(q_half[1::3], 0.5 * q[1::3], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(q_half[2::3], 0.5 * q[2::3], rtol=1e-12, atol=1e-15)
    # forward kinematics uses the effective shape: the halved-gain robot's tip is that of half the bend
    p_half, _ = m_half.tip_pose(q_half)
    q_geo_half = q.copy()
    q_geo_half[[1, 2, 4, 5, 7, 8]] *= 0.5
    np.testing.assert_allclose(np.asarray(p_half), np.asarray(model.tip_pose(q_geo_half)[0]), atol=1e-15)


def test_extension_gain_scales_extension_from_zero_length(model: TendrilModel, make_model: Callable) -> None:
    def gain(doc: dict[str, Any]) -> None:
        doc["sections"][1]["calibration"].update(extension_gain=1.5, zero_length_mm=300.0)
        doc["sections"][2]["calibration"].update(extension_gain=0.5)

    m = make_model(gain)
    q = np.array([0.616, 0.1, 0.0, 0.36, 0.0, 0.2, 0.13, 0.0, 0.0])
    L = np.asarray(model.tendon_lengths(q)).ravel()
    q_m = np.asarray(m.q_from_lengths(L)).ravel()
    assert q_m[3] == pytest.approx(0.300 + 1.5 * (0.36 - 0.300), rel=1e-13)
    assert q_m[6] == pytest.approx(0.098 + 0.5 * (0.13 - 0.098), rel=1e-13)
    np.testing.assert_allclose(q_m[[0, 1, 2, 4, 5, 7, 8]], q[[0, 1, 2, 4, 5, 7, 8]], atol=1e-12)
    # at the zero reference both robots agree exactly
    z = m.q_reference()
    np.testing.assert_allclose(np.asarray(m.tendon_lengths(z)).ravel(),
                               np.asarray(model.tendon_lengths(z)).ravel(), rtol=1e-15)


def test_kappa_phi_display_conversions(model) -> None:
    """(s, b) <-> (s, kappa, phi): kappa = |b|/s, centre of curvature along phi (model.md 2)."""
    rng = np.random.default_rng(3)
    for _ in range(50):
        s = rng.uniform(0.1, 0.5)
        kappa = rng.uniform(1e-3, 5.0)
        phi = rng.uniform(-np.pi, np.pi)
        q3 = np.array([s, kappa * s * np.cos(phi), kappa * s * np.sin(phi)])
        out = np.asarray(model.to_kappa_phi(q3)).ravel()
        np.testing.assert_allclose(out, [s, kappa, phi], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(np.asarray(model.from_kappa_phi(out)).ravel(), q3, rtol=1e-12, atol=1e-15)
    # the tendon at theta = phi is the shortest (model.md section 2)
    q = model.q_reference().copy()
    q[6:9] = np.asarray(model.from_kappa_phi([0.15, 4.0, model.robot.sections[2].tendon_angles_rad[1]])).ravel()
    L = model.evaluate(model.tendon_lengths, q)[0][0]
    assert np.argmin(L[6:9]) == 1
    # straight: kappa 0, phi reported as 0
    np.testing.assert_allclose(np.asarray(model.to_kappa_phi([0.2, 0.0, 0.0])).ravel(), [0.2, 0.0, 0.0])
