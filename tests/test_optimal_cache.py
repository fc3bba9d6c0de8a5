"""Build once, re-solve: a second plan with the same problem reuses the built NLP and gives
the same trajectory as the first (and as a fresh build)."""

from pathlib import Path

import numpy as np

from planner.ocp_params import OptimalOptions
from planner.optimal import PROBLEMS
from planner.pipeline import PlanRequest, plan
from scenes.loaders import load_scene
from tendril_model import load_default_robot

SCENE = Path(__file__).resolve().parent / "data" / "optimal_open.toml"


def _plan():
    req = PlanRequest(scene=load_scene(str(SCENE)), robot=load_default_robot(), task="circumnutate",
                      method="optimal", optimal=OptimalOptions(knots=40, cycles=1.0))
    return plan(req)


def test_second_plan_reuses_the_built_problem_and_matches() -> None:
    PROBLEMS._items.clear()
    builds = PROBLEMS.builds
    first = _plan()
    second = _plan()
    assert PROBLEMS.builds == builds + 1, "the second plan rebuilt the NLP"
    assert first.extra["scp"]["time_build_s"] > 0.0 and second.extra["scp"]["time_build_s"] == 0.0
    assert first.status == second.status == "ok"
    np.testing.assert_array_equal(first.Q, second.Q)
    np.testing.assert_array_equal(first.schedule.counts, second.schedule.counts)
    # a different option is a different problem
    req = PlanRequest(scene=load_scene(str(SCENE)), robot=load_default_robot(), task="circumnutate",
                      method="optimal", optimal=OptimalOptions(knots=41, cycles=1.0))
    plan(req)
    assert PROBLEMS.builds == builds + 2


def test_other_horizon_and_period_reuse_the_problem_and_match_a_fresh_build() -> None:
    """The knot step is a parameter and the task options only change parameter values: a plan
    with another period (so another dt) re-solves the built NLP and gives exactly what a
    freshly built problem gives."""
    def other():
        req = PlanRequest(scene=load_scene(str(SCENE)), robot=load_default_robot(), task="circumnutate",
                          method="optimal", optimal=OptimalOptions(knots=40, cycles=1.0, period_s=26.0,
                                                                   amplitude_m=0.025))
        return plan(req)

    PROBLEMS._items.clear()
    builds = PROBLEMS.builds
    first = _plan()
    reused = other()
    assert PROBLEMS.builds == builds + 1, "another period rebuilt the NLP"
    assert reused.status == "ok"
    assert reused.t[1] - reused.t[0] != first.t[1] - first.t[0]  # a different knot step indeed
    PROBLEMS._items.clear()
    fresh = other()
    assert PROBLEMS.builds == builds + 2
    np.testing.assert_array_equal(reused.schedule.counts, fresh.schedule.counts)


def test_problem_key_keeps_every_option_that_shapes_the_nlp() -> None:
    """Loop-only and task-only options share a built problem; any other option, including
    every SCP/solver field not named as loop-only, gives another one."""
    import dataclasses

    from planner.ocp_params import CostWeights, SCPParameters
    from planner.ocp_problem import LOOP_ONLY_SCP_FIELDS, problem_key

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
