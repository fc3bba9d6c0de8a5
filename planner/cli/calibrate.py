"""``tendril calibrate``: fit the calibration layer to measured tip positions (interfaces.md).
The flags are here; the run, with its NumPy and model imports, is :mod:`planner.cli.calibrate_run`."""

from __future__ import annotations

import argparse


def cmd_calibrate(args: argparse.Namespace) -> int:
    from planner.cli.calibrate_run import cmd_calibrate as run  # lazy: NumPy, CasADi and the fit

    return run(args)


def register(sub) -> None:
    """Add ``tendril calibrate``."""
    p = sub.add_parser("calibrate", help="fit calibration parameters to measured tip positions",
                       description="Fit bending/extension gains, zero lengths and the measurement frame to "
                                   "measured tip positions (docs/calibration.md).")
    p.add_argument("--data", required=True, metavar="CSV",
                   help="measurement CSV: t_s,motor_0..motor_8,tip_x_mm,tip_y_mm,tip_z_mm, or motion-capture "
                   "recordings: timestamp,pattern_label,servo_<id>_mm...,tip_x,tip_y,tip_z")
    p.add_argument("--validate", default=None, metavar="VAL.csv",
                   help="a separate file (same format) to evaluate the fitted model on (default: none)")
    p.add_argument("--pull", default=None, metavar="PULL.csv",
                   help="recordings of single-tendon pulls to identify which column drives which tendon, and the "
                   "sign (default: the single pulls found in --data)")
    p.add_argument("--folds", type=int, default=None, metavar="K",
                   help="blocks of the blocked cross-validation that picks the model (default: 4 for measurement "
                   "CSVs, 5 for recordings)")
    p.add_argument("--out", required=True, metavar="ROBOT.toml", help="fitted robot description to write (.toml)")
    p.add_argument("--robot", default=None, metavar="BASE.toml",
                   help="base robot description TOML (default: the built-in robot)")
    p.add_argument("--holdout", default=None, metavar="SPEC",
                   help="rows:A-B (1-based rows held out) or kfold:K (contiguous blocks) (default: none)")
    p.add_argument("--report", default=None, metavar="FILE",
                   help="JSON report to write, the plot goes next to it as .png (default: none)")
    p.add_argument("--counts", action="store_true",
                   help="motor columns are encoder counts (default: mm of pay-out)")
    p.add_argument("--free", action="append", metavar="NAME[,NAME...]",
                   help="free parameters, repeatable (default: the set docs/calibration.md names)")
    p.add_argument("--fix", action="append", metavar="NAME[=VALUE][,...]",
                   help="fix parameters, at VALUE (display units) or the base value, repeatable (default: none)")
    p.add_argument("--start", action="append", metavar="NAME=VALUE[,...]",
                   help="where start 0 begins (display units), e.g. frame.yaw_deg=90, repeatable (default: the "
                   "base robot)")
    p.add_argument("--handedness", default="auto", choices=("auto", "right", "left"),
                   help="measurement frame handedness relative to the robot; auto fits both and keeps the better "
                   "(default: auto)")
    p.add_argument("--seed", type=int, default=0, metavar="N", help="seed of the random starts (default: 0)")
    p.add_argument("--starts", type=int, default=8, metavar="N",
                   help="starts per handedness; start 0 = base robot (default: 8)")
    p.add_argument("--model", default=None,
                   choices=("auto", "kinematic", "compression", "statics", "kinematic+timing", "compression+timing",
                            "statics+timing", "pcc", "slack"),
                   help="model to fit: auto (every model the data allows, blocked cross-validation picks), "
                   "kinematic, compression or statics, each also +timing (the time offset fitted) (measurement "
                   "CSVs; docs/calibration.md, docs/statics.md), pcc or slack (recordings) (default: auto)")
    p.add_argument("--no-plot", action="store_true", help="do not write the PNG plot (default: write it)")
    p.set_defaults(func=cmd_calibrate)
