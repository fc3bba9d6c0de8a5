"""Scores of tip predictions and the choice of a model by its blocked cross-validation error.

Units: mm (tips, errors), in whatever frame the predictions and measurements share.
"""

from __future__ import annotations

import math

import numpy as np


def scores(predicted: np.ndarray, measured: np.ndarray) -> dict[str, object]:
    """Errors of the rows where ``predicted`` is finite: rows, RMS per axis, Euclidean RMSE,
    and (mean offset removed, as the opencr-mujoco authors score) Euclidean RMSE and mean tip
    error; mm."""
    ok = np.all(np.isfinite(predicted), axis=1)
    e = predicted[ok] - measured[ok]
    if not len(e):
        return {"rows": 0}
    a = e - e.mean(axis=0)
    return {"rows": int(ok.sum()),
            "rms_xyz_mm": [round(float(x), 4) for x in np.sqrt(np.mean(e ** 2, axis=0))],
            "euclidean_rmse_mm": round(float(math.sqrt(np.mean(np.sum(e ** 2, axis=1)))), 4),
            "euclidean_rmse_mean_aligned_mm": round(float(math.sqrt(np.mean(np.sum(a ** 2, axis=1)))), 4),
            "mean_error_mm": round(float(np.mean(np.linalg.norm(e, axis=1))), 4),
            "mean_error_mean_aligned_mm": round(float(np.mean(np.linalg.norm(a, axis=1))), 4)}


def fold_spread(fold_rms: np.ndarray, base_fold_rms: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per axis (3,): the mean over the CV folds of a model's per-fold RMS minus the
    baseline's (paired: the same held-out block), and its standard error
    ``std(d, ddof=1) / sqrt(K)``; mm. ``fold_rms`` and ``base_fold_rms`` are (K, 3)."""
    d = np.asarray(fold_rms) - np.asarray(base_fold_rms)
    k = len(d)
    se = d.std(axis=0, ddof=1) / math.sqrt(k) if k > 1 else np.full(3, np.nan)
    return d.mean(axis=0), se


def choose(cv_rms: dict[str, list[float]], baseline: str,
           judged: str = "blocked cross-validation",
           folds: dict[str, np.ndarray] | None = None,
           excluded: dict[str, str] | None = None) -> tuple[str, str]:
    """The model with the smallest blocked-CV error (sum of squared per-axis RMS) among those
    no worse than ``baseline`` on any axis and not ``excluded`` (name -> why its fitted robot
    cannot be used); the baseline when none is. (name, reason).

    The rule stays strict (no tolerance): ``folds`` (per model, (K, 3) per-fold RMS, mm) only
    adds to the reason, for each model worse than the baseline on an axis, that axis's paired
    fold-to-fold difference and its standard error (:func:`fold_spread`)."""
    excluded = {k: v for k, v in (excluded or {}).items() if k != baseline}
    base = np.asarray(cv_rms[baseline])
    ok = {k: v for k, v in cv_rms.items() if np.all(np.asarray(v) <= base + 1e-9) and k not in excluded}
    best = min(ok, key=lambda k: (float(np.sum(np.square(ok[k]))), k))
    total = {k: math.sqrt(float(np.sum(np.square(v)))) for k, v in cv_rms.items()}
    worse = [k for k in cv_rms if k not in ok and k not in excluded]
    why = (f"{best}: the smallest {judged} error ({total[best]:.2f} mm, root sum of squares of the "
           f"per-axis RMS) of the models no worse than {baseline} on any axis")
    if excluded:
        why += " whose robot file can be used"
    if worse:
        why += "; " + ", ".join(f"{k} ({total[k]:.2f} mm) is worse than {baseline} on at least one axis"
                                + _spread_text(k, baseline, cv_rms, folds) for k in worse)
    if excluded:
        why += "; " + "; ".join(f"{k} ({total[k]:.2f} mm) is not used: {reason}" for k, reason in excluded.items())
    return best, why


def _spread_text(k: str, baseline: str, cv_rms: dict[str, list[float]], folds: dict[str, np.ndarray] | None) -> str:
    if not folds or k not in folds or baseline not in folds:
        return ""
    mean, se = fold_spread(folds[k], folds[baseline])
    axes = [a for a in range(3) if cv_rms[k][a] > cv_rms[baseline][a] + 1e-9]
    return " (" + ", ".join(f"{'xyz'[a]}: {cv_rms[k][a] - cv_rms[baseline][a]:+.2f} mm; per-fold difference "
                            f"{mean[a]:+.2f} +- {se[a]:.2f} mm s.e. over {len(folds[k])} folds" for a in axes) + ")"
