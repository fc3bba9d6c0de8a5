"""Fitting the coupled-tendon models (:mod:`tendril_model.calibration.tendons`) to recordings,
and judging them only on rows they were not fitted to.

* :func:`fit`: bounded least squares (``scipy.optimize.least_squares``, trust-region
  reflective) of the tip residuals (mm) plus one residual per prior, ``(value - mean) / sd``
  (a Gaussian prior against 1 mm of tip noise per coordinate, so with ~1000 rows it only
  decides what the data cannot).
* :func:`blocked_cv`: contiguous folds in time (never shuffled rows) and forward chaining
  (fit on blocks 1..k, predict block k+1); every prediction comes from a fit that did not see
  its row.
* the scores and the choice of a model: :mod:`tendril_model.calibration.select`.

Units: tips and errors in mm, tracker frame; parameters in display units (deg, mm, gains, log
ratios).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from tendril_model.calibration.tendons import Geometry, Spec, predict, predict_jacobian

NOISE_MM = 1.0          # tip noise the priors are weighed against, mm per coordinate


@dataclass
class Fit:
    """One fit: values (display units), cost, evaluations, standard errors and correlations."""

    kind: str
    spec: Spec
    values: np.ndarray
    cost: float
    nfev: int
    standard_errors: np.ndarray     # nan for fixed parameters
    correlation: np.ndarray         # (n_free, n_free)


def _prior_rows(spec: Spec, free: np.ndarray) -> np.ndarray:
    sd = spec.prior_sd[free]
    return np.flatnonzero(np.isfinite(sd) & (sd > 0))


def fit(kind: str, spec: Spec, geom: Geometry, pull: np.ndarray, tip: np.ndarray, start: np.ndarray,
        max_nfev: int = 100) -> Fit:
    """Fit ``kind`` to ``pull`` (n, 9, mm) and ``tip`` (n, 3, mm) from ``start`` (display units)."""
    free = spec.lower < spec.upper
    pr = _prior_rows(spec, free)
    scale = NOISE_MM / spec.prior_sd[free][pr]
    mean = spec.prior_mean[free][pr]

    def full(x: np.ndarray) -> np.ndarray:
        v = spec.start.copy()
        v[free] = x
        return v

    def residual_and_jacobian(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        m, J = predict_jacobian(kind, spec, full(x), geom, pull)
        Jf = J[:, :, free].reshape(-1, int(free.sum()))
        Jp = np.zeros((pr.size, Jf.shape[1]))
        Jp[np.arange(pr.size), pr] = scale
        return np.concatenate([(m - tip).ravel(), scale * (x[pr] - mean)]), np.vstack([Jf, Jp])

    sol = least_squares_exact(residual_and_jacobian, start[free], spec.lower[free], spec.upper[free], 1e-8,
                              max_nfev)
    J = residual_and_jacobian(sol.x)[1]
    dof = max(len(sol.fun) - J.shape[1], 1)
    sigma2 = 2.0 * sol.cost / dof
    cov = np.linalg.pinv(J.T @ J) * sigma2
    se = np.full(len(spec.names), np.nan)
    se[free] = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    d = np.sqrt(np.clip(np.diag(cov), 1e-300, None))
    return Fit(kind, spec, full(sol.x), float(sol.cost), int(sol.nfev), se, cov / np.outer(d, d))


def least_squares_exact(residual_and_jacobian: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]],
                        start: np.ndarray, lower: np.ndarray, upper: np.ndarray, tol: float,
                        max_nfev: int) -> Any:
    """``scipy.optimize.least_squares`` (trust-region reflective, ``x_scale="jac"``, ftol = xtol =
    ``tol``) of a function giving the residuals and their Jacobian together, each point
    evaluated once; from ``start`` clipped into the bounds. Returns scipy's result."""
    from scipy.optimize import least_squares  # lazy: keeps ``tendril`` start-up quick

    cache: dict[str, np.ndarray] = {}

    def evaluate(x: np.ndarray) -> None:
        if "x" not in cache or not np.array_equal(cache["x"], x):
            r, J = residual_and_jacobian(x)
            cache.update(x=x.copy(), r=r, J=J)

    def residual(x: np.ndarray) -> np.ndarray:
        evaluate(x)
        return cache["r"]

    def jacobian(x: np.ndarray) -> np.ndarray:
        evaluate(x)
        return cache["J"]

    return least_squares(residual, np.clip(start, lower, upper), jac=jacobian, bounds=(lower, upper), method="trf",
                         x_scale="jac", ftol=tol, xtol=tol, max_nfev=max_nfev)


def blocks(n: int, k: int) -> list[np.ndarray]:
    """k contiguous blocks of row indices, in time order."""
    return [b for b in np.array_split(np.arange(n), k) if b.size]


@dataclass
class CrossValidation:
    """Held-out predictions (n, 3; NaN where a scheme predicts nothing) of both schemes."""

    folds: int
    contiguous_mm: np.ndarray
    forward_mm: np.ndarray


def blocked_cv(kind: str, spec: Spec, geom: Geometry, pull: np.ndarray, tip: np.ndarray, start: np.ndarray,
               folds: int = 5, max_nfev: int = 60) -> CrossValidation:
    """Contiguous K-fold (each block predicted by a fit on the others) and forward chaining
    (block k+1 predicted by a fit on blocks 1..k). Each fold starts from ``start``."""
    def fit_predict(train: np.ndarray, rows: np.ndarray) -> np.ndarray:
        f = fit(kind, spec, geom, pull[train], tip[train], start, max_nfev)
        return predict(kind, spec, f.values, geom, pull[rows])

    return CrossValidation(folds, *blocked_predictions(len(tip), folds, fit_predict))


def blocked_predictions(n: int, folds: int, fit_predict: Callable[[np.ndarray, np.ndarray], np.ndarray]
                        ) -> tuple[np.ndarray, np.ndarray]:
    """(contiguous, forward) held-out predictions (n, 3; NaN where a scheme predicts nothing)
    of ``n`` rows in ``folds`` contiguous blocks: each block by ``fit_predict(train rows,
    block rows)`` fitted on the other blocks, and block k+1 fitted on blocks 1..k."""
    bs = blocks(n, folds)
    contiguous = np.full((n, 3), np.nan)
    forward_ = np.full((n, 3), np.nan)
    for b in bs:
        contiguous[b] = fit_predict(np.setdiff1d(np.arange(n), b), b)
    for k in range(1, len(bs)):
        forward_[bs[k]] = fit_predict(np.concatenate(bs[:k]), bs[k])
    return contiguous, forward_
