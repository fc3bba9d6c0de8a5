"""``tendril schedule export`` runs verify's acceptance first, creates missing folders, and
makes ``--name`` a C identifier (issue 11, parts 1 and 4)."""

from __future__ import annotations

import csv
import shutil
import subprocess
from pathlib import Path

import pytest

from planner.cli.main import main

PLAN = ["plan", "--method", "heuristic", "--task", "circumnutate", "--heuristic-sections", "tip",
        "--heuristic-cycles", "1", "--scene", "builtin:iss-rack", "--quiet", "--no-report"]


@pytest.fixture(scope="module")
def plan_dir(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("export") / "p"
    assert main([*PLAN, "--out", str(out)]) == 0
    return out


def _copy(plan_dir: Path, tmp_path: Path) -> Path:
    return Path(shutil.copytree(plan_dir, tmp_path / "copy"))


def test_header_for_a_dashed_name_compiles_into_missing_folders(plan_dir, tmp_path, capsys):
    d = _copy(plan_dir, tmp_path)
    header = tmp_path / "sketch" / "include" / "schedule.h"
    assert main(["schedule", "export", str(d), "--name", "my-robot", "--out", str(header)]) == 0
    assert "verify: PASS" in capsys.readouterr().out
    text = header.read_text()
    assert "#define MY_ROBOT_H" in text and "my_robot_counts" in text
    assert shutil.which("gcc") is not None, "gcc is required to check the C header"
    prog = tmp_path / "main.c"
    prog.write_text('#include <stdio.h>\n#include "schedule.h"\n'
                    "int main(void) { printf(\"%d %d\\n\", MY_ROBOT_STEPS, (int)my_robot_counts[0][0]); return 0; }\n")
    exe = tmp_path / "prog"
    subprocess.run(["gcc", "-std=c99", "-Wall", "-Werror", "-I", str(header.parent), str(prog), "-o", str(exe)],
                   check=True, capture_output=True)
    steps, first = subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout.split()
    with open(d / "schedule.csv", newline="") as fh:
        rows = list(csv.reader(fh))[1:]
    assert int(steps) == len(rows) and int(first) == int(rows[0][2])


def test_a_schedule_verify_rejects_gets_no_header(plan_dir, tmp_path, capsys):
    d = _copy(plan_dir, tmp_path)
    lines = (d / "schedule.csv").read_text().splitlines()
    parts = lines[3].split(",")
    parts[8] = str(int(parts[8]) + 5000)  # motor_6 jumps far beyond its rate limit
    lines[3] = ",".join(parts)
    (d / "schedule.csv").write_text("\n".join(lines) + "\n")
    assert main(["schedule", "export", str(d)]) == 1
    err = capsys.readouterr().err
    assert "fails verification" in err and "motor_6" in err and "rate limit" in err
    assert not (d / "schedule.h").exists()


@pytest.mark.parametrize("name", ["3robot", "int", "---"])
def test_a_name_that_cannot_be_a_c_identifier_is_refused(plan_dir, tmp_path, capsys, name):
    d = _copy(plan_dir, tmp_path)
    assert main(["schedule", "export", str(d), f"--name={name}"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--name" in err and "C identifier" in err
    assert not (d / "schedule.h").exists()


def test_a_folder_without_a_schedule_is_exit_2(plan_dir, tmp_path, capsys):
    d = _copy(plan_dir, tmp_path)
    (d / "schedule.csv").unlink()
    assert main(["schedule", "export", str(d)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "no schedule.csv" in err and "'ok'" in err
