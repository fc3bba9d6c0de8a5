"""The fitted robot file's own kinematics, judged on the recordings it was calibrated from.

A recordings calibration chooses a mechanics model (``slack``: tendons that go slack, stretch,
stiffness ratios; :mod:`tendril_model.calibration.tendons`) that a robot file cannot carry:
its kinematics are constant curvature per section with parallel tendon routing and a bending
gain per section (docs/model.md §9). Plans, ``verify`` and the clearance margins use the
file's kinematics, so the error a plan inherits is theirs, not the chosen model's. This module
fits what the file can hold (the three bending gains, with the tracker frame and the marker
offset) on the same rows, judges it the same way (blocked cross-validation in time, forward
chaining, the separate validation file) and gives the figures the file records as
``robot_model_prediction_rms_mm``.

The prediction of a recorded row: the tendon pulls are tendon length changes (+ = shorter)
from the zero reference; the model's inverse map (:meth:`TendrilModel.calibrated_tip_function`,
the same expressions as the planner's) gives the shape with every non-extensible section held
at its length (extension gain 0: a common pull of a section's three tendons is taken up by the
tendons, not the backbone); the tip and its frame place the marker in the tracker frame by a
rotation vector and a translation, as the ``slack`` model does. Units: pulls, tips and errors
in mm (tracker frame for tips), angles in deg, gains dimensionless.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from tendril_model.calibration.select import scores
from tendril_model.calibration.tendon_fit import blocked_predictions, least_squares_exact
from tendril_model.calibration.tendons import _rotvec_matrix
from tendril_model.kinematics import CALIBRATION_FIELDS, N_SECTIONS, TendrilModel

FRAME_NAMES = ("frame.rot_x_deg", "frame.rot_y_deg", "frame.rot_z_deg", "frame.x_mm", "frame.y_mm", "frame.z_mm",
               "marker.x_mm", "marker.y_mm", "marker.z_mm")
GAIN_NAMES = tuple(f"{s}.bending_gain" for s in ("base", "middle", "tip"))
GAIN_BOUNDS = (0.2, 5.0)       # ASSUMED: a gain outside says the geometry in the file is wrong
_GAIN = CALIBRATION_FIELDS.index("bending_gain")
_EXTENSION = CALIBRATION_FIELDS.index("extension_gain")
_PER_SECTION = len(CALIBRATION_FIELDS)


def _rotation(w_deg: ca.SX) -> ca.SX:
    """Rotation matrix of a rotation vector (deg), Rodrigues; the same map as
    :func:`tendril_model.calibration.tendons.frame_transform`."""
    w = w_deg * (np.pi / 180.0)
    th = ca.sqrt(ca.dot(w, w) + 1e-30)
    K = ca.vertcat(ca.horzcat(0, -w[2], w[1]), ca.horzcat(w[2], 0, -w[0]), ca.horzcat(-w[1], w[0], 0))
    return ca.SX.eye(3) + ca.sin(th) / th * K + (1 - ca.cos(th)) / th ** 2 * (K @ K)


def _calibration(model: TendrilModel, gains: ca.SX) -> ca.SX:
    """The model's calibration vector with the bending gains replaced and every non-extensible
    section's extension gain 0 (its length stays its zero-reference length)."""
    cal = ca.SX(ca.DM(np.asarray(model.calibration, dtype=float)))
    for j, sec in enumerate(model.robot.sections):
        cal[_PER_SECTION * j + _GAIN] = gains[j]
        if not sec.extensible:
            cal[_PER_SECTION * j + _EXTENSION] = 0.0
    return cal


def measurement_function(model: TendrilModel) -> ca.Function:
    """``m(pull (9, mm), params (12)) -> (tip (3, mm, tracker), d tip / d params (3 x 12))``,
    params the :data:`FRAME_NAMES` then the :data:`GAIN_NAMES`."""
    pull = ca.SX.sym("pull", 9)
    params = ca.SX.sym("params", len(FRAME_NAMES) + N_SECTIONS)
    gains = params[len(FRAME_NAMES):]
    p, q = model.calibrated_tip_function()(-pull * 1e-3, _calibration(model, gains))
    _, R_tip = model.tip_pose(q)
    marker = p * 1e3 + R_tip @ params[6:9]
    m = _rotation(params[0:3]) @ marker + params[3:6]
    return ca.Function("file_model_tip", [pull, params], [m, ca.densify(ca.jacobian(m, params))], ["pull", "params"],
                       ["tip", "J"])


@dataclass
class FileModelFit:
    """The file's kinematics fitted to the recordings: values (:data:`FRAME_NAMES`, then
    :data:`GAIN_NAMES`), and the scores (:func:`tendril_model.calibration.select.scores`) of the
    fit, the blocked CV, the forward chaining and the validation file (or ``None``)."""

    values: np.ndarray
    predicted_mm: np.ndarray        # the fit's tips on the training rows (n, 3, mm, tracker)
    fit_scores: dict[str, Any]
    cv_scores: dict[str, Any]
    forward_scores: dict[str, Any]
    validation: dict[str, Any] | None
    folds: int

    @property
    def gains(self) -> tuple[float, float, float]:
        return tuple(float(g) for g in self.values[len(FRAME_NAMES):])  # type: ignore[return-value]

    def as_dict(self) -> dict[str, Any]:
        names = FRAME_NAMES + GAIN_NAMES
        return {"what": "the fitted robot file's own kinematics (what plans, verify and the margins use): "
                        "constant curvature, parallel routing, the fitted tendon angles, a bending gain per "
                        "section; tracker frame and marker fitted with it",
                "parameters": {n: round(float(v), 6) for n, v in zip(names, self.values, strict=True)},
                "fit": self.fit_scores,
                "cross_validation": {"kind": f"blocked, {self.folds} contiguous folds", **self.cv_scores},
                "forward_chaining": {"kind": f"blocked, {self.folds} blocks, fit on the earlier ones",
                                     **self.forward_scores},
                "validation": self.validation}


class FileModel:
    """Fits and predictions of one robot file's kinematics (see the module docstring)."""

    def __init__(self, model: TendrilModel) -> None:
        self.model = model
        self.function = measurement_function(model)

    def predict(self, values: np.ndarray, pull_mm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Tips (n, 3, mm, tracker) and their Jacobian (n, 3, 12) for pulls (n, 9, mm, section-major)."""
        tip, J = self.model.evaluate(self.function, pull_mm, np.asarray(values, dtype=float))
        return tip, J

    def fit(self, pull_mm: np.ndarray, tip_mm: np.ndarray, start: np.ndarray) -> np.ndarray:
        """Least squares (trust-region reflective, exact Jacobian) of the tip residuals from
        ``start``; the gains within :data:`GAIN_BOUNDS`."""
        lo = np.r_[np.full(len(FRAME_NAMES), -np.inf), np.full(N_SECTIONS, GAIN_BOUNDS[0])]
        hi = np.r_[np.full(len(FRAME_NAMES), np.inf), np.full(N_SECTIONS, GAIN_BOUNDS[1])]

        def residual_and_jacobian(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            m, J = self.predict(x, pull_mm)
            return (m - tip_mm).ravel(), J.reshape(-1, len(x))

        return least_squares_exact(residual_and_jacobian, start, lo, hi, 1e-10, 200).x

    def judge(self, pull_mm: np.ndarray, tip_mm: np.ndarray, start: np.ndarray, folds: int,
              val_pull_mm: np.ndarray | None = None, val_tip_mm: np.ndarray | None = None) -> FileModelFit:
        """Fit on every row, blocked CV in ``folds`` contiguous folds and forward chaining (each
        fold from ``start``, as :func:`tendril_model.calibration.tendon_fit.blocked_cv`), and
        the validation rows when given."""
        def fit_predict(train: np.ndarray, rows: np.ndarray) -> np.ndarray:
            return self.predict(self.fit(pull_mm[train], tip_mm[train], start), pull_mm[rows])[0]

        contiguous, forward_ = blocked_predictions(len(tip_mm), folds, fit_predict)
        values = self.fit(pull_mm, tip_mm, start)
        val = None
        if val_pull_mm is not None and val_tip_mm is not None:
            val = scores(self.predict(values, val_pull_mm)[0], val_tip_mm)
        predicted = self.predict(values, pull_mm)[0]
        return FileModelFit(values, predicted, scores(predicted, tip_mm), scores(contiguous, tip_mm),
                            scores(forward_, tip_mm), val, folds)


def planner_tips(model: TendrilModel, values: np.ndarray, pull_mm: np.ndarray) -> np.ndarray:
    """Tips (n, 3, mm, tracker) of pulls as the planner's own functions of a loaded robot file
    give them: ``q_from_lengths`` of the zero reference's tendon lengths shortened by the
    pulls, every non-extensible section set to its length, ``tip_pose``; the frame and marker
    of ``values`` (:data:`FRAME_NAMES`; the file carries the gains). The check that the
    written file reproduces :class:`FileModel`'s fit."""
    L0 = model.evaluate(model.tendon_lengths, model.q_reference())[0][0]
    q = model.evaluate(model.q_from_lengths, L0[None, :] - np.asarray(pull_mm, dtype=float) * 1e-3)[0]
    for j, sec in enumerate(model.robot.sections):
        if not sec.extensible:
            q[:, 3 * j] = sec.calibration.zero_length_m
    p, R = model.evaluate(model.tip_pose, q)
    marker = p * 1e3 + np.einsum("nij,j->ni", R, values[6:9])
    return marker @ _rotvec_matrix(np.radians(values[0:3])).T + values[3:6]
