"""Counts -> tendon path lengths -> section shapes, re-derived from the robot file alone.

Motor order 0..8 for counts; tendon order section-major (base 1-3, middle 1-3, tip 1-3).
SI: lengths m, bends rad. Pay-out of motor m is ``counts_m / counts_per_m[m]`` (the count
sign is inside counts_per_m) relative to the zero reference, where every section has its
calibration zero length and is straight, so tendon (j, i) is ``sum_{k<=j} z_k`` long.
Coupling (shared/design/model.md §6, C1): tendon i of section j crosses every section k <= j
at section j's radius and angle, so ``L_ji = sum_{k<=j} (s_k - R_j b_k . n(theta_ji))`` in
the geometric shape (s_g, b_g); the shape the robot shows follows from the calibration
(§9): ``s = z + g_e (s_g - z)``, ``b = (g_b + k (s - z)) b_g``.
"""

from __future__ import annotations

import math

import numpy as np

from planner.independent.robot_file import RobotSpec


def tendon_rows(robot: RobotSpec, j: int) -> np.ndarray:
    """(3, 3): tendon i of section j sees a section's (s, b_x, b_y) as [1, -R cos th, -R sin th]."""
    sec = robot.sections[j]
    th = np.asarray(sec.angles)
    return np.column_stack([np.ones(3), -sec.tendon_radius * np.cos(th), -sec.tendon_radius * np.sin(th)])


def motor_of_tendon(robot: RobotSpec) -> np.ndarray:
    return np.array([m for sec in robot.sections for m in sec.motors])


def zero_lengths(robot: RobotSpec) -> np.ndarray:
    """(9,) tendon path lengths (m) at the zero reference."""
    z = np.cumsum([sec.zero_length for sec in robot.sections])
    return np.repeat(z, 3)


def lengths_from_counts(robot: RobotSpec, counts: np.ndarray) -> np.ndarray:
    """(K, 9) motor counts -> (K, 9) tendon path lengths (m, tendon order)."""
    payout = np.atleast_2d(np.asarray(counts, float)) / np.asarray(robot.counts_per_m)
    return zero_lengths(robot) + payout[:, motor_of_tendon(robot)]


def lengths_from_shape(robot: RobotSpec, Qg: np.ndarray) -> np.ndarray:
    """(K, 9) geometric shapes -> (K, 9) tendon path lengths (m), C1: L_ji = sum_{k<=j} rows_j q_k."""
    Qg = np.atleast_2d(Qg)
    L = np.zeros_like(Qg)
    for j in range(3):
        A = tendon_rows(robot, j)
        for k in range(j + 1):
            L[:, 3 * j:3 * j + 3] += Qg[:, 3 * k:3 * k + 3] @ A.T
    return L


def geometric_shape(robot: RobotSpec, L: np.ndarray) -> np.ndarray:
    """(K, 9) tendon lengths -> (K, 9) geometric (s_g, b_g) per section, by forward substitution."""
    L = np.atleast_2d(L)
    out = np.empty_like(L)
    for j in range(3):
        A = tendon_rows(robot, j)
        rhs = L[:, 3 * j:3 * j + 3].copy()
        for k in range(j):
            rhs -= out[:, 3 * k:3 * k + 3] @ A.T
        out[:, 3 * j:3 * j + 3] = np.linalg.solve(A, rhs.T).T
    return out


def shown_shape(robot: RobotSpec, Qg: np.ndarray) -> np.ndarray:
    """Geometric shapes (K, 9) -> the shapes the robot shows (K, 9) through the calibration."""
    Q = np.empty_like(Qg)
    secs = robot.sections
    for j, sec in enumerate(secs):
        s = sec.zero_length + sec.gain_extension * (Qg[:, 3 * j] - sec.zero_length)
        if j + 1 < len(secs) and sec.coupling:
            s = s + sec.coupling * (Qg[:, 3 * (j + 1)] - secs[j + 1].zero_length)
        gain = sec.gain_bend + sec.gain_bend_slope * (s - sec.zero_length)
        Q[:, 3 * j] = s
        Q[:, 3 * j + 1:3 * j + 3] = gain[:, None] * Qg[:, 3 * j + 1:3 * j + 3]
    return Q


def shapes_from_counts(robot: RobotSpec, counts: np.ndarray) -> np.ndarray:
    """(K, 9) counts -> (K, 9) shown shapes (s m, b rad per section)."""
    return shown_shape(robot, geometric_shape(robot, lengths_from_counts(robot, counts)))


def count_limits(robot: RobotSpec) -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper) counts per motor that a shape inside the section length and bend limits
    can need: tendon (j, i) spans sum_{k<=j} [s_g,k range] -/+ R_j |b_g,k|max. Rounded outwards
    (the shape limits, checked densely, are the sharp test; these catch a wild count)."""
    lo, hi = np.zeros(9), np.zeros(9)
    ranges = _geometric_ranges(robot)
    for j in range(3):
        for k in range(j + 1):
            sk = robot.sections[k]
            s_lo, s_hi = ranges[k]
            g = min(sk.gain_bend + sk.gain_bend_slope * (x - sk.zero_length) for x in (sk.length_min, sk.length_max))
            reach = robot.sections[j].tendon_radius * sk.bend_max / g
            lo[3 * j:3 * j + 3] += s_lo - reach
            hi[3 * j:3 * j + 3] += s_hi + reach
    per_motor = np.asarray(robot.counts_per_m)
    c_lo = np.empty(9)
    c_hi = np.empty(9)
    for i, m in enumerate(motor_of_tendon(robot)):
        a, b = (lo[i] - zero_lengths(robot)[i]) * per_motor[m], (hi[i] - zero_lengths(robot)[i]) * per_motor[m]
        c_lo[m], c_hi[m] = math.floor(min(a, b)), math.ceil(max(a, b))
    return c_lo, c_hi


def _geometric_ranges(robot: RobotSpec) -> list[tuple[float, float]]:
    """Per section the geometric length range (m) over its shown length limits: invert
    s = z + g_e (s_g - z) + c dS' for every end of its own range and of the distal section's
    geometric extension dS' (from the tip down)."""
    out: list[tuple[float, float]] = []
    distal = [0.0]
    for sec in reversed(robot.sections):
        z = sec.zero_length
        ends = [z + (s - z - sec.coupling * d) / sec.gain_extension
                for s in (sec.length_min, sec.length_max) for d in distal]
        out.insert(0, (min(ends), max(ends)))
        distal = [out[0][0] - z, out[0][1] - z]
    return out
