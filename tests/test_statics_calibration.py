"""``tendril calibrate --model statics`` on synthetic truth (docs/statics.md, "Fit").

The data: a robot with known statics parameters (model = "statics"); commanded lengths from
the kinematic model of a trajectory in which the middle and tip lengths oscillate at
different frequencies (so the tip's tension, which compresses the middle, is not a function
of the middle's own command) and the bends loop, with an extra common pay-out of both
sections' tendons (some go slack); the tips from the statics equilibrium (the unrolled CasADi
solve, not the fitter's NumPy one), a yawed, offset measurement frame, N(0, 1 mm) noise.
Fit on the first 100 rows, the other 100 held out. Units: mm, N, N mm^2 in parameters.
"""

from __future__ import annotations

import json
import tomllib

import numpy as np
import pytest
from test_calibration import TRUE_FRAME, csv_text

from planner.cli.main import main
from tendril_model import Actuation, TendrilModel, load_default_robot, load_robot, parse_robot
from tendril_model.calibration import (
    CalibrationProblem,
    calibrate,
    default_parameters,
    parse_holdout,
    parse_measurements,
)
from tendril_model.description import default_robot_text
from tendril_model.statics import StaticsModel

TRUTH = {"statics.tendon_stiffness_n": 400.0, "statics.middle.bending_stiffness_n_mm2": 3000.0,
         "statics.middle.spring_preload_n": 3.0, "statics.tip.bending_stiffness_n_mm2": 300.0,
         "statics.tip.spring_preload_n": 2.0}
EXTRA_PAYOUT_MM = 6.0


def truth_robot():
    doc = tomllib.loads(default_robot_text())
    doc["statics"]["model"] = "statics"
    for name, value in TRUTH.items():
        *where, key = name.split(".")[1:]
        (doc["statics"][where[0]] if where else doc["statics"])[key] = value
    return parse_robot(doc, source="<statics truth>")


def statics_csv(seed: int = 0) -> str:
    robot = truth_robot()
    m = TendrilModel(robot)
    sm, act = StaticsModel(m), Actuation(m)
    n = 200
    u = np.arange(n) / 100                     # cycles
    Q = np.zeros((n, 9))
    Q[:, 0] = 0.616
    Q[:, 3] = 0.33 + 0.03 * np.sin(np.pi * u + 0.3)
    Q[:, 6] = 0.13 + 0.03 * np.sin(2.5 * np.pi * u)
    bm = 0.4 * (0.6 + 0.4 * np.sin(0.6 * np.pi * u))
    bt = 0.7 * (0.6 + 0.4 * np.cos(1.4 * np.pi * u))
    Q[:, 4], Q[:, 5] = bm * np.cos(2 * np.pi * u), bm * np.sin(2 * np.pi * u)
    Q[:, 7], Q[:, 8] = bt * np.cos(1 - 4 * np.pi * u), bt * np.sin(1 - 4 * np.pi * u)
    L = m.evaluate(m.tendon_lengths, Q)[0]
    L[:, 3:] += EXTRA_PAYOUT_MM * 1e-3 * 0.5 * (1 + np.sin(1.6 * np.pi * u))[:, None]
    q, T, res = m.evaluate(sm.equilibrium, L)
    assert res.max() < 1e-9 and (T[:, 3:] < 1e-3).any()          # converged, and some tendon slack
    p = m.evaluate(m.tip_pose, q)[0] * 1e3
    a = np.radians(TRUE_FRAME["frame.yaw_deg"])
    R = np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0.0, 0.0, 1.0]])
    offset = np.array([TRUE_FRAME[k] for k in ("frame.x_mm", "frame.y_mm", "frame.z_mm")])
    tips = p @ R.T + offset + np.random.default_rng(seed).normal(0.0, 1.0, p.shape)
    return csv_text(u * 50.0, act.payout_from_lengths(L) * 1e3, tips)


@pytest.fixture(scope="module")
def fits():
    data = parse_measurements(statics_csv(), source="<statics synthetic>")
    robot = load_default_robot()                 # starts from the default robot's ASSUMED values
    out = {}
    for kind in ("kinematic", "statics"):
        params, notes = default_parameters(robot, data, kind)
        pr = CalibrationProblem(robot, data, params, "right", notes, model_kind=kind)
        out[kind] = calibrate(pr, parse_holdout("rows:101-200", data.n), n_starts=2, seed=0)
    return out


def test_statics_fit_recovers_the_parameters_within_three_standard_errors(fits):
    res = fits["statics"]
    free = [p.name for p in res.problem.parameters if p.free]
    assert free == ["frame.yaw_deg", "frame.x_mm", "frame.y_mm", "frame.z_mm", *TRUTH]
    truth = {**TRUTH, **TRUE_FRAME}
    for name in free:
        est, se = res.value(name), res.standard_error(name)
        assert np.isfinite(se) and se > 0, name
        assert abs(est - truth[name]) <= 3 * se, f"{name}: {est} vs true {truth[name]} (s.e. {se})"
    assert np.all(res.rms_holdout_mm < 1.2) and np.all(res.rms_fit_mm < 1.2)
    assert res.uncertainty.sigma_mm == pytest.approx(1.0, rel=0.15)


def test_kinematic_fit_of_the_same_data_is_clearly_worse_along_the_axis(fits):
    kin, sta = fits["kinematic"], fits["statics"]
    assert sta.rms_holdout_mm[2] <= 0.5 * kin.rms_holdout_mm[2], (sta.rms_holdout_mm, kin.rms_holdout_mm)
    assert np.all(sta.rms_holdout_mm < kin.rms_holdout_mm)


def test_statics_gradient_is_the_finite_difference_one(fits):
    """The implicit-function-theorem Jacobian of the predicted tips (mm per display unit)."""
    pr = fits["statics"].problem
    v = fits["statics"].values.copy()
    _m, J = pr.evaluate(v, "right")
    for name, h in (("statics.tendon_stiffness_n", 1e-2), ("statics.tip.spring_preload_n", 1e-5),
                    ("middle.zero_length_mm", 1e-3)):
        i = pr.names.index(name)
        up, dn = v.copy(), v.copy()
        up[i] += h
        dn[i] -= h
        fd = (pr.predict(up, "right") - pr.predict(dn, "right")) / (2 * h)
        np.testing.assert_allclose(J[:, :, i], fd, atol=1e-5 * np.abs(fd).max() + 1e-9)


def test_cli_model_statics_reports_both_models_and_writes_a_statics_robot(tmp_path, capsys):
    data = tmp_path / "statics.csv"
    data.write_text(statics_csv())
    out, report = tmp_path / "fitted.toml", tmp_path / "fit.json"
    code = main(["calibrate", "--data", str(data), "--out", str(out), "--report", str(report), "--model",
                 "statics", "--holdout", "rows:101-200", "--handedness", "right", "--starts", "2", "--no-plot"])
    assert code == 0
    stdout = capsys.readouterr().out
    assert "kinematic: held out (100 rows)" in stdout and "statics: held out (100 rows)" in stdout
    r = json.loads(report.read_text())
    assert r["model"] == "statics" and set(r["comparison"]) == {"kinematic", "statics"}
    assert r["comparison"]["statics"]["rms_holdout_mm"] == r["rms_holdout_mm"]
    fitted = load_robot(out)
    assert fitted.statics.model == "statics"
    assert fitted.statics.tendon_stiffness_n == pytest.approx(r["parameters"]["statics.tendon_stiffness_n"],
                                                               rel=1e-6)
    assert fitted.statics.spring_preload_n[2] == pytest.approx(r["parameters"]["statics.tip.spring_preload_n"],
                                                                rel=1e-6)
    assert "fitted by tendril calibrate: statics.tip.spring_preload_n +-" in out.read_text()
    # the kinematic calibration of the base robot is untouched
    assert fitted.sections == load_default_robot().sections
