"""Issue 11's campaign: a plan is ``ok`` exactly when ``tendril verify`` passes its folder,
and a folder without ``ok`` holds no schedule, over 46 plans (rack seeds 0-9 x attach and
circumnutate x optimal and heuristic, plus robots with tighter limits and coarser counts)."""

from pathlib import Path

import pytest
from campaign import run_campaign, table


@pytest.fixture(scope="module")
def campaign(tmp_path_factory) -> list:
    return run_campaign(Path(tmp_path_factory.mktemp("campaign")))


@pytest.mark.slow
def test_ok_exactly_when_verify_passes(campaign) -> None:
    assert len(campaign) >= 40
    wrong = [c for c in campaign if c.status != "no_feature" and (c.status == "ok") != (c.verify_exit == 0)]
    assert not wrong, table(wrong)


@pytest.mark.slow
def test_no_schedule_without_ok(campaign) -> None:
    leaked = [c for c in campaign if c.status != "ok" and c.has_schedule]
    assert not leaked, table(leaked)


@pytest.mark.slow
def test_the_campaign_is_not_trivial(campaign) -> None:
    """Both verdicts occur, and accepted plans keep their limits after rounding."""
    statuses = {c.status for c in campaign}
    assert "ok" in statuses and statuses - {"ok"}, table(campaign)
    ok = [c for c in campaign if c.status == "ok"]
    assert all(c.length_margin_mm >= 0.0 and c.bend_margin_deg >= 0.0 for c in ok), table(ok)
