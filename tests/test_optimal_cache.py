"""Build once, re-solve: a second plan with the same problem reuses the built NLP and gives
the same trajectory as the first (and as a fresh build)."""

from pathlib import Path

import numpy as np

from planner.core.plan_types import PlanRequest
from planner.methods import plan
from planner.optimal.cache import ProblemCache
from planner.optimal.params import OptimalOptions
from scenes.loaders import load_scene
from tendril_model import load_default_robot

SCENE = Path(__file__).resolve().parent / "data" / "optimal_open.toml"


def _plan(cache: ProblemCache):
    req = PlanRequest(scene=load_scene(str(SCENE)), robot=load_default_robot(), task="circumnutate",
                      method="optimal", optimal=OptimalOptions(knots=40, cycles=1.0))
    return plan(req, cache)


def test_second_plan_reuses_the_built_problem_and_matches() -> None:
    cache = ProblemCache()
    first = _plan(cache)
    second = _plan(cache)
    assert cache.builds == 1, "the second plan rebuilt the NLP"
    assert first.extra["scp"]["time_build_s"] > 0.0 and second.extra["scp"]["time_build_s"] == 0.0
    assert first.status == second.status == "ok"
    np.testing.assert_array_equal(first.Q, second.Q)
    np.testing.assert_array_equal(first.schedule.counts, second.schedule.counts)
    # a different option is a different problem
    req = PlanRequest(scene=load_scene(str(SCENE)), robot=load_default_robot(), task="circumnutate",
                      method="optimal", optimal=OptimalOptions(knots=41, cycles=1.0))
    plan(req, cache)
    assert cache.builds == 2


def test_other_horizon_and_period_reuse_the_problem_and_match_a_fresh_build() -> None:
    """The knot step is a parameter and the task options only change parameter values: a plan
    with another period (so another dt) re-solves the built NLP and gives exactly what a
    freshly built problem gives."""
    def other(cache):
        req = PlanRequest(scene=load_scene(str(SCENE)), robot=load_default_robot(), task="circumnutate",
                          method="optimal", optimal=OptimalOptions(knots=40, cycles=1.0, period_s=26.0,
                                                                   amplitude_m=0.025))
        return plan(req, cache)

    cache = ProblemCache()
    first = _plan(cache)
    reused = other(cache)
    assert cache.builds == 1, "another period rebuilt the NLP"
    assert reused.status == "ok"
    assert reused.t[1] - reused.t[0] != first.t[1] - first.t[0]  # a different knot step indeed
    fresh_cache = ProblemCache()
    fresh = other(fresh_cache)
    assert fresh_cache.builds == 1
    np.testing.assert_array_equal(reused.schedule.counts, fresh.schedule.counts)


def test_problem_key_keeps_every_option_that_shapes_the_nlp() -> None:
    """Loop-only and task-only options share a built problem; any other option, including
    every SCP/solver field not named as loop-only, gives another one."""
    import dataclasses

    from planner.optimal.params import CostWeights, SCPParameters
    from planner.optimal.problem import LOOP_ONLY_SCP_FIELDS, problem_key

    base = problem_key(OptimalOptions())
    assert problem_key(OptimalOptions(period_s=31.0, amplitude_m=0.02, direction="cw",
                                      scp=SCPParameters(d_safe_m=0.012, max_iterations=3))) == base
    for f in dataclasses.fields(SCPParameters):
        if f.name in LOOP_ONLY_SCP_FIELDS:
            continue
        value = getattr(SCPParameters(), f.name)
        changed = SCPParameters(**{f.name: value + 1 if isinstance(value, int) else value * 1.5})
        assert problem_key(OptimalOptions(scp=changed)) != base, f"scp.{f.name} would reuse a wrong NLP"
    assert problem_key(OptimalOptions(knots=41)) != base
    assert problem_key(OptimalOptions(weights=CostWeights(jerk=0.03))) != base
    assert problem_key(OptimalOptions(expand=False)) != base
