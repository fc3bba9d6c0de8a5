"""Constant-curvature arc of one section in singularity-free coordinates q = (s, b_x, b_y).

Every formula here is written once, as CasADi SX expressions (docs/model.md §4-5).
Units: s in m, b in rad (bend vector, |b| = bend angle gamma, direction = bend direction
phi). Frames: the section's base frame, z along the backbone tangent, x towards the
section's tendon 1 reference (angle 0), angles ccw about +z. The frames are torsion-free
(parallel transport), so tendon angles are the same in every section frame.
"""

from __future__ import annotations

import casadi as ca

# Below this gamma^2 the series in gamma^2 is used (its truncation error is ~gamma^6/5040).
SERIES_GAMMA2 = 1e-4


def arc_coefficients(gamma2: ca.SX) -> tuple[ca.SX, ca.SX]:
    """Return (sin g / g, (1 - cos g) / g^2) as smooth functions of g^2 = |b|^2.

    Near b = 0 the series in g^2 is used (no square root at b = 0), and the exact branch's
    argument is guarded so neither branch can produce NaN values or derivatives.
    """
    small = gamma2 < SERIES_GAMMA2
    g2_safe = ca.if_else(small, 1.0, gamma2)
    g = ca.sqrt(g2_safe)
    f1_exact = ca.sin(g) / g
    f2_exact = (1 - ca.cos(g)) / g2_safe
    f1_series = 1 - gamma2 / 6 + gamma2**2 / 120
    f2_series = 0.5 - gamma2 / 24 + gamma2**2 / 720
    return ca.if_else(small, f1_series, f1_exact), ca.if_else(small, f2_series, f2_exact)


def arc_transform(s: ca.SX, bx: ca.SX, by: ca.SX) -> tuple[ca.SX, ca.SX]:
    """Rotation (3x3) and position (3) of the arc's distal end in its base frame.

    R(b) = I + (sin g/g)[w]x + ((1 - cos g)/g^2)[w]x^2 with w = (-b_y, b_x, 0), and
    p = (s f2 b_x, s f2 b_y, s f1). Position in m.
    """
    f1, f2 = arc_coefficients(bx**2 + by**2)
    W = ca.vertcat(ca.horzcat(0, 0, bx), ca.horzcat(0, 0, by), ca.horzcat(-bx, -by, 0))
    R = ca.SX.eye(3) + f1 * W + f2 * (W @ W)
    p = ca.vertcat(s * f2 * bx, s * f2 * by, s * f1)
    return R, p


def arc_sagitta(s: ca.SX, bx: ca.SX, by: ca.SX, pieces: int) -> ca.SX:
    """Largest distance (m) between the arc and the chords of ``pieces`` equal sub-arcs.

    h = (1 - cos(g / 2n)) / kappa = s g f2(g / 2n) / (4 n^2). The tiny 1e-18 keeps the
    square root differentiable at b = 0 (bias below 1e-9 m).
    """
    g = ca.sqrt(bx**2 + by**2 + 1e-18)
    _, f2 = arc_coefficients((g / (2 * pieces)) ** 2)
    return s * g * f2 / (4 * pieces**2)
