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

from dataclasses import dataclass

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
    from scipy.optimize import least_squares  # lazy: keeps ``tendril`` start-up quick

    free = spec.lower < spec.upper
    pr = _prior_rows(spec, free)
    scale = NOISE_MM / spec.prior_sd[free][pr]
    mean = spec.prior_mean[free][pr]
    cache: dict[str, np.ndarray] = {}

    def full(x: np.ndarray) -> np.ndarray:
        v = spec.start.copy()
        v[free] = x
        return v

    def evaluate(x: np.ndarray) -> None:
        if "x" not in cache or not np.array_equal(cache["x"], x):
            m, J = predict_jacobian(kind, spec, full(x), geom, pull)
            Jf = J[:, :, free].reshape(-1, int(free.sum()))
            Jp = np.zeros((pr.size, Jf.shape[1]))
            Jp[np.arange(pr.size), pr] = scale
            cache.update(x=x.copy(), r=np.concatenate([(m - tip).ravel(), scale * (x[pr] - mean)]),
                         J=np.vstack([Jf, Jp]))

    def residual(x: np.ndarray) -> np.ndarray:
        evaluate(x)
        return cache["r"]

    def jacobian(x: np.ndarray) -> np.ndarray:
        evaluate(x)
        return cache["J"]

    x0 = np.clip(start[free], spec.lower[free], spec.upper[free])
    sol = least_squares(residual, x0, jac=jacobian, bounds=(spec.lower[free], spec.upper[free]), method="trf",
                        x_scale="jac", ftol=1e-8, xtol=1e-8, max_nfev=max_nfev)
    J = jacobian(sol.x)
    dof = max(len(sol.fun) - J.shape[1], 1)
    sigma2 = 2.0 * sol.cost / dof
    cov = np.linalg.pinv(J.T @ J) * sigma2
    se = np.full(len(spec.names), np.nan)
    se[free] = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    d = np.sqrt(np.clip(np.diag(cov), 1e-300, None))
    return Fit(kind, spec, full(sol.x), float(sol.cost), int(sol.nfev), se, cov / np.outer(d, d))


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
    n = len(tip)
    bs = blocks(n, folds)
    contiguous = np.full((n, 3), np.nan)
    forward_ = np.full((n, 3), np.nan)
    for b in bs:
        train = np.setdiff1d(np.arange(n), b)
        f = fit(kind, spec, geom, pull[train], tip[train], start, max_nfev)
        contiguous[b] = predict(kind, spec, f.values, geom, pull[b])
    for k in range(1, len(bs)):
        train = np.concatenate(bs[:k])
        f = fit(kind, spec, geom, pull[train], tip[train], start, max_nfev)
        forward_[bs[k]] = predict(kind, spec, f.values, geom, pull[bs[k]])
    return CrossValidation(folds, contiguous, forward_)
