"""``comparison.png`` of ``tendril compare`` (PNG, matplotlib Agg): the methods' tip traces at
the same scale, top view and 3-D, with the attachable features within reach of either tip
drawn; the sweep radius per cycle; and bar panels of the main metrics with their values.

Plans as ``plan.json`` holds them (world frame, m); the figure shows the robot base frame in
mm. A metric panel none of the methods has a value for is left out.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from planner.output.paper_figures import cycle_spans, cycle_style, set_box_3d, tip_mm
from planner.output.plots import contact_knot, feature_dicts, plan_array, save_figure, to_base

#: A feature is drawn when it passes within this distance of either tip trace, m.
FEATURE_REACH_M = 0.10
METRICS: tuple[tuple[str, str, float, str], ...] = (
    ("min_clearance_m", "min clearance (mm)", 1e3, ".1f"),
    ("sweep_radius_m", "sweep radius, last cycle (mm)", 1e3, ".1f"),
    ("tip_path_length_m", "tip path (m)", 1.0, ".3g"),
    ("explored_area_m2", "explored area (cm²)", 1e4, ".3g"),
    ("mean_squared_jerk", "mean sq. jerk (m²/s⁶)", 1.0, ".2e"),
    ("max_strain_rate_per_s", "max strain rate (1/s)", 1.0, ".3g"),
    ("time_to_contact_s", "time to contact (s)", 1.0, ".1f"),
    ("solve_time_s", "solve time (s)", 1.0, ".3g"),
)


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ab = b - a
    s = np.clip(((p - a) @ ab) / max(float(ab @ ab), 1e-18), 0.0, 1.0)
    return np.linalg.norm(p - (a + s[:, None] * ab), axis=1)


def features_in_reach(plans: Mapping[str, Mapping[str, Any]], features: Sequence[Any] | None) -> list[dict]:
    """The features (dicts, world m) within ``FEATURE_REACH_M`` of some tip position of some plan."""
    tips = [plan_array(p, "tip_m", (3,)) for p in plans.values()]
    pts = np.concatenate([t for t in tips if len(t)] or [np.zeros((0, 3))])
    if not len(pts):
        return []
    return [f for f in feature_dicts(features)
            if float(_segment_distance(pts, f["p0"], f["p1"]).min()) - 0.5 * f["diameter_m"] <= FEATURE_REACH_M]


def _feature_mm(plan: Mapping[str, Any], f: dict) -> np.ndarray:
    seg = to_base(plan, np.array([f["p0"], f["p1"]])) * 1e3
    return seg[0] + np.linspace(0.0, 1.0, 60)[:, None] * (seg[1] - seg[0])


def _limits(plans: Mapping[str, Mapping[str, Any]]) -> np.ndarray:
    """(2, 3) common lower/upper corner (mm, base frame) of every tip trace."""
    tips = [tip_mm(p) for p in plans.values()]
    pts = np.concatenate([t for t in tips if len(t)] or [np.zeros((1, 3))])
    return np.array([pts.min(axis=0), pts.max(axis=0)])


def _top(ax, name: str, plan: Mapping[str, Any], feats: list[dict], box: np.ndarray) -> None:
    tip = tip_mm(plan)
    t = plan_array(plan, "t_s", ()).ravel()
    for i, f in enumerate(feats):
        seg = _feature_mm(plan, f)
        ax.plot(seg[:, 0], seg[:, 1], color="tab:orange", lw=4, alpha=0.6,
                label="features in reach" if i == 0 else None)
    if len(tip):
        ax.plot(tip[:, 0], tip[:, 1], "-", color="0.55", lw=0.8)
        for c, (lo, hi) in enumerate(cycle_spans(plan)):
            sel = (t >= lo - 1e-9) & (t <= hi + 1e-9)
            colour, _ = cycle_style(c)
            ax.plot(tip[sel, 0], tip[sel, 1], "-", color=colour, lw=1.6, label=f"cycle {c + 1}" if c < 3 else None)
        ax.plot(*tip[0, :2], "*", color="k", mfc="gold", ms=12, label="start")
        ax.plot(*tip[-1, :2], "s", color="k", mfc="white", ms=7, label="end")
        k = contact_knot(plan, t)
        if k is not None:
            ax.plot(*tip[k, :2], "P", color="tab:red", mec="k", ms=11, label="first contact")
    mid, half = 0.5 * (box[0] + box[1]), 0.55 * max(float((box[1] - box[0])[:2].max()), 10.0)
    ax.set_xlim(mid[0] - half, mid[0] + half)
    ax.set_ylim(mid[1] - half, mid[1] + half)
    ax.set_aspect("equal")
    ax.set_xlabel("x_base (mm)")
    ax.set_ylabel("y_base (mm)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="upper right")
    ax.set_title(f"{name} ({plan.get('status', '?')}): tip, top view", fontsize=10)


def _three_d(ax, name: str, plan: Mapping[str, Any], feats: list[dict], box: np.ndarray) -> None:
    tip = tip_mm(plan)
    for f in feats:
        seg = _feature_mm(plan, f)
        ax.plot(seg[:, 0], seg[:, 1], seg[:, 2], color="tab:orange", lw=3, alpha=0.6, axlim_clip=True)
    if len(tip):
        ax.plot(tip[:, 0], tip[:, 1], tip[:, 2], color="tab:blue" if name == "optimal" else "tab:red", lw=1.4)
        ax.scatter(*tip[0], color="gold", edgecolor="k", marker="*", s=100)
    set_box_3d(ax, box)
    ax.set_xlabel("x (mm)", fontsize=8)
    ax.set_ylabel("y (mm)", fontsize=8)
    ax.set_zlabel("z (mm)", fontsize=8)
    ax.set_title(f"{name}: tip, 3-D (same scale)", fontsize=10)


def _value(plan: Mapping[str, Any], key: str) -> float | None:
    v = (plan.get("metrics") or {}).get(key)
    return None if v is None or isinstance(v, bool) or not np.isfinite(v) else float(v)


def _bars(ax, plans: Mapping[str, Mapping[str, Any]], key: str, label: str, scale: float, fmt: str) -> None:
    names = list(plans)
    vals = [_value(plans[n], key) for n in names]
    shown = [0.0 if v is None else v * scale for v in vals]
    colours = ["tab:blue" if n == "optimal" else "tab:red" for n in names]
    ax.bar(range(len(names)), shown, color=colours, width=0.6)
    top = max([abs(v) for v in shown] + [1e-12])
    ax.set_ylim(min(0.0, min(shown) * 1.35), max(0.0, max(shown)) * 1.35 + (0 if max(shown) > 0 else 0.1 * top))
    for i, (v, s) in enumerate(zip(vals, shown, strict=True)):
        text = "n/a" if v is None else format(s, fmt)
        ax.annotate(text, (i, s), xytext=(0, 3 if s >= 0 else -12), textcoords="offset points", ha="center",
                    fontsize=8)
    ax.axhline(0.0, color="k", lw=0.6)
    ax.set_xticks(range(len(names)), names, fontsize=8)
    ax.set_title(label, fontsize=9)
    ax.tick_params(axis="y", labelsize=7)


def _cycles_panel(ax, plans: Mapping[str, Mapping[str, Any]]) -> None:
    for n, p in plans.items():
        radii = [r * 1e3 for r in (p.get("metrics") or {}).get("cycle_sweep_radius_m") or []]
        if radii:
            ax.plot(range(1, len(radii) + 1), radii, "o-", color="tab:blue" if n == "optimal" else "tab:red", label=n)
    ax.set_xlabel("cycle")
    ax.set_ylabel("sweep radius (mm)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("tip sweep radius per cycle", fontsize=10)


def comparison_figure(plans: Mapping[str, Mapping[str, Any]], features: Sequence[Any] | None = None,
                      match: Mapping[str, Any] | None = None) -> Figure:
    """The comparison figure: per method a top view and a 3-D view at one common scale, the
    sweep radius per cycle, and the metric bars (panels without any value left out)."""
    names = list(plans)
    feats = features_in_reach(plans, features)
    box = _limits(plans)
    panels = [m for m in METRICS if any(_value(plans[n], m[0]) is not None for n in names)]
    ncols = max(len(names) + 1, 4)
    fig = Figure(figsize=(5.0 * ncols, 14.5), layout="constrained")
    rows = max((len(panels) + ncols - 1) // ncols, 1)
    gs = fig.add_gridspec(2 + rows, ncols, height_ratios=[5.0, 5.0] + [2.4] * rows)
    for i, n in enumerate(names):
        _top(fig.add_subplot(gs[0, i]), n, plans[n], feats, box)
        _three_d(fig.add_subplot(gs[1, i], projection="3d"), n, plans[n], feats, box)
    _cycles_panel(fig.add_subplot(gs[0, len(names):]), plans)
    for j, (key, label, scale, fmt) in enumerate(panels):
        _bars(fig.add_subplot(gs[2 + j // ncols, j % ncols]), plans, key, label, scale, fmt)
    rule = (match or {}).get("rule", "none")
    step = ((match or {}).get("heuristic") or {}).get("step_mm")
    fig.suptitle(f"tendril compare, matched size: --match {rule}"
                 + (f" (heuristic step {step:.2f} mm)" if step is not None else "")
                 + f"; {len(feats)} attachable features within {FEATURE_REACH_M * 1e3:.0f} mm of a tip", fontsize=12)
    return fig


def write_comparison_png(plans: Mapping[str, Mapping[str, Any]], path: Path, features: Sequence[Any] | None = None,
                         match: Mapping[str, Any] | None = None) -> Path:
    """Write :func:`comparison_figure` to ``path``."""
    return save_figure(comparison_figure(plans, features, match), Path(path))
