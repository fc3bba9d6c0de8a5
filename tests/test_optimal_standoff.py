"""Attach standoff geometry: where the hook must end, and bars too thick to hook."""

from pathlib import Path

import numpy as np
import pytest

from planner.core.contacts import hook_feature_distances
from planner.core.plan_types import Context, PlanRequest
from planner.optimal.attach import hook_target, solve_ik, standoff_problem
from planner.optimal.params import SolverSettings
from scenes.loaders import load_scene
from tendril_model import load_default_robot

SCENE = Path(__file__).resolve().parent / "data" / "optimal_one_bar.toml"


def _ctx() -> Context:
    ctx = Context(PlanRequest(scene=load_scene(str(SCENE)), robot=load_default_robot(), task="attach",
                              method="optimal"))
    return ctx


def _seed(ctx: Context) -> np.ndarray:
    q = ctx.model.q_reference()
    q[3], q[6] = 0.36, 0.15
    return q


@pytest.mark.parametrize("diameter_mm", [8.0, 13.0, 20.0, 25.0])
def test_thin_bars_get_a_standoff_the_hook_can_engage(diameter_mm: float) -> None:
    """For 8-25 mm bars (what the assumed 8 mm collar and 4 mm hooks reach) the IK ends with the
    hook within the capture distance and facing the bar, checked with the contact detector's
    own geometry, and the robot clear of the scene."""
    ctx = _ctx()
    f = ctx.features[0]
    f.diameter_m = diameter_mm * 1e-3
    target, hook, c_axis = hook_target(ctx, f, _seed(ctx), SolverSettings().d_safe_attachable_m)
    assert standoff_problem(ctx, f, target, c_axis) is None
    moving = np.zeros(9, bool)
    moving[3:] = True
    q, miss = solve_ik(ctx, target, hook, _seed(ctx), moving, f)
    assert miss < 5e-3
    P, D = ctx.rw.prickles(q)
    surface, cos_facing = hook_feature_distances(P, D, f)
    pk = ctx.model.robot.prickles
    assert surface[0, hook] <= pk.capture_distance_m
    assert cos_facing[0, hook] >= np.cos(np.deg2rad(60.0))
    # and the backbone (tip capsule axis) clears the bar by its radius plus the tip's
    A, B, r = ctx.rw.capsules(q)
    d = ctx.world.min_distance(A, B, r)
    assert d[0] > 0.0


def test_thick_bar_is_refused_with_a_reason() -> None:
    ctx = _ctx()
    f = ctx.features[0]
    f.diameter_m = 0.072  # the MotionBenchMaker table_bars bars
    target, _hook, c_axis = hook_target(ctx, f, _seed(ctx), SolverSettings().d_safe_attachable_m)
    why = standoff_problem(ctx, f, target, c_axis)
    assert why is not None and "too thick" in why and "72 mm" in why
