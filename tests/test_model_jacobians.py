"""Every derivative against central finite differences; exactness of step; continuity at b = 0."""

from __future__ import annotations

from collections.abc import Callable

import casadi as ca
import numpy as np
import pytest
from conftest import random_q
from scipy.integrate import solve_ivp

from tendril_model import TendrilModel
from tendril_model.arc import SERIES_GAMMA2


def stacked(fn: ca.Function) -> tuple[ca.Function, ca.Function]:
    """(f(q) -> all outputs vec-stacked, jacobian of that wrt q), via ca.jacobian on an MX call."""
    q = ca.MX.sym("q", 9)
    outs = fn.call([q])
    y = ca.vertcat(*[ca.vec(o) for o in outs])
    return ca.Function("f", [q], [y]), ca.Function("J", [q], [ca.jacobian(y, q)])


def central_difference(f: Callable[[np.ndarray], np.ndarray], q: np.ndarray, h: float) -> np.ndarray:
    cols = []
    for i in range(q.size):
        e = np.zeros_like(q)
        e[i] = h
        cols.append((f(q + e) - f(q - e)) / (2 * h))
    return np.column_stack(cols)


@pytest.mark.parametrize("name", ["tip_pose", "backbone", "capsules", "prickles", "tendon_lengths"])
def test_jacobian_against_central_differences(model: TendrilModel, name: str) -> None:
    f, J = stacked(getattr(model, name))
    rng = np.random.default_rng(3)
    Q = random_q(model, rng, 6)
    Q[0, [1, 2, 4, 5, 7, 8]] = [0.0, 0.0, 3e-3, -2e-3, 0.0, 1e-13]  # at/near the series branch
    for q in Q:
        J_ad = np.asarray(J(q))
        J_fd = central_difference(lambda x: np.asarray(f(x)).ravel(), q, 1e-6)
        assert np.all(np.isfinite(J_ad))
        np.testing.assert_allclose(J_ad, J_fd, rtol=1e-6, atol=2e-8, err_msg=f"{name} at q={q}")


def test_strain_jacobian_is_derivative_of_log_lengths(model: TendrilModel) -> None:
    rng = np.random.default_rng(5)
    for q in random_q(model, rng, 6):
        J = np.asarray(model.strain_jacobian(q))
        J_fd = central_difference(lambda x: np.log(np.asarray(model.tendon_lengths(x)).ravel()), q, 1e-6)
        np.testing.assert_allclose(J, J_fd, rtol=1e-7, atol=1e-9)


def test_strain_jacobian_with_gains(make_model: Callable) -> None:
    def edit(doc: dict) -> None:
        doc["sections"][1]["calibration"].update(bending_gain=0.6, extension_gain=1.7)
        doc["sections"][2]["calibration"].update(bending_gain=1.3, extension_gain=0.8, zero_length_mm=120.0)

    m = make_model(edit)
    q = random_q(m, np.random.default_rng(9), 1)[0]
    J = np.asarray(m.strain_jacobian(q))
    J_fd = central_difference(lambda x: np.log(np.asarray(m.tendon_lengths(x)).ravel()), q, 1e-6)
    np.testing.assert_allclose(J, J_fd, rtol=1e-7, atol=1e-9)
    Js = [np.asarray(m.section_strain_jacobian[j](q)) for j in range(3)]
    for j in range(3):
        # section-local: the section's own tendon length inside section j, A_j q_g,j
        def local(x: np.ndarray, j: int = j) -> np.ndarray:
            qg = np.asarray(m.geometric_q(ca.DM(x))).ravel()
            return np.log(m.section_A[j] @ qg[3 * j:3 * j + 3])

        np.testing.assert_allclose(Js[j], central_difference(local, q, 1e-6)[:, 3 * j:3 * j + 3],
                                   rtol=1e-7, atol=1e-9)


def test_qdot_from_strain_inverts_strain_jacobian(model: TendrilModel) -> None:
    rng = np.random.default_rng(6)
    Q = random_q(model, rng, 20)
    E = rng.normal(scale=0.05, size=(20, 9))
    (Qd,) = model.evaluate(model.qdot_from_strain, Q, E)
    (J,) = model.evaluate(model.strain_jacobian, Q)
    np.testing.assert_allclose(np.einsum("kij,kj->ki", J, Qd), E, rtol=1e-10, atol=1e-13)


def test_step_is_exact_for_constant_strain_rate(model: TendrilModel) -> None:
    rng = np.random.default_rng(8)
    for q in random_q(model, rng, 4, bend_scale=0.7):
        eps = rng.normal(scale=0.05, size=9)
        dt = 2.0
        sol = solve_ivp(lambda _t, x, eps=eps: np.asarray(model.qdot_from_strain(x, eps)).ravel(),
                        (0.0, dt), q, method="DOP853", rtol=1e-12, atol=1e-14)
        q_next = np.asarray(model.step(q, eps, dt)).ravel()
        np.testing.assert_allclose(q_next, sol.y[:, -1], rtol=0, atol=1e-11)
        # and the defining property: L' = L * exp(eps dt)
        L0 = np.asarray(model.tendon_lengths(q)).ravel()
        L1 = np.asarray(model.tendon_lengths(q_next)).ravel()
        np.testing.assert_allclose(L1, L0 * np.exp(eps * dt), rtol=1e-13)


# ---------------------------------------------------------------------------------------
# continuity at and near b = 0


def stable_tip(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Reference chain from numerically stable coefficients: sin g/g = sinc, (1-cos g)/g^2 = sinc(g/2)^2/2."""
    R = np.eye(3)
    p = np.zeros(3)
    for j in range(3):
        s, bx, by = q[3 * j:3 * j + 3]
        g = np.hypot(bx, by)
        f1 = np.sinc(g / np.pi)
        f2 = 0.5 * np.sinc(g / (2 * np.pi)) ** 2
        W = np.array([[0, 0, bx], [0, 0, by], [-bx, -by, 0]])
        Rj = np.eye(3) + f1 * W + f2 * W @ W
        p = p + R @ np.array([s * f2 * bx, s * f2 * by, s * f1])
        R = R @ Rj
    return p, R


def test_tip_pose_continuous_across_series_threshold(model: TendrilModel) -> None:
    f, J = stacked(model.tip_pose)
    threshold = np.sqrt(SERIES_GAMMA2)
    mags = np.concatenate([[0.0], np.logspace(-12, -2, 41), threshold * (1 + np.array([-1e-9, 1e-9])),
                           np.logspace(-2, -1.5, 5)])
    base = np.array([0.616, 0, 0, 0.4, 0, 0, 0.15, 0, 0])
    directions = [(1.0, 0.0), (0.6, -0.8), (-np.sqrt(0.5), np.sqrt(0.5))]
    for dx, dy in directions:
        vals, jacs = [], []
        for g in mags:
            q = base.copy()
            q[[1, 4, 7]] = g * dx
            q[[2, 5, 8]] = g * dy
            v = np.asarray(f(q)).ravel()
            Jq = np.asarray(J(q))
            assert np.all(np.isfinite(v)) and np.all(np.isfinite(Jq)), f"NaN at |b| = {g}"
            p_ref, R_ref = stable_tip(q)
            np.testing.assert_allclose(v[:3], p_ref, rtol=0, atol=1e-12, err_msg=f"|b| = {g}")
            np.testing.assert_allclose(v[3:].reshape(3, 3, order="F"), R_ref, rtol=0, atol=1e-14)
            vals.append(v)
            jacs.append(Jq)
        # the two evaluations straddling gamma^2 = 1e-4 (index 42, 43) differ by ~ their distance
        i = 42
        assert np.max(np.abs(vals[i + 1] - vals[i])) < 1e-9
        assert np.max(np.abs(jacs[i + 1] - jacs[i])) < 1e-9
        # the Jacobian is Lipschitz in b: no jump anywhere between b = 0 and the threshold
        for g, Jg in zip(mags, jacs, strict=True):
            assert np.max(np.abs(Jg - jacs[0])) <= 5.0 * g + 1e-14, f"|b| = {g}"
        # and equals central differences of the independent stable reference
        for k in (0, 20, 41, 42, 43):
            q = base.copy()
            q[[1, 4, 7]] = mags[k] * dx
            q[[2, 5, 8]] = mags[k] * dy

            def ref(x: np.ndarray) -> np.ndarray:
                p_r, R_r = stable_tip(x)
                return np.concatenate([p_r, R_r.ravel(order="F")])

            np.testing.assert_allclose(jacs[k], central_difference(ref, q, 1e-6), rtol=0, atol=1e-9)


def test_no_nan_derivatives_exactly_straight(model: TendrilModel) -> None:
    q = ca.MX.sym("q", 9)
    q0 = np.array([0.616, 0, 0, 0.4, 0, 0, 0.15, 0, 0])
    for name in ("tip_pose", "backbone", "capsules", "prickles"):
        outs = getattr(model, name).call([q])
        y = ca.vertcat(*[ca.vec(o) for o in outs])
        J = ca.Function("J", [q], [ca.jacobian(y, q)])
        H = ca.Function("H", [q], [ca.hessian(ca.sumsqr(y), q)[0]])
        assert np.all(np.isfinite(np.asarray(J(q0)))), name
        assert np.all(np.isfinite(np.asarray(H(q0)))), name
    p, R = model.tip_pose(q0)
    np.testing.assert_allclose(np.asarray(p).ravel(), [0, 0, 1.166], atol=1e-15)


def test_first_derivative_at_straight_matches_small_angle_geometry(model: TendrilModel) -> None:
    """At b = 0, dp_tip/db_x of the tip section alone is s/2 along x (arc sagging toward +x)."""
    _, J = stacked(model.tip_pose)
    q0 = np.array([0.616, 0, 0, 0.4, 0, 0, 0.15, 0, 0])
    Jq = np.asarray(J(q0))
    assert Jq[0, 7] == pytest.approx(0.15 / 2, abs=1e-14)
    assert Jq[1, 8] == pytest.approx(0.15 / 2, abs=1e-14)
    # a base bend rotates everything distal: dp_x/db_x,base = s_base/2 + (s_mid + s_tip)
    assert Jq[0, 1] == pytest.approx(0.616 / 2 + 0.55, abs=1e-14)
