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
#: The contact probability of a sweep point is the fraction of its runs whose first contact
#: with an attachable feature came within this time, s (the default circumnutation at the
#: shortest swept period, 2 loops of 10 s, lasts this long).
CONTACT_WITHIN_S = 20.0
#: The contact curve's time step, s.
CURVE_DT_S = 1.0


def _median(values: Sequence[float]) -> float | None:
    vals = [v for v in values if v is not None and not math.isnan(v)]
    return float(statistics.median(vals)) if vals else None


def _rate(rows: Sequence[dict], pred) -> float | None:
    return sum(1 for r in rows if pred(r)) / len(rows) if rows else None


def _quartiles(values: Sequence[float]) -> list[float] | None:
    """[first quartile, median, third quartile] (statistics.quantiles, inclusive method)."""
    vals = sorted(v for v in values if v is not None and not math.isnan(v))
    if not vals:
        return None
    if len(vals) == 1:
        return [vals[0]] * 3
    q = statistics.quantiles(vals, n=4, method="inclusive")
    return [float(q[0]), float(q[1]), float(q[2])]


def contact_fraction(rows: Sequence[dict], t_s: float) -> float | None:
    """Fraction of the runs whose first contact came at or before ``t_s`` s (runs without
    contact, and error or no_feature runs, count as no contact)."""
    return _rate(rows, lambda r: r.get("time_to_contact_s") is not None and r["time_to_contact_s"] <= t_s + 1e-9)


def contact_curve(rows: Sequence[dict], t_max_s: float, dt_s: float = CURVE_DT_S) -> dict[str, list[float]]:
    """The fraction of runs with a first contact by time t, for t = 0, dt, ..., t_max (s)."""
    n = int(math.floor(t_max_s / dt_s + 1e-9))
    times = [k * dt_s for k in range(n + 1)]
    return {"t_s": times, "fraction": [contact_fraction(rows, t) or 0.0 for t in times]}


def touch_time(row: dict) -> float | None:
    """The row's ``time_to_touch_s`` (s; in its ``metrics_extra`` JSON): the first knot a prickle
    hook tip was within the capture distance of an attachable feature, facing it or not."""
    extra = row.get("metrics_extra")
    if not extra:
        return None
    try:
        value = json.loads(extra).get("time_to_touch_s") if isinstance(extra, str) else extra.get("time_to_touch_s")
    except (ValueError, AttributeError):
        return None
    return float(value) if value is not None else None


def _collided(r: dict) -> bool:
    return r["status"] not in UNMEASURED and r.get("collision_free") is False


def method_stats(rows: Sequence[dict]) -> dict[str, Any]:
    """Rates (fractions 0-1), medians and quartiles (SI) over the rows of one method."""
    contact = [r["time_to_contact_s"] for r in rows if r.get("time_to_contact_s") is not None]
    touch = [t for t in (touch_time(r) for r in rows) if t is not None]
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
        "ok_and_attached_rate": _rate(rows, lambda r: r["status"] == "ok" and r.get("attached") is True),
        "collision_rate": _rate(rows, _collided),
        "time_to_contact_quartiles_s": _quartiles(contact),
        "median_explored_area_m2": _median([r.get("explored_area_m2") for r in rows]),
        "contact_within_s": CONTACT_WITHIN_S,
        "contact_probability": contact_fraction(rows, CONTACT_WITHIN_S),
        # a touch: a hook tip within the capture distance of an attachable feature, facing it or not
        "runs_with_touch": len(touch),
        "median_time_to_touch_s": _median(touch),
        "touch_probability": _rate(rows, lambda r: (touch_time(r) or math.inf) <= CONTACT_WITHIN_S + 1e-9),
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
    t_max = max([r["time_to_contact_s"] for r in rows if r.get("time_to_contact_s") is not None] + [CONTACT_WITHIN_S])
    out["contact_curve"] = {m: contact_curve([r for r in rows if r["method"] == m], math.ceil(t_max)) for m in methods}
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


def _quart(q: list[float] | None) -> str:
    return "-" if q is None else f"{q[1]:.3g} [{q[0]:.3g}, {q[2]:.3g}]"


METHOD_HEAD = ("method", "runs", "success", "ok+attached", "collision-free", "collision", "attached",
               "t contact s median [q1, q3]", "median jerk m2/s6", "median area cm2", "median solve s", "errors")


def method_row(m: str, s: dict[str, Any]) -> tuple[str, ...]:
    """One row of the per-method table (the columns of ``METHOD_HEAD``)."""
    area = s.get("median_explored_area_m2")
    return (m, str(s["runs"]), _pct(s["success_rate"]), _pct(s.get("ok_and_attached_rate")),
            _pct(s["collision_free_rate"]), _pct(s.get("collision_rate")), _pct(s["attach_rate"]),
            _quart(s.get("time_to_contact_quartiles_s")), _num(s["median_mean_squared_jerk"]),
            _num(None if area is None else area * 1e4), _num(s["median_solve_time_s"]), str(s["errors"]))


def point_rows(summary: dict[str, Any]) -> list[tuple[str, ...]]:
    """Per sweep point and method: runs, success, collision-free, attached, contact probability
    within ``contact_within_s`` s, median time to contact."""
    return [(pt, m, str(s["runs"]), _pct(s["success_rate"]), _pct(s["collision_free_rate"]), _pct(s["attach_rate"]),
             _pct(s.get("contact_probability")), _num(s["median_time_to_contact_s"]), _num(s["median_solve_time_s"]))
            for pt, per in summary["per_point"].items() for m, s in per.items()]


def point_head(summary: dict[str, Any]) -> tuple[str, ...]:
    within = next(iter(summary["per_method"].values()), {}).get("contact_within_s", CONTACT_WITHIN_S)
    return ("sweep point", "method", "runs", "success", "collision-free", "attached",
            f"P(contact <= {within:g} s)", "median t contact s", "median solve s")


def format_summary(summary: dict[str, Any]) -> str:
    """The summary as a plain-text table (what ``tendril batch`` prints at the end)."""
    lines = [_table(METHOD_HEAD, [method_row(m, s) for m, s in summary["per_method"].items()])]
    if summary.get("per_point"):
        lines += ["", _table(point_head(summary), point_rows(summary)), ""]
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
    if summary.get("per_point"):
        from planner.batch.sweep_figure import write_sweep_figure

        write_sweep_figure(summary, Path(out) / "sweep.png")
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
    fig = Figure(figsize=(15, 11), layout="constrained")
    axes = fig.subplots(3, 3).ravel()
    _status_panel(axes[0], rows, methods)
    for ax, (key, label, scale, log) in zip(axes[1:7], PANELS, strict=True):
        data = [[r[key] * scale for r in rows if r["method"] == m and r.get(key) is not None
                 and math.isfinite(r[key]) and (r[key] > 0 or not log)] for m in methods]
        _box_panel(ax, data, methods, label, log)
    _ratio_panel(axes[7], rows, summary)
    _contact_panel(axes[8], summary)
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


def _contact_panel(ax, summary: dict) -> None:
    """The contact curve: the fraction of runs with a first contact by time t, per method."""
    curves = summary.get("contact_curve") or {}
    for i, (m, c) in enumerate(curves.items()):
        ax.step(c["t_s"], [100 * f for f in c["fraction"]], where="post", color=f"C{i}", lw=2, label=m)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("runs with a first contact by t (%)")
    ax.set_ylim(0, 100)
    ax.grid(True, alpha=0.3)
    ax.set_title("contact curve")
    if curves:
        ax.legend(fontsize="small", loc="upper left")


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
