"""Why the statics fit of our 28 real rows needs the spring bound (docs/calibration.md, "Statics
without the physical bounds: better CV, wrong continuation").

Fits the statics model to tests/data/shared/data/real/tip_circumnutation_fit.csv twice, with
the bounds ``tendril calibrate`` uses (springs that still push at the rated maximum length,
EI at most 100 x the robot file's) and without them (preload >= 0, EI <= 1e7 N mm^2), prints
each fit's blocked CV, the tip length where its springs stop pushing, and its prediction of the
staircase continued for five more moves (motors 8, 6, 7, 8, 6 to 45.9 ... 66.3 mm, 2.18 mm a
row, three hold rows after each move) beside the kinematic model's: the tip's height and the
loop's radius about its mean. A study script, not a test: there is no measured continuation to
hold it to. Units: mm, N, s.

    .venv/bin/python docs/study/statics_continuation.py
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from tendril_model.calibration import (
    CalibrationProblem,
    calibrate,
    default_parameters,
    load_base,
    load_measurements,
    parse_holdout,
)
from tendril_model.calibration.data import Measurements

DATA = "tests/data/shared/data/real/tip_circumnutation_fit.csv"
MOVES = ((2, 45.9), (0, 51.0), (1, 56.1), (2, 61.2), (0, 66.3))   # (tip motor 6 + k, target mm)
STEP_MM, HOLD_ROWS = 2.1835, 3


def continuation(last: np.ndarray) -> np.ndarray:
    """Tip-motor pay-outs (rows, 3, mm) of the staircase continued from the last row's."""
    m, rows = list(last), []
    for motor, target in MOVES:
        while m[motor] < target - 1e-9:
            m[motor] = min(target, m[motor] + STEP_MM)
            rows.append(list(m))
        rows += [list(m)] * HOLD_ROWS
    return np.array(rows)


def main() -> None:
    robot, _ = load_base(None)
    data = load_measurements(DATA)
    cv = parse_holdout("kfold:4", data.n)
    params, notes = default_parameters(robot, data, "kinematic")
    kin = calibrate(CalibrationProblem(robot, data, params, "auto", notes), cv, n_starts=8, seed=0)
    frame = {p.name: v for p, v in zip(kin.problem.parameters, kin.values, strict=True) if p.name.startswith("frame.")}
    pay = continuation(data.motors[-1, 6:9])
    motors = np.zeros((len(pay), 9))
    motors[:, 6:9] = pay
    cont = Measurements("continuation", "", np.arange(29.0, 29.0 + len(pay)), motors, np.zeros((len(pay), 3)), False)
    fits = {"kinematic": kin}
    for label, unbounded in (("statics, bounded", False), ("statics, unbounded", True)):
        params, notes = default_parameters(robot, data, "statics")
        params = [replace(p, value=frame.get(p.name, p.value)) for p in params]
        if unbounded:
            params = [replace(p, lower=0.0) if p.name.endswith("spring_preload_n") else
                      replace(p, upper=1e7) if p.name.endswith("bending_stiffness_n_mm2") else p for p in params]
        fits[label] = calibrate(CalibrationProblem(robot, data, params, kin.handedness, notes, model_kind="statics"),
                                cv, n_starts=1, seed=0)
    for label, r in fits.items():
        pr = r.problem
        print(f"{label}: blocked CV {np.round(r.rms_holdout_mm, 2)} mm")
        if pr.model_kind == "statics":
            for sec in ("middle", "tip"):
                f0, c = r.value(f"statics.{sec}.spring_preload_n"), r.value(f"statics.{sec}.spring_rate_n_per_mm")
                s_min = robot.sections[1 if sec == "middle" else 2].length_min_m * 1e3
                print(f"  {sec} springs push {f0:.2f} N at {s_min:.0f} mm, stop pushing at {s_min + f0 / c:.1f} mm")
        ahead = CalibrationProblem(robot, cont, pr.parameters, r.handedness, [], model_kind=pr.model_kind)
        tip = ahead.predict(r.values, r.handedness)
        radius = np.hypot(*(tip[:, :2] - tip[:, :2].mean(axis=0)).T)
        print(f"  continuation, every 4th row: z {np.round(tip[::4, 2], 1)} mm")
        print(f"  loop radius about its mean {np.round(radius[::4], 1)} mm")


if __name__ == "__main__":
    main()
