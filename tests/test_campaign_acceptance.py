"""Issue 11's campaign checked by a second, independent check (issue 21 point 6): 46 plans
(rack seeds 0-9 x attach and circumnutate x optimal and heuristic, plus robots with tighter
limits and coarser counts) are written as plan folders; every ``ok`` folder must pass
``planner.independent`` (its own robot reading, actuation, frame-ODE kinematics and
python-fcl distances: no code shared with the acceptance check that accepted the plan), and
every folder tampered in a way that decides a verdict must fail it.

Units: clearances and lengths in mm as plan.json records them.
"""

from __future__ import annotations

import csv
import json
import shutil
from collections.abc import Callable
from pathlib import Path

import pytest
from campaign import run_campaign, table

from planner.cli.main import main as tendril
from planner.independent.check import check_folder

#: The independent check's minimum clearance agrees with the acceptance figure in plan.json
#: within this (mm). Measured over the campaign: -0.001 .. +0.008 mm, the independent figure
#: the larger: python-fcl's GJK over-estimates capsule-capsule distances (default-rack9-attach:
#: the robot's capsule 39 to entry_bar is 3.1762 mm by exact segment-segment minimisation, as the
#: acceptance's numpy kernel says, 3.1837 mm by fcl.Capsule), not the sampling (the same 3.184 mm
#: at 10x the configurations).
CLEARANCE_AGREEMENT_MM = 0.05
LENGTH_TOLERANCE_MM = 0.01


@pytest.fixture(scope="module")
def campaign(tmp_path_factory) -> list:
    return run_campaign(Path(tmp_path_factory.mktemp("campaign")))


@pytest.fixture(scope="module")
def independent(campaign) -> dict:
    return {c.name: check_folder(c.folder) for c in campaign if c.status == "ok"}


@pytest.mark.slow
def test_every_ok_plan_passes_the_independent_check(campaign, independent) -> None:
    ok = [c for c in campaign if c.status == "ok"]
    assert len(ok) >= 35, table(campaign)
    failed = {n: v.problems for n, v in independent.items() if not v.ok}
    assert not failed, failed
    for c in ok:
        fig = independent[c.name].figures
        assert abs(fig["min_clearance_mm"] - c.min_clearance_mm) <= CLEARANCE_AGREEMENT_MM, (c.name, fig)
        assert fig["min_length_margin_mm"] >= -LENGTH_TOLERANCE_MM, (c.name, fig)
        assert fig["min_bend_margin_deg"] >= 0.0, (c.name, fig)
        assert fig["checked_configurations"] > len(c.folder.joinpath("schedule.csv").read_text().splitlines()) - 1


@pytest.mark.slow
def test_verify_reproduces_the_plans_verdict(campaign) -> None:
    """ok exactly when ``tendril verify`` passes: the same acceptance function, so this catches
    only drift between the schedule in memory and the one written (the campaign runs verify
    anyway, so it costs nothing)."""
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


# ----------------------------------------------------------------------------------------
# tampered folders


def _rows(folder: Path) -> list[list[str]]:
    return list(csv.reader((folder / "schedule.csv").read_text().splitlines()))


def _write_rows(folder: Path, rows: list[list[str]]) -> None:
    (folder / "schedule.csv").write_text("\n".join(",".join(r) for r in rows) + "\n")


def _edit_plan(folder: Path, edit: Callable[[dict], None]) -> None:
    plan = json.loads((folder / "plan.json").read_text())
    edit(plan)
    (folder / "plan.json").write_text(json.dumps(plan))


def past_rate_limit(folder: Path) -> None:
    rows = _rows(folder)
    k = len(rows) // 2
    rows[k][2 + 6] = str(int(rows[k][2 + 6]) + 400)       # 400 counts in one step of < 1 s, limit 200/s
    _write_rows(folder, rows)


def truncated(folder: Path) -> None:
    """The issue's case: the first half cut, the steps (and here the times) renumbered from 0."""
    rows = _rows(folder)
    body = rows[1 + (len(rows) - 1) // 2:]
    t0 = float(body[0][1])
    _write_rows(folder, [rows[0]] + [[str(i), f"{float(r[1]) - t0:.6f}", *r[2:]] for i, r in enumerate(body)])


def truncated_keeping_times(folder: Path) -> None:
    rows = _rows(folder)
    body = rows[1 + (len(rows) - 1) // 2:]
    _write_rows(folder, [rows[0]] + [[str(i), *r[1:]] for i, r in enumerate(body)])


def units_mm(folder: Path) -> None:
    _edit_plan(folder, lambda p: p["scene"].__setitem__("units", "mm"))


def base_pose_moved(folder: Path) -> None:
    _edit_plan(folder, lambda p: p["base_pose"]["position_m"].__setitem__(0, p["base_pose"]["position_m"][0] + 0.05))


def allowed_capsule_widened(folder: Path) -> None:
    _edit_plan(folder, lambda p: p["allowed_contacts"]["pairs"].append([30, "entry_bar"]))


def allowed_object_widened(folder: Path) -> None:
    _edit_plan(folder, lambda p: p["allowed_contacts"]["pairs"].append([39, "back_panel"]))


def allowed_from_the_start(folder: Path) -> None:
    _edit_plan(folder, lambda p: p["allowed_contacts"].__setitem__("start_knot", 0))


def rule_zeroed(folder: Path) -> None:
    _edit_plan(folder, lambda p: p["clearance_rule"].__setitem__("d_safe_m", 0.0))


def attachable_widened(folder: Path) -> None:
    _edit_plan(folder, lambda p: p["clearance_rule"]["attachable_ids"].append("back_panel"))


def robot_rate_lowered(folder: Path) -> None:
    _edit_plan(folder, lambda p: p["robot"]["motors"].__setitem__("rate_limit_counts_per_s", [20.0] * 9))


def _cell(value: str) -> Callable[[Path], None]:
    def edit(folder: Path) -> None:
        rows = _rows(folder)
        rows[len(rows) // 2][2 + 7] = value
        _write_rows(folder, rows)
    edit.__name__ = f"count_{value}"
    return edit


def rows_swapped(folder: Path) -> None:
    rows = _rows(folder)
    k = len(rows) // 2
    rows[k][1:], rows[k + 1][1:] = rows[k + 1][1:], rows[k][1:]
    _write_rows(folder, rows)


ATTACH = "default-rack0-attach-optimal"
CIRCUMNUTATE = "default-rack0-circumnutate-heuristic"
TAMPERS = [  # (case, edit, a word the refusal must contain)
    (CIRCUMNUTATE, past_rate_limit, "rate: motor_6"),
    (ATTACH, past_rate_limit, "rate: motor_6"),
    (CIRCUMNUTATE, truncated, "start:"),
    (CIRCUMNUTATE, truncated_keeping_times, "start:"),
    (ATTACH, units_mm, "scene.units"),
    (ATTACH, base_pose_moved, "position"),
    (CIRCUMNUTATE, base_pose_moved, "position"),
    (ATTACH, allowed_capsule_widened, "allowed_contacts"),
    (ATTACH, allowed_object_widened, "allowed_contacts"),
    (ATTACH, allowed_from_the_start, "clearance"),
    (ATTACH, rule_zeroed, "d_safe_m"),
    (ATTACH, attachable_widened, "attachable_ids"),
    (CIRCUMNUTATE, robot_rate_lowered, "rate:"),
    (CIRCUMNUTATE, _cell("nan"), "not a whole finite number"),
    (CIRCUMNUTATE, _cell("inf"), "not a whole finite number"),
    (CIRCUMNUTATE, _cell("-inf"), "not a whole finite number"),
    (CIRCUMNUTATE, _cell("12.5"), "not a whole finite number"),
    (CIRCUMNUTATE, rows_swapped, "does not come after"),
]


@pytest.mark.slow
@pytest.mark.parametrize(("case", "edit", "word"), TAMPERS,
                         ids=[f"{c.split('-')[2]}-{e.__name__}" for c, e, _ in TAMPERS])
def test_every_tampered_folder_fails_the_independent_check(campaign, independent, tmp_path: Path, case: str,
                                                            edit, word: str) -> None:
    (source,) = [c.folder for c in campaign if c.name == case and c.status == "ok"]
    assert independent[case].ok                    # the folder as planned passes
    folder = tmp_path / case
    shutil.copytree(source, folder)
    edit(folder)
    verdict = check_folder(folder)
    assert not verdict.ok and any(word in p for p in verdict.problems), verdict.text()


@pytest.mark.slow
def test_tendril_verify_independent(campaign, tmp_path: Path, capsys) -> None:
    """Both verdicts printed; the exit is 0 only when both pass."""
    (source,) = [c.folder for c in campaign if c.name == ATTACH]
    assert tendril(["verify", str(source), "--independent"]) == 0
    out = capsys.readouterr().out
    assert "verify --independent: PASS" in out and "verify: PASS" in out
    edited = tmp_path / "edited"          # plan.json's bytes changed, nothing that decides safety
    shutil.copytree(source, edited)
    _edit_plan(edited, lambda p: p.__setitem__("message", "edited"))
    assert tendril(["verify", str(edited), "--independent"]) == 1
    out = capsys.readouterr().out
    assert "verify --independent: PASS" in out and "verify: FAIL" in out
    zeroed = tmp_path / "zeroed"
    shutil.copytree(source, zeroed)
    rule_zeroed(zeroed)
    # the independent check fails it; verify refuses the zeroed rule as bad input (exit 2)
    assert tendril(["verify", str(zeroed), "--independent"]) == 2
    captured = capsys.readouterr()
    assert "verify --independent: FAIL" in captured.out and "d_safe_m" in captured.out
    assert "clearance_rule" in captured.err


@pytest.mark.slow
def test_ok_plans_run_on_the_firmware(campaign) -> None:
    """Issue 25: every ok plan's schedule, through the compiled firmware core against the plant,
    ends done with no fault, no position limit crossed and tracking within the tolerance (0.25 mm
    of tendon: 2.4 counts on the coarse robot's 9.5 counts/mm)."""
    from planner.simulate.run import simulate_folder

    failed, ran = [], 0
    for c in campaign:
        if c.status != "ok":
            continue
        sim = simulate_folder(c.folder, plot=False)
        ran += 1
        if sim.problems or sim.doc["final_state"] != "done" or sim.doc["rows_reached"] != sim.doc["rows"]:
            failed.append(f"{c.name}: {sim.problems[:1]}")
    assert ran >= 30 and not failed, failed
