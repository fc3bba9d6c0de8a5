"""A receding-horizon re-solve: the plan's horizon moved on by one knot, from a measured start.

After a plan, the robot has moved one knot step along it and the encoders report where it
really is (a few mm and mrad off). The same built problem is re-solved once (no collision
re-query: the plan's contact slots, shifted with their knots, stand in for them), warm-started
from the plan shifted by one knot: every knot-indexed parameter, state, control and slack moves
one knot earlier and the last knot is repeated. IPOPT also gets the plan's multipliers,
shifted the same way (FATROP's interface takes primal starts only).

Robot frame, SI: q as in the problem (m, rad), dt in s.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from planner.optimal.layout import Stack


def shift_knots(values: np.ndarray, knots: int) -> np.ndarray:
    """A (rows, knots) array moved one knot earlier, its last knot repeated."""
    values = np.asarray(values, float)
    if values.shape[1] != knots:
        raise ValueError(f"expected {knots} knots, got {values.shape}")
    return np.concatenate([values[:, 1:], values[:, -1:]], axis=1)


def _shift_stack(stack: Stack, v: np.ndarray) -> np.ndarray:
    """Every block of ``stack`` in the vector ``v`` shifted by one knot (single-knot blocks kept)."""
    parts = stack.split(v)
    return stack.join({name: (shift_knots(part, part.shape[1]) if part.shape[1] > 1 else part)
                       for name, part in parts.items()})


def shifted_problem(problem: Any, params: Any, z: np.ndarray, q_start: np.ndarray
                    ) -> tuple[Any, np.ndarray]:
    """(parameters, warm start z) of the horizon moved on by one knot and started at q_start
    (9,): the reference, weights, shape reference and contact slots shifted; the plan's
    states, controls and slacks shifted, with the first state set to q_start."""
    lay = problem.lay
    N, M = lay.N, lay.M
    slots = np.asarray(params.slots, float)
    width = slots.shape[0]
    per_knot = slots.reshape(width * M, N + 1, order="F")
    new = dataclasses.replace(params, q0=np.asarray(q_start, float), ref=shift_knots(params.ref, N + 1),
                              ref_weight=shift_knots(np.asarray(params.ref_weight)[None, :], N + 1)[0],
                              qref=shift_knots(params.qref, N + 1),
                              slots=shift_knots(per_knot, N + 1).reshape(width, M * (N + 1), order="F"))
    X, U, S = lay.split(z)
    X = shift_knots(X, N + 1)
    X[:, 0] = q_start
    return new, lay.join(X, shift_knots(U, N), shift_knots(S, N + 1))


def receding_resolve(problem: Any, params: Any, z: np.ndarray, q_start: np.ndarray, trust: float,
                     multipliers: dict | None = None) -> tuple[np.ndarray, float, dict]:
    """One warm re-solve of the shifted horizon (``shifted_problem``) inside the trust box
    ``trust`` (times Q_SCALE) around the shifted plan; (z, objective, solver stats).
    ``multipliers`` (the plan's last solve's, IPOPT only) are shifted the same way."""
    p, z0 = shifted_problem(problem, params, z, q_start)
    lbx, ubx = problem.bounds(problem.lay.split(z0)[0], trust, p.q0)
    z0 = problem.with_feasible_slacks(np.clip(z0, lbx, ubx), p)
    warm = None
    if multipliers is not None and problem.stage_problem is None:
        warm = {"lam_x": _shift_stack(problem.lay.variables, multipliers["lam_x"]),
                "lam_g": _shift_stack(problem.lay.constraints, multipliers["lam_g"])}
    z_new, f, stats, _ = problem.solve(z0, p, lbx, ubx, warm)
    return z_new, f, stats
