"""The middle's coupling to the tip's extension (``[sections.calibration] compression_mm_per_mm``,
docs/model.md §9): shown middle length ``s_m = z_m + g_e,m (s_g,m - z_m) + c (s_g,t - z_t)``.
Checked against a hand computation, the independent checker's own reading of the robot file
(the inverse map with couplings: tests/test_model_calibration_map.py), and the calibration that
fits it (the written robot must predict what was
fitted). Units: m and rad inside, mm in robot files and measurements.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest

from planner.independent.robot_file import read_robot
from planner.independent.tendons import count_limits as independent_count_limits
from planner.independent.tendons import shapes_from_counts
from tendril_model import RobotInputError, TendrilModel, parse_robot
from tendril_model.actuation import Actuation
from tendril_model.calibration import (
    CalibrationProblem,
    calibrate,
    default_parameters,
    fitted_robot_text,
    load_base,
    load_measurements,
    parse_holdout,
    validate_fitted,
)
from tendril_model.calibration.output import check_written_robot
from tendril_model.calibration.problem import CalibrationResultError
from tendril_model.description import default_robot_text

REAL = Path(__file__).resolve().parent / "data" / "shared" / "data" / "real" / "tip_circumnutation_fit.csv"


def _doc(**middle: float) -> dict:
    doc = tomllib.loads(default_robot_text())
    doc["sections"][1].setdefault("calibration", {}).update(middle)
    doc["sections"][2]["calibration"].update(extension_gain=0.8)
    return doc


def test_tip_pay_out_lengthens_the_middle_by_the_coupling_times_the_tips_geometric_extension():
    """Hand-computed: all three tip tendons paid out 20 mm, the rest held, robot straight: the
    tip's geometric extension is 20 mm; it shows 0.8 x 20 = 16 mm, and the middle 0.5 x 20 = 10 mm."""
    robot = parse_robot(_doc(compression_mm_per_mm=0.5), "coupled")
    m = TendrilModel(robot)
    L0 = m.evaluate(m.tendon_lengths, m.q_reference()[None, :])[0][0]
    L = L0.copy()
    L[6:9] += 0.020
    q = m.evaluate(m.q_from_lengths, L[None, :])[0][0]
    np.testing.assert_allclose(q[[0, 3, 6]], [0.616, 0.290 + 0.010, 0.098 + 0.016], atol=1e-12)
    np.testing.assert_allclose(q[[1, 2, 4, 5, 7, 8]], 0.0, atol=1e-12)
    np.testing.assert_allclose(m.evaluate(m.tendon_lengths, q[None, :])[0][0], L, atol=1e-12)


def test_the_independent_checker_reads_the_same_coupled_shape_and_count_limits():
    """A second implementation (planner/independent, NumPy from the TOML document) of counts ->
    shown shapes and of the count limits, on a bent, extended robot with the coupling."""
    doc = _doc(compression_mm_per_mm=-0.35, extension_gain=1.2)
    robot = parse_robot(doc, "coupled")
    m, act = TendrilModel(robot), Actuation(TendrilModel(robot))
    rng = np.random.default_rng(5)
    Q = np.tile(m.q_reference(), (6, 1))
    Q[:, 1:3] = rng.uniform(-0.2, 0.2, (6, 2))
    Q[:, 3] = rng.uniform(0.30, 0.45, 6)
    Q[:, 4:6] = rng.uniform(-0.3, 0.3, (6, 2))
    Q[:, 6] = rng.uniform(0.11, 0.19, 6)
    Q[:, 7:9] = rng.uniform(-0.4, 0.4, (6, 2))
    counts = act.counts_exact(m.evaluate(m.tendon_lengths, Q)[0])
    spec = read_robot(doc, "coupled")
    np.testing.assert_allclose(shapes_from_counts(spec, counts), Q, atol=1e-9)
    lo, hi = act.position_limits()
    ilo, ihi = independent_count_limits(spec)
    assert np.all(np.abs(lo - ilo) <= 1) and np.all(np.abs(hi - ihi) <= 1)
    # the coupling widens the middle's tendons' count range: a wrong limit would clip real shapes
    lo0, hi0 = Actuation(TendrilModel(parse_robot(_doc(extension_gain=1.2), "plain"))).position_limits()
    assert np.all(hi[3:6] - lo[3:6] > hi0[3:6] - lo0[3:6])


@pytest.mark.parametrize(("where", "value", "expected"), [
    ("middle", {"compression_mm": 0.3}, r"sections\[1\]\.middle\.calibration\.compression_mm: expected one of"),
    ("tip", {"compression_mm_per_mm": 0.3}, r"sections\[2\]\.tip\.calibration\.compression_mm_per_mm: expected 0"),
    ("base", {"compression_mm_per_mm": 0.3}, r"sections\[0\]\.base\.calibration\.compression_mm_per_mm: expected 0"),
    ("middle", {"compression_mm_per_mm": 1.5}, r"compression_mm_per_mm: expected within \[-1, 1\]"),
])
def test_a_calibration_key_the_model_does_not_read_is_refused(where, value, expected):
    """A key the loader would ignore is a model term silently dropped: refused, one line."""
    doc = tomllib.loads(default_robot_text())
    j = {"base": 0, "middle": 1, "tip": 2}[where]
    doc["sections"][j].setdefault("calibration", {}).update(value)
    with pytest.raises(RobotInputError, match=expected):
        parse_robot(doc, "edited.toml")


def test_the_written_compression_robot_predicts_what_was_fitted():
    """On the real rows: the compression model's robot file, read back by the loader, predicts
    the fit's tips (to the 7 significant digits it is written with). Without the coupling key
    (what the loader used to ignore) the same file is off by tens of mm in z and is refused."""
    robot, base_text = load_base(None)
    data = load_measurements(REAL)
    params, notes = default_parameters(robot, data, "compression")
    problem = CalibrationProblem(robot, data, params, "right", notes, model_kind="compression")
    result = calibrate(problem, parse_holdout(None, data.n), n_starts=2, seed=0)
    assert abs(result.value("middle.compression_mm_per_mm")) > 0.1
    text = fitted_robot_text(result, base_text)
    assert check_written_robot(result, validate_fitted(text, "fitted.toml")) < 1e-3
    dropped = "\n".join(line for line in text.splitlines() if not line.startswith("compression_mm_per_mm"))
    with pytest.raises(CalibrationResultError, match="does not reproduce the compression fit"):
        check_written_robot(result, validate_fitted(dropped, "fitted.toml"))
