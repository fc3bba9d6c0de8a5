"""The OCP's nonlinear cost residuals, per knot: written once, read by every assembly.

J = |r|^2 for each named term (docs/ocp.md section 3). The two nonlinear residuals of a knot
are the tip tracking error and the clearance reward's hinge; the last knot adds the engaging
hook's error against its target. The problem's reference objective (planner.optimal.problem),
IPOPT's stage-wise gradient (planner.optimal.jacobian) and Gauss-Newton Hessian
(planner.optimal.hessian) and FATROP's lifted stages (planner.optimal.fatrop) all evaluate
these functions; the linear terms (shape, effort, jerk) are quadratic forms each assembly
writes in its own variables.

The per-knot weight shares (``knot_coefficients``) are inputs, so the functions hold no knot
count. SI: q as in the model, residuals dimensionless.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np


def knot_residual(ocp: Any) -> ca.Function:
    """``residual_knot(q, q_fixed, slot, ref, ref_weight, coef) -> (r_track (3), r_clear (M))``:
    coef[0] sqrt(ref_weight) (tip - ref) / tracking_scale and coef[1] max(0, buffer - margin) /
    buffer, with ``coef`` = ``knot_coefficients`` (square roots of the per-knot weights)."""
    w, buf = ocp.settings.weights, ocp.settings.clearance_buffer_m
    q, q_fix, ref, wref = ca.SX.sym("q", 9), ca.SX.sym("q_fixed", 9), ca.SX.sym("ref", 3), ca.SX.sym("ref_weight")
    slot, coef = ca.SX.sym("slot", ocp.stage_fn.size1_in(2), ocp.lay.M), ca.SX.sym("coef", 2)
    tip, margins = ocp.stage_fn(q, q_fix, slot)
    r_track = coef[0] * ca.sqrt(wref) * (tip - ref) / w.tracking_scale_m
    r_clear = coef[1] * ca.fmax(0, buf - margins) / buf
    return ca.Function("residual_knot", [q, q_fix, slot, ref, wref, coef], [r_track, r_clear],
                       ["q", "q_fixed", "slot", "ref", "ref_weight", "coef"], ["r_track", "r_clear"])


def terminal_residual(ocp: Any) -> ca.Function:
    """``residual_terminal(q, q_fixed, hook_select, target, terminal_active) -> r (6)``: the
    engaging hook's point and lever * direction against the target, sqrt(terminal weight) /
    tracking_scale; terminal_active is 0 (circumnutation) or 1 (attach)."""
    w = ocp.settings.weights
    q, q_fix = ca.SX.sym("q", 9), ca.SX.sym("q_fixed", 9)
    hook_sel, target, active = ca.SX.sym("hook", ocp.H), ca.SX.sym("target", 6), ca.SX.sym("terminal_active")
    err = ocp.hook_fn(q, q_fix) @ hook_sel - target
    return ca.Function("residual_terminal", [q, q_fix, hook_sel, target, active],
                       [np.sqrt(w.terminal) * active * err / w.tracking_scale_m],
                       ["q", "q_fixed", "hook_select", "target", "terminal_active"], ["r"])


def knot_coefficients(weights: Any, N: int, M: int) -> np.ndarray:
    """``residual_knot``'s coef: sqrt of the tracking and clearance weights' per-knot shares
    (the costs are averages over the N + 1 knots and, for clearance, the M slots)."""
    return np.sqrt([weights.tracking / (N + 1), weights.clearance / (M * (N + 1))])
