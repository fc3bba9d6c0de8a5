"""``tendril compare``: both methods on the same scene and task, metric by metric."""

from __future__ import annotations

import json
import math
from pathlib import Path

from planner.core.plan_types import PlanResult
from planner.output.atomic import write_text_atomic

# Lower is better for these metrics; the ratio reported is optimal / heuristic.
LOWER_IS_BETTER = ("mean_squared_jerk", "time_to_contact_s", "max_strain_rate_per_s", "solve_time_s")
HIGHER_IS_BETTER = ("min_clearance_m", "explored_area_m2", "tip_path_length_m")


# Signed metrics (a margin: negative = inside the scene or past a limit): a ratio of two of
# them means nothing (a positive clearance over a negative one), so they get differences only.
SIGNED = ("min_clearance_m", "min_length_margin_m", "min_bend_margin_rad")
#: The per-cycle metrics (lists, one value per cycle; planner.core.cycles).
PER_CYCLE = ("cycle_start_s", "cycle_duration_s", "cycle_sweep_radius_m", "cycle_explored_area_m2", "cycle_growth_m")


def _number(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def _ratio(a, b, key: str = ""):
    """a / b for two finite non-negative quantities with b > 0; None otherwise (and for SIGNED)."""
    if key in SIGNED or not (_number(a) and _number(b)) or a < 0 or b <= 0:
        return None
    return a / b


def _difference(a, b):
    return a - b if _number(a) and _number(b) else None


def _metric_rows(opt: PlanResult, heu: PlanResult) -> dict:
    metrics = {}
    for key in dict.fromkeys([*opt.metrics, *heu.metrics]):
        if key in PER_CYCLE:
            continue
        a, b = opt.metrics.get(key), heu.metrics.get(key)
        metrics[key] = {"optimal": a, "heuristic": b, "ratio_optimal_over_heuristic": _ratio(a, b, key),
                        "difference_optimal_minus_heuristic": _difference(a, b)}
    return metrics


def compare_results(results: dict[str, PlanResult], match: dict | None = None) -> dict:
    """comparison.json content: every scalar metric for both methods with optimal/heuristic
    ratios (non-negative quantities) and differences, the per-cycle metrics, and the ``match``
    record of how the two runs were sized (planner.methods.match_options)."""
    opt, heu = results["optimal"], results["heuristic"]
    metrics = _metric_rows(opt, heu)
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
        "match": match or {"rule": "none"},
        "matched_runs": {m: {"status": r.status, "options": _run_options(r), "metrics": r.metrics}
                         for m, r in results.items()},
        "per_cycle": {m: {k: r.metrics.get(k, []) for k in PER_CYCLE} for m, r in results.items()},
    }


def _run_options(res: PlanResult) -> dict:
    """The size settings a run used: the heuristic's sections, step and cycles; the optimal loop's."""
    req = res.request
    if req.method == "heuristic" and req.heuristic is not None:
        h = req.heuristic
        return {"heuristic_sections": list(h.sections), "step_mm": h.step_mm, "heuristic_cycles": h.cycles,
                "variant": h.variant}
    if req.optimal is not None:
        t = req.optimal.task
        return {"amplitude_mm": t.amplitude_m * 1e3, "amplitude_growth_mm": t.amplitude_growth_per_cycle_m * 1e3,
                "period_s": t.period_s, "growth_per_cycle_mm": t.growth_per_cycle_m * 1e3, "loop_cycles": t.cycles,
                "bend_sections": list(t.bend_sections)}
    return {}


def write_comparison(table: dict, results: dict[str, PlanResult], out: Path) -> None:
    """comparison.json and comparison.png into ``out`` (each written atomically)."""
    from planner.output.compare_figure import write_comparison_png
    from planner.output.plan_folder import json_safe, plan_json

    write_text_atomic(out / "comparison.json", json.dumps(json_safe(table), indent=1) + "\n")
    plans = {m: plan_json(r) for m, r in results.items()}
    scene = next(iter(results.values())).request.scene
    write_comparison_png(plans, out / "comparison.png", scene.attachable_features(), table.get("match"))
