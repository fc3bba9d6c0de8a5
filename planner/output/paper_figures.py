"""Figures in the style of the paper (Wooten & Walker 2018), PNG (matplotlib Agg).

* ``paper_fig8.png`` (Figure 8a/8b): the top-view tip trace scaled to the tip's own motion,
  each circumnutation cycle with its own marker and colour (first cycle red circles, second
  blue crosses, ...), start and end marked, and the 3-D trace beside it.
* ``paper_fig5.png`` (Figure 5): stop-motion backbone shapes with the projection of each
  shape on the base plane.

Every function takes the plan as ``plan.json`` holds it (world frame, m); the figures show
the robot base frame in mm. The cycles are the plan's own (``metrics.cycle_start_s`` and
``cycle_duration_s``, planner.core.cycles).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from planner.output.plot_files import PAPER_FILES
from planner.output.plots import feature_dicts, frame_indices, plan_array, plan_backbone, save_figure, to_base

#: Cycle styles in order: (colour, marker, label); the paper's first two, then more.
CYCLE_STYLES = (("tab:red", "o", "red circles"), ("tab:blue", "x", "blue crosses"), ("tab:green", "^", ""),
                ("tab:purple", "s", ""), ("tab:orange", "D", ""), ("tab:brown", "v", ""), ("tab:pink", "P", ""),
                ("tab:olive", "*", ""), ("tab:cyan", "h", ""))
MARKERS_PER_CYCLE = 36


def cycle_style(c: int) -> tuple[str, str]:
    """(colour, marker) of cycle ``c`` (0-based)."""
    colour, marker, _ = CYCLE_STYLES[c % len(CYCLE_STYLES)]
    return colour, marker


def cycle_spans(plan: Mapping[str, Any]) -> list[tuple[float, float]]:
    """The plan's cycles as (start, end) times, s (empty when the plan records none)."""
    m = plan.get("metrics") or {}
    starts, durations = m.get("cycle_start_s") or [], m.get("cycle_duration_s") or []
    return [(float(a), float(a) + float(d)) for a, d in zip(starts, durations, strict=False)]


def tip_mm(plan: Mapping[str, Any]) -> np.ndarray:
    """The tip positions (K, 3) in the base frame, mm."""
    return to_base(plan, plan_array(plan, "tip_m", (3,))) * 1e3


def _cycle_knots(t: np.ndarray, lo: float, hi: float) -> np.ndarray:
    return np.flatnonzero((t >= lo - 1e-9) & (t <= hi + 1e-9))


def draw_cycles_top(ax, plan: Mapping[str, Any], name: str = "") -> None:
    """The top-view tip trace with one marker and colour per cycle, start and end marked."""
    t = plan_array(plan, "t_s", ()).ravel()
    tip = tip_mm(plan)
    if not len(tip) or len(t) != len(tip):
        ax.text(0.5, 0.5, "no trajectory", ha="center", va="center", transform=ax.transAxes)
        return
    ax.plot(tip[:, 0], tip[:, 1], "-", color="0.6", lw=0.8, zorder=1)
    for c, (lo, hi) in enumerate(cycle_spans(plan)):
        idx = _cycle_knots(t, lo, hi)
        idx = idx[frame_indices(len(idx), MARKERS_PER_CYCLE)]
        colour, marker = cycle_style(c)
        ax.plot(tip[idx, 0], tip[idx, 1], marker, color=colour, ms=5, mfc="none" if marker == "o" else colour,
                ls="none", label=f"cycle {c + 1}", zorder=2)
    ax.plot(*tip[0, :2], "*", color="k", ms=13, mfc="gold", label="start", zorder=3)
    ax.plot(*tip[-1, :2], "s", color="k", ms=8, mfc="white", label="end", zorder=3)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x_base (mm)")
    ax.set_ylabel("y_base (mm)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="best", ncol=2)
    ax.set_title(f"{name + ': ' if name else ''}tip trace, top view", fontsize=10)


def draw_cycles_3d(ax, plan: Mapping[str, Any]) -> None:
    """The 3-D tip trace (base frame, mm) in the per-cycle colours."""
    t = plan_array(plan, "t_s", ()).ravel()
    tip = tip_mm(plan)
    if not len(tip) or len(t) != len(tip):
        return
    ax.plot(tip[:, 0], tip[:, 1], tip[:, 2], "-", color="0.6", lw=0.8)
    for c, (lo, hi) in enumerate(cycle_spans(plan)):
        idx = _cycle_knots(t, lo, hi)
        colour, _ = cycle_style(c)
        ax.plot(tip[idx, 0], tip[idx, 1], tip[idx, 2], "-", color=colour, lw=1.8, label=f"cycle {c + 1}")
    ax.scatter(*tip[0], color="gold", edgecolor="k", marker="*", s=120, label="start")
    ax.scatter(*tip[-1], color="white", edgecolor="k", marker="s", s=40, label="end")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_zlabel("z (mm)")
    ax.legend(fontsize=7, loc="upper left")


def set_box_3d(ax, pts: np.ndarray) -> None:
    """Equal scale on the three axes around ``pts`` (N, 3)."""
    if not len(pts):
        return
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    mid, half = 0.5 * (lo + hi), 0.55 * max(float((hi - lo).max()), 1.0)
    ax.set_xlim(mid[0] - half, mid[0] + half)
    ax.set_ylim(mid[1] - half, mid[1] + half)
    ax.set_zlim(mid[2] - half, mid[2] + half)
    ax.set_box_aspect((1, 1, 1))


def figure8(plan: Mapping[str, Any]) -> Figure:
    """Figure 8a/8b style: top view (scaled to the tip's motion) and 3-D trace, per cycle."""
    fig = Figure(figsize=(13.0, 5.8))
    # fixed margins (inches from the constrained layout's result): no layout pass at save time
    fig.subplots_adjust(left=0.06, right=0.98, bottom=0.09, top=0.9, wspace=0.12)
    ax = fig.add_subplot(1, 2, 1)
    draw_cycles_top(ax, plan)
    ax3 = fig.add_subplot(1, 2, 2, projection="3d")
    draw_cycles_3d(ax3, plan)
    set_box_3d(ax3, tip_mm(plan))
    ax3.set_title("tip trace, 3-D", fontsize=10)
    radii = (plan.get("metrics") or {}).get("cycle_sweep_radius_m") or []
    sweep = ", ".join(f"{r * 1e3:.1f}" for r in radii)
    fig.suptitle(f"{plan.get('method', '?')} {plan.get('task', '')} ({plan.get('status', '?')}): "
                 f"sweep radius per cycle {sweep or 'n/a'} mm", fontsize=11)
    return fig


def figure5(plan: Mapping[str, Any], n_shapes: int = 12) -> Figure:
    """Figure 5 style: stop-motion backbone shapes (base frame, mm), each with its projection
    on the base plane (z_base = 0) in the same colour, dashed, the tip's drop line dotted;
    beside it the projections seen from above. The 3-D view's x and y axes span the shapes'
    sideways motion (a metre-long, centimetre-wide motion is unreadable at one scale)."""
    import matplotlib

    fig = Figure(figsize=(13.0, 6.6))
    fig.subplots_adjust(left=0.02, right=0.97, bottom=0.08, top=0.9, wspace=0.12)  # fixed: no layout pass
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    top = fig.add_subplot(1, 2, 2)
    t = plan_array(plan, "t_s", ()).ravel()
    bb_w = plan_backbone(plan)
    if not bb_w.size:
        top.text(0.5, 0.5, "no trajectory", ha="center", va="center", transform=top.transAxes)
        return fig
    bb = to_base(plan, bb_w) * 1e3
    cmap = matplotlib.colormaps["plasma"]
    tt = t if len(t) == len(bb) else np.arange(len(bb), dtype=float)
    span = max(float(tt[-1] - tt[0]), 1e-12)
    for k in frame_indices(len(bb), n_shapes):
        c = cmap(0.85 * (tt[k] - tt[0]) / span)
        ax.plot(bb[k, :, 0], bb[k, :, 1], bb[k, :, 2], "-", color=c, lw=2.0)
        ax.plot(bb[k, :, 0], bb[k, :, 1], np.zeros(bb.shape[1]), "--", color=c, lw=1.0, alpha=0.8)
        ax.plot([bb[k, -1, 0]] * 2, [bb[k, -1, 1]] * 2, [0.0, bb[k, -1, 2]], ":", color=c, lw=0.7)
        ax.scatter(*bb[k, -1], color=c, s=14)
        top.plot(bb[k, :, 0], bb[k, :, 1], "-", color=c, lw=1.4)
        top.plot(*bb[k, -1, :2], "o", color=c, ms=4)
    sm = matplotlib.cm.ScalarMappable(cmap=cmap, norm=matplotlib.colors.Normalize(tt[0], tt[0] + span / 0.85))
    fig.colorbar(sm, ax=top, label="t (s)", shrink=0.8)
    lo, hi = bb[:, :, :2].reshape(-1, 2).min(axis=0), bb[:, :, :2].reshape(-1, 2).max(axis=0)
    mid, half = 0.5 * (lo + hi), 0.6 * max(float((hi - lo).max()), 10.0)
    ax.set_xlim(mid[0] - half, mid[0] + half)
    ax.set_ylim(mid[1] - half, mid[1] + half)
    ax.set_zlim(0.0, float(bb[:, :, 2].max()) * 1.02)
    ax.set_box_aspect((1, 1, 1.6))
    for a in (ax, top):
        a.set_xlabel("x_base (mm)")
        a.set_ylabel("y_base (mm)")
    ax.set_zlabel("z_base (mm)")
    top.set_aspect("equal", adjustable="datalim")
    top.grid(True, alpha=0.3)
    top.set_title("the projections on the base plane, from above", fontsize=10)
    ax.set_title("backbone stop-motion (x, y enlarged against z); dashed: projection on the base plane",
                 fontsize=9)
    fig.suptitle(f"{plan.get('method', '?')} {plan.get('task', '')} ({plan.get('status', '?')}): "
                 f"{len(frame_indices(len(bb), n_shapes))} shapes", fontsize=11)
    return fig


def write_paper_figures(plan: dict, folder: Path, features: Sequence[Any] | None = None) -> list[Path]:
    """Write ``PAPER_FILES`` into ``folder``; returns their paths. ``features``: unused by these
    figures (the tip's own scale), accepted so the call matches the other plots'."""
    feature_dicts(features)
    folder = Path(folder)
    return [save_figure(figure8(plan), folder / PAPER_FILES[0]), save_figure(figure5(plan), folder / PAPER_FILES[1])]
