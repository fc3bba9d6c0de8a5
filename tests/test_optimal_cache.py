"""Build once, re-solve: a second plan with the same problem reuses the built NLP and gives
the same trajectory as the first (and as a fresh build)."""

import dataclasses
from pathlib import Path

import numpy as np

from planner.core.plan_types import PlanRequest
from planner.methods import plan
from planner.optimal.cache import ProblemCache
from planner.optimal.method import moving_mask
from planner.optimal.params import OptimalOptions, ProblemSettings, TaskSettings
from scenes.loaders import load_scene
from tendril_model import TendrilModel, load_default_robot

SCENE = Path(__file__).resolve().parent / "data" / "optimal_open.toml"


def _plan(cache: ProblemCache):
    req = PlanRequest(scene=load_scene(str(SCENE)), robot=load_default_robot(), task="circumnutate",
                      method="optimal", optimal=OptimalOptions(TaskSettings(cycles=1.0), ProblemSettings(knots=40)))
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
                      method="optimal", optimal=OptimalOptions(TaskSettings(cycles=1.0), ProblemSettings(knots=41)))
    plan(req, cache)
    assert cache.builds == 2


def test_other_horizon_and_period_reuse_the_problem_and_match_a_fresh_build() -> None:
    """The knot step is a parameter and the task options only change parameter values: a plan
    with another period (so another dt) re-solves the built NLP and gives exactly what a
    freshly built problem gives."""
    def other(cache):
        req = PlanRequest(scene=load_scene(str(SCENE)), robot=load_default_robot(), task="circumnutate",
                          method="optimal",
                          optimal=OptimalOptions(TaskSettings(cycles=1.0, period_s=26.0, amplitude_m=0.025),
                                                 ProblemSettings(knots=40)))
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


def _changed(value):
    """Another value of a setting's type."""
    if isinstance(value, bool):
        return not value
    if isinstance(value, (int, float)):
        return value + 1 if isinstance(value, int) else value * 1.5
    if isinstance(value, str):
        return value + "-other"
    if isinstance(value, tuple):
        return value[:-1] if value else ("tip",)
    raise TypeError(value)


def _variants(settings):
    """``settings`` with one leaf field changed, for every leaf (nested settings included):
    (dotted name, changed settings)."""
    for f in dataclasses.fields(settings):
        value = getattr(settings, f.name)
        if dataclasses.is_dataclass(value):
            for name, inner in _variants(value):
                yield f"{f.name}.{name}", dataclasses.replace(settings, **{f.name: inner})
        else:
            yield f.name, dataclasses.replace(settings, **{f.name: _changed(value)})


def test_every_problem_setting_and_no_other_shapes_the_cache_key() -> None:
    """The cache key is the problem settings (with the robot and the moving set): every one of
    their fields, weights and IPOPT options included, gives another built problem; no task or
    loop setting does, except move_base, which changes the moving set."""
    model = TendrilModel(load_default_robot())
    base = OptimalOptions()

    def key(opt: OptimalOptions) -> tuple:
        return ProblemCache.key(model, opt.problem, moving_mask(opt.task))

    names = []
    for name, problem in _variants(base.problem):
        names.append(name)
        assert key(dataclasses.replace(base, problem=problem)) != key(base), f"problem.{name} would reuse a wrong NLP"
    assert {"knots", "expand", "weights.jerk", "ipopt.mu_init", "contacts_per_knot"} <= set(names)
    for part in ("task", "solver"):
        for name, changed in _variants(getattr(base, part)):
            same = key(dataclasses.replace(base, **{part: changed})) == key(base)
            assert same != (name == "move_base"), f"{part}.{name}: key {'kept' if same else 'changed'}"
