"""Forward chaining like for like on our 28 real rows (docs/calibration.md, "Our 28 real rows").

``tendril calibrate``'s report gives each candidate's forward chaining on the rows *it* can
predict (a model with more free parameters than the first 7-row block has rows starts one block
later), so the reported figures cover different rows. This script fits the six candidates of
``--model auto`` the way it does (kinematic with 8 starts, the others once from its frame and
handedness, each with its trade-off handling) and prints, for each, the fit, the blocked CV and
the forward-chaining RMS on the rows every candidate predicts (15-28) and on the last block
alone (22-28, predicted from rows 1-21). Units: mm, RMS per axis x, y, z, measurement frame.

    .venv/bin/python docs/study/calibration_forward.py
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from tendril_model.calibration import (
    CalibrationProblem,
    default_parameters,
    load_base,
    load_measurements,
    parse_holdout,
)
from tendril_model.calibration.fit import calibrate_judged, forward_chain

DATA = "tests/data/shared/data/real/tip_circumnutation_fit.csv"
MODELS = ("kinematic", "compression", "statics")


def rms(e: np.ndarray) -> np.ndarray:
    return np.sqrt(np.mean(e ** 2, axis=0))


def main() -> None:
    robot, _ = load_base(None)
    data = load_measurements(DATA)
    cv = parse_holdout("kfold:4", data.n)
    kin = None
    print(f"{'candidate':<20} {'fit':<20} {'blocked CV':<20} {'forward 15-28':<20} {'forward 22-28':<20}")
    for timing in (False, True):
        for kind in MODELS:
            params, notes = default_parameters(robot, data, kind)
            if timing:
                params = [replace(p, free=True) if p.name == "time_offset_s" else p for p in params]
            hand, starts = "auto", 8
            if kin is not None:
                frame = {p.name: v for p, v in zip(kin.problem.parameters, kin.values, strict=True)
                         if p.name.startswith("frame.") and p.free}
                params = [replace(p, value=frame.get(p.name, p.value)) if p.free else p for p in params]
                hand, starts = kin.handedness, 1
            r = calibrate_judged(CalibrationProblem(robot, data, params, hand, notes, model_kind=kind), cv,
                                 n_starts=starts, seed=0)
            kin = kin or r
            fwd = forward_chain(r.problem, 4, starts, 0) - data.tip_mm
            cells = [rms(r.predicted_mm - data.tip_mm), r.rms_holdout_mm, rms(fwd[14:]), rms(fwd[21:])]
            label = kind + ("+timing" if timing else "")
            print(f"{label:<20} " + " ".join(f"{', '.join(f'{x:.2f}' for x in c):<20}" for c in cells))


if __name__ == "__main__":
    main()
