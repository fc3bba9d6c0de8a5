"""The planning methods by name, and ``plan()``: the only module that imports both methods.

Every method's trajectory is measured and accepted the same way (planner.core.acceptance).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from typing import TYPE_CHECKING

from planner.core.errors import PlanInputError
from planner.core.plan_types import Context, PlanRequest, PlanResult, validate_request
from planner.heuristic.method import heuristic_seed, plan_heuristic
from planner.heuristic.sequence import HeuristicOptions
from planner.heuristic.sizing import heuristic_sweep, match_step
from tendril_model import Actuation, RobotDescription, TendrilModel

if TYPE_CHECKING:  # the optimal method is imported when it runs: it loads scipy.sparse (~0.4 s)
    from planner.optimal.cache import ProblemCache
    from planner.optimal.params import OptimalOptions

Method = Callable[[Context, PlanRequest, "ProblemCache | None"], PlanResult]


def _optimal(ctx: Context, req: PlanRequest, cache: ProblemCache | None) -> PlanResult:
    from planner.optimal.method import plan_optimal  # lazy: see the imports

    return plan_optimal(ctx, req, cache=cache, heuristic_seed=heuristic_seed)


def _heuristic(ctx: Context, req: PlanRequest, cache: ProblemCache | None) -> PlanResult:
    return plan_heuristic(ctx, req)


METHODS: dict[str, Method] = {"optimal": _optimal, "heuristic": _heuristic}


def plan(req: PlanRequest, cache: ProblemCache | None = None) -> PlanResult:
    """Run the requested method. ``cache`` keeps built optimal problems across calls (the
    caller owns it). Raises PlanInputError for bad requests, NoFeature when the attach task
    has nothing to attach to."""
    if req.method not in METHODS:
        raise PlanInputError(f"--method: expected one of {', '.join(METHODS)}, got {req.method!r}")
    validate_request(req)
    return METHODS[req.method](Context(req), req, cache)


# ----------------------------------------------------------------------------- matched size
MATCH_TEXT = {
    "optimal": "the heuristic's step is scaled so that the sweep radius of its last complete cycle (RMS distance "
               "of the tip from its start axis) equals that of the optimal loop's last complete loop",
    "heuristic": "the optimal loop's period, growth, widening and radius are set from the heuristic's measured "
                 "sweep (mean cycle duration, median growth per cycle, mean widening per cycle, last cycle's "
                 "sweep radius)",
    "none": "both methods run with their settings as given",
}


def _loop_record(opt: OptimalOptions) -> dict:
    from planner.optimal.references import nominal_cycle_radii  # lazy: see the imports

    task = opt.task
    return {"amplitude_mm": task.amplitude_m * 1e3, "amplitude_growth_mm": task.amplitude_growth_per_cycle_m * 1e3,
            "period_s": task.period_s, "growth_per_cycle_mm": task.growth_per_cycle_m * 1e3,
            "loop_cycles": task.cycles, "nominal_cycle_sweep_radius_m": nominal_cycle_radii(task)}


def match_options(rule: str, robot: RobotDescription, heuristic: HeuristicOptions, optimal: OptimalOptions,
                  dt: float) -> tuple[HeuristicOptions, OptimalOptions, dict]:
    """Both methods' options at matched size under ``rule`` (``--match``: optimal, heuristic or
    none; docs/metrics.md "Matched size") on ``robot``, and the record of what was chosen
    (comparison.json ``match``). ``dt``: the heuristic's replay step, s. The sizes depend on
    the robot and the options only (the sequence is open-loop; the loop a reference)."""
    from planner.optimal.references import loop_from_sweep, nominal_cycle_radii  # lazy: see the imports

    model = TendrilModel(robot)
    act = Actuation(model)
    given = {"heuristic_step_mm": heuristic.step_mm, "optimal": _loop_record(optimal)}
    if rule == "optimal":
        radii = nominal_cycle_radii(optimal.task)
        if not radii:
            raise PlanInputError("--match optimal: the optimal loop has no complete loop to match (--loop-cycles < 1)")
        heuristic, found = match_step(model, act, heuristic, dt, radii[-1])
        record = {"heuristic": found}
    elif rule == "heuristic":
        sweep = heuristic_sweep(model, act, heuristic, dt)
        if not sweep["cycles"]:
            raise PlanInputError("--match heuristic: the heuristic sequence has no complete cycle to match")
        task = loop_from_sweep(optimal.task, sweep["cycle_sweep_radius_m"], sweep["cycle_duration_s"],
                               sweep["cycle_growth_m"])
        optimal = replace(optimal, task=task)
        keys = ("sweep_radius_m", "cycle_sweep_radius_m", "cycle_duration_s", "cycle_growth_m")
        record = {"heuristic": {k: sweep[k] for k in keys}}
    elif rule == "none":
        record = {"heuristic": {"sweep_radius_m": heuristic_sweep(model, act, heuristic, dt)["sweep_radius_m"]}}
    else:
        raise PlanInputError(f"--match: expected optimal, heuristic or none, got {rule!r}")
    record["heuristic"]["step_mm"] = heuristic.step_mm
    record["optimal"] = _loop_record(optimal)
    return heuristic, optimal, {"rule": rule, "description": MATCH_TEXT[rule], "given": given, **record}


def match_requests(requests: dict[str, PlanRequest], rule: str) -> dict:
    """Set the requests of ``tendril compare`` (method -> request, same robot) to matched size
    in place; returns the ``match`` record."""
    heu, opt = requests["heuristic"], requests["optimal"]
    h, o, record = match_options(rule, heu.robot, heu.heuristic or HeuristicOptions(), opt.optimal, heu.dt)
    requests["heuristic"] = replace(heu, heuristic=h)
    requests["optimal"] = replace(opt, optimal=o)
    return record
