"""Every output location is checked before any work starts (issue 11, part 4): missing parent
folders are created, a location that cannot be written (a read-only or virtual file system:
/proc and /sys refuse new files even to root) is refused with exit 2 and one line, and
outputs get the user's normal permissions (the umask), not tempfile's private 0600/0700."""

from __future__ import annotations

import os
import stat
from pathlib import Path

import pytest

from planner.cli.main import main

UNWRITABLE = ("/proc/tendril-test/out", "/sys/tendril-test/out")
PLAN = ["plan", "--method", "heuristic", "--task", "circumnutate", "--heuristic-sections", "tip",
        "--heuristic-cycles", "1", "--scene", "builtin:iss-rack", "--quiet"]


def _one_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err and "internal error" not in err
    return lines[0]


def _mode(path: Path) -> int:
    return stat.S_IMODE(path.stat().st_mode)


@pytest.fixture()
def umask_027():
    old = os.umask(0o027)
    yield 0o027
    os.umask(old)


@pytest.mark.parametrize("where", UNWRITABLE)
@pytest.mark.parametrize("command", [
    [*PLAN, "--out", "{}"],
    ["compare", "--task", "circumnutate", "--heuristic-sections", "tip", "--quiet", "--out", "{}"],
    ["scene", "build", "--seed", "1", "--out", "{}/rack.toml"],
    ["schedule", "export", "{plan}", "--out", "{}/schedule.h"],
    ["calibrate", "--data", "{data}", "--out", "{}/robot.toml"],
    ["calibrate", "--data", "{data}", "--out", "{tmp}/robot.toml", "--report", "{}/cal.json"],
    ["batch", "--scenes", "iss-rack:0", "--task", "circumnutate", "--scheduler", "tcp://127.0.0.1:1",
     "--out", "{}"],
], ids=["plan", "compare", "scene-build", "schedule-export", "calibrate-out", "calibrate-report", "batch"])
def test_an_unwritable_output_is_refused_at_once(tmp_path, capsys, monkeypatch, where, command, fake_plan):
    data = tmp_path / "meas.csv"
    data.write_text("t_s," + ",".join(f"motor_{m}" for m in range(9)) + ",tip_x_mm,tip_y_mm,tip_z_mm\n")
    argv = [a.replace("{plan}", str(fake_plan)).replace("{data}", str(data)).replace("{tmp}", str(tmp_path))
            .replace("{}", where) for a in command]
    import planner.methods

    def no_planning(*_a, **_k):
        raise AssertionError("planned before the output location was checked")

    monkeypatch.setattr(planner.methods, "plan", no_planning)  # refused before planning, not after
    assert main(argv) == 2
    line = _one_line(capsys.readouterr().err)
    assert where in line and ("--out" in line or "--report" in line)
    assert "cannot write" in line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["meas.csv"]


@pytest.fixture()
def fake_plan(tmp_path) -> Path:
    """A folder with plan.json and schedule.csv: enough to pass the checks before verification."""
    d = tmp_path.parent / f"{tmp_path.name}-plan"
    d.mkdir()
    (d / "plan.json").write_text('{"format": "tendril-plan/1", "status": "ok"}\n')
    (d / "schedule.csv").write_text("step,t_s," + ",".join(f"motor_{m}" for m in range(9)) + "\n")
    return d


def test_a_file_in_the_way_of_a_parent_folder_is_refused(tmp_path, capsys):
    (tmp_path / "file").write_text("mine\n")
    assert main(["scene", "build", "--out", str(tmp_path / "file" / "rack.toml")]) == 2
    line = _one_line(capsys.readouterr().err)
    assert "--out" in line and "is a file" in line
    assert (tmp_path / "file").read_text() == "mine\n"


def test_plan_folder_and_files_follow_the_umask(tmp_path, umask_027):
    out = tmp_path / "new" / "deeper" / "p"  # missing parents are created
    assert main([*PLAN, "--out", str(out), "--plots", "wait"]) == 0
    assert _mode(out) == 0o750
    assert _mode(out.parent) == 0o750
    files = [p for p in out.iterdir()]
    assert {"plan.json", "schedule.csv", "report.html", "tip_trace_top.png"} <= {p.name for p in files}
    assert {p.name: _mode(p) for p in files} == {p.name: 0o640 for p in files}
    assert not [p for p in out.parent.iterdir() if p.name.startswith(".")]  # no temporaries left


def test_scene_file_follows_the_umask_and_parents_are_created(tmp_path, umask_027):
    out = tmp_path / "scenes" / "rack7.toml"
    assert main(["scene", "build", "--preset", "iss-rack", "--seed", "7", "--out", str(out)]) == 0
    assert _mode(out) == 0o640
    assert sorted(p.name for p in out.parent.iterdir()) == ["rack7.toml"]


def test_atomic_writes_follow_the_umask(tmp_path, umask_027):
    from planner.output.atomic import write_files_atomic, write_text_atomic

    write_text_atomic(tmp_path / "a" / "x.txt", "x\n")
    write_files_atomic([(tmp_path / "b" / "y.bin", b"y")])
    assert _mode(tmp_path / "a" / "x.txt") == 0o640 and _mode(tmp_path / "b" / "y.bin") == 0o640
