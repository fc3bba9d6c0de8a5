"""The statics layer (tendril_model/statics.py, docs/statics.md): limits and independent checks.

References: the kinematic model (stiff taut tendons), a closed-form linear solve of the
straight robot's axial balance (spring law), the shape invariance of a slack tendon, an
independent NumPy energy with the exact hinge max(0, e) minimised by scipy.optimize (second
solver), central finite differences (the implicit-function-theorem Jacobian) and the exact
inverse (commanded lengths from a shape). Units: SI (m, rad, N).
"""

from __future__ import annotations

import tomllib

import numpy as np
import pytest
from scipy.optimize import minimize

from tendril_model import RobotDescription, TendrilModel, load_default_robot, parse_robot
from tendril_model.description import default_robot_text
from tendril_model.errors import RobotInputError
from tendril_model.statics import EA, StaticsModel, statics_vector

# a bent, reachable shape (every middle/tip tension > 0 at the test robot's parameters)
Q_BENT = np.array([0.616, 0.03, 0.0, 0.32, 0.15, 0.05, 0.16, 0.0, -0.3])


def statics_robot(calibration: dict | None = None, **statics) -> RobotDescription:
    """The default robot with model = "statics", softer backbones (so bends are reachable
    with the spring forces) and the given [statics] overrides (file units)."""
    doc = tomllib.loads(default_robot_text())
    st = doc["statics"]
    st.update(model="statics", tendon_stiffness_n=300.0)
    st["base"]["bending_stiffness_n_mm2"] = 5e4
    st["middle"]["bending_stiffness_n_mm2"] = 4000.0
    st["tip"]["bending_stiffness_n_mm2"] = 400.0
    for key, value in statics.items():
        section, _, field = key.partition("__")
        if field:
            st[section][field] = value
        else:
            st[key] = value
    for s in doc["sections"]:
        s["calibration"].update((calibration or {}).get(s["name"], {}))
    return parse_robot(doc, source="<statics test robot>")


@pytest.fixture(scope="module")
def sm() -> StaticsModel:
    return StaticsModel(TendrilModel(statics_robot()))


def _solve(sm: StaticsModel, L: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    q, T, res = sm.equilibrium(L)
    return np.array(q).ravel(), np.array(T).ravel(), float(res)


# --------------------------------------------------------------------------------------
# robot file


def test_default_robot_is_kinematic_and_its_table_parses():
    robot = load_default_robot()
    st = robot.statics
    assert st.model == "kinematic" and not st.enabled
    assert st.spring_rate_n_per_m[1] == pytest.approx(175.0 / 12) and st.spring_rate_n_per_m[0] == 0.0
    assert st.spring_preload_n == (0.0, 2.44, 4.51)
    doc = tomllib.loads(default_robot_text())
    del doc["statics"]
    bare = parse_robot(doc)
    assert bare.statics.model == "kinematic"
    # without the table the spring stack's push is derived from [sections.spring]
    assert bare.statics.spring_preload_n[2] == pytest.approx(0.403 / 7 * (7 * 25.2 - 98.0))
    assert bare.sections == robot.sections


@pytest.mark.parametrize("edit, message", [
    ({"model": "dynamic"}, "statics.model"),
    ({"tendon_stiffnes_n": 1.0}, "only the keys"),
    ({"tension_max_n": -1.0}, "tension_max_n"),
    ({"base": {"spring_count": 3}}, "no spring keys"),
    ({"tip": {"spring_count": 0}}, "statics.tip.spring_count"),
    ({"middle": {"stiffness": 1.0}}, "only bending_stiffness_n_mm2"),
])
def test_invalid_statics_tables_are_refused_with_the_field(edit, message):
    doc = tomllib.loads(default_robot_text())
    for k, v in edit.items():
        doc["statics"][k] = v
    with pytest.raises(RobotInputError, match=message):
        parse_robot(doc, source="r.toml")


# --------------------------------------------------------------------------------------
# limits


def test_stiff_taut_tendons_give_the_kinematic_model_exactly():
    """EA -> infinity with commands the kinematic model holds taut: q -> q_from_lengths(L),
    the error falls as 1/EA, also through a non-trivial calibration."""
    cal = {"middle": {"bending_gain": 1.2, "extension_gain": 0.9}, "tip": {"bending_gain": 1.1}}
    errors = []
    for ea in (1e4, 1e6, 1e8, 1e10):
        sm = StaticsModel(TendrilModel(statics_robot(cal, tendon_stiffness_n=ea)))
        m = sm.model
        L = np.array(sm.commanded_lengths(Q_BENT)[0]).ravel()
        q, T, res = _solve(sm, L)
        q_kin = np.array(m.q_from_lengths(L)).ravel()
        assert res < 1e-9 + 1e-15 * ea                 # N: rounding of k * stretch
        assert T[3:].min() > 0.05                       # all middle and tip tendons taut
        errors.append(np.abs(q - q_kin).max())
    assert errors[-1] < 2e-8                             # rad: T l / (EA R) at EA = 1e10 N
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    assert np.all((ratios > 50) & (ratios < 200)), errors   # ~100x per 100x stiffer


def test_straight_robot_under_axial_load_follows_the_spring_law(sm):
    """Straight commands: the middle and tip lengths solve the linear axial balance
    F0_t - c_t (s_t - s_t,min) = 3 T_t,  F0_m - c_m (s_m - s_m,min) = 3 T_m + 3 T_t
    with T = EA (l - l_cmd) / l_cmd (all taut), solved here independently with NumPy."""
    q = np.array([0.616, 0, 0, 0.33, 0, 0, 0.15, 0, 0])
    L = np.array(sm.model.tendon_lengths(q)).ravel() - np.array([0, 0, 0, 5e-3, 5e-3, 5e-3, 2e-3, 2e-3, 2e-3])
    qs, T, _ = _solve(sm, L)
    st = sm.model.robot.statics
    ea, (c_m, c_t), (f_m, f_t) = st.tendon_stiffness_n, st.spring_rate_n_per_m[1:], st.spring_preload_n[1:]
    lo_m, lo_t = sm.s_min[1], sm.s_min[2]
    l_m, l_t = L[3], L[6]
    # unknowns (s_m, s_t); tendon lengths 0.616 + s_m and 0.616 + s_m + s_t
    A = np.array([[c_m + 3 * ea / l_m + 3 * ea / l_t, 3 * ea / l_t],
                  [3 * ea / l_t, c_t + 3 * ea / l_t]])
    rhs = np.array([f_m + c_m * lo_m + 3 * ea / l_m * (l_m - 0.616) + 3 * ea / l_t * (l_t - 0.616),
                    f_t + c_t * lo_t + 3 * ea / l_t * (l_t - 0.616)])
    s_m, s_t = np.linalg.solve(A, rhs)
    # the smooth hinge (width tau) shifts a taut tendon by tau^2 / (4 T k): ~3e-9 m here
    assert qs[3] == pytest.approx(s_m, abs=1e-8) and qs[6] == pytest.approx(s_t, abs=1e-8)
    np.testing.assert_allclose(qs[[1, 2, 4, 5, 7, 8]], 0.0, atol=1e-12)
    # the spring law, section by section, with the tensions the layer reports
    assert f_t - c_t * (qs[6] - lo_t) == pytest.approx(T[6:].sum(), rel=1e-8)
    assert f_m - c_m * (qs[3] - lo_m) == pytest.approx(T[3:].sum(), rel=1e-8)
    assert T[3:].min() > 0.1


@pytest.mark.parametrize("width, tol", [(1e-3, 1e-7), (1e-5, 1e-11)])
def test_a_paid_out_tendon_goes_slack_and_leaves_the_shape_to_the_others(width, tol):
    """A slack tendon keeps a tension of tau^2 / (4 k |e|) from the smoothing: the shape is
    independent of further pay-out to that order (tau = hinge width)."""
    sm = StaticsModel(TendrilModel(statics_robot(hinge_width_n=width)))
    L = np.array(sm.commanded_lengths(Q_BENT)[0]).ravel()
    shapes = []
    for extra in (0.02, 0.04):
        Lp = L.copy()
        Lp[7] += extra                                   # tip tendon 2 paid out beyond the geometry
        q, T, res = _solve(sm, Lp)
        assert res < 1e-9
        assert 0.0 <= T[7] < width**2 / (4 * 300.0 / Lp[7] * 0.01)              # slack: no tension
        assert np.delete(T, [0, 1, 2, 7]).min() > 0.05   # the others still pull
        geometric = np.array(sm.model.tendon_lengths(q)).ravel()
        assert geometric[7] < Lp[7] - 1e-3               # the path is shorter than the tendon
        shapes.append(q)
    np.testing.assert_allclose(shapes[0], shapes[1], atol=tol)    # more pay-out changes nothing
    assert np.abs(shapes[0] - Q_BENT).max() > 1e-3                # but the shape did change


# --------------------------------------------------------------------------------------
# independent solver, derivatives, inverse


def _numpy_energy(sm: StaticsModel, L: np.ndarray):
    """V and dV/dx with the exact hinge max(0, e), written from docs/statics.md in NumPy."""
    p = sm.params
    k = p[EA] / L
    M = sm.M

    def fun(x: np.ndarray) -> tuple[float, np.ndarray]:
        qg = np.concatenate([[sm.s_base], x])
        e = M @ qg - L
        t = k * np.maximum(e, 0.0)
        V, grad = 0.5 * float(np.sum(k * np.maximum(e, 0.0) ** 2)), (M.T @ t)
        for j in range(3):
            s, b = qg[3 * j], qg[3 * j + 1:3 * j + 3]
            ei = p[3 + j]
            V += ei * (b @ b) / (2 * s)
            grad[3 * j] += -ei * (b @ b) / (2 * s**2)
            grad[3 * j + 1:3 * j + 3] += ei * b / s
            if j:
                ds = s - sm.s_min[j]
                V += -p[9 + j] * ds + 0.5 * p[6 + j] * ds**2 + 0.5 * p[2] * min(ds, 0.0) ** 2
                grad[3 * j] += -p[9 + j] + p[6 + j] * ds + p[2] * min(ds, 0.0)
        return V, grad[1:]
    return fun


def test_equilibrium_matches_scipy_on_an_independent_energy(sm):
    """A general command (two tendons slack, one section against nothing in particular):
    the layer's damped Newton and scipy's BFGS on the NumPy energy agree."""
    L = np.array(sm.model.tendon_lengths(Q_BENT)).ravel() + np.array([0, 0, 0, 0, 8e-3, 0, 0, -3e-3, 6e-3])
    q, T, res = _solve(sm, L)
    fun = _numpy_energy(sm, L)
    x0 = np.linalg.solve(sm.M, L)[1:]
    ref = minimize(fun, x0, jac=True, method="BFGS", options={"gtol": 1e-11, "maxiter": 10000})
    q_g = np.array(sm.model.geometric_q(q)).ravel()
    np.testing.assert_allclose(q_g[1:], ref.x, atol=2e-6)
    assert res < 1e-9 and (T < 1e-4).sum() >= 1


def test_implicit_jacobian_matches_finite_differences(sm):
    L = np.array(sm.commanded_lengths(Q_BENT)[0]).ravel()
    L[4] += 1e-2                                        # one middle tendon slack
    J = np.array(sm.equilibrium_jacobian(L))
    h = 1e-6
    fd = np.column_stack([(_solve(sm, L + h * e)[0] - _solve(sm, L - h * e)[0]) / (2 * h) for e in np.eye(9)])
    np.testing.assert_allclose(J, fd, atol=1e-5 * np.abs(fd).max())
    assert np.abs(J[:, 4]).max() < 1e-4 * np.abs(J).max()   # the slack tendon moves nothing


def test_inverse_round_trip_and_tension_budget(sm):
    l_cmd, T = (np.array(v).ravel() for v in sm.commanded_lengths(Q_BENT))
    q, T_eq, res = _solve(sm, l_cmd)
    np.testing.assert_allclose(q, Q_BENT, atol=1e-10)
    np.testing.assert_allclose(T_eq, T, atol=1e-8)
    assert T[:3].min() == pytest.approx(sm.base_pretension_n)
    np.testing.assert_allclose(np.array(sm.residual(Q_BENT, l_cmd)).ravel(), 0.0, atol=1e-10)
    assert sm.tension_violations(T[None]) == []
    assert sm.tension_violations(np.full((1, 9), 50.0))[0].startswith("knot 0: tendon 0 tension 50 N")


def test_numpy_batch_and_casadi_solve_agree_over_a_trajectory(sm):
    m = sm.model
    Q = np.tile(Q_BENT, (40, 1))
    Q[:, 4] += np.linspace(-0.3, 0.3, 40)
    Q[:, 7] += np.linspace(0.0, 1.0, 40)
    L = m.evaluate(m.tendon_lengths, Q)[0]
    q_sx, T_sx, res_sx = m.evaluate(sm.equilibrium, L)
    q_np, T_np, res_np = sm.equilibrium_numeric(L)
    assert res_sx.max() < 1e-9 and res_np.max() < 1e-9
    np.testing.assert_allclose(q_sx, q_np, atol=1e-8)
    np.testing.assert_allclose(T_sx, T_np, atol=1e-8)
    assert statics_vector(m.robot.statics)[EA] == 300.0
