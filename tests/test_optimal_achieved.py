"""A plan that cannot reach what was asked says so (issue 11): plan.json's details.achieved
holds the requested and the achieved loop size and growth, and the message warns."""

import json
from pathlib import Path

from planner.cli.main import main


def _plan(tmp_path: Path, name: str, *extra: str) -> dict:
    out = tmp_path / name
    assert main(["plan", "--scene", "builtin:iss-rack", "--task", "circumnutate", "--no-report", "--quiet",
                 "--out", str(out), *extra]) == 0
    return json.loads((out / "plan.json").read_text())


def test_a_loop_beyond_the_bend_limits_reports_what_it_reached(tmp_path: Path) -> None:
    plan = _plan(tmp_path, "wide", "--amplitude-mm", "120")
    got = plan["details"]["achieved"]["sweep_radius_m"]
    assert got["achieved"] < 0.9 * got["requested"]
    # the achieved figure is the plan's own last-loop sweep radius
    assert got["achieved"] == plan["metrics"]["cycle_sweep_radius_m"][-1]
    assert "fell short" in plan["message"] and f"{got['achieved'] * 1e3:.1f} mm" in plan["message"]


def test_the_default_loop_reaches_what_was_asked(tmp_path: Path) -> None:
    plan = _plan(tmp_path, "default")
    for key in ("sweep_radius_m", "growth_m"):
        got = plan["details"]["achieved"][key]
        assert abs(got["achieved"] - got["requested"]) <= 0.1 * got["requested"], key
    assert "fell short" not in plan["message"]
