"""``tendril calibrate`` end to end: printed table, JSON report, plot, the fitted robot file,
and planning + verifying with it. Units: mm, deg, s in files; SI in the model.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import re
import tomllib
from collections import Counter
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from test_calibration import NOISE_MM, standard_csv

from planner.cli.main import main
from tendril_model import TendrilModel, load_default_robot, load_robot
from tendril_model.description import default_robot_text

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _main(args: list[str]) -> tuple[int, str]:
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = main(args)
    return code, buf.getvalue()


@pytest.fixture(scope="module")
def run(tmp_path_factory) -> SimpleNamespace:
    d = tmp_path_factory.mktemp("calibrate")
    data = d / "cycles.csv"
    data.write_text(standard_csv())
    out, report = d / "fitted.toml", d / "fit.json"
    code, stdout = _main(["calibrate", "--model", "kinematic",
                          "--data", str(data), "--out", str(out), "--holdout", "rows:101-200",
                          "--report", str(report)])
    return SimpleNamespace(dir=d, data=data, out=out, report=report, code=code, stdout=stdout,
                           json=json.loads(report.read_text()) if report.exists() else None)


def test_prints_parameters_and_rms_on_fit_and_holdout_rows(run):
    assert run.code == 0, run.stdout
    s = run.stdout
    assert re.search(r"middle\.bending_gain\s+0\.6\d+\s+0\.00\d+\s+free", s), s
    assert re.search(r"base\.bending_gain\s+1\.0000\s+-\s+fixed \(section did not move\)", s), s
    assert "RMS per axis (mm)" in s
    fit = re.search(r"fit \(100 rows\)\s+([\d.]+)\s+([\d.]+)\s+([\d.]+)", s)
    held = re.search(r"held out \(100 rows\)\s+([\d.]+)\s+([\d.]+)\s+([\d.]+)", s)
    assert fit and held, s
    np.testing.assert_allclose([float(x) for x in fit.groups()], run.json["rms_fit_mm"], atol=5e-4)
    np.testing.assert_allclose([float(x) for x in held.groups()], run.json["rms_holdout_mm"], atol=5e-4)
    assert "warnings:" in s and ("cannot be told apart" in s or "trade off" in s)


def test_report_has_the_contract_keys(run):
    r = run.json
    assert len(r["rms_fit_mm"]) == 3 and len(r["rms_holdout_mm"]) == 3
    assert max(r["rms_holdout_mm"]) < 1.3 * NOISE_MM
    assert r["n_fit"] == 100 and r["n_holdout"] == 100
    assert r["parameters"]["tip.bending_gain"] == pytest.approx(0.7, abs=3 * r["standard_errors"]["tip.bending_gain"])
    assert set(r["standard_errors"]) == {n for n, st in r["status"].items() if st == "free"}
    assert r["status"]["time_offset_s"] == "fixed (default)" and r["units"]["frame.yaw_deg"] == "deg"
    assert r["data_sha256"] == hashlib.sha256(run.data.read_bytes()).hexdigest()
    assert r["handedness"] == "right" and len(r["starts"]) == 16 and 1 <= r["starts_at_best"] <= 16
    assert r["robot_out"]["sha256"] == load_robot(run.out).sha256()
    assert r["holdout"]["folds"][0]["rows"] == [101, 200]


def test_plot_is_written_next_to_the_report(run):
    png = run.dir / "fit.png"
    assert png.read_bytes()[:8] == PNG_MAGIC and png.stat().st_size > 20_000
    assert json.loads(run.report.read_text())["plot"] == str(png)


def test_fitted_robot_loads_with_the_fitted_values(run):
    robot = load_robot(run.out)
    assert robot.sha256() != load_default_robot().sha256()
    params = run.json["parameters"]
    for name in ("middle", "tip"):
        cal = robot.section(name).calibration
        assert cal.bending_gain == pytest.approx(params[f"{name}.bending_gain"], rel=1e-6)
        assert cal.extension_gain == pytest.approx(params[f"{name}.extension_gain"], rel=1e-6)
        assert cal.zero_length_m * 1e3 == pytest.approx(params[f"{name}.zero_length_mm"], rel=1e-6)
        assert cal.bending_gain_slope_per_m == 0.0
    assert robot.section("base").calibration == load_default_robot().section("base").calibration
    fit = tomllib.loads(run.out.read_text())["calibration_fit"]
    assert fit["data_sha256"] == run.json["data_sha256"] and fit["holdout"] == "rows:101-200"
    assert fit["frame_yaw_deg"] == pytest.approx(params["frame.yaw_deg"], rel=1e-6)
    assert fit["rms_holdout_mm"] == pytest.approx(run.json["rms_holdout_mm"], abs=1e-4)


def test_fitted_robot_keeps_the_base_file_and_its_comments(run):
    """Edited in place: every line of the built-in file survives except the replaced
    calibration values, which carry a 'fitted' comment instead."""
    base = default_robot_text().splitlines()
    out = run.out.read_text().splitlines()
    removed = Counter(base) - Counter(out)
    added = Counter(out) - Counter(base)
    assert sorted(removed.elements()) == sorted(["bending_gain = 1.0"] * 2 + ["extension_gain = 1.0"] * 2 + [
        "zero_length_mm = 290.0          # paper: zero reference = fully compressed", "zero_length_mm = 98.0"])
    fitted = [line for line in added.elements() if "# fitted by tendril calibrate: +- " in line]
    assert len(fitted) == 6
    assert all(re.match(r"^(bending_gain|extension_gain|zero_length_mm) = [\d.]+ +# fitted", x) for x in fitted)
    assert [line for line in base if "ASSUMED" in line] == [line for line in out if "ASSUMED" in line]
    assert out[:40] == base[:40]                    # the head of the file is untouched


def test_plan_and_verify_use_the_fitted_bend(run, tmp_path):
    """The heuristic plan on the fitted robot shows the fitted tip gain times the geometric bend
    of the same tendon lengths; ``verify`` passes on the plan folder."""
    plan_dir = tmp_path / "plan"
    code, stdout = _main(["plan", "--method", "heuristic", "--task", "circumnutate", "--heuristic-sections", "tip",
                          "--scene", "builtin:iss-rack", "--heuristic-cycles", "3", "--quiet", "--no-report",
                          "--robot", str(run.out), "--out", str(plan_dir)])
    assert code == 0, stdout
    plan = json.loads((plan_dir / "plan.json").read_text())
    assert plan["robot"]["calibration_fit"]["data_sha256"] == run.json["data_sha256"]
    q = np.array(plan["section_q"])                                   # (K, 3, 3), mm and rad
    geometric = TendrilModel(load_default_robot())                     # gains 1: the bend the tendons make
    q_geom = geometric.evaluate(geometric.q_from_lengths, np.array(plan["tendon_length_mm"]) * 1e-3)[0]
    bend_plan = np.hypot(q[:, 2, 1], q[:, 2, 2])
    bend_geom = np.hypot(q_geom[:, 7], q_geom[:, 8])
    moving = bend_geom > 0.05
    assert moving.sum() > 50
    gain = run.json["parameters"]["tip.bending_gain"]
    np.testing.assert_allclose(bend_plan[moving] / bend_geom[moving], gain, rtol=1e-5)
    assert abs(gain - 1.0) > 0.2
    code, stdout = _main(["verify", str(plan_dir)])
    assert code == 0 and "PASS" in stdout, stdout


def test_a_failing_run_leaves_an_existing_out_untouched(run, tmp_path, capsys):
    out = tmp_path / "robot.toml"
    out.write_text("# my robot\n")
    report = tmp_path / "fit.json"
    args = ["calibrate", "--model", "kinematic",
                          "--data", str(run.data), "--out", str(out), "--report", str(report)]
    assert main([*args, "--holdout", "kfold:x"]) == 2
    # a fit whose values make an invalid robot (zero length 200 mm and extension gain 0.05 give a
    # negative geometric length): the job ran, the result is refused, exit 1
    code = main([*args, "--starts", "1", "--handedness", "right",
                 "--fix", "tip.zero_length_mm=200,tip.extension_gain=0.05"])
    err = capsys.readouterr().err
    assert code == 1
    assert "the fitted values do not make a valid robot description" in err and "sections[2].tip" in err
    assert out.read_text() == "# my robot\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["robot.toml"]   # no report, plot or temporaries


def test_kfold_and_no_holdout_through_the_cli(run, tmp_path):
    fast = ["--starts", "2", "--handedness", "right"]
    out = tmp_path / "k.toml"
    code, stdout = _main(["calibrate", "--model", "kinematic",
                          "--data", str(run.data), "--out", str(out), "--holdout", "kfold:4",
                          "--report", str(tmp_path / "k.json"), *fast])
    assert code == 0, stdout
    r = json.loads((tmp_path / "k.json").read_text())
    assert r["n_fit"] == 200 and r["n_holdout"] == 200 and len(r["holdout"]["folds"]) == 4
    assert max(r["rms_holdout_mm"]) < 1.3 * NOISE_MM
    assert re.search(r"cross-validated \(200 rows\)", stdout)
    code, stdout = _main(["calibrate", "--model", "kinematic",
                          "--data", str(run.data), "--out", str(tmp_path / "plain.toml"), *fast])
    assert code == 0 and "held out" in stdout and "(none:" in stdout
    assert (tmp_path / "plain.png").read_bytes()[:8] == PNG_MAGIC      # no report: the plot sits next to --out
    assert "rms_holdout_mm" not in tomllib.loads((tmp_path / "plain.toml").read_text())["calibration_fit"]


def test_refitting_a_fitted_robot_replaces_its_fit_table(run, tmp_path):
    out = tmp_path / "again.toml"
    code, _ = _main(["calibrate", "--model", "kinematic",
                          "--data", str(run.data), "--out", str(out), "--robot", str(run.out),
                     "--starts", "1", "--handedness", "right", "--no-plot"])
    assert code == 0
    text = out.read_text()
    assert text.count("[calibration_fit]") == 1
    assert tomllib.loads(text)["calibration_fit"]["base_robot"] == str(run.out)
    assert not Path(tmp_path / "again.png").exists()
