"""No comparison in the acceptance path lets NaN through (issue 21, point 5): NaN is fed
into each check (schedule limits, start state, shape limits, rounding's limit excess,
tensions, penetration, the clearance rule) and each refuses; an infinite clearance of a
refused plan is not ``collision_free``; zero and negative safety distances are refused
where they are parsed. SI (m, rad, s, N)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner.cli.main import main as tendril
from planner.core.acceptance import Acceptance, accept_schedule, collision_problems, rule_problems, tension_check
from planner.core.evaluation import (
    AllowedContacts,
    Clearance,
    ClearanceRule,
    RuleMargins,
    SafetyDistances,
    limit_violations,
    rule_margins,
)
from planner.core.failures import Failure, kind_of
from planner.core.plan_types import Context, PlanRequest
from planner.core.rounding import limit_excess
from planner.core.schedule import Schedule, StartState, outside_position_limits, rate_breaks, violations
from planner.options import BY_NAME, parse_value
from scenes.rack import build_iss_rack
from tendril_model.description import load_default_robot

NAN = math.nan


@pytest.fixture(scope="module")
def ctx() -> Context:
    return Context(PlanRequest(scene=build_iss_rack(0), robot=load_default_robot(), task="circumnutate",
                               method="heuristic"))


def _still(t=(0.0, 1.0, 2.0)) -> Schedule:
    return Schedule(np.array(t, dtype=float), np.zeros((len(t), 9), dtype=np.int64))


def test_a_still_schedule_passes(ctx) -> None:
    """The reference every NaN case below departs from: the robot at home, not moving."""
    v = accept_schedule(ctx, _still(), AllowedContacts())
    assert v.ok, v.problems
    assert v.collision_free


def test_nan_times_are_refused(ctx) -> None:
    out = violations(ctx.act, _still((0.0, NAN, 2.0)))
    assert [kind_of(p) for p in out] == ["time"]
    assert not accept_schedule(ctx, _still((0.0, NAN, 2.0)), AllowedContacts()).ok


def test_nan_counts_break_the_rate_and_position_limits(ctx) -> None:
    c = np.zeros((3, 9))
    c[1, 4] = NAN
    assert rate_breaks(ctx.act, np.array([0.0, 1.0, 2.0]), c)[:, 4].all()
    assert outside_position_limits(ctx.act, c)[1, 4]


def test_a_nan_start_time_is_not_the_start_state(ctx) -> None:
    s = Schedule(np.array([NAN, 1.0]), np.zeros((2, 9), dtype=np.int64))
    out = violations(ctx.act, s, StartState())
    assert "start" in [kind_of(p) for p in out]


def test_nan_shapes_break_every_shape_limit(ctx) -> None:
    Q = np.full((2, 9), NAN)
    words = [w for _, w in limit_violations(ctx.model, Q)]
    assert len(words) == 2 * len(ctx.model.robot.sections)      # length and bend of each section
    assert np.isnan(limit_excess(ctx, Q)).all()                  # never <= any admissible excess


def test_nan_tensions_are_refused(ctx) -> None:
    T = np.ones((3, 9))
    T[1, 5] = NAN
    problems, _ = tension_check(ctx, np.array([0.0, 1.0, 2.0]), T)
    assert problems and all(kind_of(p) == "tension" for p in problems)


def test_a_nan_clearance_is_a_collision() -> None:
    c = Clearance(np.array([0.05, NAN, 0.04]), ["a", "b", "c"], np.array([1, 2, 3]))
    out = collision_problems(np.array([0.0, 1.0, 2.0]), c)
    assert len(out) == 1 and out[0].kind == "collision" and "NaN" in out[0]


def test_a_nan_margin_breaks_the_clearance_rule() -> None:
    m = RuleMargins(np.array([0.01, NAN]), ["a", "b"], np.array([0.02, NAN]), np.array([1, 2]))
    out = rule_problems(np.array([0.0, 1.0]), ClearanceRule(0.004, 0.0, ()), m)
    assert len(out) == 1 and out[0].kind == "clearance"


def test_rule_margins_keep_a_nan_clearance(ctx) -> None:
    Q = np.zeros((2, 9))
    Q[:, 0::3] = [s.length_min_m for s in ctx.model.robot.sections]
    clear = Clearance(np.array([NAN, 0.5]), [None, "x"], np.array([-1, 0]))
    m = rule_margins(ctx.rw, ctx.world, Q, ClearanceRule(0.004, 0.0, ()), clear)
    assert np.isnan(m.margin[0])


def test_a_nan_distance_from_the_world_refuses_the_schedule(ctx, monkeypatch) -> None:
    """End to end: the collision world answering NaN for one configuration refuses a
    schedule that passes otherwise (the comparison once was ``dmin <= 0.0``)."""
    real = ctx.world.min_distance

    def nan_once(*args, **kwargs):
        d, obj, cap = real(*args, **kwargs)
        d = np.array(d, dtype=float)
        d[len(d) // 2] = NAN
        return d, obj, cap

    monkeypatch.setattr(ctx.world, "min_distance", nan_once)
    v = accept_schedule(ctx, _still(), AllowedContacts())
    assert not v.ok and "collision" in [kind_of(p) for p in v.problems]
    assert not v.collision_free


def test_an_unchecked_infinite_clearance_is_not_collision_free() -> None:
    refused = Acceptance(False, [Failure("unverifiable", "unverifiable: too much motion")], dense=False)
    assert refused.min_clearance_m == math.inf and not refused.collision_free
    assert not Acceptance(False, [], checked_configurations=3, min_clearance_m=NAN).collision_free


@pytest.mark.parametrize("value", [0.0, -1.0, NAN, math.inf])
def test_safety_distances_must_be_positive(value) -> None:
    with pytest.raises(ValueError):
        SafetyDistances(d_safe_m=value)
    with pytest.raises(ValueError):
        ClearanceRule.from_json({"d_safe_m": value, "d_safe_attachable_m": 0.0, "attachable_ids": []})


@pytest.mark.parametrize("text", ["0", "-2", "nan"])
def test_zero_safety_distance_is_refused_at_parse_time(text, capsys) -> None:
    for name in ("d_safe_mm", "d_safe_attachable_mm"):
        with pytest.raises(ValueError):
            parse_value(BY_NAME[name], text)
    code = tendril(["plan", "--scene", "builtin:iss-rack", "--d-safe-mm", text, "--out", "/nonexistent/x"])
    assert code == 2
    assert "d-safe-mm" in capsys.readouterr().err
