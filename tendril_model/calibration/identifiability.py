"""Uncertainty and identifiability of a calibration fit (docs/calibration.md, docs/model.md §9).

The covariance comes from the Jacobian at the fit; the warnings name the parameters the data
cannot tell apart, those that ended at a bound, and an unidentified handedness.
Units: Jacobians in mm per display unit, residuals in mm, costs in mm^2, parameter values
and bound ranges in display units (mm, deg, s, dimensionless gains, 1/mm).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tendril_model.calibration.problem import CalibrationProblem

CORRELATION_WARN = 0.95      # |correlation| above which a pair is reported
SINGULAR_WARN = 0.02         # normalised singular value below which a combination is reported


@dataclass(frozen=True)
class Uncertainty:
    """Covariance of the free parameters (display units), their standard errors and correlations."""

    free_names: list[str]
    covariance: np.ndarray
    standard_errors: np.ndarray
    correlation: np.ndarray
    sigma_mm: float           # residual standard deviation per coordinate
    dof: int
    normalised_singular_values: np.ndarray
    right_singular_vectors: np.ndarray   # columns: combinations of the normalised free parameters
    column_norms: np.ndarray  # |dm/dparam| over the fit rows, mm per display unit


def uncertainty(J: np.ndarray, r: np.ndarray, free_names: list[str]) -> Uncertainty:
    """``cov = s^2 (J^T J)^+`` with ``s^2 = |r|^2 / (m - p)`` (the residual variance).

    ``J`` (m, p) is in mm per display unit; the inverse goes through the SVD of the
    column-normalised ``J``; parameters in a direction with no information get an infinite
    standard error.
    """
    m, p = J.shape
    dof = max(m - p, 1)
    s2 = float(r @ r) / dof
    norms = np.linalg.norm(J, axis=0)
    scale = np.where(norms > 0, norms, 1.0)
    _u, sv, vt = np.linalg.svd(J / scale, full_matrices=False)
    rel = sv / sv[0] if sv.size and sv[0] > 0 else np.zeros_like(sv)
    ok = rel > 1e-10
    cov = s2 * ((vt[ok].T / sv[ok] ** 2) @ vt[ok]) / np.outer(scale, scale)
    se = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    lost = (np.abs(vt[~ok]).max(axis=0) > 1e-6) if (~ok).any() else np.zeros(p, dtype=bool)
    se[lost | (norms == 0)] = np.inf
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(se, se)
    corr[~np.isfinite(corr)] = np.nan
    return Uncertainty(free_names, cov, se, corr, math.sqrt(s2), dof, rel, vt.T, norms)


def _combination(names: list[str], vec: np.ndarray) -> str:
    order = np.argsort(-np.abs(vec))
    parts = [f"{vec[i]:+.2f} {names[i]}" for i in order if abs(vec[i]) >= 0.2]
    return " ".join(parts)


def identifiability_warnings(unc: Uncertainty, ranges: np.ndarray) -> list[str]:
    """Warnings for parameters the data cannot tell apart (see docs/calibration.md).

    * a parameter whose whole bound range moves the predicted tips by less than 1 um;
    * each direction of the column-normalised Jacobian with a singular value below
      :data:`SINGULAR_WARN` of the largest, naming the parameters in it;
    * the pairs with |correlation| above :data:`CORRELATION_WARN` not already named together.
    """
    names = unc.free_names
    out = []
    dead = unc.column_norms * ranges < 1e-3
    for i in np.flatnonzero(dead):
        out.append(f"{names[i]} is not identified: the data do not depend on it (fix it with --fix)")
    corr = np.nan_to_num(unc.correlation, nan=0.0)
    strong = (np.abs(corr) > CORRELATION_WARN) & ~np.eye(len(names), dtype=bool)
    strong[dead] = strong[:, dead] = False
    groups: list[set[int]] = []
    for k, s in enumerate(unc.normalised_singular_values):
        vec = unc.right_singular_vectors[:, k]
        members = [int(i) for i in np.argsort(-np.abs(vec)) if abs(vec[i]) >= 0.2 and not dead[i]]
        if s >= SINGULAR_WARN or not members:
            continue
        joined = [int(j) for j in np.flatnonzero(strong[members].any(axis=0)) if j not in members]
        groups.append(set(members + joined))
        partner = {j: max(members, key=lambda i, j=j: abs(corr[i, j])) for j in joined}
        linked = ", ".join(f"{names[j]} ~ {names[i]} {corr[i, j]:+.3f}" for j, i in partner.items())
        out.append(f"{', '.join(names[i] for i in members + joined)} cannot be told apart by this data "
                   f"(normalised singular value {s:.2g} for the combination {_combination(names, vec)}"
                   + (f"; correlated with it: {linked}" if linked else "")
                   + "): fix or measure one of them, or collect data that separates them (docs/model.md §9)")
    pairs = []
    for i in range(len(names)):
        for j in range(i + 1, len(names)):
            c = unc.correlation[i, j]
            covered = any(i in g and j in g for g in groups)
            if strong[i, j] and not covered:
                pairs.append(f"{names[i]} ~ {names[j]} ({c:+.3f})")
    if pairs:
        out.append(f"parameters that trade off against each other (|correlation| > {CORRELATION_WARN}): "
                   + ", ".join(pairs))
    return out


def bound_warnings(problem: CalibrationProblem, values: np.ndarray) -> list[str]:
    """A warning for each free parameter (except the yaw, which wraps) that ended at a bound."""
    out = []
    for p, v in zip(problem.parameters, values, strict=True):
        if not p.free or p.name == "frame.yaw_deg":
            continue
        tol = 1e-6 * (p.upper - p.lower)
        if v <= p.lower + tol or v >= p.upper - tol:
            unit = f" {p.unit}" if p.unit else ""
            out.append(f"{p.name} ended at its bound ({v:.6g}{unit}; bounds [{p.lower:g}, {p.upper:g}]): the data "
                       f"pull it further; a trade-off named above, or a missing model term, can cause this")
    return out


def handedness_warning(best_handedness: str, best_cost: float, other_cost: float | None) -> str | None:
    """A warning when the mirrored frame fits within 10 % of the best cost (mm^2), else ``None``."""
    if other_cost is None or other_cost > 1.1 * best_cost:
        return None
    return (f"the handedness of the measurement frame is not identified: {best_handedness}-handed "
            f"fits only {other_cost / max(best_cost, 1e-300):.3f}x better than the mirror; give "
            f"--handedness if you know it")
