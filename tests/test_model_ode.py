"""Independent numerical integration of the rod equations and of the 3-D tendon paths.

R' = R [u]x, p' = R e_z with the section's body-frame curvature u = (-b_y, b_x, 0)/s
(bending about the axis perpendicular to b: b = (gamma, 0) bends toward +x), integrated in mm
through the three sections; each tendon's path length is the integral of |d(p + R r)/ds|
with r = R_j (cos th, sin th, 0) in every section k <= j (holes aligned, torsion-free frames).
"""

from __future__ import annotations

import numpy as np
from conftest import random_q
from scipy.integrate import solve_ivp

from tendril_model import TendrilModel

MM = 1e-3


def hat(w: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def integrate_robot(m: TendrilModel, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Tip position (m), tip rotation and the 9 tendon path lengths (m) by DOP853 in mm."""
    secs = m.robot.sections
    offsets = [
        np.array([[secs[j].tendon_radius_m / MM * np.cos(t), secs[j].tendon_radius_m / MM * np.sin(t), 0.0]
                  for t in secs[j].tendon_angles_rad])
        for j in range(3)
    ]
    R = np.eye(3)
    p = np.zeros(3)
    L = np.zeros(9)
    ez = np.array([0.0, 0.0, 1.0])
    for k in range(3):
        s_mm = q[3 * k] / MM
        u = np.array([-q[3 * k + 2], q[3 * k + 1], 0.0]) / s_mm
        U = hat(u)
        active = [(j, i) for j in range(k, 3) for i in range(3)]

        def rhs(_t: float, y: np.ndarray, U: np.ndarray = U, active: list = active) -> np.ndarray:
            Rt = y[:9].reshape(3, 3)
            dR = Rt @ U
            dp = Rt @ ez
            dl = [np.linalg.norm(dp + dR @ offsets[j][i]) for j, i in active]
            return np.concatenate([dR.ravel(), dp, dl])

        y0 = np.concatenate([R.ravel(), p, np.zeros(len(active))])
        sol = solve_ivp(rhs, (0.0, s_mm), y0, method="DOP853", rtol=1e-12, atol=1e-12)
        assert sol.success
        y = sol.y[:, -1]
        R = y[:9].reshape(3, 3)
        p = y[9:12]
        for n, (j, i) in enumerate(active):
            L[3 * j + i] += y[12 + n]
    return p * MM, R, L * MM


def test_tip_pose_and_tendon_paths_against_ode(model: TendrilModel) -> None:
    rng = np.random.default_rng(7)
    Q = random_q(model, rng, 12)
    Q[0, [1, 2, 4, 5, 7, 8]] = 0.0                      # straight
    Q[1, [1, 2, 4, 5, 7, 8]] = [model.bend_max[0], 0, -model.bend_max[1], 0, 0, model.bend_max[2]]  # extremes
    Q[2, [2, 5, 8]] = 1e-7                              # nearly straight (series branch)
    p, R = model.evaluate(model.tip_pose, Q)
    (L,) = model.evaluate(model.tendon_lengths, Q)
    for n, q in enumerate(Q):
        p_ref, R_ref, L_ref = integrate_robot(model, q)
        np.testing.assert_allclose(p[n], p_ref, rtol=0, atol=1e-8, err_msg=f"tip position, q={q}")
        np.testing.assert_allclose(R[n], R_ref, rtol=0, atol=1e-9, err_msg=f"tip rotation, q={q}")
        np.testing.assert_allclose(L[n], L_ref, rtol=0, atol=1e-9, err_msg=f"tendon lengths, q={q}")


def test_section_frames_against_ode(model: TendrilModel) -> None:
    """Intermediate frames (arc fraction) equal the ODE solution at that arclength."""
    rng = np.random.default_rng(11)
    q = random_q(model, rng, 1)[0]
    for j in range(3):
        for frac in (0.0, 0.3, 0.77, 1.0):
            # the robot cut at arclength frac * s_j of section j (same curvature b/s)
            t = q.copy()
            t[3 * j:3 * j + 3] *= max(frac, 1e-9)
            p_ref, R_ref = pose_at_end_of(t, j)
            p_f, R_f = model.section_frame[j](q, frac)
            np.testing.assert_allclose(np.asarray(p_f).ravel(), p_ref, atol=1e-8)
            np.testing.assert_allclose(np.asarray(R_f), R_ref, atol=1e-9)


def pose_at_end_of(q: np.ndarray, last: int) -> tuple[np.ndarray, np.ndarray]:
    """ODE pose at the end of section ``last`` of configuration q (later sections ignored)."""
    R = np.eye(3)
    p = np.zeros(3)
    ez = np.array([0.0, 0.0, 1.0])
    for k in range(last + 1):
        s_mm = q[3 * k] / MM
        U = hat(np.array([-q[3 * k + 2], q[3 * k + 1], 0.0]) / s_mm)

        def rhs(_t: float, y: np.ndarray, U: np.ndarray = U) -> np.ndarray:
            Rt = y[:9].reshape(3, 3)
            return np.concatenate([(Rt @ U).ravel(), Rt @ ez])

        sol = solve_ivp(rhs, (0.0, s_mm), np.concatenate([R.ravel(), p]), method="DOP853",
                        rtol=1e-12, atol=1e-12)
        R = sol.y[:9, -1].reshape(3, 3)
        p = sol.y[9:12, -1]
    return p * MM, R
