"""The planning methods by name, and ``plan()``: the only module that imports both methods.

Every method's trajectory is measured and accepted the same way (planner.core.acceptance).
"""

from __future__ import annotations

from collections.abc import Callable

from planner.core.errors import PlanInputError
from planner.core.plan_types import Context, PlanRequest, PlanResult, validate_request
from planner.heuristic.method import heuristic_seed, plan_heuristic
from planner.optimal.cache import ProblemCache
from planner.optimal.method import plan_optimal

Method = Callable[[Context, PlanRequest, ProblemCache | None], PlanResult]


def _optimal(ctx: Context, req: PlanRequest, cache: ProblemCache | None) -> PlanResult:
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
