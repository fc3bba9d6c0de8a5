"""The tendon side of the plant, per motor: the planned tension at each row (N) and the
stiffness (N/m) of the tendon in series with its section, from the robot file's statics
parameters (docs/statics.md): tendon EA / path length; a section's spring stack rate plus its
backbone's bending stiffness seen by one tendon, EI / (r^2 L). A statics plan's tensions are
its own predictions (schedule.json ``tension_n``); a kinematic plan's are the base
pretension plus a third of the section's spring stack push at the planned length.
Motor order throughout; counts relative to the zero reference.
"""

from __future__ import annotations

import numpy as np

from tendril_model import Actuation, RobotDescription


def section_of_motor(robot: RobotDescription) -> np.ndarray:
    """(9,) section index of each motor."""
    out = np.zeros(9, dtype=int)
    for j, s in enumerate(robot.sections):
        out[list(s.motors)] = j
    return out


def stiffness_n_per_m(robot: RobotDescription, act: Actuation, counts: np.ndarray) -> np.ndarray:
    """(9,) per-motor stiffness (N/m) at the schedule's mean shape (rows (K, 9) of counts)."""
    st = robot.statics
    lengths = act.lengths_from_counts(counts.astype(float))[:, act.motor_of_tendon.argsort()]  # motor order
    path = lengths.mean(axis=0)
    q = act.q_from_counts(counts.astype(float)).mean(axis=0)
    sec = section_of_motor(robot)
    out = np.empty(9)
    for m in range(9):
        j = int(sec[m])
        r = robot.sections[j].tendon_radius_m
        seg = max(float(q[3 * j]), 1e-3)
        k_section = st.spring_rate_n_per_m[j] + st.bending_stiffness_nm2[j] / (r * r * seg)
        k_tendon = st.tendon_stiffness_n / max(float(path[m]), 1e-3)
        out[m] = 1.0 / (1.0 / k_section + 1.0 / k_tendon)
    return out


def planned_tension_n(robot: RobotDescription, act: Actuation, counts: np.ndarray,
                      statics_tension_n: np.ndarray | None) -> np.ndarray:
    """(K, 9) tension each row plans (N): the statics prediction when there is one, else the
    base pretension plus a third of the spring stack's push at the row's section length."""
    if statics_tension_n is not None:
        return np.asarray(statics_tension_n, dtype=float)
    st = robot.statics
    Q = act.q_from_counts(counts.astype(float))
    sec = section_of_motor(robot)
    out = np.empty(counts.shape, dtype=float)
    for m in range(9):
        j = int(sec[m])
        s = robot.sections[j]
        push = st.spring_preload_n[j] - st.spring_rate_n_per_m[j] * (Q[:, 3 * j] - s.length_min_m)
        out[:, m] = st.base_pretension_n + np.maximum(push, 0.0) / 3.0
    return out
