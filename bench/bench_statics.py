"""Benchmark: the statics equilibrium (docs/statics.md), one solve and a 200-knot trajectory.

Times, median over repeats after a warm-up: the unrolled damped-Newton CasADi Function
``StaticsModel.equilibrium`` on the VM (one knot: a direct call; 200 knots: ``Function.map``
through ``TendrilModel.evaluate``), the NumPy batch ``equilibrium_numeric`` (cold start from
the kinematic solution, and warm-started from the previous answer as the calibration fit
does), and the kinematic ``q_from_lengths`` for scale. The trajectory: a circumnutation-like
loop of the middle and tip with growth, commanded by the kinematic lengths plus a common
pay-out (some tendons slack). Robot: the default, with model = "statics" and the test robot's
softer backbones. Units: milliseconds. Prints a table.
"""

from __future__ import annotations

import tomllib

import numpy as np

from bench.timing import median_ms
from tendril_model import TendrilModel, parse_robot
from tendril_model.description import default_robot_text
from tendril_model.statics import StaticsModel

N_KNOTS = 200
REPEATS = 15


def robot_and_lengths() -> tuple[StaticsModel, np.ndarray]:
    doc = tomllib.loads(default_robot_text())
    doc["statics"].update(model="statics", tendon_stiffness_n=400.0)
    doc["statics"]["middle"]["bending_stiffness_n_mm2"] = 3000.0
    doc["statics"]["tip"]["bending_stiffness_n_mm2"] = 300.0
    m = TendrilModel(parse_robot(doc))
    u = np.linspace(0.0, 2.0, N_KNOTS)
    Q = np.zeros((N_KNOTS, 9))
    Q[:, 0] = 0.616
    Q[:, 3], Q[:, 6] = 0.30 + 0.03 * u, 0.11 + 0.02 * u
    Q[:, 4], Q[:, 5] = 0.4 * np.cos(2 * np.pi * u), 0.4 * np.sin(2 * np.pi * u)
    Q[:, 7], Q[:, 8] = 0.7 * np.cos(-4 * np.pi * u), 0.7 * np.sin(-4 * np.pi * u)
    L = m.evaluate(m.tendon_lengths, Q)[0]
    L[:, 3:] += 3e-3 * (1 + np.sin(3 * u))[:, None]
    return StaticsModel(m), L


def main() -> None:
    sm, L = robot_and_lengths()
    m = sm.model
    warm = sm.solve_numeric(L)[0][:, 1:]
    q_eq = m.evaluate(sm.equilibrium, L)[0]
    rows = [
        ("kinematic q_from_lengths, 1 knot", lambda: m.q_from_lengths(L[0])),
        ("kinematic q_from_lengths, 200 knots (map)", lambda: m.evaluate(m.q_from_lengths, L)),
        ("statics equilibrium (CasADi VM), 1 knot", lambda: sm.equilibrium(L[0])),
        ("statics equilibrium (CasADi VM), 200 knots (map)", lambda: m.evaluate(sm.equilibrium, L)),
        ("statics NumPy batch, 1 knot, cold", lambda: sm.solve_numeric(L[:1])),
        ("statics NumPy batch, 200 knots, cold", lambda: sm.solve_numeric(L)),
        ("statics NumPy batch, 200 knots, warm", lambda: sm.solve_numeric(L, x0=warm)),
        ("statics IFT Jacobian dq/dl, 1 knot", lambda: sm.equilibrium_jacobian(L[0])),
        ("statics inverse commanded_lengths, 200 knots", lambda: m.evaluate(sm.commanded_lengths, q_eq)),
    ]
    print(f"statics benchmark: {N_KNOTS} knots, median of {REPEATS} (ms)")
    for label, fn in rows:
        print(f"  {label:<50} {median_ms(fn, REPEATS):9.3f}")
    res = m.evaluate(sm.equilibrium, L)[2]
    print(f"  largest |dV/dx| after the unrolled solve: {res.max():.2g}")


if __name__ == "__main__":
    main()
