"""The summary of a batch (docs/batch.md): per-method rates and medians, paired ratios
between methods over the same (scene, seed, options), ``summary.json`` and a figure of the
distributions (``summary.png``, matplotlib Agg).

Rates are over every run of the method (an ``error`` or ``no_feature`` run counts as not
ok, not collision-free and not attached); medians are over the runs where the value
exists (time to contact: runs with a prickle contact). Paired ratios are method A over
method B in the ``--methods`` order, the median of the per-pair ratios.

Units: SI throughout (times s, clearance m, jerk m^2/s^6); rates are fractions 0-1. The
figure shows clearance in mm and area in cm^2, as its axis labels say.
"""

from __future__ import annotations

import json
import math
import statistics
from collections import Counter
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from planner.output.atomic import write_text_atomic

SUMMARY_FORMAT = "tendril-batch-summary/1"
#: Paired ratios A / B of these metrics (lower is better for the first three).
RATIO_METRICS = ("solve_time_s", "mean_squared_jerk", "time_to_contact_s", "tip_path_length_m")
RATIO_LABELS = {"solve_time_s": "solve time", "mean_squared_jerk": "mean squared jerk",
                "time_to_contact_s": "time to contact", "tip_path_length_m": "tip path length"}
UNMEASURED = ("error", "no_feature")


def _median(values: Sequence[float]) -> float | None:
    vals = [v for v in values if v is not None and not math.isnan(v)]
    return float(statistics.median(vals)) if vals else None


def _rate(rows: Sequence[dict], pred) -> float | None:
    return sum(1 for r in rows if pred(r)) / len(rows) if rows else None


def method_stats(rows: Sequence[dict]) -> dict[str, Any]:
    """Rates (fractions 0-1) and medians (SI) over the rows of one method."""
    contact = [r["time_to_contact_s"] for r in rows if r.get("time_to_contact_s") is not None]
    statuses = Counter(r["status"] for r in rows)
    return {
        "runs": len(rows),
        "statuses": dict(sorted(statuses.items())),
        "errors": statuses.get("error", 0),
        "success_rate": _rate(rows, lambda r: r["status"] == "ok"),
        "collision_free_rate": _rate(rows, lambda r: r.get("collision_free") is True),
        "attach_rate": _rate(rows, lambda r: r.get("attached") is True),
        "median_time_to_contact_s": _median(contact),
        "runs_with_contact": len(contact),
        "median_solve_time_s": _median([r.get("solve_time_s") for r in rows]),
        "median_min_clearance_m": _median([r.get("min_clearance_m") for r in rows]),
        "median_mean_squared_jerk": _median([r.get("mean_squared_jerk") for r in rows]),
    }


def pair_key(row: dict) -> tuple:
    """Rows of different methods pair when they share scene, task, seed and sweep options."""
    return (row["scene"], row["task"], row["seed"], row["options"])


def _measured(row: dict) -> bool:
    return row["status"] not in UNMEASURED and row.get("solve_time_s") is not None


def _counts(pairs: Sequence[tuple[dict, dict]], pred) -> dict[str, int]:
    out = {"a_only": 0, "b_only": 0, "both": 0, "neither": 0}
    for ra, rb in pairs:
        a, b = pred(ra), pred(rb)
        out["both" if a and b else "a_only" if a else "b_only" if b else "neither"] += 1
    return out


def per_pair_ratios(pairs: Sequence[tuple[dict, dict]], metric: str) -> list[float]:
    """A / B of ``metric`` for every pair where both are finite, A >= 0 and B > 0."""
    out = []
    for ra, rb in pairs:
        a, b = ra.get(metric), rb.get(metric)
        if a is not None and b is not None and math.isfinite(a) and math.isfinite(b) and a >= 0 and b > 0:
            out.append(a / b)
    return out


def pair_stats(rows: Sequence[dict], a: str, b: str) -> dict[str, Any]:
    """Paired comparison of method ``a`` against ``b`` over the keys both have a row for."""
    ra = {pair_key(r): r for r in rows if r["method"] == a}
    rb = {pair_key(r): r for r in rows if r["method"] == b}
    pairs = [(ra[k], rb[k]) for k in ra if k in rb]
    measured = [(x, y) for x, y in pairs if _measured(x) and _measured(y)]
    ratios = {}
    for m in RATIO_METRICS:
        vals = per_pair_ratios(measured, m)
        ratios[m] = {"median": _median(vals), "n": len(vals)}
    return {"a": a, "b": b, "pairs": len(pairs), "measured_pairs": len(measured), "ratios": ratios,
            "collision_free": _counts(measured, lambda r: r.get("collision_free") is True),
            "ok": _counts(pairs, lambda r: r["status"] == "ok"),
            "attached": _counts(pairs, lambda r: r.get("attached") is True)}


def summarize(rows: Sequence[dict], methods: Sequence[str], *, task: str = "", total: int | None = None
              ) -> dict[str, Any]:
    """The summary.json object for typed result rows (one per task)."""
    per_method = {m: method_stats([r for r in rows if r["method"] == m]) for m in methods}
    pairs = [pair_stats(rows, a, b) for i, a in enumerate(methods) for b in methods[i + 1:]]
    out = {"format": SUMMARY_FORMAT, "task": task, "methods": list(methods),
           "tasks": len(rows) if total is None else total, "rows": len(rows),
           "per_method": per_method, "pairs": pairs}
    points = sorted({r["options"] for r in rows})
    if len(points) > 1:  # a sweep: the same figures per sweep point (options JSON -> method -> stats)
        out["per_point"] = {pt: {m: method_stats([r for r in rows if r["method"] == m and r["options"] == pt])
                                 for m in methods} for pt in points}
    return out


# ----------------------------------------------------------------------------- text
def _pct(x: float | None) -> str:
    return "-" if x is None else f"{100 * x:.1f}%"


def _num(x: float | None, fmt: str = ".3g") -> str:
    return "-" if x is None else format(x, fmt)


def _table(head: Sequence[str], body: Sequence[Sequence[str]]) -> str:
    """Columns padded to width: text columns left-aligned, the rest right-aligned."""
    left = 2 if head[:2] == ("sweep point", "method") else 1
    widths = [max(len(r[i]) for r in [head, *body]) for i in range(len(head))]
    lines = ["  ".join(c.ljust(w) if i < left else c.rjust(w) for i, (c, w) in enumerate(zip(r, widths, strict=True)))
             for r in [head, *body]]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def format_summary(summary: dict[str, Any]) -> str:
    """The summary as a plain-text table (what ``tendril batch`` prints at the end)."""
    head = ("method", "runs", "success", "collision-free", "attached", "median t contact s", "median solve s",
            "errors")
    body = [(m, str(s["runs"]), _pct(s["success_rate"]), _pct(s["collision_free_rate"]), _pct(s["attach_rate"]),
             _num(s["median_time_to_contact_s"]), _num(s["median_solve_time_s"]), str(s["errors"]))
            for m, s in summary["per_method"].items()]
    lines = [_table(head, body)]
    if summary.get("per_point"):
        lines += ["", _table(("sweep point", "method", "runs", "success", "collision-free", "attached",
                              "median t contact s", "median solve s"),
                             [(pt, m, str(s["runs"]), _pct(s["success_rate"]), _pct(s["collision_free_rate"]),
                               _pct(s["attach_rate"]), _num(s["median_time_to_contact_s"]),
                               _num(s["median_solve_time_s"]))
                              for pt, per in summary["per_point"].items() for m, s in per.items()]), ""]
    for p in summary["pairs"]:
        a, b = p["a"], p["b"]
        lines.append(f"paired {a} / {b}: {p['pairs']} pairs (same scene, seed and options), "
                     f"{p['measured_pairs']} measured")
        ratios = ", ".join(f"{RATIO_LABELS[m]} {_num(v['median'])} (n {v['n']})" for m, v in p["ratios"].items())
        lines.append(f"  median of per-pair ratios: {ratios}")
        for what in ("collision_free", "ok", "attached"):
            c = p[what]
            lines.append(f"  {what.replace('_', '-')}: {a} only {c['a_only']}, {b} only {c['b_only']}, "
                         f"both {c['both']}, neither {c['neither']}")
    return "\n".join(lines)


# ----------------------------------------------------------------------------- files
def write_summary(out: Path, rows: Sequence[dict], methods: Sequence[str], *, task: str = "",
                  total: int | None = None) -> dict[str, Any]:
    """Write ``summary.json`` and ``summary.png`` into ``out`` (atomically); returns the summary."""
    from planner.output.plan_folder import json_safe

    summary = summarize(rows, methods, task=task, total=total)
    write_text_atomic(Path(out) / "summary.json", json.dumps(json_safe(summary), indent=1, allow_nan=False) + "\n")
    write_figure(rows, methods, Path(out) / "summary.png", summary)
    return summary


PANELS = (("solve_time_s", "solve time (s)", 1.0, True), ("min_clearance_m", "min clearance (mm)", 1e3, False),
          ("mean_squared_jerk", "mean squared jerk (m²/s⁶)", 1.0, True),
          ("time_to_contact_s", "time to contact (s)", 1.0, False),
          ("tip_path_length_m", "tip path length (m)", 1.0, False),
          ("explored_area_m2", "explored area (cm²)", 1e4, False))


def write_figure(rows: Sequence[dict], methods: Sequence[str], path: Path, summary: dict | None = None) -> Path:
    """Distributions per method (box plot and points), the statuses, and the paired ratios."""
    from matplotlib.figure import Figure

    from planner.output.plots import save_figure

    summary = summary or summarize(rows, methods)
    fig = Figure(figsize=(16, 7.5), layout="constrained")
    axes = fig.subplots(2, 4).ravel()
    _status_panel(axes[0], rows, methods)
    for ax, (key, label, scale, log) in zip(axes[1:7], PANELS, strict=True):
        data = [[r[key] * scale for r in rows if r["method"] == m and r.get(key) is not None
                 and math.isfinite(r[key]) and (r[key] > 0 or not log)] for m in methods]
        _box_panel(ax, data, methods, label, log)
    _ratio_panel(axes[7], rows, summary)
    n = len(rows)
    fig.suptitle(f"tendril batch{': ' + summary['task'] if summary.get('task') else ''} ({n} runs)")
    return save_figure(fig, Path(path))


STATUS_COLOURS = {"ok": "tab:green", "infeasible": "tab:orange", "failed": "tab:red", "no_feature": "tab:gray",
                  "error": "black"}


def _status_panel(ax, rows: Sequence[dict], methods: Sequence[str]) -> None:
    statuses = sorted({r["status"] for r in rows}, key=lambda s: (list(STATUS_COLOURS).index(s)
                                                                  if s in STATUS_COLOURS else 99, s))
    left = [0] * len(methods)
    for s in statuses:
        counts = [sum(1 for r in rows if r["method"] == m and r["status"] == s) for m in methods]
        ax.barh(range(len(methods)), counts, left=left, label=s, color=STATUS_COLOURS.get(s))
        left = [a + b for a, b in zip(left, counts, strict=True)]
    ax.set_yticks(range(len(methods)), methods)
    ax.set_xlabel("runs")
    ax.set_title("status")
    if statuses:
        ax.legend(fontsize="small")


def _box_panel(ax, data: list[list[float]], labels: Sequence[str], title: str, log: bool) -> None:
    pos = list(range(1, len(labels) + 1))
    filled = [(p, d) for p, d in zip(pos, data, strict=True) if d]
    if filled:
        ax.boxplot([d for _, d in filled], positions=[p for p, _ in filled], widths=0.5, showfliers=False)
        for p, d in filled:
            jitter = [p + 0.3 * (((i * 0.618) % 1.0) - 0.5) for i in range(len(d))]
            ax.plot(jitter, d, ".", alpha=0.6, color=f"C{p - 1}")
        if log:
            ax.set_yscale("log")
    else:
        ax.text(0.5, 0.5, "no data", ha="center", va="center", transform=ax.transAxes)
    ax.set_xticks(pos, labels)
    ax.set_xlim(0.5, len(labels) + 0.5)
    ax.set_title(title)


def _ratio_panel(ax, rows: Sequence[dict], summary: dict) -> None:
    if not summary["pairs"]:
        ax.text(0.5, 0.5, "one method: no paired ratios", ha="center", va="center", transform=ax.transAxes)
        ax.set_axis_off()
        return
    p = summary["pairs"][0]
    ra = {pair_key(r): r for r in rows if r["method"] == p["a"]}
    rb = {pair_key(r): r for r in rows if r["method"] == p["b"]}
    pairs = [(ra[k], rb[k]) for k in ra if k in rb and _measured(ra[k]) and _measured(rb[k])]
    data = [[math.log10(v) for v in per_pair_ratios(pairs, m) if v > 0] for m in RATIO_METRICS]
    _box_panel(ax, data, [RATIO_LABELS[m].replace(" ", "\n") for m in RATIO_METRICS],
               f"log10 per-pair ratio {p['a']} / {p['b']}", False)
    ax.axhline(0.0, color="grey", lw=0.8)
