"""Forward kinematics by integrating the backbone's frame ODE (scipy.integrate.solve_ivp).

Robot base frame, m. Along section j, with σ in [0, 1] the fraction of its arc and q_j =
(s, b_x, b_y) its shown shape, the frame (p, R) obeys p' = s R e_z and R' = R [w]x with
w = (-b_y, b_x, 0): a constant curvature b / s about the axis perpendicular to the bend
direction, no torsion (shared/design/model.md §2, §5). The sections follow each other with
no joint: section j + 1 starts from section j's end frame. Many configurations are
integrated as one stacked system (its right-hand side is linear in the state), DOP853 with
``RTOL`` / ``ATOL`` (m and dimensionless rotation entries).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.integrate import solve_ivp

from planner.independent.robot_file import RobotSpec

RTOL = 1e-10
ATOL = 1e-12
CHUNK = 2048          # configurations per stacked system


def _section(p0: np.ndarray, R0: np.ndarray, q: np.ndarray, fractions: np.ndarray
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Integrate one section for K configurations from frames (p0 (K, 3), R0 (K, 3, 3)):
    positions at ``fractions`` (K, F, 3) and the end frame."""
    K = len(q)
    s, bx, by = q[:, 0], q[:, 1], q[:, 2]
    bx_, by_, s_ = bx[:, None], by[:, None], s[:, None]

    def rhs(_t: float, y: np.ndarray) -> np.ndarray:
        # R [w]x with [w]x = [[0, 0, bx], [0, 0, by], [-bx, -by, 0]], column by column
        R = y.reshape(K, 12)[:, 3:].reshape(K, 3, 3)
        out = np.empty((K, 4, 3))
        out[:, 0] = s_ * R[:, :, 2]
        out[:, 1] = -bx_ * R[:, :, 2]
        out[:, 2] = -by_ * R[:, :, 2]
        out[:, 3] = bx_ * R[:, :, 0] + by_ * R[:, :, 1]
        dR = out[:, 1:].transpose(0, 2, 1)           # (K, row i, column l)
        return np.concatenate([out[:, 0], dR.reshape(K, 9)], axis=1).ravel()

    y0 = np.concatenate([p0, R0.reshape(K, 9)], axis=1).ravel()
    ev = np.union1d(fractions, [1.0])
    sol = solve_ivp(rhs, (0.0, 1.0), y0, method="DOP853", t_eval=ev, rtol=RTOL, atol=ATOL)
    if not sol.success:
        raise RuntimeError(f"frame ODE failed: {sol.message}")
    Y = sol.y.reshape(K, 12, len(ev))
    pts = Y[:, :3, np.searchsorted(ev, fractions)].transpose(0, 2, 1)
    return pts, Y[:, :3, -1], Y[:, 3:, -1].reshape(K, 3, 3)


def chain_points(Q: np.ndarray, fractions: Sequence[np.ndarray]) -> tuple[list[np.ndarray], np.ndarray, np.ndarray]:
    """Shapes Q (K, 9) -> per section the backbone points at its ``fractions`` (K, F_j, 3), and
    the tip frame (p (K, 3), R (K, 3, 3)), robot base frame, m."""
    Q = np.atleast_2d(np.asarray(Q, float))
    parts: list[list[np.ndarray]] = [[] for _ in range(3)]
    tips_p, tips_R = [], []
    for a in range(0, len(Q), CHUNK):
        q = Q[a:a + CHUNK]
        p = np.zeros((len(q), 3))
        R = np.broadcast_to(np.eye(3), (len(q), 3, 3)).copy()
        for j in range(3):
            pts, p, R = _section(p, R, q[:, 3 * j:3 * j + 3], np.asarray(fractions[j], float))
            parts[j].append(pts)
        tips_p.append(p)
        tips_R.append(R)
    return [np.concatenate(x) for x in parts], np.concatenate(tips_p), np.concatenate(tips_R)


def sagitta(q: np.ndarray, pieces: int) -> np.ndarray:
    """(K,) largest gap (m) between a section's arc and the chords of ``pieces`` equal sub-arcs:
    radius of curvature s / γ times 1 - cos(γ / 2n) = 2 sin²(γ / 4n)."""
    gamma = np.hypot(q[:, 1], q[:, 2])
    safe = np.where(gamma > 1e-12, gamma, 1.0)
    return np.where(gamma > 1e-12, q[:, 0] / safe * 2 * np.sin(safe / (4 * pieces)) ** 2, 0.0)


def capsule_ends(robot: RobotSpec, Q: np.ndarray) -> np.ndarray:
    """(K, C, 3) the distal end of every capsule (robot frame, m): the arc points at the
    fractions i / n of each section (i = 1..n), section-major."""
    pts, _, _ = chain_points(Q, [np.arange(1, s.capsules + 1) / s.capsules for s in robot.sections])
    return np.concatenate(pts, axis=1)


def capsule_chain(robot: RobotSpec, Q: np.ndarray, ends: np.ndarray | None = None
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Capsules (K, C, 3) axis ends a, b and radii (K, C), robot frame: per section its
    ``capsules`` equal arc pieces, chords between the arc points, radius the spacer radius plus
    the chord's sagitta (so the straight capsule covers the arc). Capsule order: section-major,
    proximal to distal. ``ends``: :func:`capsule_ends` of Q when already known."""
    Q = np.atleast_2d(Q)
    B = capsule_ends(robot, Q) if ends is None else ends
    A = np.concatenate([np.zeros((len(Q), 1, 3)), B[:, :-1]], axis=1)
    r = np.concatenate([np.repeat((sec.radius + sagitta(Q[:, 3 * j:3 * j + 3], sec.capsules))[:, None],
                                  sec.capsules, axis=1) for j, sec in enumerate(robot.sections)], axis=1)
    return A, B, r
