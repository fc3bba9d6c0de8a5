"""``tendril calibrate`` on motion-capture recordings (``timestamp, pattern_label, servo_<id>_mm...,
tip_x, tip_y, tip_z``): the mapping, every coupled-tendon model, blocked CV, validation, the
choice, the fitted robot file and the report (docs/calibration.md).

Units: mm and deg in every printed table and file; tips in the tracker frame. Nothing is
written until everything is built; files are written atomically.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

from planner.output.atomic import check_output_path, write_files_atomic
from tendril_model.calibration.data import CalibrationDataError
from tendril_model.calibration.mapping import SPLIT_MARGIN_DEG, Mapping
from tendril_model.calibration.output import validate_fitted
from tendril_model.calibration.recordings import load_recording, read_text
from tendril_model.calibration.tendon_run import (
    TendonCalibration,
    calibrate_recordings,
    check_file_model,
    correlated,
    fit_file_model,
    fitted_text,
    geometry,
    order_sections,
    report_section,
)
from tendril_model.description import load_robot


def run(args: argparse.Namespace) -> int:
    """The recordings branch of ``tendril calibrate``."""
    t0 = time.perf_counter()
    if args.robot is None:
        raise CalibrationDataError(f"--robot: required for recordings ({args.data}); expected the robot's description "
                                   f"(write one with tendril robot init)")
    out = Path(args.out)
    report_path = Path(args.report) if args.report else None
    for option, path in (("--out", out), ("--report", report_path)):
        if path is not None:
            check_output_path(path, option)
    robot = load_robot(args.robot)
    base_text, _ = read_text(args.robot, "--robot")
    data = load_recording(args.data, "--data")
    pull = load_recording(args.pull, "--pull") if args.pull else data
    val = load_recording(args.validate, "--validate") if args.validate else None
    for other in (pull, val):
        if other is not None and other.servo_ids != data.servo_ids:
            raise CalibrationDataError(f"{other.source}: header: servo columns {', '.join(other.servo_ids)}; expected "
                                       f"those of {data.source} ({', '.join(data.servo_ids)}) in the same order")
    nominal = [math.degrees(a) for s in robot.sections for a in s.tendon_angles_rad]
    mapping = order_sections(geometry(robot), pull, nominal, data)
    model = "auto" if args.model is None else args.model
    cal = calibrate_recordings(robot, data, mapping, model=model, validate=val, folds=args.folds or 5)
    if not args.pull:
        cal.notes.append(f"the mapping comes from the single pulls found in {data.source}; pulls from other "
                         f"states of the robot can misorder the sections: check it, or give --pull")
    angles_only = validate_fitted(fitted_text(cal, base_text, str(Path(args.data)), data.sha256), str(out))
    cal.file_model = fit_file_model(cal, angles_only, data, val)
    text = fitted_text(cal, base_text, str(Path(args.data)), data.sha256)
    fitted = validate_fitted(text, str(out))
    reproduced_mm = check_file_model(cal, fitted, data)
    seconds = time.perf_counter() - t0
    report = {"format": "tendril-calibration/1", "data": {"source": data.source, "sha256": data.sha256,
                                                         "rows": data.n, "format": "recordings"},
              "pull": None if not args.pull else {"source": pull.source, "sha256": pull.sha256, "rows": pull.n},
              "validate": None if val is None else {"source": val.source, "sha256": val.sha256, "rows": val.n},
              "robot": robot.source, "robot_out": {"path": str(out), "sha256": fitted.sha256()},
              "robot_out_reproduces_file_model_mm": reproduced_mm, **report_section(cal)}
    files = [(out, text.encode())]
    if report_path is not None:
        files.append((report_path, (json.dumps(report, indent=1, allow_nan=False) + "\n").encode()))
    write_files_atomic(files)
    print_summary(cal, data.source, [str(p) for p, _ in files], seconds)
    return 0


def _row(label: str, s: dict[str, Any] | None) -> str:
    if not s or not s.get("rows"):
        return f"    {label:<26} (none)\n"
    x, y, z = s["rms_xyz_mm"]
    return (f"    {label:<26} {x:7.2f} {y:7.2f} {z:7.2f}   {s['euclidean_rmse_mm']:7.2f}  "
            f"{s['mean_error_mean_aligned_mm']:7.2f}   {s['rows']}\n")


def _print_splits(m: Mapping, w: Any) -> None:
    """The candidate splits of the directions (several when two sections' tendons point alike),
    each with its section orders' fits."""
    w(f"    {len(m.splits)} splits of the directions within {SPLIT_MARGIN_DEG:g} deg of the best spacing error "
      "(the directions cannot tell them apart; the most alike tip motion per mm within triples first), each "
      "in every section order (triples by tip motion per mm -> base, middle, tip), slack fit RMS of the single "
      "pulls and every 4th training row; [on every training row]:\n")
    fits = m.split_fits or ()
    for i, sp in enumerate(m.splits):
        triples = " | ".join(" ".join(f"servo_{m.servo_ids[c]}" for c in t) for t in sp.triples)
        f = fits[i] if i < len(fits) else {}
        full = f.get("section_order_full_fit_rms_mm", {})
        tried = ", ".join(f"{k} {v:.2f}" + (f" [{full[k]:.2f}]" if k in full else "") + " mm"
                          for k, v in f.get("section_order_fit_rms_mm", {}).items())
        w(f"    {'*' if i == m.split else ' '} split {i} ({triples}; spacing error {sp.spacing_error_deg:.1f} deg, "
          f"tip motion per mm spread {100 * sp.slope_spread:.1f} %): {tried}\n")


def print_summary(cal: TendonCalibration, source: str, written: list[str], seconds: float,
                  stream: Any = None) -> None:
    """Mapping, every model's fit / blocked-CV / forward-chaining / validation table, the choice."""
    w = (stream or sys.stdout).write
    m = cal.mapping
    w(f"tendril calibrate: recordings {source}\n  mapping (from {m.source}; 120-deg spacing error "
      f"{m.spacing_error_deg:.1f} deg, next best split {m.runner_up_spacing_error_deg:.1f} deg):\n")
    if m.section_order and len(m.splits) <= 1:
        tried = ", ".join(f"{k} {v:.2f} mm" for k, v in m.section_order.items())
        w("    section orders tried (triples by tip motion per mm -> base, middle, tip), slack fit RMS of the "
          f"single pulls and every 4th training row: {tried}\n")
    ax = m.tracker_axis
    if ax is not None and ax.applied:
        axis = ", ".join(f"{x:.3f}" for x in ax.axis)
        w(f"    the backbone points ({axis}) in the tracker frame, {ax.angle_deg:.1f} deg from its z axis: pull "
          "signs and directions below are in a frame turned to put it along z\n")
    if m.section_order_full and len(m.splits) <= 1:
        again = ", ".join(f"{k} {v:.2f} mm" for k, v in m.section_order_full.items())
        w(f"    the best {len(m.section_order_full)} fitted again on every training row: {again}\n")
    if len(m.splits) > 1:
        _print_splits(m, w)
    for i, c in enumerate(m.columns):
        sec = ("base", "middle", "tip")[i // 3]
        w(f"    {sec:<6} tendon {i % 3}: servo_{m.servo_ids[c]}_mm  sign {m.signs[i]:+d}  direction "
          f"{m.directions_deg[i]:7.1f} deg  {m.tip_mm_per_mm[i]:5.1f} mm tip per mm\n")
    w("\n  tip error (mm)               rms x   rms y   rms z   eucl.rmse  mean*   rows   (* mean offset removed)\n")
    for k, r in cal.runs.items():
        w(f"  {k}:\n")
        w(_row("fit (training rows)", r.fit_scores))
        w(_row(f"cross-validation ({r.cv.folds} blocks)", r.cv_scores))
        w(_row("forward chaining", r.forward_scores))
        w(_row("held-out (--validate)", r.validation))
    fm = cal.file_model
    if fm is not None:
        w("  the robot file's own kinematics (what plans and their margins use; bending gains "
          f"{', '.join(f'{g:.3f}' for g in fm.gains)}):\n")
        w(_row("fit (training rows)", fm.fit_scores))
        w(_row(f"cross-validation ({fm.folds} blocks)", fm.cv_scores))
        w(_row("forward chaining", fm.forward_scores))
        w(_row("held-out (--validate)", fm.validation))
    w(f"\n  chosen: {cal.reason}\n")
    for note in cal.notes:
        w(f"  note: {note}\n")
    run = cal.runs[cal.chosen]
    spec = run.fit.spec
    w(f"\n  {cal.chosen} parameters (value +- standard error):\n")
    for n, v, u, e, lo, hi in zip(spec.names, run.fit.values, spec.units, run.fit.standard_errors, spec.lower,
                                  spec.upper, strict=True):
        err = "fixed (gauge)" if lo == hi else f"+- {e:.3g}"
        w(f"    {n:<32} {v:10.3f} {u:<4} {err}\n")
    corr = [f"{a} ~ {b} ({c:+.3f})" for a, b, c in correlated(run.fit)]
    if corr:
        w(f"  trade off (|correlation| >= 0.95): {'; '.join(corr)}\n")
    w(f"\n  wrote {', '.join(written)} in {seconds:.1f} s\n")
