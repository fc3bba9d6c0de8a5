"""simulation.png: setpoint and encoder of every motor (counts), tracking error (counts) and the
tendon tensions (N) against their band, over the simulated time (s); fault transitions marked."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from planner.output.plots import new_figure, save_figure


def draw(samples: np.ndarray, doc: dict, path: Path) -> Path:
    fig = new_figure(figsize=(8.0, 8.4))
    axes = fig.subplots(3, 1, sharex=True)
    t = samples[:, 0] if len(samples) else np.zeros(0)
    sp, meas, ten = (samples[:, 2 + 9 * i:11 + 9 * i] if len(samples) else np.zeros((0, 9)) for i in range(3))
    for m in range(9):
        color = f"C{m}"
        axes[0].plot(t, sp[:, m], color=color, lw=0.8, label=f"motor {m}")
        axes[0].plot(t, meas[:, m], color=color, lw=0.6, ls="--")
        axes[1].plot(t, meas[:, m] - sp[:, m], color=color, lw=0.7)
        axes[2].plot(t, ten[:, m], color=color, lw=0.7)
    band = doc["tension_band"]
    for key in ("tension_min_n", "tension_max_n"):
        if key in band:
            axes[2].axhline(band[key], color="k", lw=0.8, ls=":")
    for e in doc["faults"]:
        for ax in axes:
            ax.axvline(e["t_s"], color="tab:red", lw=0.8)
        axes[0].annotate(e["event"], (e["t_s"], axes[0].get_ylim()[1]), fontsize=7, color="tab:red", va="top")
    axes[0].set_ylabel("counts (solid: setpoint, dashed: shaft)")
    axes[1].set_ylabel("shaft - setpoint (counts)")
    axes[2].set_ylabel("tension (N)")
    axes[2].set_xlabel("time since the controller started (s)")
    axes[0].legend(fontsize=6, ncol=5, loc="upper left")
    axes[0].set_title(f"tendril simulate: {doc['final_state']}, tip deviation max "
                      f"{doc['tip_deviation_mm_max']} mm, median {doc['tip_deviation_mm_median']} mm")
    fig.tight_layout()
    return save_figure(fig, path)
