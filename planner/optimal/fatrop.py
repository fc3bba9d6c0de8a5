"""The OCP posed for FATROP: stage by stage, the jerk cost lifted into the state.

FATROP (CasADi's ``nlpsol(..., "fatrop", ...)``) is an interior-point method whose linear
algebra is a Riccati recursion over the stages. It needs an NLP in which

* the decision variables are ordered stage by stage, w = (x_0, u_0, x_1, u_1, ..., x_N, u_N);
* the constraints are ordered stage by stage, stage k's dynamics gaps x_{k+1} - F(x_k, u_k)
  first (the only rows that reach into the next stage), then its path constraints;
* the Hessian of the Lagrangian is block diagonal over the stages' (x_k, u_k) (the interface
  silently drops anything else).

The problem of ``planner.optimal.problem.OCProblem`` couples three knots in its jerk cost
(second differences of the strain rates), so here the two previous strain rates are states:

    x_k = (q_k[moving], u_{k-1}[free], u_{k-2}[free]),   u_k = (u_k[free], s_k),   u_N = s_N,

with x_{k+1} = (step(q_k, u_k, dt)[moving], u_k, u_{k-1}). Fixed components of q and pinned
strain rates are not variables (FATROP would turn each fixed bound into an equality that
duplicates the dynamics); the lags of x_0 are fixed at zero and the jerk term starts at k = 2,
so it is the same sum as the reference problem's. Every other term and row is the reference
problem's, evaluated from the same model functions; ``to_stage``/``from_stage`` map decision
vectors, bounds and constraint bounds between the two layouts, so the SCP loop does not see
which solver ran.

FATROP takes no user Hessian through the NLP dictionary, so the NLP's functions (value,
gradient, Jacobian, the Gauss-Newton + cheap-curvature Hessian of ``planner.optimal.hessian``)
are generated as C, compiled once per problem key and loaded as an external NLP
(``tendril_model.compiled.compiled_library``).

Units follow the problem: q in SI, u in 1/s, dt in s, slacks in m.
"""

from __future__ import annotations

import contextlib
import tempfile
import time
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from planner.optimal.costs import knot_coefficients
from planner.optimal.jacobian import gathered, nonzeros
from planner.optimal.keys import problem_key
from planner.optimal.params import Q_SCALE
from tendril_model.compiled import GroupReport, cache_dir, compiled_library, compiler, publish

_STAGE_INPUTS = ("x", "u", "x_next", "q_fixed", "slot", "dt", "ref", "ref_weight", "qref", "jerk_on", "mu")
_LAST_INPUTS = ("x", "u", "q_fixed", "slot", "dt", "ref", "ref_weight", "qref", "mu", "hook_select", "target",
                "target_tol", "terminal_active")


class StageProblem:
    """The lifted, stage-ordered NLP of one ``OCProblem`` and its FATROP solver."""

    def __init__(self, ocp: Any, build_solver: bool = True) -> None:
        """``build_solver`` False: only the layout maps and the interpreted (SX-mapped) NLP
        functions in ``nlp_functions`` (for checking them), no C library and no solver."""
        self.ocp = ocp
        lay = ocp.lay
        self.N, self.M = lay.N, lay.M
        N, M = self.N, self.M
        self.mov = np.flatnonzero(ocp.moving)
        self.pinned_base = not ocp.moving[0:3].any()
        self.free = np.arange(3, 9) if self.pinned_base else np.arange(9)
        # fixed components a free strain rate can still change: their gap rows stay, as equalities
        fixed = np.flatnonzero(~ocp.moving)
        self.held = np.array([i for i in fixed if i // 3 * 3 in (self.free // 3 * 3)], dtype=int)
        nq, nf = len(self.mov), len(self.free)
        self.nq, self.nf = nq, nf
        self.nx, self.nu = nq + 2 * nf, nf + M
        self.nb = len(lay.bend_blocks)
        self.n_path = self.nb + len(self.held) + nf + M     # rows of stage k < N after its gaps
        self.n_last = self.nb + 1 + M
        self.n = (N + 1) * self.nx + N * self.nu + M
        self.m = N * (self.nx + self.n_path) + self.n_last
        self._indices()
        self.key = problem_key(ocp, tag="fatrop solver")
        self.stage_key = problem_key(ocp, knots=False, solver_options=False, tag="fatrop stages")
        self.build_s, self.load_s = 0.0, 0.0
        if not build_solver:
            self._stage_functions()
            self.nlp_functions = self._nlp_functions(self.stage)
            self.solver, self.compile_report = None, GroupReport("interpreted", self.key, reason="not built")
            return
        self.solver, self.compile_report = self._cached_solver()

    def _cached_solver(self) -> tuple[ca.Function | None, GroupReport]:
        """The FATROP solver: deserialised from the disk cache (about 0.1 s at 200 knots), or
        built (symbolic functions, C library, solver; then cached). None and the reason when
        there is no C compiler."""
        path = cache_dir() / f"ocp_fatrop_{self.key}.casadi"
        if compiler() is None:
            return None, GroupReport("interpreted", self.key, reason="no C compiler, or TENDRIL_NO_JIT is set")
        if path.exists():
            t = time.perf_counter()
            try:
                with tempfile.TemporaryDirectory() as tmp, contextlib.chdir(tmp):
                    solver = ca.Function.load(str(path))
                self.load_s = time.perf_counter() - t
                return solver, GroupReport("loaded", self.key, load_s=self.load_s)
            except RuntimeError:            # a damaged or foreign file: rebuild it
                pass
        t = time.perf_counter()
        self._stage_functions()
        self.build_s = time.perf_counter() - t
        # the stage functions (no knot count in them) once per machine, the NLP's gathering
        # functions (knot count dependent, small) per problem, linked against them
        used = {name: f for name, f in self.stage.items() if not name.endswith("_r")}  # *_r: for the tests
        stage_lib, stage_report = compiled_library(used, "ocp_fatrop_stages", key=self.stage_key)
        if stage_lib is None:
            return None, stage_report
        t = time.perf_counter()
        compiled_stage = {name: ca.external(f.name(), str(stage_lib)) for name, f in used.items()}
        functions = self._nlp_functions(compiled_stage)
        self.build_s += time.perf_counter() - t
        nlp_key = problem_key(self.ocp, solver_options=False, tag="fatrop nlp")
        library, report = compiled_library(functions, "ocp_fatrop", key=nlp_key, link=(stage_lib,))
        if library is None:
            return None, report
        report = GroupReport(report.status if stage_report.status == "loaded" else "compiled", report.key,
                             stage_report.compile_s + report.compile_s)
        t = time.perf_counter()
        solver = self._solver(library)
        self.build_s += time.perf_counter() - t
        try:
            with tempfile.TemporaryDirectory() as tmp, contextlib.chdir(tmp):
                publish(path, lambda staged: solver.save(str(staged)))
        except OSError:                     # an unwritable cache: the solver still works
            pass
        return solver, report

    # ------------------------------------------------------------------ layout maps
    def _indices(self) -> None:
        """Positions of every stage quantity in w and in the stage-ordered g."""
        N, nx, nu, M = self.N, self.nx, self.nu, self.M
        stride = nx + nu
        self.ix = np.arange(N + 1)[:, None] * stride + np.arange(nx)[None, :]        # (N+1, nx)
        self.iu = np.arange(N)[:, None] * stride + nx + np.arange(nu)[None, :]      # (N, nu)
        self.is_N = N * stride + nx + np.arange(M)                                   # (M,)
        rs = nx + self.n_path
        self.r_gap = np.arange(N)[:, None] * rs + np.arange(nx)[None, :]
        self.r_path = np.arange(N)[:, None] * rs + nx + np.arange(self.n_path)[None, :]
        self.r_last = N * rs + np.arange(self.n_last)

    def to_stage(self, z: np.ndarray) -> np.ndarray:
        """The stage-ordered vector of a reference decision vector z (lags from its u)."""
        X, U, S = self.ocp.lay.split(z)
        return self._join(X, U, S)

    def _join(self, X: np.ndarray, U: np.ndarray, S: np.ndarray, lag_fill: float = 0.0) -> np.ndarray:
        N, nq, nf = self.N, self.nq, self.nf
        w = np.empty(self.n)
        Uf = U[self.free]
        lag1 = np.concatenate([np.full((nf, 1), lag_fill), Uf], axis=1)[:, :N + 1]      # u_{k-1}
        lag2 = np.concatenate([np.full((nf, 2), lag_fill), Uf], axis=1)[:, :N + 1]      # u_{k-2}
        w[self.ix[:, :nq]] = X[self.mov].T
        w[self.ix[:, nq:nq + nf]] = lag1.T
        w[self.ix[:, nq + nf:]] = lag2.T
        w[self.iu[:, :nf]] = Uf.T
        w[self.iu[:, nf:]] = S[:, :N].T
        w[self.is_N] = S[:, N]
        return w

    def from_stage(self, w: np.ndarray, q0: np.ndarray) -> np.ndarray:
        """The reference decision vector of a stage-ordered w (fixed components from q0)."""
        N, nq, nf, M = self.N, self.nq, self.nf, self.M
        X = np.repeat(np.asarray(q0, float)[:, None], N + 1, axis=1)
        X[self.mov] = w[self.ix[:, :nq]].T
        U = np.zeros((9, N))
        U[self.free] = w[self.iu[:, :nf]].T
        S = np.empty((M, N + 1))
        S[:, :N] = w[self.iu[:, nf:]].T
        S[:, N] = w[self.is_N]
        return self.ocp.lay.join(X, U, S)

    def bounds(self, lbx: np.ndarray, ubx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Stage bounds from the reference problem's: lags free, except x_0's (zero)."""
        lo, hi = self.to_stage(lbx), self.to_stage(ubx)
        nq = self.nq
        lo[self.ix[1:, nq:]], hi[self.ix[1:, nq:]] = -np.inf, np.inf
        lo[self.ix[0, nq:]], hi[self.ix[0, nq:]] = 0.0, 0.0
        return lo, hi

    def constraint_bounds(self, lbg: np.ndarray, ubg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Stage-ordered lbg, ubg from the reference problem's (same rows, fewer of them)."""
        c = self.ocp.lay.constraints
        lo, hi = np.zeros(self.m), np.zeros(self.m)
        for ref, out in ((lbg, lo), (ubg, hi)):
            bends = [ref[c.indices(name)[0]] for _, name in self.ocp.lay.bend_blocks]      # (N+1,) each
            rate = ref[c.indices("rate")][self.free]                                        # (nf, N)
            coll = ref[c.indices("collision")]                                              # (M, N+1)
            path = np.concatenate([*(b[None, :self.N] for b in bends), np.zeros((len(self.held), self.N)),
                                   rate, coll[:, :self.N]], axis=0)
            out[self.r_gap] = 0.0
            out[self.r_path] = path.T
            out[self.r_last] = np.concatenate([[b[self.N] for b in bends], ref[c.indices("terminal")[:, 0]],
                                               coll[:, self.N]])
        return lo, hi

    # ------------------------------------------------------------------ stage functions
    def _stage_functions(self) -> None:
        """SX functions of one stage: cost residuals, rows, and their derivatives."""
        ocp, s = self.ocp, self.ocp.settings
        w_, M, nq, nf = s.weights, self.M, self.nq, self.nf   # no knot count: see coef
        width = ocp.stage_fn.size1_in(2)
        x, u, x_next = ca.SX.sym("x", self.nx), ca.SX.sym("u", self.nu), ca.SX.sym("x_next", self.nx)
        q_fix, slot, dt = ca.SX.sym("q_fixed", 9), ca.SX.sym("slot", width, M), ca.SX.sym("dt")
        ref, wref, qref = ca.SX.sym("ref", 3), ca.SX.sym("ref_weight"), ca.SX.sym("qref", 9)
        jerk_on, mu = ca.SX.sym("jerk_on"), ca.SX.sym("mu")
        # the per-knot shares of the weights (square roots; they hold the knot count, so the
        # stage functions do not): tracking, clearance (planner.optimal.costs), shape, effort, jerk
        coef = ca.SX.sym("coef", 5)
        hook_sel, target = ca.SX.sym("hook", ocp.H), ca.SX.sym("target", 6)
        tol, active = ca.SX.sym("target_tol"), ca.SX.sym("terminal_active")

        def full_q(xv: ca.SX) -> ca.SX:
            q = [q_fix[i] for i in range(9)]
            for j, i in enumerate(self.mov):
                q[int(i)] = xv[j]
            return ca.vertcat(*q)

        def full_u(v: ca.SX) -> ca.SX:
            uu = [ca.SX(0)] * 9
            for j, i in enumerate(self.free):
                uu[int(i)] = v[j]
            return ca.vertcat(*uu)

        q, v, sl = full_q(x), u[:nf], u[nf:]
        lag1, lag2 = x[nq:nq + nf], x[nq + nf:]
        # residuals r with J = |r|^2 (the reference problem's per-knot share of each term)
        r_track, r_clear = ocp.residual_knot(q, q_fix, slot, ref, wref, coef[0:2])   # planner.optimal.costs
        r_shape = coef[2] * (q - qref) / ca.DM(Q_SCALE)
        r_effort = coef[3] * v / w_.effort_scale_per_s
        r_jerk = coef[4] * jerk_on * (v - 2 * lag1 + lag2) / dt**2 / w_.jerk_scale_per_s3
        r_k = ca.vertcat(r_track, r_shape, r_clear, r_effort, r_jerk)
        lin_k = mu * ca.sum1(sl) / s.slack_scale_m
        f_k = ca.sumsqr(r_k) + lin_k
        # the rows are the reference problem's own (planner.optimal.jacobian, the one definition
        # of the NLP's constraints), picked for the lifted variables: gap rows of the moving
        # components (and of the held ones, as path equalities), bends, the free tendons'
        # rates, the collision slots
        rows = ocp.stage_functions["constraint_stage"](ca.vertcat(q, full_u(v), sl, full_q(x_next[:nq])), q_fix,
                                                       slot, dt)
        nb, gap = self.nb, rows[:9]
        bends, rate, collision = rows[9:9 + nb], rows[9 + nb:18 + nb], rows[18 + nb:]
        lag_gaps = ca.vertcat(x_next[nq:nq + nf] - v, x_next[nq + nf:] - lag1)      # x_{k+1}'s lags
        cheap = ca.vertcat(bends, gap[self.held.tolist()], rate[self.free.tolist()])
        c_k = ca.vertcat(gap[self.mov.tolist()], lag_gaps, cheap, collision)
        stage_in = [x, u, x_next, q_fix, slot, dt, ref, wref, qref, jerk_on, mu, coef]
        lam_f = ca.SX.sym("lam_f")
        tag = self.stage_key[:12]   # distinct symbol names per stage library in one process
        self.stage = _function_set("fs", tag, stage_in, f_k, r_k, c_k, self.nx + cheap.numel(),
                                   ca.vertcat(x, u), ca.vertcat(x, u, x_next), lam_f)
        # the last knot: x_N and its slacks; its rows (bends, the terminal row, collision
        # slots) the reference problem's
        sN = ca.SX.sym("s", M)
        r_N = ca.vertcat(r_track, r_shape, r_clear, ocp.residual_terminal(q, q_fix, hook_sel, target, active))
        f_N = ca.sumsqr(r_N) + mu * ca.sum1(sN) / s.slack_scale_m
        c_N = ocp.stage_functions["constraint_last"](ca.vertcat(q, sN), q_fix, slot, hook_sel, target, tol, active)
        last_in = [x, sN, q_fix, slot, dt, ref, wref, qref, mu, hook_sel, target, tol, active, coef]
        wN = ca.vertcat(x, sN)
        self.stage.update(_function_set("fl", tag, last_in, f_N, r_N, c_N, nb + 1, wN, wN, lam_f))

    def coefficients(self) -> np.ndarray:
        """The stage functions' ``coef``: square roots of each weight's per-knot share
        (tracking and clearance: planner.optimal.costs.knot_coefficients; shape, effort, jerk),
        as the reference problem averages them."""
        w, N, M = self.ocp.settings.weights, self.N, self.M
        return np.concatenate([knot_coefficients(w, N, M),
                               np.sqrt([w.shape / (N + 1), w.effort / N, w.jerk / max(N - 2, 1)])])

    # ------------------------------------------------------------------ the NLP's functions
    def _nlp_functions(self, st: dict[str, ca.Function]) -> dict[str, ca.Function]:
        """nlp, nlp_f, nlp_g, nlp_grad_f, nlp_jac_g, nlp_hess_l over (w, p): the signatures
        CasADi's FATROP interface calls, the parameters those of the reference problem."""
        ocp, N, M, nx, nu = self.ocp, self.N, self.M, self.nx, self.nu
        w, p = ca.MX.sym("x", self.n), ca.MX.sym("p", ocp.lay.parameters.n)
        par = ocp.lay.parameters.symbolic(p)
        scale = ocp.settings.objective_scaling_per_knot * (N + 1)
        slots = ca.reshape(par["slots"], ocp.stage_fn.size1_in(2), M * (N + 1))
        W = ca.reshape(w[:N * (nx + nu)], nx + nu, N)
        X, U = W[:nx, :], W[nx:, :]
        xN, sN = w[N * (nx + nu):N * (nx + nu) + nx], w[N * (nx + nu) + nx:]
        X_next = ca.horzcat(X[:, 1:], xN)
        jerk_on = ca.DM([[0.0 if k < 2 else 1.0 for k in range(N)]])
        coef = ca.DM(self.coefficients())
        stage_args = [X, U, X_next, par["q0"], slots[:, :M * N], par["dt"], par["ref"][:, :N],
                      par["ref_weight"][:, :N], par["qref"][:, :N], jerk_on, par["mu"], coef]
        last_args = [xN, sN, par["q0"], slots[:, M * N:], par["dt"], par["ref"][:, N], par["ref_weight"][:, N],
                     par["qref"][:, N], par["mu"], par["hook_select"], par["target"], par["target_tol"],
                     par["terminal_active"], coef]
        mp = {name: fn.map(N) for name, fn in st.items() if name.startswith("fs_")}
        f = scale * (ca.sum2(mp["fs_f"](*stage_args)) + st["fl_f"](*last_args))
        C = mp["fs_g"](*stage_args)
        g = ca.vertcat(ca.vec(C), st["fl_g"](*last_args))
        grad = scale * ca.vertcat(ca.vec(mp["fs_grad"](*stage_args)), st["fl_grad"](*last_args))
        # the Jacobian: stage k's rows over (x_k, u_k, x_{k+1}); gathered into the global pattern
        Cj, Jk = mp["fs_jac"](*stage_args)
        cN, JN = st["fl_jac"](*last_args)
        rows_k, cols_k = st["fs_jac"].sparsity_out(1).get_triplet()   # the same pattern compiled or not
        rows_N, cols_N = st["fl_jac"].sparsity_out(1).get_triplet()
        r_all, c_all = [], []
        n_rows = nx + self.n_path
        for k in range(N):
            r_all.append(k * n_rows + np.asarray(rows_k))
            c_all.append(k * (nx + nu) + np.asarray(cols_k))
        r_all.append(N * n_rows + np.asarray(rows_N))
        c_all.append(N * (nx + nu) + np.asarray(cols_N))
        jac = gathered(ca.vertcat(nonzeros(Jk), nonzeros(JN)), np.concatenate(r_all), np.concatenate(c_all),
                       (self.m, self.n))
        g_j = ca.vertcat(ca.vec(Cj), cN)
        # the Hessian: one dense (nx + nu) block per stage, (nx + M) for the last
        lam_f, lam = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", self.m)
        Lk = ca.reshape(lam[:N * n_rows], n_rows, N)
        gL, Hk = mp["fs_hess"](*stage_args, lam_f * scale, Lk)
        gLN, HN = st["fl_hess"](*last_args, lam_f * scale, lam[N * n_rows:])
        # gradient of the Lagrangian: stage k's (x_k, u_k) part plus stage k-1's x_{k+1} part
        own, nxt = gL[:nx + nu, :], gL[nx + nu:, :]
        X_part = own[:nx, :] + ca.horzcat(ca.MX(nx, 1), nxt[:, :N - 1])
        grad_L = ca.vertcat(ca.vec(ca.vertcat(X_part, own[nx:, :])), gLN + ca.vertcat(nxt[:, N - 1], ca.MX(M, 1)))
        blocks = [ca.Sparsity.dense(nx + nu, nx + nu)] * N + [ca.Sparsity.dense(nx + M, nx + M)]
        hsp = ca.diagcat(*blocks)
        # diagcat of dense blocks: its nonzeros (column-major) are each block's vec in turn
        hess = ca.sparsity_cast(ca.vertcat(ca.vec(Hk), ca.vec(HN)), hsp)
        # called once per solve by CasADi's Nlpsol (the bound multipliers): the Lagrangian's
        # gradient from the same Jacobian; its parameter gradient feeds only lam_p, which is not
        # computed (calc_lam_p is off), so it is declared structurally zero rather than derived
        lf, lg = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", self.m)
        grad_x = lf * grad + ca.mtimes(jac.T, lg)
        zero_p = ca.MX(ca.Sparsity(p.numel(), 1))
        return {
            "nlp": ca.Function("nlp", [w, p], [f, g], ["x", "p"], ["f", "g"]),
            "nlp_grad": ca.Function("nlp_grad", [w, p, lf, lg], [f, g_j, grad_x, zero_p],
                                    ["x", "p", "lam_f", "lam_g"], ["f", "g", "grad_gamma_x", "grad_gamma_p"]),
            "nlp_f": ca.Function("nlp_f", [w, p], [f], ["x", "p"], ["f"]),
            "nlp_g": ca.Function("nlp_g", [w, p], [g], ["x", "p"], ["g"]),
            "nlp_grad_f": ca.Function("nlp_grad_f", [w, p], [grad], ["x", "p"], ["grad_f_x"]),
            "nlp_jac_g": ca.Function("nlp_jac_g", [w, p], [g_j, jac], ["x", "p"], ["g", "jac_g_x"]),
            "nlp_hess_l": ca.Function("nlp_hess_l", [w, p, lam_f, lam], [grad_L, hess],
                                      ["x", "p", "lam_f", "lam_g"], ["grad_gamma_x", "hess_gamma_x_x"]),
        }

    # ------------------------------------------------------------------ solver
    def _solver(self, library: Path) -> ca.Function:
        """FATROP on the compiled NLP, structure detected from the Jacobian's pattern and the
        gap rows (``equality``); options from ProblemSettings.fatrop, the tolerance IPOPT's."""
        ip, fo = self.ocp.settings.ipopt, self.ocp.settings.fatrop
        equality = np.zeros(self.m, bool)
        equality[self.r_gap.ravel()] = True
        opts = {"structure_detection": "auto", "equality": equality.tolist(), "print_time": False,
                "expand": False, "calc_lam_p": False,
                "fatrop": {"print_level": ip.print_level, "tol": ip.tol, "max_iter": fo.max_iter,
                           "mu_init": fo.mu_init, "bound_push": fo.bound_push, "bound_frac": fo.bound_frac}}
        with tempfile.TemporaryDirectory() as tmp, contextlib.chdir(tmp):
            # the interface saves nlp_hess_l.casadi in the working directory
            return ca.nlpsol("ocp_fatrop", "fatrop", str(library), opts)

    def solve(self, z0: np.ndarray, p_vec: np.ndarray, q0: np.ndarray, lbx: np.ndarray, ubx: np.ndarray,
              lbg: np.ndarray, ubg: np.ndarray) -> tuple[np.ndarray, float, dict]:
        """One solve in the reference layout: (z, f, stats)."""
        lo, hi = self.bounds(lbx, ubx)
        glo, ghi = self.constraint_bounds(lbg, ubg)
        w0 = np.clip(self.to_stage(z0), lo, hi)
        sol = self.solver(x0=w0, p=p_vec, lbx=lo, ubx=hi, lbg=glo, ubg=ghi)
        stats = self.solver.stats()
        scale = self.ocp.settings.objective_scaling_per_knot * (self.N + 1)
        return self.from_stage(np.asarray(sol["x"]).ravel(), q0), float(sol["f"]) / scale, stats


def _function_set(prefix: str, tag: str, inputs: list, f: ca.SX, r: ca.SX, c: ca.SX, n_curved: int, w_own: ca.SX,
                  w_rows: ca.SX, lam_f: ca.SX) -> dict[str, ca.Function]:
    """One stage's functions: the objective ``f`` (value, gradient over its variables
    ``w_own``), the rows ``c`` (value, Jacobian over ``w_rows``, which may reach into the next
    stage), the Lagrangian's gradient over ``w_rows`` and its Gauss-Newton + cheap-curvature
    Hessian over ``w_own`` (2 lam_f J_r^T J_r of the residuals ``r`` (f = |r|^2 + linear
    terms) plus the curvature of the first ``n_curved`` rows), and ``r`` itself (for the tests).
    Named ``<prefix>_<what>_<tag>``."""
    lam = ca.SX.sym("lam", c.numel())
    Jr = ca.jacobian(r, w_own)
    H = 2 * lam_f * ca.mtimes(Jr.T, Jr) + ca.hessian(ca.dot(lam[:n_curved], c[:n_curved]), w_own)[0]
    grad_L = ca.gradient(lam_f * f, w_rows) + ca.mtimes(ca.jacobian(c, w_rows).T, lam)

    def fn(what: str, ins: list, outs: list) -> ca.Function:
        return ca.Function(f"{prefix}_{what}_{tag}", ins, outs)

    return {f"{prefix}_f": fn("f", inputs, [f]), f"{prefix}_grad": fn("grad", inputs, [ca.gradient(f, w_own)]),
            f"{prefix}_g": fn("g", inputs, [c]), f"{prefix}_jac": fn("jac", inputs, [c, ca.jacobian(c, w_rows)]),
            f"{prefix}_hess": fn("hess", [*inputs, lam_f, lam], [grad_L, ca.densify(H)]),
            f"{prefix}_r": fn("r", inputs, [r])}
