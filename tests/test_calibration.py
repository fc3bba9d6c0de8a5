"""``tendril calibrate``, the fit (tendril_model.calibration) on synthetic data: tests of the
*fitter* (parameter recovery, exact derivatives, options), not of the model. A model is judged
on real rows it was not fitted to (tests/test_statics_calibration.py,
tests/test_calibration_recordings.py).

The data: a robot with a known calibration, a circumnutation-like trajectory of the calibrated
shape q(t) (middle and tip loop with growth, the loop widening), commanded pay-outs from the
model's ``tendon_lengths`` and the true zero reference (inputs), and the measured tips from a
second implementation of the robot, not tendril_model's: planner/independent (the robot read
from its TOML document, pay-outs -> shapes in NumPy, the backbone's frame ODE integrated by
scipy), then the measurement frame in numpy and N(0, 1 mm) noise (seeded).
Units: mm, deg, s in files and parameters; SI inside the model.
"""

from __future__ import annotations

import tomllib

import numpy as np
import pytest

from planner.independent.frames import chain_points
from planner.independent.robot_file import read_robot
from planner.independent.tendons import geometric_shape, motor_of_tendon, shown_shape, zero_lengths
from tendril_model import Actuation, RobotDescription, TendrilModel, load_default_robot, parse_robot
from tendril_model.calibration import (
    REQUIRED_COLUMNS,
    CalibrationDataError,
    CalibrationProblem,
    apply_options,
    calibrate,
    default_parameters,
    interpolate_payout,
    parse_holdout,
    parse_measurements,
    solve_start,
)
from tendril_model.description import default_robot_text

TRUE_SECTIONS = {"middle": {"bending_gain": 0.6, "extension_gain": 0.85, "zero_length_mm": 296.0},
                 "tip": {"bending_gain": 0.7, "extension_gain": 1.15, "zero_length_mm": 103.0}}
TRUE_FRAME = {"frame.yaw_deg": 30.0, "frame.x_mm": 120.0, "frame.y_mm": -45.0, "frame.z_mm": -80.0}
NOISE_MM = 1.0
ROWS_PER_CYCLE = 100
DT_S = 0.5


# --------------------------------------------------------------------------------------
# synthetic data (also used by test_calibration_cli.py and test_calibration_data.py)


def true_robot(sections: dict | None = None) -> RobotDescription:
    doc = tomllib.loads(default_robot_text())
    for s in doc["sections"]:
        s["calibration"].update((sections or TRUE_SECTIONS).get(s["name"], {}))
    return parse_robot(doc, source="<true robot>")


def true_values(sections: dict | None = None, frame: dict | None = None) -> dict[str, float]:
    out = {f"{sec}.{k}": v for sec, kv in (sections or TRUE_SECTIONS).items() for k, v in kv.items()}
    out.update(frame or TRUE_FRAME)
    return out


def circumnutation(model: TendrilModel, cycles: int = 2, bend_mid: float = 1.0, bend_tip: float = 1.2,
                   grow_mid_mm: float = 60.0, grow_tip_mm: float = 40.0, moving: tuple[str, ...] = ("middle", "tip"),
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Times (n,) s and calibrated shapes (n, 9): each moving section loops once (middle ccw) or
    twice (tip cw) per cycle with a widening bend and grows linearly; the base stays straight."""
    n = ROWS_PER_CYCLE * cycles
    t = np.arange(n) * DT_S
    u = np.arange(n) / ROWS_PER_CYCLE          # cycles elapsed
    widen = 0.3 + 0.7 * u / cycles
    z = model.zero_length
    Q = np.zeros((n, 9))
    Q[:, 0], Q[:, 3], Q[:, 6] = z[0], z[1] + 2e-3, z[2] + 2e-3
    if "middle" in moving:
        Q[:, 3] = z[1] + 10e-3 + grow_mid_mm * 1e-3 * u / cycles
        Q[:, 4], Q[:, 5] = widen * bend_mid * np.cos(2 * np.pi * u), widen * bend_mid * np.sin(2 * np.pi * u)
    if "tip" in moving:
        Q[:, 6] = z[2] + 5e-3 + grow_tip_mm * 1e-3 * u / cycles
        phase = -4 * np.pi * u + 1.0
        Q[:, 7], Q[:, 8] = widen * bend_tip * np.cos(phase), widen * bend_tip * np.sin(phase)
    return t, Q


def synthetic(robot: RobotDescription, t: np.ndarray, Q: np.ndarray, frame: dict | None = None,
              mirror: bool = False, time_offset_s: float = 0.0, noise_mm: float = NOISE_MM,
              seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Commanded pay-out (n, 9, motor order, mm) and measured tips (n, 3, mm).

    The tip measured at t_i is the response to the command at t_i - time_offset_s (pay-out
    interpolated linearly in the samples, clamped), seen in a frame yawed by ``frame.yaw_deg``
    (y mirrored first when ``mirror``) with the robot origin at the frame offsets.
    """
    frame = frame or TRUE_FRAME
    model = TendrilModel(robot)
    act = Actuation(model)
    payout_m = act.payout_from_lengths(model.evaluate(model.tendon_lengths, Q)[0])
    shifted = np.column_stack([np.interp(t - time_offset_s, t, payout_m[:, k]) for k in range(9)])
    # the robot's response, by the independent implementation (planner/independent)
    spec = read_robot(robot.document, robot.source)
    lengths = zero_lengths(spec)[None, :] + shifted[:, motor_of_tendon(spec)]
    _, p, _ = chain_points(shown_shape(spec, geometric_shape(spec, lengths)), [[1.0]] * 3)
    p = p * 1e3
    if mirror:
        p[:, 1] *= -1
    a = np.radians(frame["frame.yaw_deg"])
    R = np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0.0, 0.0, 1.0]])
    offset = np.array([frame["frame.x_mm"], frame["frame.y_mm"], frame["frame.z_mm"]])
    tips = p @ R.T + offset + np.random.default_rng(seed).normal(0.0, noise_mm, p.shape)
    return payout_m * 1e3, tips


def csv_text(t: np.ndarray, motors: np.ndarray, tips: np.ndarray, header: tuple[str, ...] = REQUIRED_COLUMNS) -> str:
    lines = [",".join(header)]
    lines += [",".join(f"{x:.6f}" for x in (t[i], *motors[i], *tips[i])) for i in range(len(t))]
    return "\n".join(lines) + "\n"


def standard_csv(**kwargs) -> str:
    """The two-cycle data set of the module docstring as CSV text (mm pay-out)."""
    robot = true_robot()
    t, Q = circumnutation(TendrilModel(robot))
    return csv_text(t, *synthetic(robot, t, Q, **kwargs))


def problem_for(text: str, free: list[str] | None = None, fix: list[str] | None = None,
                handedness: str = "auto", robot: RobotDescription | None = None) -> CalibrationProblem:
    robot = robot or load_default_robot()
    data = parse_measurements(text, source="<synthetic>")
    params, notes = default_parameters(robot, data)
    return CalibrationProblem(robot, data, apply_options(params, free, fix), handedness, notes)


def assert_recovered(result, truth: dict[str, float], k: float = 3.0) -> None:
    """Every free parameter within k standard errors of the truth (and every error finite)."""
    for p in result.problem.parameters:
        if not p.free:
            continue
        est, se = result.value(p.name), result.standard_error(p.name)
        assert np.isfinite(se) and se > 0, p.name
        assert abs(est - truth[p.name]) <= k * se, f"{p.name}: {est} vs true {truth[p.name]} (s.e. {se})"


@pytest.fixture(scope="module")
def two_cycles() -> str:
    return standard_csv()


@pytest.fixture(scope="module")
def cycle_fit(two_cycles):
    """Fit on cycle 1 (rows 1-100), cycle 2 (rows 101-200) held out."""
    pr = problem_for(two_cycles)
    return calibrate(pr, parse_holdout("rows:101-200", pr.data.n), n_starts=8, seed=0)


# --------------------------------------------------------------------------------------
# recovery, hold-out, multi-start


def test_fit_recovers_the_parameters_within_their_uncertainty(cycle_fit):
    res = cycle_fit
    assert [p.name for p in res.problem.parameters if p.free] == [
        "middle.bending_gain", "middle.extension_gain", "middle.zero_length_mm", "tip.bending_gain",
        "tip.extension_gain", "tip.zero_length_mm", "frame.yaw_deg", "frame.x_mm", "frame.y_mm", "frame.z_mm"]
    assert_recovered(res, true_values())
    # the well-determined ones are also close in absolute terms
    assert res.value("middle.bending_gain") == pytest.approx(0.6, abs=0.01)
    assert res.value("frame.yaw_deg") == pytest.approx(30.0, abs=0.2)
    assert res.value("frame.x_mm") == pytest.approx(120.0, abs=0.5)
    assert res.handedness == "right"
    assert res.n_at_best >= 2


def test_holdout_rms_is_close_to_the_noise_level(cycle_fit):
    res = cycle_fit
    assert int(res.fit_mask.sum()) == 100 and int(res.holdout_mask.sum()) == 100
    assert np.all(res.holdout_mask[100:]) and not res.holdout_mask[:100].any()
    assert np.all((res.rms_fit_mm > 0.8 * NOISE_MM) & (res.rms_fit_mm < 1.2 * NOISE_MM)), res.rms_fit_mm
    assert np.all((res.rms_holdout_mm > 0.8 * NOISE_MM) & (res.rms_holdout_mm < 1.3 * NOISE_MM)), res.rms_holdout_mm
    assert res.uncertainty.sigma_mm == pytest.approx(NOISE_MM, rel=0.15)


def test_kfold_reports_cross_validated_rms_and_parameters_from_all_rows(two_cycles):
    pr = problem_for(two_cycles, handedness="right")
    res = calibrate(pr, parse_holdout("kfold:4", pr.data.n), n_starts=3, seed=0)
    plain = calibrate(pr, parse_holdout(None, pr.data.n), n_starts=3, seed=0)
    np.testing.assert_allclose(res.values, plain.values, rtol=0, atol=1e-9)     # final fit: every row
    assert int(res.fit_mask.sum()) == 200 and int(res.holdout_mask.sum()) == 200
    assert [f.rows for f in res.folds] == [(1, 50), (51, 100), (101, 150), (151, 200)]
    assert np.all(res.rms_holdout_mm < 1.3 * NOISE_MM) and np.all(res.rms_holdout_mm > 0.8 * NOISE_MM)
    # cross-validated predictions differ from the final fit's (each block is out of sample)
    assert np.abs(res.holdout_predicted_mm - res.predicted_mm).max() > 1e-3
    assert_recovered(res, true_values())
    assert plain.rms_holdout_mm is None


def test_wrong_start_converges_through_the_multi_start():
    """A 6 s clock offset, freed, and start 0 with the yaw 180 deg off (--start): start 0 alone
    stops in a local minimum (yaw and time offset trade along the loop); the seeded
    multi-start still finds the truth."""
    text = standard_csv(time_offset_s=6.0)
    pr = problem_for(text, free=["time_offset_s"], handedness="right")
    pr.parameters = apply_options(pr.parameters, start=["frame.yaw_deg=-150"])
    fit_rows = parse_holdout("rows:101-200", pr.data.n)
    alone = calibrate(pr, fit_rows, n_starts=1, seed=0)
    assert alone.uncertainty.sigma_mm > 5 * NOISE_MM
    res = calibrate(pr, fit_rows, n_starts=8, seed=0)
    assert res.starts[0].rms_mm > 5 * NOISE_MM                  # the same wrong start, inside the multi-start
    assert res.uncertainty.sigma_mm == pytest.approx(NOISE_MM, rel=0.15)
    assert_recovered(res, {**true_values(), "time_offset_s": 6.0})
    assert res.value("time_offset_s") == pytest.approx(6.0, abs=0.05)
    assert 1 <= res.n_at_best < 8


def test_left_handed_measurement_frame_is_detected(two_cycles):
    text = standard_csv(mirror=True)
    pr = problem_for(text)
    res = calibrate(pr, parse_holdout("rows:101-200", pr.data.n), n_starts=4, seed=0)
    assert res.handedness == "left"
    assert res.other_handedness_cost > 100 * min(s.cost for s in res.starts)
    assert np.all(res.rms_holdout_mm < 1.3 * NOISE_MM)
    assert_recovered(res, true_values())


# --------------------------------------------------------------------------------------
# identifiability


def test_tip_only_small_bends_warn_that_zero_length_z_offset_and_gain_trade_off():
    """Only the tip moves, bending a little and not growing: its zero length, the z offset and
    its bending gain are nearly degenerate (docs/model.md §9) and the fit says so, naming
    them. (Without growth the extension gain is exactly degenerate with the zero length; it is
    fixed here, as a user would.)"""
    robot = true_robot()
    t, Q = circumnutation(TendrilModel(robot), cycles=1, bend_tip=0.15, grow_tip_mm=0.0, moving=("tip",))
    pr = problem_for(csv_text(t, *synthetic(robot, t, Q)), fix=["tip.extension_gain=1.15"])
    res = calibrate(pr, parse_holdout(None, pr.data.n), n_starts=2, seed=0)
    assert "middle: none of its motors moved" in " ".join(res.notes)
    assert not any(p.free for p in res.problem.parameters if p.name.startswith("middle."))
    degenerate = [w for w in res.warnings if "cannot be told apart" in w]
    assert degenerate, res.warnings
    named = " ".join(degenerate)
    for name in ("tip.zero_length_mm", "frame.z_mm", "tip.bending_gain"):
        assert name in named, res.warnings


def test_a_parameter_the_data_do_not_depend_on_is_reported(two_cycles):
    """The base never bends, so its bending gain has no effect: freeing it gives a warning and
    an infinite standard error instead of a made-up number."""
    pr = problem_for(two_cycles, free=["base.bending_gain"], handedness="right")
    res = calibrate(pr, parse_holdout(None, pr.data.n), n_starts=1, seed=0)
    assert any(w.startswith("base.bending_gain is not identified") for w in res.warnings), res.warnings
    assert res.standard_error("base.bending_gain") == np.inf
    assert res.value("base.bending_gain") == 1.0


# --------------------------------------------------------------------------------------
# pieces: parameters, interpolation, Jacobian


def test_default_parameters_free_and_fixed(two_cycles):
    pr = problem_for(two_cycles)
    status = {p.name: (p.free, p.status) for p in pr.parameters}
    assert status["base.bending_gain"] == (False, "fixed (section did not move)")
    assert status["middle.bending_gain_per_mm"] == (False, "fixed (default)")
    assert status["frame.tilt_x_deg"][0] is False and status["time_offset_s"][0] is False
    assert "base.zero_length_mm" not in status        # the base is not extensible
    zl = next(p for p in pr.parameters if p.name == "tip.zero_length_mm")
    assert (zl.lower, zl.upper, zl.value) == (98.0, 208.0, 98.0)
    t_off = next(p for p in pr.parameters if p.name == "time_offset_s")
    assert t_off.upper == pytest.approx(0.1 * 199 * DT_S)


def test_free_and_fix_options(two_cycles):
    data = parse_measurements(two_cycles, source="<synthetic>")
    params, _ = default_parameters(load_default_robot(), data)
    out = apply_options(params, free=["frame.tilt_x_deg,frame.tilt_y_deg"],
                        fix=["frame.yaw_deg=30", "tip.extension_gain"])
    by = {p.name: p for p in out}
    assert by["frame.tilt_x_deg"].free and by["frame.tilt_y_deg"].free
    assert not by["frame.yaw_deg"].free and by["frame.yaw_deg"].value == 30.0 and by["frame.yaw_deg"].user_value
    assert not by["tip.extension_gain"].free and by["tip.extension_gain"].value == 1.0
    with pytest.raises(CalibrationDataError, match=r"--free 'tip\.gain'.*unknown parameter.*tip\.bending_gain"):
        apply_options(params, free=["tip.gain"])
    with pytest.raises(CalibrationDataError, match=r"--fix 'frame\.yaw_deg=abc'.*NAME=VALUE"):
        apply_options(params, fix=["frame.yaw_deg=abc"])
    with pytest.raises(CalibrationDataError, match=r"within \[98, 208\] mm"):
        apply_options(params, fix=["tip.zero_length_mm=20"])
    with pytest.raises(CalibrationDataError, match="also given to --free"):
        apply_options(params, free=["frame.x_mm"], fix=["frame.x_mm"])
    started = {p.name: p for p in apply_options(params, start=["frame.yaw_deg=90,tip.bending_gain=0.5"])}
    assert started["frame.yaw_deg"].value == 90.0 and started["frame.yaw_deg"].free
    assert started["tip.bending_gain"].value == 0.5 and not started["tip.bending_gain"].user_value
    with pytest.raises(CalibrationDataError, match="--start 'frame.yaw_deg': expected NAME=VALUE"):
        apply_options(params, start=["frame.yaw_deg"])


def test_interpolation_is_linear_and_clamped():
    t = np.array([0.0, 1.0, 3.0])
    P = np.array([[0.0], [2.0], [6.0]]) * np.ones((1, 9))
    at, slope = interpolate_payout(t, P, np.array([-1.0, 0.5, 1.0, 2.0, 3.0, 4.0]))
    np.testing.assert_allclose(at[:, 0], [0.0, 1.0, 2.0, 4.0, 6.0, 6.0])
    np.testing.assert_allclose(slope[:, 0], [0.0, 2.0, 2.0, 2.0, 2.0, 0.0])


def test_jacobian_matches_finite_differences_with_everything_free(two_cycles):
    """The CasADi Jacobian and the chain rule through the interpolation (time offset)."""
    everything = ["frame.tilt_x_deg", "frame.tilt_y_deg", "time_offset_s", "middle.bending_gain_per_mm",
                  "tip.bending_gain_per_mm"]
    pr = problem_for(two_cycles, free=everything)
    v = pr.start_values()
    names = pr.names
    v[names.index("frame.yaw_deg")] = 25.0
    v[names.index("frame.tilt_x_deg")] = 2.0
    v[names.index("frame.tilt_y_deg")] = -3.0
    v[names.index("time_offset_s")] = 0.37            # between samples: the slope is defined
    v[names.index("middle.bending_gain_per_mm")] = 1e-3
    v[names.index("middle.zero_length_mm")] = 300.0
    _m, J = pr.evaluate(v, "left")
    for k, p in enumerate(pr.parameters):
        h = 1e-4 * max(1.0, abs(v[k])) if p.unit != "1/mm" else 1e-7
        up, dn = v.copy(), v.copy()
        up[k] += h
        dn[k] -= h
        fd = (pr.predict(up, "left") - pr.predict(dn, "left")) / (2 * h)
        np.testing.assert_allclose(J[:, :, k], fd, rtol=1e-5, atol=1e-6 * max(1.0, np.abs(fd).max()),
                                   err_msg=p.name)


def test_single_start_respects_fixed_values(two_cycles):
    pr = problem_for(two_cycles, fix=["frame.yaw_deg=30", "frame.z_mm=-80"], handedness="right")
    r = solve_start(pr, pr.start_values(), np.ones(pr.data.n, dtype=bool), "right")
    assert r.values[pr.names.index("frame.yaw_deg")] == 30.0
    assert r.values[pr.names.index("frame.z_mm")] == -80.0
    assert r.rms_mm < 1.2 * NOISE_MM
