"""The Gauss-Newton + cheap-curvature Hessian of the OCP's Lagrangian, assembled stage-wise.

IPOPT gets the upper triangle of

    H = 2 lam_f J_r^T J_r + sum_i lam_g,i grad^2 g_i    (i over every row but the collision slots)

where r stacks the named cost residuals and the clearance reward (docs/ocp.md section 3).
The collision slots' curvature, the expensive part, is left out, as in TrajOpt's
convexification. Knot k < N contributes an 18 x 18 block over (x_k, u_k), knot N a 9 x 9
block over x_N; the linear residuals (shape, effort, jerk) give constant matrices. Where
each variable and multiplier sits comes from the problem's ``Layout`` only.

Units follow the problem: q in SI, u in 1/s, dt in s; the Hessian is in objective units
over those of z.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import casadi as ca
import numpy as np

from planner.optimal.costs import knot_coefficients
from planner.optimal.params import Q_SCALE


class OCProblem(Protocol):
    """What the stage-wise assemblies (this module and planner.optimal.jacobian) read of a
    problem (planner.optimal.problem.OCProblem, which imports them, so it is described here
    rather than imported)."""

    model: Any          # the TendrilModel
    settings: Any       # its ProblemSettings
    lay: Any            # its Layout
    H: int              # number of hooks
    z: ca.MX            # decision vector
    p: ca.MX            # parameter vector
    stage_fn: ca.Function
    hook_fn: ca.Function
    residual_knot: ca.Function        # planner.optimal.costs
    residual_terminal: ca.Function


def reference_hessian(z: ca.MX, p: ca.MX, lam_f: ca.MX, lam_g: ca.MX, r_all: ca.MX, g: ca.MX,
                      curved_rows: np.ndarray) -> ca.Function:
    """The same Hessian written as one whole-NLP AD expression (full, not a triangle), for
    checking the stage-wise assembly: ``f(z, p, lam_f, lam_g)``."""
    Jr = ca.jacobian(r_all, z)
    rows = curved_rows.tolist()
    H = 2 * lam_f * ca.mtimes(Jr.T, Jr) + ca.hessian(ca.dot(lam_g[rows], g[rows]), z)[0]
    return ca.Function("hess_reference", [z, p, lam_f, lam_g], [H])


def stage_functions(ocp: OCProblem) -> dict[str, ca.Function]:
    """SX functions of one knot's Hessian block: ``hess_stage`` over (x_k, u_k) for k < N and
    ``hess_terminal`` over x_N (planner.optimal.compiled may compile them). Their ``coef``
    input holds the per-knot cost weights (planner.optimal.costs.knot_coefficients), so that
    they do not depend on the knot count."""
    m, lay = ocp.model, ocp.lay
    M = lay.M
    q, q_fix = ca.SX.sym("q", 9), ca.SX.sym("q_fixed", 9)
    slot = ca.SX.sym("slot", ocp.stage_fn.size1_in(2), M)
    dt, u, lf, wref = ca.SX.sym("dt"), ca.SX.sym("u", 9), ca.SX.sym("lam_f"), ca.SX.sym("ref_weight")
    l_gap, l_rate = ca.SX.sym("lam_gap", 9), ca.SX.sym("lam_rate", 9)
    l_bend = ca.SX.sym("lam_bend", len(lay.bend_blocks))
    coef = ca.SX.sym("coef", 2)     # planner.optimal.costs.knot_coefficients
    # Gauss-Newton of the knot's residuals (planner.optimal.costs; the reference does not
    # change their Jacobian)
    J_r = ca.jacobian(ca.vertcat(*ocp.residual_knot(q, q_fix, slot, ca.SX.zeros(3), wref, coef)), q)
    H_x = 2 * lf * (J_r.T @ J_r)
    for i, (j, _) in enumerate(lay.bend_blocks):
        H_x += 2 * l_bend[i] * ca.diag(ca.DM([1.0 if r in (3 * j + 1, 3 * j + 2) else 0.0 for r in range(9)]))
    xu = ca.vertcat(q, u)
    L_q = m.tendon_lengths(q)
    lag = -ca.dot(l_gap, m.step(q, u, dt)) + ca.dot(l_rate, L_q * (ca.exp(u * dt) - 1))
    H_xu = ca.densify(ca.hessian(lag, xu)[0] + ca.diagcat(H_x, ca.SX.zeros(9, 9)))
    blk = ca.Function("hess_stage", [q, u, q_fix, slot, wref, lf, l_gap, l_rate, l_bend, dt, coef], [H_xu])
    l_term, p_term = ca.SX.sym("lam_term"), ca.SX.sym("terminal_active")
    hook_sel, target = ca.SX.sym("hook", ocp.H), ca.SX.sym("target", 6)
    err = ocp.hook_fn(q, q_fix) @ hook_sel - target
    J_h = ca.jacobian(ocp.residual_terminal(q, q_fix, hook_sel, target, p_term), q)
    H_N = H_x + 2 * lf * (J_h.T @ J_h) + ca.hessian(l_term * p_term * ca.sumsqr(err[0:3]), q)[0]
    blkN = ca.Function("hess_terminal", [q, q_fix, slot, wref, lf, l_bend, l_term, hook_sel, target, p_term, coef],
                       [ca.densify(H_N)])
    return {"hess_stage": blk, "hess_terminal": blkN}


def stagewise_hessian(ocp: OCProblem, fns: dict[str, ca.Function], lam_f: ca.MX, lam_g: ca.MX) -> ca.Function:
    """IPOPT's ``hess_lag``: ``(x, p, lam_f, lam_g) -> triu_hess_gamma_x_x`` over z, from
    mapped per-knot SX blocks (``fns``: ``stage_functions``, as given or compiled) gathered
    into the upper triangle (one indexing node, linear in the knot count)."""
    lay = ocp.lay
    N, M = lay.N, lay.M
    v = lay.variables.symbolic(ocp.z)
    par = lay.parameters.symbolic(ocp.p)
    lam = lay.constraints.symbolic(lam_g)
    X, U = v["x"], v["u"]
    slots = ca.reshape(par["slots"], ocp.stage_fn.size1_in(2), M * (N + 1))
    lam_bend = ca.vertcat(*(lam[name] for _, name in lay.bend_blocks)) if lay.bend_blocks else ca.MX(0, N + 1)
    blk, blkN = fns["hess_stage"], fns["hess_terminal"]
    coef = ca.DM(knot_coefficients(ocp.settings.weights, N, M))
    blocks = blk.map(N)(X[:, :N], U, par["q0"], slots[:, :M * N], par["ref_weight"][:, :N], lam_f, lam["gap"],
                        lam["rate"], lam_bend[:, :N], par["dt"], coef)
    last = blkN(X[:, N], par["q0"], slots[:, M * N:], par["ref_weight"][:, N], lam_f, lam_bend[:, N],
                lam["terminal"], par["hook_select"], par["target"], par["terminal_active"], coef)
    # The blocks cover disjoint variables (x_k, u_k) and x_N, so each nonzero of the upper
    # triangle over z is one block entry or none: a gather of the blocks' nonzeros plus
    # the constant Gauss-Newton terms of the linear residuals (shape, effort, jerk).
    values = ca.vertcat(ca.vec(blocks), ca.vec(last), 0)
    rows, cols, gather, fixed, jerk = hessian_pattern(ocp)
    pattern = ca.Sparsity.triplet(lay.n, lay.n, rows.tolist(), cols.tolist())
    # triplet() orders nonzeros column-major; rows/cols/gather/... are already in that order
    linear = ca.DM(fixed) + ca.DM(jerk) / par["dt"] ** 4
    H = ca.sparsity_cast(values[gather.tolist()] + 2 * lam_f * linear, pattern)
    return ca.Function("nlp_hess_l", [ocp.z, ocp.p, lam_f, lam_g], [H],
                       ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])


def _block_of_variables(ocp: OCProblem) -> tuple[np.ndarray, np.ndarray]:
    """Each decision variable's stage block (-1: in none, e.g. the slacks) and its place in it
    (x_k first, then u_k)."""
    lay, N = ocp.lay, ocp.lay.N
    blk = np.full(lay.n, -1)
    loc = np.zeros(lay.n, dtype=int)
    ix, iu = lay.variables.indices("x"), lay.variables.indices("u")
    for k in range(N + 1):
        blk[ix[:, k]] = k
        loc[ix[:, k]] = np.arange(9)
    for k in range(N):
        blk[iu[:, k]] = k
        loc[iu[:, k]] = 9 + np.arange(9)
    return blk, loc


def hessian_pattern(ocp: OCProblem) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Upper-triangle nonzeros over z (column-major order): rows, cols, the index of each in
    the stacked block nonzeros (the last index is a zero), and the linear residuals' values:
    shape and effort, and jerk at dt = 1 s (it scales as dt^-4)."""
    N, n = ocp.lay.N, ocp.lay.n
    blk, loc = _block_of_variables(ocp)
    in_block = np.flatnonzero(blk >= 0)
    # pairs inside each block (upper triangle over z)
    r_b, c_b = [], []
    for k in range(N + 1):
        idx = in_block[blk[in_block] == k]
        rr, cc = np.meshgrid(idx, idx, indexing="ij")
        keep = rr <= cc
        r_b.append(rr[keep])
        c_b.append(cc[keep])
    r_b, c_b = np.concatenate(r_b), np.concatenate(c_b)
    diag, jerk_gn = linear_gauss_newton(ocp)
    on_diag = np.flatnonzero(diag)
    upper = jerk_gn.rows <= jerk_gn.cols
    rows = np.concatenate([r_b, on_diag, jerk_gn.rows[upper]])
    cols = np.concatenate([c_b, on_diag, jerk_gn.cols[upper]])
    key = np.unique(cols.astype(np.int64) * n + rows)  # column-major order, duplicates merged
    rows, cols = key % n, key // n
    zero = 18 * 18 * N + 81
    size = np.where(blk[rows] == N, 9, 18)
    same = (blk[rows] >= 0) & (blk[rows] == blk[cols])
    offset = np.where(blk[rows] == N, 18 * 18 * N, 18 * 18 * np.maximum(blk[rows], 0))
    gather = np.where(same, offset + loc[cols] * size + loc[rows], zero)
    fixed = np.where(rows == cols, diag[rows], 0.0)
    jerk = jerk_gn.at(rows, cols)
    return rows, cols, gather, fixed, jerk


@dataclass(frozen=True)
class Triplets:
    """A sparse n x n matrix as unique (row, col, value) entries in column-major order."""

    n: int
    rows: np.ndarray
    cols: np.ndarray
    values: np.ndarray

    def at(self, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """The entries at (rows, cols); 0 where the matrix has none."""
        key = self.cols.astype(np.int64) * self.n + self.rows
        want = np.asarray(cols, dtype=np.int64) * self.n + np.asarray(rows)
        i = np.clip(np.searchsorted(key, want), 0, max(len(key) - 1, 0))
        return np.where((len(key) > 0) & (key[i] == want), self.values[i], 0.0)

    def casadi(self) -> ca.DM:
        return ca.DM(ca.Sparsity.triplet(self.n, self.n, self.rows.tolist(), self.cols.tolist()), self.values)


def linear_gauss_newton(ocp: OCProblem) -> tuple[np.ndarray, Triplets]:
    """J^T J of the linear residuals over z: the diagonal of the shape and effort terms (n,),
    and the jerk term's banded matrix at dt = 1 s (it scales as dt^-4).

    The jerk residual of tendon i is c (u_{k+2} - 2 u_{k+1} + u_k) for k = 0..N-3 with
    c^2 = w_jerk / (N - 2) / jerk_scale^2, so J^T J couples u_a and u_b of one tendon by
    c^2 (D^T D)_ab, D the (N-2) x N second-difference matrix: nonzero for |a - b| <= 2.
    """
    w, lay = ocp.settings.weights, ocp.lay
    N, n = lay.N, lay.n
    ix, iu = lay.variables.flat("x"), lay.variables.flat("u")  # knot after knot
    d = np.zeros(n)
    d[ix] = w.shape / (N + 1) / np.tile(Q_SCALE, N + 1) ** 2
    d[iu] = w.effort / N / w.effort_scale_per_s**2
    c2 = w.jerk / max(N - 2, 1) / w.jerk_scale_per_s3**2
    Dk = np.zeros((max(N - 2, 0), N))
    for shift, coef in enumerate((1.0, -2.0, 1.0)):
        Dk[np.arange(N - 2), np.arange(N - 2) + shift] = coef
    DtD = c2 * (Dk.T @ Dk)                                     # (N, N), banded
    a, b = np.nonzero(DtD)
    comp = np.arange(9)
    rows = (iu.reshape(N, 9)[a][:, comp]).ravel()              # u_a, tendon i: iu[9 a + i]
    cols = (iu.reshape(N, 9)[b][:, comp]).ravel()
    vals = np.repeat(DtD[a, b], 9)
    order = np.argsort(cols.astype(np.int64) * n + rows)
    return d, Triplets(n, rows[order], cols[order], vals[order])
