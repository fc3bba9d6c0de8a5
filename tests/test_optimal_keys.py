"""The compiled libraries' cache keys change with everything the functions are made from, and
only with that: the stage functions' key ignores the knot count and the solver options."""

import dataclasses

from planner.optimal.keys import problem_key
from planner.optimal.method import moving_mask
from planner.optimal.params import CostWeights, IpoptSettings, ProblemSettings, TaskSettings
from planner.optimal.problem import OCProblem
from tendril_model import TendrilModel, load_default_robot


def test_keys_follow_what_the_functions_depend_on() -> None:
    model = TendrilModel(load_default_robot())
    mv = moving_mask(TaskSettings())

    def key(settings: ProblemSettings, moving=mv, **kw) -> str:
        return problem_key(OCProblem(model, dataclasses.replace(settings, compiled=False), moving), **kw)

    base = ProblemSettings(knots=11)
    stage = dict(knots=False, solver_options=False)
    assert key(base, **stage) == key(dataclasses.replace(base, knots=21), **stage)
    assert key(base, **stage) == key(dataclasses.replace(base, ipopt=IpoptSettings(tol=1e-8)), **stage)
    assert key(base) != key(dataclasses.replace(base, knots=21))
    assert key(base) != key(dataclasses.replace(base, ipopt=IpoptSettings(tol=1e-8)))
    assert key(base, **stage) != key(dataclasses.replace(base, weights=CostWeights(jerk=0.03)), **stage)
    assert key(base, **stage) != key(base, moving=moving_mask(TaskSettings(move_base=True)), **stage)
    assert key(base, tag="a") != key(base, tag="b")
    assert key(base, **stage) == key(base, **stage)     # deterministic
