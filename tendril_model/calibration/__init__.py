"""Calibration of the kinematic model to measured tip paths: problem, fit, identifiability, data, output, plot."""

from tendril_model.calibration.data import (
    REQUIRED_COLUMNS,
    CalibrationDataError,
    Holdout,
    Measurements,
    load_measurements,
    parse_holdout,
    parse_measurements,
)
from tendril_model.calibration.fit import CalibrationResult, FoldResult, StartResult, calibrate, solve_start
from tendril_model.calibration.identifiability import Uncertainty, identifiability_warnings, uncertainty
from tendril_model.calibration.output import fitted_robot_text, load_base, report_dict, validate_fitted
from tendril_model.calibration.plot import calibration_png
from tendril_model.calibration.problem import (
    CalibrationProblem,
    CalibrationResultError,
    Parameter,
    apply_options,
    default_parameters,
    interpolate_payout,
    measurement_function,
)

__all__ = [
    "REQUIRED_COLUMNS",
    "CalibrationDataError",
    "CalibrationProblem",
    "CalibrationResult",
    "CalibrationResultError",
    "FoldResult",
    "Holdout",
    "Measurements",
    "Parameter",
    "StartResult",
    "Uncertainty",
    "apply_options",
    "calibrate",
    "calibration_png",
    "default_parameters",
    "fitted_robot_text",
    "identifiability_warnings",
    "interpolate_payout",
    "load_base",
    "load_measurements",
    "measurement_function",
    "parse_holdout",
    "parse_measurements",
    "report_dict",
    "solve_start",
    "uncertainty",
    "validate_fitted",
]
