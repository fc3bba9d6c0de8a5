"""``tendril calibrate``, the run (imported when the command runs; the flags are in
:mod:`planner.cli.calibrate`): fit the calibration layer to measured tip positions (interfaces.md).

Units: the printed parameters are in their display units (mm, deg, s, dimensionless gains,
1/mm gain slopes); RMS values are mm per axis in the measurement frame. The fit itself is
:mod:`tendril_model.calibration.problem`; docs/calibration.md describes the model and the options.

Nothing is written until the fit, the fitted robot's validation, the report and the plot
are all done; each file is then written atomically (temporary file, rename), so a failed
run leaves an existing ``--out`` untouched.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from planner.output.atomic import check_output_path, write_files_atomic
from tendril_model import TendrilModel
from tendril_model.calibration import (
    CalibrationDataError,
    CalibrationProblem,
    CalibrationResult,
    CalibrationResultError,
    apply_options,
    calibrate,
    calibration_png,
    default_parameters,
    fitted_robot_text,
    load_base,
    load_measurements,
    parse_holdout,
    report_dict,
    validate_fitted,
)
from tendril_model.calibration.fit import calibrate_judged, forward_chain
from tendril_model.calibration.output import check_written_robot
from tendril_model.calibration.problem import split_option_items
from tendril_model.calibration.select import choose, scores

if TYPE_CHECKING:
    from tendril_model import RobotDescription

EXIT_OK, EXIT_REJECTED = 0, 1


def _output_paths(args: argparse.Namespace) -> tuple[Path, Path | None, Path | None]:
    out = Path(args.out)
    if out.is_dir():
        raise CalibrationDataError(f"--out {out}: is a folder; expected a robot description file (.toml)")
    report = Path(args.report) if args.report else None
    if report is not None and report.is_dir():
        raise CalibrationDataError(f"--report {report}: is a folder; expected a JSON file")
    plot = None if args.no_plot else (report if report is not None else out).with_suffix(".png")
    paths = [p.resolve() for p in (out, report, plot) if p is not None]
    if len(set(paths)) != len(paths):
        raise CalibrationDataError(f"--out {out} and --report {report}: expected different files (the plot goes "
                                   f"to {plot})")
    for option, path in (("--out", out), ("--report", report), ("plot", plot)):
        if path is not None:
            check_output_path(path, option)
    inputs = {Path(args.data).resolve(): "--data"}
    if args.robot is not None:
        inputs.setdefault(Path(args.robot).resolve(), "--robot")
    for option, path in (("--out", out), ("--report", report), ("plot", plot)):
        if path is None:
            continue
        source = inputs.get(path.resolve())
        if source is not None and not (source == "--robot" and option == "--out"):
            raise CalibrationDataError(f"{option} {path}: is the {source} file; expected a different file")
    return out, report, plot


def run_calibration(args: argparse.Namespace) -> tuple[CalibrationResult, RobotDescription, tuple[Path, str],
                                                      tuple[Path | None, dict[str, Any]],
                                                      tuple[Path | None, bytes | None]]:
    """Load, fit and build every output in memory: (result, fitted robot, texts and PNG bytes)."""

    out, report_path, plot_path = _output_paths(args)
    robot, base_text = load_base(args.robot)
    data = load_measurements(args.data, counts=args.counts)
    holdout = parse_holdout(args.holdout, data.n)
    kind = args.model or "auto"
    if kind == "auto":
        result, comparison, selection = _auto(args, robot, data, holdout, base_text)
    else:
        label, kind, timing = kind, kind.removesuffix(TIMING), kind.endswith(TIMING)
        params, notes = default_parameters(robot, data, kind)
        if timing:      # what --model auto's timing variant of the model fits (a --fix below still wins)
            params = _with_timing(params)
        params = apply_options(params, args.free, args.fix, args.start)
        problem = CalibrationProblem(robot, data, params, args.handedness, notes, model_kind=kind)
        result = calibrate_judged(problem, holdout, n_starts=args.starts, seed=args.seed)
        result.label = label if timing else ""
        comparison, selection = {label: result}, None
        if kind == "statics":
            comparison = {"kinematic": _kinematic_fit(args, robot, data, holdout), label: result}
    toml_text = with_prediction_error(fitted_robot_text(result, base_text, data_label=str(Path(args.data))), result)
    fitted = validate_fitted(toml_text, str(out))
    reproduced_mm = check_written_robot(result, fitted)
    report = report_dict(result)
    report["robot_out_reproduces_fit_mm"] = reproduced_mm
    report["robot_out"] = {"path": str(out), "sha256": fitted.sha256()}
    report["plot"] = None if plot_path is None else str(plot_path)
    report["comparison"] = {k: _model_summary(r) for k, r in comparison.items()}
    report["chosen_model"] = result.name
    report["regularised"] = result.regularised
    report["why"] = selection or f"{result.name}: given by --model"
    report["validation"] = _validation(args, robot, result) if args.validate else None
    report["mapping"] = {"source": "the robot file's sections.*.motors (motor_k columns)",
                         "moving_motors": [int(k) for k in np.flatnonzero(data.moving_motors())]}
    report["options"] = {"model": kind, "holdout": args.holdout, "seed": args.seed, "starts": args.starts,
                         "handedness": args.handedness, "counts": args.counts,
                         "free": args.free or [], "fix": args.fix or [], "start": args.start or []}
    png = None
    if plot_path is not None:

        png = calibration_png(data.t_s, data.tip_mm, result.predicted_mm, result.fit_mask, result.holdout_mask,
                              result.holdout_predicted_mm, cross_validated=holdout.kind == "kfold",
                              title=f"tendril calibrate: {Path(args.data).name} ({holdout.describe()})")
    result.comparison = comparison
    return result, fitted, (out, toml_text), (report_path, report), (plot_path, png)


AUTO_MODELS = ("kinematic", "compression", "statics")
TIMING = "+timing"   # a variant with the command timing fitted (time_offset_s free)


def _candidates(args: argparse.Namespace) -> list[tuple[str, str, bool]]:
    """(label, model, timing fitted) for ``--model auto``: every model as recorded, then every
    model with the time offset between the commands and the measurements fitted (the pay-out
    columns of a measurement file can be off the tips' clock: ours are reconstructed from the
    dwells, tests/data/shared/data/real/README.md). The timing variants are left out when the
    user set the time offset (``--free``/``--fix``/``--start time_offset_s``)."""
    out = [(k, k, False) for k in AUTO_MODELS]
    named = [x.partition("=")[0].strip() for x in split_option_items([*(args.free or []), *(args.fix or []),
                                                                       *(args.start or [])])]
    if "time_offset_s" not in named:
        out += [(k + TIMING, k, True) for k in AUTO_MODELS]
    return out


def _auto(args: argparse.Namespace, robot: RobotDescription, data: Any, holdout: Any,
          base_text: str) -> tuple[CalibrationResult, dict[str, CalibrationResult], str]:
    """``--model auto``: every model (and its timing variant, :func:`_candidates`) fitted and
    judged on rows it was not fitted to: the ``--holdout`` given (rows:A-B or kfold:K), else
    blocked cross-validation in ``--folds`` contiguous blocks (default 4); the best chosen by
    :func:`~tendril_model.calibration.select.choose` against the kinematic model as recorded.
    Forward chaining over the same number of blocks is reported beside it."""
    cv = holdout if holdout.kind != "none" else parse_holdout(f"kfold:{args.folds or 4}", data.n)
    results: dict[str, CalibrationResult] = {}
    for label, kind, timing in _candidates(args):
        params, notes = default_parameters(robot, data, kind)
        params = _apply_known(params, args)
        if timing:
            params = _with_timing(params)
        hand, starts = args.handedness, args.starts
        if label != "kinematic":
            # the other models start once, from the kinematic fit's frame and handedness
            kin = results["kinematic"]
            frame = {p.name: v for p, v in zip(kin.problem.parameters, kin.values, strict=True)
                     if p.name.startswith("frame.") and p.free}
            params = [replace(p, value=frame[p.name]) if p.name in frame and p.free else p for p in params]
            hand, starts = kin.handedness, 1
        problem = CalibrationProblem(robot, data, params, hand, notes, model_kind=kind)
        results[label] = calibrate_judged(problem, cv, n_starts=starts, seed=args.seed)
        results[label].label = label
        k_fwd = len(cv.folds) if cv.kind == "kfold" else args.folds or 4
        results[label].forward_mm = forward_chain(results[label].problem, k_fwd, starts, args.seed)
    judged = "blocked cross-validation" if cv.kind == "kfold" else "held-out"
    folds = {k: np.array([f.rms_mm for f in r.folds]) for k, r in results.items()} if cv.kind == "kfold" else None
    excluded = {k: why for k, r in results.items() if (why := zero_reference_problem(r, base_text)) is not None}
    for k, why in excluded.items():
        results[k].notes.append(f"not used by --model auto: {why}")
    chosen, why = choose({k: [float(x) for x in r.rms_holdout_mm] for k, r in results.items()}, "kinematic", judged,
                         folds, excluded)
    if cv.kind == "rows":
        why += ("; chosen on the held-out rows themselves, so their error is not an independent test of the "
                "chosen model (give --validate FILE, or leave --holdout out for blocked cross-validation)")
    return results[chosen], results, why


def zero_reference_problem(result: CalibrationResult, base_text: str) -> str | None:
    """Why the robot file this candidate would write cannot be planned with, or ``None``: a
    statics robot must hold its zero reference (row 0 of every schedule) with tendons that pull
    and stay below ``tension_max_n`` (planner/core/shape_map.py ``reach_problems``); a
    kinematic-family robot always can."""
    if result.problem.model_kind != "statics":
        return None
    from planner.core.shape_map import reach_problems
    from tendril_model.statics import StaticsModel

    fitted = validate_fitted(fitted_robot_text(result, base_text), "the candidate robot")
    model = TendrilModel(fitted)
    sm = StaticsModel(model)
    _lengths, T = sm.commanded_lengths(model.q_reference())
    problems = reach_problems(model, sm, np.asarray(T, dtype=float).reshape(1, -1))
    if not problems:
        return None
    return f"its robot file cannot hold the zero reference every schedule starts from ({problems[0]})"


def _apply_known(params: list, args: argparse.Namespace) -> list:
    """--free/--fix/--start items that name parameters of this model (the others are another model's)."""
    known = {p.name for p in params}

    def keep(items: list[str] | None) -> list[str]:
        return [x for x in split_option_items(items) if x.partition("=")[0].strip() in known]

    return apply_options(params, keep(args.free), keep(args.fix), keep(args.start))


def _with_timing(params: list) -> list:
    """The parameters with ``time_offset_s`` free: a model's timing variant (:data:`TIMING`)."""
    return [replace(p, free=True, status="free (timing variant)") if p.name == "time_offset_s" else p for p in params]


def _model_summary(r: CalibrationResult) -> dict[str, Any]:
    """One model's fit / blocked-CV / forward-chaining figures for the report (mm)."""
    data = r.problem.data
    cv = None
    if r.holdout.kind == "kfold" and r.holdout_predicted_mm is not None:
        cv = {"kind": f"blocked, {len(r.holdout.folds)} contiguous folds",
              **scores(r.holdout_predicted_mm, data.tip_mm)}
    fwd = getattr(r, "forward_mm", None)
    return {"rms_fit_mm": [float(x) for x in r.rms_fit_mm],
            "regularised": r.regularised, "trade_offs": r.trade_offs,
            "cv_folds": [{"rows": list(f.rows), "rms_xyz_mm": [round(float(x), 4) for x in f.rms_mm]}
                         for f in r.folds] if r.holdout.kind == "kfold" else None,
            "rms_holdout_mm": None if r.rms_holdout_mm is None else [float(x) for x in r.rms_holdout_mm],
            "holdout_kind": {"kfold": "cross-validation", "rows": "held-out", "none": None}[r.holdout.kind],
            "fit": scores(r.predicted_mm, data.tip_mm), "cross_validation": cv,
            "forward_chaining": None if fwd is None else {"kind": "blocked, fit on the earlier blocks",
                                                          **scores(fwd, data.tip_mm)}}


def _validation(args: argparse.Namespace, robot: RobotDescription, result: CalibrationResult) -> dict[str, Any]:
    """The fitted model's errors on the --validate file (same format, same robot; mm)."""
    val = load_measurements(args.validate, counts=args.counts)
    pr = result.problem
    problem = CalibrationProblem(robot, val, pr.parameters, result.handedness, [], model_kind=pr.model_kind)
    return {"source": val.source, "sha256": val.sha256,
            **scores(problem.predict(result.values, result.handedness), val.tip_mm)}


def with_prediction_error(text: str, result: CalibrationResult) -> str:
    """Add the ``[calibration]`` table (docs/calibration.md): the tip's expected prediction error,
    per axis (mm), and how it was measured (blocked-cv, held-out, or only fit)."""
    import tomlkit

    doc = tomlkit.parse(text)
    kind = {"kfold": "blocked-cv", "rows": "held-out", "none": "fit"}[result.holdout.kind]
    rms = result.rms_fit_mm if result.rms_holdout_mm is None else result.rms_holdout_mm
    t = tomlkit.table()
    t.add(tomlkit.comment("Written by tendril calibrate: the tip's expected prediction error (mm, per axis, the"))
    t.add(tomlkit.comment("measurement frame's axes) and how it was measured (docs/calibration.md)."))
    t["model"] = result.name
    t["prediction_rms_mm"] = [round(float(x), 3) for x in rms]
    t["prediction_error_kind"] = kind
    t["prediction_euclidean_rmse_mm"] = round(float(np.sqrt(np.sum(np.square(rms)))), 3)
    t["robot_model_reproduces_fit"] = True      # checked before writing (check_written_robot)
    if "calibration" in doc:
        del doc["calibration"]
    doc["calibration"] = t
    return tomlkit.dumps(doc)


def _kinematic_fit(args: argparse.Namespace, robot: RobotDescription, data: Any, holdout: Any) -> CalibrationResult:
    """The kinematic model's fit of the same data, for the side-by-side RMS of ``--model
    statics``: its default parameters with the --free/--fix/--start items that name them."""
    params, notes = default_parameters(robot, data, "kinematic")
    problem = CalibrationProblem(robot, data, _apply_known(params, args), args.handedness, notes)
    return calibrate(problem, holdout, n_starts=args.starts, seed=args.seed)


def _fmt(v: float, unit: str) -> str:
    if not math.isfinite(v):
        return "inf"
    if unit == "1/mm":
        return f"{v:.4g}"
    return f"{v:.4f}" if unit in ("", "s") else f"{v:.3f}"


def print_summary(result: CalibrationResult, fitted: RobotDescription, out: Path, report_path: Path | None,
                  plot_path: Path | None, seconds: float, stream: Any = None,
                  extra: dict[str, Any] | None = None) -> None:
    """The parameter table, RMS per axis (mm) on fit and held-out rows, notes and warnings."""
    pr = result.problem
    data = pr.data
    w = (stream or sys.stdout).write
    w(f"tendril calibrate: {data.n} rows from {data.source} (sha256 {data.sha256[:12]}), base robot "
      f"{pr.robot.source}\n")
    n_free = int(pr.free.sum())
    w(f"  {result.holdout.describe()}; {int(result.fit_mask.sum())} fit rows, {n_free} free parameters\n")
    hands = pr.handednesses()
    n_starts = len(result.starts) // len(hands)
    other = result.other_handedness_cost
    mirror = "" if other is None else f"; mirror image: RMS {math.sqrt(2 * other / (3 * result.fit_mask.sum())):.2f} mm"
    w(f"  {n_starts} starts x {len(hands)} handedness: {result.n_at_best} of {len(result.starts)} reached the best "
      f"cost; measurement frame {result.handedness}-handed{mirror}\n\n")
    name_w = max(len(p.name) for p in pr.parameters)
    w(f"  {'parameter':<{name_w}}  {'value':>12}  {'+- s.e.':>10}  {'unit':<5} status\n")
    for p, v, se in zip(pr.parameters, result.values, result.standard_errors, strict=True):
        err = _fmt(se, p.unit) if p.free else "-"
        w(f"  {p.name:<{name_w}}  {_fmt(v, p.unit):>12}  {err:>10}  {p.unit:<5} {p.status}\n")
    w("\n  RMS per axis (mm)                  x        y        z\n")
    comparison = result.comparison or {pr.model_kind: result}
    for kind, res in comparison.items():
        tag = f"{kind}: " if len(comparison) > 1 else ""
        w(_rms_line(f"{tag}fit ({int(res.fit_mask.sum())} rows)", res.rms_fit_mm))
        if res.rms_holdout_mm is not None:
            label = "cross-validated" if res.holdout.kind == "kfold" else "held out"
            w(_rms_line(f"{tag}{label} ({int(res.holdout_mask.sum())} rows)", res.rms_holdout_mm))
        else:
            w(f"  {tag}held out (none: give --holdout rows:A-B or kfold:K)\n")
        if res.forward_mm is not None and np.isfinite(res.forward_mm).any():
            ok = np.all(np.isfinite(res.forward_mm), axis=1)
            w(_rms_line(f"{tag}forward chaining ({int(ok.sum())} rows)",
                        np.sqrt(np.mean((res.forward_mm[ok] - data.tip_mm[ok]) ** 2, axis=0))))
    _print_trade_offs(w, comparison)
    if extra:
        w(f"\n  chosen: {extra['why']}\n")
        val = extra.get("validation")
        if val:
            w(_rms_line(f"held-out (--validate, {val['rows']} rows)", np.asarray(val["rms_xyz_mm"])))
            w(f"  {'':<30} mean tip error {val['mean_error_mm']:.3f} mm, "
              f"{val['mean_error_mean_aligned_mm']:.3f} mm with the mean offset removed\n")
    for title, items in (("notes", result.notes), ("warnings", result.warnings)):
        if items:
            w(f"\n  {title}:\n")
            for item in items:
                w(f"  - {item}\n")
    written = [str(out)] + [str(p) for p in (report_path, plot_path) if p is not None]
    w(f"\n  wrote {', '.join(written)} (robot sha256 {fitted.sha256()[:12]}) in {seconds:.1f} s\n")


def _print_trade_offs(w: Any, comparison: dict[str, CalibrationResult]) -> None:
    """Per model: the parameters given a physical prior or fixed because they trade off, and the
    blocked CV of each variant tried (mm, root sum of squares per axis)."""
    for kind, res in comparison.items():
        steps = (res.trade_offs or {}).get("steps", [])
        if steps:
            w(f"\n  {kind}: trade-offs (blocked CV x, y, z in mm of each variant):\n")
        for step in steps:
            tried = ", ".join(f"{k} ({', '.join(f'{x:.2f}' for x in v)})" for k, v in step["cv_rms_mm"].items())
            w(f"    {step['parameter']}: {tried}; kept {step['chosen']}\n")
        for t in res.regularised:
            partners = ", ".join(f"{p['parameter']} {p['correlation']:+.3f}" for p in t["trades_off_with"])
            prior = f"prior {t['mean']:g} +- {t['sd']:g}" if t["how"] == "prior" else f"fixed at {t['mean']:g}"
            w(f"    {t['parameter']}: {prior} ({t['source']}); trades off with {partners}\n")


def _rms_line(label: str, v: np.ndarray) -> str:
    return f"  {label:<30} {v[0]:8.3f} {v[1]:8.3f} {v[2]:8.3f}\n"


def _is_recording(path: str) -> bool:
    """Does ``path`` start with a recordings header? (Unreadable files: no; the measurement
    loader then names the problem.)"""
    from tendril_model.calibration.recordings import is_recording_header, read_text

    try:
        return is_recording_header(read_text(path, "--data")[0])
    except CalibrationDataError:
        return False


def cmd_calibrate(args: argparse.Namespace) -> int:

    try:
        return _calibrate(args)
    except CalibrationResultError as exc:
        sys.stderr.write(f"tendril: calibrate: {exc}\n")
        return EXIT_REJECTED


def _calibrate(args: argparse.Namespace) -> int:
    """``tendril calibrate`` (:func:`cmd_calibrate`, which turns a refused result into exit 1)."""
    if _is_recording(args.data):
        from planner.cli.calibrate_recordings import run

        return run(args)
    if args.model in ("pcc", "slack"):
        raise CalibrationDataError(f"--model {args.model}: for motion-capture recordings; {args.data} is a measurement "
                                   f"CSV (expected auto, kinematic, compression or statics, each also +timing)")
    if args.pull is not None:
        raise CalibrationDataError(f"--pull {args.pull}: for motion-capture recordings; {args.data} is a measurement "
                                   f"CSV, whose motor columns the robot file maps")
    start = time.perf_counter()
    result, fitted, (out, toml_text), (report_path, report), (plot_path, png) = run_calibration(args)
    files = [(out, toml_text.encode())]
    if report_path is not None:
        files.append((report_path, (json.dumps(report, indent=1, allow_nan=False) + "\n").encode()))
    if plot_path is not None and png is not None:
        files.append((plot_path, png))
    write_files_atomic(files)
    print_summary(result, fitted, out, report_path, plot_path, time.perf_counter() - start, extra=report)
    return EXIT_OK
