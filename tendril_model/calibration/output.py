"""Outputs of a calibration fit: the JSON report and the fitted robot description.

Units: the report and the robot file use display units (lengths mm, angles deg, time s,
gain slopes 1/mm); see docs/calibration.md.
"""

from __future__ import annotations

import tomllib
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import tomlkit

from tendril_model.calibration.data import CalibrationDataError
from tendril_model.calibration.fit import CalibrationResult
from tendril_model.calibration.problem import CalibrationProblem, CalibrationResultError, default_parameters
from tendril_model.description import RobotDescription, default_robot_text, load_robot, parse_robot


def report_dict(result: CalibrationResult) -> dict[str, Any]:
    """The JSON report (interfaces.md keys plus extra detail). Lengths mm, angles deg, time s."""
    pr = result.problem
    names = pr.names

    def num(x: float) -> float | None:
        return float(x) if np.isfinite(x) else None

    def vec(a: np.ndarray | None) -> list[float] | None:
        return None if a is None else [float(x) for x in a]

    return {
        "format": "tendril-calibration/1",
        "model": pr.model_kind,
        "rms_fit_mm": vec(result.rms_fit_mm),
        "rms_holdout_mm": vec(result.rms_holdout_mm),
        "parameters": {n: float(v) for n, v in zip(names, result.values, strict=True)},
        "n_fit": int(result.fit_mask.sum()),
        "n_holdout": int(result.holdout_mask.sum()),
        "standard_errors": {n: num(s) for n, s, p in zip(names, result.standard_errors, pr.parameters, strict=True)
                            if p.free},
        "units": {p.name: p.unit for p in pr.parameters},
        "status": {p.name: p.status for p in pr.parameters},
        "bounds": {p.name: [p.lower, p.upper] for p in pr.parameters},
        "handedness": result.handedness,
        "other_handedness_cost_mm2": result.other_handedness_cost,
        "holdout": {"spec": result.holdout.spec, "kind": result.holdout.kind,
                    "folds": [{"rows": list(f.rows), "rms_mm": vec(f.rms_mm), "handedness": f.handedness}
                              for f in result.folds]},
        "residual_sigma_mm": result.uncertainty.sigma_mm,
        "correlation": {"names": result.uncertainty.free_names,
                        "matrix": [[num(c) for c in row] for row in result.uncertainty.correlation]},
        "starts": [{"index": s.index, "handedness": s.handedness, "cost_mm2": s.cost, "rms_mm": s.rms_mm,
                    "status": s.status, "nfev": s.nfev} for s in result.starts],
        "starts_at_best": result.n_at_best,
        "warnings": list(result.warnings),
        "notes": list(result.notes),
        "data": {"source": pr.data.source, "sha256": pr.data.sha256, "rows": pr.data.n, "counts": pr.data.counts},
        "data_sha256": pr.data.sha256,
        "robot_base": {"source": pr.robot.source, "sha256": pr.robot.sha256()},
    }


def load_base(path: str | Path | None) -> tuple[RobotDescription, str]:
    """The base robot (validated) and its TOML text (comments included); ``None``: built-in."""
    robot = load_robot(path)
    text = default_robot_text() if path is None else Path(path).read_text()
    return robot, text


def _rounded(v: float) -> float:
    return float(f"{v:.7g}")


def _section_updates(result: CalibrationResult) -> dict[str, dict[str, tuple[float, str]]]:
    """Per section name: robot-file key -> (value, comment) for free or --fix=VALUE parameters."""
    out: dict[str, dict[str, tuple[float, str]]] = {}
    for p, v, se in zip(result.problem.parameters, result.values, result.standard_errors, strict=True):
        if "." not in p.name or p.name.startswith(("frame.", "statics.")) or not (p.free or p.user_value):
            continue
        section, key = p.name.split(".", 1)
        unit = f" {p.unit}" if p.unit else ""
        if p.free:
            note = f"fitted by tendril calibrate: +- {se:.2g}{unit}" if np.isfinite(se) else \
                "fitted by tendril calibrate (not identified)"
        else:
            note = "fixed by tendril calibrate --fix"
        out.setdefault(section, {})[key] = (_rounded(v), note)
    return out


def fitted_robot_text(result: CalibrationResult, base_text: str, data_label: str | None = None) -> str:
    """The base description with the fitted calibration values and a ``[calibration_fit]`` table.

    The base document is edited in place with tomlkit, so its comments (the ASSUMED tags)
    survive. ``[calibration_fit]`` is informational; the robot loader ignores it.
    """
    doc = tomlkit.parse(base_text)
    updates = _section_updates(result)
    for sec in doc["sections"]:
        keys = updates.get(str(sec["name"]))
        if not keys:
            continue
        if "calibration" not in sec:
            sec["calibration"] = tomlkit.table()
        cal = sec["calibration"]
        for key, (value, note) in keys.items():
            item = tomlkit.item(value)
            item.comment(note)
            item.trivia.comment_ws = " " * max(2, 32 - len(f"{key} = {item.as_string()}"))  # the file's column
            cal[key] = item
    if result.problem.model_kind == "statics":
        _write_statics(doc, result)
    if "calibration_fit" in doc:
        del doc["calibration_fit"]
    doc["calibration_fit"] = _fit_table(result, data_label)
    return tomlkit.dumps(doc)


def _commented(value: Any, note: str, key: str) -> Any:
    item = tomlkit.item(value)
    item.comment(note)
    item.trivia.comment_ws = " " * max(2, 32 - len(f"{key} = {item.as_string()}"))
    return item


def _write_statics(doc: Any, result: CalibrationResult) -> None:
    """Set ``[statics] model = "statics"`` and the fitted (or --fix=VALUE) statics values.

    A fitted spring stack rate is written as the (fractional) number of springs in series
    that gives it with the section's one-spring rate ([sections.spring]).
    """
    if "statics" not in doc:
        doc["statics"] = tomlkit.table()
    st = doc["statics"]
    st["model"] = _commented("statics", "set by tendril calibrate --model statics", "model")
    one_spring = {str(s["name"]): float(s["spring"]["rate_n_per_mm"]) for s in doc["sections"] if "spring" in s}
    for p, v, se in zip(result.problem.parameters, result.values, result.standard_errors, strict=True):
        if not p.name.startswith("statics.") or not (p.free or p.user_value):
            continue
        *where, key = p.name.split(".")[1:]
        value = _rounded(v)
        if key == "spring_rate_n_per_mm":
            key, value = "spring_count", _rounded(one_spring[where[0]] / v)
        note = (f"fitted by tendril calibrate: {p.name} +- {se:.2g} {p.unit}".rstrip() if np.isfinite(se) else
                "fitted by tendril calibrate (not identified)") if p.free else "fixed by tendril calibrate --fix"
        table = st
        for w in where:
            if w not in table:
                table[w] = tomlkit.table()
            table = table[w]
        table[key] = _commented(value, note, key)


def _fit_table(result: CalibrationResult, data_label: str | None) -> Any:
    pr = result.problem
    t = tomlkit.table()
    t.add(tomlkit.comment("Written by tendril calibrate. Informational: the robot loader ignores this table."))
    t.add(tomlkit.comment("frame_*: the robot base frame in the measurement frame (not used for planning)."))
    t["data"] = data_label or pr.data.source
    t["data_sha256"] = pr.data.sha256
    t["base_robot"] = pr.robot.source
    t["handedness"] = result.handedness
    for p, v in zip(pr.parameters, result.values, strict=True):
        if p.name.startswith("frame.") or p.name == "time_offset_s":
            t[p.name.replace(".", "_")] = _rounded(v)
    t["model"] = pr.model_kind
    t["free"] = [p.name for p in pr.parameters if p.free]
    t["rms_fit_mm"] = [round(float(x), 4) for x in result.rms_fit_mm]
    t["n_fit"] = int(result.fit_mask.sum())
    if result.rms_holdout_mm is not None:
        t["holdout"] = result.holdout.spec
        t["rms_holdout_mm"] = [round(float(x), 4) for x in result.rms_holdout_mm]
        t["n_holdout"] = int(result.holdout_mask.sum())
    return t


def validate_fitted(text: str, source: str) -> RobotDescription:
    """Load the fitted description; an invalid one raises :class:`CalibrationResultError`."""
    try:
        return parse_robot(tomllib.loads(text), source=source)
    except (tomllib.TOMLDecodeError, CalibrationDataError, ValueError) as exc:
        raise CalibrationResultError(f"the fitted values do not make a valid robot description: {exc}") from None


REPRODUCE_TOLERANCE_MM = 1e-3   # the written values are rounded to 7 significant digits


def written_robot_prediction(result: CalibrationResult, fitted: RobotDescription) -> np.ndarray:
    """The tips (n, 3, mm, measurement frame) that the *written* robot description predicts for
    the calibration's own rows: its model (kinematic, or statics when its ``[statics] model``
    says so) with every value read back from the file, placed with the fitted frame, handedness
    and time offset. A second path to the fit's prediction, through the robot loader: a term the
    fit used but the file cannot carry shows up here."""
    pr = result.problem
    kind = "statics" if fitted.statics.model == "statics" else "kinematic"
    params, notes = default_parameters(fitted, pr.data, kind)
    placed = {n: v for n, v in zip(pr.names, result.values, strict=True)
              if n.startswith("frame.") or n == "time_offset_s"}
    fixed = [replace(p, value=placed.get(p.name, p.value), free=False) for p in params]
    problem = CalibrationProblem(fitted, pr.data, fixed, result.handedness, notes, model_kind=kind)
    return problem.predict(problem.start_values(), result.handedness)


def check_written_robot(result: CalibrationResult, fitted: RobotDescription) -> float:
    """The largest difference (mm) between the fit's predicted tips and the written robot's
    (:func:`written_robot_prediction`); above :data:`REPRODUCE_TOLERANCE_MM` raises
    :class:`CalibrationResultError` (exit 1: a robot file that does not predict what was fitted
    must not be written)."""
    written = written_robot_prediction(result, fitted)
    gap = float(np.max(np.abs(written - result.predicted_mm)))
    if not gap <= REPRODUCE_TOLERANCE_MM:
        rms = np.sqrt(np.mean((written - result.problem.data.tip_mm) ** 2, axis=0))
        raise CalibrationResultError(
            f"the fitted robot description does not reproduce the {result.problem.model_kind} fit: its tips differ "
            f"by up to {gap:.3g} mm (its own RMS on the fit rows would be {', '.join(f'{x:.2f}' for x in rms)} mm); "
            f"nothing written")
    return gap
