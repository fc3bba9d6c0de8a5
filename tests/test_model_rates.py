"""Section strain-rate maps (exact vs the corrected first-order form, vs the paper's printed
forms) and base inextensibility through ``step``."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from tendril_model import TendrilModel

SQ3 = np.sqrt(3.0)


def exact(m: TendrilModel, j: int, q: np.ndarray, eps: np.ndarray) -> np.ndarray:
    return np.asarray(m.section_rates_exact[j](q, eps)).ravel()


def first_order(m: TendrilModel, j: int, eps: np.ndarray) -> np.ndarray:
    return np.asarray(m.section_rates_first_order[j](eps)).ravel()


def q_with_bend(j: int, s: float, b: np.ndarray) -> np.ndarray:
    q = np.array([0.616, 0, 0, 0.4, 0, 0, 0.15, 0, 0], dtype=float)
    q[3 * j] = s
    q[3 * j + 1:3 * j + 3] = b
    return q


# ---------------------------------------------------------------------------------------
# model.md section 3, as corrected (theta_1 = 0, ccw): typed from the note, for the base section


def corrected_314_317(eps: np.ndarray, R: float) -> np.ndarray:
    e1, e2, e3 = eps
    return np.array([(e1 + e2 + e3) / 3, -(2 * e1 - e2 - e3) / (3 * R), (e3 - e2) / (SQ3 * R)])


def printed_paper(eps: np.ndarray, R: float) -> np.ndarray:
    """The paper's printed (14), (15), (17) as model.md describes them: (14) without the
    common-mode term, (15) with the clockwise-numbering sign, (17) with 0 where E_s belongs."""
    e1, e2, e3 = eps
    return np.array([0.0, -e1 / R, (e2 - e3) / (SQ3 * R)])


def test_first_order_form_matches_the_note(model: TendrilModel) -> None:
    R = model.robot.sections[0].tendon_radius_m
    for eps in np.random.default_rng(0).normal(size=(5, 3)):
        np.testing.assert_allclose(first_order(model, 0, eps), corrected_314_317(eps, R), rtol=1e-13)


@pytest.mark.parametrize("j", [0, 1, 2])
def test_first_order_is_exact_when_straight(model: TendrilModel, j: int) -> None:
    for eps in np.random.default_rng(j).normal(scale=0.05, size=(5, 3)):
        q = q_with_bend(j, [0.616, 0.35, 0.12][j], np.zeros(2))
        np.testing.assert_allclose(exact(model, j, q, eps), first_order(model, j, eps),
                                   rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("j", [0, 1, 2])
def test_first_order_error_is_linear_in_R_kappa(model: TendrilModel, j: int) -> None:
    sec = model.robot.sections[j]
    R = sec.tendon_radius_m
    s = [0.616, 0.35, 0.12][j]
    rng = np.random.default_rng(10 + j)
    for _ in range(5):
        eps = rng.normal(scale=0.05, size=3)
        phi = rng.uniform(-np.pi, np.pi)
        ratios = []
        for gamma in np.logspace(-6, np.log10(sec.bend_max_rad), 15):
            Rk = R * gamma / s
            q = q_with_bend(j, s, gamma * np.array([np.cos(phi), np.sin(phi)]))
            err = exact(model, j, q, eps) - first_order(model, j, eps)
            # in strain units: s_dot/s as is, u_dot times R (a tendon strain rate)
            err_strain = np.max(np.abs(err * np.array([1.0, R, R]))) / np.max(np.abs(eps))
            ratios.append(err_strain / Rk)
        ratios = np.array(ratios)
        assert np.all(ratios < 3.0), ratios           # error / (R kappa |eps|) bounded ...
        assert ratios[0] > 1e-3 * ratios.max()        # ... and genuinely first order, not smaller
        # it tends to a constant as R kappa -> 0 (first-order error, no jump)
        assert abs(ratios[0] - ratios[1]) < 1e-3 * ratios.max()


def test_finite_strain_error_is_of_order_the_strain(model: TendrilModel) -> None:
    """Linearising a finite step: (s'-s)/s vs the first-order mean strain differs by O(strain^2)."""
    # the base's tendons run only through the base, so their path strain is the section strain
    q = np.array([0.616, 0, 0, 0.35, 0, 0, 0.12, 0, 0])
    direction = np.array([1.0, -0.3, 0.5])
    errors = []
    for size in (0.1, 0.01, 0.001):
        eps = np.zeros(9)
        eps[0:3] = size * direction
        q1 = np.asarray(model.step(q, eps, 1.0)).ravel()
        ds = (q1[0] - q[0]) / q[0]
        errors.append(abs(ds - first_order(model, 0, size * direction)[0]))
    assert errors[0] / errors[1] == pytest.approx(100, rel=0.15)
    assert errors[1] / errors[2] == pytest.approx(100, rel=0.02)


def test_printed_17_makes_the_section_inextensible(model: TendrilModel) -> None:
    eps = np.full(3, 0.02)  # equal strain rates on all three tendons
    for gamma in (0.0, 0.4, 1.2):
        q = q_with_bend(1, 0.35, gamma * np.array([0.6, 0.8]))
        r = exact(model, 1, q, eps)
        # exact: equal strains scale the section uniformly: s_dot/s = eps, u unchanged
        assert r[0] == pytest.approx(0.02, rel=1e-12)
        np.testing.assert_allclose(r[1:], 0.0, atol=1e-12)
    R = model.robot.sections[0].tendon_radius_m
    printed = printed_paper(eps, R)
    assert printed[0] == 0.0
    assert exact(model, 0, q_with_bend(0, 0.616, np.zeros(2)), eps)[0] == pytest.approx(0.02)
    # printed (14) lacks the common-mode term: it predicts an x-bend rate for pure extension
    assert abs(printed[1]) > 1.0
    assert abs(corrected_314_317(eps, R)[1]) < 1e-12


def test_printed_15_sign_needs_clockwise_numbering(model: TendrilModel, make_model: Callable) -> None:
    R = model.robot.sections[0].tendon_radius_m
    eps = np.array([0.0, 0.01, -0.02])
    q = q_with_bend(0, 0.616, np.zeros(2))
    ccw = exact(model, 0, q, eps)
    assert np.sign(ccw[2]) == -np.sign(printed_paper(eps, R)[2])       # wrong with ccw tendons
    np.testing.assert_allclose(ccw[2], corrected_314_317(eps, R)[2], rtol=1e-12)

    def clockwise(doc: dict[str, Any]) -> None:
        doc["sections"][0]["tendon_angles_deg"] = [0.0, -120.0, -240.0]

    m_cw = make_model(clockwise)
    cw = exact(m_cw, 0, q, eps)
    np.testing.assert_allclose(cw[2], printed_paper(eps, R)[2], rtol=1e-12)  # right with cw tendons
    # printed (14) is wrong in either numbering (it lacks the common-mode term)
    assert abs(cw[1] - printed_paper(eps, R)[1]) > 0.1 * abs(cw[1])


# ---------------------------------------------------------------------------------------
# base inextensibility


def test_equal_base_strain_violates_inextensibility(model: TendrilModel) -> None:
    q = np.array([0.616, 0.3, -0.1, 0.4, 0.2, 0, 0.15, 0, 0.1])
    eps = np.zeros(9)
    eps[0:3] = 0.01
    dt = 0.5
    c = float(model.base_inextensibility(q, eps, dt))
    L = np.asarray(model.tendon_lengths(q)).ravel()
    assert c == pytest.approx(np.sum(L[:3] * np.expm1(eps[:3] * dt)), rel=1e-12)
    assert c > 1e-3
    q1 = np.asarray(model.step(q, eps, dt)).ravel()
    assert q1[0] - 0.616 == pytest.approx(c / 3, rel=1e-9)  # s is the mean of the base lengths


def test_inextensible_pattern_keeps_base_length(model: TendrilModel) -> None:
    rng = np.random.default_rng(21)
    q = np.array([0.616, 0.3, -0.1, 0.4, 0.2, 0, 0.15, 0, 0.1])
    dt = 0.2
    for _ in range(50):
        L = np.asarray(model.tendon_lengths(q)).ravel()
        eps = rng.normal(scale=0.01, size=9)
        # choose eps_3 so that sum_i L_i (exp(eps_i dt) - 1) = 0
        rest = L[0] * np.expm1(eps[0] * dt) + L[1] * np.expm1(eps[1] * dt)
        eps[2] = np.log1p(-rest / L[2]) / dt
        assert abs(float(model.base_inextensibility(q, eps, dt))) < 1e-15
        q = np.asarray(model.step(q, eps, dt)).ravel()
        assert abs(q[0] - 0.616) < 1e-14  # a few ulp, no drift
