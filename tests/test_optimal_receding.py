"""The receding-horizon re-solve (planner.optimal.receding): the horizon moves on by exactly one
knot, and the warm re-solve from a perturbed start keeps that start and stays near the plan."""

import numpy as np
import pytest

import planner.optimal.method as method
from planner.core.plan_types import PlanRequest
from planner.methods import plan
from planner.optimal.params import OptimalOptions, ProblemSettings, SolverSettings
from planner.optimal.receding import receding_resolve, shift_knots, shifted_problem
from scenes.loaders import load_scene
from tendril_model import load_default_robot


def test_shift_knots_moves_one_knot_and_repeats_the_last() -> None:
    a = np.arange(12.0).reshape(3, 4)
    np.testing.assert_array_equal(shift_knots(a, 4), [[1, 2, 3, 3], [5, 6, 7, 7], [9, 10, 11, 11]])
    with pytest.raises(ValueError):
        shift_knots(a, 5)


@pytest.fixture(scope="module", params=["ipopt", "fatrop"])
def solved(request):
    """(problem, SCP result, multipliers of its last solve) of a 30-knot attach plan."""
    captured = {}
    solve_scp = method.solve_scp

    def capture(problem, *a, **k):
        res = solve_scp(problem, *a, **k)
        captured.update(problem=problem, result=res)
        return res

    method.solve_scp = capture
    try:
        req = PlanRequest(scene=load_scene("builtin:iss-rack"), robot=load_default_robot(), task="attach",
                          method="optimal",
                          optimal=OptimalOptions(problem=ProblemSettings(knots=40, solver=request.param)))
        assert plan(req).status == "ok"
    finally:
        method.solve_scp = solve_scp
    return captured["problem"], captured["result"]


def test_shifted_problem_moves_every_knot_quantity(solved) -> None:
    problem, res = solved
    p, lay = res.params, problem.lay
    N, M = lay.N, lay.M
    X, U, S = lay.split(res.z)
    q_start = X[:, 1] + 1e-3 * problem.moving
    new, z0 = shifted_problem(problem, p, res.z, q_start)
    np.testing.assert_array_equal(new.ref[:, :-1], p.ref[:, 1:])
    np.testing.assert_array_equal(new.qref[:, -1], p.qref[:, -1])
    np.testing.assert_array_equal(new.ref_weight[:-1], p.ref_weight[1:])
    width = p.slots.shape[0]
    np.testing.assert_array_equal(new.slots[:, :M], p.slots[:, M:2 * M])           # knot 0 <- knot 1
    np.testing.assert_array_equal(new.slots[:, -M:], p.slots[:, -M:])              # the last repeated
    assert new.slots.shape == (width, M * (N + 1))
    X0, U0, S0 = lay.split(z0)
    np.testing.assert_array_equal(X0[:, 0], q_start)
    np.testing.assert_array_equal(X0[:, 1:-1], X[:, 2:])
    np.testing.assert_array_equal(U0[:, :-1], U[:, 1:])
    np.testing.assert_array_equal(S0[:, -1], S[:, -1])
    assert new.dt == p.dt and np.array_equal(new.target, p.target)


def test_receding_resolve_keeps_the_measured_start_and_the_plan(solved) -> None:
    """Unperturbed, the re-solve is the plan moved on by one knot (the first half of the horizon;
    the end may rebalance, the target now being one knot further off); perturbed by 2 mm and
    2 mrad it keeps the measured start and still ends at the attach configuration."""
    problem, res = solved
    X = problem.lay.split(res.z)[0]
    trust, half = SolverSettings().initial_trust_box_size, problem.lay.N // 2
    z, f, stats = receding_resolve(problem, res.params, res.z, X[:, 1], trust)
    assert bool(stats["success"]), stats.get("return_status")
    assert np.max(np.abs(problem.lay.split(z)[0][:, 1:half] - X[:, 2:half + 1])) < 2e-2     # m and rad
    rng = np.random.default_rng(7)
    q_start = X[:, 1] + rng.uniform(-2e-3, 2e-3, 9) * problem.moving
    z, f, stats = receding_resolve(problem, res.params, res.z, q_start, trust)
    assert bool(stats["success"]), stats.get("return_status")
    Xn = problem.lay.split(z)[0]
    np.testing.assert_allclose(Xn[:, 0], q_start, atol=1e-9)
    assert np.max(np.abs(Xn[:, -1] - X[:, -1])) < 1e-2
    assert np.isfinite(f)
