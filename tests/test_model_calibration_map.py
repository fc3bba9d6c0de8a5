"""The calibration map: a bending gain that varies with section length, and the calibrated
tip function the fitter uses, checked against the model's own functions and finite
differences. Units: SI (m, rad)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import casadi as ca
import numpy as np
import pytest
from conftest import random_q
from scipy.integrate import solve_ivp
from test_model_jacobians import central_difference

from tendril_model import Actuation, RobotInputError, TendrilModel, parse_robot
from tendril_model.kinematics import N_CALIBRATION, calibrated_from_geometric, geometric_from_calibrated


def slope_edit(doc: dict[str, Any]) -> None:
    doc["sections"][1]["calibration"].update(bending_gain=0.55, bending_gain_per_mm=0.0012, extension_gain=1.3,
                                             zero_length_mm=300.0)
    doc["sections"][2]["calibration"].update(bending_gain=0.8, bending_gain_per_mm=-0.002, extension_gain=0.9,
                                             zero_length_mm=105.0)


@pytest.fixture(scope="module")
def sloped(make_model: Callable) -> TendrilModel:
    return make_model(slope_edit)


def test_bend_is_gain_at_length_times_geometric_bend(sloped: TendrilModel) -> None:
    """Hand-computed: middle at s = 400 mm shows g_b = 0.55 + 0.0012 * 100 = 0.67 of its geometric bend."""
    q = np.array([0.616, 0.0, 0.0, 0.400, 0.2, -0.1, 0.15, 0.05, 0.3])
    qg = np.asarray(sloped.geometric_q(ca.DM(q))).ravel()
    assert qg[3] == pytest.approx(0.300 + 0.100 / 1.3, abs=1e-15)
    np.testing.assert_allclose(qg[4:6], np.array([0.2, -0.1]) / 0.67, rtol=1e-14)
    g_tip = 0.8 - 0.002 * (150.0 - 105.0)
    np.testing.assert_allclose(qg[7:9], np.array([0.05, 0.3]) / g_tip, rtol=1e-14)
    back = np.asarray(sloped.effective_q(ca.DM(qg))).ravel()
    np.testing.assert_allclose(back, q, rtol=0, atol=1e-15)


def test_round_trip_and_strain_jacobian_with_slope(sloped: TendrilModel) -> None:
    m = sloped
    Q = random_q(m, np.random.default_rng(4), 50)
    (L,) = m.evaluate(m.tendon_lengths, Q)
    (Q2,) = m.evaluate(m.q_from_lengths, L)
    np.testing.assert_allclose(Q2, Q, atol=1e-12)
    for q in Q[:4]:
        J = np.asarray(m.strain_jacobian(q))
        J_fd = central_difference(lambda x: np.log(np.asarray(m.tendon_lengths(x)).ravel()), q, 1e-6)
        np.testing.assert_allclose(J, J_fd, rtol=1e-7, atol=1e-9)
        assert np.count_nonzero(np.abs(J[3:6, 3]) > 1e-9) > 0  # the slope couples s into the bend


def test_step_is_exact_with_slope(sloped: TendrilModel) -> None:
    m = sloped
    rng = np.random.default_rng(12)
    q = random_q(m, rng, 1, bend_scale=0.6)[0]
    eps = rng.normal(scale=0.03, size=9)
    eps[:3] = 0.0
    sol = solve_ivp(lambda _t, x: np.asarray(m.qdot_from_strain(x, eps)).ravel(), (0.0, 1.5), q,
                    method="DOP853", rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(np.asarray(m.step(q, eps, 1.5)).ravel(), sol.y[:, -1], atol=1e-11)


def test_calibrated_tip_function_matches_the_model(model: TendrilModel, sloped: TendrilModel) -> None:
    """One function of (payout, cal) reproduces each model built with that calibration."""
    f = model.calibrated_tip_function()  # built on the default robot: cal is an input
    rng = np.random.default_rng(7)
    for m in (model, sloped):
        act = Actuation(m)
        Q = random_q(m, rng, 20, bend_scale=0.8)
        (L,) = m.evaluate(m.tendon_lengths, Q)
        payout_tendon = L - act.zero_lengths()
        P, Qc = m.evaluate(f, payout_tendon, m.calibration)
        (p_ref, _R) = m.evaluate(m.tip_pose, Q)
        np.testing.assert_allclose(Qc, Q, atol=1e-12)
        np.testing.assert_allclose(P, p_ref, atol=1e-12)


def test_maps_are_inverse_for_symbolic_calibration() -> None:
    q = ca.SX.sym("q", 9)
    cal = ca.SX.sym("cal", N_CALIBRATION)
    back = calibrated_from_geometric(geometric_from_calibrated(q, cal), cal)
    f = ca.Function("f", [q, cal], [back - q])
    rng = np.random.default_rng(1)
    for _ in range(5):
        # the per-section gains, slopes and zero lengths, then the three couplings
        c = np.concatenate([np.tile([1.2, 0.7, 0.5, 0.3], 3) + rng.uniform(-0.1, 0.1, 12), rng.uniform(-0.8, 0.8, 3)])
        x = np.tile([0.4, 0.1, -0.2], 3) + rng.uniform(-0.05, 0.05, 9)
        assert np.abs(np.asarray(f(x, c))).max() < 1e-14


def test_position_limits_allow_for_the_smallest_gain(model: TendrilModel, sloped: TendrilModel) -> None:
    """Every configuration inside the limits maps to counts inside the position limits."""
    act = Actuation(sloped)
    lo, hi = act.position_limits()
    Q = random_q(sloped, np.random.default_rng(3), 2000)
    for j in (1, 2):  # the extremes: full bend at the length where the gain is smallest
        ang = np.linspace(0, 2 * np.pi, 10, endpoint=False)
        Q[:10, 3 * j + 1] = sloped.bend_max[j] * np.cos(ang)
        Q[:10, 3 * j + 2] = sloped.bend_max[j] * np.sin(ang)
    Q[:10, 3] = sloped.q_lower[3]   # middle: positive slope, smallest gain at its shortest
    Q[:10, 6] = sloped.q_upper[6]   # tip: negative slope, smallest gain at its longest
    counts = act.counts_from_q(Q)
    assert np.all(counts >= lo) and np.all(counts <= hi)


def test_slope_that_makes_the_gain_non_positive_is_refused(default_doc: dict) -> None:
    default_doc["sections"][1]["calibration"].update(bending_gain=0.2, bending_gain_per_mm=-0.01)
    with pytest.raises(RobotInputError, match=r"sections\[1\]\.middle\.calibration\.bending_gain_per_mm"):
        parse_robot(default_doc, source="<test>")
