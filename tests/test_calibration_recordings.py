"""``tendril calibrate`` on another lab's real recordings (opencr-mujoco FTDCR v4, MIT; see
tests/data/shared/external/opencr_mujoco_sysid/README.md) and ``tendril robot init``.

The models are checked against independent references (numerical integration of the
backbone, a general-purpose minimiser of the energy, the other lab's own tendon labels and
identified angles) and judged only on rows they were not fitted to: their validation split,
and blocked (contiguous, forward-chaining) cross-validation. Units: mm, deg.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import tomllib
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import minimize

from planner.cli.main import main
from planner.core.evaluation import prediction_sigma_m
from planner.independent.frames import chain_points
from planner.independent.record import read_sigma
from planner.independent.robot_file import read_robot_toml
from planner.independent.tendons import geometric_shape, shown_shape, zero_lengths
from tendril_model import load_robot
from tendril_model.calibration.file_model import FRAME_NAMES, GAIN_NAMES, FileModel
from tendril_model.calibration.mapping import identify_mapping, tracker_axis
from tendril_model.calibration.problem import CalibrationResultError
from tendril_model.calibration.recordings import load_recording, parse_recording
from tendril_model.calibration.tendon_fit import blocks
from tendril_model.calibration.tendon_run import check_file_model, geometry, order_sections
from tendril_model.calibration.tendons import (
    Geometry,
    forward,
    model_spec,
    predict,
    predict_jacobian,
    routing,
    slack_equilibrium,
    with_directions,
)
from tendril_model.kinematics import TendrilModel

ROOT = Path(__file__).resolve().parents[1]
LAB = Path(__file__).resolve().parent / "data" / "shared" / "external" / "opencr_mujoco_sysid" / "ftdcr_v4"
ROBOT = ROOT / "docs" / "robots" / "ftdcr_v4.toml"
THEIR_MEAN_ERROR_MM = 7.7      # their MuJoCo model's held-out mean tip error (README)


def _main(args: list[str]) -> tuple[int, str]:
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = main(args)
    return code, buf.getvalue()


# ----------------------------------------------------------------------------------------
# the model against independent references


def _integrated_tip(theta: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """Tip of piecewise constant curvature by integrating R' = R [k]x, p' = R e3 (scipy)."""
    R, p = np.eye(3), np.zeros(3)
    for j in range(3):
        k = np.array([-theta[j, 1], theta[j, 0], 0.0]) / lengths[j]     # curvature vector, section frame
        K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])

        def rhs(_s, y, K=K):
            Rm = y[3:].reshape(3, 3)
            return np.concatenate([Rm[:, 2], (Rm @ K).ravel()])

        sol = solve_ivp(rhs, (0, lengths[j]), np.concatenate([p, R.ravel()]), rtol=1e-11, atol=1e-12)
        p, R = sol.y[:3, -1], sol.y[3:, -1].reshape(3, 3)
    return p


def test_forward_kinematics_matches_numerical_integration():
    rng = np.random.default_rng(1)
    L = np.array([60.0, 62.5, 64.0])
    theta = rng.normal(0.0, 0.6, (5, 3, 2))
    theta[0] = 0.0                                   # straight
    theta[1, 1:] = 0.0                               # one section bent
    tips = forward(theta, L)
    np.testing.assert_allclose(tips[0], [0, 0, L.sum()], atol=1e-12)
    for t, tip in zip(theta, tips, strict=True):
        np.testing.assert_allclose(tip, _integrated_tip(t, L), atol=1e-7)


def test_slack_equilibrium_is_the_energy_minimum_of_a_general_minimiser():
    rng = np.random.default_rng(2)
    A = routing(np.array([4.5, 4.2, 4.0]), np.radians([0, 120, 240, 30, 150, 270, 60, 180, 300]))
    K, c = np.array([1.0, 0.8, 1.5]), 40.0
    pull = rng.uniform(-3.0, 3.0, (6, 9))
    x, active = slack_equilibrium(pull, A, K, c)

    def energy(v, b):
        return 0.5 * np.sum(np.repeat(K, 2) * v ** 2) + 0.5 * c * np.sum(np.maximum(b - A @ v, 0.0) ** 2)

    for b, xi, act in zip(pull, x.reshape(6, -1), active, strict=True):
        ref = minimize(energy, np.zeros(6), args=(b,), method="BFGS", options={"gtol": 1e-10}).x
        np.testing.assert_allclose(xi, ref, atol=1e-5)
        np.testing.assert_array_equal(act, b - A @ xi > 0)
    assert not active.all() and active.any()          # some tendons slack, some taut


@pytest.mark.parametrize("kind", ["pcc", "slack"])
def test_model_jacobian_is_the_central_difference_one(kind):
    geom = Geometry((60.0, 62.5, 64.0), (4.5, 4.5, 4.5), tuple(np.radians([0, 120, 240, 30, 150, 270, 60, 180, 300])))
    spec = model_spec(kind, geom)
    rng = np.random.default_rng(3)
    pull = with_directions(np.cumsum(rng.normal(0.0, 0.5, (40, 9)), axis=0))
    v = spec.start.copy()
    v[list(spec.names).index("frame.rot_z_deg")] = 30.0
    v[list(spec.names).index("frame.rot_x_deg")] = 4.0
    if kind == "slack":
        v[list(spec.names).index("tendons.friction_mm")] = 0.3
    _m, J = predict_jacobian(kind, spec, v, geom, pull)
    for k in np.flatnonzero(spec.lower < spec.upper):
        h = 1e-5
        up, dn = v.copy(), v.copy()
        up[k] += h
        dn[k] -= h
        fd = (predict(kind, spec, up, geom, pull) - predict(kind, spec, dn, geom, pull)) / (2 * h)
        np.testing.assert_allclose(J[:, :, k], fd, atol=1e-4 * max(1.0, np.abs(fd).max()), err_msg=spec.names[k])


# ----------------------------------------------------------------------------------------
# the mapping


def test_mapping_from_the_pulls_is_the_labs_own():
    """Their labels name each pull ``tendon<k>_id<servo>`` (their tendons 0-2 are the base's):
    the mapping identified from the data alone must be theirs, with the directions near their
    identified tendon angles (generation_config.json, written into docs/robots/ftdcr_v4.toml)."""
    rec = load_recording(LAB / "tendon_pull.csv")
    robot = load_robot(ROBOT)
    nominal = [math.degrees(a) for s in robot.sections for a in s.tendon_angles_rad]
    m = identify_mapping(rec, nominal)
    labelled = {}
    for lab in rec.labels:
        part = lab.split("_")
        labelled[int(part[1].removeprefix("tendon"))] = part[2].removeprefix("id")
    assert [m.servo_ids[c] for c in m.columns] == [labelled[k] for k in range(9)]
    assert m.signs == (1,) * 9
    miss = [abs(math.remainder(d - a, 360.0)) for d, a in zip(m.directions_deg, nominal, strict=True)]
    assert max(miss) < 12.0, miss
    assert m.runner_up_spacing_error_deg > 2 * m.spacing_error_deg


def test_section_order_from_the_training_file_alone_is_the_labs_own():
    """Without --pull the single pulls in train.csv misorder the sections by tip motion per mm;
    the fits of the six orders put them right. The margin is that of the two best orders fitted
    on every training row: the short fits of the wrong orders, no longer held more than 30 deg
    from their tendons by the file's angles (their sections are turned), come within 7 %."""
    train = load_recording(LAB / "train.csv")
    robot = load_robot(ROBOT)
    nominal = [math.degrees(a) for s in robot.sections for a in s.tendon_angles_rad]
    m = order_sections(geometry(robot), train, nominal, train)
    assert [m.servo_ids[c] for c in m.columns] == ["4", "3", "9", "5", "2", "8", "6", "1", "7"]
    assert identify_mapping(train, nominal).columns != m.columns        # the slope order alone is wrong here
    assert m.section_turn_deg == (0.0, 0.0, 0.0)
    best = min(m.section_order_full.values())
    assert sorted(m.section_order_full.values())[1] > 1.1 * best


def test_sections_turned_the_other_way_round_get_their_order_from_the_mechanics():
    """A robot whose sections are turned -40 deg from the one below (the second robot's MuJoCo
    data, tests/data/mujoco_second_robot) against ``robot init``'s assumed +40 deg: its middle and
    tip pulls point about 40 deg from the file's angles, beyond the fits' +-30 deg bounds. Without
    the turn the short fits took base and tip swapped (which matches the assumed +40 deg:
    0.34 -> 2.15 mm for the wrong order against 2.75 mm for the right one)."""
    data = Path(__file__).resolve().parent / "data" / "mujoco_second_robot"
    truth = json.loads((data / "truth.json").read_text())
    geom = Geometry(tuple(truth["section_lengths_mm"]), (truth["tendon_radius_mm"],) * 3,
                    tuple(math.radians(a) for a in (0, 120, 240, 40, 160, 280, 80, 200, 320)))
    pull, train = load_recording(data / "tendon_pull.csv"), load_recording(data / "train.csv")
    m = order_sections(geom, pull, [math.degrees(a) for a in geom.angles_rad], train)
    for j, section in enumerate(("base", "middle", "tip")):
        want = {t["column"] for t in truth["mapping"] if t["section"] == section}
        assert {f"servo_{m.servo_ids[c]}_mm" for c in m.columns[3 * j:3 * j + 3]} == want, section
    assert m.section_turn_deg[0] == 0.0 and min(abs(t) for t in m.section_turn_deg[1:]) > 25.0
    best = min(m.section_order_full.values())
    assert sorted(m.section_order_full.values())[1] > 2 * best


def test_blocked_folds_are_contiguous_and_in_time_order():
    bs = blocks(23, 5)
    assert [b[0] for b in bs] == sorted(b[0] for b in bs)
    assert all(np.array_equal(b, np.arange(b[0], b[-1] + 1)) for b in bs)
    assert np.array_equal(np.concatenate(bs), np.arange(23))


# ----------------------------------------------------------------------------------------
# end to end on their split


@pytest.fixture(scope="module")
def lab_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("lab")
    robot = d / "robot.toml"
    code, _ = _main(["robot", "init", "--out", str(robot), "--section-lengths-mm", "60,62.5,64",
                     "--tendon-radius-mm", "4.5", "--outer-diameter-mm", "11"])
    assert code == 0
    out, report = d / "fitted.toml", d / "report.json"
    code, stdout = _main(["calibrate", "--robot", str(robot), "--data", str(LAB / "train.csv"), "--validate",
                          str(LAB / "val.csv"), "--pull", str(LAB / "tendon_pull.csv"), "--out", str(out),
                          "--report", str(report)])
    return code, stdout, out, json.loads(report.read_text()) if report.exists() else None


def test_their_validation_split_beats_their_model(lab_run):
    code, stdout, _out, r = lab_run
    assert code == 0, stdout
    v = r["validation"]
    assert set(v) >= {"rows", "rms_xyz_mm", "euclidean_rmse_mm", "euclidean_rmse_mean_aligned_mm", "mean_error_mm"}
    assert v["rows"] == 443
    assert v["mean_error_mm"] <= THEIR_MEAN_ERROR_MM, v
    assert r["chosen_model"] == "slack" and "cross-validation" in r["why"]
    pcc = r["models"]["pcc"]
    for kind in ("fit", "cross_validation", "forward_chaining", "validation"):
        assert set(r["models"]["slack"][kind]["rms_xyz_mm"]) and pcc[kind]["rows"] > 0
    # the chosen model beats the uncoupled one on every axis of the blocked CV and of validation
    for kind in ("cross_validation", "validation"):
        assert np.all(np.array(r["models"]["slack"][kind]["rms_xyz_mm"]) < np.array(pcc[kind]["rms_xyz_mm"]))
    assert "held-out (--validate)" in stdout and "cross-validation (5 blocks)" in stdout


def test_fitted_robot_carries_the_mapping_and_its_prediction_error(lab_run):
    _code, _stdout, out, r = lab_run
    fitted = load_robot(out)
    pe = fitted.prediction_error
    assert pe is not None and pe.kind == "blocked-cv" and pe.model == "slack"
    # the slack mechanics are not in the file's kinematics: the file says so, and plans repeat it
    assert pe.robot_model_reproduces_fit is False
    np.testing.assert_allclose(np.array(pe.rms_m) * 1e3, r["models"]["slack"]["cross_validation"]["rms_xyz_mm"],
                               atol=1e-3)
    cols = [t["column"] for t in r["mapping"]["tendons"]]
    assert cols == ["servo_4_mm", "servo_3_mm", "servo_9_mm", "servo_5_mm", "servo_2_mm", "servo_8_mm",
                    "servo_6_mm", "servo_1_mm", "servo_7_mm"]
    header = (LAB / "train.csv").read_text().splitlines()[0].split(",")[2:11]
    assert [header[m] for s in fitted.sections for m in s.motors] == cols


def _independent_file_tips(robot_path: Path, params: dict, pull_mm: np.ndarray) -> np.ndarray:
    """Tips (n, 3, mm, tracker) of the fitted robot file's own kinematics by the independent
    check's implementation (planner/independent: its own robot reader, tendon map and frame
    integration), the frame and marker of the report's ``robot_file_model`` parameters."""
    robot = read_robot_toml(robot_path)
    Qg = geometric_shape(robot, zero_lengths(robot) - pull_mm * 1e-3)
    for j, sec in enumerate(robot.sections):
        Qg[:, 3 * j] = sec.zero_length                 # non-extensible: the pulls do not change its length
    _pts, p, R = chain_points(shown_shape(robot, Qg), [np.array([1.0])] * 3)
    w = np.radians([params[f"frame.rot_{a}_deg"] for a in "xyz"])
    th = np.linalg.norm(w)
    K = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]]) / th
    Rf = np.eye(3) + math.sin(th) * K + (1 - math.cos(th)) * K @ K
    marker = p * 1e3 + R @ np.array([params[f"marker.{a}_mm"] for a in "xyz"])
    return marker @ Rf.T + np.array([params[f"frame.{a}_mm"] for a in "xyz"])


def test_robot_file_records_the_error_of_its_own_kinematics(lab_run):
    """The file's kinematics (what plans use) predict the validation split as the report says,
    recomputed by the independent implementation; that error, not the slack model's, is the
    file's planning error, and it is larger than the slack model's on every axis here."""
    _code, stdout, out, r = lab_run
    fm = r["robot_file_model"]
    fitted = load_robot(out)
    gains = [s.calibration.bending_gain for s in fitted.sections]
    assert gains == pytest.approx([fm["parameters"][f"{s}.bending_gain"] for s in ("base", "middle", "tip")])
    assert all(0.2 < g < 5.0 for g in gains) and max(abs(g - 1.0) for g in gains) > 0.02   # fitted, not defaults
    val = load_recording(LAB / "val.csv", "val")
    cols = [t["column"] for t in r["mapping"]["tendons"]]
    names = [f"servo_{i}_mm" for i in val.servo_ids]
    pull = val.servo_mm[:, [names.index(c) for c in cols]] * np.array([t["sign"] for t in r["mapping"]["tendons"]])
    tips = _independent_file_tips(out, fm["parameters"], pull)
    e = tips - val.tip_mm
    np.testing.assert_allclose(np.sqrt(np.mean(e ** 2, axis=0)), fm["validation"]["rms_xyz_mm"], atol=2e-3)
    assert np.mean(np.linalg.norm(e, axis=1)) == pytest.approx(fm["validation"]["mean_error_mm"], abs=2e-3)
    pe = fitted.prediction_error
    assert pe is not None and pe.robot_model_rms_m is not None
    np.testing.assert_allclose(np.array(pe.robot_model_rms_m) * 1e3, fm["cross_validation"]["rms_xyz_mm"], atol=1e-3)
    assert np.all(np.array(pe.robot_model_rms_m) > np.array(pe.rms_m))
    assert prediction_sigma_m(fitted) == pytest.approx(max(pe.robot_model_rms_m))
    assert r["robot_out_reproduces_file_model_mm"] <= 1e-3
    assert "the robot file's own kinematics" in stdout


def test_plans_with_a_recordings_robot_use_the_files_own_error(lab_run, tmp_path):
    """A plan with the fitted robot holds its k-sigma margin to the file's own kinematics'
    error; the independent check reads the same key, and refuses a record claiming the slack
    model's smaller error."""
    _code, _stdout, out, _r = lab_run
    fitted = load_robot(out)
    own = max(fitted.prediction_error.robot_model_rms_m) * 1e3
    doc = tomllib.loads(out.read_text())
    k, sigma, problems = read_sigma({"uncertainty_k": 2.0, "prediction_rms_mm": round(own, 6)}, doc)
    assert problems == [] and sigma == pytest.approx(own * 1e-3)
    slack = max(fitted.prediction_error.rms_m) * 1e3
    _k, _s, problems = read_sigma({"uncertainty_k": 2.0, "prediction_rms_mm": slack}, doc)
    assert problems and "robot_model_prediction_rms_mm" in problems[0]
    code, stdout = _main(["plan", "--robot", str(out), "--scene", "builtin:iss-rack", "--task", "circumnutate",
                          "--method", "heuristic", "--variant", "clean", "--out", str(tmp_path / "plan")])
    assert code == 0, stdout
    assert f"sigma {own:g} mm at the tip; sigma is this robot file's own kinematics' error" in stdout
    code, stdout = _main(["verify", str(tmp_path / "plan"), "--independent"])
    assert code == 0, stdout


def test_check_refuses_a_file_whose_kinematics_differ_from_the_fit(lab_run, tmp_path):
    """The read-back check (tendon_run.check_file_model) catches a written file whose own
    kinematics do not give the tips its recorded error was measured on."""
    _code, _stdout, out, r = lab_run
    text = out.read_text().replace(f"bending_gain = {r['robot_file_model']['parameters']['tip.bending_gain']}",
                                   "bending_gain = 1.2", 1)
    assert "bending_gain = 1.2" in text
    edited = tmp_path / "edited.toml"
    edited.write_text(text)
    fm = r["robot_file_model"]
    values = np.array([fm["parameters"][n] for n in FRAME_NAMES + GAIN_NAMES])
    data = load_recording(LAB / "val.csv", "val")
    fitted_tips = FileModel(TendrilModel(load_robot(out))).predict(values, data.servo_mm[:, :9])[0]
    cal = SimpleNamespace(file_model=SimpleNamespace(values=values, predicted_mm=fitted_tips),
                          mapping=SimpleNamespace(pulls=lambda servo: servo[:, :9]))
    with pytest.raises(CalibrationResultError, match="does not reproduce the fit of its own kinematics"):
        check_file_model(cal, load_robot(edited), data)
    assert check_file_model(cal, load_robot(out), data) <= 1e-3


@pytest.mark.parametrize(("edit", "expected"), [
    ("robot_model_prediction_rms_mm = [1.0, 2.0]", "calibration.robot_model_prediction_rms_mm"),
    ("robot_model_prediction_rms_mm = [1.0, -2.0, 3.0]", "3 non-negative numbers"),
])
def test_robot_model_error_is_checked_when_loaded(lab_run, tmp_path, capsys, edit, expected):
    _code, _stdout, out, _r = lab_run
    lines = [x if not x.startswith("robot_model_prediction_rms_mm") else edit for x in out.read_text().splitlines()]
    bad = tmp_path / "bad.toml"
    bad.write_text("\n".join(lines) + "\n")
    assert main(["robot", "show", "--robot", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and expected in err[0] and str(bad) in err[0]
    only = [x.replace("robot_model_reproduces_fit = false", "robot_model_reproduces_fit = true")
            for x in out.read_text().splitlines()]
    bad.write_text("\n".join(only) + "\n")
    assert main(["robot", "show", "--robot", str(bad)]) == 2
    assert "only with robot_model_reproduces_fit = false" in capsys.readouterr().err


def _turned_recording(src: Path, dst: Path, R: np.ndarray, t: np.ndarray) -> None:
    """``src`` with its tips moved to another tracker frame: p' = R p + t (mm)."""
    lines = src.read_text().splitlines()
    head = lines[0].split(",")
    ix = [head.index(c) for c in ("tip_x", "tip_y", "tip_z")]
    out = [lines[0]]
    for line in lines[1:]:
        cells = line.split(",")
        p = R @ np.array([float(cells[i]) for i in ix]) + t
        for i, v in zip(ix, p, strict=True):
            cells[i] = f"{v:.6f}"
        out.append(",".join(cells))
    dst.write_text("\n".join(out) + "\n")


@pytest.mark.parametrize("turn", [("x", 90.0), ("y", -20.0)])
def test_tracker_axis_is_found_when_the_tracker_z_is_not_the_backbone(lab_run, tmp_path, turn):
    """The same recordings with the tracker turned 90 deg about x (its y axis now runs along the
    backbone, as with a y-up motion-capture setup) or tilted 20 deg: the backbone's direction is
    found, and the mapping and the validation error are the untouched run's (a Euclidean error
    does not depend on the frame). Before the axis was estimated these runs chose wrong mappings
    and missed their validation rows by 33 and 23 mm on average."""
    _code, _stdout, _out, r0 = lab_run
    axis = tracker_axis(load_recording(LAB / "train.csv", "train"))
    assert not axis.applied and axis.angle_deg < 10.0           # v4: its frame is 3 deg from z
    a = math.radians(turn[1])
    c, s = math.cos(a), math.sin(a)
    R = np.array([[1, 0, 0], [0, c, -s], [0, s, c]]) if turn[0] == "x" else np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    for f in ("train.csv", "val.csv", "tendon_pull.csv"):
        _turned_recording(LAB / f, tmp_path / f, R, np.array([100.0, -50.0, 300.0]))
    turned_axis = tracker_axis(load_recording(tmp_path / "train.csv", "train"))
    assert turned_axis.applied
    assert math.degrees(math.acos(min(1.0, np.dot(turned_axis.axis, R @ np.array(axis.axis))))) < 1e-3
    robot = tmp_path / "robot.toml"
    assert _main(["robot", "init", "--out", str(robot), "--section-lengths-mm", "60,62.5,64",
                  "--tendon-radius-mm", "4.5", "--outer-diameter-mm", "11"])[0] == 0
    code, stdout = _main(["calibrate", "--robot", str(robot), "--data", str(tmp_path / "train.csv"),
                          "--validate", str(tmp_path / "val.csv"), "--pull", str(tmp_path / "tendon_pull.csv"),
                          "--out", str(tmp_path / "fitted.toml"), "--report", str(tmp_path / "r.json")])
    assert code == 0, stdout
    r = json.loads((tmp_path / "r.json").read_text())
    assert [t["column"] for t in r["mapping"]["tendons"]] == [t["column"] for t in r0["mapping"]["tendons"]]
    assert r["mapping"]["tracker_axis"]["turned"] is True
    assert r["validation"]["mean_error_mm"] == pytest.approx(r0["validation"]["mean_error_mm"], abs=0.05)
    assert "deg from its z axis" in stdout


def test_kept_robot_file_is_the_labs_generation_config():
    robot = load_robot(ROBOT)
    cfg = json.loads((LAB / "generation_config.json").read_text())
    assert [s.length_min_m for s in robot.sections] == pytest.approx(list(cfg["segment_lengths"].values()))
    d = cfg["actuation_details"]["segments"]
    assert [s.tendon_radius_m for s in robot.sections] == pytest.approx([x["distance_to_backbone"] for x in d])
    assert not any(s.extensible for s in robot.sections)
    assert robot.prediction_error is None


# ----------------------------------------------------------------------------------------
# bad input


@pytest.mark.parametrize(("edit", "expected"), [
    (lambda rows: rows.__setitem__(3, rows[3].replace(",", ",,", 1)), "fields; expected 14"),
    (lambda rows: rows.__setitem__(2, ",".join(rows[2].split(",")[:5] + [""] + rows[2].split(",")[6:])),
     "row 2 (line 3), column servo_5_mm: expected a finite number (mm), got ''"),
    (lambda rows: rows.__setitem__(4, rows[4].replace(rows[4].split(",")[11], "nan")),
     "column tip_x: expected a finite number (mm), got 'nan'"),
])
def test_malformed_rows_are_one_line_and_exit_2(tmp_path, capsys, edit, expected):
    rows = (LAB / "tendon_pull.csv").read_text().splitlines()
    edit(rows)
    bad = tmp_path / "bad.csv"
    bad.write_text("\n".join(rows) + "\n")
    code = main(["calibrate", "--robot", str(ROBOT), "--data", str(bad), "--out", str(tmp_path / "o.toml")])
    err = capsys.readouterr().err
    assert code == 2 and expected in err and str(bad) in err, err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert not (tmp_path / "o.toml").exists()


def test_blank_lines_are_skipped_and_a_missing_column_is_named():
    text = (LAB / "tendon_pull.csv").read_text()
    lines = text.splitlines()
    assert parse_recording("\n".join(lines[:3] + [""] + lines[3:6])).n == 5
    from tendril_model.calibration.data import CalibrationDataError
    with pytest.raises(CalibrationDataError, match="missing column\\(s\\) tip_z"):
        parse_recording("\n".join(",".join(r.split(",")[:-1]) for r in lines[:5]), source="x.csv")


def test_recordings_need_a_non_extensible_robot(tmp_path, capsys):
    code = main(["calibrate", "--data", str(LAB / "tendon_pull.csv"), "--out", str(tmp_path / "o.toml"),
                 "--robot", str(ROOT / "tendril_model" / "data" / "default_robot.toml")])
    err = capsys.readouterr().err
    assert code == 2 and "extensible" in err and len(err.strip().splitlines()) == 1


# ----------------------------------------------------------------------------------------
# robot init


def test_robot_init_writes_a_file_robot_show_and_plan_accept(tmp_path):
    out = tmp_path / "r.toml"
    code, stdout = _main(["robot", "init", "--out", str(out), "--section-lengths-mm", "300,290,98",
                          "--extensible", "middle,tip", "--max-lengths-mm", "300,502,208"])
    assert code == 0, stdout
    text = out.read_text()
    robot = load_robot(out)
    assert [s.extensible for s in robot.sections] == [False, True, True]
    assert robot.sections[1].length_max_m == pytest.approx(0.502)
    # every value not given is marked ASSUMED
    for key in ("tendon_radius_mm", "spacer_count", "bend_max_deg", "counts_per_mm", "tendon_angles_deg"):
        line = next(x for x in text.splitlines() if x.startswith(key))
        assert "ASSUMED" in line, line
    code, shown = _main(["robot", "show", "--robot", str(out)])
    assert code == 0 and "ASSUMED" in shown


@pytest.mark.parametrize(("args", "expected"), [
    (["--section-lengths-mm", "60,62.5"], "--section-lengths-mm '60,62.5': expected 3"),
    (["--section-lengths-mm", "60,62.5,64", "--extensible", "base"], "--extensible base: expected none or"),
    (["--section-lengths-mm", "60,-1,64"], "positive numbers"),
])
def test_robot_init_bad_input(tmp_path, capsys, args, expected):
    code = main(["robot", "init", "--out", str(tmp_path / "r.toml"), *args])
    err = capsys.readouterr().err
    assert code == 2 and expected in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "r.toml").exists()
