"""The whole calibration of a robot with non-extensible sections from motion-capture recordings:
mapping, every coupled-tendon model fitted, cross-validated in time blocks, validated on a
separate file, the best chosen, and the fitted robot file with its expected prediction error.

Units: mm and deg in files and reports, tracker frame for tips.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import tomlkit

from tendril_model.calibration.data import CalibrationDataError
from tendril_model.calibration.file_model import FRAME_NAMES, FileModel, FileModelFit, planner_tips
from tendril_model.calibration.mapping import TURN_DEG, Mapping
from tendril_model.calibration.problem import CalibrationResultError
from tendril_model.calibration.recordings import Recording
from tendril_model.calibration.select import choose, scores
from tendril_model.calibration.tendon_fit import CrossValidation, Fit, blocked_cv, fit
from tendril_model.calibration.tendons import Geometry, model_spec, predict, with_directions
from tendril_model.description import RobotDescription
from tendril_model.kinematics import TendrilModel

TENDON_MODELS = ("pcc", "slack")
BASELINE = "pcc"


def geometry(robot: RobotDescription) -> Geometry:
    """Section lengths, tendon radii (mm) and tendon angles (rad) of a non-extensible robot."""
    ext = [s.name for s in robot.sections if s.extensible]
    if ext:
        raise CalibrationDataError(f"{robot.source}: sections.{ext[0]}.extensible: the recordings models (pcc, "
                                   f"slack) are for non-extensible sections; expected extensible = false (write the "
                                   f"robot with tendril robot init)")
    return Geometry(tuple(s.length_min_m * 1e3 for s in robot.sections),   # type: ignore[arg-type]
                    tuple(s.tendon_radius_m * 1e3 for s in robot.sections),  # type: ignore[arg-type]
                    tuple(a for s in robot.sections for a in s.tendon_angles_rad))


def turned(geom: Geometry, mapping: Mapping) -> Geometry:
    """``geom`` with each section's tendon angles turned by ``mapping.section_turn_deg``."""
    if not any(mapping.section_turn_deg):
        return geom
    return Geometry(geom.lengths_mm, geom.radii_mm,
                    tuple(float(a) for a in np.radians(mapping.nominal_deg(np.degrees(geom.angles_rad)))))


@dataclass
class ModelRun:
    """One model: the fit on every training row, its blocked CV and its validation."""

    kind: str
    fit: Fit
    fit_scores: dict[str, Any]
    cv: CrossValidation
    cv_scores: dict[str, Any]
    forward_scores: dict[str, Any]
    validation: dict[str, Any] | None


@dataclass
class TendonCalibration:
    """Everything the report and the fitted robot need."""

    mapping: Mapping
    geometry: Geometry
    runs: dict[str, ModelRun]
    chosen: str
    reason: str
    notes: list[str] = field(default_factory=list)
    file_model: FileModelFit | None = None      # the robot file's own kinematics (fit_file_model)


ORDER_STRIDE = 4     # every 4th training row joins the single pulls in the section-order fits
ORDER_REFITS = 2     # the best orders of those short fits, fitted again on every training row


def order_sections(geom: Geometry, rec: Recording, nominal_deg: list[float], data: Recording) -> Mapping:
    """The mapping of ``rec`` with its pull columns split into sections, and the triples assigned
    to sections, as the ``slack`` fits find best: every candidate split of the directions
    (:func:`tendril_model.calibration.mapping.candidate_splits`: one unless the directions leave
    several about equally near 120 deg apart, at most ``SPLITS_MAX``) in each of the 6 orders, a
    short fit each, on the single-pull rows of ``rec`` and every ``ORDER_STRIDE``-th row of the
    training data ``data`` (single pulls alone hardly tell the orders apart, the combined motions
    do); the ``ORDER_REFITS`` best of all of them fitted again on every row of ``data`` (the final
    fit's rows and evaluations), and the best of those taken. The tip motion per mm orders them
    in most robots; this checks it against the mechanics. Each fit is centred on the robot file's
    tendon angles turned by that mapping's ``section_turn_deg``
    (:mod:`tendril_model.calibration.mapping`). The returned mapping's ``section_order`` and
    ``section_order_full`` are its own split's fits; ``split_fits`` every split's."""
    import itertools
    from dataclasses import replace

    from tendril_model.calibration.mapping import identify_mapping, tracker_axis

    axis = tracker_axis(data)
    nominal = np.asarray(nominal_deg)
    n_splits = len(identify_mapping(rec, nominal, (0, 1, 2), axis).splits)
    rms: dict[tuple[int, str], float] = {}
    tried: dict[tuple[int, str], tuple[Mapping, Geometry]] = {}
    for split in range(n_splits):
        for order in itertools.permutations(range(3)):
            m = identify_mapping(rec, nominal, order, axis, split)
            g = turned(geom, m)
            rows = np.array(m.single_pull_rows)
            spec = model_spec("slack", g)
            pull = np.vstack([with_directions(m.pulls(rec.servo_mm))[rows],
                              with_directions(m.pulls(data.servo_mm))[::ORDER_STRIDE]])
            tip = np.vstack([rec.tip_mm[rows], data.tip_mm[::ORDER_STRIDE]])
            f = fit("slack", spec, g, pull, tip, _start("slack", g, data, m, None), max_nfev=30)
            key = (split, "".join(str(i) for i in order))
            rms[key] = round(float(np.sqrt(np.mean((predict("slack", spec, f.values, g, pull) - tip) ** 2))), 4)
            tried[key] = (m, g)
    full: dict[tuple[int, str], float] = {}
    for key in sorted(rms, key=lambda k: rms[k])[:ORDER_REFITS]:
        m, g = tried[key]
        spec = model_spec("slack", g)
        pull = with_directions(m.pulls(data.servo_mm))
        f = fit("slack", spec, g, pull, data.tip_mm, _start("slack", g, data, m, None), max_nfev=100)
        full[key] = round(float(np.sqrt(np.mean((predict("slack", spec, f.values, g, pull) - data.tip_mm) ** 2))), 4)
    best = min(full, key=lambda k: full[k])

    def of(split: int, d: dict[tuple[int, str], float]) -> dict[str, float]:
        return {k: v for (s, k), v in d.items() if s == split}

    fits = tuple({"section_order_fit_rms_mm": of(s, rms), "section_order_full_fit_rms_mm": of(s, full)}
                 for s in range(n_splits))
    return replace(tried[best][0], section_order=of(best[0], rms), section_order_full=of(best[0], full),
                   split_fits=fits)


def _start(kind: str, geom: Geometry, data: Recording, mapping: Mapping, prev: Fit | None) -> np.ndarray:
    """Start values: the frame yaw from the mapping's base tendon 0 direction, the origin from
    the first row, both about the backbone axis the mapping found (``mapping.tracker_axis``,
    the tracker z unless turned); values shared with the previous model's fit taken from it."""
    from scipy.spatial.transform import Rotation

    spec = model_spec(kind, geom)
    s = spec.start.copy()
    names = list(spec.names)
    yaw = math.remainder(mapping.directions_deg[0] - math.degrees(geom.angles_rad[0]), 360.0)
    turn = np.eye(3) if mapping.tracker_axis is None else mapping.tracker_axis.rotation()
    rotvec = Rotation.from_matrix(turn.T @ Rotation.from_euler("z", yaw, degrees=True).as_matrix())
    for a, v in zip("xyz", rotvec.as_rotvec(degrees=True), strict=True):
        s[names.index(f"frame.rot_{a}_deg")] = v
    origin = data.tip_mm[0] - turn.T @ np.array([0.0, 0.0, sum(geom.lengths_mm)])
    for a, v in zip("xyz", origin, strict=True):
        s[names.index(f"frame.{a}_mm")] = v
    if prev is not None:
        for i, n in enumerate(names):
            if n in prev.spec.names:
                s[i] = prev.values[prev.spec.names.index(n)]
    return s


def run_model(kind: str, geom: Geometry, data: Recording, mapping: Mapping, validate: Recording | None,
              prev: Fit | None, folds: int) -> ModelRun:
    """Fit ``kind`` on every row of ``data``, cross-validate it in time blocks, validate it."""
    spec = model_spec(kind, geom)
    pull = with_directions(mapping.pulls(data.servo_mm))
    f = fit(kind, spec, geom, pull, data.tip_mm, _start(kind, geom, data, mapping, prev), max_nfev=100)
    cv = blocked_cv(kind, spec, geom, pull, data.tip_mm, f.values, folds=folds)
    val = None
    if validate is not None:
        val_pull = with_directions(mapping.pulls(validate.servo_mm))
        val = scores(predict(kind, spec, f.values, geom, val_pull), validate.tip_mm)
    return ModelRun(kind, f, scores(predict(kind, spec, f.values, geom, pull), data.tip_mm), cv,
                    scores(cv.contiguous_mm, data.tip_mm), scores(cv.forward_mm, data.tip_mm), val)


def calibrate_recordings(robot: RobotDescription, data: Recording, mapping: Mapping, model: str = "auto",
                         validate: Recording | None = None, folds: int = 5) -> TendonCalibration:
    """Every model (or just ``model``), blocked CV, validation; ``auto`` picks by the CV."""
    if model not in ("auto", *TENDON_MODELS):
        raise CalibrationDataError(f"--model {model!r}: for recordings expected auto, {', '.join(TENDON_MODELS)}")
    if not 2 <= folds <= data.n // 10:
        raise CalibrationDataError(f"--folds {folds}: expected 2 to {data.n // 10} (at least 10 rows per block)")
    geom = turned(geometry(robot), mapping)
    runs: dict[str, ModelRun] = {}
    prev = None
    for kind in TENDON_MODELS if model == "auto" else (model,):
        runs[kind] = run_model(kind, geom, data, mapping, validate, prev, folds)
        prev = runs[kind].fit
    if model == "auto":
        chosen, why = choose({k: r.cv_scores["rms_xyz_mm"] for k, r in runs.items()}, BASELINE)
    else:
        chosen, why = model, f"{model}: given by --model"
    notes = []
    if any(mapping.section_turn_deg):
        turns = ", ".join(f"{s} {t:+.1f} deg" for s, t in zip(("base", "middle", "tip"), mapping.section_turn_deg,
                                                              strict=True) if t)
        notes.append(f"the single pulls point more than {TURN_DEG:g} deg from the robot file's tendon angles: the "
                     f"fits start from and are bounded about those angles turned by {turns} "
                     f"(mapping.section_turn_deg); check the file's tendon_angles_deg")
    if len(mapping.splits) > 1:
        notes.append(f"the pull directions leave {len(mapping.splits)} splits into sections about equally near 120 deg "
                     f"apart (two sections' tendons point alike): the section-order fits chose split {mapping.split} "
                     f"(mapping.split_candidates); check the mapping")
    return TendonCalibration(mapping, geom, runs, chosen, why, notes)


def report_section(cal: TendonCalibration) -> dict[str, Any]:
    """The recordings part of the JSON report: mapping, every model's tables, the choice."""
    models = {}
    for k, r in cal.runs.items():
        spec = r.fit.spec
        models[k] = {"fit": r.fit_scores, "cross_validation": {"kind": f"blocked, {r.cv.folds} contiguous folds",
                                                               **r.cv_scores},
                     "forward_chaining": {"kind": f"blocked, {r.cv.folds} blocks, fit on the earlier ones",
                                          **r.forward_scores},
                     "validation": r.validation,
                     "parameters": {n: {"value": round(float(v), 6), "unit": u,
                                        "standard_error": None if not np.isfinite(e) else round(float(e), 6)}
                                    for n, v, u, e in zip(spec.names, r.fit.values, spec.units,
                                                          r.fit.standard_errors, strict=True)},
                     "strong_correlations": correlated(r.fit)}
    chosen = cal.runs[cal.chosen]
    return {"mapping": cal.mapping.as_dict(), "models": models, "chosen_model": cal.chosen, "why": cal.reason,
            "notes": list(cal.notes),
            "robot_file_model": None if cal.file_model is None else cal.file_model.as_dict(),
            "validation": chosen.validation, "prediction_rms_mm": chosen.cv_scores["rms_xyz_mm"],
            "prediction_error_kind": "blocked-cv"}


def fit_file_model(cal: TendonCalibration, fitted: RobotDescription, data: Recording,
                   validate: Recording | None) -> FileModelFit:
    """The robot file's own kinematics (:mod:`tendril_model.calibration.file_model`) fitted and
    judged like the models: its bending gains, frame and marker on every training row, blocked
    CV in the chosen model's folds, forward chaining, the validation file. ``fitted`` is the
    robot with the mapping and the chosen model's tendon angles (:func:`fitted_text` without a
    file model); the start is the chosen model's frame and marker with gains 1."""
    run = cal.runs[cal.chosen]
    v = dict(zip(run.fit.spec.names, run.fit.values, strict=True))
    start = np.array([v[n] for n in FRAME_NAMES] + [1.0, 1.0, 1.0])
    pull = cal.mapping.pulls(data.servo_mm)
    val = (None, None) if validate is None else (cal.mapping.pulls(validate.servo_mm), validate.tip_mm)
    return FileModel(TendrilModel(fitted)).judge(pull, data.tip_mm, start, run.cv.folds, *val)


REPRODUCE_TOLERANCE_MM = 1e-3


def check_file_model(cal: TendonCalibration, written: RobotDescription, data: Recording) -> float:
    """The largest difference (mm) between the file model's fitted tips and those the written
    robot file gives through the planner's own functions (:func:`planner_tips`) on the training
    rows; above :data:`REPRODUCE_TOLERANCE_MM` raises :class:`CalibrationResultError` (exit 1,
    nothing written): the margins would otherwise rest on an error measured for another model."""
    fm = cal.file_model
    assert fm is not None
    gap = float(np.max(np.abs(planner_tips(TendrilModel(written), fm.values, cal.mapping.pulls(data.servo_mm))
                              - fm.predicted_mm)))
    if not gap <= REPRODUCE_TOLERANCE_MM:
        raise CalibrationResultError(f"the fitted robot description does not reproduce the fit of its own kinematics: "
                                     f"its tips differ by up to {gap:.3g} mm; nothing written")
    return gap


def correlated(f: Fit, limit: float = 0.95) -> list[list[Any]]:
    free = [n for n, lo, hi in zip(f.spec.names, f.spec.lower, f.spec.upper, strict=True) if lo < hi]
    out = []
    for i in range(len(free)):
        for j in range(i + 1, len(free)):
            c = float(f.correlation[i, j])
            if abs(c) >= limit:
                out.append([free[i], free[j], round(c, 3)])
    return out


def fitted_text(cal: TendonCalibration, base_text: str, data_label: str, data_sha256: str) -> str:
    """The base robot file with the identified motors, the fitted tendon angles and the
    ``[calibration]`` table (the chosen model, its parameters and its blocked-CV error); with
    ``cal.file_model`` (:func:`fit_file_model`) also the bending gains of the file's own
    kinematics and their blocked-CV error (``robot_model_prediction_rms_mm``)."""
    doc = tomlkit.parse(base_text)
    run = cal.runs[cal.chosen]
    v = dict(zip(run.fit.spec.names, run.fit.values, strict=True))
    fm = cal.file_model
    for j, sec in enumerate(doc["sections"]):
        sec["motors"] = [int(cal.mapping.columns[3 * j + k]) for k in range(3)]
        sec["motors"].comment("identified by tendril calibrate: servo columns in file order, 0-based")
        sec["tendon_angles_deg"] = [round(v[f"tendon{3 * j + k}.angle_deg"], 4) for k in range(3)]
        sec["tendon_angles_deg"].comment(f"fitted by tendril calibrate ({cal.chosen})")
        if fm is not None:
            if "calibration" not in sec:
                sec["calibration"] = tomlkit.table()
            sec["calibration"]["bending_gain"] = round(fm.gains[j], 6)
            sec["calibration"]["bending_gain"].comment("fitted by tendril calibrate: this file's own kinematics")
    if "calibration" in doc:
        del doc["calibration"]
    t = tomlkit.table()
    t.add(tomlkit.comment("Written by tendril calibrate (docs/calibration.md): the chosen model, its expected"))
    t.add(tomlkit.comment("prediction error (blocked cross-validation, tip, per axis, mm) and its parameters."))
    t["model"] = cal.chosen
    t["prediction_rms_mm"] = [round(float(x), 3) for x in run.cv_scores["rms_xyz_mm"]]
    t["prediction_error_kind"] = "blocked-cv"
    t["prediction_euclidean_rmse_mm"] = round(float(run.cv_scores["euclidean_rmse_mm"]), 3)
    # the file's kinematics (constant curvature, these tendon angles) leave out the chosen
    # model's mechanics (slack, stretch, stiffness ratios): plans with it are off by more, by
    # robot_model_prediction_rms_mm (the error the clearance margins use)
    t["robot_model_reproduces_fit"] = False
    if fm is not None:
        t["robot_model_prediction_rms_mm"] = [round(float(x), 3) for x in fm.cv_scores["rms_xyz_mm"]]
        t["robot_model_prediction_euclidean_rmse_mm"] = round(float(fm.cv_scores["euclidean_rmse_mm"]), 3)
    t["data"] = data_label
    t["data_sha256"] = data_sha256
    t["servo_columns"] = [f"servo_{cal.mapping.servo_ids[c]}_mm" for c in cal.mapping.columns]
    t["servo_signs"] = list(cal.mapping.signs)
    params = tomlkit.table()
    for n, val in v.items():
        params[n] = round(float(val), 6)
    t["parameters"] = params
    doc["calibration"] = t
    return tomlkit.dumps(doc)
