"""``tendril calibrate``: bad measurement files and options exit 2 with one clear line.

Each error names the file (or option), the row/column/field and what was expected, and
leaves nothing behind. Also: ``--counts`` reads encoder counts. Units: mm, counts, s.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from test_calibration import circumnutation, csv_text, standard_csv, synthetic, true_robot

from planner.cli.main import main
from tendril_model import TendrilModel, load_default_robot
from tendril_model.calibration import REQUIRED_COLUMNS

FAST = ["--starts", "1", "--handedness", "right", "--no-plot"]


@pytest.fixture(scope="module")
def good_text() -> str:
    return standard_csv()


def _one_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


def _run(tmp_path: Path, capsys, text: str | None, *extra: str) -> tuple[int, str]:
    data = tmp_path / "data.csv"
    if text is not None:
        data.write_text(text)
    code = main(["calibrate", "--model", "kinematic",
                          "--data", str(data), "--out", str(tmp_path / "fit.toml"),
                 "--report", str(tmp_path / "fit.json"), *extra])
    err = capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ([] if text is None else ["data.csv"])
    return code, err


def _edit_cell(text: str, row: int, column: str, value: str) -> str:
    lines = text.splitlines()
    header = lines[0].split(",")
    cells = lines[row].split(",")
    cells[header.index(column)] = value
    lines[row] = ",".join(cells)
    return "\n".join(lines) + "\n"


def test_missing_columns(tmp_path, capsys, good_text):
    lines = good_text.splitlines()
    cut = [",".join(line.split(",")[:-1]) for line in lines]        # drop tip_z_mm
    code, err = _run(tmp_path, capsys, "\n".join(cut) + "\n")
    line = _one_line(err)
    assert code == 2
    assert "data.csv" in line and "missing column" in line and "tip_z_mm" in line and "t_s,motor_0" in line


def test_nan_cell(tmp_path, capsys, good_text):
    code, err = _run(tmp_path, capsys, _edit_cell(good_text, 7, "motor_4", "nan"))
    line = _one_line(err)
    assert code == 2
    assert "data.csv: row 7 (line 8), column motor_4" in line and "finite number" in line and "'nan'" in line


def test_text_cell(tmp_path, capsys, good_text):
    code, err = _run(tmp_path, capsys, _edit_cell(good_text, 3, "tip_y_mm", "12.5mm"))
    line = _one_line(err)
    assert code == 2 and "row 3 (line 4), column tip_y_mm: expected a number (mm)" in line


def test_time_not_increasing(tmp_path, capsys, good_text):
    code, err = _run(tmp_path, capsys, _edit_cell(good_text, 5, "t_s", "1.5"))  # row 4 has t = 1.5 s
    line = _one_line(err)
    assert code == 2
    assert "row 5, column t_s: time must be strictly increasing" in line and "row 4 has 1.5 s" in line


def test_ragged_row(tmp_path, capsys, good_text):
    lines = good_text.splitlines()
    lines[10] += ",3.0"
    code, err = _run(tmp_path, capsys, "\n".join(lines) + "\n")
    line = _one_line(err)
    assert code == 2 and "row 10 (line 11): 14 fields; expected 13" in line


def test_fewer_rows_than_free_parameters(tmp_path, capsys, good_text):
    short = "\n".join(good_text.splitlines()[:6]) + "\n"            # 5 rows, 10 free parameters
    code, err = _run(tmp_path, capsys, short)
    line = _one_line(err)
    assert code == 2
    assert "data.csv: 5 rows to fit but 10 free parameters" in line and "at least as many rows" in line


def test_holdout_leaving_too_few_rows(tmp_path, capsys, good_text):
    code, err = _run(tmp_path, capsys, good_text, "--holdout", "rows:5-200")
    assert code == 2 and "4 rows to fit but 10 free parameters" in _one_line(err)


@pytest.mark.parametrize("spec,expect", [
    ("last:10", "unknown form; expected rows:A-B (1-based data rows, inclusive) or kfold:K"),
    ("rows:5", "unknown form"),
    ("kfold:1", "K must be within [2, 200]"),
    ("rows:0-3", "1 <= A <= B <= 200"),
    ("rows:30-500", "1 <= A <= B <= 200"),
    ("rows:1-200", "holds out every row"),
])
def test_bad_holdout(tmp_path, capsys, good_text, spec, expect):
    code, err = _run(tmp_path, capsys, good_text, "--holdout", spec)
    line = _one_line(err)
    assert code == 2 and f"--holdout {spec!r}" in line and expect in line


@pytest.mark.parametrize("extra,expect", [
    (["--free", "tip.stiffness"], "--free 'tip.stiffness': unknown parameter; expected one of base.bending_gain"),
    (["--fix", "frame.yaw_deg=north"], "--fix 'frame.yaw_deg=north': expected NAME=VALUE with a number in deg"),
    (["--fix", "middle.zero_length_mm=600"], "expected a value within [290, 502] mm"),
    (["--starts", "0"], "--starts 0: expected a positive number of starts"),
    (["--handedness", "both"], "invalid choice: 'both'"),
])
def test_bad_options(tmp_path, capsys, good_text, extra, expect):
    code, err = _run(tmp_path, capsys, good_text, *extra)
    assert code == 2 and expect in _one_line(err)


def test_missing_and_empty_files(tmp_path, capsys):
    code, err = _run(tmp_path, capsys, None)
    assert code == 2 and "data.csv: file not found (expected a measurement CSV" in _one_line(err)
    code, err = _run(tmp_path, capsys, "")
    assert code == 2 and "data.csv: empty file" in _one_line(err)
    code, err = _run(tmp_path, capsys, ",".join(REQUIRED_COLUMNS) + "\n0," + "0," * 11 + "0\n")
    assert code == 2 and "1 data row(s); expected at least 2" in _one_line(err)


def test_out_is_a_folder(tmp_path, capsys, good_text):
    (tmp_path / "data.csv").write_text(good_text)
    (tmp_path / "robot_dir").mkdir()
    code = main(["calibrate", "--model", "kinematic",
                          "--data", str(tmp_path / "data.csv"), "--out", str(tmp_path / "robot_dir"), *FAST])
    assert code == 2 and "is a folder; expected a robot description file" in _one_line(capsys.readouterr().err)


def test_counts_give_the_same_fit_as_millimetres(tmp_path):
    """Encoder counts (38.2 counts/mm in the default robot) read with --counts fit exactly like
    the same pay-out written in mm."""
    robot = true_robot()
    t, Q = circumnutation(TendrilModel(robot), cycles=1)
    payout_mm, tips = synthetic(robot, t, Q)
    counts = np.floor(payout_mm * np.array(load_default_robot().motors.counts_per_mm) + 0.5)
    reports = []
    for name, motors, flag in (("mm", counts / 38.2, []), ("counts", counts, ["--counts"])):
        (tmp_path / f"{name}.csv").write_text(csv_text(t, motors, tips))
        report = tmp_path / f"{name}.json"
        assert main(["calibrate", "--model", "kinematic",
                          "--data", str(tmp_path / f"{name}.csv"), "--out", str(tmp_path / f"{name}.toml"),
                     "--report", str(report), *FAST, *flag]) == 0
        reports.append(json.loads(report.read_text()))
    assert reports[1]["data"]["counts"] is True
    for key, value in reports[0]["parameters"].items():
        assert reports[1]["parameters"][key] == pytest.approx(value, rel=1e-6, abs=1e-4), key  # 1e-6 mm in the CSV
    assert max(reports[1]["rms_fit_mm"]) < 1.3


def test_outputs_must_not_overwrite_the_data(tmp_path, capsys, good_text):
    (tmp_path / "data.csv").write_text(good_text)
    code = main(["calibrate", "--model", "kinematic",
                          "--data", str(tmp_path / "data.csv"), "--out", str(tmp_path / "fit.toml"),
                 "--report", str(tmp_path / "data.csv"), *FAST])
    assert code == 2 and "--report" in (line := _one_line(capsys.readouterr().err)) and "is the --data file" in line
    assert (tmp_path / "data.csv").read_text() == good_text
