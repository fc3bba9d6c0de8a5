"""The calibration plot (PNG, matplotlib Agg): measured against predicted tip path.

Positions are in the measurement frame, millimetres; time in seconds. Left: top view
(x-y); right: x, y and z against time. Measured fit rows and held-out rows are drawn in
different colours; the prediction of the final fit is a line over every row, and with
``kfold`` the cross-validated prediction of the held-out rows is drawn dashed.
Drawn on a :class:`matplotlib.figure.Figure` with the Agg canvas (no pyplot state) and
returned as PNG bytes without timestamp metadata, so the caller can write it atomically.
"""

from __future__ import annotations

import io

import numpy as np

DPI = 110
_PNG_METADATA = {"Software": None}
AXES = ("x", "y", "z")


def calibration_png(t_s: np.ndarray, measured_mm: np.ndarray, predicted_mm: np.ndarray, fit_mask: np.ndarray,
                    holdout_mask: np.ndarray, holdout_predicted_mm: np.ndarray | None = None,
                    cross_validated: bool = False, title: str = "") -> bytes:
    """PNG of measured vs predicted tips.

    ``t_s`` (n,), s; ``measured_mm``/``predicted_mm`` (n, 3), mm, measurement frame;
    ``fit_mask``/``holdout_mask`` (n,) bool; ``holdout_predicted_mm`` (n, 3) with NaN outside
    the held-out rows, drawn when ``cross_validated`` (otherwise it equals the final fit).
    """
    t = np.asarray(t_s, float)
    meas = np.asarray(measured_mm, float)
    pred = np.asarray(predicted_mm, float)
    fit = np.asarray(fit_mask, bool)
    hold = np.asarray(holdout_mask, bool)
    only_hold = hold & ~fit
    # matplotlib loads here, not at module level: 0.5 s that every ``tendril`` command would
    # pay, since the CLI imports this package to register ``calibrate``.
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(12.0, 6.5), dpi=DPI)
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(3, 2, width_ratios=(1.0, 1.25), hspace=0.35, wspace=0.22)
    top = fig.add_subplot(grid[:, 0])
    _top_view(top, meas, pred, fit, only_hold, holdout_predicted_mm if cross_validated else None, hold)
    for k in range(3):
        ax = fig.add_subplot(grid[k, 1])
        _axis_vs_time(ax, t, meas[:, k], pred[:, k], fit, only_hold, k,
                      None if not cross_validated or holdout_predicted_mm is None
                      else np.asarray(holdout_predicted_mm, float)[:, k], hold)
        if k == 2:
            ax.set_xlabel("t (s)")
    if title:
        fig.suptitle(title, fontsize=10)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", metadata=_PNG_METADATA)
    return buf.getvalue()


def _top_view(ax, meas: np.ndarray, pred: np.ndarray, fit: np.ndarray, only_hold: np.ndarray,
              cv: np.ndarray | None, hold: np.ndarray) -> None:
    ax.plot(meas[fit, 0], meas[fit, 1], ".", ms=3, color="C0", label="measured (fit rows)")
    if only_hold.any():
        ax.plot(meas[only_hold, 0], meas[only_hold, 1], ".", ms=3, color="C1", label="measured (held out)")
    ax.plot(pred[:, 0], pred[:, 1], "-", lw=1.0, color="k", label="predicted (final fit)")
    if cv is not None:
        ax.plot(np.where(hold, cv[:, 0], np.nan), np.where(hold, cv[:, 1], np.nan), "--", lw=1.0, color="C3",
                label="predicted (cross-validated)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_title("tip path, top view (measurement frame)", fontsize=9)
    ax.grid(True, lw=0.3)
    ax.legend(fontsize=7, loc="best")


def _axis_vs_time(ax, t: np.ndarray, meas: np.ndarray, pred: np.ndarray, fit: np.ndarray, only_hold: np.ndarray,
                  k: int, cv: np.ndarray | None, hold: np.ndarray) -> None:
    ax.plot(t[fit], meas[fit], ".", ms=2.5, color="C0")
    if only_hold.any():
        ax.plot(t[only_hold], meas[only_hold], ".", ms=2.5, color="C1")
    ax.plot(t, pred, "-", lw=0.9, color="k")
    if cv is not None:
        ax.plot(t, np.where(hold, cv, np.nan), "--", lw=0.9, color="C3")
    ax.set_ylabel(f"{AXES[k]} (mm)")
    ax.grid(True, lw=0.3)
    resid = meas[fit] - pred[fit]
    text = f"fit RMS {np.sqrt(np.mean(resid ** 2)):.2f} mm" if resid.size else ""
    if only_hold.any():
        r_h = meas[only_hold] - pred[only_hold]
        text += f", held-out RMS {np.sqrt(np.mean(r_h ** 2)):.2f} mm"
    if cv is not None and hold.any():
        r_cv = meas[hold] - cv[hold]
        text += f", cross-validated RMS {np.sqrt(np.mean(r_cv ** 2)):.2f} mm"
    ax.set_title(text, fontsize=8, loc="right")
