"""The constraint Jacobian and the objective gradient of the OCP, assembled stage-wise.

IPOPT asks for ``g`` and ``dg/dz`` at every iteration and for ``df/dz`` at every accepted
one. CasADi's automatic MX Jacobian of the whole NLP costs about 55 ms at 200 knots
(measured: 1.1 s of a 2 s attach solve); expanding the NLP to SX makes it fast but takes
seconds to build. Here each knot's constraint rows and objective terms are one small SX
function of that knot's variables, mapped over the knots; its dense (structurally sparse)
Jacobian is gathered into the NLP's pattern by one indexing node, as the Hessian is in
``planner.optimal.hessian``. The values are those of the problem's own expressions (a test
compares them with CasADi's whole-NLP AD); only the order of evaluation differs.

Stage k < N owns the rows ``gap_k`` (9), the bend rows (one per bending section), ``rate_k``
(9) and ``collision_k`` (M), over its variables w_k = (x_k, u_k, s_k, x_{k+1}); the last
knot owns the bend rows, ``terminal`` and ``collision_N`` over (x_N, s_N). Where each row
and variable sits comes from the problem's ``Layout`` only.

Units follow the problem: q in SI, u in 1/s, dt in s, slacks in m.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from planner.optimal.costs import knot_coefficients
from planner.optimal.hessian import OCProblem


# ----------------------------------------------------------------------------- stage functions
def stage_functions(ocp: OCProblem) -> dict[str, ca.Function]:
    """The per-knot SX functions this module maps (planner.optimal.compiled may compile them):
    the constraint rows with and without their Jacobian, and the objective's nonlinear terms.
    None depends on the knot count."""
    out = {}
    for jacobian in (False, True):
        stage, last = _stage_rows(ocp, jacobian)
        out[stage.name()], out[last.name()] = stage, last
    out.update(_objective_functions(ocp))
    return out


def _stage_rows(ocp: OCProblem, jacobian: bool) -> tuple[ca.Function, ca.Function]:
    """SX functions of one knot's constraint rows (and, if ``jacobian``, their Jacobian over
    the knot's variables): the one definition of the NLP's constraints.

    ``stage(w, q_fixed, slots, dt) -> c [, dc/dw]`` for k < N with w = (x_k, u_k, s_k, x_{k+1}):
    the multiple-shooting gap x_{k+1} - step(x_k, u_k, dt) (= 0), the squared bend magnitude
    of each bending section (<= its limit), the exact tendon length change over the step
    L(x_k) (exp(u_k dt) - 1) (within the motor's reach, m) and the linearised collision
    margins plus slacks (>= 0, m). ``last(w, q_fixed, slots, hook_select, target, target_tol,
    terminal_active) -> c [, dc/dw]`` with w = (x_N, s_N): the bends, the terminal row
    (attach: the hook point within target_tol of its target, <= 0) and the collision rows.
    """
    m, lay = ocp.model, ocp.lay
    M = lay.M
    q, u, s, q_next = ca.SX.sym("q", 9), ca.SX.sym("u", 9), ca.SX.sym("s", M), ca.SX.sym("q_next", 9)
    q_fix, dt = ca.SX.sym("q_fixed", 9), ca.SX.sym("dt")
    slot = ca.SX.sym("slot", ocp.stage_fn.size1_in(2), M)
    margins = ocp.stage_fn(q, q_fix, slot)[1]
    bends = [q[3 * j + 1] ** 2 + q[3 * j + 2] ** 2 for j, _ in lay.bend_blocks]
    c = ca.vertcat(q_next - m.step(q, u, dt), *bends, m.tendon_lengths(q) * (ca.exp(u * dt) - 1), margins + s)
    w = ca.vertcat(q, u, s, q_next)
    suffix = "_jac" if jacobian else ""
    stage = ca.Function("constraint_stage" + suffix, [w, q_fix, slot, dt], [c, ca.jacobian(c, w)] if jacobian else [c])
    hook_sel, target = ca.SX.sym("hook", ocp.H), ca.SX.sym("target", 6)
    tol, active = ca.SX.sym("target_tol"), ca.SX.sym("terminal_active")
    err = ocp.hook_fn(q, q_fix) @ hook_sel - target
    c_N = ca.vertcat(*bends, active * ca.sumsqr(err[0:3]) - tol**2, margins + s)
    w_N = ca.vertcat(q, s)
    last = ca.Function("constraint_last" + suffix, [w_N, q_fix, slot, hook_sel, target, tol, active],
                       [c_N, ca.jacobian(c_N, w_N)] if jacobian else [c_N])
    return stage, last


def _stage_columns(lay: Any, M: int) -> tuple[np.ndarray, np.ndarray]:
    """The decision-vector positions of each stage's variables: (N, 27 + M) for k < N
    (x_k, u_k, s_k, x_{k+1}) and (9 + M,) for the last knot (x_N, s_N)."""
    N = lay.N
    ix, iu, isl = lay.variables.indices("x"), lay.variables.indices("u"), lay.variables.indices("slack")
    cols = np.concatenate([ix[:, :N], iu, isl[:, :N], ix[:, 1:]], axis=0).T
    return cols, np.concatenate([ix[:, N], isl[:, N]])


def _stage_rows_of_g(lay: Any) -> tuple[np.ndarray, np.ndarray]:
    """The constraint-vector positions of each stage's rows, in the order of ``_stage_rows``:
    (N, 18 + bends + M) for k < N and (bends + 1 + M,) for the last knot."""
    N, c = lay.N, lay.constraints
    bends = [c.indices(name) for _, name in lay.bend_blocks]
    rows = np.concatenate([c.indices("gap"), *(b[:, :N] for b in bends), c.indices("rate"),
                           c.indices("collision")[:, :N]], axis=0).T
    last = np.concatenate([*(b[:, N] for b in bends), c.indices("terminal")[:, 0], c.indices("collision")[:, N]])
    return rows, last


def _gather(local_sp: ca.Sparsity, rows: np.ndarray, cols: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Global (row, col) of each nonzero of one stage's Jacobian, in its nonzero order."""
    lr, lc = local_sp.get_triplet()
    return rows[np.asarray(lr, dtype=int)], cols[np.asarray(lc, dtype=int)]


def gathered(values: ca.MX, rows: np.ndarray, cols: np.ndarray, shape: tuple[int, int]) -> ca.MX:
    """The sparse matrix of ``shape`` whose entry (rows[i], cols[i]) is ``values[i]`` (one
    indexing node: the values put in the pattern's column-major order). Raises if two values
    claim one entry (the stage blocks must be disjoint)."""
    key = np.asarray(cols, np.int64) * shape[0] + np.asarray(rows, np.int64)
    order = np.argsort(key)                                  # column-major, as Sparsity.triplet orders
    if np.any(np.diff(key[order]) == 0):
        raise AssertionError("two stages claim one matrix entry: the stage blocks must be disjoint")
    pattern = ca.Sparsity.triplet(shape[0], shape[1], np.asarray(rows)[order].tolist(),
                                  np.asarray(cols)[order].tolist())
    return ca.sparsity_cast(values[order.tolist()], pattern)


def nonzeros(A: ca.MX) -> ca.MX:
    """The structural nonzeros of ``A`` as a column, in CasADi's (column-major) order."""
    return ca.sparsity_cast(A, ca.Sparsity.dense(A.nnz(), 1))


def _mapped_rows(ocp: OCProblem, fns: dict[str, ca.Function], jacobian: bool) -> tuple[ca.MX, list[ca.MX]]:
    """The constraint vector g over z (every row is one stage row, gathered into the layout's
    order) and, if ``jacobian``, the mapped stage Jacobians [J (rows, N (27 + M)), J_N];
    ``fns``: ``stage_functions``, as given or compiled."""
    lay = ocp.lay
    N, M = lay.N, lay.M
    v = lay.variables.symbolic(ocp.z)
    par = lay.parameters.symbolic(ocp.p)
    slots = ca.reshape(par["slots"], ocp.stage_fn.size1_in(2), M * (N + 1))
    suffix = "_jac" if jacobian else ""
    stage, last = fns["constraint_stage" + suffix], fns["constraint_last" + suffix]
    X, U, S = v["x"], v["u"], v["slack"]
    out = stage.map(N)(ca.vertcat(X[:, :N], U, S[:, :N], X[:, 1:]), par["q0"], slots[:, :M * N], par["dt"])
    out_N = last(ca.vertcat(X[:, N], S[:, N]), par["q0"], slots[:, M * N:], par["hook_select"], par["target"],
                 par["target_tol"], par["terminal_active"])
    C, c_N = (out[0], out_N[0]) if jacobian else (out, out_N)
    rows, rows_N = _stage_rows_of_g(lay)
    where = np.concatenate([rows.ravel(), rows_N])          # stage-major, as vec(C) then c_N
    g = ca.vertcat(ca.vec(C), c_N)[np.argsort(where).tolist()]
    return g, ([out[1], out_N[1]] if jacobian else [])


def constraint_vector(ocp: OCProblem, fns: dict[str, ca.Function]) -> ca.MX:
    """The NLP's constraint vector g(z, p), in the layout's order (see ``_stage_rows``)."""
    return _mapped_rows(ocp, fns, jacobian=False)[0]


def stagewise_jacobian(ocp: OCProblem, fns: dict[str, ca.Function]) -> ca.Function:
    """IPOPT's ``jac_g``: ``(x, p) -> (g, jac_g_x)`` from mapped per-knot SX rows and
    Jacobian blocks, gathered into the constraint vector and the Jacobian's pattern."""
    lay = ocp.lay
    N, M = lay.N, lay.M
    g, (J, J_N) = _mapped_rows(ocp, fns, jacobian=True)
    rows, rows_N = _stage_rows_of_g(lay)
    stage, last = fns["constraint_stage_jac"], fns["constraint_last_jac"]
    # the Jacobian: each nonzero belongs to the stage of its row
    cols, cols_N = _stage_columns(lay, M)
    sp_k, sp_N = stage.sparsity_out(1), last.sparsity_out(1)
    r_all, c_all = [], []
    for k in range(N):
        r, cc = _gather(sp_k, rows[k], cols[k])
        r_all.append(r)
        c_all.append(cc)
    r, cc = _gather(sp_N, rows_N, cols_N)
    r_all, c_all = np.concatenate([*r_all, r]), np.concatenate([*c_all, cc])
    # the mapped Jacobian's nonzeros: stage 0's, stage 1's, ... (one pattern per stage), then the last's
    jac = gathered(ca.vertcat(nonzeros(J), nonzeros(J_N)), r_all, c_all, (lay.constraints.n, lay.n))
    return ca.Function("nlp_jac_g", [ocp.z, ocp.p], [g, jac], ["x", "p"], ["g", "jac_g_x"])


# ----------------------------------------------------------------------------- objective gradient
def _objective_functions(ocp: OCProblem) -> dict[str, ca.Function]:
    """``objective_knot(q, q_fixed, slots, ref, ref_weight, coef) -> (f_k, df_k/dq)``: tip
    tracking and the clearance reward of one knot, ``coef`` =
    planner.optimal.costs.knot_coefficients (they hold the knot count);
    ``objective_terminal(q, q_fixed, hook_select, target, terminal_active) -> (f_T, df_T/dq)``:
    the terminal hook error. Both the squares of planner.optimal.costs' residuals."""
    M = ocp.lay.M
    width = ocp.stage_fn.size1_in(2)
    q, q_fix, ref, wref = ca.SX.sym("q", 9), ca.SX.sym("q_fixed", 9), ca.SX.sym("ref", 3), ca.SX.sym("ref_weight")
    slot, coef = ca.SX.sym("slot", width, M), ca.SX.sym("coef", 2)
    r_track, r_clear = ocp.residual_knot(q, q_fix, slot, ref, wref, coef)
    f_k = ca.sumsqr(r_track) + ca.sumsqr(r_clear)
    knot = ca.Function("objective_knot", [q, q_fix, slot, ref, wref, coef], [f_k, ca.gradient(f_k, q)])
    hook_sel, target, active = ca.SX.sym("hook", ocp.H), ca.SX.sym("target", 6), ca.SX.sym("terminal_active")
    f_T = ca.sumsqr(ocp.residual_terminal(q, q_fix, hook_sel, target, active))
    term = ca.Function("objective_terminal", [q, q_fix, hook_sel, target, active], [f_T, ca.gradient(f_T, q)])
    return {"objective_knot": knot, "objective_terminal": term}


def stagewise_gradient(ocp: OCProblem, fns: dict[str, ca.Function], quadratic_diagonal: np.ndarray,
                       jerk: Any) -> ca.Function:
    """IPOPT's ``grad_f``: ``(x, p) -> (f, grad_f_x)``, the problem's objective and its gradient.

    The nonlinear terms (tip tracking, the clearance reward, the terminal hook error) come
    from one mapped SX function per knot (``fns``: ``stage_functions``, as given or compiled);
    the quadratic terms from ``linear_gauss_newton``'s matrices of the same problem: the shape
    and effort terms are dz^T D dz with dz = z - (qref at the states), D =
    ``quadratic_diagonal``, and the jerk term is z^T J z / dt^4 (``jerk``,
    planner.optimal.hessian.Triplets, at dt = 1 s); the slack penalty is linear. It is the
    same objective as the problem's named residuals (``OCProblem._objective_terms``)
    evaluated knot by knot; a test checks both values and the gradient against CasADi's AD.
    """
    lay, w, s = ocp.lay, ocp.settings.weights, ocp.settings
    N, M = lay.N, lay.M
    z, v, par = ocp.z, lay.variables.symbolic(ocp.z), lay.parameters.symbolic(ocp.p)
    slots = ca.reshape(par["slots"], ocp.stage_fn.size1_in(2), M * (N + 1))
    coef = ca.DM(knot_coefficients(w, N, M))
    F, G = fns["objective_knot"].map(N + 1)(v["x"], par["q0"], slots, par["ref"], par["ref_weight"], coef)
    f_N, g_N = fns["objective_terminal"](v["x"][:, N], par["q0"], par["hook_select"], par["target"],
                                         par["terminal_active"])
    G = ca.horzcat(G[:, :N], G[:, N] + g_N)
    slack_grad = ca.repmat(par["mu"] / s.slack_scale_m, M, N + 1)
    linear = lay.variables.stack({"x": G, "u": ca.MX(9, N), "slack": slack_grad})
    z_ref = lay.variables.stack({"x": par["qref"], "u": ca.MX(9, N), "slack": ca.MX(M, N + 1)})
    J = jerk.casadi()
    dz, Jz = z - z_ref, ca.mtimes(J, z) / par["dt"] ** 4
    D = ca.DM(quadratic_diagonal)
    f = (ca.sum2(F) + f_N + ca.dot(dz, D * dz) + ca.dot(z, Jz)
         + par["mu"] * ca.sum1(ca.vec(v["slack"])) / s.slack_scale_m)
    grad = 2 * D * dz + 2 * Jz + linear
    return ca.Function("nlp_grad_f", [z, ocp.p], [f, grad], ["x", "p"], ["f", "grad_f_x"])
