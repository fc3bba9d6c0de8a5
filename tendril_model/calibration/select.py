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


def choose(cv_rms: dict[str, list[float]], baseline: str,
           judged: str = "blocked cross-validation") -> tuple[str, str]:
    """The model with the smallest blocked-CV error (sum of squared per-axis RMS) among those
    no worse than ``baseline`` on any axis; the baseline when none is. (name, reason)."""
    base = np.asarray(cv_rms[baseline])
    ok = {k: v for k, v in cv_rms.items() if np.all(np.asarray(v) <= base + 1e-9)}
    best = min(ok, key=lambda k: (float(np.sum(np.square(ok[k]))), k))
    total = {k: math.sqrt(float(np.sum(np.square(v)))) for k, v in cv_rms.items()}
    worse = [k for k in cv_rms if k not in ok]
    why = (f"{best}: the smallest {judged} error ({total[best]:.2f} mm, root sum of squares of the "
           f"per-axis RMS) of the models no worse than {baseline} on any axis")
    if worse:
        why += "; " + ", ".join(f"{k} ({total[k]:.2f} mm) is worse than {baseline} on at least one axis"
                                for k in worse)
    return best, why
