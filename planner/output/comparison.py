"""``tendril compare``: both methods on the same scene and task, metric by metric."""

from __future__ import annotations

import json
from pathlib import Path

from planner.core.plan_types import PlanResult
from planner.output.atomic import write_text_atomic

# Lower is better for these metrics; the ratio reported is optimal / heuristic.
LOWER_IS_BETTER = ("mean_squared_jerk", "time_to_contact_s", "max_strain_rate_per_s", "solve_time_s")
HIGHER_IS_BETTER = ("min_clearance_m", "explored_area_m2", "tip_path_length_m")


def _ratio(a, b):
    if a is None or b is None or isinstance(a, bool) or isinstance(b, bool):
        return None
    if b == 0:
        return None
    return a / b


def compare_results(results: dict[str, PlanResult]) -> dict:
    """comparison.json content: every metric for both methods, and optimal/heuristic ratios."""
    opt, heu = results["optimal"], results["heuristic"]
    metrics = {}
    for key in dict.fromkeys([*opt.metrics, *heu.metrics]):
        a, b = opt.metrics.get(key), heu.metrics.get(key)
        metrics[key] = {"optimal": a, "heuristic": b, "ratio_optimal_over_heuristic": _ratio(a, b)}
    summary = {
        "optimal_status": opt.status,
        "heuristic_status": heu.status,
        "collision_free": {"optimal": opt.metrics["collision_free"], "heuristic": heu.metrics["collision_free"]},
        "mean_squared_jerk_ratio": metrics["mean_squared_jerk"]["ratio_optimal_over_heuristic"],
        "time_to_contact_s": {"optimal": opt.metrics["time_to_contact_s"],
                              "heuristic": heu.metrics["time_to_contact_s"]},
    }
    return {
        "format": "tendril-comparison/1",
        "task": opt.request.task,
        "scene": {"source": opt.request.scene.source, "sha256": opt.request.scene.sha256, "units": "m"},
        "status": {"optimal": opt.status, "heuristic": heu.status},
        "messages": {"optimal": opt.message, "heuristic": heu.message},
        "metrics": metrics,
        "summary": summary,
    }


def write_comparison(table: dict, results: dict[str, PlanResult], out: Path) -> None:
    """comparison.json and comparison.png into ``out`` (each written atomically)."""
    from planner.output.plan_folder import plan_json
    from planner.output.plots import write_comparison_figure

    write_text_atomic(out / "comparison.json", json.dumps(table, indent=1) + "\n")
    plans = {m: plan_json(r) for m, r in results.items()}
    write_comparison_figure(plans, out / "comparison.png")
