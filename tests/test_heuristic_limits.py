"""The heuristic never commands a shape outside the robot's limits (issue 11, part 3).

For every section choice, variant, compensation setting and 1-20 cycles, the schedule the
heuristic would emit (its rounded counts, turned back into shapes through the model) stays
inside the section length and bend limits; the sequence is stopped, with a reason, where it
would leave them. The unstopped replay is checked too, so the test shows the stop matters.
"""

import itertools

import numpy as np
import pytest

from planner.core.evaluation import within_limits
from planner.core.plan_types import Context, PlanRequest
from planner.core.schedule import discretise
from planner.heuristic.method import heuristic_trajectory
from planner.heuristic.replay import replay_rows
from planner.heuristic.sequence import HeuristicOptions, heuristic_rows
from scenes.loaders import load_scene
from tendril_model import load_default_robot

EXTENSIBLE_CHOICES = [("tip",), ("middle",), ("middle", "tip")]
RIGID_CHOICES = EXTENSIBLE_CHOICES + [("base",), ("base", "middle", "tip")]
CASES = ([("extensible", s) for s in EXTENSIBLE_CHOICES]
         + [(v, s) for v in ("literal", "clean") for s in RIGID_CHOICES])


@pytest.fixture(scope="module")
def ctx() -> Context:
    return Context(PlanRequest(scene=load_scene("builtin:iss-rack"), robot=load_default_robot(),
                               task="circumnutate", method="heuristic"))


def _shapes_of_schedule(ctx: Context, t: np.ndarray, payout: np.ndarray) -> np.ndarray:
    sched = discretise(ctx.act, t, ctx.act.lengths_from_payout(payout))
    return ctx.model.evaluate_fast(ctx.model.q_from_lengths, ctx.act.lengths_from_counts(sched.counts))[0]


@pytest.mark.parametrize(("variant", "sections"), CASES)
def test_no_heuristic_row_leaves_the_limits(ctx: Context, variant: str, sections: tuple[str, ...]) -> None:
    stopped = 0
    for compensate, cycles in itertools.product((False, True), range(1, 21)):
        opt = HeuristicOptions(sections=sections, variant=variant, coupling_compensation=compensate, cycles=cycles)
        ht = heuristic_trajectory(ctx, opt, 0.1)
        bad = within_limits(ctx.model, _shapes_of_schedule(ctx, ht.t, ht.payout_m))
        assert not bad, f"{variant} {sections} compensate={compensate} cycles={cycles}: {bad[0]}"
        assert (ht.stop is None) == (ht.rows_used == len(ht.rows_mm))
        stopped += ht.stop is not None
    if variant == "extensible" and "middle" in sections:
        assert stopped, "the long sequences must reach a limit (else this case checks nothing)"


def test_the_stop_is_what_keeps_the_default_sequence_inside(ctx: Context) -> None:
    """The paper's sequence on middle and tip for 20 cycles, replayed without the stop,
    drives the tip outside its limits (the middle's growth absorbs the tip's pay-out)."""
    opt = HeuristicOptions(sections=("middle", "tip"), cycles=20)
    raw = replay_rows(ctx.act, heuristic_rows(ctx.model, opt), 0.1)
    assert within_limits(ctx.model, _shapes_of_schedule(ctx, raw.t, raw.payout_m))
    ht = heuristic_trajectory(ctx, opt, 0.1)
    assert ht.stop is not None and "tip" in ht.stop
    np.testing.assert_array_equal(ht.rows_mm, heuristic_rows(ctx.model, opt))  # the sequence itself is kept
    assert ht.rows_used < len(ht.rows_mm)
