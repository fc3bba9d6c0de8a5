"""The contact probability over a sweep (``sweep.png`` and a Markdown table): for each
method, the fraction of runs whose first contact with an attachable feature came within
``contact_within_s`` s, per sweep point. Two swept options give a grid (rows: the first
option, columns: the second); any other sweep gives one bar per point. Fractions 0-1 in
the summary, percent in the figure and the table.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any


def _grid(summary: dict[str, Any]) -> tuple[list[str], list[Any], list[Any]] | None:
    """(the two option names, the first's values, the second's) when the sweep has two options."""
    points = [json.loads(p) for p in summary["per_point"]]
    names = list(points[0]) if points else []
    if len(names) != 2 or any(list(p) != names for p in points):
        return None
    first = sorted({p[names[0]] for p in points})
    second = sorted({p[names[1]] for p in points})
    return names, first, second


def _probability(summary: dict[str, Any], point: dict[str, Any], method: str) -> float | None:
    per = summary["per_point"].get(json.dumps(point, separators=(",", ":")))
    return None if per is None else per.get(method, {}).get("contact_probability")


def _within(summary: dict[str, Any]) -> float:
    return next(iter(summary["per_method"].values()), {}).get("contact_within_s", 0.0)


def sweep_markdown(summary: dict[str, Any]) -> str:
    """Markdown tables of the contact probability (%) per sweep point, one per method."""
    grid = _grid(summary)
    out = []
    for m in summary["methods"]:
        out.append(f"**{m}**: runs with a first contact within {_within(summary):g} s (%)\n")
        if grid is None:
            out += ["| sweep point | P(contact) |", "|---|---|"]
            out += [f"| `{pt}` | {_pct(per.get(m, {}).get('contact_probability'))} |"
                    for pt, per in summary["per_point"].items()]
        else:
            (a, b), first, second = grid
            out.append(f"| {a} \\ {b} | " + " | ".join(f"{v:g}" for v in second) + " |")
            out.append("|---" * (len(second) + 1) + "|")
            for u in first:
                cells = [_pct(_probability(summary, {a: u, b: v}, m)) for v in second]
                out.append(f"| {u:g} | " + " | ".join(cells) + " |")
        out.append("")
    return "\n".join(out)


def _pct(x: float | None) -> str:
    return "-" if x is None else f"{100 * x:.0f}"


def write_sweep_figure(summary: dict[str, Any], path: Path) -> Path:
    """``sweep.png``: one panel per method, a grid of the contact probability (%) per point."""
    from matplotlib.figure import Figure

    from planner.output.plots import save_figure

    methods = summary["methods"]
    fig = Figure(figsize=(5.2 * len(methods) + 1.0, 4.6), layout="constrained")
    axes = fig.subplots(1, len(methods), squeeze=False)[0]
    grid = _grid(summary)
    for ax, m in zip(axes, methods, strict=True):
        if grid is None:
            _bars(ax, summary, m)
        else:
            image = _cells(ax, summary, m, grid)
    if grid is not None:
        fig.colorbar(image, ax=list(axes), label=f"runs with a first contact within {_within(summary):g} s (%)")
    fig.suptitle(f"contact probability within {_within(summary):g} s per sweep point "
                 f"({summary.get('task') or 'batch'})")
    return save_figure(fig, Path(path))


def _cells(ax, summary: dict[str, Any], method: str, grid) -> Any:
    import numpy as np

    (a, b), first, second = grid
    vals = np.array([[_probability(summary, {a: u, b: v}, method) for v in second] for u in first], dtype=float)
    image = ax.imshow(100 * vals, origin="lower", cmap="viridis", vmin=0, vmax=100, aspect="auto")
    for i in range(len(first)):
        for j in range(len(second)):
            text = "-" if np.isnan(vals[i, j]) else f"{100 * vals[i, j]:.0f}%"
            shade = "white" if np.isnan(vals[i, j]) or vals[i, j] < 0.6 else "black"
            ax.text(j, i, text, ha="center", va="center", color=shade, fontsize=11)
    ax.set_xticks(range(len(second)), [f"{v:g}" for v in second])
    ax.set_yticks(range(len(first)), [f"{v:g}" for v in first])
    ax.set_xlabel(b)
    ax.set_ylabel(a)
    ax.set_title(method)
    return image


def _bars(ax, summary: dict[str, Any], method: str) -> None:
    points = list(summary["per_point"])
    vals = [100 * (summary["per_point"][p].get(method, {}).get("contact_probability") or 0.0) for p in points]
    ax.bar(range(len(points)), vals, color="tab:blue")
    for i, v in enumerate(vals):
        ax.text(i, v + 1, f"{v:.0f}%", ha="center", va="bottom", fontsize=9)
    ax.set_xticks(range(len(points)), points, rotation=30, ha="right", fontsize=8)
    ax.set_ylim(0, 110)
    ax.set_ylabel("P(contact) (%)")
    ax.set_title(method)
