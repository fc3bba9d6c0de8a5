"""``tendril calibrate`` with the statics and compression models, and ``--model auto``, on the
28 real measured rows of this robot (tests/data/shared/data/real/README.md: Wooten & Walker
2018, Table 4). No test here uses data a model generated itself: the models are judged on
measured tips they were not fitted to (contiguous held-out rows, blocked cross-validation),
and their derivatives against finite differences. Units: mm, N, N mm^2 in parameters.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from planner.cli.main import main
from tendril_model import load_default_robot, load_robot
from tendril_model.calibration import (
    CalibrationProblem,
    apply_options,
    default_parameters,
    load_measurements,
)

REAL = Path(__file__).resolve().parent / "data" / "shared" / "data" / "real" / "tip_circumnutation_fit.csv"
YAW = ["frame.yaw_deg=77"]          # near the kinematic fit's yaw: one start suffices


@pytest.mark.parametrize(("kind", "checks"), [
    ("statics", (("statics.tendon_stiffness_n", 1e-2), ("statics.tip.spring_preload_n", 1e-5),
                 ("middle.zero_length_mm", 1e-3), ("frame.yaw_deg", 1e-4))),
    ("compression", (("middle.compression_mm_per_mm", 1e-4), ("tip.extension_gain", 1e-5),
                     ("frame.yaw_deg", 1e-4))),
])
def test_model_jacobian_is_the_finite_difference_one_on_the_real_rows(kind, checks):
    """The Jacobian of the predicted tips (mm per display unit): the statics one by the
    implicit function theorem, the compression term's analytically."""
    data = load_measurements(REAL)
    params, notes = default_parameters(load_default_robot(), data, kind)
    params = apply_options(params, start=YAW)
    pr = CalibrationProblem(load_default_robot(), data, params, "right", notes, model_kind=kind)
    v = pr.start_values()
    v[pr.names.index("middle.zero_length_mm")] = 300.0      # off the bound, so both differences are valid
    _m, J = pr.evaluate(v, "right")
    for name, h in checks:
        i = pr.names.index(name)
        up, dn = v.copy(), v.copy()
        up[i] += h
        dn[i] -= h
        fd = (pr.predict(up, "right") - pr.predict(dn, "right")) / (2 * h)
        np.testing.assert_allclose(J[:, :, i], fd, atol=1e-5 * np.abs(fd).max() + 1e-9, err_msg=name)


def test_statics_on_the_real_rows_reports_both_models_and_writes_a_statics_robot(tmp_path, capsys):
    out, report = tmp_path / "fitted.toml", tmp_path / "fit.json"
    code = main(["calibrate", "--data", str(REAL), "--out", str(out), "--report", str(report), "--model",
                 "statics", "--holdout", "rows:22-28", "--handedness", "right", "--starts", "1", "--start", *YAW,
                 "--no-plot"])
    assert code == 0
    stdout = capsys.readouterr().out
    assert "kinematic: held out (7 rows)" in stdout and "statics: held out (7 rows)" in stdout
    r = json.loads(report.read_text())
    assert r["model"] == "statics" and set(r["comparison"]) == {"kinematic", "statics"}
    assert r["comparison"]["statics"]["rms_holdout_mm"] == r["rms_holdout_mm"]
    fitted = load_robot(out)
    assert fitted.statics.model == "statics"
    assert fitted.statics.tendon_stiffness_n == pytest.approx(r["parameters"]["statics.tendon_stiffness_n"],
                                                               rel=1e-6)
    # the expected prediction error travels with the robot, labelled held-out
    pe = fitted.prediction_error
    assert pe.kind == "held-out" and pe.model == "statics"
    np.testing.assert_allclose(np.array(pe.rms_m) * 1e3, r["rms_holdout_mm"], atol=1e-3)
    assert fitted.sections == load_default_robot().sections


def test_statics_frees_the_middle_the_tip_tendons_load():
    """Only the tip's motors move in the real rows, but the tip tendons run through the middle
    and load its spring: its statics parameters are free, its kinematic ones fixed."""
    data = load_measurements(REAL)
    params, _ = default_parameters(load_default_robot(), data, "statics")
    status = {p.name: p.free for p in params}
    assert status["statics.middle.spring_preload_n"] and status["statics.middle.bending_stiffness_n_mm2"]
    assert not status["middle.bending_gain"] and not status["statics.base.bending_stiffness_n_mm2"]


@pytest.fixture(scope="module")
def auto(tmp_path_factory):
    d = tmp_path_factory.mktemp("auto")
    out, report = d / "fitted.toml", d / "fit.json"
    code = main(["calibrate", "--data", str(REAL), "--out", str(out), "--report", str(report), "--no-plot"])
    return code, out, json.loads(report.read_text())


def test_auto_on_the_real_rows_is_no_worse_than_kinematic_on_any_axis(auto):
    code, _out, r = auto
    assert code == 0
    models = r["comparison"]
    assert set(models) == {"kinematic", "compression", "statics"}
    kin = np.array(models["kinematic"]["cross_validation"]["rms_xyz_mm"])
    chosen = np.array(models[r["chosen_model"]]["cross_validation"]["rms_xyz_mm"])
    assert np.all(chosen <= kin + 1e-9), (r["chosen_model"], chosen, kin)
    assert models["statics"]["cross_validation"]["rows"] == 28         # the statics CV is reported beside it
    assert "blocked cross-validation" in r["why"]
    for m in models.values():
        assert m["holdout_kind"] == "cross-validation" and m["forward_chaining"]["rows"] > 0


def test_auto_writes_its_blocked_cv_error_into_the_robot(auto):
    _code, out, r = auto
    pe = load_robot(out).prediction_error
    assert pe.kind == "blocked-cv" and pe.model == r["chosen_model"]
    np.testing.assert_allclose(np.array(pe.rms_m) * 1e3,
                               r["comparison"][r["chosen_model"]]["cross_validation"]["rms_xyz_mm"], atol=1e-3)


def test_validate_file_scores_what_holdout_rows_score(tmp_path, capsys):
    """``--validate`` on the last 7 real rows as a separate file gives the held-out RMS of
    ``--holdout rows:22-28`` on the whole file (two code paths, one answer)."""
    lines = REAL.read_text().splitlines()
    fit, val = tmp_path / "fit.csv", tmp_path / "val.csv"
    fit.write_text("\n".join(lines[:22]) + "\n")
    val.write_text("\n".join([lines[0], *lines[22:]]) + "\n")
    common = ["--model", "kinematic", "--handedness", "right", "--starts", "2", "--no-plot"]
    assert main(["calibrate", "--data", str(fit), "--validate", str(val), "--out", str(tmp_path / "a.toml"),
                 "--report", str(tmp_path / "a.json"), *common]) == 0
    assert main(["calibrate", "--data", str(REAL), "--holdout", "rows:22-28", "--out", str(tmp_path / "b.toml"),
                 "--report", str(tmp_path / "b.json"), *common]) == 0
    a, b = (json.loads((tmp_path / f"{k}.json").read_text()) for k in "ab")
    assert a["validation"]["rows"] == 7 and "held-out (--validate, 7 rows)" in capsys.readouterr().out
    np.testing.assert_allclose(a["validation"]["rms_xyz_mm"], b["rms_holdout_mm"], rtol=1e-3, atol=1e-3)
    e = np.array(a["validation"]["rms_xyz_mm"])
    assert a["validation"]["euclidean_rmse_mm"] == pytest.approx(float(np.sqrt(np.sum(e ** 2))), rel=1e-3)
