"""Trade-off detection and treatment (tendril_model/calibration/regularise.py) and the paired
fold spread of the model choice (select.py), on hand-made inputs with known answers. Units: mm,
dimensionless gains."""

from __future__ import annotations

import numpy as np
import pytest
from test_statics_calibration import REAL

from tendril_model import load_default_robot
from tendril_model.calibration import CalibrationProblem, default_parameters, load_measurements
from tendril_model.calibration.regularise import (
    EXTENSION_GAIN_SD,
    ZERO_LENGTH_SD_MM,
    traded_pairs,
    treatments,
    variant,
)
from tendril_model.calibration.select import choose, fold_spread


def test_traded_pairs_takes_only_correlations_beyond_the_threshold():
    names = ["a", "b", "c"]
    corr = np.array([[1.0, -0.96, 0.5], [-0.96, 1.0, 0.951], [0.5, 0.951, 1.0]])
    assert traded_pairs(names, corr) == [("a", "b", -0.96), ("b", "c", 0.951)]
    corr[0, 1] = corr[1, 0] = np.nan
    assert traded_pairs(names, corr) == [("b", "c", 0.951)]


@pytest.fixture(scope="module")
def compression():
    data = load_measurements(REAL)
    params, notes = default_parameters(load_default_robot(), data, "compression")
    return CalibrationProblem(load_default_robot(), data, params, "right", notes, model_kind="compression")


def test_treatments_give_priors_only_to_parameters_with_a_physical_source(compression):
    pairs = [("tip.extension_gain", "middle.compression_mm_per_mm", -0.99),
             ("tip.zero_length_mm", "frame.z_mm", -0.998), ("tip.bending_gain", "frame.z_mm", 0.999)]
    items, untreated = treatments(compression, pairs)
    by = {t.parameter: t for t in items}
    assert set(by) == {"tip.extension_gain", "tip.zero_length_mm"}
    assert (by["tip.extension_gain"].mean, by["tip.extension_gain"].sd) == (1.0, EXTENSION_GAIN_SD)
    assert (by["tip.zero_length_mm"].mean, by["tip.zero_length_mm"].sd) == (98.0, ZERO_LENGTH_SD_MM)
    assert by["tip.zero_length_mm"].partners == (("frame.z_mm", -0.998),)
    assert untreated == ["tip.bending_gain ~ frame.z_mm (+0.999): neither has a physical prior; left to the data"]
    pr = variant(compression, items, "prior")
    p = {q.name: q for q in pr.parameters}
    assert p["tip.extension_gain"].free and p["tip.extension_gain"].prior == (1.0, EXTENSION_GAIN_SD)
    fx = {q.name: q for q in variant(compression, items, "fixed").parameters}
    assert not fx["tip.extension_gain"].free and fx["tip.extension_gain"].value == 1.0
    assert fx["frame.z_mm"].free and compression.parameters[compression.names.index("tip.extension_gain")].prior is None


def test_fold_spread_is_the_paired_mean_and_standard_error():
    a = np.array([[1.0, 2.0, 3.0], [2.0, 2.0, 5.0], [3.0, 2.0, 4.0]])
    b = np.array([[0.0, 2.0, 3.0], [1.0, 2.5, 3.0], [1.0, 1.5, 3.0]])
    mean, se = fold_spread(a, b)
    # a - b = [[1, 0, 0], [1, -0.5, 2], [2, 0.5, 1]]
    np.testing.assert_allclose(mean, [4 / 3, 0.0, 1.0])
    np.testing.assert_allclose(se, [np.sqrt(1 / 3) / np.sqrt(3), 0.5 / np.sqrt(3), 1.0 / np.sqrt(3)])


def test_choose_stays_strict_and_names_the_spread():
    cv = {"kinematic": [5.0, 4.0, 1.80], "statics": [3.0, 2.0, 1.85], "compression": [4.9, 3.9, 1.80]}
    folds = {"kinematic": np.array([[5.0, 4.0, 1.8], [5.0, 4.0, 1.8]]),
             "statics": np.array([[3.0, 2.0, 1.8], [3.0, 2.0, 1.9]]),
             "compression": np.array([[4.9, 3.9, 1.8], [4.9, 3.9, 1.8]])}
    best, why = choose(cv, "kinematic", folds=folds)
    assert best == "compression"
    assert "statics (4.05 mm) is worse than kinematic on at least one axis (z: +0.05 mm; per-fold difference " \
           "+0.05 +- 0.05 mm s.e. over 2 folds)" in why
