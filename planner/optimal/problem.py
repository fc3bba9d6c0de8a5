"""The optimal-control problem, built once as a parametric CasADi NLP (ocp.md sections 1-4).

Knots k = 0..N with a step dt (a parameter: one built problem serves every horizon). State
x_k = q_k (9: per section s, b_x, b_y; SI); control u_k = the nine tendon path strain
rates (1/s), piecewise constant. Dynamics are the exact discrete map of tendril_model
(``TendrilModel.step``: L' = L exp(u dt), q' = M^-1 L'), imposed as multiple-shooting
gaps. Everything that changes between solves (initial state, reference, collision slots,
penalty, trust region centre and size) is a parameter or a bound: the NLP is never
rebuilt.

Robot-frame quantities only: the caller transforms contact normals and witness points
from the world into the robot base frame before filling the slots.

Collision slots: M per knot, each bound to one moving section (``slot_sections``) and
holding the linearised signed distance
``n . (p(q_k, sigma, section) - w) >= rhs - t`` with t >= 0 penalised (L1, weight mu),
and a hinge-squared clearance reward on the same linearised margin up to ``rhs + buffer``.
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass

import casadi as ca
import numpy as np

from planner.optimal.params import Q_SCALE, OptimalOptions
from tendril_model import Actuation, TendrilModel

SLOT_WIDTH = 8  # n (3), w (3), rhs, sigma
SLACK_SCALE_M = 1.0  # mu multiplies metres of violation, as in TrajOpt
# The terminal residual compares the engaging hook's facing direction (unit vector) too,
# weighted as if it sat this far out along the hook: 0.1 rad off counts like 2 mm.
TERMINAL_DIRECTION_LEVER_M = 0.02
BEND_MARGIN_RAD = 1e-6  # the OCP keeps bends this far inside the limit the checks apply exactly


@dataclass
class Layout:
    """Offsets of the decision-vector blocks [X (9, N+1), U (9, N), S (M, N+1)]."""

    N: int
    M: int

    @property
    def nx(self) -> int:
        return 9 * (self.N + 1)

    @property
    def nu(self) -> int:
        return 9 * self.N

    @property
    def ns(self) -> int:
        return self.M * (self.N + 1)

    @property
    def n(self) -> int:
        return self.nx + self.nu + self.ns

    def split(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        z = np.asarray(z).ravel()
        X = z[:self.nx].reshape(self.N + 1, 9).T
        U = z[self.nx:self.nx + self.nu].reshape(self.N, 9).T
        o = self.nx + self.nu
        S = z[o:o + self.ns].reshape(self.N + 1, self.M).T
        return X, U, S

    def join(self, X: np.ndarray, U: np.ndarray, S: np.ndarray) -> np.ndarray:
        return np.concatenate([X.T.ravel(), U.T.ravel(), S.T.ravel()])


@dataclass
class Parameters:
    """Numeric values of every NLP parameter (robot frame, SI)."""

    q0: np.ndarray            # (9,)
    ref: np.ndarray           # (3, N+1) tip reference
    ref_weight: np.ndarray    # (N+1,)
    qref: np.ndarray          # (9, N+1) shape reference
    slots: np.ndarray         # (SLOT_WIDTH, M (N+1))
    mu: float
    hook_select: np.ndarray   # (H,)
    target: np.ndarray        # (6,): hook point (m) and lever * hook direction (see TERMINAL_DIRECTION_LEVER_M)
    target_tol: float
    terminal_active: float
    dt: float                 # knot step, s

    def vector(self) -> np.ndarray:
        return np.concatenate([self.q0, self.ref.T.ravel(), self.ref_weight, self.qref.T.ravel(),
                               self.slots.T.ravel(), [self.mu], self.hook_select, self.target,
                               [self.target_tol, self.terminal_active, self.dt]])


# Options that never reach the NLP: the collision loop's own settings (they act between
# solves) and the task's (the reference, target and knot step are parameters; the moving
# sections are keyed separately). Every other option, including any added later, shapes it.
LOOP_ONLY_SCP_FIELDS = ("max_iterations", "improve_ratio_threshold", "min_trust_box_size", "min_approx_improve",
                        "min_approx_improve_frac", "initial_trust_box_size", "trust_shrink_ratio",
                        "trust_expand_ratio", "initial_merit_coeff", "merit_coeff_increase_ratio",
                        "max_merit_coeff_increases", "d_safe_m", "d_safe_target_m", "cnt_tolerance_m")
TASK_ONLY_FIELDS = ("sections", "grow_sections", "move_base", "period_s", "amplitude_m", "growth_per_cycle_m",
                    "cycles", "direction", "initial_guess", "approach_speed_m_per_s")


def problem_key(options: OptimalOptions) -> OptimalOptions:
    """``options`` with the fields that do not shape the NLP set to their defaults: two
    options with the same key are served by one built problem."""
    plain, plain_scp = type(options)(), type(options.scp)()
    scp = dataclasses.replace(options.scp, **{f: getattr(plain_scp, f) for f in LOOP_ONLY_SCP_FIELDS})
    return dataclasses.replace(options, scp=scp, **{f: getattr(plain, f) for f in TASK_ONLY_FIELDS})


class OCProblem:
    """The NLP, its solvers (a cold IPOPT and a warm-started IPOPT), bounds and helpers."""

    def __init__(self, model: TendrilModel, options: OptimalOptions, moving: np.ndarray) -> None:
        self.model = model
        self.opt = options
        N = options.knots - 1
        self.moving = np.asarray(moving, bool)  # (9,) which q components may change
        per = options.scp.contacts_per_knot
        # each slot belongs to one section; a fixed section gets none (nothing can move it)
        self.slot_sections = np.array([j for j in range(3) if self.moving[3 * j:3 * j + 3].any()
                                       for _ in range(per)], dtype=int)
        M = len(self.slot_sections)
        self.lay = Layout(N, M)
        self.H = len(model.prickle_names)
        # the limits pulled in by the worst effect of rounding to counts (docs/acceptance.md)
        self.limits = Actuation(model).planning_limits
        self._build()

    # ---------------------------------------------------------------------------- build
    def _build(self) -> None:
        m, opt, w = self.model, self.opt, self.opt.weights
        N, M, H = self.lay.N, self.lay.M, self.H
        # Matrix decision variables with stage Functions mapped over the knots (MX graph,
        # ocp.md section 6): building is fast and derivatives are maps of stage derivatives.
        lay = self.lay
        z = ca.MX.sym("z", lay.n)
        X = ca.reshape(z[:lay.nx], 9, N + 1)
        U = ca.reshape(z[lay.nx:lay.nx + lay.nu], 9, N)
        o = lay.nx + lay.nu
        S = ca.reshape(z[o:o + lay.ns], M, N + 1)
        sizes = [("q0", 9, 1), ("ref", 3, N + 1), ("wref", 1, N + 1), ("qref", 9, N + 1),
                 ("slots", SLOT_WIDTH, M * (N + 1)), ("mu", 1, 1), ("hook", H, 1), ("target", 6, 1),
                 ("tol", 1, 1), ("term_active", 1, 1), ("dt", 1, 1)]
        pvec = ca.MX.sym("p", sum(r * c for _, r, c in sizes))
        pieces, off = {}, 0
        for name, r, c in sizes:
            pieces[name] = ca.reshape(pvec[off:off + r * c], r, c)
            off += r * c
        p_q0, p_ref, p_wref, p_qref = pieces["q0"], pieces["ref"], pieces["wref"], pieces["qref"]
        p_slot, p_mu, p_hook, p_target = pieces["slots"], pieces["mu"], pieces["hook"], pieces["target"]
        p_tol, p_term, dt = pieces["tol"], pieces["term_active"], pieces["dt"]

        # Stage functions see the fixed components of q as the parameter q0, so their
        # derivatives (and Hessian blocks) with respect to those components vanish.
        q = ca.SX.sym("q", 9)
        q_fix = ca.SX.sym("q_fixed", 9)
        mov = ca.DM(self.moving.astype(float))
        q_eff = mov * q + (1 - mov) * q_fix
        slot = ca.SX.sym("slot", SLOT_WIDTH, M)
        lin = []
        for i in range(M):
            n_i, w_i, sig = slot[0:3, i], slot[3:6, i], slot[7, i]
            p = m.section_frame[int(self.slot_sections[i])](q_eff, sig)[0]
            lin.append(ca.dot(n_i, p - w_i) - slot[6, i])
        # one stage function per knot, so the tip and the slot points share the chain frames
        stage_fn = ca.Function("stage", [q, q_fix, slot], [m.tip_pose(q_eff)[0], ca.vertcat(*lin)])
        tip, margins = stage_fn.map(N + 1)(X, p_q0, p_slot)  # (3, N+1), (M, N+1): lin - rhs
        P_hooks, D_hooks = m.prickles(q_eff)
        hook_fn = ca.Function("hook_stage", [q, q_fix], [ca.vertcat(P_hooks, TERMINAL_DIRECTION_LEVER_M * D_hooks)])

        L = m.tendon_lengths.map(N)(X[:, :N])                # (9, N)
        X_next = m.step.map(N)(X[:, :N], U, dt)

        # costs (each residual / its scale, averaged over knots)
        qs = ca.DM(Q_SCALE)
        track = (tip - p_ref) / w.tracking_scale_m
        shape = (X - p_qref) / ca.repmat(qs, 1, N + 1)
        d2u = (U[:, 2:] - 2 * U[:, 1:-1] + U[:, :-2]) / dt**2 / w.jerk_scale_per_s3
        # Every cost term is a least-squares residual r_i scaled by sqrt(weight / count), so
        # J_i = |r_i|^2 and a Gauss-Newton Hessian 2 J_r^T J_r is available (ocp.md section 3).
        hook = hook_fn(X[:, N], p_q0) @ p_hook
        term_err = hook - p_target  # (6,): the point must meet the target (constraint), the direction should
        residuals = {
            "tracking": np.sqrt(w.tracking / (N + 1)) * ca.vec(ca.repmat(ca.sqrt(p_wref), 3, 1) * track),
            "shape": np.sqrt(w.shape / (N + 1)) * ca.vec(shape),
            "jerk": np.sqrt(w.jerk / max(N - 2, 1)) * ca.vec(d2u),
            "effort": np.sqrt(w.effort / N) * ca.vec(U / w.effort_scale_per_s),
            "terminal": np.sqrt(w.terminal) * p_term * term_err / w.tracking_scale_m,  # p_term is 0 or 1
        }
        # clearance reward: a hinge on the linearised margin beyond the safety distance
        buf = opt.scp.clearance_buffer_m
        r_clear = np.sqrt(w.clearance / (M * (N + 1))) * ca.vec(ca.fmax(0, buf - margins) / buf)
        J_track, J_shape, J_jerk, J_effort, J_term = (ca.sumsqr(residuals[k]) for k in
                                                      ("tracking", "shape", "jerk", "effort", "terminal"))
        J_clear = ca.sumsqr(r_clear)
        J_slack = p_mu * ca.sum1(ca.sum2(S)) / SLACK_SCALE_M
        J_cost = J_track + J_shape + J_jerk + J_effort + J_term

        # constraints
        g, lbg, ubg = [], [], []
        gap = X[:, 1:] - X_next
        g.append(ca.vec(gap))
        lbg.append(np.zeros(9 * N))
        ubg.append(np.zeros(9 * N))
        bend_sections = [j for j in range(3) if self.moving[3 * j + 1]]
        for j in bend_sections:
            g.append(ca.vec(X[3 * j + 1, :] ** 2 + X[3 * j + 2, :] ** 2))
            lbg.append(np.full(N + 1, -np.inf))
            # IPOPT relaxes inequality bounds by ~1e-8 (relative); keep clear of the exact limit
            ubg.append(np.full(N + 1, (self.limits.bend_max_rad[j] - BEND_MARGIN_RAD) ** 2))
        # motor rate: the exact length change over a step, within the schedule's limit (the
        # bounds depend on dt and are set per solve: constraint_bounds)
        dL = L * (ca.exp(U * dt) - 1)
        o_rate = sum(int(gi.shape[0]) for gi in g)
        self._rate_rows = slice(o_rate, o_rate + 9 * N)
        g.append(ca.vec(dL))
        lbg.append(np.full(9 * N, -np.inf))
        ubg.append(np.full(9 * N, np.inf))
        g.append(p_term * ca.sumsqr(term_err[0:3]) - p_tol**2)
        lbg.append([-np.inf])
        ubg.append([0.0])
        n_curved = sum(int(gi.shape[0]) for gi in g)  # rows whose curvature enters the Hessian
        g.append(ca.vec(margins + S))
        lbg.append(np.zeros(M * (N + 1)))
        ubg.append(np.full(M * (N + 1), np.inf))
        self.n_gap = 9 * N

        f = J_cost + J_clear + J_slack
        nlp = {"x": z, "p": pvec, "f": f, "g": ca.vertcat(*g)}
        self.lbg = np.concatenate([np.asarray(b, float) for b in lbg])
        self.ubg = np.concatenate([np.asarray(b, float) for b in ubg])
        base_opts = {"print_time": False, "ipopt.print_level": int(os.environ.get("TENDRIL_IPOPT_PRINT", "0")),
                     "ipopt.sb": "yes", "calc_lam_p": False,
                     "ipopt.max_iter": self.opt.scp.ipopt_max_iter, "ipopt.tol": self.opt.scp.ipopt_tol,
                     "ipopt.acceptable_tol": 1e-4, "ipopt.acceptable_iter": 5,
                     "ipopt.linear_solver": "mumps", "expand": self.opt.expand,
                     "ipopt.mumps_pivot_order": self.opt.scp.mumps_pivot_order,
                     "ipopt.mumps_scaling": self.opt.scp.mumps_scaling,
                     "ipopt.mumps_permuting_scaling": self.opt.scp.mumps_permuting_scaling,
                     # IPOPT relaxes bounds by 1e-8 and (3.14) returns the relaxed point; the
                     # limit checks are exact, so project the result onto the stated bounds
                     "ipopt.honor_original_bounds": "yes"}
        # The cost terms are averaged over the knots, so each variable's gradient shrinks as
        # 1/N while IPOPT's tolerances and barrier are absolute; scaling the objective with the
        # knot count keeps their meaning per knot (measured: IPOPT iterations 16/17/21/20 at
        # 100/200/400/800 knots instead of 16/20/22/25).
        base_opts["ipopt.obj_scaling_factor"] = self.opt.scp.objective_scaling_per_knot * (N + 1)

        if self.opt.hessian == "gauss-newton":
            # Gauss-Newton for the costs (Jacobian products, positive semi-definite) plus the
            # exact curvature of the cheap constraints (dynamics, bends, rates, terminal); the
            # collision slots' curvature, the expensive part, is left out, as in TrajOpt's
            # convexification.
            r_all = ca.vertcat(*residuals.values(), r_clear)
            lam_f = ca.MX.sym("lam_f")
            lam_g = ca.MX.sym("lam_g", nlp["g"].shape[0])
            g_curved = ca.vertcat(*g[:-1])
            # the same Hessian written as a whole-NLP expression, kept for checking the
            # stage-wise assembly below (tests compare the two)
            Jr = ca.jacobian(r_all, z)
            H_ref = 2 * lam_f * ca.mtimes(Jr.T, Jr) + ca.hessian(ca.dot(lam_g[:n_curved], g_curved), z)[0]
            self.hessian_reference = ca.Function("hess_reference", [z, pvec, lam_f, lam_g], [H_ref])
            H_triu = self._stage_hessian(z, X, U, pieces, lam_f, lam_g, q, q_fix, q_eff, slot, lin, stage_fn,
                                         hook_fn, len(bend_sections))
            hess = ca.Function("nlp_hess_l", [z, pvec, lam_f, lam_g], [H_triu],
                               ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])
            self.hessian_stagewise = hess
            base_opts["hess_lag"] = hess
        cold = dict(base_opts)
        # the initial guess is consistent (dynamics exact, slacks at their violations): keep
        # IPOPT from pushing the many slacks far into the interior
        cold.update({"ipopt.bound_push": 1e-6, "ipopt.bound_frac": 1e-6, "ipopt.mu_init": 1e-5})
        self.solver_cold = ca.nlpsol("ocp_cold", "ipopt", nlp, cold)
        warm = dict(base_opts)
        warm.update({"ipopt.warm_start_init_point": "yes", "ipopt.mu_init": 1e-5,
                     "ipopt.warm_start_bound_push": 1e-6, "ipopt.warm_start_mult_bound_push": 1e-6,
                     "ipopt.warm_start_slack_bound_push": 1e-6})
        self.solver_warm = ca.nlpsol("ocp_warm", "ipopt", nlp, warm)
        self.objective = ca.Function("objective", [z, pvec], [J_cost, J_clear, J_slack])
        self.cost_terms = ca.Function("cost_terms", [z, pvec], [J_track, J_shape, J_jerk, J_effort, J_term],
                                      ["z", "p"], ["tracking", "shape", "jerk", "effort", "terminal"])
        self.margins_fn = ca.Function("margins", [z, pvec], [margins])
        self.tip_fn = ca.Function("tip", [z, pvec], [tip])

    def _stage_hessian(self, z, X, U, pieces, lam_f, lam_g, q, q_fix, q_eff, slot, lin, stage_fn, hook_fn,
                       n_bend: int):
        """The Gauss-Newton + cheap-curvature Hessian, assembled from per-knot SX blocks.

        Knot k < N contributes an 18 x 18 block over (x_k, u_k): the Gauss-Newton terms of
        tracking and clearance reward, and the exact curvature of the dynamics gap, the
        motor-rate rows and the bend rows. Knot N adds a 9 x 9 block (tracking, clearance,
        bends, terminal residual and terminal constraint). The linear residuals (shape,
        effort, jerk) give constant matrices. Mapped SX stage functions do the work; the
        upper triangle IPOPT takes is gathered from the blocks' nonzeros (one indexing node,
        linear in the knot count). Returns that upper triangle over z.
        """
        m, opt, w = self.model, self.opt, self.opt.weights
        N, M = self.lay.N, self.lay.M
        buf = opt.scp.clearance_buffer_m
        dt = ca.SX.sym("dt")
        u = ca.SX.sym("u", 9)
        lf = ca.SX.sym("lam_f")
        wref = ca.SX.sym("wref")
        l_gap = ca.SX.sym("lam_gap", 9)
        l_rate = ca.SX.sym("lam_rate", 9)
        l_bend = ca.SX.sym("lam_bend", n_bend)
        bend_sections = [j for j in range(3) if self.moving[3 * j + 1]]
        tip_q, margins_q = stage_fn(q, q_fix, slot)
        J_tip = ca.jacobian(tip_q, q)
        J_m = ca.jacobian(margins_q, q)
        active = ca.if_else(buf - margins_q > 0, 1.0, 0.0)
        c_track = w.tracking / (N + 1) / w.tracking_scale_m**2
        c_clear = w.clearance / (M * (N + 1)) / buf**2
        H_x = 2 * lf * (c_track * wref * (J_tip.T @ J_tip) + c_clear * (J_m.T @ ca.diag(active) @ J_m))
        for i, j in enumerate(bend_sections):
            H_x += 2 * l_bend[i] * ca.diag(ca.DM([1.0 if r in (3 * j + 1, 3 * j + 2) else 0.0 for r in range(9)]))
        xu = ca.vertcat(q, u)
        L_q = m.tendon_lengths(q)
        lag = -ca.dot(l_gap, m.step(q, u, dt)) + ca.dot(l_rate, L_q * (ca.exp(u * dt) - 1))
        H_xu = ca.hessian(lag, xu)[0] + ca.diagcat(H_x, ca.SX.zeros(9, 9))
        H_xu = ca.densify(H_xu)
        blk = ca.Function("hess_stage", [q, u, q_fix, slot, wref, lf, l_gap, l_rate, l_bend, dt], [H_xu])
        # terminal knot
        l_term = ca.SX.sym("lam_term")
        hook_sel = ca.SX.sym("hook", self.H)
        target = ca.SX.sym("target", 6)
        p_term = ca.SX.sym("p_term")
        h = hook_fn(q, q_fix) @ hook_sel
        err = h - target
        J_h = ca.jacobian(h, q)
        c_term = w.terminal / w.tracking_scale_m**2
        H_N = (H_x + 2 * lf * c_term * p_term**2 * (J_h.T @ J_h)
               + ca.hessian(l_term * p_term * ca.sumsqr(err[0:3]), q)[0])
        blkN = ca.Function("hess_terminal", [q, q_fix, slot, wref, lf, l_bend, l_term, hook_sel, target, p_term],
                           [ca.densify(H_N)])

        # multipliers, in the constraint order of _build: gap, bends, rate, terminal, slots
        o = 0
        lam_gap = ca.reshape(lam_g[o:o + 9 * N], 9, N)
        o += 9 * N
        lam_bend = ca.reshape(lam_g[o:o + n_bend * (N + 1)], N + 1, n_bend).T if n_bend else ca.MX(0, N + 1)
        o += n_bend * (N + 1)
        lam_rate = ca.reshape(lam_g[o:o + 9 * N], 9, N)
        o += 9 * N
        lam_term = lam_g[o]
        slots = pieces["slots"]
        wref_all = pieces["wref"]
        blocks = blk.map(N)(X[:, :N], U, pieces["q0"], slots[:, :M * N], wref_all[:, :N], lam_f, lam_gap, lam_rate,
                            lam_bend[:, :N], pieces["dt"])
        last = blkN(X[:, N], pieces["q0"], slots[:, M * N:], wref_all[:, N], lam_f, lam_bend[:, N], lam_term,
                    pieces["hook"], pieces["target"], pieces["term_active"])
        # The blocks cover disjoint variables (x_k, u_k) and x_N, so each nonzero of the upper
        # triangle over z is one block entry or none: a gather of the blocks' nonzeros plus
        # the constant Gauss-Newton terms of the linear residuals (shape, effort, jerk).
        values = ca.vertcat(ca.vec(blocks), ca.vec(last), 0)
        rows, cols, gather, fixed, jerk = self._hessian_pattern()
        sp = ca.Sparsity.triplet(self.lay.n, self.lay.n, rows.tolist(), cols.tolist())
        # triplet() orders nonzeros column-major; rows/cols/gather/... are already in that order
        linear = ca.DM(fixed) + ca.DM(jerk) / pieces["dt"] ** 4
        return ca.sparsity_cast(values[gather.tolist()] + 2 * lam_f * linear, sp)

    def _hessian_pattern(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Upper-triangle nonzeros over z (column-major order): rows, cols, the index of each in
        the stacked block nonzeros (the last index is a zero), and the linear residuals' values:
        shape and effort, and jerk at dt = 1 s (it scales as dt^-4)."""
        N, lay = self.lay.N, self.lay
        n = lay.n
        # each decision variable's block and its place in it (-1: in no block, e.g. the slacks)
        blk = np.full(n, -1)
        loc = np.zeros(n, dtype=int)
        for k in range(N):
            blk[9 * k:9 * k + 9] = k
            loc[9 * k:9 * k + 9] = np.arange(9)
            blk[lay.nx + 9 * k:lay.nx + 9 * k + 9] = k
            loc[lay.nx + 9 * k:lay.nx + 9 * k + 9] = 9 + np.arange(9)
        blk[9 * N:9 * N + 9] = N
        loc[9 * N:9 * N + 9] = np.arange(9)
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
        import scipy.sparse as sp

        fixed_gn, jerk_gn = (sp.triu(a).tocsr() for a in self._linear_gn_scipy())
        lin = (abs(fixed_gn) + abs(jerk_gn)).tocoo()
        rows = np.concatenate([r_b, lin.row])
        cols = np.concatenate([c_b, lin.col])
        key = np.unique(cols.astype(np.int64) * n + rows)  # column-major order, duplicates merged
        rows, cols = key % n, key // n
        zero = 18 * 18 * N + 81
        size = np.where(blk[rows] == N, 9, 18)
        same = (blk[rows] >= 0) & (blk[rows] == blk[cols])
        offset = np.where(blk[rows] == N, 18 * 18 * N, 18 * 18 * np.maximum(blk[rows], 0))
        gather = np.where(same, offset + loc[cols] * size + loc[rows], zero)
        fixed = np.asarray(fixed_gn[rows, cols]).ravel()
        jerk = np.asarray(jerk_gn[rows, cols]).ravel()
        return rows, cols, gather, fixed, jerk

    def _linear_gn_scipy(self):
        """J^T J of the linear residuals over z as scipy CSC matrices: (shape + effort, jerk at
        dt = 1 s)."""
        import scipy.sparse as sp

        w, N, lay, dt = self.opt.weights, self.lay.N, self.lay, 1.0
        d = np.zeros(lay.n)
        d[:lay.nx] = w.shape / (N + 1) / np.tile(Q_SCALE, N + 1) ** 2
        d[lay.nx:lay.nx + lay.nu] = w.effort / N / w.effort_scale_per_s**2
        Dk = sp.diags([1.0, -2.0, 1.0], [0, 1, 2], shape=(N - 2, N))  # second differences over knots
        D = sp.kron(Dk, sp.eye(9)) / dt**2 / w.jerk_scale_per_s3       # u stacked knot-major
        JtJ = (w.jerk / max(N - 2, 1)) * (D.T @ D)
        place_u = sp.csc_matrix((np.ones(lay.nu), (lay.nx + np.arange(lay.nu), np.arange(lay.nu))),
                                shape=(lay.n, lay.nu))
        return sp.diags(d).tocsc(), (place_u @ JtJ @ place_u.T).tocsc()

    def motor_speed_limit(self, dt: float) -> np.ndarray:
        """Per tendon (tendon order) pay-out speed limit in m/s with one count of margin per step."""
        from planner.heuristic.replay import replay_speed_m_per_s

        act = Actuation(self.model)
        return replay_speed_m_per_s(act, dt)[act.motor_of_tendon]

    def constraint_bounds(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """lbg, ubg for knot step ``dt`` (s): the motor-rate rows allow v_max dt per step."""
        lbg, ubg = self.lbg.copy(), self.ubg.copy()
        lim = np.tile(self.motor_speed_limit(dt) * dt, self.lay.N)
        lbg[self._rate_rows] = -lim
        ubg[self._rate_rows] = lim
        return lbg, ubg

    # ---------------------------------------------------------------------------- numbers
    def bounds(self, qbar: np.ndarray, trust: float, q0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """lbx, ubx: shape limits intersected with the trust box |q - qbar| <= trust * Q_SCALE."""
        lay = self.lay
        lo_q = np.tile(self.limits.q_lower[:, None], (1, lay.N + 1))
        hi_q = np.tile(self.limits.q_upper[:, None], (1, lay.N + 1))
        box = trust * Q_SCALE[:, None]
        lo = np.maximum(lo_q, qbar - box)
        hi = np.minimum(hi_q, qbar + box)
        hi = np.maximum(hi, lo)
        fixed = ~self.moving
        lo[fixed, :] = q0[fixed, None]
        hi[fixed, :] = q0[fixed, None]
        lo[:, 0] = q0
        hi[:, 0] = q0
        u_max = self.model.robot.strain_rate_max_per_s
        lo_u = np.full((9, lay.N), -u_max)
        hi_u = np.full((9, lay.N), u_max)
        # fixed sections' own tendons must not move; their strain rates are then zero only
        # if every distal section is fixed too, so only the base (most proximal) is pinned
        if not self.moving[0:3].any():
            lo_u[0:3] = 0.0
            hi_u[0:3] = 0.0
        lbx = lay.join(lo, lo_u, np.zeros((lay.M, lay.N + 1)))
        ubx = lay.join(hi, hi_u, np.full((lay.M, lay.N + 1), np.inf))
        return lbx, ubx

    def solve(self, z0: np.ndarray, params: Parameters, lbx: np.ndarray, ubx: np.ndarray, warm: dict | None):
        """One NLP solve; returns (z, f, stats, multipliers)."""
        lbg, ubg = self.constraint_bounds(params.dt)
        args = {"x0": z0, "p": params.vector(), "lbx": lbx, "ubx": ubx, "lbg": lbg, "ubg": ubg}
        solver = self.solver_cold
        if warm is not None:
            args["lam_x0"] = warm["lam_x"]
            args["lam_g0"] = warm["lam_g"]
            solver = self.solver_warm
        sol = solver(**args)
        stats = solver.stats()
        mult = {"lam_x": np.asarray(sol["lam_x"]).ravel(), "lam_g": np.asarray(sol["lam_g"]).ravel()}
        return np.asarray(sol["x"]).ravel(), float(sol["f"]), stats, mult

    def with_feasible_slacks(self, z: np.ndarray, params: Parameters) -> np.ndarray:
        """z with each slack set to the violation of its linearised collision constraint."""
        lay = self.lay
        margins = np.asarray(self.margins_fn(z, params.vector()))
        out = z.copy()
        out[lay.nx + lay.nu:] = np.maximum(0.0, -margins).T.ravel()
        return out

    def controls_from_states(self, X: np.ndarray, dt: float) -> np.ndarray:
        """The exact strain rates between consecutive states: log(L_{k+1} / L_k) / dt."""
        L = self.model.evaluate(self.model.tendon_lengths, X.T)[0]
        return (np.diff(np.log(L), axis=0) / dt).T
