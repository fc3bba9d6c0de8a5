"""Dense configurations between schedule rows, as the hardware moves: every motor runs
linearly from one row's count to the next, so the counts at time t are the linear
interpolation of the rows (s, counts). Each interval is split until no backbone sample
point (the capsule ends) moves more than ``step_m`` between consecutive checked
configurations; the split is verified on the computed points, not assumed.
"""

from __future__ import annotations

import numpy as np

from planner.independent.frames import capsule_ends
from planner.independent.robot_file import RobotSpec
from planner.independent.tendons import shapes_from_counts

MAX_CONFIGURATIONS = 400_000
MAX_REFINEMENTS = 6


class TooManyConfigurations(RuntimeError):
    """The motion needs more checked configurations than MAX_CONFIGURATIONS."""


def _times(t: np.ndarray, per: np.ndarray) -> np.ndarray:
    if per.sum() > MAX_CONFIGURATIONS:
        raise TooManyConfigurations(f"the motion needs {int(per.sum())} checked configurations "
                                    f"(the independent check stops at {MAX_CONFIGURATIONS})")
    parts = [t[i] + (t[i + 1] - t[i]) * np.arange(n) / n for i, n in enumerate(per)]
    return np.append(np.concatenate(parts), t[-1])


#: The first split assumes the motion within an interval is up to this much longer than the
#: rows' chord (the split is verified and refined anyway).
FIRST_GUESS = 1.3


def dense(robot: RobotSpec, t: np.ndarray, counts: np.ndarray, step_m: float
          ) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Times (F,) s, shapes (F, 9), capsule ends (F, C, 3, robot frame, m) there and the
    largest point motion (m) between consecutive ones, with every row among the times and
    that motion at most ``step_m``."""
    if len(t) < 2:
        Q = shapes_from_counts(robot, counts)
        return t.copy(), Q, capsule_ends(robot, Q), 0.0
    P = capsule_ends(robot, shapes_from_counts(robot, counts))
    chord = np.max(np.linalg.norm(np.diff(P, axis=0), axis=2), axis=1)
    per = np.maximum(1, np.ceil(FIRST_GUESS * chord / step_m)).astype(int)
    for _ in range(MAX_REFINEMENTS):
        tf = _times(t, per)
        C = np.column_stack([np.interp(tf, t, counts[:, m]) for m in range(counts.shape[1])])
        Q = shapes_from_counts(robot, C)
        P = capsule_ends(robot, Q)
        move = np.max(np.linalg.norm(np.diff(P, axis=0), axis=2), axis=1)
        owner = np.repeat(np.arange(len(per)), per)     # the row interval of each sub-step
        worst = np.zeros(len(per))
        np.maximum.at(worst, owner, move)
        if worst.max() <= step_m:
            return tf, Q, P, float(move.max())
        per = np.where(worst > step_m, np.ceil(per * worst / step_m * 1.1).astype(int), per)
    raise TooManyConfigurations(f"the motion between rows could not be split below {step_m * 1e3:g} mm per check")
