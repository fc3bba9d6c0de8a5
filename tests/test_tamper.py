"""Tamper tests (issue 21, point 7): every field of a plan folder that decides a verdict,
edited (tests/tamper_cases.py), makes ``tendril verify`` fail with the expected reason or
report the change; a tampered folder never prints PASS with the planned figures, and
``schedule export`` writes no header for it. Plus the issue's cases run as written."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
import tamper_cases as tc
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from planner.cli.main import main as tendril
from planner.core.errors import PlanInputError
from planner.core.verify import verify_folder
from scenes.errors import SceneInputError


@pytest.fixture(scope="module")
def good(tmp_path_factory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("good")
    return {kind: tc.build_good(kind, d, tendril) for kind in tc.GOOD}


def outcome(folder: Path) -> tuple[int, str]:
    """(exit code as ``tendril verify`` gives it, its output or the input error's line)."""
    try:
        v = verify_folder(folder)
    except (PlanInputError, SceneInputError) as exc:
        return 2, str(exc)
    return (0 if v.ok else 1), v.text()


def test_the_good_folders_pass(good) -> None:
    for kind, folder in good.items():
        code, text = outcome(folder)
        assert code == 0, (kind, text)
        assert "schedule_as_planned: yes" in text and "checked_against: the planned scene" in text


@pytest.mark.parametrize("case", tc.CASES, ids=[c.name for c in tc.CASES])
def test_a_tampered_folder_fails_or_reports(good, tmp_path, case) -> None:
    folder = tc.make(case, good[case.good], tmp_path / case.name)
    code, text = outcome(folder)
    assert case.reason in text, (case.name, code, text)
    if case.deciding:
        assert code == (2 if case.layer == "input" else 1), (case.layer, text)
    _, planned = outcome(good[case.good])
    assert not (code == 0 and text == planned), "PASS with the planned figures"


@pytest.mark.parametrize("name", ["counts-jump", "start-row-cut", "units", "scene-bare-mesh", "allowed-contacts"])
def test_export_writes_no_header_for_a_tampered_folder(good, tmp_path, capsys, name) -> None:
    case = next(c for c in tc.CASES if c.name == name)
    folder = tc.make(case, good[case.good], tmp_path / name)
    header = tmp_path / "out" / "schedule.h"
    assert tendril(["schedule", "export", str(folder), "--out", str(header)]) in (1, 2)
    assert not header.exists()
    assert case.reason in capsys.readouterr().err


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(row=st.floats(0.05, 0.95), motor=st.integers(0, 8), size=st.integers(60, 3000), sign=st.sampled_from([-1, 1]))
def test_any_count_jump_fails(good, tmp_path, row, motor, size, sign) -> None:
    """A count moved by more than a step's rate allowance plus the neighbours' own step
    (200 counts/s x the rack plan's 0.1 s rows = 20 counts) is refused on its merits."""
    case = tc.Tamper("hyp", "rack", tc.edit_rows(tc._bump(row, motor, sign * size)), "")
    folder = tc.make(case, good["rack"], tmp_path / f"hyp-{row}-{motor}-{size}-{sign}")
    code, text = outcome(folder)
    assert code == 1 and ("rate limit allows" in text or "outside the position limits" in text), text
    assert "schedule_as_planned: no" in text


def test_an_edited_but_safe_schedule_is_checked_on_its_merits(good, tmp_path) -> None:
    """One count off in one row is within every limit: verify may pass it, but says it is not
    the schedule planned, and the header's schedule hash is the edited file's."""
    case = next(c for c in tc.CASES if c.name == "counts-one")
    folder = tc.make(case, good["rack"], tmp_path / "one")
    v = verify_folder(folder)
    assert v.facts["schedule_as_planned"].startswith("no:")
    import hashlib

    assert v.check.schedule_sha256 == hashlib.sha256((folder / "schedule.csv").read_bytes()).hexdigest()


def test_the_issue_units_case(good, tmp_path) -> None:
    """A mm STL planned with --units mm is recorded in mm and verified in mm (the figures
    are the plan's), and schedule.json's robot/plan hashes still hold."""
    plan = json.loads((good["mm"] / "plan.json").read_text())
    assert plan["scene"]["units"] == "mm" and plan["scene"]["units_from"] == "command-line"
    assert [f["role"] for f in plan["scene"]["files"]] == ["scene"]
    v = verify_folder(good["mm"])
    assert v.ok, v.text()
    assert v.facts["min_clearance_mm"] == plan["details"]["acceptance"]["min_clearance_mm"]
    assert v.facts["min_clearance_mm"] < 100.0                  # a wall about 50 mm away, not 700 m


def test_the_toml_record_lists_the_mesh(good) -> None:
    plan = json.loads((good["toml"] / "plan.json").read_text())
    roles = sorted(f["role"] for f in plan["scene"]["files"])
    assert roles == ["mesh", "scene"]


def test_another_scene_is_allowed_but_said_and_carried_into_the_header(good, tmp_path, capsys) -> None:
    """The issue's case: export --scene other.toml checks against another scene: the verdict
    says so, and the header records it (CHECKED_AGAINST_PLANNED_SCENE 0)."""
    other = tmp_path / "other.toml"
    other.write_text('format = "tendril-scene/1"\nunits = "m"\n\n[[objects]]\nid = "far_box"\nshape = "box"\n'
                     'size = [0.1, 0.1, 0.1]\nposition = [2.0, 2.0, 2.0]\n')
    folder = tmp_path / "copy"
    shutil.copytree(good["mm"], folder)
    header = tmp_path / "h" / "schedule.h"
    assert tendril(["verify", str(folder), "--scene", str(other)]) == 0
    said = capsys.readouterr().out
    assert f"the scene {other} given with --scene" in said
    assert tendril(["schedule", "export", str(folder), "--scene", str(other), "--out", str(header)]) == 0
    text = header.read_text()
    assert "#define TENDRIL_SCHEDULE_CHECKED_AGAINST_PLANNED_SCENE 0" in text
    assert "NOT the planned scene" in text and str(other) in text


@pytest.mark.parametrize("name", ["plan.json", "schedule.csv", "schedule.json", "report.html"])
def test_export_refuses_to_write_over_a_plan_file(good, tmp_path, name) -> None:
    folder = tmp_path / "copy"
    shutil.copytree(good["rack"], folder)
    before = (folder / name).read_bytes() if (folder / name).exists() else None
    assert tendril(["schedule", "export", str(folder), "--out", str(folder / name)]) == 2
    after = (folder / name).read_bytes() if (folder / name).exists() else None
    assert before == after


def test_a_batch_over_a_mm_mesh_records_and_verifies_in_mm(good, tmp_path) -> None:
    """The batch's worker plans through the same scene loading (planner.options.
    load_plan_scene): a kept plan folder of a mm mesh task records mm and verifies in mm."""
    from planner.batch.tasks import BatchTask, scene_fingerprint
    from planner.batch.worker import _plan_task
    from planner.heuristic.sequence import HeuristicOptions
    from planner.output.plan_folder import write_plan_folder
    from tendril_model.description import load_default_robot

    stl = str(good["mm"].parent / "wall_mm.stl")
    robot = load_default_robot()
    task = BatchTask(task_id="t0", scene=stl, scene_sha256=scene_fingerprint(stl), units="mm", base_pose=None,
                     method="heuristic", task="circumnutate", seed=0, dt=0.1, feature=None, engage_mm=0.0,
                     heuristic=HeuristicOptions(sections=("tip",), cycles=2), optimal=None,
                     robot=robot.to_json_dict(), robot_sha256=robot.sha256())
    res = _plan_task(task)
    assert res.ok, res.message
    folder = write_plan_folder(res, tmp_path / "kept", report=False, plots="none")
    assert json.loads((folder / "plan.json").read_text())["scene"]["units"] == "mm"
    v = verify_folder(folder)
    assert v.ok and v.facts["min_clearance_mm"] < 100.0, v.text()


@pytest.mark.parametrize("case", [c for c in tc.CASES if c.deciding], ids=[c.name for c in tc.CASES if c.deciding])
def test_the_independent_check_refuses_every_deciding_tamper(good, tmp_path, case) -> None:
    """The second checker (planner/independent/, no code shared with the acceptance path
    beyond the scene's file reading) refuses every case that changes what the robot would
    meet: as a FAIL, or as bad input (its own or the scene loader's one-line error)."""
    from planner.independent.check import check_folder
    from planner.independent.errors import IndependentInputError

    folder = tc.make(case, good[case.good], tmp_path / case.name)
    try:
        verdict = check_folder(folder)
    except (IndependentInputError, SceneInputError):
        return
    assert not verdict.ok, (case.name, verdict.text())


def test_the_independent_check_passes_the_good_folders(good) -> None:
    from planner.independent.check import check_folder

    for kind, folder in good.items():
        verdict = check_folder(folder)
        assert verdict.ok, (kind, verdict.text())
