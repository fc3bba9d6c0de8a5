"""``tendril calibrate`` with the statics and compression models, and ``--model auto``, on the
28 real measured rows of this robot (tests/data/shared/data/real/README.md: Wooten & Walker
2018, Table 4). No test here uses data a model generated itself: the models are judged on
measured tips they were not fitted to (contiguous held-out rows, blocked cross-validation),
and their derivatives against finite differences. Units: mm, N, N mm^2 in parameters.
"""

from __future__ import annotations

import json
import tomllib
from dataclasses import replace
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


def test_statics_frees_the_sections_the_tip_tendons_load():
    """Only the tip's motors move in the real rows, but the tip tendons run through the middle
    and the base and load them: their statics parameters are free (the middle's spring too),
    their kinematic ones fixed."""
    data = load_measurements(REAL)
    params, _ = default_parameters(load_default_robot(), data, "statics")
    status = {p.name: p.free for p in params}
    assert status["statics.middle.spring_preload_n"] and status["statics.middle.bending_stiffness_n_mm2"]
    assert status["statics.base.bending_stiffness_n_mm2"]
    assert not status["middle.bending_gain"] and not status["base.bending_gain"]


def test_statics_springs_must_still_push_at_the_sections_maximum_length():
    """The springs extend a section (docs/model.md §1) up to its rated maximum, so a fitted
    preload is at least rate x (length_max - length_min): middle 0.175/12 N/mm x 212 mm, tip
    0.403/7 N/mm x 110 mm (Table 1 and 2, the robot file's counts). On the real rows the fit
    would go below it (the data alone prefer a tip spring that runs out 10 mm past them)."""
    data = load_measurements(REAL)
    params, _ = default_parameters(load_default_robot(), data, "statics")
    lower = {p.name: p.lower for p in params}
    assert lower["statics.middle.spring_preload_n"] == pytest.approx(0.175 / 12 * 212, rel=1e-9)
    assert lower["statics.tip.spring_preload_n"] == pytest.approx(0.403 / 7 * 110, rel=1e-9)
    assert all(p.lower <= p.value <= p.upper for p in params)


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
    assert set(models) == {"kinematic", "compression", "statics",
                           "kinematic+timing", "compression+timing", "statics+timing"}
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
    assert pe.kind == "blocked-cv" and pe.model == r["chosen_model"] and pe.robot_model_reproduces_fit is True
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


def test_auto_fixes_the_zero_length_the_frame_offset_cannot_be_told_from(auto):
    """The tip's zero length and the frame z offset move the tip alike along z (correlation
    about -1): the compression model has the zero length fixed at the robot file's value (98 mm,
    a tie on blocked CV goes to the smaller parameterisation)."""
    _code, _out, r = auto
    model = r["comparison"]["compression"]
    fixed = {t["parameter"]: t for t in model["regularised"]}
    assert fixed["tip.zero_length_mm"]["how"] == "fixed" and fixed["tip.zero_length_mm"]["mean"] == 98.0
    assert "frame.z_mm" in {p["parameter"] for p in fixed["tip.zero_length_mm"]["trades_off_with"]}
    steps = {s["parameter"]: s for s in model["trade_offs"]["steps"]}
    assert set(steps) >= {"tip.zero_length_mm", "tip.extension_gain"}
    for s in steps.values():     # the rule as stated: smallest total, ties (0.01 mm) to fixed, then prior
        tot = {k: float(np.sqrt(np.sum(np.square(v)))) for k, v in s["cv_rms_mm"].items()}
        tied = [k for k in ("fixed", "prior", "plain") if tot[k] <= min(tot.values()) + 0.01]
        assert s["chosen"] == tied[0], s
    # the design-value prior on the tip's extension gain predicts worse than the data alone: not kept
    assert steps["tip.extension_gain"]["chosen"] == "plain"
    ext = steps["tip.extension_gain"]["cv_rms_mm"]
    assert np.sum(np.square(ext["prior"])) > np.sum(np.square(ext["plain"]))
    # the model's CV is the last step's kept variant's
    last = list(steps.values())[-1]
    np.testing.assert_allclose(model["cross_validation"]["rms_xyz_mm"], last["cv_rms_mm"][last["chosen"]],
                               atol=1e-3)


def test_auto_writes_a_robot_that_reproduces_the_chosen_fit_with_its_timing(auto):
    """The written robot, read back, predicts the chosen fit's tips (the run checks it and
    reports the largest difference); a timing variant writes its fitted time offset."""
    _code, out, r = auto
    assert 0.0 <= r["robot_out_reproduces_fit_mm"] <= 1e-3
    doc = tomllib.loads(out.read_text())
    assert doc["calibration"]["model"] == r["chosen_model"]
    if r["chosen_model"].endswith("+timing"):
        assert r["status"]["time_offset_s"] == "free (timing variant)"
        assert doc["calibration_fit"]["time_offset_s"] == pytest.approx(r["parameters"]["time_offset_s"], rel=1e-6)


def test_timing_variants_are_left_out_when_the_user_sets_the_time_offset():
    import argparse

    from planner.cli.calibrate_run import _candidates

    def labels(**kw):
        args = argparse.Namespace(free=None, fix=None, start=None, **{})
        for k, v in kw.items():
            setattr(args, k, v)
        return [c[0] for c in _candidates(args)]

    assert labels() == ["kinematic", "compression", "statics", "kinematic+timing", "compression+timing",
                        "statics+timing"]
    for kw in ({"fix": ["time_offset_s=0.2"]}, {"free": ["tip.bending_gain_per_mm, time_offset_s"]},
               {"start": ["time_offset_s=-0.5"]}):
        assert labels(**kw) == ["kinematic", "compression", "statics"], kw


def test_auto_reports_the_paired_fold_spread_of_the_axis_a_model_loses(auto):
    """kinematic+timing loses to kinematic on z; the reason gives the paired per-fold difference
    and its standard error, recomputed here from the per-fold RMS in the report."""
    _code, _out, r = auto
    folds = {k: np.array([f["rms_xyz_mm"] for f in m["cv_folds"]]) for k, m in r["comparison"].items()}
    assert all(len(f) == 4 for f in folds.values())
    d = folds["kinematic+timing"][:, 2] - folds["kinematic"][:, 2]
    assert d.mean() > 0
    se = d.std(ddof=1) / 2.0
    assert f"per-fold difference {d.mean():+.2f} +- {se:.2f} mm s.e. over 4 folds" in r["why"]


def test_auto_does_not_choose_a_robot_that_cannot_hold_its_zero_reference(auto):
    """On the real rows the statics fits predict x and y best, but their springs (tip 6.33 N,
    middle 3.09 N at their reach bounds) leave the middle's tendons pushing at the zero reference
    that every schedule starts from: not chosen, and the reason says which tendon and how hard.
    The statics inverse itself is tests/test_statics_plan.py's; here its verdict on the robot the
    candidate would write is recomputed from that robot's closed-form holding tensions."""
    _code, _out, r = auto
    assert r["chosen_model"] not in ("statics", "statics+timing")
    for k in ("statics", "statics+timing"):
        assert f"{k} (" in r["why"] and "cannot hold the zero reference" in r["why"]
    assert "tendon 3 (middle, motor 3) would have to push" in r["why"]
    # the axial balance of the straight robot at the zero reference: the tip tendons hold the tip
    # stack's push F0_t and press it on the middle stack, whose push is F0_m; the middle's three
    # tendons carry (F0_m - F0_t) / 3. Both preloads sit at their reach bounds on these rows.
    f0_m, f0_t = 0.175 / 12 * 212, 0.403 / 7 * 110
    assert f"would have to push at knot 0 ({(f0_m - f0_t) / 3:.3g} N" in r["why"]


def test_validate_applies_the_fitted_timing_to_the_validation_files_own_samples(tmp_path):
    """With the time offset fitted (what the timing variants do), ``--validate`` on the last 7
    real rows as a separate file scores what the same fitted values predict for rows 22-28 of
    the whole file (each validation row at its own file's interpolated pay-out; the last row
    clamped in both). Without the offset the rows score differently: it is not a no-op."""
    lines = REAL.read_text().splitlines()
    fit, val = tmp_path / "fit.csv", tmp_path / "val.csv"
    fit.write_text("\n".join(lines[:22]) + "\n")
    val.write_text("\n".join([lines[0], *lines[22:]]) + "\n")
    common = ["--model", "compression", "--handedness", "right", "--starts", "2", "--no-plot",
              "--start", "frame.yaw_deg=77"]
    out = {}
    for name, extra in {"timed": ["--free", "time_offset_s"], "untimed": []}.items():
        assert main(["calibrate", "--data", str(fit), "--validate", str(val), *extra, "--out",
                     str(tmp_path / f"{name}.toml"), "--report", str(tmp_path / f"{name}.json"), *common]) == 0
        out[name] = json.loads((tmp_path / f"{name}.json").read_text())
    timed = out["timed"]
    assert abs(timed["parameters"]["time_offset_s"]) > 0.1
    data = load_measurements(REAL)
    params, notes = default_parameters(load_default_robot(), data, "compression")
    params = [replace(p, value=timed["parameters"][p.name], free=False) for p in params]
    whole = CalibrationProblem(load_default_robot(), data, params, "right", notes, model_kind="compression")
    e = whole.predict(whole.start_values(), "right")[21:] - data.tip_mm[21:]
    np.testing.assert_allclose(timed["validation"]["rms_xyz_mm"], np.sqrt(np.mean(e ** 2, axis=0)), atol=1e-3)
    assert not np.allclose(out["untimed"]["validation"]["rms_xyz_mm"], timed["validation"]["rms_xyz_mm"], atol=0.05)


def test_auto_with_held_out_rows_says_the_choice_used_them(tmp_path):
    """``--holdout rows:A-B`` under ``--model auto`` picks the model on those rows: the reason
    says their error is then no independent test (``--validate`` is)."""
    report = tmp_path / "r.json"
    assert main(["calibrate", "--data", str(REAL), "--holdout", "rows:22-28", "--out", str(tmp_path / "f.toml"),
                 "--report", str(report), "--no-plot"]) == 0
    r = json.loads(report.read_text())
    assert "the smallest held-out error" in r["why"]
    assert "chosen on the held-out rows themselves" in r["why"] and "--validate" in r["why"]


def test_a_timing_variant_can_be_asked_for_by_name(tmp_path):
    """``--model compression+timing`` fits the compression model with the time offset free, as
    ``auto``'s candidate of that name does, and labels the report and the robot file the same;
    the offset found is the tips' half-sample lead; a ``--fix time_offset_s`` still wins."""
    r = {}
    for name, extra in {"named": [], "fixed": ["--fix", "time_offset_s=0"]}.items():
        report = tmp_path / f"{name}.json"
        assert main(["calibrate", "--data", str(REAL), "--model", "compression+timing", "--holdout", "kfold:4",
                     "--starts", "1", "--start", "frame.yaw_deg=77", "--handedness", "right", "--out",
                     str(tmp_path / f"{name}.toml"), "--report", str(report), "--no-plot", *extra]) == 0
        r[name] = json.loads(report.read_text())
    named = r["named"]
    assert named["chosen_model"] == "compression+timing" and named["model"] == "compression"
    assert named["status"]["time_offset_s"] == "free (timing variant)"
    assert abs(named["parameters"]["time_offset_s"] + 0.54) < 0.05          # the half-sample lead of the tips
    assert tomllib.loads((tmp_path / "named.toml").read_text())["calibration"]["model"] == "compression+timing"
    assert r["fixed"]["status"]["time_offset_s"] == "fixed (--fix)" and r["fixed"]["parameters"]["time_offset_s"] == 0
