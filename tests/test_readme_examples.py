"""The README's "Using it" commands, run as written in a temporary folder (the repository's
tests/data reachable at the same relative path), each checked for what the README says it
gives. The 100-scene batch runs on one scene; its README line is parsed as written."""

from __future__ import annotations

import json
import os
import shlex
from pathlib import Path

import pytest

from planner.cli.main import build_parser, main
from tendril_model.description import default_robot_text

ROOT = Path(__file__).resolve().parents[1]
PREFIX = ".venv/bin/tendril"


def readme_commands() -> list[list[str]]:
    """The ``tendril`` command lines of README's "Using it" section, comments dropped."""
    text = (ROOT / "README.md").read_text()
    section = text.split("## Using it\n", 1)[1].split("\n## ", 1)[0]
    lines = [ln.strip() for ln in section.splitlines() if ln.strip().startswith(PREFIX)]
    return [shlex.split(ln, comments=True)[1:] for ln in lines]


def _expand_optional(argv: list[str]) -> list[list[str]]:
    """``robot show [--robot F] [--json]`` -> without, and with each bracketed part."""
    plain = " ".join(argv).replace("[", "\0").replace("]", "\0").split("\0")
    base = plain[0].split()
    parts = [p.split() for p in plain[1:] if p.strip()]
    return [base] + [base + p for p in parts] + [base + [a for p in parts for a in p]]


@pytest.fixture(scope="module")
def workdir(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("readme")
    (d / "tests").mkdir()
    os.symlink(ROOT / "tests" / "data", d / "tests" / "data")
    (d / "my_robot.toml").write_text(default_robot_text())
    return d


@pytest.fixture()
def in_workdir(workdir, monkeypatch):
    monkeypatch.chdir(workdir)
    return workdir


def test_the_readme_lists_these_commands():
    heads = [" ".join(c[:2]) if c[0] in ("scene", "schedule", "robot") else c[0] for c in readme_commands()]
    assert heads == ["plan", "plan", "plan", "compare", "verify", "schedule export", "simulate", "scene build", "plan",
                     "scene info", "plan", "robot show", "calibrate", "plan", "batch"]


def test_readme_commands_write_only_under_out():
    """Every file a README line writes (--out, --report) is under out/ (git-ignored), so the
    commands leave nothing untracked in the repository root."""
    for argv in readme_commands():
        for flag in ("--out", "--report"):
            if flag in argv:
                assert argv[argv.index(flag) + 1].startswith("out/"), argv
    assert "out/" in (ROOT / ".gitignore").read_text().split()


def test_every_readme_line_parses_as_written():
    parser = build_parser()
    for argv in readme_commands():
        for variant in (_expand_optional(argv) if "[" in " ".join(argv) else [argv]):
            parser.parse_args(variant)  # argparse exits (SystemExit) on a line it cannot parse


def _run(argv: list[str], capsys) -> tuple[int, str, str]:
    code = main(argv)
    out = capsys.readouterr()
    return code, out.out, out.err


def test_plans_verify_and_export(in_workdir, capsys):
    cmds = readme_commands()
    code, out, _ = _run(cmds[0], capsys)  # optimal attach
    assert code == 0 and "optimal attach: ok" in out
    assert (in_workdir / "out/attach/schedule.csv").exists() and (in_workdir / "out/attach/report.html").exists()
    code, out, _ = _run(cmds[2], capsys)  # the heuristic staircase on the tip
    assert code == 0 and "heuristic circumnutate: ok" in out
    code, out, _ = _run(cmds[4], capsys)  # verify
    assert code == 0 and "verify: PASS" in out
    code, out, _ = _run(cmds[5], capsys)  # schedule export into a folder that does not exist yet
    assert code == 0 and "#define TENDRIL_SCHEDULE_STEPS" in (in_workdir / "out/sketch/schedule.h").read_text()
    code, out, _ = _run(cmds[6], capsys)  # simulate with a snapped tendon: a controlled stop, exit 1
    assert code == 1 and "fault snap: controlled-stop (slack)" in out and "as documented" in out
    assert json.loads((in_workdir / "out/attach/simulation.json").read_text())["final_state"] == "controlled-stop"


def test_the_fatrop_plan(in_workdir, capsys):
    code, out, _ = _run(readme_commands()[1], capsys)
    assert code == 0 and "optimal attach: ok" in out
    plan = json.loads((in_workdir / "out/fatrop/plan.json").read_text())
    assert plan["details"]["scp"]["solver"] == "fatrop" and plan["options"]["problem"]["solver"] == "fatrop"
    code, out, _ = _run(["verify", "out/fatrop"], capsys)
    assert code == 0 and "verify: PASS" in out


def test_compare(in_workdir, capsys):
    code, out, _ = _run(readme_commands()[3], capsys)
    assert code == 0
    assert {"optimal", "heuristic", "comparison.json"} <= {p.name for p in (in_workdir / "out/cmp").iterdir()}


def test_scene_and_robot_commands(in_workdir, capsys):
    cmds = readme_commands()
    code, out, _ = _run(cmds[7], capsys)
    assert code == 0 and (in_workdir / "out/rack7.glb").stat().st_size > 0
    code, out, _ = _run(cmds[8], capsys)  # the exported rack plans (its base pose travelled with it)
    assert code == 0 and "optimal attach: ok" in out
    assert json.loads((in_workdir / "out/rack7/plan.json").read_text())["attachment"]["feature"] == "entry_bar"
    code, out, _ = _run(cmds[9], capsys)
    assert code == 0 and "objects: 7" in out
    code, out, _ = _run(cmds[10], capsys)  # a MotionBenchMaker scene with a rail, placed automatically
    assert code == 0 and "optimal attach: ok" in out
    assert json.loads((in_workdir / "out/rail/plan.json").read_text())["scene"]["base_pose_from"] == "auto"
    for variant in _expand_optional(cmds[11]):
        code, out, _ = _run(variant, capsys)
        assert code == 0
        if "--json" in variant:
            assert json.loads(out)["motors"]["counts_per_mm"][0] == 38.2
        else:
            assert "counts/mm  [ASSUMED" in out


def test_calibrate_then_plan_with_the_fitted_robot(in_workdir, capsys):
    cmds = readme_commands()
    code, out, _ = _run(cmds[12], capsys)  # the real sample set of tests/data/shared/data/real
    assert code == 0 and "RMS per axis" in out
    assert (in_workdir / "out/robot_cal.toml").exists() and (in_workdir / "out/cal.json").exists()
    code, out, _ = _run(cmds[13], capsys)
    assert code == 0 and "optimal attach: ok" in out


def test_robot_show_toml_gives_a_file_to_edit(in_workdir, capsys):
    code, out, _ = _run(["robot", "show", "--toml"], capsys)
    assert code == 0 and out == default_robot_text()  # the file itself, ASSUMED comments and all
    (in_workdir / "edited.toml").write_text(out.replace('name = "wooten-walker-2018"', 'name = "mine"'))
    code, out, _ = _run(["robot", "show", "--robot", "edited.toml"], capsys)
    assert code == 0 and "robot mine" in out


def test_batch_on_a_smaller_range(in_workdir, capsys):
    argv = readme_commands()[14]
    assert argv[argv.index("--scenes") + 1] == "iss-rack:0-99"
    small = [a if a != "iss-rack:0-99" else "iss-rack:0" for a in argv] + ["--workers", "1", "--quiet"]
    code, out, _ = _run(small, capsys)
    assert code == 0 and "2 tasks" in out
    batch = in_workdir / "out/batch"
    assert {"results.csv", "batch.json", "summary.json"} <= {p.name for p in batch.iterdir()}
    assert not (batch / ".batch.lock").exists()
